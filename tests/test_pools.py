"""Where tasks run (drillnes.pools): results in input order whatever the executor."""

import pytest

from drillnes.pools import parallel_map


def _square_plus(x, offset):
    return x * x + offset


@pytest.mark.parametrize("workers", [1, 2])
def test_parallel_map_keeps_the_input_order(workers):
    assert parallel_map(_square_plus, [3, 1, 2], 10, workers=workers) == [19, 11, 14]
    assert parallel_map(_square_plus, [], 10, workers=workers) == []  # nothing to do: no pool started

import pytest

from drillnes import preset, simulate
from drillnes.periodic import find_periodic_orbit


@pytest.fixture(scope="session")
def stick_slip_2v():
    """2 V from rest without NES, 400 s (Fig. 9a / Fig. 11a)."""
    return simulate(preset(), 2.0, 400.0)


@pytest.fixture(scope="session")
def nes_set1_2v():
    """2 V from rest with NES set 1, 400 s (Fig. 11b)."""
    return simulate(preset(nes="set1"), 2.0, 400.0)


@pytest.fixture(scope="session")
def shooting_2v():
    """The 2 V stick-slip cycle without NES by shooting (Newton on (x0, T) with the saltation monodromy): the
    reference the regression pins of the 2 V cycle are derived from, not copied numbers."""
    return find_periodic_orbit(preset(), 2.0)

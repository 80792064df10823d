import pytest

from drillnes import preset, simulate


@pytest.fixture(scope="session")
def stick_slip_2v():
    """2 V from rest without NES, 400 s (Fig. 9a / Fig. 11a)."""
    return simulate(preset(), 2.0, 400.0)


@pytest.fixture(scope="session")
def nes_set1_2v():
    """2 V from rest with NES set 1, 400 s (Fig. 11b)."""
    return simulate(preset(nes="set1"), 2.0, 400.0)

"""Shooting with the saltation-based monodromy: agreement with long simulations and with finite differences."""

import numpy as np
import pytest

from drillnes import preset, simulate
from drillnes import equilibria as eq
from drillnes.periodic import ShootingError, finite_difference_monodromy, find_periodic_orbit, hopf_guess, shoot
from drillnes.steady import classify


@pytest.fixture(scope="module")
def stick_slip_orbit():
    return find_periodic_orbit(preset(), 2.0)


@pytest.fixture(scope="module")
def slip_only_orbit():
    """The unstable small orbit (branch p3) born at the subcritical Hopf point C, just above u_h2."""
    m = preset()
    u = eq.hopf_points(m)[1]["u"] + 0.01
    x, period = hopf_guess(m, u, 0.2)
    return shoot(m, u, x, period)


def test_shooting_matches_a_long_simulation(stick_slip_orbit):
    o = stick_slip_orbit
    long_run = classify(simulate(preset(), 2.0, 1000.0, rtol=1e-12, atol=1e-14))
    assert o.period == pytest.approx(long_run.period, rel=1e-6)
    assert o.wl_max == pytest.approx(long_run.wl_max, rel=1e-6)
    assert o.stick_fraction == pytest.approx(long_run.stick_fraction, rel=1e-5)
    assert o.residual < 1e-9


def test_stick_slip_multipliers(stick_slip_orbit):
    o = stick_slip_orbit
    assert abs(o.trivial_multiplier - 1.0) < 1e-6
    others = np.abs(o.nontrivial_multipliers)
    assert np.all(others < 1.0) and o.stable
    # The slip-to-stick saltation zeroes the omega_l row: a multiplier 0 (Filippov limit).
    assert np.min(others) < 1e-12


def _relative_frobenius(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


def test_saltation_monodromy_equals_finite_differences_on_stick_slip_orbit(stick_slip_orbit):
    o = stick_slip_orbit
    fd = finite_difference_monodromy(preset(), o.u_c, o.x0, o.period)
    # All components: sticking collapses omega_l at the stick event, but the orbit starts on the section
    # in slip, so a perturbation of x0 moves the stick-in time smoothly and the flow map stays differentiable.
    assert _relative_frobenius(o.monodromy, fd) < 1e-5


def test_saltation_monodromy_equals_finite_differences_on_slip_only_orbit(slip_only_orbit):
    o = slip_only_orbit
    assert o.wl_min > 0 and o.stick_fraction == 0.0
    fd = finite_difference_monodromy(preset(), o.u_c, o.x0, o.period)
    assert _relative_frobenius(o.monodromy, fd) < 1e-5


def test_orbit_born_at_subcritical_hopf_c_is_unstable(slip_only_orbit):
    """Above u_h2 the equilibrium is stable and the small cycle around it (p3) is unstable: C is subcritical."""
    o = slip_only_orbit
    assert not o.stable and np.max(np.abs(o.nontrivial_multipliers)) > 1.0
    assert abs(o.trivial_multiplier - 1.0) < 1e-6
    # Near the Hopf point the period approaches the linear one, 2 pi / Im(lambda).
    _, linear_period = hopf_guess(preset(), o.u_c, 0.2)
    assert o.period == pytest.approx(linear_period, rel=0.1)


def test_shooting_refuses_to_return_the_equilibrium():
    m = preset()
    u = eq.hopf_points(m)[1]["u"] + 0.01
    x, period = hopf_guess(m, u, 0.01)
    with pytest.raises(ShootingError, match="equilibrium"):
        shoot(m, u, x, period)

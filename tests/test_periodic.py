"""Shooting with the saltation-based monodromy: agreement with long simulations and with finite differences."""

import numpy as np
import pytest

from drillnes import equilibria as eq
from drillnes import preset, simulate
from drillnes.integrate import flow_with_monodromy, vector_field
from drillnes.periodic import (
    ShootingError,
    find_periodic_orbit,
    finite_difference_monodromy,
    hopf_guess,
    poincare_matrix,
    poincare_multipliers,
    shoot,
    trivial_multiplier,
)
from drillnes.steady import classify
from numerics_helpers import multiset_close


@pytest.fixture(scope="module")
def stick_slip_orbit():
    return find_periodic_orbit(preset(), 2.0)


@pytest.fixture(scope="module")
def slip_only_orbit():
    """The unstable small orbit (branch p3) born at the subcritical Hopf point C, just above u_h2."""
    m = preset()
    u = eq.hopf_points(m)[1]["drive_value"] + 0.01
    x, period = hopf_guess(m, u, 0.2)
    return shoot(m, u, x, period)


def test_shooting_matches_a_long_simulation(stick_slip_orbit):
    o = stick_slip_orbit
    long_run = classify(simulate(preset(), 2.0, 1000.0, rtol=1e-12, atol=1e-14))
    assert o.period == pytest.approx(long_run.period, rel=1e-6)
    assert o.bit_max == pytest.approx(long_run.bit_max, rel=1e-6)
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
    fd = finite_difference_monodromy(preset(), o.drive_value, o.x0, o.period)
    # All components: sticking collapses omega_l at the stick event, but the orbit starts on the section
    # in slip, so a perturbation of x0 moves the stick-in time smoothly and the flow map stays differentiable.
    assert _relative_frobenius(o.monodromy, fd) < 1e-5


def test_saltation_monodromy_equals_finite_differences_on_slip_only_orbit(slip_only_orbit):
    o = slip_only_orbit
    assert o.bit_min > 0 and o.stick_fraction == 0.0
    fd = finite_difference_monodromy(preset(), o.drive_value, o.x0, o.period)
    assert _relative_frobenius(o.monodromy, fd) < 1e-5


def test_orbit_born_at_subcritical_hopf_c_is_unstable(slip_only_orbit):
    """Above u_h2 the equilibrium is stable and the small cycle around it (p3) is unstable: C is subcritical."""
    o = slip_only_orbit
    assert not o.stable and np.max(np.abs(o.nontrivial_multipliers)) > 1.0
    assert abs(o.trivial_multiplier - 1.0) < 1e-6
    # Near the Hopf point the period approaches the linear one, 2 pi / Im(lambda).
    _, linear_period = hopf_guess(preset(), o.drive_value, 0.2)
    assert o.period == pytest.approx(linear_period, rel=0.1)


def test_shooting_refuses_to_return_the_equilibrium():
    m = preset()
    u = eq.hopf_points(m)[1]["drive_value"] + 0.01
    x, period = hopf_guess(m, u, 0.01)
    with pytest.raises(ShootingError, match="equilibrium"):
        shoot(m, u, x, period)


@pytest.mark.parametrize("which", ["stick_slip_orbit", "slip_only_orbit"])
def test_poincare_map_multipliers_are_the_monodromys_less_the_trivial_one(which, request):
    """P = (I - f e^T / e^T f) M on the section omega_l = level: its eigenvalues are M's without the trivial
    one (here well separated from the others, so removing the one closest to 1 is a safe reference)."""
    o = request.getfixturevalue(which)
    m = preset()
    flow = flow_with_monodromy(m, o.drive_value, o.x0, o.period)
    f = vector_field(m, o.drive_value, flow.x, flow.modes)
    assert np.linalg.norm(o.monodromy @ f - f) < 1e-7 * np.linalg.norm(f)  # M f = f: f spans the trivial direction
    assert abs(trivial_multiplier(o.monodromy, f, m.bit_speed_index) - 1.0) < 1e-8
    p = poincare_matrix(o.monodromy, f, m.bit_speed_index)
    assert p.shape == (m.n_states - 1, m.n_states - 1)
    eig_m = np.linalg.eigvals(o.monodromy)
    i = int(np.argmin(np.abs(eig_m - 1.0)))
    others = np.delete(eig_m, i)
    assert np.min(np.abs(others - 1.0)) > 1e-2
    assert multiset_close(np.linalg.eigvals(p), others, 1e-8)
    assert multiset_close(o.nontrivial_multipliers, others, 1e-8)
    assert o.stable == bool(np.all(np.abs(o.nontrivial_multipliers) < 1))


def test_projection_keeps_the_critical_multiplier_next_to_the_trivial_one():
    """Near a fold a multiplier approaches 1: with the trivial one computed as 1 + 2e-7 and the critical one at
    1 - 1e-7 (just stable), "remove the eigenvalue closest to 1" removes the critical one and calls the orbit
    unstable; the projection along f removes the trivial one, whatever their distances to 1."""
    rng = np.random.default_rng(3)
    v = rng.normal(size=(3, 3))
    f = v[:, 0]
    section = 2  # omega_l of the paper's rig
    assert abs(f[section]) > 0.1
    mono = v @ np.diag([1 + 2e-7, 1 - 1e-7, 0.4]) @ np.linalg.inv(v)
    closest = np.delete(np.linalg.eigvals(mono), np.argmin(np.abs(np.linalg.eigvals(mono) - 1.0)))
    assert np.max(np.abs(closest)) > 1  # the naive choice: wrongly unstable
    mu = poincare_multipliers(mono, f, section)
    assert multiset_close(mu, [1 - 1e-7, 0.4], 1e-9)
    assert np.all(np.abs(mu) < 1)
    assert trivial_multiplier(mono, f, section) == pytest.approx(1 + 2e-7, abs=1e-12)


def test_poincare_map_refuses_a_flow_tangent_to_the_section():
    f = np.array([1.0, 1.0, 0.0])
    with pytest.raises(ShootingError, match="tangent"):
        poincare_matrix(np.eye(3), f, 2)

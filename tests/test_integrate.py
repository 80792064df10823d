"""Event-driven integration of the inclusion: physics of the 2 V case, agreement with the switch model,
convergence, energy balance."""

import numpy as np
import pytest

from drillnes import IntegrationError, preset, simulate
from drillnes.energy import energy_budget
from drillnes.equilibria import equilibrium, slipping_equilibrium_speed
from drillnes.steady import classify


def test_2v_without_nes_is_a_stick_slip_limit_cycle(stick_slip_2v):
    tr = stick_slip_2v
    s = classify(tr)
    assert s.kind == "periodic" and s.multiplicity == 1
    assert s.wl_min == 0.0 and s.stick_fraction > 0.1
    # The lower disc sticks once in every period of the tail, and omega_l is exactly zero while stuck.
    ev = tr.events
    stick_times = ev.t[(ev.disc == 1) & (ev.new_mode == 0) & (ev.t > s.tail_start)]
    gaps = np.diff(stick_times)
    assert np.allclose(gaps, s.period, rtol=1e-6)
    stuck = tr.modes[1] == 0
    assert np.all(tr.y[2][stuck] == 0.0)
    # The upper disc never stops at 2 V.
    assert np.all(tr.modes[0][tr.t > 1.0] == 1)


def test_2v_with_nes_set1_ends_on_the_equilibrium(nes_set1_2v):
    tr = nes_set1_2v
    s = classify(tr)
    assert s.kind == "equilibrium"
    eq = equilibrium(tr.model, 2.0)
    # Primary states converge exactly; alpha_a creeps algebraically towards 0 (cubic spring, no linear term).
    assert np.allclose(tr.final_state[:3], eq.state[:3], rtol=0, atol=1e-6)
    assert abs(tr.final_state[3]) < 0.1 and abs(tr.final_state[3]) > 1e-3


def test_low_voltage_transition_to_equilibrium_fig9b():
    tr = simulate(preset(), 0.16, 200.0)
    s = classify(tr)
    assert s.kind == "equilibrium"
    assert tr.final_state[2] == pytest.approx(slipping_equilibrium_speed(preset(), 0.16), abs=1e-6)


def test_below_u_e_the_stuck_equilibrium_set_holds_and_attracts():
    m = preset()
    eq = equilibrium(m, 0.1)
    assert eq.stuck
    lo, hi = eq.alpha_range
    # Inside the set both static frictions hold: nothing moves at all.
    tr = simulate(m, 0.1, 50.0, x0=[0.5 * (lo + hi), 0.0, 0.0])
    assert np.all(tr.y == tr.y[:, :1]) and np.all(tr.modes == 0)
    # From rest the upper disc slips (k_m u_c > T_su) and creeps onto the set's end alpha = hi, where its
    # friction is exactly T_su: the approach is exponential (slow eigenvalue), not in finite time.
    tr = simulate(m, 0.1, 800.0)
    assert classify(tr).kind == "equilibrium"
    assert tr.final_state[0] == pytest.approx(hi, abs=1e-6)
    creeping = tr.y[1][(tr.t > 5.0) & (tr.y[1] > 1e-8)]  # below ~atol the speed is solver noise
    assert np.all(np.diff(creeping) < 0)


def test_event_and_switch_models_agree_on_the_limit_cycle(stick_slip_2v):
    ref = classify(stick_slip_2v)
    sw = simulate(preset(), 2.0, 400.0, method="switch", eta=1e-5)
    s = classify(sw)
    assert s.kind == "periodic"
    assert s.period == pytest.approx(ref.period, rel=1e-3)
    assert s.wl_max == pytest.approx(ref.wl_max, rel=1e-3)
    # Shrinking the band moves the switch model towards the exact solution.
    coarse = classify(simulate(preset(), 2.0, 400.0, method="switch", eta=1e-2))
    assert abs(s.period - ref.period) < abs(coarse.period - ref.period)


def test_event_driven_convergence_order():
    """Error of the period and max omega_l against a very tight run: decreasing with the tolerance, roughly
    proportional to it, and of high order in the number of steps (exact event location keeps the
    5th-order method's order; a missed or badly located switch would drop it to 1)."""
    m = preset()
    ref = simulate(m, 2.0, 200.0, rtol=1e-13, atol=1e-15)
    rs = classify(ref)
    tols = [1e-6, 1e-7, 1e-8, 1e-9]
    errs, steps = [], []
    for tol in tols:
        tr = simulate(m, 2.0, 200.0, rtol=tol, atol=tol * 1e-2)
        s = classify(tr)
        errs.append(max(abs(s.period - rs.period) / rs.period, abs(s.wl_max - rs.wl_max) / rs.wl_max))
        steps.append(tr.stats["steps"])
    errs, steps = np.array(errs), np.array(steps)
    assert np.all(np.diff(errs) < 0)
    tol_order = np.polyfit(np.log(tols), np.log(errs), 1)[0]
    step_order = -np.polyfit(np.log(steps), np.log(errs), 1)[0]
    assert tol_order > 0.8
    assert step_order > 4.0


@pytest.mark.parametrize("nes", [None, "set1", "set2"])
def test_energy_balance_closes(nes):
    tr = simulate(preset(nes=nes), 2.0, 200.0, rtol=1e-11, atol=1e-13)
    b = energy_budget(tr)
    assert b.relative_residual < 1e-6
    # Dissipation is non-negative and the motor does positive work.
    assert b.motor_work[-1] > 0
    for q in (b.upper_friction, b.lower_friction, b.damper):
        assert np.all(np.diff(q) >= -1e-12)
    if nes:
        assert b.nes_dissipated_share > 0


def test_energy_balance_improves_with_tolerance():
    m = preset(nes="set1")
    loose = energy_budget(simulate(m, 2.0, 100.0, rtol=1e-6, atol=1e-8)).relative_residual
    tight = energy_budget(simulate(m, 2.0, 100.0, rtol=1e-11, atol=1e-13)).relative_residual
    assert tight < loose / 100


def test_modes_switch_independently_with_upper_disc_stick():
    """At 0.3 V with a large twist the upper disc starts stuck; both discs must be handled, and the sampled speed of a stuck disc
    is exactly zero."""
    tr = simulate(preset(), 0.3, 60.0, x0=[-15.0, 0.0, 0.0])
    for d in (0, 1):
        stuck = tr.modes[d] == 0
        assert np.all(tr.y[1 + d][stuck] == 0.0)
    assert set(np.unique(tr.events.disc)) == {0, 1}


def test_non_terminating_runs_stop_with_a_clear_error():
    with pytest.raises(IntegrationError, match=r"maximum number of steps reached at t = .* state ="):
        simulate(preset(), 2.0, 100.0, max_steps=50)
    tr = simulate(preset(), 2.0, 100.0, max_steps=50, raise_on_failure=False)
    assert not tr.success and tr.t_final < 100.0


def test_reversal_followed_by_a_quick_stick_is_located_inside_the_step():
    """From alpha = -5, omega_l = 11 rad/s at 2 V the lower disc stops with |T_app| just above T_sl: it reverses
    (slip+ -> slip-), creeps backwards for ~1 ms and sticks. The second event lies inside the first step after
    the reversal, whose event function starts at zero; it must be found there, not at the step's start
    (which would repeat the reversal forever)."""
    tr = simulate(preset(), 2.0, 5.0, x0=[-5.0, 0.0, 11.0], quadratures=False)
    ev = tr.events
    i = int(np.nonzero((ev.disc == 1) & (ev.old_mode == 1) & (ev.new_mode == -1))[0][0])
    assert ev.new_mode[i + 1] == 0 and ev.disc[i + 1] == 1
    assert 1e-4 < ev.t[i + 1] - ev.t[i] < 1e-2
    # During the backward creep the applied torque really exceeded the static limit at the reversal.
    d = preset().drillstring
    assert abs(-d.k_theta * ev.state[i][0]) > d.T_sl

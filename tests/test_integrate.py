"""Event-driven integration of the inclusion: physics of the 2 V case, agreement with the switch model,
convergence, energy balance, events inside a step (grazing), near-tangential and tangential events, regression
pins derived from shooting."""

import numpy as np
import pytest

import paper_laws
from drillnes import IntegrationError, preset, simulate
from drillnes.batch import KIND_CODES, BatchSettings, summarize_trajectory
from drillnes.continuation import ContinuationSettings, PeriodicPoint, Problem, refine_boundary
from drillnes.energy import energy_budget
from drillnes.equilibria import equilibrium, slipping_equilibrium_speed
from drillnes.integrate import SolverSettings, flow_with_monodromy, packed_at, vector_field
from drillnes.periodic import find_periodic_orbit
from drillnes.physics import field as K
from drillnes.steady import classify

LOWER = 1  # the lower disc's node (and contact) on the paper's rig


def test_2v_without_nes_is_a_stick_slip_limit_cycle(stick_slip_2v):
    tr = stick_slip_2v
    s = classify(tr)
    assert s.kind == "periodic" and s.multiplicity == 1
    assert s.bit_min == 0.0 and s.stick_fraction > 0.1
    # The lower disc sticks once in every period of the tail, and omega_l is exactly zero while stuck.
    ev = tr.events
    stick_times = ev.t[(ev.contact == 1) & (ev.new_mode == 0) & (ev.t > s.tail_start)]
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
    assert s.bit_max == pytest.approx(ref.bit_max, rel=1e-3)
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
        errs.append(max(abs(s.period - rs.period) / rs.period, abs(s.bit_max - rs.bit_max) / rs.bit_max))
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
    for q in (*b.contact_friction, b.damper):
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
    assert set(np.unique(tr.events.contact)) == {0, 1}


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
    i = int(np.nonzero((ev.contact == 1) & (ev.old_mode == 1) & (ev.new_mode == -1))[0][0])
    assert ev.new_mode[i + 1] == 0 and ev.contact[i + 1] == 1
    assert 1e-4 < ev.t[i + 1] - ev.t[i] < 1e-2
    # During the backward creep the applied torque really exceeded the static limit at the reversal.
    d = paper_laws.rig_parameters(preset())
    assert abs(-d.k_theta * ev.state[i][0]) > d.T_sl


# ------------------------------------------------------------------------------------------ regression pins


def test_2v_regression_pins_from_shooting(stick_slip_2v, shooting_2v):
    """Regression pins for the 2 V limit cycle without NES (period ~5.0968 s, max omega_l ~8.606 rad/s). The
    reference values are not copied from an earlier output: they are derived here by shooting, which solves
    phi_T(x0) = x0 directly and does not depend on the long simulation's transient. The simulation from rest
    (default tolerances) must land on that orbit to ~1e-9."""
    o = shooting_2v
    assert o.residual < 1e-11 and abs(o.trivial_multiplier - 1.0) < 1e-6
    s = classify(stick_slip_2v)
    # Regression pins: period, max omega_l and stick fraction of the simulated cycle = the shooting values.
    assert s.period == pytest.approx(o.period, rel=1e-9)
    assert s.bit_max == pytest.approx(o.bit_max, rel=1e-8)
    assert s.stick_fraction == pytest.approx(o.stick_fraction, rel=1e-8)
    # Regression pin: the time between consecutive stick onsets of the lower disc is the shooting period.
    ev = stick_slip_2v.events
    onsets = ev.t[(ev.contact == 1) & (ev.new_mode == K.STICK) & (ev.t > s.tail_start)]
    assert np.allclose(np.diff(onsets), o.period, rtol=1e-9, atol=0)
    # Nothing on this orbit is tangential or needs the special event paths.
    st = stick_slip_2v.stats
    assert st["tangential_events"] == 0 and st["surface_exits"] == 0


# ----------------------------------------------------------------------------------- grazing inside a step


@pytest.mark.slow
def test_set1_grazing_point_does_not_depend_on_the_step_limit():
    """The stable stick-slip cycles with NES set 1 end at a grazing (about 1.8047 V): there the stick phase of
    the lower disc shrinks to nothing and the orbit becomes slip-only. Near it omega_l dips through zero for
    microseconds, often with omega_l > 0 at both ends of a solver step; the dip is found from the minimum of
    omega_l inside the step. The grazing point, refined by natural-parameter shooting
    (continuation.refine_boundary), must not depend on the largest step allowed."""
    m = preset(nes="set1")
    o = find_periodic_orbit(m, 1.7, x0=[-4.0, 0.0, 0.0, 0.0, 0.0])
    assert o.stable and o.bit_min == 0.0
    prob = Problem(m, "u")
    found = {}
    for h_max in (np.inf, 0.02, 0.005):
        solver = SolverSettings(rtol=1e-10, atol=1e-12, h_max=h_max)
        flow = flow_with_monodromy(m, 1.7, o.x0, o.period, solver)
        start = PeriodicPoint(
            parameter_value=1.7,
            x0=o.x0,
            period=o.period,
            multipliers=o.multipliers,
            stable=o.stable,
            bit_min=o.bit_min,
            bit_max=o.bit_max,
            stick_signature=(flow.stick_count(0), flow.stick_count(1)),
            newton_iterations=0,
            tangent_param=0.0,
        )
        assert start.stick_signature == (0, 1)
        found[h_max] = refine_boundary(prob, start, +1.0, ContinuationSettings(solver=solver), tol=1e-10)
    u_g = np.array([value for value, _ in found.values()])
    assert u_g.max() - u_g.min() < 1e-7
    assert u_g[0] == pytest.approx(1.8047, abs=1e-4)  # regression pin (criterion 3 edge of set 1)
    # At the edge the stick phase lasts microseconds and, with unlimited steps, is found inside a step.
    lam, edge = found[np.inf]
    tr = simulate(m, lam, edge.period, x0=edge.x0, rtol=1e-10, atol=1e-12, quadratures=False)
    stick = np.nonzero((tr.events.contact == 1) & (tr.events.new_mode == K.STICK))[0]
    assert stick.size == 1 and tr.events.flagged("in_step")[stick[0]]
    assert 0 < tr.events.t[stick[0] + 1] - tr.events.t[stick[0]] < 1e-4
    assert tr.stats["in_step_events"] >= 1


# --------------------------------------------------------- reversals at zero speed followed by an immediate stop

# Initial states (alpha, omega_l; other states 0) of the 2 V basin grids (alpha in linspace(-6, 2, 100), omega_l
# in linspace(0, 10, 100) or linspace(0, 14.2, 100); BatchSettings' solver) that ended in an "event storm" before
# the exit of a mode entered at zero speed was located exactly. In each the lower disc reaches zero speed with
# |T_app| above T_sl by 1e-5 to 1.4e-4 N m: it reverses, creeps backwards for 0.05 to 0.3 ms (at most 3e-9 to
# 3e-7 rad/s fast) and sticks. The set-1 state (1.7575..., 8.6060...) is also what the CLI reproduces.
STORM_STATES = [
    (None, 1.7575757575757578, 8.88888888888889, "periodic"),
    (None, -0.42424242424242387, 10.9010101010101, "periodic"),
    (None, -3.6565656565656566, 11.474747474747474, "periodic"),
    ("set1", 1.7575757575757578, 8.606060606060606, "equilibrium"),
    ("set1", -0.5858585858585856, 12.048484848484847, "equilibrium"),
    ("set1", -1.3131313131313131, 14.056565656565654, "equilibrium"),
]


def _x0(model, alpha, wl):
    x = np.zeros(model.n_states)
    x[0], x[2] = alpha, wl
    return x


@pytest.mark.parametrize("nes, alpha, wl, kind", STORM_STATES)
def test_former_event_storm_states_integrate_and_classify(nes, alpha, wl, kind, shooting_2v):
    m = preset(nes=nes)
    summary = summarize_trajectory(m, 2.0, _x0(m, alpha, wl), BatchSettings(early_stop=False))
    assert summary["kind"] == KIND_CODES[kind]
    assert summarize_trajectory(m, 2.0, _x0(m, alpha, wl), BatchSettings())["kind"] == KIND_CODES[kind]
    if kind == "periodic":
        assert summary["period"] == pytest.approx(shooting_2v.period, rel=1e-6) and summary["bit_min"] == 0.0
    else:
        assert np.allclose(summary["final_state"][:3], equilibrium(m, 2.0).state[:3], atol=1e-5, rtol=0)


@pytest.mark.parametrize("nes, alpha, wl, kind", STORM_STATES)
def test_physics_of_the_reversal_and_stop(nes, alpha, wl, kind):
    """At the troublesome instant: a reversal slip+ -> slip- with |T_app| a hair above T_sl, then slip- -> stick
    (the exit of a mode entered on its surface) after the time the slip- equation predicts. With the excess
    torque e = |T_app| - T_sl at the reversal and r = -d|T_app|/dt, J_l omega_l' = -(e - r t) to leading order,
    so omega_l = -(e t - r t^2 / 2) / J_l: back at zero at t* = 2 e / r, lowest at -e^2 / (2 r J_l). The energy
    balance closes through it."""
    m = preset(nes=nes)
    d = paper_laws.rig_parameters(m)
    _, fpar, ipar = packed_at(m, 2.0)
    n = m.n_states
    solver = BatchSettings().solver
    tr = simulate(m, 2.0, 20.0, x0=_x0(m, alpha, wl), settings=solver)
    ev = tr.events
    exits = np.nonzero(ev.flagged("surface_exit"))[0]
    assert exits.size == 1 and tr.stats["surface_exits"] == 1 and tr.stats["tangential_events"] == 0
    j = int(exits[0])
    i = j - 1
    assert (ev.contact[i], ev.old_mode[i], ev.new_mode[i]) == (1, K.SLIP_POS, K.SLIP_NEG)
    assert (ev.contact[j], ev.old_mode[j], ev.new_mode[j]) == (1, K.SLIP_NEG, K.STICK)
    x_rev = ev.state[i][:n]
    t_app = K.applied_torque(LOWER, x_rev, fpar, ipar)
    e = abs(t_app) - d.T_sl
    assert t_app < 0 and 0 < e < 1e-3 * d.T_sl
    # r = dT_app/dt along the slip- field at the reversal (|T_app| = -T_app decreases).
    upper = K.SLIP_POS if x_rev[1] > 0 else K.STICK
    f = vector_field(m, 2.0, x_rev, (upper, K.SLIP_NEG))
    r = -d.k_theta * f[0]
    if n == 5:
        r += 3 * m.absorbers[0].k_nl * x_rev[3] ** 2 * f[3] + m.absorbers[0].c * (f[4] - f[2])
    assert r > 0
    assert ev.t[j] - ev.t[i] == pytest.approx(2 * e / r, rel=1e-3)
    # The speed during the backward creep: negative throughout, as deep as predicted.
    ts = np.linspace(ev.t[i], ev.t[j], 41)[1:-1]
    creep = simulate(m, 2.0, 20.0, x0=_x0(m, alpha, wl), t_eval=ts, settings=solver, quadratures=False)
    assert np.array_equal(creep.events.t, ev.t)  # sampling does not change the steps
    assert np.all(creep.y[2] < 0) and np.all(creep.modes[1] == K.SLIP_NEG)
    assert creep.y[2].min() == pytest.approx(-(e**2) / (2 * r * d.J_l), rel=1e-3)
    # Stuck afterwards, within the static limit, until |T_app| reaches it again.
    assert abs(K.applied_torque(LOWER, ev.state[j][:n], fpar, ipar)) <= d.T_sl
    k = j + 1
    assert (ev.contact[k], ev.old_mode[k]) == (1, K.STICK)
    assert abs(K.applied_torque(LOWER, ev.state[k][:n], fpar, ipar)) == pytest.approx(d.T_sl, rel=1e-9)
    # Energy balance through the episode (motor work = dissipation + stored energy).
    assert energy_budget(tr).relative_residual < 1e-8


def test_cli_reproduction_of_the_event_storm_runs_to_the_end():
    """drillnes simulate --u 2 --nes set1 --x0 1.7575757575757578,0,8.606060606060606,0,0 --t-end 300 (default
    solver settings) stopped at t = 0.80 s with an event storm; it must reach t_end and settle on the
    equilibrium."""
    tr = simulate(preset(nes="set1"), 2.0, 300.0, x0=[1.7575757575757578, 0, 8.606060606060606, 0, 0])
    assert tr.success and classify(tr).kind == "equilibrium"
    assert tr.stats["surface_exits"] == 1


# ----------------------------------------------------------------------------------------- tangential events


def _on_the_stick_limit(model, u_c):
    """State at rest with the lower disc stuck exactly on its (margined) static limit. The upper disc starts to
    slip, so d|T_app,l|/dt = k_theta omega_u is 0 at t = 0 and then grows: the stick boundary is reached
    tangentially (grad(g)^T f = 0 exactly) and left at once."""
    _, fpar, ipar = packed_at(model, u_c)
    n = model.n_states
    a = -paper_laws.rig_parameters(model).T_sl * (1 + K.STICK_MARGIN) / paper_laws.rig_parameters(model).k_theta
    for _ in range(200):
        x = np.zeros(n)
        x[0] = a
        g = K.event_value(LOWER, K.STICK, x, fpar, ipar)
        if g == 0.0:
            return x
        a = np.nextafter(a, -np.inf if g > 0 else np.inf)
    raise AssertionError("no alpha on the stick limit")


@pytest.mark.parametrize("nes", [None, "set1"])
def test_tangential_stick_exit_is_reported_and_integrated_through(nes):
    m = preset(nes=nes)
    d = paper_laws.rig_parameters(m)
    x0 = _on_the_stick_limit(m, 2.0)
    ts = np.array([0.0, 1e-3, 2e-3])
    tr = simulate(m, 2.0, 0.5, x0=x0, t_eval=ts, rtol=1e-11, atol=1e-14)
    ev = tr.events
    assert tr.success and tr.stats["tangential_events"] == 1 and list(tr.tangential_t) == [0.0]
    assert ev.tangential[0] and ev.cosine[0] == 0.0 and ev.t[0] == 0.0
    assert (ev.contact[0], ev.old_mode[0], ev.new_mode[0]) == (1, K.STICK, K.SLIP_POS)
    assert "tangential" in ev.describe(0) and not ev.tangential[1:].any()
    # No spurious event at the upper disc, which starts to slip from rest at t = 0.
    assert not np.any((ev.contact == 0) & (ev.t == 0.0))
    # Leading order: J_l omega_l''' = d^2 T_app/dt^2 = k_theta omega_u'(0), omega_l = k_theta omega_u'(0) t^3 / (6 J_l).
    wu_dot = (d.k_m * 2.0 + d.k_theta * x0[0] - d.T_su) / d.J_u
    expected = d.k_theta * wu_dot * ts[1:] ** 3 / (6 * d.J_l)
    assert np.allclose(tr.y[2][1:], expected, rtol=5e-3, atol=0)
    # The monodromy cannot take a saltation matrix there: reported, not skipped silently.
    flow = flow_with_monodromy(m, 2.0, x0, 0.5)
    assert list(flow.tangential_t) == [0.0] and list(flow.no_saltation_t) == [0.0]
    assert flow.stats["tangential_events"] == 1


def test_dense_bounds_enclose_the_continuous_extension():
    """The Bernstein coefficients of the dense output's quartic enclose it on the whole step: the kernel skips
    a slipping node's dip on that guarantee."""
    import numpy as np

    from drillnes.solvers.dopri5 import dense, dense_bounds

    rng = np.random.default_rng(7)
    theta = np.linspace(0.0, 1.0, 401)
    out = np.empty(3)
    for _ in range(200):
        x, k, h = rng.normal(size=3), rng.normal(size=(7, 3)) * rng.uniform(0.1, 10), rng.uniform(1e-3, 1.0)
        values = np.empty((theta.size, 3))
        for j, th in enumerate(theta):
            dense(x, h, k, th, 3, out)
            values[j] = out
        for i in range(3):
            lo, hi = dense_bounds(x, h, k, i)
            assert lo <= values[:, i].min() + 1e-12 and values[:, i].max() <= hi + 1e-12


def test_the_run_loop_enlarges_full_buffers_without_changing_a_step():
    """From rest at 2 V the rig sticks and slips: many more events and monitor records in 60 s than buffers of 4
    hold. The run loop enlarges them as they fill, and the run is the one made with room for everything."""
    from drillnes.integrate import kernel_settings, new_buffers
    from drillnes.solvers import kernel
    from drillnes.solvers.run import run

    chain, fpar, ipar = packed_at(preset(), 2.0)
    ks = kernel_settings(fpar, ipar, SolverSettings(), 0.5, kernel.EXT_NONE, chain.bit_speed_index)
    t_eval = np.linspace(0.0, 60.0, 601)
    runs = []
    for capacity in (4, 4096):
        x = np.zeros(chain.n_states)
        modes = np.zeros(len(chain.contact_nodes), dtype=np.int64)
        K.initial_modes(x, fpar, ipar, modes)
        start = kernel.Cursor(0.0, 0.0, 0, 0, 0)
        buffers = new_buffers(t_eval, x.size, modes.size, capacity)
        status, cursor, fields = run(fpar, ipar, ks, x, modes, 60.0, np.inf, start, buffers)
        runs.append((status, kernel.Cursor(*cursor), kernel.Buffers(*fields), x))
    (status, cursor, grown, x), (status_roomy, cursor_roomy, roomy, x_roomy) = runs
    assert status == status_roomy == kernel.DONE and cursor == cursor_roomy
    assert cursor.i_ev > 4 and cursor.i_mon > 4 and grown.ev_t.size >= cursor.i_ev
    np.testing.assert_array_equal(x, x_roomy)
    np.testing.assert_array_equal(grown.out_y, roomy.out_y)
    # The same steps, rejections and events; each resumption evaluates the field once more at its start.
    rhs = kernel.C_RHS
    np.testing.assert_array_equal(np.delete(grown.counters, rhs), np.delete(roomy.counters, rhs))
    assert roomy.counters[rhs] < grown.counters[rhs] <= roomy.counters[rhs] + 16
    for name in ("ev_t", "ev_contact", "ev_to", "ev_x", "ev_flag"):
        np.testing.assert_array_equal(getattr(grown, name)[: cursor.i_ev], getattr(roomy, name)[: cursor.i_ev])
    for name in ("mon_t", "mon_kind", "mon_x"):
        np.testing.assert_array_equal(getattr(grown, name)[: cursor.i_mon], getattr(roomy, name)[: cursor.i_mon])


@pytest.mark.parametrize("ends", [(0.0, 2.0), (2.0, 0.0)])
def test_the_root_finder_brackets_a_zero_to_its_tolerance_from_either_end(ends):
    """Illinois regula falsi (drillnes.physics.roots through balance.bracketed_root) on w**3 - 2, whose one
    zero is the cube root of 2, narrows the bracket to tol (1 + |w|) whichever end comes first; a zero at an
    end is that end."""
    from drillnes.physics.balance import bracketed_root

    root = bracketed_root(lambda w: w**3 - 2.0, *ends)
    assert abs(root - 2.0 ** (1.0 / 3.0)) <= 2 * 1e-15 * (1.0 + 2.0)
    assert bracketed_root(lambda w: w - 1.0, 1.0, 3.0) == 1.0

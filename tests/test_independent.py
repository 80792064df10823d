"""drillnes against an independent integrator: a plain scipy ``solve_ivp`` event-restart implementation written
here, from the paper's equations, and sharing no code with drillnes (only the parameter values of Table 2 / 7
are taken from the presets of ``drillnes.physics.presets``).

Eq. (12) of Viguie et al. (2009), with the erratum (the upper-disc friction acts at omega_u = omega_l - alpha'),

    J_u (omega_l' - alpha'') - k_theta alpha + T_fu(omega_l - alpha') = k_m u
    J_l omega_l' + k_theta alpha - k_nl alpha_a^3 - c_a alpha_a' + T_fl(omega_l) = 0
    J_add (alpha_a'' + omega_l') + k_nl alpha_a^3 + c_a alpha_a' = 0,

is integrated as a first-order system in the disc speeds, omega_u = omega_l - alpha' and
omega_a = omega_l + alpha_a' (in the paper's own coordinates a stuck upper disc's speed would be the difference
omega_l - alpha' of two large numbers, too coarse to start a slip from rest), so J_u omega_u' = k_m u +
k_theta alpha - T_fu(omega_u) and J_add omega_a' = -k_nl alpha_a^3 - c_a (omega_a - omega_l). Friction laws: Eqs.
(2)-(5). Stick/slip logic: a stuck disc has zero acceleration and its friction equals the applied torque; it
leaves stick when the applied torque reaches the static limit; a slipping disc whose speed reaches zero sticks if
the applied torque is within the static limit, else it reverses. Every switch is a terminal event of
``solve_ivp`` (DOP853), and the integration restarts in the new modes.

The switch model (Leine; drillnes ``method="switch"``) is re-implemented the same way, with the band edges
|omega| = eta and the static limit inside the band as located events (drillnes' kernel does not locate them:
its step-size control resolves them).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import paper_laws
from drillnes import preset, simulate

STICK, POS, NEG, TRANSITION = 0, 1, -1, 2
# The reference sticks a disc at zero speed when |T_app| <= T_s (1 + MARGIN) and lets it leave stick when |T_app|
# reaches T_s (1 + MARGIN). Without a margin the exit point, located by root finding, may lie on the stuck side
# of |T_app| = T_s, where the new slip mode decelerates at once and the exit repeats forever.
MARGIN = 1e-10


class Reference:
    """Event-restart integration of the inclusion (``switch=False``) or of the switch model (``switch=True``)."""

    def __init__(self, model, u, switch=False, eta=1e-5, push=100.0):
        d = paper_laws.rig_parameters(model)
        self.u = float(u)
        self.J_u, self.J_l = d.J_u, d.J_l
        self.k_m, self.k_theta = d.k_m, d.k_theta
        self.T_su, self.b_u = d.T_su, d.b_u
        self.T_sl, self.T_cbl, self.omega_sl, self.delta_sl, self.b_l = (d.T_sl, d.T_cbl, d.omega_sl, d.delta_sl, d.b_l)
        self.nes = bool(model.absorbers)
        if self.nes:
            self.k_nl, self.J_add, self.c_a = d.k_nl, d.J_add, d.c_a
        self.switch, self.eta, self.push = switch, eta, push

    @staticmethod
    def speed(disc, y):
        return y[1 + disc]

    # --- friction laws (Eqs. 2-5) and torques ---------------------------------------------------------------
    def static_limit(self, disc):
        return self.T_su if disc == 0 else self.T_sl  # T_cl(0) = T_sl

    def slip_friction(self, disc, s, w):
        """s * T_c(|w|), written with |w| = s * w (exact inside the mode, s w >= 0, and smooth a little past
        w = 0 for the solver's trial stages)."""
        if disc == 0:
            return s * self.T_su + self.b_u * w
        stribeck = math.exp(-(abs(w / self.omega_sl) ** self.delta_sl))
        return s * (self.T_cbl + (self.T_sl - self.T_cbl) * stribeck) + self.b_l * w

    def applied(self, disc, y):
        """Torque on a disc from everything but its own friction."""
        if disc == 0:
            return self.k_m * self.u + self.k_theta * y[0]
        t = -self.k_theta * y[0]
        if self.nes:
            t += self.k_nl * y[3] ** 3 + self.c_a * (y[4] - y[2])
        return t

    def friction(self, disc, mode, y):
        w = self.speed(disc, y)
        t_app = self.applied(disc, y)
        if not self.switch:
            return t_app if mode == STICK else self.slip_friction(disc, mode, w)
        if mode == STICK:
            return t_app + (self.J_u if disc == 0 else self.J_l) * self.push * w
        if mode == TRANSITION:
            return math.copysign(self.static_limit(disc), t_app)
        return self.slip_friction(disc, mode, w)

    # --- vector field (Eq. 12 in the disc speeds) ----------------------------------------------------------
    def field(self, modes):
        stuck_u = modes[0] == STICK and not self.switch
        stuck_l = modes[1] == STICK and not self.switch

        def f(t, y):
            wu_dot = (
                0.0 if stuck_u else (self.k_m * self.u + self.k_theta * y[0] - self.friction(0, modes[0], y)) / self.J_u
            )
            wl_dot = 0.0 if stuck_l else (self.applied(1, y) - self.friction(1, modes[1], y)) / self.J_l
            out = [y[2] - y[1], wu_dot, wl_dot]
            if self.nes:
                rel = y[4] - y[2]
                out += [rel, -(self.k_nl * y[3] ** 3 + self.c_a * rel) / self.J_add]
            return out

        return f

    # --- modes and events ---------------------------------------------------------------------------------
    def mode_at_zero(self, disc, y):
        t = self.applied(disc, y)
        if abs(t) <= self.static_limit(disc) * (1 + MARGIN):
            return STICK
        return POS if t > 0 else NEG

    def initial_mode(self, disc, y):
        w = self.speed(disc, y)
        if self.switch:
            if w > self.eta:
                return POS
            if w < -self.eta:
                return NEG
            return STICK if abs(self.applied(disc, y)) <= self.static_limit(disc) else TRANSITION
        if w != 0:
            return POS if w > 0 else NEG
        return self.mode_at_zero(disc, y)

    def events(self, disc, mode):
        """Event functions, positive inside the mode, for its exits (all with direction -1)."""
        ts = self.static_limit(disc)
        if not self.switch:
            if mode == STICK:
                fs = [lambda t, y: ts * (1 + MARGIN) - abs(self.applied(disc, y))]
            else:
                fs = [lambda t, y: mode * self.speed(disc, y)]
        elif mode in (POS, NEG):
            fs = [lambda t, y: mode * self.speed(disc, y) - self.eta]
        elif mode == STICK:
            fs = [lambda t, y: ts - abs(self.applied(disc, y))]
        else:
            fs = [lambda t, y: self.eta - abs(self.speed(disc, y)), lambda t, y: abs(self.applied(disc, y)) - ts]
        for g in fs:
            g.terminal = True
            g.direction = -1
        return fs

    def switch_band(self, disc, mode, which, y):
        """New mode of the switch model after exit ``which`` of ``mode``."""
        if mode in (POS, NEG):
            return STICK if abs(self.applied(disc, y)) <= self.static_limit(disc) else TRANSITION
        if mode == STICK:
            return TRANSITION
        if which == 0:
            return POS if self.speed(disc, y) > 0 else NEG
        return STICK

    # --- the integration ----------------------------------------------------------------------------------
    def run(self, x0, t_end, t_eval, rtol=1e-12, atol=1e-14, max_step=0.5, max_segments=100_000):
        y = np.array(x0, dtype=float)
        modes = [self.initial_mode(0, y), self.initial_mode(1, y)]
        t = 0.0
        t_eval = np.asarray(t_eval, dtype=float)
        ys, ms, i = np.empty((y.size, t_eval.size)), np.empty((2, t_eval.size), dtype=int), 0
        ev_t, ev_disc, ev_from, ev_to = [], [], [], []
        for _ in range(max_segments):
            evs, owner = [], []
            for d in (0, 1):
                for k, g in enumerate(self.events(d, modes[d])):
                    evs.append(g)
                    owner.append((d, k))
            sol = solve_ivp(
                self.field(tuple(modes)),
                (t, t_end),
                y,
                method="DOP853",
                rtol=rtol,
                atol=atol,
                events=evs,
                dense_output=True,
                first_step=1e-9,
                max_step=max_step,
            )
            if sol.status < 0:
                raise RuntimeError(f"solve_ivp failed at t = {sol.t[-1]}: {sol.message}")
            t_new = sol.t[-1]
            while i < t_eval.size and t_eval[i] <= t_new:
                ys[:, i] = sol.sol(t_eval[i])
                ms[:, i] = modes
                i += 1
            t, y = t_new, sol.y[:, -1].copy()
            if sol.status == 0:
                break
            hit = [owner[j] for j in range(len(evs)) if sol.t_events[j].size and sol.t_events[j][-1] == t]
            for d, which in hit:
                old = modes[d]
                if self.switch:
                    new = self.switch_band(d, old, which, y)
                elif old == STICK:
                    new = POS if self.applied(d, y) > 0 else NEG
                else:
                    y[1 + d] = 0.0
                    new = self.mode_at_zero(d, y)
                modes[d] = new
                ev_t.append(t)
                ev_disc.append(d)
                ev_from.append(old)
                ev_to.append(new)
        else:
            raise RuntimeError(f"too many segments (Zeno?) at t = {t}")
        return {
            "t": t_eval[:i],
            "x": ys[:, :i],
            "modes": ms[:, :i],
            "ev_t": np.array(ev_t),
            "ev_disc": np.array(ev_disc, dtype=int),
            "ev_from": np.array(ev_from, dtype=int),
            "ev_to": np.array(ev_to, dtype=int),
        }


# --------------------------------------------------------------------------------------------------- helpers


def _x0(model, alpha, omega_u=0.0, omega_l=0.0):
    x = np.zeros(model.n_states)
    x[:3] = alpha, omega_u, omega_l
    return x


def _compare(model, u, x0, t_end, n_samples=201, method="event", eta=1e-5, push=100.0, **ref_options):
    """drillnes (rtol 1e-12) and the reference on the same samples; returns both and the largest discrepancy
    of each state over the samples."""
    ts = np.linspace(0.0, t_end, n_samples)
    switch = method == "switch"
    ref = Reference(model, u, switch=switch, eta=eta, push=push).run(x0, t_end, ts, **ref_options)
    tr = simulate(
        model, u, t_end, x0=x0, t_eval=ts, rtol=1e-12, atol=1e-14, quadratures=False, method=method, eta=eta, push=push
    )
    assert tr.success and ref["t"].size == ts.size
    return tr, ref, np.abs(tr.y - ref["x"]).max(axis=1)


def _assert_same_events(tr, ref, t_tol):
    ev = tr.events
    got = list(zip(ev.contact.tolist(), ev.old_mode.tolist(), ev.new_mode.tolist()))
    want = list(zip(ref["ev_disc"].tolist(), ref["ev_from"].tolist(), ref["ev_to"].tolist()))
    assert got == want
    if len(got):
        assert np.max(np.abs(ev.t - ref["ev_t"])) < t_tol


# ---------------------------------------------------------------------------------- event-driven method

# (label, NES, u_c, alpha(0), omega_u(0), omega_l(0), t_end, what the case must visit)
EVENT_CASES = [
    ("lower disc sticks: 2 V stick-slip from rest", None, 2.0, 0.0, 0.0, 0.0, 20.0, {"lower_stuck"}),
    ("lower disc sticks: 2 V stick-slip from rest", "set1", 2.0, 0.0, 0.0, 0.0, 20.0, {"lower_stuck"}),
    (
        "upper disc stuck, lower disc slips both ways",
        None,
        0.3,
        -15.0,
        0.0,
        0.0,
        30.0,
        {"upper_stuck", "lower_negative", "lower_stuck"},
    ),
    (
        "upper disc stuck, lower disc slips both ways",
        "set1",
        0.3,
        -15.0,
        0.0,
        0.0,
        30.0,
        {"upper_stuck", "lower_negative", "lower_stuck"},
    ),
    (
        "both discs slip backwards, both stick",
        None,
        0.0,
        -8.0,
        0.0,
        0.0,
        20.0,
        {"upper_negative", "upper_stuck", "lower_negative", "lower_stuck", "both_stuck"},
    ),
    (
        "upper disc slips backwards, both stick",
        "set1",
        0.0,
        -8.0,
        0.0,
        0.0,
        20.0,
        {"upper_negative", "upper_stuck", "lower_stuck", "both_stuck"},
    ),
    (
        "reversal 2e-5 N m above T_sl, creep, stop",
        None,
        2.0,
        1.7575757575757578,
        0.0,
        8.88888888888889,
        3.0,
        {"lower_negative", "lower_stuck"},
    ),
    (
        "reversal 1e-5 N m above T_sl, creep, stop",
        "set1",
        2.0,
        1.7575757575757578,
        0.0,
        8.606060606060606,
        3.0,
        {"lower_negative", "lower_stuck"},
    ),
]


def _visited(ref_modes, tr):
    seen = set()
    mu, ml = ref_modes
    if np.any(mu == STICK):
        seen.add("upper_stuck")
    if np.any(ml == STICK):
        seen.add("lower_stuck")
    if np.any((mu == STICK) & (ml == STICK)):
        seen.add("both_stuck")
    if np.any(mu == NEG) or np.any(tr.events.new_mode[tr.events.contact == 0] == NEG):
        seen.add("upper_negative")
    if np.any(ml == NEG) or np.any(tr.events.new_mode[tr.events.contact == 1] == NEG):
        seen.add("lower_negative")
    return seen


@pytest.mark.parametrize(
    "label, nes, u, alpha, wu, wl, t_end, visits",
    EVENT_CASES,
    ids=[f"{c[0]} ({c[1] or 'no NES'})" for c in EVENT_CASES],
)
def test_event_driven_method_matches_the_reference(label, nes, u, alpha, wu, wl, t_end, visits):
    m = preset(nes=nes)
    tr, ref, err = _compare(m, u, _x0(m, alpha, wu, wl), t_end)
    assert visits <= _visited(ref["modes"], tr)
    _assert_same_events(tr, ref, 1e-9)
    assert np.all(err < 1e-9), err
    # Sampled modes agree (drillnes codes: 0 stick, +1/-1 slip, the same as the reference's).
    assert np.array_equal(tr.modes, ref["modes"])
    # A stuck disc's speed is exactly zero in both.
    for d in (0, 1):
        stuck = ref["modes"][d] == STICK
        assert np.all(tr.y[1 + d][stuck] == 0.0) and np.all(ref["x"][1 + d][stuck] == 0.0)


# ---------------------------------------------------------------------------- grazing inside a solver step


def _grazing_start(model, u, disc, depth):
    """Initial state from which disc ``disc`` (slipping forwards at 1e-4 rad/s, with the other disc fast)
    decelerates, turns round and, were it to keep slipping, would dip to -``depth`` rad/s for a few tens of
    microseconds: found by Brent's method on the alpha(0) of a fixed-mode slip+ integration (no events)."""
    from scipy.optimize import brentq, minimize_scalar

    ref = Reference(model, u)
    f = ref.field((POS, POS))
    d = paper_laws.rig_parameters(model)
    if disc == 0:  # the upper disc slows down while the twist grows (omega_l > omega_u)
        base = lambda a: _x0(model, a, 1e-4, 5.0)
        drive = lambda a: d.k_m * u + d.k_theta * a - d.T_su
    else:  # the lower disc slows down while the twist shrinks (omega_u > omega_l)
        base = lambda a: _x0(model, a, 3.5, 1e-4)
        drive = lambda a: -d.k_theta * a - d.T_sl
    t_end = 0.05

    def lowest(a):
        s = solve_ivp(f, (0.0, t_end), base(a), method="DOP853", rtol=1e-13, atol=1e-16, dense_output=True)
        tt = np.linspace(0.0, t_end, 2001)
        k = int(np.argmin(s.sol(tt)[1 + disc]))
        r = minimize_scalar(
            lambda t: s.sol(t)[1 + disc],
            bounds=(tt[max(k - 1, 0)], tt[min(k + 1, 2000)]),
            method="bounded",
            options={"xatol": 1e-13},
        )
        return r.fun

    # alpha where the initial deceleration is 0.012 rad/s^2 times the inertia, then refined to the depth.
    a0 = brentq(lambda a: drive(a) + 0.012 * (d.J_u if disc == 0 else d.J_l), -60.0, 60.0)
    lo, hi = a0 - 0.2, a0 + 0.2
    a = brentq(lambda a: lowest(a) + depth, lo, hi, xtol=1e-15)
    return base(a)


@pytest.mark.parametrize("nes", [None, "set1"])
@pytest.mark.parametrize("disc", [0, 1], ids=["upper", "lower"])
def test_shallow_dip_through_zero_inside_a_step_matches_the_reference(disc, nes):
    """A speed dipping 1e-9 rad/s below zero for ~50 us: drillnes (default step control, no step limit) finds
    the stop from the speed's minimum inside a step (flag in_step); the reference, with steps of at most
    1e-5 s, finds it by an ordinary sign change. Same events at the same times."""
    m = preset(nes=nes)
    u = 0.0 if disc == 0 else 2.0
    x0 = _grazing_start(m, u, disc, 1e-9)
    tr, ref, err = _compare(m, u, x0, 0.05, max_step=1e-5)
    ev = tr.events
    first = np.nonzero(ev.contact == disc)[0][:2]
    assert [(ev.old_mode[i], ev.new_mode[i]) for i in first] == [(POS, STICK), (STICK, POS)]
    assert ev.flagged("in_step")[first[0]]
    _assert_same_events(tr, ref, 1e-9)
    assert np.all(err < 1e-9), err


# -------------------------------------------------------------------------------------------- switch model

SWITCH_CASES = [
    (None, 2.0, 0.0, 20.0, 1e-5),
    ("set1", 2.0, 0.0, 20.0, 1e-5),
    (None, 2.0, 0.0, 20.0, 1e-2),  # a wide band: the stick phase is visibly the switch model's
    (None, 0.3, -15.0, 30.0, 1e-5),
    ("set1", 0.3, -15.0, 30.0, 1e-5),
    (None, 0.0, -8.0, 20.0, 1e-5),
]


@pytest.mark.parametrize("nes, u, alpha, t_end, eta", SWITCH_CASES)
def test_switch_model_matches_the_reference(nes, u, alpha, t_end, eta):
    """drillnes' switch model (no event location: its step-size control resolves the band edges) against the
    reference's switch model with the band edges and the static limit inside the band located as events."""
    m = preset(nes=nes)
    # The reference's steps are held to 0.05 s: with its default 0.5 s DOP853 (scipy 1.17) strays up to 3e-9 from
    # a reference of tighter tolerances in the NES cases, drillnes 4e-11 (the reference is the one to tighten).
    tr, ref, err = _compare(m, u, _x0(m, alpha), t_end, method="switch", eta=eta, push=100.0, max_step=0.05)
    assert np.any(ref["modes"] == STICK)  # the band's stick region is visited ...
    assert np.any(ref["ev_to"] == TRANSITION)  # ... and its transition region
    assert np.all(err < 5e-10), err
    # Modes at the samples: drillnes reports a transition as the sign of the applied torque.
    want = ref["modes"].copy()
    for d in (0, 1):
        tr_ = want[d] == TRANSITION
        if np.any(tr_):
            r = Reference(m, u)
            want[d][tr_] = [POS if r.applied(d, ref["x"][:, k]) > 0 else NEG for k in np.nonzero(tr_)[0]]
    assert np.array_equal(tr.modes, want)
    # In the band's stick region the speed stays within the band.
    for d in (0, 1):
        stuck = ref["modes"][d] == STICK
        assert np.all(np.abs(tr.y[1 + d][stuck]) <= eta)


def test_stick_limit_grazed_inside_a_step_matches_the_reference():
    """Both discs stuck at 0 V, the NES swinging: the applied torque on the lower disc (spring plus NES) peaks
    1e-7 N m above the static limit for ~13 ms. drillnes finds the exit from the minimum of T_s - |T_app| inside
    a step (flag in_step), the creep at ~1e-8 rad/s, and the stop (the exit of a slip mode entered at zero
    speed, flag surface_exit); the reference (steps of at most 1 ms) finds both by sign changes."""
    from scipy.optimize import brentq, minimize_scalar

    m = preset(nes="set1")
    ref0 = Reference(m, 0.0)
    f = ref0.field((STICK, STICK))
    t_end = 0.6

    def peak(a):
        s = solve_ivp(
            f, (0.0, t_end), [a, 0.0, 0.0, -1.0, 1.0], method="DOP853", rtol=1e-13, atol=1e-16, dense_output=True
        )
        tt = np.linspace(0.0, t_end, 601)
        k = int(np.argmax([ref0.applied(1, s.sol(t)) for t in tt]))
        r = minimize_scalar(
            lambda t: -ref0.applied(1, s.sol(t)),
            bounds=(tt[max(k - 1, 0)], tt[min(k + 1, 600)]),
            method="bounded",
            options={"xatol": 1e-12},
        )
        return -r.fun

    limit = m.parameter("T_sl") * (1 + MARGIN)
    a = brentq(lambda a: peak(a) - limit - 1e-7, -4.5, -3.0, xtol=1e-15)
    x0 = np.array([a, 0.0, 0.0, -1.0, 1.0])
    assert abs(ref0.applied(0, x0)) < m.parameter("T_su") and ref0.applied(1, x0) < limit  # both stuck at t = 0
    tr, ref, err = _compare(m, 0.0, x0, t_end, max_step=1e-3)
    ev = tr.events
    assert [(ev.contact[i], ev.old_mode[i], ev.new_mode[i]) for i in range(len(ev))] == [
        (1, STICK, POS),
        (1, POS, STICK),
    ]
    assert ev.flagged("in_step")[0] and ev.flagged("surface_exit")[1]
    assert 5e-3 < ev.t[1] - ev.t[0] < 5e-2
    assert 0.0 < tr.y[2].max() < 1e-7
    _assert_same_events(tr, ref, 2e-9)
    assert np.all(err < 1e-9), err

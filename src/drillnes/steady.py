"""Classification of the steady state reached by a simulated trajectory.

Kinds:

* ``equilibrium``: over the tail window every primary state (alpha, omega_u, omega_l) varies by less than
  ``eq_tol`` and, with an NES, the NES relative speed |omega_a - omega_l| stays below ``nes_creep_tol``.
  The NES twist alpha_a is *not* required to be constant: the purely cubic spring gives an algebraic,
  overdamped creep alpha_a ~ sqrt(c_a / (2 k_nl t)) that never ends in finite time (the neutral eigenvalue
  of :mod:`drillnes.equilibria`). A stuck lower disc alone is not an equilibrium: the upper disc and the
  twist must be constant as well (so long stick phases of a stick-slip cycle are not misread).
* ``periodic``: successive upward crossings of the Poincare section omega_l = omega_eq (located by the
  integrator) return to the same state within ``period_tol`` (relative to the orbit's size) after m crossings
  (m = 1 for a period-1 orbit, 2 after a period doubling, ...). Reported: period, min/max omega_l over the
  tail (from located extrema, or 0 while the lower disc is stuck), and the fraction of a period the lower disc
  is stuck.
* ``unsettled``: neither yet: the transient has not ended by the end of the run. Recognised when the section
  points still converge (their return distance shrinks by more than ``CONVERGING_FACTOR`` across the tail),
  when a state drifts monotonically through the section points (the NES twist creeping), or when the tail
  holds too few section crossings (fewer than ``COMPLEX_MIN_CROSSINGS``) to judge recurrence. A longer run
  settles it.
* ``complex``: bounded motion whose Poincare section does not repeat: at least ``COMPLEX_MIN_CROSSINGS``
  crossings in the tail, none returning within ``period_tol`` of an earlier one for any multiplicity up to
  ``MAX_MULTIPLICITY``, with no converging trend and no drift: quasi-periodic (a torus after a
  Neimark-Sacker point) or chaotic motion. A longer run does not change it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import numpy.typing as npt
from numba import njit

from .integrate import Trajectory
from .solvers import kernel as K

if TYPE_CHECKING:
    from .integrate import KernelView, System

EQ_TOL = 1e-5  # rad, rad/s: range of alpha, omega_u, omega_l over the tail
NES_CREEP_TOL = 1e-3  # rad/s: |omega_a - omega_l| allowed for the slow cubic creep
PERIOD_TOL = 1e-5  # relative return distance at the section
MAX_MULTIPLICITY = 8  # largest m tried for period-m orbits
TAIL_FRACTION = 0.25
COMPLEX_MIN_CROSSINGS = 30  # section crossings in the tail needed to call a non-repeating motion complex
CONVERGING_FACTOR = 0.5  # return distance shrinking below this share over the tail: still converging
KINDS = ("equilibrium", "periodic", "unsettled", "complex")


@dataclass(frozen=True)
class SteadyState:
    kind: str  # one of KINDS
    wl_min: float  # rad/s, over the tail
    wl_max: float
    period: float | None  # s, when periodic
    stick_fraction: float  # share of the period (or of the tail) with the lower disc stuck
    multiplicity: int | None  # section crossings per period, when periodic
    tail_start: float  # s
    settings: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def bit_contact(traj: Trajectory) -> int | None:
    """Index of the bit's contact (the last node's; the lower disc on the paper's rig), None without one."""
    chain = traj.chain
    return len(chain.contact_nodes) - 1 if chain.nodes[-1].contact is not None else None


def stuck_time(traj: Trajectory, t_a: float, t_b: float) -> float:
    """Time the bit (the lower disc on the paper's rig) spends stuck within [t_a, t_b], from the located
    events (exact); 0 for a bit without a friction contact."""
    c = bit_contact(traj)
    if c is None:
        return 0.0
    ev = traj.events
    mine = ev.contact == c
    times = ev.t[mine]
    new = ev.new_mode[mine]
    # Mode at t_a: last bit event before t_a, or the initial mode.
    before = times <= t_a
    if np.any(before):
        stuck = new[before][-1] == 0
    else:
        stuck = traj.modes[c, 0] == 0 if traj.modes.shape[1] else False
    total = 0.0
    start = t_a if stuck else None
    for t, m in zip(times[~before], new[~before]):
        if t > t_b:
            break
        if m == 0 and start is None:
            start = t
        elif m != 0 and start is not None:
            total += t - start
            start = None
    if start is not None:
        total += t_b - start
    return total


def classify(
    traj: Trajectory,
    tail: float | None = None,
    eq_tol: float = EQ_TOL,
    nes_creep_tol: float = NES_CREEP_TOL,
    period_tol: float = PERIOD_TOL,
) -> SteadyState:
    """Classify the steady state over the tail window ``[t_final - tail, t_final]``
    (default: the last quarter of the run)."""
    t_end = traj.t_final
    t0 = traj.t[0] if traj.t.size else t_end
    if tail is None:
        tail = TAIL_FRACTION * (t_end - t0)
    t_a = t_end - tail
    settings = {"tail": tail, "eq_tol": eq_tol, "nes_creep_tol": nes_creep_tol, "period_tol": period_tol}
    sel = traj.t >= t_a
    y = traj.y[:, sel]
    chain = traj.chain
    bit = chain.bit_speed_index
    wl = y[bit]
    mon = traj.monitors
    stuck_tail = stuck_time(traj, t_a, t_end)

    maxima = mon.max_x[mon.max_t >= t_a, bit]
    minima = mon.min_x[mon.min_t >= t_a, bit]
    wl_max = float(max(np.max(wl) if wl.size else -np.inf, np.max(maxima) if maxima.size else -np.inf))
    wl_min = float(min(np.min(wl) if wl.size else np.inf, np.min(minima) if minima.size else np.inf))
    if stuck_tail > 0:
        wl_min = min(wl_min, 0.0)

    if y.shape[1] >= 2:
        # The string and the drive must stand still; an absorber (a cubic spring has no restoring stiffness at
        # alpha_a = 0) may creep slowly on its node, which is judged by its speed relative to the node.
        n = chain.n_nodes
        angles = [2 * n - 1 + 2 * j for j in range(len(chain.absorbers))]
        primary_range = np.ptp(np.delete(y, angles + [a + 1 for a in angles], axis=0), axis=1)
        creep = max(
            (float(np.max(np.abs(y[a + 1] - y[chain.omega_index(ab.node)]))) for a, ab in zip(angles, chain.absorbers)),
            default=0.0,
        )
        if np.all(primary_range < eq_tol) and creep < nes_creep_tol:
            return SteadyState("equilibrium", wl_min, wl_max, None, stuck_tail / tail, None, t_a, settings)

    ts = mon.section_t[mon.section_t >= t_a]
    xs = mon.section_x[mon.section_t >= t_a]
    if ts.size >= 3:
        scale = np.maximum(np.ptp(y, axis=1), 1e-12)[:, None] if y.shape[1] else 1.0
        for mult in range(1, min(MAX_MULTIPLICITY, ts.size - 1) + 1):
            pairs = min(ts.size - mult, 2 * mult)
            d = (xs[-pairs:] - xs[-pairs - mult : -mult]).T / scale
            if np.max(np.abs(d)) < period_tol:
                periods = ts[-pairs:] - ts[-pairs - mult : -mult]
                period = float(periods[-1])
                stuck = stuck_time(traj, t_end - period, t_end) if period <= tail else stuck_tail
                return SteadyState("periodic", wl_min, wl_max, period, stuck / period, mult, t_a, settings)
    kind = classify_unrecurring(xs, y)
    return SteadyState(kind, wl_min, wl_max, None, stuck_tail / tail if tail > 0 else 0.0, None, t_a, settings)


def drive_torque(traj: Trajectory) -> npt.NDArray[np.float64]:
    """The drive's torque on node 0 along the trajectory [N m] (k_m u, the constant torque, or the PI law)."""
    from .physics import field

    fpar, ipar = traj.chain.with_drive_parameter(traj.u_c).packed()
    out = np.empty(traj.t.size)
    field.drive_torque_series(np.ascontiguousarray(traj.y), fpar, ipar, out)
    return out


def string_summary(traj: Trajectory, tail_start: float) -> dict[str, Any]:
    """What a drilling engineer reads off a run: the drive torque [N m] (``max``, ``min`` over the whole run,
    ``mean_tail`` and ``swing_tail`` (max - min) over t >= tail_start), the speeds of the top and the bit over
    the tail [rad/s], the share of the tail each node's contact is stuck (sampled; None for a node without a
    contact), and the bit's stick-slip over the tail (how often it breaks loose, ``break_aways``, and, when it
    does, the ``period`` of the strongest line in the top-drive torque's spectrum [s])."""
    torque = drive_torque(traj)
    tail = traj.t >= tail_start
    chain = traj.chain
    speeds: dict[str, dict[str, float | None]] = {}
    for name, i in (("top", 0), ("bit", chain.n_nodes - 1)):
        w = traj.y[chain.omega_index(i), tail]
        speeds[name] = {"max": float(w.max()), "min": float(w.min())} if w.size else {"max": None, "min": None}
    stuck = (traj.modes[:, tail] == 0).mean(axis=1) if tail.any() else np.zeros(traj.modes.shape[0])
    contact_of = {node: c for c, node in enumerate(chain.contact_nodes)}
    fractions = [float(stuck[contact_of[i]]) if i in contact_of else None for i in range(chain.n_nodes)]
    tq_tail = torque[tail]
    # Stick-slip of the bit: the times it breaks loose over the tail, and the median time between them.
    bit = len(chain.contact_nodes) - 1 if chain.nodes[-1].contact is not None else None
    ev = traj.events
    onsets = (
        ev.t[(ev.contact == bit) & (ev.old_mode == 0) & (ev.new_mode != 0) & (ev.t >= tail_start)]
        if bit is not None
        else np.zeros(0)
    )
    return {
        "drive_torque": {
            "max": float(torque.max()),
            "min": float(torque.min()),
            "mean_tail": float(tq_tail.mean()) if tq_tail.size else None,
            "swing_tail": float(np.ptp(tq_tail)) if tq_tail.size else None,
        },
        "speeds": speeds,
        "stick_fraction": fractions,
        "stick_slip": {
            "break_aways": int(onsets.size),
            "period": _dominant_period(traj.t[tail], tq_tail) if onsets.size else None,
        },
    }


def _dominant_period(t: npt.NDArray[np.float64], signal: npt.NDArray[np.float64]) -> float | None:
    """The period [s] of the strongest spectral line of a uniformly sampled signal (its mean removed), refined
    by a parabola through the peak's neighbours; None for fewer than 16 samples or a flat signal."""
    if t.size < 16 or np.ptp(signal) == 0:
        return None
    spectrum = np.abs(np.fft.rfft((signal - signal.mean()) * np.hanning(t.size)))
    k = int(np.argmax(spectrum[1:])) + 1
    if 1 <= k < spectrum.size - 1:
        a, b, c = np.log(spectrum[k - 1 : k + 2] + 1e-300)
        k = k + 0.5 * (a - c) / (a - 2 * b + c)
    return float((t[-1] - t[0] + (t[1] - t[0])) / k)


def classify_unrecurring(xs: npt.NDArray[np.float64], y: npt.NDArray[np.float64]) -> str:
    """Tell a transient that has not ended from non-repeating (quasi-periodic or chaotic) motion, from the
    tail's section points ``xs`` (one row per crossing) and samples ``y`` (states x times)."""
    if xs.shape[0] < COMPLEX_MIN_CROSSINGS:
        return "unsettled"
    steps = np.diff(xs, axis=0)
    if np.any(np.all(steps > 0, axis=0) | np.all(steps < 0, axis=0)):
        return "unsettled"  # a state drifts through the section (e.g. the NES twist creeping)
    scale = np.maximum(np.ptp(y, axis=1), 1e-12) if y.shape[1] else np.ones(xs.shape[1])
    m_max = min(MAX_MULTIPLICITY, xs.shape[0] // 3)
    # Closest return of each section point to one of its m_max predecessors, relative to the orbit's size.
    returns = np.array(
        [min(np.max(np.abs(xs[k] - xs[k - m]) / scale) for m in range(1, m_max + 1)) for k in range(m_max, xs.shape[0])]
    )
    third = max(1, returns.size // 3)
    early, late = np.median(returns[:third]), np.median(returns[-third:])
    if late < CONVERGING_FACTOR * early:
        return "unsettled"
    return "complex"


#: Early stopping: the share of classify's tolerances a run must meet to end early. The margin (and, for an
#: equilibrium, its linear stability) is what makes the full-length run classify the same.
EARLY_MARGIN = 0.1
#: An equilibrium's neighbourhoods, as shares of max(1, its smallest speed): a run stops by linear decay only with
#: its primary states within LABEL_RADIUS (half the tolerance of drillnes.batch.identify_attractors, so it keeps
#: the equilibrium's label) and the bound of the linear decay within LINEAR_RADIUS at all later times (far inside
#: the slip region, where the linearisation holds).
LABEL_RADIUS = 5e-5
LINEAR_RADIUS = 1e-2


# The packed early-stopping rule (RecurrenceStop._packed): float parameters by index, verdict kinds.
(
    RS_WINDOW,
    RS_CHECK_EVERY,
    RS_SETTLE_BY,
    RS_EQ_LIMIT,
    RS_CREEP_LIMIT,
    RS_STRICT_TOL,
    RS_PERIOD_TOL,
    RS_HAS_EQ,
    RS_LABEL_RADIUS,
    RS_LINEAR_RADIUS,
    RS_DECAY_LIMIT,
) = range(11)
KIND_EQUILIBRIUM, KIND_PERIODIC = 1, 2
#: A cycle's section points settle it when their return distances shrink by this factor over the returns
#: judged, or are below EXACT_RETURN (relative).
CONTRACTION = 0.5
EXACT_RETURN = 1e-10


@njit(cache=True)
def _window_tests(
    ts: npt.NDArray[np.float64],
    ys: npt.NDArray[np.float64],
    sec_t: npt.NDArray[np.float64],
    sec_x: npt.NDArray[np.float64],
    t_start: float,
    primary: npt.NDArray[np.int64],
    angles: npt.NDArray[np.int64],
    nodes: npt.NDArray[np.int64],
    eq_limit: float,
    creep_limit: float,
    strict_tol: float,
    period_tol: float,
    max_mult: int,
) -> tuple[bool, bool, int]:
    """The early-stopping tests over the trailing window t >= t_start, on the samples (ts, ys: rows) and the
    section points (sec_t, sec_x). Returns (still, creep_ok, first): ``still``, whether the primary states varied
    by less than ``eq_limit``; ``creep_ok``, whether every absorber's speed relative to its node is below
    ``creep_limit`` and below where it was at the window's start; ``first``, the index into sec_x of the first of the section points that close a cycle
    (-1 for none): for the smallest multiplicity m with all of the last 2 m returns within ``period_tol``
    (relative to the window's extent of each state), all within ``strict_tol`` and the last at most CONTRACTION
    times the first or below EXACT_RETURN."""
    i0 = np.searchsorted(ts, t_start)
    rows = ts.shape[0] - i0
    n = ys.shape[1]
    still = rows >= 2
    lo = np.empty(n)
    hi = np.empty(n)
    for j in range(n):
        lo[j] = ys[i0, j]
        hi[j] = ys[i0, j]
    for r in range(i0 + 1, ts.shape[0]):
        for j in range(n):
            v = ys[r, j]
            if v < lo[j]:
                lo[j] = v
            if v > hi[j]:
                hi[j] = v
    for j in primary:
        if hi[j] - lo[j] >= eq_limit:
            still = False
    creep_ok = rows >= 2
    for a in range(angles.shape[0]):
        wa, wn = angles[a] + 1, nodes[a]
        c0 = abs(ys[i0, wa] - ys[i0, wn])
        c1 = abs(ys[ts.shape[0] - 1, wa] - ys[ts.shape[0] - 1, wn])
        if c1 >= c0 or c1 >= creep_limit:
            creep_ok = False
    s0 = np.searchsorted(sec_t, t_start)
    k = sec_t.shape[0] - s0
    first = -1
    for mult in range(1, min(max_mult, k - 1) + 1):
        pairs = 2 * mult
        if k < pairs + mult:
            break
        worst = 0.0
        d_first = 0.0
        d_last = 0.0
        for q in range(pairs):
            row = sec_t.shape[0] - pairs + q
            d = 0.0
            for j in range(n):
                d = max(d, abs(sec_x[row, j] - sec_x[row - mult, j]) / max(hi[j] - lo[j], 1e-12))
            worst = max(worst, d)
            if q == 0:
                d_first = d
            d_last = d
        if worst < strict_tol:
            # Attracting, not a slow passage by a cycle (returns small but not shrinking): the returns contract
            # by 2 or more, or have reached rounding (after a stick phase they do at once on the rig).
            if d_last <= CONTRACTION * d_first or d_last < EXACT_RETURN:
                first = sec_t.shape[0] - pairs - mult
            break
        if worst < period_tol:
            break  # classify would take this multiplicity: wait until the margin holds
    return still, creep_ok, first


@njit(cache=True)
def _decay_bound(
    d: npt.NDArray[np.float64],
    tau: float,
    rates: npt.NDArray[np.float64],
    inv_re: npt.NDArray[np.float64],
    inv_im: npt.NDArray[np.float64],
    weights: npt.NDArray[np.float64],
) -> float:
    """max_p sum_k weights[p, k] |(V^-1 d)_k| exp(rates[k] tau): the linear decay's bound on the primary states'
    deviation tau s after the deviation d (V^-1 as its real and imaginary parts, neutral rows zero)."""
    nk = rates.shape[0]
    c = np.empty(nk)
    for k in range(nk):
        re = 0.0
        im = 0.0
        for j in range(d.shape[0]):
            re += inv_re[k, j] * d[j]
            im += inv_im[k, j] * d[j]
        c[k] = np.sqrt(re * re + im * im) * np.exp(rates[k] * tau)
    worst = 0.0
    for p in range(weights.shape[0]):
        acc = 0.0
        for k in range(nk):
            acc += weights[p, k] * c[k]
        worst = max(worst, acc)
    return worst


@njit(cache=True)
def _verdict(
    ts: npt.NDArray[np.float64],
    ys: npt.NDArray[np.float64],
    sec_t: npt.NDArray[np.float64],
    sec_x: npt.NDArray[np.float64],
    x: npt.NDArray[np.float64],
    modes: npt.NDArray[np.int64],
    t: float,
    ip: npt.NDArray[np.int64],
    fp: npt.NDArray[np.float64],
    x_eq: npt.NDArray[np.float64],
    rates: npt.NDArray[np.float64],
    inv_re: npt.NDArray[np.float64],
    inv_im: npt.NDArray[np.float64],
    weights: npt.NDArray[np.float64],
) -> tuple[int, float]:
    """The early-stopping verdict at time t (RecurrenceStop's rules): (0, 0) go on, (KIND_PERIODIC, span) or
    (KIND_EQUILIBRIUM, span). ``ip``: primary, angle, absorber-node and speed indices (RS_* layout, with their
    counts), ``fp``: the RS_* tolerances and times."""
    window = fp[RS_WINDOW]
    if ts.shape[0] < 2 or t - ts[0] < window:
        return 0, 0.0
    n_p, n_a, n_s = ip[0], ip[1], ip[2]
    primary = ip[3 : 3 + n_p]
    angles = ip[3 + n_p : 3 + n_p + n_a]
    nodes = ip[3 + n_p + n_a : 3 + n_p + 2 * n_a]
    speeds = ip[3 + n_p + 2 * n_a : 3 + n_p + 2 * n_a + n_s]
    still, creep_ok, first = _window_tests(
        ts,
        ys,
        sec_t,
        sec_x,
        t - window,
        primary,
        angles,
        nodes,
        fp[RS_EQ_LIMIT],
        fp[RS_CREEP_LIMIT],
        fp[RS_STRICT_TOL],
        fp[RS_PERIOD_TOL],
        MAX_MULTIPLICITY,
    )
    # With a full run to match (settle_by >= 0), whose tail starts at settle_by: a verdict reached after
    # settle_by stands only if its evidence starts before it, or the tail would hold a transient the full run
    # sees (a run settling at 190 s of 200 would be "unsettled" over a tail from 150 s).
    settle_by = fp[RS_SETTLE_BY]
    if first >= 0 and (settle_by < 0.0 or sec_t[first] <= settle_by):
        # the span reaches a little before the first point, so the tail surely holds it
        return KIND_PERIODIC, t - sec_t[first] + 1e-6 * fp[RS_CHECK_EVERY]
    if not creep_ok:
        return 0, 0.0
    all_slip = True
    all_stuck = True
    for c in range(modes.shape[0]):
        if modes[c] != 1:
            all_slip = False
        if modes[c] != 0:
            all_stuck = False
    near = False
    if fp[RS_HAS_EQ] > 0 and all_slip:
        n = x_eq.shape[0]
        d = np.empty(n)
        for j in range(n):
            d[j] = x[j] - x_eq[j]
        dev = 0.0
        for j in primary:
            dev = max(dev, abs(d[j]))
        if dev < fp[RS_LABEL_RADIUS]:
            near = True
            if (
                0.0 <= t <= settle_by
                and _decay_bound(d, 0.0, rates, inv_re, inv_im, weights) < fp[RS_LINEAR_RADIUS]
                and _decay_bound(d, settle_by - t, rates, inv_re, inv_im, weights) < fp[RS_DECAY_LIMIT]
            ):
                return KIND_EQUILIBRIUM, window
    if still and (settle_by < 0.0 or t - window <= settle_by):
        if near:
            return KIND_EQUILIBRIUM, window
        if all_stuck:
            rest = True
            for j in speeds:
                if x[j] != 0.0:
                    rest = False
            if rest:
                return KIND_EQUILIBRIUM, window
    return 0, 0.0


@njit(cache=True)
def _section_records(
    b: K.Buffers, i_mon: int, t_start: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """The Poincare section's records among the first ``i_mon`` monitor records with time >= t_start: (times,
    states as rows)."""
    k = 0
    for r in range(i_mon):
        if b.mon_kind[r] == K.SECTION and b.mon_t[r] >= t_start:
            k += 1
    sec_t = np.empty(k)
    sec_x = np.empty((k, b.mon_x.shape[1]))
    k = 0
    for r in range(i_mon):
        if b.mon_kind[r] == K.SECTION and b.mon_t[r] >= t_start:
            sec_t[k] = b.mon_t[r]
            sec_x[k, :] = b.mon_x[r]
            k += 1
    return sec_t, sec_x


@njit(cache=True)
def _advance_until_settled(
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    ks: K.KernelSettings,
    x: npt.NDArray[np.float64],
    modes: npt.NDArray[np.int64],
    t_end: float,
    t_pause: float,
    cur: K.Cursor,
    b: K.Buffers,
    ip: npt.NDArray[np.int64],
    fp: npt.NDArray[np.float64],
    x_eq: npt.NDArray[np.float64],
    rates: npt.NDArray[np.float64],
    inv_re: npt.NDArray[np.float64],
    inv_im: npt.NDArray[np.float64],
    weights: npt.NDArray[np.float64],
) -> tuple[int, K.Cursor, float, int, float]:
    """The kernel, paused every RS_CHECK_EVERY s and judged by _verdict without leaving compiled code. Returns
    (status, cursor, next pause, kind, span): DONE with kind > 0 where the verdict stopped it; any status but
    PAUSED is handed back (BUFFER_FULL: enlarge the buffers and call again)."""
    while True:
        status, cur = K.integrate(fpar, ipar, ks, x, modes, t_end, t_pause, cur, b)
        if status != K.PAUSED:
            return status, cur, t_pause, 0, 0.0
        t_pause = cur.t + fp[RS_CHECK_EVERY]
        sec_t, sec_x = _section_records(b, cur.i_mon, cur.t - fp[RS_WINDOW])
        kind, span = _verdict(
            b.t_eval[: cur.i_eval],
            b.out_y[: cur.i_eval],
            sec_t,
            sec_x,
            x,
            modes,
            cur.t,
            ip,
            fp,
            x_eq,
            rates,
            inv_re,
            inv_im,
            weights,
        )
        if kind != 0:
            return K.DONE, cur, t_pause, kind, span


@dataclass(frozen=True)
class Settled:
    """What an early-stopping rule concluded: the attractor's ``kind`` ("equilibrium" or "periodic") and the
    trailing ``span`` [s] of the run that settled it."""

    kind: str
    span: float


def classify_settled(traj: Trajectory) -> SteadyState:
    """The steady state of a run that its early-stopping rule ended (``traj.settled``): :func:`classify` over the
    span that settled it; an equilibrium settled by linear decay (still moving, but bounded to settle) is
    reported as such, with its speeds over the span."""
    settled = cast(Settled, traj.settled)  # a RecurrenceStop's verdict: Trajectory.settled is typed object
    s = classify(traj, tail=settled.span)
    if settled.kind == "equilibrium" and s.kind != "equilibrium":
        s = SteadyState("equilibrium", s.wl_min, s.wl_max, None, 0.0, None, s.tail_start, s.settings)
    return s


class RecurrenceStop:
    """An early-stopping rule for :func:`drillnes.integrate.simulate` (``early_stop=``), after the recurrence
    idea of Attractors.jl's ``AttractorsViaRecurrences``: a run ends as soon as its attractor is known, checked
    every ``check_every`` s with the criteria of :func:`classify` tightened by ``EARLY_MARGIN``:

    * **equilibrium**, either way:

      - *by linear decay*: every contact slips forward, and the primary states (all but the absorbers' angles and
        speeds) lie within ``LABEL_RADIUS`` max(1, smallest speed) of the all-slip equilibrium, which is
        linearly stable (every eigenvalue of its Jacobian A has a negative real part, but for the
        neutral ones of cubic absorbers, |lambda| < 1e-9). The deviation d = x - x_eq, written in A's
        eigenvectors (d = V c, the neutral components dropped), is bounded at any later time tau by
        sum_k |V_pk| |c_k| exp(Re(lambda_k) tau) on each primary state p; the run ends when that bound stays
        within ``LINEAR_RADIUS`` max(1, smallest speed) and is below ``EARLY_MARGIN eq_tol / 2`` by
        ``settle_by`` (the start of the full run's tail), and each absorber's speed relative to its node is
        below ``nes_creep_tol`` and below where it was a ``window`` ago (a cubic absorber's creep only decays);
      - *by stillness*: over the trailing ``window`` the primary states vary by less than
        ``EARLY_MARGIN eq_tol``, the absorbers creep as above, and either the linear-decay test's neighbourhood
        holds or every contact is stuck and nothing moves (an exact rest point).
    * **periodic**: for the smallest multiplicity m that :func:`classify` would take, each of the last 2 m section
      points in the window returns within ``EARLY_MARGIN period_tol`` (relative to the window's extent of each
      state) of the point m crossings earlier, and the return distance shrinks by ``CONTRACTION`` over them or is
      below ``EXACT_RETURN`` (the cycle attracts: a run passing slowly by a cycle, as near a fold of cycles,
      has small returns that do not shrink).

    With ``settle_by`` (the start of the tail of the full run to match), a verdict after it needs evidence from
    before it: the window's start, the first matched section point; the linear-decay test applies before it
    only. A run that meets none (a slow transient, complex motion) runs to its end, so the classification of
    the whole run is unchanged: the tests compare both on basin grids. A call returns None (go on) or a :class:`Settled`:
    the kind, and the trailing span that settled it (the window for an equilibrium; for a cycle the time since
    the first of the matched section points, so the transient before it is not read as part of the cycle).
    :func:`classify_settled` classifies such a run."""

    def __init__(
        self,
        model: System,
        u_c: float | None,
        *,
        window: float = 30.0,
        check_every: float = 2.5,
        settle_by: float | None = None,
        eq_tol: float = EQ_TOL,
        nes_creep_tol: float = NES_CREEP_TOL,
        period_tol: float = PERIOD_TOL,
    ) -> None:
        from .integrate import as_chain
        from .physics import balance, field

        chain = as_chain(model)
        if u_c is not None:
            chain = chain.with_drive_parameter(u_c)
        self.window, self.check_every = float(window), float(check_every)
        self.settle_by = None if settle_by is None else float(settle_by)
        self.eq_tol, self.nes_creep_tol, self.period_tol = eq_tol, nes_creep_tol, period_tol
        n = chain.n_nodes
        angles = [2 * n - 1 + 2 * j for j in range(len(chain.absorbers))]
        self.angles: npt.NDArray[np.int64] = np.array(angles, dtype=np.int64)
        self.absorber_nodes: npt.NDArray[np.int64] = np.array(
            [chain.omega_index(ab.node) for ab in chain.absorbers], dtype=np.int64
        )
        self.primary: npt.NDArray[np.int64] = np.setdiff1d(
            np.arange(chain.n_states), angles + [a + 1 for a in angles]
        ).astype(np.int64)
        self.speeds: npt.NDArray[np.int64] = np.array([chain.omega_index(i) for i in range(n)])
        self.equilibrium: npt.NDArray[np.float64] | None = None
        n_states = chain.n_states
        label_radius = linear_radius = 0.0
        self._rates: npt.NDArray[np.float64] = np.zeros(n_states)
        self._inv: npt.NDArray[np.complex128] = np.zeros((n_states, n_states), dtype=complex)
        self._weights: npt.NDArray[np.float64] = np.zeros((self.primary.size, n_states))
        speeds = balance.all_slip_speeds(chain)
        if speeds:
            x_eq = balance.equilibrium_state(chain, speeds[-1])
            fpar, ipar = chain.packed()
            jac = np.empty((n_states, n_states))
            field.chain_jacobian(x_eq, np.ones(len(chain.contact_nodes), dtype=np.int64), fpar, ipar, jac)
            lam, vec = np.linalg.eig(jac)
            neutral = np.abs(lam) < 1e-9
            if np.all((lam.real < 0) | neutral) and np.linalg.cond(vec) < 1e12:
                self.equilibrium = x_eq
                scale = max(1.0, float(np.min(np.abs(x_eq[self.speeds]))))
                label_radius, linear_radius = LABEL_RADIUS * scale, LINEAR_RADIUS * scale
                self._rates = np.where(neutral, 0.0, lam.real)
                self._inv = np.linalg.inv(vec)
                self._inv[neutral] = 0.0  # the neutral components (a cubic absorber's creep) dropped
                self._weights = np.abs(vec[self.primary])
        fp = np.zeros(11)
        fp[RS_WINDOW], fp[RS_CHECK_EVERY] = self.window, self.check_every
        fp[RS_SETTLE_BY] = -1.0 if self.settle_by is None else self.settle_by
        fp[RS_EQ_LIMIT], fp[RS_CREEP_LIMIT] = EARLY_MARGIN * eq_tol, nes_creep_tol
        fp[RS_STRICT_TOL], fp[RS_PERIOD_TOL] = EARLY_MARGIN * period_tol, period_tol
        fp[RS_HAS_EQ] = 1.0 if self.equilibrium is not None else 0.0
        fp[RS_LABEL_RADIUS], fp[RS_LINEAR_RADIUS] = label_radius, linear_radius
        fp[RS_DECAY_LIMIT] = 0.5 * EARLY_MARGIN * eq_tol
        ip = np.concatenate(
            [
                [self.primary.size, self.angles.size, self.speeds.size],
                self.primary,
                self.angles,
                self.absorber_nodes,
                self.speeds,
            ]
        ).astype(np.int64)
        x_ref = self.equilibrium if self.equilibrium is not None else np.zeros(n_states)
        self._packed: tuple[
            npt.NDArray[np.int64],
            npt.NDArray[np.float64],
            npt.NDArray[np.float64],
            npt.NDArray[np.float64],
            npt.NDArray[np.float64],
            npt.NDArray[np.float64],
            npt.NDArray[np.float64],
        ] = (
            ip,
            fp,
            x_ref,
            self._rates,
            np.ascontiguousarray(self._inv.real),
            np.ascontiguousarray(self._inv.imag),
            self._weights,
        )

    def decay_bound(self, d: npt.ArrayLike, tau: float) -> float:
        """The linear bound on the primary states' deviation from the equilibrium tau s after the deviation d."""
        _, _, _, rates, inv_re, inv_im, weights = self._packed
        return float(_decay_bound(np.asarray(d, dtype=float), float(tau), rates, inv_re, inv_im, weights))

    @staticmethod
    def _settled(kind: int, span: float) -> Settled | None:
        if kind == KIND_PERIODIC:
            return Settled("periodic", float(span))
        if kind == KIND_EQUILIBRIUM:
            return Settled("equilibrium", float(span))
        return None

    def __call__(self, view: KernelView) -> Settled | None:
        """The verdict at a pause of the kernel (:class:`drillnes.integrate.KernelView`)."""
        ts, ys = view.samples()
        sec_t, sec_x = view.sections()
        n = ys.shape[1]
        kind, span = _verdict(
            ts, ys, sec_t, np.ascontiguousarray(sec_x[:, :n]), view.x, view.modes, view.t, *self._packed
        )
        return self._settled(kind, span)

    def advance(
        self,
        fpar: npt.NDArray[np.float64],
        ipar: npt.NDArray[np.int64],
        ks: K.KernelSettings,
        x: npt.NDArray[np.float64],
        modes: npt.NDArray[np.int64],
        t_end: float,
        t_pause: float,
        cur: K.Cursor,
        buffers: K.Buffers,
    ) -> tuple[int, K.Cursor, float, Settled | None]:
        """Run the kernel to the verdict, to t_end or to a status the caller must handle, judging every pause in
        compiled code (no Python between pauses). Returns (status, cursor, next pause, Settled or None)."""
        status, cur, t_pause, kind, span = _advance_until_settled(
            fpar, ipar, ks, x, modes, float(t_end), float(t_pause), cur, buffers, *self._packed
        )
        return status, cur, t_pause, self._settled(kind, span)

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
from typing import TYPE_CHECKING, Any, NamedTuple, cast

import numpy as np
import numpy.typing as npt
from numba import njit

from . import interrupts
from .checks import check_real
from .errors import ParameterError
from .integrate import Trajectory, check_trajectory
from .solvers import kernel as K
from .solvers.run import BufferFields, run

if TYPE_CHECKING:
    from .integrate import KernelView
    from .physics import Chain

EQ_TOL = 1e-5  # rad, rad/s: range of alpha, omega_u, omega_l over the tail
NES_CREEP_TOL = 1e-3  # rad/s: |omega_a - omega_l| allowed for the slow cubic creep
PERIOD_TOL = 1e-5  # relative return distance at the section
MAX_MULTIPLICITY = 8  # largest m tried for period-m orbits
TAIL_FRACTION = 0.25
COMPLEX_MIN_CROSSINGS = 30  # section crossings in the tail needed to call a non-repeating motion complex
CONVERGING_FACTOR = 0.5  # return distance shrinking below this share over the tail: still converging
KINDS = ("equilibrium", "periodic", "unsettled", "complex")


@dataclass(kw_only=True, frozen=True)
class SteadyState:
    kind: str  # one of KINDS
    bit_min: float  # rad/s, over the tail
    bit_max: float
    period: float | None  # s, when periodic
    stick_fraction: float  # share of the period (or of the tail) with the lower disc stuck
    multiplicity: int | None  # section crossings per period, when periodic
    tail_start: float  # s
    settings: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def chain_bit_contact(chain: Chain) -> int | None:
    """Index of a chain's bit contact (the last node's; the lower disc on the paper's rig), None without one."""
    return len(chain.contact_nodes) - 1 if chain.nodes[-1].contact is not None else None


def bit_contact(traj: Trajectory) -> int | None:
    """Index of the trajectory's bit contact (:func:`chain_bit_contact`)."""
    return chain_bit_contact(traj.chain)


@njit(cache=True)
def _stuck_time(
    ev_t: npt.NDArray[np.float64],
    ev_contact: npt.NDArray[np.int64],
    ev_to: npt.NDArray[np.int8],
    contact: int,
    stuck_at_first_sample: bool,
    t_a: float,
    t_b: float,
) -> float:
    """Time contact ``contact`` spends stuck within [t_a, t_b], from its located events (new modes ``ev_to``);
    its mode at t_a is that of its last event up to t_a, or where it has none, its mode at the first sample."""
    stuck = stuck_at_first_sample
    for e in range(ev_t.shape[0]):
        if ev_contact[e] == contact and ev_t[e] <= t_a:
            stuck = ev_to[e] == 0
    total = 0.0
    start = t_a
    stuck_now = stuck
    for e in range(ev_t.shape[0]):
        if ev_contact[e] != contact or ev_t[e] <= t_a:
            continue
        if ev_t[e] > t_b:
            break
        if ev_to[e] == 0 and not stuck_now:
            start = ev_t[e]
            stuck_now = True
        elif ev_to[e] != 0 and stuck_now:
            total += ev_t[e] - start
            stuck_now = False
    if stuck_now:
        total += t_b - start
    return total


def stuck_time(traj: Trajectory, t_a: float, t_b: float) -> float:
    """Time the bit (the lower disc on the paper's rig) spends stuck within [t_a, t_b], from the located
    events (exact); 0 for a bit without a friction contact."""
    c = bit_contact(traj)
    if c is None:
        return 0.0
    ev = traj.events
    first_stuck = bool(traj.modes[c, 0] == 0) if traj.modes.shape[1] else False
    return float(_stuck_time(ev.t, ev.contact.astype(np.int64), ev.new_mode.astype(np.int8), c, first_stuck, t_a, t_b))


# Steady-state kinds as classify_arrays returns them: indices into KINDS.
EQUILIBRIUM_CODE, PERIODIC_CODE, UNSETTLED_CODE, COMPLEX_CODE = range(4)


@njit(cache=True)
def classify_arrays(
    t: npt.NDArray[np.float64],
    y: npt.NDArray[np.float64],
    first_modes: npt.NDArray[np.int8],
    ev_t: npt.NDArray[np.float64],
    ev_contact: npt.NDArray[np.int64],
    ev_to: npt.NDArray[np.int8],
    mon_t: npt.NDArray[np.float64],
    mon_kind: npt.NDArray[np.int8],
    mon_x: npt.NDArray[np.float64],
    bit: int,
    contact: int,
    angles: npt.NDArray[np.int64],
    absorber_nodes: npt.NDArray[np.int64],
    t_end: float,
    tail: float,
    eq_tol: float,
    nes_creep_tol: float,
    period_tol: float,
) -> tuple[int, float, float, float, float, int]:
    """:func:`classify` on arrays: the samples (times ``t``, states ``y`` as rows, the contact modes at the first
    sample), the events (time, contact, new mode) and the monitor records (time, kind, state as a row, its first
    ``y.shape[1]`` entries the state), the bit's speed index and contact (-1: none), the absorbers' angle and
    node speed indices. Returns (kind code, bit_min, bit_max, period (NaN unless periodic), stick fraction,
    multiplicity (0 unless periodic))."""
    n = y.shape[1]
    t_a = t_end - tail
    i0 = np.searchsorted(t, t_a)  # t is sorted: the tail's samples are t[i0:]
    rows = t.shape[0] - i0
    first_stuck = contact >= 0 and t.shape[0] > 0 and first_modes[contact] == 0
    stuck_tail = _stuck_time(ev_t, ev_contact, ev_to, contact, first_stuck, t_a, t_end) if contact >= 0 else 0.0
    bit_max = -np.inf
    bit_min = np.inf
    lo = np.empty(n)
    hi = np.empty(n)
    for j in range(n):
        lo[j] = np.inf
        hi[j] = -np.inf
    for r in range(i0, t.shape[0]):
        for j in range(n):
            lo[j] = min(lo[j], y[r, j])
            hi[j] = max(hi[j], y[r, j])
    if rows > 0:
        bit_max, bit_min = hi[bit], lo[bit]
    k = 0  # the tail's section points
    for r in range(mon_t.shape[0]):
        if mon_t[r] >= t_a:
            if mon_kind[r] == K.SPEED_MAX:
                bit_max = max(bit_max, mon_x[r, bit])
            elif mon_kind[r] == K.SPEED_MIN:
                bit_min = min(bit_min, mon_x[r, bit])
            elif mon_kind[r] == K.SECTION:
                k += 1
    if stuck_tail > 0:
        bit_min = min(bit_min, 0.0)
    stick = stuck_tail / tail if tail > 0 else 0.0

    if rows >= 2:
        # The string and the drive must stand still; an absorber (a cubic spring has no restoring stiffness at
        # alpha_a = 0) may creep slowly on its node, which is judged by its speed relative to the node.
        still = True
        for j in range(n):
            absorber_state = False
            for a in angles:
                if j == a or j == a + 1:
                    absorber_state = True
            if not absorber_state and hi[j] - lo[j] >= eq_tol:
                still = False
        creep = 0.0
        for q in range(angles.shape[0]):
            for r in range(i0, t.shape[0]):
                creep = max(creep, abs(y[r, angles[q] + 1] - y[r, absorber_nodes[q]]))
        if still and creep < nes_creep_tol:
            return EQUILIBRIUM_CODE, bit_min, bit_max, np.nan, stuck_tail / tail, 0

    ts = np.empty(k)
    xs = np.empty((k, n))
    k = 0
    for r in range(mon_t.shape[0]):
        if mon_t[r] >= t_a and mon_kind[r] == K.SECTION:
            ts[k] = mon_t[r]
            for j in range(n):
                xs[k, j] = mon_x[r, j]
            k += 1
    scale = np.ones(n)
    if rows > 0:
        for j in range(n):
            scale[j] = max(hi[j] - lo[j], 1e-12)
    if k >= 3:
        for mult in range(1, min(MAX_MULTIPLICITY, k - 1) + 1):
            pairs = min(k - mult, 2 * mult)
            worst = 0.0
            for q in range(k - pairs, k):
                for j in range(n):
                    worst = max(worst, abs((xs[q, j] - xs[q - mult, j]) / scale[j]))
            if worst < period_tol:
                period = ts[k - 1] - ts[k - 1 - mult]
                stuck = stuck_tail
                if period <= tail and contact >= 0:
                    stuck = _stuck_time(ev_t, ev_contact, ev_to, contact, first_stuck, t_end - period, t_end)
                return PERIODIC_CODE, bit_min, bit_max, period, stuck / period, mult
    return _unrecurring_kind(xs, scale), bit_min, bit_max, np.nan, stick, 0


@njit(cache=True)
def _unrecurring_kind(xs: npt.NDArray[np.float64], scale: npt.NDArray[np.float64]) -> int:
    """UNSETTLED_CODE or COMPLEX_CODE for the tail's section points ``xs`` (rows) that do not recur, each state
    scaled by its extent over the tail (``scale``); see :func:`classify_unrecurring`."""
    k, n = xs.shape
    if k < COMPLEX_MIN_CROSSINGS:
        return UNSETTLED_CODE
    for j in range(n):
        rising = True
        falling = True
        for q in range(1, k):
            step = xs[q, j] - xs[q - 1, j]
            if not step > 0:
                rising = False
            if not step < 0:
                falling = False
        if rising or falling:
            return UNSETTLED_CODE  # a state drifts through the section (e.g. the NES twist creeping)
    m_max = min(MAX_MULTIPLICITY, k // 3)
    # Closest return of each section point to one of its m_max predecessors, relative to the orbit's size.
    returns = np.empty(k - m_max)
    for q in range(m_max, k):
        closest = np.inf
        for m in range(1, m_max + 1):
            d = 0.0
            for j in range(n):
                d = max(d, abs(xs[q, j] - xs[q - m, j]) / scale[j])
            closest = min(closest, d)
        returns[q - m_max] = closest
    third = max(1, returns.shape[0] // 3)
    if np.median(returns[-third:]) < CONVERGING_FACTOR * np.median(returns[:third]):
        return UNSETTLED_CODE
    return COMPLEX_CODE


def _monitor_records(traj: Trajectory) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int8], npt.NDArray[np.float64]]:
    """A trajectory's monitors as the kernel's records (time, kind, state), the section points in their order."""
    mon = traj.monitors
    parts = (
        (mon.section_t, mon.section_x, K.SECTION),
        (mon.max_t, mon.max_x, K.SPEED_MAX),
        (mon.min_t, mon.min_x, K.SPEED_MIN),
    )
    n = traj.y.shape[0]
    return (
        np.concatenate([p[0] for p in parts]).astype(float),
        np.concatenate([np.full(p[0].size, p[2], dtype=np.int8) for p in parts]),
        np.ascontiguousarray(np.concatenate([np.reshape(p[1], (-1, n)) for p in parts]), dtype=float),
    )


def absorber_indices(chain: Chain) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """(angle indices, their nodes' speed indices) of a chain's absorbers."""
    n = chain.n_nodes
    angles = np.array([2 * n - 1 + 2 * j for j in range(len(chain.absorbers))], dtype=np.int64)
    nodes = np.array([chain.omega_index(ab.node) for ab in chain.absorbers], dtype=np.int64)
    return angles, nodes


def classify(
    traj: Trajectory,
    tail: float | None = None,
    eq_tol: float = EQ_TOL,
    nes_creep_tol: float = NES_CREEP_TOL,
    period_tol: float = PERIOD_TOL,
) -> SteadyState:
    """Classify the steady state over the tail window ``[t_final - tail, t_final]``
    (default: the last quarter of the run)."""
    traj = check_trajectory(traj)
    t_end = traj.t_final
    t0 = traj.t[0] if traj.t.size else t_end
    if tail is None:
        tail = TAIL_FRACTION * (t_end - t0)
    elif not check_real(tail, "tail") > 0:
        raise ParameterError(f"tail must be > 0 s, got {tail}")
    for name, tol in (("eq_tol", eq_tol), ("nes_creep_tol", nes_creep_tol), ("period_tol", period_tol)):
        if not check_real(tol, name) > 0:
            raise ParameterError(f"{name} must be > 0, got {tol}")
    settings = {"tail": tail, "eq_tol": eq_tol, "nes_creep_tol": nes_creep_tol, "period_tol": period_tol}
    chain = traj.chain
    c = bit_contact(traj)
    angles, nodes = absorber_indices(chain)
    ev = traj.events
    mon_t, mon_kind, mon_x = _monitor_records(traj)
    first_modes = traj.modes[:, 0].astype(np.int8) if traj.modes.shape[1] else np.zeros(0, dtype=np.int8)
    kind, bit_min, bit_max, period, stick, mult = classify_arrays(
        np.ascontiguousarray(traj.t, dtype=float),
        np.ascontiguousarray(traj.y.T, dtype=float),
        first_modes,
        np.ascontiguousarray(ev.t, dtype=float),
        ev.contact.astype(np.int64),
        ev.new_mode.astype(np.int8),
        mon_t,
        mon_kind,
        mon_x,
        chain.bit_speed_index,
        -1 if c is None else c,
        angles,
        nodes,
        float(t_end),
        float(tail),
        float(eq_tol),
        float(nes_creep_tol),
        float(period_tol),
    )
    return SteadyState(
        kind=KINDS[kind],
        bit_min=float(bit_min),
        bit_max=float(bit_max),
        period=None if kind != PERIODIC_CODE else float(period),
        stick_fraction=float(stick),
        multiplicity=None if kind != PERIODIC_CODE else int(mult),
        tail_start=t_end - tail,
        settings=settings,
    )


def drive_torque(traj: Trajectory) -> npt.NDArray[np.float64]:
    """The drive's torque on node 0 along the trajectory [N m] (k_m u, the constant torque, or the PI law)."""
    from .physics import field

    fpar, ipar = traj.chain.with_drive_parameter(traj.drive_value).packed()
    out = np.empty(traj.t.size)
    field.drive_torque_series(np.ascontiguousarray(traj.y), fpar, ipar, out)
    return out


def string_summary(traj: Trajectory, tail_start: float) -> dict[str, Any]:
    """What a drilling engineer reads off a run: the drive torque [N m] (``max``, ``min`` over the whole run,
    ``mean_tail`` and ``swing_tail`` (max - min) over t >= tail_start), the speeds of the top and the bit over
    the tail [rad/s], the share of the tail each node's contact is stuck (``stick_fraction_per_node``: sampled;
    None for a node without a contact), and how often the bit breaks loose over the tail (``break_aways``). The
    bit's period is :func:`classify`'s (exact, when the run is periodic) or :func:`stick_slip_period`'s."""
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
    return {
        "drive_torque": {
            "max": float(torque.max()),
            "min": float(torque.min()),
            "mean_tail": float(tq_tail.mean()) if tq_tail.size else None,
            "swing_tail": float(np.ptp(tq_tail)) if tq_tail.size else None,
        },
        "speeds": speeds,
        "stick_fraction_per_node": fractions,
        "break_aways": int(_break_aways(traj, tail_start).size),
    }


def stick_slip_period(traj: Trajectory, tail_start: float) -> float | None:
    """The period [s] of the strongest line in the top-drive torque's spectrum over t >= tail_start, when the bit
    breaks loose there: a stick-slip period for runs in which :func:`classify` finds no exact one (a long well's
    string). None when the bit does not break loose, or the torque is flat (a voltage drive's)."""
    if not _break_aways(traj, tail_start).size:
        return None
    tail = traj.t >= tail_start
    return _dominant_period(traj.t[tail], drive_torque(traj)[tail])


def _break_aways(traj: Trajectory, tail_start: float) -> npt.NDArray[np.float64]:
    """The times the bit breaks loose (stuck to slipping) at t >= tail_start; none without a bit contact."""
    bit = bit_contact(traj)
    if bit is None:
        return np.zeros(0)
    ev = traj.events
    return np.asarray(ev.t[(ev.contact == bit) & (ev.old_mode == 0) & (ev.new_mode != 0) & (ev.t >= tail_start)])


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
    xs = np.ascontiguousarray(xs, dtype=float)
    scale = np.maximum(np.ptp(y, axis=1), 1e-12) if y.shape[1] else np.ones(xs.shape[1])
    return KINDS[_unrecurring_kind(xs, np.ascontiguousarray(scale, dtype=float))]


#: Early stopping: the share of classify's tolerances a run must meet to end early. The margin (and, for an
#: equilibrium, its linear stability) is what makes the full-length run classify the same.
EARLY_MARGIN = 0.1
#: An equilibrium's neighbourhoods, as shares of max(1, its smallest speed): a run stops by linear decay only with
#: its primary states within LABEL_RADIUS (half the tolerance of drillnes.batch.identify_attractors, so it keeps
#: the equilibrium's label) and the bound of the linear decay within LINEAR_RADIUS at all later times (far inside
#: the slip region, where the linearisation holds).
LABEL_RADIUS = 5e-5
LINEAR_RADIUS = 1e-2


# The packed early-stopping rule (RecurrenceStop.packed): float parameters by index, verdict kinds.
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


class PackedRule(NamedTuple):
    """An early-stopping rule as compiled code takes it (:attr:`RecurrenceStop.packed`):
    the index layout ``ip`` (counts, then the primary, angle, absorber-node and speed indices), the RS_*
    tolerances and times ``fp``, the equilibrium ``x_eq``, the decay rates of its eigenvectors, the real and
    imaginary parts of their inverse, and the weights of the primary states in them."""

    ip: npt.NDArray[np.int64]
    fp: npt.NDArray[np.float64]
    x_eq: npt.NDArray[np.float64]
    rates: npt.NDArray[np.float64]
    inv_re: npt.NDArray[np.float64]
    inv_im: npt.NDArray[np.float64]
    weights: npt.NDArray[np.float64]


@njit(cache=True)
def _verdict(
    ts: npt.NDArray[np.float64],
    ys: npt.NDArray[np.float64],
    sec_t: npt.NDArray[np.float64],
    sec_x: npt.NDArray[np.float64],
    x: npt.NDArray[np.float64],
    modes: npt.NDArray[np.int64],
    t: float,
    rule: PackedRule,
) -> tuple[int, float]:
    """The early-stopping verdict at time t (RecurrenceStop's rules, packed): (0, 0) go on, (KIND_PERIODIC, span)
    or (KIND_EQUILIBRIUM, span)."""
    ip, fp, x_eq = rule.ip, rule.fp, rule.x_eq
    rates, inv_re, inv_im, weights = rule.rates, rule.inv_re, rule.inv_im, rule.weights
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
def advance_until_settled(
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    ks: K.KernelSettings,
    x: npt.NDArray[np.float64],
    modes: npt.NDArray[np.int64],
    t_end: float,
    t_pause: float,
    cur: K.Cursor,
    b: K.Buffers,
    rule: PackedRule,
) -> tuple[int, K.CursorFields, BufferFields, float, int, float]:
    """The run loop (:func:`drillnes.solvers.run.run`), paused every RS_CHECK_EVERY s and judged by _verdict
    without leaving compiled code. Returns (status, the cursor's fields, the buffers' fields, next pause, kind,
    span): DONE with kind > 0 where the verdict stopped it; any status but PAUSED is handed back."""
    while True:
        status, fields, buffer_fields = run(fpar, ipar, ks, x, modes, t_end, t_pause, cur, b)
        if status != K.PAUSED:
            return status, fields, buffer_fields, t_pause, 0, 0.0
        cur = K.Cursor(*fields)
        b = K.Buffers(*buffer_fields)
        t_pause = cur.t + rule.fp[RS_CHECK_EVERY]
        sec_t, sec_x = _section_records(b, cur.i_mon, cur.t - rule.fp[RS_WINDOW])
        kind, span = _verdict(
            b.t_eval[: cur.i_eval],
            b.out_y[: cur.i_eval],
            sec_t,
            sec_x,
            x,
            modes,
            cur.t,
            rule,
        )
        if kind != 0:
            return K.DONE, fields, buffer_fields, t_pause, kind, span


def unused_rule(n_states: int) -> PackedRule:
    """Arrays of a packed rule's types (:attr:`RecurrenceStop.packed`) for a compiled loop that stops no run early
    and ignores them."""
    return PackedRule(
        np.zeros(3, dtype=np.int64),
        np.zeros(11),
        np.zeros(n_states),
        np.zeros(n_states),
        np.zeros((n_states, n_states)),
        np.zeros((n_states, n_states)),
        np.zeros((0, n_states)),
    )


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
        s = SteadyState(
            kind="equilibrium",
            bit_min=s.bit_min,
            bit_max=s.bit_max,
            period=None,
            stick_fraction=0.0,
            multiplicity=None,
            tail_start=s.tail_start,
            settings=s.settings,
        )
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
        model: Chain,
        drive_value: float | None,
        *,
        window: float = 30.0,
        check_every: float = 2.5,
        settle_by: float | None = None,
        eq_tol: float = EQ_TOL,
        nes_creep_tol: float = NES_CREEP_TOL,
        period_tol: float = PERIOD_TOL,
    ) -> None:
        from .integrate import check_model
        from .physics import balance, field

        chain = check_model(model)
        if drive_value is not None:
            chain = chain.with_drive_parameter(drive_value)
        self.window, self.check_every = float(window), float(check_every)
        self.settle_by = None if settle_by is None else float(settle_by)
        self.eq_tol, self.nes_creep_tol, self.period_tol = eq_tol, nes_creep_tol, period_tol
        n = chain.n_nodes
        self.angles, self.absorber_nodes = absorber_indices(chain)
        self.primary: npt.NDArray[np.int64] = np.setdiff1d(
            np.arange(chain.n_states), np.r_[self.angles, self.angles + 1]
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
        self.packed = PackedRule(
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
        _, _, _, rates, inv_re, inv_im, weights = self.packed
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
            ts, ys, sec_t, np.ascontiguousarray(sec_x[:, :n]), view.x, view.modes, view.t, self.packed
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
    ) -> tuple[int, K.Cursor, K.Buffers, float, Settled | None]:
        """Run the kernel to the verdict, to t_end or to a failure, judging every pause in compiled code (no
        Python between pauses). Returns (status, cursor, buffers (enlarged where they filled), next pause,
        Settled or None)."""
        # The compiled loop hands the buffers back as arrays, which numba boxes by calling Python code: an
        # interruption must not land there (see drillnes.solvers.kernel.CursorFields), so it waits for the end.
        with interrupts.deferred():
            status, fields, buffer_fields, t_pause, kind, span = advance_until_settled(
                fpar, ipar, ks, x, modes, float(t_end), float(t_pause), cur, buffers, self.packed
            )
        return status, K.Cursor(*fields), K.Buffers(*buffer_fields), t_pause, self._settled(kind, span)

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

import numpy as np

from .integrate import Trajectory

EQ_TOL = 1e-5            # rad, rad/s: range of alpha, omega_u, omega_l over the tail
NES_CREEP_TOL = 1e-3     # rad/s: |omega_a - omega_l| allowed for the slow cubic creep
PERIOD_TOL = 1e-5        # relative return distance at the section
MAX_MULTIPLICITY = 8     # largest m tried for period-m orbits
TAIL_FRACTION = 0.25
COMPLEX_MIN_CROSSINGS = 30  # section crossings in the tail needed to call a non-repeating motion complex
CONVERGING_FACTOR = 0.5     # return distance shrinking below this share over the tail: still converging
KINDS = ("equilibrium", "periodic", "unsettled", "complex")


@dataclass(frozen=True)
class SteadyState:
    kind: str                      # one of KINDS
    wl_min: float                  # rad/s, over the tail
    wl_max: float
    period: float | None           # s, when periodic
    stick_fraction: float          # share of the period (or of the tail) with the lower disc stuck
    multiplicity: int | None       # section crossings per period, when periodic
    tail_start: float              # s
    settings: dict

    def to_dict(self) -> dict:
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


def classify(traj: Trajectory, tail: float | None = None, eq_tol: float = EQ_TOL,
             nes_creep_tol: float = NES_CREEP_TOL, period_tol: float = PERIOD_TOL) -> SteadyState:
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
        creep = max((float(np.max(np.abs(y[a + 1] - y[chain.omega_index(ab.node)])))
                     for a, ab in zip(angles, chain.absorbers)), default=0.0)
        if np.all(primary_range < eq_tol) and creep < nes_creep_tol:
            return SteadyState("equilibrium", wl_min, wl_max, None, stuck_tail / tail, None, t_a, settings)

    ts = mon.section_t[mon.section_t >= t_a]
    xs = mon.section_x[mon.section_t >= t_a]
    if ts.size >= 3:
        scale = np.maximum(np.ptp(y, axis=1), 1e-12)[:, None] if y.shape[1] else 1.0
        for mult in range(1, min(MAX_MULTIPLICITY, ts.size - 1) + 1):
            pairs = min(ts.size - mult, 2 * mult)
            d = (xs[-pairs:] - xs[-pairs - mult:-mult]).T / scale
            if np.max(np.abs(d)) < period_tol:
                periods = ts[-pairs:] - ts[-pairs - mult:-mult]
                period = float(periods[-1])
                stuck = stuck_time(traj, t_end - period, t_end) if period <= tail else stuck_tail
                return SteadyState("periodic", wl_min, wl_max, period, stuck / period, mult, t_a, settings)
    kind = classify_unrecurring(xs, y)
    return SteadyState(kind, wl_min, wl_max, None, stuck_tail / tail if tail > 0 else 0.0, None, t_a, settings)


def drive_torque(traj: Trajectory) -> np.ndarray:
    """The drive's torque on node 0 along the trajectory [N m] (k_m u, the constant torque, or the PI law)."""
    from .physics import field

    fpar, ipar = traj.chain.with_drive_parameter(traj.u_c).packed()
    out = np.empty(traj.t.size)
    field.drive_torque_series(np.ascontiguousarray(traj.y), fpar, ipar, out)
    return out


def string_summary(traj: Trajectory, tail_start: float) -> dict:
    """What a drilling engineer reads off a run: the drive torque [N m] (``max``, ``min`` over the whole run,
    ``mean_tail`` and ``swing_tail`` (max - min) over t >= tail_start), the speeds of the top and the bit over
    the tail [rad/s], the share of the tail each node's contact is stuck (sampled; None for a node without a
    contact), and the bit's stick-slip over the tail (how often it breaks loose, ``break_aways``, and, when it
    does, the ``period`` of the strongest line in the top-drive torque's spectrum [s])."""
    torque = drive_torque(traj)
    tail = traj.t >= tail_start
    chain = traj.chain
    speeds = {}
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
    onsets = (ev.t[(ev.contact == bit) & (ev.old_mode == 0) & (ev.new_mode != 0) & (ev.t >= tail_start)]
              if bit is not None else np.zeros(0))
    return {"drive_torque": {"max": float(torque.max()), "min": float(torque.min()),
                             "mean_tail": float(tq_tail.mean()) if tq_tail.size else None,
                             "swing_tail": float(np.ptp(tq_tail)) if tq_tail.size else None},
            "speeds": speeds, "stick_fraction": fractions,
            "stick_slip": {"break_aways": int(onsets.size),
                           "period": _dominant_period(traj.t[tail], tq_tail) if onsets.size else None}}


def _dominant_period(t: np.ndarray, signal: np.ndarray) -> float | None:
    """The period [s] of the strongest spectral line of a uniformly sampled signal (its mean removed), refined
    by a parabola through the peak's neighbours; None for fewer than 16 samples or a flat signal."""
    if t.size < 16 or np.ptp(signal) == 0:
        return None
    spectrum = np.abs(np.fft.rfft((signal - signal.mean()) * np.hanning(t.size)))
    k = int(np.argmax(spectrum[1:])) + 1
    if 1 <= k < spectrum.size - 1:
        a, b, c = np.log(spectrum[k - 1:k + 2] + 1e-300)
        k = k + 0.5 * (a - c) / (a - 2 * b + c)
    return float((t[-1] - t[0] + (t[1] - t[0])) / k)


def classify_unrecurring(xs: np.ndarray, y: np.ndarray) -> str:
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
    returns = np.array([min(np.max(np.abs(xs[k] - xs[k - m]) / scale) for m in range(1, m_max + 1))
                        for k in range(m_max, xs.shape[0])])
    third = max(1, returns.size // 3)
    early, late = np.median(returns[:third]), np.median(returns[-third:])
    if late < CONVERGING_FACTOR * early:
        return "unsettled"
    return "complex"

"""Integration of the differential inclusion: exact event-driven stick/slip, or Leine's switch model.

One front function, :func:`simulate`, returns a :class:`Trajectory` shaped like scipy's ``OdeResult``
(``t``, ``y`` with one row per state, ``status``, ``message``, ``success``) plus disc modes, the list of
switching events, Poincare-section and extremum records, energy quadratures and counters.

``method="event"`` (default): Dormand-Prince 5(4) on each smooth mode; every switching event (a disc's speed
reaching zero, a stuck disc's applied torque reaching its static limit, velocity reversal) is located on the
dense output by regula falsi, the step is cut there and the integration restarts in the new mode. Both discs
switch independently. An event function that has the same sign at both ends of a step but dips through zero
inside it (a shallow dip of a speed through zero: grazing) is found from its minimum inside the step; the exit
of a mode entered on its own surface (a reversal at zero speed followed by a stop after microseconds) is found
from g / theta, which does not vanish at the step's start. Tangential events (grad(g)^T f- ~ 0, where the
saltation matrix is singular or undefined) are flagged and counted (``Events.flags``, ``stats``,
``Flow.tangential_t``).

``method="switch"``: Leine's switch model (Sec. 3.1): a band |omega| <= eta around each switching surface;
inside it, stick (friction equals the applied torque, plus a term ``J * push * omega`` that drives the
speed to zero at rate ``push``) when |T_app| <= T_s, otherwise transition (friction T_s sgn(T_app)). The
adaptive step-size control resolves the band. Results depend on eta: report it (``settings``).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import _kernels as K
from .model import Model, ParameterError, initial_state

MODE_NAMES = {K.STICK: "stick", K.SLIP_POS: "slip+", K.SLIP_NEG: "slip-"}
DISC_NAMES = ("upper", "lower")
STATUS_MESSAGES = {
    K.DONE: "integration reached t_end",
    K.MAX_STEPS: "maximum number of steps reached",
    K.STEP_UNDERFLOW: "step size underflow",
    K.ZENO: "event storm (Zeno behaviour): too many switching events in a vanishing time",
    K.NON_FINITE: "non-finite state",
}
EVENT_FLAGS = {"tangential": K.F_TANGENTIAL, "in_step": K.F_IN_STEP, "surface_exit": K.F_SURFACE_EXIT,
               "no_saltation": K.F_NO_SALTATION}
TANGENTIAL_TOL = K.TANGENTIAL_TOL
QUADRATURE_NAMES = ("motor_work", "upper_friction_dissipation", "lower_friction_dissipation",
                    "damper_dissipation")


class IntegrationError(RuntimeError):
    """The integration could not reach t_end; carries the time and state where it stopped."""

    def __init__(self, message: str, t: float, state: np.ndarray):
        super().__init__(f"{message} at t = {t:.9g} s, state = {np.array2string(state, precision=6)}")
        self.t = t
        self.state = state


@dataclass(frozen=True)
class SolverSettings:
    """Solver settings; all of them travel with saved results."""

    method: str = "event"
    rtol: float = 1e-9
    atol: float = 1e-11
    eta: float = 1e-5          # switch model: half-width of the band around omega = 0 [rad/s]
    push: float = 100.0        # switch model: rate driving omega to zero in the stick band [1/s]
    h_max: float = np.inf      # largest step [s]
    max_steps: int = 20_000_000

    def __post_init__(self):
        if self.method not in ("event", "switch"):
            raise ParameterError(f"unknown method {self.method!r}; use 'event' or 'switch'")
        for name in ("rtol", "atol", "eta", "h_max"):
            v = getattr(self, name)
            if not (v > 0) or np.isnan(v):
                raise ParameterError(f"{name} must be > 0, got {v}")
        if not (self.push >= 0 and np.isfinite(self.push)):
            raise ParameterError(f"push must be finite and >= 0, got {self.push}")
        if int(self.max_steps) < 1:
            raise ParameterError(f"max_steps must be >= 1, got {self.max_steps}")

    def attrs(self) -> dict:
        return {"method": self.method, "rtol": self.rtol, "atol": self.atol, "eta": self.eta,
                "push": self.push, "h_max": float(self.h_max), "max_steps": int(self.max_steps)}


@dataclass
class Events:
    """Switching events: time, disc (0 upper, 1 lower), old and new mode, extended state after the event.

    ``flags`` (bits ``EVENT_FLAGS``): ``tangential`` where the surface was reached tangentially,
    |grad(g)^T f-| <= ``TANGENTIAL_TOL`` |grad(g)| |f-| (the saltation matrix is singular or, where
    grad(g)^T f- = 0, undefined: ``no_saltation``); ``in_step`` for an event whose event function had the same
    sign at both ends of the solver step (found from its minimum inside the step: a grazing dip);
    ``surface_exit`` for the exit of a mode entered on its own surface (a disc that reversed or left stick at
    zero speed and stops again, possibly after microseconds). ``cosine`` is the cosine between grad(g) and f- (NaN for
    the switch model's band crossings)."""

    t: np.ndarray
    disc: np.ndarray
    old_mode: np.ndarray
    new_mode: np.ndarray
    state: np.ndarray
    flags: np.ndarray = None
    cosine: np.ndarray = None

    def __post_init__(self):
        if self.flags is None:
            self.flags = np.zeros(self.t.size, dtype=np.int8)
        if self.cosine is None:
            self.cosine = np.full(self.t.size, np.nan)

    def __len__(self):
        return self.t.size

    def flagged(self, name: str) -> np.ndarray:
        """Boolean mask of the events carrying flag ``name`` (a key of ``EVENT_FLAGS``)."""
        return (self.flags & EVENT_FLAGS[name]) != 0

    @property
    def tangential(self) -> np.ndarray:
        return self.flagged("tangential")

    def describe(self, i: int) -> str:
        names = [k for k, bit in EVENT_FLAGS.items() if self.flags[i] & bit]
        extra = f" [{', '.join(names)}]" if names else ""
        return (f"t={self.t[i]:.6f} s {DISC_NAMES[self.disc[i]]} disc: "
                f"{MODE_NAMES[int(self.old_mode[i])]} -> {MODE_NAMES[int(self.new_mode[i])]}{extra}")


@dataclass
class Monitors:
    """Located crossings of the Poincare section omega_l = ``section_level`` (upward) and extrema of
    omega_l while the lower disc slips (switch model: outside the band); each with its time and model state."""

    section_level: float
    section_t: np.ndarray
    section_x: np.ndarray
    max_t: np.ndarray
    max_x: np.ndarray
    min_t: np.ndarray
    min_x: np.ndarray


@dataclass
class Trajectory:
    """Result of :func:`simulate`, after ``scipy.integrate.OdeResult``.

    ``t`` (N,), ``y`` (n, N) model states in the layout of :mod:`drillnes.model`, ``modes`` (2, N) disc modes
    (0 stick, +1/-1 slip), ``quadratures`` (4, N) motor work and dissipations [J] since t0 (names in
    ``QUADRATURE_NAMES``), ``events``, ``monitors``, ``stats`` (steps, rejected, rhs_evals, events,
    tangential_events, in_step_events, surface_exits, wall_s)."""

    t: np.ndarray
    y: np.ndarray
    modes: np.ndarray
    quadratures: np.ndarray
    events: Events
    monitors: Monitors
    stats: dict
    status: int
    message: str
    model: Model
    u_c: float
    settings: SolverSettings
    t_final: float
    final_state: np.ndarray
    final_modes: np.ndarray = field(default_factory=lambda: np.zeros(2, dtype=np.int8))

    @property
    def success(self) -> bool:
        return self.status == K.DONE

    @property
    def tangential_t(self) -> np.ndarray:
        """Times of the tangential switching events (see :class:`Events`)."""
        return self.events.t[self.events.tangential]


def _grow(a: np.ndarray, new_len: int) -> np.ndarray:
    out = np.empty((new_len,) + a.shape[1:], dtype=a.dtype)
    out[: a.shape[0]] = a
    return out


def default_section_level(model: Model, u_c: float) -> float:
    """Speed of the slipping equilibrium at u_c (the natural Poincare level), or 0.1 rad/s below u_E."""
    from .equilibria import slipping_equilibrium_speed

    w = slipping_equilibrium_speed(model, u_c)
    return 0.1 if w is None else w


def _run_kernel(p, n, x, modes, t0, t_end, t_eval, settings: SolverSettings, level: float) -> dict:
    """Run the compiled kernel to t_end on the (extended) state ``x`` and ``modes``, both updated in place,
    growing the event and monitor buffers as needed."""
    m = x.size
    out_y = np.empty((t_eval.size, m))
    out_modes = np.empty((t_eval.size, 2), dtype=np.int8)
    cap = 1024
    ev_t = np.empty(cap)
    ev_disc = np.empty(cap, dtype=np.int8)
    ev_from = np.empty(cap, dtype=np.int8)
    ev_to = np.empty(cap, dtype=np.int8)
    ev_x = np.empty((cap, m))
    ev_flag = np.zeros(cap, dtype=np.int8)
    ev_cos = np.empty(cap)
    mon_t = np.empty(cap)
    mon_kind = np.empty(cap, dtype=np.int8)
    mon_x = np.empty((cap, m))
    counters = np.zeros(K.N_COUNTERS, dtype=np.int64)
    t, h, i_eval, i_ev, i_mon = t0, 0.0, 0, 0, 0
    switch = settings.method == "switch"
    wall = time.perf_counter()
    while True:
        status, t, h, i_eval, i_ev, i_mon = K.integrate_kernel(
            p, n, switch, settings.eta, settings.push, x, modes, t, t_end, h, settings.h_max,
            settings.rtol, settings.atol, int(settings.max_steps), t_eval, i_eval, out_y, out_modes,
            ev_t, ev_disc, ev_from, ev_to, ev_x, ev_flag, ev_cos, i_ev, mon_t, mon_kind, mon_x, i_mon, level,
            counters)
        if status != K.BUFFER_FULL:
            break
        if ev_t.size - i_ev < 4:
            ev_t, ev_disc, ev_from, ev_to, ev_x, ev_flag, ev_cos = (
                _grow(a, 2 * ev_t.size) for a in (ev_t, ev_disc, ev_from, ev_to, ev_x, ev_flag, ev_cos))
        if mon_t.size - i_mon < 8:
            mon_t, mon_kind, mon_x = (_grow(a, 2 * mon_t.size) for a in (mon_t, mon_kind, mon_x))
    wall = time.perf_counter() - wall
    return {"status": status, "t": t, "y": out_y, "modes": out_modes, "i_eval": i_eval, "wall": wall,
            "events": (ev_t, ev_disc, ev_from, ev_to, ev_x, i_ev), "event_flags": ev_flag[:i_ev].copy(),
            "event_cosine": ev_cos[:i_ev].copy(), "monitors": (mon_t, mon_kind, mon_x, i_mon),
            "counters": counters}


def _stats(counters, wall: float) -> dict:
    return {"steps": int(counters[K.C_STEPS]), "rejected": int(counters[K.C_REJECTED]),
            "rhs_evals": int(counters[K.C_RHS]), "events": int(counters[K.C_EVENTS]),
            "tangential_events": int(counters[K.C_TANGENTIAL]), "in_step_events": int(counters[K.C_IN_STEP]),
            "surface_exits": int(counters[K.C_SURFACE_EXIT]), "wall_s": wall}


@dataclass
class Flow:
    """Result of :func:`flow_with_monodromy`: the end state, the fundamental matrix, the end modes, the
    switching events on the way (disc, new mode, time, flags as in :class:`Events`), located extrema of
    omega_l and counters. ``tangential_t``: times of the tangential events (see :class:`Events`); at those the
    flow map is not differentiable and the monodromy is unreliable (where grad(g)^T f- = 0 exactly no
    saltation matrix was applied at all: ``no_saltation_t``)."""

    x: np.ndarray
    monodromy: np.ndarray
    modes: np.ndarray
    event_t: np.ndarray
    event_disc: np.ndarray
    event_new_mode: np.ndarray
    omega_l_max: float
    omega_l_min: float
    stats: dict
    event_flags: np.ndarray = None

    @property
    def tangential_t(self) -> np.ndarray:
        return self.event_t[(self.event_flags & K.F_TANGENTIAL) != 0]

    @property
    def no_saltation_t(self) -> np.ndarray:
        return self.event_t[(self.event_flags & K.F_NO_SALTATION) != 0]

    def stick_count(self, disc: int) -> int:
        """Number of times the disc (0 upper, 1 lower) starts to stick."""
        return int(np.sum((self.event_disc == disc) & (self.event_new_mode == K.STICK)))


def flow_with_monodromy(model: Model, u_c: float, x0, t_end: float, settings: SolverSettings | None = None,
                        variational: bool = True) -> Flow:
    """Flow map from x(0) = x0 over ``t_end`` and its Jacobian, integrating the variational equations on every
    smooth segment and applying the saltation matrix at every switching event (event-driven method only).
    With ``variational=False`` only the flow map is computed (``monodromy`` is None)."""
    settings = settings or SolverSettings()
    if settings.method != "event":
        raise ParameterError("the monodromy needs the event-driven method")
    n = model.n_states
    p = model.parameter_vector(u_c)
    x = np.zeros(n + n * n if variational else n)
    x[:n] = initial_state(model, x0)
    if variational:
        x[n:] = np.eye(n).ravel()
    start = x[:n].copy()
    modes = np.zeros(2, dtype=np.int64)
    K.initial_modes(x, p, n, modes)
    raw = _run_kernel(p, n, x, modes, 0.0, float(t_end), np.empty(0), settings, np.inf)
    if raw["status"] != K.DONE:
        raise IntegrationError(STATUS_MESSAGES[int(raw["status"])], float(raw["t"]), x[:n].copy())
    stats = _stats(raw["counters"], raw["wall"])
    ev_t, ev_disc, _, ev_to, _, i_ev = raw["events"]
    mon_t, mon_kind, mon_x, i_mon = raw["monitors"]
    kinds = mon_kind[:i_mon]
    wl = np.concatenate([[start[2], x[2]], mon_x[:i_mon][kinds != K.SECTION, 2]])
    ev_disc, ev_to = ev_disc[:i_ev].copy(), ev_to[:i_ev].copy()
    if np.any((ev_disc == 1) & (ev_to == K.STICK)):
        wl = np.append(wl, 0.0)
    mono = x[n:].reshape(n, n).copy() if variational else None
    return Flow(x[:n].copy(), mono, modes.astype(np.int8), ev_t[:i_ev].copy(), ev_disc,
                ev_to, float(wl.max()), float(wl.min()), stats, raw["event_flags"])


#: Upper bounds of what one simulated second adds to a trajectory's buffers besides its samples: switching
#: events and records of the Poincare section and of omega_l's extrema. Runs over U_RANGE, with and without
#: NES, store at most ~0.5 of each per second; the bounds leave a factor 4.
EVENTS_PER_S = 2.0
RECORDS_PER_S = 2.0


def available_memory() -> int | None:
    """Bytes of memory available to this process (MemAvailable, within a cgroup limit), None if unknown."""
    avail = None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            avail = None
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit != "max":
            used = int(Path("/sys/fs/cgroup/memory.current").read_text())
            # The page cache counts as used but is given back under pressure (like MemAvailable).
            for line in Path("/sys/fs/cgroup/memory.stat").read_text().splitlines():
                if line.startswith("inactive_file "):
                    used -= int(line.split()[1])
            room = int(limit) - used
            avail = room if avail is None else min(avail, room)
    except (OSError, ValueError):
        pass
    return avail


def _size(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} B"


def trajectory_memory(n_states: int, t_end: float, samples: float, quadratures: bool = True) -> float:
    """Bytes one simulation to ``t_end`` with ``samples`` saved samples needs at its peak: the kernel's sample
    buffers (time, extended state, disc modes) and the trajectory's copies of them, and the event and record
    buffers, which grow with t_end (doubled when full: up to 3x while growing)."""
    m = n_states + (4 if quadratures else 0)           # extended state: the energy quadratures ride along
    per_sample = 8 + 8 * m + 2 + (8 + 8 * m + 2)        # t_eval, y, modes; then the Trajectory's copies
    per_event = 8 + 3 + 1 + 8 + 8 * m                  # time, disc and modes, flag, cosine, state
    per_record = 8 + 1 + 8 * m
    return samples * per_sample + 3 * t_end * (EVENTS_PER_S * per_event + RECORDS_PER_S * per_record)


def check_memory(need: float, what: str, advice: str) -> None:
    """Raise a ParameterError when ``need`` bytes exceed 80 % of the memory available, before allocating."""
    avail = available_memory()
    if avail is not None and need > 0.8 * avail:
        raise ParameterError(f"{what} would need about {_size(need)} of memory, more than the {_size(avail)} "
                             f"available; {advice}")


def simulate(model: Model, u_c: float, t_end: float = 400.0, x0=None, *, t0: float = 0.0,
             t_eval=None, dt: float = 0.01, settings: SolverSettings | None = None,
             section_level: float | None = None, quadratures: bool = True, raise_on_failure: bool = True,
             **solver_options) -> Trajectory:
    """Integrate the drill string (with its NES, if any) at constant input voltage ``u_c`` [V].

    ``x0``: initial state (rest when None). ``t_eval``: sample times (default every ``dt`` s from t0 to
    t_end). ``settings`` or keyword ``solver_options`` (``method``, ``rtol``, ``atol``, ``eta``, ``push``,
    ``h_max``, ``max_steps``) choose the solver. ``quadratures=False`` skips the energy integrals (a little
    faster; ``Trajectory.quadratures`` is then empty). A run that cannot reach ``t_end`` raises
    :class:`IntegrationError` naming time and state (or, with ``raise_on_failure=False``, returns the partial
    result with ``success`` False)."""
    if settings is None:
        settings = SolverSettings(**solver_options)
    elif solver_options:
        raise TypeError("give either settings or solver options, not both")
    t0 = float(t0)
    t_end = float(t_end)
    if not np.isfinite(t_end) or t_end <= t0:
        raise ParameterError(f"t_end must be finite and > t0 = {t0}, got {t_end}")
    n = model.n_states
    p = model.parameter_vector(u_c)
    m = n + K.N_QUAD if quadratures else n
    x = np.zeros(m)
    x[:n] = initial_state(model, x0)
    if t_eval is None:
        if not dt > 0:
            raise ParameterError(f"dt must be > 0, got {dt}")
        check_memory(trajectory_memory(n, t_end - t0, np.floor((t_end - t0) / dt) + 1, quadratures),
                     f"a simulation to t_end = {t_end:g} s sampled every {dt:g} s", "shorten it or sample less often")
        t_eval = np.arange(0, int(np.floor((t_end - t0) / dt + 1e-9)) + 1) * dt + t0
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or np.any(np.diff(t_eval) < 0) or (t_eval.size and (t_eval[0] < t0 or t_eval[-1] > t_end)):
        raise ParameterError("t_eval must be sorted and lie within [t0, t_end]")
    level = default_section_level(model, u_c) if section_level is None else float(section_level)

    switch = settings.method == "switch"
    modes = np.zeros(2, dtype=np.int64)
    if switch:
        for d in range(2):
            modes[d] = K.switch_mode(d, x, p, n, settings.eta)
    else:
        K.initial_modes(x, p, n, modes)
    raw = _run_kernel(p, n, x, modes, t0, t_end, t_eval, settings, level)
    status, t, wall = raw["status"], raw["t"], raw["wall"]
    out_y, out_modes, i_eval = raw["y"], raw["modes"], raw["i_eval"]
    ev_t, ev_disc, ev_from, ev_to, ev_x, i_ev = raw["events"]
    mon_t, mon_kind, mon_x, i_mon = raw["monitors"]
    counters = raw["counters"]
    kinds = mon_kind[:i_mon]
    mt, mx = mon_t[:i_mon], mon_x[:i_mon, :n]
    monitors = Monitors(level, mt[kinds == K.SECTION], mx[kinds == K.SECTION],
                        mt[kinds == K.OMEGA_L_MAX], mx[kinds == K.OMEGA_L_MAX],
                        mt[kinds == K.OMEGA_L_MIN], mx[kinds == K.OMEGA_L_MIN])
    events = Events(ev_t[:i_ev].copy(), ev_disc[:i_ev].copy(), ev_from[:i_ev].copy(), ev_to[:i_ev].copy(),
                    ev_x[:i_ev].copy(), raw["event_flags"], raw["event_cosine"])
    stats = _stats(counters, wall)
    result = Trajectory(
        t=t_eval[:i_eval].copy(), y=out_y[:i_eval, :n].T.copy(), modes=out_modes[:i_eval].T.copy(),
        quadratures=out_y[:i_eval, n:].T.copy(), events=events, monitors=monitors, stats=stats,
        status=int(status), message=STATUS_MESSAGES[int(status)], model=model, u_c=float(u_c),
        settings=settings, t_final=float(t), final_state=x[:n].copy(), final_modes=modes.astype(np.int8))
    if status != K.DONE and raise_on_failure:
        raise IntegrationError(result.message, float(t), x[:n].copy())
    return result


def vector_field(model: Model, u_c: float, x, modes) -> np.ndarray:
    """The model's vector field at state ``x`` in the given disc modes (0 stick, +1/-1 slip)."""
    n = model.n_states
    out = np.empty(n)
    K.rhs_model(np.asarray(x, dtype=float), np.asarray(modes, dtype=np.int64), model.parameter_vector(u_c), n, out)
    return out

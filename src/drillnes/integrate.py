"""Integration of the differential inclusion: exact event-driven stick/slip, or Leine's switch model.

One front function, :func:`simulate`, returns a :class:`Trajectory` shaped like scipy's ``OdeResult``
(``t``, ``y`` with one row per state, ``status``, ``message``, ``success``) plus contact modes, the list of
switching events, Poincare-section and extremum records, energy quadratures and counters. The model is a
:class:`drillnes.physics.Chain` (the paper's rig is its preset :func:`drillnes.physics.presets.rig`); the compiled
kernel is :mod:`drillnes.solvers.kernel`.

``method="event"`` (default): Dormand-Prince 5(4) on each smooth mode; every switching event (a contact's
speed reaching zero, a stuck contact's applied torque reaching its static limit, velocity reversal) is located
on the dense output by regula falsi, the step is cut there and the integration restarts in the new mode.
Every contact switches independently. An event function that has the same sign at both ends of a step but dips through zero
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

import time
from dataclasses import dataclass, field, fields
from functools import lru_cache
from typing import TYPE_CHECKING, Any, Protocol, cast

import numpy as np
import numpy.typing as npt

from . import interrupts, progress
from .checks import check_instance, check_integer, check_real, check_reals, check_state, describe
from .errors import IntegrationError as IntegrationError  # importable from here too
from .errors import ParameterError
from .memory import check_memory
from .physics import Chain, balance
from .physics import field as F
from .physics.codegen import count_steps, topology
from .solvers import kernel as K
from .solvers.run import run

MODE_NAMES = {F.STICK: "stick", F.SLIP_POS: "slip+", F.SLIP_NEG: "slip-"}
STATUS_MESSAGES = {
    K.DONE: "integration reached t_end",
    K.MAX_STEPS: "maximum number of steps reached",
    K.STEP_UNDERFLOW: "step size underflow",
    K.ZENO: "event storm (Zeno behaviour): too many switching events in a vanishing time",
    K.NON_FINITE: "non-finite state",
}
EVENT_FLAGS = {
    "tangential": K.F_TANGENTIAL,
    "in_step": K.F_IN_STEP,
    "surface_exit": K.F_SURFACE_EXIT,
    "no_saltation": K.F_NO_SALTATION,
}
TANGENTIAL_TOL = K.TANGENTIAL_TOL

if TYPE_CHECKING:
    import xarray as xr

    class EarlyStop(Protocol):
        """An early-stopping rule (see :func:`simulate`): called with a :class:`KernelView` at every pause, every
        ``check_every`` s; a result other than None ends the run (``Trajectory.settled``)."""

        check_every: float

        def __call__(self, view: KernelView) -> object: ...


#: What a model argument of the public functions takes.
MODEL_EXPECTS = "a drillnes Chain (drillnes.preset(), drillnes.io.load_model(path))"


def check_model(value: object, name: str = "model") -> Chain:
    """``value`` when it is a model (a :class:`Chain`); else a ParameterError naming ``name``."""
    return cast(Chain, check_instance(value, Chain, name, MODEL_EXPECTS))


@lru_cache(maxsize=256)
def _packed(chain: Chain) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64], int]:
    fpar, ipar = chain.packed()
    fpar.flags.writeable = False
    ipar.flags.writeable = False
    return fpar, ipar, chain.drive_parameter_slot()


def drive_parameter_slot(model: Chain) -> int:
    """Index into the packed ``fpar`` of the model's drive parameter (:meth:`Chain.drive_parameter_slot`)."""
    return _packed(check_model(model))[2]


def packed_at(model: Chain, drive_value: float | None) -> tuple[Chain, npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """(chain, fpar, ipar) of a model with its drive parameter (:attr:`Chain.drive_path`; the rig's voltage
    u_c) set to ``drive_value``, or as the chain says when ``drive_value`` is None."""
    chain = check_model(model)
    fpar, ipar, slot = _packed(chain)
    fpar = fpar.copy()
    if drive_value is not None:
        fpar[slot] = check_real(drive_value, chain.drive_label)
    return chain, fpar, ipar


def drive_parameter_value(model: Chain, drive_value: float | None) -> float:
    """``drive_value``, or the chain's own drive parameter's value when None."""
    if drive_value is not None:
        return float(drive_value)
    chain = check_model(model)
    return float(getattr(chain.drive, chain.drive.parameter))


def quadrature_names(model: Chain) -> tuple[str, ...]:
    """Names of a trajectory's energy quadratures (:attr:`Trajectory.quadratures` rows) [J]."""
    return check_model(model).quadrature_names


def state_units(name: str) -> str:
    """Unit of a state of that name: twists and angles rad, speeds rad/s, the loop's integral rad, the
    impedance loop's torque mean N m."""
    if name == "torque_mean":
        return "N m"
    return "rad/s" if name.startswith("omega") or name == "pi_reference" else "rad"


def state_long_name(name: str, chain: Chain | None = None) -> str:
    """A readable name of a state: its preset's (the rig's ``omega_l``), else from a chain's ``alpha[i]``,
    ``omega[i]``, ``alpha_a[j]``, ``omega_a[j]`` and drive states."""
    preset_name = chain.names.long_name(name) if chain is not None else None
    if preset_name is not None:
        return preset_name
    base, _, rest = name.partition("[")
    i = rest.rstrip("]")
    return {
        "alpha": f"twist of spring {i}: theta[{i}] - theta[{int(i) - 1 if i.isdigit() else i}]",
        "omega": f"speed of node {i}",
        "alpha_a": f"twist of absorber {i} on its node",
        "omega_a": f"speed of absorber {i}",
        "pi_integral": "speed loop's integral of its error",
        "pi_reference": "speed loop's lagged reference",
        "torque_mean": "running mean of the string torque at the top",
    }.get(base, name)


def state_of(model: Chain, x0: npt.ArrayLike | None = None) -> npt.NDArray[np.float64]:
    """Validated initial state in the model's layout (rest when ``x0`` is None; :func:`drillnes.checks.check_state`)."""
    return check_state(x0, check_model(model))


#: Largest tolerances that still mean something (SolverSettings refuses larger ones). rtol: beyond 10 % a step
#: that changes the state by a tenth of its size passes the error test and the explicit method runs unstable
#: (rtol = 10 gives bit speeds of -3.6e13 rad/s). atol, in the states' units (rad, rad/s; J for the energy
#: integrals): above 1e-3 the error allowed rivals the smallest motions resolved (the NES twist creeps through
#: 1e-2 rad, a stuck contact's speed is exactly 0). eta, the switch model's band half-width [rad/s]: wider than
#: 0.1 it is a sizeable part of the Stribeck velocity (1.43 rad/s in Table 2), no longer an approximate stick.
MAX_RTOL, MAX_ATOL, MAX_ETA = 0.1, 1e-3, 0.1


def check_settings(settings: object, name: str = "settings") -> SolverSettings:
    """``settings`` when it is a SolverSettings, the default ones for None; else a ParameterError naming
    ``name`` (a dict of options goes through ``SolverSettings(**options)``)."""
    if settings is None:
        return SolverSettings()
    return cast(
        SolverSettings,
        check_instance(settings, SolverSettings, name, "a drillnes.SolverSettings (SolverSettings(**options)) or None"),
    )


def check_trajectory(value: object, name: str = "traj") -> Trajectory:
    """``value`` when it is a :class:`Trajectory`; else a ParameterError naming ``name``."""
    return cast(Trajectory, check_instance(value, Trajectory, name, "a Trajectory (the result of drillnes.simulate)"))


@dataclass(kw_only=True, frozen=True)
class SolverSettings:
    """Solver settings; all of them travel with saved results."""

    method: str = "event"
    rtol: float = 1e-9
    atol: float = 1e-11
    eta: float = 1e-5  # switch model: half-width of the band around omega = 0 [rad/s]
    push: float = 100.0  # switch model: rate driving omega to zero in the stick band [1/s]
    h_max: float = np.inf  # largest step [s]
    max_steps: int = 20_000_000

    def __post_init__(self) -> None:
        if not isinstance(self.method, str) or self.method not in ("event", "switch"):
            raise ParameterError(f"unknown method {self.method!r}; use 'event' or 'switch'")
        for name, top in (("rtol", MAX_RTOL), ("atol", MAX_ATOL), ("eta", MAX_ETA)):
            v = check_real(getattr(self, name), name)
            if not 0 < v <= top:
                raise ParameterError(f"{name} must be in (0, {top:g}], got {v:g}")
            object.__setattr__(self, name, v)
        h_max = check_real(self.h_max, "h_max", allow_inf=True)
        if not h_max > 0:
            raise ParameterError(f"h_max must be > 0, got {h_max:g}")
        push = check_real(self.push, "push")
        if not push >= 0:
            raise ParameterError(f"push must be finite and >= 0, got {push:g}")
        max_steps = check_integer(self.max_steps, "max_steps")
        if max_steps < 1:
            raise ParameterError(f"max_steps must be >= 1, got {max_steps}")
        object.__setattr__(self, "h_max", h_max)
        object.__setattr__(self, "push", push)
        object.__setattr__(self, "max_steps", max_steps)

    def attrs(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "rtol": self.rtol,
            "atol": self.atol,
            "eta": self.eta,
            "push": self.push,
            "h_max": float(self.h_max),
            "max_steps": int(self.max_steps),
        }


@dataclass(kw_only=True)
class Events:
    """Switching events: time, contact (numbered in node order: for the paper's rig 0 is the upper disc, 1 the
    lower disc), old and new mode, extended state after the event.

    ``flags`` (bits ``EVENT_FLAGS``): ``tangential`` where the surface was reached tangentially,
    |grad(g)^T f-| <= ``TANGENTIAL_TOL`` |grad(g)| |f-| (the saltation matrix is singular or, where
    grad(g)^T f- = 0, undefined: ``no_saltation``); ``in_step`` for an event whose event function had the same
    sign at both ends of the solver step (found from its minimum inside the step: a grazing dip);
    ``surface_exit`` for the exit of a mode entered on its own surface (a disc that reversed or left stick at
    zero speed and stops again, possibly after microseconds). ``cosine`` is the cosine between grad(g) and f- (NaN for
    the switch model's band crossings)."""

    t: npt.NDArray[np.float64]
    contact: npt.NDArray[np.int64]
    old_mode: npt.NDArray[np.int8]
    new_mode: npt.NDArray[np.int8]
    state: npt.NDArray[np.float64]
    flags: npt.NDArray[np.int8] | None = None  # None: no flags (filled in by __post_init__)
    cosine: npt.NDArray[np.float64] | None = None  # None: NaN (filled in by __post_init__)
    contact_names: tuple[str, ...] = ("upper disc", "lower disc")

    def __post_init__(self) -> None:
        if self.flags is None:
            self.flags = np.zeros(self.t.size, dtype=np.int8)
        if self.cosine is None:
            self.cosine = np.full(self.t.size, np.nan)

    def __len__(self) -> int:
        return self.t.size

    def flagged(self, name: str) -> npt.NDArray[np.bool_]:
        """Boolean mask of the events carrying flag ``name`` (a key of ``EVENT_FLAGS``)."""
        assert self.flags is not None  # set by __post_init__
        return (self.flags & EVENT_FLAGS[name]) != 0  # type: ignore[no-any-return]  # numpy: array != 0 is Any

    @property
    def tangential(self) -> npt.NDArray[np.bool_]:
        return self.flagged("tangential")

    def describe(self, i: int) -> str:
        assert self.flags is not None  # set by __post_init__
        names = [k for k, bit in EVENT_FLAGS.items() if self.flags[i] & bit]
        extra = f" [{', '.join(names)}]" if names else ""
        return (
            f"t={self.t[i]:.6f} s {self.contact_names[self.contact[i]]}: "
            f"{MODE_NAMES[int(self.old_mode[i])]} -> {MODE_NAMES[int(self.new_mode[i])]}{extra}"
        )


@dataclass(kw_only=True)
class Monitors:
    """Located crossings of the Poincare section omega_bit = ``section_level`` (upward) and extrema of the
    bit's speed omega_bit (omega_l on the paper's rig) while it slips (switch model: outside the band); each
    with its time and model state."""

    section_level: float
    section_t: npt.NDArray[np.float64]
    section_x: npt.NDArray[np.float64]
    max_t: npt.NDArray[np.float64]
    max_x: npt.NDArray[np.float64]
    min_t: npt.NDArray[np.float64]
    min_x: npt.NDArray[np.float64]


@dataclass(kw_only=True)
class Trajectory:
    """Result of :func:`simulate`, after ``scipy.integrate.OdeResult``.

    ``t`` (N,), ``y`` (n, N) model states in the layout of :mod:`drillnes.physics.chain` (for the paper's rig
    that of :mod:`drillnes.physics.chain`), ``modes`` (Nc, N) contact modes (0 stick, +1/-1 slip), ``quadratures``
    (Q, N) drive work and dissipations [J] since t0 (names: :func:`quadrature_names`), ``events``,
    ``monitors``, ``stats`` (steps, rejected, rhs_evals, events, tangential_events, in_step_events,
    surface_exits, wall_s). ``model`` is what was simulated, ``drive_value`` the drive parameter's value
    (the rig's voltage). ``settled``: what the ``early_stop`` rule concluded when it ended the run at
    ``t_final`` < t_end (None otherwise; ``stopped_early``)."""

    t: npt.NDArray[np.float64]
    y: npt.NDArray[np.float64]
    modes: npt.NDArray[np.int8]
    quadratures: npt.NDArray[np.float64]
    events: Events
    monitors: Monitors
    stats: dict[str, float]
    status: int
    message: str
    model: Chain
    drive_value: float
    settings: SolverSettings
    t_final: float
    final_state: npt.NDArray[np.float64]
    final_modes: npt.NDArray[np.int8] = field(default_factory=lambda: np.zeros(2, dtype=np.int8))
    settled: object = None

    @property
    def stopped_early(self) -> bool:
        return self.settled is not None

    @property
    def chain(self) -> Chain:
        """The torsional chain that was integrated (the model itself)."""
        return self.model

    @property
    def success(self) -> bool:
        return self.status == K.DONE

    @property
    def tangential_t(self) -> npt.NDArray[np.float64]:
        """Times of the tangential switching events (see :class:`Events`)."""
        return self.events.t[self.events.tangential]

    def to_xarray(self) -> xr.Dataset:
        """The trajectory as an ``xarray.Dataset`` following the CF conventions: each state, contact mode and
        energy quadrature over ``time`` (``units``, ``long_name``), the switching events along ``event``, and
        as attributes every model parameter, the drive parameter, the solver settings and the run's counters."""
        import xarray as xr

        from .version import __version__

        names = self.model.state_names
        data: dict[str, tuple[str, npt.NDArray[Any], dict[str, Any]]] = {
            name: ("time", self.y[i], {"units": state_units(name), "long_name": state_long_name(name, self.chain)})
            for i, name in enumerate(names)
        }
        for c, contact in enumerate(self.events.contact_names):
            name = f"mode_{contact.split()[0]}"  # the first word of its name: mode_upper, mode_node[2]
            data[name] = (
                "time",
                self.modes[c],
                {
                    "units": "1",
                    "long_name": f"contact mode at {contact}",
                    "flag_values": np.array([-1, 0, 1], dtype=np.int8),
                    "flag_meanings": "slip_negative stick slip_positive",
                    "description": f"contact at {contact}: 0 stick, +1 slip+, -1 slip-",
                },
            )
        for i, q in enumerate(quadrature_names(self.model)[: self.quadratures.shape[0]]):
            data[q] = ("time", self.quadratures[i], {"units": "J", "long_name": q.replace("_", " ") + " since t0"})
        ev = self.events
        data["event_time"] = ("event", ev.t, {"units": "s", "long_name": "time of the switching event"})
        data["event_contact"] = (
            "event",
            ev.contact,
            {
                "long_name": "contact that switched",
                "description": "contact index: " + ", ".join(f"{c} {name}" for c, name in enumerate(ev.contact_names)),
            },
        )
        data["event_old_mode"] = ("event", ev.old_mode, {"long_name": "contact mode before the event"})
        data["event_new_mode"] = ("event", ev.new_mode, {"long_name": "contact mode after the event"})
        attrs: dict[str, Any] = {
            "Conventions": "CF-1.10",
            "title": "drillnes trajectory",
            "source": f"drillnes {__version__}",
        }
        attrs.update({f"model_{k}": v for k, v in self.model.attrs().items()})
        attrs.update({f"solver_{k}": v for k, v in self.settings.attrs().items()})
        param = self.chain.drive_label
        attrs.update(
            {
                param: self.drive_value,
                f"{param}_units": self.chain.drive_unit,
                "t_final": self.t_final,
                "status": self.message,
                "steps": self.stats["steps"],
                "rhs_evals": self.stats["rhs_evals"],
                "events": self.stats["events"],
                "drillnes_version": __version__,
                "state_layout": ",".join(names),
            }
        )
        # The end of the run, wherever the sampling grid stops before it.
        # Its entries have the units of their states (rad, rad/s, ...): one CF units attribute cannot say so, so
        # the units stand beside the names, in the coordinate state_units.
        data["final_state"] = ("state", self.final_state, {"long_name": "state at t_final, in state_units"})
        time = {"units": "s", "standard_name": "time", "long_name": "time since the start of the run", "axis": "T"}
        coords = {
            "time": ("time", self.t, time),
            "state": ("state", np.array(names), {"long_name": "state name"}),
            "state_units": (
                "state",
                np.array([state_units(name) for name in names]),
                {"long_name": "unit of the state"},
            ),
        }
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def to_dataframe(self) -> Any:  # a pandas.DataFrame (pandas ships no type information)
        """The samples as a ``pandas.DataFrame`` indexed by time [s]: a column per state, contact mode and energy
        quadrature; ``frame.attrs["units"]`` maps each column to its unit."""
        ds = self.to_xarray()
        columns = [v for v in ds.data_vars if ds[v].dims == ("time",)]
        frame = ds[columns].to_dataframe()
        frame.attrs["units"] = {c: ds[c].attrs.get("units", "") for c in columns}
        return frame


def default_section_level(model: Chain, drive_value: float | None) -> float:
    """The natural Poincare level: the speed of the (fastest) all-slip equilibrium at the drive value,
    or 0.1 rad/s where there is none or where a voltage or torque drive is too weak to break every contact
    loose (below the sum of the static limits: u_E on the paper's rig)."""
    chain = check_model(model)
    if drive_value is not None:
        chain = chain.with_drive_parameter(drive_value)
    dr = chain.drive
    if not dr.speed_loop:
        # The drive's own validation sets the parameters of its kind: k_m and u for a voltage drive, else torque.
        torque = cast(float, dr.k_m) * cast(float, dr.u) if dr.kind == "voltage" else cast(float, dr.torque)
        if abs(torque) <= sum(nd.contact.T_s for nd in chain.nodes if nd.contact is not None):
            return 0.1
    speeds = balance.all_slip_speeds(chain)
    return speeds[-1] if speeds else 0.1


#: Events and monitor records the kernel's buffers hold at first (they double when full).
BUFFER_CAPACITY = 1024


def new_buffers(t_eval: npt.NDArray[np.float64], m: int, nc: int, capacity: int = BUFFER_CAPACITY) -> K.Buffers:
    """Empty kernel buffers for samples at ``t_eval`` of an extended state of size ``m`` with ``nc`` contacts,
    room for ``capacity`` events and monitor records."""
    return K.Buffers(
        t_eval=t_eval,
        out_y=np.empty((t_eval.size, m)),
        out_modes=np.empty((t_eval.size, nc), dtype=np.int8),
        ev_t=np.empty(capacity),
        ev_contact=np.empty(capacity, dtype=np.int64),
        ev_from=np.empty(capacity, dtype=np.int8),
        ev_to=np.empty(capacity, dtype=np.int8),
        ev_x=np.empty((capacity, m)),
        ev_flag=np.zeros(capacity, dtype=np.int8),
        ev_cos=np.empty(capacity),
        mon_t=np.empty(capacity),
        mon_kind=np.empty(capacity, dtype=np.int8),
        mon_x=np.empty((capacity, m)),
        counters=np.zeros(K.N_COUNTERS, dtype=np.int64),
    )


def kernel_settings(
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    settings: SolverSettings,
    level: float,
    extension: int,
    monitor_index: int,
) -> K.KernelSettings:
    """The kernel's settings for the packed chain: the solver's, the extension, the monitored speed and the
    Poincare level, and the topology whose kernels run it (:func:`drillnes.physics.codegen.topology`)."""
    return K.KernelSettings(
        switch=settings.method == "switch",
        eta=float(settings.eta),
        push=float(settings.push),
        rtol=float(settings.rtol),
        atol=float(settings.atol),
        h_max=float(settings.h_max),
        max_steps=int(settings.max_steps),
        extension=extension,
        monitor_index=monitor_index,
        section_level=float(level),
        topology=topology(fpar, ipar, settings.method == "switch"),
    )


def _run_kernel(
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    x: npt.NDArray[np.float64],
    modes: npt.NDArray[np.int64],
    t0: float,
    t_end: float,
    t_eval: npt.NDArray[np.float64],
    settings: SolverSettings,
    level: float,
    extension: int,
    monitor_index: int,
    early_stop: EarlyStop | None = None,
) -> dict[str, Any]:
    """Run the compiled kernel (the run loop :func:`drillnes.solvers.run.run`) to t_end on the (extended) state
    ``x`` and ``modes``, both updated in place. With ``early_stop`` (see :func:`simulate`) the kernel pauses
    every ``early_stop.check_every`` s and the run ends where ``early_stop(view)`` returns a verdict (or, for a
    rule with an ``advance`` method, where that compiled loop over the pauses returns one)."""
    buf = new_buffers(t_eval, x.size, modes.size)
    ks = kernel_settings(fpar, ipar, settings, level, extension, monitor_index)
    cur = K.Cursor(float(t0), 0.0, 0, 0, 0)
    wall = time.perf_counter()
    every = float(early_stop.check_every) if early_stop is not None else np.inf
    t_pause = float(t0) + every
    settled: object = None
    # A rule with ``advance`` judges its pauses in compiled code; any other is called from here at each pause.
    advance = getattr(early_stop, "advance", None)
    while True:
        interrupts.check()  # each kernel run is a safe point for an interruption (drillnes.interrupts)
        if advance is not None:
            status, cur, buf, t_pause, settled = advance(fpar, ipar, ks, x, modes, float(t_end), t_pause, cur, buf)
            if settled is not None:
                break
        else:
            # The run loop's Python form: a compiled call handing arrays back boxes them by calling Python code,
            # which an interruption breaks (see drillnes.solvers.kernel.CursorFields); the kernel's calls in it
            # hand back scalars, and arrays only where the buffers grew.
            status, fields, buffer_fields = run.py_func(fpar, ipar, ks, x, modes, float(t_end), t_pause, cur, buf)
            cur, buf = K.Cursor(*fields), K.Buffers(*buffer_fields)
        if status != K.PAUSED:
            break
        t_pause = cur.t + every
        assert early_stop is not None  # the kernel pauses only when there is a rule (t_pause < inf)
        settled = early_stop(KernelView(buf, cur, x, modes))
        if settled is not None:
            status = K.DONE
            break
    wall = time.perf_counter() - wall
    count_steps(fpar, ipar, ks.switch, int(buf.counters[K.C_STEPS] + buf.counters[K.C_REJECTED]), ks.topology)
    i_ev = cur.i_ev
    return {
        "status": status,
        "t": cur.t,
        "y": buf.out_y,
        "modes": buf.out_modes,
        "i_eval": cur.i_eval,
        "wall": wall,
        "events": (buf.ev_t, buf.ev_contact, buf.ev_from, buf.ev_to, buf.ev_x, i_ev),
        "event_flags": buf.ev_flag[:i_ev].copy(),
        "event_cosine": buf.ev_cos[:i_ev].copy(),
        "monitors": (buf.mon_t, buf.mon_kind, buf.mon_x, cur.i_mon),
        "counters": buf.counters,
        "settled": settled,
    }


class RunProgress(progress.LateTask):
    """A rule for ``simulate(early_stop=...)`` that never stops the run: it pauses the kernel at ``parts`` even
    steps of the simulated span (which leaves the steps as they are) and, once the run has taken
    ``quiet_for`` s of wall time (:data:`drillnes.progress.QUIET_FOR`), reports how far it got as a progress task: a long run says so, a short one
    stays silent. A context manager: its end ends the task.

        with RunProgress("simulating 400 s", 0.0, 400.0) as rule:
            trajectory = simulate(model, 2.0, 400.0, early_stop=rule)
    """

    def __init__(
        self, description: str, t0: float, t_end: float, parts: int = 100, quiet_for: float | None = None
    ) -> None:
        super().__init__(description, parts, quiet_for)
        self.check_every = (float(t_end) - float(t0)) / parts
        self.t0 = float(t0)

    def __call__(self, view: KernelView) -> None:
        self.update(min(self.total, round((view.t - self.t0) / self.check_every)))


@dataclass(frozen=True)
class KernelView:
    """What an early-stopping rule sees at a pause of the kernel: the buffers so far (samples ``t_eval[:i_eval]``,
    ``out_y``; monitor records ``mon_t``, ``mon_kind``, ``mon_x`` up to ``i_mon``; events up to ``i_ev``), the
    time, the extended state and the contact modes (read-only by convention)."""

    buffers: K.Buffers
    cursor: K.Cursor
    x: npt.NDArray[np.float64]
    modes: npt.NDArray[np.int64]

    @property
    def t(self) -> float:
        return self.cursor.t

    def samples(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(times, states as rows) of the samples so far."""
        i = self.cursor.i_eval
        return self.buffers.t_eval[:i], self.buffers.out_y[:i]

    def sections(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(times, states as rows) of the Poincare section's crossings so far."""
        i = self.cursor.i_mon
        sel = self.buffers.mon_kind[:i] == K.SECTION
        return self.buffers.mon_t[:i][sel], self.buffers.mon_x[:i][sel]


def _stats(counters: npt.NDArray[np.int64], wall: float) -> dict[str, float]:
    return {
        "steps": int(counters[K.C_STEPS]),
        "rejected": int(counters[K.C_REJECTED]),
        "rhs_evals": int(counters[K.C_RHS]),
        "events": int(counters[K.C_EVENTS]),
        "tangential_events": int(counters[K.C_TANGENTIAL]),
        "in_step_events": int(counters[K.C_IN_STEP]),
        "surface_exits": int(counters[K.C_SURFACE_EXIT]),
        "wall_s": wall,
    }


@dataclass(kw_only=True)
class Flow:
    """Result of :func:`flow_with_monodromy`: the end state, the fundamental matrix, the end modes, the
    switching events on the way (contact, new mode, time, flags as in :class:`Events`), located extrema of
    the bit's speed (omega_l on the paper's rig) and counters. ``tangential_t``: times of the tangential events (see :class:`Events`); at those the
    flow map is not differentiable and the monodromy is unreliable (where grad(g)^T f- = 0 exactly no
    saltation matrix was applied at all: ``no_saltation_t``)."""

    x: npt.NDArray[np.float64]
    monodromy: npt.NDArray[np.float64] | None  # None: flow_with_monodromy(variational=False)
    modes: npt.NDArray[np.int8]
    event_t: npt.NDArray[np.float64]
    event_contact: npt.NDArray[np.int64]
    event_new_mode: npt.NDArray[np.int8]
    bit_max: float
    bit_min: float
    stats: dict[str, float]
    event_flags: npt.NDArray[np.int8] | None = None

    @property
    def tangential_t(self) -> npt.NDArray[np.float64]:
        assert self.event_flags is not None  # flow_with_monodromy sets them
        return self.event_t[(self.event_flags & K.F_TANGENTIAL) != 0]  # type: ignore[no-any-return]  # numpy: Any

    @property
    def no_saltation_t(self) -> npt.NDArray[np.float64]:
        assert self.event_flags is not None  # flow_with_monodromy sets them
        return self.event_t[(self.event_flags & K.F_NO_SALTATION) != 0]  # type: ignore[no-any-return]  # numpy: Any

    def stick_count(self, contact: int) -> int:
        """Number of times the contact (on the paper's rig: 0 upper disc, 1 lower disc) starts to stick."""
        return int(np.sum((self.event_contact == contact) & (self.event_new_mode == F.STICK)))


def flow_with_monodromy(
    model: Chain,
    drive_value: float | None,
    x0: npt.ArrayLike | None,
    t_end: float,
    settings: SolverSettings | None = None,
    variational: bool = True,
) -> Flow:
    """Flow map from x(0) = x0 over ``t_end`` and its Jacobian, integrating the variational equations on every
    smooth segment and applying the saltation matrix at every switching event (event-driven method only).
    With ``variational=False`` only the flow map is computed (``monodromy`` is None)."""
    settings = check_settings(settings)
    if settings.method != "event":
        raise ParameterError("the monodromy needs the event-driven method")
    t_end = check_real(t_end, "t_end")
    chain, fpar, ipar = packed_at(model, drive_value)
    n = chain.n_states
    x = np.zeros(n + n * n if variational else n)
    x[:n] = state_of(model, x0)
    if variational:
        x[n:] = np.eye(n).ravel()
    start = x[:n].copy()
    modes = np.zeros(len(chain.contact_nodes), dtype=np.int64)
    F.initial_modes(x, fpar, ipar, modes)
    bit = chain.bit_speed_index
    raw = _run_kernel(
        fpar,
        ipar,
        x,
        modes,
        0.0,
        float(t_end),
        np.empty(0),
        settings,
        np.inf,
        K.EXT_VARIATIONAL if variational else K.EXT_NONE,
        bit,
    )
    if raw["status"] != K.DONE:
        raise IntegrationError(STATUS_MESSAGES[int(raw["status"])], float(raw["t"]), x[:n].copy())
    stats = _stats(raw["counters"], raw["wall"])
    ev_t, ev_contact, _, ev_to, _, i_ev = raw["events"]
    _, mon_kind, mon_x, i_mon = raw["monitors"]
    kinds = mon_kind[:i_mon]
    bit_speeds = np.concatenate([[start[bit], x[bit]], mon_x[:i_mon][kinds != K.SECTION, bit]])
    ev_contact, ev_to = ev_contact[:i_ev].copy(), ev_to[:i_ev].copy()
    if chain.nodes[-1].contact is not None and np.any(
        (ev_contact == len(chain.contact_nodes) - 1) & (ev_to == F.STICK)
    ):
        bit_speeds = np.append(bit_speeds, 0.0)  # the bit stuck on the way: its speed was 0 there
    mono = x[n:].reshape(n, n).copy() if variational else None
    return Flow(
        x=x[:n].copy(),
        monodromy=mono,
        modes=modes.astype(np.int8),
        event_t=ev_t[:i_ev].copy(),
        event_contact=ev_contact,
        event_new_mode=ev_to,
        bit_max=float(bit_speeds.max()),
        bit_min=float(bit_speeds.min()),
        stats=stats,
        event_flags=raw["event_flags"],
    )


#: Upper bounds of what one simulated second adds to a trajectory's buffers besides its samples: switching
#: events and records of the Poincare section and of omega_l's extrema. Runs over U_RANGE, with and without
#: NES, store at most ~0.5 of each per second; the bounds leave a factor 4.
EVENTS_PER_S = 2.0
RECORDS_PER_S = 2.0


def trajectory_memory(
    n_states: int, t_end: float, samples: float, quadratures: bool = True, n_quadratures: int = 6, n_contacts: int = 2
) -> float:
    """Bytes one simulation to ``t_end`` with ``samples`` saved samples needs at its peak: the kernel's sample
    buffers (time, extended state, contact modes) and the trajectory's copies of them, and the event and record
    buffers, which grow with t_end (doubled when full: up to 3x while growing). The defaults of
    ``n_quadratures`` and ``n_contacts`` are the paper's rig's."""
    m = n_states + (n_quadratures if quadratures else 0)  # extended state: the energy quadratures ride along
    per_sample = 8 + 8 * m + n_contacts + (8 + 8 * m + n_contacts)  # t_eval, y, modes; the Trajectory's copies
    per_event = 8 + 10 + 1 + 8 + 8 * m  # time, contact and modes, flag, cosine, state
    per_record = 8 + 1 + 8 * m
    return samples * per_sample + 3 * t_end * (EVENTS_PER_S * per_event + RECORDS_PER_S * per_record)


def simulate(
    model: Chain,
    drive_value: float | None,
    t_end: float = 400.0,
    x0: npt.ArrayLike | None = None,
    *,
    t0: float = 0.0,
    t_eval: npt.ArrayLike | None = None,
    dt: float = 0.01,
    settings: SolverSettings | None = None,
    section_level: float | None = None,
    quadratures: bool = True,
    raise_on_failure: bool = True,
    early_stop: EarlyStop | None = None,
    **solver_options: Any,
) -> Trajectory:
    """Integrate a model (a :class:`~drillnes.physics.Chain`; the paper's rig is :func:`drillnes.preset`) with its
    drive parameter (``Drive.parameter``: u, omega_ref or torque; the rig's input voltage u_c [V]) set to
    ``drive_value`` (as the chain says when None).

    ``x0``: initial state (rest when None). ``t_eval``: sample times (default every ``dt`` s from t0 to
    t_end). ``settings`` or keyword ``solver_options`` (``method``, ``rtol``, ``atol``, ``eta``, ``push``,
    ``h_max``, ``max_steps``) choose the solver. ``quadratures=False`` skips the energy integrals (a little
    faster; ``Trajectory.quadratures`` is then empty). A run that cannot reach ``t_end`` raises
    :class:`IntegrationError` naming time and state (or, with ``raise_on_failure=False``, returns the partial
    result with ``success`` False). ``early_stop``: a callable with a ``check_every`` attribute [s]; the kernel
    pauses that often (after the first step to reach the time, so the steps are those of an uninterrupted run)
    and ends the run where ``early_stop(view)`` (a :class:`KernelView`) returns a verdict other than None
    (``Trajectory.settled``; :class:`drillnes.steady.RecurrenceStop` is such a rule)."""
    check_model(model)
    if settings is None:
        unknown = set(solver_options) - {f.name for f in fields(SolverSettings)}
        if unknown:
            known = ", ".join(f.name for f in fields(SolverSettings))
            raise ParameterError(f"unknown solver option(s) {', '.join(sorted(unknown))}; known: {known}")
        settings = SolverSettings(**solver_options)
    elif solver_options:
        raise ParameterError(f"give either settings or solver options ({', '.join(solver_options)}), not both")
    settings = check_settings(settings)
    t0 = check_real(t0, "t0")
    t_end = check_real(t_end, "t_end", allow_inf=True)
    if not np.isfinite(t_end) or t_end <= t0:
        raise ParameterError(f"t_end must be finite and > t0 = {t0}, got {t_end}")
    for name, flag in (("quadratures", quadratures), ("raise_on_failure", raise_on_failure)):
        check_instance(flag, (bool, np.bool_), name, "True or False")
    if early_stop is not None and not (callable(early_stop) and hasattr(early_stop, "check_every")):
        raise ParameterError(
            f"early_stop must be a rule: a callable with a check_every attribute [s], got {describe(early_stop)}"
        )
    chain, fpar, ipar = packed_at(model, drive_value)
    n = chain.n_states
    nq = F.n_quadratures(ipar)
    m = n + nq if quadratures else n
    x = np.zeros(m)
    x[:n] = state_of(model, x0)
    if t_eval is not None:
        t_eval = check_reals(t_eval, "t_eval", "sample times: a 1-D sequence of real numbers")
    if t_eval is None:
        dt = check_real(dt, "dt")
        if not dt > 0:
            raise ParameterError(f"dt must be > 0, got {dt}")
        check_memory(
            trajectory_memory(
                n, t_end - t0, np.floor((t_end - t0) / dt) + 1, quadratures, nq, len(chain.contact_nodes)
            ),
            f"a simulation to t_end = {t_end:g} s sampled every {dt:g} s",
            "shorten it or sample less often",
        )
        t_eval = np.arange(0, int(np.floor((t_end - t0) / dt + 1e-9)) + 1) * dt + t0
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or np.any(np.diff(t_eval) < 0) or (t_eval.size and (t_eval[0] < t0 or t_eval[-1] > t_end)):
        raise ParameterError("t_eval must be sorted and lie within [t0, t_end]")
    level = (
        default_section_level(model, drive_value)
        if section_level is None
        else check_real(section_level, "section_level")
    )

    modes = np.zeros(len(chain.contact_nodes), dtype=np.int64)
    if settings.method == "switch":
        for c in range(modes.size):
            modes[c] = F.switch_mode(c, x, fpar, ipar, settings.eta)
    else:
        F.initial_modes(x, fpar, ipar, modes)
    raw = _run_kernel(
        fpar,
        ipar,
        x,
        modes,
        t0,
        t_end,
        t_eval,
        settings,
        level,
        K.EXT_QUADRATURES if quadratures else K.EXT_NONE,
        chain.bit_speed_index,
        early_stop,
    )
    status, t, wall = raw["status"], raw["t"], raw["wall"]
    out_y, out_modes, i_eval = raw["y"], raw["modes"], raw["i_eval"]
    ev_t, ev_contact, ev_from, ev_to, ev_x, i_ev = raw["events"]
    mon_t, mon_kind, mon_x, i_mon = raw["monitors"]
    counters = raw["counters"]
    kinds = mon_kind[:i_mon]
    mt, mx = mon_t[:i_mon], mon_x[:i_mon, :n]
    monitors = Monitors(
        section_level=level,
        section_t=mt[kinds == K.SECTION],
        section_x=mx[kinds == K.SECTION],
        max_t=mt[kinds == K.SPEED_MAX],
        max_x=mx[kinds == K.SPEED_MAX],
        min_t=mt[kinds == K.SPEED_MIN],
        min_x=mx[kinds == K.SPEED_MIN],
    )
    names = chain.contact_names
    events = Events(
        t=ev_t[:i_ev].copy(),
        contact=ev_contact[:i_ev].copy(),
        old_mode=ev_from[:i_ev].copy(),
        new_mode=ev_to[:i_ev].copy(),
        state=ev_x[:i_ev].copy(),
        flags=raw["event_flags"],
        cosine=raw["event_cosine"],
        contact_names=names,
    )
    stats = _stats(counters, wall)
    result = Trajectory(
        t=t_eval[:i_eval].copy(),
        y=out_y[:i_eval, :n].T.copy(),
        modes=out_modes[:i_eval].T.copy(),
        quadratures=out_y[:i_eval, n:].T.copy(),
        events=events,
        monitors=monitors,
        stats=stats,
        status=int(status),
        message=STATUS_MESSAGES[int(status)],
        model=model,
        drive_value=float(fpar[_packed(chain)[2]]),
        settings=settings,
        t_final=float(t),
        final_state=x[:n].copy(),
        final_modes=modes.astype(np.int8),
        settled=raw["settled"],
    )
    if status != K.DONE and raise_on_failure:
        raise IntegrationError(result.message, float(t), x[:n].copy())
    return result


def vector_field(
    model: Chain, drive_value: float | None, x: npt.ArrayLike, modes: npt.ArrayLike
) -> npt.NDArray[np.float64]:
    """The model's vector field at the drive value, state ``x`` and contact modes (0 stick, +1/-1 slip)."""
    chain, fpar, ipar = packed_at(model, drive_value)
    out = np.empty(chain.n_states)
    F.chain_rhs(np.asarray(x, dtype=float), np.asarray(modes, dtype=np.int64), fpar, ipar, out)
    return out

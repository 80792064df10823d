"""The parts of a torsional chain: nodes with friction contacts, springs, absorbers and the drive.

Every part is a frozen dataclass validated on construction; a bad value raises
:class:`drillnes.errors.ParameterError` with a one-line message naming the field (the command line turns it into
exit status 2). Units: inertias kg m^2, torques N m, stiffnesses N m/rad (cubic: N m/rad^3), viscous
coefficients N m s/rad, speeds rad/s, times s, the motor constant N m/V, voltages V.

Friction laws of a contact (set-valued at zero speed, [-T_s, T_s]):

* ``stribeck`` (the lower disc of Table 2): T(w) = T_c + (T_s - T_c) exp(-|w/omega_s|^delta) + b |w|
* ``coulomb`` (the upper disc, with T_s = T_c = T_su): T(w) = T_c + b |w|, static level T_s >= T_c
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from ..checks import check_real, check_scale
from ..errors import ParameterError

LAWS = ("stribeck", "coulomb")
DRIVE_KINDS = ("voltage", "torque", "pi", "impedance")
#: Absorber kinds the studies search on one node: a nonlinear energy sink (cubic spring), a tuned mass damper
#: (linear spring) and a nonlinear tuned vibration absorber (both).
ABSORBER_KINDS = ("nes", "tmd", "nltva")


def _number(
    where: str, name: str, value: Any, *, positive: bool = False, nonneg: bool = False, divisor: bool = False
) -> float:
    """``value`` as a finite float (a real number, not a bool or a string), > 0 with ``positive``, >= 0 with
    ``nonneg``, within drillnes.checks.PARAMETER_LIMITS (bounded below as well for a ``divisor``: the equations
    divide by it); else a ParameterError naming ``where.name``."""
    v = check_real(value, f"{where}.{name}")
    if positive and v <= 0:
        raise ParameterError(f"{where}.{name} must be > 0, got {v}")
    if nonneg and v < 0:
        raise ParameterError(f"{where}.{name} must be >= 0, got {v}")
    return check_scale(v, f"{where}.{name}", divisor=divisor)


def _set(obj: object, name: str, value: object) -> None:
    object.__setattr__(obj, name, value)


@dataclass(frozen=True)
class Contact:
    """A friction contact of a node with the ground (the bit on the rock, a disc on its brake).

    ``omega_s`` and ``delta`` belong to the ``stribeck`` law only and must be left out for ``coulomb``."""

    law: str
    T_s: float
    T_c: float
    b: float = 0.0
    omega_s: float | None = None
    delta: float | None = None

    def __post_init__(self) -> None:
        w = "friction"
        if self.law not in LAWS:
            raise ParameterError(f"{w}.law must be one of {', '.join(LAWS)}, got {self.law!r}")
        _set(self, "T_s", _number(w, "T_s", self.T_s, positive=True))
        _set(self, "T_c", _number(w, "T_c", self.T_c, nonneg=True))
        _set(self, "b", _number(w, "b", self.b, nonneg=True))
        if self.T_c > self.T_s:
            raise ParameterError(
                f"{w}.T_c must be <= T_s (sliding level at most the static one), "
                f"got T_c = {self.T_c} > T_s = {self.T_s}"
            )
        if self.law == "stribeck":
            for name in ("omega_s", "delta"):
                if getattr(self, name) is None:
                    raise ParameterError(f"{w}.{name} is required by the stribeck law")
                _set(self, name, _number(w, name, getattr(self, name), positive=True, divisor=name == "omega_s"))
        else:
            for name in ("omega_s", "delta"):
                if getattr(self, name) is not None:
                    raise ParameterError(f"{w}.{name} belongs to the stribeck law, not to {self.law}")


@dataclass(frozen=True)
class Node:
    """A rigid disc of the chain: inertia ``J`` > 0, an optional friction contact, a viscous damping to ground
    ``d`` >= 0 (mud damping)."""

    J: float
    contact: Contact | None = None
    d: float = 0.0

    def __post_init__(self) -> None:
        _set(self, "J", _number("node", "J", self.J, positive=True, divisor=True))
        _set(self, "d", _number("node", "d", self.d, nonneg=True))
        if self.contact is not None and not isinstance(self.contact, Contact):
            raise ParameterError(f"node.contact must be a Contact, got {type(self.contact).__name__}")


@dataclass(frozen=True)
class Spring:
    """The torsional spring joining node i to node i + 1: stiffness ``k`` > 0, a parallel damper ``c`` >= 0."""

    k: float
    c: float = 0.0

    def __post_init__(self) -> None:
        _set(self, "k", _number("spring", "k", self.k, positive=True))
        _set(self, "c", _number("spring", "c", self.c, nonneg=True))


@dataclass(frozen=True)
class Absorber:
    """A disc of inertia ``J`` attached to node ``node`` (negative: counted from the bit, -1 is the last node)
    through a linear spring ``k_lin``, a cubic spring ``k_nl`` and a dashpot ``c`` in parallel.
    NES: k_lin = 0; TMD: k_nl = 0; NLTVA: both. At least one spring is needed."""

    node: int
    J: float
    k_lin: float = 0.0
    k_nl: float = 0.0
    c: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.node, bool) or not isinstance(self.node, int):
            raise ParameterError(f"absorber.node must be an integer node index, got {self.node!r}")
        _set(self, "J", _number("absorber", "J", self.J, positive=True, divisor=True))
        for name in ("k_lin", "k_nl", "c"):
            _set(self, name, _number("absorber", name, getattr(self, name), nonneg=True))
        if self.k_lin == 0 and self.k_nl == 0:
            raise ParameterError("absorber needs a spring: k_nl > 0 (NES), k_lin > 0 (TMD) or both")


#: The drive parameter of each kind: the scalar a run is made at (``simulate(chain, value)``), the axis of
#: equilibrium curves, Hopf points and default continuation.
DRIVE_PARAMETER: dict[str, str] = {"voltage": "u", "torque": "torque", "pi": "omega_ref", "impedance": "omega_ref"}
#: Parameters of each drive kind; those with a default may be left out.
#: The unit of each drive parameter (Drive.parameter).
DRIVE_UNITS = {"u": "V", "omega_ref": "rad/s", "torque": "N m"}
DRIVE_PARAMS: dict[str, dict[str, float | None]] = {
    "voltage": {"k_m": None, "u": 0.0},
    "torque": {"torque": None},
    "pi": {"omega_ref": None, "k_p": None, "k_i": None, "tau_ref": 0.0},
    "impedance": {"omega_ref": None, "k_p": None, "k_i": None, "tau_ref": 0.0, "impedance": None, "tau_hp": None},
}
#: The drive kinds that control the top's speed (a speed loop with an integrator state).
SPEED_LOOPS = ("pi", "impedance")


@dataclass(frozen=True)
class Drive:
    """The drive at node 0.

    * ``voltage``: torque k_m u (the paper's motor, u the input voltage).
    * ``torque``: a constant torque.
    * ``pi``: torque k_p e + k_i z with the speed error e = r - omega_0 and z' = e (a state); r = omega_ref
      when ``tau_ref`` = 0, else a second state r' = (omega_ref - r) / tau_ref that ramps the reference in.
    * ``impedance``: the same speed loop, its reference lowered by the string's torque at the top over an
      impedance Z (``impedance``, N m s/rad): e = r - (tau_s - m) / Z - omega_0, tau_s = -(k_0 alpha[1] +
      c_0 (omega_1 - omega_0)) the torque the first spring puts on the top, m' = (tau_s - m) / tau_hp a state
      (the torque's low-passed mean, so the loop feeds back its fluctuation only and the top still turns at
      r on average). With stiff gains the top moves as omega_0 = r - (tau_s - m) / Z: to a wave running up the
      string it is a damper of impedance Z, which absorbs the wave when Z is the string's characteristic
      impedance J sqrt(G rho) (sqrt(k_0 J_1) for a lumped chain). This is the principle of the soft-torque
      and Z-torque systems (Kyllingstad & Nessjoen, SPE 119660, 2009; Dwars, SPE 173037, 2015).

    Parameters not used by the kind must be left as None. ``range`` (lo, hi) is the span of the drive parameter
    that studies of this model cover (bifurcation diagrams, Table 8's criteria, design searches); None when
    the model does not name one."""

    kind: str
    k_m: float | None = None
    u: float | None = None
    torque: float | None = None
    omega_ref: float | None = None
    k_p: float | None = None
    k_i: float | None = None
    tau_ref: float | None = None
    impedance: float | None = None
    tau_hp: float | None = None
    range: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.kind not in DRIVE_KINDS:
            raise ParameterError(f"drive.kind must be one of {', '.join(DRIVE_KINDS)}, got {self.kind!r}")
        if self.range is not None:
            if isinstance(self.range, (str, bytes)) or not hasattr(self.range, "__len__") or len(self.range) != 2:
                raise ParameterError(f"drive.range must be [lo, hi], got {self.range!r}")
            lo, hi = (_number("drive", "range", v) for v in self.range)
            if not lo < hi:
                raise ParameterError(f"drive.range must be [lo, hi] with lo < hi, got [{lo}, {hi}]")
            _set(self, "range", (lo, hi))
        allowed = DRIVE_PARAMS[self.kind]
        for f in fields(self):
            if f.name in ("kind", "range"):
                continue
            v = getattr(self, f.name)
            if f.name not in allowed:
                if v is not None:
                    raise ParameterError(f"drive.{f.name} does not belong to a {self.kind} drive")
                continue
            if v is None:
                if allowed[f.name] is None:
                    raise ParameterError(f"drive.{f.name} is required by a {self.kind} drive")
                v = allowed[f.name]
            positive = f.name in ("k_m", "impedance", "tau_hp")
            nonneg = f.name in ("k_p", "k_i", "tau_ref")
            divisor = f.name in ("impedance", "tau_hp", "tau_ref")
            _set(self, f.name, _number("drive", f.name, v, positive=positive, nonneg=nonneg, divisor=divisor))

    @property
    def parameter(self) -> str:
        """Name of the drive parameter (DRIVE_PARAMETER)."""
        return DRIVE_PARAMETER[self.kind]

    @property
    def speed_loop(self) -> bool:
        """Whether the drive controls the top's speed (pi, impedance): omega_ref is then its parameter."""
        return self.kind in SPEED_LOOPS

    @property
    def n_states(self) -> int:
        """States of the drive itself: the loop's integrator, the lagged reference when tau_ref > 0, and the
        impedance loop's low-passed string torque."""
        return len(self.state_names)

    @property
    def state_names(self) -> tuple[str, ...]:
        if not self.speed_loop:
            return ()
        assert self.tau_ref is not None  # a speed loop's tau_ref is filled in (default 0.0) on construction
        names = ("pi_integral", "pi_reference") if self.tau_ref > 0 else ("pi_integral",)
        return names + (("torque_mean",) if self.kind == "impedance" else ())

"""Drill-string and NES model: parameters, presets, friction laws, equations of motion.

State layout (the one place it is defined; everything else refers here)
-----------------------------------------------------------------------
Without NES, ``x = (alpha, omega_u, omega_l)``; with NES,
``x = (alpha, omega_u, omega_l, alpha_a, omega_a)``, where

* ``alpha   = theta_l - theta_u``  twist of the torsional spring [rad]
* ``omega_u``                      upper-disc speed [rad/s]
* ``omega_l``                      lower-disc speed [rad/s]
* ``alpha_a = theta_a - theta_l``  twist of the NES cubic spring [rad]
* ``omega_a``                      absolute NES-disc speed [rad/s]

Equations of motion (Eqs. 1-5 and 12 of Viguie et al. 2009)::

    alpha'   = omega_l - omega_u
    J_u omega_u' = k_m u_c + k_theta alpha - T_fu(omega_u)
    J_l omega_l' = -k_theta alpha + k_nl alpha_a^3 + c_a (omega_a - omega_l) - T_fl(omega_l)
    alpha_a' = omega_a - omega_l
    J_add omega_a' = -k_nl alpha_a^3 - c_a (omega_a - omega_l)

(An absorber may also have a linear spring k_lin alpha_a beside the cubic one, ``NES.k_lin``: 0 for an NES,
the tuning stiffness of a linear tuned mass damper, see :func:`drillnes.design.tuned_mass_damper`.)

Erratum: Eq. (12) of the paper prints the argument of T_fu as ``alpha' + omega_l``. Since
``alpha = theta_l - theta_u`` the upper-disc speed is ``omega_u = omega_l - alpha'``, consistent with the
inertia term ``J_u (omega_l' - alpha'') = J_u omega_u'`` of the same equation; drillnes uses ``T_fu(omega_u)``.

Friction (set-valued at zero speed; evaluated, for every contact of any chain, by
drillnes.physics.field.friction_law and drillnes.physics.balance.slip_torque)::

    T_fu in T_cu(w) sgn(w),  T_cu(w) = T_su + b_u |w|,                        [-T_su, T_su] at w = 0
    T_fl in T_cl(w) sgn(w),  T_cl(w) = T_cbl + (T_sl - T_cbl) exp(-|w/omega_sl|^delta_sl) + b_l |w|,
                                                                            [-T_sl, T_sl] at w = 0
"""

from __future__ import annotations

import math
import numbers
import reprlib
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from .errors import ParameterError as ParameterError  # the errors are importable from here too
from .errors import SetupError as SetupError
from .errors import ShootingError as ShootingError
from .errors import TruncatedBranchError as TruncatedBranchError

# Indices into the state vector (see the module docstring).
ALPHA, OMEGA_U, OMEGA_L, ALPHA_A, OMEGA_A = 0, 1, 2, 3, 4
STATE_NAMES_2DOF = ("alpha", "omega_u", "omega_l")
STATE_NAMES_NES = ("alpha", "omega_u", "omega_l", "alpha_a", "omega_a")


#: Admissible input voltage u_c [V] of every command and study. Below 0: the motor would drive the string
#: backwards; the equilibria, Hopf points, continuation and criteria are defined for u_c >= 0 only (the friction
#: laws are odd, so a negative voltage only mirrors a positive one). Above 50 V (ten times the TU/e set-up's
#: range, speeds near 90 rad/s): far outside the range where the friction laws of Table 2 were identified
#: (u_c up to about 5 V), so results there would be extrapolation without physical meaning.
U_RANGE = (0.0, 50.0)


# -- the typed boundary of the Python API --------------------------------------------------------------------
# The public functions and constructors check what they are given once, at their entry, with these checkers
# (drillnes.integrate adds those of the model, the solver settings and a trajectory): a wrong type or value is a
# ParameterError naming the argument and what it expects, never a TypeError or AttributeError from deep inside,
# and a string is never parsed as a number (the command line parses its options itself).


def describe(value: object) -> str:
    """A short description of a value for an error message: its type and a shortened repr."""
    return "None" if value is None else f"{type(value).__name__} {reprlib.repr(value)}"


def check_real(value: object, name: str, *, allow_inf: bool = False) -> float:
    """``value`` as a float when it is a real number (int, float, a numpy real or a 0-d array of one); a bool,
    string, bytes, complex or anything else is a ParameterError naming ``name``, as is NaN, and infinity unless
    ``allow_inf``."""
    if type(value) is not float and type(value) is not int:  # the common case, checked first: it costs nothing
        if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
            value = value[()]
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
            raise ParameterError(f"{name} must be a real number, got {describe(value)}")
    v = float(value)
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise ParameterError(f"{name} must be finite, got {v}")
    return v


def check_integer(value: object, name: str) -> int:
    """``value`` as an int when it is a whole number (an int, numpy integer or integral float); else a
    ParameterError naming ``name``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        v = check_real(value, name)
        if not v.is_integer():
            raise ParameterError(f"{name} must be a whole number, got {describe(value)}")
        return int(v)
    return int(value)


def check_text(value: object, name: str, expects: str = "a str") -> str:
    """``value`` when it is a str; bytes (to decode first) or anything else is a ParameterError naming ``name``."""
    if isinstance(value, str):
        return value
    hint = "; decode bytes first (value.decode())" if isinstance(value, (bytes, bytearray)) else ""
    raise ParameterError(f"{name} must be {expects}, got {describe(value)}{hint}")


def check_instance(value: object, types: type | tuple[type, ...], name: str, expects: str) -> Any:
    """``value`` when it is an instance of ``types``; else a ParameterError: ``name`` must be ``expects``."""
    if not isinstance(value, types):
        raise ParameterError(f"{name} must be {expects}, got {describe(value)}")
    return value


def check_reals(
    values: object, name: str, expects: str = "a 1-D sequence of real numbers", size: int | None = None
) -> npt.NDArray[np.float64]:
    """``values`` as a float array when it is a flat sequence or 1-D array of finite real numbers (of ``size``
    entries if given); a string, a nested shape such as (n, 1), complex, bool or text entries are a
    ParameterError naming ``name``: it must be ``expects``."""
    if isinstance(values, (str, bytes, bytearray)):
        raise ParameterError(f"{name} must be {expects}, got {describe(values)}")
    try:
        a = np.asarray(values)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be {expects}, got {describe(values)}") from None
    if a.dtype.kind not in "iuf":
        raise ParameterError(f"{name} must be {expects}, got entries of type {a.dtype} ({describe(values)})")
    if a.ndim != 1:
        shape = "a 1-D array" if size is None else f"shape ({size},)"
        raise ParameterError(f"{name} must be {expects}: {shape}, got shape {a.shape}")
    if size is not None and a.size != size:
        raise ParameterError(f"{name} has {a.size} values but must be {expects}")
    x = a.astype(np.float64)
    if not np.all(np.isfinite(x)):
        raise ParameterError(f"{name} must be finite, got {x.tolist()}")
    return x


#: Largest magnitude of a state's entry (a twist [rad], a speed [rad/s], a drive's state), as of a parameter
#: (PARAMETER_LIMITS): no drill string comes near it, and with parameters and states within the limits the
#: field stays far from overflowing. Beyond (x0 = 1e200), the field overflows the integrator's error scale.
STATE_LIMIT = 1e12


class StateLayout(Protocol):
    """What has a state vector: a Model, a Chain (``state_names`` is only read for an error message: a long
    chain's names take a while to build)."""

    @property
    def n_states(self) -> int: ...

    @property
    def state_names(self) -> tuple[str, ...]: ...


def check_state(x0: object, layout: StateLayout, name: str = "x0") -> npt.NDArray[np.float64]:
    """A state of ``layout`` (rest when ``x0`` is None): exactly n_states finite real numbers, flat
    (:func:`check_reals`), each within :data:`STATE_LIMIT` in magnitude; else a ParameterError naming ``name``.
    A float64 array of the right shape is returned as it is, uncopied (the solvers pass their own)."""
    n = layout.n_states
    if x0 is None:
        return np.zeros(n)
    if type(x0) is np.ndarray and x0.dtype == np.float64 and x0.shape == (n,):
        x: npt.NDArray[np.float64] = x0
    else:
        names = layout.state_names
        x = check_reals(x0, name, f"{n} real numbers ({', '.join(names)})", size=n)
    if not (np.abs(x) <= STATE_LIMIT).all():  # one pass for both: NaN compares False
        if not np.isfinite(x).all():
            raise ParameterError(f"{name} must be finite, got {x.tolist()}")
        i = int(np.flatnonzero(np.abs(x) > STATE_LIMIT)[0])
        raise ParameterError(
            f"{name}: {layout.state_names[i]} = {x[i]:g} is beyond {STATE_LIMIT:g} in magnitude, outside the "
            "physical range of a drill string's states (drillnes.model.STATE_LIMIT)"
        )
    return x


def check_voltage(u_c: Any, name: str = "u_c") -> float:
    """``u_c`` as a float within :data:`U_RANGE`, or a ParameterError naming ``name``."""
    u = check_real(u_c, name, allow_inf=True)
    lo, hi = U_RANGE
    if not (math.isfinite(u) and lo <= u <= hi):
        raise ParameterError(f"{name} must be in [{lo:g}, {hi:g}] V (drillnes.model.U_RANGE), got {u:g}")
    return u


#: Physical range of every parameter of a model (the rig, a chain's parts, a well), in SI units: at most
#: PARAMETER_LIMITS[1] in magnitude, and, where the equations divide by it (an inertia, a Stribeck velocity, a
#: time constant, an impedance, an element length), at least PARAMETER_LIMITS[0] unless it is 0. No drill string
#: or rig lies outside (the TU/e discs are 1e-2 kg m^2, a top drive 1e4, steel's shear modulus 8e10 Pa): a value
#: beyond is a typo or a units mistake, and it makes the integration meaningless (J = 1e-308 beside 1e308 gives
#: rates that overflow or a step size that underflows, and a result that only looks like an equilibrium).
PARAMETER_LIMITS = (1e-12, 1e12)


def check_scale(v: float, name: str, *, divisor: bool = False) -> float:
    """``v`` when it lies within :data:`PARAMETER_LIMITS` (a ``divisor`` also not below the lower limit unless
    0); else a ParameterError naming ``name``."""
    lo, hi = PARAMETER_LIMITS
    if abs(v) > hi:
        raise ParameterError(
            f"{name} = {v:g} is beyond {hi:g} in magnitude, outside the physical range of a drill string's "
            "parameters in SI units (drillnes.model.PARAMETER_LIMITS)"
        )
    if divisor and v != 0 and abs(v) < lo:
        raise ParameterError(
            f"{name} = {v:g} is below {lo:g}, the smallest inertia, Stribeck velocity, time constant or length "
            "drillnes integrates with (drillnes.model.PARAMETER_LIMITS)"
        )
    return v


@dataclass(frozen=True)
class Param:
    """Description of one parameter: unit, meaning and admissible sign."""

    unit: str
    meaning: str
    positive: bool = True  # strictly positive; otherwise non-negative
    divisor: bool = False  # the equations divide by it: bounded below as well (PARAMETER_LIMITS)


DRILLSTRING_PARAMS = {
    "J_u": Param("kg m^2", "inertia of the upper disc", divisor=True),
    "k_m": Param("N m/V", "motor constant"),
    "T_su": Param("N m", "static (and Coulomb) friction torque at the upper disc"),
    "b_u": Param("N m s/rad", "viscous friction coefficient at the upper disc", positive=False),
    "k_theta": Param("N m/rad", "torsional stiffness of the string"),
    "J_l": Param("kg m^2", "inertia of the lower disc", divisor=True),
    "T_sl": Param("N m", "static friction torque at the lower disc"),
    "T_cbl": Param("N m", "Coulomb friction torque at the lower disc", positive=False),
    "omega_sl": Param("rad/s", "Stribeck velocity at the lower disc", divisor=True),
    "delta_sl": Param("1", "Stribeck shape parameter"),
    "b_l": Param("N m s/rad", "viscous friction coefficient at the lower disc", positive=False),
}
NES_PARAMS = {
    "k_nl": Param("N m/rad^3", "cubic stiffness of the NES spring", positive=False),
    "J_add": Param("kg m^2", "inertia of the NES disc", divisor=True),
    "c_a": Param("N m s/rad", "NES dashpot coefficient", positive=False),
    "k_lin": Param("N m/rad", "linear stiffness of the absorber spring (0 for an NES; a TMD's tuning)", positive=False),
}
NES_REQUIRED = ("k_nl", "J_add", "c_a")

#: The paper rig's parameters named by their path in the general chain (drillnes.physics.chain): the drive,
#: node 0 (upper disc), node 1 (lower disc, the bit), spring 0 and absorber 0. The upper disc's Coulomb law has
#: T_s = T_c = T_su, so its friction levels have no path of their own here (changing one would leave the rig).
RIG_PARAMETER_PATHS = {
    "drive.u": "u",
    "drive.k_m": "k_m",
    "node[0].J": "J_u",
    "node[0].friction.b": "b_u",
    "spring[0].k": "k_theta",
    "node[1].J": "J_l",
    "node[1].friction.T_s": "T_sl",
    "node[1].friction.T_c": "T_cbl",
    "node[1].friction.omega_s": "omega_sl",
    "node[1].friction.delta": "delta_sl",
    "node[1].friction.b": "b_l",
    "absorber[0].J": "J_add",
    "absorber[0].k_nl": "k_nl",
    "absorber[0].c": "c_a",
    "absorber[0].k_lin": "k_lin",
}


def _check(name: str, value: Any, spec: Param) -> float:
    v = check_real(value, name)
    if spec.positive and v <= 0:
        raise ParameterError(f"{name} must be > 0 ({spec.meaning}), got {v}")
    if not spec.positive and v < 0:
        raise ParameterError(f"{name} must be >= 0 ({spec.meaning}), got {v}")
    return check_scale(v, name, divisor=spec.divisor)


def parameter_table_html(title: str, values: dict[str, float], specs: dict[str, Param]) -> str:
    """An HTML table of parameters (name, value, unit, meaning) for Jupyter's rich display."""
    import html

    rows = "".join(
        f"<tr><td><code>{html.escape(k)}</code></td><td>{v:.6g}</td><td>{html.escape(specs[k].unit)}</td>"
        f"<td style='text-align:left'>{html.escape(specs[k].meaning)}</td></tr>"
        for k, v in values.items()
    )
    return (
        f"<table><caption style='text-align:left'><b>{html.escape(title)}</b></caption>"
        f"<tr><th>parameter</th><th>value</th><th>unit</th><th style='text-align:left'>meaning</th></tr>"
        f"{rows}</table>"
    )


@dataclass(frozen=True)
class DrillString:
    """Two-disc drill string of the TU/e set-up (Table 2). Units as in ``DRILLSTRING_PARAMS``."""

    J_u: float = 0.4765
    k_m: float = 4.3228
    T_su: float = 0.37975
    b_u: float = 2.4245
    k_theta: float = 0.0775
    J_l: float = 0.0414
    T_sl: float = 0.2781
    T_cbl: float = 0.0473
    omega_sl: float = 1.4302
    delta_sl: float = 2.0575
    b_l: float = 0.0105

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, _check(f.name, getattr(self, f.name), DRILLSTRING_PARAMS[f.name]))

    @property
    def J_tot(self) -> float:
        """Total rotating inertia J_u + J_l [kg m^2]."""
        return self.J_u + self.J_l

    def _repr_html_(self) -> str:
        return parameter_table_html("Drill string (Table 2)", asdict(self), DRILLSTRING_PARAMS)


@dataclass(frozen=True)
class NES:
    """Nonlinear energy sink: a disc on a purely cubic spring and a dashpot (Eq. 12, Tables 3 and 7)."""

    k_nl: float
    J_add: float
    c_a: float
    k_lin: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, _check(f.name, getattr(self, f.name), NES_PARAMS[f.name]))
        if self.k_nl == 0 and self.k_lin == 0:
            raise ParameterError("the absorber needs a spring: k_nl > 0 (NES) or k_lin > 0 (tuned mass damper)")

    @property
    def is_linear(self) -> bool:
        """A linear tuned mass damper (no cubic stiffness)."""
        return self.k_nl == 0

    def _repr_html_(self) -> str:
        return parameter_table_html("Tuned mass damper" if self.is_linear else "NES", asdict(self), NES_PARAMS)


NES_PRESETS = {
    "init": NES(k_nl=0.0025, J_add=0.025895, c_a=0.0105),  # Table 3
    "set1": NES(k_nl=0.002515, J_add=0.025895, c_a=0.0105),  # Table 7
    "set2": NES(k_nl=0.002515, J_add=0.020716, c_a=0.0105),
    "set3": NES(k_nl=0.002515, J_add=0.025895, c_a=0.0210),
}
DRILLSTRING_PRESETS = {"tue": DrillString()}


@dataclass(frozen=True)
class Model:
    """A drill string with an optional NES. Immutable; derive variants with :meth:`with_params`."""

    drillstring: DrillString = DrillString()
    nes: NES | None = None

    def __post_init__(self) -> None:
        check_instance(self.drillstring, DrillString, "drillstring", "a DrillString (drillnes.DrillString())")
        if self.nes is not None and not isinstance(self.nes, NES):
            hint = f"; for a preset use drillnes.preset(nes={self.nes!r})" if isinstance(self.nes, str) else ""
            raise ParameterError(f"nes must be an NES or None, got {describe(self.nes)}{hint}")

    @property
    def n_states(self) -> int:
        return 3 if self.nes is None else 5

    def _repr_html_(self) -> str:
        parts = [self.drillstring._repr_html_()] + ([self.nes._repr_html_()] if self.nes is not None else [])
        return "".join(parts)

    @property
    def state_names(self) -> tuple[str, ...]:
        return STATE_NAMES_2DOF if self.nes is None else STATE_NAMES_NES

    def with_params(self, **changes: float) -> Model:
        """A copy with some drill-string or NES parameters changed, e.g. ``with_params(c_a=0.02)``."""
        ds_changes = {k: v for k, v in changes.items() if k in DRILLSTRING_PARAMS}
        nes_changes = {k: v for k, v in changes.items() if k in NES_PARAMS}
        unknown = set(changes) - set(ds_changes) - set(nes_changes)
        if unknown:
            raise ParameterError(f"unknown model parameter(s): {', '.join(sorted(unknown))}")
        nes = self.nes
        if nes_changes:
            if nes is None:
                raise ParameterError(f"model has no NES; cannot set {', '.join(sorted(nes_changes))}")
            nes = replace(nes, **nes_changes)
        return Model(replace(self.drillstring, **ds_changes), nes)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        out = {"drillstring": asdict(self.drillstring)}
        if self.nes is not None:
            out["nes"] = asdict(self.nes)
        return out

    def attrs(self) -> dict[str, Any]:
        """Flat attributes for netCDF files: every parameter, ``nes`` flag."""
        a = {k: v for k, v in asdict(self.drillstring).items()}
        a["nes"] = int(self.nes is not None)
        if self.nes is not None:
            a.update(asdict(self.nes))
        return a

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Model:
        """Build from ``{"drillstring": {...}, "nes": {...}}``; missing drill-string keys keep Table 2 values."""
        if not isinstance(data, dict):
            raise ParameterError("model description must be a table")
        unknown_tables = set(data) - {"drillstring", "nes"}
        if unknown_tables:
            raise ParameterError(f"unknown table(s) in model: {', '.join(sorted(unknown_tables))}")
        ds_data = data.get("drillstring", {})
        if not isinstance(ds_data, dict):
            raise ParameterError("[drillstring] must be a table")
        bad = set(ds_data) - set(DRILLSTRING_PARAMS)
        if bad:
            raise ParameterError(f"unknown key(s) in [drillstring]: {', '.join(sorted(bad))}")
        ds = DrillString(**ds_data)
        nes = None
        if "nes" in data:
            nd = data["nes"]
            if not isinstance(nd, dict):
                raise ParameterError("[nes] must be a table")
            bad = set(nd) - set(NES_PARAMS)
            if bad:
                raise ParameterError(f"unknown key(s) in [nes]: {', '.join(sorted(bad))}")
            missing = set(NES_REQUIRED) - set(nd)
            if missing:
                raise ParameterError(f"[nes] lacks key(s): {', '.join(sorted(missing))}")
            nes = NES(**nd)
        return cls(ds, nes)


def nes_from_spec(spec: str | NES | None) -> NES | None:
    """Parse ``none``, a preset name (``init``, ``set1``, ``set2``, ``set3``) or ``K,J,C``."""
    if spec is None or isinstance(spec, NES):
        return spec
    s = check_text(spec, "nes", "an NES, None, or a str: a preset name or K,J,C").strip()
    if s.lower() == "none":
        return None
    if s in NES_PRESETS:
        return NES_PRESETS[s]
    parts = s.split(",")
    if len(parts) == 3:
        try:
            k, j, c = (float(v) for v in parts)
        except ValueError:
            raise ParameterError(f"NES spec {s!r}: expected three numbers K,J,C") from None
        return NES(k_nl=k, J_add=j, c_a=c)
    raise ParameterError(f"unknown NES preset {s!r}; use none, {', '.join(NES_PRESETS)} or K,J,C (k_nl,J_add,c_a)")


def preset(name: str = "tue", nes: str | NES | None = None) -> Model:
    """The model of a named drill-string preset (``tue``: Table 2) with an optional NES."""
    if check_text(name, "name", "a drill-string preset name (str)") not in DRILLSTRING_PRESETS:
        raise ParameterError(f"unknown drill-string preset {name!r}; known: {', '.join(DRILLSTRING_PRESETS)}")
    return Model(DRILLSTRING_PRESETS[name], nes_from_spec(nes))


def initial_state(model: Model, x0: npt.ArrayLike | None = None) -> npt.NDArray[np.float64]:
    """Validated initial state (rest when ``x0`` is None) in the documented layout (:func:`check_state`)."""
    return check_state(x0, model)

"""The typed boundary of the Python API: checkers of numbers, texts, arrays and states, and the physical limits.

The public functions and constructors check what they are given once, at their entry, with these checkers
(drillnes.integrate adds those of the model, the solver settings and a trajectory): a wrong type or value is a
ParameterError naming the argument and what it expects, never a TypeError or AttributeError from deep inside,
and a string is never parsed as a number (the command line parses its options itself).
"""

from __future__ import annotations

import math
import numbers
import reprlib
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from .errors import ParameterError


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
    """What has a state vector: a Chain (``state_names`` is only read for an error message: a long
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
            "physical range of a drill string's states (drillnes.checks.STATE_LIMIT)"
        )
    return x


#: Admissible input voltage of a voltage drive [V] (the paper's u_c) in every command and study. Below 0: the
#: motor would drive the string backwards; the equilibria, Hopf points, continuation and criteria are defined for
#: u >= 0 only (the friction laws are odd, so a negative voltage only mirrors a positive one). Above 50 V (ten
#: times the TU/e set-up's range, speeds near 90 rad/s): far outside the range where the friction laws of
#: Table 2 were identified (u_c up to about 5 V), so results there would be extrapolation without physical
#: meaning.
U_RANGE = (0.0, 50.0)


def check_voltage(u_c: Any, name: str = "u_c") -> float:
    """``u_c`` as a float within :data:`U_RANGE`, or a ParameterError naming ``name``."""
    u = check_real(u_c, name, allow_inf=True)
    lo, hi = U_RANGE
    if not (math.isfinite(u) and lo <= u <= hi):
        raise ParameterError(f"{name} must be in [{lo:g}, {hi:g}] V (drillnes.checks.U_RANGE), got {u:g}")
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
            "parameters in SI units (drillnes.checks.PARAMETER_LIMITS)"
        )
    if divisor and v != 0 and abs(v) < lo:
        raise ParameterError(
            f"{name} = {v:g} is below {lo:g}, the smallest inertia, Stribeck velocity, time constant or length "
            "drillnes integrates with (drillnes.checks.PARAMETER_LIMITS)"
        )
    return v

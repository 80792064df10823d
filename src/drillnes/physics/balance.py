"""The static balance of a torsional chain: the friction laws as functions of speed, the load the drive must
carry, and the state in which every node turns at one speed (the all-slip equilibrium).

Everything here evaluates the friction laws through drillnes.physics.field (``friction_law``,
``friction_law_slope``), so the laws are written once. In the all-slip equilibrium of speed w > 0 every node
turns at w (no spring changes its twist), each absorber rides its node unstretched (alpha_a = 0, omega_a = w),
and the drive balances the load

    L(w) = sum_c T_c(w) + sum_i d_i w,          T_c(w) = T_level,c(w) + b_c w  (the slip law at w > 0),

while spring i carries what lies below it: k_i alpha[i+1] = -sum_{j > i} (T_j(w) + d_j w). The drive
parameter of that equilibrium is explicit:

* ``voltage``: u = L(w) / k_m;    ``torque``: torque = L(w);
* ``pi``: omega_ref = w when k_i > 0 (the integrator holds z = L(w) / k_i, so the speed error vanishes); with
  k_i = 0, omega_ref = w + L(w) / k_p (a proportional loop keeps a speed offset).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache
from typing import Any, NamedTuple, cast, overload

import numpy as np
import numpy.typing as npt
from numba import njit

from ..errors import ParameterError
from . import field as F
from .chain import LAW_CODES, Chain
from .parts import Contact
from .roots import illinois_narrowed, illinois_point


def _law_args(contact: Contact) -> tuple[int, float, float, float, float, float]:
    return (LAW_CODES[contact.law], contact.T_s, contact.T_c, contact.omega_s or 1.0, contact.delta or 1.0, contact.b)


def _law_at(contact: Contact, w: float | npt.NDArray[np.float64], slope: bool) -> float | npt.NDArray[np.float64]:
    w = np.asarray(w, dtype=float)
    flat = np.ascontiguousarray(np.abs(w) if not slope else w).ravel()
    out = np.empty_like(flat)
    F.friction_law_array(*_law_args(contact), 1.0, flat, slope, out)
    return out.reshape(w.shape) if w.ndim else float(out[0])


@overload
def slip_torque(contact: Contact, w: float) -> float: ...
@overload
def slip_torque(contact: Contact, w: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
def slip_torque(contact: Contact, w: float | npt.NDArray[np.float64]) -> float | npt.NDArray[np.float64]:
    """Magnitude of the sliding friction at speed w [N m]: T_level(|w|) + b |w| (Eqs. 4-5 of the paper for its
    two discs). ``w`` may be an array."""
    return _law_at(contact, w, False)


@overload
def slip_torque_slope(contact: Contact, w: float) -> float: ...
@overload
def slip_torque_slope(contact: Contact, w: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
def slip_torque_slope(contact: Contact, w: float | npt.NDArray[np.float64]) -> float | npt.NDArray[np.float64]:
    """d slip_torque / dw at w > 0 [N m s/rad]; the Stribeck drop makes it negative (the Hopf instability)."""
    return _law_at(contact, w, True)


@overload
def node_loads(chain: Chain, w: float) -> list[float]: ...
@overload
def node_loads(chain: Chain, w: npt.NDArray[np.float64]) -> list[npt.NDArray[np.float64]]: ...
def node_loads(chain: Chain, w: float | npt.NDArray[np.float64]) -> list[Any]:  # list[float] or list[NDArray]
    """Torque each node needs at speed w > 0 to keep turning: its contact's slip torque and its damping [N m]."""
    return [(0.0 if nd.contact is None else slip_torque(nd.contact, w)) + nd.d * w for nd in chain.nodes]


@overload
def load_torque(chain: Chain, w: float) -> float: ...
@overload
def load_torque(chain: Chain, w: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
def load_torque(chain: Chain, w: float | npt.NDArray[np.float64]) -> float | npt.NDArray[np.float64]:
    """L(w): the drive torque that holds every node at speed w > 0 [N m] (w may be an array)."""
    return sum(node_loads(chain, w))


@overload
def parameter_of_speed(chain: Chain, w: float) -> float: ...
@overload
def parameter_of_speed(chain: Chain, w: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
def parameter_of_speed(chain: Chain, w: float | npt.NDArray[np.float64]) -> float | npt.NDArray[np.float64]:
    """The drive parameter (Drive.parameter) whose all-slip equilibrium turns at speed w > 0 (w may be an
    array)."""
    dr = chain.drive
    if dr.speed_loop and not cast(float, dr.k_i) > 0 and dr.k_p == 0:
        raise ParameterError("a pi drive with k_p = k_i = 0 applies no torque")
    if np.ndim(w) == 0:  # one speed (a root finder's step): in one compiled call
        return speed_balance(chain).parameter(float(w))
    load = load_torque(chain, w)
    if dr.kind == "voltage":
        assert dr.k_m is not None  # a voltage drive's k_m is required on construction
        return load / dr.k_m
    if dr.kind == "torque":
        return load
    assert dr.k_i is not None and dr.k_p is not None  # required by a speed loop on construction
    if dr.k_i > 0:
        return w + 0.0 * load
    return w + load / dr.k_p


# How the drive parameter of an all-slip equilibrium follows from its load (_parameter_of_speed).
LOAD_OVER_K_M, LOAD, SPEED, SPEED_PLUS_LOAD_OVER_K_P = range(4)


class SpeedBalance(NamedTuple):
    """What :func:`parameter_of_speed` needs of a chain, as tables for compiled code: each node's contact law code
    (-1: none), its law parameters (T_s, T_c, omega_s, delta, b) and damping d as a row of ``table``, how the
    parameter follows from the load (``rule``), and k_m or k_p (``gain``)."""

    codes: npt.NDArray[np.int64]
    table: npt.NDArray[np.float64]
    rule: int
    gain: float

    def parameter(self, w: float) -> float:
        """parameter_of_speed at one speed w, in one compiled call (a root finder's step)."""
        return float(_parameter_of_speed(self.codes, self.table, self.rule, self.gain, w))


@lru_cache(maxsize=256)
def speed_balance(chain: Chain) -> SpeedBalance:
    """The chain's :class:`SpeedBalance`."""
    codes = np.array([-1 if nd.contact is None else LAW_CODES[nd.contact.law] for nd in chain.nodes], dtype=np.int64)
    table = np.array(
        [(0.0,) * 5 + (nd.d,) if nd.contact is None else (*_law_args(nd.contact)[1:], nd.d) for nd in chain.nodes],
        dtype=float,
    )
    dr = chain.drive
    if dr.kind == "voltage":
        return SpeedBalance(codes, table, LOAD_OVER_K_M, cast(float, dr.k_m))
    if dr.kind == "torque":
        return SpeedBalance(codes, table, LOAD, 1.0)
    if cast(float, dr.k_i) > 0:
        return SpeedBalance(codes, table, SPEED, 1.0)
    return SpeedBalance(codes, table, SPEED_PLUS_LOAD_OVER_K_P, cast(float, dr.k_p))


@njit(cache=True)
def _parameter_of_speed(
    codes: npt.NDArray[np.int64], table: npt.NDArray[np.float64], rule: int, gain: float, w: float
) -> float:
    """parameter_of_speed at one speed from :func:`speed_balance`'s tables, in node_loads' and load_torque's
    order of operations (so bit for bit their result)."""
    load = 0.0
    for i in range(codes.shape[0]):
        friction = 0.0
        if codes[i] >= 0:
            t_s, t_c, omega_s, delta, b = table[i, 0], table[i, 1], table[i, 2], table[i, 3], table[i, 4]
            friction = F.friction_law(codes[i], t_s, t_c, omega_s, delta, b, 1.0, abs(w))
        load += friction + table[i, 5] * w
    if rule == LOAD_OVER_K_M:
        return load / gain
    if rule == LOAD:
        return load
    if rule == SPEED:
        return w + 0.0 * load
    return w + load / gain


def equilibrium_state(chain: Chain, w: float) -> npt.NDArray[np.float64]:
    """The state of the all-slip equilibrium of speed w (layout of drillnes.physics.chain)."""
    state: npt.NDArray[np.float64] = equilibrium_states(chain, np.array([float(w)]))[0]
    return state


def equilibrium_states(chain: Chain, ws: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """The states of the all-slip equilibria of speeds ``ws`` > 0, one row each (what :func:`equilibrium_state`
    gives for each, bit for bit)."""
    ws = np.asarray(ws, dtype=float).ravel()
    n = chain.n_nodes
    x = np.zeros((ws.size, chain.n_states))
    loads = np.stack([np.broadcast_to(v, ws.shape) for v in node_loads(chain, ws)], axis=1)
    below = np.cumsum(loads[:, ::-1], axis=1)[:, ::-1]  # below[:, i] = sum_{j >= i} load_j
    for i in range(1, n):
        x[:, i - 1] = -below[:, i] / chain.springs[i - 1].k
    x[:, n - 1 : 2 * n - 1] = ws[:, None]
    for j in range(len(chain.absorbers)):
        x[:, 2 * n + 2 * j] = ws
    dr = chain.drive
    if dr.speed_loop:
        assert dr.k_i is not None and dr.tau_ref is not None  # a speed loop's are filled in on construction
        z = 2 * n - 1 + 2 * len(chain.absorbers)
        x[:, z] = below[:, 0] / dr.k_i if dr.k_i > 0 else 0.0
        if dr.tau_ref > 0:
            x[:, z + 1] = parameter_of_speed(chain, ws)
        if dr.kind == "impedance":  # the torque mean is the steady string torque at the top
            x[:, z + dr.n_states - 1] = below[:, 1] if n > 1 else 0.0
    return x


def all_slip_speeds(chain: Chain, w_max: float = 1e3) -> list[float]:
    """Every speed 0 < w <= w_max of an all-slip equilibrium at the chain's drive parameter, ascending."""
    dr = chain.drive
    target = float(getattr(dr, dr.parameter))
    if dr.speed_loop and cast(float, dr.k_i) > 0:  # k_i is set for a speed loop
        return [target] if 0 < target <= w_max else []
    return list(_speeds(chain, target, float(w_max)))


@lru_cache(maxsize=1024)
def _speeds(chain: Chain, target: float, w_max: float) -> tuple[float, ...]:
    ws = np.geomspace(1e-9, w_max, 2000)
    r = parameter_of_speed(chain, ws) - target
    out = []
    for i in np.nonzero(np.sign(r[:-1]) * np.sign(r[1:]) < 0)[0]:
        out.append(bracketed_root(lambda w: float(parameter_of_speed(chain, w)) - target, ws[i], ws[i + 1]))
    return tuple(out)


def bracketed_root(f: Callable[[float], float], a: float, b: float, tol: float = 1e-15) -> float:
    """The zero of a continuous f with f(a) f(b) < 0, to a bracket of width <= tol (1 + |x|): Illinois regula
    falsi, the kernel's root finder (:mod:`drillnes.physics.roots`). Not scipy's brentq: importing
    scipy.optimize costs 0.44 s, most of a whole ``drillnes simulate``'s start."""
    a, b = float(a), float(b)
    fa, fb = f(a), f(b)
    side = 0
    for _ in range(400):
        if fa == 0.0 or fb == 0.0 or abs(b - a) <= tol * (1.0 + max(abs(a), abs(b))):
            break
        c = illinois_point(a, fa, b, fb)
        a, fa, b, fb, side = illinois_narrowed(a, fa, b, fb, side, c, f(c))
    return a if abs(fa) < abs(fb) else b


def drive_torque_at_rest(chain: Chain) -> float | None:
    """The drive's torque while the string rests [N m]: k_m u or the set torque; None for a PI loop (its
    integrator winds up while the top is at rest, so the string cannot rest unless omega_ref = 0)."""
    dr = chain.drive
    if dr.kind == "voltage":
        assert dr.k_m is not None and dr.u is not None  # a voltage drive's are filled in on construction
        return dr.k_m * dr.u
    if dr.kind == "torque":
        return dr.torque
    return None


def stuck_set(chain: Chain) -> tuple[list[tuple[float, float]], npt.NDArray[np.float64]] | None:
    """The stuck set: every node at rest, each contact holding at most its static limit. None where the string
    cannot rest (the drive torque exceeds the sum of the static limits, or a PI loop).

    At rest node i balances T_app,i = f_i, with |f_i| <= T_s,i at a contact and f_i = 0 elsewhere; spring i then
    carries k_i alpha[i+1] = -sum_{j > i} f_j, and the drive torque is sum_i f_i. Returns the interval of each
    twist alpha[i+1] over the set (its projection) and one state in it (each contact holding the same share
    of its limit)."""
    tau = drive_torque_at_rest(chain)
    limits = np.array([0.0 if nd.contact is None else nd.contact.T_s for nd in chain.nodes])
    total = limits.sum()
    if tau is None or abs(tau) > total:
        return None
    ranges = []
    for i, sp in enumerate(chain.springs):
        above, below = limits[: i + 1].sum(), limits[i + 1 :].sum()
        lo, hi = max(-below, tau - above), min(below, tau + above)  # sum_{j > i} f_j
        ranges.append((float(-hi / sp.k), float(-lo / sp.k)))
    f = tau * limits / total if total > 0 else limits
    x = np.zeros(chain.n_states)
    for i, sp in enumerate(chain.springs):
        x[i] = -f[i + 1 :].sum() / sp.k
    return ranges, x

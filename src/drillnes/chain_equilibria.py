"""Equilibria of a torsional chain's inclusion in which every node turns (all contacts slipping), their linear
stability, and the Hopf points in the drive parameter.

In such an equilibrium every node turns at one speed w > 0 (no spring changes its twist), each absorber rides
its node unstretched (alpha_a = 0, omega_a = w), and the drive balances the load

    L(w) = sum_c T_c(w) + sum_i d_i w,          T_c(w) = T_level,c(w) + b_c w  (the slip law at w > 0),

while spring i carries what lies below it: k_i alpha[i+1] = -sum_{j > i} (T_j(w) + d_j w). The drive
parameter of the equilibrium of speed w is explicit:

* ``voltage``: u = L(w) / k_m;    ``torque``: torque = L(w);
* ``pi``: omega_ref = w when k_i > 0 (the integrator holds z = L(w) / k_i, so the speed error vanishes);
  with k_i = 0, omega_ref = w + L(w) / k_p (a proportional loop keeps a speed offset).

So the branch is parametrised by w, as drillnes.equilibria does for the paper's rig. Its stability comes from
the Jacobian of drillnes.physics.field (all contacts in slip +1); an absorber without a linear spring adds an
exactly neutral eigenvalue (its column is zero at alpha_a = 0), which is removed as in drillnes.equilibria.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.optimize import brentq

from .model import ParameterError
from .physics import Chain
from .physics import field as F


@dataclass(frozen=True)
class ChainEquilibrium:
    """An all-slip equilibrium: drive parameter, common speed, state, stability-deciding eigenvalues."""

    parameter: float
    speed: float
    state: np.ndarray
    eigenvalues: np.ndarray
    neutral: int
    stable: bool

    @property
    def max_real(self) -> float:
        return float(np.max(self.eigenvalues.real)) if self.eigenvalues.size else -np.inf


def _contact_torque(chain: Chain, i: int, w: float) -> float:
    ct = chain.nodes[i].contact
    if ct is None:
        return 0.0
    level = ct.T_c
    if ct.law == "stribeck":
        level += (ct.T_s - ct.T_c) * np.exp(-((w / ct.omega_s) ** ct.delta))
    return level + ct.b * w


def node_loads(chain: Chain, w: float) -> np.ndarray:
    """Torque each node needs at speed w > 0 to keep turning: its contact's slip torque and its damping [N m]."""
    return np.array([_contact_torque(chain, i, w) + nd.d * w for i, nd in enumerate(chain.nodes)])


def load_torque(chain: Chain, w):
    """L(w): the drive torque that holds every node at speed w > 0 [N m] (w may be an array)."""
    return sum(_contact_torque(chain, i, w) + nd.d * w for i, nd in enumerate(chain.nodes))


def parameter_of_speed(chain: Chain, w):
    """The drive parameter (Drive.parameter) whose all-slip equilibrium turns at speed w > 0 (w may be an
    array)."""
    dr = chain.drive
    load = load_torque(chain, w)
    if dr.kind == "voltage":
        return load / dr.k_m
    if dr.kind == "torque":
        return load
    if dr.k_i > 0:
        return w + 0.0 * load
    if dr.k_p == 0:
        raise ParameterError("a pi drive with k_p = k_i = 0 applies no torque")
    return w + load / dr.k_p


def equilibrium_state(chain: Chain, w: float) -> np.ndarray:
    """The state of the all-slip equilibrium of speed w (layout of drillnes.physics.chain)."""
    n = chain.n_nodes
    x = np.zeros(chain.n_states)
    below = np.cumsum(node_loads(chain, w)[::-1])[::-1]     # below[i] = sum_{j >= i} load_j
    for i in range(1, n):
        x[i - 1] = -below[i] / chain.springs[i - 1].k
    x[n - 1:2 * n - 1] = w
    for j in range(len(chain.absorbers)):
        x[2 * n + 2 * j] = w
    dr = chain.drive
    if dr.kind == "pi":
        z = 2 * n - 1 + 2 * len(chain.absorbers)
        x[z] = load_torque(chain, w) / dr.k_i if dr.k_i > 0 else 0.0
        if dr.tau_ref > 0:
            x[z + 1] = parameter_of_speed(chain, w)
    return x


def _deciding(chain: Chain) -> list[int]:
    """State indices whose eigenvalues decide stability: all but alpha_a of absorbers without a linear spring."""
    n = chain.n_nodes
    neutral = {2 * n - 1 + 2 * j for j, ab in enumerate(chain.absorbers) if ab.k_lin == 0}
    return [k for k in range(chain.n_states) if k not in neutral]


def jacobian(chain: Chain, x: np.ndarray) -> np.ndarray:
    """Jacobian of the field with every contact slipping forward (+1), at state x (the drive parameter as the
    chain says)."""
    fpar, ipar = chain.packed()
    a = np.empty((chain.n_states, chain.n_states))
    F.chain_jacobian(np.asarray(x, dtype=float), np.ones(len(chain.contact_nodes), dtype=np.int64), fpar, ipar, a)
    return a


def equilibrium_at_speed(chain: Chain, w: float) -> ChainEquilibrium:
    """The all-slip equilibrium of speed w > 0 and its stability (the chain's drive parameter is set to match)."""
    at = chain.with_drive_parameter(parameter_of_speed(chain, w))
    x = equilibrium_state(at, w)
    keep = _deciding(at)
    eig = np.linalg.eigvals(jacobian(at, x)[np.ix_(keep, keep)])
    return ChainEquilibrium(parameter_of_speed(chain, w), float(w), x, eig, at.n_states - len(keep),
                            bool(np.max(eig.real) < 0))


def all_slip_speeds(chain: Chain, w_max: float = 1e3) -> list[float]:
    """Every speed 0 < w <= w_max of an all-slip equilibrium at the chain's drive parameter, ascending."""
    dr = chain.drive
    target = getattr(dr, dr.parameter)
    if dr.kind == "pi" and dr.k_i > 0:
        return [float(target)] if 0 < target <= w_max else []
    return list(_speeds(chain, float(target), float(w_max)))


@lru_cache(maxsize=1024)
def _speeds(chain: Chain, target: float, w_max: float) -> tuple[float, ...]:
    ws = np.geomspace(1e-9, w_max, 2000)
    r = parameter_of_speed(chain, ws) - target
    out = []
    for i in np.nonzero(np.sign(r[:-1]) * np.sign(r[1:]) < 0)[0]:
        out.append(float(brentq(lambda w: parameter_of_speed(chain, w) - target, ws[i], ws[i + 1], xtol=1e-15)))
    return tuple(out)


def all_slip_equilibrium(chain: Chain) -> ChainEquilibrium | None:
    """The fastest all-slip equilibrium at the chain's drive parameter, or None where there is none."""
    speeds = all_slip_speeds(chain)
    return equilibrium_at_speed(chain, speeds[-1]) if speeds else None


def hopf_points(chain: Chain, w_min: float = 1e-3, w_max: float = 100.0, n_grid: int = 2000) -> list[dict]:
    """Where a complex pair of the all-slip branch crosses the imaginary axis, by increasing speed: the count
    of eigenvalues with positive real part changes between grid points in w and the crossing real part is
    refined by Brent's method. Each: ``speed``, ``parameter`` (drive parameter), ``frequency`` [Hz],
    ``direction`` (``"stabilising"`` when the branch is stable above it)."""
    ws = np.geomspace(w_min, w_max, n_grid)

    def eigs(w):
        return equilibrium_at_speed(chain, w).eigenvalues

    counts = np.array([int(np.sum(eigs(w).real > 0)) for w in ws])
    out = []
    for i in np.nonzero(counts[:-1] != counts[1:])[0]:
        k = min(counts[i], counts[i + 1])

        def crossing(w, k=k):
            return float(np.sort(eigs(w).real)[::-1][k])

        w = brentq(crossing, ws[i], ws[i + 1], xtol=1e-14, rtol=1e-14)
        ev = eigs(w)
        j = int(np.argmin(np.abs(ev.real)))
        if abs(ev[j].imag) <= 1e-6 * max(1.0, np.abs(ev).max()):
            continue    # a real eigenvalue through 0: a fold of the branch, not a Hopf point
        out.append({"speed": float(w), "parameter": float(parameter_of_speed(chain, w)),
                    "frequency": float(abs(ev[j].imag) / (2 * np.pi)),
                    "direction": "stabilising" if counts[i + 1] < counts[i] else "destabilising"})
    return out

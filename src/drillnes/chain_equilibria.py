"""Equilibria of a torsional chain's inclusion in which every node turns (all contacts slipping), their linear
stability, and the Hopf points in the drive parameter. The balance itself (load, drive parameter of a speed, the
equilibrium state) is drillnes.physics.balance's; what follows it here is taken from there.

The branch is parametrised by its speed w, as drillnes.equilibria does for the paper's rig. Its stability comes from
the Jacobian of drillnes.physics.field (all contacts in slip +1); an absorber without a linear spring adds an
exactly neutral eigenvalue (its column is zero at alpha_a = 0), which is removed as in drillnes.equilibria.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .physics import Chain
from .physics import field as F
from .physics.balance import all_slip_speeds, equilibrium_state, parameter_of_speed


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

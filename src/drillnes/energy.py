"""Energy bookkeeping along a trajectory, for any torsional chain (the paper's rig included).

Stored energy (state layout in :mod:`drillnes.physics.chain`)::

    kinetic = sum_i J_i omega_i^2 / 2 (+ sum_j J_a,j omega_a,j^2 / 2)
    elastic = sum_i k_i alpha_i^2 / 2 (+ sum_j k_lin,j alpha_a,j^2 / 2 + k_nl,j alpha_a,j^4 / 4)

Balance: drive work = change of stored energy + dissipation, where drive work = int T_drive omega_0 dt (the
paper's motor: k_m u_c omega_u) and dissipation = friction at each contact (int T_f omega dt, zero while stuck)
+ absorber dashpots (int c (omega_a - omega_node)^2 dt) + damping to ground and spring dampers. The integrals
are quadratures carried by the integrator with the state (drillnes.physics.field.power_flows), so they share
its accuracy; the stored energy comes from the parts (Chain.stored_energy).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np
import numpy.typing as npt

from .errors import ParameterError
from .integrate import Trajectory, check_trajectory


@dataclass(kw_only=True)
class EnergyBudget:
    """Energy terms along a trajectory [J]: stored in the string (nodes and springs) and in the absorbers, the
    drive's work (``motor_work``), each contact's friction dissipation (``contact_friction``, one row per
    contact, named ``contact_names``), the absorbers' dashpots (``damper``) and the viscous damping of the
    string (``damping``: to ground and in the spring dampers)."""

    t: npt.NDArray[np.float64]
    kinetic_primary: npt.NDArray[np.float64]
    kinetic_nes: npt.NDArray[np.float64]
    elastic_primary: npt.NDArray[np.float64]
    elastic_nes: npt.NDArray[np.float64]
    motor_work: npt.NDArray[np.float64]
    contact_friction: npt.NDArray[np.float64]
    damper: npt.NDArray[np.float64]
    damping: npt.NDArray[np.float64]
    contact_names: tuple[str, ...]

    @property
    def stored(self) -> npt.NDArray[np.float64]:
        return self.kinetic_primary + self.kinetic_nes + self.elastic_primary + self.elastic_nes

    @property
    def dissipated(self) -> npt.NDArray[np.float64]:
        return cast(npt.NDArray[np.float64], self.contact_friction.sum(axis=0) + self.damper + self.damping)

    @property
    def residual(self) -> npt.NDArray[np.float64]:
        """motor work - (stored - stored(t0)) - dissipated [J]; zero for an exact solution."""
        return cast(npt.NDArray[np.float64], self.motor_work - (self.stored - self.stored[0]) - self.dissipated)

    @property
    def relative_residual(self) -> float:
        """max |residual| relative to the largest energy flow (motor work) over the run."""
        scale = max(np.max(np.abs(self.motor_work)), np.max(np.abs(self.dissipated)), 1e-300)
        return float(np.max(np.abs(self.residual)) / scale)

    @property
    def nes_dissipated_share(self) -> float:
        """Share of the drive's input dissipated by the absorbers' dashpots over the run."""
        w = self.motor_work[-1]
        return float(self.damper[-1] / w) if w != 0 else 0.0


def energy_budget(traj: Trajectory) -> EnergyBudget:
    """The energy terms along a trajectory simulated with its quadratures (``simulate(..., quadratures=True)``)."""
    traj = check_trajectory(traj)
    chain = traj.chain
    q = traj.quadratures
    if q.shape[0] == 0:
        raise ParameterError("traj carries no energy quadratures (simulate with quadratures=True)")
    nc, na = len(chain.contact_nodes), len(chain.absorbers)
    kin, el, kin_a, el_a = chain.stored_energy(traj.y)
    return EnergyBudget(
        t=traj.t,
        kinetic_primary=kin,
        kinetic_nes=kin_a,
        elastic_primary=el,
        elastic_nes=el_a,
        motor_work=q[0],
        contact_friction=q[1 : 1 + nc],
        damper=q[1 + nc : 1 + nc + na].sum(axis=0),
        damping=q[1 + nc + na] + q[2 + nc + na],
        contact_names=traj.events.contact_names,
    )

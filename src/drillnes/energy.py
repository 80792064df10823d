"""Energy bookkeeping along a trajectory.

Stored energy (state layout in :mod:`drillnes.model`)::

    kinetic = J_u omega_u^2 / 2 + J_l omega_l^2 / 2 (+ J_add omega_a^2 / 2)
    elastic = k_theta alpha^2 / 2 (+ k_nl alpha_a^4 / 4 + k_lin alpha_a^2 / 2)

Balance: motor work = change of stored energy + dissipation, where motor work = int k_m u_c omega_u dt and
dissipation = friction at each disc (int T_f omega dt, zero while stuck) + NES dashpot
(int c_a (omega_a - omega_l)^2 dt). The integrals are quadratures carried by the integrator with the state,
so they share its accuracy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .integrate import Trajectory


@dataclass
class EnergyBudget:
    t: np.ndarray
    kinetic_primary: np.ndarray
    kinetic_nes: np.ndarray
    elastic_primary: np.ndarray
    elastic_nes: np.ndarray
    motor_work: np.ndarray
    upper_friction: np.ndarray
    lower_friction: np.ndarray
    damper: np.ndarray

    @property
    def stored(self) -> np.ndarray:
        return self.kinetic_primary + self.kinetic_nes + self.elastic_primary + self.elastic_nes

    @property
    def dissipated(self) -> np.ndarray:
        return self.upper_friction + self.lower_friction + self.damper

    @property
    def residual(self) -> np.ndarray:
        """motor work - (stored - stored(t0)) - dissipated [J]; zero for an exact solution."""
        return self.motor_work - (self.stored - self.stored[0]) - self.dissipated

    @property
    def relative_residual(self) -> float:
        """max |residual| relative to the largest energy flow (motor work) over the run."""
        scale = max(np.max(np.abs(self.motor_work)), np.max(np.abs(self.dissipated)), 1e-300)
        return float(np.max(np.abs(self.residual)) / scale)

    @property
    def nes_dissipated_share(self) -> float:
        """Share of the motor's input dissipated by the NES dashpot over the run."""
        w = self.motor_work[-1]
        return float(self.damper[-1] / w) if w != 0 else 0.0


def energy_budget(traj: Trajectory) -> EnergyBudget:
    m = traj.model
    d = m.drillstring
    y = traj.y
    q = traj.quadratures
    kin_p = 0.5 * d.J_u * y[1] ** 2 + 0.5 * d.J_l * y[2] ** 2
    el_p = 0.5 * d.k_theta * y[0] ** 2
    if m.nes is not None:
        kin_n = 0.5 * m.nes.J_add * y[4] ** 2
        el_n = 0.25 * m.nes.k_nl * y[3] ** 4 + 0.5 * m.nes.k_lin * y[3] ** 2
    else:
        kin_n = el_n = np.zeros_like(traj.t)
    return EnergyBudget(traj.t, kin_p, kin_n, el_p, el_n, q[0], q[1], q[2], q[3])

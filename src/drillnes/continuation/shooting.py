"""The periodic orbits' shooting system in scaled coordinates, with its pseudo-arclength corrector.

Unknowns z = (x0, T, parameter value); equations phi_T(x0; value) - x0 = 0 and the phase condition that the
bit's speed at t = 0 is the slipping equilibrium's (:meth:`Problem.section_level`). The monodromy comes from
the variational equations with saltation matrices; only the derivative with respect to the parameter is a
central finite difference of the flow map (step 1e-6 of the parameter scale)."""

from __future__ import annotations

from typing import TYPE_CHECKING, cast

import numpy as np
import numpy.typing as npt

from ..errors import ParameterError
from ..integrate import IntegrationError, flow_with_monodromy, vector_field
from ..periodic import ShootingError, poincare_multipliers, trivial_multiplier
from .branch import ContinuationSettings, PeriodicPoint, stick_signature

if TYPE_CHECKING:
    from ..integrate import Flow
    from .problem import Problem


class PeriodicSystem:
    """Residual and Jacobian of the shooting system in scaled coordinates zs = z / sc."""

    def __init__(self, prob: Problem, settings: ContinuationSettings, scale: float) -> None:
        self.prob = prob
        self.settings = settings
        self.n = prob.model.n_states
        self.sc = np.ones(self.n + 2)
        self.sc[-1] = scale
        self.history: list[float] = []  # residual norms of the last correction

    def param_derivative(
        self, x0: npt.NDArray[np.float64], period: float, parameter_value: float, h: float | None = None
    ) -> npt.NDArray[np.float64]:
        """d(phi_T(x0; value) - x0) / d value by central differences with step ``h`` (default 1e-6 of the
        parameter scale)."""
        h = 1e-6 * self.sc[-1] if h is None else h
        solver = self.settings.solver
        mp, up = self.prob.at(parameter_value + h)
        mm, um = self.prob.at(parameter_value - h)
        xp = flow_with_monodromy(mp, up, x0, period, solver, variational=False).x
        xm = flow_with_monodromy(mm, um, x0, period, solver, variational=False).x
        return (xp - xm) / (2 * h)

    def evaluate(self, zs: npt.NDArray[np.float64]) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], Flow]:
        n = self.n
        z = zs * self.sc
        x0, period, parameter_value = z[:n], z[n], z[n + 1]
        model, drive_value = self.prob.at(parameter_value)
        solver = self.settings.solver
        flow = flow_with_monodromy(model, drive_value, x0, period, solver)
        assert flow.monodromy is not None  # variational flow: the monodromy is computed
        level = self.prob.section_level(parameter_value)
        r = np.concatenate([flow.x - x0, [x0[self.prob.bit] - level]])
        jac = np.zeros((n + 1, n + 2))
        jac[:n, :n] = flow.monodromy - np.eye(n)
        jac[:n, n] = vector_field(model, drive_value, flow.x, flow.modes)
        h = 1e-6 * self.sc[-1]
        jac[:n, n + 1] = self.param_derivative(x0, period, parameter_value, h)
        jac[n, self.prob.bit] = 1.0
        jac[n, n + 1] = -(
            self.prob.section_level(parameter_value + h) - self.prob.section_level(parameter_value - h)
        ) / (2 * h)
        return r, jac * self.sc, flow

    @staticmethod
    def tangent(jac_s: npt.NDArray[np.float64], orient: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        t: npt.NDArray[np.float64] = np.linalg.svd(jac_s)[2][-1]
        return t if np.dot(t, orient) >= 0 else -t

    def correct(
        self, zp: npt.NDArray[np.float64], tau: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64] | None, Flow | None, bool, int]:
        """Newton on the hyperplane orthogonal to ``tau`` through ``zp``: (zs, jac_s, flow, converged,
        iterations); jac_s and flow are None unless it converged."""
        zs = zp.copy()
        self.history = []
        for it in range(1, self.settings.newton_max_iter + 1):
            try:
                r, jac_s, flow = self.evaluate(zs)
            except (IntegrationError, ParameterError):
                return zs, None, None, False, it
            if not np.all(np.isfinite(jac_s)):
                return zs, None, None, False, it
            self.history.append(float(np.linalg.norm(r)))
            a = np.vstack([jac_s, tau])
            rhs = -np.concatenate([r, [np.dot(tau, zs - zp)]])
            try:
                step = np.linalg.solve(a, rhs)
            except np.linalg.LinAlgError:
                return zs, None, None, False, it
            zs = zs + step
            if zs[self.n] <= 0:
                return zs, None, None, False, it
            if (
                np.linalg.norm(step) < self.settings.newton_tol * max(1.0, cast(float, np.linalg.norm(zs)))
                and np.linalg.norm(r) < 1e3 * self.settings.newton_tol
            ):
                try:
                    r, jac_s, flow = self.evaluate(zs)
                except (IntegrationError, ParameterError):
                    return zs, None, None, False, it
                self.history.append(float(np.linalg.norm(r)))
                return zs, jac_s, flow, True, it
        return zs, None, None, False, self.settings.newton_max_iter

    def point(
        self,
        zs: npt.NDArray[np.float64],
        flow: Flow,
        its: int,
        tau: npt.NDArray[np.float64],
    ) -> PeriodicPoint:
        n = self.n
        z = zs * self.sc
        model, drive_value = self.prob.at(z[n + 1])
        f = vector_field(model, drive_value, flow.x, flow.modes)
        assert flow.monodromy is not None  # a flow from evaluate (variational)
        mult = np.linalg.eigvals(flow.monodromy)
        try:
            sec = poincare_multipliers(flow.monodromy, f, self.prob.bit)
            triv = trivial_multiplier(flow.monodromy, f, self.prob.bit)
        except ShootingError:  # the flow is tangent to the section (not at a converged orbit on it)
            sec, triv = np.delete(mult, int(np.argmin(np.abs(mult - 1.0)))), None
        return PeriodicPoint(
            parameter_value=float(z[n + 1]),
            x0=z[:n].copy(),
            period=float(z[n]),
            multipliers=mult,
            stable=bool(np.all(np.abs(sec) < 1)),
            bit_min=flow.bit_min,
            bit_max=flow.bit_max,
            stick_signature=stick_signature(flow),
            newton_iterations=its,
            tangent_param=float(tau[-1]),
            section_multipliers=sec,
            trivial=triv,
            tangent=np.array(tau, dtype=float),
        )

    def scaled(self, pt: PeriodicPoint) -> npt.NDArray[np.float64]:
        return np.concatenate([pt.x0, [pt.period, pt.parameter_value]]) / self.sc

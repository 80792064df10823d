"""Periodic orbits of the non-smooth system: shooting with a saltation-based monodromy, Floquet multipliers.

Shooting solves for (x0, T) with phi_T(x0) = x0 and the phase condition omega_l(0) = ``level`` (a Poincare
section crossed upward in slip; by default the slipping equilibrium's speed, which every orbit around it
crosses). Newton's matrix is ``[[M - I, f(x(T))], [e_omega_l^T, 0]]`` with M the monodromy matrix, computed
from the variational equations on each smooth segment and the saltation matrix at each switching event
(:func:`drillnes.integrate.flow_with_monodromy`), not from finite differences.

Sticking and the multipliers: when a disc sticks, the saltation matrix of the slip-to-stick event zeroes the
row of its speed (every nearby state arrives at omega = 0), so an orbit with a stick phase has a Floquet
multiplier exactly 0 (the Filippov limit; the switch model shows a tiny one instead). The phase condition
lives on a section crossed in slip, so stick phases never sit at the section.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .integrate import (IntegrationError, SolverSettings, default_section_level, flow_with_monodromy,
                        simulate, vector_field)
from .model import OMEGA_L, Model, ParameterError, initial_state
from .steady import classify, stuck_time

SHOOTING_SETTINGS = SolverSettings(rtol=1e-12, atol=1e-14)


class ShootingError(RuntimeError):
    """Newton's method for the periodic orbit did not converge."""


@dataclass
class PeriodicOrbit:
    u_c: float
    x0: np.ndarray                  # state on the section omega_l = level (model layout)
    period: float                   # s
    multipliers: np.ndarray         # Floquet multipliers (eigenvalues of the monodromy matrix)
    monodromy: np.ndarray
    stable: bool                    # all non-trivial multipliers inside the unit circle
    newton_iterations: int
    residual: float                 # |phi_T(x0) - x0| at convergence
    level: float
    wl_min: float
    wl_max: float
    stick_fraction: float

    @property
    def trivial_multiplier(self) -> complex:
        return complex(self.multipliers[np.argmin(np.abs(self.multipliers - 1.0))])

    @property
    def nontrivial_multipliers(self) -> np.ndarray:
        i = int(np.argmin(np.abs(self.multipliers - 1.0)))
        return np.delete(self.multipliers, i)


def shoot(model: Model, u_c: float, x_guess, period_guess: float, *, level: float | None = None,
          settings: SolverSettings = SHOOTING_SETTINGS, tol: float = 1e-10, max_iter: int = 30) -> PeriodicOrbit:
    """Newton's method on (x0, T); ``x_guess`` near the section omega_l = level."""
    n = model.n_states
    level = default_section_level(model, u_c) if level is None else float(level)
    x = initial_state(model, x_guess).copy()
    x[OMEGA_L] = level
    period = float(period_guess)
    if not period > 0:
        raise ParameterError(f"period guess must be > 0, got {period_guess}")
    eye = np.eye(n)
    residual = np.inf
    for it in range(1, max_iter + 1):
        try:
            flow = flow_with_monodromy(model, u_c, x, period, settings)
            x_t, mono, modes = flow.x, flow.monodromy, flow.modes
        except IntegrationError as exc:
            raise ShootingError(f"shooting at u_c = {u_c} V failed: {exc}") from None
        r = x_t - x
        residual = float(np.linalg.norm(r))
        if residual < tol * max(1.0, np.linalg.norm(x)):
            break
        a = np.zeros((n + 1, n + 1))
        a[:n, :n] = mono - eye
        a[:n, n] = vector_field(model, u_c, x_t, modes)
        a[n, OMEGA_L] = 1.0
        try:
            step = np.linalg.solve(a, np.concatenate([-r, [0.0]]))
        except np.linalg.LinAlgError:
            raise ShootingError(f"shooting at u_c = {u_c} V: singular Newton matrix") from None
        if not np.all(np.isfinite(step)):
            raise ShootingError(f"shooting at u_c = {u_c} V: non-finite Newton step")
        # Damp steps that would move the period by more than a quarter (keeps Newton on the branch).
        scale = min(1.0, 0.25 * period / max(abs(step[n]), 1e-300))
        x = x + scale * step[:n]
        period = period + scale * step[n]
        if not period > 0:
            raise ShootingError(f"shooting at u_c = {u_c} V: the period became non-positive")
    else:
        raise ShootingError(f"shooting at u_c = {u_c} V did not converge in {max_iter} iterations "
                            f"(residual {residual:.3g})")
    mult = np.linalg.eigvals(mono)
    i_triv = int(np.argmin(np.abs(mult - 1.0)))
    others = np.delete(mult, i_triv)
    one = simulate(model, u_c, period, x0=x, t_eval=np.linspace(0.0, period, 2001), settings=settings,
                   section_level=level, quadratures=False)
    wl_max = float(max(one.y[OMEGA_L].max(), one.monitors.max_x[:, OMEGA_L].max(initial=-np.inf)))
    wl_min = float(min(one.y[OMEGA_L].min(), one.monitors.min_x[:, OMEGA_L].min(initial=np.inf)))
    if wl_max - wl_min < 1e-8 * max(1.0, abs(wl_max)):
        raise ShootingError(f"shooting at u_c = {u_c} V converged to the equilibrium, not to a periodic orbit; "
                            "start from a guess farther from it")
    stuck = stuck_time(one, 0.0, period)
    return PeriodicOrbit(float(u_c), x, period, mult, mono, bool(np.all(np.abs(others) < 1.0)), it, residual,
                         level, wl_min, wl_max, stuck / period)


def find_periodic_orbit(model: Model, u_c: float, x0=None, *, t_transient: float = 400.0,
                        settings: SolverSettings = SHOOTING_SETTINGS, **kwargs) -> PeriodicOrbit:
    """Seed the shooting with a simulation from ``x0`` (rest by default) that settles on a limit cycle."""
    tr = simulate(model, u_c, t_transient, x0, settings=SolverSettings(rtol=1e-10, atol=1e-12),
                  quadratures=False)
    s = classify(tr)
    if s.kind != "periodic" or tr.monitors.section_x.shape[0] == 0:
        raise ShootingError(f"the simulation from x0 at u_c = {u_c} V ends on a(n) {s.kind} state, not on a "
                            "limit cycle; give a guess (x0 and period) instead")
    return shoot(model, u_c, tr.monitors.section_x[-1], s.period, level=tr.monitors.section_level,
                 settings=settings, **kwargs)


def hopf_guess(model: Model, u_c: float, amplitude: float) -> tuple[np.ndarray, float]:
    """A shooting guess near a small orbit around the slipping equilibrium at u_c: the equilibrium plus
    ``amplitude`` (in omega_l, rad/s) along the critical eigenvector, at the phase where omega_l crosses its
    equilibrium value upward, and the linear period 2 pi / Im(lambda)."""
    from .equilibria import equilibrium, jacobian

    e = equilibrium(model, u_c)
    if e.stuck:
        raise ParameterError(f"no slipping equilibrium at u_c = {u_c} V")
    lam, vec = np.linalg.eig(jacobian(model, e.omega))
    lam_oscillating = np.where(np.abs(lam.imag) > 1e-12, lam.real, -np.inf)
    j = int(np.argmax(lam_oscillating))
    v = vec[:, j] / vec[OMEGA_L, j]
    # Re(v e^{i phi}) has omega_l component cos(phi): phi = -pi/2 puts omega_l at its mean, increasing.
    x = e.state + amplitude * np.real(v * np.exp(-0.5j * np.pi * np.sign(lam[j].imag)))
    return x, 2 * np.pi / abs(lam[j].imag)


def finite_difference_monodromy(model: Model, u_c: float, x0, period: float, h: float = 1e-6,
                                settings: SolverSettings = SHOOTING_SETTINGS) -> np.ndarray:
    """Central finite differences of the flow map over ``period`` (a check on the saltation monodromy)."""
    x0 = np.asarray(x0, dtype=float)
    n = x0.size
    out = np.empty((n, n))
    for j in range(n):
        dx = np.zeros(n)
        dx[j] = h
        plus = flow_with_monodromy(model, u_c, x0 + dx, period, settings).x
        minus = flow_with_monodromy(model, u_c, x0 - dx, period, settings).x
        out[:, j] = (plus - minus) / (2 * h)
    return out

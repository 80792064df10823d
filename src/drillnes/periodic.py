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

Floquet multipliers: the monodromy M has the trivial multiplier 1 (eigenvector f, the vector field at the
section point). It is removed exactly by projecting along f onto the section: the Poincare map's Jacobian is
P = (I - f e^T / (e^T f)) M restricted to the section {e^T v = 0} (e = e_omega_l, the section's normal). In the
basis (f, section) M is block triangular, [[1, b], [0, P]], so P's eigenvalues are M's less the trivial one,
without choosing "the eigenvalue closest to 1" (which swaps the trivial and the critical multiplier where a
multiplier approaches 1: near folds, Hopf points, or the NES's neutral direction). The trivial multiplier is
reported as e^T M f / e^T f, the diagonal entry of M along f (an accuracy check: it is 1 on an exact orbit).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import numpy.typing as npt

from . import progress
from .errors import ParameterError
from .errors import ShootingError as ShootingError  # re-exported: callers catch it from here
from .integrate import (
    IntegrationError,
    RunProgress,
    SolverSettings,
    check_model,
    default_section_level,
    drive_parameter_value,
    flow_with_monodromy,
    simulate,
    state_of,
    vector_field,
)
from .physics import Chain
from .steady import classify, stuck_time

SHOOTING_SETTINGS = SolverSettings(rtol=1e-12, atol=1e-14)


@dataclass(kw_only=True)
class PeriodicOrbit:
    drive_value: float
    x0: npt.NDArray[np.float64]  # state on the section omega_l = level (model layout)
    period: float  # s
    multipliers: npt.NDArray[Any]  # Floquet multipliers (eigenvalues of the monodromy matrix)
    monodromy: npt.NDArray[np.float64]
    stable: bool  # all non-trivial multipliers inside the unit circle
    newton_iterations: int
    residual: float  # |phi_T(x0) - x0| at convergence
    level: float
    bit_min: float
    bit_max: float
    stick_fraction: float
    section_multipliers: npt.NDArray[Any] | None = None  # eigenvalues of the Poincare map (n - 1 of them)
    trivial: float | None = None  # e^T M f / e^T f (1 on an exact orbit)

    @property
    def trivial_multiplier(self) -> complex:
        if self.trivial is not None:
            return complex(self.trivial)
        return complex(self.multipliers[np.argmin(np.abs(self.multipliers - 1.0))])

    @property
    def nontrivial_multipliers(self) -> npt.NDArray[Any]:
        """The Floquet multipliers less the trivial one: the Poincare map's eigenvalues."""
        if self.section_multipliers is not None:
            return self.section_multipliers
        i = int(np.argmin(np.abs(self.multipliers - 1.0)))
        return np.delete(self.multipliers, i)


def poincare_matrix(monodromy: npt.ArrayLike, f: npt.ArrayLike, section: int) -> npt.NDArray[np.float64]:
    """Jacobian of the Poincare map on the section x[section] = const through the orbit's point: the monodromy
    projected along the vector field f onto the section, P = (I - f e^T / (e^T f)) M, restricted to the
    section (rows and columns other than ``section``); (n - 1) x (n - 1)."""
    m = np.asarray(monodromy, dtype=float)
    f = np.asarray(f, dtype=float)
    n = m.shape[0]
    if not abs(f[section]) > 1e-300:
        raise ShootingError("the flow is tangent to the Poincare section: no Poincare map")
    e = np.zeros(n)
    e[section] = 1.0
    p: npt.NDArray[np.float64] = (np.eye(n) - np.outer(f, e) / f[section]) @ m
    keep = [i for i in range(n) if i != section]
    return p[np.ix_(keep, keep)]


def poincare_multipliers(monodromy: npt.ArrayLike, f: npt.ArrayLike, section: int) -> npt.NDArray[Any]:
    """The non-trivial Floquet multipliers: eigenvalues of :func:`poincare_matrix`."""
    return np.linalg.eigvals(poincare_matrix(monodromy, f, section))


def trivial_multiplier(monodromy: npt.ArrayLike, f: npt.ArrayLike, section: int) -> float:
    """The multiplier along the flow, e^T M f / e^T f (exactly 1 for an exact periodic orbit)."""
    f = np.asarray(f, dtype=float)
    return float((np.asarray(monodromy, dtype=float) @ f)[section] / f[section])


def _where(model: Chain, drive_value: float | None) -> str:
    """Where a run is made, for messages: ``u_c = 2 V`` on the paper's rig, ``drive.omega_ref = 5 rad/s`` on a
    chain."""
    chain = check_model(model)
    return f"{chain.drive_label} = {drive_parameter_value(model, drive_value):g} {chain.drive_unit}"


def shoot(
    model: Chain,
    drive_value: float | None,
    x_guess: npt.ArrayLike,
    period_guess: float,
    *,
    level: float | None = None,
    settings: SolverSettings = SHOOTING_SETTINGS,
    tol: float = 1e-10,
    max_iter: int = 30,
) -> PeriodicOrbit:
    """Newton's method on (x0, T); ``x_guess`` near the section omega_bit = level (omega_l on the paper's rig;
    any chain: the last node's speed, at the chain's drive parameter ``drive_value``)."""
    n = model.n_states
    sec = check_model(model).bit_speed_index
    where = _where(model, drive_value)
    level = default_section_level(model, drive_value) if level is None else float(level)
    x = state_of(model, x_guess).copy()
    x[sec] = level
    period = float(period_guess)
    if not period > 0:
        raise ParameterError(f"period guess must be > 0, got {period_guess}")
    eye = np.eye(n)
    residual = np.inf
    with progress.LateTask(
        f"shooting at {where}: Newton iterations (at most {max_iter})", max_iter, complete_at_end=False
    ) as newton:
        for it in range(1, max_iter + 1):
            newton.update(it - 1)
            try:
                flow = flow_with_monodromy(model, drive_value, x, period, settings)
                x_t, mono, modes = flow.x, flow.monodromy, flow.modes
            except IntegrationError as exc:
                raise ShootingError(f"shooting at {where} failed: {exc}") from None
            assert mono is not None  # variational flow: the monodromy is computed
            r = x_t - x
            residual = float(np.linalg.norm(r))
            if residual < tol * max(1.0, cast(float, np.linalg.norm(x))):
                break
            a = np.zeros((n + 1, n + 1))
            a[:n, :n] = mono - eye
            a[:n, n] = vector_field(model, drive_value, x_t, modes)
            a[n, sec] = 1.0
            try:
                step = np.linalg.solve(a, np.concatenate([-r, [0.0]]))
            except np.linalg.LinAlgError:
                raise ShootingError(f"shooting at {where}: singular Newton matrix") from None
            if not np.all(np.isfinite(step)):
                raise ShootingError(f"shooting at {where}: non-finite Newton step")
            # Damp steps that would move the period by more than a quarter (keeps Newton on the branch).
            scale = min(1.0, 0.25 * period / max(abs(step[n]), 1e-300))
            x = x + scale * step[:n]
            period = period + scale * step[n]
            if not period > 0:
                raise ShootingError(f"shooting at {where}: the period became non-positive")
        else:
            raise ShootingError(
                f"shooting at {where} did not converge in {max_iter} iterations (residual {residual:.3g})"
            )
    mult = np.linalg.eigvals(mono)
    f = vector_field(model, drive_value, x_t, modes)
    others = poincare_multipliers(mono, f, sec)
    one = simulate(
        model,
        drive_value,
        period,
        x0=x,
        t_eval=np.linspace(0.0, period, 2001),
        settings=settings,
        section_level=level,
        quadratures=False,
    )
    bit_max = float(max(one.y[sec].max(), one.monitors.max_x[:, sec].max(initial=-np.inf)))
    bit_min = float(min(one.y[sec].min(), one.monitors.min_x[:, sec].min(initial=np.inf)))
    if bit_max - bit_min < 1e-8 * max(1.0, abs(bit_max)):
        raise ShootingError(
            f"shooting at {where} converged to the equilibrium, not to a periodic orbit; "
            "start from a guess farther from it"
        )
    stuck = stuck_time(one, 0.0, period)
    return PeriodicOrbit(
        drive_value=drive_parameter_value(model, drive_value),
        x0=x,
        period=period,
        multipliers=mult,
        monodromy=mono,
        stable=bool(np.all(np.abs(others) < 1.0)),
        newton_iterations=it,
        residual=residual,
        level=level,
        bit_min=bit_min,
        bit_max=bit_max,
        stick_fraction=stuck / period,
        section_multipliers=others,
        trivial=trivial_multiplier(mono, f, sec),
    )


def find_periodic_orbit(
    model: Chain,
    drive_value: float | None,
    x0: npt.ArrayLike | None = None,
    *,
    t_transient: float = 400.0,
    settings: SolverSettings = SHOOTING_SETTINGS,
    **kwargs: Any,
) -> PeriodicOrbit:
    """Seed the shooting with a simulation from ``x0`` (rest by default) that settles on a limit cycle."""
    where = _where(model, drive_value)
    with RunProgress(
        f"periodic orbit at {where}: simulating the {t_transient:g} s transient", 0.0, t_transient
    ) as rule:
        tr = simulate(
            model,
            drive_value,
            t_transient,
            x0,
            settings=SolverSettings(rtol=1e-10, atol=1e-12),
            quadratures=False,
            early_stop=rule,
        )
    s = classify(tr)
    if s.kind != "periodic" or tr.monitors.section_x.shape[0] == 0:
        raise ShootingError(
            f"the simulation from x0 at {where} ends on a(n) {s.kind} state, not on a "
            "limit cycle; give a guess (x0 and period) instead"
        )
    assert s.period is not None  # a periodic steady state has its period
    return shoot(
        model,
        drive_value,
        tr.monitors.section_x[-1],
        s.period,
        level=tr.monitors.section_level,
        settings=settings,
        **kwargs,
    )


def hopf_guess(model: Chain, drive_value: float, amplitude: float) -> tuple[npt.NDArray[np.float64], float]:
    """A shooting guess near a small orbit around the slipping equilibrium at drive_value: the equilibrium plus
    ``amplitude`` (in omega_l, rad/s) along the critical eigenvector, at the phase where omega_l crosses its
    equilibrium value upward, and the linear period 2 pi / Im(lambda)."""
    from .equilibria import equilibrium, jacobian

    e = equilibrium(model, drive_value)
    if e.stuck:
        raise ParameterError(f"no slipping equilibrium at {_where(model, drive_value)}")
    eigenvalues, vec = np.linalg.eig(jacobian(model, e.omega))
    j = int(np.argmax(np.where(np.abs(eigenvalues.imag) > 1e-12, eigenvalues.real, -np.inf)))
    v = vec[:, j] / vec[check_model(model).bit_speed_index, j]
    # Re(v e^{i phi}) has omega_l component cos(phi): phi = -pi/2 puts omega_l at its mean, increasing.
    x = e.state + amplitude * np.real(v * np.exp(-0.5j * np.pi * np.sign(eigenvalues[j].imag)))
    return x, 2 * np.pi / abs(eigenvalues[j].imag)


def finite_difference_monodromy(
    model: Chain,
    drive_value: float,
    x0: npt.ArrayLike,
    period: float,
    h: float = 1e-6,
    settings: SolverSettings = SHOOTING_SETTINGS,
) -> npt.NDArray[np.float64]:
    """Central finite differences of the flow map over ``period`` (a check on the saltation monodromy)."""
    x0 = np.asarray(x0, dtype=float)
    n = x0.size
    out = np.empty((n, n))
    for j in range(n):
        dx = np.zeros(n)
        dx[j] = h
        plus = flow_with_monodromy(model, drive_value, x0 + dx, period, settings).x
        minus = flow_with_monodromy(model, drive_value, x0 - dx, period, settings).x
        out[:, j] = (plus - minus) / (2 * h)
    return out

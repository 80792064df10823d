"""Pseudo-arclength continuation of equilibria and periodic orbits, with bifurcation detection.

A :class:`Problem` fixes the model, the free parameter (``u`` or any model parameter, see ``PARAMETERS``) and the
other parameter values; :class:`ContinuationSettings` the step control; the result is a :class:`Branch`
holding its points and the special points found on it (after BifurcationKit.jl's problem / parameters /
result split).

Periodic orbits: unknowns z = (x0, T, lambda); equations phi_T(x0; lambda) - x0 = 0 and the phase condition
omega_l(0) = omega_eq(lambda) (the Poincare section through the slipping equilibrium, crossed in slip). The
monodromy comes from the variational equations with saltation matrices; only the derivative with respect to
lambda is a central finite difference of the flow map (step 1e-6 of the parameter scale; tests check it
against Richardson-extrapolated differences and check that Newton still converges quadratically). Predictor:
the tangent (null vector of the Jacobian, in scaled coordinates); corrector: Newton on the hyperplane
orthogonal to it. The step grows after easy corrections and halves after failures.

Floquet multipliers are the eigenvalues of the Poincare map on the phase section (the monodromy projected
along the vector field, :func:`drillnes.periodic.poincare_matrix`): the trivial multiplier is removed exactly,
not guessed as "the one closest to 1".

The shooting flow map is smooth between changes of the sequence of stick and slip segments and continuous
across them, so continuation passes those changes without help. Where a slip-only orbit grazes omega_l = 0 the
branch has a corner (a discontinuous fold: the parameter turns back and a multiplier jumps through +1). When the
ordinary corrector fails at such a corner, drillnes steps the parameter back with the state free and accepts
the solution with the other stick/slip sequence: the other side of the corner.

Special points (``type``): ``hopf`` (equilibria: a complex pair crosses the imaginary axis), ``fold`` (the
parameter turns back on a smooth part; on the equilibrium branch also a real eigenvalue through 0),
``branch_point`` (equilibria: a real eigenvalue crosses 0 without a turn), ``discontinuous_fold`` (it turns back
where the stick/slip sequence changes), ``grazing`` (the sequence changes, e.g. onset of sticking, without a
turn), ``period_doubling`` (a real multiplier crosses -1), ``neimark_sacker`` (a complex pair crosses the unit
circle), ``branch_end`` (with the branch's ``reason``, one of ``END_REASONS``). Every special point of a
periodic branch is refined to 1e-7 in the parameter (``refined``, ``refine_method``): folds, period doublings
and Neimark-Sacker points by a root search along the branch between the two points that bracket it, grazings
and discontinuous folds where the smallest slip minimum of omega_l of the family with fewer stick phases
reaches 0.

Truncation: a branch stopped by ``max_points`` ends with ``end_reason == "max_points"``;
:meth:`Diagram.stable_cycle_intervals` warns (``TruncatedBranchWarning``) or raises on such a diagram, and
:func:`extend_diagram` computes it again with more points; :func:`extended_diagram` gives, in one pass, what
a diagram extended that way until it is complete (or a last limit is reached) is.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import numpy.typing as npt
from scipy.optimize import brentq

from . import equilibria as eq
from . import progress as _progress
from .errors import ParameterError, TruncatedBranchError
from .integrate import IntegrationError, SolverSettings, check_model, flow_with_monodromy, simulate, vector_field
from .periodic import ShootingError, poincare_multipliers, trivial_multiplier
from .physics import Chain

if TYPE_CHECKING:
    from .integrate import Flow
    from .periodic import PeriodicOrbit

#: Why a branch ended (``Branch.end_reason``) and what that means.
END_REASONS = {
    "range_end": "end of the parameter range",
    "max_points": "stopped at the point limit (max_points): the branch goes on, the diagram is truncated",
    "hopf": "the orbit shrinks onto the equilibrium (Hopf point)",
    "rejoined": "joins a branch computed before",
    "loop": "closed loop: the branch returned to its start",
    "stalled": "stalled: 100 steps without progress",
    "corrector_failed": "corrector failed at the smallest step",
    "equilibrium_ends": "the slipping equilibrium ends (speed -> 0)",
}
#: End reasons after which nothing of the branch is missing from the diagram.
COMPLETE_END_REASONS = ("range_end", "hopf", "rejoined", "loop", "equilibrium_ends")
REFINE_TOL = 1e-7


class TruncatedBranchWarning(UserWarning):
    """A result was computed on a diagram with a branch stopped by ``max_points``."""


@dataclass(frozen=True)
class Problem:
    """Model, free parameter and the drive parameter's value while another parameter is free.

    ``param`` is a parameter path of the chain (``drive.omega_ref``, ``node[1].friction.T_s``,
    ``absorber[0].k_nl``, ...) or its preset's name for it (the rig's ``k_nl``); ``u`` means the drive
    parameter. ``u_c`` is the drive parameter's value while another one is free (None: the chain's own)."""

    model: Chain
    param: str = "u"
    u_c: float | None = None

    def __post_init__(self) -> None:
        model = check_model(self.model)
        param = self.param.replace(" ", "")
        if param == "u" or model.names.paths(param) == (model.drive_path,):
            param = model.drive_path
        object.__setattr__(self, "param", param)
        model.parameter(param)  # a ParameterError names a bad path
        if self.u_c is None:
            object.__setattr__(self, "u_c", model.drive_value)

    @property
    def is_drive(self) -> bool:
        """Whether the free parameter is the drive parameter (the rig's voltage u)."""
        return self.param == self.model.drive_path

    @property
    def bit(self) -> int:
        """State index of the bit's speed (omega_l on the paper's rig): the Poincare section's coordinate."""
        return self.model.bit_speed_index

    @property
    def bit_contact(self) -> int | None:
        """Index of the bit's friction contact (1 on the paper's rig), None if the bit has none."""
        chain = self.model
        return len(chain.contact_nodes) - 1 if chain.nodes[-1].contact is not None else None

    @property
    def slip_modes(self) -> npt.NDArray[np.int64]:
        """Every contact slipping forward."""
        return np.ones(len(self.model.contact_nodes), dtype=np.int64)

    def at(self, lam: float) -> tuple[Chain, float]:
        # u_c: a float once __post_init__ has run
        if self.is_drive:
            return self.model, float(lam)
        return self.model.with_parameter(self.param, float(lam)), cast(float, self.u_c)

    def value(self) -> float:
        """The free parameter's value in ``model`` (or u_c)."""
        if self.is_drive:
            return cast(float, self.u_c)
        return self.model.parameter(self.param)

    def section_level(self, lam: float) -> float:
        model, u = self.at(lam)
        w = eq.slipping_equilibrium_speed(model, u)
        if w is None:
            raise ParameterError(f"no slipping equilibrium at {self.param} = {lam}: no Poincare section")
        return w


def stick_signature(flow: Flow) -> tuple[int, ...]:
    """How often each contact starts to stick along a flow (the discontinuous folds change it)."""
    return tuple(flow.stick_count(c) for c in range(flow.modes.size))


@dataclass(frozen=True)
class ContinuationSettings:
    ds: float = 0.05  # initial step, scaled arclength
    ds_min: float = 1e-5
    ds_max: float = 0.5
    max_points: int = 2000
    newton_tol: float = 1e-9
    newton_max_iter: int = 7
    amplitude_min: float = 2e-3  # rad/s: a periodic branch narrower than this has reached its Hopf point
    param_scale: float | None = None  # weight of the parameter in the arclength (default: 1 V, or |lambda0|)
    solver: SolverSettings = SolverSettings(rtol=1e-10, atol=1e-12)

    def __post_init__(self) -> None:
        for name in ("ds", "ds_min", "ds_max", "newton_tol", "amplitude_min"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ParameterError(f"continuation setting {name} must be finite and > 0, got {v}")
        if self.ds_max < self.ds_min:
            raise ParameterError(f"ds_max = {self.ds_max} is below ds_min = {self.ds_min}")
        if int(self.max_points) != self.max_points or self.max_points < 1:
            raise ParameterError(f"max_points must be a positive integer, got {self.max_points}")
        if int(self.newton_max_iter) < 1:
            raise ParameterError(f"newton_max_iter must be >= 1, got {self.newton_max_iter}")

    def attrs(self) -> dict[str, Any]:
        a = {
            k: getattr(self, k)
            for k in ("ds", "ds_min", "ds_max", "max_points", "newton_tol", "newton_max_iter", "amplitude_min")
        }
        a["param_scale"] = -1.0 if self.param_scale is None else self.param_scale
        a.update({f"solver_{k}": v for k, v in self.solver.attrs().items()})
        return a


@dataclass
class PeriodicPoint:
    param: float
    x0: npt.NDArray[np.float64]
    period: float
    multipliers: npt.NDArray[Any]  # eigenvalues of the monodromy matrix (all n)
    stable: bool  # all Poincare-map multipliers inside the unit circle
    wl_min: float
    wl_max: float
    stick_signature: tuple[int, ...]  # stick onsets per period at each contact (rig: upper, lower disc)
    newton_iterations: int
    tangent_param: float  # d lambda / ds (scaled) at the point
    section_multipliers: npt.NDArray[Any] | None = None  # eigenvalues of the Poincare map (n - 1)
    trivial: float | None = None  # e^T M f / e^T f: the trivial multiplier (1 on an exact orbit)
    tangent: npt.NDArray[np.float64] | None = None  # unit tangent in scaled coordinates (x0, T, lambda / scale)

    @property
    def nontrivial_multipliers(self) -> npt.NDArray[Any]:
        if self.section_multipliers is not None:
            return self.section_multipliers
        return np.delete(self.multipliers, int(np.argmin(np.abs(self.multipliers - 1.0))))

    @property
    def n_unstable(self) -> int:
        """Number of non-trivial multipliers outside the unit circle."""
        return int(np.sum(np.abs(self.nontrivial_multipliers) > 1.0))


@dataclass
class Branch:
    kind: str  # "equilibrium" or "periodic"
    param: str
    points: list[Any] = field(default_factory=list)  # dicts (equilibrium branch) or PeriodicPoint (periodic)
    special: list[dict[str, Any]] = field(default_factory=list)
    end_reason: str = ""  # a key of END_REASONS
    wall_s: float = 0.0
    corrector_iterations: int = 0
    scale: float = 1.0  # parameter scale of the scaled coordinates
    if TYPE_CHECKING:
        # Set by bifurcation_diagram on its periodic branches (read with getattr): not a dataclass field.
        start: dict[str, Any] = field(init=False)

    @property
    def end_detail(self) -> str:
        return END_REASONS.get(self.end_reason, self.end_reason)

    @property
    def truncated(self) -> bool:
        """Stopped by ``max_points``: the branch goes on beyond its last point."""
        return self.end_reason == "max_points"

    @property
    def complete(self) -> bool:
        return self.end_reason in COMPLETE_END_REASONS

    def arrays(self) -> dict[str, npt.NDArray[Any]]:
        if self.kind == "periodic":
            return {
                "param": np.array([p.param for p in self.points]),
                "period": np.array([p.period for p in self.points]),
                "wl_min": np.array([p.wl_min for p in self.points]),
                "wl_max": np.array([p.wl_max for p in self.points]),
                "stable": np.array([p.stable for p in self.points]),
                "stick_lower": np.array([p.stick_signature[-1] for p in self.points]),
                "max_multiplier": np.array([np.max(np.abs(p.nontrivial_multipliers)) for p in self.points]),
            }
        return {
            "param": np.array([p["param"] for p in self.points]),
            "wl": np.array([p["omega"] for p in self.points]),
            "alpha": np.array([p["alpha"] for p in self.points]),
            "stable": np.array([p["stable"] for p in self.points]),
            "max_real": np.array([p["max_real"] for p in self.points]),
        }


def _branch_end(branch: Branch, param: str, where: float, **extra: Any) -> dict[str, Any]:
    return {
        "type": "branch_end",
        param: where,
        "branch": branch.kind,
        "reason": branch.end_reason,
        "detail": branch.end_detail,
        **extra,
    }


# ---------------------------------------------------------------------------------------------- equilibria


def _equilibrium_residual(prob: Problem, w: float, lam: float) -> float:
    model, u = prob.at(lam)
    # A torque balance [N m] for a voltage drive (k_m u is the motor's torque).
    scale = cast(float, model.drive.k_m) if model.drive.kind == "voltage" else 1.0
    return scale * (u - eq.voltage_of_speed(model, w))


def continue_equilibria(
    prob: Problem, lam_range: tuple[float, float], settings: ContinuationSettings = ContinuationSettings()
) -> Branch:
    """Pseudo-arclength continuation of the slipping equilibrium (speed w > 0) in the free parameter over
    ``lam_range``. Where the number of unstable eigenvalues changes, the crossing is located along the branch
    (Brent's method) and classified from the eigenvalue on the imaginary axis: ``hopf`` for a complex pair,
    ``fold`` / ``branch_point`` for a real eigenvalue through 0 (with / without a turn of the parameter). The
    branch ends at the stuck set (w -> 0, u = u_E for the voltage), at the range's ends or at ``max_points``."""
    t0 = time.perf_counter()
    lo, hi = lam_range
    branch = Branch("equilibrium", prob.param)
    lam = lo
    w = _equilibrium_speed(prob, lam) or _fastest_slipping_speed(prob, lam)
    if w is None:
        # Start where the slipping branch begins (the stuck set ends), found along lambda.
        r_lo, r_hi = (_equilibrium_residual(prob, 1e-12, end) for end in (lo, hi))
        if not (np.isfinite(r_lo) and np.isfinite(r_hi)) or r_lo * r_hi > 0:
            where = f"u_c = {prob.u_c:g} V" if not prob.is_drive else "any voltage"
            raise ParameterError(
                f"no slipping equilibrium for {prob.param} in [{lo:g}, {hi:g}] at {where}: the discs stay stuck there"
            )
        lam = brentq(lambda value: _equilibrium_residual(prob, 1e-12, value), lo, hi, xtol=1e-15)
        w = 1e-12
    scale = _param_scale(prob, settings, lam)
    branch.scale = scale
    z = np.array([w, lam / scale])
    tau = _eq_tangent(prob, z, scale, np.array([0.0, 1.0]))
    ds = settings.ds
    ds_max = min(settings.ds_max, (hi - lo) / scale / 200)  # equilibria are cheap: sample the branch finely
    while True:
        if len(branch.points) >= settings.max_points:
            branch.end_reason = "max_points"
            break
        model, _ = prob.at(z[1] * scale)
        eig = eq.deciding_eigenvalues(model, z[0])
        re = float(np.max(eig.real))
        branch.points.append(
            {
                "param": z[1] * scale,
                "omega": z[0],
                "alpha": eq.twist_of_speed(model, z[0]),
                "stable": re < 0,
                "max_real": re,
                "n_unstable": int(np.sum(eig.real > 0)),
                "tangent_param": float(tau[1]),
                "jacobian": eq.jacobian(model, z[0]),
            }
        )
        if len(branch.points) > 1:
            branch.special.extend(_eq_detect(prob, branch.points[-2], branch.points[-1], scale, settings))
        if z[1] * scale >= hi or (len(branch.points) > 1 and z[1] * scale < lo):
            branch.end_reason = "range_end"
            break
        zp = z + ds * tau
        zn, ok, its = _eq_correct(prob, zp, tau, scale, settings)
        branch.corrector_iterations += its
        if not ok or zn[0] <= 0:
            ds *= 0.5
            if ds < settings.ds_min:
                branch.end_reason = "equilibrium_ends" if zn[0] <= 0 else "corrector_failed"
                break
            continue
        tau = _eq_tangent(prob, zn, scale, zn - z)
        z = zn
        ds = min(ds_max, ds * 1.5) if its <= 2 else ds
    last = branch.points[-1]
    branch.special.append(_branch_end(branch, prob.param, float(last["param"]), omega=float(last["omega"])))
    branch.wall_s = time.perf_counter() - t0
    return branch


def _equilibrium_speed(prob: Problem, lam: float) -> float | None:
    model, u = prob.at(lam)
    return eq.slipping_equilibrium_speed(model, u)


def _fastest_slipping_speed(prob: Problem, lam: float) -> float | None:
    """The fastest slipping equilibrium at ``lam`` (one may coexist with the stuck set), or None."""
    model, u = prob.at(lam)
    speeds = eq.slipping_equilibrium_speeds(model, u)
    return speeds[-1] if speeds else None


def _eq_derivatives(prob: Problem, z: npt.NDArray[np.float64], scale: float) -> tuple[float, float]:
    h = 1e-7
    fw = (_equilibrium_residual(prob, z[0] + h, z[1] * scale) - _equilibrium_residual(prob, z[0] - h, z[1] * scale)) / (
        2 * h
    )
    fl = (
        _equilibrium_residual(prob, z[0], (z[1] + h) * scale) - _equilibrium_residual(prob, z[0], (z[1] - h) * scale)
    ) / (2 * h)
    return fw, fl


def _eq_tangent(
    prob: Problem, z: npt.NDArray[np.float64], scale: float, orient: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    fw, fl = _eq_derivatives(prob, z, scale)
    t = np.array([-fl, fw])
    t /= np.linalg.norm(t)
    return t if np.dot(t, orient) >= 0 else -t


def _eq_correct(
    prob: Problem,
    zp: npt.NDArray[np.float64],
    tau: npt.NDArray[np.float64],
    scale: float,
    settings: ContinuationSettings,
) -> tuple[npt.NDArray[np.float64], bool, int]:
    z = zp.copy()
    for it in range(1, settings.newton_max_iter + 1):
        f = _equilibrium_residual(prob, z[0], z[1] * scale)
        fw, fl = _eq_derivatives(prob, z, scale)
        a = np.array([[fw, fl], tau])
        step = np.linalg.solve(a, -np.array([f, np.dot(tau, z - zp)]))
        z = z + step
        if np.linalg.norm(step) < settings.newton_tol:
            return z, True, it
    return z, False, settings.newton_max_iter


class _EqChord:
    """Points of the equilibrium branch between branch points a and b: ``chord(t)`` is Newton's solution on
    the hyperplane orthogonal to the chord a -> b through a + t (b - a), t in [0, 1]; ``converged(t)`` says
    whether the corrector converged there."""

    def __init__(
        self, prob: Problem, a: dict[str, Any], b: dict[str, Any], scale: float, settings: ContinuationSettings
    ) -> None:
        self.prob, self.scale, self.settings = prob, scale, settings
        self.za = np.array([a["omega"], a["param"] / scale])
        self.zb = np.array([b["omega"], b["param"] / scale])
        d = self.zb - self.za
        self.length = np.linalg.norm(d)
        self.direction = d / self.length
        self._unconverged: set[float] = set()

    def __call__(self, t: float) -> npt.NDArray[np.float64]:
        if t <= 0.0:
            return self.za
        if t >= 1.0:
            return self.zb
        z, ok, _ = _eq_correct(
            self.prob, self.za + t * self.length * self.direction, self.direction, self.scale, self.settings
        )
        if not ok:
            self._unconverged.add(t)
        return z

    def converged(self, t: float) -> bool:
        return t not in self._unconverged


def _eq_detect(
    prob: Problem, a: dict[str, Any], b: dict[str, Any], scale: float, settings: ContinuationSettings
) -> list[dict[str, Any]]:
    """Special points of the equilibrium branch between consecutive points a and b: eigenvalue crossings of
    the imaginary axis (located by Brent's method along the branch, classified by
    :func:`drillnes.equilibria.classify_crossing`) and turns of the parameter."""
    out: list[dict[str, Any]] = []
    turned = np.sign(a["tangent_param"]) != np.sign(b["tangent_param"]) and a["tangent_param"] != 0
    at = _EqChord(prob, a, b, scale, settings)
    if a["n_unstable"] != b["n_unstable"]:

        def point(t: float) -> tuple[Chain, float]:
            z = at(t)
            return prob.at(z[1] * scale)[0], z[0]

        c = eq.locate_crossing(point, 0.0, 1.0, a["n_unstable"], b["n_unstable"])
        z = at(c["s"])
        kind = c["kind"]
        sp = {
            "type": "hopf" if kind == "hopf" else ("fold" if turned else "branch_point"),
            prob.param: float(z[1] * scale),
            "omega": float(z[0]),
            "eigenvalue": c["eigenvalue"],
            "frequency_hz": c["frequency_hz"],
            "branch": "equilibrium",
            "n_unstable": [a["n_unstable"], b["n_unstable"]],
            "direction": c["direction"],
        }
        if not c["located"] or not at.converged(c["s"]):
            sp["refined"] = False  # the end values did not bracket it, or the corrector did not converge there
        out.append(sp)
        if kind != "hopf" and turned:
            return out
    if turned:
        # A turn without a crossing counted above (e.g. on an already unstable part): locate d lambda/ds = 0.
        chord = np.array([b["omega"] - a["omega"], (b["param"] - a["param"]) / scale])

        def gt(t: float) -> float:
            return float(_eq_tangent(prob, at(t), scale, chord)[1])

        ga, gb = gt(0.0), gt(1.0)
        located = ga * gb < 0
        t = brentq(gt, 0.0, 1.0, xtol=1e-15, rtol=1e-15) if located else 0.5
        z = at(t)
        model, _ = prob.at(z[1] * scale)
        kind, ev = eq.classify_crossing(eq.deciding_eigenvalues(model, z[0]))
        fold = {
            "type": "fold",
            prob.param: float(z[1] * scale),
            "omega": float(z[0]),
            "branch": "equilibrium",
            "eigenvalue": [ev.real, ev.imag],
            "frequency_hz": float(abs(ev.imag) / (2 * np.pi)),
        }
        if not located or not at.converged(t):
            fold["refined"] = False
        out.append(fold)
    return out


# ------------------------------------------------------------------------------------------ periodic orbits


def _param_scale(prob: Problem, settings: ContinuationSettings, lam: float) -> float:
    if settings.param_scale is not None:
        return settings.param_scale
    return 1.0 if prob.is_drive else max(abs(lam), 1e-12)


class _PeriodicSystem:
    """Residual and Jacobian of the shooting system in scaled coordinates zs = z / sc."""

    def __init__(self, prob: Problem, settings: ContinuationSettings, scale: float) -> None:
        self.prob = prob
        self.settings = settings
        self.n = prob.model.n_states
        self.sc = np.ones(self.n + 2)
        self.sc[-1] = scale
        self.history: list[float] = []  # residual norms of the last correction

    def param_derivative(
        self, x0: npt.NDArray[np.float64], period: float, lam: float, h: float | None = None
    ) -> npt.NDArray[np.float64]:
        """d(phi_T(x0; lambda) - x0) / d lambda by central differences with step ``h`` (default 1e-6 of the
        parameter scale)."""
        h = 1e-6 * self.sc[-1] if h is None else h
        solver = self.settings.solver
        mp, up = self.prob.at(lam + h)
        mm, um = self.prob.at(lam - h)
        xp = flow_with_monodromy(mp, up, x0, period, solver, variational=False).x
        xm = flow_with_monodromy(mm, um, x0, period, solver, variational=False).x
        return (xp - xm) / (2 * h)

    def evaluate(self, zs: npt.NDArray[np.float64]) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], Flow]:
        n = self.n
        z = zs * self.sc
        x0, period, lam = z[:n], z[n], z[n + 1]
        model, u = self.prob.at(lam)
        solver = self.settings.solver
        flow = flow_with_monodromy(model, u, x0, period, solver)
        assert flow.monodromy is not None  # variational flow: the monodromy is computed
        level = self.prob.section_level(lam)
        r = np.concatenate([flow.x - x0, [x0[self.prob.bit] - level]])
        jac = np.zeros((n + 1, n + 2))
        jac[:n, :n] = flow.monodromy - np.eye(n)
        jac[:n, n] = vector_field(model, u, flow.x, flow.modes)
        h = 1e-6 * self.sc[-1]
        jac[:n, n + 1] = self.param_derivative(x0, period, lam, h)
        jac[n, self.prob.bit] = 1.0
        jac[n, n + 1] = -(self.prob.section_level(lam + h) - self.prob.section_level(lam - h)) / (2 * h)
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
        model, u = self.prob.at(z[n + 1])
        f = vector_field(model, u, flow.x, flow.modes)
        assert flow.monodromy is not None  # a flow from evaluate (variational)
        mult = np.linalg.eigvals(flow.monodromy)
        try:
            sec = poincare_multipliers(flow.monodromy, f, self.prob.bit)
            triv = trivial_multiplier(flow.monodromy, f, self.prob.bit)
        except ShootingError:  # the flow is tangent to the section (not at a converged orbit on it)
            sec, triv = np.delete(mult, int(np.argmin(np.abs(mult - 1.0)))), None
        return PeriodicPoint(
            float(z[n + 1]),
            z[:n].copy(),
            float(z[n]),
            mult,
            bool(np.all(np.abs(sec) < 1)),
            flow.omega_l_min,
            flow.omega_l_max,
            stick_signature(flow),
            its,
            float(tau[-1]),
            sec,
            triv,
            np.array(tau, dtype=float),
        )

    def scaled(self, pt: PeriodicPoint) -> npt.NDArray[np.float64]:
        return np.concatenate([pt.x0, [pt.period, pt.param]]) / self.sc


def continue_periodic(
    prob: Problem,
    x0: npt.ArrayLike,
    period: float,
    lam0: float,
    lam_range: tuple[float, float],
    direction: float = 1.0,
    settings: ContinuationSettings = ContinuationSettings(),
    known: tuple[Branch, ...] = (),
) -> Branch:
    """Continue a periodic orbit (x0 on the section, period, at parameter lam0) in the direction of
    increasing (``direction`` > 0) or decreasing parameter, until it leaves ``lam_range``, shrinks onto an
    equilibrium (a Hopf point), joins one of the ``known`` branches (checked from the fourth point on), closes
    a loop, stalls, the corrector fails at the smallest step, or ``settings.max_points`` points are reached;
    ``end_reason`` says which (a key of ``END_REASONS``)."""
    t0 = time.perf_counter()
    scale = _param_scale(prob, settings, lam0)
    sys_ = _PeriodicSystem(prob, settings, scale)
    n = sys_.n
    branch = Branch("periodic", prob.param, scale=scale)
    zs = np.concatenate([np.asarray(x0, float), [period, lam0]]) / sys_.sc
    zs, jac_s, flow, ok, its = sys_.correct(zs, np.eye(n + 2)[n + 1])  # fix lambda for the first point
    if not ok:
        raise ParameterError(f"no periodic orbit near the starting guess at {prob.param} = {lam0}")
    assert jac_s is not None and flow is not None  # set when the corrector converged
    orient = np.zeros(n + 2)
    orient[-1] = np.sign(direction) or 1.0
    tau = sys_.tangent(jac_s, orient)
    branch.points.append(sys_.point(zs, flow, its, tau))
    ds = settings.ds
    lo, hi = lam_range
    while True:
        if len(branch.points) >= settings.max_points:
            branch.end_reason = "max_points"
            break
        znew, jac_new, flow, ok, its = sys_.correct(zs + ds * tau, tau)
        branch.corrector_iterations += its
        tau_new = None
        if ok:
            assert jac_new is not None  # set when the corrector converged
            tau_new = sys_.tangent(jac_new, tau)
        elif ds <= 4 * settings.ds_min:
            znew, jac_new, flow, ok, its2 = _jump_corner(sys_, zs, tau, branch.points[-1])
            branch.corrector_iterations += its2
            if ok:
                assert jac_new is not None  # set when the corner was crossed
                tau_new = sys_.tangent(jac_new, znew - zs)
        # ok: flow and tau_new are set (above)
        pt = sys_.point(znew, cast("Flow", flow), its, cast("npt.NDArray[np.float64]", tau_new)) if ok else None
        if ok and not _acceptable(prob, branch.points[-1], cast(PeriodicPoint, pt), settings):
            ok = False
        if not ok:
            ds *= 0.5
            if ds < settings.ds_min:
                branch.end_reason = "corrector_failed"
                break
            continue
        assert pt is not None and tau_new is not None  # ok: both were computed
        _detect(branch, branch.points[-1], pt, prob.param, len(branch.points))
        branch.points.append(pt)
        zs, tau = znew, tau_new
        if pt.wl_max - pt.wl_min < settings.amplitude_min:
            branch.end_reason = "hopf"
            break
        if not lo <= pt.param <= hi:
            branch.end_reason = "range_end"
            break
        if len(branch.points) > 3 and any(_same_orbit(k, pt) for k in known):
            branch.end_reason = "rejoined"
            break
        if len(branch.points) > 20 and _same_orbit(Branch("periodic", prob.param, branch.points[:6]), pt):
            branch.end_reason = "loop"
            break
        if len(branch.points) > 100:
            old = branch.points[-100]
            if (
                abs(pt.param - old.param) < 1e-4 * (hi - lo)
                and abs(pt.wl_max - old.wl_max) < 1e-3
                and abs(pt.period - old.period) < 1e-3 * pt.period
            ):
                branch.end_reason = "stalled"
                break
        ds = min(settings.ds_max, ds * (1.5 if its <= 3 else 1.1 if its <= 5 else 0.7))
    last = branch.points[-1]
    branch.special.append(
        _branch_end(branch, prob.param, last.param, wl_max=last.wl_max, point_index=len(branch.points) - 1)
    )
    branch.wall_s = time.perf_counter() - t0
    return branch


def _jump_corner(
    sys_: _PeriodicSystem, zs: npt.NDArray[np.float64], tau: npt.NDArray[np.float64], last: PeriodicPoint
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64] | None, Flow | None, bool, int]:
    """Cross a corner of the branch (a discontinuous fold, where a slip-only orbit grazes and meets a
    stick-slip one and the parameter turns back): the other side lies behind the corrector's hyperplane, so
    step the parameter back by increasing amounts with the state free (natural-parameter Newton from the last
    point) and accept the first solution whose stick/slip sequence differs."""
    n = sys_.n
    e_lam = np.zeros(n + 2)
    e_lam[-1] = 1.0
    back = -np.sign(tau[-1]) or -1.0
    its_total = 0
    for delta in (1e-5, 1e-4, 1e-3, 1e-2):
        z, jac, flow, ok, its = sys_.correct(zs + back * delta * e_lam, e_lam)
        its_total += its
        if ok and stick_signature(cast("Flow", flow)) != last.stick_signature:  # ok: flow is set
            return z, jac, flow, True, its_total
    return zs, None, None, False, its_total


def _acceptable(prob: Problem, prev: PeriodicPoint, pt: PeriodicPoint, settings: ContinuationSettings) -> bool:
    """Refuse corrections that left the branch: onto the downward crossing of the section (a step through
    zero amplitude at a Hopf point), or onto the equilibrium itself (which solves the shooting equations too);
    the step is then halved, so the branch approaches such places gradually."""
    model, u = prob.at(pt.param)
    if vector_field(model, u, pt.x0, prob.slip_modes)[prob.bit] <= 0:
        return False
    amp, amp_prev = pt.wl_max - pt.wl_min, prev.wl_max - prev.wl_min
    return amp >= 0.5 * amp_prev or amp_prev < 10 * settings.amplitude_min


def _detect(branch: Branch, a: PeriodicPoint, b: PeriodicPoint, param: str, index: int) -> None:
    """Special points between consecutive points a and b (= ``branch.points[index]``) of a periodic branch."""
    turned = np.sign(a.tangent_param) != np.sign(b.tangent_param) and a.tangent_param != 0
    changed = a.stick_signature != b.stick_signature
    where = {
        param: b.param,
        "wl_max": b.wl_max,
        "wl_min": b.wl_min,
        "period": b.period,
        "point_index": index,
        "stability_change": bool(a.stable != b.stable),
    }
    if turned and changed:
        branch.special.append(
            {"type": "discontinuous_fold", **where, "from": a.stick_signature, "to": b.stick_signature}
        )
        return
    if changed:
        branch.special.append({"type": "grazing", **where, "from": a.stick_signature, "to": b.stick_signature})
    if turned:
        branch.special.append({"type": "fold", **where, "test": "turn"})
        return
    out_a, out_b = a.n_unstable, b.n_unstable
    if out_a != out_b and not changed:
        k = min(out_a, out_b)  # the (k+1)-th largest multiplier modulus crosses 1
        mb = b.nontrivial_multipliers
        crossing = mb[np.argsort(-np.abs(mb))[k]]
        if abs(crossing.imag) > 1e-8:
            kind = "neimark_sacker"
        elif crossing.real < 0:
            kind = "period_doubling"
        else:
            kind = "fold"
        branch.special.append({"type": kind, **where, "test": "multiplier", "k": int(k)})


# ----------------------------------------------------------------------------------- refinement of specials


def _refine_on_segment(
    sys_: _PeriodicSystem,
    a: PeriodicPoint,
    b: PeriodicPoint,
    test: Callable[[PeriodicPoint], float],
    tol: float = REFINE_TOL,
    max_evals: int = 60,
) -> tuple[float, PeriodicPoint] | None:
    """Root of ``test(point)`` on the branch between consecutive points a and b (the test has opposite signs
    there): points between them come from Newton on the hyperplane orthogonal to the chord a -> b, the root
    from the Illinois method on the chord fraction. Stops when the parameter is known to ``tol`` (relative
    to max(1, |lambda|)): the bracket's parameter values agree, and the parameter cannot vary more inside it
    (|d lambda/ds| times the bracket's arclength). Returns (lambda, point nearest the root) or None."""
    za, zb = sys_.scaled(a), sys_.scaled(b)
    d = zb - za
    length = float(np.linalg.norm(d))
    if length == 0.0:
        return a.param, a
    d = d / length
    scale = sys_.sc[-1]

    def at(t: float) -> PeriodicPoint | None:
        z, jac, flow, ok, its = sys_.correct(za + t * length * d, d)
        if not ok:
            return None
        assert jac is not None and flow is not None  # set when the corrector converged
        pt = sys_.point(z, flow, its, sys_.tangent(jac, d))
        return pt if pt.stick_signature == a.stick_signature else None

    x0, p0, f0 = 0.0, a, float(test(a))
    x1, p1, f1 = 1.0, b, float(test(b))
    if not f0 * f1 < 0:
        return None
    side = 0
    for _ in range(max_evals):
        spread = abs(p1.param - p0.param)
        slope = scale * max(abs(p0.tangent_param), abs(p1.tangent_param))
        if max(spread, slope * (x1 - x0) * length) < tol * max(1.0, abs(p0.param)):
            break
        t = (x0 * f1 - x1 * f0) / (f1 - f0)
        w = x1 - x0
        if not x0 + 0.01 * w < t < x1 - 0.01 * w:
            t = 0.5 * (x0 + x1)
        pt = at(t)
        if pt is None:  # try the middle once, then give up
            t = 0.5 * (x0 + x1)
            pt = at(t)
            if pt is None:
                return None
            side = 0
        f = float(test(pt))
        if f == 0.0:
            return pt.param, pt
        if f * f1 > 0:
            x1, p1, f1 = t, pt, f
            if side == -1:
                f0 *= 0.5
            side = -1
        else:
            x0, p0, f0 = t, pt, f
            if side == 1:
                f1 *= 0.5
            side = 1
    else:
        return None
    best = p0 if abs(test(p0)) <= abs(test(p1)) else p1
    return best.param, best


def _multiplier_test(k: int) -> Callable[[PeriodicPoint], float]:
    """The (k+1)-th largest modulus of the Poincare multipliers, less 1 (continuous along a branch)."""

    def g(p: PeriodicPoint) -> float:
        return float(np.sort(np.abs(p.nontrivial_multipliers))[::-1][k] - 1.0)

    return g


def _refine_bifurcation(
    prob: Problem, branch: Branch, sp: dict[str, Any], settings: ContinuationSettings, tol: float = REFINE_TOL
) -> None:
    """Refine a fold (d lambda/ds = 0), period doubling or Neimark-Sacker point (a multiplier modulus through 1)
    between the two branch points that bracket it; the crossing multiplier at the refined point is recorded."""
    i = sp["point_index"]
    a, b = branch.points[i - 1], branch.points[i]
    sys_ = _PeriodicSystem(prob, settings, branch.scale)
    k = sp.get("k", min(a.n_unstable, b.n_unstable))
    test = (lambda p: p.tangent_param) if sp.get("test") == "turn" else _multiplier_test(k)
    sp["between_points"] = [a.param, b.param]
    try:
        res = _refine_on_segment(sys_, a, b, test, tol)
    except (ParameterError, IntegrationError):
        res = None
    if res is None:
        sp["refined"] = False
        return
    lam, pt = res
    mult = pt.nontrivial_multipliers
    crossing = mult[np.argmin(np.abs(np.abs(mult) - 1.0))]
    if sp.get("test") == "multiplier":  # the type from the crossing multiplier itself, not from a neighbour
        sp["type"] = (
            "neimark_sacker" if abs(crossing.imag) > 1e-6 else "period_doubling" if crossing.real < 0 else "fold"
        )
    sp.update(
        {
            prob.param: float(lam),
            "wl_max": pt.wl_max,
            "wl_min": pt.wl_min,
            "period": pt.period,
            "multiplier": [float(crossing.real), float(crossing.imag)],
            "refined": True,
            "refine_tol": tol,
            "refine_method": "root along the branch (Illinois)",
        }
    )
    _mark_stability(sp, a, b)


def _mark_stability(sp: dict[str, Any], a: PeriodicPoint, b: PeriodicPoint) -> None:
    sp["stable_boundary"] = bool(a.stable != b.stable)
    if sp["stable_boundary"]:
        sp["stable_side"] = (a if a.stable else b).param


def _slip_minimum(prob: Problem, pt: PeriodicPoint, solver: SolverSettings) -> float | None:
    """Smallest local minimum of omega_l > 0 over the orbit, outside stick onsets of the lower disc (the
    minimum that reaches 0 where the orbit grazes); None when the orbit has none."""
    bc = prob.bit_contact
    if bc is None or pt.stick_signature[bc] == 0:
        return pt.wl_min if pt.wl_min > 0 else None
    model, u = prob.at(pt.param)
    tr = simulate(model, u, pt.period, x0=pt.x0, t_eval=np.array([0.0]), settings=solver, quadratures=False)
    ev = tr.events
    stick_t = ev.t[(ev.contact == bc) & (ev.new_mode == 0)]
    mins_t, mins = tr.monitors.min_t, tr.monitors.min_x[:, prob.bit]
    keep = [m for t, m in zip(mins_t, mins) if m > 0 and not np.any(np.abs(stick_t - t) < 1e-6 * pt.period)]
    return float(min(keep)) if keep else None


def refine_grazing(
    prob: Problem,
    point: PeriodicPoint,
    orient: npt.ArrayLike,
    settings: ContinuationSettings = ContinuationSettings(),
    tol: float = REFINE_TOL,
    scale: float | None = None,
    previous: PeriodicPoint | None = None,
) -> tuple[float, PeriodicPoint] | None:
    """The parameter where the family through ``point`` grazes omega_l = 0: where its smallest slip minimum of
    omega_l (:func:`_slip_minimum`), smooth along the family, reaches 0. Pseudo-arclength steps from ``point``
    along its tangent oriented with ``orient`` (a vector in scaled coordinates); each new orbit goes 90 % of the
    way to the secant root of the minimum in arclength (from the last two orbits; ``previous``, a branch point
    behind ``point``, gives the first secant), so orbits with the original stick/slip sequence approach the
    grazing geometrically. Stops when the parameter at the secant root lies within ``tol`` (relative to
    max(1, |lambda|)) of an orbit computed with that sequence. Returns (parameter, last orbit) or None when the
    family has no slip minimum or the search fails."""
    scale = _param_scale(prob, settings, point.param) if scale is None else scale
    sys_ = _PeriodicSystem(prob, settings, scale)
    g1 = _slip_minimum(prob, point, settings.solver)
    if g1 is None or point.tangent is None:
        return None
    orient = np.asarray(orient, dtype=float)
    tau = point.tangent if np.dot(point.tangent, orient) >= 0 else -point.tangent
    hist = [(sys_.scaled(point), g1, point)]
    if previous is not None and previous.stick_signature == point.stick_signature:
        g0 = _slip_minimum(prob, previous, settings.solver)
        if g0 is not None:
            hist.insert(0, (sys_.scaled(previous), g0, previous))
    step = 0.1 * settings.ds
    frac = 0.9
    for _ in range(80):
        z1, g1, p1 = hist[-1]
        s_root = np.nan
        if len(hist) >= 2:
            z0, g0, _ = hist[-2]
            s0 = float(np.dot(tau, z0 - z1))
            if g1 != g0 and s0 != 0:
                s_root = -g1 * (0.0 - s0) / (g1 - g0)
        if np.isfinite(s_root) and s_root > 0:
            lam_root = p1.param + scale * tau[-1] * s_root
            if abs(lam_root - p1.param) < tol * max(1.0, abs(p1.param)) and s_root < 1e-2:
                return float(lam_root), p1
            target = frac * s_root
        else:
            target = frac * step
        try:
            z, jac, flow, ok, its = sys_.correct(z1 + target * tau, tau)
        except (ParameterError, IntegrationError):
            ok = False
        pt = None
        if ok and stick_signature(cast("Flow", flow)) == point.stick_signature:  # ok: flow is set
            assert jac is not None and flow is not None  # set when the corrector converged
            pt = sys_.point(z, flow, its, sys_.tangent(jac, tau))
            g = _slip_minimum(prob, pt, settings.solver)
            if g is None or not 0 < g < g1:
                pt = None
        if pt is None:
            frac *= 0.5
            if frac < 1e-6:
                return None
            continue
        assert g is not None and pt.tangent is not None  # checked above; point() sets the tangent
        hist.append((z, g, pt))
        tau = pt.tangent
        frac = 0.9
        step *= 2.0
    return None


def refine_boundary(
    prob: Problem,
    point: PeriodicPoint,
    towards: float,
    settings: ContinuationSettings = ContinuationSettings(),
    tol: float = REFINE_TOL,
) -> tuple[float, PeriodicPoint]:
    """The parameter value where the orbit family through ``point`` stops existing with its stick/slip sequence
    (a grazing or a discontinuous fold), searched in the direction ``towards`` (+1/-1): natural-parameter
    shooting from the last good orbit, with the step doubled until the sequence changes or the orbit is
    lost, then bisected to ``tol``. Returns (parameter, last orbit with the original sequence). The bisection
    finds where Newton from the last good orbit stops converging, which near a corner can lie short of the
    true end (by a few 1e-6 at E): :func:`refine_grazing` is used first where it applies."""
    scale = _param_scale(prob, settings, point.param)
    sys_ = _PeriodicSystem(prob, settings, scale)
    n = sys_.n
    e_lam = np.zeros(n + 2)
    e_lam[-1] = 1.0
    good_z = np.concatenate([point.x0, [point.period, point.param / scale]])
    good, good_pt = point.param, point

    def attempt(lam: float) -> tuple[npt.NDArray[np.float64], PeriodicPoint] | None:
        z0 = good_z.copy()
        z0[-1] = lam / scale
        z, _, flow, ok, its = sys_.correct(z0, e_lam)
        if not ok or stick_signature(cast("Flow", flow)) != point.stick_signature:  # ok: flow is set
            return None
        assert flow is not None  # set when the corrector converged
        return z, sys_.point(z, flow, its, e_lam)

    step = 1e-3 * (1.0 if prob.is_drive else scale)
    bad = None
    for _ in range(40):
        trial = attempt(good + towards * step)
        if trial is None:
            bad = good + towards * step
            break
        good_z, good_pt = trial
        good = good_pt.param
        step *= 2.0
    if bad is None:
        return good, good_pt
    while abs(bad - good) > tol * max(1.0, abs(good)):
        mid = 0.5 * (good + bad)
        trial = attempt(mid)
        if trial is None:
            bad = mid
        else:
            good_z, good_pt = trial
            good = mid
    return good, good_pt


def _refine_special(prob: Problem, branch: Branch, sp: dict[str, Any], settings: ContinuationSettings) -> None:
    """Refine a grazing or discontinuous fold: where the family with fewer stick phases grazes
    (:func:`refine_grazing`), or, where that does not apply, by bisection from the sticking side
    (:func:`refine_boundary`). Marks it as the end of a stable segment when one side is stable."""
    pts = branch.points
    i = sp["point_index"]
    a, b = pts[i - 1], pts[i]
    sp["between_points"] = [a.param, b.param]
    fewer, more = (a, b) if sum(a.stick_signature) < sum(b.stick_signature) else (b, a)
    dfold = sp["type"] == "discontinuous_fold"

    def towards_end(p: PeriodicPoint, default: float) -> float:
        if dfold:  # both points lie on the same side of the corner: go on along the branch (a), or back (b)
            return np.sign(p.tangent_param if p is a else -p.tangent_param) or default
        return default

    res, method = None, None
    if fewer.stick_signature[0] == more.stick_signature[0] and fewer.tangent is not None:
        # Towards the grazing along the branch: on to the other point (grazing), or at a corner on along the
        # branch from a and back along it from b.
        if dfold:
            orient = fewer.tangent if fewer is a else -fewer.tangent
        else:
            orient = np.concatenate([more.x0, [more.period, more.param / branch.scale]]) - np.concatenate(
                [fewer.x0, [fewer.period, fewer.param / branch.scale]]
            )
        j = i - 2 if fewer is a else i + 1
        previous = pts[j] if 0 <= j < len(pts) else None
        try:
            res = refine_grazing(prob, fewer, orient, settings, scale=branch.scale, previous=previous)
        except (ParameterError, IntegrationError):
            res = None
        method = "slip minimum of the family with fewer stick phases -> 0 (secant)"
    if res is None:
        towards = towards_end(more, np.sign(fewer.param - more.param) or np.sign(more.tangent_param) or 1.0)
        try:
            res = refine_boundary(prob, more, towards, settings)
        except (ParameterError, IntegrationError):
            sp["refined"] = False
            return
        method = "bisection from the sticking side"
    lam, edge = res
    sp.update(
        {
            prob.param: float(lam),
            "wl_max": edge.wl_max,
            "period": edge.period,
            "refined": True,
            "refine_tol": REFINE_TOL,
            "refine_method": method,
        }
    )
    _mark_stability(sp, a, b)


# -------------------------------------------------------------------------------------------------- diagram


@dataclass
class Diagram:
    """A bifurcation diagram: the equilibrium branch, the periodic branches and their special points."""

    problem: Problem
    lam_range: tuple[float, float]
    equilibria: Branch
    periodic: list[Branch]
    points: list[dict[str, Any]]
    settings: ContinuationSettings
    wall_s: float = 0.0
    seeds: tuple[float, ...] = ()

    @property
    def branches(self) -> list[Branch]:
        return [self.equilibria] + list(self.periodic)

    @property
    def truncated(self) -> bool:
        """Whether a branch was stopped by ``max_points`` (the diagram misses what lies beyond it)."""
        return any(getattr(b, "end_reason", "") == "max_points" for b in self.branches)

    def truncated_branches(self) -> list[dict[str, Any]]:
        """The branches stopped by ``max_points``: kind, index among the periodic branches, last parameter."""
        out: list[dict[str, Any]] = []
        if self.equilibria.truncated:
            out.append({"branch": "equilibrium", self.problem.param: float(self.equilibria.points[-1]["param"])})
        for i, b in enumerate(self.periodic):
            if b.truncated:
                out.append(
                    {
                        "branch": "periodic",
                        "index": i,
                        self.problem.param: float(b.points[-1].param),
                        "points": len(b.points),
                    }
                )
        return out

    def check_complete(self, on_truncation: str = "warn", what: str = "the result") -> bool:
        """Warn (``"warn"``), raise :class:`TruncatedBranchError` (``"raise"``) or do nothing (``"ignore"``)
        when the diagram is truncated; returns whether it is complete."""
        if on_truncation not in ("warn", "raise", "ignore"):
            raise ParameterError(f"on_truncation must be warn, raise or ignore, got {on_truncation!r}")
        if not self.truncated:
            return True
        cut = self.truncated_branches()
        msg = (
            f"{what} is computed on a truncated diagram: {len(cut)} branch(es) stopped at max_points = "
            f"{self.settings.max_points} ({cut}); continue further (extend_diagram) or raise max_points"
        )
        if on_truncation == "raise":
            raise TruncatedBranchError(msg)
        if on_truncation == "warn":
            warnings.warn(msg, TruncatedBranchWarning, stacklevel=3)
        return False

    def stable_cycle_intervals(self, on_truncation: str = "warn") -> list[tuple[float, float]]:
        """Parameter intervals with at least one stable periodic orbit: the union over all branches of the
        spans between consecutive stable points, and between a stable point and the refined stability
        boundary (fold, period doubling, Neimark-Sacker, grazing or discontinuous fold) next to it; a stable
        branch that ends at a Hopf point extends to it. A stable stretch of one point is kept (at least as
        that point). On a truncated diagram: see :meth:`check_complete`."""
        self.check_complete(on_truncation, "stable_cycle_intervals")
        param = self.problem.param
        hopf = [p[param] for p in self.points if p["type"] == "hopf"]
        supercritical = {
            p[param]: p["criticality"] == "supercritical"
            for p in self.points
            if p["type"] == "hopf" and p.get("criticality") in ("subcritical", "supercritical")
        }
        segs: list[tuple[float, ...]] = []
        for b in self.periodic:
            bounds: dict[int, list[float]] = {}
            for sp in b.special:
                if sp.get("refined") and sp.get("stable_boundary") and "point_index" in sp:
                    bounds.setdefault(sp["point_index"], []).append(sp[param])
            pts = b.points
            for p in pts:
                if p.stable:
                    segs.append((p.param, p.param))
            for i in range(1, len(pts)):
                a, c = pts[i - 1], pts[i]
                if a.stable and c.stable:
                    segs.append(tuple(sorted((a.param, c.param))))
                elif a.stable != c.stable and i in bounds:
                    st = a if a.stable else c
                    for lam in bounds[i]:
                        segs.append(tuple(sorted((st.param, lam))))
            # A stable branch that ends at, or starts from, a Hopf point reaches it (branch switching starts
            # 1e-2 away from the Hopf point, and a branch ends short of it).
            start = getattr(b, "start", None) or {}
            ends = [pts[-1]] if pts and b.end_reason == "hopf" else []
            if pts and start.get("kind") == "hopf" and supercritical.get(start.get(param)) is not False:
                ends.append(pts[0])
            for p in ends:
                if p.stable and hopf:
                    lam_h = min(hopf, key=lambda h: abs(h - p.param))
                    if abs(lam_h - p.param) < 1.5e-2 * max(1.0, abs(lam_h)):
                        segs.append(tuple(sorted((p.param, lam_h))))
        segs.sort()
        out: list[tuple[float, float]] = []
        for lo, hi in segs:
            if out and lo <= out[-1][1]:
                out[-1] = (out[-1][0], max(out[-1][1], hi))
            else:
                out.append((lo, hi))
        return out


def _same_orbit(branch: Branch, pt: PeriodicPoint) -> bool:
    """Whether ``pt`` lies on ``branch``: between two consecutive branch points with its stick/slip sequence
    and parameter, with period and max omega_l within 1 % of the interpolated values."""
    for a, b in zip(branch.points[:-1], branch.points[1:]):
        if a.stick_signature != pt.stick_signature or b.stick_signature != pt.stick_signature:
            continue
        lo, hi = sorted((a.param, b.param))
        if not lo - 1e-9 <= pt.param <= hi + 1e-9:
            continue
        w = 0.0 if hi == lo else (pt.param - a.param) / (b.param - a.param)
        period = a.period + w * (b.period - a.period)
        wl_max = a.wl_max + w * (b.wl_max - a.wl_max)
        if abs(period - pt.period) < 0.01 * pt.period and abs(wl_max - pt.wl_max) < 0.01 * pt.wl_max:
            return True
    return False


def bifurcation_diagram(
    prob: Problem,
    lam_range: tuple[float, float],
    settings: ContinuationSettings = ContinuationSettings(),
    seeds: tuple[float, ...] = (),
) -> Diagram:
    """Equilibria, periodic branches switched onto at every Hopf point (and grown from simulation seeds at the
    parameter values ``seeds``, each within ``lam_range``), continued in both directions until they end; special
    points refined. Each branch is said (:func:`drillnes.progress.message`), and so is a seed where no periodic
    orbit is found."""
    from .periodic import find_periodic_orbit

    outside = [lam for lam in seeds if not lam_range[0] <= lam <= lam_range[1]]
    if outside:
        raise ParameterError(
            f"seeds {', '.join(f'{v:g}' for v in outside)} lie outside the range "
            f"[{lam_range[0]:g}, {lam_range[1]:g}] of the diagram"
        )
    t0 = time.perf_counter()
    eq_branch = continue_equilibria(prob, lam_range, settings)
    hopfs = [s for s in eq_branch.special if s["type"] == "hopf"]
    branches: list[Branch] = []
    starts: list[tuple[str, float, npt.NDArray[np.float64], float, float, tuple[float, ...]]] = []
    for h in sorted(hopfs, key=lambda h: -h[prob.param]):
        base = min(0.2, 0.3 * h["omega"])  # small against the speed, so the first orbit slips
        for side in (+1.0, -1.0):
            orbit = _hopf_orbit(prob, h[prob.param], side, base, settings.solver)
            if orbit is not None:
                starts.append(
                    ("hopf", h[prob.param], orbit.x0, orbit.period, _hopf_lambda(prob, h[prob.param], side), (side,))
                )
    for lam in seeds:
        model, u = prob.at(lam)
        try:
            orbit = find_periodic_orbit(model, u)
        except (ShootingError, IntegrationError, ParameterError) as exc:
            _progress.message(f"seed at {prob.param} = {lam:g}: no periodic orbit to start a branch from ({exc})")
            continue
        starts.append(("seed", lam, orbit.x0, orbit.period, lam, (+1.0, -1.0)))
    for kind, where, x, period, lam, directions in starts:
        if kind == "hopf" and any(b.end_reason == "hopf" and abs(b.points[-1].param - where) < 1e-3 for b in branches):
            continue  # this Hopf point was already reached from another branch
        earlier = list(branches)
        for direction in directions:
            try:
                b = continue_periodic(prob, x, period, lam, lam_range, direction, settings, known=tuple(branches))
            except ParameterError:
                continue
            if any(_same_orbit(o, b.points[0]) for o in earlier):
                break  # this start lies on a branch computed from another start
            b.start = {"kind": kind, prob.param: where}
            branches.append(b)
            _progress.message(
                f"periodic branch from {kind} at {prob.param} = {where:.6g}: {len(b.points)} points, {b.end_detail}"
            )
    points = [dict(s) for s in eq_branch.special]
    for h in points:
        if h["type"] == "hopf":
            _classify_hopf(prob, h, branches)
    for bi, b in enumerate(branches):
        for sp in b.special:
            sp["branch_index"] = bi
            sp.setdefault("branch", "periodic")
            if sp["type"] in ("grazing", "discontinuous_fold"):
                _refine_special(prob, b, sp, settings)
            elif sp["type"] in ("fold", "period_doubling", "neimark_sacker"):
                _refine_bifurcation(prob, b, sp, settings)
            points.append(sp)
    points.sort(key=lambda s: s[prob.param])
    return Diagram(prob, lam_range, eq_branch, branches, points, settings, time.perf_counter() - t0, tuple(seeds))


def extend_diagram(diagram: Diagram, factor: int = 4) -> Diagram:
    """The diagram computed again with ``factor`` times its ``max_points``, so that branches stopped at the
    point limit are continued further (the diagram itself when it is not truncated)."""
    if not diagram.truncated:
        return diagram
    settings = replace(diagram.settings, max_points=int(diagram.settings.max_points * factor))
    return bifurcation_diagram(diagram.problem, diagram.lam_range, settings, diagram.seeds)


def extended_diagram(
    prob: Problem,
    lam_range: tuple[float, float],
    settings: ContinuationSettings = ContinuationSettings(),
    seeds: tuple[float, ...] = (),
    extensions: int = 2,
    factor: int = 4,
) -> Diagram:
    """The diagram of :func:`bifurcation_diagram` with ``settings`` followed by up to ``extensions`` calls of
    :func:`extend_diagram` (``factor`` times the points each, while a branch is stopped by max_points), in one
    pass.

    max_points only stops branches, and the continuation is deterministic, so a diagram none of whose branches
    reached a limit is the same with any larger one. The one pass with the largest limit therefore has the very
    branches and points of the stepwise result, without computing them again for each limit. Its ``settings``
    record the limit the stepwise result ends with: the smallest one that no branch reached."""
    limits = [int(settings.max_points) * factor**k for k in range(extensions + 1)]
    diagram = bifurcation_diagram(prob, lam_range, replace(settings, max_points=limits[-1]), seeds)
    longest = max(len(b.points) for b in diagram.branches)
    reached = next((lim for lim in limits if longest < lim and not diagram.truncated), limits[-1])
    return replace(diagram, settings=replace(settings, max_points=reached))


def _classify_hopf(prob: Problem, h: dict[str, Any], branches: list[Branch]) -> None:
    """Sub- or supercritical, from the periodic branch attached to the Hopf point: subcritical when the small
    cycles lie on the side where the equilibrium is stable (they are then unstable)."""
    lam_h = h[prob.param]
    near = [
        p
        for b in branches
        for p in b.points
        if abs(p.param - lam_h) < 0.02 * max(1.0, abs(lam_h)) and p.wl_max - p.wl_min < 0.5 * h["omega"] + 0.05
    ]
    if not near:
        h["criticality"] = "unknown (no periodic branch attached)"
        return
    p = max(near, key=lambda p: abs(p.param - lam_h))  # the clearest side among the small cycles
    side = np.sign(p.param - lam_h) or 1.0
    model, u = prob.at(lam_h + side * 1e-4 * max(1.0, abs(lam_h)))
    # Just beside a Hopf point of the slipping branch its equilibrium slips (w is not None).
    stable_side = eq.critical_real_part(model, cast(float, eq.slipping_equilibrium_speed(model, u))) < 0
    h["criticality"] = "subcritical" if stable_side else "supercritical"
    h["cycles_stable"] = bool(p.stable)


def _hopf_lambda(prob: Problem, lam_hopf: float, side: float) -> float:
    return lam_hopf + side * 1e-2 * (1.0 if prob.is_drive else abs(lam_hopf))


def _hopf_orbit(
    prob: Problem, lam_hopf: float, side: float, amplitude: float, solver: SolverSettings
) -> PeriodicOrbit | None:
    """Branch switching at a Hopf point: shoot from the linear guess on one side of it, trying a few
    amplitudes; keep an orbit only if it is small (born at this Hopf point, not a large coexisting one)."""
    from .periodic import hopf_guess, shoot

    lam = _hopf_lambda(prob, lam_hopf, side)
    model, u = prob.at(lam)
    for amp in (amplitude, 1.5 * amplitude, 0.5 * amplitude):
        try:
            x, period = hopf_guess(model, u, amp)
            orbit = shoot(model, u, x, period, settings=solver)
        except (ShootingError, ParameterError, IntegrationError):
            continue
        if orbit.wl_max - orbit.wl_min < 20 * amp:
            return orbit
    return None

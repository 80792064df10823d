"""Pseudo-arclength continuation of equilibria and periodic orbits, with bifurcation detection.

A :class:`Problem` fixes the model, the free parameter (``u`` or any model parameter, see ``PARAMETERS``) and the
other parameter values; :class:`ContinuationSettings` the step control; the result is a :class:`Branch`
holding its points and the special points found on it (after BifurcationKit.jl's problem / parameters /
result split).

Periodic orbits: unknowns z = (x0, T, lambda); equations phi_T(x0; lambda) - x0 = 0 and the phase condition
omega_l(0) = omega_eq(lambda) (the Poincare section through the slipping equilibrium, crossed in slip). The
monodromy comes from the variational equations with saltation matrices; only the derivative with respect to
lambda is a central finite difference of the flow map. Predictor: the tangent (null vector of the Jacobian,
in scaled coordinates); corrector: Newton on the hyperplane orthogonal to it. The step grows after easy
corrections and halves after failures.

The shooting flow map is smooth between changes of the sequence of stick and slip segments and continuous
across them, so continuation passes those changes without help. Where a slip-only orbit grazes omega_l = 0 the
branch has a corner (a discontinuous fold: the parameter turns back and a multiplier jumps through +1). When the
ordinary corrector fails at such a corner, drillnes steps the parameter back with the state free and accepts
the solution with the other stick/slip sequence: the other side of the corner.

Special points (``type``): ``hopf`` (equilibria), ``fold`` (the parameter turns back on a smooth part),
``discontinuous_fold`` (it turns back where the stick/slip sequence changes), ``grazing`` (the sequence
changes, e.g. onset of sticking, without a turn), ``period_doubling`` (a real multiplier crosses -1),
``neimark_sacker`` (a complex pair crosses the unit circle), ``branch_end``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from . import equilibria as eq
from .integrate import IntegrationError, SolverSettings, flow_with_monodromy, vector_field
from .model import DRILLSTRING_PARAMS, NES_PARAMS, OMEGA_L, Model, ParameterError

PARAMETERS = ("u",) + tuple(DRILLSTRING_PARAMS) + tuple(NES_PARAMS)


@dataclass(frozen=True)
class Problem:
    """Model, free parameter and the fixed input voltage (when the free parameter is not ``u``)."""

    model: Model
    param: str = "u"
    u_c: float = 2.0

    def __post_init__(self):
        if self.param not in PARAMETERS:
            raise ParameterError(f"unknown continuation parameter {self.param!r}; use one of {', '.join(PARAMETERS)}")
        if self.param in NES_PARAMS and self.model.nes is None:
            raise ParameterError(f"parameter {self.param} needs a model with an NES")

    def at(self, lam: float) -> tuple[Model, float]:
        if self.param == "u":
            return self.model, float(lam)
        return self.model.with_params(**{self.param: float(lam)}), self.u_c

    def value(self) -> float:
        """The free parameter's value in ``model`` (or u_c)."""
        if self.param == "u":
            return self.u_c
        src = self.model.nes if self.param in NES_PARAMS else self.model.drillstring
        return float(getattr(src, self.param))

    def section_level(self, lam: float) -> float:
        model, u = self.at(lam)
        w = eq.slipping_equilibrium_speed(model, u)
        if w is None:
            raise ParameterError(f"no slipping equilibrium at {self.param} = {lam}: no Poincare section")
        return w


@dataclass(frozen=True)
class ContinuationSettings:
    ds: float = 0.05              # initial step, scaled arclength
    ds_min: float = 1e-5
    ds_max: float = 0.5
    max_points: int = 2000
    newton_tol: float = 1e-9
    newton_max_iter: int = 7
    amplitude_min: float = 2e-3   # rad/s: a periodic branch narrower than this has reached its Hopf point
    param_scale: float | None = None  # weight of the parameter in the arclength (default: 1 V, or |lambda0|)
    solver: SolverSettings = SolverSettings(rtol=1e-10, atol=1e-12)

    def attrs(self) -> dict:
        a = {k: getattr(self, k) for k in ("ds", "ds_min", "ds_max", "max_points", "newton_tol",
                                           "newton_max_iter", "amplitude_min")}
        a["param_scale"] = -1.0 if self.param_scale is None else self.param_scale
        a.update({f"solver_{k}": v for k, v in self.solver.attrs().items()})
        return a


@dataclass
class PeriodicPoint:
    param: float
    x0: np.ndarray
    period: float
    multipliers: np.ndarray
    stable: bool
    wl_min: float
    wl_max: float
    stick_signature: tuple[int, int]   # stick onsets per period at (upper, lower) disc
    newton_iterations: int
    tangent_param: float               # d lambda / ds (scaled) at the point

    @property
    def nontrivial_multipliers(self) -> np.ndarray:
        return np.delete(self.multipliers, int(np.argmin(np.abs(self.multipliers - 1.0))))


@dataclass
class Branch:
    kind: str                          # "equilibrium" or "periodic"
    param: str
    points: list = field(default_factory=list)
    special: list = field(default_factory=list)
    end_reason: str = ""
    wall_s: float = 0.0
    corrector_iterations: int = 0

    def arrays(self) -> dict:
        if self.kind == "periodic":
            return {"param": np.array([p.param for p in self.points]),
                    "period": np.array([p.period for p in self.points]),
                    "wl_min": np.array([p.wl_min for p in self.points]),
                    "wl_max": np.array([p.wl_max for p in self.points]),
                    "stable": np.array([p.stable for p in self.points]),
                    "stick_lower": np.array([p.stick_signature[1] for p in self.points]),
                    "max_multiplier": np.array([np.max(np.abs(p.nontrivial_multipliers)) for p in self.points])}
        return {"param": np.array([p["param"] for p in self.points]),
                "wl": np.array([p["omega"] for p in self.points]),
                "alpha": np.array([p["alpha"] for p in self.points]),
                "stable": np.array([p["stable"] for p in self.points]),
                "max_real": np.array([p["max_real"] for p in self.points])}


# ---------------------------------------------------------------------------------------------- equilibria

def _equilibrium_residual(prob: Problem, w: float, lam: float) -> float:
    model, u = prob.at(lam)
    d = model.drillstring
    return d.k_m * u - float(d.upper_friction_magnitude(w)) - float(d.lower_friction_magnitude(w))


def continue_equilibria(prob: Problem, lam_range: tuple[float, float],
                        settings: ContinuationSettings = ContinuationSettings()) -> Branch:
    """Pseudo-arclength continuation of the slipping equilibrium (speed w > 0) in the free parameter over
    ``lam_range``; Hopf points located by Brent's method on the critical real part along the branch. The
    branch ends at the stuck set (w -> 0, u = u_E for the voltage) or at the range's ends."""
    t0 = time.perf_counter()
    lo, hi = lam_range
    branch = Branch("equilibrium", prob.param)
    lam = lo
    w = _equilibrium_speed(prob, lam)
    if w is None:
        # Start where the slipping branch begins (the stuck set ends), found along lambda.
        lam = brentq(lambda l: _equilibrium_residual(prob, 1e-12, l), lo, hi, xtol=1e-15)
        w = 1e-12
    scale = _param_scale(prob, settings, lam)
    z = np.array([w, lam / scale])
    tau = _eq_tangent(prob, z, scale, np.array([0.0, 1.0]))
    ds = settings.ds
    ds_max = min(settings.ds_max, (hi - lo) / scale / 200)  # equilibria are cheap: sample the branch finely
    prev_re = None
    while len(branch.points) < settings.max_points:
        model, u = prob.at(z[1] * scale)
        e = eq.jacobian(model, z[0])
        re = eq.critical_real_part(model, z[0])
        branch.points.append({"param": z[1] * scale, "omega": z[0], "alpha": -float(
            model.drillstring.lower_friction_magnitude(z[0])) / model.drillstring.k_theta, "stable": re < 0,
            "max_real": re, "jacobian": e})
        if prev_re is not None and np.sign(re) != np.sign(prev_re):
            branch.special.append(_locate_hopf(prob, branch.points[-2], branch.points[-1], scale))
        prev_re = re
        if z[1] * scale >= hi:
            branch.end_reason = "end of the parameter range"
            break
        zp = z + ds * tau
        zn, ok, its = _eq_correct(prob, zp, tau, scale, settings)
        branch.corrector_iterations += its
        if not ok or zn[0] <= 0:
            ds *= 0.5
            if ds < settings.ds_min:
                branch.end_reason = "the slipping equilibrium ends (speed -> 0)" if zn[0] <= 0 else "corrector failed"
                break
            continue
        tau = _eq_tangent(prob, zn, scale, zn - z)
        z = zn
        ds = min(ds_max, ds * 1.5) if its <= 2 else ds
    branch.special.append({"type": "branch_end", prob.param: branch.points[-1]["param"],
                           "reason": branch.end_reason})
    branch.wall_s = time.perf_counter() - t0
    return branch


def _equilibrium_speed(prob, lam):
    model, u = prob.at(lam)
    return eq.slipping_equilibrium_speed(model, u)


def _eq_tangent(prob, z, scale, orient):
    h = 1e-7
    fw = (_equilibrium_residual(prob, z[0] + h, z[1] * scale) - _equilibrium_residual(prob, z[0] - h, z[1] * scale)) / (2 * h)
    fl = (_equilibrium_residual(prob, z[0], (z[1] + h) * scale) - _equilibrium_residual(prob, z[0], (z[1] - h) * scale)) / (2 * h)
    t = np.array([-fl, fw])
    t /= np.linalg.norm(t)
    return t if np.dot(t, orient) >= 0 else -t


def _eq_correct(prob, zp, tau, scale, settings):
    z = zp.copy()
    h = 1e-7
    for it in range(1, settings.newton_max_iter + 1):
        f = _equilibrium_residual(prob, z[0], z[1] * scale)
        fw = (_equilibrium_residual(prob, z[0] + h, z[1] * scale) - _equilibrium_residual(prob, z[0] - h, z[1] * scale)) / (2 * h)
        fl = (_equilibrium_residual(prob, z[0], (z[1] + h) * scale) - _equilibrium_residual(prob, z[0], (z[1] - h) * scale)) / (2 * h)
        a = np.array([[fw, fl], tau])
        step = np.linalg.solve(a, -np.array([f, np.dot(tau, z - zp)]))
        z = z + step
        if np.linalg.norm(step) < settings.newton_tol:
            return z, True, it
    return z, False, settings.newton_max_iter


def _locate_hopf(prob, a, b, scale):
    """Hopf point between two branch points: root of the critical real part in the parameter."""
    def crit(lam):
        model, u = prob.at(lam)
        w = eq.slipping_equilibrium_speed(model, u)
        return eq.critical_real_part(model, w)

    lam = brentq(crit, a["param"], b["param"], xtol=1e-13, rtol=1e-15) if a["param"] != b["param"] else a["param"]
    model, u = prob.at(lam)
    w = eq.slipping_equilibrium_speed(model, u)
    return {"type": "hopf", prob.param: float(lam), "omega": float(w),
            "direction": "loses stability" if a["max_real"] < 0 else "gains stability"}


# ------------------------------------------------------------------------------------------ periodic orbits

def _param_scale(prob, settings, lam):
    if settings.param_scale is not None:
        return settings.param_scale
    return 1.0 if prob.param == "u" else max(abs(lam), 1e-12)


class _PeriodicSystem:
    """Residual and Jacobian of the shooting system in scaled coordinates zs = z / sc."""

    def __init__(self, prob: Problem, settings: ContinuationSettings, scale: float):
        self.prob = prob
        self.settings = settings
        self.n = prob.model.n_states
        self.sc = np.ones(self.n + 2)
        self.sc[-1] = scale

    def evaluate(self, zs):
        n = self.n
        z = zs * self.sc
        x0, period, lam = z[:n], z[n], z[n + 1]
        model, u = self.prob.at(lam)
        solver = self.settings.solver
        flow = flow_with_monodromy(model, u, x0, period, solver)
        level = self.prob.section_level(lam)
        r = np.concatenate([flow.x - x0, [x0[OMEGA_L] - level]])
        jac = np.zeros((n + 1, n + 2))
        jac[:n, :n] = flow.monodromy - np.eye(n)
        jac[:n, n] = vector_field(model, u, flow.x, flow.modes)
        h = 1e-6 * self.sc[-1]
        mp, up = self.prob.at(lam + h)
        mm, um = self.prob.at(lam - h)
        xp = flow_with_monodromy(mp, up, x0, period, solver, variational=False).x
        xm = flow_with_monodromy(mm, um, x0, period, solver, variational=False).x
        jac[:n, n + 1] = (xp - xm) / (2 * h)
        jac[n, OMEGA_L] = 1.0
        jac[n, n + 1] = -(self.prob.section_level(lam + h) - self.prob.section_level(lam - h)) / (2 * h)
        return r, jac * self.sc, flow

    @staticmethod
    def tangent(jac_s, orient):
        t = np.linalg.svd(jac_s)[2][-1]
        return t if np.dot(t, orient) >= 0 else -t

    def correct(self, zp, tau):
        zs = zp.copy()
        for it in range(1, self.settings.newton_max_iter + 1):
            try:
                r, jac_s, flow = self.evaluate(zs)
            except (IntegrationError, ParameterError):
                return zs, None, None, False, it
            if not np.all(np.isfinite(jac_s)):
                return zs, None, None, False, it
            a = np.vstack([jac_s, tau])
            rhs = -np.concatenate([r, [np.dot(tau, zs - zp)]])
            try:
                step = np.linalg.solve(a, rhs)
            except np.linalg.LinAlgError:
                return zs, None, None, False, it
            zs = zs + step
            if zs[self.n] <= 0:
                return zs, None, None, False, it
            if np.linalg.norm(step) < self.settings.newton_tol * max(1.0, np.linalg.norm(zs)) and \
                    np.linalg.norm(r) < 1e3 * self.settings.newton_tol:
                r, jac_s, flow = self.evaluate(zs)
                return zs, jac_s, flow, True, it
        return zs, None, None, False, self.settings.newton_max_iter

    def point(self, zs, jac_s, flow, its, tau):
        n = self.n
        z = zs * self.sc
        mult = np.linalg.eigvals(flow.monodromy)
        others = np.delete(mult, int(np.argmin(np.abs(mult - 1.0))))
        return PeriodicPoint(float(z[n + 1]), z[:n].copy(), float(z[n]), mult, bool(np.all(np.abs(others) < 1)),
                             flow.omega_l_min, flow.omega_l_max, (flow.stick_count(0), flow.stick_count(1)), its,
                             float(tau[-1]))


def continue_periodic(prob: Problem, x0, period: float, lam0: float, lam_range: tuple[float, float],
                      direction: float = 1.0, settings: ContinuationSettings = ContinuationSettings(),
                      progress=None, known: tuple = ()) -> Branch:
    """Continue a periodic orbit (x0 on the section, period, at parameter lam0) in the direction of
    increasing (``direction`` > 0) or decreasing parameter, until it leaves ``lam_range``, shrinks onto an
    equilibrium (a Hopf point), joins one of the ``known`` branches (checked from the fourth point on), or the
    corrector fails at the smallest step."""
    t0 = time.perf_counter()
    scale = _param_scale(prob, settings, lam0)
    sys_ = _PeriodicSystem(prob, settings, scale)
    n = sys_.n
    branch = Branch("periodic", prob.param)
    zs = np.concatenate([np.asarray(x0, float), [period, lam0]]) / sys_.sc
    zs, jac_s, flow, ok, its = sys_.correct(zs, np.eye(n + 2)[n + 1])  # fix lambda for the first point
    if not ok:
        raise ParameterError(f"no periodic orbit near the starting guess at {prob.param} = {lam0}")
    orient = np.zeros(n + 2)
    orient[-1] = np.sign(direction) or 1.0
    tau = sys_.tangent(jac_s, orient)
    branch.points.append(sys_.point(zs, jac_s, flow, its, tau))
    ds = settings.ds
    lo, hi = lam_range
    while len(branch.points) < settings.max_points:
        znew, jac_new, flow, ok, its = sys_.correct(zs + ds * tau, tau)
        branch.corrector_iterations += its
        tau_new = None
        if ok:
            tau_new = sys_.tangent(jac_new, tau)
        elif ds <= 4 * settings.ds_min:
            znew, jac_new, flow, ok, its2 = _jump_corner(sys_, zs, tau, branch.points[-1])
            branch.corrector_iterations += its2
            if ok:
                tau_new = sys_.tangent(jac_new, znew - zs)
        pt = sys_.point(znew, jac_new, flow, its, tau_new) if ok else None
        if ok and not _acceptable(prob, branch.points[-1], pt, settings):
            ok = False
        if not ok:
            ds *= 0.5
            if ds < settings.ds_min:
                branch.end_reason = "corrector failed at the smallest step"
                break
            continue
        _detect(branch, branch.points[-1], pt, prob.param)
        branch.points.append(pt)
        zs, tau = znew, tau_new
        if progress is not None:
            progress(pt)
        if pt.wl_max - pt.wl_min < settings.amplitude_min:
            branch.end_reason = "the orbit shrinks onto the equilibrium (Hopf point)"
            break
        if not lo <= pt.param <= hi:
            branch.end_reason = "end of the parameter range"
            break
        if len(branch.points) > 3 and any(_same_orbit(k, pt) for k in known):
            branch.end_reason = "joins a branch computed before"
            break
        if len(branch.points) > 20 and _same_orbit(Branch("periodic", prob.param, branch.points[:6]), pt):
            branch.end_reason = "closed loop: the branch returned to its start"
            break
        if len(branch.points) > 100:
            old = branch.points[-100]
            if abs(pt.param - old.param) < 1e-4 * (hi - lo) and abs(pt.wl_max - old.wl_max) < 1e-3 and \
                    abs(pt.period - old.period) < 1e-3 * pt.period:
                branch.end_reason = "stalled: 100 steps without progress"
                break
        ds = min(settings.ds_max, ds * (1.5 if its <= 3 else 1.1 if its <= 5 else 0.7))
    last = branch.points[-1]
    branch.special.append({"type": "branch_end", prob.param: last.param, "reason": branch.end_reason,
                           "wl_max": last.wl_max})
    branch.wall_s = time.perf_counter() - t0
    return branch


def _jump_corner(sys_: "_PeriodicSystem", zs, tau, last: PeriodicPoint):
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
        if ok and (flow.stick_count(0), flow.stick_count(1)) != last.stick_signature:
            return z, jac, flow, True, its_total
    return zs, None, None, False, its_total


def _acceptable(prob: Problem, prev: PeriodicPoint, pt: PeriodicPoint, settings: ContinuationSettings) -> bool:
    """Refuse corrections that left the branch: onto the downward crossing of the section (a step through
    zero amplitude at a Hopf point), or onto the equilibrium itself (which solves the shooting equations too);
    the step is then halved, so the branch approaches such places gradually."""
    model, u = prob.at(pt.param)
    if vector_field(model, u, pt.x0, (1, 1))[OMEGA_L] <= 0:
        return False
    amp, amp_prev = pt.wl_max - pt.wl_min, prev.wl_max - prev.wl_min
    return amp >= 0.5 * amp_prev or amp_prev < 10 * settings.amplitude_min


def _detect(branch: Branch, a: PeriodicPoint, b: PeriodicPoint, param: str) -> None:
    """Special points between consecutive points a and b of a periodic branch."""
    turned = np.sign(a.tangent_param) != np.sign(b.tangent_param) and a.tangent_param != 0
    changed = a.stick_signature != b.stick_signature
    where = {param: b.param, "wl_max": b.wl_max, "wl_min": b.wl_min, "period": b.period}
    if turned and changed:
        branch.special.append({"type": "discontinuous_fold", **where, "from": a.stick_signature,
                               "to": b.stick_signature})
        return
    if changed:
        branch.special.append({"type": "grazing", **where, "from": a.stick_signature, "to": b.stick_signature})
    if turned:
        branch.special.append({"type": "fold", **where})
        return
    ma, mb = a.nontrivial_multipliers, b.nontrivial_multipliers
    out_a, out_b = int(np.sum(np.abs(ma) > 1)), int(np.sum(np.abs(mb) > 1))
    if out_a != out_b and not changed:
        crossing = mb[np.argmin(np.abs(np.abs(mb) - 1.0))]
        if abs(crossing.imag) > 1e-8:
            kind = "neimark_sacker"
        elif crossing.real < 0:
            kind = "period_doubling"
        else:
            kind = "fold"
        branch.special.append({"type": kind, **where})


def refine_boundary(prob: Problem, point: PeriodicPoint, towards: float, settings: ContinuationSettings =
                    ContinuationSettings(), tol: float = 1e-7) -> tuple[float, PeriodicPoint]:
    """The parameter value where the orbit family through ``point`` stops existing with its stick/slip sequence
    (a grazing or a discontinuous fold), searched in the direction ``towards`` (+1/-1): natural-parameter
    shooting from the last good orbit, with the step doubled until the sequence changes or the orbit is
    lost, then bisected to ``tol``. Returns (parameter, last orbit with the original sequence)."""
    scale = _param_scale(prob, settings, point.param)
    sys_ = _PeriodicSystem(prob, settings, scale)
    n = sys_.n
    e_lam = np.zeros(n + 2)
    e_lam[-1] = 1.0
    good_z = np.concatenate([point.x0, [point.period, point.param / scale]])
    good, good_pt = point.param, point

    def attempt(lam):
        z0 = good_z.copy()
        z0[-1] = lam / scale
        z, jac, flow, ok, its = sys_.correct(z0, e_lam)
        if not ok or (flow.stick_count(0), flow.stick_count(1)) != point.stick_signature:
            return None
        return z, sys_.point(z, jac, flow, its, e_lam)

    step = 1e-3 * (1.0 if prob.param == "u" else scale)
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


@dataclass
class Diagram:
    """A bifurcation diagram: the equilibrium branch, the periodic branches and their special points."""

    problem: Problem
    lam_range: tuple[float, float]
    equilibria: Branch
    periodic: list
    points: list
    settings: ContinuationSettings
    wall_s: float = 0.0

    def stable_cycle_intervals(self) -> list[tuple[float, float]]:
        """Parameter intervals with at least one stable periodic orbit: the union over all branches of the
        spans between consecutive stable points, extended to the refined ends of stable segments (grazing or
        discontinuous folds)."""
        segs = []
        for b in self.periodic:
            for a, c in zip(b.points[:-1], b.points[1:]):
                if a.stable and c.stable:
                    segs.append(tuple(sorted((a.param, c.param))))
        for sp in self.points:
            if sp.get("stable_boundary"):
                segs.append(tuple(sorted((sp["stable_side"], sp[self.problem.param]))))
        segs.sort()
        out = []
        for lo, hi in segs:
            if out and lo <= out[-1][1]:
                out[-1] = (out[-1][0], max(out[-1][1], hi))
            else:
                out.append((lo, hi))
        return out

    def stable_cycle_range(self) -> tuple[float, float] | None:
        """Smallest and largest parameter with a stable periodic orbit, or None without stable cycles."""
        iv = self.stable_cycle_intervals()
        return (iv[0][0], iv[-1][1]) if iv else None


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


def bifurcation_diagram(prob: Problem, lam_range: tuple[float, float],
                        settings: ContinuationSettings = ContinuationSettings(),
                        seeds: tuple[float, ...] = (), progress=None) -> Diagram:
    """Equilibria, periodic branches switched onto at every Hopf point (and grown from simulation seeds at the
    parameter values ``seeds``), continued in both directions until they end; special points refined.
    ``progress(message)`` is called per branch."""
    from .periodic import ShootingError, find_periodic_orbit

    t0 = time.perf_counter()
    eq_branch = continue_equilibria(prob, lam_range, settings)
    hopfs = [s for s in eq_branch.special if s["type"] == "hopf"]
    branches: list[Branch] = []
    starts = []
    for h in sorted(hopfs, key=lambda h: -h[prob.param]):
        base = min(0.2, 0.3 * h["omega"])  # small against the speed, so the first orbit slips
        for side in (+1.0, -1.0):
            orbit = _hopf_orbit(prob, h[prob.param], side, base, settings.solver)
            if orbit is not None:
                starts.append(("hopf", h[prob.param], orbit.x0, orbit.period,
                               _hopf_lambda(prob, h[prob.param], side), (side,)))
    for lam in seeds:
        model, u = prob.at(lam)
        try:
            orbit = find_periodic_orbit(model, u)
        except (ShootingError, IntegrationError, ParameterError):
            continue
        starts.append(("seed", lam, orbit.x0, orbit.period, lam, (+1.0, -1.0)))
    for kind, where, x, period, lam, directions in starts:
        if kind == "hopf" and any(b.end_reason.startswith("the orbit shrinks") and
                                  abs(b.points[-1].param - where) < 1e-3 for b in branches):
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
            if progress is not None:
                progress(f"periodic branch from {kind} at {prob.param} = {where:.6g}: {len(b.points)} points, "
                         f"{b.end_reason}")
    points = [dict(h) for h in hopfs]
    for h in points:
        _classify_hopf(prob, h, branches)
    for b in branches:
        for sp in b.special:
            if sp["type"] in ("grazing", "discontinuous_fold"):
                _refine_special(prob, b, sp, settings)
            points.append(sp)
    points.sort(key=lambda s: s[prob.param])
    return Diagram(prob, lam_range, eq_branch, branches, points, settings, time.perf_counter() - t0)


def _classify_hopf(prob: Problem, h: dict, branches: list) -> None:
    """Sub- or supercritical, from the periodic branch attached to the Hopf point: subcritical when the small
    cycles lie on the side where the equilibrium is stable (they are then unstable)."""
    lam_h = h[prob.param]
    near = [p for b in branches for p in b.points
            if abs(p.param - lam_h) < 0.02 * max(1.0, abs(lam_h)) and p.wl_max - p.wl_min < 0.5 * h["omega"] + 0.05]
    if not near:
        h["criticality"] = "unknown (no periodic branch attached)"
        return
    p = max(near, key=lambda p: abs(p.param - lam_h))  # the clearest side among the small cycles
    side = np.sign(p.param - lam_h) or 1.0
    model, u = prob.at(lam_h + side * 1e-4 * max(1.0, abs(lam_h)))
    stable_side = eq.critical_real_part(model, eq.slipping_equilibrium_speed(model, u)) < 0
    h["criticality"] = "subcritical" if stable_side else "supercritical"
    h["cycles_stable"] = bool(p.stable)


def _hopf_lambda(prob: Problem, lam_hopf: float, side: float) -> float:
    return lam_hopf + side * 1e-2 * (1.0 if prob.param == "u" else abs(lam_hopf))


def _hopf_orbit(prob: Problem, lam_hopf: float, side: float, amplitude: float, solver: SolverSettings):
    """Branch switching at a Hopf point: shoot from the linear guess on one side of it, trying a few
    amplitudes; keep an orbit only if it is small (born at this Hopf point, not a large coexisting one)."""
    from .periodic import ShootingError, hopf_guess, shoot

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


def _refine_special(prob, branch: Branch, sp: dict, settings) -> None:
    """Refine a grazing or discontinuous fold from the side whose orbit sticks (that family ends exactly
    there); mark it as the end of a stable segment when the sticking side is stable."""
    pts = branch.points
    i = next(i for i, p in enumerate(pts) if p.param == sp[prob.param] and p.stick_signature == sp["to"])
    a, b = pts[i - 1], pts[i]
    stick_side = a if a.stick_signature[1] > b.stick_signature[1] else b
    other = b if stick_side is a else a
    towards = np.sign(other.param - stick_side.param) or np.sign(stick_side.tangent_param) or 1.0
    if sp["type"] == "discontinuous_fold":
        towards = np.sign(stick_side.tangent_param if stick_side is a else -stick_side.tangent_param) or towards
    try:
        lam, edge = refine_boundary(prob, stick_side, towards, settings)
    except (ParameterError, IntegrationError):
        return
    sp["between_points"] = [a.param, b.param]
    sp["stable_side"] = stick_side.param
    sp[prob.param] = float(lam)
    sp["wl_max"] = edge.wl_max
    sp["period"] = edge.period
    sp["stable_boundary"] = bool(edge.stable and not other.stable)

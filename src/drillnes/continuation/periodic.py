"""Pseudo-arclength continuation of periodic orbits (the shooting system of
:mod:`drillnes.continuation.shooting`).

Predictor: the tangent (null vector of the Jacobian, in scaled coordinates); corrector: Newton on the
hyperplane orthogonal to it. The step grows after easy corrections and halves after failures. The shooting
flow map is smooth between changes of the sequence of stick and slip segments and continuous across them, so
continuation passes those changes without help. Where a slip-only orbit grazes (the bit's speed reaches 0) the
branch has a corner (a discontinuous fold: the parameter turns back and a multiplier jumps through +1). When
the ordinary corrector fails at such a corner, drillnes steps the parameter back with the state free and
accepts the solution with the other stick/slip sequence: the other side of the corner."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, cast

import numpy as np
import numpy.typing as npt

from ..errors import ParameterError
from ..integrate import vector_field
from .branch import Branch, ContinuationSettings, PeriodicPoint, param_scale, stick_signature
from .shooting import PeriodicSystem
from .special_points import branch_end, detect_on_cycles

if TYPE_CHECKING:
    from ..integrate import Flow
    from .problem import Problem


def continue_periodic(
    prob: Problem,
    x0: npt.ArrayLike,
    period: float,
    parameter_value: float,
    parameter_range: tuple[float, float],
    direction: float = 1.0,
    settings: ContinuationSettings = ContinuationSettings(),
    known: tuple[Branch, ...] = (),
) -> Branch:
    """Continue a periodic orbit (x0 on the section, period, at ``parameter_value``) in the direction of
    increasing (``direction`` > 0) or decreasing parameter, until it leaves ``parameter_range``, shrinks onto
    an equilibrium (a Hopf point), joins one of the ``known`` branches (checked from the fourth point on),
    closes a loop, stalls, the corrector fails at the smallest step, or ``settings.max_points`` points are
    reached; ``end_reason`` says which (a key of ``END_REASONS``)."""
    t0 = time.perf_counter()
    scale = param_scale(prob, settings, parameter_value)
    sys_ = PeriodicSystem(prob, settings, scale)
    n = sys_.n
    branch = Branch(kind="periodic", param=prob.path, scale=scale)
    zs = np.concatenate([np.asarray(x0, float), [period, parameter_value]]) / sys_.sc
    zs, jac_s, flow, ok, its = sys_.correct(zs, np.eye(n + 2)[n + 1])  # fix the parameter for the first point
    if not ok:
        raise ParameterError(f"no periodic orbit near the starting guess at {prob.param} = {parameter_value}")
    assert jac_s is not None and flow is not None  # set when the corrector converged
    orient = np.zeros(n + 2)
    orient[-1] = np.sign(direction) or 1.0
    tau = sys_.tangent(jac_s, orient)
    branch.points.append(sys_.point(zs, flow, its, tau))
    ds = settings.ds
    lo, hi = parameter_range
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
        branch.special.extend(detect_on_cycles(branch, branch.points[-1], pt, len(branch.points)))
        branch.points.append(pt)
        zs, tau = znew, tau_new
        if pt.bit_max - pt.bit_min < settings.amplitude_min:
            branch.end_reason = "hopf"
            break
        if not lo <= pt.parameter_value <= hi:
            branch.end_reason = "range_end"
            break
        if len(branch.points) > 3 and any(k.holds(pt) for k in known):
            branch.end_reason = "rejoined"
            break
        if len(branch.points) > 20 and Branch(kind="periodic", param=prob.path, points=branch.points[:6]).holds(pt):
            branch.end_reason = "loop"
            break
        if len(branch.points) > 100:
            earlier = branch.points[-100]
            if (
                abs(pt.parameter_value - earlier.parameter_value) < 1e-4 * (hi - lo)
                and abs(pt.bit_max - earlier.bit_max) < 1e-3
                and abs(pt.period - earlier.period) < 1e-3 * pt.period
            ):
                branch.end_reason = "stalled"
                break
        ds = min(settings.ds_max, ds * (1.5 if its <= 3 else 1.1 if its <= 5 else 0.7))
    last = branch.points[-1]
    branch.special.append(
        branch_end(branch, last.parameter_value, bit_max=last.bit_max, point_index=len(branch.points) - 1)
    )
    branch.wall_s = time.perf_counter() - t0
    return branch


def _jump_corner(
    sys_: PeriodicSystem, zs: npt.NDArray[np.float64], tau: npt.NDArray[np.float64], last: PeriodicPoint
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64] | None, Flow | None, bool, int]:
    """Cross a corner of the branch (a discontinuous fold, where a slip-only orbit grazes and meets a
    stick-slip one and the parameter turns back): the other side lies behind the corrector's hyperplane, so
    step the parameter back by increasing amounts with the state free (natural-parameter Newton from the last
    point) and accept the first solution whose stick/slip sequence differs."""
    n = sys_.n
    e_value = np.zeros(n + 2)
    e_value[-1] = 1.0
    back = -np.sign(tau[-1]) or -1.0
    its_total = 0
    for delta in (1e-5, 1e-4, 1e-3, 1e-2):
        z, jac, flow, ok, its = sys_.correct(zs + back * delta * e_value, e_value)
        its_total += its
        if ok and stick_signature(cast("Flow", flow)) != last.stick_signature:  # ok: flow is set
            return z, jac, flow, True, its_total
    return zs, None, None, False, its_total


def _acceptable(prob: Problem, prev: PeriodicPoint, pt: PeriodicPoint, settings: ContinuationSettings) -> bool:
    """Refuse corrections that left the branch: onto the downward crossing of the section (a step through
    zero amplitude at a Hopf point), or onto the equilibrium itself (which solves the shooting equations too);
    the step is then halved, so the branch approaches such places gradually."""
    model, drive_value = prob.at(pt.parameter_value)
    if vector_field(model, drive_value, pt.x0, prob.slip_modes)[prob.bit] <= 0:
        return False
    amp, amp_prev = pt.bit_max - pt.bit_min, prev.bit_max - prev.bit_min
    return amp >= 0.5 * amp_prev or amp_prev < 10 * settings.amplitude_min

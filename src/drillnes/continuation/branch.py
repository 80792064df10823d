"""The continuation's step control (:class:`ContinuationSettings`) and its results: a :class:`Branch` of
equilibria or of periodic orbits (:class:`PeriodicPoint`) with the special points found on it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ..errors import ParameterError
from ..integrate import SolverSettings

if TYPE_CHECKING:
    from ..integrate import Flow
    from .problem import Problem
    from .special_points import SpecialPoint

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


@dataclass(kw_only=True, frozen=True)
class ContinuationSettings:
    ds: float = 0.05  # initial step, scaled arclength
    ds_min: float = 1e-5
    ds_max: float = 0.5
    max_points: int = 2000
    newton_tol: float = 1e-9
    newton_max_iter: int = 7
    amplitude_min: float = 2e-3  # rad/s: a periodic branch narrower than this has reached its Hopf point
    param_scale: float | None = None  # weight of the parameter in the arclength (default: 1 V, or |value0|)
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


def param_scale(prob: Problem, settings: ContinuationSettings, parameter_value: float) -> float:
    """The parameter's weight in the scaled arclength: the setting, else 1 for the drive parameter and the
    parameter's magnitude for any other."""
    if settings.param_scale is not None:
        return settings.param_scale
    return 1.0 if prob.is_drive else max(abs(parameter_value), 1e-12)


def stick_signature(flow: Flow) -> tuple[int, ...]:
    """How often each contact starts to stick along a flow (the discontinuous folds change it)."""
    return tuple(flow.stick_count(c) for c in range(flow.modes.size))


@dataclass(kw_only=True)
class PeriodicPoint:
    """A periodic orbit of a branch: its start on the section, period and multipliers at the parameter value."""

    parameter_value: float
    x0: npt.NDArray[np.float64]
    period: float
    multipliers: npt.NDArray[Any]  # eigenvalues of the monodromy matrix (all n)
    stable: bool  # all Poincare-map multipliers inside the unit circle
    bit_min: float  # the bit's slowest and fastest speed over the orbit
    bit_max: float
    stick_signature: tuple[int, ...]  # stick onsets per period at each contact (rig: upper, lower disc)
    newton_iterations: int
    tangent_param: float  # d parameter / ds (scaled) at the point
    section_multipliers: npt.NDArray[Any] | None = None  # eigenvalues of the Poincare map (n - 1)
    trivial: float | None = None  # e^T M f / e^T f: the trivial multiplier (1 on an exact orbit)
    tangent: npt.NDArray[np.float64] | None = None  # unit tangent in scaled coordinates (x0, T, value / scale)

    @property
    def nontrivial_multipliers(self) -> npt.NDArray[Any]:
        if self.section_multipliers is not None:
            return self.section_multipliers
        return np.delete(self.multipliers, int(np.argmin(np.abs(self.multipliers - 1.0))))

    @property
    def n_unstable(self) -> int:
        """Number of non-trivial multipliers outside the unit circle."""
        return int(np.sum(np.abs(self.nontrivial_multipliers) > 1.0))


@dataclass(kw_only=True)
class Branch:
    kind: str  # "equilibrium" or "periodic"
    param: str
    points: list[Any] = field(default_factory=list)  # dicts (equilibrium branch) or PeriodicPoint (periodic)
    special: list[SpecialPoint] = field(default_factory=list)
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
                "param": np.array([p.parameter_value for p in self.points]),
                "period": np.array([p.period for p in self.points]),
                "bit_min": np.array([p.bit_min for p in self.points]),
                "bit_max": np.array([p.bit_max for p in self.points]),
                "stable": np.array([p.stable for p in self.points]),
                "stick_lower": np.array([p.stick_signature[-1] for p in self.points]),
                "max_multiplier": np.array([np.max(np.abs(p.nontrivial_multipliers)) for p in self.points]),
            }
        return {
            "param": np.array([p["param"] for p in self.points]),
            "bit_speed": np.array([p["omega"] for p in self.points]),
            "alpha": np.array([p["alpha"] for p in self.points]),
            "stable": np.array([p["stable"] for p in self.points]),
            "max_real": np.array([p["max_real"] for p in self.points]),
        }

    def holds(self, pt: PeriodicPoint) -> bool:
        """Whether ``pt`` lies on this periodic branch: between two consecutive points with its stick/slip
        sequence and parameter, with period and the bit's largest speed within 1 % of the interpolated values."""
        for a, b in zip(self.points[:-1], self.points[1:]):
            if a.stick_signature != pt.stick_signature or b.stick_signature != pt.stick_signature:
                continue
            lo, hi = sorted((a.parameter_value, b.parameter_value))
            if not lo - 1e-9 <= pt.parameter_value <= hi + 1e-9:
                continue
            w = 0.0 if hi == lo else (pt.parameter_value - a.parameter_value) / (b.parameter_value - a.parameter_value)
            period = a.period + w * (b.period - a.period)
            bit_max = a.bit_max + w * (b.bit_max - a.bit_max)
            if abs(period - pt.period) < 0.01 * pt.period and abs(bit_max - pt.bit_max) < 0.01 * pt.bit_max:
                return True
        return False

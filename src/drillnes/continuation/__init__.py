"""Pseudo-arclength continuation of equilibria and periodic orbits, with bifurcation detection.

After BifurcationKit.jl's split of problem, continuation parameters and results:

* :mod:`~drillnes.continuation.problem`: a :class:`Problem` fixes the model, the free parameter (a parameter
  path, or its preset's name for it; the drive parameter by default) and the drive parameter's value while
  another one is free.
* :mod:`~drillnes.continuation.branch`: the step control (:class:`ContinuationSettings`) and the results, a
  :class:`Branch` of points (:class:`PeriodicPoint` on a periodic branch) with the special points found on it.
* :mod:`~drillnes.continuation.equilibria`: continuation of the slipping equilibrium
  (:func:`continue_equilibria`) and the special points on it.
* :mod:`~drillnes.continuation.shooting` and :mod:`~drillnes.continuation.periodic`: the shooting system and
  the continuation of periodic orbits (:func:`continue_periodic`), through the corners of discontinuous folds.
* :mod:`~drillnes.continuation.special_points`: each kind of special point as a frozen dataclass, their
  detection on periodic branches and their refinement to 1e-7 in the parameter.
* :mod:`~drillnes.continuation.diagram`: the bifurcation :class:`Diagram` (:func:`bifurcation_diagram`,
  :func:`extend_diagram`, :func:`extended_diagram`) and the stable cycles' intervals read from it.

Floquet multipliers are the eigenvalues of the Poincare map on the phase section (the monodromy projected
along the vector field, :func:`drillnes.periodic.poincare_matrix`): the trivial multiplier is removed exactly,
not guessed as "the one closest to 1". The shooting residual's derivative with respect to the parameter is a
central finite difference (tests check it against Richardson-extrapolated differences and check that Newton
still converges quadratically).
"""

from ..errors import TruncatedBranchError
from .branch import COMPLETE_END_REASONS, END_REASONS, Branch, ContinuationSettings, PeriodicPoint, stick_signature
from .diagram import Diagram, TruncatedBranchWarning, bifurcation_diagram, extend_diagram, extended_diagram
from .equilibria import continue_equilibria
from .periodic import continue_periodic
from .problem import Problem
from .shooting import PeriodicSystem
from .special_points import (
    REFINE_TOL,
    BranchEnd,
    BranchPoint,
    CycleFold,
    DiscontinuousFold,
    Fold,
    Grazing,
    Hopf,
    NeimarkSacker,
    PeriodDoubling,
    SpecialPoint,
    refine_boundary,
    refine_grazing,
)

__all__ = [
    "COMPLETE_END_REASONS",
    "END_REASONS",
    "REFINE_TOL",
    "Branch",
    "BranchEnd",
    "BranchPoint",
    "ContinuationSettings",
    "CycleFold",
    "Diagram",
    "DiscontinuousFold",
    "Fold",
    "Grazing",
    "Hopf",
    "NeimarkSacker",
    "PeriodDoubling",
    "PeriodicPoint",
    "PeriodicSystem",
    "Problem",
    "SpecialPoint",
    "TruncatedBranchError",
    "TruncatedBranchWarning",
    "bifurcation_diagram",
    "continue_equilibria",
    "continue_periodic",
    "extend_diagram",
    "extended_diagram",
    "refine_boundary",
    "refine_grazing",
    "stick_signature",
]

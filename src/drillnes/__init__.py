"""drillnes: non-smooth dynamics of drill strings and their stabilisation by a nonlinear energy sink.

The state layout and the equations of motion are documented in :mod:`drillnes.model`.
"""

__version__ = "0.1.0"

from .model import NES, DrillString, Model, ParameterError, preset  # noqa: E402
from .integrate import IntegrationError, SolverSettings, Trajectory, simulate  # noqa: E402

__all__ = ["NES", "DrillString", "Model", "ParameterError", "preset", "IntegrationError", "SolverSettings",
           "Trajectory", "simulate", "__version__"]

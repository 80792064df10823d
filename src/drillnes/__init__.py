"""drillnes: non-smooth dynamics of drill strings and their stabilisation by passive absorbers.

Any torsional chain (nodes with friction contacts, springs, absorbers, a drive) is described once, in
:mod:`drillnes.physics` (the state layout in :mod:`drillnes.physics.chain`); the paper's rig is its two-node
preset (:mod:`drillnes.model`, which also gives the paper's equations with the erratum).

The modules are layered; each imports only from its own layer or the ones listed before it (checked by
tests/test_layers.py): see :data:`LAYERS`.
"""

__version__ = "0.1.0"

#: The layers of the package, bottom first: (name, modules and subpackages).
LAYERS = (
    ("support", ("progress", "paper")),
    ("physics", ("model", "physics")),
    ("solvers", ("solvers", "integrate")),
    ("analyses", ("steady", "energy", "equilibria", "periodic", "continuation", "batch", "wavelet", "io")),
    ("studies", ("study", "design", "compare")),
    ("presentation", ("plots", "report", "cli")),
)

from .integrate import IntegrationError, SolverSettings, Trajectory, simulate  # noqa: E402
from .model import NES, DrillString, Model, ParameterError, preset  # noqa: E402
from .physics import Absorber, Chain, Contact, Drive, Node, Spring, load_chain_toml  # noqa: E402

__all__ = [
    "LAYERS",
    "NES",
    "Absorber",
    "Chain",
    "Contact",
    "DrillString",
    "Drive",
    "IntegrationError",
    "Model",
    "Node",
    "ParameterError",
    "SolverSettings",
    "Spring",
    "Trajectory",
    "__version__",
    "load_chain_toml",
    "preset",
    "simulate",
]

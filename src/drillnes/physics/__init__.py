"""Physics layer: the general torsional-chain model (parts, chain, model files) and its compiled vector field.

The one place the equations are written: the parts and their assembly into a chain (with the state layout),
and the compiled field, Jacobian, event functions and energy flows derived from them. The paper's rig is the
two-node preset (:func:`drillnes.physics.presets.rig`, with its display names, :mod:`.names`); every solver
integrates a chain through
:mod:`drillnes.physics.field`. Nothing here imports a solver, analysis or presentation module (the physics
layer is the bottom one).
"""

from .. import interrupts
from .chain import Chain, ChainArrays, PackedChain, load_chain_toml
from .parts import Absorber, Contact, Drive, Node, Spring
from .well import WELL_PRESETS, Well, load_well_toml

# Before anything is compiled: every module with a compiled kernel imports this package first.
interrupts.defer_during_compiles()

__all__ = [
    "WELL_PRESETS",
    "Absorber",
    "Chain",
    "ChainArrays",
    "Contact",
    "Drive",
    "Node",
    "PackedChain",
    "Spring",
    "Well",
    "load_chain_toml",
    "load_well_toml",
]

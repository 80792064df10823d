"""Physics layer: the general torsional-chain model (parts, chain, model files) and its compiled vector field.

This subpackage is the start of issue #11 ("one physics, any drill string"). It is additive: the paper's rig
is still integrated by :mod:`drillnes._kernels`; :mod:`drillnes.physics.field` is checked against it on that
rig (tests/test_chain.py) before any solver is moved onto it. Nothing here imports a solver, analysis or
presentation module (the physics layer is the bottom one).
"""

from .chain import Chain, ChainArrays, PackedChain, load_chain_toml
from .parts import Absorber, Contact, Drive, Node, Spring

__all__ = ["Absorber", "Chain", "ChainArrays", "Contact", "Drive", "Node", "PackedChain", "Spring",
           "load_chain_toml"]

"""
Fig. 12 (b): the bifurcation diagram with NES set 1
===================================================

Continuation of the equilibrium branch and of the periodic branches born at its Hopf points, with NES set 1.
Solid: stable, dashed: unstable; the markers are the special points (Hopf, fold, grazing, discontinuous fold).
The NES moves the Hopf point and shrinks the range where stick-slip is the only attractor.
"""

from drillnes import plots, preset
from drillnes.study import diagram_of

diagram = diagram_of(preset(nes="set1"))
fig = plots.bifurcation_figure(diagram, "NES set 1")
for point in diagram.points:  # each a dataclass of its kind, at its drive value
    print(f"{point.kind:>20s} at u_c = {point.parameter_value:.4f} V")

"""
Fig. 9: stick-slip at 2 V, rest at 0.16 V
=========================================

The bare string from rest: at 2 V its equilibrium is unstable and the lower disc settles on a stick-slip cycle;
at 0.16 V the discs reach the equilibrium.
"""

from drillnes import plots, preset, simulate
from drillnes.steady import classify

bare = preset()
at_2V = simulate(bare, 2.0, t_end=200.0)
at_016V = simulate(bare, 0.16, t_end=200.0)
fig = plots.time_series([at_2V, at_016V], [f"(a) 2 V: {classify(at_2V).kind}", f"(b) 0.16 V: {classify(at_016V).kind}"])

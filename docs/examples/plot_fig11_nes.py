"""
Fig. 11: the NES removes the stick-slip at 2 V
==============================================

The same start from rest at 2 V without and with NES set 1 of Table 7 (k_nl = 0.002515 N m/rad^3,
J_add = 0.025895 kg m^2, c_a = 0.0105 N m s/rad): with the NES the string settles on its equilibrium.
"""

from drillnes import plots, preset, simulate
from drillnes.steady import classify

runs = [simulate(preset(nes=nes), 2.0, t_end=300.0) for nes in (None, "set1")]
labels = [f"(a) no NES: {classify(runs[0]).kind}", f"(b) NES set 1: {classify(runs[1]).kind}"]
fig = plots.time_series(runs, labels)

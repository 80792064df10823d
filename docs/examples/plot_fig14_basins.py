"""
Fig. 14 (b): basins at 1.65 V with NES set 1
============================================

Initial states on the paper's plane (omega_l, alpha), the others at rest, integrated until their attractor is
known: blue, the equilibrium; red, the stick-slip cycle. A 30 x 30 grid (the report uses 100 x 100).
"""

from drillnes import preset
from drillnes.batch import BatchSettings, basin_grid

basins = basin_grid(preset(nes="set1"), 1.65, shape=(30, 30), settings=BatchSettings(t_end=200.0))
fig = basins.drillnes.plot()

"""
Fig. 16: instantaneous frequencies at 1.5 V with NES set 2
==========================================================

The Morlet-wavelet ridges of the lower disc's speed and of the NES's. In the transient the NES tunes itself to the
frequency of the growing instability (1:1 resonance capture, shaded) and takes its energy.
"""

from drillnes import plots, preset, simulate
from drillnes.integrate import SolverSettings
from drillnes.wavelet import analyse

run = simulate(preset(nes="set2"), 1.5, t_end=200.0, dt=0.01, settings=SolverSettings(rtol=1e-11, atol=1e-13))
fig = plots.scalogram_figure(analyse(run), "$u_c$ = 1.5 V, NES set 2")

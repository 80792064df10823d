"""
Figs. 5 and 6: the friction laws
================================

The friction torque at the upper disc (Coulomb with viscous friction) and at the lower disc (a Stribeck effect:
the static level, 0.2781 N m, above the sliding one), with the parameters of Table 2. At zero speed each law is
set-valued: any torque within the static level holds the disc stuck (the vertical segments).
"""

from drillnes import plots, preset

fig = plots.friction_curves(preset())

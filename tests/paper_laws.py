"""The paper's friction laws (Eqs. 4-5 of Viguie et al. 2009), written out here independently of drillnes, for
tests that check drillnes' field, equilibria and continuation against them."""

import numpy as np


def upper_friction(d, w):
    """T_cu(w) = T_su + b_u |w| (Eq. 4) for the drill-string parameters ``d``."""
    return d.T_su + d.b_u * np.abs(w)


def lower_friction(d, w):
    """T_cl(w) = T_cbl + (T_sl - T_cbl) exp(-|w / omega_sl|^delta_sl) + b_l |w| (Eq. 5)."""
    w = np.abs(w)
    return d.T_cbl + (d.T_sl - d.T_cbl) * np.exp(-((w / d.omega_sl) ** d.delta_sl)) + d.b_l * w


def lower_friction_slope(d, w):
    """d T_cl / d w for w > 0."""
    r = np.asarray(w, dtype=float) / d.omega_sl
    return -(d.T_sl - d.T_cbl) * np.exp(-(r ** d.delta_sl)) * d.delta_sl * r ** (d.delta_sl - 1) / d.omega_sl + d.b_l

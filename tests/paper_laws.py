"""The paper's friction laws (Eqs. 4-5 of Viguie et al. 2009), written out here independently of drillnes, for
tests that check drillnes' field, equilibria and continuation against them; and the paper's rig (Tables 2, 7)
as a chain model file."""

import numpy as np

# The rig's two discs and spring (Table 2), in the chain model file's format.
RIG_STRING = """
[[node]]
J = 0.4765
friction = { law = "coulomb", T_s = 0.37975, T_c = 0.37975, b = 2.4245 }
[[node]]
J = 0.0414
friction = { law = "stribeck", T_s = 0.2781, T_c = 0.0473, omega_s = 1.4302, delta = 2.0575, b = 0.0105 }
[[spring]]
k = 0.0775
"""
# The rig with NES set 1 (Table 7), driven by the paper's motor.
RIG_AS_CHAIN = (
    '[drive]\nkind = "voltage"\nk_m = 4.3228\n'
    + RIG_STRING
    + """
[[absorber]]
node = 1
J = 0.025895
k_nl = 0.002515
c = 0.0105
"""
)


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
    return -(d.T_sl - d.T_cbl) * np.exp(-(r**d.delta_sl)) * d.delta_sl * r ** (d.delta_sl - 1) / d.omega_sl + d.b_l


def rig_parameters(model):
    """The paper's names of a rig's parameters (Table 2, and the NES's when it has one) read from the chain by
    those names: ``d.k_theta``, ``d.J_add``, ..., and ``d.J_tot`` = J_u + J_l."""
    from types import SimpleNamespace

    names = ["J_u", "k_m", "T_su", "b_u", "k_theta", "J_l", "T_sl", "T_cbl", "omega_sl", "delta_sl", "b_l"]
    if model.absorbers:
        names += ["k_nl", "J_add", "c_a", "k_lin"]
    d = SimpleNamespace(**{k: model.parameter(k) for k in names})
    d.J_tot = d.J_u + d.J_l
    return d

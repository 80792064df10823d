"""The compiled vector field of a torsional chain, its Jacobian and its stick/slip event functions.

Generic numba loops over the packed parts (:class:`drillnes.physics.chain.ChainArrays`, passed as one typed
named tuple ``ca``), for any number of nodes and absorbers. The state layout is the one documented in
:mod:`drillnes.physics.chain`.

Contact modes: ``modes[c]`` for contact c (contacts numbered in node order, see ``ca.contact_node``) is +1 (slip,
omega > 0), -1 (slip, omega < 0) or 0 (stuck). A stuck node keeps omega_i = 0: its contact torque equals the
applied torque, so d omega_i / dt = 0 (and its speed row of the Jacobian is zero). A node without a contact
always moves freely.

The torques are written once: :func:`applied_torque` (everything acting on a node except its own contact) and
its derivative :func:`applied_torque_gradient`; the field, the Jacobian and the event functions are built from
them and from the friction law (:func:`slip_friction`, :func:`slip_friction_slope`).
"""

import numpy as np
from numba import njit

from .chain import (AB_C, AB_J, AB_K_LIN, AB_K_NL, CT_B, CT_DELTA, CT_OMEGA_S, CT_T_C, CT_T_S, DR_K_I, DR_K_M,
                    DR_K_P, DR_OMEGA_REF, DR_TAU_REF, DR_TORQUE, DR_U, DRIVE_PI, DRIVE_TORQUE, DRIVE_VOLTAGE,
                    LAW_STRIBECK)

STICK, SLIP_POS, SLIP_NEG = 0, 1, -1
# Relative margin on the static limit in the stick event, the same as drillnes._kernels.STICK_MARGIN (checked by
# the tests): a node resting where |T_app| = T_s to rounding then stays stuck instead of chattering.
STICK_MARGIN = 1e-10


# -- layout -----------------------------------------------------------------------------------------------------
@njit(cache=True)
def n_drive_states(ca):
    if ca.drive_kind[0] == DRIVE_PI:
        return 2 if ca.drive_par[DR_TAU_REF] > 0.0 else 1
    return 0


@njit(cache=True)
def omega_index(i, ca):
    return ca.node_J.shape[0] - 1 + i


@njit(cache=True)
def absorber_index(j, ca):
    """Index of alpha_a[j]; omega_a[j] follows it."""
    return 2 * ca.node_J.shape[0] - 1 + 2 * j


@njit(cache=True)
def drive_index(ca):
    """Index of the first drive state (the PI integrator z; the lagged reference r follows it)."""
    return 2 * ca.node_J.shape[0] - 1 + 2 * ca.absorber_node.shape[0]


# -- torques ----------------------------------------------------------------------------------------------------
@njit(cache=True)
def drive_reference(x, ca):
    """The PI drive's current reference speed r: omega_ref, or the lagged state when tau_ref > 0."""
    if ca.drive_par[DR_TAU_REF] > 0.0:
        return x[drive_index(ca) + 1]
    return ca.drive_par[DR_OMEGA_REF]


@njit(cache=True)
def drive_torque(x, ca):
    """Torque of the drive on node 0 [N m]."""
    kind = ca.drive_kind[0]
    if kind == DRIVE_VOLTAGE:
        return ca.drive_par[DR_K_M] * ca.drive_par[DR_U]
    if kind == DRIVE_TORQUE:
        return ca.drive_par[DR_TORQUE]
    err = drive_reference(x, ca) - x[omega_index(0, ca)]
    return ca.drive_par[DR_K_P] * err + ca.drive_par[DR_K_I] * x[drive_index(ca)]


@njit(cache=True)
def absorber_torque(j, x, ca):
    """Torque of absorber j on its node (its own disc gets the opposite) [N m]."""
    ia = absorber_index(j, ca)
    a = x[ia]
    rel = x[ia + 1] - x[omega_index(ca.absorber_node[j], ca)]
    return ca.absorber_par[j, AB_K_LIN] * a + ca.absorber_par[j, AB_K_NL] * a * a * a + ca.absorber_par[j, AB_C] * rel


@njit(cache=True)
def applied_torque(i, x, ca):
    """Torque on node i from everything but its own friction contact [N m]: drive (node 0), springs and their
    dampers on either side, damping to ground, absorbers. The stick test compares it with T_s."""
    n = ca.node_J.shape[0]
    wi = x[omega_index(i, ca)]
    t = -ca.node_d[i] * wi
    if i == 0:
        t += drive_torque(x, ca)
    if i > 0:   # spring i-1 (twist alpha[i], index i-1) pulls node i back towards node i-1
        t -= ca.spring_k[i - 1] * x[i - 1] + ca.spring_c[i - 1] * (wi - x[omega_index(i - 1, ca)])
    if i < n - 1:  # spring i (twist alpha[i+1], index i) pulls node i on towards node i+1
        t += ca.spring_k[i] * x[i] + ca.spring_c[i] * (x[omega_index(i + 1, ca)] - wi)
    for j in range(ca.absorber_node.shape[0]):
        if ca.absorber_node[j] == i:
            t += absorber_torque(j, x, ca)
    return t


@njit(cache=True)
def applied_torque_gradient(i, x, ca, g):
    """d applied_torque(i) / dx, written into ``g`` (length n_states)."""
    for k in range(g.shape[0]):
        g[k] = 0.0
    n = ca.node_J.shape[0]
    iw = omega_index(i, ca)
    g[iw] -= ca.node_d[i]
    if i == 0 and ca.drive_kind[0] == DRIVE_PI:
        g[iw] -= ca.drive_par[DR_K_P]
        g[drive_index(ca)] += ca.drive_par[DR_K_I]
        if ca.drive_par[DR_TAU_REF] > 0.0:
            g[drive_index(ca) + 1] += ca.drive_par[DR_K_P]
    if i > 0:
        g[i - 1] -= ca.spring_k[i - 1]
        g[iw] -= ca.spring_c[i - 1]
        g[omega_index(i - 1, ca)] += ca.spring_c[i - 1]
    if i < n - 1:
        g[i] += ca.spring_k[i]
        g[omega_index(i + 1, ca)] += ca.spring_c[i]
        g[iw] -= ca.spring_c[i]
    for j in range(ca.absorber_node.shape[0]):
        if ca.absorber_node[j] == i:
            ia = absorber_index(j, ca)
            p = ca.absorber_par[j]
            g[ia] += p[AB_K_LIN] + 3.0 * p[AB_K_NL] * x[ia] * x[ia]
            g[ia + 1] += p[AB_C]
            g[iw] -= p[AB_C]


# -- friction ---------------------------------------------------------------------------------------------------
@njit(cache=True)
def static_limit(c, ca):
    """Largest torque contact c holds while stuck: T_s (for stribeck also its level at zero speed)."""
    return ca.contact_par[c, CT_T_S]


@njit(cache=True)
def slip_friction(c, sign, w, ca):
    """Friction torque of contact c slipping in direction ``sign`` (+1/-1) at speed ``w`` (it opposes the
    motion: the node gets minus this).

    sign * T_level(|w|) + b w: the viscous part is b w rather than sign b |w| so that the field of a slip mode
    extends smoothly a little past w = 0 (Runge-Kutta stages of a step overshooting the event stay accurate);
    this is also how drillnes._kernels writes it."""
    p = ca.contact_par   # indexed [c, col]: a row view would cost a reference count per call
    level = p[c, CT_T_C]
    if ca.contact_law[c] == LAW_STRIBECK:
        r = abs(w) / p[c, CT_OMEGA_S]
        decay = np.exp(-(r ** p[c, CT_DELTA])) if r > 0.0 else 1.0
        level += (p[c, CT_T_S] - p[c, CT_T_C]) * decay
    return sign * level + p[c, CT_B] * w


@njit(cache=True)
def slip_friction_slope(c, sign, w, ca):
    """d slip_friction / dw. The Stribeck term's slope is 0 at w = 0 (delta > 1)."""
    p = ca.contact_par[c]
    slope = p[CT_B]
    if ca.contact_law[c] == LAW_STRIBECK:
        r = abs(w) / p[CT_OMEGA_S]
        if r > 0.0:
            dl = p[CT_DELTA]
            d_level = -(p[CT_T_S] - p[CT_T_C]) * np.exp(-(r ** dl)) * dl * r ** (dl - 1.0) / p[CT_OMEGA_S]
            slope += sign * (1.0 if w > 0 else -1.0) * d_level
    return slope


# -- field and Jacobian -----------------------------------------------------------------------------------------
@njit(cache=True)
def chain_rhs(x, modes, ca, out):
    """The vector field for the given contact modes; ``out`` has length n_states."""
    n = ca.node_J.shape[0]
    for i in range(1, n):
        out[i - 1] = x[omega_index(i, ca)] - x[omega_index(i - 1, ca)]
    for i in range(n):
        iw = omega_index(i, ca)
        c = ca.node_contact[i]
        if c >= 0 and modes[c] == STICK:
            out[iw] = 0.0
            continue
        t = applied_torque(i, x, ca)
        if c >= 0:
            t -= slip_friction(c, float(modes[c]), x[iw], ca)
        out[iw] = t / ca.node_J[i]
    for j in range(ca.absorber_node.shape[0]):
        ia = absorber_index(j, ca)
        out[ia] = x[ia + 1] - x[omega_index(ca.absorber_node[j], ca)]
        out[ia + 1] = -absorber_torque(j, x, ca) / ca.absorber_par[j, AB_J]
    if ca.drive_kind[0] == DRIVE_PI:
        idr = drive_index(ca)
        out[idr] = drive_reference(x, ca) - x[omega_index(0, ca)]
        if ca.drive_par[DR_TAU_REF] > 0.0:
            out[idr + 1] = (ca.drive_par[DR_OMEGA_REF] - x[idr + 1]) / ca.drive_par[DR_TAU_REF]


@njit(cache=True)
def chain_jacobian(x, modes, ca, a):
    """Analytic Jacobian d chain_rhs / dx in the given modes, into ``a`` (n_states x n_states). A stuck
    node's speed row is zero."""
    m = a.shape[0]
    for r in range(m):
        for k in range(m):
            a[r, k] = 0.0
    n = ca.node_J.shape[0]
    for i in range(1, n):
        a[i - 1, omega_index(i, ca)] = 1.0
        a[i - 1, omega_index(i - 1, ca)] = -1.0
    for i in range(n):
        iw = omega_index(i, ca)
        c = ca.node_contact[i]
        if c >= 0 and modes[c] == STICK:
            continue
        row = a[iw]
        applied_torque_gradient(i, x, ca, row)
        if c >= 0:
            row[iw] -= slip_friction_slope(c, float(modes[c]), x[iw], ca)
        inv = 1.0 / ca.node_J[i]
        for k in range(m):
            row[k] *= inv
    for j in range(ca.absorber_node.shape[0]):
        ia = absorber_index(j, ca)
        iw = omega_index(ca.absorber_node[j], ca)
        p = ca.absorber_par[j]
        a[ia, ia + 1] = 1.0
        a[ia, iw] = -1.0
        ja = p[AB_J]
        a[ia + 1, ia] = -(p[AB_K_LIN] + 3.0 * p[AB_K_NL] * x[ia] * x[ia]) / ja
        a[ia + 1, ia + 1] = -p[AB_C] / ja
        a[ia + 1, iw] = p[AB_C] / ja
    if ca.drive_kind[0] == DRIVE_PI:
        idr = drive_index(ca)
        a[idr, omega_index(0, ca)] = -1.0
        if ca.drive_par[DR_TAU_REF] > 0.0:
            a[idr, idr + 1] = 1.0
            a[idr + 1, idr + 1] = -1.0 / ca.drive_par[DR_TAU_REF]


# -- events -----------------------------------------------------------------------------------------------------
@njit(cache=True)
def event_value(c, mode, x, ca):
    """Positive inside contact c's current mode; its zero is the switching event: the speed reaching zero in
    slip (mode * omega), |T_app| reaching the static limit in stick (T_s (1 + STICK_MARGIN) - |T_app|)."""
    i = ca.contact_node[c]
    if mode == STICK:
        return static_limit(c, ca) * (1.0 + STICK_MARGIN) - abs(applied_torque(i, x, ca))
    return mode * x[omega_index(i, ca)]


@njit(cache=True)
def event_gradient(c, mode, x, ca, g):
    """d event_value / dx for contact c in its current mode, into ``g`` (length n_states)."""
    i = ca.contact_node[c]
    if mode != STICK:
        for k in range(g.shape[0]):
            g[k] = 0.0
        g[omega_index(i, ca)] = mode
        return
    applied_torque_gradient(i, x, ca, g)
    sgn = -1.0 if applied_torque(i, x, ca) > 0 else 1.0   # d(T_s - |T|) = -sgn(T) dT
    for k in range(g.shape[0]):
        g[k] *= sgn

"""The compiled vector field of a torsional chain, its Jacobian and its stick/slip event functions.

Generic numba loops over the packed parts, for any number of nodes and absorbers. Every kernel takes the chain
as the two arrays of :meth:`drillnes.physics.chain.Chain.packed`, ``fpar`` (float64) and ``ipar`` (int64), and
reads its tables by the offsets in the ``ipar`` header (the IP_* layout documented in
:mod:`drillnes.physics.chain`, which also defines the state layout). Two plain arrays cross the boundary
between compiled functions for almost nothing; a named tuple of a dozen arrays cost a reference count per array
at every call, which made the field 2.4x slower than the hand-written kernel it replaced.

Contact modes: ``modes[c]`` for contact c (contacts numbered in node order, see ``contact_node``) is +1 (slip,
omega > 0), -1 (slip, omega < 0) or 0 (stuck). A stuck node keeps omega_i = 0: its contact torque equals the
applied torque, so d omega_i / dt = 0 (and its speed row of the Jacobian is zero). A node without a contact
always moves freely.

The torques are written once: :func:`applied_torque` (everything acting on a node except its own contact) and
its derivative :func:`applied_torque_gradient`; the field, the Jacobian and the event functions are built from
them and from the friction law (:func:`slip_friction`, :func:`slip_friction_slope`).
"""

import numpy as np
import numpy.typing as npt
from numba import njit

from .chain import (
    AB_C,
    AB_J,
    AB_K_LIN,
    AB_K_NL,
    CT_B,
    CT_DELTA,
    CT_OMEGA_S,
    CT_T_C,
    CT_T_S,
    DR_IMPEDANCE,
    DR_INV_IMPEDANCE,
    DR_K_I,
    DR_K_M,
    DR_K_P,
    DR_OMEGA_REF,
    DR_TAU_HP,
    DR_TAU_REF,
    DR_TORQUE,
    DR_U,
    DRIVE_IMPEDANCE,
    DRIVE_PI,
    DRIVE_TORQUE,
    DRIVE_VOLTAGE,
    IP_ABSORBER_NODE,
    IP_ABSORBER_PAR,
    IP_CONTACT_LAW,
    IP_CONTACT_NODE,
    IP_CONTACT_PAR,
    IP_DRIVE_KIND,
    IP_DRIVE_PAR,
    IP_N_ABSORBERS,
    IP_N_CONTACTS,
    IP_N_NODES,
    IP_NODE_CONTACT,
    IP_NODE_D,
    IP_NODE_J,
    IP_SPRING_C,
    IP_SPRING_K,
    LAW_STRIBECK,
    N_AB_PAR,
    N_CT_PAR,
)

STICK, SLIP_POS, SLIP_NEG = 0, 1, -1
# Relative margin on the static limit, used for both the stick decision (mode_at_zero_speed) and the stick-exit
# event. The same margin on both sides makes them consistent, so a node resting where |T_app| = T_s to rounding (a
# pseudo-equilibrium on the boundary of the stuck set) sticks instead of chattering between modes.
STICK_MARGIN = 1e-10


# -- layout (plain ints: n nodes, na absorbers) -----------------------------------------------------------------
@njit(cache=True)
def omega_index(i: int, n: int) -> int:
    return n - 1 + i


@njit(cache=True)
def absorber_index(j: int, n: int) -> int:
    """Index of alpha_a[j]; omega_a[j] follows it."""
    return 2 * n - 1 + 2 * j


@njit(cache=True)
def drive_index(n: int, na: int) -> int:
    """Index of the first drive state (the loop's integrator z; the lagged reference r follows it, then the
    impedance loop's torque mean m)."""
    return 2 * n - 1 + 2 * na


@njit(cache=True, inline="always")
def speed_loop(ipar: npt.NDArray[np.int64]) -> bool:
    """Whether the drive is a speed loop (pi, impedance), with the integrator state z."""
    return ipar[IP_DRIVE_KIND] == DRIVE_PI or ipar[IP_DRIVE_KIND] == DRIVE_IMPEDANCE  # type: ignore[no-any-return]  # numpy types array elements as Any


@njit(cache=True, inline="always")
def has_lag(fpar: npt.NDArray[np.float64], ipar: npt.NDArray[np.int64]) -> bool:
    """Whether the speed loop's reference is a lagged state r (tau_ref > 0)."""
    return fpar[ipar[IP_DRIVE_PAR] + DR_TAU_REF] > 0.0  # type: ignore[no-any-return]  # numpy types array elements as Any


@njit(cache=True)
def n_drive_states(fpar: npt.NDArray[np.float64], ipar: npt.NDArray[np.int64]) -> int:
    if not speed_loop(ipar):
        return 0
    return 1 + (1 if has_lag(fpar, ipar) else 0) + (1 if ipar[IP_DRIVE_KIND] == DRIVE_IMPEDANCE else 0)


@njit(cache=True)
def n_states(fpar: npt.NDArray[np.float64], ipar: npt.NDArray[np.int64]) -> int:
    """Number of model states (the layout of drillnes.physics.chain)."""
    n = ipar[IP_N_NODES]
    return 2 * n - 1 + 2 * ipar[IP_N_ABSORBERS] + n_drive_states(fpar, ipar)  # type: ignore[no-any-return]  # numpy types array elements as Any


# -- torques ----------------------------------------------------------------------------------------------------
# Reference counts: every array passed to a compiled function is incref'd / decref'd (atomic, ~5 ns each) unless
# LLVM's refcount pruning removes the pair, which it does not around a call inside a loop whose body holds other
# refcount operations. So the kernels that take (x, fpar, ipar) are inlined (inline="always"), and inside their
# loops they call only helpers of scalars (spring_torque, absorber_law, friction_law) or an inlined
# kernel without such calls in a loop (applied_torque, slip_friction). Keep it so, and measure with
# benchmarks/bench_chain_field.py after removing its cache (numba does not recompile a cached caller when
# field.py changes).
@njit(cache=True)
def spring_torque(k: float, c: float, twist: float, rel_speed: float) -> float:
    """Torque of a spring (stiffness k, damper c) at the given twist and relative speed [N m]."""
    return k * twist + c * rel_speed


@njit(cache=True)
def absorber_law(k_lin: float, k_nl: float, c: float, a: float, rel_speed: float) -> float:
    """Torque of an absorber at relative angle ``a`` and relative speed [N m]: k_lin a + k_nl a^3 + c rel."""
    return k_lin * a + k_nl * a * a * a + c * rel_speed


@njit(cache=True, inline="always")
def top_string_torque(x: npt.NDArray[np.float64], fpar: npt.NDArray[np.float64], ipar: npt.NDArray[np.int64]) -> float:
    """The torque the string's first spring puts on the top, tau_s = -(k_0 alpha[1] + c_0 (omega_1 - omega_0))
    [N m]: what a torque sub under the top drive measures (positive while the drive winds the string up)."""
    n = ipar[IP_N_NODES]
    return -spring_torque(
        fpar[ipar[IP_SPRING_K]], fpar[ipar[IP_SPRING_C]], x[0], x[omega_index(1, n)] - x[omega_index(0, n)]
    )


@njit(cache=True, inline="always")
def speed_error(x: npt.NDArray[np.float64], fpar: npt.NDArray[np.float64], ipar: npt.NDArray[np.int64]) -> float:
    """The speed loop's error e [rad/s] (loop_error): r - omega_0 (pi); r - (tau_s - m) / Z - omega_0 (impedance)."""
    d = ipar[IP_DRIVE_PAR]
    n = ipar[IP_N_NODES]
    idr = drive_index(n, ipar[IP_N_ABSORBERS])
    lag = has_lag(fpar, ipar)
    ref = x[idr + 1] if lag else fpar[d + DR_OMEGA_REF]  # the lagged or the set reference
    # Branch-free from here (a branch for the impedance loop made the loops that inline drive_torque 1.6x
    # slower): a PI loop reads z in place of the torque mean and weighs it by inv_impedance = 0.
    mean = idr + (2 if lag else 1) * (1 if ipar[IP_DRIVE_KIND] == DRIVE_IMPEDANCE else 0)
    return loop_error(
        ref,
        x[omega_index(0, n)],
        fpar[ipar[IP_SPRING_K]],
        fpar[ipar[IP_SPRING_C]],
        x[0],
        x[omega_index(1, n)],
        x[mean],
        fpar[d + DR_INV_IMPEDANCE],
    )


@njit(cache=True, inline="always")
def add_speed_error_gradient(
    x: npt.NDArray[np.float64],
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    scale: float,
    g: npt.NDArray[np.float64],
) -> None:
    """g += scale * d speed_error / dx (speed_error is affine in x)."""
    d = ipar[IP_DRIVE_PAR]
    n = ipar[IP_N_NODES]
    idr = drive_index(n, ipar[IP_N_ABSORBERS])
    lag = has_lag(fpar, ipar)
    w0 = omega_index(0, n)
    g[w0] -= scale
    if lag:
        g[idr + 1] += scale
    if ipar[IP_DRIVE_KIND] == DRIVE_IMPEDANCE:
        s = scale / fpar[d + DR_IMPEDANCE]
        k0 = fpar[ipar[IP_SPRING_K]]
        c0 = fpar[ipar[IP_SPRING_C]]
        g[0] += s * k0
        g[omega_index(1, n)] += s * c0
        g[w0] -= s * c0
        g[idr + (2 if lag else 1)] += s


@njit(cache=True, inline="always")
def speed_error_rate(v: npt.NDArray[np.float64], fpar: npt.NDArray[np.float64], ipar: npt.NDArray[np.int64]) -> float:
    """d speed_error / dt along v = dx/dt (speed_error is affine: loop_error of the rates, the set reference's
    and the spring's constant parts dropped). Branch-free, as speed_error."""
    d = ipar[IP_DRIVE_PAR]
    n = ipar[IP_N_NODES]
    idr = drive_index(n, ipar[IP_N_ABSORBERS])
    lag = has_lag(fpar, ipar)
    mean = idr + (2 if lag else 1) * (1 if ipar[IP_DRIVE_KIND] == DRIVE_IMPEDANCE else 0)
    return loop_error(
        v[idr + 1] if lag else 0.0,
        v[omega_index(0, n)],
        fpar[ipar[IP_SPRING_K]],
        fpar[ipar[IP_SPRING_C]],
        v[0],
        v[omega_index(1, n)],
        v[mean],
        fpar[d + DR_INV_IMPEDANCE],
    )


@njit(cache=True)
def loop_error(
    ref: float, w0: float, k0: float, c0: float, alpha0: float, w1: float, torque_mean: float, inv_impedance: float
) -> float:
    """The speed loop's error e [rad/s]: ref - w0 - (tau_s - m) / Z, with tau_s = -(k0 alpha0 + c0 (w1 - w0)) the
    first spring's torque on the top and inv_impedance = 1 / Z (0 for a PI loop: e = ref - w0)."""
    string = -spring_torque(k0, c0, alpha0, w1 - w0)
    return ref - w0 - (string - torque_mean) * inv_impedance


@njit(cache=True)
def loop_torque(k_p: float, k_i: float, error: float, z: float) -> float:
    """Torque of a speed loop: k_p e + k_i z [N m]."""
    return k_p * error + k_i * z


@njit(cache=True, inline="always")
def drive_torque(x: npt.NDArray[np.float64], fpar: npt.NDArray[np.float64], ipar: npt.NDArray[np.int64]) -> float:
    """Torque of the drive on node 0 [N m]: k_m u, the set torque, or a speed loop's k_p e + k_i z with e its
    error (loop_error)."""
    kind = ipar[IP_DRIVE_KIND]
    d = ipar[IP_DRIVE_PAR]
    if kind == DRIVE_VOLTAGE:
        return fpar[d + DR_K_M] * fpar[d + DR_U]  # type: ignore[no-any-return]  # numpy types array elements as Any
    if kind == DRIVE_TORQUE:
        return fpar[d + DR_TORQUE]  # type: ignore[no-any-return]  # numpy types array elements as Any
    return loop_torque(
        fpar[d + DR_K_P],
        fpar[d + DR_K_I],
        speed_error(x, fpar, ipar),
        x[drive_index(ipar[IP_N_NODES], ipar[IP_N_ABSORBERS])],
    )


@njit(cache=True)
def drive_torque_series(
    y: npt.NDArray[np.float64], fpar: npt.NDArray[np.float64], ipar: npt.NDArray[np.int64], out: npt.NDArray[np.float64]
) -> None:
    """The drive's torque [N m] at every column of the states ``y`` (n_states, T), into ``out`` (T,)."""
    x = np.empty(y.shape[0])
    for k in range(y.shape[1]):
        for i in range(y.shape[0]):
            x[i] = y[i, k]
        out[k] = drive_torque(x, fpar, ipar)


@njit(cache=True, inline="always")
def applied_torque(
    i: int, x: npt.NDArray[np.float64], fpar: npt.NDArray[np.float64], ipar: npt.NDArray[np.int64]
) -> float:
    """Torque on node i from everything but its own friction contact [N m]: drive (node 0), springs and their
    dampers on either side, damping to ground, absorbers. The stick test compares it with T_s."""
    n = ipar[IP_N_NODES]
    sk = ipar[IP_SPRING_K]
    sc = ipar[IP_SPRING_C]
    wi = x[omega_index(i, n)]
    t = -fpar[ipar[IP_NODE_D] + i] * wi
    if i == 0:
        t += drive_torque(x, fpar, ipar)
    if i > 0:  # spring i-1 (twist alpha[i], index i-1) pulls node i back towards node i-1
        t -= spring_torque(fpar[sk + i - 1], fpar[sc + i - 1], x[i - 1], wi - x[omega_index(i - 1, n)])
    if i < n - 1:  # spring i (twist alpha[i+1], index i) pulls node i on towards node i+1
        t += spring_torque(fpar[sk + i], fpar[sc + i], x[i], x[omega_index(i + 1, n)] - wi)
    an = ipar[IP_ABSORBER_NODE]
    ap = ipar[IP_ABSORBER_PAR]
    for j in range(ipar[IP_N_ABSORBERS]):
        if ipar[an + j] == i:
            q = ap + N_AB_PAR * j
            ia = absorber_index(j, n)
            t += absorber_law(fpar[q + AB_K_LIN], fpar[q + AB_K_NL], fpar[q + AB_C], x[ia], x[ia + 1] - wi)
    return t  # type: ignore[no-any-return]  # numpy types array elements as Any


@njit(cache=True, inline="always")
def applied_torque_gradient(
    i: int,
    x: npt.NDArray[np.float64],
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    g: npt.NDArray[np.float64],
) -> None:
    """d applied_torque(i) / dx, written into ``g`` (length n_states)."""
    for k in range(g.shape[0]):
        g[k] = 0.0
    n = ipar[IP_N_NODES]
    na = ipar[IP_N_ABSORBERS]
    sk = ipar[IP_SPRING_K]
    sc = ipar[IP_SPRING_C]
    iw = omega_index(i, n)
    g[iw] -= fpar[ipar[IP_NODE_D] + i]
    if i == 0 and speed_loop(ipar):
        d = ipar[IP_DRIVE_PAR]
        add_speed_error_gradient(x, fpar, ipar, fpar[d + DR_K_P], g)
        g[drive_index(n, na)] += fpar[d + DR_K_I]
    if i > 0:
        g[i - 1] -= fpar[sk + i - 1]
        g[iw] -= fpar[sc + i - 1]
        g[omega_index(i - 1, n)] += fpar[sc + i - 1]
    if i < n - 1:
        g[i] += fpar[sk + i]
        g[omega_index(i + 1, n)] += fpar[sc + i]
        g[iw] -= fpar[sc + i]
    an = ipar[IP_ABSORBER_NODE]
    for j in range(na):
        if ipar[an + j] == i:
            ia = absorber_index(j, n)
            q = ipar[IP_ABSORBER_PAR] + N_AB_PAR * j
            g[ia] += fpar[q + AB_K_LIN] + 3.0 * fpar[q + AB_K_NL] * x[ia] * x[ia]
            g[ia + 1] += fpar[q + AB_C]
            g[iw] -= fpar[q + AB_C]


# -- friction ---------------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def static_limit(c: int, fpar: npt.NDArray[np.float64], ipar: npt.NDArray[np.int64]) -> float:
    """Largest torque contact c holds while stuck: T_s (for stribeck also its level at zero speed)."""
    return fpar[ipar[IP_CONTACT_PAR] + N_CT_PAR * c + CT_T_S]  # type: ignore[no-any-return]  # numpy types array elements as Any


@njit(cache=True)
def friction_law(
    law: int, t_s: float, t_c: float, omega_s: float, delta: float, b: float, sign: float, w: float
) -> float:
    """sign * T_level(|w|) + b w for the law code and parameters of a contact (see slip_friction)."""
    level = t_c
    if law == LAW_STRIBECK:
        r = abs(w) / omega_s
        decay = np.exp(-(r**delta)) if r > 0.0 else 1.0
        level += (t_s - t_c) * decay
    return sign * level + b * w


@njit(cache=True)
def friction_law_slope(
    law: int, t_s: float, t_c: float, omega_s: float, delta: float, b: float, sign: float, w: float
) -> float:
    """d friction_law / dw. The Stribeck term's slope is 0 at w = 0 (delta > 1)."""
    slope = b
    if law == LAW_STRIBECK:
        r = abs(w) / omega_s
        if r > 0.0:
            d_level = -(t_s - t_c) * np.exp(-(r**delta)) * delta * r ** (delta - 1.0) / omega_s
            slope += sign * (1.0 if w > 0 else -1.0) * d_level
    return slope


@njit(cache=True)
def friction_law_array(
    law: int,
    t_s: float,
    t_c: float,
    omega_s: float,
    delta: float,
    b: float,
    sign: float,
    w: npt.NDArray[np.float64],
    slope: bool,
    out: npt.NDArray[np.float64],
) -> None:
    """friction_law (or, with ``slope``, friction_law_slope) at every speed of ``w``, into ``out`` (for
    evaluations over many speeds from Python: the static balance, plots)."""
    for i in range(w.shape[0]):
        if slope:
            out[i] = friction_law_slope(law, t_s, t_c, omega_s, delta, b, sign, w[i])
        else:
            out[i] = friction_law(law, t_s, t_c, omega_s, delta, b, sign, w[i])


@njit(cache=True, inline="always")
def slip_friction(c: int, sign: float, w: float, fpar: npt.NDArray[np.float64], ipar: npt.NDArray[np.int64]) -> float:
    """Friction torque of contact c slipping in direction ``sign`` (+1/-1) at speed ``w`` (it opposes the
    motion: the node gets minus this).

    sign * T_level(|w|) + b w: the viscous part is b w rather than sign b |w| so that the field of a slip mode
    extends smoothly a little past w = 0 (Runge-Kutta stages of a step overshooting the event stay accurate).
    The Stribeck term is C^2 at w = 0 for delta > 2."""
    q = ipar[IP_CONTACT_PAR] + N_CT_PAR * c
    return friction_law(
        ipar[ipar[IP_CONTACT_LAW] + c],
        fpar[q + CT_T_S],
        fpar[q + CT_T_C],
        fpar[q + CT_OMEGA_S],
        fpar[q + CT_DELTA],
        fpar[q + CT_B],
        sign,
        w,
    )


@njit(cache=True, inline="always")
def slip_friction_slope(
    c: int, sign: float, w: float, fpar: npt.NDArray[np.float64], ipar: npt.NDArray[np.int64]
) -> float:
    """d slip_friction / dw (friction_law_slope of contact c)."""
    q = ipar[IP_CONTACT_PAR] + N_CT_PAR * c
    return friction_law_slope(
        ipar[ipar[IP_CONTACT_LAW] + c],
        fpar[q + CT_T_S],
        fpar[q + CT_T_C],
        fpar[q + CT_OMEGA_S],
        fpar[q + CT_DELTA],
        fpar[q + CT_B],
        sign,
        w,
    )


@njit(cache=True, inline="always")
def applied_torque_rate(
    i: int,
    x: npt.NDArray[np.float64],
    v: npt.NDArray[np.float64],
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
) -> float:
    """d applied_torque(i) / dt along v = dx/dt: the gradient of applied_torque_gradient dotted with v, summed
    over the node's neighbours only (O(1) per node, whatever the chain's length)."""
    n = ipar[IP_N_NODES]
    sk = ipar[IP_SPRING_K]
    sc = ipar[IP_SPRING_C]
    iw = omega_index(i, n)
    r = -fpar[ipar[IP_NODE_D] + i] * v[iw]
    if i == 0 and speed_loop(ipar):
        d = ipar[IP_DRIVE_PAR]
        r += (
            fpar[d + DR_K_P] * speed_error_rate(v, fpar, ipar)
            + fpar[d + DR_K_I] * v[drive_index(n, ipar[IP_N_ABSORBERS])]
        )
    if i > 0:
        r -= spring_torque(fpar[sk + i - 1], fpar[sc + i - 1], v[i - 1], v[iw] - v[omega_index(i - 1, n)])
    if i < n - 1:
        r += spring_torque(fpar[sk + i], fpar[sc + i], v[i], v[omega_index(i + 1, n)] - v[iw])
    an = ipar[IP_ABSORBER_NODE]
    ap = ipar[IP_ABSORBER_PAR]
    for j in range(ipar[IP_N_ABSORBERS]):
        if ipar[an + j] == i:
            q = ap + N_AB_PAR * j
            ia = absorber_index(j, n)
            a = x[ia]
            r += (fpar[q + AB_K_LIN] + 3.0 * fpar[q + AB_K_NL] * a * a) * v[ia] + fpar[q + AB_C] * (v[ia + 1] - v[iw])
    return r  # type: ignore[no-any-return]  # numpy types array elements as Any


@njit(cache=True)
def switch_law(
    law: int,
    t_s: float,
    t_c: float,
    omega_s: float,
    delta: float,
    b: float,
    w: float,
    t_app: float,
    j: float,
    eta: float,
    push: float,
) -> float:
    """Friction torque of Leine's switch model for the law code and parameters of a contact, at speed ``w`` with
    applied torque ``t_app`` on its node (inertia ``j``): the slip law outside the band |w| <= eta; inside it,
    stick (t_app + j push w, which balances the applied torque and pushes the speed to zero at rate ``push``)
    while |t_app| <= T_s, else transition (T_s sgn(t_app))."""
    if w > eta:
        return friction_law(law, t_s, t_c, omega_s, delta, b, 1.0, w)
    if w < -eta:
        return friction_law(law, t_s, t_c, omega_s, delta, b, -1.0, w)
    if abs(t_app) <= t_s:
        return t_app + j * push * w
    return t_s if t_app > 0 else -t_s


@njit(cache=True, inline="always")
def switch_friction(
    c: int,
    w: float,
    t_app: float,
    j: float,
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    eta: float,
    push: float,
) -> float:
    """Friction torque of contact c in Leine's switch model (switch_law with the contact's law and parameters)."""
    q = ipar[IP_CONTACT_PAR] + N_CT_PAR * c
    return switch_law(
        ipar[ipar[IP_CONTACT_LAW] + c],
        fpar[q + CT_T_S],
        fpar[q + CT_T_C],
        fpar[q + CT_OMEGA_S],
        fpar[q + CT_DELTA],
        fpar[q + CT_B],
        w,
        t_app,
        j,
        eta,
        push,
    )


# -- field and Jacobian -----------------------------------------------------------------------------------------
@njit(cache=True)
def chain_field(
    x: npt.NDArray[np.float64],
    modes: npt.NDArray[np.int64],
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    switch: bool,
    eta: float,
    push: float,
    out: npt.NDArray[np.float64],
) -> None:
    """The vector field in the given contact modes (event-driven), or Leine's switch model (``switch``: modes
    ignored, band half-width ``eta``, stick rate ``push``). Writes out[0:n_states]; ``x`` and ``out`` may be
    longer (an extended state)."""
    n = ipar[IP_N_NODES]
    na = ipar[IP_N_ABSORBERS]
    nc = ipar[IP_NODE_CONTACT]
    nj = ipar[IP_NODE_J]
    for i in range(1, n):
        out[i - 1] = x[omega_index(i, n)] - x[omega_index(i - 1, n)]
    for i in range(n):
        iw = omega_index(i, n)
        c = ipar[nc + i]
        if switch and c >= 0:
            j = fpar[nj + i]
            t = applied_torque(i, x, fpar, ipar)
            out[iw] = (t - switch_friction(c, x[iw], t, j, fpar, ipar, eta, push)) / j
            continue
        if c >= 0 and modes[c] == STICK:
            out[iw] = 0.0
            continue
        f = slip_friction(c, float(modes[c]), x[iw], fpar, ipar) if c >= 0 else 0.0
        out[iw] = (applied_torque(i, x, fpar, ipar) - f) / fpar[nj + i]
    an = ipar[IP_ABSORBER_NODE]
    ap = ipar[IP_ABSORBER_PAR]
    for j in range(na):
        ia = absorber_index(j, n)
        q = ap + N_AB_PAR * j
        rel = x[ia + 1] - x[omega_index(ipar[an + j], n)]
        out[ia] = rel
        out[ia + 1] = -absorber_law(fpar[q + AB_K_LIN], fpar[q + AB_K_NL], fpar[q + AB_C], x[ia], rel) / fpar[q + AB_J]
    if speed_loop(ipar):  # z' = e; with a lag, r' = (omega_ref - r) / tau_ref; impedance: m' = (tau_s - m) / tau_hp
        d = ipar[IP_DRIVE_PAR]
        idr = drive_index(n, na)
        out[idr] = speed_error(x, fpar, ipar)
        lag = has_lag(fpar, ipar)
        if lag:
            out[idr + 1] = (fpar[d + DR_OMEGA_REF] - x[idr + 1]) / fpar[d + DR_TAU_REF]
        if ipar[IP_DRIVE_KIND] == DRIVE_IMPEDANCE:
            im = idr + (2 if lag else 1)
            out[im] = (top_string_torque(x, fpar, ipar) - x[im]) / fpar[d + DR_TAU_HP]


@njit(cache=True)
def chain_rhs(
    x: npt.NDArray[np.float64],
    modes: npt.NDArray[np.int64],
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    out: npt.NDArray[np.float64],
) -> None:
    """The event-driven vector field for the given contact modes (chain_field without the switch model)."""
    chain_field(x, modes, fpar, ipar, False, 0.0, 0.0, out)


# -- energy flows -----------------------------------------------------------------------------------------------
# Quadrature layout (the energy integrals an integrator may carry after the state), n_quadratures of them:
#   Q_DRIVE                  work of the drive on node 0, int T_drive omega_0 dt
#   Q_CONTACT + c            dissipation of contact c, int T_f(c) omega dt (zero while stuck)
#   Q_CONTACT + Nc + j       dissipation of absorber j's dashpot, int c (omega_a - omega_node)^2 dt
#   Q_CONTACT + Nc + Na      damping to ground, int sum_i d_i omega_i^2 dt
#   Q_CONTACT + Nc + Na + 1  spring dampers, int sum_i c_i (omega_{i+1} - omega_i)^2 dt
# For the paper's rig the first four are the motor's work, the upper and lower frictions' dissipation and the NES
# dashpot's.
Q_DRIVE, Q_CONTACT = 0, 1


@njit(cache=True)
def n_quadratures(ipar: npt.NDArray[np.int64]) -> int:
    return 3 + ipar[IP_N_CONTACTS] + ipar[IP_N_ABSORBERS]  # type: ignore[no-any-return]  # numpy types array elements as Any


@njit(cache=True, inline="always")
def power_flows(
    x: npt.NDArray[np.float64],
    modes: npt.NDArray[np.int64],
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    switch: bool,
    eta: float,
    push: float,
    out: npt.NDArray[np.float64],
    offset: int,
) -> None:
    """The rates of the quadratures (layout above), into out[offset:offset + n_quadratures]."""
    n = ipar[IP_N_NODES]
    ncon = ipar[IP_N_CONTACTS]
    na = ipar[IP_N_ABSORBERS]
    nj = ipar[IP_NODE_J]
    out[offset + Q_DRIVE] = drive_torque(x, fpar, ipar) * x[omega_index(0, n)]
    cn = ipar[IP_CONTACT_NODE]
    for c in range(ncon):
        i = ipar[cn + c]
        w = x[omega_index(i, n)]
        if switch:
            t = applied_torque(i, x, fpar, ipar)
            out[offset + Q_CONTACT + c] = switch_friction(c, w, t, fpar[nj + i], fpar, ipar, eta, push) * w
        elif modes[c] == STICK:
            out[offset + Q_CONTACT + c] = 0.0
        else:
            out[offset + Q_CONTACT + c] = slip_friction(c, float(modes[c]), w, fpar, ipar) * w
    an = ipar[IP_ABSORBER_NODE]
    ap = ipar[IP_ABSORBER_PAR]
    for j in range(na):
        ia = absorber_index(j, n)
        rel = x[ia + 1] - x[omega_index(ipar[an + j], n)]
        out[offset + Q_CONTACT + ncon + j] = fpar[ap + N_AB_PAR * j + AB_C] * rel * rel
    ground = 0.0
    nd = ipar[IP_NODE_D]
    for i in range(n):
        w = x[omega_index(i, n)]
        ground += fpar[nd + i] * w * w
    springs = 0.0
    sc = ipar[IP_SPRING_C]
    for i in range(n - 1):
        rel = x[omega_index(i + 1, n)] - x[omega_index(i, n)]
        springs += fpar[sc + i] * rel * rel
    out[offset + Q_CONTACT + ncon + na] = ground
    out[offset + Q_CONTACT + ncon + na + 1] = springs


@njit(cache=True)
def chain_jacobian(
    x: npt.NDArray[np.float64],
    modes: npt.NDArray[np.int64],
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    a: npt.NDArray[np.float64],
) -> None:
    """Analytic Jacobian d chain_rhs / dx in the given modes, into ``a`` (n_states x n_states). A stuck
    node's speed row is zero."""
    m = a.shape[0]
    for r in range(m):
        for k in range(m):
            a[r, k] = 0.0
    n = ipar[IP_N_NODES]
    na = ipar[IP_N_ABSORBERS]
    nc = ipar[IP_NODE_CONTACT]
    nj = ipar[IP_NODE_J]
    for i in range(1, n):
        a[i - 1, omega_index(i, n)] = 1.0
        a[i - 1, omega_index(i - 1, n)] = -1.0
    for i in range(n):
        iw = omega_index(i, n)
        c = ipar[nc + i]
        if c >= 0 and modes[c] == STICK:
            continue
        row = a[iw]
        applied_torque_gradient(i, x, fpar, ipar, row)
        if c >= 0:
            row[iw] -= slip_friction_slope(c, float(modes[c]), x[iw], fpar, ipar)
        inv = 1.0 / fpar[nj + i]
        for k in range(m):
            row[k] *= inv
    an = ipar[IP_ABSORBER_NODE]
    for j in range(na):
        ia = absorber_index(j, n)
        iw = omega_index(ipar[an + j], n)
        q = ipar[IP_ABSORBER_PAR] + N_AB_PAR * j
        a[ia, ia + 1] = 1.0
        a[ia, iw] = -1.0
        ja = fpar[q + AB_J]
        a[ia + 1, ia] = -(fpar[q + AB_K_LIN] + 3.0 * fpar[q + AB_K_NL] * x[ia] * x[ia]) / ja
        a[ia + 1, ia + 1] = -fpar[q + AB_C] / ja
        a[ia + 1, iw] = fpar[q + AB_C] / ja
    if speed_loop(ipar):
        d = ipar[IP_DRIVE_PAR]
        idr = drive_index(n, na)
        add_speed_error_gradient(x, fpar, ipar, 1.0, a[idr])
        lag = has_lag(fpar, ipar)
        if lag:
            a[idr + 1, idr + 1] = -1.0 / fpar[d + DR_TAU_REF]
        if ipar[IP_DRIVE_KIND] == DRIVE_IMPEDANCE:
            im = idr + (2 if lag else 1)
            inv = 1.0 / fpar[d + DR_TAU_HP]
            a[im, 0] = -fpar[ipar[IP_SPRING_K]] * inv
            a[im, omega_index(1, n)] = -fpar[ipar[IP_SPRING_C]] * inv
            a[im, omega_index(0, n)] = fpar[ipar[IP_SPRING_C]] * inv
            a[im, im] = -inv


# -- events -----------------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def event_value(
    c: int, mode: int, x: npt.NDArray[np.float64], fpar: npt.NDArray[np.float64], ipar: npt.NDArray[np.int64]
) -> float:
    """Positive inside contact c's current mode; its zero is the switching event: the speed reaching zero in
    slip (mode * omega), |T_app| reaching the static limit in stick (T_s (1 + STICK_MARGIN) - |T_app|)."""
    i = ipar[ipar[IP_CONTACT_NODE] + c]
    if mode == STICK:
        return static_limit(c, fpar, ipar) * (1.0 + STICK_MARGIN) - abs(applied_torque(i, x, fpar, ipar))
    return mode * x[omega_index(i, ipar[IP_N_NODES])]  # type: ignore[no-any-return]  # numpy types array elements as Any


@njit(cache=True, inline="always")
def event_gradient(
    c: int,
    mode: int,
    x: npt.NDArray[np.float64],
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    g: npt.NDArray[np.float64],
) -> None:
    """d event_value / dx for contact c in its current mode, into ``g`` (length n_states)."""
    i = ipar[ipar[IP_CONTACT_NODE] + c]
    if mode != STICK:
        for k in range(g.shape[0]):
            g[k] = 0.0
        g[omega_index(i, ipar[IP_N_NODES])] = mode
        return
    applied_torque_gradient(i, x, fpar, ipar, g)
    sgn = -1.0 if applied_torque(i, x, fpar, ipar) > 0 else 1.0  # d(T_s - |T|) = -sgn(T) dT
    for k in range(g.shape[0]):
        g[k] *= sgn


@njit(cache=True, inline="always")
def event_rate(
    c: int,
    mode: int,
    x: npt.NDArray[np.float64],
    f: npt.NDArray[np.float64],
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
) -> float:
    """d event_value / dt along the field ``f`` at ``x``, for contact c in its current mode."""
    i = ipar[ipar[IP_CONTACT_NODE] + c]
    if mode != STICK:
        return mode * f[omega_index(i, ipar[IP_N_NODES])]  # type: ignore[no-any-return]  # numpy types array elements as Any
    sgn = -1.0 if applied_torque(i, x, fpar, ipar) > 0 else 1.0
    return sgn * applied_torque_rate(i, x, f, fpar, ipar)


@njit(cache=True, inline="always")
def mode_at_zero_speed(
    c: int, x: npt.NDArray[np.float64], fpar: npt.NDArray[np.float64], ipar: npt.NDArray[np.int64]
) -> int:
    """Mode of contact c whose node's speed is zero: stuck if the static friction can hold the applied torque
    (within STICK_MARGIN, as the stick event), else slipping in the direction of the applied torque."""
    t = applied_torque(ipar[ipar[IP_CONTACT_NODE] + c], x, fpar, ipar)
    if abs(t) <= static_limit(c, fpar, ipar) * (1.0 + STICK_MARGIN):
        return STICK
    return SLIP_POS if t > 0 else SLIP_NEG


@njit(cache=True)
def initial_modes(
    x: npt.NDArray[np.float64], fpar: npt.NDArray[np.float64], ipar: npt.NDArray[np.int64], modes: npt.NDArray[np.int64]
) -> None:
    """Contact modes of state ``x``: the sign of each contact node's speed, or mode_at_zero_speed."""
    n = ipar[IP_N_NODES]
    cn = ipar[IP_CONTACT_NODE]
    for c in range(ipar[IP_N_CONTACTS]):
        w = x[omega_index(ipar[cn + c], n)]
        if w > 0:
            modes[c] = SLIP_POS
        elif w < 0:
            modes[c] = SLIP_NEG
        else:
            modes[c] = mode_at_zero_speed(c, x, fpar, ipar)


@njit(cache=True, inline="always")
def switch_mode(
    c: int, x: npt.NDArray[np.float64], fpar: npt.NDArray[np.float64], ipar: npt.NDArray[np.int64], eta: float
) -> int:
    """Mode the switch model reports for contact c: the slip sign outside the band; inside it, stick, or the
    sign of the applied torque (transition)."""
    i = ipar[ipar[IP_CONTACT_NODE] + c]
    w = x[omega_index(i, ipar[IP_N_NODES])]
    if w > eta:
        return SLIP_POS
    if w < -eta:
        return SLIP_NEG
    t = applied_torque(i, x, fpar, ipar)
    if abs(t) <= static_limit(c, fpar, ipar):
        return STICK
    return SLIP_POS if t > 0 else SLIP_NEG

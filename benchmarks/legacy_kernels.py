"""FROZEN COPY, for benchmarks only: drillnes' hand-written kernel of the paper's rig as it was before the general chain
(src/drillnes/_kernels.py at commit f2b0d97), kept so the general kernel (drillnes.solvers.kernel) can be
timed and compared against it in the same run. Not part of the package and not imported by it; do not edit the
kernels (only :func:`parameter_vector` reads today's model, the rig's chain, to fill the old vector).

Compiled kernels: vector fields per friction mode, Leine's switch model, and the Dormand-Prince 5(4)
integrator with exact location of stick/slip events.

The state layout is the rig's (alpha, omega_u, omega_l[, alpha_a, omega_a]; see
:mod:`drillnes.physics.presets`). Every kernel works on an extended state of
``n + N_QUAD`` entries: the ``n`` model states followed by four quadratures used for the energy balance
(motor work, friction dissipation at the upper and the lower disc, NES dashpot dissipation), or on the
``n`` model states alone when the quadratures are not wanted. Quadratures do not enter the step-size control,
so the trajectory is the same either way. For shooting, the extension may instead hold the fundamental
matrix of the variational equations, ``n * n`` entries row-major after the state (``Phi' = A(x, modes) Phi``,
with the saltation matrix applied at every switching event). The length of the state array tells which:
``n``, ``n + N_QUAD`` or ``n + n * n`` (distinct for n = 3 and 5).

Modes of a friction contact: ``SLIP_POS`` (+1, omega > 0), ``SLIP_NEG`` (-1, omega < 0), ``STICK`` (0).
Disc 0 is the upper disc, disc 1 the lower disc.
"""

import numpy as np
from numba import njit

# The flat parameter vector of the old kernel (the P_* layout of the rig's model at f2b0d97).
(
    P_J_U,
    P_K_M,
    P_T_SU,
    P_B_U,
    P_K_THETA,
    P_J_L,
    P_T_SL,
    P_T_CBL,
    P_OMEGA_SL,
    P_DELTA_SL,
    P_B_L,
    P_K_NL,
    P_J_ADD,
    P_C_A,
    P_U_C,
    P_K_LIN,
) = range(16)
N_PARAMS = 16


#: The rig's Table 2 names, in the order of the vector's first 11 entries.
TABLE2_ORDER = ("J_u", "k_m", "T_su", "b_u", "k_theta", "J_l", "T_sl", "T_cbl", "omega_sl", "delta_sl", "b_l")


def parameter_vector(model, u_c):
    """The old kernel's parameter vector of the paper's rig (a chain of drillnes.preset, with at most its one
    NES) at voltage u_c, its values read from the chain by the paper's names."""
    p = np.zeros(N_PARAMS)
    p[:11] = [model.parameter(name) for name in TABLE2_ORDER]
    if model.absorbers:
        p[P_K_NL], p[P_J_ADD], p[P_C_A], p[P_K_LIN] = (model.parameter(k) for k in ("k_nl", "J_add", "c_a", "k_lin"))
    else:
        p[P_J_ADD] = 1.0
    p[P_U_C] = u_c
    return p


STICK, SLIP_POS, SLIP_NEG = 0, 1, -1
UPPER, LOWER = 0, 1
N_QUAD = 4
# Relative margin on the static limit used for both the stick decision and the stick-exit event. The same
# margin on both sides makes them consistent, so a disc resting where |T_app| = T_s to rounding (a
# pseudo-equilibrium on the boundary of the stuck set) sticks instead of chattering between modes.
STICK_MARGIN = 1e-10
Q_MOTOR, Q_FRICTION_U, Q_FRICTION_L, Q_DAMPER = 0, 1, 2, 3

# Kernel exit status.
DONE, BUFFER_FULL, MAX_STEPS, STEP_UNDERFLOW, ZENO, NON_FINITE = 0, 1, 2, 3, 4, 5
# Monitor record kinds.
SECTION, OMEGA_L_MAX, OMEGA_L_MIN = 0, 1, 2
# Kinds of located zeros that are not recorded as monitors: a switching event function g (EVENT); g / theta for
# a mode entered on its surface, g(0) = 0, where the quotient tends to h dg/dt at theta = 0 (EVENT_REL); the
# rate dg/dt, whose zero is an extremum of g (EVENT_RATE).
EVENT, EVENT_REL, EVENT_RATE = 3, 4, 5
# Event flags (bits of the per-event flag record).
F_TANGENTIAL = 1  # grad(g)^T f- vanishes to TANGENTIAL_TOL: the surface was reached tangentially
F_IN_STEP = 2  # g kept its sign at both ends of the step; found from g's minimum inside the step
F_SURFACE_EXIT = 4  # exit of a mode entered on its own surface (zero speed), located through g / theta
F_NO_SALTATION = 8  # grad(g)^T f- is exactly zero: no saltation matrix could be applied
# A switching event is reported tangential when |grad(g)^T f-| <= TANGENTIAL_TOL |grad(g)| |f-|.
TANGENTIAL_TOL = 1e-8
# Counters: steps, rejected steps, rhs evaluations, events, tangential events, events found inside a step
# from an extremum of g, exits of a mode entered on its own surface.
C_STEPS, C_REJECTED, C_RHS, C_EVENTS, C_TANGENTIAL, C_IN_STEP, C_SURFACE_EXIT = range(7)
N_COUNTERS = 7

# Dormand-Prince 5(4) tableau with Shampine's 4th-order dense output (as published; same numbers as in
# Hairer-Norsett-Wanner and in scipy's RK45).
RK_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
RK_A = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [1 / 5, 0.0, 0.0, 0.0, 0.0],
        [3 / 40, 9 / 40, 0.0, 0.0, 0.0],
        [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0],
        [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0],
        [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
    ]
)
RK_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
RK_E = np.array([-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
RK_P = np.array(
    [
        [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
        [0.0, 0.0, 0.0, 0.0],
        [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
        [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
        [0.0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
        [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
        [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
    ]
)


@njit(cache=True)
def applied_torque(disc, x, p, n):
    """Torque on a disc from everything but its own friction [N m]."""
    if disc == UPPER:
        return p[P_K_M] * p[P_U_C] + p[P_K_THETA] * x[0]
    t = -p[P_K_THETA] * x[0]
    if n == 5:
        t += p[P_K_LIN] * x[3] + p[P_K_NL] * x[3] ** 3 + p[P_C_A] * (x[4] - x[2])
    return t


@njit(cache=True)
def static_limit(disc, p):
    """Largest friction torque a stuck disc can hold [N m]: T_su, or T_cl(0) = T_sl."""
    return p[P_T_SU] if disc == UPPER else p[P_T_SL]


@njit(cache=True)
def slip_friction(disc, sign, w, p):
    """Friction torque in slip mode ``sign`` (+1/-1) at speed ``w``.

    The viscous part is written ``b w`` rather than ``sign b |w|`` so the field of each slip mode extends
    smoothly a little past w = 0, which keeps the Runge-Kutta stages accurate in a step that overshoots the
    event. The Stribeck term is C^2 at w = 0 for delta_sl > 2."""
    if disc == UPPER:
        return sign * p[P_T_SU] + p[P_B_U] * w
    r = abs(w) / p[P_OMEGA_SL]
    stribeck = 0.0
    if r > 0.0:
        stribeck = np.exp(-(r ** p[P_DELTA_SL]))
    else:
        stribeck = 1.0
    return sign * (p[P_T_CBL] + (p[P_T_SL] - p[P_T_CBL]) * stribeck) + p[P_B_L] * w


@njit(cache=True)
def _switch_friction(disc, w, t_app, j, p, eta, push):
    """Leine's switch model: slip outside |w| <= eta; inside, stick (friction balances the applied torque
    and the speed is pushed to zero at rate ``push``) if |T_app| <= T_s, else transition (friction T_s
    sgn(T_app))."""
    if w > eta:
        return slip_friction(disc, 1.0, w, p)
    if w < -eta:
        return slip_friction(disc, -1.0, w, p)
    ts = static_limit(disc, p)
    if abs(t_app) <= ts:
        return t_app + j * push * w
    return ts if t_app > 0 else -ts


@njit(cache=True)
def switch_mode(disc, x, p, n, eta):
    """Mode reported by the switch model for a disc: slip sign outside the band; stick, or the sign of the
    applied torque (transition), inside it."""
    w = x[1 + disc]
    if w > eta:
        return SLIP_POS
    if w < -eta:
        return SLIP_NEG
    t = applied_torque(disc, x, p, n)
    if abs(t) <= static_limit(disc, p):
        return STICK
    return SLIP_POS if t > 0 else SLIP_NEG


@njit(cache=True)
def rhs(x, modes, p, n, switch, eta, push, out):
    """Extended vector field (model states, then quadratures) for the given disc modes, or the switch model."""
    wu = x[1]
    wl = x[2]
    tu = applied_torque(UPPER, x, p, n)
    tl = applied_torque(LOWER, x, p, n)
    ju = p[P_J_U]
    jl = p[P_J_L]
    if switch:
        fu = _switch_friction(UPPER, wu, tu, ju, p, eta, push)
        fl = _switch_friction(LOWER, wl, tl, jl, p, eta, push)
    else:
        fu = tu if modes[0] == STICK else slip_friction(UPPER, float(modes[0]), wu, p)
        fl = tl if modes[1] == STICK else slip_friction(LOWER, float(modes[1]), wl, p)
    out[0] = wl - wu
    out[1] = 0.0 if (not switch and modes[0] == STICK) else (tu - fu) / ju
    out[2] = 0.0 if (not switch and modes[1] == STICK) else (tl - fl) / jl
    damper = 0.0
    if n == 5:
        rel = x[4] - wl
        torque = p[P_K_LIN] * x[3] + p[P_K_NL] * x[3] ** 3 + p[P_C_A] * rel
        out[3] = rel
        out[4] = -torque / p[P_J_ADD]
        damper = p[P_C_A] * rel * rel
    if out.shape[0] == n + N_QUAD:
        out[n + Q_MOTOR] = p[P_K_M] * p[P_U_C] * wu
        out[n + Q_FRICTION_U] = fu * wu
        out[n + Q_FRICTION_L] = fl * wl
        out[n + Q_DAMPER] = damper
    elif out.shape[0] == n + n * n:
        a = np.empty((n, n))
        mode_jacobian(x, modes, p, n, a)
        for i in range(n):
            for j in range(n):
                acc = 0.0
                for kk in range(n):
                    acc += a[i, kk] * x[n + kk * n + j]
                out[n + i * n + j] = acc


@njit(cache=True)
def mode_jacobian(x, modes, p, n, a):
    """Jacobian of the event-driven vector field in the given modes (model states only). A stuck disc's
    speed row is zero. Not for the switch model."""
    for i in range(n):
        for j in range(n):
            a[i, j] = 0.0
    a[0, 1] = -1.0
    a[0, 2] = 1.0
    ju, jl = p[P_J_U], p[P_J_L]
    if modes[0] != STICK:
        a[1, 0] = p[P_K_THETA] / ju
        a[1, 1] = -p[P_B_U] / ju
    if modes[1] != STICK:
        w = x[2]
        r = abs(w) / p[P_OMEGA_SL]
        dstribeck = 0.0
        if r > 0.0:
            dl = p[P_DELTA_SL]
            dstribeck = -(p[P_T_SL] - p[P_T_CBL]) * np.exp(-(r**dl)) * dl * r ** (dl - 1.0) / p[P_OMEGA_SL]
            dstribeck *= modes[1] * (1.0 if w > 0 else -1.0)
        a[2, 0] = -p[P_K_THETA] / jl
        a[2, 2] = -(dstribeck + p[P_B_L]) / jl
        if n == 5:
            a[2, 2] -= p[P_C_A] / jl
            a[2, 3] = (p[P_K_LIN] + 3.0 * p[P_K_NL] * x[3] ** 2) / jl
            a[2, 4] = p[P_C_A] / jl
    if n == 5:
        ja = p[P_J_ADD]
        a[3, 2] = -1.0
        a[3, 4] = 1.0
        a[4, 2] = p[P_C_A] / ja
        a[4, 3] = -(p[P_K_LIN] + 3.0 * p[P_K_NL] * x[3] ** 2) / ja
        a[4, 4] = -p[P_C_A] / ja


@njit(cache=True)
def event_gradient(disc, mode, x, p, n, g):
    """Gradient of event_value for the disc in its current mode (model states only)."""
    for i in range(n):
        g[i] = 0.0
    if mode != STICK:
        g[1 + disc] = mode
        return
    sgn = -1.0 if applied_torque(disc, x, p, n) > 0 else 1.0  # d(T_s - |T|) = -sgn(T) dT
    if disc == UPPER:
        g[0] = sgn * p[P_K_THETA]
    else:
        g[0] = -sgn * p[P_K_THETA]
        if n == 5:
            g[2] = -sgn * p[P_C_A]
            g[3] = sgn * (p[P_K_LIN] + 3.0 * p[P_K_NL] * x[3] ** 2)
            g[4] = sgn * p[P_C_A]


@njit(cache=True)
def event_rate(disc, mode, x, f, p, n):
    """Time derivative of event_value along the field ``f`` at ``x`` (for the disc in its current mode)."""
    if mode != STICK:
        return mode * f[1 + disc]
    sgn = -1.0 if applied_torque(disc, x, p, n) > 0 else 1.0
    if disc == UPPER:
        return sgn * p[P_K_THETA] * f[0]
    dt = -p[P_K_THETA] * f[0]
    if n == 5:
        dt += (p[P_K_LIN] + 3.0 * p[P_K_NL] * x[3] ** 2) * f[3] + p[P_C_A] * (f[4] - f[2])
    return sgn * dt


@njit(cache=True)
def apply_saltation(x, n, f_minus, f_plus, grad):
    """Phi <- S Phi with S = I + (f+ - f-) grad^T / (grad^T f-), the jump of the fundamental matrix
    (stored after the state) across a switching surface crossed from field f- to f+. Returns False (and
    leaves Phi alone) where grad^T f- = 0: a tangential crossing has no saltation matrix."""
    den = 0.0
    for i in range(n):
        den += grad[i] * f_minus[i]
    if den == 0.0:
        return False
    row = np.empty(n)
    for j in range(n):
        acc = 0.0
        for i in range(n):
            acc += grad[i] * x[n + i * n + j]
        row[j] = acc / den
    for i in range(n):
        df = f_plus[i] - f_minus[i]
        if df != 0.0:
            for j in range(n):
                x[n + i * n + j] += df * row[j]
    return True


@njit(cache=True)
def mode_at_zero_speed(disc, x, p, n):
    """Mode of a disc whose speed is zero: stick if the static friction can hold it, else slip in the
    direction of the applied torque."""
    t = applied_torque(disc, x, p, n)
    if abs(t) <= static_limit(disc, p) * (1.0 + STICK_MARGIN):
        return STICK
    return SLIP_POS if t > 0 else SLIP_NEG


@njit(cache=True)
def initial_modes(x, p, n, modes):
    for d in range(2):
        w = x[1 + d]
        if w > 0:
            modes[d] = SLIP_POS
        elif w < 0:
            modes[d] = SLIP_NEG
        else:
            modes[d] = mode_at_zero_speed(d, x, p, n)


@njit(cache=True)
def event_value(disc, mode, x, p, n):
    """Positive inside the current mode; its zero is the switching event (speed reaching zero in slip,
    |T_app| reaching T_s in stick)."""
    if mode == STICK:
        return static_limit(disc, p) * (1.0 + STICK_MARGIN) - abs(applied_torque(disc, x, p, n))
    return mode * x[1 + disc]


@njit(cache=True)
def _dopri_step(x, h, k, p, n, m, modes, switch, eta, push, xnew, err, tmp):
    """One Dormand-Prince step; ``k[0]`` holds f(x) on entry, ``k[6]`` holds f(xnew) on exit."""
    for s in range(1, 6):
        for i in range(m):
            acc = 0.0
            for j in range(s):
                acc += RK_A[s, j] * k[j, i]
            tmp[i] = x[i] + h * acc
        rhs(tmp, modes, p, n, switch, eta, push, k[s])
    for i in range(m):
        acc = 0.0
        for j in range(6):
            acc += RK_B[j] * k[j, i]
        xnew[i] = x[i] + h * acc
    rhs(xnew, modes, p, n, switch, eta, push, k[6])
    for i in range(m):
        acc = 0.0
        for j in range(7):
            acc += RK_E[j] * k[j, i]
        err[i] = h * acc


@njit(cache=True)
def _dense(x, h, k, theta, m, out):
    q0 = theta * (RK_P[0, 0] + theta * (RK_P[0, 1] + theta * (RK_P[0, 2] + theta * RK_P[0, 3])))
    q2 = theta * theta * (RK_P[2, 1] + theta * (RK_P[2, 2] + theta * RK_P[2, 3]))
    q3 = theta * theta * (RK_P[3, 1] + theta * (RK_P[3, 2] + theta * RK_P[3, 3]))
    q4 = theta * theta * (RK_P[4, 1] + theta * (RK_P[4, 2] + theta * RK_P[4, 3]))
    q5 = theta * theta * (RK_P[5, 1] + theta * (RK_P[5, 2] + theta * RK_P[5, 3]))
    q6 = theta * theta * (RK_P[6, 1] + theta * (RK_P[6, 2] + theta * RK_P[6, 3]))
    for i in range(m):
        out[i] = x[i] + h * (k[0, i] * q0 + k[2, i] * q2 + k[3, i] * q3 + k[4, i] * q4 + k[5, i] * q5 + k[6, i] * q6)


@njit(cache=True)
def _error_norm(x, xnew, err, n, rtol, atol):
    acc = 0.0
    for i in range(n):
        sc = atol + rtol * max(abs(x[i]), abs(xnew[i]))
        acc += (err[i] / sc) ** 2
    return np.sqrt(acc / n)


@njit(cache=True)
def _scalar(kind, disc, x, p, n, modes, switch, eta, push, level, fd):
    """The scalar functions whose zeros are located: a disc's switching event (EVENT), the Poincare
    section omega_l - level (SECTION), or d omega_l / dt (extrema)."""
    if kind == EVENT or kind == EVENT_REL:
        return event_value(disc, modes[disc], x, p, n)
    if kind == SECTION:
        return x[2] - level
    rhs(x, modes, p, n, switch, eta, push, fd)
    if kind == EVENT_RATE:
        return event_rate(disc, modes[disc], x, fd, p, n)
    return fd[2]


@njit(cache=True)
def _illinois(kind, disc, x, h, k, m, p, n, modes, switch, eta, push, level, hi, g0, g1, xd, fd, lo=0.0):
    """Illinois regula falsi for the sign change of ``_scalar`` on [lo, hi] (in units of the step) along the
    dense output. Returns the final bracket (a, b): b lies on the side of g1's sign, past the zero. With
    ``kind == EVENT_REL`` the function is g(theta) / theta (lo = 0, g(0) = 0, g0 = h dg/dt at 0), which has the
    sign of g inside the step but does not vanish at its start."""
    a, b = lo, hi
    ga, gb = g0, g1
    side = 0
    for _ in range(100):
        if b - a <= 4e-16:
            break
        c = b - gb * (b - a) / (gb - ga)
        if not (a < c < b):
            c = 0.5 * (a + b)
        _dense(x, h, k, c, m, xd)
        gc = _scalar(kind, disc, xd, p, n, modes, switch, eta, push, level, fd)
        if kind == EVENT_REL:
            gc /= c
        if (gc > 0) == (ga > 0):
            a, ga = c, gc
            if side == 1:
                gb *= 0.5
            side = 1
        else:
            b, gb = c, gc
            if side == -1:
                ga *= 0.5
            side = -1
        if gc == 0.0:
            break
    return a, b


@njit(cache=True)
def _initial_step(x, f0, p, n, m, modes, switch, eta, push, rtol, atol, span, tmp, f1):
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        sc = atol + rtol * abs(x[i])
        d0 += (x[i] / sc) ** 2
        d1 += (f0[i] / sc) ** 2
    d0 = np.sqrt(d0 / n)
    d1 = np.sqrt(d1 / n)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, span)
    for i in range(m):
        tmp[i] = x[i] + h0 * f0[i]
    rhs(tmp, modes, p, n, switch, eta, push, f1)
    d2 = 0.0
    for i in range(n):
        sc = atol + rtol * abs(x[i])
        d2 += ((f1[i] - f0[i]) / sc) ** 2
    d2 = np.sqrt(d2 / n) / h0
    if max(d1, d2) <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** 0.2
    return min(100 * h0, h1, span)


@njit(cache=True)
def _locate_event(d, x, xnew, h, k, m, p, n, modes, xd, fd):
    """Where disc ``d`` leaves its mode inside the accepted step [x, xnew] (``k`` its stages, ``k[6]`` the
    field at xnew): (theta, flag) with theta in [0, 1] on the far side of the surface, or (-1, 0) for none.

    * g > 0 at the start and g < 0 at the end: the sign change, by Illinois.
    * g > 0 at both ends but dg/dt < 0 at the start and > 0 at the end (grazing inside the step, e.g. a shallow
      dip of a speed through zero): g's minimum is located (zero of dg/dt); if g is negative there, the event
      lies between the start and the minimum (flag F_IN_STEP).
    * g = 0 at the start (a slip mode entered at zero speed, g = mode * omega): g / theta, which tends to
      h dg/dt > 0 at theta = 0, is used instead of g, so an exit after an arbitrarily short excursion into the
      mode is found exactly (flag F_SURFACE_EXIT). mode_at_zero_speed guarantees dg/dt >= T_s STICK_MARGIN / J
      > 0 for such a mode. A stuck disc exactly on its limit, g = 0, with dg/dt < 0 leaves at once; with
      dg/dt = 0 (the stick boundary reached tangentially) it leaves at once unless g turns positive first."""
    mode = modes[d]
    g0 = event_value(d, mode, x, p, n)
    g1 = event_value(d, mode, xnew, p, n)
    if g0 > 0.0:
        if g1 < 0.0:
            th = _illinois(EVENT, d, x, h, k, m, p, n, modes, False, 0.0, 0.0, 0.0, 1.0, g0, g1, xd, fd)[1]
            return th, 0
        r0 = event_rate(d, mode, x, k[0], p, n)
        r1 = event_rate(d, mode, xnew, k[6], p, n)
        if r0 < 0.0 and r1 > 0.0:
            ta, tb = _illinois(EVENT_RATE, d, x, h, k, m, p, n, modes, False, 0.0, 0.0, 0.0, 1.0, r0, r1, xd, fd)
            tm = 0.5 * (ta + tb)
            _dense(x, h, k, tm, m, xd)
            gm = event_value(d, mode, xd, p, n)
            if gm < 0.0:
                th = _illinois(EVENT, d, x, h, k, m, p, n, modes, False, 0.0, 0.0, 0.0, tm, g0, gm, xd, fd)[1]
                return th, F_IN_STEP
        return -1.0, 0
    if g0 == 0.0:
        r0 = h * event_rate(d, mode, x, k[0], p, n)
        if r0 < 0.0:
            return 0.0, 0
        if r0 == 0.0:
            # Tangential at the start (dg/dt = 0 exactly): g may first turn positive inside the step (the mode
            # is kept) before it crosses; otherwise the exit is immediate.
            if g1 >= 0.0:
                return -1.0, 0
            for j in range(1, 16):
                _dense(x, h, k, j / 16.0, m, xd)
                gj = event_value(d, mode, xd, p, n)
                if gj > 0.0:
                    th = _illinois(
                        EVENT, d, x, h, k, m, p, n, modes, False, 0.0, 0.0, 0.0, 1.0, gj, g1, xd, fd, j / 16.0
                    )[1]
                    return th, 0
            return 0.0, 0
        if g1 < 0.0:
            th = _illinois(EVENT_REL, d, x, h, k, m, p, n, modes, False, 0.0, 0.0, 0.0, 1.0, r0, g1, xd, fd)[1]
            return th, F_SURFACE_EXIT
        return -1.0, 0
    # Outside its mode at the start (not reached by the kernel's own mode choices): leave it at once.
    return (0.0, 0) if g1 < 0.0 else (-1.0, 0)


@njit(cache=True)
def integrate_kernel(
    p,
    n,
    switch,
    eta,
    push,
    x,
    modes,
    t,
    t_end,
    h,
    h_max,
    rtol,
    atol,
    max_steps,
    t_eval,
    i_eval,
    out_y,
    out_modes,
    ev_t,
    ev_disc,
    ev_from,
    ev_to,
    ev_x,
    ev_flag,
    ev_cos,
    i_ev,
    mon_t,
    mon_kind,
    mon_x,
    i_mon,
    section_level,
    counters,
):
    """Integrate from ``t`` to ``t_end``, resumable.

    ``x`` (the model state, or the extended state with quadratures or the fundamental matrix) and ``modes``
    are updated in place. ``counters`` (N_COUNTERS entries, indices C_*) count steps, rejected steps, rhs
    evaluations, events, tangential events, events found inside a step from an extremum of the event function,
    and exits of a mode entered on its own surface. Dense samples are written at ``t_eval[i_eval:]``; events
    (time, disc, old and new mode, state, F_* flags, cosine between grad(g) and the arriving field; NaN for the
    switch model) and monitor records (Poincare crossings omega_l = section_level upward, extrema of
    omega_l) into their buffers. Returns (status, t, h, i_eval, i_ev, i_mon). With BUFFER_FULL the caller
    enlarges the buffers and calls again with the returned t and h."""
    m = x.shape[0]
    k = np.empty((7, m))
    xnew = np.empty(m)
    err = np.empty(m)
    tmp = np.empty(m)
    xd = np.empty(m)
    fd = np.empty(m)
    variational = m == n + n * n
    grad = np.empty(n)
    f_minus = np.empty(n)
    f_plus = np.empty(n)
    n_eval = t_eval.shape[0]
    ev_cap = ev_t.shape[0]
    mon_cap = mon_t.shape[0]

    while i_eval < n_eval and t_eval[i_eval] <= t:
        out_y[i_eval, :] = x
        out_modes[i_eval, 0] = modes[0]
        out_modes[i_eval, 1] = modes[1]
        i_eval += 1

    rhs(x, modes, p, n, switch, eta, push, k[0])
    counters[C_RHS] += 1
    if h <= 0.0:
        h = _initial_step(x, k[0], p, n, m, modes, switch, eta, push, rtol, atol, t_end - t, tmp, fd)
        counters[C_RHS] += 1
    h = min(h, h_max)
    zeno_t0 = t
    zeno_count = 0
    eps = 2.220446049250313e-16

    while t < t_end:
        if ev_cap - i_ev < 4 or mon_cap - i_mon < 8:
            return BUFFER_FULL, t, h, i_eval, i_ev, i_mon
        if counters[C_STEPS] >= max_steps:
            return MAX_STEPS, t, h, i_eval, i_ev, i_mon
        if h < 16 * eps * max(1.0, abs(t)):
            return STEP_UNDERFLOW, t, h, i_eval, i_ev, i_mon
        last = t + h >= t_end
        h_try = t_end - t if last else h
        _dopri_step(x, h_try, k, p, n, m, modes, switch, eta, push, xnew, err, tmp)
        counters[C_RHS] += 6
        errn = _error_norm(x, xnew, err, n, rtol, atol)
        if not np.isfinite(errn):
            counters[C_REJECTED] += 1
            h = 0.2 * h_try
            if h < 16 * eps * max(1.0, abs(t)):
                return NON_FINITE, t, h, i_eval, i_ev, i_mon
            continue
        if errn > 1.0:
            counters[C_REJECTED] += 1
            h = h_try * max(0.2, 0.9 * errn**-0.2)
            continue
        counters[C_STEPS] += 1

        # Earliest switching event inside the accepted step.
        theta_end = 1.0
        event_disc = -1
        event_flag = 0
        if not switch:
            for d in range(2):
                th, fl = _locate_event(d, x, xnew, h_try, k, m, p, n, modes, xd, fd)
                if th >= 0.0 and (th < theta_end or event_disc < 0):
                    theta_end = th
                    event_disc = d
                    event_flag = fl
        if event_disc >= 0:
            _dense(x, h_try, k, theta_end, m, xnew)
            t_new = t + theta_end * h_try
        else:
            t_new = t_end if last else t + h_try

        # Dense samples on (t, t_new].
        while i_eval < n_eval and t_eval[i_eval] <= t_new:
            th = (t_eval[i_eval] - t) / h_try
            _dense(x, h_try, k, th, m, xd)
            out_y[i_eval, :] = xd
            if switch:
                out_modes[i_eval, 0] = switch_mode(UPPER, xd, p, n, eta)
                out_modes[i_eval, 1] = switch_mode(LOWER, xd, p, n, eta)
            else:
                out_modes[i_eval, 0] = modes[0]
                out_modes[i_eval, 1] = modes[1]
            i_eval += 1

        # Monitors on [t, t_new]: Poincare section omega_l = level (upward) and extrema of omega_l.
        if theta_end > 0.0:
            s0 = x[2] - section_level
            s1 = xnew[2] - section_level
            if s0 < 0.0 and s1 >= 0.0:
                ta, tb = _illinois(
                    SECTION, 0, x, h_try, k, m, p, n, modes, switch, eta, push, section_level, theta_end, s0, s1, xd, fd
                )
                th = 0.5 * (ta + tb)
                _dense(x, h_try, k, th, m, xd)
                mon_t[i_mon] = t + th * h_try
                mon_kind[i_mon] = SECTION
                mon_x[i_mon, :] = xd
                i_mon += 1
            a0 = k[0, 2]
            if event_disc >= 0:
                rhs(xnew, modes, p, n, switch, eta, push, fd)
                counters[C_RHS] += 1
                a1 = fd[2]
            else:
                a1 = k[6, 2]
            if (a0 > 0.0 and a1 <= 0.0) or (a0 < 0.0 and a1 >= 0.0):
                ta, tb = _illinois(
                    OMEGA_L_MAX, 0, x, h_try, k, m, p, n, modes, switch, eta, push, 0.0, theta_end, a0, a1, xd, fd
                )
                th = 0.5 * (ta + tb)
                _dense(x, h_try, k, th, m, xd)
                if not switch or abs(xd[2]) > eta:
                    mon_t[i_mon] = t + th * h_try
                    mon_kind[i_mon] = OMEGA_L_MAX if a0 > 0.0 else OMEGA_L_MIN
                    mon_x[i_mon, :] = xd
                    i_mon += 1

        t = t_new
        for i in range(m):
            x[i] = xnew[i]

        if event_disc >= 0:
            # Apply the event, and any simultaneous one at the other disc.
            for d in (event_disc, 1 - event_disc):
                if d != event_disc:
                    # Simultaneous only if the other disc is outside its mode too, or on its surface and
                    # leaving it (not a mode it entered on its surface and is moving into).
                    gd = event_value(d, modes[d], x, p, n)
                    if gd > 0.0:
                        continue
                    if gd == 0.0:
                        rhs(x, modes, p, n, False, 0.0, 0.0, f_minus)
                        if event_rate(d, modes[d], x, f_minus, p, n) > 0.0:
                            continue
                old = modes[d]
                flag = event_flag if d == event_disc else 0
                event_gradient(d, old, x, p, n, grad)
                if old == STICK:
                    new = SLIP_POS if applied_torque(d, x, p, n) > 0 else SLIP_NEG
                else:
                    x[1 + d] = 0.0
                    new = mode_at_zero_speed(d, x, p, n)
                rhs(x, modes, p, n, False, 0.0, 0.0, f_minus)
                # Transversality of the crossing: cosine between grad(g) and the field it arrives with.
                den = 0.0
                gg = 0.0
                ff = 0.0
                for i in range(n):
                    den += grad[i] * f_minus[i]
                    gg += grad[i] * grad[i]
                    ff += f_minus[i] * f_minus[i]
                cosine = den / np.sqrt(gg * ff) if gg * ff > 0.0 else 0.0
                if abs(cosine) <= TANGENTIAL_TOL:
                    flag |= F_TANGENTIAL
                    counters[C_TANGENTIAL] += 1
                if flag & F_IN_STEP:
                    counters[C_IN_STEP] += 1
                if flag & F_SURFACE_EXIT:
                    counters[C_SURFACE_EXIT] += 1
                modes[d] = new
                if variational:
                    rhs(x, modes, p, n, False, 0.0, 0.0, f_plus)
                    if not apply_saltation(x, n, f_minus, f_plus, grad):
                        flag |= F_NO_SALTATION
                ev_t[i_ev] = t
                ev_disc[i_ev] = d
                ev_from[i_ev] = old
                ev_to[i_ev] = new
                ev_x[i_ev, :] = x
                ev_flag[i_ev] = flag
                ev_cos[i_ev] = cosine
                i_ev += 1
                counters[C_EVENTS] += 1
            if t - zeno_t0 > 1e-9 * max(1.0, abs(t)):
                zeno_t0 = t
                zeno_count = 0
            else:
                zeno_count += 1
                if zeno_count > 200:
                    return ZENO, t, h, i_eval, i_ev, i_mon
            rhs(x, modes, p, n, switch, eta, push, k[0])
            counters[C_RHS] += 1
        else:
            if switch:
                for d in range(2):
                    new = switch_mode(d, x, p, n, eta)
                    if new != modes[d]:
                        ev_t[i_ev] = t
                        ev_disc[i_ev] = d
                        ev_from[i_ev] = modes[d]
                        ev_to[i_ev] = new
                        ev_x[i_ev, :] = x
                        ev_flag[i_ev] = 0
                        ev_cos[i_ev] = np.nan
                        i_ev += 1
                        counters[C_EVENTS] += 1
                        modes[d] = new
            for i in range(m):
                k[0, i] = k[6, i]
        factor = 10.0 if errn == 0.0 else min(10.0, max(0.2, 0.9 * errn**-0.2))
        h = min(h_try * factor, h_max)
    return DONE, t, h, i_eval, i_ev, i_mon


@njit(cache=True)
def rhs_model(x, modes, p, n, out):
    """Model vector field in given modes, without quadratures; ``out`` has length n (for Python callers)."""
    full = np.empty(n + N_QUAD)
    xe = np.zeros(n + N_QUAD)
    xe[:n] = x[:n]
    rhs(xe, modes, p, n, False, 0.0, 0.0, full)
    out[:] = full[:n]


def run(model, u_c, t_end, rtol=1e-9, atol=1e-11):
    """Integrate from rest to t_end with no samples and no quadratures; returns (final state, steps, rhs evals)."""
    n = model.n_states
    p = parameter_vector(model, u_c)
    x = np.zeros(n)
    modes = np.zeros(2, dtype=np.int64)
    initial_modes(x, p, n, modes)
    cap = 4096
    counters = np.zeros(N_COUNTERS, dtype=np.int64)
    status, *_ = integrate_kernel(
        p,
        n,
        False,
        1e-5,
        100.0,
        x,
        modes,
        0.0,
        t_end,
        0.0,
        np.inf,
        rtol,
        atol,
        20_000_000,
        np.empty(0),
        0,
        np.empty((0, n)),
        np.empty((0, 2), dtype=np.int8),
        np.empty(cap),
        np.empty(cap, dtype=np.int8),
        np.empty(cap, dtype=np.int8),
        np.empty(cap, dtype=np.int8),
        np.empty((cap, n)),
        np.zeros(cap, dtype=np.int8),
        np.empty(cap),
        0,
        np.empty(cap),
        np.empty(cap, dtype=np.int8),
        np.empty((cap, n)),
        0,
        np.inf,
        counters,
    )
    assert status == DONE
    return x, int(counters[C_STEPS]), int(counters[C_RHS])

"""The compiled integration kernel: Dormand-Prince 5(4) on each smooth mode of a torsional chain, with exact
location of every contact's stick/slip events, or Leine's switch model.

It knows the model only through the functions of the chain's topology (:mod:`drillnes.physics.codegen`, over
:mod:`drillnes.physics.field`) and the packed chain (``fpar``, ``ipar``); the solver settings come as one typed
record (:class:`KernelSettings`), the output buffers as another (:class:`Buffers`), and where the integration
stands as a third (:class:`Cursor`), so a call is resumable.

Extended state (``KernelSettings.extension``, explicit): ``EXT_NONE`` the n model states; ``EXT_QUADRATURES``
the states followed by the energy quadratures of ``field.power_flows``; ``EXT_VARIATIONAL`` the states followed
by the fundamental matrix of the variational equations (n * n, row-major; Phi' = A(x, modes) Phi, and the
saltation matrix applied at every switching event). Neither extension enters the step-size control, so the
trajectory is the same whatever the extension.

Contact modes: ``field.SLIP_POS`` (+1), ``field.SLIP_NEG`` (-1), ``field.STICK`` (0), one per contact.
"""

from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt
from numba import njit

from ..physics import codegen as G
from ..physics import field as F
from ..physics.chain import IP_CONTACT_NODE, IP_N_CONTACTS, IP_N_NODES
from ..physics.codegen import NO_REFCOUNTS, Topology
from ..physics.roots import illinois_narrowed, illinois_point
from .dopri5 import ERROR_EXPONENT, ORDER, RK_A, RK_B, RK_E, dense, dense_bounds, error_norm

# Reference counts. numba counts references to every array a compiled function takes or slices (an atomic
# increment and decrement each), and its pruning pass leaves most of them in a loop that calls functions: they
# took half the time of a stick-slip run (perf, benchmarks/bench_orbit.py). The step loop allocates nothing, so
# it and every helper it calls are compiled without reference counting (NO_REFCOUNTS; numba refuses to compile
# such a function if it allocates). ``integrate`` alone keeps it: it allocates the work arrays, which stay alive
# while it runs the loop (_integrate).

EXT_NONE, EXT_QUADRATURES, EXT_VARIATIONAL = 0, 1, 2
# Exit status. PAUSED: the first accepted step to reach the pause time ended there (not shortened to it), so a
# run resumed from the returned cursor takes the very steps of an uninterrupted one.
DONE, BUFFER_FULL, MAX_STEPS, STEP_UNDERFLOW, ZENO, NON_FINITE, PAUSED = 0, 1, 2, 3, 4, 5, 6
# Monitor record kinds: upward crossings of the Poincare section (monitored speed = section_level), maxima and
# minima of the monitored speed.
SECTION, SPEED_MAX, SPEED_MIN = 0, 1, 2
# Kinds of located zeros that are not recorded: a switching event function g (EVENT); g / theta for a mode
# entered on its surface, g(0) = 0, where the quotient tends to h dg/dt at theta = 0 (EVENT_REL); the rate
# dg/dt, whose zero is an extremum of g (EVENT_RATE).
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
# Zeno guard: more than ZENO_EVENTS events without the time advancing by 1e-9 (relative) stops the run.
ZENO_EVENTS = 200


class KernelSettings(NamedTuple):
    """Everything the kernel needs besides the model, the state and the buffers (all scalars)."""

    switch: bool  # Leine's switch model instead of exact events
    eta: float  # switch model: band half-width [rad/s]
    push: float  # switch model: stick rate [1/s]
    rtol: float
    atol: float
    h_max: float  # largest step [s]
    max_steps: int
    extension: int  # EXT_*
    monitor_index: int  # state index of the monitored speed (sections and extrema): the bit's speed
    section_level: float  # Poincare section: monitored speed = section_level, crossed upwards
    topology: Topology  # the chain's topology, which selects the field compiled for it (physics.codegen)


class Buffers(NamedTuple):
    """Where the kernel writes: samples at ``t_eval`` (state and modes), events (time, contact, old and new
    mode, extended state after it, F_* flags, cosine between grad(g) and the arriving field; NaN for the switch
    model's band crossings), monitor records (time, kind, extended state), and the C_* counters."""

    t_eval: npt.NDArray[np.float64]  # (S,)
    out_y: npt.NDArray[np.float64]  # (S, m)
    out_modes: npt.NDArray[np.int8]  # (S, Nc)
    ev_t: npt.NDArray[np.float64]  # (E,)
    ev_contact: npt.NDArray[np.int64]  # (E,)
    ev_from: npt.NDArray[np.int8]  # (E,)
    ev_to: npt.NDArray[np.int8]  # (E,)
    ev_x: npt.NDArray[np.float64]  # (E, m)
    ev_flag: npt.NDArray[np.int8]  # (E,)
    ev_cos: npt.NDArray[np.float64]  # (E,)
    mon_t: npt.NDArray[np.float64]  # (R,)
    mon_kind: npt.NDArray[np.int8]  # (R,)
    mon_x: npt.NDArray[np.float64]  # (R, m)
    counters: npt.NDArray[np.int64]  # (N_COUNTERS,)


class Cursor(NamedTuple):
    """Where a (resumable) integration stands: time, next step size (0: choose one), and how much of each
    buffer is filled."""

    t: float
    h: float
    i_eval: int
    i_ev: int
    i_mon: int


# What the kernels return to Python: plain tuples of the fields of a Cursor or Buffers, rebuilt by the caller
# (``Cursor(*fields)``). numba hands a NamedTuple back by calling its class, which is Python code: a signal
# pending from the compiled run has its handler run there, and numba's boxing, not checking for the
# KeyboardInterrupt raised, then calls a null pointer (a segfault on Ctrl-C).
CursorFields = tuple[float, float, int, int, int]


@njit(cache=True, **NO_REFCOUNTS)
def extension_rhs(
    x: npt.NDArray[np.float64],
    modes: npt.NDArray[np.int64],
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    s: KernelSettings,
    n: int,
    jac: npt.NDArray[np.float64],
    out: npt.NDArray[np.float64],
) -> None:
    """The field of the extension (``s.extension``) into out[n:], at the extended state ``x``; ``jac`` is an
    (n, n) work array for the variational equations."""
    if s.extension == EXT_QUADRATURES:
        G.power_flows(s.topology, x, modes, fpar, ipar, s.switch, s.eta, s.push, out, n)
    elif s.extension == EXT_VARIATIONAL:
        G.chain_jacobian(s.topology, x, modes, fpar, ipar, jac)
        for i in range(n):
            for j in range(n):
                acc = 0.0
                for kk in range(n):
                    acc += jac[i, kk] * x[n + kk * n + j]
                out[n + i * n + j] = acc


@njit(cache=True, **NO_REFCOUNTS)
def extended_rhs(
    x: npt.NDArray[np.float64],
    modes: npt.NDArray[np.int64],
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    s: KernelSettings,
    n: int,
    jac: npt.NDArray[np.float64],
    out: npt.NDArray[np.float64],
) -> None:
    """The field of the extended state: the model states, then the extension of ``s.extension``."""
    G.chain_field(s.topology, x, modes, fpar, ipar, s.switch, s.eta, s.push, out)
    if s.extension != EXT_NONE:
        extension_rhs(x, modes, fpar, ipar, s, n, jac, out)


@njit(cache=True, **NO_REFCOUNTS)
def apply_saltation(
    x: npt.NDArray[np.float64],
    n: int,
    f_minus: npt.NDArray[np.float64],
    f_plus: npt.NDArray[np.float64],
    grad: npt.NDArray[np.float64],
    row: npt.NDArray[np.float64],
) -> bool:
    """Phi <- S Phi with S = I + (f+ - f-) grad^T / (grad^T f-), the jump of the fundamental matrix (stored
    after the state) across a switching surface crossed from field f- to f+. Returns False (and leaves Phi
    alone) where grad^T f- = 0: a tangential crossing has no saltation matrix. ``row`` is work space (n)."""
    den = 0.0
    for i in range(n):
        den += grad[i] * f_minus[i]
    if den == 0.0:
        return False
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


@njit(cache=True, **NO_REFCOUNTS)
def _step(
    x: npt.NDArray[np.float64],
    h: float,
    k: npt.NDArray[np.float64],
    modes: npt.NDArray[np.int64],
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    s: KernelSettings,
    n: int,
    m: int,
    jac: npt.NDArray[np.float64],
    xnew: npt.NDArray[np.float64],
    err: npt.NDArray[np.float64],
    tmp: npt.NDArray[np.float64],
) -> None:
    """One Dormand-Prince step; ``k[0]`` holds f(x) on entry, ``k[6]`` holds f(xnew) on exit (FSAL). With an
    extension (quadratures or the variational equations), its field is evaluated at each stage point too."""
    for st in range(1, 7):
        if st < 6:
            for i in range(m):
                acc = 0.0
                for j in range(st):
                    acc += RK_A[st, j] * k[j, i]
                tmp[i] = x[i] + h * acc
        else:
            for i in range(m):
                acc = 0.0
                for j in range(6):
                    acc += RK_B[j] * k[j, i]
                xnew[i] = x[i] + h * acc
                tmp[i] = xnew[i]
        G.chain_field(s.topology, tmp, modes, fpar, ipar, s.switch, s.eta, s.push, k[st])
        if s.extension != EXT_NONE:
            extension_rhs(tmp, modes, fpar, ipar, s, n, jac, k[st])
    for i in range(m):
        acc = 0.0
        for j in range(7):
            acc += RK_E[j] * k[j, i]
        err[i] = h * acc


@njit(cache=True, **NO_REFCOUNTS)
def _scalar(
    kind: int,
    c: int,
    x: npt.NDArray[np.float64],
    modes: npt.NDArray[np.int64],
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    s: KernelSettings,
    fd: npt.NDArray[np.float64],
) -> float:
    """The scalar functions whose zeros are located: contact c's switching event (EVENT, EVENT_REL) or its
    rate (EVENT_RATE), the Poincare section (SECTION), or the rate of the monitored speed (extrema)."""
    if kind == EVENT or kind == EVENT_REL:
        return G.event_value(s.topology, c, modes[c], x, fpar, ipar)
    if kind == SECTION:
        return x[s.monitor_index] - s.section_level  # type: ignore[no-any-return]  # numpy: x[i] is Any
    G.chain_field(s.topology, x, modes, fpar, ipar, s.switch, s.eta, s.push, fd)
    if kind == EVENT_RATE:
        return G.event_rate(s.topology, c, modes[c], x, fd, fpar, ipar)
    return fd[s.monitor_index]  # type: ignore[no-any-return]  # numpy types fd[i] as Any


@njit(cache=True, **NO_REFCOUNTS)
def _illinois(
    kind: int,
    c: int,
    x: npt.NDArray[np.float64],
    h: float,
    k: npt.NDArray[np.float64],
    m: int,
    modes: npt.NDArray[np.int64],
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    s: KernelSettings,
    hi: float,
    g0: float,
    g1: float,
    xd: npt.NDArray[np.float64],
    fd: npt.NDArray[np.float64],
    lo: float = 0.0,
) -> tuple[float, float]:
    """Illinois regula falsi (:mod:`drillnes.physics.roots`) for the sign change of ``_scalar`` on [lo, hi] (in
    units of the step) along the dense output. Returns the final bracket (a, b): b lies on the side of g1's
    sign, past the zero. With ``kind == EVENT_REL`` the function is g(theta) / theta (lo = 0, g(0) = 0,
    g0 = h dg/dt at 0), which has the sign of g inside the step but does not vanish at its start."""
    a, b = lo, hi
    ga, gb = g0, g1
    side = 0
    for _ in range(100):
        if b - a <= 4e-16:
            break
        cc = illinois_point(a, ga, b, gb)
        dense(x, h, k, cc, m, xd)
        gc = _scalar(kind, c, xd, modes, fpar, ipar, s, fd)
        if kind == EVENT_REL:
            gc /= cc
        a, ga, b, gb, side = illinois_narrowed(a, ga, b, gb, side, cc, gc)
        if gc == 0.0:
            break
    return a, b


@njit(cache=True, **NO_REFCOUNTS)
def _initial_step(
    x: npt.NDArray[np.float64],
    f0: npt.NDArray[np.float64],
    modes: npt.NDArray[np.int64],
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    s: KernelSettings,
    n: int,
    m: int,
    jac: npt.NDArray[np.float64],
    span: float,
    tmp: npt.NDArray[np.float64],
    f1: npt.NDArray[np.float64],
) -> float:
    """Hairer-Norsett-Wanner's starting step (II.4), as scipy's select_initial_step."""
    rtol, atol = s.rtol, s.atol
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        sc = atol + rtol * abs(x[i])
        d0 += (x[i] / sc) ** 2
        d1 += (f0[i] / sc) ** 2
    d0 = np.sqrt(d0 / n)
    d1 = np.sqrt(d1 / n)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    if not h0 > 0.0:
        # The field overflows its error scale (d1 = inf): no step fits, and the caller's test of the step size
        # ends the run (STEP_UNDERFLOW) instead of a division by zero here.
        return 0.0
    h0 = min(h0, span)
    for i in range(m):
        tmp[i] = x[i] + h0 * f0[i]
    extended_rhs(tmp, modes, fpar, ipar, s, n, jac, f1)
    d2 = 0.0
    for i in range(n):
        sc = atol + rtol * abs(x[i])
        d2 += ((f1[i] - f0[i]) / sc) ** 2
    d2 = np.sqrt(d2 / n) / h0
    if max(d1, d2) <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / ORDER)
    return min(100 * h0, h1, span)


@njit(cache=True, **NO_REFCOUNTS)
def _locate_event(
    c: int,
    x: npt.NDArray[np.float64],
    xnew: npt.NDArray[np.float64],
    h: float,
    k: npt.NDArray[np.float64],
    m: int,
    modes: npt.NDArray[np.int64],
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    s: KernelSettings,
    xd: npt.NDArray[np.float64],
    fd: npt.NDArray[np.float64],
) -> tuple[float, int]:
    """Where contact ``c`` leaves its mode inside the accepted step [x, xnew] (``k`` its stages, ``k[6]`` the
    field at xnew): (theta, flag) with theta in [0, 1] on the far side of the surface, or (-1, 0) for none.

    * g > 0 at the start and g < 0 at the end: the sign change, by Illinois.
    * g > 0 at both ends but dg/dt < 0 at the start and > 0 at the end (grazing inside the step, e.g. a shallow
      dip of a speed through zero): g's minimum is located (zero of dg/dt); if g is negative there, the event
      lies between the start and the minimum (flag F_IN_STEP).
    * g = 0 at the start (a slip mode entered at zero speed, g = mode * omega): g / theta, which tends to
      h dg/dt > 0 at theta = 0, is used instead of g, so an exit after an arbitrarily short excursion into the
      mode is found exactly (flag F_SURFACE_EXIT). field.mode_at_zero_speed guarantees
      dg/dt >= T_s STICK_MARGIN / J > 0 for such a mode. A stuck contact exactly on its limit, g = 0, with
      dg/dt < 0 leaves at once; with dg/dt = 0 (the stick boundary reached tangentially) it leaves at once
      unless g turns positive first."""
    mode = modes[c]
    g0 = G.event_value(s.topology, c, mode, x, fpar, ipar)
    g1 = G.event_value(s.topology, c, mode, xnew, fpar, ipar)
    if g0 > 0.0:
        if g1 < 0.0:
            return _illinois(EVENT, c, x, h, k, m, modes, fpar, ipar, s, 1.0, g0, g1, xd, fd)[1], 0
        r0 = G.event_rate(s.topology, c, mode, x, k[0], fpar, ipar)
        r1 = G.event_rate(s.topology, c, mode, xnew, k[6], fpar, ipar)
        if r0 < 0.0 and r1 > 0.0:
            ta, tb = _illinois(EVENT_RATE, c, x, h, k, m, modes, fpar, ipar, s, 1.0, r0, r1, xd, fd)
            tm = 0.5 * (ta + tb)
            dense(x, h, k, tm, m, xd)
            gm = G.event_value(s.topology, c, mode, xd, fpar, ipar)
            if gm < 0.0:
                return _illinois(EVENT, c, x, h, k, m, modes, fpar, ipar, s, tm, g0, gm, xd, fd)[1], F_IN_STEP
        return -1.0, 0
    if g0 == 0.0:
        r0 = h * G.event_rate(s.topology, c, mode, x, k[0], fpar, ipar)
        if r0 < 0.0:
            return 0.0, 0
        if r0 == 0.0:
            # Tangential at the start (dg/dt = 0 exactly): g may first turn positive inside the step (the mode
            # is kept) before it crosses; otherwise the exit is immediate.
            if g1 >= 0.0:
                return -1.0, 0
            for j in range(1, 16):
                dense(x, h, k, j / 16.0, m, xd)
                gj = G.event_value(s.topology, c, mode, xd, fpar, ipar)
                if gj > 0.0:
                    return _illinois(EVENT, c, x, h, k, m, modes, fpar, ipar, s, 1.0, gj, g1, xd, fd, j / 16.0)[1], 0
            return 0.0, 0
        if g1 < 0.0:
            return (_illinois(EVENT_REL, c, x, h, k, m, modes, fpar, ipar, s, 1.0, r0, g1, xd, fd)[1], F_SURFACE_EXIT)
        return -1.0, 0
    # Outside its mode at the start (not reached by the kernel's own mode choices): leave it at once.
    return (0.0, 0) if g1 < 0.0 else (-1.0, 0)


@njit(cache=True, **NO_REFCOUNTS)
def _apply_event(
    c: int,
    x: npt.NDArray[np.float64],
    modes: npt.NDArray[np.int64],
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    s: KernelSettings,
    n: int,
    flag: int,
    variational: bool,
    grad: npt.NDArray[np.float64],
    f_minus: npt.NDArray[np.float64],
    f_plus: npt.NDArray[np.float64],
    row: npt.NDArray[np.float64],
    counters: npt.NDArray[np.int64],
) -> tuple[int, int, int, float]:
    """Switch contact c out of its mode at state ``x`` (a stuck contact slips in the direction of its applied
    torque; a slipping one is set to zero speed and sticks or reverses), applying the saltation matrix to the
    fundamental matrix if ``variational``. Returns (old mode, new mode, flags, cosine)."""
    old = modes[c]
    i = ipar[ipar[IP_CONTACT_NODE] + c]
    G.event_gradient(s.topology, c, old, x, fpar, ipar, grad)
    if old == F.STICK:
        new = F.SLIP_POS if G.applied_torque(s.topology, i, x, fpar, ipar) > 0 else F.SLIP_NEG
    else:
        x[F.omega_index(i, ipar[IP_N_NODES])] = 0.0
        new = G.mode_at_zero_speed(s.topology, c, x, fpar, ipar)
    G.chain_field(s.topology, x, modes, fpar, ipar, False, 0.0, 0.0, f_minus)
    # Transversality of the crossing: cosine between grad(g) and the field it arrives with.
    den = 0.0
    gg = 0.0
    ff = 0.0
    for k in range(n):
        den += grad[k] * f_minus[k]
        gg += grad[k] * grad[k]
        ff += f_minus[k] * f_minus[k]
    cosine = den / np.sqrt(gg * ff) if gg * ff > 0.0 else 0.0
    if abs(cosine) <= TANGENTIAL_TOL:
        flag |= F_TANGENTIAL
        counters[C_TANGENTIAL] += 1
    if flag & F_IN_STEP:
        counters[C_IN_STEP] += 1
    if flag & F_SURFACE_EXIT:
        counters[C_SURFACE_EXIT] += 1
    modes[c] = new
    if variational:
        G.chain_field(s.topology, x, modes, fpar, ipar, False, 0.0, 0.0, f_plus)
        if not apply_saltation(x, n, f_minus, f_plus, grad, row):
            flag |= F_NO_SALTATION
    return old, new, flag, cosine


@njit(cache=True, **NO_REFCOUNTS)
def _store_row(dst: npt.NDArray[np.float64], r: int, src: npt.NDArray[np.float64]) -> None:
    """dst[r, :] = src, element by element: numba's slice assignment may allocate a temporary copy."""
    for i in range(src.shape[0]):
        dst[r, i] = src[i]


class Work(NamedTuple):
    """The work arrays of one integration (m: the extended state's length, n: the model's)."""

    k: npt.NDArray[np.float64]  # (7, m) the stages
    xnew: npt.NDArray[np.float64]  # (m,)
    err: npt.NDArray[np.float64]  # (m,)
    tmp: npt.NDArray[np.float64]  # (m,)
    xd: npt.NDArray[np.float64]  # (m,) dense output
    fd: npt.NDArray[np.float64]  # (m,) the field there
    jac: npt.NDArray[np.float64]  # (n, n)
    grad: npt.NDArray[np.float64]  # (n,) an event function's gradient
    f_minus: npt.NDArray[np.float64]  # (n,) the field before an event
    f_plus: npt.NDArray[np.float64]  # (n,) and after it
    row: npt.NDArray[np.float64]  # (n,) saltation work space


@njit(cache=True)
def integrate(
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    s: KernelSettings,
    x: npt.NDArray[np.float64],
    modes: npt.NDArray[np.int64],
    t_end: float,
    t_pause: float,
    cur: Cursor,
    b: Buffers,
) -> tuple[int, CursorFields]:
    """Integrate the chain (``fpar``, ``ipar``) with settings ``s`` from ``cur.t`` to ``t_end``, resumable.

    ``x`` (the extended state of ``s.extension``) and ``modes`` are updated in place; samples, events, monitor
    records and counters go to the buffers ``b``. Returns (status, the new cursor's fields). With BUFFER_FULL
    the caller enlarges the event or record buffers and calls again with the new cursor; with PAUSED (the first
    step ending at or after ``t_pause`` < t_end) it may look at the buffers and resume likewise."""
    n = F.n_states(fpar, ipar)
    m = x.shape[0]
    w = Work(
        np.empty((7, m)),
        np.empty(m),
        np.empty(m),
        np.empty(m),
        np.empty(m),
        np.empty(m),
        np.empty((n, n)),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(n),
    )
    return _integrate(fpar, ipar, s, x, modes, t_end, t_pause, cur, b, w)  # type: ignore[no-any-return]  # numba's Dispatcher call is Any


@njit(cache=True)
def _doubled(a: npt.NDArray[Any], filled: int) -> npt.NDArray[Any]:
    out = np.empty((2 * a.shape[0],) + a.shape[1:], dtype=a.dtype)
    out[:filled] = a[:filled]
    return out


@njit(cache=True)
def grown(b: Buffers, cur: Cursor, n_contacts: int) -> tuple[npt.NDArray[Any], ...]:
    """The fields of the buffers after BUFFER_FULL (``Buffers(*fields)``): the event buffers doubled where fewer
    than a step's events (n_contacts + 2) fit, the monitor buffers where fewer than a step's records (8) fit; what
    is filled (``cur``) kept."""
    ev_t, ev_contact, ev_from, ev_to, ev_x, ev_flag, ev_cos = (
        b.ev_t,
        b.ev_contact,
        b.ev_from,
        b.ev_to,
        b.ev_x,
        b.ev_flag,
        b.ev_cos,
    )
    if b.ev_t.shape[0] - cur.i_ev < n_contacts + 2:
        i = cur.i_ev
        ev_t, ev_contact, ev_from, ev_to = (
            _doubled(ev_t, i),
            _doubled(ev_contact, i),
            _doubled(ev_from, i),
            _doubled(ev_to, i),
        )
        ev_x, ev_flag, ev_cos = _doubled(ev_x, i), _doubled(ev_flag, i), _doubled(ev_cos, i)
    mon_t, mon_kind, mon_x = b.mon_t, b.mon_kind, b.mon_x
    if b.mon_t.shape[0] - cur.i_mon < 8:
        i = cur.i_mon
        mon_t, mon_kind, mon_x = _doubled(mon_t, i), _doubled(mon_kind, i), _doubled(mon_x, i)
    return (
        b.t_eval,
        b.out_y,
        b.out_modes,
        ev_t,
        ev_contact,
        ev_from,
        ev_to,
        ev_x,
        ev_flag,
        ev_cos,
        mon_t,
        mon_kind,
        mon_x,
        b.counters,
    )


@njit(cache=True, **NO_REFCOUNTS)
def _integrate(
    fpar: npt.NDArray[np.float64],
    ipar: npt.NDArray[np.int64],
    s: KernelSettings,
    x: npt.NDArray[np.float64],
    modes: npt.NDArray[np.int64],
    t_end: float,
    t_pause: float,
    cur: Cursor,
    b: Buffers,
    w: Work,
) -> tuple[int, CursorFields]:
    """The step loop of :func:`integrate`, on the work arrays ``w``."""
    n = F.n_states(fpar, ipar)
    m = x.shape[0]
    ncon = ipar[IP_N_CONTACTS]
    n_nodes = ipar[IP_N_NODES]
    k, xnew, err, tmp, xd, fd, jac = w.k, w.xnew, w.err, w.tmp, w.xd, w.fd, w.jac
    grad, f_minus, f_plus, row = w.grad, w.f_minus, w.f_plus, w.row
    variational = s.extension == EXT_VARIATIONAL
    counters = b.counters
    t_eval, out_y, out_modes = b.t_eval, b.out_y, b.out_modes
    n_eval = t_eval.shape[0]
    ev_cap = b.ev_t.shape[0]
    mon_cap = b.mon_t.shape[0]
    mi = s.monitor_index
    level = s.section_level
    t, h, i_eval, i_ev, i_mon = cur.t, cur.h, cur.i_eval, cur.i_ev, cur.i_mon

    while i_eval < n_eval and t_eval[i_eval] <= t:
        _store_row(out_y, i_eval, x)
        for c in range(ncon):
            out_modes[i_eval, c] = modes[c]
        i_eval += 1

    extended_rhs(x, modes, fpar, ipar, s, n, jac, k[0])
    counters[C_RHS] += 1
    if h <= 0.0:
        h = _initial_step(x, k[0], modes, fpar, ipar, s, n, m, jac, t_end - t, tmp, fd)
        counters[C_RHS] += 1
    h = min(h, s.h_max)
    zeno_t0 = t
    zeno_count = 0
    eps = 2.220446049250313e-16
    status = DONE

    while t < t_end:
        if ev_cap - i_ev < ncon + 2 or mon_cap - i_mon < 8:
            status = BUFFER_FULL
            break
        if counters[C_STEPS] >= s.max_steps:
            status = MAX_STEPS
            break
        if h < 16 * eps * max(1.0, abs(t)):
            status = STEP_UNDERFLOW
            break
        last = t + h >= t_end
        h_try = t_end - t if last else h
        _step(x, h_try, k, modes, fpar, ipar, s, n, m, jac, xnew, err, tmp)
        counters[C_RHS] += 6
        errn = error_norm(x, xnew, err, n, s.rtol, s.atol)
        if not np.isfinite(errn):
            counters[C_REJECTED] += 1
            h = 0.2 * h_try
            if h < 16 * eps * max(1.0, abs(t)):
                status = NON_FINITE
                break
            continue
        if errn > 1.0:
            counters[C_REJECTED] += 1
            h = h_try * max(0.2, 0.9 * errn**ERROR_EXPONENT)
            continue
        counters[C_STEPS] += 1

        # Earliest switching event inside the accepted step.
        theta_end = 1.0
        event_contact = -1
        event_flag = 0
        if not s.switch:
            k0 = k[0]
            k6 = k[6]
            for c in range(ncon):
                # The common case inline (inside the mode at both ends, not dipping out of it in between: the
                # first test of _locate_event): a call taking arrays per contact costs more than the test.
                mode = modes[c]
                if (
                    G.event_value(s.topology, c, mode, x, fpar, ipar) > 0.0
                    and G.event_value(s.topology, c, mode, xnew, fpar, ipar) >= 0.0
                ):
                    if not (
                        G.event_rate(s.topology, c, mode, x, k0, fpar, ipar) < 0.0
                        and G.event_rate(s.topology, c, mode, xnew, k6, fpar, ipar) > 0.0
                    ):
                        continue
                    if mode != 0:
                        # A slipping node whose speed dips inside the step: if the dense output's enclosure
                        # keeps g = mode * omega above zero, the dip cannot reach the surface (what
                        # _locate_event would conclude after locating the dip with field evaluations).
                        lo, hi = dense_bounds(x, h_try, k, F.omega_index(ipar[ipar[IP_CONTACT_NODE] + c], n_nodes))
                        if (lo if mode > 0 else -hi) > 0.0:
                            continue
                th, fl = _locate_event(c, x, xnew, h_try, k, m, modes, fpar, ipar, s, xd, fd)
                if th >= 0.0 and (th < theta_end or event_contact < 0):
                    theta_end = th
                    event_contact = c
                    event_flag = fl
        if event_contact >= 0:
            dense(x, h_try, k, theta_end, m, xnew)
            t_new = t + theta_end * h_try
        else:
            t_new = t_end if last else t + h_try

        # Dense samples on (t, t_new].
        while i_eval < n_eval and t_eval[i_eval] <= t_new:
            dense(x, h_try, k, (t_eval[i_eval] - t) / h_try, m, xd)
            _store_row(out_y, i_eval, xd)
            for c in range(ncon):
                out_modes[i_eval, c] = G.switch_mode(s.topology, c, xd, fpar, ipar, s.eta) if s.switch else modes[c]
            i_eval += 1

        # Monitors on [t, t_new]: the Poincare section (upward) and extrema of the monitored speed.
        if theta_end > 0.0:
            s0 = x[mi] - level
            s1 = xnew[mi] - level
            if s0 < 0.0 and s1 >= 0.0:
                ta, tb = _illinois(SECTION, 0, x, h_try, k, m, modes, fpar, ipar, s, theta_end, s0, s1, xd, fd)
                th = 0.5 * (ta + tb)
                dense(x, h_try, k, th, m, xd)
                b.mon_t[i_mon] = t + th * h_try
                b.mon_kind[i_mon] = SECTION
                _store_row(b.mon_x, i_mon, xd)
                i_mon += 1
            a0 = k[0, mi]
            if event_contact >= 0:
                G.chain_field(s.topology, xnew, modes, fpar, ipar, s.switch, s.eta, s.push, fd)
                counters[C_RHS] += 1
                a1 = fd[mi]
            else:
                a1 = k[6, mi]
            if (a0 > 0.0 and a1 <= 0.0) or (a0 < 0.0 and a1 >= 0.0):
                ta, tb = _illinois(SPEED_MAX, 0, x, h_try, k, m, modes, fpar, ipar, s, theta_end, a0, a1, xd, fd)
                th = 0.5 * (ta + tb)
                dense(x, h_try, k, th, m, xd)
                if not s.switch or abs(xd[mi]) > s.eta:
                    b.mon_t[i_mon] = t + th * h_try
                    b.mon_kind[i_mon] = SPEED_MAX if a0 > 0.0 else SPEED_MIN
                    _store_row(b.mon_x, i_mon, xd)
                    i_mon += 1

        t = t_new
        for i in range(m):
            x[i] = xnew[i]

        if event_contact >= 0:
            # Apply the event, then any simultaneous one at another contact: one outside its mode too, or on its
            # surface and leaving it (not a mode it entered on its surface and is moving into).
            for step in range(ncon):
                c = event_contact if step == 0 else (step - 1 if step - 1 < event_contact else step)
                if step > 0:
                    gd = G.event_value(s.topology, c, modes[c], x, fpar, ipar)
                    if gd > 0.0:
                        continue
                    if gd == 0.0:
                        G.chain_field(s.topology, x, modes, fpar, ipar, False, 0.0, 0.0, f_minus)
                        if G.event_rate(s.topology, c, modes[c], x, f_minus, fpar, ipar) > 0.0:
                            continue
                old, new, flag, cosine = _apply_event(
                    c,
                    x,
                    modes,
                    fpar,
                    ipar,
                    s,
                    n,
                    event_flag if step == 0 else 0,
                    variational,
                    grad,
                    f_minus,
                    f_plus,
                    row,
                    counters,
                )
                b.ev_t[i_ev] = t
                b.ev_contact[i_ev] = c
                b.ev_from[i_ev] = old
                b.ev_to[i_ev] = new
                _store_row(b.ev_x, i_ev, x)
                b.ev_flag[i_ev] = flag
                b.ev_cos[i_ev] = cosine
                i_ev += 1
                counters[C_EVENTS] += 1
            if t - zeno_t0 > 1e-9 * max(1.0, abs(t)):
                zeno_t0 = t
                zeno_count = 0
            else:
                zeno_count += 1
                if zeno_count > ZENO_EVENTS:
                    status = ZENO
                    break
            extended_rhs(x, modes, fpar, ipar, s, n, jac, k[0])
            counters[C_RHS] += 1
        else:
            if s.switch:
                for c in range(ncon):
                    new = G.switch_mode(s.topology, c, x, fpar, ipar, s.eta)
                    if new != modes[c]:
                        b.ev_t[i_ev] = t
                        b.ev_contact[i_ev] = c
                        b.ev_from[i_ev] = modes[c]
                        b.ev_to[i_ev] = new
                        _store_row(b.ev_x, i_ev, x)
                        b.ev_flag[i_ev] = 0
                        b.ev_cos[i_ev] = np.nan
                        i_ev += 1
                        counters[C_EVENTS] += 1
                        modes[c] = new
            for i in range(m):
                k[0, i] = k[6, i]
        factor = 10.0 if errn == 0.0 else min(10.0, max(0.2, 0.9 * errn**ERROR_EXPONENT))
        h = min(h_try * factor, s.h_max)
        if t >= t_pause and t < t_end:
            status = PAUSED
            break
    return status, (t, h, i_eval, i_ev, i_mon)

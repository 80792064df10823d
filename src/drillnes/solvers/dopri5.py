"""Dormand-Prince 5(4) as data: the tableau, the error estimate and Shampine's dense output.

The numbers are the published ones (Hairer, Norsett & Wanner, Solving ODEs I, Table 5.2; the same as scipy's
RK45). The step itself, which needs the vector field, lives with the integration kernel
(:mod:`drillnes.solvers.kernel`); here is what does not depend on the model.
"""

import numpy as np
import numpy.typing as npt
from numba import njit

from ..physics.codegen import NO_REFCOUNTS

# Compiled without reference counting, as the kernel's step loop that calls them (see drillnes.solvers.kernel).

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
#: The order of the Dormand-Prince solution; the local error estimate, against the embedded 4th-order solution,
#: is O(h**ORDER).
ORDER = 5
#: The step-size controller's exponent, from that error estimate.
ERROR_EXPONENT = -1.0 / ORDER


@njit(cache=True, **NO_REFCOUNTS)
def dense(
    x: npt.NDArray[np.float64], h: float, k: npt.NDArray[np.float64], theta: float, m: int, out: npt.NDArray[np.float64]
) -> None:
    """The 4th-order continuous extension at x + theta h (theta in [0, 1]) from the stages ``k`` of the step
    from ``x`` (``k[6]``: the field at the step's end), first ``m`` entries."""
    q0 = theta * (RK_P[0, 0] + theta * (RK_P[0, 1] + theta * (RK_P[0, 2] + theta * RK_P[0, 3])))
    q2 = theta * theta * (RK_P[2, 1] + theta * (RK_P[2, 2] + theta * RK_P[2, 3]))
    q3 = theta * theta * (RK_P[3, 1] + theta * (RK_P[3, 2] + theta * RK_P[3, 3]))
    q4 = theta * theta * (RK_P[4, 1] + theta * (RK_P[4, 2] + theta * RK_P[4, 3]))
    q5 = theta * theta * (RK_P[5, 1] + theta * (RK_P[5, 2] + theta * RK_P[5, 3]))
    q6 = theta * theta * (RK_P[6, 1] + theta * (RK_P[6, 2] + theta * RK_P[6, 3]))
    for i in range(m):
        out[i] = x[i] + h * (k[0, i] * q0 + k[2, i] * q2 + k[3, i] * q3 + k[4, i] * q4 + k[5, i] * q5 + k[6, i] * q6)


@njit(cache=True, **NO_REFCOUNTS)
def error_norm(
    x: npt.NDArray[np.float64],
    xnew: npt.NDArray[np.float64],
    err: npt.NDArray[np.float64],
    n: int,
    rtol: float,
    atol: float,
) -> float:
    """RMS of the error estimate over the first ``n`` entries (the model states; quadratures and the
    fundamental matrix do not steer the step), scaled by atol + rtol max(|x|, |xnew|)."""
    acc = 0.0
    for i in range(n):
        sc = atol + rtol * max(abs(x[i]), abs(xnew[i]))
        acc += (err[i] / sc) ** 2
    return np.sqrt(acc / n)  # type: ignore[no-any-return]  # numpy types np.sqrt of a float as Any


@njit(cache=True, **NO_REFCOUNTS)
def dense_bounds(x: npt.NDArray[np.float64], h: float, k: npt.NDArray[np.float64], i: int) -> tuple[float, float]:
    """Bounds (low, high) of component ``i`` of the continuous extension over the whole step (theta in [0, 1]):
    the extreme coefficients of its quartic in the Bernstein basis, which enclose the polynomial."""
    c1 = h * k[0, i] * RK_P[0, 0]
    c2 = h * k[0, i] * RK_P[0, 1]
    c3 = h * k[0, i] * RK_P[0, 2]
    c4 = h * k[0, i] * RK_P[0, 3]
    for j in range(2, 7):
        c2 += h * k[j, i] * RK_P[j, 1]
        c3 += h * k[j, i] * RK_P[j, 2]
        c4 += h * k[j, i] * RK_P[j, 3]
    c0 = x[i]
    b1 = c0 + c1 / 4.0
    b2 = c0 + c1 / 2.0 + c2 / 6.0
    b3 = c0 + 0.75 * c1 + c2 / 2.0 + c3 / 4.0
    b4 = c0 + c1 + c2 + c3 + c4
    return min(c0, b1, b2, b3, b4), max(c0, b1, b2, b3, b4)

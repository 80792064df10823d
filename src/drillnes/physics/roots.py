"""The one bracketed root finder: Illinois regula falsi (the secant through the bracket's ends, the end kept
twice in a row having its value halved), as two compiled steps around the caller's own function. The kernel
locates events on its dense output with them (:mod:`drillnes.solvers.kernel`), the static balance its
equilibrium speeds (:func:`drillnes.physics.balance.bracketed_root`); each caller evaluates its function and
decides when the bracket is narrow enough.

A bracket is (a, f(a), b, f(b), side) with f changing sign between a and b (in either order); ``side`` says
which end the last step replaced (1 the end a, -1 the end b, 0 none yet).
"""

from numba import njit

from .codegen import NO_REFCOUNTS


@njit(cache=True, **NO_REFCOUNTS)
def illinois_point(a: float, f_a: float, b: float, f_b: float) -> float:
    """The next point to evaluate inside the bracket: where the secant through its ends crosses zero, or its
    midpoint where that falls outside (or on an end)."""
    point = b - f_b * (b - a) / (f_b - f_a)
    if not (min(a, b) < point < max(a, b)):
        point = 0.5 * (a + b)
    return point


@njit(cache=True, **NO_REFCOUNTS)
def illinois_narrowed(
    a: float, f_a: float, b: float, f_b: float, side: int, point: float, f_point: float
) -> tuple[float, float, float, float, int]:
    """The bracket with ``point`` (value ``f_point``) replacing the end of the same sign; the other end's value
    halved when the same end was replaced the step before (Illinois). Returns (a, f_a, b, f_b, side)."""
    if (f_point > 0) == (f_a > 0):
        a, f_a = point, f_point
        if side == 1:
            f_b *= 0.5
        side = 1
    else:
        b, f_b = point, f_point
        if side == -1:
            f_a *= 0.5
        side = -1
    return a, f_a, b, f_b, side

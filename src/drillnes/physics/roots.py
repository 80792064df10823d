"""The one bracketed root finder: Illinois regula falsi (the secant through the bracket's ends, the end kept
twice in a row having its value halved), as two compiled steps around the caller's own function. The kernel
locates events on its dense output with them (:mod:`drillnes.solvers.kernel`), the static balance its
equilibrium speeds (:func:`drillnes.physics.balance.bracketed_root`); each caller evaluates its function and
decides when the bracket is narrow enough.

A bracket is (low, f(low), high, f(high), side) with low < high and f changing sign between them; ``side``
says which end the last step replaced (1 the low end, -1 the high end, 0 none yet).
"""

from numba import njit

from .codegen import NO_REFCOUNTS


@njit(cache=True, **NO_REFCOUNTS)
def illinois_point(low: float, f_low: float, high: float, f_high: float) -> float:
    """The next point to evaluate inside the bracket: where the secant through its ends crosses zero, or its
    midpoint where that falls outside (or on an end)."""
    point = high - f_high * (high - low) / (f_high - f_low)
    if not (low < point < high):
        point = 0.5 * (low + high)
    return point


@njit(cache=True, **NO_REFCOUNTS)
def illinois_narrowed(
    low: float, f_low: float, high: float, f_high: float, side: int, point: float, f_point: float
) -> tuple[float, float, float, float, int]:
    """The bracket with ``point`` (value ``f_point``) replacing the end of the same sign; the other end's value
    halved when the same end was replaced the step before (Illinois). Returns (low, f_low, high, f_high, side)."""
    if (f_point > 0) == (f_low > 0):
        low, f_low = point, f_point
        if side == 1:
            f_high *= 0.5
        side = 1
    else:
        high, f_high = point, f_point
        if side == -1:
            f_low *= 0.5
        side = -1
    return low, f_low, high, f_high, side

"""Small comparison helpers shared by the tests (not a test module)."""

import numpy as np


def multiset_close(a, b, tol) -> bool:
    """True when the complex numbers ``a`` and ``b`` are the same multiset within ``tol``."""
    rest = list(b)
    for x in a:
        if not rest:
            return False
        j = int(np.argmin(np.abs(np.array(rest) - x)))
        if abs(rest[j] - x) > tol:
            return False
        rest.pop(j)
    return not rest

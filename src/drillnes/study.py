"""Criteria of the paper's quantitative assessment (Table 8, Sec. 5.1).

How drillnes reads the criteria (one consistent reading; it matches the paper to ~0.2 percentage points):

* Criterion 1, "percentile reduction of the range of voltages leading to unstable equilibria": with
  L = total length of the voltage intervals where the slipping equilibrium is linearly unstable (between the
  Hopf points u_h1 and u_h2), criterion 1 = (L_0 - L) / L_0, L_0 without NES and L with it.
* Criterion 2, "percentage of voltages leading to (locally or globally) stable equilibria over [0, 3.83] V":
  the share of [0, 3.83] V where the equilibrium (the stuck set e1 below u_E, the slipping equilibrium above)
  is locally stable.
* Criterion 3 (share of [1.69, 3.83] V where no limit cycle survives) needs periodic orbits and is computed
  by the continuation and basin tools.
"""

from __future__ import annotations

from .equilibria import hopf_points
from .model import Model

CRITERION2_RANGE = (0.0, 3.83)   # V, Table 8


def unstable_intervals(model: Model, u_max: float = 10.0) -> list[tuple[float, float]]:
    """Voltage intervals within [0, u_max] where the equilibrium is linearly unstable, from the Hopf points."""
    out = []
    start = None
    for h in hopf_points(model, u_max):
        if h["direction"] == "loses stability":
            start = h["u"]
        elif start is not None:
            out.append((start, h["u"]))
            start = None
    if start is not None:
        out.append((start, u_max))
    return out


def _length_within(intervals, lo, hi) -> float:
    return sum(max(0.0, min(b, hi) - max(a, lo)) for a, b in intervals)


def linear_criteria(model: Model, reference: Model | None = None) -> dict:
    """Table 8's criteria 1 and 2 in percent from linear stability; ``reference`` is the model without NES
    (default: the same drill string without NES)."""
    ref = reference if reference is not None else Model(model.drillstring, None)
    lo, hi = CRITERION2_RANGE
    u_max = 10.0
    l0 = _length_within(unstable_intervals(ref, u_max), 0.0, u_max)
    l = _length_within(unstable_intervals(model, u_max), 0.0, u_max)
    unstable_in_range = _length_within(unstable_intervals(model, u_max), lo, hi)
    return {"criterion1": 100.0 * (l0 - l) / l0 if l0 > 0 else 0.0,
            "criterion2": 100.0 * (hi - lo - unstable_in_range) / (hi - lo),
            "unstable_intervals": unstable_intervals(model, u_max),
            "reference_unstable_intervals": unstable_intervals(ref, u_max)}

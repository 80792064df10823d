"""Criteria of the paper's quantitative assessment (Table 8, Sec. 5.1).

How drillnes reads the criteria (one consistent reading; it matches the paper to ~0.2 percentage points):

* Criterion 1, "percentile reduction of the range of voltages leading to unstable equilibria": with
  L = total length of the voltage intervals where the slipping equilibrium is linearly unstable (between the
  Hopf points u_h1 and u_h2), criterion 1 = (L_0 - L) / L_0, L_0 without NES and L with it.
* Criterion 2, "percentage of voltages leading to (locally or globally) stable equilibria over [0, 3.83] V":
  the share of [0, 3.83] V where the equilibrium (the stuck set e1 below u_E, the slipping equilibrium above)
  is locally stable.
* Criterion 3, "percentage of [1.69, 3.83] V for which locally stable equilibria become globally stable
  (complete LCO suppression)": the share of [1.69, 3.83] V where no *stable* periodic orbit exists, from the
  bifurcation diagram (all periodic branches, the ends of their stable segments refined at the grazing or
  discontinuous fold where they lose stability). Unstable cycles do not count: their basins have measure zero.
  The range is the paper's: 1.69 V ~ u_h2 and 3.83 V ~ E without NES (drillnes finds u_h2 = 1.6920 V and
  E = 3.8495 V).
"""

from __future__ import annotations

from .equilibria import stability_changes
from .model import Model

CRITERION2_RANGE = (0.0, 3.83)   # V, Table 8
CRITERION3_RANGE = (1.69, 3.83)  # V, Table 8
DIAGRAM_RANGE = (0.0, 4.2)       # V, Figs. 8 and 12
DIAGRAM_SEEDS = (1.0, 1.6, 2.0)  # V, simulation seeds for periodic branches not connected to a Hopf point


def unstable_intervals(model: Model, u_max: float = 10.0) -> list[tuple[float, float]]:
    """Voltage intervals within [0, u_max] where the equilibrium is linearly unstable, from its stability
    changes (Hopf points, and folds where a real eigenvalue crosses 0)."""
    out = []
    start = None
    for h in stability_changes(model, u_max):
        if h["direction"] == "loses stability":
            start = h["u"]
        elif h["direction"] == "gains stability" and start is not None:
            out.append(tuple(sorted((start, h["u"]))))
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
    ref_iv = unstable_intervals(ref, u_max)
    iv = unstable_intervals(model, u_max)
    l0 = _length_within(ref_iv, 0.0, u_max)
    l = _length_within(iv, 0.0, u_max)
    return {"criterion1": 100.0 * (l0 - l) / l0 if l0 > 0 else 0.0,
            "criterion2": 100.0 * (hi - lo - _length_within(iv, lo, hi)) / (hi - lo),
            "unstable_intervals": iv, "reference_unstable_intervals": ref_iv}


def criterion3(model: Model, diagram=None, extend: bool = True) -> dict:
    """Table 8's criterion 3 in percent, from the bifurcation diagram over u_c (computed when not given).

    No silent truncation: when a branch of the diagram was stopped by ``max_points``, the diagram is computed
    again with 4 times the points, then 16 times (``extend``); if it is still truncated, the result carries
    ``truncated: True`` and the cut branches, and a :class:`~drillnes.continuation.TruncatedBranchWarning` is
    issued (the stable-cycle intervals may then miss cycles beyond the cut)."""
    from .continuation import Problem, bifurcation_diagram, extend_diagram

    if diagram is None:
        diagram = bifurcation_diagram(Problem(model, "u"), DIAGRAM_RANGE, seeds=DIAGRAM_SEEDS)
    for _ in range(2 if extend else 0):  # 4x, then 16x the points
        diagram = extend_diagram(diagram)
    complete = diagram.check_complete("warn", "criterion 3")
    lo, hi = CRITERION3_RANGE
    intervals = diagram.stable_cycle_intervals(on_truncation="ignore")
    covered = _length_within(intervals, lo, hi)
    return {"criterion3": 100.0 * (hi - lo - covered) / (hi - lo), "stable_cycle_intervals": intervals,
            "truncated": not complete, "truncated_branches": diagram.truncated_branches(), "diagram": diagram}


def confirm_cycle_edge(model: Model, u_edge: float, margin: float = 0.03, grid: int = 12, **execution) -> dict:
    """Brute-force check of the end of the stable cycles found by continuation: a basin grid at
    u_edge + margin must find only the equilibrium, and one at u_edge - margin still some periodic runs
    (Fig. 13 plane, all other states zero)."""
    import json

    from .batch import basin_grid

    out = {}
    for side, u in (("above", u_edge + margin), ("below", u_edge - margin)):
        ds = basin_grid(model, u, (grid, grid), **execution)
        f = json.loads(ds.attrs["fractions"])
        out[side] = {"u_c": u, "periodic_fraction": f["periodic"]["fraction"],
                     "equilibrium_fraction": f["equilibrium"]["fraction"]}
    out["confirmed"] = out["above"]["periodic_fraction"] == 0.0 and out["below"]["periodic_fraction"] > 0.0
    return out


def criteria(model: Model, confirm: bool = False, **execution) -> dict:
    """Table 8's three criteria in percent for a model with an NES; with ``confirm``, the end of the stable
    cycles (criterion 3) is checked by brute force (:func:`confirm_cycle_edge`)."""
    out = linear_criteria(model)
    c3 = criterion3(model)
    out["criterion3"] = c3["criterion3"]
    out["stable_cycle_intervals"] = c3["stable_cycle_intervals"]
    out["truncated"] = c3["truncated"]
    if confirm and c3["stable_cycle_intervals"]:
        out["brute_force"] = confirm_cycle_edge(model, c3["stable_cycle_intervals"][-1][1], **execution)
    return out




def study_row(param: str, value: float, brute_force_u=None, execution: dict | None = None) -> dict:
    """One row of Tables 4-6: the initial NES (Table 3) with ``param`` = ``value``. X from continuation (upper
    end of the stable periodic orbits) and from a brute-force sweep (largest u_c at which a run from rest or
    a sweep carrying the state ends on a periodic orbit)."""
    from .batch import BatchSettings, periodic_range, sweep
    from .model import NES_PRESETS

    model = Model(nes=NES_PRESETS["init"]).with_params(**{param: value})
    c3 = criterion3(model)
    iv = c3["stable_cycle_intervals"]
    row = {"param": param, "value": value, "X_continuation": iv[-1][1] if iv else None,
           "truncated": c3["truncated"]}
    if brute_force_u is not None:
        import numpy as np

        ds = sweep(model, np.asarray(brute_force_u), BatchSettings(), **(execution or {}))
        rng = periodic_range(ds)
        row["X_brute_force"] = None if rng is None else rng[1]
    return row

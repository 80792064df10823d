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

Any torsional chain is studied the same way in its drive parameter (a voltage, a PI set-point speed or a torque),
over the span its model file names (``[drive] range = [lo, hi]``, see :func:`study_ranges`): criterion 1 counts
the unstable intervals within that span, criterion 2 covers the span, criterion 3 runs from the upper Hopf point
of the chain without absorbers (where its equilibrium regains stability; the span's start if it has none) to the
span's end, and bifurcation diagrams cover the span.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import TYPE_CHECKING, Any

from .equilibria import stability_changes
from .errors import ParameterError
from .paper import CRITERION2_RANGE, DIAGRAM_RANGE, DIAGRAM_SEEDS
from .physics import Chain
from .physics.parts import DRIVE_UNITS

if TYPE_CHECKING:
    import numpy.typing as npt

    from .continuation import ContinuationSettings, Diagram

#: Where in a chain's span (0 = start, 1 = end) periodic branches are also seeded by simulation: the paper's
#: seeds relative to its diagram range.
SEED_FRACTIONS = tuple(s / DIAGRAM_RANGE[1] for s in DIAGRAM_SEEDS)


@dataclass(kw_only=True, frozen=True)
class StudyRanges:
    """The spans of the drive parameter ``parameter`` (its path: ``drive.u``, ``drive.omega_ref``, ...) that the
    criteria and diagrams of a model cover."""

    parameter: str
    unit: str
    diagram: tuple[float, float]
    criterion1: tuple[float, float]
    criterion2: tuple[float, float]
    criterion3: tuple[float, float]
    seeds: tuple[float, ...]


def without_absorbers(model: Chain) -> Chain:
    """The same drill string with no NES or absorber: the reference of criterion 1."""
    return replace(model, absorbers=())


def study_ranges(model: Chain) -> StudyRanges:
    """The spans its preset publishes (the paper's rig: Table 8, Figs. 8 and 12); else those of the module
    docstring, from the span of its drive parameter (``[drive] range``; a ParameterError when the file names
    none)."""
    if model.published_span("diagram") is not None:
        spans = {
            key: model.published_span(key) for key in ("diagram", "criterion1", "criterion2", "criterion3", "seeds")
        }
        return StudyRanges(parameter=model.drive_path, unit=model.drive_unit, **spans)  # type: ignore[arg-type]
    return _chain_ranges(model)


@lru_cache(maxsize=64)
def _chain_ranges(model: Chain) -> StudyRanges:
    drive = model.drive
    if drive.range is None:
        raise ParameterError(
            f"studying this chain needs the span of its drive parameter {drive.parameter}: "
            "add range = [lo, hi] to its [drive] table"
        )
    lo, hi = drive.range
    regains = [
        h["drive_value"]
        for h in stability_changes(without_absorbers(model), hi)
        if h["direction"] == "gains stability" and lo < h["drive_value"] < hi
    ]
    c3 = (max(regains) if regains else lo, hi)
    seeds = tuple(lo + f * (hi - lo) for f in SEED_FRACTIONS)
    return StudyRanges(
        parameter=model.drive_path,
        unit=DRIVE_UNITS[drive.parameter],
        diagram=(lo, hi),
        criterion1=(lo, hi),
        criterion2=(lo, hi),
        criterion3=c3,
        seeds=seeds,
    )


def unstable_intervals(model: Chain, u_max: float = 10.0) -> list[tuple[float, float]]:
    """Drive-parameter intervals within [0, u_max] where the equilibrium is linearly unstable, from its
    stability changes (Hopf points, and folds where a real eigenvalue crosses 0)."""
    out: list[tuple[float, float]] = []
    start: float | None = None
    for h in stability_changes(model, u_max):
        if h["direction"] == "loses stability":
            start = h["drive_value"]
        elif h["direction"] == "gains stability" and start is not None:
            out.append(tuple(sorted((start, h["drive_value"]))))
            start = None
    if start is not None:
        out.append((start, u_max))
    return out


def length_within(intervals: Iterable[tuple[float, float]], lo: float, hi: float) -> float:
    """Total length of the ``intervals`` (a, b) inside [lo, hi]."""
    return sum(max(0.0, min(b, hi) - max(a, lo)) for a, b in intervals)


def linear_criteria(model: Chain, reference: Chain | None = None) -> dict[str, Any]:
    """Table 8's criteria 1 and 2 in percent from linear stability; ``reference`` is the model without
    absorbers (default: the same drill string without NES or absorber)."""
    ref = reference if reference is not None else without_absorbers(model)
    ranges = study_ranges(model)
    lo, hi = ranges.criterion2
    lo1, u_max = ranges.criterion1
    ref_iv = unstable_intervals(ref, u_max)
    iv = unstable_intervals(model, u_max)
    l0 = length_within(ref_iv, lo1, u_max)
    l1 = length_within(iv, lo1, u_max)
    return {
        "criterion1": 100.0 * (l0 - l1) / l0 if l0 > 0 else 0.0,
        "criterion2": 100.0 * (hi - lo - length_within(iv, lo, hi)) / (hi - lo),
        "unstable_intervals": iv,
        "reference_unstable_intervals": ref_iv,
    }


def diagram_of(model: Chain, settings: ContinuationSettings | None = None, extensions: int = 0) -> Diagram:
    """The bifurcation diagram of a model in its drive parameter over its diagram range (:func:`study_ranges`),
    with its simulation seeds; with ``extensions``, computed again with 4 times the points that many times while
    a branch is stopped by max_points (:func:`~drillnes.continuation.extended_diagram`)."""
    from .continuation import ContinuationSettings, Problem, extended_diagram

    ranges = study_ranges(model)
    return extended_diagram(
        Problem(model, ranges.parameter),
        ranges.diagram,
        settings or ContinuationSettings(),
        seeds=ranges.seeds,
        extensions=extensions,
    )


def criterion3(model: Chain, diagram: Diagram | None = None, extend: bool = True) -> dict[str, Any]:
    """Table 8's criterion 3 in percent, from the bifurcation diagram in the drive parameter (computed when not
    given, :func:`diagram_of`).

    No silent truncation: when a branch of the diagram was stopped by ``max_points``, the diagram is computed
    again with 4 times the points, then 16 times (``extend``); if it is still truncated, the result carries
    ``truncated: True`` and the cut branches, and a :class:`~drillnes.continuation.TruncatedBranchWarning` is
    issued (the stable-cycle intervals may then miss cycles beyond the cut)."""
    from .continuation import extend_diagram

    if diagram is None:
        diagram = diagram_of(model, extensions=2 if extend else 0)
    else:
        for _ in range(2 if extend else 0):  # 4x, then 16x the points
            diagram = extend_diagram(diagram)
    complete = diagram.check_complete("warn", "criterion 3")
    lo, hi = study_ranges(model).criterion3
    intervals = diagram.stable_cycle_intervals(on_truncation="ignore")
    covered = length_within(intervals, lo, hi)
    return {
        "criterion3": 100.0 * (hi - lo - covered) / (hi - lo),
        "stable_cycle_intervals": intervals,
        "truncated": not complete,
        "truncated_branches": diagram.truncated_branches(),
        "diagram": diagram,
    }


def confirm_cycle_edge(
    model: Chain, edge: float, margin: float | None = None, grid: int = 12, **execution: Any
) -> dict[str, Any]:
    """Brute-force check of the end of the stable cycles found by continuation at the drive value ``edge``: a
    basin grid at edge + margin must find only the equilibrium, and one at edge - margin still some periodic runs
    (Fig. 13 plane, or a chain's (bit speed, first twist) plane, all other states zero). The margin is 0.03 V
    on the paper's rig, the same share of the criterion-2 span on a chain."""
    import json

    from .batch import basin_grid

    if margin is None:
        lo, hi = study_ranges(model).criterion2
        margin = 0.03 * (hi - lo) / (CRITERION2_RANGE[1] - CRITERION2_RANGE[0])
    out: dict[str, Any] = {}
    for side, drive_value in (("above", edge + margin), ("below", edge - margin)):
        ds = basin_grid(model, drive_value, (grid, grid), **execution)
        f = json.loads(ds.attrs["fractions"])
        out[side] = {
            "drive_value": drive_value,
            "periodic_fraction": f["periodic"]["fraction"],
            "equilibrium_fraction": f["equilibrium"]["fraction"],
        }
    out["confirmed"] = out["above"]["periodic_fraction"] == 0.0 and out["below"]["periodic_fraction"] > 0.0
    return out


def criteria(model: Chain, confirm: bool = False, **execution: Any) -> dict[str, Any]:
    """Table 8's three criteria in percent for a model with an NES (or a chain with absorbers); with
    ``confirm``, the end of the stable cycles (criterion 3) is checked by brute force
    (:func:`confirm_cycle_edge`)."""
    out = linear_criteria(model)
    c3 = criterion3(model)
    out["criterion3"] = c3["criterion3"]
    out["stable_cycle_intervals"] = c3["stable_cycle_intervals"]
    out["truncated"] = c3["truncated"]
    if confirm and c3["stable_cycle_intervals"]:
        out["brute_force"] = confirm_cycle_edge(model, c3["stable_cycle_intervals"][-1][1], **execution)
    return out


def study_row(
    param: str,
    value: float,
    brute_force_drive_values: npt.ArrayLike | None = None,
    execution: dict[str, Any] | None = None,
    base: Chain | None = None,
) -> dict[str, Any]:
    """One row of Tables 4-6: ``base`` (default: the rig with the initial NES of Table 3) with ``param`` =
    ``value`` (a rig parameter name, or a chain's parameter path). X from continuation (upper end of the
    stable periodic orbits) and from a brute-force sweep (largest drive value at which a run from rest or a
    sweep carrying the state ends on a periodic orbit)."""
    from .batch import BatchSettings, periodic_range, sweep
    from .physics.presets import preset

    model = (base if base is not None else preset(nes="init")).with_parameter(param, value)
    c3 = criterion3(model)
    iv = c3["stable_cycle_intervals"]
    row: dict[str, Any] = {
        "param": param,
        "value": value,
        "X_continuation": iv[-1][1] if iv else None,
        "truncated": c3["truncated"],
    }
    if brute_force_drive_values is not None:
        import numpy as np

        ds = sweep(model, np.asarray(brute_force_drive_values), BatchSettings(), **(execution or {}))
        rng = periodic_range(ds)
        row["X_brute_force"] = None if rng is None else rng[1]
    return row

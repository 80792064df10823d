"""The stage "Tables 4-6": X, the voltage above which only stable equilibria remain, as one NES parameter varies
from Table 3, by continuation (and, in the full profile, by brute-force sweeps), against the paper's."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

import numpy as np

from ... import paper, progress
from ...batch import BatchSettings, periodic_range, sweep
from ...physics.presets import preset
from ...pools import parallel_map
from ...study import criterion3
from ..stage import Context, Section, Stage, StageResult, Table
from .diagrams import complete_diagram
from .phrases import difference

HEADERS = [
    "parameter",
    "value",
    "multiple / share",
    "X paper [V]",
    "X continuation [V]",
    "X brute force [V]",
    "difference",
]


def table_4_6_row(spec: dict[str, Any]) -> dict[str, Any]:
    """One row of Tables 4-6 (a picklable task; ``settings`` a ContinuationSettings): X from continuation and,
    with a voltage grid, by brute force."""
    m = preset(nes="init").with_parameter(spec["param"], spec["value"])
    c3 = criterion3(m, complete_diagram(m, spec["settings"]))
    iv = c3["stable_cycle_intervals"]
    row = {"X_continuation": iv[-1][1] if iv else None, "truncated": bool(c3["truncated"])}
    if spec["grid"] is not None:
        rng = periodic_range(sweep(m, np.asarray(spec["grid"]), BatchSettings(), workers=1))
        row["X_brute_force"] = None if rng is None else rng[1]
    return row


def _rows(ctx: Context, entries: list[tuple[str, tuple[float, str, float]]]) -> list[dict[str, Any]]:
    """The computed row of each entry: from the cache, the others computed in parallel (and stored)."""
    prof = ctx.profile
    u_grid = np.round(np.arange(0.3, 4.2001, prof.sweep_step), 10) if prof.study_brute_force else None
    specs: list[dict[str, Any]] = [
        {
            "param": param,
            "value": value,
            "settings": ctx.continuation,
            "grid": None if u_grid is None else u_grid.tolist(),
        }
        for param, (value, _, _) in entries
    ]
    inputs = [
        {
            "model": preset(nes="init").with_parameter(sp["param"], sp["value"]).attrs(),
            "settings": asdict(sp["settings"]),
            "grid": sp["grid"],
        }
        for sp in specs
    ]
    found = [ctx.cache.lookup(f"study_{sp['param']}_{sp['value']}", inp) for sp, inp in zip(specs, inputs)]
    todo = [i for i, (hit, _) in enumerate(found) if not hit]
    with progress.task("Tables 4-6 rows", total=len(entries), completed=len(entries) - len(todo)) as rows_task:
        # Rows are independent: one per worker (each runs its own sweep serially).
        computed = parallel_map(
            table_4_6_row, [specs[i] for i in todo], workers=ctx.workers, scheduler=ctx.scheduler, task=rows_task
        )
    for i, row in zip(todo, computed):
        ctx.cache.store(f"study_{specs[i]['param']}_{specs[i]['value']}", inputs[i], row)
        found[i] = (True, row)
    return [r for _, r in found]


def _record(param: str, value: float, share: str, paper_x: float, r: dict[str, Any]) -> dict[str, Any]:
    xc, xb = r["X_continuation"], r.get("X_brute_force")
    return {
        "param": param,
        "value": value,
        "share": share,
        "X_paper": paper_x,
        "X_continuation": xc,
        "X_brute_force": xb,
        "truncated": r.get("truncated", False),
        "difference": None if xc is None else xc - paper_x,
    }


def _table_row(record: dict[str, Any]) -> list[str]:
    xc, xb, paper_x = record["X_continuation"], record["X_brute_force"], record["X_paper"]
    return [
        record["param"],
        f"{record['value']:g}",
        record["share"],
        f"{paper_x:.1f}",
        "-" if xc is None else f"{xc:.3f}",
        "-" if xb is None else f"{xb:.1f}",
        "-" if xc is None else difference(paper_x, xc),
    ]


def _caption(ctx: Context, records: list[dict[str, Any]]) -> str:
    prof = ctx.profile
    tol = paper.TABLES_4_6_CLOSE_V
    close = [r for r in records if r["difference"] is not None and abs(r["difference"]) <= tol]
    far = [r for r in records if r["difference"] is not None and abs(r["difference"]) > tol]
    none = [r for r in records if r["difference"] is None]
    truncated = [r for r in records if r["truncated"]]
    caption = (
        "X: voltage above which only stable equilibria remain (periodic solutions on [0.3, X] V). "
        "drillnes: upper end of the stable periodic orbits found by continuation"
        + (
            ", and the largest u_c at which a brute-force sweep (up, down, from rest; "
            f"{prof.sweep_step:g} V grid) ends on a periodic orbit"
            if prof.study_brute_force
            else ""
        )
        + f". {len(close)} of {len(records)} rows agree with the paper within {tol:g} V."
    )
    if far:
        caption += (
            " Farther apart: "
            + "; ".join(
                f"{r['param']} = {r['value']:g} ({r['X_continuation']:.2f} V against {r['X_paper']:.1f} V)" for r in far
            )
            + "."
        )
    if none:
        caption += (
            " Continuation finds no stable cycle at all for "
            + "; ".join(f"{r['param']} = {r['value']:g}" for r in none)
            + "."
        )
    if truncated:
        caption += (
            " Branches stopped at the point limit for "
            + "; ".join(f"{r['param']} = {r['value']:g}" for r in truncated)
            + ": their X is a lower bound."
        )
    return caption


def run(ctx: Context) -> StageResult:
    entries = [(param, e) for param, es in paper.TABLES_4_6.items() for e in es]
    rows = _rows(ctx, entries)
    records = [_record(param, value, share, paper_x, r) for (param, (value, share, paper_x)), r in zip(entries, rows)]
    return StageResult(
        results={"tables_4_6": records},
        sections=[
            Section(
                title="Tables 4-6: one NES parameter varied from Table 3",
                caption=_caption(ctx, records),
                table=Table(HEADERS, [_table_row(r) for r in records]),
            )
        ],
    )


STAGE = Stage(key="tables_4_6", name="Tables 4-6: parametric study", title="Tables 4-6: parametric study", run=run)

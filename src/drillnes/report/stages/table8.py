"""The stage "Table 8": the three criteria of NES sets 1 and 3, against the paper's; criterion 3 is read off the
bifurcation diagrams of the stage "Figs. 8 and 12"."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ... import paper
from ...paper import CRITERION3_RANGE
from ...study import criterion3, linear_criteria
from ..stage import Context, Section, Stage, StageResult, Table
from .diagrams import STAGE as DIAGRAMS
from .diagrams import truncation_note

if TYPE_CHECKING:
    from ...continuation import Diagram

CRITERIA = ("criterion1", "criterion2", "criterion3")


def _criteria(ctx: Context, diagrams: dict[str, Diagram]) -> dict[str, dict[str, float]]:
    table8: dict[str, dict[str, float]] = {}
    for key in ("set1", "set3"):
        lin = linear_criteria(ctx.models[key])
        c3 = criterion3(ctx.models[key], diagrams[key])
        table8[key] = {"criterion1": lin["criterion1"], "criterion2": lin["criterion2"], "criterion3": c3["criterion3"]}
    return table8


def _caption(table8: dict[str, dict[str, float]], diagrams: dict[str, Diagram]) -> str:
    worst = max(abs(table8[k][c] - paper.TABLE8[k][c]) for k in table8 for c in table8[k])
    lo3, hi3 = CRITERION3_RANGE
    caption = (
        "Criteria 1 and 2 from linear stability (where the equilibria change stability), criterion 3 "
        f"from the bifurcation diagrams (share of [{lo3:g}, {hi3:g}] V without stable limit cycles). "
        f"The largest difference from the paper is {worst:.2f} percentage points"
        + (
            f", within {paper.TABLE8_CLOSE_PP:g} pp."
            if worst <= paper.TABLE8_CLOSE_PP
            else f", more than {paper.TABLE8_CLOSE_PP:g} pp."
        )
        + " "
        + truncation_note(diagrams, "set1")
        + " "
        + truncation_note(diagrams, "set3")
    )
    return caption.strip()


def run(ctx: Context) -> StageResult:
    diagrams = ctx.inputs[DIAGRAMS.key]
    table8 = _criteria(ctx, diagrams)
    rows = [
        [c[-1], key, f"{paper.TABLE8[key][c]:.2f}", f"{vals[c]:.2f}", f"{vals[c] - paper.TABLE8[key][c]:+.2f}"]
        for key, vals in table8.items()
        for c in CRITERIA
    ]
    return StageResult(
        results={"table8": table8},
        sections=[
            Section(
                title="Table 8: quantitative assessment of sets 1 and 3",
                caption=_caption(table8, diagrams),
                table=Table(["criterion", "set", "paper [%]", "drillnes [%]", "difference [pp]"], rows),
            )
        ],
        product=table8,
    )


STAGE = Stage(
    key="table8",
    name="Table 8: quantitative assessment",
    title="Table 8: quantitative assessment",
    run=run,
    inputs=(DIAGRAMS.key,),
)

"""The stage "Figs. 8 and 12": the bifurcation diagrams over u_c without NES and with NES sets 1-3, the paper's
points B-E named on the first; its product, the diagrams, is read by Table 8 and the design stage."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict
from typing import TYPE_CHECKING, Any

import numpy as np

from ... import paper, plots
from ...continuation import Problem, extended_diagram
from ...equilibria import stuck_voltage
from ...paper import DIAGRAM_RANGE, DIAGRAM_SEEDS
from ...physics.presets import preset
from ..stage import Context, Section, Stage, StageResult, Table
from .phrases import difference

if TYPE_CHECKING:
    from ...continuation import ContinuationSettings, Diagram, SpecialPoint
    from ...physics import Chain

#: The parameter of the report's diagrams: the rig's voltage, by its path (the key of their special points).
U = "drive.u"
#: The paper's named points of Fig. 8, and what each is.
FIG8_POINTS = (
    ("B", "u_h1, lower Hopf point"),
    ("C", "u_h2, upper Hopf point"),
    ("D", "lower discontinuous fold"),
    ("E", "upper discontinuous fold"),
)


def complete_diagram(model: Chain, settings: ContinuationSettings) -> Diagram:
    """The report's bifurcation diagram over u_c: computed with ``settings`` and, where a branch was cut by
    ``max_points``, continued with 4x and then 16x the points (it may stay truncated; the report says so)."""
    return extended_diagram(Problem(model), DIAGRAM_RANGE, settings, seeds=DIAGRAM_SEEDS)


def truncation_note(diagrams: Mapping[str, Diagram], key: str) -> str:
    """A sentence on the branches of ``diagrams[key]`` still cut at the point limit; empty when there are none."""
    d = diagrams.get(key)
    if d is None or not d.truncated:
        return ""
    cut = d.truncated_branches()
    who = "the diagram without NES" if key == "none" else f"set {key[-1]}'s diagram"
    return (
        f"{len(cut)} branch(es) of {who} still stopped at the point limit after continuing with 16 times "
        f"the points ({cut}): what is read from it may miss what lies beyond."
    )


def fig8_story(diagram: Diagram, named: dict[str, SpecialPoint]) -> str | None:
    """Fig. 8's story when the diagram tells it: one periodic branch that starts at the Hopf point C, turns at
    the discontinuous folds E and then D (in that order along the branch) and ends on the Hopf point B. The
    sentence, from the branch's own start, special points and end; None when the branch does something else."""
    if len(diagram.periodic) != 1 or set(named) != set("BCDE"):
        return None
    b = diagram.periodic[0]
    start = getattr(b, "start", None) or {}
    folds = [sp.parameter_value for sp in b.special if sp.kind == "discontinuous_fold"]
    at = {name: p.parameter_value for name, p in named.items()}
    if not (
        start.get("kind") == "hopf"
        and abs(start.get(U, np.inf) - at["C"]) < 1e-6
        and folds == [at["E"], at["D"]]
        and b.end_reason == "hopf"
        and abs(b.points[-1].parameter_value - at["B"]) < 1e-3
    ):
        return None
    return (
        f"One periodic branch leaves C ({at['C']:.4f} V), turns at E ({at['E']:.4f} V) and at "
        f"D ({at['D']:.4f} V), and ends on B ({at['B']:.4f} V). "
    )


def _diagrams(ctx: Context) -> dict[str, Diagram]:
    cont = ctx.continuation
    return {
        key: ctx.cache.get(
            f"diagram_{key}",
            {"model": m.attrs(), "seeds": DIAGRAM_SEEDS, "range": DIAGRAM_RANGE, "settings": asdict(cont)},
            lambda m=m: complete_diagram(m, cont),
        )
        for key, m in ctx.models.items()
    }


def _fig8_rows(named: dict[str, SpecialPoint]) -> list[list[str]]:
    rows = [["u_E (end of the stuck set e1)", "-", f"{stuck_voltage(preset()):.4f}", ""]]
    for name, what in FIG8_POINTS:
        p = named.get(name)
        published = paper.FIG8_POINTS.get(name)
        criticality = getattr(p, "criticality", None)
        label = f"{name} ({what}" + (f", {criticality}" if criticality is not None else "") + ")"
        rows.append(
            [
                label,
                "-" if published is None else f"{published:g}",
                "not found" if p is None else f"{p.parameter_value:.4f}",
                difference(published, p.parameter_value) if (p is not None and published is not None) else "",
            ]
        )
    return rows


def _fig8_points(named: dict[str, SpecialPoint]) -> dict[str, dict[str, Any] | None]:
    """The points B-E as results.json holds them: voltage, type and, for a Hopf point, its criticality."""
    return {
        name: (None if p is None else {k: v for k, v in p.as_dict().items() if k in (U, "type", "criticality")})
        for name, p in ((n, named.get(n)) for n in "BCDE")
    }


def _fig8_caption(diagrams: dict[str, Diagram], named: dict[str, SpecialPoint], problems: list[str]) -> str:
    caption = (
        "Pseudo-arclength continuation of equilibria and of periodic orbits (shooting with saltation "
        "matrices), switched onto at the Hopf points. Stable solid, unstable dotted; max and min of "
        "omega_l. "
    )
    if not problems:
        caption += (
            fig8_story(diagrams["none"], named)
            or "The points B-E are found, but the periodic branches do not join them as in the paper. "
        )
    else:
        caption += "The paper's points could not all be named: " + "; ".join(problems) + ". "
    return caption + truncation_note(diagrams, "none")


def _special_counts(diagram: Diagram) -> dict[str, int]:
    counts: dict[str, int] = {}
    for p in diagram.points:
        if p.kind not in ("branch_end", "hopf"):
            counts[p.kind] = counts.get(p.kind, 0) + 1
    return dict(sorted(counts.items()))


def _fig12_caption(diagrams: dict[str, Diagram], counts: dict[str, dict[str, int]]) -> str:
    desc = "; ".join(
        f"set {key[-1]}: "
        + (
            ", ".join(f"{n} {t.replace('_', ' ')}{'s' if n != 1 else ''}" for t, n in c.items())
            or "no special points on the periodic branches"
        )
        for key, c in counts.items()
    )
    return (
        f"Special points found on the periodic branches: {desc}. "
        + " ".join(truncation_note(diagrams, k) for k in ("set1", "set2", "set3")).strip()
    )


def run(ctx: Context) -> StageResult:
    diagrams = _diagrams(ctx)
    fig08 = ctx.figure(plots.bifurcation_figure(diagrams["none"], "drill string without NES"), "fig08.png")
    fig12 = ctx.figure(plots.fig12(diagrams), "fig12.png")
    named, problems = plots.paper_point_names(diagrams["none"])
    counts = {key: _special_counts(d) for key, d in diagrams.items() if key != "none"}
    fig8 = Section(
        title="Fig. 8: bifurcation diagram without NES",
        images=[fig08],
        caption=_fig8_caption(diagrams, named, problems),
        table=Table(["point", "paper [V]", "drillnes [V]", "difference"], _fig8_rows(named)),
    )
    fig12_section = Section(
        title="Fig. 12: bifurcation diagrams with NES sets 1-3",
        images=[fig12],
        caption=_fig12_caption(diagrams, counts),
    )
    return StageResult(
        results={
            "fig8_points": _fig8_points(named),
            "fig8_label_problems": problems,
            "branch_ends": {key: [b.end_reason for b in d.periodic] for key, d in diagrams.items()},
            "fig12_special_points": counts,
        },
        sections=[fig8, fig12_section],
        product=diagrams,
    )


STAGE = Stage(
    key="diagrams",
    name="Figs. 8 and 12: bifurcation diagrams",
    title="Figs. 8 and 12: bifurcation diagrams",
    run=run,
)

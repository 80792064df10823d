"""The stage "Beyond the paper": an optimised NES against the paper's set 3 (verified by basin grids), the
robustness of both to the friction parameters, and a linear tuned mass damper of set 3's inertia. Every design
is scored on the bifurcation diagrams of the stage "Figs. 8 and 12" where it has one there."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

from ... import design, plots
from ...paper import CRITERION2_RANGE
from ...physics.presets import NES_PRESETS, nes, preset, rig
from ..profiles import DESIGN_MAX_MASS_RATIO, DESIGN_SEED, ROBUST_DROP_PP, ROBUST_REL_STD, ROBUST_SEED
from ..stage import Context, Section, Stage, StageResult, Table
from .diagrams import STAGE as DIAGRAMS
from .diagrams import complete_diagram

if TYPE_CHECKING:
    from ...continuation import Diagram
    from ...design import DesignScore
    from ...physics import Absorber

TITLE = "Beyond the paper: NES design optimisation, robustness, tuned mass damper"
HEADERS = [
    "design",
    "J_add / J_tot [%]",
    "criterion 1 [%]",
    "criterion 2 [%]",
    "criterion 3 [%]",
    "globally stable range [V]",
    "verified by basins",
]


@dataclass(frozen=True, kw_only=True)
class BestDesign:
    """The best design the search found against set 3, scored on its own diagram and checked by basin grids."""

    found: dict[str, Any]  # the search's record (k_nl, mass_ratio, c_a)
    score: DesignScore
    verification: dict[str, Any]


def _row(name: str, s: DesignScore, verified: str = "-") -> list[str]:
    return [
        name,
        f"{100 * s.mass_ratio:.2f}",
        f"{s.criterion1:.2f}",
        f"{s.criterion2:.2f}",
        f"{s.criterion3:.2f}",
        f"{s.globally_stable_range:.3f}",
        verified,
    ]


def _search(ctx: Context, references: dict[str, DesignScore], beat: DesignScore | None) -> design.DesignResult:
    """The design pipeline within the mass budget, its references scored on the report's diagrams; with
    ``beat``, constrained to beat that design. The best design is checked here, on its own diagram."""
    prof = ctx.profile
    inputs: dict[str, Any] = {"budget": prof.opt_budget, "seed": DESIGN_SEED, "max_mass_ratio": DESIGN_MAX_MASS_RATIO}
    scored = {name: asdict(s) for name, s in references.items()}

    def search() -> design.DesignResult:
        return design.design_absorbers(
            design.rig_problem(DESIGN_MAX_MASS_RATIO, beat),
            prof.opt_budget,
            seed=DESIGN_SEED,
            verify=False,
            scored_references=scored,
            **ctx.execution,
        )

    if beat is None:
        return ctx.cache.get("optimize_free", inputs, search)
    return ctx.cache.get("optimize", inputs | {"beat": asdict(beat)}, search)


def _best(ctx: Context, found: dict[str, Any] | None, diagrams: dict[str, Diagram]) -> BestDesign | None:
    """The best design found that beats set 3, scored on its own diagram and checked by basin grids, or None;
    its diagram is drawn beside sets 1 and 3."""
    if found is None:
        return None
    cont = ctx.continuation
    absorber = design.rig_design(preset(), found).absorbers[0]
    diagram = ctx.cache.get(
        "diagram_best",
        {"nes": asdict(absorber), "settings": asdict(cont)},
        lambda: complete_diagram(rig(absorber), cont),
    )
    score = design.evaluate(absorber, diagram=diagram)
    grid = max(8, ctx.profile.basin_grid // 3)
    check = ctx.cache.get(
        "verify_best", {"score": asdict(score), "grid": grid}, lambda: design.verify(score, grid=grid, **ctx.execution)
    )
    score.verified = check["verified"]
    ctx.figure(
        plots.compare_diagrams({"best found": diagram, "set 1": diagrams["set1"], "set 3": diagrams["set3"]}),
        "best_vs_sets.png",
    )
    return BestDesign(found=found, score=score, verification=check)


def _best_sentence(best: BestDesign, set3: DesignScore) -> str:
    score = best.score
    return (
        f"The best design found uses {100 * score.mass_ratio:.2f} % of J_tot and "
        + (
            "beats set 3 on all three criteria"
            if score.beats(set3)
            else "does not beat set 3 on all three criteria when scored on the report's diagram"
        )
        + f" (criterion 3: {score.criterion3:.2f} % against {set3.criterion3:.2f} %); basin grids "
        + ("confirm" if best.verification["verified"] else "do NOT confirm")
        + " its globally stable range."
    )


def _robustness(ctx: Context, name: str, absorber: Absorber) -> tuple[dict[str, Any], str]:
    """The friction Monte Carlo of one design: its entry of results.json and its sentence (the figure is drawn)."""
    prof = ctx.profile
    rob = ctx.cache.get(
        f"robustness_{name}",
        {
            "nes": asdict(absorber),
            "n": prof.robust_n,
            "rel_std": ROBUST_REL_STD,
            "seed": ROBUST_SEED,
            "drop_pp": ROBUST_DROP_PP,
        },
        lambda: design.robustness(
            rig(absorber), prof.robust_n, ROBUST_REL_STD, seed=ROBUST_SEED, drop_pp=ROBUST_DROP_PP, **ctx.execution
        ),
    )
    ctx.figure(plots.robustness_figure(rob), f"robustness_{name}.png")
    summary = {k: rob[k] for k in ("criterion1", "criterion2", "criterion3", "flagged", "share_losing_criterion3")}
    c3 = rob["criterion3"]
    sentence = (
        f"Robustness of {name} ({prof.robust_n} friction samples): criterion 3 "
        f"{c3['mean']:.1f} +- {c3['std']:.1f} % (min {c3['min']:.1f}); "
        f"{100 * rob['share_losing_criterion3']:.0f} % of the samples lose more than "
        f"{ROBUST_DROP_PP:g} pp" + ("; flagged as sensitive." if rob["flagged"] else "; not flagged.")
    )
    return summary, sentence


def _tuned_mass_damper(ctx: Context, set3: DesignScore) -> tuple[list[str], DesignScore, str]:
    """The linear TMD of set 3's inertia and damping tuned to the 2 V cycle: its row, score and sentence."""
    tuned, _ = design.tuned_absorbers(preset(nes="set3"))  # at the rig's own 2 V
    absorber = tuned.absorbers[0]
    cont = ctx.continuation
    tmd = ctx.cache.get(
        "tmd",
        {"absorber": asdict(absorber), "settings": asdict(cont)},
        lambda: design.evaluate(absorber, settings=cont),
    )
    row = _row(f"linear TMD, J_add and c_a of set 3, tuned to the 2 V cycle (k_lin={absorber.k_lin:.4g})", tmd)
    sentence = (
        f"The linear TMD of the same inertia reaches criteria {tmd.criterion1:.2f} / "
        f"{tmd.criterion2:.2f} / {tmd.criterion3:.2f} % against set 3's {set3.criterion1:.2f} / "
        f"{set3.criterion2:.2f} / {set3.criterion3:.2f} %, and a globally stable range of "
        f"{tmd.globally_stable_range:.3f} V against {set3.globally_stable_range:.3f} V."
    )
    return row, tmd, sentence


def _caption(ctx: Context, sentences: list[str]) -> str:
    prof = ctx.profile
    return (
        f"Optuna multi-objective search ({prof.opt_budget} designs, seed {DESIGN_SEED}, multivariate TPE) of "
        f"(k_nl, J_add, c_a) with J_add <= {100 * DESIGN_MAX_MASS_RATIO:g} % of J_tot, constrained to beat set 3 "
        f"on criteria 1-3 (pareto.png{'; pareto_free.png without that constraint' if prof.pareto_free else ''}): "
        f"minimise the mass ratio, maximise the voltage range in [{CRITERION2_RANGE[0]:g}, "
        f"{CRITERION2_RANGE[1]:g}] V with globally stable equilibria (continuation; cheap linear screen first). "
        "Every row is scored on the report's own bifurcation diagrams. 'Verified' means basin grids at voltages "
        f"in the claimed range reach the equilibrium everywhere. Robustness: {100 * ROBUST_REL_STD:g} % "
        f"standard deviation on {', '.join(design.uncertain_friction(preset()))}. " + " ".join(sentences)
    )


def run(ctx: Context) -> StageResult:
    diagrams = ctx.inputs[DIAGRAMS.key]
    # The reference designs are scored on the very diagrams of Table 8: one value per quantity.
    set1 = design.evaluate(NES_PRESETS["set1"], diagram=diagrams["set1"])
    set3 = design.evaluate(NES_PRESETS["set3"], diagram=diagrams["set3"])
    references = {"set1": set1, "set3": set3}
    refs = {
        "set 1": (set1.mass_ratio, set1.globally_stable_range),
        "set 3": (set3.mass_ratio, set3.globally_stable_range),
    }
    opt = _search(ctx, references, beat=set3)
    images = [ctx.figure(plots.pareto_figure(opt.as_dict(), refs), "pareto.png")]
    results: dict[str, Any] = {}
    if ctx.profile.pareto_free:
        free = _search(ctx, references, beat=None)
        images.append(ctx.figure(plots.pareto_figure(free.as_dict(), refs), "pareto_free.png"))
        results["pareto_free"] = free.pareto
    results["design_references"] = {"set1": asdict(set1), "set3": asdict(set3)}
    rows = [_row("set 1 (paper)", set1), _row("set 3 (paper)", set3)]
    sentences = [f"{len(opt.designs)} designs evaluated; {len(opt.pareto)} on the Pareto front."]
    robust = [("set3", NES_PRESETS["set3"])]
    best = _best(ctx, opt.best, diagrams)
    if best is not None:
        s = best.score
        rows.append(
            _row(
                f"best found (k_nl={best.found['k_nl']:.4g}, c_a={best.found['c_a']:.4g})",
                s,
                "yes" if best.verification["verified"] else "NO",
            )
        )
        images.append("best_vs_sets.png")
        sentences.append(_best_sentence(best, set3))
        results["best_design"] = {**asdict(s), "verification": best.verification}
        robust.append(("best", nes(s.k_nl, s.J_add, s.c_a)))
    else:
        sentences.append("No design found beats set 3 on all three criteria.")
    results["optimisation"] = {
        "budget": ctx.profile.opt_budget,
        "wall_s": opt.wall_s,
        "pareto": opt.pareto,
        "best_beating_set3": None if best is None else best.found,
        "designs_per_minute_per_core": opt.designs_per_minute_per_core,
    }
    for name, absorber in robust:
        results[f"robustness_{name}"], sentence = _robustness(ctx, name, absorber)
        images.append(f"robustness_{name}.png")
        sentences.append(sentence)
    tmd_row, tmd, sentence = _tuned_mass_damper(ctx, set3)
    rows.append(tmd_row)
    results["tmd"] = asdict(tmd)
    sentences.append(sentence)
    return StageResult(
        results=results,
        sections=[Section(title=TITLE, images=images, caption=_caption(ctx, sentences), table=Table(HEADERS, rows))],
    )


STAGE = Stage(key="nes_design", name="Beyond the paper: NES design", title=TITLE, run=run, inputs=(DIAGRAMS.key,))

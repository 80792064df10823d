"""The stage "Passive against active" (:mod:`drillnes.compare`): the table of every contender, one bifurcation
diagram per drive law, the stick fraction against the set point, and a conclusion read off the numbers."""

from __future__ import annotations

from typing import Any

from ... import compare, plots
from ..profiles import DESIGN_SEED
from ..stage import Context, Section, Stage, StageResult, Table

TITLE = "Passive against active: absorbers and top-drive controllers on one scale"
HEADERS = [
    "contender",
    "mass [%]",
    "criterion 1 [%]",
    "criterion 2 [%]",
    "criterion 3 [%]",
    "globally stable [rad/s]",
    "stuck [%]",
    "string torque [N m]",
    "drive torque [N m]",
    "drive power [W]",
]
ROBUST_HEADER = "stable range, friction Monte Carlo min / mean [rad/s]"


def _comparison(ctx: Context) -> dict[str, Any]:
    prof = ctx.profile
    return ctx.cache.get(
        "passive_active",
        {
            "budget": prof.compare_budget,
            "set_points": prof.compare_set_points,
            "robust": prof.compare_robust_n,
            "seed": DESIGN_SEED,
        },
        lambda: compare.compare_absorbers(
            prof.compare_budget, DESIGN_SEED, prof.compare_set_points, prof.compare_robust_n, **ctx.execution
        ),
    )


def _row(r: dict[str, Any], robust: bool) -> list[str]:
    rb = r.get("robustness")
    return [
        r["name"],
        f"{100 * r['mass_ratio']:.1f}",
        f"{r['criterion1']:.2f}",
        f"{r['criterion2']:.2f}",
        f"{r['criterion3']:.2f}",
        f"{r['stable_range']:.3f}",
        f"{100 * r['worst_stick_fraction']:.1f}",
        f"{r['peak_string_torque']:.3f}",
        f"{r['peak_drive_torque']:.2f}",
        f"{r['peak_drive_power']:.1f}",
    ] + (
        []
        if not robust
        else ["" if rb is None else f"{rb['stable_range']['min']:.3f} / {rb['stable_range']['mean']:.3f}"]
    )


def _conclusion(res: dict[str, Any]) -> str:
    records = res["contenders"]
    by = {r["name"]: r for r in records}
    best = max(records, key=lambda r: r["stable_range"])
    passive = max(
        (r for r in records if r["name"].endswith(", open loop") and r["absorber"] is not None),
        key=lambda r: r["stable_range"],
    )
    bare = {law: by[f"no absorber, {law}"] for law in ("open loop", "stiff PI", "impedance")}
    span = res["scale"]["span"][1]
    return (
        f"Over set points 0-{span:.3f} rad/s (Table 8's 0-3.83 V through the all-slip equilibrium's speed), the bare "
        f"rig is globally stable over {bare['open loop']['stable_range']:.3f} rad/s under the open-loop motor and "
        f"{bare['stiff PI']['stable_range']:.3f} rad/s under a stiff PI speed loop: holding the top's speed keeps "
        f"the lower disc's stick-slip (criterion 3 {bare['stiff PI']['criterion3']:.1f} %). The best passive "
        f"absorber on the open-loop rig, {passive['name'].rsplit(', ', 1)[0]}, reaches "
        f"{passive['stable_range']:.3f} rad/s (criterion 3 {passive['criterion3']:.1f} %); the impedance loop alone "
        f"reaches {bare['impedance']['stable_range']:.3f} rad/s (criterion 3 {bare['impedance']['criterion3']:.1f} "
        f"%), at a peak motor power of {bare['impedance']['peak_drive_power']:.1f} W against "
        f"{bare['open loop']['peak_drive_power']:.1f} W open loop. The widest globally stable range is "
        f"{best['name']}'s, {best['stable_range']:.3f} rad/s; at the lowest set points of the sweep every "
        f"contender still stick-slips (worst stuck share {100 * min(r['worst_stick_fraction'] for r in records):.0f} "
        "% or more)."
    )


def _caption(ctx: Context, res: dict[str, Any]) -> str:
    prof = ctx.profile
    searched = (
        f"the best of {prof.compare_budget} designs searched for each of the NES, TMD and NLTVA"
        if prof.compare_budget > 0
        else "a TMD and an NLTVA tuned to the bare rig's 2 V limit cycle (no search in this profile)"
    )
    return (
        "Every contender on the paper's rig (drillnes compare-absorbers): no absorber, NES sets 1 and 3, "
        f"{searched}, each under the open-loop motor, a stiff PI speed loop (bandwidth 10 w_n) and an impedance "
        "loop (Z = sqrt(k J_l), the soft-torque principle), w_n = sqrt(k / J_l). Criteria on the set-point axis "
        "(drillnes.compare); stuck = the largest share of the last 100 s of a run from rest that the bit is stuck, "
        f"over {prof.compare_set_points} set points; string, drive and power: peaks of a start-up to the 2 V set "
        "point. " + _conclusion(res)
    )


def run(ctx: Context) -> StageResult:
    res = _comparison(ctx)
    images = [
        ctx.figure(plots.stick_fraction_figure(res), "stick_fraction.png"),
        ctx.figure(plots.drive_law_diagrams(res["diagrams"]), "drive_laws.png"),
    ]
    records = res["contenders"]
    robust = any("robustness" in r for r in records)  # the Monte Carlo's column only when the profile runs it
    table = Table(HEADERS + ([ROBUST_HEADER] if robust else []), [_row(r, robust) for r in records])
    return StageResult(
        results={"passive_against_active": {k: v for k, v in res.items() if k != "diagrams"}},
        sections=[Section(title=TITLE, images=images, caption=_caption(ctx, res), table=table)],
    )


STAGE = Stage(key="passive_active", name="Passive against active", title=TITLE, run=run)

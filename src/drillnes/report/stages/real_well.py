"""The stage "A real well": Well B of Aarsnes & Shor (2018), its start-up with drillnes' exact side friction,
its off-bottom stick-slip with the source's friction law, and the set points without stick-slip, bare, with the
paper's set 3 scaled and with the best absorber searched."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ... import design, plots
from ...integrate import simulate
from ...physics.well import load_well_toml, preset_path
from ...steady import stick_slip_period, string_summary
from ..profiles import DESIGN_SEED
from ..stage import Context, Section, Stage, StageResult

if TYPE_CHECKING:
    from ...integrate import Trajectory
    from ...physics.well import Well

TITLE = "A real well: Well B of Aarsnes & Shor (2018)"
RPM = 60 / (2 * np.pi)  # rpm per rad/s


def _runs(ctx: Context, exact: Well, source: Well) -> dict[str, Trajectory]:
    h = ctx.profile.well_element_length
    return ctx.cache.get(
        "well_runs",
        {"element_length": h, "t_end": [60.0, 120.0]},
        lambda: {"startup": simulate(exact.chain(), None, 60.0), "stick_slip": simulate(source.chain(), None, 120.0)},
    )


def _study(ctx: Context, source: Well) -> dict[str, Any]:
    prof = ctx.profile
    return ctx.cache.get(
        "well_study",
        {
            "element_length": prof.well_element_length,
            "set_points": prof.well_set_points,
            "t_end": prof.well_t_end,
            "budget": prof.well_budget,
            "seed": DESIGN_SEED,
        },
        lambda: design.well_design_study(
            source,
            1,
            prof.well_set_points,
            prof.well_budget,
            DESIGN_SEED,
            prof.well_t_end,
            verify=False,
            **ctx.execution,
        ),
    )


def _summary(
    exact: Well, runs: dict[str, Trajectory], st: dict[str, Any], ss: dict[str, Any], study: dict[str, Any], h: float
) -> dict[str, Any]:
    """The section's entry of results.json."""
    best = study["best"]
    return {
        "element_length": h,
        "n_nodes": runs["startup"].chain.n_nodes,
        "break_away_torque": exact.break_away_torque(),
        "rotating_torque": exact.rotating_torque(),
        "break_away_twist": exact.break_away_twist(),
        "startup": st,
        "stick_slip": {
            **{k: ss[k] for k in ("drive_torque", "speeds", "break_aways")},
            "period": stick_slip_period(runs["stick_slip"], 60.0),
        },
        "stick_free_range_rpm": {
            "no_absorber": RPM * study["no_absorber"]["range"],
            "scaled_set3": RPM * study["scaled_set3"]["range"],
            "best": None if best is None else RPM * best["stick_free_range"],
        },
        "best": best,
        "scaled_set3": study["scaled_set3"]["absorber"],
    }


def _caption(ctx: Context, well: dict[str, Any]) -> str:
    prof = ctx.profile
    tau, phi, tau_min = well["break_away_torque"], well["break_away_twist"], well["rotating_torque"]
    st, ss, best = well["startup"], well["stick_slip"], well["best"]
    period, ranges = ss["period"], well["stick_free_range_rpm"]
    return (
        f"Well B (drillnes/presets/wellB.toml) lumped on elements of at most {well['element_length']:g} m "
        f"({well['n_nodes']} nodes), PI top drive ramping to 40 rpm, bit off bottom. Statics: the "
        f"break-away torque tau_max(0) = {tau / 1e3:.3f} kN m, the lowest rotating torque {tau_min / 1e3:.3f} kN m, "
        f"the twist phi_max(0) = {phi:.2f} rad. With drillnes' exact Coulomb side friction (well_startup.png) the "
        f"top-drive torque peaks at {st['drive_torque']['max'] / 1e3:.3f} kN m "
        f"({100 * st['drive_torque']['max'] / tau:.0f} % of tau_max(0): the string breaks loose from the top down, "
        f"its upper part already sliding) and the start-up settles towards steady rotation at "
        f"{st['drive_torque']['mean_tail'] / 1e3:.3f} kN m. With the source's friction law, the static level below "
        f"1.5 rad/s (well_stick_slip.png), the string stick-slips off bottom: "
        + (f"period {period:.2f} s, " if period else "")
        + f"torque swing {ss['drive_torque']['swing_tail'] / 1e3:.2f} kN m, bit between "
        f"{RPM * ss['speeds']['bit']['min']:.0f} and {RPM * ss['speeds']['bit']['max']:.0f} rpm. "
        f"Set points without stick-slip in 10-200 rpm ({prof.well_set_points} set points, runs of "
        f"{prof.well_t_end:g} s from rest, well_speed_range.png): {ranges['no_absorber']:.1f} rpm "
        f"without absorber, {ranges['scaled_set3']:.1f} rpm with the paper's set 3 scaled to 5 % of the "
        f"BHA's inertia at the bit"
        + (
            ""
            if best is None
            else f", {ranges['best']:.1f} rpm with the best of {prof.well_budget} designs searched "
            f"(depth {best['depths_md'][0]:.0f} m MD, J = {best['params']['absorber[0].J']:.3g} kg m^2, "
            f"k_nl = {best['params']['absorber[0].k_nl']:.3g} N m/rad^3, c = {best['params']['absorber[0].c']:.3g} "
            "N m s/rad)"
        )
        + "."
    )


def run(ctx: Context) -> StageResult:
    h = ctx.profile.well_element_length
    exact = load_well_toml(preset_path("wellB").read_text()).with_element_length(h)
    source = load_well_toml(preset_path("wellB_source_friction").read_text()).with_element_length(h)
    runs = _runs(ctx, exact, source)
    st, ss = string_summary(runs["startup"], 45.0), string_summary(runs["stick_slip"], 60.0)
    images = [
        ctx.figure(plots.well_figure(runs["startup"], st), "well_startup.png"),
        ctx.figure(plots.well_figure(runs["stick_slip"], ss), "well_stick_slip.png"),
    ]
    study = _study(ctx, source)
    images.append(ctx.figure(plots.speed_range_figure(study), "well_speed_range.png"))
    well = _summary(exact, runs, st, ss, study, h)
    return StageResult(
        results={"real_well": well}, sections=[Section(title=TITLE, images=images, caption=_caption(ctx, well))]
    )


STAGE = Stage(key="real_well", name="A real well", title=TITLE, run=run)

"""The stage "Figs. 9 and 11": runs from rest at 2 V and 0.16 V without NES, and at 2 V with NES set 1."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ... import plots
from ...integrate import simulate
from ...physics.presets import preset
from ...steady import classify
from ..stage import Context, Section, Stage, StageResult
from .phrases import describe

if TYPE_CHECKING:
    from ...integrate import Trajectory
    from ...steady import SteadyState


def _runs(ctx: Context) -> dict[str, Trajectory]:
    return ctx.cache.get(
        "timeseries",
        {"u": [2.0, 0.16], "models": [preset().attrs(), preset(nes="set1").attrs()]},
        lambda: {
            "lc": simulate(preset(), 2.0, 100.0),
            "eq": simulate(preset(), 0.16, 200.0),
            "no_nes": simulate(preset(), 2.0, 400.0),
            "set1": simulate(preset(nes="set1"), 2.0, 400.0),
        },
    )


def _summary(runs: dict[str, Trajectory], steady: dict[str, SteadyState]) -> dict[str, Any]:
    return {
        k: {
            "u_c": float(runs[k].drive_value),
            "t_end": float(runs[k].t_final),
            **{f: getattr(s, f) for f in ("kind", "period", "bit_max", "stick_fraction")},
        }
        for k, s in steady.items()
    }


def _fig11_caption(runs: dict[str, Trajectory], steady: dict[str, SteadyState]) -> str:
    caption = (
        f"From rest over 400 s. Without NES the run ends on {describe(steady['no_nes'])}; with NES set 1 "
        f"on {describe(steady['set1'])}."
    )
    set1 = runs["set1"]
    if steady["set1"].kind == "equilibrium":
        late = set1.t >= set1.t_final - 100.0
        a_first, a_last = abs(set1.y[3, late][0]), abs(set1.y[3, late][-1])
        if a_last < a_first:
            caption += (
                f" The NES twist still creeps towards zero (|alpha_a| from {a_first:.3g} to "
                f"{a_last:.3g} rad over the last 100 s): the cubic spring has no linear stiffness."
            )
    return caption


def run(ctx: Context) -> StageResult:
    runs = _runs(ctx)
    steady = {k: classify(tr) for k, tr in runs.items()}
    summary = _summary(runs, steady)
    fig09 = ctx.figure(
        plots.time_series(
            [runs["lc"], runs["eq"]], [f"(a) 2 V: {steady['lc'].kind}", f"(b) 0.16 V: {steady['eq'].kind}"]
        ),
        "fig09.png",
    )
    fig11 = ctx.figure(
        plots.time_series(
            [runs["no_nes"], runs["set1"]],
            [f"(a) no NES: {steady['no_nes'].kind}", f"(b) NES set 1: {steady['set1'].kind}"],
        ),
        "fig11.png",
    )
    fig09_caption = (
        f"Event-driven integration from rest. Over {runs['lc'].t_final:g} s at 2 V the run "
        f"ends on {describe(steady['lc'])}; over {runs['eq'].t_final:g} s at 0.16 V on "
        f"{describe(steady['eq'])}."
    )
    return StageResult(
        results={"time_series": summary},
        sections=[
            Section(title="Fig. 9: 2 V and 0.16 V from rest, without NES", images=[fig09], caption=fig09_caption),
            Section(
                title="Fig. 11: 2 V without NES and with NES set 1",
                images=[fig11],
                caption=_fig11_caption(runs, steady),
            ),
        ],
    )


STAGE = Stage(key="time_series", name="Figs. 9 and 11: time series", title="Figs. 9 and 11: time series", run=run)

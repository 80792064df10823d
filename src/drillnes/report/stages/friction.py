"""The stage "Figs. 5-6": the friction laws of Table 2."""

from __future__ import annotations

from ... import plots
from ...physics.presets import preset
from ..stage import Context, Section, Stage, StageResult


def run(ctx: Context) -> StageResult:
    figure = ctx.figure(plots.friction_curves(preset()), "fig05_06.png")
    return StageResult(
        sections=[
            Section(
                title="Figs. 5 and 6: friction laws",
                images=[figure],
                caption="Set-valued friction at zero speed (vertical segments), Eqs. (2)-(5), Table 2.",
            )
        ]
    )


STAGE = Stage(key="friction", name="Figs. 5-6: friction laws", title="Figs. 5 and 6: friction laws", run=run)

"""The stage "Figs. 15 and 16": wavelet scalograms of runs from rest with NES sets 1 and 2, their resonance
captures, and the energy the NES dissipates."""

from __future__ import annotations

from typing import Any

from ... import plots
from ...energy import energy_budget
from ...integrate import SolverSettings, simulate
from ...steady import classify
from ...wavelet import analyse
from ..stage import Context, Section, Stage, StageResult, Table
from .phrases import describe

#: The runs: voltage, NES set (a key of Context.models), the scalogram's file and the energy figure's.
RUNS = (
    (2.0, "set1", "fig15.png", "energy15.png"),
    (1.5, "set2", "fig16.png", "energy16.png"),
)
HEADERS = [
    "u_c [V]",
    "NES",
    "steady state",
    "resonance captures",
    "motor work dissipated by the NES",
    "energy balance residual",
]


def _analysed(ctx: Context, u: float, key: str, fig: str, efig: str) -> tuple[list[str], dict[str, Any], str]:
    """One run's row of the table, its entry of results.json and its caption (the figures are drawn)."""
    m = ctx.models[key]
    tr = ctx.cache.get(
        f"wavelet_traj_{u}_{key}",
        {"model": m.attrs(), "u": u},
        lambda: simulate(m, u, 400.0, settings=SolverSettings(rtol=1e-11, atol=1e-13)),
    )
    res = analyse(tr)
    b = energy_budget(tr)
    s = classify(tr)
    ctx.figure(plots.scalogram_figure(res, f"u_c = {u:g} V, NES {key}"), fig)
    ctx.figure(plots.energy_figure(b, f"u_c = {u:g} V, NES {key}"), efig)
    caps = res["capture_intervals"]
    text = "; ".join(f"{c['ratio']} {c['t_start']:.1f}-{c['t_end']:.1f} s" for c in caps) or "none"
    row = [f"{u:g}", key, s.kind, text, f"{100 * b.nes_dissipated_share:.3f} %", f"{b.relative_residual:.1e}"]
    entry = {
        "steady": s.kind,
        "capture_intervals": caps,
        "nes_dissipated_share": b.nes_dissipated_share,
        "balance_residual": b.relative_residual,
    }
    captured = sum(c["t_end"] - c["t_start"] for c in caps)
    locked_to_end = bool(caps) and caps[-1]["t_end"] >= tr.t_final - 0.2 * (tr.t_final - tr.t[0])
    when = (
        ""
        if not caps
        else " until the end of the run"
        if locked_to_end
        else f", during the transient ({captured:.1f} s in all)"
    )
    caption = (
        f"Morlet scalograms and ridges of omega_l and omega_a over 400 s from rest. The run ends "
        f"on {describe(s)}. Resonance captures (frequencies locked, shaded): {text}{when}. The "
        f"NES dashpot dissipates {100 * b.nes_dissipated_share:.3f} % of the motor work; the "
        f"energy balance closes to {b.relative_residual:.1e}."
    )
    return row, entry, caption


def run(ctx: Context) -> StageResult:
    rows, results, captions = [], {}, {}
    for u, key, fig, efig in RUNS:
        row, results[f"wavelet_{key}"], captions[key] = _analysed(ctx, u, key, fig, efig)
        rows.append(row)
    return StageResult(
        results=results,
        sections=[
            Section(
                title="Fig. 15: instantaneous frequencies at 2 V, set 1",
                images=["fig15.png", "energy15.png"],
                caption=captions["set1"],
                table=Table(HEADERS, rows),
            ),
            Section(
                title="Fig. 16: instantaneous frequencies at 1.5 V, set 2",
                images=["fig16.png", "energy16.png"],
                caption=captions["set2"],
            ),
        ],
    )


STAGE = Stage(
    key="wavelets", name="Figs. 15 and 16: wavelets and energy", title="Figs. 15 and 16: wavelets and energy", run=run
)

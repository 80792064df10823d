"""The stage "Figs. 13 and 14": basins of attraction at 2 V and 1.65 V, without NES and with the NES sets."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any

from ... import plots
from ...batch import BatchSettings, basin_grid
from ...equilibria import equilibrium
from ..stage import Context, Section, Stage, StageResult, Table

if TYPE_CHECKING:
    import xarray as xr

#: The figures: the voltage, the models (keys of Context.models), the file and the section's title.
FIGURES = (
    (2.0, ("none", "set1", "set2", "set3"), "fig13.png", "Fig. 13: basins at 2 V (no NES, sets 1, 2, 3)"),
    (1.65, ("none", "set1", "set3"), "fig14.png", "Fig. 14: basins at 1.65 V (no NES, sets 1, 3)"),
)
#: The steady-state kinds of a basin run, in the columns of the table.
KINDS = ("equilibrium", "periodic", "unsettled", "complex", "failed")


def _share(fractions: dict[str, Any], kind: str) -> str:
    f = fractions.get(kind)
    if not f:
        return "none"
    lo, hi = f["ci95"]
    if f["count"] == 0:
        return "none"
    return "all" if f["fraction"] == 1.0 else f"{100 * f['fraction']:.1f} % (95 % CI {100 * lo:.1f}-{100 * hi:.1f} %)"


def _rest(fractions: dict[str, Any]) -> str:
    parts = [
        f"{fractions[k]['count']} {k}" for k in ("unsettled", "complex", "failed") if fractions.get(k, {}).get("count")
    ]
    return f" (runs left: {', '.join(parts)})" if parts else ""


def _pct(entry: dict[str, Any] | None) -> str:
    if not entry or not entry.get("count"):
        return "-"
    lo, hi = entry["ci95"]
    return f"{100 * entry['fraction']:.1f} % ({100 * lo:.1f}-{100 * hi:.1f})"


def _basins(ctx: Context, settings: BatchSettings) -> dict[tuple[float, str], xr.Dataset]:
    """The basin grids of every figure, keyed by (voltage, model), each figure drawn once its grids are in."""
    shape = (ctx.profile.basin_grid, ctx.profile.basin_grid)
    basins: dict[tuple[float, str], xr.Dataset] = {}
    for u, keys, fig, _ in FIGURES:
        dss: list[tuple[xr.Dataset, str]] = []
        for key in keys:
            m = ctx.models[key]
            ds = ctx.cache.get(
                f"basin_{u}_{key}",
                {"model": m.attrs(), "u": u, "shape": shape, "settings": settings.attrs()},
                lambda m=m, u=u: basin_grid(m, u, shape, settings=settings, **ctx.execution),
            )
            basins[(u, key)] = ds
            dss.append((ds, f"{key}"))
        ctx.figure(plots.basin_panels(dss, f"u_c = {u:g} V"), fig)
    return basins


def _sentence(ctx: Context, u: float, key: str, fractions: dict[str, Any]) -> str:
    e = equilibrium(ctx.models[key], u)
    return (
        f"{'no NES' if key == 'none' else 'NES ' + key}: the equilibrium is locally "
        f"{'stable' if e.stable else 'unstable'} and attracts "
        f"{_share(fractions, 'equilibrium')} of the grid, a periodic orbit "
        f"{_share(fractions, 'periodic')}" + _rest(fractions)
    )


def run(ctx: Context) -> StageResult:
    prof = ctx.profile
    settings = BatchSettings(t_end=prof.basin_t_end, tail=min(75.0, 0.25 * prof.basin_t_end))
    basins = _basins(ctx, settings)
    fractions = {(u, k): json.loads(ds.attrs["fractions"]) for (u, k), ds in basins.items()}
    table = Table(
        ["u_c [V]", "NES", "equilibrium (95 % CI)", "periodic (95 % CI)", "unsettled", "complex", "failed"],
        [[f"{u:g}", key] + [_pct(f.get(kind)) for kind in KINDS] for (u, key), f in fractions.items()],
    )
    grid_note = (
        f"Initial (omega_l, alpha) on a {prof.basin_grid} x {prof.basin_grid} grid, other states zero, "
        f"{prof.basin_t_end:g} s per run, steady state judged over the last {settings.tail:g} s; blue "
        "equilibrium, red periodic, grey unsettled (the transient has not ended), purple complex "
        "(bounded, non-repeating Poincare section). "
    )
    sections = [
        Section(
            title=title,
            images=[fig],
            caption=grid_note + "; ".join(_sentence(ctx, u, key, fractions[(u, key)]) for key in keys) + ".",
            table=table if u == 1.65 else None,
        )
        for u, keys, fig, title in FIGURES
    ]
    return StageResult(
        results={"basin_fractions": {f"{u:g}V_{k}": f for (u, k), f in fractions.items()}}, sections=sections
    )


STAGE = Stage(
    key="basins", name="Figs. 13 and 14: basins of attraction", title="Figs. 13 and 14: basins of attraction", run=run
)

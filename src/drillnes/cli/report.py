"""The command that reproduces the paper: every figure and table into one report."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import SchedulerOption, WorkersOption, _errors, _execution, _hold, _on_interrupt

app = typer.Typer()


@app.command()
@_errors
def reproduce(
    quick: bool = typer.Option(False, "--quick", help="coarser grids, about 5 minutes on 2 cores"),
    out: Path = typer.Option(Path("report"), "--out", help="directory for index.html, figures, results.json"),
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
) -> None:
    """Regenerate every figure and table of the paper into DIR/index.html, beside the paper's values: the paper's
    rig, with no model file (a chain or a well: the other commands' --model)."""
    from ..report import check_report_directory
    from ..report import reproduce as run

    check_report_directory(out)
    _hold(out, "--out")
    scheduler = _execution(workers, scheduler)["scheduler"]
    _on_interrupt(f"rerun the same command to continue: finished stages are cached in {str(out / 'cache')!r}")
    res = run(out, "quick" if quick else "full", workers, scheduler)
    typer.echo(f"report written to {out / 'index.html'} in {res['wall_s']:.1f} s")
    for key, vals in res.get("table8", {}).items():
        typer.echo(f"Table 8 {key}: " + ", ".join(f"{k} {v:.2f} %" for k, v in vals.items()))
    if res["failed_stages"]:
        for name, err in res["failed_stages"].items():
            typer.echo(f"drillnes: error: stage {name!r} failed: {err}", err=True)
        raise typer.Exit(1)

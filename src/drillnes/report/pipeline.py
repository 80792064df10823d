"""The loop that runs the report's stages in order: progress, wall times, failed and skipped stages; and
:func:`reproduce`, which runs it and writes ``results.json`` and ``index.html``."""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import progress
from ..atomic import atomic_write_text
from ..continuation import ContinuationSettings
from ..physics.presets import preset
from ..version import __version__
from .cache import Cache, source_hash
from .output import check_report_directory, write_results
from .profiles import PROFILES
from .render import render_page
from .stage import Context, Section, Stage, StageResult, StageSkipped
from .stages import STAGES


@dataclass(kw_only=True)
class Run:
    """What the stages of one run gave, in their order."""

    sections: list[Section] = field(default_factory=list)
    results: dict[str, Any] = field(default_factory=dict)  # the stages' entries of results.json
    products: dict[str, Any] = field(default_factory=dict)  # by stage key, for the stages that read them
    wall_s: dict[str, float] = field(default_factory=dict)  # by stage name
    failed: dict[str, str] = field(default_factory=dict)  # stage name -> its error

    def add(self, stage: Stage, result: StageResult) -> None:
        self.sections.extend(result.sections)
        self.results.update(result.results)
        self.products[stage.key] = result.product

    def fail(self, stage: Stage, error: str) -> None:
        self.failed[stage.name] = error
        self.sections.append(Section(title=stage.title, error=error))
        progress.message(f"stage {stage.name}: {error}")


def _check_inputs(stages: Sequence[Stage]) -> None:
    """Every stage reads the products of earlier stages only."""
    earlier: set[str] = set()
    for stage in stages:
        unknown = [key for key in stage.inputs if key not in earlier]
        if unknown:
            raise ValueError(f"stage {stage.name!r} reads {unknown}, which no earlier stage makes")
        earlier.add(stage.key)


def _run_stage(stage: Stage, context: Context, run: Run, names: dict[str, str]) -> StageResult:
    with progress.task(f"stage {stage.name}"):  # says "failed" or "interrupted" when the stage raises
        missing = [names[key] for key in stage.inputs if key not in run.products]
        if missing:
            raise StageSkipped(
                f"skipped: it needs the results of the failed stage {', '.join(repr(m) for m in missing)}"
            )
        return stage.run(dataclasses.replace(context, inputs={key: run.products[key] for key in stage.inputs}))


def run_stages(stages: Sequence[Stage], context: Context) -> Run:
    """Run ``stages`` in order. A stage that raises is recorded with its error (its section says so) and the
    others go on; a stage whose inputs a failed stage should have made is skipped, and recorded the same way.
    An interruption (KeyboardInterrupt) stops the run: what the cache holds by then is kept."""
    _check_inputs(stages)
    names = {stage.key: stage.name for stage in stages}
    run = Run()
    with progress.task("drillnes reproduce: stages", total=len(stages)) as overall:
        for stage in stages:
            started = time.perf_counter()
            try:
                result = _run_stage(stage, context, run, names)
            except Exception as exc:
                run.fail(stage, str(exc) if isinstance(exc, StageSkipped) else f"{type(exc).__name__}: {exc}")
            else:
                run.add(stage, result)
            run.wall_s[stage.name] = time.perf_counter() - started
            overall.advance()
    return run


def reproduce(
    out_dir: str | os.PathLike[str], profile: str = "full", workers: int | None = None, scheduler: str | None = None
) -> dict[str, Any]:
    """Run every stage, write the figures, ``index.html`` and ``results.json`` into ``out_dir``.

    A stage that raises is recorded in ``results["failed_stages"]`` (stage name -> error) and marked in the
    report; stages that need its results are skipped and marked too. Interrupts are not caught."""
    prof = PROFILES[profile]
    out = Path(out_dir)
    check_report_directory(out)
    out.mkdir(parents=True, exist_ok=True)
    cache = Cache(out, prof)
    context = Context(
        profile=prof,
        out=out,
        cache=cache,
        workers=workers,
        scheduler=scheduler,
        models={"none": preset(), "set1": preset(nes="set1"), "set2": preset(nes="set2"), "set3": preset(nes="set3")},
        continuation=ContinuationSettings(max_points=prof.max_points),
    )
    started = time.perf_counter()
    run = run_stages(STAGES, context)
    results: dict[str, Any] = {
        "profile": profile,
        "drillnes_version": __version__,
        "source_hash": source_hash(),
        **run.results,
        "wall_s": time.perf_counter() - started,
        "stage_wall_s": run.wall_s,
        "cache_hits": cache.hits,
        "cache_unreadable_recomputed": cache.recomputed_unreadable,
        "failed_stages": run.failed,
    }
    write_results(out / "results.json", results)
    atomic_write_text(out / "index.html", render_page(run.sections, results, prof))
    return results

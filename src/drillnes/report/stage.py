"""What a stage of the report is: the context it runs in, what it returns, and how it is declared.

A stage reads the run's settings and the products of the earlier stages it names among its ``inputs``, computes
through the library (and the cache), draws its figures into the report directory, and returns a
:class:`StageResult`: its entries of ``results.json``, its sections of the page, and its product for the
stages after it. The pipeline (:mod:`drillnes.report.pipeline`) runs the stages in order."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .. import plots

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..continuation import ContinuationSettings
    from ..physics import Chain
    from .cache import Cache
    from .profiles import Profile


@dataclass(frozen=True)
class Table:
    """A table of the page: its column headers and its rows, as the text of each cell."""

    headers: Sequence[str]
    rows: Sequence[Sequence[str]]


@dataclass(frozen=True, kw_only=True)
class Section:
    """A section of the page: a heading, figures (file names in the report directory), a caption and a table;
    or the heading and error of a stage that failed."""

    title: str
    images: Sequence[str] = ()
    caption: str = ""
    table: Table | None = None
    error: str | None = None  # the stage failed with this error


@dataclass(frozen=True, kw_only=True)
class StageResult:
    """What a stage adds to the report."""

    sections: Sequence[Section]  # on the page, in this order
    results: Mapping[str, Any] = field(default_factory=dict)  # entries of results.json, in this order
    product: Any = None  # what the stages that name this one among their inputs read


@dataclass(frozen=True, kw_only=True)
class Context:
    """The settings of a run, shared by every stage, and the products of the earlier stages one stage reads."""

    profile: Profile
    out: Path  # the report directory
    cache: Cache
    workers: int | None
    scheduler: str | None
    models: Mapping[str, Chain]  # the paper's rig without NES ("none") and with each NES set ("set1"-"set3")
    continuation: ContinuationSettings
    inputs: Mapping[str, Any] = field(default_factory=dict)  # the products of the stages named by Stage.inputs

    @property
    def execution(self) -> dict[str, Any]:
        """How parallel work runs, as the keywords of the library's batch functions."""
        return {"workers": self.workers, "scheduler": self.scheduler}

    def figure(self, fig: Figure, name: str) -> str:
        """Write ``fig`` into the report directory (a directory drillnes made for the report, so its own figures
        are replaced), and return its file name."""
        plots.save(fig, self.out / name, in_own_directory=True)
        return name


@dataclass(frozen=True, kw_only=True)
class Stage:
    """One stage of the report."""

    key: str  # how a later stage names this one among its inputs
    name: str  # in progress messages, ``stage_wall_s`` and ``failed_stages``
    title: str  # the heading of its section when it fails
    run: Callable[[Context], StageResult]
    inputs: tuple[str, ...] = ()  # keys of earlier stages whose products ``run`` reads (``Context.inputs``)


class StageSkipped(RuntimeError):
    """A stage could not run because a stage it needs failed."""

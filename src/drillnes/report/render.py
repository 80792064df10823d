"""The report's page, ``index.html``: the Jinja2 template ``templates/index.html`` filled in with the sections
of the stages and the record of the run (command, cache hits, stage times, versions). Every value is escaped."""

from __future__ import annotations

import functools
import platform
import shlex
import sys
from collections.abc import Sequence
from typing import Any

import jinja2

from ..version import __version__
from .cache import library_versions, source_hash
from .profiles import Profile
from .stage import Section


@functools.cache
def _template() -> jinja2.Template:
    environment = jinja2.Environment(
        loader=jinja2.PackageLoader("drillnes.report", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,  # a name the template misspells fails the render, not the page
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )
    return environment.get_template("index.html")


def versions() -> dict[str, str]:
    """The versions the report was computed with: drillnes (and its source's hash), the libraries, the platform."""
    import matplotlib
    import xarray

    return {
        "drillnes": __version__,
        "drillnes source (sha256)": source_hash()[:16],
        **library_versions(),
        "xarray": xarray.__version__,
        "matplotlib": matplotlib.__version__,
        "platform": platform.platform(),
    }


def command_line() -> str:
    """The command that made the report, as a shell would take it (``drillnes reproduce`` when called as a
    library)."""
    argv = ["drillnes"] + sys.argv[1:] if sys.argv and "drillnes" in sys.argv[0] else ["drillnes", "reproduce"]
    return " ".join(shlex.quote(a) for a in argv)


def render_page(sections: Sequence[Section], results: dict[str, Any], profile: Profile) -> str:
    """``index.html`` for the sections of a run and its ``results`` (wall times, cache hits, failed stages)."""
    failed = results["failed_stages"]
    return _template().render(
        version=__version__,
        profile=profile.name,
        wall_s=f"{results['wall_s']:.1f}",
        failed=list(failed),
        sections=sections,
        command=command_line(),
        cache_hits=", ".join(results["cache_hits"]) or "none",
        stage_rows=[
            [name, f"{wall:.1f}", "FAILED" if name in failed else "ok"]
            for name, wall in results["stage_wall_s"].items()
        ],
        versions=sorted(versions().items()),
    )

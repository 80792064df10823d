"""The report directory: which one may be written, and ``results.json`` in it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import atomic_write_text
from ..errors import ParameterError
from ..io import written_by_drillnes
from .cache import CACHE_MARKER


def check_report_directory(out: Path) -> None:
    """Refuse (ParameterError) a report directory that is a file, or that holds anything while it is not a report
    drillnes wrote (its ``results.json``, ``index.html`` or the marker of its stage cache, recognised by
    :func:`drillnes.io.written_by_drillnes`): a report replaces its own files only."""
    if not out.resolve().parent.is_dir():
        raise ParameterError(f"report directory: {str(out.resolve().parent)!r} does not exist")
    if out.exists() and not out.is_dir():
        raise ParameterError(f"report directory: {str(out)!r} is a file, not a directory")
    if not out.exists() or not any(out.iterdir()):
        return
    if not any(written_by_drillnes(out / name) for name in ("results.json", "index.html", f"cache/{CACHE_MARKER}")):
        raise ParameterError(
            f"report directory: {str(out)!r} holds files that are not a drillnes report; name a new or empty directory"
        )


def _json_default(o: object) -> object:
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def write_results(path: Path, results: dict[str, Any]) -> None:
    """Write ``results.json`` atomically; numpy scalars and arrays become JSON numbers and lists."""
    atomic_write_text(path, json.dumps(results, indent=1, default=_json_default))

"""The report's stage cache: results stored in ``OUT/cache``, one pickle per computation, under a key made of
the computation's name, its inputs, the profile, a hash of drillnes's own source and the versions of the
numerical libraries, so a rerun reuses only what the same code computed from the same inputs.

Each entry is written atomically (a temporary file beside it, then renamed), so an interrupted run leaves whole
entries only, which the next run takes up. An entry that cannot be read is computed again, with a warning."""

from __future__ import annotations

import functools
import hashlib
import json
import pickle
import platform
import warnings
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from ..atomic import atomic_write_text, atomic_write_with
from ..version import __version__
from .profiles import Profile

T = TypeVar("T")

#: The file that marks a report's stage cache (and so its directory) as drillnes'.
CACHE_MARKER = "manifest.json"


@functools.lru_cache(maxsize=1)
def source_hash() -> str:
    """SHA-256 of drillnes's own source files: any edit of the code invalidates every cached result."""
    root = Path(__file__).resolve().parent.parent  # the drillnes package
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def library_versions() -> dict[str, str]:
    """The versions of the numerical libraries, which can change a computed result."""
    import numba
    import scipy

    return {
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "python": platform.python_version(),
    }


class Cache:
    """Stage results keyed by everything that could change them (see the module docstring)."""

    def __init__(self, directory: Path, profile: Profile) -> None:
        self.dir = directory / "cache"
        self.dir.mkdir(parents=True, exist_ok=True)
        marker = self.dir / CACHE_MARKER
        if not marker.exists():  # says the report directory is drillnes' own before the report is written
            atomic_write_text(marker, json.dumps({"drillnes_version": __version__, "what": "a report's stage cache"}))
        self.profile = profile
        self.hits: list[str] = []
        self.recomputed_unreadable: list[str] = []
        self._code = {"source": source_hash(), "drillnes": __version__, **library_versions()}

    def key(self, stage: str, inputs: dict[str, Any]) -> str:
        blob = json.dumps(
            {"stage": stage, "inputs": inputs, "profile": asdict(self.profile), "code": self._code},
            sort_keys=True,
            default=str,
        )
        return hashlib.sha256(blob.encode()).hexdigest()[:20]

    def _path(self, stage: str, inputs: dict[str, Any]) -> Path:
        return self.dir / f"{stage}-{self.key(stage, inputs)}.pkl"

    def lookup(self, stage: str, inputs: dict[str, Any]) -> tuple[bool, Any]:
        """(True, value) for a stored, readable entry; (False, None) otherwise (an unreadable one is reported)."""
        path = self._path(stage, inputs)
        if not path.exists():
            return False, None
        try:
            with open(path, "rb") as fh:
                value = pickle.load(fh)
        except Exception as exc:  # a corrupt, truncated or outdated pickle: compute it again
            warnings.warn(
                f"cache entry {path.name} cannot be read ({type(exc).__name__}: {exc}); computing it again",
                RuntimeWarning,
                stacklevel=3,
            )
            self.recomputed_unreadable.append(stage)
            return False, None
        self.hits.append(stage)
        return True, value

    def store(self, stage: str, inputs: dict[str, Any], value: object) -> None:
        atomic_write_with(self._path(stage, inputs), lambda tmp: Path(tmp).write_bytes(pickle.dumps(value)))

    def get(self, stage: str, inputs: dict[str, Any], compute: Callable[..., T]) -> T:
        value: T
        hit, value = self.lookup(stage, inputs)
        if not hit:
            value = compute()
            self.store(stage, inputs, value)
        return value

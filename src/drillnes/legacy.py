"""Old result keys and their new names, kept for one release so that existing scripts keep working.

When a key of the results (``--json`` output, ``results.json``, netCDF variables and attributes) is renamed,
its old name goes into :data:`LEGACY_KEYS`, and :func:`upgrade` maps a result written under the old names onto
the new ones; ``benchmarks/results_against_reference.py`` compares results with a stored copy through it.
"""

from __future__ import annotations

from typing import Any

#: Old key (a dotted path's last part) -> new key.
LEGACY_KEYS: dict[str, str] = {}


def upgrade(result: Any) -> Any:
    """``result`` (nested dicts and lists, as read from JSON) with every old key of :data:`LEGACY_KEYS` renamed."""
    if isinstance(result, dict):
        return {LEGACY_KEYS.get(k, k): upgrade(v) for k, v in result.items()}
    if isinstance(result, list):
        return [upgrade(v) for v in result]
    return result

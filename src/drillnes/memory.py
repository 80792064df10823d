"""The memory a computation may take: what the system has available to this process (within a cgroup limit), and
the check that a planned allocation fits before it is made. Loads no numpy.
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import ParameterError


def available_memory() -> int | None:
    """Bytes of memory available to this process (MemAvailable, within a cgroup limit), None if unknown."""
    avail = None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            avail = None
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit != "max":
            used = int(Path("/sys/fs/cgroup/memory.current").read_text())
            # The page cache counts as used but is given back under pressure (like MemAvailable).
            for line in Path("/sys/fs/cgroup/memory.stat").read_text().splitlines():
                if line.startswith("inactive_file "):
                    used -= int(line.split()[1])
            room = int(limit) - used
            avail = room if avail is None else min(avail, room)
    except (OSError, ValueError):
        pass
    return avail


def readable_size(n: float) -> str:
    """``n`` bytes in decimal units, three digits: ``1.5 GB``."""
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} B"


def check_memory(need: float, what: str, advice: str) -> None:
    """Raise a ParameterError when ``need`` bytes exceed 80 % of the memory available, before allocating."""
    avail = available_memory()
    if avail is not None and need > 0.8 * avail:
        raise ParameterError(
            f"{what} would need about {readable_size(need)} of memory, more than the {readable_size(avail)} available; {advice}"
        )

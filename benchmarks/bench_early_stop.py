"""Hand-run benchmark of early-stopping basins. Not part of the test suite. Run::

    python benchmarks/bench_early_stop.py [--grid 100] [--workers 2] [--repeat 1]

For the 100 x 100 basin at 2 V (300 s per trajectory), with NES set 1 and without NES, it times the whole
process of ``drillnes basins --u 2 [--nes set1] --grid 100x100 --json`` twice in the same run: with
``--no-early-stop`` (every trajectory runs its full 300 s: the baseline) and with early stopping (the default).
It prints the wall times, their ratio, when the early runs ended (median and 95th percentile of ``t_final``), and
whether the two grids agree point by point (the kind and the attractor of every initial state). The
targets: set 1 in at most 1.5 s, no NES in at most 5 s, the classification identical.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import xarray as xr

CASES = {"NES set 1": ["--nes", "set1"], "no NES": []}


def run(grid: int, extra: list[str], early: bool, out: Path, workers: int) -> float:
    cmd = [
        sys.executable,
        "-m",
        "drillnes.cli",
        "basins",
        "--u",
        "2",
        "--grid",
        f"{grid}x{grid}",
        "--workers",
        str(workers),
        "--out",
        str(out),
        "--json",
        *extra,
    ]
    if not early:
        cmd.append("--no-early-stop")
    t = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    # Warm the numba cache (the early-stopping tests compile once).
    with tempfile.TemporaryDirectory() as tmp:
        run(4, [], True, Path(tmp) / "warm.nc", 1)
        print(f"{args.grid}x{args.grid} basin at 2 V, 300 s per trajectory, {args.workers} workers, whole process")
        print(
            f"{'case':<12}{'full length [s]':>16}{'early stop [s]':>16}{'ratio':>8}{'t_final median':>16}"
            f"{'p95':>8}  identical"
        )
        for name, extra in CASES.items():
            full_nc, early_nc = Path(tmp) / "full.nc", Path(tmp) / "early.nc"
            t_full = min(run(args.grid, extra, False, full_nc, args.workers) for _ in range(args.repeat))
            t_early = min(run(args.grid, extra, True, early_nc, args.workers) for _ in range(args.repeat))
            with xr.open_dataset(full_nc) as a, xr.open_dataset(early_nc) as b:
                same = np.array_equal(a["kind"].values, b["kind"].values) and np.array_equal(
                    a["attractor"].values, b["attractor"].values
                )
                stops = b["t_final"].values.ravel()
                failed = int(np.sum(b["kind"].values == 3))
            print(
                f"{name:<12}{t_full:>16.2f}{t_early:>16.2f}{t_full / t_early:>8.2f}{np.median(stops):>16.1f}"
                f"{np.percentile(stops, 95):>8.1f}  {same} (failed runs: {failed})"
            )


if __name__ == "__main__":
    main()

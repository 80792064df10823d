"""Hand-run benchmark of a basin on a local Dask cluster against the local process pool (issue #14, goal 5). Not
part of the test suite. Run::

    python benchmarks/bench_dask_basin.py [--grid 200] [--nes none] [--chunk-size 1000] [--kill-worker-after 20]

It times the whole process of ``drillnes basins --u 2 --grid NxN --json`` twice in the same run: on the local
process pool (``--workers 2``: the baseline) and through ``--scheduler`` on a ``distributed.LocalCluster`` of two
single-threaded worker processes started here (both warmed first, so that neither loads the numba cache during
the timed run). It prints trajectories per second per core for each, their ratio, the peak RSS of the command's
process (the Dask client) and whether the two grids agree point by point (kind and attractor). With
``--kill-worker-after S`` one Dask worker process is killed S seconds into the run; the nanny restarts it, the
scheduler reruns its chunks, and the grid must still agree.

Needs the ``dask`` extra. The issue's targets: throughput per core within 10 % of the local pool, client peak
memory under 500 MiB for 1000 x 1000.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import xarray as xr

# The command run in-process, printing its own peak RSS at exit: the client's memory, not its pool workers'.
SHIM = (
    "import atexit, resource, sys\n"
    "atexit.register(lambda: print('PEAK_RSS_KIB', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr))\n"
    "sys.argv = ['drillnes', *sys.argv[1:]]\n"
    "from drillnes.cli import main\n"
    "main()\n"
)


def basins(grid: int, nes: str, out: Path, chunk_size: int, scheduler: str | None) -> tuple[float, float]:
    """(wall time [s], peak RSS of the command's own process [MiB]) of one ``drillnes basins`` run."""
    cmd = [sys.executable, "-c", SHIM, "basins", "--u", "2", "--grid", f"{grid}x{grid}", "--nes", nes]
    cmd += ["--chunk-size", str(chunk_size), "--out", str(out), "--json"]
    cmd += ["--scheduler", scheduler] if scheduler else ["--workers", "2"]
    t = time.perf_counter()
    done = subprocess.run(cmd, check=True, capture_output=True, text=True)
    wall = time.perf_counter() - t
    peak_kib = int(done.stderr.rsplit("PEAK_RSS_KIB", 1)[1].split()[0])
    return wall, peak_kib / 1024


def main() -> None:
    import distributed

    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", type=int, default=200)
    ap.add_argument("--nes", default="none")
    ap.add_argument("--chunk-size", type=int, default=1000)
    ap.add_argument("--kill-worker-after", type=float, default=None)
    args = ap.parse_args()
    n = args.grid**2
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        basins(6, args.nes, tmp_path / "warm.nc", 4, None)  # the numba cache, compiled once
        local_wall, local_rss = basins(args.grid, args.nes, tmp_path / "local.nc", args.chunk_size, None)
        with distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
        ) as cluster:
            # Warm both workers: enough chunks that each loads the kernels before the timed run.
            basins(8, args.nes, tmp_path / "warm_dask.nc", 2, cluster.scheduler_address)
            killer = None
            if args.kill_worker_after is not None:
                with distributed.Client(cluster.scheduler_address) as client:
                    pids = client.run(os.getpid)
                victim = next(iter(pids.values()))
                killer = threading.Timer(args.kill_worker_after, os.kill, (victim, signal.SIGKILL))
                killer.start()
            dask_wall, dask_rss = basins(
                args.grid, args.nes, tmp_path / "dask.nc", args.chunk_size, cluster.scheduler_address
            )
            if killer is not None:
                killer.cancel()
        with xr.open_dataset(tmp_path / "local.nc") as a, xr.open_dataset(tmp_path / "dask.nc") as b:
            same = all(np.array_equal(a[k].values, b[k].values) for k in ("kind", "attractor"))
    per_core_local, per_core_dask = n / local_wall / 2, n / dask_wall / 2
    print(f"{args.grid} x {args.grid} basin at 2 V, NES {args.nes}, chunks of {args.chunk_size}, whole process")
    print(
        f"  local pool (2 workers): {local_wall:7.1f} s  {per_core_local:7.0f} runs/s per core  peak RSS {local_rss:5.0f} MiB"
    )
    killed = f", one worker killed at {args.kill_worker_after:g} s" if args.kill_worker_after is not None else ""
    print(
        f"  Dask (2 workers{killed}): {dask_wall:7.1f} s  {per_core_dask:7.0f} runs/s per core  client peak RSS {dask_rss:5.0f} MiB"
    )
    print(f"  Dask / local throughput per core: {per_core_dask / per_core_local:.3f}")
    print(f"  grids identical point by point (kind, attractor): {same}")


if __name__ == "__main__":
    main()

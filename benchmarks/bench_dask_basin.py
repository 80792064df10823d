"""Hand-run benchmark of a basin on a local Dask cluster against the local process pool. Not
part of the test suite. Run::

    python benchmarks/bench_dask_basin.py [--grid 200] [--nes none] [--chunk-size 1000] [--kill-worker-after 20] [--format zarr]

It times the whole process of ``drillnes basins --u 2 --grid NxN --json`` twice in the same run: on the local
process pool (``--workers 2``: the baseline) and through ``--scheduler`` on a ``distributed.LocalCluster`` of two
single-threaded worker processes started here (both warmed first, so that neither loads the numba cache during
the timed run). ``--format zarr`` writes the grids as zarr stores, streamed chunk by chunk (the summaries never
all in the client's memory). It prints trajectories per second per core for each, their ratio, the peak RSS of the command's
process (the Dask client) and whether the two grids agree point by point (kind and attractor). With
``--kill-worker-after S`` one Dask worker process is killed S seconds into the run; the nanny restarts it, the
scheduler reruns its chunks, and the grid must still agree.

It also splits the CPU time of each timed run by process (user + system): for the pool, the command with its
workers and the command alone; for Dask, the two workers, their nannies, the scheduler (which runs in this
script's process) and the client (the command). Against 2 x wall core-seconds available, this says where the
cores went.

Needs the ``dask`` extra. The floors: throughput per core within 10 % of the local pool, client peak
memory under 500 MiB for 1000 x 1000.
"""

from __future__ import annotations

import argparse
import os
import resource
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
    "def report():\n"
    "    u = resource.getrusage(resource.RUSAGE_SELF)\n"
    "    print('PEAK_RSS_KIB', u.ru_maxrss, 'CPU_S', u.ru_utime + u.ru_stime, file=sys.stderr)\n"
    "atexit.register(report)\n"
    "sys.argv = ['drillnes', *sys.argv[1:]]\n"
    "from drillnes.cli import main\n"
    "main()\n"
)


def basins(grid: int, nes: str, out: Path, chunk_size: int, scheduler: str | None) -> tuple[float, float, float]:
    """(wall time [s], peak RSS of the command's own process [MiB], CPU time of that process [s]) of one
    ``drillnes basins`` run."""
    cmd = [sys.executable, "-c", SHIM, "basins", "--u", "2", "--grid", f"{grid}x{grid}", "--nes", nes]
    cmd += ["--chunk-size", str(chunk_size), "--out", str(out), "--json"]
    cmd += ["--scheduler", scheduler] if scheduler else ["--workers", "2"]
    t = time.perf_counter()
    done = subprocess.run(cmd, check=True, capture_output=True, text=True)
    wall = time.perf_counter() - t
    peak_kib, _, cpu = done.stderr.rsplit("PEAK_RSS_KIB", 1)[1].split()[:3]
    return wall, int(peak_kib) / 1024, float(cpu)


def cpu_seconds(pids: list[int]) -> float:
    """User + system CPU time so far of the processes ``pids`` [s]."""
    import psutil

    return sum(sum(psutil.Process(p).cpu_times()[:2]) for p in pids)


def main() -> None:
    import distributed
    import psutil

    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", type=int, default=200)
    ap.add_argument("--nes", default="none")
    ap.add_argument("--chunk-size", type=int, default=1000)
    ap.add_argument("--kill-worker-after", type=float, default=None)
    ap.add_argument("--format", choices=("nc", "zarr"), default="nc", help="the timed runs' --out (zarr: streamed)")
    args = ap.parse_args()
    n = args.grid**2
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        basins(6, args.nes, tmp_path / "warm.nc", 4, None)  # the numba cache, compiled once
        children = resource.getrusage(resource.RUSAGE_CHILDREN)
        local_wall, local_rss, local_client_cpu = basins(
            args.grid, args.nes, tmp_path / f"local.{args.format}", args.chunk_size, None
        )
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        # The command and its pool workers (all reaped children of this process) against the command alone.
        local_cpu = (after.ru_utime + after.ru_stime) - (children.ru_utime + children.ru_stime)
        with distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
        ) as cluster:
            # Warm both workers: enough chunks that each loads the kernels before the timed run.
            basins(8, args.nes, tmp_path / "warm_dask.nc", 2, cluster.scheduler_address)
            killer = None
            with distributed.Client(cluster.scheduler_address) as client:
                pids = client.run(os.getpid)
            workers = list(pids.values())
            nannies = [psutil.Process(p).ppid() for p in workers]
            own = resource.getrusage(resource.RUSAGE_SELF)  # this process runs the scheduler
            before = {"workers": cpu_seconds(workers), "nannies": cpu_seconds(nannies)}
            if args.kill_worker_after is not None:
                victim = workers[0]
                killer = threading.Timer(args.kill_worker_after, os.kill, (victim, signal.SIGKILL))
                killer.start()
            dask_wall, dask_rss, dask_client_cpu = basins(
                args.grid, args.nes, tmp_path / f"dask.{args.format}", args.chunk_size, cluster.scheduler_address
            )
            if killer is not None:
                killer.cancel()
            now = resource.getrusage(resource.RUSAGE_SELF)
            dask_cpu = None
            if killer is None:  # a killed worker's CPU time is gone with it
                dask_cpu = {
                    "workers": cpu_seconds(workers) - before["workers"],
                    "nannies": cpu_seconds(nannies) - before["nannies"],
                    "scheduler (and this script)": (now.ru_utime + now.ru_stime) - (own.ru_utime + own.ru_stime),
                    "client": dask_client_cpu,
                }
        with (
            xr.open_dataset(tmp_path / f"local.{args.format}") as a,
            xr.open_dataset(tmp_path / f"dask.{args.format}") as b,
        ):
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
    print(
        f"  CPU [s], local pool: command and its workers {local_cpu:.1f} (the command's own process "
        f"{local_client_cpu:.1f}); {2 * local_wall:.1f} core-s available"
    )
    if dask_cpu is not None:
        parts = ", ".join(f"{k} {v:.1f}" for k, v in dask_cpu.items())
        print(f"  CPU [s], Dask: {parts}; total {sum(dask_cpu.values()):.1f} of {2 * dask_wall:.1f} core-s available")
    print(f"  grids identical point by point (kind, attractor): {same}")


if __name__ == "__main__":
    main()

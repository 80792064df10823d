"""Benchmark: a 100 x 100 basin at 2 V with NES set 1, 300 s per trajectory, on the local cores.

Run by hand: python benchmarks/bench_basins.py [--grid 100] [--workers 2]
Prints wall time and trajectories per second, peak memory (this process and the workers), and the ratio
against the solve_ivp event-restart baseline of benchmarks/bench_integrate.py on a 10 x 10 sub-grid in the
same run (same tolerance, serial, one core each; the drillnes figure per core is the serial run).
"""

import argparse
import os
import resource
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from bench_integrate import solve_ivp_event_driven
from drillnes import preset
from drillnes.batch import BatchSettings, basin_grid, run_batch


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", type=int, default=100)
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    args = ap.parse_args()
    model = preset(nes="set1")
    settings = BatchSettings()
    basin_grid(model, 2.0, (2, 2), settings=settings, workers=1)  # compile / load the kernels

    t = time.perf_counter()
    ds = basin_grid(model, 2.0, (args.grid, args.grid), settings=settings, workers=args.workers)
    wall = time.perf_counter() - t
    n = args.grid**2
    print(
        f"{args.grid}x{args.grid} basin, u_c = 2 V, NES set 1, {settings.t_end:g} s per trajectory, "
        f"rtol={settings.solver.rtol:g}: {wall:.2f} s wall on {args.workers} workers, {n / wall:.0f} trajectories/s"
    )
    print(f"fractions: {ds.attrs['fractions']}")
    self_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    child_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"peak memory: main process {self_mb:.0f} MiB, largest worker {child_mb:.0f} MiB")

    # 10 x 10 sub-grid: drillnes serial vs the solve_ivp baseline, same tolerance and length.
    sub = ds.isel(omega_l=slice(None, None, max(1, args.grid // 10)), alpha=slice(None, None, max(1, args.grid // 10)))
    W, A = np.meshgrid(sub["omega_l"].values, sub["alpha"].values, indexing="ij")
    x0 = np.zeros((W.size, 5))
    x0[:, 0], x0[:, 2] = A.ravel(), W.ravel()
    t = time.perf_counter()
    run_batch(model, np.full(W.size, 2.0), x0, settings, workers=1)
    t_drillnes = time.perf_counter() - t
    t = time.perf_counter()
    for x in x0:
        solve_ivp_event_driven(model, 2.0, settings.t_end, x, settings.solver.rtol, settings.solver.atol)
    t_ivp = time.perf_counter() - t
    print(
        f"{W.size} trajectories serially: drillnes {t_drillnes:.2f} s ({W.size / t_drillnes:.0f}/s), "
        f"solve_ivp baseline {t_ivp:.2f} s ({W.size / t_ivp:.1f}/s): ratio {t_ivp / t_drillnes:.0f}x"
    )
    print("Floor: the 100 x 100 basin in at most 30 s wall on 2 cores.")


if __name__ == "__main__":
    main()

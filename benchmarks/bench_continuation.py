"""Benchmark: Fig. 8 (and Fig. 12's diagrams) by continuation, after compilation.

Run by hand: python benchmarks/bench_continuation.py
Prints wall time per diagram, time per continuation step, Newton (corrector) iterations per point and the
special points found. The baseline in the same run is the cost of one shooting solve from a simulation seed.
"""

import time

from drillnes import preset
from drillnes.continuation import Problem, bifurcation_diagram
from drillnes.paper import DIAGRAM_RANGE, DIAGRAM_SEEDS
from drillnes.periodic import find_periodic_orbit


def main():
    find_periodic_orbit(preset(), 2.0)  # compile / load the kernels
    bifurcation_diagram(Problem(preset(), "u"), (1.6, 2.0))
    t = time.perf_counter()
    find_periodic_orbit(preset(), 2.0)
    one_orbit = time.perf_counter() - t
    print(f"reference: one periodic orbit at 2 V (simulation seed + shooting): {one_orbit * 1e3:.1f} ms\n")
    print(f"{'model':>8} {'wall [s]':>9} {'points':>7} {'ms/step':>8} {'Newton/pt':>10}  special points")
    for name in (None, "set1", "set2", "set3"):
        t = time.perf_counter()
        d = bifurcation_diagram(Problem(preset(nes=name), "u"), DIAGRAM_RANGE, seeds=DIAGRAM_SEEDS)
        wall = time.perf_counter() - t
        npts = sum(len(b.points) for b in d.periodic)
        its = sum(b.corrector_iterations for b in d.periodic)
        kinds = {}
        for p in d.points:
            kinds[p.kind] = kinds.get(p.kind, 0) + 1
        print(
            f"{name or 'none':>8} {wall:9.2f} {npts:7d} {1e3 * wall / max(npts, 1):8.2f} {its / max(npts, 1):10.2f}  "
            + ", ".join(f"{k} {v}" for k, v in sorted(kinds.items()))
        )
    print("\nFloor: Fig. 8 with all its branches in under 60 s on 2 cores.")


if __name__ == "__main__":
    main()

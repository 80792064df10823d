"""Hand-run benchmark of the report's complete diagrams. Not part of the test suite. Run::

    python benchmarks/bench_extended_diagram.py [--rows J_add=0.05179 k_nl=1.0 c_a=0.00105]

For Tables 4-6 rows (the NES "init" of the paper with one parameter changed, max_points 600 as in the quick
report), the diagram over u_c computed the stepwise way, :func:`bifurcation_diagram` and then
:func:`extend_diagram` twice while a branch is cut by max_points (the baseline, measured in the same run), and
in one pass, :func:`extended_diagram`. Prints both wall times, their ratio, the limit each ends with, and
whether the two diagrams agree point for point (they must: max_points only stops branches).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from drillnes import preset
from drillnes.continuation import ContinuationSettings, Problem, bifurcation_diagram, extend_diagram, extended_diagram
from drillnes.paper import DIAGRAM_RANGE, DIAGRAM_SEEDS


def same(a, b) -> bool:
    if len(a.branches) != len(b.branches) or a.settings != b.settings:
        return False
    for p, q in zip(a.branches, b.branches):
        if p.end_reason != q.end_reason or len(p.points) != len(q.points):
            return False
        if p.kind == "periodic" and not all(
            np.array_equal(x.x0, y.x0) and x.parameter_value == y.parameter_value for x, y in zip(p.points, q.points)
        ):
            return False
    return [(s.kind, s.parameter_value) for s in a.points] == [(s.kind, s.parameter_value) for s in b.points]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rows", nargs="+", default=["J_add=0.05179", "k_nl=1.0", "c_a=0.00105"])
    args = ap.parse_args()
    settings = ContinuationSettings(max_points=600)
    bifurcation_diagram(Problem(preset(nes="init"), "u"), (1.6, 2.0), settings)  # load the kernels
    print(f"{'row':>16} {'stepwise [s]':>13} {'one pass [s]':>13} {'ratio':>6} {'max_points':>11}  same")
    for row in args.rows:
        name, value = row.split("=")
        prob = Problem(preset(nes="init").with_parameter(name, float(value)), "u")
        t = time.perf_counter()
        stepwise = bifurcation_diagram(prob, DIAGRAM_RANGE, settings, seeds=DIAGRAM_SEEDS)
        for _ in range(2):
            stepwise = extend_diagram(stepwise)
        t_stepwise = time.perf_counter() - t
        t = time.perf_counter()
        one_pass = extended_diagram(prob, DIAGRAM_RANGE, settings, seeds=DIAGRAM_SEEDS)
        t_one = time.perf_counter() - t
        print(
            f"{row:>16} {t_stepwise:13.1f} {t_one:13.1f} {t_stepwise / t_one:6.2f} "
            f"{one_pass.settings.max_points:11d}  {same(stepwise, one_pass)}"
        )


if __name__ == "__main__":
    main()

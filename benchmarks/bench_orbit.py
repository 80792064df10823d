"""Hand-run benchmark of the kernel on the issue #14 workload (goal 1). Not part of the test suite. Run::

    python benchmarks/bench_orbit.py [--repeats 9]

The 400 s run of the paper's rig at 2 V from rest, rtol 1e-9 and atol 1e-11, in process, without samples or
quadratures (``flow_with_monodromy(..., variational=False)``: the kernel alone), without NES (the stick-slip
cycle, 157 events) and with set 1. For each it prints the best wall time, steps, rejected steps, RHS evaluations,
RHS evaluations per step, wall time per RHS evaluation (all of the step included), and the field's own cost per
evaluation, measured in a compiled loop (``benchmarks/bench_chain_field.py``'s). The ratio against scipy's
``solve_ivp`` (DOP853, restarted at every event: ``bench_integrate.solve_ivp_event_driven``) at the same
tolerance is measured in the same run. The issue's target: at most 3 ms without NES (>= 200x scipy).
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from bench_chain_field import _loop_chain
from bench_chain_kernel import best_of
from bench_integrate import solve_ivp_event_driven
from drillnes import preset
from drillnes.integrate import SolverSettings, flow_with_monodromy
from drillnes.physics import Chain

RTOL, ATOL, T_END, U = 1e-9, 1e-11, 400.0, 2.0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=9)
    args = ap.parse_args()
    settings = SolverSettings(rtol=RTOL, atol=ATOL)
    print(f"{T_END:g} s at {U:g} V from rest, rtol {RTOL:g}, atol {ATOL:g}, kernel only")
    print(
        f"{'case':10s}{'wall [ms]':>10s}{'steps':>8s}{'rejected':>9s}{'rhs':>8s}{'rhs/step':>9s}"
        f"{'ns/rhs':>8s}{'field ns':>9s}{'scipy [ms]':>11s}{'ratio':>7s}"
    )
    for nes in (None, "set1"):
        m = preset(nes=nes)
        x0 = np.zeros(m.n_states)
        flow = flow_with_monodromy(m, U, x0, T_END, settings, variational=False)
        wall = best_of(lambda: flow_with_monodromy(m, U, x0, T_END, settings, variational=False), args.repeats)
        st = flow.stats
        fpar, ipar = Chain.from_model(m, U).packed()
        calls = 1_000_000
        x = np.array([-1.0, 3.3, 2.0, 0.05, 2.1][: m.n_states])
        modes = np.ones(2, dtype=np.int64)
        field_ns = 1e9 * best_of(lambda: _loop_chain(x, modes, fpar, ipar, np.empty(m.n_states), calls), 3) / calls
        t_ivp = best_of(lambda: solve_ivp_event_driven(m, U, T_END, x0, RTOL, ATOL), 1)
        print(
            f"{'no NES' if nes is None else nes:10s}{1e3 * wall:10.2f}{st['steps']:8d}{st['rejected']:9d}"
            f"{st['rhs_evals']:8d}{st['rhs_evals'] / st['steps']:9.2f}{1e9 * wall / st['rhs_evals']:8.0f}"
            f"{field_ns:9.0f}{1e3 * t_ivp:11.0f}{t_ivp / wall:7.0f}"
        )


if __name__ == "__main__":
    main()

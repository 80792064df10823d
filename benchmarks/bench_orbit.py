"""Hand-run benchmark of the kernel on an orbit workload. Not part of the test suite. Run::

    python benchmarks/bench_orbit.py [--repeats 9]

The 400 s run of the paper's rig at 2 V from rest, rtol 1e-9 and atol 1e-11, in process, without samples or
quadratures (``flow_with_monodromy(..., variational=False)``: the kernel alone), without NES (the stick-slip
cycle, 157 events) and with set 1. For each it prints the best wall time, steps, rejected steps, RHS evaluations,
RHS evaluations per step, wall time per RHS evaluation (all of the step included), and the field's own cost per
evaluation, measured in a compiled loop (``benchmarks/bench_chain_field.py``'s): the generic field and the one
generated for the rig's topology, which the kernel calls. The ratio against scipy's ``solve_ivp`` (DOP853,
restarted at every event: ``bench_integrate.solve_ivp_event_driven``) at the same tolerance is measured in the
same run. The floor: at most 3 ms without NES (>= 200x scipy).

Each case runs on the generic kernels and on the rig's own (drillnes.physics.codegen), measured in the same run.
Then the flows that shooting runs: 100 s with the variational equations (the monodromy matrix) at rtol 1e-12.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from bench_chain_field import _loop_chain, _loop_generated
from bench_chain_kernel import best_of
from bench_integrate import solve_ivp_event_driven
from drillnes import preset
from drillnes.integrate import SolverSettings, flow_with_monodromy
from drillnes.physics import codegen as G

RTOL, ATOL, T_END, U = 1e-9, 1e-11, 400.0, 2.0
# The generic kernels (those of every topology before the generated code) and the rig's own.
KERNELS = {"generic": 10**18, "own": 0}


def best_with(kernel, fn, repeats):
    """best_of with the given kernels: the generic ones, or the topology's own (compiled, or loaded from numba's
    cache, by the first call)."""
    G.SPECIALISE_AFTER_STEPS = KERNELS[kernel]
    # No record of compiled topology kernels (an earlier "own" run leaves one), so the threshold alone decides.
    os.environ["XDG_CACHE_HOME"] = tempfile.mkdtemp()
    return best_of(fn, repeats)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=9)
    args = ap.parse_args()
    settings = SolverSettings(rtol=RTOL, atol=ATOL)
    print(f"{T_END:g} s at {U:g} V from rest, rtol {RTOL:g}, atol {ATOL:g}, kernel only")
    print(
        f"{'case':18s}{'wall [ms]':>10s}{'steps':>8s}{'rejected':>9s}{'rhs':>8s}{'rhs/step':>9s}"
        f"{'ns/rhs':>8s}{'field ns':>9s}{'scipy [ms]':>11s}{'ratio':>7s}"
    )
    for nes in (None, "set1"):
        m = preset(nes=nes)
        x0 = np.zeros(m.n_states)
        fpar, ipar = m.with_drive_parameter(U).packed()
        calls = 1_000_000
        x = np.array([-1.0, 3.3, 2.0, 0.05, 2.1][: m.n_states])
        modes = np.ones(2, dtype=np.int64)
        topo = G.topology(fpar, ipar, False, specialise=True)
        field_ns = {
            "generic": 1e9 * best_of(lambda: _loop_chain(x, modes, fpar, ipar, np.empty(m.n_states), calls), 3),
            "own": 1e9 * best_of(lambda: _loop_generated(x, modes, fpar, ipar, np.empty(m.n_states), topo, calls), 3),
        }
        t_ivp = best_of(lambda: solve_ivp_event_driven(m, U, T_END, x0, RTOL, ATOL), 1)
        walls = {}
        for kernel in KERNELS:
            run = lambda: flow_with_monodromy(m, U, x0, T_END, settings, variational=False)  # noqa: E731
            walls[kernel] = wall = best_with(kernel, run, args.repeats)
            st = run().stats
            print(
                f"{('no NES' if nes is None else nes) + ', ' + kernel:18s}{1e3 * wall:10.2f}{st['steps']:8d}"
                f"{st['rejected']:9d}{st['rhs_evals']:8d}{st['rhs_evals'] / st['steps']:9.2f}"
                f"{1e9 * wall / st['rhs_evals']:8.0f}{field_ns[kernel] / calls:9.0f}{1e3 * t_ivp:11.0f}"
                f"{t_ivp / wall:7.0f}"
            )
        print(f"{'':18s}generic / own: {walls['generic'] / walls['own']:.2f}")
    variational = SolverSettings(rtol=1e-12, atol=1e-12)
    print(
        f"\n100 s with the monodromy matrix, rtol 1e-12 (shooting's flows)\n"
        f"{'case':16s}{'generic [ms]':>13s}{'own [ms]':>10s}{'ratio':>7s}{'rhs':>8s}"
    )
    for nes, u in ((None, 2.0), ("set1", 1.0)):
        m = preset(nes=nes)
        x0 = np.zeros(m.n_states)
        run = lambda: flow_with_monodromy(m, u, x0, 100.0, variational)  # noqa: E731
        walls = {kernel: best_with(kernel, run, args.repeats) for kernel in KERNELS}
        print(
            f"{('no NES' if nes is None else nes) + f', {u:g} V':16s}{1e3 * walls['generic']:13.2f}"
            f"{1e3 * walls['own']:10.2f}{walls['generic'] / walls['own']:7.2f}{run().stats['rhs_evals']:8d}"
        )


if __name__ == "__main__":
    main()

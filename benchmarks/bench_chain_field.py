"""The general chain's compiled field (drillnes.physics.field) and the one generated for the rig's topology
(drillnes.physics.codegen, what the integration kernel calls) against the hand-written kernel of before the general chain
(benchmarks/legacy_kernels.py, a frozen copy of drillnes._kernels) on the paper's rig, all called from inside
compiled code as the integrator calls them (a Python-level call would measure numba's dispatch, not the field).

    python benchmarks/bench_chain_field.py

Prints ns per field evaluation for each, with and without NES, slipping and with the lower disc stuck, and the
ratios general / hand-written and generated / hand-written, measured in the same run. The "lower stuck" case
of the generated field lets the compiler hoist the loop-invariant stuck row, so it mostly measures the loop.
"""

import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parent))
import legacy_kernels as K
from drillnes import preset
from drillnes.physics import codegen as G
from drillnes.physics.field import chain_rhs

N_CALLS = 2_000_000


@njit(cache=True)
def _loop_hand_written(x, modes, p, n, out, calls):
    acc = 0.0
    for k in range(calls):
        x[0] += 1e-12  # keep the calls from being hoisted
        K.rhs(x, modes, p, n, False, 0.0, 0.0, out)
        acc += out[1]
    return acc


@njit(cache=True)
def _loop_chain(x, modes, fpar, ipar, out, calls):
    acc = 0.0
    for k in range(calls):
        x[0] += 1e-12
        chain_rhs(x, modes, fpar, ipar, out)
        acc += out[1]
    return acc


@njit(cache=True)
def _loop_generated(x, modes, fpar, ipar, out, topo, calls):
    acc = 0.0
    for k in range(calls):
        x[0] += 1e-12
        G.chain_field(topo, x, modes, fpar, ipar, False, 0.0, 0.0, out)
        acc += out[1]
    return acc


def _best_ns(fn, *args, repeats=5):
    fn(*args[:-1], 1000)  # compile / warm
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn(*args)
        best = min(best, time.perf_counter() - t)
    return 1e9 * best / args[-1]


def main():
    print(f"{'case':<34}{'hand-written [ns]':>18}{'chain [ns]':>12}{'ratio':>8}{'generated [ns]':>16}{'ratio':>8}")
    for nes in (None, "set1"):
        m = preset(nes=nes)
        n = m.n_states
        p = K.parameter_vector(m, 2.0)
        fpar, ipar = m.with_drive_parameter(2.0).packed()
        for label, modes in (("slip, slip", (1, 1)), ("slip, lower stuck", (1, 0))):
            x = np.array([-1.0, 3.3, 2.0, 0.05, 2.1][:n])
            modes = np.array(modes, dtype=np.int64)
            t_hand = _best_ns(_loop_hand_written, x.copy(), modes, p, n, np.empty(n), N_CALLS)
            t_chain = _best_ns(_loop_chain, x.copy(), modes, fpar, ipar, np.empty(n), N_CALLS)
            topo = G.topology(fpar, ipar, False, specialise=True)
            t_gen = _best_ns(_loop_generated, x.copy(), modes, fpar, ipar, np.empty(n), topo, N_CALLS)
            case = f"{'no NES' if nes is None else 'NES ' + nes}, {label}"
            print(
                f"{case:<34}{t_hand:>18.1f}{t_chain:>12.1f}{t_chain / t_hand:>8.2f}{t_gen:>16.1f}{t_gen / t_hand:>8.2f}"
            )


if __name__ == "__main__":
    main()

"""The general integration kernel (drillnes.solvers.kernel, on drillnes.physics.field) against the hand-written
kernel it replaced (benchmarks/legacy_kernels.py, a frozen copy), on the paper's rig, measured in the same run;
then chains of 2, 10, 50 and 200 nodes, 60 s each, with the cost per step and per RHS evaluation.

    python benchmarks/bench_chain_kernel.py [--repeats 7]

Both kernels integrate from rest to t_end at rtol 1e-9, atol 1e-11, without samples or quadratures; the times
are the best of ``repeats`` runs (after a warm-up that compiles). The ratio general / hand-written is printed
per case; the floor is <= 1.10.
"""

import argparse
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import legacy_kernels as legacy
from drillnes import preset, simulate
from drillnes.physics import Chain, Contact, Drive, Node, Spring

RIG_CASES = [
    ("no NES, 2 V (stick-slip)", None, 2.0, 400.0),
    ("no NES, 4 V (slip)", None, 4.0, 400.0),
    ("set1, 0.5 V (stick-slip)", "set1", 0.5, 400.0),
    ("set1, 2 V", "set1", 2.0, 400.0),
    ("set3, 1.2 V (stick-slip)", "set3", 1.2, 400.0),
]


def best_of(fn, repeats):
    fn()
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def uniform_chain(n_nodes: int) -> Chain:
    """The paper's rig with its string cut into n_nodes - 1 equal springs (series stiffness k_theta) and light
    intermediate nodes (0.01 kg m^2) between the upper disc (Coulomb) and the bit (Stribeck), at 2 V."""
    rig = preset()
    d = SimpleNamespace(**{name: rig.parameter(name) for name in legacy.TABLE2_ORDER})  # Table 2 by its names
    top = Node(d.J_u, Contact("coulomb", T_s=d.T_su, T_c=d.T_su, b=d.b_u))
    bit = Node(d.J_l, Contact("stribeck", T_s=d.T_sl, T_c=d.T_cbl, b=d.b_l, omega_s=d.omega_sl, delta=d.delta_sl))
    middle = tuple(Node(0.01, d=0.001) for _ in range(n_nodes - 2))
    springs = tuple(Spring(d.k_theta * (n_nodes - 1), c=1e-3) for _ in range(n_nodes - 1))
    return Chain((top,) + middle + (bit,), springs, Drive("voltage", k_m=d.k_m, u=2.0))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    end = np.array([0.0])

    print("Paper's rig, from rest, rtol 1e-9")
    print(f"{'case':28s} {'hand-written [ms]':>18s} {'general [ms]':>13s} {'ratio':>6s} {'steps':>7s} {'max |dx|':>9s}")
    for name, nes, u, t_end in RIG_CASES:
        model = preset(nes=nes)
        end[0] = t_end
        x_old, steps_old, _ = legacy.run(model, u, t_end)
        tr = simulate(model, u, t_end, t_eval=end, quadratures=False)
        t_old = best_of(lambda: legacy.run(model, u, t_end), args.repeats)
        t_new = best_of(lambda: simulate(model, u, t_end, t_eval=end, quadratures=False), args.repeats)
        assert tr.stats["steps"] == steps_old
        print(
            f"{name:28s} {1e3 * t_old:18.2f} {1e3 * t_new:13.2f} {t_new / t_old:6.2f} {steps_old:7d} "
            f"{np.abs(tr.final_state - x_old).max():9.1e}"
        )

    print("\nChains (rig cut into N nodes, 2 V, 60 s from rest)")
    print(
        f"{'N':>4s} {'states':>6s} {'wall [ms]':>10s} {'steps':>7s} {'rhs':>8s} {'events':>7s} "
        f"{'us/step':>8s} {'ns/rhs':>8s} {'ns/rhs/state':>13s}"
    )
    for n_nodes in (2, 10, 50, 200):
        chain = uniform_chain(n_nodes)
        end[0] = 60.0
        tr = simulate(chain, None, 60.0, t_eval=end, quadratures=False)
        wall = best_of(lambda: simulate(chain, None, 60.0, t_eval=end, quadratures=False), max(2, args.repeats // 3))
        st = tr.stats
        print(
            f"{n_nodes:4d} {chain.n_states:6d} {1e3 * wall:10.2f} {st['steps']:7d} {st['rhs_evals']:8d} "
            f"{st['events']:7d} {1e6 * wall / st['steps']:8.2f} {1e9 * wall / st['rhs_evals']:8.1f} "
            f"{1e9 * wall / st['rhs_evals'] / chain.n_states:13.2f}"
        )


if __name__ == "__main__":
    main()

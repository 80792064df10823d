"""Benchmark and acceptance check for NES design optimisation.

Run by hand: python benchmarks/bench_design.py [--budget 200] [--seed 1] [--workers 2]
Prints the wall time of the run, designs evaluated per minute per core at each screening level, the Pareto
front, and the best design that beats the paper's set 3 on all three Table 8 criteria, verified
independently by a basin grid at several voltages in its claimed globally stable range.
"""

import argparse
import json
import time
from dataclasses import asdict

from drillnes.design import design_absorbers, evaluate, rig_design, rig_problem, verify
from drillnes.physics.presets import NES_PRESETS, rig


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--budget", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None, help="write the designs as JSON")
    args = ap.parse_args()
    evaluate(NES_PRESETS["set3"], "linear")  # compile / load the kernels
    t = time.perf_counter()
    set3 = evaluate(NES_PRESETS["set3"])
    res = design_absorbers(
        rig_problem(0.05, beat=set3),
        args.budget,
        seed=args.seed,
        batch=4 * args.workers,
        verify=False,
        scored_references={"set3": asdict(set3)},
        workers=args.workers,
    )
    wall = time.perf_counter() - t
    print(f"{args.budget} designs, seed {args.seed}: {wall:.1f} s wall on {args.workers} workers")
    for level, rate in res.designs_per_minute_per_core.items():
        print(
            f"  {level:>12}: {res.evaluated[level]} designs, {rate:.0f} designs/minute/core"
            if rate
            else f"  {level:>12}: none"
        )
    print(
        f"set 3: criteria {set3.criterion1:.2f} / {set3.criterion2:.2f} / {set3.criterion3:.2f} %, "
        f"globally stable over {set3.globally_stable_range:.3f} V"
    )
    print("Pareto front (mass ratio %, globally stable range V, k_nl, c_a):")
    for d in res.pareto:
        print(f"  {100 * d['mass_ratio']:5.2f}  {d['globally_stable_range']:.3f}  {d['k_nl']:.4g}  {d['c_a']:.4g}")
    best = res.best
    if best is None:
        print("no design within the bounds beats set 3 on all three criteria")
    else:
        score = evaluate(rig_design(rig(), best).absorbers[0])
        check = verify(score, grid=16, n_voltages=4, workers=args.workers)
        print(
            f"best design beating set 3: k_nl={best['k_nl']:.6g}, J_add/J_tot={100 * best['mass_ratio']:.3f} %, "
            f"c_a={best['c_a']:.6g}: criteria {best['criterion1']:.2f} / {best['criterion2']:.2f} / "
            f"{best['criterion3']:.2f} %"
        )
        print(f"  basin check: {json.dumps(check)}")
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(res.as_dict(), fh, default=str, indent=1)


if __name__ == "__main__":
    main()

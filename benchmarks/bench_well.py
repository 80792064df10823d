"""Well B (Aarsnes & Shor 2018, the ``wellB`` preset): a 60 s start-up at 50, 100, 250 and 500 nodes, with every
contact's stick and slip an exact event and with Leine's switch model, wall time against the number of nodes
and how far the two differ (bit speed and top-drive torque over the run).

Run by hand: ``python benchmarks/bench_well.py [--t-end 60] [--nodes 50,100,250,500]``. Ratios are against the
event-driven run at the same lumping, measured in the same run."""

from __future__ import annotations

import argparse
import time

import numpy as np

from drillnes import simulate
from drillnes.physics.well import load_well_toml, preset_path
from drillnes.steady import drive_torque


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--t-end", type=float, default=60.0)
    ap.add_argument("--nodes", default="50,100,250,500")
    args = ap.parse_args()
    well = load_well_toml(preset_path("wellB").read_text())
    simulate(well.with_element_length(500.0).chain(), None, 0.5)  # compile outside the timings
    print(
        "| nodes | contacts | method | wall [s] | steps | RHS evals | events | max |d bit speed| [rad/s] | "
        "max |d torque| [kN m] | wall / event-driven |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for n in (int(v) for v in args.nodes.split(",")):
        chain = well.with_element_length(well.md / (n - 1) * 1.0000001).chain()
        runs = {}
        for method in ("event", "switch"):
            t0 = time.perf_counter()
            tr = simulate(chain, None, args.t_end, dt=0.01, method=method)
            runs[method] = (time.perf_counter() - t0, tr)
        ref_t, ref = runs["event"]
        for method, (wall, tr) in runs.items():
            d_bit = float(np.max(np.abs(tr.y[chain.bit_speed_index] - ref.y[chain.bit_speed_index])))
            d_tq = float(np.max(np.abs(drive_torque(tr) - drive_torque(ref)))) / 1e3
            st = tr.stats
            print(
                f"| {chain.n_nodes} | {len(chain.contact_nodes)} | {method} | {wall:.1f} | {st['steps']} | "
                f"{st['rhs_evals']} | {st['events']} | {d_bit:.2e} | {d_tq:.2e} | {wall / ref_t:.2f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()

"""Hand-run speed comparison of the current tree against an old one. Not part of the test suite. Run::

    python benchmarks/speed_against_reference.py --old-tree /path/to/old/checkout [--rounds 1] [--threshold 1.05]

It runs three benchmarks with each tree, interleaved in the same run (old, new; then new, old for the next
benchmark, so that a drift of the machine's load does not favour one side), each tree's own copy of the script
(``<tree>/benchmarks/...``) with that tree's package (``PYTHONPATH=<tree>/src``), and prints the new / old ratio of
their headline timings, flagging any ratio over ``--threshold`` (exit code 1 if any is flagged):

* ``bench_orbit.py --repeats N`` (``--orbit-repeats``, default 3): the best wall time of the kernel on the 400 s
  orbit of the rig (no NES and set 1; generic and the rig's own kernels), the field's cost per evaluation, and
  the 100 s flows with the monodromy matrix;
* ``bench_cli_start.py --repeat N`` (``--cli-repeat``, default 3): whole-process wall times of ``drillnes
  --help`` and ``drillnes simulate --json`` (the baseline, a bare import of numpy, scipy and numba, is shown as a
  measure of the noise, never flagged);
* ``bench_early_stop.py --grid N --workers W`` (``--early-grid``, default 30; ``--workers``, default 2): the wall
  times of a basin grid with and without early stopping (and whether both classify every point alike).

``--rounds`` runs the whole interleaved sequence that many times and keeps the best time of each headline.
``--only orbit,cli,early`` picks benchmarks; ``--verbose`` prints each run's output. Each run starts warm where
the benchmark warms itself (all three do: numba compiles a new tree's kernels in its warm-up, which is not timed).
The machine's other work shows in every ratio: on a shared machine, rerun a flagged benchmark before trusting it.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _orbit(out: str) -> dict[str, float]:
    found = {}
    for m in re.finditer(
        r"^((?:no NES|set1), (?:generic|own))\s+([\d.]+)\s+\d+\s+\d+\s+\d+\s+[\d.]+\s+\d+\s+(\d+)", out, re.M
    ):
        found[f"400 s orbit, {m[1]} [ms]"] = float(m[2])
        found[f"field, {m[1]} [ns/rhs]"] = float(m[3])
    for m in re.finditer(r"^((?:no NES|set1), [\d.]+ V)\s+([\d.]+)\s+([\d.]+)\s+[\d.]+\s+\d+", out, re.M):
        found[f"100 s monodromy, {m[1]}, generic [ms]"] = float(m[2])
        found[f"100 s monodromy, {m[1]}, own [ms]"] = float(m[3])
    return found


def _cli(out: str) -> dict[str, float]:
    return {
        f"{m[1].strip()} [s]": float(m[2])
        for m in re.finditer(r"^(.+?)\s+([\d.]+) s\s+[\d.]+x the baseline", out, re.M)
    }


def _early(out: str) -> dict[str, float]:
    found = {}
    for m in re.finditer(
        r"^(NES set 1|no NES)\s+([\d.]+)\s+([\d.]+)\s+[\d.]+\s+[\d.]+\s+[\d.]+\s+(True|False)", out, re.M
    ):
        found[f"basins {m[1]}, full length [s]"] = float(m[2])
        found[f"basins {m[1]}, early stop [s]"] = float(m[3])
        if m[4] != "True":
            print(f"warning: bench_early_stop: {m[1]}: early stopping changed the classification", file=sys.stderr)
    return found


#: name -> (script, its options from the parsed arguments, parser of its output into {headline: seconds or ms}).
BENCHES: dict[str, tuple[str, Callable[[argparse.Namespace], list[str]], Callable[[str], dict[str, float]]]] = {
    "orbit": ("bench_orbit.py", lambda a: ["--repeats", str(a.orbit_repeats)], _orbit),
    "cli": ("bench_cli_start.py", lambda a: ["--repeat", str(a.cli_repeat)], _cli),
    "early": (
        "bench_early_stop.py",
        lambda a: ["--grid", str(a.early_grid), "--workers", str(a.workers), "--repeat", "1"],
        _early,
    ),
}
#: Headlines shown but never flagged: they do not time drillnes.
NOT_FLAGGED = ("baseline",)


def run(tree: Path, script: str, options: list[str], timeout: float, verbose: bool) -> tuple[str, float]:
    """The output of ``<tree>/benchmarks/<script>`` run with the tree's package, and its wall time."""
    env = {k: v for k, v in os.environ.items() if k not in ("DRILLNES_SCHEDULER", "DRILLNES_DEBUG")}
    env["PYTHONPATH"] = str(tree / "src")
    env["MPLBACKEND"] = "Agg"
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, str(tree / "benchmarks" / script), *options],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    took = time.perf_counter() - t0
    if verbose or proc.returncode != 0:
        print(f"--- {tree / 'benchmarks' / script} {' '.join(options)} ({took:.0f} s)\n{proc.stdout}{proc.stderr}")
    if proc.returncode != 0:
        raise SystemExit(f"{script} failed with the tree {tree} (exit code {proc.returncode})")
    return proc.stdout, took


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--old-tree", type=Path, required=True, help="checkout of the old code (its src/, benchmarks/)")
    ap.add_argument("--new-tree", type=Path, default=HERE.parent, help="the current tree (default: this checkout)")
    ap.add_argument("--only", default=",".join(BENCHES), help=f"comma-separated, of {', '.join(BENCHES)}")
    ap.add_argument("--rounds", type=int, default=1, help="interleaved runs of each tree; the best is kept")
    ap.add_argument("--threshold", type=float, default=1.05, help="flag a new / old ratio above this")
    ap.add_argument("--orbit-repeats", type=int, default=3)
    ap.add_argument("--cli-repeat", type=int, default=3)
    ap.add_argument("--early-grid", type=int, default=30)
    ap.add_argument("--workers", type=int, default=2, help="workers of bench_early_stop")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds per benchmark run")
    ap.add_argument("--verbose", action="store_true", help="print each run's output")
    args = ap.parse_args()
    names = [n.strip() for n in args.only.split(",") if n.strip()]
    unknown = [n for n in names if n not in BENCHES]
    if unknown:
        ap.error(f"--only: unknown {', '.join(unknown)}; known: {', '.join(BENCHES)}")
    trees = {"old": args.old_tree.resolve(), "new": args.new_tree.resolve()}
    for side, tree in trees.items():
        if not (tree / "src" / "drillnes").is_dir():
            ap.error(f"{side} tree {tree}: no src/drillnes")
    print(f"old: {trees['old']}\nnew: {trees['new']}")
    best: dict[str, dict[str, dict[str, float]]] = {n: {"old": {}, "new": {}} for n in names}
    flip = False
    for r in range(args.rounds):
        for name in names:
            script, options, parse = BENCHES[name]
            order = ("new", "old") if flip else ("old", "new")
            flip = not flip
            for side in order:
                out, took = run(trees[side], script, options(args), args.timeout, args.verbose)
                found = parse(out)
                if not found:
                    raise SystemExit(f"{script} ({side} tree): no timings found in its output:\n{out}")
                print(f"round {r + 1}, {name}, {side} tree: {len(found)} timings in {took:.0f} s")
                kept = best[name][side]
                for key, value in found.items():
                    kept[key] = min(value, kept.get(key, value))
    flagged = 0
    print(f"\n{'benchmark':6s} {'headline':52s} {'old':>10s} {'new':>10s} {'new/old':>8s}")
    for name in names:
        old, new = best[name]["old"], best[name]["new"]
        for key in list(old) + [k for k in new if k not in old]:
            if key not in old or key not in new:
                print(f"{name:6s} {key:52s} only in the {'old' if key in old else 'new'} tree's output")
                continue
            ratio = new[key] / old[key] if old[key] else float("inf")
            flag = ""
            if any(part in key for part in NOT_FLAGGED):
                flag = "  (no drillnes: the noise)"
            elif ratio > args.threshold:
                flag, flagged = f"  SLOWER (> {args.threshold:g})", flagged + 1
            print(f"{name:6s} {key:52s} {old[key]:10.4g} {new[key]:10.4g} {ratio:8.3f}{flag}")
    print(
        f"\n{flagged} timing(s) over {args.threshold:g}x the old tree's"
        if flagged
        else "\nno timing over the threshold"
    )
    return 1 if flagged else 0


if __name__ == "__main__":
    sys.exit(main())

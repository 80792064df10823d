"""Hand-run benchmark of the command line's start. Not part of the test suite. Run::

    python benchmarks/bench_cli_start.py [--repeat 5]

Whole-process wall times, best of ``--repeat``, each against the baseline measured in the same run (a bare
``python -c "import numpy, scipy, numba"``, what any drillnes process pays before its own code):

* ``drillnes --help``;
* ``drillnes simulate --u 2 --json`` (a 400 s run of the rig, warm numba cache: run once first);
* ``drillnes simulate --u 2 --nes set1 --json``.

It also lists the heavy packages (matplotlib, xarray, h5netcdf, rich, dask, distributed, optuna, pywt,
pandas) that ``simulate --json`` imports: none is needed there.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

PY = sys.executable
HEAVY = (
    "matplotlib",
    "xarray",
    "h5netcdf",
    "rich",
    "dask",
    "distributed",
    "optuna",
    "pywt",
    "pandas",
    "scipy.optimize",
)
CASES = {
    "baseline: import numpy, scipy, numba": [PY, "-c", "import numpy, scipy, numba"],
    "drillnes --help": [PY, "-m", "drillnes", "--help"],
    "drillnes simulate --u 2 --json": [PY, "-m", "drillnes", "simulate", "--u", "2", "--json"],
    "drillnes simulate --u 2 --nes set1 --json": [
        PY,
        "-m",
        "drillnes",
        "simulate",
        "--u",
        "2",
        "--nes",
        "set1",
        "--json",
    ],
}
PROBE = (
    "import sys\nfrom drillnes.cli import app\ntry:\n    app(['simulate', '--u', '2', '--json'], "
    "standalone_mode=False)\nexcept SystemExit:\n    pass\n"
    f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules), file=sys.stderr)"
)


def best_of(cmd: list[str], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    for cmd in CASES.values():  # warm the numba cache and the OS file cache
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    base = None
    for name, cmd in CASES.items():
        t = best_of(cmd, args.repeat)
        base = base or t
        print(f"{name:45s} {t:6.3f} s   {t / base:5.2f}x the baseline")
    probe = subprocess.run([PY, "-c", PROBE], check=True, capture_output=True, text=True)
    heavy = probe.stderr.strip().splitlines()[-1] if probe.stderr.strip() else ""
    print(f"heavy packages imported by simulate --json: {heavy or 'none'}")


if __name__ == "__main__":
    main()

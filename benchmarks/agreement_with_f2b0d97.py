"""The paper's numbers from the general chain against the hand-written kernel they came from before the general chain
(commit f2b0d97): Hopf points, the 2 V period and its max omega_l by shooting, Table 8 for sets 1 and 3 and
their stable-cycle intervals. The old code is taken from git (``git archive``) into a temporary folder and run
in a subprocess; the largest relative difference of each quantity is printed (the floor: <= 1e-10).

    python benchmarks/agreement_with_f2b0d97.py
"""

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

OLD = "f2b0d97"
SCRIPT = r"""
import json, sys
from drillnes import preset
from drillnes import equilibria as eq
from drillnes.periodic import find_periodic_orbit
from drillnes.study import criteria
out = {"hopf_no_nes": [h["drive_value"] for h in eq.hopf_points(preset())],
       "hopf_set1": [h["drive_value"] for h in eq.hopf_points(preset(nes="set1"))]}
orbit = find_periodic_orbit(preset(), 2.0)
out["period_2v"], out["wl_max_2v"] = float(orbit.period), float(orbit.bit_max)
for s in ("set1", "set3"):
    c = criteria(preset(nes=s))
    out[f"table8_{s}"] = [c["criterion1"], c["criterion2"], c["criterion3"]]
    out[f"stable_cycles_{s}"] = [list(map(float, iv)) for iv in c["stable_cycle_intervals"]]
json.dump(out, sys.stdout)
"""


def run(src: Path | None) -> dict:
    env = None
    if src is not None:
        import os

        env = dict(os.environ, PYTHONPATH=str(src))
    r = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, check=True)
    return json.loads(r.stdout)


def main():
    repo = Path(__file__).resolve().parent.parent
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "-C", str(repo), "archive", OLD, "src"], capture_output=True, check=True)
        subprocess.run(["tar", "-x", "-C", tmp], input=archive.stdout, check=True)
        old = run(Path(tmp) / "src")
    new = run(None)
    print(f"{'quantity':22s} {'old (' + OLD + ')':>34s} {'max rel. difference':>20s}")
    for key, ref in old.items():
        a, b = np.asarray(ref, float).ravel(), np.asarray(new[key], float).ravel()
        diff = np.max(np.abs(a - b) / np.maximum(np.abs(a), 1e-300)) if a.size == b.size else np.inf
        shown = np.array2string(a, precision=10, max_line_width=200)
        print(f"{key:22s} {shown:>34s} {diff:20.2e}")


if __name__ == "__main__":
    main()

"""The command line's start stays lean: importing the CLI and running ``simulate --json``
load none of the plotting, dataset, cluster or optimisation packages, nor scipy.optimize (benchmarks/bench_cli_start.py times it)."""

import json
import subprocess
import sys

# scipy.optimize alone costs 0.44 s of import: the analyses that need it (continuation, equilibria) load it.
HEAVY = ("matplotlib", "xarray", "h5netcdf", "dask", "distributed", "optuna", "pywt", "pandas", "scipy.optimize")
PROBE = """
import json, sys
import drillnes.cli
after_import = [m for m in {heavy!r} if m in sys.modules]
from drillnes.cli import app
try:
    app(["simulate", "--u", "2", "--t-end", "50", "--json"], standalone_mode=False)
except SystemExit:
    pass
print(json.dumps({{"import": after_import, "simulate": [m for m in {heavy!r} if m in sys.modules]}}),
      file=sys.stderr)
"""


def test_cli_import_and_simulate_json_do_not_load_heavy_packages():
    r = subprocess.run([sys.executable, "-c", PROBE.format(heavy=HEAVY)], capture_output=True, text=True, check=True)
    loaded = json.loads(r.stderr.strip().splitlines()[-1])
    assert loaded == {"import": [], "simulate": []}
    assert json.loads(r.stdout)["steady"]["kind"] == "periodic"  # it ran: the bare rig's stick-slip at 2 V

"""Memory that runs short is said in one line naming what to change, and nothing hangs on it: an address-space
limit (ulimit -v) too small for drillnes, requests whose estimate is out of reach, and the stability scan of a
chain of 500 nodes, whose Jacobians are built and solved in blocks."""

import json
import math
import os
import resource
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import brentq
from typer.testing import CliRunner

from drillnes import equilibria, preset
from drillnes.cli import app

MIB = 2**20


def command(args, cwd, address_space=None, env=None, timeout=300):
    """``drillnes ARGS`` through the console command's entry, under an address-space limit [bytes] if given."""

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (address_space, address_space))

    return subprocess.run(
        [sys.executable, "-m", "drillnes", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        env=dict(os.environ, PYTHONWARNINGS="ignore", **(env or {})),
        timeout=timeout,
        preexec_fn=limit if address_space else None,
    )


def one_line_error(r):
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("drillnes: error: "), r.stderr
    assert r.stdout == ""
    return lines[0]


# The address-space limit.


def test_a_tiny_address_space_limit_is_refused_at_once_instead_of_hanging(tmp_path):
    # Under it, the OpenBLAS that scipy bundles retried its allocation without end (deaf to SIGTERM).
    r = command(["simulate", "--t-end", "20"], tmp_path, address_space=400_000 * 1024, timeout=60)
    assert one_line_error(r) == (
        "drillnes: error: out of memory: the address-space limit (ulimit -v) of 391 MiB is below the ~768 MiB "
        "drillnes needs"
    )


def test_an_address_space_limit_above_the_need_runs(tmp_path):
    r = command(["simulate", "--t-end", "20", "--json"], tmp_path, address_space=2048 * MIB)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["final_state"]  # the whole run, within 2 GiB


def test_the_command_holds_blas_to_one_thread_unless_told_otherwise(tmp_path):
    probe = (
        "import atexit, os, sys\n"
        "atexit.register(lambda: print(*(os.environ[v] for v in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS',"
        " 'MKL_NUM_THREADS')), file=sys.stderr))\n"
        "sys.argv = ['drillnes', 'version']\n"
        "from drillnes.__main__ import main\n"
        "main()\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    r = subprocess.run(
        [sys.executable, "-c", probe], cwd=tmp_path, capture_output=True, text=True, env={**env, "MKL_NUM_THREADS": "3"}
    )
    assert r.returncode == 0, r.stderr
    assert r.stderr.split() == ["1", "1", "3"]


# Estimates out of reach name the option that makes them so.


def refused_inproc(monkeypatch, tmp_path, args):
    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(app, args)
    assert r.exception is None or isinstance(r.exception, SystemExit), r.exception
    assert r.exit_code == 2 and r.stdout == "", r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("drillnes: error: "), r.stderr
    assert os.listdir(tmp_path) == []
    return lines[0]


@pytest.mark.parametrize(
    ("args", "said"),
    [
        (["basins", "--grid", "100000x100000", "--t-end", "20"], "--grid 100000x100000 would need about"),
        (["sweep", "--n", "100000000", "--t-end", "20"], "--n 100000000 would need about"),
    ],
    ids=["basins", "sweep"],
)
def test_a_huge_count_of_runs_is_told_to_ask_for_fewer(monkeypatch, tmp_path, args, said):
    line = refused_inproc(monkeypatch, tmp_path, args)
    assert said in line and "--t-end" not in line
    assert line.endswith("use a coarser --grid" if args[0] == "basins" else "use a smaller --n")


@pytest.mark.parametrize(
    ("args", "advice"),
    [
        (["simulate", "--t-end", "20"], "out of memory: ask for less (a shorter --t-end, a larger --dt)"),
        (
            ["basins", "--grid", "2x2", "--t-end", "20"],
            "out of memory: ask for less (a shorter --t-end, a coarser --grid, a smaller --basin-stability, "
            "fewer --workers)",
        ),
        (["periodic"], "out of memory"),
    ],
    ids=["simulate", "basins", "periodic"],
)
def test_running_out_of_memory_names_the_options_of_the_command(monkeypatch, tmp_path, args, advice):
    def exhausted(*args, **kwargs):
        raise MemoryError

    for name in (
        "drillnes.cli.simulation._simulate",
        "drillnes.batch.basin_grid",
        "drillnes.periodic.find_periodic_orbit",
    ):
        monkeypatch.setattr(name, exhausted)
    assert refused_inproc(monkeypatch, tmp_path, args) == f"drillnes: error: {advice}"


# The equilibria of a chain of 500 nodes (999 states): its all-slip equilibrium, and a Hopf scan of 4000
# Jacobians of 999 x 999 (30 GB at once, hours of eigenvalue problems), refused naming the option.

N_NODES, K_SPRING, D_GROUND, U = 500, 77.5, 0.002, 2.0
TOP = {"J": 0.4765, "T_c": 0.37975, "b": 2.4245}
BIT = {"J": 0.0414, "T_s": 0.2781, "T_c": 0.0473, "omega_s": 1.4302, "delta": 2.0575, "b": 0.0105}
K_M = 4.3228


@pytest.fixture(scope="module")
def long_chain(tmp_path_factory):
    lines = ["[drive]", 'kind = "voltage"', f"k_m = {K_M}", f"u = {U}"]
    lines += [
        "[[node]]",
        f"J = {TOP['J']}",
        f'friction = {{ law = "coulomb", T_s = {TOP["T_c"]}, T_c = {TOP["T_c"]}, b = {TOP["b"]} }}',
    ]
    lines += ["[[node]]", "J = 0.05", f"d = {D_GROUND}"] * (N_NODES - 2)
    lines += [
        "[[node]]",
        f"J = {BIT['J']}",
        f'friction = {{ law = "stribeck", T_s = {BIT["T_s"]}, T_c = {BIT["T_c"]}, omega_s = {BIT["omega_s"]}, '
        f"delta = {BIT['delta']}, b = {BIT['b']} }}",
    ]
    lines += ["[[spring]]", f"k = {K_SPRING}"] * (N_NODES - 1)
    path = tmp_path_factory.mktemp("chain") / "chain500.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def bit_friction(w):
    return BIT["T_c"] + (BIT["T_s"] - BIT["T_c"]) * math.exp(-((w / BIT["omega_s"]) ** BIT["delta"])) + BIT["b"] * w


def test_the_hopf_scan_of_a_long_chain_is_refused_naming_the_option(long_chain, tmp_path):
    line = one_line_error(command(["equilibria", "--model", str(long_chain)], tmp_path))
    assert line.startswith("drillnes: error: the Hopf scan would solve 4000 eigenvalue problems of 999 states, about ")
    assert "scan fewer speeds with --hopf-grid " in line and line.endswith("or none with --hopf-grid 0")


def test_a_long_chain_s_equilibrium_within_bounded_memory_is_the_balance_of_drive_and_friction(long_chain, tmp_path):
    r = command(["equilibria", "--model", str(long_chain), "--hopf-grid", "0", "--json"], tmp_path, 1536 * MIB)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["hopf_points"] is None  # not scanned, and said so
    eq = out["all_slip_equilibrium"]
    # Every node turns at w: the motor's torque k_m u against the contacts' and the dampers' torques.
    ground = TOP["b"] + (N_NODES - 2) * D_GROUND
    w = brentq(lambda w: TOP["T_c"] + ground * w + bit_friction(w) - K_M * U, 1e-6, 10.0, xtol=1e-14)
    assert eq["speed"] == pytest.approx(w, rel=1e-9)
    # Stability from the linearised chain, written here in angles and speeds (the rigid rotation's 0 dropped):
    # the contacts' friction slopes and the dampers to ground, on a free-free chain of springs.
    n = N_NODES
    inertia = np.array([TOP["J"]] + [0.05] * (n - 2) + [BIT["J"]])
    r_s = w / BIT["omega_s"]
    stribeck_slope = (
        -(BIT["T_s"] - BIT["T_c"])
        * math.exp(-(r_s ** BIT["delta"]))
        * BIT["delta"]
        * r_s ** (BIT["delta"] - 1)
        / BIT["omega_s"]
    )
    damping = np.array([TOP["b"]] + [D_GROUND] * (n - 2) + [BIT["b"] + stribeck_slope])
    stiffness = K_SPRING * (np.diag(np.r_[1.0, 2.0 * np.ones(n - 2), 1.0]) - np.eye(n, k=1) - np.eye(n, k=-1))
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-stiffness / inertia[:, None], -np.diag(damping / inertia)]])
    np.save(tmp_path / "linearised.npy", a)
    # Solved in a process with one BLAS thread, as the command's: on two busy cores, BLAS threads contending with
    # other work take 14 s over it, one thread 0.7 s.
    solve = "import numpy as np, sys; ev = np.linalg.eigvals(np.load(sys.argv[1])); "
    solve += "print(np.delete(ev, np.argmin(np.abs(ev))).real.max())"
    r = subprocess.run(
        [sys.executable, "-c", solve, str(tmp_path / "linearised.npy")],
        capture_output=True,
        text=True,
        env=dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1"),
        check=True,
    )
    max_real = float(r.stdout)
    assert eq["max_real"] == pytest.approx(max_real, rel=1e-6)
    assert eq["stable"] is (max_real < 0)


def test_the_stability_scan_holds_one_block_of_jacobians_at_a_time_and_answers_the_same(monkeypatch):
    m = preset(nes="set1")
    whole = equilibria.hopf_points(m)
    built = []
    jacobians = equilibria.jacobians

    def recorded(model, ws):
        built.append(len(ws))
        return jacobians(model, ws)

    monkeypatch.setattr(equilibria, "SCAN_BLOCK_BYTES", 100 * 8 * 5 * 5)  # 100 Jacobians of the rig with an NES
    monkeypatch.setattr(equilibria, "jacobians", recorded)
    assert equilibria.hopf_points(m) == whole
    assert max(built) == 100 and sum(n for n in built if n > 1) == 4000

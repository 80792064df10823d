"""Refusals and failures of the environment: one line on stderr, exit code 2, no file, no process left behind;
interruptions that say how to continue; files with the user's umask."""

import json
import os
import signal
import stat
import subprocess
import sys
import textwrap
import time
import warnings

import numpy as np
import pytest
from typer.testing import CliRunner

import paper_laws
from drillnes import preset
from drillnes.checks import U_RANGE
from drillnes.cli import app
from drillnes.errors import ParameterError


def cli(args, cwd, env=None, **kw):
    full = dict(os.environ, PYTHONWARNINGS="ignore", **(env or {}))
    return subprocess.run(
        [sys.executable, "-m", "drillnes.cli", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        env=full,
        timeout=120,
        **kw,
    )


def assert_refused(returncode, stderr, stdout, message, cwd, before):
    assert returncode == 2, (returncode, stderr)
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("drillnes: error: ") and message in lines[0], stderr
    assert "Traceback" not in stderr and stdout == ""
    assert set(os.listdir(cwd)) == before  # no output, not even a temporary file


def refused(args, message, cwd, env=None):
    """Run the console command in a subprocess and check it refuses with one line."""
    before = set(os.listdir(cwd))
    r = cli(args, cwd, env)
    assert_refused(r.returncode, r.stderr, r.stdout, message, cwd, before)
    return r.stderr


def refused_inproc(monkeypatch, args, message, cwd):
    """The same in this process (faster; lets a test hide a module)."""
    monkeypatch.chdir(cwd)
    before = set(os.listdir(cwd))
    r = CliRunner().invoke(app, args)
    assert r.exception is None or isinstance(r.exception, SystemExit), r.exception
    assert_refused(r.exit_code, r.stderr, r.stdout, message, cwd, before)
    return r.stderr


# Missing optional dependencies: the import fails in-process (sys.modules[name] = None).


def invoke_without(monkeypatch, tmp_path, module, args, message):
    for name in list(sys.modules):
        if name == module or name.startswith(module + "."):
            monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, module, None)
    return refused_inproc(monkeypatch, args, message, tmp_path)


def test_missing_distributed_names_the_extra(monkeypatch, tmp_path):
    invoke_without(
        monkeypatch,
        tmp_path,
        "distributed",
        ["basins", "--grid", "2x2", "--scheduler", "tcp://127.0.0.1:8786", "--out", "b.nc"],
        "needs the distributed package: pip install 'drillnes[dask]'",
    )


def test_missing_distributed_through_the_environment_variable(monkeypatch, tmp_path):
    monkeypatch.setenv("DRILLNES_SCHEDULER", "tcp://127.0.0.1:8786")
    invoke_without(
        monkeypatch, tmp_path, "distributed", ["sweep", "--n", "2", "--out", "s.nc"], "pip install 'drillnes[dask]'"
    )


def test_missing_zarr_names_the_extra(monkeypatch, tmp_path):
    invoke_without(
        monkeypatch,
        tmp_path,
        "zarr",
        ["basins", "--grid", "2x2", "--out", "g.zarr"],
        "needs the zarr package: pip install 'drillnes[zarr]'",
    )


# Scheduler addresses.


def test_unreachable_scheduler_answers_quickly(tmp_path):
    t0 = time.monotonic()
    refused(
        ["basins", "--grid", "2x2", "--scheduler", "tcp://127.0.0.1:1", "--out", "b.nc"],
        "cannot reach the Dask scheduler at tcp://127.0.0.1:1",
        tmp_path,
    )
    assert time.monotonic() - t0 < 10


def test_malformed_scheduler_variable(tmp_path):
    refused(
        ["basins", "--grid", "2x2", "--out", "b.nc"],
        "DRILLNES_SCHEDULER 'not a url' is not a Dask scheduler",
        tmp_path,
        env={"DRILLNES_SCHEDULER": "not a url"},
    )
    refused(["criteria", "--scheduler", "tcp://host:99999"], "is not a Dask scheduler address", tmp_path)


def test_resume_naming_a_file(tmp_path):
    (tmp_path / "ckpt").write_text("not a directory")
    refused(["basins", "--grid", "2x2", "--resume", "ckpt", "--out", "b.nc"], "--resume: 'ckpt' is a file", tmp_path)


# Requests too large for memory are refused from an estimate, before anything is allocated.


@pytest.mark.parametrize(
    "args",
    [
        ["simulate", "--t-end", "1e12", "--out", "r.nc"],
        ["basins", "--t-end", "1e12", "--grid", "2x2", "--out", "b.nc"],
        ["wavelet", "--t-end", "1e12", "--plot", "w.png"],
        ["compare", "--t-end", "1e12", "--plot", "c.png"],
        ["sweep", "--t-end", "1e12", "--n", "3", "--out", "s.nc"],
    ],
    ids=lambda a: a[0],
)
def test_huge_t_end_is_refused_from_a_memory_estimate(monkeypatch, tmp_path, args):
    refused_inproc(monkeypatch, args, "--t-end 1e+12 s would need about", tmp_path)


def test_memory_estimate_counts_samples_and_events():
    from drillnes.integrate import trajectory_memory

    small = trajectory_memory(3, 400.0, 40001)
    assert 40001 * 2 * (8 + 8 * 7 + 2) < small < 10e6  # the default simulation: a few MB
    assert trajectory_memory(3, 1e12, 0, quadratures=False) > 1e14  # events alone grow with t_end


# One voltage range for every command.

VOLTAGE_ARGS = [
    ["simulate", "--u", "{}"],
    ["compare", "--u", "{}"],
    ["periodic", "--u", "{}"],
    ["basins", "--grid", "2x2", "--u", "{}"],
    ["wavelet", "--u", "{}"],
    ["equilibria", "--u-min", "{}"],
    ["equilibria", "--u-max", "{}"],
    ["sweep", "--u-range", "0.5,{}"],
    ["tmd", "--u-tune", "{}"],
    ["bifurcation", "--param", "k_nl", "--range", "0.001,0.01", "--u", "{}"],
    ["bifurcation", "--range", "0.5,{}"],
]


@pytest.mark.parametrize("value", ["-0.5", "1e6"])
@pytest.mark.parametrize("args", VOLTAGE_ARGS, ids=lambda a: " ".join(a[:-1]))
def test_every_command_refuses_voltages_outside_the_documented_range(monkeypatch, tmp_path, args, value):
    if args[0] == "sweep" and value == "-0.5":
        args = ["sweep", "--u-range", "-0.5,1"]
    if args[:2] == ["bifurcation", "--range"] and value == "-0.5":
        args = ["bifurcation", "--range", "-0.5,1"]
    refused_inproc(
        monkeypatch, [a.format(value) for a in args], f"must be in [{U_RANGE[0]:g}, {U_RANGE[1]:g}] V", tmp_path
    )


def test_voltage_range_is_in_the_help(tmp_path):
    for command in ("simulate", "basins", "wavelet", "equilibria", "sweep"):
        r = cli([command, "--help"], tmp_path)
        assert f"in [{U_RANGE[0]:g}, {U_RANGE[1]:g}] V" in " ".join(r.stdout.split()), command


# Output formats named by the extension.


@pytest.mark.parametrize(
    "args,message",
    [
        (["simulate", "--out", "x.txt"], "use .nc (netCDF)"),
        (["simulate", "--plot", "x.txt"], "use .png (PNG), .svg (SVG), .pdf (PDF)"),
        (["basins", "--grid", "2x2", "--out", "x.txt"], "use .nc (netCDF), .zarr (zarr)"),
        (["bifurcation", "--out", "x.json"], "use .nc (netCDF)"),
        (["optimize", "--budget", "1", "--out", "x.nc"], "use .json (JSON)"),
        (["wavelet", "--energy-plot", "e.jpeg"], "unknown extension"),
    ],
    ids=lambda v: " ".join(v) if isinstance(v, list) else "",
)
def test_unknown_output_extensions_are_refused(monkeypatch, tmp_path, args, message):
    refused_inproc(monkeypatch, args, message, tmp_path)


def test_a_file_named_like_a_zarr_store_is_refused(monkeypatch, tmp_path):
    (tmp_path / "grid.zarr").write_text("not a store")
    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(app, ["basins", "--grid", "2x2", "--out", "grid.zarr"])
    assert r.exit_code == 2 and r.stderr.strip().splitlines() == [
        "drillnes: error: --out: 'grid.zarr' is a file, not a zarr store"
    ]
    assert (tmp_path / "grid.zarr").read_text() == "not a store"


# Numerical dead ends of valid-looking input.


def test_equilibrium_continuation_without_a_start_is_a_parameter_error():
    from drillnes.continuation import Problem, continue_equilibria

    # At 0.05 V the motor torque k_m u_c = 0.22 N m is below the upper disc's Coulomb level plus the lower
    # disc's sliding level (T_su + T_cbl = 0.43 N m) whatever T_sl: no slipping equilibrium in the range.
    with pytest.raises(ParameterError, match="no slipping equilibrium"):
        continue_equilibria(Problem(preset(), "T_sl", 0.05), (10, 20))


def test_equilibrium_continuation_starts_on_the_fast_branch_beside_the_stuck_set():
    from drillnes.continuation import Problem, continue_equilibria

    # With T_sl in [10, 20] N m at 2 V the stuck set holds (k_m u_c < T_su + T_sl), but the Stribeck drop
    # leaves a fast slipping equilibrium too: k_m u_c = T_su + b_u w + T_cl(w). The branch starts there.
    branch = continue_equilibria(Problem(preset(), "T_sl", 2.0), (10, 20))
    d = paper_laws.rig_parameters(preset())
    for p in (branch.points[0], branch.points[-1]):
        m = preset().with_parameter("T_sl", p["param"])
        w = p["omega"]
        torque = (
            paper_laws.rig_parameters(m).T_su
            + paper_laws.rig_parameters(m).b_u * w
            + float(paper_laws.lower_friction(paper_laws.rig_parameters(m), w))
        )
        assert d.k_m * 2.0 == pytest.approx(torque, rel=1e-8)
        assert w > 1.0
    assert branch.points[0]["param"] == pytest.approx(10.0)


def test_no_slipping_equilibrium_on_the_command_line_is_one_line(tmp_path):
    refused(
        ["bifurcation", "--param", "T_sl", "--u", "0.05", "--range", "10,20", "--out", "b.nc"],
        "no slipping equilibrium",
        tmp_path,
    )


# Checkpoints.


def test_unreadable_checkpoint_chunks_are_computed_again(tmp_path):
    from drillnes.batch import BatchSettings, CheckpointWarning, basin_grid

    settings = BatchSettings(t_end=60.0, tail=15.0, chunk_size=2)
    ref = basin_grid(preset(nes="set1"), 2.0, (2, 3), settings=settings, workers=1)
    basin_grid(preset(nes="set1"), 2.0, (2, 3), settings=settings, workers=1, checkpoint_dir=tmp_path)
    (tmp_path / "chunk_000000.npz").write_bytes(b"PK\x03\x04 truncated")  # a BadZipFile
    np.savez(tmp_path / "chunk_000001.npz", kind=np.zeros(5, np.int8))  # readable, wrong contents
    with pytest.warns(CheckpointWarning) as record:
        again = basin_grid(preset(nes="set1"), 2.0, (2, 3), settings=settings, workers=1, checkpoint_dir=tmp_path)
    redone = sorted(
        os.path.basename(str(w.message).split("'")[1]) for w in record if issubclass(w.category, CheckpointWarning)
    )
    assert redone == ["chunk_000000.npz", "chunk_000001.npz"]
    for k in ("kind", "attractor", "period", "bit_max"):
        np.testing.assert_array_equal(ref[k].values, again[k].values)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the rewritten chunks are read back without complaint
        basin_grid(preset(nes="set1"), 2.0, (2, 3), settings=settings, workers=1, checkpoint_dir=tmp_path)


def test_corrupt_chunk_on_the_command_line_is_a_warning(tmp_path):
    args = [
        "basins",
        "--nes",
        "set1",
        "--grid",
        "2x2",
        "--t-end",
        "200",
        "--chunk-size",
        "2",
        "--workers",
        "1",
        "--resume",
        "ck",
        "--json",
    ]
    assert cli(args, tmp_path).returncode == 0
    (tmp_path / "ck" / "chunk_000001.npz").write_bytes(b"garbage")
    r = cli(args, tmp_path)
    assert r.returncode == 0 and "Traceback" not in r.stderr
    (warning,) = [line for line in r.stderr.splitlines() if line.startswith("drillnes: warning:")]
    assert "chunk_000001.npz" in warning and "computing it again" in warning
    assert json.loads(r.stdout)["fractions"]["equilibrium"] == 1.0


# Signals: workers die with their parent; an interruption says how to continue.

# Full-length runs (no early stopping), long enough that the signals below arrive while the batch runs.
BASINS = ["basins", "--grid", "10x10", "--chunk-size", "2", "--workers", "2", "--t-end", "2000", "--no-early-stop"]
BASINS += ["--out", "b.nc"]


needs_proc = pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="reads processes from /proc")


def _stat(pid):
    """(state, parent pid) of a process from /proc, or None when it is gone."""
    try:
        text = open(f"/proc/{pid}/stat").read()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2 :].split()
    return fields[0], int(fields[1])


def _children(pid):
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            st = _stat(int(entry))
            if st is not None and st[1] == pid:
                out.append(int(entry))
    return out


def _alive(pid):
    st = _stat(pid)
    return st is not None and st[0] != "Z"  # a zombie has ended; only its exit status is left


def _start_with_workers(args, cwd):
    p = subprocess.Popen(
        [sys.executable, "-m", "drillnes.cli", *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ, PYTHONWARNINGS="ignore"),
        # a child of a background job inherits SIGINT ignored; the test sends it as a terminal's Ctrl-C does
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 60
    workers = []
    while time.monotonic() < deadline:
        workers = _children(p.pid)
        if len(workers) >= 2:
            break
        time.sleep(0.05)
    assert len(workers) >= 2, "the pool's workers never started"
    time.sleep(0.5)  # let them start on their chunks
    return p, workers


def _gone_within(pids, seconds):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and any(_alive(q) for q in pids):
        time.sleep(0.05)
    return not any(_alive(q) for q in pids)


@needs_proc
def test_workers_die_when_the_parent_is_killed(tmp_path):
    p, workers = _start_with_workers(BASINS, tmp_path)
    p.send_signal(signal.SIGKILL)
    p.wait(timeout=10)
    assert _gone_within(workers, 5), workers
    assert not (tmp_path / "b.nc").exists()


@needs_proc
def test_worker_watchdog_without_pdeathsig(tmp_path):
    """The portable fallback: a worker whose parent disappears ends itself within a second."""
    script = textwrap.dedent("""
        import os, sys, time
        from drillnes.pools import set_up_worker
        main = os.getpid()
        pid = os.fork()
        if pid == 0:
            set_up_worker(main, False)
            time.sleep(60)
            os._exit(0)
        open(sys.argv[1], "w").write(str(pid))
        time.sleep(1.0)  # the worker is set up; now its parent goes
        os._exit(0)
    """)
    pid_file = tmp_path / "pid"
    subprocess.run(
        [sys.executable, "-c", script, str(pid_file)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=60
    )
    assert _gone_within([int(pid_file.read_text())], 5)


@needs_proc
@pytest.mark.parametrize("resume", [False, True], ids=["without-resume", "with-resume"])
def test_sigint_says_how_to_resume_and_stops_the_workers(tmp_path, resume):
    args = BASINS + (["--resume", "ck"] if resume else [])
    p, workers = _start_with_workers(args, tmp_path)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=20)
    assert p.returncode == 130 and "Traceback" not in err, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("drillnes: interrupted; ")
    assert (
        "rerun the same command to continue from the chunks finished in 'ck'" in last
        if resume
        else "rerun with --resume DIR" in last
    )
    assert _gone_within(workers, 5), workers
    assert not (tmp_path / "b.nc").exists()
    assert not [f for f in os.listdir(tmp_path) if f.startswith(".")]  # no temporary file left


# Permissions.


def test_outputs_follow_the_umask(tmp_path):
    r = cli(["simulate", "--t-end", "20", "--out", "run.nc"], tmp_path, preexec_fn=lambda: os.umask(0o022))
    assert r.returncode == 0, r.stderr
    assert stat.S_IMODE((tmp_path / "run.nc").stat().st_mode) == 0o644
    r = cli(
        ["basins", "--grid", "2x2", "--t-end", "40", "--workers", "1", "--resume", "ck", "--out", "b.nc"],
        tmp_path,
        preexec_fn=lambda: os.umask(0o027),
    )
    assert r.returncode == 0, r.stderr
    assert stat.S_IMODE((tmp_path / "b.nc").stat().st_mode) == 0o640
    assert stat.S_IMODE((tmp_path / "ck" / "chunk_000000.npz").stat().st_mode) == 0o640


@pytest.mark.parametrize("u_tune", ["0.1", "4.5"], ids=["stuck", "above E"])
def test_tmd_tuned_where_no_cycle_exists_is_one_line(tmp_path, u_tune):
    # Below u_E the discs stay stuck and above E the run from rest ends on the equilibrium: there is no
    # stick-slip cycle to tune the TMD to.
    refused(["tmd", "--nes", "set3", "--u-tune", u_tune], "limit cycle", tmp_path)


@pytest.mark.parametrize(
    "args,message",
    [
        (["compare-absorbers", "--model", "missing.toml"], "cannot read model file"),
        (["compare-absorbers", "--model", "rig.toml"], "is not a [well] model"),
        (["compare-absorbers", "--set-points", "1"], "--set-points must be >= 2"),
        (["compare-absorbers", "--robustness", "-1"], "--robustness must be >= 0"),
        (["compare-absorbers", "--model", "wellB", "--element-length", "0"], "--element-length must be > 0"),
        (["optimize", "--absorber", "tvd"], "'tvd' is not one of 'nes', 'tmd', 'nltva'"),
        (["optimize", "--absorber", "tmd", "--model", "wellB"], "leave out --model"),
    ],
)
def test_the_comparison_commands_refuse_bad_input_in_one_line(monkeypatch, tmp_path, args, message):
    (tmp_path / "rig.toml").write_text('[drive]\nkind = "voltage"\nk_m = 4.3228\nu = 2.0\n[[node]]\nJ = 0.4765\n')
    refused_inproc(monkeypatch, args, message, tmp_path)

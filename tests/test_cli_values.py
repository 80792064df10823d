"""Values refused rather than taken silently, and long work that says what it does: a sampling step longer than the
run, seeds outside the diagram, depth profiles outside the run, tolerances that control nothing, a well lumped
beyond reach, a compile."""

import io as std_io
import os
import re

import numpy as np
import pytest
import xarray as xr
from numba import njit

from drillnes import preset, progress, simulate
from drillnes.continuation import Problem, bifurcation_diagram
from drillnes.errors import ParameterError
from drillnes.io import load_well
from drillnes.physics import well as well_module
from test_errors import cli, refused


def test_a_sampling_step_beyond_the_run_is_refused(tmp_path):
    refused(["simulate", "--t-end", "20", "--dt", "100", "--out", "run.nc"], "--dt must be at most half", tmp_path)


def test_the_saved_run_holds_its_final_state_where_the_samples_stop_short(tmp_path):
    """With --dt 3 on a 20 s run the samples end at 18 s; the file still holds the state at 20 s, which is the
    state a finely sampled run has at its last sample (sampling does not change the integration)."""
    r = cli(["simulate", "--t-end", "20", "--dt", "3", "--out", "run.nc"], tmp_path)
    assert r.returncode == 0, r.stderr
    with xr.open_dataset(tmp_path / "run.nc", engine="h5netcdf") as ds:
        assert float(ds["time"][-1]) == 18.0 and float(ds.attrs["t_final"]) == 20.0
        final = ds["final_state"].values
        assert list(ds["state"].values) == ["alpha", "omega_u", "omega_l"]
        assert list(ds["state_units"].values) == ["rad", "rad/s", "rad/s"]
    fine = simulate(preset(), 2.0, 20.0, dt=0.01)
    assert fine.t[-1] == pytest.approx(20.0)
    np.testing.assert_allclose(final, fine.y[:, -1], rtol=1e-9, atol=1e-11)


def test_seeds_outside_the_range_are_refused(tmp_path):
    refused(["bifurcation", "--range", "1.5,2", "--seeds", "1.0,1.8"], "--seeds: 1 outside the range", tmp_path)
    with pytest.raises(ParameterError, match="seeds 1 lie outside the range"):
        bifurcation_diagram(Problem(preset(), "u"), (1.5, 2.0), seeds=(1.0, 1.8))


def test_depth_profiles_outside_the_run_or_without_a_well_are_refused(tmp_path):
    base = ["simulate", "--t-end", "5", "--plot", "w.png", "--profiles-at"]
    refused([*base, "2,9", "--model", "wellB"], "--profiles-at: 9 s outside the run [0, 5] s", tmp_path)
    refused([*base, "2"], "not a [well]", tmp_path)


def test_a_chain_file_beyond_reach_is_refused_before_it_is_built(tmp_path):
    """A chain written node by node (by a script, say) of more nodes than any run can afford is refused, as a
    well lumped that finely is, and the largest one allowed is taken."""
    from drillnes.physics.chain import MAX_NODES, load_chain_toml

    def chain_file(nodes):
        return (
            '[drive]\nkind = "voltage"\nk_m = 4.3228\nu = 2.0\n'
            + "[[node]]\nJ = 0.01\n" * nodes
            + "[[spring]]\nk = 1.0\n" * (nodes - 1)
        )

    (tmp_path / "long.toml").write_text(chain_file(MAX_NODES + 1))
    refused(["simulate", "--model", "long.toml", "--t-end", "1"], "nodes is beyond the 10,000 in reach", tmp_path)
    assert load_chain_toml(chain_file(MAX_NODES)).n_nodes == MAX_NODES


def test_a_well_lumped_beyond_reach_is_refused_before_it_is_built(tmp_path):
    text = well_module.preset_path("wellB").read_text()
    (tmp_path / "fine.toml").write_text(re.sub(r"(?m)^element_length = .*$", "element_length = 0.01", text))
    err = refused(["simulate", "--model", "fine.toml", "--t-end", "20"], "nodes, beyond the 10,000 in reach", tmp_path)
    shortest = float(re.search(r"at least ([0-9.]+) m", err).group(1))
    well = load_well("wellB")
    # the advice holds: at the element length it names the well is within reach, and just below it is not
    nodes = 1 + sum(n for _, n, _ in well.with_element_length(shortest * 1.001).element_lengths())
    assert nodes <= well_module.MAX_LUMPED_NODES
    with pytest.raises(ParameterError, match="beyond the"):
        well.with_element_length(shortest * 0.9).element_lengths()


def test_a_compile_is_reported_while_it_runs():
    """A numba compile (not a load from the cache) says what it compiles and how long it took."""

    @njit
    def freshly_compiled(x):
        return 2.0 * x + 1.0

    stream = std_io.StringIO()
    with progress.reporting(progress.LineReporter(stream)):
        assert freshly_compiled(1.5) == 4.0
        assert freshly_compiled(2.5) == 6.0  # compiled already: nothing more to say
    lines = stream.getvalue().splitlines()
    assert lines[0] == "compiling numba kernel freshly_compiled (once per machine, then cached) ..."
    assert re.fullmatch(r"compiled freshly_compiled in [0-9.]+ s", lines[1]) and len(lines) == 2


def test_a_forked_worker_says_its_own_compiles_with_its_process_id(tmp_path):
    """A pool worker forked before the kernel it runs was loaded compiles it itself: that is said too, with the
    worker's process id (its parent, which compiled nothing, says nothing)."""

    @njit
    def compiled_in_the_worker(x):
        return 3.0 * x

    log = tmp_path / "log.txt"
    with open(log, "w") as stream, progress.reporting(progress.LineReporter(stream)):
        stream.flush()
        pid = os.fork()
        if pid == 0:  # the worker: compile, then leave at once, as a pool worker's exit does
            code = 0 if compiled_in_the_worker(2.0) == 6.0 else 1
            stream.flush()
            os._exit(code)
        _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
    lines = log.read_text().splitlines()
    assert (
        lines[0] == f"worker {pid}: compiling numba kernel compiled_in_the_worker (once per machine, then cached) ..."
    )
    assert re.fullmatch(rf"worker {pid}: compiled compiled_in_the_worker in [0-9.]+ s", lines[1]) and len(lines) == 2


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [("--rtol", "10", "rtol must be in (0, 0.1], got 10"), ("--atol", "1e6", "atol must be in (0, 0.001]")],
)
def test_tolerances_that_control_no_error_are_refused(tmp_path, option, value, message):
    """A relative tolerance of 10 let the run print speeds of -3.6e13 rad/s; such tolerances are refused."""
    refused(["simulate", "--t-end", "5", option, value], message, tmp_path)


def test_a_compile_that_fails_says_it_stopped():
    from numba.core.errors import TypingError

    @njit
    def untypable(x):
        return x.no_such_attribute

    stream = std_io.StringIO()
    with progress.reporting(progress.LineReporter(stream)), pytest.raises(TypingError):
        untypable(1.0)
    assert re.fullmatch(r"stopped compiling untypable after [0-9.]+ s", stream.getvalue().splitlines()[-1])


def test_a_long_run_reports_how_far_it_got_without_changing_its_steps():
    """The progress rule pauses the kernel at even steps of simulated time: the run is the same, sample for
    sample and step for step (each resume evaluates the field once more), and the count climbs to its end."""
    from drillnes.integrate import RunProgress

    stream = std_io.StringIO()
    plain = simulate(preset(nes="set1"), 2.0, 400.0)
    rule = RunProgress("simulating 400 s", 0.0, 400.0, parts=20, quiet_for=0.0)
    with progress.reporting(progress.LineReporter(stream, interval=0.0)), rule:
        reported = simulate(preset(nes="set1"), 2.0, 400.0, early_stop=rule)
    np.testing.assert_array_equal(reported.y, plain.y)
    assert reported.stats["steps"] == plain.stats["steps"]
    counts = [int(m.group(1)) for m in re.finditer(r"simulating 400 s: (\d+)/20", stream.getvalue())]
    assert counts == sorted(counts) and counts[-1] == 20 and len(counts) >= 10
    assert stream.getvalue().splitlines()[-1].startswith("simulating 400 s: done in")


def test_a_slow_periodic_orbit_search_says_how_far_it_got_and_finds_the_same_orbit(monkeypatch):
    """The transient that seeds the shooting and the Newton iterations report their counts once they take long
    (here at once); the orbit found is the one found in silence, digit for digit."""
    from drillnes.periodic import find_periodic_orbit

    quiet = find_periodic_orbit(preset(), 2.0)
    monkeypatch.setattr(progress, "QUIET_FOR", 0.0)
    stream = std_io.StringIO()
    with progress.reporting(progress.LineReporter(stream, interval=0.0)):
        shown = find_periodic_orbit(preset(), 2.0)
    assert shown.period == quiet.period and np.array_equal(shown.x0, quiet.x0)
    said = stream.getvalue()
    transient = [int(c) for c in re.findall(r"simulating the 400 s transient: (\d+)/100", said)]
    assert transient == sorted(transient) and transient[-1] == 100
    newton = [int(c) for c in re.findall(r"Newton iterations \(at most 30\): (\d+)/30", said)]
    assert newton == list(range(quiet.newton_iterations)), said  # the iterations done before each next one
    assert "Newton iterations (at most 30): done in" in said


def test_a_short_run_stays_quiet():
    from drillnes.integrate import RunProgress

    stream = std_io.StringIO()
    with progress.reporting(progress.LineReporter(stream)), RunProgress("simulating 5 s", 0.0, 5.0) as rule:
        simulate(preset(), 2.0, 5.0, early_stop=rule)
    assert stream.getvalue() == ""

"""Interruptions (Ctrl-C, SIGTERM). Every command that integrates, continues or optimises stops cleanly on a
SIGINT at any moment: exit code 130 and the line that says so, no traceback and no crash, no worker process
left, nothing half-written. Underneath, the mechanisms of drillnes.interrupts, in-process."""

import concurrent.futures
import os
import pickle
import signal
import subprocess
import sys
import textwrap
import time
import weakref

import pytest

from drillnes import interrupts

pytestmark = pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="reads processes from /proc")

ENV = dict(os.environ, PYTHONWARNINGS="ignore")


@pytest.fixture
def sigint_raises():
    """SIGINT raises KeyboardInterrupt in this process, as in a command typed at a terminal, even where the test
    run inherited it ignored (a background job of a shell)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def _start(args, cwd, env=ENV):
    # SIG_DFL: a child of a background job inherits SIGINT ignored, and then ignores it as a background job of a
    # shell does; these tests need it to take the signal as a command typed at a terminal does.
    return subprocess.Popen(
        [sys.executable, "-m", "drillnes", *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def _status(pid, field):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith(field + ":"):
                    return line.split()[1]
    except OSError:
        pass
    return None


def _descendants(pid):
    children = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            ppid = _status(int(entry), "PPid")
            if ppid is not None:
                children.setdefault(int(ppid), []).append(int(entry))
    out, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out


def _alive(pid):
    state = _status(pid, "State")
    return state is not None and state != "Z"


def _gone_within(pids, seconds):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and any(_alive(q) for q in pids):
        time.sleep(0.05)
    return not any(_alive(q) for q in pids)


def interruption_problems(returncode, err, workers):
    """What is wrong with how a command ended on a SIGINT: anything but exit code 130 with the line that says
    so last, and no traceback, crash or worker process left."""
    problems = []
    if returncode != 130:
        problems.append(f"exit code {returncode}")
    problems += [
        f"{sign!r} on stderr" for sign in ("Traceback", "Exception ignored", "Fatal Python error") if sign in err
    ]
    lines = err.strip().splitlines()
    if not (lines and lines[-1].startswith("drillnes: interrupted")):
        problems.append("no 'drillnes: interrupted' last")
    if not _gone_within(workers, 5):
        problems.append(f"workers left: {workers}")
    return problems


def assert_interrupted_cleanly(returncode, err, workers):
    problems = interruption_problems(returncode, err, workers)
    assert not problems, (problems, err[-3000:])


def _interrupted_run(args, after, cwd):
    """Run the command in ``cwd``, SIGINT ``after`` s after its start; (exit code, stderr, every process it had
    from then until it ended)."""
    p = _start(args, cwd)
    try:
        time.sleep(after)
        workers = set(_descendants(p.pid))
        p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 90  # a swallowed interruption lets the work go on: longer than this
        while p.poll() is None and time.monotonic() < deadline:
            workers.update(_descendants(p.pid))
            time.sleep(0.02)
        _, err = p.communicate(timeout=10)  # EOF once the workers, holding its pipes too, are gone
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    return p.returncode, err, sorted(workers)


# Each runs far longer than the latest interruption (at least three times as long on a 2-core machine). At 0.5 s
# it is loading (Python's imports), at 3 s starting (loading its kernels, starting its workers, its journal) or at
# work, at 6 s at work: the long simulations of simulate, compare and wavelet, the continuations of fig12,
# bifurcation, criteria and tmd, the shooting's transient of periodic, the pool's chunks, draws and trials of
# basins, study, robustness, optimize and compare-absorbers, the sweep's runs, and the report's stages.
COMMANDS = {
    "simulate": ["simulate", "--t-end", "600000", "--dt", "1", "--out", "run.nc"],
    "compare": ["compare", "--t-end", "100000", "--plot", "c.png"],
    "fig12": ["fig12", "--plot", "f12.png"],
    "bifurcation": ["bifurcation", "--nes", "set1", "--ds-max", "0.02", "--plot", "bif.png"],
    "basins": ["basins", "--grid", "60x60", "--t-end", "600", "--no-early-stop", "--chunk-size", "40", "--out", "b.nc"],
    "optimize": ["optimize", "--budget", "50", "--no-verify", "--storage", "st.journal"],
    "periodic": ["periodic", "--model", "wellB"],
    "sweep": ["sweep", "--n", "321", "--t-end", "3000", "--out", "sweep.nc"],
    "wavelet": ["wavelet", "--t-end", "3000", "--plot", "w.png"],
    "criteria": ["criteria", "--model", "chain7.toml"],
    "study": ["study", "--param", "k_nl"],
    "robustness": ["robustness", "--n", "50"],
    "tmd": ["tmd", "--model", "chain7.toml", "--u-tune", "2.0"],
    "compare-absorbers": ["compare-absorbers", "--budget", "10", "--set-points", "5", "--robustness", "5"],
    "reproduce": ["reproduce", "--quick", "--out", "rep"],
}
INTERRUPT_AFTER = (0.5, 3.0, 6.0)
TRIES = 5

# The rig with its NES on the bit, its upper disc split into six nodes joined by stiff springs: a chain whose
# continuations take a while.
CHAIN7 = (
    '[drive]\nkind = "voltage"\nk_m = 4.3228\nrange = [0.0, 4.2]\n'
    + '[[node]]\nJ = 0.0794167\nfriction = { law = "coulomb", T_s = 0.37975, T_c = 0.37975, b = 2.4245 }\n'
    + "[[node]]\nJ = 0.0794167\n" * 5
    + '[[node]]\nJ = 0.0414\nfriction = { law = "stribeck", T_s = 0.2781, T_c = 0.0473, omega_s = 1.4302, '
    + "delta = 2.0575, b = 0.0105 }\n"
    + "[[spring]]\nk = 50.0\n" * 5
    + "[[spring]]\nk = 0.0775\n"
    + "[[absorber]]\nnode = -1\nJ = 0.025895\nk_nl = 0.002515\nc = 0.0105\n"
)
#: Files a command reads, written into its directory before it starts.
GIVEN = {"criteria": {"chain7.toml": CHAIN7}, "tmd": {"chain7.toml": CHAIN7}}


def _left_problems(command, cwd, after, err):
    """What an interrupted command left in its directory that it should not have."""
    left = set(os.listdir(cwd)) - set(GIVEN.get(command, {}))
    if command == "optimize":
        problems = []
        if after == INTERRUPT_AFTER[-1] and "continue from the designs kept in 'st.journal'" not in err:
            problems.append("no hint about --storage")
        # The journal: whole records only, and no trial left running (nor its lock).
        if not left <= {"st.journal"}:
            problems.append(f"files left: {sorted(left)}")
        elif left and "RUNNING" in _journal_trial_states(cwd / "st.journal"):
            problems.append("a RUNNING trial in the journal")
        return problems
    if command == "reproduce":
        # The stages done so far stay cached, each entry whole, to be taken up by the next run; nothing else.
        return _report_left_problems(cwd, left)
    return [f"files left: {sorted(left)}"] if left else []  # no output, not even a temporary file


def _report_left_problems(cwd, left):
    from drillnes.io import written_by_drillnes
    from drillnes.report import CACHE_MARKER

    if not left:
        return []
    if left != {"rep"}:
        return [f"files left: {sorted(left)}"]
    problems = []
    for path in sorted((cwd / "rep").rglob("*")):
        if path.is_dir():
            continue
        name = path.relative_to(cwd / "rep")
        if path.name.startswith("."):
            problems.append(f"a temporary or lock file left: {name}")
        elif name.parts[0] == "cache" and path.suffix == ".pkl":
            try:
                pickle.loads(path.read_bytes())
            except Exception as exc:
                problems.append(f"a cache entry cut short: {name} ({type(exc).__name__})")
        elif not (str(name) == f"cache/{CACHE_MARKER}" or written_by_drillnes(path)):
            problems.append(f"a file that is not drillnes' whole output: {name}")
    return problems


def _journal_trial_states(path):
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    storage = JournalStorage(JournalFileBackend(str(path)))
    return [t.state.name for s in storage.get_all_studies() for t in storage.get_all_trials(s._study_id)]


@pytest.mark.slow
@pytest.mark.parametrize("command", COMMANDS)
def test_sigint_at_any_moment_stops_the_command_cleanly(command, tmp_path):
    runs = [(after, i) for after in INTERRUPT_AFTER for i in range(TRIES)]
    for after, i in runs:
        (tmp_path / f"{after}-{i}").mkdir()
        for name, text in GIVEN.get(command, {}).items():
            (tmp_path / f"{after}-{i}" / name).write_text(text)
    with concurrent.futures.ThreadPoolExecutor(2) as pool:  # two at once: the tests' machines have 2 cores
        results = list(pool.map(lambda r: _interrupted_run(COMMANDS[command], r[0], tmp_path / f"{r[0]}-{r[1]}"), runs))
    failed = {}
    for (after, i), (returncode, err, workers) in zip(runs, results):
        problems = interruption_problems(returncode, err, workers)
        problems += _left_problems(command, tmp_path / f"{after}-{i}", after, err)
        if problems:
            failed[f"SIGINT {after} s after the start, try {i}"] = (problems, err[-1500:])
    assert not failed, failed


@pytest.mark.parametrize("signals", [1, 2])
def test_sigint_while_numba_loads_its_c_extensions_stops_the_command_cleanly(tmp_path, signals):
    """SIGINT (once, or twice: the second is taken at once) just as numba's C extension starts up, which imports
    another and fails with an ImportError and a traceback when an interruption cuts that short."""
    script = textwrap.dedent(f"""
        import os, signal, sys

        class InterruptOnImport:
            def find_spec(self, name, path=None, target=None):
                if name == "numba._devicearray":
                    sys.meta_path.remove(self)
                    for _ in range({signals}):
                        os.kill(os.getpid(), signal.SIGINT)
                return None

        sys.meta_path.insert(0, InterruptOnImport())
        sys.argv = ["drillnes", "simulate", "--t-end", "5"]
        from drillnes.__main__ import main
        main()
    """)
    (tmp_path / "interrupted_import.py").write_text(script)
    r = subprocess.run(
        [sys.executable, "interrupted_import.py"],
        cwd=tmp_path,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    assert_interrupted_cleanly(r.returncode, r.stderr, [])


@pytest.mark.slow
def test_sigint_during_the_first_compile_waits_for_it_and_leaves_a_cache_that_works(tmp_path):
    """With nothing compiled (fresh numba and kernel caches): an interruption during a compile stops the command
    once that compile has ended (saying so), with no half-built kernel in numba's cache or drillnes' records."""
    env = dict(ENV, NUMBA_CACHE_DIR=str(tmp_path / "numba"), XDG_CACHE_HOME=str(tmp_path / "xdg"))
    args = ["equilibria", "--plot", "eq.png"]
    p = _start(args, tmp_path, env)
    time.sleep(4.0)  # past the imports, into the compile of its kernels (several seconds)
    workers = _descendants(p.pid)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=300)
    assert_interrupted_cleanly(p.returncode, err, workers)
    assert interrupts.COMPILE_NOTICE in err
    again = subprocess.run(
        [sys.executable, "-m", "drillnes", *args], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert again.returncode == 0, again.stderr
    assert (tmp_path / "eq.png").stat().st_size > 0


def test_kernel_calls_survive_interruptions_raised_anywhere_in_them(tmp_path):
    """A KeyboardInterrupt raised at any bytecode of a kernel call from Python (a timer's signal every 0.3 ms):
    each ends the call cleanly, and the calls after it compute what they did before. The compiled kernels once
    handed their cursor back as a NamedTuple, which numba builds by calling Python code that the interruption
    broke: a segfault."""
    script = textwrap.dedent("""
        import signal, sys, time
        from drillnes import preset
        from drillnes.integrate import flow_with_monodromy

        model = preset()
        before = flow_with_monodromy(model, 2.0, [1.0, 3.0, 1.0], 0.05).monodromy

        def interrupt(signum, frame):
            if frame is not None and frame.f_code.co_filename != __file__:  # inside the library's call
                raise KeyboardInterrupt

        signal.signal(signal.SIGALRM, interrupt)
        interrupted = completed = 0
        deadline = time.monotonic() + 4.0
        signal.setitimer(signal.ITIMER_REAL, 0.0003, 0.0003)
        while time.monotonic() < deadline:
            try:
                flow_with_monodromy(model, 2.0, [1.0, 3.0, 1.0], 0.05)
                completed += 1
            except KeyboardInterrupt:
                interrupted += 1
        signal.setitimer(signal.ITIMER_REAL, 0, 0)
        after = flow_with_monodromy(model, 2.0, [1.0, 3.0, 1.0], 0.05).monodromy
        print(interrupted, completed, (after == before).all())
    """)
    (tmp_path / "storm.py").write_text(script)
    r = subprocess.run(
        [sys.executable, "-X", "faulthandler", "storm.py"], cwd=tmp_path, env=ENV, capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr[-3000:]
    interrupted, completed, unchanged = r.stdout.split()
    assert int(interrupted) > 1000 and unchanged == "True", r.stdout


def test_a_deferred_section_takes_the_interruption_at_its_end(sigint_raises):
    handler = signal.getsignal(signal.SIGINT)
    done = []
    with pytest.raises(KeyboardInterrupt), interrupts.deferred():
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)  # the handler runs here: it only records
        done.append("the section's work")
    assert done == ["the section's work"]
    assert signal.getsignal(signal.SIGINT) is handler


def test_a_second_interruption_inside_a_section_is_taken_at_once(sigint_raises):
    handler = signal.getsignal(signal.SIGINT)
    done = []
    with pytest.raises(KeyboardInterrupt), interrupts.deferred():
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        done.append("the rest of the section")
    assert done == []
    assert signal.getsignal(signal.SIGINT) is handler


def test_a_compile_takes_the_interruption_once_it_has_ended(sigint_raises):
    from numba import njit
    from numba.core import event

    source = f"def fresh(x):\n    return x * {time.time_ns()} + 1.0\n"  # new code each run: numba compiles it
    namespace = {}
    exec(compile(source, "<fresh>", "exec"), namespace)
    fresh = njit(namespace["fresh"])

    class InterruptAtTheStart(event.Listener):
        def on_start(self, ev):
            os.kill(os.getpid(), signal.SIGINT)  # its handler runs at the compiler's next bytecode

        def on_end(self, ev):
            pass

    with pytest.raises(KeyboardInterrupt), event.install_listener("numba:compile", InterruptAtTheStart()):
        fresh(1.0)
    assert len(fresh.signatures) == 1  # compiled whole, the interruption taken after it
    assert fresh(1.0) == fresh.py_func(1.0)


def test_an_interruption_that_a_callback_swallowed_is_raised_at_the_next_safe_point(capfd, sigint_raises):
    class Held:
        pass

    def callback(ref):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.01)  # the handler raises here, inside a weakref callback, whose exceptions Python only prints

    held = Held()
    with pytest.raises(KeyboardInterrupt), interrupts.handling():
        ref = weakref.ref(held, callback)
        del held  # the callback runs, and swallows the KeyboardInterrupt
        assert ref() is None
        interrupts.check()
    assert "Exception ignored" not in capfd.readouterr().err
    interrupts.check()  # outside a command: nothing pending


def test_an_error_after_a_swallowed_interruption_is_reported_as_the_interruption():
    class Held:
        pass

    def callback(ref):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.01)

    held = Held()
    with pytest.raises(interrupts.Terminated), interrupts.handling():
        ref = weakref.ref(held, callback)
        del held
        assert ref() is None
        raise RuntimeError("what the swallowed interruption broke")


# Inputs a run cannot start from.


def test_a_state_beyond_the_physical_range_is_refused_naming_x0(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "drillnes", "simulate", "--x0", "1e200,0,0", "--t-end", "20"],
        cwd=tmp_path,
        env=ENV,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("drillnes: error: x0: alpha = 1e+200 is beyond"), r.stderr


def test_a_field_that_overflows_the_error_scale_ends_the_run_with_an_integration_error():
    """A field too large for the error scale (here a vanishing atol at a state at rest): the kernel's starting
    step finds no step and the run ends with a status, where it divided by zero (ZeroDivisionError)."""
    from drillnes import IntegrationError, preset, simulate

    with pytest.raises(IntegrationError, match="step size underflow at t = 0 s"):
        simulate(preset(), 2.0, 1.0, x0=[1.0, 0.0, 0.0], atol=1e-300)


def test_an_arithmetic_error_of_compiled_code_is_one_line(monkeypatch):
    """Compiled code divides as Python does, raising ZeroDivisionError on a zero: one line, no traceback."""
    from typer.testing import CliRunner

    from drillnes import cli
    from drillnes.cli import simulation

    def divides_by_zero(*args, **kwargs):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(simulation, "_simulate", divides_by_zero)
    r = CliRunner().invoke(cli.app, ["simulate", "--t-end", "20"])
    assert r.exit_code == 2, r.output
    assert (
        r.stderr.strip() == "drillnes: error: cannot compute this case: division by zero (DRILLNES_DEBUG=1 shows where)"
    )


@pytest.mark.parametrize(
    "content",
    [b'{"op_code": 99}\n', b"not json\n", b'{"op_code": 0}\n', b"\x00\xff\xfe binary"],
    ids=["unknown-op-code", "not-json", "missing-fields", "binary"],
)
def test_a_storage_that_is_no_optuna_journal_is_refused_naming_it(tmp_path, content):
    (tmp_path / "st.journal").write_bytes(content)
    r = subprocess.run(
        [sys.executable, "-m", "drillnes", "optimize", "--budget", "2", "--no-verify", "--storage", "st.journal"],
        cwd=tmp_path,
        env=ENV,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("drillnes: error: storage 'st.journal' is not an optuna journal")
    assert (tmp_path / "st.journal").read_bytes() == content  # left as it was

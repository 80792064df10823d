"""Where tasks run (drillnes.pools): results in input order whatever the executor; a task's error raised in the
caller; a worker that dies, or an interruption, stops the pool at once with no worker left."""

import multiprocessing
import os
import signal
import subprocess
import sys
import textwrap
import time
from concurrent.futures.process import BrokenProcessPool

import pytest

from drillnes.pools import RemoteTraceback, local_pool, parallel_map, run_tasks


def _square_plus(x, offset):
    return x * x + offset


def _fails(x):
    if x == 2:
        raise ValueError(f"no square for {x}")
    return x


def _dies(x):
    if x == 1:
        os.kill(os.getpid(), signal.SIGKILL)
    return x


def _sleeps(seconds):
    time.sleep(seconds)
    return os.getpid()


def _unpicklable(x):
    return lambda: x


@pytest.mark.parametrize("workers", [1, 2])
def test_parallel_map_keeps_the_input_order(workers):
    assert parallel_map(_square_plus, [3, 1, 2], 10, workers=workers) == [19, 11, 14]
    assert parallel_map(_square_plus, [], 10, workers=workers) == []  # nothing to do: no pool started


def test_every_task_runs_once_in_the_workers():
    seen = {}
    run_tasks(_sleeps, [(0.01,)] * 7, seen.__setitem__, workers=2)
    assert sorted(seen) == list(range(7))
    assert os.getpid() not in seen.values() and len(set(seen.values())) <= 2
    assert multiprocessing.active_children() == []


def test_a_task_s_error_is_raised_in_the_caller_with_the_worker_s_traceback():
    with pytest.raises(ValueError, match="no square for 2") as info:
        parallel_map(_fails, [1, 2, 3], workers=2)
    assert isinstance(info.value.__cause__, RemoteTraceback) and "_fails" in str(info.value.__cause__)
    assert multiprocessing.active_children() == []


def test_a_worker_that_dies_breaks_the_pool_and_none_is_left():
    with pytest.raises(BrokenProcessPool, match="killed by SIGKILL"):
        parallel_map(_dies, [0, 1, 2, 3], workers=2)
    assert multiprocessing.active_children() == []


def test_a_result_that_cannot_be_sent_back_is_an_error():
    with pytest.raises(RuntimeError, match="cannot be sent back"):
        parallel_map(_unpicklable, [0, 1], workers=2)
    assert multiprocessing.active_children() == []


def test_an_interruption_stops_the_running_tasks_at_once():
    def interrupted(i, pid):
        raise KeyboardInterrupt

    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt), local_pool(2) as pool:
        pool.run(_sleeps, [(0.1,), (60.0,), (60.0,)], interrupted)
    assert time.monotonic() - start < 10
    assert multiprocessing.active_children() == []


def test_an_interrupted_pool_leaves_the_interpreter_s_exit_quiet(tmp_path):
    script = textwrap.dedent("""
        import time
        from drillnes.pools import local_pool

        def interrupted(i, value):
            raise KeyboardInterrupt

        try:
            with local_pool(2) as pool:
                pool.run(time.sleep, [(0.1,), (60.0,)], interrupted)
        except KeyboardInterrupt:
            print("interrupted")
    """)
    r = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert (r.returncode, r.stdout, r.stderr) == (0, "interrupted\n", "")

"""Where independent tasks run: serially, in worker processes on the local cores, or on a Dask cluster.

:func:`run_tasks` calls a function on each of a list of argument tuples and hands every result back to the
calling process as it comes; :func:`parallel_map` is the same with the results returned in input order. Which
executor runs them: a Dask distributed cluster when a scheduler is named (``scheduler="tcp://HOST:PORT"`` or
the ``DRILLNES_SCHEDULER`` environment variable), else the calling process for one worker or one task, else a
:func:`local_pool`.

The local pool is built on multiprocessing's public parts (processes, pipes, their sentinels) rather than on
:class:`concurrent.futures.ProcessPoolExecutor`, which has no public way to stop the tasks its workers are
running: an interruption (Ctrl-C, SIGTERM) must stop them at once, not after the chunk under way, and the
executor's manager thread then trips up the interpreter's exit ("Exception ignored ... Bad file descriptor").
Here the calling thread feeds the workers itself, one task at a time each, so there is no thread to stop and
stopping is terminating the processes. The workers are forked where the platform allows it (multiprocessing's
default start method): they inherit the kernels already loaded, the progress reporter and the announcements of
numba compiles (a worker says its own, with its process id).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import pickle
import re
import signal
import socket
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar

from . import interrupts
from . import progress as _progress
from .errors import ParameterError, SetupError

if TYPE_CHECKING:
    from multiprocessing.connection import Connection
    from multiprocessing.process import BaseProcess

    from distributed import Client

_T = TypeVar("_T")

#: Seconds a terminated worker has to end before it is killed.
TERMINATE_GRACE = 3.0


def run_tasks(
    fn: Callable[..., _T],
    tasks: Sequence[tuple[Any, ...]],
    done: Callable[[int, _T], object],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
) -> None:
    """``fn(*tasks[i])`` for every i, ``done(i, result)`` called in this process as each ends (in any order).

    Dask runs them when ``scheduler`` (or ``DRILLNES_SCHEDULER``) names a scheduler; else this process runs them
    one after the other when ``workers`` (default: the number of cores) or the number of tasks is 1; else a
    :func:`local_pool` of that many workers. ``fn`` and the tasks must be picklable (``fn`` a module-level
    function). An exception of ``fn`` is raised here, stopping the rest."""
    if not tasks:
        return
    address = scheduler_address(scheduler)
    if address:
        with dask_client(address) as client:
            from distributed import as_completed

            futures = {client.submit(fn, *args, pure=False): i for i, args in enumerate(tasks)}
            for fut in as_completed(futures):  # type: ignore[no-untyped-call]  # distributed leaves it unannotated
                done(futures[fut], fut.result())
        return
    size = min(len(tasks), workers or os.cpu_count() or 1)
    if size <= 1:
        for i, args in enumerate(tasks):
            done(i, fn(*args))
        return
    with local_pool(size) as pool:
        pool.run(fn, tasks, done)


def parallel_map(
    fn: Callable[..., _T],
    items: Sequence[Any],
    *args: Any,
    workers: int | None = None,
    scheduler: str | None = None,
    task: _progress.Task | None = None,
) -> list[_T]:
    """``[fn(item, *args) for item in items]`` evaluated by :func:`run_tasks`, results in input order; ``task``
    (a :func:`drillnes.progress.task`) advances as each finishes."""
    results: list[Any] = [None] * len(items)  # every slot is filled before it returns

    def finished(i: int, value: _T) -> None:
        results[i] = value
        if task is not None:
            task.advance()

    run_tasks(fn, [(item, *args) for item in items], finished, workers=workers, scheduler=scheduler)
    return results


# -- the local pool ------------------------------------------------------------------------------------------------


class RemoteTraceback(Exception):
    """The traceback of an exception raised in a worker: the ``__cause__`` of that exception where it is raised
    again in the calling process (as :mod:`concurrent.futures` does)."""

    def __init__(self, text: str) -> None:
        super().__init__(text)
        self.text = text

    def __str__(self) -> str:
        return f'\n"""\n{self.text}"""'


@dataclass(eq=False)  # identity: a worker is a key of the pool's bookkeeping
class _Worker:
    process: BaseProcess
    conn: Connection  # the pool's end of the worker's own pipe

    def died(self) -> BrokenProcessPool:
        """The error that says this worker ended with a task unfinished, and how it ended."""
        self.process.join(timeout=1)
        code = self.process.exitcode
        if code is None:
            how = "its pipe closed"
        elif code < 0:
            how = f"killed by {signal.Signals(-code).name}" if -code in signal.valid_signals() else f"signal {-code}"
        else:
            how = f"exit code {code}"
        return BrokenProcessPool(f"a worker process ended while running a task ({how})")

    def receive(self) -> Any:
        """The result of the worker's task; the task's exception raised; BrokenProcessPool if the worker died."""
        try:
            data = self.conn.recv_bytes()
        except (EOFError, OSError):
            raise self.died() from None
        try:
            ok, value, text = pickle.loads(data)
        except Exception as exc:
            raise BrokenProcessPool(f"a worker's result could not be unpickled: {exc}") from exc
        if not ok:
            value.__cause__ = RemoteTraceback(text)
            raise value
        return value


class LocalPool:
    """Worker processes of this machine, each given one task at a time through a pipe of its own; made by
    :func:`local_pool`, which stops them."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._workers: list[_Worker] = []

    def _start(self) -> None:
        context = multiprocessing.get_context()
        # PR_SET_PDEATHSIG fires when the *thread* that forked the worker ends: only trust it from the main thread.
        setup = (os.getpid(), threading.current_thread() is threading.main_thread(), context.get_start_method())
        # An interruption cannot be taken while forking (os.fork runs callbacks, logging's among them, where it is
        # lost), so it waits for the end of the section. The signals are blocked too: a Ctrl-C reaches the whole
        # process group, and one that reached a new worker before its set-up ignores SIGINT would raise there,
        # with a traceback. The set-up unblocks them, dropping a pending SIGINT.
        with interrupts.deferred(), _signals_blocked():
            for _ in range(self.size):
                ours, theirs = context.Pipe()
                process = context.Process(target=_serve, args=(theirs, *setup), name="drillnes-worker")
                process.start()
                theirs.close()  # the worker's end is the worker's alone: its death closes the pipe
                self._workers.append(_Worker(process, ours))

    def run(self, fn: Callable[..., _T], tasks: Sequence[tuple[Any, ...]], done: Callable[[int, _T], object]) -> None:
        """``fn(*tasks[i])`` for every i in the workers, in order of i as workers come free; ``done(i, result)`` in
        this process as each ends. An exception of ``fn`` is raised here; BrokenProcessPool if a worker dies."""
        from multiprocessing.connection import wait

        if not self._workers:
            self._start()
        queue = iter(enumerate(tasks))
        busy: dict[_Worker, int] = {}

        def give(worker: _Worker) -> None:
            entry = next(queue, None)
            if entry is None:
                return
            try:
                worker.conn.send((fn, entry[1]))
            except (BrokenPipeError, ConnectionResetError):
                raise worker.died() from None
            busy[worker] = entry[0]

        for worker in self._workers:
            give(worker)
        while busy:
            # A worker's pipe turns readable with its result, or with end-of-file if it dies; its sentinel says
            # it is gone even where something else holds the pipe open.
            ready = wait([obj for w in busy for obj in (w.conn, w.process.sentinel)])
            for worker in [w for w in busy if w.conn in ready or w.process.sentinel in ready]:
                if worker.conn not in ready and not worker.conn.poll():
                    raise worker.died()
                index = busy.pop(worker)
                done(index, worker.receive())
                give(worker)

    def close(self) -> None:
        """Let the workers end (each between tasks) and wait for them."""
        for worker in self._workers:
            with contextlib.suppress(OSError):
                worker.conn.send(None)
        for worker in self._workers:
            worker.process.join()
        self._release()

    def terminate(self) -> None:
        """Stop every worker now, its task unfinished: SIGTERM (which they take by default), then SIGKILL for
        one that has not ended after :data:`TERMINATE_GRACE` s."""
        for worker in self._workers:
            if worker.process.is_alive():
                worker.process.terminate()
        for worker in self._workers:
            worker.process.join(timeout=TERMINATE_GRACE)
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join(timeout=1)
        self._release()

    def _release(self) -> None:
        for worker in self._workers:
            worker.conn.close()
            if worker.process.exitcode is not None:
                worker.process.close()
        self._workers = []


@contextlib.contextmanager
def local_pool(size: int) -> Iterator[LocalPool]:
    """A pool of ``size`` worker processes (started with its first task), whose workers die with this process
    (SIGKILL included: :func:`set_up_worker`) and are terminated at once when the enclosed code raises (an error,
    Ctrl-C); at its normal end they end between tasks."""
    pool = LocalPool(size)
    try:
        yield pool
        pool.close()
    finally:
        # Left by an exception (or an interruption of close): nothing may outlive it. A second interruption
        # waits, so that it does not cut the stopping short and leave workers running.
        with interrupts.deferred():
            pool.terminate()


@contextlib.contextmanager
def _signals_blocked() -> Iterator[None]:
    """SIGINT and SIGTERM held pending for the enclosed code (and the processes it forks)."""
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, interrupts.SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _serve(conn: Connection, main_pid: int, pdeathsig: bool, start_method: str) -> None:
    """A worker's life: set up, then run the tasks the pool sends through ``conn`` (``(fn, args)``; None: end),
    sending back for each ``(True, result, "")`` or ``(False, exception, its traceback)``."""
    set_up_worker(main_pid, pdeathsig, start_method)
    while True:
        try:
            message = conn.recv()
        except EOFError:  # the pool is gone
            return
        if message is None:
            return
        fn, args = message
        try:
            reply = (True, fn(*args), "")
        except BaseException as exc:
            reply = (False, exc, traceback.format_exc())
        try:
            conn.send(reply)  # pickled whole before any byte is written: a failure leaves the pipe clean
        except (BrokenPipeError, ConnectionResetError):
            return
        except Exception as exc:  # a result or an exception that does not pickle
            what = "result" if reply[0] else f"exception {type(reply[1]).__name__}: {reply[1]}"
            error = RuntimeError(f"the task's {what} cannot be sent back: {exc}")
            try:
                conn.send((False, error, traceback.format_exc()))
            except OSError:  # the pool is gone
                return


def set_up_worker(main_pid: int, pdeathsig: bool, start_method: str = "fork") -> None:
    """Start-up of a local worker process: it dies with the process that started it, even when that is killed
    with SIGKILL (Linux: PR_SET_PDEATHSIG; everywhere: a watchdog thread that polls the parent), and it ignores
    SIGINT (a Ctrl-C reaches the whole process group; the parent stops the pool itself). The BLAS thread counts
    and the address-space limit it inherits from the command's process (:mod:`drillnes.__main__`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a signal held pending since the fork is dropped
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # a forked worker inherits the command line's handler
    signal.pthread_sigmask(signal.SIG_UNBLOCK, interrupts.SIGNALS)
    parent = os.getppid()
    if start_method == "fork" and parent != main_pid:
        os._exit(1)  # forked by main_pid, which is gone already (else the parent is a fork server)
    if pdeathsig and sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):
            pass

    def orphaned() -> bool:
        if os.getppid() != parent:
            return True
        try:
            os.kill(main_pid, 0)
        except ProcessLookupError:
            return True
        except OSError:
            pass
        return False

    if orphaned():
        os._exit(1)

    def watch() -> None:
        while not orphaned():
            time.sleep(0.25)
        os._exit(1)

    threading.Thread(target=watch, name="drillnes-parent-watchdog", daemon=True).start()


# -- Dask ----------------------------------------------------------------------------------------------------------

# Dask scheduler addresses: [scheme://]host[:port], as distributed accepts them.
_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")
_ADDRESS = re.compile(
    r"^(?:(?P<scheme>[A-Za-z]+)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+)"
    r"(?::(?P<port>[0-9]{1,5}))?/?$"
)
#: Seconds allowed to reach a Dask scheduler before giving up.
CONNECT_TIMEOUT = 5.0
#: Seconds a Dask scheduler has to greet a new connection: it sends its handshake as soon as it accepts one.
HANDSHAKE_TIMEOUT = 3.0
#: The largest first message a Dask scheduler greets with: its handshake takes under a hundred bytes. The first
#: eight bytes are its length; those of an HTTP reply read as 3 EiB.
_LARGEST_GREETING = 1 << 20


def scheduler_address(scheduler: str | None = None) -> str | None:
    """The Dask scheduler to use: ``scheduler``, else the ``DRILLNES_SCHEDULER`` environment variable, else
    None (local processes). A malformed address raises ParameterError."""
    source = "scheduler address"
    if not scheduler:
        scheduler = os.environ.get("DRILLNES_SCHEDULER") or None
        source = "DRILLNES_SCHEDULER"
    if scheduler is None:
        return None
    text = str(scheduler).strip()
    m = _ADDRESS.match(text)
    if m is None or (m["scheme"] or "tcp").lower() not in _SCHEMES or (m["port"] and not 0 < int(m["port"]) < 65536):
        raise ParameterError(f"{source} {scheduler!r} is not a Dask scheduler address (tcp://HOST:PORT)")
    return text


def require_distributed() -> Any:
    """The ``distributed`` module, or a SetupError naming the extra to install."""
    try:
        import distributed
    except ImportError:
        raise SetupError("a Dask scheduler needs the distributed package: pip install 'drillnes[dask]'") from None
    return distributed


def check_scheduler(address: str, timeout: float = CONNECT_TIMEOUT, handshake: float = HANDSHAKE_TIMEOUT) -> None:
    """Fail fast with a SetupError when a tcp:// or tls:// scheduler accepts no connection within ``timeout``,
    or when what answers at a tcp:// address is not a Dask scheduler: one greets a connection with its handshake
    within ``handshake`` seconds (distributed's own client would wait for it without a limit, and read an HTTP
    reply as the length of a message of exabytes)."""
    m = _ADDRESS.match(address)
    scheme = (m["scheme"] or "tcp").lower() if m is not None else None
    if m is None or scheme not in ("tcp", "tls"):
        return
    host, port = m["host"].strip("[]"), int(m["port"] or 8786)
    try:
        conn = socket.create_connection((host, port), timeout=timeout)
    except OSError as exc:
        reason = exc.strerror or str(exc) or type(exc).__name__
        raise SetupError(f"cannot reach the Dask scheduler at {address}: {reason}") from None
    with conn:
        if scheme == "tcp":  # a tls:// greeting is encrypted: distributed's client reads it
            problem = _not_a_scheduler(conn, handshake)
            if problem:
                raise SetupError(f"the scheduler address {address} {problem}")


def _not_a_scheduler(conn: socket.socket, wait: float) -> str | None:
    """What is wrong with the peer of ``conn`` as a Dask scheduler (None: it greets as one), from what it sends
    within ``wait`` seconds; a peer that stays silent is asked as an HTTP server would be, to say which it is."""
    greeting = _first_bytes(conn, 8, wait)
    if greeting is None:
        try:
            conn.sendall(b"HEAD / HTTP/1.0\r\n\r\n")
        except OSError:
            return "closed the connection without answering as a Dask scheduler"
        reply = _first_bytes(conn, 5, 1.0)
        if reply and reply.startswith(b"HTTP/"):
            return "is not a Dask scheduler (it answered HTTP)"
        return f"accepted the connection but did not answer as a Dask scheduler within {wait:g} s"
    if not greeting:
        return "closed the connection without answering as a Dask scheduler"
    if greeting.startswith(b"HTTP/"):
        return "is not a Dask scheduler (it answered HTTP)"
    if len(greeting) < 8 or not 0 < int.from_bytes(greeting[:8], "little") <= _LARGEST_GREETING:
        line = greeting.split(b"\n", 1)[0].strip()[:40]
        if line and line.isascii() and line.decode("ascii").isprintable():
            return f"is not a Dask scheduler (it answered {line.decode('ascii')!r})"
        return "is not a Dask scheduler (its answer is not a Dask message)"
    return None


def _first_bytes(conn: socket.socket, n: int, wait: float) -> bytes | None:
    """What the peer sends within ``wait`` seconds, once it has sent ``n`` bytes or more (up to a line's worth):
    less if it closes the connection (b"" if at once), None if it sends nothing in that time."""
    data = b""
    deadline = time.monotonic() + wait
    while len(data) < n:
        left = deadline - time.monotonic()
        if left <= 0:
            break
        conn.settimeout(left)
        try:
            chunk = conn.recv(80)
        except TimeoutError:
            break
        except OSError:
            return data
        if not chunk:
            return data
        data += chunk
    return data or None


@contextlib.contextmanager
def dask_client(address: str) -> Iterator[Client]:
    """A distributed Client of the scheduler at ``address``; SetupError when it cannot be had."""
    distributed = require_distributed()
    check_scheduler(address)
    try:
        client = distributed.Client(address, timeout=f"{CONNECT_TIMEOUT:g}s")
    except (OSError, TimeoutError) as exc:
        raise SetupError(f"cannot connect to the Dask scheduler at {address}: {exc}") from None
    except ValueError as exc:
        raise ParameterError(f"scheduler address {address!r}: {exc}") from None
    with client:
        yield client

"""Interrupts (Ctrl-C, SIGTERM) that stop the work where they break nothing.

Python runs a signal's handler between two bytecodes of the main thread, wherever that is, and the handler of
SIGINT raises KeyboardInterrupt there. Some places cannot take the exception: callbacks that Python calls from
C and whose exceptions it only prints ("Exception ignored in ..."), so that the work goes on. numba's compiler
has such callbacks (ctypes ones, and it then fails later: "RuntimeError: no compiled object yet"), numba
disposes of its types in weakref callbacks, and ``os.fork`` runs callbacks (logging's among them) when a pool
starts its workers. A record being appended to a file (an optuna journal) is cut short.

So, two mechanisms:

- While numba holds its compiler lock in the main thread (compiling, or loading from its cache) and inside
  :func:`deferred`, SIGINT and SIGTERM are only recorded; when the section ends, the first of them goes to the
  handler it would have reached. A second one inside a section goes there at once, so that a compile, which can
  take a minute, can still be stopped.
- Under :func:`handling` (a command of the command line), an interruption is remembered once raised. One that a
  callback swallowed is not printed, and is raised again at the next safe point (:func:`check`: each kernel
  run, each progress step, the command's end); an error raised after it is reported as the interruption.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any, NoReturn

if TYPE_CHECKING:
    from types import FrameType

SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: Said (through drillnes.progress) when a signal arrives during a compile.
COMPILE_NOTICE = "interrupted: stopping when the compile under way ends (interrupt again to stop at once)"


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C."""


_depth = 0  # sections entered in the main thread and not yet left
_replaced: dict[int, Callable[[int, FrameType | None], Any] | int] = {}  # the handlers the sections stand in for
_received: list[int] = []  # signals recorded in the current section
_compiling = 0  # compiles under way in the main thread (a load from numba's cache is none)
_noticed = False  # COMPILE_NOTICE said in the current section
_pending: int | None = None  # under handling(): the signal raised, until the command ends


def _deliver(signum: int, frame: FrameType | None) -> None:
    """Hand ``signum`` to the handler that the sections replaced (the current one outside a section)."""
    handler = _replaced.get(signum, signal.getsignal(signum))
    if callable(handler):
        handler(signum, frame)
    elif handler == signal.SIG_DFL:
        signal.signal(signum, signal.SIG_DFL)
        signal.raise_signal(signum)


def _record(signum: int, frame: FrameType | None) -> None:
    if _received:
        _deliver(signum, frame)
        return
    _received.append(signum)
    _notice()


def _notice() -> None:
    """Say once that a recorded signal waits for a compile (which can take a minute) to end."""
    global _noticed
    if _received and _compiling and not _noticed:
        _noticed = True
        from . import progress

        # Best effort: an exception from here would land where the section exists to keep it out of.
        with contextlib.suppress(Exception):
            progress.message(COMPILE_NOTICE)


def _enter() -> bool:
    """Open a section (in the main thread: other threads run no handler, so they need none); whether it was.

    An interruption raised in here leaves no section open: the count goes up last, and a handler already
    replaced by an earlier attempt stays so, with the one it replaced on record."""
    global _depth
    if threading.current_thread() is not threading.main_thread():
        return False
    if _depth == 0:
        for signum in SIGNALS:
            handler = signal.getsignal(signum)
            # SIG_IGN (a pool's worker) stays so.
            if handler is not _record and handler is not None and handler != signal.SIG_IGN:
                _replaced[signum] = handler
                signal.signal(signum, _record)
    _depth += 1
    return True


def _leave() -> None:
    """Close a section; the outermost one restores the handlers and delivers what it recorded, unless an
    interruption is already on its way out."""
    global _depth, _noticed
    _depth -= 1
    if _depth:
        return
    _noticed = False
    # The signals are blocked while the handlers are put back, so that none arrives between taking the record and
    # restoring its handler (it would be recorded and lost); one that arrives now waits, and reaches the restored
    # handler when they are unblocked.
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    try:
        for signum, handler in _replaced.items():
            signal.signal(signum, handler)
        _replaced.clear()
        received = list(_received)
        _received.clear()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
    if received and not isinstance(sys.exc_info()[1], KeyboardInterrupt):
        _deliver(received[0], None)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """SIGINT and SIGTERM held back for the enclosed code, which an exception must not cut short (starting
    worker processes, appending to a journal): recorded, and delivered when it ends."""
    entered = _enter()
    try:
        yield
    finally:
        if entered:
            _leave()


def _after_fork_in_child() -> None:
    """A child forked inside a section starts outside any, with the handlers it inherited restored, and with no
    interruption pending: the parent's is the parent's (a pool's worker forked while the parent unwinds from one
    would raise it at its first safe point, with a traceback)."""
    global _depth, _compiling, _noticed, _pending
    for signum, handler in _replaced.items():
        signal.signal(signum, handler)
    _replaced.clear()
    _received.clear()
    _depth = _compiling = 0
    _noticed = False
    _pending = None


os.register_at_fork(after_in_child=_after_fork_in_child)


def defer_during_compiles() -> None:
    """From now on, hold SIGINT and SIGTERM back while numba holds its compiler lock in the main thread."""
    from numba.core import event

    class CompilerLockSections(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            _enter()

        def on_end(self, ev: event.Event) -> None:
            if threading.current_thread() is threading.main_thread():
                _leave()

    class Compiles(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            global _compiling
            if threading.current_thread() is threading.main_thread():
                _compiling += 1
                _notice()

        def on_end(self, ev: event.Event) -> None:
            global _compiling
            if threading.current_thread() is threading.main_thread():
                _compiling -= 1

    # numba leaves register unannotated
    event.register("numba:compiler_lock", CompilerLockSections())  # type: ignore[no-untyped-call]
    event.register("numba:compile", Compiles())  # type: ignore[no-untyped-call]


def keep_exit_code() -> None:
    """Let the process end with the exit code it chooses. CPython (3.11) ends it by SIGINT instead (status -2),
    whatever that code, once an ``exec`` or ``eval`` of a string was cut short by a KeyboardInterrupt, even one
    then handled (its ``_Py_UnhandledKeyboardInterrupt``); one that completes clears that."""
    exec("")


def _interruption(signum: int) -> KeyboardInterrupt:
    return Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def _interrupt(signum: int, frame: FrameType | None) -> NoReturn:
    global _pending
    _pending = signum
    raise _interruption(signum)


def check() -> None:
    """A safe point: raise the interruption that a callback swallowed, if any (none outside :func:`handling`)."""
    if _pending is not None and not isinstance(sys.exc_info()[1], KeyboardInterrupt):
        raise _interruption(_pending)


@contextlib.contextmanager
def handling() -> Iterator[None]:
    """For the enclosed command (in the main thread): SIGINT raises KeyboardInterrupt and SIGTERM
    :class:`Terminated`; one that a callback swallowed is raised again at the next :func:`check` and at the end,
    and an error raised after it is reported as it."""
    global _pending
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    # A SIGINT ignored from the start (a background job of a shell) stays ignored, as Python itself leaves it.
    previous = {
        signum: signal.signal(signum, _interrupt)
        for signum in SIGNALS
        if not (signum == signal.SIGINT and signal.getsignal(signum) == signal.SIG_IGN)
    }
    unraisable_hook = sys.unraisablehook

    def quiet(unraisable: Any) -> None:
        if not isinstance(unraisable.exc_value, KeyboardInterrupt):  # swallowed: check() raises it again
            unraisable_hook(unraisable)

    sys.unraisablehook = quiet
    try:
        yield
        check()
    except Exception as exc:
        if _pending is not None:
            raise _interruption(_pending) from exc
        raise
    finally:
        sys.unraisablehook = unraisable_hook
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        _pending = None

"""Progress of long work, reported on stderr without touching stdout (so ``--json`` stays one object).

Library code says what it is doing and how far it got; it never prints. The command line installs a reporter
for the duration of a command (:func:`reporting`); without one, every call here is a no-op.

    with progress.task("basin at 2 V", total=900) as t:
        for chunk in chunks:
            ...
            t.advance(len(chunk))

Tasks nest: a stage of ``drillnes reproduce`` is a task, and the basin chunks inside it are another.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Iterator
from contextvars import ContextVar
from typing import TYPE_CHECKING, Any, Protocol, Self, TextIO

from . import interrupts

if TYPE_CHECKING:
    from types import TracebackType

    from rich.progress import TaskID


class Reporter(Protocol):
    def start(self, key: int, description: str, total: int | None, started: float | None = None) -> None: ...
    def update(self, key: int, completed: int) -> None: ...
    def stop(self, key: int, outcome: str = "done") -> None: ...
    def message(self, text: str) -> None: ...


_current: ContextVar[Reporter | None] = ContextVar("drillnes_progress_reporter", default=None)
_next_key = [0]


class Task:
    """A unit of long work with an optional count; ``advance`` as items finish. ``started`` (time.monotonic()):
    when the work began, if before the task (a :class:`LateTask`'s)."""

    def __init__(self, description: str, total: int | None, completed: int = 0, started: float | None = None) -> None:
        self.description = description
        self.total = total
        self.completed = completed
        self.started = started
        self._reporter = _current.get()
        _next_key[0] += 1
        self._key = _next_key[0]

    def __enter__(self) -> Task:
        if self._reporter is not None:
            if self.started is None:
                self._reporter.start(self._key, self.description, self.total)
            else:
                self._reporter.start(self._key, self.description, self.total, started=self.started)
            if self.total is not None:
                self._reporter.update(self._key, self.completed)
        return self

    def advance(self, n: int = 1) -> None:
        interrupts.check()  # each step of long work is a safe point for an interruption
        self.completed += n
        if self._reporter is not None:
            self._reporter.update(self._key, self.completed)

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._reporter is not None:
            outcome = (
                "done" if exc_type is None else "interrupted" if issubclass(exc_type, KeyboardInterrupt) else "failed"
            )
            self._reporter.stop(self._key, outcome)


def task(description: str, total: int | None = None, completed: int = 0) -> Task:
    """A progress task under the current reporter (a no-op without one)."""
    return Task(description, total, completed)


#: How long a :class:`LateTask` stays silent [s of wall time].
QUIET_FOR = 2.0


class LateTask:
    """A counted task that stays silent until it has run for ``quiet_for`` s of wall time (:data:`QUIET_FOR`): a long piece of work
    says how far it got, a short one (one of many inside a larger task) says nothing. ``update`` with the count
    so far; a context manager, whose end ends the task (complete, unless it failed)."""

    def __init__(
        self, description: str, total: int, quiet_for: float | None = None, *, complete_at_end: bool = True
    ) -> None:
        self.description, self.total = description, total
        self.quiet_for = QUIET_FOR if quiet_for is None else quiet_for
        self.complete_at_end = complete_at_end
        self.started = time.monotonic()
        self.task: Task | None = None

    def update(self, completed: int) -> None:
        interrupts.check()
        if self.task is None:
            if time.monotonic() - self.started > self.quiet_for:
                self.task = Task(self.description, self.total, completed, started=self.started).__enter__()
        else:
            self.task.advance(completed - self.task.completed)

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self.task is not None:
            if exc_type is None and self.complete_at_end:
                self.task.advance(self.total - self.task.completed)
            self.task.__exit__(exc_type, exc, tb)
            self.task = None


def message(text: str) -> None:
    """A one-line note (a stage finished, how to resume) under the current reporter."""
    reporter = _current.get()
    if reporter is not None:
        reporter.message(text)


class LineReporter:
    """Plain lines on a stream (stderr by default), for logs and pipes: a task's count at most every ``interval``
    seconds, and its end. A task without a count is announced only once something happens inside it or it
    ends, and one that fails before saying anything stays silent: the error line that follows says it all."""

    def __init__(self, stream: TextIO | None = None, interval: float = 2.0) -> None:
        self.stream = stream
        self.interval = interval
        self._tasks: dict[int, dict[str, Any]] = {}

    def _write(self, text: str) -> None:
        for entry in self._tasks.values():  # announce the enclosing tasks first, outermost first
            if not entry["announced"]:
                entry["announced"] = True
                self._emit(f"{entry['description']} ...")
        self._emit(text)

    def _emit(self, text: str) -> None:
        stream = self.stream or sys.stderr
        stream.write(text + "\n")
        stream.flush()

    def start(self, key: int, description: str, total: int | None, started: float | None = None) -> None:
        self._tasks[key] = {
            "description": description,
            "total": total,
            "last": -float("inf"),
            "started": time.monotonic() if started is None else started,
            "announced": total is not None,
        }

    def update(self, key: int, completed: int) -> None:
        entry = self._tasks.get(key)
        if entry is None:
            return
        now = time.monotonic()
        total = entry["total"]
        if now - entry["last"] >= self.interval or (total is not None and completed >= total):
            entry["last"] = now
            self._write(f"{entry['description']}: {completed}/{total if total is not None else '?'}")

    def stop(self, key: int, outcome: str = "done") -> None:
        entry = self._tasks.pop(key, None)
        if entry is None or (outcome != "done" and not entry["announced"]):
            return
        elapsed = time.monotonic() - entry["started"]
        self._write(
            f"{entry['description']}: done in {elapsed:.1f} s"
            if outcome == "done"
            else f"{entry['description']}: {outcome} after {elapsed:.1f} s"
        )

    def message(self, text: str) -> None:
        self._write(text)


class RichReporter:
    """Live rich progress bars on stderr, for a terminal."""

    def __init__(self) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self._progress = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
            console=Console(stderr=True),
        )
        self._ids: dict[int, TaskID] = {}
        self._started_at: dict[int, float] = {}

    def __enter__(self) -> RichReporter:
        self._progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._progress.stop()

    def start(self, key: int, description: str, total: int | None, started: float | None = None) -> None:
        self._ids[key] = self._progress.add_task(description, total=total)
        self._started_at[key] = time.monotonic() if started is None else started

    def update(self, key: int, completed: int) -> None:
        if key in self._ids:
            self._progress.update(self._ids[key], completed=completed)

    def stop(self, key: int, outcome: str = "done") -> None:
        task_id = self._ids.pop(key, None)
        if task_id is not None:
            desc = self._progress.tasks[[t.id for t in self._progress.tasks].index(task_id)].description
            self._progress.remove_task(task_id)
            elapsed = time.monotonic() - self._started_at.pop(key)
            self._progress.console.print(
                f"{desc}: done in {elapsed:.1f} s" if outcome == "done" else f"{desc}: {outcome} after {elapsed:.1f} s"
            )

    def message(self, text: str) -> None:
        self._progress.console.print(text)


class _CompileNotices:
    """A numba event listener that announces each compile (not a load from numba's cache) of the process that
    installed it, and its duration: the first run on a machine compiles the kernels for a minute or more, which
    must not look like a hang. Nested compiles (a kernel compiling what it calls) are one. A forked worker
    inherits the listener, and says its own compiles with its process id (its parent had not loaded that kernel)."""

    def __init__(self) -> None:
        from numba.core import event

        class Listener(event.Listener):
            def on_start(inner, ev: Any) -> None:
                self.depth += 1
                if self.depth == 1:
                    self.name = getattr(ev.data.get("dispatcher"), "__name__", "kernels")
                    self.started = time.monotonic()
                    message(f"{self.who()}compiling numba kernel {self.name} (once per machine, then cached) ...")

            def on_end(inner, ev: Any) -> None:
                self.depth -= 1
                if self.depth == 0:
                    elapsed = time.monotonic() - self.started
                    # An error, or an interruption let through. (numba's Event.is_failed says the opposite of
                    # what it means: it is True when no exception is carried.)
                    details = getattr(ev, "_exc_details", None) or (None,)
                    if details[0] is not None:
                        message(f"{self.who()}stopped compiling {self.name} after {elapsed:.1f} s")
                    else:
                        message(f"{self.who()}compiled {self.name} in {elapsed:.1f} s")

        self.depth = 0
        self.pid = os.getpid()
        self.name = ""
        self.started = 0.0
        self.listener = Listener()

    def who(self) -> str:
        """Whose compile it is: nothing for the command's own process, a forked worker's process id."""
        return "" if os.getpid() == self.pid else f"worker {os.getpid()}: "

    def __enter__(self) -> None:
        from numba.core import event

        event.register("numba:compile", self.listener)  # type: ignore[no-untyped-call]  # numba is untyped

    def __exit__(self, *exc: object) -> None:
        from numba.core import event

        event.unregister("numba:compile", self.listener)  # type: ignore[no-untyped-call]  # numba is untyped


@contextlib.contextmanager
def reporting(reporter: Reporter | None = None) -> Iterator[Reporter]:
    """Install ``reporter`` (default: rich bars on a terminal, plain lines otherwise) for the enclosed work; numba
    compiles inside it are reported too."""
    if reporter is None:
        reporter = RichReporter() if sys.stderr.isatty() else LineReporter()
    token = _current.set(reporter)
    try:
        with _CompileNotices():
            if isinstance(reporter, RichReporter):
                with reporter:
                    yield reporter
            else:
                yield reporter
    finally:
        _current.reset(token)

"""The ``drillnes`` command line. It parses, validates and calls the library; it holds no physics.

Each command group is a module with a sub-app of its own (:mod:`~drillnes.cli.simulation`,
:mod:`~drillnes.cli.stability`, :mod:`~drillnes.cli.sweeps`, :mod:`~drillnes.cli.design`,
:mod:`~drillnes.cli.report`), whose commands the top-level :data:`app` takes in under their own names;
:mod:`~drillnes.cli.common` holds what they share.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, cast

import typer

from .. import interrupts
from ..version import __version__
from . import design, report, simulation, stability, sweeps
from .common import DESIGN_NES, STUDIED_NES
from .simulation import SIMULATE_JSON

if TYPE_CHECKING:
    from typer._click.exceptions import UsageError

__all__ = ["DESIGN_NES", "SIMULATE_JSON", "STUDIED_NES", "app", "main"]


class _OneLineErrors(typer.core.TyperGroup):
    """The command group, whose usage errors (an unknown option, a value that is not a number or not one of an
    option's choices: click's message) are one line on stderr with exit code 2, as drillnes' own errors are."""

    def main(
        self,
        args: Sequence[str] | None = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        windows_expand_args: bool = True,
        **extra: Any,
    ) -> Any:
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode, windows_expand_args, **extra)
        # typer vendors click: its UsageError is the base of typer.BadParameter.
        usage_error = cast("type[UsageError]", typer.BadParameter.__base__)
        try:
            rv = super().main(args, prog_name, complete_var, False, windows_expand_args, **extra)
        except usage_error as exc:
            if type(exc).__name__ == "NoArgsIsHelpError":  # no arguments: the help, as click shows it
                exc.show()
                sys.exit(exc.exit_code)
            print(f"drillnes: error: {exc.format_message()}", file=sys.stderr)
            sys.exit(2)
        except typer.Abort:
            print("Aborted!", file=sys.stderr)
            sys.exit(1)
        if rv == 130:  # typer's for a Ctrl-C while it parsed, before the command ran (drillnes' own: SystemExit)
            print("drillnes: interrupted", file=sys.stderr)
        sys.exit(rv if isinstance(rv, int) else 0)


app = typer.Typer(
    add_completion=True,  # --install-completion and --show-completion, as typer offers them
    pretty_exceptions_enable=False,
    no_args_is_help=True,
    rich_markup_mode=None,
    cls=_OneLineErrors,
    help="Non-smooth drill-string dynamics and NES stabilisation (Viguie et al. 2009).",
)
for group in (simulation, stability, sweeps, design, report):
    app.add_typer(group.app)  # no name: the group's commands join the top level as they are
#: The commands about drillnes itself.
about = typer.Typer()
app.add_typer(about)


@about.command()
def version() -> None:
    """Print the drillnes version."""
    typer.echo(__version__)


def _print_version(value: bool) -> None:
    if value:
        typer.echo(__version__)
        raise typer.Exit()


@app.callback()
def _main_options(
    show_version: bool = typer.Option(
        False, "--version", callback=_print_version, is_eager=True, help="print the drillnes version and exit"
    ),
) -> None:
    pass


def main() -> None:
    # Figures go to files only: no window, and no display needed (set before matplotlib is imported, lazily).
    os.environ.setdefault("MPLBACKEND", "Agg")
    try:
        app()
    finally:
        # The process ends here, its command over (files written, or the interruption reported): a Ctrl-C during
        # the interpreter's shutdown must not turn the exit status into a death by SIGINT (-2). Only in this
        # entry point, so that a program calling the app in-process keeps its own SIGINT handling.
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        interrupts.keep_exit_code()

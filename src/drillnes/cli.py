"""The ``drillnes`` command line. It parses, validates and calls the library; it holds no physics."""

from __future__ import annotations

import contextlib
import functools
import inspect
import json
import math
import os
import signal
import sys
import threading
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures.process import BrokenProcessPool
from contextvars import ContextVar
from dataclasses import replace
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, NoReturn, ParamSpec, TypeVar, cast, overload

import numpy as np
import typer

from . import interrupts, progress
from .checks import U_RANGE, check_voltage
from .errors import ParameterError, SetupError, ShootingError, TruncatedBranchError
from .integrate import IntegrationError, RunProgress, SolverSettings, trajectory_memory
from .integrate import simulate as _simulate
from .memory import check_memory
from .physics import WELL_PRESETS, Chain
from .physics.parts import ABSORBER_KINDS
from .physics.presets import NES_PRESETS, nes_from_spec, preset
from .version import __version__

if TYPE_CHECKING:
    from typing import TextIO

    from typer._click.exceptions import UsageError

    from .batch import BatchSettings
    from .continuation import Diagram
    from .design import SearchParameter
    from .physics import Absorber
    from .physics.well import Well

_P = ParamSpec("_P")
_R = TypeVar("_R")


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


class Method(str, Enum):
    """--method: the integration method."""

    event = "event"
    switch = "switch"


class Sampler(str, Enum):
    """--sampler: Optuna's sampler of the design search."""

    tpe = "tpe"
    nsga2 = "nsga2"


# mypy cannot read the members of a functional Enum built from a dict comprehension
AbsorberKind = Enum("AbsorberKind", {kind: kind for kind in ABSORBER_KINDS}, type=str)  # type: ignore[misc]
AbsorberKind.__doc__ = "--absorber: the absorber kind searched on the paper's rig."


class CliError(Exception):
    """A user error reported as one line with exit code 2."""


#: What a command says on an interruption about continuing (set by the command, see :func:`_on_interrupt`).
_interrupt_hint: ContextVar[str | None] = ContextVar("drillnes_interrupt_hint", default=None)


def _on_interrupt(hint: str) -> None:
    """Say ``hint`` (how to continue) if the running command is interrupted."""
    _interrupt_hint.set(hint)


def _show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: TextIO | None = None,
    line: str | None = None,
) -> None:
    typer.echo(f"drillnes: warning: {message}", err=True)


def _fail(text: str) -> NoReturn:
    typer.echo(f"drillnes: error: {text}", err=True)
    raise typer.Exit(2)


#: What a command can ask less of when it runs out of memory, by the name of its parameter: the options that
#: the memory of its work grows with.
_LESS_MEMORY = {
    "t_end": "a shorter --t-end",
    "dt": "a larger --dt",
    "grid": "a coarser --grid",
    "n": "a smaller --n",
    "basin_stability": "a smaller --basin-stability",
    "n_freq": "a smaller --n-freq",
    "element_length": "a longer --element-length (a well)",
    "hopf_grid": "a smaller --hopf-grid",
    "workers": "fewer --workers",
}


def _errors(fn: Callable[_P, _R]) -> Callable[_P, _R]:
    """Run a command inside a progress reporter (stderr) and turn user and environment errors into one line on
    stderr and exit code 2, with no traceback; an interruption (Ctrl-C, SIGTERM) says how to continue and exits
    with 130 (143). ``DRILLNES_DEBUG=1`` lets the exceptions through, with their tracebacks."""

    @functools.wraps(fn)
    def wrapper(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        token = _interrupt_hint.set(None)
        held = contextlib.ExitStack()
        held_token = _held_outputs.set((held, set()))
        debug = os.environ.get("DRILLNES_DEBUG", "") not in ("", "0")
        try:
            with warnings.catch_warnings(), progress.reporting(), interrupts.handling():
                from .batch import CheckpointWarning

                warnings.showwarning = _show_warning
                warnings.simplefilter("always", CheckpointWarning)  # work done again: always said
                return fn(*args, **kwargs)
        except KeyboardInterrupt as exc:
            hint = _interrupt_hint.get()
            typer.echo("drillnes: interrupted" + (f"; {hint}" if hint else ""), err=True)
            # Not typer.Exit: typer turns a Ctrl-C before the command into an exit code 130 of its own, which
            # _OneLineErrors says is an interruption.
            raise SystemExit(143 if isinstance(exc, interrupts.Terminated) else 130) from None
        except (ParameterError, IntegrationError, SetupError, CliError) as exc:
            if debug:
                raise
            _fail(str(exc))
        except (ShootingError, TruncatedBranchError) as exc:
            # The numerics could not answer for these inputs (no cycle to shoot, a branch cut short).
            if debug:
                raise
            _fail(str(exc))
        except BrokenProcessPool:
            if debug:
                raise
            _fail("a worker process died (killed for memory?); retry with fewer --workers or a coarser grid")
        except MemoryError:
            if debug:
                raise
            less = [ask for name, ask in _LESS_MEMORY.items() if name in inspect.signature(fn).parameters]
            _fail(f"out of memory: ask for less ({', '.join(less)})" if less else "out of memory")
        except OSError as exc:
            if debug:
                raise
            _fail((exc.strerror or str(exc) or type(exc).__name__) + (f": {exc.filename!r}" if exc.filename else ""))
        except (ValueError, ArithmeticError) as exc:
            # A numerical routine refusing these inputs (e.g. a root bracket that does not exist for them), or
            # overflowing on them (compiled code divides as Python does: by zero, it raises).
            if debug:
                raise
            _fail(f"cannot compute this case: {exc} (DRILLNES_DEBUG=1 shows where)")
        finally:
            held.close()
            _held_outputs.reset(held_token)
            _interrupt_hint.reset(token)

    return wrapper


def _model(nes: str | None, model_file: Path | None, default_nes: str | None = None) -> Chain:
    """The model of --nes / --model: the paper's rig without --model, else the model file's (a chain, a well or
    the rig). --nes (or, without --model, ``default_nes``) puts that NES on the bit in place of the model's
    absorbers; a model file keeps its own absorbers unless --nes names one."""
    if model_file is None:
        return preset("tue", nes if nes is not None else default_nes)
    from .io import load_model

    m = load_model(model_file)
    if nes is None:
        return m
    absorber = nes_from_spec(nes)
    return replace(m, absorbers=() if absorber is None else (replace(absorber, node=m.bit_node),))


def _absorber_label(m: Chain, nes: str | None, model_file: Path | None) -> str:
    """Which absorbers the model ``m`` of :func:`_model` carries: --nes as given, a model file's own, or the
    command's default, said to be one (the commands' defaults differ)."""
    what = m.names.absorber
    if not m.absorbers:
        return f"no {what}"
    if nes is not None:
        return f"{what} {nes}"
    if model_file is not None:
        return f"the {what} of {model_file}" if len(m.absorbers) == 1 else f"{len(m.absorbers)} absorbers"
    return f"{what} {next((k for k, v in NES_PRESETS.items() if (v,) == m.absorbers), 'of the preset')} (default)"


def _drive_value(m: Chain, u: float | None) -> float:
    """The drive parameter a run is made at: --u (a voltage) for a voltage drive; the model's own value (2 V on
    the paper's rig) when --u is not given."""
    if u is None:
        return m.drive_value
    if m.drive.kind != "voltage":
        raise CliError(
            f"--u sets a voltage drive; this model's drive is {m.drive.kind}: set {m.drive_path} in its model file"
        )
    return _voltage(u)


@overload
def _floats(text: str, what: str) -> list[float]: ...
@overload
def _floats(text: None, what: str) -> None: ...
@overload
def _floats(text: str | None, what: str) -> list[float] | None: ...
def _floats(text: str | None, what: str) -> list[float] | None:
    if text is None:
        return None
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise CliError(f"{what} must be comma-separated numbers, got {text!r}") from None
    if not all(math.isfinite(v) for v in vals):
        raise CliError(f"{what} must be finite, got {text!r}")
    return vals


FIGURE = {".png": "PNG", ".svg": "SVG", ".pdf": "PDF"}
NETCDF = {".nc": "netCDF"}
DATASET = {".nc": "netCDF", ".zarr": "zarr"}
JSON = {".json": "JSON"}


@overload
def _output_path(path: Path, what: str, formats: dict[str, str] | None = None) -> Path: ...
@overload
def _output_path(path: None, what: str, formats: dict[str, str] | None = None) -> None: ...
@overload
def _output_path(path: Path | None, what: str, formats: dict[str, str] | None = None) -> Path | None: ...
def _output_path(path: Path | None, what: str, formats: dict[str, str] | None = None) -> Path | None:
    """Check an output path can be written, and in a format its extension names, before any work is done.
    ``formats`` (extension -> name) defaults to figures for ``--plot`` options and netCDF otherwise."""
    if path is None:
        return None
    if formats is None:
        formats = FIGURE if what.endswith("plot") else NETCDF
    suffix = path.suffix.lower()
    if suffix not in formats:
        names = ", ".join(f"{ext} ({name})" for ext, name in formats.items())
        raise CliError(f"{what}: {str(path)!r} has an unknown extension; use {names}")
    from .io import check_target, require_zarr

    if suffix == ".zarr":
        require_zarr()
    if path.exists() and path.is_dir() and suffix != ".zarr":
        raise CliError(f"{what}: {str(path)!r} is a directory")
    if path.exists() and not path.is_dir() and suffix == ".zarr":
        raise CliError(f"{what}: {str(path)!r} is a file, not a zarr store")
    check_target(path, what)
    _hold(path, what)
    return path


#: The outputs the running command holds (:func:`drillnes.io.hold_target`) until it ends.
_held_outputs: ContextVar[tuple[contextlib.ExitStack, set[Path]] | None] = ContextVar(
    "drillnes_held_outputs", default=None
)


def _hold(path: Path, what: str) -> None:
    """Hold an output of the running command until it ends, so that a second drillnes given the same target is
    refused at once (and the directory is known to be writable before any work)."""
    from .io import hold_target

    held = _held_outputs.get()
    if held is None:
        return
    stack, paths = held
    key = path.resolve()
    if key in paths:
        raise CliError(f"{what}: {str(path)!r} is named for two outputs")
    stack.enter_context(hold_target(path, what))
    paths.add(key)


def _voltage(u: float, what: str = "--u") -> float:
    """A voltage option, within the range every command accepts (:data:`drillnes.checks.U_RANGE`)."""
    return check_voltage(u, what)


def _execution(workers: int | None, scheduler: str | None) -> dict[str, Any]:
    """Check --workers and the Dask scheduler (--scheduler or DRILLNES_SCHEDULER: well formed, the distributed
    package installed, the scheduler reachable) before any work; the execution keywords of the library."""
    from .pools import check_scheduler, require_distributed, scheduler_address

    if workers is not None and workers < 1:
        raise CliError(f"--workers must be >= 1, got {workers}")
    address = scheduler_address(scheduler)
    if address:
        require_distributed()
        check_scheduler(address)
    return {"workers": workers, "scheduler": address}


def _check_memory(need: float, t_end: float, advice: str) -> None:
    """Refuse a request whose memory estimate exceeds what is available, before allocating anything."""
    check_memory(need, f"--t-end {t_end:g} s", advice)


def _check_simulation_memory(
    model: Chain, t_end: float, dt: float, runs: int = 1, extra_per_sample: float = 0.0
) -> None:
    samples = math.floor(t_end / dt) + 1
    chain = model
    nc, na = len(chain.contact_nodes), len(chain.absorbers)
    need = runs * (
        trajectory_memory(model.n_states, t_end, samples, True, 3 + nc + na, nc) + samples * extra_per_sample
    )
    _check_memory(need, t_end, "shorten --t-end or raise --dt")


def _check_batch_memory(
    model: Chain, settings: BatchSettings, workers: int | None, n_trajectories: int, count: str, fewer: str
) -> None:
    """Batches keep only the tail window of each trajectory, but events still grow with t_end. The advice names
    the larger part of the estimate: the runs under way (one per worker) grow with --t-end, the summaries kept
    with the number of runs, which the option ``count`` (with its value) sets; ``fewer`` says how to ask for less."""
    samples = settings.tail / settings.sample_dt + 1
    parallel = max(1, min(n_trajectories, workers or os.cpu_count() or 1))
    running = parallel * trajectory_memory(model.n_states, settings.t_end, samples, quadratures=False)
    kept = n_trajectories * 8 * (6 + 2 * model.n_states)
    if kept > running:
        check_memory(running + kept, count, fewer)
    else:
        _check_memory(
            running + kept, settings.t_end, "shorten --t-end" + (" or use fewer --workers" if parallel > 1 else "")
        )


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, (np.floating, float)):
        v = float(v)
        return v if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def _print_json(obj: Any) -> None:
    typer.echo(json.dumps(_jsonable(obj)))


NES_HELP = f"NES: none, {', '.join(NES_PRESETS)}, or K,J,C (k_nl [N m/rad^3], J_add [kg m^2], c_a [N m s/rad])"
#: Without --nes, the commands that study an NES (compare, criteria, wavelet) take the paper's set 1 (Table 7),
#: those that assess a finished design (robustness, tmd) its best, set 3 (Table 8); the others the bare string.
STUDIED_NES = "set1"
DESIGN_NES = "set3"
U_HELP = f"in [{U_RANGE[0]:g}, {U_RANGE[1]:g}] V, the range of every command (see drillnes.checks.U_RANGE)"
MODEL_HELP = "model TOML file (the paper's rig, a chain or a [well]), or a preset well: " + ", ".join(WELL_PRESETS)
# Options shared by several commands.
DriveOption = Annotated[
    float | None,
    typer.Option("--u", help=f"input voltage u_c [V], {U_HELP}", show_default="2 V; a chain file: its own drive"),
]
NesOption = Annotated[
    str | None, typer.Option("--nes", help=NES_HELP, show_default="none; a rig model file: its own NES")
]
StudiedNesOption = Annotated[
    str | None,
    typer.Option(
        "--nes",
        help=f"{NES_HELP}; this command studies an NES, so without --nes it takes the paper's {STUDIED_NES}",
        show_default=f"{STUDIED_NES}; a rig model file: its own NES",
    ),
]
DesignNesOption = Annotated[
    str | None,
    typer.Option(
        "--nes",
        help=f"{NES_HELP}; this command assesses a design, so without --nes it takes the paper's best, {DESIGN_NES}",
        show_default=f"{DESIGN_NES}; a rig model file: its own NES",
    ),
]
ModelOption = Annotated[Path | None, typer.Option("--model", help=MODEL_HELP, show_default="the paper's rig")]
JsonOption = Annotated[bool, typer.Option("--json", help="print one JSON object")]
WellTEndOption = Annotated[float, typer.Option("--t-end", help="a well: length of each run from rest [s]")]
ElementLengthOption = Annotated[
    float | None,
    typer.Option(
        "--element-length",
        help="a well: lump it on elements of at most this length [m]",
        show_default="the well file's element_length",
    ),
]


#: ``simulate --json``, every key (an object's keys joined to its own by dots): for which models it appears ("rig":
#: the paper's rig, "chain": a chain or a well file, "all"), its unit and what it holds. The README and the guide's
#: command-line page list the same keys; ``<parameter>`` stands for the name of a chain's drive parameter.
SIMULATE_JSON: dict[str, tuple[str, str, str]] = {
    "drive": ("all", "", "the kind of drive (voltage, pi, ...)"),
    "drive_parameter": ("all", "", "the drive parameter's path (drive.u, drive.omega_ref, ...)"),
    "drive_unit": ("all", "", "its unit (V, rad/s, N m)"),
    "<parameter>": ("all", "the drive's", "its value, named as the model names it (the rig's u_c; u, omega_ref)"),
    "n_nodes": ("all", "", "number of nodes"),
    "bit_node": ("all", "", "the bit's node (the last)"),
    "absorbers": ("all", "", "number of absorbers"),
    "absorber_parameters": ("all", "", "their parameters, named as the model names them (null without one)"),
    "absorber_parameters.k_nl": ("rig", "N m/rad^3", "the NES's cubic stiffness"),
    "absorber_parameters.J_add": ("rig", "kg m^2", "its inertia"),
    "absorber_parameters.c_a": ("rig", "N m s/rad", "its damping"),
    "absorber_parameters.k_lin": ("rig", "N m/rad", "its linear stiffness (0 for an NES)"),
    "method": ("all", "", "integration method: event or switch"),
    "steady": ("all", "", "the bit's steady state over the tail (drillnes.steady.classify)"),
    "steady.kind": ("all", "", "equilibrium, periodic, unsettled or complex"),
    "steady.bit_min": ("all", "rad/s", "the bit's lowest speed over the tail"),
    "steady.bit_max": ("all", "rad/s", "the bit's highest speed over the tail"),
    "steady.period": ("all", "s", "the period of a periodic steady state (else null): the output's only period"),
    "steady.stick_fraction": ("all", "", "share of the period (else of the tail) the bit is stuck, from its events"),
    "steady.multiplicity": ("all", "", "crossings of the Poincare section per period (null unless periodic)"),
    "steady.tail_start": ("all", "s", "start of the tail"),
    "steady.settings": ("all", "", "the classifier's settings"),
    "steady.settings.tail": ("all", "s", "length of the tail"),
    "steady.settings.eq_tol": ("all", "rad, rad/s", "largest spread of the states of an equilibrium over the tail"),
    "steady.settings.nes_creep_tol": (
        "all",
        "rad/s",
        "largest speed of the NES relative to the bit in an equilibrium (its slow creep)",
    ),
    "steady.settings.period_tol": ("all", "", "largest relative return distance of a period"),
    "string": ("all", "", "the whole string over the run (drillnes.steady.string_summary)"),
    "string.drive_torque": ("all", "", "the torque of the drive"),
    "string.drive_torque.max": ("all", "N m", "largest over the run"),
    "string.drive_torque.min": ("all", "N m", "smallest over the run"),
    "string.drive_torque.mean_tail": ("all", "N m", "mean over the tail"),
    "string.drive_torque.swing_tail": ("all", "N m", "largest minus smallest over the tail"),
    "string.speeds": ("all", "", "speeds over the tail"),
    "string.speeds.top": ("all", "", "of the top node (the upper disc)"),
    "string.speeds.top.max": ("all", "rad/s", "highest"),
    "string.speeds.top.min": ("all", "rad/s", "lowest"),
    "string.speeds.bit": ("all", "", "of the bit (the lower disc)"),
    "string.speeds.bit.max": ("all", "rad/s", "highest"),
    "string.speeds.bit.min": ("all", "rad/s", "lowest"),
    "string.stick_fraction_per_node": (
        "all",
        "",
        "share of the tail each node's contact is stuck, sampled every --dt (null: a node without a contact)",
    ),
    "string.break_aways": ("all", "", "times the bit breaks loose over the tail"),
    "final_state": ("all", "rad, rad/s", "the state at --t-end, in the order of state_layout"),
    "state_layout": ("all", "", "names of the states"),
    "stats": ("all", "", "the solver's counters"),
    "stats.steps": ("all", "", "accepted steps"),
    "stats.rejected": ("all", "", "rejected steps"),
    "stats.rhs_evals": ("all", "", "evaluations of the right-hand side"),
    "stats.events": ("all", "", "located stick and slip events"),
    "stats.tangential_events": ("all", "", "events where the switching surface was reached tangentially"),
    "stats.in_step_events": ("all", "", "events found inside a step, from an extremum of the switching function"),
    "stats.surface_exits": ("all", "", "exits of a mode entered on its own switching surface"),
    "stats.wall_s": ("all", "s", "wall time of the integration"),
    "solver": ("all", "", "the solver's settings (drillnes.integrate.SolverSettings)"),
    "solver.method": ("all", "", "event or switch"),
    "solver.rtol": ("all", "", "relative tolerance"),
    "solver.atol": ("all", "", "absolute tolerance"),
    "solver.eta": ("all", "rad/s", "half-width of the switch model's stick band"),
    "solver.push": ("all", "1/s", "rate at which the switch model drives a speed to zero in its band"),
    "solver.h_max": ("all", "s", "largest step (null: none)"),
    "solver.max_steps": ("all", "", "most steps allowed"),
}


def _model_head(m: Chain, value: float) -> dict[str, Any]:
    """What every command's JSON says of its model: the drive, its parameter's path, unit and value (named as
    the model names it), the nodes, the bit's node and the absorbers."""
    return {
        "drive": m.drive.kind,
        "drive_parameter": m.drive_path,
        "drive_unit": m.drive_unit,
        m.drive_label: value,
        "n_nodes": m.n_nodes,
        "bit_node": m.bit_node,
        "absorbers": len(m.absorbers),
        "absorber_parameters": m.absorber_parameters() or None,
    }


def _model_title(m: Chain) -> str:
    """A model in a few words: its preset's title, or its nodes and drive."""
    return m.names.title or f"{m.n_nodes}-node chain, {m.drive.kind} drive"


@app.command()
@_errors
def simulate(
    u: DriveOption = None,
    nes: NesOption = None,
    model: ModelOption = None,
    x0: str | None = typer.Option(None, "--x0", help="initial state, comma-separated", show_default="rest"),
    t_end: float = typer.Option(400.0, "--t-end", help="end time [s]"),
    method: Method = typer.Option(Method.event, "--method", help="event (exact stick/slip) or switch (Leine)"),
    rtol: float = typer.Option(
        1e-9, "--rtol", help="relative tolerance of the error control per step, in (0, 0.1] (SolverSettings)"
    ),
    atol: float = typer.Option(
        1e-11, "--atol", help="absolute tolerance per step, in (0, 1e-3] (in the states' units: rad, rad/s)"
    ),
    eta: float = typer.Option(1e-5, "--eta", help="switch model band half-width [rad/s], in (0, 0.1]"),
    dt: float = typer.Option(0.01, "--dt", help="sampling interval of the saved trajectory [s]"),
    out: Path | None = typer.Option(None, "--out", help="write the run as netCDF", show_default="none"),
    plot: Path | None = typer.Option(
        None,
        "--plot",
        help="write a time-series figure (PNG/SVG/PDF); a well: torque, speeds, profiles along the depth",
        show_default="none",
    ),
    profiles_at: str | None = typer.Option(
        None,
        "--profiles-at",
        help="a well: instants of the depth profiles [s], comma-separated",
        show_default="four spread over the run",
    ),
    as_json: JsonOption = False,
) -> None:
    """Simulate from x0 at constant voltage (or a chain's drive) and classify the bit's steady state."""
    from .steady import classify, string_summary

    m = _model(nes, model)
    u = _drive_value(m, u)
    if not (math.isfinite(t_end) and t_end > 0):
        raise CliError(f"--t-end must be > 0, got {t_end}")
    if not (math.isfinite(dt) and dt > 0):
        raise CliError(f"--dt must be > 0, got {dt}")
    if dt > t_end / 2:  # fewer than three samples: the saved run would not even hold its end
        raise CliError(f"--dt must be at most half of --t-end ({t_end:g} s) so the run is sampled, got {dt:g}")
    x = _floats(x0, "--x0")
    instants = _floats(profiles_at, "--profiles-at")
    if instants is not None:
        if m.node_md is None:
            raise CliError("--profiles-at draws a well's depth profiles; this model is not a [well]")
        if plot is None:
            raise CliError("--profiles-at sets instants of the figure: give --plot too")
        late = [v for v in instants if not 0.0 <= v <= t_end]
        if late:
            raise CliError(f"--profiles-at: {', '.join(f'{v:g}' for v in late)} s outside the run [0, {t_end:g}] s")
    settings = SolverSettings(method=method.value, rtol=rtol, atol=atol, eta=eta)
    out = _output_path(out, "--out")
    plot = _output_path(plot, "--plot")
    _check_simulation_memory(m, t_end, dt)
    with RunProgress(f"simulating {t_end:g} s", 0.0, t_end) as run_progress:
        traj = _simulate(m, u, t_end, x, settings=settings, dt=dt, early_stop=run_progress)
    steady = classify(traj)
    if out is not None:
        from .io import history_line, trajectory_dataset, write_netcdf

        write_netcdf(trajectory_dataset(traj, steady), out, history_line())
    summary = string_summary(traj, steady.tail_start)
    if plot is not None:
        from . import plots

        if m.node_md is not None:
            plots.save(plots.well_figure(traj, summary, instants), plot)
        else:
            plots.save(plots.time_series([traj], [_absorber_label(m, nes, model)]), plot)
    head = _model_head(m, traj.drive_value)
    title = f"{_model_title(m)}, {m.drive_label} = {traj.drive_value:g} {m.drive_unit}"
    bit = m.state_names[m.bit_speed_index]
    result = {
        **head,
        "method": method.value,
        "steady": steady.to_dict(),
        "string": summary,
        "final_state": traj.final_state,
        "state_layout": list(m.state_names),
        "stats": traj.stats,
        "solver": settings.attrs(),
    }
    if as_json:
        _print_json(result)
    else:
        s = steady
        typer.echo(title)
        typer.echo(f"steady state: {s.kind}" + (f", period {s.period:.9g} s" if s.period else ""))
        typer.echo(
            f"{bit} (the bit) over the tail: [{s.bit_min:.9g}, {s.bit_max:.9g}] rad/s, "
            f"stuck {100 * s.stick_fraction:.2f} % of the time"
        )
        typer.echo(f"final state ({', '.join(m.state_names)}): {np.array2string(traj.final_state, precision=8)}")
        st = traj.stats
        typer.echo(
            f"{st['steps']} steps, {st['rhs_evals']} rhs evaluations, {st['events']} events, "
            f"{st['wall_s'] * 1e3:.1f} ms"
        )


@app.command()
@_errors
def compare(
    u: DriveOption = None,
    nes: StudiedNesOption = None,
    model: Path | None = typer.Option(
        None,
        "--model",
        help="model TOML file: the paper's rig (run without and with its NES) or a chain (run without and with "
        "its absorbers)",
        show_default="the paper's rig",
    ),
    t_end: float = typer.Option(400.0, "--t-end", help="end time [s]"),
    plot: Path = typer.Option(Path("fig11.png"), "--plot", help="figure to write"),
    as_json: JsonOption = False,
) -> None:
    """Compare the same run from rest without and with the NES (a chain: without and with its absorbers), side
    by side (Figs 9 and 11)."""
    from . import plots
    from .steady import classify
    from .study import without_absorbers

    m = _model(nes, model, default_nes=STUDIED_NES)
    if not m.absorbers:
        raise CliError(
            f"a comparison needs an {m.names.absorber}: name one with --nes, or give a model file with absorbers"
        )
    label = _absorber_label(m, nes, model)
    base = without_absorbers(m)
    u = _drive_value(m, u)
    if not (math.isfinite(t_end) and t_end > 0):
        raise CliError(f"--t-end must be > 0, got {t_end}")
    plot = _output_path(plot, "--plot")
    _check_simulation_memory(m, t_end, 0.01, runs=2)
    runs = []
    for mm, which in ((base, "without"), (m, "with")):
        with RunProgress(f"simulating {t_end:g} s {which} absorbers", 0.0, t_end) as run_progress:
            runs.append(_simulate(mm, u, t_end, early_stop=run_progress))
    steadies = [classify(r) for r in runs]
    plots.save(plots.time_series(runs, [f"no {m.names.absorber}", label]), plot)
    result = {
        **_model_head(m, runs[0].drive_value),
        "without_absorbers": steadies[0].to_dict(),
        "with_absorbers": steadies[1].to_dict(),
        "plot": str(plot),
    }
    if as_json:
        _print_json(result)
    else:
        bit = m.state_names[m.bit_speed_index]
        for lab, s in zip((f"no {m.names.absorber}", label), steadies):
            typer.echo(
                f"{lab:>14}: {s.kind}"
                + (f", period {s.period:.6g} s, {bit} in [{s.bit_min:.4g}, {s.bit_max:.4g}] rad/s" if s.period else "")
            )
        typer.echo(f"figure written to {plot}")


#: The points of ``equilibria``'s curve by default, unless its eigenvalue problems would take longer than
#: CURVE_SECONDS [s] (a long chain's): then it gives none unless --n asks for it.
CURVE_POINTS, CURVE_SECONDS = 421, 30.0


@app.command()
@_errors
def equilibria(
    nes: NesOption = None,
    model: ModelOption = None,
    u_min: float | None = typer.Option(
        None, "--u-min", help=f"start of the drive parameter's span (a voltage: {U_HELP})", show_default="0"
    ),
    u_max: float | None = typer.Option(
        None,
        "--u-max",
        help=f"end of the drive parameter's span (a voltage: {U_HELP})",
        show_default="4.2 V on the paper's rig; else max(10, twice the model's own drive value)",
    ),
    n: int | None = typer.Option(
        None,
        "--n",
        help="number of sampled drive values of the curve (0: no curve)",
        show_default=f"{CURVE_POINTS}, or no curve where that would take over {CURVE_SECONDS:g} s (a long chain)",
    ),
    hopf_grid: int = typer.Option(
        4000,
        "--hopf-grid",
        help="speeds along the slipping branch at which the Hopf scan solves the eigenvalue problem (0: no scan)",
    ),
    plot: Path | None = typer.Option(None, "--plot", help="write the equilibrium branch figure", show_default="none"),
    as_json: JsonOption = False,
) -> None:
    """Equilibria of the algebraic inclusion over the drive parameter's span [u_min, u_max], their stability and
    the Hopf points; and the equilibrium at the model's own drive value (an all-slip one, or the stuck set)."""
    from . import equilibria as eq

    m = _model(nes, model)
    _check_hopf_scan(m, hopf_grid)
    value = m.drive_value
    lo, hi = m.published_span("diagram") or (0.0, max(10.0, 2 * value))
    u_min, u_max = (lo if u_min is None else u_min), (hi if u_max is None else u_max)
    if m.drive.kind == "voltage":
        u_min, u_max = _voltage(u_min, "--u-min"), _voltage(u_max, "--u-max")
    if n is not None and (n < 0 or n == 1):
        raise CliError(f"--n must be 0 (no curve) or >= 2, got {n}")
    if n is None:  # the curve by default where it is cheap: an eigenvalue problem per sampled value
        n = CURVE_POINTS if eq.scan_seconds(m, CURVE_POINTS) <= CURVE_SECONDS else 0
    if not 0 <= u_min < u_max:
        raise CliError(f"need 0 <= u_min < u_max, got --u-min {u_min:g} --u-max {u_max:g}")
    plot = _output_path(plot, "--plot")
    curve: dict[str, Any] | None = None
    if n:
        with contextlib.suppress(ParameterError):  # part of the span has no equilibrium (a speed loop at 0)
            curve = eq.equilibrium_curve(m, u_min, u_max, n)
    try:
        e = eq.equilibrium(m, value)
    except ParameterError:
        e = None  # neither turning nor at rest: a PI loop whose set point has no all-slip equilibrium
    scanned: list[dict[str, Any]] | None = None  # the Hopf points, when scanned for
    if hopf_grid:
        reach = max(u_max, 10.0, 2 * value)
        scanned = [h for h in eq.hopf_points(m, reach, hopf_grid) if u_min <= h["u"] <= u_max]
    hopf = scanned or []
    u_e = eq.stuck_voltage(m)
    cubic = [m.state_names[2 * m.n_nodes - 1 + 2 * j] for j, a in enumerate(m.absorbers) if a.k_lin == 0]
    neutral = (
        f"the {m.names.absorber} cubic spring{'s have' if len(cubic) > 1 else ' has'} no linear stiffness: "
        f"{'one eigenvalue each is' if len(cubic) > 1 else 'one eigenvalue is'} exactly 0 ({', '.join(cubic)}); "
        "stability is decided by the others"
        if cubic
        else None
    )
    if plot is not None:
        if curve is None:
            raise CliError(f"no equilibrium over part of [{u_min:g}, {u_max:g}] {m.drive_unit}: no branch to draw")
        from . import plots

        plots.save(plots.equilibrium_branch(curve, hopf, u_e), plot)
    here = (
        None
        if e is None or e.stuck
        else {
            "speed": e.omega,
            "state": e.state,
            "stable": e.stable,
            "max_real": e.max_real,
            "neutral_eigenvalues": e.neutral,
        }
    )
    rest = None if e is None or not e.stuck else {"twist_ranges": e.twist_ranges, "state": e.state}
    if as_json:
        _print_json(
            {
                **_model_head(m, value),
                "parameter": m.drive.parameter,
                "state_layout": list(m.state_names),
                "all_slip_equilibrium": here,
                "stuck_set": rest,
                "u_E": u_e,
                "hopf": None if scanned is None else [h["u"] for h in scanned],
                "hopf_points": scanned,
                "neutral_eigenvalue": neutral,
                "curve": None
                if curve is None
                else {k: curve[k] for k in ("u", "wl", "alpha", "alpha_min", "alpha_max", "stable", "max_real")},
            }
        )
        return
    unit, name = m.drive_unit, m.drive_label
    typer.echo(f"{name} below {u_e:.10g} {unit}: the string can rest stuck (the stuck equilibrium set)")
    if e is None:
        typer.echo(f"no equilibrium at {name} = {value:g} {unit}")
    elif e.stuck:
        assert e.twist_ranges is not None  # a stuck set has them
        spans = ", ".join(f"{m.state_names[i]} in [{a:.6g}, {b:.6g}]" for i, (a, b) in enumerate(e.twist_ranges))
        typer.echo(f"at {name} = {value:g} {unit} the string rests stuck: {spans} rad")
    else:
        typer.echo(
            f"at {name} = {value:g} {unit}: all-slip equilibrium, every node at {e.omega:.8g} rad/s, "
            f"{'stable' if e.stable else 'unstable'} (max Re = {e.max_real:.3g} 1/s)"
        )
    for h in hopf:
        typer.echo(
            f"Hopf point at {name} = {h['u']:.10g} {unit} (speed {h['omega']:.8g} rad/s, "
            f"{h['frequency_hz']:.6g} Hz), equilibrium {h['direction']}"
        )
    if scanned is None:
        typer.echo(NO_HOPF_SCAN)
    if neutral:
        typer.echo(f"note: {neutral}")


#: The longest Hopf scan that ``equilibria`` starts [s]; a longer one is refused, naming a coarser --hopf-grid.
HOPF_SCAN_SECONDS = 600.0
NO_HOPF_SCAN = "Hopf points: not scanned (--hopf-grid 0)"


def _check_hopf_scan(model: Chain, hopf_grid: int) -> None:
    """Refuse, before any work, a --hopf-grid out of range or a scan that would take longer than
    :data:`HOPF_SCAN_SECONDS` here (its eigenvalue problems grow with the cube of the model's states)."""
    from .equilibria import scan_seconds

    if hopf_grid < 0 or hopf_grid == 1:
        raise CliError(f"--hopf-grid must be 0 (no scan) or >= 2, got {hopf_grid}")
    if not hopf_grid:
        return
    seconds = scan_seconds(model, hopf_grid)
    if seconds <= HOPF_SCAN_SECONDS:
        return
    fits = int(hopf_grid * HOPF_SCAN_SECONDS / seconds)
    fits -= fits % 10 ** max(0, len(str(fits)) - 2)  # two significant digits, rounded down
    took = f"{seconds / 3600:.1f} h" if seconds >= 3600 else f"{seconds / 60:.0f} min"
    raise CliError(
        f"the Hopf scan would solve {hopf_grid} eigenvalue problems of {model.n_states} states, about {took} here; "
        + (
            f"scan fewer speeds with --hopf-grid {fits}, or none with --hopf-grid 0"
            if fits >= 2
            else "skip it with --hopf-grid 0"
        )
    )


@app.command()
@_errors
def periodic(
    u: DriveOption = None,
    nes: NesOption = None,
    model: ModelOption = None,
    x0: str | None = typer.Option(
        None, "--x0", help="guess of a state on the orbit", show_default="seeded by a simulation from rest"
    ),
    period: float | None = typer.Option(
        None, "--period", help="guess of the period [s] (with --x0)", show_default="seeded with --x0"
    ),
    as_json: JsonOption = False,
) -> None:
    """Find a periodic orbit by shooting; Floquet multipliers from the saltation-based monodromy."""
    from .periodic import find_periodic_orbit, shoot  # ShootingError: drillnes.errors', imported above

    m = _model(nes, model)
    u = _drive_value(m, u)
    guess = _floats(x0, "--x0")
    if (guess is None) != (period is None):
        raise CliError("give both --x0 and --period as a guess, or neither")
    try:
        orbit = find_periodic_orbit(m, u) if guess is None else shoot(m, u, guess, cast(float, period))
    except ShootingError as exc:
        raise CliError(str(exc)) from None
    mult = [float(z.real) if abs(z.imag) < 1e-14 else [float(z.real), float(z.imag)] for z in orbit.multipliers]
    result = {
        **_model_head(m, orbit.u_c),
        "period": orbit.period,
        "x0": orbit.x0,
        "state_layout": list(m.state_names),
        "multipliers": mult,
        "stable": orbit.stable,
        "newton_iterations": orbit.newton_iterations,
        "residual": orbit.residual,
        "wl_min": orbit.wl_min,
        "wl_max": orbit.wl_max,
        "stick_fraction": orbit.stick_fraction,
        "section_level": orbit.level,
    }
    if as_json:
        _print_json(result)
    else:
        at = f"{m.drive_label} = {orbit.u_c:g} {m.drive_unit}"
        typer.echo(
            f"periodic orbit at {at}: period {orbit.period:.10g} s, bit speed in "
            f"[{orbit.wl_min:.8g}, {orbit.wl_max:.8g}] rad/s, stuck {100 * orbit.stick_fraction:.2f} %"
        )
        typer.echo(
            f"Floquet multipliers: {np.array2string(orbit.multipliers, precision=6)} -> "
            f"{'stable' if orbit.stable else 'unstable'}"
        )
        typer.echo(f"{orbit.newton_iterations} Newton iterations, residual {orbit.residual:.2e}")


def _diagram_json(diagram: Diagram) -> dict[str, Any]:
    param = diagram.problem.param
    points = []
    for p in diagram.points:
        q = {k: v for k, v in p.items() if k not in ("from", "to")}
        q["type"] = p["type"]
        q[param] = p[param]
        if "from" in p:
            q["stick_sequence_from"], q["stick_sequence_to"] = list(p["from"]), list(p["to"])
        points.append(q)
    e = diagram.equilibria
    branches = [
        {
            "kind": "equilibrium",
            "param": param,
            **{k: v for k, v in e.arrays().items()},
            "end_reason": e.end_reason,
            "end_detail": e.end_detail,
            "truncated": e.truncated,
        }
    ]
    for b in diagram.periodic:
        a = b.arrays()
        branches.append(
            {
                "kind": "periodic",
                "param": param,
                "values": a["param"],
                "stable": a["stable"],
                "wl_max": a["wl_max"],
                "wl_min": a["wl_min"],
                "period": a["period"],
                "stick_onsets_lower": a["stick_lower"],
                "max_multiplier": a["max_multiplier"],
                "end_reason": b.end_reason,
                "end_detail": b.end_detail,
                "truncated": b.truncated,
            }
        )
    branches[0]["values"] = branches[0].pop("param")
    # A truncated diagram is reported by the flags, so no warning here.
    return {
        "param": param,
        "range": list(diagram.lam_range),
        "points": points,
        "branches": branches,
        "stable_cycle_intervals": diagram.stable_cycle_intervals(on_truncation="ignore"),
        "truncated": diagram.truncated,
        "truncated_branches": diagram.truncated_branches(),
        "settings": {"max_points": diagram.settings.max_points, "ds_max": diagram.settings.ds_max},
        "wall_s": diagram.wall_s,
    }


@app.command()
@_errors
def bifurcation(
    nes: NesOption = None,
    model: ModelOption = None,
    param: str = typer.Option(
        "u",
        "--param",
        help="continuation parameter: u, a model parameter (k_nl, J_add, "
        "c_a, T_sl, ...) or its path (drive.u, absorber[0].k_nl, "
        "node[1].friction.T_s, spring[0].k, ...)",
    ),
    lam_range: str | None = typer.Option(
        None,
        "--range",
        help="A,B: parameter range",
        show_default="the drive parameter's span: 0,4.2 V on the paper's rig; a chain: its [drive] range",
    ),
    u: float | None = typer.Option(
        None,
        "--u",
        help="fixed input voltage [V] when --param is not the drive parameter",
        show_default="2 V on the paper's rig; a chain: its own drive value",
    ),
    seeds: str | None = typer.Option(
        None,
        "--seeds",
        help="parameter values where a simulation from rest seeds periodic branches",
        show_default="those of 1.0,1.6,2.0 in the range, for u; a chain: its study's",
    ),
    plot: Path | None = typer.Option(None, "--plot", help="write the diagram (Fig. 8 style)", show_default="none"),
    out: Path | None = typer.Option(None, "--out", help="write the branches as netCDF", show_default="none"),
    max_points: str | None = typer.Option(
        None,
        "--max-points",
        metavar="N",
        help="largest number of points per branch; a branch stopped there ends with reason max_points",
        show_default="2000",
    ),
    ds_max: str | None = typer.Option(
        None, "--ds-max", metavar="DS", help="largest continuation step, scaled arclength", show_default="0.5"
    ),
    as_json: JsonOption = False,
) -> None:
    """Bifurcation diagram by pseudo-arclength continuation: equilibria, periodic branches, special points."""
    from . import progress
    from .continuation import ContinuationSettings, Problem, bifurcation_diagram

    cont: dict[str, Any] = {}
    if max_points is not None:
        try:
            cont["max_points"] = int(max_points)
        except ValueError:
            raise CliError(f"--max-points must be a positive integer, got {max_points!r}") from None
        if cont["max_points"] < 1:
            raise CliError(f"--max-points must be a positive integer, got {max_points!r}")
    if ds_max is not None:
        try:
            cont["ds_max"] = float(ds_max)
        except ValueError:
            raise CliError(f"--ds-max must be a positive number, got {ds_max!r}") from None
        if not (math.isfinite(cont["ds_max"]) and cont["ds_max"] > 0):
            raise CliError(f"--ds-max must be a positive number, got {ds_max!r}")
        cont["ds"] = min(ContinuationSettings.ds, cont["ds_max"])
    settings = ContinuationSettings(**cont)
    m = _model(nes, model)
    prob = Problem(m, param, _drive_value(m, u))
    param = prob.param
    span = (m.published_span("diagram") or m.drive.range) if prob.is_drive else None
    if lam_range is None:
        if span is None:
            raise CliError(
                "--range is required when --param is not the drive parameter or the model names no span of it "
                "([drive] range)"
            )
        rng = (float(span[0]), float(span[1]))
    else:
        vals = _floats(lam_range, "--range")
        if len(vals) != 2 or not vals[0] < vals[1]:
            raise CliError(f"--range must be A,B with A < B, got {lam_range!r}")
        rng = (vals[0], vals[1])
        if prob.is_drive and m.drive.kind == "voltage":
            rng = (_voltage(rng[0], "--range"), _voltage(rng[1], "--range"))
    if seeds is not None:
        seed_vals = tuple(_floats(seeds, "--seeds") or ())
    else:  # the study's seeds (the paper's 1.0, 1.6 and 2.0 V on its rig), those within the range
        from .study import study_ranges

        study_seeds = study_ranges(m).seeds if span is not None else ()
        seed_vals = tuple(v for v in study_seeds if rng[0] <= v <= rng[1])
    outside = [v for v in seed_vals if not rng[0] <= v <= rng[1]]
    if outside:
        raise CliError(
            f"--seeds: {', '.join(f'{v:g}' for v in outside)} outside the range [{rng[0]:g}, {rng[1]:g}]"
            + ("" if lam_range is not None else " (the default range; set --range)")
        )
    plot = _output_path(plot, "--plot")
    out = _output_path(out, "--out")
    with progress.task(f"continuation in {param} over [{rng[0]:g}, {rng[1]:g}]"):
        diagram = bifurcation_diagram(prob, rng, settings, seeds=seed_vals)
    if plot is not None:
        from . import plots

        title = f"{_model_title(m)}, {_absorber_label(m, nes, model)}"
        plots.save(plots.bifurcation_figure(diagram, title), plot)
    if out is not None:
        from .io import diagram_dataset, history_line, write_netcdf

        write_netcdf(diagram_dataset(diagram), out, history_line())
    if as_json:
        _print_json(_diagram_json(diagram))
    else:
        for p in diagram.points:
            typer.echo(
                f"{p['type']:>20} at {param} = {p[param]:.8g}"
                + (f"  ({p['branch']} branch: {p['reason']}, {p['detail']})" if p["type"] == "branch_end" else "")
            )
        if diagram.truncated:
            typer.echo(
                f"warning: truncated diagram, branches stopped at --max-points {settings.max_points}: "
                f"{diagram.truncated_branches()}"
            )
        typer.echo(
            f"stable limit cycles for {param} in {diagram.stable_cycle_intervals(on_truncation='ignore')}"
            + (" (may be incomplete: truncated)" if diagram.truncated else "")
        )
        typer.echo(f"{sum(len(b.points) for b in diagram.periodic)} periodic points in {diagram.wall_s:.2f} s")


@app.command()
@_errors
def fig12(
    plot: Path = typer.Option(Path("fig12.png"), "--plot", help="figure to write"),
    as_json: JsonOption = False,
) -> None:
    """Draw Fig 12: bifurcation diagrams without NES, with NES sets 1, 2, 3, and sets 1 and 2 overlaid."""
    from . import plots
    from .continuation import Problem, bifurcation_diagram
    from .study import study_ranges

    plot = _output_path(plot, "--plot")
    diagrams = {}
    with progress.task("Fig. 12: bifurcation diagrams", total=4) as task:
        for key in ("none", "set1", "set2", "set3"):
            rig = preset("tue", key)
            spans = study_ranges(rig)
            diagrams[key] = bifurcation_diagram(Problem(rig), spans.diagram, seeds=spans.seeds)
            task.advance()
            if not as_json:
                typer.echo(
                    f"{key}: stable limit cycles for u_c in {diagrams[key].stable_cycle_intervals()} "
                    f"({diagrams[key].wall_s:.1f} s)"
                )
    plots.save(plots.fig12(diagrams), plot)
    if as_json:
        _print_json({k: _diagram_json(d) for k, d in diagrams.items()})
    else:
        typer.echo(f"figure written to {plot}")


@app.command()
@_errors
def criteria(
    nes: StudiedNesOption = None,
    model: ModelOption = None,
    confirm: bool = typer.Option(True, "--confirm/--no-confirm", help="check criterion 3's edge by brute force"),
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
    as_json: JsonOption = False,
) -> None:
    """Table 8's criteria 1-3 for an NES (1 and 2 from linear stability, 3 from the bifurcation diagram,
    confirmed by basin grids on both sides of the last stable cycle); for a chain, over the span of its drive
    parameter ([drive] range)."""
    from .study import criteria as compute

    m = _model(nes, model, default_nes=STUDIED_NES)
    if not m.absorbers:
        raise CliError(f"criteria need an {m.names.absorber} (--nes) or a model file with absorbers")
    what = _absorber_label(m, nes, model)
    execution = _execution(workers, scheduler)
    with progress.task(f"criteria 1-3 of {what}" + (" with the brute-force check" if confirm else "")):
        c = compute(m, confirm=confirm, **execution)
    result = {k: c[k] for k in ("criterion1", "criterion2", "criterion3")}
    from .study import study_ranges

    r = study_ranges(m)
    result["ranges"] = {
        "parameter": r.parameter,
        "unit": r.unit,
        "criterion1": r.criterion1,
        "criterion2": r.criterion2,
        "criterion3": r.criterion3,
        "diagram": r.diagram,
    }
    result["stable_cycle_intervals"] = c["stable_cycle_intervals"]
    result["unstable_equilibrium_intervals"] = c["unstable_intervals"]
    if "brute_force" in c:
        result["brute_force"] = c["brute_force"]
    if as_json:
        _print_json(result)
    else:
        typer.echo(f"Table 8's criteria of {what}")
        for k in ("criterion1", "criterion2", "criterion3"):
            typer.echo(f"{k}: {result[k]:.2f} %")
        if "brute_force" in result:
            b = result["brute_force"]
            unit = result["ranges"]["unit"]
            typer.echo(
                f"criterion 3 edge by brute force: periodic runs {100 * b['below']['periodic_fraction']:.1f} % "
                f"at {b['below']['u_c']:.3f} {unit}, {100 * b['above']['periodic_fraction']:.1f} % at "
                f"{b['above']['u_c']:.3f} {unit} -> {'confirmed' if b['confirmed'] else 'NOT confirmed'}"
            )


WorkersOption = Annotated[
    int | None, typer.Option("--workers", help="local worker processes", show_default="all cores")
]
SchedulerOption = Annotated[
    str | None,
    typer.Option(
        "--scheduler", help="Dask scheduler tcp://HOST:PORT", show_default="$DRILLNES_SCHEDULER, else local workers"
    ),
]


def _pair(text: str, what: str) -> tuple[float, float]:
    vals = _floats(text, what)
    if len(vals) != 2 or not vals[0] < vals[1]:
        raise CliError(f"{what} must be A,B with A < B, got {text!r}")
    return vals[0], vals[1]


def _grid(text: str) -> tuple[int, int]:
    try:
        a, b = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise CliError(f"--grid must be NxM (e.g. 50x50), got {text!r}") from None
    if a < 1 or b < 1:
        raise CliError(f"--grid must be at least 1x1, got {text!r}")
    return a, b


@app.command()
@_errors
def basins(
    u: DriveOption = None,
    nes: NesOption = None,
    model: ModelOption = None,
    grid: str = typer.Option("50x50", "--grid", help="NxM: N values of the first axis, M of the second"),
    axes: str | None = typer.Option(
        None,
        "--axes",
        help="the two initial states of the plane, by name",
        show_default="omega_l,alpha; a chain: omega[N-1],alpha[1]",
    ),
    x0: str | None = typer.Option(None, "--x0", help="the other initial states, comma-separated", show_default="0"),
    wl_range: str = typer.Option("0,10", "--wl-range", help="range A,B of the first axis (omega_l [rad/s])"),
    alpha_range: str = typer.Option("-6,2", "--alpha-range", help="range C,D of the second axis (alpha [rad])"),
    t_end: float = typer.Option(300.0, "--t-end", help="length of each trajectory [s]"),
    basin_stability: int = typer.Option(
        0, "--basin-stability", help="also draw this many random initial states in the full state space"
    ),
    resume: Path | None = typer.Option(
        None,
        "--resume",
        help="checkpoint directory: finished chunks are kept there and reused by a rerun",
        show_default="none: nothing kept",
    ),
    chunk_size: int = typer.Option(250, "--chunk-size", help="trajectories per task"),
    early_stop: bool = typer.Option(
        True,
        "--early-stop/--no-early-stop",
        help="end each run once its attractor is known (the same classification as "
        "runs of the full --t-end, which --no-early-stop makes)",
    ),
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
    plot: Path | None = typer.Option(None, "--plot", help="write the basin map (Figs. 13, 14)", show_default="none"),
    out: Path | None = typer.Option(
        None, "--out", help="write the grid as netCDF (or zarr: *.zarr)", show_default="none"
    ),
    as_json: JsonOption = False,
) -> None:
    """Basins of attraction on the plane of two initial states, the paper's (omega_l, alpha) by default, the
    other states from --x0 or zero (Figs. 13, 14)."""
    from .batch import BatchSettings, basin_grid
    from .batch import basin_stability as stability

    m = _model(nes, model)
    u = _drive_value(m, u)
    plane = None if axes is None else tuple(a.strip() for a in axes.split(","))
    if plane is not None and len(plane) != 2:
        raise CliError(f"--axes must name two states, got {axes!r}")
    base = _floats(x0, "--x0")
    shape = _grid(grid)
    wl, al = _pair(wl_range, "--wl-range"), _pair(alpha_range, "--alpha-range")
    if not (math.isfinite(t_end) and t_end > 0):
        raise CliError(f"--t-end must be > 0, got {t_end}")
    if chunk_size < 1:
        raise CliError(f"--chunk-size must be >= 1, got {chunk_size}")
    if basin_stability < 0:
        raise CliError(f"--basin-stability must be >= 0, got {basin_stability}")
    if resume is not None and resume.exists() and not resume.is_dir():
        raise CliError(f"--resume: {str(resume)!r} is a file; name a checkpoint directory (created if missing)")
    settings = BatchSettings(t_end=t_end, tail=min(75.0, 0.25 * t_end), chunk_size=chunk_size, early_stop=early_stop)
    plot, out = _output_path(plot, "--plot"), _output_path(out, "--out", DATASET)
    execution = _execution(workers, scheduler)
    _check_batch_memory(
        m,
        settings,
        workers,
        shape[0] * shape[1] + basin_stability,
        f"--grid {grid}" + (f" with --basin-stability {basin_stability}" if basin_stability else ""),
        "use a coarser --grid" + (" or a smaller --basin-stability" if basin_stability else ""),
    )
    _on_interrupt(
        f"rerun the same command to continue from the chunks finished in {str(resume)!r}"
        if resume is not None
        else "nothing was kept: rerun with --resume DIR to keep finished chunks and continue after an interruption"
    )
    from .io import history_line, write_dataset

    # A zarr store takes the grid as it is computed (large grids: the summaries never all in memory).
    streamed = out is not None and out.suffix == ".zarr"
    ds = basin_grid(
        m,
        u,
        shape,
        wl,
        al,
        settings,
        axes=plane,
        x0=base,
        checkpoint_dir=resume,
        store=out if streamed else None,
        history=history_line() if streamed else None,
        **execution,
    )
    result = {
        "u_c": ds.attrs["u_c"],
        "axes": ds.attrs["axes"].split(","),
        "grid": list(shape),
        "fractions": {k: v["fraction"] for k, v in json.loads(ds.attrs["fractions"]).items()},
        "fractions_ci95": {k: v["ci95"] for k, v in json.loads(ds.attrs["fractions"]).items()},
        "attractors": json.loads(ds.attrs["attractors"]),
    }
    if basin_stability > 0:
        result["basin_stability"] = stability(m, u, basin_stability, settings=settings, **execution)
    if out is not None and not streamed:
        write_dataset(ds, out, history_line())
    if plot is not None:
        from . import plots

        plots.save(plots.basin_map(ds), plot)
    if as_json:
        _print_json(result)
    else:
        for k, v in result["fractions"].items():
            lo, hi = result["fractions_ci95"][k]
            typer.echo(f"{k:>12}: {100 * v:6.2f} % of the grid (95 % CI {100 * lo:.2f}-{100 * hi:.2f} %)")
        for a in result["attractors"]:
            typer.echo(f"  attractor: {a['label']}")
        if "basin_stability" in result:
            b = result["basin_stability"]
            typer.echo(
                f"basin stability of the equilibrium: {100 * b['basin_stability']:.2f} % "
                f"(95 % CI {100 * b['ci95'][0]:.2f}-{100 * b['ci95'][1]:.2f} %, n = {b['n']})"
            )


@app.command("sweep")
@_errors
def sweep_command(
    nes: NesOption = None,
    model: ModelOption = None,
    u_range: str = typer.Option(
        "0.2,4.2", "--u-range", help=f"range A,B of the drive parameter (a voltage [V]: {U_HELP})"
    ),
    n: int = typer.Option(41, "--n", help="number of drive values"),
    t_end: float = typer.Option(300.0, "--t-end", help="length of each run [s]"),
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
    with_branches: bool = typer.Option(
        True, "--branches/--no-branches", help="draw the continuation branches under the sweep"
    ),
    plot: Path | None = typer.Option(None, "--plot", help="write the brute-force diagram", show_default="none"),
    out: Path | None = typer.Option(None, "--out", help="write the sweep as netCDF", show_default="none"),
    as_json: JsonOption = False,
) -> None:
    """Brute-force bifurcation diagram over the drive parameter: sweeps up and down carrying the state, and runs
    from rest."""
    from .batch import BatchSettings, periodic_range, sweep

    m = _model(nes, model)
    lo, hi = _pair(u_range, "--u-range")
    if m.drive.kind == "voltage":
        lo, hi = _voltage(lo, "--u-range"), _voltage(hi, "--u-range")
    if n < 2:
        raise CliError(f"--n must be >= 2, got {n}")
    if not (math.isfinite(t_end) and t_end > 0):
        raise CliError(f"--t-end must be > 0, got {t_end}")
    plot, out = _output_path(plot, "--plot"), _output_path(out, "--out")
    execution = _execution(workers, scheduler)
    settings = BatchSettings(t_end=t_end, tail=min(75.0, 0.25 * t_end))
    _check_batch_memory(m, settings, workers, 3 * n, f"--n {n}", "use a smaller --n")  # runs up, down and from rest
    ds = sweep(m, np.linspace(lo, hi, n), settings, **execution)
    if out is not None:
        from .io import history_line, write_netcdf

        write_netcdf(ds, out, history_line())
    if plot is not None:
        from . import plots
        from .continuation import Problem, bifurcation_diagram
        from .study import study_ranges

        diagram = None
        if with_branches:
            with progress.task("sweep: continuation branches under it"):
                known = m.published_span("seeds") is not None or m.drive.range is not None
                seeds = tuple(v for v in (study_ranges(m).seeds if known else ()) if lo <= v <= hi)
                diagram = bifurcation_diagram(Problem(m, "u"), (lo, hi), seeds=seeds)
        plots.save(plots.sweep_figure(ds, diagram), plot)
    rng = periodic_range(ds)
    result = {
        "u_c": ds["u_c"].values,
        "runs": list(ds["run"].values),
        "kind": {str(r): ds["kind"].sel(run=r).values for r in ds["run"].values},
        "bit_max": {str(r): ds["bit_max"].sel(run=r).values for r in ds["run"].values},
        "periodic_range": rng,
    }
    if as_json:
        _print_json(result)
    else:
        typer.echo(f"periodic steady states for u_c in {rng}" if rng else "no periodic steady state found")


@app.command()
@_errors
def study(
    param: str = typer.Option(
        "all",
        "--param",
        help="k_nl, J_add, c_a or all (Tables 4, 5, 6); with --values, any parameter's name or path "
        "(absorber[0].k_nl, ...)",
    ),
    values: str | None = typer.Option(
        None,
        "--values",
        help="the values of --param, comma-separated",
        show_default="Tables 4-6's",
    ),
    model: ModelOption = None,
    brute_force: bool = typer.Option(
        True, "--brute-force/--no-brute-force", help="confirm X by a sweep of simulations"
    ),
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
    as_json: JsonOption = False,
) -> None:
    """Tables 4-6: vary one NES parameter of Table 3; X above which only stable equilibria remain. With --values:
    vary any parameter of the model (--param PATH --values A,B,...) over the span of its drive parameter."""
    from .paper import TABLES_4_6 as PAPER_TABLES_4_6
    from .study import study_ranges, study_row

    m = _model(None, model, default_nes="init")
    ranges = study_ranges(m)
    execution = _execution(workers, scheduler)
    if values is not None:
        vals = _floats(values, "--values")
        m.parameter(param)  # a bad path fails before any work
        table: dict[str, list[tuple[float, str | None, float | None]]] = {param: [(v, None, None) for v in vals]}
        u_grid = np.linspace(*ranges.criterion2, 40) if brute_force else None
    else:  # the paper's Tables 4-6 (its values, shares and X), brute force over its voltages
        params = list(PAPER_TABLES_4_6) if param == "all" else [param]
        for p in params:
            if p not in PAPER_TABLES_4_6:
                raise CliError(f"--param must be k_nl, J_add, c_a or all (or give --values), got {p!r}")
        table = {p: list(PAPER_TABLES_4_6[p]) for p in params}
        u_grid = np.round(np.arange(0.3, 4.2001, 0.1), 10) if brute_force else None
    unit = ranges.unit
    rows = []
    with progress.task("study: rows", total=sum(len(v) for v in table.values())) as task:
        for p, entries in table.items():
            for value, share, paper_x in entries:
                row = study_row(p, value, u_grid, execution, base=m)
                if share is not None:
                    row.update({"share": share, "X_paper": paper_x})
                rows.append(row)
                task.advance()
                if not as_json:
                    xc, xb = row["X_continuation"], row.get("X_brute_force")
                    typer.echo(
                        f"{p:>6} = {value:<9g}"
                        + (f" ({share:>6}): X paper {paper_x:.1f} {unit}" if share is not None else ":")
                        + f" | continuation {'-' if xc is None else f'{xc:.4g}'} {unit} | brute force "
                        f"{'-' if xb is None else f'{xb:.4g}'} {unit}"
                    )
    if as_json:
        _print_json({"parameter": ranges.parameter, "unit": unit, "rows": rows})


@app.command()
@_errors
def wavelet(
    u: DriveOption = None,
    nes: StudiedNesOption = None,
    model: ModelOption = None,
    t_end: float = typer.Option(400.0, "--t-end", help="end time [s]"),
    x0: str | None = typer.Option(None, "--x0", help="initial state, comma-separated", show_default="rest"),
    dt: float = typer.Option(0.01, "--dt", help="sampling interval [s]"),
    n_freq: int = typer.Option(200, "--n-freq", help="number of frequencies"),
    tolerance: float = typer.Option(0.05, "--tolerance", help="relative tolerance of a 1:1 frequency lock"),
    min_duration: float = typer.Option(5.0, "--min-duration", help="shortest resonance capture [s]"),
    plot: Path | None = typer.Option(
        None, "--plot", help="write the scalogram figure (Figs. 15, 16)", show_default="none"
    ),
    energy_plot: Path | None = typer.Option(
        None, "--energy-plot", help="write the energy-flow figure", show_default="none"
    ),
    as_json: JsonOption = False,
) -> None:
    """Morlet-wavelet instantaneous frequencies of the bit's speed (omega_l) and the first absorber's (omega_a),
    resonance captures, energy transfer."""
    from .energy import energy_budget
    from .wavelet import CaptureSettings, analyse

    m = _model(nes, model, default_nes=STUDIED_NES)
    u = _drive_value(m, u)
    if not (math.isfinite(t_end) and t_end > 0):
        raise CliError(f"--t-end must be > 0, got {t_end}")
    if not (math.isfinite(dt) and 0 < dt < t_end / 8):
        raise CliError(f"--dt must be > 0 and give at least 8 samples, got {dt}")
    if n_freq < 3 or not tolerance > 0 or not min_duration >= 0:
        raise CliError("need --n-freq >= 3, --tolerance > 0 and --min-duration >= 0")
    x = _floats(x0, "--x0")
    plot, energy_plot = _output_path(plot, "--plot"), _output_path(energy_plot, "--energy-plot")
    # Each analysed signal (bit, absorber) holds an n_freq x samples complex scalogram, plus FFT work space.
    _check_simulation_memory(m, t_end, dt, extra_per_sample=3 * 2 * 16 * n_freq)
    with RunProgress(f"simulating {t_end:g} s", 0.0, t_end) as run_progress:
        traj = _simulate(
            m, u, t_end, x, dt=dt, settings=SolverSettings(rtol=1e-11, atol=1e-13), early_stop=run_progress
        )
    res = analyse(traj, n_freq, CaptureSettings(tolerance=tolerance, min_duration=min_duration))
    budget = energy_budget(traj)
    where = f"{m.drive_label} = {traj.drive_value:g} {m.drive_unit}"
    label = _absorber_label(m, nes, model)
    if plot is not None:
        from . import plots

        plots.save(plots.scalogram_figure(res, f"{where}, {label}"), plot)
    if energy_plot is not None:
        from . import plots

        plots.save(plots.energy_figure(budget, where), energy_plot)
    step = max(1, traj.t.size // 4000)
    ridge = {"t": traj.t[::step], "f_wl": res["f_wl"][::step], "valid": res["valid"][::step]}
    if "f_wa" in res:
        ridge["f_wa"] = res["f_wa"][::step]
    result: dict[str, Any] = {
        **_model_head(m, traj.drive_value),
        "ridge": ridge,
        "ridge_step_s": step * dt,
        "frequency_band_hz": [res["scalogram_wl"].frequencies[0], res["scalogram_wl"].frequencies[-1]],
        "capture_intervals": [[c["t_start"], c["t_end"]] for c in res["capture_intervals"]],
        "energy": {
            "balance_residual": budget.relative_residual,
            "nes_dissipated_share": budget.nes_dissipated_share,
            "motor_work": budget.motor_work[-1],
            "nes_dissipated": budget.damper[-1],
        },
    }
    if as_json:
        _print_json(result)
    else:
        typer.echo(f"{where}, {label}")
        typer.echo(f"frequency band {result['frequency_band_hz'][0]:.4g}-{result['frequency_band_hz'][1]:.4g} Hz")
        for a, b in result["capture_intervals"]:
            typer.echo(f"resonance capture (1:1) from {a:.2f} s to {b:.2f} s")
        dissipated = (
            f"{m.names.absorber} dashpot{'s' if len(m.absorbers) > 1 else ''} dissipated {budget.damper[-1]:.4g} J "
            f"= {100 * budget.nes_dissipated_share:.3f} % of the drive's work"
            if m.absorbers
            else "no absorber to dissipate energy"
        )
        typer.echo(f"{dissipated}; energy balance residual {budget.relative_residual:.1e}")


@app.command()
@_errors
def optimize(
    model: Path | None = typer.Option(
        None,
        "--model",
        help="a chain model file: search its absorbers (and --search) over the span of its drive parameter",
        show_default="the paper's rig, its NES searched",
    ),
    search: list[str] | None = typer.Option(
        None,
        "--search",
        help="with a chain --model: PATH=LOW:HIGH[:log|:int], repeated",
        show_default="every absorber's springs, dashpot, inertia and node",
    ),
    absorber: AbsorberKind | None = typer.Option(
        None,
        "--absorber",
        help="the paper's rig: nes, tmd or nltva (linear and cubic springs): search that absorber on the lower "
        "disc against Table 8's criteria and basins",
        show_default="none: the NES search of k_nl, J_add, c_a",
    ),
    n_absorbers: int = typer.Option(
        1,
        "--absorbers",
        help="a well without absorbers: how many NESs to place (each starts as the paper's set 3, scaled)",
    ),
    n_set_points: int = typer.Option(12, "--set-points", help="a well: set points across its [drive] range"),
    t_end: WellTEndOption = 120.0,
    element_length: ElementLengthOption = None,
    max_mass_ratio: float = typer.Option(
        0.05, "--max-mass-ratio", help="largest J_add / (J_u + J_l); a well: absorber inertia / BHA inertia"
    ),
    budget: int = typer.Option(200, "--budget", help="number of designs"),
    seed: int = typer.Option(0, "--seed"),
    storage: Path | None = typer.Option(
        None, "--storage", help="journal file: an interrupted run resumes", show_default="none"
    ),
    beat: str = typer.Option(
        "none", "--beat", help="none, or a preset (e.g. set3) whose criteria 1-3 every design must exceed"
    ),
    sampler: Sampler = typer.Option(Sampler.tpe, "--sampler", help="tpe (multivariate TPE) or nsga2"),
    verify_best: bool = typer.Option(
        True, "--verify/--no-verify", help="check the Pareto designs (and the best) by basin grids"
    ),
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
    plot: Path | None = typer.Option(None, "--plot", help="write the Pareto front", show_default="none"),
    out: Path | None = typer.Option(None, "--out", help="write all designs as JSON", show_default="none"),
    as_json: JsonOption = False,
) -> None:
    """Search NES designs (k_nl, J_add, c_a): mass ratio against the range of globally stable equilibria. With a
    chain --model: any named parameters, the node each absorber hangs on included."""
    from . import design

    if budget < 1:
        raise CliError(f"--budget must be >= 1, got {budget}")
    if not (0 < max_mass_ratio <= 0.2):
        raise CliError(f"--max-mass-ratio must be in (0, 0.2], got {max_mass_ratio}")
    plot, out = _output_path(plot, "--plot"), _output_path(out, "--out", JSON)
    if storage is not None:
        if storage.exists() and storage.is_dir():
            raise CliError(f"--storage: {str(storage)!r} is a directory; name a journal file")
        if not storage.resolve().parent.is_dir():
            raise CliError(f"--storage: directory {str(storage.resolve().parent)!r} does not exist")
    sampler_name = sampler.value
    execution = _execution(workers, scheduler)
    m = None if model is None else _model(None, model)
    if absorber is not None:
        if m is not None:
            raise CliError("--absorber searches an absorber on the paper's rig: leave out --model")
        _optimize_absorber(absorber.value, budget, max_mass_ratio, seed, verify_best, execution, out, as_json)
        return
    if m is not None and getattr(m, "node_md", None) is not None:
        from .io import load_well

        assert model is not None  # m is loaded from it
        _optimize_well(
            _lumped(cast("Well", load_well(model)), element_length),
            budget,
            seed,
            storage,
            n_absorbers,
            n_set_points,
            t_end,
            verify_best,
            execution,
            out,
            as_json,
        )
        return
    if m is None and search:
        raise CliError("--search names parameters of a chain: give its --model")
    _on_interrupt(
        f"rerun the same command to continue from the designs kept in {str(storage)!r}"
        if storage is not None
        else "nothing was kept: rerun with --storage FILE to keep finished designs and continue after an interruption"
    )
    if m is not None:
        if beat != "none":
            raise CliError("--beat compares with the paper's sets; a chain search reports its file's own design")
        _optimize_chain(
            m,
            [design.SearchParameter.parse(t) for t in search or []] or None,
            budget,
            max_mass_ratio,
            seed,
            storage,
            sampler_name,
            verify_best,
            execution,
            plot,
            out,
            as_json,
        )
        return
    reference = None
    if beat != "none":
        with progress.task(f"reference design {beat}: criteria"):
            # an NES for beat != "none"; --beat None (other case) still gives None, as before
            reference = design.evaluate(cast("Absorber", nes_from_spec(beat)))
    res = design.optimize(
        budget,
        max_mass_ratio,
        seed,
        None if storage is None else str(storage),
        sampler=sampler_name,
        beat=reference,
        **execution,
    )
    with progress.task("set 3: criteria"):
        set3 = design.evaluate(NES_PRESETS["set3"])
    best = design.best_design(res, set3)
    res["best_beating_set3"] = best
    if verify_best:
        todo = [
            d
            for d in res["pareto"] + ([best] if best is not None else [])
            if d.get("criterion3") is not None and "verified" not in d
        ]
        with progress.task("basin checks of the Pareto designs", total=len(todo)) as task:
            for d in todo:
                if "verified" not in d:  # the best design may be on the Pareto front too
                    d["verified"] = design.verify(design.score_from_record(d), **execution)["verified"]
                task.advance()
    if out is not None:
        design.save_json(res, out)
    if plot is not None:
        from . import plots

        refs = {}
        for name in ("set1", "set3"):
            sc = design.evaluate(NES_PRESETS[name])
            refs[name] = (sc.mass_ratio, sc.globally_stable_range)
        plots.save(plots.pareto_figure(res, refs), plot)
    if as_json:
        _print_json({k: v for k, v in res.items() if k != "designs"})
    else:
        typer.echo(
            f"{budget} designs in {res['wall_s']:.0f} s; designs per minute per core: "
            + ", ".join(f"{k} {v:.0f}" for k, v in res["designs_per_minute_per_core"].items() if v)
        )
        typer.echo("Pareto front (mass ratio, globally stable range):")
        for d in res["pareto"]:
            typer.echo(
                f"  {100 * d['mass_ratio']:5.2f} %  {d['globally_stable_range']:.3f} V  "
                f"(k_nl={d['k_nl']:.4g}, c_a={d['c_a']:.4g})"
                + (f"  basin check: {'ok' if d['verified'] else 'FAILED'}" if "verified" in d else "")
            )
        if best is None:
            typer.echo("no design in the search beats set 3 on all three criteria")
        else:
            typer.echo(
                f"best design beating set 3: k_nl={best['k_nl']:.5g}, J_add/J_tot={100 * best['mass_ratio']:.2f} %, "
                f"c_a={best['c_a']:.5g}: criteria {best['criterion1']:.2f} / {best['criterion2']:.2f} / "
                f"{best['criterion3']:.2f} % (set 3: {set3.criterion1:.2f} / {set3.criterion2:.2f} / "
                f"{set3.criterion3:.2f} %)"
                + (f"; verified by basins: {best['verified']}" if "verified" in best else "")
            )


def _lumped(well: Well, element_length: float | None) -> Well:
    """The well, lumped on --element-length when given."""
    if element_length is None:
        return well
    if not (math.isfinite(element_length) and element_length > 0):
        raise CliError(f"--element-length must be > 0, got {element_length}")
    return well.with_element_length(element_length)


def _optimize_absorber(
    kind: str,
    budget: int,
    max_mass_ratio: float,
    seed: int,
    verify_best: bool,
    execution: dict[str, Any],
    out: Path | None,
    as_json: bool,
) -> None:
    """optimize --absorber on the paper's rig (compare.absorber_study), printed."""
    from . import compare, design

    res = compare.absorber_study(kind, budget, seed, max_mass_ratio, verify_best, **execution)
    if out is not None:
        design.save_json(res, out)
    if as_json:
        _print_json({k: v for k, v in res.items() if k != "designs"})
        return
    a, t8 = res["absorber"], res["table8"]
    typer.echo(
        f"best {kind.upper()} of {budget} designs ({100 * res['mass_ratio']:.2f} % of J_u + J_l): "
        f"k_lin={a['k_lin']:.5g} N m/rad, k_nl={a['k_nl']:.5g} N m/rad^3, c={a['c']:.5g} N m s/rad, "
        f"J={a['J']:.5g} kg m^2"
    )
    typer.echo(
        f"  Table 8 criteria {t8['criterion1']:.2f} / {t8['criterion2']:.2f} / {t8['criterion3']:.2f} %, "
        f"globally stable over {t8['globally_stable_range']:.4g} V"
    )
    goal = res["goal"]
    typer.echo(
        f"  goal (criterion 1 >= {goal['criterion1']:g} %, criterion 3 = {goal['criterion3']:g} %): "
        + ("met" if res["goal_met"] else "not met")
    )
    if "basin_check" in res:
        typer.echo(
            "  basin check beyond the last stable cycle: " + ("ok" if res["basin_check"]["verified"] else "FAILED")
        )
    typer.echo("  front of the search (criterion 1, criterion 3):")
    for d in res["front"]:
        typer.echo(f"    {d['criterion1']:6.2f} %  {d['criterion3'] or 0.0:6.2f} %")


def _optimize_well(
    well: Well,
    budget: int,
    seed: int,
    storage: Path | None,
    n_absorbers: int,
    n_set_points: int,
    t_end: float,
    verify_best: bool,
    execution: dict[str, Any],
    out: Path | None,
    as_json: bool,
) -> None:
    """optimize on a well (design.well_design_study), printed."""
    from . import design

    if n_absorbers < 1 or n_set_points < 2:
        raise CliError("need --absorbers >= 1 and --set-points >= 2")
    if not (math.isfinite(t_end) and t_end > 20):
        raise CliError(f"--t-end must be > 20 s, got {t_end}")
    res = design.well_design_study(
        well,
        n_absorbers,
        n_set_points,
        budget,
        seed,
        t_end,
        None if storage is None else str(storage),
        verify_best,
        **execution,
    )
    if out is not None:
        design.save_json(res, out)
    if as_json:
        _print_json({k: v for k, v in res.items() if k != "designs"})
        return
    rpm = 60 / (2 * math.pi) if well.drive.speed_loop else 1.0
    unit = "rpm" if well.drive.speed_loop else well.drive.parameter
    lo, hi = res["set_points"][0], res["set_points"][-1]
    typer.echo(f"set points without stick-slip in [{rpm * lo:.4g}, {rpm * hi:.4g}] {unit}:")
    typer.echo(f"  no absorber:              {rpm * res['no_absorber']['range']:.4g} {unit}")
    typer.echo(f"  paper's set 3, scaled:    {rpm * res['scaled_set3']['range']:.4g} {unit}")
    best = res["best"]
    if best is not None:
        typer.echo(
            f"  best of {budget} designs: {rpm * best['stick_free_range']:.4g} {unit} with "
            + ", ".join(f"{k}={v:.4g}" for k, v in best["params"].items())
            + f" (at {', '.join(f'{d:.0f} m' for d in best['depths_md'])} MD)"
        )
        if "basin_check" in best:
            check = best["basin_check"]
            typer.echo(
                f"  basin check at {rpm * check['set_point']:.4g} {unit}: "
                f"{sum(check['stick_free'])} of {len(check['stick_free'])} starts from "
                f"{check['starts']} end without stick-slip"
            )


def _optimize_chain(
    m: Chain,
    search: list[SearchParameter] | None,
    budget: int,
    max_mass_ratio: float,
    seed: int,
    storage: Path | None,
    sampler: str,
    verify_best: bool,
    execution: dict[str, Any],
    plot: Path | None,
    out: Path | None,
    as_json: bool,
) -> None:
    """optimize on a chain: the search, the basin check of the best design, the Pareto figure, the output."""
    from . import design
    from .study import study_ranges

    ranges = study_ranges(m)
    with progress.task("the file's own design: criteria"):
        own = design.score_system(m)
    res = design.optimize_chain(
        m, search, budget, max_mass_ratio, seed, None if storage is None else str(storage), sampler=sampler, **execution
    )
    res["file_design"] = {"mass_ratio": design.mass_ratio(m), **own}
    best = res["best"]
    if verify_best and best is not None and best.get("criterion3") is not None:
        best["verified"] = design.verify_system(
            design.chain_design(m, best["params"]), best["stable_cycle_intervals"], **execution
        )["verified"]
    if out is not None:
        design.save_json(res, out)
    if plot is not None:
        from . import plots

        lo, hi = ranges.criterion2
        plots.save(
            plots.pareto_figure(
                res,
                {"file design": (design.mass_ratio(m), own["globally_stable_range"])},
                xlabel="absorber inertia / node inertia [%]",
                ylabel=f"range of {ranges.parameter} with globally stable equilibria in "
                f"[{lo:g}, {hi:g}] [{ranges.unit}]",
            ),
            plot,
        )
    if as_json:
        _print_json({k: v for k, v in res.items() if k != "designs"})
        return
    typer.echo(f"{budget} designs in {res['wall_s']:.0f} s")
    typer.echo(
        f"the file's design: {100 * design.mass_ratio(m):.2f} %, globally stable over "
        f"{own['globally_stable_range']:.4g} {ranges.unit}"
    )
    typer.echo(f"Pareto front (mass ratio, globally stable range of {ranges.parameter}):")
    for d in res["pareto"]:
        typer.echo(
            f"  {100 * d['mass_ratio']:5.2f} %  {d['globally_stable_range'] or 0.0:.4g} {ranges.unit}  "
            + ", ".join(f"{k}={v:.4g}" for k, v in d["params"].items())
        )
    if best is not None:
        typer.echo(
            f"best: {', '.join(f'{k}={v:.5g}' for k, v in best['params'].items())}: globally stable over "
            f"{best['globally_stable_range'] or 0.0:.4g} {ranges.unit}"
            + (f"; verified by basins: {best['verified']}" if "verified" in best else "")
        )


@app.command()
@_errors
def robustness(
    nes: DesignNesOption = None,
    model: ModelOption = None,
    n: int = typer.Option(20, "--n", help="friction draws of the Monte Carlo, besides the nominal friction"),
    rel_std: float = typer.Option(0.05, "--rel-std", help="relative std of each friction parameter"),
    seed: int = typer.Option(0, "--seed"),
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
    plot: Path | None = typer.Option(None, "--plot", help="write the spread of the criteria", show_default="none"),
    as_json: JsonOption = False,
) -> None:
    """Spread of Table 8's criteria under uncertain friction (T_sl, T_cbl, omega_sl, delta_sl, b_l; on a chain,
    the bit's friction parameters)."""
    from . import design

    m = _model(nes, model, default_nes=DESIGN_NES)
    if not m.absorbers:
        raise CliError(f"robustness needs an {m.names.absorber} (--nes) or a model file with absorbers")
    if n < 2 or not (0 < rel_std < 0.3):
        raise CliError("need --n >= 2 and 0 < --rel-std < 0.3")
    plot = _output_path(plot, "--plot")
    execution = _execution(workers, scheduler)
    res = design.robustness(m, n, rel_std, seed, **execution)
    if plot is not None:
        from . import plots

        plots.save(plots.robustness_figure(res), plot)
    if as_json:
        _print_json({k: v for k, v in res.items() if k != "samples"})
    else:
        what = _absorber_label(m, nes, model)
        typer.echo(f"{what}: Table 8's criteria over {n} friction draws ({100 * rel_std:g} % relative spread)")
        for c in ("criterion1", "criterion2", "criterion3"):
            r = res[c]
            typer.echo(
                f"{c}: nominal {res['nominal'][c]:.2f} %, mean {r['mean']:.2f} +- {r['std']:.2f} % "
                f"[{r['min']:.2f}, {r['max']:.2f}]"
            )
        typer.echo("FLAGGED: works only near the nominal friction" if res["flagged"] else "robust to this uncertainty")


@app.command("compare-absorbers")
@_errors
def compare_absorbers(
    model: Path | None = typer.Option(
        None,
        "--model",
        help=f"a [well] file or preset ({', '.join(WELL_PRESETS)}): compare its PI loop and the impedance loop, "
        "bare and with the paper's set 3 scaled, over its [drive] range",
        show_default="the paper's rig",
    ),
    t_end: WellTEndOption = 120.0,
    element_length: ElementLengthOption = None,
    budget: int = typer.Option(
        24,
        "--budget",
        help="designs searched for each of the optimised NES, TMD and NLTVA (0: the tuned starting designs stand in)",
    ),
    seed: int = typer.Option(0, "--seed"),
    n_set_points: int = typer.Option(12, "--set-points", help="set points of the stick-fraction sweep"),
    n_robust: int = typer.Option(
        8, "--robustness", help="friction draws of the Monte Carlo for the best contender of each kind (0: none)"
    ),
    plot: Path | None = typer.Option(
        None, "--plot", help="write the stick fraction against the set point of every contender", show_default="none"
    ),
    diagrams: Path | None = typer.Option(
        None, "--diagrams", help="write one bifurcation diagram per drive law", show_default="none"
    ),
    out: Path | None = typer.Option(None, "--out", help="write the whole comparison as JSON", show_default="none"),
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
    as_json: JsonOption = False,
) -> None:
    """Passive against active on the paper's rig: NES set 1 and set 3, the optimised NES, TMD and NLTVA, under the
    open-loop drive, a stiff PI speed loop and an impedance (soft-torque) loop, each scored on one set-point
    scale (drillnes.compare): criteria 1-3, globally stable range, worst stick fraction, start-up torques."""
    from . import compare, design

    if budget < 0:
        raise CliError(f"--budget must be >= 0, got {budget}")
    if n_set_points < 2:
        raise CliError(f"--set-points must be >= 2, got {n_set_points}")
    if n_robust < 0:
        raise CliError(f"--robustness must be >= 0, got {n_robust}")
    plot, out = _output_path(plot, "--plot"), _output_path(out, "--out", JSON)
    diagrams = _output_path(diagrams, "--diagrams", FIGURE)
    if model is not None:
        from .io import load_well

        if not (math.isfinite(t_end) and t_end > 0):
            raise CliError(f"--t-end must be > 0, got {t_end}")
        _model(None, model)  # a missing or malformed file fails here, with its own message
        well = load_well(model)
        if well is None:
            raise CliError(
                f"{model} is not a [well] model: compare-absorbers --model takes a well file or preset "
                f"({', '.join(WELL_PRESETS)})"
            )
        res = compare.well_comparison(
            _lumped(well, element_length), None, n_set_points, t_end, **_execution(workers, scheduler)
        )
        if out is not None:
            design.save_json(_jsonable(res), out)
        if plot is not None:
            from . import plots

            plots.save(plots.speed_range_figure({"set_points": res["set_points"], "rows": res["contenders"]}), plot)
        if as_json:
            _print_json(res)
            return
        rpm = 60 / (2 * math.pi)
        typer.echo(f"{'contender':34s} {'stick-free':>10s} {'string':>9s} {'drive':>9s} {'power':>9s}")
        typer.echo(f"{'':34s} {'[rpm]':>10s} {'[kN m]':>9s} {'[kN m]':>9s} {'[kW]':>9s}")
        for r in res["contenders"]:
            typer.echo(
                f"{r['name']:34s} {rpm * r['stick_free_range']:10.1f} {r['peak_string_torque'] / 1e3:9.2f} "
                f"{r['peak_drive_torque'] / 1e3:9.2f} {r['peak_drive_power'] / 1e3:9.1f}"
            )
        return
    res = compare.compare_absorbers(budget, seed, n_set_points, n_robust, **_execution(workers, scheduler))
    figures = res.pop("diagrams")
    if out is not None:
        design.save_json(_jsonable(res), out)
    if plot is not None or diagrams is not None:
        from . import plots

        if plot is not None:
            plots.save(plots.stick_fraction_figure(res), plot)
        if diagrams is not None:
            plots.save(plots.drive_law_diagrams(figures), diagrams)
    if as_json:
        _print_json(
            {
                "contenders": res["contenders"],
                "scale": res["scale"],
                "set_points": res["set_points"],
                "budget": budget,
                "seed": seed,
                "settings": res["settings"],
            }
        )
        return
    typer.echo(
        f"{'contender':30s} {'mass':>6s} {'crit. 1':>8s} {'crit. 2':>8s} {'crit. 3':>8s} "
        f"{'stable':>7s} {'stuck':>6s} {'string':>7s} {'drive':>7s} {'power':>7s}"
    )
    typer.echo(
        f"{'':30s} {'[%]':>6s} {'[%]':>8s} {'[%]':>8s} {'[%]':>8s} {'[rad/s]':>7s} {'[%]':>6s} "
        f"{'[N m]':>7s} {'[N m]':>7s} {'[W]':>7s}"
    )
    for r in res["contenders"]:
        typer.echo(
            f"{r['name']:30s} {100 * r['mass_ratio']:6.2f} {r['criterion1']:8.2f} {r['criterion2']:8.2f} "
            f"{r['criterion3']:8.2f} {r['stable_range']:7.3f} {100 * r['worst_stick_fraction']:6.1f} "
            f"{r['peak_string_torque']:7.3f} {r['peak_drive_torque']:7.3f} {r['peak_drive_power']:7.2f}"
        )
    robust = [r for r in res["contenders"] if "robustness" in r]
    if robust:
        n = robust[0]["robustness"]["n"]
        typer.echo(f"friction Monte Carlo ({n} draws, 5 % relative spread), criterion 3 and stable range, min / mean:")
        for r in robust:
            rb = r["robustness"]
            typer.echo(
                f"  {r['name']:30s} {rb['criterion3']['min']:6.2f} / {rb['criterion3']['mean']:6.2f} %   "
                f"{rb['stable_range']['min']:.3f} / {rb['stable_range']['mean']:.3f} rad/s"
            )


@app.command()
@_errors
def tmd(
    nes: DesignNesOption = None,
    model: ModelOption = None,
    u_tune: float | None = typer.Option(
        None,
        "--u-tune",
        help=f"drive value whose limit-cycle frequency the TMD is tuned to: a voltage [V], {U_HELP}",
        show_default="2 V; a chain: its file's drive value",
    ),
    as_json: JsonOption = False,
) -> None:
    """Compare an NES (a chain's absorbers) with linear tuned mass dampers of the same inertia, dashpot and node
    (Table 8 criteria)."""
    from . import design

    m = _model(nes, model, default_nes=DESIGN_NES)
    if not m.absorbers:
        raise CliError(f"tmd needs an {m.names.absorber} to compare with (--nes) or a model file with absorbers")
    if u_tune is not None and m.drive.kind == "voltage":
        u_tune = _voltage(u_tune, "--u-tune")
    elif u_tune is not None and not math.isfinite(u_tune):
        raise CliError(f"--u-tune must be finite, got {u_tune}")
    with progress.task("tmd: tuning the TMD to the limit cycle"):
        tuned, period = design.tuned_absorbers(m, u_tune)
    with progress.task("tmd: Table 8's criteria of the NES and of the TMD", total=2) as steps:
        a = design.score_system(m)
        steps.advance()
        b = design.score_system(tuned)
        steps.advance()
    keys = ("criterion1", "criterion2", "criterion3", "globally_stable_range")
    result: dict[str, Any] = {
        "u_tune": m.drive_value if u_tune is None else u_tune,
        "limit_cycle_period": period,
        "tmd_k_lin": [ab.k_lin for ab in tuned.absorbers],
        "nes": {k: a[k] for k in keys},
        "tmd": {k: b[k] for k in keys},
    }
    if as_json:
        _print_json(result)
    else:
        k_lin = result["tmd_k_lin"]
        what = _absorber_label(m, nes, model)
        typer.echo(f"{what} against tuned mass dampers of the same inertia")
        typer.echo(
            f"TMD: k_lin = {np.array2string(np.asarray(k_lin), precision=5)} N m/rad (tuned to the limit "
            f"cycle of period {period:.5g} s at {result['u_tune']:g})"
        )
        for name in ("nes", "tmd"):
            r = result[name]
            typer.echo(
                f"{name.upper():>4}: criteria {r['criterion1']:.2f} / {r['criterion2']:.2f} / "
                f"{r['criterion3']:.2f} %, globally stable over {r['globally_stable_range']:.4g}"
            )


@app.command()
@_errors
def reproduce(
    quick: bool = typer.Option(False, "--quick", help="coarser grids, about 5 minutes on 2 cores"),
    out: Path = typer.Option(Path("report"), "--out", help="directory for index.html, figures, results.json"),
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
) -> None:
    """Regenerate every figure and table of the paper into DIR/index.html, beside the paper's values: the paper's
    rig, with no model file (a chain or a well: the other commands' --model)."""
    from .report import check_report_directory
    from .report import reproduce as run

    check_report_directory(out)
    _hold(out, "--out")
    scheduler = _execution(workers, scheduler)["scheduler"]
    _on_interrupt(f"rerun the same command to continue: finished stages are cached in {str(out / 'cache')!r}")
    res = run(out, "quick" if quick else "full", workers, scheduler)
    typer.echo(f"report written to {out / 'index.html'} in {res['wall_s']:.1f} s")
    for key, vals in res.get("table8", {}).items():
        typer.echo(f"Table 8 {key}: " + ", ".join(f"{k} {v:.2f} %" for k, v in vals.items()))
    if res["failed_stages"]:
        for name, err in res["failed_stages"].items():
            typer.echo(f"drillnes: error: stage {name!r} failed: {err}", err=True)
        raise typer.Exit(1)


@app.command()
@_errors
def friction(
    model: ModelOption = None,
    plot: Path = typer.Option(Path("friction.png"), "--plot", help="figure to write"),
) -> None:
    """Plot the friction laws of the top's and the bit's contacts (the paper's rig: its upper and lower disc, Figs
    5 and 6)."""
    from . import plots

    m = _model(None, model)
    plot = _output_path(plot, "--plot")
    plots.save(plots.friction_curves(m), plot)
    typer.echo(f"figure written to {plot}")


@app.command()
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


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())  # type: ignore[func-returns-value]  # main() returns None: sys.exit(None) exits with 0

"""What the commands share: their error handling (one line on stderr, exit code 2), the model of --nes and
--model, the drive value of --u, the checks of output paths and of memory, the options several commands take,
the head of their JSON and its printing."""

from __future__ import annotations

import contextlib
import functools
import inspect
import json
import math
import os
import warnings
from collections.abc import Callable
from concurrent.futures.process import BrokenProcessPool
from contextvars import ContextVar
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, NoReturn, ParamSpec, TypeVar, overload

import numpy as np
import typer

from .. import interrupts, progress
from ..checks import U_RANGE, check_voltage
from ..errors import ParameterError, SetupError, ShootingError, TruncatedBranchError
from ..integrate import IntegrationError, trajectory_memory
from ..memory import check_memory
from ..physics import WELL_PRESETS, Chain
from ..physics.presets import NES_PRESETS, nes_from_spec, preset

if TYPE_CHECKING:
    from typing import TextIO

    from ..batch import BatchSettings

_P = ParamSpec("_P")
_R = TypeVar("_R")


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
                from ..batch import CheckpointWarning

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
    from ..io import load_model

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


def _drive_value(m: Chain, drive_value: float | None) -> float:
    """The drive parameter a run is made at: --u (a voltage) for a voltage drive; the model's own value (2 V on
    the paper's rig) when --u is not given."""
    if drive_value is None:
        return m.drive_value
    if m.drive.kind != "voltage":
        raise CliError(
            f"--u sets a voltage drive; this model's drive is {m.drive.kind}: set {m.drive_path} in its model file"
        )
    return _voltage(drive_value)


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
    from ..io import check_target, require_zarr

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
    from ..io import hold_target

    held = _held_outputs.get()
    if held is None:
        return
    stack, paths = held
    key = path.resolve()
    if key in paths:
        raise CliError(f"{what}: {str(path)!r} is named for two outputs")
    stack.enter_context(hold_target(path, what))
    paths.add(key)


def _voltage(drive_value: float, what: str = "--u") -> float:
    """A voltage option, within the range every command accepts (:data:`drillnes.checks.U_RANGE`)."""
    return check_voltage(drive_value, what)


def _execution(workers: int | None, scheduler: str | None) -> dict[str, Any]:
    """Check --workers and the Dask scheduler (--scheduler or DRILLNES_SCHEDULER: well formed, the distributed
    package installed, the scheduler reachable) before any work; the execution keywords of the library."""
    from ..pools import check_scheduler, require_distributed, scheduler_address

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
WorkersOption = Annotated[
    int | None, typer.Option("--workers", help="local worker processes", show_default="all cores")
]
SchedulerOption = Annotated[
    str | None,
    typer.Option(
        "--scheduler", help="Dask scheduler tcp://HOST:PORT", show_default="$DRILLNES_SCHEDULER, else local workers"
    ),
]


def _model_head(m: Chain, drive_value: float) -> dict[str, Any]:
    """What every command's JSON says of its model: the drive, its parameter's path, unit and value (named as
    the model names it), the nodes, the bit's node and the absorbers."""
    return {
        "drive": m.drive.kind,
        "drive_parameter": m.drive_path,
        "drive_unit": m.drive_unit,
        m.drive_label: drive_value,
        "n_nodes": m.n_nodes,
        "bit_node": m.bit_node,
        "absorbers": len(m.absorbers),
        "absorber_parameters": m.absorber_parameters() or None,
    }


def _model_title(m: Chain) -> str:
    """A model in a few words: its preset's title, or its nodes and drive."""
    return m.names.title or f"{m.n_nodes}-node chain, {m.drive.kind} drive"

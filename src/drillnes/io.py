"""Files: model TOML (``[drillstring]`` and optional ``[nes]`` tables) and trajectories as netCDF.

Every netCDF file carries all model parameters and solver settings as attributes, so a result can be
traced back to what made it.
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
import tomllib
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import xarray as xr

from . import __version__
from .integrate import Trajectory
from .model import Model, ParameterError, SetupError
from .physics import Chain
from .physics.chain import chain_from_dict

if TYPE_CHECKING:
    from .continuation import Diagram
    from .physics.well import Well
    from .steady import SteadyState


def load_model(path: str | os.PathLike[str]) -> Model | Chain:
    """Read a model TOML file: the paper's rig (``[drillstring]``, ``[nes]``; any drill-string key left out keeps
    its Table 2 value), a general chain (``[drive]``, ``[[node]]``, ``[[spring]]``, ``[[absorber]]``; see
    drillnes.physics.chain), or a well (``[well]``, drillnes.physics.well), lumped into its chain. A chain that
    is the paper's rig is returned as its Model, so both file formats give the same results. A name of
    drillnes.physics.WELL_PRESETS (``wellB``) that is not a file loads the packaged preset."""
    from .physics.well import WELL_PRESETS, preset_path, well_from_dict

    path = Path(path)
    if not path.exists() and str(path) in WELL_PRESETS:
        path = cast(Path, preset_path(str(path)))  # a Traversable; the code needs only read_text and str
    try:
        text = path.read_text()
    except OSError as exc:
        raise ParameterError(f"cannot read model file {str(path)!r}: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"malformed TOML in {str(path)!r}: {exc}") from None
    if isinstance(data, dict) and "well" in data:
        if set(data) != {"well"}:
            raise ParameterError(f"{str(path)!r}: a well model file holds one [well] table and its sub-tables")
        return well_from_dict(data["well"]).chain()
    if isinstance(data, dict) and ("drive" in data or "node" in data):
        chain = chain_from_dict(data)
        return chain.to_model() or chain
    return Model.from_dict(data)


def load_well(path: str | os.PathLike[str]) -> Well | None:
    """The :class:`drillnes.physics.Well` of a ``[well]`` model file or preset name, or None for other models."""
    from .physics.well import WELL_PRESETS, preset_path, well_from_dict

    path = Path(path)
    if not path.exists() and str(path) in WELL_PRESETS:
        path = cast(Path, preset_path(str(path)))  # a Traversable; the code needs only read_text and str
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError):
        return None
    return well_from_dict(data["well"]) if isinstance(data, dict) and set(data) == {"well"} else None


def _fmt(v: float) -> str:
    return repr(float(v)) if math.isfinite(v) else str(v)


def model_to_toml(model: Model) -> str:
    lines = ["[drillstring]"]
    lines += [f"{k} = {_fmt(v)}" for k, v in model.to_dict()["drillstring"].items()]
    if model.nes is not None:
        lines += ["", "[nes]"] + [f"{k} = {_fmt(v)}" for k, v in model.to_dict()["nes"].items()]
    return "\n".join(lines) + "\n"


def save_model(model: Model, path: str | os.PathLike[str]) -> None:
    atomic_write_text(Path(path), model_to_toml(model))


def current_umask() -> int:
    """The process's file-creation mask (read without changing it where /proc allows)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def default_mode(directory: bool = False) -> int:
    """Permissions of a new file (or directory) under the user's umask, as open() or mkdir() would give."""
    return (0o777 if directory else 0o666) & ~current_umask()


def atomic_write_with(path: Path, write: Callable[[str], object]) -> None:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it: a failure (or an interruption)
    leaves nothing. The file gets the user's umask like any new file (``mkstemp`` alone would make it 0600)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent if str(path.parent) else ".", prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, default_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    """Write text atomically."""
    atomic_write_with(Path(path), lambda tmp: Path(tmp).write_text(text))


def history_line(argv: Iterable[object] | None = None) -> str:
    """A CF ``history`` entry: the UTC time and the command line that made the file."""
    import datetime
    import shlex
    import sys

    argv = sys.argv[1:] if argv is None else argv
    now = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    return f"{now}: drillnes {shlex.join(str(a) for a in argv)}"


def write_netcdf(ds: xr.Dataset, path: str | os.PathLike[str], history: str | None = None) -> None:
    """Write a dataset atomically with h5netcdf; ``history`` (a :func:`history_line`) is appended to the CF
    ``history`` attribute."""
    if history is not None:
        ds = ds.copy()
        ds.attrs["history"] = "\n".join(filter(None, [ds.attrs.get("history"), history]))
    atomic_write_with(Path(path), lambda tmp: ds.to_netcdf(tmp, engine="h5netcdf"))


def require_zarr() -> None:
    """Raise a SetupError naming the extra to install when the optional zarr package is missing."""
    try:
        import zarr  # noqa: F401
    except ImportError:
        raise SetupError("writing .zarr needs the zarr package: pip install 'drillnes[zarr]'") from None


def write_dataset(ds: xr.Dataset, path: str | os.PathLike[str], history: str | None = None) -> None:
    """Write netCDF, or zarr when the path ends in ``.zarr`` (large grids; needs the ``zarr`` package)."""
    path = Path(path)
    if path.suffix != ".zarr":
        write_netcdf(ds, path, history)
        return
    if history is not None:
        ds = ds.copy()
        ds.attrs["history"] = "\n".join(filter(None, [ds.attrs.get("history"), history]))
    with zarr_store_in_place(path) as store:
        to_zarr(ds, store, mode="w")


def to_zarr(ds: xr.Dataset, store: Path, **options: Any) -> None:
    """``ds.to_zarr(store, **options)``, without zarr 3's note that consolidated metadata (which xarray wants)
    is an extension."""
    import warnings

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Consolidated metadata", category=UserWarning)
        ds.to_zarr(store, **options)


@contextlib.contextmanager
def zarr_store_in_place(path: Path) -> Iterator[Path]:
    """A temporary zarr store beside ``path`` to write; once the block ends without an exception it replaces
    ``path`` (two renames: an old store at ``path`` stays until the new one is in place), otherwise it is
    removed and ``path`` is untouched."""
    require_zarr()
    import shutil

    tmp = Path(tempfile.mkdtemp(dir=path.parent if str(path.parent) else ".", prefix=f".{path.name}."))
    try:
        yield tmp / "store.zarr"
        os.chmod(tmp / "store.zarr", default_mode(directory=True))
        previous = tmp / "previous.zarr"
        if path.exists():
            os.replace(path, previous)  # kept until the new store is in place (two renames, no copy)
        try:
            os.replace(tmp / "store.zarr", path)
        except BaseException:
            if previous.exists() and not path.exists():
                os.replace(previous, path)  # an interruption between the renames: the old output comes back
            raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def trajectory_dataset(traj: Trajectory, steady: SteadyState | None = None) -> xr.Dataset:
    """A trajectory as an ``xarray.Dataset`` (:meth:`Trajectory.to_xarray`), with the steady state's
    classification as ``steady_*`` attributes when given."""
    ds = traj.to_xarray()
    if steady is not None:
        for k, v in steady.to_dict().items():
            if k != "settings":
                ds.attrs[f"steady_{k}"] = "none" if v is None else v
    return ds


def diagram_dataset(diagram: Diagram) -> xr.Dataset:
    """A bifurcation diagram as an ``xarray.Dataset``: all branch points along one ``point`` dimension with
    their branch number and kind, special points along ``special``, model and settings as attributes."""
    param = diagram.problem.param
    rows: dict[str, list[Any]] = {
        "branch": [],
        "kind": [],
        "param": [],
        "wl_max": [],
        "wl_min": [],
        "period": [],
        "stable": [],
    }
    eqa = diagram.equilibria.arrays()
    for i in range(eqa["param"].size):
        for k, v in (
            ("branch", 0),
            ("kind", "equilibrium"),
            ("param", eqa["param"][i]),
            ("wl_max", eqa["wl"][i]),
            ("wl_min", eqa["wl"][i]),
            ("period", np.nan),
            ("stable", eqa["stable"][i]),
        ):
            rows[k].append(v)
    for j, b in enumerate(diagram.periodic, start=1):
        a = b.arrays()
        for i in range(a["param"].size):
            for k, v in (
                ("branch", j),
                ("kind", "periodic"),
                ("param", a["param"][i]),
                ("wl_max", a["wl_max"][i]),
                ("wl_min", a["wl_min"][i]),
                ("period", a["period"][i]),
                ("stable", a["stable"][i]),
            ):
                rows[k].append(v)
    described = {
        "branch": {"long_name": "branch number (0: the equilibria)"},
        "kind": {"long_name": "branch kind"},
        "wl_max": {"long_name": "largest bit speed on the orbit (the equilibrium's speed)", "units": "rad/s"},
        "wl_min": {"long_name": "smallest bit speed on the orbit (the equilibrium's speed)", "units": "rad/s"},
        "period": {"long_name": "period of the orbit", "units": "s"},
    }
    data = {k: ("point", np.asarray(v), described.get(k, {})) for k, v in rows.items()}
    param_attrs = {"long_name": f"continuation parameter {param}", **({"units": "V"} if param == "u" else {})}
    data["param"] = ("point", np.asarray(rows["param"], float), param_attrs)
    data["stable"] = ("point", np.asarray(rows["stable"], dtype=np.int8), {"long_name": "stable (1) or not (0)"})
    data["special_type"] = ("special", np.array([p["type"] for p in diagram.points]), {"long_name": "special point"})
    data["special_param"] = (
        "special",
        np.array([float(p[param]) for p in diagram.points]),
        {**param_attrs, "long_name": f"{param} at the special point"},
    )
    data["special_wl"] = (
        "special",
        np.array([float(p.get("omega", p.get("wl_max", np.nan))) for p in diagram.points]),
        {"long_name": "bit speed at the special point (the equilibrium's, or the orbit's largest)", "units": "rad/s"},
    )
    attrs: dict[str, Any] = {f"model_{k}": v for k, v in diagram.problem.model.attrs().items()}
    attrs.update({f"continuation_{k}": v for k, v in diagram.settings.attrs().items()})
    attrs.update(
        {
            "param": param,
            "u_c_fixed": diagram.problem.u_c,
            "range": list(diagram.lam_range),
            "drillnes_version": __version__,
        }
    )
    return xr.Dataset(data, attrs=attrs)

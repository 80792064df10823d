"""``drillnes reproduce``: every figure and table of the paper, computed again, into an HTML report.

Each stage computes its results through the library (simulations, continuation, basins, wavelets, criteria),
draws its figures and returns the rows of its tables. Every caption that states a result is written from the
results of this run: if a number changes, the sentence changes with it, and a claim the results do not support
is not made.

Results are cached in ``OUT/cache`` under a key made of the stage, its inputs (the models among them), the
profile, a hash of drillnes's own source and the versions of the numerical libraries, so a rerun reuses only
what the same code computed from the same inputs. An entry that cannot be read is computed again, with a
warning. A stage that fails is marked in the report with its error; the others are kept, and
:func:`reproduce` reports the failure (``results["failed_stages"]``) so the command exits non-zero.
"""

from __future__ import annotations

import functools
import hashlib
import html
import json
import os
import pickle
import platform
import shlex
import sys
import time
import warnings
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from . import paper, plots, progress
from .batch import BatchSettings, basin_grid, periodic_range, sweep
from .continuation import ContinuationSettings, Problem, extended_diagram
from .energy import energy_budget
from .equilibria import equilibrium, stuck_voltage
from .integrate import SolverSettings, simulate
from .io import atomic_write_text, atomic_write_with
from .model import NES, NES_PRESETS, Model, ParameterError, preset
from .pools import parallel_map
from .steady import classify
from .study import CRITERION2_RANGE, CRITERION3_RANGE, DIAGRAM_RANGE, DIAGRAM_SEEDS, criterion3, linear_criteria
from .version import __version__
from .wavelet import analyse

if TYPE_CHECKING:
    import xarray as xr
    from matplotlib.figure import Figure

    from .continuation import Diagram
    from .design import DesignScore
    from .steady import SteadyState

T = TypeVar("T")


@dataclass(frozen=True, kw_only=True)
class Profile:
    """How finely ``reproduce`` computes each stage; the report states it."""

    name: str
    basin_grid: int  # N x N grid of Figs. 13, 14
    basin_t_end: float  # s per basin trajectory
    max_points: int  # per continuation branch
    study_brute_force: bool  # confirm Tables 4-6 by sweeps
    sweep_step: float  # V, brute-force sweep spacing
    opt_budget: int  # designs in the optimisation (beyond the paper)
    robust_n: int  # friction Monte Carlo samples
    pareto_free: bool = False  # also the unconstrained Pareto front over all mass ratios
    well_element_length: float = 100.0  # m, the lumping of Well B in "A real well"
    well_set_points: int = 6  # set points across 10-200 rpm
    well_t_end: float = 80.0  # s per run from rest
    well_budget: int = 4  # absorber designs searched
    compare_budget: int = 3  # designs searched for each optimised NES, TMD and NLTVA
    compare_set_points: int = 6  # set points of the stick-fraction sweep
    compare_robust_n: int = 0  # friction draws for the best contender of each kind


#: Settings of the design section (beyond the paper), stated in its caption.
DESIGN_SEED = 1
DESIGN_MAX_MASS_RATIO = 0.05  # J_add / J_tot, the paper's 5 %
ROBUST_REL_STD = 0.05  # relative standard deviation of the friction parameters
ROBUST_SEED = 2
ROBUST_DROP_PP = 5.0  # a sample "loses" criterion 3 when it drops by more than this

PROFILES = {
    "full": Profile(
        name="full",
        basin_grid=100,
        basin_t_end=300.0,
        max_points=2000,
        study_brute_force=True,
        sweep_step=0.1,
        opt_budget=200,
        robust_n=20,
        pareto_free=True,
        well_element_length=50.0,
        well_set_points=12,
        well_t_end=120.0,
        well_budget=12,
        compare_budget=24,
        compare_set_points=12,
        compare_robust_n=8,
    ),
    "quick": Profile(
        name="quick",
        basin_grid=30,
        basin_t_end=200.0,
        max_points=600,
        study_brute_force=False,
        sweep_step=0.2,
        opt_budget=120,
        robust_n=6,
    ),
    "test": Profile(
        name="test",
        basin_grid=8,
        basin_t_end=150.0,
        max_points=600,
        study_brute_force=False,
        sweep_step=0.5,
        opt_budget=4,
        robust_n=2,
        pareto_free=False,
        well_element_length=250.0,
        well_set_points=3,
        well_t_end=40.0,
        well_budget=2,
        compare_budget=0,
        compare_set_points=3,
        compare_robust_n=0,
    ),
}


@functools.lru_cache(maxsize=1)
def source_hash() -> str:
    """SHA-256 of drillnes's own source files: any edit of the code invalidates every cached result."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _library_versions() -> dict[str, str]:
    import numba
    import scipy

    return {
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "python": platform.python_version(),
    }


#: The file that marks a report's stage cache (and so its directory) as drillnes'.
CACHE_MARKER = "manifest.json"


class Cache:
    """Stage results keyed by everything that could change them (see the module docstring)."""

    def __init__(self, directory: Path, profile: Profile) -> None:
        self.dir = directory / "cache"
        self.dir.mkdir(parents=True, exist_ok=True)
        marker = self.dir / CACHE_MARKER
        if not marker.exists():  # says the report directory is drillnes' own before the report is written
            atomic_write_text(marker, json.dumps({"drillnes_version": __version__, "what": "a report's stage cache"}))
        self.profile = profile
        self.hits: list[str] = []
        self.recomputed_unreadable: list[str] = []
        self._code = {"source": source_hash(), "drillnes": __version__, **_library_versions()}

    def key(self, stage: str, inputs: dict[str, Any]) -> str:
        blob = json.dumps(
            {"stage": stage, "inputs": inputs, "profile": asdict(self.profile), "code": self._code},
            sort_keys=True,
            default=str,
        )
        return hashlib.sha256(blob.encode()).hexdigest()[:20]

    def _path(self, stage: str, inputs: dict[str, Any]) -> Path:
        return self.dir / f"{stage}-{self.key(stage, inputs)}.pkl"

    def lookup(self, stage: str, inputs: dict[str, Any]) -> tuple[bool, Any]:
        """(True, value) for a stored, readable entry; (False, None) otherwise (an unreadable one is reported)."""
        path = self._path(stage, inputs)
        if not path.exists():
            return False, None
        try:
            with open(path, "rb") as fh:
                value = pickle.load(fh)
        except Exception as exc:  # a corrupt, truncated or outdated pickle: compute it again
            warnings.warn(
                f"cache entry {path.name} cannot be read ({type(exc).__name__}: {exc}); computing it again",
                RuntimeWarning,
                stacklevel=3,
            )
            self.recomputed_unreadable.append(stage)
            return False, None
        self.hits.append(stage)
        return True, value

    def store(self, stage: str, inputs: dict[str, Any], value: object) -> None:
        atomic_write_with(self._path(stage, inputs), lambda tmp: Path(tmp).write_bytes(pickle.dumps(value)))

    def get(self, stage: str, inputs: dict[str, Any], compute: Callable[..., T]) -> T:
        value: T
        hit, value = self.lookup(stage, inputs)
        if not hit:
            value = compute()
            self.store(stage, inputs, value)
        return value


@dataclass
class Section:
    title: str
    images: list[str] = field(default_factory=list)
    caption: str = ""
    table: tuple[list[str], list[list[str]]] | None = None  # (headers, rows)
    error: str | None = None  # the stage failed with this error


class StageSkipped(RuntimeError):
    """A stage could not run because a stage it needs failed."""


def _nes_models() -> dict[str, Model]:
    return {"none": preset(), "set1": preset(nes="set1"), "set2": preset(nes="set2"), "set3": preset(nes="set3")}


def describe(steady: SteadyState) -> str:
    """One phrase for a classified steady state (:class:`drillnes.steady.SteadyState`)."""
    if steady.kind == "equilibrium":
        return (
            "an equilibrium with the lower disc stuck"
            if abs(steady.wl_max) < 1e-9
            else f"an equilibrium at omega_l = {steady.wl_max:.4g} rad/s"
        )
    if steady.kind == "periodic":
        kind = "stick-slip" if steady.stick_fraction > 0 else "slip-only"
        mult = "" if steady.multiplicity == 1 else f"period-{steady.multiplicity} "
        stuck = f", lower disc stuck {100 * steady.stick_fraction:.1f} % of it" if steady.stick_fraction > 0 else ""
        return (
            f"a {mult}{kind} limit cycle (period {steady.period:.4f} s, omega_l up to {steady.wl_max:.3f} rad/s{stuck})"
        )
    if steady.kind == "complex":
        return "bounded motion whose Poincare section never repeats (quasi-periodic or chaotic)"
    return "a transient that has not settled by the end of the run"


def _save_figure(fig: Figure, path: Path) -> None:
    """A figure of the report, in its directory (checked whole by :func:`check_report_directory`)."""
    plots.save(fig, path, in_own_directory=True)


def check_report_directory(out: Path) -> None:
    """Refuse (ParameterError) a report directory that is a file, or that holds anything while it is not a report
    drillnes wrote (its ``results.json``, ``index.html`` or the marker of its stage cache, recognised by
    :func:`drillnes.io.written_by_drillnes`): a report replaces its own files only."""
    from .io import written_by_drillnes

    if not out.resolve().parent.is_dir():
        raise ParameterError(f"report directory: {str(out.resolve().parent)!r} does not exist")
    if out.exists() and not out.is_dir():
        raise ParameterError(f"report directory: {str(out)!r} is a file, not a directory")
    if not out.exists() or not any(out.iterdir()):
        return
    if not any(written_by_drillnes(out / name) for name in ("results.json", "index.html", f"cache/{CACHE_MARKER}")):
        raise ParameterError(
            f"report directory: {str(out)!r} holds files that are not a drillnes report; name a new or empty directory"
        )


def reproduce(
    out_dir: str | os.PathLike[str], profile: str = "full", workers: int | None = None, scheduler: str | None = None
) -> dict[str, Any]:
    """Run every stage, write the figures, ``index.html`` and ``results.json`` into ``out_dir``.

    A stage that raises is recorded in ``results["failed_stages"]`` (stage name -> error) and marked in the
    report; stages that need its results are skipped and marked too. Interrupts are not caught."""
    prof = PROFILES[profile]
    out = Path(out_dir)
    check_report_directory(out)
    out.mkdir(parents=True, exist_ok=True)
    cache = Cache(out, prof)
    execution: dict[str, Any] = {"workers": workers, "scheduler": scheduler}
    models = _nes_models()
    cont = ContinuationSettings(max_points=prof.max_points)
    timings: dict[str, float] = {}
    failed: dict[str, str] = {}
    sections: list[Section] = []
    results: dict[str, Any] = {"profile": profile, "drillnes_version": __version__, "source_hash": source_hash()}
    t_start = time.perf_counter()
    stage_names = [
        "Figs. 5-6: friction laws",
        "Figs. 9 and 11: time series",
        "Figs. 8 and 12: bifurcation diagrams",
        "Figs. 13 and 14: basins of attraction",
        "Figs. 15 and 16: wavelets and energy",
        "Tables 4-6: parametric study",
        "Table 8: quantitative assessment",
        "Beyond the paper: NES design",
        "A real well",
        "Passive against active",
    ]
    overall = progress.task("drillnes reproduce: stages", total=len(stage_names))
    overall.__enter__()

    def stage(name: str, title: str, needs: tuple[str, ...] = ()) -> Callable[[Callable[[], None]], None]:
        def wrap(fn: Callable[[], None]) -> None:
            t = time.perf_counter()
            try:
                with progress.task(f"stage {name}"):  # says "failed" or "interrupted" when the stage raises
                    missing = [n for n in needs if n in failed]
                    if missing:
                        raise StageSkipped(
                            f"skipped: it needs the results of the failed stage {', '.join(repr(m) for m in missing)}"
                        )
                    fn()
            except KeyboardInterrupt:
                overall.__exit__(KeyboardInterrupt, None, None)
                raise
            except Exception as exc:
                failed[name] = f"{type(exc).__name__}: {exc}" if not isinstance(exc, StageSkipped) else str(exc)
                sections.append(Section(title, error=failed[name]))
                progress.message(f"stage {name}: {failed[name]}")
            timings[name] = time.perf_counter() - t
            overall.advance()

        return wrap

    @stage(stage_names[0], "Figs. 5 and 6: friction laws")
    def _() -> None:
        _save_figure(plots.friction_curves(preset()), out / "fig05_06.png")
        sections.append(
            Section(
                "Figs. 5 and 6: friction laws",
                ["fig05_06.png"],
                "Set-valued friction at zero speed (vertical segments), Eqs. (2)-(5), Table 2.",
            )
        )

    @stage(stage_names[1], "Figs. 9 and 11: time series")
    def _() -> None:
        runs = cache.get(
            "timeseries",
            {"u": [2.0, 0.16], "models": [preset().to_dict(), preset(nes="set1").to_dict()]},
            lambda: {
                "lc": simulate(preset(), 2.0, 100.0),
                "eq": simulate(preset(), 0.16, 200.0),
                "no_nes": simulate(preset(), 2.0, 400.0),
                "set1": simulate(preset(nes="set1"), 2.0, 400.0),
            },
        )
        steady = {k: classify(tr) for k, tr in runs.items()}
        results["time_series"] = {
            k: {
                "u_c": float(runs[k].u_c),
                "t_end": float(runs[k].t_final),
                **{f: getattr(s, f) for f in ("kind", "period", "wl_max", "stick_fraction")},
            }
            for k, s in steady.items()
        }
        _save_figure(
            plots.time_series(
                [runs["lc"], runs["eq"]], [f"(a) 2 V: {steady['lc'].kind}", f"(b) 0.16 V: {steady['eq'].kind}"]
            ),
            out / "fig09.png",
        )
        _save_figure(
            plots.time_series(
                [runs["no_nes"], runs["set1"]],
                [f"(a) no NES: {steady['no_nes'].kind}", f"(b) NES set 1: {steady['set1'].kind}"],
            ),
            out / "fig11.png",
        )
        sections.append(
            Section(
                "Fig. 9: 2 V and 0.16 V from rest, without NES",
                ["fig09.png"],
                f"Event-driven integration from rest. Over {runs['lc'].t_final:g} s at 2 V the run "
                f"ends on {describe(steady['lc'])}; over {runs['eq'].t_final:g} s at 0.16 V on "
                f"{describe(steady['eq'])}.",
            )
        )
        caption = (
            f"From rest over 400 s. Without NES the run ends on {describe(steady['no_nes'])}; with NES set 1 "
            f"on {describe(steady['set1'])}."
        )
        set1 = runs["set1"]
        if steady["set1"].kind == "equilibrium":
            late = set1.t >= set1.t_final - 100.0
            a_first, a_last = abs(set1.y[3, late][0]), abs(set1.y[3, late][-1])
            if a_last < a_first:
                caption += (
                    f" The NES twist still creeps towards zero (|alpha_a| from {a_first:.3g} to "
                    f"{a_last:.3g} rad over the last 100 s): the cubic spring has no linear stiffness."
                )
        sections.append(Section("Fig. 11: 2 V without NES and with NES set 1", ["fig11.png"], caption))

    diagrams: dict[str, Diagram] = {}

    @stage(stage_names[2], "Figs. 8 and 12: bifurcation diagrams")
    def _() -> None:
        for key, m in models.items():
            diagrams[key] = cache.get(
                f"diagram_{key}",
                {"model": m.to_dict(), "seeds": DIAGRAM_SEEDS, "range": DIAGRAM_RANGE, "settings": asdict(cont)},
                lambda m=m: complete_diagram(m, cont),
            )
        _save_figure(plots.bifurcation_figure(diagrams["none"], "drill string without NES"), out / "fig08.png")
        _save_figure(plots.fig12(diagrams), out / "fig12.png")
        named, problems = plots.paper_point_names(diagrams["none"])
        rows = [["u_E (end of the stuck set e1)", "-", f"{stuck_voltage(preset()):.4f}", ""]]
        for name, what in (
            ("B", "u_h1, lower Hopf point"),
            ("C", "u_h2, upper Hopf point"),
            ("D", "lower discontinuous fold"),
            ("E", "upper discontinuous fold"),
        ):
            p = named.get(name)
            published = paper.FIG8_POINTS.get(name)
            label = f"{name} ({what}" + (f", {p['criticality']}" if p is not None and "criticality" in p else "") + ")"
            rows.append(
                [
                    label,
                    "-" if published is None else f"{published:g}",
                    "not found" if p is None else f"{p['u']:.4f}",
                    _diff(published, p["u"]) if (p is not None and published is not None) else "",
                ]
            )
        results["fig8_points"] = {
            name: (
                None
                if p is None
                else {k: p[k] for k in ("u", "type") if k in p}
                | ({"criticality": p["criticality"]} if "criticality" in p else {})
            )
            for name, p in ((n, named.get(n)) for n in "BCDE")
        }
        results["fig8_label_problems"] = problems
        ends = _branch_ends(diagrams)
        results["branch_ends"] = ends
        caption = (
            "Pseudo-arclength continuation of equilibria and of periodic orbits (shooting with saltation "
            "matrices), switched onto at the Hopf points. Stable solid, unstable dotted; max and min of "
            "omega_l. "
        )
        if not problems:
            caption += (
                fig8_story(diagrams["none"], named)
                or "The points B-E are found, but the periodic branches do not join them as in the paper. "
            )
        else:
            caption += "The paper's points could not all be named: " + "; ".join(problems) + ". "
        caption += _truncation_note(diagrams, "none")
        sections.append(
            Section(
                "Fig. 8: bifurcation diagram without NES",
                ["fig08.png"],
                caption,
                (["point", "paper [V]", "drillnes [V]", "difference"], rows),
            )
        )
        counts = {key: _special_counts(d) for key, d in diagrams.items() if key != "none"}
        results["fig12_special_points"] = counts
        desc = "; ".join(
            f"set {key[-1]}: "
            + (
                ", ".join(f"{n} {t.replace('_', ' ')}{'s' if n != 1 else ''}" for t, n in c.items())
                or "no special points on the periodic branches"
            )
            for key, c in counts.items()
        )
        sections.append(
            Section(
                "Fig. 12: bifurcation diagrams with NES sets 1-3",
                ["fig12.png"],
                f"Special points found on the periodic branches: {desc}. "
                + " ".join(_truncation_note(diagrams, k) for k in ("set1", "set2", "set3")).strip(),
            )
        )

    basins: dict[tuple[float, str], xr.Dataset] = {}

    @stage(stage_names[3], "Figs. 13 and 14: basins of attraction")
    def _() -> None:
        bs = BatchSettings(t_end=prof.basin_t_end, tail=min(75.0, 0.25 * prof.basin_t_end))
        shape = (prof.basin_grid, prof.basin_grid)
        figures: dict[float, tuple[tuple[str, ...], str]] = {}
        keys: tuple[str, ...]
        for u, keys, fig in (
            (2.0, ("none", "set1", "set2", "set3"), "fig13.png"),
            (1.65, ("none", "set1", "set3"), "fig14.png"),
        ):
            dss: list[tuple[xr.Dataset, str]] = []
            for key in keys:
                m = models[key]
                ds = cache.get(
                    f"basin_{u}_{key}",
                    {"model": m.to_dict(), "u": u, "shape": shape, "settings": bs.attrs()},
                    lambda m=m, u=u: basin_grid(m, u, shape, settings=bs, **execution),
                )
                basins[(u, key)] = ds
                dss.append((ds, f"{key}"))
            _save_figure(plots.basin_panels(dss, f"u_c = {u:g} V"), out / fig)
            figures[u] = (keys, fig)
        fractions = {(u, k): json.loads(ds.attrs["fractions"]) for (u, k), ds in basins.items()}
        rows = [
            [f"{u:g}", key]
            + [_pct(f.get(kind)) for kind in ("equilibrium", "periodic", "unsettled", "complex", "failed")]
            for (u, key), f in fractions.items()
        ]
        results["basin_fractions"] = {f"{u:g}V_{k}": f for (u, k), f in fractions.items()}
        table = (
            ["u_c [V]", "NES", "equilibrium (95 % CI)", "periodic (95 % CI)", "unsettled", "complex", "failed"],
            rows,
        )
        grid_note = (
            f"Initial (omega_l, alpha) on a {shape[0]} x {shape[1]} grid, other states zero, "
            f"{prof.basin_t_end:g} s per run, steady state judged over the last {bs.tail:g} s; blue "
            "equilibrium, red periodic, grey unsettled (the transient has not ended), purple complex "
            "(bounded, non-repeating Poincare section). "
        )
        for u, title in (
            (2.0, "Fig. 13: basins at 2 V (no NES, sets 1, 2, 3)"),
            (1.65, "Fig. 14: basins at 1.65 V (no NES, sets 1, 3)"),
        ):
            keys, fig = figures[u]
            sentences = []
            for key in keys:
                e = equilibrium(models[key], u)
                sentences.append(
                    f"{'no NES' if key == 'none' else 'NES ' + key}: the equilibrium is locally "
                    f"{'stable' if e.stable else 'unstable'} and attracts "
                    f"{_share(fractions[(u, key)], 'equilibrium')} of the grid, a periodic orbit "
                    f"{_share(fractions[(u, key)], 'periodic')}" + _rest(fractions[(u, key)])
                )
            sections.append(Section(title, [fig], grid_note + "; ".join(sentences) + ".", table if u == 1.65 else None))

    @stage(stage_names[4], "Figs. 15 and 16: wavelets and energy")
    def _() -> None:
        rows: list[list[str]] = []
        captions: dict[str, str] = {}
        for u, key, fig, efig in (
            (2.0, "set1", "fig15.png", "energy15.png"),
            (1.5, "set2", "fig16.png", "energy16.png"),
        ):
            m = models[key]
            tr = cache.get(
                f"wavelet_traj_{u}_{key}",
                {"model": m.to_dict(), "u": u},
                lambda m=m, u=u: simulate(m, u, 400.0, settings=SolverSettings(rtol=1e-11, atol=1e-13)),
            )
            res = analyse(tr)
            b = energy_budget(tr)
            s = classify(tr)
            _save_figure(plots.scalogram_figure(res, f"u_c = {u:g} V, NES {key}"), out / fig)
            _save_figure(plots.energy_figure(b, f"u_c = {u:g} V, NES {key}"), out / efig)
            caps = res["capture_intervals"]
            text = "; ".join(f"{c['ratio']} {c['t_start']:.1f}-{c['t_end']:.1f} s" for c in caps) or "none"
            rows.append(
                [f"{u:g}", key, s.kind, text, f"{100 * b.nes_dissipated_share:.3f} %", f"{b.relative_residual:.1e}"]
            )
            results[f"wavelet_{key}"] = {
                "steady": s.kind,
                "capture_intervals": caps,
                "nes_dissipated_share": b.nes_dissipated_share,
                "balance_residual": b.relative_residual,
            }
            captured = sum(c["t_end"] - c["t_start"] for c in caps)
            locked_to_end = bool(caps) and caps[-1]["t_end"] >= tr.t_final - 0.2 * (tr.t_final - tr.t[0])
            when = (
                ""
                if not caps
                else " until the end of the run"
                if locked_to_end
                else f", during the transient ({captured:.1f} s in all)"
            )
            captions[key] = (
                f"Morlet scalograms and ridges of omega_l and omega_a over 400 s from rest. The run ends "
                f"on {describe(s)}. Resonance captures (frequencies locked, shaded): {text}{when}. The "
                f"NES dashpot dissipates {100 * b.nes_dissipated_share:.3f} % of the motor work; the "
                f"energy balance closes to {b.relative_residual:.1e}."
            )
        table = (
            [
                "u_c [V]",
                "NES",
                "steady state",
                "resonance captures",
                "motor work dissipated by the NES",
                "energy balance residual",
            ],
            rows,
        )
        sections.append(
            Section(
                "Fig. 15: instantaneous frequencies at 2 V, set 1",
                ["fig15.png", "energy15.png"],
                captions["set1"],
                table,
            )
        )
        sections.append(
            Section(
                "Fig. 16: instantaneous frequencies at 1.5 V, set 2", ["fig16.png", "energy16.png"], captions["set2"]
            )
        )

    @stage(stage_names[5], "Tables 4-6: parametric study")
    def _() -> None:
        rows: list[list[str]] = []
        records: list[dict[str, Any]] = []
        u_grid = np.round(np.arange(0.3, 4.2001, prof.sweep_step), 10) if prof.study_brute_force else None
        entries = [(param, e) for param, es in paper.TABLES_4_6.items() for e in es]
        specs: list[dict[str, Any]] = [
            {"param": param, "value": value, "settings": cont, "grid": None if u_grid is None else u_grid.tolist()}
            for param, (value, _, _) in entries
        ]
        inputs = [
            {
                "model": Model(nes=NES_PRESETS["init"]).with_params(**{sp["param"]: sp["value"]}).to_dict(),
                "settings": asdict(sp["settings"]),
                "grid": sp["grid"],
            }
            for sp in specs
        ]
        found = [cache.lookup(f"study_{sp['param']}_{sp['value']}", inp) for sp, inp in zip(specs, inputs)]
        todo = [i for i, (hit, _) in enumerate(found) if not hit]
        with progress.task("Tables 4-6 rows", total=len(entries), completed=len(entries) - len(todo)) as rows_task:
            # Rows are independent: one per worker (each runs its own sweep serially).
            computed = parallel_map(
                table_4_6_row, [specs[i] for i in todo], workers=workers, scheduler=scheduler, task=rows_task
            )
        for i, row in zip(todo, computed):
            cache.store(f"study_{specs[i]['param']}_{specs[i]['value']}", inputs[i], row)
            found[i] = (True, row)
        for (param, (value, share, paper_x)), (_, r) in zip(entries, found):
            xc, xb = r["X_continuation"], r.get("X_brute_force")
            records.append(
                {
                    "param": param,
                    "value": value,
                    "share": share,
                    "X_paper": paper_x,
                    "X_continuation": xc,
                    "X_brute_force": xb,
                    "truncated": r.get("truncated", False),
                    "difference": None if xc is None else xc - paper_x,
                }
            )
            rows.append(
                [
                    param,
                    f"{value:g}",
                    share,
                    f"{paper_x:.1f}",
                    "-" if xc is None else f"{xc:.3f}",
                    "-" if xb is None else f"{xb:.1f}",
                    "-" if xc is None else _diff(paper_x, xc),
                ]
            )
        results["tables_4_6"] = records
        tol = paper.TABLES_4_6_CLOSE_V
        close = [r for r in records if r["difference"] is not None and abs(r["difference"]) <= tol]
        far = [r for r in records if r["difference"] is not None and abs(r["difference"]) > tol]
        none = [r for r in records if r["difference"] is None]
        caption = (
            "X: voltage above which only stable equilibria remain (periodic solutions on [0.3, X] V). "
            "drillnes: upper end of the stable periodic orbits found by continuation"
            + (
                ", and the largest u_c at which a brute-force sweep (up, down, from rest; "
                f"{prof.sweep_step:g} V grid) ends on a periodic orbit"
                if prof.study_brute_force
                else ""
            )
            + f". {len(close)} of {len(records)} rows agree with the paper within {tol:g} V."
        )
        if far:
            caption += (
                " Farther apart: "
                + "; ".join(
                    f"{r['param']} = {r['value']:g} ({r['X_continuation']:.2f} V against {r['X_paper']:.1f} V)"
                    for r in far
                )
                + "."
            )
        if none:
            caption += (
                " Continuation finds no stable cycle at all for "
                + "; ".join(f"{r['param']} = {r['value']:g}" for r in none)
                + "."
            )
        truncated = [r for r in records if r["truncated"]]
        if truncated:
            caption += (
                " Branches stopped at the point limit for "
                + "; ".join(f"{r['param']} = {r['value']:g}" for r in truncated)
                + ": their X is a lower bound."
            )
        sections.append(
            Section(
                "Tables 4-6: one NES parameter varied from Table 3",
                [],
                caption,
                (
                    [
                        "parameter",
                        "value",
                        "multiple / share",
                        "X paper [V]",
                        "X continuation [V]",
                        "X brute force [V]",
                        "difference",
                    ],
                    rows,
                ),
            )
        )

    table8: dict[str, dict[str, float]] = {}

    @stage(stage_names[6], "Table 8: quantitative assessment", needs=(stage_names[2],))
    def _() -> None:
        rows = []
        for key in ("set1", "set3"):
            lin = linear_criteria(models[key])
            c3 = criterion3(models[key], diagrams[key])
            vals = {"criterion1": lin["criterion1"], "criterion2": lin["criterion2"], "criterion3": c3["criterion3"]}
            table8[key] = vals
            for c in ("criterion1", "criterion2", "criterion3"):
                rows.append(
                    [
                        c[-1],
                        key,
                        f"{paper.TABLE8[key][c]:.2f}",
                        f"{vals[c]:.2f}",
                        f"{vals[c] - paper.TABLE8[key][c]:+.2f}",
                    ]
                )
        results["table8"] = table8
        diffs = [abs(table8[k][c] - paper.TABLE8[k][c]) for k in table8 for c in table8[k]]
        worst = max(diffs)
        lo3, hi3 = CRITERION3_RANGE
        caption = (
            "Criteria 1 and 2 from linear stability (where the equilibria change stability), criterion 3 "
            f"from the bifurcation diagrams (share of [{lo3:g}, {hi3:g}] V without stable limit cycles). "
            f"The largest difference from the paper is {worst:.2f} percentage points"
            + (
                f", within {paper.TABLE8_CLOSE_PP:g} pp."
                if worst <= paper.TABLE8_CLOSE_PP
                else f", more than {paper.TABLE8_CLOSE_PP:g} pp."
            )
            + " "
            + _truncation_note(diagrams, "set1")
            + " "
            + _truncation_note(diagrams, "set3")
        )
        sections.append(
            Section(
                "Table 8: quantitative assessment of sets 1 and 3",
                [],
                caption.strip(),
                (["criterion", "set", "paper [%]", "drillnes [%]", "difference [pp]"], rows),
            )
        )

    @stage(
        stage_names[7],
        "Beyond the paper: NES design optimisation, robustness, tuned mass damper",
        needs=(stage_names[2],),
    )
    def _() -> None:
        from . import design

        # The reference designs are scored on the very diagrams of Table 8: one value per quantity.
        set1 = design.evaluate(NES_PRESETS["set1"], diagram=diagrams["set1"])
        set3 = design.evaluate(NES_PRESETS["set3"], diagram=diagrams["set3"])
        opt = cache.get(
            "optimize",
            {
                "budget": prof.opt_budget,
                "seed": DESIGN_SEED,
                "max_mass_ratio": DESIGN_MAX_MASS_RATIO,
                "beat": asdict(set3),
            },
            lambda: design.optimize(
                prof.opt_budget,
                DESIGN_MAX_MASS_RATIO,
                seed=DESIGN_SEED,
                workers=workers,
                scheduler=scheduler,
                beat=set3,
            ),
        )
        refs = {
            "set 1": (set1.mass_ratio, set1.globally_stable_range),
            "set 3": (set3.mass_ratio, set3.globally_stable_range),
        }
        _save_figure(plots.pareto_figure(opt, refs), out / "pareto.png")
        if prof.pareto_free:
            free = cache.get(
                "optimize_free",
                {"budget": prof.opt_budget, "seed": DESIGN_SEED, "max_mass_ratio": DESIGN_MAX_MASS_RATIO},
                lambda: design.optimize(
                    prof.opt_budget, DESIGN_MAX_MASS_RATIO, seed=DESIGN_SEED, workers=workers, scheduler=scheduler
                ),
            )
            _save_figure(plots.pareto_figure(free, refs), out / "pareto_free.png")
            results["pareto_free"] = free["pareto"]

        def row(name: str, s: DesignScore, verified: str = "-") -> list[str]:
            return [
                name,
                f"{100 * s.mass_ratio:.2f}",
                f"{s.criterion1:.2f}",
                f"{s.criterion2:.2f}",
                f"{s.criterion3:.2f}",
                f"{s.globally_stable_range:.3f}",
                verified,
            ]

        rows = [row("set 1 (paper)", set1), row("set 3 (paper)", set3)]
        results["design_references"] = {"set1": asdict(set1), "set3": asdict(set3)}
        images = ["pareto.png"] + (["pareto_free.png"] if prof.pareto_free else [])
        best = design.best_design(opt, set3)
        best_score = None
        sentences = [f"{len(opt['designs'])} designs evaluated; {len(opt['pareto'])} on the Pareto front."]
        if best is not None:
            best_nes = NES(best["k_nl"], best["mass_ratio"] * preset().drillstring.J_tot, best["c_a"])
            diag_best = cache.get(
                "diagram_best",
                {"nes": asdict(best_nes), "settings": asdict(cont)},
                lambda: complete_diagram(Model(nes=best_nes), cont),
            )
            best_score = design.evaluate(best_nes, diagram=diag_best)
            check = cache.get(
                "verify_best",
                {"score": asdict(best_score), "grid": max(8, prof.basin_grid // 3)},
                lambda: design.verify(best_score, grid=max(8, prof.basin_grid // 3), **execution),
            )
            best_score.verified = check["verified"]
            rows.append(
                row(
                    f"best found (k_nl={best['k_nl']:.4g}, c_a={best['c_a']:.4g})",
                    best_score,
                    "yes" if check["verified"] else "NO",
                )
            )
            _save_figure(
                plots.compare_diagrams({"best found": diag_best, "set 1": diagrams["set1"], "set 3": diagrams["set3"]}),
                out / "best_vs_sets.png",
            )
            images.append("best_vs_sets.png")
            beats = best_score.beats(set3)
            sentences.append(
                f"The best design found uses {100 * best_score.mass_ratio:.2f} % of J_tot and "
                + (
                    "beats set 3 on all three criteria"
                    if beats
                    else "does not beat set 3 on all three criteria when scored on the report's diagram"
                )
                + f" (criterion 3: {best_score.criterion3:.2f} % against {set3.criterion3:.2f} %); basin grids "
                + ("confirm" if check["verified"] else "do NOT confirm")
                + " its globally stable range."
            )
            results["best_design"] = {**asdict(best_score), "verification": check}
        else:
            sentences.append("No design found beats set 3 on all three criteria.")
        results["optimisation"] = {
            "budget": prof.opt_budget,
            "wall_s": opt["wall_s"],
            "pareto": opt["pareto"],
            "best_beating_set3": best,
            "designs_per_minute_per_core": opt["designs_per_minute_per_core"],
        }
        for name, nes in (("set3", NES_PRESETS["set3"]),) + (
            (("best", NES(best_score.k_nl, best_score.J_add, best_score.c_a)),) if best_score else ()
        ):
            rob = cache.get(
                f"robustness_{name}",
                {
                    "nes": asdict(nes),
                    "n": prof.robust_n,
                    "rel_std": ROBUST_REL_STD,
                    "seed": ROBUST_SEED,
                    "drop_pp": ROBUST_DROP_PP,
                },
                lambda nes=nes: design.robustness(
                    nes,
                    prof.robust_n,
                    ROBUST_REL_STD,
                    seed=ROBUST_SEED,
                    drop_pp=ROBUST_DROP_PP,
                    workers=workers,
                    scheduler=scheduler,
                ),
            )
            _save_figure(plots.robustness_figure(rob), out / f"robustness_{name}.png")
            images.append(f"robustness_{name}.png")
            summary = {
                k: rob[k] for k in ("criterion1", "criterion2", "criterion3", "flagged", "share_losing_criterion3")
            }
            results[f"robustness_{name}"] = summary
            c3 = rob["criterion3"]
            sentences.append(
                f"Robustness of {name} ({prof.robust_n} friction samples): criterion 3 "
                f"{c3['mean']:.1f} +- {c3['std']:.1f} % (min {c3['min']:.1f}); "
                f"{100 * rob['share_losing_criterion3']:.0f} % of the samples lose more than "
                f"{ROBUST_DROP_PP:g} pp" + ("; flagged as sensitive." if rob["flagged"] else "; not flagged.")
            )
        tmd_abs = design.tuned_mass_damper(NES_PRESETS["set3"], 2.0)
        tmd = cache.get(
            "tmd",
            {"absorber": asdict(tmd_abs), "settings": asdict(cont)},
            lambda: design.evaluate(tmd_abs, settings=cont),
        )
        rows.append(row(f"linear TMD, J_add and c_a of set 3, tuned to the 2 V cycle (k_lin={tmd_abs.k_lin:.4g})", tmd))
        results["tmd"] = asdict(tmd)
        sentences.append(
            f"The linear TMD of the same inertia reaches criteria {tmd.criterion1:.2f} / "
            f"{tmd.criterion2:.2f} / {tmd.criterion3:.2f} % against set 3's {set3.criterion1:.2f} / "
            f"{set3.criterion2:.2f} / {set3.criterion3:.2f} %, and a globally stable range of "
            f"{tmd.globally_stable_range:.3f} V against {set3.globally_stable_range:.3f} V."
        )
        sections.append(
            Section(
                "Beyond the paper: NES design optimisation, robustness, tuned mass damper",
                images,
                f"Optuna multi-objective search ({prof.opt_budget} designs, seed {DESIGN_SEED}, multivariate TPE) of "
                f"(k_nl, J_add, c_a) with J_add <= {100 * DESIGN_MAX_MASS_RATIO:g} % of J_tot, constrained to beat set 3 "
                f"on criteria 1-3 (pareto.png{'; pareto_free.png without that constraint' if prof.pareto_free else ''}): "
                f"minimise the mass ratio, maximise the voltage range in [{CRITERION2_RANGE[0]:g}, "
                f"{CRITERION2_RANGE[1]:g}] V with globally stable equilibria (continuation; cheap linear screen first). "
                "Every row is scored on the report's own bifurcation diagrams. 'Verified' means basin grids at voltages "
                f"in the claimed range reach the equilibrium everywhere. Robustness: {100 * ROBUST_REL_STD:g} % "
                f"standard deviation on {', '.join(design.FRICTION_UNCERTAIN)}. " + " ".join(sentences),
                (
                    [
                        "design",
                        "J_add / J_tot [%]",
                        "criterion 1 [%]",
                        "criterion 2 [%]",
                        "criterion 3 [%]",
                        "globally stable range [V]",
                        "verified by basins",
                    ],
                    rows,
                ),
            )
        )

    @stage(stage_names[8], "A real well: Well B of Aarsnes & Shor (2018)")
    def _() -> None:
        _real_well(prof, cache, out, results, sections, execution)

    @stage(stage_names[9], "Passive against active: absorbers and top-drive controllers on one scale")
    def _() -> None:
        _passive_against_active(prof, cache, out, results, sections, execution)

    overall.__exit__(None, None, None)
    total = time.perf_counter() - t_start
    results["wall_s"] = total
    results["stage_wall_s"] = timings
    results["cache_hits"] = cache.hits
    results["cache_unreadable_recomputed"] = cache.recomputed_unreadable
    results["failed_stages"] = failed
    atomic_write_text(out / "results.json", json.dumps(results, indent=1, default=_json_default))
    atomic_write_text(out / "index.html", _html(sections, results, prof))
    return results


def _real_well(
    prof: Profile,
    cache: Cache,
    out: Path,
    results: dict[str, Any],
    sections: list[Section],
    execution: dict[str, Any],
) -> None:
    """The stage "A real well": Well B's start-up (exact side friction), its off-bottom stick-slip (the source's
    friction law), and the set points without stick-slip, bare, with set 3 scaled and with the best NES."""

    from . import design
    from .physics.well import load_well_toml, preset_path
    from .steady import stick_slip_period, string_summary

    rpm = 60 / (2 * np.pi)
    h = prof.well_element_length
    exact = load_well_toml(preset_path("wellB").read_text()).with_element_length(h)
    source = load_well_toml(preset_path("wellB_source_friction").read_text()).with_element_length(h)
    runs = cache.get(
        "well_runs",
        {"element_length": h, "t_end": [60.0, 120.0]},
        lambda: {"startup": simulate(exact.chain(), None, 60.0), "stick_slip": simulate(source.chain(), None, 120.0)},
    )
    summaries = {
        "startup": string_summary(runs["startup"], 45.0),
        "stick_slip": string_summary(runs["stick_slip"], 60.0),
    }
    _save_figure(plots.well_figure(runs["startup"], summaries["startup"]), out / "well_startup.png")
    _save_figure(plots.well_figure(runs["stick_slip"], summaries["stick_slip"]), out / "well_stick_slip.png")
    study = cache.get(
        "well_study",
        {
            "element_length": h,
            "set_points": prof.well_set_points,
            "t_end": prof.well_t_end,
            "budget": prof.well_budget,
            "seed": DESIGN_SEED,
        },
        lambda: design.well_design_study(
            source, 1, prof.well_set_points, prof.well_budget, DESIGN_SEED, prof.well_t_end, verify=False, **execution
        ),
    )
    _save_figure(plots.speed_range_figure(study), out / "well_speed_range.png")
    tau, phi, tau_min = exact.break_away_torque(), exact.break_away_twist(), exact.rotating_torque()
    st, ss = summaries["startup"], summaries["stick_slip"]
    period = stick_slip_period(runs["stick_slip"], 60.0)
    best = study["best"]
    results["real_well"] = {
        "element_length": h,
        "n_nodes": runs["startup"].chain.n_nodes,
        "break_away_torque": tau,
        "rotating_torque": tau_min,
        "break_away_twist": phi,
        "startup": st,
        "stick_slip": {**{k: ss[k] for k in ("drive_torque", "speeds", "break_aways")}, "period": period},
        "stick_free_range_rpm": {
            "no_absorber": rpm * study["no_absorber"]["range"],
            "scaled_set3": rpm * study["scaled_set3"]["range"],
            "best": None if best is None else rpm * best["stick_free_range"],
        },
        "best": best,
        "scaled_set3": study["scaled_set3"]["absorber"],
    }
    sections.append(
        Section(
            "A real well: Well B of Aarsnes & Shor (2018)",
            ["well_startup.png", "well_stick_slip.png", "well_speed_range.png"],
            f"Well B (drillnes/presets/wellB.toml) lumped on elements of at most {h:g} m "
            f"({runs['startup'].chain.n_nodes} nodes), PI top drive ramping to 40 rpm, bit off bottom. Statics: the "
            f"break-away torque tau_max(0) = {tau / 1e3:.3f} kN m, the lowest rotating torque {tau_min / 1e3:.3f} kN m, "
            f"the twist phi_max(0) = {phi:.2f} rad. With drillnes' exact Coulomb side friction (well_startup.png) the "
            f"top-drive torque peaks at {st['drive_torque']['max'] / 1e3:.3f} kN m "
            f"({100 * st['drive_torque']['max'] / tau:.0f} % of tau_max(0): the string breaks loose from the top down, "
            f"its upper part already sliding) and the start-up settles towards steady rotation at "
            f"{st['drive_torque']['mean_tail'] / 1e3:.3f} kN m. With the source's friction law, the static level below "
            f"1.5 rad/s (well_stick_slip.png), the string stick-slips off bottom: "
            + (f"period {period:.2f} s, " if period else "")
            + f"torque swing {ss['drive_torque']['swing_tail'] / 1e3:.2f} kN m, bit between "
            f"{rpm * ss['speeds']['bit']['min']:.0f} and {rpm * ss['speeds']['bit']['max']:.0f} rpm. "
            f"Set points without stick-slip in 10-200 rpm ({prof.well_set_points} set points, runs of "
            f"{prof.well_t_end:g} s from rest, well_speed_range.png): {rpm * study['no_absorber']['range']:.1f} rpm "
            f"without absorber, {rpm * study['scaled_set3']['range']:.1f} rpm with the paper's set 3 scaled to 5 % of the "
            f"BHA's inertia at the bit"
            + (
                ""
                if best is None
                else f", {rpm * best['stick_free_range']:.1f} rpm with the best of {prof.well_budget} designs searched "
                f"(depth {best['depths_md'][0]:.0f} m MD, J = {best['params']['absorber[0].J']:.3g} kg m^2, "
                f"k_nl = {best['params']['absorber[0].k_nl']:.3g} N m/rad^3, c = {best['params']['absorber[0].c']:.3g} "
                "N m s/rad)"
            )
            + ".",
        )
    )


def _passive_against_active(
    prof: Profile,
    cache: Cache,
    out: Path,
    results: dict[str, Any],
    sections: list[Section],
    execution: dict[str, Any],
) -> None:
    """The stage "Passive against active" (drillnes.compare): the table of every contender, one bifurcation
    diagram per drive law, the stick fraction against the set point, and a conclusion read off the numbers."""
    from . import compare

    res = cache.get(
        "passive_active",
        {
            "budget": prof.compare_budget,
            "set_points": prof.compare_set_points,
            "robust": prof.compare_robust_n,
            "seed": DESIGN_SEED,
        },
        lambda: compare.compare_absorbers(
            prof.compare_budget, DESIGN_SEED, prof.compare_set_points, prof.compare_robust_n, **execution
        ),
    )
    _save_figure(plots.drive_law_diagrams(res["diagrams"]), out / "drive_laws.png")
    _save_figure(plots.stick_fraction_figure(res), out / "stick_fraction.png")
    records = res["contenders"]
    results["passive_against_active"] = {k: v for k, v in res.items() if k != "diagrams"}
    robust = any("robustness" in r for r in records)  # the Monte Carlo's column only when the profile runs it
    rows = []
    for r in records:
        rb = r.get("robustness")
        rows.append(
            [
                r["name"],
                f"{100 * r['mass_ratio']:.1f}",
                f"{r['criterion1']:.2f}",
                f"{r['criterion2']:.2f}",
                f"{r['criterion3']:.2f}",
                f"{r['stable_range']:.3f}",
                f"{100 * r['worst_stick_fraction']:.1f}",
                f"{r['peak_string_torque']:.3f}",
                f"{r['peak_drive_torque']:.2f}",
                f"{r['peak_drive_power']:.1f}",
            ]
            + (
                []
                if not robust
                else ["" if rb is None else f"{rb['stable_range']['min']:.3f} / {rb['stable_range']['mean']:.3f}"]
            )
        )
    by = {r["name"]: r for r in records}
    best = max(records, key=lambda r: r["stable_range"])
    passive = max(
        (r for r in records if r["name"].endswith(", open loop") and r["absorber"] is not None),
        key=lambda r: r["stable_range"],
    )
    bare = {law: by[f"no absorber, {law}"] for law in ("open loop", "stiff PI", "impedance")}
    span = res["scale"]["span"][1]
    searched = (
        f"the best of {prof.compare_budget} designs searched for each of the NES, TMD and NLTVA"
        if prof.compare_budget > 0
        else "a TMD and an NLTVA tuned to the bare rig's 2 V limit cycle (no search in this profile)"
    )
    conclusion = (
        f"Over set points 0-{span:.3f} rad/s (Table 8's 0-3.83 V through the all-slip equilibrium's speed), the bare "
        f"rig is globally stable over {bare['open loop']['stable_range']:.3f} rad/s under the open-loop motor and "
        f"{bare['stiff PI']['stable_range']:.3f} rad/s under a stiff PI speed loop: holding the top's speed keeps "
        f"the lower disc's stick-slip (criterion 3 {bare['stiff PI']['criterion3']:.1f} %). The best passive "
        f"absorber on the open-loop rig, {passive['name'].rsplit(', ', 1)[0]}, reaches "
        f"{passive['stable_range']:.3f} rad/s (criterion 3 {passive['criterion3']:.1f} %); the impedance loop alone "
        f"reaches {bare['impedance']['stable_range']:.3f} rad/s (criterion 3 {bare['impedance']['criterion3']:.1f} "
        f"%), at a peak motor power of {bare['impedance']['peak_drive_power']:.1f} W against "
        f"{bare['open loop']['peak_drive_power']:.1f} W open loop. The widest globally stable range is "
        f"{best['name']}'s, {best['stable_range']:.3f} rad/s; at the lowest set points of the sweep every "
        f"contender still stick-slips (worst stuck share {100 * min(r['worst_stick_fraction'] for r in records):.0f} "
        "% or more)."
    )
    sections.append(
        Section(
            "Passive against active: absorbers and top-drive controllers on one scale",
            ["stick_fraction.png", "drive_laws.png"],
            "Every contender on the paper's rig (drillnes compare-absorbers): no absorber, NES sets 1 and 3, "
            f"{searched}, each under the open-loop motor, a stiff PI speed loop (bandwidth 10 w_n) and an impedance "
            "loop (Z = sqrt(k J_l), the soft-torque principle), w_n = sqrt(k / J_l). Criteria on the set-point axis "
            "(drillnes.compare); stuck = the largest share of the last 100 s of a run from rest that the bit is stuck, "
            f"over {prof.compare_set_points} set points; string, drive and power: peaks of a start-up to the 2 V set "
            "point. " + conclusion,
            (
                [
                    "contender",
                    "mass [%]",
                    "criterion 1 [%]",
                    "criterion 2 [%]",
                    "criterion 3 [%]",
                    "globally stable [rad/s]",
                    "stuck [%]",
                    "string torque [N m]",
                    "drive torque [N m]",
                    "drive power [W]",
                ]
                + (["stable range, friction Monte Carlo min / mean [rad/s]"] if robust else []),
                rows,
            ),
        )
    )


def complete_diagram(model: Model, settings: ContinuationSettings) -> Diagram:
    """The report's bifurcation diagram over u_c: computed with ``settings`` and, where a branch was cut by
    ``max_points``, continued with 4x and then 16x the points (it may stay truncated; the report says so)."""
    return extended_diagram(Problem(model, "u"), DIAGRAM_RANGE, settings, seeds=DIAGRAM_SEEDS)


def table_4_6_row(spec: dict[str, Any]) -> dict[str, Any]:
    """One row of Tables 4-6 (a picklable task; ``settings`` a ContinuationSettings): X from continuation and,
    with a voltage grid, by brute force."""
    m = Model(nes=NES_PRESETS["init"]).with_params(**{spec["param"]: spec["value"]})
    c3 = criterion3(m, complete_diagram(m, spec["settings"]))
    iv = c3["stable_cycle_intervals"]
    row = {"X_continuation": iv[-1][1] if iv else None, "truncated": bool(c3["truncated"])}
    if spec["grid"] is not None:
        rng = periodic_range(sweep(m, np.asarray(spec["grid"]), BatchSettings(), workers=1))
        row["X_brute_force"] = None if rng is None else rng[1]
    return row


def _branch_ends(diagrams: Mapping[str, Diagram]) -> dict[str, list[str]]:
    """For each diagram, how each periodic branch ended."""
    return {key: [b.end_reason for b in d.periodic] for key, d in diagrams.items()}


def _truncation_note(diagrams: Mapping[str, Diagram], key: str) -> str:
    d = diagrams.get(key)
    if d is None or not d.truncated:
        return ""
    cut = d.truncated_branches()
    who = "the diagram without NES" if key == "none" else f"set {key[-1]}'s diagram"
    return (
        f"{len(cut)} branch(es) of {who} still stopped at the point limit after continuing with 16 times "
        f"the points ({cut}): what is read from it may miss what lies beyond."
    )


def _special_counts(diagram: Diagram) -> dict[str, int]:
    counts: dict[str, int] = {}
    for p in diagram.points:
        if p["type"] not in ("branch_end", "hopf"):
            counts[p["type"]] = counts.get(p["type"], 0) + 1
    return dict(sorted(counts.items()))


def fig8_story(diagram: Diagram, named: dict[str, dict[str, Any]]) -> str | None:
    """Fig. 8's story when the diagram tells it: one periodic branch that starts at the Hopf point C, turns at
    the discontinuous folds E and then D (in that order along the branch) and ends on the Hopf point B. The
    sentence, from the branch's own start, special points and end; None when the branch does something else."""
    if len(diagram.periodic) != 1 or set(named) != set("BCDE"):
        return None
    b = diagram.periodic[0]
    start = getattr(b, "start", None) or {}
    folds = [sp["u"] for sp in b.special if sp["type"] == "discontinuous_fold"]
    if not (
        start.get("kind") == "hopf"
        and abs(start.get("u", np.inf) - named["C"]["u"]) < 1e-6
        and folds == [named["E"]["u"], named["D"]["u"]]
        and b.end_reason == "hopf"
        and abs(b.points[-1].param - named["B"]["u"]) < 1e-3
    ):
        return None
    return (
        f"One periodic branch leaves C ({named['C']['u']:.4f} V), turns at E ({named['E']['u']:.4f} V) and at "
        f"D ({named['D']['u']:.4f} V), and ends on B ({named['B']['u']:.4f} V). "
    )


def _share(fractions: dict[str, Any], kind: str) -> str:
    f = fractions.get(kind)
    if not f:
        return "none"
    lo, hi = f["ci95"]
    if f["count"] == 0:
        return "none"
    return "all" if f["fraction"] == 1.0 else f"{100 * f['fraction']:.1f} % (95 % CI {100 * lo:.1f}-{100 * hi:.1f} %)"


def _rest(fractions: dict[str, Any]) -> str:
    parts = [
        f"{fractions[k]['count']} {k}" for k in ("unsettled", "complex", "failed") if fractions.get(k, {}).get("count")
    ]
    return f" (runs left: {', '.join(parts)})" if parts else ""


def _diff(paper_value: float, ours: float) -> str:
    return f"{ours - paper_value:+.3f} V ({100 * (ours - paper_value) / paper_value:+.1f} %)"


def _pct(entry: dict[str, Any] | None) -> str:
    if not entry or not entry.get("count"):
        return "-"
    lo, hi = entry["ci95"]
    return f"{100 * entry['fraction']:.1f} % ({100 * lo:.1f}-{100 * hi:.1f})"


def _json_default(o: object) -> object:
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def _versions() -> dict[str, str]:
    import matplotlib
    import xarray

    return {
        "drillnes": __version__,
        "drillnes source (sha256)": source_hash()[:16],
        **_library_versions(),
        "xarray": xarray.__version__,
        "matplotlib": matplotlib.__version__,
        "platform": platform.platform(),
    }


def _table_html(headers: Iterable[object], rows: Iterable[Iterable[object]]) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _html(sections: list[Section], results: dict[str, Any], prof: Profile) -> str:
    parts = []
    toc = []
    for i, sec in enumerate(sections):
        anchor = f"s{i}"
        mark = " (FAILED)" if sec.error else ""
        toc.append(f'<li><a href="#{anchor}">{html.escape(sec.title + mark)}</a></li>')
        if sec.error:
            parts.append(
                f'<section id="{anchor}" class="failed"><h2>{html.escape(sec.title)}: not computed</h2>'
                f'<p class="error">This stage failed: <code>{html.escape(sec.error)}</code></p></section>'
            )
            continue
        imgs = "".join(f'<img src="{html.escape(im)}" alt="{html.escape(sec.title)}">' for im in sec.images)
        tab = _table_html(*sec.table) if sec.table else ""
        parts.append(
            f'<section id="{anchor}"><h2>{html.escape(sec.title)}</h2><p>{html.escape(sec.caption)}</p>'
            f"{imgs}{tab}</section>"
        )
    failed = results["failed_stages"]
    banner = (
        ""
        if not failed
        else '<p class="error"><b>Incomplete report:</b> '
        + html.escape(f"{len(failed)} stage(s) failed: {', '.join(failed)}.")
        + "</p>"
    )
    versions = _table_html(["package", "version"], sorted(_versions().items()))
    stage_rows = [[k, f"{v:.1f}", "FAILED" if k in failed else "ok"] for k, v in results["stage_wall_s"].items()]
    cmd = " ".join(
        shlex.quote(a)
        for a in (["drillnes"] + sys.argv[1:] if sys.argv and "drillnes" in sys.argv[0] else ["drillnes", "reproduce"])
    )
    hits = ", ".join(results["cache_hits"]) or "none"
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><meta name="generator" content="drillnes {__version__}"><title>drillnes: reproduction of Viguie et al. (2009)</title>
<style>
body {{ font-family: sans-serif; max-width: 1250px; margin: 2em auto; color: #222; }}
img {{ max-width: 100%; display: block; margin: 0.8em 0; border: 1px solid #ddd; }}
table {{ border-collapse: collapse; margin: 0.8em 0; font-size: 0.9em; }}
th, td {{ border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: left; }}
th {{ background: #eef; }}
section {{ margin-bottom: 2.5em; }}
.error {{ color: #a00; }}
</style></head><body>
<h1>Using passive nonlinear targeted energy transfer to stabilize drill-string systems: reproduced</h1>
{banner}
<p>Viguie, Kerschen, Golinval, McFarland, Bergman, Vakakis, van de Wouw, Mech. Syst. Signal Process. (2009),
recomputed by drillnes {html.escape(__version__)}. Profile <b>{prof.name}</b>; total wall time
<b id="wall">{results["wall_s"]:.1f} s</b>. Erratum used: T_fu(omega_u) in Eq. (12) (the paper prints its argument
as alpha' + omega_l).</p>
<ul>{"".join(toc)}</ul>
{"".join(parts)}
<section><h2>How this report was made</h2>
<p>Command: <code>{html.escape(cmd)}</code>. Stored results are reused only when the stage, its inputs, the profile,
drillnes's source (hashed) and the numerical libraries are unchanged (cache hits this run: {html.escape(hits)}).</p>
{_table_html(["stage", "wall time [s]", "status"], stage_rows)}
{versions}
</section>
<script>
window.addEventListener('load', function () {{
  var imgs = Array.prototype.slice.call(document.images);
  document.body.setAttribute('data-images', imgs.length);
  document.body.setAttribute('data-images-loaded', imgs.filter(function (i) {{ return i.complete && i.naturalWidth > 0; }}).length);
  document.body.setAttribute('data-tables', document.querySelectorAll('table tbody tr').length);
}});
</script>
</body></html>
"""

"""NES design beyond the paper: objectives, screening, multi-objective optimisation, robustness to friction
uncertainty, and a linear tuned mass damper (TMD) of the same inertia for comparison.

Objectives of a design (k_nl, J_add, c_a), cheapest first:

1. ``linear``: Table 8's criteria 1 and 2 from the Hopf points (milliseconds). The linearisation does not
   see k_nl (the cubic spring has no linear term), so these depend on J_add and c_a only.
2. ``continuation``: the bifurcation diagram over u_c, hence criterion 3 and the *globally stable range*: the
   length of [0, 3.83] V where the equilibrium is locally stable and no stable limit cycle exists (seconds).
3. ``verified``: basin grids at voltages inside the claimed globally stable range reach the equilibrium
   everywhere (tens of seconds).

The mass ratio is J_add / (J_u + J_l), the paper's convention (5 % for sets 1 and 3).

Any torsional chain is designed the same way (:func:`optimize_chain`): the search runs over named parameters
of its model file (``absorber[0].k_nl``, ``absorber[0].J``, the node ``absorber[0].node`` an absorber hangs
on, any other path), the criteria over the span of its drive parameter (drillnes.study.study_ranges), and the
mass ratio is the absorbers' inertia over the nodes' inertia.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, cast

import numpy as np
import numpy.typing as npt

from . import interrupts
from . import progress as _progress
from .continuation import ContinuationSettings, extend_diagram
from .errors import ParameterError
from .paper import CRITERION2_RANGE
from .physics import Absorber, Chain
from .physics.presets import nes, rig
from .pools import parallel_map
from .study import criterion3, diagram_of, linear_criteria, study_ranges, without_absorbers

if TYPE_CHECKING:
    from optuna import Study
    from optuna.samplers import BaseSampler
    from optuna.trial import Trial

    from .continuation import Diagram
    from .physics.well import Well


class _Criteria(Protocol):
    """Anything with Table 8's three criteria (a DesignScore, a drillnes.compare.Goal): what a search is told
    to beat."""

    @property
    def criterion1(self) -> float: ...
    @property
    def criterion2(self) -> float: ...
    @property
    def criterion3(self) -> float | None: ...


#: Search box: k_nl and c_a log-uniform, J_add as a mass ratio.
BOUNDS = {"k_nl": (3e-4, 0.03), "c_a": (5e-3, 0.05), "mass_ratio": (0.005, 0.05)}


@dataclass
class DesignScore:
    k_nl: float
    J_add: float
    c_a: float
    mass_ratio: float
    criterion1: float
    criterion2: float
    criterion3: float | None = None
    globally_stable_range: float | None = None  # V within [0, 3.83]
    stable_cycle_intervals: list[list[float]] = field(default_factory=list)
    level: str = "linear"
    verified: bool | None = None
    wall_s: float = 0.0

    def beats(self, other: DesignScore) -> bool:
        """Better on all three Table 8 criteria."""
        return (
            self.criterion3 is not None
            and other.criterion3 is not None
            and self.criterion1 > other.criterion1
            and self.criterion2 > other.criterion2
            and self.criterion3 > other.criterion3
        )


def globally_stable_range(model: Chain, diagram: Diagram) -> float:
    """Length of the criterion-2 span ([0, 3.83] V on the paper's rig) with a locally stable equilibrium and no
    stable limit cycle, in the unit of the drive parameter. On a diagram with a branch stopped by max_points
    it warns (TruncatedBranchWarning): cycles beyond the cut are missing."""
    lo, hi = study_ranges(model).criterion2
    unstable = linear_criteria(model)["unstable_intervals"]
    cycles = diagram.stable_cycle_intervals(on_truncation="warn")
    grid = np.linspace(lo, hi, 3831)
    bad = np.zeros(grid.size, bool)
    for a, b in list(unstable) + list(cycles):
        bad |= (grid >= a) & (grid <= b)
    return float((hi - lo) * np.mean(~bad))


def score_system(
    model: Chain,
    level: str = "continuation",
    settings: ContinuationSettings = ContinuationSettings(max_points=600),
    diagram: Diagram | None = None,
) -> dict[str, Any]:
    """Table 8's criteria of any model (the rig with an NES, a chain with absorbers) up to ``level``
    ("linear" or "continuation"), and its globally stable range. A bifurcation ``diagram`` in the drive
    parameter already computed for this model is used instead of computing one."""
    t0 = time.perf_counter()
    lin = linear_criteria(model)
    out: dict[str, Any] = {
        "criterion1": lin["criterion1"],
        "criterion2": lin["criterion2"],
        "criterion3": None,
        "globally_stable_range": None,
        "stable_cycle_intervals": [],
        "level": "linear",
    }
    if level == "continuation":
        if diagram is None:
            # A branch stopped by max_points: continue further (4x, then 16x the points).
            diagram = diagram_of(model, settings, extensions=2)
        else:
            for _ in range(2):
                diagram = extend_diagram(diagram)
        c3 = criterion3(model, diagram, extend=False)  # warns if still truncated
        out.update(
            criterion3=c3["criterion3"],
            level="continuation",
            stable_cycle_intervals=[list(iv) for iv in c3["stable_cycle_intervals"]],
            globally_stable_range=globally_stable_range(model, diagram),
        )
    elif level != "linear":
        raise ParameterError(f"unknown evaluation level {level!r}")
    out["wall_s"] = time.perf_counter() - t0
    return out


def evaluate(
    absorber: Absorber,
    level: str = "continuation",
    settings: ContinuationSettings = ContinuationSettings(max_points=600),
    diagram: Diagram | None = None,
) -> DesignScore:
    """Score one NES design on the paper's rig up to ``level`` ("linear" or "continuation"). A bifurcation
    ``diagram`` over u_c already computed for this design is used instead of computing one (so a design is
    scored once)."""
    model = rig(absorber)
    s = score_system(model, level, settings, diagram)
    return DesignScore(absorber.k_nl, absorber.J, absorber.c, mass_ratio(model), **s)


def verify_system(
    model: Chain,
    stable_cycle_intervals: Iterable[Sequence[float]],
    grid: int = 12,
    n_values: int = 3,
    **execution: Any,
) -> dict[str, Any]:
    """Independent check of a design's claim by brute force: basin grids (Fig. 13 plane, or a chain's (bit
    speed, first twist) plane) at drive values spread over the part of the criterion-3 span beyond the last
    stable cycle ([max(last stable cycle, 1.69) + 0.05, 3.8] V on the paper's rig, the same shares of a
    chain's span) must reach the equilibrium from every grid point."""
    from .batch import basin_grid

    ranges = study_ranges(model)
    lo, hi = ranges.criterion2
    scale = (hi - lo) / (CRITERION2_RANGE[1] - CRITERION2_RANGE[0])
    start = max([ranges.criterion3[0]] + [b for _, b in stable_cycle_intervals])
    values = np.linspace(start + 0.05 * scale, hi - 0.03 * scale, n_values)
    checks: list[dict[str, float]] = []
    with _progress.task("basin check: drive values", total=len(values)) as task:
        for u in values:
            ds = basin_grid(model, float(u), (grid, grid), **execution)
            f = json.loads(ds.attrs["fractions"])
            checks.append({"u_c": float(u), "equilibrium_fraction": f["equilibrium"]["fraction"]})
            task.advance()
    return {"checks": checks, "verified": all(c["equilibrium_fraction"] == 1.0 for c in checks)}


def verify(score: DesignScore, grid: int = 12, n_voltages: int = 3, **execution: Any) -> dict[str, Any]:
    """:func:`verify_system` for an NES design on the paper's rig; sets ``score.verified``."""
    with _progress.task(f"basin check of k_nl={score.k_nl:.4g}, J_add={score.J_add:.4g}, c_a={score.c_a:.4g}"):
        out = verify_system(
            rig(nes(score.k_nl, score.J_add, score.c_a)),
            score.stable_cycle_intervals,
            grid,
            n_voltages,
            **execution,
        )
    score.verified = out["verified"]
    return out


def score_from_record(rec: dict[str, Any]) -> DesignScore:
    """A DesignScore from one of :func:`optimize`'s design records."""
    names = set(DesignScore.__dataclass_fields__)
    return DesignScore(**{"J_add": rec["mass_ratio"] * _rig_inertia(), **{k: v for k, v in rec.items() if k in names}})


def _rig_inertia() -> float:
    """J_u + J_l of the paper's rig [kg m^2]: what its mass ratio divides by."""
    return sum(nd.J for nd in rig().nodes)


def _design_from_params(params: dict[str, float]) -> Absorber:
    return nes(params["k_nl"], params["mass_ratio"] * _rig_inertia(), params["c_a"])


def _evaluate_trial(params: dict[str, float], screen: dict[str, float]) -> dict[str, Any]:
    """Evaluate one trial (a process-pool or Dask task): linear screen, continuation if it passes."""
    nes = _design_from_params(params)
    s = evaluate(nes, "linear")
    if s.criterion1 >= screen["criterion1"] and s.criterion2 >= screen["criterion2"]:
        s = evaluate(nes, "continuation")
    return asdict(s)


def _check_journal_text(storage: str) -> None:
    """Refuse, naming it, a ``storage`` file that exists but is not text (an optuna journal is UTF-8 JSON lines;
    a binary file would fail deep inside optuna with a codec error)."""
    path = Path(storage)
    if not path.is_file():
        return
    try:
        with path.open(encoding="utf-8") as f:
            for _ in f:
                pass
    except UnicodeDecodeError:
        raise ParameterError(f"storage {storage!r} is not an optuna journal: not UTF-8 text (a binary file?)") from None
    except OSError as exc:
        raise ParameterError(f"cannot read storage {storage!r}: {exc.strerror or exc}") from None


def _check_journal_records(path: Path) -> None:
    """A ValueError unless each line of the journal at ``path`` (if any) is a whole JSON object. optuna skips a
    last line that is not, as a record being written, and then fails on it once it appends the next one."""
    if not path.is_file():
        return
    with path.open(encoding="utf-8") as f:
        for number, line in enumerate(f, 1):
            try:
                record = json.loads(line)
            except json.JSONDecodeError as exc:
                raise ValueError(f"line {number}: {exc}") from None
            if not isinstance(record, dict) or not line.endswith("\n"):
                raise ValueError(f"line {number} is not a whole record")


def _create_study(name: str, sampler: str, seed: int, budget: int, storage: str | None) -> Study:
    """An Optuna study minimising the first objective and maximising the second, with multivariate TPE
    (``sampler="tpe"``) or NSGA-II (``"nsga2"``); with ``storage`` (a journal file) it resumes an earlier run."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    chosen: BaseSampler
    if sampler == "tpe":
        chosen = optuna.samplers.TPESampler(seed=seed, multivariate=True, n_startup_trials=min(20, budget))
    elif sampler == "nsga2":
        chosen = optuna.samplers.NSGAIISampler(seed=seed, population_size=min(20, max(4, budget // 5)))
    else:
        raise ParameterError(f"unknown sampler {sampler!r}; use tpe or nsga2")
    kwargs: dict[str, Any] = {}
    if storage is not None:
        from optuna.storages import JournalStorage
        from optuna.storages.journal import JournalFileBackend

        _check_journal_text(str(storage))
        try:
            _check_journal_records(Path(storage))
            # optuna replays the journal here, and fails on a record it does not know with any of these
            journal = JournalStorage(JournalFileBackend(str(storage)))
        except (AssertionError, AttributeError, IndexError, KeyError, TypeError, ValueError) as exc:
            raise ParameterError(
                f"storage {storage!r} is not an optuna journal drillnes can read ({type(exc).__name__}: {exc}); "
                "name a new file, or the journal of an earlier drillnes optimisation"
            ) from None
        kwargs = {"storage": journal, "load_if_exists": True}
    with interrupts.deferred():  # its records reach the journal whole
        return optuna.create_study(study_name=name, directions=["minimize", "maximize"], sampler=chosen, **kwargs)


def optimize(
    budget: int = 200,
    max_mass_ratio: float = 0.05,
    seed: int = 0,
    storage: str | None = None,
    batch: int | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    screen: dict[str, float] | None = None,
    sampler: str = "tpe",
    beat: DesignScore | None = None,
) -> dict[str, Any]:
    """Multi-objective search of (k_nl, J_add, c_a) with Optuna's multivariate TPE sampler (``sampler="tpe"``,
    sample-efficient for expensive objectives) or NSGA-II (``sampler="nsga2"``): minimise the mass ratio,
    maximise the globally stable range. Trials are asked in batches and evaluated in parallel (local processes
    or Dask), told back in trial order, so a run is reproducible from ``seed``. With ``storage`` (a journal
    file) an interrupted optimisation resumes where it stopped. Designs whose linear criteria fall below
    ``screen`` (default: set 1's) skip the continuation and score a globally stable range of 0. With ``beat``
    (e.g. the paper's set 3), designs must also exceed its criteria 1 and 2 (constraints handed to the
    sampler) and the linear screen is raised to them."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    if not 0 < max_mass_ratio <= BOUNDS["mass_ratio"][1] * 4:
        raise ParameterError(f"max_mass_ratio must be in (0, 0.2], got {max_mass_ratio}")
    screen = screen or (
        {"criterion1": beat.criterion1, "criterion2": beat.criterion2}
        if beat is not None
        else {"criterion1": 10.0, "criterion2": 64.0}
    )
    study = _create_study(
        f"drillnes-nes-seed{seed}" + ("" if beat is None else "-beat"), sampler, seed, budget, storage
    )
    batch = batch or max(1, workers or 2)
    lo_m = BOUNDS["mass_ratio"][0]
    t0 = time.perf_counter()
    levels: dict[str, float] = {"linear": 0.0, "continuation": 0.0}
    counts: dict[str, int] = {"linear": 0, "continuation": 0}
    n_complete = len([t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE])
    if n_complete:
        _progress.message(f"optimisation: {min(n_complete, budget)} of {budget} designs loaded from {storage}")
    with _progress.task("optimisation: designs", total=budget, completed=min(n_complete, budget)) as task:
        _ask_evaluate_tell(
            study,
            budget,
            batch,
            lambda t: _suggest_rig(t, lo_m, max_mass_ratio),
            _evaluate_trial,
            screen,
            beat,
            workers,
            scheduler,
            levels,
            counts,
            task,
        )
    wall = time.perf_counter() - t0
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    designs = [
        {
            "number": t.number,
            "k_nl": t.params["k_nl"],
            "c_a": t.params["c_a"],
            "mass_ratio": t.params["mass_ratio"],
            **t.user_attrs,
        }
        for t in complete
    ]
    pareto = sorted(
        (
            {
                "number": t.number,
                **t.params,
                **t.user_attrs,
                "mass_ratio": t.values[0],
                "globally_stable_range": t.values[1],
            }
            for t in study.best_trials
        ),
        key=lambda d: d["mass_ratio"],
    )
    rate = {lvl: (60.0 * counts[lvl] / levels[lvl] if levels[lvl] > 0 else None) for lvl in levels}
    return {
        "seed": seed,
        "budget": budget,
        "max_mass_ratio": max_mass_ratio,
        "designs": designs,
        "pareto": pareto,
        "wall_s": wall,
        "evaluated": counts,
        "designs_per_minute_per_core": rate,
    }


def _suggest_rig(trial: Trial, lo_m: float, max_mass_ratio: float) -> dict[str, float]:
    return {
        "k_nl": trial.suggest_float("k_nl", *BOUNDS["k_nl"], log=True),
        "c_a": trial.suggest_float("c_a", *BOUNDS["c_a"], log=True),
        "mass_ratio": trial.suggest_float("mass_ratio", lo_m, max_mass_ratio),
    }


RECORDED = (
    "criterion1",
    "criterion2",
    "criterion3",
    "globally_stable_range",
    "level",
    "wall_s",
    "stable_cycle_intervals",
)


def _ask_evaluate_tell(
    study: Study,
    budget: int,
    batch: int,
    suggest: Callable[[Trial], dict[str, float]],
    evaluate_trial: Callable[[dict[str, float], Any], dict[str, Any]],
    context: Any,
    beat: _Criteria | None,
    workers: int | None,
    scheduler: str | None,
    levels: dict[str, float],
    counts: dict[str, int],
    task: _progress.Task,
    mass_limit: float | None = None,
    objectives: tuple[str, str] = ("mass_ratio", "globally_stable_range"),
    recorded: tuple[str, ...] = RECORDED,
) -> None:
    """The optimisers' loop: ask a batch of trials (their parameters from ``suggest(trial)``), evaluate them in
    parallel (``evaluate_trial(params, context)``, a module-level function for the worker processes), tell
    them back in trial order: the two ``objectives`` (minimised, maximised) and the ``recorded`` keys of each
    result. Constraints: better than ``beat`` on the three criteria, a mass ratio within ``mass_limit``."""
    import optuna

    while len([t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]) < budget:
        done = len([t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE])
        k = min(batch, budget - done)
        trials: list[Trial] = []
        told = 0
        try:
            # Every call on a trial appends to the journal: deferred, an interruption comes between two records
            # (then here), never inside one.
            with interrupts.deferred():
                trials = [study.ask() for _ in range(k)]
                params = [suggest(t) for t in trials]
            scores = parallel_map(evaluate_trial, params, context, workers=workers, scheduler=scheduler, task=task)
            with interrupts.deferred():
                for t, s in zip(trials, scores):
                    for key in recorded:
                        t.set_user_attr(key, s[key])
                    if beat is not None:  # feasible when every constraint is <= 0: better than the reference
                        t.set_constraint("criterion1", beat.criterion1 - s["criterion1"])
                        t.set_constraint("criterion2", beat.criterion2 - s["criterion2"])
                        # a reference to beat has its criterion 3 (a DesignScore scored up to the continuation)
                        t.set_constraint("criterion3", cast(float, beat.criterion3) - (s["criterion3"] or 0.0))
                    if mass_limit is not None:
                        t.set_constraint("mass_ratio", s["mass_ratio"] - mass_limit)
                    levels[s["level"]] += s["wall_s"]
                    counts[s["level"]] += 1
                    study.tell(t, [s[objectives[0]], s[objectives[1]] or 0.0])
                    told += 1
        except BaseException:
            with interrupts.deferred():
                for t in trials[told:]:  # an interruption leaves no RUNNING trial behind in the journal
                    study.tell(t, state=optuna.trial.TrialState.FAIL)
            raise


@dataclass(frozen=True)
class SearchParameter:
    """One searched parameter of a chain: its path (drillnes.physics.Chain.parameter), its bounds, searched
    log-uniformly (``log``) or over whole numbers (``integer``, e.g. ``absorber[0].node``)."""

    path: str
    low: float
    high: float
    log: bool = False
    integer: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ParameterError(f"search of {self.path}: need finite bounds low < high, got {self.low}:{self.high}")
        if self.log and self.low <= 0:
            raise ParameterError(f"search of {self.path}: a log-uniform search needs low > 0, got {self.low}")

    @classmethod
    def parse(cls, text: str) -> SearchParameter:
        """``path=low:high``, optionally ``:log`` or ``:int`` (e.g. ``absorber[0].k_nl=1e-4:1e-2:log``)."""
        path, sep, spec = text.replace(" ", "").partition("=")
        parts = spec.split(":")
        if not sep or len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] not in ("log", "int")):
            raise ParameterError(f"search {text!r}: write path=low:high, optionally :log or :int")
        try:
            low, high = float(parts[0]), float(parts[1])
        except ValueError:
            raise ParameterError(f"search {text!r}: the bounds must be numbers") from None
        kind = parts[2] if len(parts) == 3 else ""
        return cls(path, low, high, log=kind == "log", integer=kind == "int")

    def suggest(self, trial: Trial) -> float:
        if self.integer:
            return trial.suggest_int(self.path, int(math.ceil(self.low)), int(math.floor(self.high)))
        return trial.suggest_float(self.path, self.low, self.high, log=self.log)


def mass_ratio(chain: Chain) -> float:
    """The absorbers' inertia over the nodes' inertia (J_add / (J_u + J_l) on the paper's rig)."""
    return sum(a.J for a in chain.absorbers) / sum(nd.J for nd in chain.nodes)


def default_search(chain: Chain, max_mass_ratio: float = 0.05) -> list[SearchParameter]:
    """The search around a chain's own absorbers: each one's cubic and linear spring and dashpot (those it
    has) a decade either side of the file's value, log-uniform; its inertia up to its share of
    ``max_mass_ratio``; and the node it hangs on, over every node."""
    if not chain.absorbers:
        raise ParameterError("a design search needs a chain with at least one [[absorber]] to place and tune")
    j_nodes = sum(nd.J for nd in chain.nodes)
    share = max_mass_ratio / len(chain.absorbers)
    out: list[SearchParameter] = []
    for j, a in enumerate(chain.absorbers):
        for name in ("k_lin", "k_nl", "c"):
            v = getattr(a, name)
            if v > 0:
                out.append(SearchParameter(f"absorber[{j}].{name}", v / 10, v * 10, log=True))
        out.append(SearchParameter(f"absorber[{j}].J", 0.1 * share * j_nodes, share * j_nodes))
        if chain.n_nodes > 1:
            out.append(SearchParameter(f"absorber[{j}].node", 0, chain.n_nodes - 1, integer=True))
    return out


def chain_design(chain: Chain, params: dict[str, float]) -> Chain:
    """``chain`` with the searched parameters (path -> value) set."""
    for path, value in params.items():
        chain = chain.with_parameter(path, value)
    return chain


def _evaluate_chain_trial(params: dict[str, float], context: dict[str, Any]) -> dict[str, Any]:
    """Evaluate one chain design (a process-pool or Dask task)."""
    design = chain_design(context["chain"], params)
    return {**score_system(design, "continuation"), "mass_ratio": mass_ratio(design)}


def optimize_chain(
    chain: Chain,
    search: list[SearchParameter] | None = None,
    budget: int = 100,
    max_mass_ratio: float = 0.05,
    seed: int = 0,
    storage: str | None = None,
    batch: int | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    sampler: str = "tpe",
    enqueue_start: bool = False,
    beat: _Criteria | None = None,
) -> dict[str, Any]:
    """Multi-objective search over named parameters of a chain (``search``; default :func:`default_search`):
    minimise the mass ratio (:func:`mass_ratio`), maximise the globally stable range of the drive parameter
    over the chain's span (its ``[drive] range``). Designs above ``max_mass_ratio`` are infeasible. Trials
    run in parallel and are told back in order (reproducible from ``seed``); ``storage`` resumes. With
    ``enqueue_start`` the chain's own values are the first design, so the best found is at least as good. With
    ``beat`` (anything with criterion1-3 attributes) the sampler is also told to exceed its three criteria."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study_ranges(chain)  # a chain without a span fails here, before any design
    search = list(search) if search is not None else default_search(chain, max_mass_ratio)
    if not search:
        raise ParameterError("nothing to search: name at least one parameter")
    for sp in search:
        chain.parameter(sp.path)  # a bad path fails before any design
    study = _create_study(f"drillnes-chain-seed{seed}", sampler, seed, budget, storage)
    if enqueue_start and not study.trials:
        with interrupts.deferred():  # its records reach the journal whole
            study.enqueue_trial(_values_of(chain, search))
    levels: dict[str, float] = {"linear": 0.0, "continuation": 0.0}
    counts: dict[str, int] = {"linear": 0, "continuation": 0}
    t0 = time.perf_counter()

    def suggest(trial: Trial) -> dict[str, float]:
        return {sp.path: sp.suggest(trial) for sp in search}

    with _progress.task("optimisation: designs", total=budget) as task:
        _ask_evaluate_tell(
            study,
            budget,
            batch or max(1, workers or 2),
            suggest,
            _evaluate_chain_trial,
            {"chain": chain},
            beat,
            workers,
            scheduler,
            levels,
            counts,
            task,
            mass_limit=max_mass_ratio,
        )
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    designs = [
        {"number": t.number, "params": dict(t.params), "mass_ratio": t.values[0], **t.user_attrs} for t in complete
    ]
    feasible = [d for d in designs if d["mass_ratio"] <= max_mass_ratio]
    pareto = _pareto(feasible)
    rate = {lvl: (60.0 * counts[lvl] / levels[lvl] if levels[lvl] > 0 else None) for lvl in levels}
    return {
        "seed": seed,
        "budget": budget,
        "max_mass_ratio": max_mass_ratio,
        "search": [asdict(sp) for sp in search],
        "designs": designs,
        "pareto": pareto,
        "best": max(feasible, key=lambda d: d["globally_stable_range"] or 0.0) if feasible else None,
        "wall_s": time.perf_counter() - t0,
        "evaluated": counts,
        "designs_per_minute_per_core": rate,
    }


def _values_of(chain: Chain, search: list[SearchParameter]) -> dict[str, float]:
    """The chain's own values of the searched parameters (an Optuna trial to enqueue)."""
    return {sp.path: (int(chain.parameter(sp.path)) if sp.integer else chain.parameter(sp.path)) for sp in search}


def _pareto(designs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The designs no other one beats on both objectives (less mass, wider globally stable range)."""

    def rng(d: dict[str, Any]) -> float:
        return d["globally_stable_range"] or 0.0

    front = [
        d
        for d in designs
        if not any(
            o["mass_ratio"] <= d["mass_ratio"]
            and rng(o) >= rng(d)
            and (o["mass_ratio"] < d["mass_ratio"] or rng(o) > rng(d))
            for o in designs
        )
    ]
    return sorted(front, key=lambda d: d["mass_ratio"])


def best_design(result: dict[str, Any], reference: DesignScore | None = None) -> dict[str, Any] | None:
    """The design with the widest globally stable range that beats ``reference`` on all three criteria
    (or simply the widest range without a reference)."""
    cands = [d for d in result["designs"] if d.get("criterion3") is not None]
    if reference is not None:
        cands = [
            d
            for d in cands
            if d["criterion1"] > reference.criterion1
            and d["criterion2"] > reference.criterion2
            and d["criterion3"] > reference.criterion3
        ]
    return max(cands, key=lambda d: d["globally_stable_range"]) if cands else None


def uncertain_friction(model: Chain) -> tuple[str, ...]:
    """The friction parameters robustness varies: those of the bit's contact that are not zero (on the paper's
    rig the lower disc's identified T_sl, T_cbl, omega_sl, delta_sl, b_l), by their preset's names or paths."""
    contact = model.nodes[-1].contact
    if contact is None:
        raise ParameterError("robustness varies the bit's friction; this chain's last node has no contact")
    return tuple(
        model.names.parameter_name(f"node[{model.n_nodes - 1}].friction.{k}")
        for k in ("T_s", "T_c", "omega_s", "delta", "b")
        if getattr(contact, k) not in (None, 0.0)
    )


def friction_samples(
    model: Chain, parameters: tuple[str, ...], n: int, rel_std: float, seed: int
) -> list[dict[str, float]]:
    """``n`` draws of the friction ``parameters`` (paths or preset names), each normal with relative standard
    deviation ``rel_std`` around the model's value, truncated at +-3 sigma (reproducible from ``seed``)."""
    nominal = {k: model.parameter(k) for k in parameters}
    rng = np.random.default_rng(seed)
    samples: list[dict[str, float]] = []
    for _ in range(n):
        z = np.clip(rng.standard_normal(len(parameters)), -3, 3)
        samples.append({k: nominal[k] * (1 + rel_std * zi) for k, zi in zip(parameters, z)})
    return samples


def robustness(
    model: Chain,
    n: int = 20,
    rel_std: float = 0.05,
    seed: int = 0,
    drop_pp: float = 5.0,
    parameters: tuple[str, ...] | None = None,
    settings: ContinuationSettings = ContinuationSettings(max_points=600),
    workers: int | None = None,
    scheduler: str | None = None,
) -> dict[str, Any]:
    """Monte Carlo over friction ``parameters`` (default :func:`uncertain_friction`), each normal with relative
    standard deviation ``rel_std`` around the model's value (truncated at +-3 sigma), propagated to the three
    criteria. The design is flagged when more than 20 % of the samples lose more than ``drop_pp`` percentage
    points of criterion 3 against the nominal friction. ``design`` is the model's absorbers
    (:meth:`Chain.absorber_parameters`), ``nominal`` their score at the nominal friction with their mass ratio."""
    parameters = tuple(parameters or uncertain_friction(model))
    samples = friction_samples(model, parameters, n, rel_std, seed)
    tasks: list[dict[str, Any]] = [{"model": model, "friction": s, "settings": settings} for s in samples]
    with _progress.task("robustness: the nominal friction"):
        nominal_score = score_system(model, "continuation", settings)
    with _progress.task("robustness: friction draws", total=n) as task:
        scores = parallel_map(_robust_sample, tasks, None, workers=workers, scheduler=scheduler, task=task)
    design = model.absorber_parameters()
    out: dict[str, Any] = {
        "design": design,
        "n": n,
        "rel_std": rel_std,
        "seed": seed,
        "parameters": list(parameters),
        "samples": [
            {**t["friction"], **{k: s[k] for k in ("criterion1", "criterion2", "criterion3")}}
            for t, s in zip(tasks, scores)
        ],
    }
    for c in ("criterion1", "criterion2", "criterion3"):
        vals = np.array([s[c] for s in scores], float)
        out[c] = {
            "mean": float(vals.mean()),
            "std": float(vals.std(ddof=1)) if n > 1 else 0.0,
            "min": float(vals.min()),
            "max": float(vals.max()),
        }
    drops = np.array([nominal_score["criterion3"] - s["criterion3"] for s in scores])
    out["share_losing_criterion3"] = float(np.mean(drops > drop_pp))
    out["flagged"] = bool(out["share_losing_criterion3"] > 0.2)
    # The nominal design's score as a DesignScore reads: not checked by basin grids here.
    out["nominal"] = {**design, "mass_ratio": mass_ratio(model), **nominal_score, "verified": None}
    return out


def _robust_sample(task: dict[str, Any], _screen: object = None) -> dict[str, Any]:
    return score_system(chain_design(task["model"], task["friction"]), "continuation", task["settings"])


def tuned_absorbers(model: Chain, u_tune: float | None = None) -> tuple[Chain, float]:
    """The model with each NES or absorber turned into a linear TMD of the same inertia, dashpot and node, its
    spring tuned to the limit cycle of the bare drill string at drive value ``u_tune`` (default: the model's
    own; 2 V on the paper's rig): k_lin = J (2 pi / T_LC)^2, k_nl = 0. Returns it and T_LC."""
    from .periodic import find_periodic_orbit

    if not model.absorbers:
        raise ParameterError(f"a TMD comparison needs a model with an {model.names.absorber}")
    orbit = find_periodic_orbit(without_absorbers(model), u_tune)
    omega = 2 * math.pi / orbit.period
    absorbers = tuple(replace(a, k_nl=0.0, k_lin=a.J * omega**2) for a in model.absorbers)
    return replace(model, absorbers=absorbers), orbit.period


def save_json(obj: dict[str, Any], path: str | Path) -> None:
    """Write ``obj`` as JSON atomically, marked as drillnes output (its ``drillnes_version`` key); a file already
    at ``path`` is replaced only if drillnes wrote it."""
    from .io import OUTPUT_MARK, atomic_write_text, check_target
    from .version import __version__

    check_target(path)
    marked = {**obj, OUTPUT_MARK: obj.get(OUTPUT_MARK, __version__)}
    atomic_write_text(
        Path(path), json.dumps(marked, indent=1, default=lambda o: o.item() if hasattr(o, "item") else str(o))
    )


# -- a field well: the range of set points without stick-slip, and where an absorber helps ---------------------
def stick_free_range(
    chain: Chain,
    set_points: npt.ArrayLike,
    t_end: float = 120.0,
    tail: float = 40.0,
    workers: int | None = None,
    scheduler: str | None = None,
) -> dict[str, Any]:
    """Which drive set points (``set_points``, ascending, in the drive parameter's unit) a chain reaches from rest
    and then turns at without stick-slip: the bit never sticks over the last ``tail`` seconds of a run of
    ``t_end``. ``range`` is the total width of the set-point cells (halfway to the neighbours) that do."""
    from .batch import BatchSettings, run_batch

    u = np.asarray(set_points, dtype=float)
    if u.ndim != 1 or u.size < 2 or np.any(np.diff(u) <= 0):
        raise ParameterError("stick_free_range needs at least two ascending set points")
    settings = BatchSettings(t_end=t_end, tail=tail, chunk_size=1)
    summary = run_batch(
        chain,
        u,
        np.zeros((u.size, chain.n_states)),
        settings,
        description="set points: stick-slip or not",
        workers=workers,
        scheduler=scheduler,
    )
    free = (summary["stick_fraction"] == 0.0) & (summary["bit_min"] > 0.0)
    edges = np.concatenate([[u[0]], 0.5 * (u[:-1] + u[1:]), [u[-1]]])
    return {
        "set_points": u.tolist(),
        "stick_free": free.tolist(),
        "bit_stick_fraction": summary["stick_fraction"].tolist(),
        "range": float(np.sum(np.diff(edges)[free])),
        "t_end": t_end,
        "tail": tail,
    }


def with_absorbers_at_rest(bare: Chain, design: Chain, x_bare: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """A state of ``design`` (``bare`` with absorbers added) made from a state of ``bare``: each absorber
    untwisted and turning with its node, the nodes and the drive as in ``x_bare``."""
    if design.n_nodes != bare.n_nodes or bare.absorbers:
        raise ParameterError("the design must be the bare chain with absorbers added")
    n = bare.n_nodes
    x_bare = np.asarray(x_bare, dtype=float)
    absorbers = [v for a in design.absorbers for v in (0.0, x_bare[bare.omega_index(a.node % n)])]
    return np.concatenate([x_bare[: 2 * n - 1], absorbers, x_bare[2 * n - 1 :]])


def well_basin_check(
    bare: Chain,
    design: Chain,
    set_point: float,
    n_phases: int = 6,
    t_end: float = 120.0,
    tail: float = 40.0,
    workers: int | None = None,
    scheduler: str | None = None,
) -> dict[str, Any]:
    """Does a design's steady rotation at ``set_point`` attract more than the start from rest? The design
    (``bare`` with absorbers) is started from ``n_phases`` states of the bare string's own run at that set point,
    spread over its last ``tail`` seconds (phases of its stick-slip cycle when it has one), each absorber
    untwisted and turning with its node, and run ``t_end`` s on. ``fraction`` is the share of them that rotate
    without stick-slip over the last ``tail`` seconds (the criterion of :func:`stick_free_range`)."""
    from .batch import BatchSettings, run_batch
    from .integrate import simulate
    from .steady import string_summary

    run = simulate(bare, set_point, t_end)
    bare_sticks = (string_summary(run, t_end - tail)["stick_fraction_per_node"][-1] or 0.0) > 0.0
    times = t_end - tail + tail * np.arange(n_phases) / n_phases
    starts = np.array([with_absorbers_at_rest(bare, design, run.y[:, np.searchsorted(run.t, t)]) for t in times])
    summary = run_batch(
        design,
        np.full(n_phases, float(set_point)),
        starts,
        BatchSettings(t_end=t_end, tail=tail, chunk_size=1),
        description="basin check: from the bare string's states",
        workers=workers,
        scheduler=scheduler,
    )
    free = (summary["stick_fraction"] == 0.0) & (summary["bit_min"] > 0.0)
    return {
        "set_point": float(set_point),
        "starts": "the bare string's stick-slip cycle" if bare_sticks else "the bare string's steady rotation",
        "start_times": times.tolist(),
        "stick_free": free.tolist(),
        "fraction": float(np.mean(free)),
        "t_end": t_end,
        "tail": tail,
    }


def scaled_set3(bha_inertia: float, period_ratio: float, md: float) -> dict[str, float]:
    """The paper's NES set 3 scaled to a well: its inertia the same share of the BHA's inertia as of the rig's
    (J_add / (J_u + J_l) = 5 %), time stretched by ``period_ratio`` (the well's stick-slip period over the rig's
    at 2 V): c scales as inertia / time and k_nl as inertia / time^2 (angles kept). Returns an absorber's
    values at measured depth ``md``."""
    from .physics.presets import NES_PRESETS

    s3 = NES_PRESETS["set3"]
    ratio = s3.J / _rig_inertia()
    beta = ratio * bha_inertia / s3.J
    return {"md": md, "J": s3.J * beta, "k_nl": s3.k_nl * beta / period_ratio**2, "c": s3.c * beta / period_ratio}


def _evaluate_well_trial(params: dict[str, float], context: dict[str, Any]) -> dict[str, Any]:
    design = chain_design(context["chain"], params)
    t0 = time.perf_counter()
    r = stick_free_range(design, context["set_points"], context["t_end"], context["tail"], workers=1)
    return {
        "absorber_inertia": sum(a.J for a in design.absorbers),
        "stick_free_range": r["range"],
        "stick_free": r["stick_free"],
        "bit_stick_fraction": r["bit_stick_fraction"],
        "level": "continuation",
        "wall_s": time.perf_counter() - t0,
    }


def well_search(chain: Chain, bha_inertia: float, max_share: float = 0.05) -> list[SearchParameter]:
    """The search of a well's absorbers: each one's node (below the top drive), its cubic spring and dashpot a
    decade and more either side of its value (log-uniform), and its inertia up to its share of ``max_share``
    of the BHA's inertia."""
    out: list[SearchParameter] = []
    share = max_share * bha_inertia / max(1, len(chain.absorbers))
    for j, a in enumerate(chain.absorbers):
        out += [
            SearchParameter(f"absorber[{j}].node", 1, chain.n_nodes - 1, integer=True),
            SearchParameter(f"absorber[{j}].k_nl", a.k_nl / 30, a.k_nl * 30, log=True),
            SearchParameter(f"absorber[{j}].c", a.c / 10, a.c * 10, log=True),
            SearchParameter(f"absorber[{j}].J", 0.2 * share, share),
        ]
    return out


def optimize_well(
    chain: Chain,
    search: list[SearchParameter],
    set_points: Iterable[float],
    budget: int = 20,
    seed: int = 0,
    t_end: float = 120.0,
    tail: float = 40.0,
    storage: str | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
) -> dict[str, Any]:
    """Where and how an absorber helps a well most: Optuna's TPE sampler over ``search`` (:func:`well_search`),
    maximising the range of set points without stick-slip (:func:`stick_free_range`) and minimising the
    absorbers' inertia. The chain's own absorbers are the first design. Designs are evaluated in parallel, told
    back in order (reproducible from ``seed``)."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    for sp in search:
        chain.parameter(sp.path)
    study = _create_study(f"drillnes-well-seed{seed}", "tpe", seed, budget, storage)
    if not study.trials:  # the starting design first: the best found is at least as good
        with interrupts.deferred():  # its records reach the journal whole
            study.enqueue_trial(_values_of(chain, search))
    levels: dict[str, float] = {"linear": 0.0, "continuation": 0.0}
    counts: dict[str, int] = {"linear": 0, "continuation": 0}
    t0 = time.perf_counter()
    context: dict[str, Any] = {"chain": chain, "set_points": list(map(float, set_points)), "t_end": t_end, "tail": tail}
    with _progress.task("well design: designs", total=budget) as task:
        _ask_evaluate_tell(
            study,
            budget,
            max(1, workers or 2),
            lambda t: {sp.path: sp.suggest(t) for sp in search},
            _evaluate_well_trial,
            context,
            None,
            workers,
            scheduler,
            levels,
            counts,
            task,
            objectives=("absorber_inertia", "stick_free_range"),
            recorded=("stick_free_range", "stick_free", "bit_stick_fraction", "wall_s"),
        )
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    designs = [
        {"number": t.number, "params": dict(t.params), "absorber_inertia": t.values[0], **t.user_attrs}
        for t in complete
    ]
    best = max(designs, key=lambda d: (d["stick_free_range"], -d["absorber_inertia"])) if designs else None
    return {
        "seed": seed,
        "budget": budget,
        "search": [asdict(sp) for sp in search],
        "set_points": context["set_points"],
        "t_end": t_end,
        "tail": tail,
        "designs": designs,
        "best": best,
        "wall_s": time.perf_counter() - t0,
    }


def well_design_study(
    well: Well,
    n_absorbers: int = 1,
    n_set_points: int = 12,
    budget: int = 20,
    seed: int = 0,
    t_end: float = 120.0,
    storage: str | None = None,
    verify: bool = True,
    workers: int | None = None,
    scheduler: str | None = None,
) -> dict[str, Any]:
    """The field study of a well (drillnes.physics.Well): the range of set points across its drive's ``range``
    without stick-slip (:func:`stick_free_range`), for the bare string, with the paper's set 3 scaled to it
    (:func:`scaled_set3`, at the bit), and with the best of ``budget`` designs of ``n_absorbers`` NESs of at most
    5 % of the BHA's inertia in all, their depths, springs and inertias searched (:func:`optimize_well`; the
    well's own absorbers are the starting design when it has some). With ``verify``, a small basin grid at the
    best design's lowest stick-free set point checks that steady rotation attracts other initial states too."""
    from .periodic import find_periodic_orbit
    from .physics.well import WellAbsorber
    from .steady import stick_slip_period

    if well.drive.range is None:
        raise ParameterError("the well's [well.drive] needs range = [lo, hi]: the set points to study")
    execution: dict[str, Any] = {"workers": workers, "scheduler": scheduler}
    set_points = np.linspace(*well.drive.range, n_set_points)
    tail = min(40.0, 0.35 * t_end)
    bare = replace(well, absorbers=())
    with _progress.task("well: the bare string's set points"):
        r_bare = stick_free_range(bare.chain(), set_points, t_end, tail, **execution)
    # Set 3 is scaled by the bare well's stick-slip period at the file's set point against the rig's at 2 V.
    from .integrate import simulate

    rig_period = find_periodic_orbit(rig(), 2.0).period
    period = stick_slip_period(simulate(bare.chain(), None, t_end), t_end - tail) or rig_period
    ratio = period / rig_period
    set3 = WellAbsorber(**scaled_set3(well.bha_inertia(), ratio, well.md))
    with _progress.task("well: the paper's set 3, scaled, at the bit"):
        r_set3 = stick_free_range(replace(well, absorbers=(set3,)).chain(), set_points, t_end, tail, **execution)
    start = well.absorbers or tuple(
        WellAbsorber(**scaled_set3(well.bha_inertia() / n_absorbers, ratio, well.md)) for _ in range(n_absorbers)
    )
    chain = replace(well, absorbers=start).chain()
    res = optimize_well(
        chain, well_search(chain, well.bha_inertia()), set_points, budget, seed, t_end, tail, storage, **execution
    )
    best = res["best"]
    if best is not None:
        assert chain.node_md is not None  # a well's chain names its nodes' depths
        best["depths_md"] = [chain.node_md[int(best["params"][f"absorber[{j}].node"])] for j in range(len(start))]
        # The basin check where the design gains most: its lowest stick-free set point the bare string
        # does not turn at without stick-slip (or its lowest stick-free one).
        gained = [u for u, f, b in zip(set_points, best["stick_free"], r_bare["stick_free"]) if f and not b]
        free = gained or [u for u, f in zip(set_points, best["stick_free"]) if f]
        if verify and free:
            best["basin_check"] = well_basin_check(
                bare.chain(), chain_design(chain, best["params"]), float(free[0]), t_end=t_end, tail=tail, **execution
            )
    res.update(
        {
            "no_absorber": r_bare,
            "scaled_set3": {**r_set3, "absorber": asdict(set3)},
            "stick_slip_period": period,
            "period_ratio_to_rig": ratio,
            "bha_inertia": well.bha_inertia(),
        }
    )
    return res

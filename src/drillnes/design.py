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

One pipeline designs absorbers (:func:`design_absorbers`): it scores the references, searches, picks the best
design and verifies it by basins, on a :class:`DesignProblem`. The problems differ as data: the search space,
how a design is scored and verified (:class:`StableRange` on Table 8's terms, :class:`StickFreeRange` for a
well) and the references. :func:`rig_problem` is the NES on the paper's rig by its own names; on any torsional
chain (:func:`chain_problem`) the search runs over named parameters of its model file (``absorber[0].k_nl``,
``absorber[0].J``, the node ``absorber[0].node`` an absorber hangs on, any other path), the criteria over the
span of its drive parameter (drillnes.study.study_ranges), and the mass ratio is the absorbers' inertia over
the nodes' inertia; :func:`well_design_study` designs a well's absorbers for set points without stick-slip.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, cast

import numpy as np
import numpy.typing as npt

from . import interrupts
from . import progress as _progress
from .continuation import ContinuationSettings, extend_diagram
from .errors import ParameterError
from .paper import CRITERION2_RANGE
from .physics import Absorber, Chain
from .physics.presets import NES_PRESETS, nes, rig
from .pools import parallel_map
from .study import criterion3, diagram_of, linear_criteria, study_ranges, without_absorbers

if TYPE_CHECKING:
    from optuna import Study
    from optuna.samplers import BaseSampler
    from optuna.trial import FrozenTrial, Trial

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


@dataclass(kw_only=True)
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
    return DesignScore(k_nl=absorber.k_nl, J_add=absorber.J, c_a=absorber.c, mass_ratio=mass_ratio(model), **s)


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
        for drive_value in values:
            ds = basin_grid(model, float(drive_value), (grid, grid), **execution)
            f = json.loads(ds.attrs["fractions"])
            checks.append({model.drive_label: float(drive_value), "equilibrium_fraction": f["equilibrium"]["fraction"]})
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


def chain_design(chain: Chain, params: Mapping[str, float]) -> Chain:
    """``chain`` with the searched parameters (path -> value) set."""
    for path, value in params.items():
        chain = chain.with_parameter(path, value)
    return chain


def _values_of(chain: Chain, search: Sequence[SearchParameter]) -> dict[str, float]:
    """The chain's own values of the searched parameters (an Optuna trial to enqueue)."""
    return {sp.path: (int(chain.parameter(sp.path)) if sp.integer else chain.parameter(sp.path)) for sp in search}


def _rig_inertia() -> float:
    """J_u + J_l of the paper's rig [kg m^2]: what its mass ratio divides by."""
    return sum(nd.J for nd in rig().nodes)


def rig_design(chain: Chain, params: Mapping[str, float]) -> Chain:
    """The rig ``chain`` with the NES of the paper's names: ``k_nl``, ``c_a`` and ``mass_ratio``
    (J_add / (J_u + J_l)) on its lower disc."""
    j_nodes = sum(nd.J for nd in chain.nodes)
    return replace(chain, absorbers=(nes(params["k_nl"], params["mass_ratio"] * j_nodes, params["c_a"]),))


RECORDED = (
    "criterion1",
    "criterion2",
    "criterion3",
    "globally_stable_range",
    "level",
    "wall_s",
    "stable_cycle_intervals",
)


@dataclass(frozen=True, kw_only=True)
class StableRange:
    """A design scored on Table 8's terms: minimise the mass ratio (:func:`mass_ratio`), maximise the globally
    stable range of the drive parameter (:func:`score_system`). A design whose linear criteria 1 and 2 fall
    below ``screen`` skips the continuation and scores a range of 0. Verified: basin grids beyond the last
    stable cycle (:func:`verify_system`) for the Pareto designs and the best."""

    screen: tuple[float, float] | None = None
    settings: ContinuationSettings = field(default_factory=lambda: ContinuationSettings(max_points=600))
    objectives: ClassVar[tuple[str, str]] = ("mass_ratio", "globally_stable_range")
    recorded: ClassVar[tuple[str, ...]] = RECORDED

    def score(self, design: Chain) -> dict[str, Any]:
        """One trial's score (a process-pool or Dask task): the linear screen, the continuation if it passes."""
        if self.screen is not None:
            linear = score_system(design, "linear")
            if not (linear["criterion1"] >= self.screen[0] and linear["criterion2"] >= self.screen[1]):
                return {**linear, "mass_ratio": mass_ratio(design)}
        return self.score_reference(design)

    def score_reference(self, design: Chain, **execution: Any) -> dict[str, Any]:
        """A reference design's score: always up to the continuation."""
        return {**score_system(design, "continuation", self.settings), "mass_ratio": mass_ratio(design)}

    def verify(
        self,
        problem: DesignProblem,
        pareto: list[dict[str, Any]],
        best: dict[str, Any] | None,
        references: Mapping[str, dict[str, Any]],
        **execution: Any,
    ) -> dict[str, dict[str, Any]]:
        """Basin grids of the Pareto designs and the best, those scored up to the continuation; sets their
        ``verified``. Returns the checks by trial number."""
        todo = [d for d in pareto + ([best] if best is not None else []) if d.get("criterion3") is not None]
        checks: dict[str, dict[str, Any]] = {}
        with _progress.task("basin checks of the Pareto designs", total=len(todo)) as task:
            for d in todo:
                if "verified" not in d:  # the best design may be on the Pareto front too
                    params = problem.params_of(d)
                    with _progress.task("basin check of " + ", ".join(f"{k}={v:.4g}" for k, v in params.items())):
                        check = verify_system(problem.design(params), d["stable_cycle_intervals"], **execution)
                    d["verified"] = check["verified"]
                    checks[str(d["number"])] = check
                task.advance()
        return checks


@dataclass(frozen=True, kw_only=True)
class StickFreeRange:
    """A design scored in the field: minimise the absorbers' inertia, maximise the range of ``set_points``
    turned at without stick-slip (:func:`stick_free_range`). Verified: the best design started from the states
    of the ``bare`` reference's run (:func:`well_basin_check`) at its lowest stick-free set point that the bare
    string does not turn at without stick-slip (else its lowest stick-free one)."""

    set_points: tuple[float, ...]
    t_end: float = 120.0
    tail: float = 40.0
    bare: str = "no_absorber"
    objectives: ClassVar[tuple[str, str]] = ("absorber_inertia", "stick_free_range")
    recorded: ClassVar[tuple[str, ...]] = ("stick_free_range", "stick_free", "bit_stick_fraction", "wall_s")

    def score(self, design: Chain) -> dict[str, Any]:
        """One trial's score (a process-pool or Dask task)."""
        t0 = time.perf_counter()
        r = stick_free_range(design, self.set_points, self.t_end, self.tail, workers=1)
        return {
            "absorber_inertia": sum(a.J for a in design.absorbers),
            "stick_free_range": r["range"],
            "stick_free": r["stick_free"],
            "bit_stick_fraction": r["bit_stick_fraction"],
            "level": "continuation",
            "wall_s": time.perf_counter() - t0,
        }

    def score_reference(self, design: Chain, **execution: Any) -> dict[str, Any]:
        """A reference design's set points without stick-slip, run in parallel."""
        return stick_free_range(design, self.set_points, self.t_end, self.tail, **execution)

    def verify(
        self,
        problem: DesignProblem,
        pareto: list[dict[str, Any]],
        best: dict[str, Any] | None,
        references: Mapping[str, dict[str, Any]],
        **execution: Any,
    ) -> dict[str, dict[str, Any]]:
        """The basin check of the best design; sets its ``basin_check``. Returns it by trial number."""
        if best is None:
            return {}
        bare = references[self.bare]["stick_free"]
        gained = [sp for sp, f, b in zip(self.set_points, best["stick_free"], bare) if f and not b]
        free = gained or [sp for sp, f in zip(self.set_points, best["stick_free"]) if f]
        if not free:
            return {}
        best["basin_check"] = well_basin_check(
            problem.references[self.bare],
            problem.design(problem.params_of(best)),
            float(free[0]),
            t_end=self.t_end,
            tail=self.tail,
            **execution,
        )
        return {str(best["number"]): best["basin_check"]}


@dataclass(frozen=True, kw_only=True)
class DesignProblem:
    """What :func:`design_absorbers` searches: the ``model``, the ``search`` over its parameters (the Optuna
    parameters by their names), how a trial's values make a design (``to_design(model, values)``), how a design
    is scored and verified (``objective``), and the ``references`` scored beside the search (name -> model).
    The best design is the one with the widest range (then the least inertia) within ``max_mass_ratio`` (where
    ``constrain_mass``) that beats the reference named ``best_beats`` on the three criteria (where given).
    ``beat`` (anything with criteria 1-3) is told to the sampler as constraints to exceed. With
    ``enqueue_start`` the model's own values are the first trial. ``flat_params``: the records list the
    parameters by name beside the scores (the rig's k_nl, c_a, mass_ratio), else under ``params``."""

    model: Chain
    search: tuple[SearchParameter, ...]
    objective: StableRange | StickFreeRange
    study: str  # the Optuna study's name, "{seed}" replaced by the seed (a journal holds a study per name)
    title: str = "optimisation"
    to_design: Callable[[Chain, Mapping[str, float]], Chain] = chain_design
    flat_params: bool = False
    max_mass_ratio: float | None = None
    constrain_mass: bool = True
    beat: _Criteria | None = None
    best_beats: str | None = None
    enqueue_start: bool = False
    references: Mapping[str, Chain] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.search:
            raise ParameterError("nothing to search: name at least one parameter")
        if self.best_beats is not None and self.best_beats not in self.references:
            raise ParameterError(f"the best design beats {self.best_beats!r}, which is not a reference")
        taken = set(DesignResult.__dataclass_fields__) & set(self.references)
        if taken:
            raise ParameterError(f"a reference cannot be named {', '.join(sorted(taken))}: a result's key")

    def design(self, params: Mapping[str, float]) -> Chain:
        """The model with a trial's values."""
        return self.to_design(self.model, params)

    def params_of(self, record: Mapping[str, Any]) -> dict[str, float]:
        """A design record's searched values, by name."""
        return {sp.path: record[sp.path] for sp in self.search} if self.flat_params else dict(record["params"])

    def record(self, trial: FrozenTrial, front: bool = False) -> dict[str, Any]:
        """A trial as a design record: its number, values, first objective and recorded scores; on the Pareto
        ``front`` both objectives as told."""
        first, second = self.objective.objectives
        params = dict(trial.params) if self.flat_params else {"params": dict(trial.params)}
        out = {"number": trial.number, first: trial.values[0], **params, **trial.user_attrs}
        return {**out, first: trial.values[0], second: trial.values[1]} if front else out


@dataclass(frozen=True, kw_only=True)
class DesignResult:
    """What :func:`design_absorbers` found: the references' scores (by name), every design searched and the
    Pareto front among the feasible ones (records of :meth:`DesignProblem.record`), the best design (or None),
    the basin checks of the designs verified (by trial number), and the run's costs."""

    seed: int
    budget: int
    max_mass_ratio: float | None
    search: tuple[SearchParameter, ...]
    references: dict[str, dict[str, Any]]
    designs: list[dict[str, Any]]
    pareto: list[dict[str, Any]]
    best: dict[str, Any] | None
    verification: dict[str, dict[str, Any]]
    wall_s: float
    evaluated: dict[str, int]
    designs_per_minute_per_core: dict[str, float | None]

    def as_dict(self) -> dict[str, Any]:
        """The result as JSON-ready values: each reference's score under its name beside the other fields."""
        out = asdict(self)
        return {**{k: v for k, v in out.items() if k != "references"}, **out["references"]}


def design_absorbers(
    problem: DesignProblem,
    budget: int,
    *,
    seed: int = 0,
    storage: str | None = None,
    sampler: str = "tpe",
    batch: int | None = None,
    verify: bool = True,
    scored_references: Mapping[str, Mapping[str, Any]] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
) -> DesignResult:
    """The design pipeline: score the ``problem``'s references (those in ``scored_references`` taken as
    scored), search ``budget`` designs with Optuna's multivariate TPE sampler (``sampler="tpe"``, sample-efficient
    for expensive objectives) or NSGA-II (``"nsga2"``), pick the best design and, with ``verify``, check it (and
    on Table 8's terms the Pareto designs) by basins. Trials are asked in batches (``batch``, default the
    workers), evaluated in parallel (local processes or Dask) and told back in trial order, so a run is
    reproducible from ``seed``; with ``storage`` (a journal file) an interrupted run resumes where it stopped."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    execution: dict[str, Any] = {"workers": workers, "scheduler": scheduler}
    objective = problem.objective
    study = _create_study(problem.study.format(seed=seed), sampler, seed, budget, storage)  # refuses a bad journal
    references = {k: dict(v) for k, v in (scored_references or {}).items() if k in problem.references}
    for name, model in problem.references.items():
        if name not in references:
            with _progress.task(f"reference design {name}: scores"):
                references[name] = objective.score_reference(model, **execution)
    if problem.enqueue_start and not study.trials:  # the starting design first: the best is at least as good
        with interrupts.deferred():  # its records reach the journal whole
            study.enqueue_trial(_values_of(problem.model, problem.search))
    levels: dict[str, float] = {"linear": 0.0, "continuation": 0.0}
    counts: dict[str, int] = {"linear": 0, "continuation": 0}
    t0 = time.perf_counter()
    n_complete = len(_complete(study))
    if n_complete:
        _progress.message(f"{problem.title}: {min(n_complete, budget)} of {budget} designs loaded from {storage}")
    with _progress.task(f"{problem.title}: designs", total=budget, completed=min(n_complete, budget)) as task:
        _ask_evaluate_tell(study, problem, budget, batch or max(1, workers or 2), levels, counts, task, **execution)
    wall = time.perf_counter() - t0
    trials = _complete(study)
    designs = [problem.record(t) for t in trials]
    pareto = sorted(
        (problem.record(t, front=True) for t in study.best_trials), key=lambda d: d[objective.objectives[0]]
    )
    best = _best(problem, designs, references)
    verification = objective.verify(problem, pareto, best, references, **execution) if verify else {}
    return DesignResult(
        seed=seed,
        budget=budget,
        max_mass_ratio=problem.max_mass_ratio,
        search=problem.search,
        references=references,
        designs=designs,
        pareto=pareto,
        best=best,
        verification=verification,
        wall_s=wall,
        evaluated=counts,
        designs_per_minute_per_core={
            lvl: (60.0 * counts[lvl] / levels[lvl] if levels[lvl] > 0 else None) for lvl in levels
        },
    )


def _complete(study: Study) -> list[FrozenTrial]:
    from optuna.trial import TrialState

    return [t for t in study.trials if t.state == TrialState.COMPLETE]


def _best(
    problem: DesignProblem, designs: list[dict[str, Any]], references: Mapping[str, Mapping[str, Any]]
) -> dict[str, Any] | None:
    """The widest-range design (then the one of least inertia) within the mass limit that beats the reference
    ``problem.best_beats`` on all three criteria (where named)."""
    first, second = problem.objective.objectives
    cands = designs
    if problem.constrain_mass and problem.max_mass_ratio is not None:
        cands = [d for d in cands if d[first] <= problem.max_mass_ratio]
    if problem.best_beats is not None:
        ref = references[problem.best_beats]
        cands = [
            d
            for d in cands
            if d.get("criterion3") is not None
            and d["criterion1"] > ref["criterion1"]
            and d["criterion2"] > ref["criterion2"]
            and d["criterion3"] > ref["criterion3"]
        ]
    return max(cands, key=lambda d: (d[second] or 0.0, -d[first])) if cands else None


def _evaluate_trial(params: dict[str, float], problem: DesignProblem) -> dict[str, Any]:
    """Score one trial's design (a process-pool or Dask task)."""
    return problem.objective.score(problem.design(params))


def _ask_evaluate_tell(
    study: Study,
    problem: DesignProblem,
    budget: int,
    batch: int,
    levels: dict[str, float],
    counts: dict[str, int],
    task: _progress.Task,
    workers: int | None,
    scheduler: str | None,
) -> None:
    """The search's loop: ask a batch of trials, evaluate them in parallel, tell them back in trial order: the
    two objectives (minimised, maximised) and the recorded scores of each. Constraints: better than
    ``problem.beat`` on the three criteria, the first objective within ``problem.max_mass_ratio`` (where
    ``constrain_mass``)."""
    from optuna.trial import TrialState

    objective, beat = problem.objective, problem.beat
    mass_limit = problem.max_mass_ratio if problem.constrain_mass else None
    while len(_complete(study)) < budget:
        k = min(batch, budget - len(_complete(study)))
        trials: list[Trial] = []
        told = 0
        try:
            # Every call on a trial appends to the journal: deferred, an interruption comes between two records
            # (then here), never inside one.
            with interrupts.deferred():
                trials = [study.ask() for _ in range(k)]
                params = [{sp.path: sp.suggest(t) for sp in problem.search} for t in trials]
            scores = parallel_map(_evaluate_trial, params, problem, workers=workers, scheduler=scheduler, task=task)
            with interrupts.deferred():
                for t, s in zip(trials, scores):
                    for key in objective.recorded:
                        t.set_user_attr(key, s[key])
                    if beat is not None:  # feasible when every constraint is <= 0: better than the reference
                        t.set_constraint("criterion1", beat.criterion1 - s["criterion1"])
                        t.set_constraint("criterion2", beat.criterion2 - s["criterion2"])
                        # a reference to beat has its criterion 3 (a score up to the continuation)
                        t.set_constraint("criterion3", cast(float, beat.criterion3) - (s["criterion3"] or 0.0))
                    if mass_limit is not None:
                        t.set_constraint("mass_ratio", s["mass_ratio"] - mass_limit)
                    levels[s["level"]] += s["wall_s"]
                    counts[s["level"]] += 1
                    study.tell(t, [s[objective.objectives[0]], s[objective.objectives[1]] or 0.0])
                    told += 1
        except BaseException:
            with interrupts.deferred():
                for t in trials[told:]:  # an interruption leaves no RUNNING trial behind in the journal
                    study.tell(t, state=TrialState.FAIL)
            raise


def rig_problem(max_mass_ratio: float = 0.05, beat: Absorber | _Criteria | None = None) -> DesignProblem:
    """The NES on the paper's rig, by its own names (:data:`BOUNDS`): k_nl and c_a log-uniform, the mass ratio
    J_add / (J_u + J_l) up to ``max_mass_ratio``. The references are the paper's sets 1 and 3; the best design
    beats set 3. Designs whose linear criteria fall below set 1's (or ``beat``'s: an NES, scored here, or
    anything with criteria 1-3) skip the continuation; with ``beat`` the sampler is told to exceed its three
    criteria."""
    if not 0 < max_mass_ratio <= BOUNDS["mass_ratio"][1] * 4:
        raise ParameterError(f"max_mass_ratio must be in (0, 0.2], got {max_mass_ratio}")
    if isinstance(beat, Absorber):
        with _progress.task("reference design to beat: criteria"):
            beat = evaluate(beat)
    screen = (10.0, 64.0) if beat is None else (beat.criterion1, beat.criterion2)
    return DesignProblem(
        model=rig(),
        search=(
            SearchParameter("k_nl", *BOUNDS["k_nl"], log=True),
            SearchParameter("c_a", *BOUNDS["c_a"], log=True),
            SearchParameter("mass_ratio", BOUNDS["mass_ratio"][0], max_mass_ratio),
        ),
        objective=StableRange(screen=screen),
        study="drillnes-nes-seed{seed}" + ("" if beat is None else "-beat"),
        to_design=rig_design,
        flat_params=True,
        max_mass_ratio=max_mass_ratio,
        constrain_mass=False,  # the search's bound on mass_ratio
        beat=beat,
        best_beats="set3",
        references={name: rig(NES_PRESETS[name]) for name in ("set1", "set3")},
    )


def chain_problem(
    chain: Chain,
    search: Sequence[SearchParameter] | None = None,
    max_mass_ratio: float = 0.05,
    beat: _Criteria | None = None,
    enqueue_start: bool = False,
) -> DesignProblem:
    """Named parameters of a chain (``search``; default :func:`default_search`) against the globally stable
    range of its drive parameter over its span (its ``[drive] range``); designs above ``max_mass_ratio`` are
    infeasible. The reference is the chain's own design (``file_design``). With ``enqueue_start`` it is the
    first trial, so the best found is at least as good; with ``beat`` the sampler is told to exceed its three
    criteria."""
    study_ranges(chain)  # a chain without a span fails here, before any design
    search = tuple(search) if search is not None else tuple(default_search(chain, max_mass_ratio))
    for sp in search:
        chain.parameter(sp.path)  # a bad path fails before any design
    return DesignProblem(
        model=chain,
        search=search,
        objective=StableRange(),
        study="drillnes-chain-seed{seed}",
        max_mass_ratio=max_mass_ratio,
        beat=beat,
        enqueue_start=enqueue_start,
        references={"file_design": chain},
    )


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


def tuned_absorbers(model: Chain, drive_value: float | None = None) -> tuple[Chain, float]:
    """The model with each NES or absorber turned into a linear TMD of the same inertia, dashpot and node, its
    spring tuned to the limit cycle of the bare drill string at drive value ``drive_value`` (default: the model's
    own; 2 V on the paper's rig): k_lin = J (2 pi / T_LC)^2, k_nl = 0. Returns it and T_LC."""
    from .periodic import find_periodic_orbit

    if not model.absorbers:
        raise ParameterError(f"a TMD comparison needs a model with an {model.names.absorber}")
    orbit = find_periodic_orbit(without_absorbers(model), drive_value)
    omega = 2 * math.pi / orbit.period
    absorbers = tuple(replace(a, k_nl=0.0, k_lin=a.J * omega**2) for a in model.absorbers)
    return replace(model, absorbers=absorbers), orbit.period


def save_json(obj: dict[str, Any], path: str | Path) -> None:
    """Write ``obj`` as JSON atomically, marked as drillnes output (its ``drillnes_version`` key); a file already
    at ``path`` is replaced only if drillnes wrote it."""
    from .atomic import atomic_write_text
    from .io import OUTPUT_MARK, check_target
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
    s3 = NES_PRESETS["set3"]
    ratio = s3.J / _rig_inertia()
    beta = ratio * bha_inertia / s3.J
    return {"md": md, "J": s3.J * beta, "k_nl": s3.k_nl * beta / period_ratio**2, "c": s3.c * beta / period_ratio}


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
    without stick-slip (:func:`stick_free_range`), for the bare string (``no_absorber``), with the paper's set 3
    scaled to it (``scaled_set3``: :func:`scaled_set3`, at the bit), and with the best of ``budget`` designs of
    ``n_absorbers`` NESs of at most 5 % of the BHA's inertia in all, their depths, springs and inertias searched
    (:func:`design_absorbers` over :func:`well_search`; the well's own absorbers are the starting design when it
    has some). With ``verify``, a basin check at the best design's lowest stick-free set point checks that
    steady rotation attracts other initial states too (:class:`StickFreeRange`)."""
    from .integrate import simulate
    from .periodic import find_periodic_orbit
    from .physics.well import WellAbsorber
    from .steady import stick_slip_period

    if well.drive.range is None:
        raise ParameterError("the well's [well.drive] needs range = [lo, hi]: the set points to study")
    set_points = tuple(map(float, np.linspace(*well.drive.range, n_set_points)))
    tail = min(40.0, 0.35 * t_end)
    bare = replace(well, absorbers=())
    # Set 3 is scaled by the bare well's stick-slip period at the file's set point against the rig's at 2 V.
    rig_period = find_periodic_orbit(rig(), 2.0).period
    period = stick_slip_period(simulate(bare.chain(), None, t_end), t_end - tail) or rig_period
    ratio = period / rig_period
    set3 = WellAbsorber(**scaled_set3(well.bha_inertia(), ratio, well.md))
    start = well.absorbers or tuple(
        WellAbsorber(**scaled_set3(well.bha_inertia() / n_absorbers, ratio, well.md)) for _ in range(n_absorbers)
    )
    chain = replace(well, absorbers=start).chain()
    search = tuple(well_search(chain, well.bha_inertia()))
    for sp in search:
        chain.parameter(sp.path)
    problem = DesignProblem(
        model=chain,
        search=search,
        objective=StickFreeRange(set_points=set_points, t_end=t_end, tail=tail),
        study="drillnes-well-seed{seed}",
        title="well design",
        enqueue_start=True,
        references={"no_absorber": bare.chain(), "scaled_set3": replace(well, absorbers=(set3,)).chain()},
    )
    res = design_absorbers(
        problem, budget, seed=seed, storage=storage, verify=verify, workers=workers, scheduler=scheduler
    )
    if res.best is not None:
        assert chain.node_md is not None  # a well's chain names its nodes' depths
        res.best["depths_md"] = [
            chain.node_md[int(res.best["params"][f"absorber[{j}].node"])] for j in range(len(start))
        ]
    out = res.as_dict()
    out.update(
        {
            "set_points": list(set_points),
            "t_end": t_end,
            "tail": tail,
            "scaled_set3": {**out["scaled_set3"], "absorber": asdict(set3)},
            "stick_slip_period": period,
            "period_ratio_to_rig": ratio,
            "bha_inertia": well.bha_inertia(),
        }
    )
    return out

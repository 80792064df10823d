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
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from . import progress as _progress
from .batch import parallel_map
from .continuation import ContinuationSettings, Problem, bifurcation_diagram, extend_diagram
from .model import NES, DrillString, Model, ParameterError
from .study import CRITERION2_RANGE, DIAGRAM_RANGE, DIAGRAM_SEEDS, criterion3, linear_criteria

#: Search box: k_nl and c_a log-uniform, J_add as a mass ratio.
BOUNDS = {"k_nl": (3e-4, 0.03), "c_a": (5e-3, 0.05), "mass_ratio": (0.005, 0.05)}
FRICTION_UNCERTAIN = ("T_sl", "T_cbl", "omega_sl", "delta_sl", "b_l")


@dataclass
class DesignScore:
    k_nl: float
    J_add: float
    c_a: float
    mass_ratio: float
    criterion1: float
    criterion2: float
    criterion3: float | None = None
    globally_stable_range: float | None = None   # V within [0, 3.83]
    stable_cycle_intervals: list = field(default_factory=list)
    level: str = "linear"
    verified: bool | None = None
    wall_s: float = 0.0

    def beats(self, other: "DesignScore") -> bool:
        """Better on all three Table 8 criteria."""
        return (self.criterion3 is not None and other.criterion3 is not None and self.criterion1 > other.criterion1
                and self.criterion2 > other.criterion2 and self.criterion3 > other.criterion3)


def _length(intervals, lo, hi):
    return sum(max(0.0, min(b, hi) - max(a, lo)) for a, b in intervals)


def globally_stable_range(model: Model, diagram) -> float:
    """Length [V] of [0, 3.83] with a locally stable equilibrium and no stable limit cycle. On a diagram with
    a branch stopped by max_points it warns (TruncatedBranchWarning): cycles beyond the cut are missing."""
    lo, hi = CRITERION2_RANGE
    unstable = linear_criteria(model)["unstable_intervals"]
    cycles = diagram.stable_cycle_intervals(on_truncation="warn")
    grid = np.linspace(lo, hi, 3831)
    bad = np.zeros(grid.size, bool)
    for a, b in list(unstable) + list(cycles):
        bad |= (grid >= a) & (grid <= b)
    return float((hi - lo) * np.mean(~bad))


def evaluate(nes: NES, level: str = "continuation", drillstring: DrillString = DrillString(),
             settings: ContinuationSettings = ContinuationSettings(max_points=600), diagram=None) -> DesignScore:
    """Score one design up to ``level`` ("linear" or "continuation"). A bifurcation ``diagram`` over u_c
    already computed for this design is used instead of computing one (so a design is scored once)."""
    t0 = time.perf_counter()
    model = Model(drillstring, nes)
    lin = linear_criteria(model)
    score = DesignScore(nes.k_nl, nes.J_add, nes.c_a, nes.J_add / drillstring.J_tot, lin["criterion1"],
                        lin["criterion2"])
    if level == "continuation":
        if diagram is None:
            diagram = bifurcation_diagram(Problem(model, "u"), DIAGRAM_RANGE, settings, seeds=DIAGRAM_SEEDS)
        for _ in range(2):  # a branch stopped by max_points: continue further (4x, then 16x the points)
            diagram = extend_diagram(diagram)
        c3 = criterion3(model, diagram, extend=False)  # warns if still truncated
        score.criterion3 = c3["criterion3"]
        score.stable_cycle_intervals = [list(iv) for iv in c3["stable_cycle_intervals"]]
        score.globally_stable_range = globally_stable_range(model, diagram)
        score.level = "continuation"
    elif level != "linear":
        raise ParameterError(f"unknown evaluation level {level!r}")
    score.wall_s = time.perf_counter() - t0
    return score


def verify(score: DesignScore, grid: int = 12, n_voltages: int = 3, **execution) -> dict:
    """Independent check of a design's claim by brute force: basin grids (Fig. 13 plane) at voltages spread
    over the part of [max(last stable cycle, 1.69), 3.83] V claimed free of stable cycles must reach the
    equilibrium from every grid point."""
    from .batch import basin_grid

    model = Model(nes=NES(score.k_nl, score.J_add, score.c_a))
    start = max([1.69] + [b for _, b in score.stable_cycle_intervals])
    voltages = np.linspace(start + 0.05, 3.8, n_voltages)
    checks = []
    with _progress.task(f"basin check of k_nl={score.k_nl:.4g}, J_add={score.J_add:.4g}, c_a={score.c_a:.4g}: "
                        "voltages", total=len(voltages)) as task:
        for u in voltages:
            ds = basin_grid(model, float(u), (grid, grid), **execution)
            f = json.loads(ds.attrs["fractions"])
            checks.append({"u_c": float(u), "equilibrium_fraction": f["equilibrium"]["fraction"]})
            task.advance()
    ok = all(c["equilibrium_fraction"] == 1.0 for c in checks)
    score.verified = ok
    return {"checks": checks, "verified": ok}


def score_from_record(rec: dict) -> DesignScore:
    """A DesignScore from one of :func:`optimize`'s design records."""
    names = set(DesignScore.__dataclass_fields__)
    return DesignScore(**{"J_add": rec["mass_ratio"] * DrillString().J_tot,
                          **{k: v for k, v in rec.items() if k in names}})


def _design_from_params(params: dict, drillstring: DrillString = DrillString()) -> NES:
    return NES(params["k_nl"], params["mass_ratio"] * drillstring.J_tot, params["c_a"])


def _evaluate_trial(params: dict, screen: dict) -> dict:
    """Evaluate one trial (a process-pool or Dask task): linear screen, continuation if it passes."""
    nes = _design_from_params(params)
    s = evaluate(nes, "linear")
    if s.criterion1 >= screen["criterion1"] and s.criterion2 >= screen["criterion2"]:
        s = evaluate(nes, "continuation")
    return asdict(s)


def optimize(budget: int = 200, max_mass_ratio: float = 0.05, seed: int = 0, storage: str | None = None,
             batch: int | None = None, workers: int | None = None, scheduler: str | None = None,
             screen: dict | None = None, progress=None, sampler: str = "tpe",
             beat: DesignScore | None = None) -> dict:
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
    screen = screen or ({"criterion1": beat.criterion1, "criterion2": beat.criterion2} if beat is not None
                        else {"criterion1": 10.0, "criterion2": 64.0})
    if sampler == "tpe":
        chosen = optuna.samplers.TPESampler(seed=seed, multivariate=True, n_startup_trials=min(20, budget))
    elif sampler == "nsga2":
        chosen = optuna.samplers.NSGAIISampler(seed=seed, population_size=min(20, max(4, budget // 5)))
    else:
        raise ParameterError(f"unknown sampler {sampler!r}; use tpe or nsga2")
    kwargs = {}
    if storage is not None:
        from optuna.storages import JournalStorage
        from optuna.storages.journal import JournalFileBackend

        kwargs = {"storage": JournalStorage(JournalFileBackend(str(storage))), "load_if_exists": True}
    name = f"drillnes-nes-seed{seed}" + ("" if beat is None else "-beat")
    study = optuna.create_study(study_name=name, directions=["minimize", "maximize"],
                                sampler=chosen, **kwargs)
    batch = batch or max(1, workers or 2)
    lo_m = BOUNDS["mass_ratio"][0]
    t0 = time.perf_counter()
    levels = {"linear": 0.0, "continuation": 0.0}
    counts = {"linear": 0, "continuation": 0}
    n_complete = len([t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE])
    if n_complete:
        _progress.message(f"optimisation: {min(n_complete, budget)} of {budget} designs loaded from {storage}")
    with _progress.task("optimisation: designs", total=budget, completed=min(n_complete, budget)) as task:
        _ask_evaluate_tell(study, budget, batch, lo_m, max_mass_ratio, screen, beat, workers, scheduler, levels,
                           counts, progress, task)
    wall = time.perf_counter() - t0
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    designs = [{"number": t.number, "k_nl": t.params["k_nl"], "c_a": t.params["c_a"],
                "mass_ratio": t.params["mass_ratio"], **t.user_attrs} for t in complete]
    pareto = sorted(({"number": t.number, **t.params, **t.user_attrs, "mass_ratio": t.values[0],
                      "globally_stable_range": t.values[1]} for t in study.best_trials), key=lambda d: d["mass_ratio"])
    rate = {lvl: (60.0 * counts[lvl] / levels[lvl] if levels[lvl] > 0 else None) for lvl in levels}
    return {"seed": seed, "budget": budget, "max_mass_ratio": max_mass_ratio, "designs": designs,
            "pareto": pareto, "wall_s": wall, "evaluated": counts, "designs_per_minute_per_core": rate}


def _ask_evaluate_tell(study, budget, batch, lo_m, max_mass_ratio, screen, beat, workers, scheduler, levels,
                       counts, progress, task) -> None:
    """optimize's loop: ask a batch of trials, evaluate them in parallel, tell them back in trial order."""
    import optuna

    while len([t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]) < budget:
        done = len([t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE])
        k = min(batch, budget - done)
        trials = [study.ask() for _ in range(k)]
        params = [{"k_nl": t.suggest_float("k_nl", *BOUNDS["k_nl"], log=True),
                   "c_a": t.suggest_float("c_a", *BOUNDS["c_a"], log=True),
                   "mass_ratio": t.suggest_float("mass_ratio", lo_m, max_mass_ratio)} for t in trials]
        try:
            scores = parallel_map(_evaluate_trial, params, screen, workers=workers, scheduler=scheduler, task=task)
        except BaseException:
            for t in trials:  # an interruption leaves no RUNNING trial behind in the journal
                study.tell(t, state=optuna.trial.TrialState.FAIL)
            raise
        for t, s in zip(trials, scores):
            for key in ("criterion1", "criterion2", "criterion3", "globally_stable_range", "level", "wall_s"):
                t.set_user_attr(key, s[key])
            t.set_user_attr("stable_cycle_intervals", s["stable_cycle_intervals"])
            if beat is not None:  # feasible when every constraint is <= 0: better than the reference
                t.set_constraint("criterion1", beat.criterion1 - s["criterion1"])
                t.set_constraint("criterion2", beat.criterion2 - s["criterion2"])
                t.set_constraint("criterion3", beat.criterion3 - (s["criterion3"] or 0.0))
            levels[s["level"]] += s["wall_s"]
            counts[s["level"]] += 1
            study.tell(t, [s["mass_ratio"], s["globally_stable_range"] or 0.0])
        if progress is not None:
            progress(f"{done + k}/{budget} designs")


def best_design(result: dict, reference: DesignScore | None = None) -> dict | None:
    """The design with the widest globally stable range that beats ``reference`` on all three criteria
    (or simply the widest range without a reference)."""
    cands = [d for d in result["designs"] if d.get("criterion3") is not None]
    if reference is not None:
        cands = [d for d in cands if d["criterion1"] > reference.criterion1 and
                 d["criterion2"] > reference.criterion2 and d["criterion3"] > reference.criterion3]
    return max(cands, key=lambda d: d["globally_stable_range"]) if cands else None


def robustness(nes: NES, n: int = 20, rel_std: float = 0.05, seed: int = 0, drop_pp: float = 5.0,
               settings: ContinuationSettings = ContinuationSettings(max_points=600), workers: int | None = None,
               scheduler: str | None = None) -> dict:
    """Monte Carlo over the identified friction parameters (T_sl, T_cbl, omega_sl, delta_sl, b_l), each normal
    with relative standard deviation ``rel_std`` around Table 2 (truncated at +-3 sigma), propagated to the
    three criteria. The design is flagged when more than 20 % of the samples lose more than ``drop_pp``
    percentage points of criterion 3 against the nominal friction."""
    rng = np.random.default_rng(seed)
    nominal = DrillString()
    samples = []
    for _ in range(n):
        z = np.clip(rng.standard_normal(len(FRICTION_UNCERTAIN)), -3, 3)
        samples.append({k: getattr(nominal, k) * (1 + rel_std * zi) for k, zi in zip(FRICTION_UNCERTAIN, z)})
    tasks = [{"nes": asdict(nes), "friction": s} for s in samples]
    with _progress.task("robustness: friction samples", total=n + 1) as task:
        scores = parallel_map(_robust_sample, tasks, None, workers=workers, scheduler=scheduler, task=task)
        nominal_score = evaluate(nes, "continuation", settings=settings)
        task.advance()
    out = {"design": asdict(nes), "n": n, "rel_std": rel_std, "seed": seed, "nominal": asdict(nominal_score),
           "samples": [{**t["friction"], **{k: s[k] for k in ("criterion1", "criterion2", "criterion3")}}
                       for t, s in zip(tasks, scores)]}
    for c in ("criterion1", "criterion2", "criterion3"):
        vals = np.array([s[c] for s in scores], float)
        out[c] = {"mean": float(vals.mean()), "std": float(vals.std(ddof=1)) if n > 1 else 0.0,
                  "min": float(vals.min()), "max": float(vals.max())}
    drops = np.array([nominal_score.criterion3 - s["criterion3"] for s in scores])
    out["share_losing_criterion3"] = float(np.mean(drops > drop_pp))
    out["flagged"] = bool(out["share_losing_criterion3"] > 0.2)
    return out


def _robust_sample(task: dict, _screen=None) -> dict:
    ds = DrillString(**{**asdict(DrillString()), **task["friction"]})
    return asdict(evaluate(NES(**task["nes"]), "continuation", drillstring=ds))


def tuned_mass_damper(nes: NES, u_tune: float = 2.0, drillstring: DrillString = DrillString()) -> NES:
    """A linear TMD with the NES's inertia and dashpot, its spring tuned to the frequency of the limit cycle
    of the bare drill string at ``u_tune``: k_lin = J_add (2 pi / T_LC)^2."""
    from .periodic import find_periodic_orbit

    orbit = find_periodic_orbit(Model(drillstring), u_tune)
    k_lin = nes.J_add * (2 * math.pi / orbit.period) ** 2
    return NES(k_nl=0.0, J_add=nes.J_add, c_a=nes.c_a, k_lin=k_lin)


def save_json(obj: dict, path: str | Path) -> None:
    from .io import atomic_write_text

    atomic_write_text(Path(path), json.dumps(obj, indent=1, default=lambda o: o.item() if hasattr(o, "item")
                                             else str(o)))

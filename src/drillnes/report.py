"""``drillnes reproduce``: every figure and table of the paper, computed again, into an HTML report.

Each stage computes its results through the library (simulations, continuation, basins, wavelets, criteria),
draws its figures and returns the rows of its tables. Results are cached in ``OUT/cache`` under a key made of
the stage, the profile's settings, the models and the drillnes version, so a rerun reuses what was computed
with the same inputs and recomputes only what is missing or changed.
"""

from __future__ import annotations

import hashlib
import html
import json
import pickle
import platform
import shlex
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from . import __version__, plots
from .batch import BatchSettings, basin_grid, periodic_range, sweep
from .continuation import ContinuationSettings, Problem, bifurcation_diagram
from .energy import energy_budget
from .equilibria import stuck_voltage
from .integrate import SolverSettings, simulate
from .model import NES, NES_PRESETS, Model, preset
from .study import (DIAGRAM_RANGE, DIAGRAM_SEEDS, PAPER_TABLES_4_6, criterion3, linear_criteria)
from .wavelet import analyse

PAPER_TABLE8 = {"set1": {"criterion1": 11.04, "criterion2": 65.04, "criterion3": 94.95},
                "set3": {"criterion1": 15.89, "criterion2": 66.95, "criterion3": 97.66}}


@dataclass(frozen=True)
class Profile:
    name: str
    basin_grid: int           # N x N grid of Figs. 13, 14
    basin_t_end: float        # s per basin trajectory
    max_points: int           # per continuation branch
    study_brute_force: bool   # confirm Tables 4-6 by sweeps
    sweep_step: float         # V, brute-force sweep spacing
    opt_budget: int           # designs in the optimisation (beyond the paper)
    robust_n: int             # friction Monte Carlo samples
    pareto_free: bool = False  # also the unconstrained Pareto front over all mass ratios


PROFILES = {
    "full": Profile("full", 100, 300.0, 2000, True, 0.1, 200, 20, True),
    "quick": Profile("quick", 30, 200.0, 400, False, 0.2, 120, 6),
    "test": Profile("test", 8, 150.0, 60, False, 0.5, 4, 2),
}


class Cache:
    def __init__(self, directory: Path, profile: Profile):
        self.dir = directory / "cache"
        self.dir.mkdir(parents=True, exist_ok=True)
        self.profile = profile
        self.hits = []

    def get(self, stage: str, inputs: dict, compute):
        key = hashlib.sha256(json.dumps({"stage": stage, "inputs": inputs, "profile": asdict(self.profile),
                                         "version": __version__}, sort_keys=True, default=str).encode())
        path = self.dir / f"{stage}-{key.hexdigest()[:16]}.pkl"
        if path.exists():
            try:
                with open(path, "rb") as fh:
                    self.hits.append(stage)
                    return pickle.load(fh)
            except (OSError, pickle.UnpicklingError, EOFError):
                pass
        value = compute()
        tmp = path.with_suffix(".tmp")
        with open(tmp, "wb") as fh:
            pickle.dump(value, fh)
        tmp.replace(path)
        return value


def _nes_models():
    return {"none": preset(), "set1": preset(nes="set1"), "set2": preset(nes="set2"), "set3": preset(nes="set3")}


def reproduce(out_dir, profile: str = "full", workers: int | None = None, scheduler: str | None = None,
              progress=None) -> dict:
    """Run every stage, write the figures, ``index.html`` and ``results.json`` into ``out_dir``."""
    prof = PROFILES[profile]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cache = Cache(out, prof)
    execution = {"workers": workers, "scheduler": scheduler}
    models = _nes_models()
    cont = ContinuationSettings(max_points=prof.max_points)
    say = progress or (lambda msg: None)
    timings = {}
    sections = []
    results = {"profile": profile, "drillnes_version": __version__}
    t_start = time.perf_counter()

    def stage(name):
        def wrap(fn):
            t = time.perf_counter()
            say(f"stage {name} ...")
            fn()
            timings[name] = time.perf_counter() - t
            say(f"stage {name} done in {timings[name]:.1f} s")
        return wrap

    @stage("Figs. 5-6: friction laws")
    def _():
        plots.save(plots.friction_curves(preset()), out / "fig05_06.png")
        sections.append(("Figs. 5 and 6: friction laws", ["fig05_06.png"],
                         "Set-valued friction at zero speed (vertical segments), Eqs. (2)-(5), Table 2.", None))

    @stage("Figs. 9 and 11: time series")
    def _():
        runs = cache.get("timeseries", {"u": [2.0, 0.16]}, lambda: {
            "lc": simulate(preset(), 2.0, 100.0), "eq": simulate(preset(), 0.16, 100.0),
            "no_nes": simulate(preset(), 2.0, 400.0), "set1": simulate(preset(nes="set1"), 2.0, 400.0)})
        plots.save(plots.time_series([runs["lc"], runs["eq"]], ["(a) stick-slip limit cycle",
                                                                "(b) transition to an equilibrium"]), out / "fig09.png")
        plots.save(plots.time_series([runs["no_nes"], runs["set1"]], ["(a) no NES", "(b) NES set 1"]),
                   out / "fig11.png")
        sections.append(("Fig. 9: stick-slip limit cycle (2 V) and transition to an equilibrium (0.16 V)",
                         ["fig09.png"], "From rest; event-driven integration.", None))
        sections.append(("Fig. 11: 2 V without NES and with NES set 1", ["fig11.png"],
                         "The NES suppresses the stick-slip cycle; the NES twist then creeps slowly to zero "
                         "(cubic spring, no linear stiffness).", None))

    diagrams = {}

    @stage("Figs. 8 and 12: bifurcation diagrams")
    def _():
        for key, m in models.items():
            diagrams[key] = cache.get(f"diagram_{key}", {"model": m.to_dict(), "seeds": DIAGRAM_SEEDS},
                                      lambda m=m: bifurcation_diagram(Problem(m, "u"), DIAGRAM_RANGE, cont,
                                                                      seeds=DIAGRAM_SEEDS))
        plots.save(plots.bifurcation_figure(diagrams["none"], "drill string without NES"), out / "fig08.png")
        plots.save(plots.fig12(diagrams), out / "fig12.png")
        d = diagrams["none"]
        hopf = [p for p in d.points if p["type"] == "hopf"]
        dfold = [p for p in d.points if p["type"] == "discontinuous_fold"]
        rows = [["u_E (end of the stuck set e1)", "-", f"{stuck_voltage(preset()):.4f}", ""],
                ["B = u_h1 (subcritical Hopf)", "-", f"{hopf[0]['u']:.4f}" if hopf else "-", ""],
                ["C = u_h2 (subcritical Hopf)", "1.69", f"{hopf[-1]['u']:.4f}" if hopf else "-",
                 _diff(1.69, hopf[-1]["u"]) if hopf else ""],
                ["D (discontinuous fold)", "-", f"{dfold[0]['u']:.4f}" if dfold else "-", ""],
                ["E (discontinuous fold)", "3.83", f"{dfold[-1]['u']:.4f}" if dfold else "-",
                 _diff(3.83, dfold[-1]["u"]) if dfold else ""]]
        results["fig8_points"] = {r[0]: r[2] for r in rows}
        sections.append(("Fig. 8: bifurcation diagram without NES", ["fig08.png"],
                         "Pseudo-arclength continuation of equilibria and of periodic orbits (shooting with "
                         "saltation matrices), switched onto at the Hopf point C and followed through E, D "
                         "to B. Stable solid, unstable dotted; max and min of omega_l.",
                         (["point", "paper [V]", "drillnes [V]", "difference"], rows)))
        sections.append(("Fig. 12: bifurcation diagrams with NES sets 1-3", ["fig12.png"],
                         "Set 1's branch shows folds, period doublings and Neimark-Sacker points (the 'much more "
                         "complex' dynamics of the paper); set 3's is simple.", None))

    basins = {}

    @stage("Figs. 13 and 14: basins of attraction")
    def _():
        bs = BatchSettings(t_end=prof.basin_t_end, tail=min(75.0, 0.25 * prof.basin_t_end))
        shape = (prof.basin_grid, prof.basin_grid)
        for u, keys, fig in ((2.0, ("none", "set1", "set2", "set3"), "fig13.png"),
                             (1.65, ("none", "set1", "set3"), "fig14.png")):
            dss = []
            for key in keys:
                m = models[key]
                ds = cache.get(f"basin_{u}_{key}", {"model": m.to_dict(), "u": u, "shape": shape},
                               lambda m=m, u=u: basin_grid(m, u, shape, settings=bs, **execution))
                basins[(u, key)] = ds
                dss.append((ds, f"{key}"))
            plots.save(plots.basin_panels(dss, f"u_c = {u:g} V"), out / fig)
        rows = []
        for (u, key), ds in basins.items():
            f = json.loads(ds.attrs["fractions"])
            rows.append([f"{u:g}", key, _pct(f["equilibrium"]), _pct(f["periodic"]), _pct(f.get("other"))])
        results["basin_fractions"] = {f"{u:g}V_{k}": json.loads(ds.attrs["fractions"]) for (u, k), ds in basins.items()}
        table = (["u_c [V]", "NES", "equilibrium (95 % CI)", "periodic (95 % CI)", "other"], rows)
        sections.append(("Fig. 13: basins at 2 V (no NES, sets 1, 2, 3)", ["fig13.png"],
                         f"Initial (omega_l, alpha) on a {shape[0]} x {shape[1]} grid, other states zero; blue "
                         "equilibrium, red periodic. With every NES the equilibrium attracts the whole grid.",
                         table))
        sections.append(("Fig. 14: basins at 1.65 V (no NES, sets 1, 3)", ["fig14.png"],
                         "Without NES the equilibrium is unstable (1.65 V < u_h2): everything ends on the cycle. "
                         "With the NES the equilibrium is locally stable and has a basin.", None))

    @stage("Figs. 15 and 16: wavelets and energy")
    def _():
        rows = []
        for u, key, fig, efig in ((2.0, "set1", "fig15.png", "energy15.png"), (1.5, "set2", "fig16.png", "energy16.png")):
            m = models[key]
            tr = cache.get(f"wavelet_traj_{u}_{key}", {"model": m.to_dict(), "u": u},
                           lambda m=m, u=u: simulate(m, u, 400.0, settings=SolverSettings(rtol=1e-11, atol=1e-13)))
            res = analyse(tr)
            b = energy_budget(tr)
            plots.save(plots.scalogram_figure(res, f"u_c = {u:g} V, NES {key}"), out / fig)
            plots.save(plots.energy_figure(b, f"u_c = {u:g} V, NES {key}"), out / efig)
            caps = "; ".join(f"{c['t_start']:.1f}-{c['t_end']:.1f} s" for c in res["capture_intervals"]) or "none"
            rows.append([f"{u:g}", key, caps, f"{100 * b.nes_dissipated_share:.3f} %", f"{b.relative_residual:.1e}"])
            results[f"wavelet_{key}"] = {"capture_intervals": res["capture_intervals"],
                                         "nes_dissipated_share": b.nes_dissipated_share,
                                         "balance_residual": b.relative_residual}
        table = (["u_c [V]", "NES", "resonance captures (1:1)", "motor work dissipated by the NES",
                  "energy balance residual"], rows)
        sections.append(("Fig. 15: instantaneous frequencies at 2 V, set 1", ["fig15.png", "energy15.png"],
                         "Morlet scalograms and ridges of omega_l and omega_a; the frequencies lock (resonance "
                         "capture, shaded) during the transient, and the NES dashpot dissipates energy then.",
                         table))
        sections.append(("Fig. 16: instantaneous frequencies at 1.5 V, set 2", ["fig16.png", "energy16.png"],
                         "A periodic steady state: the NES stays locked 1:1 onto the limit cycle.", None))

    @stage("Tables 4-6: parametric study")
    def _():
        rows = []
        u_grid = np.round(np.arange(0.3, 4.2001, prof.sweep_step), 10) if prof.study_brute_force else None
        for param, entries in PAPER_TABLES_4_6.items():
            for value, share, paper_x in entries:
                m = Model(nes=NES_PRESETS["init"]).with_params(**{param: value})

                def compute(m=m):
                    c3 = criterion3(m, bifurcation_diagram(Problem(m, "u"), DIAGRAM_RANGE, cont,
                                                           seeds=DIAGRAM_SEEDS))
                    iv = c3["stable_cycle_intervals"]
                    row = {"X_continuation": iv[-1][1] if iv else None}
                    if u_grid is not None:
                        rng = periodic_range(sweep(m, u_grid, BatchSettings(), **execution))
                        row["X_brute_force"] = None if rng is None else rng[1]
                    return row
                r = cache.get(f"study_{param}_{value}", {"model": m.to_dict(), "grid": None if u_grid is None
                                                         else u_grid.tolist()}, compute)
                xc, xb = r["X_continuation"], r.get("X_brute_force")
                rows.append([param, f"{value:g}", share, f"{paper_x:.1f}", "-" if xc is None else f"{xc:.3f}",
                             "-" if xb is None else f"{xb:.1f}", "-" if xc is None else _diff(paper_x, xc)])
        results["tables_4_6"] = [dict(zip(["param", "value", "share", "X_paper", "X_continuation",
                                           "X_brute_force", "difference"], r)) for r in rows]
        sections.append(("Tables 4-6: one NES parameter varied from Table 3", [],
                         "X: voltage above which only stable equilibria remain (periodic solutions on "
                         "[0.3, X] V). drillnes: upper end of the stable periodic orbits found by continuation"
                         + (", and the largest u_c at which a brute-force sweep (up, down, from rest; "
                            f"{prof.sweep_step:g} V grid) ends on a periodic orbit" if prof.study_brute_force else "")
                         + ". Most rows agree within ~0.1 V. Rows that differ more (J_add = 2.5 %, c_a = 0.5x) have "
                         "long-period multi-stick cycles; drillnes finds no stable cycle above its X there, by "
                         "continuation or by sweeps.",
                         (["parameter", "value", "multiple / share", "X paper [V]", "X continuation [V]",
                           "X brute force [V]", "difference"], rows)))

    @stage("Table 8: quantitative assessment")
    def _():
        rows = []
        table8 = {}
        for key in ("set1", "set3"):
            lin = linear_criteria(models[key])
            c3 = criterion3(models[key], diagrams[key])
            vals = {"criterion1": lin["criterion1"], "criterion2": lin["criterion2"], "criterion3": c3["criterion3"]}
            table8[key] = vals
            for c in ("criterion1", "criterion2", "criterion3"):
                rows.append([c[-1], key, f"{PAPER_TABLE8[key][c]:.2f}", f"{vals[c]:.2f}",
                             f"{vals[c] - PAPER_TABLE8[key][c]:+.2f}"])
        results["table8"] = table8
        sections.append(("Table 8: quantitative assessment of sets 1 and 3", [],
                         "Criteria 1 and 2 from linear stability (Hopf points of the equilibria), criterion 3 from "
                         "the bifurcation diagrams (share of [1.69, 3.83] V without stable limit cycles). The "
                         "differences stay within ~0.5 percentage points: the published parameter values and "
                         "diagrams are rounded.",
                         (["criterion", "set", "paper [%]", "drillnes [%]", "difference [pp]"], rows)))

    @stage("Beyond the paper: NES design")
    def _():
        from . import design

        set1, set3 = design.evaluate(NES_PRESETS["set1"]), design.evaluate(NES_PRESETS["set3"])
        opt = cache.get("optimize", {"budget": prof.opt_budget, "seed": 1, "beat": "set3"},
                        lambda: design.optimize(prof.opt_budget, 0.05, seed=1, workers=workers, scheduler=scheduler,
                                                beat=set3))
        refs = {"set 1": (set1.mass_ratio, set1.globally_stable_range),
                "set 3": (set3.mass_ratio, set3.globally_stable_range)}
        plots.save(plots.pareto_figure(opt, refs), out / "pareto.png")
        if prof.pareto_free:
            free = cache.get("optimize_free", {"budget": prof.opt_budget, "seed": 1},
                             lambda: design.optimize(prof.opt_budget, 0.05, seed=1, workers=workers,
                                                     scheduler=scheduler))
            plots.save(plots.pareto_figure(free, refs), out / "pareto_free.png")
            results["pareto_free"] = free["pareto"]
        best = design.best_design(opt, set3)
        rows = [["set 1 (paper)", f"{100 * set1.mass_ratio:.2f}", f"{set1.criterion1:.2f}", f"{set1.criterion2:.2f}",
                 f"{set1.criterion3:.2f}", f"{set1.globally_stable_range:.3f}", "-"],
                ["set 3 (paper)", f"{100 * set3.mass_ratio:.2f}", f"{set3.criterion1:.2f}", f"{set3.criterion2:.2f}",
                 f"{set3.criterion3:.2f}", f"{set3.globally_stable_range:.3f}", "-"]]
        images = ["pareto.png"] + (["pareto_free.png"] if prof.pareto_free else [])
        best_nes = None
        if best is not None:
            score = design.score_from_record(best)
            check = cache.get("verify_best", {"best": [best["k_nl"], best["c_a"], best["mass_ratio"]]},
                              lambda: design.verify(score, grid=max(8, prof.basin_grid // 3), **execution))
            best_nes = NES(best["k_nl"], score.J_add, best["c_a"])
            rows.append([f"best found (k_nl={best['k_nl']:.4g}, c_a={best['c_a']:.4g})",
                         f"{100 * best['mass_ratio']:.2f}", f"{best['criterion1']:.2f}", f"{best['criterion2']:.2f}",
                         f"{best['criterion3']:.2f}", f"{best['globally_stable_range']:.3f}",
                         "yes" if check["verified"] else "NO"])
            diag_best = cache.get("diagram_best", {"nes": asdict(best_nes)},
                                  lambda: bifurcation_diagram(Problem(Model(nes=best_nes), "u"), DIAGRAM_RANGE, cont,
                                                              seeds=DIAGRAM_SEEDS))
            plots.save(plots.compare_diagrams({"best found": diag_best, "set 1": diagrams["set1"],
                                               "set 3": diagrams["set3"]}), out / "best_vs_sets.png")
            images.append("best_vs_sets.png")
        results["optimisation"] = {"budget": prof.opt_budget, "wall_s": opt["wall_s"], "pareto": opt["pareto"],
                                   "best_beating_set3": best, "designs_per_minute_per_core":
                                   opt["designs_per_minute_per_core"]}
        for name, nes in (("set3", NES_PRESETS["set3"]),) + ((("best", best_nes),) if best_nes else ()):
            rob = cache.get(f"robustness_{name}", {"nes": asdict(nes), "n": prof.robust_n},
                            lambda nes=nes: design.robustness(nes, prof.robust_n, 0.05, seed=2, workers=workers,
                                                              scheduler=scheduler))
            plots.save(plots.robustness_figure(rob), out / f"robustness_{name}.png")
            images.append(f"robustness_{name}.png")
            results[f"robustness_{name}"] = {k: rob[k] for k in ("criterion1", "criterion2", "criterion3",
                                                                 "flagged", "share_losing_criterion3")}
        tmd_abs = design.tuned_mass_damper(NES_PRESETS["set3"], 2.0)
        tmd = cache.get("tmd", {"k_lin": tmd_abs.k_lin}, lambda: design.evaluate(tmd_abs))
        rows.append([f"linear TMD, J_add and c_a of set 3, tuned to the 2 V cycle (k_lin={tmd_abs.k_lin:.4g})",
                     f"{100 * tmd.mass_ratio:.2f}", f"{tmd.criterion1:.2f}", f"{tmd.criterion2:.2f}",
                     f"{tmd.criterion3:.2f}", f"{tmd.globally_stable_range:.3f}", "-"])
        results["tmd"] = asdict(tmd)
        sections.append(("Beyond the paper: NES design optimisation, robustness, tuned mass damper", images,
                         f"Optuna multi-objective search ({prof.opt_budget} designs, seed 1, multivariate TPE) of "
                         "(k_nl, J_add, c_a) with J_add <= 5 % of J_tot, constrained to beat set 3 on criteria 1-3: "
                         "minimise the mass ratio, maximise the voltage range in [0, 3.83] V with globally stable "
                         "equilibria (continuation; cheap linear screen first). "
                         "'Verified' means basin grids at voltages in the claimed range reach the equilibrium "
                         "everywhere. Robustness: 5 % standard deviation on T_sl, T_cbl, omega_sl, delta_sl, b_l.",
                         (["design", "J_add / J_tot [%]", "criterion 1 [%]", "criterion 2 [%]", "criterion 3 [%]",
                           "globally stable range [V]", "verified by basins"], rows)))

    total = time.perf_counter() - t_start
    results["wall_s"] = total
    results["stage_wall_s"] = timings
    results["cache_hits"] = cache.hits
    (out / "results.json").write_text(json.dumps(results, indent=1, default=_json_default))
    (out / "index.html").write_text(_html(sections, results, prof))
    return results


def _diff(paper: float, ours: float) -> str:
    return f"{ours - paper:+.3f} V ({100 * (ours - paper) / paper:+.1f} %)"


def _pct(entry) -> str:
    if not entry:
        return "-"
    lo, hi = entry["ci95"]
    return f"{100 * entry['fraction']:.1f} % ({100 * lo:.1f}-{100 * hi:.1f})"


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def _versions() -> dict:
    import matplotlib
    import numba
    import scipy
    import xarray

    return {"drillnes": __version__, "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "numba": numba.__version__, "xarray": xarray.__version__,
            "matplotlib": matplotlib.__version__, "platform": platform.platform()}


def _table_html(headers, rows) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _html(sections, results, prof: Profile) -> str:
    parts = []
    toc = []
    for i, (title, images, note, table) in enumerate(sections):
        anchor = f"s{i}"
        toc.append(f'<li><a href="#{anchor}">{html.escape(title)}</a></li>')
        imgs = "".join(f'<img src="{html.escape(im)}" alt="{html.escape(title)}">' for im in images)
        tab = _table_html(*table) if table else ""
        parts.append(f'<section id="{anchor}"><h2>{html.escape(title)}</h2><p>{html.escape(note)}</p>{imgs}{tab}'
                     "</section>")
    versions = _table_html(["package", "version"], sorted(_versions().items()))
    stage_rows = [[k, f"{v:.1f}"] for k, v in results["stage_wall_s"].items()]
    cmd = " ".join(shlex.quote(a) for a in (["drillnes"] + sys.argv[1:] if sys.argv and "drillnes" in sys.argv[0]
                                            else ["drillnes", "reproduce"]))
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>drillnes: reproduction of Viguie et al. (2009)</title>
<style>
body {{ font-family: sans-serif; max-width: 1250px; margin: 2em auto; color: #222; }}
img {{ max-width: 100%; display: block; margin: 0.8em 0; border: 1px solid #ddd; }}
table {{ border-collapse: collapse; margin: 0.8em 0; font-size: 0.9em; }}
th, td {{ border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: left; }}
th {{ background: #eef; }}
section {{ margin-bottom: 2.5em; }}
</style></head><body>
<h1>Using passive nonlinear targeted energy transfer to stabilize drill-string systems: reproduced</h1>
<p>Viguie, Kerschen, Golinval, McFarland, Bergman, Vakakis, van de Wouw, Mech. Syst. Signal Process. (2009),
recomputed by drillnes {html.escape(__version__)}. Profile <b>{prof.name}</b>; total wall time
<b id="wall">{results['wall_s']:.1f} s</b>. Erratum used: T_fu(omega_u) in Eq. (12) (the paper prints its argument
as alpha' + omega_l).</p>
<ul>{''.join(toc)}</ul>
{''.join(parts)}
<section><h2>How this report was made</h2>
<p>Command: <code>{html.escape(cmd)}</code>. Stored results are reused when the stage, its inputs, the profile and
the drillnes version are unchanged (cache hits this run: {html.escape(', '.join(results['cache_hits']) or 'none')}).</p>
{_table_html(['stage', 'wall time [s]'], stage_rows)}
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

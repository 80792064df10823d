"""Beyond the paper: design objectives, optimisation (reproducible, resumable), robustness, TMD."""

import math
from dataclasses import replace

import pytest

from drillnes import equilibria as eq
from drillnes import preset, simulate
from drillnes.design import design_absorbers, evaluate, rig_problem, robustness
from drillnes.energy import energy_budget
from drillnes.errors import ParameterError
from drillnes.paper import TABLE8
from drillnes.physics.presets import NES_PRESETS, nes, rig


def test_linear_absorber_has_no_neutral_eigenvalue_and_conserves_energy():
    tmd = nes(k_nl=0.0, J_add=0.025895, c_a=0.021, k_lin=0.04)
    m = rig(tmd)
    e = eq.equilibrium(m, 2.0)
    assert e.neutral == 0 and e.eigenvalues.size == 5
    tr = simulate(m, 2.0, 200.0, rtol=1e-11, atol=1e-13)
    assert energy_budget(tr).relative_residual < 1e-6
    with pytest.raises(ParameterError, match="needs a spring"):
        nes(k_nl=0.0, J_add=0.02, c_a=0.01)


def test_design_objectives_of_set3():
    s = evaluate(NES_PRESETS["set3"])
    assert s.mass_ratio == pytest.approx(0.05, rel=1e-3)
    assert s.criterion3 == pytest.approx(TABLE8["set3"]["criterion3"], abs=0.5)
    # One interval of stable cycles, which covers the whole interval of unstable equilibria (between the Hopf
    # points): the equilibrium is globally stable everywhere else in [0, 3.83] V.
    ((a, b),) = s.stable_cycle_intervals
    hopf = [h["drive_value"] for h in eq.hopf_points(preset(nes="set3"))]
    assert a <= hopf[0] and hopf[1] <= b
    assert s.globally_stable_range == pytest.approx(3.83 - (b - a), abs=2e-3)


def test_optimisation_is_reproducible_from_its_seed():
    a = design_absorbers(rig_problem(), 6, seed=3, batch=3, verify=False, workers=1)
    b = design_absorbers(rig_problem(), 6, seed=3, batch=3, verify=False, workers=2)
    keys = ("k_nl", "c_a", "mass_ratio", "criterion1", "criterion2", "criterion3", "globally_stable_range")
    assert [[d[k] for k in keys] for d in a.designs] == [[d[k] for k in keys] for d in b.designs]
    assert all(d["mass_ratio"] <= 0.05 for d in a.designs)
    # The expensive level ran too (the comparison covers the continuation's results, not just the screen).
    assert a.evaluated["continuation"] > 0 and a.evaluated == b.evaluated
    screened = [d for d in a.designs if d["level"] == "continuation"]
    assert screened and all(math.isfinite(d["criterion3"]) and 0 <= d["criterion3"] <= 100 for d in screened)
    assert all(d["globally_stable_range"] > 0 for d in screened)
    # The references are the paper's sets scored up to the continuation; the best design beats set 3.
    set3 = a.references["set3"]
    assert set3["criterion3"] == pytest.approx(TABLE8["set3"]["criterion3"], abs=0.5)
    assert set3["mass_ratio"] == pytest.approx(0.05, rel=1e-3)
    beating = [d for d in screened if all(d[c] > set3[c] for c in ("criterion1", "criterion2", "criterion3"))]
    if beating:
        assert a.best == max(beating, key=lambda d: (d["globally_stable_range"], -d["mass_ratio"]))
    else:
        assert a.best is None


def test_optimisation_reports_its_trials():
    from drillnes import progress

    class Recorder:
        def __init__(self):
            self.tasks, self.last = {}, {}

        def start(self, key, description, total):
            self.tasks[key] = (description, total)

        def update(self, key, completed):
            self.last[key] = completed

        def stop(self, key, outcome="done"):
            pass

        def message(self, text):
            pass

    with progress.reporting(Recorder()) as rec:
        design_absorbers(rig_problem(), 3, seed=3, batch=3, verify=False, workers=1)
    (key,) = [k for k, (d, _) in rec.tasks.items() if d == "optimisation: designs"]
    assert rec.tasks[key][1] == 3 and rec.last[key] == 3


def test_interrupted_optimisation_resumes(tmp_path):
    journal = str(tmp_path / "study.journal")
    first = design_absorbers(rig_problem(), 3, seed=5, storage=journal, batch=3, verify=False, workers=1)
    resumed = design_absorbers(rig_problem(), 6, seed=5, storage=journal, batch=3, verify=False, workers=1)
    assert len(resumed.designs) == 6
    assert sum(resumed.evaluated.values()) == 3  # only the missing designs were evaluated
    assert [d["k_nl"] for d in resumed.designs[:3]] == [d["k_nl"] for d in first.designs]


def test_robustness_propagates_the_uncertainty():
    model = preset(nes="set3")
    tiny = robustness(model, n=2, rel_std=1e-9, seed=0, workers=1)
    assert tiny["design"] == {"k_nl": 0.002515, "J_add": 0.025895, "c_a": 0.021, "k_lin": 0.0}
    for c in ("criterion1", "criterion2", "criterion3"):
        assert tiny[c]["max"] - tiny[c]["min"] < 1e-3
        assert tiny[c]["mean"] == pytest.approx(tiny["nominal"][c], abs=1e-3)
    spread = robustness(model, n=3, rel_std=0.05, seed=1, workers=2)
    assert spread["criterion1"]["std"] > 0.01 and isinstance(spread["flagged"], bool)


def test_the_best_design_is_the_widest_range_then_the_lightest_within_the_mass_limit():
    from drillnes.design import SearchParameter, _best, chain_problem

    problem = chain_problem(preset(nes="set3"), [SearchParameter("absorber[0].c", 0.01, 0.03)], max_mass_ratio=0.05)
    designs = [
        {"number": 0, "mass_ratio": 0.04, "globally_stable_range": 2.0},
        {"number": 1, "mass_ratio": 0.03, "globally_stable_range": 2.0},
        {"number": 2, "mass_ratio": 0.06, "globally_stable_range": 3.0},  # beyond the mass limit
    ]
    assert _best(problem, designs, {})["number"] == 1
    # On the rig the best must beat set 3 on all three criteria, strictly.
    set3 = {"criterion1": 15.0, "criterion2": 66.0, "criterion3": 97.0}
    scored = [
        {**d, "criterion1": 16.0, "criterion2": 67.0, "criterion3": c3} for d, c3 in zip(designs, (98.0, 97.0, 99.0))
    ]
    assert _best(rig_problem(), scored, {"set3": set3})["number"] == 2
    with pytest.raises(ParameterError, match="cannot be named"):
        replace(problem, references={"best": preset()})

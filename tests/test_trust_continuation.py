"""Trust in continuation results: no silent truncation, every special point refined to
1e-7 independently of the path, stable stretches of a single point kept, and an accurate parameter derivative
of the shooting residual (Newton stays quadratic)."""

import json
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

from drillnes import equilibria as eq
from drillnes import preset
from drillnes.continuation import (
    END_REASONS,
    Branch,
    ContinuationSettings,
    CycleFold,
    Diagram,
    Hopf,
    NeimarkSacker,
    PeriodicPoint,
    PeriodicSystem,
    Problem,
    TruncatedBranchError,
    TruncatedBranchWarning,
    bifurcation_diagram,
    extend_diagram,
    extended_diagram,
)
from drillnes.design import globally_stable_range
from drillnes.paper import DIAGRAM_RANGE, DIAGRAM_SEEDS, FIG8_POINTS, TABLE8
from drillnes.periodic import find_periodic_orbit, hopf_guess, shoot
from drillnes.study import criterion3
from numerics_helpers import multiset_close

REFINED_TYPES = ("fold", "period_doubling", "neimark_sacker", "grazing", "discontinuous_fold")


@pytest.fixture(scope="module")
def set3_cut():
    """Set 3's diagram with far too few points: every periodic branch is cut by max_points."""
    return bifurcation_diagram(
        Problem(preset(nes="set3"), "u"), DIAGRAM_RANGE, ContinuationSettings(max_points=40), seeds=DIAGRAM_SEEDS
    )


@pytest.fixture(scope="module")
def set1_diagrams():
    """Set 1's diagram (folds, period doublings, Neimark-Sacker points, grazings) along two different paths."""
    return {
        ds: bifurcation_diagram(
            Problem(preset(nes="set1"), "u"), DIAGRAM_RANGE, ContinuationSettings(ds_max=ds), seeds=DIAGRAM_SEEDS
        )
        for ds in (0.5, 0.2)
    }


# ------------------------------------------------------------------------------------------------ truncation


def test_a_branch_cut_by_max_points_says_so(set3_cut):
    d = set3_cut
    cut = [b for b in d.branches if b.end_reason == "max_points"]
    assert cut and all(len(b.points) == 40 for b in cut)
    assert d.equilibria.truncated  # 40 points do not reach 4.2 V: the Hopf point C is missed
    assert d.truncated and len(d.truncated_branches()) == len(cut)
    ends = [p for p in d.points if p.kind == "branch_end"]
    # Every branch (the equilibrium one too) has a branch_end point carrying its reason.
    assert len(ends) == 1 + len(d.periodic)
    assert sum(p.reason == "max_points" for p in ends) == len(cut)
    assert all(p.reason in END_REASONS and p.detail for p in ends)


def test_results_on_a_truncated_diagram_warn_or_raise(set3_cut):
    with pytest.warns(TruncatedBranchWarning, match="max_points"):
        set3_cut.stable_cycle_intervals()
    with pytest.raises(TruncatedBranchError):
        set3_cut.stable_cycle_intervals(on_truncation="raise")
    with pytest.warns(TruncatedBranchWarning):
        globally_stable_range(preset(nes="set3"), set3_cut)
    with pytest.warns(TruncatedBranchWarning):
        c = criterion3(preset(nes="set3"), set3_cut, extend=False)
    assert c["truncated"] and c["truncated_branches"]


@pytest.fixture(scope="module")
def set3_continued(set3_cut):
    """criterion3 on the cut diagram, which computes it again with 4x, then 16x the points."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", TruncatedBranchWarning)
        return criterion3(preset(nes="set3"), set3_cut)


def test_criterion3_continues_a_truncated_diagram(set3_continued):
    """criterion3 computes the cut diagram again with 4x, then 16x the points: complete (the equilibrium branch
    needs ~400 points), it gives set 3's value."""
    c = set3_continued
    assert not c["truncated"] and not c["diagram"].truncated
    assert c["diagram"].settings.max_points == 640
    assert all(b.complete for b in c["diagram"].branches)
    assert c["criterion3"] == pytest.approx(TABLE8["set3"]["criterion3"], abs=0.5)
    assert c["criterion3"] == pytest.approx(97.23, abs=0.01)  # regression pin
    assert extend_diagram(c["diagram"]) is c["diagram"]  # nothing to extend


def test_one_pass_with_the_largest_limit_is_the_stepwise_extension(set3_continued):
    """extended_diagram computes once, with 40 x 16 points, what three passes of 40, 160 and 640 points give:
    the same branches point for point, the same special points, and the limit the stepwise passes ended with."""
    stepwise = set3_continued["diagram"]
    one_pass = extended_diagram(
        Problem(preset(nes="set3"), "u"), DIAGRAM_RANGE, ContinuationSettings(max_points=40), seeds=DIAGRAM_SEEDS
    )
    assert one_pass.settings == stepwise.settings
    assert len(one_pass.periodic) == len(stepwise.periodic)
    for a, b in zip(one_pass.branches, stepwise.branches):
        assert a.end_reason == b.end_reason and len(a.points) == len(b.points)
        if a.kind == "periodic":
            assert all(
                np.array_equal(p.x0, q.x0) and p.parameter_value == q.parameter_value
                for p, q in zip(a.points, b.points)
            )
        else:
            assert [(p["param"], p["omega"]) for p in a.points] == [(q["param"], q["omega"]) for q in b.points]
    assert [(p.kind, p.parameter_value) for p in one_pass.points] == [
        (p.kind, p.parameter_value) for p in stepwise.points
    ]


def test_every_branch_of_a_complete_diagram_has_an_end_reason():
    d = bifurcation_diagram(Problem(preset(), "u"), DIAGRAM_RANGE, seeds=(2.0,))
    assert not d.truncated
    assert all(b.end_reason in END_REASONS and b.complete for b in d.branches)
    assert d.equilibria.end_reason == "range_end" and d.periodic[0].end_reason == "hopf"
    with warnings.catch_warnings():
        warnings.simplefilter("error", TruncatedBranchWarning)
        d.stable_cycle_intervals()


def _cli(args, cwd):
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    return subprocess.run(
        [sys.executable, "-m", "drillnes.cli", *args], cwd=cwd, capture_output=True, text=True, env=env, timeout=300
    )


def test_cli_bifurcation_max_points_and_ds_max(tmp_path):
    r = _cli(["bifurcation", "--json", "--max-points", "30", "--ds-max", "0.3"], tmp_path)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["truncated"] and out["settings"] == {"max_points": 30, "ds_max": 0.3}
    ends = [p for p in out["points"] if p["type"] == "branch_end"]
    assert any(p["reason"] == "max_points" for p in ends)
    assert all(b["end_reason"] in END_REASONS for b in out["branches"])
    assert [b["end_reason"] == "max_points" for b in out["branches"]] == [b["truncated"] for b in out["branches"]]
    for args, msg in (
        (["--max-points", "0"], "--max-points must be a positive integer"),
        (["--max-points", "2.5"], "--max-points must be a positive integer"),
        (["--ds-max", "-0.1"], "--ds-max must be a positive number"),
        (["--ds-max", "nan"], "--ds-max must be a positive number"),
        (["--ds-max", "x"], "--ds-max must be a positive number"),
    ):
        r = _cli(["bifurcation", *args], tmp_path)
        assert r.returncode == 2 and msg in r.stderr and r.stderr.count("\n") == 1, r.stderr


# ------------------------------------------------------------------------------------------------ refinement


def test_every_special_point_is_refined_independently_of_the_path(set1_diagrams):
    """Set 1's folds, period doublings, Neimark-Sacker points, grazings and discontinuous folds, refined on two
    diagrams computed with different step limits (different branch points), agree to 2e-7 (each within 1e-7)."""
    coarse, fine = set1_diagrams[0.5], set1_diagrams[0.2]
    specials = [p for p in coarse.points if p.kind in REFINED_TYPES]
    kinds = {p.kind for p in specials}
    assert {"fold", "period_doubling", "neimark_sacker", "grazing", "discontinuous_fold"} <= kinds
    assert all(p.refined for p in specials)
    for p in specials:
        other = [q for q in fine.points if q.kind == p.kind]
        q = min(other, key=lambda q: abs(q.parameter_value - p.parameter_value))
        assert abs(q.parameter_value - p.parameter_value) < 2e-7, (p.kind, p.parameter_value, q.parameter_value)
    iv_c, iv_f = np.array(coarse.stable_cycle_intervals()), np.array(fine.stable_cycle_intervals())
    assert iv_c.shape == iv_f.shape and np.abs(iv_c - iv_f).max() < 2e-7


def test_refined_points_are_what_their_type_says(set1_diagrams):
    d = set1_diagrams[0.5]
    for p in d.points:
        if getattr(p, "test", None) == "multiplier":
            mu = complex(*p.multiplier)
            assert abs(abs(mu) - 1.0) < 1e-4, p
            if p.kind == "period_doubling":
                assert mu.real < 0 and abs(mu.imag) < 1e-6
            elif p.kind == "neimark_sacker":
                assert abs(mu.imag) > 1e-3
        if p.kind == "fold" and getattr(p, "test", None) == "turn":
            # A fold is an extremum of the parameter: the branch points on either side lie on one side of it.
            b = d.periodic[p.branch_index]
            i = p.point_index
            near = [b.points[j].parameter_value for j in range(max(0, i - 3), min(len(b.points), i + 3))]
            assert min(near) >= p.parameter_value - 1e-9 or max(near) <= p.parameter_value + 1e-9
            # ... and a multiplier passes +1 there (loosely: on the near-vertical parts of the branch the
            # multipliers vary fast along it while the parameter is already fixed to 1e-7).
            assert abs(complex(*p.multiplier) - 1.0) < 1e-2, p


def test_fig8_e_and_d_do_not_depend_on_the_path():
    """E and D (discontinuous folds) refined where the slip-only orbit grazes: the same to 1e-7 for coarse and
    fine steps and for different seeds (the bisection from the sticking side stopped ~7e-6 short of E)."""
    runs = [
        bifurcation_diagram(Problem(preset(), "u"), DIAGRAM_RANGE, ContinuationSettings(ds_max=ds), seeds=seeds)
        for ds, seeds in ((1.0, ()), (0.2, (2.0,)), (0.5, DIAGRAM_SEEDS))
    ]
    d_e = np.array([[p.parameter_value for p in r.points if p.kind == "discontinuous_fold"] for r in runs])
    assert d_e.shape == (3, 2)
    assert np.ptp(d_e, axis=0).max() < 1e-7
    assert d_e[0, 1] == pytest.approx(FIG8_POINTS["E"], abs=0.05)  # the paper's "about 3.83 V"
    assert d_e[0] == pytest.approx([0.1860625, 3.8495516], abs=2e-7)  # regression pins
    assert all("slip minimum" in p.refine_method for r in runs for p in r.points if p.kind == "discontinuous_fold")


def _pt(value, stable):
    return PeriodicPoint(
        parameter_value=value,
        x0=np.zeros(3),
        period=5.0,
        multipliers=np.array([1.0, 0.5, 0.1]),
        stable=stable,
        bit_min=0.1,
        bit_max=1.0,
        stick_signature=(0, 1),
        newton_iterations=3,
        tangent_param=0.3,
    )


def _boundary(kind, value, index):
    """A refined special point at ``value`` that ends a stable stretch before branch point ``index``."""
    where = dict(parameter="drive.u", parameter_value=value, branch="periodic", bit_max=1.0, bit_min=0.1)
    return kind(
        **where,
        period=5.0,
        point_index=index,
        stability_change=True,
        test="multiplier",
        refined=True,
        stable_boundary=True,
    )


def test_a_stable_stretch_of_one_point_is_kept():
    """One stable point between unstable ones, bounded by a refined fold and a refined Neimark-Sacker point
    (as at 1.22 V with set 1): its stretch is the interval between the two refined points."""
    pts = [_pt(1.25, False), _pt(1.22, True), _pt(1.218, False)]
    b = Branch(kind="periodic", param="drive.u", points=pts)
    b.special = [_boundary(NeimarkSacker, 1.2324, 1), _boundary(CycleFold, 1.2165, 2)]
    prob = Problem(preset(), "u")
    eqb = Branch(kind="equilibrium", param="drive.u", end_reason="range_end")
    b.end_reason = "hopf"
    d = Diagram(
        problem=prob,
        parameter_range=(0.0, 4.2),
        equilibria=eqb,
        periodic=[b],
        points=[],
        settings=ContinuationSettings(),
    )
    assert d.stable_cycle_intervals() == [(1.2165, 1.2324)]
    # Without refined boundaries the point itself is kept (a zero-length interval), not dropped.
    b.special = []
    assert d.stable_cycle_intervals() == [(1.22, 1.22)]


@pytest.mark.parametrize("criticality, reaches", [("supercritical", True), ("subcritical", False)])
def test_stable_cycles_born_at_a_supercritical_hopf_point_reach_it(criticality, reaches):
    """Branch switching starts 0.01 V from the Hopf point: at a supercritical Hopf point the stable small cycles
    fill that gap too; at a subcritical one a stable first point lies beyond a fold, so nothing is added."""
    pts = [_pt(2.01, True), _pt(2.05, True)]
    b = Branch(kind="periodic", param="drive.u", points=pts, end_reason="range_end")
    b.start = {"kind": "hopf", "drive.u": 2.0}
    hopf = Hopf(
        parameter="drive.u",
        parameter_value=2.0,
        branch="equilibrium",
        omega=1.0,
        eigenvalue=(0.0, 1.3),
        frequency_hz=0.2,
        n_unstable=(0, 2),
        direction="loses stability",
        criticality=criticality,
    )
    d = Diagram(
        problem=Problem(preset(), "u"),
        parameter_range=(0.0, 4.2),
        equilibria=Branch(kind="equilibrium", param="drive.u", end_reason="range_end"),
        periodic=[b],
        points=[hopf],
        settings=ContinuationSettings(),
    )
    assert d.stable_cycle_intervals() == [(2.0 if reaches else 2.01, 2.05)]


def test_the_single_stable_point_of_set1_is_bounded_by_refined_points(set1_diagrams):
    d = set1_diagrams[0.5]
    b = d.periodic[0]
    lone = [
        i
        for i in range(1, len(b.points) - 1)
        if b.points[i].stable and not b.points[i - 1].stable and not b.points[i + 1].stable
    ]
    assert lone
    param = {sp.point_index: sp.parameter_value for sp in b.special if getattr(sp, "stable_boundary", None)}
    iv = d.stable_cycle_intervals()
    for i in lone:
        lo, hi = sorted((param[i], param[i + 1]))
        assert lo < b.points[i].parameter_value < hi
        assert any(a <= lo and hi <= c for a, c in iv)


# ------------------------------------------------------------------------------------------------ multipliers


def test_poincare_multipliers_on_every_orbit_of_set1(set1_diagrams):
    """On all ~200 orbits of set 1's branch (folds, period doublings, Neimark-Sacker points, the NES's
    near-neutral direction) the Poincare multipliers and the trivial one are the monodromy's eigenvalues."""
    b = set1_diagrams[0.5].periodic[0]
    for p in b.points:
        assert abs(p.trivial - 1.0) < 1e-6
        assert multiset_close(list(p.section_multipliers) + [p.trivial], p.multipliers, 1e-6)
        assert p.stable == bool(np.all(np.abs(p.section_multipliers) < 1))


def test_critical_multiplier_next_to_the_trivial_one_near_the_hopf_point(set1_diagrams):
    """The last orbit of set 1's branch, next to the subcritical Hopf point at 0.2125 V, has three multipliers
    within 1e-6 of 1 (trivial, amplitude direction, the NES's near-neutral direction). The projection picks the
    critical one (> 1: the small cycles of a subcritical Hopf point are unstable) and keeps the trivial apart."""
    b = set1_diagrams[0.5].periodic[0]
    last = b.points[-1]
    assert b.end_reason == "hopf"
    near = last.multipliers[np.abs(last.multipliers - 1.0) < 1e-6]
    assert near.size == 3
    crit = last.section_multipliers[np.argmax(np.abs(last.section_multipliers))]
    assert 1.0 < abs(crit) < 1.0 + 1e-6 and abs(last.trivial - 1.0) < 1e-9
    assert not last.stable


# ------------------------------------------------------------------------------------------ d phi / d lambda


def _orbits():
    m = preset()
    u = eq.hopf_points(m)[1]["drive_value"] + 0.01
    x, period = hopf_guess(m, u, 0.2)
    m1 = preset(nes="set1")
    return [
        ("stick-slip 2 V", m, 2.0, find_periodic_orbit(m, 2.0)),
        ("slip-only", m, u, shoot(m, u, x, period)),
        ("set 1, 1.7 V", m1, 1.7, find_periodic_orbit(m1, 1.7, x0=[-4.0, 0.0, 0.0, 0.0, 0.0])),
    ]


@pytest.mark.parametrize("case", range(3))
def test_parameter_derivative_against_richardson_extrapolation(case):
    """The central difference with step 1e-6 that shooting uses for d phi / d u agrees with an independent
    value, Richardson-extrapolated (twice) from differences with steps 1, 2 and 4 mV, to 1e-6 relative."""
    name, m, u, o = _orbits()[case]
    sys_ = PeriodicSystem(Problem(m, "u"), ContinuationSettings(), 1.0)
    d = {h: sys_.param_derivative(o.x0, o.period, u, h) for h in (1e-6, 1e-3, 2e-3, 4e-3)}
    r1 = {h: (4 * d[h] - d[2 * h]) / 3 for h in (1e-3, 2e-3)}
    ref = (16 * r1[1e-3] - r1[2e-3]) / 15
    assert np.linalg.norm(r1[1e-3] - ref) < 1e-6 * np.linalg.norm(ref)  # the extrapolation has converged
    assert np.linalg.norm(d[1e-6] - ref) < 1e-6 * np.linalg.norm(ref), name


@pytest.mark.parametrize("case", range(3))
def test_newton_converges_quadratically(case):
    """Pseudo-arclength corrector from a predictor 0.2 along the tangent: each residual is at most 10 times the
    square of the previous one until the noise floor (1e-11)."""
    name, m, u, o = _orbits()[case]
    sys_ = PeriodicSystem(Problem(m, "u"), ContinuationSettings(), 1.0)
    zs = np.concatenate([o.x0, [o.period, u]])
    _, jac, _ = sys_.evaluate(zs)
    tau = sys_.tangent(jac, np.eye(zs.size)[-1])
    _, _, _, ok, its = sys_.correct(zs + 0.2 * tau, tau)
    r = sys_.history
    assert ok and r[0] > 1e-3 and r[-1] < 1e-11, (name, r)
    for a, b in zip(r[:-1], r[1:]):
        if a > 1e-11:
            assert b <= max(10 * a**2, 1e-12), (name, r)


def test_design_evaluation_continues_a_truncated_diagram():
    """design.evaluate with a point limit too small for the diagram computes it again with more points: the
    score equals the one from a complete diagram, and no truncation warning is left."""
    from drillnes.design import evaluate
    from drillnes.physics.presets import NES_PRESETS

    with warnings.catch_warnings():
        warnings.simplefilter("error", TruncatedBranchWarning)
        cut = evaluate(NES_PRESETS["set3"], settings=ContinuationSettings(max_points=40))
    assert cut.criterion3 == pytest.approx(TABLE8["set3"]["criterion3"], abs=0.5)
    full = evaluate(NES_PRESETS["set3"])
    assert cut.criterion3 == pytest.approx(full.criterion3, abs=1e-9)
    assert cut.globally_stable_range == pytest.approx(full.globally_stable_range, abs=1e-9)

"""Equilibria of the inclusion, linear stability, Hopf points, Table 8 criteria 1 and 2."""

import numpy as np
import pytest

import paper_laws
from drillnes import equilibria as eq
from drillnes import preset
from drillnes.integrate import vector_field
from drillnes.paper import TABLE8 as PAPER_TABLE8
from drillnes.study import linear_criteria


@pytest.mark.parametrize("nes", [None, "set1"])
@pytest.mark.parametrize("u", [0.3, 1.0, 2.0, 4.0])
def test_slipping_equilibrium_is_a_zero_of_the_vector_field(nes, u):
    m = preset(nes=nes)
    e = eq.equilibrium(m, u)
    assert not e.stuck and e.omega > 0
    f = vector_field(m, u, e.state, (1, 1))
    assert np.max(np.abs(f)) < 1e-12


def test_jacobian_matches_finite_differences():
    m = preset(nes="set3")
    u = 1.2
    e = eq.equilibrium(m, u)
    jac = eq.jacobian(m, e.omega)
    h = 1e-6
    fd = np.empty_like(jac)
    for j in range(m.n_states):
        dx = np.zeros(m.n_states)
        dx[j] = h
        fd[:, j] = (vector_field(m, u, e.state + dx, (1, 1)) - vector_field(m, u, e.state - dx, (1, 1))) / (2 * h)
    assert np.allclose(jac, fd, rtol=1e-6, atol=1e-8)


def test_nes_adds_exactly_one_neutral_eigenvalue():
    m = preset(nes="set1")
    e = eq.equilibrium(m, 2.0)
    full = np.linalg.eigvals(eq.jacobian(m, e.omega))
    assert np.sum(np.abs(full) < 1e-12) == 1
    assert e.neutral == 1 and e.eigenvalues.size == 4
    assert np.allclose(np.sort_complex(full[np.abs(full) > 1e-12]), np.sort_complex(e.eigenvalues))


def test_stuck_equilibrium_set_below_u_e():
    m = preset()
    d = paper_laws.rig_parameters(m)
    assert eq.stuck_voltage(m) == pytest.approx((d.T_su + d.T_sl) / d.k_m)
    e = eq.equilibrium(m, 0.1)
    lo, hi = e.alpha_range
    assert e.stuck and e.stable and lo < hi
    # At 0.1 V the set ends where the upper disc's static friction is exhausted (alpha = hi) and where the
    # lower disc's is (alpha = lo).
    assert d.k_m * 0.1 + d.k_theta * hi == pytest.approx(d.T_su, rel=1e-12)
    assert d.k_theta * lo == pytest.approx(-d.T_sl, rel=1e-12)
    assert eq.slipping_equilibrium_speed(m, eq.stuck_voltage(m) * (1 - 1e-9)) is None


def test_hopf_points_without_nes():
    """Two Hopf points bound the unstable branch e3 (Fig. 8): u_h1 just above u_E, u_h2 near 1.69 V,
    the lower bound of Table 8's criterion-3 range."""
    m = preset()
    hopf = eq.hopf_points(m)
    assert [h["direction"] for h in hopf] == ["loses stability", "gains stability"]
    u_h1, u_h2 = hopf[0]["drive_value"], hopf[1]["drive_value"]
    assert eq.stuck_voltage(m) < u_h1 < 0.3
    assert u_h2 == pytest.approx(1.69, abs=0.01)
    for h in hopf:
        # A pair of purely imaginary eigenvalues at the Hopf point.
        e = eq.equilibrium(m, h["drive_value"])
        j = np.argmax(e.eigenvalues.real)
        assert abs(e.eigenvalues[j].real) < 1e-10 and abs(e.eigenvalues[j].imag) > 0.1
    assert eq.equilibrium(m, 1.0).stable is False
    assert eq.equilibrium(m, 2.0).stable and eq.equilibrium(m, 0.17).stable


@pytest.mark.parametrize("name", ["set1", "set3"])
def test_table8_criteria_1_and_2_from_linear_stability(name):
    c = linear_criteria(preset(nes=name))
    for key in ("criterion1", "criterion2"):
        assert c[key] == pytest.approx(PAPER_TABLE8[name][key], abs=0.5), key


def test_b_and_c_are_hopf_points_with_a_frequency():
    """u_h1 (B) and u_h2 (C): a complex pair crosses the imaginary axis, so each is a Hopf point with a
    nonzero frequency; no real eigenvalue crosses on the branch (no fold) for Table 2's parameters."""
    m = preset()
    changes = eq.stability_changes(m)
    assert [c["type"] for c in changes] == ["hopf", "hopf"]
    assert [c["drive_value"] for c in changes] == pytest.approx([0.186314, 1.692021], abs=1e-6)  # regression pins
    for c in changes:
        re, im = c["eigenvalue"]
        assert abs(re) < 1e-10 and abs(im) > 0.1 and c["frequency_hz"] == pytest.approx(abs(im) / (2 * np.pi))
        assert eq.classify_crossing(eq.jacobian(m, c["omega"]))[0] == "hopf"


def _similar(eigs, seed=0):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(3, 3))
    if np.iscomplexobj(eigs):  # a real block for the complex pair
        a, b = eigs[0].real, eigs[0].imag
        d = np.array([[a, b, 0.0], [-b, a, 0.0], [0.0, 0.0, eigs[2].real]])
    else:
        d = np.diag(eigs)
    return v @ d @ np.linalg.inv(v)


def test_classify_crossing_on_matrices():
    """A pair +-2i on the axis (the third eigenvalue stable) is a Hopf crossing; a real eigenvalue at 0 with a
    stable complex pair, or with an unstable one, is not (the largest real part crosses 0 there too, which is
    what a root search on the critical real part alone would have called a Hopf point)."""
    hopf = _similar(np.array([2j, -2j, -1.0]))
    real_stable_pair = np.array([[0.0, 0.0, 0.0], [0.0, -0.5, 3.0], [0.0, -3.0, -0.5]])
    v = np.random.default_rng(1).normal(size=(3, 3))
    real_stable_pair = v @ real_stable_pair @ np.linalg.inv(v)
    real_unstable_pair = _similar(np.array([0.4 + 3j, 0.4 - 3j, 0.0]))
    assert eq.classify_crossing(hopf)[0] == "hopf"
    kind, ev = eq.classify_crossing(hopf)
    assert abs(abs(ev.imag) - 2.0) < 1e-9
    assert eq.classify_crossing(real_stable_pair)[0] == "real"
    assert eq.classify_crossing(real_unstable_pair)[0] == "real"
    assert eq.classify_crossing(np.array([1e-12, -1 + 1e-3j, -1 - 1e-3j]))[0] == "real"


def test_a_real_crossing_where_the_equilibrium_curve_folds_is_not_a_hopf_point():
    """With a weak upper-disc damping (b_u = 0.05 < the largest Stribeck slope ~0.13 N m s/rad) the curve
    u_c(w) folds: there det J = 0, a real eigenvalue crosses 0. Those crossings are folds (no frequency);
    hopf_points lists only the two complex crossings."""
    m = preset().with_parameter("b_u", 0.05)
    d = paper_laws.rig_parameters(m)
    changes = eq.stability_changes(m)
    folds = [c for c in changes if c["type"] == "fold"]
    hopf = eq.hopf_points(m)
    assert len(folds) == 2 and len(hopf) == 2
    assert all(c["type"] == "hopf" and c["frequency_hz"] > 0.1 for c in hopf)
    for c in folds:
        assert c["frequency_hz"] == 0.0 and c["eigenvalue"][1] == 0.0
        # a fold of the equilibrium curve: du/dw = (b_u + T_cl'(w)) / k_m = 0
        assert abs(d.b_u + float(paper_laws.lower_friction_slope(d, c["omega"]))) < 1e-9
        assert c["direction"] == "stays unstable"  # the complex pair is unstable there already
    assert all(c["type"] != "fold" for c in eq.stability_changes(preset()))


def test_all_slipping_equilibria():
    # Table 2's rig: u(w) is monotone, so exactly one slipping equilibrium, the one of slipping_equilibrium_speed.
    m = preset()
    assert eq.slipping_equilibrium_speeds(m, 2.0) == [pytest.approx(eq.slipping_equilibrium_speed(m, 2.0), rel=1e-12)]
    # A steep Stribeck drop (T_sl = 12 N m): below u_E the stuck set holds, yet the motor torque balances the
    # friction at two speeds, a slow and a fast one; each solves k_m u = T_su + b_u w + T_cl(w).
    steep = preset().with_parameter("T_sl", 12.0)
    d = paper_laws.rig_parameters(steep)
    assert eq.stuck_voltage(steep) > 2.0
    speeds = eq.slipping_equilibrium_speeds(steep, 2.0)
    assert len(speeds) == 2 and speeds[0] < speeds[1]
    for w in speeds:
        assert d.k_m * 2.0 == pytest.approx(d.T_su + d.b_u * w + float(paper_laws.lower_friction(d, w)), rel=1e-10)


@pytest.mark.parametrize(
    "model",
    [
        preset(nes="set1"),
        pytest.param("pi", id="pi-drive chain with NES"),
    ],
)
def test_stacked_equilibria_are_zeros_of_the_field_and_their_jacobians_its_derivative(model):
    # balance.equilibrium_states and equilibria.jacobians evaluate many speeds in one call (the stability scan of
    # every bifurcation diagram); each row must be an equilibrium at its own drive parameter, and each Jacobian
    # the central difference of the field there, for a voltage-driven rig and a PI-driven chain.
    from dataclasses import replace

    from drillnes.physics import Drive, balance

    if model == "pi":
        model = replace(preset(nes="set1"), drive=Drive("pi", omega_ref=5.0, k_p=0.8, k_i=0.3, tau_ref=2.0))
    chain = model
    ws = np.array([0.4, 1.5, 3.0, 7.0])
    states = balance.equilibrium_states(chain, ws)
    jacs = eq.jacobians(model, ws)
    params = balance.parameter_of_speed(chain, ws)
    modes = np.ones(len(chain.contact_nodes), dtype=np.int64)
    h = 1e-6
    for x, p, jac in zip(states, params, jacs):
        f = vector_field(model, float(p), x, modes)
        assert np.max(np.abs(f)) < 1e-12
        fd = np.column_stack(
            [
                (vector_field(model, float(p), x + h * e, modes) - vector_field(model, float(p), x - h * e, modes))
                / (2 * h)
                for e in np.eye(x.size)
            ]
        )
        np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-6)


def test_voltage_of_one_speed_is_the_paper_s_balance_and_the_array_path_s_bit_for_bit():
    # One speed goes through one compiled call (balance.SpeedBalance), many through the friction-law arrays;
    # both must be the paper's balance k_m u = T_fu(w) + T_fl(w) (upper and lower disc slipping at w, Eqs. 4-5),
    # and agree bit for bit so that a root found either way is the same.
    m = preset(nes="set1")
    d = paper_laws.rig_parameters(m)
    ws = np.geomspace(1e-6, 50.0, 400)
    many = eq.voltage_of_speed(m, ws)
    one = np.array([eq.voltage_of_speed(m, float(w)) for w in ws])
    np.testing.assert_array_equal(one, many)
    paper = (paper_laws.upper_friction(d, ws) + paper_laws.lower_friction(d, ws)) / d.k_m
    np.testing.assert_allclose(one, paper, rtol=1e-12)


def test_equilibrium_curve_of_a_chain_without_springs():
    """One disc with the lower disc's Stribeck law on a voltage drive: no spring, so no twist (NaN), and the
    sampled equilibria are the drive's balance with friction. Stuck up to u_E = T_s / k_m; above it the speed
    is a zero of the vector field."""
    from drillnes.physics import Chain
    from drillnes.physics.chain import Contact, Drive, Node

    chain = Chain(
        (Node(0.0414, Contact("stribeck", T_s=0.2781, T_c=0.0473, omega_s=1.4302, delta=2.0575, b=0.0105)),),
        (),
        Drive("voltage", k_m=4.3228, u=2.0),
    )
    curve = eq.equilibrium_curve(chain, 0.0, 4.2, 43)
    assert np.all(np.isnan(curve["alpha"])) and np.all(np.isnan(curve["alpha_min"]))
    assert np.all(np.isnan(curve["alpha_max"]))
    u_e = 0.2781 / 4.3228
    assert np.all(curve["stuck"] == (curve["drive_value"] <= u_e))
    for u, w, stuck in zip(curve["drive_value"], curve["bit_speed"], curve["stuck"]):
        if not stuck:
            assert w > 0
            assert vector_field(chain, u, np.array([w]), np.ones(1, dtype=np.int64))[0] == pytest.approx(0.0, abs=1e-9)

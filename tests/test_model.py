import math

import numpy as np
import pytest

import paper_laws
from drillnes import paper
from drillnes.errors import ParameterError
from drillnes.integrate import vector_field
from drillnes.io import load_model, model_to_toml, save_model
from drillnes.physics.presets import nes, nes_from_spec, preset, rig


def test_table2_values_and_total_inertia():
    d = paper_laws.rig_parameters(rig())
    assert (d.J_u, d.k_m, d.T_su, d.b_u, d.k_theta, d.J_l) == (0.4765, 4.3228, 0.37975, 2.4245, 0.0775, 0.0414)
    assert (d.T_sl, d.T_cbl, d.omega_sl, d.delta_sl, d.b_l) == (0.2781, 0.0473, 1.4302, 2.0575, 0.0105)
    assert d.J_tot == pytest.approx(0.5179, abs=1e-12)


def test_nes_presets_match_tables_3_and_7():
    assert nes_from_spec("init") == nes(0.0025, 0.025895, 0.0105)
    assert nes_from_spec("set2") == nes(0.002515, 0.020716, 0.0105)
    assert nes_from_spec("set3").c == 0.0210
    # Table 3: J_add is 5 % of the total inertia, set 2 is 4 %.
    j_tot = paper.TABLE2["J_u"] + paper.TABLE2["J_l"]
    assert nes_from_spec("set1").J / j_tot == pytest.approx(0.05, rel=1e-4)
    assert nes_from_spec("set2").J / j_tot == pytest.approx(0.04, rel=1e-4)
    assert nes_from_spec("1e-3,0.02,0.01") == nes(1e-3, 0.02, 0.01)
    assert nes_from_spec("none") is None


def test_friction_laws_eqs_4_5():
    d = paper_laws.rig_parameters(rig())
    assert paper_laws.upper_friction(d, 0.0) == d.T_su
    assert paper_laws.lower_friction(d, 0.0) == pytest.approx(d.T_sl)
    # Far above the Stribeck velocity the lower friction is Coulomb plus viscous.
    assert paper_laws.lower_friction(d, 50.0) == pytest.approx(d.T_cbl + d.b_l * 50.0, rel=1e-12)
    w = 1.3
    h = 1e-6
    fd = (paper_laws.lower_friction(d, w + h) - paper_laws.lower_friction(d, w - h)) / (2 * h)
    assert paper_laws.lower_friction_slope(d, w) == pytest.approx(fd, rel=1e-7)


@pytest.mark.parametrize(
    "bad", [dict(J_u=0.0), dict(J_l=-1.0), dict(k_theta=0.0), dict(T_sl=math.nan), dict(b_u=math.inf), dict(k_m=-2.0)]
)
def test_invalid_drillstring_parameters_are_refused(bad):
    with pytest.raises(ParameterError):
        rig(**bad)


def test_invalid_nes_and_presets_are_refused():
    with pytest.raises(ParameterError, match="J_add must be > 0"):
        nes(0.0025, 0.0, 0.01)
    with pytest.raises(ParameterError, match="unknown NES preset"):
        nes_from_spec("set9")
    with pytest.raises(ParameterError, match="unknown drill-string preset"):
        preset("shell")


def test_equations_of_motion_in_slip_match_eqs_1_and_12():
    """Vector field against Eqs. (1) and (12) written out by hand (with the erratum: T_fu(omega_u))."""
    m = preset(nes="set1")
    d = paper_laws.rig_parameters(m)
    u = 1.7
    x = np.array([-0.8, 2.5, 3.1, 0.3, 2.0])
    f = vector_field(m, u, x, (1, 1))
    tcl = paper_laws.lower_friction(d, x[2])
    nes_torque = d.k_nl * x[3] ** 3 + d.c_a * (x[4] - x[2])
    assert f[0] == pytest.approx(x[2] - x[1])
    assert f[1] == pytest.approx((d.k_m * u + d.k_theta * x[0] - paper_laws.upper_friction(d, x[1])) / d.J_u)
    assert f[2] == pytest.approx((-d.k_theta * x[0] + nes_torque - tcl) / d.J_l)
    assert f[3] == pytest.approx(x[4] - x[2])
    assert f[4] == pytest.approx(-nes_torque / d.J_add)
    # Stuck lower disc: no acceleration, the twist rate is -omega_u.
    xs = x.copy()
    xs[2] = 0.0
    fs = vector_field(m, u, xs, (1, 0))
    assert fs[2] == 0.0 and fs[0] == -xs[1]


def test_toml_roundtrip_and_defaults(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text("[drillstring]\nJ_l = 0.05\n\n[nes]\nk_nl = 0.002\nJ_add = 0.02\nc_a = 0.01\n")
    m = load_model(p)
    assert m.parameter("J_l") == 0.05 and m.parameter("J_u") == 0.4765
    assert m.absorbers == (nes(0.002, 0.02, 0.01),)
    q = tmp_path / "back.toml"
    save_model(m, q)
    assert load_model(q) == m
    assert "[nes]" not in model_to_toml(rig())


@pytest.mark.parametrize(
    "text,match",
    [
        ("[drillstring]\nJ_u = \n", "malformed TOML"),
        ("[drillstring]\nfoo = 1.0\n", "unknown key"),
        ("[drillstring]\nJ_u = -1.0\n", "J_u must be > 0"),
        ("[drillstring]\nT_sl = nan\n", "T_sl must be finite"),
        ("[nes]\nk_nl = 1.0\n", "lacks key"),
        ("[motor]\nk = 1\n", "unknown table"),
    ],
)
def test_bad_model_files(tmp_path, text, match):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ParameterError, match=match):
        load_model(p)


def test_voltage_range_is_defined_once_and_checked():
    from drillnes.checks import U_RANGE, check_voltage

    lo, hi = U_RANGE
    assert lo == 0.0 and hi >= 5.0  # covers the TU/e set-up's voltages and Figs. 8-16 (0-4.2 V)
    assert check_voltage(lo) == lo and check_voltage(hi) == hi and check_voltage(2) == 2.0
    for bad in (-1e-9, hi * (1 + 1e-12), math.nan, math.inf, "abc", "2.5", True):  # a string is not parsed
        with pytest.raises(ParameterError, match="u_c must be"):
            check_voltage(bad)


def test_saved_files_follow_the_umask(tmp_path):
    import os
    import stat

    old = os.umask(0o027)
    try:
        save_model(preset(nes="set1"), tmp_path / "m.toml")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "m.toml").stat().st_mode) == 0o640

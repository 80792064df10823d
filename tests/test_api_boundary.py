"""The typed boundary of the Python API: every public function and model constructor refuses an argument of the
wrong type, or a value without meaning, with the package's own ParameterError naming the argument, and the same
call with a valid value of any accepted type gives the same physical result. Model files are held to the same
rules, in the library and on the command line."""

import math
import re
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from drillnes import (
    Absorber,
    Chain,
    Contact,
    Drive,
    Node,
    SolverSettings,
    Spring,
    load_chain_toml,
    paper,
    preset,
    simulate,
)
from drillnes.checks import PARAMETER_LIMITS
from drillnes.energy import energy_budget
from drillnes.equilibria import critical_real_part, equilibrium, equilibrium_curve, hopf_points
from drillnes.errors import ParameterError
from drillnes.integrate import flow_with_monodromy
from drillnes.io import load_model, load_well
from drillnes.physics import load_well_toml
from drillnes.physics.presets import nes, rig
from drillnes.steady import classify
from test_errors import refused

RIG = preset()
TABLE2 = SimpleNamespace(**paper.TABLE2)
WELL = load_well("wellB")
TORQUE = Drive("torque", torque=1.0)
CHAIN_TEXT = """[drive]
kind = "torque"
torque = 1.0
[[node]]
J = 0.5
friction = { law = "coulomb", T_s = 0.3, T_c = 0.3 }
[[node]]
J = 0.05
[[spring]]
k = 0.1
"""
WELL_PATH = Path(__file__).resolve().parents[1] / "src" / "drillnes" / "presets" / "wellB.toml"

# (what is called, the call, the argument its message must name)
BAD_CALLS = [
    # flags, rules and counts of the right kind
    ("simulate quadratures='no'", lambda: simulate(RIG, 2.0, 1.0, quadratures="no"), "quadratures"),
    ("simulate early_stop=5", lambda: simulate(RIG, 2.0, 1.0, early_stop=5), "early_stop"),
    ("equilibrium_curve n=-1", lambda: equilibrium_curve(RIG, n=-1), "n must be at least 2"),
    ("equilibrium_curve n=1", lambda: equilibrium_curve(RIG, n=1), "n must be at least 2"),
    # a string for a number is refused, not parsed
    ("simulate u_c='a'", lambda: simulate(RIG, "a", 1.0), "u_c"),
    ("simulate u_c='2.0'", lambda: simulate(RIG, "2.0", 1.0), "u_c"),
    ("simulate u_c=b'2.0'", lambda: simulate(RIG, b"2.0", 1.0), "u_c"),
    ("simulate u_c=True", lambda: simulate(RIG, True, 1.0), "u_c"),
    ("simulate t_end='20'", lambda: simulate(RIG, 2.0, "20"), "t_end"),
    ("equilibrium drive_value='a'", lambda: equilibrium(RIG, "a"), "drive_value"),
    ("equilibrium drive_value='2.0'", lambda: equilibrium(RIG, "2.0"), "drive_value"),
    ("hopf_points u_max='10'", lambda: hopf_points(RIG, "10"), "u_max"),
    ("hopf_points n_grid=0.5", lambda: hopf_points(RIG, 10.0, 0.5), "n_grid"),
    # initial states
    ("simulate x0 of shape (3, 1)", lambda: simulate(RIG, 2.0, 1.0, np.zeros((3, 1))), "x0"),
    ("simulate x0 complex", lambda: simulate(RIG, 2.0, 1.0, np.array([1j, 0, 0])), "x0"),
    ("simulate x0 of strings", lambda: simulate(RIG, 2.0, 1.0, ["0", "0", "0"]), "x0"),
    ("simulate x0 a string", lambda: simulate(RIG, 2.0, 1.0, "0,0,0"), "x0"),
    ("simulate x0 of bools", lambda: simulate(RIG, 2.0, 1.0, [True, False, False]), "x0"),
    ("simulate x0 ragged", lambda: simulate(RIG, 2.0, 1.0, [0.0, [0.0], 0.0]), "x0"),
    ("flow_with_monodromy x0 of shape (1, 3)", lambda: flow_with_monodromy(RIG, 2.0, np.zeros((1, 3)), 1.0), "x0"),
    ("simulate t_eval of strings", lambda: simulate(RIG, 2.0, 1.0, t_eval=["0", "1"]), "t_eval"),
    # a string or None where a model goes
    ("simulate model='tue'", lambda: simulate("tue", 2.0, 1.0), "model"),
    ("simulate model=None", lambda: simulate(None, 2.0, 1.0), "model"),
    ("equilibrium model='tue'", lambda: equilibrium("tue", 2.0), "model"),
    ("equilibrium model=None", lambda: equilibrium(None, 2.0), "model"),
    ("hopf_points model='tue'", lambda: hopf_points("tue"), "model"),
    ("hopf_points model=None", lambda: hopf_points(None), "model"),
    ("flow_with_monodromy model={}", lambda: flow_with_monodromy({}, 2.0, None, 1.0), "model"),
    ("classify traj='traj'", lambda: classify("traj"), "traj"),
    ("classify traj=None", lambda: classify(None), "traj"),
    ("classify traj=a model", lambda: classify(RIG), "traj"),
    ("energy_budget traj=None", lambda: energy_budget(None), "traj"),
    ("energy_budget traj='traj'", lambda: energy_budget("traj"), "traj"),
    # solver settings
    ("simulate settings={...}", lambda: simulate(RIG, 2.0, 1.0, settings={"rtol": 1e-9}), "settings"),
    (
        "flow_with_monodromy settings={...}",
        lambda: flow_with_monodromy(RIG, 2.0, None, 1.0, {"rtol": 1e-9}),
        "settings",
    ),
    ("simulate rtol='tight'", lambda: simulate(RIG, 2.0, 1.0, rtol="tight"), "rtol"),
    ("simulate an unknown option", lambda: simulate(RIG, 2.0, 1.0, r_tol=1e-9), "r_tol"),
    ("SolverSettings rtol='tight'", lambda: SolverSettings(rtol="tight"), "rtol"),
    ("SolverSettings rtol=10", lambda: SolverSettings(rtol=10), "rtol must be in (0, 0.1], got 10"),
    ("SolverSettings atol=1e6", lambda: SolverSettings(atol=1e6), "atol must be in (0, 0.001]"),
    ("SolverSettings atol=inf", lambda: SolverSettings(atol=math.inf), "atol"),
    ("SolverSettings eta=1", lambda: SolverSettings(eta=1.0), "eta must be in (0, 0.1]"),
    ("SolverSettings max_steps=2.5", lambda: SolverSettings(max_steps=2.5), "max_steps"),
    # the model constructors
    ("rig(J_u='2.0')", lambda: rig(J_u="2.0"), "J_u"),
    ("rig(J_u=True)", lambda: rig(J_u=True), "J_u"),
    ("rig(absorber=2)", lambda: rig(2), "nes"),
    ("nes(k_nl='a')", lambda: nes("a", 0.025895, 0.0105), "k_nl"),
    ("Chain(names='rig')", lambda: Chain((Node(1.0),), (), TORQUE, names="rig"), "chain.names"),
    ("Chain(nodes='ab')", lambda: Chain("ab", (), TORQUE), "nodes"),
    ("Chain(nodes=None)", lambda: Chain(None, (), TORQUE), "nodes"),
    ("Chain(nodes=(Node, str))", lambda: Chain((Node(1.0), "x"), (Spring(1.0),), TORQUE), "nodes[1]"),
    ("Chain(springs='k')", lambda: Chain((Node(1.0),), "k", TORQUE), "springs"),
    ("Node(J='1')", lambda: Node("1"), "J"),
    ("Contact(T_s=b'1')", lambda: Contact("coulomb", T_s=b"1", T_c=0.1), "T_s"),
    ("Drive(u='2')", lambda: Drive("voltage", k_m=1.0, u="2"), "u"),
    ("Spring(k=None)", lambda: Spring(None), "k"),
    ("Absorber(J='a')", lambda: Absorber(node=0, J="a", k_nl=1.0), "J"),
    ("preset(name=b'tue')", lambda: preset(b"tue"), "name"),
    ("preset(name=['tue'])", lambda: preset(["tue"]), "name"),
    ("preset(nes=b'set1')", lambda: preset(nes=b"set1"), "nes"),
    ("Well(top_drive_inertia='a')", lambda: replace(WELL, top_drive_inertia="a"), "top_drive_inertia"),
    ("Well(sections='a')", lambda: replace(WELL, sections="a"), "sections"),
    ("Well(survey_inclination=4 rad)", lambda: replace(WELL, survey_inclination=(0.0, 0.0, 4.0, 1.0)), "inclination"),
    # bytes where text goes
    ("load_chain_toml(bytes)", lambda: load_chain_toml(CHAIN_TEXT.encode()), "text"),
    ("load_well_toml(bytes)", lambda: load_well_toml(WELL_PATH.read_bytes()), "text"),
    ("load_model(bytes)", lambda: load_model(bytes(WELL_PATH)), "path"),
    ("load_model(None)", lambda: load_model(None), "path"),
    ("load_well(bytes)", lambda: load_well(bytes(WELL_PATH)), "path"),
]


@pytest.mark.parametrize("call, argument", [c[1:] for c in BAD_CALLS], ids=[c[0] for c in BAD_CALLS])
def test_a_bad_argument_is_a_parameter_error_naming_it(call, argument):
    with pytest.raises(ParameterError) as info:
        call()
    message = str(info.value)
    assert argument in message and len(message.splitlines()) == 1, message


def test_the_refusals_say_what_is_expected():
    for call, expects in (
        (lambda: simulate(RIG, "2.0", 1.0), "u_c must be a real number, got str '2.0'"),
        (lambda: simulate(RIG, 2.0, 1.0, np.zeros((3, 1))), "shape (3,), got shape (3, 1)"),
        (lambda: simulate("tue", 2.0, 1.0), "model must be a drillnes Chain"),
        (lambda: simulate(RIG, 2.0, 1.0, settings={}), "settings must be a drillnes.SolverSettings"),
        (lambda: load_chain_toml(b"x"), "decode bytes first"),
    ):
        with pytest.raises(ParameterError, match=re.escape(expects)):
            call()


# Valid values of every accepted type give the same, physically right result.


@pytest.fixture(scope="module")
def run_at_2v():
    return simulate(RIG, 2.0, 20.0, [0.0, 0.0, 0.0])


def test_a_valid_run_is_the_same_for_every_accepted_type(run_at_2v):
    """u_c as an int, numpy scalar or 0-d array, x0 as a tuple of ints or an array, t_end as an int, the
    settings as an object or as options: the same run, bit for bit; and its energy balance closes."""
    for u_c, x0, options in (
        (2, (0, 0, 0), {"settings": SolverSettings(rtol=1e-9, atol=1e-11)}),
        (np.float64(2.0), np.zeros(3, dtype=np.int64), {"rtol": 1e-9}),
        (np.array(2.0), None, {}),
    ):
        tr = simulate(RIG, u_c, 20, x0, **options)
        assert np.array_equal(tr.t, run_at_2v.t) and np.array_equal(tr.y, run_at_2v.y)
    assert energy_budget(run_at_2v).relative_residual < 1e-7
    a, b = classify(run_at_2v, tail=5), classify(run_at_2v, tail=np.float64(5.0))
    assert a == b and a.tail_start == 15.0


def test_a_valid_equilibrium_meets_the_speed_balance_for_every_accepted_type():
    """k_m u_c = T_su + b_u w + T_cl(w), T_cl(w) = T_cbl + (T_sl - T_cbl) exp(-|w / omega_sl|^delta_sl) + b_l w
    (Table 2's values), for u_c given as an int, a float and a numpy scalar."""
    d = TABLE2
    speeds = {equilibrium(RIG, u).omega for u in (4, 4.0, np.float64(4.0), np.int32(4))}
    assert len(speeds) == 1
    (w,) = speeds
    friction = d.T_cbl + (d.T_sl - d.T_cbl) * math.exp(-(abs(w / d.omega_sl) ** d.delta_sl)) + d.b_l * w
    assert d.k_m * 4.0 == pytest.approx(d.T_su + d.b_u * w + friction, rel=1e-12)


def test_valid_hopf_points_are_eigenvalue_crossings_for_every_accepted_type():
    points = hopf_points(RIG, 10)
    assert points and points == hopf_points(RIG, np.float64(10.0), 4000.0)
    for p in points:
        assert abs(critical_real_part(RIG, p["omega"])) < 1e-8 and p["frequency_hz"] > 0


def test_solver_settings_accept_their_bounds_and_refuse_beyond():
    edge = SolverSettings(rtol=0.1, atol=1e-3, eta=0.1, max_steps=1e6)
    assert (edge.rtol, edge.atol, edge.eta, edge.max_steps) == (0.1, 1e-3, 0.1, 1_000_000)
    assert isinstance(edge.max_steps, int) and isinstance(SolverSettings(rtol=np.float32(0.01)).rtol, float)
    for field, value in (("rtol", 0.1 * (1 + 1e-9)), ("rtol", 0.0), ("atol", 1e-3 * (1 + 1e-9)), ("eta", -1e-5)):
        with pytest.raises(ParameterError, match=field):
            SolverSettings(**{field: value})


def test_model_text_and_files_are_told_apart(tmp_path):
    """A pathlib.Path is read as the file; a str is the TOML text itself, and a str naming a file is refused
    with the way to read it."""
    path = tmp_path / "chain.toml"
    path.write_text(CHAIN_TEXT)
    assert load_chain_toml(path) == load_chain_toml(CHAIN_TEXT) == load_model(path)
    assert load_well_toml(WELL_PATH) == load_well_toml(WELL_PATH.read_text()) == WELL
    with pytest.raises(ParameterError, match=r"is the name of a file: pass pathlib.Path\("):
        load_chain_toml(str(path))
    with pytest.raises(ParameterError, match="load_model"):
        load_well_toml(str(WELL_PATH))


def test_parameter_limits_are_inclusive():
    lo, hi = PARAMETER_LIMITS
    assert (lo, hi) == (1e-12, 1e12)
    ds = rig(J_u=hi, J_l=lo)
    assert (ds.parameter("J_u"), ds.parameter("J_l")) == (hi, lo)
    assert (Node(lo).J, Spring(hi).k, Drive("torque", torque=-hi).torque) == (lo, hi, -hi)
    assert Contact("coulomb", T_s=1e-15, T_c=0.0).T_s == 1e-15  # not a divisor: a tiny friction level is fine
    for make in (lambda: Node(lo / 2), lambda: Spring(hi * 2), lambda: nes(0.0025, lo / 2, 0.01)):
        with pytest.raises(ParameterError, match="PARAMETER_LIMITS"):
            make()


# Model files: the values above, and the files themselves, in the library and on the command line.

WELL_TEXT = WELL_PATH.read_text()
BAD_FILES = [
    ("a bool for a number", "[drillstring]\nJ_u = true\n", "J_u must be a real number, got bool True"),
    ("a huge inertia beside a tiny one", "[drillstring]\nJ_u = 1e308\nJ_l = 1e-308\n", "J_u = 1e+308 is beyond 1e+12"),
    ("a tiny inertia", "[drillstring]\nJ_l = 1e-308\n", "J_l = 1e-308 is below 1e-12"),
    ("a bool in a chain", CHAIN_TEXT.replace("J = 0.5", "J = true"), "node[0].J must be a real number"),
    ("a huge stiffness in a chain", CHAIN_TEXT.replace("k = 0.1", "k = 1e13"), "spring[0].k = 1e+13 is beyond"),
    (
        "an inclination of 200 degrees",
        WELL_TEXT.replace("inclination = [0.0, 0.0, 60.0, 60.0]", "inclination = [0.0, 0.0, 200.0, 60.0]"),
        "well.survey.inclination[2] (the station at md = 1600 m) must be in [0, 180] degrees, got 200",
    ),
    ("a binary file", bytes(range(256)) * 4, "model file 'model.toml' is not UTF-8 text"),
]


def _write(path, content):
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)


@pytest.mark.parametrize("content, message", [c[1:] for c in BAD_FILES], ids=[c[0] for c in BAD_FILES])
def test_a_bad_model_file_is_one_line_naming_the_key(tmp_path, monkeypatch, content, message):
    assert "inclination = [0.0, 0.0, 60.0, 60.0]" in WELL_TEXT  # what the inclination case edits
    _write(tmp_path / "model.toml", content)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ParameterError) as info:
        load_model("model.toml")
    assert str(info.value).startswith(message), str(info.value)
    refused(["simulate", "--model", "model.toml", "--t-end", "5"], message, tmp_path)


def test_inclinations_from_0_to_180_degrees_are_wells(tmp_path):
    """The bounds are inclusive; a horizontal stretch doubles the side friction of a 30-degree one (sin 90 =
    2 sin 30)."""
    path = tmp_path / "well.toml"
    for survey in ("[0.0, 0.0, 180.0, 180.0]", "[0.0, 0.0, 90.0, 90.0]", "[0.0, 0.0, 30.0, 30.0]"):
        path.write_text(WELL_TEXT.replace("[0.0, 0.0, 60.0, 60.0]", survey))
        assert load_well(path).survey_inclination[2] == pytest.approx(math.radians(float(survey.split(",")[2])))
    flat, steep = (
        load_well_toml(WELL_TEXT.replace("inclination = [0.0, 0.0, 60.0, 60.0]", f"inclination = {[d] * 4}"))
        for d in (90.0, 30.0)
    )
    assert flat.break_away_torque() == pytest.approx(2 * steep.break_away_torque(), rel=1e-12)


def test_a_binary_storage_file_is_one_line_naming_it(tmp_path):
    (tmp_path / "st.journal").write_bytes(bytes(range(256)) * 4)
    refused(
        ["optimize", "--budget", "2", "--storage", "st.journal"],
        "storage 'st.journal' is not an optuna journal: not UTF-8 text",
        tmp_path,
    )

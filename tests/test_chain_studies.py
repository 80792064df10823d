"""Studies on any chain: Table 8's criteria, the TMD comparison, robustness, the design search and
the wavelet analysis take a chain and the span of its drive parameter from its model file. The paper's rig
written as a chain with its own span is checked against the rig's own code path; the wavelet ridge of a
three-node chain against its simulated period."""

import json
import math

import numpy as np
import pytest

from drillnes import preset, simulate
from drillnes.design import (
    SearchParameter,
    chain_design,
    chain_problem,
    design_absorbers,
    score_system,
    tuned_absorbers,
    uncertain_friction,
)
from drillnes.errors import ParameterError
from drillnes.paper import FIG8_POINTS
from drillnes.periodic import find_periodic_orbit
from drillnes.physics import Chain
from drillnes.physics.chain import load_chain_toml
from drillnes.physics.names import Names
from drillnes.steady import classify
from drillnes.study import criteria, study_ranges
from drillnes.wavelet import analyse
from paper_laws import RIG_AS_CHAIN, RIG_STRING
from test_chain_files import run

# The rig with NES set 1, studied over the paper's criterion-2 span [0, 3.83] V, at 2 V.
RIG_SPAN = RIG_AS_CHAIN.replace("k_m = 4.3228\n", "k_m = 4.3228\nu = 2.0\nrange = [0.0, 3.83]\n")
THREE_NODE = '[drive]\nkind = "voltage"\nk_m = 4.3228\nu = 2.0\nrange = [0.0, 4.0]\n' + RIG_STRING.replace(
    "k = 0.0775", "k = 0.155\n[[spring]]\nk = 0.155"
).replace("[[node]]\nJ = 0.0414", "[[node]]\nJ = 0.05\n[[node]]\nJ = 0.0414", 1)


@pytest.fixture(scope="module")
def rig_chain() -> Chain:
    chain = load_chain_toml(RIG_SPAN)
    assert isinstance(chain, Chain) and chain.names == Names()  # its own span: not the rig's names and spans
    return chain


def test_the_span_comes_from_the_model_file(rig_chain):
    r = study_ranges(rig_chain)
    assert r.parameter == "drive.u" and r.criterion2 == (0.0, 3.83) and r.diagram == (0.0, 3.83)
    # Criterion 3 starts where the bare string's equilibrium regains stability: Fig. 8's point C.
    assert r.criterion3[0] == pytest.approx(FIG8_POINTS["C"], abs=0.005)
    assert r.criterion3[1] == 3.83
    with pytest.raises(ParameterError, match=r"add range = \[lo, hi\] to its \[drive\] table"):
        study_ranges(load_chain_toml(RIG_AS_CHAIN))
    for bad in ("[1.0, 1.0]", "[0.0]", "[0.0, inf]", '"wide"'):
        with pytest.raises(ParameterError, match="drive.range"):
            load_chain_toml(RIG_AS_CHAIN.replace("k_m = 4.3228", f"k_m = 4.3228\nrange = {bad}"))


def test_criteria_of_the_rig_as_a_chain_are_the_rigs(rig_chain):
    """The rig from its file with its own span and the rig's preset with the paper's spans: criteria 1 and 2
    agree to 1e-9; criterion 3 is the rig's stable cycles measured from the chain's own start (u_h2, not the
    printed 1.69 V)."""
    chain = criteria(rig_chain)
    rig = criteria(preset(nes="set1"))
    assert chain["criterion1"] == pytest.approx(rig["criterion1"], abs=1e-9)
    assert chain["criterion2"] == pytest.approx(rig["criterion2"], abs=1e-9)
    lo, hi = study_ranges(rig_chain).criterion3
    covered = sum(max(0.0, min(b, hi) - max(a, lo)) for a, b in rig["stable_cycle_intervals"])
    assert chain["criterion3"] == pytest.approx(100 * (1 - covered / (hi - lo)), abs=1e-6)
    assert np.allclose(chain["stable_cycle_intervals"], rig["stable_cycle_intervals"], atol=1e-8)


def test_tmd_is_tuned_to_the_limit_cycle(rig_chain):
    """A TMD of the NES's inertia, dashpot and node, its spring tuned to the bare string's limit cycle: by
    shooting on the rig's preset at its own 2 V, the same as by shooting on the rig's file, and as by
    simulation."""
    tuned, period = tuned_absorbers(rig_chain, 2.0)
    (a,), (orig,) = tuned.absorbers, rig_chain.absorbers
    assert a.k_nl == 0 and a.J == orig.J and a.c == orig.c and a.node == orig.node
    assert math.sqrt(a.k_lin / a.J) == pytest.approx(2 * math.pi / period, rel=1e-12)
    from_preset, preset_period = tuned_absorbers(preset(nes="set1"))
    assert from_preset.absorbers[0].k_lin == pytest.approx(a.k_lin, rel=1e-9)
    assert preset_period == pytest.approx(find_periodic_orbit(preset(), 2.0).period, rel=1e-12)
    bare = simulate(Chain(rig_chain.nodes, rig_chain.springs, rig_chain.drive), None, 400.0)
    assert classify(bare).period == pytest.approx(period, rel=1e-6)  # shooting against simulation


def test_robustness_varies_the_bits_friction_by_its_names(rig_chain):
    """The bit's friction parameters: by path on a chain, by the paper's names on the rig (the same ones)."""
    paths = [f"node[1].friction.{k}" for k in ("T_s", "T_c", "omega_s", "delta", "b")]
    assert list(uncertain_friction(rig_chain)) == paths
    assert list(uncertain_friction(preset(nes="set3"))) == ["T_sl", "T_cbl", "omega_sl", "delta_sl", "b_l"]
    assert [preset().parameter(p) for p in paths] == [preset().parameter(k) for k in uncertain_friction(preset())]


def test_an_absorbers_node_is_a_parameter(rig_chain):
    moved = rig_chain.with_parameter("absorber[0].node", 0)
    from_file = load_chain_toml(RIG_SPAN.replace("node = 1", "node = 0"))
    assert moved == from_file and moved.absorbers[0].node == 0
    assert rig_chain.with_parameter("absorber[0].node", -2) == from_file  # counted from the bit
    with pytest.raises(ParameterError, match="whole node index"):
        rig_chain.with_parameter("absorber[0].node", 0.5)
    with pytest.raises(ParameterError, match="nodes 0 .. 1"):
        rig_chain.with_parameter("absorber[0].node", 2)
    # An NES on the heavy top disc barely moves it: the bit's stick-slip stays (criterion 1 near 0).
    top = score_system(moved, "linear")
    bit = score_system(rig_chain, "linear")
    assert abs(top["criterion1"]) < abs(bit["criterion1"])


def test_design_search_over_named_parameters(rig_chain, tmp_path):
    """Each design the search reports is scored as the chain file with those values written in it."""
    search = [SearchParameter.parse("absorber[0].c=0.008:0.03:log")]
    res = design_absorbers(chain_problem(rig_chain, search), 2, seed=1, verify=False, workers=2)
    assert len(res.designs) == 2 and res.best in res.designs
    # The reference is the file's own design, scored as the chain is.
    assert res.references["file_design"]["criterion2"] == pytest.approx(
        score_system(rig_chain, "linear")["criterion2"], abs=1e-12
    )
    for d in res.designs:
        c = d["params"]["absorber[0].c"]
        assert 0.008 <= c <= 0.03
        written = load_chain_toml(RIG_SPAN.replace("c = 0.0105", f"c = {c!r}"))
        assert written == chain_design(rig_chain, d["params"])
        assert d["criterion2"] == pytest.approx(score_system(written, "linear")["criterion2"], abs=1e-12)
    for text in ("absorber[0].c", "absorber[0].c=1:0", "absorber[0].c=0:1:log", "absorber[0].c=1:2:cubic"):
        with pytest.raises(ParameterError):
            SearchParameter.parse(text)


def test_wavelet_ridge_of_a_three_node_chain_is_its_inverse_period():
    chain = load_chain_toml(THREE_NODE)
    assert chain.n_nodes == 3 and not chain.absorbers
    tr = simulate(chain, None, 400.0)
    period = classify(tr).period
    assert period is not None
    res = analyse(tr)
    f = res["f_bit"][res["valid"] & (tr.t > 100)]
    assert np.median(f) * period == pytest.approx(1.0, abs=0.02)


def test_compare_on_a_chain_runs_it_with_and_without_its_absorbers(tmp_path):
    (tmp_path / "rig.toml").write_text(RIG_SPAN)
    (tmp_path / "bare.toml").write_text(RIG_SPAN[: RIG_SPAN.index("[[absorber]]")])
    r = run(["compare", "--model", "rig.toml", "--t-end", "200", "--plot", "c.png", "--json"], tmp_path)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    bare = json.loads(run(["simulate", "--model", "bare.toml", "--t-end", "200", "--json"], tmp_path).stdout)
    assert out["without_absorbers"] == bare["steady"] and out["without_absorbers"]["kind"] == "periodic"
    with_nes = json.loads(run(["simulate", "--model", "rig.toml", "--t-end", "200", "--json"], tmp_path).stdout)
    assert out["with_absorbers"] == with_nes["steady"]
    assert (tmp_path / "c.png").stat().st_size > 0
    assert math.isclose(out["u"], 2.0)

"""The general torsional chain (drillnes.physics): on the paper's rig against the paper's equations
written out here independently (Eqs. 1-5 and 12, with the erratum), its energy balance on a three-node chain,
its analytic Jacobian and event gradients against finite differences, and its model file."""

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest

from drillnes.errors import ParameterError
from drillnes.physics import Absorber, Chain, Contact, Drive, Node, Spring, load_chain_toml
from drillnes.physics import field as F
from drillnes.physics.names import Names
from drillnes.physics.presets import RIG_PARAMETERS, nes, preset, rig
from paper_laws import RIG_AS_CHAIN, rig_parameters

MODES = (-1, 0, 1)
RIG_MODELS = {
    "no_nes": preset(),
    "set1": preset(nes="set1"),
    "nltva": rig(nes(k_nl=0.002515, J_add=0.025895, c_a=0.0105, k_lin=0.0431)),
}

PAPER_TOML = RIG_AS_CHAIN  # the paper's rig with NES set 1, as a chain model file


def random_states(rng, n_states, count):
    """States over the ranges the rig visits (twists of a few rad, speeds up to ~10 rad/s), both signs."""
    return rng.uniform(-1.0, 1.0, size=(count, n_states)) * np.where(np.arange(n_states) % 2 == 0, 4.0, 8.0)


def rig_cases(name):
    model = RIG_MODELS[name]
    rng = np.random.default_rng(sum(map(ord, name)))
    u = float(rng.uniform(0.0, 5.0))
    ca = model.with_drive_parameter(u).packed()  # (fpar, ipar)
    return model, u, ca, random_states(rng, model.n_states, 60)


def paper_applied_torques(model, u, x):
    """Torques on the upper and lower disc from everything but their own friction (Eqs. 1-5, 12)."""
    d = rig_parameters(model)
    upper = d.k_m * u + d.k_theta * x[0]
    lower = -d.k_theta * x[0]
    if model.absorbers:
        lower += d.k_lin * x[3] + d.k_nl * x[3] ** 3 + d.c_a * (x[4] - x[2])
    return upper, lower


def paper_rhs(model, u, x, modes):
    """The paper's equations in the given disc modes; a slip mode's friction is sign * level + b w."""
    d = rig_parameters(model)
    tu, tl = paper_applied_torques(model, u, x)
    wu, wl = x[1], x[2]
    fu = modes[0] * d.T_su + d.b_u * wu
    fl = modes[1] * (d.T_cbl + (d.T_sl - d.T_cbl) * math.exp(-(abs(wl / d.omega_sl) ** d.delta_sl))) + d.b_l * wl
    out = [wl - wu, 0.0 if modes[0] == 0 else (tu - fu) / d.J_u, 0.0 if modes[1] == 0 else (tl - fl) / d.J_l]
    if model.absorbers:
        torque = d.k_lin * x[3] + d.k_nl * x[3] ** 3 + d.c_a * (x[4] - wl)
        out += [x[4] - wl, -torque / d.J_add]
    return np.array(out)


def chain_rhs(x, modes, ca):
    out = np.empty(x.shape[0])
    F.chain_rhs(x, modes, *ca, out)
    return out


def fd_jacobian(x, modes, ca, h=1e-6):
    n = x.shape[0]
    a = np.empty((n, n))
    for k in range(n):
        step = h * max(1.0, abs(x[k]))
        xp, xm = x.copy(), x.copy()
        xp[k] += step
        xm[k] -= step
        a[:, k] = (chain_rhs(xp, modes, ca) - chain_rhs(xm, modes, ca)) / (2 * step)
    return a


# -- the paper's rig: the chain equals the paper's equations -----------------------------------------------------
def test_layout_of_the_paper_rig():
    chain = preset(nes="set1")
    assert chain.n_states == 5
    assert chain.layout_names == ("alpha[1]", "omega[0]", "omega[1]", "alpha_a[0]", "omega_a[0]")
    # Its names are the paper's, at the same positions (alpha, omega_u, omega_l, alpha_a, omega_a).
    rig_names = dict(zip(chain.state_names, range(5)))
    assert tuple(rig_names) == ("alpha", "omega_u", "omega_l", "alpha_a", "omega_a")
    assert chain.alpha_index(1) == rig_names["alpha"]
    assert chain.omega_index(0) == rig_names["omega_u"] and chain.omega_index(1) == rig_names["omega_l"]
    assert preset().state_names == ("alpha", "omega_u", "omega_l")
    assert replace(preset(), names=Names()).state_names == ("alpha[1]", "omega[0]", "omega[1]")


@pytest.mark.parametrize("name", sorted(RIG_MODELS))
def test_rig_field_equals_the_paper(name):
    model, u, ca, states = rig_cases(name)
    for x in states:
        for m in itertools.product(MODES, repeat=2):
            modes = np.array(m, dtype=np.int64)
            ref = paper_rhs(model, u, x, m)
            got = chain_rhs(x, modes, ca)
            np.testing.assert_allclose(got, ref, rtol=1e-13, atol=1e-13 * max(1.0, np.abs(ref).max()))


@pytest.mark.parametrize("name", sorted(RIG_MODELS))
def test_rig_jacobian_equals_finite_differences(name):
    model, u, ca, states = rig_cases(name)
    n = model.n_states
    a = np.empty((n, n))
    for x in states[:25]:
        for m in itertools.product(MODES, repeat=2):
            modes = np.array(m, dtype=np.int64)
            F.chain_jacobian(x, modes, *ca, a)
            np.testing.assert_allclose(a, fd_jacobian(x, modes, ca), rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("name", sorted(RIG_MODELS))
def test_rig_events_equal_the_paper(name):
    """Applied torques, static limits (T_su, T_sl = T_cl(0)) and the event functions: the speed in slip, the
    margined static limit minus |T_app| in stick."""
    model, u, ca, states = rig_cases(name)
    d = rig_parameters(model)
    for x in states:
        torques = paper_applied_torques(model, u, x)
        for disc, limit in ((0, d.T_su), (1, d.T_sl)):
            assert F.applied_torque(disc, x, *ca) == pytest.approx(torques[disc], rel=1e-13, abs=1e-13)
            assert F.static_limit(disc, *ca) == limit
            assert F.event_value(disc, 1, x, *ca) == x[1 + disc]
            assert F.event_value(disc, -1, x, *ca) == -x[1 + disc]
            assert F.event_value(disc, 0, x, *ca) == pytest.approx(
                limit * (1 + F.STICK_MARGIN) - abs(torques[disc]), rel=1e-13, abs=1e-13
            )


# -- a three-node chain: energy balance, Jacobian, events --------------------------------------------------------
def three_node_chain(drive=None):
    nodes = (
        Node(0.4765, Contact("coulomb", T_s=0.42, T_c=0.37975, b=2.4245), d=0.01),
        Node(0.2, d=0.03),
        Node(0.0414, Contact("stribeck", T_s=0.2781, T_c=0.0473, omega_s=1.4302, delta=2.0575, b=0.0105)),
    )
    springs = (Spring(0.0775, c=0.002), Spring(0.12, c=0.001))
    absorbers = (
        Absorber(node=1, J=0.025895, k_nl=0.002515, c=0.0105),  # NES on the middle node
        Absorber(node=-1, J=0.01, k_lin=0.03, k_nl=0.001, c=0.004),
    )  # NLTVA on the bit
    return Chain(nodes, springs, drive or Drive("voltage", k_m=4.3228, u=2.0), absorbers)


DRIVES = {
    "voltage": Drive("voltage", k_m=4.3228, u=2.0),
    "torque": Drive("torque", torque=1.3),
    "pi": Drive("pi", omega_ref=5.0, k_p=0.8, k_i=0.3),
    "pi_lag": Drive("pi", omega_ref=5.0, k_p=0.8, k_i=0.3, tau_ref=2.0),
    "impedance": Drive("impedance", omega_ref=5.0, k_p=0.8, k_i=0.3, impedance=0.25, tau_hp=3.0),
    "impedance_lag": Drive("impedance", omega_ref=5.0, k_p=0.8, k_i=0.3, tau_ref=2.0, impedance=0.25, tau_hp=3.0),
}


def energy_terms(chain, x, modes, f):
    """(d/dt of kinetic + spring energy, drive power - dissipation), written from the parts, not the arrays."""
    n = chain.n_nodes
    w = [x[chain.omega_index(i)] for i in range(n)]
    dw = [f[chain.omega_index(i)] for i in range(n)]
    rate = sum(nd.J * w[i] * dw[i] for i, nd in enumerate(chain.nodes))
    rate += sum(s.k * x[i] * f[i] for i, s in enumerate(chain.springs))
    dissipation = sum(nd.d * w[i] ** 2 for i, nd in enumerate(chain.nodes))
    dissipation += sum(s.c * (w[i + 1] - w[i]) ** 2 for i, s in enumerate(chain.springs))
    for j, ab in enumerate(chain.absorbers):
        ia = 2 * n - 1 + 2 * j
        a, wa = x[ia], x[ia + 1]
        rate += ab.J * wa * f[ia + 1] + (ab.k_lin * a + ab.k_nl * a**3) * f[ia]
        dissipation += ab.c * (wa - w[ab.node]) ** 2
    for c, i in enumerate(chain.contact_nodes):
        ct = chain.nodes[i].contact
        level = ct.T_c
        if ct.law == "stribeck":
            level += (ct.T_s - ct.T_c) * math.exp(-(abs(w[i] / ct.omega_s) ** ct.delta))
        dissipation += (math.copysign(level, w[i]) + ct.b * w[i]) * w[i]
    dr = chain.drive
    if dr.kind == "voltage":
        torque = dr.k_m * dr.u
    elif dr.kind == "torque":
        torque = dr.torque
    else:
        z = 2 * n - 1 + 2 * len(chain.absorbers)
        error = (x[z + 1] if dr.tau_ref > 0 else dr.omega_ref) - w[0]
        if dr.kind == "impedance":  # the reference less the string torque's fluctuation at the top over Z
            top = chain.springs[0]
            string_torque = -(top.k * x[0] + top.c * (w[1] - w[0]))
            error -= (string_torque - x[chain.n_states - 1]) / dr.impedance
        torque = dr.k_p * error + dr.k_i * x[z]
    return rate, torque * w[0] - dissipation, abs(torque * w[0]) + abs(dissipation)


@pytest.mark.parametrize("drive", sorted(DRIVES))
def test_three_node_energy_rate(drive):
    chain = three_node_chain(DRIVES[drive])
    ca = chain.packed()
    rng = np.random.default_rng(3)
    for x in random_states(rng, chain.n_states, 200):
        # Slipping in the direction of each contact node's speed (the physical slip modes).
        modes = np.array([1 if x[chain.omega_index(i)] > 0 else -1 for i in chain.contact_nodes], dtype=np.int64)
        f = chain_rhs(x, modes, ca)
        rate, balance, scale = energy_terms(chain, x, modes, f)
        assert abs(rate - balance) <= 1e-10 * scale


@pytest.mark.parametrize("drive", sorted(DRIVES))
def test_three_node_jacobian_and_event_gradients(drive):
    chain = three_node_chain(DRIVES[drive])
    ca = chain.packed()
    n = chain.n_states
    assert n == 2 * 3 - 1 + 2 * 2 + chain.drive.n_states
    rng = np.random.default_rng(5)
    a = np.empty((n, n))
    g = np.empty(n)
    for x in random_states(rng, n, 6):
        for m in itertools.product(MODES, repeat=2):
            modes = np.array(m, dtype=np.int64)
            F.chain_jacobian(x, modes, *ca, a)
            np.testing.assert_allclose(a, fd_jacobian(x, modes, ca), rtol=1e-6, atol=1e-6)
            for c, i in enumerate(chain.contact_nodes):
                if m[c] == F.STICK:  # a stuck node does not move, and its speed row is zero
                    assert chain_rhs(x, modes, ca)[chain.omega_index(i)] == 0.0
                    assert not a[chain.omega_index(i)].any()
                F.event_gradient(c, m[c], x, *ca, g)
                fd = np.empty(n)
                for k in range(n):
                    xp, xm = x.copy(), x.copy()
                    xp[k] += 1e-6
                    xm[k] -= 1e-6
                    fd[k] = (F.event_value(c, m[c], xp, *ca) - F.event_value(c, m[c], xm, *ca)) / 2e-6
                np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-6)


def test_stuck_node_contact_balances_applied_torque():
    """In stick the node's acceleration is zero: the contact torque is the applied torque, below T_s."""
    chain = three_node_chain()
    ca = chain.packed()
    x = np.zeros(chain.n_states)
    x[0] = 0.5  # alpha[1]: node 0 pulled back by the string
    modes = np.array([0, 0], dtype=np.int64)
    f = chain_rhs(x, modes, ca)
    assert f[chain.omega_index(0)] == 0.0 and f[chain.omega_index(2)] == 0.0
    t0 = 4.3228 * 2.0 + 0.0775 * 0.5
    assert F.applied_torque(0, x, *ca) == pytest.approx(t0, rel=1e-15)
    assert F.event_value(0, 0, x, *ca) == pytest.approx(0.42 * (1 + F.STICK_MARGIN) - t0, rel=1e-14)
    # Node 1 has no contact: it accelerates under the spring torque.
    assert f[chain.omega_index(1)] == pytest.approx(-0.0775 * 0.5 / 0.2, rel=1e-14)


# -- model file --------------------------------------------------------------------------------------------------
def test_paper_toml_gives_the_arrays_of_the_model():
    got = load_chain_toml(PAPER_TOML).parameter_arrays()
    rig_set1 = preset(nes="set1").with_drive_parameter(0.0)  # the file names no voltage: 0 V
    ref = rig_set1.parameter_arrays()
    for name in ref._fields:
        a, b = getattr(got, name), getattr(ref, name)
        assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b), name
    for a, b in zip(load_chain_toml(PAPER_TOML).packed(), rig_set1.packed()):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    # Counted from the bit, node = -1 is the same node.
    assert load_chain_toml(PAPER_TOML.replace("node = 1", "node = -1")) == load_chain_toml(PAPER_TOML)


BAD_TOML = {
    "unknown top key": ("[[node]]", "[extra]\nx = 1\n[[node]]"),
    "unknown node key": ("J = 0.0414", "J = 0.0414\nmass = 3"),
    "unknown friction key": ("b = 2.4245 }", "b = 2.4245, omega_s = 1.0 }"),
    "unknown drive key": ("k_m = 4.3228", "k_m = 4.3228\nk_p = 1.0"),
    "unknown absorber key": ("c = 0.0105", "c = 0.0105\nd = 0.1"),
    "negative inertia": ("J = 0.0414", "J = -0.0414"),
    "zero inertia": ("J = 0.4765", "J = 0.0"),
    "nan": ("k = 0.0775", "k = nan"),
    "inf": ("J = 0.025895", "J = inf"),
    "T_c above T_s": ("T_c = 0.0473", "T_c = 0.5"),
    "unknown law": ('law = "stribeck"', 'law = "dahl"'),
    "unknown drive kind": ('kind = "voltage"', 'kind = "diesel"'),
    "missing stribeck key": ("delta = 2.0575, ", ""),
    "absorber on a missing node": ("node = 1", "node = 2"),
    "absorber below the top": ("node = 1", "node = -3"),
    "too many springs": ("[[absorber]]", "[[spring]]\nk = 1.0\n[[absorber]]"),
    "too few springs": ("[[spring]]\nk = 0.0775\n", ""),
    "absorber without spring": ("k_nl = 0.002515\n", ""),
    "text where a number goes": ("k = 0.0775", 'k = "soft"'),
    "not TOML": ("[[spring]]", "[[spring"),
}


@pytest.mark.parametrize("case", sorted(BAD_TOML))
def test_invalid_model_files_are_refused(case):
    old, new = BAD_TOML[case]
    assert old in PAPER_TOML
    with pytest.raises(ParameterError) as err:
        load_chain_toml(PAPER_TOML.replace(old, new, 1))
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    "make",
    [
        lambda: Node(0.0),
        lambda: Node(float("nan")),
        lambda: Node(1.0, d=-0.1),
        lambda: Contact("coulomb", T_s=0.3, T_c=0.4),
        lambda: Contact("stribeck", T_s=0.3, T_c=0.1, omega_s=1.0),
        lambda: Contact("coulomb", T_s=0.3, T_c=0.3, delta=2.0),
        lambda: Contact("viscous", T_s=0.3, T_c=0.3),
        lambda: Spring(0.0),
        lambda: Spring(1.0, c=float("inf")),
        lambda: Absorber(node=0, J=-1.0, k_nl=1.0),
        lambda: Absorber(node=0.5, J=1.0, k_nl=1.0),
        lambda: Drive("pi", omega_ref=1.0, k_p=1.0),
        lambda: Drive("voltage", k_m=1.0, torque=2.0),
        lambda: Drive("pi", omega_ref=1.0, k_p=1.0, k_i=1.0, tau_ref=-1.0),
        lambda: Drive("impedance", omega_ref=1.0, k_p=1.0, k_i=1.0, tau_hp=1.0),
        lambda: Drive("impedance", omega_ref=1.0, k_p=1.0, k_i=1.0, impedance=0.0, tau_hp=1.0),
        lambda: Drive("pi", omega_ref=1.0, k_p=1.0, k_i=1.0, impedance=1.0),
        lambda: Chain((Node(1.0),), (), Drive("impedance", omega_ref=1.0, k_p=1.0, k_i=1.0, impedance=1.0, tau_hp=1.0)),
        lambda: Chain((Node(1.0), Node(1.0)), (), Drive("torque", torque=1.0)),
    ],
)
def test_invalid_parts_are_refused(make):
    with pytest.raises(ParameterError):
        make()


def test_rig_parameter_paths_name_the_rig_parameters():
    """Every path of the rig's names holds, in the rig's chain, the value the paper gives that name (Tables 2
    and 7, k_lin and u_c as set here); a name standing for two paths (T_su) holds in both."""
    from drillnes import paper
    from drillnes.continuation import Problem

    chain = preset(nes="set1").with_parameter("k_lin", 0.01).with_drive_parameter(1.7)
    nes_values = {**paper.NES_SETS["set1"], "k_lin": 0.01}
    values = {**paper.TABLE2, **nes_values, "u": 1.7, "u_c": 1.7}
    for name, paths in RIG_PARAMETERS:
        for path in paths.split("|"):
            assert _value_at(chain, path) == values[name], path
        assert chain.parameter(name) == values[name]
        if "|" not in paths:
            assert Problem(chain, name).param == (chain.drive_path if name in ("u", "u_c") else name)


def _value_at(chain, path):
    """The value a parameter path names, found by walking the chain's parts (not through Chain.parameter)."""
    head, _, leaf = path.rpartition(".")
    part = chain
    for step in head.split("."):
        kind, _, index = step.partition("[")
        part = getattr(
            part,
            {"node": "nodes", "absorber": "absorbers", "spring": "springs", "friction": "contact"}.get(kind, kind),
        )
        if index:
            part = part[int(index.rstrip("]"))]
    return getattr(part, leaf)

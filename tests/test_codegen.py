"""The field and Jacobian generated for a chain's topology (drillnes.physics.codegen) against the generic ones of
drillnes.physics.field, which the rest of the suite checks against the paper's equations, energy balances and
finite differences. The generated code sums the same terms in the same order, so the two agree bit for bit."""

import os

import numpy as np
import pytest
from numba import njit, typeof

from drillnes import SolverSettings, preset, simulate
from drillnes.physics import Chain, Contact, Drive, Node, Spring
from drillnes.physics import codegen as G
from drillnes.physics import field as F
from test_chain import DRIVES, three_node_chain


@njit(cache=True)
def generated_field(topo, x, modes, fpar, ipar, switch, eta, push, out):
    G.chain_field(topo, x, modes, fpar, ipar, switch, eta, push, out)


@njit(cache=True)
def generated_jacobian(topo, x, modes, fpar, ipar, a):
    G.chain_jacobian(topo, x, modes, fpar, ipar, a)


@njit(cache=True)
def generated_events(topo, x, f, modes, fpar, ipar, values, rates):
    for c in range(modes.shape[0]):
        values[c] = G.event_value(topo, c, modes[c], x, fpar, ipar)
        rates[c] = G.event_rate(topo, c, modes[c], x, f, fpar, ipar)


@njit(cache=True)
def generic_events(x, f, modes, fpar, ipar, values, rates):
    for c in range(modes.shape[0]):
        values[c] = F.event_value(c, modes[c], x, fpar, ipar)
        rates[c] = F.event_rate(c, modes[c], x, f, fpar, ipar)


def two_free_nodes():
    """A chain whose top has no contact (a node that always moves) and a Coulomb bit, on a torque drive."""
    nodes = (Node(0.3, d=0.02), Node(0.05, Contact("coulomb", T_s=0.3, T_c=0.25, b=0.01)))
    return Chain(nodes, (Spring(0.09, c=0.003),), Drive("torque", torque=0.8))


CHAINS = {
    "rig": lambda: preset().with_drive_parameter(2.0),
    "rig, NES set 1": lambda: preset(nes="set1").with_drive_parameter(2.0),
    "free top, torque drive": two_free_nodes,
    **{f"three nodes, two absorbers, {d}": (lambda d=d: three_node_chain(DRIVES[d])) for d in sorted(DRIVES)},
}


def states(n_states, n_contacts, rng, count=40):
    """Random states (speeds of either sign, some exactly zero) and every combination of contact modes."""
    for _ in range(count):
        x = rng.normal(0.0, 2.0, n_states)
        x[rng.random(n_states) < 0.15] = 0.0
        for code in range(3**n_contacts):
            modes = np.array([(code // 3**c) % 3 - 1 for c in range(n_contacts)], dtype=np.int64)
            yield x, modes


@pytest.mark.parametrize("name", sorted(CHAINS))
def test_generated_field_jacobian_and_events_equal_the_generic_ones_bit_for_bit(name):
    fpar, ipar = CHAINS[name]().packed()
    event_driven, switch = G.topology(fpar, ipar, False, True), G.topology(fpar, ipar, True, True)
    assert G.GENERIC not in (event_driven.spec, switch.spec) and event_driven.spec != switch.spec
    n = F.n_states(fpar, ipar)
    nc = int(ipar[F.IP_N_CONTACTS])
    rng = np.random.default_rng(11)
    want, got = np.empty(n), np.empty(n)
    a_want, a_got = np.empty((n, n)), np.empty((n, n))
    events_want, events_got = np.empty((2, nc)), np.empty((2, nc))
    compared = 0
    for x, modes in states(n, nc, rng):
        F.chain_field(x, modes, fpar, ipar, False, 0.0, 0.0, want)
        generated_field(event_driven, x, modes, fpar, ipar, False, 0.0, 0.0, got)
        assert np.array_equal(got, want), (x, modes)
        F.chain_field(x, modes, fpar, ipar, True, 1e-3, 50.0, want)
        generated_field(switch, x, modes, fpar, ipar, True, 1e-3, 50.0, got)
        assert np.array_equal(got, want), (x, modes)
        F.chain_jacobian(x, modes, fpar, ipar, a_want)
        generated_jacobian(event_driven, x, modes, fpar, ipar, a_got)
        assert np.array_equal(a_got, a_want), (x, modes)
        f = rng.normal(0.0, 1.0, n)  # any rate vector: event_rate is linear in it
        generic_events(x, f, modes, fpar, ipar, events_want[0], events_want[1])
        generated_events(event_driven, x, f, modes, fpar, ipar, events_got[0], events_got[1])
        assert np.array_equal(events_got, events_want), (x, modes)
        compared += 1
    assert compared == 40 * 3**nc


def test_generated_jacobian_is_the_derivative_of_the_generated_field():
    """Independently of the generic code: central differences of the generated field (slipping contacts, away
    from zero speed, where the field is smooth)."""
    fpar, ipar = three_node_chain(DRIVES["impedance_lag"]).packed()
    topo = G.topology(fpar, ipar, False, True)
    n = F.n_states(fpar, ipar)
    rng = np.random.default_rng(3)
    a = np.empty((n, n))
    plus, minus = np.empty(n), np.empty(n)
    for _ in range(10):
        x = rng.normal(0.0, 1.0, n)
        modes = np.array([1, -1], dtype=np.int64)
        x[F.omega_index(0, 3)] = 2.0 + abs(x[F.omega_index(0, 3)])
        x[F.omega_index(2, 3)] = -2.0 - abs(x[F.omega_index(2, 3)])
        generated_jacobian(topo, x, modes, fpar, ipar, a)
        for k in range(n):
            h = 1e-6 * max(1.0, abs(x[k]))
            xp, xm = x.copy(), x.copy()
            xp[k] += h
            xm[k] -= h
            generated_field(topo, xp, modes, fpar, ipar, False, 0.0, 0.0, plus)
            generated_field(topo, xm, modes, fpar, ipar, False, 0.0, 0.0, minus)
            np.testing.assert_allclose(a[:, k], (plus - minus) / (2 * h), rtol=1e-6, atol=1e-7)


def test_topologies():
    """Same topology for the same parts whatever their values; the switch model and a lagged reference are
    topologies of their own; long chains use the generic code; the numba type carries the generator's source
    hash, so edited code is never loaded from numba's cache."""
    rig = preset().with_drive_parameter(2.0).packed()
    rig_other_values = preset().with_drive_parameter(3.1).packed()
    assert G.topology(*rig, False, True) is G.topology(*rig_other_values, False, True)
    nes = preset(nes="set2").with_drive_parameter(2.0).packed()
    assert G.topology(*rig, False, True).spec != G.topology(*nes, False, True).spec
    assert G.topology(*rig, False, True).spec + ";switch" == G.topology(*rig, True, True).spec
    pi = three_node_chain(DRIVES["pi"]).packed()
    pi_lag = three_node_chain(DRIVES["pi_lag"]).packed()
    assert G.topology(*pi, False, True).spec + ";lag" == G.topology(*pi_lag, False, True).spec
    long = Chain(
        tuple(Node(0.1, d=0.01) for _ in range(G.MAX_SPECIALISED_NODES + 1)),
        tuple(Spring(1.0) for _ in range(G.MAX_SPECIALISED_NODES)),
        Drive("torque", torque=1.0),
    ).packed()
    assert G.topology(*long, False, True) is G.GENERIC_TOPOLOGY
    assert G.topology(*rig, False, False) is G.GENERIC_TOPOLOGY
    assert G.SOURCE_HASH in str(typeof(G.topology(*rig, False, True)))


def test_a_topology_gets_its_own_kernels_after_enough_steps_or_once_compiled(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(G, "SPECIALISE_AFTER_STEPS", 5000)
    monkeypatch.setattr(G, "_steps", {})
    monkeypatch.setattr(G, "_marked", set())
    fpar, ipar = two_free_nodes().packed()
    generic = G.GENERIC_TOPOLOGY
    assert G.topology(fpar, ipar, False) is generic
    G.count_steps(fpar, ipar, False, 4999, generic)
    assert G.topology(fpar, ipar, False) is generic
    G.count_steps(fpar, ipar, True, 10**6, generic)  # the switch model's steps are its own
    assert G.topology(fpar, ipar, False) is generic
    G.count_steps(fpar, ipar, False, 1, generic)
    own = G.topology(fpar, ipar, False)
    assert own is not generic and own is G.topology(fpar, ipar, False, True)
    # A later process (no steps yet) uses them at once when this machine compiled them, and only then.
    G.count_steps(fpar, ipar, False, 10, own)
    monkeypatch.setattr(G, "_steps", {})
    monkeypatch.setattr(G, "_specialised", {})
    assert G.topology(fpar, ipar, False).spec == own.spec
    assert G.topology(fpar, ipar, True) is generic


def test_only_one_process_at_a_time_compiles_a_topology_s_kernels(monkeypatch, tmp_path):
    # Pool workers cross the threshold together; the first claims the compile, the others go on with the
    # generic kernels until its record appears. A claim whose process has died is taken over.
    import subprocess
    import sys

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(G, "SPECIALISE_AFTER_STEPS", 10)
    monkeypatch.setattr(G, "_steps", {})
    monkeypatch.setattr(G, "_specialised", {})
    monkeypatch.setattr(G, "_marked", set())
    fpar, ipar = two_free_nodes().packed()
    G.count_steps(fpar, ipar, False, 10, G.GENERIC_TOPOLOGY)
    spec = G.topology(fpar, ipar, False, True).spec
    monkeypatch.setattr(G, "_specialised", {})
    lock = G._marker(spec).with_suffix(".compiling")
    lock.parent.mkdir(parents=True)
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        lock.write_text(str(other.pid))
        assert G.topology(fpar, ipar, False) is G.GENERIC_TOPOLOGY  # a live process is compiling them
    finally:
        other.kill()
        other.wait()
    own = G.topology(fpar, ipar, False)  # its process died: this one claims them
    assert own.spec == spec and lock.read_text() == str(os.getpid())
    G.count_steps(fpar, ipar, False, 1, own)  # ran on them: the record is written, the claim released
    assert G._marker(spec).exists() and not lock.exists()


@pytest.mark.parametrize("method", ["event", "switch"])
def test_the_rig_s_own_kernels_integrate_as_the_generic_ones_bit_for_bit(monkeypatch, tmp_path, method):
    """The same run of the paper's rig with NES set 1 through the generic kernels and through those of its
    topology: the same steps, samples, events and monitor records."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))  # no record of compiled kernels: the threshold decides
    monkeypatch.setattr(G, "_steps", {})
    monkeypatch.setattr(G, "_specialised", {})
    monkeypatch.setattr(G, "_marked", set())  # an earlier test may have recorded these kernels elsewhere
    model = preset(nes="set1")
    settings = SolverSettings(method=method)
    runs, compiled = {}, {}
    for name, threshold in (("generic", 10**18), ("own", 0)):
        monkeypatch.setattr(G, "SPECIALISE_AFTER_STEPS", threshold)
        runs[name] = simulate(model, 0.6, 150.0, dt=0.05, settings=settings)
        compiled[name] = len(list(tmp_path.rglob("kernels/*")))  # the record of a topology's own kernels used
    assert compiled == {"generic": 0, "own": 1}
    generic, own = runs["generic"], runs["own"]
    assert generic.stats["events"] > 20  # stick-slip: the event machinery is exercised
    for field in ("steps", "rejected", "rhs_evals", "events"):
        assert own.stats[field] == generic.stats[field]
    assert np.array_equal(own.y, generic.y) and np.array_equal(own.modes, generic.modes)
    assert np.array_equal(own.events.t, generic.events.t)
    assert np.array_equal(own.monitors.section_t, generic.monitors.section_t)

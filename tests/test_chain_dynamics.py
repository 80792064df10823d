"""Integration of general torsional chains: a three-node chain against an independent scipy
``solve_ivp`` event-restart integrator written here from the parts (sharing no code with drillnes' field or
kernel), shooting against simulation, the energy balance with two absorbers, and the PI drive's equilibrium and
Hopf point against simulation."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import paper_laws
from drillnes import preset, simulate
from drillnes.energy import energy_budget
from drillnes.equilibria import equilibrium, hopf_points
from drillnes.periodic import find_periodic_orbit
from drillnes.physics import Absorber, Chain, Contact, Drive, Node, Spring
from drillnes.physics.names import Names
from drillnes.steady import classify

D = paper_laws.rig_parameters(preset())
MARGIN = 1e-10  # the same relative margin on the static limit as drillnes (see test_independent.py)


def three_node_chain(u: float = 2.0) -> Chain:
    """The rig's upper disc and bit with a light middle node (mud damping, an NES) between two springs whose
    series stiffness is k_theta; the second spring has a damper."""
    top = Node(D.J_u, Contact("coulomb", T_s=D.T_su, T_c=D.T_su, b=D.b_u))
    middle = Node(0.05, d=0.002)
    bit = Node(D.J_l, Contact("stribeck", T_s=D.T_sl, T_c=D.T_cbl, b=D.b_l, omega_s=D.omega_sl, delta=D.delta_sl))
    return Chain(
        (top, middle, bit),
        (Spring(2 * D.k_theta), Spring(2 * D.k_theta, c=0.001)),
        Drive("voltage", k_m=D.k_m, u=u),
        (Absorber(node=1, J=0.01, k_nl=0.002515, c=0.0105),),
    )


class ChainReference:
    """Event-restart integration of a chain with a voltage drive: DOP853 on each smooth mode, every stick and
    slip a terminal event; the bit's speed maxima as non-terminal events. States as drillnes' layout."""

    def __init__(self, chain: Chain):
        self.c = chain
        self.n = chain.n_nodes
        self.contacts = [i for i, nd in enumerate(chain.nodes) if nd.contact is not None]
        self.drive = chain.drive.k_m * chain.drive.u

    def w(self, y, i):
        return y[self.n - 1 + i]

    def applied(self, y, i):
        """Torque on node i from drive, springs (with dampers), damping to ground and absorbers."""
        c, n = self.c, self.n
        t = -c.nodes[i].d * self.w(y, i)
        if i == 0:
            t += self.drive
        if i > 0:
            s = c.springs[i - 1]
            t -= s.k * y[i - 1] + s.c * (self.w(y, i) - self.w(y, i - 1))
        if i < n - 1:
            s = c.springs[i]
            t += s.k * y[i] + s.c * (self.w(y, i + 1) - self.w(y, i))
        for j, ab in enumerate(c.absorbers):
            if ab.node == i:
                a, wa = y[2 * n - 1 + 2 * j], y[2 * n + 2 * j]
                t += ab.k_lin * a + ab.k_nl * a**3 + ab.c * (wa - self.w(y, i))
        return t

    def slip(self, i, s, w):
        ct = self.c.nodes[i].contact
        level = ct.T_c
        if ct.law == "stribeck":
            level += (ct.T_s - ct.T_c) * math.exp(-(abs(w / ct.omega_s) ** ct.delta))
        return s * level + ct.b * w

    def field(self, modes):
        c, n = self.c, self.n

        def f(t, y):
            out = np.empty_like(y)
            for i in range(1, n):
                out[i - 1] = self.w(y, i) - self.w(y, i - 1)
            for i, nd in enumerate(c.nodes):
                m = modes.get(i)
                if m == 0:
                    out[n - 1 + i] = 0.0
                else:
                    fr = 0.0 if m is None else self.slip(i, m, self.w(y, i))
                    out[n - 1 + i] = (self.applied(y, i) - fr) / nd.J
            for j, ab in enumerate(c.absorbers):
                a, wa = y[2 * n - 1 + 2 * j], y[2 * n + 2 * j]
                rel = wa - self.w(y, ab.node)
                out[2 * n - 1 + 2 * j] = rel
                out[2 * n + 2 * j] = -(ab.k_lin * a + ab.k_nl * a**3 + ab.c * rel) / ab.J
            return out

        return f

    def mode_at_zero(self, y, i):
        t = self.applied(y, i)
        return 0 if abs(t) <= self.c.nodes[i].contact.T_s * (1 + MARGIN) else (1 if t > 0 else -1)

    def run(self, t_end, rtol=1e-12, atol=1e-14):
        y = np.zeros(self.c.n_states)
        modes = {i: self.mode_at_zero(y, i) for i in self.contacts}
        t, bit = 0.0, self.n - 1
        stick_onsets, maxima = [], []
        while t < t_end:
            evs, owner = [], []
            for i in self.contacts:
                if modes[i] == 0:
                    g = (lambda i: lambda t, y: self.c.nodes[i].contact.T_s * (1 + MARGIN) - abs(self.applied(y, i)))(i)
                else:
                    g = (lambda i, m: lambda t, y: m * self.w(y, i))(i, modes[i])
                g.terminal, g.direction = True, -1
                evs.append(g)
                owner.append(i)
            fld = self.field(modes)

            def peak(t, y, fld=fld):
                return fld(t, y)[self.n - 1 + bit]

            peak.terminal, peak.direction = False, -1
            sol = solve_ivp(
                fld,
                (t, t_end),
                y,
                method="DOP853",
                rtol=rtol,
                atol=atol,
                events=evs + [peak],
                first_step=1e-9,
                max_step=0.5,
            )
            assert sol.status >= 0
            maxima += [
                (tt, yy[self.n - 1 + bit]) for tt, yy in zip(sol.t_events[-1], sol.y_events[-1]) if modes.get(bit) != 0
            ]
            t, y = sol.t[-1], sol.y[:, -1].copy()
            if sol.status == 0:
                break
            for k, i in enumerate(owner):
                if not (sol.t_events[k].size and sol.t_events[k][-1] == t):
                    continue
                if modes[i] == 0:
                    modes[i] = 1 if self.applied(y, i) > 0 else -1
                else:
                    y[self.n - 1 + i] = 0.0
                    modes[i] = self.mode_at_zero(y, i)
                    if i == bit and modes[i] == 0:
                        stick_onsets.append(t)
        return np.array(stick_onsets), np.array(maxima)


@pytest.fixture(scope="module")
def three_node_run():
    chain = three_node_chain()
    tr = simulate(chain, None, 400.0, rtol=1e-12, atol=1e-14)
    return chain, tr


def test_three_node_chain_agrees_with_an_independent_integrator(three_node_run):
    chain, tr = three_node_run
    s = classify(tr)
    assert s.kind == "periodic" and 0.05 < s.stick_fraction < 0.9
    onsets, maxima = ChainReference(chain).run(400.0)
    ref_period = onsets[-1] - onsets[-2]
    assert s.period == pytest.approx(ref_period, rel=1e-6)
    tail = maxima[maxima[:, 0] > 400.0 - 2 * ref_period, 1]
    assert s.bit_max == pytest.approx(tail.max(), rel=1e-6)
    # The same stick onsets of the bit (contact 1: the middle node has none).
    ev = tr.events
    mine = ev.t[(ev.contact == 1) & (ev.new_mode == 0)]
    np.testing.assert_allclose(mine[-5:], onsets[-5:], rtol=1e-8)


def test_shooting_on_the_three_node_chain_agrees_with_simulation(three_node_run):
    chain, tr = three_node_run
    orbit = find_periodic_orbit(chain, None)
    s = classify(tr)
    assert orbit.period == pytest.approx(s.period, rel=1e-8)
    assert orbit.bit_max == pytest.approx(s.bit_max, rel=1e-7)
    assert abs(orbit.trivial_multiplier - 1) < 1e-6
    # Sticking zeroes the bit's speed row: a multiplier exactly 0 (to rounding); the cycle attracts.
    assert np.min(np.abs(orbit.nontrivial_multipliers)) < 1e-8 and orbit.stable


@pytest.mark.parametrize("u", [0.8, 2.0])
def test_two_absorbers_energy_balance_closes(u):
    """An NES on the bit and an NLTVA on the top of the paper's rig, in stick-slip and in slip."""
    rig = preset(nes="set1")
    two = replace(rig, absorbers=rig.absorbers + (Absorber(node=0, J=0.05, k_lin=0.02, k_nl=0.01, c=0.02),))
    tr = simulate(two, u, 200.0, rtol=1e-12, atol=1e-14)
    b = energy_budget(tr)
    assert b.relative_residual < 1e-10
    assert b.damper[-1] > 0 and np.all(np.diff(b.contact_friction, axis=1) >= -1e-12)


def pi_rig(omega_ref: float) -> Chain:
    return replace(preset(), drive=Drive("pi", omega_ref=omega_ref, k_p=2.0, k_i=1.0), names=Names())


def test_pi_drive_settles_on_its_set_point():
    chain = pi_rig(5.0)
    eq = equilibrium(chain, 5.0)
    assert eq.omega == 5.0 and eq.stable
    # From a kick off the computed equilibrium (from rest the rig's stick-slip cycle, which coexists, wins).
    x0 = eq.state.copy()
    x0[chain.omega_index(1)] += 0.5
    tr = simulate(chain, None, 300.0, x0=x0)
    assert classify(tr).kind == "equilibrium"
    np.testing.assert_allclose(tr.final_state, eq.state, rtol=1e-6, atol=1e-8)


def test_pi_drive_hopf_point_in_the_set_point_separates_decay_from_growth():
    """Linear stability of the all-slip equilibrium against the simulated response to a small kick on either
    side of the Hopf point in omega_ref."""
    hopf = [h for h in hopf_points(pi_rig(1.0)) if h["direction"] == "gains stability"]
    assert len(hopf) == 1
    w_h = hopf[0]["drive_value"]
    for factor, grows in ((0.9, True), (1.1, False)):
        chain = pi_rig(factor * w_h)
        eq = equilibrium(chain, factor * w_h)
        assert eq.stable is not grows
        x0 = eq.state.copy()
        x0[chain.omega_index(1)] += 0.01
        tr = simulate(chain, None, 60.0, x0=x0)
        dev = np.abs(tr.y[chain.omega_index(1)] - eq.omega)
        early, late = dev[(tr.t > 5) & (tr.t < 20)].max(), dev[tr.t > 45].max()
        assert bool(late > early) == grows


def test_the_stuck_set_of_a_chain_holds_and_ends_where_a_contact_slips():
    """A three-node chain (contacts on the top and the bit, none on the middle node) at a drive torque below
    the sum of the static limits: the computed rest state stays at rest; at the end of the bit spring's twist
    interval the string rests, and a little beyond it the top breaks loose."""
    from drillnes.physics.balance import stuck_set

    chain = three_node_chain(u=0.1)
    eq = equilibrium(chain, 0.1)
    assert eq.stuck and len(eq.twist_ranges) == 2
    tr = simulate(chain, None, 5.0, x0=eq.state)
    assert len(tr.events) == 0 and not np.any(tr.y[[2, 3, 4]])
    # The smallest bit load the set allows: the bit holds f_2 = A, the top f_0 = tau - A (the middle node
    # carries nothing), so both springs carry -A; below it the top would have to hold more than T_su.
    tau = D.k_m * 0.1
    lo, hi = eq.twist_ranges[1]
    a_min = -hi * chain.springs[1].k
    assert a_min == pytest.approx(max(-D.T_sl, tau - D.T_su))
    for shift, rests in ((1e-6, True), (-1e-4, False)):
        a = a_min + shift
        x0 = np.zeros(chain.n_states)
        x0[0], x0[1] = -a / chain.springs[0].k, -a / chain.springs[1].k
        run = simulate(chain, None, 5.0, x0=x0)
        assert (not np.any(run.y[[2, 3, 4]])) is rests
    assert stuck_set(three_node_chain(u=0.2)) is None  # k_m u > T_su + T_sl: no rest

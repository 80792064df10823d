"""The top drive's controllers as drive laws: the stiff PI speed loop and the impedance loop."""

import numpy as np
import pytest

from drillnes import simulate
from drillnes.physics import field
from drillnes.physics.balance import equilibrium_state
from drillnes.physics.chain import Chain
from drillnes.physics.parts import Contact, Drive, Node, Spring

N, NODE_J, SPRING_K = 200, 1.0, 1.0
TOP_J = 10 * NODE_J  # the top drive, heavier than an element of pipe
Z_STRING = np.sqrt(SPRING_K * NODE_J)  # the lumped string's characteristic impedance (long waves)
TRAVEL = np.sqrt(NODE_J / SPRING_K)  # time a wave takes per element


def uniform_chain(drive: Drive) -> Chain:
    """200 nodes, no friction, no damping, a free bit."""
    return Chain(
        (Node(TOP_J),) + tuple(Node(NODE_J) for _ in range(N - 1)), tuple(Spring(SPRING_K) for _ in range(N - 1)), drive
    )


def downward_pulse(chain: Chain, centre: float = 50.0, width: float = 8.0) -> np.ndarray:
    """A smooth torsional pulse running down the string: omega_i = g(i), alpha_i = -g(i - 1/2) sqrt(J/k), the
    discrete form of theta(x - c t), whose twist is -omega / c."""
    x = np.zeros(chain.n_states)
    x[N - 1 : 2 * N - 1] = np.exp(-(((np.arange(N) - centre) / width) ** 2))
    x[: N - 1] = -np.exp(-(((np.arange(1, N) - 0.5 - centre) / width) ** 2)) * TRAVEL
    return x


def string_energy(chain: Chain, y: np.ndarray) -> np.ndarray:
    """Kinetic energy of nodes 1 .. N-1 and strain energy of every spring [J]: the wave's, not the drive's."""
    kinetic = sum(0.5 * chain.nodes[i].J * y[chain.omega_index(i)] ** 2 for i in range(1, N))
    return kinetic + sum(0.5 * s.k * y[i] ** 2 for i, s in enumerate(chain.springs))


def returned_share(drive: Drive) -> float:
    """The share of the pulse's energy still in the string after it has run to the free bit, back up to the
    top, and 100 elements down again: at 250 element-times it runs up towards the top (reflected at the bit,
    whole), at 450 it has left the top."""
    chain = uniform_chain(drive)
    run = simulate(chain, None, 460 * TRAVEL, downward_pulse(chain), t_eval=np.array([0.0, 250, 450]) * TRAVEL)
    energy = string_energy(chain, run.y)
    assert energy[1] == pytest.approx(energy[0], rel=1e-6)  # the free bit reflects it all
    return float(energy[2] / energy[1])


def test_the_impedance_drive_absorbs_a_wave_that_a_stiff_speed_loop_reflects():
    """Side friction off, 200 nodes, a pulse reflected at the free bit. The impedance
    loop (Z the string's characteristic impedance) lets less than 10 % of it return; a stiff PI loop holds the
    top still and sends back more than 90 %. Both loops have the same gains, fast against the pulse."""
    k_p = 100 * Z_STRING
    gains = dict(omega_ref=0.0, k_p=k_p, k_i=0.05 * k_p**2 / TOP_J)
    stiff = returned_share(Drive("pi", **gains))
    soft = returned_share(Drive("impedance", impedance=Z_STRING, tau_hp=1e4 * TRAVEL, **gains))
    assert stiff > 0.9 and soft < 0.1
    # A mismatched impedance reflects a part: (Z - Z_s) / (Z + Z_s) of the speed, its square of the energy.
    half = returned_share(Drive("impedance", impedance=Z_STRING / 3, tau_hp=1e4 * TRAVEL, **gains))
    assert half == pytest.approx(((1 / 3 - 1) / (1 / 3 + 1)) ** 2, abs=0.03)


@pytest.mark.parametrize("tau_ref", [0.0, 1.5])
def test_the_impedance_drive_rests_in_steady_rotation_at_its_set_point(tau_ref):
    """With the torque's mean fed forward (tau_hp), the all-slip equilibrium turns at omega_ref: the field
    vanishes at the state balance.equilibrium_state builds, with the torque mean at the string's torque."""
    nodes = (
        Node(2.0, Contact("coulomb", T_s=0.5, T_c=0.4, b=0.1)),
        Node(0.5, d=0.05),
        Node(0.3, Contact("stribeck", T_s=0.3, T_c=0.1, omega_s=1.0, delta=2.0, b=0.02)),
    )
    drive = Drive("impedance", omega_ref=3.0, k_p=5.0, k_i=2.0, tau_ref=tau_ref, impedance=0.4, tau_hp=2.0)
    chain = Chain(nodes, (Spring(0.3, c=0.01), Spring(0.2)), drive)
    x = equilibrium_state(chain, 3.0)
    fpar, ipar = chain.packed()
    out = np.empty(chain.n_states)
    field.chain_rhs(x, np.ones(2, dtype=np.int64), fpar, ipar, out)
    np.testing.assert_allclose(out, 0.0, atol=1e-12)
    assert x[chain.omega_index(0)] == 3.0 and x[-1] == pytest.approx(-0.3 * x[0], rel=1e-14)


def test_the_energy_balance_of_an_impedance_driven_start_up_closes():
    """Drive work = kinetic + strain energy + everything dissipated, for the rig with NES set 1 started from
    rest under the impedance loop (through stick-slip: the lower disc sticks and slips on the way up)."""
    from drillnes import compare
    from drillnes.energy import energy_budget

    chain = compare.rig_chain()
    chain = Chain(
        chain.nodes, chain.springs, compare.rig_drives()["impedance"], (compare.paper_absorbers()["NES set 1"],)
    )
    run = simulate(chain, 1.5, 150.0, rtol=1e-12, atol=1e-14)
    budget = energy_budget(run)
    assert len(run.events) > 4 and budget.relative_residual < 1e-9

"""Passivity of the rendered port (frequency domain) and the SEA coupled to a passive arm."""

import numpy as np
import pytest

from hinfblocks.blocks.human import HumanArm, HumanArmParameters
from hinfblocks.diagrams.coupled_sea import simulate_coupled
from hinfblocks.diagrams.sea_loop import INTEGRATION_ACCURACY
from hinfblocks.synthesis.lmi.passivity import check_passivity, velocity_impedance_remainder
from hinfblocks.synthesis.models.sea.model import (
    SPRING_STIFFNESS,
    closed_loop_responses,
    interaction_impedance,
)

KD = 0.6 * SPRING_STIFFNESS
STABLE_GAIN = [7.293, -370.63]
BAND = (0.0, 10 * np.pi)  # the 5 Hz interaction band, rad/s
LIGHT_HAND = HumanArmParameters(inertia=5e-6, damping=1e-5, stiffness=0.0)


@pytest.mark.parametrize("gain", [STABLE_GAIN, [30.0, 5.0], [0.0, 0.0]])
def test_impedance_is_minus_the_torque_response(gain):
    omega = np.geomspace(0.05, 500, 40)
    Z = interaction_impedance(gain, KD).frequency_response(omega)[:, 0, 0]
    expected = -closed_loop_responses(gain, KD, 1j * omega)["tau_h"]
    np.testing.assert_allclose(Z, expected, rtol=1e-10)


def test_remainder_carries_the_real_part_of_z_over_s():
    Z = interaction_impedance(STABLE_GAIN, KD)
    dc, remainder = velocity_impedance_remainder(Z)
    omega = np.geomspace(0.05, 500, 40)
    z_hat = Z.frequency_response(omega)[:, 0, 0] / (1j * omega)
    np.testing.assert_allclose(remainder.frequency_response(omega)[:, 0, 0].real, z_hat.real,
                               rtol=1e-9, atol=1e-15)
    assert dc == pytest.approx(Z.evaluate(0.0)[0, 0].real)


def test_open_loop_spring_is_passive_and_a_design_can_be_passive_only_in_band():
    spring = check_passivity(interaction_impedance([0.0, 0.0], KD))  # Z = K_s: a pure spring
    assert spring.passive and spring.dc_stiffness == pytest.approx(SPRING_STIFFNESS)
    in_band = check_passivity(interaction_impedance(STABLE_GAIN, KD), BAND)
    everywhere = check_passivity(interaction_impedance(STABLE_GAIN, KD))
    assert in_band.passive and in_band.min_real > 0
    assert not everywhere.passive and 50 < everywhere.frequency < 200


def test_an_unstable_loop_is_not_passive():
    assert not check_passivity(interaction_impedance([7.4, -1779.3], KD)).passive


def test_human_arm_dynamics_and_ports():
    params = HumanArmParameters(inertia=1e-3, damping=2e-3, stiffness=0.05)
    arm = HumanArm(params)
    context = arm.CreateDefaultContext()
    arm.set_initial_state(context, 0.3, -0.7)
    arm.interaction_torque_input.FixValue(context, [0.01])
    xdot = arm.EvalTimeDerivatives(context).CopyToVector()
    assert xdot[0] == pytest.approx(-0.7)
    assert xdot[1] == pytest.approx((0.01 - 2e-3 * -0.7 - 0.05 * 0.3) / 1e-3)
    assert arm.handle_angle_output.Eval(context)[0] == pytest.approx(0.3)
    assert arm.handle_velocity_output.Eval(context)[0] == pytest.approx(-0.7)
    assert arm.ToAutoDiffXd() is not None


@pytest.mark.parametrize("field, value", [("inertia", 0.0), ("damping", -1.0),
                                          ("stiffness", np.nan)])
def test_bad_human_parameters(field, value):
    with pytest.raises(ValueError, match=f"human arm {field} must be finite"):
        HumanArmParameters(**{field: value})


@pytest.mark.parametrize("gain", [STABLE_GAIN, [0.0, 0.0]])
def test_energy_is_metered_exactly(gain):
    result = simulate_coupled(gain, 0.6, duration=2.0)
    balance = result.arm_energy + result.dissipated + result.absorbed - result.initial_energy
    # Each energy is integrated to the simulator's relative accuracy (1e-6); allow 10x.
    assert np.max(np.abs(balance)) < 10 * INTEGRATION_ACCURACY * result.initial_energy


def test_a_band_passive_design_with_a_typical_hand_never_delivers_energy():
    result = simulate_coupled(STABLE_GAIN, 0.6, duration=3.0)
    assert result.energy_never_grows


def test_a_light_hand_excites_the_non_passive_band_and_is_flagged():
    # Re Ẑ < 0 near 94 rad/s; a 5e-6 kg·m² hand on the 0.03 N·m/rad rendering rings there.
    result = simulate_coupled(STABLE_GAIN, 0.6, human=LIGHT_HAND, duration=3.0)
    assert not result.energy_never_grows
    passive_spring = simulate_coupled([0.0, 0.0], 0.6, human=LIGHT_HAND, duration=3.0)
    assert passive_spring.energy_never_grows

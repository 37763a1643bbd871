"""Hand-written eq. (1) against a Drake MultibodyPlant serial chain mapped to absolute angles."""

import numpy as np
import pytest

from hinfblocks.blocks.arm import TwoLinkDirectDriveArm
from hinfblocks.blocks.arm_multibody import (
    ArmGeometry,
    absolute_mass_matrix,
    arm_multibody_plant,
    joint_state_from_absolute,
    joint_torques_from_absolute,
    multibody_state_derivative,
)
from hinfblocks.synthesis.models.arm.model import ArmParameters, arm_dynamics

#: Both sides solve a 2x2 system; for the paper's arm the mass matrix's condition
#: number is at most 4.7 in absolute angles and 16.5 in the plant's relative
#: coordinates, so relative errors are ~cond · eps ~ 1e-14. 1e-11 leaves room
#: without hiding a wrong term (a missing Coriolis term or a wrong torque map
#: changes the result at O(1)).
AGREEMENT_RTOL = 1e-11

CASES = [
    (ArmParameters(), ArmGeometry()),
    (ArmParameters(a=2.0, b=-0.5, c=1.0), ArmGeometry(l1=0.3, m1=2.0, lc1=0.1, m2=4.0)),
]


@pytest.mark.parametrize(("params", "geometry"), CASES)
def test_mass_matrix_in_absolute_angles_is_the_papers(params, geometry):
    plant = arm_multibody_plant(params, geometry)
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(5)
    for _ in range(20):
        theta = rng.uniform(-np.pi, np.pi, 2)
        plant.SetPositions(context, joint_state_from_absolute(np.r_[theta, 0, 0])[:2])
        M = absolute_mass_matrix(plant.CalcMassMatrix(context))
        r = np.cos(theta[1] - theta[0])
        np.testing.assert_allclose(M, [[params.a, params.b * r], [params.b * r, params.c]],
                                   rtol=0, atol=AGREEMENT_RTOL * params.a)


@pytest.mark.parametrize(("params", "geometry"), CASES)
def test_forward_dynamics_agree_at_seeded_random_states_and_torques(params, geometry):
    plant = arm_multibody_plant(params, geometry)
    arm = TwoLinkDirectDriveArm(params.a, params.b, params.c)
    arm_context = arm.CreateDefaultContext()
    rng = np.random.default_rng(6)
    for _ in range(100):
        x = np.concatenate([rng.uniform(-np.pi, np.pi, 2), rng.uniform(-5, 5, 2)])
        u = rng.uniform(-20, 20, 2)
        reference = multibody_state_derivative(plant, x, u)
        scale = np.abs(reference).max()
        np.testing.assert_allclose(arm_dynamics(x, u, params), reference, rtol=0,
                                   atol=AGREEMENT_RTOL * scale)
        arm_context.SetContinuousState(x)
        arm.joint_torques_input.FixValue(arm_context, u)
        np.testing.assert_allclose(arm.EvalTimeDerivatives(arm_context).CopyToVector(), reference,
                                   rtol=0, atol=AGREEMENT_RTOL * scale)


def test_torque_and_state_maps():
    np.testing.assert_allclose(joint_torques_from_absolute([2.0, 3.0]), [5.0, 3.0])
    np.testing.assert_allclose(joint_state_from_absolute([0.5, 1.5, -1.0, 2.0]),
                               [0.5, 1.0, -1.0, 3.0])


def test_plant_has_named_joints_actuators_and_no_gravity():
    plant = arm_multibody_plant()
    assert plant.num_positions() == 2 and plant.num_actuators() == 2
    assert plant.HasJointNamed("shoulder") and plant.HasJointNamed("elbow")
    np.testing.assert_array_equal(plant.gravity_field().gravity_vector(), [0, 0, 0])


@pytest.mark.parametrize(
    ("geometry", "match"),
    [(dict(m2=1.0), "central inertia I2 would be"),
     (dict(l1=1.0), "central inertia I1 would be"),
     (dict(l1=0.0), "geometry needs l1 > 0"),
     (dict(m1=float("nan")), "geometry m1 must be finite")],
)
def test_unrealizable_geometry_is_rejected(geometry, match):
    with pytest.raises(ValueError, match=match):
        arm_multibody_plant(ArmParameters(), ArmGeometry(**geometry))

"""Issue #14: the vertical two-link arm with gravity, from its URDF, through the LPV/LFT chain in
joint coordinates with gravity compensated: its mass matrix and gravity torque against the
closed forms of the file's own link parameters and against Drake, the compensated model against
the plant's time derivatives, and a certified scheduled design."""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

import hinfblocks.blocks as hb
from hinfblocks.blocks.arm_multibody import ABSOLUTE_TO_JOINT
from hinfblocks.diagrams.urdf_arm import (
    VERTICAL_ARM_URDF,
    actuator_effort_limits,
    arm_urdf_plant,
    gravity_compensation_torque,
    urdf_arm_equations,
    vertical_arm_plant,
)
from hinfblocks.synthesis.lpv.verify import frozen_closed_loop
from hinfblocks.synthesis.models.arm.design import design_arm
from hinfblocks.synthesis.models.arm.model import ArmParameters
from hinfblocks.synthesis.models.arm.plant import arm_generalized_plant, arm_lft, arm_lpv
from hinfblocks.synthesis.systems.plant import lft_upper

#: The URDF's decimals are read as the same doubles by Drake and by this file's parser; Drake's
#: mass matrix and gravity forces, CasADi's evaluation of their expressions and the closed forms
#: below associate sums differently, a few ulps of numbers of order 1-30 (N·m, kg·m²). The 2x2
#: solves add the mass matrix's condition number (at most 43 here, stretched). A wrong parameter,
#: sign or coordinate change misses at O(1) (a 1 g payload change moves M0 by 1.6e-4).
AGREEMENT_RTOL = 1e-12

#: Headroom the URDF's comment claims for its torque limits over holding the arm anywhere and
#: accelerating both joints at 1 rad/s² (1.47 at the shoulder, 1.57 at the elbow).
TORQUE_MARGIN = 1.45

#: The accelerations (rad/s²) the torque limits are sized for, in every direction pair.
ACCELERATIONS = [np.array([a1, a2]) for a1 in (-1.0, 1.0) for a2 in (-1.0, 1.0)]

#: A dense frequency grid under-estimates an H∞ norm, never over-estimates it: the grid's
#: σ_max may reach the design level only by the rounding of the 8x8 solves (~1e-13 relative).
GRID_RTOL = 1e-9

RNG_SEED = 14


def _float(element, attribute: str, index: int | None = None) -> float:
    value = element.get(attribute)
    return float(value) if index is None else float(value.split()[index])


@pytest.fixture(scope="module")
def links() -> dict[str, float]:
    """The link parameters read off the URDF's XML (not through Drake) and the closed forms."""
    root = ElementTree.parse(Path(hb.__file__).parent / VERTICAL_ARM_URDF).getroot()
    link = {e.get("name"): e.find("inertial") for e in root.findall("link")}
    joint = {e.get("name"): e for e in root.findall("joint")}

    def body(name):
        inertial = link[name]
        return (_float(inertial.find("mass"), "value"),
                _float(inertial.find("origin"), "xyz", 0),
                _float(inertial.find("inertia"), "iyy"))   # the joints turn about -y

    m1, lc1, I1 = body("link1")
    m_rod, c_rod, I_rod = body("link2")
    m_p, c_p, I_p = body("payload")
    l1 = _float(joint["elbow"].find("origin"), "xyz", 0)
    c_p += _float(joint["wrist"].find("origin"), "xyz", 0)
    m2 = m_rod + m_p                                        # forearm and payload, one body
    lc2 = (m_rod * c_rod + m_p * c_p) / m2
    I2 = I_rod + m_rod * (c_rod - lc2) ** 2 + I_p + m_p * (c_p - lc2) ** 2
    A, B, C = I1 + m1 * lc1**2 + m2 * l1**2, m2 * l1 * lc2, I2 + m2 * lc2**2
    efforts = [_float(joint[name].find("limit"), "effort") for name in ("shoulder", "elbow")]
    return dict(m1=m1, lc1=lc1, l1=l1, m2=m2, lc2=lc2, A=A, B=B, C=C, efforts=efforts)


@pytest.fixture(scope="module")
def plant() -> MultibodyPlant:
    return vertical_arm_plant()


@pytest.fixture(scope="module")
def joint(plant):
    return urdf_arm_equations(plant, coordinates="joint", gravity="compensated")


def _joint_mass_matrix(links, q2: float) -> np.ndarray:
    A, B, C = links["A"], links["B"], links["C"]
    c = np.cos(q2)
    return np.array([[A + C + 2 * B * c, C + B * c], [C + B * c, C]])


def _holding_torque(links, q, g: float) -> np.ndarray:
    """:math:`g [(m_1 l_{c1} + m_2 l_1)\\cos q_1 + m_2 l_{c2} \\cos(q_1 + q_2);
    m_2 l_{c2}\\cos(q_1 + q_2)]`."""
    forearm = links["m2"] * links["lc2"] * g * np.cos(q[0] + q[1])
    upper = (links["m1"] * links["lc1"] + links["m2"] * links["l1"]) * g * np.cos(q[0])
    return np.array([upper + forearm, forearm])


def _gravity(plant) -> float:
    vector = np.asarray(plant.gravity_field().gravity_vector())
    np.testing.assert_array_equal(vector[:2], 0.0)          # along -z, in the plane of motion
    return float(-vector[2])


def _seeded_states(n: int = 8) -> np.ndarray:
    rng = np.random.default_rng(RNG_SEED)
    return np.hstack([rng.uniform(-np.pi, np.pi, (n, 2)), rng.uniform(-3.0, 3.0, (n, 2))])


# --------------------------------------------------------------------------- mass matrix


def test_the_joint_mass_matrix_is_the_closed_form_of_the_urdfs_links(links, joint):
    A, B, C = links["A"], links["B"], links["C"]
    np.testing.assert_allclose(joint.M0, [[A + C, C], [C, C]], rtol=0, atol=AGREEMENT_RTOL)
    np.testing.assert_allclose(joint.M1, [[2 * B, B], [B, 0.0]], rtol=0, atol=AGREEMENT_RTOL)
    # the numbers the URDF's comment states
    assert (round(A, 6), round(B, 6), round(C, 6)) == (1.083333, 0.35, 0.213833)


def test_the_absolute_mass_matrix_is_the_papers_form(links, plant):
    absolute = urdf_arm_equations(plant, gravity="compensated")
    A, B, C = links["A"], links["B"], links["C"]
    np.testing.assert_allclose(absolute.M0, [[A, 0.0], [0.0, C]], rtol=0, atol=AGREEMENT_RTOL)
    np.testing.assert_allclose(absolute.M1, [[0.0, B], [B, 0.0]], rtol=0, atol=AGREEMENT_RTOL)


def test_the_horizontal_arm_in_joint_coordinates_has_the_papers_a_b_c():
    a, b, c = (ArmParameters().a, ArmParameters().b, ArmParameters().c)
    joint = urdf_arm_equations(coordinates="joint")
    np.testing.assert_allclose(joint.M0, [[a + c, c], [c, c]], rtol=0, atol=AGREEMENT_RTOL * a)
    np.testing.assert_allclose(joint.M1, [[2 * b, b], [b, 0.0]], rtol=0, atol=AGREEMENT_RTOL * a)


# --------------------------------------------------------------------------- gravity


def test_the_compensation_torque_is_drakes_gravity_and_the_closed_form(links, plant):
    g = _gravity(plant)
    context = plant.CreateDefaultContext()
    in_joint = gravity_compensation_torque(plant, coordinates="joint")
    in_absolute = gravity_compensation_torque(plant)
    for q in _seeded_states()[:, :2]:
        plant.SetPositions(context, q)
        drake = -plant.CalcGravityGeneralizedForces(context)
        got = np.array(in_joint(q)).ravel()
        np.testing.assert_allclose(got, drake, rtol=0, atol=AGREEMENT_RTOL * 30)
        np.testing.assert_allclose(got, _holding_torque(links, q, g), rtol=0,
                                   atol=AGREEMENT_RTOL * 30)
        # absolute torques tau = S^T tau_q: each link holds its own weight and what hangs on it
        theta = np.linalg.solve(ABSOLUTE_TO_JOINT, q)
        expected = g * np.array([(links["m1"] * links["lc1"] + links["m2"] * links["l1"])
                                 * np.cos(theta[0]), links["m2"] * links["lc2"]
                                 * np.cos(theta[1])])
        np.testing.assert_allclose(np.array(in_absolute(theta)).ravel(), expected, rtol=0,
                                   atol=AGREEMENT_RTOL * 30)


@pytest.mark.parametrize("coordinates", ["joint", "absolute"])
def test_the_compensated_model_is_the_plant_with_the_feed_forward(links, plant, coordinates):
    """ẋ of the design model = the plant's derivatives with u_a = B^{-1}(S_c^{-T} u + τ_c(q))."""
    equations = urdf_arm_equations(plant, coordinates=coordinates, gravity="compensated")
    S = ABSOLUTE_TO_JOINT if coordinates == "absolute" else np.eye(2)
    T = np.kron(np.eye(2), S)
    model, holding = equations.model.function(), gravity_compensation_torque(
        plant, coordinates="joint")
    B = plant.MakeActuationMatrix()
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(RNG_SEED + 1)
    # feedback joint torques that keep u_a inside the effort limits (Drake clamps u_a to them)
    spare = actuator_effort_limits(plant) - np.abs(_holding_torque(links, [0.0, 0.0], 9.81))
    for x in _seeded_states():
        u = S.T @ rng.uniform(-0.9 * spare, 0.9 * spare)
        x_joint = T @ x
        plant.SetPositionsAndVelocities(context, x_joint)
        torque = np.linalg.solve(S.T, u) + np.array(holding(x_joint[:2])).ravel()
        plant.get_actuation_input_port().FixValue(context, np.linalg.solve(B, torque))
        expected = np.linalg.solve(T, plant.EvalTimeDerivatives(context).CopyToVector())
        got = np.array(model(x, u, 0.0)[0]).ravel()
        np.testing.assert_allclose(got, expected, rtol=0,
                                   atol=AGREEMENT_RTOL * 50 * np.abs(expected).max())


# --------------------------------------------------------------------------- the chain


def test_the_joint_lpv_at_rest_depends_on_q_only_through_r(links, joint):
    """A = [0 I; 0 0], B = [0; M_q(q2)^{-1}] at any rest configuration, whatever q1."""
    jacobians = joint.model.jacobians()
    lpv = arm_lpv(True, equations=joint)
    rng = np.random.default_rng(RNG_SEED + 2)
    for r in (-1.0, -0.3, 0.0, 0.6, 1.0):
        M = _joint_mass_matrix(links, -np.arccos(r))
        expected_B = np.vstack([np.zeros((2, 2)), np.linalg.inv(M)])
        matrices = lpv.matrices(r=r)
        np.testing.assert_allclose(matrices["A"], np.eye(4, k=2), rtol=0, atol=AGREEMENT_RTOL)
        np.testing.assert_allclose(matrices["B"], expected_B, rtol=0, atol=AGREEMENT_RTOL * 50)
        q1 = rng.uniform(-np.pi, np.pi)     # off the family: the same Jacobians
        A, B, _, _ = jacobians([q1, -np.arccos(r), 0, 0], [0, 0], r)
        np.testing.assert_allclose(np.array(A), matrices["A"], rtol=0, atol=AGREEMENT_RTOL)
        np.testing.assert_allclose(np.array(B), expected_B, rtol=0, atol=AGREEMENT_RTOL * 50)


def test_the_exact_lft_and_plant_run_on_the_vertical_arm(links, joint):
    lft = arm_lft(True, equations=joint)              # checked against the Jacobian LPV
    assert lft.blocks == (("r", 2),)
    plant = arm_generalized_plant(exact=True, equations=joint)
    for r in (-1.0, 0.4, 1.0):
        closed = lft_upper(plant, plant.scheduling.delta({"r": r}), "z_r", "w_r")
        expected = np.linalg.inv(_joint_mass_matrix(links, -np.arccos(r)))
        np.testing.assert_allclose(closed.B("u")[2:], expected, rtol=0,
                                   atol=AGREEMENT_RTOL * 50)
        np.testing.assert_allclose(closed.A, np.eye(4, k=2), rtol=0, atol=AGREEMENT_RTOL)


@pytest.mark.slow
def test_the_vertical_arm_gets_a_certified_scheduled_design(joint):
    scheduled = design_arm(exact=True, with_lti=False, equations=joint).scheduled
    assert scheduled.certified and scheduled.certified_radius >= 1.0
    assert scheduled.verified_value <= scheduled.design_level
    # re-checked here in NumPy: frozen closed loops stable, sigma_max on a dense grid <= gamma
    plant = arm_generalized_plant(exact=True, equations=joint)
    frequencies = np.logspace(-3, 4, 400)
    for r in np.linspace(-1.0, 1.0, 5):
        loop = frozen_closed_loop(plant, scheduled.controller, r)
        A, B, C, D = (np.asarray(m) for m in (loop.A, loop.B, loop.C, loop.D))
        assert np.linalg.eigvals(A).real.max() < 0, r
        gains = [np.linalg.norm(C @ np.linalg.solve(1j * w * np.eye(len(A)) - A, B) + D, 2)
                 for w in frequencies]
        assert max(gains) <= scheduled.design_level * (1 + GRID_RTOL), r


# --------------------------------------------------------------------------- torque limits


def test_the_torque_limits_are_the_urdfs_and_hold_the_arm_anywhere(links, plant):
    limits = actuator_effort_limits(plant)
    np.testing.assert_array_equal(limits, links["efforts"])
    assert plant.GetActuatorNames(add_model_instance_prefix=False) == ["shoulder_motor",
                                                                       "elbow_motor"]
    g = _gravity(plant)
    worst = np.zeros(2)
    for q in np.stack(np.meshgrid(*2 * [np.linspace(-np.pi, np.pi, 73)]), -1).reshape(-1, 2):
        holding, M = _holding_torque(links, q, g), _joint_mass_matrix(links, q[1])
        for acceleration in ACCELERATIONS:
            worst = np.maximum(worst, np.abs(holding + M @ acceleration))
    np.testing.assert_allclose(worst, [33.953, 7.6447], rtol=1e-4)   # the comment's numbers
    assert np.all(limits >= TORQUE_MARGIN * worst), (limits, worst)


def test_the_plant_clamps_its_actuation_to_the_effort_limits(plant):
    """What a loop must know: the continuous plant saturates u_a itself (Drake's behaviour)."""
    limits = actuator_effort_limits(plant)
    context = plant.CreateDefaultContext()
    derivatives = []
    for u in (limits, 3 * limits, -limits, -3 * limits):
        plant.get_actuation_input_port().FixValue(context, u)
        derivatives.append(plant.EvalTimeDerivatives(context).CopyToVector())
    np.testing.assert_array_equal(derivatives[0], derivatives[1])
    np.testing.assert_array_equal(derivatives[2], derivatives[3])
    assert not np.allclose(derivatives[0], derivatives[2])


# --------------------------------------------------------------------------- bad input


def test_a_plant_with_gravity_needs_to_be_told_how_it_is_handled(plant):
    with pytest.raises(ValueError, match=r"gravity does work on the MultibodyPlant of "
                                         r"two_link_vertical .* gravity='compensated'"):
        urdf_arm_equations(plant, coordinates="joint")
    with pytest.raises(ValueError, match=r"gravity must be None \(gravity must do no work on "
                                         r"the arm\) or 'compensated'; got 'ignored'"):
        urdf_arm_equations(plant, gravity="ignored")
    with pytest.raises(ValueError, match=r"coordinates must be one of \['absolute', 'joint'\]; "
                                         r"got 'polar'"):
        urdf_arm_equations(plant, coordinates="polar", gravity="compensated")
    with pytest.raises(TypeError, match=r"coordinates must be a str, one of .*; got 2"):
        gravity_compensation_torque(plant, coordinates=2)
    with pytest.raises(TypeError, match="expected a float MultibodyPlant; got str"):
        gravity_compensation_torque("two_link_vertical.urdf")


def test_effort_limits_are_refused_when_absent_or_the_plant_is_wrong():
    with pytest.raises(ValueError, match="actuator 'shoulder_motor' has no finite effort limit"):
        actuator_effort_limits(arm_urdf_plant())          # the paper's URDF states none
    with pytest.raises(TypeError, match="plant must be a float MultibodyPlant; got str"):
        actuator_effort_limits("plant")
    with pytest.raises(ValueError, match="expected a finalized MultibodyPlant"):
        actuator_effort_limits(MultibodyPlant(0.0))

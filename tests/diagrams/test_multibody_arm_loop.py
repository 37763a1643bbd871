"""The arm's loop around a MultibodyPlant: coordinate maps, torque limits, gravity feed-forward,
computed torque against its closed-form error dynamics, scheduling excursions, and the
hand-written loop of ``arm_loop`` as the reference."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RevoluteJoint, SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.trajectories import PiecewisePolynomial

from hinfblocks.blocks.arm_multibody import ABSOLUTE_TO_JOINT as S
from hinfblocks.diagrams.arm_loop import ArmLoop, ArmManoeuvre, simulate_arm
from hinfblocks.diagrams.multibody_arm_loop import (
    ComputedTorque,
    MultibodyArmLoop,
    simulate_multibody_arm,
)
from hinfblocks.diagrams.urdf_arm import (
    actuator_effort_limits,
    arm_urdf_plant,
    gravity_compensation_torque,
    vertical_arm_plant,
)
from hinfblocks.synthesis.lpv.scheduled import ScheduledController
from hinfblocks.synthesis.systems.lti import StateSpace
from hinfblocks.synthesis.systems.scheduling import ParameterChannel

#: Integrator accuracy of the runs compared with closed forms (RK3, relative error control).
#: On states of size ~1 the global error stays near it (computed torque: 4e-10 rad measured,
#: 4.6e-7 at 1e-5, 4.4e-11 at 1e-9), so CLOSED_FORM_ATOL = TIGHT_ACCURACY has a margin of ~25;
#: a wrong model term (no reference acceleration, gravity twice) misses by 1e-2 rad or more.
TIGHT_ACCURACY = 1e-8

#: Agreement asked of a run and the closed form of its error dynamics, rad.
CLOSED_FORM_ATOL = 1e-8

JOINT_FROM = {"absolute": S, "joint": np.eye(2)}


def static_gain(D) -> StateSpace:
    """u = D e, an LTI controller without states."""
    return StateSpace(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), np.asarray(D, float))


def scheduled_pd(lower: float, upper: float, kp=20.0, kd=10.0, tau=0.02,
                 spread=0.2) -> ScheduledController:
    """u = (1 + spread·δ) C(s) e per joint, C(s) = kp + kd s / (τ s + 1), δ the normalized r.

    As an LFT: z_Kr = C(s) y, w_Kr = δ z_Kr, u = C(s) y + spread·w_Kr, with the filter state
    ẋ = −x/τ + y and C(s) y = (kp + kd/τ) y − (kd/τ²) x.
    """
    eye, zero = np.eye(2), np.zeros((2, 2))
    c, d = -kd / tau**2 * eye, (kp + kd / tau) * eye
    return ScheduledController(
        -eye / tau, np.hstack([eye, zero]), np.vstack([c, c]),
        np.block([[d, spread * eye], [d, zero]]), 2, 2,
        ParameterChannel({"r": (lower, upper)}, (2,), "z_Kr", "w_Kr"))


@dataclass(frozen=True)
class CubicManoeuvre:
    """θ_d(t) = a + b t + c t² + d t³ per joint (absolute angles), exact in one cubic piece."""

    coefficients: tuple
    initial_state: tuple
    duration: float = 1.0
    name: str = "cubic"

    def reference(self, t):
        a, b, c, d = (np.asarray(k, float) for k in self.coefficients)
        return a + b * t + c * t**2 + d * t**3, b + 2 * c * t + 3 * d * t**2

    def trajectory(self) -> PiecewisePolynomial:
        t = np.array([0.0, self.duration])
        values = np.column_stack([self.reference(s)[0] for s in t])
        slopes = np.column_stack([self.reference(s)[1] for s in t])
        return PiecewisePolynomial.CubicHermite(t, values, slopes)

    def switch_times(self):
        return np.array([])


def pd_error(t, e0, de0, omega, zeta):
    """Closed form of ë + 2ζω ė + ω² e = 0 (ζ < 1)."""
    wd = omega * np.sqrt(1 - zeta**2)
    return np.exp(-zeta * omega * t) * (e0 * np.cos(wd * t)
                                        + (de0 + zeta * omega * e0) / wd * np.sin(wd * t))


def evaluate(loop: MultibodyArmLoop, x, t=0.3, port="joint_torques"):
    context = loop.CreateDefaultContext()
    context.SetTime(t)
    loop.plant.SetPositionsAndVelocities(loop.plant.GetMyMutableContextFromRoot(context), x)
    return loop.GetOutputPort(port).Eval(context)


@pytest.mark.parametrize("coordinates", ["absolute", "joint"])
def test_ports_map_angles_references_and_torques(coordinates):
    """At a seeded state: θ_c = J⁻¹q, θ_c,d = J⁻¹S θ_d, r = cos q₂, τ = D e and the plant's
    applied actuation is J⁻ᵀ τ (absolute: [τ₁ + τ₂, τ₂])."""
    D = np.array([[3.0, -1.0], [0.5, 2.0]])
    manoeuvre = ArmManoeuvre(duration=2.0)
    loop = MultibodyArmLoop(None, static_gain(D), manoeuvre, coordinates=coordinates)
    J = JOINT_FROM[coordinates]
    x = np.random.default_rng(3).uniform(-2, 2, 4)
    t = 0.3
    theta_d = manoeuvre.trajectory().value(t).ravel()
    angles = evaluate(loop, x, t, "joint_angles")
    reference = evaluate(loop, x, t, "reference_angles")
    np.testing.assert_allclose(angles, np.linalg.solve(J, x[:2]), rtol=1e-15)
    np.testing.assert_allclose(reference, np.linalg.solve(J, S @ theta_d), rtol=1e-15)
    assert evaluate(loop, x, t, "scheduling_parameter")[0] == pytest.approx(np.cos(x[1]), abs=1e-15)
    tau = evaluate(loop, x, t)
    np.testing.assert_allclose(tau, D @ (reference - angles), rtol=1e-14)
    np.testing.assert_allclose(evaluate(loop, x, t, "gravity_torques"), 0.0)
    applied = evaluate(loop, x, t, "actuator_torques")
    expected = [tau[0] + tau[1], tau[1]] if coordinates == "absolute" else tau
    np.testing.assert_allclose(applied, expected, rtol=1e-14)
    assert [loop.get_output_port(i).get_name() for i in range(loop.num_output_ports())] == [
        "reference_angles", "joint_angles", "unsaturated_torques", "joint_torques",
        "gravity_torques", "actuator_torques", "scheduling_parameter"]


def test_one_plant_serves_many_loops_untouched():
    plant = vertical_arm_plant()
    loops = [MultibodyArmLoop(plant, ComputedTorque(5.0)) for _ in range(2)]
    assert plant.GetSystemPathname() == "::_" and loops[0].plant is not plant
    x = np.array([0.3, -0.2, 0.1, 0.4])
    np.testing.assert_array_equal(evaluate(loops[0], x), evaluate(loops[1], x))


def test_initial_state_is_the_manoeuvres_absolute_state_in_both_coordinates():
    manoeuvre = ArmManoeuvre(initial_state=(0.2, 0.9, 0.1, -0.3))
    for coordinates in ("absolute", "joint"):
        loop = MultibodyArmLoop(None, static_gain(np.zeros((2, 2))), manoeuvre,
                                coordinates=coordinates)
        np.testing.assert_allclose(loop.initial_plant_state(), [0.2, 0.7, 0.1, -0.4])


def test_saturation_clips_the_total_command_and_reports_its_time():
    """A filtered PD against 4 and 2 N·m limits (its derivative kick at the step asks 312 N·m):
    τ = clip(τ_cmd) at every sample, the limits bind part of the time, and the reported
    fraction lies between the fractions of log intervals saturated at both ends and at either
    end."""
    limits = np.array([4.0, 2.0])
    filtered_pd = scheduled_pd(-1.0, 1.0).frozen({"r": 0.0})  # LTI: a C++ LinearSystem
    run = simulate_multibody_arm(None, filtered_pd, ArmManoeuvre(duration=3.0),
                                 torque_limits=limits)
    np.testing.assert_array_equal(run.torques, np.clip(run.unsaturated_torques, -limits, limits))
    assert np.all(np.abs(run.torques) <= limits)
    flags = np.any(np.abs(run.unsaturated_torques) > limits, axis=1)
    dt = np.diff(run.time)
    both, either = flags[1:] & flags[:-1], flags[1:] | flags[:-1]
    span = run.time[-1] - run.time[0]
    assert 0 < dt[both].sum() / span <= run.saturated_fraction <= dt[either].sum() / span < 1
    np.testing.assert_allclose(run.actuator_torques[:, 0], run.torques.sum(axis=1), rtol=1e-14)
    assert run.effort_limited_fraction == 0.0 and run.torque_limits == (4.0, 2.0)


def test_the_plants_effort_limits_act_after_the_loops_saturation():
    """The vertical arm's URDF limits (50, 12 N·m) are the plant's own: a command beyond them
    is clamped by Drake, which the run reports as effort-limited time."""
    plant = vertical_arm_plant()
    limits = actuator_effort_limits(plant)
    run = simulate_multibody_arm(plant, static_gain(np.diag([60.0, 20.0])),
                                 ArmManoeuvre(duration=1.0),
                                 coordinates="joint", gravity_compensation=True)
    assert np.abs(run.torques).max(axis=0)[0] > limits[0]
    assert np.all(np.abs(run.actuator_torques) <= limits)
    clamped = np.any(np.abs(run.torques) > limits, axis=1)
    np.testing.assert_allclose(run.actuator_torques[~clamped], run.torques[~clamped], rtol=1e-15)
    assert 0 < run.effort_limited_fraction < 1 and run.saturated_fraction == 0.0


def potential_gradient(plant: MultibodyPlant, joint_from, angles, step=1e-6):
    """∂V/∂θ_c of V(J θ_c) by central differences (V from the plant's potential energy)."""
    context = plant.CreateDefaultContext()

    def V(a):
        plant.SetPositions(context, joint_from @ a)
        return plant.CalcPotentialEnergy(context)

    return np.array([(V(angles + step * e) - V(angles - step * e)) / (2 * step)
                     for e in np.eye(2)])


@pytest.mark.parametrize("coordinates", ["absolute", "joint"])
def test_gravity_feedforward_is_the_potential_gradient(coordinates):
    """The torque that holds the arm still is ∂V/∂θ_c (power balance: Jᵀ of the joint-space
    compensation); checked against central differences of Drake's potential energy and
    against the CasADi ``gravity_compensation_torque`` of ``urdf_arm``."""
    J = JOINT_FROM[coordinates]
    loop = MultibodyArmLoop(vertical_arm_plant(), static_gain(np.zeros((2, 2))),
                            coordinates=coordinates, gravity_compensation=True)
    limited = MultibodyArmLoop(vertical_arm_plant(), static_gain(np.zeros((2, 2))),
                               coordinates=coordinates, gravity_compensation=True,
                               torque_limits=3.0)
    reference = vertical_arm_plant()
    holding = gravity_compensation_torque(reference, coordinates=coordinates)
    for x in np.random.default_rng(7).uniform(-np.pi, np.pi, (5, 4)):
        angles = np.linalg.solve(J, x[:2])
        gravity = evaluate(loop, x, port="gravity_torques")
        # Central differences of V (~30 J) at h = 1e-6: truncation ~1e-11, rounding ~1e-9.
        np.testing.assert_allclose(gravity, potential_gradient(reference, J, angles), atol=1e-7)
        np.testing.assert_allclose(gravity, holding(angles).full().ravel(), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(evaluate(loop, x), gravity, rtol=1e-15)
        # The limit applies to the total command, feed-forward included.
        np.testing.assert_array_equal(evaluate(limited, x), np.clip(gravity, -3.0, 3.0))


def test_vertical_arm_held_at_rest_by_gravity_compensation_alone():
    """A zero controller: with the feed-forward the arm stays put (< 1e-9 rad in 1 s); without
    it, it falls."""
    manoeuvre = ArmManoeuvre(duration=1.0, initial_state=(0.4, 1.3, 0.0, 0.0))
    start = S @ np.array([0.4, 1.3])
    for coordinates in ("absolute", "joint"):
        held = simulate_multibody_arm(vertical_arm_plant(), static_gain(np.zeros((2, 2))),
                                      manoeuvre, coordinates=coordinates,
                                      gravity_compensation=True)
        q = held.angles @ JOINT_FROM[coordinates].T
        assert np.abs(q - start).max() < 1e-9
        assert np.abs(held.torques).max() > 5.0  # the holding torque did the work
    fallen = simulate_multibody_arm(vertical_arm_plant(), static_gain(np.zeros((2, 2))),
                                    manoeuvre, coordinates="joint")
    assert np.abs(fallen.angles[-1] - start).max() > 0.5


def test_computed_torque_error_follows_the_pd_closed_form():
    """On its own model computed torque leaves ë + 2ζω ė + ω² e = 0 per joint (joint
    coordinates, different gains per joint), for a cubic reference the trajectory represents
    exactly and a start off the reference, on the vertical arm with gravity."""
    manoeuvre = CubicManoeuvre(coefficients=((0.3, 0.9), (0.4, -0.2), (-0.3, 0.5), (0.1, -0.2)),
                               initial_state=(0.1, 1.2, 0.5, -0.4))
    law = ComputedTorque(natural_frequency=(6.0, 9.0), damping_ratio=(0.5, 0.8))
    run = simulate_multibody_arm(vertical_arm_plant(), law, manoeuvre, coordinates="joint",
                                 accuracy=TIGHT_ACCURACY)
    reference, rate = manoeuvre.reference(0.0)
    e0 = S @ (reference - np.array(manoeuvre.initial_state[:2]))
    de0 = S @ (rate - np.array(manoeuvre.initial_state[2:]))
    expected = np.column_stack([pd_error(run.time, e0[j], de0[j], law.natural_frequency[j],
                                         law.damping_ratio[j]) for j in range(2)])
    error = run.reference - run.angles
    assert np.abs(e0).min() > 0.19
    np.testing.assert_allclose(error, expected, atol=CLOSED_FORM_ATOL)
    reference_now = np.column_stack([manoeuvre.reference(t)[0] for t in run.time]).T @ S.T
    np.testing.assert_allclose(run.reference, reference_now, atol=1e-14)
    assert run.controller_kind == "computed_torque" and run.scheduling_excursions == ()


def test_computed_torque_in_absolute_angles_with_equal_gains():
    manoeuvre = CubicManoeuvre(coefficients=((0.3, 0.9), (0.4, -0.2), (-0.3, 0.5), (0.1, -0.2)),
                               initial_state=(0.1, 1.2, 0.0, 0.0), duration=0.6)
    run = simulate_multibody_arm(vertical_arm_plant(), ComputedTorque(8.0, 0.6), manoeuvre,
                                 accuracy=TIGHT_ACCURACY)
    e0 = manoeuvre.reference(0.0)[0] - np.array(manoeuvre.initial_state[:2])
    de0 = manoeuvre.reference(0.0)[1]
    expected = np.column_stack([pd_error(run.time, e0[j], de0[j], 8.0, 0.6) for j in range(2)])
    np.testing.assert_allclose(run.reference - run.angles, expected, atol=CLOSED_FORM_ATOL)


def test_scheduling_excursion_is_reported_not_raised():
    """r ∈ [0.95, 1] declared, while the paper's manoeuvre takes r = cos(θ₂ − θ₁) below it
    (the references to 0.88, the arm to 0.946 in 1 s): the run completes (the block clips r)
    and reports the excursion, measured from the logged angles independently."""
    run = simulate_multibody_arm(None, scheduled_pd(0.95, 1.0), ArmManoeuvre(duration=1.0))
    (excursion,) = run.scheduling_excursions
    r = np.cos(run.angles[:, 1] - run.angles[:, 0])
    np.testing.assert_allclose(run.r, r, atol=1e-15)
    assert excursion.name == "r" and (excursion.lower, excursion.upper) == (0.95, 1.0)
    assert excursion.measured_min == pytest.approx(r.min(), abs=1e-15)
    assert excursion.measured_min < 0.95
    assert excursion.excursion == pytest.approx(0.95 - r.min(), abs=1e-15)
    assert excursion.left_range and 0 < excursion.time_outside_fraction < 1
    assert excursion.to_dict()["left_range"] is True
    inside = simulate_multibody_arm(None, scheduled_pd(-1.0, 1.0), ArmManoeuvre(duration=0.5))
    assert not inside.scheduling_excursions[0].left_range
    assert inside.scheduling_excursions[0].excursion == 0.0
    assert run.to_dict()["scheduling_excursions"][0]["excursion"] == excursion.excursion


def test_an_lti_or_lft_run_is_an_arm_run_with_the_extra_fields():
    run = simulate_multibody_arm(None, scheduled_pd(-1.0, 1.0), ArmManoeuvre(duration=0.5),
                                 torque_limits=1e3)
    assert run.controller_kind == "lpv" and run.coordinates == "absolute"
    assert run.joints[0].steps == 0 and run.saturated_fraction == 0.0
    data = run.to_dict()
    assert data["torque_limits_Nm"] == [1e3, 1e3] and data["r_range"][1] <= 1.0


def one_link_plant():
    plant = MultibodyPlant(0.0)
    body = plant.AddRigidBody("link", SpatialInertia.SolidSphereWithMass(1.0, 0.1))
    joint = plant.AddJoint(RevoluteJoint("pin", plant.world_frame(), body.body_frame(),
                                         [0.0, 0.0, 1.0]))
    plant.AddJointActuator("motor", joint)
    plant.Finalize()
    return plant


def test_bad_arguments_are_refused_at_the_call():
    K = static_gain(np.eye(2))
    with pytest.raises(ValueError, match=r"coordinates must be one of \('absolute', 'joint'\)"):
        MultibodyArmLoop(None, K, coordinates="relative")
    with pytest.raises(TypeError, match="controller must be a ScheduledController.*got ndarray"):
        MultibodyArmLoop(None, np.eye(2))
    with pytest.raises(ValueError, match="computed torque already cancels gravity"):
        MultibodyArmLoop(None, ComputedTorque(5.0), gravity_compensation=True)
    with pytest.raises(ValueError, match=r"torque_limits must be > 0 N·m"):
        MultibodyArmLoop(None, K, torque_limits=(1.0, -1.0))
    with pytest.raises(ValueError, match="torque_limits must be a number or one number per"):
        MultibodyArmLoop(None, K, torque_limits=(1.0, 2.0, 3.0))
    with pytest.raises(TypeError, match="plant_or_urdf must be a MultibodyPlant.*got int"):
        MultibodyArmLoop(3, K)
    with pytest.raises(ValueError, match=r"2 positions, 2 velocities, 2 actuators\); got "
                                         r"\(1, 1, 1\)"):
        MultibodyArmLoop(one_link_plant(), K)
    with pytest.raises(ValueError, match="must be finalized"):
        MultibodyArmLoop(MultibodyPlant(0.0), K)
    with pytest.raises(ValueError, match="must be continuous"):
        _discrete_loop(K)
    with pytest.raises(TypeError, match="manoeuvre must be an ArmManoeuvre.*without"):
        MultibodyArmLoop(None, K, "paper")
    with pytest.raises(ValueError, match="the LTI controller must be continuous"):
        MultibodyArmLoop(None, StateSpace([[0.5]], [[1.0, 0.0]], [[1.0], [0.0]],
                                          np.zeros((2, 2)), dt=0.01))
    two = ScheduledController(np.zeros((0, 0)), np.zeros((0, 4)), np.zeros((4, 0)),
                              np.zeros((4, 4)), 2, 2,
                              ParameterChannel({"r": (-1, 1), "s": (0, 1)}, (1, 1)))
    with pytest.raises(ValueError, match=r"one scheduling parameter.*\['r', 's'\]"):
        MultibodyArmLoop(None, two)
    with pytest.raises(ValueError, match="natural_frequency must be finite and > 0"):
        ComputedTorque(0.0)


def _discrete_loop(K):
    plant = MultibodyPlant(0.01)
    plant.Finalize()
    return MultibodyArmLoop(plant, K)


@pytest.fixture(scope="module")
def paper_controller():
    """The paper-weights scheduled controller on the exact LFT (~1 s)."""
    from hinfblocks.synthesis.models.arm.design import design_arm

    return design_arm(exact=True, with_lti=False).scheduled.controller


@pytest.mark.slow
def test_paper_arm_from_its_urdf_matches_the_hand_written_loop(paper_controller):
    """The URDF plant in absolute angles against ``ArmLoop`` (eq. (1) by hand) on the paper's
    manoeuvre, both stepped to the same instants: at accuracy 1e-8 each run's error is near
    1e-9 rad (measured difference 1.9e-9 rad; 2.0e-6 at the default 1e-5, so the integrators,
    not the plants, set it); 1e-7 rad leaves a margin of 50."""
    manoeuvre, accuracy = ArmManoeuvre(), 1e-8
    hand = ArmLoop(paper_controller, manoeuvre)
    urdf = MultibodyArmLoop(arm_urdf_plant(), paper_controller, manoeuvre, torque_limits=50.0)
    simulators = [Simulator(hand), Simulator(urdf)]
    hand.arm.GetMyMutableContextFromRoot(simulators[0].get_mutable_context()) \
        .SetContinuousState(np.asarray(manoeuvre.initial_state))
    urdf.set_initial_state(simulators[1].get_mutable_context())
    for simulator in simulators:
        simulator.get_mutable_integrator().set_target_accuracy(accuracy)
        simulator.Initialize()
    worst = 0.0
    for t in np.linspace(0.25, manoeuvre.duration, 64):
        angles = []
        for loop, simulator in zip((hand, urdf), simulators, strict=True):
            simulator.AdvanceTo(t)
            angles.append(loop.GetOutputPort("joint_angles").Eval(simulator.get_context()))
        worst = max(worst, np.abs(angles[0] - angles[1]).max())
    assert worst < 10 * accuracy
    # The simulate functions at their default accuracy: the same metrics, no torque limit hit.
    reference = simulate_arm(paper_controller, manoeuvre)
    run = simulate_multibody_arm(None, paper_controller, manoeuvre, torque_limits=50.0)
    assert run.saturated_fraction == 0.0 and not run.scheduling_excursions[0].left_range
    for ours, theirs in zip(run.joints, reference.joints, strict=True):
        assert ours.rms_error == pytest.approx(theirs.rms_error, rel=1e-4)
        assert ours.max_abs_torque == pytest.approx(theirs.max_abs_torque, rel=1e-4)


@pytest.mark.slow
def test_vertical_arm_tracks_with_its_scheduled_design_gravity_and_limits():
    """The vertical URDF end to end: the tracking-grade LFT design in joint coordinates on the
    gravity-compensated model, in the loop with the plant's gravity fed forward and the URDF's
    effort limits as torque limits, on the paper's manoeuvre with 2 s minimum-jerk moves.
    Measured: RMS errors 0.012 and 0.0079 rad, peak torques 34.0 and 7.5 N·m (limits 50 and
    12), never saturated; without the feed-forward 0.135 and 0.263 rad."""
    from hinfblocks.diagrams.arm_loop import minimum_jerk_manoeuvre
    from hinfblocks.diagrams.urdf_arm import urdf_arm_equations
    from hinfblocks.synthesis.models.arm.tracking import design_arm_tracking

    equations = urdf_arm_equations(vertical_arm_plant(), coordinates="joint",
                                   gravity="compensated")
    controller = design_arm_tracking(with_lti=False, equations=equations).scheduled_controller
    manoeuvre = minimum_jerk_manoeuvre(ArmManoeuvre())
    limits = actuator_effort_limits(vertical_arm_plant())
    runs = {compensated: simulate_multibody_arm(
        vertical_arm_plant(), controller, manoeuvre, coordinates="joint",
        torque_limits=limits, gravity_compensation=compensated) for compensated in (True, False)}
    held = runs[True]
    assert held.saturated_fraction == 0.0 and held.effort_limited_fraction == 0.0
    assert all(j.rms_error < 0.02 for j in held.joints)
    assert all(j.max_abs_torque < limit for j, limit in zip(held.joints, limits, strict=True))
    assert not held.scheduling_excursions[0].left_range
    for ours, without in zip(held.joints, runs[False].joints, strict=True):
        assert without.rms_error > 5 * ours.rms_error

"""The arm's closed loop with a Drake ``MultibodyPlant`` (parsed from a URDF) as the plant.

::

    θ_d ┌───────┐ e ┌────────────┐ τ_fb ┌───┐ τ_cmd ┌──────┐ τ ┌────────┐ u_a ┌───────┐
    ───>│ error ├──>│ controller ├─────>│ + ├──────>│ sat. ├──>│ B⁻¹J⁻ᵀ ├────>│ plant ├─┐
        └───┬───┘   └─────┬──────┘      └─┬─┘       └──────┘   └────────┘     └───────┘ │
            │ θ_c         │ r = cos q₂    │ Jᵀ g(q) (InverseDynamics)       x = [q; q̇] │
            └─────────────┴───────────────┴──────────────────────────────────────────┘

Coordinates. The plant's generalized coordinates are its joint angles :math:`q` (for the
paper's serial URDF the relative angles :math:`q = S\\theta`,
:data:`~hinfblocks.blocks.arm_multibody.ABSOLUTE_TO_JOINT`). A controller works in one of

- ``"absolute"``: the paper's absolute angles, :math:`\\theta_c = \\theta`, :math:`q = S\\theta_c`;
- ``"joint"``: the plant's joint coordinates, :math:`\\theta_c = q` (a serial arm whose motors sit
  at the joints, e.g. a vertical arm).

With :math:`q = J\\theta_c` (:math:`J = S` or :math:`I`), power balance
:math:`\\tau_q^\\top\\dot q = \\tau_c^\\top\\dot\\theta_c` for every motion gives the torque maps

.. math::

    \\tau_c = J^\\top \\tau_q, \\qquad \\tau_q = J^{-\\top}\\tau_c, \\qquad
    u_a = B^{-1} J^{-\\top} \\tau_c,

with :math:`B` the plant's actuation matrix (:math:`\\tau_q = B u_a`).

The manoeuvre. An :class:`~hinfblocks.diagrams.arm_loop.ArmManoeuvre` is a motion in the
paper's absolute angles (its references :math:`\\theta_d(t)` and its ``initial_state``
:math:`(\\theta, \\dot\\theta)` at t = 0). The loop tracks that same motion in either coordinate
choice: the references reach the controller as :math:`\\theta_{c,d} = J^{-1}S\\,\\theta_d`
(so :math:`S\\theta_d` in ``"joint"`` coordinates) and the plant starts at
:math:`q(0) = S\\theta(0)`, :math:`\\dot q(0) = S\\dot\\theta(0)` in both. The scheduling
parameter is :math:`r = \\cos q_2` (:math:`= \\cos(\\theta_2 - \\theta_1)`), the same number in
both.

Every block on the loop's path is a Drake C++ system (``TrajectorySource``, ``MatrixGain``,
``Multiplexer``, ``Adder``, ``Saturation``, ``Sine`` for the cosine,
``InverseDynamics``, ``InverseDynamicsController``, ``LinearSystem``, the plant) except the LFT
scheduled controller (:class:`~hinfblocks.blocks.lft_controller.LftScheduledController`).
The URDF's effort limits are the plant's own: Drake clamps each actuator's input :math:`u_a` to
its effort limit (``actuator_torques`` logs what is applied), after the torque saturation in the
controller's coordinates that this loop adds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.controllers import InverseDynamics, InverseDynamicsController
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    LinearSystem,
    MatrixGain,
    Multiplexer,
    Saturation,
    Sine,
    TrajectorySource,
)

from ..blocks.arm_multibody import ABSOLUTE_TO_JOINT
from ..blocks.lft_controller import LftScheduledController
from ..synthesis.lpv.scheduled import ScheduledController
from ..synthesis.systems.lti import StateSpace
from .arm_loop import (
    INTEGRATOR_ACCURACY,
    ArmManoeuvre,
    ArmRun,
    arm_joint_metrics,
    run_logged,
)
from .urdf_arm import arm_urdf_plant

__all__ = [
    "CONTROLLER_COORDINATES",
    "ComputedTorque",
    "MultibodyArmLoop",
    "MultibodyArmRun",
    "SchedulingExcursion",
    "simulate_multibody_arm",
]

#: The coordinates a controller can be designed in: the paper's absolute angles θ
#: (q = Sθ) or the plant's joint coordinates q.
CONTROLLER_COORDINATES = ("absolute", "joint")

#: The manoeuvre attributes the loop reads (an :class:`ArmManoeuvre` has them all).
_MANOEUVRE_ATTRIBUTES = ("name", "duration", "initial_state", "trajectory", "switch_times")

_N_JOINTS = 2


@dataclass(frozen=True)
class ComputedTorque:
    """Computed torque with PD on the plant's own model, as a baseline controller.

    .. math::

        \\tau_q = M(q)\\,(\\ddot q_d + K_d \\dot e + K_p e) + C(q, \\dot q)\\dot q - \\tau_g(q),
        \\qquad e = q_d - q,

    Drake's ``InverseDynamicsController`` with the reference acceleration, so on the exact
    model each joint's error obeys :math:`\\ddot e + 2\\zeta\\omega\\dot e + \\omega^2 e = 0`
    (:math:`K_p = \\operatorname{diag}(\\omega_i^2)`, :math:`K_d =
    \\operatorname{diag}(2\\zeta_i\\omega_i)`, in the plant's joint coordinates :math:`q`; with
    equal gains on both joints the same holds in absolute angles).

    Parameters
    ----------
    natural_frequency : float or pair of floats
        :math:`\\omega` in rad/s (> 0), one for both joints or one per joint.
    damping_ratio : float or pair of floats
        :math:`\\zeta` (>= 0), default 1 (critically damped).

    Examples
    --------
    >>> ComputedTorque(10.0, 0.5).gains()
    (array([100., 100.]), array([10., 10.]))
    """

    natural_frequency: float | tuple = 10.0
    damping_ratio: float | tuple = 1.0

    def __post_init__(self):
        omega = _per_joint(self.natural_frequency, "natural_frequency")
        zeta = _per_joint(self.damping_ratio, "damping_ratio")
        if not (np.all(np.isfinite(omega)) and np.all(omega > 0)):
            raise ValueError(f"natural_frequency must be finite and > 0 rad/s; got {omega}")
        if not (np.all(np.isfinite(zeta)) and np.all(zeta >= 0)):
            raise ValueError(f"damping_ratio must be finite and >= 0; got {zeta}")
        object.__setattr__(self, "natural_frequency", tuple(omega.tolist()))
        object.__setattr__(self, "damping_ratio", tuple(zeta.tolist()))

    def gains(self) -> tuple[np.ndarray, np.ndarray]:
        """:math:`(K_p, K_d)` diagonals: :math:`\\omega^2` (1/s²), :math:`2\\zeta\\omega` (1/s)."""
        omega, zeta = np.array(self.natural_frequency), np.array(self.damping_ratio)
        return omega**2, 2 * zeta * omega


def _per_joint(value, name: str) -> np.ndarray:
    try:
        array = np.broadcast_to(np.asarray(value, dtype=float), (_N_JOINTS,)).copy()
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or one number per joint ({_N_JOINTS}); "
                         f"got {value!r}") from None
    return array


@dataclass(frozen=True)
class SchedulingExcursion:
    """How far a measured scheduling parameter went against its declared range over a run.

    Attributes
    ----------
    name : str
        The parameter's name in the controller's ``scheduling``.
    lower, upper : float
        The declared range (the parameter's units; for the arm's r dimensionless).
    measured_min, measured_max : float
        The smallest and largest logged value.
    time_outside_fraction : float
        Fraction of the run's duration spent outside ``[lower, upper]`` (time-weighted).
    """

    name: str
    lower: float
    upper: float
    measured_min: float
    measured_max: float
    time_outside_fraction: float

    @property
    def excursion(self) -> float:
        """:math:`\\max(\\underline p - \\min p,\\; \\max p - \\overline p,\\; 0)`: how far the
        run left the range (0 if it stayed inside)."""
        return max(self.lower - self.measured_min, self.measured_max - self.upper, 0.0)

    @property
    def left_range(self) -> bool:
        """Whether a logged value lay outside the declared range."""
        return self.excursion > 0

    def to_dict(self) -> dict:
        """JSON-ready: the declared and measured ranges, the excursion and the time outside."""
        return {"name": self.name, "declared_range": [self.lower, self.upper],
                "measured_range": [self.measured_min, self.measured_max],
                "excursion": self.excursion, "left_range": self.left_range,
                "time_outside_fraction": self.time_outside_fraction}


def _as_plant(plant_or_urdf) -> MultibodyPlant:
    if plant_or_urdf is None or isinstance(plant_or_urdf, (str, Path)):
        return arm_urdf_plant(plant_or_urdf)
    if not isinstance(plant_or_urdf, MultibodyPlant):
        raise TypeError("plant_or_urdf must be a MultibodyPlant (float), a URDF path or None "
                        f"(the paper's arm); got {type(plant_or_urdf).__name__}")
    plant = plant_or_urdf
    if not plant.is_finalized():
        raise ValueError("the MultibodyPlant must be finalized (call plant.Finalize())")
    if plant.time_step() != 0:
        raise ValueError(f"the MultibodyPlant must be continuous (time_step 0); got time_step "
                         f"{plant.time_step()} s")
    return plant.Clone()


def _actuation_matrix(plant: MultibodyPlant) -> np.ndarray:
    sizes = (plant.num_positions(), plant.num_velocities(), plant.num_actuated_dofs())
    if sizes != (_N_JOINTS,) * 3:
        raise ValueError(f"expected a two-joint, fully actuated arm (2 positions, 2 velocities, "
                         f"2 actuators); got {sizes}")
    B = np.asarray(plant.MakeActuationMatrix(), dtype=float)
    if np.linalg.matrix_rank(B) < _N_JOINTS:
        raise ValueError(f"the plant's actuation matrix must be invertible; got {B.tolist()}")
    return B


def _check_manoeuvre(manoeuvre):
    missing = [name for name in _MANOEUVRE_ATTRIBUTES if not hasattr(manoeuvre, name)]
    if missing:
        raise TypeError(f"manoeuvre must be an ArmManoeuvre (or have {_MANOEUVRE_ATTRIBUTES}); "
                        f"got {type(manoeuvre).__name__} without {missing}")
    state = np.asarray(manoeuvre.initial_state, dtype=float).ravel()
    if state.size != 2 * _N_JOINTS or not np.all(np.isfinite(state)):
        raise ValueError(f"manoeuvre.initial_state must be 4 finite numbers (θ1, θ2, θ1', θ2'); "
                         f"got {manoeuvre.initial_state}")


def _check_controller(controller, gravity_compensation: bool):
    if isinstance(controller, ScheduledController):
        if (controller.n_y, controller.n_u) != (_N_JOINTS, _N_JOINTS):
            raise ValueError(f"the scheduled controller must map 2 angle errors to 2 torques; "
                             f"got n_y={controller.n_y}, n_u={controller.n_u}")
        if controller.scheduling.n_parameters != 1:
            raise ValueError("the loop measures one scheduling parameter, r = cos(q2); the "
                             f"controller declares {list(controller.scheduling.names)}")
    elif isinstance(controller, StateSpace):
        if (controller.n_inputs, controller.n_outputs) != (_N_JOINTS, _N_JOINTS):
            raise ValueError(f"the LTI controller must map 2 angle errors to 2 torques; got "
                             f"{controller.n_inputs} inputs, {controller.n_outputs} outputs")
        if controller.dt is not None:
            raise ValueError(f"the LTI controller must be continuous; got dt = {controller.dt} s")
    elif isinstance(controller, ComputedTorque):
        if gravity_compensation:
            raise ValueError("computed torque already cancels gravity with the plant's model; "
                             "gravity_compensation=True would add it twice")
    else:
        raise TypeError("controller must be a ScheduledController, a StateSpace (LTI) or a "
                        f"ComputedTorque; got {type(controller).__name__}")


def _check_limits(torque_limits) -> np.ndarray | None:
    if torque_limits is None:
        return None
    limits = _per_joint(torque_limits, "torque_limits")
    if not np.all(limits > 0):  # NaN fails too
        raise ValueError(f"torque_limits must be > 0 N·m (inf: no limit on that entry); "
                         f"got {limits}")
    return limits


def _controller_kind(controller) -> str:
    if isinstance(controller, ScheduledController):
        return "lpv"
    return "lti" if isinstance(controller, StateSpace) else "computed_torque"


class MultibodyArmLoop(Diagram):
    """The arm's closed loop around a continuous ``MultibodyPlant`` (see the module docstring).

    .. math::

        e = \\theta_{c,d} - \\theta_c, \\qquad
        \\tau_{\\text{cmd}} = K e + J^\\top g(q), \\qquad
        \\tau = \\operatorname{sat}_{\\bar\\tau}(\\tau_{\\text{cmd}}), \\qquad
        u_a = B^{-1} J^{-\\top}\\tau,

    with :math:`g(q)` the plant's gravity compensation (``InverseDynamics`` in
    gravity-compensation mode: the generalized force that holds the arm still at the measured
    q), :math:`\\operatorname{sat}` clipping entry i to :math:`[-\\bar\\tau_i, \\bar\\tau_i]`. For
    :class:`ComputedTorque`, :math:`\\tau_{\\text{cmd}} = J^\\top\\tau_q` of the computed-torque
    law (module docstring) and the same saturation follows.

    .. pydrake_system::

        name: MultibodyArmLoop
        output_ports:
        - reference_angles
        - joint_angles
        - unsaturated_torques
        - joint_torques
        - gravity_torques
        - actuator_torques
        - scheduling_parameter

    Ports (all out, controller coordinates unless said): ``reference_angles``
    :math:`\\theta_{c,d}` (rad), ``joint_angles`` :math:`\\theta_c` (rad),
    ``unsaturated_torques`` :math:`\\tau_{\\text{cmd}}` and ``joint_torques`` τ (N·m, before and
    after the saturation), ``gravity_torques`` :math:`J^\\top g(q)` (N·m; zero when gravity
    compensation is off), ``actuator_torques`` the actuation the plant applies (N·m, its
    ``net_actuation``, after its own effort limits), ``scheduling_parameter``
    :math:`r = \\cos q_2`.

    Parameters
    ----------
    plant_or_urdf : MultibodyPlant, str, pathlib.Path or None
        A finalized continuous two-joint, two-actuator MultibodyPlant (the loop simulates its
        own copy, ``self.plant``, so one plant serves any number of loops), a URDF path parsed by
        :func:`~hinfblocks.diagrams.urdf_arm.arm_urdf_plant`, or None for the paper's arm.
    controller : ScheduledController, StateSpace or ComputedTorque
        An LFT controller (fed :math:`r`, built with ``out_of_range="saturate"`` so a value
        outside its declared range is clipped and reported by :func:`simulate_multibody_arm`,
        not raised), a continuous LTI controller from e to τ, or computed torque.
    manoeuvre : ArmManoeuvre
        The motion in absolute angles (``trajectory()``, ``initial_state``, ...).
    coordinates : {"absolute", "joint"}
        The controller's coordinates (module docstring).
    torque_limits : float, pair of floats or None
        :math:`\\bar\\tau` per entry of τ, N·m, in the controller's coordinates (None: no
        saturation).
    gravity_compensation : bool
        Add :math:`J^\\top g(q)` to the controller's torque (not with :class:`ComputedTorque`,
        which already cancels gravity).

    Examples
    --------
    >>> loop = MultibodyArmLoop(None, ComputedTorque(8.0), ArmManoeuvre(duration=1.0),
    ...                         torque_limits=200.0)
    >>> loop.coordinates, loop.GetOutputPort("joint_torques").size()
    ('absolute', 2)
    """

    def __init__(self, plant_or_urdf, controller, manoeuvre: ArmManoeuvre | None = None, *,
                 coordinates: str = "absolute", torque_limits=None,
                 gravity_compensation: bool = False):
        super().__init__()
        manoeuvre = ArmManoeuvre() if manoeuvre is None else manoeuvre
        if coordinates not in CONTROLLER_COORDINATES:
            raise ValueError(f"coordinates must be one of {CONTROLLER_COORDINATES}; "
                             f"got {coordinates!r}")
        _check_controller(controller, gravity_compensation)
        _check_manoeuvre(manoeuvre)
        limits = _check_limits(torque_limits)
        plant = _as_plant(plant_or_urdf)
        B = _actuation_matrix(plant)
        self.coordinates = coordinates
        self.controller = controller
        self.manoeuvre = manoeuvre
        self.torque_limits = limits
        self.gravity_compensation = bool(gravity_compensation)
        #: :math:`J` in :math:`q = J\\theta_c` (:math:`S_c` of :mod:`.urdf_arm`).
        self.joint_from_controller = ABSOLUTE_TO_JOINT if coordinates == "absolute" \
            else np.eye(_N_JOINTS)
        #: :math:`B^{-1}J^{-\\top}` in :math:`u_a = B^{-1}J^{-\\top}\\tau`.
        self.actuation_from_torques = np.linalg.solve(
            B, np.linalg.inv(self.joint_from_controller.T))
        builder = DiagramBuilder()
        self.plant = builder.AddNamedSystem("plant", plant)
        self._build(builder)
        builder.BuildInto(self)
        self.set_name("multibody_arm_loop")

    def _build(self, builder: DiagramBuilder):
        J = self.joint_from_controller
        J_inverse = np.linalg.inv(J)
        zeros = np.zeros((_N_JOINTS, _N_JOINTS))
        state = self.plant.get_state_output_port()
        angles = builder.AddNamedSystem("joint_angles", MatrixGain(np.hstack([J_inverse, zeros])))
        builder.Connect(state, angles.get_input_port())
        reference = self._add_references(builder, J_inverse @ ABSOLUTE_TO_JOINT)
        r = self._add_scheduling_parameter(builder)
        if isinstance(self.controller, ComputedTorque):
            command, gravity = self._add_computed_torque(builder), None
        else:
            command, gravity = self._add_feedback_path(builder, reference,
                                                       angles.get_output_port(), r)
        if gravity is None:
            gravity = builder.AddNamedSystem(
                "gravity_torques", ConstantVectorSource(np.zeros(_N_JOINTS))).get_output_port()
        torque = self._add_saturation(builder, command)
        actuation = builder.AddNamedSystem("actuation", MatrixGain(self.actuation_from_torques))
        builder.Connect(torque, actuation.get_input_port())
        builder.Connect(actuation.get_output_port(), self.plant.get_actuation_input_port())
        builder.ExportOutput(reference, "reference_angles")
        builder.ExportOutput(angles.get_output_port(), "joint_angles")
        builder.ExportOutput(command, "unsaturated_torques")
        builder.ExportOutput(torque, "joint_torques")
        builder.ExportOutput(gravity, "gravity_torques")
        builder.ExportOutput(self.plant.get_net_actuation_output_port(), "actuator_torques")
        builder.ExportOutput(r, "scheduling_parameter")

    def _add_references(self, builder: DiagramBuilder, controller_from_absolute: np.ndarray):
        """θ_c,d = J⁻¹S θ_d; for computed torque also the trajectory with two derivatives."""
        order = 2 if isinstance(self.controller, ComputedTorque) else 0
        self._reference_source = builder.AddNamedSystem(
            "references", TrajectorySource(self.manoeuvre.trajectory(), order))
        select = np.zeros((_N_JOINTS, _N_JOINTS * (order + 1)))
        select[:, :_N_JOINTS] = controller_from_absolute
        reference = builder.AddNamedSystem("reference_angles", MatrixGain(select))
        builder.Connect(self._reference_source.get_output_port(), reference.get_input_port())
        return reference.get_output_port()

    def _add_scheduling_parameter(self, builder: DiagramBuilder):
        """r = cos(q₂) of the plant's state: q₂ picked by a ``MatrixGain``, its cosine the
        derivative output ``y1`` = ω a cos(ω u + φ) of a state-less C++ ``Sine`` (a = ω = 1,
        φ = 0)."""
        pick = np.zeros((1, 2 * _N_JOINTS))
        pick[0, 1] = 1.0
        elbow = builder.AddNamedSystem("elbow_angle", MatrixGain(pick))
        cosine = builder.AddNamedSystem("scheduling_parameter",
                                        Sine([1.0], [1.0], [0.0], is_time_based=False))
        builder.Connect(self.plant.get_state_output_port(), elbow.get_input_port())
        builder.Connect(elbow.get_output_port(), cosine.get_input_port())
        return cosine.GetOutputPort("y1")

    def _add_feedback_path(self, builder: DiagramBuilder, reference, angles, r):
        """τ_cmd = K e (+ Jᵀ g(q)), e = θ_c,d − θ_c; returns τ_cmd and the gravity feed-forward
        (None when off)."""
        stack = builder.AddNamedSystem("stack", Multiplexer([_N_JOINTS, _N_JOINTS]))
        error = builder.AddNamedSystem("error", MatrixGain(np.hstack([np.eye(2), -np.eye(2)])))
        builder.Connect(reference, stack.get_input_port(0))
        builder.Connect(angles, stack.get_input_port(1))
        builder.Connect(stack.get_output_port(), error.get_input_port())
        command = self._add_feedback(builder, error.get_output_port(), r)
        if not self.gravity_compensation:
            return command, None
        gravity = self._add_gravity(builder)
        total = builder.AddNamedSystem("command", Adder(2, _N_JOINTS))
        builder.Connect(command, total.get_input_port(0))
        builder.Connect(gravity, total.get_input_port(1))
        return total.get_output_port(), gravity

    def _add_feedback(self, builder: DiagramBuilder, error, r):
        if isinstance(self.controller, ScheduledController):
            law = builder.AddNamedSystem(
                "controller", LftScheduledController(self.controller, out_of_range="saturate"))
            builder.Connect(error, law.GetInputPort("y"))
            builder.Connect(r, law.GetInputPort("scheduling_parameter"))
            return law.GetOutputPort("u")
        K = self.controller
        law = builder.AddNamedSystem("controller", LinearSystem(K.A, K.B, K.C, K.D))
        builder.Connect(error, law.get_input_port())
        return law.get_output_port()

    def _add_gravity(self, builder: DiagramBuilder):
        """Jᵀ g(q) from ``InverseDynamics`` in gravity-compensation mode."""
        compensation = builder.AddNamedSystem("gravity_compensation", InverseDynamics(
            self.plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation))
        builder.Connect(self.plant.get_state_output_port(),
                        compensation.GetInputPort("estimated_state"))
        torques = builder.AddNamedSystem("gravity_torques",
                                         MatrixGain(self.joint_from_controller.T))
        builder.Connect(compensation.GetOutputPort("generalized_force"),
                        torques.get_input_port())
        return torques.get_output_port()

    def _add_computed_torque(self, builder: DiagramBuilder):
        """Jᵀ τ_q of ``InverseDynamicsController`` fed q_d = Sθ_d, q̇_d, q̈_d."""
        kp, kd = self.controller.gains()
        law = builder.AddNamedSystem("controller", InverseDynamicsController(
            self.plant, kp, np.zeros(_N_JOINTS), kd, True))
        S, zeros = ABSOLUTE_TO_JOINT, np.zeros((_N_JOINTS, _N_JOINTS))
        source = self._reference_source.get_output_port()
        desired_state = builder.AddNamedSystem(
            "desired_state", MatrixGain(np.block([[S, zeros, zeros], [zeros, S, zeros]])))
        desired_acceleration = builder.AddNamedSystem(
            "desired_acceleration", MatrixGain(np.hstack([zeros, zeros, S])))
        builder.Connect(source, desired_state.get_input_port())
        builder.Connect(source, desired_acceleration.get_input_port())
        builder.Connect(self.plant.get_state_output_port(), law.GetInputPort("estimated_state"))
        builder.Connect(desired_state.get_output_port(), law.GetInputPort("desired_state"))
        builder.Connect(desired_acceleration.get_output_port(),
                        law.GetInputPort("desired_acceleration"))
        torques = builder.AddNamedSystem("computed_torques",
                                         MatrixGain(self.joint_from_controller.T))
        builder.Connect(law.GetOutputPort("generalized_force"), torques.get_input_port())
        return torques.get_output_port()

    def _add_saturation(self, builder: DiagramBuilder, command):
        if self.torque_limits is None:
            return command
        saturation = builder.AddNamedSystem("torque_saturation",
                                            Saturation(-self.torque_limits, self.torque_limits))
        builder.Connect(command, saturation.get_input_port())
        return saturation.get_output_port()

    def initial_plant_state(self) -> np.ndarray:
        """:math:`[q; \\dot q] = [S\\theta(0); S\\dot\\theta(0)]` from the manoeuvre's
        absolute ``initial_state`` (rad, rad/s)."""
        x = np.asarray(self.manoeuvre.initial_state, dtype=float)
        return np.concatenate([ABSOLUTE_TO_JOINT @ x[:2], ABSOLUTE_TO_JOINT @ x[2:]])

    def set_initial_state(self, root_context) -> None:
        """Put the plant at :meth:`initial_plant_state` in ``root_context`` (this loop's or a
        diagram's that contains it); the controller states keep their zero default."""
        plant_context = self.plant.GetMyMutableContextFromRoot(root_context)
        self.plant.SetPositionsAndVelocities(plant_context, self.initial_plant_state())


@dataclass(frozen=True, kw_only=True)
class MultibodyArmRun(ArmRun):
    """Result of :func:`simulate_multibody_arm`: an :class:`ArmRun` (angles, references and
    torques in the controller's coordinates; ``torques`` are the saturated commands, N·m) with

    Attributes
    ----------
    coordinates : str
        ``"absolute"`` or ``"joint"``.
    unsaturated_torques : ndarray, shape (N, 2)
        :math:`\\tau_{\\text{cmd}}` before the saturation, N·m.
    gravity_torques : ndarray, shape (N, 2)
        The gravity feed-forward :math:`J^\\top g(q)`, N·m (zero when off).
    actuator_torques : ndarray, shape (N, 2)
        The actuation the plant applied, N·m.
    torque_limits : tuple or None
        :math:`\\bar\\tau` per entry, N·m.
    saturated_fraction : float
        Fraction of the duration during which some :math:`|\\tau_{\\text{cmd},i}| > \\bar\\tau_i`
        (time-weighted over the log).
    effort_limited_fraction : float
        Fraction of the duration during which the plant clamped an actuator to its URDF effort
        limit (its applied actuation differs from :math:`u_a`).
    scheduling_excursions : tuple of SchedulingExcursion
        One per declared parameter of a scheduled controller (empty otherwise).
    """

    coordinates: str
    unsaturated_torques: np.ndarray = field(repr=False)
    gravity_torques: np.ndarray = field(repr=False)
    actuator_torques: np.ndarray = field(repr=False)
    torque_limits: tuple | None = None
    saturated_fraction: float = 0.0
    effort_limited_fraction: float = 0.0
    scheduling_excursions: tuple[SchedulingExcursion, ...] = ()

    def to_dict(self) -> dict:
        """:meth:`ArmRun.to_dict` plus the coordinates, limits (N·m, ``None`` for none),
        saturated and effort-limited fractions, peak actuator torques and excursions."""
        data = super().to_dict()
        data.update({
            "coordinates": self.coordinates,
            "torque_limits_Nm": None if self.torque_limits is None else [
                v if math.isfinite(v) else None for v in self.torque_limits],
            "saturated_fraction": self.saturated_fraction,
            "effort_limited_fraction": self.effort_limited_fraction,
            "max_abs_actuator_torque_Nm": np.abs(self.actuator_torques).max(axis=0).tolist(),
            "scheduling_excursions": [e.to_dict() for e in self.scheduling_excursions]})
        return data


#: Relative size of a difference between the commanded and the applied actuation that counts
#: as the plant clamping to an effort limit (both are the same double when it does not).
_EFFORT_LIMIT_RTOL = 1e-12


def _time_fraction(t: np.ndarray, flags: np.ndarray) -> float:
    """Time-weighted fraction of [t₀, t_end] where ``flags`` holds (trapezoidal on the log)."""
    span = t[-1] - t[0]
    return float(np.trapezoid(flags.astype(float), t) / span) if span > 0 else float(flags[0])


def _excursions(controller, t, r) -> tuple[SchedulingExcursion, ...]:
    if not isinstance(controller, ScheduledController):
        return ()
    parameter = controller.scheduling.parameters[0]
    outside = (r < parameter.lower) | (r > parameter.upper)
    return (SchedulingExcursion(parameter.name, parameter.lower, parameter.upper,
                                float(r.min()), float(r.max()), _time_fraction(t, outside)),)


_LOGGED = ("reference_angles", "joint_angles", "unsaturated_torques", "joint_torques",
           "gravity_torques", "actuator_torques", "scheduling_parameter")


def simulate_multibody_arm(plant_or_urdf, controller, manoeuvre: ArmManoeuvre | None = None,
                           *, coordinates: str = "absolute", torque_limits=None,
                           gravity_compensation: bool = False,
                           accuracy: float = INTEGRATOR_ACCURACY) -> MultibodyArmRun:
    """Run :class:`MultibodyArmLoop` with Drake's Simulator (RK3, error-controlled) and measure it.

    The arguments are those of :class:`MultibodyArmLoop`; ``accuracy`` is the integrator's
    target accuracy. Every integration step is logged (no periodic publish, as in
    :func:`~hinfblocks.diagrams.arm_loop.simulate_arm`); the metrics are time-weighted.
    The joint metrics are those of ``simulate_arm``: joint 1 measured at the manoeuvre's
    switches, joint 2 without steps. A scheduled controller's parameter is logged as measured
    (before the block clips it) and compared with its declared range
    (``scheduling_excursions``).

    Examples
    --------
    >>> run = simulate_multibody_arm(None, ComputedTorque(10.0), ArmManoeuvre(duration=0.5))
    >>> run.controller_kind, run.saturated_fraction, bool(run.joints[1].rms_error < 0.01)
    ('computed_torque', 0.0, True)
    """
    manoeuvre = ArmManoeuvre() if manoeuvre is None else manoeuvre
    loop = MultibodyArmLoop(plant_or_urdf, controller, manoeuvre, coordinates=coordinates,
                            torque_limits=torque_limits,
                            gravity_compensation=gravity_compensation)
    t, series, wall = run_logged(loop, _LOGGED, manoeuvre.duration, accuracy,
                                 loop.set_initial_state)
    return _run_from_logs(loop, t, series, wall)


def _run_from_logs(loop: MultibodyArmLoop, t, series: dict, wall: float) -> MultibodyArmRun:
    reference, angles = series["reference_angles"], series["joint_angles"]
    torques, command = series["joint_torques"], series["unsaturated_torques"]
    applied = series["actuator_torques"]
    r = series["scheduling_parameter"].ravel()
    limits = loop.torque_limits
    saturated = np.zeros(t.shape, bool) if limits is None \
        else np.any(np.abs(command) > limits, axis=1)
    actuation = torques @ loop.actuation_from_torques.T
    clamped = np.any(np.abs(actuation - applied) > _EFFORT_LIMIT_RTOL
                     * np.maximum(np.abs(actuation), 1.0), axis=1)
    joints = arm_joint_metrics(t, reference, angles, torques, loop.manoeuvre)
    return MultibodyArmRun(
        manoeuvre=loop.manoeuvre, controller_kind=_controller_kind(loop.controller), time=t,
        reference=reference, angles=angles, torques=torques, r=r, joints=joints,
        wall_time_s=wall, coordinates=loop.coordinates, unsaturated_torques=command,
        gravity_torques=series["gravity_torques"], actuator_torques=applied,
        torque_limits=None if limits is None else tuple(limits.tolist()),
        saturated_fraction=_time_fraction(t, saturated),
        effort_limited_fraction=_time_fraction(t, clamped),
        scheduling_excursions=_excursions(loop.controller, t, r))

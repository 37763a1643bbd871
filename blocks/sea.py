"""Drake blocks of the cable-driven series elastic actuator (Yu & Zou 2019, section 2).

Every block is a small :class:`~pydrake.systems.framework.Diagram` of Drake's
C++ primitives (``LinearSystem``, ``Integrator``, ``Gain``, ``Adder``,
``MatrixGain``, ``Saturation``, ``Multiplexer``) with named, exported ports. The primitives keep the
simulation loop in C++ and all of them convert to ``AutoDiffXd`` and
``Expression``, so ``Linearize`` works on any diagram built from these blocks
(the converted copy is a plain ``Diagram`` with the same port names).

The equations come from :mod:`hinfblocks.synthesis.models.sea.model`; nothing here
restates them.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    Gain,
    Integrator,
    LinearSystem,
    MatrixGain,
    Multiplexer,
    PassThrough,
    Saturation,
)

from ..synthesis.models.sea.model import SeaParameters, check_desired_stiffness
from ..synthesis.systems.lti import StateSpace, zoh_discretization

__all__ = ["CableSEA", "DesiredStiffness", "IdentifiedSEA", "MotorVelocityLoop"]


def _linear_system(system: StateSpace) -> LinearSystem:
    return LinearSystem(system.A, system.B, system.C, system.D)


def _check_speed_limit(speed_limit: float | None) -> float | None:
    if speed_limit is None:
        return None
    limit = float(speed_limit)
    if not np.isfinite(limit) or limit <= 0:
        raise ValueError(f"speed_limit must be a positive rad/s value or None; got {speed_limit}")
    return limit


def _export_speed_limit(builder: DiagramBuilder, speed_limit: float | None, driven) -> None:
    """Export ``commanded_speed`` in and ``applied_speed`` out around the optional limiter.

    The applied speed (after the ±``speed_limit`` saturation, or the command
    itself without one) drives the input port ``driven``.
    """
    if speed_limit is None:
        limiter = builder.AddNamedSystem("speed_command", PassThrough(1))
    else:
        limiter = builder.AddNamedSystem("speed_saturation",
                                         Saturation([-speed_limit], [speed_limit]))
    builder.Connect(limiter.get_output_port(), driven)
    builder.ExportInput(limiter.get_input_port(), "commanded_speed")
    builder.ExportOutput(limiter.get_output_port(), "applied_speed")


class MotorVelocityLoop(Diagram):
    """The motor's closed velocity loop :math:`\\omega_m = V(s)\\,\\omega_d`.

    .. pydrake_system::

        name: MotorVelocityLoop
        input_ports:
        - commanded_speed
        output_ports:
        - motor_speed
        - applied_speed

    Parameters
    ----------
    params : SeaParameters, optional
        Supplies the default :math:`V(s) = s\\,G_1(s)/K_s`, the velocity loop
        for which :class:`CableSEA` reproduces the identified :math:`G_1(s)` of
        eq. (30).
    velocity_loop : StateSpace, optional
        Any other SISO velocity loop :math:`V(s)` (rad/s → rad/s).
    speed_limit : float or None
        If given, the commanded speed is saturated to ±``speed_limit`` rad/s
        before it reaches the loop (the experiment's 44 rad/s).

    Ports: ``commanded_speed`` :math:`\\omega_d` (rad/s) in, ``motor_speed``
    :math:`\\omega_m` (rad/s) and ``applied_speed`` (rad/s: the command after the
    limit, what the loop follows) out.
    """

    def __init__(self, params: SeaParameters | None = None, velocity_loop: StateSpace | None = None,
                 speed_limit: float | None = None):
        super().__init__()
        params = params or SeaParameters()
        loop = velocity_loop if velocity_loop is not None else params.velocity_loop()
        if (loop.n_inputs, loop.n_outputs) != (1, 1):
            raise ValueError(
                f"velocity_loop must be SISO; got {loop.n_outputs} outputs x {loop.n_inputs} inputs"
            )
        self.speed_limit = _check_speed_limit(speed_limit)
        builder = DiagramBuilder()
        dynamics = builder.AddNamedSystem("velocity_loop", _linear_system(loop))
        builder.ExportOutput(dynamics.get_output_port(), "motor_speed")
        _export_speed_limit(builder, self.speed_limit, dynamics.get_input_port())
        builder.BuildInto(self)
        self.set_name("motor_velocity_loop")
        self.commanded_speed_input = self.GetInputPort("commanded_speed")
        self.motor_speed_output = self.GetOutputPort("motor_speed")
        self.applied_speed_output = self.GetOutputPort("applied_speed")


class CableSEA(Diagram):
    """The physical cable chain: motor angle integrated, two springs in series.

    .. math::

        \\dot\\varphi_m = \\omega_m, \\qquad \\tau_h = K_s(\\varphi_m - \\varphi_h)

    (section 2.1; all quantities referred to the motor shaft).

    .. pydrake_system::

        name: CableSEA
        input_ports:
        - motor_speed
        - handle_angle
        output_ports:
        - interaction_torque

    Ports: ``motor_speed`` :math:`\\omega_m` (rad/s) and ``handle_angle``
    :math:`\\varphi_h` (rad) in; ``interaction_torque`` :math:`\\tau_h` (N·m) out.
    State: the motor angle :math:`\\varphi_m` (rad).
    """

    def __init__(self, params: SeaParameters | None = None):
        super().__init__()
        self.params = params or SeaParameters()
        ks = self.params.spring_stiffness
        builder = DiagramBuilder()
        motor_angle = builder.AddNamedSystem("motor_angle", Integrator(1))
        motor_spring = builder.AddNamedSystem("motor_side_spring", Gain(ks, 1))
        handle_spring = builder.AddNamedSystem("handle_side_spring", Gain(-ks, 1))
        torque = builder.AddNamedSystem("interaction_torque", Adder(2, 1))
        builder.Connect(motor_angle.get_output_port(), motor_spring.get_input_port())
        builder.Connect(motor_spring.get_output_port(), torque.get_input_port(0))
        builder.Connect(handle_spring.get_output_port(), torque.get_input_port(1))
        builder.ExportInput(motor_angle.get_input_port(), "motor_speed")
        builder.ExportInput(handle_spring.get_input_port(), "handle_angle")
        builder.ExportOutput(torque.get_output_port(), "interaction_torque")
        builder.BuildInto(self)
        self.set_name("cable_sea")
        self.motor_speed_input = self.GetInputPort("motor_speed")
        self.handle_angle_input = self.GetInputPort("handle_angle")
        self.interaction_torque_output = self.GetOutputPort("interaction_torque")


class IdentifiedSEA(Diagram):
    """The identified actuator of eq. (6): :math:`\\tau_h = -K_s\\varphi_h + G_1(s)\\,\\omega_d`.

    It replaces :class:`MotorVelocityLoop` followed by :class:`CableSEA`: the
    two give the same map from :math:`(\\omega_d, \\varphi_h)` to
    :math:`\\tau_h`, except that the physical chain also carries the motor-angle
    mode at :math:`s = 0`, which no input reaches (see
    :mod:`hinfblocks.synthesis.models.sea.model`).

    .. pydrake_system::

        name: IdentifiedSEA
        input_ports:
        - commanded_speed
        - handle_angle
        output_ports:
        - interaction_torque
        - applied_speed

    Ports: ``commanded_speed`` :math:`\\omega_d` (rad/s) and ``handle_angle``
    :math:`\\varphi_h` (rad) in; ``interaction_torque`` :math:`\\tau_h` (N·m) and
    ``applied_speed`` (rad/s, the command after the limit) out.

    Parameters
    ----------
    params : SeaParameters, optional
    speed_limit : float or None
        Saturates the commanded speed to ±``speed_limit`` rad/s, as
        :class:`MotorVelocityLoop` does.
    hold_period : float or None
        If given (s), :math:`G_1` is realized by its exact zero-order-hold
        discretization with this period (a discrete ``LinearSystem``): the
        commanded speed is read at :math:`t = kT` and held until the next
        sample, as a controller running at :math:`1/T` Hz holds it. Exact at
        the sample instants (φ_h enters τ_h only through the static spring
        path), and far cheaper to simulate than a continuous plant behind a
        hold. Drive it with a controller *without* its own hold.
    """

    def __init__(self, params: SeaParameters | None = None, speed_limit: float | None = None,
                 hold_period: float | None = None):
        super().__init__()
        self.params = params or SeaParameters()
        self.speed_limit = _check_speed_limit(speed_limit)
        self.hold_period = None if hold_period is None else float(hold_period)
        g1 = self.params.g1()
        ks = self.params.spring_stiffness
        builder = DiagramBuilder()
        if self.hold_period is None:
            realization = _linear_system(g1)
        else:
            sampled = zoh_discretization(g1, self.hold_period)
            realization = LinearSystem(sampled.A, sampled.B, g1.C, g1.D, self.hold_period)
        actuator = builder.AddNamedSystem("identified_actuator", realization)
        handle_spring = builder.AddNamedSystem("handle_side_spring", Gain(-ks, 1))
        torque = builder.AddNamedSystem("interaction_torque", Adder(2, 1))
        builder.Connect(actuator.get_output_port(), torque.get_input_port(0))
        builder.Connect(handle_spring.get_output_port(), torque.get_input_port(1))
        builder.ExportOutput(torque.get_output_port(), "interaction_torque")
        _export_speed_limit(builder, self.speed_limit, actuator.get_input_port())
        builder.ExportInput(handle_spring.get_input_port(), "handle_angle")
        builder.BuildInto(self)
        self.set_name("identified_sea")
        self.commanded_speed_input = self.GetInputPort("commanded_speed")
        self.handle_angle_input = self.GetInputPort("handle_angle")
        self.interaction_torque_output = self.GetOutputPort("interaction_torque")
        self.applied_speed_output = self.GetOutputPort("applied_speed")


class DesiredStiffness(Diagram):
    """The desired impedance (a pure stiffness) and the torque error.

    .. math::

        \\tau_d = -K_d\\,\\varphi_h, \\qquad e = \\tau_d - \\tau_h

    (section 2.2: :math:`Z_d = K_d`).

    .. pydrake_system::

        name: DesiredStiffness
        input_ports:
        - handle_angle
        - interaction_torque
        output_ports:
        - desired_torque
        - torque_error

    Ports: ``handle_angle`` (rad), ``interaction_torque`` (N·m) in;
    ``desired_torque`` :math:`\\tau_d` (N·m), ``torque_error`` :math:`e` (N·m) out.

    Parameters
    ----------
    desired_stiffness : float
        :math:`K_d \\ge 0` in N·m/rad.
    """

    def __init__(self, desired_stiffness: float):
        super().__init__()
        self.desired_stiffness = check_desired_stiffness(desired_stiffness)
        kd = self.desired_stiffness
        builder = DiagramBuilder()
        mux = builder.AddNamedSystem("inputs", Multiplexer([1, 1]))
        torque = builder.AddNamedSystem("desired_torque", MatrixGain(np.array([[-kd, 0.0]])))
        error = builder.AddNamedSystem("torque_error", MatrixGain(np.array([[-kd, -1.0]])))
        builder.Connect(mux.get_output_port(), torque.get_input_port())
        builder.Connect(mux.get_output_port(), error.get_input_port())
        builder.ExportInput(mux.get_input_port(0), "handle_angle")
        builder.ExportInput(mux.get_input_port(1), "interaction_torque")
        builder.ExportOutput(torque.get_output_port(), "desired_torque")
        builder.ExportOutput(error.get_output_port(), "torque_error")
        builder.BuildInto(self)
        self.set_name("desired_stiffness")
        self.handle_angle_input = self.GetInputPort("handle_angle")
        self.interaction_torque_input = self.GetInputPort("interaction_torque")
        self.desired_torque_output = self.GetOutputPort("desired_torque")
        self.torque_error_output = self.GetOutputPort("torque_error")

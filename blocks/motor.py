"""A motor as a rotor inertia with viscous friction, driven by a torque and loaded by another.

.. math::

    J\\,\\dot\\omega_m = \\tau_m - b\\,\\omega_m - \\tau_L

(all quantities referred to the motor shaft). Behind a speed controller it takes the place of
the identified velocity loop :math:`V(s)` of :class:`~hinfblocks.blocks.sea.MotorVelocityLoop`:
with :class:`~hinfblocks.blocks.sea.CableSEA` the load :math:`\\tau_L` is the spring's
interaction torque :math:`\\tau_h`. A Diagram of Drake's ``Multiplexer`` and ``LinearSystem``.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LinearSystem, Multiplexer

__all__ = ["MotorInertia"]


def _positive(name: str, value, unit: str, allow_zero: bool = False) -> float:
    number = float(value)
    if not np.isfinite(number) or number < 0 or (number == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound} {unit}; got {value!r}")
    return number


class MotorInertia(Diagram):
    """:math:`J\\,\\dot\\omega_m = \\tau_m - b\\,\\omega_m - \\tau_L` (module docstring).

    .. pydrake_system::

        name: MotorInertia
        input_ports:
        - motor_torque
        - load_torque
        output_ports:
        - motor_speed

    Parameters
    ----------
    inertia : float
        :math:`J` in kg·m² (> 0).
    friction : float
        :math:`b` in N·m·s/rad (>= 0).

    Ports: ``motor_torque`` :math:`\\tau_m` and ``load_torque`` :math:`\\tau_L` (N·m) in;
    ``motor_speed`` :math:`\\omega_m` (rad/s) out. State: :math:`\\omega_m` (rad/s).

    Examples
    --------
    >>> motor = MotorInertia(1e-5, 1e-4)
    >>> context = motor.CreateDefaultContext()
    >>> _ = motor.motor_torque_input.FixValue(context, [2e-4])
    >>> _ = motor.load_torque_input.FixValue(context, [1e-4])
    >>> context.SetContinuousState([0.5])
    >>> xdot = motor.EvalTimeDerivatives(context).CopyToVector()
    >>> round(float(xdot[0]), 9)   # (2e-4 - 5e-5 - 1e-4) / 1e-5
    5.0
    """

    def __init__(self, inertia: float, friction: float):
        super().__init__()
        self.inertia = _positive("inertia", inertia, "kg·m²")
        self.friction = _positive("friction", friction, "N·m·s/rad", allow_zero=True)
        J, b = self.inertia, self.friction
        builder = DiagramBuilder()
        torques = builder.AddNamedSystem("torques", Multiplexer([1, 1]))
        rotor = builder.AddNamedSystem(
            "rotor", LinearSystem([[-b / J]], [[1.0 / J, -1.0 / J]], [[1.0]], [[0.0, 0.0]]))
        builder.Connect(torques.get_output_port(), rotor.get_input_port())
        builder.ExportInput(torques.get_input_port(0), "motor_torque")
        builder.ExportInput(torques.get_input_port(1), "load_torque")
        builder.ExportOutput(rotor.get_output_port(), "motor_speed")
        builder.BuildInto(self)
        self.set_name("motor_inertia")
        self.motor_torque_input = self.GetInputPort("motor_torque")
        self.load_torque_input = self.GetInputPort("load_torque")
        self.motor_speed_output = self.GetOutputPort("motor_speed")

"""A passive model of the human arm holding the SEA's handle."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, LinearSystem

__all__ = ["HumanArm", "HumanArmParameters"]


@dataclass(frozen=True)
class HumanArmParameters:
    """Mass–spring–damper of the hand–arm at the handle, referred to the motor shaft.

    Attributes
    ----------
    inertia : float
        :math:`I_h > 0` in kg·m² (N·m·s²/rad).
    damping : float
        :math:`b_h \\ge 0` in N·m·s/rad.
    stiffness : float
        :math:`k_h \\ge 0` in N·m/rad.

    The defaults are illustrative (a light, lightly damped grip, on the scale
    of the SEA's K_s = 0.0484 N·m/rad), not identified from a person.
    """

    inertia: float = 2.0e-4
    damping: float = 1.0e-3
    stiffness: float = 0.02

    def __post_init__(self):
        checks = (("inertia", self.inertia, self.inertia > 0),
                  ("damping", self.damping, self.damping >= 0),
                  ("stiffness", self.stiffness, self.stiffness >= 0))
        for name, value, ok in checks:
            if not (np.isfinite(value) and ok):
                bound = "> 0" if name == "inertia" else ">= 0"
                raise ValueError(f"human arm {name} must be finite and {bound}; got {value}")

    def energy(self, angle, velocity):
        """Stored energy :math:`\\tfrac12 I_h\\dot\\varphi^2 + \\tfrac12 k_h\\varphi^2` (J)."""
        angle, velocity = np.asarray(angle, float), np.asarray(velocity, float)
        return 0.5 * self.inertia * velocity**2 + 0.5 * self.stiffness * angle**2


class HumanArm(Diagram):
    """The hand–arm as a mass–spring–damper driven by the handle's torque.

    .. math::

        I_h \\ddot\\varphi_h = \\tau_h - b_h \\dot\\varphi_h - k_h \\varphi_h,

    with :math:`\\tau_h` the torque the handle exerts on the hand (section
    2.1). Passive: it only stores and dissipates energy.

    .. pydrake_system::

        name: HumanArm
        input_ports:
        - interaction_torque
        output_ports:
        - handle_angle
        - handle_velocity

    Ports: ``interaction_torque`` (N·m) in; ``handle_angle`` (rad) and
    ``handle_velocity`` (rad/s) out. State: ``[φ_h, φ̇_h]``; set the initial
    condition with :meth:`set_initial_state`.
    """

    def __init__(self, params: HumanArmParameters | None = None):
        super().__init__()
        self.params = params or HumanArmParameters()
        m, b, k = self.params.inertia, self.params.damping, self.params.stiffness
        builder = DiagramBuilder()
        body = builder.AddNamedSystem("arm", LinearSystem(
            np.array([[0.0, 1.0], [-k / m, -b / m]]), np.array([[0.0], [1.0 / m]]),
            np.eye(2), np.zeros((2, 1))))
        split = builder.AddNamedSystem("split", Demultiplexer(2, 1))
        builder.Connect(body.get_output_port(), split.get_input_port())
        builder.ExportInput(body.get_input_port(), "interaction_torque")
        builder.ExportOutput(split.get_output_port(0), "handle_angle")
        builder.ExportOutput(split.get_output_port(1), "handle_velocity")
        builder.BuildInto(self)
        self.set_name("human_arm")
        self._body = body
        self.interaction_torque_input = self.GetInputPort("interaction_torque")
        self.handle_angle_output = self.GetOutputPort("handle_angle")
        self.handle_velocity_output = self.GetOutputPort("handle_velocity")

    def set_initial_state(self, context, angle: float, velocity: float) -> None:
        """Set :math:`\\varphi_h` (rad) and :math:`\\dot\\varphi_h` (rad/s) in ``context``."""
        self.GetMutableSubsystemContext(self._body, context).SetContinuousState([angle, velocity])

"""The SEA loop coupled to a passive human-arm model, with the energy exchanged metered.

::

    ┌──────────┐  φ_h  ┌────────────────────┐
    │ HumanArm │──────>│ SEA stiffness loop │──┐ τ_h
    │ (m,b,k)  │<──────┴────────────────────┘  │
    └──────────┘            τ_h                 │
         │ φ̇_h            ┌──────────────┐      │
         └───────────────>│ energy meter │<─────┘
                          └──────────────┘

The meter (a ``SymbolicVectorSystem``, evaluated in C++) integrates the power
the SEA absorbs from the hand, :math:`-\\tau_h\\dot\\varphi_h`, and the power the
arm dissipates, :math:`b_h\\dot\\varphi_h^2`. From rest, a passive port never
has delivered net energy: the absorbed energy stays :math:`\\ge 0`, so the
arm's energy plus what it dissipated never exceeds its initial energy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.symbolic import Variable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Multiplexer, SymbolicVectorSystem, VectorLogSink

from ..blocks.human import HumanArm, HumanArmParameters
from ..synthesis.models.sea.model import SeaParameters, resolve_desired_stiffness
from .sea_loop import INTEGRATION_ACCURACY, add_sea_loop

__all__ = ["COUPLED_SIGNALS", "ENERGY_RTOL", "CoupledResult", "simulate_coupled"]

#: Energies are compared relative to the arm's initial energy; the integrator's
#: relative accuracy (1e-6) bounds the metering error well below this.
ENERGY_RTOL = 1e-4


@dataclass(frozen=True)
class CoupledResult:
    """A coupled SEA–arm simulation. Energies in J, sampled every ``sample_time`` s."""

    time: np.ndarray
    phi_h: np.ndarray
    velocity: np.ndarray
    tau_h: np.ndarray
    absorbed: np.ndarray
    dissipated: np.ndarray
    arm_energy: np.ndarray
    sample_time: float

    @property
    def initial_energy(self) -> float:
        return float(self.arm_energy[0])

    @property
    def min_absorbed(self) -> float:
        """The most net energy the SEA ever delivered to the arm is ``-min_absorbed``."""
        return float(np.min(self.absorbed))

    @property
    def energy_never_grows(self) -> bool:
        """True when the SEA never delivered net energy (to :data:`ENERGY_RTOL` of the start)."""
        return self.min_absorbed >= -ENERGY_RTOL * self.initial_energy


#: Signals of a coupled run, in the order they are logged.
COUPLED_SIGNALS = ("handle_angle", "handle_velocity", "interaction_torque", "absorbed",
                   "dissipated")


def _add_energy_meter(builder: DiagramBuilder, torque_port, velocity_port, damping: float):
    """The meter integrating :math:`-\\tau_h\\dot\\varphi_h` and :math:`b_h\\dot\\varphi_h^2`."""
    torque, velocity = Variable("tau_h"), Variable("velocity")
    absorbed, dissipated = Variable("absorbed"), Variable("dissipated")
    meter = builder.AddNamedSystem("energy_meter", SymbolicVectorSystem(
        state=[absorbed, dissipated], input=[torque, velocity],
        dynamics=[-torque * velocity, damping * velocity * velocity],
        output=[absorbed, dissipated]))
    meter_inputs = builder.AddNamedSystem("meter_inputs", Multiplexer([1, 1]))
    builder.Connect(torque_port, meter_inputs.get_input_port(0))
    builder.Connect(velocity_port, meter_inputs.get_input_port(1))
    builder.Connect(meter_inputs.get_output_port(), meter.get_input_port())
    return meter


def _coupled_diagram(gain, kd, human, model, rate_hz, speed_limit, params, sample_time):
    """``(diagram, arm, logger)``: the loop, the arm, the meter and the logger of
    :data:`COUPLED_SIGNALS`."""
    builder = DiagramBuilder()
    loop = add_sea_loop(builder, gain, kd, model=model, rate_hz=rate_hz, speed_limit=speed_limit,
                        params=params)
    arm = builder.AddNamedSystem("human_arm", HumanArm(human))
    for port in loop.handle_angle_inputs:
        builder.Connect(arm.handle_angle_output, port)
    torque = loop.outputs["interaction_torque"]
    builder.Connect(torque, arm.interaction_torque_input)
    meter = _add_energy_meter(builder, torque, arm.handle_velocity_output, human.damping)
    stack = builder.AddNamedSystem("logged_signals", Multiplexer([1, 1, 1, 2]))
    for i, port in enumerate((arm.handle_angle_output, arm.handle_velocity_output, torque,
                              meter.get_output_port())):
        builder.Connect(port, stack.get_input_port(i))
    logger = builder.AddNamedSystem("log", VectorLogSink(len(COUPLED_SIGNALS), sample_time))
    builder.Connect(stack.get_output_port(), logger.get_input_port())
    return builder.Build(), arm, logger


def simulate_coupled(gain, stiffness_ratio: float | None = None, *,
                     desired_stiffness: float | None = None,
                     human: HumanArmParameters | None = None,
                     initial_angle: float = 0.0, initial_velocity: float = 1.0,
                     duration: float = 5.0, model: str = "identified",
                     rate_hz: float | None = None, speed_limit: float | None = None,
                     params: SeaParameters | None = None,
                     sample_time: float = 1e-3) -> CoupledResult:
    """Release the arm from ``initial_angle`` (rad) / ``initial_velocity`` (rad/s) against the SEA.

    The SEA starts at rest. Start the arm at ``initial_angle = 0`` to compare
    with zero stored energy: at another angle the SEA's spring is already
    loaded (storage :math:`\\tfrac12 K_s\\varphi_h^2`) and may give that back.
    With ``rate_hz`` the controller is sampled behind
    a zero-order hold (the continuous plant is kept: between samples the hand
    moves, so the exact discrete plant of :func:`add_sea_loop` does not apply).
    """
    params = params or SeaParameters()
    human = human or HumanArmParameters()
    kd = resolve_desired_stiffness(stiffness_ratio, desired_stiffness, params)
    for name, value in (("duration", duration), ("sample_time", sample_time)):
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive number of seconds; got {value}")
    diagram, arm, logger = _coupled_diagram(gain, kd, human, model, rate_hz, speed_limit,
                                            params, sample_time)
    simulator = Simulator(diagram)
    simulator.get_mutable_integrator().set_target_accuracy(INTEGRATION_ACCURACY)
    arm.set_initial_state(arm.GetMyMutableContextFromRoot(simulator.get_mutable_context()),
                          initial_angle, initial_velocity)
    simulator.Initialize()
    simulator.AdvanceTo(float(duration))
    log = logger.FindLog(simulator.get_context())
    data = dict(zip(COUPLED_SIGNALS, log.data(), strict=True))
    return CoupledResult(
        time=log.sample_times(), phi_h=data["handle_angle"], velocity=data["handle_velocity"],
        tau_h=data["interaction_torque"], absorbed=data["absorbed"],
        dissipated=data["dissipated"],
        arm_energy=human.energy(data["handle_angle"], data["handle_velocity"]),
        sample_time=sample_time)

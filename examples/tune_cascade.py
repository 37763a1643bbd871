"""A cascade tuned in one call: the cable SEA with a motor inertia behind a PI speed loop.

The motor is a rotor inertia with viscous friction (J = 1e-5 kg·m², b = 1e-4 N·m·s/rad at the
motor shaft) loaded by the spring's torque, in place of the identified velocity loop V(s);
a tunable PI closes its speed loop, and the outer static torque loop of Fig. 2 (a tunable
gain on [τ_h, e]) commands its speed. Both are tuned together for

- the stiffness goal: the weighted torque error over 0–5 Hz from the handle angle (minimized);
- the speed loop's sensitivity at its measurement, ≤ 2 (6 dB), with the torque loop closed;
- the motor torque per handle angle, ≤ 0.1 N·m/rad at every frequency (the motor's limit
  for the paper's 1 rad chirp);
- a decay margin of 0.5 1/s.

The tuned diagram is then verified twice more: linearized again (inside ``tune``), and
simulated by Drake on the paper's chirp (1 rad, 0 → 5 Hz in 10 s), whose largest torque error
is compared with the linear prediction (scipy's ``lsim`` of the re-linearized loop).

    python examples/tune_cascade.py
"""

import time

import numpy as np
import scipy.signal
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, Gain, VectorLogSink

from hinfblocks.blocks import (
    AnalysisPoint,
    CableSEA,
    DesiredStiffness,
    HandMotion,
    MotorInertia,
    TunableController,
    TunableGain,
)
from hinfblocks.diagrams.tuning import DecayGoal, GainGoal, linearize_between, tune
from hinfblocks.diagrams.tuning.points import resolve_point
from hinfblocks.synthesis.models.sea.model import (
    WEIGHT_DENOMINATOR,
    WEIGHT_NUMERATOR,
    SeaParameters,
)
from hinfblocks.synthesis.structured import proportional_integral

#: The motor's torque limit for the 1 rad chirp (N·m), and the simulation's accuracy
#: (runge_kutta5: the torque error, ~4e-3 N·m, to well under the 1e-6 N·m compared).
TORQUE_LIMIT = 0.1
ACCURACY = 1e-8


def cascade(torque_controller=None, speed_controller=None):
    """The loop: SEA, motor, PI speed loop (AnalysisPoint on the speed), torque loop; other
    tunable blocks with the same ports may take the controllers' places (e.g. sampled ones)."""
    params = SeaParameters()
    b = DiagramBuilder()
    sea = b.AddNamedSystem("sea", CableSEA(params))
    motor = b.AddNamedSystem("motor", MotorInertia(1e-5, 1e-4))
    stiffness = b.AddNamedSystem("desired_stiffness",
                                 DesiredStiffness(0.6 * params.spring_stiffness))
    outer = b.AddNamedSystem("torque_controller", torque_controller or TunableGain(
        ["interaction_torque", "torque_error"], "commanded_speed"))
    inner = b.AddNamedSystem("speed_controller", speed_controller or TunableController(
        proportional_integral(1), "speed_error", "motor_torque"))
    error, negate = b.AddNamedSystem("speed_error", Adder(2, 1)), b.AddNamedSystem(
        "negate", Gain(-1.0, 1))
    speed = b.AddNamedSystem("speed_loop", AnalysisPoint(1))
    b.Connect(outer.commanded_speed_output, error.get_input_port(0))
    b.Connect(motor.motor_speed_output, speed.signal_input)
    b.Connect(speed.signal_output, negate.get_input_port())
    b.Connect(negate.get_output_port(), error.get_input_port(1))
    b.Connect(error.get_output_port(), inner.speed_error_input)
    b.Connect(inner.motor_torque_output, motor.motor_torque_input)
    b.Connect(sea.interaction_torque_output, motor.load_torque_input)
    b.Connect(motor.motor_speed_output, sea.motor_speed_input)
    for port in (stiffness.interaction_torque_input, outer.interaction_torque_input):
        b.Connect(sea.interaction_torque_output, port)
    b.Connect(stiffness.torque_error_output, outer.torque_error_input)
    b.ExportInput(sea.GetInputPort("handle_angle"), "handle_angle")
    b.ConnectInput("handle_angle", stiffness.handle_angle_input)
    b.ExportOutput(stiffness.torque_error_output, "torque_error")
    b.ExportOutput(inner.motor_torque_output, "motor_torque")
    return b.Build()


def chirp(result, duration: float = 10.0):
    """Drake's simulation of the tuned loop (a copy built by :func:`cascade`, the tuned values
    written into its context) on the chirp: ``(times, torque error, motor torque)``."""
    b = DiagramBuilder()
    loop = b.AddNamedSystem("loop", cascade())
    hand = b.AddNamedSystem("hand", HandMotion(1.0, 0.0, 5.0, duration))
    b.Connect(hand.get_output_port(), loop.GetInputPort("handle_angle"))
    logs = [b.AddNamedSystem(name, VectorLogSink(1, 1e-3)) for name in ("e", "tau")]
    b.Connect(loop.GetOutputPort("torque_error"), logs[0].get_input_port())
    b.Connect(loop.GetOutputPort("motor_torque"), logs[1].get_input_port())
    diagram = b.Build()
    simulator = Simulator(diagram)
    result.apply(simulator.get_mutable_context(), diagram)
    ResetIntegratorFromFlags(simulator, "runge_kutta5", 1e-3)
    simulator.get_mutable_integrator().set_target_accuracy(ACCURACY)
    simulator.AdvanceTo(duration)
    context = simulator.get_context()
    return (logs[0].FindLog(context).sample_times(), logs[0].FindLog(context).data()[0],
            logs[1].FindLog(context).data()[0])


def linear_prediction(loop, result, times, duration: float = 10.0) -> np.ndarray:
    """The torque error of the re-linearized tuned loop on the same chirp (``lsim``, 0.1 ms
    steps, linear interpolation), at ``times``."""
    context = loop.CreateDefaultContext()
    result.apply(context)
    closed = linearize_between(loop, context, [resolve_point(loop, "handle_angle", True)],
                               [resolve_point(loop, "torque_error", False)])
    system = closed.subsystem(["z_torque_error"], ["w_handle_angle"])
    t = np.arange(0.0, duration + 1e-12, 1e-4)
    phi = np.sin(2 * np.pi * (5.0 / (2 * duration)) * t**2)
    _, e, _ = scipy.signal.lsim((system.A, system.B, system.C, system.D), phi, t)
    return np.interp(times, t, e)


loop = cascade()
goals = [GainGoal("handle_angle", "torque_error", band_hz=(0.0, 5.0),
                  weight=(WEIGHT_NUMERATOR, WEIGHT_DENOMINATOR)),
         GainGoal("speed_loop", "speed_loop", bound=2.0, name="speed-loop sensitivity"),
         GainGoal("handle_angle", "motor_torque", bound=TORQUE_LIMIT, name="motor torque"),
         DecayGoal(0.5)]

if __name__ == "__main__":
    start = time.perf_counter()
    result = tune(loop, ["torque_controller", "speed_controller"], goals)
    print(result.report())
    print(f"tuned in {time.perf_counter() - start:.1f} s: K = "
          f"{result.gains['torque_controller'].ravel()}, PI (kp, ki) = "
          f"{result.theta['speed_controller']}")
    start = time.perf_counter()
    times, error, torque = chirp(result)
    predicted = linear_prediction(loop, result, times)
    print(f"chirp simulated in {time.perf_counter() - start:.1f} s: max|e| = "
          f"{np.abs(error).max():.9f} N·m (linear prediction {np.abs(predicted).max():.9f}, "
          f"largest difference {np.abs(error - predicted).max():.2e}); max|τ_m| = "
          f"{np.abs(torque).max():.4f} N·m (limit {TORQUE_LIMIT})")

"""The SEA blocks: ports, dynamics against the hand formulas, Linearize against the TFs."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, Linearize

from hinfblocks.blocks.controllers import StaticOutputFeedback
from hinfblocks.blocks.sea import CableSEA, DesiredStiffness, IdentifiedSEA, MotorVelocityLoop
from hinfblocks.blocks.sources import HandMotion
from hinfblocks.synthesis.models.sea.model import (
    G1_DENOMINATOR,
    G1_NUMERATOR,
    SPRING_STIFFNESS,
    SeaParameters,
)
from hinfblocks.synthesis.systems.lti import StateSpace

OMEGA = np.geomspace(1e-2, 1e3, 60)  # rad/s, covers the weight pole, the band and the G1 resonance
RNG_SEED = 20261213
#: Frequency responses of a 3-state companion realization agree with polyval
#: ratios to ~1e-12 relative; 1e-9 leaves room for Drake's AutoDiff rounding.
RESPONSE_RTOL = 1e-9


def g1(s):
    return np.polyval(G1_NUMERATOR, s) / np.polyval(G1_DENOMINATOR, s)


def companion_derivative(x, u, denominator):
    """ẋ of the controllable canonical form of 1/den (highest power first): the hand formula."""
    den = np.asarray(denominator, float) / denominator[0]
    xdot = np.empty_like(x)
    xdot[0] = -den[1:] @ x + u
    xdot[1:] = x[:-1]
    return xdot


def linearized(make_system, input_name, output_name):
    """Drake's Linearize from one named input to one named output.

    All of the block's inputs are fed from one stacked input (through a
    Demultiplexer) and the column of ``input_name`` is kept. pydrake 1.51's
    Linearize segfaults when a state derivative depends on none of the
    linearization variables (an input left fixed in the context, or fed by a
    constant source); stacking every input into the selected port avoids it.
    """
    builder = DiagramBuilder()
    system = builder.AddSystem(make_system())
    sizes = [system.get_input_port(i).size() for i in range(system.num_input_ports())]
    split = builder.AddSystem(Demultiplexer(sizes))
    columns = {}
    for i in range(len(sizes)):
        builder.Connect(split.get_output_port(i), system.get_input_port(i))
        columns[system.get_input_port(i).get_name()] = slice(sum(sizes[:i]), sum(sizes[:i + 1]))
    builder.ExportInput(split.get_input_port(), "stacked_inputs")
    builder.ExportOutput(system.GetOutputPort(output_name), output_name)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    diagram.get_input_port(0).FixValue(context, np.zeros(sum(sizes)))
    lin = Linearize(diagram, context)
    cols = columns[input_name]
    return StateSpace(lin.A(), lin.B()[:, cols], lin.C(), lin.D()[:, cols])


def ports(system):
    inputs = {system.get_input_port(i).get_name(): system.get_input_port(i).size()
              for i in range(system.num_input_ports())}
    outputs = {system.get_output_port(i).get_name(): system.get_output_port(i).size()
               for i in range(system.num_output_ports())}
    return inputs, outputs


@pytest.mark.parametrize(
    "system, inputs, outputs",
    [
        (MotorVelocityLoop(), {"commanded_speed": 1}, {"motor_speed": 1, "applied_speed": 1}),
        (CableSEA(), {"motor_speed": 1, "handle_angle": 1}, {"interaction_torque": 1}),
        (IdentifiedSEA(), {"commanded_speed": 1, "handle_angle": 1},
         {"interaction_torque": 1, "applied_speed": 1}),
        (IdentifiedSEA(speed_limit=44.0), {"commanded_speed": 1, "handle_angle": 1},
         {"interaction_torque": 1, "applied_speed": 1}),
        (DesiredStiffness(0.03), {"handle_angle": 1, "interaction_torque": 1},
         {"desired_torque": 1, "torque_error": 1}),
        (StaticOutputFeedback([1.0, 2.0]), {"interaction_torque": 1, "torque_error": 1},
         {"commanded_speed": 1}),
        (HandMotion(), {}, {"handle_angle": 1}),
    ],
)
def test_port_names_sizes_and_autodiff(system, inputs, outputs):
    assert ports(system) == (inputs, outputs)
    converted = system.ToAutoDiffXd()
    assert ports(converted) == (inputs, outputs)
    assert system.ToSymbolic() is not None


def test_motor_velocity_loop_derivatives_and_transfer_function():
    loop = MotorVelocityLoop()
    rng = np.random.default_rng(RNG_SEED)
    context = loop.CreateDefaultContext()
    for _ in range(20):
        x, u = rng.normal(size=3), rng.normal()
        context.SetContinuousState(x)
        loop.commanded_speed_input.FixValue(context, [u])
        xdot = loop.EvalTimeDerivatives(context).CopyToVector()
        np.testing.assert_allclose(xdot, companion_derivative(x, u, G1_DENOMINATOR), rtol=1e-12)
    linear = linearized(MotorVelocityLoop, "commanded_speed", "motor_speed")
    response = linear.frequency_response(OMEGA)[:, 0, 0]
    expected = 1j * OMEGA * g1(1j * OMEGA) / SPRING_STIFFNESS  # V(s) = s G1(s) / K_s
    np.testing.assert_allclose(response, expected, rtol=RESPONSE_RTOL)


def test_motor_velocity_loop_saturates_the_command():
    loop = MotorVelocityLoop(speed_limit=44.0)
    context = loop.CreateDefaultContext()
    context.SetContinuousState(np.zeros(3))
    loop.commanded_speed_input.FixValue(context, [100.0])
    assert loop.EvalTimeDerivatives(context).CopyToVector()[0] == pytest.approx(44.0)
    assert loop.applied_speed_output.Eval(context)[0] == 44.0


@pytest.mark.parametrize("speed_limit, command, applied",
                         [(44.0, -100.0, -44.0), (44.0, 12.5, 12.5), (None, -100.0, -100.0)])
def test_identified_sea_reports_the_speed_after_the_limit(speed_limit, command, applied):
    sea = IdentifiedSEA(speed_limit=speed_limit)
    context = sea.CreateDefaultContext()
    sea.commanded_speed_input.FixValue(context, [command])
    sea.handle_angle_input.FixValue(context, [0.0])
    assert sea.applied_speed_output.Eval(context)[0] == applied
    # G1's input is the applied speed: the state derivative is B times it.
    xdot = sea.EvalTimeDerivatives(context).CopyToVector()
    np.testing.assert_allclose(xdot, SeaParameters().g1().B[:, 0] * applied)


def test_cable_sea_derivative_output_and_transfer_functions():
    sea = CableSEA()
    rng = np.random.default_rng(RNG_SEED)
    context = sea.CreateDefaultContext()
    for _ in range(20):
        phi_m, omega_m, phi_h = rng.normal(size=3)
        context.SetContinuousState([phi_m])
        sea.motor_speed_input.FixValue(context, [omega_m])
        sea.handle_angle_input.FixValue(context, [phi_h])
        assert sea.EvalTimeDerivatives(context).CopyToVector()[0] == pytest.approx(omega_m)
        torque = sea.interaction_torque_output.Eval(context)[0]
        assert torque == pytest.approx(SPRING_STIFFNESS * (phi_m - phi_h), rel=1e-14)
    from_speed = linearized(CableSEA, "motor_speed", "interaction_torque")
    np.testing.assert_allclose(from_speed.frequency_response(OMEGA)[:, 0, 0],
                               SPRING_STIFFNESS / (1j * OMEGA), rtol=RESPONSE_RTOL)
    from_handle = linearized(CableSEA, "handle_angle", "interaction_torque")
    np.testing.assert_allclose(from_handle.frequency_response(OMEGA)[:, 0, 0], -SPRING_STIFFNESS)


def test_identified_sea_derivatives_and_transfer_functions():
    sea = IdentifiedSEA()
    rng = np.random.default_rng(RNG_SEED)
    context = sea.CreateDefaultContext()
    for _ in range(20):
        x, u, phi_h = rng.normal(size=3), rng.normal(), rng.normal()
        context.SetContinuousState(x)
        sea.commanded_speed_input.FixValue(context, [u])
        sea.handle_angle_input.FixValue(context, [phi_h])
        xdot = sea.EvalTimeDerivatives(context).CopyToVector()
        np.testing.assert_allclose(xdot, companion_derivative(x, u, G1_DENOMINATOR), rtol=1e-12)
    from_speed = linearized(IdentifiedSEA, "commanded_speed", "interaction_torque")
    np.testing.assert_allclose(from_speed.frequency_response(OMEGA)[:, 0, 0], g1(1j * OMEGA),
                               rtol=RESPONSE_RTOL)
    from_handle = linearized(IdentifiedSEA, "handle_angle", "interaction_torque")
    np.testing.assert_allclose(from_handle.frequency_response(OMEGA)[:, 0, 0], -SPRING_STIFFNESS)


def physical_chain():
    builder = DiagramBuilder()
    motor = builder.AddNamedSystem("motor", MotorVelocityLoop())
    sea = builder.AddNamedSystem("sea", CableSEA())
    builder.Connect(motor.motor_speed_output, sea.motor_speed_input)
    builder.ExportInput(motor.commanded_speed_input, "commanded_speed")
    builder.ExportInput(sea.handle_angle_input, "handle_angle")
    builder.ExportOutput(sea.interaction_torque_output, "interaction_torque")
    return builder.Build()


@pytest.mark.parametrize("input_name", ["commanded_speed", "handle_angle"])
def test_cable_chain_and_identified_model_share_the_input_output_map(input_name):
    chain = linearized(physical_chain, input_name, "interaction_torque")
    identified = linearized(IdentifiedSEA, input_name, "interaction_torque")
    np.testing.assert_allclose(chain.frequency_response(OMEGA),
                               identified.frequency_response(OMEGA), rtol=1e-8, atol=1e-14)
    # The chain carries one extra mode: the motor angle's integrator at s = 0.
    assert chain.n_states == identified.n_states + 1
    assert np.min(np.abs(chain.poles())) < 1e-9


def test_desired_stiffness_outputs():
    kd = 0.6 * SPRING_STIFFNESS
    block = DesiredStiffness(kd)
    context = block.CreateDefaultContext()
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(20):
        phi_h, tau_h = rng.normal(size=2)
        block.handle_angle_input.FixValue(context, [phi_h])
        block.interaction_torque_input.FixValue(context, [tau_h])
        assert block.desired_torque_output.Eval(context)[0] == pytest.approx(-kd * phi_h)
        assert block.torque_error_output.Eval(context)[0] == pytest.approx(-kd * phi_h - tau_h)


def test_static_output_feedback_continuous_law():
    gain = np.array([7.293, -370.63])
    block = StaticOutputFeedback(gain)
    context = block.CreateDefaultContext()
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(20):
        y = rng.normal(size=2)
        block.interaction_torque_input.FixValue(context, [y[0]])
        block.torque_error_input.FixValue(context, [y[1]])
        assert block.commanded_speed_output.Eval(context)[0] == pytest.approx(gain @ y)


def test_static_output_feedback_sampled_holds_between_samples():
    gain = np.array([2.0, -3.0])
    block = StaticOutputFeedback(gain, rate_hz=100.0)
    simulator = Simulator(block)
    context = simulator.get_mutable_context()
    block.interaction_torque_input.FixValue(context, [1.0])
    block.torque_error_input.FixValue(context, [1.0])
    simulator.AdvanceTo(0.005)  # the t = 0 sample has been taken
    assert block.commanded_speed_output.Eval(context)[0] == pytest.approx(-1.0)
    block.torque_error_input.FixValue(context, [2.0])
    simulator.AdvanceTo(0.009)  # before the next sample at 0.01 s: still the held value
    assert block.commanded_speed_output.Eval(context)[0] == pytest.approx(-1.0)
    simulator.AdvanceTo(0.011)
    assert block.commanded_speed_output.Eval(context)[0] == pytest.approx(2.0 - 6.0)


@pytest.mark.parametrize("amplitude, end_hz, duration", [(1.0, 5.0, 10.0), (0.3, 12.0, 4.0)])
def test_hand_motion_is_the_linear_chirp(amplitude, end_hz, duration):
    hand = HandMotion(amplitude=amplitude, start_hz=0.0, end_hz=end_hz, duration=duration)
    simulator = Simulator(hand)
    times = np.linspace(0.0, duration, 997)
    values = []
    for t in times:
        simulator.AdvanceTo(t)
        values.append(hand.handle_angle_output.Eval(simulator.get_context())[0])
    # φ_h = A sin(2π f1 t² / (2T)): the instantaneous frequency reaches f1 at T
    expected = amplitude * np.sin(2 * np.pi * end_hz * times**2 / (2 * duration))
    # The block evaluates the chirp's expression exactly: rounding of a phase up to ~160 rad.
    np.testing.assert_allclose(values, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(hand.value(times), expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: StaticOutputFeedback([1.0, 2.0, 3.0]), "gain must have 2 entries"),
        (lambda: StaticOutputFeedback([1.0, np.nan]), "gain must be finite"),
        (lambda: StaticOutputFeedback([1.0, 2.0], rate_hz=0.0), "rate_hz must be a positive"),
        (lambda: StaticOutputFeedback([1.0, 2.0], rate_hz=-5.0), "rate_hz must be a positive"),
        (lambda: DesiredStiffness(-0.1), r"desired_stiffness \(K_d\) must be finite and >= 0"),
        (lambda: MotorVelocityLoop(speed_limit=0.0), "speed_limit must be a positive"),
        (lambda: HandMotion(duration=0.0), "duration must be positive"),
        (lambda: HandMotion(end_hz=-1.0), "end_hz > 0"),
    ],
)
def test_bad_block_arguments(make, match):
    with pytest.raises(ValueError, match=match):
        make()

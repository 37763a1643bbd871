"""TunableGain(..., period=T): samples its inputs at t_k = kT, holds K y(t_k) (zero-order hold),
converts to AutoDiffXd and symbolic, and the tuner's cut hook still replaces its output."""

import numpy as np
import pytest
from pydrake.autodiffutils import InitializeAutoDiff
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Sine

from hinfblocks.blocks import TunableGain

PERIOD = 0.1


def test_the_output_is_the_gain_times_the_input_at_the_last_sample():
    # y(t) = sin(3 t), K = [[2], [-1]]: on (kT, (k+1)T) the output is K sin(3 kT), exactly
    # (a simulator stopped at kT itself, k > 0, still shows the previous value: Drake updates
    # at the start of its next step)
    builder = DiagramBuilder()
    source = builder.AddNamedSystem("source", Sine(1.0, 3.0, 0.0, 1))
    block = builder.AddNamedSystem("k", TunableGain("y", [("u", 2)], initial=[[2.0], [-1.0]],
                                                    period=PERIOD))
    builder.Connect(source.get_output_port(0), block.GetInputPort("y"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    for t in (0.0, 0.05, 0.1001, 0.1999, 0.2001, 0.73):
        simulator.AdvanceTo(t)
        u = block.GetOutputPort("u").Eval(block.GetMyContextFromRoot(simulator.get_context()))
        k = np.floor(t / PERIOD)
        np.testing.assert_allclose(u, np.array([2.0, -1.0]) * np.sin(3.0 * k * PERIOD),
                                   rtol=0, atol=1e-14)
        np.testing.assert_array_equal(block.held(block.GetMyContextFromRoot(
            simulator.get_context())), u)


def test_a_sampled_gain_has_no_feedthrough_and_converts_with_its_period():
    block = TunableGain(["a", "b"], "u", initial=[[1.0, -2.0]], period=PERIOD)
    assert not block.HasAnyDirectFeedthrough()
    for system in (block.ToAutoDiffXd(), block.ToSymbolic()):
        assert system.period == PERIOD and not system.HasAnyDirectFeedthrough()
        np.testing.assert_array_equal(system.gain(system.CreateDefaultContext()), [[1, -2]])
    # the periodic update in AutoDiffXd: u_k = K y with its derivatives K
    ad = block.ToAutoDiffXd()
    context = ad.CreateDefaultContext()
    xi = InitializeAutoDiff(np.zeros(2)).reshape(-1)
    ad.GetInputPort("a").FixValue(context, xi[:1] + 3.0)
    ad.GetInputPort("b").FixValue(context, xi[1:] + 0.5)
    held = ad.EvalUniquePeriodicDiscreteUpdate(context).get_vector().CopyToVector()
    assert held[0].value() == 3.0 - 1.0
    np.testing.assert_array_equal(held[0].derivatives(), [1.0, -2.0])


def test_the_cut_hook_replaces_the_held_output():
    block = TunableGain("y", "u", initial=[[4.0]], period=PERIOD)
    context = block.CreateDefaultContext()
    block.GetInputPort("y").FixValue(context, [1.0])
    context.SetDiscreteState(block.EvalUniquePeriodicDiscreteUpdate(context))
    assert block.GetOutputPort("u").Eval(context)[0] == 4.0
    block.set_hooks(context, 1.0, [0.25])
    assert block.GetOutputPort("u").Eval(context)[0] == 0.25


@pytest.mark.parametrize("period, error, message", [
    (0.0, ValueError, r"positive finite number of seconds .* got 0.0"),
    (-0.1, ValueError, r"got -0.1"),
    (np.inf, ValueError, r"got inf"),
    ("0.1", TypeError, r"period must be a number of seconds or None; got str"),
    (True, TypeError, r"got bool"),
])
def test_a_bad_period_is_named(period, error, message):
    with pytest.raises(error, match=message):
        TunableGain("y", "u", period=period)


def test_a_continuous_gain_holds_nothing():
    block = TunableGain("y", "u")
    assert block.period is None and block.HasAnyDirectFeedthrough()
    with pytest.raises(ValueError, match=r"continuous \(period=None\): it holds nothing"):
        block.held(block.CreateDefaultContext())


def test_a_sampled_controller_runs_its_difference_equation():
    # x_{k+1} = 0.5 x_k + y_k, u_k = 2 x_k - y_k (Ω = [D, C; B, A] = [[-1, 2], [1, 0.5]]),
    # y(t) = sin(3 t): the held output on (kT, (k+1)T) is u_k, exactly
    from hinfblocks.blocks import TunableController
    from hinfblocks.synthesis.structured import fixed_order

    builder = DiagramBuilder()
    source = builder.AddNamedSystem("source", Sine(1.0, 3.0, 0.0, 1))
    block = builder.AddNamedSystem("k", TunableController(fixed_order(1, 1, 1), "y", "u",
                                                          initial=[-1.0, 2.0, 1.0, 0.5],
                                                          period=PERIOD))
    builder.Connect(source.get_output_port(0), block.GetInputPort("y"))
    diagram = builder.Build()
    assert not block.HasAnyDirectFeedthrough() and block.ToAutoDiffXd().period == PERIOD
    assert block.controller(block.CreateDefaultContext()).dt == PERIOD
    simulator = Simulator(diagram)
    x = 0.0
    for k in range(6):
        y = np.sin(3.0 * k * PERIOD)
        u, x = 2.0 * x - y, 0.5 * x + y
        simulator.AdvanceTo((k + 0.5) * PERIOD)
        context = block.GetMyContextFromRoot(simulator.get_context())
        assert block.GetOutputPort("u").Eval(context)[0] == pytest.approx(u, abs=1e-14)


def test_a_sampled_pid_runs_the_tustin_pid():
    # K_d(z) = k_p + k_i (T/2)(z+1)/(z-1) + k_d s_z/(1 + τ s_z), s_z = (2/T)(z-1)/(z+1),
    # written out as its difference equation: u_k = k_p y_k + I_k + D_k with
    # I_k = I_{k-1} + k_i (T/2)(y_k + y_{k-1}) and
    # (1 + 2τ/T) D_k = (2τ/T - 1) D_{k-1} + (2 k_d/T)(y_k - y_{k-1}); against Drake; and the
    # block's discrete controller equals K_c at s = (2/T) (z-1)/(z+1) on the unit circle
    from hinfblocks.blocks import TunableController
    from hinfblocks.blocks.tunable import discrete_controller
    from hinfblocks.synthesis.structured import Pid

    kp, ki, kd, tau = 1.5, 4.0, 0.3, 0.05
    structure = Pid(1, tau=tau)
    builder = DiagramBuilder()
    source = builder.AddNamedSystem("source", Sine(1.0, 3.0, 0.0, 1))
    block = builder.AddNamedSystem("pid", TunableController(structure, "e", "u",
                                                            initial=[kp, ki, kd],
                                                            period=PERIOD))
    builder.Connect(source.get_output_port(0), block.GetInputPort("e"))
    simulator = Simulator(builder.Build())
    integral = derivative = previous = 0.0
    for k in range(8):
        y = np.sin(3.0 * k * PERIOD)
        integral += ki * PERIOD / 2 * (y + previous)
        derivative = ((2 * tau / PERIOD - 1) * derivative + 2 * kd / PERIOD * (y - previous)) \
            / (1 + 2 * tau / PERIOD)
        previous = y
        simulator.AdvanceTo((k + 0.5) * PERIOD)
        context = block.GetMyContextFromRoot(simulator.get_context())
        assert block.GetOutputPort("u").Eval(context)[0] == pytest.approx(
            kp * y + integral + derivative, abs=1e-13)
    K = discrete_controller(structure, [kp, ki, kd], PERIOD)
    for omega in (0.5, 7.0, 30.0):
        z = np.exp(1j * omega * PERIOD)
        s = 2 / PERIOD * (z - 1) / (z + 1)
        assert complex(K.evaluate(z)[0, 0]) == pytest.approx(
            kp + ki / s + kd * s / (1 + tau * s), rel=1e-12)


@pytest.mark.parametrize("kwargs, match", [
    (dict(structure_tau=None), r"a sampled PID needs fixed filter time constants"),
    (dict(limit=2.0), r"a sampled PID with a limit \(anti-windup\) is not available yet; got "
                      r"period=0\.1 s and limit=2\.0"),
])
def test_a_sampled_pid_with_a_tuned_filter_or_a_limit_is_refused(kwargs, match):
    from hinfblocks.blocks import TunableController
    from hinfblocks.synthesis.structured import Pid

    structure = Pid(1, tau=kwargs.pop("structure_tau", 0.01))
    with pytest.raises(ValueError, match=match):
        TunableController(structure, "e", "u", period=PERIOD, **kwargs)


def test_the_discrete_law_read_from_the_blocks_update_is_their_structures():
    # the tuner verifies with (A_K, B_K, C_K, D_K) from the AutoDiff Jacobian of the block's
    # own periodic update and output: for a first-order controller (2 inputs, 1 output) and a
    # gain with a tie, equal to the structure's reading of θ; a cut hook c = 0.25 scales the
    # output's dependence on the held value (u = (1 - c) u_h + v) and so C_K, D_K
    from hinfblocks.blocks import TunableController
    from hinfblocks.diagrams.tuning.sampled import block_discrete_law
    from hinfblocks.synthesis.structured import fixed_order

    structure = fixed_order(1, 1, 2)  # Ω = [D (1x2), C; B (1x2), A]
    theta = np.array([0.3, -0.7, 1.5, 0.2, -0.4, 0.6])
    controller = TunableController(structure, [("y", 2)], "u", period=PERIOD)
    context = controller.CreateDefaultContext()
    controller.set_theta(context, theta)
    law, expected = block_discrete_law(controller, context), structure.controller(theta)
    assert law.dt == PERIOD
    for name in "ABCD":
        np.testing.assert_allclose(getattr(law, name), getattr(expected, name), rtol=1e-14)
    gain = TunableGain(["a", "b"], [("u", 2)], ties=[[0, 1], [1, -1]],
                       initial=[[2.0, -3.0], [-3.0, 0.0]], period=PERIOD)
    context = gain.CreateDefaultContext()
    gain.set_hooks(context, 0.25, [0.0, 0.0])
    law = block_discrete_law(gain, context)
    assert law.n_states == 0
    np.testing.assert_allclose(law.D, 0.75 * np.array([[2.0, -3.0], [-3.0, 0.0]]), rtol=1e-14)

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


def test_a_sampled_pid_is_refused():
    from hinfblocks.blocks import TunableController
    from hinfblocks.synthesis.structured import Pid

    with pytest.raises(ValueError, match=r"a sampled PID is not available yet"):
        TunableController(Pid(1, tau=0.01), "e", "u", period=PERIOD)

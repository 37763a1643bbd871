"""TunableGain and AnalysisPoint: their laws, structure, hooks and scalar conversions."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, InitializeAutoDiff
from pydrake.symbolic import Expression, Variable

from hinfblocks.blocks import AnalysisPoint, TunableGain


def _evaluate(block, context, inputs):
    for name, value in inputs.items():
        block.GetInputPort(name).FixValue(context, value)
    return np.concatenate([np.asarray(block.GetOutputPort(name).Eval(context))
                           for name, _ in block.outputs])


def test_the_gain_law_with_fixed_zeros_and_ties_on_named_ports():
    # u = K y with K = [[a, 0, b], [b, c, 0]]: 3 parameters; y = [1, 2, 3] -> u = [a + 3b, b + 2c]
    block = TunableGain(["p", ("q", 2)], [("u", 2)], ties=[[0, -1, 1], [1, 2, -1]])
    assert (block.n_u, block.n_y, block.n_params) == (2, 3, 3)
    context = block.CreateDefaultContext()
    block.set_theta(context, [1.0, 10.0, 100.0])
    u = _evaluate(block, context, {"p": [1.0], "q": [2.0, 3.0]})
    np.testing.assert_array_equal(u, [1.0 + 30.0, 10.0 + 200.0])
    np.testing.assert_array_equal(block.gain(context), [[1, 0, 10], [10, 100, 0]])


def test_a_gain_that_does_not_fit_the_structure_is_refused():
    block = TunableGain(["a", "b"], "u", free=[[True, False]])
    context = block.CreateDefaultContext()
    with pytest.raises(ValueError, match="does not fit the block's structure"):
        block.set_gain(context, [[1.0, 2.0]])
    with pytest.raises(ValueError, match=r"finite 1 x 2 matrix .* got \[\[1.0\]\]"):
        block.set_gain(context, [[1.0]])
    with pytest.raises(ValueError, match="theta must be 1 finite numbers"):
        block.set_theta(context, [1.0, 2.0])


def test_the_initial_gain_is_the_default_and_survives_conversion():
    block = TunableGain(["a", "b"], "u", initial=[[2.0, -3.0]])
    for system in (block, block.ToAutoDiffXd(), block.ToSymbolic()):
        context = system.CreateDefaultContext()
        np.testing.assert_array_equal(system.gain(context), [[2.0, -3.0]])


def test_the_cut_hook_replaces_the_law_by_the_injected_control_in_autodiff():
    # c = 1: u = v whatever y; du/dv = I, du/dy = 0 (the tuner's linearization of a cut block)
    block = TunableGain(["a", "b"], [("u", 2)], initial=[[1.0, 2.0], [3.0, 4.0]]).ToAutoDiffXd()
    context = block.CreateDefaultContext()
    xi = InitializeAutoDiff(np.zeros(4)).reshape(-1)
    block.GetInputPort("a").FixValue(context, xi[:1] + 5.0)
    block.GetInputPort("b").FixValue(context, xi[1:2] + 7.0)
    block.set_hooks(context, 1.0, xi[2:])
    u = block.GetOutputPort("u").Eval(context)
    np.testing.assert_array_equal([v.value() for v in u], [0.0, 0.0])
    J = np.array([v.derivatives() for v in u])
    np.testing.assert_array_equal(J, [[0, 0, 1, 0], [0, 0, 0, 1]])
    assert isinstance(u[0], AutoDiffXd)


def test_the_analysis_point_passes_injects_and_opens_symbolically():
    point = AnalysisPoint(2).ToSymbolic()
    context = point.CreateDefaultContext()
    s = [Variable("s0"), Variable("s1")]
    point.signal_input.FixValue(context, [Expression(v) for v in s])
    assert [str(e) for e in point.signal_output.Eval(context)] == ["s0", "s1"]
    point.set_hooks(context, 1.0, [0.5, -0.5])  # opened: only the injection passes
    assert [e.Evaluate() for e in point.signal_output.Eval(context)] == [0.5, -0.5]


@pytest.mark.parametrize("size, message", [(0, "positive integer"), (1.5, "positive integer"),
                                           (True, "positive integer")])
def test_a_bad_analysis_point_size_is_named(size, message):
    with pytest.raises(ValueError, match=message):
        AnalysisPoint(size)


def test_bad_port_lists_are_named():
    with pytest.raises(ValueError, match="distinct non-empty names"):
        TunableGain(["a", "a"], "u")
    with pytest.raises(TypeError, match=r"a name \(a scalar port\) or a \(name, size\) pair"):
        TunableGain([("a", "2")], "u")


def test_a_tunable_pid_is_the_structures_controller_and_converts():
    # u = C_K x_K + D_K y, ẋ_K = A_K x_K + B_K y with Ω(θ) of the PID structure; the same in
    # AutoDiffXd (the tuner's linearization) at a state and input of its own.
    from hinfblocks.blocks import TunableController
    from hinfblocks.synthesis.structured import Pid

    structure = Pid(1)
    theta = structure.theta_of_gains(2.0, 5.0, 0.3, 0.02)
    K = structure.controller(theta)
    x, y = np.array([0.2, -0.1]), np.array([0.5])
    for block in (TunableController(structure, "e", "u", initial=theta),
                  TunableController(structure, "e", "u", initial=theta).ToAutoDiffXd()):
        context = block.CreateDefaultContext()
        context.SetContinuousState(x)
        block.GetInputPort("e").FixValue(context, y)
        u = block.GetOutputPort("u").Eval(context)
        xdot = block.EvalTimeDerivatives(context).CopyToVector()
        values = [float(getattr(v, "value", lambda v=v: v)()) for v in np.r_[u, xdot]]
        np.testing.assert_allclose(values, np.r_[K.C @ x + K.D @ y, K.A @ x + K.B @ y],
                                   rtol=1e-12)
    with pytest.raises(ValueError, match="the ports carry 1 controls and 2 measurements"):
        TunableController(structure, ["a", "b"], "u")

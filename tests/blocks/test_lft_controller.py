"""The LftScheduledController Drake block: ports, eq. (10) at frozen p, scalar conversion."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd
from pydrake.symbolic import Variable
from pydrake.systems.primitives import Linearize

from hinfblocks.blocks.lft_controller import LftScheduledController
from hinfblocks.synthesis.lpv.scheduled import ScheduledController
from hinfblocks.synthesis.systems.scheduling import ParameterChannel


@pytest.fixture(scope="module")
def controller(arm_designs):
    """The arm's scheduled controller (the session's shared design)."""
    return arm_designs.scheduled.controller


def random_controller(seed: int) -> ScheduledController:
    rng = np.random.default_rng(seed)
    n, ny, nu, blocks = 3, 2, 1, ParameterChannel.normalized((1, 2), output="z_Kr",
                                                            input="w_Kr")
    k = blocks.size
    return ScheduledController(rng.normal(size=(n, n)), rng.normal(size=(n, ny + k)),
                               rng.normal(size=(nu + k, n)),
                               0.3 * rng.normal(size=(nu + k, ny + k)),
                               ny, nu, blocks)


def test_ports(controller):
    block = LftScheduledController(controller)
    assert [block.get_input_port(i).get_name() for i in range(block.num_input_ports())] == \
        ["y", "scheduling_parameter"]
    assert block.u_output.get_name() == "u" and block.u_output.size() == 2
    assert block.y_input.size() == 2 and block.scheduling_parameter_input.size() == 1
    assert block.CreateDefaultContext().num_continuous_states() == controller.n_states


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_output_and_derivatives_equal_eq10(seed):
    K = random_controller(seed)
    block = LftScheduledController(K)
    rng = np.random.default_rng(10 + seed)
    for _ in range(5):
        x, y, p = rng.normal(size=3), rng.normal(size=2), rng.uniform(-1, 1, size=2)
        context = block.CreateDefaultContext()
        context.SetContinuousState(x)
        block.y_input.FixValue(context, y)
        block.scheduling_parameter_input.FixValue(context, p)
        frozen = K.frozen(p)
        np.testing.assert_allclose(block.u_output.Eval(context), frozen.C @ x + frozen.D @ y,
                                   rtol=1e-12, atol=1e-12)
        derivatives = block.EvalTimeDerivatives(context).CopyToVector()
        np.testing.assert_allclose(derivatives, frozen.A @ x + frozen.B @ y, rtol=1e-12,
                                   atol=1e-12)


def test_linearize_at_frozen_r_gives_the_frozen_controller(controller):
    block = LftScheduledController(controller)
    r = 0.4
    context = block.CreateDefaultContext()
    block.y_input.FixValue(context, np.zeros(2))
    block.scheduling_parameter_input.FixValue(context, [r])
    lin = Linearize(block, context)
    frozen = controller.frozen(r)
    np.testing.assert_allclose(lin.A(), frozen.A, atol=1e-10)
    np.testing.assert_allclose(lin.B()[:, :2], frozen.B, atol=1e-10)
    np.testing.assert_allclose(lin.D()[:, :2], frozen.D, atol=1e-10)


def test_autodiff_conversion_gives_the_frozen_controller_jacobians(controller):
    """The AutoDiffXd copy at (x_K, y, r): the gradients of u and of ẋ_K with respect to x_K
    and y are the frozen matrices of eq. (10), and with respect to r the central difference
    of F_l(K, r) (an independent computation of the scheduling's effect)."""
    block = LftScheduledController(controller).ToAutoDiffXd()
    rng = np.random.default_rng(7)
    n = controller.n_states
    x, y, r = rng.normal(size=n), rng.normal(size=2), 0.3
    seeds = np.eye(n + 3)
    context = block.CreateDefaultContext()
    context.SetContinuousState([AutoDiffXd(x[i], seeds[i]) for i in range(n)])
    block.get_input_port(0).FixValue(context, [AutoDiffXd(y[i], seeds[n + i]) for i in range(2)])
    block.get_input_port(1).FixValue(context, [AutoDiffXd(r, seeds[n + 2])])
    u = block.get_output_port(0).Eval(context)
    xdot = block.EvalTimeDerivatives(context).CopyToVector()
    du = np.array([v.derivatives() for v in u])
    dx = np.array([v.derivatives() for v in xdot])
    frozen = controller.frozen(r)
    np.testing.assert_allclose(du[:, :n], frozen.C, atol=1e-10)
    np.testing.assert_allclose(du[:, n:n + 2], frozen.D, atol=1e-10)
    np.testing.assert_allclose(dx[:, :n], frozen.A, atol=1e-10)
    np.testing.assert_allclose(dx[:, n:n + 2], frozen.B, atol=1e-10)
    step = 1e-6  # central difference: truncation ~ step² |d³/dr³| ~ 1e-11 here
    plus, minus = controller.frozen(r + step), controller.frozen(r - step)
    du_dr = ((plus.C - minus.C) @ x + (plus.D - minus.D) @ y) / (2 * step)
    np.testing.assert_allclose(du[:, n + 2], du_dr, rtol=1e-6, atol=1e-6)


def test_symbolic_conversion_evaluates_to_the_float_block(controller):
    """The symbolic copy's output, with the variables substituted, equals the float block's."""
    block = LftScheduledController(controller)
    symbolic = block.ToSymbolic()
    n = controller.n_states
    x_vars = [Variable(f"x{i}") for i in range(n)]
    y_vars, r_var = [Variable("y0"), Variable("y1")], Variable("r")
    context = symbolic.CreateDefaultContext()
    context.SetContinuousState(x_vars)
    symbolic.get_input_port(0).FixValue(context, y_vars)
    symbolic.get_input_port(1).FixValue(context, [r_var])
    expressions = symbolic.get_output_port(0).Eval(context)
    x, y, r = np.linspace(-1.0, 1.0, n), np.array([0.2, -0.4]), -0.6
    env = {**dict(zip(x_vars, x, strict=True)), **dict(zip(y_vars, y, strict=True)), r_var: r}
    values = np.array([e.Evaluate(env) for e in expressions])
    float_context = block.CreateDefaultContext()
    float_context.SetContinuousState(x)
    block.y_input.FixValue(float_context, y)
    block.scheduling_parameter_input.FixValue(float_context, [r])
    np.testing.assert_allclose(values, block.u_output.Eval(float_context), rtol=1e-10,
                               atol=1e-10)


def test_rejects_a_non_scheduled_controller():
    with pytest.raises(TypeError, match="must be a ScheduledController; got ndarray"):
        LftScheduledController(np.eye(2))


def ranged_controller() -> ScheduledController:
    """A random controller scheduled on g/l ∈ [10, 30] 1/s² and m ∈ [0.5, 0.6] kg (raw)."""
    K = random_controller(3)
    channel = ParameterChannel({"g_over_l": (10.0, 30.0), "m": (0.5, 0.6)}, (1, 2),
                               output="z_Kr", input="w_Kr")
    return ScheduledController(K.AK, K.BK, K.CK, K.DK, K.n_y, K.n_u, channel)


def evaluate(block, p, x=(0.3, -0.2, 0.1), y=(0.5, -1.0)):
    context = block.CreateDefaultContext()
    context.SetContinuousState(x)
    block.y_input.FixValue(context, y)
    block.scheduling_parameter_input.FixValue(context, p)
    return block.u_output.Eval(context), block.EvalTimeDerivatives(context).CopyToVector()


def test_the_block_takes_the_raw_parameters():
    """u and ẋ_K at raw (g/l, m) equal eq. (10) at the normalized δ = ((p - c)/h)."""
    K = ranged_controller()
    block = LftScheduledController(K)
    x, y = np.array([0.3, -0.2, 0.1]), np.array([0.5, -1.0])
    for p in ([10.0, 0.5], [17.0, 0.58], [30.0, 0.6]):
        frozen = K.frozen({"g_over_l": p[0], "m": p[1]})
        u, xdot = evaluate(block, p)
        np.testing.assert_allclose(u, frozen.C @ x + frozen.D @ y, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(xdot, frozen.A @ x + frozen.B @ y, rtol=1e-12, atol=1e-12)


def test_a_value_outside_the_range_raises_at_evaluation():
    block = LftScheduledController(ranged_controller())
    with pytest.raises(ValueError, match=r"parameter 'g_over_l' = 31\.5 is outside its declared "
                                         r"range \[10\.0, 30\.0\].*out_of_range='saturate'"):
        evaluate(block, [31.5, 0.55])
    autodiff = LftScheduledController(ranged_controller()).ToAutoDiffXd()
    context = autodiff.CreateDefaultContext()
    autodiff.get_input_port(0).FixValue(context, [AutoDiffXd(0.0), AutoDiffXd(0.0)])
    autodiff.get_input_port(1).FixValue(context, [AutoDiffXd(20.0), AutoDiffXd(0.4)])
    with pytest.raises(ValueError, match=r"parameter 'm' = 0\.4 is outside"):
        autodiff.get_output_port(0).Eval(context)


def test_saturation_clips_to_the_range():
    K = ranged_controller()
    block = LftScheduledController(K, out_of_range="saturate")
    assert block.out_of_range == "saturate"
    clipped, _ = evaluate(block, [45.0, 0.1])
    at_bounds, _ = evaluate(LftScheduledController(K), [30.0, 0.5])
    np.testing.assert_allclose(clipped, at_bounds, rtol=1e-12, atol=1e-12)
    inside, _ = evaluate(block, [12.0, 0.55])
    np.testing.assert_allclose(inside, evaluate(LftScheduledController(K), [12.0, 0.55])[0])
    assert block.ToAutoDiffXd().out_of_range == "saturate"


def test_rejects_an_unknown_range_policy():
    with pytest.raises(ValueError, match=r"out_of_range must be one of \('raise', 'saturate'\); "
                                         r"got 'clip'"):
        LftScheduledController(ranged_controller(), out_of_range="clip")


@pytest.mark.parametrize("policy", ["raise", "saturate"])
def test_a_nan_measurement_is_refused_whatever_the_policy(policy):
    block = LftScheduledController(ranged_controller(), out_of_range=policy)
    with pytest.raises(ValueError, match=r"'g_over_l' = nan is outside its declared range"):
        evaluate(block, [float("nan"), 0.55])

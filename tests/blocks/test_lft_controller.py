"""The LftScheduledController Drake block: ports, eq. (10) at frozen p, scalar conversion."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.primitives import Linearize

from hinfblocks.blocks.lft_controller import LftScheduledController
from hinfblocks.synthesis.lpv.scheduled import ParameterBlocks, ScheduledController
from hinfblocks.synthesis.lpv.synthesis import lft_synthesis
from hinfblocks.synthesis.models.arm.plant import arm_generalized_plant


@pytest.fixture(scope="module")
def controller():
    return lft_synthesis(arm_generalized_plant(), (2,), backoff=1.1).controller


def random_controller(seed: int) -> ScheduledController:
    rng = np.random.default_rng(seed)
    n, ny, nu, blocks = 3, 2, 1, ParameterBlocks((1, 2))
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


def test_scalar_conversion(controller):
    block = LftScheduledController(controller)
    for converted in (block.ToAutoDiffXd(), block.ToSymbolic()):
        context = converted.CreateDefaultContext()
        converted.get_input_port(0).FixValue(context, np.zeros(2))
        converted.get_input_port(1).FixValue(context, [0.0])
        converted.get_output_port(0).Eval(context)


def test_rejects_a_non_scheduled_controller():
    with pytest.raises(TypeError, match="must be a ScheduledController; got ndarray"):
        LftScheduledController(np.eye(2))

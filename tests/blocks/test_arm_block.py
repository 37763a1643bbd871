"""TwoLinkDirectDriveArm: ports, derivatives against eq. (1), scalar conversion."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, InitializeAutoDiff
from pydrake.symbolic import Evaluate, Expression, Variable

from hinfblocks.blocks.arm import TwoLinkDirectDriveArm, TwoLinkDirectDriveArm_

A_, B_, C_ = 5.6794, 1.4730, 1.7985

#: Eq. (1) residuals combine a few products of O(10) numbers: rounding ~1e-14.
RESIDUAL_ATOL = 1e-12


def eq1_residual(x, u, xdot, a=A_, b=B_, c=C_):
    """M(θ) θ̈ + h − τ, written out from eq. (1) in this test."""
    d = x[1] - x[0]
    M = np.array([[a, b * np.cos(d)], [b * np.cos(d), c]])
    h = np.array([-b * x[3] ** 2 * np.sin(d), b * x[2] ** 2 * np.sin(d)])
    return M @ xdot[2:] + h - u


def test_ports_have_names_and_sizes():
    arm = TwoLinkDirectDriveArm()
    assert arm.num_input_ports() == 1 and arm.num_output_ports() == 3
    assert arm.GetInputPort("joint_torques").size() == 2
    sizes = {name: arm.GetOutputPort(name).size()
             for name in ("joint_angles", "joint_rates", "scheduling_parameter")}
    assert sizes == {"joint_angles": 2, "joint_rates": 2, "scheduling_parameter": 1}
    assert arm.joint_torques_input.get_name() == "joint_torques"
    assert arm.scheduling_parameter_output.get_name() == "scheduling_parameter"
    assert arm.num_continuous_states() == 4
    assert not arm.HasAnyDirectFeedthrough()


def test_derivatives_and_outputs_on_a_seeded_grid():
    arm = TwoLinkDirectDriveArm()
    context = arm.CreateDefaultContext()
    rng = np.random.default_rng(11)
    for _ in range(100):
        x = np.concatenate([rng.uniform(-np.pi, np.pi, 2), rng.uniform(-4, 4, 2)])
        u = rng.uniform(-15, 15, 2)
        context.SetContinuousState(x)
        arm.joint_torques_input.FixValue(context, u)
        xdot = arm.EvalTimeDerivatives(context).CopyToVector()
        np.testing.assert_array_equal(xdot[:2], x[2:])
        np.testing.assert_allclose(eq1_residual(x, u, xdot), 0, atol=RESIDUAL_ATOL)
        np.testing.assert_array_equal(arm.joint_angles_output.Eval(context), x[:2])
        np.testing.assert_array_equal(arm.joint_rates_output.Eval(context), x[2:])
        assert arm.scheduling_parameter_output.Eval(context)[0] == pytest.approx(
            np.cos(x[1] - x[0]), rel=0, abs=1e-15)


def test_custom_inertias_are_used_and_validated():
    arm = TwoLinkDirectDriveArm(a=2.0, b=-0.5, c=1.0)
    context = arm.CreateDefaultContext()
    x, u = np.array([0.3, 2.0, -1.0, 0.5]), np.array([0.7, -0.2])
    context.SetContinuousState(x)
    arm.joint_torques_input.FixValue(context, u)
    xdot = arm.EvalTimeDerivatives(context).CopyToVector()
    np.testing.assert_allclose(eq1_residual(x, u, xdot, 2.0, -0.5, 1.0), 0, atol=RESIDUAL_ATOL)
    with pytest.raises(ValueError, match="ac > b²"):
        TwoLinkDirectDriveArm(a=1.0, b=1.5, c=2.0)
    with pytest.raises(ValueError, match="a and c must be positive"):
        TwoLinkDirectDriveArm(a=-1.0)


def test_autodiff_conversion_gives_the_jacobian():
    arm = TwoLinkDirectDriveArm(a=4.0, b=1.0, c=2.0)
    arm_ad = arm.ToAutoDiffXd()
    assert isinstance(arm_ad, TwoLinkDirectDriveArm_[AutoDiffXd])
    assert arm_ad.parameters == arm.parameters
    assert arm_ad.GetInputPort("joint_torques").size() == 2
    x, u = np.array([0.4, -1.3, 0.7, -2.1]), np.array([1.5, -0.5])
    z = InitializeAutoDiff(np.concatenate([x, u]))
    context = arm_ad.CreateDefaultContext()
    context.SetContinuousState(z[:4])
    arm_ad.joint_torques_input.FixValue(context, z[4:])
    xdot = arm_ad.EvalTimeDerivatives(context).CopyToVector()
    jac = np.array([v.derivatives() for v in xdot])
    step = 1e-6  # central differences: error ~ step² |f'''| + eps/step ~ 1e-10

    def f(zz):
        ctx = arm.CreateDefaultContext()
        ctx.SetContinuousState(zz[:4])
        arm.joint_torques_input.FixValue(ctx, zz[4:])
        return arm.EvalTimeDerivatives(ctx).CopyToVector()

    z0 = np.concatenate([x, u])
    fd = np.column_stack([(f(z0 + step * e) - f(z0 - step * e)) / (2 * step) for e in np.eye(6)])
    np.testing.assert_allclose(jac, fd, rtol=0, atol=1e-8)


def test_symbolic_conversion_evaluates_to_the_float_derivatives():
    arm = TwoLinkDirectDriveArm()
    arm_sym = arm.ToSymbolic()
    variables = [Variable(name) for name in ("t1", "t2", "w1", "w2", "u1", "u2")]
    context = arm_sym.CreateDefaultContext()
    context.SetContinuousState([Expression(v) for v in variables[:4]])
    arm_sym.joint_torques_input.FixValue(context, [Expression(v) for v in variables[4:]])
    xdot = arm_sym.EvalTimeDerivatives(context).CopyToVector()
    values = np.array([0.4, -1.3, 0.7, -2.1, 1.5, -0.5])
    env = dict(zip(variables, values, strict=True))
    numeric = Evaluate(xdot.reshape(-1, 1), env).ravel()
    float_context = arm.CreateDefaultContext()
    float_context.SetContinuousState(values[:4])
    arm.joint_torques_input.FixValue(float_context, values[4:])
    np.testing.assert_allclose(numeric, arm.EvalTimeDerivatives(float_context).CopyToVector(),
                               rtol=1e-14)

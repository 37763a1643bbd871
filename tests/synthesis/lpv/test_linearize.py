"""CasADi linearization along equilibrium families, against Drake's Linearize and closed forms."""

import casadi as ca
import numpy as np
import pytest
from pydrake.systems.primitives import Linearize

from hinfblocks.blocks.arm import TwoLinkDirectDriveArm
from hinfblocks.synthesis.lpv.linearize import (
    LPVModel,
    SchedulingParameter,
    SymbolicModel,
    linearize_family,
)
from hinfblocks.synthesis.models.arm.model import ArmParameters
from hinfblocks.synthesis.models.arm.plant import arm_lpv, arm_symbolic_model

#: CasADi's symbolic Jacobian and Drake's AutoDiffXd are both exact derivatives;
#: they differ only by rounding in a few operations on O(1) entries.
JACOBIAN_ATOL = 1e-13

ANGLES = {"theta1": (-np.pi, np.pi), "theta2": (-np.pi, np.pi)}


def drake_linearization(arm, theta, output_name):
    context = arm.CreateDefaultContext()
    context.SetContinuousState(np.r_[theta, 0.0, 0.0])
    arm.joint_torques_input.FixValue(context, [0.0, 0.0])
    return Linearize(arm, context, input_port_index=arm.joint_torques_input.get_index(),
                     output_port_index=arm.GetOutputPort(output_name).get_index())


def angle_family_lpv(params):
    model = arm_symbolic_model(params, parameters=ANGLES, scheduling_output=True)
    return linearize_family(model, lambda p: ca.vertcat(p["theta1"], p["theta2"], 0, 0),
                            lambda p: ca.vertcat(0, 0))


@pytest.mark.parametrize("params", [ArmParameters(), ArmParameters(a=2.0, b=-0.5, c=1.0)])
def test_casadi_jacobians_equal_drake_linearize_at_seeded_equilibria(params):
    arm = TwoLinkDirectDriveArm(params.a, params.b, params.c)
    lpv = angle_family_lpv(params)
    rng = np.random.default_rng(7)
    outputs = {"joint_angles": slice(0, 2), "joint_rates": slice(2, 4),
               "scheduling_parameter": slice(4, 5)}
    for theta in rng.uniform(-np.pi, np.pi, (6, 2)):
        m = lpv.matrices(theta1=theta[0], theta2=theta[1])
        for name, rows in outputs.items():
            drake = drake_linearization(arm, theta, name)
            np.testing.assert_allclose(m["A"], drake.A(), rtol=0, atol=JACOBIAN_ATOL)
            np.testing.assert_allclose(m["B"], drake.B(), rtol=0, atol=JACOBIAN_ATOL)
            np.testing.assert_allclose(m["C"][rows], drake.C(), rtol=0, atol=JACOBIAN_ATOL)
            np.testing.assert_allclose(m["D"][rows], drake.D(), rtol=0, atol=JACOBIAN_ATOL)
        # closed form of eq. (2): A = [0 I; 0 0], B = [0; M(r)^-1], dr/dθ = [sin, -sin](θ2-θ1)
        r, s = np.cos(theta[1] - theta[0]), np.sin(theta[1] - theta[0])
        M = np.array([[params.a, params.b * r], [params.b * r, params.c]])
        np.testing.assert_allclose(m["B"][2:], np.linalg.inv(M), rtol=1e-13)
        np.testing.assert_allclose(m["C"][4], [s, -s, 0, 0], rtol=0, atol=1e-15)


def test_exact_lpv_in_r_equals_drake_linearize_on_the_papers_family():
    arm = TwoLinkDirectDriveArm()
    lpv = arm_lpv(exact=True)
    assert lpv.parameter_names == ["r"]
    for r in [-1.0, -0.6, 0.0, 0.35, 0.9, 1.0]:
        drake = drake_linearization(arm, [0.0, -np.arccos(r)], "joint_angles")
        m = lpv.matrices(r=r)
        np.testing.assert_allclose(m["A"], drake.A(), rtol=0, atol=JACOBIAN_ATOL)
        np.testing.assert_allclose(m["B"], drake.B(), rtol=0, atol=JACOBIAN_ATOL)
        np.testing.assert_array_equal(m["C"], np.eye(4))


def test_parameter_in_the_model_and_the_family():
    # xdot = -p x³ + u at x_e = p, u_e = p⁴: A = -3 p³, B = 1, y = x² gives C = 2p.
    model = SymbolicModel.from_function(lambda x, u, p: -p["p"] * x**3 + u, 1, 1,
                                        {"p": (0.5, 2.0)}, output=lambda x, u, p: x**2)
    lpv = linearize_family(model, lambda p: p["p"], lambda p: p["p"] ** 4)
    for p in [0.5, 1.1, 2.0]:
        sys = lpv.evaluate(p=p)
        np.testing.assert_allclose([sys.A[0, 0], sys.B[0, 0], sys.C[0, 0], sys.D[0, 0]],
                                   [-3 * p**3, 1.0, 2 * p, 0.0], rtol=1e-15)


def test_a_family_that_is_not_an_equilibrium_is_rejected():
    model = arm_symbolic_model()
    with pytest.raises(ValueError, match=r"not an equilibrium at \{'r': -1.0\}"):
        linearize_family(model, lambda p: ca.vertcat(0, -ca.acos(p["r"]), 0, 0),
                         lambda p: ca.vertcat(1.0, 0))
    with pytest.raises(ValueError, match="must give x_e of shape"):
        linearize_family(model, lambda p: ca.vertcat(0, 0), lambda p: ca.vertcat(0, 0))


@pytest.mark.parametrize(
    ("values", "match"),
    [({"r": 1.5}, r"parameter 'r' = 1.5 is outside its range \[-1.0, 1.0\]"),
     ({"r": -1.0000001}, "outside its range"),
     ({"s": 0.2}, r"unknown scheduling parameter\(s\) \['s'\]; the parameters are \['r'\]"),
     ({"r": 0.1, "theta": 0.2}, r"unknown scheduling parameter\(s\) \['theta'\]"),
     ({}, r"missing value\(s\) for scheduling parameter\(s\) \['r'\]")],
)
def test_bad_parameter_values_are_named(values, match):
    lpv = arm_lpv(exact=True)
    with pytest.raises(ValueError, match=match):
        lpv.evaluate(values)


def test_bad_parameter_declarations():
    with pytest.raises(ValueError, match="parameter 'r' needs a finite range"):
        SchedulingParameter("r", 1.0, -1.0)
    with pytest.raises(ValueError, match="must be an identifier"):
        SchedulingParameter("2r", -1.0, 1.0)
    with pytest.raises(ValueError, match="dynamics must return 2 derivatives"):
        SymbolicModel.from_function(lambda x, u, p: x[0], 2, 1)
    with pytest.raises(ValueError, match="names must be unique"):
        LPVModel.from_expressions([SchedulingParameter("r", 0, 1), SchedulingParameter("r", 0, 2)],
                                  lambda p: (0, 0, 0, 0))


def test_an_unknown_parameter_in_the_family_is_named():
    model = arm_symbolic_model()
    expected = r"unknown scheduling parameter 's'; the parameters are \['r'\]"
    with pytest.raises(KeyError, match=expected):
        linearize_family(model, lambda p: ca.vertcat(0, p["s"], 0, 0), lambda p: ca.vertcat(0, 0))

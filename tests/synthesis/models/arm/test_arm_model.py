"""The arm equations of eq. (1): parameter validation and one function for every scalar type."""

import casadi as ca
import numpy as np
import pydrake.math as drake_math
import pytest
from pydrake.autodiffutils import AutoDiffXd

from hinfblocks.synthesis.models.arm.model import (
    ArmParameters,
    approximation_relative_error,
    arm_dynamics,
    bias_terms,
    input_matrix,
    mass_matrix_coefficients,
)

PAPER = ArmParameters()

#: Eq. (1) residuals are sums of a few products of O(10) numbers: rounding ~1e-14.
RESIDUAL_ATOL = 1e-12


def eq1_residual(x, u, xdot, p=PAPER):
    """M(θ) θ̈ + h(θ, θ̇) − τ, typed in from eq. (1) independently of the module."""
    d = x[1] - x[0]
    M = np.array([[p.a, p.b * np.cos(d)], [p.b * np.cos(d), p.c]])
    h = np.array([-p.b * x[3] ** 2 * np.sin(d), p.b * x[2] ** 2 * np.sin(d)])
    return M @ xdot[2:] + h - u


def test_paper_defaults():
    """The inertias printed below eq. (1) of the paper."""
    assert (PAPER.a, PAPER.b, PAPER.c) == (5.6794, 1.4730, 1.7985)


@pytest.mark.parametrize("r", [1.0, -1.0])
def test_coupling_ratio_from_a_multibody_plant(r):
    """b²/(ac) is what the paper's det M ≈ ac neglects, measured on Drake's MultibodyPlant mass
    matrix at θ2 − θ1 = arccos r: 1 − det M / (M11 M22), and the relative error of the paper's
    B(r) (eq. 3) against the exact M(r)^-1."""
    from hinfblocks.blocks.arm_multibody import (
        absolute_mass_matrix,
        arm_multibody_plant,
        joint_state_from_absolute,
    )

    plant = arm_multibody_plant(PAPER)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, joint_state_from_absolute([0.3, 0.3 + np.arccos(r), 0, 0])[:2])
    M = absolute_mass_matrix(plant.CalcMassMatrix(context))
    # The mass matrix's condition number is below 5 here: entries are accurate to ~1e-15.
    assert PAPER.coupling_ratio == pytest.approx(1 - np.linalg.det(M) / (M[0, 0] * M[1, 1]),
                                                 rel=1e-12)
    exact = np.linalg.inv(M)
    error = np.linalg.norm(input_matrix(r, PAPER, exact=False) - exact, 2)
    assert PAPER.coupling_ratio == pytest.approx(error / np.linalg.norm(exact, 2), rel=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"a": 1.0, "b": 1.0, "c": 1.0}, r"ac > b².*a·c = 1 <= b² = 1"),
     ({"a": 1.0, "b": 2.0, "c": 1.0}, r"ac > b²"),
     ({"a": -1.0}, "a and c must be positive"),
     ({"c": 0.0}, "a and c must be positive"),
     ({"b": float("nan")}, "parameter b must be finite"),
     ({"a": float("inf")}, "parameter a must be finite")],
)
def test_bad_parameters_are_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ArmParameters(**kwargs)


def test_non_numeric_parameter_is_rejected():
    with pytest.raises(TypeError, match="parameter c must be a real number"):
        ArmParameters(c="1.8")


def test_dynamics_satisfy_eq1_on_a_seeded_grid():
    rng = np.random.default_rng(1)
    for _ in range(200):
        x = np.concatenate([rng.uniform(-np.pi, np.pi, 2), rng.uniform(-5, 5, 2)])
        u = rng.uniform(-20, 20, 2)
        xdot = arm_dynamics(x, u, PAPER)
        np.testing.assert_allclose(xdot[:2], x[2:], rtol=0, atol=0)
        np.testing.assert_allclose(eq1_residual(x, u, xdot), 0, atol=RESIDUAL_ATOL)


def test_numpy_broadcasts_over_a_batch():
    rng = np.random.default_rng(2)
    X, U = rng.uniform(-3, 3, (4, 50)), rng.uniform(-3, 3, (2, 50))
    batch = arm_dynamics(X, U, PAPER)
    assert batch.shape == (4, 50)
    for j in range(50):
        np.testing.assert_allclose(batch[:, j], arm_dynamics(X[:, j], U[:, j], PAPER), rtol=1e-15)


def test_casadi_and_drake_scalars_give_the_same_numbers():
    x, u = np.array([0.4, -1.3, 0.7, -2.1]), np.array([1.5, -0.5])
    expected = arm_dynamics(x, u, PAPER)
    xs, us = ca.SX.sym("x", 4), ca.SX.sym("u", 2)
    f = ca.Function("f", [xs, us], [arm_dynamics(xs, us, PAPER, m=ca)])
    np.testing.assert_allclose(np.array(f(x, u)).ravel(), expected, rtol=1e-14)
    np.testing.assert_allclose(arm_dynamics(x, u, PAPER, m=drake_math).astype(float), expected,
                               rtol=1e-15)


def test_autodiff_gradient_matches_central_differences():
    x, u = np.array([0.4, -1.3, 0.7, -2.1]), np.array([1.5, -0.5])
    x_ad = [AutoDiffXd(x[i], np.eye(6)[i]) for i in range(4)]
    u_ad = [AutoDiffXd(u[i], np.eye(6)[4 + i]) for i in range(2)]
    jac = np.array([v.derivatives() for v in arm_dynamics(x_ad, u_ad, PAPER, m=drake_math)])
    step = 1e-6  # central differences: truncation ~step² · |f'''| ~ 1e-11, rounding ~eps/step
    z = np.concatenate([x, u])
    fd = np.column_stack([
        (arm_dynamics((z + step * e)[:4], (z + step * e)[4:], PAPER)
         - arm_dynamics((z - step * e)[:4], (z - step * e)[4:], PAPER)) / (2 * step)
        for e in np.eye(6)])
    np.testing.assert_allclose(jac, fd, rtol=0, atol=1e-8)


def test_mass_matrix_coefficients_and_input_matrices():
    M0, M1 = mass_matrix_coefficients(PAPER)
    np.testing.assert_array_equal(M0, np.diag([PAPER.a, PAPER.c]))
    np.testing.assert_array_equal(M1, [[0, PAPER.b], [PAPER.b, 0]])
    for r in np.linspace(-1, 1, 9):
        exact = input_matrix(r, PAPER, exact=True)
        np.testing.assert_allclose(exact, np.linalg.inv(M0 + r * M1), rtol=1e-14)
        approx = input_matrix(r, PAPER, exact=False)
        # eq. (3): B = [1/a, -b r/(ac); -b r/(ac), 1/c]
        np.testing.assert_allclose(
            approx, [[1 / PAPER.a, -PAPER.b * r / (PAPER.a * PAPER.c)],
                     [-PAPER.b * r / (PAPER.a * PAPER.c), 1 / PAPER.c]], rtol=1e-15)
        ratio = np.linalg.norm(approx - exact, 2) / np.linalg.norm(exact, 2)
        assert ratio == pytest.approx(approximation_relative_error(r, PAPER), rel=1e-9, abs=1e-15)


def test_bias_terms_vanish_at_rest_and_match_eq1():
    x = np.array([0.2, 1.1, 0.0, 0.0])
    np.testing.assert_array_equal(bias_terms(x, PAPER), [0.0, 0.0])
    x = np.array([0.2, 1.1, 2.0, -3.0])
    s = np.sin(0.9)
    np.testing.assert_allclose(bias_terms(x, PAPER), [-PAPER.b * 9 * s, PAPER.b * 4 * s],
                               rtol=1e-15)

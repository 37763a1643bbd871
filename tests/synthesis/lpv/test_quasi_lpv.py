"""Declared scheduling variables, quasi-LPV factorizations and their measured error, on the
two-link arm of Yu & Chen (2002) against closed forms of eq. (1), and on a gravity pendulum."""

import json

import casadi as ca
import numpy as np
import pytest

from hinfblocks.synthesis.lpv.linearize import SymbolicModel
from hinfblocks.synthesis.lpv.quasi_lpv import (
    OperatingBox,
    QuasiLPVModel,
    SchedulingVariable,
    jacobian_lpv_error,
    quasi_lpv_factorization,
)
from hinfblocks.synthesis.models.arm.model import ArmParameters, bias_terms
from hinfblocks.synthesis.models.arm.plant import arm_symbolic_model

#: An exact factorization reproduces f up to a few solves with E(r) (condition number below 3
#: here, since E(c)^{-1}E(r) = I + r M0^{-1}M1 and |b|/sqrt(ac) = 0.46) on ẋ of size ~3:
#: measured 1.9e-15 relative (arm) and 1.7e-15 (pendulum); 1e-13 leaves a factor 50.
EXACT_RTOL = 1e-13

#: Closed-form coefficients are compared entrywise; fitted ones carry rounding of the least
#: squares (~1e-15 relative to entries of size ~1).
COEFFICIENT_ATOL = 1e-12

PARAMS = ArmParameters()
M0 = np.diag([PARAMS.a, PARAMS.c])
M1 = np.array([[0.0, PARAMS.b], [PARAMS.b, 0.0]])

#: |θ̇ᵢ| ≤ 2 rad/s, any angles, |τᵢ| ≤ 5 N·m: velocity terms b θ̇² up to 5.9 N·m, as large
#: as the torques.
BOX = OperatingBox([(-np.pi, np.pi)] * 2 + [(-2.0, 2.0)] * 2, [(-5.0, 5.0)] * 2)


def _angle(x):
    return x[1] - x[0]


R = SchedulingVariable("r", lambda x: ca.cos(_angle(x)), -1.0, 1.0)
S1 = SchedulingVariable("s1", lambda x: ca.sin(_angle(x)) * x[2], -2.0, 2.0)
S2 = SchedulingVariable("s2", lambda x: ca.sin(_angle(x)) * x[3], -2.0, 2.0)


@pytest.fixture(scope="module")
def arm():
    return arm_symbolic_model(PARAMS)


@pytest.fixture(scope="module")
def exact_fit(arm):
    return quasi_lpv_factorization(arm, [R, S1, S2], BOX)


@pytest.fixture(scope="module")
def r_only_fit(arm):
    return quasi_lpv_factorization(arm, [R], BOX, offset=False)


def _jacobian_error(arm, box, variables=(R, S1, S2)):
    return jacobian_lpv_error(arm, lambda p: ca.vertcat(0, -ca.acos(p["r"]), 0, 0),
                              lambda p: ca.vertcat(0, 0), list(variables), box)


def _closed_form(r, s1, s2):
    """Eq. (1) as M(r) θ̈ = τ - h, h = b [[0, -s2], [s1, 0]] θ̇: the exact factorization."""
    coriolis = PARAMS.b * np.array([[0.0, -s2], [s1, 0.0]])
    M = M0 + r * M1
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 2)), -np.linalg.solve(M, coriolis)]])
    B = np.vstack([np.zeros((2, 2)), np.linalg.inv(M)])
    return np.block([[A, B], [np.eye(4), np.zeros((4, 2))]])


def test_arm_in_r_s1_s2_factorizes_exactly_with_the_mass_matrix_as_descriptor(exact_fit):
    fit = exact_fit
    assert fit.error.max_relative < EXACT_RTOL and fit.output_error.max_relative < EXACT_RTOL
    assert not fit.refined and fit.free_columns == (2, 3)
    # one direction undetermined: s1·θ̇2 = s2·θ̇1 = sin(θ2-θ1) θ̇1 θ̇2 identically
    assert fit.undetermined == 1
    quasi = fit.quasi_lpv
    assert quasi.descriptor_certified  # |r| ‖M0⁻¹M1‖ = b/c = 0.82 < 1
    rng = np.random.default_rng(3)
    for r, s1, s2 in zip(rng.uniform(-1, 1, 4), rng.uniform(-2, 2, 4), rng.uniform(-2, 2, 4),
                         strict=True):
        m = quasi.matrices(r=r, s1=s1, s2=s2)
        # normalization E(c) = I at the center r = s = 0: E = blkdiag(I, M0⁻¹ M(r))
        expected_E = np.block([[np.eye(2), np.zeros((2, 2))],
                               [np.zeros((2, 2)), np.linalg.solve(M0, M0 + r * M1)]])
        coriolis = PARAMS.b * np.array([[0.0, -s2], [s1, 0.0]])
        np.testing.assert_allclose(m["E"], expected_E, atol=COEFFICIENT_ATOL)
        np.testing.assert_allclose(m["A"][2:, 2:], -np.linalg.solve(M0, coriolis),
                                   atol=COEFFICIENT_ATOL)
        np.testing.assert_allclose(m["B"][2:], np.linalg.inv(M0), atol=COEFFICIENT_ATOL)
        np.testing.assert_array_equal(m["c"], 0.0)
        np.testing.assert_allclose(quasi.system_matrix(r=r, s1=s1, s2=s2),
                                   _closed_form(r, s1, s2), atol=COEFFICIENT_ATOL)
    data = json.loads(json.dumps(fit.to_dict(), allow_nan=False))
    assert data["quasi_lpv"]["variables"][1] == {"name": "s1", "lower": -2.0, "upper": 2.0}
    assert "quasi-LPV in (r, s1, s2)" in fit.summary()


def test_arm_lft_has_repetitions_2_1_1_and_carries_the_declared_ranges(exact_fit):
    quasi = exact_fit.quasi_lpv
    lft = quasi.lft()
    # k_r = rank M1 = 2 (det M(r) = ac - b²r² has degree 2); each s_j one Coriolis entry
    assert lft.repetitions == {"r": 2, "s1": 1, "s2": 1}
    assert lft.channel().ranges == {"r": (-1.0, 1.0), "s1": (-2.0, 2.0), "s2": (-2.0, 2.0)}
    lpv = quasi.lpv()
    for values in [{"r": -1.0, "s1": 2.0, "s2": -2.0}, {"r": 0.3, "s1": -0.7, "s2": 1.1}]:
        expected = _closed_form(**values)
        np.testing.assert_allclose(lft.evaluate(values), expected, atol=COEFFICIENT_ATOL)
        np.testing.assert_allclose(lpv.system_matrix(values), expected, atol=COEFFICIENT_ATOL)


def test_hand_written_arm_factorization_measures_exact_and_gives_the_same_lft(arm):
    lower = np.zeros((4, 4))
    coriolis_s1, coriolis_s2 = lower.copy(), lower.copy()
    coriolis_s1[3, 2], coriolis_s2[2, 3] = -PARAMS.b, PARAMS.b  # A = -[0 0; 0 b K(s)]
    E_r = np.zeros((4, 4))
    E_r[2:, 2:] = M1
    quasi = QuasiLPVModel.from_affine(
        [R, S1, S2], (np.diag([1.0, 1.0, PARAMS.a, PARAMS.c]), {"r": E_r}),
        (np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 4))]]),
         {"s1": coriolis_s1, "s2": coriolis_s2}), np.vstack([np.zeros((2, 2)), np.eye(2)]))
    error, output_error = quasi.approximation_errors(arm, BOX)
    assert error.max_relative < EXACT_RTOL and output_error.max_absolute == 0.0
    x = np.array([0.4, -1.1, 1.5, -0.8])
    assert quasi.scheduling(x) == pytest.approx(
        {"r": np.cos(-1.5), "s1": np.sin(-1.5) * 1.5, "s2": np.sin(-1.5) * -0.8}, rel=1e-15)
    xdot, _ = quasi.predict(x[None], np.array([[1.0, -2.0]]))
    np.testing.assert_allclose(xdot[0], np.array(ca.evalf(ca.substitute(
        arm.xdot, ca.vertcat(arm.states, arm.inputs), ca.DM([*x, 1.0, -2.0])))).ravel(),
        rtol=1e-14)
    assert quasi.lft().repetitions == {"r": 2, "s1": 1, "s2": 1}


def test_arm_in_r_alone_misses_the_velocity_terms_where_the_velocity_is_large(arm, r_only_fit):
    fit = r_only_fit
    assert fit.refined  # the linear fit is biased by the missing terms, so it is refined
    # O(1) relative error (measured max 1.53, RMS 0.44), the worst sample moving fast
    assert fit.error.max_relative > 1.0 and fit.error.rms_relative > 0.3
    assert max(abs(v) for v in fit.error.worst_state[2:]) > 1.5
    assert max(fit.error.component_max_absolute[:2]) < EXACT_RTOL  # kinematic rows exact
    # the best r-only factorization is about the Jacobian LPV: both miss M⁻¹h (RMS 1.16 rad/s²)
    jacobian = _jacobian_error(arm, BOX, [R])
    assert 0.9 < fit.error.rms_absolute / jacobian.rms_absolute < 1.1
    # velocity-dominated samples: b θ̇² ≥ 3.3 N·m against |τ| ≤ 0.1 N·m
    fast = OperatingBox([(-np.pi, np.pi)] * 2 + [(1.5, 2.0)] * 2, [(-0.1, 0.1)] * 2)
    error, _ = fit.quasi_lpv.approximation_errors(arm, fast, samples=200)
    assert error.rms_relative > 0.3
    assert fit.quasi_lpv.lft().repetitions == {"r": 2}


def test_arm_without_descriptor_misses_the_rational_inverse_of_the_mass_matrix(arm):
    # E = I: M(r)⁻¹ (denominator ac - b²r²) fitted affine in r, as in the paper's eq. (3)
    # whose relative error is b²r²/(ac) ≤ 0.21; here max 0.27, RMS 0.10 (velocity terms too)
    fit = quasi_lpv_factorization(arm, [R, S1, S2], BOX, descriptor=(), offset=False)
    E0, E = fit.quasi_lpv.affine("E")
    np.testing.assert_array_equal(E0, np.eye(4))
    assert all(not np.any(Ei) for Ei in E.values())
    assert fit.refined and 0.05 < fit.error.rms_relative < 0.2 < fit.error.max_relative < 0.5


def _velocity_term(X):
    """‖M(r)⁻¹ h(x)‖ per sample: what the Jacobian LPV along (θ_e, 0) leaves out."""
    result = []
    for x in X:
        r = np.cos(x[1] - x[0])
        result.append(np.linalg.norm(np.linalg.solve(M0 + r * M1, bias_terms(x, PARAMS))))
    return np.array(result)


def test_jacobian_lpv_error_is_the_velocity_term_in_closed_form(arm):
    error = _jacobian_error(arm, BOX)
    X, U = BOX.validation_samples(error.samples, error.seed)
    expected = _velocity_term(X)
    assert error.max_absolute == pytest.approx(expected.max(), rel=1e-12)
    assert error.rms_absolute == pytest.approx(np.sqrt(np.mean(expected**2)), rel=1e-12)
    sizes = np.linalg.norm(np.array([np.r_[x[2:], np.linalg.solve(
        M0 + np.cos(x[1] - x[0]) * M1, u - bias_terms(x, PARAMS))] for x, u in zip(
        X, U, strict=True)]), axis=1)
    worst = int(np.argmax(expected / sizes))
    assert error.worst_state == pytest.approx(tuple(X[worst]), abs=0)
    # zero at rest; the velocity box halved: b θ̇² divides the error by exactly 4
    rest = OperatingBox([(-np.pi, np.pi)] * 2 + [(0.0, 0.0)] * 2, [(-5.0, 5.0)] * 2)
    assert _jacobian_error(arm, rest).max_absolute < 1e-14
    half = OperatingBox([(-np.pi, np.pi)] * 2 + [(-1.0, 1.0)] * 2, [(-5.0, 5.0)] * 2)
    assert _jacobian_error(arm, half).max_absolute == pytest.approx(error.max_absolute / 4,
                                                                    rel=1e-12)


GRAVITY = 9.81  # g/l of the pendulum, 1/s²


@pytest.fixture(scope="module")
def pendulum():
    return SymbolicModel.from_function(
        lambda x, u, p: ca.vertcat(x[1], -GRAVITY * ca.cos(x[0]) - 0.1 * x[1] + u[0]), 2, 1)


COS = SchedulingVariable("c1", lambda x: ca.cos(x[0]), -1.0, 1.0)
PENDULUM_BOX = OperatingBox([(-np.pi, np.pi), (-3.0, 3.0)], [(-2.0, 2.0)])


def test_gravity_enters_as_an_offset_affine_in_the_variable(pendulum):
    fit = quasi_lpv_factorization(pendulum, [COS], PENDULUM_BOX)
    assert fit.error.max_relative < EXACT_RTOL
    c0, c = fit.quasi_lpv.affine("c")
    np.testing.assert_array_equal(c0, 0.0)
    np.testing.assert_allclose(c["c1"], [[0.0], [-GRAVITY]], atol=COEFFICIENT_ATOL)
    with pytest.raises(ValueError, match="pass offset=True"):
        fit.quasi_lpv.lft()
    lft = fit.quasi_lpv.lft(offset=True)  # columns [x, u, 1]
    assert lft.repetitions == {"c1": 1}
    np.testing.assert_allclose(lft.evaluate(c1=0.5)[1], [0.0, -0.1, 1.0, -0.5 * GRAVITY],
                               atol=COEFFICIENT_ATOL)
    without = quasi_lpv_factorization(pendulum, [COS], PENDULUM_BOX, offset=False)
    assert without.error.rms_relative > 0.5  # g cos q₁ is not linear in (x, u)


def test_bad_declarations_are_rejected_at_the_call(arm):
    with pytest.raises(ValueError, match="lower < upper"):
        SchedulingVariable("r", lambda x: x[0], 1.0, 1.0)
    with pytest.raises(ValueError, match="lower < upper"):
        SchedulingVariable("r", lambda x: x[0], 2.0, 1.0)
    with pytest.raises(TypeError, match="callable"):
        SchedulingVariable("r", 3.0, -1.0, 1.0)
    cases = [
        (SchedulingVariable("v", lambda x: x[:2], -1, 1), ValueError, "scalar function"),
        (SchedulingVariable("v", lambda x: x[0] * arm.inputs[0], -1, 1), ValueError,
         "state alone"),
        (SchedulingVariable("v", lambda x: 2.0, -1, 3), ValueError, "does not depend"),
        (SchedulingVariable("v", lambda x: "cos", -1, 1), TypeError, "CasADi scalar"),
        (SchedulingVariable("v", lambda x: x[2], -1, 1), ValueError,
         "outside its declared range"),
    ]
    for variable, kind, message in cases:
        with pytest.raises(kind, match=message):
            quasi_lpv_factorization(arm, [variable], BOX)
    with pytest.raises(ValueError, match=r"unknown scheduling variable\(s\) \['q'\]"):
        quasi_lpv_factorization(arm, [R], BOX, descriptor=["q"])
    with pytest.raises(ValueError, match="operating box has 2 state"):
        quasi_lpv_factorization(arm, [R], PENDULUM_BOX)
    with pytest.raises(TypeError, match="SymbolicModel"):
        quasi_lpv_factorization("arm", [R], BOX)
    with pytest.raises(ValueError, match="not among the declared variables"):
        _jacobian_error(arm, BOX, [S1])


def test_singular_descriptor_and_unknown_names_are_rejected():
    rho = SchedulingVariable("rho", lambda x: x[0], -2.0, 2.0)
    with pytest.raises(ValueError, match="singular on the declared box"):
        QuasiLPVModel.from_affine([rho], (np.eye(2), {"rho": np.diag([1.0, 0.0])}),
                                  np.zeros((2, 2)), np.ones((2, 1)))
    with pytest.raises(ValueError, match=r"unknown scheduling variable\(s\) \['q'\]"):
        QuasiLPVModel.from_affine([rho], np.eye(2), (np.zeros((2, 2)), {"q": np.eye(2)}),
                                  np.ones((2, 1)))
    quasi = QuasiLPVModel.from_affine([rho], np.eye(2), (np.zeros((2, 2)), {"rho": np.eye(2)}),
                                      np.ones((2, 1)))
    with pytest.raises(ValueError, match="unknown scheduling parameter"):
        quasi.matrices(q=1.0)
    with pytest.raises(ValueError, match="outside its range"):
        quasi.matrices(rho=3.0)

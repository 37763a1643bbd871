"""LFTs F_u(S, Δ): affine and rational constructions, minimal repetitions, the arm's two forms."""

import casadi as ca
import numpy as np
import pytest

from hinfblocks.synthesis.lpv.lft import (
    ParameterLFT,
    affine_lft,
    check_lft,
    column_factorization,
    descriptor_lft,
    lft_inverse,
    lft_sum,
    lpv_to_lft,
    reduce_lft,
)
from hinfblocks.synthesis.lpv.linearize import LPVModel
from hinfblocks.synthesis.models.arm.model import ArmParameters, input_matrix
from hinfblocks.synthesis.models.arm.plant import approximation_error, arm_lft, arm_lpv

#: LFT evaluation solves (I - S11 Δ) with condition number < 10 here: rounding ~1e-14.
ROUNDING = 1e-12

PARAMS = {"p": (-1.0, 1.0), "q": (0.0, 3.0)}


def low_rank(rng, shape, rank):
    return rng.standard_normal((shape[0], rank)) @ rng.standard_normal((rank, shape[1]))


def random_values(rng):
    return {"p": rng.uniform(-1, 1), "q": rng.uniform(0, 3)}


def fu(S11, S12, S21, S22, delta):
    """Eq. (6)'s convention, written out here: S22 + S21 Δ (I − S11 Δ)^{-1} S12."""
    return S22 + S21 @ delta @ np.linalg.inv(np.eye(len(delta)) - S11 @ delta) @ S12


def test_affine_lft_uses_the_ranks_and_reproduces_the_matrix():
    rng = np.random.default_rng(0)
    G0 = rng.standard_normal((5, 4))
    G = {"p": low_rank(rng, (5, 4), 1), "q": low_rank(rng, (5, 4), 3)}
    lft = affine_lft(G0, G, PARAMS)
    assert lft.repetitions == {"p": 1, "q": 3} and lft.delta_size == 4
    for _ in range(10):
        v = random_values(rng)
        np.testing.assert_allclose(lft.evaluate(v), G0 + v["p"] * G["p"] + v["q"] * G["q"],
                                   rtol=0, atol=ROUNDING)
        np.testing.assert_allclose(
            lft.evaluate(v), fu(lft.S11, lft.S12, lft.S21, lft.S22, lft.delta(v)),
            rtol=0, atol=ROUNDING)


def test_column_factorization_selects_the_nonzero_columns():
    G = np.zeros((4, 6))
    G[2, 4], G[3, 5], G[0, 4] = 2.0, -3.0, 1.0
    U, V = column_factorization(G)
    np.testing.assert_array_equal(U, G[:, [4, 5]])
    np.testing.assert_array_equal(V, np.eye(6)[[4, 5]])
    np.testing.assert_allclose(U @ V, G, rtol=0, atol=0)


def test_descriptor_lft_of_an_inverse_needs_rank_n1_repetitions():
    rng = np.random.default_rng(1)
    N0 = np.diag([3.0, 2.0, 4.0])
    N1 = {"p": low_rank(rng, (3, 3), 2) * 0.3}
    L, R = rng.standard_normal((5, 3)), rng.standard_normal((3, 4))
    G0 = rng.standard_normal((5, 4))
    Gp = {"q": low_rank(rng, (5, 4), 1)}
    lft = descriptor_lft((G0, Gp), L, (N0, N1), R, PARAMS)
    assert lft.repetitions == {"p": 2, "q": 1}
    for _ in range(10):
        v = random_values(rng)
        expected = G0 + v["q"] * Gp["q"] + L @ np.linalg.solve(N0 + v["p"] * N1["p"], R)
        np.testing.assert_allclose(lft.evaluate(v), expected, rtol=0, atol=ROUNDING)


def test_reduction_removes_duplicated_blocks_and_keeps_the_function():
    rng = np.random.default_rng(2)
    single = affine_lft(rng.standard_normal((4, 4)), {"p": low_rank(rng, (4, 4), 2)}, PARAMS)
    doubled = lft_sum(single, single)
    assert doubled.delta_size == 4
    reduced = reduce_lft(doubled)
    assert reduced.repetitions == {"p": 2, "q": 0}
    check_lft(reduced, lambda v: 2 * single.evaluate(v), samples=10)
    inverse = lft_inverse(single)
    assert reduce_lft(inverse).delta_size == 2
    check_lft(inverse, lambda v: np.linalg.inv(single.evaluate(v)), samples=10)


def test_check_lft_raises_on_a_wrong_reference():
    lft = affine_lft(np.eye(2), {"p": np.eye(2)}, PARAMS)
    with pytest.raises(ValueError, match="does not reproduce the reference"):
        check_lft(lft, lambda v: np.eye(2))


def test_non_affine_lpv_is_rejected_by_the_affine_path():
    lpv = LPVModel.from_expressions({"r": (-1.0, 1.0)},
                                    lambda p: (ca.vertcat(p["r"] ** 2), 1.0, 1.0, 0.0))
    with pytest.raises(ValueError, match="is it affine in the parameters"):
        lpv_to_lft(lpv)


def test_bad_lft_inputs_are_named():
    lft = affine_lft(np.eye(2), {"p": np.eye(2)}, PARAMS)
    with pytest.raises(ValueError, match=r"unknown scheduling parameter\(s\) \['x'\]"):
        lft.evaluate(p=0.1, q=1.0, x=2.0)
    with pytest.raises(ValueError, match=r"parameter 'q' = 4.0 is outside its range \[0.0, 3.0\]"):
        lft.evaluate(p=0.1, q=4.0)
    with pytest.raises(ValueError, match=r"unknown scheduling parameter\(s\) \['z'\]"):
        affine_lft(np.eye(2), {"z": np.eye(2)}, PARAMS)
    with pytest.raises(ValueError, match="square and invertible"):
        lft_inverse(affine_lft(np.zeros((2, 2)), {"p": np.eye(2)}, PARAMS))
    with pytest.raises(ValueError, match="S12 must have shape"):
        ParameterLFT(np.zeros((1, 1)), np.zeros((2, 2)), np.zeros((2, 1)), np.eye(2),
                     (("p", 1),), affine_lft(np.eye(2), {}, PARAMS).parameters)


@pytest.mark.parametrize("exact", [False, True])
def test_arm_lft_equals_its_lpv_at_random_r(exact):
    lft, lpv = arm_lft(exact), arm_lpv(exact)
    assert lft.blocks == (("r", 2),)
    rng = np.random.default_rng(3)
    params = ArmParameters()
    for r in np.concatenate([[-1.0, 1.0], rng.uniform(-1, 1, 20)]):
        np.testing.assert_allclose(lft.evaluate(r=r), lpv.system_matrix(r=r), rtol=0,
                                   atol=ROUNDING)
        np.testing.assert_allclose(lft.evaluate(r=r)[2:4, 4:], input_matrix(r, params, exact),
                                   rtol=0, atol=ROUNDING)


def test_exact_arm_lft_is_minimal():
    # The entries of M(r)^-1 share the denominator ac - b² r² of degree 2; an LFT in r I_k has
    # a denominator det(I - r S11) of degree <= k, so k = 2 is the least possible.
    lft = arm_lft(exact=True)
    assert reduce_lft(lft).delta_size == 2
    coefficients = np.poly(lft.S11)  # det(λI - S11) = λ² - b²/(ac): det(I - r S11) ∝ ac - b² r²
    p = ArmParameters()
    np.testing.assert_allclose(coefficients, [1.0, 0.0, -p.b**2 / (p.a * p.c)], atol=1e-15)


def test_approximation_error_is_b2_over_ac_at_r_plus_minus_one():
    result = approximation_error()
    p = ArmParameters()
    assert result["closed_form"] == pytest.approx(p.b**2 / (p.a * p.c), rel=1e-15)
    assert result["max_rel_error"] == pytest.approx(result["closed_form"], rel=1e-12)
    assert abs(result["argmax_r"]) == 1.0
    assert result["max_rel_error"] == pytest.approx(0.21242, abs=1e-5)  # b²/(ac) ≈ 21%
    # the paper's B is (1 - b² r²/ac) times the exact one at every r
    for r in np.linspace(-1, 1, 11):
        B_approx = arm_lft(False).evaluate(r=r)[2:4, 4:]
        B_exact = arm_lft(True).evaluate(r=r)[2:4, 4:]
        np.testing.assert_allclose(B_approx, (1 - p.b**2 * r**2 / (p.a * p.c)) * B_exact,
                                   rtol=1e-13, atol=1e-16)

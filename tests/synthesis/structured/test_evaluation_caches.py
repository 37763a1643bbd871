"""The evaluation path's caches and shortcuts give the numbers of the plain computation:
per-θ caches answer for their own θ (against a fresh loop or round), and the direct LAPACK
eigensolve and the Hamiltonian's assembly are bitwise SciPy's and np.block's."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from hinfblocks.synthesis.structured import static_gain
from hinfblocks.synthesis.structured.design import _structured_problem
from hinfblocks.synthesis.structured.exchange import FLAT_PRODUCT_MAX_ORDER, _Round, _rows_times
from hinfblocks.synthesis.structured.objective import LoopGoal, StructuredLoop, _eig
from hinfblocks.synthesis.structured.structures import Pid
from hinfblocks.synthesis.systems.lti import StateSpace
from hinfblocks.synthesis.systems.norms import _hamiltonian

from .test_structured_synthesis import _problem_2x2


def _pid_loop() -> StructuredLoop:
    """A 2-state plant with a tuned-τ PID (its Ω derivatives depend on θ) and two goals."""
    matrices = {"A": [[0.0, 1.0], [-2.0, -0.3]], "B1": [[0.0], [1.0]], "B2": [[0.0], [1.0]],
                "C1": [[1.0, 0.0], [0.0, 0.0]], "C2": [[1.0, 0.0]], "D11": [[0.0], [0.0]],
                "D12": [[0.0], [0.1]], "D21": [[0.01]]}
    goals = (LoopGoal(np.array([0, 1]), np.array([0])),
             LoopGoal(np.array([0]), np.array([0]), name="second"))
    return StructuredLoop(matrices, Pid(1), goals)


def test_goal_matrices_and_theta_rows_answer_for_the_theta_asked():
    # alternating θ on one loop against a fresh loop at each θ: the goal blocks of each goal
    # (not the other goal's) and the θ rows of the θ-dependent Ω derivatives
    loop = _pid_loop()
    a, b = np.array([1.0, 0.5, 0.2, -1.0]), np.array([2.0, 0.1, 0.4, -2.0])
    G = np.random.default_rng(0).standard_normal((3, *loop.structure.omega(a).shape))
    for theta in (a, b, a, b):
        fresh = _pid_loop()
        for goal, fresh_goal in zip(loop.goals, fresh.goals, strict=True):
            for got, want in zip(loop.goal_matrices_at(theta, goal),
                                 fresh._goal_parts(fresh.closed_at(theta)[1], fresh_goal),
                                 strict=True):
                np.testing.assert_array_equal(got, want)
        derivatives = fresh.structure.omega_derivatives(theta)
        np.testing.assert_array_equal(loop.theta_rows(theta, G),
                                      np.tensordot(G, derivatives, axes=([1, 2], [1, 2])))
    assert not np.array_equal(loop.structure.omega_derivatives(a),
                              loop.structure.omega_derivatives(b))  # the test can fail
    loop.clear_caches()
    assert loop._goal_cache == (None, {}) and loop._derivative_cache == (None, None)


def test_a_rounds_gradient_call_after_value_calls_equals_a_fresh_rounds():
    # the responses a value call keeps serve only the gradient call at its own φ: after value
    # calls at φa and φb, the gradient call at φb is bitwise a fresh round's (which forms
    # everything in that one call), and the value call at φa is a fresh round's too
    problem = _structured_problem((_problem_2x2(),), static_gain(2, 2))
    theta0 = np.full(4, -0.5)
    rnd = _Round(problem, theta0)
    r = rnd.W.shape[1]
    phi_a, phi_b = np.full(r, 1e-2), np.linspace(-2e-2, 2e-2, r)
    rnd.evaluate(phi_a, False)
    rnd.evaluate(phi_b, False)
    for phi, gradient in ((phi_b, True), (phi_a, False)):
        got = rnd.evaluate(phi, gradient)
        want = _Round(problem.fresh(), theta0).evaluate(phi, gradient)
        for x, y in zip(got, want, strict=True):
            if y is None:
                assert x is None
            else:
                np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("n", [1, 2, 5, 8])
def test_the_direct_eigensolve_is_scipys_bit_for_bit(n):
    rng = np.random.default_rng(n)
    for k in range(20):
        A = rng.standard_normal((n, n)) if k % 4 else np.diag(rng.standard_normal(n))
        want = scipy.linalg.eig(A, left=True, right=True)
        got = _eig(A, vectors=True)
        for x, y in zip(got, want, strict=True):
            assert x.dtype == y.dtype and x.strides == y.strides
            np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(_eig(A, vectors=False), scipy.linalg.eigvals(A))
    with pytest.raises(ValueError, match="infs or NaNs"):
        _eig(np.array([[1.0, np.inf], [0.0, 1.0]]), vectors=True)


def test_the_hamiltonian_is_np_block_of_its_blocks_bit_for_bit():
    rng = np.random.default_rng(3)
    n, p, m, gamma = 4, 3, 2, 5.0
    A, B, C = rng.standard_normal((n, n)), rng.standard_normal((n, m)), rng.standard_normal((p, n))
    D = 0.1 * rng.standard_normal((p, m))
    R_inv_Bt = np.linalg.solve(gamma**2 * np.eye(m) - D.T @ D, B.T)
    A_R = A + R_inv_Bt.T @ D.T @ C
    want = np.block([[A_R, gamma * B @ R_inv_Bt],
                     [-gamma * C.T @ np.linalg.solve(gamma**2 * np.eye(p) - D @ D.T, C),
                      -A_R.T]])
    np.testing.assert_array_equal(_hamiltonian(StateSpace(A, B, C, D), gamma), want)


def test_the_product_of_rows_is_the_stacked_product_bit_for_bit():
    # the shapes of the rounds' stacks (f frequencies, p rows, order n, m columns), complex
    rng = np.random.default_rng(4)
    for f, p, n, m in [(51, 6, 6, 6), (84, 8, 8, 1), (64, 4, 4, 4), (7, 2, 13, 3),
                       (40, 3, FLAT_PRODUCT_MAX_ORDER, 2), (9, 1, 5, 4)]:
        stack = rng.standard_normal((f, p, n)) + 1j * rng.standard_normal((f, p, n))
        stack *= 10.0 ** rng.uniform(-3, 3, (f, 1, n))
        matrix = rng.standard_normal((n, m)) + 1j * rng.standard_normal((n, m))
        np.testing.assert_array_equal(_rows_times(stack, matrix), stack @ matrix)

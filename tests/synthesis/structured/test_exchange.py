"""The exchange polish: it reaches an independently computed optimum and never makes a start
worse or infeasible."""

from __future__ import annotations

import numpy as np
import pytest

from hinfblocks.synthesis.structured import static_gain
from hinfblocks.synthesis.structured.design import _structured_problem, start_points
from hinfblocks.synthesis.structured.engine import local_search
from hinfblocks.synthesis.structured.exchange import (
    _top_singular,
    exact_value,
    exchange_polish,
    polish_start,
)
from hinfblocks.synthesis.systems.norms import PEAK_RTOL

from .test_structured_synthesis import _brute_force_optimum, _problem_2x2, _scalar_problem


def test_the_polish_reaches_the_scalar_optimum_from_a_poor_gain():
    """From k = -4 (value about 1.6 times the optimum) the polish alone lands within 1e-4 of
    the dense-grid optimum over k."""
    problem = _structured_problem((_scalar_problem(),), static_gain(1, 1))
    start = np.array([-4.0])
    reference = _brute_force_optimum()
    assert exact_value(problem, start) > 1.2 * reference
    polished = exchange_polish(problem, start)
    assert polished.f == pytest.approx(exact_value(problem, polished.x), rel=1e-12)
    assert polished.f <= reference * (1 + 1e-4)
    assert polished.f >= reference * (1 - 1e-3)


def test_the_polish_never_raises_a_start_or_leaves_the_feasible_set():
    """A full static gain on the 2 × 2 plant from three seeded random starts after their
    BFGS phases: each polished value is at most the start's (to the level-set tolerance,
    both being lower ends of a bracket; exactly for :func:`polish_start`, which keeps the
    start otherwise), and every pole constraint holds there (3 starts must reach the
    checks)."""
    problem = _structured_problem((_problem_2x2(),), static_gain(2, 2))
    checked = 0
    for kind, theta in start_points(problem, 4, seed=5)[1:]:
        result = local_search(problem, theta, kind=kind)
        if not np.isfinite(result.value):
            continue
        polished = exchange_polish(problem, result.theta)
        assert polished.f <= result.value * (1 + 2 * PEAK_RTOL)
        assert problem.constraint(polished.x, gradient=False)[0] < 0
        kept = polish_start(problem, result)
        assert kept.value <= result.value and kept.index == result.index
        checked += 1
    assert checked == 3


@pytest.mark.parametrize("shape", [(9, 5, 3), (9, 3, 5), (9, 6, 6), (9, 4, 1), (9, 1, 4)])
def test_the_gram_top_singular_triplet_equals_the_svd(shape):
    """σ_max and its vectors from the smaller Gram matrix (or a norm for a row/column) are
    the SVD's: the same σ_max, unit vectors, and u^H T v = σ_max (the gradient's pair)."""
    rng = np.random.default_rng(sum(shape))
    T = rng.standard_normal(shape) + 1j * rng.standard_normal(shape)
    T[0] = 0.0  # a zero matrix: σ = 0 without a division by it
    S, u, v = _top_singular(T, vectors=True)
    reference = np.linalg.svd(T, compute_uv=False)[:, 0]
    np.testing.assert_allclose(S, reference, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(_top_singular(T, vectors=False)[0], reference, rtol=1e-13,
                               atol=1e-15)
    pair = np.einsum("fp,fpm,fm->f", u.conj(), T, v)
    np.testing.assert_allclose(pair, reference, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(u[1:], axis=1), 1.0, rtol=1e-13)
    np.testing.assert_allclose(np.linalg.norm(v[1:], axis=1), 1.0, rtol=1e-13)


def test_a_round_whose_solver_fails_in_the_eigensolver_is_retried_not_fatal(monkeypatch):
    """SLSQP raising LinAlgError in its first attempt (as when it steps where the closed
    loop's data overflow) is a failed attempt: the polish still reaches the scalar optimum;
    a ValueError that is not about non-finite data (a programming error) is not hidden."""
    import hinfblocks.synthesis.structured.exchange as exchange

    calls = {"n": 0}
    minimize = exchange.minimize

    def failing_once(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 1:
            raise np.linalg.LinAlgError("Eigenvalues did not converge")
        return minimize(*args, **kwargs)

    monkeypatch.setattr(exchange, "minimize", failing_once)
    problem = _structured_problem((_scalar_problem(),), static_gain(1, 1))
    polished = exchange_polish(problem, np.array([-4.0]))
    assert calls["n"] >= 2
    assert polished.f <= _brute_force_optimum() * (1 + 1e-4)

    def shape_error(*args, **kwargs):
        raise ValueError("operands could not be broadcast together")

    monkeypatch.setattr(exchange, "minimize", shape_error)
    with pytest.raises(ValueError, match="could not be broadcast"):
        exchange_polish(problem, np.array([-4.0]))
    start = local_search(problem, np.array([-4.0]))
    with pytest.raises(ValueError, match="could not be broadcast"):  # nor by a start's polish
        polish_start(problem, start)


def test_a_decay_loop_that_is_a_goal_loop_gets_one_pole_row_with_the_larger_shift():
    # the scalar problem's decay loop is its goal loop (the same object): one row set, with
    # max(σ, floor); the rows a separate decay loop would add are the same eigenvalues
    from hinfblocks.synthesis.structured.exchange import _pole_rows

    problem = _structured_problem((_scalar_problem(),), static_gain(1, 1))
    assert problem.decay_loops[0] is problem.loops[0]
    rows = _pole_rows(problem)
    assert len(rows) == 1 and rows[0][0] is problem.loops[0]
    assert rows[0][1] == max(problem.sigma, problem.floor)
    twin = problem.fresh()  # the copy keeps the sharing
    assert twin.decay_loops[0] is twin.loops[0] and len(_pole_rows(twin)) == 1


def test_the_per_theta_caches_hold_the_values_of_their_theta_and_are_cleared():
    # closed_at and modal_parts answer for the θ asked, not the last one, and clear_caches
    # (which fresh() calls) empties them
    problem = _structured_problem((_problem_2x2(),), static_gain(2, 2))
    loop = problem.loops[0]
    a, b = np.full(4, -0.5), np.full(4, -1.0)
    for theta in (a, b, a):
        Omega, (A_cl, *_) = loop.closed_at(theta)
        np.testing.assert_array_equal(Omega, loop.structure.omega(theta))
        np.testing.assert_array_equal(A_cl, loop.closed(Omega)[0])
        w, left, right, _ = loop.modal_parts(theta)
        np.testing.assert_allclose(left @ A_cl @ right, np.diag(w), atol=1e-9 * abs(w).max())
    loop.clear_caches()
    assert loop._closed_cache == (None, None) and loop._modal_cache == (None, None)

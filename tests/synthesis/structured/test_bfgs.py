"""The nonsmooth BFGS: weak Wolfe steps, and the line search's ceiling (``bounded=True``)."""

import numpy as np
import pytest

from hinfblocks.synthesis.structured.bfgs import (
    ARMIJO,
    CURVATURE,
    minimize_nonsmooth,
    weak_wolfe_search,
)


def max_of_affine(x):
    """A piecewise-linear convex function with a kink at its minimizer (1, -2): value 0."""
    pieces = np.array([[3.0, 1.0], [-1.0, 2.0], [0.5, -4.0], [-2.0, -1.0]])
    offsets = -pieces @ np.array([1.0, -2.0])
    values = pieces @ x + offsets
    k = int(np.argmax(values))
    return float(values[k]), pieces[k].copy()


def test_the_weak_wolfe_step_meets_both_conditions():
    # 20 seeded quadratics and directions: every step returned meets decrease and curvature.
    for seed in range(20):
        rng = np.random.default_rng(seed)
        Q = rng.normal(size=(3, 3))
        Q = Q @ Q.T + 0.1 * np.eye(3)
        x = rng.normal(size=3)

        def fun(z, Q=Q):
            return float(z @ Q @ z), 2 * Q @ z

        f, g = fun(x)
        d = -g * 10.0 ** rng.uniform(-3, 2)
        t, x_new, f_new, g_new, _ = weak_wolfe_search(fun, x, f, g, d)
        assert t > 0 and np.allclose(x_new, x + t * d)
        assert f_new <= f + ARMIJO * t * (g @ d)
        assert g_new @ d >= CURVATURE * (g @ d)


def test_a_nonsmooth_convex_minimum_is_reached():
    result = minimize_nonsmooth(max_of_affine, [4.0, 3.0], max_iterations=200)
    assert result.f < 1e-6
    np.testing.assert_allclose(result.x, [1.0, -2.0], atol=1e-5)


def test_bounded_search_takes_the_same_steps_with_lower_bounds_above_the_ceiling():
    # With bounded=True the function may answer a trial above the line search's ceiling with
    # any lower bound above it and no gradient: the iterates are the same, bit for bit. At
    # least 5 trials must take that branch for the test to mean anything.
    early = [0]

    def bounded(x, ceiling=np.inf):
        value, gradient = max_of_affine(x)
        if value > ceiling:
            early[0] += 1
            return ceiling + 0.5 * (value - ceiling), None
        return value, gradient

    plain = minimize_nonsmooth(max_of_affine, [4.0, 3.0], max_iterations=60)
    lazy = minimize_nonsmooth(bounded, [4.0, 3.0], max_iterations=60, bounded=True)
    assert early[0] >= 5
    np.testing.assert_array_equal(lazy.x, plain.x)
    assert (lazy.f, lazy.iterations, lazy.evaluations) == \
        (plain.f, plain.iterations, plain.evaluations)


def test_a_start_without_a_finite_value_is_refused():
    with pytest.raises(ValueError, match="start point must have a finite value; got inf"):
        minimize_nonsmooth(lambda x: (np.inf, None), [0.0])

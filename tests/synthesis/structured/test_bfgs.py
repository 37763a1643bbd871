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


def test_a_goal_at_its_ceiling_to_rounding_still_has_its_gradient():
    # The line search accepts a value <= its ceiling and then needs the gradient: at a ceiling
    # equal to the value (and one ulp either side; the goal's scale 1.3 makes the division
    # round), a value that is not above the ceiling comes with its gradient. 3 ceilings checked.
    from hinfblocks.synthesis.structured import static_gain
    from hinfblocks.synthesis.structured.objective import LoopGoal, StructuredLoop

    rng = np.random.default_rng(0)
    n = 3
    plant = dict(A=-np.eye(n) + 0.3 * rng.standard_normal((n, n)),
                 B1=rng.standard_normal((n, 1)), B2=rng.standard_normal((n, 1)),
                 C1=rng.standard_normal((1, n)), C2=rng.standard_normal((1, n)),
                 D11=np.zeros((1, 1)), D12=np.zeros((1, 1)), D21=np.zeros((1, 1)))
    goal = LoopGoal(np.arange(1), np.arange(1), (0.0, np.inf), 1.3, "g", False)
    loop = StructuredLoop(plant, static_gain(1, 1), [goal])
    value = loop.goal_value([0.1], goal)[0]
    checked = 0
    for ceiling in (value, np.nextafter(value, 0.0), np.nextafter(value, 2.0)):
        loop.clear_caches()
        found, _, gradient = loop.goal_value([0.1], goal, True, ceiling)
        assert found > ceiling or gradient is not None, (found, ceiling)
        checked += 1
    assert checked == 3

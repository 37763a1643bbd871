"""The exchange polish: it reaches an independently computed optimum and never makes a start
worse or infeasible."""

from __future__ import annotations

import numpy as np
import pytest

from hinfblocks.synthesis.structured import static_gain
from hinfblocks.synthesis.structured.design import _structured_problem, start_points
from hinfblocks.synthesis.structured.engine import local_search
from hinfblocks.synthesis.structured.exchange import exact_value, exchange_polish, polish_start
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

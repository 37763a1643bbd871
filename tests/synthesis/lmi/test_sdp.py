"""The one solver policy (synthesis/sdp.py): the tolerance ladder, statistics, failure messages;
and the LMI-structure helpers (synthesis/lmi_structure.py)."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from hinfblocks.synthesis.errors import SynthesisError
from hinfblocks.synthesis.lmi.sdp import (
    SOLVED,
    STRICT_MARGIN,
    TOLERANCE_LADDER,
    SdpFailure,
    SolverStats,
    clarabel_options,
    negative_definite,
    solve_or_raise,
)
from hinfblocks.synthesis.lmi.structure import (
    commutant_mask,
    max_eigenvalue,
    null_basis,
    spd_power,
)


@pytest.mark.parametrize("tolerance", TOLERANCE_LADDER)
def test_a_point_solved_at_each_ladder_tolerance_is_strictly_feasible_in_numpy(tolerance):
    """The ladder's tolerances stay inside the strictness margin: the point Clarabel returns
    for ``A - t I << -margin I`` at the loosest tolerance still has ``A - t I < 0`` in NumPy,
    and ``t`` exceeds λmax(A) by about the margin, not by the tolerance."""
    rng = np.random.default_rng(7)
    M = rng.normal(size=(6, 6))
    A = M + M.T  # O(1) data, as the LMIs are posed (balanced, time-scaled): residuals are
    # relative to the data, so a 1e3-scaled A does leave the margin (2.6e-6 > 1e-6 measured)
    t = cp.Variable()
    problem = cp.Problem(cp.Minimize(t), [negative_definite(A - t * np.eye(6))])
    problem.solve(solver=cp.CLARABEL, **clarabel_options(tolerance))
    assert problem.status == cp.OPTIMAL
    lam = np.linalg.eigvalsh(A).max()
    assert np.linalg.eigvalsh(A - t.value * np.eye(6)).max() < 0
    assert t.value - lam == pytest.approx(STRICT_MARGIN, rel=0.5)


def test_solve_or_raise_returns_a_record_and_counts_the_solve():
    """min t s.t. A - t I << 0 has the optimum λmax(A) (closed form)."""
    A = np.array([[1.0, 2.0], [2.0, -3.0]])
    t = cp.Variable()
    problem = cp.Problem(cp.Minimize(t), [negative_definite(A - t * np.eye(2))])
    stats = SolverStats()
    record = solve_or_raise(problem, "λmax", stats)
    assert record.status == SOLVED and record.tolerance == TOLERANCE_LADDER[0]
    assert record.iterations > 0 and record.wall_time_s >= record.solver_time_s >= 0
    # The strict LMI holds with the margin: t = λmax + margin.
    assert record.value == pytest.approx(np.linalg.eigvalsh(A).max() + STRICT_MARGIN, abs=1e-7)
    assert stats.n_sdp == 1 and stats.statuses == {SOLVED: 1}


def test_infeasible_problem_raises_with_what_was_tried():
    X = cp.Variable((2, 2), symmetric=True)
    problem = cp.Problem(cp.Minimize(0), [X >> np.eye(2), X << -np.eye(2)])
    stats = SolverStats()
    with pytest.raises(SdpFailure, match=r"toy: Clarabel did not solve it \(tol 1e-09: status "
                                         r"'infeasible'\); tried tol_feas = tol_gap") as info:
        solve_or_raise(problem, "toy", stats)
    assert info.value.infeasible and isinstance(info.value, SynthesisError)
    # An exact infeasibility certificate ends the ladder: one solve.
    assert stats.n_sdp == 1


def test_structure_helpers():
    mask = commutant_mask([0, 0, 1])
    np.testing.assert_array_equal(mask, [[1, 1, 0], [1, 1, 0], [0, 0, 1]])
    M = np.array([[1.0, 2.0, 3.0]])
    N = null_basis(M)
    assert N.shape == (3, 2)
    np.testing.assert_allclose(M @ N, 0, atol=1e-12)
    np.testing.assert_allclose(N.T @ N, np.eye(2), atol=1e-12)
    L = np.array([[2.0, 0.5], [0.5, 1.0]])
    np.testing.assert_allclose(spd_power(L, 0.5) @ spd_power(L, 0.5), L, atol=1e-12)
    np.testing.assert_allclose(spd_power(L, -1.0), np.linalg.inv(L), atol=1e-12)
    assert max_eigenvalue(np.array([[0.0, 1.0], [0.0, 0.0]])) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="the scaling must be positive definite; smallest "
                                         "eigenvalue -1"):
        spd_power(-np.eye(2), 0.5, "the scaling")

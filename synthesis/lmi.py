"""Small shared pieces of the LMI syntheses: solver call, strictness margins, null spaces, scalings.

Every semidefinite program of :mod:`hinfblocks.synthesis` is solved by
Clarabel through cvxpy with the tolerances below passed explicitly, and
strict inequalities are written :math:`M \\preceq -\\varepsilon I` with
:math:`\\varepsilon` tied to those tolerances. A solver status is never taken
on trust: the callers re-check every returned matrix in NumPy.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
from scipy.linalg import null_space

from .errors import SynthesisError

#: Clarabel's feasibility and duality-gap tolerances, tried in turn. The first
#: is tighter than Clarabel's default (1e-8) because the reconstruction steps
#: invert the LMI variables; near an optimal γ the interior-point method can
#: stall above it (NumericalError), and the looser retry then still gives a
#: point that the callers verify independently.
SOLVER_TOLERANCES = (1e-9, 1e-7)
SOLVER_TOLERANCE = SOLVER_TOLERANCES[0]

#: Strictness margin ε of every strict LMI (``M << -ε I``): 1000 times the
#: solver tolerance, so a point that meets the constraint to solver accuracy
#: is still strictly feasible.
LMI_MARGIN = 1e-6

#: Clarabel's iteration limit; these problems converge in 20-60 iterations.
SOLVER_MAX_ITERATIONS = 300

#: A singular value below this fraction of the largest counts as zero when
#: forming a null-space basis of the plant's control/measurement matrices.
NULL_SPACE_RCOND = 1e-10

#: Statuses after which a solution is examined (and then verified by the caller).
ACCEPTED_STATUSES = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)


@dataclass(frozen=True)
class SolverStats:
    """What one SDP solve reported.

    Attributes
    ----------
    status : str
        cvxpy status (``optimal`` or ``optimal_inaccurate`` on return).
    value : float
        Optimal objective value.
    solve_time_s : float
        Solver time (s) as reported by Clarabel, excluding cvxpy's compilation.
    iterations : int
        Interior-point iterations.
    tolerance : float
        The Clarabel tolerance that succeeded.
    """

    status: str
    value: float
    solve_time_s: float
    iterations: int
    tolerance: float


def solve(problem: cp.Problem, what: str) -> SolverStats:
    """Solve ``problem`` with Clarabel at each of :data:`SOLVER_TOLERANCES` until one succeeds.

    Raises
    ------
    SynthesisError
        When the solver fails or reports infeasibility at every tolerance; the
        message names ``what`` was being solved, the statuses, and the
        tolerances, iteration limit and strictness margin tried.
    """
    outcomes = []
    for tol in SOLVER_TOLERANCES:
        settings = dict(tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol,
                        max_iter=SOLVER_MAX_ITERATIONS)
        try:
            with warnings.catch_warnings():
                # "Solution may be inaccurate": the status says so and the caller verifies.
                warnings.simplefilter("ignore", UserWarning)
                problem.solve(solver=cp.CLARABEL, **settings)
        except cp.error.SolverError:
            outcomes.append(f"tol {tol:g}: solver failure (numerical error)")
            continue
        if problem.status in ACCEPTED_STATUSES:
            stats = problem.solver_stats
            return SolverStats(str(problem.status), float(problem.value),
                               float(stats.solve_time or 0.0), int(stats.num_iters or 0), tol)
        outcomes.append(f"tol {tol:g}: status {problem.status!r}")
        if problem.status in (cp.INFEASIBLE, cp.UNBOUNDED):
            break
    raise SynthesisError(
        f"{what}: Clarabel did not solve it ({'; '.join(outcomes)}); tried tol_feas = tol_gap "
        f"in {list(SOLVER_TOLERANCES)}, max_iter = {SOLVER_MAX_ITERATIONS}, "
        f"strictness margin {LMI_MARGIN:g}"
    )


def sym(M):
    """The symmetric part :math:`(M + M^T)/2` of a cvxpy expression."""
    return 0.5 * (M + M.T)


def null_basis(M: np.ndarray) -> np.ndarray:
    """An orthonormal basis (columns) of the right null space of ``M``."""
    M = np.atleast_2d(np.asarray(M, dtype=float))
    if M.shape[0] == 0:
        return np.eye(M.shape[1])
    return null_space(M, rcond=NULL_SPACE_RCOND)


def commutant_mask(groups) -> np.ndarray:
    """0/1 mask of the matrices that commute with :math:`\\operatorname{diag}(p_{g_j})`.

    ``groups[j]`` is the index of the parameter acting on channel ``j``; a
    matrix commutes with every such diagonal block exactly when its entry
    ``(i, j)`` vanishes whenever ``groups[i] != groups[j]``.
    """
    groups = np.asarray(groups, dtype=int).ravel()
    return (groups[:, None] == groups[None, :]).astype(float)


def commutant_variable(groups, name: str):
    """A symmetric cvxpy expression constrained to the commutant of :func:`commutant_mask`."""
    groups = np.asarray(groups, dtype=int).ravel()
    size = groups.size
    S = cp.Variable((size, size), symmetric=True, name=name)
    mask = commutant_mask(groups)
    if np.all(mask == 1.0):
        return S
    return cp.multiply(mask, S)


def max_eigenvalue(M: np.ndarray) -> float:
    """Largest eigenvalue of the symmetric part of ``M``."""
    M = np.asarray(M, dtype=float)
    return float(np.linalg.eigvalsh(0.5 * (M + M.T)).max()) if M.size else -np.inf

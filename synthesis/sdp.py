"""Solving the LMI problems of :mod:`hinfblocks.synthesis`: one solver policy, one place.

Every semidefinite program goes through :func:`solve`: Clarabel with explicit
tolerances first, SCS as a fall-back when Clarabel raises or stalls, and the
result classified as *solved*, *inaccurate* (``optimal_inaccurate``: usable
only if the caller's a-posteriori check in plain NumPy passes) or *failed*
(infeasible, unbounded or a solver error; never used).

Strict LMIs are written ``M << -STRICT_MARGIN * I`` (see :func:`negative_definite`).
The margin is 100 times the solver's feasibility tolerance, so that a point
the solver reports as feasible satisfies the strict inequality with room to
spare when re-checked by an eigenvalue computation.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

#: Clarabel's primal/dual feasibility and duality-gap tolerances (absolute and
#: relative). The LMIs are scaled so that their fixed blocks are O(1) (Π
#: normalized by γ², balanced realizations), so 1e-8 is a relative accuracy.
SOLVER_TOLERANCE = 1e-8
#: Strictness margin of every LMI ``M < 0`` (as ``M << -STRICT_MARGIN I``):
#: 100 x the feasibility tolerance, so solver residuals cannot flip a sign.
STRICT_MARGIN = 100 * SOLVER_TOLERANCE
#: Interior-point iteration limit; problems here converge in 10-40 iterations.
MAX_ITERATIONS = 200
#: SCS (fall-back) tolerance: first-order, so looser; its answers are only ever
#: accepted after the caller's a-posteriori check.
SCS_TOLERANCE = 1e-7
#: SCS iteration limit: enough for the small LMIs here (they converge in a few
#: hundred iterations when they converge at all), short enough not to stall a sweep.
SCS_MAX_ITERATIONS = 5000

SOLVED, INACCURATE, FAILED = "solved", "inaccurate", "failed"


@dataclass
class SolverStats:
    """Accumulated statistics over the SDPs of one synthesis.

    ``solver_time`` is the time spent inside the conic solver (as reported by
    it), ``wall_time`` the time of the whole ``Problem.solve`` call; the
    difference is cvxpy's parameter substitution and result retrieval.
    """

    n_sdp: int = 0
    solver_time: float = 0.0
    wall_time: float = 0.0
    statuses: dict = field(default_factory=dict)
    fallbacks: int = 0

    def record(self, status: str, solver_time: float, wall_time: float):
        self.n_sdp += 1
        self.solver_time += solver_time
        self.wall_time += wall_time
        self.statuses[status] = self.statuses.get(status, 0) + 1

    def merge(self, other: SolverStats):
        self.n_sdp += other.n_sdp
        self.solver_time += other.solver_time
        self.wall_time += other.wall_time
        self.fallbacks += other.fallbacks
        for key, value in other.statuses.items():
            self.statuses[key] = self.statuses.get(key, 0) + value

    @classmethod
    def from_summary(cls, summary: dict) -> SolverStats:
        """Rebuild the accumulator from :meth:`summary` (to add one synthesis to another)."""
        return cls(summary["n_sdp"], summary["solver_time_s"], summary["wall_time_s"],
                   dict(summary["statuses"]), summary["fallbacks"])

    def summary(self) -> dict:
        return {
            "n_sdp": self.n_sdp,
            "solver_time_s": self.solver_time,
            "cvxpy_time_s": max(self.wall_time - self.solver_time, 0.0),
            "wall_time_s": self.wall_time,
            "statuses": dict(self.statuses),
            "fallbacks": self.fallbacks,
        }


def negative_definite(M, margin: float = STRICT_MARGIN):
    """The strict LMI ``M < 0`` as ``sym(M) << -margin I`` (M is symmetrized explicitly)."""
    n = M.shape[0]
    return (M + M.T) / 2 << -margin * np.eye(n)


def positive_definite(M, margin: float = STRICT_MARGIN):
    """The strict LMI ``M > 0`` as ``sym(M) >> margin I``."""
    n = M.shape[0]
    return (M + M.T) / 2 >> margin * np.eye(n)


def _run(problem: cp.Problem, solver: str, **options) -> tuple[str, float, float]:
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            # cvxpy warns about inaccurate solutions; the status is classified below instead.
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=solver, **options)
    except cp.error.SolverError:
        return FAILED, 0.0, time.perf_counter() - start
    wall = time.perf_counter() - start
    stats = problem.solver_stats
    solver_time = float(stats.solve_time) if stats is not None and stats.solve_time else 0.0
    if problem.status == cp.OPTIMAL:
        return SOLVED, solver_time, wall
    if problem.status == cp.OPTIMAL_INACCURATE:
        return INACCURATE, solver_time, wall
    return FAILED, solver_time, wall


def solve(problem: cp.Problem, stats: SolverStats | None = None, fallback: bool = True) -> str:
    """Solve ``problem`` (Clarabel, then SCS if Clarabel errors); return the classification.

    Returns one of :data:`SOLVED`, :data:`INACCURATE`, :data:`FAILED`.
    Clarabel's ``optimal_inaccurate`` is returned as :data:`INACCURATE` (the
    caller accepts it only after its own check); an infeasibility certificate
    is final; only a solver error or an unclassified status is retried with
    SCS, whose answer is at best :data:`INACCURATE`. ``fallback=False``
    skips SCS: for the heuristic's steps, where a failed step just moves on
    (relaxes γ) and a 5000-iteration SCS run would cost 100x the Clarabel solve.
    """
    status, solver_time, wall = _run(
        problem, cp.CLARABEL, tol_feas=SOLVER_TOLERANCE, tol_gap_abs=SOLVER_TOLERANCE,
        tol_gap_rel=SOLVER_TOLERANCE, max_iter=MAX_ITERATIONS,
    )
    if stats is not None:
        stats.record(status, solver_time, wall)
    if not fallback or status != FAILED or problem.status in _CERTIFIED_FAILURES:
        return status
    retry, solver_time, wall = _run(problem, cp.SCS, eps=SCS_TOLERANCE,
                                    max_iters=SCS_MAX_ITERATIONS)
    if stats is not None:
        stats.fallbacks += 1
        stats.record(retry, solver_time, wall)
    return FAILED if retry == FAILED else INACCURATE


#: Statuses that are a solver's certificate, not a breakdown: no fall-back.
_CERTIFIED_FAILURES = (cp.INFEASIBLE, cp.UNBOUNDED, cp.INFEASIBLE_INACCURATE,
                       cp.UNBOUNDED_INACCURATE)

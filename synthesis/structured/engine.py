"""The multi-start nonsmooth engine: stabilize, meet the hard goals, minimize the soft ones.

Every start runs three phases of :func:`~.bfgs.minimize_nonsmooth` on θ:

1. **stabilize**: minimize :math:`c(\\theta) = \\max(\\alpha_d(\\theta) + \\sigma,\\;
   \\alpha(\\theta))` — the decay loop's spectral abscissa above the margin :math:`-\\sigma` and
   the full closed loop's — until :math:`c < -\\epsilon`;
2. **hard goals**: minimize :math:`h(\\theta) = \\max_j f_j(\\theta)/\\gamma_j` until it is
   at most :data:`HARD_LEVEL` (just below 1), with :math:`f = \\infty` where :math:`c \\ge 0`;
3. **soft goals**: minimize :math:`\\max_i f_i(\\theta)/s_i` with :math:`f = \\infty` where
   :math:`c \\ge 0` or :math:`h >` :data:`HARD_LEVEL`.

Infinite values are barriers: the weak Wolfe line search backs off from them, so a start stays
stabilizing and feasible once it is. The starts are independent and deterministic (each has its
own seed), so they run on any :class:`concurrent.futures.Executor` and give the same result
whatever runs them.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, replace

import numpy as np

from ..sof.margins import perturbation_margin
from ..systems.lti import StateSpace
from .bfgs import minimize_nonsmooth
from .objective import StructuredLoop

__all__ = ["HARD_LEVEL", "STABILIZE_TARGET", "LocalResult", "StructuredProblem", "continue_search",
           "local_search"]

#: Stabilization of a start that misses the constraint stops once :math:`c(\\theta)` is below
#: ``-STABILIZE_TARGET * (1 + σ)``: a little inside the feasible set, so that the next phases
#: (whose line searches treat :math:`c \\ge 0` as a barrier) start off its boundary. A start
#: that meets it already is kept as it is: on a plant whose slowest mode decays at 1e-4 1/s
#: (a long chain), pushing it to 1e-3 cost 370 evaluations and failed.
STABILIZE_TARGET = 1e-3

#: Stabilization also stops after this many consecutive feasible iterations (c < 0) that
#: have not reached the target: the target may be out of reach (a mode that no gain speeds up
#: much), and the barrier phases only need a feasible point.
FEASIBLE_ITERATIONS = 10

#: Hard goals are kept at or below this fraction of their bounds (the barrier phases, and the
#: polish's sampled constraints): a start that ends on an active bound must still verify
#: below it, GKYP certificate included. At 1 - 1e-6 the certificate of a sensitivity bound
#: failed (within the LMIs' strictness margin); the cascade's torque goal at 1 - 1e-4
#: certifies.
HARD_LEVEL = 1.0 - 1e-4

#: Iterations of each phase of one start.
PHASE_ITERATIONS = 100


@dataclass(frozen=True)
class StructuredProblem:
    """The loops (one per plant) sharing one controller structure, and the decay margin.

    Attributes
    ----------
    loops : tuple of StructuredLoop
        Each plant with its goals (soft ones are minimized, hard ones kept at most
        :data:`HARD_LEVEL`).
    decay_loops : tuple of StructuredLoop
        The ``u -> y`` loop of each plant whose poles must have real part ≤ ``-sigma``.
    sigma : float
        Decay margin in 1/s (≥ 0).
    floor : float
        Every closed loop's spectral abscissa must stay below ``-floor`` (1/s).
    cap : float
        The decay loops' poles must stay within this modulus (rad/s): an H∞ peak barely
        depends on a very fast pole, and without a cap the search can make the loop too
        stiff to certify or implement.
    margins : tuple of float
        Each decay loop's required joint perturbation margin
        (:func:`~hinfblocks.synthesis.sof.margins.perturbation_margin`; 0: none), checked
        where a polish round ends (:meth:`robust_enough`).
    damping : float
        Every decay loop's pole must have damping :math:`-\\mathrm{Re}\\,\\lambda/|\\lambda|`
        above this (0 ≤ ζ < 1; 0: none), through :meth:`StructuredLoop.sector`.
    """

    loops: tuple[StructuredLoop, ...]
    decay_loops: tuple[StructuredLoop, ...]
    sigma: float
    floor: float = 0.0
    cap: float = np.inf
    margins: tuple[float, ...] = ()
    damping: float = 0.0

    def fresh(self) -> StructuredProblem:
        """A copy with empty caches: the loops keep the last peak frequencies (the level
        set's warm start) and eigendecompositions, so a start run on a shared problem would
        depend on the starts before it (and race with threads)."""
        twin = copy.deepcopy(self)
        for loop in twin.loops + twin.decay_loops:
            loop.clear_caches()
        return twin

    def robust_enough(self, theta) -> bool:
        """Whether every decay loop keeps its required perturbation margin at θ."""
        Omega = self.structure.omega(theta)
        for loop, required in zip(self.decay_loops, self.margins, strict=False):
            if required > 0:
                system = StateSpace(loop.A, loop.B2, loop.C2, np.zeros((loop.C2.shape[0],
                                                                         loop.B2.shape[1])))
                if perturbation_margin(system, Omega).joint < required:
                    return False
        return True

    @property
    def structure(self):
        return self.loops[0].structure

    def constraint(self, theta, gradient: bool = True):
        """:math:`c(\\theta)` (1/s) and its gradient (at the active loop and bound).

        The largest of the decay loops' :math:`\\alpha + \\sigma`, the full loops'
        :math:`\\alpha + \\text{floor}`, the decay loops' :math:`\\rho - \\text{cap}` and,
        with a ``damping``, their :meth:`StructuredLoop.sector`; ``(inf, None)`` where a
        closed loop does not exist (:meth:`StructuredLoop.defined_at` of every loop: a decay
        loop with its own plant can overflow where the full loop does not), which every phase
        then treats as infeasible.
        """
        if not all(loop.defined_at(theta) for loop in self.loops + self.decay_loops):
            return np.inf, None
        best, grad = -np.inf, None
        for loop, shift in [(d, self.sigma) for d in self.decay_loops] + \
                [(f, self.floor) for f in self.loops]:
            alpha, g = loop.spectral_abscissa(theta, gradient)
            if alpha + shift > best:
                best, grad = alpha + shift, g
        if np.isfinite(self.cap):
            for loop in self.decay_loops:
                radius, g = loop.spectral_radius(theta, gradient)
                if radius - self.cap > best:
                    best, grad = radius - self.cap, g
        if self.damping > 0:
            for loop in self.decay_loops:
                value, g = loop.sector(theta, self.damping, gradient)
                if value > best:
                    best, grad = value, g
        return best, grad

    def goal_max(self, theta, hard: bool, gradient: bool = True, ceiling: float = np.inf):
        """``(max value, gradient, frequency)`` of the soft or hard goals (``-inf`` if none).

        ``ceiling``: the first goal found above it ends the search, its value (a lower bound of
        the max) returned without gradient (see :meth:`StructuredLoop.goal_value`).
        """
        best, grad, where = -np.inf, None, np.nan
        for loop in self.loops:
            for goal in loop.goals:
                if goal.hard != hard:
                    continue
                value, frequency, g = loop.goal_value(theta, goal, gradient, ceiling)
                if value > ceiling:
                    return value, None, frequency
                if value > best:
                    best, grad, where = value, g, frequency
        return best, grad, where

    def admissible(self, theta, hard_goals: bool = True) -> bool:
        """Whether θ keeps :math:`c(\\theta) < 0` and (with ``hard_goals``) every hard goal
        at most :data:`HARD_LEVEL`: where the barrier phases and the polish see a finite
        objective."""
        c, _ = self.constraint(theta, gradient=False)
        if not c < 0:
            return False
        return not (hard_goals and self.has_goals(True)
                    and self.goal_max(theta, True, gradient=False)[0] > HARD_LEVEL)

    def has_goals(self, hard: bool) -> bool:
        return any(goal.hard == hard for loop in self.loops for goal in loop.goals)


@dataclass(frozen=True)
class LocalResult:
    """One start's outcome.

    ``value`` is the soft objective at ``theta`` (``inf`` when the start found no stabilizing
    or no feasible point; ``reason`` says which); ``hessian`` the soft phase's inverse Hessian
    approximation, from which :func:`continue_search` resumes it.
    """

    index: int
    kind: str
    theta: np.ndarray
    value: float
    hard: float
    constraint: float
    iterations: int
    evaluations: int
    time: float
    reason: str
    hessian: np.ndarray | None = None


def _stabilize(problem: StructuredProblem, theta):
    target = -STABILIZE_TARGET * (1.0 + problem.sigma)
    c, _ = problem.constraint(theta, gradient=False)
    if c < 0:
        return theta, 0, 0, "feasible at the start"
    if not np.isfinite(c):
        return theta, 0, 0, "the closed loop does not exist at the start"
    feasible_for = [0]

    def stop(x, f) -> bool:
        feasible_for[0] = feasible_for[0] + 1 if f < 0 else 0
        return f < target or feasible_for[0] > FEASIBLE_ITERATIONS

    result = minimize_nonsmooth(lambda x: problem.constraint(x), theta,
                                max_iterations=PHASE_ITERATIONS, stop=stop)
    return result.x, result.iterations, result.evaluations, result.reason


def _barrier(problem: StructuredProblem, hard: bool):
    """The phase objective: goal max with ``inf`` outside the feasible set."""
    check_hard = not hard and problem.has_goals(True)

    def fun(theta, ceiling=np.inf):
        if not problem.admissible(theta, check_hard):
            return np.inf, None
        value, grad, _ = problem.goal_max(theta, hard, ceiling=ceiling)
        return value, grad

    return fun


def local_search(problem: StructuredProblem, theta0, index: int = 0,
                 kind: str = "given", soft_iterations: int = PHASE_ITERATIONS,
                 hessian=None) -> LocalResult:
    """Run the three phases from ``theta0`` (see the module docstring), the soft one for at
    most ``soft_iterations``.

    The search runs on its own copy of ``problem`` (:meth:`StructuredProblem.fresh`), so
    that its result does not depend on what ran before it or beside it.
    """
    start = time.perf_counter()
    problem = problem.fresh()
    # the engine's own C-contiguous copies: an array a transport unpickled (a Dask worker's)
    # can be read-only, or unaligned, where BLAS may take another code path and round
    # differently (suspected in one run where a Dask-run design moved 1e-3 on a flat optimum)
    theta0 = np.array(theta0, float, order="C", copy=True)
    hessian = None if hessian is None else np.array(hessian, float, order="C", copy=True)
    theta, iterations, evaluations, reason = _stabilize(problem, theta0)
    c, _ = problem.constraint(theta, gradient=False)
    if not c < 0:
        return LocalResult(index, kind, theta, np.inf, np.inf, c, iterations, evaluations,
                           time.perf_counter() - start, f"not stabilized ({reason})")
    if problem.has_goals(True):
        result = minimize_nonsmooth(_barrier(problem, True), theta, bounded=True,
                                    max_iterations=PHASE_ITERATIONS,
                                    stop=lambda x, f: f <= HARD_LEVEL)
        theta, iterations = result.x, iterations + result.iterations
        evaluations += result.evaluations
        if result.f > HARD_LEVEL:
            return LocalResult(index, kind, theta, np.inf, result.f, c, iterations, evaluations,
                               time.perf_counter() - start, "hard goals not met")
    result = minimize_nonsmooth(_barrier(problem, False), theta, max_iterations=soft_iterations,
                                H0=hessian, bounded=True)
    hard = problem.goal_max(result.x, True, gradient=False)[0]
    c, _ = problem.constraint(result.x, gradient=False)
    return LocalResult(index, kind, result.x, result.f, hard, c, iterations + result.iterations,
                       evaluations + result.evaluations, time.perf_counter() - start,
                       result.reason, result.H)


def continue_search(problem: StructuredProblem, result: LocalResult,
                    soft_iterations: int = PHASE_ITERATIONS) -> LocalResult:
    """A start's soft phase resumed from where ``result`` stopped, with its inverse Hessian
    approximation (nonsmooth BFGS makes progress through the ill-conditioning it builds up;
    a restart from the identity loses it). Its counts are added."""
    more = local_search(problem, result.theta, result.index, result.kind, soft_iterations,
                        result.hessian)
    return replace(more, iterations=result.iterations + more.iterations,
                   evaluations=result.evaluations + more.evaluations,
                   time=result.time + more.time, reason=f"{result.reason}; {more.reason}")

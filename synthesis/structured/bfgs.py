"""BFGS with a weak Wolfe line search for nonsmooth functions (Lewis & Overton, 2013).

On functions that are smooth almost everywhere and nonsmooth at their minimizers (a max of
singular values over frequencies, a spectral abscissa), BFGS with an inexact line search that
only asks for the *weak* Wolfe conditions

.. math::

    f(x + t d) \\le f(x) + c_1 t\\, g^T d, \\qquad g(x + t d)^T d \\ge c_2\\, g^T d,

converges to Clarke-stationary points in practice; the inverse Hessian approximation becomes
ill conditioned along the nonsmooth directions, which is what lets it make progress there
(the method behind HANSO and HIFOO). A function value of ``inf`` (an unstable closed loop)
fails the first condition, so the search backs off into the region where it is finite.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["ARMIJO", "CURVATURE", "BfgsResult", "minimize_nonsmooth", "weak_wolfe_search"]

#: Sufficient-decrease constant :math:`c_1` (Lewis & Overton use 1e-4).
ARMIJO = 1e-4
#: Weak curvature constant :math:`c_2` (0.5: a step that halves the slope along d is enough).
CURVATURE = 0.5
#: Bisections/expansions of one line search before it gives up.
LINE_SEARCH_STEPS = 40
#: Stop when the last ``STALL_ITERATIONS`` iterations lowered f by less than this (relative).
STALL_RTOL = 1e-6
#: Iterations looked back over by :data:`STALL_RTOL`.
STALL_ITERATIONS = 10


@dataclass(frozen=True)
class BfgsResult:
    """The point reached, its value and gradient, iterations, evaluations, why it stopped."""

    x: np.ndarray
    f: float
    g: np.ndarray
    iterations: int
    evaluations: int
    reason: str
    H: np.ndarray | None = None


def weak_wolfe_search(fun: Callable, x, f, g, d, max_steps: int = LINE_SEARCH_STEPS,
                      bounded: bool = False):
    """A step ``t`` along ``d`` meeting the weak Wolfe conditions, by bracketing and bisection.

    Returns ``(t, x_new, f_new, g_new, evaluations)``. When the steps run out, the longest
    step that met the decrease condition is returned (along a direction in which the function
    keeps decreasing, e.g. a linear one, the curvature condition never holds); ``t = 0`` when
    there is none. ``bounded``: call ``fun(x_new, ceiling)`` with the decrease condition's
    right-hand side (see :func:`minimize_nonsmooth`).
    """
    with np.errstate(over="ignore", invalid="ignore"):
        slope = float(g @ d)
    if not (np.isfinite(slope) and slope < 0):
        return 0.0, x, f, g, 0
    lo, hi, t = 0.0, np.inf, 1.0
    best = (0.0, x, f, g)
    for step in range(1, max_steps + 1):
        x_new = x + t * d
        ceiling = f + ARMIJO * t * slope
        f_new, g_new = fun(x_new, ceiling) if bounded else fun(x_new)
        if not (np.isfinite(f_new) and f_new <= ceiling):
            hi = t
        elif float(g_new @ d) < CURVATURE * slope:
            lo, best = t, (t, x_new, f_new, g_new)
        else:
            return t, x_new, f_new, g_new, step
        t = 0.5 * (lo + hi) if np.isfinite(hi) else 2.0 * lo
    return (*best, max_steps)


def minimize_nonsmooth(fun: Callable, x0, *, max_iterations: int = 200,
                       stop: Callable | None = None, gradient_tol: float = 1e-10,
                       H0=None, bounded: bool = False) -> BfgsResult:
    """Minimize ``fun(x) -> (f, g)`` by BFGS with weak Wolfe steps.

    Parameters
    ----------
    fun : callable
        Value and gradient; ``inf`` where the function is not defined.
    x0 : array_like
        A point where ``fun`` is finite.
    stop : callable, optional
        ``stop(x, f) -> bool``: end early (e.g. once a spectral abscissa is below a target).
    gradient_tol : float
        Stop when the gradient's norm is below this.
    H0 : ndarray, optional
        The inverse Hessian approximation to start from (a previous run's ``H``, to resume
        it); default the identity.
    bounded : bool
        ``fun`` takes a second argument, ``ceiling``, in the line search: where its value
        exceeds ``ceiling`` it may return any lower bound of its value that exceeds
        ``ceiling``, without a gradient (the step is rejected on it alone). An H∞ objective
        that has found a σ value above the ceiling skips its level-set test and gradient.

    Examples
    --------
    A nonsmooth convex function, :math:`|x_0| + 2|x_1|`:

    >>> f = lambda x: (abs(x[0]) + 2 * abs(x[1]), np.sign(x) * [1.0, 2.0])
    >>> result = minimize_nonsmooth(f, [1.3, -0.7])
    >>> result.f < 1e-4
    True
    """
    x = np.asarray(x0, dtype=float).copy()
    f, g = fun(x)
    f = float(f)
    if not np.isfinite(f):
        raise ValueError(f"the start point must have a finite value; got {f}")
    H = np.eye(x.size) if H0 is None else np.array(H0, dtype=float)
    history = [f]
    evaluations = 1
    for iteration in range(1, max_iterations + 1):
        if stop is not None and stop(x, f):
            return BfgsResult(x, f, g, iteration - 1, evaluations, "target reached", H)
        with np.errstate(over="ignore"):
            small = np.linalg.norm(g) <= gradient_tol
        if small:
            return BfgsResult(x, f, g, iteration - 1, evaluations, "gradient below tolerance",
                              H)
        with np.errstate(over="ignore", invalid="ignore"):
            d = -H @ g
            descent = float(g @ d) < 0 and np.all(np.isfinite(d))
        if not descent:  # not a descent direction, or H overflowed: restart from the gradient
            H, d = np.eye(x.size), -g
        t, x_new, f_new, g_new, used = weak_wolfe_search(fun, x, f, g, d, bounded=bounded)
        evaluations += used
        if t == 0.0:
            return BfgsResult(x, f, g, iteration, evaluations, "line search failed", H)
        s, y = x_new - x, g_new - g
        x, f, g = x_new, float(f_new), g_new
        sy = float(s @ y)
        if sy > 0:
            rho = 1.0 / sy
            V = np.eye(x.size) - rho * np.outer(s, y)
            H = V @ H @ V.T + rho * np.outer(s, s)
        history.append(f)
        if len(history) > STALL_ITERATIONS:
            old = history[-STALL_ITERATIONS - 1]
            if old - f <= STALL_RTOL * max(abs(old), 1e-300):
                return BfgsResult(x, f, g, iteration, evaluations, "stalled", H)
    return BfgsResult(x, f, g, max_iterations, evaluations, "iteration limit", H)

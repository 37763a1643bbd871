"""Local refinement of a static output-feedback gain: minimize the band peak subject to the margins.

The problem

.. math::

    \\min_K \\max_{\\omega \\in \\Omega_0} \\sigma_{\\max}(T_0(j\\omega; K))
    \\quad \\text{s.t.} \\quad
    \\max_{\\omega \\in \\Omega_i} \\sigma_{\\max}(T_i(j\\omega; K)) \\le \\gamma_i, \\qquad
    \\max \\mathrm{Re}\\,\\lambda(A_s + B_s K C_s) \\le -\\sigma

is a nonsmooth semi-infinite program. It is solved by the classical
discretize-and-exchange scheme: at the current gain, each band is sampled on
a grid refined around the local maxima of :math:`\\sigma_{\\max}`; the
epigraph problem with one smooth constraint per sample (and the spectral
abscissa constraint) is solved by SLSQP with analytic gradients,

.. math::

    \\frac{\\partial \\sigma_{\\max}}{\\partial K}
        = \\mathrm{Re}\\big( (L^* u)\\,(R v)^T \\big)^{*},
    \\quad L = P_{12}(I - K P_{22})^{-1}, \\; R = (I - P_{22} K)^{-1} P_{21},
    \\qquad
    \\frac{\\partial \\lambda}{\\partial K} = \\frac{(B_s^T \\bar y)(C_s x)^T}{y^* x},

and the samples are exchanged until the exact (level-set) peak stops
improving. The search runs in the *effective parameters* of the gain: the
coordinates of the range of :math:`K \\mapsto (B_u K C_y, B_u K D_{yw}, D_{zu} K C_y,
D_{zu} K D_{yw})`, scaled by its singular values (directions of :math:`K`
the closed loop does not see are dropped; for the SEA these are the two
parameters :math:`a = K_1 - K_2`, :math:`b = aK_s + K_2K_d`). The final gain
is verified and certified by GKYP (:func:`~hinfblocks.synthesis.sof_verify.verify_gain`).
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import minimize, minimize_scalar

from .errors import SynthesisError
from .lti import StateSpace
from .norms import peak_gain
from .plant import lft_lower
from .sdp import SolverStats
from .sof import _result, paper_synthesis
from .sof_problem import SofProblem
from .sof_verify import DECAY_SLACK, SofResult, movable_poles

#: Singular values of the gain-to-closed-loop map below this fraction of the
#: largest are treated as zero (directions of K the loop does not see).
EFFECTIVE_RANK_RTOL = 1e-9
#: Stop exchanging when one round lowers the exact peak by less than this (relative).
REFINE_RTOL = 1e-5
#: Exchange rounds (each one SLSQP run).
MAX_ROUNDS = 30
#: SLSQP iterations per round and its tolerance on the scaled objective.
SLSQP_ITERATIONS = 200
SLSQP_FTOL = 1e-12
#: Samples per band: log- and linearly spaced points, plus local maxima and
#: their neighbours at these relative offsets.
GRID_POINTS = 160
NEIGHBOUR_OFFSETS = (-2e-2, -5e-3, -1e-3, 1e-3, 5e-3, 2e-2)
#: Constraint bounds are imposed with this relative back-off so that the exact
#: peak between samples stays below the bound.
BOUND_BACKOFF = 1e-3
#: The descent stops once the peak is below this fraction of the open-loop
#: peak of the objective's ``[w, u] -> z`` map: the objective is then cancelled
#: up to roundoff (e.g. the SEA at K_d = K_s, where K_1 = 0 gives T = 0) and
#: the claimed level is this floor.
REFINE_FLOOR = 1e-8
#: The movable poles must stay within this multiple of the plant's fastest
#: mode: an H∞ peak barely depends on a very fast pole, and without a cap the
#: descent can push one to -1e8 rad/s (seen on COMPleib NN4), leaving a loop too
#: stiff to certify or to implement.
SPECTRAL_CAP = 1e3
#: Stability floor when no decay margin is asked (fraction of the plant's
#: fastest mode, rad/s): the spectral abscissa must stay this far left of 0.
STABILITY_FLOOR = 1e-6


class _Channel:
    """Closed-loop frequency responses of one bound and their gradients in K."""

    def __init__(self, problem: SofProblem, channel):
        plant = problem.plant
        self.A, self.Bu, self.Cy = plant.A, problem.Bu, problem.Cy
        self.Bw, self.Cz, self.Dzw, self.Dzu, self.Dyw = (
            channel.Bw, channel.Cz, channel.Dzw, channel.Dzu, channel.Dyw)
        self.bound = channel.bound

    def response(self, K, omega, gradient: bool):
        """σ_max at each ω and (optionally) dσ/dK (shape F x m x ny)."""
        A_cl = self.A + self.Bu @ K @ self.Cy
        B_cl = self.Bw + self.Bu @ K @ self.Dyw
        C_cl = self.Cz + self.Dzu @ K @ self.Cy
        D_cl = self.Dzw + self.Dzu @ K @ self.Dyw
        n = A_cl.shape[0]
        M = 1j * omega[:, None, None] * np.eye(n) - A_cl
        rhs = np.concatenate([B_cl, self.Bu], axis=1)
        X = np.linalg.solve(M, np.broadcast_to(rhs, (omega.size, *rhs.shape)))
        Xw, Xu = X[:, :, :B_cl.shape[1]], X[:, :, B_cl.shape[1]:]
        T = C_cl @ Xw + D_cl
        U, S, Vh = np.linalg.svd(T)
        sigma = S[:, 0]
        if not gradient:
            return sigma, None
        u, v = U[:, :, 0], Vh[:, 0, :].conj()
        L = C_cl @ Xu + self.Dzu
        R = self.Cy @ Xw + self.Dyw
        a = np.einsum("fp,fpm->fm", u.conj(), L)
        b = np.einsum("fyq,fq->fy", R, v)
        return sigma, np.real(a[:, :, None] * b[:, None, :])

    def samples(self, K, scale: float) -> np.ndarray:
        """Frequencies sampling the band, refined around the local maxima at ``K``."""
        lo, hi = self.bound.range.band
        top = hi if np.isfinite(hi) else max(lo, 1.0) * 1e3 + 1e3 * scale
        grid = np.unique(np.concatenate([
            np.linspace(lo, top, GRID_POINTS // 2),
            np.geomspace(max(lo, 1e-4 * scale, 1e-12), top, GRID_POINTS // 2),
        ]))
        A_cl = self.A + self.Bu @ K @ self.Cy
        poles = np.abs(np.linalg.eigvals(A_cl).imag)
        grid = np.unique(np.concatenate([grid, poles[(poles >= lo) & (poles <= top)]]))
        sigma, _ = self.response(K, grid, False)
        last = grid.size - 1
        peaks = [i for i in range(grid.size)
                 if sigma[i] >= sigma[max(i - 1, 0)] and sigma[i] >= sigma[min(i + 1, last)]]
        extra = []
        for i in peaks:
            left, right = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
            if right > left:
                best = minimize_scalar(lambda w: -self.response(K, np.array([w]), False)[0][0],
                                       bounds=(left, right), method="bounded",
                                       options={"xatol": 1e-10 * max(right, 1.0)})
                extra.append(best.x)
            else:
                extra.append(grid[i])
        extra = np.asarray(extra)
        around = np.concatenate([extra * (1 + d) for d in NEIGHBOUR_OFFSETS] + [extra])
        return np.unique(np.clip(np.concatenate([grid, around]), lo, top))


def effective_parameters(problem: SofProblem) -> np.ndarray:
    """``E`` (``mp x r``): ``vec(K) = E φ`` spans the gain directions the closed loop sees.

    Columns are right singular vectors of the linear map
    ``K -> (B_u K C_y, B_u K D_yw, D_zu K C_y, D_zu K D_yw)`` divided by their
    singular values, so a unit step in ``φ`` moves the closed-loop data by a
    unit (in the plant's realization). ``vec`` is row-major.
    """
    m, ny = problem.Bu.shape[1], problem.Cy.shape[0]
    rows = []
    for k in range(m * ny):
        E = np.zeros(m * ny)
        E[k] = 1.0
        K = E.reshape(m, ny)
        blocks = [problem.Bu @ K @ problem.Cy, problem.Bu @ K @ problem.Dyw]
        for channel in problem.channels():
            blocks += [channel.Dzu @ K @ problem.Cy, channel.Dzu @ K @ channel.Dyw]
        rows.append(np.concatenate([b.ravel() for b in blocks]))
    J = np.array(rows).T
    _, s, Vt = np.linalg.svd(J, full_matrices=False)
    keep = s > EFFECTIVE_RANK_RTOL * s[0]
    return Vt[keep].T / s[keep]


def _abscissa(loop, K):
    """Spectral abscissa of the decay loop and its gradient in K (m x ny)."""
    A = loop.A + loop.B @ K @ loop.C
    eig, right = np.linalg.eig(A)
    i = int(np.argmax(eig.real))
    left = np.linalg.inv(right)[i]
    x = right[:, i]
    grad = np.real(np.outer(left @ loop.B, loop.C @ x) / (left @ x))
    return float(eig[i].real), grad


def _radius(loop, K):
    """Spectral radius of the decay loop and its gradient in K (m x ny)."""
    A = loop.A + loop.B @ K @ loop.C
    eig, right = np.linalg.eig(A)
    i = int(np.argmax(np.abs(eig)))
    left = np.linalg.inv(right)[i]
    x = right[:, i]
    d_lambda = np.outer(left @ loop.B, loop.C @ x) / (left @ x)
    return float(abs(eig[i])), np.real(np.conj(eig[i]) / abs(eig[i]) * d_lambda)


def refine_gain(problem: SofProblem, K0, *, max_rounds: int = MAX_ROUNDS) -> tuple[np.ndarray,
                                                                                  list[float]]:
    """Locally minimize the objective's band peak from ``K0``; return ``(K, peak history)``.

    ``K0`` must satisfy the decay margin and the constraint bounds (e.g. a
    result of :func:`~hinfblocks.synthesis.sof.paper_synthesis`).
    """
    K0 = np.atleast_2d(np.asarray(K0, float))
    loop, _ = problem.decay_loop()
    scale = problem.natural_frequency()
    sigma_target = max(problem.decay.sigma, STABILITY_FLOOR * scale) + DECAY_SLACK
    radius_cap = SPECTRAL_CAP * max(scale, _radius(loop, K0)[0])
    channels = [_Channel(problem, c) for c in problem.channels()]
    E = effective_parameters(problem)
    m, ny = K0.shape

    def gain(phi):
        return K0 + (E @ phi).reshape(m, ny)

    def exact_peak(K):
        return peak_gain(_system(problem, K), problem.objective.range.band).value

    def feasible(K):
        if _abscissa(loop, K)[0] > -sigma_target + DECAY_SLACK:
            return False
        if _radius(loop, K)[0] > radius_cap * (1 + 1e-6):
            return False
        for ch in channels[1:]:
            if peak_gain(_system(problem, K, ch.bound), ch.bound.range.band).value > ch.bound.bound:
                return False
        return True

    if not feasible(K0):
        raise SynthesisError(
            "the starting gain of the refinement misses the decay margin or a constraint bound; "
            "start from a design of paper_synthesis for the same problem"
        )
    best_K, best = K0, exact_peak(K0)
    history = [best]
    floor = objective_floor(problem)
    r = E.shape[1]
    phi0 = np.zeros(r)
    for _ in range(max_rounds):
        if best <= floor:
            break
        samples = [ch.samples(best_K, scale) for ch in channels]
        base = (best_K - K0).reshape(-1)
        phi_start = np.linalg.lstsq(E, base, rcond=None)[0] if r else phi0
        f_scale = best

        def objective(x):
            return x[-1]

        def objective_grad(x):
            g = np.zeros_like(x)
            g[-1] = 1.0
            return g

        def peak_constraints(x, ch=channels[0], w=samples[0], f_scale=f_scale):
            sig, _ = ch.response(gain(x[:-1]), w, False)
            return x[-1] - sig / f_scale

        def peak_jacobian(x, ch=channels[0], w=samples[0], f_scale=f_scale):
            _, dK = ch.response(gain(x[:-1]), w, True)
            jac = np.zeros((w.size, x.size))
            jac[:, :-1] = -(dK.reshape(w.size, -1) @ E) / f_scale
            jac[:, -1] = 1.0
            return jac

        def decay_constraint(x):
            return np.array([(-sigma_target - _abscissa(loop, gain(x[:-1]))[0]) / scale])

        def decay_jacobian(x):
            _, dK = _abscissa(loop, gain(x[:-1]))
            jac = np.zeros((1, x.size))
            jac[0, :-1] = -(dK.reshape(-1) @ E) / scale
            return jac

        def radius_constraint(x):
            return np.array([(radius_cap - _radius(loop, gain(x[:-1]))[0]) / radius_cap])

        def radius_jacobian(x):
            _, dK = _radius(loop, gain(x[:-1]))
            jac = np.zeros((1, x.size))
            jac[0, :-1] = -(dK.reshape(-1) @ E) / radius_cap
            return jac

        constraints = [
            {"type": "ineq", "fun": peak_constraints, "jac": peak_jacobian},
            {"type": "ineq", "fun": decay_constraint, "jac": decay_jacobian},
            {"type": "ineq", "fun": radius_constraint, "jac": radius_jacobian},
        ]
        for ch, w in zip(channels[1:], samples[1:], strict=True):
            level = ch.bound.bound * (1 - BOUND_BACKOFF)

            def bound_fun(x, ch=ch, w=w, level=level):
                return (level - ch.response(gain(x[:-1]), w, False)[0]) / level

            def bound_jac(x, ch=ch, w=w, level=level):
                _, dK = ch.response(gain(x[:-1]), w, True)
                jac = np.zeros((w.size, x.size))
                jac[:, :-1] = -(dK.reshape(w.size, -1) @ E) / level
                return jac

            constraints.append({"type": "ineq", "fun": bound_fun, "jac": bound_jac})
        x0 = np.concatenate([phi_start, [1.0 + 1e-9]])
        with np.errstate(all="ignore"):
            result = minimize(objective, x0, jac=objective_grad, constraints=constraints,
                              method="SLSQP",
                              options={"maxiter": SLSQP_ITERATIONS, "ftol": SLSQP_FTOL})
        K_new = gain(result.x[:-1])
        if not np.all(np.isfinite(K_new)) or not feasible(K_new):
            break
        value = exact_peak(K_new)
        if value >= best * (1 - REFINE_RTOL):
            if value < best:
                best_K, best = K_new, value
                history.append(best)
            break
        best_K, best = K_new, value
        history.append(best)
    return best_K, history


def objective_floor(problem: SofProblem) -> float:
    """:data:`REFINE_FLOOR` times the scale of the objective's open-loop ``[w, u] -> z``.

    The scale is the largest σ_max on a log grid over 1e-3 ... 1e3 times the
    plant's fastest mode (an open loop may have poles on the axis, where the
    exact peak is infinite; the grid avoids them).
    """
    channel = problem.channels()[0]
    open_loop = StateSpace(problem.plant.A, np.hstack([channel.Bw, problem.Bu]), channel.Cz,
                           np.hstack([channel.Dzw, channel.Dzu]))
    omega = np.geomspace(1e-3, 1e3, 200) * problem.natural_frequency()
    with np.errstate(all="ignore"):
        sigma = open_loop.sigma_max(omega)
    sigma = sigma[np.isfinite(sigma)]
    return REFINE_FLOOR * (float(sigma.max()) if sigma.size else 1.0)


def _system(problem: SofProblem, K, bound=None):
    bound = bound or problem.objective
    closed = lft_lower(problem.plant, K, problem.measured, problem.control)
    return closed.subsystem(list(bound.output), list(bound.input))


def refined_synthesis(problem: SofProblem, start: SofResult | np.ndarray | None = None, *,
                      gamma: float | None = None, max_rounds: int = MAX_ROUNDS,
                      method: str = "refined") -> SofResult:
    """The paper's heuristic followed by local refinement and a GKYP certificate.

    Parameters
    ----------
    problem : SofProblem
    start : SofResult or ndarray, optional
        A starting gain meeting the decay margin and constraints; default a
        :func:`~hinfblocks.synthesis.sof.paper_synthesis` design (at ``gamma``).
    gamma : float, optional
        Starting level for that paper design.

    Returns
    -------
    SofResult
        ``claimed_bound`` is the verified peak plus the smallest slack GKYP
        certifies; ``gamma_history`` the exact peak after each exchange round.
    """
    begin = time.perf_counter()
    stats = SolverStats()
    notes = []
    if start is None:
        start = paper_synthesis(problem, gamma)
    if isinstance(start, SofResult):
        stats.merge(SolverStats.from_summary(start.stats))
        notes.append(f"start: {start.method} design with verified peak {start.band_peak:.6g}")
        K0 = start.gain
    else:
        K0 = np.atleast_2d(np.asarray(start, float))
    K, history = refine_gain(problem, K0, max_rounds=max_rounds)
    loop, _ = problem.decay_loop()
    claimed = [None] + [c.bound for c in problem.constraints]
    floor = objective_floor(problem)
    moved = movable_poles(loop, K)
    if moved.size:
        notes.append(f"rightmost movable pole {moved[0]:.6g}")
    return _result(problem, K, claimed, method, stats, len(history) - 1, history, begin, loop,
                   notes, floor=floor)

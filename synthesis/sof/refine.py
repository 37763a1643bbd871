"""Local refinement of a static output-feedback gain: minimize the band peak subject to the margins.

The problem, for one gain shared by a set of plants :math:`p = 1 \\dots N`,

.. math::

    \\min_K \\max_p \\max_{\\omega \\in \\Omega_0} \\sigma_{\\max}(T_0^p(\\lambda(\\omega); K))
    \\quad \\text{s.t.} \\quad
    \\max_{\\omega \\in \\Omega_i} \\sigma_{\\max}(T_i^p(\\lambda(\\omega); K)) \\le \\gamma_i,
    \\qquad \\alpha(A_s^p + B_s^p K C_s^p) \\le -\\sigma,

    \\qquad T_\\pi^p(0; K) \\ge 0, \\quad
    \\operatorname{Re}\\hat Z_0^p(j\\omega; K) \\ge \\delta \\ (\\omega \\in \\Omega_\\pi)

(:math:`\\lambda = j\\omega`, or :math:`e^{j\\omega T}` for a sampled plant with
:math:`\\alpha` the continuous-equivalent growth :math:`\\log|z|/T`; the last
two lines are the passivity bounds of
:class:`~hinfblocks.synthesis.sof_problem.PassivityBound`) is a nonsmooth
semi-infinite program. It is solved by the classical discretize-and-exchange
scheme: at the current gain, each band is sampled on a grid refined around the
local extrema; the epigraph problem with one smooth constraint per sample (and
the spectral abscissa constraints) is solved by SLSQP with analytic gradients,

.. math::

    \\frac{\\partial \\sigma_{\\max}}{\\partial K}
        = \\mathrm{Re}\\big( (L^* u)\\,(R v)^T \\big)^{*},
    \\quad L = P_{12}(I - K P_{22})^{-1}, \\; R = (I - P_{22} K)^{-1} P_{21},
    \\qquad
    \\frac{\\partial \\lambda}{\\partial K} = \\frac{(B_s^T \\bar y)(C_s x)^T}{y^* x},

and the samples are exchanged until the exact (level-set) peak stops
improving. A start that misses a constraint (a nominal gain on a perturbed
plant, a non-passive gain) is first moved into the feasible set by the same
scheme maximizing the smallest constraint slack (phase 1). The search runs in
the *effective parameters* of the gain: the coordinates of the range of
:math:`K \\mapsto (B_u K C_y, B_u K D_{yw}, D_{zu} K C_y, D_{zu} K D_{yw})`
over all plants, scaled by its singular values (directions of :math:`K` the
closed loops do not see are dropped; for the SEA these are the two parameters
:math:`a = K_1 - K_2`, :math:`b = aK_s + K_2K_d`). The final gain is verified
and certified by GKYP on every plant
(:func:`~hinfblocks.synthesis.sof_verify.verify_gain`).
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import minimize, minimize_scalar

from ..errors import SynthesisError
from ..lmi.gkyp import range_peak
from ..lmi.passivity import check_passivity
from ..lmi.sdp import SolverStats
from ..systems.lti import StateSpace
from ..systems.plant import lft_lower
from .problem import SofProblem
from .two_step import _result, check_plant_set, two_step_synthesis
from .verify import DECAY_SLACK, SofResult, channel_system, movable_poles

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
#: stiff to certify or to implement. (Continuous time; a sampled loop's poles
#: are inside the unit disk anyway.)
SPECTRAL_CAP = 1e3
#: Stability floor when no decay margin is asked (fraction of the plant's
#: fastest mode, rad/s): the spectral abscissa must stay this far left of 0.
STABILITY_FLOOR = 1e-6
#: Strict-passivity margin of the refinement: Re Ẑ0 (times the high-frequency
#: weight) must stay above this fraction of its size at the start, so that the
#: strict positive-real LMI (margin 1e-6 on O(1) blocks) certifies the result.
PASSIVITY_MARGIN_RTOL = 1e-3
#: Phase-1 rounds (restoring feasibility of a start that misses a constraint).
PHASE1_ROUNDS = 20
#: A port passive at all frequencies may have to be lossless (the SEA: Re Ẑ0 changes sign at
#: 77.5 rad/s for every gain unless Ẑ0 ≡ 0); the descent then ends *near* Ẑ0 = 0, with
#: |Ẑ0| below this fraction of its size at the start, and Gauss-Newton steps on
#: T(jω) - T(0) = 0 (at LOSSLESS_POINTS frequencies) land on it to rounding.
NEAR_LOSSLESS_RTOL = 1e-6
LOSSLESS_POINTS = 40
LOSSLESS_STEPS = 8


class _Channel:
    """Closed-loop frequency responses of one bound and their gradients in K."""

    def __init__(self, problem: SofProblem, channel):
        plant = problem.plant
        self.A, self.Bu, self.Cy = plant.A, problem.Bu, problem.Cy
        self.Bw, self.Cz, self.Dzw, self.Dzu, self.Dyw = (
            channel.Bw, channel.Cz, channel.Dzw, channel.Dzu, channel.Dyw)
        self.bound = channel.bound

    def transfer(self, K, points, gradient: bool):
        """``T(λ)`` at the complex ``points`` and, optionally, ``(L, R)`` with dT/dK = L ⊗ R."""
        A_cl, B_cl, C_cl, D_cl = _closed_matrices(self, K)
        n = A_cl.shape[0]
        M = points[:, None, None] * np.eye(n) - A_cl
        rhs = np.concatenate([B_cl, self.Bu], axis=1)
        X = np.linalg.solve(M, np.broadcast_to(rhs, (points.size, *rhs.shape)))
        Xw, Xu = X[:, :, :B_cl.shape[1]], X[:, :, B_cl.shape[1]:]
        T = C_cl @ Xw + D_cl
        if not gradient:
            return T, None, None
        return T, C_cl @ Xu + self.Dzu, self.Cy @ Xw + self.Dyw

    def response(self, K, omega, gradient: bool):
        """σ_max at each ω (rad/s) and (optionally) dσ/dK (shape F x m x ny)."""
        T, L, R = self.transfer(K, self.bound.range.point(omega), gradient)
        U, S, Vh = np.linalg.svd(T)
        sigma = S[:, 0]
        if not gradient:
            return sigma, None
        u, v = U[:, :, 0], Vh[:, 0, :].conj()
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
        eig = np.linalg.eigvals(A_cl)
        if self.bound.range.discrete:
            with np.errstate(divide="ignore"):
                eig = np.log(eig.astype(complex)) / self.bound.range.sample_time
        poles = np.abs(eig.imag)
        grid = np.unique(np.concatenate([grid, poles[(poles >= lo) & (poles <= top)]]))
        return _refined_grid(grid, lambda w: self.response(K, w, False)[0], lo, top, maximum=True)


def _refined_grid(grid, values, lo, top, maximum: bool) -> np.ndarray:
    """``grid`` plus each local extremum of ``values`` (by a bounded search) and its neighbours."""
    sign = 1.0 if maximum else -1.0
    f = sign * values(grid)
    last = grid.size - 1
    peaks = [i for i in range(grid.size)
             if f[i] >= f[max(i - 1, 0)] and f[i] >= f[min(i + 1, last)]]
    extra = []
    for i in peaks:
        left, right = grid[max(i - 1, 0)], grid[min(i + 1, last)]
        if right > left:
            best = minimize_scalar(lambda w: -sign * values(np.array([w]))[0],
                                   bounds=(left, right), method="bounded",
                                   options={"xatol": 1e-10 * max(right, 1.0)})
            extra.append(best.x)
        else:
            extra.append(grid[i])
    extra = np.asarray(extra)
    around = np.concatenate([extra * (1 + d) for d in NEIGHBOUR_OFFSETS] + [extra])
    return np.unique(np.clip(np.concatenate([grid, around]), lo, top))


class _Port:
    """A passivity bound's constraint functions: Re Ẑ0(jω) (weighted) and T(0), with gradients.

    :math:`\\hat Z_0(j\\omega) = (T(j\\omega) - T(0))/(j\\omega)`. On the full axis
    :math:`\\operatorname{Re}\\hat Z_0` decays like :math:`\\omega^{-d}` (``d``
    the first even Markov index of :math:`\\hat Z_0` that does not vanish at
    the start gain); it is weighted by :math:`(1 + (\\omega/\\omega_n)^2)^{d/2}`
    so that one relative margin applies at every frequency.
    """

    def __init__(self, problem: SofProblem, port, K0, scale: float):
        plant = problem.plant
        self.port = port
        self.channel = _Channel.__new__(_Channel)
        self.channel.A, self.channel.Bu, self.channel.Cy = plant.A, problem.Bu, problem.Cy
        self.channel.Bw = plant.B(*port.input)
        self.channel.Cz = plant.C(*port.output)
        self.channel.Dzw = plant.D(list(port.output), list(port.input))
        self.channel.Dzu = plant.D(list(port.output), problem.control)
        self.channel.Dyw = plant.D(problem.measured, list(port.input))
        self.scale = scale
        lo, hi = port.range.band
        self.top = hi if np.isfinite(hi) else 1e4 * scale
        self.bottom = 1e-4 * min(scale, self.top)
        self.order = self._decay_order(K0) if port.range.kind == "full" else 0
        grid = np.geomspace(self.bottom, self.top, GRID_POINTS)
        real, _ = self.real_part(K0, grid, False)
        t0, _ = self.dc(K0, False)
        self.size = max(float(np.abs(real).max()), abs(t0) / scale, 1e-300)
        self.dc_size = max(abs(t0), 1e-300)

    def _decay_order(self, K) -> int:
        A_cl, B_cl, C_cl, _ = _closed_matrices(self.channel, K)
        n = A_cl.shape[0]
        norm = max(float(np.linalg.norm(A_cl, 2)), 1e-300)
        size = float(np.linalg.norm(C_cl) * np.linalg.norm(B_cl))
        # Markov parameters of Ẑ0: h_k = C A^(k-2) B (k >= 1 with h_1 = C A^-1 B); the real
        # part at high frequency is the first non-zero even one.
        power = B_cl
        for k in range(2, 2 * n + 2):
            if k % 2 == 0 and abs(float((C_cl @ power)[0, 0])) > 1e-9 * size * norm ** (k - 2):
                return k
            power = A_cl @ power
        return 2

    def weight(self, omega):
        if not self.order:
            return np.ones_like(omega)
        return (1.0 + (omega / self.scale) ** 2) ** (self.order / 2)

    def dc(self, K, gradient: bool):
        T, L, R = self.channel.transfer(K, np.zeros(1, complex), gradient)
        value = float(T[0, 0, 0].real)
        if not gradient:
            return value, None
        return value, np.real(L[0, 0, :][:, None] * R[0, :, 0][None, :])

    def real_part(self, K, omega, gradient: bool):
        """Weighted Re Ẑ0 at ω > 0 and (optionally) its gradient (F x m x ny)."""
        points = np.concatenate([[0.0], 1j * omega])
        T, L, R = self.channel.transfer(K, points, gradient)
        z0 = (T[1:, 0, 0] - T[0, 0, 0]) / (1j * omega)
        w = self.weight(omega)
        real = np.real(z0) * w
        if not gradient:
            return real, None
        dT = L[:, 0, :][:, :, None] * R[:, :, 0][:, None, :]
        dz0 = (dT[1:] - dT[0]) / (1j * omega)[:, None, None]
        return real, np.real(dz0) * w[:, None, None]

    def samples(self, K) -> np.ndarray:
        grid = np.geomspace(self.bottom, self.top, GRID_POINTS)
        if np.isfinite(self.port.range.band[1]):
            grid = np.unique(np.concatenate([grid, np.linspace(self.bottom, self.top,
                                                               GRID_POINTS // 2)]))
        return _refined_grid(grid, lambda w: self.real_part(K, w, False)[0], self.bottom,
                             self.top, maximum=False)

    def feasible(self, K) -> bool:
        closed = StateSpace(*_closed_matrices(self.channel, K))
        return self.dc(K, False)[0] >= 0 and check_passivity(closed, self.port.range.band).passive

    def dynamic_residual(self, K, gradient: bool):
        """``T(jω) - T(0)`` on a log grid (real and imaginary parts) and its Jacobian in vec(K)."""
        omega = np.geomspace(self.bottom, self.top, LOSSLESS_POINTS)
        T, L, R = self.channel.transfer(K, np.concatenate([[0.0], 1j * omega]), gradient)
        r = T[1:, 0, 0] - T[0, 0, 0]
        residual = np.concatenate([r.real, r.imag]) / self.dc_size
        if not gradient:
            return residual, None
        dT = L[:, 0, :][:, :, None] * R[:, :, 0][:, None, :]
        J = (dT[1:] - dT[0]).reshape(omega.size, -1)
        return residual, np.vstack([J.real, J.imag]) / self.dc_size


def _closed_matrices(c, K):
    return (c.A + c.Bu @ K @ c.Cy, c.Bw + c.Bu @ K @ c.Dyw, c.Cz + c.Dzu @ K @ c.Cy,
            c.Dzw + c.Dzu @ K @ c.Dyw)


def effective_parameters(problems) -> np.ndarray:
    """``E`` (``mp x r``): ``vec(K) = E φ`` spans the gain directions the closed loops see.

    Columns are right singular vectors of the linear map
    ``K -> (B_u K C_y, B_u K D_yw, D_zu K C_y, D_zu K D_yw)`` (stacked over the
    plants of a set) divided by their singular values, so a unit step in ``φ``
    moves the closed-loop data by a unit (in the plants' realizations). ``vec``
    is row-major.
    """
    problems = problems if isinstance(problems, (list, tuple)) else [problems]
    first = problems[0]
    m, ny = first.Bu.shape[1], first.Cy.shape[0]
    rows = []
    for k in range(m * ny):
        E = np.zeros(m * ny)
        E[k] = 1.0
        K = E.reshape(m, ny)
        blocks = []
        for problem in problems:
            blocks += [problem.Bu @ K @ problem.Cy, problem.Bu @ K @ problem.Dyw]
            for channel in problem.channels():
                blocks += [channel.Dzu @ K @ problem.Cy, channel.Dzu @ K @ channel.Dyw]
        rows.append(np.concatenate([b.ravel() for b in blocks]))
    J = np.array(rows).T
    _, s, Vt = np.linalg.svd(J, full_matrices=False)
    keep = s > EFFECTIVE_RANK_RTOL * s[0]
    return Vt[keep].T / s[keep]


def _growth(loop, K, sample_time):
    """Largest (continuous-equivalent) growth rate of the decay loop, rad/s, and its gradient.

    Continuous time: the spectral abscissa. Discrete time: :math:`\\max\\log|z|/T`,
    with :math:`\\partial\\log|z| = \\operatorname{Re}(\\partial z / z)`.
    """
    A = loop.A + loop.B @ K @ loop.C
    eig, right = np.linalg.eig(A)
    if sample_time is None:
        i = int(np.argmax(eig.real))
        scale, value = 1.0, float(eig[i].real)
    else:
        i = int(np.argmax(np.abs(eig)))
        scale, value = 1.0 / (eig[i] * sample_time), float(np.log(abs(eig[i])) / sample_time)
    left = np.linalg.inv(right)[i]
    x = right[:, i]
    grad = np.real(scale * np.outer(left @ loop.B, loop.C @ x) / (left @ x))
    return value, grad


def _radius(loop, K):
    """Spectral radius of the decay loop and its gradient in K (m x ny)."""
    A = loop.A + loop.B @ K @ loop.C
    eig, right = np.linalg.eig(A)
    i = int(np.argmax(np.abs(eig)))
    left = np.linalg.inv(right)[i]
    x = right[:, i]
    d_lambda = np.outer(left @ loop.B, loop.C @ x) / (left @ x)
    return float(abs(eig[i])), np.real(np.conj(eig[i]) / abs(eig[i]) * d_lambda)


class _Plant:
    """One plant of the set: its channels, decay loop and passivity ports."""

    def __init__(self, problem: SofProblem, K0, scale: float):
        self.problem = problem
        self.loop, _ = problem.decay_loop()
        self.channels = [_Channel(problem, c) for c in problem.channels()]
        self.ports = [_Port(problem, port, K0, scale) for port in problem.passivity]
        self.T = problem.sample_time

    def exact_peak(self, K) -> float:
        bound = self.problem.objective
        return range_peak(_system(self.problem, K, bound), bound.range).value


def refine_gain(problem, K0, *, max_rounds: int = MAX_ROUNDS) -> tuple[np.ndarray, list[float]]:
    """Locally minimize the objective's worst band peak over the plants from ``K0``.

    ``problem`` is a :class:`SofProblem` or a sequence of them (a plant set:
    one gain for all, see :func:`~hinfblocks.synthesis.sof.check_plant_set`).
    Returns ``(K, history)``: the gain and the worst exact peak after each
    round. A ``K0`` that misses the decay margin, a constraint bound or a
    passivity bound on some plant is first moved into the feasible set;
    :class:`SynthesisError` if that fails (the message names what is missed).
    """
    problems = check_plant_set(problem)
    K0 = np.atleast_2d(np.asarray(K0, float))
    nominal = problems[0]
    scale = nominal.natural_frequency()
    discrete = nominal.discrete
    sigma_target = max(nominal.decay.sigma, STABILITY_FLOOR * scale) + DECAY_SLACK
    plants = [_Plant(p, K0, scale) for p in problems]
    radius_cap = SPECTRAL_CAP * max([scale] + [_radius(pl.loop, K0)[0] for pl in plants])
    E = effective_parameters(list(problems))
    m, ny = K0.shape
    r = E.shape[1]

    def gain(phi):
        return K0 + (E @ phi).reshape(m, ny)

    def exact_peak(K):
        return max(pl.exact_peak(K) for pl in plants)

    def violations(K) -> list[str]:
        missed = []
        for index, pl in enumerate(plants):
            where = f" (plant {index})" if len(plants) > 1 else ""
            if _growth(pl.loop, K, pl.T)[0] > -sigma_target + DECAY_SLACK:
                missed.append(f"decay margin sigma={nominal.decay.sigma:g}{where}")
            if not discrete and _radius(pl.loop, K)[0] > radius_cap * (1 + 1e-6):
                missed.append(f"spectral radius cap {radius_cap:.3g}{where}")
            for ch in pl.channels[1:]:
                b = ch.bound
                if range_peak(_system(pl.problem, K, b), b.range).value > b.bound:
                    missed.append(f"{b.describe()}{where}")
            for port in pl.ports:
                if not port.feasible(K):
                    missed.append(f"{port.port.describe()}{where}")
        return missed

    def constraint_terms(K):
        """(fun, jac) pairs of the normalized constraints g(φ) >= 0 at the samples around K."""
        terms = []
        for pl in plants:
            loop = pl.loop

            def decay_fun(phi, loop=loop, T=pl.T):
                return np.array([(-sigma_target - _growth(loop, gain(phi), T)[0]) / scale])

            def decay_jac(phi, loop=loop, T=pl.T):
                return -(_growth(loop, gain(phi), T)[1].reshape(1, -1) @ E) / scale

            terms.append((decay_fun, decay_jac))
            if not discrete:
                def radius_fun(phi, loop=loop):
                    return np.array([(radius_cap - _radius(loop, gain(phi))[0]) / radius_cap])

                def radius_jac(phi, loop=loop):
                    return -(_radius(loop, gain(phi))[1].reshape(1, -1) @ E) / radius_cap

                terms.append((radius_fun, radius_jac))
            for ch in pl.channels[1:]:
                w = ch.samples(K, scale)
                level = ch.bound.bound * (1 - BOUND_BACKOFF)

                def bound_fun(phi, ch=ch, w=w, level=level):
                    return (level - ch.response(gain(phi), w, False)[0]) / level

                def bound_jac(phi, ch=ch, w=w, level=level):
                    _, dK = ch.response(gain(phi), w, True)
                    return -(dK.reshape(w.size, -1) @ E) / level

                terms.append((bound_fun, bound_jac))
            for port in pl.ports:
                w = port.samples(K)

                def port_fun(phi, port=port, w=w):
                    real, _ = port.real_part(gain(phi), w, False)
                    return real / port.size - PASSIVITY_MARGIN_RTOL

                def port_jac(phi, port=port, w=w):
                    _, dK = port.real_part(gain(phi), w, True)
                    return (dK.reshape(w.size, -1) @ E) / port.size

                def dc_fun(phi, port=port):
                    return np.array([port.dc(gain(phi), False)[0] / port.dc_size])

                def dc_jac(phi, port=port):
                    return (port.dc(gain(phi), True)[1].reshape(1, -1) @ E) / port.dc_size

                terms += [(port_fun, port_jac), (dc_fun, dc_jac)]
        return terms

    def run(x0, objective, objective_grad, constraints):
        with np.errstate(all="ignore"):
            result = minimize(objective, x0, jac=objective_grad, constraints=constraints,
                              method="SLSQP",
                              options={"maxiter": SLSQP_ITERATIONS, "ftol": SLSQP_FTOL})
        return result.x

    def last(x):
        return x[-1]

    def last_grad(x):
        g = np.zeros_like(x)
        g[-1] = 1.0
        return g

    K = K0
    missed = violations(K)
    for _ in range(PHASE1_ROUNDS if missed else 0):
        # Phase 1: maximize the smallest normalized slack s of every constraint.
        phi0 = np.linalg.lstsq(E, (K - K0).reshape(-1), rcond=None)[0] if r else np.zeros(r)
        terms = constraint_terms(K)
        slack = min(float(np.min(f(phi0))) for f, _ in terms)
        constraints = []
        for fun, jac in terms:
            constraints.append({
                "type": "ineq",
                "fun": lambda x, fun=fun: fun(x[:-1]) - x[-1],
                "jac": lambda x, jac=jac, fun=fun: np.hstack(
                    [jac(x[:-1]), -np.ones((np.atleast_1d(fun(x[:-1])).size, 1))]),
            })
        x = run(np.concatenate([phi0, [slack]]), lambda x: -x[-1], lambda x: -last_grad(x),
                constraints)
        K_new = gain(x[:-1])
        if not np.all(np.isfinite(K_new)):
            break
        K = K_new
        missed = violations(K)
        if not missed:
            break
    if missed:
        raise SynthesisError(
            "the refinement found no gain meeting " + "; ".join(dict.fromkeys(missed))
            + ": relax these (or shrink the plant set), or start from a design that meets them"
        )
    best_K, best = K, exact_peak(K)
    history = [best]
    floor = objective_floor(nominal)
    for _ in range(max_rounds):
        if best <= floor:
            break
        phi_start = np.linalg.lstsq(E, (best_K - K0).reshape(-1), rcond=None)[0] if r else \
            np.zeros(r)
        f_scale = best
        constraints = []
        for pl in plants:
            ch, w = pl.channels[0], pl.channels[0].samples(best_K, scale)

            def peak_fun(x, ch=ch, w=w, f_scale=f_scale):
                return x[-1] - ch.response(gain(x[:-1]), w, False)[0] / f_scale

            def peak_jac(x, ch=ch, w=w, f_scale=f_scale):
                _, dK = ch.response(gain(x[:-1]), w, True)
                jac = np.zeros((w.size, x.size))
                jac[:, :-1] = -(dK.reshape(w.size, -1) @ E) / f_scale
                jac[:, -1] = 1.0
                return jac

            constraints.append({"type": "ineq", "fun": peak_fun, "jac": peak_jac})
        for fun, jac in constraint_terms(best_K):
            constraints.append({
                "type": "ineq", "fun": lambda x, fun=fun: fun(x[:-1]),
                "jac": lambda x, jac=jac: np.hstack([jac(x[:-1]),
                                                     np.zeros((jac(x[:-1]).shape[0], 1))]),
            })
        x = run(np.concatenate([phi_start, [1.0 + 1e-9]]), last, last_grad, constraints)
        K_new = gain(x[:-1])
        if not np.all(np.isfinite(K_new)) or violations(K_new):
            break
        value = exact_peak(K_new)
        if value >= best * (1 - REFINE_RTOL):
            if value < best:
                best_K, best = K_new, value
                history.append(best)
            break
        best_K, best = K_new, value
        history.append(best)
    lossless = _lossless_projection(plants, best_K, E, K0)
    if lossless is not None and not violations(lossless):
        value = exact_peak(lossless)
        if value <= best * (1 + BOUND_BACKOFF):
            best_K, best = lossless, value
            history.append(best)
    return best_K, history


def _lossless_projection(plants, K, E, K0):
    """Gauss-Newton from ``K`` onto :math:`T_\\pi(j\\omega) \\equiv T_\\pi(0)` (full-axis ports).

    Only tried when those ports are already nearly lossless at ``K``
    (:data:`NEAR_LOSSLESS_RTOL`); returns the projected gain, or None.
    """
    ports = [port for pl in plants for port in pl.ports if port.port.range.kind == "full"]
    if not ports:
        return None
    m, ny = K.shape
    for port in ports:
        omega = np.geomspace(port.bottom, port.top, LOSSLESS_POINTS)
        T, _, _ = port.channel.transfer(K, np.concatenate([[0.0], 1j * omega]), False)
        size = np.abs(T[1:, 0, 0] - T[0, 0, 0]).max()
        if size > NEAR_LOSSLESS_RTOL * port.size * port.scale:
            return None
    for _ in range(LOSSLESS_STEPS):
        parts = [port.dynamic_residual(K, True) for port in ports]
        residual = np.concatenate([r for r, _ in parts])
        if np.abs(residual).max() <= 1e-15:
            break
        J = np.vstack([j for _, j in parts]) @ E
        step = np.linalg.lstsq(J, -residual, rcond=None)[0]
        K = K + (E @ step).reshape(m, ny)
    return K


def objective_floor(problem: SofProblem) -> float:
    """:data:`REFINE_FLOOR` times the scale of the objective's open-loop ``[w, u] -> z``.

    The scale is the largest σ_max on a log grid over 1e-3 ... 1e3 times the
    plant's fastest mode (an open loop may have poles on the axis, where the
    exact peak is infinite; the grid avoids them).
    """
    channel = problem.channels()[0]
    rng = problem.objective.range
    A, B = problem.plant.A, np.hstack([channel.Bw, problem.Bu])
    C, D = channel.Cz, np.hstack([channel.Dzw, channel.Dzu])
    omega = np.geomspace(1e-3, 1e3, 200) * problem.natural_frequency()
    omega = omega[omega < rng.nyquist]
    points = rng.point(omega)
    with np.errstate(all="ignore"):
        response = np.array([C @ np.linalg.solve(p * np.eye(A.shape[0]) - A, B) + D
                             for p in points])
        sigma = np.linalg.svd(response, compute_uv=False)[:, 0]
    sigma = sigma[np.isfinite(sigma)]
    return REFINE_FLOOR * (float(sigma.max()) if sigma.size else 1.0)


def _system(problem: SofProblem, K, bound=None):
    bound = bound or problem.objective
    return channel_system(lft_lower(problem.plant, K, problem.measured, problem.control), bound)


def refined_synthesis(problem: SofProblem, start: SofResult | np.ndarray | None = None, *,
                      gamma: float | None = None, max_rounds: int = MAX_ROUNDS,
                      method: str = "refined") -> SofResult:
    """The paper's heuristic followed by local refinement and a GKYP certificate.

    Parameters
    ----------
    problem : SofProblem
        Passivity bounds, if any, are imposed by the refinement (the
        heuristic's start is designed without them) and certified at the end.
    start : SofResult or ndarray, optional
        A starting gain; default a
        :func:`~hinfblocks.synthesis.sof.two_step_synthesis` design (at ``gamma``).
        A start that misses a margin or bound is moved into the feasible set first.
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
        start = two_step_synthesis(problem.without_passivity(), gamma)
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

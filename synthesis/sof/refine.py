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
:class:`~hinfblocks.synthesis.sof.problem.PassivityBound`) is a nonsmooth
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
improving. A round whose step fails (a worse exact peak, a missed constraint)
is repeated inside a shrinking box around its start (a trust region). A start
that misses a constraint (a nominal gain on a perturbed plant, a non-passive
gain) is first moved into the feasible set by the same scheme maximizing the
smallest constraint slack (phase 1). The search runs in
the *effective parameters* of the gain: the coordinates of the range of
:math:`K \\mapsto (B_u K C_y, B_u K D_{yw}, D_{zu} K C_y, D_{zu} K D_{yw})`
over all plants, scaled by its singular values (directions of :math:`K` the
closed loops do not see are dropped; for the SEA these are the two parameters
:math:`a = K_1 - K_2`, :math:`b = aK_s + K_2K_d`). The final gain is verified
and certified by GKYP on every plant
(:func:`~hinfblocks.synthesis.sof.verify.verify_gain`). The scheme is
:class:`GainRefinement`: a feasibility phase, a descent of exchange rounds, and a
projection onto lossless ports.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize, minimize_scalar

from ..errors import SynthesisError, VerificationError
from ..lmi.gkyp import range_peak
from ..lmi.passivity import check_passivity
from ..lmi.sdp import SolverStats
from ..systems.lti import StateSpace
from ..systems.norms import frequency_grid
from ..systems.plant import lft_lower
from .margins import perturbation_margin
from .problem import SofProblem
from .two_step import check_plant_set, two_step_synthesis
from .verify import DECAY_SLACK, SofResult, channel_system, movable_poles, sof_result

__all__ = [
    "GainRefinement", "RefinedGain", "refine_gain", "refined_synthesis", "effective_parameters",
    "objective_floor", "MAX_ROUNDS",
]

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
#: Stability floor when the problem asks a decay margin of 0 (fraction of the
#: plant's fastest mode, rad/s): the spectral abscissa must stay this far left of 0.
STABILITY_FLOOR = 1e-6
#: Strict-passivity margin of the refinement: Re Ẑ0 (times the high-frequency
#: weight) must stay above this fraction of its size at the start, so that the
#: strict positive-real LMI (margin 1e-6 on O(1) blocks) certifies the result.
PASSIVITY_MARGIN_RTOL = 1e-3
#: Phase-1 rounds (restoring feasibility of a start that misses a constraint).
PHASE1_ROUNDS = 20
#: Trust region of a descent round whose step failed. An SLSQP round often ends at
#: its iteration limit far from the start, where the samples miss a new resonance or
#: the loop is unstable; which far point it reaches is chaotic (on COMPleib TF1 a
#: 1e-7 relative change of the peak that scales the objective turned 1.66 into 61).
#: The round is then repeated inside a box |Δφ|_∞ <= r (φ the effective parameters)
#: with r this fraction of the failed step, up to TRUST_RETRIES times; after an
#: accepted step inside a box the next round's box grows by TRUST_GROWTH. A round
#: whose first, unbounded step is accepted (the SEA designs) is unchanged.
TRUST_SHRINK = 0.25
TRUST_RETRIES = 8
TRUST_GROWTH = 2.0
#: The box of a retry after a step that diverged to non-finite values (no size to
#: shrink): a unit in φ moves the closed-loop data by a unit.
TRUST_RADIUS_AFTER_DIVERGENCE = 1.0
#: A port passive at all frequencies may have to be lossless (the SEA: Re Ẑ0 changes sign at
#: 77.5 rad/s for every gain unless Ẑ0 ≡ 0); the descent then ends *near* Ẑ0 = 0, with
#: |Ẑ0| below this fraction of its size at the start, and Gauss-Newton steps on
#: T(jω) - T(0) = 0 (at LOSSLESS_POINTS frequencies) land on it to rounding.
NEAR_LOSSLESS_RTOL = 1e-6
LOSSLESS_POINTS = 40
LOSSLESS_STEPS = 8


@dataclass(frozen=True)
class _Channel:
    """Closed-loop frequency responses of one channel ``w -> z`` and their gradients in K.

    The plant data of the channel: state matrix, control and measurement
    matrices, and the channel's input, output and feedthrough matrices;
    ``bound`` is the gain bound it belongs to (None for a passivity port).
    """

    A: np.ndarray
    Bu: np.ndarray
    Cy: np.ndarray
    Bw: np.ndarray
    Cz: np.ndarray
    Dzw: np.ndarray
    Dzu: np.ndarray
    Dyw: np.ndarray
    bound: object = None

    @classmethod
    def of_bound(cls, problem: SofProblem, channel) -> _Channel:
        """The channel of one gain bound (a :class:`~hinfblocks.synthesis.sof.problem.Channel`)."""
        return cls(problem.plant.A, problem.Bu, problem.Cy, channel.Bw, channel.Cz,
                   channel.Dzw, channel.Dzu, channel.Dyw, channel.bound)

    @classmethod
    def of_port(cls, problem: SofProblem, port) -> _Channel:
        """The channel ``input -> output`` of a passivity bound."""
        plant = problem.plant
        return cls(plant.A, problem.Bu, problem.Cy, plant.B(*port.input), plant.C(*port.output),
                   plant.D(list(port.output), list(port.input)),
                   plant.D(list(port.output), problem.control),
                   plant.D(problem.measured, list(port.input)))

    def closed_matrices(self, K):
        """The closed-loop :math:`(A + B_uKC_y,\\ B_w + B_uKD_{yw},\\ C_z + D_{zu}KC_y,\\
        D_{zw} + D_{zu}KD_{yw})`."""
        return (self.A + self.Bu @ K @ self.Cy, self.Bw + self.Bu @ K @ self.Dyw,
                self.Cz + self.Dzu @ K @ self.Cy, self.Dzw + self.Dzu @ K @ self.Dyw)

    def transfer(self, K, points, gradient: bool):
        """``T(λ)`` at the complex ``points`` and, optionally, ``(L, R)`` with dT/dK = L ⊗ R."""
        A_cl, B_cl, C_cl, D_cl = self.closed_matrices(K)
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
        grid = frequency_grid((lo, top), GRID_POINTS, "log+linear",
                              floor=max(1e-4 * scale, 1e-12))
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
        self.port = port
        self.channel = _Channel.of_port(problem, port)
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
        A_cl, B_cl, C_cl, _ = self.channel.closed_matrices(K)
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
        """The high-frequency weight :math:`(1 + (\\omega/\\omega_n)^2)^{d/2}` (1 in a band)."""
        if not self.order:
            return np.ones_like(omega)
        return (1.0 + (omega / self.scale) ** 2) ** (self.order / 2)

    def dc(self, K, gradient: bool):
        """:math:`T(0)` and (optionally) its gradient in K."""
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
        """Frequencies sampling the port's range, refined around the minima of Re Ẑ0."""
        grid = np.geomspace(self.bottom, self.top, GRID_POINTS)
        if np.isfinite(self.port.range.band[1]):
            grid = np.unique(np.concatenate([grid, np.linspace(self.bottom, self.top,
                                                               GRID_POINTS // 2)]))
        return _refined_grid(grid, lambda w: self.real_part(K, w, False)[0], self.bottom,
                             self.top, maximum=False)

    def feasible(self, K) -> bool:
        """Whether the port is passive at ``K`` (:func:`check_passivity`, :math:`T(0) \\ge 0`)."""
        closed = StateSpace(*self.channel.closed_matrices(K))
        return self.dc(K, False)[0] >= 0 and check_passivity(closed, self.port.range.band).passive

    def near_lossless(self, K) -> bool:
        """Whether :math:`|T(j\\omega) - T(0)|` is below :data:`NEAR_LOSSLESS_RTOL` of its size."""
        omega = np.geomspace(self.bottom, self.top, LOSSLESS_POINTS)
        T, _, _ = self.channel.transfer(K, np.concatenate([[0.0], 1j * omega]), False)
        size = np.abs(T[1:, 0, 0] - T[0, 0, 0]).max()
        return size <= NEAR_LOSSLESS_RTOL * self.size * self.scale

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
        self.channels = [_Channel.of_bound(problem, c) for c in problem.channels()]
        self.ports = [_Port(problem, port, K0, scale) for port in problem.passivity]
        self.T = problem.sample_time

    def exact_peak(self, K) -> float:
        """The objective's level-set band peak at ``K``."""
        bound = self.problem.objective
        return range_peak(_system(self.problem, K, bound), bound.range).value


@dataclass(frozen=True)
class _Term:
    """One block of smooth constraints ``fun(φ) >= 0`` (normalized) and its Jacobian in φ."""

    fun: object
    jac: object


def _slsqp(x0, minimize_t: bool, terms, radius: float | None = None) -> np.ndarray:
    """SLSQP over ``x = (φ, t)``: minimize ``t`` or maximize it, subject to ``terms``.

    ``terms`` are ``(term, a)`` pairs, each the constraints
    :math:`f(\\varphi) - a\\,t \\ge 0`: ``a = 1`` makes ``t`` the smallest
    slack (phase 1 maximizes it), ``a = -1`` with :math:`f = -\\text{peak}` an
    epigraph of the peak (the descent minimizes it), ``a = 0`` a plain constraint.
    A ``radius`` keeps φ in the box :math:`|\\varphi - \\varphi_0|_\\infty \\le r`
    (a trust region); None leaves it free.
    """
    def constraint(term, a):
        def fun(x):
            value = term.fun(x[:-1])
            return value if a == 0 else value - a * x[-1]

        def jac(x):
            J = term.jac(x[:-1])
            return np.hstack([J, np.full((J.shape[0], 1), -float(a) if a else 0.0)])

        return {"type": "ineq", "fun": fun, "jac": jac}

    sign = 1.0 if minimize_t else -1.0

    def objective(x):
        return sign * x[-1]

    def objective_grad(x):
        g = np.zeros_like(x)
        g[-1] = sign
        return g

    bounds = None
    if radius is not None:
        bounds = [(c - radius, c + radius) for c in x0[:-1]] + [(None, None)]
    with np.errstate(all="ignore"):
        result = minimize(objective, x0, jac=objective_grad, bounds=bounds,
                          constraints=[constraint(t, a) for t, a in terms], method="SLSQP",
                          options={"maxiter": SLSQP_ITERATIONS, "ftol": SLSQP_FTOL})
    return result.x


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


@dataclass(frozen=True)
class RefinedGain:
    """What :func:`refine_gain` found.

    Attributes
    ----------
    gain : ndarray
        The refined :math:`K`.
    history : tuple of float
        The worst exact objective peak over the plants at the start of the
        descent and after each accepted round.
    """

    gain: np.ndarray
    history: tuple[float, ...]


class GainRefinement:
    """The local refinement of one gain for a plant set (see the module docstring).

    Three phases, each a method: :meth:`feasibility_phase` moves a start that
    misses a constraint into the feasible set, :meth:`descent` lowers the worst
    exact peak by exchange rounds, and :meth:`lossless_projection` lands nearly
    lossless full-axis ports on exact losslessness. :meth:`run` chains them.

    Parameters
    ----------
    problems : SofProblem or sequence of SofProblem
        One problem, or a plant set (:func:`~hinfblocks.synthesis.sof.two_step.check_plant_set`).
    K0 : array_like
        The start gain.
    """

    def __init__(self, problems, K0):
        self.problems = check_plant_set(problems)
        self.K0 = np.atleast_2d(np.asarray(K0, float))
        self.nominal = self.problems[0]
        self.scale = self.nominal.natural_frequency()
        self.discrete = self.nominal.discrete
        self.sigma_target = (max(self.nominal.decay.sigma, STABILITY_FLOOR * self.scale)
                             + DECAY_SLACK)
        self.plants = [_Plant(p, self.K0, self.scale) for p in self.problems]
        self.radius_cap = SPECTRAL_CAP * max(
            [self.scale] + [_radius(pl.loop, self.K0)[0] for pl in self.plants])
        self.E = effective_parameters(list(self.problems))

    # -- coordinates ------------------------------------------------------------------
    def gain(self, phi) -> np.ndarray:
        """:math:`K_0 + \\mathrm{unvec}(E\\varphi)`."""
        return self.K0 + (self.E @ phi).reshape(self.K0.shape)

    def coordinates(self, K) -> np.ndarray:
        """The φ of ``K`` (least squares; exact for gains reached by the search)."""
        if not self.E.shape[1]:
            return np.zeros(0)
        return np.linalg.lstsq(self.E, (K - self.K0).reshape(-1), rcond=None)[0]

    def exact_peak(self, K) -> float:
        """The worst level-set objective peak over the plants."""
        return max(pl.exact_peak(K) for pl in self.plants)

    # -- feasibility --------------------------------------------------------------------
    def violations(self, K) -> list[str]:
        """What ``K`` misses: decay margin, spectral cap, bounds, ports, gain cap, margin."""
        missed = []
        for index, pl in enumerate(self.plants):
            where = f" (plant {index})" if len(self.plants) > 1 else ""
            missed += [m + where for m in self._plant_violations(pl, K)]
        limit = self.nominal.max_gain
        if limit is not None and np.linalg.norm(K, 2) > limit:
            missed.append(f"gain cap max_gain={limit:g}")
        return missed

    def _plant_violations(self, pl: _Plant, K) -> list[str]:
        missed = []
        if _growth(pl.loop, K, pl.T)[0] > -self.sigma_target + DECAY_SLACK:
            missed.append(f"decay margin sigma={self.nominal.decay.sigma:g}")
        if not self.discrete and _radius(pl.loop, K)[0] > self.radius_cap * (1 + 1e-6):
            missed.append(f"spectral radius cap {self.radius_cap:.3g}")
        for ch in pl.channels[1:]:
            b = ch.bound
            if range_peak(_system(pl.problem, K, b), b.range).value > b.bound:
                missed.append(b.describe())
        missed += [port.port.describe() for port in pl.ports if not port.feasible(K)]
        required = pl.problem.required_margin
        if not missed and required > 0:
            joint = perturbation_margin(pl.loop, K, pl.T).joint
            if joint < required:
                missed.append(f"perturbation margin {joint:.3g} < min_margin={required:g}")
        return missed

    # -- smooth constraint terms ----------------------------------------------------------
    def constraint_terms(self, K) -> list[_Term]:
        """The normalized constraints :math:`g(\\varphi) \\ge 0`, sampled around ``K``."""
        terms = []
        for pl in self.plants:
            terms.append(self._decay_term(pl))
            if not self.discrete:
                terms.append(self._radius_term(pl))
            terms += [self._bound_term(ch, ch.samples(K, self.scale)) for ch in pl.channels[1:]]
            for port in pl.ports:
                terms += self._port_terms(port, port.samples(K))
        if self.nominal.max_gain is not None:
            terms.append(self._gain_cap_term(self.nominal.max_gain))
        return terms

    def _decay_term(self, pl: _Plant) -> _Term:
        def fun(phi):
            return np.array([(-self.sigma_target - _growth(pl.loop, self.gain(phi), pl.T)[0])
                             / self.scale])

        def jac(phi):
            return -(_growth(pl.loop, self.gain(phi), pl.T)[1].reshape(1, -1) @ self.E) / self.scale

        return _Term(fun, jac)

    def _radius_term(self, pl: _Plant) -> _Term:
        cap = self.radius_cap

        def fun(phi):
            return np.array([(cap - _radius(pl.loop, self.gain(phi))[0]) / cap])

        def jac(phi):
            return -(_radius(pl.loop, self.gain(phi))[1].reshape(1, -1) @ self.E) / cap

        return _Term(fun, jac)

    def _bound_term(self, ch: _Channel, w, level=None) -> _Term:
        """``(level - σ_max(T(jω)))/level >= 0`` at the samples ``w`` (a backed-off bound)."""
        level = ch.bound.bound * (1 - BOUND_BACKOFF) if level is None else level

        def fun(phi):
            return (level - ch.response(self.gain(phi), w, False)[0]) / level

        def jac(phi):
            _, dK = ch.response(self.gain(phi), w, True)
            return -(dK.reshape(w.size, -1) @ self.E) / level

        return _Term(fun, jac)

    def _peak_term(self, ch: _Channel, w, f_scale: float) -> _Term:
        """``-σ_max(T(jω))/f_scale`` at the samples: with ``a = -1`` the descent's epigraph."""
        def fun(phi):
            return -(ch.response(self.gain(phi), w, False)[0] / f_scale)

        def jac(phi):
            _, dK = ch.response(self.gain(phi), w, True)
            return -(dK.reshape(w.size, -1) @ self.E) / f_scale

        return _Term(fun, jac)

    def _port_terms(self, port: _Port, w) -> list[_Term]:
        def real_fun(phi):
            real, _ = port.real_part(self.gain(phi), w, False)
            return real / port.size - PASSIVITY_MARGIN_RTOL

        def real_jac(phi):
            _, dK = port.real_part(self.gain(phi), w, True)
            return (dK.reshape(w.size, -1) @ self.E) / port.size

        def dc_fun(phi):
            return np.array([port.dc(self.gain(phi), False)[0] / port.dc_size])

        def dc_jac(phi):
            return (port.dc(self.gain(phi), True)[1].reshape(1, -1) @ self.E) / port.dc_size

        return [_Term(real_fun, real_jac), _Term(dc_fun, dc_jac)]

    def _gain_cap_term(self, cap: float) -> _Term:
        """``(cap - ||K||_2)/cap >= 0``; the gradient of σ_max is :math:`u_1 v_1^T`."""
        def fun(phi):
            return np.array([(cap - np.linalg.norm(self.gain(phi), 2)) / cap])

        def jac(phi):
            U, _, Vh = np.linalg.svd(self.gain(phi))
            return -(np.outer(U[:, 0], Vh[0]).reshape(1, -1) @ self.E) / cap

        return _Term(fun, jac)

    # -- the three phases ----------------------------------------------------------------
    def feasibility_phase(self, K) -> np.ndarray:
        """Phase 1: maximize the smallest normalized slack until ``K`` misses nothing.

        Raises :class:`SynthesisError` naming what is still missed after
        :data:`PHASE1_ROUNDS` rounds.
        """
        missed = self.violations(K)
        for _ in range(PHASE1_ROUNDS if missed else 0):
            phi0 = self.coordinates(K)
            terms = self.constraint_terms(K)
            slack = min(float(np.min(term.fun(phi0))) for term in terms)
            x = _slsqp(np.concatenate([phi0, [slack]]), False, [(t, 1) for t in terms])
            K_new = self.gain(x[:-1])
            if not np.all(np.isfinite(K_new)):
                break
            K = K_new
            missed = self.violations(K)
            if not missed:
                break
        if missed:
            raise SynthesisError(
                "the refinement found no gain meeting " + "; ".join(dict.fromkeys(missed))
                + ": relax these (or shrink the plant set), or start from a design that meets "
                "them"
            )
        return K

    def descent_round(self, K, best: float, radius: float | None = None) -> np.ndarray:
        """One exchange round: SLSQP on the samples refined around ``K`` (peak ``best``).

        ``radius`` bounds the step in the effective parameters (``|Δφ|_∞``); None: free.
        """
        terms = [(self._peak_term(pl.channels[0], pl.channels[0].samples(K, self.scale), best),
                  -1) for pl in self.plants]
        terms += [(t, 0) for t in self.constraint_terms(K)]
        x = _slsqp(np.concatenate([self.coordinates(K), [1.0 + 1e-9]]), True, terms, radius)
        return self.gain(x[:-1])

    def accepted_peak(self, K) -> float:
        """The exact peak at ``K``, or ``inf`` if ``K`` is not finite or misses a constraint."""
        if not np.all(np.isfinite(K)) or self.violations(K):
            return np.inf
        return self.exact_peak(K)

    def trusted_step(self, K, best: float, radius: float | None):
        """A round from ``K`` that lowers the peak below ``best``, shrinking a trust region.

        The first try uses ``radius`` (None: no region); a failed step (worse,
        infeasible or not finite) is retried in a box :data:`TRUST_SHRINK` times
        its size, at most :data:`TRUST_RETRIES` times. Returns ``(K, peak,
        radius)`` with the next round's radius, or None if every try failed.
        """
        phi = self.coordinates(K)
        for _ in range(TRUST_RETRIES + 1):
            K_new = self.descent_round(K, best, radius)
            value = self.accepted_peak(K_new)
            if value < best:
                return K_new, value, None if radius is None else TRUST_GROWTH * radius
            if np.all(np.isfinite(K_new)):
                step = float(np.abs(self.coordinates(K_new) - phi).max(initial=0.0))
            else:
                step = radius or TRUST_RADIUS_AFTER_DIVERGENCE
            radius = TRUST_SHRINK * step
            if radius == 0:
                return None
        return None

    def descent(self, K, max_rounds: int = MAX_ROUNDS) -> tuple[np.ndarray, list[float]]:
        """Exchange rounds from a feasible ``K`` until the exact peak stops improving.

        Each round is a :meth:`trusted_step`. Returns the best gain and the peak
        history (start, then each accepted round).
        """
        best_K, best = K, self.exact_peak(K)
        history = [best]
        floor = objective_floor(self.nominal)
        radius = None
        for _ in range(max_rounds):
            if best <= floor:
                break
            step = self.trusted_step(best_K, best, radius)
            if step is None:
                break
            best_K, value, radius = step
            improved = value < best * (1 - REFINE_RTOL)
            best = value
            history.append(best)
            if not improved:
                break
        return best_K, history

    def lossless_projection(self, K):
        """Gauss-Newton from ``K`` onto :math:`T_\\pi(j\\omega) \\equiv T_\\pi(0)` (full-axis port).

        Only tried when those ports are already nearly lossless at ``K``
        (:data:`NEAR_LOSSLESS_RTOL`); returns the projected gain, or None.
        """
        ports = [port for pl in self.plants for port in pl.ports
                 if port.port.range.kind == "full"]
        if not ports or not all(port.near_lossless(K) for port in ports):
            return None
        for _ in range(LOSSLESS_STEPS):
            parts = [port.dynamic_residual(K, True) for port in ports]
            residual = np.concatenate([r for r, _ in parts])
            if np.abs(residual).max() <= 1e-15:
                break
            J = np.vstack([j for _, j in parts]) @ self.E
            step = np.linalg.lstsq(J, -residual, rcond=None)[0]
            K = K + (self.E @ step).reshape(K.shape)
        return K

    def run(self, max_rounds: int = MAX_ROUNDS) -> RefinedGain:
        """Feasibility phase, descent, lossless projection: the :class:`RefinedGain`."""
        K = self.feasibility_phase(self.K0)
        best_K, history = self.descent(K, max_rounds)
        best = history[-1]
        lossless = self.lossless_projection(best_K)
        if lossless is not None and not self.violations(lossless):
            value = self.exact_peak(lossless)
            if value <= best * (1 + BOUND_BACKOFF):
                best_K = lossless
                history.append(value)
        return RefinedGain(best_K, tuple(history))


def refine_gain(problem, K0, *, max_rounds: int = MAX_ROUNDS) -> RefinedGain:
    """Locally minimize the objective's worst band peak over the plants from ``K0``.

    ``problem`` is a :class:`SofProblem` or a sequence of them (a plant set:
    one gain for all, see :func:`~hinfblocks.synthesis.sof.two_step.check_plant_set`).
    A ``K0`` that misses the decay margin, a constraint bound, a passivity
    bound, the gain cap or the perturbation margin on some plant is first
    moved into the feasible set; :class:`SynthesisError` if that fails (the
    message names what is missed). See :class:`GainRefinement`.
    """
    return GainRefinement(problem, K0).run(max_rounds)


def _system(problem: SofProblem, K, bound=None):
    bound = bound or problem.objective
    return channel_system(lft_lower(problem.plant, K, problem.measured, problem.control), bound)


def _start_gain(problem: SofProblem, start, gamma, stats: SolverStats, notes: list):
    """The start gain of :func:`refined_synthesis` (the heuristic's design by default)."""
    if start is None:
        start = two_step_synthesis(problem.without_passivity(), gamma)
    if isinstance(start, SofResult):
        stats.merge(start.solver_stats)
        notes.append(f"start: {start.method} design with verified peak "
                     f"{start.verified_value:.6g}")
        return start.gain
    return np.atleast_2d(np.asarray(start, float))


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
        :func:`~hinfblocks.synthesis.sof.two_step.two_step_synthesis` design (at ``gamma``).
        A start that misses a margin or bound is moved into the feasible set first.
    gamma : float, optional
        Starting level for that heuristic design.
    max_rounds : int
        Exchange rounds of the descent.
    method : str
        The ``method`` recorded in the result.

    Returns
    -------
    SofResult
        ``design_level`` is the verified peak plus the smallest slack GKYP
        certifies; ``gamma_history`` the exact peak after each exchange round.
        If the refined gain fails verification but the start passes it on
        ``problem``, the start's result is returned with a note (a certified
        start never ends in a :class:`~hinfblocks.synthesis.errors.VerificationError`).

    Examples
    --------
    A lightly damped mode, position measured, force applied; the band 0-1 rad/s:

    >>> from hinfblocks.synthesis.lmi.gkyp import FrequencyRange
    >>> from hinfblocks.synthesis.sof.problem import GainBound
    >>> from hinfblocks.synthesis.systems.plant import GeneralizedPlant
    >>> plant = GeneralizedPlant.from_blocks(
    ...     [[0.0, 1.0], [-2.0, -0.5]], B={"w": [[0.0], [1.0]], "u": [[0.0], [1.0]]},
    ...     C={"z": [[1.0, 0.0], [0.0, 0.0]], "y": [[1.0, 0.0]]},
    ...     D={("z", "u"): [[0.0], [0.1]]},
    ...     inputs=[("w", 1), ("u", 1)], outputs=[("z", 2), ("y", 1)])
    >>> design = refined_synthesis(SofProblem(plant, GainBound("z", "w", FrequencyRange.low(1.0))))
    >>> design.certified, design.stable, design.verified_value <= design.design_level
    (True, True, True)
    >>> design.margins.joint > 1e-6
    True
    """
    begin = time.perf_counter()
    stats = SolverStats()
    notes = []
    K0 = _start_gain(problem, start, gamma, stats, notes)
    refined = refine_gain(problem, K0, max_rounds=max_rounds)
    loop, _ = problem.decay_loop()
    claimed = [None] + [c.bound for c in problem.constraints]
    floor = objective_floor(problem)
    moved = movable_poles(loop, refined.gain)
    if moved.size:
        notes.append(f"rightmost movable pole {moved[0]:.6g}")
    try:
        return sof_result(problem, refined.gain, claimed, method=method, stats=stats,
                          iterations=len(refined.history) - 1, history=refined.history,
                          start_time=begin, loop=loop, notes=notes, floor=floor)
    except VerificationError as error:
        note = f"the refined gain failed verification ({error}); the start is returned"
        try:
            return sof_result(problem, K0, claimed, method=method, stats=stats, iterations=0,
                              history=refined.history[:1], start_time=begin, loop=loop,
                              notes=notes[:1] + [note], floor=floor)
        except VerificationError:
            raise error from None

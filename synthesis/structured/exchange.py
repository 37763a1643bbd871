"""The polish of one start: sparse exchange rounds of SLSQP on the active peaks.

Near a minimizer the soft objective :math:`f(\\theta) = \\max_g \\max_{\\omega}
\\sigma_{\\max}(T_g(j\\omega;\\theta))/s_g` is attained at several frequencies at once (and on
several plants), where a BFGS on :math:`f` alone zigzags. Each round here samples every goal
at the local maxima of its :math:`\\sigma_{\\max}` within :data:`ACTIVE_RATIO` of its peak
(:meth:`~.objective.StructuredLoop.goal_pieces`, refined to the exact local maxima) and at
:data:`NEIGHBOUR_OFFSETS` around each, and solves the smooth sampled problem

.. math::

    \\min_{\\varphi, t}\\ t \\quad \\text{s.t.}\\quad
    \\sigma_{\\max}(T_g(j\\omega_{gj};\\theta(\\varphi)))/s_g \\le t, \\quad
    \\text{hard goals} \\le 1 - \\beta, \\quad
    \\mathrm{Re}\\,\\lambda_k + \\text{shift} \\le -\\epsilon \\ (\\text{every pole } k), \\quad
    |\\lambda|_{\\max} \\le \\text{cap}

by SLSQP in whitened coordinates :math:`\\theta = \\theta_0 + V S^{-1}\\varphi` (the singular
directions of the map from θ to the closed-loop data, so that SLSQP's first steps are scaled;
directions the loops do not see are dropped). SLSQP asks the constraints' values at every
point and their Jacobians at about half of them: the values alone form only :math:`T` and its
largest singular value. The exact level-set objective then decides: a round that does not
lower it (or breaks a constraint, or whose SLSQP fails in the eigensolver) is repeated inside a
box :math:`\\|\\varphi\\|_\\infty \\le r` shrinking by :data:`TRUST_SHRINK` (a trust region;
the first box at most that factor times the controller's own size in these coordinates: an
unbounded round's step can be 10⁵ times it, COMPleib REA1), and the rounds stop when one gains
less than :data:`EXCHANGE_RTOL` and so does the next, solved in units of its box (a flat valley
stalls SLSQP's first, unscaled solve: :func:`exchange_polish`), or after
:data:`POLISH_ITERATIONS` SLSQP iterations in all.
This is the exchange scheme of :mod:`hinfblocks.synthesis.sof.refine` with a handful of
samples per peak instead of a grid over the band, so that a round costs little more than the
peaks it samples.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize

from ..sof.refine import (
    NEIGHBOUR_OFFSETS,
    SLSQP_FTOL,
    TRUST_GROWTH,
    TRUST_RADIUS_AFTER_DIVERGENCE,
    TRUST_SHRINK,
)
from .engine import HARD_LEVEL, LocalResult, StructuredProblem

__all__ = ["ACTIVE_RATIO", "LIMITED_ROUND_UNIT", "POLISH_ITERATIONS", "ExchangeResult",
           "exchange_polish", "polish_start"]

#: Local maxima within this ratio of a goal's peak are sampled: one 10 % below the peak can
#: become the peak within a round.
ACTIVE_RATIO = 0.9
#: Points of the modal grid (:meth:`~.objective.StructuredLoop.goal_pieces`' grid) whose
#: value is at least this fraction of the peak are samples too: they keep a round's SLSQP
#: from raising the response between the peaks; lower ones cannot reach the peak in a round.
GRID_RATIO = 0.5
#: Hard goals are imposed on the samples this much (relative) below the level the exact check
#: asks (:data:`~.engine.HARD_LEVEL`): the exact peak between samples can be higher.
SAMPLE_BACKOFF = 1e-4
#: The poles' bound in a round: ``-POLE_SLACK * (1 + σ)`` (the exact check asks ``c < 0``).
POLE_SLACK = 1e-9
#: Stop when a round lowers the exact objective by less than this (relative).
EXCHANGE_RTOL = 1e-6
#: Rounds of a polish, SLSQP iterations per round, and failed rounds retried in a smaller
#: box (the samples around each peak, SLSQP's tolerance and the box's shrink and growth are
#: the refinement's: :data:`~hinfblocks.synthesis.sof.refine.NEIGHBOUR_OFFSETS`,
#: ``SLSQP_FTOL``, ``TRUST_SHRINK``, ``TRUST_GROWTH``).
#: 300 iterations: SLSQP rebuilds its Hessian each round, and on COMPleib DIS1, DIS3, DIS4 and
#: AC3 100 ended every round at the limit with the polish 0.02–0.6 % above the refinement's γ;
#: with 300 all but DIS4 reach it or go below (the 27 problems: 29 s → 37 s). 20 rounds: on
#: TF1 each round lowers γ by about 3e-4 in some 60 iterations, and 12 stopped it at 0.38041,
#: 20 at 0.37846 (0.6 s more); the iteration budget bounds the others.
MAX_ROUNDS = 20
SLSQP_ITERATIONS = 300
#: SciPy's SLSQP status for "Iteration limit reached".
SLSQP_ITERATION_LIMIT = 9
TRUST_RETRIES = 6
#: SLSQP iterations of a whole polish (its rounds and retries): on the 27 small COMPleib
#: problems every polish but HE3's used at most 2037; HE3's took 3940 (10 s) for γ 0.80538,
#: and 2400 give 0.80549 in 6.4 s (the refinement: 0.8332).
POLISH_ITERATIONS = 2400
#: A failed round's step below this fraction of the controller's own size (in the whitened
#: coordinates) ends the round: the sampled problem is solved to rounding at θ, and retries in
#: smaller boxes (each up to :data:`SLSQP_ITERATIONS`) would only spend the budget.
NEGLIGIBLE_STEP = 1e-9
#: A round that gains less than :data:`EXCHANGE_RTOL` with its first SLSQP step below this
#: fraction of its box stalled on SLSQP's tolerance (:func:`exchange_polish`), and the next
#: round is solved in units of the box; otherwise it converged (COMPleib NN4 and REA1 stall at
#: 3e-8 to 3e-6 of their boxes).
STALLED_STEP = 1e-3
#: SLSQP iterations of a round solved in units of its box: on NN4 and REA1 such a round fills
#: the box in 30-300 iterations and gains 2e-6 to 4e-4 (a plain round's steps stay 1e-6 of
#: it); 40 keep 0.9 of the gain (NN4 1.35932 → 1.35871 instead of 1.35865, REA1 0.86638 →
#: 0.86554 instead of 0.86552) at a fifth of its cost (the two 0.45 s slower, not 2.2 s).
BOXED_ITERATIONS = 40
#: A round whose SLSQP ends at its iteration limit has walked a long valley from the identity
#: Hessian, its steps growing only as fast as SLSQP learns the curvature; the next round is
#: solved in units of this fraction of the step it took (:math:`\\varphi = u\\psi`,
#: :meth:`_Round.solve`), so that its first steps have that scale. On COMPleib DIS4 every
#: round ended at its limit gaining 1e-3 or less, the steps growing to some 500 units as the
#: gain grew; in units of 0.3 × the last step the polish reaches γ 0.73158 instead of 0.73278
#: (AC3 3.39936 instead of 3.39998, DIS3 1.06113 instead of 1.06135, NN4 1.358666 instead of
#: 1.358709; lower or equal on all 27 problems, 28.9 → 33.7 s before the evaluation was made
#: faster). The fraction is a measured choice, and DIS4's γ is sensitive to it: 0.2 and 0.5
#: lower the same problems but leave DIS4 at 0.73244 (the two-step heuristic refined: 0.73223).
#: A boxed round (after a stall) that gains at its :data:`BOXED_ITERATIONS` limit counts too:
#: its step then sets the unit of the plain round after it (as measured above).
LIMITED_ROUND_UNIT = 0.3
#: Singular values of the θ-to-closed-loop map below this fraction of the largest are
#: directions the loops do not see.
WHITENING_RTOL = 1e-9


@dataclass(frozen=True)
class ExchangeResult:
    """The polished θ, its exact objective, the rounds run and why they stopped."""

    x: np.ndarray
    f: float
    rounds: int
    evaluations: int
    reason: str


def exact_value(problem: StructuredProblem, theta) -> float:
    """The soft objective at θ, ``inf`` where the pole constraint or a hard goal fails."""
    if not problem.admissible(theta):
        return np.inf
    return problem.goal_max(theta, False, gradient=False)[0]


def _whitening(problem: StructuredProblem, theta) -> tuple[np.ndarray, float]:
    """``V S^{-1}`` of the map θ ↦ closed-loop data (B₂ΩC₂, B₂ΩD₂₁, D₁₂ΩC₂, D₁₂ΩD₂₁) at θ, and
    the size of θ itself in those coordinates, :math:`\\lVert S V^T \\theta\\rVert_\\infty`
    (the controller's own share of the closed-loop data)."""
    derivatives = problem.structure.omega_derivatives(theta)
    columns = []
    for loop in problem.loops:
        blocks = [(loop.B2, loop.C2), (loop.B2, loop.D21), (loop.D12, loop.C2),
                  (loop.D12, loop.D21)]
        columns.append(np.concatenate([
            np.einsum("ar,prc,cb->pab", left, derivatives, right).reshape(len(derivatives), -1)
            for left, right in blocks if left.size and right.size], axis=1))
    J = np.concatenate(columns, axis=1).T
    _, S, Vt = np.linalg.svd(J, full_matrices=False)
    keep = S > WHITENING_RTOL * S.max(initial=0.0)
    own = float(np.abs(S[keep] * (Vt[keep] @ theta)).max(initial=0.0))
    return Vt[keep].T / S[keep], own


class _Round:
    """The sampled problem of one round, in whitened coordinates around θ₀."""

    def __init__(self, problem: StructuredProblem, theta0):
        self.problem, self.theta0 = problem, np.asarray(theta0, float)
        self.W, self.own = _whitening(problem, self.theta0)
        self.soft, self.hard = self._samples(False), self._samples(True)
        p = problem
        # every pole of every loop: with only the slowest ones a round's SLSQP walks along a
        # flat valley until a pole it does not see crosses, and the exact check rejects it
        self.poles = _pole_rows(p)
        self._cache = (None, None, {})

    def _samples(self, hard: bool):
        """``[(loop, goal, frequencies, axis)]`` of the soft or hard goals (``axis``: the
        frequencies' :func:`_axis`, formed once for the round's evaluations)."""
        rows = []
        for loop in self.problem.loops:
            for goal in loop.goals:
                if goal.hard != hard:
                    continue
                pieces = loop.goal_pieces(self.theta0, goal, ACTIVE_RATIO)
                if not pieces:  # not finite here: nothing to sample
                    continue
                peaks = np.array([p.frequency for p in pieces], float)
                grid = loop.piece_grid(self.theta0, goal)
                values = loop.grid_sigma(self.theta0, goal, grid) / goal.scale
                grid = grid[values >= GRID_RATIO * max(p.value for p in pieces)]
                omegas = np.union1d(_around(peaks, goal.band), grid)
                rows.append((loop, goal, omegas, _axis(omegas)))
        return rows

    def theta(self, phi) -> np.ndarray:
        return self.theta0 + self.W @ phi

    def evaluate(self, phi, gradient: bool = True):
        """``(soft values, soft Jacobian, hard slacks, hard Jacobian, pole slacks, Jacobian)``
        at φ, the Jacobians ``None`` without ``gradient`` (cached for the last φ: SLSQP asks
        the values and then, at about half of its points, the Jacobians)."""
        key = np.asarray(phi).tobytes()
        cached_key, cached, cached_responses = self._cache
        if cached_key != key or (gradient and cached[1] is None):
            # the responses of a value call at this φ, which its gradient call reuses (kept
            # with the cache entry they belong to, so that no other φ's can be read)
            known = cached_responses if cached_key == key else {}
            responses: dict = {}
            theta = self.theta(phi)
            n = theta.size
            soft, soft_j = _stack([self._sampled(k, row, theta, gradient, known, responses)
                                   for k, row in enumerate(self.soft)], n, gradient)
            hard, hard_j = _stack([self._sampled(-1 - k, row, theta, gradient, known,
                                                 responses)
                                   for k, row in enumerate(self.hard)], n, gradient)
            poles, poles_j = self._pole_values(theta, gradient)
            values = (soft, HARD_LEVEL - SAMPLE_BACKOFF - hard, poles)
            jacobians = (soft_j @ self.W, -hard_j @ self.W, poles_j.reshape(-1, n) @ self.W) \
                if gradient else (None, None, None)
            self._cache = (key, (values[0], jacobians[0], values[1], jacobians[1], values[2],
                                 jacobians[2]), responses)
        return self._cache[1]

    @staticmethod
    def _sampled(index: int, row, theta, gradient: bool, known: dict, responses: dict):
        """:func:`_sampled` of one ``(loop, goal, frequencies, axis)`` row, its responses
        stored under ``index`` in ``responses`` for a gradient call at the same θ (``known``: a
        value call's)."""
        loop, goal, omegas, axis = row
        values, grads, responses[index] = _sampled(loop, goal, omegas, theta, gradient,
                                                   known.get(index), axis)
        return values, grads

    def _pole_values(self, theta, gradient: bool = True):
        """``-(Re λ + shift) - slack`` of the constrained poles (≥ 0 to hold) and gradients
        (``None`` without ``gradient``)."""
        p = self.problem
        slack = POLE_SLACK * (1.0 + p.sigma)
        values, grads = [], []  # arrays of values and of gradient rows, concatenated once
        for loop, shift in self.poles:
            # all n (a pair twice: SLSQP needs a constant count), sorted: row k is the k-th
            # real part, continuous in θ, where LAPACK's order can permute the rows between
            # evaluations
            w = loop._eigen(theta)[0]
            order = np.argsort(w.real, kind="stable")
            values.append(-(w.real[order] + shift) - slack)
            if gradient:
                grads.append(-loop.pole_gradients(theta, order))
        if np.isfinite(p.cap):
            for loop in p.decay_loops:
                radius, g = loop.spectral_radius(theta, gradient)
                values.append(np.array([(p.cap - radius) / p.cap]))
                if gradient:
                    grads.append((-g / p.cap)[None])
        if p.damping > 0:  # every pole in the sector ζ|λ| + Re λ < 0
            for loop in p.decay_loops:
                w = loop._eigen(theta)[0]
                modulus = np.abs(w)
                sector = p.damping * modulus + w.real
                order = np.argsort(sector, kind="stable")  # sorted, as the poles above
                values.append(-sector[order] - slack)
                if gradient:
                    unit = np.divide(w, modulus, out=np.zeros_like(w), where=modulus > 0)
                    grads.append(-loop.pole_gradients(theta, order,
                                                      1.0 + p.damping * unit[order]))
        values = np.concatenate(values) if values else np.zeros(0)
        if not gradient:
            return values, None
        return values, np.concatenate(grads).reshape(len(values), -1) if grads else \
            np.zeros((0, theta.size))

    def solve(self, t0: float, radius: float | None, max_iterations: int = SLSQP_ITERATIONS,
              unit: float = 1.0) -> tuple[np.ndarray, int, bool]:
        """SLSQP on the round's sampled problem from φ = 0 (the peaks over ``t0``, so that
        its tolerance is relative) inside the box ``radius`` (none: ``None``); the φ it ends
        at, its iterations and whether it stopped at ``max_iterations`` (SLSQP's status 9, not
        a count: SLSQP can converge on its last allowed iteration). SLSQP's variable is φ in
        units of ``unit``, :math:`\\varphi = u\\psi`, so that its first Hessian (the
        identity) has that scale: the box's own size for a round after a stalled one, a
        fraction of the last step after one that ended at its iteration limit (see
        :func:`exchange_polish`)."""
        r = self.W.shape[1]
        scale = float(unit)

        def phi(x):
            return scale * x[:-1]

        # one constraint function for SLSQP (the soft samples, the hard ones, the poles: the
        # vector and Jacobian SciPy would stack from three, at one evaluation lookup a call)
        present = [k for k in (2, 4) if len(self.evaluate(np.zeros(r), False)[k])]

        def values(x):
            v = self.evaluate(phi(x), False)
            return np.concatenate([x[-1] - v[0] / t0] + [v[k] for k in present])

        def jacobian(x):
            v = self.evaluate(phi(x))
            blocks = [np.hstack([-scale * v[1] / t0, np.ones((len(v[0]), 1))])]
            blocks += [np.hstack([scale * v[k + 1], np.zeros((len(v[k]), 1))])
                       for k in present]
            return np.concatenate(blocks, axis=0)

        constraints = [{"type": "ineq", "fun": values, "jac": jacobian}]
        bounds = None if radius is None else [(-radius / scale, radius / scale)] * r + \
            [(None, None)]
        iterations = [0]

        def count(_):
            iterations[0] += 1

        try:
            with np.errstate(all="ignore"):
                found = minimize(lambda x: x[-1], np.append(np.zeros(r), 1.0),
                                 jac=lambda x: np.append(np.zeros(r), 1.0), method="SLSQP",
                                 constraints=constraints, bounds=bounds, callback=count,
                                 options={"maxiter": max_iterations, "ftol": SLSQP_FTOL})
        except (np.linalg.LinAlgError, ValueError) as error:
            if not _overflowed(error):
                raise
            # SLSQP stepped where the closed loop's data overflow (its eigensolver fails): a
            # failed attempt, charged the iterations it ran
            return np.full(r, np.nan), max(iterations[0], 1), False
        return phi(found.x), int(found.nit), found.status == SLSQP_ITERATION_LIMIT


def _pole_rows(problem: StructuredProblem) -> list:
    """``[(loop, shift)]``: every loop whose poles a round bounds by ``Re λ ≤ -shift``, the
    decay loops with the decay margin and all loops with the floor, each loop once with the
    larger shift (a decay loop that is a goal loop, :func:`~.design._structured_problem`,
    would otherwise give each pole twice: the same rows, one of them never active)."""
    shifts: dict[int, list] = {}
    for loop, shift in [(d, problem.sigma) for d in problem.decay_loops] + \
            [(f, problem.floor) for f in problem.loops]:
        entry = shifts.setdefault(id(loop), [loop, shift])
        entry[1] = max(entry[1], shift)
    return [tuple(entry) for entry in shifts.values()]


def _stack(parts, n: int, gradient: bool = True):
    """Concatenated values and gradient rows (``n`` columns; ``None`` without ``gradient``) of
    several sampled goals."""
    if not parts:
        return np.zeros(0), np.zeros((0, n)) if gradient else None
    values = np.concatenate([v for v, _ in parts])
    return values, np.concatenate([g for _, g in parts], axis=0) if gradient else None


def _around(peaks: np.ndarray, band) -> np.ndarray:
    lo, hi = band
    finite = peaks[np.isfinite(peaks)]
    near = np.concatenate([finite * (1 + d) for d in NEIGHBOUR_OFFSETS] + [peaks])
    return np.unique(near[(near >= lo) & (near <= hi)])


def _sampled(loop, goal, omegas: np.ndarray, theta, gradient: bool = True, known=None,
             axis=None):
    """``(σ_max/scale, θ-gradient rows, parts)`` of one goal at the sampled frequencies (the
    gradient ``None`` without ``gradient``: only :math:`T` is formed, and only its largest
    singular value); ``parts``: :math:`T`, its Gram matrix and the modal products of
    :func:`_responses` at this θ, which a gradient call at the same θ passes back as
    ``known``; ``axis``: the frequencies' :func:`_axis` if formed already."""
    parts = {} if known is None else known
    if not gradient:
        T = _responses(loop, goal, omegas, theta, closed_only=True, known=parts, axis=axis)[0]
        return _top_singular(T, vectors=False, known=parts)[0] / goal.scale, None, parts
    T, L, M = _responses(loop, goal, omegas, theta, known=parts, axis=axis)
    S, u, v = _top_singular(T, vectors=True, known=parts)
    a = np.einsum("fp,fpm->fm", u.conj(), L)
    b = np.einsum("fyq,fq->fy", M, v)
    G = np.real(a[:, :, None] * b[:, None, :])
    return S / goal.scale, loop.theta_rows(theta, G) / goal.scale, parts


def _top_singular(T: np.ndarray, vectors: bool, known: dict | None = None):
    """``(σ_max, u, v)`` of each matrix of the stack ``T`` (``u``, ``v`` ``None`` without
    ``vectors``), from the Hermitian eigenproblem of the smaller Gram matrix
    :math:`T^H T` or :math:`T T^H` (about half an SVD's time for the stacks of the rounds;
    :math:`\\sigma_{\\max} = \\sqrt{\\lambda_{\\max}}` to relative rounding, and the top
    pair as well determined as by an SVD), a norm for a row or a column. ``known``: a dict
    that keeps the Gram matrix of this ``T`` (a value call's, for its gradient call)."""
    f, p, m = T.shape
    if m == 1 or p == 1:
        S = np.linalg.norm(T.reshape(f, -1), axis=1)
        if not vectors:
            return S, None, None
        unit = T.reshape(f, -1) / np.where(S > 0, S, 1.0)[:, None]
        ones = np.ones((f, 1))
        return (S, unit, ones) if m == 1 else (S, ones, unit.conj())
    left = p < m  # the Gram matrix on the smaller side
    known = {} if known is None else known
    gram = known.get("gram")
    if gram is None:
        gram = known["gram"] = T @ np.swapaxes(T.conj(), 1, 2) if left else \
            np.swapaxes(T.conj(), 1, 2) @ T
    if not vectors:
        return np.sqrt(np.maximum(np.linalg.eigvalsh(gram)[:, -1], 0.0)), None, None
    w, V = np.linalg.eigh(gram)
    S, top = np.sqrt(np.maximum(w[:, -1], 0.0)), V[:, :, -1]
    scale = np.where(S > 0, S, 1.0)[:, None]
    if left:
        return S, top, np.einsum("fpm,fp->fm", T.conj(), top) / scale
    return S, np.einsum("fpm,fm->fp", T, top) / scale, top


#: The largest order whose stacked products :func:`_rows_times` forms as one product of rows:
#: up to it each entry was the same dot product as in the stacked product (bitwise, on every
#: stack shape tried with more than one row per matrix, n ≤ 100, with this machine's OpenBLAS
#: kernel); beyond, that BLAS split the sum over the order into blocks differently for the two
#: shapes (differences at n = 130). Another BLAS or CPU kernel may round the two differently:
#: the same product to rounding, not necessarily bit for bit.
FLAT_PRODUCT_MAX_ORDER = 64


def _axis(omegas: np.ndarray) -> tuple:
    """``(finite, every, none, jω)``: which frequencies are finite, whether all or none are,
    and :math:`j\\omega` of the finite ones as a column (what :func:`_responses` forms of
    the frequencies at every θ)."""
    finite = np.isfinite(omegas)
    return finite, bool(finite.all()), not finite.any(), 1j * omegas[finite, None]


def _responses(loop, goal, omegas: np.ndarray, theta, closed_only: bool = False, known=None,
               axis=None):
    """:math:`T = C_z R B_w + D_{zw}`, :math:`L = C_z R B_2 + D_{12}` and
    :math:`M = C_2 R B_w + D_{21}` at each ω, :math:`R = (j\\omega I - A_{cl})^{-1}`
    (``L`` and ``M`` ``None`` with ``closed_only``; ``known``: a dict of :math:`T` and the
    modal products of an earlier call at this θ, filled by this one: the same values;
    ``axis``: :func:`_axis` of the frequencies if formed already).

    From the closed loop's eigendecomposition (:math:`R = V (j\\omega - \\Lambda)^{-1}
    V^{-1}`, shared with the pole constraints: O(n) per frequency) unless an eigenvalue's
    condition number exceeds :data:`~.objective.MODAL_CONDITION_LIMIT`, then by one solve
    per frequency.
    """
    A, B_w, C_z, D_zw, D12, D21 = loop.goal_matrices_at(theta, goal)
    known = {} if known is None else known
    finite, every, none, jw = _axis(omegas) if axis is None else axis
    formed = "T" in known
    if not formed:
        known["T"] = np.empty((omegas.size, *D_zw.shape), complex)
        if not every:
            known["T"][~finite] = D_zw
    T = known["T"]
    L = M = None
    if not closed_only:
        L, M = np.empty((omegas.size, *D12.shape), complex), \
            np.empty((omegas.size, *D21.shape), complex)
        if not every:
            L[~finite], M[~finite] = D12, D21
    if none:
        return T, L, M
    w, left, vr, modal = loop.modal_parts(theta)
    if modal:
        if "modal" not in known:
            r = 1.0 / (jw - w[None, :])
            known["modal"] = (r, (C_z @ vr)[None] * r[:, None, :], left @ B_w)
        r, CzVr, WBw = known["modal"]
        if not formed:
            _fill(T, finite, every, _rows_times(CzVr, WBw) + D_zw)
        if not closed_only:
            _fill(L, finite, every, _rows_times(CzVr, left @ loop.B2) + D12)
            _fill(M, finite, every, _rows_times((loop.C2 @ vr)[None] * r[:, None, :], WBw) + D21)
        return T, L, M
    pencil = jw[:, :, None] * np.eye(loop.n) - A
    rhs = B_w if closed_only else np.concatenate([B_w, loop.B2], axis=1)
    X = np.linalg.solve(pencil, np.broadcast_to(rhs, (jw.shape[0], *rhs.shape)))
    Xw = X[:, :, :B_w.shape[1]]
    if not formed:
        _fill(T, finite, every, C_z @ Xw + D_zw)
    if not closed_only:
        Xu = X[:, :, B_w.shape[1]:]
        _fill(L, finite, every, C_z @ Xu + D12)
        _fill(M, finite, every, loop.C2 @ Xw + D21)
    return T, L, M


def _rows_times(stack: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """``stack @ matrix`` for a stack ``(f, p, n)`` and one matrix ``(n, m)``: one product of
    the ``(f p, n)`` rows when ``p > 1`` and ``n <= FLAT_PRODUCT_MAX_ORDER`` (a third of the
    stacked product's time on the rounds' stacks, one BLAS call instead of f: the same
    numbers, each entry the same dot product over ``n``), else the stacked product (with one
    row, numpy's stacked product is a matrix-vector product, whose rounding differs)."""
    f, p, n = stack.shape
    if p == 1 or n > FLAT_PRODUCT_MAX_ORDER:
        return stack @ matrix
    return (stack.reshape(f * p, n) @ matrix).reshape(f, p, matrix.shape[1])


def _fill(stack: np.ndarray, finite: np.ndarray, every: bool, values: np.ndarray) -> None:
    """``stack[finite] = values``, a plain copy when every frequency is finite."""
    if every:
        stack[...] = values
    else:
        stack[finite] = values


def exchange_polish(problem: StructuredProblem, theta0, max_rounds: int = MAX_ROUNDS
                    ) -> ExchangeResult:
    """Exchange rounds from a feasible ``theta0`` until the exact objective stops falling.

    A round that lowers it by less than :data:`EXCHANGE_RTOL` has *stalled*, which is not
    yet convergence: SLSQP starts from the identity Hessian in the whitened coordinates, and
    along a flat valley (a peak that a large change of the controller barely moves: COMPleib
    NN4 and REA1, whose γ keeps falling as the gain and the poles grow) its first steps are
    the size of the gradient (1e-5 on NN4), so that after a few iterations a change of
    :math:`t` below ``SLSQP_FTOL`` ends it with a step 1e-6 of the box it would fill. The
    round after one that stalled so (its first step below :data:`STALLED_STEP` of its box) is
    therefore solved in units of its box (:math:`\\varphi = r\\psi`, :meth:`_Round.solve`,
    whose steps then fill it; at most :data:`BOXED_ITERATIONS` iterations), and the polish
    converges when that round stalls too, or when a round stalls at a step its box or the
    exact check cut short (HE3's); a boxed round that gains is followed by plain rounds
    again. (Boxed rounds throughout reach NN4's and REA1's γ too, but change the paths
    elsewhere: HE3's γ 1e-3 and TF1's 1e-4 higher, the 27 problems 4 s slower.) The same
    valleys make a round that gains end at its iteration limit, its steps still growing: the
    round after it is solved in units of :data:`LIMITED_ROUND_UNIT` times its step.
    """
    theta = np.asarray(theta0, float).copy()
    f = exact_value(problem, theta)
    if not np.isfinite(f):
        return ExchangeResult(theta, f, 0, 1, "infeasible start")
    evaluations, radius, reason, rounds = 1, None, "round limit", 0
    budget = [POLISH_ITERATIONS]
    boxed = False  # whether this round solves in units of its box (after a stalled round)
    unit = 1.0  # SLSQP's unit of φ in a plain round (a fraction of a limited round's step)
    while rounds < max_rounds:
        rounds += 1
        try:
            step = _trusted_round(problem, theta, f, radius, budget, boxed, unit)
        except (np.linalg.LinAlgError, RuntimeError, ArithmeticError, ValueError) as error:
            if isinstance(error, ValueError) and not _overflowed(error):
                raise
            # a round's sampling failed (a level set or eigensolver at θ): the rounds so far
            # stand
            reason = f"round {rounds} failed ({error})"
            break
        evaluations += step.attempts
        if step.theta is None:
            reason = "no round lowered the objective" if budget[0] > 0 else \
                "iteration budget spent"
            break
        offered, radius = radius, step.radius
        gained = f - step.f
        theta, f = step.theta, step.f
        unit = LIMITED_ROUND_UNIT * step.size if step.limited else 1.0
        unit = unit if np.isfinite(unit) and unit > 0 else 1.0
        if gained > EXCHANGE_RTOL * max(abs(f), 1e-300):
            boxed = False
            continue
        if boxed or not step.first <= STALLED_STEP:
            reason = "converged"
            break
        # SLSQP stalled far inside the box: the next round is solved in units of it, the box
        # it offered (its retries shrank only because SLSQP stalled in them too)
        boxed, radius = True, max(radius, offered)
    return ExchangeResult(theta, f, rounds, evaluations, reason)


@dataclass(frozen=True)
class _RoundStep:
    """What one round did: its accepted θ and exact value (θ ``None`` if no attempt lowered
    the objective), the next round's box, the attempts made, the first attempt's step over
    its box (``inf`` without a box), the accepted step's :math:`\\lVert\\varphi
    \\rVert_\\infty` and whether its SLSQP ended at its iteration limit."""

    theta: np.ndarray | None
    f: float
    radius: float | None
    attempts: int
    first: float
    size: float = 0.0
    limited: bool = False


def _trusted_round(problem: StructuredProblem, theta, f: float, radius, budget: list,
                   boxed: bool = False, unit: float = 1.0) -> _RoundStep:
    """One round from θ, retried in shrinking boxes until an attempt lowers ``f``.

    ``budget``: ``[SLSQP iterations left]`` of the polish, spent here; ``boxed``: SLSQP in
    units of the box, else in units of ``unit`` (:meth:`_Round.solve`)."""
    rnd = _Round(problem, theta)
    attempts, first = 0, np.inf
    limit = BOXED_ITERATIONS if boxed else SLSQP_ITERATIONS
    for attempt in range(TRUST_RETRIES + 1):
        if budget[0] <= 0:
            break
        attempts = attempt + 1
        scale = radius if boxed and radius is not None else unit
        phi, used, limited = rnd.solve(f, radius, min(limit, budget[0]), scale)
        budget[0] -= used
        finite = bool(np.all(np.isfinite(phi)))
        size = float(np.abs(phi).max(initial=0.0)) if finite else TRUST_RADIUS_AFTER_DIVERGENCE
        if attempt == 0 and radius is not None and finite:
            first = size / radius
        trial = rnd.theta(phi)
        value = _trial_value(problem, trial)
        if value < f and problem.robust_enough(trial):
            return _RoundStep(trial, value, None if radius is None else TRUST_GROWTH * radius,
                              attempts, first, size, limited)
        if size <= NEGLIGIBLE_STEP * rnd.own:
            break  # the sampled problem has nothing left to give at this θ
        # a first step far beyond the controller's own size (a sampled problem unbounded
        # along a direction where the exact peak leaves the samples) restarts from that size
        cap = rnd.own if rnd.own > 0 else TRUST_RADIUS_AFTER_DIVERGENCE
        radius = TRUST_SHRINK * min(size, cap if radius is None else radius)
        if radius <= 1e-14:
            break
    return _RoundStep(None, f, radius, attempts, first)


def _overflowed(error: Exception) -> bool:
    """Whether ``error`` is the linear algebra failing on non-finite or overflowing data (an
    eigensolver that does not converge, SciPy's check for infinities), not a programming
    error (a ValueError of shapes stays one)."""
    return isinstance(error, np.linalg.LinAlgError) or "infs or NaNs" in str(error)


def _trial_value(problem: StructuredProblem, trial) -> float:
    """:func:`exact_value` at a round's trial point, ``inf`` where it is not finite or where
    its level sets or eigensolver fail there (a rejected trial, not a failed polish)."""
    if not np.all(np.isfinite(trial)):
        return np.inf
    try:
        return exact_value(problem, trial)
    except (np.linalg.LinAlgError, ValueError, RuntimeError, ArithmeticError) as error:
        if isinstance(error, ValueError) and not _overflowed(error):
            raise
        return np.inf


def polish_start(problem: StructuredProblem, result: LocalResult) -> LocalResult:
    """A start's :class:`~.engine.LocalResult` after :func:`exchange_polish` (unchanged if the
    polish does not lower its value), on its own copy of ``problem``."""
    start = time.perf_counter()
    problem = problem.fresh()
    try:
        polished = exchange_polish(problem, result.theta)
    except (np.linalg.LinAlgError, ValueError, ArithmeticError, RuntimeError) as error:
        if isinstance(error, ValueError) and not _overflowed(error):
            raise  # a programming error, not the linear algebra
        # a round's linear algebra failed (an eigensolver, SLSQP on non-finite data, a level
        # set of the margin check that did not converge): the start stays as BFGS left it
        return replace(result, reason=f"{result.reason}; polish failed ({error})")
    if not polished.f < result.value:
        return result
    hard = problem.goal_max(polished.x, True, gradient=False)[0]
    c, _ = problem.constraint(polished.x, gradient=False)
    return replace(result, theta=polished.x, value=polished.f, hard=hard, constraint=c,
                   evaluations=result.evaluations + polished.evaluations,
                   time=result.time + time.perf_counter() - start,
                   reason=f"{result.reason}; polished in {polished.rounds} exchange rounds "
                          f"({polished.reason})")

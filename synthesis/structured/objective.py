"""The nonsmooth objective of structured H∞ synthesis: values and gradients in O(n³).

For a plant (augmented for the controller's order, :func:`~.structures.augment`) with
:math:`D_{22} = 0` and the static gain :math:`\\Omega(\\theta)`, the closed loop of one goal is

.. math::

    T(s) = (C_1 + D_{12}\\Omega C_2)(sI - A - B_2\\Omega C_2)^{-1}(B_1 + B_2\\Omega D_{21})
           + D_{11} + D_{12}\\Omega D_{21}.

Its band peak :math:`f(\\theta) = \\max_{\\omega \\in [\\omega_l, \\omega_h]}
\\sigma_{\\max}(T(j\\omega))` is computed by the level-set method
(:func:`~hinfblocks.synthesis.systems.norms.peak_gain`, a sound upper bound); at the peak
frequency with singular vectors :math:`u, v`, a (Clarke) gradient is

.. math::

    \\frac{\\partial f}{\\partial \\Omega}
        = \\operatorname{Re}\\big(\\bar L^{T}\\bar u\\, v^{T} M^{T}\\big),
    \\quad L = D_{12} + C_{cl}(j\\omega I - A_{cl})^{-1}B_2, \\quad
    M = C_2 (j\\omega I - A_{cl})^{-1} B_{cl} + D_{21},

and :math:`\\partial f/\\partial\\theta_i
= \\langle \\partial f/\\partial\\Omega, \\Omega_i\\rangle`.
The spectral abscissa :math:`\\alpha(\\theta) = \\max \\operatorname{Re}\\lambda(A_{cl})` has, at a
simple eigenvalue with right and left eigenvectors :math:`x, y`, the gradient
:math:`\\operatorname{Re}\\big((C_2 x\\, y^* B_2)^T / (y^* x)\\big)`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.linalg import lapack
from scipy.optimize import minimize_scalar

from ..systems.lti import StateSpace
from ..systems.norms import log_frequency_maximum, sigma_max_at, sigma_max_on, tracked_peak
from .structures import ControllerStructure, augment

__all__ = ["PIECE_GRID_PER_DECADE", "LoopGoal", "Piece", "StructuredLoop"]

#: Points per decade of the modal grid on which :meth:`StructuredLoop.goal_pieces` looks for
#: the local maxima of :math:`\sigma_{\max}` besides the level-set peak (each local maximum
#: found is then refined by a bounded scalar search, so the grid only has to separate them).
PIECE_GRID_PER_DECADE = 12
#: Decades below the slowest and above the fastest pole covered by that grid.
PIECE_GRID_MARGIN_DECADES = 1.0
#: Frequency responses come from the closed loop's eigendecomposition while every
#: eigenvalue's condition number :math:`1/|y^*x|` (unit eigenvectors) is below this: their
#: error is then about this times the rounding. Beyond, one solve per frequency.
MODAL_CONDITION_LIMIT = 1e6
#: The level-set peaks of loops with at least this many states take their σ values from the
#: eigendecomposition (O(n) per frequency instead of an O(n³) solve). Below, solves are
#: cheaper than the array overhead: on COMPleib (n ≤ 12) the modal path made the benchmark
#: slower (81.7 s against 47.7 s), at n = 100 it saved a third.
MODAL_MIN_STATES = 30
#: Relative (log-frequency) tolerance of the scalar refinement of a local maximum.
PIECE_XATOL = 1e-7
#: Two local maxima closer than this (relative frequency) are one piece.
PIECE_MERGE_RTOL = 1e-4


@dataclass(frozen=True)
class Piece:
    r"""One local maximum of a goal's :math:`\sigma_{\max}(T(j\omega))` over its band.

    ``value`` is the maximum divided by the goal's scale, ``frequency`` where it is attained
    (rad/s; ``inf`` for the feedthrough).
    """

    value: float
    frequency: float


@dataclass(frozen=True)
class LoopGoal:
    """One peak goal of a loop: rows of ``z`` and columns of ``w`` over a band (rad/s).

    ``scale`` divides the peak (the goal's value is ``peak / scale``; a hard goal with bound
    γ has ``scale = γ`` and is met when its value is ≤ 1). Soft goals are minimized.
    """

    outputs: np.ndarray
    inputs: np.ndarray
    band: tuple[float, float] = (0.0, np.inf)
    scale: float = 1.0
    name: str = "gamma"
    hard: bool = False


class StructuredLoop:
    """One plant with a controller structure: closed loops, goal peaks and their gradients.

    Parameters
    ----------
    matrices : dict
        ``A, B1, B2, C1, C2, D11, D12, D21`` of the plant (``D22 = 0``), continuous time.
    structure : ControllerStructure
    goals : sequence of LoopGoal
    """

    def __init__(self, matrices: dict, structure: ControllerStructure, goals):
        keys = ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21")
        plant = [np.asarray(matrices[k], float) for k in keys]
        self.structure = structure
        self.goals = tuple(goals)
        (self.A, self.B1, self.B2, self.C1, self.C2, self.D11, self.D12,
         self.D21) = augment(*plant, structure.order)
        self.n = self.A.shape[0]
        # goal name -> last peak frequency (the level set's warm start); (θ bytes, eig of the
        # closed loop); (θ bytes, its eigenvalues alone)
        self.clear_caches()

    def clear_caches(self) -> None:
        """Forget the last peak frequencies (the level set's warm starts) and eigensolves."""
        self._frequencies = {}
        self._eigen_cache = (None, None)
        self._poles_cache = (None, None)
        self._closed_cache = (None, None)
        self._modal_cache = (None, None)
        # (θ bytes, {id(goal): (goal, goal_matrices_at)}); (θ bytes, the derivative matrix of
        # theta_rows)
        self._goal_cache = (None, {})
        self._derivative_cache = (None, None)
        # {id(goal): (goal, its np.ix_ block, D_12 rows, D_21 columns)}: no θ in them
        self._channels = {}

    def closed(self, Omega: np.ndarray):
        """``(A_cl, B_cl, C_cl, D_cl)`` for the gain Ω."""
        BO = self.B2 @ Omega
        DO = self.D12 @ Omega
        return (self.A + BO @ self.C2, self.B1 + BO @ self.D21, self.C1 + DO @ self.C2,
                self.D11 + DO @ self.D21)

    def closed_at(self, theta):
        """``(Ω, (A_cl, B_cl, C_cl, D_cl))`` at θ (the last θ kept: the rounds and the level
        sets ask them once per goal and per pole set at the same θ)."""
        key = np.asarray(theta, float).tobytes()
        if self._closed_cache[0] != key:
            Omega = self.structure.omega(theta)
            self._closed_cache = (key, (Omega, self.closed(Omega)))
        return self._closed_cache[1]

    def defined_at(self, theta) -> bool:
        """Whether the closed loop exists at θ: θ finite, :math:`\\Omega(\\theta)` defined
        (a structure raises :class:`numpy.linalg.LinAlgError` where it is not, e.g. an
        ill-posed loop through a feedthrough) and finite (a filter constant
        :math:`e^{\\theta}` that underflowed makes it infinite), and :math:`A_{cl}` finite.
        Elsewhere the engine's values are ``inf``
        (:meth:`~.engine.StructuredProblem.constraint`): a barrier its line search backs
        off from, like an unstable loop (Ω and :math:`A_{cl}` are :meth:`closed_at`'s, kept
        for the eigensolve that follows: a few µs where it is defined)."""
        if not np.isfinite(np.asarray(theta, float)).all():
            return False
        try:
            with np.errstate(all="ignore"):
                Omega, closed = self.closed_at(theta)
        except np.linalg.LinAlgError:
            return False
        return bool(np.isfinite(Omega).all() and np.isfinite(closed[0]).all())

    def _eigen(self, theta):
        """Eigenvalues and left/right eigenvectors of the closed loop at θ (the last θ kept)."""
        key = np.asarray(theta, float).tobytes()
        if self._eigen_cache[0] != key:
            A_cl = self.closed_at(theta)[1][0]
            self._eigen_cache = (key, _eig(A_cl, vectors=True))
        return self._eigen_cache[1]

    def modal_parts(self, theta):
        """``(λ, Y, V, ok)`` at θ: the closed loop's eigenvalues, its left eigenvectors
        normalized to :math:`Y = (V_l^H V_r)^{-1}`-rows (:math:`y_k^H/(y_k^H x_k)`), its
        right eigenvectors :math:`V_r`, and :meth:`modal_ok` (kept with the
        eigendecomposition: the rounds ask them once per goal at the same θ)."""
        key = np.asarray(theta, float).tobytes()
        if self._modal_cache[0] != key:
            w, vl, vr = self._eigen(theta)
            conj = vl.conj()
            products = (conj * vr).sum(axis=0)  # np.sum's reduction, without its wrapper
            self._modal_cache = (key, (w, conj.T / products[:, None], vr,
                                       bool((np.abs(products) * MODAL_CONDITION_LIMIT
                                             > 1.0).all())))
        return self._modal_cache[1]

    def _poles(self, theta) -> np.ndarray:
        """The closed loop's eigenvalues at θ (without eigenvectors unless they are cached)."""
        key = np.asarray(theta, float).tobytes()
        if self._eigen_cache[0] == key:
            return self._eigen_cache[1][0]
        if self._poles_cache[0] != key:
            A_cl = self.closed_at(theta)[1][0]
            self._poles_cache = (key, _eig(A_cl, vectors=False))
        return self._poles_cache[1]

    def _eigen_gradient(self, theta, k: int, weight: complex) -> np.ndarray:
        """:math:`\\partial\\,\\mathrm{Re}(\\bar c\\,\\lambda_k)/\\partial\\theta`, λ_k simple."""
        _, vl, vr = self._eigen(theta)
        x, y = vr[:, k], vl[:, k]
        with np.errstate(divide="ignore", invalid="ignore"):  # a defective λ: no gradient
            d_lambda = np.outer(y.conj() @ self.B2, self.C2 @ x) / (y.conj() @ x)
        return self._theta_gradient(theta, np.real(np.conj(weight) * d_lambda))

    def spectral_radius(self, theta, gradient: bool = True):
        """``(ρ, ∂ρ/∂θ)``: the largest pole modulus of the closed loop (rad/s) and its gradient."""
        w = self._eigen(theta)[0] if gradient else self._poles(theta)
        k = int(np.argmax(np.abs(w)))
        if not gradient:
            return float(abs(w[k])), None
        if w[k] == 0:
            return 0.0, np.zeros(self.structure.n_params)
        return float(abs(w[k])), self._eigen_gradient(theta, k, w[k] / abs(w[k]))

    def spectral_abscissa(self, theta, gradient: bool = True):
        """``(α, ∂α/∂θ)``: the closed loop's spectral abscissa, gradient at its eigenvalue."""
        w = self._eigen(theta)[0] if gradient else self._poles(theta)
        k = int(np.argmax(w.real))
        if not gradient:
            return float(w[k].real), None
        return float(w[k].real), self._eigen_gradient(theta, k, 1.0)

    def sector(self, theta, damping: float, gradient: bool = True):
        """``(s, ∂s/∂θ)``: :math:`s = \\max_k\\ \\zeta|\\lambda_k| + \\mathrm{Re}\\,\\lambda_k`
        (1/s), negative exactly when every pole has damping :math:`-\\mathrm{Re}\\,\\lambda/
        |\\lambda| > \\zeta` (``damping``), gradient at its pole:
        :math:`\\mathrm{Re}(\\bar c\\, \\partial\\lambda)`,
        :math:`c = 1 + \\zeta\\lambda/|\\lambda|`."""
        w = self._eigen(theta)[0] if gradient else self._poles(theta)
        values = damping * np.abs(w) + w.real
        k = int(np.argmax(values))
        if not gradient:
            return float(values[k]), None
        if w[k] == 0:  # s = 0 there: the point is not admissible, any direction will do
            return 0.0, np.zeros(self.structure.n_params)
        return float(values[k]), self._eigen_gradient(theta, k, 1.0 + damping * w[k] / abs(w[k]))

    def pole_gradients(self, theta, indices, weights=None) -> np.ndarray:
        """:math:`\\partial\\,\\mathrm{Re}(\\bar c_k \\lambda_k)/\\partial\\theta` of the poles
        ``indices`` (simple), one row each; :math:`c_k` = ``weights`` (default 1: the real
        parts)."""
        _, vl, vr = self._eigen(theta)
        x, y = vr[:, indices], vl[:, indices]
        left = (y.conj().T @ self.B2) / np.sum(y.conj() * x, axis=0)[:, None]
        if weights is not None:
            left = left * np.conj(np.asarray(weights))[:, None]
        G = np.real(left[:, :, None] * (self.C2 @ x).T[:, None, :])
        return self.theta_rows(theta, G)

    def theta_rows(self, theta, G: np.ndarray) -> np.ndarray:
        """:math:`\\langle G_k, \\Omega_i\\rangle` for each matrix :math:`G_k` of the stack
        ``G`` (shape ``(k, n_u, n_y)``) and parameter :math:`i`: the θ-gradient rows of the
        Ω-gradients ``G``, ``np.tensordot(G, Ω_θ, axes=([1, 2], [1, 2]))`` (its reshapes and
        its one matrix product, the same numbers) with the reshaped derivatives
        :math:`\\Omega_\\theta` kept for the last θ (the rounds ask them for every goal and
        pole set at the same θ)."""
        key = np.asarray(theta, float).tobytes()
        if self._derivative_cache[0] != key:
            derivatives = self.structure.omega_derivatives(theta)
            k, rows, cols = derivatives.shape
            self._derivative_cache = (key, derivatives.transpose(1, 2, 0).reshape(rows * cols,
                                                                                  k))
        flat = self._derivative_cache[1]
        return np.dot(G.reshape(G.shape[0], flat.shape[0]), flat)

    def _theta_gradient(self, theta, G: np.ndarray) -> np.ndarray:
        derivatives = self.structure.omega_derivatives(theta)
        with np.errstate(invalid="ignore"):  # a defective eigenvalue's G is not finite
            return derivatives.reshape(len(derivatives), -1) @ G.ravel()

    def goal_matrices_at(self, theta, goal: LoopGoal):
        """``(A_cl, B_w, C_z, D_zw, D_12, D_21)`` at θ (through :meth:`closed_at`): the closed
        loop of one goal's channel and its plant's control-to-``z`` and ``w``-to-measurement
        blocks (:math:`L` and :math:`M` of the module docstring come from them; kept per goal
        for the last θ: the rounds ask them for each sampled goal at a value call and again at
        its gradient call)."""
        closed = self.closed_at(theta)[1]
        key = self._closed_cache[0]
        if self._goal_cache[0] != key:
            self._goal_cache = (key, {})
        known = self._goal_cache[1].get(id(goal))
        if known is None or known[0] is not goal:
            known = self._goal_cache[1][id(goal)] = (goal, self._goal_parts(closed, goal))
        return known[1]

    def _goal_parts(self, closed, goal: LoopGoal):
        A, B, C, D = closed
        rows, cols = goal.outputs, goal.inputs
        known = self._channels.get(id(goal))
        if known is None or known[0] is not goal:  # the θ-independent part, once per goal
            known = self._channels[id(goal)] = (goal, np.ix_(rows, cols),
                                                _read_only(self.D12[rows]),
                                                _read_only(self.D21[:, cols]))
        _, block, D12, D21 = known
        # read-only: goal_matrices_at hands the same arrays to every caller at this θ
        return A, _read_only(B[:, cols]), _read_only(C[rows]), _read_only(D[block]), D12, D21

    def goal_system(self, theta, goal: LoopGoal) -> StateSpace:
        """One goal's closed-loop channel at θ (the structure's parameters; before
        2026-12-16 this took Ω itself)."""
        return StateSpace(*self.goal_matrices_at(theta, goal)[:4])

    def goal_value(self, theta, goal: LoopGoal, gradient: bool = True,
                   ceiling: float = np.inf):
        """``(value, frequency, ∂value/∂θ)`` of one goal: its band peak over ``scale``.

        The value is the one attained at the peak frequency found by the level-set method
        (within :data:`~hinfblocks.synthesis.systems.norms.PEAK_RTOL` of the true peak), where
        the gradient is taken; the verification uses the sound upper end. Where a σ value
        above ``ceiling`` turns up first, it is returned without gradient or level-set test
        (``tracked_peak``'s ``ceiling``), and the warm start is kept.
        """
        system = self.goal_system(theta, goal)
        sigma = self._sigma_of(theta, goal)
        try:
            peak = tracked_peak(system, goal.band, self._frequencies.get(goal.name, ()),
                                poles=self._poles(theta), sigma=sigma,
                                ceiling=ceiling * goal.scale)
            if not np.isfinite(peak.upper) and not peak.value / goal.scale > ceiling:
                # above the ceiling in σ, not after the division by the scale (rounding): the
                # caller would accept this value, so it needs the level set and the gradient
                peak = tracked_peak(system, goal.band, self._frequencies.get(goal.name, ()),
                                    poles=self._poles(theta), sigma=sigma)
        except (RuntimeError, ValueError):  # no convergence at rounding level; an axis pole
            return np.inf, np.nan, None
        value = peak.value / goal.scale
        if not np.isfinite(peak.upper):
            return value, peak.frequency, None
        self._frequencies[goal.name] = (peak.frequency,)
        if not gradient:
            return value, peak.frequency, None
        G = self._peak_gradient(theta, goal, peak.frequency)
        return value, peak.frequency, self._theta_gradient(theta, G) / goal.scale

    def goal_pieces(self, theta, goal: LoopGoal, ratio: float) -> list[Piece]:
        r"""The local maxima of the goal's :math:`\sigma_{\max}` within ``ratio`` of its peak.

        The level-set peak (sound) and the local maxima of a grid over the band
        (:meth:`piece_grid`, :meth:`grid_sigma`), each refined by a bounded scalar search.
        Empty when the peak is not finite.
        """
        value, frequency, _ = self.goal_value(theta, goal, gradient=False)
        if not np.isfinite(value):
            return []
        system = self.goal_system(theta, goal)
        found = [(value * goal.scale, frequency)] + self._grid_maxima(
            theta, system, goal, ratio * value * goal.scale)
        pieces = []
        for peak, omega in sorted(found, key=lambda f: -f[0]):
            if not any(_same_frequency(omega, p.frequency) for p in pieces):
                pieces.append(Piece(peak / goal.scale, omega))
        return pieces

    def _grid_maxima(self, theta, system: StateSpace, goal: LoopGoal, level: float
                     ) -> list[tuple[float, float]]:
        """``[(σ, ω)]`` of the refined local maxima of the modal grid above ``level``."""
        grid = self.piece_grid(theta, goal)
        values = self.grid_sigma(theta, goal, grid)
        found = []
        for k in range(grid.size):
            left = values[k - 1] if k > 0 else -np.inf
            right = values[k + 1] if k + 1 < grid.size else -np.inf
            if not (values[k] >= left and values[k] >= right and values[k] >= level):
                continue
            if 0 < k < grid.size - 1 and np.isfinite(grid[k + 1]):
                found.append(_refine_maximum(system, grid[k - 1], grid[k + 1]))
            else:
                found.append((sigma_max_at(system, grid[k]), float(grid[k])))
        return [f for f in found if f[0] >= level]

    def piece_grid(self, theta, goal: LoopGoal) -> np.ndarray:
        """Log-spaced frequencies over the decades of the closed loop's poles (one beyond
        each end), the band edges and the poles' imaginary parts, inside the band (rad/s)."""
        lo, hi = goal.band
        poles = self._eigen(theta)[0]
        moduli = np.abs(poles[poles != 0])
        slow = moduli.min(initial=np.inf) if moduli.size else 1.0
        fast = moduli.max(initial=0.0) if moduli.size else 1.0
        bottom = max(lo, slow * 10**-PIECE_GRID_MARGIN_DECADES, 1e-300)
        top = min(hi, fast * 10**PIECE_GRID_MARGIN_DECADES)
        points = [lo, hi] + [abs(p.imag) for p in poles]
        if bottom < top:
            count = max(8, int(PIECE_GRID_PER_DECADE * np.log10(top / bottom)))
            points += list(np.geomspace(bottom, top, count))
        grid = np.unique(np.asarray(points, float))
        return grid[(grid >= lo) & (grid <= hi)]

    def _sigma_of(self, theta, goal: LoopGoal):
        """:math:`\\sigma_{\\max}` at an array of frequencies from the eigendecomposition, or
        None (one solve per frequency) below :data:`MODAL_MIN_STATES` states or when an
        eigenvalue's condition number exceeds :data:`MODAL_CONDITION_LIMIT`."""
        if self.n < MODAL_MIN_STATES or not self.modal_ok(theta):
            return None
        return lambda frequencies: self.modal_sigma(theta, goal, np.asarray(frequencies, float))

    def modal_ok(self, theta) -> bool:
        """Whether every eigenvalue's condition number :math:`1/|y^*x|` (unit eigenvectors)
        is below :data:`MODAL_CONDITION_LIMIT`: responses from the eigendecomposition are
        then accurate to about that times the rounding."""
        return self.modal_parts(theta)[3]

    def grid_sigma(self, theta, goal: LoopGoal, grid: np.ndarray) -> np.ndarray:
        """:math:`\\sigma_{\\max}` of the goal on a grid (rad/s): :meth:`modal_sigma` while
        every eigenvalue's condition number is below :data:`MODAL_CONDITION_LIMIT`, else
        one stacked solve (:func:`~hinfblocks.synthesis.systems.norms.sigma_max_on`)."""
        if self.modal_ok(theta):
            return self.modal_sigma(theta, goal, grid)
        return sigma_max_on(self.goal_system(theta, goal), grid)

    def modal_sigma(self, theta, goal: LoopGoal, grid: np.ndarray) -> np.ndarray:
        r""":math:`\sigma_{\max}` on the grid from the closed loop's eigendecomposition.

        :math:`T(j\omega) = \sum_k R_k/(j\omega - \lambda_k) + D`,
        :math:`R_k = C x_k\, y_k^* B / (y_k^* x_k)`: a grid of any size costs a few
        matrix products (accurate to about the eigenvalues' condition numbers times the
        rounding).
        """
        w, vl, vr = self._eigen(theta)
        _, B_w, C_z, D_zw, _, _ = self.goal_matrices_at(theta, goal)
        with np.errstate(all="ignore"):
            left = (vl.conj().T @ B_w) / np.sum(vl.conj() * vr, axis=0)[:, None]
            right = C_z @ vr
            finite = np.isfinite(grid)
            weights = 1.0 / (1j * grid[finite, None] - w[None, :])
            T = np.einsum("kn,pn,nm->kpm", weights, right, left) + D_zw
        values = np.full(grid.size, np.linalg.norm(D_zw, 2) if D_zw.size else 0.0)
        if T.size:
            values[finite] = np.linalg.svd(T, compute_uv=False)[:, 0]
        return np.nan_to_num(values, nan=0.0, posinf=np.finfo(float).max)

    def _peak_gradient(self, theta, goal: LoopGoal, omega: float) -> np.ndarray:
        A, B_w, C_z, D_zw, D12, D21 = self.goal_matrices_at(theta, goal)
        if np.isfinite(omega):
            X = np.linalg.solve(1j * omega * np.eye(self.n) - A, np.hstack([B_w, self.B2]))
            X_w, X_u = X[:, :B_w.shape[1]], X[:, B_w.shape[1]:]
            L = D12 + C_z @ X_u
            M = self.C2 @ X_w + D21
            T = C_z @ X_w + D_zw
        else:
            L, M, T = D12.astype(complex), D21.astype(complex), D_zw + 0j
        U, _, Vh = np.linalg.svd(T)
        u, v = U[:, 0], Vh[0].conj()
        return np.real(np.outer(L.T @ u.conj(), M @ v))


#: ``scipy.linalg.eig``'s factor of the imaginary parts LAPACK returns
#: (:math:`\lambda = w_r + j w_i`, the same product and sum).
_IMAGINARY_UNIT = np.array(1j, dtype="F")
#: The LAPACK routines ``scipy.linalg.eig`` picks for a float64 matrix.
_GEEV, _GEEV_LWORK_QUERY = scipy.linalg.get_lapack_funcs(("geev", "geev_lwork"),
                                                         dtype=np.float64)
#: ``dgeev``'s optimal workspace per (order, eigenvectors wanted): a function of them alone.
_GEEV_LWORK: dict = {}


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def _eig(A: np.ndarray, vectors: bool):
    """``scipy.linalg.eig(A, left=vectors, right=vectors)`` of a real square matrix (``w``
    alone without ``vectors``) by the same LAPACK call (``dgeev`` with the same workspace) and
    the same post-processing, without SciPy's per-call wrappers (its array validation and
    workspace query): the same numbers and errors, a third of the time on the loops' small
    matrices. Other dtypes and the empty matrix go to SciPy."""
    A = np.asarray_chkfinite(A)  # scipy's check: ValueError "... infs or NaNs"
    if A.dtype != np.float64 or A.ndim != 2 or A.shape[0] != A.shape[1] or not A.size:
        return scipy.linalg.eig(A, left=vectors, right=vectors)
    n, flag = A.shape[0], int(vectors)
    lwork = _GEEV_LWORK.get((n, flag))
    if lwork is None:
        lwork = _GEEV_LWORK[n, flag] = lapack._compute_lwork(
            _GEEV_LWORK_QUERY, n, compute_vl=flag, compute_vr=flag)
    wr, wi, vl, vr, info = _GEEV(A, lwork=lwork, compute_vl=flag, compute_vr=flag,
                                        overwrite_a=0)
    w = wr + _IMAGINARY_UNIT * wi
    if info < 0:
        raise ValueError(f"illegal value in argument {-info} of internal eig algorithm (geev)")
    if info > 0:
        raise np.linalg.LinAlgError(f"eig algorithm (geev) did not converge (only eigenvalues "
                                    f"with order >= {info} have converged)")
    if not vectors:
        return w
    if wi.any():  # scipy's test ``not np.all(w.imag == 0.0)``: w.imag is wi
        pairs = w.imag > 0
        pairs[:-1] |= w.imag[1:] < 0
        first = np.flatnonzero(pairs)
        overlap = bool((pairs[1:] & pairs[:-1]).any())
        vl, vr = (_complex_eigenvectors(first, vl, overlap),
                  _complex_eigenvectors(first, vr, overlap))
    return w, vl, vr


def _complex_eigenvectors(first: np.ndarray, real: np.ndarray, overlap: bool) -> np.ndarray:
    """SciPy's complex eigenvectors from ``dgeev``'s real storage of the conjugate pairs
    whose first columns are ``first`` (columns :math:`k, k+1` hold :math:`\\mathrm{Re}\\,
    x_k, \\mathrm{Im}\\,x_k`): all pairs at once unless two ``overlap`` (adjacent first
    columns), then SciPy's loop (each pair sees the columns the one before wrote: its LAPACK
    workaround)."""
    v = np.array(real, dtype=complex)
    if overlap:
        for k in first:
            v.imag[:, k] = real[:, k + 1]
            np.conj(v[:, k], v[:, k + 1])
        return v
    second = first + 1
    v.imag[:, first] = real[:, second]
    v[:, second] = v[:, first].conj()
    return v


def _refine_maximum(system: StateSpace, lo: float, hi: float) -> tuple[float, float]:
    r"""``(σ, ω)``: the maximum of :math:`\sigma_{\max}` on ``[lo, hi]`` by a bounded search
    in log-frequency (linear when ``lo = 0``)."""
    if lo > 0:
        found = log_frequency_maximum(lambda w: sigma_max_at(system, w), lo, hi, PIECE_XATOL)
    else:
        linear = minimize_scalar(lambda x: -sigma_max_at(system, float(x)), bounds=(lo, hi),
                                 method="bounded", options={"xatol": PIECE_XATOL * hi})
        found = (float(-linear.fun), float(linear.x))
    best = max([found, (sigma_max_at(system, lo), lo), (sigma_max_at(system, hi), hi)])
    return float(best[0]), float(best[1])


def _same_frequency(a, b) -> bool:
    if not (np.isfinite(a) and np.isfinite(b)):
        return a == b
    return abs(a - b) <= PIECE_MERGE_RTOL * max(abs(a), abs(b), 1e-300)

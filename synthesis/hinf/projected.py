"""Dynamic output-feedback H∞ synthesis by projected LMIs (Gahinet & Apkarian 1994), no Riccati.

Three steps, shared by the LTI designs here and by the LFT gain-scheduled
design of :mod:`hinfblocks.synthesis.lpv.synthesis`:

1. the projected LMIs in :math:`X, Y` (and the scalings) of
   :mod:`hinfblocks.synthesis.hinf.standard_form`, with the coupling
   :math:`\\begin{bmatrix} X & I \\\\ I & Y \\end{bmatrix} \\succ 0`
   (Yu & Chen eq. 14); γ minimized in one SDP;
2. the closed-loop Lyapunov matrix (Yu & Chen Step 2, eq. 27)
   :math:`X_{cl} = \\begin{bmatrix} Y & N \\\\ N^T & e I \\end{bmatrix}` with
   :math:`N N^T = e (Y - X^{-1})`, i.e. :math:`X_{cl} T_1 = T_2` for
   :math:`M = -X N / e` (the paper writes :math:`X_{cl} T_2 = T_1`, with the
   roles of :math:`T_1, T_2` swapped);
3. the controller :math:`\\Omega = [A_K, B_K; C_K, D_K]` from the LMI (20)

   .. math::

       \\Psi + P_X^T \\Omega Q + Q^T \\Omega^T P_X \\prec 0,

   solved as the smallest-norm Ω that reaches half of the largest margin the
   projection lemma allows.

The LTI designs: a nominal H∞ controller, and the same with a fixed constant
scaling :math:`L` on a pair of scaled channels (the K-step of the robust LTI
baseline in :mod:`hinfblocks.synthesis.lpv.robust_lti`). Every controller returned
is verified in NumPy (closed-loop stability and the H∞ bound by
:func:`hinfblocks.synthesis.systems.norms.hinf_norm`) and returned as a
:class:`HinfDesign`, a :class:`~hinfblocks.synthesis.results.Design`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
from scipy.linalg import block_diag

from ..errors import SynthesisError, VerificationError
from ..lmi.sdp import (
    SOLVED,
    STRICT_MARGIN,
    SdpFailure,
    SolveRecord,
    SolverStats,
    negative_definite,
    positive_definite,
    solve,
    solve_or_raise,
)
from ..lmi.structure import commutant_variable, max_eigenvalue, null_basis, spd_power, sym
from ..results import Design
from ..systems.lti import StateSpace
from ..systems.norms import hinf_norm
from ..systems.plant import GeneralizedPlant, lft_lower
from .standard_form import StandardForm, x_lmi, y_lmi

__all__ = [
    "CENTRAL_MARGIN_FRACTIONS",
    "CONTROLLER_MARGIN_FRACTION",
    "DEFAULT_BACKOFF",
    "GAMMA_OPT_RTOL",
    "VERIFY_RTOL",
    "ControllerLmiSolution",
    "HinfDesign",
    "ProjectedLmis",
    "ProjectedSolution",
    "controller_lmi_matrix",
    "design_gamma",
    "finish_lti_design",
    "hinf_lmi_synthesis",
    "reconstruct_lyapunov",
    "scaled_closed_loop_norm",
    "solve_controller_lmi",
    "split_omega",
]

#: Default back-off of the design γ above the optimum: near the optimum the
#: LMI variables grow without bound and the reconstruction loses digits.
DEFAULT_BACKOFF = 1.05

#: Relative slack allowed between a verified H∞ norm and the design γ: the
#: norm computation is accurate to 1e-7 relative; the LMIs hold with margin.
VERIFY_RTOL = 1e-6

#: Fraction of the largest achievable margin of LMI (20) demanded of Ω.
CONTROLLER_MARGIN_FRACTION = 0.5

#: Fractions of the largest margin of the projected LMIs kept by the central solution, tried
#: in turn: half leaves room on both sides (strictness and small norms); when the
#: norm-minimizing SDP at half does not converge (on the arm's tracking plant Clarabel stops
#: with insufficient progress while the norms grow), a smaller margin leaves the norms room.
CENTRAL_MARGIN_FRACTIONS = (0.5, 0.25, 0.1)

#: Cap on the norms of X, Y, L, J. The optimal γ is an infimum approached as
#: Y (and L_3) grow without bound; with the cap the SDP stays well posed and
#: its optimum is above the infimum by a relative 1e-6 on the arm (checked
#: against python-control's Riccati-based hinfsyn). In the largest-margin
#: problem the cap stops drift along directions that do not change the margin.
NORM_CAP = 1e6

#: Norm caps of the γ minimization, tried in turn: :data:`NORM_CAP`, then a
#: tighter one when the interior-point method stalls (its optimum is then a
#: little higher, still an attained, verified upper bound).
MIN_GAMMA_CAPS = (NORM_CAP, 1e4)

#: Norm caps of the largest-margin problem, tried in turn. Its maximizer is not
#: unique: with a loose cap the solver drifts to huge Y and L (no gain in
#: margin, on the arm the same t for caps 1e3 and 1e6) and stalls; the larger
#: cap is the fallback for plants whose Lyapunov matrices are naturally large.
MARGIN_NORM_CAPS = (1e3, 1e6)

#: Parameter-channel weights of :class:`ProjectedLmis`: 1 or γ (see its docstring).
WEIGHTS = ("normalized", "paper")

#: Step 2/3: relative tolerance (to the largest eigenvalue) on a negative eigenvalue of
#: :math:`Y - X^{-1}`: the SDP's solution is accurate to about 1e-8 relative, so a more
#: negative one means the coupling :math:`[X, I; I, Y] \\succeq 0` does not hold.
COUPLING_PSD_RTOL = 1e-8

#: Step 4: a row of :math:`P_X` or :math:`Q` counts as dependent when its QR diagonal is below
#: this fraction of the largest (rounding level of an orthogonal factorization, ~1e-16 x cond).
ROW_RANK_RTOL = 1e-12


@dataclass(frozen=True)
class ProjectedSolution:
    """A solution of the projected LMIs.

    Attributes
    ----------
    X, Y : ndarray
        :math:`X = (X_{cl}^{-1})_{11}`, :math:`Y = (X_{cl})_{11}`.
    L, J : ndarray
        Scaling blocks on the scaled channels (``0 x 0`` for plain H∞).
    gamma : float
        The performance level the LMIs were solved at (or minimized to).
    stats : SolveRecord
    """

    X: np.ndarray
    Y: np.ndarray
    L: np.ndarray
    J: np.ndarray
    gamma: float
    stats: SolveRecord


class ProjectedLmis:
    """The projected LMIs of one plant, compiled once and re-solved.

    Parameters
    ----------
    form : StandardForm
    groups : sequence of int, optional
        Parameter index of each scaled channel; the scalings :math:`L, J` are
        then variables in the commutant of :math:`\\operatorname{diag}(p_{g_j})`
        coupled by :math:`[L, I; I, J] \\succ 0` (Yu & Chen eq. 15).
    fixed_scaling : bool
        The scalings are cvxpy Parameters (set per solve with ``J = L^{-1}``)
        instead of variables; ``groups`` is then ignored.
    weight : {"normalized", "paper"}
        Parameter-channel weight: 1 (certifies :math:`\\|\\Delta\\| \\le 1`) or γ
        (Yu & Chen eqs. 12-13, certifies :math:`\\|\\Delta\\| \\le 1/\\gamma`; only
        feasibility at a given γ, because :math:`\\gamma J_3` is bilinear).
    stats : SolverStats, optional
        Accumulator that every SDP solved through this object records into
        (default: a fresh one, :attr:`stats`).
    """

    def __init__(self, form: StandardForm, groups=None, fixed_scaling: bool = False,
                 weight: str = "normalized", stats: SolverStats | None = None):
        if weight not in WEIGHTS:
            raise ValueError(f"weight must be one of {WEIGHTS}; got {weight!r}")
        self.form, self.weight = form, weight
        self.stats = SolverStats() if stats is None else stats
        n = form.n
        self.X = cp.Variable((n, n), symmetric=True, name="X")
        self.Y = cp.Variable((n, n), symmetric=True, name="Y")
        self.gamma_value = cp.Parameter(nonneg=True, name="gamma", value=1.0)
        self.fixed_scaling = fixed_scaling and form.kd > 0
        scaling_constraints = self._declare_scalings(groups)
        coupling = positive_definite(self._coupling())
        self.margin = cp.Parameter(nonneg=True, name="margin", value=STRICT_MARGIN)
        w_central = self.gamma_value if weight == "paper" else 1.0
        self._max_margin = self._max_margin_problem(w_central)
        self._central = self._central_problem(w_central)
        self._min_gamma = (self._min_gamma_problem([coupling] + scaling_constraints)
                           if weight == "normalized" else None)

    @property
    def _free_scalings(self) -> bool:
        """Whether :math:`L, J` are decision variables (scaled channels, not fixed)."""
        return self.form.kd > 0 and not self.fixed_scaling

    def _declare_scalings(self, groups) -> list:
        """Set :attr:`L`, :attr:`J`; return the constraint :math:`[L, I; I, J] \\succ 0` if free."""
        kd = self.form.kd
        if kd == 0:
            self.L = self.J = np.zeros((0, 0))
            return []
        if self.fixed_scaling:
            self.L = cp.Parameter((kd, kd), symmetric=True, name="L", value=np.eye(kd))
            self.J = cp.Parameter((kd, kd), symmetric=True, name="J", value=np.eye(kd))
            return []
        groups = np.zeros(kd, dtype=int) if groups is None else groups
        self.L = commutant_variable(groups, "L")
        self.J = commutant_variable(groups, "J")
        return [positive_definite(self._scaling_coupling())]

    def _coupling(self):
        eye = np.eye(self.form.n)
        return cp.bmat([[self.X, eye], [eye, self.Y]])

    def _scaling_coupling(self):
        eye = np.eye(self.form.kd)
        return cp.bmat([[self.L, eye], [eye, self.J]])

    def _norm_caps(self, cap, scalings: bool) -> list:
        """``X, Y (, L, J) << cap I`` (the scalings only when ``scalings`` and free)."""
        n, kd = self.form.n, self.form.kd
        capped = [self.X << cap * np.eye(n), self.Y << cap * np.eye(n)]
        if scalings and self._free_scalings:
            capped += [self.L << cap * np.eye(kd), self.J << cap * np.eye(kd)]
        return capped

    def _max_margin_problem(self, weight) -> cp.Problem:
        """Largest margin ``t`` at a given γ (norms capped so that the problem is bounded)."""
        n, kd = self.form.n, self.form.kd
        t = cp.Variable(name="t")
        self._t = t
        margin_lmis = [M << -t * np.eye(M.shape[0]) for M in self._lmis(self.gamma_value, weight)]
        self.cap = cp.Parameter(nonneg=True, name="cap", value=MARGIN_NORM_CAPS[0])
        cap = self._norm_caps(self.cap, scalings=True)
        if self._free_scalings:
            cap.append(self._scaling_coupling() >> t * np.eye(2 * kd))
        cap.append(self._coupling() >> t * np.eye(2 * n))
        return cp.Problem(cp.Maximize(t), margin_lmis + cap)

    def _central_problem(self, weight) -> cp.Problem:
        """Central solution: the smallest bounds on X, Y (and L, J) at a given margin."""
        n, kd = self.form.n, self.form.kd
        bounds = cp.Variable(4, name="bounds")
        central = [negative_definite(M, self.margin)
                   for M in self._lmis(self.gamma_value, weight)]
        central.append(positive_definite(self._coupling(), self.margin))
        central += [self.X << bounds[0] * np.eye(n), self.Y << bounds[1] * np.eye(n)]
        if self._free_scalings:
            central += [self.L << bounds[2] * np.eye(kd), self.J << bounds[3] * np.eye(kd),
                        positive_definite(self._scaling_coupling(), self.margin)]
        else:
            central += [bounds[2:] == 0]
        return cp.Problem(cp.Minimize(cp.sum(bounds)), central)

    def _min_gamma_problem(self, base: list) -> cp.Problem:
        """γ minimized subject to the strict LMIs, ``base`` and the norm caps."""
        self.gamma = cp.Variable(nonneg=True, name="gamma_min")
        strict = [negative_definite(M) for M in self._lmis(self.gamma, 1.0)]
        self.gamma_cap = cp.Parameter(nonneg=True, name="gamma_cap", value=MIN_GAMMA_CAPS[0])
        capped = self._norm_caps(self.gamma_cap, scalings=True)
        return cp.Problem(cp.Minimize(self.gamma), base + strict + capped)

    def _lmis(self, gamma, weight):
        out = []
        for M in (y_lmi(self.form, self.Y, self.L, gamma, weight),
                  x_lmi(self.form, self.X, self.J, gamma, weight)):
            if M is not None:
                out.append(M)
        return out

    def set_scaling(self, L: np.ndarray):
        """Fix the scaling (``fixed_scaling=True`` only): :math:`L` and :math:`J = L^{-1}`."""
        if not self.fixed_scaling:
            raise ValueError("set_scaling needs a ProjectedLmis built with fixed_scaling=True")
        L = 0.5 * (L + L.T)
        self.L.value = L
        self.J.value = 0.5 * (np.linalg.inv(L) + np.linalg.inv(L).T)

    def _result(self, gamma: float, stats: SolveRecord) -> ProjectedSolution:
        def value(expr):
            return np.zeros((0, 0)) if isinstance(expr, np.ndarray) else np.asarray(expr.value)

        return ProjectedSolution(np.asarray(self.X.value), np.asarray(self.Y.value),
                                 value(self.L), value(self.J), float(gamma), stats)

    def minimize_gamma(self, what: str = "minimizing γ") -> ProjectedSolution:
        """The smallest γ at which the LMIs are feasible, norms capped by :data:`MIN_GAMMA_CAPS`."""
        if self._min_gamma is None:
            raise ValueError("the paper's form (weight='paper') is bilinear in γ: "
                             "use feasibility at fixed γ (bisection) instead")
        failure = None
        for cap in MIN_GAMMA_CAPS:
            self.gamma_cap.value = cap
            try:
                stats = solve_or_raise(self._min_gamma, what if cap == MIN_GAMMA_CAPS[0]
                                       else f"{what} (norms ≤ {cap:g})", self.stats)
            except SdpFailure as error:
                if error.infeasible:  # a tighter cap cannot make it feasible
                    raise
                failure = error
                continue
            return self._result(float(self.gamma.value), stats)
        raise failure

    def gamma_at_scaling(self, L: np.ndarray) -> float:
        """One probe of the smallest γ at the fixed scaling ``L`` (``inf`` when not solved).

        For searches over scalings: a single Clarabel solve at the standard
        tolerance and the first norm cap, no ladder; only a :data:`SOLVED`
        status counts (an inaccurate value could mislead the search). The
        scaling a search settles on is solved again by :meth:`minimize_gamma`.
        """
        self.set_scaling(L)
        self.gamma_cap.value = MIN_GAMMA_CAPS[0]
        if solve(self._min_gamma, self.stats, fallback=False) != SOLVED or self.gamma.value is None:
            return np.inf
        return float(self.gamma.value)

    def max_margin(self, gamma: float, what: str = "largest margin") -> float:
        """The largest :math:`t` with both LMIs :math:`\\preceq -tI` and the couplings
        :math:`\\succeq tI` at ``gamma``, norms capped by :data:`MARGIN_NORM_CAPS` in turn
        (the first cap at which the margin exceeds the strictness margin
        :data:`~hinfblocks.synthesis.lmi.sdp.STRICT_MARGIN`)."""
        self.gamma_value.value = float(gamma)
        t_max, failure = -np.inf, None
        for cap in MARGIN_NORM_CAPS:
            self.cap.value = cap
            try:
                solve_or_raise(self._max_margin, f"{what} at γ = {gamma:.6g} (norms ≤ {cap:g})",
                               self.stats)
            except SdpFailure as error:
                failure = error
                continue
            t_max = float(self._t.value)
            if t_max > STRICT_MARGIN:
                return t_max
        if failure is not None and not np.isfinite(t_max):
            raise failure
        return t_max

    def central(self, gamma: float, what: str = "central solution") -> ProjectedSolution:
        """The central solution at ``gamma``: a fraction of the largest margin, smallest norms.

        Two SDPs: the largest margin :math:`t^*` (:meth:`max_margin`), then the
        smallest bounds (at the first of :data:`CENTRAL_MARGIN_FRACTIONS` of :math:`t^*` whose
        SDP the solver solves) :math:`\\lambda_{\\max}(X) + \\lambda_{\\max}(Y) (+
        \\lambda_{\\max}(L) + \\lambda_{\\max}(J))` with the LMIs :math:`\\preceq -f t^* I`.
        Near the optimal γ, :math:`t^* \\to 0` and these norms grow without bound.

        Raises
        ------
        SynthesisError
            When the LMIs are infeasible at ``gamma``
            (:math:`t^* \\le` :data:`~hinfblocks.synthesis.lmi.sdp.STRICT_MARGIN`).
        """
        t_max = self.max_margin(gamma, what)
        if not t_max > STRICT_MARGIN:
            raise SynthesisError(
                f"{what}: the LMIs are infeasible at γ = {gamma:.6g} (largest margin {t_max:.3g}); "
                "raise γ"
            )
        for fraction in CENTRAL_MARGIN_FRACTIONS:
            self.margin.value = max(fraction * t_max, STRICT_MARGIN)
            try:
                stats = solve_or_raise(self._central, f"{what} at γ = {gamma:.6g} (margin "
                                       f"{fraction:g} of the largest)", self.stats)
            except SdpFailure:
                if fraction == CENTRAL_MARGIN_FRACTIONS[-1]:
                    raise
                continue
            return self._result(gamma, stats)

    def feasible(self, gamma: float) -> bool:
        """Whether the LMIs hold at ``gamma`` with a margin above the strictness margin."""
        try:
            return self.max_margin(gamma, "feasibility") > STRICT_MARGIN
        except SynthesisError:
            return False


def reconstruct_lyapunov(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Step 2: :math:`X_{cl} = [Y, N; N^T, e I]` with :math:`N = \\sqrt{e}\\,(Y - X^{-1})^{1/2}`.

    Then :math:`X_{cl} \\succ 0`, :math:`(X_{cl})_{11} = Y` and
    :math:`(X_{cl}^{-1})_{11} = (Y - N N^T / e)^{-1} = X`, as eq. (24) requires
    (eq. 27 with :math:`M = -X N / e`). The free block is :math:`e = \\lambda_{\\max}(Y)`:
    it fixes the controller's state coordinates so that :math:`X_{cl}` is
    balanced, :math:`\\operatorname{cond}(X_{cl}) \\approx
    4 \\lambda_{\\max}(X)\\lambda_{\\max}(Y)`,
    close to the least possible :math:`\\lambda_{\\max}(X)\\lambda_{\\max}(Y)` (with
    :math:`e = 1` it would be about :math:`\\lambda_{\\max}(Y)^2 \\lambda_{\\max}(X)`).
    Reused for the scalings (Step 3, eq. 28) with :math:`(J_3, L_3)` in place
    of :math:`(X, Y)`; the square root keeps a commutant structure.

    Raises
    ------
    SynthesisError
        When :math:`[X, I; I, Y]` is not positive semidefinite.
    """
    X, Y = 0.5 * (X + X.T), 0.5 * (Y + Y.T)
    G = Y - np.linalg.inv(X)
    G = 0.5 * (G + G.T)
    eigvals, eigvecs = np.linalg.eigh(G)
    scale = max(1.0, float(np.abs(eigvals).max()))
    if eigvals.min() < -COUPLING_PSD_RTOL * scale:
        raise SynthesisError(
            f"Step 2/3: the coupling [X I; I Y] is not positive semidefinite "
            f"(smallest eigenvalue of Y - X^-1 is {eigvals.min():.3g}); the LMI solution is not "
            "accurate enough: increase the back-off"
        )
    e = float(np.linalg.eigvalsh(Y).max())
    N = np.sqrt(e) * eigvecs @ np.diag(np.sqrt(np.clip(eigvals, 0.0, None))) @ eigvecs.T
    n = X.shape[0]
    return np.block([[Y, N], [N.T, e * np.eye(n)]])


@dataclass(frozen=True)
class ControllerLmiSolution:
    """Step 4's result.

    Attributes
    ----------
    Omega : ndarray
        :math:`[A_K, B_K; C_K, D_K]`.
    best_margin : float
        The infimum :math:`t^*` of :math:`\\lambda_{\\max}` of the equilibrated LMI (20) over all Ω.
    max_eigenvalue : float
        :math:`\\lambda_{\\max}` of LMI (20) at the returned Ω, evaluated in NumPy.
    stats : SolveRecord
    """

    Omega: np.ndarray
    best_margin: float
    max_eigenvalue: float
    stats: SolveRecord


def controller_lmi_matrix(form: StandardForm, P: np.ndarray, S_d: np.ndarray, T_d: np.ndarray,
                 gamma: float, Omega):
    """LMI (20): :math:`\\Psi + P_X^T \\Omega Q + Q^T \\Omega^T P_X` for a NumPy or cvxpy Ω.

    With :math:`S = \\operatorname{diag}(S_d, \\gamma I)`,
    :math:`T = \\operatorname{diag}(T_d, \\gamma I)`,
    :math:`\\Psi = [A_0^T P + P A_0, P B_0, C_0^T; B_0^T P, -S, D_{11}^T; C_0, D_{11}, -T]`,
    :math:`P_X = [\\tilde B^T P, 0, \\tilde D_{12}^T]`, :math:`Q = [\\tilde C, \\tilde D_{21}, 0]`.
    Returns ``(matrix, Psi, P_X, Q)``.
    """
    A0, Bt, Ct, B0, D21t, C0, D12t, Dzw = form.loop_matrices()
    S = block_diag(S_d, gamma * np.eye(form.mp))
    T = block_diag(T_d, gamma * np.eye(form.pp))
    Psi = np.block([[A0.T @ P + P @ A0, P @ B0, C0.T], [B0.T @ P, -S, Dzw.T], [C0, Dzw, -T]])
    mw, pz = S.shape[0], T.shape[0]
    PX = np.hstack([Bt.T @ P, np.zeros((Bt.shape[1], mw)), D12t.T])
    Q = np.hstack([Ct, D21t, np.zeros((Ct.shape[0], pz))])
    Psi = sym(Psi)
    E = PX.T @ Omega @ Q
    return sym(Psi + E + E.T), Psi, PX, Q


def _inverse_sqrt(M: np.ndarray, what: str) -> np.ndarray:
    try:
        return spd_power(M, -0.5, what)
    except ValueError as error:
        raise SynthesisError(f"Step 4: {error}; increase the back-off") from None


def _row_basis(M: np.ndarray, what: str):
    """``(U, R)`` with ``M = R U^T``, ``U`` orthonormal (QR of ``M^T``); ``M`` of full row rank."""
    U, R = np.linalg.qr(M.T)
    diag = np.abs(np.diag(R))
    if diag.size and diag.min() <= ROW_RANK_RTOL * max(1.0, diag.max()):
        raise SynthesisError(f"Step 4: {what} does not have full row rank; the plant's control "
                             "or measurement matrices are rank deficient")
    return U, R.T


def _equilibrated_lmi(form: StandardForm, P: np.ndarray, S_d: np.ndarray, T_d: np.ndarray,
                      gamma: float):
    """``(Psi_e, PX_e, Q_e, t*)``: LMI (20)'s data after the congruence
    :math:`\\operatorname{diag}(P^{-1/2}, S^{-1/2}, T^{-1/2})`, and the best attainable
    largest eigenvalue :math:`t^*` (projection lemma).

    Raises
    ------
    SynthesisError
        When :math:`t^* \\ge -` :data:`~hinfblocks.synthesis.lmi.sdp.STRICT_MARGIN`.
    """
    n_rows, n_cols = form.n + form.mu, form.n + form.py
    _, Psi, PX, Q = controller_lmi_matrix(form, P, S_d, T_d, gamma, np.zeros((n_rows, n_cols)))
    S = block_diag(S_d, gamma * np.eye(form.mp))
    T_out = block_diag(T_d, gamma * np.eye(form.pp))
    T = block_diag(_inverse_sqrt(P, "X_cl"), _inverse_sqrt(S, "the input scaling"),
                   _inverse_sqrt(T_out, "the output scaling"))
    Psi_e, PX_e, Q_e = T @ Psi @ T, PX @ T, Q @ T
    WP, WQ = null_basis(PX_e), null_basis(Q_e)
    best = max(max_eigenvalue(WP.T @ Psi_e @ WP), max_eigenvalue(WQ.T @ Psi_e @ WQ))
    if not best < -STRICT_MARGIN:
        raise SynthesisError(
            f"Step 4: LMI (20) has no solution Ω for the reconstructed X_cl and scalings "
            f"(best attainable largest eigenvalue {best:.3g} is not below -{STRICT_MARGIN:g}); "
            "increase the back-off"
        )
    return Psi_e, PX_e, Q_e, best


def _smallest_norm_omega(Psi_e: np.ndarray, PX_e: np.ndarray, Q_e: np.ndarray, target: float,
                         what: str, stats: SolverStats | None):
    """``(Ω, SolveRecord)``: the Ω with equilibrated LMI (20) ``<< target I`` and the smallest
    spectral norm of :math:`R_P^T \\Omega R_Q`.

    With orthonormal row bases :math:`P_X = R_P U_P^T`, :math:`Q = R_Q U_Q^T`, the
    variable :math:`\\tilde\\Omega = R_P^T \\Omega R_Q` enters through orthonormal matrices only.
    """
    U_P, R_P = _row_basis(PX_e, "P_X (the control channel)")
    U_Q, R_Q = _row_basis(Q_e, "Q (the measurement channel)")
    n_rows, n_cols = PX_e.shape[0], Q_e.shape[0]
    Omega_t = cp.Variable((n_rows, n_cols), name="Omega_tilde")
    tau = cp.Variable(nonneg=True, name="tau")
    E = U_P @ Omega_t @ U_Q.T
    M = sym(Psi_e + E + E.T)
    norm_bound = cp.bmat([[tau * np.eye(n_rows), Omega_t], [Omega_t.T, tau * np.eye(n_cols)]])
    problem = cp.Problem(cp.Minimize(tau),
                         [M << target * np.eye(M.shape[0]), norm_bound >> 0])
    record = solve_or_raise(problem, what, stats)
    left = np.linalg.solve(R_P.T, np.asarray(Omega_t.value))
    return np.linalg.solve(R_Q.T, left.T).T, record


def solve_controller_lmi(form: StandardForm, P: np.ndarray, S_d: np.ndarray, T_d: np.ndarray,
                         gamma: float, stats: SolverStats | None = None) -> ControllerLmiSolution:
    """Step 4: the controller Ω of LMI (20) for the closed-loop Lyapunov matrix ``P``.

    LMI (20) is first equilibrated by the congruence
    :math:`\\operatorname{diag}(P^{-1/2}, S^{-1/2}, T^{-1/2})`, which preserves its
    sign but not its eigenvalues: without it an ill-conditioned :math:`P` or
    scaling shrinks the attainable margin towards rounding level (by about
    :math:`\\lambda_{\\max}(P)^2`). The projection lemma gives
    the best attainable largest eigenvalue of the equilibrated matrix,
    :math:`t^* = \\max(\\lambda_{\\max}(W_P^T \\Psi W_P), \\lambda_{\\max}(W_Q^T \\Psi W_Q))`
    (orthonormal null-space bases :math:`W_P, W_Q` of :math:`P_X, Q`); the
    returned Ω is the one reaching :math:`t^*/2` with the smallest spectral
    norm of :math:`R_P^T \\Omega R_Q`, where :math:`P_X = R_P U_P^T`,
    :math:`Q = R_Q U_Q^T` with orthonormal :math:`U` (the SDP then sees Ω only
    through orthonormal matrices). ``stats``, if given, records the SDP.

    Raises
    ------
    SynthesisError
        When :math:`t^* \\ge 0` (the reconstructed ``P`` or scalings are wrong).
    VerificationError
        When Ω fails LMI (20) when evaluated in NumPy.
    """
    Psi_e, PX_e, Q_e, best = _equilibrated_lmi(form, P, S_d, T_d, gamma)
    Omega, record = _smallest_norm_omega(
        Psi_e, PX_e, Q_e, CONTROLLER_MARGIN_FRACTION * best,
        f"Step 4 (LMI 20 for the controller) at γ = {gamma:.6g}", stats)
    worst = max_eigenvalue(controller_lmi_matrix(form, P, S_d, T_d, gamma, Omega)[0])
    if not worst < 0:
        raise VerificationError(
            f"Step 4: the controller returned by the solver violates LMI (20) "
            f"(largest eigenvalue {worst:.3g} >= 0); increase the back-off"
        )
    return ControllerLmiSolution(Omega, best, worst, record)


def split_omega(form: StandardForm, Omega: np.ndarray) -> StateSpace:
    """The controller :math:`K = [A_K, B_K; C_K, D_K]` from measurement to control."""
    n = form.n
    return StateSpace(Omega[:n, :n], Omega[:n, n:], Omega[n:, :n], Omega[n:, n:])


#: :attr:`Design.method` of a plain and of a constant-scaled LTI design.
METHOD_PLAIN = "full-order H∞ (projected LMIs)"
METHOD_SCALED = "full-order H∞ with a constant scaling (projected LMIs)"


@dataclass(frozen=True, kw_only=True, repr=False)
class HinfDesign(Design):
    """A verified LTI H∞ (or constant-scaled H∞) design.

    The common fields are those of :class:`~hinfblocks.synthesis.results.Design`:
    ``controller`` (a :class:`StateSpace` from the measurement to the control),
    ``design_level`` (the γ the controller was built for, ``backoff *
    gamma_optimal``), ``verified_value`` (the independent check by
    :func:`scaled_closed_loop_norm`, the plain H∞ norm of the closed loop when
    there is no scaled channel; at most ``design_level``), ``poles`` and
    ``closed_loop`` (:math:`F_l(P, K)` as a :class:`StateSpace` from ``[w_d, w_p]``
    to ``[z_d, z_p]``), ``solver_stats`` (every SDP of the design) and
    ``design_time`` (wall time, verification included, s).

    Attributes
    ----------
    gamma_optimal : float
        Smallest γ of the projected LMIs (to solver accuracy).
    controller_lmi_max_eigenvalue : float
        Largest eigenvalue of LMI (20) at the controller (negative).
    lyapunov_condition : float
        Condition number of :math:`X_{cl}`.
    scaling : ndarray
        The fixed scaling :math:`L` (``0 x 0`` for a plain design).
    """

    gamma_optimal: float
    controller_lmi_max_eigenvalue: float
    lyapunov_condition: float
    scaling: np.ndarray

    extra_summary_fields = ("gamma_optimal", "controller_lmi_max_eigenvalue",
                            "lyapunov_condition")


def scaled_closed_loop_norm(closed_loop: StateSpace, L: np.ndarray, gamma: float) -> float:
    """:math:`\\gamma \\|\\operatorname{diag}(L^{1/2}, \\gamma^{-1/2} I)\\, T\\,
    \\operatorname{diag}(L^{-1/2}, \\gamma^{-1/2} I)\\|_\\infty`, from the NumPy matrices.

    The scaled bounded-real inequality (weight 1 on the ``k`` scaled channels,
    γ on the others) holds iff this is below γ; for ``k = 0`` it is the
    plain H∞ norm. Computed by :func:`hinfblocks.synthesis.systems.norms.hinf_norm`.
    """
    kd = L.shape[0]
    half = spd_power(L, 0.5, "the scaling") if kd else L
    half_inv = spd_power(L, -0.5, "the scaling") if kd else L
    mp, pp = closed_loop.n_inputs - kd, closed_loop.n_outputs - kd
    right = block_diag(half_inv, np.eye(mp) / np.sqrt(gamma))
    left = block_diag(half, np.eye(pp) / np.sqrt(gamma))
    scaled = StateSpace(closed_loop.A, closed_loop.B @ right, left @ closed_loop.C,
                        left @ closed_loop.D @ right)
    return gamma * hinf_norm(scaled).upper


def _checked_scaling(form: StandardForm, scaled: tuple[str, str] | None, scaling) -> np.ndarray:
    """The scaling :math:`L` as a ``kd x kd`` array (``0 x 0`` without scaled channels)."""
    if (scaled is None) != (scaling is None):
        raise ValueError("give both scaled=(z_d, w_d) and scaling=L, or neither")
    L = np.zeros((0, 0)) if scaling is None else np.atleast_2d(np.asarray(scaling, dtype=float))
    if L.shape != (form.kd, form.kd):
        raise ValueError(f"scaling must be {form.kd} x {form.kd} (size of {scaled[1]!r}); "
                         f"got {L.shape}")
    return L


def hinf_lmi_synthesis(plant: GeneralizedPlant, performance: tuple[str, str] = ("z", "w"),
                       measurement: str = "y", control: str = "u",
                       scaled: tuple[str, str] | None = None, scaling=None,
                       backoff: float = DEFAULT_BACKOFF, gamma: float | None = None) -> HinfDesign:
    """LTI H∞ output-feedback synthesis by projected LMIs, optionally with a fixed scaling.

    Minimizes γ such that the scaled closed loop of :func:`scaled_closed_loop_norm` is
    below γ (plain :math:`\\|F_l(P, K)\\|_\\infty < \\gamma` without scaled channels), then
    builds a controller at ``gamma`` (default ``backoff * γ_opt``) and verifies it.

    Parameters
    ----------
    plant : GeneralizedPlant
    performance : (str, str)
        Names ``(z, w)`` of the performance output and input groups.
    measurement, control : str
    scaled : (str, str), optional
        Names ``(z_d, w_d)`` of a scaled channel pair (e.g. a parameter channel
        treated as uncertainty); requires ``scaling``.
    scaling : array, optional
        Positive-definite :math:`L` (size of ``w_d``).
    backoff : float
        Design γ over the optimum, ≥ 1.
    gamma : float, optional
        Explicit design γ (overrides ``backoff``).

    Raises
    ------
    SynthesisError
        ``gamma`` below the optimum (the message gives it), solver failure.
    VerificationError
        The rebuilt controller fails the independent check.

    Examples
    --------
    :math:`\\dot x = x + w_1 + u`, :math:`z = [x; u]`, :math:`y = x + w_2`, whose optimal
    γ is :math:`1 + \\sqrt 3` (the Riccati solution):

    >>> plant = GeneralizedPlant.from_blocks(
    ...     [[1.0]], B={"w": [[1.0, 0.0]], "u": [[1.0]]}, C={"z": [[1.0], [0.0]], "y": [[1.0]]},
    ...     D={("z", "u"): [[0.0], [1.0]], ("y", "w"): [[0.0, 1.0]]},
    ...     inputs=[("w", 2), ("u", 1)], outputs=[("z", 2), ("y", 1)])
    >>> design = hinf_lmi_synthesis(plant, backoff=1.1)
    >>> round(design.gamma_optimal, 3), design.certified, design.stable
    (2.732, True, True)
    >>> design.verified_value <= design.design_level
    True
    """
    start = time.perf_counter()
    if backoff < 1:
        raise ValueError(f"backoff must be >= 1; got {backoff}")
    form = StandardForm.from_plant(plant, scaled, performance, measurement, control)
    L = _checked_scaling(form, scaled, scaling)
    lmis = ProjectedLmis(form, fixed_scaling=scaling is not None)
    if scaling is not None:
        lmis.set_scaling(L)
    optimum = lmis.minimize_gamma("H∞ synthesis: minimizing γ")
    return finish_lti_design(lmis, form, L, optimum, backoff, gamma, start, plant, scaled,
                             performance, measurement, control)


#: Relative slack below the optimum at which an explicit design γ is still
#: accepted (and raised to the optimum for the central solution): the optimum
#: is known to the solver's relative accuracy, about 1e-8.
GAMMA_OPT_RTOL = 1e-7


def design_gamma(gamma_opt: float, backoff: float, gamma: float | None, what: str) -> float:
    """The design γ: ``backoff * gamma_opt``, or the explicit ``gamma`` if given.

    Raises
    ------
    SynthesisError
        When ``gamma`` is below the feasible optimum of ``what``; the message
        gives the optimum.
    """
    gamma_design = backoff * gamma_opt if gamma is None else float(gamma)
    if gamma_design < gamma_opt * (1 - GAMMA_OPT_RTOL):
        raise SynthesisError(
            f"γ = {gamma_design:.6g} is below the feasible optimum γ_opt = {gamma_opt:.6g} of "
            f"{what}; ask for γ ≥ {gamma_opt:.6g}"
        )
    return gamma_design


def _verified_closed_loop(plant: GeneralizedPlant, K: StateSpace, L: np.ndarray,
                          gamma_design: float, scaled: tuple[str, str] | None,
                          performance: tuple[str, str], measurement: str,
                          control: str) -> tuple[StateSpace, float]:
    """``(closed loop, scaled norm)`` of ``K`` on ``plant``, closed by signal names.

    Raises
    ------
    VerificationError
        When the loop is unstable or its scaled norm exceeds ``gamma_design``.
    """
    z_names = ([scaled[0]] if scaled else []) + [performance[0]]
    w_names = ([scaled[1]] if scaled else []) + [performance[1]]
    closed = lft_lower(plant, K, measurement, control).subsystem(z_names, w_names)
    if not closed.is_stable():
        raise VerificationError(
            f"H∞ synthesis: the rebuilt closed loop is unstable (spectral abscissa "
            f"{closed.spectral_abscissa():.3g}); increase the back-off"
        )
    norm = scaled_closed_loop_norm(closed, L, gamma_design)
    if norm > gamma_design * (1 + VERIFY_RTOL):
        raise VerificationError(
            f"H∞ synthesis: the rebuilt controller gives a (scaled) closed-loop norm {norm:.6g} "
            f"> design γ = {gamma_design:.6g}; increase the back-off"
        )
    return closed, norm


def finish_lti_design(lmis: ProjectedLmis, form: StandardForm, L: np.ndarray,
                      optimum: ProjectedSolution, backoff: float, gamma: float | None,
                      start: float, plant: GeneralizedPlant, scaled: tuple[str, str] | None,
                      performance: tuple[str, str], measurement: str,
                      control: str) -> HinfDesign:
    """Steps 2-4 and verification after ``minimize_gamma`` (shared with the robust LTI design).

    The verification closes the loop with :func:`~hinfblocks.synthesis.systems.plant.lft_lower`
    on ``plant`` itself (by signal names), not through the partition of ``form`` that produced
    Ω, so a partition or sign error in :class:`StandardForm` cannot certify itself. The
    design's ``solver_stats`` are ``lmis.stats`` (every SDP solved through ``lmis``) plus
    the controller LMI; ``design_time`` counts from ``start`` (a ``time.perf_counter()``).
    """
    gamma_opt = optimum.gamma
    gamma_design = design_gamma(gamma_opt, backoff, gamma, "the projected LMIs")
    solution = lmis.central(max(gamma_design, gamma_opt), "H∞ synthesis: central solution")
    P = reconstruct_lyapunov(solution.X, solution.Y)
    J = np.linalg.inv(L) if L.size else L
    step4 = solve_controller_lmi(form, P, L, J, gamma_design, lmis.stats)
    K = split_omega(form, step4.Omega)
    closed, norm = _verified_closed_loop(plant, K, L, gamma_design, scaled, performance,
                                         measurement, control)
    return HinfDesign(
        controller=K, method=METHOD_SCALED if L.size else METHOD_PLAIN,
        design_level=gamma_design, verified_value=norm, certified=True, stable=True,
        poles=closed.poles(), solver_stats=lmis.stats,
        design_time=time.perf_counter() - start, closed_loop=closed,
        gamma_optimal=gamma_opt, controller_lmi_max_eigenvalue=step4.max_eigenvalue,
        lyapunov_condition=float(np.linalg.cond(P)), scaling=L)

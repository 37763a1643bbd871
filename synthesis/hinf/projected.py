"""Dynamic output-feedback H∞ synthesis by projected LMIs (Gahinet & Apkarian 1994), no Riccati.

Three steps, shared by the LTI designs here and by the LFT gain-scheduled
design of :mod:`hinfblocks.synthesis.lft_synthesis`:

1. the projected LMIs in :math:`X, Y` (and the scalings) of
   :mod:`hinfblocks.synthesis.standard_form`, with the coupling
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
baseline in :mod:`hinfblocks.synthesis.robust_lti`). Every controller returned
is verified in NumPy (closed-loop stability and the H∞ bound by
:func:`hinfblocks.synthesis.norms.hinf_norm`).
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
    negative_definite,
    positive_definite,
    solve,
    solve_or_raise,
)
from ..lmi.structure import commutant_variable, max_eigenvalue, null_basis, spd_power, sym
from ..systems.lti import StateSpace
from ..systems.norms import hinf_norm
from ..systems.plant import GeneralizedPlant, lft_lower
from .standard_form import StandardForm, x_lmi, y_lmi

#: Default back-off of the design γ above the optimum: near the optimum the
#: LMI variables grow without bound and the reconstruction loses digits.
DEFAULT_BACKOFF = 1.05

#: Relative slack allowed between a verified H∞ norm and the design γ: the
#: norm computation is accurate to 1e-7 relative; the LMIs hold with margin.
VERIFY_RTOL = 1e-6

#: Fraction of the largest achievable margin of LMI (20) demanded of Ω.
CONTROLLER_MARGIN_FRACTION = 0.5

#: Fraction of the largest margin of the projected LMIs kept by the central
#: solution: half leaves room on both sides (strictness and small norms).
CENTRAL_MARGIN_FRACTION = 0.5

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
    """

    def __init__(self, form: StandardForm, groups=None, fixed_scaling: bool = False,
                 weight: str = "normalized"):
        if weight not in ("normalized", "paper"):
            raise ValueError(f"weight must be 'normalized' or 'paper'; got {weight!r}")
        self.form, self.weight = form, weight
        n, kd = form.n, form.kd
        self.X = cp.Variable((n, n), symmetric=True, name="X")
        self.Y = cp.Variable((n, n), symmetric=True, name="Y")
        self.gamma_value = cp.Parameter(nonneg=True, name="gamma", value=1.0)
        self.fixed_scaling = fixed_scaling and kd > 0
        scaling_constraints = []
        if kd == 0:
            self.L = self.J = np.zeros((0, 0))
        elif self.fixed_scaling:
            self.L = cp.Parameter((kd, kd), symmetric=True, name="L", value=np.eye(kd))
            self.J = cp.Parameter((kd, kd), symmetric=True, name="J", value=np.eye(kd))
        else:
            if groups is None:
                groups = np.zeros(kd, dtype=int)
            self.L = commutant_variable(groups, "L")
            self.J = commutant_variable(groups, "J")
            scaling_constraints.append(
                positive_definite(cp.bmat([[self.L, np.eye(kd)], [np.eye(kd), self.J]])))
        coupling = positive_definite(cp.bmat([[self.X, np.eye(n)], [np.eye(n), self.Y]]))

        base = [coupling] + scaling_constraints
        self.margin = cp.Parameter(nonneg=True, name="margin", value=STRICT_MARGIN)
        t = cp.Variable(name="t")
        w_central = self.gamma_value if weight == "paper" else 1.0
        # Largest margin at a given γ (norms capped so that the problem is bounded).
        self._t = t
        margin_lmis = [M << -t * np.eye(M.shape[0])
                       for M in self._lmis(self.gamma_value, w_central)]
        self.cap = cp.Parameter(nonneg=True, name="cap", value=MARGIN_NORM_CAPS[0])
        cap = [self.X << self.cap * np.eye(n), self.Y << self.cap * np.eye(n)]
        if kd and not self.fixed_scaling:
            cap += [self.L << self.cap * np.eye(kd), self.J << self.cap * np.eye(kd),
                    cp.bmat([[self.L, np.eye(kd)], [np.eye(kd), self.J]]) >> t * np.eye(2 * kd)]
        cap.append(cp.bmat([[self.X, np.eye(n)], [np.eye(n), self.Y]]) >> t * np.eye(2 * n))
        self._max_margin = cp.Problem(cp.Maximize(t), margin_lmis + cap)
        # Central solution: the smallest bounds on X, Y (and L, J) at a given margin.
        bounds = cp.Variable(4, name="bounds")
        central = [negative_definite(M, self.margin)
                   for M in self._lmis(self.gamma_value, w_central)]
        central.append(positive_definite(cp.bmat([[self.X, np.eye(n)], [np.eye(n), self.Y]]),
                                         self.margin))
        central += [self.X << bounds[0] * np.eye(n), self.Y << bounds[1] * np.eye(n)]
        if kd and not self.fixed_scaling:
            central += [self.L << bounds[2] * np.eye(kd), self.J << bounds[3] * np.eye(kd),
                        positive_definite(cp.bmat([[self.L, np.eye(kd)], [np.eye(kd), self.J]]),
                                          self.margin)]
        else:
            central += [bounds[2:] == 0]
        self._central = cp.Problem(cp.Minimize(cp.sum(bounds)), central)
        if weight == "normalized":
            self.gamma = cp.Variable(nonneg=True, name="gamma_min")
            strict = [negative_definite(M) for M in self._lmis(self.gamma, 1.0)]
            self.gamma_cap = cp.Parameter(nonneg=True, name="gamma_cap", value=MIN_GAMMA_CAPS[0])
            capped = [self.X << self.gamma_cap * np.eye(n), self.Y << self.gamma_cap * np.eye(n)]
            if kd and not self.fixed_scaling:
                capped += [self.L << self.gamma_cap * np.eye(kd),
                           self.J << self.gamma_cap * np.eye(kd)]
            self._min_gamma = cp.Problem(cp.Minimize(self.gamma), base + strict + capped)
        else:
            self._min_gamma = None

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
                                       else f"{what} (norms ≤ {cap:g})")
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
        if solve(self._min_gamma, fallback=False) != SOLVED or self.gamma.value is None:
            return np.inf
        return float(self.gamma.value)

    def max_margin(self, gamma: float, what: str = "largest margin") -> float:
        """The largest :math:`t` with both LMIs :math:`\\preceq -tI` and the couplings
        :math:`\\succeq tI` at ``gamma``, norms capped by :data:`MARGIN_NORM_CAPS` in turn
        (the first cap at which the margin exceeds the strictness margin
        :data:`~hinfblocks.synthesis.sdp.STRICT_MARGIN`)."""
        self.gamma_value.value = float(gamma)
        t_max, failure = -np.inf, None
        for cap in MARGIN_NORM_CAPS:
            self.cap.value = cap
            try:
                solve_or_raise(self._max_margin, f"{what} at γ = {gamma:.6g} (norms ≤ {cap:g})")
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
        """The central solution at ``gamma``: half the largest margin, smallest norms.

        Two SDPs: the largest margin :math:`t^*` (:meth:`max_margin`), then the
        smallest bounds :math:`\\lambda_{\\max}(X) + \\lambda_{\\max}(Y) (+
        \\lambda_{\\max}(L) + \\lambda_{\\max}(J))` with the LMIs :math:`\\preceq -t^* I/2`.
        Near the optimal γ, :math:`t^* \\to 0` and these norms grow without bound.

        Raises
        ------
        SynthesisError
            When the LMIs are infeasible at ``gamma``
            (:math:`t^* \\le` :data:`~hinfblocks.synthesis.sdp.STRICT_MARGIN`).
        """
        t_max = self.max_margin(gamma, what)
        if not t_max > STRICT_MARGIN:
            raise SynthesisError(
                f"{what}: the LMIs are infeasible at γ = {gamma:.6g} (largest margin {t_max:.3g}); "
                "raise γ"
            )
        self.margin.value = CENTRAL_MARGIN_FRACTION * t_max
        stats = solve_or_raise(self._central, f"{what} at γ = {gamma:.6g}")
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
    if eigvals.min() < -1e-8 * scale:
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
    if diag.size and diag.min() <= 1e-12 * max(1.0, diag.max()):
        raise SynthesisError(f"Step 4: {what} does not have full row rank; the plant's control "
                             "or measurement matrices are rank deficient")
    return U, R.T


def solve_controller_lmi(form: StandardForm, P: np.ndarray, S_d: np.ndarray, T_d: np.ndarray,
                         gamma: float) -> ControllerLmiSolution:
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
    through orthonormal matrices).

    Raises
    ------
    SynthesisError
        When :math:`t^* \\ge 0` (the reconstructed ``P`` or scalings are wrong).
    VerificationError
        When Ω fails LMI (20) when evaluated in NumPy.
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
    # Orthonormal row bases: P_X = R_P U_P^T, Q = R_Q U_Q^T, and the variable
    # Ω̃ = R_P^T Ω R_Q enters through orthonormal matrices only.
    U_P, R_P = _row_basis(PX_e, "P_X (the control channel)")
    U_Q, R_Q = _row_basis(Q_e, "Q (the measurement channel)")
    Omega_t = cp.Variable((n_rows, n_cols), name="Omega_tilde")
    tau = cp.Variable(nonneg=True, name="tau")
    E = U_P @ Omega_t @ U_Q.T
    M = sym(Psi_e + E + E.T)
    target = CONTROLLER_MARGIN_FRACTION * best
    norm_bound = cp.bmat([[tau * np.eye(n_rows), Omega_t], [Omega_t.T, tau * np.eye(n_cols)]])
    problem = cp.Problem(cp.Minimize(tau),
                         [M << target * np.eye(M.shape[0]), norm_bound >> 0])
    stats = solve_or_raise(problem, f"Step 4 (LMI 20 for the controller) at γ = {gamma:.6g}")
    left = np.linalg.solve(R_P.T, np.asarray(Omega_t.value))
    Omega_value = np.linalg.solve(R_Q.T, left.T).T
    worst = max_eigenvalue(controller_lmi_matrix(form, P, S_d, T_d, gamma, Omega_value)[0])
    if not worst < 0:
        raise VerificationError(
            f"Step 4: the controller returned by the solver violates LMI (20) "
            f"(largest eigenvalue {worst:.3g} >= 0); increase the back-off"
        )
    return ControllerLmiSolution(Omega_value, best, worst, stats)


def split_omega(form: StandardForm, Omega: np.ndarray) -> StateSpace:
    """The controller :math:`K = [A_K, B_K; C_K, D_K]` from measurement to control."""
    n = form.n
    return StateSpace(Omega[:n, :n], Omega[:n, n:], Omega[n:, :n], Omega[n:, n:])


@dataclass(frozen=True)
class HinfDesign:
    """A verified LTI H∞ (or constant-scaled H∞) design.

    Attributes
    ----------
    controller : StateSpace
        From the measurement to the control signal.
    gamma_optimal : float
        Smallest γ of the projected LMIs (to solver accuracy).
    gamma_design : float
        The γ the controller was built for (``backoff * gamma_optimal``).
    closed_loop : StateSpace
        :math:`F_l(P, K)` from ``[w_d, w_p]`` to ``[z_d, z_p]``.
    verified_norm : float
        Independent check by :func:`scaled_closed_loop_norm` (the plain H∞
        norm of the closed loop when there is no scaled channel); at most
        ``gamma_design``.
    controller_lmi_max_eigenvalue : float
        Largest eigenvalue of LMI (20) at the controller (negative).
    lyapunov_condition : float
        Condition number of :math:`X_{cl}`.
    scaling : ndarray
        The fixed scaling :math:`L` (``0 x 0`` for a plain design).
    solver_stats : tuple of SolveRecord
    design_time_s : float
        Wall time of the whole design including verification (s).
    """

    controller: StateSpace
    gamma_optimal: float
    gamma_design: float
    closed_loop: StateSpace
    verified_norm: float
    controller_lmi_max_eigenvalue: float
    lyapunov_condition: float
    scaling: np.ndarray
    solver_stats: tuple
    design_time_s: float


def scaled_closed_loop_norm(closed_loop: StateSpace, L: np.ndarray, gamma: float) -> float:
    """:math:`\\gamma \\|\\operatorname{diag}(L^{1/2}, \\gamma^{-1/2} I)\\, T\\,
    \\operatorname{diag}(L^{-1/2}, \\gamma^{-1/2} I)\\|_\\infty`, from the NumPy matrices.

    The scaled bounded-real inequality (weight 1 on the ``k`` scaled channels,
    γ on the others) holds iff this is below γ; for ``k = 0`` it is the
    plain H∞ norm. Computed by :func:`hinfblocks.synthesis.norms.hinf_norm`.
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


def hinf_lmi_synthesis(plant: GeneralizedPlant, performance: tuple[str, str] = ("z", "w"),
                       measurement: str = "y", control: str = "u",
                       scaled: tuple[str, str] | None = None, scaling=None,
                       backoff: float = DEFAULT_BACKOFF, gamma: float | None = None) -> HinfDesign:
    """LTI H∞ output-feedback synthesis by projected LMIs, optionally with a fixed scaling.

    Minimizes γ in

    .. math::

        \\left\\| \\begin{bmatrix} L^{1/2} & 0 \\\\ 0 & \\gamma^{-1/2} I \\end{bmatrix}
        F_l(P, K)
        \\begin{bmatrix} L^{-1/2} & 0 \\\\ 0 & \\gamma^{-1/2} I \\end{bmatrix}
        \\right\\|_\\infty < 1

    (plain :math:`\\|F_l(P, K)\\|_\\infty < \\gamma` without scaled channels),
    then builds a controller at ``gamma`` (default ``backoff * γ_opt``) and
    verifies it.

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
    """
    start = time.perf_counter()
    if backoff < 1:
        raise ValueError(f"backoff must be >= 1; got {backoff}")
    if (scaled is None) != (scaling is None):
        raise ValueError("give both scaled=(z_d, w_d) and scaling=L, or neither")
    form = StandardForm.from_plant(plant, scaled, performance, measurement, control)
    L = np.zeros((0, 0)) if scaling is None else np.atleast_2d(np.asarray(scaling, dtype=float))
    if L.shape != (form.kd, form.kd):
        raise ValueError(f"scaling must be {form.kd} x {form.kd} (size of {scaled[1]!r}); "
                         f"got {L.shape}")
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


def finish_lti_design(lmis: ProjectedLmis, form: StandardForm, L: np.ndarray,
                      optimum: ProjectedSolution, backoff: float, gamma: float | None,
                      start: float, plant: GeneralizedPlant, scaled: tuple[str, str] | None,
                      performance: tuple[str, str], measurement: str,
                      control: str) -> HinfDesign:
    """Steps 2-4 and verification after ``minimize_gamma`` (shared with the robust LTI design).

    The verification closes the loop with :func:`~hinfblocks.synthesis.plant.lft_lower` on
    ``plant`` itself (by signal names), not through the partition of ``form`` that produced
    Ω, so a partition or sign error in :class:`StandardForm` cannot certify itself.
    """
    gamma_opt = optimum.gamma
    gamma_design = design_gamma(gamma_opt, backoff, gamma, "the projected LMIs")
    solution = lmis.central(max(gamma_design, gamma_opt), "H∞ synthesis: central solution")
    P = reconstruct_lyapunov(solution.X, solution.Y)
    J = np.linalg.inv(L) if L.size else L
    step4 = solve_controller_lmi(form, P, L, J, gamma_design)
    K = split_omega(form, step4.Omega)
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
    return HinfDesign(K, gamma_opt, gamma_design, closed, norm, step4.max_eigenvalue,
                      float(np.linalg.cond(P)), L,
                      (optimum.stats, solution.stats, step4.stats),
                      time.perf_counter() - start)

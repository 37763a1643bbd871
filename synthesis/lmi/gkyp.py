"""Generalized KYP analysis (Iwasaki & Hara 2005): any Hermitian Π, continuous or discrete time.

For :math:`G(\\lambda) = C(\\lambda I - A)^{-1}B + D` and a frequency range
:math:`\\Lambda(\\Phi, \\Psi)` (:class:`FrequencyRange`), the frequency-domain
inequality

.. math::

    \\begin{bmatrix} G(\\lambda) \\\\ I \\end{bmatrix}^* \\Pi
    \\begin{bmatrix} G(\\lambda) \\\\ I \\end{bmatrix} < 0
    \\quad \\forall \\lambda \\in \\Lambda

holds if and only if there are Hermitian :math:`P, Q`, :math:`Q > 0`, with

.. math::

    \\begin{bmatrix} A & B \\\\ I & 0 \\end{bmatrix}^*
    (\\Phi \\otimes P + \\Psi \\otimes Q)
    \\begin{bmatrix} A & B \\\\ I & 0 \\end{bmatrix}
    + \\begin{bmatrix} C & D \\\\ 0 & I \\end{bmatrix}^* \\Pi
      \\begin{bmatrix} C & D \\\\ 0 & I \\end{bmatrix} < 0 .

Two supply rates are used here:

* the gain bound :math:`\\sigma_{\\max}(G) < \\gamma`:
  :math:`\\Pi = [\\gamma^{-2} I\\ 0; 0\\ -I]` (eq. 13 of the SEA paper divided by
  :math:`\\gamma^2`, which keeps the LMI scaled when :math:`\\gamma` is small);
* positive realness :math:`G + G^* > 0`: :math:`\\Pi = [0\\ -I; -I\\ 0]`
  (:func:`positive_real_supply`).

The positive semidefinite part of :math:`\\Pi_{11}` enters by a Schur
complement (``[C D]`` appears linearly, as in the gain case), the rest as a
data matrix. The middle range needs complex Hermitian :math:`P, Q`; a
Hermitian LMI :math:`L_r + jL_i < 0` is solved as the real LMI
:math:`[L_r\\ -L_i;\\ L_i\\ L_r] < 0`. On the full axis with
:math:`[D; I]^*\\Pi[D; I] = 0` (a strictly proper :math:`G` tested for positive
realness) the strict LMI is infeasible whatever :math:`G`; there the
:math:`w`-row is imposed as an equality (:func:`certify_inequality`).

The finite-frequency LMI does not imply stability; certificates here are of
the frequency-domain inequality only. Every analysis is cross-checked against
the level-set peak (:func:`range_peak`) and a dense grid (:func:`range_grid_peak`).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from ..errors import VerificationError
from ..systems.fixed_modes import movable_part
from ..systems.frequency_range import RANGE_KINDS, FrequencyRange, RangeParameters
from ..systems.lti import STABILITY_MARGIN, StateSpace, balanced_coordinates
from ..systems.norms import PeakGain, bilinear_equivalent, discrete_peak_gain, grid_peak, peak_gain
from .sdp import FAILED, STRICT_MARGIN, SolverStats, negative_definite, solve

__all__ = [
    "RANGE_KINDS", "FrequencyRange", "RangeParameters", "GkypAnalysis", "GkypCertificate",
    "certify", "certify_inequality", "smallest_bound", "gkyp_matrix", "positive_real_supply",
    "gain_supply", "range_peak", "range_grid_peak", "is_stable_in", "reciprocal_system",
    "reciprocal_scale", "well_conditioned",
]

#: A certificate's LMI counts as verified when its largest eigenvalue,
#: recomputed in NumPy from the returned (P, Q), is below -CERTIFICATE_MARGIN:
#: half the strictness margin the solver was asked for (the other half absorbs
#: the solver's residual).
CERTIFICATE_MARGIN = 0.5 * STRICT_MARGIN

#: A peak that exceeds a bound certified by GKYP by more than this relative
#: amount means the certificate is wrong (peak_gain is accurate to 1e-7).
CONSISTENCY_RTOL = 1e-6

#: ``[D; I]^* Π [D; I]`` counts as zero (the full-axis LMI then needs the
#: equality form) below this, relative to ``max(1, ||Π||)``: it is exactly zero
#: in the cases it is meant for (D = 0 with a positive-real Π), rounding aside.
LOSSLESS_RTOL = 1e-12


# --------------------------------------------------------------------------------------
# cvxpy building blocks shared with the synthesis LMIs
# --------------------------------------------------------------------------------------
def hermitian_variable(n: int, complex_: bool, name: str):
    """``(re, im)``: a symmetric variable and, if complex, a skew-symmetric one (else None)."""
    re = cp.Variable((n, n), symmetric=True, name=f"{name}_re")
    if not complex_ or n < 2:
        return re, (cp.Constant(np.zeros((n, n))) if complex_ else None)
    rows, cols = np.triu_indices(n, 1)
    v = cp.Variable(rows.size, name=f"{name}_im")
    basis = np.zeros((n * n, rows.size))
    for k, (i, j) in enumerate(zip(rows, cols, strict=True)):
        basis[i * n + j, k] = 1.0
        basis[j * n + i, k] = -1.0
    return re, cp.reshape(basis @ v, (n, n), order="C")


def embed(re, im):
    """The real form ``[re -im; im re]`` of the Hermitian matrix ``re + j im`` (``im`` None: re)."""
    if im is None:
        return re
    return cp.bmat([[re, -im], [im, re]])


def _add(a, b):
    if a is None:
        return b
    return a if b is None else a + b


def _quadratic_form(AB, E, X, c11, alpha_AB, beta_AB, c22, constraints):
    """``(re, im)`` of :math:`F^*(C\\otimes X)F` for a Hermitian 2 x 2 :math:`C`.

    :math:`C = [c_{11}\\ c_{12}; \\bar c_{12}\\ c_{22}]`, :math:`c_{12} = \\alpha + j\\beta`.

    :math:`F = [AB; E]`, ``X = (Xr, Xi)`` Hermitian, ``alpha_AB``/``beta_AB`` the
    expressions :math:`\\alpha AB`, :math:`\\beta AB` (None when zero). With
    real ``AB, E``:

    .. math::

        \\Re = c_{11}AB^TX_rAB + \\alpha(AB^TX_rE + E^TX_rAB) - \\beta(AB^TX_iE - E^TX_iAB)
               + c_{22}E^TX_rE,

        \\Im = c_{11}AB^TX_iAB + \\beta(AB^TX_rE - E^TX_rAB) + \\alpha(AB^TX_iE + E^TX_iAB)
               + c_{22}E^TX_iE.

    :math:`AB^TXAB` goes through an auxiliary ``V = X AB`` (an equality in
    ``constraints``) so that the problem stays DPP.
    """
    Xr, Xi = X
    n, k = AB.shape
    re = im = None
    if c11:
        Vr = cp.Variable((n, k))
        constraints.append(Vr == Xr @ AB)
        re = c11 * (AB.T @ Vr)
        if Xi is not None:
            Vi = cp.Variable((n, k))
            constraints.append(Vi == Xi @ AB)
            im = c11 * (AB.T @ Vi)
    if alpha_AB is not None:
        re = _add(re, alpha_AB.T @ Xr @ E + E.T @ Xr @ alpha_AB)
        if Xi is not None:
            im = _add(im, alpha_AB.T @ Xi @ E + E.T @ Xi @ alpha_AB)
    if beta_AB is not None:
        im = _add(im, beta_AB.T @ Xr @ E - E.T @ Xr @ beta_AB)
        if Xi is not None:
            re = _add(re, -(beta_AB.T @ Xi @ E - E.T @ Xi @ beta_AB))
    if not (isinstance(c22, (int, float)) and c22 == 0):
        re = _add(re, c22 * (E.T @ Xr @ E))
        if Xi is not None:
            im = _add(im, c22 * (E.T @ Xi @ E))
    if im is None and Xi is not None:
        im = 0 * (E.T @ Xi @ E)
    return re, im


def kyp_form(AB, E, P, Q, rp: RangeParameters, constraints: list):
    """``(re, im)`` of :math:`F^*(\\Phi\\otimes P + \\Psi\\otimes Q)F` with :math:`F = [AB; E]`.

    ``AB`` is a Parameter (``[A B]``), ``E = [I 0]`` a constant; Φ and Ψ come
    from ``rp`` (call ``rp.refresh()`` after setting ``AB``). ``im`` is None
    for a real LMI.
    """
    phi_AB = AB if rp.phi12 else None
    re, im = _quadratic_form(AB, E, P, rp.phi11, phi_AB, None, rp.phi22, constraints)
    if Q is None:
        return re, im
    q_re, q_im = _quadratic_form(AB, E, Q, rp.psi11, rp.scaled(AB, "alpha"),
                                 rp.scaled(AB, "beta"), rp.psi22, constraints)
    return re + q_re, _add(im, q_im)


def _kron_block(X, c11, alpha, beta, c22):
    """``(re, im)`` of :math:`C \\otimes X`, :math:`C = [c_{11}\\ c_{12}; \\bar c_{12}\\ c_{22}]`.
    """
    Xr, Xi = X
    n = Xr.shape[0]
    zero = np.zeros((n, n))

    def term(c, M):
        if isinstance(c, (int, float)) and c == 0:
            return zero
        return c * M

    re = cp.bmat([[term(c11, Xr), term(alpha, Xr) - (term(beta, Xi) if Xi is not None else 0)],
                  [term(alpha, Xr) + (term(beta, Xi) if Xi is not None else 0), term(c22, Xr)]])
    im = None
    if Xi is not None or not (isinstance(beta, (int, float)) and beta == 0):
        Xi_ = Xi if Xi is not None else cp.Constant(zero)
        im = cp.bmat([[term(c11, Xi_), term(alpha, Xi_) + term(beta, Xr)],
                      [term(alpha, Xi_) - term(beta, Xr), term(c22, Xi_)]])
    return re, im


def xi_form(P, Q, rp: RangeParameters):
    """``(re, im)`` of :math:`\\Phi\\otimes P + \\Psi\\otimes Q` (2n x 2n), for the FI LMI."""
    re, im = _kron_block(P, rp.phi11, rp.phi12, 0.0, rp.phi22)
    if Q is None:
        return re, im
    q_re, q_im = _kron_block(Q, rp.psi11, rp.alpha, rp.beta, rp.psi22)
    return re + q_re, _add(im, q_im)


def q_positive(Q, margin: float = STRICT_MARGIN):
    """``Q > 0`` for a Hermitian ``(Qr, Qi)``."""
    Qr, Qi = Q
    M = embed(Qr, Qi)
    return (M + M.T) / 2 >> margin * np.eye(M.shape[0])


def hermitian_value(pair) -> np.ndarray:
    re, im = pair
    return re.value + (0 if im is None else 1j * np.asarray(im.value))


# --------------------------------------------------------------------------------------
# Supply rates, stability and band peaks in either domain
# --------------------------------------------------------------------------------------
def gain_supply(bound: float, p: int, m: int) -> np.ndarray:
    """:math:`\\Pi = \\mathrm{diag}(\\gamma^{-2} I_p, -I_m)`: :math:`\\sigma_{\\max}(G) < \\gamma`.
    """
    return np.block([[np.eye(p) / bound**2, np.zeros((p, m))], [np.zeros((m, p)), -np.eye(m)]])


def positive_real_supply(m: int) -> np.ndarray:
    """:math:`\\Pi = [0\\ -I; -I\\ 0]`: :math:`[G; I]^*\\Pi[G; I] = -(G + G^*) < 0`."""
    return np.block([[np.zeros((m, m)), -np.eye(m)], [-np.eye(m), np.zeros((m, m))]])


def is_stable_in(system: StateSpace, rng: FrequencyRange) -> bool:
    """Stability in the range's domain: Re λ < -margin, or |λ| < 1 - margin (discrete)."""
    if not rng.discrete:
        return system.is_stable()
    poles = system.poles()
    return bool(np.all(np.abs(poles) < 1.0 - STABILITY_MARGIN))


def range_peak(system: StateSpace, rng: FrequencyRange) -> PeakGain:
    """The level-set peak of :math:`\\sigma_{\\max}(G(\\lambda))` on the range (frequency in rad/s).
    """
    if not rng.discrete:
        return peak_gain(system, rng.band)
    peak = discrete_peak_gain(system.A, system.B, system.C, system.D, rng.normalized_band)
    return PeakGain(peak.value, peak.upper, peak.frequency / rng.sample_time)


def discrete_frequency_response(system: StateSpace, omega, sample_time: float) -> np.ndarray:
    """:math:`G(e^{j\\omega T})` for each ω (rad/s); shape ``(len(omega), p, m)``."""
    omega = np.atleast_1d(np.asarray(omega, float))
    if not system.n_states:
        return np.broadcast_to(system.D.astype(complex), (omega.size, *system.D.shape)).copy()
    z = np.exp(1j * omega * sample_time)
    eye = np.eye(system.n_states)
    M = z[:, None, None] * eye - system.A
    X = np.linalg.solve(M, np.broadcast_to(system.B, (omega.size, *system.B.shape)))
    return system.C @ X + system.D


def range_grid_peak(system: StateSpace, rng: FrequencyRange, points: int = 4000) -> float:
    """The largest :math:`\\sigma_{\\max}` on a dense grid over the range (an independent check)."""
    if not rng.discrete:
        return grid_peak(system, rng.band, points)
    lo, hi = rng.band
    omega = np.unique(np.concatenate([np.linspace(lo, hi, points // 2),
                                      np.geomspace(max(lo, 1e-4), hi, points // 2)]))
    response = discrete_frequency_response(system, omega, rng.sample_time)
    return float(np.linalg.svd(response, compute_uv=False)[:, 0].max())


# --------------------------------------------------------------------------------------
# NumPy (solver-independent) residual of a certificate
# --------------------------------------------------------------------------------------
def gkyp_matrix(system: StateSpace, rng: FrequencyRange, bound: float | None, P: np.ndarray,
                Q: np.ndarray | None, supply: np.ndarray | None = None) -> np.ndarray:
    """The GKYP LMI's left-hand side (Hermitian) evaluated in NumPy with complex arithmetic.

    ``supply`` is :math:`\\Pi`; without it the gain bound ``bound`` (:func:`gain_supply`).
    """
    A, B, C, D = system.A, system.B, system.C, system.D
    n, m = B.shape
    if supply is None:
        supply = gain_supply(bound, C.shape[0], m)
    F = np.block([[A, B], [np.eye(n), np.zeros((n, m))]])
    G = np.block([[C, D], [np.zeros((m, n)), np.eye(m)]])
    core = np.kron(rng.phi(), P) + (np.kron(rng.psi(), Q) if Q is not None else 0)
    L = F.T @ core @ F + G.T @ supply @ G
    return (L + L.conj().T) / 2


@dataclass(frozen=True)
class GkypCertificate:
    """Hermitian (P, Q) proving :math:`[G; I]^*\\Pi[G; I] < 0` on a range.

    Attributes
    ----------
    range : FrequencyRange
    bound : float
        :math:`\\gamma` of a gain bound (``nan`` for another supply rate).
    P, Q : ndarray
        Complex for the middle range; ``Q`` is None for the full range.
    lmi_max_eigenvalue : float
        Largest eigenvalue of the LMI recomputed in NumPy (< 0; for the
        equality form, of its state block).
    q_min_eigenvalue : float
        Smallest eigenvalue of ``Q`` (> 0; ``inf`` without Q).
    realization : ndarray or None
        ``T`` with ``x = T x_cert`` (``n x r`` when only the minimal part was kept).
    frequency_map : float or None
        ``c`` when (P, Q) certify :math:`G(c/s)` on ``range.reciprocal(c)``.
    supply : ndarray or None
        :math:`\\Pi` when it is not the gain bound's.
    time_scale : float or None
        :math:`\\omega_0` (rad/s) when (P, Q) certify :math:`G(\\omega_0 s)`, i.e.
        :math:`(A/\\omega_0, B/\\omega_0, C, D)` on ``range.time_scaled(ω0)``.
    """

    range: FrequencyRange
    bound: float
    P: np.ndarray
    Q: np.ndarray | None
    lmi_max_eigenvalue: float
    q_min_eigenvalue: float
    realization: np.ndarray | None = None
    frequency_map: float | None = None
    supply: np.ndarray | None = None
    time_scale: float | None = None

    def certified_system(self, system: StateSpace) -> tuple[StateSpace, FrequencyRange]:
        """The system and range (P, Q) are a certificate for, built from the analysed ``system``.

        ``frequency_map`` ``c`` (rad²/s²) means the LMI was solved for
        :math:`G(c/s)` (:func:`reciprocal_system`) on ``range.reciprocal(c)``,
        ``time_scale`` ω0 that it was then solved in the time unit 1/ω0;
        ``realization`` ``T`` maps the coordinates of the result.
        """
        rng = self.range
        if self.frequency_map is not None:
            system = reciprocal_system(system, self.frequency_map)
            rng = rng.reciprocal(self.frequency_map)
        if self.time_scale is not None:
            w0 = self.time_scale
            system = StateSpace(system.A / w0, system.B / w0, system.C, system.D)
            rng = rng.time_scaled(w0)
        if self.realization is not None:
            T = self.realization
            T_left = np.linalg.pinv(T)
            system = StateSpace(T_left @ system.A @ T, T_left @ system.B, system.C @ T, system.D)
        return system, rng


def check_certificate(system: StateSpace, rng: FrequencyRange, bound: float | None, P, Q,
                      margin: float = CERTIFICATE_MARGIN,
                      realization: np.ndarray | None = None,
                      supply: np.ndarray | None = None) -> GkypCertificate | None:
    """Re-check (P, Q) in NumPy; the certificate if it holds with ``margin``, else None.

    ``realization`` is the state transformation ``T`` (``x = T x_cert``) of
    the coordinates ``system`` is in, recorded in the certificate.
    """
    L = gkyp_matrix(system, rng, bound, P, Q, supply)
    lmi_max = float(np.linalg.eigvalsh(L).max())
    q_min = float(np.linalg.eigvalsh((Q + Q.conj().T) / 2).min()) if Q is not None else np.inf
    if lmi_max < -margin and q_min > 0:
        level = float(bound) if supply is None else np.nan
        return GkypCertificate(rng, level, P, Q, lmi_max, q_min, realization, None, supply)
    return None


def reciprocal_system(system: StateSpace, c: float) -> StateSpace:
    """A realization of :math:`G(c/s)` for ``c > 0`` (rad²/s²) and an invertible ``A``.

    .. math::

        G(c/s) = -CA^{-1}\\,(sI - cA^{-1})^{-1}\\,cA^{-1}B + D - CA^{-1}B,

    so a mode at :math:`\\lambda` moves to :math:`c/\\lambda` (a stable system
    stays stable) and :math:`G(0)` becomes the feedthrough. On a low range a
    closed loop with modes far faster than the band, which only shape its
    response there through their static gains, gives a GKYP LMI whose
    blocks span ~1e6 (the :math:`\\Psi` term weighs :math:`\\dot x^T Q \\dot x`);
    after the map those modes are slow and outside the (high) range, and the
    LMI is well scaled (see :func:`certify`).
    """
    A_inv = np.linalg.inv(system.A)
    return StateSpace(c * A_inv, c * A_inv @ system.B, -system.C @ A_inv,
                      system.D - system.C @ A_inv @ system.B)


def reciprocal_scale(system: StateSpace, rng: FrequencyRange) -> float:
    """The ``c`` of :func:`reciprocal_system` that maps the band onto itself (rad²/s²).

    The product of the band edges (the edge of a low or high range stays
    where it is, a middle range maps onto itself); for the full axis the
    product of the largest and smallest pole moduli (the spectrum's spread is kept).
    """
    if rng.kind in ("low", "high"):
        return rng.omega1**2
    if rng.kind == "middle":
        return rng.omega1 * rng.omega2 if rng.omega1 > 0 else rng.omega2**2
    moduli = np.abs(system.poles())
    return float(moduli.max() * moduli.min())


def _balancing(system: StateSpace, discrete: bool) -> np.ndarray:
    """Balancing coordinates; a discrete system is balanced through its bilinear equivalent.

    The map of :func:`~hinfblocks.synthesis.norms.bilinear_equivalent` (with its
    :math:`\\sqrt 2` scaling) keeps both Gramians and commutes with state
    transformations, so a ``T`` balancing the equivalent balances the discrete system.
    """
    if discrete:
        return balanced_coordinates(bilinear_equivalent(system.A, system.B, system.C, system.D))
    return balanced_coordinates(system)


def well_conditioned(system: StateSpace, discrete: bool = False
                     ) -> tuple[StateSpace, np.ndarray | None]:
    """The system in balanced coordinates when it is stable and minimal, else as given.

    Returns ``(system, T)`` with ``x = T x_balanced`` (``T`` None when unchanged;
    ``n x r`` when only the minimal part, of order r, is kept).
    The LMI of a lightly damped or widely spread closed loop is far better
    conditioned in these coordinates (the same input-output map).
    """
    stable = (bool(np.all(np.abs(system.poles()) < 1 - STABILITY_MARGIN)) if discrete
              else system.is_stable())
    if not stable:
        return system, None
    basis = np.eye(system.n_states)
    try:
        T = _balancing(system, discrete)
    except (np.linalg.LinAlgError, ValueError):
        # Not minimal: balance the minimal part (the same input-output map).
        minimal, basis, _ = movable_part(system.A, system.B, system.C)
        if minimal.n_states == 0:
            return system, None
        system = StateSpace(minimal.A, minimal.B, minimal.C, system.D)
        try:
            T = _balancing(system, discrete)
        except (np.linalg.LinAlgError, ValueError):
            return system, basis
    if not np.all(np.isfinite(T)) or np.linalg.cond(T) > 1e12:
        return system, basis
    return system.similarity(T), basis @ T


# --------------------------------------------------------------------------------------
# Compiled analysis problems
# --------------------------------------------------------------------------------------
def split_supply(system: StateSpace, supply: np.ndarray, hermitian_tol: float = 1e-12):
    """``(L, M)``: :math:`[C D; 0 I]^*\\Pi[C D; 0 I] = L^*L + M` with ``L`` real.

    The positive part of a real :math:`\\Pi_{11} = V\\Lambda V^T` gives
    :math:`L = \\Lambda_+^{1/2}V^T[C\\ D]` (enters the LMI by a Schur
    complement, linear in ``[C D]``); everything else is ``M`` (Hermitian).
    """
    C, D = system.C, system.D
    p, m = D.shape
    n = system.n_states
    supply = np.asarray(supply, dtype=complex if np.iscomplexobj(supply) else float)
    if supply.shape != (p + m, p + m):
        raise ValueError(f"the supply rate Pi must be {(p + m, p + m)} for a {p}x{m} system; "
                         f"got {supply.shape}")
    if np.abs(supply - supply.conj().T).max() > hermitian_tol * max(1.0, np.abs(supply).max()):
        raise ValueError("the supply rate Pi must be Hermitian")
    G = np.block([[C, D], [np.zeros((m, n)), np.eye(m)]])
    rest = supply.copy()
    L = np.zeros((0, n + m))
    if np.isrealobj(supply) and p:
        lam, V = np.linalg.eigh(supply[:p, :p])
        keep = lam > 0
        L = np.sqrt(lam[keep])[:, None] * V[:, keep].T @ np.hstack([C, D])
        # What is left of Π11 (exactly zero for a gain bound: no cancellation in M).
        rest[:p, :p] = (V[:, ~keep] * lam[~keep]) @ V[:, ~keep].T
    M = G.conj().T @ rest @ G
    return L, (M + M.conj().T) / 2


class _InequalityProblem:
    """The GKYP LMI of a system with (n states, m inputs), Schur rank r, compiled once.

    Parameters: ``AB = [A B]``, ``L`` (the Schur part, r x (n+m)), ``M`` (the
    rest, Hermitian), the range. With ``minimize`` the Schur block is
    ``-t I`` with ``t`` minimized (the gain case: ``t = (γ/γ_ref)²``).
    """

    def __init__(self, key: tuple, n: int, m: int, r: int, complex_supply: bool,
                 minimize: bool):
        kind, discrete = key
        self.rp = RangeParameters(kind, discrete)
        cplx = kind == "middle"
        self.AB = cp.Parameter((n, n + m), name="AB")
        self.L = cp.Parameter((r, n + m), name="L") if r else None
        self.M_re = cp.Parameter((n + m, n + m), symmetric=True, name="M_re")
        self.M_im = cp.Parameter((n + m, n + m), name="M_im") if complex_supply else None
        E = np.hstack([np.eye(n), np.zeros((n, m))])
        self.P = hermitian_variable(n, cplx, "P")
        self.Q = hermitian_variable(n, cplx, "Q") if kind != "full" else None
        constraints = []
        re, im = kyp_form(self.AB, E, self.P, self.Q, self.rp, constraints)
        re = re + self.M_re
        im = _add(im, self.M_im)
        self.t = cp.Variable(nonneg=True, name="t") if minimize else 1.0
        if r:
            re = cp.bmat([[re, self.L.T], [self.L, -self.t * np.eye(r)]])
            if im is not None:
                zeros = np.zeros((n + m, r))
                im = cp.bmat([[im, zeros], [zeros.T, np.zeros((r, r))]])
        constraints.append(negative_definite(embed(re, im)))
        if self.Q is not None:
            constraints.append(q_positive(self.Q))
        objective = cp.Minimize(self.t) if minimize else cp.Minimize(0)
        self.problem = cp.Problem(objective, constraints)

    def set(self, system: StateSpace, rng: FrequencyRange, L: np.ndarray, M: np.ndarray):
        self.AB.value = np.hstack([system.A, system.B])
        if self.L is not None:
            self.L.value = L
        self.M_re.value = M.real
        if self.M_im is not None:
            self.M_im.value = M.imag
        self.rp.set(rng)


@functools.lru_cache(maxsize=64)
def _inequality_problem(key: tuple, n: int, m: int, r: int, complex_supply: bool,
                        minimize: bool) -> _InequalityProblem:
    return _InequalityProblem(key, n, m, r, complex_supply, minimize)


class _EqualityFormProblem:
    """The full-axis LMI with a vanishing ``w``-block, compiled once for (n, m).

    With :math:`[D; I]^*\\Pi[D; I] = 0` the LMI (continuous time, no Q) is
    :math:`[A^TP + PA + M_{xx},\\ PB + M_{xw};\\ \\cdot,\\ 0] < 0`, which no
    :math:`P` satisfies strictly. Its non-strict form holds exactly when
    :math:`PB + M_{xw} = 0` and :math:`A^TP + PA + M_{xx} \\le 0`; the strict
    state block then gives :math:`[G;I]^*\\Pi[G;I] < 0` at every finite ω (the
    Kalman–Yakubovich–Popov lemma for strictly positive real :math:`G` with
    :math:`D = 0`: :math:`PB = C^T`, :math:`A^TP + PA < 0`).
    """

    def __init__(self, n: int, m: int):
        self.A = cp.Parameter((n, n), name="A")
        self.B = cp.Parameter((n, m), name="B")
        self.M_xx = cp.Parameter((n, n), symmetric=True, name="M_xx")
        self.M_xw = cp.Parameter((n, m), name="M_xw")
        self.P = cp.Variable((n, n), symmetric=True, name="P")
        self.problem = cp.Problem(cp.Minimize(0), [
            self.P @ self.B + self.M_xw == 0,
            negative_definite(self.A.T @ self.P + self.P @ self.A + self.M_xx),
        ])


@functools.lru_cache(maxsize=16)
def _equality_form_problem(n: int, m: int) -> _EqualityFormProblem:
    return _EqualityFormProblem(n, m)


def _symmetric_solution(B: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The least-norm symmetric ``Δ`` with ``Δ B = R`` (exact when one exists)."""
    n, m = B.shape
    rows, cols = np.triu_indices(n)
    basis = np.zeros((n, n, rows.size))
    basis[rows, cols, np.arange(rows.size)] = 1.0
    basis[cols, rows, np.arange(rows.size)] = 1.0
    operator = np.einsum("ijk,jl->ilk", basis, B).reshape(n * m, rows.size)
    coefficients = np.linalg.lstsq(operator, R.reshape(-1), rcond=None)[0]
    return basis @ coefficients


def _equality_form_certificate(system: StateSpace, rng: FrequencyRange, supply: np.ndarray,
                               stats: SolverStats | None, realization=None):
    """Solve :class:`_EqualityFormProblem`, repair the equality exactly, re-check in NumPy."""
    A, B = system.A, system.B
    n, m = B.shape
    _, M = split_supply(system, supply)
    M = M.real
    M_xx, M_xw = M[:n, :n], M[:n, n:]
    problem = _equality_form_problem(n, m)
    problem.A.value, problem.B.value = A, B
    problem.M_xx.value, problem.M_xw.value = (M_xx + M_xx.T) / 2, M_xw
    status = solve(problem.problem, stats)
    if status == FAILED or problem.P.value is None:
        return status, None
    P = problem.P.value
    P = (P + P.T) / 2
    # Move P onto the equality PB + M_xw = 0 exactly (a least-norm symmetric correction).
    P = P + _symmetric_solution(B, -M_xw - P @ B)
    residual = float(np.abs(P @ B + M_xw).max())
    scale = max(1.0, float(np.abs(M_xw).max()), float(np.abs(P).max()) * float(np.abs(B).max()))
    block = A.T @ P + P @ A + M_xx
    lmi_max = float(np.linalg.eigvalsh((block + block.T) / 2).max())
    if residual > 1e-12 * scale or not lmi_max < -CERTIFICATE_MARGIN:
        return status, None
    return status, GkypCertificate(rng, np.nan, P, None, lmi_max, np.inf, realization, None,
                                   np.asarray(supply))


def _check_system(system: StateSpace, rng: FrequencyRange):
    if not isinstance(system, StateSpace):
        raise TypeError(f"system must be a StateSpace; got {type(system).__name__}")
    if not isinstance(rng, FrequencyRange):
        raise TypeError(f"rng must be a FrequencyRange; got {type(rng).__name__}")
    if system.n_states == 0:
        raise ValueError("GKYP analysis needs a system with states; a static gain has none")


def _lossless_at_infinity(system: StateSpace, supply: np.ndarray) -> bool:
    D = system.D
    m = D.shape[1]
    G = np.vstack([D, np.eye(m)])
    block = G.conj().T @ supply @ G
    return bool(np.abs(block).max() <= LOSSLESS_RTOL * max(1.0, float(np.abs(supply).max())))


def _solve(system: StateSpace, rng: FrequencyRange, supply: np.ndarray | None, bound,
           stats: SolverStats | None) -> tuple[str, GkypCertificate | None]:
    """One GKYP feasibility SDP in balanced coordinates, re-checked in NumPy."""
    balanced, T = well_conditioned(system, rng.discrete)
    rho = supply if supply is not None else gain_supply(bound, system.n_outputs, system.n_inputs)
    if (supply is not None and rng.kind == "full" and not rng.discrete
            and _lossless_at_infinity(balanced, rho)):
        return _equality_form_certificate(balanced, rng, rho, stats, T)
    L, M = split_supply(balanced, rho)
    complex_supply = bool(np.abs(M.imag).max() > 0) if np.iscomplexobj(M) else False
    problem = _inequality_problem((rng.kind, rng.discrete), balanced.n_states, system.n_inputs,
                                  L.shape[0], complex_supply, False)
    problem.set(balanced, rng, L, M)
    status = solve(problem.problem, stats)
    if status == FAILED or problem.P[0].value is None:
        return status, None
    P = hermitian_value(problem.P)
    Q = hermitian_value(problem.Q) if problem.Q is not None else None
    return status, check_certificate(balanced, rng, bound, P, Q, realization=T, supply=supply)


def band_time_scale(rng: FrequencyRange) -> float | None:
    """ω0 (rad/s) that puts a continuous band's edge (or its geometric centre) at 1; else None."""
    if rng.discrete or rng.kind == "full":
        return None
    if rng.kind == "middle":
        return float(np.sqrt(rng.omega1 * rng.omega2)) if rng.omega1 > 0 else rng.omega2
    return rng.omega1


def _solve_scaled(system, rng, supply, bound, stats, time_scale):
    """:func:`_solve` in the time unit ``1/time_scale`` (None: as given)."""
    if time_scale is None:
        return _solve(system, rng, supply, bound, stats)
    scaled = StateSpace(system.A / time_scale, system.B / time_scale, system.C, system.D)
    status, certificate = _solve(scaled, rng.time_scaled(time_scale), supply, bound, stats)
    if certificate is not None:
        certificate = dataclasses.replace(certificate, range=rng, time_scale=time_scale)
    return status, certificate


def _solve_with_retry(system, rng, supply, bound, stats):
    """:func:`_solve`; if it finds nothing, once more in the band's time unit, then on G(c/s).

    Two ways an LMI that should be feasible becomes ill-scaled (continuous time):
    a wide band (:math:`\\omega_l^2 Q` dwarfs the rest while the strict
    :math:`Q > 0` margin is absolute; seen when the peak sits at DC, where
    the optimal Q tends to 0), fixed by :func:`band_time_scale`; and modes far
    faster than the band, fixed by :func:`reciprocal_system`.
    """
    status, certificate = _solve(system, rng, supply, bound, stats)
    if certificate is not None or rng.discrete:
        return status, certificate
    w0 = band_time_scale(rng)
    if w0 is not None and w0 != 1.0:
        status, certificate = _solve_scaled(system, rng, supply, bound, stats, w0)
    if certificate is None and system.is_stable():
        c = reciprocal_scale(system, rng)
        mapped, mapped_range = reciprocal_system(system, c), rng.reciprocal(c)
        status, certificate = _solve_scaled(mapped, mapped_range, supply, bound, stats,
                                            band_time_scale(mapped_range))
        if certificate is not None:
            certificate = dataclasses.replace(certificate, range=rng, frequency_map=c)
    return status, certificate


def certify_inequality(system: StateSpace, rng: FrequencyRange, supply: np.ndarray,
                       stats: SolverStats | None = None) -> tuple[GkypCertificate | None, str]:
    """Certify :math:`[G(\\lambda); I]^*\\Pi[G(\\lambda); I] < 0` on ``rng`` for a Hermitian Π.

    Solved in balanced coordinates (and once more on :math:`G(c/s)` when that
    fails, see :func:`certify`); on the continuous full axis with
    :math:`[D; I]^*\\Pi[D; I] = 0` in the equality form of
    :class:`_EqualityFormProblem` (the certificate then proves the inequality
    at every finite frequency, with equality at infinity). The caller
    cross-checks the verdict against the frequency response (e.g.
    :func:`~hinfblocks.synthesis.passivity.certify_passivity`).

    Returns ``(certificate or None, solver status)``.
    """
    _check_system(system, rng)
    supply = np.asarray(supply)
    split_supply(system, supply)  # validates the shape and symmetry
    return _solve_with_retry(system, rng, supply, None, stats)[::-1]


@dataclass(frozen=True)
class GkypAnalysis:
    """The outcome of a GKYP gain analysis, with its independent cross-checks.

    Attributes
    ----------
    certified : bool
        A certificate for ``bound`` was found and re-checked in NumPy.
    bound : float
    certificate : GkypCertificate or None
    peak : PeakGain
        The band peak by the level-set method (frequency in rad/s).
    grid_peak : float
        The band peak on a dense grid.
    status : str
        The solver classification (see :mod:`hinfblocks.synthesis.sdp`).
    reason : str
        Why certification failed ("" when certified).
    """

    certified: bool
    bound: float
    certificate: GkypCertificate | None
    peak: PeakGain
    grid_peak: float
    status: str
    reason: str


def certify(system: StateSpace, rng: FrequencyRange, bound: float,
            stats: SolverStats | None = None) -> GkypAnalysis:
    """Certify :math:`\\sigma_{\\max}(G(\\lambda)) < \\gamma` on ``rng`` by the GKYP LMI.

    ``rng`` may be discrete (``system`` is then the discrete-time
    :math:`x_{k+1} = Ax_k + Bu_k`). The LMI is solved in balanced coordinates
    when the system is stable and minimal (:func:`well_conditioned`; the
    certificate records ``T``). When that finds no certificate although the
    peak is below the bound, and a continuous system is stable, the LMI is
    solved once more for :math:`G(c/s)` on the mapped range
    (:func:`reciprocal_system`; the certificate records ``c``): the same
    frequency-domain inequality, in variables that stay well scaled when the
    loop has modes far faster than a low band (a refined SOF loop can have a
    pole 300x faster than the band it shapes). The answer is cross-checked:
    a NumPy certificate for a bound below the level-set peak is a
    contradiction and raises :class:`VerificationError`. A peak below the
    bound without a certificate is reported (``certified`` False, ``reason``
    says so), never hidden.

    Raises
    ------
    ValueError
        For a non-positive or non-finite ``bound``.
    """
    _check_system(system, rng)
    bound = float(bound)
    if not (np.isfinite(bound) and bound > 0):
        raise ValueError(f"bound must be a positive finite gain; got {bound}")
    try:
        peak = range_peak(system, rng)
    except ValueError as error:
        infinite = PeakGain(np.inf, np.inf, np.nan)
        return GkypAnalysis(False, bound, None, infinite, np.inf, FAILED, str(error))
    grid = range_grid_peak(system, rng)
    attempt = _solve_with_retry if peak.value < bound else _solve
    status, certificate = attempt(system, rng, None, bound, stats)
    if certificate is not None and peak.value > bound * (1 + CONSISTENCY_RTOL):
        raise VerificationError(
            f"GKYP certificate for gain {bound:.6g} on the {rng.describe()} contradicts the "
            f"level-set peak {peak.value:.6g} at {peak.frequency:.6g} rad/s"
        )
    if certificate is not None:
        return GkypAnalysis(True, bound, certificate, peak, grid, status, "")
    if peak.value >= bound:
        reason = f"the band peak {peak.value:.6g} is not below the bound {bound:.6g}"
    else:
        reason = (f"the LMI solver found no certificate ({status}) although the band peak "
                  f"{peak.value:.6g} is below the bound {bound:.6g}: the bound is within the "
                  "strictness margin of the peak or the realization is ill-conditioned")
    return GkypAnalysis(False, bound, None, peak, grid, status, reason)


def smallest_bound(system: StateSpace, rng: FrequencyRange,
                   stats: SolverStats | None = None) -> tuple[float, GkypCertificate | None]:
    """The smallest :math:`\\gamma` for which the GKYP LMI is feasible (one SDP).

    Returns ``(gamma, certificate)``; for an exact solver ``gamma`` equals the
    band peak (the lemma is lossless). Raises :class:`VerificationError` if the
    solver fails.
    """
    _check_system(system, rng)
    reference = range_peak(system, rng).value
    reference = reference if reference > 0 else 1.0
    L, M = split_supply(system, gain_supply(reference, system.n_outputs, system.n_inputs))
    problem = _inequality_problem((rng.kind, rng.discrete), system.n_states, system.n_inputs,
                                  L.shape[0], False, True)
    problem.set(system, rng, L, M.real)
    status = solve(problem.problem, stats)
    if status == FAILED or problem.t.value is None:
        raise VerificationError(
            f"the GKYP bound minimization on the {rng.describe()} failed ({problem.problem.status})"
        )
    gamma = reference * float(np.sqrt(problem.t.value))
    P = hermitian_value(problem.P)
    Q = hermitian_value(problem.Q) if problem.Q is not None else None
    return gamma, check_certificate(system, rng, gamma * (1 + 1e-9), P, Q, margin=0.0)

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
the frequency-domain inequality only, and :class:`GkypAnalysis` says beside
``certified`` whether the system is ``stable`` (a bound certified for an
unstable system bounds no signal gain). The domain is the system's: a system
with a sample time ``dt`` is analysed on the unit circle
(:func:`in_range_domain`). Every analysis is cross-checked against
the level-set peak (:func:`range_peak`) and a dense grid (:func:`range_grid_peak`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from ..errors import VerificationError
from ..systems.fixed_modes import movable_part
from ..systems.frequency_range import FrequencyRange
from ..systems.lti import StateSpace, balanced_coordinates
from ..systems.norms import PeakGain, grid_peak, peak_gain
from .blocks import (
    RangeParameters,
    add_terms,
    embed,
    hermitian_value,
    hermitian_variable,
    kyp_form,
    q_positive,
)
from .sdp import (
    FAILED,
    STRICT_MARGIN,
    CompiledCache,
    SolverFault,
    SolverStats,
    negative_definite,
    solve,
)

__all__ = [
    "FrequencyRange", "RangeParameters", "GkypAnalysis", "GkypCertificate",
    "InequalityCertificate", "SmallestBound", "certify", "certify_inequality", "smallest_bound",
    "gkyp_matrix", "positive_real_supply",
    "gain_supply", "range_peak", "range_grid_peak", "in_range_domain", "reciprocal_system",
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
#: (Not :data:`~hinfblocks.synthesis.lmi.passivity.LOSSLESS_PORT_RTOL`, which
#: judges a whole frequency response, not one matrix.)
SUPPLY_AT_INFINITY_RTOL = 1e-12

#: The equality ``PB + M_xw = 0`` of the full-axis equality form counts as met
#: after the least-norm repair below this, relative to the data's size: the
#: repair is exact up to rounding (~1e-15).
EQUALITY_RESIDUAL_RTOL = 1e-12

#: A balancing transformation with a condition number above this is not used
#: (the LMI is solved in the given coordinates): its inverse would lose the
#: digits the balancing was meant to save.
BALANCING_CONDITION_LIMIT = 1e12

#: The certificate of :func:`smallest_bound` is re-checked at this relative
#: distance above the minimized γ: the minimizer sits on the boundary of the
#: LMI set, so its own level is feasible only to solver accuracy.
SMALLEST_BOUND_SLACK = 1e-9

#: Compiled problems kept per cache: one per (range kind, domain, sizes) in use.
INEQUALITY_CACHE_SIZE = 64
EQUALITY_CACHE_SIZE = 16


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


def in_range_domain(system: StateSpace, rng: FrequencyRange) -> tuple[StateSpace, FrequencyRange]:
    """``(system, rng)`` in one domain; the system's sample time is the source of truth.

    A discrete system (``dt`` set) with a continuous range gets the range
    sampled at its ``dt`` (the band stays in rad/s); a system without ``dt``
    given with a discrete range is read as that discrete system (its matrices
    are :math:`x_{k+1} = Ax_k + Bu_k`).

    Raises
    ------
    ValueError
        When both carry a sample time and they differ.
    """
    if system.discrete and not rng.discrete:
        return system, rng.sampled(system.dt)
    if rng.discrete and not system.discrete:
        return system.with_sample_time(rng.sample_time), rng
    if system.discrete and system.dt != rng.sample_time:
        raise ValueError(f"the system's sample time {system.dt} s differs from the range's "
                         f"{rng.sample_time} s")
    return system, rng


def range_peak(system: StateSpace, rng: FrequencyRange) -> PeakGain:
    """The level-set peak of :math:`\\sigma_{\\max}(G(\\lambda))` on the range (frequency in rad/s).
    """
    system, rng = in_range_domain(system, rng)
    return peak_gain(system, rng.band)


def range_grid_peak(system: StateSpace, rng: FrequencyRange, points: int = 4000) -> float:
    """The largest :math:`\\sigma_{\\max}` on a dense grid over the range (an independent check)."""
    system, rng = in_range_domain(system, rng)
    return grid_peak(system, rng.band, points)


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
            system = StateSpace(T_left @ system.A @ T, T_left @ system.B, system.C @ T, system.D,
                                system.dt)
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


def well_conditioned(system: StateSpace) -> tuple[StateSpace, np.ndarray | None]:
    """The system in balanced coordinates when it is stable and minimal, else as given.

    Returns ``(system, T)`` with ``x = T x_balanced`` (``T`` None when unchanged;
    ``n x r`` when only the minimal part, of order r, is kept).
    The LMI of a lightly damped or widely spread closed loop is far better
    conditioned in these coordinates (the same input-output map); a discrete
    system is balanced through its bilinear equivalent
    (:func:`~hinfblocks.synthesis.systems.lti.balanced_coordinates`).
    """
    if not system.is_stable():
        return system, None
    basis = np.eye(system.n_states)
    try:
        T = balanced_coordinates(system)
    except (np.linalg.LinAlgError, ValueError):
        # Not minimal: balance the minimal part (the same input-output map).
        minimal, basis, _ = movable_part(system.A, system.B, system.C)
        if minimal.n_states == 0:
            return system, None
        system = StateSpace(minimal.A, minimal.B, minimal.C, system.D, system.dt)
        try:
            T = balanced_coordinates(system)
        except (np.linalg.LinAlgError, ValueError):
            return system, basis
    if not np.all(np.isfinite(T)) or np.linalg.cond(T) > BALANCING_CONDITION_LIMIT:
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
        im = add_terms(im, self.M_im)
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


#: ``_inequality_problem(key, n, m, r, complex_supply, minimize)``: compiled once per shape,
#: rebuilt after a solver fault.
_inequality_problem = CompiledCache(_InequalityProblem, INEQUALITY_CACHE_SIZE)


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


#: ``_equality_form_problem(n, m)``: compiled once per shape, rebuilt after a solver fault.
_equality_form_problem = CompiledCache(_EqualityFormProblem, EQUALITY_CACHE_SIZE)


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
    status = solve(problem.problem, stats,
                   what=f"the KYP equality-form LMI on the {rng.describe()}")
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
    if residual > EQUALITY_RESIDUAL_RTOL * scale or not lmi_max < -CERTIFICATE_MARGIN:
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
    scale = max(1.0, float(np.abs(supply).max()))
    return bool(np.abs(block).max() <= SUPPLY_AT_INFINITY_RTOL * scale)


def _solve(system: StateSpace, rng: FrequencyRange, supply: np.ndarray | None, bound,
           stats: SolverStats | None) -> tuple[str, GkypCertificate | None]:
    """One GKYP feasibility SDP in balanced coordinates, re-checked in NumPy."""
    balanced, T = well_conditioned(system)
    rho = supply if supply is not None else gain_supply(bound, system.n_outputs, system.n_inputs)
    if (supply is not None and rng.kind == "full" and not rng.discrete
            and _lossless_at_infinity(balanced, rho)):
        return _equality_form_certificate(balanced, rng, rho, stats, T)
    L, M = split_supply(balanced, rho)
    complex_supply = bool(np.abs(M.imag).max() > 0) if np.iscomplexobj(M) else False
    problem = _inequality_problem((rng.kind, rng.discrete), balanced.n_states, system.n_inputs,
                                  L.shape[0], complex_supply, False)
    problem.set(balanced, rng, L, M)
    what = (f"the GKYP LMI for the gain bound {bound:.9g}" if supply is None
            else "the GKYP LMI for a supply rate") + f" on the {rng.describe()}"
    reused = problem.problem.status is not None  # compiled earlier and solved: warm data
    status = solve(problem.problem, stats, what=what)
    certificate = _checked(problem, status, balanced, rng, bound, T, supply)
    if certificate is None and reused:
        # a problem re-solved with its data updated in place can miss a borderline
        # certificate that a fresh solve finds (seen at 1.0001 times a peak): once more, cold
        status = solve(problem.problem, stats, what=what, cold=True)
        certificate = _checked(problem, status, balanced, rng, bound, T, supply)
    return status, certificate


def _checked(problem, status: str, balanced, rng, bound, T, supply):
    """The solved LMI's certificate re-checked in NumPy, or None."""
    if status == FAILED or problem.P[0].value is None:
        return None
    P = hermitian_value(problem.P)
    Q = hermitian_value(problem.Q) if problem.Q is not None else None
    return check_certificate(balanced, rng, bound, P, Q, realization=T, supply=supply)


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


@dataclass(frozen=True)
class InequalityCertificate:
    """The outcome of :func:`certify_inequality`.

    Attributes
    ----------
    certificate : GkypCertificate or None
        The (P, Q) pair that passed the strict NumPy re-check, or None.
    status : str
        The solver status of the attempt that decided.
    """

    certificate: GkypCertificate | None
    status: str

    @property
    def certified(self) -> bool:
        """A certificate passed the NumPy re-check."""
        return self.certificate is not None


@dataclass(frozen=True)
class SmallestBound:
    """The outcome of :func:`smallest_bound`.

    Attributes
    ----------
    gamma : float
        The smallest level at which the GKYP LMI is feasible (to solver accuracy).
    certificate : GkypCertificate or None
        The NumPy-checked certificate at ``gamma * (1 + SMALLEST_BOUND_SLACK)``, or None
        when that re-check failed (then ``gamma`` is the solver's value only).
    """

    gamma: float
    certificate: GkypCertificate | None

    @property
    def certified(self) -> bool:
        """The level ``gamma`` (with its slack) is backed by a NumPy-checked certificate."""
        return self.certificate is not None


def certify_inequality(system: StateSpace, rng: FrequencyRange, supply: np.ndarray,
                       stats: SolverStats | None = None) -> InequalityCertificate:
    """Certify :math:`[G(\\lambda); I]^*\\Pi[G(\\lambda); I] < 0` on ``rng`` for a Hermitian Π.

    Solved in balanced coordinates (and once more on :math:`G(c/s)` when that
    fails, see :func:`certify`); on the continuous full axis with
    :math:`[D; I]^*\\Pi[D; I] = 0` in the equality form of
    :class:`_EqualityFormProblem` (the certificate then proves the inequality
    at every finite frequency, with equality at infinity). The caller
    cross-checks the verdict against the frequency response (e.g.
    :func:`~hinfblocks.synthesis.passivity.certify_passivity`). The domain is
    the system's (:func:`in_range_domain`).

    Returns an :class:`InequalityCertificate` (the certificate or None, and the solver status).

    Raises
    ------
    SolverFault
        When every solver raised on an LMI (see :func:`~hinfblocks.synthesis.lmi.sdp.solve`).
    """
    _check_system(system, rng)
    system, rng = in_range_domain(system, rng)
    supply = np.asarray(supply)
    split_supply(system, supply)  # validates the shape and symmetry
    status, certificate = _solve_with_retry(system, rng, supply, None, stats)
    return InequalityCertificate(certificate, status)


@dataclass(frozen=True)
class GkypAnalysis:
    """The outcome of a GKYP gain analysis, with its independent cross-checks.

    ``certified`` is a statement about the frequency response on the range
    only: the finite-frequency LMI does not imply stability. ``stable`` says
    whether the system is stable (:func:`~hinfblocks.synthesis.systems.lti.is_stable`);
    for an unstable system a certified bound is **not** a bound on any
    signal gain (e.g. ``certify(1/(s - 1), full, 10)`` certifies
    :math:`|G(j\\omega)| < 10` and reports ``stable`` False).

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
    stable : bool
        Every pole inside the stability region (continuous: Re < 0; discrete: abs < 1).
    """

    certified: bool
    bound: float
    certificate: GkypCertificate | None
    peak: PeakGain
    grid_peak: float
    status: str
    reason: str
    stable: bool = True


def _failure_reason(peak: PeakGain, bound: float, status: str) -> str:
    if peak.value >= bound:
        return f"the band peak {peak.value:.6g} is not below the bound {bound:.6g}"
    return (f"the LMI solver found no certificate ({status}) although the band peak "
            f"{peak.value:.6g} is below the bound {bound:.6g}: the bound is within the "
            "strictness margin of the peak or the realization is ill-conditioned")


def certify(system: StateSpace, rng: FrequencyRange, bound: float,
            stats: SolverStats | None = None) -> GkypAnalysis:
    """Certify :math:`\\sigma_{\\max}(G(\\lambda)) < \\gamma` on ``rng`` by the GKYP LMI.

    A discrete system (``dt`` set, or a discrete ``rng``) is analysed on the
    unit circle (:func:`in_range_domain`). The LMI is solved in balanced
    coordinates when the system is stable and minimal (:func:`well_conditioned`;
    the certificate records ``T``). When that finds no certificate although the
    peak is below the bound, and a continuous system is stable, the LMI is
    solved once more for :math:`G(c/s)` on the mapped range
    (:func:`reciprocal_system`; the certificate records ``c``), in variables
    that stay well scaled for modes far faster than a low band. The answer is cross-checked:
    a NumPy certificate for a bound below the level-set peak is a
    contradiction and raises :class:`VerificationError`. A peak below the
    bound without a certificate is reported (``certified`` False, ``reason``
    says so), never hidden; so is a solver that raised (a panic included).
    The result's ``stable`` says whether the bound concerns a stable system.

    Raises
    ------
    ValueError
        For a non-positive or non-finite ``bound``.

    Examples
    --------
    >>> from hinfblocks.synthesis.systems.lti import transfer_function_to_state_space
    >>> lag = transfer_function_to_state_space([1.0], [1.0, 1.0])  # peak 1 at DC
    >>> certify(lag, FrequencyRange.low(1.0), 1.01).certified
    True
    >>> unstable = certify(transfer_function_to_state_space([1.0], [1.0, -1.0]),
    ...                    FrequencyRange.full(), 10.0)
    >>> unstable.certified, unstable.stable
    (True, False)
    """
    _check_system(system, rng)
    system, rng = in_range_domain(system, rng)
    bound = float(bound)
    if not (np.isfinite(bound) and bound > 0):
        raise ValueError(f"bound must be a positive finite gain; got {bound}")
    stable = system.is_stable()
    try:
        peak = range_peak(system, rng)
    except ValueError as error:
        infinite = PeakGain(np.inf, np.inf, np.nan)
        return GkypAnalysis(False, bound, None, infinite, np.inf, FAILED, str(error), stable)
    grid = range_grid_peak(system, rng)
    attempt = _solve_with_retry if peak.value < bound else _solve
    try:
        status, certificate = attempt(system, rng, None, bound, stats)
    except SolverFault as fault:
        return GkypAnalysis(False, bound, None, peak, grid, FAILED, str(fault), stable)
    if certificate is not None and peak.value > bound * (1 + CONSISTENCY_RTOL):
        raise VerificationError(
            f"GKYP certificate for gain {bound:.6g} on the {rng.describe()} contradicts the "
            f"level-set peak {peak.value:.6g} at {peak.frequency:.6g} rad/s"
        )
    if certificate is not None:
        return GkypAnalysis(True, bound, certificate, peak, grid, status, "", stable)
    return GkypAnalysis(False, bound, None, peak, grid, status,
                        _failure_reason(peak, bound, status), stable)


def smallest_bound(system: StateSpace, rng: FrequencyRange,
                   stats: SolverStats | None = None) -> SmallestBound:
    """The smallest :math:`\\gamma` for which the GKYP LMI is feasible (one SDP).

    Returns a :class:`SmallestBound`; for an exact solver ``gamma`` equals the
    band peak (the lemma is lossless). Raises :class:`VerificationError` if the
    solver fails (:class:`~hinfblocks.synthesis.lmi.sdp.SolverFault` if it raised).
    """
    _check_system(system, rng)
    system, rng = in_range_domain(system, rng)
    reference = range_peak(system, rng).value
    reference = reference if reference > 0 else 1.0
    L, M = split_supply(system, gain_supply(reference, system.n_outputs, system.n_inputs))
    problem = _inequality_problem((rng.kind, rng.discrete), system.n_states, system.n_inputs,
                                  L.shape[0], False, True)
    problem.set(system, rng, L, M.real)
    status = solve(problem.problem, stats,
                   what=f"the GKYP bound minimization on the {rng.describe()}")
    if status == FAILED or problem.t.value is None:
        raise VerificationError(
            f"the GKYP bound minimization on the {rng.describe()} failed ({problem.problem.status})"
        )
    gamma = reference * float(np.sqrt(problem.t.value))
    P = hermitian_value(problem.P)
    Q = hermitian_value(problem.Q) if problem.Q is not None else None
    return SmallestBound(gamma, check_certificate(system, rng, gamma * (1 + SMALLEST_BOUND_SLACK),
                                                  P, Q, margin=0.0))

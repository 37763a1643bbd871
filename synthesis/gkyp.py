"""Generalized KYP analysis (Iwasaki & Hara 2005) for continuous-time frequency ranges.

For :math:`G(s) = C(sI - A)^{-1}B + D` and a frequency range given by
:math:`(\\Phi, \\Psi)`, the gain bound
:math:`\\sigma_{\\max}(G(j\\omega)) < \\gamma` on the range holds if and only if
there are Hermitian :math:`P, Q`, :math:`Q > 0`, with

.. math::

    \\begin{bmatrix} A & B \\\\ I & 0 \\end{bmatrix}^*
    (\\Phi \\otimes P + \\Psi \\otimes Q)
    \\begin{bmatrix} A & B \\\\ I & 0 \\end{bmatrix}
    + \\begin{bmatrix} C & D \\\\ 0 & I \\end{bmatrix}^* \\Pi
      \\begin{bmatrix} C & D \\\\ 0 & I \\end{bmatrix} < 0,
    \\qquad \\Pi = \\begin{bmatrix} \\gamma^{-2} I & 0 \\\\ 0 & -I \\end{bmatrix}

(eq. 13 of the SEA paper with :math:`\\Pi` divided by :math:`\\gamma^2`, which
keeps the LMI scaled when :math:`\\gamma` is small). Continuous time,
:math:`\\Phi = [0\\ 1; 1\\ 0]`, and

============  ==========================  ==========================================
range          :math:`\\Psi`                 :math:`[j\\omega;1]^*\\Psi[j\\omega;1] \\ge 0`
============  ==========================  ==========================================
low            ``[-1 0; 0 ω_l²]``           :math:`|\\omega| \\le \\omega_l`
middle         ``[-1 jω_c; -jω_c -ω₁ω₂]``   :math:`\\omega_1 \\le \\omega \\le \\omega_2`
high           ``[1 0; 0 -ω_h²]``           :math:`|\\omega| \\ge \\omega_h`
full           (no :math:`Q`)               all :math:`\\omega`
============  ==========================  ==========================================

with :math:`\\omega_c = (\\omega_1 + \\omega_2)/2` (checked against MATH.md
by evaluating the quadratic forms). The middle range needs complex Hermitian
:math:`P = P_r + jP_i`, :math:`Q = Q_r + jQ_i`; a Hermitian LMI
:math:`L_r + jL_i < 0` is solved as the real LMI
:math:`[L_r\\ -L_i;\\ L_i\\ L_r] < 0`. A discrete-time range (the unit
circle, :math:`|\\theta| \\le \\vartheta_l`) only changes :math:`\\Phi` and
:math:`\\Psi`: :class:`FrequencyRange` is the single place that defines them.

The finite-frequency LMI does not imply stability; certificates here are of
the frequency-domain inequality only. Every analysis is cross-checked against
:func:`~hinfblocks.synthesis.norms.peak_gain` and
:func:`~hinfblocks.synthesis.norms.grid_peak`.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from .errors import VerificationError
from .lti import StateSpace, balanced_coordinates
from .norms import PeakGain, grid_peak, peak_gain
from .sdp import FAILED, STRICT_MARGIN, SolverStats, negative_definite, solve

RANGE_KINDS = ("low", "middle", "high", "full")

#: A certificate's LMI counts as verified when its largest eigenvalue,
#: recomputed in NumPy from the returned (P, Q), is below -CERTIFICATE_MARGIN:
#: half the strictness margin the solver was asked for (the other half absorbs
#: the solver's residual).
CERTIFICATE_MARGIN = 0.5 * STRICT_MARGIN

#: A peak that exceeds a bound certified by GKYP by more than this relative
#: amount means the certificate is wrong (peak_gain is accurate to 1e-7).
CONSISTENCY_RTOL = 1e-6


@dataclass(frozen=True)
class FrequencyRange:
    """A continuous-time frequency range of the generalized KYP lemma.

    Attributes
    ----------
    kind : {"low", "middle", "high", "full"}
    omega1 : float
        rad/s: :math:`\\omega_l` (low), :math:`\\omega_1` (middle),
        :math:`\\omega_h` (high); unused (0) for full.
    omega2 : float
        rad/s: :math:`\\omega_2` (middle only; ``inf`` otherwise).
    """

    kind: str
    omega1: float = 0.0
    omega2: float = np.inf

    def __post_init__(self):
        if self.kind not in RANGE_KINDS:
            raise ValueError(f"kind must be one of {RANGE_KINDS}; got {self.kind!r}")
        w1, w2 = float(self.omega1), float(self.omega2)
        object.__setattr__(self, "omega1", w1)
        object.__setattr__(self, "omega2", w2)
        if self.kind in ("low", "high") and not (np.isfinite(w1) and w1 > 0):
            raise ValueError(f"a {self.kind} range needs a finite omega1 > 0 rad/s; got {w1}")
        if self.kind == "middle" and not (0 <= w1 < w2 < np.inf):
            raise ValueError(
                f"a middle range needs 0 <= omega1 < omega2 < inf rad/s; got ({w1}, {w2})"
            )

    @classmethod
    def low(cls, omega_l: float) -> FrequencyRange:
        """:math:`|\\omega| \\le \\omega_l` (rad/s)."""
        return cls("low", omega_l)

    @classmethod
    def middle(cls, omega1: float, omega2: float) -> FrequencyRange:
        """:math:`\\omega_1 \\le |\\omega| \\le \\omega_2` (rad/s; both signs for a real system)."""
        return cls("middle", omega1, omega2)

    @classmethod
    def high(cls, omega_h: float) -> FrequencyRange:
        """:math:`|\\omega| \\ge \\omega_h` (rad/s)."""
        return cls("high", omega_h)

    @classmethod
    def full(cls) -> FrequencyRange:
        """All frequencies (the bounded-real lemma)."""
        return cls("full")

    @property
    def band(self) -> tuple[float, float]:
        """``(lo, hi)`` in rad/s, for :func:`~hinfblocks.synthesis.norms.peak_gain`."""
        return {
            "low": (0.0, self.omega1),
            "middle": (self.omega1, self.omega2),
            "high": (self.omega1, np.inf),
            "full": (0.0, np.inf),
        }[self.kind]

    @property
    def is_complex(self) -> bool:
        """True when the LMI needs complex Hermitian P, Q (the middle range)."""
        return self.kind == "middle"

    @property
    def has_q(self) -> bool:
        return self.kind != "full"

    def phi(self) -> np.ndarray:
        """:math:`\\Phi` (continuous time: the imaginary axis)."""
        return np.array([[0.0, 1.0], [1.0, 0.0]], dtype=complex)

    def psi(self) -> np.ndarray:
        """:math:`\\Psi` (zero for the full range)."""
        w1, w2 = self.omega1, self.omega2
        if self.kind == "low":
            return np.array([[-1.0, 0.0], [0.0, w1**2]], dtype=complex)
        if self.kind == "high":
            return np.array([[1.0, 0.0], [0.0, -(w1**2)]], dtype=complex)
        if self.kind == "middle":
            wc = 0.5 * (w1 + w2)
            return np.array([[-1.0, 1j * wc], [-1j * wc, -w1 * w2]])
        return np.zeros((2, 2), dtype=complex)

    def time_scaled(self, omega0: float) -> FrequencyRange:
        """The same range in the time unit ``1/omega0`` s (frequencies divided by ``omega0``)."""
        if self.kind == "full":
            return self
        return FrequencyRange(self.kind, self.omega1 / omega0, self.omega2 / omega0)

    def reciprocal(self, c: float) -> FrequencyRange:
        """The image of the range under :math:`s \\mapsto c/s` (``c > 0`` in rad²/s²).

        :math:`\\nu = c/\\omega`: a low range becomes a high one and back, a middle
        range :math:`[\\omega_1, \\omega_2]` becomes :math:`[c/\\omega_2, c/\\omega_1]`
        (a high range when :math:`\\omega_1 = 0`), the full axis stays itself.
        """
        c = float(c)
        w1, w2 = self.omega1, self.omega2
        if self.kind == "low":
            return FrequencyRange.high(c / w1)
        if self.kind == "high":
            return FrequencyRange.low(c / w1)
        if self.kind == "middle":
            return FrequencyRange.high(c / w2) if w1 == 0 else FrequencyRange.middle(c / w2, c / w1)
        return self

    def describe(self) -> str:
        lo, hi = self.band
        return f"{self.kind} range [{lo:.6g}, {hi:.6g}] rad/s"


# --------------------------------------------------------------------------------------
# cvxpy building blocks shared with the synthesis LMIs
# --------------------------------------------------------------------------------------
class RangeParameters:
    """cvxpy Parameters for one range kind, so a compiled problem serves any band.

    ``psi11`` is a constant (±1); ``psi22`` and ``omega_c`` are Parameters.
    """

    def __init__(self, kind: str):
        self.kind = kind
        self.psi11 = {"low": -1.0, "middle": -1.0, "high": 1.0, "full": 0.0}[kind]
        self.psi22 = cp.Parameter(name="psi22")
        self.omega_c = cp.Parameter(nonneg=True, name="omega_c")

    def set(self, rng: FrequencyRange):
        if rng.kind != self.kind:
            raise ValueError(f"compiled for a {self.kind} range; got a {rng.kind} range")
        psi = rng.psi()
        self.psi22.value = float(psi[1, 1].real)
        self.omega_c.value = float(psi[0, 1].imag)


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


def kyp_form(AB, E, P, Q, rp: RangeParameters, wc_AB, constraints: list):
    """``(re, im)`` of :math:`F^*(\\Phi\\otimes P + \\Psi\\otimes Q)F` with :math:`F = [AB; E]`.

    ``AB`` is a Parameter (``[A B]``), ``E = [I 0]`` a constant, ``wc_AB`` the
    Parameter ``ω_c [A B]`` (middle range only). The quadratic term
    :math:`AB^T Q\\, AB` goes through an auxiliary variable ``V = Q AB`` (an
    equality in ``constraints``) so that the problem stays DPP.
    """
    Pr, Pi = P
    re = AB.T @ Pr @ E + E.T @ Pr @ AB
    im = None if Pi is None else AB.T @ Pi @ E + E.T @ Pi @ AB
    if Q is None:
        return re, im
    Qr, Qi = Q
    n, k = AB.shape
    Vr = cp.Variable((n, k))
    constraints.append(Vr == Qr @ AB)
    re = re + rp.psi11 * (AB.T @ Vr) + rp.psi22 * (E.T @ Qr @ E)
    if Qi is not None:
        Vi = cp.Variable((n, k))
        constraints.append(Vi == Qi @ AB)
        im = im + rp.psi11 * (AB.T @ Vi) + rp.psi22 * (E.T @ Qi @ E)
        im = im + wc_AB.T @ Qr @ E - E.T @ Qr @ wc_AB
        re = re - (wc_AB.T @ Qi @ E - E.T @ Qi @ wc_AB)
    return re, im


def xi_form(P, Q, rp: RangeParameters):
    """``(re, im)`` of :math:`\\Phi\\otimes P + \\Psi\\otimes Q` (2n x 2n), for the FI LMI."""
    Pr, Pi = P
    n = Pr.shape[0]
    zero = np.zeros((n, n))
    re = cp.bmat([[zero, Pr], [Pr, zero]])
    im = None if Pi is None else cp.bmat([[zero, Pi], [Pi, zero]])
    if Q is None:
        return re, im
    Qr, Qi = Q
    re = re + cp.bmat([[rp.psi11 * Qr, zero], [zero, rp.psi22 * Qr]])
    if Qi is not None:
        im = im + cp.bmat([[rp.psi11 * Qi, rp.omega_c * Qr], [-rp.omega_c * Qr, rp.psi22 * Qi]])
        re = re + cp.bmat([[zero, -rp.omega_c * Qi], [rp.omega_c * Qi, zero]])
    return re, im


def q_positive(Q, margin: float = STRICT_MARGIN):
    """``Q > 0`` for a Hermitian ``(Qr, Qi)``."""
    Qr, Qi = Q
    M = embed(Qr, Qi)
    return (M + M.T) / 2 >> margin * np.eye(M.shape[0])


def hermitian_value(pair) -> np.ndarray:
    re, im = pair
    return re.value + (0 if im is None else 1j * np.asarray(im.value))


# --------------------------------------------------------------------------------------
# NumPy (solver-independent) residual of a certificate
# --------------------------------------------------------------------------------------
def gkyp_matrix(system: StateSpace, rng: FrequencyRange, bound: float, P: np.ndarray,
                Q: np.ndarray | None) -> np.ndarray:
    """The GKYP LMI's left-hand side (Hermitian) evaluated in NumPy with complex arithmetic."""
    A, B, C, D = system.A, system.B, system.C, system.D
    n, m = B.shape
    F = np.block([[A, B], [np.eye(n), np.zeros((n, m))]])
    G = np.hstack([C, D])
    core = np.kron(rng.phi(), P) + (np.kron(rng.psi(), Q) if Q is not None else 0)
    L = F.T @ core @ F + G.T @ G / bound**2
    L[n:, n:] -= np.eye(m)
    return (L + L.conj().T) / 2


@dataclass(frozen=True)
class GkypCertificate:
    """Hermitian (P, Q) proving :math:`\\sigma_{\\max}(G(j\\omega)) < \\gamma` on a range.

    Attributes
    ----------
    range : FrequencyRange
    bound : float
        :math:`\\gamma`.
    P, Q : ndarray
        Complex for the middle range; ``Q`` is None for the full range.
    lmi_max_eigenvalue : float
        Largest eigenvalue of the LMI recomputed in NumPy (< 0).
    q_min_eigenvalue : float
        Smallest eigenvalue of ``Q`` (> 0; ``inf`` without Q).
    """

    range: FrequencyRange
    bound: float
    P: np.ndarray
    Q: np.ndarray | None
    lmi_max_eigenvalue: float
    q_min_eigenvalue: float
    realization: np.ndarray | None = None
    frequency_map: float | None = None

    def certified_system(self, system: StateSpace) -> tuple[StateSpace, FrequencyRange]:
        """The system and range (P, Q) are a certificate for, built from the analysed ``system``.

        ``frequency_map`` ``c`` (rad²/s²) means the LMI was solved for
        :math:`G(c/s)` (:func:`reciprocal_system`) on ``range.reciprocal(c)``;
        ``realization`` ``T`` then maps the coordinates of that system.
        """
        rng = self.range
        if self.frequency_map is not None:
            system = reciprocal_system(system, self.frequency_map)
            rng = rng.reciprocal(self.frequency_map)
        if self.realization is not None:
            T = self.realization
            T_left = np.linalg.pinv(T)
            system = StateSpace(T_left @ system.A @ T, T_left @ system.B, system.C @ T, system.D)
        return system, rng


def check_certificate(system: StateSpace, rng: FrequencyRange, bound: float, P, Q,
                      margin: float = CERTIFICATE_MARGIN,
                      realization: np.ndarray | None = None) -> GkypCertificate | None:
    """Re-check (P, Q) in NumPy; the certificate if it holds with ``margin``, else None.

    ``realization`` is the state transformation ``T`` (``x = T x_cert``) of
    the coordinates ``system`` is in, recorded in the certificate.
    """
    L = gkyp_matrix(system, rng, bound, P, Q)
    lmi_max = float(np.linalg.eigvalsh(L).max())
    q_min = float(np.linalg.eigvalsh((Q + Q.conj().T) / 2).min()) if Q is not None else np.inf
    if lmi_max < -margin and q_min > 0:
        return GkypCertificate(rng, float(bound), P, Q, lmi_max, q_min, realization)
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
    conditioned in these coordinates (the same input-output map).
    """
    if not system.is_stable():
        return system, None
    basis = np.eye(system.n_states)
    try:
        T = balanced_coordinates(system)
    except (np.linalg.LinAlgError, ValueError):
        # Not minimal: balance the minimal part (the same input-output map).
        from .fixed_modes import movable_part

        minimal, basis, _ = movable_part(system.A, system.B, system.C)
        if minimal.n_states == 0:
            return system, None
        system = StateSpace(minimal.A, minimal.B, minimal.C, system.D)
        try:
            T = balanced_coordinates(system)
        except (np.linalg.LinAlgError, ValueError):
            return system, basis
    if not np.all(np.isfinite(T)) or np.linalg.cond(T) > 1e12:
        return system, basis
    return system.similarity(T), basis @ T


# --------------------------------------------------------------------------------------
# Compiled analysis problems
# --------------------------------------------------------------------------------------
class _AnalysisProblem:
    """The GKYP LMI of a system with (n states, m inputs, p outputs), compiled once.

    Parameters: ``AB = [A B]``, ``CDg = [C D]/γ_ref``, the range. With
    ``minimize`` the level ``t = (γ/γ_ref)²`` is a variable (minimized);
    otherwise ``t = 1`` and the problem is a feasibility test at ``γ_ref``.
    """

    def __init__(self, kind: str, n: int, m: int, p: int, minimize: bool):
        self.rp = RangeParameters(kind)
        cplx = kind == "middle"
        self.AB = cp.Parameter((n, n + m), name="AB")
        self.CDg = cp.Parameter((p, n + m), name="CDg")
        self.wc_AB = cp.Parameter((n, n + m), name="wc_AB") if cplx else None
        E = np.hstack([np.eye(n), np.zeros((n, m))])
        self.P = hermitian_variable(n, cplx, "P")
        self.Q = hermitian_variable(n, cplx, "Q") if kind != "full" else None
        constraints = []
        re, im = kyp_form(self.AB, E, self.P, self.Q, self.rp, self.wc_AB, constraints)
        w_block = np.zeros((n + m, n + m))
        w_block[n:, n:] = np.eye(m)
        self.t = cp.Variable(nonneg=True, name="t") if minimize else 1.0
        top = cp.bmat([[re - w_block, self.CDg.T], [self.CDg, -self.t * np.eye(p)]])
        if im is not None:
            zeros = np.zeros((n + m, p))
            im = cp.bmat([[im, zeros], [zeros.T, np.zeros((p, p))]])
        constraints.append(negative_definite(embed(top, im)))
        if self.Q is not None:
            constraints.append(q_positive(self.Q))
        objective = cp.Minimize(self.t) if minimize else cp.Minimize(0)
        self.problem = cp.Problem(objective, constraints)

    def set(self, system: StateSpace, rng: FrequencyRange, gamma_ref: float):
        AB = np.hstack([system.A, system.B])
        self.AB.value = AB
        self.CDg.value = np.hstack([system.C, system.D]) / gamma_ref
        self.rp.set(rng)
        if self.wc_AB is not None:
            self.wc_AB.value = self.rp.omega_c.value * AB


@functools.lru_cache(maxsize=64)
def _analysis_problem(kind: str, n: int, m: int, p: int, minimize: bool) -> _AnalysisProblem:
    return _AnalysisProblem(kind, n, m, p, minimize)


@dataclass(frozen=True)
class GkypAnalysis:
    """The outcome of a GKYP analysis, with its independent cross-checks.

    Attributes
    ----------
    certified : bool
        A certificate for ``bound`` was found and re-checked in NumPy.
    bound : float
    certificate : GkypCertificate or None
    peak : PeakGain
        The band peak by the level-set method.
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


def _check_system(system: StateSpace, rng: FrequencyRange):
    if not isinstance(system, StateSpace):
        raise TypeError(f"system must be a StateSpace; got {type(system).__name__}")
    if not isinstance(rng, FrequencyRange):
        raise TypeError(f"rng must be a FrequencyRange; got {type(rng).__name__}")
    if system.n_states == 0:
        raise ValueError("GKYP analysis needs a system with states; a static gain has none")


def certify(system: StateSpace, rng: FrequencyRange, bound: float,
            stats: SolverStats | None = None) -> GkypAnalysis:
    """Certify :math:`\\sigma_{\\max}(G(j\\omega)) < \\gamma` on ``rng`` by the GKYP LMI.

    The LMI is solved in balanced coordinates when the system is stable and
    minimal (:func:`well_conditioned`; the certificate records ``T``). When
    that finds no certificate although the peak is below the bound, and the
    system is stable, the LMI is solved once more for :math:`G(c/s)` on the
    mapped range (:func:`reciprocal_system`; the certificate records ``c``):
    the same frequency-domain inequality, in variables that stay well scaled
    when the loop has modes far faster than a low band (a refined SOF loop
    can have a pole 300x faster than the band it shapes). The
    answer is cross-checked: a NumPy certificate for a bound below the
    level-set peak is a contradiction and raises :class:`VerificationError`.
    A peak below the bound without a certificate is reported (``certified``
    False, ``reason`` says so), never hidden.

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
        peak = peak_gain(system, rng.band)
    except ValueError as error:
        infinite = PeakGain(np.inf, np.inf, np.nan)
        return GkypAnalysis(False, bound, None, infinite, np.inf, FAILED, str(error))
    grid = grid_peak(system, rng.band)
    status, certificate = _solve_certificate(system, rng, bound, stats)
    if certificate is None and peak.value < bound and system.is_stable():
        # An ill-scaled LMI (modes far from the band): retry on G(c/s), see reciprocal_system.
        c = reciprocal_scale(system, rng)
        status, certificate = _solve_certificate(reciprocal_system(system, c), rng.reciprocal(c),
                                                 bound, stats)
        if certificate is not None:
            certificate = dataclasses.replace(certificate, range=rng, frequency_map=c)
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


def _solve_certificate(system: StateSpace, rng: FrequencyRange, bound: float,
                       stats: SolverStats | None) -> tuple[str, GkypCertificate | None]:
    """One GKYP feasibility SDP at ``bound`` in balanced coordinates, re-checked in NumPy."""
    balanced, T = well_conditioned(system)
    problem = _analysis_problem(rng.kind, balanced.n_states, system.n_inputs, system.n_outputs,
                                False)
    problem.set(balanced, rng, bound)
    status = solve(problem.problem, stats)
    if status == FAILED or problem.P[0].value is None:
        return status, None
    P = hermitian_value(problem.P)
    Q = hermitian_value(problem.Q) if problem.Q is not None else None
    return status, check_certificate(balanced, rng, bound, P, Q, realization=T)


def smallest_bound(system: StateSpace, rng: FrequencyRange,
                   stats: SolverStats | None = None) -> tuple[float, GkypCertificate | None]:
    """The smallest :math:`\\gamma` for which the GKYP LMI is feasible (one SDP).

    Returns ``(gamma, certificate)``; for an exact solver ``gamma`` equals the
    band peak (the lemma is lossless). Raises :class:`VerificationError` if the
    solver fails.
    """
    _check_system(system, rng)
    reference = peak_gain(system, rng.band).value
    reference = reference if reference > 0 else 1.0
    problem = _analysis_problem(rng.kind, system.n_states, system.n_inputs, system.n_outputs,
                                True)
    problem.set(system, rng, reference)
    status = solve(problem.problem, stats)
    if status == FAILED or problem.t.value is None:
        raise VerificationError(
            f"the GKYP bound minimization on the {rng.describe()} failed ({problem.problem.status})"
        )
    gamma = reference * float(np.sqrt(problem.t.value))
    P = hermitian_value(problem.P)
    Q = hermitian_value(problem.Q) if problem.Q is not None else None
    return gamma, check_certificate(system, rng, gamma * (1 + 1e-9), P, Q, margin=0.0)

"""The cvxpy building blocks of the KYP-type LMIs: Hermitian variables and Φ/Ψ quadratic forms.

A Hermitian matrix :math:`X = X_r + jX_i` is a pair ``(re, im)`` of cvxpy
expressions (``im`` None for a real one) and enters an LMI through its real
form :func:`embed`, :math:`[X_r\\ -X_i;\\ X_i\\ X_r]`. :func:`kyp_form` and
:func:`xi_form` build the generalized KYP terms
:math:`F^*(\\Phi\\otimes P + \\Psi\\otimes Q)F` and
:math:`\\Phi\\otimes P + \\Psi\\otimes Q` of one frequency range
(:class:`RangeParameters`), in a
form that keeps the problems DPP (data as Parameters, products of two
Parameter-dependent terms through auxiliary equalities). Shared by the
analysis LMIs (:mod:`hinfblocks.synthesis.lmi.gkyp`) and the SOF synthesis
LMIs (:mod:`hinfblocks.synthesis.sof.lmis`).
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from ..systems.frequency_range import RANGE_KINDS, FrequencyRange
from .sdp import STRICT_MARGIN

__all__ = ["RangeParameters", "hermitian_variable", "embed", "add_terms", "kyp_form",
           "xi_form", "q_positive", "hermitian_value"]


class RangeParameters:
    """The coefficients of Φ and Ψ for one (kind, domain) as constants and cvxpy Parameters.

    With :math:`\\Phi = [\\phi_{11}\\ \\phi_{12}; \\bar\\phi_{12}\\ \\phi_{22}]` and
    :math:`\\Psi` likewise, a compiled problem serves any band of its kind:
    what is fixed by the kind is a float, what the band sets is a Parameter.
    ``psi12`` is :math:`\\alpha + j\\beta`; ``alpha``/``beta`` are floats or
    Parameters. Products with plant data (``alpha * [A B]``) must themselves be
    Parameters for DPP: :meth:`scaled` registers them and :meth:`refresh`
    recomputes their values after the data or the band changes.
    """

    def __init__(self, kind: str, discrete: bool = False):
        if kind not in RANGE_KINDS:
            raise ValueError(f"kind must be one of {RANGE_KINDS}; got {kind!r}")
        self.kind, self.discrete = kind, bool(discrete)
        self.phi11, self.phi12, self.phi22 = (1.0, 0.0, -1.0) if discrete else (0.0, 1.0, 0.0)
        self.psi22 = cp.Parameter(name="psi22")
        self.alpha_value, self.beta_value = 0.0, 0.0
        if discrete:
            self.psi11 = 0.0
            self.alpha = {"low": 1.0, "high": -1.0, "full": 0.0}.get(kind)
            self.beta = 0.0
            if kind == "middle":
                self.alpha = cp.Parameter(name="psi12_re")
                self.beta = cp.Parameter(name="psi12_im")
        else:
            self.psi11 = {"low": -1.0, "middle": -1.0, "high": 1.0, "full": 0.0}[kind]
            self.alpha = 0.0
            self.beta = cp.Parameter(nonneg=True, name="omega_c") if kind == "middle" else 0.0
        self._scaled = []

    @property
    def key(self) -> tuple[str, bool]:
        return self.kind, self.discrete

    def set(self, rng: FrequencyRange):
        if (rng.kind, rng.discrete) != self.key:
            raise ValueError(
                f"compiled for a {'discrete' if self.discrete else 'continuous'} {self.kind} "
                f"range; got a {rng.describe()}"
            )
        psi = rng.psi()
        self.psi22.value = float(psi[1, 1].real)
        self.alpha_value, self.beta_value = float(psi[0, 1].real), float(psi[0, 1].imag)
        for coefficient, value in ((self.alpha, self.alpha_value), (self.beta, self.beta_value)):
            if isinstance(coefficient, cp.Parameter):
                coefficient.value = value
        self.refresh()

    def scaled(self, data: cp.Parameter, which: str):
        """``alpha * data`` or ``beta * data`` as an expression that keeps the problem DPP."""
        coefficient = self.alpha if which == "alpha" else self.beta
        if not isinstance(coefficient, cp.Parameter):
            return coefficient * data if coefficient else None
        product = cp.Parameter(data.shape, name=f"{which}_{data.name()}")
        self._scaled.append((product, data, which))
        return product

    def refresh(self):
        """Recompute the registered products from their data's current values."""
        for product, data, which in self._scaled:
            value = self.alpha_value if which == "alpha" else self.beta_value
            if data.value is not None:
                product.value = value * data.value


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


def add_terms(a, b):
    """``a + b`` where either may be None (a term that is zero)."""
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
        re = add_terms(re, alpha_AB.T @ Xr @ E + E.T @ Xr @ alpha_AB)
        if Xi is not None:
            im = add_terms(im, alpha_AB.T @ Xi @ E + E.T @ Xi @ alpha_AB)
    if beta_AB is not None:
        im = add_terms(im, beta_AB.T @ Xr @ E - E.T @ Xr @ beta_AB)
        if Xi is not None:
            re = add_terms(re, -(beta_AB.T @ Xi @ E - E.T @ Xi @ beta_AB))
    if not (isinstance(c22, (int, float)) and c22 == 0):
        re = add_terms(re, c22 * (E.T @ Xr @ E))
        if Xi is not None:
            im = add_terms(im, c22 * (E.T @ Xi @ E))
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
    return re + q_re, add_terms(im, q_im)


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
    return re + q_re, add_terms(im, q_im)


def q_positive(Q, margin: float = STRICT_MARGIN):
    """``Q > 0`` for a Hermitian ``(Qr, Qi)``."""
    Qr, Qi = Q
    M = embed(Qr, Qi)
    return (M + M.T) / 2 >> margin * np.eye(M.shape[0])


def hermitian_value(pair) -> np.ndarray:
    """The solved value ``re + j im`` of a Hermitian variable pair (real when ``im`` is None)."""
    re, im = pair
    return re.value + (0 if im is None else 1j * np.asarray(im.value))

"""The modes a static output-feedback gain can move, and the ones it cannot.

For :math:`\\dot x = Ax + Bu`, :math:`y = Cx` and :math:`u = Ky`, the
closed-loop matrix :math:`A + BKC` has, for every :math:`K`, the eigenvalues
of the uncontrollable part of :math:`(A, B)` and of the unobservable part of
:math:`(A, C)` (the *fixed modes*); the others are the eigenvalues of
:math:`A_m + B_m K C_m` for the minimal realization :math:`(A_m, B_m, C_m)` of
:math:`u \\to y`. A decay margin can only be asked of the latter (e.g. the SEA
weight's pole at -0.3 is unobservable from the measurement and stays put).

The subspaces are computed by orthogonal staircase steps (no powers of A).
"""

from __future__ import annotations

import numpy as np

from .lti import StateSpace

#: A direction counts as reached (controllable / observable) when its
#: component is above this fraction of ``max(1, ||[A B]||)``: well above
#: the roundoff of the orthogonalizations (~1e-15 relative), well below the
#: smallest physically meaningful coupling in the plants used here. (A
#: staircase over up to n powers of A accumulates more rounding than the single
#: factorizations of :mod:`hinfblocks.synthesis.lpv.lft`, hence not their 1e-10.)
REACHABILITY_RTOL = 1e-9

#: A staircase basis counts as orthonormal when :math:`\\|V^TV - I\\|_F` is below this
#: (rounding gives ~1e-15 per column); beyond it the projections are no similarity.
ORTHOGONALITY_ATOL = 1e-10

__all__ = ["ORTHOGONALITY_ATOL", "REACHABILITY_RTOL", "movable_part", "pbh_fixed_modes"]


def _reachable_basis(A: np.ndarray, B: np.ndarray, tol: float) -> np.ndarray:
    """An orthonormal basis of the controllable subspace of (A, B).

    Each Krylov block is projected out of the basis once; when that lost orthogonality
    (beyond :data:`ORTHOGONALITY_ATOL`: a long lightly damped chain driven at one end, whose
    Krylov vectors decay geometrically, came out with a +0.13 rad/s "mode" on 20 states),
    the staircase is redone projecting twice.
    """
    basis = _staircase(A, B, tol, twice=False)
    if np.linalg.norm(basis.T @ basis - np.eye(basis.shape[1])) <= ORTHOGONALITY_ATOL:
        return basis
    return _staircase(A, B, tol, twice=True)


def _staircase(A: np.ndarray, B: np.ndarray, tol: float, twice: bool) -> np.ndarray:
    n = A.shape[0]
    basis = np.zeros((n, 0))
    block = B
    for _ in range(n + 1):
        block = block - basis @ (basis.T @ block)
        if twice:  # Kahan–Parlett: "twice is enough"
            block = block - basis @ (basis.T @ block)
        u, s, _ = np.linalg.svd(block, full_matrices=False)
        new = u[:, s > tol]
        if new.shape[1] == 0:
            break
        basis = np.hstack([basis, new])
        if basis.shape[1] >= n:
            break
        block = A @ new
    return basis


def _complement(basis: np.ndarray) -> np.ndarray:
    n, k = basis.shape
    if k == 0:
        return np.eye(n)
    q, _ = np.linalg.qr(basis, mode="complete")
    return q[:, k:]


def movable_part(A, B, C) -> tuple[StateSpace, np.ndarray, np.ndarray]:
    """Split ``u -> y`` into its minimal part and the fixed modes.

    Returns
    -------
    minimal : StateSpace
        :math:`(A_m, B_m, C_m, 0)` in coordinates ``x_m = T.T @ x``.
    T : ndarray
        ``n x n_m`` with orthonormal columns: the minimal part's coordinates
        in the original state space.
    fixed : ndarray
        Eigenvalues shared by every :math:`A + BKC` (complex, sorted by real part).
    """
    A, B, C = (np.asarray(M, float) for M in (A, B, C))
    scale = max(1.0, float(np.linalg.norm(np.hstack([A, B]), 2)))
    tol = REACHABILITY_RTOL * scale
    V = _reachable_basis(A, B, tol)
    Vc = _complement(V)
    fixed = [np.linalg.eigvals(Vc.T @ A @ Vc)] if Vc.shape[1] else []
    Ac, Cc = V.T @ A @ V, C @ V
    W = _reachable_basis(Ac.T, Cc.T, tol)
    Wc = _complement(W)
    if Wc.shape[1]:
        fixed.append(np.linalg.eigvals(Wc.T @ Ac @ Wc))
    T = V @ W
    fixed = np.concatenate(fixed) if fixed else np.zeros(0, complex)
    if fixed.size and fixed.size != pbh_fixed_modes(A, B, C, tol).size:
        # The staircase cut weakly reached directions (a lightly damped chain driven at one
        # end: its Krylov vectors decay geometrically) that are no mode's: its projections
        # then have eigenvalues of no mode at all (+0.13 rad/s on a stable 20-state chain).
        # The modes' own test does not see them: every mode is movable.
        T, fixed = np.eye(A.shape[0]), np.zeros(0, complex)
    minimal = StateSpace(T.T @ A @ T, T.T @ B, C @ T, np.zeros((C.shape[0], B.shape[1])))
    return minimal, T, fixed[np.argsort(-fixed.real)]


def pbh_fixed_modes(A, B, C, tol: float) -> np.ndarray:
    """The eigenvalues λ of ``A`` with :math:`\\sigma_{\\min}([A - \\lambda I,\\ B]) \\le` ``tol``
    or :math:`\\sigma_{\\min}([A - \\lambda I;\\ C]) \\le` ``tol`` (Popov–Belevitch–Hautus):
    the uncontrollable or unobservable modes, one eigenvalue at a time."""
    A, B, C = (np.asarray(M, float) for M in (A, B, C))
    n = A.shape[0]
    found = []
    for lam in np.linalg.eigvals(A) if n else []:
        shifted = A - lam * np.eye(n)
        controllable = np.linalg.svd(np.hstack([shifted, B]), compute_uv=False)[-1]
        observable = np.linalg.svd(np.vstack([shifted, C]), compute_uv=False)[-1]
        if min(controllable, observable) <= tol:
            found.append(lam)
    return np.array(found, dtype=complex)

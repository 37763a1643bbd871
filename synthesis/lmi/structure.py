"""Structural pieces of the H∞ LMIs: symmetric parts, null-space bases, commuting scalings.

Shared by the projected LMIs (:mod:`hinfblocks.synthesis.standard_form`,
:mod:`hinfblocks.synthesis.hinf_lmi`) and the scaled bounded-real analysis
(:mod:`hinfblocks.synthesis.scaled_analysis`); how the LMIs are solved is
:mod:`hinfblocks.synthesis.sdp`.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
from scipy.linalg import null_space

__all__ = [
    "NULL_SPACE_RCOND", "sym", "null_basis", "commutant_mask", "commutant_variable",
    "spd_power", "max_eigenvalue",
]

#: A singular value below this fraction of the largest counts as zero when
#: forming a null-space basis of the plant's control/measurement matrices
#: (their entries are O(1) after balancing; rounding leaves ~1e-16 relative).
NULL_SPACE_RCOND = 1e-10


def sym(M):
    """The symmetric part :math:`(M + M^T)/2` of a cvxpy expression or an array."""
    return 0.5 * (M + M.T)


def null_basis(M: np.ndarray) -> np.ndarray:
    """An orthonormal basis (columns) of the right null space of ``M``."""
    M = np.atleast_2d(np.asarray(M, dtype=float))
    if M.shape[0] == 0:
        return np.eye(M.shape[1])
    return null_space(M, rcond=NULL_SPACE_RCOND)


def commutant_mask(groups) -> np.ndarray:
    """0/1 mask of the matrices that commute with :math:`\\operatorname{diag}(p_{g_j})`.

    ``groups[j]`` is the index of the parameter acting on channel ``j``; a
    matrix commutes with every such diagonal block exactly when its entry
    ``(i, j)`` vanishes whenever ``groups[i] != groups[j]``.
    """
    groups = np.asarray(groups, dtype=int).ravel()
    return (groups[:, None] == groups[None, :]).astype(float)


def commutant_variable(groups, name: str):
    """A symmetric cvxpy expression constrained to the commutant of :func:`commutant_mask`."""
    groups = np.asarray(groups, dtype=int).ravel()
    S = cp.Variable((groups.size, groups.size), symmetric=True, name=name)
    mask = commutant_mask(groups)
    if np.all(mask == 1.0):
        return S
    return cp.multiply(mask, S)


def spd_power(M: np.ndarray, exponent: float, what: str = "the matrix") -> np.ndarray:
    """:math:`M^{p}` of a symmetric positive-definite ``M`` by its eigendecomposition.

    Raises
    ------
    ValueError
        When ``M`` is not positive definite; the message names ``what`` and
        gives the smallest eigenvalue.
    """
    evals, evecs = np.linalg.eigh(sym(np.atleast_2d(np.asarray(M, dtype=float))))
    if evals.size and evals.min() <= 0:
        raise ValueError(f"{what} must be positive definite; smallest eigenvalue "
                         f"{evals.min():.3g}")
    return evecs @ np.diag(evals**exponent) @ evecs.T


def max_eigenvalue(M: np.ndarray) -> float:
    """Largest eigenvalue of the symmetric part of ``M`` (``-inf`` for an empty matrix)."""
    M = np.asarray(M, dtype=float)
    return float(np.linalg.eigvalsh(sym(M)).max()) if M.size else -np.inf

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

from ..systems.lti import StateSpace
from ..systems.norms import tracked_peak
from .structures import ControllerStructure, augment

__all__ = ["LoopGoal", "StructuredLoop"]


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
        self._frequencies = {}  # goal name -> last peak frequency (warm start of the level set)
        self._eigen_cache = (None, None)  # (θ bytes, eig of the closed loop)

    def closed(self, Omega: np.ndarray):
        """``(A_cl, B_cl, C_cl, D_cl)`` for the gain Ω."""
        BO = self.B2 @ Omega
        DO = self.D12 @ Omega
        return (self.A + BO @ self.C2, self.B1 + BO @ self.D21, self.C1 + DO @ self.C2,
                self.D11 + DO @ self.D21)

    def _eigen(self, theta):
        """Eigenvalues and left/right eigenvectors of the closed loop at θ (the last θ kept)."""
        key = np.asarray(theta, float).tobytes()
        if self._eigen_cache[0] != key:
            A_cl = self.closed(self.structure.omega(theta))[0]
            self._eigen_cache = (key, scipy.linalg.eig(A_cl, left=True, right=True))
        return self._eigen_cache[1]

    def _eigen_gradient(self, theta, k: int, weight: complex) -> np.ndarray:
        """:math:`\\partial\\,\\mathrm{Re}(\\bar c\\,\\lambda_k)/\\partial\\theta`, λ_k simple."""
        _, vl, vr = self._eigen(theta)
        x, y = vr[:, k], vl[:, k]
        d_lambda = np.outer(y.conj() @ self.B2, self.C2 @ x) / (y.conj() @ x)
        return self._theta_gradient(theta, np.real(np.conj(weight) * d_lambda))

    def spectral_radius(self, theta, gradient: bool = True):
        """``(ρ, ∂ρ/∂θ)``: the largest pole modulus of the closed loop (rad/s) and its gradient."""
        w = self._eigen(theta)[0]
        k = int(np.argmax(np.abs(w)))
        if not gradient:
            return float(abs(w[k])), None
        if w[k] == 0:
            return 0.0, np.zeros(self.structure.n_params)
        return float(abs(w[k])), self._eigen_gradient(theta, k, w[k] / abs(w[k]))

    def spectral_abscissa(self, theta, gradient: bool = True):
        """``(α, ∂α/∂θ)``: the closed loop's spectral abscissa, gradient at its eigenvalue."""
        w = self._eigen(theta)[0]
        k = int(np.argmax(w.real))
        if not gradient:
            return float(w[k].real), None
        return float(w[k].real), self._eigen_gradient(theta, k, 1.0)

    def _theta_gradient(self, theta, G: np.ndarray) -> np.ndarray:
        return np.tensordot(self.structure.omega_derivatives(theta), G, axes=([1, 2], [0, 1]))

    def goal_system(self, Omega: np.ndarray, goal: LoopGoal) -> StateSpace:
        A, B, C, D = self.closed(Omega)
        rows, cols = goal.outputs, goal.inputs
        return StateSpace(A, B[:, cols], C[rows], D[np.ix_(rows, cols)])

    def goal_value(self, theta, goal: LoopGoal, gradient: bool = True):
        """``(value, frequency, ∂value/∂θ)`` of one goal: its band peak over ``scale``.

        The value is the one attained at the peak frequency found by the level-set method
        (within :data:`~hinfblocks.synthesis.systems.norms.PEAK_RTOL` of the true peak), where
        the gradient is taken; the verification uses the sound upper end.
        """
        Omega = self.structure.omega(theta)
        system = self.goal_system(Omega, goal)
        try:
            peak = tracked_peak(system, goal.band, self._frequencies.get(goal.name, ()),
                                poles=self._eigen(theta)[0])
        except (RuntimeError, ValueError):  # no convergence at rounding level; an axis pole
            return np.inf, np.nan, None
        value = peak.value / goal.scale
        self._frequencies[goal.name] = (peak.frequency,)
        if not gradient:
            return value, peak.frequency, None
        G = self._peak_gradient(Omega, goal, peak.frequency)
        return value, peak.frequency, self._theta_gradient(theta, G) / goal.scale

    def _peak_gradient(self, Omega, goal: LoopGoal, omega: float) -> np.ndarray:
        A, B, C, D = self.closed(Omega)
        rows, cols = goal.outputs, goal.inputs
        B_w, C_z = B[:, cols], C[rows]
        D12, D21 = self.D12[rows], self.D21[:, cols]
        if np.isfinite(omega):
            resolvent = np.linalg.inv(1j * omega * np.eye(self.n) - A)
            L = D12 + C_z @ resolvent @ self.B2
            M = self.C2 @ resolvent @ B_w + D21
            T = C_z @ resolvent @ B_w + D[np.ix_(rows, cols)]
        else:
            L, M, T = D12.astype(complex), D21.astype(complex), D[np.ix_(rows, cols)] + 0j
        U, _, Vh = np.linalg.svd(T)
        u, v = U[:, 0], Vh[0].conj()
        return np.real(np.outer(L.T @ u.conj(), M @ v))

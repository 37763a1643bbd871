"""Constant-scaling analysis of a fixed closed loop: the smallest γ of the scaled bounded-real LMI.

For a stable closed loop :math:`G` from ``[w_d, w_p]`` to ``[z_d, z_p]`` whose
first ``k`` channels close through a parameter block :math:`w_d = \\Delta z_d`,
:math:`\\Delta = \\operatorname{diag}(p_i I_{k_i})`, :math:`|p_i| \\le 1`,

.. math::

    \\gamma_a = \\min \\gamma \\ \\text{s.t.}\\ \\exists P \\succ 0,\\ L \\succ 0,\\
    L \\Delta = \\Delta L:\\quad
    \\begin{bmatrix} A^T P + P A & P B_d & P B_p & C_d^T L & C_p^T \\\\
    B_d^T P & -L & 0 & D_{dd}^T L & D_{pd}^T \\\\
    B_p^T P & 0 & -\\gamma I & D_{dp}^T L & D_{pp}^T \\\\
    L C_d & L D_{dd} & L D_{dp} & -L & 0 \\\\
    C_p & D_{pd} & D_{pp} & 0 & -\\gamma I \\end{bmatrix} \\prec 0

(Packard 1994; Apkarian & Gahinet 1995, the scaled bounded-real lemma behind
Yu & Chen's Lemma 1 in the form with weight 1 on the parameter channel). It
bounds :math:`\\|F_u(G, \\Delta(t))\\|` for every parameter trajectory in the
range, so :math:`\\gamma_a` of the closed loop of the augmented plant with a
rebuilt LFT controller is a second, independent formulation of the optimal γ
(it cannot be below it).

The problem is compiled once per shape with the closed-loop matrices as cvxpy
Parameters (DPP), so re-solving it costs only the solver time.
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np
from scipy.linalg import block_diag

from ..lmi.sdp import SdpFailure, SolveRecord, negative_definite, positive_definite, solve_or_raise
from ..lmi.structure import commutant_variable, spd_power
from ..systems.lti import StateSpace, balanced_coordinates
from .standard_form import scaled_bounded_real_matrix

__all__ = [
    "ANALYSIS_NORM_CAPS",
    "ScaledAnalysis",
    "ScaledAnalysisResult",
    "scaled_analysis_gamma",
]

#: Caps on the norms of P and L, tried in turn (in balanced, preconditioned
#: coordinates both are of order γ). A loose cap lets the interior-point method
#: drift towards huge P and stall; the larger one is the fallback, and it also
#: keeps the SDP bounded near its infimum (see
#: :data:`hinfblocks.synthesis.hinf.projected.NORM_CAP`).
ANALYSIS_NORM_CAPS = (1e3, 1e6)


@dataclass(frozen=True)
class ScaledAnalysisResult:
    """Result of :meth:`ScaledAnalysis.solve`.

    Attributes
    ----------
    gamma : float
        Smallest γ of the scaled bounded-real LMI.
    P, L : ndarray
        The Lyapunov matrix (in the system's own coordinates) and the scaling.
    stats : SolveRecord
    """

    gamma: float
    P: np.ndarray
    L: np.ndarray
    stats: SolveRecord


class ScaledAnalysis:
    """The scaled bounded-real SDP for closed loops of one shape.

    Parameters
    ----------
    n_states : int
    groups : sequence of int
        Parameter index of each scaled channel (the first ``len(groups)``
        inputs and outputs); an empty sequence gives the plain bounded-real lemma.
    n_inputs, n_outputs : int
        Total numbers of closed-loop inputs and outputs.
    """

    def __init__(self, n_states: int, groups, n_inputs: int, n_outputs: int):
        groups = np.asarray(groups, dtype=int).ravel()
        kd = groups.size
        self.shape = (n_states, kd, n_inputs, n_outputs)
        self.A = cp.Parameter((n_states, n_states), name="A")
        self.B = cp.Parameter((n_states, n_inputs), name="B")
        self.C = cp.Parameter((n_outputs, n_states), name="C")
        self.D = cp.Parameter((n_outputs, n_inputs), name="D")
        self.P = cp.Variable((n_states, n_states), symmetric=True, name="P")
        self.L = commutant_variable(groups, "L") if kd else np.zeros((0, 0))
        self.gamma = cp.Variable(nonneg=True, name="gamma")
        self.cap = cp.Parameter(nonneg=True, name="cap", value=ANALYSIS_NORM_CAPS[0])
        M = scaled_bounded_real_matrix(self.A, self.B, self.C, self.D, self.P, self.L,
                                       self.gamma, kd)
        constraints = [negative_definite(M), positive_definite(self.P),
                       self.P << self.cap * np.eye(n_states)]
        if kd:
            constraints += [positive_definite(self.L), self.L << self.cap * np.eye(kd)]
        self.problem = cp.Problem(cp.Minimize(self.gamma), constraints)

    def solve(self, system: StateSpace, scaling_hint: np.ndarray | None = None,
              what: str = "scaled bounded-real analysis") -> ScaledAnalysisResult:
        """The smallest γ for ``system`` (shape as given at construction).

        ``scaling_hint`` (a positive-definite matrix in the commutant, e.g. the
        scaling a design used) preconditions the problem: the scaled channels
        are transformed by :math:`H^{1/2}` so that the scaling sought is near
        :math:`I`. The optimum does not depend on it; without it an
        ill-conditioned optimal scaling (condition ~1e5 on the arm) can stall
        the interior-point method.
        """
        n, kd, m, p = self.shape
        if (system.n_states, system.n_inputs, system.n_outputs) != (n, m, p):
            raise ValueError(
                f"ScaledAnalysis was compiled for {n} states, {m} inputs, {p} outputs; "
                f"got {system.n_states}, {system.n_inputs}, {system.n_outputs}"
            )
        if not system.is_stable():
            raise ValueError(
                f"{what}: the closed loop is unstable (spectral abscissa "
                f"{system.spectral_abscissa():.3g}); no scaled bound exists"
            )
        half = np.eye(kd)
        if scaling_hint is not None and kd:
            half = spd_power(scaling_hint, 0.5, "scaling_hint")
        left = block_diag(half, np.eye(p - kd))
        right = block_diag(np.linalg.inv(half), np.eye(m - kd))
        conditioned = StateSpace(system.A, system.B @ right, left @ system.C,
                                 left @ system.D @ right)
        # Balanced state coordinates keep P well scaled (γ and L do not depend on them).
        T = balanced_coordinates(conditioned)
        balanced = conditioned.similarity(T)
        self.A.value, self.B.value = balanced.A, balanced.B
        self.C.value, self.D.value = balanced.C, balanced.D
        failure = None
        for cap in ANALYSIS_NORM_CAPS:
            self.cap.value = cap
            try:
                stats = solve_or_raise(self.problem, f"{what} (norms ≤ {cap:g})")
                break
            except SdpFailure as error:
                failure = error
        else:
            raise failure
        L = half @ np.asarray(self.L.value) @ half if kd else np.zeros((0, 0))
        T_inv = np.linalg.inv(T)
        P = T_inv.T @ np.asarray(self.P.value) @ T_inv
        return ScaledAnalysisResult(float(self.gamma.value), P, L, stats)


def scaled_analysis_gamma(system: StateSpace, groups, scaling_hint: np.ndarray | None = None
                          ) -> ScaledAnalysisResult:
    """One-off :class:`ScaledAnalysis` of ``system`` (first ``len(groups)`` channels scaled)."""
    analysis = ScaledAnalysis(system.n_states, groups, system.n_inputs, system.n_outputs)
    return analysis.solve(system, scaling_hint)

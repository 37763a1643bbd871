"""How far a static-gain loop is from instability under relative perturbations of K and A.

For the loop the gain moves, :math:`\\dot x = A_s x + B_s u`, :math:`y = C_s x`,
:math:`u = K y` (the decay loop of
:meth:`~hinfblocks.synthesis.sof.problem.SofProblem.decay_loop`; when the
synthesis plant's ``u -> y`` is minimal this is all of its :math:`A`, in an
orthonormal basis), perturb the gain and the state matrix,

.. math::

    A_{cl}(\\Delta) = A_s + \\Delta_A + B_s (K + \\Delta_K) C_s
    = A_{cl} + [\\,I\\ \\ B_s\\,]
      \\begin{bmatrix} \\Delta_A & 0 \\\\ 0 & \\Delta_K \\end{bmatrix}
      \\begin{bmatrix} I \\\\ C_s \\end{bmatrix}.

By the small-gain theorem the loop stays stable for every (complex, hence
every real) perturbation with
:math:`\\|\\Delta_A\\|_2 \\le \\delta\\|A_s\\|_2` and
:math:`\\|\\Delta_K\\|_2 \\le \\delta\\|K\\|_2` whenever

.. math::

    \\delta < \\delta_{\\mathrm{joint}} = 1 \\Big/ \\sup_\\lambda \\sigma_{\\max}\\Big(
    \\begin{bmatrix} I \\\\ C_s \\end{bmatrix} (\\lambda I - A_{cl})^{-1}
    [\\,\\|A_s\\|_2 I\\ \\ \\|K\\|_2 B_s\\,]\\Big),

the supremum over the stability boundary (:math:`\\lambda = j\\omega`, or
:math:`e^{j\\theta}` for a sampled loop). Alone, :math:`\\delta_K` and
:math:`\\delta_A` are the same with only the :math:`\\Delta_K` or :math:`\\Delta_A`
channel (complex stability radii, relative). The suprema are H∞ norms computed by
the level-set method; their *upper* ends are used, so each margin is a certified
lower bound on the smallest relative perturbation that can destabilize the loop
(a real perturbation may need more: the bound is conservative, never optimistic).
Three small H∞ norms per design: milliseconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..lmi.gkyp import FrequencyRange, range_peak
from ..systems.lti import StateSpace

__all__ = ["PerturbationMargin", "perturbation_margin"]


@dataclass(frozen=True)
class PerturbationMargin:
    """Certified relative stability margins of a static-gain loop (see the module docstring).

    Each is a lower bound on the smallest relative size (spectral norm,
    relative to :math:`\\|K\\|_2` or :math:`\\|A_s\\|_2`) of a perturbation
    that can destabilize the loop: any smaller one keeps it stable.
    ``inf`` when no perturbation of that kind can (e.g. :math:`K = 0` for
    ``gain``); ``0`` for a loop that is not stable.

    Attributes
    ----------
    gain : float
        :math:`\\delta_K`: perturbations :math:`K + \\Delta_K` alone.
    plant : float
        :math:`\\delta_A`: perturbations of the loop's state matrix alone.
    joint : float
        :math:`\\delta_{\\mathrm{joint}}`: both at once, each up to that
        fraction of its norm (at most the smaller of the other two).
    """

    gain: float
    plant: float
    joint: float

    def summary(self) -> dict:
        """The three margins by name."""
        return {"gain": self.gain, "plant": self.plant, "joint": self.joint}

    def __str__(self) -> str:
        return f"K {self.gain:.3g}, A {self.plant:.3g}, both {self.joint:.3g} (relative)"


def _inverse_margin(A_cl, B, C, sample_time) -> float:
    """``1 / ||C (λI - A_cl)^-1 B||_∞`` on the stability boundary (upper end of the peak)."""
    system = StateSpace(A_cl, B, C, np.zeros((C.shape[0], B.shape[1])))
    peak = range_peak(system, FrequencyRange("full", sample_time=sample_time)).upper
    return float(1.0 / peak) if peak > 0 else float("inf")


def perturbation_margin(loop: StateSpace, K, sample_time: float | None = None,
                        stable: bool = True) -> PerturbationMargin:
    """The margins of ``u = K y`` on ``loop`` (``u -> y``, no feedthrough).

    ``stable=False`` (the caller found the loop unstable) gives zero margins
    without computing norms of an unstable system.

    Examples
    --------
    :math:`\\dot x = x + u`, :math:`y = x`, :math:`u = -3y`: the pole is at -2, and the
    gain may shrink by 2/3 of itself before it reaches 0:

    >>> loop = StateSpace([[1.0]], [[1.0]], [[1.0]], [[0.0]])
    >>> margins = perturbation_margin(loop, [[-3.0]])
    >>> round(margins.gain, 6), round(margins.plant, 6)
    (0.666667, 2.0)
    """
    K = np.atleast_2d(np.asarray(K, float))
    if not stable:
        return PerturbationMargin(0.0, 0.0, 0.0)
    n = loop.n_states
    if n == 0:
        return PerturbationMargin(float("inf"), float("inf"), float("inf"))
    A_cl = loop.A + loop.B @ K @ loop.C
    norm_A = float(np.linalg.norm(loop.A, 2))
    norm_K = float(np.linalg.norm(K, 2))
    eye = np.eye(n)
    plant = _inverse_margin(A_cl, eye, eye, sample_time) / norm_A if norm_A else float("inf")
    if norm_K == 0:
        return PerturbationMargin(float("inf"), plant, plant)
    gain = _inverse_margin(A_cl, loop.B, loop.C, sample_time) / norm_K
    joint = _inverse_margin(A_cl, np.hstack([norm_A * eye, norm_K * loop.B]),
                            np.vstack([eye, loop.C]), sample_time)
    return PerturbationMargin(gain, plant, joint)

"""The robust LTI H∞ baseline: r not measured, the parameter block treated as uncertainty.

One LTI controller :math:`u = K y` for every frozen or time-varying
:math:`\\Delta(p) = \\operatorname{diag}(p_i I_{k_i})`, :math:`|p_i| \\le 1`, certified by a
constant scaling :math:`L` in the commutant of Δ:

.. math::

    \\min_{K, L} \\gamma \\ \\text{s.t.}\\
    \\left\\| \\begin{bmatrix} L^{1/2} & 0 \\\\ 0 & \\gamma^{-1/2} I \\end{bmatrix} F_l(P, K)
    \\begin{bmatrix} L^{-1/2} & 0 \\\\ 0 & \\gamma^{-1/2} I \\end{bmatrix} \\right\\|_\\infty < 1 .

Jointly in :math:`(K, L)` this is not convex (in the projected LMIs both
:math:`L` and :math:`L^{-1}` appear), so it is solved by D-K iteration through
the same LMI machinery as the scheduled design: the K-step is the projected-LMI
synthesis at a fixed :math:`L` (:func:`hinfblocks.synthesis.hinf_lmi.hinf_lmi_synthesis`
with the scaling as a DPP parameter), the D-step the scaled bounded-real
analysis of the closed loop (:class:`hinfblocks.synthesis.scaled_analysis.ScaledAnalysis`).
γ never increases from one step to the next; the result is a local optimum,
an upper bound on the best constant-scaled robust LTI γ. The scheduled
design's optimum can never exceed the global one (an LTI controller is a
scheduled controller that ignores p).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .errors import SynthesisError, VerificationError
from .hinf_lmi import DEFAULT_BACKOFF, HinfDesign, ProjectedLmis, finish_lti_design
from .lft_synthesis import check_parameter_blocks
from .lft_verify import DEFAULT_POINTS, FrozenGridCheck, frozen_grid_check
from .plant import GeneralizedPlant
from .scaled_analysis import ScaledAnalysis
from .scheduled import ParameterBlocks
from .standard_form import StandardForm

#: D-K stops when γ decreases by less than this fraction in one sweep.
DK_RTOL = 1e-3

#: Back-off of the intermediate controllers built for the D-steps: enough for
#: a well-conditioned reconstruction, small enough not to slow convergence.
DK_INNER_BACKOFF = 1.01

#: Upper limit on D-K sweeps.
DK_MAX_ITERATIONS = 40


@dataclass(frozen=True)
class RobustLtiDesign:
    """A verified robust LTI H∞ design.

    Attributes
    ----------
    design : HinfDesign
        The final constant-scaled design (controller, γ, scaled-norm check).
    gamma_optimal : float
        The K-step optimum at the final scaling (the robust LTI γ).
    gamma_design : float
    scaling : ndarray
        The final :math:`L` on the parameter channel.
    history : tuple of float
        γ after each K-step.
    frozen : FrozenGridCheck
        Frozen-parameter check of the LTI controller over the range.
    blocks : ParameterBlocks
    design_time_s : float
    """

    design: HinfDesign
    gamma_optimal: float
    gamma_design: float
    scaling: np.ndarray
    history: tuple[float, ...]
    frozen: FrozenGridCheck
    blocks: ParameterBlocks
    design_time_s: float

    @property
    def controller(self):
        return self.design.controller


def robust_lti_synthesis(plant: GeneralizedPlant, blocks,
                         parameter: tuple[str, str] = ("z_r", "w_r"),
                         performance: tuple[str, str] = ("z", "w"), measurement: str = "y",
                         control: str = "u", backoff: float = DEFAULT_BACKOFF,
                         initial_scaling=None, max_iterations: int = DK_MAX_ITERATIONS,
                         rtol: float = DK_RTOL, points: int | None = None) -> RobustLtiDesign:
    """Robust LTI H∞ controller by D-K iteration over constant scalings.

    Parameters
    ----------
    plant, blocks, parameter, performance, measurement, control
        As for :func:`hinfblocks.synthesis.lft_synthesis.lft_synthesis`.
    backoff : float
        Final design γ over the converged optimum.
    initial_scaling : array, optional
        Starting :math:`L` (default :math:`I`).
    max_iterations : int
    rtol : float
        Stop when a sweep lowers γ by less than this fraction.

    Raises
    ------
    SynthesisError
        When the K-step is infeasible for the starting scaling or a solve fails.
    VerificationError
        When the final controller fails the frozen-parameter check.
    """
    start = time.perf_counter()
    blocks = check_parameter_blocks(plant, blocks, parameter)
    form = StandardForm.from_plant(plant, parameter, performance, measurement, control)
    k = blocks.size
    L = np.eye(k) if initial_scaling is None else np.atleast_2d(np.asarray(initial_scaling, float))
    if L.shape != (k, k) or np.linalg.eigvalsh(0.5 * (L + L.T)).min() <= 0:
        raise ValueError(f"initial_scaling must be a {k} x {k} positive-definite matrix; "
                         f"got shape {L.shape}")
    lmis = ProjectedLmis(form, fixed_scaling=True)
    analysis = ScaledAnalysis(2 * form.n, blocks.groups, form.kd + form.mp, form.kd + form.pp)
    history = []
    best_gamma, best_L = np.inf, L
    for _ in range(max_iterations):
        lmis.set_scaling(L)
        optimum = lmis.minimize_gamma("robust LTI K-step: minimizing γ at fixed scaling")
        history.append(optimum.gamma)
        if optimum.gamma < best_gamma:
            best_gamma, best_L = optimum.gamma, L
        if len(history) > 1 and history[-2] - history[-1] < rtol * history[-2]:
            break
        inner = finish_lti_design(lmis, form, L, optimum, DK_INNER_BACKOFF, None, start)
        d_step = analysis.solve(inner.closed_loop, L, "robust LTI D-step: scaled analysis")
        L = 0.5 * (d_step.L + d_step.L.T)
    if not np.isfinite(best_gamma):
        raise SynthesisError("robust LTI: no K-step succeeded")
    lmis.set_scaling(best_L)
    optimum = lmis.minimize_gamma("robust LTI: final K-step")
    design = finish_lti_design(lmis, form, best_L, optimum, backoff, None, start)
    design_time = time.perf_counter() - start
    points = points if points is not None else (DEFAULT_POINTS if blocks.n_parameters == 1 else 9)
    frozen = frozen_grid_check(plant, design.controller, design.gamma_design, blocks, points, 1.0,
                               parameter, performance, measurement, control)
    if not frozen.passed:
        raise VerificationError(
            f"the robust LTI controller fails the frozen-parameter check: {frozen.describe()}"
        )
    return RobustLtiDesign(design, optimum.gamma, design.gamma_design, best_L, tuple(history),
                           frozen, blocks, design_time)

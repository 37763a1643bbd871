"""Full-order H∞ synthesis by projected LMIs: the standard form, the LMIs, the controller
reconstruction and constant-scaling analysis.

:func:`hinf_lmi_synthesis` returns a verified :class:`HinfDesign`; the LFT gain-scheduled and
robust LTI designs of :mod:`hinfblocks.synthesis.lpv` reuse its pieces.
"""

from .projected import (
    HinfDesign,
    ProjectedLmis,
    hinf_lmi_synthesis,
    reconstruct_lyapunov,
    scaled_closed_loop_norm,
    solve_controller_lmi,
)
from .scaled_analysis import ScaledAnalysis, ScaledAnalysisResult, scaled_analysis_gamma
from .standard_form import StandardForm

__all__ = [
    "HinfDesign",
    "ProjectedLmis",
    "ScaledAnalysis",
    "ScaledAnalysisResult",
    "StandardForm",
    "hinf_lmi_synthesis",
    "reconstruct_lyapunov",
    "scaled_analysis_gamma",
    "scaled_closed_loop_norm",
    "solve_controller_lmi",
]

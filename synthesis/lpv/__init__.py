"""Linear parameter-varying models and LFT gain scheduling: linearization along an equilibrium
family, LFTs in the parameters, scheduled controllers, their synthesis and verification.

:func:`lft_synthesis` returns a verified :class:`LftDesign`, :func:`robust_lti_synthesis` the
LTI baseline (parameters unmeasured) as a :class:`RobustLtiDesign`.
"""

from .._lazy import lazy_exports

_SOURCES = {
    ".lft": ("ParameterLFT", "check_lft", "descriptor_lft", "lpv_to_lft"),
    ".linearize": ("LPVModel", "SchedulingParameter", "SymbolicModel", "linearize_family"),
    ".robust_lti": ("RobustLtiDesign", "ScalingSearch", "robust_lti_synthesis"),
    ".scheduled": ("ParameterBlocks", "ScheduledController", "WellPosedness", "well_posedness"),
    ".synthesis": ("LftDesign", "augmented_plant", "lft_synthesis", "scheduled_closed_loop"),
    ".verify": ("FrozenGridCheck", "frozen_closed_loop", "frozen_grid_check"),
}

__all__ = [
    "FrozenGridCheck",
    "LPVModel",
    "LftDesign",
    "ParameterBlocks",
    "ParameterLFT",
    "RobustLtiDesign",
    "ScalingSearch",
    "ScheduledController",
    "SchedulingParameter",
    "SymbolicModel",
    "WellPosedness",
    "augmented_plant",
    "check_lft",
    "descriptor_lft",
    "frozen_closed_loop",
    "frozen_grid_check",
    "lft_synthesis",
    "linearize_family",
    "lpv_to_lft",
    "robust_lti_synthesis",
    "scheduled_closed_loop",
    "well_posedness",
]

__getattr__, __dir__ = lazy_exports(__name__, _SOURCES)

"""Linear parameter-varying models and LFT gain scheduling: linearization along an equilibrium
family, LFTs in the parameters, scheduled controllers, their synthesis and verification.

:func:`lft_synthesis` returns a verified :class:`LftDesign`, :func:`robust_lti_synthesis` the
LTI baseline (parameters unmeasured) as a :class:`RobustLtiDesign`. Scheduling parameters keep
their declared ranges throughout (:class:`ParameterChannel`, from
:mod:`hinfblocks.synthesis.systems.scheduling`): the library normalizes them itself.
"""

from .._lazy import lazy_exports

_SOURCES = {
    "..systems.scheduling": ("ParameterChannel", "SchedulingParameter"),
    ".lft": ("ParameterLFT", "affine_lft", "check_lft", "descriptor_lft", "lpv_to_lft",
             "normalize_channel"),
    ".linearize": ("LPVModel", "SymbolicModel", "linearize_family"),
    ".quasi_lpv": ("ApproximationError", "OperatingBox", "QuasiLPVFactorization",
                   "QuasiLPVModel", "SchedulingVariable", "jacobian_lpv_error",
                   "quasi_lpv_factorization"),
    ".robust_lti": ("RobustLtiDesign", "ScalingSearch", "robust_lti_synthesis"),
    ".scheduled": ("ScheduledController", "WellPosedness", "well_posedness"),
    ".tracking": ("TrackingWeights", "tracking_plant", "with_integral_action"),
    ".synthesis": ("LftDesign", "augmented_plant", "lft_synthesis", "scheduled_closed_loop"),
    ".verify": ("FrozenGridCheck", "frozen_closed_loop", "frozen_grid_check",
                "plant_scheduling"),
}

#: Every name of ``_SOURCES`` (a submodule listed with ``""`` exports itself).
__all__ = [name or module.lstrip(".") for module, names in _SOURCES.items() for name in names]

__getattr__, __dir__ = lazy_exports(__name__, _SOURCES)

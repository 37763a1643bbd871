"""Linear parameter-varying models and LFT gain scheduling: linearization along an equilibrium
family, LFTs in the parameters, scheduled controllers, their synthesis and verification.

:func:`lft_synthesis` returns a verified :class:`LftDesign`, :func:`robust_lti_synthesis` the
LTI baseline (parameters unmeasured) as a :class:`RobustLtiDesign`.
"""

from .lft import ParameterLFT, check_lft, descriptor_lft, lpv_to_lft
from .linearize import LPVModel, SchedulingParameter, SymbolicModel, linearize_family
from .robust_lti import RobustLtiDesign, ScalingSearch, robust_lti_synthesis
from .scheduled import ParameterBlocks, ScheduledController, WellPosedness, well_posedness
from .synthesis import LftDesign, augmented_plant, lft_synthesis, scheduled_closed_loop
from .verify import FrozenGridCheck, frozen_closed_loop, frozen_grid_check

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

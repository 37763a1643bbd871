"""The two-link direct-drive arm of Yu & Chen (2002): its equations (the one source), LPV model
and generalized plant, the published data, the designs, and the studies of the reproduction."""

from ..._lazy import lazy_exports

_SOURCES = {
    ".analysis": ("reference_r_range", "torque_sensitivity", "velocity_term_study"),
    ".bounds": ("dc_lower_bound", "dc_lower_bound_over_range"),
    ".design": ("DEFAULT_ARM_BACKOFF", "PAPER_GAMMA", "ArmDesigns", "design_arm", "rejects_gamma"),
    ".model": ("PAPER_A", "PAPER_B", "PAPER_C", "ArmParameters", "arm_dynamics", "bias_terms"),
    ".plant": ("PAPER_Q", "PAPER_RHO", "arm_generalized_plant", "arm_lft", "arm_lpv"),
    ".simulation": ("LoopTrajectory", "simulate_loop"),
}

__all__ = [
    "DEFAULT_ARM_BACKOFF",
    "PAPER_A",
    "PAPER_B",
    "PAPER_C",
    "PAPER_GAMMA",
    "PAPER_Q",
    "PAPER_RHO",
    "ArmDesigns",
    "ArmParameters",
    "LoopTrajectory",
    "arm_dynamics",
    "arm_generalized_plant",
    "arm_lft",
    "arm_lpv",
    "bias_terms",
    "dc_lower_bound",
    "dc_lower_bound_over_range",
    "design_arm",
    "reference_r_range",
    "rejects_gamma",
    "simulate_loop",
    "torque_sensitivity",
    "velocity_term_study",
]

__getattr__, __dir__ = lazy_exports(__name__, _SOURCES)

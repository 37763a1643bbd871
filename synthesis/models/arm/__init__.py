"""The two-link direct-drive arm of Yu & Chen (2002): its equations (the one source), LPV model
and generalized plant, the published data, the designs, and the studies of the reproduction."""

from ..._lazy import lazy_exports

_SOURCES = {
    ".analysis": ("gravity_through_scheduling", "reference_r_range", "scheduling_choice_errors",
                  "torque_sensitivity", "velocity_term_study"),
    ".bounds": ("dc_lower_bound", "dc_lower_bound_over_range", "minimum_move_time"),
    ".design": ("DEFAULT_ARM_BACKOFF", "PAPER_GAMMA", "ArmDesigns", "design_arm", "rejects_gamma"),
    ".model": ("PAPER_A", "PAPER_B", "PAPER_C", "ArmParameters", "arm_dynamics", "bias_terms"),
    ".plant": ("PAPER_Q", "PAPER_RHO", "ArmEquations", "arm_equations", "arm_generalized_plant",
               "arm_lft", "arm_lpv"),
    ".simulation": ("LoopTrajectory", "simulate_loop"),
    ".tracking": ("ARM_TRACKING_WEIGHTS", "VERTICAL_ARM_TRACKING_WEIGHTS", "ArmTrackingDesigns",
                  "arm_tracking_plant", "design_arm_tracking"),
}

#: Every name of ``_SOURCES`` (a submodule listed with ``""`` exports itself).
__all__ = [name or module.lstrip(".") for module, names in _SOURCES.items() for name in names]

__getattr__, __dir__ = lazy_exports(__name__, _SOURCES)

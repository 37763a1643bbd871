"""Static output feedback ``u = K y``: problems, the two-step heuristic, refinement, verification.

==============================  ================================================
module                          holds
==============================  ================================================
:mod:`.problem`                 :class:`SofProblem` and its goals (gain bounds,
                                decay margin, passivity, margin and gain limits)
:mod:`.lmis`                    the heuristic's LMIs, compiled once per structure
:mod:`.two_step`                the two-step heuristic with γ relaxation
:mod:`.refine`                  local refinement of a gain (:class:`GainRefinement`)
:mod:`.verify`                  NumPy verification and :class:`SofResult`
:mod:`.margins`                 relative stability margins against K and A
:mod:`.lab`                     lab checks: damping, decay, out-of-band peak,
                                the zero-order-hold loop at a controller rate
:mod:`.robust`                  one gain for a set of plants
:mod:`.sampled`                 sampled-data (zero-order-hold) problems
:mod:`.methods`                 :func:`sof_design`: a method chosen by name;
                                the generic front :func:`sof_synthesis` (any
                                plant, goals by signal names, D22 loop shifting)
==============================  ================================================

A new SOF method goes in a module of its own here, returns a :class:`SofResult` built
by :func:`sof_result` (which verifies the gain), and gets a name in :data:`METHODS`.
"""

from .lab import LOW_DAMPING_RATIO, LabChecks, lab_checks
from .margins import PerturbationMargin, perturbation_margin
from .methods import METHODS, SHIFT_RTOL, sof_design, sof_problem, sof_synthesis
from .problem import (
    DEFAULT_DECAY_RTOL,
    DEFAULT_MIN_MARGIN,
    DecayMargin,
    GainBound,
    PassivityBound,
    SofProblem,
)
from .refine import GainRefinement, RefinedGain, refine_gain, refined_synthesis
from .robust import RobustSofResult, SampleCheck, check_sample, robust_synthesis
from .sampled import sampled_peak, sampled_problem, zoh_plant
from .two_step import (
    check_plant_set,
    closed_loop_peak,
    feasible_peak,
    full_frequency_problem,
    full_frequency_synthesis,
    full_information_level,
    two_step_synthesis,
)
from .verify import BoundCheck, GainVerification, SofResult, sof_result, verify_gain

__all__ = [
    "SofProblem", "GainBound", "DecayMargin", "PassivityBound", "DEFAULT_DECAY_RTOL",
    "DEFAULT_MIN_MARGIN",
    "two_step_synthesis", "full_frequency_synthesis", "full_frequency_problem",
    "full_information_level", "check_plant_set", "closed_loop_peak", "feasible_peak",
    "refined_synthesis", "refine_gain", "GainRefinement", "RefinedGain",
    "SofResult", "BoundCheck", "GainVerification", "verify_gain", "sof_result",
    "PerturbationMargin", "perturbation_margin",
    "RobustSofResult", "SampleCheck", "robust_synthesis", "check_sample",
    "sampled_problem", "sampled_peak", "zoh_plant",
    "METHODS", "sof_design", "sof_problem", "sof_synthesis", "SHIFT_RTOL",
    "LabChecks", "lab_checks", "LOW_DAMPING_RATIO",
]

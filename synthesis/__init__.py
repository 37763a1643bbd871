"""The numerical core of hinfblocks: plants, LMI synthesis and solver-independent verification.

Nothing here imports Drake or the simulation side; :mod:`hinfblocks.blocks` and
:mod:`hinfblocks.diagrams` build on it. This package is the front door: the names below
are the public API, one import away::

    import hinfblocks.synthesis as hs

==============  ==================================================================
subpackage      holds
==============  ==================================================================
``systems``     LTI systems (continuous or discrete), generalized plants with named
                signals, LFT interconnections, peak gains, frequency ranges
``lmi``         the solver policy, shared cvxpy pieces, GKYP and passivity certificates
``sof``         static output feedback: problems, goals, synthesis, verification
``hinf``        full-order H∞ by projected LMIs
``lpv``         LPV/LFT models, scheduled controllers, LFT gain-scheduled synthesis
``structured``  structured H∞: controller structures, a multi-start nonsmooth engine
``models``      the applications (the SEA, the two-link arm, COMPleib)
==============  ==================================================================

Every design returns a :class:`Design` (controller, design level, verified value,
``certified``, ``stable``, poles, solver statistics, time, closed loop, notes).

Examples
--------
A static output-feedback H∞ design on a plant given by named blocks:

>>> import hinfblocks.synthesis as hs
>>> plant = hs.GeneralizedPlant.from_blocks(
...     [[0.0, 1.0], [-2.0, -0.5]], B={"w": [[0.0], [1.0]], "u": [[0.0], [1.0]]},
...     C={"z": [[1.0, 0.0], [0.0, 0.0]], "y": [[1.0, 0.0]]}, D={("z", "u"): [[0.0], [0.1]]},
...     inputs=[("w", 1), ("u", 1)], outputs=[("z", 2), ("y", 1)])
>>> problem = hs.SofProblem(plant, hs.GainBound("z", "w", hs.FrequencyRange.full()))
>>> design = hs.refined_synthesis(problem)
>>> design.certified, design.stable, design.verified_value <= design.design_level
(True, True, True)
"""

from importlib.metadata import PackageNotFoundError, version

from ._lazy import lazy_exports

try:
    __version__ = version("hinfblocks")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"

_SOURCES = {
    ".hinf": ("", "HinfDesign", "StandardForm", "hinf_lmi_synthesis"),
    ".lmi": (
        "",
        "GkypAnalysis",
        "GkypCertificate",
        "InequalityCertificate",
        "PassivityAnalysis",
        "SdpFailure",
        "SmallestBound",
        "SolverFault",
        "SolverStats",
        "certify",
        "certify_inequality",
        "certify_passivity",
        "positive_real_supply",
        "smallest_bound",
    ),
    ".lpv": (
        "",
        "FrozenGridCheck",
        "normalize_channel",
        "LftDesign",
        "LPVModel",
        "ParameterLFT",
        "RobustLtiDesign",
        "ScheduledController",
        "SchedulingParameter",
        "SymbolicModel",
        "frozen_grid_check",
        "lft_synthesis",
        "linearize_family",
        "lpv_to_lft",
        "robust_lti_synthesis",
    ),
    ".models": ("",),
    ".sof": (
        "",
        "DecayMargin",
        "GainBound",
        "PassivityBound",
        "PerturbationMargin",
        "RobustSofResult",
        "SofProblem",
        "SofResult",
        "LabChecks",
        "full_frequency_synthesis",
        "lab_checks",
        "perturbation_margin",
        "refined_synthesis",
        "robust_synthesis",
        "sampled_problem",
        "sof_design",
        "sof_problem",
        "sof_synthesis",
        "two_step_synthesis",
        "verify_gain",
    ),
    ".structured": ("", "Pid", "StructuredDesign", "fixed_order", "static_gain",
                    "structured_synthesis"),
    ".systems": (
        "",
        "FrequencyRange",
        "GeneralizedPlant",
        "ParameterChannel",
        "PeakGain",
        "StateSpace",
        "frequency_grid",
        "hinf_norm",
        "is_stable",
        "lft_lower",
        "lft_upper",
        "peak_gain",
        "transfer_function_to_state_space",
        "zoh_discretization",
    ),
    ".errors": ("SynthesisError", "VerificationError"),
    ".results": ("Design", "jsonable"),
}

#: Every name of ``_SOURCES`` (a submodule listed with ``""`` exports itself).
__all__ = [name or module.lstrip(".") for module, names in _SOURCES.items() for name in names]

__getattr__, __dir__ = lazy_exports(__name__, _SOURCES)

"""Structured H∞ synthesis: controller structures θ ↦ K(θ), a nonsmooth multi-start engine.

:func:`structured_synthesis` tunes a static gain with fixed zeros or tied entries, a
fixed-order controller or a decentralized PID on one or several SOF problems, from several
starts on any :class:`concurrent.futures.Executor`, and verifies the best one like every design
of the package (a :class:`StructuredDesign`).
"""

from .._lazy import lazy_exports

_SOURCES = {
    ".bfgs": ("minimize_nonsmooth",),
    ".design": ("StructuredDesign", "augmented_problem", "structured_synthesis"),
    ".engine": ("StructuredProblem", "local_search"),
    ".objective": ("LoopGoal", "StructuredLoop"),
    ".sampled": ("AlgebraicFeedthrough", "BilinearController", "FlooredPid", "Repeated",
                 "sampled_pid"),
    ".structures": ("AffineGain", "BlockDiagonal", "ControllerStructure", "LoopFeedthrough",
                    "Pid", "fixed_order", "per_channel", "proportional_integral",
                    "static_gain"),
}

#: Every name of ``_SOURCES`` (a submodule listed with ``""`` exports itself).
__all__ = [name or module.lstrip(".") for module, names in _SOURCES.items() for name in names]

__getattr__, __dir__ = lazy_exports(__name__, _SOURCES)

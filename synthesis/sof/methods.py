"""One entry point for the static output-feedback methods, chosen by name.

:func:`sof_design` runs one of :data:`METHODS` on a
:class:`~hinfblocks.synthesis.sof.problem.SofProblem`; the names are those the
command line accepts (``hinfblocks sea design --method``).
"""

from __future__ import annotations

from .problem import SofProblem
from .refine import refined_synthesis
from .two_step import full_frequency_synthesis, two_step_synthesis
from .verify import SofResult

__all__ = ["METHODS", "sof_design"]

#: The method names: the two-step heuristic, the heuristic then local refinement,
#: and the full-frequency H∞ baseline (the heuristic with the objective on every frequency).
METHODS = ("paper", "refined", "full-frequency")


def sof_design(problem: SofProblem, method: str = "refined",
               gamma: float | None = None) -> SofResult:
    """Run the method ``method`` of :data:`METHODS` on ``problem``.

    Parameters
    ----------
    problem : SofProblem
    method : {"paper", "refined", "full-frequency"}
        ``"paper"``: :func:`~hinfblocks.synthesis.sof.two_step.two_step_synthesis`;
        ``"refined"``: :func:`~hinfblocks.synthesis.sof.refine.refined_synthesis`;
        ``"full-frequency"``: :func:`~hinfblocks.synthesis.sof.two_step.full_frequency_synthesis`.
    gamma : float, optional
        Starting level of the heuristic.

    Examples
    --------
    >>> from hinfblocks.synthesis.lmi.gkyp import FrequencyRange
    >>> from hinfblocks.synthesis.sof.problem import GainBound
    >>> from hinfblocks.synthesis.systems.plant import GeneralizedPlant
    >>> plant = GeneralizedPlant.from_blocks(
    ...     [[-1.0]], B={"w": [[1.0]], "u": [[1.0]]}, C={"z": [[1.0]], "y": [[1.0]]},
    ...     D={("z", "u"): [[0.1]]}, inputs=[("w", 1), ("u", 1)], outputs=[("z", 1), ("y", 1)])
    >>> result = sof_design(SofProblem(plant, GainBound("z", "w", FrequencyRange.full())))
    >>> result.certified and result.verified_value <= result.design_level
    True
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}; got {method!r}")
    if method == "paper":
        return two_step_synthesis(problem, gamma)
    if method == "full-frequency":
        return full_frequency_synthesis(problem, gamma)
    return refined_synthesis(problem, gamma=gamma)

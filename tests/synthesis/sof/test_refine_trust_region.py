"""A descent round whose free SLSQP step fails is retried in a trust region, not abandoned.

On COMPleib TF1 the first round's free step (SLSQP at its iteration limit) lands
far away on a worse peak, and which far point it reaches changes with a 1e-7
relative change of the start peak; the descent used to stop there and return its
start. Here a small plant's free step is made to fail on purpose.
"""

import numpy as np

from hinfblocks.synthesis.lmi.gkyp import FrequencyRange
from hinfblocks.synthesis.sof import refine
from hinfblocks.synthesis.sof.problem import GainBound, SofProblem
from hinfblocks.synthesis.sof.refine import refined_synthesis
from hinfblocks.synthesis.systems.plant import GeneralizedPlant

#: The failed free step: u = K x with K > 2 destabilizes the mode, so K + 1e3 is unstable.
WILD_STEP = 1e3


def damped_mode_problem() -> SofProblem:
    """A lightly damped mode, position measured, force applied; objective band 0-1 rad/s."""
    plant = GeneralizedPlant.from_blocks(
        [[0.0, 1.0], [-2.0, -0.5]], B={"w": [[0.0], [1.0]], "u": [[0.0], [1.0]]},
        C={"z": [[1.0, 0.0], [0.0, 0.0]], "y": [[1.0, 0.0]]},
        D={("z", "u"): [[0.0], [0.1]]},
        inputs=[("w", 1), ("u", 1)], outputs=[("z", 2), ("y", 1)])
    return SofProblem(plant, GainBound("z", "w", FrequencyRange.low(1.0)))


def test_a_failed_free_step_is_retried_in_a_trust_region(monkeypatch, assert_certificates_hold):
    problem = damped_mode_problem()
    start = np.zeros((1, 1))
    free = refined_synthesis(problem, start)
    real_round = refine.GainRefinement.descent_round
    radii = []

    def failing_free_round(self, K, best, radius=None):
        radii.append(radius)
        if radius is None:
            return K + WILD_STEP
        return real_round(self, K, best, radius)

    monkeypatch.setattr(refine.GainRefinement, "descent_round", failing_free_round)
    result = refined_synthesis(problem, start)
    assert_certificates_hold(result, problem)
    start_peak = result.gamma_history[0]
    # the descent moved: accepted rounds, each lower than the one before
    assert len(result.gamma_history) >= 2
    assert np.all(np.diff(result.gamma_history) < 0)
    assert result.verified_value < 0.9 * start_peak
    # the retry's box is TRUST_SHRINK times the failed step (in the effective parameters)
    wild = refine.GainRefinement(problem, start)
    step = np.abs(wild.coordinates(start + WILD_STEP) - wild.coordinates(start)).max()
    assert radii[0] is None
    np.testing.assert_allclose(radii[1], refine.TRUST_SHRINK * step, rtol=1e-12)
    # and it ends where the free descent does (the same local minimum)
    np.testing.assert_allclose(result.verified_value, free.verified_value, rtol=1e-3)

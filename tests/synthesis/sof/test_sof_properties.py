"""Property tests (hypothesis, derandomized): claimed bounds hold; impossible requests say so."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hinfblocks.synthesis.errors import SynthesisError
from hinfblocks.synthesis.lmi.gkyp import FrequencyRange
from hinfblocks.synthesis.sof.problem import DecayMargin, GainBound, SofProblem
from hinfblocks.synthesis.sof.refine import refined_synthesis
from hinfblocks.synthesis.sof.two_step import two_step_synthesis
from hinfblocks.synthesis.systems.norms import peak_gain
from hinfblocks.synthesis.systems.plant import GeneralizedPlant, lft_lower

SETTINGS = settings(max_examples=8, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


def random_plant(seed: int, n: int, ny: int, feedthrough: float = 0.0) -> GeneralizedPlant:
    """A stable (hence stabilizable by K = 0) plant with one w, one u, one z and ny measurements."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    A -= (np.linalg.eigvals(A).real.max() + rng.uniform(0.2, 1.0)) * np.eye(n)
    return GeneralizedPlant.from_blocks(
        A, B={"w": rng.normal(size=(n, 1)), "u": rng.normal(size=(n, 1))},
        C={"z": rng.normal(size=(1, n)), "y": rng.normal(size=(ny, n))},
        D={("z", "w"): [[feedthrough]], ("z", "u"): [[0.0]] if feedthrough else [[0.3]],
           ("y", "w"): rng.normal(size=(ny, 1))},
        inputs=[("w", 1), ("u", 1)], outputs=[("z", 1), ("y", ny)],
    )


#: Share of the drawn examples that must reach the bound checks. Every plant of
#: ``random_plant`` is open-loop stable, so K = 0 meets the specification and the
#: heuristic returns a design on each (its own gain, or K = 0 certified at its peak); a
#: solver breakdown may still cost one example in four, which 75 % tolerates.
MIN_REACHED_SHARE = 0.75


@pytest.mark.parametrize("examples", [4, pytest.param(16, marks=pytest.mark.slow)])
def test_returned_gains_meet_their_claimed_bounds(examples, assert_certificates_hold):
    reached, drawn = [], []

    @settings(SETTINGS, max_examples=examples)
    @given(seed=st.integers(0, 10_000), n=st.integers(2, 3), ny=st.integers(1, 2),
           omega_l=st.floats(0.3, 3.0))
    def bounds_hold(seed, n, ny, omega_l):
        drawn.append(seed)
        plant = random_plant(seed, n, ny)
        problem = SofProblem(plant, GainBound("z", "w", FrequencyRange.low(omega_l), None,
                                              "gamma"), decay=DecayMargin(0.0))
        try:
            paper = two_step_synthesis(problem)
        except SynthesisError as error:
            assert "gamma" in str(error)
            return
        refined = refined_synthesis(problem, paper)
        for result in (paper, refined):
            closed = lft_lower(plant, result.gain)
            assert closed.system.is_stable()
            peak = peak_gain(closed.subsystem(["z"], ["w"]), (0.0, omega_l)).value
            assert peak <= result.design_level
            assert_certificates_hold(result, problem)
            assert result.certificate.bound == result.design_level
        assert refined.verified_value <= paper.verified_value * (1 + 1e-9)
        reached.append(seed)

    bounds_hold()
    assert len(drawn) >= examples
    assert len(reached) >= MIN_REACHED_SHARE * len(drawn), (
        f"only {len(reached)} of {len(drawn)} examples reached the bound checks")


@SETTINGS
@given(seed=st.integers(0, 10_000), n=st.integers(2, 3), fraction=st.floats(0.1, 0.9))
def test_impossible_constraint_raises_naming_it(seed, n, fraction):
    """With D_zu = 0, T(j∞) = D_zw whatever K: a full-range cap below it is impossible."""
    feedthrough = 1.0
    plant = random_plant(seed, n, 2, feedthrough=feedthrough)
    problem = SofProblem(
        plant, GainBound("z", "w", FrequencyRange.low(1.0), None, "gamma"),
        constraints=(GainBound("z", "w", FrequencyRange.full(), fraction * feedthrough,
                               "cap_z"),),
    )
    with pytest.raises(SynthesisError, match="cap_z"):
        two_step_synthesis(problem, 10.0, max_relaxations=2)

"""The SOF functions on COMPleib (full-frequency H∞, u = K y): stabilizing, verified, competitive.

Uses ``../shared/benchmarks/compleib/compleib_small.json`` beside the repository
root; the tests skip (saying so) when that folder is absent.
"""

from pathlib import Path

import pytest

from hinfblocks.synthesis.errors import SynthesisError
from hinfblocks.synthesis.models.compleib import compleib_problem, load_compleib
from hinfblocks.synthesis.sof.refine import refined_synthesis
from hinfblocks.synthesis.sof.two_step import two_step_synthesis

ROOT = Path(__file__).resolve().parents[3]
DATA = ROOT.parent / "shared" / "benchmarks" / "compleib" / "compleib_small.json"
#: "within 5 % of the published HIFOO/hinfstruct γ" (issue 3).
PUBLISHED_RTOL = 0.05
#: Share of problems that must get a stabilizing verified gain (issue 3).
SUCCESS_SHARE = 0.9
#: TF1's refined peak before the GainRefinement refactor (from the two-step design's 21.95);
#: the refactored descent stopped at its start until a failed step got a trust region.
TF1_REFINED_BEFORE = 1.6566

pytestmark = pytest.mark.skipif(not DATA.is_file(),
                                reason=f"COMPleib data not found at {DATA} (../shared absent)")


def design(entry):
    problem = compleib_problem(entry)
    return problem, refined_synthesis(problem, two_step_synthesis(problem))


def check(problem, result, assert_certificates_hold):
    assert_certificates_hold(result, problem)
    assert result.poles.real.max() < 0
    assert result.verified_value <= result.design_level
    assert result.checks[0].range_kind == "full"


@pytest.fixture(scope="module")
def data():
    return load_compleib(DATA)


# AC15 takes ~3 s, HE4 (8 states, 4 measurements) ~25 s of refinement alone: they run with the
# slow tests (the default suite keeps the cheaper COMPleib checks of this file).
@pytest.mark.slow
@pytest.mark.parametrize("name", ["AC15", "HE4", "HF2D11"])
def test_within_five_percent_of_published(data, name, assert_certificates_hold):
    problem, result = design(data["problems"][name])
    check(problem, result, assert_certificates_hold)
    published = min(data["published_sof_hinf"][name].values())
    assert result.verified_value <= (1 + PUBLISHED_RTOL) * published


@pytest.mark.slow
def test_stabilizing_verified_gain_on_90_percent(data, assert_certificates_hold):
    successes, failures = 0, {}
    for name, entry in data["problems"].items():
        try:
            check(*design(entry), assert_certificates_hold)
            successes += 1
        except SynthesisError as error:
            failures[name] = str(error)
    assert successes >= SUCCESS_SHARE * len(data["problems"]), failures


# ~7 s (two-step design and refinement).
@pytest.mark.slow
def test_tf1_refinement_moves_from_its_start(data, assert_certificates_hold):
    problem = compleib_problem(data["problems"]["TF1"])
    start = two_step_synthesis(problem)
    result = refined_synthesis(problem, start)
    check(problem, result, assert_certificates_hold)
    assert len(result.gamma_history) > 2
    assert result.verified_value <= TF1_REFINED_BEFORE
    assert result.verified_value < 0.1 * start.verified_value

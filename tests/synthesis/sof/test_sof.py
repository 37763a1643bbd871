"""Static output-feedback synthesis on the SEA: verified, certified, and near the global optimum."""

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from hinfblocks.synthesis.errors import SynthesisError, VerificationError
from hinfblocks.synthesis.models.sea.model import SeaParameters, closed_loop_responses
from hinfblocks.synthesis.models.sea.problems import TABLE1_GAMMA, sea_problem
from hinfblocks.synthesis.sof.methods import sof_design
from hinfblocks.synthesis.sof.refine import refined_synthesis
from hinfblocks.synthesis.sof.two_step import (
    full_frequency_problem,
    full_frequency_synthesis,
    two_step_synthesis,
)
from hinfblocks.synthesis.sof.verify import verify_gain
from hinfblocks.synthesis.systems.plant import lft_lower

PARAMS = SeaParameters()
KS = PARAMS.spring_stiffness
N1, D1 = np.asarray(PARAMS.g1_numerator), np.asarray(PARAMS.g1_denominator)
#: The refined design must come within this factor of the exhaustive optimum ("Must show").
OPTIMALITY_FACTOR = 1.05


def loop_abscissa(a):
    return np.roots(np.polysub(D1, a * N1)).real.max()


def exhaustive_best(ratio, sigma, band_hz=5.0):
    """min over (a, b) of max_{|ω|<=ω_l} |W_e T_we| with the SEA loop poles left of -σ.

    Independent of the state-space and LMI code: T_we = (Ks - Kd) + b G1/(1 - a G1)
    (sea_model), a grid over the admissible a-interval and, for each a, a convex
    1-D minimization over b (the peak is convex in b: T is affine in b).
    """
    kd = ratio * KS
    a_grid = np.linspace(-10, 2000, 4001)
    ok = np.array([loop_abscissa(a) <= -sigma for a in a_grid])
    assert ok.any()
    first = np.argmax(ok)
    lo = brentq(lambda a: loop_abscissa(a) + sigma, a_grid[first] - 1, a_grid[first])
    last = len(ok) - 1 - np.argmax(ok[::-1])
    hi = brentq(lambda a: loop_abscissa(a) + sigma, a_grid[last], a_grid[last] + 1)
    s = 1j * np.linspace(0, 2 * np.pi * band_hz, 3000)
    w_e = (s + 60) / (s + 0.3)

    def best_b(a):
        # W_e T_we(b) = W_e (Ks - Kd) + b q(s), with K1 - K2 = a and K2 = (b - a Ks)/Kd.
        g1 = np.polyval(N1, s) / np.polyval(D1, s)
        q = w_e * g1 / (1 - a * g1)
        p0 = w_e * (KS - kd)
        result = minimize_scalar(lambda b: np.abs(p0 + b * q).max(), bounds=(-200, 200),
                                 method="bounded", options={"xatol": 1e-9})
        return result.fun

    values = [best_b(a) for a in np.linspace(lo, hi, 200)]
    i = int(np.argmin(values))
    fine = np.linspace(lo + (hi - lo) * max(i - 1, 0) / 199, lo + (hi - lo) * min(i + 1, 199) / 199,
                       60)
    return min(min(values), min(best_b(a) for a in fine))


def band_peak_tf(gain, ratio, band_hz=5.0):
    s = 1j * np.linspace(0, 2 * np.pi * band_hz, 3000)
    return np.abs((s + 60) / (s + 0.3) * closed_loop_responses(gain, ratio * KS, s)["e"]).max()


@pytest.mark.parametrize("ratio, sigma", [(0.6, 0.5), (0.3, 1.0)])
def test_refined_design_is_near_the_global_optimum(ratio, sigma, assert_certificates_hold):
    problem = sea_problem(ratio, decay=sigma)
    result = refined_synthesis(problem, gamma=TABLE1_GAMMA.get(ratio))
    best = exhaustive_best(ratio, sigma)
    assert_certificates_hold(result, problem)
    assert result.verified_value <= result.design_level
    assert result.verified_value <= OPTIMALITY_FACTOR * best
    # The peak of the state-space loop agrees with the transfer-function formula.
    assert band_peak_tf(result.gain[0], ratio) == pytest.approx(result.verified_value, rel=1e-4)
    a = result.gain[0, 0] - result.gain[0, 1]
    assert loop_abscissa(a) <= -sigma + 1e-6
    assert result.certificate.lmi_max_eigenvalue < 0


# Z_d/K_s = 0.8 takes 2 s (its refinement runs longest); the default suite runs the other rows
@pytest.mark.parametrize("ratio", [pytest.param(r, marks=pytest.mark.slow) if r == 0.8 else r
                                   for r in sorted(TABLE1_GAMMA)])
def test_every_table1_row_gives_a_stable_certified_gain(ratio, assert_certificates_hold):
    problem = sea_problem(ratio)
    paper = two_step_synthesis(problem, TABLE1_GAMMA[ratio])
    refined = refined_synthesis(problem, paper)
    for result in (paper, refined):
        assert_certificates_hold(result, problem)
        assert np.all(result.poles.real < 0)
        assert result.movable_poles.real.max() <= -0.5 + 1e-6
        assert result.verified_value <= result.design_level
    assert paper.design_level <= TABLE1_GAMMA[ratio] * (1.2 ** 40)
    assert refined.verified_value <= paper.verified_value * (1 + 1e-9)


def test_paper_gain_fails_verification():
    problem = sea_problem(0.6, decay=0.0)
    with pytest.raises(VerificationError, match="unstable closed loop"):
        verify_gain(problem, [[7.4, -1779.3]], [0.08])


def test_effort_and_waterbed_bounds_are_imposed():
    free = refined_synthesis(sea_problem(0.6), gamma=0.08)
    closed = free.closed_loop
    from hinfblocks.synthesis.systems.norms import peak_gain

    effort_free = peak_gain(closed.subsystem(["u_out"], ["w"]), (0, 10 * np.pi)).value
    cap = 0.8 * effort_free
    problem = sea_problem(0.6, effort_bound=cap, waterbed_bound=0.03, waterbed_hz=10.0)
    result = refined_synthesis(problem, gamma=0.08)
    names = [check.name for check in result.checks]
    assert names == ["gamma_e", "gamma_u", "gamma_we_high"]
    assert result.checks[1].peak <= cap and result.checks[2].peak <= 0.03
    assert result.verified_value >= free.verified_value * (1 - 1e-9)


def test_full_frequency_baseline_is_worse_in_the_band(assert_certificates_hold):
    problem = sea_problem(0.6)
    full = full_frequency_synthesis(problem)
    refined = refined_synthesis(problem, gamma=0.08)
    assert_certificates_hold(full, full_frequency_problem(problem))
    assert full.checks[0].range_kind == "full"
    closed = lft_lower(problem.plant, full.gain)
    from hinfblocks.synthesis.systems.norms import peak_gain

    band = peak_gain(closed.subsystem(["e_tilde"], ["w"]), (0, 10 * np.pi)).value
    assert band >= refined.verified_value
    assert full.verified_value >= band * (1 - 1e-9)


def test_infeasible_requests_name_the_bound():
    with pytest.raises(SynthesisError, match="gamma_u"):
        two_step_synthesis(sea_problem(0.6, effort_bound=1e-3), 0.08, max_relaxations=3)
    with pytest.raises(SynthesisError, match="decay margin sigma=80"):
        two_step_synthesis(sea_problem(0.6, decay=80.0), 0.08, max_relaxations=3)


@pytest.mark.parametrize("kwargs, message", [
    ({"band_hz": -1.0}, "band_hz must be a positive finite"),
    ({"decay": -1.0}, "decay margin sigma must be finite and >= 0"),
    ({"waterbed_bound": 0.1}, "give both waterbed_bound and waterbed_hz"),
    ({"effort_bound": 0.0}, "bound gamma_u must be a positive finite gain"),
])
def test_bad_specifications(kwargs, message):
    with pytest.raises(ValueError, match=message):
        sea_problem(0.6, **kwargs)


def test_design_rejects_unknown_method():
    with pytest.raises(ValueError, match="method must be one of"):
        sof_design(sea_problem(0.6), "hifoo")

"""The 2 kHz sampled-data design (discrete GKYP); the saturated Drake loop vs the linear one."""

import numpy as np
import pytest

from hinfblocks.cli.main import main
from hinfblocks.diagrams.sea_loop import simulate_chirp
from hinfblocks.synthesis.models.sea.designs import sampled_loop_response, sampled_sea_design
from hinfblocks.synthesis.models.sea.model import SPEED_LIMIT, SPRING_STIFFNESS
from hinfblocks.synthesis.models.sea.problems import TABLE1_GAMMA, sea_problem
from hinfblocks.synthesis.sof.sampled import check_rate, sampled_peak, sampled_problem
from hinfblocks.synthesis.sof.two_step import two_step_synthesis
from hinfblocks.synthesis.systems.lti import continuous_equivalent

RATE = 2000.0
KD = 0.6 * SPRING_STIFFNESS
OMEGA_L = 10 * np.pi


@pytest.fixture(scope="module")
def sampled():
    return sampled_sea_design(0.6, RATE, gamma=TABLE1_GAMMA[0.6])


def unit_circle_peak(result, points=20000):
    """max |T_wẽ(e^{jωT})| over the band on a dense grid of the sampled closed loop."""
    system = result.closed_loop.subsystem(["e_tilde"], ["w"])
    omega = np.linspace(0.0, OMEGA_L, points)
    return float(np.abs(system.with_sample_time(1 / RATE).frequency_response(omega)).max())


def test_discrete_design_is_certified_on_the_unit_circle(sampled, assert_certificates_hold):
    d = sampled.discrete
    assert_certificates_hold(d, sampled_problem(sea_problem(0.6), RATE))
    assert d.sample_time == pytest.approx(1 / RATE)
    assert d.certificate.range.discrete and d.certificate.range.kind == "low"
    assert d.verified_value <= d.design_level <= d.verified_value * 1.01
    assert unit_circle_peak(d) == pytest.approx(d.verified_value, rel=1e-6)
    growth = continuous_equivalent(d.movable_poles, 1 / RATE).real
    assert growth.max() <= -0.5 + 1e-6


def test_continuous_design_run_sampled_keeps_its_peak_but_loses_its_margin(sampled):
    c = sampled.continuous
    assert sampled.continuous_sampled_peak == pytest.approx(c.verified_value, rel=1e-3)
    # The ZOH's half-sample delay moves the lightly damped pair from -0.5 to about -0.1 rad/s;
    # the discrete design keeps the margin and pays for it in band peak.
    sampled_growth = sorted(sampled.continuous_sampled_poles.real)[-2]
    assert -0.5 < sampled_growth < -0.05
    assert sampled.discrete.verified_value > sampled.continuous_sampled_peak


def test_discrete_heuristic_alone_gives_a_certified_gain(assert_certificates_hold):
    problem = sampled_problem(sea_problem(0.6), RATE)
    result = two_step_synthesis(problem, TABLE1_GAMMA[0.6])
    assert_certificates_hold(result, problem)
    assert result.verified_value <= result.design_level
    assert np.abs(result.poles).max() < 1


@pytest.mark.parametrize("discrete_plant", [True, False])
def test_saturated_drake_loop_matches_the_linear_prediction_below_the_limit(sampled,
                                                                            discrete_plant):
    gain = sampled.discrete.gain[0]
    sim = simulate_chirp(list(gain), 0.6, rate_hz=RATE, speed_limit=SPEED_LIMIT,
                         discrete_plant=discrete_plant)
    linear = sampled_loop_response(gain, KD, sim.phi_h, RATE)
    assert np.abs(linear["commanded"]).max() < SPEED_LIMIT  # the limit is never reached
    # Exact discrete plant: rounding only. Continuous plant behind the hold: integrator
    # accuracy (1e-6 relative) on a ~1e-2 N·m error.
    tolerance = 1e-12 if discrete_plant else 1e-7
    np.testing.assert_allclose(sim.error, linear["error"], atol=tolerance)
    # The controller's own hold publishes the new command after the logger read the old one
    # at t = kT: its log lags the recursion by one sample.
    lag = 0 if discrete_plant else 1
    np.testing.assert_allclose(sim.omega_d[lag:], linear["commanded"][:sim.time.size - lag],
                               atol=tolerance * 1e4)


def test_saturation_breaks_the_agreement_only_once_the_speed_reaches_the_limit(sampled):
    gain = sampled.continuous.gain[0]
    sim = simulate_chirp(list(gain), 0.6, rate_hz=RATE, speed_limit=SPEED_LIMIT, amplitude=4.0)
    linear = sampled_loop_response(gain, KD, sim.phi_h, RATE)
    saturated = sampled_loop_response(gain, KD, sim.phi_h, RATE, speed_limit=SPEED_LIMIT)
    first = int(np.argmax(np.abs(linear["commanded"]) > SPEED_LIMIT))
    assert 0 < first < sim.time.size - 1
    difference = np.abs(sim.error - linear["error"])
    assert difference[:first + 1].max() < 1e-12
    assert difference[first + 1:].max() > 1e-4
    # The saturated recursion reproduces the Drake loop throughout.
    np.testing.assert_allclose(sim.error, saturated["error"], atol=1e-12)


def test_rates_and_problems_that_cannot_be_sampled_are_errors(capsys):
    problem = sea_problem(0.6)
    with pytest.raises(ValueError, match="must exceed twice the band"):
        sampled_problem(problem, 9.0)
    with pytest.raises(ValueError, match="already sampled"):
        sampled_problem(sampled_problem(problem, RATE), RATE)
    with pytest.raises(ValueError, match="positive finite number of Hz"):
        check_rate(-5.0)
    with pytest.raises(ValueError, match="needs a discrete-time problem"):
        sampled_peak(problem, [[0.0, 0.0]])
    assert main(["sea", "design", "--stiffness-ratio", "0.6", "--rate", "8", "--no-simulate"]) == 2
    assert "must exceed twice the band" in capsys.readouterr().err

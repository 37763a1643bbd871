"""The stiffness-rendering closed loop: its linearization against the analytic T_we, T_wu,
the paper's gain (unstable, yet its chirp figures match the paper), and bad input."""

import subprocess
import sys
import time

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.signal import cont2discrete, tf2ss

from hinfblocks.diagrams import sea_loop
from hinfblocks.diagrams.sea_loop import (
    DIVERGENCE_FACTOR,
    linearize_loop,
    make_sea_loop,
    simulate_chirp,
    uncontrollable_poles,
)
from hinfblocks.synthesis.models.sea.model import (
    SPRING_STIFFNESS,
    SeaParameters,
    closed_loop_responses,
)

PAPER_GAIN = [7.4, -1779.3]  # eq. (31): K = 1e3 · [0.0074, -1.7793]
STABLE_GAIN = [7.293, -370.63]
OMEGA = np.geomspace(1e-2, 1e3, 80)


@pytest.mark.parametrize("model", ["identified", "cable"])
@pytest.mark.parametrize("gain", [PAPER_GAIN, STABLE_GAIN, [0.0, 0.0], [30.0, 5.0]])
def test_linearized_loop_equals_analytic_closed_loop(model, gain):
    loop = make_sea_loop(gain, 0.6, model=model, allow_unstable=True)
    linear = linearize_loop(loop, ("torque_error", "commanded_speed"))
    response = linear.frequency_response(OMEGA)
    # Reference from the transfer-function algebra of eq. (6), independent of the diagram.
    expected = closed_loop_responses(gain, 0.6 * SPRING_STIFFNESS, 1j * OMEGA)
    np.testing.assert_allclose(response[:, 0, 0], expected["e"], rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(response[:, 1, 0], expected["u"], rtol=1e-8, atol=1e-12)


def test_paper_gain_poles_are_unstable():
    poles = linearize_loop(make_sea_loop(PAPER_GAIN, 0.6, allow_unstable=True)).poles()
    unstable = poles[poles.real > 0]
    assert unstable.size == 2
    np.testing.assert_allclose(unstable.real, 0.3846, atol=5e-4)
    np.testing.assert_allclose(np.abs(unstable.imag), 77.94, atol=5e-3)
    # Routh on s^3 + 81.64 s^2 + (5821 + 0.1064 a) s + (1389 + 279.4 a), a = K1 - K2:
    # stable iff -4.971 < a < 1750.3; the paper's a = 1786.7 is past the upper edge.
    a_max = (81.64 * 5821 - 1389) / (279.4 - 81.64 * 0.1064)
    assert a_max == pytest.approx(1750.33, abs=0.01)
    assert PAPER_GAIN[0] - PAPER_GAIN[1] > a_max


def test_paper_gain_chirp_matches_the_paper_but_is_reported_unstable():
    # Continuous controller: this is what reproduces Table 1's simulation column at 0.6 K_s.
    result = simulate_chirp(PAPER_GAIN, 0.6, rate_hz=None, duration=10.0, allow_unstable=True)
    assert result.max_abs_error == pytest.approx(0.0075, abs=0.0002)
    assert result.max_abs_speed == pytest.approx(13.42, abs=0.1)
    assert not result.stable
    assert result.sample_time == pytest.approx(5e-4)
    assert result.time.size == 20001
    # Sum of squares over the 2 kHz samples; the paper prints 0.1911 (N·m)^2.
    assert 0.15 < result.sum_sq_error < 0.21


@pytest.mark.slow  # 30 s of simulated time (~5 s)
def test_longer_run_of_the_paper_gain_shows_the_growth():
    # Same chirp rate (0.5 Hz/s) for 30 s: the first 10 s are the paper's run.
    paper = simulate_chirp(PAPER_GAIN, 0.6, rate_hz=None, duration=30.0, end_hz=15.0,
                           allow_unstable=True)
    stable = simulate_chirp(STABLE_GAIN, 0.6, rate_hz=None, duration=30.0, end_hz=15.0)

    def peak(result, start, stop):
        window = (result.time >= start) & (result.time < stop)
        return np.abs(result.error[window]).max()

    assert peak(paper, 0.0, 10.0) == pytest.approx(0.0075, abs=0.0002)
    # The stable loop's error stays bounded by its band behaviour (measured ≤ 0.028 N·m) ...
    assert peak(stable, 27.0, 30.0) < 1.5 * peak(stable, 0.0, 30.0 / 2)
    # ... while the unstable pair takes over: ~6 N·m by the end, ~770x the paper's figure.
    assert peak(paper, 27.0, 30.0) > 100 * peak(paper, 0.0, 10.0)


@pytest.mark.parametrize("rate_hz, expected", [(None, 0.02143), (2000.0, 0.02154)])
def test_a_stable_gain(rate_hz, expected):
    result = simulate_chirp(STABLE_GAIN, 0.6, rate_hz=rate_hz)
    assert result.stable
    assert np.all(result.poles.real < 0)
    assert result.max_abs_error == pytest.approx(expected, abs=2e-4)
    # τ_d = -K_d φ_h and e = τ_d - τ_h on every logged sample
    np.testing.assert_allclose(result.tau_d, -0.6 * SPRING_STIFFNESS * result.phi_h, atol=1e-15)
    np.testing.assert_allclose(result.error, result.tau_d - result.tau_h, atol=1e-15)


# The error-controlled integrator (1e-6) tracks a stable loop to ~1e-8 N·m; on the paper's
# unstable loop its local errors grow with the unstable pair, so compare relatively there.
@pytest.mark.parametrize("gain, rtol, atol", [(STABLE_GAIN, 0.0, 1e-7), (PAPER_GAIN, 1e-3, 1e-6)])
def test_discrete_plant_gives_the_samples_of_the_held_loop(gain, rtol, atol):
    held = simulate_chirp(gain, 0.6, rate_hz=2000.0, duration=5.0, discrete_plant=False,
                          allow_unstable=True)
    exact = simulate_chirp(gain, 0.6, rate_hz=2000.0, duration=5.0, discrete_plant=True,
                           allow_unstable=True)
    # The continuous plant behind the controller's hold (RK3, 1e-6) and the exact
    # discretization agree at every sample to the integrator's accuracy.
    np.testing.assert_allclose(exact.error, held.error, rtol=rtol, atol=atol)
    np.testing.assert_allclose(exact.tau_h, held.tau_h, rtol=rtol, atol=atol)
    # ω_d is held: the held loop logs, at t_k, the command of the previous period.
    # ω_d = K y amplifies the torque differences by |K| (up to ~1.8e3 rad/s per N·m).
    speed_atol = atol * np.abs(gain).max()
    np.testing.assert_allclose(exact.omega_d[:-1], held.omega_d[1:], rtol=rtol, atol=speed_atol)
    assert exact.stable == held.stable


def test_cable_model_agrees_with_identified_and_its_motor_mode_is_marginal():
    cable = simulate_chirp(STABLE_GAIN, 0.6, model="cable", duration=3.0)
    identified = simulate_chirp(STABLE_GAIN, 0.6, model="identified", duration=3.0)
    np.testing.assert_allclose(cable.error, identified.error, atol=1e-7)  # RK3 at 1e-6 vs exact
    assert cable.stable
    linear = linearize_loop(make_sea_loop(STABLE_GAIN, 0.6, model="cable"))
    hidden = uncontrollable_poles(linear)
    assert hidden.size == 1 and abs(hidden[0]) < 1e-9


def test_saturation_limits_the_command_and_is_reported():
    result = simulate_chirp([30.0, -1500.0], 0.1, rate_hz=2000.0, duration=4.0, speed_limit=5.0)
    unsaturated = simulate_chirp([30.0, -1500.0], 0.1, rate_hz=2000.0, duration=4.0)
    assert unsaturated.max_abs_speed > 5.0 and unsaturated.saturated_time == 0.0
    # ω_d is the controller's output; the limit acts inside the SEA block: what the motor
    # follows (the applied speed) is the command clipped, and the tracking error grows.
    np.testing.assert_array_equal(result.applied_speed, np.clip(result.omega_d, -5.0, 5.0))
    assert result.max_abs_speed == 5.0
    assert result.max_abs_commanded_speed == pytest.approx(np.abs(result.omega_d).max())
    assert result.max_abs_commanded_speed > 5.0
    assert result.saturated_time == pytest.approx(
        np.count_nonzero(np.abs(result.omega_d) > 5.0) * result.sample_time)
    assert 0.0 < result.saturated_time < 4.0
    assert result.max_abs_error > unsaturated.max_abs_error
    assert result.run_verdict == "bounded" and result.time_reached == 4.0


@pytest.mark.parametrize("gain, rate_hz", [([0.0, -2500.0], None), ([0.0, -20000.0], None),
                                           ([0.0, -2500.0], 2000.0)])
def test_a_diverging_run_stops_early_with_its_verdict(gain, rate_hz):
    start = time.perf_counter()
    result = simulate_chirp(gain, 0.6, rate_hz=rate_hz, duration=10.0, allow_unstable=True)
    assert time.perf_counter() - start < 5.0  # unguarded, the first runs past 90 s
    assert not result.stable and result.run_verdict == "diverged"
    assert result.time_reached < 10.0 and result.time[-1] == result.time_reached
    # The run stops at the first sample past the threshold; every sample before is below it.
    assert abs(result.error[-1]) > result.divergence_threshold
    assert np.all(np.abs(result.error[:-1]) <= result.divergence_threshold)
    assert result.max_abs_error == pytest.approx(abs(result.error[-1]))


def test_the_guard_threshold_bounds_a_saturated_run():
    # The paper's unstable gain behind the 44 rad/s limit: the saturation keeps it bounded,
    # below the threshold the guard derives from the limit.
    result = simulate_chirp(PAPER_GAIN, 0.6, rate_hz=2000.0, duration=10.0, speed_limit=44.0,
                            allow_unstable=True)
    assert not result.stable and result.run_verdict == "bounded"
    assert result.max_abs_error < result.divergence_threshold / DIVERGENCE_FACTOR


def test_chunked_logging_keeps_every_sample(monkeypatch):
    whole = simulate_chirp(PAPER_GAIN, 0.6, rate_hz=None, duration=2.0, allow_unstable=True)
    monkeypatch.setattr(sea_loop, "CHUNK_SAMPLES", 333)
    chunked = simulate_chirp(PAPER_GAIN, 0.6, rate_hz=None, duration=2.0, allow_unstable=True)
    np.testing.assert_array_equal(chunked.time, whole.time)
    np.testing.assert_allclose(chunked.error, whole.error, rtol=1e-12, atol=1e-15)
    assert chunked.sum_sq_error == pytest.approx(whole.sum_sq_error, rel=1e-12)


def test_a_long_run_is_decimated_but_its_figures_cover_every_sample(monkeypatch):
    full = simulate_chirp(STABLE_GAIN, 0.6, rate_hz=2000.0, duration=3.0)
    monkeypatch.setattr(sea_loop, "MAX_LOGGED_SAMPLES", 1000)
    monkeypatch.setattr(sea_loop, "CHUNK_SAMPLES", 777)
    kept = simulate_chirp(STABLE_GAIN, 0.6, rate_hz=2000.0, duration=3.0)
    assert kept.log_decimation == 7 and kept.samples == full.samples == 6001
    np.testing.assert_array_equal(kept.time, full.time[::7])
    np.testing.assert_allclose(kept.error, full.error[::7], atol=1e-15)
    assert kept.max_abs_error == full.max_abs_error
    assert kept.sum_sq_error == pytest.approx(full.sum_sq_error, rel=1e-12)


@pytest.mark.slow
def test_memory_is_flat_in_simulated_time():
    """1000 s of a 2 kHz loop (2e6 samples) stays under 300 MB of resident memory."""
    # The child reports its own high-water mark (VmHWM of its address space). The parent's
    # RUSAGE_CHILDREN would not do: it counts the forking parent's pages (a pytest worker that
    # ran other tests first) before the exec.
    script = ("from hinfblocks.diagrams.sea_loop import simulate_chirp\n"
              "r = simulate_chirp([7.293, -370.63], 0.6, rate_hz=2000.0, duration=1000.0)\n"
              "assert r.samples == 2000001 and r.time.size <= 200000\n"
              "print([l for l in open('/proc/self/status') if l.startswith('VmHWM')][0])\n")
    out = subprocess.run([sys.executable, "-c", script], check=True, capture_output=True,
                         text=True).stdout
    peak_mb = int(out.split()[1]) / 1024  # "VmHWM:  252540 kB"
    assert 100 < peak_mb < 300


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"gain": [1.0]}, "gain must have 2 entries"),
        ({"gain": [1.0, np.inf]}, "gain must be finite"),
        ({"desired_stiffness": -0.01, "stiffness_ratio": None},
         r"desired_stiffness \(K_d\) must be finite and >= 0"),
        ({"stiffness_ratio": -0.5}, "stiffness_ratio must be finite and >= 0"),
        ({"rate_hz": 0.0}, "rate_hz must be a positive"),
        ({"rate_hz": -100.0}, "rate_hz must be a positive"),
        ({"duration": 0.0}, "duration must be a positive"),
        ({"duration": -1.0}, "duration must be a positive"),
        ({"model": "rigid"}, "model must be one of"),
        ({"integrator": "euler"}, "integrator must be one of"),
        ({"rate_hz": 10.0}, "must exceed twice the chirp's end frequency 5 Hz"),
        ({"rate_hz": 0.01}, "must exceed twice the chirp's end frequency"),
        ({"rate_hz": 1e8}, "above the cap of"),
        ({"rate_hz": None, "duration": 1e4}, "above the cap of"),
    ],
)
def test_bad_simulation_input(kwargs, match):
    arguments = {"gain": STABLE_GAIN, "stiffness_ratio": 0.6, "duration": 0.1} | kwargs
    with pytest.raises(ValueError, match=match):
        simulate_chirp(**arguments)


def test_stiffness_given_twice_is_rejected():
    with pytest.raises(ValueError, match="exactly one of stiffness_ratio"):
        make_sea_loop(STABLE_GAIN, 0.6, desired_stiffness=0.03)


def test_sampled_verdict_describes_the_simulated_loop():
    # An exact discrete recursion of the 2 kHz loop, independent of the diagram, gives its poles.
    g1 = SeaParameters().g1()
    a = STABLE_GAIN[0] - STABLE_GAIN[1]
    h = 1.0 / 2000.0
    # Ad = e^{Ah}; Bd = ∫ e^{Aτ} dτ B by quadrature, not by the augmented exponential the code uses.
    Ad = expm(g1.A * h)
    taus = np.linspace(0.0, h, 2001)
    Bd = np.trapezoid([expm(g1.A * t) @ g1.B for t in taus], taus, axis=0)
    expected = np.sort_complex(np.linalg.eigvals(Ad + a * Bd @ g1.C))
    result = simulate_chirp(STABLE_GAIN, 0.6, rate_hz=2000.0, duration=0.5)
    np.testing.assert_allclose(np.sort_complex(result.sampled_poles), expected, atol=1e-9)
    assert result.stable and result.continuous_stable
    # The paper gain's pair at +0.385 ± 77.9j stays unstable when sampled (|z| > 1).
    paper = simulate_chirp(PAPER_GAIN, 0.6, rate_hz=2000.0, duration=0.5, allow_unstable=True)
    assert not paper.stable and np.max(np.abs(paper.sampled_poles)) > 1.0
    continuous = simulate_chirp(STABLE_GAIN, 0.6, rate_hz=None, duration=0.5)
    assert continuous.sampled_poles is None and continuous.stable


# --- a gain that a lab would regret (issue 11): refused at the diagram's rate --------------

#: The SEA of the issue: G1 = (-0.2s - 500)/(s³ + 120s² + 8000s + 2000), K_s = 0.1.
OWN_SEA = SeaParameters(0.1, (-0.2, -500.0), (1.0, 120.0, 8000.0, 2000.0))
#: Its refined design (W_e = (s + 30)/(s + 0.1), band 8 Hz, decay 0.5, Z_d = 0.6 K_s), as
#: ``sof_design(..., "refined")`` returns it (recomputed by the slow test below).
OWN_SEA_REFINED_GAIN = [-0.1327684662, -1965.355349]


def held_radius(gain, rate_hz, params) -> float:
    """max |z| of the G1 loop behind a zero-order hold, by SciPy's ``cont2discrete``."""
    Ad, Bd, Cd, _, _ = cont2discrete(tf2ss(params.g1_numerator, params.g1_denominator),
                                     1.0 / rate_hz, "zoh")
    return float(np.max(np.abs(np.linalg.eigvals(Ad + (gain[0] - gain[1]) * Bd @ Cd))))


def assert_refused_at_1khz_and_built_with_the_flag(gain):
    radius = held_radius(gain, 1000.0, OWN_SEA)
    assert 1.0005 < radius < 1.001  # the issue's |z| = 1.0008
    with pytest.raises(ValueError, match=rf"unstable loop at 1000 Hz \(zero-order hold\): "
                                         rf"spectral radius max\|z\| = {radius:.6g} >= 1"):
        make_sea_loop(gain, 0.6, rate_hz=1000.0, params=OWN_SEA)
    with pytest.raises(ValueError, match="allow_unstable=True"):
        simulate_chirp(gain, 0.6, rate_hz=1000.0, params=OWN_SEA, duration=0.1)
    loop = make_sea_loop(gain, 0.6, rate_hz=1000.0, params=OWN_SEA, allow_unstable=True)
    assert loop.get_input_port().get_name() == "handle_angle"
    # Continuous, the same gain is stable (its pair sits on the decay margin at -0.5 ± 91j).
    poles = linearize_loop(make_sea_loop(gain, 0.6, params=OWN_SEA)).poles()
    assert poles.real.max() == pytest.approx(-0.5, abs=1e-6)


def test_the_issues_design_is_refused_at_1khz():
    assert_refused_at_1khz_and_built_with_the_flag(OWN_SEA_REFINED_GAIN)


def test_an_unstable_continuous_loop_is_refused():
    with pytest.raises(ValueError, match=r"with a continuous controller: spectral abscissa "
                                         r"0.384\d+ 1/s >= 0"):
        make_sea_loop(PAPER_GAIN, 0.6)


@pytest.mark.slow
def test_the_refined_design_for_the_issues_sea_is_refused_and_its_lab_says_why():
    from hinfblocks.synthesis.models.sea.problems import sea_problem
    from hinfblocks.synthesis.sof.lab import lab_checks
    from hinfblocks.synthesis.sof.methods import sof_design

    problem = sea_problem(0.6, params=OWN_SEA, weight=([1, 30], [1, 0.1]), band_hz=8.0)
    design = sof_design(problem, "refined")
    np.testing.assert_allclose(design.gain[0], OWN_SEA_REFINED_GAIN, rtol=1e-6)
    assert_refused_at_1khz_and_built_with_the_flag(design.gain[0])
    lab = lab_checks(problem, design.gain, 1000.0)
    roots = np.roots(np.polysub(OWN_SEA.g1_denominator,
                                (design.gain[0, 0] - design.gain[0, 1])
                                * np.asarray(OWN_SEA.g1_numerator)))
    zeta = -roots.real / np.abs(roots)
    assert lab.min_damping_ratio == pytest.approx(zeta.min(), rel=1e-9) and zeta.min() < 0.006
    assert lab.out_of_band_peak == pytest.approx(3.06, abs=0.01)  # the issue's 3.06
    assert lab.sampled_stable is False and lab.sampled_spectral_radius > 1.0
    assert any("lightly damped" in w for w in lab.warnings())

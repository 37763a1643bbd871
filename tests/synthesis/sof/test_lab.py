"""Lab checks of an SOF gain (synthesis/sof/lab.py) against independent computations.

A lightly damped mass-spring plant with position measured and force applied; each figure is
recomputed in plain NumPy/SciPy: the poles from A + B K C, the out-of-band peak on a dense
grid of the closed loop's frequency response, the sampled loop from the exponential of the
augmented matrix (not the library's zero-order hold).
"""

import time

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import minimize_scalar

import hinfblocks.synthesis as hs
from hinfblocks.synthesis.lmi.sdp import SolverStats
from hinfblocks.synthesis.sof.lab import (
    LOW_DAMPING_RATIO,
    LabChecks,
    damping_ratios,
    lab_checks,
    out_of_band_ranges,
)
from hinfblocks.synthesis.sof.sampled import sampled_problem
from hinfblocks.synthesis.sof.verify import sof_result

A = np.array([[0.0, 1.0], [-2.0, -0.5]])
B = np.array([[0.0], [1.0]])  # both w and u enter as a force
CZ = np.array([[1.0, 0.0], [0.0, 0.0]])
DZU = np.array([[0.0], [0.1]])
CY = np.array([[1.0, 0.0]])


def problem(frequency_range):
    plant = hs.GeneralizedPlant.from_blocks(
        A, B={"w": B, "u": B}, C={"z": CZ, "y": CY}, D={("z", "u"): DZU},
        inputs=[("w", 1), ("u", 1)], outputs=[("z", 2), ("y", 1)])
    return hs.SofProblem(plant, hs.GainBound("z", "w", frequency_range),
                         decay=hs.DecayMargin(0.1))


def closed_loop_peak(k: float, omegas) -> tuple[float, float]:
    """``(max σ_max, where)`` of z/w of u = k y on a grid, by the resolvent, then refined by a
    bounded scalar search between the grid maximum's neighbours."""
    a_cl = A + k * B @ CY
    c_cl = CZ + k * DZU @ CY

    def gain(w):
        return np.linalg.norm(c_cl @ np.linalg.solve(1j * w * np.eye(2) - a_cl, B))  # one column

    gains = [gain(w) for w in omegas]
    i = int(np.argmax(gains))
    lo, hi = omegas[max(i - 1, 0)], omegas[min(i + 1, len(omegas) - 1)]
    best = minimize_scalar(lambda w: -gain(w), bounds=(lo, hi), method="bounded",
                           options={"xatol": 1e-10})
    return (-best.fun, best.x) if -best.fun > gains[i] else (gains[i], omegas[i])


@pytest.mark.parametrize("k", [-1.0, -100.0])
def test_damping_decay_and_out_of_band_peak_agree_with_numpy(k):
    lab = lab_checks(problem(hs.FrequencyRange.low(1.0)), [[k]])
    poles = np.linalg.eigvals(A + k * B @ CY)
    zeta = -poles.real / np.abs(poles)
    assert lab.min_damping_ratio == pytest.approx(zeta.min(), rel=1e-12)
    assert lab.slowest_decay_rate == pytest.approx(0.25, rel=1e-12)  # -Re = 0.5/2 for any k
    assert abs(lab.least_damped_pole - poles[np.argmin(zeta)]) < 1e-12 * abs(poles[0])
    peak, where = closed_loop_peak(k, np.geomspace(1.0, 1e3, 2001))
    assert lab.out_of_band_peak == pytest.approx(peak, rel=1e-7)
    assert lab.out_of_band_frequency == pytest.approx(where, rel=1e-4)
    assert lab.rate_hz is None and lab.sampled_spectral_radius is None
    assert lab.sampled_stable is None


def test_a_middle_range_looks_on_both_sides_and_the_full_range_has_no_outside():
    k = -100.0  # resonance at ~10 rad/s, inside the band 5..20: the outside is lower
    lab = lab_checks(problem(hs.FrequencyRange.middle(5.0, 20.0)), [[k]])
    below = closed_loop_peak(k, np.linspace(0.0, 5.0, 2001))[0]
    above = closed_loop_peak(k, np.geomspace(20.0, 1e4, 4001))[0]
    assert lab.out_of_band_peak == pytest.approx(max(below, above), rel=1e-6)
    full = lab_checks(problem(hs.FrequencyRange.full()), [[k]])
    assert full.out_of_band_peak is None and full.out_of_band_frequency is None


def held_poles(k: float, rate_hz: float) -> np.ndarray:
    """Eigenvalues z of A_d + B_d k C with [A_d B_d; 0 I] = exp([A B; 0 0] T)."""
    augmented = np.zeros((3, 3))
    augmented[:2, :2], augmented[:2, 2:] = A, B
    step = expm(augmented / rate_hz)
    return np.linalg.eigvals(step[:2, :2] + k * step[:2, 2:] @ CY)


@pytest.mark.parametrize("k, rate_hz, stable", [(-1.0, 100.0, True), (-100.0, 100.0, True),
                                                (-100.0, 10.0, False)])
def test_the_sampled_loop_radius_is_that_of_the_held_plant(k, rate_hz, stable):
    continuous = problem(hs.FrequencyRange.low(1.0))
    lab = lab_checks(continuous, [[k]], rate_hz)
    assert lab.rate_hz == rate_hz
    z = held_poles(k, rate_hz)
    assert lab.sampled_spectral_radius == pytest.approx(np.max(np.abs(z)), rel=1e-12)
    assert lab.sampled_stable is stable
    assert any("zero-order hold" in w for w in lab.warnings()) is not stable
    # The problem sampled at that rate: the same loop, checked at its own rate, its poles
    # counted by their continuous equivalents log(z)/T.
    sampled = lab_checks(sampled_problem(continuous, rate_hz), [[k]])
    assert sampled.rate_hz == pytest.approx(rate_hz)
    assert sampled.sampled_spectral_radius == pytest.approx(lab.sampled_spectral_radius,
                                                            rel=1e-12)
    s = np.log(z.astype(complex)) * rate_hz
    assert sampled.slowest_decay_rate == pytest.approx(-s.real.max(), rel=1e-9)


def test_a_low_damping_is_named_and_an_unstable_loop_has_an_infinite_outside_peak():
    lab = lab_checks(problem(hs.FrequencyRange.low(1.0)), [[-100.0]])
    assert lab.min_damping_ratio < LOW_DAMPING_RATIO
    assert [w for w in lab.warnings() if "lightly damped" in w]
    unstable = lab_checks(problem(hs.FrequencyRange.low(1.0)), [[2.5]])  # k > 2: A has -2 + k > 0
    assert unstable.slowest_decay_rate < 0 and unstable.min_damping_ratio < 0
    assert unstable.out_of_band_peak == np.inf and unstable.out_of_band_frequency is None
    assert unstable.summary()["out_of_band_peak"] == np.inf


def test_every_design_carries_its_lab_checks():
    sof = problem(hs.FrequencyRange.low(1.0))
    design = sof_result(sof, [[-1.0]], [None], method="given", stats=SolverStats(),
                        iterations=0, history=(), start_time=time.perf_counter())
    assert isinstance(design.lab, LabChecks)
    assert design.lab == lab_checks(sof, design.gain)
    data = design.to_dict()["lab"]
    assert data["min_damping_ratio"] == pytest.approx(design.lab.min_damping_ratio)
    assert "lab: damping >=" in design.summary()


@pytest.mark.parametrize("call, error, match", [
    (lambda p: lab_checks(p, [[1.0, 2.0]]), ValueError, r"gain must be 1 x 1"),
    (lambda p: lab_checks(p, [[-1.0]], rate_hz=0.0), ValueError, "positive finite"),
    (lambda p: lab_checks(sampled_problem(p, 100.0), [[-1.0]], rate_hz=50.0), ValueError,
     "sampled at 100 Hz"),
])
def test_bad_input(call, error, match):
    with pytest.raises(error, match=match):
        call(problem(hs.FrequencyRange.low(1.0)))


def test_helpers():
    np.testing.assert_allclose(damping_ratios([-1.0, 1j, -1 + 1j, 0.0, 2.0]),
                               [1.0, 0.0, np.sqrt(0.5), 0.0, -1.0])
    assert out_of_band_ranges((0.0, 2.0), np.inf) == [(2.0, np.inf)]
    assert out_of_band_ranges((1.0, 2.0), 5.0) == [(0.0, 1.0), (2.0, 5.0)]
    assert out_of_band_ranges((0.0, np.inf), np.inf) == []

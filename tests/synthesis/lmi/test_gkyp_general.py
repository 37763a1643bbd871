"""The generalized KYP lemma beyond gain bounds: discrete ranges and a general Hermitian Π."""

import numpy as np
import pytest

from hinfblocks.synthesis.lmi.gkyp import (
    FrequencyRange,
    certify,
    certify_inequality,
    gkyp_matrix,
    positive_real_supply,
    range_grid_peak,
    range_peak,
    smallest_bound,
)
from hinfblocks.synthesis.systems.lti import StateSpace, zoh_discretization

T = 0.05  # s: a sample time with θ = ωT well inside (0, π) for the bands below
DISCRETE = [FrequencyRange.low(2.0).sampled(T), FrequencyRange.middle(1.0, 8.0).sampled(T),
            FrequencyRange.high(20.0).sampled(T), FrequencyRange.full().sampled(T)]
LOSSLESS_RTOL = 1e-4  # as in test_gkyp.py: strictness margin / LMI sensitivity


def random_discrete(seed, n=4, m=2, p=2):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    A -= (np.linalg.eigvals(A).real.max() + 0.5) * np.eye(n)
    system = StateSpace(A, rng.normal(size=(n, m)), rng.normal(size=(p, n)),
                        0.1 * rng.normal(size=(p, m)))
    return zoh_discretization(system, T)


@pytest.mark.parametrize("rng_", DISCRETE, ids=lambda r: r.kind)
def test_discrete_psi_describes_the_range_on_the_unit_circle(rng_):
    lo, hi = rng_.band
    for w in np.linspace(0.01, 0.99 * np.pi / T, 300):
        v = np.array([np.exp(1j * w * T), 1.0])
        assert abs(v.conj() @ rng_.phi() @ v) < 1e-12
        if rng_.kind != "full":
            inside = lo - 1e-9 <= w <= hi + 1e-9
            assert ((v.conj() @ rng_.psi() @ v).real >= -1e-12) == inside


@pytest.mark.parametrize("rng_", DISCRETE, ids=lambda r: r.kind)
def test_discrete_lemma_is_lossless_against_a_unit_circle_grid(rng_):
    system = random_discrete(1)
    found = smallest_bound(system, rng_)
    gamma, certificate = found.gamma, found.certificate
    grid = range_grid_peak(system, rng_, points=20000)
    assert gamma == pytest.approx(grid, rel=LOSSLESS_RTOL)
    assert certificate is not None
    peak = range_peak(system, rng_).value
    above, below = certify(system, rng_, 1.001 * peak), certify(system, rng_, 0.999 * peak)
    assert above.certified and not below.certified
    cert = above.certificate
    mapped, mapped_range = cert.certified_system(system)
    L = gkyp_matrix(mapped, mapped_range, cert.bound, cert.P, cert.Q)
    assert np.linalg.eigvalsh(L).max() < 0


def test_discrete_response_is_the_transfer_function_on_the_circle():
    system = random_discrete(2)
    w = np.array([0.3, 4.0, 50.0])
    assert system.dt == T
    response = system.frequency_response(w)
    for k, omega in enumerate(w):
        np.testing.assert_allclose(response[k], system.evaluate(np.exp(1j * omega * T)),
                                   rtol=1e-12)


@pytest.mark.parametrize("edge, rate", [(10 * np.pi, 9.0), (10 * np.pi, 10.0)])
def test_a_rate_below_twice_the_band_is_an_error(edge, rate):
    with pytest.raises(ValueError, match="must exceed twice the band edge"):
        FrequencyRange.low(edge).sampled(1.0 / rate)


def spr_system() -> StateSpace:
    """1/(s+1) + 2/(s+3): Re G(jω) = 1/(1+ω²) + 6/(9+ω²) > 0, strictly proper (lossless at ∞)."""
    return StateSpace([[-1.0, 0.0], [0.0, -3.0]], [[1.0], [1.0]], [[1.0, 2.0]], [[0.0]])


def third_order_lag() -> StateSpace:
    """1/(s+1)^3: Re G(jω) > 0 below ω = 1/√3 and < 0 above (phase passes -90°)."""
    A = np.array([[-1.0, 1.0, 0.0], [0.0, -1.0, 1.0], [0.0, 0.0, -1.0]])
    return StateSpace(A, [[0.0], [0.0], [1.0]], [[1.0, 0.0, 0.0]], [[0.0]])


def test_positive_real_certificate_on_all_frequencies_uses_the_equality_form():
    system = spr_system()
    outcome = certify_inequality(system, FrequencyRange.full(), positive_real_supply(1))
    certificate = outcome.certificate
    assert outcome.certified and certificate is not None and outcome.status == "solved"
    P = certificate.P
    mapped, _ = certificate.certified_system(system)  # the (balanced) coordinates of P
    # The KYP equality form: P B = C^T exactly, A^T P + P A < 0 (so P > 0 for a stable A).
    np.testing.assert_allclose(P @ mapped.B, mapped.C.T, atol=1e-12)
    assert np.linalg.eigvalsh(mapped.A.T @ P + P @ mapped.A).max() < 0
    assert np.linalg.eigvalsh(P).min() > 0


def test_positive_real_only_in_band_is_certified_there_and_refused_everywhere():
    system = third_order_lag()
    supply = positive_real_supply(1)
    in_band = certify_inequality(system, FrequencyRange.low(0.5), supply).certificate
    assert in_band is not None
    # Independent re-check of the band certificate in NumPy, complex arithmetic.
    mapped, mapped_range = in_band.certified_system(system)
    L = gkyp_matrix(mapped, mapped_range, None, in_band.P, in_band.Q, supply)
    assert np.linalg.eigvalsh(L).max() < 0
    beyond = certify_inequality(system, FrequencyRange.low(0.7), supply)
    everywhere = certify_inequality(system, FrequencyRange.full(), supply)
    assert not beyond.certified and not everywhere.certified
    assert (1 / (1j * 0.7 + 1) ** 3).real < 0 < (1 / (1j * 0.5 + 1) ** 3).real


def test_supply_rate_must_fit_and_be_hermitian():
    with pytest.raises(ValueError, match="must be \\(2, 2\\)"):
        certify_inequality(spr_system(), FrequencyRange.full(), np.eye(3))
    with pytest.raises(ValueError, match="must be Hermitian"):
        certify_inequality(spr_system(), FrequencyRange.full(), np.array([[0.0, 1.0],
                                                                          [0.0, 0.0]]))


def test_a_dc_peak_on_a_wide_band_is_certified_in_the_bands_time_unit():
    """W_e(s)(K_s - K_d) at 0.1 K_s: peak 8.712 at ω = 0, band 0-10π rad/s. The optimal Q -> 0
    and the absolute Q > 0 margin times ω_l² ≈ 1e3 costs 1.5 % in rad/s units."""
    system = StateSpace([[-0.3]], [[1.61261651]], [[1.61261651]], [[0.04356]])
    rng_ = FrequencyRange.low(10 * np.pi)
    peak = range_peak(system, rng_).value
    assert peak == pytest.approx(0.04356 + 1.61261651**2 / 0.3, rel=1e-9)
    analysis = certify(system, rng_, 1.001 * peak)
    assert analysis.certified
    cert = analysis.certificate
    assert cert.time_scale == pytest.approx(10 * np.pi)
    mapped, mapped_range = cert.certified_system(system)
    assert mapped_range.omega1 == pytest.approx(1.0)
    L = gkyp_matrix(mapped, mapped_range, cert.bound, cert.P, cert.Q)
    assert np.linalg.eigvalsh(L).max() < 0


def test_a_certificate_on_an_unstable_system_says_it_is_unstable():
    # |1/(jω - 1)| <= 1 < 10 on the whole axis: the inequality holds, the system is unstable.
    unstable = StateSpace([[1.0]], [[1.0]], [[1.0]], [[0.0]])
    analysis = certify(unstable, FrequencyRange.full(), 10.0)
    assert analysis.certified and not analysis.stable
    stable = certify(StateSpace([[-1.0]], [[1.0]], [[1.0]], [[0.0]]), FrequencyRange.full(), 10.0)
    assert stable.certified and stable.stable


def test_the_system_carries_the_domain_of_the_analysis():
    system = random_discrete(5)
    assert system.dt == T
    on_continuous_range = certify(system, FrequencyRange.low(2.0), 10.0)
    on_discrete_range = certify(system, FrequencyRange.low(2.0).sampled(T), 10.0)
    assert on_continuous_range.certificate.range.sample_time == T
    assert on_continuous_range.peak.value == on_discrete_range.peak.value
    assert range_peak(system, FrequencyRange.low(2.0)).value == pytest.approx(
        range_grid_peak(system, FrequencyRange.low(2.0).sampled(T)), rel=1e-4)
    with pytest.raises(ValueError, match="sample time 0.05 s differs from the range's 0.1 s"):
        certify(system, FrequencyRange.low(2.0).sampled(0.1), 10.0)

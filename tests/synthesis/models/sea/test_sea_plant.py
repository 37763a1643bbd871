"""The SEA generalized plant of eqs. (5)-(8) against the closed-form transfer functions."""

import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov

from hinfblocks.synthesis.models.sea import problems as problems_module
from hinfblocks.synthesis.models.sea.analysis import (
    error_peak,
    gain_from_effective_gains,
    stable_gain_interval,
)
from hinfblocks.synthesis.models.sea.designs import effective_gains
from hinfblocks.synthesis.models.sea.model import (
    SeaParameters,
    characteristic_polynomial,
    closed_loop_responses,
)
from hinfblocks.synthesis.models.sea.paper import (
    TABLE1,
    TABLE1_GAMMA,
    implied_gain_verdict,
    implied_gains,
    table1_row,
)
from hinfblocks.synthesis.models.sea.plant import Z_SIGNALS, sea_generalized_plant, sea_loop_plant
from hinfblocks.synthesis.models.sea.plant_set import plant_from_record, plants_from_records
from hinfblocks.synthesis.systems.fixed_modes import movable_part
from hinfblocks.synthesis.systems.plant import lft_lower

PARAMS = SeaParameters()
KS = PARAMS.spring_stiffness
#: The gain printed in eq. (31) of the paper.
PAPER_GAIN = [7.4, -1779.3]
POINTS = np.array([0.5j, 3.0 + 10j, 31.4j, -2.0 + 80j, 200j])


def g1(s):
    return np.polyval(PARAMS.g1_numerator, s) / np.polyval(PARAMS.g1_denominator, s)


def we(s):
    return (s + 60) / (s + 0.3)


@pytest.mark.parametrize("balanced", [True, False])
@pytest.mark.parametrize("ratio", [0.1, 0.6, 1.0])
def test_open_loop_matches_eq_6(balanced, ratio):
    kd = ratio * KS
    plant = sea_generalized_plant(stiffness_ratio=ratio, balanced=balanced)
    for s in POINTS:
        G = plant.system.evaluate(s)
        rows = {name: G[plant.output_slice(name)] for name, _ in plant.outputs}
        w, u = plant.input_slice("w"), plant.input_slice("u")
        np.testing.assert_allclose(rows["e_tilde"][0, w], (KS - kd) * we(s), rtol=1e-9)
        np.testing.assert_allclose(rows["e_tilde"][0, u], -g1(s) * we(s), rtol=1e-9)
        np.testing.assert_allclose(rows["u_out"][0], [0, 1], atol=1e-12)
        np.testing.assert_allclose(rows["e_out"][0], [KS - kd, -g1(s)[()]], rtol=1e-9)
        np.testing.assert_allclose(rows["y"], [[-KS, g1(s)], [KS - kd, -g1(s)]], rtol=1e-9)


def test_closed_loop_matches_two_parameter_formulas():
    """lft_lower(plant, K) against T_wu, T_we of sea_model (a = K1 - K2, b = a Ks + K2 Kd)."""
    rng = np.random.default_rng(3)
    for _ in range(5):
        ratio = rng.uniform(0.05, 0.95)
        gain = [rng.uniform(-20, 20), rng.uniform(-1500, 0)]
        plant = sea_generalized_plant(stiffness_ratio=ratio)
        closed = lft_lower(plant, np.array([gain]))
        expected = closed_loop_responses(gain, ratio * KS, POINTS)
        for s, t_wu, t_we in zip(POINTS, expected["u"], expected["e"], strict=True):
            G = closed.system.evaluate(s)
            np.testing.assert_allclose(G[closed.output_slice("u_out")][0, 0], t_wu, rtol=1e-8)
            np.testing.assert_allclose(G[closed.output_slice("e_out")][0, 0], t_we, rtol=1e-8)
            np.testing.assert_allclose(G[closed.output_slice("e_tilde")][0, 0], we(s) * t_we,
                                       rtol=1e-8)


def test_realization_is_balanced():
    plant = sea_generalized_plant(stiffness_ratio=0.6)
    sys = plant.system
    wc = solve_continuous_lyapunov(sys.A, -sys.B @ sys.B.T)
    wo = solve_continuous_lyapunov(sys.A.T, -sys.C.T @ sys.C)
    np.testing.assert_allclose(wc, wo, atol=1e-9 * np.abs(wc).max())
    np.testing.assert_allclose(wc, np.diag(np.diag(wc)), atol=1e-9 * np.abs(wc).max())


def test_paper_gain_is_unstable_and_weight_pole_is_fixed():
    """K = [7.4, -1779.3] (eq. 31) puts the SEA loop poles at +0.385 ± 77.9j."""
    plant = sea_generalized_plant(stiffness_ratio=0.6)
    closed = lft_lower(plant, np.array([PAPER_GAIN]))
    poles = closed.system.poles()
    assert poles[0].real == pytest.approx(0.3846, abs=1e-3)
    assert abs(poles[0].imag) == pytest.approx(77.94, abs=1e-2)
    roots = np.roots(characteristic_polynomial(PAPER_GAIN))
    movable, _, fixed = movable_part(plant.A, plant.B("u"), plant.C("y"))
    np.testing.assert_allclose(fixed, [-0.3], atol=1e-9)
    moved = np.linalg.eigvals(movable.A + movable.B @ np.array([PAPER_GAIN]) @ movable.C)
    np.testing.assert_allclose(np.sort_complex(moved), np.sort_complex(roots), rtol=1e-8)
    loop = sea_loop_plant()
    moved_loop = np.linalg.eigvals(loop.A + loop.B("u") @ np.array([PAPER_GAIN]) @ loop.C("y"))
    np.testing.assert_allclose(np.sort_complex(moved_loop), np.sort_complex(roots), rtol=1e-8)


def test_z_signals_are_named_outputs():
    plant = sea_generalized_plant(desired_stiffness=0.03)
    assert [plant.size(name) for name in Z_SIGNALS] == [1, 1]
    assert plant.size("y") == 2 and plant.size("w") == 1 and plant.size("u") == 1


@pytest.mark.parametrize("kwargs, message", [
    ({}, "exactly one of stiffness_ratio"),
    ({"desired_stiffness": 0.03, "stiffness_ratio": 0.5}, "exactly one of stiffness_ratio"),
    ({"stiffness_ratio": -0.5}, "stiffness_ratio must be finite and >= 0"),
    ({"desired_stiffness": np.nan}, "desired_stiffness .* must be finite"),
    ({"stiffness_ratio": 0.5, "weight_denominator": (1.0, -1.0)}, "weight W_e must be stable"),
])
def test_bad_input(kwargs, message):
    with pytest.raises(ValueError, match=message):
        sea_generalized_plant(**kwargs)


def test_stable_gain_interval_is_the_routh_interval():
    # Routh on s^3 + d2 s^2 + (d1 - a n1) s + (d0 - a n0): stable iff d0 - a n0 > 0 and
    # d2 (d1 - a n1) > d0 - a n0, i.e. d0/n0 < a < (d2 d1 - d0) / (d2 n1 - n0) (n0, n1 < 0).
    (n1, n0), (_, d2, d1, d0) = PARAMS.g1_numerator, PARAMS.g1_denominator
    a_min, a_max = stable_gain_interval(PARAMS)
    assert a_min == pytest.approx(d0 / n0, rel=1e-12)
    assert a_max == pytest.approx((d2 * d1 - d0) / (d2 * n1 - n0), rel=1e-12)
    for a, stable in ((a_min + 1e-3, True), (a_min - 1e-3, False), (a_max - 1e-3, True),
                      (a_max + 1e-3, False)):
        roots = np.roots(characteristic_polynomial([a, 0.0], PARAMS))
        assert (roots.real.max() < 0) == stable, a


@pytest.mark.parametrize("gain, ratio", [(PAPER_GAIN, 0.6), ([3.0, -250.0], 0.2),
                                         ([-1.5, -1700.0], 1.2)])
def test_effective_gains_round_trip(gain, ratio):
    a, b = effective_gains(gain, ratio * KS)
    np.testing.assert_allclose(gain_from_effective_gains(a, b, ratio * KS), gain, rtol=1e-12)


def test_error_peak_against_a_dense_grid():
    peak = error_peak(PAPER_GAIN, 0.6 * KS)
    w = 2 * np.pi * np.linspace(12.0, 13.0, 200001)  # around the unstable pair at 12.4 Hz
    dense = np.abs(closed_loop_responses(PAPER_GAIN, 0.6 * KS, 1j * w)["e"])
    assert peak["peak_db"] == pytest.approx(20 * np.log10(dense.max()), abs=0.01)
    assert peak["frequency_hz"] == pytest.approx(w[np.argmax(dense)] / (2 * np.pi), abs=5e-3)


def test_table1_is_stored_once_and_its_row_fits_the_printed_gain():
    assert TABLE1_GAMMA == {ratio: row[0] for ratio, row in TABLE1.items()}
    assert problems_module.TABLE1_GAMMA is TABLE1_GAMMA
    row = table1_row(0.6)
    (fit,) = implied_gains(0.6, row["T_we_at_wl"], row["T_wu_at_wl"])
    gain = gain_from_effective_gains(fit["a"], fit["b"], 0.6 * KS)
    # The fit reproduces the printed band-edge magnitudes it was solved from.
    response = closed_loop_responses(gain, 0.6 * KS, np.array([2j * np.pi * 5.0]))
    assert abs(response["e"][0]) == pytest.approx(row["T_we_at_wl"], rel=1e-8)
    assert abs(response["u"][0]) == pytest.approx(row["T_wu_at_wl"], rel=1e-8)
    assert implied_gain_verdict([fit]) == "unstable" and implied_gain_verdict([]).startswith("no")
    with pytest.raises(ValueError, match="Table 1 has rows for"):
        table1_row(0.65)


def test_plant_records():
    assert plant_from_record(0, {"spring_factor": 0.5}) == PARAMS.scaled(0.5)
    explicit = plant_from_record(3, {"spring_stiffness": 1, "g1_numerator": [2],
                                     "g1_denominator": [1, 3]})
    assert explicit == SeaParameters(1.0, (2.0,), (1.0, 3.0))
    with pytest.raises(ValueError, match=r"plant 3: 'g1_denominator\[1\]' must be a number"):
        plant_from_record(3, {"spring_stiffness": 1, "g1_numerator": [2],
                              "g1_denominator": [1, "3"]})
    with pytest.raises(ValueError, match="expected a JSON list of plants; got dict"):
        plants_from_records({"spring_factor": 1})

"""The SEA generalized plant of eqs. (5)-(8) against the closed-form transfer functions."""

import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov

from hinfblocks.synthesis.models.sea.model import (
    SeaParameters,
    characteristic_polynomial,
    closed_loop_responses,
)
from hinfblocks.synthesis.models.sea.plant import Z_SIGNALS, sea_generalized_plant, sea_loop_plant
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

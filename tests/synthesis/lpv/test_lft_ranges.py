"""LFTs of LPV models with declared, non-symmetric ranges: normalized coordinates, raw values in.

The reference is the CasADi LPV model itself, evaluated at the raw values; the LFT formula is
written out here, with δ = (p − c)/h computed here from the declared bounds.
"""

from __future__ import annotations

import numpy as np
import pytest

from hinfblocks.synthesis.lpv.lft import affine_coefficients, affine_lft, descriptor_lft, lpv_to_lft
from hinfblocks.synthesis.lpv.linearize import LPVModel

#: Random models and raw parameter values per model: 12 x 25 = 300 examples checked.
MODELS, VALUES_PER_MODEL = 12, 25

#: Each evaluation solves I - S11 Δ (S11 = 0 for an affine LFT before reduction, condition
#: ~1 after): rounding ~1e-14 relative to entries of size up to ~30 here.
ROUNDING = 1e-11


def random_ranges(rng) -> dict[str, tuple[float, float]]:
    """Two parameters with non-symmetric ranges, neither containing 0 in its middle."""
    lower_p = rng.uniform(1.0, 10.0)
    lower_q = rng.uniform(-8.0, -2.0)
    return {"p": (lower_p, lower_p + rng.uniform(0.5, 20.0)),
            "q": (lower_q, lower_q + rng.uniform(0.1, 1.5))}


def random_affine_lpv(rng, ranges, n=3, m=2, k=2):
    G0 = rng.standard_normal((n + k, n + m))
    Gp = rng.standard_normal((n + k, 1)) @ rng.standard_normal((1, n + m))  # rank 1
    Gq = rng.standard_normal((n + k, 2)) @ rng.standard_normal((2, n + m))  # rank 2

    def matrices(values):
        G = G0 + values["p"] * Gp + values["q"] * Gq
        return G[:n, :n], G[:n, n:], G[n:, :n], G[n:, n:]

    return LPVModel.from_expressions(ranges, matrices), (G0, Gp, Gq)


def upper_lft(lft, delta):
    S11, S12, S21, S22 = lft.S11, lft.S12, lft.S21, lft.S22
    return S22 + S21 @ delta @ np.linalg.solve(np.eye(len(delta)) - S11 @ delta, S12)


@pytest.mark.parametrize("seed", range(MODELS))
def test_random_affine_lft_with_non_symmetric_ranges_matches_the_lpv(seed):
    rng = np.random.default_rng(seed)
    ranges = random_ranges(rng)
    lpv, (G0, Gp, Gq) = random_affine_lpv(rng, ranges)
    lft = lpv_to_lft(lpv)
    assert lft.repetitions == {"p": 1, "q": 2}
    center = {name: 0.5 * (lo + hi) for name, (lo, hi) in ranges.items()}
    half = {name: 0.5 * (hi - lo) for name, (lo, hi) in ranges.items()}
    # S22 is the model at the center of the box, not at p = 0.
    np.testing.assert_allclose(lft.S22, lpv.system_matrix(center), rtol=0, atol=ROUNDING)
    # The affine coefficients are the raw ones.
    G0_read, coefficients = affine_coefficients(lpv)
    np.testing.assert_allclose(G0_read, G0, atol=ROUNDING)
    np.testing.assert_allclose(coefficients["p"], Gp, atol=ROUNDING)
    np.testing.assert_allclose(coefficients["q"], Gq, atol=ROUNDING)
    for _ in range(VALUES_PER_MODEL):
        values = {name: rng.uniform(lo, hi) for name, (lo, hi) in ranges.items()}
        expected = lpv.system_matrix(values)
        np.testing.assert_allclose(lft.evaluate(values), expected, rtol=0, atol=ROUNDING)
        deltas = {name: (values[name] - center[name]) / half[name] for name in ranges}
        delta = np.diag([deltas[name] for name, k in lft.blocks for _ in range(k)])
        np.testing.assert_allclose(lft.delta(values), delta, atol=1e-15)
        assert np.all(np.abs(np.diag(delta)) <= 1)
        np.testing.assert_allclose(upper_lft(lft, delta), expected, rtol=0, atol=ROUNDING)


def test_the_range_ends_are_exact_and_outside_values_are_refused():
    lft = affine_lft([[1.0]], {"p": [[2.0]]}, {"p": (0.1, 0.7)})
    np.testing.assert_allclose(lft.delta({"p": 0.7}), [[1.0]])
    assert lft.evaluate(p=0.1).item() == pytest.approx(1.2)
    channel = lft.channel()
    grid = channel.grid(7)
    assert grid[0, 0] == 0.1 and grid[-1, 0] == 0.7  # no rounding past the declared ends
    with pytest.raises(ValueError,
                       match=r"parameter 'p' = 0\.8 is outside its range \[0\.1, 0\.7\]"):
        lft.evaluate(p=0.8)


def test_a_zero_width_parameter_is_a_constant_without_a_block():
    lft = affine_lft(np.eye(2), {"p": np.ones((2, 2)), "m": [[0.0, 3.0], [0.0, 0.0]]},
                     {"p": (2.0, 4.0), "m": (5.0, 5.0)})
    assert lft.repetitions == {"p": 1, "m": 0} and lft.delta_size == 1
    np.testing.assert_allclose(lft.evaluate(p=2.5, m=5.0),
                               np.eye(2) + 2.5 * np.ones((2, 2)) + [[0.0, 15.0], [0.0, 0.0]])
    with pytest.raises(ValueError, match=r"'m' = 4\.0 is outside its range \[5\.0, 5\.0\]"):
        lft.evaluate(p=2.5, m=4.0)


def test_rational_lft_is_inverted_at_the_center():
    """(2 + p)^-1 on p ∈ [1, 3] is built from N at the center p = 2; on [-3, -1] the center
    p = -2 is where N = 2 + p is singular, and the construction says so."""
    left = right = np.eye(1)
    lft = descriptor_lft((np.zeros((1, 1)), {}), left, (np.array([[2.0]]), {"p": [[1.0]]}),
                         right, {"p": (1.0, 3.0)})
    for p in (1.0, 1.7, 3.0):
        assert lft.evaluate(p=p).item() == pytest.approx(1.0 / (2.0 + p), rel=1e-12)
    with pytest.raises(ValueError, match="at the center of the parameter range"):
        descriptor_lft((np.zeros((1, 1)), {}), left, (np.array([[2.0]]), {"p": [[1.0]]}),
                       right, {"p": (-3.0, -1.0)})


def test_generalized_plant_keeps_the_declared_ranges():
    rng = np.random.default_rng(3)
    ranges = random_ranges(rng)
    lpv, _ = random_affine_lpv(rng, ranges)
    lft = lpv_to_lft(lpv)
    plant = lft.generalized_plant(3, inputs=[("w", 1), ("u", 1)], outputs=[("z", 1), ("y", 1)])
    assert plant.scheduling.ranges == ranges and plant.scheduling.repetitions == (1, 2)
    assert [n for n, _ in plant.inputs] == ["w_r", "w", "u"]
    assert [n for n, _ in plant.outputs] == ["z_r", "z", "y"]
    values = {"p": ranges["p"][1], "q": ranges["q"][0]}
    from hinfblocks.synthesis.systems.plant import lft_upper

    frozen = lft_upper(plant, plant.scheduling.delta(values))
    expected = lpv.evaluate(values)
    np.testing.assert_allclose(frozen.A, expected.A, atol=ROUNDING)
    np.testing.assert_allclose(frozen.system.D, expected.D, atol=ROUNDING)
    with pytest.raises(ValueError, match=r"the groups give 3 outputs and 2 inputs, but the LFT"):
        lft.generalized_plant(3, inputs=[("w", 1), ("u", 1)], outputs=[("z", 2), ("y", 1)])


def test_frozen_check_of_a_plant_with_a_constant_parameter():
    """ẋ = (m + p) x + w₁ + u with m = 1 declared constant: no block for m, and the default grid
    is the one-parameter grid (41 values of p, m = 1 throughout); u = -3 y closes it."""
    from hinfblocks.synthesis.lpv.verify import frozen_grid_check
    from hinfblocks.synthesis.systems.lti import StateSpace

    G0 = np.array([[0.0, 1.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0],
                   [1.0, 0.0, 1.0, 0.0]])
    E = np.zeros((4, 4))
    E[0, 0] = 1.0
    lft = affine_lft(G0, {"m": E, "p": E}, {"m": (1.0, 1.0), "p": (-1.0, 1.0)})
    plant = lft.generalized_plant(1, inputs=[("w", 2), ("u", 1)], outputs=[("z", 2), ("y", 1)])
    assert plant.scheduling.repetitions == (0, 1)
    check = frozen_grid_check(plant, StateSpace.static([[-3.0]]), gamma=10.0)
    assert check.parameters.shape == (41, 2) and np.all(check.parameters[:, 0] == 1.0)
    # The loop at p, written out: ẋ = a x + w₁ - 3 w₂ with a = m + p - 3, z = [x, -3 x - 3 w₂];
    # its gain on a dense frequency grid (0 included) is the H∞ norm to grid accuracy.
    omega = np.concatenate([[0.0], np.logspace(-3, 3, 1000)])
    for p, norm in zip(check.parameters[:, 1], check.norms, strict=True):
        x = 1.0 / (1j * omega - (p - 2.0))  # x per unit of (w₁ - 3 w₂)
        T = np.stack([np.stack([x, -3 * x], -1), np.stack([-3 * x, 9 * x - 3], -1)], -2)
        grid_peak = np.linalg.svd(T, compute_uv=False).max()
        assert grid_peak <= norm * (1 + 1e-9) and norm <= grid_peak * (1 + 1e-4)


@pytest.mark.parametrize("seed", range(4))
def test_a_raw_channel_is_normalized_into_the_same_plant(seed):
    """A random plant whose channel closes the raw Δ = diag(p I₁, q I₂), rewritten on δ: closing
    the raw Δ on the first and Δ(δ(p, q)) on the second gives the same matrices at 10 seeded
    raw values (40 examples over the seeds); the signal order is kept."""
    from hinfblocks.synthesis.lpv.lft import normalize_channel
    from hinfblocks.synthesis.systems.plant import GeneralizedPlant, lft_upper

    rng = np.random.default_rng(100 + seed)
    ranges = random_ranges(rng)
    n, k = 3, 3
    raw = GeneralizedPlant.from_blocks(
        rng.normal(size=(n, n)), B={"w": rng.normal(size=(n, 1)), "w_r": 0.2 * rng.normal(
            size=(n, k)), "u": rng.normal(size=(n, 1))},
        C={"z_r": 0.2 * rng.normal(size=(k, n)), "y": rng.normal(size=(1, n))},
        D={("z_r", "w_r"): 0.02 * rng.normal(size=(k, k)), ("y", "w"): [[1.0]]},
        inputs=[("w", 1), ("w_r", k), ("u", 1)], outputs=[("z_r", k), ("y", 1)])
    normalized = normalize_channel(raw, ranges, (1, 2))
    assert normalized.inputs == raw.inputs and normalized.scheduling.ranges == ranges
    for _ in range(10):
        values = {name: rng.uniform(lo, hi) for name, (lo, hi) in ranges.items()}
        expected = lft_upper(raw, np.diag([values["p"], values["q"], values["q"]])).system
        got = lft_upper(normalized, normalized.scheduling.delta(values)).system
        for name in ("A", "B", "C", "D"):
            np.testing.assert_allclose(getattr(got, name), getattr(expected, name),
                                       rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError, match=r"needs an output 'z_r' and an input 'w_r' of size 2"):
        normalize_channel(raw, ranges, (1, 1))


def test_a_zero_width_parameter_is_well_posed():
    """δ ≡ 0 for a parameter of zero width: I - DΔ = I whatever D (the exact one-parameter
    eigenvalue test must not flag D's eigenvalue 2)."""
    from hinfblocks.synthesis.lpv.scheduled import well_posedness
    from hinfblocks.synthesis.systems.scheduling import ParameterChannel

    result = well_posedness([[2.0]], ParameterChannel({"p": (3.0, 3.0)}, (1,)))
    assert result.well_posed and result.min_singular_value == pytest.approx(1.0)

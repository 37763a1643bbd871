"""The sampled tuner's transforms on their own: the ZOH + bilinear plant closed with a static
gain through AlgebraicFeedthrough is the discrete closed loop (frequency by frequency, pole by
pole), the structure's derivative, the warped band and the decay half-plane's z-disk."""

import numpy as np
import pytest

from hinfblocks.synthesis.structured import fixed_order, static_gain
from hinfblocks.synthesis.structured.sampled import (
    AlgebraicFeedthrough,
    BilinearController,
    Repeated,
)
from hinfblocks.synthesis.systems.bilinear import (
    disk_decay_abscissa,
    warped_band,
    zoh_bilinear_plant,
)
from hinfblocks.synthesis.systems.lti import StateSpace, zoh_discretization
from hinfblocks.synthesis.systems.plant import GeneralizedPlant, lft_lower

PERIOD = 0.2


def _plant(seed=3):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((3, 3)) - 2.0 * np.eye(3)
    B = rng.standard_normal((3, 3))
    C = rng.standard_normal((3, 3))
    D = np.zeros((3, 3))
    D[0, 0] = 0.3  # z <- w feedthrough; y <- u none
    return GeneralizedPlant(StateSpace(A, B, C, D), [("w", 1), ("u", 2)], [("z", 1), ("y", 2)])


def test_the_mapped_loop_closed_through_the_feedthrough_is_the_discrete_loop():
    plant, K = _plant(), np.array([[0.4, -0.3], [0.1, 0.2]])
    discrete = lft_lower(GeneralizedPlant(zoh_discretization(plant.system, PERIOD),
                                          plant.inputs, plant.outputs), K)
    mapped = zoh_bilinear_plant(plant, PERIOD)
    seen = AlgebraicFeedthrough(static_gain(2, 2), mapped.D("y", "u"))
    system = mapped.system
    D = system.D.copy()
    D[mapped.output_slice("y"), mapped.input_slice("u")] = 0.0
    stripped = GeneralizedPlant(StateSpace(system.A, system.B, system.C, D), mapped.inputs,
                                mapped.outputs)
    closed = lft_lower(stripped, seen.omega(K.ravel()))
    for omega in (0.0, 1.0, 7.0, 15.0):  # below Nyquist pi/T = 15.7 rad/s
        np.testing.assert_allclose(
            closed.system.evaluate(1j * np.tan(omega * PERIOD / 2)),
            discrete.system.evaluate(np.exp(1j * omega * PERIOD)), rtol=1e-10, atol=1e-12)
    z = np.sort_complex(discrete.system.poles())
    np.testing.assert_allclose(np.sort_complex((1 + closed.system.poles()) /
                                               (1 - closed.system.poles())), z, rtol=1e-9)


def test_the_feedthrough_structures_derivative_and_its_singular_point():
    seen = AlgebraicFeedthrough(static_gain(2, 2), [[0.5, 0.1], [-0.2, 0.3]])
    theta, step = np.array([0.4, -0.3, 0.1, 0.2]), 1e-6
    numeric = np.array([(seen.omega(theta + step * e) - seen.omega(theta - step * e)) /
                        (2 * step) for e in np.eye(4)])
    np.testing.assert_allclose(seen.omega_derivatives(theta), numeric, rtol=1e-7, atol=1e-9)
    scalar = AlgebraicFeedthrough(static_gain(1, 1), [[0.25]])
    with pytest.raises(np.linalg.LinAlgError, match="not well-posed at this θ"):
        scalar.omega([4.0])  # 1 - 4 · 0.25 = 0


def test_the_warped_band_and_its_refusal():
    lo, hi = warped_band((2.0, 5.0), PERIOD)
    assert (lo, hi) == pytest.approx((np.tan(0.2), np.tan(0.5)))
    assert warped_band((0.0, np.inf), PERIOD) == (0.0, np.inf)
    with pytest.raises(ValueError, match=r"omega T = 3\.2 >= pi\): sample faster than "
                                         r"5\.09296 Hz"):
        warped_band((0.0, 16.0), PERIOD)


def test_the_decay_half_plane_is_the_disk_of_diameter_minus_one_to_r():
    # Re s = -tanh(αT/2) maps to |z - c| = R, c = (r - 1)/2, R = (1 + r)/2: it holds |z| <= r
    # and touches it at z = r only
    rate = 1.5
    r, sigma = np.exp(-rate * PERIOD), disk_decay_abscissa(rate, PERIOD)
    s = -sigma + 1j * np.linspace(-50, 50, 2001)
    z = (1 + s) / (1 - s)
    np.testing.assert_allclose(np.abs(z - (r - 1) / 2), (1 + r) / 2, rtol=1e-12)
    circle = r * np.exp(1j * np.linspace(0, 2 * np.pi, 721))
    assert np.all(np.abs(circle - (r - 1) / 2) <= (1 + r) / 2 + 1e-12)


def test_a_discrete_controller_mapped_closes_the_mapped_loop_as_the_discrete_one():
    # a first-order discrete controller K_d on the ZOH plant, and K_c = K_d((1+s)/(1-s))
    # (BilinearController) on the mapped plant through its feedthrough: same response and
    # poles; the structure's derivative against central differences
    plant = _plant()
    structure = fixed_order(1, 2, 2)  # Ω = [D_K (2x2), C_K (2x1); B_K (1x2), A_K]: 9 entries
    theta = np.array([0.3, -0.2, 0.5, 0.1, 0.4, -0.6, 0.2, -0.1, 0.25])
    K_d = structure.controller(theta).with_sample_time(PERIOD)
    discrete = lft_lower(GeneralizedPlant(zoh_discretization(plant.system, PERIOD),
                                          plant.inputs, plant.outputs), K_d)
    mapped = zoh_bilinear_plant(plant, PERIOD)
    seen = AlgebraicFeedthrough(BilinearController(structure), mapped.D("y", "u"))
    system = mapped.system
    D = system.D.copy()
    D[mapped.output_slice("y"), mapped.input_slice("u")] = 0.0
    stripped = GeneralizedPlant(StateSpace(system.A, system.B, system.C, D), mapped.inputs,
                                mapped.outputs)
    closed = lft_lower(stripped, seen.controller(theta))
    for omega in (0.0, 2.0, 9.0):
        np.testing.assert_allclose(
            closed.system.evaluate(1j * np.tan(omega * PERIOD / 2)),
            discrete.system.evaluate(np.exp(1j * omega * PERIOD)), rtol=1e-9, atol=1e-12)
    poles = closed.system.poles()
    np.testing.assert_allclose(np.sort_complex((1 + poles) / (1 - poles)),
                               np.sort_complex(discrete.system.poles()), rtol=1e-9)
    step = 1e-6
    numeric = np.array([(seen.omega(theta + step * e) - seen.omega(theta - step * e)) /
                        (2 * step) for e in np.eye(theta.size)])
    np.testing.assert_allclose(seen.omega_derivatives(theta), numeric, rtol=1e-6, atol=1e-8)


def test_a_repeated_structure_ties_its_copies():
    base = fixed_order(1, 1, 1)
    twice = Repeated(base, 2)
    theta = np.array([1.0, 2.0, 3.0, 4.0])
    assert (twice.n_u, twice.n_y, twice.order, twice.n_params) == (2, 2, 2, 4)
    K = twice.controller(theta)
    np.testing.assert_array_equal(K.A, np.diag([4.0, 4.0]))
    np.testing.assert_array_equal(K.D, np.diag([1.0, 1.0]))
    np.testing.assert_array_equal(twice.omega_derivatives(theta).sum(axis=0).diagonal(),
                                  [1.0, 1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="copies must be a positive integer; got 0"):
        Repeated(base, 0)

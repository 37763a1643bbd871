"""The sampled tuner's transforms on their own: the ZOH + scaled bilinear plant
(s = (2/T)(z - 1)/(z + 1)) closed with a static gain through AlgebraicFeedthrough is the
discrete closed loop (frequency by frequency, pole by pole), the structure's derivative, the
warped band, the decay half-plane's z-disk, and the guards (a mode at Nyquist, an ill-posed
loop, wrong kinds)."""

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


def _warped(omega, period=PERIOD):
    """The scaled map's image of the unit-circle point e^{jωT}: ν = (2/T) tan(ωT/2)."""
    return 2.0 / period * np.tan(omega * period / 2)


def _z_of(s, period=PERIOD):
    """z = (1 + sT/2)/(1 - sT/2)."""
    return (1 + s * period / 2) / (1 - s * period / 2)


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
            closed.system.evaluate(1j * _warped(omega)),
            discrete.system.evaluate(np.exp(1j * omega * PERIOD)), rtol=1e-10, atol=1e-12)
    z = np.sort_complex(discrete.system.poles())
    np.testing.assert_allclose(np.sort_complex(_z_of(closed.system.poles())), z, rtol=1e-9)
    # the scaled map keeps the time scale: the open-loop poles are A's to first order in T
    fine = zoh_bilinear_plant(plant, 1e-4)
    np.testing.assert_allclose(np.sort_complex(fine.system.poles()),
                               np.sort_complex(np.linalg.eigvals(plant.A)), rtol=1e-6)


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
    assert (lo, hi) == pytest.approx((10 * np.tan(0.2), 10 * np.tan(0.5)))
    assert warped_band((0.0, np.inf), PERIOD) == (0.0, np.inf)
    with pytest.raises(ValueError, match=r"omega T = 3\.2 >= pi\): sample faster than "
                                         r"5\.09296 Hz"):
        warped_band((0.0, 16.0), PERIOD)


def test_the_decay_half_plane_is_the_disk_of_diameter_minus_one_to_r():
    # Re s = -(2/T) tanh(αT/2) maps to |z - c| = R, c = (r - 1)/2, R = (1 + r)/2: it holds
    # |z| <= r and touches it at z = r only
    rate = 1.5
    r, sigma = np.exp(-rate * PERIOD), disk_decay_abscissa(rate, PERIOD)
    assert sigma == pytest.approx(rate, rel=PERIOD ** 2)  # α + O(α³T²)
    s = -sigma + 1j * np.linspace(-500, 500, 2001)
    z = _z_of(s)
    np.testing.assert_allclose(np.abs(z - (r - 1) / 2), (1 + r) / 2, rtol=1e-12)
    circle = r * np.exp(1j * np.linspace(0, 2 * np.pi, 721))
    assert np.all(np.abs(circle - (r - 1) / 2) <= (1 + r) / 2 + 1e-12)


def test_a_discrete_controller_mapped_closes_the_mapped_loop_as_the_discrete_one():
    # a first-order discrete controller K_d on the ZOH plant, and K_c = K_d(z(s))
    # (BilinearController) on the mapped plant through its feedthrough: same response and
    # poles; the structure's derivative against central differences
    plant = _plant()
    structure = fixed_order(1, 2, 2)  # Ω = [D_K (2x2), C_K (2x1); B_K (1x2), A_K]: 9 entries
    theta = np.array([0.3, -0.2, 0.5, 0.1, 0.4, -0.6, 0.2, -0.1, 0.25])
    K_d = structure.controller(theta).with_sample_time(PERIOD)
    discrete = lft_lower(GeneralizedPlant(zoh_discretization(plant.system, PERIOD),
                                          plant.inputs, plant.outputs), K_d)
    mapped = zoh_bilinear_plant(plant, PERIOD)
    seen = AlgebraicFeedthrough(BilinearController(structure, PERIOD), mapped.D("y", "u"))
    system = mapped.system
    D = system.D.copy()
    D[mapped.output_slice("y"), mapped.input_slice("u")] = 0.0
    stripped = GeneralizedPlant(StateSpace(system.A, system.B, system.C, D), mapped.inputs,
                                mapped.outputs)
    closed = lft_lower(stripped, seen.controller(theta))
    for omega in (0.0, 2.0, 9.0):
        np.testing.assert_allclose(
            closed.system.evaluate(1j * _warped(omega)),
            discrete.system.evaluate(np.exp(1j * omega * PERIOD)), rtol=1e-9, atol=1e-12)
    poles = closed.system.poles()
    np.testing.assert_allclose(np.sort_complex(_z_of(poles)),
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
    with pytest.raises(TypeError, match="copies must be a positive integer; got str '2'"):
        Repeated(base, "2")


@pytest.mark.parametrize("make, match", [
    (lambda: AlgebraicFeedthrough("gain", [[0.0]]), "structure must be a ControllerStructure; "
                                                    "got str"),
    (lambda: BilinearController(fixed_order(1, 1, 1), 0.0), "period must be a positive finite"),
    (lambda: warped_band((0.0, 1.0), -1.0), "period must be a positive finite"),
    (lambda: disk_decay_abscissa(0.5, "0.1"), "period must be a number of seconds; got str"),
])
def test_wrong_kinds_and_values_are_refused_at_the_call(make, match):
    with pytest.raises((TypeError, ValueError), match=match) as caught:
        make()
    assert caught.type is (TypeError if "got str" in match else ValueError)


def test_a_mode_at_the_nyquist_frequency_is_named():
    # ω = 1 rad/s undamped sampled every π s: e^{±jπ} = -1, A_d = -I
    oscillator = GeneralizedPlant(StateSpace([[0.0, 1.0], [-1.0, 0.0]], [[0.0], [1.0]],
                                             [[1.0, 0.0]], [[0.0]]), [("u", 1)], [("y", 1)])
    with pytest.raises(ValueError, match=r"a mode at the Nyquist frequency pi/T = 1 rad/s of "
                                         r"the sample period T = 3\.14159 s \(eigenvalues "
                                         r"\[(1j, -1j|-1j, 1j)\]: e\^\(lambda T\) = -1"):
        zoh_bilinear_plant(oscillator, np.pi)


def test_an_ill_posed_loop_is_singular_whatever_its_scale():
    # I - Ω D = 1e-12 · I is perfectly conditioned (cond 1) yet singular relative to its
    # scale (σ_min / max(1, ‖·‖) = 1e-12 < ALGEBRAIC_LOOP_RTOL): refused
    seen = AlgebraicFeedthrough(static_gain(2, 2), np.eye(2))
    with pytest.raises(np.linalg.LinAlgError, match=r"not well-posed at this θ: I - Ω D is "
                                                    r"singular \(sigma_min / max\(1, norm\) = "
                                                    r"1e-12"):
        seen.omega([1.0 - 1e-12, 0.0, 0.0, 1.0 - 1e-12])
    controller = BilinearController(fixed_order(1, 1, 1), PERIOD)
    with pytest.raises(np.linalg.LinAlgError, match=r"pole at z = -1 \(sigma_min\(A_d \+ I\)"):
        controller.omega([0.0, 1.0, 1.0, -1.0 + 1e-13])

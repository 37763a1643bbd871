"""Controller structures θ ↦ Ω(θ): realizations, derivatives and the augmented plant.

Each property is checked on seeded random data; every example reaches its assertion.
"""

from __future__ import annotations

import numpy as np
import pytest

from hinfblocks.synthesis.structured.objective import LoopGoal, StructuredLoop
from hinfblocks.synthesis.structured.structures import (
    BlockDiagonal,
    LoopFeedthrough,
    Pid,
    augment,
    fixed_order,
    proportional_integral,
    static_gain,
)
from hinfblocks.synthesis.systems.lti import StateSpace
from hinfblocks.synthesis.systems.plant import GeneralizedPlant, lft_lower

#: Seeded random plants each property is checked on (all reach the assertions).
EXAMPLES = 4


def _plant(seed: int, n=4, nw=2, nu=2, nz=3, ny=2) -> dict:
    rng = np.random.default_rng(seed)
    return dict(A=rng.standard_normal((n, n)) - 3 * np.eye(n), B1=rng.standard_normal((n, nw)),
                B2=rng.standard_normal((n, nu)), C1=rng.standard_normal((nz, n)),
                C2=rng.standard_normal((ny, n)), D11=0.1 * rng.standard_normal((nz, nw)),
                D12=rng.standard_normal((nz, nu)), D21=rng.standard_normal((ny, nw)))


def _structures():
    return [static_gain(2, 2, ties=[[0, -1], [1, 0]]), fixed_order(2, 2, 2), Pid(2),
            Pid(2, tau=0.05), BlockDiagonal((static_gain(1, 1), Pid(1)))]


def _theta(structure, rng):
    theta = 0.1 * rng.standard_normal(structure.n_params)
    if isinstance(structure, Pid) and structure.tau is None:
        theta[-structure.channels:] = np.log(0.1)
    return theta


@pytest.mark.parametrize("seed", range(EXAMPLES))
def test_gradients_match_central_differences(seed):
    """The peak gradient against central differences of σ_max(T(jω*)) at the peak frequency
    ω* (the envelope theorem: the peak's derivative is that of σ_max at ω*; differencing the
    peak itself would difference the level set's 1e-7 tolerance), and the spectral abscissa's
    gradient against central differences of α."""
    rng = np.random.default_rng(100 + seed)
    checked = 0
    for structure in _structures():
        goal = LoopGoal(np.arange(3), np.arange(2), (0.0, 5.0))
        loop = StructuredLoop(_plant(seed), structure, [goal])
        theta = _theta(structure, rng)
        value, omega, grad = loop.goal_value(theta, goal)
        _, grad_alpha = loop.spectral_abscissa(theta)

        def sigma(t, loop=loop, structure=structure, goal=goal, omega=omega):
            system = loop.goal_system(t, goal)
            return float(np.linalg.norm(system.evaluate(1j * omega), 2))

        step = 1e-5
        for i in range(structure.n_params):
            e = np.zeros(structure.n_params)
            e[i] = step
            fd = (sigma(theta + e) - sigma(theta - e)) / (2 * step)
            fa = (loop.spectral_abscissa(theta + e, False)[0]
                  - loop.spectral_abscissa(theta - e, False)[0]) / (2 * step)
            # rounding of the resolvent near a slow pole: ~1e-11 * cond / step
            assert fd == pytest.approx(grad[i], rel=1e-5, abs=1e-5 * value)
            assert fa == pytest.approx(grad_alpha[i], rel=1e-4, abs=1e-7)
        checked += 1
    assert checked == len(_structures())


def test_pid_realization_is_the_filtered_pid_transfer_function():
    """K_i(jω) = kp + ki/(jω) + kd jω/(τ jω + 1) per channel, and nothing across channels."""
    structure = Pid(2)
    kp, ki, kd, tau = [1.5, -0.3], [2.0, 0.7], [0.4, -1.1], [0.02, 0.1]
    K = structure.controller(structure.theta_of_gains(kp, ki, kd, tau))
    omega = np.array([0.1, 1.0, 13.0, 400.0])
    response = K.frequency_response(omega)
    for c in range(2):
        s = 1j * omega
        expected = kp[c] + ki[c] / s + kd[c] * s / (tau[c] * s + 1)
        np.testing.assert_allclose(response[:, c, c], expected, rtol=1e-12)
        np.testing.assert_allclose(response[:, c, 1 - c], 0.0, atol=1e-12)


def test_ties_and_fixed_zeros():
    """Tied entries share one parameter, fixed ones stay zero; theta_of inverts omega."""
    structure = static_gain(2, 3, ties=[[0, -1, 1], [1, 0, -1]])
    Omega = structure.omega([2.0, -5.0])
    np.testing.assert_array_equal(Omega, [[2.0, 0.0, -5.0], [-5.0, 2.0, 0.0]])
    np.testing.assert_allclose(structure.theta_of(Omega), [2.0, -5.0])
    masked = static_gain(1, 2, free=[[False, True]])
    assert masked.n_params == 1 and masked.omega([3.0]).tolist() == [[0.0, 3.0]]


@pytest.mark.parametrize("seed", range(EXAMPLES))
def test_gain_on_the_augmented_plant_is_the_dynamic_controller(seed):
    """Ω(θ) on the augmented plant and lft_lower(P, K(θ)) give the same closed loop."""
    rng = np.random.default_rng(200 + seed)
    m = _plant(seed)
    for structure in (fixed_order(3, 2, 2), Pid(2, tau=0.05)):
        theta = _theta(structure, rng)
        loop = StructuredLoop(m, structure, [LoopGoal(np.arange(3), np.arange(2))])
        mine = loop.goal_system(theta, loop.goals[0])
        plant = GeneralizedPlant.from_blocks(
            m["A"], B={"w": m["B1"], "u": m["B2"]}, C={"z": m["C1"], "y": m["C2"]},
            D={("z", "w"): m["D11"], ("z", "u"): m["D12"], ("y", "w"): m["D21"]},
            inputs=[("w", 2), ("u", 2)], outputs=[("z", 3), ("y", 2)])
        reference = lft_lower(plant, structure.controller(theta)).system
        omega = np.geomspace(1e-2, 1e2, 7)
        np.testing.assert_allclose(mine.frequency_response(omega),
                                   reference.frequency_response(omega), rtol=1e-9, atol=1e-12)


def test_augment_without_states_is_the_plant():
    m = _plant(0)
    assert all(a is b for a, b in zip(augment(*m.values(), 0), m.values(), strict=True))


@pytest.mark.parametrize("make, message", [
    (lambda: static_gain(2, 2, free=[[True, False]]), "free must have shape"),
    (lambda: static_gain(1, 2, ties=[[0, 2]]), "number the parameters"),
    (lambda: fixed_order(-1, 1, 1), "non-negative integer"),
    (lambda: Pid(0), "positive integer"),
    (lambda: Pid(1, tau=-1.0), "positive time constants"),
    (lambda: static_gain(1, 1).omega([1.0, 2.0]), "needs 1 finite parameters"),
    (lambda: Pid(1).theta_of_gains(1, 1, 1), "give tau"),
])
def test_bad_structures_are_refused(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_a_static_structure_realizes_a_static_controller():
    K = static_gain(1, 2).controller([1.0, -2.0])
    assert isinstance(K, StateSpace) and K.n_states == 0
    np.testing.assert_array_equal(K.D, [[1.0, -2.0]])


def test_block_diagonal_places_each_part_and_keeps_them_apart():
    # u = [K y1; PID(y2)]: the static part's gain, the PID's realization on its own states,
    # and nothing between them (the parts' controllers, side by side, in frequency response).
    both = BlockDiagonal((static_gain(1, 2), Pid(1, tau=0.1)))
    theta = np.array([2.0, -3.0, 1.5, 0.7, 0.2])
    response = both.controller(theta).frequency_response([0.5, 5.0])
    first = both.parts[0].controller(theta[:2]).frequency_response([0.5, 5.0])
    second = both.parts[1].controller(theta[2:]).frequency_response([0.5, 5.0])
    np.testing.assert_allclose(response[:, :1, :2], first, rtol=1e-12)
    np.testing.assert_allclose(response[:, 1:, 2:], second, rtol=1e-12)
    np.testing.assert_array_equal(response[:, :1, 2:], 0.0)
    np.testing.assert_array_equal(response[:, 1:, :2], 0.0)
    with pytest.raises(TypeError, match="non-empty sequence of ControllerStructure"):
        BlockDiagonal(())


def test_a_cascade_seen_through_its_feedthrough():
    # u = [ω_d; τ] = [K y; PI(ẽ + ω_d)]: with D22 taking ω_d into the PI's input, Ω̃ is
    # (I - Ω D)^{-1} Ω. Its closed form on the PI row, central differences of its derivative,
    # and the refusal of a gain that feeds its own input.
    base = BlockDiagonal((static_gain(1, 2), proportional_integral(1)))
    D22 = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    seen = LoopFeedthrough(base, D22)
    theta = np.array([0.3, -2.0, 1.5, 4.0])
    Omega = seen.omega(theta)
    np.testing.assert_allclose(Omega[1, :2], 1.5 * np.array([0.3, -2.0]), rtol=1e-12)
    np.testing.assert_allclose(Omega[2, :3], [0.3, -2.0, 1.0], rtol=1e-12)  # ẋ_I = ẽ + ω_d
    step = 1e-6
    numeric = np.array([(seen.omega(theta + step * e) - seen.omega(theta - step * e)) / (2 * step)
                        for e in np.eye(4)])
    np.testing.assert_allclose(seen.omega_derivatives(theta), numeric, atol=1e-8)
    with pytest.raises(ValueError, match="closes an algebraic loop"):
        LoopFeedthrough(static_gain(1, 1), [[1.0]])
    with pytest.raises(TypeError, match="structure must be a ControllerStructure; got str"):
        LoopFeedthrough("gain", [[0.0]])


@pytest.mark.parametrize(("gains", "error", "message"), [
    (dict(kp=[1.0, 2.0, 3.0], ki=0.0, kd=0.0, tau=0.1), ValueError,
     r"kp must be 1 value or 2 \(one per channel\); got 3"),
    (dict(kp="big", ki=0.0, kd=0.0, tau=0.1), TypeError, r"kp must be a number or a sequence"),
    (dict(kp=1.0, ki=np.inf, kd=0.0, tau=0.1), ValueError, r"ki must be finite; got \[inf, inf\]"),
    (dict(kp=1.0, ki=0.0, kd=0.0, tau=[0.1, np.inf]), ValueError,
     r"tau must be positive and finite \(s\); got \[0\.1, inf\]"),
    (dict(kp=1.0, ki=0.0, kd=0.0, tau=0.0), ValueError, r"tau must be positive and finite"),
])
def test_bad_pid_gains_for_theta_are_named(gains, error, message):
    with pytest.raises(error, match=message):
        Pid(2).theta_of_gains(**gains)


def test_pid_theta_of_gains_round_trips_through_omega():
    # θ = [kp, ki, kd, log τ] per channel: Ω's D_K = kp + kd/τ, the closed form of the
    # realization k_p + k_i/s + k_d s/(τ s + 1) at s = ∞
    structure = Pid(2)
    theta = structure.theta_of_gains([1.0, 2.0], 0.5, [0.3, 0.0], [0.1, 0.2])
    np.testing.assert_allclose(np.exp(theta[-2:]), [0.1, 0.2])
    D = structure.omega(theta)[:2, :2]
    np.testing.assert_allclose(np.diag(D), [1.0 + 0.3 / 0.1, 2.0], rtol=1e-12)

"""The tracking plant with integral action: its loop against one built by hand, the integrator's
zero steady-state error, the roll-off weight's closed form, and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from hinfblocks.synthesis.lpv import (
    TrackingWeights,
    affine_lft,
    lft_synthesis,
    tracking_plant,
    with_integral_action,
)
from hinfblocks.synthesis.systems.lti import StateSpace
from hinfblocks.synthesis.systems.plant import lft_lower, lft_upper

#: The mass of the test plant, ẍ = μ u with μ = 1/m ∈ [0.5, 1] (m ∈ [1, 2] kg).
MU_RANGE = (0.5, 1.0)


def _mass_lft():
    """[A, B; C, D](μ) of ẍ = μ u, outputs position and rate."""
    return affine_lft([[0, 1, 0], [0, 0, 0], [1, 0, 0], [0, 1, 0]],
                      {"mu": [[0, 0, 0], [0, 0, 1], [0, 0, 0], [0, 0, 0]]}, {"mu": MU_RANGE})


@pytest.fixture(scope="module")
def design():
    weights = TrackingWeights(integral=2.0, error=1.0, effort=0.5, disturbance=1.0, noise=0.05,
                              state=[[0.0, 0.5]])
    plant = tracking_plant(_mass_lft(), 2, tracked=[0], weights=weights)
    return plant, lft_synthesis(plant, backoff=1.1)


def _hand_loop(mu: float, controller: StateSpace, acceleration: bool = False) -> StateSpace:
    """ẍ = μ (u + d) (or μ u + d), e = −x, u = K_e e: the loop written out by hand, d → e."""
    Ak, Bk, Ck, Dk = controller.A, controller.B, controller.C, controller.D
    n = Ak.shape[0]
    Cx = np.array([[-1.0, 0.0]])  # e = -x (reference 0)
    Bu = np.array([[0.0], [mu]])
    A = np.block([[np.array([[0, 1], [0, 0]]) + Bu @ Dk @ Cx, Bu @ Ck],
                  [Bk @ Cx, Ak]])
    B = np.vstack([np.array([[0.0], [1.0]]) if acceleration else Bu, np.zeros((n, 1))])
    C = np.hstack([Cx, np.zeros((1, n))])
    return StateSpace(A, B, C, np.zeros((1, 1)))


def _response(system: StateSpace, s: complex) -> np.ndarray:
    n = system.A.shape[0]
    return system.C @ np.linalg.solve(s * np.eye(n) - system.A, system.B) + system.D


def test_folded_controller_closes_the_same_loop_as_the_plant(design):
    """The error-input controller K [I/s; I] on the hand-written loop gives, at three frozen μ
    and four frequencies, the same d → e response as the tracking plant closed by K
    (the plant's second performance row is W_e·e, W_e = 1; its first input is W_d·d, W_d = 1)."""
    plant, result = design
    folded = with_integral_action(result.controller, 1)
    checked = 0
    for mu in (0.5, 0.75, 1.0):
        frozen_plant = lft_upper(plant, plant.scheduling.delta({"mu": mu}))
        closed = lft_lower(frozen_plant, result.controller.frozen({"mu": mu}))
        by_plant = closed.subsystem(["z"], ["w"])
        by_hand = _hand_loop(mu, folded.frozen({"mu": mu}))
        for omega in (0.0, 0.3, 2.0, 20.0):
            s = 1j * omega
            np.testing.assert_allclose(_response(by_plant, s)[1, 0], _response(by_hand, s)[0, 0],
                                       rtol=1e-8, atol=1e-12)
            checked += 1
    assert checked == 12


@pytest.mark.slow  # a second LFT synthesis (0.4 s)
def test_a_disturbance_input_enters_past_the_parameter():
    """``disturbance_input = [0; 1]``: d is an acceleration, the same at every μ."""
    weights = TrackingWeights(integral=2.0, effort=0.5, noise=0.05, state=[[0.0, 0.5]])
    plant = tracking_plant(_mass_lft(), 2, tracked=[0], weights=weights,
                           disturbance_input=[[0.0], [1.0]])
    result = lft_synthesis(plant, backoff=1.1)
    folded = with_integral_action(result.controller, 1)
    for mu in (0.5, 1.0):
        closed = lft_lower(lft_upper(plant, plant.scheduling.delta({"mu": mu})),
                           result.controller.frozen({"mu": mu}))
        by_hand = _hand_loop(mu, folded.frozen({"mu": mu}), acceleration=True)
        for omega in (0.3, 3.0):
            np.testing.assert_allclose(_response(closed.subsystem(["z"], ["w"]), 1j * omega)[1, 0],
                                       _response(by_hand, 1j * omega)[0, 0], rtol=1e-8)
    with pytest.raises(ValueError, match="disturbance_input must be finite with 2 rows"):
        tracking_plant(_mass_lft(), 2, tracked=[0], weights=weights, disturbance_input=[[1.0]])


def test_integral_action_removes_the_steady_error(design):
    """A constant input disturbance leaves no error: the d → e gain at s = 0 is zero."""
    _, result = design
    folded = with_integral_action(result.controller, 1)
    for mu in (0.5, 1.0):
        loop = _hand_loop(mu, folded.frozen({"mu": mu}))
        assert np.all(np.linalg.eigvals(loop.A).real < 0)
        assert abs(_response(loop, 0.0)[0, 0]) < 1e-9
        assert abs(_response(loop, 0.1j)[0, 0]) > 1e-4  # but not identically zero


def test_design_is_verified_below_its_level(design):
    plant, result = design
    assert result.certified and result.verified_value <= result.design_level
    assert plant.n_states == 3 and plant.size("y") == 2 and plant.size("z") == 4


def test_roll_off_weight_has_its_closed_form():
    """W_u(jω) = ρ (jω + ω_u) / (ε jω + ω_u), read from the plant's u → z_u channel with the
    model's states left out (A = 0 and u enters z_u only through W_u)."""
    rho, omega_u, ratio = 0.3, 4.0, 8.0
    weights = TrackingWeights(effort=rho, roll_off_frequency=omega_u, roll_off_ratio=ratio)
    plant = tracking_plant(_mass_lft(), 2, tracked=[0], weights=weights)
    frozen = lft_upper(plant, plant.scheduling.delta({"mu": 0.75}))
    effort = frozen.subsystem(["z"], ["u"])
    eps = 1 / ratio
    for omega in (0.1, 1.0, 30.0, 300.0):
        s = 1j * omega
        expected = rho * (s + omega_u) / (eps * s + omega_u)
        np.testing.assert_allclose(_response(effort, s)[-1, 0], expected, rtol=1e-12)


def test_folding_a_static_lti_controller():
    """K = [k_i, k_p] on [η, e] becomes k_p + k_i / s."""
    folded = with_integral_action(StateSpace.static(np.array([[2.0, 3.0]])), 1)
    np.testing.assert_allclose(_response(folded, 0.5j)[0, 0], 3.0 + 2.0 / 0.5j)


def test_bad_input_is_refused():
    lft = _mass_lft()
    with pytest.raises(ValueError, match="tracked must be distinct indices of the model's 2"):
        tracking_plant(lft, 2, tracked=[2], weights=TrackingWeights())
    with pytest.raises(ValueError, match="the integral weight must be a positive number"):
        tracking_plant(lft, 2, tracked=[0], weights=TrackingWeights(integral=-1.0))
    with pytest.raises(ValueError, match="the state weight must be finite with 2 columns"):
        tracking_plant(lft, 2, tracked=[0], weights=TrackingWeights(state=[[1.0]]))
    with pytest.raises(TypeError, match="lft must be a ParameterLFT; got dict"):
        tracking_plant({}, 2, tracked=[0], weights=TrackingWeights())
    with pytest.raises(ValueError, match="roll_off_ratio must be > 1; got 0.5"):
        TrackingWeights(roll_off_frequency=1.0, roll_off_ratio=0.5)
    with pytest.raises(ValueError, match="roll_off_frequency must be a positive frequency"):
        TrackingWeights(roll_off_frequency=0.0)
    with pytest.raises(ValueError, match=r"measures 2·1 signals \[η, e\]; this one measures 3"):
        with_integral_action(StateSpace.static(np.ones((1, 3))), 1)
    with pytest.raises(TypeError, match="ScheduledController or a StateSpace; got list"):
        with_integral_action([[1.0]], 1)
    with pytest.raises(TypeError, match="n_integrated must be an integer; got 1.5"):
        with_integral_action(StateSpace.static(np.ones((1, 2))), 1.5)
    with pytest.raises(ValueError, match=r"0 < n_states < 3; got 3"):
        tracking_plant(lft, 3, tracked=[0], weights=TrackingWeights())
    with pytest.raises(TypeError, match=r"tracked must be integer indices .*; got \[0.7\]"):
        tracking_plant(lft, 2, tracked=[0.7], weights=TrackingWeights())
    with pytest.raises(TypeError, match="the integral weight must be a number or a sequence"):
        TrackingWeights(integral="a")
    with pytest.raises(TypeError, match="roll_off_frequency must be a number"):
        TrackingWeights(roll_off_frequency="x")

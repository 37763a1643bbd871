"""The arm experiment diagram: Drake against SciPy solve_ivp of the same equations; metrics."""

from __future__ import annotations

import numpy as np
import pytest

from hinfblocks.diagrams.arm_loop import ArmManoeuvre, simulate_arm, sweep_manoeuvre
from hinfblocks.diagrams.arm_metrics import joint_metrics
from hinfblocks.synthesis.models.arm.simulation import simulate_loop


@pytest.fixture(scope="module")
def design(arm_designs):
    """The arm's scheduled design (the session's shared one)."""
    return arm_designs.scheduled


def scipy_run(controller, manoeuvre, t_eval):
    """The same loop integrated by SciPy: arm eq. (1) and u = F_l(K, r)(θ_d − θ)."""
    run = simulate_loop(controller, lambda t: [manoeuvre.joint1(t), manoeuvre.joint2(t)],
                        manoeuvre.switch_times(), manoeuvre.duration, manoeuvre.initial_state,
                        t_eval=t_eval, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(run.time, t_eval)
    return run.arm_state[:, :2]


def test_drake_loop_matches_solve_ivp(design):
    manoeuvre = ArmManoeuvre(duration=6.0)
    run = simulate_arm(design.controller, manoeuvre, accuracy=1e-8)
    t = np.array([0.5, 1.9, 3.5, 4.2, 5.9])
    reference = scipy_run(design.controller, manoeuvre, t)
    drake = np.column_stack([np.interp(t, run.time, run.angles[:, j]) for j in range(2)])
    # Linear interpolation between integrator steps (~10 ms apart here) dominates the error.
    np.testing.assert_allclose(drake, reference, atol=2e-4)


def test_paper_manoeuvre_keeps_r_near_one_and_sweep_covers_the_range(design):
    paper = ArmManoeuvre()
    t = np.linspace(0, paper.duration, 4001)
    r_ref = np.cos(paper.joint2(t) - paper.joint1(t))
    assert r_ref.min() == pytest.approx(np.cos(0.5), abs=1e-6)
    run = simulate_arm(design.controller, paper)
    assert run.r.min() > 0.87 and run.r.max() <= 1.0
    sweep = simulate_arm(design.controller, sweep_manoeuvre())
    assert sweep.r.min() < -0.99 and sweep.r.max() > 0.99
    assert run.joints[0].steps == 3 and run.joints[1].steps == 0
    assert np.isfinite(run.joints[0].rms_error) and run.joints[0].max_abs_torque > 0


def test_lti_controller_runs_through_a_linear_system(arm_designs):
    """The robust LTI controller: a LinearSystem in the loop, against SciPy at a few instants."""
    controller = arm_designs.robust.controller
    manoeuvre = ArmManoeuvre(duration=4.0)
    run = simulate_arm(controller, manoeuvre, accuracy=1e-8)
    assert run.controller_kind == "lti"
    t = np.array([0.7, 2.2, 3.9])
    reference = scipy_run(controller, manoeuvre, t)
    drake = np.column_stack([np.interp(t, run.time, run.angles[:, j]) for j in range(2)])
    np.testing.assert_allclose(drake, reference, atol=2e-4)


def test_scipy_loop_matches_the_exact_linear_solution(arm_designs):
    """With b = 0 the arm is two double integrators θ̈ = diag(1/a, 1/c) τ, so with an LTI
    controller and piecewise-constant references the loop has a closed-form solution (a matrix
    exponential per piece); the velocity terms vanish too, so both settings must give it."""
    from scipy.linalg import expm

    from hinfblocks.synthesis.models.arm.model import ArmParameters

    params = ArmParameters(b=0.0)
    K = arm_designs.robust.controller
    manoeuvre = ArmManoeuvre(duration=6.0, joint2_amplitude=0.0)
    Bu = np.vstack([np.zeros((2, 2)), np.diag([1 / params.a, 1 / params.c])])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 4))]])
    C = np.hstack([np.eye(2), np.zeros((2, 2))])
    # State [x; x_K], input θ_d: u = C_K x_K + D_K (θ_d − C x).
    Acl = np.block([[A - Bu @ K.D @ C, Bu @ K.C], [-K.B @ C, K.A]])
    Bcl = np.vstack([Bu @ K.D, K.B])
    M = np.block([[Acl, Bcl], [np.zeros((2, Acl.shape[0] + 2))]])
    t = np.array([0.7, 2.2, 3.9, 5.5])
    state = np.concatenate([manoeuvre.initial_state, np.zeros(K.n_states)])
    edges, exact, now = [0.0, *manoeuvre.switch_times()], [], 0.0
    for ti in t:
        for edge in [e for e in edges if now < e < ti]:
            level = [manoeuvre.joint1(now), manoeuvre.joint2(now)]
            state = (expm(M * (edge - now)) @ np.concatenate([state, level]))[:-2]
            now = edge
        level = [manoeuvre.joint1(now), manoeuvre.joint2(now)]
        state = (expm(M * (ti - now)) @ np.concatenate([state, level]))[:-2]
        now = ti
        exact.append(state[:2])
    for velocity_terms in (True, False):
        run = simulate_loop(K, lambda s: [manoeuvre.joint1(s), manoeuvre.joint2(s)],
                            manoeuvre.switch_times(), manoeuvre.duration,
                            manoeuvre.initial_state, params, velocity_terms, t_eval=t)
        np.testing.assert_allclose(run.arm_state[:, :2], exact, atol=1e-6)


def test_metrics_of_a_first_order_step():
    tau = 0.5
    t = np.linspace(0, 10, 20001)
    reference = np.where(t >= 2.0, 1.0, 0.0)
    angle = np.where(t >= 2.0, 1 - np.exp(-(t - 2.0) / tau), 0.0)
    m = joint_metrics(t, reference, angle, np.sin(t), [2.0])
    assert m.rise_time_s == pytest.approx(tau * np.log(9), rel=1e-4)
    assert m.overshoot_percent == pytest.approx(0.0, abs=1e-9)
    # The trapezoid across the jump at t = 2 adds half a sample of unit error (5e-4 relative).
    assert m.rms_error == pytest.approx(np.sqrt(tau / 2 * (1 - np.exp(-16)) / 10), rel=1e-3)
    assert m.max_abs_torque == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("kwargs, message", [
    (dict(duration=-1.0), "duration and joint-1 frequency must be positive"),
    (dict(initial_state=(0.0, 0.0)), "initial_state must be 4 finite numbers"),
    (dict(joint2_amplitude=np.nan), "must be finite"),
])
def test_bad_manoeuvre(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ArmManoeuvre(**kwargs)

"""The arm experiment diagram: Drake against SciPy solve_ivp of the same equations; metrics."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hinfblocks.diagrams.arm_loop import ArmManoeuvre, simulate_arm, sweep_manoeuvre
from hinfblocks.diagrams.arm_metrics import joint_metrics
from hinfblocks.synthesis.arm_model import ArmParameters, arm_dynamics, scheduling_parameter
from hinfblocks.synthesis.arm_plant import arm_generalized_plant
from hinfblocks.synthesis.hinf_lmi import hinf_lmi_synthesis
from hinfblocks.synthesis.lft_synthesis import lft_synthesis


@pytest.fixture(scope="module")
def design():
    return lft_synthesis(arm_generalized_plant(), (2,), backoff=1.1)


def scipy_run(controller, manoeuvre, t_eval):
    """The same loop written out by hand: arm eq. (1) and u = F_l(K, r)(θ_d − θ)."""
    params = ArmParameters()
    n = controller.n_states
    switches = list(manoeuvre.switch_times())

    def rhs(t, state):
        x, xk = state[:4], state[4:]
        theta_d = np.array([manoeuvre.joint1(t), manoeuvre.joint2(t)])
        y = theta_d - x[:2]
        K = controller.frozen(scheduling_parameter(x[0], x[1]))
        u = K.C @ xk + K.D @ y
        return np.concatenate([arm_dynamics(x, u, params), K.A @ xk + K.B @ y])

    state = np.concatenate([manoeuvre.initial_state, np.zeros(n)])
    edges = [0.0] + switches + [manoeuvre.duration]
    out = []
    for start, end in zip(edges[:-1], edges[1:], strict=True):
        mask = (t_eval >= start) & (t_eval <= end)
        # Integrate piece by piece so the solver never steps across a reference jump.
        sol = solve_ivp(rhs, (start, end), state, t_eval=t_eval[mask], rtol=1e-10, atol=1e-10,
                        method="DOP853", first_step=1e-4)
        out.append(sol.y[:2].T)
        state = solve_ivp(rhs, (start, end), state, rtol=1e-10, atol=1e-10,
                          method="DOP853").y[:, -1]
    return np.vstack(out)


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


def test_lti_controller_runs_through_a_linear_system():
    """A constant-scaled LTI design at (about) the scaling the robust search finds."""
    robust = hinf_lmi_synthesis(arm_generalized_plant(), scaled=("z_r", "w_r"),
                                scaling=np.diag([0.0857, 0.292]), backoff=1.1)
    run = simulate_arm(robust.controller, ArmManoeuvre(duration=4.0))
    assert run.controller_kind == "lti"
    assert np.all(np.isfinite(run.angles))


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

"""Minimum-jerk manoeuvres (closed forms), settling times, the minimum move time, and the
controller comparison on the MultibodyPlant with computed torque matched in peak torque."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hinfblocks.diagrams import (
    ArmManoeuvre,
    ComputedTorque,
    compare_arm_controllers,
    joint_metrics,
    matched_computed_torque,
    minimum_jerk_manoeuvre,
    workspace_manoeuvre,
)
from hinfblocks.synthesis.models.arm.bounds import minimum_move_time
from hinfblocks.synthesis.models.arm.model import ArmParameters, mass_matrix_coefficients


def test_minimum_jerk_moves_have_their_closed_form():
    """1 rad in 2 s from rest to rest: θ(1 s) halfway, peak rate 15/8 Δ/T at mid-move,
    peak acceleration 10/√3 / T² rad/s²; the rate is the derivative of the angle."""
    m = minimum_jerk_manoeuvre(ArmManoeuvre(), move_time=2.0)
    t0 = 4.0  # the move 1 → 0 rad
    assert float(m.joint1(t0)) == 1.0 and float(m.joint1(t0 + 2.0)) == 0.0
    assert float(m.joint1(t0 + 1.0)) == pytest.approx(0.5, abs=1e-15)
    assert float(m.joint1_rate(t0 + 1.0)) == pytest.approx(-15 / 8 / 2.0, rel=1e-14)
    t = np.linspace(t0, t0 + 2.0, 20001)
    rate = m.joint1_rate(t)
    np.testing.assert_allclose(np.gradient(m.joint1(t), t)[1:-1], rate[1:-1], atol=1e-7)
    accel = np.gradient(rate, t)
    assert np.abs(accel).max() == pytest.approx(10 / np.sqrt(3) / 4, rel=1e-4)
    assert float(m.joint1_rate(t0 + 2.5)) == 0.0 and float(m.joint1_rate(t0)) == 0.0


def test_the_trajectory_follows_the_references_and_never_jumps():
    """Hermite knots (10 ms apart, closer for fast moves, and at every move's ends) with exact
    slopes: within 1e-9 rad of the closed forms, and no
    knot takes the next level early (a switch exactly on a knot, f = 1.25 Hz, included)."""
    for m in (workspace_manoeuvre(duration=8.0),
              ArmManoeuvre(joint1_frequency_hz=1.25, joint1_move_time=0.3, duration=3.0)):
        trajectory = m.trajectory()
        t = np.linspace(0.0, m.duration, 4001)
        values = np.array([trajectory.value(ti).ravel() for ti in t])
        np.testing.assert_allclose(values[:, 0], m.joint1(t), atol=1e-9)
        np.testing.assert_allclose(values[:, 1], m.joint2(t), atol=1e-9)
        step = 2 * m.joint1_amplitude
        assert np.abs(np.diff(values[:, 0])).max() < 0.05 * step


def test_move_time_is_checked():
    with pytest.raises(ValueError, match=r"joint1_move_time must be in \[0, 4\] s"):
        ArmManoeuvre(joint1_move_time=4.5)
    with pytest.raises(TypeError, match="joint1_move_time must be a number of seconds; got 'a'"):
        ArmManoeuvre(joint1_move_time="a")
    assert ArmManoeuvre(joint1_frequency_hz=0.5 / 0.22, joint1_move_time=0.22).joint1_move_time


def test_settling_time_of_a_first_order_step():
    """θ = 1 − e^{−t/τ} after a step at t = 1 s: 2% settling at τ ln 50."""
    tau = 0.3
    t = np.linspace(0.0, 4.0, 40001)
    reference = np.where(t >= 1.0, 1.0, 0.0)
    angle = np.where(t >= 1.0, 1.0 - np.exp(-(t - 1.0) / tau), 0.0)
    metrics = joint_metrics(t, reference, angle, np.zeros_like(t), [1.0])
    assert metrics.settling_time_s == pytest.approx(tau * np.log(50), abs=2e-4)
    slow = joint_metrics(t, reference, np.where(t >= 1.0, 1.0 - np.exp(-(t - 1.0) / 2.0), 0.0),
                         np.zeros_like(t), [1.0])
    assert np.isnan(slow.settling_time_s)  # still 22% short at the end of the window


def test_minimum_move_time_is_the_bang_bang_time():
    p = ArmParameters()
    alpha = 15.0 * (p.c + p.b) / (p.a * p.c - p.b**2)
    bound = minimum_move_time(1.0, 15.0, *mass_matrix_coefficients(p))
    assert bound["max_acceleration"] == pytest.approx(alpha, rel=1e-12)
    assert bound["time_s"] == pytest.approx(2 * np.sqrt(1.0 / alpha), rel=1e-12)
    # the bang-bang move covers exactly the step: α (T/2)²
    assert alpha * (bound["time_s"] / 2) ** 2 == pytest.approx(1.0, rel=1e-12)
    M0, M1 = mass_matrix_coefficients(p)
    with pytest.raises(ValueError, match="joint must be an index below 2; got 5"):
        minimum_move_time(1.0, 15.0, M0, M1, joint=5)
    with pytest.raises(TypeError, match="step must be a number; got 'a'"):
        minimum_move_time("a", 15.0, M0, M1)
    with pytest.raises(ValueError, match="M0 and M1 must be square matrices of one size"):
        minimum_move_time(1.0, 15.0, M0, np.ones(3))


@pytest.fixture(scope="module")
def short():
    return minimum_jerk_manoeuvre(ArmManoeuvre(duration=3.0), move_time=2.0)


def test_comparison_rows_are_the_runs(short):
    """Two computed-torque gains on one manoeuvre: one row each, their fields those of the
    runs, the stiffer one asking for more torque."""
    controllers = {"soft": ComputedTorque(4.0), "stiff": ComputedTorque(8.0)}
    rows = compare_arm_controllers(None, controllers, [short], torque_limits=50.0)
    assert [(r.controller, r.manoeuvre) for r in rows] == [("soft", "paper-smooth"),
                                                          ("stiff", "paper-smooth")]
    for row in rows:
        assert row.rms_error == tuple(j.rms_error for j in row.run.joints)
        assert row.peak_torque == max(j.max_abs_torque for j in row.run.joints)
        assert row.saturated_fraction == 0.0 and not row.scheduling_left_range
        assert set(row.to_dict()) >= {"controller", "rms_error_rad", "max_abs_torque_Nm", "run"}
    with pytest.raises(ValueError, match="controllers must name at least one controller"):
        compare_arm_controllers(None, {}, [short])


@pytest.mark.slow  # a bisection of about ten runs
def test_matched_computed_torque_reaches_the_peak(short):
    # from rest, off the reference's joint-2 rate: the peak grows with ω (from the start)
    short = dataclasses.replace(short, initial_state=(0.5, 0.5, 0.0, 0.0))
    target = 12.0
    controller = matched_computed_torque(None, short, target, torque_limits=50.0)
    row = compare_arm_controllers(None, {"ct": controller}, [short], torque_limits=50.0)[0]
    assert row.peak_torque == pytest.approx(target, rel=0.011)
    with pytest.raises(ValueError, match=r"computed torque cannot reach a peak of 1000 N·m"):
        matched_computed_torque(None, short, 1000.0, torque_limits=2000.0)
    with pytest.raises(RuntimeError, match="no computed-torque gain matched a peak of 12 N·m"):
        matched_computed_torque(None, short, target, rtol=1e-9, max_iterations=2,
                                torque_limits=50.0)
    with pytest.raises(ValueError, match="peak_torque must be a positive torque"):
        matched_computed_torque(None, short, -1.0)

"""``examples/tune_cascade.py``: both loops of the cascade tuned in one call, then a Drake chirp
simulation of the tuned loop against the linear prediction."""

from __future__ import annotations

import runpy
from pathlib import Path

import control
import numpy as np
import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "tune_cascade.py"


@pytest.mark.slow
def test_the_cascade_meets_its_goals_and_the_chirp_matches_the_linear_loop():
    run = runpy.run_path(str(EXAMPLE))
    result = run["tune"](run["loop"], ["torque_controller", "speed_controller"], run["goals"])
    assert all(check.met for check in result.checks)
    by_goal = {check.goal: check for check in result.checks}
    assert by_goal["speed-loop sensitivity"].achieved <= 2.0 * (1 + 1e-7)
    assert by_goal["motor torque"].achieved <= run["TORQUE_LIMIT"] * (1 + 1e-7)
    # the motor-torque channel of the tuned loop, re-linearized: its peak on a dense grid and
    # at infinite frequency (the feedthrough). python-control's linfnorm is not used: on an
    # earlier design of this loop it returned the feedthrough 0.0873 where the response at
    # 246 rad/s was 0.09999.
    context = run["loop"].CreateDefaultContext()
    result.apply(context)
    closed = run["linearize_between"](
        run["loop"], context, [run["resolve_point"](run["loop"], "handle_angle", True)],
        [run["resolve_point"](run["loop"], "motor_torque", False)])
    torque = closed.subsystem(["z_motor_torque"], ["w_handle_angle"])
    omega = np.geomspace(1e-2, 1e5, 40000)
    response = control.ss(torque.A, torque.B, torque.C, torque.D)(1j * omega)
    grid_peak = max(np.abs(np.asarray(response).ravel()).max(), abs(float(torque.D[0, 0])))
    assert grid_peak <= by_goal["motor torque"].achieved
    assert grid_peak == pytest.approx(by_goal["motor torque"].achieved, rel=1e-6)
    # the Drake simulation of a copy of the loop with the tuned values, on the 10 s chirp
    times, error, motor_torque = run["chirp"](result)
    predicted = run["linear_prediction"](run["loop"], result, times)
    assert np.abs(error - predicted).max() <= 1e-6  # N·m
    assert abs(np.abs(error).max() - np.abs(predicted).max()) <= 1e-6
    assert np.abs(motor_torque).max() <= run["TORQUE_LIMIT"]

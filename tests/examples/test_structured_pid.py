"""``examples/structured_pid.py`` runs and its numbers hold against independent computations:
python-control's closed-loop H∞ norm, and each channel's PID formula at a few frequencies."""

from __future__ import annotations

import runpy
from pathlib import Path

import numpy as np
import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "structured_pid.py"


@pytest.mark.slow
def test_the_example_tunes_a_verified_decentralized_pid(capsys):
    run = runpy.run_path(str(EXAMPLE), run_name="__main__")
    assert "python-control" in capsys.readouterr().out
    pid, diagonal = run["pid"], run["diagonal"]
    assert pid.certified and pid.stable
    # python-control's own interconnection and norm (slycot's ab13dd), to 1e-6 relative
    np.testing.assert_allclose(run["closed_loop_norm"], pid.verified_value, rtol=1e-6)
    # the controller is diagonal and each channel is kp + ki/s + kd s/(tau s + 1)
    kp, ki, kd, log_tau = np.split(pid.theta, 4)
    omega = np.array([0.1, 1.0, 10.0])
    response = pid.controller.frequency_response(omega)
    s = 1j * omega[:, None]
    formula = kp + ki / s + kd * s / (np.exp(log_tau) * s + 1)
    np.testing.assert_allclose(np.diagonal(response, axis1=1, axis2=2), formula, rtol=1e-9)
    np.testing.assert_allclose(response[:, 0, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(response[:, 1, 0], 0.0, atol=1e-12)
    # dynamics buy an order of magnitude over a diagonal static gain on these resonances
    assert pid.verified_value < diagonal.verified_value / 10

"""``examples/sof_python_control.py`` runs and its numbers hold, each against an independent
computation: the closed-loop H∞ norm by python-control, the open-loop peak in closed form,
the Drake simulation against the closed loop's matrix exponential."""

from __future__ import annotations

import runpy
from pathlib import Path

import numpy as np

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sof_python_control.py"


def test_the_example_designs_checks_and_simulates(capsys):
    run = runpy.run_path(str(EXAMPLE), run_name="__main__")
    printed = capsys.readouterr().out
    assert "closed loop" in printed and "Drake x(5 s)" in printed
    design, zeta, w0 = run["design"], run["ZETA"], run["W0"]
    assert design.certified and design.stable
    # the reported norm is python-control's (slycot's ab13dd), to 1e-6 relative
    np.testing.assert_allclose(run["closed_loop_norm"], design.verified_value, rtol=1e-6)
    # |x/w| peaks at 1/(2 zeta w0^2 sqrt(1 - zeta^2)) for a lightly damped oscillator
    expected_open = 1.0 / (2 * zeta * w0**2 * np.sqrt(1 - zeta**2))
    np.testing.assert_allclose(run["open_loop_norm"], expected_open, rtol=1e-6)
    # the damping cuts the resonance by more than a factor 10
    assert design.verified_value < expected_open / 10
    # Drake's simulation (error-controlled to 1e-10) against expm of the closed loop
    np.testing.assert_allclose(run["x_drake"], run["x_exact"], rtol=0, atol=1e-7)
    assert np.linalg.norm(run["x_exact"]) < 0.05  # released from 1 m, damped within 5 s

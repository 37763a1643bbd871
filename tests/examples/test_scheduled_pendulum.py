"""``examples/scheduled_pendulum.py`` runs as a script and its numbers hold: the frozen check over
the declared g/l ∈ [10, 30] 1/s² (raw units) passes, and Drake's simulations regulate θ."""

from __future__ import annotations

import runpy
from pathlib import Path

import numpy as np

SCRIPT = Path(__file__).resolve().parents[2] / "examples" / "scheduled_pendulum.py"


def test_the_example_prints_its_numbers(capsys):
    namespace = runpy.run_path(str(SCRIPT), run_name="__main__")
    printed = capsys.readouterr().out
    design = namespace["design"]
    assert f"gamma {design.design_level:.4f}" in printed
    assert "worst H∞ norm" in printed and "at g_over_l = 10 " in printed
    # The frozen check ran over the declared range, in raw units.
    check = design.frozen
    assert check.passed and check.parameter_names == ("g_over_l",)
    np.testing.assert_allclose(check.parameters[[0, -1], 0], [10.0, 30.0])
    assert check.worst_norm <= design.design_level
    assert design.certified_ranges == {"g_over_l": (10.0, 30.0)}
    # Drake: from θ₀ = 0.2 rad, |θ| after 3 s is below 1e-3 rad at g/l = 10, 20 and 30 (the
    # slowest closed-loop mode has Re s ≈ -2.7 1/s: e^(-2.7·3) ≈ 3e-4 of the start).
    errors = namespace["final_errors"]
    assert sorted(errors) == [10.0, 20.0, 30.0]
    assert all(0 < e < 1e-3 for e in errors.values())
    assert printed.count("|theta(3 s)|") == 3

"""The model error of the arm's scheduling choices: (r, s₁, s₂) exact, r alone not, and the
same seeded samples for every choice; bad arguments."""

from __future__ import annotations

import pytest

from hinfblocks.synthesis.models.arm.analysis import scheduling_choice_errors
from hinfblocks.synthesis.models.arm.plant import arm_equations

#: An exact factorization reproduces ẋ to rounding (measured below 5e-15 relative).
EXACT_RTOL = 1e-12


def test_choices_on_the_hand_written_arm():
    errors = scheduling_choice_errors(arm_equations(), samples=60)
    assert errors["quasi_r_s"].max_relative < EXACT_RTOL
    assert errors["jacobian_r"].max_relative > 0.3 and errors["quasi_r"].max_relative > 0.3
    assert {errors[k].samples for k in ("jacobian_r", "quasi_r", "quasi_r_s")} == {60}
    assert errors["box"]["rates_rad_s"] == [-2.0, 2.0]


@pytest.mark.parametrize("kwargs, error, message", [
    ({"coordinates": 2}, TypeError, "coordinates must be a str"),
    ({"coordinates": "polar"}, ValueError, "coordinates must be 'absolute' or 'joint'"),
    ({"velocity": -1.0}, ValueError, "velocity must be a positive bound"),
    ({"torque": 0.0}, ValueError, "torque must be a positive bound"),
    ({"samples": 0}, ValueError, "samples must be a positive integer"),
])
def test_bad_arguments(kwargs, error, message):
    with pytest.raises(error, match=message):
        scheduling_choice_errors(arm_equations(), **kwargs)

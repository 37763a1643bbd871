"""COMPleib through the generic front: the file's ``B``/``C`` are ``B2``/``C2`` and the problem
is :func:`sof_problem`'s full-frequency objective with strict stability only.

A hand-written entry in the file's format (no data file needed).
"""

from __future__ import annotations

import numpy as np
import pytest

from hinfblocks.synthesis.models.compleib import compleib_plant, compleib_problem

#: A 2-state entry in COMPleib's key layout (B1, B, C1, C, D11, D12, D21).
ENTRY = {"A": [[0.0, 1.0], [-2.0, -0.5]], "B1": [[0.0], [1.0]], "B": [[0.0], [1.0]],
         "C1": [[1.0, 0.0], [0.0, 0.0]], "C": [[1.0, 0.0]], "D11": [[0.0], [0.0]],
         "D12": [[0.0], [0.1]], "D21": [[0.0]]}


def test_the_file_keys_map_to_the_standard_form_names():
    plant = compleib_plant(ENTRY)
    assert plant.inputs == (("w", 1), ("u", 1)) and plant.outputs == (("z", 2), ("y", 1))
    np.testing.assert_array_equal(plant.B("u"), ENTRY["B"])
    np.testing.assert_array_equal(plant.C("y"), ENTRY["C"])
    np.testing.assert_array_equal(plant.D("z", "u"), ENTRY["D12"])
    np.testing.assert_array_equal(plant.D("y", "u"), [[0.0]])
    with pytest.raises(ValueError, match=r"COMPleib entry lacks \['D21'\]"):
        compleib_plant({key: value for key, value in ENTRY.items() if key != "D21"})


def test_the_problem_is_the_generic_fronts_with_strict_stability_only():
    problem = compleib_problem(ENTRY)
    assert problem.objective.range.kind == "full" and problem.objective.label == "gamma"
    assert problem.decay.sigma == 0.0 and problem.decay.stated and problem.constraints == ()
    assert (problem.measured, problem.control) == ("y", "u")

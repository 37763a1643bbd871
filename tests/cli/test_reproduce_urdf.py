"""``hinfblocks reproduce urdf`` (issue 14's must-shows, about 40 s): the paper's arm from its
URDF gives eq. (1)'s LFTs and γ_opt, the tracking-weight scheduled controller tracks at least
3× better than the paper-weight one without reaching the torque limit, every design's
frozen-parameter norm is below its level, and the vertical arm follows its workspace
manoeuvre within the stated bound, gravity fed forward through the scheduled model."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hinfblocks.cli.main import main
from hinfblocks.cli.reports.reproduce_urdf import (
    GAMMA_RTOL,
    HORIZONTAL_TORQUE_LIMIT,
    OUTPUT_NAMES,
    RMS_IMPROVEMENT_TARGET,
    VERTICAL_ERROR_BOUND,
)
from hinfblocks.diagrams.arm_comparison import PEAK_TORQUE_RTOL

pytestmark = pytest.mark.slow

#: The paper's γ_opt (approximate form) as printed by the first release, to its 4 decimals.
PUBLISHED_GAMMA_OPT = 16.2187

#: An exact quasi-LPV factorization reproduces f to rounding (measured 4e-15 and 4e-14).
EXACT_FACTORIZATION_RTOL = 1e-12

#: The rounding the gravity feed-forward of the scheduled model may differ by, N·m (measured
#: 8e-14 on holding torques up to 31 N·m).
FEEDFORWARD_ATOL = 1e-10


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("urdf")
    assert main(["reproduce", "urdf", "--out", str(out)]) == 0
    return out, json.loads((out / "urdf_report.json").read_text())


def test_files_are_written(report):
    out, data = report
    assert all((out / name).stat().st_size > 0 for name in OUTPUT_NAMES)
    text = (out / "urdf_report.md").read_text()
    assert text.count("the 3× target is met") == 3 and "NOT" not in text
    assert set(data["figures"]) == {"horizontal", "vertical"}


def test_urdf_gives_the_hand_written_chain(report):
    check = report[1]["horizontal"]["model_check"]
    assert check["lft_max_difference_exact"] < 1e-12
    assert check["lft_max_difference_approximate"] < 1e-12
    for form in ("approximate", "exact"):
        urdf, hand = (check[f"gamma_optimal_{form}_{s}"] for s in ("urdf", "hand_written"))
        assert abs(urdf - hand) <= GAMMA_RTOL * hand
        assert check[f"gamma_agrees_{form}"]
    assert round(check["gamma_optimal_approximate_urdf"], 3) == round(PUBLISHED_GAMMA_OPT, 3)


def _rows(section, manoeuvre):
    return {r["controller"]: r for r in section["rows"] if r["manoeuvre"] == manoeuvre}


def test_tracking_weights_track_three_times_better_inside_the_limit(report):
    horizontal = report[1]["horizontal"]
    checked = 0
    for manoeuvre in ("paper-smooth", "sweep-smooth"):
        rows = _rows(horizontal, manoeuvre)
        paper, tracking = rows["paper_weights_scheduled"], rows["tracking_scheduled"]
        for j in range(2):
            target = RMS_IMPROVEMENT_TARGET * tracking["rms_error_rad"][j]
            assert paper["rms_error_rad"][j] >= target
            checked += 1
        # what the controller asked before the saturation, and never saturated
        assert max(tracking["max_abs_command_Nm"]) < HORIZONTAL_TORQUE_LIMIT
        assert tracking["saturated_fraction"] == 0.0
        if manoeuvre == "sweep-smooth":
            assert tracking["r_range"][0] < -0.99 and tracking["r_range"][1] > 0.99
        assert not tracking["scheduling_left_range"]
    assert checked == 4


def test_computed_torque_is_set_as_reported(report):
    """Matched in peak torque where a gain reaches it (within the bisection's tolerance),
    else at the tracking design's slowest decay rate."""
    horizontal = report[1]["horizontal"]
    decay = horizontal["designs"]["tracking_scheduled"]["slowest_decay_rate"]
    assert decay > 0
    for g in horizontal["computed_torque"]:
        row = _rows(horizontal, g["manoeuvre"])["computed_torque_pd"]
        if g["set_by"] == "peak":
            assert max(row["max_abs_torque_Nm"]) == pytest.approx(g["tracking_peak_Nm"],
                                                                   rel=PEAK_TORQUE_RTOL)
        else:
            assert g["natural_frequency_rad_s"] == pytest.approx(decay, rel=1e-12)


def test_every_design_is_verified_below_its_level(report):
    for arm in ("horizontal", "vertical"):
        for design in report[1][arm]["designs"].values():
            assert design["certified"] and design["frozen_points"] >= 41
            assert design["frozen_worst_norm"] <= design["design_level"]


def test_steps_are_reported_beside_the_minimum_move_time(report):
    horizontal = report[1]["horizontal"]
    bound = horizontal["minimum_move_time"]
    steps = _rows(horizontal, bound["manoeuvre"])
    assert steps["tracking_scheduled"]["saturated_fraction"] > 0  # torque-limited
    assert max(steps["tracking_scheduled"]["max_abs_command_Nm"]) > HORIZONTAL_TORQUE_LIMIT
    for row in steps.values():
        if row["settling_time_s"] is not None:
            # reaching the 2% band from rest takes at least sqrt(2 * 0.98 / α) = 0.7 of the
            # rest-to-rest bound, and staying in it means stopping there
            assert row["settling_time_s"] >= 0.7 * bound["time_s"]


def test_vertical_arm_tracks_its_workspace_manoeuvre(report):
    vertical = report[1]["vertical"]
    rows = _rows(vertical, "workspace")
    tracking = rows["tracking_scheduled"]
    assert max(tracking["max_abs_error_rad"]) <= VERTICAL_ERROR_BOUND
    assert tracking["saturated_fraction"] == 0.0
    assert np.all(np.array(tracking["max_abs_command_Nm"]) < vertical["torque_limits_Nm"])
    assert tracking["r_range"][0] < -0.99 and tracking["r_range"][1] > 0.99
    assert min(vertical["rms_ratio"]["workspace"]) >= RMS_IMPROVEMENT_TARGET
    gravity = vertical["gravity_through_scheduling"]
    assert gravity["error"]["max_relative"] < EXACT_FACTORIZATION_RTOL
    assert gravity["feedforward_max_difference"] < FEEDFORWARD_ATOL
    assert gravity["feedforward_scale"] > 30.0  # the shoulder's holding torque stretched out


def test_scheduling_choices_are_measured(report):
    """(r, s₁, s₂) is exact for both arms; r alone, by Jacobian or factorization, misses the
    velocity terms by O(1) on the references' rates."""
    for arm in ("horizontal", "vertical"):
        choices = report[1][arm]["scheduling_choices"]
        assert choices["quasi_r_s"]["max_relative"] < EXACT_FACTORIZATION_RTOL
        assert choices["jacobian_r"]["max_relative"] > 0.5
        assert choices["quasi_r"]["max_relative"] > 0.5

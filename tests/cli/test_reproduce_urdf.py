"""``hinfblocks reproduce urdf`` (issue 14's must-shows, about 30 s): the paper's arm from its
URDF gives eq. (1)'s LFTs and γ_opt, the tracking-weight scheduled controller tracks at least
3× better than the paper-weight one within the torque limit, every design's frozen-parameter
norm is below its level, and the vertical arm follows its workspace manoeuvre."""

from __future__ import annotations

import json

import pytest

from hinfblocks.cli.main import main
from hinfblocks.cli.reports.reproduce_urdf import (
    HORIZONTAL_TORQUE_LIMIT,
    OUTPUT_NAMES,
    RMS_IMPROVEMENT_TARGET,
)

pytestmark = pytest.mark.slow

#: The workspace manoeuvre's largest tracking error the vertical arm's scheduled controller is
#: held to (rad): measured 0.07 rad; a regression to the paper arm's weights gives 0.19.
VERTICAL_ERROR_BOUND = 0.1


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("urdf")
    assert main(["reproduce", "urdf", "--out", str(out)]) == 0
    return out, json.loads((out / "urdf_report.json").read_text())


def test_files_are_written(report):
    out, data = report
    assert all((out / name).stat().st_size > 0 for name in OUTPUT_NAMES)
    text = (out / "urdf_report.md").read_text()
    assert "the 3× target is met" in text and "NOT met" not in text
    assert set(data["figures"]) == {"horizontal", "vertical"}


def test_urdf_gives_the_hand_written_chain(report):
    check = report[1]["horizontal"]["model_check"]
    assert check["lft_max_difference_exact"] < 1e-12
    assert check["lft_max_difference_approximate"] < 1e-12
    for form in ("approximate", "exact"):
        urdf, hand = (check[f"gamma_optimal_{form}_{s}"] for s in ("urdf", "hand_written"))
        assert abs(urdf - hand) <= 3e-5 * hand  # Clarabel's accuracy on the bisection
    assert abs(check["gamma_optimal_approximate_urdf"] - 16.2187) < 5e-4


def _rows(section, manoeuvre):
    return {r["controller"]: r for r in section["rows"] if r["manoeuvre"] == manoeuvre}


def test_tracking_weights_track_three_times_better_within_the_limit(report):
    horizontal = report[1]["horizontal"]
    checked = 0
    for manoeuvre in ("paper-smooth", "sweep-smooth"):
        rows = _rows(horizontal, manoeuvre)
        paper, tracking = rows["paper_weights_scheduled"], rows["tracking_scheduled"]
        for j in range(2):
            target = RMS_IMPROVEMENT_TARGET * tracking["rms_error_rad"][j]
            assert paper["rms_error_rad"][j] >= target
            checked += 1
        assert max(tracking["max_abs_torque_Nm"]) <= HORIZONTAL_TORQUE_LIMIT
        assert tracking["saturated_fraction"] == 0.0
        assert not tracking["scheduling_left_range"]
        # computed torque at the same peak torque (1% match of the bisection)
        assert max(rows["computed_torque_pd"]["max_abs_torque_Nm"]) <= (
            1.01 * max(_rows(horizontal, "paper-smooth")["tracking_scheduled"]["max_abs_torque_Nm"])
            if manoeuvre == "paper-smooth" else HORIZONTAL_TORQUE_LIMIT)
    assert checked == 4


def test_every_design_is_verified_below_its_level(report):
    for arm in ("horizontal", "vertical"):
        for design in report[1][arm]["designs"].values():
            assert design["certified"]
            assert design["frozen_worst_norm"] <= design["design_level"]


def test_steps_are_reported_beside_the_minimum_move_time(report):
    horizontal = report[1]["horizontal"]
    bound = horizontal["minimum_move_time"]["time_s"]
    steps = _rows(horizontal, "paper")
    assert steps["tracking_scheduled"]["saturated_fraction"] > 0  # torque-limited
    for row in steps.values():
        if row["settling_time_s"] is not None:
            # reaching the 2% band from rest takes at least sqrt(2 * 0.98 / α) = 0.7 of the
            # rest-to-rest bound, and staying in it means stopping there
            assert row["settling_time_s"] >= 0.7 * bound


def test_vertical_arm_tracks_its_workspace_manoeuvre(report):
    rows = _rows(report[1]["vertical"], "workspace")
    tracking = rows["tracking_scheduled"]
    assert max(tracking["max_abs_error_rad"]) <= VERTICAL_ERROR_BOUND
    limits = report[1]["vertical"]["torque_limits_Nm"]
    assert all(t <= lim for t, lim in zip(tracking["max_abs_torque_Nm"], limits, strict=True))
    ratio = report[1]["vertical"]["rms_ratio"]["workspace"]
    assert min(ratio) >= RMS_IMPROVEMENT_TARGET


def test_scheduling_choices_are_measured(report):
    """(r, s₁, s₂) is exact for both arms (rounding: 1e-12); r alone, by Jacobian or
    factorization, misses the velocity terms by O(1) on these rates."""
    for arm in ("horizontal", "vertical"):
        choices = report[1][arm]["scheduling_choices"]
        assert choices["quasi_r_s"]["max_relative"] < 1e-12
        assert choices["jacobian_r"]["max_relative"] > 0.5
        assert choices["quasi_r"]["max_relative"] > 0.5

"""``hinfblocks reproduce arm``: files written, findings consistent with independent bounds."""

from __future__ import annotations

import json

import pytest

from hinfblocks.cli.main import main


@pytest.mark.slow
def test_reproduce_arm_writes_the_report(tmp_path, capsys):
    """The whole report (about 11 s): two LFTs x (scheduled design + robust LTI search), the
    paper's form by bisection, four back-offs, four 16 s simulations, two figures."""
    assert main(["reproduce", "arm", "--out", str(tmp_path), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    saved = json.loads((tmp_path / "arm_report.json").read_text())
    assert saved["gamma"]["ours_optimal"] == printed["gamma"]["ours_optimal"]
    for name in ("arm_report.md", "arm_fig4_paper.png", "arm_fig4_sweep.png"):
        assert (tmp_path / name).stat().st_size > 1000
    g = saved["gamma"]
    assert g["dc_lower_bound_by_r"]["0"] < g["dc_lower_bound"] < g["ours_optimal"]
    assert g["paper"] < g["dc_lower_bound_by_r"]["0"]
    assert g["paper_form_certified_radius"] < 0.1
    assert saved["lti"]["ratio_robust_to_scheduled"] > 1.0
    assert saved["lti"]["robust_scalings_evaluated"] > saved["lti"]["robust_grid_scalings"]
    assert "upper bound" in saved["lti"]["robust_bound"]
    sweep = saved["simulation"]["sweep"]
    assert sweep["lpv"]["r_range"][0] < -0.99 and sweep["lpv"]["r_range"][1] > 0.99
    paper = saved["simulation"]["paper"]
    assert paper["reference_r_range"][0] > 0.87
    conditioning = saved["backoff_conditioning"]
    assert conditioning[0]["cond_X_cl"] > conditioning[-1]["cond_X_cl"]
    # The sweep investigation: SciPy agrees with Drake, and the velocity terms h are measured.
    velocity = saved["sweep_velocity_terms"]
    for kind in ("lpv", "lti"):
        v = velocity[kind]
        assert abs(v["rms_scipy"][0] - v["rms_drake"][0]) < 1e-3
        assert v["h1_max_Nm"] > v["h1_rms_Nm"] > 0
        assert v["joint1_rms_error_caused_by_h"] > 0
    assert g["paper_gamma_rejected"] == {"normalized": True, "paper": True}
    report = (tmp_path / "arm_report.md").read_text()
    assert "unreachable" in report and "Finding:" in report
    assert "Why joint 1 differs here" in report
    assert f"Both forms reject γ = {g['paper']}" in report
    # The prose is generated from the JSON: the same function gives the same text.
    from hinfblocks.cli.reports.reproduce_arm import format_report

    assert format_report(saved) == report
    assert "(issue" not in report

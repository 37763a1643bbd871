"""``hinfblocks reproduce sea``: the report's files and the claims it makes about the paper."""

import json

import pytest

from hinfblocks.cli.main import main
from hinfblocks.cli.reports.reproduce_sea import OUTPUT_NAMES
from hinfblocks.synthesis.models.sea.paper import implied_gains


def test_implied_gain_of_the_0_6_row_is_the_unstable_printed_one():
    """Table 1's 0.6 K_s row (|T_we| 0.0074, |T_wu| 13.27 at ω_l) fits a ≈ 1790 > 1750.33."""
    (candidate,) = implied_gains(0.6, 0.0074, 13.27)
    assert candidate["a"] == pytest.approx(7.4 + 1779.3, rel=0.01)
    assert not candidate["stable"]


@pytest.mark.slow
def test_report_files_and_contents(tmp_path, capsys):
    assert main(["reproduce", "sea", "--out", str(tmp_path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    for name in ("sea_report.md", "sea_report.json", "sea_fig3_chirp.png",
                 "sea_fig4_error_magnitude.png", "sea_fig5_impedance_bode.png"):
        assert (tmp_path / name).stat().st_size > 0
    assert len(report["rows"]) == 10
    for row in report["rows"]:
        for key in ("ours_paper", "ours_refined"):
            design = row[key]
            assert design["stable"] and design["certified"]
            assert design["band_peak"] <= design["claimed_bound"]
            assert design["chirp"]["stable"]
    check = report["paper_gain_check"]
    assert not check["stable"]
    assert check["water_bed"]["frequency_hz"] == pytest.approx(12.4, abs=0.05)
    comparison = report["rfds_vs_ffds"]
    assert comparison["rfds"]["max_abs_error"] < comparison["ffds"]["max_abs_error"]
    assert comparison["rfds"]["sum_sq_error"] < comparison["ffds"]["sum_sq_error"]
    text = (tmp_path / "sea_report.md").read_text()
    assert "UNSTABLE" in text and "(issue" not in text
    a_min, a_max = check["stable_a_interval"]
    assert f"stable only for {a_min:.2f} < a < {a_max:.2f}" in text
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(OUTPUT_NAMES)

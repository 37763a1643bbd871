"""``hinfblocks reproduce sea``: the lab sections (robust, passive, 2 kHz) and their claims."""

import json

import pytest

from hinfblocks.cli.main import main


@pytest.mark.slow
def test_lab_sections_of_the_report(tmp_path, capsys):
    assert main(["reproduce", "sea", "--out", str(tmp_path), "--json"]) == 0
    lab = json.loads(capsys.readouterr().out)["lab"]
    for name in ("sea_lab_robust_sample.png", "sea_lab_saturation.png"):
        assert (tmp_path / name).stat().st_size > 0
    robust = lab["robust"]
    assert robust["holds_on_sample"] and robust["sample"]["size"] >= 200
    assert robust["sample"]["worst_peak"] <= robust["claimed_bound"]
    assert robust["nominal_sample"]["unstable"] > 0
    assert robust["heuristic_only"]["sample"]["unstable"] == 0
    passivity = lab["passivity"]
    for row in passivity["rows"]:
        assert row["ours"]["band"]["certified"]
        assert row["passive_band_peak"] == pytest.approx(row["band_peak"], rel=1e-6, abs=1e-9)
        assert row["passive_all_lossless"]
        # Lossless port Z = K_s: T_we = K_s - K_d, peak (1 - R) K_s |W_e(0)|.
        expected = (1 - row["stiffness_ratio"]) * 0.0484 * 200
        assert row["passive_all_peak"] == pytest.approx(expected, rel=1e-6, abs=1e-9)
        if row["stiffness_ratio"] < 1:
            assert not row["ours"]["all"]["certified"]
    verdicts = {c["case"]: c["energy_never_grows"] for c in passivity["coupled"]}
    assert verdicts == {
        "band-passive design, typical hand": True,
        "band-passive design, light hand": False,
        "all-frequency passive (lossless) design, light hand": True,
        "unconstrained design at 1.2 K_s (b < 0), typical hand": False,
    }
    sampled = lab["sampled"]
    assert sampled["discrete_certified"]
    for chirp in sampled["chirps"]:
        assert chirp["max_gap_before_saturation"] < 1e-6
        if chirp["first_saturation_s"] is not None:
            assert chirp["max_gap_after_saturation"] > 1e-4
    text = (tmp_path / "sea_report.md").read_text()
    assert "## Designed at 2 kHz" in text and "(issue" not in text
    # The prose quotes the computed slowest pole of the nominal design, not a typed-in one.
    re, im = robust["nominal_slowest_pole"]
    assert f"slowest poles at {re:.2g} ± {im:.0f}j" in text

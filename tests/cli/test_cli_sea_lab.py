"""``hinfblocks sea design`` with a plant set, passivity and a sample rate."""

import json

import pytest

from hinfblocks.cli.main import main


def run_json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.slow
def test_robust_passive_sampled_design_json(capsys):
    out = run_json(capsys, ["sea", "design", "--stiffness-ratio", "0.6", "--spring-tolerance",
                            "0.2", "--pole-tolerance", "0.1", "--passive", "--rate", "2000",
                            "--no-simulate", "--json"])
    robust = out["robust"]
    assert robust["design_plants"] == robust["certified_plants"] == 9
    assert robust["sample"]["size"] >= 200 and robust["holds_on_sample"]
    assert robust["sample"]["worst_peak"] <= robust["claimed_bound"]
    assert robust["nominal_sample"]["unstable"] > 0
    assert out["gain"] == robust["gain"] and out["certified"] and out["stable"]
    assert out["passivity"]["band"]["certified"] and out["passivity"]["band"]["grid_passive"]
    assert not out["passivity"]["all"]["certified"]
    assert out["passivity"]["all"]["grid_min_frequency"] > out["passivity"]["crossover_rad_s"]
    sampled = out["sampled"]
    assert sampled["rate_hz"] == 2000 and sampled["discrete_certified"]
    assert sampled["discrete_band_peak"] <= sampled["discrete_claimed_bound"]
    assert sampled["discrete_grid_peak"] == pytest.approx(sampled["discrete_band_peak"],
                                                          rel=1e-4)
    assert sampled["discrete_robust"]["holds_on_sample"]


@pytest.mark.slow  # ~2 s; the engine's lossless result is in the default suite
# (tests/synthesis/models/sea/test_sea_passivity_design.py)
def test_all_frequency_passivity_gives_the_lossless_port(capsys):
    out = run_json(capsys, ["sea", "design", "--stiffness-ratio", "0.6", "--passive",
                            "--passive-band", "all", "--no-simulate", "--json"])
    assert out["passivity"]["all"]["certified"] and out["passivity"]["all"]["lossless"]
    assert out["band_peak"] == pytest.approx(0.4 * 0.0484 * 200, rel=1e-6)
    assert main(["sea", "design", "--stiffness-ratio", "0.6", "--passive", "--passive-band",
                 "all", "--no-simulate"]) == 0
    assert "lossless (pure spring)" in capsys.readouterr().out


def test_plant_list_file(tmp_path, capsys):
    path = tmp_path / "plants.json"
    path.write_text(json.dumps([{"spring_factor": 1.0}, {"spring_factor": 0.9},
                                {"spring_stiffness": 0.0532, "g1_numerator": [-0.117, -307.3],
                                 "g1_denominator": [1.0, 81.64, 5821.0, 1389.0]}]))
    out = run_json(capsys, ["sea", "design", "--stiffness-ratio", "0.6", "--plants", str(path),
                            "--no-simulate", "--json"])
    assert out["robust"]["design_plants"] == 3 and out["robust"]["holds_on_sample"]


@pytest.mark.parametrize("argv, message", [
    (["--spring-tolerance", "1.0"], "spring_tolerance must be a relative tolerance in"),
    (["--pole-tolerance", "-0.1"], "pole_tolerance must be a relative tolerance in"),
    (["--passive", "--method", "paper"], "--passive needs --method refined"),
    (["--rate", "9"], "must exceed twice the band"),
])
def test_bad_lab_options_are_errors(capsys, argv, message):
    assert main(["sea", "design", "--stiffness-ratio", "0.6", "--no-simulate", *argv]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("content, message", [
    ("[]", "the plant set is empty"),
    ('[{"spring": 1}]', "needs either spring_factor"),
    ('{"spring_factor": 1}', "expected a JSON list"),
])
def test_bad_plant_files_are_errors(tmp_path, capsys, content, message):
    path = tmp_path / "plants.json"
    path.write_text(content)
    assert main(["sea", "design", "--stiffness-ratio", "0.6", "--plants", str(path),
                 "--no-simulate"]) == 2
    assert message in capsys.readouterr().err

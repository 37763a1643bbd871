"""``hinfblocks arm linearize``: JSON keys, the numbers, the human table, bad input."""

import json

import numpy as np
import pytest

from hinfblocks.cli import main as cli_main

B2_OVER_AC = 1.4730**2 / (5.6794 * 1.7985)


@pytest.fixture(autouse=True)
def only_this_subcommand(monkeypatch):
    # Independent of the other subcommand modules being importable.
    monkeypatch.setattr(cli_main, "SUBCOMMAND_MODULES", ["hinfblocks.cli.commands.arm_linearize"])


def run_json(capsys, *argv):
    assert cli_main.main(["arm", "linearize", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("exact", [False, True])
def test_json_reports_delta_size_and_approximation_error(capsys, exact):
    result = run_json(capsys, *(["--exact"] if exact else []))
    assert result["form"] == ("exact" if exact else "approximate")
    assert result["delta_size"] == 2 and result["repetitions"] == {"r": 2}
    assert result["approx_max_rel_error"] == pytest.approx(B2_OVER_AC, rel=1e-12)
    assert result["approx_error_closed_form"] == pytest.approx(B2_OVER_AC, rel=1e-15)
    assert abs(result["approx_argmax_r"]) == 1.0
    assert result["lft_check_max_rel_error"] < 1e-12
    b_ac = 1.4730 / (5.6794 * 1.7985)
    np.testing.assert_allclose(result["lft"]["B_r"], [[0, 0], [0, 0], [0, -b_ac], [-b_ac, 0]],
                               rtol=1e-14)
    np.testing.assert_array_equal(result["lft"]["D_r2"], np.eye(2))
    expected_drr = [[0, -1.4730 / 1.7985], [-1.4730 / 5.6794, 0]] if exact else np.zeros((2, 2))
    np.testing.assert_allclose(result["lft"]["D_rr"], expected_drr, rtol=1e-14)
    B_at_1 = np.array(result["lpv"]["B_at_r"]["1"])[2:]
    M = np.array([[5.6794, 1.4730], [1.4730, 1.7985]])
    expected = np.linalg.inv(M) if exact else np.linalg.inv(M) * (1 - B2_OVER_AC)
    np.testing.assert_allclose(B_at_1, expected, rtol=1e-13)


def test_human_table_names_the_figures(capsys):
    assert cli_main.main(["arm", "linearize", "--exact"]) == 0
    text = capsys.readouterr().out
    assert "exact LPV model in r = cos(theta2 - theta1)" in text
    assert "Delta size 2" in text and "D_rr" in text
    assert f"{B2_OVER_AC:.6f}" in text


def test_bad_inertias_exit_with_a_named_error(capsys):
    assert cli_main.main(["arm", "linearize", "--a", "1", "--b", "2", "--c", "1"]) == 2
    assert "ac > b²" in capsys.readouterr().err

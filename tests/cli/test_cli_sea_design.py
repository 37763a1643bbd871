"""``hinfblocks sea design`` / ``sea check`` through the console entry point."""

import json

import numpy as np
import pytest

from hinfblocks.cli.main import main
from hinfblocks.synthesis.models.sea.model import characteristic_polynomial


def run_json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_check_flags_the_paper_gain_unstable(capsys):
    out = run_json(capsys, ["sea", "check", "--gain", "7.4,-1779.3", "--stiffness-ratio", "0.6",
                            "--json"])
    assert out["stable"] is False and out["certified"] is False
    assert "unstable" in out["reason"]
    roots = np.roots(characteristic_polynomial([7.4, -1779.3]))
    assert max(p[0] for p in out["poles"]) == pytest.approx(roots.real.max(), rel=1e-6)
    # The paper's Table 1 row at 0.6 K_s is this unstable gain's |T(jω_l)|.
    assert out["at_band_edge"]["e_tilde"] == pytest.approx(0.0160, abs=1e-4)
    assert out["at_band_edge"]["u"] == pytest.approx(13.27, abs=0.05)


def test_design_json_keys_and_verification(capsys):
    out = run_json(capsys, ["sea", "design", "--stiffness-ratio", "0.6", "--no-simulate",
                            "--json"])
    for key in ("gain", "band_peak", "claimed_bound", "certified", "stable", "poles",
                "synthesis_time_s", "at_band_edge", "movable_poles", "solver"):
        assert key in out
    assert out["stable"] and out["certified"]
    assert out["band_peak"] <= out["claimed_bound"]
    assert len(out["gain"]) == 2 and all(len(p) == 2 for p in out["poles"])
    assert max(p[0] for p in out["movable_poles"]) <= -0.5 + 1e-6
    check = run_json(capsys, ["sea", "check", "--gain=" + ",".join(map(repr, out["gain"])),
                              "--stiffness-ratio", "0.6", "--json"])
    assert check["stable"] and check["certified"]
    assert check["band_peak"] == pytest.approx(out["band_peak"], rel=1e-9)


def test_design_with_chirp_and_table(capsys):
    assert main(["sea", "design", "--stiffness-ratio", "0.6", "--method", "paper"]) == 0
    text = capsys.readouterr().out
    assert "verified band peak" in text and "chirp (2 kHz)" in text and "STABLE" in text


def test_bad_gain_is_an_error(capsys):
    assert main(["sea", "check", "--gain", "1,2,3", "--stiffness-ratio", "0.6"]) == 2
    assert "gain must have 2 entries" in capsys.readouterr().err

"""``hinfblocks sea simulate``: the public JSON keys, the table, the plot and the error path."""

import json
import subprocess
import sys
import time

import pytest

from hinfblocks.cli.main import main

KEYS = {"max_abs_error", "sum_sq_error", "sample_time", "max_abs_speed", "stable", "poles"}


def test_json_output_of_the_paper_gain(capsys):
    assert main(["sea", "simulate", "--gain", "7.4,-1779.3", "--stiffness-ratio", "0.6",
                 "--allow-unstable", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert KEYS <= set(result)
    assert result["stable"] is False
    assert result["max_abs_error"] == pytest.approx(0.0075, abs=0.0002)
    assert result["sample_time"] == pytest.approx(5e-4)
    assert all(len(pole) == 2 for pole in result["poles"])
    assert max(re for re, _ in result["poles"]) == pytest.approx(0.3846, abs=5e-4)


def test_table_and_plot(tmp_path, capsys):
    plot = tmp_path / "fig3.png"
    assert main(["sea", "simulate", "--gain", "7.293,-370.63", "--stiffness-ratio", "0.6",
                 "--duration", "2", "--rate", "2000", "--plot", str(plot)]) == 0
    text = capsys.readouterr().out
    assert "STABLE" in text and "max |e|" in text
    assert plot.stat().st_size > 10_000
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_saturation_is_reported(capsys):
    assert main(["sea", "simulate", "--gain", "30,-1500", "--stiffness-ratio", "0.1", "--rate",
                 "2000", "--duration", "4", "--speed-limit", "5", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["max_abs_speed"] == 5.0  # what the motor follows, after the limiter
    assert result["max_abs_commanded_speed"] > 5.0 and result["speed_limit"] == 5.0
    assert 0.0 < result["saturated_time_s"] < 4.0
    assert result["stable"] and result["run_verdict"] == "bounded"
    assert main(["sea", "simulate", "--gain", "30,-1500", "--stiffness-ratio", "0.1", "--rate",
                 "2000", "--duration", "4", "--speed-limit", "5"]) == 0
    assert "saturation     |omega_d| beyond 5 rad/s for" in capsys.readouterr().out


@pytest.mark.parametrize("gain", ["0,-2500", "0,-20000"])
def test_unstable_continuous_loops_end_with_their_verdict(gain, capsys):
    """Both ran for minutes before the divergence guard: now seconds, and they say why."""
    start = time.perf_counter()
    assert main(["sea", "simulate", f"--gain={gain}", "--stiffness-ratio", "0.6",
                 "--allow-unstable", "--json"]) == 0
    assert time.perf_counter() - start < 10.0
    result = json.loads(capsys.readouterr().out)
    assert result["stable"] is False and result["run_verdict"] == "diverged"
    assert result["time_reached"] < result["duration"] == 10.0
    assert result["max_abs_error"] > result["divergence_threshold"]


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--gain", "1,2,3"], "gain must have 2 entries"),
        (["--gain", "1,x"], "--gain must be comma-separated numbers"),
        (["--gain", "1,2", "--rate", "0"], "rate_hz must be a positive"),
        (["--gain", "1,2", "--duration", "-1"], "duration must be a positive"),
        (["--gain", "1,2", "--rate", "0.01"], "must exceed twice the chirp's end frequency"),
        (["--gain", "1,2", "--rate", "1e8"], "samples, above the cap of"),
    ],
)
def test_bad_arguments_exit_2_with_a_message(argv, match, capsys):
    assert main(["sea", "simulate", "--stiffness-ratio", "0.6", *argv]) == 2
    assert match in capsys.readouterr().err


@pytest.mark.slow  # a fresh interpreter importing Drake (~3 s); test_faults runs the script too
def test_console_script_is_installed():
    completed = subprocess.run(
        [sys.executable, "-m", "hinfblocks.cli.main", "sea", "simulate", "--gain", "7.293,-370.63",
         "--stiffness-ratio", "0.6", "--duration", "1", "--json"],
        capture_output=True, text=True, check=True,
    )
    assert json.loads(completed.stdout)["stable"] is True

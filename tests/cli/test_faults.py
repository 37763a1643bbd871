"""The command line's contract under faults: one line on stderr, exit 2, no traceback, no files.

Every failure is injected into cheap commands run in process (``main(argv)``): missing,
unreadable and misplaced files, malformed ``--plants`` files (fixed cases and random ones
from hypothesis), solver failures, errors while writing, interruptions. Each checks the exit
status, that stderr is exactly one line naming the problem, and that nothing is left on disk.
"""

import json
import os
import subprocess
import sys
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from matplotlib.figure import Figure

from hinfblocks.cli import output
from hinfblocks.cli.commands import arm_design, sea_design, sea_simulate
from hinfblocks.cli.main import EXIT_FAILURE, EXIT_INTERRUPTED, main
from hinfblocks.cli.output import OutputError, OutputFiles, strict_json
from hinfblocks.cli.reports import reproduce_sea
from hinfblocks.synthesis.errors import SynthesisError


def _file_fuzz(examples: int):
    """The settings of the malformed-file tests: ``examples`` derandomized files each (a
    fixed set, so a failure reproduces), no deadline, the tmp_path fixture reused."""
    return settings(max_examples=examples, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.filter_too_much])


SIMULATE = ["sea", "simulate", "--gain", "7.293,-370.63", "--stiffness-ratio", "0.6",
            "--duration", "0.5"]
DESIGN = ["sea", "design", "--stiffness-ratio", "0.6", "--no-simulate"]
#: A command that fails must fail before any long work: well under a design's time.
FAST_FAILURE_S = 5.0
#: Random malformed plant files tried by the hypothesis test.
RANDOM_PLANT_FILES = 60


def failed_with_one_line(capsys, argv, match: str, status: int = EXIT_FAILURE) -> str:
    """Run ``argv``; assert ``status``, nothing on stdout and one stderr line containing match.

    A reproduction's progress lines (``[reproduce ...]``) may precede the error line.
    """
    start = time.perf_counter()
    assert main(argv) == status
    assert time.perf_counter() - start < FAST_FAILURE_S
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = [line for line in captured.err.strip().splitlines()
             if not line.startswith("[reproduce ")]
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("hinfblocks: ") and "Traceback" not in captured.err
    assert match in lines[0], lines[0]
    return lines[0]


def listing(folder) -> list[str]:
    """Every entry under ``folder`` (hidden staging folders included)."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


# --- files --------------------------------------------------------------------------------


def test_missing_plants_file(capsys, tmp_path):
    failed_with_one_line(capsys, [*DESIGN, "--plants", str(tmp_path / "none.json")],
                         "none.json: No such file or directory")


def test_plants_path_is_a_folder(capsys, tmp_path):
    failed_with_one_line(capsys, [*DESIGN, "--plants", str(tmp_path)], "Is a directory")


def test_unreadable_plants_file(capsys, tmp_path, monkeypatch):
    path = tmp_path / "plants.json"
    path.write_text("[]")

    def refuse(self, *args, **kwargs):  # what a chmod 000 file gives a non-root user
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(type(path), "read_text", refuse)
    failed_with_one_line(capsys, [*DESIGN, "--plants", str(path)], "Permission denied")


@pytest.mark.parametrize("plot, match", [
    ("{dir}", "is a folder"),
    ("{file}/x.png", "exists and is not a folder"),
    ("{dir}/x.jpg", "expected a .png file name"),
    ("/sys/hinfblocks-test.png", "cannot write in /sys"),
])
def test_unwritable_plot_fails_before_the_simulation(capsys, tmp_path, monkeypatch, plot, match):
    (tmp_path / "file").write_text("x")
    ran = []
    monkeypatch.setattr(sea_simulate, "simulate_chirp", lambda *a, **k: ran.append(1))
    before = listing(tmp_path)
    failed_with_one_line(capsys, [*SIMULATE, "--plot", plot.format(dir=tmp_path,
                                                                   file=tmp_path / "file")],
                         match)
    assert not ran and listing(tmp_path) == before


def test_arm_simulate_checks_its_plot_before_the_design(capsys, monkeypatch):
    monkeypatch.setattr(arm_design, "design_arm", lambda *a, **k: pytest.fail("designed"))
    failed_with_one_line(capsys, ["arm", "simulate", "--plot", "/sys/hinfblocks-test.png"],
                         "cannot write in /sys")


def test_permission_denied_on_the_output_folder(capsys, tmp_path, monkeypatch):
    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(output.tempfile, "mkdtemp", refuse)
    failed_with_one_line(capsys, [*SIMULATE, "--plot", str(tmp_path / "new" / "fig.png")],
                         f"cannot write in {tmp_path / 'new'}: Permission denied")
    assert listing(tmp_path) == []  # the folder made for the check is gone again


def test_plot_without_extension_gets_png(capsys, tmp_path):
    assert main([*SIMULATE, "--plot", str(tmp_path / "noext"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["plot"] == str(tmp_path / "noext.png")
    assert (tmp_path / "noext.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert listing(tmp_path) == ["noext.png"]


@pytest.mark.parametrize("setup, out, match", [
    ("file", "{tmp}/out", "exists and is not a folder"),
    ("report_dir", "{tmp}/out", "arm_report.md: is a folder"),
    ("none", "/sys/hinfblocks-test", "cannot create the output folder"),
])
def test_reproductions_check_their_output_first(capsys, tmp_path, setup, out, match):
    target = tmp_path / "out"
    if setup == "file":
        target.write_text("x")
    elif setup == "report_dir":
        (target / "arm_report.md").mkdir(parents=True)
    before = listing(tmp_path)
    group = ["reproduce", "arm"] if setup != "none" else ["reproduce", "sea"]
    failed_with_one_line(capsys, [*group, "--out", out.format(tmp=tmp_path)], match)
    assert listing(tmp_path) == before


def test_reproduce_all_checks_every_report_before_the_first(capsys, tmp_path, monkeypatch):
    (tmp_path / "arm_report.md").mkdir()
    monkeypatch.setattr(reproduce_sea, "table1_row_report",
                        lambda ratio: pytest.fail("the SEA report started"))
    failed_with_one_line(capsys, ["reproduce", "--out", str(tmp_path)], "is a folder")
    assert listing(tmp_path) == ["arm_report.md"]


# --- malformed plant files ----------------------------------------------------------------

VALID_PLANTS = [{"spring_factor": 0.9},
                {"spring_stiffness": 0.05, "g1_numerator": [-0.1, -280.0],
                 "g1_denominator": [1.0, 81.6, 5821.0, 1389.0]}]


@pytest.mark.parametrize("content, match", [
    ('[{"spring_stiffness": 0.05, "g1_numerator": 5, "g1_denominator": [1, 2, 3]}]',
     "plant 0: 'g1_numerator' must be a non-empty list of numbers"),
    ('[{"spring_factor": [1, 2]}]', "plant 0: 'spring_factor' must be a number; got [1, 2]"),
    ("null", "expected a JSON list of plants; got NoneType"),
    ("[null]", "plant 0 must be an object; got None"),
    ('[{"spring_stiffness": 0.05, "g1_numerator": [1]}]', "needs either spring_factor"),
    ('[{"spring_factor": true}]', "'spring_factor' must be a number; got True"),
    ('[{"spring_factor": NaN}]', "'spring_factor' must be finite"),
    ('[{"spring_factor": -1}]', "'spring_factor' must be > 0"),
    ('[{"spring_stiffness": 0.05, "g1_numerator": [1, 2, 3], "g1_denominator": [1, 2]}]',
     "G1 must be strictly proper"),
    ('[{"spring_stiffness": "stiff", "g1_numerator": [1], "g1_denominator": [1, 2]}]',
     "'spring_stiffness' must be a number"),
    ('[{"spring_factor": 1}', "not JSON"),
    ("", "not JSON"),
])
def test_malformed_plant_files(capsys, tmp_path, content, match):
    path = tmp_path / "plants.json"
    path.write_text(content)
    line = failed_with_one_line(capsys, [*DESIGN, "--plants", str(path)], match)
    assert str(path) in line


def test_plant_file_that_is_not_text(capsys, tmp_path):
    path = tmp_path / "plants.json"
    path.write_bytes(b"\xff\xfe[]")
    failed_with_one_line(capsys, [*DESIGN, "--plants", str(path)], "not a UTF-8 text file")


JSON_SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-10, 10),
                         st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=5))
JSON_VALUES = st.recursive(JSON_SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=5), inner, max_size=3)),
    max_leaves=6)
NOT_A_NUMBER = JSON_VALUES.filter(lambda v: isinstance(v, bool)
                                  or not isinstance(v, (int, float)))
NOT_COEFFICIENTS = JSON_VALUES.filter(
    lambda v: not isinstance(v, list) or not v
    or any(isinstance(c, bool) or not isinstance(c, (int, float)) for c in v))


@st.composite
def malformed_plant_files(draw):
    """A valid plant list with exactly one fault: a wrong type, a missing or an extra key, an
    entry that is no object, or a document that is no list."""
    plants = json.loads(json.dumps(VALID_PLANTS))
    fault = draw(st.sampled_from(["number", "coefficients", "missing", "extra", "entry",
                                  "document"]))
    if fault == "number":
        key = draw(st.sampled_from(["spring_factor", "spring_stiffness"]))
        plants[0 if key == "spring_factor" else 1][key] = draw(NOT_A_NUMBER)
    elif fault == "coefficients":
        plants[1][draw(st.sampled_from(["g1_numerator", "g1_denominator"]))] = draw(
            NOT_COEFFICIENTS)
    elif fault == "missing":
        record = plants[draw(st.integers(0, 1))]
        del record[draw(st.sampled_from(sorted(record)))]
    elif fault == "extra":
        key = draw(st.text(min_size=1, max_size=5).filter(
            lambda k: k not in ("spring_factor", "spring_stiffness", "g1_numerator",
                                "g1_denominator")))
        plants[draw(st.integers(0, 1))][key] = draw(JSON_VALUES)
    elif fault == "entry":
        plants[draw(st.integers(0, 1))] = draw(JSON_VALUES.filter(
            lambda v: not isinstance(v, dict)))
    else:
        return json.dumps(draw(JSON_VALUES.filter(lambda v: not isinstance(v, list))))
    return json.dumps(plants)


@_file_fuzz(RANDOM_PLANT_FILES)
@given(content=malformed_plant_files())
def test_random_malformed_plant_files(capsys, tmp_path, content):
    """60 derandomized malformed files: every one a one-line error naming the file."""
    path = tmp_path / "plants.json"
    path.write_text(content)
    line = failed_with_one_line(capsys, [*DESIGN, "--plants", str(path)], str(path))
    assert "plant" in line or "not JSON" in line


# --- malformed --plant files (your own SEA) -----------------------------------------------

OWN_SEA = {"spring_stiffness": 0.1, "g1": {"num": [-0.2, -500], "den": [1, 120, 8000, 2000]},
           "weight": {"num": [1, 30], "den": [1, 0.1]}, "band_hz": 8, "speed_limit": 44}
CHECK = ["sea", "check", "--gain=7.293,-370.63", "--stiffness-ratio", "0.6"]


@pytest.mark.parametrize("change, match", [
    ({"mass": 2.0}, "unknown keys ['mass']"),
    ({"spring_stiffness": "0.1"}, "'spring_stiffness' must be a number; got \"0.1\""),
    ({"g1": [[-0.2, -500], [1, 120, 8000, 2000]]}, "'g1' must be an object"),
    ({"g1": {"num": [-0.2, -500]}}, "'g1' needs exactly the keys 'num' and 'den'"),
    ({"band_hz": float("inf")}, "'band_hz' must be finite; got inf"),
    ({"weight": {"num": [1, float("nan")], "den": [1, 0.1]}}, "'weight.num[1]' must be finite"),
    ({"g1": {"num": [1, 0, 0, 0], "den": [1, 120, 8000, 2000]}}, "G1 must be strictly proper"),
    ({"weight": {"num": [1, 30], "den": [1, -0.1]}}, "the weight W_e must be stable"),
    ({"speed_limit": 0}, "speed_limit must be a positive finite rad/s"),
])
@pytest.mark.parametrize("command", ["design", "check", "simulate"])
def test_malformed_sea_files(capsys, tmp_path, monkeypatch, change, match, command):
    path = tmp_path / "own_sea.json"
    path.write_text(json.dumps({**OWN_SEA, **change}))  # NaN and Infinity as Python writes them
    monkeypatch.setattr(sea_design, "sof_design", lambda *a, **k: pytest.fail("designed"))
    argv = {"design": DESIGN, "check": CHECK, "simulate": SIMULATE}[command]
    line = failed_with_one_line(capsys, [*argv, "--plant", str(path)], match)
    assert line.startswith(f"hinfblocks: error: {path}: ")


@pytest.mark.parametrize("content, match", [
    ("[]", "a plant file holds one JSON object; got list"),
    ('{"spring_stiffness": 0.1}', "missing keys ['g1']"),
    ('{"spring_stiffness": 0.1,', "not JSON"),
])
def test_a_sea_file_that_is_no_plant_file(capsys, tmp_path, content, match):
    path = tmp_path / "own_sea.json"
    path.write_text(content)
    failed_with_one_line(capsys, [*DESIGN, "--plant", str(path)], match)
    failed_with_one_line(capsys, [*DESIGN, "--plant", str(tmp_path / "none.json")],
                         "none.json: No such file or directory")


#: Random malformed SEA files tried by the hypothesis test.
RANDOM_SEA_FILES = 30


@st.composite
def malformed_sea_files(draw):
    """The issue's SEA file with exactly one fault: a wrong type, a missing or an extra key
    (at the top or in a transfer function), or a document that is no object."""
    sea = json.loads(json.dumps(OWN_SEA))
    fault = draw(st.sampled_from(["number", "coefficients", "missing", "extra", "inner",
                                  "document"]))
    if fault == "number":
        sea[draw(st.sampled_from(["spring_stiffness", "band_hz"]))] = draw(NOT_A_NUMBER)
    elif fault == "coefficients":
        sea[draw(st.sampled_from(["g1", "weight"]))][draw(st.sampled_from(["num", "den"]))] = \
            draw(NOT_COEFFICIENTS)
    elif fault == "missing":
        del sea[draw(st.sampled_from(["spring_stiffness", "g1"]))]
    elif fault == "extra":
        sea[draw(st.text(min_size=1, max_size=5).filter(lambda k: k not in OWN_SEA))] = draw(
            JSON_VALUES)
    elif fault == "inner":
        sea[draw(st.sampled_from(["g1", "weight"]))][draw(st.text(max_size=5).filter(
            lambda k: k not in ("num", "den")))] = draw(JSON_VALUES)
    else:
        return json.dumps(draw(JSON_VALUES.filter(lambda v: not isinstance(v, dict))))
    return json.dumps(sea)


@_file_fuzz(RANDOM_SEA_FILES)
@given(content=malformed_sea_files())
def test_random_malformed_sea_files(capsys, tmp_path, content):
    """30 derandomized malformed SEA files: every one a one-line error naming the file."""
    path = tmp_path / "own_sea.json"
    path.write_text(content)
    failed_with_one_line(capsys, [*CHECK, "--plant", str(path)], f"hinfblocks: error: {path}: ")


def test_a_bad_sea_file_writes_no_plot(capsys, tmp_path):
    path = tmp_path / "own_sea.json"
    path.write_text(json.dumps({**OWN_SEA, "band_hz": -8}))
    failed_with_one_line(capsys, [*SIMULATE, "--plant", str(path), "--plot",
                                  str(tmp_path / "fig.png")], "band_hz must be a positive")
    assert listing(tmp_path) == ["own_sea.json"]


@pytest.mark.parametrize("rate, match", [
    ([], "with a continuous controller: spectral abscissa 0.384553 1/s >= 0"),
    (["--rate", "2000"], "at 2000 Hz (zero-order hold): spectral radius max|z| = 1.00039 >= 1"),
])
def test_an_unstable_gain_is_refused_without_the_flag(capsys, tmp_path, rate, match):
    argv = ["sea", "simulate", "--gain", "7.4,-1779.3", "--stiffness-ratio", "0.6",
            "--duration", "0.5", *rate, "--plot", str(tmp_path / "fig.png")]
    line = failed_with_one_line(capsys, argv, match)
    assert "pass --allow-unstable" in line and listing(tmp_path) == []


# --- solver failures, write failures, interruptions ---------------------------------------


@pytest.mark.parametrize("error", [SynthesisError("the LMI is infeasible: relax gamma_e"),
                                   RuntimeError("solver panicked"), TypeError("bad type"),
                                   ValueError("bad value"), OSError(28, "No space left")])
def test_a_failing_design_is_one_line(capsys, monkeypatch, error):
    def fail(*args, **kwargs):
        raise error

    monkeypatch.setattr(sea_design, "sof_design", fail)
    failed_with_one_line(capsys, DESIGN, str(error.args[-1]))


def test_a_multiline_message_is_one_line(capsys, monkeypatch):
    def fail(*args, **kwargs):
        raise SynthesisError("first line\n  second line")

    monkeypatch.setattr(sea_design, "sof_design", fail)
    failed_with_one_line(capsys, DESIGN, "first line second line")


def test_a_failure_while_saving_leaves_no_half_written_file(capsys, tmp_path, monkeypatch):
    def write_half_then_fail(self, path, **kwargs):
        with open(path, "wb") as handle:
            handle.write(b"\x89PNG half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Figure, "savefig", write_half_then_fail)
    target = tmp_path / "figs" / "fig.png"
    failed_with_one_line(capsys, [*SIMULATE, "--plot", str(target)], "No space left on device")
    assert listing(tmp_path) == []


def test_an_interrupted_plot_leaves_nothing(capsys, tmp_path, monkeypatch):
    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sea_simulate, "chirp_figure", interrupt)
    failed_with_one_line(capsys, [*SIMULATE, "--plot", str(tmp_path / "a" / "fig.png")],
                         "interrupted", status=EXIT_INTERRUPTED)
    assert listing(tmp_path) == []


@pytest.mark.parametrize("error, status", [(KeyboardInterrupt(), EXIT_INTERRUPTED),
                                           (SynthesisError("row 3 infeasible"), EXIT_FAILURE)])
def test_an_interrupted_reproduction_leaves_no_files(capsys, tmp_path, monkeypatch, error,
                                                     status):
    calls = []

    def second_row_fails(ratio):
        calls.append(ratio)
        if len(calls) == 2:
            raise error
        return {"stiffness_ratio": ratio}, None, None

    monkeypatch.setattr(reproduce_sea, "table1_row_report", second_row_fails)
    failed_with_one_line(capsys, ["reproduce", "sea", "--out", str(tmp_path / "results")],
                         "interrupted" if status == EXIT_INTERRUPTED else "row 3 infeasible",
                         status=status)
    assert len(calls) == 2 and listing(tmp_path) == []


def test_outputs_are_committed_together_or_not_at_all(tmp_path):
    outputs = OutputFiles(tmp_path / "out", ["a.txt", "b.json"])
    with pytest.raises(SynthesisError), outputs:
        outputs.write_text("a.txt", "complete")
        raise SynthesisError("failed before b.json")
    assert listing(tmp_path) == []
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "a.txt").write_text("old")
    with outputs:
        outputs.write_text("a.txt", "new")
        outputs.write_json("b.json", {"x": float("nan")})
    assert (tmp_path / "out" / "a.txt").read_text() == "new"
    assert listing(tmp_path) == ["out", "out/a.txt", "out/b.json"]
    with pytest.raises(ValueError, match="not one of the declared outputs"), outputs:
        outputs.write_text("c.txt", "undeclared")
    with pytest.raises(OutputError, match="is not a file name"):
        OutputFiles.for_file("")


# --- strict JSON --------------------------------------------------------------------------


def strict_loads(text: str):
    def refuse(constant):
        raise ValueError(f"non-standard JSON constant {constant}")

    return json.loads(text, parse_constant=refuse)


def test_strict_json_replaces_non_finite_numbers_with_a_reason():
    data = {"peak": float("inf"), "nested": {"poles": [[1.0, float("nan")]], "ok": 2.0},
            "samples": [1.0, float("-inf"), float("inf")]}
    out = strict_loads(strict_json(data))
    assert out["peak"] is None and out["peak_null_reason"] == "was +inf (not a JSON number)"
    assert out["nested"]["poles"] == [[1.0, None]] and out["nested"]["ok"] == 2.0
    assert "1 entry was nan" in out["nested"]["poles_null_reason"]
    assert out["samples_null_reason"] == "2 entries were +inf, -inf (not a JSON number)"


def test_json_output_of_a_command_is_strict(capsys, monkeypatch):
    real = sea_design.gain_check

    def unbounded_peak(*args):
        return real(*args) | {"band_peak": float("inf")}

    monkeypatch.setattr(sea_design, "gain_check", unbounded_peak)
    assert main(["sea", "check", "--gain=7.4,-1779.3", "--stiffness-ratio", "0.6",
                 "--json"]) == 0
    out = strict_loads(capsys.readouterr().out)
    assert out["band_peak"] is None and "+inf" in out["band_peak_null_reason"]


# --- the console script -------------------------------------------------------------------


def test_console_script_failure_is_one_line_without_traceback(tmp_path):
    completed = subprocess.run(
        [sys.executable, "-m", "hinfblocks.cli.main", *DESIGN, "--plants",
         str(tmp_path / "none.json")], capture_output=True, text=True,
        env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert completed.returncode == EXIT_FAILURE and completed.stdout == ""
    assert completed.stderr.strip().splitlines() == [
        f"hinfblocks: error: {tmp_path / 'none.json'}: No such file or directory"]


def test_bad_arguments_are_one_line(capsys):
    with pytest.raises(SystemExit) as done:
        main([*SIMULATE, "--duration", "soon"])
    assert done.value.code == EXIT_FAILURE
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "invalid float value: 'soon'" in err[0]

"""``examples/own_sea.py`` runs as a script, and what it prints holds on the file's SEA.

The script is run with :func:`runpy.run_path` (as ``python examples/own_sea.py``); its
printed gain, damping, spectral radius and chirp error are recomputed from
``examples/own_sea.json`` with python-control and NumPy, not with the library's code.
"""

import json
import re
import runpy
import sys
from contextlib import redirect_stdout
from io import StringIO
from pathlib import Path

import control
import numpy as np
import pytest

EXAMPLE = Path(__file__).parents[2] / "examples" / "own_sea.py"
PLANT = EXAMPLE.with_name("own_sea.json")


@pytest.fixture(name="example", scope="module")
def example_fixture():
    """``(printed text, the script's globals)``."""
    argv, sys.argv = sys.argv, [str(EXAMPLE)]
    out = StringIO()
    try:
        with redirect_stdout(out):
            namespace = runpy.run_path(str(EXAMPLE), run_name="__main__")
    finally:
        sys.argv = argv
    return out.getvalue(), namespace


def numbers(line: str) -> list[float]:
    return [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?", line)]


def test_the_example_prints_three_lines_that_hold_on_its_plant(example):
    text, ns = example
    design_line, check_line, chirp_line = text.strip().splitlines()
    data = json.loads(PLANT.read_text())
    ks, kd = data["spring_stiffness"], ns["RATIO"] * data["spring_stiffness"]
    k1, k2 = numbers(design_line)[:2]
    np.testing.assert_allclose([k1, k2], ns["design"].gain[0], rtol=1e-5)
    # The loop from the file's data with python-control: tau_h = -K_s phi + G1 u,
    # u = K1 tau + K2 e, e = -K_d phi - tau, i.e. u = a tau - K2 K_d phi with a = K1 - K2.
    g1 = control.tf(data["g1"]["num"], data["g1"]["den"])
    we = control.tf(data["weight"]["num"], data["weight"]["den"])
    a = k1 - k2
    t_wu = -(a * ks + k2 * kd) / (1 - a * g1)
    t_we_tilde = we * ((ks - kd) - g1 * t_wu)
    band = np.linspace(0.0, 2 * np.pi * data["band_hz"], 4001)
    peak = np.max(np.abs(t_we_tilde(1j * band)))
    printed_peak = numbers(design_line.split("=")[2])[0]
    assert printed_peak == pytest.approx(peak, rel=1e-3)
    # The poles the gain moves: roots of D1 - a N1; damping 0.126 printed, a stable loop.
    roots = np.roots(np.polysub(data["g1"]["den"], a * np.asarray(data["g1"]["num"])))
    assert roots.real.max() <= -ns["DECAY"] + 1e-6
    damping = np.min(-roots.real / np.abs(roots))
    assert "stable True, certified True" in check_line
    assert numbers(check_line.split("damping")[1])[0] == pytest.approx(damping, abs=6e-4)
    assert damping > 0.1
    # The 1 kHz hold: spectral radius of the exact ZOH loop of G1 (python-control), with the
    # weight's pole e^{-0.1 T} (unobservable from y) the largest.
    g1d = control.ss(control.sample_system(g1, 1.0 / ns["RATE_HZ"], "zoh"))
    radius = max(np.max(np.abs(np.linalg.eigvals(g1d.A + a * g1d.B @ g1d.C))),
                 np.exp(-0.1 / ns["RATE_HZ"]))
    assert numbers(check_line.split("=")[-1])[0] == pytest.approx(radius, abs=2e-6)
    assert radius < 1.0
    # The Drake run (1 kHz controller, 10 s chirp 0 -> 5 Hz of 1 rad): the same samples as
    # the exact ZOH loop phi -> e from python-control algebra, run by forced_response.
    max_error, max_speed = numbers(chirp_line.split("=")[1])[0], numbers(chirp_line)[1]
    assert chirp_line.endswith("stable True") and max_speed < data["speed_limit"]
    g1_held = control.sample_system(g1, 1.0 / ns["RATE_HZ"], "zoh")
    tau = (-ks - g1_held * k2 * kd) / (1 - a * g1_held)
    t = np.arange(0.0, 10.0 + 0.5 / ns["RATE_HZ"], 1.0 / ns["RATE_HZ"])
    phi = np.sin(2 * np.pi * (5.0 / 20.0) * t**2)
    error = -kd * phi - control.forced_response(tau, T=t, U=phi).outputs
    assert max_error == pytest.approx(np.max(np.abs(error)), rel=1e-3)

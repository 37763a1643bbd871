"""``hinfblocks sea design|check|simulate --plant FILE.json``: every number on the file's SEA.

The SEA of issue 11 (not the paper's): G1 = (-0.2s - 500)/(s³ + 120s² + 8000s + 2000),
K_s = 0.1, W_e = (s + 30)/(s + 0.1), band 0-8 Hz. Each figure of the JSON output is recomputed
from the file's data alone, with python-control transfer-function algebra (the loop
u = K1 τ_h + K2 e with τ_h = -K_s φ_h + G1 u, e = -K_d φ_h - τ_h), dense grids refined by a
scalar search, roots of the characteristic polynomial, and python-control's exact
zero-order-hold discretization run by ``forced_response`` for the chirps.
"""

import json

import control
import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from hinfblocks.cli.main import main

PLANT = {"spring_stiffness": 0.1,
         "g1": {"num": [-0.2, -500], "den": [1, 120, 8000, 2000]},
         "weight": {"num": [1, 30], "den": [1, 0.1]},
         "band_hz": 8, "speed_limit": 44}
RATIO = 0.6
#: A stable gain for this SEA (its poles -38.8, -40.6 ± 57.2j) for the cheap checks.
GAIN = [7.293, -370.63]
#: Chirp figures agree to this: python-control's ZOH of G1 (through a transfer-function to
#: state-space conversion, coefficients up to 8000) differs from the library's by ~5e-8 N·m
#: on errors of ~0.04 N·m.
CHIRP_RTOL = 1e-5


@pytest.fixture(name="plant_file")
def plant_file_fixture(tmp_path):
    path = tmp_path / "own_sea.json"
    path.write_text(json.dumps(PLANT))
    return str(path)


def run_json(capsys, argv) -> dict:
    assert main([*argv, "--json"]) == 0, capsys.readouterr().err
    return json.loads(capsys.readouterr().out)


class Loop:
    """The closed loop of the file's SEA for a gain, by python-control algebra."""

    def __init__(self, gain):
        self.ks = PLANT["spring_stiffness"]
        self.kd = RATIO * self.ks
        self.k1, self.k2 = gain
        self.a = self.k1 - self.k2
        self.g1 = control.tf(PLANT["g1"]["num"], PLANT["g1"]["den"])
        self.we = control.tf(PLANT["weight"]["num"], PLANT["weight"]["den"])
        self.t_wu = -(self.a * self.ks + self.k2 * self.kd) / (1 - self.a * self.g1)
        self.t_we = (self.ks - self.kd) - self.g1 * self.t_wu
        self.t_we_tilde = self.we * self.t_we
        self.impedance = self.ks - self.g1 * self.t_wu  # Z = τ_h / (-φ_h)

    def re_z_hat(self, w):
        """Re Ẑ(jω) = Im Z(jω)/ω, for an array of ω (rad/s)."""
        w = np.asarray(w, float)
        return np.imag(self.impedance(1j * w)) / w

    def movable_poles(self):
        return np.roots(np.polysub(PLANT["g1"]["den"], self.a * np.asarray(PLANT["g1"]["num"])))

    def poles(self):  # the movable ones and the weight's (unobservable from y)
        return np.concatenate([self.movable_poles(), np.roots(PLANT["weight"]["den"])])

    def held(self, rate_hz):
        """``(φ_h -> e of the sampled loop, its spectral radius)`` at ``rate_hz``."""
        g1d = control.sample_system(self.g1, 1.0 / rate_hz, "zoh")
        tau = (-self.ks - g1d * self.k2 * self.kd) / (1 - self.a * g1d)
        a_cl = control.ss(g1d).A + self.a * control.ss(g1d).B @ control.ss(g1d).C
        radius = max(np.max(np.abs(np.linalg.eigvals(a_cl))),
                     *np.exp(np.roots(PLANT["weight"]["den"]).real / rate_hz))
        return -self.kd - tau, radius

    def chirp(self, rate_hz, duration, end_hz=5.0):
        """The sampled chirp's errors and commands at t = kT (no speed limit)."""
        t_we, _ = self.held(rate_hz)
        g1d = control.sample_system(self.g1, 1.0 / rate_hz, "zoh")
        t_wu = -(self.a * self.ks + self.k2 * self.kd) / (1 - self.a * g1d)
        t = np.arange(0.0, duration + 0.5 / rate_hz, 1.0 / rate_hz)
        phi = np.sin(2 * np.pi * end_hz / (2 * duration) * t**2)
        error = control.forced_response(t_we, T=t, U=phi).outputs
        speed = control.forced_response(t_wu, T=t, U=phi).outputs
        return error, speed


def refined_extremum(f, grid, sign=1.0):
    """``(value, where)`` of the max (sign 1) or min (sign -1) of f on a grid, refined by a
    bounded scalar search between the best point's neighbours (f takes arrays)."""
    values = np.asarray(f(grid), float) * sign
    i = int(np.argmax(values))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    best = minimize_scalar(lambda w: -sign * float(f(np.array([w]))[0]), bounds=(lo, hi),
                           method="bounded", options={"xatol": 1e-12})
    if -best.fun > values[i]:
        return sign * -best.fun, best.x
    return sign * values[i], grid[i]


def magnitude(system):
    """``ω -> |G(jω)|`` on arrays, for a python-control transfer function."""
    return lambda w: np.abs(system(1j * np.asarray(w, float)))


def pairs_close(json_pairs, expected, rtol=1e-7):
    got = np.sort_complex(np.array([complex(re, im) for re, im in json_pairs]))
    np.testing.assert_allclose(got, np.sort_complex(expected), rtol=rtol, atol=1e-8)


def assert_lab(lab, loop, rate_hz, omega_l):
    roots = loop.movable_poles()
    zeta = -roots.real / np.abs(roots)
    assert lab["min_damping_ratio"] == pytest.approx(zeta.min(), rel=1e-7)
    assert lab["slowest_decay_rate"] == pytest.approx(-roots.real.max(), rel=1e-7)
    peak, where = refined_extremum(magnitude(loop.t_we_tilde),
                                   np.geomspace(omega_l, 1e5, 6001))
    assert lab["out_of_band_peak"] == pytest.approx(peak, rel=1e-7)
    assert lab["out_of_band_frequency"] == pytest.approx(where, rel=1e-4)
    _, radius = loop.held(rate_hz)
    assert lab["rate_hz"] == rate_hz
    assert lab["sampled_spectral_radius"] == pytest.approx(radius, rel=1e-10)
    assert lab["sampled_stable"] is bool(radius < 1.0)


def test_check_runs_on_the_files_sea(capsys, plant_file):
    out = run_json(capsys, ["sea", "check", f"--gain={GAIN[0]},{GAIN[1]}", "--stiffness-ratio",
                            str(RATIO), "--plant", plant_file])
    loop = Loop(GAIN)
    omega_l = 2 * np.pi * PLANT["band_hz"]
    assert out["band_hz"] == PLANT["band_hz"] and out["plant"]["source"] == plant_file
    peak, _ = refined_extremum(magnitude(loop.t_we_tilde),
                               np.linspace(0.0, omega_l, 2001))
    assert out["band_peak"] == pytest.approx(peak, rel=1e-7)
    for key, system in (("e_tilde", loop.t_we_tilde), ("e", loop.t_we), ("u", loop.t_wu)):
        assert out["at_band_edge"][key] == pytest.approx(abs(system(1j * omega_l)), rel=1e-9)
    pairs_close(out["movable_poles"], loop.movable_poles())
    pairs_close(out["poles"], loop.poles())
    assert out["stable"] and out["certified"] and out["decay_ok"]
    assert_lab(out["lab"], loop, 2000.0, omega_l)


def test_simulate_runs_on_the_files_sea_with_its_speed_limit(capsys, plant_file):
    out = run_json(capsys, ["sea", "simulate", "--gain", f"{GAIN[0]},{GAIN[1]}",
                            "--stiffness-ratio", str(RATIO), "--plant", plant_file, "--rate",
                            "2000", "--duration", "1"])
    error, speed = Loop(GAIN).chirp(2000.0, 1.0)
    assert np.max(np.abs(speed)) < PLANT["speed_limit"]  # the limit never acts: linear
    assert out["speed_limit"] == PLANT["speed_limit"]
    assert out["max_abs_error"] == pytest.approx(np.max(np.abs(error)), rel=CHIRP_RTOL)
    assert out["sum_sq_error"] == pytest.approx(np.sum(error**2), rel=CHIRP_RTOL)
    assert out["max_abs_speed"] == pytest.approx(np.max(np.abs(speed)), rel=CHIRP_RTOL)
    pairs_close(out["poles"], Loop(GAIN).movable_poles(), rtol=1e-6)


@pytest.mark.slow
def test_design_every_number_on_the_files_sea(capsys, plant_file):
    out = run_json(capsys, ["sea", "design", "--stiffness-ratio", str(RATIO), "--plant",
                            plant_file])
    loop = Loop(out["gain"])
    omega_l = 2 * np.pi * PLANT["band_hz"]
    assert out["plant"] == {**PLANT, "band_hz": 8.0, "speed_limit": 44.0,
                            "g1": {k: [float(c) for c in v] for k, v in PLANT["g1"].items()},
                            "weight": {k: [float(c) for c in v]
                                       for k, v in PLANT["weight"].items()},
                            "source": plant_file}
    # The design: its band peak, the certified level above it, the poles it moved.
    peak, _ = refined_extremum(magnitude(loop.t_we_tilde),
                               np.linspace(0.0, omega_l, 4001))
    assert out["band_peak"] == pytest.approx(peak, rel=1e-7)
    assert out["band_peak"] <= out["claimed_bound"] <= out["band_peak"] * 1.01
    for key, system in (("e_tilde", loop.t_we_tilde), ("e", loop.t_we), ("u", loop.t_wu)):
        assert out["at_band_edge"][key] == pytest.approx(abs(system(1j * omega_l)), rel=1e-9)
    pairs_close(out["poles"], loop.poles())
    pairs_close(out["movable_poles"], loop.movable_poles())
    assert loop.movable_poles().real.max() <= -out["decay"] + 1e-6
    # The chirp (2 kHz hold, 10 s): the sampled loop's samples; unstable at 2 kHz, and said so.
    error, speed = loop.chirp(2000.0, 10.0)
    chirp = out["chirp"]
    assert chirp["max_abs_error"] == pytest.approx(np.max(np.abs(error)), rel=CHIRP_RTOL)
    assert chirp["sum_sq_error"] == pytest.approx(np.sum(error**2), rel=CHIRP_RTOL)
    assert chirp["max_abs_speed"] == pytest.approx(np.max(np.abs(speed)), rel=CHIRP_RTOL)
    assert chirp["stable"] is False and loop.held(2000.0)[1] > 1.0
    # The port Ẑ = Z/s: Re Ẑ(jω) = Im Z(jω)/ω, on the band and everywhere, and where the
    # sign of Im[N1 conj(D1)] flips.
    re_z_hat = loop.re_z_hat
    band_min, _ = refined_extremum(re_z_hat, np.linspace(1e-7, omega_l, 4001), sign=-1.0)
    passivity = out["passivity"]
    assert passivity["band"]["grid_min_real"] == pytest.approx(band_min, rel=1e-6)
    # "all": a grid minimum (6000 log-spaced points, 1e-4 to 1e6 rad/s): on that grid exactly,
    # and within 0.2 % above the true minimum.
    grid = np.geomspace(1e-4, 1e6, 6000)
    on_grid = re_z_hat(grid)
    assert passivity["all"]["grid_min_real"] == pytest.approx(on_grid.min(), rel=1e-6)
    assert passivity["all"]["grid_min_frequency"] == pytest.approx(grid[on_grid.argmin()],
                                                                   rel=1e-9)
    true_min, where = refined_extremum(re_z_hat, grid, sign=-1.0)
    assert true_min <= passivity["all"]["grid_min_real"] <= true_min * (1 - 2e-3)
    assert passivity["all"]["grid_min_frequency"] == pytest.approx(where, rel=2e-3)
    assert passivity["band"]["certified"] and not passivity["all"]["certified"]

    def im_n_conj_d(w):
        return np.imag(np.polyval(PLANT["g1"]["num"], 1j * w)
                       * np.conj(np.polyval(PLANT["g1"]["den"], 1j * w)))

    assert passivity["crossover_rad_s"] == pytest.approx(brentq(im_n_conj_d, 10.0, 1e3),
                                                         rel=1e-9)
    assert_lab(out["lab"], loop, 2000.0, omega_l)
    assert out["lab"]["sampled_stable"] is False and out["lab"]["warnings"]


@pytest.mark.slow
def test_a_plant_set_is_around_the_files_sea(capsys, plant_file, tmp_path):
    box = run_json(capsys, ["sea", "design", "--stiffness-ratio", str(RATIO), "--plant",
                            plant_file, "--spring-tolerance", "0.1", "--samples", "4",
                            "--no-simulate"])
    listed = tmp_path / "plants.json"
    listed.write_text(json.dumps([{"spring_factor": 1.1}, {"spring_factor": 0.9}]))
    listing = run_json(capsys, ["sea", "design", "--stiffness-ratio", str(RATIO), "--plant",
                                plant_file, "--plants", str(listed), "--no-simulate"])
    for out in (box, listing):
        assert out["robust"]["design_plants"] == 3  # the file's SEA first, then 0.9 and 1.1
        loop = Loop(out["gain"])
        pairs_close(out["movable_poles"], loop.movable_poles())  # the file's SEA, not scaled
        band_min, _ = refined_extremum(loop.re_z_hat,
                                       np.linspace(1e-7, 2 * np.pi * PLANT["band_hz"], 4001),
                                       sign=-1.0)
        assert out["passivity"]["band"]["grid_min_real"] == pytest.approx(band_min, rel=1e-4)

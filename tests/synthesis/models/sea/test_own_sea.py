"""A user's SEA: SeaParameters from transfer functions, the weight and band of sea_problem, and
the plant file (synthesis/models/sea/plant_file.py)."""

import json

import control
import numpy as np
import pytest
from scipy import signal

from hinfblocks.synthesis.models.sea.model import (
    WEIGHT_DENOMINATOR,
    WEIGHT_NUMERATOR,
    SeaParameters,
    SeaSpecification,
    weight,
    weight_coefficients,
)
from hinfblocks.synthesis.models.sea.plant_file import (
    SeaSetup,
    load_sea_setup,
    sea_setup_from_dict,
)
from hinfblocks.synthesis.models.sea.problems import sea_problem

NUM, DEN = (-0.2, -500.0), (1.0, 120.0, 8000.0, 2000.0)
FILE = {"spring_stiffness": 0.1, "g1": {"num": [-0.2, -500], "den": [1, 120, 8000, 2000]},
        "weight": {"num": [1, 30], "den": [1, 0.1]}, "band_hz": 8, "speed_limit": 44}


@pytest.mark.parametrize("g1", [(NUM, DEN), (list(NUM), np.array(DEN)), control.tf(NUM, DEN),
                                signal.TransferFunction(NUM, DEN), signal.lti(NUM, DEN)],
                         ids=["tuple", "list-array", "python-control", "scipy-tf", "scipy-lti"])
def test_parameters_from_a_transfer_function(g1):
    sea = SeaParameters.from_transfer_function(0.1, g1)
    assert sea == SeaParameters(0.1, NUM, DEN)
    s = 1j * np.geomspace(0.1, 1e3, 7)
    expected = np.polyval(NUM, s) / np.polyval(DEN, s)
    np.testing.assert_allclose(sea.g1().evaluate(s[3])[0, 0], expected[3], rtol=1e-12)


@pytest.mark.parametrize("args, error, match", [
    ((0.1, control.tf(NUM, DEN)), TypeError,
     r"g1_numerator must be a sequence of numbers .* got TransferFunction .*from_transfer_func"),
    ((0.1, NUM, "abc"), TypeError, "g1_denominator must be a sequence of numbers"),
    ((0.1, [[1.0, 2.0]], DEN), TypeError, r"g1_numerator must be a 1-D sequence"),
    (("0.1", NUM, DEN), TypeError, r"spring_stiffness must be a number in N·m/rad; got str"),
    ((-0.1, NUM, DEN), ValueError, "spring_stiffness must be a positive finite"),
    ((0.1, (1.0, 2.0, 3.0), (1.0, 2.0, 3.0)), ValueError, "G1 must be strictly proper"),
    ((0.1, (np.nan, 1.0), DEN), ValueError, "G1 coefficients must be finite"),
])
def test_bad_parameters(args, error, match):
    with pytest.raises(error, match=match):
        SeaParameters(*args)


def test_from_transfer_function_refuses_other_objects():
    with pytest.raises(TypeError, match="expected a SISO transfer function.*got int"):
        SeaParameters.from_transfer_function(0.1, 3)


def test_the_weight_and_band_reach_the_plant():
    """w -> e_tilde with u = 0 is (K_s - K_d) W_e(s): the weight given, not the paper's."""
    sea = SeaParameters(0.1, NUM, DEN)
    cases = [(([1, 30], [1, 0.1]), ((1.0, 30.0), (1.0, 0.1))),
             (control.tf([1, 30], [1, 0.1]), ((1.0, 30.0), (1.0, 0.1))),
             (None, (WEIGHT_NUMERATOR, WEIGHT_DENOMINATOR))]
    for given, (num, den) in cases:
        problem = sea_problem(0.6, params=sea, weight=given, band_hz=8.0)
        channel = problem.plant.subsystem(["e_tilde"], ["w"])
        s = 1j * np.array([0.0, 3.0, 50.0, 700.0])
        np.testing.assert_allclose([channel.evaluate(x)[0, 0] for x in s],
                                   0.4 * 0.1 * np.polyval(num, s) / np.polyval(den, s),
                                   rtol=1e-9)
        assert problem.objective.range.omega1 == pytest.approx(2 * np.pi * 8.0)


@pytest.mark.parametrize("weight_given, error, match", [
    (([1, 30], [1, -0.1]), ValueError, r"W_e must be stable; its poles are \[0.1\]"),
    (([1, 0, 30], [1, 0.1]), ValueError, "W_e must be proper"),
    ("1/(s+1)", TypeError, "expected a SISO transfer function"),
    (([1, np.inf], [1, 1]), ValueError, "must be finite"),
])
def test_bad_weights(weight_given, error, match):
    with pytest.raises(error, match=match):
        sea_problem(0.6, weight=weight_given)
    with pytest.raises(error, match=match):
        weight_coefficients(weight_given)


def test_specification_defaults_are_the_papers():
    spec = SeaSpecification()
    assert (spec.weight_numerator, spec.weight_denominator) == (WEIGHT_NUMERATOR,
                                                                WEIGHT_DENOMINATOR)
    assert (spec.band_hz, spec.speed_limit) == (5.0, 44.0)
    assert weight().evaluate(0.0)[0, 0] == pytest.approx(60.0 / 0.3)
    custom = SeaSpecification.from_weight(control.tf([1, 30], [1, 0.1]), 8, None)
    assert weight(custom).evaluate(0.0)[0, 0] == pytest.approx(300.0)
    with pytest.raises(ValueError, match="band_hz must be a positive finite Hz"):
        SeaSpecification(band_hz=-1.0)


def test_a_plant_file_round_trips(tmp_path):
    path = tmp_path / "sea.json"
    path.write_text(json.dumps(FILE))
    setup = load_sea_setup(path)
    assert setup.params == SeaParameters(0.1, NUM, DEN)
    assert setup.specification == SeaSpecification((1.0, 30.0), (1.0, 0.1), 8.0, 44.0)
    assert setup.source == str(path)
    written = setup.to_dict()
    assert written.pop("source") == str(path)
    assert sea_setup_from_dict(written) == SeaSetup(setup.params, setup.specification)


def test_a_minimal_plant_file_takes_the_papers_settings():
    setup = sea_setup_from_dict({"spring_stiffness": 0.1, "g1": FILE["g1"]})
    assert setup.specification == SeaSpecification()
    assert sea_setup_from_dict({**FILE, "speed_limit": None}).specification.speed_limit is None


@pytest.mark.parametrize("change, match", [
    ({"mass": 1.0}, r"unknown keys \['mass'\]"),
    ({"g1": None}, r"'g1' must be an object"),
    ({"g1": {"num": [1.0]}}, r"'g1' needs exactly the keys 'num' and 'den'; missing \['den'\]"),
    ({"g1": {"num": [1.0], "den": [1, 2], "dt": 0}}, r"unknown \['dt'\]"),
    ({"g1": {"num": [], "den": [1, 2]}}, r"'g1.num' must be a non-empty list"),
    ({"g1": {"num": [-0.2, -500, 1, 2], "den": [1, 120, 8000, 2000]}},
     "G1 must be strictly proper"),
    ({"g1": {"num": ["1"], "den": [1, 2]}}, r"'g1.num\[0\]' must be a number; got \"1\""),
    ({"spring_stiffness": True}, r"'spring_stiffness' must be a number; got true"),
    ({"spring_stiffness": float("nan")}, r"'spring_stiffness' must be finite"),
    ({"spring_stiffness": 0}, "spring_stiffness must be a positive finite"),
    ({"weight": {"num": [1, 30], "den": [1, -0.1]}}, "the weight W_e must be stable"),
    ({"weight": {"num": [1, 0, 0], "den": [1, 0.1]}}, "the weight W_e must be proper"),
    ({"band_hz": "8"}, r"'band_hz' must be a number; got \"8\""),
    ({"band_hz": float("inf")}, r"'band_hz' must be finite"),
    ({"speed_limit": -1}, "speed_limit must be a positive finite rad/s"),
    ({"speed_limit": [44]}, r"'speed_limit' must be a number or null"),
])
def test_bad_plant_files(change, match):
    with pytest.raises(ValueError, match=match):
        sea_setup_from_dict({**FILE, **change})


def test_a_plant_file_needs_an_object_with_the_required_keys(tmp_path):
    with pytest.raises(ValueError, match=r"missing keys \['g1'\]"):
        sea_setup_from_dict({"spring_stiffness": 0.1})
    with pytest.raises(ValueError, match="one JSON object; got list"):
        sea_setup_from_dict([FILE])
    path = tmp_path / "bad.json"
    path.write_text("{")
    with pytest.raises(ValueError, match=r"bad.json: not JSON"):
        load_sea_setup(path)


def test_an_unstable_g1_keeps_its_canonical_realization():
    """No balanced realization exists: the plant is the canonical one, the same map."""
    from hinfblocks.synthesis.models.sea.plant import sea_generalized_plant

    unstable = SeaParameters(0.05, (-300.0,), (1.0, 50.0, -2000.0))
    plant = sea_generalized_plant(stiffness_ratio=0.5, params=unstable)
    canonical = sea_generalized_plant(stiffness_ratio=0.5, params=unstable, balanced=False)
    np.testing.assert_array_equal(plant.system.A, canonical.system.A)
    channel = plant.subsystem(["y"], ["u"])
    s = 3.0j
    g1 = -300.0 / (s**2 + 50.0 * s - 2000.0)
    np.testing.assert_allclose(channel.evaluate(s)[:, 0], [g1, -g1], rtol=1e-12)

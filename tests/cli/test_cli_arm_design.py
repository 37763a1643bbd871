"""``hinfblocks arm design`` and ``arm simulate``: JSON keys; F_l(K, r) rebuilt from the JSON."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

from hinfblocks.cli.main import main
from hinfblocks.synthesis.models.arm.design import DEFAULT_ARM_BACKOFF, PAPER_GAMMA
from hinfblocks.synthesis.models.arm.plant import arm_generalized_plant
from hinfblocks.synthesis.systems.lti import StateSpace
from hinfblocks.synthesis.systems.norms import hinf_norm
from hinfblocks.synthesis.systems.plant import lft_lower, lft_upper

pytestmark = pytest.mark.usefixtures("shared_arm_design")


@pytest.fixture(scope="module")
def design_json(shared_arm_design):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["arm", "design", "--json"]) == 0
    return json.loads(out.getvalue())


def run_json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def frozen_from_json(controller: dict, r: float) -> StateSpace:
    """F_l(K, r) by hand from AK, BK, CK, DK with inputs [y, w_Kr], outputs [u, z_Kr]."""
    AK, BK, CK, DK = (np.asarray(controller[k]) for k in ("AK", "BK", "CK", "DK"))
    k, ny, nu = controller["n_r"], BK.shape[1] - controller["n_r"], CK.shape[0] - controller["n_r"]
    S = np.linalg.inv(np.eye(k) - r * DK[nu:, ny:])
    left = np.vstack([BK[:, ny:], DK[:nu, ny:]])
    right = np.hstack([CK[nu:], DK[nu:, :ny]])
    M = np.block([[AK, BK[:, :ny]], [CK[:nu], DK[:nu, :ny]]]) + r * left @ S @ right
    n = AK.shape[0]
    return StateSpace(M[:n, :n], M[:n, n:], M[n:, :n], M[n:, n:])


def test_design_json_keys_and_values(design_json):
    s = design_json
    for key in ("gamma_optimal", "gamma_design", "frozen_worst_norm", "lti_robust_gamma",
                "design_time_s", "controller", "dc_lower_bound", "paper_gamma"):
        assert key in s
    assert s["gamma_design"] == pytest.approx(DEFAULT_ARM_BACKOFF * s["gamma_optimal"])
    assert s["paper_gamma"] == PAPER_GAMMA < s["dc_lower_bound_r0"]
    assert s["dc_lower_bound_r0"] < s["dc_lower_bound"] < s["gamma_optimal"]
    assert s["frozen_worst_norm"] <= s["gamma_design"]
    assert s["gamma_optimal"] < s["lti_robust_gamma"]
    assert s["frozen_points"] >= 41
    assert s["controller"]["n_r"] == 2
    # The robust LTI baseline is stated as what it is: a search's upper bound.
    assert "upper bound" in s["lti_robust_bound"]
    assert s["lti_robust_scalings_evaluated"] > s["lti_robust_grid_scalings"] > 0
    L = np.asarray(s["lti_robust_scaling"])
    assert L.shape == (2, 2) and np.linalg.eigvalsh(L).min() > 0


def test_controller_rebuilt_from_json_meets_the_bound(design_json):
    plant = arm_generalized_plant()
    for r in (-1.0, -0.3, 0.55, 1.0):
        K = frozen_from_json(design_json["controller"], r)
        loop = lft_lower(lft_upper(plant, r * np.eye(2)), K).subsystem(["z"], ["w"])
        assert loop.is_stable()
        assert hinf_norm(loop).upper <= design_json["gamma_design"] * (1 + 1e-6)


def test_design_table_mentions_the_papers_gamma(capsys):
    assert main(["arm", "design"]) == 0
    text = capsys.readouterr().out
    assert "approximate LFT" in text and str(PAPER_GAMMA) in text and "robust LTI" in text
    assert "upper bound" in text


@pytest.mark.slow
def test_exact_design_table(capsys):
    assert main(["arm", "design", "--exact"]) == 0
    text = capsys.readouterr().out
    assert "exact LFT" in text and str(PAPER_GAMMA) in text and "robust LTI" in text


def test_simulate_json_and_plot(capsys, tmp_path):
    path = tmp_path / "fig4.png"
    s = run_json(capsys, ["arm", "simulate", "--controller", "lti", "--json", "--plot", str(path)])
    assert path.exists() and path.stat().st_size > 10_000
    assert s["controller"] == "lti" and set(s["both"]) == {"lpv", "lti"}
    assert len(s["joints"]) == 2
    for key in ("rms_error_rad", "overshoot_percent", "rise_time_s", "max_abs_torque_Nm"):
        assert key in s["joints"][0]
    assert 0.87 < s["r_range"][0] <= s["r_range"][1] <= 1.0


def test_bad_backoff(capsys):
    with pytest.raises(SystemExit):
        main(["arm", "design", "--backoff", "0.9"])
    assert "--backoff must be >= 1" in capsys.readouterr().err

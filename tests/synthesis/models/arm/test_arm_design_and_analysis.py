"""The arm's designs (scheduled, robust LTI, nominal) and the studies of the reproduction, against
independent computations: a hand-built closed loop, the LMI optimum, the equations at b = 0."""

from __future__ import annotations

import numpy as np
import pytest

from hinfblocks.synthesis.errors import SynthesisError
from hinfblocks.synthesis.lpv.synthesis import lft_synthesis
from hinfblocks.synthesis.models.arm.analysis import (
    SENSITIVITY_OMEGAS,
    reference_r_range,
    torque_sensitivity,
    velocity_term_study,
)
from hinfblocks.synthesis.models.arm.design import PAPER_GAMMA, design_arm, rejects_gamma
from hinfblocks.synthesis.models.arm.model import ArmParameters
from hinfblocks.synthesis.models.arm.plant import arm_generalized_plant
from hinfblocks.synthesis.systems.lti import StateSpace
from hinfblocks.synthesis.systems.plant import lft_upper


def hand_built_sensitivity(plant, K: StateSpace, r: float, omega: float) -> float:
    """|θ1/d1|(jω) from the loop matrices written out: x' = A x + B_u (u + e1 d), y = C_y x,
    u = K y (the plant has D_yu = 0 and D_yw multiplies w only)."""
    frozen = lft_upper(plant, r * np.eye(2))
    A, Bu, Cy, n = frozen.A, frozen.B("u"), frozen.C("y"), frozen.n_states
    Acl = np.block([[A + Bu @ K.D @ Cy, Bu @ K.C], [K.B @ Cy, K.A]])
    b = np.concatenate([Bu[:, 0], np.zeros(K.n_states)])
    c = np.concatenate([np.eye(1, n)[0], np.zeros(K.n_states)])
    return float(abs(c @ np.linalg.solve(1j * omega * np.eye(len(b)) - Acl, b)))


@pytest.mark.parametrize("kind", ["scheduled", "robust"])
def test_torque_sensitivity_matches_a_hand_built_loop(arm_designs, kind):
    plant = arm_generalized_plant()
    controller = getattr(arm_designs, kind).controller
    for r in (0.0, 0.7):
        K = controller.frozen(r) if kind == "scheduled" else controller
        ours = torque_sensitivity(plant, controller, r, SENSITIVITY_OMEGAS)
        theirs = [hand_built_sensitivity(plant, K, r, w) for w in SENSITIVITY_OMEGAS]
        np.testing.assert_allclose(ours, theirs, rtol=1e-10)


def test_velocity_terms_vanish_without_coupling(arm_designs):
    """With b = 0 the velocity terms h of eq. (1) are identically zero: both runs coincide and
    the error h causes is zero, while the run itself tracks (finite, nonzero error)."""
    from hinfblocks.diagrams.arm_loop import sweep_manoeuvre

    params = ArmParameters(b=0.0)
    study = velocity_term_study(arm_generalized_plant(), arm_designs.robust.controller,
                                sweep_manoeuvre(duration=4.0), params, samples=401)
    assert study["h1_max_Nm"] == 0.0 and study["joint1_rms_error_caused_by_h"] == 0.0
    np.testing.assert_allclose(study["rms_scipy"], study["rms_without_velocity_terms"])
    assert 0 < study["rms_scipy"][0] < 1
    assert set(study["torque_sensitivity_r0"]) == {f"{w:g} rad/s" for w in SENSITIVITY_OMEGAS}


def test_reference_r_range_of_the_papers_manoeuvre():
    """Joint 1 a ±0.5 square wave about 0.5 and joint 2 0.5 + 0.5 sin: θ2d − θ1d ∈ [−0.5, 0.5]
    (reached at t = 0 and where sin = ±1), so r = cos(θ2d − θ1d) spans [cos 0.5, 1]."""
    from hinfblocks.diagrams.arm_loop import ArmManoeuvre

    low, high = reference_r_range(ArmManoeuvre())
    assert low == pytest.approx(np.cos(0.5), abs=1e-6) and high == pytest.approx(1.0)


def test_designs_and_the_papers_gamma(arm_designs):
    """The scheduled optimum is below the robust LTI one (an LTI controller is a scheduled one
    ignoring r) and above the nominal r = 0 optimum; the paper's γ is refused exactly as
    lft_synthesis refuses it."""
    scheduled, robust = arm_designs.scheduled, arm_designs.robust
    assert arm_designs.nominal_gamma < scheduled.gamma_optimal < robust.gamma_optimal
    assert rejects_gamma(scheduled) and not rejects_gamma(scheduled, 2 * scheduled.gamma_optimal)
    with pytest.raises(SynthesisError, match="below the feasible optimum"):
        lft_synthesis(arm_generalized_plant(), gamma=PAPER_GAMMA)


def test_design_without_the_lti_baselines():
    designs = design_arm(exact=False, backoff=1.2, with_lti=False)
    assert designs.robust is None and np.isnan(designs.nominal_gamma)
    assert designs.scheduled.design_level == pytest.approx(1.2 * designs.scheduled.gamma_optimal)

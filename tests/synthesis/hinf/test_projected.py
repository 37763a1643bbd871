"""LTI H∞ synthesis by projected LMIs: optimum against python-control's Riccati hinfsyn, errors."""

from __future__ import annotations

import numpy as np
import pytest

from hinfblocks.synthesis.errors import SynthesisError
from hinfblocks.synthesis.hinf.projected import (
    hinf_lmi_synthesis,
    reconstruct_lyapunov,
    scaled_closed_loop_norm,
)
from hinfblocks.synthesis.models.arm.plant import arm_generalized_plant
from hinfblocks.synthesis.systems.lti import StateSpace
from hinfblocks.synthesis.systems.norms import hinf_norm
from hinfblocks.synthesis.systems.plant import GeneralizedPlant, lft_lower, lft_upper

#: The LMI optimum is an infimum reached only as Y grows without bound; with
#: the norm cap 1e6 and Clarabel's accuracy there (optimal_inaccurate) it
#: agrees with the Riccati bisection to about 3e-5 relative on these plants.
RICCATI_RTOL = 2e-4


def arm_at_zero() -> GeneralizedPlant:
    """The arm's eq. (5) plant frozen at r = 0 (decoupled double integrators)."""
    return lft_upper(arm_generalized_plant(), np.zeros((2, 2)))


def random_plant(seed: int) -> GeneralizedPlant:
    """A random regular H∞ problem: D12 full column rank, D21 full row rank, D11 = 0."""
    rng = np.random.default_rng(seed)
    n, m1, m2, p1, p2 = 4, 2, 1, 2, 1
    A = rng.normal(size=(n, n))
    B1, B2 = rng.normal(size=(n, m1)), rng.normal(size=(n, m2))
    C1, C2 = rng.normal(size=(p1, n)), rng.normal(size=(p2, n))
    D12 = np.vstack([np.zeros((p1 - m2, m2)), np.eye(m2)])
    D21 = np.hstack([np.zeros((p2, m1 - p2)), np.eye(p2)])
    return GeneralizedPlant.from_blocks(
        A, B={"w": B1, "u": B2}, C={"z": C1, "y": C2},
        D={("z", "u"): D12, ("y", "w"): D21},
        inputs=[("w", m1), ("u", m2)], outputs=[("z", p1), ("y", p2)])


def riccati_gamma(plant: GeneralizedPlant) -> float:
    control = pytest.importorskip("control")
    pytest.importorskip("slycot")
    sys = control.ss(plant.A, plant.system.B, plant.system.C, plant.system.D)
    _, _, gamma, _ = control.hinfsyn(sys, plant.size("y"), plant.size("u"))
    return float(gamma)


@pytest.mark.parametrize("make", [arm_at_zero, lambda: random_plant(3), lambda: random_plant(5)],
                         ids=["arm_r0", "random3", "random5"])
def test_lmi_optimum_matches_riccati_hinfsyn(make):
    plant = make()
    design = hinf_lmi_synthesis(plant, backoff=1.05)
    reference = riccati_gamma(plant)
    assert design.gamma_optimal == pytest.approx(reference, rel=RICCATI_RTOL)
    # The rebuilt controller is checked here again, from its matrices alone.
    loop = lft_lower(plant, design.controller).system
    assert loop.is_stable()
    norm = hinf_norm(loop).upper
    assert reference <= norm <= design.design_level * (1 + 1e-6)


def test_arm_r0_lower_bound_from_dc():
    """At r = 0 any stabilizing controller holds u(0) = -diag(a, c) w, so ||T_zw|| >= 1.2 a."""
    design = hinf_lmi_synthesis(arm_at_zero(), backoff=1.05)
    assert design.gamma_optimal > 1.2 * 5.6794
    dc = design.closed_loop.evaluate(0.0)
    # Torque rows of z at DC: sqrt(rho) * u = -1.2 * diag(a, c) w.
    np.testing.assert_allclose(dc[4:6], -1.2 * np.diag([5.6794, 1.7985]), rtol=1e-6, atol=1e-6)


def test_reconstruction_has_the_required_blocks():
    rng = np.random.default_rng(0)
    G = rng.normal(size=(3, 3))
    X = G @ G.T + np.eye(3)
    Y = np.linalg.inv(X) + 0.3 * np.eye(3) + 0.1 * np.ones((3, 3))
    X_cl = reconstruct_lyapunov(X, Y)
    assert np.linalg.eigvalsh(X_cl).min() > 0
    np.testing.assert_allclose(X_cl[:3, :3], Y, atol=1e-12)
    np.testing.assert_allclose(np.linalg.inv(X_cl)[:3, :3], X, rtol=1e-9, atol=1e-9)


def test_reconstruction_rejects_an_infeasible_coupling():
    with pytest.raises(SynthesisError, match="not positive semidefinite"):
        reconstruct_lyapunov(np.eye(2), 0.5 * np.eye(2))


def test_fixed_scaling_design_satisfies_the_scaled_bound():
    plant = arm_generalized_plant()
    L = np.diag([0.3, 0.6])
    design = hinf_lmi_synthesis(plant, scaled=("z_r", "w_r"), scaling=L, backoff=1.05)
    norm = scaled_closed_loop_norm(design.closed_loop, L, design.design_level)
    assert norm == pytest.approx(design.verified_value)
    assert norm <= design.design_level * (1 + 1e-6)
    # The scaled bound implies the small-gain bound on the parameter channel:
    # ||L^1/2 T_rr L^-1/2|| < 1, i.e. the loop w_r = r z_r is stable for |r| <= 1.
    for r in (-1.0, 1.0):
        frozen = lft_upper(plant, r * np.eye(2))
        assert lft_lower(frozen, design.controller).system.is_stable()


def test_gamma_below_the_optimum_is_refused_with_the_optimum():
    plant = arm_at_zero()
    optimum = hinf_lmi_synthesis(plant).gamma_optimal
    with pytest.raises(SynthesisError, match=r"below the feasible optimum γ_opt = 12\.2"):
        hinf_lmi_synthesis(plant, gamma=0.9 * optimum)


def test_unstabilizable_plant_reports_what_was_tried():
    plant = GeneralizedPlant.from_blocks(
        np.diag([1.0, -1.0]), B={"w": [[1.0], [1.0]], "u": [[0.0], [1.0]]},
        C={"z": [[1.0, 0.0], [0.0, 0.0]], "y": [[1.0, 1.0]]},
        D={("z", "u"): [[0.0], [1.0]], ("y", "w"): [[1.0]]},
        inputs=[("w", 1), ("u", 1)], outputs=[("z", 2), ("y", 1)])
    with pytest.raises(SynthesisError, match=r"tried tol_feas = tol_gap in \[1e-09, 1e-07\]"):
        hinf_lmi_synthesis(plant)


@pytest.mark.parametrize("kwargs, message", [
    (dict(backoff=0.9), "backoff must be >= 1"),
    (dict(scaled=("z_r", "w_r")), "give both scaled"),
    (dict(scaled=("z_r", "w_r"), scaling=np.eye(3)), r"scaling must be 2 x 2"),
])
def test_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        hinf_lmi_synthesis(arm_generalized_plant() if "scaled" in kwargs else arm_at_zero(),
                           **kwargs)


def test_direct_feedthrough_measurement_is_refused():
    plant = GeneralizedPlant.from_blocks(
        [[-1.0]], B={"w": [[1.0]], "u": [[1.0]]}, C={"z": [[1.0]], "y": [[1.0]]},
        D={("z", "u"): [[1.0]], ("y", "w"): [[1.0]], ("y", "u"): [[0.5]]},
        inputs=[("w", 1), ("u", 1)], outputs=[("z", 1), ("y", 1)])
    with pytest.raises(ValueError, match="strictly proper measurement"):
        hinf_lmi_synthesis(plant)


def test_scaled_norm_needs_a_positive_definite_scaling():
    sys = StateSpace([[-1.0]], [[1.0, 1.0]], [[1.0], [1.0]], np.zeros((2, 2)))
    with pytest.raises(ValueError, match="positive definite"):
        scaled_closed_loop_norm(sys, np.array([[-1.0]]), 1.0)


def test_riccati_controller_at_its_optimum_is_degenerate_but_ours_is_not():
    """Why the LTI designs go through the LMIs: at the optimal γ hinfsyn's controller leaves a
    closed-loop pole on the imaginary axis (here at +5e-11); the LMI controller at a 5% back-off
    is strictly stable with a verified norm."""
    control = pytest.importorskip("control")
    pytest.importorskip("slycot")
    plant = arm_at_zero()
    sys = control.ss(plant.A, plant.system.B, plant.system.C, plant.system.D)
    K, _, _, _ = control.hinfsyn(sys, 2, 2)
    riccati_loop = lft_lower(plant, StateSpace(K.A, K.B, K.C, K.D)).system
    assert riccati_loop.spectral_abscissa() > -1e-6
    ours = hinf_lmi_synthesis(plant, backoff=1.05)
    assert ours.closed_loop.spectral_abscissa() < -0.1


def test_design_has_the_common_result_shape():
    """The Design fields: poles are the verified closed loop's, every SDP is counted once
    (γ minimization, largest margin, central solution, controller LMI), strict JSON."""
    import json

    from hinfblocks.synthesis.lmi.sdp import SolverStats

    design = hinf_lmi_synthesis(random_plant(3), backoff=1.05)
    np.testing.assert_allclose(np.sort_complex(design.poles),
                               np.sort_complex(np.linalg.eigvals(design.closed_loop.A)))
    assert design.stable and design.poles.real.max() < 0
    assert isinstance(design.solver_stats, SolverStats) and design.solver_stats.n_sdp >= 4
    assert design.design_level == pytest.approx(1.05 * design.gamma_optimal)
    assert design.verified_value <= design.design_level * (1 + 1e-6)
    summary = design.summary()
    assert "gamma_optimal" in summary and len(summary.splitlines()) <= 8
    data = json.loads(json.dumps(design.to_dict(), allow_nan=False))
    assert data["type"] == "HinfDesign" and data["design_level"] == design.design_level


def _failing_first(monkeypatch, failures: int):
    """``solve_or_raise`` of the central problem fails ``failures`` times, then solves; returns
    the descriptions it was called with (they name the margin fraction)."""
    import hinfblocks.synthesis.hinf.projected as projected

    real, margins = projected.solve_or_raise, []

    def flaky(problem, what, stats=None, *args, **kwargs):
        if what.startswith("H∞ synthesis: central solution") and "(margin " in what:
            margins.append(what)
            if len(margins) <= failures:
                raise projected.SdpFailure(f"{what}: forced failure", False)
        return real(problem, what, stats, *args, **kwargs)

    monkeypatch.setattr(projected, "solve_or_raise", flaky)
    return margins


def test_central_solution_retries_at_smaller_margins(monkeypatch):
    """A central SDP that the solver cannot finish is posed again at the next fraction of the
    largest margin (0.5, then 0.25, 0.1): the design still verifies."""
    from hinfblocks.synthesis.hinf.projected import CENTRAL_MARGIN_FRACTIONS

    attempts = _failing_first(monkeypatch, failures=2)
    design = hinf_lmi_synthesis(random_plant(0), backoff=1.1)
    assert len(attempts) == 3
    assert [f"margin {f:g} of the largest" in a for a, f in
            zip(attempts, CENTRAL_MARGIN_FRACTIONS, strict=True)] == [True] * 3
    assert design.certified and design.verified_value <= design.design_level


def test_central_solution_failure_at_every_margin_is_raised(monkeypatch):
    from hinfblocks.synthesis.lmi.sdp import SdpFailure

    attempts = _failing_first(monkeypatch, failures=3)
    with pytest.raises(SdpFailure, match=r"central solution at γ = .* \(margin 0.1 of the "
                                         r"largest\): forced failure"):
        hinf_lmi_synthesis(random_plant(0), backoff=1.1)
    assert len(attempts) == 3

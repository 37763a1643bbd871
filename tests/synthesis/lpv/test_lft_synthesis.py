"""LFT gain-scheduled H∞ synthesis (Yu & Chen 2002, Theorem 1 and Steps 2-5) on the arm and on
random LFT plants: bounds derived independently, a second formulation, frozen-parameter checks."""

from __future__ import annotations

import numpy as np
import pytest

from hinfblocks.synthesis.errors import SynthesisError
from hinfblocks.synthesis.hinf.projected import hinf_lmi_synthesis
from hinfblocks.synthesis.hinf.scaled_analysis import scaled_analysis_gamma
from hinfblocks.synthesis.lpv.synthesis import (
    augmented_closed_loop,
    augmented_groups,
    lft_synthesis,
)
from hinfblocks.synthesis.lpv.verify import frozen_closed_loop, frozen_grid_check
from hinfblocks.synthesis.models.arm.design import PAPER_GAMMA
from hinfblocks.synthesis.models.arm.model import PAPER_A, PAPER_B, PAPER_C
from hinfblocks.synthesis.models.arm.plant import arm_generalized_plant
from hinfblocks.synthesis.systems.plant import GeneralizedPlant, lft_upper
from hinfblocks.synthesis.systems.scheduling import ParameterChannel

RHO = 1.44  # the paper's torque weight; z_u = sqrt(rho) u


@pytest.fixture(scope="module")
def approx_plant():
    return arm_generalized_plant(exact=False)


@pytest.fixture(scope="module")
def design(approx_plant):
    return lft_synthesis(approx_plant, backoff=1.05)


@pytest.fixture(scope="module")
def tight_design(approx_plant):
    return lft_synthesis(approx_plant, backoff=1.001)


def dc_bound(r: float, exact: bool) -> float:
    """Lower bound on ||T_zw||_inf at frozen r for ANY stabilizing controller, from a, b, c alone.

    The arm is a double integrator with w entering as acceleration: at DC, theta_dot = 0 and
    theta_ddot = 0 force B(r) u + w = 0, so u(0) = -B(r)^-1 w, and the torque rows of z give
    ||T_zw(0)|| >= sqrt(rho) * sigma_max(B(r)^-1). B(r) = M(r)^-1 (exact) or the paper's
    first-order M0^-1 - r M0^-1 M1 M0^-1 (approximate).
    """
    M0 = np.diag([PAPER_A, PAPER_C])
    M1 = np.array([[0.0, PAPER_B], [PAPER_B, 0.0]])
    if exact:
        B = np.linalg.inv(M0 + r * M1)
    else:
        M0i = np.linalg.inv(M0)
        B = M0i - r * M0i @ M1 @ M0i
    return np.sqrt(RHO) * np.linalg.norm(np.linalg.inv(B), 2)


def test_dc_bound_values():
    assert dc_bound(0.0, exact=False) == pytest.approx(1.2 * PAPER_A, rel=1e-12)
    assert 1.2 * PAPER_A == pytest.approx(6.81528, abs=1e-5)
    worst = max(dc_bound(r, exact=False) for r in np.linspace(-1, 1, 201))
    assert worst == pytest.approx(dc_bound(1.0, exact=False))
    assert 9.40 < worst < 9.42


def test_dc_bound_is_attained_by_our_closed_loops(approx_plant, design):
    """The bound's premise holds for the rebuilt controller: at DC the torque equals -B(r)^-1 w."""
    for r in (-1.0, 0.0, 0.6):
        loop = frozen_closed_loop(approx_plant, design.controller, r)
        torque = loop.evaluate(0.0)[4:6] / np.sqrt(RHO)
        M0i = np.diag([1 / PAPER_A, 1 / PAPER_C])
        B = M0i - r * M0i @ np.array([[0, PAPER_B], [PAPER_B, 0]]) @ M0i
        np.testing.assert_allclose(torque, -np.linalg.inv(B), rtol=1e-6, atol=1e-6)


def test_optimal_gamma_is_above_the_dc_bound_and_far_above_the_papers(design):
    bound = max(dc_bound(r, exact=False) for r in np.linspace(-1, 1, 201))
    assert design.gamma_optimal > bound
    assert 16.0 < design.gamma_optimal < 16.5
    assert design.gamma_optimal > 15 * PAPER_GAMMA


def test_optimal_gamma_is_above_every_frozen_lti_optimum(approx_plant, design):
    """A scheduled controller frozen at r is an LTI controller for the plant at r."""
    for r in (-1.0, 0.0, 1.0):
        frozen = lft_upper(approx_plant, r * np.eye(2))
        lti = hinf_lmi_synthesis(frozen)
        assert lti.gamma_optimal <= design.gamma_optimal * (1 + 1e-6)


def test_second_formulation_agrees_with_the_optimum(approx_plant, tight_design):
    """The full closed-loop scaled bounded-real LMI at the rebuilt controller (a different SDP,
    over X_cl and the full 4x4 scaling) gives a γ that cannot be below the optimum of Theorem 1
    and is at most the design γ = 1.001 γ_opt."""
    d = tight_design
    loop = augmented_closed_loop(approx_plant, d.controller)
    analysis = scaled_analysis_gamma(loop, augmented_groups(d.controller.scheduling), d.scaling)
    assert analysis.gamma >= d.gamma_optimal * (1 - 2e-4)
    assert analysis.gamma <= d.design_level * (1 + 1e-6)
    assert analysis.gamma == pytest.approx(d.gamma_optimal, rel=1.5e-3)
    # And the bound it certifies holds at every frozen r of the design's own grid.
    assert d.frozen.worst_norm <= analysis.gamma * (1 + 1e-6)


def test_frozen_grid_check_passes_on_41_points(approx_plant, design):
    check = design.frozen
    assert check.parameters.shape == (41, 1)
    np.testing.assert_allclose(check.parameters[:, 0], np.linspace(-1, 1, 41))
    assert check.passed and np.all(check.spectral_abscissas < 0)
    assert check.worst_norm <= design.design_level
    # The worst frozen norm is bounded below by the DC bound at the same r.
    r = float(check.worst_parameter[0])
    assert check.worst_norm >= dc_bound(r, exact=False) * (1 - 1e-9)
    # A denser, independent grid passes too.
    dense = frozen_grid_check(approx_plant, design.controller, design.design_level, points=101)
    assert dense.passed


def test_frozen_norms_cross_checked_with_python_control(approx_plant, design):
    control = pytest.importorskip("control")
    for r in (-1.0, -0.35, 0.8):
        loop = frozen_closed_loop(approx_plant, design.controller, r)
        ours = float(design.frozen.norms[np.argmin(np.abs(design.frozen.parameters[:, 0] - r))]) \
            if np.any(np.isclose(design.frozen.parameters[:, 0], r)) else None
        theirs = control.norm(control.ss(loop.A, loop.B, loop.C, loop.D), p="inf", tol=1e-8)
        from hinfblocks.synthesis.systems.norms import hinf_norm
        assert hinf_norm(loop).upper == pytest.approx(theirs, rel=1e-5)
        if ours is not None:
            assert ours == pytest.approx(theirs, rel=1e-5)


def test_lmi20_and_well_posedness_reported(design):
    assert design.controller_lmi_max_eigenvalue < 0
    assert design.controller_well_posedness.exact
    assert design.controller_well_posedness.min_singular_value > 0.1
    assert design.plant_well_posedness.well_posed
    for key in ("X", "Y", "X_cl", "L3", "J3", "L_bar"):
        assert np.isfinite(design.condition_numbers[key]) and design.condition_numbers[key] >= 1


def test_backing_off_improves_conditioning(tight_design, design):
    """Near the optimum Y (and X_cl) grow without bound; 5% back-off keeps them moderate."""
    assert tight_design.condition_numbers["X_cl"] > 10 * design.condition_numbers["X_cl"]
    assert design.condition_numbers["X_cl"] < 1e4


def test_frozen_controller_equals_the_lft_of_k(design):
    """Eq. (10) against closing w_Kr = r z_Kr around K with the generic upper LFT."""
    K = design.controller
    plant_k = GeneralizedPlant(K.lti, (("y", K.n_y), ("w_Kr", K.n_r)),
                               (("u", K.n_u), ("z_Kr", K.n_r)))
    for r in (-0.9, 0.2, 1.0):
        reference = lft_upper(plant_k, r * np.eye(2), "z_Kr", "w_Kr").system
        ours = K.frozen(r)
        for s in (0.3j, 2.0j, 1.0 + 1.0j):
            np.testing.assert_allclose(ours.evaluate(s), reference.evaluate(s), rtol=1e-9,
                                       atol=1e-9)


def test_exact_lft_design_runs_and_checks():
    plant = arm_generalized_plant(exact=True)
    d = lft_synthesis(plant, backoff=1.05)
    assert d.frozen.passed and d.frozen.parameters.shape[0] >= 41
    bound = max(dc_bound(r, exact=True) for r in np.linspace(-1, 1, 201))
    assert d.gamma_optimal > bound
    assert 13.5 < d.gamma_optimal < 14.5
    assert d.plant_well_posedness.well_posed
    assert d.plant_well_posedness.min_singular_value > 0.4


def test_paper_form_certifies_only_one_over_gamma(approx_plant, design):
    paper = lft_synthesis(approx_plant, form="paper", backoff=1.05)
    assert paper.certified_radius == pytest.approx(1 / paper.design_level)
    assert paper.frozen.parameters[:, 0].max() == pytest.approx(1 / paper.design_level)
    assert paper.frozen.passed
    # The range |r| <= 1/γ ≈ 0.1 contains r = 0, so γ is at least the nominal LTI optimum there,
    # and at most the normalized form's optimum (which covers a larger range).
    nominal = hinf_lmi_synthesis(lft_upper(approx_plant, np.zeros((2, 2)))).gamma_optimal
    assert nominal * (1 - 1e-3) <= paper.gamma_optimal <= design.gamma_optimal * (1 + 1e-3)
    assert paper.certified_radius < 0.1


@pytest.mark.parametrize("form", ["normalized", "paper"])
def test_papers_gamma_is_infeasible_in_both_forms(approx_plant, form):
    with pytest.raises(SynthesisError, match=r"below the feasible optimum γ_opt = 1[0-9]\."):
        lft_synthesis(approx_plant, form=form, gamma=PAPER_GAMMA)


def random_lft_plant(seed: int, blocks=(1, 2)) -> GeneralizedPlant:
    rng = np.random.default_rng(seed)
    n, k, m1, m2, p1, p2 = 3, sum(blocks), 1, 1, 2, 1
    A = rng.normal(size=(n, n)) - 1.5 * np.eye(n)
    return GeneralizedPlant.from_blocks(
        A, B={"w_r": 0.5 * rng.normal(size=(n, k)), "w": rng.normal(size=(n, m1)),
              "u": rng.normal(size=(n, m2))},
        C={"z_r": 0.5 * rng.normal(size=(k, n)), "z": rng.normal(size=(p1, n)),
           "y": rng.normal(size=(p2, n))},
        D={("z_r", "w_r"): 0.2 * rng.normal(size=(k, k)),
           ("z_r", "u"): 0.3 * rng.normal(size=(k, m2)),
           ("z", "u"): np.array([[0.0], [1.0]]), ("y", "w"): np.eye(1)},
        inputs=[("w_r", k), ("w", m1), ("u", m2)], outputs=[("z_r", k), ("z", p1), ("y", p2)],
        scheduling=ParameterChannel.normalized(blocks))


@pytest.mark.parametrize("seed", [1, 4])
def test_random_two_parameter_lft_plant(seed):
    plant = random_lft_plant(seed)
    d = lft_synthesis(plant, backoff=1.05, points=7)
    assert d.frozen.passed and d.frozen.parameters.shape == (49, 2)
    assert d.controller.n_r == 3 and d.controller.scheduling.repetitions == (1, 2)
    # Scaling structure: zero between channels of different parameters.
    groups = augmented_groups(d.controller.scheduling)
    off = groups[:, None] != groups[None, :]
    assert np.all(np.abs(d.scaling[off]) < 1e-9)
    # The vertices, not on a 7-point grid's interior, are included.
    assert any(np.allclose(p, [1.0, -1.0]) for p in d.frozen.parameters)


def test_options_are_keywords(approx_plant):
    """The repetitions come from the plant: a positional second argument (the block sizes of
    older calls) is refused, not silently read as another option."""
    with pytest.raises(TypeError, match="positional argument"):
        lft_synthesis(approx_plant, (1, 2))
    with pytest.raises(ValueError, match="summing to at least 1"):
        ParameterChannel.normalized((0,))


def test_ill_posed_plant_lft_is_refused():
    plant = random_lft_plant(1, blocks=(2,))
    ill = GeneralizedPlant.from_blocks(
        plant.A, B={"w_r": plant.B("w_r"), "w": plant.B("w"), "u": plant.B("u")},
        C={"z_r": plant.C("z_r"), "z": plant.C("z"), "y": plant.C("y")},
        D={("z_r", "w_r"): 1.5 * np.eye(2), ("z", "u"): plant.D("z", "u"),
           ("y", "w"): plant.D("y", "w")},
        inputs=plant.inputs, outputs=plant.outputs, scheduling=plant.scheduling)
    with pytest.raises(ValueError, match=r"not well posed on the declared parameter range "
                                         r"\{'p1': \(-1\.0, 1\.0\)\}.*\{'p1': 0\.66666"):
        lft_synthesis(ill)


def test_solver_failure_says_what_was_tried():
    """No controller can stabilize a mode that u does not reach: the SDP is infeasible."""
    plant = GeneralizedPlant.from_blocks(
        np.diag([1.0, -1.0]), B={"w_r": [[0.1], [0.0]], "w": [[1.0], [1.0]], "u": [[0.0], [1.0]]},
        C={"z_r": [[0.0, 0.1]], "z": [[1.0, 0.0], [0.0, 0.0]], "y": [[1.0, 1.0]]},
        D={("z", "u"): [[0.0], [1.0]], ("y", "w"): [[1.0]]},
        inputs=[("w_r", 1), ("w", 1), ("u", 1)], outputs=[("z_r", 1), ("z", 2), ("y", 1)],
        scheduling=ParameterChannel.normalized((1,)))
    with pytest.raises(SynthesisError, match=r"Theorem 1.*status 'infeasible.*tried tol_feas"):
        lft_synthesis(plant)


@pytest.mark.parametrize("kwargs, message", [
    (dict(form="literal"), "form must be one of"),
    (dict(backoff=0.5), "backoff must be >= 1"),
])
def test_bad_options(approx_plant, kwargs, message):
    with pytest.raises(ValueError, match=message):
        lft_synthesis(approx_plant, **kwargs)


def test_design_closed_loop_carries_the_scheduling_channel(approx_plant, design):
    """Closing w_d = diag(r I, r I) z_d on the design's closed loop gives the frozen loop that
    the frozen-grid check built the other way round (plant frozen first, then the controller);
    the poles reported are those at r = 0."""
    from scipy.linalg import block_diag

    from hinfblocks.synthesis.systems.norms import hinf_norm

    loop = design.closed_loop
    assert [name for name, _ in loop.inputs] == ["w_d", "w"]
    assert [name for name, _ in loop.outputs] == ["z_d", "z"]
    for index in (0, 13, 40):
        r = float(design.frozen.parameters[index, 0])
        frozen = lft_upper(loop, block_diag(r * np.eye(2), r * np.eye(2)), "z_d", "w_d")
        norm = hinf_norm(frozen.subsystem(["z"], ["w"])).upper
        assert norm == pytest.approx(design.frozen.norms[index], rel=1e-6)
    nominal = frozen_closed_loop(approx_plant, design.controller, 0.0)
    np.testing.assert_allclose(np.sort_complex(design.poles), np.sort_complex(nominal.poles()),
                               rtol=1e-8, atol=1e-8)
    assert design.certified and design.stable
    assert design.verified_value == design.frozen.worst_norm <= design.design_level
    assert design.solver_stats.n_sdp >= 4 and 0 < design.verify_time < design.design_time


def test_unverified_design_is_not_reported_as_certified(approx_plant):
    d = lft_synthesis(approx_plant, backoff=1.1, verify=False)
    assert d.frozen is None and not d.certified and np.isnan(d.verified_value)
    assert any("verify=False" in note for note in d.notes)
    assert "not certified" in d.summary()

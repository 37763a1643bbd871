"""The robust LTI baseline (one LTI controller for all |r| <= 1, constant scalings): the search
over L against independent bounds, local optimality of the L found, and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from hinfblocks.synthesis.errors import SynthesisError
from hinfblocks.synthesis.hinf.projected import (
    ProjectedLmis,
    hinf_lmi_synthesis,
    scaled_closed_loop_norm,
)
from hinfblocks.synthesis.hinf.standard_form import StandardForm
from hinfblocks.synthesis.lpv.robust_lti import (
    robust_lti_synthesis,
    scaling_from_coordinates,
    search_scaling,
)
from hinfblocks.synthesis.lpv.synthesis import lft_synthesis
from hinfblocks.synthesis.models.arm.plant import arm_generalized_plant
from hinfblocks.synthesis.systems.plant import GeneralizedPlant, lft_lower, lft_upper
from hinfblocks.synthesis.systems.scheduling import ParameterChannel

#: D-K iteration from L = I, the method this search replaced (commit ae7e1c5), stopped at
#: 25.054 (approximate LFT) and 27.904 (exact LFT); an earlier Nelder–Mead reached 25.86 (exact).
DK_APPROXIMATE, DK_EXACT = 25.054, 27.904

CHANNEL = ParameterChannel({"r": (-1.0, 1.0)}, (2,))


@pytest.fixture(scope="module")
def plant():
    return arm_generalized_plant(exact=False)


@pytest.fixture(scope="module")
def robust(arm_designs):
    """The robust LTI design of the arm at back-off 1.1 (the session's shared search over L)."""
    return arm_designs.robust


@pytest.fixture(scope="module")
def lmis(plant):
    return ProjectedLmis(StandardForm.from_plant(plant, ("z_r", "w_r")), fixed_scaling=True)


def test_robust_controller_is_verified(plant, robust):
    assert robust.certified and robust.stable
    assert robust.frozen.passed and robust.frozen.parameters.shape == (41, 1)
    assert robust.verified_value == robust.frozen.worst_norm <= robust.design_level
    assert robust.design_level == pytest.approx(1.1 * robust.gamma_optimal)
    assert robust.frozen.worst_norm <= robust.design_level
    # The scaled bound at the L found, recomputed from the closed loop's matrices.
    norm = scaled_closed_loop_norm(robust.design.closed_loop, robust.scaling, robust.design_level)
    assert norm <= robust.design_level * (1 + 1e-6)
    # One controller for every r: its loop with the plant at the vertices is stable.
    for r in (-1.0, 1.0):
        assert lft_lower(lft_upper(plant, r * np.eye(2)), robust.controller).system.is_stable()
    # The closed loop keeps the parameter channel: closing it at r = 0.3 gives the frozen loop.
    frozen = lft_upper(robust.closed_loop, 0.3 * np.eye(2)).subsystem(["z"], ["w"])
    direct = lft_lower(lft_upper(plant, 0.3 * np.eye(2)), robust.controller).subsystem(["z"], ["w"])
    np.testing.assert_allclose(frozen.evaluate(0.7j), direct.evaluate(0.7j), rtol=1e-10)
    # Every SDP of the search is counted (each scaling L probed is one solve).
    assert robust.solver_stats.n_sdp >= robust.search.evaluations


def test_robust_gamma_is_bracketed_by_independent_bounds(plant, robust):
    """Lower bounds: the scheduled optimum (an LTI controller is a scheduled one ignoring r) and
    the nominal optimum at each frozen r. Upper: what the replaced D-K iteration reached."""
    scheduled = lft_synthesis(plant, backoff=1.1, verify=False).gamma_optimal
    frozen = max(hinf_lmi_synthesis(lft_upper(plant, r * np.eye(2))).gamma_optimal
                 for r in (-1.0, 0.0, 1.0))
    assert max(scheduled, frozen) < robust.gamma_optimal < DK_APPROXIMATE
    assert robust.gamma_optimal / scheduled > 1.3
    assert robust.search.grid_gamma >= robust.gamma_optimal * (1 - 1e-6)
    assert robust.search.identity_gamma > 5 * robust.gamma_optimal
    assert robust.search.evaluations > robust.search.grid_evaluations == 91


def test_scaling_found_is_a_local_minimum_and_its_size_matters(robust, lmis):
    """Moving L along each log coordinate (scale included) by ±5% does not lower γ(L)."""
    best = lmis.gamma_at_scaling(robust.scaling)
    assert best == pytest.approx(robust.gamma_optimal, rel=1e-6)
    evals, vecs = np.linalg.eigh(robust.scaling)
    S = vecs @ np.diag(np.log(evals)) @ vecs.T
    x = S[np.triu_indices(2)]
    for i in range(3):
        for step in (-0.05, 0.05):
            moved = x.copy()
            moved[i] += step
            assert lmis.gamma_at_scaling(scaling_from_coordinates(moved, CHANNEL)) \
                >= best * (1 - 1e-4)
    # Not scale-invariant: halving or doubling L costs at least 1%.
    for c in (0.5, 2.0):
        assert lmis.gamma_at_scaling(c * robust.scaling) > 1.01 * best


@pytest.mark.slow
def test_exact_plant_beats_the_dk_iteration():
    design = robust_lti_synthesis(arm_generalized_plant(exact=True), backoff=1.1)
    assert design.frozen.passed
    assert 20.0 < design.gamma_optimal < 0.8 * DK_EXACT
    assert "upper bound" in design.bound_statement()


@pytest.mark.slow
def test_search_agrees_with_a_dense_search(robust, lmis):
    """A 13 x 9 x 9 grid around the found L over ±1.5 in each log coordinate, then Nelder–Mead
    from its 3 best points with tight tolerances: the fast search is within 1e-3 of it."""
    from scipy.optimize import minimize

    evals, vecs = np.linalg.eigh(robust.scaling)
    centre = (vecs @ np.diag(np.log(evals)) @ vecs.T)[np.triu_indices(2)]

    def gamma(x):
        return lmis.gamma_at_scaling(scaling_from_coordinates(x, CHANNEL))

    axes = [np.linspace(-1.5, 1.5, n) for n in (13, 9, 9)]
    points = np.array(np.meshgrid(*axes, indexing="ij")).reshape(3, -1).T + centre
    values = np.array([gamma(p) for p in points])
    best = values.min()
    for i in np.argsort(values)[:3]:
        result = minimize(gamma, points[i], method="Nelder-Mead",
                          options=dict(xatol=1e-5, fatol=1e-7 * best, maxfev=600))
        best = min(best, result.fun)
    assert robust.gamma_optimal <= best * (1 + 1e-3)


def test_search_reports_infeasibility_everywhere():
    """ẋ = x + (1 + 2p) u: at p = -1/2 the unstable mode is uncontrollable, so no LTI controller
    is robust over |p| <= 1 and every scaling is infeasible."""
    plant = GeneralizedPlant.from_blocks(
        [[1.0]], B={"w_r": [[1.0]], "w": [[1.0, 0.0]], "u": [[1.0]]},
        C={"z_r": [[0.0]], "z": [[1.0], [0.0]], "y": [[1.0]]},
        D={("z_r", "u"): [[2.0]], ("z", "u"): [[0.0], [1.0]], ("y", "w"): [[0.0, 1.0]]},
        inputs=[("w_r", 1), ("w", 2), ("u", 1)], outputs=[("z_r", 1), ("z", 2), ("y", 1)])
    lmis = ProjectedLmis(StandardForm.from_plant(plant, ("z_r", "w_r")), fixed_scaling=True)
    with pytest.raises(SynthesisError, match=r"infeasible at all 7 scalings of the coarse grid"):
        search_scaling(lmis, ParameterChannel.normalized((1,)))


@pytest.mark.parametrize("kwargs, error, message", [
    (dict(blocks=(1, 2)), TypeError, r"unexpected keyword argument 'blocks'"),
    (dict(backoff=0.9), ValueError, "backoff must be >= 1"),
])
def test_bad_input(plant, kwargs, error, message):
    with pytest.raises(error, match=message):
        robust_lti_synthesis(plant, **kwargs)


def test_coordinates_give_the_block_structure():
    blocks = ParameterChannel.normalized((1, 2))
    L = scaling_from_coordinates([0.3, 0.1, -0.2, 0.4], blocks)
    assert L[0, 1] == L[0, 2] == L[1, 0] == L[2, 0] == 0
    assert L[0, 0] == pytest.approx(np.exp(0.3))
    assert np.linalg.eigvalsh(L).min() > 0
    np.testing.assert_allclose(L, L.T)

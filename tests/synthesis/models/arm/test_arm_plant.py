"""The arm plant of eq. (5): the printed matrices, signal names, and F_u(P, rI) = LPV."""

import numpy as np
import pytest

from hinfblocks.synthesis.models.arm.model import ArmParameters, input_matrix
from hinfblocks.synthesis.models.arm.plant import arm_generalized_plant, arm_parameter_block_size
from hinfblocks.synthesis.systems.plant import lft_upper

A_, B_, C_ = 5.6794, 1.4730, 1.7985  # the paper's inertias, typed in from below eq. (1)

#: Closing a 2x2 parameter loop costs a few roundings on entries of size ~1.
ROUNDING = 1e-13


def test_signal_groups_in_contract_order():
    for exact in (False, True):
        plant = arm_generalized_plant(exact)
        k = arm_parameter_block_size(exact)
        assert plant.inputs == (("w_r", k), ("w", 2), ("u", 2))
        assert plant.outputs == (("z_r", k), ("z", 6), ("y", 2))
        assert plant.n_states == 4


def test_approximate_plant_equals_the_matrices_printed_in_eq5():
    plant = arm_generalized_plant(exact=False)
    zero = np.zeros
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 0, 0], [0, 0, 0, 0]], float)
    Br = np.array([[0, 0], [0, 0], [0, -B_ / (A_ * C_)], [-B_ / (A_ * C_), 0]])
    B1 = np.array([[0, 0], [0, 0], [1, 0], [0, 1]], float)
    B2 = np.array([[0, 0], [0, 0], [1 / A_, 0], [0, 1 / C_]])
    C1 = np.vstack([np.diag(np.sqrt([2.25, 9, 1, 16])), zero((2, 4))])
    D12 = np.vstack([zero((4, 2)), np.diag(np.sqrt([1.44, 1.44]))])
    C2 = np.array([[-1, 0, 0, 0], [0, -1, 0, 0]], float)
    expected = {
        "A": (plant.A, A), "B_r": (plant.B("w_r"), Br), "B_1": (plant.B("w"), B1),
        "B_2": (plant.B("u"), B2), "C_r": (plant.C("z_r"), zero((2, 4))),
        "D_rr": (plant.D("z_r", "w_r"), zero((2, 2))), "D_r1": (plant.D("z_r", "w"), zero((2, 2))),
        "D_r2": (plant.D("z_r", "u"), np.eye(2)), "C_1": (plant.C("z"), C1),
        "D_1r": (plant.D("z", "w_r"), zero((6, 2))), "D_11": (plant.D("z", "w"), zero((6, 2))),
        "D_12": (plant.D("z", "u"), D12), "C_2": (plant.C("y"), C2),
        "D_2r": (plant.D("y", "w_r"), zero((2, 2))), "D_21": (plant.D("y", "w"), np.eye(2)),
        "D_22": (plant.D("y", "u"), zero((2, 2))),
    }
    for name, (got, want) in expected.items():
        np.testing.assert_allclose(got, want, rtol=1e-15, atol=1e-15, err_msg=name)


@pytest.mark.parametrize("exact", [False, True])
def test_closing_the_parameter_loop_gives_the_lpv_plant(exact):
    params = ArmParameters()
    plant = arm_generalized_plant(exact)
    k = arm_parameter_block_size(exact)
    rng = np.random.default_rng(4)
    for r in np.concatenate([[-1.0, 0.0, 1.0], rng.uniform(-1, 1, 7)]):
        frozen = lft_upper(plant, r * np.eye(k), "z_r", "w_r")
        assert frozen.inputs == (("w", 2), ("u", 2))
        B_lpv = np.vstack([np.zeros((2, 2)), input_matrix(r, params, exact=exact)])
        np.testing.assert_allclose(frozen.B("u"), B_lpv, rtol=0, atol=ROUNDING)
        np.testing.assert_allclose(frozen.A, plant.A, rtol=0, atol=ROUNDING)
        np.testing.assert_allclose(frozen.C("z"), plant.C("z"), rtol=0, atol=ROUNDING)
        np.testing.assert_allclose(frozen.D("z", "u"), plant.D("z", "u"), rtol=0, atol=ROUNDING)
        np.testing.assert_allclose(frozen.B("w"), plant.B("w"), rtol=0, atol=ROUNDING)


def test_exact_parameter_loop_is_well_posed_and_has_the_closed_form_feedthrough():
    plant = arm_generalized_plant(exact=True)
    approx = arm_generalized_plant(exact=False)
    # exact = the paper's eq. (5) except for D_rr = -M1 M0^-1
    for block in (("B", "w_r"), ("B", "u"), ("C", "z_r"), ("D", "z_r", "u"), ("D", "z_r", "w")):
        np.testing.assert_allclose(getattr(plant, block[0])(*block[1:]),
                                   getattr(approx, block[0])(*block[1:]), rtol=1e-15, atol=1e-17)
    Drr = plant.D("z_r", "w_r")
    np.testing.assert_allclose(Drr, [[0, -B_ / C_], [-B_ / A_, 0]], rtol=1e-15)
    # I - r D_rr is invertible on |r| <= 1 iff the spectral radius b/sqrt(ac) < 1, i.e. ac > b².
    assert max(abs(np.linalg.eigvals(Drr))) == pytest.approx(B_ / np.sqrt(A_ * C_), rel=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"q": (1, 2, 3)}, "q must be 4"), ({"rho": (1.0, -1.0)}, "rho must be 2"),
     ({"params": None, "q": (1, 2, 3, float("nan"))}, "q must be 4")],
)
def test_bad_weights_are_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        arm_generalized_plant(**kwargs)

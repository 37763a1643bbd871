"""Declared parameter ranges honoured end to end, on a pendulum scheduled on g/l ∈ [10, 30] 1/s².

θ̈ = −(g/l) sin θ + τ/(m l²) + w₁ linearized about θ = 0: A = [[0, 1], [−g/l, 0]],
B = [0; 1/(m l²)]; z = [θ, 0.1 τ], y = θ + 0.05 w₂. The frozen closed loops are rebuilt here from
those formulas and the controller's matrices (eq. 10 written out, δ = (p − 20)/10), and their
H∞ norms computed by python-control (``linfnorm``, SLICOT AB13DD), not by the package.
"""

from __future__ import annotations

import numpy as np
import pytest

from hinfblocks.synthesis.lpv.lft import lpv_to_lft, normalize_channel
from hinfblocks.synthesis.lpv.linearize import LPVModel
from hinfblocks.synthesis.lpv.robust_lti import robust_lti_synthesis
from hinfblocks.synthesis.lpv.synthesis import lft_synthesis
from hinfblocks.synthesis.systems.plant import GeneralizedPlant
from hinfblocks.synthesis.systems.scheduling import ParameterChannel

MASS, LENGTH = 1.0, 0.5  # kg, m
INPUT_GAIN = 1.0 / (MASS * LENGTH**2)  # 1/(m l²) = 4 (rad/s²)/(N·m)
LOWER, UPPER = 10.0, 30.0  # declared range of g/l, 1/s²

#: Independent points on the declared range: 81 values of g/l, twice as dense as the design's
#: own 41-point check (so half of them are off its grid).
CHECK_POINTS = 81


def pendulum_matrices(p: float):
    """``A, B, C, D`` of the generalized plant at g/l = p, inputs ``[w₁, w₂, τ]``, outputs
    ``[z₁, z₂, y]``, from the formulas of the module docstring."""
    A = np.array([[0.0, 1.0], [-p, 0.0]])
    B = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, INPUT_GAIN]])
    C = np.array([[1.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    D = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.1], [0.0, 0.05, 0.0]])
    return A, B, C, D


def pendulum_lpv() -> LPVModel:
    return LPVModel.from_expressions({"g_over_l": (LOWER, UPPER)},
                                     lambda q: pendulum_matrices(q["g_over_l"]))


@pytest.fixture(scope="module")
def plant() -> GeneralizedPlant:
    return lpv_to_lft(pendulum_lpv()).generalized_plant(
        2, inputs=[("w", 2), ("u", 1)], outputs=[("z", 2), ("y", 1)])


@pytest.fixture(scope="module")
def design(plant):
    return lft_synthesis(plant, backoff=1.1)


def normalized(p: float) -> float:
    """δ = (p − c)/h on the declared range."""
    return (p - 0.5 * (LOWER + UPPER)) / (0.5 * (UPPER - LOWER))


def frozen_controller(K, delta: float):
    """Eq. (10) written out at δ: the LTI controller from y to u."""
    delta = delta * np.eye(K.n_r)
    ny, nu, n = K.n_y, K.n_u, K.n_states
    base = np.block([[K.AK, K.BK[:, :ny]], [K.CK[:nu], K.DK[:nu, :ny]]])
    left = np.vstack([K.BK[:, ny:], K.DK[:nu, ny:]])
    right = np.hstack([K.CK[nu:], K.DK[nu:, :ny]])
    M = base + left @ delta @ np.linalg.solve(np.eye(K.n_r) - K.DK[nu:, ny:] @ delta, right)
    return M[:n, :n], M[:n, n:], M[n:, :n], M[n:, n:]


def closed_loop(p: float, controller):
    """The loop u = K y around the plant at g/l = p (D_yu = 0), from w = [w₁, w₂] to z;
    ``controller`` is ``(Ak, Bk, Ck, Dk)``."""
    A, B, C, D = pendulum_matrices(p)
    Ak, Bk, Ck, Dk = controller
    Bw, Bu, Cz, Cy = B[:, :2], B[:, 2:], C[:2], C[2:]
    Dzw, Dzu, Dyw = D[:2, :2], D[:2, 2:], D[2:, :2]
    Acl = np.block([[A + Bu @ Dk @ Cy, Bu @ Ck], [Bk @ Cy, Ak]])
    Bcl = np.vstack([Bw + Bu @ Dk @ Dyw, Bk @ Dyw])
    Ccl = np.hstack([Cz + Dzu @ Dk @ Cy, Dzu @ Ck])
    return Acl, Bcl, Ccl, Dzw + Dzu @ Dk @ Dyw


def test_worst_frozen_norm_over_the_declared_range_is_below_gamma(design):
    control = pytest.importorskip("control")
    pytest.importorskip("slycot")
    norms = []
    for p in np.linspace(LOWER, UPPER, CHECK_POINTS):
        Acl, Bcl, Ccl, Dcl = closed_loop(p, frozen_controller(design.controller, normalized(p)))
        assert np.linalg.eigvals(Acl).real.max() < 0
        norms.append(float(control.linfnorm(control.ss(Acl, Bcl, Ccl, Dcl), tol=1e-10)[0]))
    norms = np.array(norms)
    assert norms.max() <= design.design_level
    # The design's own check ran over the raw range and agrees where the grids meet.
    assert design.frozen.parameter_names == ("g_over_l",)
    np.testing.assert_allclose(design.frozen.parameters[:, 0], np.linspace(LOWER, UPPER, 41))
    np.testing.assert_allclose(design.frozen.norms, norms[::2], rtol=1e-6)
    assert design.frozen.worst_values["g_over_l"] == pytest.approx(
        np.linspace(LOWER, UPPER, CHECK_POINTS)[np.argmax(norms)], abs=0.5)
    assert design.certified_ranges == {"g_over_l": (LOWER, UPPER)}
    assert design.scheduling.ranges == {"g_over_l": (LOWER, UPPER)}


def test_the_lft_is_normalized_about_the_center(plant):
    """S22 is the plant at g/l = 20 and the channel carries h = 10: w_r = δ z_r with
    δ = (p − 20)/10, so closing it at p reproduces A(p)."""
    channel = plant.scheduling
    assert (channel.output, channel.input, channel.repetitions) == ("z_r", "w_r", (1,))
    np.testing.assert_allclose(plant.A, pendulum_matrices(20.0)[0], atol=1e-12)
    for p in (10.0, 17.5, 30.0):
        delta = channel.delta({"g_over_l": p})
        np.testing.assert_allclose(delta, [[(p - 20.0) / 10.0]])
        loop = plant.A + plant.B("w_r") @ delta @ np.linalg.solve(
            np.eye(1) - plant.D("z_r", "w_r") @ delta, plant.C("z_r"))
        np.testing.assert_allclose(loop, pendulum_matrices(p)[0], atol=1e-12)


def test_controller_takes_raw_values_and_refuses_values_outside_the_range(design):
    K = design.controller
    A, B, C, D = frozen_controller(K, normalized(12.5))
    frozen = K.frozen({"g_over_l": 12.5})
    np.testing.assert_allclose(frozen.D, D, atol=1e-12)
    np.testing.assert_allclose(frozen.A, A, atol=1e-12)
    with pytest.raises(ValueError,
                       match=r"'g_over_l' = 5\.0 is outside its range \[10\.0, 30\.0\]"):
        K.frozen({"g_over_l": 5.0})


def test_a_plant_without_ranges_is_refused(plant):
    """The old silent path: the same channel with no ranges attached. The error names what is
    missing and both ways to state it."""
    bare = plant.with_scheduling(None)
    message = (r"needs the parameter ranges of the plant's parameter channel.*"
               r"plant\.with_scheduling\(ParameterChannel\(\{'p': \(lower, upper\)\}, \(1,\).*"
               r"already normalized to \[-1, 1\].*ParameterChannel\.normalized\(\(1,\)\)")
    with pytest.raises(ValueError, match=message):
        lft_synthesis(bare, backoff=1.1)
    with pytest.raises(ValueError, match="the robust LTI synthesis needs the parameter ranges"):
        robust_lti_synthesis(bare)


@pytest.mark.slow
def test_treating_raw_g_over_l_as_normalized_certifies_the_wrong_range():
    """What the library used to do: the raw channel Δ = (g/l) I certified for g/l ∈ [-1, 1]
    (a channel declared normalized), and its controller fed the raw g/l. On the real range
    the design's γ means nothing: its worst frozen loop is unstable (at g/l = 30)."""
    control = pytest.importorskip("control")
    pytest.importorskip("slycot")
    A0, B, C, D = pendulum_matrices(0.0)
    raw = GeneralizedPlant.from_blocks(
        A0, B={"w_r": [[0.0], [-1.0]], "w": B[:, :2], "u": B[:, 2:]},
        C={"z_r": [[1.0, 0.0]], "z": C[:2], "y": C[2:]},
        D={("z", "u"): D[:2, 2:], ("y", "w"): D[2:, :2]},
        inputs=[("w_r", 1), ("w", 2), ("u", 1)], outputs=[("z_r", 1), ("z", 2), ("y", 1)],
        scheduling=ParameterChannel.normalized((1,), names=("g_over_l",)))
    wrong = lft_synthesis(raw, backoff=1.1)
    assert wrong.certified and wrong.certified_ranges == {"g_over_l": (-1.0, 1.0)}
    norms = []
    for p in np.linspace(LOWER, UPPER, 11):
        Acl, Bcl, Ccl, Dcl = closed_loop(p, frozen_controller(wrong.controller, p))
        stable = np.linalg.eigvals(Acl).real.max() < 0
        norms.append(float(control.linfnorm(control.ss(Acl, Bcl, Ccl, Dcl))[0]) if stable
                     else np.inf)
    assert norms[-1] == np.inf and max(norms) > 2 * wrong.design_level
    # The same raw plant with its range stated: normalize_channel, then a design that holds.
    fixed = lft_synthesis(normalize_channel(raw.with_scheduling(None),
                                            {"g_over_l": (LOWER, UPPER)}, (1,)), backoff=1.1)
    for p in np.linspace(LOWER, UPPER, 41):
        Acl, Bcl, Ccl, Dcl = closed_loop(p, frozen_controller(fixed.controller, normalized(p)))
        assert np.linalg.eigvals(Acl).real.max() < 0
        assert control.linfnorm(control.ss(Acl, Bcl, Ccl, Dcl))[0] <= fixed.design_level


def test_controller_json_keeps_the_ranges(design):
    K = design.controller
    data = K.to_dict()
    assert data["scheduling"]["parameters"] == [{"name": "g_over_l", "lower": 10.0,
                                                 "upper": 30.0}]
    again = type(K).from_dict(data)
    assert again.scheduling == K.scheduling
    np.testing.assert_allclose(again.frozen({"g_over_l": 14.0}).D, K.frozen({"g_over_l": 14.0}).D)
    # Data written before the ranges were recorded: parameters normalized to [-1, 1].
    legacy = {key: value for key, value in data.items() if key != "scheduling"}
    old = type(K).from_dict(legacy)
    assert old.scheduling.ranges == {"p1": (-1.0, 1.0)}
    np.testing.assert_allclose(old.frozen(0.3).D, K.frozen({"g_over_l": 23.0}).D)

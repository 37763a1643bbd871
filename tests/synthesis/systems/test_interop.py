"""python-control and SciPy systems in and out: the same input-output map both ways, and a
TypeError naming what was expected for every wrong object.

Systems are compared as maps (frequency responses evaluated by the other library), not as
matrices. The Drake round trip is in ``tests/blocks/test_controllers.py`` (this engine does
not import Drake).
"""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy import signal

from hinfblocks.synthesis.systems.interop import (
    NotSisoError,
    plant_from_system,
    siso_coefficients,
    state_space_from,
    to_control,
)
from hinfblocks.synthesis.systems.lti import StateSpace
from hinfblocks.synthesis.systems.plant import GeneralizedPlant

RNG_SEED = 20261216
#: Random systems per domain in each round trip.
N_SYSTEMS = 12
#: The round trips copy matrices; the responses are evaluated by different code (python-
#: control's per-frequency solve, our modal sum), which agree to ~1e-13 relative on these
#: well-conditioned random systems.
RTOL = 1e-10
OMEGA = np.logspace(-2, 2, 37)


def random_system(rng, dt=None) -> tuple[np.ndarray, ...]:
    """A random stable MIMO realization (1-6 states, 1-3 inputs and outputs)."""
    n, p, m = rng.integers(1, 7), rng.integers(1, 4), rng.integers(1, 4)
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    if dt is None:
        A = Q @ np.diag(-rng.uniform(0.1, 10.0, n)) @ Q.T + 0.3 * rng.normal(size=(n, n))
        A -= (max(np.linalg.eigvals(A).real.max(), 0) + 0.1) * np.eye(n)
    else:
        A = Q @ np.diag(rng.uniform(-0.9, 0.9, n)) @ Q.T
    return A, rng.normal(size=(n, m)), rng.normal(size=(p, n)), rng.normal(size=(p, m))


def points(dt):
    return 1j * OMEGA if dt is None else np.exp(1j * OMEGA[OMEGA < np.pi / dt] * dt)


def control_response(system, dt) -> np.ndarray:
    """python-control's own evaluation, as ``(frequency, p, m)``."""
    values = np.asarray(system(points(dt)))
    return values.reshape(system.noutputs, system.ninputs, -1).transpose(2, 0, 1)


def our_response(system: StateSpace) -> np.ndarray:
    omega = OMEGA if system.dt is None else OMEGA[OMEGA < np.pi / system.dt]
    return system.frequency_response(omega)


def assert_same_map(ours, reference):
    scale = np.max(np.abs(reference))
    np.testing.assert_allclose(ours, reference, rtol=0, atol=RTOL * scale)


@pytest.mark.parametrize("dt", [None, 0.05])
def test_python_control_round_trip_keeps_the_frequency_response(dt):
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(N_SYSTEMS):
        original = control.ss(*random_system(rng, dt), 0 if dt is None else dt)
        ours = StateSpace.from_system(original)
        assert ours.dt == dt
        back = ours.to_control()
        assert back.dt == original.dt
        reference = control_response(original, dt)
        assert_same_map(our_response(ours), reference)
        assert_same_map(control_response(back, dt), reference)


@pytest.mark.parametrize("dt", [None, 0.05])
def test_scipy_round_trip_keeps_the_frequency_response(dt):
    rng = np.random.default_rng(RNG_SEED + 1)
    for _ in range(N_SYSTEMS):
        matrices = random_system(rng, dt)
        original = (signal.StateSpace(*matrices) if dt is None
                    else signal.StateSpace(*matrices, dt=dt))
        ours = StateSpace.from_system(original)
        assert ours.dt == dt
        back = ours.to_scipy()
        assert back.dt == original.dt and isinstance(back, type(original))
        # SciPy evaluates SISO maps only: compare every entry through freqresp / dfreqresp
        for i in range(ours.n_outputs):
            for j in range(ours.n_inputs):
                entry = signal.StateSpace(back.A, back.B[:, [j]], back.C[[i]], back.D[i, j],
                                          **({} if dt is None else {"dt": dt}))
                omega = OMEGA if dt is None else OMEGA[OMEGA < np.pi / dt] * dt
                response = (signal.freqresp(entry, omega)[1] if dt is None
                            else signal.dfreqresp(entry, omega)[1])
                assert_same_map(our_response(ours)[:, i, j], response)


def test_mimo_transfer_function_is_realized_with_its_response():
    pytest.importorskip("slycot", reason="python-control realizes MIMO transfer functions with "
                        "slycot (a test extra); without it the conversion is a ValueError")
    tf = control.tf([[[1.0], [1.0, 2.0]], [[1.0, 0.0], [3.0]]],
                    [[[1.0, 1.0], [1.0, 3.0]], [[1.0, 2.0, 1.0], [1.0, 5.0]]])
    ours = StateSpace.from_system(tf)
    assert ours.n_states == 4  # python-control's minimal realization (poles -1, -1, -3, -5)
    assert_same_map(our_response(ours), control_response(tf, None))
    discrete = control.tf([0.5, 0.1], [1.0, -0.3, 0.2], 0.1)
    assert_same_map(our_response(StateSpace.from_system(discrete)),
                    control_response(discrete, 0.1))


@pytest.mark.parametrize("make, dt", [
    (lambda: signal.TransferFunction([2.0, 1.0], [1.0, 3.0, 2.0]), None),
    (lambda: signal.ZerosPolesGain([-0.5], [-1.0, -2.0], 2.0), None),
    (lambda: signal.lti([1.0], [1.0, 0.4, 4.0]), None),
    (lambda: signal.dlti([1.0, 0.5], [1.0, -0.5, 0.06], dt=0.01), 0.01),
])
def test_scipy_transfer_functions_and_lti(make, dt):
    system = make()
    ours = state_space_from(system)
    assert ours.dt == dt
    omega = OMEGA if dt is None else OMEGA * dt
    response = (signal.freqresp(system, omega)[1] if dt is None
                else signal.dfreqresp(system, omega)[1])
    assert_same_map(ours.frequency_response(OMEGA)[:, 0, 0], response)


def test_static_gains_and_sample_times_cross_over():
    gain = StateSpace.static([[1.0, 2.0], [3.0, 4.0]])
    for converted in (gain.to_control(), gain.to_scipy()):
        again = StateSpace.from_system(converted)
        assert again.n_states == 0 and again.dt is None
        np.testing.assert_array_equal(again.D, gain.D)
    # python-control's static gain has an unspecified timebase (dt None): continuous here
    assert StateSpace.from_system(control.ss([], [], [], [[2.0]])).dt is None
    with pytest.raises(ValueError, match="no sample time"):
        StateSpace.from_system(control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], True))
    with pytest.raises(ValueError, match="no sample time"):
        StateSpace.from_system(signal.dlti([1.0], [1.0, 0.5]))  # SciPy's default dt=True


def test_plants_from_matrices_infer_sizes_and_default_to_zero():
    plant = GeneralizedPlant.from_matrices(
        [[-1.0, 0.0], [0.0, -2.0]], B1=[[1.0], [0.0]], B2=[[0.0, 1.0], [1.0, 0.0]],
        C1=[[1.0, 1.0]], C2=[[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]], D22=np.ones((3, 2)))
    assert plant.inputs == (("w", 1), ("u", 2)) and plant.outputs == (("z", 1), ("y", 3))
    np.testing.assert_array_equal(plant.D("z", ["w", "u"]), np.zeros((1, 3)))
    np.testing.assert_array_equal(plant.D("y", "u"), np.ones((3, 2)))
    named = GeneralizedPlant.from_matrices([[-1.0]], B1=[[1.0]], B2=[[1.0]], C1=[[1.0]],
                                           C2=[[1.0]], dt=0.1, exogenous="d",
                                           control="f", performance="e", measured="m")
    assert named.inputs == (("d", 1), ("f", 1)) and named.outputs == (("e", 1), ("m", 1))
    assert named.system.dt == 0.1
    with pytest.raises(ValueError, match="disagree on the size of w .*B1 gives 1, D11 gives 2"):
        GeneralizedPlant.from_matrices([[-1.0]], B1=[[1.0]], D11=[[0.0, 0.0]])
    with pytest.raises(ValueError, match=r"B\['u'\] must have shape \(1, 1\); got \(2, 1\)"):
        GeneralizedPlant.from_matrices([[-1.0]], B2=[[1.0], [2.0]])


def test_plants_from_python_control_by_counts_or_named_groups():
    A, B, C, D = random_system(np.random.default_rng(RNG_SEED + 2))
    n = A.shape[0]
    P = control.ss(A, np.hstack([B, np.ones((n, 2))]), np.vstack([C, np.ones((1, n))]),
                   np.zeros((C.shape[0] + 1, B.shape[1] + 2)))
    by_count = GeneralizedPlant.from_system(P, nmeas=1, ncon=2)
    assert by_count.size("u") == 2 and by_count.size("y") == 1
    np.testing.assert_array_equal(by_count.B("u"), np.ones((n, 2)))
    np.testing.assert_array_equal(by_count.C("y"), np.ones((1, n)))
    groups = GeneralizedPlant.from_system(
        P, inputs=[("d", B.shape[1]), ("f", 2)], outputs={"e": C.shape[0], "m": 1})
    np.testing.assert_array_equal(groups.system.B, by_count.system.B)
    assert [name for name, _ in groups.outputs] == ["e", "m"]


class NotASystem:
    pass


@pytest.mark.parametrize("make, match", [
    (lambda: StateSpace(control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]])),
     r"StateSpace\(A, B, C, D, dt\) takes matrices; got a python-control StateSpace: "
     r"convert it with StateSpace.from_system"),
    (lambda: StateSpace(signal.lti([1.0], [1.0, 1.0])), "got a SciPy .*StateSpace.from_system"),
    (lambda: StateSpace([[-1.0]]), "needs the four matrices; got no B, C, D"),
    (lambda: StateSpace("A", [[1.0]], [[1.0]], [[0.0]]),
     "A must be a matrix of real numbers .*got str"),
    (lambda: StateSpace([[-1.0]], None, [[1.0]], [[0.0]]), "needs the four matrices; got no B"),
    (lambda: StateSpace([[-1.0j]], [[1.0]], [[1.0]], [[0.0]]), "A must be a matrix of real"),
    (lambda: StateSpace.from_system([[1.0]]),
     "expected a hinfblocks StateSpace, a python-control .*; got list: matrices go to"),
    (lambda: StateSpace.from_system("s + 1"), "expected a hinfblocks StateSpace.*; got str"),
    (lambda: StateSpace.from_system(None), "expected a hinfblocks StateSpace.*; got NoneType"),
    (lambda: StateSpace.from_system(NotASystem()), "; got NotASystem"),
    (lambda: StateSpace.from_system(control.frd([1.0, 2.0], [1.0, 2.0])),
     "expected a python-control StateSpace or TransferFunction; got a python-control "
     "FrequencyResponseData"),
    (lambda: GeneralizedPlant(control.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [1.0]], np.zeros((2, 2))),
                              [("w", 1), ("u", 1)], [("z", 1), ("y", 1)]),
     "needs a hinfblocks StateSpace; got a python-control StateSpace: use "
     r"GeneralizedPlant.from_system\(system, nmeas=..., ncon=...\)"),
    (lambda: GeneralizedPlant([[1.0]], [("w", 1)], [("z", 1)]),
     "got list: matrices go to GeneralizedPlant.from_matrices"),
    (lambda: GeneralizedPlant.from_matrices("A"), "A must be a matrix of real numbers"),
    (lambda: GeneralizedPlant.from_matrices([[-1.0]], B1=control.ss([], [], [], 1.0)),
     "B1 must be a matrix of real numbers .*got python-control StateSpace"),
    (lambda: GeneralizedPlant.from_system(control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]])),
     "partition the system either by nmeas and ncon .* or by inputs and outputs"),
    (lambda: GeneralizedPlant.from_system(control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]]),
                                          nmeas=1.0, ncon=1), "nmeas must be an int"),
    (lambda: plant_from_system([[1.0]], nmeas=1, ncon=1), "expected a hinfblocks StateSpace"),
    (lambda: to_control([[1.0]]), "to_control needs a hinfblocks StateSpace; got list"),
    (lambda: siso_coefficients(control.tf([[[1.0], [1.0]]], [[[1.0, 1.0], [1.0, 2.0]]])),
     "expected a SISO transfer function; got 1 x 2"),
    (lambda: siso_coefficients("1/(s+1)"), "expected a SISO transfer function"),
])
def test_wrong_objects_raise_a_type_error_naming_the_expected_type(make, match):
    with pytest.raises(TypeError, match=match):
        make()


def test_not_siso_is_still_a_value_error_for_existing_callers():
    mimo = control.tf([[[1.0]], [[1.0]]], [[[1.0, 1.0]], [[1.0, 2.0]]])
    with pytest.raises(ValueError, match="expected a SISO transfer function; got 2 x 1"):
        siso_coefficients(mimo)
    assert issubclass(NotSisoError, TypeError) and issubclass(NotSisoError, ValueError)
    num, den = siso_coefficients(control.tf([1.0, 30.0], [1.0, 0.1]))
    assert num.tolist() == [1.0, 30.0] and den.tolist() == [1.0, 0.1]


@pytest.mark.parametrize("nmeas, ncon, match", [(3, 1, "nmeas must be between 0 and 2"),
                                                (1, -1, "ncon must be between 0 and 2")])
def test_counts_that_do_not_fit_are_value_errors(nmeas, ncon, match):
    P = control.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [1.0]], np.zeros((2, 2)))
    with pytest.raises(ValueError, match=match):
        GeneralizedPlant.from_system(P, nmeas=nmeas, ncon=ncon)

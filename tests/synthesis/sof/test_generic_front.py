"""The generic SOF front on plants given as python-control objects, checked by python-control;
loop shifting for D22 != 0; the public gain check; controllers of designs as LTI systems.

The plant is the lightly damped oscillator of ``examples/sof_python_control.py``
(x'' + 2ζω₀x' + ω₀²x = w + u, z = [x; u], y = [x; x']): one design costs ~0.2 s.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from hinfblocks.synthesis.errors import VerificationError
from hinfblocks.synthesis.lmi.sdp import SolverStats
from hinfblocks.synthesis.results import Design
from hinfblocks.synthesis.sof.methods import sof_problem, sof_synthesis
from hinfblocks.synthesis.sof.problem import DEFAULT_DECAY_RTOL, GainBound, SofProblem
from hinfblocks.synthesis.sof.verify import verify_gain
from hinfblocks.synthesis.systems.frequency_range import FrequencyRange
from hinfblocks.synthesis.systems.lti import StateSpace
from hinfblocks.synthesis.systems.plant import GeneralizedPlant, lft_lower

W0, ZETA = 2.0, 0.01
A = np.array([[0.0, 1.0], [-W0**2, -2 * ZETA * W0]])
B = np.array([[0.0, 0.0], [1.0, 1.0]])
C = np.array([[1.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
#: The reported norm is a level-set peak; python-control's linfnorm (slycot ab13dd) computes
#: the same H∞ norm to its default tolerance 1e-10: 1e-6 leaves room for neither to matter.
NORM_RTOL = 1e-6


def oscillator(d22=0.0) -> control.StateSpace:
    D = np.array([[0.0, 0.0], [0.0, 1.0], [0.0, 0.0], [0.0, d22]])
    return control.ss(A, B, C, D)


@pytest.fixture(scope="module")
def design():
    return sof_synthesis(GeneralizedPlant.from_system(oscillator(), nmeas=2, ncon=1))


def test_the_front_on_a_python_control_plant_agrees_with_python_control(design):
    assert design.certified and design.stable and design.gain.shape == (1, 2)
    closed = oscillator().lft(design.to_control(), nu=1, ny=2)
    norm = control.linfnorm(closed)[0]
    np.testing.assert_allclose(design.verified_value, norm, rtol=NORM_RTOL)
    assert norm <= design.design_level
    # far below the open loop's resonance 1/(2ζω₀²√(1-ζ²)) = 12.5
    assert norm < 1.0 / (2 * ZETA * W0**2) / 10


def test_loop_shifting_designs_a_plant_whose_measurement_sees_the_control():
    d22 = 0.2
    P = oscillator(d22)
    # the paper's heuristic (a third of the refined method's time) is enough to show the shift
    result = sof_synthesis(GeneralizedPlant.from_system(P, nmeas=2, ncon=1), method="paper")
    assert result.certified and any("loop was shifted" in note for note in result.notes)
    K = result.gain
    # python-control closes the original plant (with D22) itself
    norm = control.linfnorm(P.lft(control.ss([], [], [], K), nu=1, ny=2))[0]
    np.testing.assert_allclose(result.verified_value, norm, rtol=NORM_RTOL)
    # the closed loop is that of K~ = K (I - D22 K)^-1 on the plant without D22
    D22 = np.array([[0.0], [d22]])
    K_shifted = K @ np.linalg.inv(np.eye(2) - D22 @ K)
    without = GeneralizedPlant.from_system(oscillator(), nmeas=2, ncon=1)
    shifted_loop = lft_lower(without, K_shifted).system
    np.testing.assert_allclose(np.sort_complex(shifted_loop.poles()),
                               np.sort_complex(result.closed_loop.system.poles()), rtol=1e-9)
    assert result.closed_loop.system.D.shape == (2, 1)


def test_the_public_check_of_a_gain_takes_no_claimed_level(design):
    problem = sof_problem(GeneralizedPlant.from_system(oscillator(), nmeas=2, ncon=1))
    for claimed in ((), (None,), (design.design_level,)):
        checked = verify_gain(problem, design.gain, *claimed)
        assert checked.checks[0].peak == pytest.approx(design.verified_value, rel=1e-9)
    with pytest.raises(VerificationError, match="exceeds the claimed level"):
        verify_gain(problem, design.gain, design.verified_value / 2)
    with pytest.raises(VerificationError, match="unstable closed loop"):
        verify_gain(problem, [[10.0, 0.0]])  # positive position feedback: x'' = 6x
    with pytest.raises(TypeError, match="K must be a matrix of real numbers"):
        verify_gain(problem, "K")
    with pytest.raises(ValueError, match=r"K must have shape \(1, 2\); got \(2, 1\)"):
        verify_gain(problem, [[1.0], [2.0]])
    with pytest.raises(ValueError, match="claimed has 2 levels for 1 bounds"):
        verify_gain(problem, design.gain, [1.0, 2.0])
    with pytest.raises(TypeError, match="problem must be a SofProblem; got GeneralizedPlant"):
        verify_gain(problem.plant, design.gain)


@pytest.mark.parametrize("band, kind, edges", [
    (None, "full", (0.0, np.inf)), ((0.0, 3.0), "low", (0.0, 3.0)),
    ((1.0, 3.0), "middle", (1.0, 3.0)), ((3.0, np.inf), "high", (3.0, np.inf)),
    ((0.0, np.inf), "full", (0.0, np.inf)), (FrequencyRange.low(2.0), "low", (0.0, 2.0)),
])
def test_bands_by_edges_in_rad_per_s(band, kind, edges):
    problem = sof_problem(GeneralizedPlant.from_system(oscillator(), nmeas=2, ncon=1),
                          band=band, constraints=[("z", "w", 5.0, (10.0, np.inf))], decay=0.1)
    assert problem.objective.range.kind == kind and problem.objective.range.band == edges
    (cap,) = problem.constraints
    assert cap.bound == 5.0 and cap.range.kind == "high" and problem.decay.sigma == 0.1
    default = sof_problem(problem.plant)
    assert not default.decay.stated
    assert default.decay.sigma == pytest.approx(DEFAULT_DECAY_RTOL * W0, rel=1e-3)


def test_a_sampled_plant_gets_its_bands_sampled():
    sampled = control.c2d(oscillator(), 0.01)
    problem = sof_problem(GeneralizedPlant.from_system(sampled, nmeas=2, ncon=1), band=(0.0, 3.0))
    assert problem.sample_time == 0.01 and problem.objective.range.sample_time == 0.01


@pytest.mark.parametrize("call, match", [
    (lambda: sof_synthesis(oscillator()),
     "plant must be a GeneralizedPlant; got StateSpace: build it with "
     r"GeneralizedPlant.from_system\(system, nmeas=..., ncon=...\)"),
    (lambda: sof_problem([[1.0]]), "plant must be a GeneralizedPlant; got list"),
    (lambda: sof_problem(GeneralizedPlant.from_system(oscillator(), nmeas=2, ncon=1),
                         objective="z"),
     r"objective must be a GainBound or an \(output, input\[, bound\[, band\]\]\) tuple"),
    (lambda: sof_problem(GeneralizedPlant.from_system(oscillator(), nmeas=2, ncon=1),
                         band="low"), "band|objective must be None .*, a FrequencyRange"),
    (lambda: sof_problem(GeneralizedPlant.from_system(oscillator(), nmeas=2, ncon=1),
                         constraints=("z", "w", 1.0)), "constraints must be a sequence of"),
    (lambda: SofProblem(oscillator(), GainBound("z", "w", FrequencyRange.full())),
     "plant must be a GeneralizedPlant; got StateSpace"),
])
def test_wrong_objects_at_the_front_are_type_errors(call, match):
    with pytest.raises(TypeError, match=match):
        call()


def test_a_plant_with_d22_is_refused_by_the_problem_with_a_pointer_to_the_front():
    plant = GeneralizedPlant.from_system(oscillator(0.2), nmeas=2, ncon=1)
    with pytest.raises(ValueError, match="sof_synthesis designs such a plant by loop shifting"):
        sof_problem(plant)


def _design_with(controller, closed_loop=None) -> Design:
    return Design(controller=controller, method="test", design_level=1.0, verified_value=1.0,
                  certified=True, stable=True, poles=np.zeros(0), solver_stats=SolverStats(),
                  design_time=0.0, closed_loop=closed_loop)


def test_controllers_of_designs_as_lti_systems(design):
    static = design.controller_system()
    assert static.n_states == 0 and static.dt is None
    np.testing.assert_array_equal(static.D, design.gain)
    np.testing.assert_array_equal(design.to_scipy().D, design.gain)
    dynamic = StateSpace([[0.5]], [[1.0, 0.0]], [[1.0]], [[0.0, 0.2]], dt=0.1)
    assert _design_with(dynamic).controller_system() is dynamic
    assert _design_with(dynamic).to_control().dt == 0.1
    sampled_loop = StateSpace([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.01)
    assert _design_with(np.eye(2), sampled_loop).controller_system().dt == 0.01


def test_a_scheduled_controller_is_not_lti_and_says_how_to_freeze_it():
    from hinfblocks.synthesis.lpv.scheduled import ScheduledController

    scheduled = ScheduledController.from_dict(
        {"AK": [[-1.0]], "BK": [[1.0, 0.0]], "CK": [[1.0], [0.0]], "DK": np.zeros((2, 2)),
         "n_y": 1, "n_u": 1, "n_r": 1})
    with pytest.raises(TypeError, match=r"not an LTI system: freeze it at parameter values, "
                                        r"design.controller.frozen\(p\)"):
        _design_with(scheduled).to_control()


@pytest.mark.slow
def test_a_sampled_plant_from_python_control_designs_a_discrete_gain():
    sampled = control.c2d(oscillator(), 0.05)
    design = sof_synthesis(GeneralizedPlant.from_system(sampled, nmeas=2, ncon=1))
    assert design.certified and design.sample_time == 0.05
    K = design.to_control()
    assert K.dt == 0.05 and K.nstates == 0
    norm = control.linfnorm(sampled.lft(K, nu=1, ny=2))[0]
    np.testing.assert_allclose(design.verified_value, norm, rtol=NORM_RTOL)


def test_a_controller_rate_reaches_the_lab_checks():
    """sof_synthesis(rate_hz=...) fills the zero-order-hold check, equal to lab_checks."""
    from hinfblocks.synthesis.sof.lab import lab_checks
    from hinfblocks.synthesis.sof.methods import sof_problem, sof_synthesis
    from hinfblocks.synthesis.systems.plant import GeneralizedPlant

    plant = GeneralizedPlant.from_matrices(
        [[0.0, 1.0], [-2.0, -0.5]], B1=[[0.0], [1.0]], B2=[[0.0], [1.0]],
        C1=[[1.0, 0.0], [0.0, 0.0]], C2=[[1.0, 0.0]], D12=[[0.0], [0.1]])
    design = sof_synthesis(plant, ("z", "w"), method="paper", rate_hz=50.0)
    expected = lab_checks(sof_problem(plant, ("z", "w")), design.gain, 50.0)
    assert design.lab.rate_hz == 50.0
    assert design.lab.sampled_spectral_radius == expected.sampled_spectral_radius < 1.0

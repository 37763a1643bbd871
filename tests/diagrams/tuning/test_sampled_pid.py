"""Sampled PIDs in the tuner (issue #13): τ tuned above the floor T/2 (FlooredPid), against a
grid of fixed-τ designs and a dense unit-circle grid of the Tustin loop written out; the
engine treating points where the mapped loop does not exist (ill-posed through its
feedthrough, an underflowed τ) as infeasible; a sampled PID with a limit (anti-windup) tuned
inside it, and refused at it."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, Demultiplexer, Gain, LinearSystem, Multiplexer

from hinfblocks.blocks import TunableController
from hinfblocks.diagrams.tuning import GainGoal, tune
from hinfblocks.diagrams.tuning.sampled import block_discrete_law
from hinfblocks.synthesis.structured import Pid, static_gain
from hinfblocks.synthesis.structured.bfgs import weak_wolfe_search
from hinfblocks.synthesis.structured.engine import StructuredProblem, local_search
from hinfblocks.synthesis.structured.objective import LoopGoal, StructuredLoop
from hinfblocks.synthesis.structured.sampled import (
    AlgebraicFeedthrough,
    FlooredPid,
    sampled_pid,
)

#: The oscillator 1/(s² + 0.2 s + 1), its position measured with noise.
OSCILLATOR = np.array([[0.0, 1.0], [-1.0, -0.2]])
PERIOD = 0.1
#: The effort weight of z = [y; ρ u]: the noise reaches u through k_p + k_d/τ, so the best
#: filter is neither the floor nor slow (about 0.2 s here).
RHO = 0.1
#: Fixed filter time constants of the comparison, from the floor T/2 to 30 T (s).
TAU_GRID = (0.05, 0.1, 0.2, 0.5, 1.0, 3.0)


def _loop(structure, limit=None):
    """ẋ = A x + [0; 1](u + d), y = x₁ + n into a PID sampled every :data:`PERIOD`,
    z = [x₁; ρ u]; exported input ``w`` = [d; n] and output ``z``."""
    builder = DiagramBuilder()
    split = builder.AddNamedSystem("split", Demultiplexer(2))
    force = builder.AddNamedSystem("force", Adder(2, 1))
    noisy = builder.AddNamedSystem("noisy", Adder(2, 1))
    plant = builder.AddNamedSystem("plant", LinearSystem(OSCILLATOR, [[0.0], [1.0]],
                                                         [[1.0, 0.0]], [[0.0]]))
    pid = builder.AddNamedSystem("pid", TunableController(structure, "y", "u", limit=limit,
                                                          period=PERIOD))
    effort = builder.AddNamedSystem("effort", Gain(RHO, 1))
    mux = builder.AddNamedSystem("mux", Multiplexer([1, 1]))
    builder.Connect(split.get_output_port(0), force.get_input_port(1))
    builder.Connect(pid.GetOutputPort("u"), force.get_input_port(0))
    builder.Connect(force.get_output_port(), plant.get_input_port())
    builder.Connect(plant.get_output_port(), noisy.get_input_port(0))
    builder.Connect(split.get_output_port(1), noisy.get_input_port(1))
    builder.Connect(noisy.get_output_port(), pid.GetInputPort("y"))
    builder.Connect(pid.GetOutputPort("u"), effort.get_input_port())
    builder.Connect(plant.get_output_port(), mux.get_input_port(0))
    builder.Connect(effort.get_output_port(), mux.get_input_port(1))
    builder.ExportInput(split.get_input_port(), "w")
    builder.ExportOutput(mux.get_output_port(0), "z")
    return builder.Build()


def _tuned(structure, limit=None):
    """``(result, block)``: the loop tuned for w -> z from three starts, and its PID."""
    diagram = _loop(structure, limit)
    result = tune(diagram, ["pid"], [GainGoal("w", "z")], starts=3)
    return result, diagram.GetSubsystemByName("pid")


@pytest.fixture(scope="module")
def tuned_tau():
    return _tuned(Pid(1))


def _gains(tuned):
    """``(k_p, k_i, k_d, τ)`` of the tuned block (its structure's reading of θ)."""
    result, block = tuned
    return tuple(float(v[0]) for v in block.structure.gains(result.theta["pid"]))


def _tustin_peak(kp, ki, kd, tau, points=200001):
    """The discrete loop's peak from w = [d; n] to z = [x₁; ρ u] from scratch: the ZOH of
    the oscillator (SciPy's matrix exponential) and K_d(z) = k_p + k_i/s + k_d s/(1 + τ s),
    s = (2/T)(z - 1)/(z + 1), on a dense grid of the unit circle (u = K_d (P_d (u + d) + n),
    so with S = 1/(1 - K_d P_d): x₁ = P_d S d + P_d K_d S n, u = K_d P_d S d + K_d S n)."""
    M = scipy.linalg.expm(np.block([[OSCILLATOR, np.array([[0.0], [1.0]])],
                                    [np.zeros((1, 3))]]) * PERIOD)
    A_d, B_d = M[:2, :2], M[:2, 2:]
    z = np.exp(1j * np.linspace(1e-9, np.pi, points))
    s = 2 / PERIOD * (z - 1) / (z + 1)
    K = kp + ki / s + kd * s / (1 + tau * s)
    P = np.linalg.solve(z[:, None, None] * np.eye(2) - A_d,
                        np.broadcast_to(B_d, (z.size, 2, 1)))[:, 0, 0]
    S = 1.0 / (1.0 - K * P)
    G = np.empty((z.size, 2, 2), complex)
    G[:, 0, 0], G[:, 0, 1] = P * S, P * K * S
    G[:, 1, 0], G[:, 1, 1] = RHO * K * P * S, RHO * K * S
    return float(np.linalg.svd(G, compute_uv=False)[:, 0].max())


@pytest.mark.slow  # six tunings beside the fixture's (about 1.5 s)
def test_a_tuned_tau_is_no_worse_than_a_grid_of_fixed_tau(tuned_tau):
    # τ tuned from τ = T (the default θ) reaches a design whose re-linearized discrete checks
    # pass, with τ above the floor T/2, and its γ is no worse than the best of six designs
    # with τ fixed from T/2 to 30 T (each tuned the same way): a check of the optimum's
    # quality along the one parameter the fixed designs do not tune; here the optimum is
    # interior, so the tuned τ beats the grid
    result = tuned_tau[0]
    assert all(c.met for c in result.checks)
    tau = _gains(tuned_tau)[3]
    assert 0.05 < tau < 3.0
    fixed = [_tuned(Pid(1, tau=t))[0].value for t in TAU_GRID]
    assert result.value <= min(fixed) * (1 + 1e-6)
    assert result.value < 0.999 * min(fixed)


@pytest.mark.slow  # the fixture's tuning and a dense grid (0.3 s)
def test_the_tuned_blocks_law_is_the_tustin_pid_at_the_tuned_theta(tuned_tau):
    # the block's own update (its AutoDiff Jacobian) against K_c(s) at s = (2/T)(z-1)/(z+1)
    # with the tuned gains, and the reported γ against the loop with that Tustin PID
    # written out on a dense unit-circle grid (the checks' level-set peak bounds it above)
    result, block = tuned_tau
    kp, ki, kd, tau = _gains(tuned_tau)
    law = block_discrete_law(block, result.contexts[0])
    assert law.dt == PERIOD and law.n_states == 2
    for omega in (0.01, 0.7, 5.0, 20.0, 31.0):
        z = np.exp(1j * omega * PERIOD)
        s = 2 / PERIOD * (z - 1) / (z + 1)
        assert complex(law.evaluate(z)[0, 0]) == pytest.approx(
            kp + ki / s + kd * s / (1 + tau * s), rel=1e-10)
    grid = _tustin_peak(kp, ki, kd, tau)
    assert grid <= result.value <= grid * (1 + 1e-6)


def _one_loop(structure, feedthrough=None):
    """ẋ = -x + u + w, y = x, z = x with ``structure`` (through ``feedthrough`` D22):
    one StructuredProblem whose loop is its own decay loop."""
    matrices = dict(A=[[-1.0]], B1=[[1.0]], B2=[[1.0]], C1=[[1.0]], C2=[[1.0]], D11=[[0.0]],
                    D12=[[0.0]], D21=[[0.0]])
    seen = structure if feedthrough is None else AlgebraicFeedthrough(structure, feedthrough)
    loop = StructuredLoop(matrices, seen, [LoopGoal(np.array([0]), np.array([0]))])
    return StructuredProblem((loop,), (loop,), 0.0)


def test_where_the_mapped_loop_does_not_exist_the_engine_sees_infeasible():
    # k = 2 through D22 = 0.5: 1 - 0.5 k = 0, the loop is ill-posed (AlgebraicFeedthrough
    # raises LinAlgError there); a PID with log τ = -800: τ = 0, Ω infinite. Both are
    # c = inf, not admissible, and a line search whose unit step lands exactly on k = 2
    # backs off to a finite point (before: the LinAlgError ended the whole design)
    problem = _one_loop(static_gain(1, 1), [[0.5]])
    assert problem.constraint([2.0]) == (np.inf, None)
    assert not problem.admissible([2.0])
    f, g = problem.constraint([3.0])  # k̃ = 3/(1 - 1.5) = -6: stable, α = -7
    assert f == pytest.approx(-7.0)
    t, x, f_new, _, _ = weak_wolfe_search(problem.constraint, np.array([3.0]), f, g,
                                          np.array([-1.0]))
    assert 0 < t < 1 and 2.0 < x[0] < 3.0 and np.isfinite(f_new) and f_new < f
    underflowed = _one_loop(Pid(1))
    assert underflowed.constraint([1.0, 1.0, 0.1, -800.0]) == (np.inf, None)
    assert underflowed.constraint([1.0, 1.0, 0.1, np.inf]) == (np.inf, None)
    start = local_search(problem, [2.0])
    assert start.value == np.inf
    assert start.reason == "not stabilized (the closed loop does not exist at the start)"


def test_a_floored_pid_is_the_pid_above_its_floor_with_its_derivatives():
    # τ = τ_min (1 + e^φ): Ω is Pid(1, tau=τ)'s, ∂Ω/∂φ matches central differences, and θ
    # round-trips through theta_of_gains
    floored = FlooredPid(2, tau_floor=[0.005, 0.02])
    theta = np.array([1.0, -2.0, 3.0, 0.5, 0.2, 0.4, 0.3, -1.0])
    kp, ki, kd, tau = floored.gains(theta)
    np.testing.assert_allclose(tau, [0.005 * (1 + np.exp(0.3)), 0.02 * (1 + np.exp(-1.0))],
                               rtol=1e-15)
    fixed = Pid(2, tau=tuple(tau))
    np.testing.assert_allclose(floored.omega(theta), fixed.omega(theta[:6]), rtol=1e-15)
    derivatives = floored.omega_derivatives(theta)
    for k in range(8):
        step = np.zeros(8)
        step[k] = 1e-6
        difference = (floored.omega(theta + step) - floored.omega(theta - step)) / 2e-6
        np.testing.assert_allclose(derivatives[k], difference, rtol=1e-7, atol=1e-6)
    np.testing.assert_allclose(floored.theta_of_gains(kp, ki, kd, tau), theta, rtol=1e-14)
    # far below: τ stays at the floor (no underflow), far above: no derivative action
    assert floored.gains([0] * 6 + [-800.0, -800.0])[3].tolist() == [0.005, 0.02]
    assert np.all(np.isfinite(floored.omega([1.0] * 6 + [800.0, 800.0])))


@pytest.mark.parametrize("kwargs, match", [
    (dict(tau=0.1, tau_floor=0.05), r"a FlooredPid tunes its filter time constants "
                                    r"\(tau=None\); got tau=\(0\.1,\)"),
    (dict(tau_floor=0.0), r"tau_floor must be positive finite time constants in s; got 0\.0"),
    (dict(tau_floor=[0.1, 0.2, 0.3]), r"tau_floor must be 1 value \(one channel\); got 3: "
                                      r"\[0\.1, 0\.2, 0\.3\]"),
    (dict(tau_floor=np.inf), r"tau_floor must be positive finite time constants in s; got inf"),
])
def test_a_bad_floor_is_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FlooredPid(1, **kwargs)


def test_a_floor_that_is_not_numbers_is_a_type_error():
    with pytest.raises(TypeError, match=r"tau_floor must be a number or a sequence of numbers; "
                                        r"got str 'fast'"):
        FlooredPid(1, tau_floor="fast")
    with pytest.raises(ValueError, match=r"tau_floor must be 1 value or 2 \(one per channel\); "
                                         r"got 3"):
        FlooredPid(2, tau_floor=[0.1, 0.2, 0.3])


@pytest.mark.parametrize("gains, error, match", [
    ((1.0, 1.0, 1.0, 0.05), ValueError,
     r"tau must be finite and above the floor \[0\.05\] s; got \[0\.05\]"),
    ((1.0, 1.0, 1.0, np.inf), ValueError,
     r"tau must be finite and above the floor \[0\.05\] s; got \[inf\]"),
    ((1.0, 1.0, 1.0, np.nan), ValueError, r"tau must be finite .* got \[nan\]"),
    (([1.0, 2.0], 1.0, 1.0, 0.1), ValueError, r"kp must be 1 value \(one channel\); got 2: "
                                               r"\[1\.0, 2\.0\]"),
    ((1.0, 1.0, 1.0, [0.1, 0.2]), ValueError, r"tau must be 1 value \(one channel\); got 2"),
    ((1.0, np.nan, 1.0, 0.1), ValueError,
     r"kp, ki, kd must be finite; got \[\[1\.0\], \[nan\], \[1\.0\]\]"),
    ((1.0, 1.0, "big", 0.1), TypeError,
     r"kd must be a number or a sequence of numbers; got str 'big'"),
    ((1.0, 1.0, 1.0, None), ValueError, r"this PID tunes tau: give tau"),
])
def test_bad_gains_for_theta_are_named(gains, error, match):
    # below or at the floor (φ = -inf), τ = inf (φ = inf), the wrong count, a non-number:
    # each refused at the call with what was expected and what came
    with pytest.raises(error, match=match):
        FlooredPid(1, tau_floor=0.05).theta_of_gains(*gains)


@pytest.mark.parametrize("structure, period, error, match", [
    ("x", 0.1, TypeError, r"structure must be a Pid; got str"),
    (static_gain(1, 1), 0.1, TypeError, r"structure must be a Pid; got AffineGain"),
    (Pid(1), 0.0, ValueError, r"period must be a positive finite number of seconds; got 0\.0"),
    (Pid(1, tau=0.1), "0.1", TypeError, r"period must be a number of seconds; got str"),
])
def test_a_bad_structure_or_period_for_sampled_pid_is_named(structure, period, error, match):
    with pytest.raises(error, match=match):
        sampled_pid(structure, period)


def test_sampled_pid_floors_a_tuned_tau_and_keeps_the_rest():
    # τ tuned: the floor T/2 per channel; a fixed τ and an already floored PID: themselves
    assert sampled_pid(Pid(2), 0.1) == FlooredPid(2, tau_floor=0.05)
    fixed, floored = Pid(1, tau=0.01), FlooredPid(1, tau_floor=0.3)
    assert sampled_pid(fixed, 0.1) is fixed and sampled_pid(floored, 0.1) is floored


@pytest.mark.slow  # two tunings (about 0.35 s)
def test_a_sampled_pid_with_a_limit_is_tuned_inside_it():
    # the tuner linearizes the limited PID inside its limit (the plain law: anti-windup
    # inactive), so the design and checks are the unlimited block's; the tuned block with
    # the limit runs the same discrete law there
    (limited, block), (plain, unlimited) = _tuned(Pid(1), limit=5.0), _tuned(Pid(1))
    assert all(c.met for c in limited.checks)
    assert limited.value == pytest.approx(plain.value, rel=1e-12)
    assert block.limit.tolist() == [5.0]
    law = block_discrete_law(block, limited.contexts[0])
    expected = block_discrete_law(unlimited, plain.contexts[0])
    for name in "ABCD":
        np.testing.assert_allclose(getattr(law, name), getattr(expected, name), rtol=1e-12)


def test_a_sampled_pid_held_at_its_limit_is_refused_as_an_operating_point():
    # u_h = 0.5 = the limit held (an equilibrium for e = 0 with k_i x_I = 0.5): the block
    # holds its output there, so its linearization (the plain law's) would not be the loop's
    builder = DiagramBuilder()
    pid = builder.AddNamedSystem("pid", TunableController(
        Pid(1, tau=0.05), "e", "u", initial=[0.0, 1.0, 0.0], limit=0.5, period=PERIOD))
    builder.ExportInput(pid.e_input, "e")
    builder.ExportOutput(pid.u_output, "u")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    own = pid.GetMyMutableContextFromRoot(context)
    own.get_mutable_discrete_state(pid._state_index).SetFromVector([0.5, 0.0])
    own.get_mutable_discrete_state(pid._held_index).SetFromVector([0.5])
    with pytest.raises(ValueError, match=r"'pid' is at its limit \[0.5\] at operating point 0 "
                                         r"\(output \[0.5\]\)"):
        tune(diagram, ["pid"], [GainGoal("e", "u")], operating_points=[context])

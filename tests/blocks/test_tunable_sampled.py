"""TunableGain(..., period=T): samples its inputs at t_k = kT, holds K y(t_k) (zero-order hold),
converts to AutoDiffXd and symbolic, and the tuner's cut hook still replaces its output."""

import numpy as np
import pytest
from pydrake.autodiffutils import InitializeAutoDiff
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Sine

from hinfblocks.blocks import TunableGain

PERIOD = 0.1


def test_the_output_is_the_gain_times_the_input_at_the_last_sample():
    # y(t) = sin(3 t), K = [[2], [-1]]: on (kT, (k+1)T) the output is K sin(3 kT), exactly
    # (a simulator stopped at kT itself, k > 0, still shows the previous value: Drake updates
    # at the start of its next step)
    builder = DiagramBuilder()
    source = builder.AddNamedSystem("source", Sine(1.0, 3.0, 0.0, 1))
    block = builder.AddNamedSystem("k", TunableGain("y", [("u", 2)], initial=[[2.0], [-1.0]],
                                                    period=PERIOD))
    builder.Connect(source.get_output_port(0), block.GetInputPort("y"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    for t in (0.0, 0.05, 0.1001, 0.1999, 0.2001, 0.73):
        simulator.AdvanceTo(t)
        u = block.GetOutputPort("u").Eval(block.GetMyContextFromRoot(simulator.get_context()))
        k = np.floor(t / PERIOD)
        np.testing.assert_allclose(u, np.array([2.0, -1.0]) * np.sin(3.0 * k * PERIOD),
                                   rtol=0, atol=1e-14)
        np.testing.assert_array_equal(block.held(block.GetMyContextFromRoot(
            simulator.get_context())), u)


def test_a_sampled_gain_has_no_feedthrough_and_converts_with_its_period():
    block = TunableGain(["a", "b"], "u", initial=[[1.0, -2.0]], period=PERIOD)
    assert not block.HasAnyDirectFeedthrough()
    for system in (block.ToAutoDiffXd(), block.ToSymbolic()):
        assert system.period == PERIOD and not system.HasAnyDirectFeedthrough()
        np.testing.assert_array_equal(system.gain(system.CreateDefaultContext()), [[1, -2]])
    # the periodic update in AutoDiffXd: u_k = K y with its derivatives K
    ad = block.ToAutoDiffXd()
    context = ad.CreateDefaultContext()
    xi = InitializeAutoDiff(np.zeros(2)).reshape(-1)
    ad.GetInputPort("a").FixValue(context, xi[:1] + 3.0)
    ad.GetInputPort("b").FixValue(context, xi[1:] + 0.5)
    held = ad.EvalUniquePeriodicDiscreteUpdate(context).get_vector().CopyToVector()
    assert held[0].value() == 3.0 - 1.0
    np.testing.assert_array_equal(held[0].derivatives(), [1.0, -2.0])


def test_the_cut_hook_replaces_the_held_output():
    block = TunableGain("y", "u", initial=[[4.0]], period=PERIOD)
    context = block.CreateDefaultContext()
    block.GetInputPort("y").FixValue(context, [1.0])
    context.SetDiscreteState(block.EvalUniquePeriodicDiscreteUpdate(context))
    assert block.GetOutputPort("u").Eval(context)[0] == 4.0
    block.set_hooks(context, 1.0, [0.25])
    assert block.GetOutputPort("u").Eval(context)[0] == 0.25


@pytest.mark.parametrize("period, error, message", [
    (0.0, ValueError, r"positive finite number of seconds .* got 0.0"),
    (-0.1, ValueError, r"got -0.1"),
    (np.inf, ValueError, r"got inf"),
    ("0.1", TypeError, r"period must be a number of seconds or None; got str"),
    (True, TypeError, r"got bool"),
])
def test_a_bad_period_is_named(period, error, message):
    with pytest.raises(error, match=message):
        TunableGain("y", "u", period=period)


def test_a_continuous_gain_holds_nothing():
    block = TunableGain("y", "u")
    assert block.period is None and block.HasAnyDirectFeedthrough()
    with pytest.raises(ValueError, match=r"continuous \(period=None\): it holds nothing"):
        block.held(block.CreateDefaultContext())


def test_a_sampled_controller_runs_its_difference_equation():
    # x_{k+1} = 0.5 x_k + y_k, u_k = 2 x_k - y_k (Ω = [D, C; B, A] = [[-1, 2], [1, 0.5]]),
    # y(t) = sin(3 t): the held output on (kT, (k+1)T) is u_k, exactly
    from hinfblocks.blocks import TunableController
    from hinfblocks.synthesis.structured import fixed_order

    builder = DiagramBuilder()
    source = builder.AddNamedSystem("source", Sine(1.0, 3.0, 0.0, 1))
    block = builder.AddNamedSystem("k", TunableController(fixed_order(1, 1, 1), "y", "u",
                                                          initial=[-1.0, 2.0, 1.0, 0.5],
                                                          period=PERIOD))
    builder.Connect(source.get_output_port(0), block.GetInputPort("y"))
    diagram = builder.Build()
    assert not block.HasAnyDirectFeedthrough() and block.ToAutoDiffXd().period == PERIOD
    assert block.controller(block.CreateDefaultContext()).dt == PERIOD
    simulator = Simulator(diagram)
    x = 0.0
    for k in range(6):
        y = np.sin(3.0 * k * PERIOD)
        u, x = 2.0 * x - y, 0.5 * x + y
        simulator.AdvanceTo((k + 0.5) * PERIOD)
        context = block.GetMyContextFromRoot(simulator.get_context())
        assert block.GetOutputPort("u").Eval(context)[0] == pytest.approx(u, abs=1e-14)


def test_a_sampled_pid_runs_the_tustin_pid():
    # K_d(z) = k_p + k_i (T/2)(z+1)/(z-1) + k_d s_z/(1 + τ s_z), s_z = (2/T)(z-1)/(z+1),
    # written out as its difference equation: u_k = k_p y_k + I_k + D_k with
    # I_k = I_{k-1} + k_i (T/2)(y_k + y_{k-1}) and
    # (1 + 2τ/T) D_k = (2τ/T - 1) D_{k-1} + (2 k_d/T)(y_k - y_{k-1}); against Drake; and the
    # block's discrete controller equals K_c at s = (2/T) (z-1)/(z+1) on the unit circle
    from hinfblocks.blocks import TunableController
    from hinfblocks.blocks.tunable import discrete_controller
    from hinfblocks.synthesis.structured import Pid

    kp, ki, kd, tau = 1.5, 4.0, 0.3, 0.05
    structure = Pid(1, tau=tau)
    builder = DiagramBuilder()
    source = builder.AddNamedSystem("source", Sine(1.0, 3.0, 0.0, 1))
    block = builder.AddNamedSystem("pid", TunableController(structure, "e", "u",
                                                            initial=[kp, ki, kd],
                                                            period=PERIOD))
    builder.Connect(source.get_output_port(0), block.GetInputPort("e"))
    simulator = Simulator(builder.Build())
    integral = derivative = previous = 0.0
    for k in range(8):
        y = np.sin(3.0 * k * PERIOD)
        integral += ki * PERIOD / 2 * (y + previous)
        derivative = ((2 * tau / PERIOD - 1) * derivative + 2 * kd / PERIOD * (y - previous)) \
            / (1 + 2 * tau / PERIOD)
        previous = y
        simulator.AdvanceTo((k + 0.5) * PERIOD)
        context = block.GetMyContextFromRoot(simulator.get_context())
        assert block.GetOutputPort("u").Eval(context)[0] == pytest.approx(
            kp * y + integral + derivative, abs=1e-13)
    K = discrete_controller(structure, [kp, ki, kd], PERIOD)
    for omega in (0.5, 7.0, 30.0):
        z = np.exp(1j * omega * PERIOD)
        s = 2 / PERIOD * (z - 1) / (z + 1)
        assert complex(K.evaluate(z)[0, 0]) == pytest.approx(
            kp + ki / s + kd * s / (1 + tau * s), rel=1e-12)


def test_a_sampled_pid_with_tau_tuned_runs_the_floored_tustin_pid():
    # Pid(1) with τ tuned, sampled every T: the block's structure is FlooredPid with the floor
    # T/2 (τ = (T/2)(1 + e^φ)), and its update is the Tustin PID at those gains, read from the
    # block's own AutoDiff Jacobian (block_discrete_law) and compared on the unit circle with
    # K_c(s) = k_p + k_i/s + k_d s/(1 + τ s) at s = (2/T)(z - 1)/(z + 1)
    from hinfblocks.blocks import TunableController
    from hinfblocks.diagrams.tuning.sampled import block_discrete_law
    from hinfblocks.synthesis.structured import Pid
    from hinfblocks.synthesis.structured.sampled import TUSTIN_TAU_FLOOR, FlooredPid

    block = TunableController(Pid(1), "e", "u", period=PERIOD)
    assert isinstance(block.structure, FlooredPid)
    assert block.structure.tau_floor == (TUSTIN_TAU_FLOOR * PERIOD,) == (0.05,)
    assert block.ToAutoDiffXd().structure == block.structure  # not floored twice
    kp, ki, kd, tau = 1.5, 4.0, 0.3, 0.12
    context = block.CreateDefaultContext()
    block.set_theta(context, block.structure.theta_of_gains(kp, ki, kd, tau))
    law = block_discrete_law(block, context)
    for omega in (0.5, 7.0, 30.0):
        z = np.exp(1j * omega * PERIOD)
        s = 2 / PERIOD * (z - 1) / (z + 1)
        assert complex(law.evaluate(z)[0, 0]) == pytest.approx(
            kp + ki / s + kd * s / (1 + tau * s), rel=1e-12)
    # a fixed τ (even below the floor) is the user's: kept as given
    assert TunableController(Pid(1, tau=0.01), "e", "u", period=PERIOD).structure.tau == \
        (0.01,)


def test_a_sampled_tracking_time_below_the_period_is_refused():
    from hinfblocks.blocks import TunableController
    from hinfblocks.synthesis.structured import Pid

    with pytest.raises(ValueError, match=r"tracking_time must be at least the period 0\.1 s "
                                         r"for a sampled PID .* got \[0\.05\]"):
        TunableController(Pid(1, tau=0.05), "e", "u", limit=1.0, tracking_time=0.05,
                          period=PERIOD)


def test_the_sampled_tracking_time_rule_is_floored_at_the_period():
    # T_t = sqrt(|k_d / k_i|) = 0.01 s < T: the discrete rule takes T; T_t = |k_p / k_i| = 2 s
    # above T stays as the continuous rule gives it
    from hinfblocks.blocks import TunableController
    from hinfblocks.synthesis.structured import Pid

    fast = TunableController(Pid(1, tau=0.05), "e", "u", initial=[1.0, 4.0, 4e-4], limit=1.0,
                             period=PERIOD)
    assert fast.tracking_times(fast.CreateDefaultContext()).tolist() == [PERIOD]
    slow = TunableController(Pid(1, tau=0.05), "e", "u", initial=[8.0, 4.0, 0.0], limit=1.0,
                             period=PERIOD)
    assert slow.tracking_times(slow.CreateDefaultContext()).tolist() == [2.0]


def _sampled_pid_output(limit, values, source, tracking_time=None):
    """The held outputs at (k + 1/2) T, k < 12, of a sampled PID (τ = 0.05 s) driven by
    ``source``."""
    from hinfblocks.blocks import TunableController
    from hinfblocks.synthesis.structured import Pid

    builder = DiagramBuilder()
    source = builder.AddNamedSystem("source", source)
    block = builder.AddNamedSystem("pid", TunableController(
        Pid(1, tau=0.05), "e", "u", initial=values, limit=limit, tracking_time=tracking_time,
        period=PERIOD))
    builder.Connect(source.get_output_port(0), block.GetInputPort("e"))
    simulator = Simulator(builder.Build())
    out = []
    for k in range(12):
        simulator.AdvanceTo((k + 0.5) * PERIOD)
        out.append(block.GetOutputPort("u").Eval(block.GetMyContextFromRoot(
            simulator.get_context()))[0])
    return np.array(out)


def test_inside_its_limit_a_sampled_pid_is_exactly_its_plain_law():
    # |w_k| < L at every sample: sat(w) = w, and the back-calculation adds T g (w - w) = 0
    values = [1.5, 4.0, 0.3]
    plain = _sampled_pid_output(None, values, Sine(1.0, 3.0, 0.0, 1))
    limited = _sampled_pid_output(50.0, values, Sine(1.0, 3.0, 0.0, 1))
    assert np.abs(plain).max() < 50.0 and np.abs(plain).max() > 1.0
    np.testing.assert_array_equal(limited, plain)


def _step_loop(limit, tracking_time):
    """e = 1 - x into a sampled PID (T = 0.1 s, τ = 0.05 s) whose held output drives an
    integrator ẋ = u (exact for a held input, whatever the integrator's step)."""
    from pydrake.systems.primitives import Adder, ConstantVectorSource, Gain, Integrator

    from hinfblocks.blocks import TunableController
    from hinfblocks.synthesis.structured import Pid

    builder = DiagramBuilder()
    reference = builder.AddNamedSystem("reference", ConstantVectorSource([1.0]))
    negate = builder.AddNamedSystem("negate", Gain(-1.0, 1))
    error = builder.AddNamedSystem("error", Adder(2, 1))
    plant = builder.AddNamedSystem("plant", Integrator(1))
    pid = builder.AddNamedSystem("pid", TunableController(
        Pid(1, tau=STEP_GAINS[3]), "e", "u", initial=STEP_GAINS[:3], limit=limit,
        tracking_time=tracking_time, period=PERIOD))
    builder.Connect(reference.get_output_port(), error.get_input_port(0))
    builder.Connect(plant.get_output_port(), negate.get_input_port())
    builder.Connect(negate.get_output_port(), error.get_input_port(1))
    builder.Connect(error.get_output_port(), pid.GetInputPort("e"))
    builder.Connect(pid.GetOutputPort("u"), plant.get_input_port())
    return builder.Build(), pid, plant


#: k_p, k_i, k_d, τ of the step test: w_0 = k_p + k_i T/2 + 2 k_d/(T + 2τ) = 3.15, far beyond
#: the limit 0.5.
STEP_GAINS = (2.0, 3.0, 0.1, 0.05)
STEP_LIMIT = 0.5


def _step_recursion(tracking_time, samples):
    """``(u_k, x_k, w_k)`` of the step loop from the equations of the class docstring written
    out: x_{k+1} = x_k + T u_k (the held integrator), e_k = 1 - x_k,
    (1 + 2τ/T) D_k = (2τ/T - 1) D_(k-1) + (2 k_d/T)(e_k - e_(k-1)),
    w_k = k_p e_k + k_i (ξ_k + (T/2) e_k) + D_k, u_k = sat(w_k),
    ξ_(k+1) = ξ_k + T e_k + T (u_k - w_k)/(k_i T_t)."""
    kp, ki, kd, tau = STEP_GAINS
    T = PERIOD
    x = xi = derivative = previous = 0.0
    out = []
    for _ in range(samples):
        e = 1.0 - x
        derivative = ((2 * tau / T - 1) * derivative + 2 * kd / T * (e - previous)) \
            / (1 + 2 * tau / T)
        w = kp * e + ki * (xi + T / 2 * e) + derivative
        u = min(max(w, -STEP_LIMIT), STEP_LIMIT)
        out.append((u, x, w))
        xi += T * e + T * (u - w) / (ki * tracking_time)
        x += T * u
        previous = e
    return np.array(out)


#: Samples of the step runs (6 s): the loop without anti-windup peaks at sample 35.
STEP_SAMPLES = 60


def _simulated_step(tracking_time):
    """Drake's step loop over :data:`STEP_SAMPLES` samples: ``(held, at_sample, midway)``,
    the block's held output u_k read at (k + 1/2) T and the integrator's position at kT and
    at (k + 1/2) T."""
    diagram, pid, plant = _step_loop(STEP_LIMIT, tracking_time)
    simulator = Simulator(diagram)
    context = simulator.get_context()

    def position():
        return plant.get_output_port().Eval(plant.GetMyContextFromRoot(context))[0]

    held, at_sample, midway = [], [], []
    for k in range(STEP_SAMPLES):
        simulator.AdvanceTo(k * PERIOD)
        at_sample.append(position())
        simulator.AdvanceTo((k + 0.5) * PERIOD)
        held.append(pid.GetOutputPort("u").Eval(pid.GetMyContextFromRoot(context))[0])
        midway.append(position())
    return np.array(held), np.array(at_sample), np.array(midway)


@pytest.mark.parametrize("tracking_time", [0.3, 1e9])
def test_a_saturated_sampled_pid_holds_the_limit_and_unwinds_by_back_calculation(
        tracking_time):
    # the step drives w_k beyond L: the held output is exactly L while saturated; Drake's
    # hybrid loop equals the recursion of the documented equations to 1e-12 (T_t = 0.3 s, and
    # T_t = 1e9 s: practically no anti-windup, g ≈ 0), the position x_k at kT and
    # x_k + u_k T/2 halfway through the sample
    held, at_sample, midway = _simulated_step(tracking_time)
    u, x, w = _step_recursion(tracking_time, STEP_SAMPLES).T
    np.testing.assert_allclose(held, u, rtol=0, atol=1e-12)
    saturated = np.abs(w) > STEP_LIMIT
    assert saturated.sum() >= 10
    np.testing.assert_array_equal(held[saturated], STEP_LIMIT * np.sign(w[saturated]))
    np.testing.assert_allclose(at_sample, x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(midway, x + 0.5 * PERIOD * u, rtol=0, atol=1e-12)


def _leaves_saturation(held):
    """The first sample k at which the held output is inside the limit, every sample before
    it held at the limit (the block holds exactly ±L while saturated)."""
    k = int(np.argmax(np.abs(held) < STEP_LIMIT))
    assert k > 0 and np.all(np.abs(held[:k]) == STEP_LIMIT)
    return k


def test_the_sampled_anti_windup_leaves_saturation_sooner_and_overshoots_less():
    # the step with T_t = 0.3 s against practically none (T_t = 1e9 s), read from Drake's
    # simulation of the block: the integrator that is not corrected winds up, the loop stays
    # saturated longer and overshoots more: it leaves saturation at sample 16 (overshoot 8 %)
    # against 34 (72 %), the numbers the README states; the recursion of the documented
    # equations gives the same sample and the same peak (to 1e-12). The position is
    # piecewise linear (a held input into an integrator), so its peak is at a sample instant
    found = {}
    for tracking_time in (0.3, 1e9):
        held, at_sample, _ = _simulated_step(tracking_time)
        u, x, w = _step_recursion(tracking_time, STEP_SAMPLES).T
        leaves, overshoot = _leaves_saturation(held), at_sample.max() - 1.0
        assert leaves == int(np.argmax(np.abs(w) < STEP_LIMIT))
        assert overshoot == pytest.approx(x.max() - 1.0, abs=1e-12)
        assert np.argmax(at_sample) < STEP_SAMPLES - 1  # the peak is inside the run
        found[tracking_time] = leaves, round(100 * overshoot)
    assert found == {0.3: (16, 8), 1e9: (34, 72)}


def test_the_discrete_law_read_from_the_blocks_update_is_their_structures():
    # the tuner verifies with (A_K, B_K, C_K, D_K) from the AutoDiff Jacobian of the block's
    # own periodic update and output: for a first-order controller (2 inputs, 1 output) and a
    # gain with a tie, equal to the structure's reading of θ; a cut hook c = 0.25 scales the
    # output's dependence on the held value (u = (1 - c) u_h + v) and so C_K, D_K
    from hinfblocks.blocks import TunableController
    from hinfblocks.diagrams.tuning.sampled import block_discrete_law
    from hinfblocks.synthesis.structured import fixed_order

    structure = fixed_order(1, 1, 2)  # Ω = [D (1x2), C; B (1x2), A]
    theta = np.array([0.3, -0.7, 1.5, 0.2, -0.4, 0.6])
    controller = TunableController(structure, [("y", 2)], "u", period=PERIOD)
    context = controller.CreateDefaultContext()
    controller.set_theta(context, theta)
    law, expected = block_discrete_law(controller, context), structure.controller(theta)
    assert law.dt == PERIOD
    for name in "ABCD":
        np.testing.assert_allclose(getattr(law, name), getattr(expected, name), rtol=1e-14)
    gain = TunableGain(["a", "b"], [("u", 2)], ties=[[0, 1], [1, -1]],
                       initial=[[2.0, -3.0], [-3.0, 0.0]], period=PERIOD)
    context = gain.CreateDefaultContext()
    gain.set_hooks(context, 0.25, [0.0, 0.0])
    law = block_discrete_law(gain, context)
    assert law.n_states == 0
    np.testing.assert_allclose(law.D, 0.75 * np.array([[2.0, -3.0], [-3.0, 0.0]]), rtol=1e-14)

"""TunableGain, TunableController and AnalysisPoint: their laws, structure, hooks and scalar
conversions; the controller's saturation with back-calculation anti-windup."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, InitializeAutoDiff
from pydrake.symbolic import Expression, Variable

from hinfblocks.blocks import AnalysisPoint, TunableGain


def _evaluate(block, context, inputs):
    for name, value in inputs.items():
        block.GetInputPort(name).FixValue(context, value)
    return np.concatenate([np.asarray(block.GetOutputPort(name).Eval(context))
                           for name, _ in block.outputs])


def test_the_gain_law_with_fixed_zeros_and_ties_on_named_ports():
    # u = K y with K = [[a, 0, b], [b, c, 0]]: 3 parameters; y = [1, 2, 3] -> u = [a + 3b, b + 2c]
    block = TunableGain(["p", ("q", 2)], [("u", 2)], ties=[[0, -1, 1], [1, 2, -1]])
    assert (block.n_u, block.n_y, block.n_params) == (2, 3, 3)
    context = block.CreateDefaultContext()
    block.set_theta(context, [1.0, 10.0, 100.0])
    u = _evaluate(block, context, {"p": [1.0], "q": [2.0, 3.0]})
    np.testing.assert_array_equal(u, [1.0 + 30.0, 10.0 + 200.0])
    np.testing.assert_array_equal(block.gain(context), [[1, 0, 10], [10, 100, 0]])


def test_a_gain_that_does_not_fit_the_structure_is_refused():
    block = TunableGain(["a", "b"], "u", free=[[True, False]])
    context = block.CreateDefaultContext()
    with pytest.raises(ValueError, match="does not fit the block's structure"):
        block.set_gain(context, [[1.0, 2.0]])
    with pytest.raises(ValueError, match=r"finite 1 x 2 matrix .* got \[\[1.0\]\]"):
        block.set_gain(context, [[1.0]])
    with pytest.raises(ValueError, match="theta must be 1 finite numbers"):
        block.set_theta(context, [1.0, 2.0])


def test_the_initial_gain_is_the_default_and_survives_conversion():
    block = TunableGain(["a", "b"], "u", initial=[[2.0, -3.0]])
    for system in (block, block.ToAutoDiffXd(), block.ToSymbolic()):
        context = system.CreateDefaultContext()
        np.testing.assert_array_equal(system.gain(context), [[2.0, -3.0]])


def test_the_cut_hook_replaces_the_law_by_the_injected_control_in_autodiff():
    # c = 1: u = v whatever y; du/dv = I, du/dy = 0 (the tuner's linearization of a cut block)
    block = TunableGain(["a", "b"], [("u", 2)], initial=[[1.0, 2.0], [3.0, 4.0]]).ToAutoDiffXd()
    context = block.CreateDefaultContext()
    xi = InitializeAutoDiff(np.zeros(4)).reshape(-1)
    block.GetInputPort("a").FixValue(context, xi[:1] + 5.0)
    block.GetInputPort("b").FixValue(context, xi[1:2] + 7.0)
    block.set_hooks(context, 1.0, xi[2:])
    u = block.GetOutputPort("u").Eval(context)
    np.testing.assert_array_equal([v.value() for v in u], [0.0, 0.0])
    J = np.array([v.derivatives() for v in u])
    np.testing.assert_array_equal(J, [[0, 0, 1, 0], [0, 0, 0, 1]])
    assert isinstance(u[0], AutoDiffXd)


def test_the_analysis_point_passes_injects_and_opens_symbolically():
    point = AnalysisPoint(2).ToSymbolic()
    context = point.CreateDefaultContext()
    s = [Variable("s0"), Variable("s1")]
    point.signal_input.FixValue(context, [Expression(v) for v in s])
    assert [str(e) for e in point.signal_output.Eval(context)] == ["s0", "s1"]
    point.set_hooks(context, 1.0, [0.5, -0.5])  # opened: only the injection passes
    assert [e.Evaluate() for e in point.signal_output.Eval(context)] == [0.5, -0.5]


@pytest.mark.parametrize("size, message", [(0, "positive integer"), (1.5, "positive integer"),
                                           (True, "positive integer")])
def test_a_bad_analysis_point_size_is_named(size, message):
    with pytest.raises(ValueError, match=message):
        AnalysisPoint(size)


def test_bad_port_lists_are_named():
    with pytest.raises(ValueError, match="distinct non-empty names"):
        TunableGain(["a", "a"], "u")
    with pytest.raises(TypeError, match=r"a name \(a scalar port\) or a \(name, size\) pair"):
        TunableGain([("a", "2")], "u")


def test_a_tunable_pid_is_the_structures_controller_and_converts():
    # u = C_K x_K + D_K y, ẋ_K = A_K x_K + B_K y with Ω(θ) of the PID structure; the same in
    # AutoDiffXd (the tuner's linearization) at a state and input of its own.
    from hinfblocks.blocks import TunableController
    from hinfblocks.synthesis.structured import Pid

    structure = Pid(1)
    theta = structure.theta_of_gains(2.0, 5.0, 0.3, 0.02)
    K = structure.controller(theta)
    x, y = np.array([0.2, -0.1]), np.array([0.5])
    for block in (TunableController(structure, "e", "u", initial=theta),
                  TunableController(structure, "e", "u", initial=theta).ToAutoDiffXd()):
        context = block.CreateDefaultContext()
        context.SetContinuousState(x)
        block.GetInputPort("e").FixValue(context, y)
        u = block.GetOutputPort("u").Eval(context)
        xdot = block.EvalTimeDerivatives(context).CopyToVector()
        values = [float(getattr(v, "value", lambda v=v: v)()) for v in np.r_[u, xdot]]
        np.testing.assert_allclose(values, np.r_[K.C @ x + K.D @ y, K.A @ x + K.B @ y],
                                   rtol=1e-12)
    with pytest.raises(ValueError, match="the ports carry 1 controls and 2 measurements"):
        TunableController(structure, ["a", "b"], "u")


# --- TunableController with a limit: saturation and back-calculation anti-windup -------------
# Two channels: a PID (kp 2, ki 5, kd 0.3, τ 0.02 s: default T_t = √(T_i T_d) = √(kd/ki)) and a
# PI (kp 1, ki 4: default T_t = T_i = kp/ki = 0.25 s). At Y0, X0 the laws are w = [8, -0.6]:
# (2 + 15)·0.5 + 5·0.2 - 15·0.1 and 1·(-0.2) + 4·(-0.1).
GAINS = dict(kp=[2.0, 1.0], ki=[5.0, 4.0], kd=[0.3, 0.0])
TAU = [0.02, 0.05]
Y0, X0 = np.array([0.5, -0.2]), np.array([0.2, -0.1, 0.1, 0.3])
W0 = np.array([8.0, -0.6])
INSIDE, BEYOND = [10.0, 1.0], [5.0, 0.5]  # |W0| below the first, above the second


def _pid2(**limits):
    from hinfblocks.blocks import TunableController
    from hinfblocks.synthesis.structured import Pid

    structure = Pid(2, tau=TAU)
    theta = structure.theta_of_gains(GAINS["kp"], GAINS["ki"], GAINS["kd"])
    return TunableController(structure, [("e", 2)], [("u", 2)], initial=theta, **limits)


def _autodiff_outputs(block, x, y):
    """u and ẋ with values and derivatives with respect to [x; y] (AutoDiffXd)."""
    ad = block.ToAutoDiffXd()
    context = ad.CreateDefaultContext()
    xi = InitializeAutoDiff(np.zeros(x.size + y.size)).reshape(-1)
    context.SetContinuousState(x + xi[:x.size])
    ad.GetInputPort("e").FixValue(context, y + xi[x.size:])
    out = np.r_[ad.GetOutputPort("u").Eval(context), ad.EvalTimeDerivatives(context).CopyToVector()]
    size = x.size + y.size  # a constant (a saturated output) has no derivatives: zeros
    return np.array([v.value() for v in out]), \
        np.array([v.derivatives() if v.derivatives().size else np.zeros(size) for v in out])


def test_inside_the_limit_the_limited_pid_is_the_plain_pid_and_linearizes_to_omega():
    from pydrake.systems.primitives import FirstOrderTaylorApproximation, Linearize

    plain, limited = _pid2(), _pid2(limit=INSIDE)
    for block in (plain, limited):  # the operating point is inside: u = w
        context = block.CreateDefaultContext()
        context.SetContinuousState(X0)
        block.GetInputPort("e").FixValue(context, Y0)
        np.testing.assert_allclose(block.GetOutputPort("u").Eval(context), W0, rtol=1e-14)
    values, jacobian = _autodiff_outputs(plain, X0, Y0)
    values_l, jacobian_l = _autodiff_outputs(limited, X0, Y0)
    np.testing.assert_array_equal(values_l, values)  # exactly: the tuner sees no change
    np.testing.assert_array_equal(jacobian_l, jacobian)
    context = limited.CreateDefaultContext()
    K = limited.controller(context)
    limited.GetInputPort("e").FixValue(context, Y0)
    context.SetContinuousState(X0)  # not an equilibrium: Taylor; then y = 0, x_F = 0: Linearize
    taylor = FirstOrderTaylorApproximation(limited, context)
    context.SetContinuousState([0.2, -0.1, 0.0, 0.0])
    limited.GetInputPort("e").FixValue(context, [0.0, 0.0])
    for linear in (taylor, Linearize(limited, context)):
        for got, want in ((linear.A(), K.A), (linear.B(), K.B), (linear.C(), K.C),
                          (linear.D(), K.D)):
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_beyond_the_limit_the_output_is_the_limit_and_the_integrators_unwind():
    # ẋ_I = y + (sat(w) - w)/(k_i T_t): 0.5 + (5 - 8)/(5 √0.06) and -0.2 + 0.1/(4·0.25);
    # the filters are the plain ones, (y - x_F)/τ = [20, -10]
    t_t = np.array([np.sqrt(0.3 / 5.0), 0.25])
    xdot = np.r_[Y0 + (np.array([5.0, -0.5]) - W0) / (np.array(GAINS["ki"]) * t_t), 20.0, -10.0]
    for block in (_pid2(limit=BEYOND), _pid2(limit=BEYOND).ToAutoDiffXd()):
        context = block.CreateDefaultContext()
        context.SetContinuousState(X0)
        block.GetInputPort("e").FixValue(context, Y0)
        u = [_value(v) for v in block.GetOutputPort("u").Eval(context)]
        assert u == [5.0, -0.5]  # exactly ±limit
        np.testing.assert_allclose([_value(v) for v in
                                    block.EvalTimeDerivatives(context).CopyToVector()],
                                   xdot, rtol=1e-13)
        np.testing.assert_allclose(block.tracking_times(context), t_t, rtol=1e-15)
    # saturated: du/d[x; y] = 0, and w relaxes to the limit at 1/T_t: d(ẋ_I)/d(x_I) = -1/(T_t)
    # (times k_i/k_i), d(ẋ_I)/dy = 1 - (kp + kd/τ)/(k_i T_t), d(ẋ_I)/d(x_F) = (kd/τ)/(k_i T_t)
    _, J = _autodiff_outputs(_pid2(limit=BEYOND), X0, Y0)
    np.testing.assert_array_equal(J[:2], np.zeros((2, 6)))
    g = 1.0 / (np.array(GAINS["ki"]) * t_t)
    np.testing.assert_allclose(J[2:4, :2], np.diag(-1.0 / t_t), rtol=1e-13)
    np.testing.assert_allclose(J[2:4, 2:4], np.diag([15.0 * g[0], 0.0]), rtol=1e-13)
    np.testing.assert_allclose(J[2:4, 4:], np.diag(1.0 - np.array([17.0, 1.0]) * g), rtol=1e-13)


def _value(entry):
    return float(entry.value()) if hasattr(entry, "value") else float(entry)


@pytest.mark.parametrize("kp, ki, kd, tracking, expected", [
    (2.0, 5.0, 0.3, None, np.sqrt(0.06)),      # √(T_i T_d) = √(kd/ki)
    (-2.0, -5.0, -0.3, None, np.sqrt(0.06)),   # reverse acting: the magnitudes
    (0.0, 5.0, 0.3, None, np.sqrt(0.06)),      # kp = 0: √(kd/ki) still
    (1.0, 4.0, 0.0, None, 0.25),               # PI: T_i = kp/ki
    (0.0, 4.0, 0.0, None, 0.05),               # pure integrator: τ
    (2.0, 5.0, 0.3, 0.7, 0.7),                 # given
    (2.0, 0.0, 0.3, 0.7, np.inf),              # no integral action: nothing to unwind
])
def test_the_tracking_time_rule_and_the_unwinding_rate(kp, ki, kd, tracking, expected):
    # In saturation k_i ẋ_I = k_i y + (sat(w) - w)/T_t whatever the signs; k_i = 0: ẋ_I = y.
    from hinfblocks.blocks import TunableController
    from hinfblocks.synthesis.structured import Pid

    block = TunableController(Pid(1, tau=0.05), "e", "u", initial=[kp, ki, kd], limit=0.1,
                              tracking_time=tracking)
    context = block.CreateDefaultContext()
    context.SetContinuousState([0.3, -0.2])
    block.GetInputPort("e").FixValue(context, [0.4])
    w = (kp + kd / 0.05) * 0.4 + ki * 0.3 + (kd / 0.05) * 0.2
    u = block.GetOutputPort("u").Eval(context)[0]
    assert u == np.clip(w, -0.1, 0.1) and abs(w) > 0.1
    assert block.tracking_times(context)[0] == pytest.approx(expected, rel=1e-14)
    xdot = block.EvalTimeDerivatives(context).CopyToVector()
    if ki:
        assert ki * (xdot[0] - 0.4) * expected == pytest.approx(u - w, rel=1e-13)
    else:
        assert xdot[0] == 0.4


def test_the_hooks_act_after_the_saturation():
    # u = (1 - c) sat(w) + v: v adds to the limit; cut (c = 1), u = v and du/dv = I (the tuner)
    block = _pid2(limit=BEYOND)
    context = block.CreateDefaultContext()
    context.SetContinuousState(X0)
    block.GetInputPort("e").FixValue(context, Y0)
    block.set_hooks(context, 0.0, [0.25, 0.5])
    np.testing.assert_array_equal(block.GetOutputPort("u").Eval(context), [5.25, 0.0])
    ad = block.ToAutoDiffXd()
    context = ad.CreateDefaultContext()
    context.SetContinuousState(X0)
    ad.GetInputPort("e").FixValue(context, Y0)
    xi = InitializeAutoDiff(np.zeros(2)).reshape(-1)
    ad.set_hooks(context, 1.0, xi + [0.25, 0.5])
    u = ad.GetOutputPort("u").Eval(context)
    assert [v.value() for v in u] == [0.25, 0.5]
    np.testing.assert_array_equal([v.derivatives() for v in u], np.eye(2))


def test_the_limit_survives_symbolic_conversion_with_min_max_in_the_law():
    block = _pid2(limit=BEYOND)
    symbolic = block.ToSymbolic()
    np.testing.assert_array_equal(symbolic.limit, BEYOND)
    assert symbolic.tracking_time is None and block.ToAutoDiffXd().limit.tolist() == BEYOND
    context = symbolic.CreateDefaultContext()
    x = [Variable(f"x{k}") for k in range(4)]
    y = [Variable(f"y{k}") for k in range(2)]
    context.SetContinuousState([Expression(v) for v in x])
    symbolic.GetInputPort("e").FixValue(context, [Expression(v) for v in y])
    u = symbolic.GetOutputPort("u").Eval(context)
    xdot = symbolic.EvalTimeDerivatives(context).CopyToVector()
    assert all("min(" in str(e) and "max(" in str(e) for e in [*u, *xdot[:2]])
    for state, measured in ((X0, Y0), (np.array([0.01, 0.0, 0.0, 0.0]), np.array([0.02, 0.1]))):
        env = dict(zip(x + y, np.r_[state, measured], strict=True))
        float_context = block.CreateDefaultContext()
        float_context.SetContinuousState(state)
        block.GetInputPort("e").FixValue(float_context, measured)
        want = np.r_[block.GetOutputPort("u").Eval(float_context),
                     block.EvalTimeDerivatives(float_context).CopyToVector()]
        got = [e.Evaluate(env) for e in [*u, *xdot]]
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-15)


def _step_response(limit, anti_windup: bool):
    """A PI (kp 2, ki 5) on ẏ = -y + u, r = 1 from rest (u_ss = 1, the start asks u = 2 > the
    limit): with ``anti_windup`` the block's limit, else the plain block and Drake's
    Saturation. Returns t, x_I, y at each simulator step."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder, EventStatus
    from pydrake.systems.primitives import (
        Adder,
        ConstantVectorSource,
        Gain,
        LinearSystem,
        Saturation,
    )

    from hinfblocks.blocks import TunableController
    from hinfblocks.synthesis.structured import Pid

    builder = DiagramBuilder()
    pi = builder.AddNamedSystem("pi", TunableController(
        Pid(1, tau=0.01), "e", "u", initial=[2.0, 5.0, 0.0],
        limit=limit if anti_windup else None))
    plant = builder.AddNamedSystem("plant", LinearSystem([[-1.0]], [[1.0]], [[1.0]], [[0.0]]))
    error = builder.AddSystem(Adder(2, 1))
    builder.Connect(builder.AddSystem(ConstantVectorSource([1.0])).get_output_port(),
                    error.get_input_port(0))
    negate = builder.AddSystem(Gain(-1.0, 1))
    builder.Connect(plant.get_output_port(), negate.get_input_port())
    builder.Connect(negate.get_output_port(), error.get_input_port(1))
    builder.Connect(error.get_output_port(), pi.GetInputPort("e"))
    actuator = pi.GetOutputPort("u")
    if not anti_windup:
        saturation = builder.AddSystem(Saturation([-limit], [limit]))
        builder.Connect(actuator, saturation.get_input_port())
        actuator = saturation.get_output_port()
    builder.Connect(actuator, plant.get_input_port())
    simulator = Simulator(builder.Build())
    root = simulator.get_mutable_context()
    pi_context, plant_context = pi.GetMyContextFromRoot(root), plant.GetMyContextFromRoot(root)
    samples = []

    def record(context):
        samples.append((context.get_time(), pi_context.get_continuous_state_vector()[0],
                        plant_context.get_continuous_state_vector()[0]))
        return EventStatus.Succeeded()

    simulator.set_monitor(record)
    simulator.get_mutable_integrator().set_target_accuracy(1e-6)
    simulator.AdvanceTo(6.0)
    return np.array(samples).T


def test_anti_windup_bounds_the_integrator_and_the_overshoot_in_a_drake_simulation():
    # Measured (limit 1.2, RK3 at accuracy 1e-6): peak y 1.185 (t = 4.37 s) and max x_I 0.642
    # without anti-windup, 1.039 (t = 2.30 s) and 0.237 with it (T_t = T_i = 0.4 s), which has
    # settled at x_I = u_ss/k_i = 0.2 by 6 s (the wound-up loop: 0.191). SciPy integrates the
    # same saturated loop with anti-windup as the independent reference.
    from scipy.integrate import solve_ivp

    _, x_wound, y_wound = _step_response(1.2, anti_windup=False)
    t, x_i, y = _step_response(1.2, anti_windup=True)
    assert y.max() - 1.0 < 0.3 * (y_wound.max() - 1.0)  # overshoot: 0.039 vs 0.185
    assert x_i.max() < 0.5 * x_wound.max()  # 0.237 vs 0.642
    assert abs(x_i[-1] - 0.2) < 1e-3 and abs(y[-1] - 1.0) < 1e-3

    def loop(_, state):
        integral, output = state
        w = 2.0 * (1.0 - output) + 5.0 * integral
        u = min(max(w, -1.2), 1.2)
        return [1.0 - output + (u - w) / (5.0 * 0.4), -output + u]

    reference = solve_ivp(loop, (0.0, 6.0), [0.0, 0.0], t_eval=t, rtol=1e-9, atol=1e-12,
                          max_step=0.01)
    np.testing.assert_allclose(x_i, reference.y[0], atol=1e-4)  # Drake's RK3 at 1e-6
    np.testing.assert_allclose(y, reference.y[1], atol=1e-4)


@pytest.mark.parametrize("kwargs, error, message", [
    (dict(limit=[1.0, 2.0, 3.0]), ValueError, r"limit must be 1 value or 2 \(one per channel\); "
                                              r"got 3: \[1.0, 2.0, 3.0\]"),
    (dict(limit=0.0), ValueError, r"limit must be positive and finite .*got \[0.0\]"),
    (dict(limit=[1.0, -1.0]), ValueError, r"limit must be positive and finite"),
    (dict(limit=np.inf), ValueError, r"limit must be positive and finite"),
    (dict(limit=np.nan), ValueError, r"limit must be positive and finite"),
    (dict(limit="big"), TypeError, r"limit must be a number .* got 'big'"),
    (dict(limit=1.0, tracking_time=0.0), ValueError,
     r"tracking_time must be positive and finite \(in s\); got \[0.0\]"),
    (dict(limit=1.0, tracking_time=[0.1, 0.2, 0.3]), ValueError,
     r"tracking_time must be 1 value or 2 .*got 3"),
    (dict(tracking_time=0.1), ValueError, r"tracking_time .* needs a limit; got "
                                          r"tracking_time=0.1 with limit=None"),
])
def test_bad_limits_and_tracking_times_are_named(kwargs, error, message):
    with pytest.raises(error, match=message):
        _pid2(**kwargs)


def test_a_limit_needs_a_pid_structure():
    from hinfblocks.blocks import TunableController
    from hinfblocks.synthesis.structured import proportional_integral

    with pytest.raises(ValueError, match=r"needs a Pid structure; got AffineGain"):
        TunableController(proportional_integral(1), "e", "u", limit=1.0)
    block = _pid2()
    with pytest.raises(ValueError, match="this block has no limit"):
        block.tracking_times(block.CreateDefaultContext())

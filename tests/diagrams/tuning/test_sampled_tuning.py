"""The tuner on diagrams with sampled TunableGains (one rate T): the design on the bilinear map
of the ZOH model against independent optima, the continuous limit, the discrete checks
against a dense unit-circle grid and a Drake simulation of the hybrid loop, and the requests it
refuses."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector_, DiagramBuilder, LeafSystem_
from pydrake.systems.primitives import Adder, Gain, LinearSystem, Multiplexer, Sine, ZeroOrderHold
from pydrake.systems.scalar_conversion import TemplateSystem

from hinfblocks.blocks import AnalysisPoint, TunableController, TunableGain
from hinfblocks.diagrams.tuning import DampingGoal, DecayGoal, GainGoal, tune
from hinfblocks.synthesis.errors import VerificationError
from hinfblocks.synthesis.structured import fixed_order

#: The effort weight ρ of z = [x; ρ u] on the lag (and on the oscillator: OSCILLATOR_RHO).
RHO = 0.5
#: On the oscillator: with ρ = 1 the optimum is interior and sharp (ρ = 0.5 leaves it flat
#: along the position gain).
OSCILLATOR_RHO = 1.0


def _loop(A, B, period, initial=None, second_gain_period=False, rho=RHO, structure=None):
    """ẋ = A x + B (u + d), y = x, u = K y sampled every ``period`` s (None: continuous),
    z = [x; ρ u]; exported input d and output z (a second, unconnected gain ``k2`` with
    ``second_gain_period`` as its period, when not False). With a ``structure`` the block is
    a TunableController of it instead of a TunableGain."""
    builder = DiagramBuilder()
    adder = builder.AddNamedSystem("adder", Adder(2, 1))
    if A is None:  # the lag with its pole as a parameter
        n, plant = 1, builder.AddNamedSystem("plant", PoleLag())
    else:
        A, B = np.atleast_2d(A), np.atleast_2d(B)
        n = A.shape[0]
        plant = builder.AddNamedSystem("plant", LinearSystem(A, B, np.eye(n),
                                                             np.zeros((n, 1))))
    gain = builder.AddNamedSystem("k", TunableGain([("y", n)], "u", initial=initial,
                                                   period=period) if structure is None else
                                  TunableController(structure, [("y", n)], "u",
                                                    initial=initial, period=period))
    effort = builder.AddNamedSystem("effort", Gain(rho, 1))
    mux = builder.AddNamedSystem("mux", Multiplexer([n, 1]))
    builder.Connect(adder.get_output_port(), plant.get_input_port())
    builder.Connect(plant.get_output_port(), gain.GetInputPort("y"))
    builder.Connect(gain.GetOutputPort("u"), adder.get_input_port(0))
    builder.Connect(gain.GetOutputPort("u"), effort.get_input_port())
    builder.Connect(plant.get_output_port(), mux.get_input_port(0))
    builder.Connect(effort.get_output_port(), mux.get_input_port(1))
    if second_gain_period is not False:
        other = builder.AddNamedSystem("k2", TunableGain([("y", n)], "u",
                                                         period=second_gain_period))
        builder.Connect(plant.get_output_port(), other.GetInputPort("y"))
    builder.ExportInput(adder.get_input_port(1), "d")
    builder.ExportOutput(mux.get_output_port(0), "z")
    return builder.Build()


@TemplateSystem.define("PoleLag_")
def PoleLag_(T):
    class Impl(LeafSystem_[T]):
        """ẋ = -p x + g u (p in 1/s and g numeric parameters), output x."""

        def _construct(self, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.DeclareNumericParameter(BasicVector_[T]([1.0, 1.0]))
            self.DeclareContinuousState(1)
            self.DeclareVectorInputPort("u", 1)
            self.DeclareVectorOutputPort("x", 1, lambda c, out: out.SetFromVector(
                c.get_continuous_state_vector().CopyToVector()), {self.all_state_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, converter=converter)

        def DoCalcTimeDerivatives(self, context, derivatives):
            pole, gain = context.get_numeric_parameter(0).CopyToVector()
            x = context.get_continuous_state_vector().GetAtIndex(0)
            u = self.get_input_port(0).Eval(context)[0]
            derivatives.get_mutable_vector().SetAtIndex(0, -pole * x + gain * u)

    return Impl


PoleLag = PoleLag_[None]

LAG = ([[-1.0]], [[1.0]])
#: A lightly damped oscillator measured in position and velocity.
OSCILLATOR = ([[0.0, 1.0], [-1.0, -0.2]], [[0.0], [1.0]])
#: The lag sampled slowly: the ZOH's effect is large (the continuous optimum k = -1/ρ² = -4
#: would put the sampled pole a + b k at -0.97).
SLOW = 0.5


def _discrete_peak_by_grid(A, B, k, period, points=20001, held=None):
    """max over θ ∈ [0, π] of σ_max of d -> z = [x; ρ u] of the ZOH loop, from scratch with
    SciPy (the hold's matrix exponential, or ``held`` = (A_d, B_d) already computed) on a
    dense grid of the unit circle; inf if unstable."""
    Ad, Bd = _zoh(A, B, period) if held is None else held
    n = Ad.shape[0]
    K = np.atleast_2d(k)
    Acl = Ad + Bd @ K
    if np.max(np.abs(np.linalg.eigvals(Acl))) >= 1:
        return np.inf
    C = np.vstack([np.eye(n), RHO * K])
    z = np.exp(1j * np.linspace(0.0, np.pi, points))
    X = np.linalg.solve(z[:, None, None] * np.eye(n) - Acl, np.broadcast_to(Bd, (points, n, 1)))
    return float(np.linalg.svd(C @ X, compute_uv=False)[:, 0].max())


def _zoh(A, B, period):
    """``(A_d, B_d)`` from expm([[A, B], [0, 0]] T)."""
    A, B = np.atleast_2d(A), np.atleast_2d(B)
    n, m = B.shape
    exponential = scipy.linalg.expm(np.block([[A, B], [np.zeros((m, n + m))]]) * period)
    return exponential[:n, :n], exponential[:n, n:]


@pytest.fixture(scope="module")
def slow_lag():
    diagram = _loop(*LAG, SLOW, initial=[[-1.0]])
    context = diagram.CreateDefaultContext()
    result = tune(diagram, ["k"], [GainGoal("d", "z")], operating_points=[context], starts=2)
    return diagram, result


def test_the_sampled_gain_is_the_discrete_optimum_of_a_grid_and_the_closed_form(slow_lag):
    # ZOH of 1/(s + 1): x_{k+1} = a x_k + b (u_k + d_k), a = e^{-T}, b = 1 - a; the peak of
    # b sqrt(1 + ρ²k²)/(1 - |a + b k|) is least at the deadbeat k = -a/b, sqrt(b² + ρ²a²)
    _, result = slow_lag
    a = np.exp(-SLOW)
    b = 1.0 - a
    k = float(result.gains["k"][0, 0])
    assert k == pytest.approx(-a / b, rel=1e-6)
    assert result.value == pytest.approx(np.hypot(b, RHO * a), rel=1e-6)
    grid = np.linspace(-4.0, 0.5, 451)  # spacing 0.01
    held = _zoh(*LAG, SLOW)
    peaks = [_discrete_peak_by_grid(*LAG, g, SLOW, points=501, held=held) for g in grid]
    best = int(np.argmin(peaks))
    assert abs(grid[best] - k) <= 0.01
    assert result.value <= peaks[best] * (1 + 1e-9)
    assert result.period == SLOW and "sampled every 0.5 s" in result.report()


def test_the_discrete_check_is_the_dense_unit_circle_peak(slow_lag):
    _, result = slow_lag
    check = result.checks[0]
    assert check.sample_time == SLOW and check.system.dt == SLOW
    grid = _discrete_peak_by_grid(*LAG, result.gains["k"], SLOW)
    assert grid <= check.achieved <= grid * (1 + 1e-6)


def test_a_drake_simulation_of_the_hybrid_loop_matches_the_discrete_model(slow_lag):
    # x(0) = 0.3, d = 1 (a step: held by itself): x_k of the simulation against
    # x_{k+1} = (a + b k) x_k + b d; Drake's error-controlled integrator at accuracy 1e-10
    # keeps x(kT) to ~1e-10 (the held input is constant within each step)
    diagram, result = slow_lag
    context = result.contexts[0].Clone()
    context.SetContinuousState([0.3])
    diagram.GetInputPort("d").FixValue(context, [1.0])
    simulator = Simulator(diagram, context)
    simulator.get_mutable_integrator().set_target_accuracy(1e-10)
    a = np.exp(-SLOW)
    b = 1.0 - a
    pole = a + b * float(result.gains["k"][0, 0])
    x = 0.3
    for step in range(1, 9):
        simulator.AdvanceTo(step * SLOW)
        x = pole * x + b * 1.0
        simulated = simulator.get_context().get_continuous_state_vector().CopyToVector()[0]
        assert simulated == pytest.approx(x, abs=1e-8)


@pytest.mark.slow  # 2 s: four tunings
def test_the_continuous_limit_approaches_the_continuous_tuning():
    goals = [GainGoal("d", "z"), DecayGoal(0.3)]
    continuous = tune(_loop(*OSCILLATOR, None, rho=OSCILLATOR_RHO), ["k"], goals, starts=2)
    gaps = []
    for period in (1e-2, 1e-3, 1e-4):
        sampled = tune(_loop(*OSCILLATOR, period, rho=OSCILLATOR_RHO), ["k"], goals, starts=2)
        gain_gap = np.abs(sampled.gains["k"] - continuous.gains["k"]).max() / \
            np.abs(continuous.gains["k"]).max()
        gaps.append((gain_gap, abs(sampled.value - continuous.value) / continuous.value))
    # measured: gains 1.5e-2, 2.6e-3, 3.3e-4; peaks 3.9e-4, 3.8e-5, 4.6e-6: first order in T
    assert gaps[2][0] < 1e-3 and gaps[2][1] < 1e-5
    assert gaps[0][0] > gaps[1][0] > gaps[2][0] and gaps[0][1] > gaps[1][1] > gaps[2][1]


def test_a_sampled_oscillator_with_a_decay_goal_simulates_as_predicted():
    # d from a 0.7 rad/s sine held at the gain's own instants (a ZeroOrderHold of the same
    # period, in an outer diagram); x(kT) from Drake against the discrete closed loop
    period = 0.1
    goals = [GainGoal("d", "z"), DecayGoal(0.3)]
    diagram = _loop(*OSCILLATOR, period, rho=OSCILLATOR_RHO)
    result = tune(diagram, ["k"], goals, starts=1)
    decay = result.checks[1]
    assert decay.met and decay.achieved >= 0.3 * (1 - 1e-9)
    assert abs(decay.where) == pytest.approx(np.exp(-decay.achieved * period))
    builder = DiagramBuilder()
    loop = builder.AddNamedSystem("loop", diagram)
    sine = builder.AddNamedSystem("sine", Sine(1.0, 0.7, 0.0, 1))
    hold = builder.AddNamedSystem("hold", ZeroOrderHold(period, 1))
    builder.Connect(sine.get_output_port(0), hold.get_input_port())
    builder.Connect(hold.get_output_port(), loop.GetInputPort("d"))
    outer = builder.Build()
    context = outer.CreateDefaultContext()
    result.apply(context)
    simulator = Simulator(outer, context)
    simulator.get_mutable_integrator().set_target_accuracy(1e-10)
    A, B = (np.array(m) for m in OSCILLATOR)
    Ad, Bd = _zoh(A, B, period)
    Acl = Ad + Bd @ result.gains["k"]
    x = np.zeros(2)
    for step in range(1, 31):
        x = Acl @ x + Bd[:, 0] * np.sin(0.7 * (step - 1) * period)
        simulator.AdvanceTo(step * period)
        state = loop.GetMyContextFromRoot(simulator.get_context())
        np.testing.assert_allclose(state.get_continuous_state_vector().CopyToVector(), x,
                                   rtol=0, atol=1e-8)


@pytest.mark.slow  # 0.5 s
def test_a_pole_between_the_imposed_half_plane_and_the_disk_is_named():
    # a band goal leaves the response near Nyquist free: the best gain puts a pole at
    # z = -0.996, left of the disk |z| <= e^{-0.03} yet far inside the half-plane the engine
    # imposes on the mapped loop, at an angle (π) no tighter half-plane reaches without
    # excluding the slow poles (the known gap of the decay's mapping: sampled.py)
    goals = [GainGoal("d", "z", band=(0.0, 3.0)), DecayGoal(0.3)]
    with pytest.raises(VerificationError, match=r"decay 0\.3 1/s .* \|z\| = 0\.996.* > "
                                                r"e\^\(-rate T\) = 0\.970446: the engine "
                                                r"imposes the half-plane"):
        tune(_loop(*OSCILLATOR, 0.1), ["k"], goals, starts=2)


def test_a_rate_too_slow_for_the_band_is_refused():
    # ω T = 10 · 0.5 = 5 >= π: the band folds beyond Nyquist
    with pytest.raises(ValueError, match=r"reaches the Nyquist frequency pi/T = 6\.28319 rad/s "
                                         r".* sample faster than 3\.1831 Hz"):
        tune(_loop(*LAG, SLOW), ["k"], [GainGoal("d", "z", band=(0.0, 10.0))])


@pytest.mark.parametrize("second, listed", [
    (0.25, r"'k': 0\.5 s, 'k2': 0\.25 s"),
    (None, r"'k': 0\.5 s, 'k2': continuous"),
])
def test_mixed_rates_are_refused(second, listed):
    diagram = _loop(*LAG, SLOW, second_gain_period=second)
    with pytest.raises(ValueError, match=r"must share one sample period .* got " + listed):
        tune(diagram, ["k", "k2"], [GainGoal("d", "z")])


def test_sampled_requests_not_yet_supported_are_named():
    diagram = _loop(*LAG, SLOW)
    with pytest.raises(ValueError, match=r"not yet \['damping 0\.5'\]"):
        tune(diagram, ["k"], [GainGoal("d", "z"), DampingGoal(0.5)])


def test_the_goal_curve_of_a_sampled_check_is_on_the_unit_circle(slow_lag):
    # the lag's deadbeat loop: |T(e^{jωT})| = sqrt(b² + ρ²a²) at every ω up to Nyquist (the
    # continuous-time curve of the same matrices would not be flat)
    from hinfblocks.diagrams.tuning.report import goal_curve

    _, result = slow_lag
    omega, sigma = goal_curve(result.checks[0])
    assert omega.max() == pytest.approx(np.pi / SLOW)
    np.testing.assert_allclose(sigma, result.checks[0].achieved, rtol=1e-6)


@pytest.mark.slow  # 0.5 s: Matplotlib's import
def test_the_goal_views_of_a_sampled_tuning_are_drawn(slow_lag, tmp_path):
    from hinfblocks.diagrams.tuning import plot_goals

    diagram = _loop(*OSCILLATOR, 0.1, rho=OSCILLATOR_RHO)
    result = tune(diagram, ["k"], [GainGoal("d", "z"), DecayGoal(0.3)], starts=2)
    figure = plot_goals(result, tmp_path / "sampled.png")
    assert len(figure.axes) == 2 and (tmp_path / "sampled.png").stat().st_size > 1000
    assert figure.axes[1].get_xlabel() == "Re z"


@pytest.mark.slow  # 0.6 s
def test_several_operating_points_share_one_sampled_gain_at_the_worst_points_optimum():
    # ẋ = -p x + g (u + d) at (p, g) = (1, 1) and (3, 2), one gain for both: alone their
    # optima are k = -1.54 and -0.43; together the worst peak is least near k = -0.68, where
    # both points' peaks are equal (0.6287): against a 1-D grid of the exact discrete loops
    points = ((1.0, 1.0), (3.0, 2.0))
    diagram = _loop(None, None, SLOW, initial=[[-1.0]])
    contexts = []
    for values in points:
        context = diagram.CreateDefaultContext()
        plant = diagram.GetSubsystemByName("plant")
        plant.GetMyMutableContextFromRoot(context).get_mutable_numeric_parameter(0) \
            .SetFromVector(values)
        contexts.append(context)
    result = tune(diagram, ["k"], [GainGoal("d", "z")], operating_points=contexts, starts=2)
    k = float(result.gains["k"][0, 0])
    held = [_zoh([[-p]], [[g]], SLOW) for p, g in points]
    grid = np.linspace(-2.0, 0.0, 201)  # spacing 0.01
    worst = [max(_discrete_peak_by_grid(None, None, x, SLOW, points=501, held=h)
                 for h in held) for x in grid]
    best = int(np.argmin(worst))
    assert abs(grid[best] - k) <= 0.01 and abs(k + 0.68) < 0.02
    assert result.value <= worst[best] * (1 + 1e-9)
    achieved = [c.achieved for c in result.checks]
    assert achieved[0] == pytest.approx(achieved[1], rel=1e-3)  # the compromise: both active
    for check, h in zip(result.checks, held, strict=True):
        peak = _discrete_peak_by_grid(None, None, k, SLOW, held=h)
        assert peak <= check.achieved <= peak * (1 + 1e-6)


@pytest.mark.slow  # 0.9 s
def test_a_sampled_first_order_controller_reaches_the_dc_bound_and_simulates_as_predicted():
    # Any controller with DC gain κ gives T_zd(z = 1) = [1; ρκ]/(1 - κ) on the lag, whose norm
    # is least at κ = -1/ρ², where it is 1/√(1 + 1/ρ²) = 1/√5 for ρ = 0.5: a lower bound of
    # the peak, which a first-order discrete controller reaches at T = 0.1 s. Checked: the
    # reported peak against a dense grid of the discrete loop built from scratch with the
    # block's (A, B, C, D), and a Drake simulation of the hybrid loop against its recursion.
    period = 0.1
    diagram = _loop(*LAG, period, structure=fixed_order(1, 1, 1))
    result = tune(diagram, ["k"], [GainGoal("d", "z")], starts=4)
    assert result.value == pytest.approx(1 / np.sqrt(5), rel=1e-6)
    assert result.value >= 1 / np.sqrt(5) * (1 - 1e-12)
    K = result.controllers["k"]
    assert K.dt == period and K.n_states == 1
    Ad, Bd = _zoh(*LAG, period)
    # the loop's state [x; x_K]: x+ = Ad x + Bd (u + d), x_K+ = A_K x_K + B_K x,
    # u = C_K x_K + D_K x
    Acl = np.block([[Ad + Bd @ K.D, Bd @ K.C], [K.B, K.A]])
    Bcl = np.vstack([Bd, np.zeros((1, 1))])
    Ccl = np.block([[np.eye(1), np.zeros((1, 1))], [RHO * K.D, RHO * K.C]])
    z = np.exp(1j * np.linspace(0.0, np.pi, 20001))
    X = np.linalg.solve(z[:, None, None] * np.eye(2) - Acl, np.broadcast_to(Bcl, (z.size, 2, 1)))
    grid = np.linalg.svd(Ccl @ X, compute_uv=False)[:, 0].max()
    assert grid <= result.checks[0].achieved <= grid * (1 + 1e-6)
    context = result.contexts[0].Clone()
    context.SetContinuousState([0.3])
    diagram.GetInputPort("d").FixValue(context, [1.0])
    simulator = Simulator(diagram, context)
    simulator.get_mutable_integrator().set_target_accuracy(1e-10)
    state = np.array([0.3, 0.0])
    for step in range(1, 31):
        state = Acl @ state + Bcl[:, 0]
        simulator.AdvanceTo(step * period)
        x = simulator.get_context().get_continuous_state_vector().CopyToVector()[0]
        assert x == pytest.approx(state[0], abs=1e-8)


#: `hinfblocks sea design --stiffness-ratio 0.6 --decay 0.5 --rate 200 --json`, "sampled":
#: the discrete-time SOF design on the ZOH model of plant (8) (GKYP on θ = ωT, the decay disk
#: |z| <= e^{-0.5 T} in its LMIs), an independent method: its gain and certified band peak.
SEA_200_HZ_GAIN = (-1.2625368268618224, -1432.571753889373)
SEA_200_HZ_PEAK = 0.01850748944150613


@pytest.mark.slow  # 1.2 s
def test_the_sea_diagram_sampled_at_200_hz_reaches_the_discrete_lmi_design():
    # the README's SEA loop with the gain sampled at 200 Hz: the first design misses the disk
    # at the lightly damped pair (|z| = 0.99758 at arg z = 0.35 > e^{-0.5/200}), the retry with
    # the half-plane through that angle meets it and lands on the LMI design's gain
    from hinfblocks.blocks import DesiredStiffness, IdentifiedSEA
    from hinfblocks.synthesis.models.sea.model import (
        WEIGHT_DENOMINATOR,
        WEIGHT_NUMERATOR,
        SeaParameters,
    )

    params = SeaParameters()
    builder = DiagramBuilder()
    sea = builder.AddNamedSystem("sea", IdentifiedSEA(params))
    stiffness = builder.AddNamedSystem("desired_stiffness",
                                       DesiredStiffness(0.6 * params.spring_stiffness))
    controller = builder.AddNamedSystem("controller", TunableGain(
        ["interaction_torque", "torque_error"], "commanded_speed", period=1 / 200))
    builder.Connect(controller.commanded_speed_output, sea.commanded_speed_input)
    builder.Connect(sea.interaction_torque_output, stiffness.interaction_torque_input)
    builder.Connect(sea.interaction_torque_output, controller.interaction_torque_input)
    builder.Connect(stiffness.torque_error_output, controller.torque_error_input)
    builder.ExportInput(sea.handle_angle_input, "handle_angle")
    builder.ConnectInput("handle_angle", stiffness.handle_angle_input)
    builder.ExportOutput(stiffness.torque_error_output, "torque_error")
    result = tune(builder.Build(), ["controller"], [
        GainGoal("handle_angle", "torque_error", band_hz=(0.0, 5.0),
                 weight=(WEIGHT_NUMERATOR, WEIGHT_DENOMINATOR)), DecayGoal(0.5)])
    np.testing.assert_allclose(result.gains["controller"][0], SEA_200_HZ_GAIN, rtol=1e-5)
    assert result.value == pytest.approx(SEA_200_HZ_PEAK, rel=2e-6)
    decay = result.checks[1]
    assert decay.met and abs(decay.where) <= np.exp(-0.5 / 200)


def test_a_sampled_cascade_is_refused():
    # the outer gain's held output is the inner one's input: a feedthrough u -> y between them
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", LinearSystem([[-1.0]], [[1.0]], [[1.0]], [[0.0]]))
    outer = builder.AddNamedSystem("outer", TunableGain("y", "r", period=SLOW))
    inner = builder.AddNamedSystem("inner", TunableGain("r", "u", period=SLOW))
    builder.Connect(plant.get_output_port(), outer.GetInputPort("y"))
    builder.Connect(outer.GetOutputPort("r"), inner.GetInputPort("r"))
    builder.Connect(inner.GetOutputPort("u"), plant.get_input_port())
    builder.ExportOutput(plant.get_output_port(), "x")
    point = builder.AddNamedSystem("loop", AnalysisPoint(1))
    builder.Connect(plant.get_output_port(), point.signal_input)
    with pytest.raises(ValueError, match=r"reach their inputs without dynamics \(a sampled "
                                         r"cascade\): not yet supported"):
        tune(builder.Build(), ["outer", "inner"], [GainGoal("loop", "x")])

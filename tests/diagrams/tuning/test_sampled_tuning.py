"""The tuner on diagrams with sampled TunableGains (one rate T): the design on the scaled
bilinear map of the ZOH model against independent optima, the continuous limit and a fast
rate, the discrete checks against a dense unit-circle grid and a Drake simulation of the
hybrid loop, the continuous-input peak against a closed form and a simulation with a
continuous sine, the verification from the blocks' own law, the decay retries' two ends, and
the requests it refuses."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector_, DiagramBuilder, LeafSystem_
from pydrake.systems.primitives import Adder, Gain, LinearSystem, Multiplexer, Sine, ZeroOrderHold
from pydrake.systems.scalar_conversion import TemplateSystem

from hinfblocks.blocks import AnalysisPoint, TunableController, TunableGain
from hinfblocks.blocks.tunable import TunableGain_
from hinfblocks.diagrams.tuning import DecayGoal, GainGoal, tune
from hinfblocks.diagrams.tuning import tuner as tuner_module
from hinfblocks.diagrams.tuning.sampled import continuous_input_response
from hinfblocks.synthesis.errors import VerificationError
from hinfblocks.synthesis.structured import fixed_order
from hinfblocks.synthesis.systems.lti import StateSpace
from hinfblocks.synthesis.systems.plant import GeneralizedPlant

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


@pytest.mark.slow  # a tuning and a Drake simulation (0.7 s)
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
                                                r"imposes the half-plane.*; no tighter "
                                                r"half-plane reaches the pole z = -0\.996.* "
                                                r"so the retries stopped"):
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


#: The SEA at 200 Hz with the tuned gain: the sample-instant peak over 0-5 Hz for a
#: continuous sinusoidal handle angle (the weight filtering the true signal, not a staircase),
#: measured by /tmp/review3/heldw.py's 2000-point grid of the same formula (0.0207977) and by
#: a Drake simulation of the hybrid loop with a continuous sine (weighted_hybrid.py).
SEA_200_HZ_CONTINUOUS_PEAK = 0.0207977


def _sea_loop(period):
    """The README's SEA loop with its gain sampled every ``period`` s, and its goals."""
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
        ["interaction_torque", "torque_error"], "commanded_speed", period=period))
    builder.Connect(controller.commanded_speed_output, sea.commanded_speed_input)
    builder.Connect(sea.interaction_torque_output, stiffness.interaction_torque_input)
    builder.Connect(sea.interaction_torque_output, controller.interaction_torque_input)
    builder.Connect(stiffness.torque_error_output, controller.torque_error_input)
    builder.ExportInput(sea.handle_angle_input, "handle_angle")
    builder.ConnectInput("handle_angle", stiffness.handle_angle_input)
    builder.ExportOutput(stiffness.torque_error_output, "torque_error")
    goals = [GainGoal("handle_angle", "torque_error", band_hz=(0.0, 5.0),
                      weight=(WEIGHT_NUMERATOR, WEIGHT_DENOMINATOR)), DecayGoal(0.5)]
    return builder.Build(), goals


@pytest.mark.slow  # 1.3 s
def test_the_sea_diagram_sampled_at_200_hz_reaches_the_discrete_lmi_design():
    # the README's SEA loop with the gain sampled at 200 Hz: the first design misses the disk
    # at the lightly damped pair (|z| = 0.99758 at arg z = 0.35 > e^{-0.5/200}), the retry with
    # the half-plane through that angle meets it and lands on the LMI design's gain; the
    # held-input peak is the LMI design's, the continuous-input one (reported beside it) is
    # 12 % above it
    diagram, goals = _sea_loop(1 / 200)
    result = tune(diagram, ["controller"], goals)
    np.testing.assert_allclose(result.gains["controller"][0], SEA_200_HZ_GAIN, rtol=1e-5)
    assert result.value == pytest.approx(SEA_200_HZ_PEAK, rel=2e-6)
    decay = result.checks[1]
    assert decay.met and abs(decay.where) <= np.exp(-0.5 / 200)
    gain = result.checks[0]
    assert gain.continuous_input_peak == pytest.approx(SEA_200_HZ_CONTINUOUS_PEAK, rel=1e-5)
    assert gain.continuous_input_peak > 1.1 * gain.achieved
    assert gain.as_dict()["continuous_input_peak"] == gain.continuous_input_peak
    assert "continuous input 0.0207977 at 31.42 rad/s" in result.report()


@pytest.mark.slow  # 0.7 s
def test_the_sea_without_retries_says_they_ran_out(monkeypatch):
    # the SEA's first design misses the disk at a pole a tighter half-plane reaches; with no
    # retry allowed the error says so instead of naming a pole it could have fixed
    monkeypatch.setattr(tuner_module, "DISK_RETRIES", 0)
    diagram, goals = _sea_loop(1 / 200)
    with pytest.raises(VerificationError, match=r"decay 0\.5 1/s .*; the disk is still missed "
                                                r"after 0 retries \(DISK_RETRIES"):
        tune(diagram, ["controller"], goals)


@pytest.mark.parametrize("period", [None, SLOW])
def test_a_goal_from_a_point_that_drives_nothing_is_named(period):
    # the analysis point "loop" reads the plant's output but its own output drives nothing:
    # a signal injected there reaches no target, whatever the gain (a zero channel, which
    # the engine could only "verify" at a level of rounding)
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", LinearSystem([[-1.0]], [[1.0]], [[1.0]], [[0.0]]))
    gain = builder.AddNamedSystem("k", TunableGain("y", "u", period=period))
    builder.Connect(plant.get_output_port(), gain.GetInputPort("y"))
    builder.Connect(gain.GetOutputPort("u"), plant.get_input_port())
    builder.ExportOutput(plant.get_output_port(), "x")
    point = builder.AddNamedSystem("loop", AnalysisPoint(1))
    builder.Connect(plant.get_output_port(), point.signal_input)
    with pytest.raises(ValueError, match=r"the goal 'loop -> x' asks for a channel the diagram "
                                         r"does not have: nothing injected at 'loop' reaches "
                                         r"'x'"):
        tune(builder.Build(), ["k"], [GainGoal("loop", "x")])


def test_a_plant_mode_at_the_nyquist_frequency_is_named():
    # an undamped 1 rad/s mode sampled every π s: e^{±jπ} = -1, the rate cannot see it
    with pytest.raises(ValueError, match=r"mode at the Nyquist frequency pi/T = 1 rad/s of the "
                                         r"sample period T = 3\.14159 s"):
        tune(_loop([[0.0, 1.0], [-1.0, 0.0]], [[0.0], [1.0]], np.pi), ["k"],
             [GainGoal("d", "z")])


@pytest.mark.slow  # a tuning and its checks (about 1.4 s in the parallel suite)
def test_the_oscillator_tunes_at_a_fast_rate_on_the_scaled_map():
    # T = 1e-5 s: the unscaled map z = (1+s)/(1-s) shrank the plant's poles by T/2 and the
    # engine found no GKYP certificate; on the scaled one it tunes, meets the disk and lands
    # on the continuous optimum (peak 0.993903, measured: the tuning at T = 1e-6 and the
    # continuous one agree to 4e-7)
    goals = [GainGoal("d", "z"), DecayGoal(0.3)]
    result = tune(_loop(*OSCILLATOR, 1e-5, initial=[[-1.0, -5.0]], rho=OSCILLATOR_RHO), ["k"],
                  goals, starts=1)
    assert result.checks[1].met and result.checks[1].achieved >= 0.3 * (1 - 1e-9)
    assert result.value == pytest.approx(0.993903, rel=1e-5)


def test_the_continuous_input_response_is_the_simulated_one(slow_lag):
    # the slow lag's deadbeat loop (a + b k = 0): with d(t) = sin(ωt) from t = 0, exactly
    # x_k = Im(B̃(ω) e^{jω(k-1)T}), B̃ = (e^{jωT} - a)/(jω + 1) (the closed form), against the
    # library's response and a Drake simulation of the hybrid loop with a continuous sine
    # (no hold); the reported continuous-input peak against a dense grid of that closed form
    diagram, result = slow_lag
    a, k = np.exp(-SLOW), float(result.gains["k"][0, 0])
    plant = GeneralizedPlant(StateSpace([[-1.0]], [[1.0, 1.0]], [[1.0], [1.0]],
                                        np.zeros((2, 2))), [("d", 1), ("u", 1)],
                             [("x", 1), ("y", 1)])
    omegas = np.array([0.4, 2.0, 5.5])
    z = np.exp(1j * omegas * SLOW)
    tilde = (z - a) / (1j * omegas + 1.0)
    response = continuous_input_response(plant, [[k]], SLOW, "y", "u", "d", "x", omegas)
    np.testing.assert_allclose(response[:, 0, 0], tilde / z, rtol=1e-12)
    held = [result.checks[0].system.evaluate(v)[0, 0] for v in z]
    np.testing.assert_allclose(held, (1.0 - a) / z, rtol=1e-12)  # B_{d,w} = b = B̃(0)
    builder = DiagramBuilder()  # d = the sum of the three sines (the loop is linear)
    loop = builder.AddNamedSystem("loop", diagram)
    adder = builder.AddNamedSystem("sum", Adder(3, 1))
    for n, omega in enumerate(omegas):
        sine = builder.AddNamedSystem(f"sine_{n}", Sine(1.0, omega, 0.0, 1))
        builder.Connect(sine.get_output_port(0), adder.get_input_port(n))
    builder.Connect(adder.get_output_port(), loop.GetInputPort("d"))
    outer = builder.Build()
    context = outer.CreateDefaultContext()
    result.apply(context)
    simulator = Simulator(outer, context)
    simulator.get_mutable_integrator().set_target_accuracy(1e-11)
    for step in range(1, 7):
        simulator.AdvanceTo(step * SLOW)
        state = loop.GetMyContextFromRoot(simulator.get_context())
        x = state.get_continuous_state_vector().CopyToVector()[0]
        assert x == pytest.approx(np.sum(response[:, 0, 0] * z ** step).imag, abs=1e-8)
    omega = np.linspace(0.0, np.pi / SLOW, 200001)
    tilde = np.abs((np.exp(1j * omega * SLOW) - a) / (1j * omega + 1.0))
    grid = float(tilde.max()) * np.hypot(1.0, RHO * k)
    check = result.checks[0]
    assert grid * (1 - 1e-6) <= check.continuous_input_peak <= grid * (1 + 1e-12)


@pytest.mark.slow  # a tuning and its checks (about 1.4 s in the parallel suite)
def test_the_verification_uses_the_blocks_own_law(monkeypatch):
    # a block whose AutoDiff update samples twice the gain its θ says: the design (on the
    # cut plant) is unaffected, the verification from the block's Jacobian sees 2k and fails
    def doubled(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._held_index).SetFromVector(
            2.0 * self._gain_times_input(context))

    from pydrake.autodiffutils import AutoDiffXd

    monkeypatch.setattr(TunableGain_[AutoDiffXd], "_sample", doubled)
    with pytest.raises(VerificationError, match="the tuned diagram, linearized again"):
        tune(_loop(*LAG, SLOW, initial=[[-1.0]]), ["k"], [GainGoal("d", "z")], starts=1)


@pytest.mark.slow  # 0.45 s
def test_a_sampled_pid_is_tuned_as_the_continuous_pid_on_the_map():
    # the engine tunes the continuous Pid on the scaled map of the ZOH lag; the block runs
    # its Tustin discretization. Checked from scratch: the discrete loop with the Tustin PID
    # written out, K_d(z) = k_p + k_i/s_z + k_d s_z/(1 + τ s_z), s_z = (2/T)(z-1)/(z+1), on a
    # dense grid of the unit circle (T_xd = b/(z - a - b K_d), T_ud = K_d T_xd)
    from hinfblocks.synthesis.structured import Pid

    period, tau, rho = 0.1, 0.05, 0.1
    diagram = _loop(*LAG, period, rho=rho, structure=Pid(1, tau=tau))
    result = tune(diagram, ["k"], [GainGoal("d", "z")], starts=1)
    kp, ki, kd = result.theta["k"]
    a = np.exp(-period)
    b = 1.0 - a
    z = np.exp(1j * np.linspace(1e-9, np.pi, 200001))
    s = 2 / period * (z - 1) / (z + 1)
    K = kp + ki / s + kd * s / (1 + tau * s)
    grid = np.max(np.abs(b / (z - a - b * K)) * np.sqrt(1 + rho ** 2 * np.abs(K) ** 2))
    assert grid <= result.value <= grid * (1 + 1e-6)
    assert result.value < 0.14 and result.controllers["k"].dt == period

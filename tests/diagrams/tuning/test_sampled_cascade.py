"""Sampled blocks behind a feedthrough (issue 13): a plant's direct feedthrough into a sampled
gain and a sampled cascade of two gains at one rate, modelled with the one-sample delay of
Drake's simultaneous updates (``zoh_delayed_plant``: y_k = C_y x_k + D_yw w_k + D_yu u_{k-1}).
Checked against Drake simulations of the hybrid loops, recursions and frequency responses
written out by hand from the hold's matrix exponential, the independent optimum of the delayed
loop on a grid, and the plain ZOH model where there is no feedthrough (the same arrays). The
tunings are slow (0.3-6 s each); the default suite checks the model with given gains."""

from __future__ import annotations

import runpy
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, Demultiplexer, Gain, LinearSystem, Multiplexer

from hinfblocks.blocks import TunableGain
from hinfblocks.diagrams.tuning import (
    DecayGoal,
    GainGoal,
    linearize_between,
    resolve_point,
    tune,
)
from hinfblocks.diagrams.tuning.linearize import CONTROL, MEASUREMENT
from hinfblocks.diagrams.tuning.sampled import continuous_input_response, sampled_closed_loop
from hinfblocks.synthesis.sof.sampled import zoh_plant
from hinfblocks.synthesis.systems.bilinear import zoh_bilinear_plant, zoh_delayed_plant
from hinfblocks.synthesis.systems.lti import StateSpace
from hinfblocks.synthesis.systems.plant import GeneralizedPlant, lft_lower

#: The continuous cascade example, whose loop the sampled SEA test reuses with sampled blocks.
EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "tune_cascade.py"

#: The effort weight ρ of z = [x; ρ u] in both loops.
RHO = 0.5
#: The lag's sample period (s) and its feedthroughs y = x + D_U u + D_W d: the held control
#: and the disturbance both reach the sampled gain's input without dynamics.
LAG_PERIOD, D_U, D_W = 0.5, 0.5, 0.3
#: The lag's gain where the default suite checks the model: the tuned one (measured,
#: ``test_the_feedthrough_gain_is_the_delayed_loops_optimum_on_a_grid``).
LAG_GAIN = -1.2530
#: The cascade: a motor ẋ₁ = -0.1 x₁ + u + d (speed), its position ẋ₂ = x₁, an outer gain on
#: the position commanding the speed, an inner gain on the speed error, both every 0.1 s.
MOTOR_A = np.array([[-0.1, 0.0], [1.0, 0.0]])
MOTOR_B = np.array([[1.0], [0.0]])
CASCADE_PERIOD = 0.1
#: The cascade's gains (outer, inner) where the default suite checks the model: near the
#: tuned ones (measured: -0.5730, 10.276).
CASCADE_GAINS = (-0.573, 10.28)
#: Drake's error-controlled integrator: the held inputs are constant within each step, so the
#: states at the samples come out to ~1e-12 (compared to 1e-8).
ACCURACY = 1e-11
#: A sequence of held disturbance values, one per period.
HELD_D = (1.0, -0.5, 2.0, 0.0, 1.5, 0.7, -1.0, 0.0, 0.3, 0.0)


def _zoh(A, B, period):
    """``(A_d, B_d)`` from expm([[A, B], [0, 0]] T)."""
    A, B = np.atleast_2d(A), np.atleast_2d(B)
    n, m = B.shape
    exponential = scipy.linalg.expm(np.block([[A, B], [np.zeros((m, n + m))]]) * period)
    return exponential[:n, :n], exponential[:n, n:]


def _feedthrough_loop(initial=None):
    """ẋ = -x + u + d, y = x + D_U u + D_W d into a TunableGain sampled every LAG_PERIOD s,
    u = K y(t_k); exported input d and output z = [x; ρ u]."""
    builder = DiagramBuilder()
    inputs = builder.AddNamedSystem("inputs", Multiplexer([1, 1]))
    plant = builder.AddNamedSystem("plant", LinearSystem(
        [[-1.0]], [[1.0, 1.0]], [[1.0], [1.0]], [[0.0, 0.0], [D_U, D_W]]))
    outputs = builder.AddNamedSystem("outputs", Demultiplexer([1, 1]))
    gain = builder.AddNamedSystem("k", TunableGain("y", "u", initial=initial,
                                                   period=LAG_PERIOD))
    effort = builder.AddNamedSystem("effort", Gain(RHO, 1))
    z = builder.AddNamedSystem("z", Multiplexer([1, 1]))
    builder.Connect(inputs.get_output_port(), plant.get_input_port())
    builder.Connect(plant.get_output_port(), outputs.get_input_port())
    builder.Connect(outputs.get_output_port(1), gain.GetInputPort("y"))
    builder.Connect(gain.GetOutputPort("u"), inputs.get_input_port(0))
    builder.Connect(gain.GetOutputPort("u"), effort.get_input_port())
    builder.Connect(outputs.get_output_port(0), z.get_input_port(0))
    builder.Connect(effort.get_output_port(), z.get_input_port(1))
    builder.ExportInput(inputs.get_input_port(1), "d")
    builder.ExportOutput(z.get_output_port(0), "z")
    return builder.Build()


def _cascade(gains=(-1.0, 1.0)):
    """The motor (MOTOR_A, MOTOR_B) with d added to u, the outer gain r = K_o x₂ and the inner
    u = K_i (r - x₁), both sampled every CASCADE_PERIOD s (``gains``: their initial values);
    exported d and z = [x₂; ρ u]."""
    builder = DiagramBuilder()
    force = builder.AddNamedSystem("force", Adder(2, 1))
    plant = builder.AddNamedSystem("motor", LinearSystem(MOTOR_A, MOTOR_B, np.eye(2),
                                                         np.zeros((2, 1))))
    split = builder.AddNamedSystem("split", Demultiplexer([1, 1]))
    outer = builder.AddNamedSystem("outer", TunableGain("position", "speed_command",
                                                        initial=[[gains[0]]],
                                                        period=CASCADE_PERIOD))
    negate = builder.AddNamedSystem("negate", Gain(-1.0, 1))
    error = builder.AddNamedSystem("speed_error", Adder(2, 1))
    inner = builder.AddNamedSystem("inner", TunableGain("speed_error", "u",
                                                        initial=[[gains[1]]],
                                                        period=CASCADE_PERIOD))
    effort = builder.AddNamedSystem("effort", Gain(RHO, 1))
    z = builder.AddNamedSystem("z", Multiplexer([1, 1]))
    builder.Connect(force.get_output_port(), plant.get_input_port())
    builder.Connect(plant.get_output_port(), split.get_input_port())
    builder.Connect(split.get_output_port(1), outer.GetInputPort("position"))
    builder.Connect(outer.GetOutputPort("speed_command"), error.get_input_port(0))
    builder.Connect(split.get_output_port(0), negate.get_input_port())
    builder.Connect(negate.get_output_port(), error.get_input_port(1))
    builder.Connect(error.get_output_port(), inner.GetInputPort("speed_error"))
    builder.Connect(inner.GetOutputPort("u"), force.get_input_port(0))
    builder.Connect(inner.GetOutputPort("u"), effort.get_input_port())
    builder.Connect(split.get_output_port(1), z.get_input_port(0))
    builder.Connect(effort.get_output_port(), z.get_input_port(1))
    builder.ExportInput(force.get_input_port(1), "d")
    builder.ExportOutput(z.get_output_port(0), "z")
    return builder.Build()


def _lag_loop_by_hand(k: float):
    """The lag's sampled loop written out with ξ_k = u_{k-1}: u_k = k (x_k + D_U ξ_k +
    D_W d_k), x_{k+1} = a x_k + b (u_k + d_k), ξ_{k+1} = u_k, z_k = [x_k; ρ u_k]; as
    (A, B, C, D) on the state [x; ξ]."""
    a = np.exp(-LAG_PERIOD)
    b = 1.0 - a
    A = np.array([[a + b * k, b * k * D_U], [k, k * D_U]])
    B = np.array([[b * (1.0 + k * D_W)], [k * D_W]])
    C = np.array([[1.0, 0.0], [RHO * k, RHO * k * D_U]])
    D = np.array([[0.0], [RHO * k * D_W]])
    return A, B, C, D


def _cascade_loop_by_hand(k_outer: float, k_inner: float):
    """The cascade's sampled loop written out: r_k = k_o x₂_k is held from t_k, and the inner
    gain reads the outer one's previous output ρ_k = r_{k-1}: u_k = k_i (ρ_k - x₁_k),
    x_{k+1} = A_d x_k + B_d (u_k + d_k), ρ_{k+1} = k_o x₂_k, z_k = [x₂_k; ρ u_k]; on
    [x₁; x₂; ρ]."""
    Ad, Bd = _zoh(MOTOR_A, MOTOR_B, CASCADE_PERIOD)
    u = np.array([-k_inner, 0.0, k_inner])  # u_k as a row on the state
    A = np.vstack([np.hstack([Ad, np.zeros((2, 1))]) + Bd @ u[None, :],
                   [0.0, k_outer, 0.0]])
    B = np.vstack([Bd, [[0.0]]])
    C = np.vstack([[0.0, 1.0, 0.0], RHO * u])
    return A, B, C, np.zeros((2, 1))


def _response(A, B, C, D, z) -> np.ndarray:
    """C (z I - A)⁻¹ B + D at each point of ``z``: ``(len(z), p, m)``."""
    n, m = B.shape
    X = np.linalg.solve(z[:, None, None] * np.eye(n) - A, np.broadcast_to(B, (z.size, n, m)))
    return C @ X + D


def _grid_peak(A, B, C, D, points: int) -> float:
    """max over θ ∈ [0, π] of σ_max(C (e^{jθ} I - A)⁻¹ B + D); inf if unstable."""
    if np.max(np.abs(np.linalg.eigvals(A))) >= 1.0:
        return np.inf
    z = np.exp(1j * np.linspace(0.0, np.pi, points))
    return float(np.linalg.svd(_response(A, B, C, D, z), compute_uv=False)[:, 0].max())


def _simulate_held(diagram, context, period: float, steps: int) -> np.ndarray:
    """Drake's hybrid loop from ``context`` with d held at HELD_D[k] over [kT, (k+1)T),
    T = ``period`` (fixed between the calls: the update at t_k reads the new value), the
    continuous state at the samples 1..steps."""
    simulator = Simulator(diagram, context)
    simulator.get_mutable_integrator().set_target_accuracy(ACCURACY)
    states = []
    for step in range(steps):
        diagram.GetInputPort("d").FixValue(simulator.get_mutable_context(), [HELD_D[step]])
        simulator.AdvanceTo((step + 1) * period)
        states.append(simulator.get_context().get_continuous_state_vector().CopyToVector())
    return np.array(states)


def _cut_plant(diagram, context, blocks) -> GeneralizedPlant:
    """The diagram linearized from d to z with ``blocks`` cut (what the tuner designs on)."""
    return linearize_between(diagram, context, [resolve_point(diagram, "d", True)],
                             [resolve_point(diagram, "z", False)], blocks)


def test_a_plant_feedthrough_into_a_sampled_gain_simulates_as_the_delayed_model():
    # x(0) = 0.3 and a previous held output u_{-1} = 0.2; the block reads y(t_k) = x_k +
    # D_U u_{k-1} + D_W d_k: Drake against the recursion written out, and against the
    # library's discrete loop of the diagram's linearization; the plain ZOH model (y_k with
    # u_k, an algebraic loop) is off
    k = LAG_GAIN
    diagram = _feedthrough_loop(initial=[[k]])
    context = diagram.CreateDefaultContext()
    context.SetContinuousState([0.3])
    block = diagram.GetSubsystemByName("k")
    block.GetMyMutableContextFromRoot(context).get_mutable_discrete_state(
        block._held_index).SetFromVector([0.2])
    cut = _cut_plant(diagram, diagram.CreateDefaultContext(), ["k"])
    simulated = _simulate_held(diagram, context, LAG_PERIOD, len(HELD_D))[:, 0]
    a = np.exp(-LAG_PERIOD)
    x, previous, by_hand, plain = 0.3, 0.2, [], []
    x_plain = 0.3
    for d in HELD_D:
        u = k * (x + D_U * previous + D_W * d)
        x, previous = a * x + (1.0 - a) * (u + d), u
        by_hand.append(x)
        u_plain = k * (x_plain + D_W * d) / (1.0 - k * D_U)
        x_plain = a * x_plain + (1.0 - a) * (u_plain + d)
        plain.append(x_plain)
    np.testing.assert_allclose(simulated, by_hand, rtol=0, atol=1e-8)
    assert np.abs(simulated - np.array(plain)).max() > 1e-2
    loop = sampled_closed_loop(cut, [[k]], LAG_PERIOD, MEASUREMENT, CONTROL)
    assert loop.n_states == 2
    state, library = np.array([0.3, 0.2]), []
    for d in HELD_D:
        state = loop.A @ state + loop.B("w_d")[:, 0] * d
        library.append(state[0])
    np.testing.assert_allclose(library, by_hand, rtol=0, atol=1e-12)
    z = np.exp(1j * np.array([0.1, 1.0, 3.0, 6.0]) * LAG_PERIOD)
    np.testing.assert_allclose(_response(loop.A, loop.B("w_d"), loop.C("z_z"),
                                         loop.D("z_z", "w_d"), z),
                               _response(*_lag_loop_by_hand(k), z), rtol=1e-12)


def test_the_continuous_input_response_reads_the_feedthrough_one_sample_late():
    # a continuous d = e^{jωt}: the steady state X, Ξ, U (times e^{jωkT}) of z X = a X +
    # b U + B̃(ω), z Ξ = U, U = k (X + D_U Ξ + D_W), with B̃ = (z - a)/(jω + 1), solved by
    # hand; the library's response against X and ρ U
    k = LAG_GAIN
    a = np.exp(-LAG_PERIOD)
    plant = GeneralizedPlant(StateSpace([[-1.0]], [[1.0, 1.0]], [[1.0], [0.0], [1.0]],
                                        [[0.0, 0.0], [0.0, RHO], [D_W, D_U]]),
                             [("d", 1), ("u", 1)], [("x", 1), ("effort", 1), ("y", 1)])
    omegas = np.array([0.4, 2.0, 5.5])
    position = continuous_input_response(plant, [[k]], LAG_PERIOD, "y", "u", "d", "x", omegas)
    effort = continuous_input_response(plant, [[k]], LAG_PERIOD, "y", "u", "d", "effort",
                                       omegas)
    for n, omega in enumerate(omegas):
        z = np.exp(1j * omega * LAG_PERIOD)
        tilde = (z - a) / (1j * omega + 1.0)
        # unknowns [X, Ξ, U]
        M = np.array([[z - a, 0.0, -(1.0 - a)], [0.0, z, -1.0], [-k, -k * D_U, 1.0]])
        X, _, U = np.linalg.solve(M, np.array([tilde, 0.0, k * D_W]))
        assert position[n, 0, 0] == pytest.approx(X, rel=1e-12)
        assert effort[n, 0, 0] == pytest.approx(RHO * U, rel=1e-12)


def test_a_sampled_cascade_simulates_as_the_delayed_model():
    # the inner gain samples the outer one's held output from before the update: Drake
    # against the recursion written out (the plain ZOH model, without that delay, is off),
    # and the library's loop of the diagram's linearization against the one written out
    k_outer, k_inner = CASCADE_GAINS
    diagram = _cascade(CASCADE_GAINS)
    context = diagram.CreateDefaultContext()
    context.SetContinuousState([0.2, -0.1])
    simulated = _simulate_held(diagram, context, CASCADE_PERIOD, len(HELD_D))
    Ad, Bd = _zoh(MOTOR_A, MOTOR_B, CASCADE_PERIOD)
    x, command, by_hand = np.array([0.2, -0.1]), 0.0, []
    x_plain, plain = x.copy(), []
    for d in HELD_D:
        u = k_inner * (command - x[0])
        x, command = Ad @ x + Bd[:, 0] * (u + d), k_outer * x[1]
        by_hand.append(x)
        u_plain = k_inner * (k_outer * x_plain[1] - x_plain[0])
        x_plain = Ad @ x_plain + Bd[:, 0] * (u_plain + d)
        plain.append(x_plain)
    np.testing.assert_allclose(simulated, by_hand, rtol=0, atol=1e-8)
    assert np.abs(simulated - np.array(plain)).max() > 1e-2
    cut = _cut_plant(diagram, diagram.CreateDefaultContext(), ["outer", "inner"])
    assert cut.D(MEASUREMENT, CONTROL).tolist() == [[0.0, 0.0], [1.0, 0.0]]
    K = np.diag(CASCADE_GAINS)
    loop = sampled_closed_loop(cut, K, CASCADE_PERIOD, MEASUREMENT, CONTROL)
    A, B, C, D = _cascade_loop_by_hand(k_outer, k_inner)
    assert loop.n_states == 3  # one delay state: the outer gain's column
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(loop.A)),
                               np.sort_complex(np.linalg.eigvals(A)), rtol=1e-12, atol=1e-14)
    z = np.exp(1j * np.array([0.1, 1.0, 10.0, 30.0]) * CASCADE_PERIOD)
    np.testing.assert_allclose(_response(loop.A, loop.B("w_d"), loop.C("z_z"),
                                         loop.D("z_z", "w_d"), z),
                               _response(A, B, C, D, z), rtol=1e-11)


def test_the_design_plant_is_the_bilinear_image_of_the_delayed_model():
    # the engine's plant for the cascade (the ZOH model with the delay, mapped by
    # s = (2/T)(z - 1)/(z + 1)): at s = jν, ν = (2/T) tan(ωT/2), the discrete model written
    # out by hand at z = e^{jωT}, open loop: x_{k+1} = A_d x_k + B_d (u_k + d_k),
    # ρ_{k+1} = r_k, y_k = [x₂_k; ρ_k - x₁_k]
    diagram = _cascade(CASCADE_GAINS)
    cut = _cut_plant(diagram, diagram.CreateDefaultContext(), ["outer", "inner"])
    mapped = zoh_bilinear_plant(cut, CASCADE_PERIOD, delayed=(MEASUREMENT, CONTROL))
    assert not np.any(zoh_delayed_plant(cut, CASCADE_PERIOD, MEASUREMENT, CONTROL).D(
        MEASUREMENT, CONTROL))
    Ad, Bd = _zoh(MOTOR_A, MOTOR_B, CASCADE_PERIOD)
    A = scipy.linalg.block_diag(Ad, np.zeros((1, 1)))
    B = np.block([[Bd, np.zeros((2, 1)), Bd], [np.zeros((1, 1)), np.ones((1, 1)),
                                               np.zeros((1, 1))]])  # [d, r, u]
    C = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 1.0]])  # y = [position, speed error]
    omegas = np.array([0.1, 1.0, 10.0, 30.0])
    by_hand = _response(A, B, C, np.zeros((2, 3)), np.exp(1j * omegas * CASCADE_PERIOD))
    nu = 2.0 / CASCADE_PERIOD * np.tan(omegas * CASCADE_PERIOD / 2.0)
    system = mapped.subsystem([MEASUREMENT], ["w_d", CONTROL])
    for n, value in enumerate(nu):
        np.testing.assert_allclose(system.evaluate(1j * value), by_hand[n], rtol=1e-10,
                                   atol=1e-12)


@pytest.mark.slow  # a tuning (0.3-0.45 s here)
def test_the_feedthrough_gain_is_the_delayed_loops_optimum_on_a_grid():
    # every check of the re-linearized diagram is met; the peak of d -> z of the loop written
    # out by hand, on a dense unit-circle grid, is the verified one, and its least value over
    # a 1-D grid of gains is the tuned gain's
    result = tune(_feedthrough_loop(), ["k"], [GainGoal("d", "z")], starts=1)
    k = float(result.gains["k"][0, 0])
    check = result.checks[0]
    dense = _grid_peak(*_lag_loop_by_hand(k), 20001)
    assert check.met and dense <= check.achieved <= dense * (1 + 1e-6)
    gains = np.linspace(-2.5, 0.5, 151)  # spacing 0.02
    peaks = [_grid_peak(*_lag_loop_by_hand(g), 401) for g in gains]
    best = int(np.argmin(peaks))
    assert abs(gains[best] - k) <= 0.02 and result.value <= peaks[best] * (1 + 1e-9)
    assert k == pytest.approx(LAG_GAIN, abs=1e-4)
    assert result.value == pytest.approx(0.51829, rel=1e-5)  # measured


@pytest.mark.slow  # a tuning (0.25-0.4 s here)
def test_a_sampled_cascade_tunes_to_a_local_optimum_of_the_delayed_loop():
    # every goal of the re-linearized diagram is met; the verified peak is the dense-grid peak
    # of the loop written out by hand, and no gain pair 1 % away does better on it (the
    # decay goal is inactive there: 0.644 1/s against 0.3)
    result = tune(_cascade(), ["outer", "inner"], [GainGoal("d", "z"), DecayGoal(0.3)],
                  starts=1)
    k_outer = float(result.gains["outer"][0, 0])
    k_inner = float(result.gains["inner"][0, 0])
    assert all(check.met for check in result.checks)
    np.testing.assert_allclose((k_outer, k_inner), CASCADE_GAINS, rtol=1e-3)
    A, B, C, D = _cascade_loop_by_hand(k_outer, k_inner)
    dense = _grid_peak(A, B, C, D, 20001)
    assert dense <= result.value <= dense * (1 + 1e-6)
    decay = result.checks[1]
    slowest = np.abs(np.linalg.eigvals(A)).max()
    assert decay.achieved == pytest.approx(-np.log(slowest) / CASCADE_PERIOD, rel=1e-9)
    assert decay.achieved > 0.3
    for so in (0.99, 1.0, 1.01):
        for si in (0.99, 1.0, 1.01):
            nearby = _grid_peak(*_cascade_loop_by_hand(so * k_outer, si * k_inner), 2001)
            assert nearby >= result.value * (1 - 1e-6)


def test_a_plant_without_feedthrough_keeps_the_plain_zoh_model_bit_for_bit():
    plant = GeneralizedPlant(StateSpace([[0.0, 1.0], [-2.0, -0.3]], [[0.0, 0.0], [1.0, 0.5]],
                                        [[1.0, 0.0], [0.0, 1.0]], [[0.0, 0.2], [0.4, 0.0]]),
                             [("w", 1), ("u", 1)], [("z", 1), ("y", 1)], ("q", "v"))
    plain, delayed = zoh_plant(plant, 0.05), zoh_delayed_plant(plant, 0.05)
    for name in ("A", "B", "C", "D"):
        assert np.array_equal(getattr(plain.system, name), getattr(delayed.system, name))
    assert delayed.system.dt == plain.system.dt == 0.05
    assert (delayed.inputs, delayed.outputs, delayed.state_names) == \
        (plain.inputs, plain.outputs, plain.state_names)
    before = zoh_bilinear_plant(plant, 0.05)
    after = zoh_bilinear_plant(plant, 0.05, delayed=("y", "u"))
    for name in ("A", "B", "C", "D"):
        assert np.array_equal(getattr(before.system, name), getattr(after.system, name))
    gain = [[-0.7]]
    old = lft_lower(zoh_plant(plant, 0.05), gain)
    new = sampled_closed_loop(plant, gain, 0.05, "y", "u")
    for name in ("A", "B", "C", "D"):
        assert np.array_equal(getattr(old.system, name), getattr(new.system, name))


def test_only_the_controls_that_feed_through_get_a_delay_state():
    # two controls, the second without feedthrough to y: one delay state; a random held
    # sequence through the model against the recursion written out from the hold
    rng = np.random.default_rng(3)
    A = np.array([[-1.0, 0.5], [0.0, -2.0]])
    B = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 0.3]])  # columns: w, u₁, u₂
    C = np.array([[1.0, 1.0], [0.5, 0.0], [0.0, 1.0]])  # rows: z, y₁, y₂
    D = np.array([[0.0, 0.1, 0.2], [0.3, 0.7, 0.0], [0.0, -0.4, 0.0]])
    plant = GeneralizedPlant(StateSpace(A, B, C, D), [("w", 1), ("u", 2)],
                             [("z", 1), ("y", 2)], ("p", "q"))
    period = 0.2
    held = zoh_delayed_plant(plant, period)
    assert held.n_states == 3 and not np.any(held.D("y", "u"))
    assert held.state_names == ("p", "q", "u[0] held before t_k")
    Ad, Bd = _zoh(A, B, period)
    x, state = np.zeros(2), np.zeros(3)
    previous = np.zeros(2)
    for _ in range(8):
        w, u = rng.standard_normal(1), rng.standard_normal(2)
        inputs = np.concatenate([w, u])
        y = C[1:] @ x + D[1:, :1] @ w + D[1:, 1:] @ previous
        z = C[:1] @ x + D[:1] @ inputs
        np.testing.assert_allclose(held.C("y") @ state + held.D("y", "w") @ w, y, atol=1e-14)
        np.testing.assert_allclose(held.system.C[:1] @ state + held.system.D[:1] @ inputs, z,
                                   atol=1e-14)
        x, previous = Ad @ x + Bd @ inputs, u
        state = held.A @ state + held.system.B @ inputs
        np.testing.assert_allclose(state[:2], x, atol=1e-14)


@pytest.mark.parametrize("args, error, match", [
    ((0.1, "y", "v"), KeyError, r"no input signal 'v'; inputs are \['u'\]"),
    ((0.1, "x", "u"), KeyError, r"no output signal 'x'; outputs are \['y'\]"),
    ((0.0, "y", "u"), ValueError, r"period must be a positive finite number of seconds; "
                                  r"got 0\.0"),
    (("0.1", "y", "u"), TypeError, r"period must be a number of seconds; got str"),
])
def test_bad_arguments_are_named(args, error, match):
    lag = GeneralizedPlant(StateSpace([[-1.0]], [[1.0]], [[1.0]], [[0.5]]), [("u", 1)],
                           [("y", 1)])
    with pytest.raises(error, match=match):
        zoh_delayed_plant(lag, *args)


@pytest.mark.parametrize("delayed", ["yu", ("y",), 3])
def test_a_delayed_map_needs_a_pair_of_names(delayed):
    lag = GeneralizedPlant(StateSpace([[-1.0]], [[1.0]], [[1.0]], [[0.5]]), [("u", 1)],
                           [("y", 1)])
    with pytest.raises(TypeError, match=r"delayed must be a \(measured, control\) pair of "
                                        r"signal names or None; got " + repr(delayed)
                       .replace("(", r"\(").replace(")", r"\)")):
        zoh_bilinear_plant(lag, 0.1, delayed=delayed)


def _sampled_sea_cascade(period: float):
    """The cable SEA of ``examples/tune_cascade.py`` (a motor inertia in place of V(s)) with
    both loops sampled every ``period`` s: the outer torque gain on [τ_h, e] commands the
    motor speed, a sampled proportional speed gain on the speed error drives the motor
    torque (its held output is the outer one's input through the error sum: a cascade);
    started from the continuous example's tuned torque gain."""
    cascade = runpy.run_path(str(EXAMPLE))["cascade"]
    return cascade(
        TunableGain(["interaction_torque", "torque_error"], "commanded_speed",
                    initial=[[2.55, 1679.4]], period=period),
        TunableGain("speed_error", "motor_torque", initial=[[0.00257]], period=period))


#: The sampled SEA cascade at 1 kHz: the tuned band peak of the weighted torque error
#: (measured: 0.0129734 from this start, 0.0129507 from the unrounded continuous gains; local
#: optima of the two gains, compared to 0.5 %; the continuous cascade with a PI speed loop
#: reaches 0.00883, README).
SEA_CASCADE_PEAK = 0.0129734


@pytest.mark.slow  # a tuning of the SEA cascade at 1 kHz and 60 samples of Drake (6 s)
def test_the_sea_cascade_sampled_at_1_khz_tunes_and_simulates_as_the_delayed_model():
    # the torque loop and the speed loop both sampled at 1 kHz; the tuned diagram's checks
    # pass, and a Drake simulation with the handle angle held on a staircase (a new value
    # every 10 samples, set after each AdvanceTo: the updates at t_k read it) follows the
    # delayed model of the re-linearized diagram: the torque error at t_k, and the motor
    # torque, whose value Drake reports at t_k (before that instant's update) is the held
    # u_{k-1}; the plain ZOH model (the inner gain reading the outer one's new output) is off
    from hinfblocks.synthesis.models.sea.model import WEIGHT_DENOMINATOR, WEIGHT_NUMERATOR

    period = 1e-3
    diagram = _sampled_sea_cascade(period)
    goals = [GainGoal("handle_angle", "torque_error", band_hz=(0.0, 5.0),
                      weight=(WEIGHT_NUMERATOR, WEIGHT_DENOMINATOR)),
             GainGoal("handle_angle", "motor_torque", bound=0.1, name="motor torque"),
             DecayGoal(0.5)]
    paths = ["torque_controller", "speed_controller"]
    result = tune(diagram, paths, goals, starts=1)
    assert all(check.met for check in result.checks)
    assert result.value == pytest.approx(SEA_CASCADE_PEAK, rel=5e-3)
    context = result.contexts[0]
    cut = linearize_between(diagram, context, [resolve_point(diagram, "handle_angle", True)],
                            [resolve_point(diagram, "torque_error", False),
                             resolve_point(diagram, "motor_torque", False)], paths)
    K = scipy.linalg.block_diag(result.gains["torque_controller"],
                                result.gains["speed_controller"])
    models = [sampled_closed_loop(cut, K, period, MEASUREMENT, CONTROL),
              lft_lower(zoh_plant(cut, period), K, MEASUREMENT, CONTROL)]
    states = [np.zeros(m.n_states) for m in models]
    previous = [0.0, 0.0]
    simulator = Simulator(diagram, context.Clone())
    simulator.get_mutable_integrator().set_target_accuracy(1e-10)
    port = diagram.GetInputPort("handle_angle")
    levels = (0.1, -0.2, 0.15, 0.0, 0.05, 0.0)
    port.FixValue(simulator.get_mutable_context(), [levels[0]])
    simulated, predicted = [], [[], []]
    for k in range(60):
        w = levels[k // 10]
        simulator.AdvanceTo(k * period)
        port.FixValue(simulator.get_mutable_context(), [w])
        simulated.append([diagram.GetOutputPort(name).Eval(simulator.get_context())[0]
                          for name in ("torque_error", "motor_torque")])
        for i, model in enumerate(models):
            z = model.system.C @ states[i] + model.system.D[:, 0] * w
            predicted[i].append([z[0], previous[i]])
            previous[i] = z[1]
            states[i] = model.A @ states[i] + model.system.B[:, 0] * w
    simulated, delayed, plain = (np.array(v) for v in (simulated, *predicted))
    np.testing.assert_allclose(simulated, delayed, rtol=0, atol=1e-8)
    assert np.abs(simulated[:, 1]).max() > 1e-2  # the motor torque, N·m
    assert np.abs(simulated - plain)[:, 1].max() > 0.1 * np.abs(simulated[:, 1]).max()

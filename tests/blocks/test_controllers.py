"""Controller blocks for any gain and any LTI controller, and Drake LinearSystems both ways.

Each block is checked against what it must realize: the static law on random inputs, the
Drake linearization's frequency response against the controller's, a sampled controller's
outputs against the recursion x[k+1] = A x[k] + B y(kT), u = C x[k] + D y(kT) (and SciPy's
zero-order-hold discretization for a sampled continuous one), AutoDiffXd conversion.
"""

from __future__ import annotations

import control
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.primitives import Linearize, LinearSystem
from scipy import signal

from hinfblocks.blocks import LtiController, StaticOutputFeedback, to_drake
from hinfblocks.synthesis.lmi.sdp import SolverStats
from hinfblocks.synthesis.results import Design
from hinfblocks.synthesis.systems.lti import StateSpace

RNG_SEED = 20261216
#: Random Drake systems per domain in the round trip.
N_SYSTEMS = 12
#: Matrices are copied; both responses are evaluated by the same NumPy solves, so any
#: difference beyond rounding (~1e-14) would be a changed map.
RTOL = 1e-10
OMEGA = np.logspace(-2, 2, 29)


def random_matrices(rng, discrete: bool):
    n, p, m = rng.integers(1, 6), rng.integers(1, 4), rng.integers(1, 4)
    A = rng.normal(size=(n, n))
    A = 0.9 * A / max(abs(np.linalg.eigvals(A))) if discrete else A - (
        max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)
    return A, rng.normal(size=(n, m)), rng.normal(size=(p, n)), rng.normal(size=(p, m))


def response(A, B, C, D, period):
    """C (λI - A)^-1 B + D by one solve per frequency (independent of StateSpace)."""
    omega = OMEGA[OMEGA < np.pi / period] if period else OMEGA
    lam = np.exp(1j * omega * period) if period else 1j * omega
    return np.array([C @ np.linalg.solve(z * np.eye(A.shape[0]) - A, B) + D for z in lam])


@pytest.mark.parametrize("period", [0.0, 0.02])
def test_drake_round_trip_keeps_the_frequency_response(period):
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(N_SYSTEMS):
        original = LinearSystem(*random_matrices(rng, period > 0), period)
        ours = StateSpace.from_system(original)
        assert ours.dt == (period or None)
        back = to_drake(ours)
        assert isinstance(back, LinearSystem) and back.time_period() == period
        reference = response(original.A(), original.B(), original.C(), original.D(), period)
        again = response(back.A(), back.B(), back.C(), back.D(), period)
        scale = np.abs(reference).max()
        np.testing.assert_allclose(again, reference, rtol=0, atol=RTOL * scale)
        np.testing.assert_allclose(ours.frequency_response(
            OMEGA[OMEGA < np.pi / period] if period else OMEGA), reference, rtol=0,
            atol=RTOL * scale)


def test_a_drake_linear_system_becomes_a_generalized_plant():
    from hinfblocks.synthesis.systems.plant import GeneralizedPlant

    A, B, C, D = random_matrices(np.random.default_rng(RNG_SEED + 4), discrete=True)
    plant = GeneralizedPlant.from_system(LinearSystem(A, B, C, D, 0.02),
                                         inputs=[("w", B.shape[1])], outputs=[("z", C.shape[0])])
    assert plant.system.dt == 0.02
    np.testing.assert_array_equal(plant.B("w"), B)
    np.testing.assert_array_equal(plant.D("z", "w"), D)


def test_a_drake_affine_system_with_offsets_is_refused():
    from pydrake.systems.primitives import AffineSystem

    affine = AffineSystem([[-1.0]], [[1.0]], [1.0], [[1.0]], [[0.0]], [0.0])
    with pytest.raises(ValueError, match="non-zero f0: it is affine, not linear"):
        StateSpace.from_system(affine)


def ports(system):
    return ([(system.get_input_port(i).get_name(), system.get_input_port(i).size())
             for i in range(system.num_input_ports())],
            [(system.get_output_port(i).get_name(), system.get_output_port(i).size())
             for i in range(system.num_output_ports())])


def test_static_output_feedback_for_any_gain_with_named_ports():
    rng = np.random.default_rng(RNG_SEED)
    K = rng.normal(size=(3, 4))
    block = StaticOutputFeedback(K, inputs=["angle", ("rates", 2), "current"],
                                 outputs=[("force", 2), "torque"])
    assert ports(block) == ([("angle", 1), ("rates", 2), ("current", 1)],
                            [("force", 2), ("torque", 1)])
    context = block.CreateDefaultContext()
    for _ in range(5):
        y = rng.normal(size=4)
        block.angle_input.FixValue(context, y[:1])
        block.rates_input.FixValue(context, y[1:3])
        block.current_input.FixValue(context, y[3:])
        u = np.concatenate([block.force_output.Eval(context), block.torque_output.Eval(context)])
        np.testing.assert_allclose(u, K @ y, rtol=1e-14, atol=1e-14)
    assert ports(block.ToAutoDiffXd()) == ports(block)
    one_port = StaticOutputFeedback(K, inputs="y", outputs="u")
    assert ports(one_port) == ([("y", 4)], [("u", 3)])
    # the SEA's use is unchanged: a 1-D [K1, K2] on the default ports
    sea = StaticOutputFeedback([7.293, -370.63], rate_hz=2000.0)
    assert ports(sea) == ([("interaction_torque", 1), ("torque_error", 1)],
                          [("commanded_speed", 1)])
    assert sea.gain.shape == (1, 2)


def test_lti_controller_linearizes_to_the_controller():
    rng = np.random.default_rng(RNG_SEED + 1)
    A, B, C, D = random_matrices(rng, discrete=False)
    controller = StateSpace(A, B, C, D)
    block = LtiController(controller)
    assert ports(block) == ([("y", controller.n_inputs)], [("u", controller.n_outputs)])
    context = block.CreateDefaultContext()
    block.y_input.FixValue(context, np.zeros(controller.n_inputs))
    linear = Linearize(block, context)
    got = response(linear.A(), linear.B(), linear.C(), linear.D(), 0.0)
    expected = response(A, B, C, D, 0.0)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-10 * np.abs(expected).max())
    converted = block.ToAutoDiffXd()
    assert ports(converted) == ports(block)
    assert block.ToSymbolic() is not None


def fix_inputs(block, context, port_names, y):
    start = 0
    for name, size in port_names:
        block.GetInputPort(name).FixValue(context, y[start:start + size])
        start += size


def simulate_samples(block, port_names, samples, period):
    """The block's outputs mid-way through each sample period: the sample is the input at
    the period's start; a quarter period later the input changes to junk, which a sampled
    controller must not see before the next sample."""
    simulator = Simulator(block)
    context = simulator.get_mutable_context()
    junk = np.random.default_rng(0).normal(size=samples.shape) * 100
    outputs = []
    for k, y in enumerate(samples):
        fix_inputs(block, context, port_names, y)
        simulator.AdvanceTo((k + 0.25) * period)
        fix_inputs(block, context, port_names, junk[k])
        simulator.AdvanceTo((k + 0.5) * period)
        outputs.append(np.concatenate([block.get_output_port(i).Eval(context)
                                       for i in range(block.num_output_ports())]))
    return np.array(outputs)


def recursion(A, B, C, D, samples):
    x, out = np.zeros(A.shape[0]), []
    for y in samples:
        out.append(C @ x + D @ y)
        x = A @ x + B @ y
    return np.array(out)


def test_a_discrete_controller_runs_the_sampled_recursion():
    rng = np.random.default_rng(RNG_SEED + 2)
    A, B, C, D = random_matrices(rng, discrete=True)
    m, p = B.shape[1], C.shape[0]
    names = [(f"y{i}", 1) for i in range(m)]
    block = LtiController(StateSpace(A, B, C, D, dt=0.1), inputs=[n for n, _ in names],
                          outputs=[f"u{i}" for i in range(p)])
    assert block.period == 0.1
    samples = rng.normal(size=(10, m))
    np.testing.assert_allclose(simulate_samples(block, names, samples, 0.1),
                               recursion(A, B, C, D, samples), rtol=0, atol=1e-12)


def test_a_continuous_controller_at_a_rate_is_its_zoh_discretization():
    A, B, C, D = np.array([[-1.0, 2.0], [-2.0, -1.0]]), np.array([[1.0], [0.5]]), \
        np.array([[1.0, -1.0]]), np.array([[0.3]])
    block = LtiController(control.ss(A, B, C, D), inputs="error", outputs="command",
                          rate_hz=50.0)
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete((A, B, C, D), 0.02, method="zoh")
    np.testing.assert_allclose(block.controller.A, Ad, rtol=1e-12, atol=1e-14)
    samples = np.random.default_rng(RNG_SEED + 3).normal(size=(8, 1))
    np.testing.assert_allclose(simulate_samples(block, [("error", 1)], samples, 0.02),
                               recursion(Ad, Bd, Cd, Dd, samples), rtol=0, atol=1e-12)


def _design_with(controller) -> Design:
    return Design(controller=controller, method="test", design_level=1.0, verified_value=1.0,
                  certified=True, stable=True, poles=np.zeros(0), solver_stats=SolverStats(),
                  design_time=0.0, closed_loop=None)


def test_designs_and_static_gains_become_blocks_and_drake_systems():
    gain = np.array([[1.0, -2.0]])
    block = LtiController(_design_with(gain), inputs=["a", "b"], outputs="u")
    context = block.CreateDefaultContext()
    block.a_input.FixValue(context, [3.0])
    block.b_input.FixValue(context, [1.0])
    assert block.u_output.Eval(context)[0] == pytest.approx(1.0)
    drake = to_drake(_design_with(gain))
    assert drake.num_continuous_states() == 0 and drake.D().tolist() == gain.tolist()
    dynamic = StateSpace([[0.5]], [[1.0]], [[2.0]], [[0.0]], dt=0.01)
    assert to_drake(_design_with(dynamic)).time_period() == 0.01


@pytest.mark.parametrize("make, error, match", [
    (lambda: LtiController([[1.0, 2.0]]), TypeError,
     "controller must be an LTI system .*got a list: a static gain goes to "
     "StaticOutputFeedback"),
    (lambda: LtiController("1/(s+1)"), TypeError, "expected a hinfblocks StateSpace.*got str"),
    (lambda: LtiController(None), TypeError, "expected a hinfblocks StateSpace.*got NoneType"),
    (lambda: StaticOutputFeedback("K"), TypeError, "gain must be a matrix of real numbers"),
    (lambda: StaticOutputFeedback(None), TypeError, "gain must be a matrix of real numbers"),
    (lambda: StaticOutputFeedback(_design_with(np.eye(2))), TypeError, "design.gain"),
    (lambda: StaticOutputFeedback([[1.0, 2.0]], inputs=3), TypeError,
     "input ports must be a name or a sequence"),
    (lambda: StaticOutputFeedback([[1.0, 2.0]], inputs=[("a", 1.5)]), TypeError,
     r"a name \(a scalar port\) or a \(name, size\) pair"),
    (lambda: to_drake([[1.0]]), TypeError, "expected a hinfblocks StateSpace.*got list"),
    (lambda: StaticOutputFeedback(np.ones((2, 3)), inputs=["a", "b"], outputs=["u", "v"]),
     ValueError, r"gain must have shape \(2, 2\)"),
    (lambda: StaticOutputFeedback([[1.0, 2.0]], inputs=["a", "a"]), ValueError,
     "distinct non-empty names"),
    (lambda: LtiController(StateSpace([[-1.0]], [[1.0, 1.0]], [[1.0]], [[0.0, 0.0]]),
                           inputs=["a"]), ValueError, "summing to the controller's 2 inputs"),
    (lambda: LtiController(StateSpace([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.1),
                           rate_hz=20.0), ValueError, "rate_hz = 20.0 Hz contradicts it"),
])
def test_bad_controller_arguments(make, error, match):
    with pytest.raises(error, match=match):
        make()

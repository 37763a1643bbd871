"""The stiffness-rendering closed loop of Yu & Zou (2019), Fig. 2, and its chirp simulation.

::

    handle_angle φ_h ──┬──────────────────────────────┐
                       │                              v
                       │   ┌─────────────────┐  τ_h ┌──────────────────┐──> desired_torque τ_d
                       └──>│ SEA (identified │─────>│ DesiredStiffness │──> torque_error e
                           │   or cable)     │      └──────────────────┘        │
                           └─────────────────┘<── ω_d ── StaticOutputFeedback <─┘ (y = [τ_h, e])

The loop diagram exports ``handle_angle`` in and ``desired_torque``,
``interaction_torque``, ``torque_error``, ``commanded_speed`` out. The chirp
simulation puts the :class:`~hinfblocks.blocks.sources.HandMotion` source and
the loggers in an outer diagram, so the loop itself stays convertible to
``AutoDiffXd`` for ``Linearize``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Multiplexer, VectorLogSink

from ..blocks.controllers import StaticOutputFeedback, check_rate
from ..blocks.sea import CableSEA, DesiredStiffness, IdentifiedSEA, MotorVelocityLoop
from ..blocks.sources import HandMotion
from ..synthesis.models.sea.model import (
    SeaParameters,
    resolve_desired_stiffness,
    sampled_loop_poles,
)
from ..synthesis.systems.lti import STABILITY_MARGIN, StateSpace
from .linearization import linearize_at_rest

#: The SEA models a loop can be built with.
SEA_MODELS = ("identified", "cable")

#: Signals logged by the chirp simulation, by the loop output that carries them.
LOGGED_SIGNALS = ("desired_torque", "interaction_torque", "torque_error", "commanded_speed")

#: Rate at which a continuous-time loop is logged when no controller rate is given, Hz
#: (the experiment's data-acquisition rate, so that sums of squares compare with the paper's).
DEFAULT_LOG_RATE_HZ = 2000.0

#: Relative accuracy of the error-controlled integrator ("runge_kutta3"). The
#: loop's error signal is ~1e-2 N·m and the sums of squares are compared to
#: 3 digits; 1e-6 keeps the integration error (measured: ~3e-4 relative on the
#: unstable paper gain, ~2e-7 on a stable gain, against 1e-9) far below that.
INTEGRATION_ACCURACY = 1e-6

#: A sampled loop counts as stable when every pole has |z| below 1 minus this
#: (the discrete analogue of STABILITY_MARGIN: eigenvalues of the 3x3 sampled
#: loop matrix are accurate to ~1e-12).
SAMPLED_STABILITY_MARGIN = 1e-9

#: Integrators a chirp simulation can use: "runge_kutta3" is error-controlled
#: (accurate for unstable loops too); "runge_kutta2" takes one fixed step per
#: log sample (about 1.8x faster; ~1e-5 relative error on stable loops, but
#: several percent on a growing unstable mode).
INTEGRATORS = ("runge_kutta3", "runge_kutta2")


@dataclass(frozen=True)
class SeaLoopPorts:
    """The open ends of a loop added by :func:`add_sea_loop`.

    ``handle_angle_inputs`` must all be driven by φ_h (rad); ``outputs`` maps
    the names of :data:`LOGGED_SIGNALS` to their output ports.
    """

    handle_angle_inputs: tuple
    outputs: dict


def add_sea_loop(builder: DiagramBuilder, gain, desired_stiffness: float, *,
                 model: str = "identified", rate_hz: float | None = None,
                 speed_limit: float | None = None, params: SeaParameters | None = None,
                 discrete_plant: bool = False) -> SeaLoopPorts:
    """Add the blocks of the Fig. 2 loop to ``builder`` and connect them.

    :func:`make_sea_loop` wraps the result in its own Diagram; a simulation
    adds the blocks straight into its outer diagram (one nesting level less
    per evaluation, which is most of the per-step cost in Drake).

    With ``discrete_plant`` (identified model and a rate only) the hold moves
    from the controller into the plant: :class:`IdentifiedSEA` with
    ``hold_period = 1/rate_hz`` and a controller without its own hold. The
    loop is then exactly the sampled-data loop at the sample instants, with no
    continuous state to integrate.
    """
    params = params or SeaParameters()
    if model not in SEA_MODELS:
        raise ValueError(f"model must be one of {SEA_MODELS}; got {model!r}")
    rate_hz = check_rate(rate_hz)
    if discrete_plant and (model != "identified" or rate_hz is None):
        raise ValueError("discrete_plant needs model='identified' and a rate_hz; "
                         f"got model={model!r}, rate_hz={rate_hz}")
    controller_rate = None if discrete_plant else rate_hz
    controller = builder.AddNamedSystem("controller", StaticOutputFeedback(gain, controller_rate))
    stiffness = builder.AddNamedSystem("desired_stiffness", DesiredStiffness(desired_stiffness))
    if model == "identified":
        hold = 1.0 / rate_hz if discrete_plant else None
        sea = builder.AddNamedSystem("sea", IdentifiedSEA(params, speed_limit, hold_period=hold))
        builder.Connect(controller.commanded_speed_output, sea.commanded_speed_input)
    else:
        motor = builder.AddNamedSystem("motor", MotorVelocityLoop(params, speed_limit=speed_limit))
        sea = builder.AddNamedSystem("sea", CableSEA(params))
        builder.Connect(controller.commanded_speed_output, motor.commanded_speed_input)
        builder.Connect(motor.motor_speed_output, sea.motor_speed_input)
    builder.Connect(sea.interaction_torque_output, stiffness.interaction_torque_input)
    builder.Connect(sea.interaction_torque_output, controller.interaction_torque_input)
    builder.Connect(stiffness.torque_error_output, controller.torque_error_input)
    return SeaLoopPorts(
        handle_angle_inputs=(sea.handle_angle_input, stiffness.handle_angle_input),
        outputs={
            "desired_torque": stiffness.desired_torque_output,
            "interaction_torque": sea.interaction_torque_output,
            "torque_error": stiffness.torque_error_output,
            "commanded_speed": controller.commanded_speed_output,
        },
    )


def make_sea_loop(gain, stiffness_ratio: float | None = None, *,
                  desired_stiffness: float | None = None, model: str = "identified",
                  rate_hz: float | None = None, speed_limit: float | None = None,
                  params: SeaParameters | None = None, discrete_plant: bool = False) -> Diagram:
    """Build the closed loop of Fig. 2 as a Diagram with named, exported ports.

    Parameters
    ----------
    gain : array_like, shape (2,)
        Static output-feedback gain :math:`[K_1, K_2]` on :math:`y = [\\tau_h, e]`.
    stiffness_ratio, desired_stiffness : float
        Exactly one: :math:`Z_d/K_s`, or :math:`K_d` in N·m/rad.
    model : {"identified", "cable"}
        ``"identified"``: :class:`IdentifiedSEA` (the paper's design model);
        ``"cable"``: :class:`MotorVelocityLoop` followed by :class:`CableSEA`.
    rate_hz : float or None
        Controller sample rate (zero-order hold); ``None`` for continuous time.
    speed_limit : float or None
        Commanded-speed saturation in rad/s (the experiment's 44 rad/s).
    discrete_plant : bool
        See :func:`add_sea_loop`.

    Returns
    -------
    Diagram
        Input ``handle_angle`` (rad); outputs ``desired_torque`` (N·m),
        ``interaction_torque`` (N·m), ``torque_error`` (N·m),
        ``commanded_speed`` (rad/s).
    """
    params = params or SeaParameters()
    kd = resolve_desired_stiffness(stiffness_ratio, desired_stiffness, params)
    builder = DiagramBuilder()
    ports = add_sea_loop(builder, gain, kd, model=model, rate_hz=rate_hz,
                         speed_limit=speed_limit, params=params, discrete_plant=discrete_plant)
    handle_angle = builder.ExportInput(ports.handle_angle_inputs[0], "handle_angle")
    for port in ports.handle_angle_inputs[1:]:
        builder.ConnectInput(handle_angle, port)
    for name, port in ports.outputs.items():
        builder.ExportOutput(port, name)
    diagram = builder.Build()
    diagram.set_name("sea_stiffness_loop")
    return diagram


def linearize_loop(loop: Diagram, outputs=("torque_error", "commanded_speed")) -> StateSpace:
    """The continuous loop's AutoDiffXd linearization about rest, ``handle_angle`` → ``outputs``.

    The loop is linear, so rest (zero state, zero input) is an equilibrium and
    the result is exact. See :mod:`hinfblocks.diagrams.linearization` for why
    this does not call Drake's ``Linearize`` directly.
    """
    return linearize_at_rest(loop, "handle_angle", outputs)


def uncontrollable_poles(system: StateSpace, rtol: float = 1e-9) -> np.ndarray:
    """Poles that no input reaches (PBH rank test), e.g. the cable model's motor-angle mode."""
    n = system.n_states
    found = []
    for pole in system.poles():
        pencil = np.hstack([pole * np.eye(n) - system.A, system.B])
        singular = np.linalg.svd(pencil, compute_uv=False)
        if singular[-1] <= rtol * max(1.0, singular[0]):
            found.append(pole)
    return np.array(found, dtype=complex)


def loop_stability(system: StateSpace, margin: float = STABILITY_MARGIN) -> bool:
    """Stable when every input-reachable pole has Re < -margin and no unreachable one grows.

    An input-unreachable pole at the origin (the cable chain's motor-angle
    offset, a constant spring preload) is marginal, not a growing mode.
    """
    hidden = uncontrollable_poles(system)
    for pole in system.poles():
        is_hidden = hidden.size and np.min(np.abs(hidden - pole)) <= 1e-9 * max(1.0, abs(pole))
        if pole.real >= (margin if is_hidden else -margin):
            return False
    return True


@dataclass(frozen=True)
class ChirpResult:
    """A chirp simulation of the stiffness-rendering loop.

    Time series are sampled every ``sample_time`` s. ``sum_sq_error`` is
    :math:`\\sum_k e(kT)^2` over those samples, in (N·m)², the paper's measure.
    ``poles`` are the continuous closed loop's poles, from the AutoDiffXd
    linearization of the diagram built with a continuous controller
    (:func:`linearize_loop`). With a sample rate, ``sampled_poles`` are the
    poles :math:`z` of the sampled-data loop
    (:func:`~hinfblocks.synthesis.models.sea.model.sampled_loop_poles`).
    ``stable`` is the verdict on the loop that was simulated: the sampled one
    when there is a rate (a simulation of an unstable loop says so, however
    small its error looks); ``continuous_stable`` the verdict on ``poles``.
    """

    time: np.ndarray
    phi_h: np.ndarray
    tau_d: np.ndarray
    tau_h: np.ndarray
    error: np.ndarray
    omega_d: np.ndarray
    sample_time: float
    max_abs_error: float
    sum_sq_error: float
    max_abs_speed: float
    poles: np.ndarray
    stable: bool
    continuous_stable: bool
    sampled_poles: np.ndarray | None
    gain: tuple[float, float]
    desired_stiffness: float
    model: str
    rate_hz: float | None

    def summary(self) -> dict:
        """The JSON-ready figures (public keys of ``hinfblocks sea simulate --json``)."""
        return {
            "gain": list(self.gain),
            "desired_stiffness": self.desired_stiffness,
            "model": self.model,
            "rate_hz": self.rate_hz,
            "duration": float(self.time[-1]),
            "max_abs_error": self.max_abs_error,
            "sum_sq_error": self.sum_sq_error,
            "sample_time": self.sample_time,
            "max_abs_speed": self.max_abs_speed,
            "stable": self.stable,
            "poles": [[float(p.real), float(p.imag)] for p in self.poles],
            "continuous_stable": self.continuous_stable,
            "sampled_poles": None if self.sampled_poles is None else
            [[float(z.real), float(z.imag)] for z in self.sampled_poles],
        }


def simulate_chirp(gain, stiffness_ratio: float | None = None, *,
                   desired_stiffness: float | None = None, model: str = "identified",
                   rate_hz: float | None = 2000.0, duration: float = 10.0,
                   amplitude: float = 1.0, end_hz: float = 5.0,
                   speed_limit: float | None = None,
                   params: SeaParameters | None = None,
                   integrator: str = "runge_kutta3",
                   discrete_plant: bool | None = None) -> ChirpResult:
    """Simulate the hand's chirp (section 4.1) through the closed loop with Drake's Simulator.

    Parameters
    ----------
    gain, stiffness_ratio, desired_stiffness, model, rate_hz, speed_limit, params
        As in :func:`make_sea_loop` (default: 2 kHz sampled controller).
    duration : float
        Simulated time in s (> 0); the chirp sweeps 0 → ``end_hz`` over it.
    amplitude : float
        Chirp amplitude in rad.
    end_hz : float
        Final chirp frequency in Hz.
    integrator : {"runge_kutta3", "runge_kutta2"}
        See :data:`INTEGRATORS` (only the hand's chirp phase is integrated
        when ``discrete_plant`` is set).
    discrete_plant : bool or None
        Simulate the sampled loop through the exact discretization of the
        identified plant (see :func:`add_sea_loop`): the same samples (to
        ~1e-8 N·m, tested), with nothing to integrate. ``None`` (default)
        chooses it whenever it applies (identified model and a rate).

    Returns
    -------
    ChirpResult
    """
    params = params or SeaParameters()
    rate = check_rate(rate_hz)
    duration = float(duration)
    if not np.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration must be a positive number of seconds; got {duration}")
    kd = resolve_desired_stiffness(stiffness_ratio, desired_stiffness, params)
    sample_time = 1.0 / (rate if rate is not None else DEFAULT_LOG_RATE_HZ)
    if discrete_plant is None:
        discrete_plant = model == "identified" and rate is not None

    builder = DiagramBuilder()
    loop = add_sea_loop(builder, gain, kd, model=model, rate_hz=rate, speed_limit=speed_limit,
                        params=params, discrete_plant=discrete_plant)
    hand = builder.AddNamedSystem("hand", HandMotion(amplitude, 0.0, end_hz, duration))
    for port in loop.handle_angle_inputs:
        builder.Connect(hand.handle_angle_output, port)
    names = ("handle_angle", *LOGGED_SIGNALS)
    stack = builder.AddNamedSystem("logged_signals", Multiplexer([1] * len(names)))
    for i, name in enumerate(names):
        source = hand.handle_angle_output if name == "handle_angle" else loop.outputs[name]
        builder.Connect(source, stack.get_input_port(i))
    logger = builder.AddNamedSystem("log", VectorLogSink(len(names), sample_time))
    builder.Connect(stack.get_output_port(), logger.get_input_port())
    diagram = builder.Build()

    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {INTEGRATORS}; got {integrator!r}")
    simulator = Simulator(diagram)
    ResetIntegratorFromFlags(simulator, integrator, sample_time)
    if integrator == "runge_kutta3":
        simulator.get_mutable_integrator().set_target_accuracy(INTEGRATION_ACCURACY)
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    log = logger.FindLog(simulator.get_context())
    time = log.sample_times()
    data = dict(zip(names, log.data(), strict=True))

    linear = linearize_loop(make_sea_loop(gain, desired_stiffness=kd, model=model, rate_hz=None,
                                          params=params))
    continuous_stable = loop_stability(linear)
    sampled = None if rate is None else sampled_loop_poles(gain, rate, params)
    stable = continuous_stable if sampled is None else bool(
        np.max(np.abs(sampled)) < 1.0 - SAMPLED_STABILITY_MARGIN)
    error = data["torque_error"]
    return ChirpResult(
        time=time, phi_h=data["handle_angle"], tau_d=data["desired_torque"],
        tau_h=data["interaction_torque"], error=error, omega_d=data["commanded_speed"],
        sample_time=sample_time,
        max_abs_error=float(np.max(np.abs(error))),
        sum_sq_error=float(np.sum(error**2)),
        max_abs_speed=float(np.max(np.abs(data["commanded_speed"]))),
        poles=linear.poles(), stable=stable, continuous_stable=continuous_stable,
        sampled_poles=sampled,
        gain=tuple(float(k) for k in np.asarray(gain, float).reshape(-1)),
        desired_stiffness=kd, model=model, rate_hz=rate,
    )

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

A chirp simulation ends: it advances in chunks and stops at the first sample
whose torque error passes a threshold derived from the inputs and the speed
limit (:func:`divergence_threshold`; verdict ``"diverged"`` and the time
reached), it refuses more than :data:`MAX_SIMULATED_SAMPLES` samples, and it
keeps at most :data:`MAX_LOGGED_SAMPLES` of them (every k-th beyond), so its
memory does not grow with simulated time.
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
    characteristic_polynomial,
    resolve_desired_stiffness,
    sampled_loop_poles,
)
from ..synthesis.systems.lti import STABILITY_MARGIN, StateSpace, is_stable
from ..synthesis.systems.norms import hinf_norm
from .linearization import linearize_at_rest

__all__ = ["CHUNK_GROWTH", "CHUNK_SAMPLES", "DEFAULT_LOG_RATE_HZ", "DIVERGENCE_FACTOR",
           "INTEGRATION_ACCURACY", "INTEGRATORS", "LOGGED_SIGNALS", "MAX_LOGGED_SAMPLES",
           "MAX_SIMULATED_SAMPLES", "RUN_VERDICTS", "SEA_MODELS",
           "ChirpLog", "ChirpResult", "SeaLoopPorts", "add_sea_loop", "check_chirp_timing",
           "check_loop_stable", "divergence_threshold", "guard_interval", "linearize_loop",
           "loop_stability",
           "make_sea_loop", "simulate_chirp", "uncontrollable_poles"]

#: The SEA models a loop can be built with.
SEA_MODELS = ("identified", "cable")

#: Signals logged by the chirp simulation, by the loop output that carries them.
LOGGED_SIGNALS = ("desired_torque", "interaction_torque", "torque_error", "commanded_speed",
                  "applied_speed")

#: Rate at which a continuous-time loop is logged when no controller rate is given, Hz
#: (the experiment's data-acquisition rate, so that sums of squares compare with the paper's).
DEFAULT_LOG_RATE_HZ = 2000.0

#: Relative accuracy of the error-controlled integrator ("runge_kutta3"). The
#: loop's error signal is ~1e-2 N·m and the sums of squares are compared to
#: 3 digits; 1e-6 keeps the integration error (measured: ~3e-4 relative on the
#: unstable paper gain, ~2e-7 on a stable gain, against 1e-9) far below that.
INTEGRATION_ACCURACY = 1e-6

#: Integrators a chirp simulation can use: "runge_kutta3" is error-controlled
#: (accurate for unstable loops too); "runge_kutta2" takes one fixed step per
#: log sample (about 1.8x faster; ~1e-5 relative error on stable loops, but
#: several percent on a growing unstable mode).
INTEGRATORS = ("runge_kutta3", "runge_kutta2")

#: Most samples (duration × rate + 1) one chirp simulation may take. 1000 s at 2 kHz is 2e6
#: samples (measured: ~17 s of computing with the exact discrete plant, ~45 s integrated);
#: the cap keeps a mistyped rate (1e8 Hz) from running for hours.
MAX_SIMULATED_SAMPLES = 4_000_000

#: Most samples kept of the time series: a longer run keeps every k-th sample (the figures
#: still cover every sample). 2e5 samples of six signals are ~10 MB.
MAX_LOGGED_SAMPLES = 200_000

#: Samples the logger holds before it is drained into the result (its memory bound:
#: 5e4 samples of six signals, 2.4 MB).
CHUNK_SAMPLES = 50_000

#: Factor by which the fastest linearized mode may grow between two looks of the
#: divergence guard (so an unstable run overshoots its threshold by at most this).
CHUNK_GROWTH = 10.0

#: A run has diverged when |e| exceeds this many times the largest error a bounded run can
#: make (:func:`divergence_threshold`). The paper's unstable gain reaches ~80 times its
#: scale after 30 s; 1e3 leaves room for that and stops a growing mode within seconds.
DIVERGENCE_FACTOR = 1e3

#: Verdicts of a run (:attr:`ChirpResult.run_verdict`): the guard stopped it, or it ended.
RUN_VERDICTS = ("diverged", "bounded")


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
            "applied_speed": (sea if model == "identified" else motor).applied_speed_output,
        },
    )


def check_loop_stable(gain, rate_hz: float | None = None,
                      params: SeaParameters | None = None,
                      override: str = "allow_unstable=True") -> None:
    """Refuse a gain whose loop is unstable at the controller's rate (a ValueError).

    With a rate, the loop behind the zero-order hold: its poles :math:`z` are those
    of :func:`~hinfblocks.synthesis.models.sea.model.sampled_loop_poles`, stable when
    the spectral radius :math:`\\max|z| < 1`. Without one, the continuous loop: the
    roots of :math:`D_1(s) - (K_1 - K_2)N_1(s)`, stable when every
    :math:`\\operatorname{Re} s < 0` (the cable chain's unreachable mode at the
    origin aside). The message names the rate and the spectral radius (abscissa), and
    ``override``, the option that lets such a gain through.
    """
    params = params or SeaParameters()
    rate = check_rate(rate_hz)
    advice = f"pass {override} to build it anyway (for a demonstration), or design for this rate"
    if rate is None:
        poles = np.roots(characteristic_polynomial(gain, params))
        if not is_stable(poles):
            rightmost = poles[int(np.argmax(poles.real))]
            raise ValueError(
                f"the gain {np.asarray(gain, float).tolist()} closes an unstable loop with a "
                f"continuous controller: spectral abscissa {rightmost.real:.6g} 1/s >= 0 "
                f"(pole {rightmost:.6g}); {advice}")
        return
    poles = sampled_loop_poles(gain, rate, params)
    if not is_stable(poles, 1.0 / rate):
        raise ValueError(
            f"the gain {np.asarray(gain, float).tolist()} closes an unstable loop at "
            f"{rate:g} Hz (zero-order hold): spectral radius max|z| = "
            f"{np.max(np.abs(poles)):.6g} >= 1; {advice} (sea design --rate {rate:g})")


def make_sea_loop(gain, stiffness_ratio: float | None = None, *,
                  desired_stiffness: float | None = None, model: str = "identified",
                  rate_hz: float | None = None, speed_limit: float | None = None,
                  params: SeaParameters | None = None, discrete_plant: bool = False,
                  allow_unstable: bool = False) -> Diagram:
    """Build the closed loop of Fig. 2 as a Diagram with named, exported ports.

    A gain whose loop is unstable at ``rate_hz`` (or in continuous time without one)
    is refused (:func:`check_loop_stable`) unless ``allow_unstable``.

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
    allow_unstable : bool
        Build an unstable loop anyway (to show what it does, e.g. the paper's gain).

    Returns
    -------
    Diagram
        Input ``handle_angle`` (rad); outputs ``desired_torque`` (N·m),
        ``interaction_torque`` (N·m), ``torque_error`` (N·m),
        ``commanded_speed`` (rad/s, the controller's output) and
        ``applied_speed`` (rad/s, after the speed limit).

    Examples
    --------
    The paper's printed gain closes an unstable loop (a pole pair at +0.38 ± 77.9j):

    >>> loop = make_sea_loop([7.4, -1779.3], 0.6, allow_unstable=True)
    >>> poles = linearize_loop(loop).poles()
    >>> round(float(poles.real.max()), 3)
    0.385

    Without ``allow_unstable`` it is refused:

    >>> make_sea_loop([7.4, -1779.3], 0.6, rate_hz=2000)
    Traceback (most recent call last):
    ...
    ValueError: the gain [7.4, -1779.3] closes an unstable loop at 2000 Hz ... max|z| = 1.00039 ...
    """
    params = params or SeaParameters()
    kd = resolve_desired_stiffness(stiffness_ratio, desired_stiffness, params)
    if not allow_unstable:
        check_loop_stable(gain, rate_hz, params)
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
        if (pole.real >= margin) if is_hidden else not is_stable([pole], margin=margin):
            return False
    return True


@dataclass(frozen=True)
class ChirpResult:
    """A chirp simulation of the stiffness-rendering loop.

    Time series are sampled every ``sample_time`` s; a run of more than
    :data:`MAX_LOGGED_SAMPLES` samples keeps every ``log_decimation``-th one,
    while the figures (``max_abs_*``, ``sum_sq_error``, ``saturated_time``)
    cover every sample. ``sum_sq_error`` is :math:`\\sum_k e(kT)^2` in (N·m)²,
    the paper's measure. ``omega_d`` is the controller's command,
    ``applied_speed`` the command after the speed limit (what the actuator
    follows): ``max_abs_speed`` is the largest applied speed,
    ``max_abs_commanded_speed`` the largest command, ``saturated_time`` the
    time (s) the command spent beyond the limit.

    ``poles`` are the continuous closed loop's poles, from the AutoDiffXd
    linearization of the diagram built with a continuous controller
    (:func:`linearize_loop`). With a sample rate, ``sampled_poles`` are the
    poles :math:`z` of the sampled-data loop
    (:func:`~hinfblocks.synthesis.models.sea.model.sampled_loop_poles`).
    ``stable`` is the linearized verdict on the loop that was simulated: the
    sampled one when there is a rate; ``continuous_stable`` the verdict on
    ``poles``. ``run_verdict`` is the run's own: ``"diverged"`` when
    :math:`|e|` passed ``divergence_threshold`` (N·m) and the run stopped at
    ``time_reached`` (s), else ``"bounded"`` (``time_reached == duration``).
    """

    time: np.ndarray
    phi_h: np.ndarray
    tau_d: np.ndarray
    tau_h: np.ndarray
    error: np.ndarray
    omega_d: np.ndarray
    applied_speed: np.ndarray
    sample_time: float
    max_abs_error: float
    sum_sq_error: float
    max_abs_speed: float
    max_abs_commanded_speed: float
    saturated_time: float
    poles: np.ndarray
    stable: bool
    continuous_stable: bool
    sampled_poles: np.ndarray | None
    gain: tuple[float, float]
    desired_stiffness: float
    model: str
    rate_hz: float | None
    speed_limit: float | None
    duration: float
    time_reached: float
    run_verdict: str
    divergence_threshold: float
    samples: int
    log_decimation: int

    def summary(self) -> dict:
        """The JSON-ready figures (public keys of ``hinfblocks sea simulate --json``)."""
        return {
            "gain": list(self.gain),
            "desired_stiffness": self.desired_stiffness,
            "model": self.model,
            "rate_hz": self.rate_hz,
            "duration": self.duration,
            "max_abs_error": self.max_abs_error,
            "sum_sq_error": self.sum_sq_error,
            "sample_time": self.sample_time,
            "max_abs_speed": self.max_abs_speed,
            "max_abs_commanded_speed": self.max_abs_commanded_speed,
            "speed_limit": self.speed_limit,
            "saturated_time_s": self.saturated_time,
            "stable": self.stable,
            "poles": [[float(p.real), float(p.imag)] for p in self.poles],
            "continuous_stable": self.continuous_stable,
            "sampled_poles": None if self.sampled_poles is None else
            [[float(z.real), float(z.imag)] for z in self.sampled_poles],
            "run_verdict": self.run_verdict,
            "time_reached": self.time_reached,
            "divergence_threshold": self.divergence_threshold,
            "samples": self.samples,
            "log_decimation": self.log_decimation,
        }


class ChirpLog:
    """The logged signals of a run, drained chunk by chunk: figures over every sample, and
    every ``decimation``-th sample kept; the first sample with :math:`|e|` above
    ``threshold`` (or not finite) ends the run (:attr:`diverged_at`, s)."""

    def __init__(self, names, decimation: int, threshold: float, speed_limit: float | None):
        self.names = tuple(names)
        self.decimation = int(decimation)
        self.threshold = float(threshold)
        self.speed_limit = speed_limit
        self.count = 0
        self.saturated = 0
        self.sum_sq_error = 0.0
        self.max_abs = dict.fromkeys(("torque_error", "commanded_speed", "applied_speed"), 0.0)
        self.diverged_at: float | None = None
        self._times, self._data = [], []

    def add(self, times: np.ndarray, data: np.ndarray) -> bool:
        """Take one chunk (``data``: a row per name); True when the run has diverged."""
        error = data[self.names.index("torque_error")]
        beyond = np.nonzero(~(np.abs(error) <= self.threshold))[0]
        if beyond.size:
            times, data = times[:beyond[0] + 1], data[:, :beyond[0] + 1]
            error = error[:beyond[0] + 1]
            self.diverged_at = float(times[-1])
        for name in self.max_abs:
            row = data[self.names.index(name)]
            if row.size:
                self.max_abs[name] = max(self.max_abs[name], float(np.max(np.abs(row))))
        self.sum_sq_error += float(np.sum(error**2))
        if self.speed_limit is not None:
            command = data[self.names.index("commanded_speed")]
            self.saturated += int(np.count_nonzero(np.abs(command) > self.speed_limit))
        keep = (self.count + np.arange(times.size)) % self.decimation == 0
        self._times.append(times[keep])
        self._data.append(data[:, keep])
        self.count += times.size
        return self.diverged_at is not None

    def series(self) -> tuple[np.ndarray, dict]:
        """The kept sample times and ``{name: samples}``."""
        data = np.hstack(self._data) if self._data else np.zeros((len(self.names), 0))
        time = np.concatenate(self._times) if self._times else np.zeros(0)
        return time, dict(zip(self.names, data, strict=True))


def check_chirp_timing(rate_hz: float | None, duration: float, end_hz: float,
                       integrator: str) -> tuple[float | None, float, float, int]:
    """``(rate, duration, sample_time, samples)`` of a chirp run, or a ValueError.

    The rate (when given) must exceed twice the chirp's end frequency (a
    controller sampling slower cannot see the motion: the design commands
    reject such rates for the band), and duration × rate within
    :data:`MAX_SIMULATED_SAMPLES`.
    """
    rate = check_rate(rate_hz)
    if rate is not None and not rate > 2.0 * end_hz:
        raise ValueError(f"rate_hz {rate:g} Hz must exceed twice the chirp's end frequency "
                         f"{end_hz:g} Hz (Nyquist); give at least {2.0 * end_hz:g} Hz")
    duration = float(duration)
    if not np.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration must be a positive number of seconds; got {duration}")
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {INTEGRATORS}; got {integrator!r}")
    sample_time = 1.0 / (rate if rate is not None else DEFAULT_LOG_RATE_HZ)
    samples = int(np.floor(duration / sample_time * (1.0 + 1e-12))) + 1
    if samples > MAX_SIMULATED_SAMPLES:
        raise ValueError(
            f"duration x rate = {duration:g} s x {1.0 / sample_time:g} Hz is {samples:.3g} "
            f"samples, above the cap of {MAX_SIMULATED_SAMPLES:.3g}; shorten the duration "
            "or lower the rate")
    return rate, duration, sample_time, samples


def divergence_threshold(desired_stiffness: float, amplitude: float, speed_limit: float | None,
                         params: SeaParameters) -> float:
    """The |e| (N·m) beyond which a run counts as diverged: :data:`DIVERGENCE_FACTOR` × a scale.

    With :math:`e = -K_d\\varphi_h - \\tau_h` and :math:`\\tau_h = -K_s\\varphi_h + G_1\\omega`,
    the scale is :math:`(K_s + K_d)|A|` (the error with the actuator idle)
    plus, with a speed limit :math:`L`, :math:`2n\\|G_1\\|_\\infty L`, which
    bounds :math:`|G_1\\omega|` for any :math:`|\\omega| \\le L` (the impulse
    response's L1 norm is at most :math:`2n` times the H∞ norm for :math:`n`
    states): a saturated run stays below the scale, whatever the gain.
    """
    scale = (params.spring_stiffness + desired_stiffness) * abs(amplitude)
    g1 = params.g1()
    if speed_limit is not None and g1.is_stable():
        scale += 2 * g1.n_states * hinf_norm(g1).value * speed_limit
    return DIVERGENCE_FACTOR * scale


def guard_interval(growth_rate: float, sample_time: float) -> int:
    """Samples between two looks of the guard: the fastest mode grows at most :data:`CHUNK_GROWTH`
    times in between (``growth_rate`` in 1/s), and never more than :data:`CHUNK_SAMPLES`."""
    if not growth_rate > 0:
        return CHUNK_SAMPLES
    return int(np.clip(np.log(CHUNK_GROWTH) / (growth_rate * sample_time), 1, CHUNK_SAMPLES))


def _chirp_diagram(gain, kd, model, rate, speed_limit, params, discrete_plant, hand, sample_time):
    builder = DiagramBuilder()
    loop = add_sea_loop(builder, gain, kd, model=model, rate_hz=rate, speed_limit=speed_limit,
                        params=params, discrete_plant=discrete_plant)
    builder.AddNamedSystem("hand", hand)
    for port in loop.handle_angle_inputs:
        builder.Connect(hand.handle_angle_output, port)
    names = ("handle_angle", *LOGGED_SIGNALS)
    stack = builder.AddNamedSystem("logged_signals", Multiplexer([1] * len(names)))
    for i, name in enumerate(names):
        source = hand.handle_angle_output if name == "handle_angle" else loop.outputs[name]
        builder.Connect(source, stack.get_input_port(i))
    logger = builder.AddNamedSystem("log", VectorLogSink(len(names), sample_time))
    builder.Connect(stack.get_output_port(), logger.get_input_port())
    return builder.Build(), logger, names


def _run_guarded(diagram, logger, log: ChirpLog, integrator: str, duration: float,
                 sample_time: float, samples: int, interval: int) -> None:
    """Advance in chunks of ``interval`` samples, draining the logger into ``log`` after each."""
    simulator = Simulator(diagram)
    ResetIntegratorFromFlags(simulator, integrator, sample_time)
    if integrator == "runge_kutta3":
        simulator.get_mutable_integrator().set_target_accuracy(INTEGRATION_ACCURACY)
    simulator.Initialize()
    last = samples - 1
    index = 0
    while True:
        index = min(index + interval, last)
        simulator.AdvanceTo(duration if index == last else index * sample_time)
        sink = logger.FindMutableLog(simulator.get_mutable_context())
        diverged = log.add(sink.sample_times().copy(), sink.data().copy())
        sink.Clear()
        if diverged or index == last:
            return


def _linear_verdicts(gain, kd, model, rate, params):
    """``(continuous linearization, its verdict, sampled poles or None, verdict, growth 1/s)``."""
    linear = linearize_loop(make_sea_loop(gain, desired_stiffness=kd, model=model, rate_hz=None,
                                          params=params, allow_unstable=True))
    continuous_stable = loop_stability(linear)
    if rate is None:
        reachable = np.setdiff1d(linear.poles(), uncontrollable_poles(linear))
        growth = float(np.max(reachable.real)) if reachable.size else 0.0
        return linear, continuous_stable, None, continuous_stable, growth
    sampled = sampled_loop_poles(gain, rate, params)
    radius = float(np.max(np.abs(sampled)))
    return (linear, continuous_stable, sampled, is_stable(sampled, 1.0 / rate),
            float(np.log(radius) * rate))


def simulate_chirp(gain, stiffness_ratio: float | None = None, *,
                   desired_stiffness: float | None = None, model: str = "identified",
                   rate_hz: float | None = 2000.0, duration: float = 10.0,
                   amplitude: float = 1.0, end_hz: float = 5.0,
                   speed_limit: float | None = None,
                   params: SeaParameters | None = None,
                   integrator: str = "runge_kutta3",
                   discrete_plant: bool | None = None,
                   allow_unstable: bool = False) -> ChirpResult:
    """Simulate the hand's chirp (section 4.1) through the closed loop with Drake's Simulator.

    The run ends early when :math:`|e|` passes :func:`divergence_threshold`
    (looking every :func:`guard_interval` samples, sized from the linearized
    loop's fastest growing mode), and a long run keeps every k-th sample
    (:data:`MAX_LOGGED_SAMPLES`): memory stays flat in simulated time.

    Parameters
    ----------
    gain, stiffness_ratio, desired_stiffness, model, rate_hz, speed_limit, params
        As in :func:`make_sea_loop` (default: 2 kHz sampled controller; a rate
        must exceed twice ``end_hz``).
    duration : float
        Simulated time in s (> 0); the chirp sweeps 0 → ``end_hz`` over it;
        duration × rate at most :data:`MAX_SIMULATED_SAMPLES`.
    amplitude : float
        Chirp amplitude in rad.
    end_hz : float
        Final chirp frequency in Hz.
    integrator : {"runge_kutta3", "runge_kutta2"}
        See :data:`INTEGRATORS` (nothing is integrated when ``discrete_plant``
        is set: the hand is an expression of time).
    discrete_plant : bool or None
        Simulate the sampled loop through the exact discretization of the
        identified plant (see :func:`add_sea_loop`): the same samples (to
        ~1e-8 N·m, tested), with nothing to integrate. ``None`` (default)
        chooses it whenever it applies (identified model and a rate).
    allow_unstable : bool
        Simulate a gain whose loop is unstable at ``rate_hz`` (refused otherwise, as
        by :func:`make_sea_loop`); the result's ``stable`` then says so.

    Returns
    -------
    ChirpResult
    """
    params = params or SeaParameters()
    rate, duration, sample_time, samples = check_chirp_timing(rate_hz, duration, end_hz,
                                                              integrator)
    kd = resolve_desired_stiffness(stiffness_ratio, desired_stiffness, params)
    if not allow_unstable:
        check_loop_stable(gain, rate, params)
    if discrete_plant is None:
        discrete_plant = model == "identified" and rate is not None
    hand = HandMotion(amplitude, 0.0, end_hz, duration)
    diagram, logger, names = _chirp_diagram(gain, kd, model, rate, speed_limit, params,
                                            discrete_plant, hand, sample_time)
    linear, continuous_stable, sampled, stable, growth = _linear_verdicts(gain, kd, model, rate,
                                                                          params)
    threshold = divergence_threshold(kd, amplitude, speed_limit, params)
    log = ChirpLog(names, -(-samples // MAX_LOGGED_SAMPLES), threshold, speed_limit)
    _run_guarded(diagram, logger, log, integrator, duration, sample_time, samples,
                 guard_interval(growth, sample_time))
    return _chirp_result(log, sample_time, linear, (continuous_stable, sampled, stable), gain,
                         kd, model, rate, speed_limit, duration)


def _chirp_result(log: ChirpLog, sample_time, linear, verdicts, gain, kd, model, rate,
                  speed_limit, duration) -> ChirpResult:
    continuous_stable, sampled, stable = verdicts
    time, data = log.series()
    return ChirpResult(
        time=time, phi_h=data["handle_angle"], tau_d=data["desired_torque"],
        tau_h=data["interaction_torque"], error=data["torque_error"],
        omega_d=data["commanded_speed"], applied_speed=data["applied_speed"],
        sample_time=sample_time, max_abs_error=log.max_abs["torque_error"],
        sum_sq_error=log.sum_sq_error, max_abs_speed=log.max_abs["applied_speed"],
        max_abs_commanded_speed=log.max_abs["commanded_speed"],
        saturated_time=log.saturated * sample_time,
        poles=linear.poles(), stable=stable, continuous_stable=continuous_stable,
        sampled_poles=sampled,
        gain=tuple(float(k) for k in np.asarray(gain, float).reshape(-1)),
        desired_stiffness=kd, model=model, rate_hz=rate,
        speed_limit=None if speed_limit is None else float(speed_limit), duration=duration,
        time_reached=duration if log.diverged_at is None else log.diverged_at,
        run_verdict=RUN_VERDICTS[0] if log.diverged_at is not None else RUN_VERDICTS[1],
        divergence_threshold=log.threshold, samples=log.count, log_decimation=log.decimation,
    )

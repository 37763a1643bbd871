"""The arm experiment of Yu & Chen (2002), section 4: the arm, the references and a controller.

::

    ┌────────────┐ θ_d  ┌───────┐ y = θ_d − θ ┌────────────┐  τ  ┌──────────────────────┐
    │ references ├─────>│ error ├────────────>│ controller ├────>│ TwoLinkDirectDriveArm│
    └────────────┘      └───┬───┘      ┌─────>│ (LPV / LTI)│     └──┬──────────────┬────┘
                            │ θ        │ r    └────────────┘        │ θ            │ r
                            └──────────┼────────────────────────────┘              │
                                       └───────────────────────────────────────────┘

The loop's own blocks sit in an inner diagram (:func:`build_arm_loop`); the
loggers sit in the outer one (:func:`simulate_arm`). References, the error and
the LTI controller are Drake C++ primitives (``TrajectorySource``,
``MatrixGain``, ``LinearSystem``); the arm and the scheduled controller are the
Python blocks :class:`~hinfblocks.blocks.TwoLinkDirectDriveArm` and
:class:`~hinfblocks.blocks.lft_controller.LftScheduledController`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    LinearSystem,
    LogVectorOutput,
    MatrixGain,
    Multiplexer,
    TrajectorySource,
)
from pydrake.trajectories import PiecewisePolynomial

from ..blocks.arm import TwoLinkDirectDriveArm
from ..blocks.lft_controller import LftScheduledController
from ..synthesis.inputs import is_real_number
from ..synthesis.lpv.scheduled import ScheduledController
from ..synthesis.models.arm.model import ArmParameters
from ..synthesis.systems.lti import StateSpace
from .arm_metrics import JointMetrics, joint_metrics

__all__ = [
    "INTEGRATOR_ACCURACY",
    "MOVE_TIME_RTOL",
    "KNOTS_PER_MOVE",
    "KNOT_MERGE",
    "REFERENCE_KNOT_SPACING",
    "ArmLoop",
    "ArmManoeuvre",
    "ArmRun",
    "arm_joint_metrics",
    "minimum_jerk_manoeuvre",
    "run_logged",
    "simulate_arm",
    "sweep_manoeuvre",
    "workspace_manoeuvre",
]

#: Relative slack on the longest move time (half the joint-1 period): a half period computed
#: from the frequency may round a few ulps below the same number typed as the move time.
MOVE_TIME_RTOL = 1e-12

#: Integrator accuracy (relative, RK3 error control). Between 1e-4 and 1e-6 the
#: paper-manoeuvre metrics agree to 1e-4 relative; 1e-5 runs at ~150x real time.
INTEGRATOR_ACCURACY = 1e-5

#: The loggers record every integration step (no fixed period): a periodic
#: publish is a step boundary for the integrator, and at 1 ms it cut the speed
#: from ~150x to 5x real time. The metrics weight samples by time.
#: Knot spacing of the smooth references' cubic Hermite interpolants, s: with
#: exact slopes the error is below A (ω h)⁴ / 384 ≈ 1e-10 rad for ω ≤ 2 rad/s.
REFERENCE_KNOT_SPACING = 0.01

#: Knots per minimum-jerk move, at least: the Hermite error is below
#: max|θ⁽⁴⁾| h⁴/384 = 360 Δ/T_m⁴ · (T_m/200)⁴/384 ≈ 6e-10 Δ whatever the move time T_m.
KNOTS_PER_MOVE = 200

#: Knots closer than this fraction of the spacing are one knot (a move that ends where the
#: next begins, up to rounding): Drake's interpolants need breaks at least 2.2e-16 s apart.
KNOT_MERGE = 1e-6


@dataclass(frozen=True)
class ArmManoeuvre:
    """Joint references and the initial state of an arm experiment.

    .. math::

        \\theta_{1d}(t) = o_1 + A_1 \\operatorname{sgn}\\sin(2\\pi f_1 t), \\qquad
        \\theta_{2d}(t) = o_2 + A_2 \\sin(2\\pi f_2 t)
                         + \\tfrac{S}{2}\\,(1 - \\cos(2\\pi t / T)).

    With a move time :math:`T_m > 0` each jump of joint 1 becomes a minimum-jerk move of
    that duration from the level before (the initial angle for the first move),

    .. math::

        \\theta_{1d} = a + (b - a)\\,(10 s^3 - 15 s^4 + 6 s^5), \\qquad
        s = \\min(1, (t - t_k) / T_m),

    which is smooth (continuous acceleration) and peaks at
    :math:`\\ddot\\theta_{1d} = 5.77\\,(b - a) / T_m^2`.

    Defaults: the paper's manoeuvre, joint 1 a 0.125 Hz square wave, joint 2
    :math:`0.5 + 0.5\\sin(0.25\\pi t)`. The paper prints no amplitude for the
    square wave; we take :math:`0.5 \\pm 0.5` rad in phase with joint 2, which
    keeps :math:`r = \\cos(\\theta_2 - \\theta_1)` in about [0.88, 1].
    :func:`sweep_manoeuvre` adds the slow sweep :math:`S = \\pi` that carries r
    across [-1, 1].

    Attributes
    ----------
    name : str
    joint1_offset, joint1_amplitude : float
        :math:`o_1, A_1` in rad.
    joint1_frequency_hz : float
        :math:`f_1` in Hz.
    joint2_offset, joint2_amplitude : float
        :math:`o_2, A_2` in rad.
    joint2_frequency_hz : float
        :math:`f_2` in Hz.
    joint2_sweep : float
        :math:`S` in rad.
    duration : float
        :math:`T` in s.
    joint1_move_time : float
        :math:`T_m` in s: 0 for the paper's steps, else at most the half period
        :math:`1/(2 f_1)`.
    initial_state : tuple of 4 floats
        :math:`(\\theta_1, \\theta_2, \\dot\\theta_1, \\dot\\theta_2)` at t = 0 in rad, rad/s.
    """

    name: str = "paper"
    joint1_offset: float = 0.5
    joint1_amplitude: float = 0.5
    joint1_frequency_hz: float = 0.125
    joint2_offset: float = 0.5
    joint2_amplitude: float = 0.5
    joint2_frequency_hz: float = 0.125
    joint2_sweep: float = 0.0
    duration: float = 16.0
    initial_state: tuple = (0.5, 0.5, 0.0, 0.0)
    joint1_move_time: float = 0.0

    def __post_init__(self):
        values = [self.joint1_offset, self.joint1_amplitude, self.joint1_frequency_hz,
                  self.joint2_offset, self.joint2_amplitude, self.joint2_frequency_hz,
                  self.joint2_sweep, self.duration]
        if not np.all(np.isfinite(values)):
            raise ValueError(f"manoeuvre {self.name!r}: all amplitudes, offsets and times must be "
                             f"finite; got {values}")
        if self.duration <= 0 or self.joint1_frequency_hz <= 0 or self.joint2_frequency_hz < 0:
            raise ValueError(
                f"manoeuvre {self.name!r}: duration and joint-1 frequency must be positive and "
                f"joint-2 frequency non-negative; got duration {self.duration} s, "
                f"f1 {self.joint1_frequency_hz} Hz, f2 {self.joint2_frequency_hz} Hz")
        half = 0.5 / self.joint1_frequency_hz
        move = self.joint1_move_time
        if not is_real_number(move):
            raise TypeError(f"manoeuvre {self.name!r}: joint1_move_time must be a number of "
                            f"seconds; got {move!r}")
        if not (np.isfinite(move) and 0 <= move <= half * (1 + MOVE_TIME_RTOL)):
            raise ValueError(f"manoeuvre {self.name!r}: joint1_move_time must be in [0, {half:g}] "
                             f"s (half the joint-1 period); got {move}")
        object.__setattr__(self, "joint1_move_time", float(min(move, half)))
        state = np.asarray(self.initial_state, dtype=float).ravel()
        if state.size != 4 or not np.all(np.isfinite(state)):
            raise ValueError(f"initial_state must be 4 finite numbers (θ1, θ2, θ1', θ2'); "
                             f"got {self.initial_state}")
        object.__setattr__(self, "initial_state", tuple(state.tolist()))

    def _half_periods(self, t) -> np.ndarray:
        """How many half periods of joint 1's wave have begun by ``t``: the one index that fixes
        both the level and the move under way, so they cannot disagree at a switch."""
        return np.floor(2.0 * self.joint1_frequency_hz * np.asarray(t, dtype=float))

    def _level_of(self, k) -> np.ndarray:
        """The square wave's level in half period ``k`` (rad): high in the even ones."""
        return self.joint1_offset + self.joint1_amplitude * np.where(np.mod(k, 2) == 0, 1.0, -1.0)

    def _level(self, t) -> np.ndarray:
        """The square wave's level at ``t`` (rad)."""
        return self._level_of(self._half_periods(t))

    def _move(self, t):
        """``(a, b - a, s)`` of the minimum-jerk move under way at ``t``: the level before, the
        step and the normalized time (``s = 1`` once the move is over)."""
        t = np.asarray(t, dtype=float)
        k = self._half_periods(t)
        before = np.where(k > 0, self._level_of(k - 1), self.initial_state[0])
        start = k * (0.5 / self.joint1_frequency_hz)
        s = np.clip((t - start) / self.joint1_move_time, 0.0, 1.0)
        return before, self._level_of(k) - before, s

    def joint1(self, t) -> np.ndarray:
        """:math:`\\theta_{1d}(t)` (rad); with steps, at a switching instant the new value."""
        if self.joint1_move_time == 0:
            return self._level(t)
        before, step, s = self._move(t)
        return before + step * s**3 * (10 - 15 * s + 6 * s**2)

    def reference_state(self, t: float) -> tuple:
        """:math:`(\\theta_d, \\dot\\theta_d)` at ``t`` (rad, rad/s): a state on the
        references (joint 1 at its level before the first move when ``t = 0``)."""
        values = [self.joint1(t), self.joint2(t), self.joint1_rate(t), self.joint2_rate(t)]
        return tuple(float(v) for v in values)

    def joint1_rate(self, t) -> np.ndarray:
        """:math:`\\dot\\theta_{1d}(t)` (rad/s; 0 between the steps of the paper's wave)."""
        if self.joint1_move_time == 0:
            return np.zeros_like(np.asarray(t, dtype=float))
        _, step, s = self._move(t)
        return step * 30 * s**2 * (1 - s) ** 2 / self.joint1_move_time

    def joint2(self, t) -> np.ndarray:
        """:math:`\\theta_{2d}(t)` (rad)."""
        t = np.asarray(t, dtype=float)
        return (self.joint2_offset
                + self.joint2_amplitude * np.sin(2 * np.pi * self.joint2_frequency_hz * t)
                + 0.5 * self.joint2_sweep * (1 - np.cos(2 * np.pi * t / self.duration)))

    def joint2_rate(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        w2, ws = 2 * np.pi * self.joint2_frequency_hz, 2 * np.pi / self.duration
        return (self.joint2_amplitude * w2 * np.cos(w2 * t)
                + 0.5 * self.joint2_sweep * ws * np.sin(ws * t))

    def switch_times(self) -> np.ndarray:
        """Instants where :math:`\\theta_{1d}` jumps, in (0, duration)."""
        half = 0.5 / self.joint1_frequency_hz
        return np.arange(half, self.duration - 1e-12, half)

    def trajectory(self) -> PiecewisePolynomial:
        """Both references as one piecewise-cubic trajectory (steps exact at the switches;
        with minimum-jerk moves one Hermite interpolant with exact slopes)."""
        if self.joint1_move_time > 0:
            spacing = min(REFERENCE_KNOT_SPACING, self.joint1_move_time / KNOTS_PER_MOVE)
            count = max(2, int(np.ceil(self.duration / spacing)) + 1)
            starts = np.concatenate([[0.0], self.switch_times()])
            ends = starts + self.joint1_move_time  # the jerk jumps here: knots, not mid-cubic
            edges = np.unique(np.concatenate([starts, ends[ends < self.duration]]))
            edges = edges[np.concatenate([[True], np.diff(edges) > KNOT_MERGE * spacing])]
            grid = np.linspace(0.0, self.duration, count)
            apart = np.min(np.abs(grid[:, None] - edges[None, :]), axis=1) > KNOT_MERGE * spacing
            t = np.union1d(grid[apart], edges)
            return PiecewisePolynomial.CubicHermite(
                t, np.vstack([self.joint1(t), self.joint2(t)]),
                np.vstack([self.joint1_rate(t), self.joint2_rate(t)]))
        edges = np.concatenate([[0.0], self.switch_times(), [self.duration]])
        pieces = None
        for start, end in zip(edges[:-1], edges[1:], strict=True):
            count = max(2, int(np.ceil((end - start) / REFERENCE_KNOT_SPACING)) + 1)
            t = np.linspace(start, end, count)
            mid = 0.5 * (start + end)
            values = np.vstack([np.full_like(t, float(self.joint1(mid))), self.joint2(t)])
            slopes = np.vstack([np.zeros_like(t), self.joint2_rate(t)])
            piece = PiecewisePolynomial.CubicHermite(t, values, slopes)
            if pieces is None:
                pieces = piece
            else:
                pieces.ConcatenateInTime(piece)
        return pieces


def sweep_manoeuvre(duration: float = 16.0) -> ArmManoeuvre:
    """A manoeuvre that sweeps r = cos(θ₂ − θ₁) across [-1, 1] and back.

    Joint 1: a 0.125 Hz square wave of ±0.25 rad about 0; joint 2: the slow
    sweep :math:`\\tfrac{\\pi}{2}(1 - \\cos(2\\pi t/T))` (0 → π → 0 rad) plus the
    paper's 0.5 sin(0.25πt), so :math:`\\theta_2 - \\theta_1` runs over about
    [-0.75, π + 0.75] rad.
    """
    return ArmManoeuvre(name="sweep", joint1_offset=0.0, joint1_amplitude=0.25,
                        joint2_offset=0.0, joint2_amplitude=0.5, joint2_sweep=np.pi,
                        duration=duration, initial_state=(0.0, 0.0, 0.0, 0.0))


def workspace_manoeuvre(duration: float = 16.0, move_time: float = 2.0) -> ArmManoeuvre:
    """A manoeuvre through a vertical arm's workspace: minimum-jerk moves of the shoulder
    between ±1.2 rad (±69° about the horizontal) and the elbow swept through its folded pose.

    In absolute angles: joint 1 a 0.125 Hz square wave of ±1.2 rad about 0 with each step a
    ``move_time`` s minimum-jerk move (2.4 rad in 2 s: peak 3.5 rad/s²); joint 2 the sweep
    :math:`\\tfrac{\\pi}{2}(1 - \\cos(2\\pi t/T))` plus :math:`0.5\\sin(0.25\\pi t)`, so the
    elbow angle :math:`q_2 = \\theta_2 - \\theta_1` runs over [-0.36, π + 1.25] rad and
    :math:`r = \\cos q_2` across [-1, 1] (through the fully folded pose: the URDF has no
    collision geometry, as for links offset along the joint axis). Starts on the references.
    """
    manoeuvre = ArmManoeuvre(name="workspace", joint1_offset=0.0, joint1_amplitude=1.2,
                             joint2_offset=0.0, joint2_amplitude=0.5, joint2_sweep=np.pi,
                             duration=duration, initial_state=(0.0, 0.0, 0.0, 0.0),
                             joint1_move_time=move_time)
    return dataclasses.replace(manoeuvre, initial_state=manoeuvre.reference_state(0.0))


def minimum_jerk_manoeuvre(manoeuvre: ArmManoeuvre, move_time: float = 2.0) -> ArmManoeuvre:
    """``manoeuvre`` with each joint-1 step made a minimum-jerk move of ``move_time`` s
    (named ``"<name>-smooth"``); e.g. the paper's 1 rad steps as 1 rad moves in 2 s. The arm
    starts on the references: at their angles and rates at t = 0 (joint 2's sine starts at
    :math:`A_2 \\cdot 2\\pi f_2` rad/s), so no controller begins with an error to remove.

    >>> smooth = minimum_jerk_manoeuvre(ArmManoeuvre())
    >>> smooth.name, float(smooth.joint1(4.0)), float(smooth.joint1(5.0)), float(smooth.joint1(6.0))
    ('paper-smooth', 1.0, 0.5, 0.0)
    """
    smooth = dataclasses.replace(manoeuvre, name=f"{manoeuvre.name}-smooth",
                                 joint1_move_time=move_time)
    return dataclasses.replace(smooth, initial_state=smooth.reference_state(0.0))


def _controller_system(controller):
    if isinstance(controller, ScheduledController):
        return LftScheduledController(controller), True
    if isinstance(controller, StateSpace):
        return LinearSystem(controller.A, controller.B, controller.C, controller.D), False
    raise TypeError("controller must be a ScheduledController (LPV) or a StateSpace (LTI); "
                    f"got {type(controller).__name__}")


class ArmLoop(Diagram):
    """The closed loop: references, error, controller and arm.

    .. pydrake_system::

        name: ArmLoop
        output_ports:
        - reference_angles
        - joint_angles
        - joint_torques
        - scheduling_parameter

    Ports (all out): ``reference_angles`` :math:`\\theta_d` (rad),
    ``joint_angles`` θ (rad), ``joint_torques`` τ (N·m), ``scheduling_parameter``
    r (dimensionless).

    Parameters
    ----------
    controller : ScheduledController or StateSpace
        The LPV controller :math:`u = F_l(K, r)\\, y` (fed r from the arm's
        state), or an LTI controller from y to u (r not used).
    manoeuvre : ArmManoeuvre
    params : ArmParameters, optional
        The arm simulated (default: the paper's).
    """

    def __init__(self, controller, manoeuvre: ArmManoeuvre = ArmManoeuvre(),
                 params: ArmParameters | None = None):
        super().__init__()
        params = ArmParameters() if params is None else params
        self.manoeuvre = manoeuvre
        builder = DiagramBuilder()
        arm = builder.AddNamedSystem("arm", TwoLinkDirectDriveArm(params.a, params.b, params.c))
        reference = builder.AddNamedSystem("references", TrajectorySource(manoeuvre.trajectory()))
        stack = builder.AddNamedSystem("stack", Multiplexer([2, 2]))
        error = builder.AddNamedSystem("error", MatrixGain(np.hstack([np.eye(2), -np.eye(2)])))
        law, scheduled = _controller_system(controller)
        law = builder.AddNamedSystem("controller", law)
        builder.Connect(reference.get_output_port(), stack.get_input_port(0))
        builder.Connect(arm.GetOutputPort("joint_angles"), stack.get_input_port(1))
        builder.Connect(stack.get_output_port(), error.get_input_port())
        if scheduled:
            builder.Connect(error.get_output_port(), law.GetInputPort("y"))
            builder.Connect(arm.GetOutputPort("scheduling_parameter"),
                            law.GetInputPort("scheduling_parameter"))
            torque = law.GetOutputPort("u")
        else:
            builder.Connect(error.get_output_port(), law.get_input_port())
            torque = law.get_output_port()
        builder.Connect(torque, arm.GetInputPort("joint_torques"))
        builder.ExportOutput(reference.get_output_port(), "reference_angles")
        builder.ExportOutput(arm.GetOutputPort("joint_angles"), "joint_angles")
        builder.ExportOutput(torque, "joint_torques")
        builder.ExportOutput(arm.GetOutputPort("scheduling_parameter"), "scheduling_parameter")
        builder.BuildInto(self)
        self.set_name("arm_loop")
        self.arm = arm
        self.reference_angles_output = self.GetOutputPort("reference_angles")
        self.joint_angles_output = self.GetOutputPort("joint_angles")
        self.joint_torques_output = self.GetOutputPort("joint_torques")
        self.scheduling_parameter_output = self.GetOutputPort("scheduling_parameter")


@dataclass(frozen=True)
class ArmRun:
    """Result of :func:`simulate_arm`.

    Attributes
    ----------
    manoeuvre : ArmManoeuvre
    controller_kind : str
        ``"lpv"`` or ``"lti"``.
    time : ndarray
        Log instants, s.
    reference, angles, torques : ndarray, shape (N, 2)
        :math:`\\theta_d` (rad), θ (rad), τ (N·m).
    r : ndarray, shape (N,)
        The scheduling parameter.
    joints : tuple of JointMetrics
    wall_time_s : float
        Wall time of ``AdvanceTo`` (s).
    """

    manoeuvre: ArmManoeuvre
    controller_kind: str
    time: np.ndarray = field(repr=False)
    reference: np.ndarray = field(repr=False)
    angles: np.ndarray = field(repr=False)
    torques: np.ndarray = field(repr=False)
    r: np.ndarray = field(repr=False)
    joints: tuple[JointMetrics, ...] = ()
    wall_time_s: float = 0.0

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall second."""
        return self.manoeuvre.duration / self.wall_time_s

    def to_dict(self) -> dict:
        return {"manoeuvre": self.manoeuvre.name, "controller": self.controller_kind,
                "duration_s": self.manoeuvre.duration,
                "initial_state": list(self.manoeuvre.initial_state),
                "r_range": [float(self.r.min()), float(self.r.max())],
                "joints": [j.to_dict() for j in self.joints],
                "wall_time_s": self.wall_time_s, "realtime_factor": self.realtime_factor}


def run_logged(loop: Diagram, ports, duration: float, accuracy: float, set_state
               ) -> tuple[np.ndarray, dict, float]:
    """Simulate ``loop`` for ``duration`` s (RK3 at ``accuracy``), every integration step of
    its output ``ports`` logged; ``set_state(root_context)`` sets the initial state.

    Returns ``(t, {port: samples × size}, wall time of AdvanceTo in s)``; the loggers record
    at the same steps, so one ``t`` serves every port.
    """
    builder = DiagramBuilder()
    builder.AddNamedSystem("loop", loop)
    logs = {name: LogVectorOutput(loop.GetOutputPort(name), builder) for name in ports}
    simulator = Simulator(builder.Build())
    context = simulator.get_mutable_context()
    set_state(context)
    simulator.get_mutable_integrator().set_target_accuracy(accuracy)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    wall = time.perf_counter() - start
    data = {name: log.FindLog(context) for name, log in logs.items()}
    return (data[ports[0]].sample_times(), {name: d.data().T for name, d in data.items()},
            wall)


def arm_joint_metrics(t, reference, angles, torques, manoeuvre: ArmManoeuvre) -> tuple:
    """The two joints' :class:`JointMetrics`: joint 1 measured at the manoeuvre's switches,
    joint 2 without steps."""
    return (joint_metrics(t, reference[:, 0], angles[:, 0], torques[:, 0],
                          manoeuvre.switch_times()),
            joint_metrics(t, reference[:, 1], angles[:, 1], torques[:, 1], None))


def simulate_arm(controller, manoeuvre: ArmManoeuvre = ArmManoeuvre(),
                 params: ArmParameters | None = None,
                 accuracy: float = INTEGRATOR_ACCURACY) -> ArmRun:
    """Run the experiment with Drake's Simulator (RK3, error-controlled) and measure it."""
    loop = ArmLoop(controller, manoeuvre, params)

    def set_state(context):
        loop.arm.GetMyMutableContextFromRoot(context).SetContinuousState(
            np.asarray(manoeuvre.initial_state))

    t, series, wall = run_logged(loop, ("joint_angles", "reference_angles", "joint_torques",
                                        "scheduling_parameter"),
                                 manoeuvre.duration, accuracy, set_state)
    reference, angles = series["reference_angles"], series["joint_angles"]
    torques, r = series["joint_torques"], series["scheduling_parameter"].ravel()
    joints = arm_joint_metrics(t, reference, angles, torques, manoeuvre)
    kind = "lpv" if isinstance(controller, ScheduledController) else "lti"
    return ArmRun(manoeuvre, kind, t, reference, angles, torques, r, joints, wall)

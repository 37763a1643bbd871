"""Sources for the test motions."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Sine, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

__all__ = ["HandMotion", "chirp_phase"]


def chirp_phase(t, start_hz: float, end_hz: float, duration: float):
    """Phase (rad) of a linear chirp from ``start_hz`` to ``end_hz`` Hz over ``duration`` s."""
    return 2.0 * np.pi * (start_hz * t + (end_hz - start_hz) * t * t / (2.0 * duration))


class HandMotion(Diagram):
    r"""The hand's test motion of section 4.1: a linear chirp of the handle angle.

    .. math::

        \varphi_h(t) = A \sin\!\Big(2\pi\big(f_0 t + \tfrac{f_1 - f_0}{2T} t^2\big)\Big),
        \qquad 0 \le t \le T,

    whose instantaneous frequency rises linearly from :math:`f_0` to
    :math:`f_1` over :math:`T` seconds (paper: 1 rad, 0 → 5 Hz, 10 s).

    Realized with Drake's C++ primitives: a ``TrajectorySource`` of the phase
    (one quadratic segment, exact: the cubic Hermite interpolant of a
    quadratic's values and slopes is that quadratic) into a ``Sine`` driven
    by its input. No state (a loop with a discrete plant has nothing to
    integrate) and constant memory whatever the duration (interpolating the
    chirp itself would need a knot every ~0.4 ms at 5 Hz, about 0.8 kB each).

    .. pydrake_system::

        name: HandMotion
        output_ports:
        - handle_angle

    Parameters
    ----------
    amplitude : float
        :math:`A` in rad.
    start_hz, end_hz : float
        :math:`f_0, f_1` in Hz, ``0 <= start_hz``, ``0 < end_hz``.
    duration : float
        :math:`T` in s (> 0): the motion is defined on ``[0, duration]``.
    """

    def __init__(self, amplitude: float = 1.0, start_hz: float = 0.0, end_hz: float = 5.0,
                 duration: float = 10.0):
        super().__init__()
        for name, value in (("amplitude", amplitude), ("start_hz", start_hz),
                            ("end_hz", end_hz), ("duration", duration)):
            if not np.isfinite(value):
                raise ValueError(f"{name} must be finite; got {value}")
        if duration <= 0:
            raise ValueError(f"duration must be positive (s); got {duration}")
        if start_hz < 0 or end_hz <= 0:
            raise ValueError(f"start_hz must be >= 0 and end_hz > 0; got {start_hz}, {end_hz}")
        self.amplitude, self.start_hz, self.end_hz, self.duration = (
            float(amplitude), float(start_hz), float(end_hz), float(duration))
        ends = np.array([0.0, self.duration])
        phase = PiecewisePolynomial.CubicHermite(
            ends, chirp_phase(ends, self.start_hz, self.end_hz, self.duration).reshape(1, -1),
            (2.0 * np.pi * self.frequency_hz(ends)).reshape(1, -1))
        builder = DiagramBuilder()
        source = builder.AddNamedSystem("chirp_phase", TrajectorySource(phase))
        sine = builder.AddNamedSystem(
            "chirp", Sine(self.amplitude, 1.0, 0.0, 1, is_time_based=False))
        builder.Connect(source.get_output_port(), sine.get_input_port())
        builder.ExportOutput(sine.get_output_port(0), "handle_angle")
        builder.BuildInto(self)
        self.set_name("hand_motion")
        self.handle_angle_output = self.GetOutputPort("handle_angle")

    def frequency_hz(self, t):
        """Instantaneous frequency (Hz) at time ``t``."""
        return self.start_hz + (self.end_hz - self.start_hz) * np.asarray(t, float) / self.duration

    def value(self, t):
        r""":math:`\varphi_h(t)` (rad) in NumPy, for references computed outside Drake."""
        return self.amplitude * np.sin(chirp_phase(np.asarray(t, float), self.start_hz,
                                                   self.end_hz, self.duration))

    def rate(self, t):
        r""":math:`\dot\varphi_h(t)` (rad/s)."""
        phase = chirp_phase(np.asarray(t, float), self.start_hz, self.end_hz, self.duration)
        return self.amplitude * np.cos(phase) * 2.0 * np.pi * self.frequency_hz(t)

"""Sources for the test motions."""

from __future__ import annotations

import numpy as np
from pydrake.symbolic import Variable, sin
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import SymbolicVectorSystem


def chirp_phase(t, start_hz: float, end_hz: float, duration: float):
    """Phase (rad) of a linear chirp from ``start_hz`` to ``end_hz`` Hz over ``duration`` s."""
    return 2.0 * np.pi * (start_hz * t + (end_hz - start_hz) * t * t / (2.0 * duration))


class HandMotion(Diagram):
    """The hand's test motion of section 4.1: a linear chirp of the handle angle.

    .. math::

        \\varphi_h(t) = A \\sin\\!\\Big(2\\pi\\big(f_0 t + \\tfrac{f_1 - f_0}{2T} t^2\\big)\\Big),

    whose instantaneous frequency rises linearly from :math:`f_0` to
    :math:`f_1` over :math:`T` seconds (paper: 1 rad, 0 → 5 Hz, 10 s). Built on
    Drake's ``SymbolicVectorSystem``, so the sine is evaluated in C++; its one
    state is the phase (rad), whose rate :math:`2\\pi f(t)` is linear in time, so
    the integrator reproduces it exactly (up to rounding).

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
        :math:`T` in s (> 0); past it the chirp keeps sweeping.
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
        t, phase = Variable("t"), Variable("phase")
        frequency_hz = self.start_hz + (self.end_hz - self.start_hz) * t / self.duration
        builder = DiagramBuilder()
        source = builder.AddNamedSystem("chirp", SymbolicVectorSystem(
            time=t, state=[phase], dynamics=[2.0 * np.pi * frequency_hz],
            output=[self.amplitude * sin(phase)]))
        builder.ExportOutput(source.get_output_port(), "handle_angle")
        builder.BuildInto(self)
        self.set_name("hand_motion")
        self.handle_angle_output = self.GetOutputPort("handle_angle")

    def value(self, t):
        """:math:`\\varphi_h(t)` in NumPy, for references computed outside Drake."""
        return self.amplitude * np.sin(chirp_phase(np.asarray(t, float), self.start_hz,
                                                   self.end_hz, self.duration))

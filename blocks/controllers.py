"""Output-feedback controller blocks for the SEA loop."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import MatrixGain, Multiplexer, ZeroOrderHold

from ..synthesis.models.sea.model import check_gain

__all__ = ["StaticOutputFeedback", "check_rate"]


def check_rate(rate_hz: float | None) -> float | None:
    """Validate a sample rate in Hz (``None`` means continuous time)."""
    if rate_hz is None:
        return None
    rate = float(rate_hz)
    if not np.isfinite(rate) or rate <= 0:
        raise ValueError(f"rate_hz must be a positive sample rate in Hz or None; got {rate_hz}")
    return rate


class StaticOutputFeedback(Diagram):
    """Static output feedback :math:`u = K y` on :math:`y = [\\tau_h, e]` (eq. 9).

    .. math::

        \\omega_d = K_1 \\tau_h + K_2 e

    Continuous when ``rate_hz`` is ``None``; otherwise the measurement is
    sampled every :math:`T = 1/\\text{rate}` s and the command held between
    samples (a zero-order hold, as a controller running at that rate does).

    .. pydrake_system::

        name: StaticOutputFeedback
        input_ports:
        - interaction_torque
        - torque_error
        output_ports:
        - commanded_speed

    Ports: ``interaction_torque`` :math:`\\tau_h` (N·m) and ``torque_error``
    :math:`e` (N·m) in; ``commanded_speed`` :math:`\\omega_d` (rad/s) out.

    Parameters
    ----------
    gain : array_like, shape (2,)
        :math:`[K_1, K_2]` in (rad/s)/(N·m).
    rate_hz : float or None
        Controller sample rate in Hz (the experiment ran at 2 kHz).

    Examples
    --------
    >>> controller = StaticOutputFeedback([2.0, -3.0])
    >>> context = controller.CreateDefaultContext()
    >>> controller.interaction_torque_input.FixValue(context, [1.0])  # doctest: +ELLIPSIS
    <...>
    >>> controller.torque_error_input.FixValue(context, [0.5])  # doctest: +ELLIPSIS
    <...>
    >>> float(controller.commanded_speed_output.Eval(context)[0])  # 2·1 - 3·0.5
    0.5
    """

    def __init__(self, gain, rate_hz: float | None = None):
        super().__init__()
        self.gain = check_gain(gain)
        self.rate_hz = check_rate(rate_hz)
        builder = DiagramBuilder()
        mux = builder.AddNamedSystem("measurement", Multiplexer([1, 1]))
        law = builder.AddNamedSystem("gain", MatrixGain(self.gain.reshape(1, 2)))
        if self.rate_hz is None:
            builder.Connect(mux.get_output_port(), law.get_input_port())
        else:
            hold = builder.AddNamedSystem("sample_and_hold", ZeroOrderHold(1.0 / self.rate_hz, 2))
            builder.Connect(mux.get_output_port(), hold.get_input_port())
            builder.Connect(hold.get_output_port(), law.get_input_port())
        builder.ExportInput(mux.get_input_port(0), "interaction_torque")
        builder.ExportInput(mux.get_input_port(1), "torque_error")
        builder.ExportOutput(law.get_output_port(), "commanded_speed")
        builder.BuildInto(self)
        self.set_name("static_output_feedback")
        self.interaction_torque_input = self.GetInputPort("interaction_torque")
        self.torque_error_input = self.GetInputPort("torque_error")
        self.commanded_speed_output = self.GetOutputPort("commanded_speed")

"""Output-feedback controller blocks: any static gain, any designed LTI controller.

:class:`StaticOutputFeedback` is :math:`u = K y` for any :math:`n_u \\times n_y` gain (by
default on the SEA's ports), :class:`LtiController` any LTI controller
:math:`u = K(\\lambda) y` (a :class:`~hinfblocks.synthesis.systems.lti.StateSpace`, a
designed :class:`~hinfblocks.synthesis.results.Design` or a python-control, SciPy or Drake
system), continuous, discrete at the controller's ``dt``, or a continuous one sampled at a
given rate. Both are Diagrams of Drake C++ primitives (Multiplexer, ZeroOrderHold,
MatrixGain or LinearSystem, Demultiplexer) and convert to AutoDiffXd and symbolic.

Ports are named by the caller, in SI units of the caller's choosing. A port list is either
one name (one vector port carrying the whole signal), or a sequence whose entries are a
name (a scalar port) or a ``(name, size)`` pair (a vector port); the ports are
concatenated in order into :math:`y` (inputs) and split in order from :math:`u` (outputs).
Each port is also an attribute ``<name>_input`` / ``<name>_output`` of the block.

A sampled controller (period :math:`T`) samples its inputs every :math:`T` s and holds its
outputs between samples:

.. math::

    x_{k+1} = A_d x_k + B_d y(kT), \\qquad u(t) = C_d x_k + D_d y(kT) \\quad
    (kT \\le t < (k+1)T),

with :math:`x_0 = 0` (a ZeroOrderHold feeding a discrete LinearSystem of the same period,
whose updates see the hold's previous sample: together exactly this recursion).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Demultiplexer,
    LinearSystem,
    MatrixGain,
    Multiplexer,
    ZeroOrderHold,
)

from ..synthesis.systems.lti import StateSpace, real_array, zoh_discretization

__all__ = ["LtiController", "SEA_CONTROLLER_PORTS", "SAMPLE_TIME_RTOL", "StaticOutputFeedback",
           "check_rate", "is_design"]

#: The SEA loop's ports of :class:`StaticOutputFeedback` (its defaults): measured
#: ``interaction_torque`` τ_h and ``torque_error`` e (N·m) in, ``commanded_speed`` ω_d
#: (rad/s) out.
SEA_CONTROLLER_PORTS = (("interaction_torque", "torque_error"), ("commanded_speed",))

#: A discrete controller's ``dt`` and a ``rate_hz`` given beside it must agree to this
#: relative tolerance (a rate printed to 12 significant digits).
SAMPLE_TIME_RTOL = 1e-12


def check_rate(rate_hz: float | None) -> float | None:
    """Validate a sample rate in Hz (``None`` means continuous time)."""
    if rate_hz is None:
        return None
    rate = float(rate_hz)
    if not np.isfinite(rate) or rate <= 0:
        raise ValueError(f"rate_hz must be a positive sample rate in Hz or None; got {rate_hz}")
    return rate


def _port_group(entry, what: str) -> tuple[str, int]:
    if isinstance(entry, str):
        return entry, 1
    if (isinstance(entry, tuple) and len(entry) == 2 and isinstance(entry[0], str)
            and isinstance(entry[1], (int, np.integer)) and not isinstance(entry[1], bool)):
        return entry[0], int(entry[1])
    raise TypeError(f"each {what} port must be a name (a scalar port) or a (name, size) pair; "
                    f"got {entry!r}")


def _check_port_names(groups, what: str) -> None:
    """At least one port, with distinct non-empty names (a ValueError naming them)."""
    names = [name for name, _ in groups]
    if not groups or len(set(names)) != len(names) or not all(names):
        raise ValueError(f"{what} ports need distinct non-empty names; got {names}")


def _port_groups(spec, total: int, what: str) -> tuple[tuple[str, int], ...]:
    """``(name, size)`` of each port from a port list (module docstring), sizes summing to
    ``total``."""
    if isinstance(spec, str):
        groups = ((spec, total),)
    elif isinstance(spec, Sequence):
        groups = tuple(_port_group(entry, what) for entry in spec)
    else:
        raise TypeError(f"{what} ports must be a name or a sequence of names / (name, size) "
                        f"pairs; got {type(spec).__name__}")
    _check_port_names(groups, what)
    if any(size < 1 for _, size in groups) or sum(size for _, size in groups) != total:
        raise ValueError(f"{what} ports {list(groups)} must have positive sizes summing to "
                         f"the controller's {total} {what}s")
    return groups


def _build(diagram: Diagram, law, inputs, outputs, period: float | None, name: str):
    """Wire ``ports -> [hold] -> law -> ports`` into ``diagram`` and keep the port handles."""
    builder = DiagramBuilder()
    law = builder.AddNamedSystem("gain" if isinstance(law, MatrixGain) else "law", law)
    entry = law.get_input_port()
    if period is not None:
        size = sum(s for _, s in inputs)
        hold = builder.AddNamedSystem("sample_and_hold", ZeroOrderHold(period, size))
        builder.Connect(hold.get_output_port(), entry)
        entry = hold.get_input_port()
    if len(inputs) > 1:
        mux = builder.AddNamedSystem("measurement", Multiplexer([s for _, s in inputs]))
        builder.Connect(mux.get_output_port(), entry)
        for i, (port, _) in enumerate(inputs):
            builder.ExportInput(mux.get_input_port(i), port)
    else:
        builder.ExportInput(entry, inputs[0][0])
    if len(outputs) > 1:
        demux = builder.AddNamedSystem("command", Demultiplexer([s for _, s in outputs]))
        builder.Connect(law.get_output_port(), demux.get_input_port())
        for i, (port, _) in enumerate(outputs):
            builder.ExportOutput(demux.get_output_port(i), port)
    else:
        builder.ExportOutput(law.get_output_port(), outputs[0][0])
    builder.BuildInto(diagram)
    diagram.set_name(name)
    for port, _ in inputs:
        setattr(diagram, f"{port}_input", diagram.GetInputPort(port))
    for port, _ in outputs:
        setattr(diagram, f"{port}_output", diagram.GetOutputPort(port))


def is_design(value) -> bool:
    """Whether ``value`` is a designed result (a
    :class:`~hinfblocks.synthesis.results.Design`: it has ``controller_system()``).

    Recognized by that method, so that a block does not import the synthesis results (and
    with them the solvers) to build a simulation.
    """
    return callable(getattr(value, "controller_system", None))


def _gain_array(gain) -> np.ndarray:
    """``gain`` as a float array, or a ``TypeError`` naming what was expected."""
    if is_design(gain):
        raise TypeError("gain must be a matrix of real numbers (n_u x n_y); got "
                        f"{type(gain).__name__} (a design's gain: design.gain)")
    return real_array(gain, "gain")


def _gain_matrix(K: np.ndarray, n_u: int, n_y: int, inputs) -> np.ndarray:
    """``K`` as the ``n_u x n_y`` matrix of the ports (1-D: one row, when ``n_u = 1``)."""
    names = [name for name, _ in inputs]
    if K.ndim == 1 and n_u == 1:
        if K.size != n_y:
            raise ValueError(f"gain must have {n_y} entries (one per measured signal of "
                             f"{names}); got {K.size}")
        K = K.reshape(1, n_y)
    if K.shape != (n_u, n_y):
        raise ValueError(f"gain must have shape ({n_u}, {n_y}) (controls x measurements of the "
                         f"ports); got {K.shape}")
    if not np.all(np.isfinite(K)):
        raise ValueError(f"gain must be finite; got {K.tolist()}")
    return K


def _ports_size(spec, from_gain: int) -> int:
    """The total size of a port list; a single name stands for the gain's ``from_gain``."""
    if isinstance(spec, str) or not isinstance(spec, Sequence):
        return from_gain
    return sum(_port_group(entry, "a")[1] for entry in spec)


class StaticOutputFeedback(Diagram):
    """Static output feedback :math:`u = K y` for any :math:`n_u \\times n_y` gain.

    .. math::

        u = K y, \\qquad \\text{e.g. the SEA's (eq. 9)} \\quad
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

    The default ports are the SEA's (:data:`SEA_CONTROLLER_PORTS`):
    ``interaction_torque`` :math:`\\tau_h` (N·m) and ``torque_error``
    :math:`e` (N·m) in; ``commanded_speed`` :math:`\\omega_d` (rad/s) out. Any
    other gain names its ports (module docstring).

    Parameters
    ----------
    gain : array_like, shape (n_u, n_y), or (n_y,) when n_u = 1
        :math:`K` in units of ``u`` per unit of ``y``; for the SEA :math:`[K_1, K_2]` in
        (rad/s)/(N·m).
    rate_hz : float or None
        Controller sample rate in Hz (the SEA experiment ran at 2 kHz).
    inputs, outputs : str or sequence of names / (name, size) pairs
        The measured and control ports, in the order of :math:`K`'s columns and rows.

    Attributes
    ----------
    gain : ndarray, shape (n_u, n_y)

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
    >>> mimo = StaticOutputFeedback([[1.0, 0.0], [0.0, 2.0]], inputs=[("position", 2)],
    ...                             outputs=["force_x", "force_y"])
    >>> [mimo.get_output_port(i).get_name() for i in range(2)]
    ['force_x', 'force_y']
    """

    def __init__(self, gain, rate_hz: float | None = None, *,
                 inputs=SEA_CONTROLLER_PORTS[0], outputs=SEA_CONTROLLER_PORTS[1]):
        super().__init__()
        self.rate_hz = check_rate(rate_hz)
        K = _gain_array(gain)
        input_ports = _port_groups(inputs, _ports_size(inputs, K.shape[-1] if K.ndim else 1),
                                  "input")
        output_ports = _port_groups(outputs, _ports_size(outputs, K.shape[0] if K.ndim == 2
                                                        else 1), "output")
        self.gain = _gain_matrix(K, sum(s for _, s in output_ports),
                                 sum(s for _, s in input_ports), input_ports)
        period = None if self.rate_hz is None else 1.0 / self.rate_hz
        _build(self, MatrixGain(self.gain), input_ports, output_ports, period,
               "static_output_feedback")


def _controller_system(controller) -> StateSpace:
    """The LTI controller of a :class:`StateSpace`, a :class:`Design` or another library."""
    if is_design(controller):
        return controller.controller_system()
    if isinstance(controller, (np.ndarray, list, tuple)):
        raise TypeError("controller must be an LTI system (a StateSpace, a Design, or a "
                        "python-control/SciPy/Drake system); got a "
                        f"{type(controller).__name__}: a static gain goes to "
                        "StaticOutputFeedback")
    return StateSpace.from_system(controller)


def _sampled(system: StateSpace, rate_hz: float | None) -> tuple[StateSpace, float | None]:
    """The controller to realize and its period: its own ``dt``, or ``1/rate_hz`` (a
    continuous controller is then discretized with a zero-order hold on its input)."""
    if system.discrete:
        if rate_hz is not None and abs(rate_hz * system.dt - 1.0) > SAMPLE_TIME_RTOL:
            raise ValueError(f"the controller is discrete with dt = {system.dt} s; rate_hz = "
                             f"{rate_hz} Hz contradicts it (give rate_hz=None)")
        return system, system.dt
    if rate_hz is None:
        return system, None
    period = 1.0 / rate_hz
    if not system.n_states:
        return system.with_sample_time(period), period
    return zoh_discretization(system, period), period


class LtiController(Diagram):
    """Any LTI controller :math:`u = K(\\lambda)\\, y` as a Drake block with named ports.

    .. math::

        \\dot x_K = A x_K + B y, \\quad u = C x_K + D y \\qquad
        \\text{(or sampled: the module docstring's recursion)}

    .. pydrake_system::

        name: LtiController
        input_ports:
        - y
        output_ports:
        - u

    Parameters
    ----------
    controller : StateSpace, Design, or a python-control / SciPy / Drake LTI system
        From measurement to control. A :class:`~hinfblocks.synthesis.results.Design` gives
        its :meth:`~hinfblocks.synthesis.results.Design.controller_system` (a static gain, an
        H∞ or robust LTI controller; a scheduled controller must be frozen first).
    inputs, outputs : str or sequence of names / (name, size) pairs
        The ports (module docstring); default one vector port ``y`` in, ``u`` out.
    rate_hz : float or None
        ``None``: continuous for a continuous controller, at its own ``dt`` for a discrete
        one. A rate for a continuous controller: sampled every ``1/rate_hz`` s with its
        zero-order-hold discretization (exact for a held input).

    Attributes
    ----------
    controller : StateSpace
        What the block realizes (discrete when sampled).
    period : float or None
        The sample time in s (``None``: continuous).

    Examples
    --------
    >>> from hinfblocks.synthesis.systems.lti import StateSpace
    >>> lag = StateSpace([[-2.0]], [[2.0]], [[1.0]], [[0.0]])  # 2/(s + 2)
    >>> block = LtiController(lag, inputs="error", outputs="torque")
    >>> context = block.CreateDefaultContext()
    >>> block.error_input.FixValue(context, [1.0])  # doctest: +ELLIPSIS
    <...>
    >>> context.SetContinuousState([0.25])
    >>> float(block.torque_output.Eval(context)[0])
    0.25
    """

    def __init__(self, controller, *, inputs="y", outputs="u", rate_hz: float | None = None):
        super().__init__()
        system, self.period = _sampled(_controller_system(controller), check_rate(rate_hz))
        self.controller = system
        input_ports = _port_groups(inputs, system.n_inputs, "input")
        output_ports = _port_groups(outputs, system.n_outputs, "output")
        if system.n_states:
            law = LinearSystem(system.A, system.B, system.C, system.D,
                               0.0 if self.period is None else self.period)
        else:
            law = MatrixGain(system.D)
        _build(self, law, input_ports, output_ports, self.period, "lti_controller")

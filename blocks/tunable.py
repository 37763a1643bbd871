"""Tunable blocks and analysis points: what :func:`hinfblocks.diagrams.tuning.tune` fills in.

:class:`TunableGain` is :math:`u = K(\\theta)\\, y` for a static gain with optional structure
(fixed zeros, tied entries: :func:`~hinfblocks.synthesis.structured.static_gain`), its
parameters :math:`\\theta` a numeric parameter of the block, so that a tuned value lives in a
Context (:meth:`TunableGain.set_theta`, :meth:`TunableGain.set_gain`). :class:`AnalysisPoint`
is a pass-through the user drops on any signal, where the tuner injects a signal, measures
one, or opens the loop (like a Simulink analysis point).

Both are TemplateSystems (float, AutoDiffXd, Expression) with direct feedthrough and no state.
Each carries the tuner's hooks as one more numeric parameter, zero by default (the block then
computes its plain law):

- a :class:`TunableGain` with hooks ``[c, v]`` outputs :math:`u = (1 - c) K(\\theta) y + v`:
  the tuner sets :math:`c = 1` (the block cut out of the loop) and differentiates with
  respect to :math:`v`, the control it would apply;
- an :class:`AnalysisPoint` with hooks ``[o, v]`` outputs :math:`(1 - o)\\,s + v` for its
  input :math:`s`: :math:`v` is an injected signal, :math:`o = 1` opens the loop there.

Ports follow :mod:`~hinfblocks.blocks.controllers`: a port list is a name (a scalar port) or a
sequence of names and ``(name, size)`` pairs, concatenated into :math:`y` and split from
:math:`u` in order; units are the caller's (a gain's are those of ``u`` per unit of ``y``).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from ..synthesis.structured.structures import AffineGain, static_gain
from .controllers import _port_group

__all__ = ["AnalysisPoint", "TunableGain"]


def _ports(spec, what: str) -> tuple[tuple[str, int], ...]:
    """``(name, size)`` per port of a port list whose sizes it states (a name: size 1)."""
    entries = (spec,) if isinstance(spec, str) else tuple(spec)
    groups = tuple(_port_group(entry, what) for entry in entries)
    names = [name for name, _ in groups]
    if not groups or len(set(names)) != len(names) or not all(names):
        raise ValueError(f"{what} ports need distinct non-empty names; got {names}")
    if any(size < 1 for _, size in groups):
        raise ValueError(f"{what} port sizes must be positive; got {list(groups)}")
    return groups


def _theta_vector(values, size: int, what: str) -> np.ndarray:
    theta = np.asarray(values, dtype=float).reshape(-1)
    if theta.size != size or not np.all(np.isfinite(theta)):
        raise ValueError(f"{what} must be {size} finite numbers; got {np.asarray(values).tolist()}")
    return theta


@TemplateSystem.define("TunableGain_")
def TunableGain_(T):
    class Impl(LeafSystem_[T]):
        """A static gain :math:`u = K(\\theta)\\, y` whose entries the tuner fills in.

        .. math::

            K(\\theta) = \\sum_k \\theta_k E_k, \\qquad
            u = (1 - c)\\, K(\\theta)\\, y + v

        (:math:`E_k` the structure's basis; the hooks :math:`c, v` are zero except while
        the tuner linearizes, module docstring).

        .. pydrake_system::

            name: TunableGain
            input_ports:
            - (the measured ports, in order)
            output_ports:
            - (the control ports, in order)

        Parameters
        ----------
        inputs, outputs : str or sequence
            The measured and control ports (module docstring), in the caller's SI units.
        free : array_like of bool, shape (n_u, n_y), optional
            Entries that are tuned (``False``: fixed at zero); default all.
        ties : array_like of int, shape (n_u, n_y), optional
            A parameter index per entry (``-1``: fixed zero); equal indices are tied.
        initial : array_like, shape (n_u, n_y), optional
            The gain of a default Context (the tuner's first start); default zero. It must
            fit the structure.

        Examples
        --------
        >>> block = TunableGain(["interaction_torque", "torque_error"], "commanded_speed")
        >>> context = block.CreateDefaultContext()
        >>> block.set_gain(context, [[0.5, -2.0]])
        >>> block.GetInputPort("interaction_torque").FixValue(context, [1.0])
        >>> block.GetInputPort("torque_error").FixValue(context, [0.5])
        >>> float(block.GetOutputPort("commanded_speed").Eval(context)[0])  # 0.5 - 2 * 0.5
        -0.5
        """

        def _construct(self, inputs, outputs, free=None, ties=None, initial=None,
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.inputs = _ports(inputs, "input")
            self.outputs = _ports(outputs, "output")
            self.free, self.ties = free, ties
            n_y, n_u = sum(s for _, s in self.inputs), sum(s for _, s in self.outputs)
            self.structure: AffineGain = static_gain(n_u, n_y, free=free, ties=ties)
            self.n_u, self.n_y = n_u, n_y
            self.n_params = self.structure.n_params
            self.default_theta = np.zeros(self.n_params) if initial is None else \
                self._theta_of(initial)
            self.initial = initial
            self._theta_index = self.DeclareNumericParameter(
                _basic_vector(T, self.default_theta))
            self._hooks_index = self.DeclareNumericParameter(_basic_vector(T, np.zeros(1 + n_u)))
            self._basis = self.structure.basis
            self._in = [self.DeclareVectorInputPort(name, size) for name, size in self.inputs]
            offsets = np.cumsum([0] + [s for _, s in self.outputs])
            for (name, size), start in zip(self.outputs, offsets[:-1], strict=True):
                self.DeclareVectorOutputPort(
                    name, size, lambda context, out, a=int(start), b=int(start + size):
                    out.SetFromVector(self._law(context)[a:b]))
            for port_name, _ in self.inputs:
                setattr(self, f"{port_name}_input", self.GetInputPort(port_name))
            for port_name, _ in self.outputs:
                setattr(self, f"{port_name}_output", self.GetOutputPort(port_name))

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.inputs, other.outputs, other.free, other.ties,
                            other.structure.omega(other.default_theta), converter=converter)

        def _theta_of(self, gain) -> np.ndarray:
            K = np.asarray(gain, dtype=float)
            if K.shape != (self.n_u, self.n_y) or not np.all(np.isfinite(K)):
                raise ValueError(f"the gain must be a finite {self.n_u} x {self.n_y} matrix "
                                 f"(controls x measurements); got {np.asarray(gain).tolist()}")
            theta = self.structure.theta_of(K)
            if not np.allclose(self.structure.omega(theta), K, rtol=1e-12, atol=1e-12):
                raise ValueError(f"the gain {K.tolist()} does not fit the block's structure "
                                 "(a fixed zero is nonzero or tied entries differ)")
            return theta

        def _law(self, context):
            y = np.concatenate([np.asarray(port.Eval(context)) for port in self._in])
            theta = context.get_numeric_parameter(self._theta_index).CopyToVector()
            hooks = context.get_numeric_parameter(self._hooks_index).CopyToVector()
            with np.errstate(invalid="ignore"):  # Drake's symbolic sparsity probes use NaN
                K = np.tensordot(np.asarray(theta), self._basis, axes=1) if self.n_params \
                    else np.zeros((self.n_u, self.n_y))
                return (1.0 - hooks[0]) * (K @ y) + np.asarray(hooks[1:])

        def set_theta(self, context, theta) -> None:
            """Write θ (the structure's parameters) into this block's ``context``."""
            context.get_mutable_numeric_parameter(self._theta_index).SetFromVector(
                _theta_vector(theta, self.n_params, "theta"))

        def theta(self, context) -> np.ndarray:
            """θ in this block's ``context`` (floats)."""
            return np.array([_value(v) for v in
                             context.get_numeric_parameter(self._theta_index).CopyToVector()])

        def set_gain(self, context, gain) -> None:
            """Write the gain :math:`K` (it must fit the structure) into ``context``."""
            self.set_theta(context, self._theta_of(gain))

        def gain(self, context) -> np.ndarray:
            """:math:`K(\\theta)` of this block's ``context``."""
            return self.structure.omega(self.theta(context))

        def set_hooks(self, context, cut: float, control) -> None:
            """The tuner's hooks ``[c, v]`` (module docstring)."""
            context.get_mutable_numeric_parameter(self._hooks_index).SetFromVector(
                np.concatenate([[cut], control]))

    return Impl


@TemplateSystem.define("AnalysisPoint_")
def AnalysisPoint_(T):
    class Impl(LeafSystem_[T]):
        """A pass-through on a signal where the tuner injects, measures and opens loops.

        .. math::

            \\text{out} = (1 - o)\\, \\text{in} + v

        (the hooks :math:`o, v` are zero except while the tuner linearizes). A goal from
        this point to another is the gain from :math:`v` to the other point's output; at
        this point itself, with the loop closed, it is the sensitivity of the loop through
        it.

        .. pydrake_system::

            name: AnalysisPoint
            input_ports:
            - signal
            output_ports:
            - signal

        Parameters
        ----------
        size : int
            The signal's size (units: the signal's own).
        """

        def _construct(self, size: int = 1, converter=None):
            LeafSystem_[T].__init__(self, converter)
            if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 1:
                raise ValueError(f"size must be a positive integer; got {size!r}")
            self.size = int(size)
            self._hooks_index = self.DeclareNumericParameter(
                _basic_vector(T, np.zeros(1 + self.size)))
            self.signal_input = self.DeclareVectorInputPort("signal", self.size)
            self.signal_output = self.DeclareVectorOutputPort("signal", self.size, self._pass)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.size, converter=converter)

        def _pass(self, context, output):
            hooks = context.get_numeric_parameter(self._hooks_index).CopyToVector()
            signal = np.asarray(self.signal_input.Eval(context))
            with np.errstate(invalid="ignore"):  # Drake's symbolic sparsity probes use NaN
                output.SetFromVector((1.0 - hooks[0]) * signal + np.asarray(hooks[1:]))

        def set_hooks(self, context, opening: float, injection) -> None:
            """The tuner's hooks ``[o, v]`` (class docstring)."""
            context.get_mutable_numeric_parameter(self._hooks_index).SetFromVector(
                np.concatenate([[opening], injection]))

    return Impl


def _basic_vector(T, values):
    return BasicVector_[T](np.asarray(values, dtype=float))


def _value(entry) -> float:
    """A float from a float, AutoDiffXd or constant Expression entry."""
    if hasattr(entry, "value"):
        return float(entry.value())
    if hasattr(entry, "Evaluate"):
        return float(entry.Evaluate())
    return float(entry)


TunableGain = TunableGain_[None]
AnalysisPoint = AnalysisPoint_[None]

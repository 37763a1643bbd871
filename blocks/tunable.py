"""Tunable blocks and analysis points: what :func:`hinfblocks.diagrams.tuning.tune` fills in.

:class:`TunableGain` is :math:`u = K(\\theta)\\, y` for a static gain with optional structure
(fixed zeros, tied entries: :func:`~hinfblocks.synthesis.structured.static_gain`), its
parameters :math:`\\theta` a numeric parameter of the block, so that a tuned value lives in a
Context (:meth:`TunableGain.set_theta`, :meth:`TunableGain.set_gain`). :class:`AnalysisPoint`
is a pass-through the user drops on any signal, where the tuner injects a signal and measures
one (like a Simulink analysis point; its hook can also open the loop there).

Both are TemplateSystems (float, AutoDiffXd, Expression) with direct feedthrough and no state
(a :class:`TunableGain` with ``period=T`` samples and holds instead: its held output is a
discrete state updated every T s, without direct feedthrough).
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
from pydrake import math as drake_math
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from ..synthesis.inputs import is_integer
from ..synthesis.structured.sampled import sampled_pid
from ..synthesis.structured.structures import (
    AffineGain,
    ControllerStructure,
    Pid,
    per_channel,
    static_gain,
)
from ..synthesis.systems.bilinear import checked_period, tustin_discretization
from .controllers import _check_port_names, _port_group

__all__ = ["AnalysisPoint", "TunableController", "TunableGain", "discrete_controller"]


def _ports(spec, what: str) -> tuple[tuple[str, int], ...]:
    """``(name, size)`` per port of a port list whose sizes it states (a name: size 1)."""
    entries = (spec,) if isinstance(spec, str) else tuple(spec)
    groups = tuple(_port_group(entry, what) for entry in entries)
    _check_port_names(groups, what)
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
        period : float, optional
            Sample the inputs every ``period`` s and hold the output (zero-order hold):
            a periodic discrete update at :math:`t_k = kT` (offset 0) stores
            :math:`u_k = K(\\theta)\\, y(t_k)` in the block's discrete state and the output
            is :math:`(1 - c)\\, u_k + v` on :math:`[t_k, t_{k+1})` (no direct
            feedthrough; the held value is zero until the first update; a Simulator stopped
            at :math:`t_k`, k > 0, still shows :math:`u_{k-1}`: Drake updates at the start of
            its next step). Cut by the tuner, the held value is replaced by the hook's
            control and the diagram's continuous part is what the block sees
            (:mod:`~hinfblocks.diagrams.tuning.sampled`). Default ``None``: continuous,
            :math:`u = K y` at every instant.

        Examples
        --------
        >>> block = TunableGain(["interaction_torque", "torque_error"], "commanded_speed")
        >>> context = block.CreateDefaultContext()
        >>> block.set_gain(context, [[0.5, -2.0]])
        >>> _ = block.GetInputPort("interaction_torque").FixValue(context, [1.0])
        >>> _ = block.GetInputPort("torque_error").FixValue(context, [0.5])
        >>> float(block.GetOutputPort("commanded_speed").Eval(context)[0])  # 0.5 - 2 * 0.5
        -0.5

        Sampled every 10 ms: the output is the value held since the last sample.

        >>> from pydrake.systems.analysis import Simulator
        >>> held = TunableGain("y", "u", initial=[[2.0]], period=0.01)
        >>> simulator = Simulator(held)
        >>> _ = held.GetInputPort("y").FixValue(simulator.get_mutable_context(), [0.25])
        >>> _ = simulator.AdvanceTo(0.015)
        >>> float(held.GetOutputPort("u").Eval(simulator.get_context())[0])   # 2 · 0.25
        0.5
        """

        def _construct(self, inputs, outputs, free=None, ties=None, initial=None,
                       period=None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.period = checked_period(period, optional=True)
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
            self.order = 0
            if self.period is not None:
                self._held_index = self.DeclareDiscreteState(n_u)
                self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._sample)
            _declare_ports(self, explicit=self.period is not None,
                           feedthrough=self.period is None)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.inputs, other.outputs, other.free, other.ties,
                            other.structure.omega(other.default_theta), other.period,
                            converter=converter)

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

        def _gain_times_input(self, context):
            """:math:`K(\\theta)\\, y` in the context's scalar type."""
            y = np.concatenate([np.asarray(port.Eval(context)) for port in self._in])
            theta = context.get_numeric_parameter(self._theta_index).CopyToVector()
            with np.errstate(invalid="ignore"):  # Drake's symbolic sparsity probes use NaN
                K = np.tensordot(np.asarray(theta), self._basis, axes=1) if self.n_params \
                    else np.zeros((self.n_u, self.n_y))
                return K @ y

        def _sample(self, context, discrete_state):
            """The periodic update: hold :math:`u_k = K(\\theta)\\, y(t_k)`."""
            discrete_state.get_mutable_vector(self._held_index).SetFromVector(
                self._gain_times_input(context))

        def _law(self, context):
            hooks = context.get_numeric_parameter(self._hooks_index).CopyToVector()
            law = self._gain_times_input(context) if self.period is None else \
                context.get_discrete_state(self._held_index).CopyToVector()
            with np.errstate(invalid="ignore"):
                return (1.0 - hooks[0]) * law + np.asarray(hooks[1:])

        held = _held

        set_theta, theta, set_hooks = _set_theta, _theta, _set_hooks

        def set_gain(self, context, gain) -> None:
            """Write the gain :math:`K` (it must fit the structure) into ``context``."""
            self.set_theta(context, self._theta_of(gain))

        def gain(self, context) -> np.ndarray:
            """:math:`K(\\theta)` of this block's ``context``."""
            return self.structure.omega(self.theta(context))

    return Impl


@TemplateSystem.define("TunableController_")
def TunableController_(T):
    class Impl(LeafSystem_[T]):
        r"""A controller of any structure θ ↦ Ω(θ) whose parameters the tuner fills in.

        .. math::

            \dot x_K = A_K x_K + B_K y, \qquad u = (1 - c)\,(C_K x_K + D_K y) + v,
            \qquad \begin{bmatrix} D_K & C_K \\ B_K & A_K \end{bmatrix} = \Omega(\theta)

        (:mod:`~hinfblocks.synthesis.structured.structures`; the hooks :math:`c, v` as in
        :class:`TunableGain`). :math:`\Omega` is evaluated at θ's values: derivatives with
        respect to θ are not carried (the tuner differentiates the structure itself). State:
        :math:`x_K`, continuous, zero by default (for a PID: the integrated error and the
        derivative filter's state, per channel).

        With a ``limit`` :math:`L` (a :class:`~hinfblocks.synthesis.structured.Pid` only)
        the law :math:`w = C_K x_K + D_K y` is saturated per channel and each integrator
        has back-calculation anti-windup (Åström & Hägglund, *Advanced PID Control*, ISA
        2006, integrator windup): with the integral term :math:`I_i = k_{i,i} x_{I,i}`,
        :math:`\dot I_i = k_{i,i} y_i + (\operatorname{sat}(w_i) - w_i)/T_{t,i}`, so

        .. math::

            u = (1 - c)\,\operatorname{sat}_L(w) + v, \qquad
            \operatorname{sat}_L(w)_i = \min(\max(w_i, -L_i), L_i),

            \dot x_{I,i} = y_i + g_i\,(\operatorname{sat}_L(w)_i - w_i), \qquad
            g_i = \frac{1}{k_{i,i}\, T_{t,i}} \quad (g_i = 0 \text{ if } k_{i,i} = 0),
            \qquad \dot x_{F,i} = (y_i - x_{F,i})/\tau_i .

        In saturation :math:`w_i` relaxes to the limit with the time constant
        :math:`T_{t,i}` whatever :math:`k_{i,i}` (:math:`g_i` carries its sign); with
        :math:`k_{i,i} = 0`, :math:`x_I` does not enter :math:`u` and nothing winds up. The
        hook's :math:`v` is added after the saturation, so the tuner's injected control
        still enters linearly; inside the limit (:math:`|w_i| < L_i`) the block, and its
        linearization, is exactly the plain law above. Unless ``tracking_time`` is given,
        :math:`T_t` follows Åström & Hägglund's rule (between :math:`T_d` and
        :math:`T_i`; :math:`T_t = T_i` without derivative action), with
        :math:`T_i = |k_p / k_i|`, :math:`T_d = |k_d / k_p|` (magnitudes: a reverse-acting
        loop has negative gains) at θ's values, per channel:

        .. math::

            T_t = \begin{cases} \sqrt{T_i T_d} = \sqrt{|k_d / k_i|} & k_d \ne 0 \\
            T_i = |k_p / k_i| & k_d = 0,\ k_p \ne 0 \\
            \tau & k_d = k_p = 0 \text{ (a pure integrator has no } T_i\text{)}
            \end{cases}

        (:math:`T_t = \infty`, :math:`g = 0`, when :math:`k_i = 0`).
        :meth:`tracking_times` gives the values in use.

        Sampled (``period`` :math:`T`), the same back-calculation in discrete time: at each
        :math:`t_k` the block computes :math:`w_k = C_d x_k + D_d y_k` (the Tustin PID's
        law), holds its saturation and corrects the integrators by the forward difference
        of the continuous correction (Åström & Hägglund, *Advanced PID Control*, the
        computer code of the back-calculation: ``I = I + bi*e + ar*(u - v)``,
        :math:`a_r = T/T_t`):

        .. math::

            u_k = \operatorname{sat}_L(w_k) \text{ held on } [t_k, t_{k+1}), \qquad
            x_{k+1} = A_d x_k + B_d y_k + T\, g \odot E_I\,(u_k - w_k),

        :math:`E_I` placing channel :math:`i`'s term on its integrator state
        :math:`x_{I,i}` (:math:`x_{I,k+1} = x_{I,k} + T y_k` in the Tustin realization, whose
        integral term is :math:`k_i (x_{I,k} + \tfrac{T}{2} y_k)`), so that the integral's
        state part moves by :math:`(T/T_t)(u_k - w_k)` each sample. Saturated with a
        constant input, :math:`w_k` approaches :math:`L + k_i T_t y` geometrically by
        :math:`1 - T/T_t` per sample: :math:`T_t` follows the rule above floored at
        :math:`T` (monotone, deadbeat at :math:`T_t = T`), and a given ``tracking_time``
        below :math:`T` is refused. Inside the limit (:math:`|w_k| < L`) the update is
        exactly the plain discrete law (the tuner's linearization and
        :func:`~hinfblocks.diagrams.tuning.sampled.block_discrete_law` are unchanged there);
        the hook's :math:`v` is added to the held value as without a limit.

        .. pydrake_system::

            name: TunableController
            input_ports:
            - (the measured ports, in order)
            output_ports:
            - (the control ports, in order)

        Parameters
        ----------
        structure : ControllerStructure
            E.g. :class:`~hinfblocks.synthesis.structured.Pid` or
            :func:`~hinfblocks.synthesis.structured.fixed_order`.
        inputs, outputs : str or sequence
            The measured and control ports (module docstring), sizes summing to the
            structure's ``n_y`` and ``n_u``.
        initial : array_like, optional
            θ of a default Context, in the block's :attr:`structure`'s parameters; default
            zero (a PID with tuned τ: τ = 1 s; sampled, τ = T, below).
        limit : float or array_like, shape (channels,), optional
            The saturation :math:`|u_i| \le L_i` (> 0, in the control ports' units), one
            for all channels or one per channel; only for a
            :class:`~hinfblocks.synthesis.structured.Pid`. Default: no saturation.
        tracking_time : float or array_like, shape (channels,), optional
            The anti-windup's :math:`T_t` in s (> 0), one or one per channel; needs a
            ``limit``. Default: the rule above at the context's θ.
        period : float, optional
            A discrete controller sampled every ``period`` s: :math:`\Omega(\theta)` is
            read as :math:`x_{k+1} = A_K x_k + B_K y(t_k)`,
            :math:`u_k = C_K x_k + D_K y(t_k)`, :math:`u_k` held on
            :math:`[t_k, t_{k+1})` (zero-order hold), :math:`t_k = kT`; both
            :math:`x_k` and :math:`u_k` are discrete states (zero by default), updated by
            one periodic event, and the output is :math:`(1 - c)\, u_k + v` (no direct
            feedthrough). A :class:`~hinfblocks.synthesis.structured.Pid` (whose Ω is the
            continuous :math:`K_c(s) = k_p + k_i/s + k_d s/(\tau s + 1)`) is sampled as
            its Tustin discretization, :math:`K_d(z) = K_c\big(\frac{2}{T}\frac{z - 1}
            {z + 1}\big) = k_p + k_i \frac{T}{2}\frac{z + 1}{z - 1} + \dots`
            (:func:`~hinfblocks.synthesis.systems.bilinear.tustin_discretization` of its
            realization; the tuner designs the continuous Pid on the scaled bilinear map
            of the sampled plant, which is exactly this loop). A Pid whose τ is tuned is
            sampled as :class:`~hinfblocks.synthesis.structured.sampled.FlooredPid` (the
            block's :attr:`structure`, from
            :func:`~hinfblocks.synthesis.structured.sampled.sampled_pid`):
            :math:`\tau_i = \tfrac{T}{2}(1 + e^{\varphi_i})`, θ ending with
            :math:`\varphi_i` (``structure.theta_of_gains(kp, ki, kd, tau)`` gives θ), τ
            kept above the floor
            :data:`~hinfblocks.synthesis.structured.sampled.TUSTIN_TAU_FLOOR`
            :math:`\cdot T = T/2`, where the Tustin filter's pole
            :math:`(2\tau - T)/(2\tau + T)` is at 0 and the derivative the backward
            difference (below, the pole is negative and tends to :math:`z = -1`); a fixed τ
            is kept as given. With a ``limit``: the sampled anti-windup above. Default
            ``None``: continuous.

        Raises
        ------
        TypeError
            A ``limit`` or ``tracking_time`` that is not numbers.
        ValueError
            A ``limit`` on a structure other than a Pid, a ``tracking_time`` without a
            ``limit``, values not positive and finite or not one per channel; a sampled
            block's ``tracking_time`` below its ``period``.

        Examples
        --------
        A PI speed loop, :math:`u = 2 e + 5 \int e` (a PID with :math:`k_d = 0`):

        >>> from hinfblocks.synthesis.structured import Pid
        >>> pi = TunableController(Pid(1, tau=0.01), "speed_error", "motor_torque",
        ...                        initial=[2.0, 5.0, 0.0])
        >>> context = pi.CreateDefaultContext()
        >>> _ = pi.GetInputPort("speed_error").FixValue(context, [0.5])
        >>> context.SetContinuousState([0.2, 0.0])   # ∫e = 0.2
        >>> float(pi.GetOutputPort("motor_torque").Eval(context)[0])   # 2·0.5 + 5·0.2
        2.0

        The same PI with the torque limited to 1.5 N·m (:math:`T_t = T_i = 0.4` s): the
        output saturates and the integrator unwinds at :math:`e + (1.5 - 2)/(5 \cdot 0.4)`.

        >>> limited = TunableController(Pid(1, tau=0.01), "speed_error", "motor_torque",
        ...                             initial=[2.0, 5.0, 0.0], limit=1.5)
        >>> context = limited.CreateDefaultContext()
        >>> _ = limited.GetInputPort("speed_error").FixValue(context, [0.5])
        >>> context.SetContinuousState([0.2, 0.0])
        >>> float(limited.GetOutputPort("motor_torque").Eval(context)[0])
        1.5
        >>> float(limited.EvalTimeDerivatives(context).CopyToVector()[0])   # 0.5 - 0.25
        0.25

        Sampled every 0.1 s: :math:`w_0 = 2 \cdot 0.5 + 5\,(0.2 + 0.05 \cdot 0.5) = 2.125`
        is held at 1.5, and the integrator takes :math:`0.2 + 0.1 \cdot 0.5 + 0.1\,(1.5 -
        2.125)/(5 \cdot 0.4) = 0.21875`.

        >>> sampled = TunableController(Pid(1, tau=0.05), "speed_error", "motor_torque",
        ...                             initial=[2.0, 5.0, 0.0], limit=1.5, period=0.1)
        >>> context = sampled.CreateDefaultContext()
        >>> _ = sampled.GetInputPort("speed_error").FixValue(context, [0.5])
        >>> context.get_mutable_discrete_state(0).SetFromVector([0.2, 0.0])   # x_I, x_F
        >>> update = sampled.EvalUniquePeriodicDiscreteUpdate(context)
        >>> float(update.get_vector(1)[0]), round(float(update.get_vector(0)[0]), 12)
        (1.5, 0.21875)
        """

        def _construct(self, structure, inputs, outputs, initial=None, limit=None,
                       tracking_time=None, period=None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            if not isinstance(structure, ControllerStructure):
                raise TypeError(f"structure must be a ControllerStructure; got "
                                f"{type(structure).__name__}")
            self.period = checked_period(period, optional=True)
            if self.period is not None and isinstance(structure, Pid):
                structure = sampled_pid(structure, self.period)
            self.structure, self.initial = structure, initial
            self.limit, self.tracking_time = _saturation(structure, limit, tracking_time,
                                                         self.period)
            self.inputs = _ports(inputs, "input")
            self.outputs = _ports(outputs, "output")
            self.n_u, self.n_y = structure.n_u, structure.n_y
            self.n_params, self.order = structure.n_params, structure.order
            sizes = (sum(s for _, s in self.outputs), sum(s for _, s in self.inputs))
            if sizes != (self.n_u, self.n_y):
                raise ValueError(f"the ports carry {sizes[0]} controls and {sizes[1]} "
                                 f"measurements; the structure has {self.n_u} and {self.n_y}")
            self.default_theta = np.zeros(self.n_params) if initial is None else \
                structure.check_theta(initial)
            self._theta_index = self.DeclareNumericParameter(
                _basic_vector(T, self.default_theta))
            self._hooks_index = self.DeclareNumericParameter(
                _basic_vector(T, np.zeros(1 + self.n_u)))
            _declare_controller_state(self)
            self._omega_cache = (None, None, None)
            _declare_ports(self, explicit=True, feedthrough=self.period is None)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.structure, other.inputs, other.outputs,
                            other.default_theta, other.limit, other.tracking_time,
                            other.period, converter=converter)

        def _omega(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
            """Ω(θ) and the anti-windup gains :math:`g` (``None`` without a limit), kept for
            the last θ (a simulation evaluates the law at one θ throughout)."""
            key = theta.tobytes()
            if self._omega_cache[0] != key:
                gain = None if self.limit is None else \
                    _back_calculation_gain(self.structure, theta, self.tracking_time,
                                           self.period)[0]
                self._omega_cache = (key, _sampled_omega(self.structure, theta, self.period),
                                     gain)
            return self._omega_cache[1], self._omega_cache[2]

        def _parts(self, context):
            Omega, gain = self._omega(self.theta(context))
            y = np.concatenate([np.asarray(port.Eval(context)) for port in self._in])
            return Omega, gain, y, _controller_state(self, context)

        def _law(self, context):
            hooks = context.get_numeric_parameter(self._hooks_index).CopyToVector()
            if self.period is not None:
                with np.errstate(invalid="ignore"):
                    return (1.0 - hooks[0]) * \
                        context.get_discrete_state(self._held_index).CopyToVector() + \
                        np.asarray(hooks[1:])
            Omega, _, y, x = self._parts(context)
            m, p = self.n_u, self.n_y
            with np.errstate(invalid="ignore"):  # Drake's symbolic sparsity probes use NaN
                return (1.0 - hooks[0]) * \
                    _saturate(Omega[:m, :p] @ y + Omega[:m, p:] @ x, self.limit) + \
                    np.asarray(hooks[1:])

        _sample, held = _sample_controller, _held

        DoCalcTimeDerivatives = _controller_derivatives

        set_theta, theta, set_hooks = _set_theta, _theta, _set_hooks

        def controller(self, context):
            """The controller :math:`(A_K, B_K, C_K, D_K)` at this ``context``'s θ (the law
            inside the limit, when the block has one; discrete, ``dt = period``, for a
            sampled block)."""
            return discrete_controller(self.structure, self.theta(context), self.period)

        def tracking_times(self, context) -> np.ndarray:
            """The anti-windup's :math:`T_t` per channel in s at this ``context``'s θ (the
            given ``tracking_time`` or the class docstring's rule, at least the period for a
            sampled block; ``inf`` where :math:`k_i = 0`); a ValueError for a block without a
            ``limit``."""
            if self.limit is None:
                raise ValueError("this block has no limit, hence no anti-windup tracking time")
            return _back_calculation_gain(self.structure, self.theta(context),
                                          self.tracking_time, self.period)[1]

    return Impl


def _saturate(w, limit):
    """:math:`\\operatorname{sat}_L(w)` entrywise for float, AutoDiffXd or Expression entries
    (``w`` itself without a limit): Drake's ``min``/``max`` keep an entry inside the limit
    as it is, derivatives included."""
    if limit is None:
        return w
    return np.array([drake_math.min(drake_math.max(w_i, -L), L)
                     for w_i, L in zip(w, limit, strict=True)])


def _per_channel(value, channels: int, what: str, unit: str) -> np.ndarray:
    """A positive finite ``value`` (one, or one per channel) as ``channels`` floats (a
    TypeError for something that is not numbers, a ValueError for other values)."""
    try:
        values = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise TypeError(f"{what} must be a number in {unit} or one per channel; got "
                        f"{value!r}") from None
    if not np.all(np.isfinite(values) & (values > 0)):
        raise ValueError(f"{what} must be positive and finite (in {unit}); got "
                         f"{values.tolist()}")
    return per_channel(values, channels, what)


def _saturation(structure, limit, tracking_time, period=None):
    """``(limit, tracking_time)`` checked, per channel (``None`` where not given); a sampled
    block's given ``tracking_time`` at least its ``period`` (the discrete back-calculation's
    tracking error contracts by :math:`1 - T/T_t` per sample)."""
    if limit is None:
        if tracking_time is not None:
            raise ValueError(f"tracking_time (the anti-windup's) needs a limit; got "
                             f"tracking_time={tracking_time!r} with limit=None")
        return None, None
    if not isinstance(structure, Pid):
        raise ValueError("limit (saturation with back-calculation anti-windup) needs a Pid "
                         f"structure; got {type(structure).__name__} (a PI is "
                         "Pid(channels, tau=...) with k_d = 0)")
    q = structure.channels
    tracking = None if tracking_time is None else \
        _per_channel(tracking_time, q, "tracking_time", "s")
    if tracking is not None and period is not None and np.any(tracking < period):
        raise ValueError(f"tracking_time must be at least the period {period:g} s for a "
                         f"sampled PID (its back-calculation's error is multiplied by "
                         f"1 - T/T_t each sample: it overshoots below T, diverges below T/2); "
                         f"got {tracking.tolist()}")
    return _per_channel(limit, q, "limit", "the control's units"), tracking


def _back_calculation_gain(structure: Pid, theta, tracking_time=None, period=None):
    """``(g, T_t)`` per channel at θ: the anti-windup gain :math:`g = 1/(k_i T_t)` (zero
    where :math:`k_i = 0`) and :math:`T_t` (given, or the rule of
    :class:`TunableController`, at least ``period`` for a sampled block; ``inf`` where
    :math:`k_i = 0`)."""
    kp, ki, kd, tau = structure.gains(theta)
    if tracking_time is None:
        a_p, a_i, a_d = np.abs(kp), np.abs(ki), np.abs(kd)
        with np.errstate(divide="ignore", invalid="ignore"):
            tracking_time = np.where(a_d > 0, np.sqrt(a_d / a_i),
                                     np.where(a_p > 0, a_p / a_i, tau))
        if period is not None:
            tracking_time = np.maximum(tracking_time, period)
    tracking_time = np.where(ki == 0, np.inf, tracking_time)
    with np.errstate(divide="ignore", invalid="ignore"):  # k_i = 0: the other branch
        gain = np.where(ki == 0, 0.0, 1.0 / (ki * tracking_time))
    return gain, tracking_time


def _controller_derivatives(self, context, derivatives) -> None:
    """A continuous controller's :math:`\\dot x_K` (with a limit: the back-calculation term
    on the integrators); nothing for a sampled one (no continuous state)."""
    if self.period is not None:
        return
    Omega, gain, y, x = self._parts(context)
    m, p = self.n_u, self.n_y
    with np.errstate(invalid="ignore"):
        xdot = Omega[m:, :p] @ y + Omega[m:, p:] @ x
        if gain is not None:  # a Pid: its integrators are the first m states
            w = Omega[:m, :p] @ y + Omega[:m, p:] @ x
            xdot[:m] = xdot[:m] + gain * (_saturate(w, self.limit) - w)
        derivatives.get_mutable_vector().SetFromVector(xdot)


def discrete_controller(structure: ControllerStructure, theta, period: float | None):
    """The controller :math:`(A_K, B_K, C_K, D_K)` a tunable block of ``structure`` runs at
    θ when sampled every ``period`` s (``None``: the continuous one, ``structure``'s own):
    the structure's Ω read as a discrete realization (``dt = period``), except a
    :class:`~hinfblocks.synthesis.structured.Pid`'s, a continuous realization, which is
    discretized by Tustin
    (:func:`~hinfblocks.synthesis.systems.bilinear.tustin_discretization`).

    Examples
    --------
    A PI :math:`1 + 4/s` (τ fixed) sampled every 0.1 s: its integrator accumulates
    :math:`(T/2)(y_k + y_{k-1})`, so :math:`K_d(1) = \\infty` and :math:`K_d(-1) = k_p`:

    >>> K = discrete_controller(Pid(1, tau=0.01), [1.0, 4.0, 0.0], 0.1)
    >>> K.dt, round(float(K.evaluate(-1.0)[0, 0].real), 12)
    (0.1, 1.0)
    """
    K = structure.controller(theta)
    if period is None:
        return K
    if isinstance(structure, Pid):
        return tustin_discretization(K, period)
    return K.with_sample_time(period)


def _sampled_omega(structure, theta, period) -> np.ndarray:
    """The Ω a block evaluates: ``structure``'s, or a sampled Pid's Tustin discretization's
    :math:`[D_d, C_d; B_d, A_d]` (:func:`discrete_controller`)."""
    if period is None or not isinstance(structure, Pid):
        return structure.omega(theta)
    K = discrete_controller(structure, theta, period)
    return np.block([[K.D, K.C], [K.B, K.A]])


def _declare_controller_state(block) -> None:
    """A controller's :math:`x_K`: continuous, or (sampled) a discrete group beside the held
    output's."""
    if block.period is None:
        if block.order:
            block.DeclareContinuousState(block.order)
        return
    block._state_index = block.DeclareDiscreteState(block.order) if block.order else None
    block._held_index = block.DeclareDiscreteState(block.n_u)
    block.DeclarePeriodicDiscreteUpdateEvent(block.period, 0.0, block._sample)


def _controller_state(block, context):
    """:math:`x_K` in ``context`` (continuous or discrete; empty for order 0)."""
    if not block.order:
        return np.zeros(0)
    if block.period is None:
        return context.get_continuous_state_vector().CopyToVector()
    return context.get_discrete_state(block._state_index).CopyToVector()


def _sample_controller(self, context, discrete_state) -> None:
    """A sampled controller's periodic update: :math:`w_k = C_K x_k + D_K y(t_k)`, held
    :math:`u_k = \\operatorname{sat}_L(w_k)` (:math:`w_k` without a limit),
    :math:`x_{k+1} = A_K x_k + B_K y(t_k)` plus, with a limit, the back-calculation
    :math:`T g\\,(u_k - w_k)` on the integrators (the first ``n_u`` states; class
    docstring)."""
    Omega, gain, y, x = self._parts(context)
    m, p = self.n_u, self.n_y
    with np.errstate(invalid="ignore"):
        w = Omega[:m, :p] @ y + Omega[:m, p:] @ x
        held = _saturate(w, self.limit)
        discrete_state.get_mutable_vector(self._held_index).SetFromVector(held)
        if self.order:
            x_next = Omega[m:, :p] @ y + Omega[m:, p:] @ x
            if gain is not None:  # a Pid: its integrators are the first m states
                x_next[:m] = x_next[:m] + self.period * gain * (held - w)
            discrete_state.get_mutable_vector(self._state_index).SetFromVector(x_next)


def _held(self, context) -> np.ndarray:
    """The held output :math:`u_k` (floats) of a sampled block's ``context``; a ValueError
    for a continuous block."""
    if self.period is None:
        raise ValueError(f"this {type(self).__name__.split('_')[0]} is continuous "
                         "(period=None): it holds nothing")
    return np.array([_value(v) for v in
                     context.get_discrete_state(self._held_index).CopyToVector()])


def _set_theta(self, context, theta) -> None:
    """Write θ (the structure's parameters) into this block's ``context``."""
    context.get_mutable_numeric_parameter(self._theta_index).SetFromVector(
        _theta_vector(theta, self.n_params, "theta"))


def _theta(self, context) -> np.ndarray:
    """θ in this block's ``context`` (floats)."""
    return np.array([_value(v) for v in
                     context.get_numeric_parameter(self._theta_index).CopyToVector()])


def _set_hooks(self, context, cut: float, control) -> None:
    """The tuner's hooks ``[c, v]`` (module docstring)."""
    context.get_mutable_numeric_parameter(self._hooks_index).SetFromVector(
        np.concatenate([[cut], control]))


def _declare_ports(block, explicit: bool = False, feedthrough: bool = True) -> None:
    """The measured input ports and the control output ports of a tunable block (its law's
    outputs split in order), each also an attribute ``<name>_input`` / ``<name>_output``.

    ``explicit``: the outputs depend on the inputs (unless ``feedthrough`` is False: a sampled
    block's output is its held state), parameters and state, declared so (Drake then needs no
    symbolic evaluation of the law to know it has direct feedthrough; a law evaluated at θ's
    values has none to offer)."""
    block._in = [block.DeclareVectorInputPort(name, size) for name, size in block.inputs]
    offsets = np.cumsum([0] + [s for _, s in block.outputs])
    tickets = {block.all_parameters_ticket(), block.all_state_ticket()} | \
        ({block.all_input_ports_ticket()} if feedthrough else set())
    prerequisites = {"prerequisites_of_calc": tickets} if explicit else {}
    for (name, size), start in zip(block.outputs, offsets[:-1], strict=True):
        block.DeclareVectorOutputPort(
            name, size, lambda context, out, a=int(start), b=int(start + size):
            out.SetFromVector(block._law(context)[a:b]), **prerequisites)
    for name, _ in block.inputs:
        setattr(block, f"{name}_input", block.GetInputPort(name))
    for name, _ in block.outputs:
        setattr(block, f"{name}_output", block.GetOutputPort(name))


@TemplateSystem.define("AnalysisPoint_")
def AnalysisPoint_(T):
    class Impl(LeafSystem_[T]):
        """A pass-through on a signal where the tuner injects and measures (and can open it).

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
            if not is_integer(size) or size < 1:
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
TunableController = TunableController_[None]
AnalysisPoint = AnalysisPoint_[None]

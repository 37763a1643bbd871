"""The LFT gain-scheduled controller u = F_l(K, Δ(δ(p))) y as a Drake system.

The block takes the **raw** measured parameters :math:`p` (in the units of their declared
ranges) and normalizes them itself, :math:`\\delta_i = (p_i - c_i)/h_i`; a value outside its
range is refused (``out_of_range="raise"``, the default) or clipped to the range
(``"saturate"``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pydrake.math as drake_math
from pydrake.autodiffutils import AutoDiffXd
from pydrake.symbolic import Expression
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from ..synthesis.lpv.scheduled import ScheduledController

__all__ = ["OUT_OF_RANGE_POLICIES", "LftScheduledController", "LftScheduledController_"]

#: What the block does with a measured parameter outside its declared range: refuse it
#: with a ValueError naming the parameter, the value and the range, or clip it to the range.
OUT_OF_RANGE_POLICIES = ("raise", "saturate")


@dataclass(frozen=True)
class _Partition:
    """The blocks of :math:`K` with inputs ``[y, w_Kr]`` and outputs ``[u, z_Kr]``."""

    AK: np.ndarray
    BK1: np.ndarray
    BKr: np.ndarray
    CK1: np.ndarray
    CKr: np.ndarray
    DK11: np.ndarray
    DK1r: np.ndarray
    DKr1: np.ndarray
    DKrr: np.ndarray

    @classmethod
    def of(cls, K: ScheduledController) -> _Partition:
        ny, nu = K.n_y, K.n_u
        return cls(K.AK, K.BK[:, :ny], K.BK[:, ny:], K.CK[:nu], K.CK[nu:], K.DK[:nu, :ny],
                   K.DK[:nu, ny:], K.DK[nu:, :ny], K.DK[nu:, ny:])


@dataclass(frozen=True)
class _Normalization:
    """The declared ranges: :math:`\\delta_i = (p_i - c_i) / h_i` (0 where :math:`h_i = 0`)."""

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    center: np.ndarray
    inverse_width: np.ndarray
    repetitions: np.ndarray

    @classmethod
    def of(cls, K: ScheduledController) -> _Normalization:
        q = K.scheduling.parameters
        widths = np.array([p.half_width for p in q])
        return cls(K.scheduling.names, np.array([p.lower for p in q]),
                   np.array([p.upper for p in q]), np.array([p.center for p in q]),
                   np.divide(1.0, widths, out=np.zeros_like(widths), where=widths > 0),
                   np.asarray(K.scheduling.repetitions))

    def check(self, p, saturating: bool = False) -> None:
        """Raise a ValueError for a value (a float or an AutoDiffXd's value) out of range, or
        (``saturating``: only) for a NaN, which no clipping makes a parameter value."""
        values = [v.value() if isinstance(v, AutoDiffXd) else float(v) for v in p]
        for name, v, lo, hi in zip(self.names, values, self.lower, self.upper, strict=True):
            if saturating and not np.isnan(v):
                continue
            if not lo <= v <= hi:
                raise ValueError(
                    f"LftScheduledController: measured scheduling parameter {name!r} = {v!r} "
                    f"is outside its declared range [{lo}, {hi}] (construct the block with "
                    "out_of_range='saturate' to clip it)"
                )

    def saturate(self, p):
        return np.array([drake_math.min(drake_math.max(v, lo), hi)
                         for v, lo, hi in zip(p, self.lower, self.upper, strict=True)])

    def channels(self, p):
        """:math:`\\delta_i` repeated :math:`k_i` times (the diagonal of Δ)."""
        return np.repeat((p - self.center) * self.inverse_width, self.repetitions)


def _parameter_signal(k: _Partition, x, y, p_channels, is_float: bool):
    """:math:`w_{Kr} = \\Delta z_{Kr}`, :math:`z_{Kr} = (I - D_{Krr}\\Delta)^{-1}(C_{Kr} x_K +
    D_{Kr1} y)`, for float (``numpy.linalg.solve``) or Drake scalars (``pydrake.math.inv``)."""
    if is_float:
        loop = np.eye(len(p_channels)) - k.DKrr * p_channels[None, :]
        return p_channels * np.linalg.solve(loop, k.CKr @ x + k.DKr1 @ y)
    # Drake's sparsity analysis evaluates this on symbolic NaN placeholders, for
    # which NumPy's object arithmetic raises a spurious "invalid value" warning.
    with np.errstate(invalid="ignore"):
        loop = np.eye(len(p_channels)) - k.DKrr * p_channels[None, :]
        return p_channels * (drake_math.inv(loop) @ (k.CKr @ x + k.DKr1 @ y))


@TemplateSystem.define("LftScheduledController_")
def LftScheduledController_(T):
    class Impl(LeafSystem_[T]):
        """An LFT gain-scheduled controller with state :math:`x_K` (Yu & Chen eqs. 7-10).

        .. math::

            z_{Kr} = (I - D_{Krr}\\Delta)^{-1} (C_{Kr} x_K + D_{Kr1} y), \\quad
            w_{Kr} = \\Delta z_{Kr}, \\quad
            \\Delta = \\operatorname{diag}(p_i I_{k_i}),

            \\dot x_K = A_K x_K + B_{K1} y + B_{Kr} w_{Kr}, \\qquad
            u = C_{K1} x_K + D_{K11} y + D_{K1r} w_{Kr},

        with :math:`\\Delta = \\operatorname{diag}(\\delta_i I_{k_i})`,
        :math:`\\delta_i = (p_i - c_i)/h_i` from the raw measured :math:`p_i`, i.e.
        :math:`u = F_l(K, \\Delta(\\delta(p)))\\, y` with the frozen matrices of eq. (10)
        at every instant.

        .. pydrake_system::

            name: LftScheduledController
            input_ports:
            - y
            - scheduling_parameter
            output_ports:
            - u

        Ports: ``y`` the measurement (for the arm: the joint-angle errors
        :math:`\\theta_d - \\theta` in rad), ``scheduling_parameter`` the raw
        measured parameters :math:`p`, one entry per parameter of
        ``controller.scheduling`` in declaration order, in the units of their declared
        ranges (for the arm the dimensionless :math:`r = \\cos(\\theta_2 - \\theta_1)
        \\in [-1, 1]`; for a pendulum scheduled on g/l, 1/s²) in; ``u`` the control (for
        the arm joint torques in N·m) out, with direct feedthrough from both inputs.
        State: continuous :math:`x_K` (the controller's own units).

        Parameters
        ----------
        controller : ScheduledController
            :math:`A_K, B_K, C_K, D_K` with inputs ``[y, w_Kr]`` and outputs
            ``[u, z_Kr]`` and the parameter channel (names, declared ranges, repetitions).
        out_of_range : {"raise", "saturate"}
            A measured parameter outside its range: ``"raise"`` a ValueError (naming the
            parameter, the value and the range) when the port is evaluated, or
            ``"saturate"`` it to the range.
        """

        def _construct(self, controller: ScheduledController, out_of_range: str = "raise",
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            if not isinstance(controller, ScheduledController):
                raise TypeError(
                    f"controller must be a ScheduledController; got {type(controller).__name__}"
                )
            if out_of_range not in OUT_OF_RANGE_POLICIES:
                raise ValueError(f"out_of_range must be one of {OUT_OF_RANGE_POLICIES}; "
                                 f"got {out_of_range!r}")
            self.controller = controller
            self.out_of_range = out_of_range
            self._k = _Partition.of(controller)
            self._ranges = _Normalization.of(controller)
            self._is_float = T is float
            self._checks = T is not Expression
            self.DeclareContinuousState(controller.n_states)
            self.y_input = self.DeclareVectorInputPort("y", controller.n_y)
            self.scheduling_parameter_input = self.DeclareVectorInputPort(
                "scheduling_parameter", controller.scheduling.n_parameters)
            self.u_output = self.DeclareVectorOutputPort("u", controller.n_u, self._calc_u)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.controller, other.out_of_range, converter=converter)

        def _signals(self, context):
            """``(x_K, y, w_Kr)`` at the current context."""
            x = context.get_continuous_state_vector().CopyToVector()
            y = self.y_input.Eval(context)
            p = np.asarray(self.scheduling_parameter_input.Eval(context))
            if self._checks:  # a symbolic value cannot be compared with the range
                self._ranges.check(p, saturating=self.out_of_range == "saturate")
            if self.out_of_range == "saturate":
                p = self._ranges.saturate(p)
            with np.errstate(invalid="ignore"):
                p_channels = self._ranges.channels(p)
            return x, y, _parameter_signal(self._k, x, y, p_channels, self._is_float)

        def DoCalcTimeDerivatives(self, context, derivatives):
            x, y, w = self._signals(context)
            with np.errstate(invalid="ignore"):
                value = self._k.AK @ x + self._k.BK1 @ y + self._k.BKr @ w
            derivatives.get_mutable_vector().SetFromVector(value)

        def _calc_u(self, context, output):
            x, y, w = self._signals(context)
            with np.errstate(invalid="ignore"):
                value = self._k.CK1 @ x + self._k.DK11 @ y + self._k.DK1r @ w
            output.SetFromVector(value)

    return Impl


LftScheduledController = LftScheduledController_[None]


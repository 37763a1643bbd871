"""The LFT gain-scheduled controller u = F_l(K, Δ(p)) y as a Drake system."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pydrake.math as drake_math
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from ..synthesis.lpv.scheduled import ScheduledController

__all__ = ["LftScheduledController", "LftScheduledController_"]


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

        i.e. :math:`u = F_l(K, \\Delta(p))\\, y` with the frozen matrices of eq. (10)
        at every instant.

        .. pydrake_system::

            name: LftScheduledController
            input_ports:
            - y
            - scheduling_parameter
            output_ports:
            - u

        Ports: ``y`` the measurement (for the arm: the joint-angle errors
        :math:`\\theta_d - \\theta` in rad), ``scheduling_parameter`` the
        parameters :math:`p` (dimensionless, normalized to [-1, 1]; for the arm
        :math:`r = \\cos(\\theta_2 - \\theta_1)`) in; ``u`` the control (for the arm
        joint torques in N·m) out, with direct feedthrough from both inputs.
        State: continuous :math:`x_K` (the controller's own units).

        Parameters
        ----------
        controller : ScheduledController
            :math:`A_K, B_K, C_K, D_K` with inputs ``[y, w_Kr]`` and outputs
            ``[u, z_Kr]`` and the parameter block structure.
        """

        def _construct(self, controller: ScheduledController, converter=None):
            LeafSystem_[T].__init__(self, converter)
            if not isinstance(controller, ScheduledController):
                raise TypeError(
                    f"controller must be a ScheduledController; got {type(controller).__name__}"
                )
            self.controller = controller
            self._k = _Partition.of(controller)
            self._sizes = np.asarray(controller.blocks.sizes)
            self._is_float = T is float
            self.DeclareContinuousState(controller.n_states)
            self.y_input = self.DeclareVectorInputPort("y", controller.n_y)
            self.scheduling_parameter_input = self.DeclareVectorInputPort(
                "scheduling_parameter", controller.blocks.n_parameters)
            self.u_output = self.DeclareVectorOutputPort("u", controller.n_u, self._calc_u)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.controller, converter=converter)

        def _signals(self, context):
            """``(x_K, y, w_Kr)`` at the current context."""
            x = context.get_continuous_state_vector().CopyToVector()
            y = self.y_input.Eval(context)
            p_channels = np.repeat(np.asarray(self.scheduling_parameter_input.Eval(context)),
                                   self._sizes)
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


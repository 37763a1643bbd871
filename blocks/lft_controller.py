"""The LFT gain-scheduled controller u = F_l(K, Δ(p)) y as a Drake system."""

from __future__ import annotations

import numpy as np
import pydrake.math as drake_math
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from ..synthesis.lpv.scheduled import ScheduledController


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
            K, ny, nu, k = controller, controller.n_y, controller.n_u, controller.n_r
            self._AK, self._BK1, self._BKr = K.AK, K.BK[:, :ny], K.BK[:, ny:]
            self._CK1, self._CKr = K.CK[:nu], K.CK[nu:]
            self._DK11, self._DK1r = K.DK[:nu, :ny], K.DK[:nu, ny:]
            self._DKr1, self._DKrr = K.DK[nu:, :ny], K.DK[nu:, ny:]
            self._sizes = np.asarray(K.blocks.sizes)
            self._k = k
            self._is_float = T is float
            self.DeclareContinuousState(K.n_states)
            self.y_input = self.DeclareVectorInputPort("y", ny)
            self.scheduling_parameter_input = self.DeclareVectorInputPort(
                "scheduling_parameter", K.blocks.n_parameters)
            self.u_output = self.DeclareVectorOutputPort("u", nu, self._calc_u)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.controller, converter=converter)

        def _parameter_loop(self, context):
            """``(x_K, y, w_Kr)`` at the current context."""
            x = context.get_continuous_state_vector().CopyToVector()
            y = self.y_input.Eval(context)
            p = self.scheduling_parameter_input.Eval(context)
            p_channels = np.repeat(np.asarray(p), self._sizes)
            if self._is_float:
                rhs = self._CKr @ x + self._DKr1 @ y
                z = np.linalg.solve(np.eye(self._k) - self._DKrr * p_channels[None, :], rhs)
                return x, y, p_channels * z
            # Drake's sparsity analysis evaluates this on symbolic NaN placeholders, for
            # which NumPy's object matmul raises a spurious "invalid value" warning.
            with np.errstate(invalid="ignore"):
                rhs = self._CKr @ x + self._DKr1 @ y
                loop = np.eye(self._k) - self._DKrr * p_channels[None, :]
                z = drake_math.inv(loop) @ rhs
                return x, y, p_channels * z

        def DoCalcTimeDerivatives(self, context, derivatives):
            x, y, w = self._parameter_loop(context)
            with np.errstate(invalid="ignore"):
                value = self._AK @ x + self._BK1 @ y + self._BKr @ w
            derivatives.get_mutable_vector().SetFromVector(value)

        def _calc_u(self, context, output):
            x, y, w = self._parameter_loop(context)
            with np.errstate(invalid="ignore"):
                value = self._CK1 @ x + self._DK11 @ y + self._DK1r @ w
            output.SetFromVector(value)

    return Impl


LftScheduledController = LftScheduledController_[None]


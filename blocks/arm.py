"""The planar two-joint direct-drive arm of Yu & Chen (2002), eq. (1), as a Drake system.

The dynamics are :func:`hinfblocks.synthesis.models.arm.model.arm_dynamics` evaluated
with :mod:`pydrake.math` (float, AutoDiffXd and symbolic Expression); the
CasADi linearization in :mod:`hinfblocks.synthesis.models.arm.plant` traces the same
function.
"""

from __future__ import annotations

import numpy as np
import pydrake.math as drake_math
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from ..synthesis.models.arm.model import (
    PAPER_A,
    PAPER_B,
    PAPER_C,
    ArmParameters,
    arm_dynamics,
    scheduling_parameter,
)

__all__ = ["TwoLinkDirectDriveArm", "TwoLinkDirectDriveArm_"]


@TemplateSystem.define("TwoLinkDirectDriveArm_")
def TwoLinkDirectDriveArm_(T):
    class Impl(LeafSystem_[T]):
        """The arm of eq. (1): :math:`M(\\theta)\\ddot\\theta + h = \\tau` in absolute angles.

        .. math::

            M = \\begin{bmatrix} a & b r \\\\ b r & c \\end{bmatrix}, \\quad
            h = b \\sin(\\theta_2 - \\theta_1)
                \\begin{bmatrix} -\\dot\\theta_2^2 \\\\ \\dot\\theta_1^2 \\end{bmatrix}, \\quad
            r = \\cos(\\theta_2 - \\theta_1).

        .. pydrake_system::

            name: TwoLinkDirectDriveArm
            input_ports:
            - joint_torques
            output_ports:
            - joint_angles
            - joint_rates
            - scheduling_parameter

        Parameters
        ----------
        a, b, c : float
            Inertia constants in kg·m² (defaults: the paper's 5.6794, 1.4730,
            1.7985); validated by :class:`~hinfblocks.synthesis.models.arm.model.ArmParameters`
            (:math:`a, c > 0`, :math:`ac > b^2`).

        Ports: ``joint_torques`` :math:`[\\tau_1, \\tau_2]` (N·m) in;
        ``joint_angles`` :math:`[\\theta_1, \\theta_2]` (rad), ``joint_rates``
        :math:`[\\dot\\theta_1, \\dot\\theta_2]` (rad/s) and ``scheduling_parameter``
        :math:`r` (dimensionless, in [-1, 1]) out. State: continuous
        :math:`[\\theta_1, \\theta_2, \\dot\\theta_1, \\dot\\theta_2]`. No output
        has direct feedthrough.
        """

        def _construct(self, a=PAPER_A, b=PAPER_B, c=PAPER_C, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.parameters = ArmParameters(a, b, c)
            self.DeclareContinuousState(2, 2, 0)
            self.joint_torques_input = self.DeclareVectorInputPort("joint_torques", 2)
            state = {self.xc_ticket()}
            self.joint_angles_output = self.DeclareVectorOutputPort(
                "joint_angles", 2, self._calc_angles, prerequisites_of_calc=state)
            self.joint_rates_output = self.DeclareVectorOutputPort(
                "joint_rates", 2, self._calc_rates, prerequisites_of_calc=state)
            self.scheduling_parameter_output = self.DeclareVectorOutputPort(
                "scheduling_parameter", 1, self._calc_scheduling, prerequisites_of_calc=state)

        def _construct_copy(self, other, converter=None):
            p = other.parameters
            Impl._construct(self, a=p.a, b=p.b, c=p.c, converter=converter)

        def _state(self, context) -> np.ndarray:
            return context.get_continuous_state_vector().CopyToVector()

        def DoCalcTimeDerivatives(self, context, derivatives):
            x = self._state(context)
            u = self.joint_torques_input.Eval(context)
            derivatives.get_mutable_vector().SetFromVector(
                arm_dynamics(x, u, self.parameters, m=drake_math))

        def _calc_angles(self, context, output):
            output.SetFromVector(self._state(context)[:2])

        def _calc_rates(self, context, output):
            output.SetFromVector(self._state(context)[2:])

        def _calc_scheduling(self, context, output):
            x = self._state(context)
            output.SetFromVector([scheduling_parameter(x[0], x[1], drake_math)])

    return Impl


TwoLinkDirectDriveArm = TwoLinkDirectDriveArm_[None]

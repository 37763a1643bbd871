"""A Drake MultibodyPlant of the two-link arm of eq. (1), for cross-checking the hand-written model.

The plant is an ordinary serial chain in the horizontal plane (revolute
joints about :math:`z`, gravity zero and in any case along :math:`-z`):
``shoulder`` between the world and ``link1``, ``elbow`` between ``link1`` (at
distance :math:`l_1` from the shoulder) and ``link2``. Its generalized
coordinates are the *relative* joint angles

.. math::

    q = \\begin{bmatrix} q_1 \\\\ q_2 \\end{bmatrix}
      = \\begin{bmatrix} \\theta_1 \\\\ \\theta_2 - \\theta_1 \\end{bmatrix} = S \\theta,
    \\qquad S = \\begin{bmatrix} 1 & 0 \\\\ -1 & 1 \\end{bmatrix}.

With :math:`m_i` the link masses, :math:`l_{c,i}` the distances of the centers of
mass from the joints and :math:`I_i` the central inertias about :math:`z`, the
serial chain's mass matrix is (e.g. Spong, Hutchinson & Vidyasagar, §7.3)

.. math::

    M_q = \\begin{bmatrix} A + C + 2B\\cos q_2 & C + B\\cos q_2 \\\\
                           C + B\\cos q_2 & C \\end{bmatrix}, \\quad
    A = I_1 + m_1 l_{c1}^2 + m_2 l_1^2, \\;
    B = m_2 l_1 l_{c2}, \\;
    C = I_2 + m_2 l_{c2}^2 .

The kinetic energy :math:`\\tfrac12 \\dot q^\\top M_q \\dot q` in absolute angles is
:math:`\\tfrac12 \\dot\\theta^\\top S^\\top M_q S \\dot\\theta` and

.. math::

    S^\\top M_q S = \\begin{bmatrix} A & B\\cos(\\theta_2 - \\theta_1) \\\\
                                   B\\cos(\\theta_2 - \\theta_1) & C \\end{bmatrix},

exactly the paper's eq. (1) with :math:`a = A`, :math:`b = B`, :math:`c = C`
(its velocity terms follow from the same Lagrangian). Power balance
:math:`\\tau_q^\\top \\dot q = \\tau^\\top \\dot\\theta` gives the torque map
:math:`\\tau = S^\\top \\tau_q`, i.e.

.. math::

    \\tau_{q,1} = \\tau_1 + \\tau_2 \\;(\\text{shoulder actuator}), \\qquad
    \\tau_{q,2} = \\tau_2 \\;(\\text{elbow actuator}).

The paper's :math:`\\tau_2` acts on link 2 with its reaction on the ground (a
direct-drive arm whose elbow motor sits at the base and drives link 2 through
a parallelogram); the serial chain's elbow motor rides on link 1, so its
reaction :math:`-\\tau_{q,2}` loads link 1 and the shoulder supplies
:math:`\\tau_1 + \\tau_2`. Accelerations map back by
:math:`\\ddot\\theta = S^{-1}\\ddot q = [\\ddot q_1, \\ddot q_1 + \\ddot q_2]`.

Given :math:`(a, b, c)` and a free choice of :math:`l_1, m_1, l_{c1}, m_2`
(:class:`ArmGeometry`), the remaining quantities are
:math:`l_{c2} = b / (m_2 l_1)`, :math:`I_2 = c - m_2 l_{c2}^2`,
:math:`I_1 = a - m_2 l_1^2 - m_1 l_{c1}^2`; both inertias must come out
non-negative.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    RevoluteJoint,
    RotationalInertia,
    SpatialInertia,
)

from ..synthesis.models.arm.model import ArmParameters

__all__ = [
    "ABSOLUTE_TO_JOINT",
    "ArmGeometry",
    "absolute_mass_matrix",
    "arm_multibody_plant",
    "joint_state_from_absolute",
    "joint_torques_from_absolute",
    "multibody_state_derivative",
]

#: :math:`q = S\\theta` (relative joint angles from absolute ones).
ABSOLUTE_TO_JOINT = np.array([[1.0, 0.0], [-1.0, 1.0]])


@dataclass(frozen=True)
class ArmGeometry:
    """The free choices of the multibody realization (the paper gives only a, b, c).

    Parameters
    ----------
    l1 : float
        Shoulder-to-elbow length, m (> 0).
    m1 : float
        Mass of link 1, kg (>= 0).
    lc1 : float
        Shoulder to link 1's center of mass, m.
    m2 : float
        Mass of link 2, kg (> 0).

    The defaults give :math:`l_{c2} \\approx 0.307` m, :math:`I_2 \\approx 0.668`
    and :math:`I_1 \\approx 3.36` kg·m² for the paper's a, b, c.
    """

    l1: float = 0.4
    m1: float = 10.0
    lc1: float = 0.2
    m2: float = 12.0

    def __post_init__(self):
        for name in ("l1", "m1", "lc1", "m2"):
            if not math.isfinite(float(getattr(self, name))):
                raise ValueError(f"geometry {name} must be finite; got {getattr(self, name)}")
        if self.l1 <= 0 or self.m2 <= 0 or self.m1 < 0:
            raise ValueError(
                f"geometry needs l1 > 0, m2 > 0, m1 >= 0; got l1={self.l1}, m2={self.m2}, "
                f"m1={self.m1}"
            )

    def link_inertias(self, params: ArmParameters) -> dict[str, float]:
        """``lc2`` (m) and the central inertias ``I1``, ``I2`` (kg·m²) realizing ``params``."""
        lc2 = params.b / (self.m2 * self.l1)
        I2 = params.c - self.m2 * lc2**2
        I1 = params.a - self.m2 * self.l1**2 - self.m1 * self.lc1**2
        for name, value in (("I1", I1), ("I2", I2)):
            if value < 0:
                raise ValueError(
                    f"this geometry cannot realize {params}: the central inertia {name} would be "
                    f"{value:.4g} kg·m² < 0; choose a smaller l1, m1·lc1² or a larger m2"
                )
        return {"lc2": lc2, "I1": I1, "I2": I2}


def _link_inertia(mass: float, com_x: float, I_zz: float) -> SpatialInertia:
    # Planar motion about z only uses I_zz; I_xx = I_yy = I_zz satisfies the triangle inequality.
    return SpatialInertia.MakeFromCentralInertia(
        mass, [com_x, 0.0, 0.0], RotationalInertia(I_zz, I_zz, I_zz))


def arm_multibody_plant(params: ArmParameters | None = None,
                        geometry: ArmGeometry | None = None) -> MultibodyPlant:
    """A finalized continuous-time MultibodyPlant of the arm (joints ``shoulder``, ``elbow``).

    Actuators ``shoulder_motor`` and ``elbow_motor`` take :math:`\\tau_q` (N·m) on the
    plant's actuation input port; state :math:`[q_1, q_2, \\dot q_1, \\dot q_2]`.
    """
    params = ArmParameters() if params is None else params
    geometry = ArmGeometry() if geometry is None else geometry
    inertias = geometry.link_inertias(params)
    plant = MultibodyPlant(0.0)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    link1 = plant.AddRigidBody(
        "link1", _link_inertia(geometry.m1, geometry.lc1, inertias["I1"]))
    link2 = plant.AddRigidBody(
        "link2", _link_inertia(geometry.m2, inertias["lc2"], inertias["I2"]))
    elbow_frame = plant.AddFrame(FixedOffsetFrame(
        "elbow_on_link1", link1.body_frame(), RigidTransform([geometry.l1, 0.0, 0.0])))
    axis = np.array([0.0, 0.0, 1.0])
    shoulder = plant.AddJoint(RevoluteJoint("shoulder", plant.world_frame(),
                                            link1.body_frame(), axis))
    elbow = plant.AddJoint(RevoluteJoint("elbow", elbow_frame, link2.body_frame(), axis))
    plant.AddJointActuator("shoulder_motor", shoulder)
    plant.AddJointActuator("elbow_motor", elbow)
    plant.Finalize()
    return plant


def joint_state_from_absolute(x) -> np.ndarray:
    """:math:`[q; \\dot q] = [S\\theta; S\\dot\\theta]` from :math:`x = [\\theta; \\dot\\theta]`."""
    x = np.asarray(x, dtype=float)
    return np.concatenate([ABSOLUTE_TO_JOINT @ x[:2], ABSOLUTE_TO_JOINT @ x[2:]])


def joint_torques_from_absolute(tau) -> np.ndarray:
    """:math:`\\tau_q = S^{-\\top}\\tau = [\\tau_1 + \\tau_2, \\tau_2]` (N·m)."""
    return np.linalg.solve(ABSOLUTE_TO_JOINT.T, np.asarray(tau, dtype=float))


def absolute_mass_matrix(joint_mass_matrix) -> np.ndarray:
    """:math:`S^\\top M_q S`, the mass matrix in absolute angles (kg·m²)."""
    return ABSOLUTE_TO_JOINT.T @ np.asarray(joint_mass_matrix) @ ABSOLUTE_TO_JOINT


def multibody_state_derivative(plant: MultibodyPlant, x, tau) -> np.ndarray:
    """:math:`\\dot x` in absolute coordinates from the plant's forward dynamics at ``(x, τ)``."""
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, joint_state_from_absolute(x))
    plant.get_actuation_input_port().FixValue(context, joint_torques_from_absolute(tau))
    qdot_vdot = plant.EvalTimeDerivatives(context).CopyToVector()
    theta_ddot = np.linalg.solve(ABSOLUTE_TO_JOINT, qdot_vdot[2:])
    return np.concatenate([np.asarray(x, dtype=float)[2:], theta_ddot])

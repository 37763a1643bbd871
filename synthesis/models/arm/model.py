"""The planar two-joint direct-drive arm of Yu & Chen (2002), eq. (1): its one source of equations.

.. math::

    \\begin{bmatrix} a & b \\cos(\\theta_2 - \\theta_1) \\\\
                     b \\cos(\\theta_2 - \\theta_1) & c \\end{bmatrix}
    \\begin{bmatrix} \\ddot\\theta_1 \\\\ \\ddot\\theta_2 \\end{bmatrix}
    + \\begin{bmatrix} -b \\dot\\theta_2^2 \\sin(\\theta_2 - \\theta_1) \\\\
                        b \\dot\\theta_1^2 \\sin(\\theta_2 - \\theta_1) \\end{bmatrix}
    = \\begin{bmatrix} \\tau_1 \\\\ \\tau_2 \\end{bmatrix}

with absolute joint angles :math:`\\theta_1, \\theta_2` (rad), torques
:math:`\\tau_1, \\tau_2` (N·m) and inertia constants :math:`a, b, c` (kg·m²);
the arm moves in the horizontal plane, so gravity does no work. The
scheduling parameter of the paper's LPV model is

.. math::

    r = \\cos(\\theta_2 - \\theta_1) \\in [-1, 1], \\qquad
    M(r) = M_0 + r M_1, \\quad M_0 = \\operatorname{diag}(a, c), \\quad
    M_1 = \\begin{bmatrix} 0 & b \\\\ b & 0 \\end{bmatrix}.

Every function takes the math module ``m`` it computes with (``numpy``,
``pydrake.math`` for float/AutoDiffXd/symbolic scalars, or ``casadi``), so the
Drake block, the MultibodyPlant cross-check and the CasADi linearization all
evaluate these same lines.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...inputs import is_real_number

__all__ = [
    "PAPER_A",
    "PAPER_B",
    "PAPER_C",
    "R_RANGE",
    "ArmParameters",
    "approximation_relative_error",
    "arm_dynamics",
    "bias_terms",
    "input_matrix",
    "mass_matrix_coefficients",
    "mass_matrix_entries",
    "scheduling_parameter",
]

#: Inertia coefficient a of eq. (1) (Yu & Chen 2002, below eq. 1), kg·m².
PAPER_A = 5.6794
#: Coupling coefficient b of eq. (1), kg·m².
PAPER_B = 1.4730
#: Inertia coefficient c of eq. (1), kg·m².
PAPER_C = 1.7985

#: Range of the scheduling parameter r = cos(θ2 − θ1).
R_RANGE = (-1.0, 1.0)


@dataclass(frozen=True)
class ArmParameters:
    """Inertia constants of eq. (1).

    Parameters
    ----------
    a : float
        :math:`M_{11}` in kg·m², must be positive.
    b : float
        Coupling inertia in kg·m² (:math:`M_{12} = b \\cos(\\theta_2 - \\theta_1)`).
    c : float
        :math:`M_{22}` in kg·m², must be positive.

    The mass matrix is positive definite for every configuration iff
    :math:`a > 0`, :math:`c > 0` and :math:`ac > b^2`; anything else is rejected.
    """

    a: float = PAPER_A
    b: float = PAPER_B
    c: float = PAPER_C

    def __post_init__(self):
        for name in ("a", "b", "c"):
            value = getattr(self, name)
            if not is_real_number(value):
                raise TypeError(f"arm parameter {name} must be a real number; got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"arm parameter {name} must be finite; got {value}")
            object.__setattr__(self, name, float(value))
        if self.a <= 0 or self.c <= 0:
            raise ValueError(
                f"arm parameters a and c must be positive (kg·m²); got a={self.a}, c={self.c}"
            )
        if self.a * self.c <= self.b**2:
            raise ValueError(
                f"arm parameters need ac > b² for a positive-definite mass matrix at every "
                f"configuration; got a·c = {self.a * self.c:.6g} <= b² = {self.b**2:.6g} "
                f"(a={self.a}, b={self.b}, c={self.c})"
            )

    @property
    def coupling_ratio(self) -> float:
        """:math:`b^2 / (ac)`, the relative size of the neglected term in :math:`M_e` (eq. 2)."""
        return self.b**2 / (self.a * self.c)


def _stack(m, items):
    """A column of ``items`` in the representation of the math module ``m``."""
    if hasattr(m, "vertcat"):
        return m.vertcat(*items)
    return np.array(items)


def scheduling_parameter(theta1, theta2, m=np):
    """:math:`r = \\cos(\\theta_2 - \\theta_1)` (dimensionless)."""
    return m.cos(theta2 - theta1)


def mass_matrix_entries(r, params: ArmParameters):
    """``(M11, M12, M22)`` of :math:`M(r) = M_0 + r M_1` in kg·m², for any scalar type ``r``."""
    return params.a, params.b * r, params.c


def mass_matrix_coefficients(params: ArmParameters) -> tuple[np.ndarray, np.ndarray]:
    """``(M0, M1)`` with :math:`M(r) = M_0 + r M_1`, read off :func:`mass_matrix_entries`.

    The entries are affine in ``r``, so ``M0 = M(0)`` and ``M1 = M(1) - M(0)``.
    """

    def full(r):
        m11, m12, m22 = mass_matrix_entries(r, params)
        return np.array([[m11, m12], [m12, m22]], dtype=float)

    M0 = full(0.0)
    return M0, full(1.0) - M0


def bias_terms(x, params: ArmParameters, m=np):
    """The velocity terms :math:`h(\\theta, \\dot\\theta)` of eq. (1), N·m."""
    s = m.sin(x[1] - x[0])
    return _stack(m, [-params.b * x[3] ** 2 * s, params.b * x[2] ** 2 * s])


def arm_dynamics(x, u, params: ArmParameters, m=np):
    """:math:`\\dot x = f(x, u)` for eq. (1), state :math:`x = [\\theta, \\dot\\theta]`.

    Parameters
    ----------
    x : sequence of 4 scalars
        Absolute angles (rad) and rates (rad/s).
    u : sequence of 2 scalars
        Joint torques :math:`\\tau_1, \\tau_2` (N·m).
    params : ArmParameters
    m : module
        ``numpy`` (floats or arrays broadcast elementwise), ``pydrake.math``
        (float, AutoDiffXd, symbolic Expression) or ``casadi``.

    Returns
    -------
    The four derivatives :math:`[\\dot\\theta_1, \\dot\\theta_2, \\ddot\\theta_1, \\ddot\\theta_2]`,
    as a NumPy array (object dtype for Drake scalars) or a CasADi column.
    The accelerations solve :math:`M \\ddot\\theta = \\tau - h` with the closed-form
    2×2 inverse, :math:`\\det M = ac - b^2 r^2 \\ge ac - b^2 > 0`.
    """
    m11, m12, m22 = mass_matrix_entries(scheduling_parameter(x[0], x[1], m), params)
    h = bias_terms(x, params, m)
    f1, f2 = u[0] - h[0], u[1] - h[1]
    det = m11 * m22 - m12 * m12
    return _stack(m, [x[2], x[3], (m22 * f1 - m12 * f2) / det, (m11 * f2 - m12 * f1) / det])


def input_matrix(r, params: ArmParameters, exact: bool = True, m=np):
    """The acceleration rows of :math:`B` at an equilibrium :math:`(\\theta_e, 0)`, 1/(kg·m²).

    .. math::

        B_{\\text{lower}}(r) = \\frac{1}{\\Delta(r)}
        \\begin{bmatrix} c & -b r \\\\ -b r & a \\end{bmatrix}, \\qquad
        \\Delta(r) = \\begin{cases} ac - b^2 r^2 = \\det M(r) & \\text{exact (eq. 2)} \\\\
                                   ac & \\text{paper's approximation (eq. 3)} \\end{cases}

    Returns the 2×2 block as nested lists of scalars of ``r``'s type
    (a NumPy array when ``m`` is numpy, a CasADi matrix for ``m=casadi``).
    """
    m11, m12, m22 = mass_matrix_entries(r, params)
    det = m11 * m22 - m12 * m12 if exact else params.a * params.c
    rows = [[m22 / det, -m12 / det], [-m12 / det, m11 / det]]
    if hasattr(m, "vertcat"):
        return m.vertcat(m.horzcat(*rows[0]), m.horzcat(*rows[1]))
    return np.array(rows)


def approximation_relative_error(r, params: ArmParameters):
    """Relative error of the paper's :math:`B` (eq. 3) against the exact one (eq. 2).

    The approximation replaces :math:`\\det M = ac - b^2 r^2` by :math:`ac`, so
    :math:`B_{\\text{approx}} = (1 - b^2 r^2 / ac) B_{\\text{exact}}`: the error is the
    same scalar multiple in every entry and in every matrix norm,

    .. math::

        \\frac{\\lVert B_{\\text{approx}}(r) - B(r) \\rVert}{\\lVert B(r) \\rVert}
        = \\frac{b^2 r^2}{ac}, \\qquad \\max_{|r| \\le 1} = \\frac{b^2}{ac}.
    """
    return params.coupling_ratio * np.square(r)

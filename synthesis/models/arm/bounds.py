"""A lower bound on the arm's achievable H∞ performance from its DC gain (Yu & Chen eq. 5 weights).

The arm's generalized plant is a double integrator whose disturbance enters as
acceleration (:math:`B_1 = [0; I]`) and whose torque is weighted by
:math:`z_u = \\operatorname{diag}(\\sqrt{\\rho})\\, u`. In any stable closed loop a
constant :math:`w` gives a steady state with :math:`\\dot\\theta = 0` and
:math:`\\ddot\\theta = B(r) u + w = 0`, so :math:`u(0) = -B(r)^{-1} w` whatever
the controller, and

.. math::

    \\|T_{zw}\\|_\\infty \\ge \\sigma_{\\max}(T_{zw}(0)) \\ge
    \\sigma_{\\max}\\big(\\operatorname{diag}(\\sqrt{\\rho})\\, B(r)^{-1}\\big),

with :math:`B(r)` the acceleration rows of the input matrix. At :math:`r = 0`,
:math:`B^{-1} = \\operatorname{diag}(a, c)` and the bound is :math:`1.2\\,a = 6.815`
for the paper's :math:`\\rho = 1.44`; over :math:`|r| \\le 1` it is largest at
:math:`|r| = 1`.
"""

from __future__ import annotations

import numpy as np

from ...inputs import is_real_number
from .model import ArmParameters, input_matrix
from .plant import PAPER_RHO

__all__ = [
    "dc_lower_bound",
    "dc_lower_bound_over_range",
    "minimum_move_time",
]


def dc_lower_bound(r: float, exact: bool = False, params: ArmParameters | None = None,
                   rho=PAPER_RHO) -> float:
    """:math:`\\sigma_{\\max}(\\operatorname{diag}(\\sqrt\\rho) B(r)^{-1})` at a frozen ``r``."""
    params = ArmParameters() if params is None else params
    B = input_matrix(float(r), params, exact)
    return float(np.linalg.norm(np.diag(np.sqrt(np.asarray(rho, float))) @ np.linalg.inv(B), 2))


def dc_lower_bound_over_range(exact: bool = False, params: ArmParameters | None = None,
                              rho=PAPER_RHO, points: int = 2001) -> tuple[float, float]:
    """The largest :func:`dc_lower_bound` on a grid of ``r`` over [-1, 1], and where."""
    grid = np.linspace(-1.0, 1.0, points)
    values = np.array([dc_lower_bound(r, exact, params, rho) for r in grid])
    k = int(np.argmax(values))
    return float(values[k]), float(grid[k])


def minimum_move_time(step: float, torque_limit: float, M0, M1, joint: int = 0,
                      points: int = 2001) -> dict:
    """The shortest rest-to-rest move of one joint by ``step`` (rad) with every torque within
    ``±torque_limit`` (N·m) for the arm *without its velocity terms*: bang-bang at the largest
    acceleration,

    .. math::

        |\\ddot\\theta_j| \\le \\alpha = \\tau_{\\max} \\max_{|r| \\le 1}
        \\bigl\\lVert e_j^\\top M(r)^{-1} \\bigr\\rVert_1, \\qquad
        T_{\\min} = 2 \\sqrt{|\\Delta| / \\alpha},

    since :math:`\\ddot\\theta = M(r)^{-1}\\tau` there and the largest entry-wise bounded
    :math:`\\tau` gives the row's 1-norm. For the arm, :math:`\\lVert e_1^\\top M^{-1}\\rVert_1 =
    (c + b|r|)/(ac - b^2 r^2)` grows with :math:`|r|`, so the grid maximum is at :math:`|r| = 1`.
    A yardstick, not a certificate for the full eq. (1): on the paper's arm the bang-bang move
    itself reaches :math:`\\dot\\theta_1 = 2.47` rad/s, where :math:`b\\dot\\theta_1^2 = 9`
    N·m, and the velocity terms reach :math:`\\ddot\\theta_1` through the off-diagonal of
    :math:`M^{-1}` (they can help or hinder).

    Returns
    -------
    dict
        ``time_s`` (:math:`T_{\\min}`), ``max_acceleration`` (α, rad/s²), ``at_r`` (where).

    Examples
    --------
    The paper's arm, 1 rad at 15 N·m: :math:`\\alpha = 15 (c + b)/(ac - b^2)`.

    >>> from hinfblocks.synthesis.models.arm.model import ArmParameters, mass_matrix_coefficients
    >>> bound = minimum_move_time(1.0, 15.0, *mass_matrix_coefficients(ArmParameters()))
    >>> round(bound["max_acceleration"], 4), round(bound["time_s"], 4), bound["at_r"]
    (6.1, 0.8098, -1.0)
    """
    for name, value in (("step", step), ("torque_limit", torque_limit)):
        if not is_real_number(value):
            raise TypeError(f"{name} must be a number; got {value!r}")
    if not (np.isfinite(step) and step != 0 and np.isfinite(torque_limit) and torque_limit > 0):
        raise ValueError(f"step must be a nonzero angle (rad) and torque_limit a positive torque "
                         f"(N·m); got {step}, {torque_limit}")
    M0, M1 = (np.asarray(M, dtype=float) for M in (M0, M1))
    if M0.shape != M1.shape or M0.ndim != 2 or M0.shape[0] != M0.shape[1]:
        raise ValueError(f"M0 and M1 must be square matrices of one size; got shapes {M0.shape}, "
                         f"{M1.shape}")
    if not (isinstance(joint, (int, np.integer)) and 0 <= joint < M0.shape[0]):
        raise ValueError(f"joint must be an index below {M0.shape[0]}; got {joint!r}")
    grid = np.linspace(-1.0, 1.0, points)
    rows = [np.abs(np.linalg.inv(M0 + r * M1)[joint]).sum() for r in grid]
    k = int(np.argmax(rows))
    alpha = float(torque_limit * rows[k])
    return {"time_s": 2.0 * float(np.sqrt(abs(step) / alpha)), "max_acceleration": alpha,
            "at_r": float(grid[k])}

"""Passivity of an interaction port, checked in the frequency domain without a solver.

A port whose effort :math:`F` answers a flow :math:`v` through the impedance
:math:`\\hat Z(s) = F/v` is passive when :math:`\\hat Z` is positive real:
stable (poles on the axis simple with non-negative residues) and
:math:`\\operatorname{Re}\\hat Z(j\\omega) \\ge 0`. For a rendered stiffness the
velocity impedance is :math:`\\hat Z(s) = Z(s)/s` with :math:`Z` the
angle-to-torque impedance (Yu & Zou 2019, Fig. 5: phase within ±90°). Writing

.. math::

    \\hat Z(s) = \\frac{Z(0)}{s} + \\hat Z_0(s), \\qquad
    \\hat Z_0(s) = \\frac{Z(s) - Z(0)}{s} = C(sI - A)^{-1}A^{-1}B,

the pole at the origin contributes nothing to :math:`\\operatorname{Re}\\hat Z(j\\omega)`,
so :math:`\\hat Z` is positive real on a band exactly when :math:`Z(0) \\ge 0` and
:math:`\\operatorname{Re}\\hat Z_0(j\\omega) = \\operatorname{Im}Z(j\\omega)/\\omega \\ge 0`
there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .lti import StateSpace


@dataclass(frozen=True)
class PassivityCheck:
    """The grid verdict on :math:`\\operatorname{Re}\\hat Z(j\\omega) \\ge 0`.

    Attributes
    ----------
    passive : bool
        ``Z`` stable, ``Z(0) >= 0`` and ``min_real >= -tolerance`` on the grid.
    min_real : float
        :math:`\\min_\\omega \\operatorname{Re}\\hat Z(j\\omega)` on the grid (N·m·s/rad).
    frequency : float
        Where the minimum is, rad/s.
    dc_stiffness : float
        :math:`Z(0)` (N·m/rad), the residue of the pole at the origin.
    band : tuple of float
    """

    passive: bool
    min_real: float
    frequency: float
    dc_stiffness: float
    band: tuple[float, float]


def velocity_impedance_remainder(impedance: StateSpace) -> tuple[float, StateSpace]:
    """:math:`(Z(0),\\ \\hat Z_0)` for a stable SISO angle-to-torque impedance ``Z``."""
    if (impedance.n_inputs, impedance.n_outputs) != (1, 1):
        raise ValueError("the impedance must be SISO; got "
                         f"{impedance.n_outputs} x {impedance.n_inputs}")
    if not impedance.is_stable():
        raise ValueError("passivity needs a stable impedance; its spectral abscissa is "
                         f"{impedance.spectral_abscissa():.4g}")
    dc = float(impedance.evaluate(0.0).real[0, 0])
    remainder = StateSpace(impedance.A, np.linalg.solve(impedance.A, impedance.B), impedance.C,
                           [[0.0]])
    return dc, remainder


def check_passivity(impedance: StateSpace, band: tuple[float, float] = (0.0, np.inf),
                    points: int = 6000, tolerance: float = 1e-12) -> PassivityCheck:
    """Dense-grid check that :math:`\\hat Z = Z/s` is positive real on ``band`` (rad/s).

    ``tolerance`` (N·m·s/rad) absorbs rounding in Re Ẑ, which is exactly zero
    for a perfect spring. An unstable ``Z`` is reported not passive.
    """
    lo, hi = float(band[0]), float(band[1])
    if not (0.0 <= lo < hi):
        raise ValueError(f"band must satisfy 0 <= lo < hi; got ({lo}, {hi})")
    if not impedance.is_stable():
        return PassivityCheck(False, -np.inf, np.nan, np.nan, (lo, hi))
    dc, remainder = velocity_impedance_remainder(impedance)
    top = hi if np.isfinite(hi) else 1e6
    omega = np.concatenate([[lo], np.geomspace(max(lo, 1e-4), top, points)])
    real = remainder.frequency_response(omega)[:, 0, 0].real
    k = int(np.argmin(real))
    passive = dc >= -tolerance and real[k] >= -tolerance
    return PassivityCheck(bool(passive), float(real[k]), float(omega[k]), dc, (lo, hi))

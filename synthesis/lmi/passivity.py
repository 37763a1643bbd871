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

from ..errors import VerificationError
from ..systems.lti import StateSpace
from ..systems.norms import frequency_grid
from .gkyp import FrequencyRange, certify_inequality, positive_real_supply
from .sdp import FAILED

__all__ = [
    "PassivityCheck", "PassivityAnalysis", "velocity_impedance_remainder", "check_passivity",
    "certify_passivity", "LOSSLESS_PORT_RTOL", "GRID_CONSISTENCY_RTOL", "PASSIVITY_GRID_ATOL",
]

#: Re Ẑ(jω) counts as non-negative on the grid above minus this (N·m·s/rad):
#: it is exactly zero for a perfect spring, rounding leaves ~1e-16 x |Z|/ω.
PASSIVITY_GRID_ATOL = 1e-12

#: Points of the grid of :func:`check_passivity` (log-spaced over the band).
PASSIVITY_GRID_POINTS = 6000

#: The lossless test looks at Ẑ0 over this many decades on either side of the
#: fastest pole modulus, on :data:`LOSSLESS_GRID_POINTS` points.
LOSSLESS_GRID_DECADES = 4
LOSSLESS_GRID_POINTS = 2000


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
                    points: int = PASSIVITY_GRID_POINTS,
                    tolerance: float = PASSIVITY_GRID_ATOL) -> PassivityCheck:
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
    omega = frequency_grid((lo, hi), points)
    real = remainder.frequency_response(omega)[:, 0, 0].real
    k = int(np.argmin(real))
    passive = dc >= -tolerance and real[k] >= -tolerance
    return PassivityCheck(bool(passive), float(real[k]), float(omega[k]), dc, (lo, hi))


#: ``Ẑ0`` counts as identically zero (a lossless port: a pure spring,
#: :math:`\hat Z = Z(0)/s`) when its peak on a dense grid is below this
#: fraction of :math:`|Z(0)|/\omega_n` (``ω_n`` the fastest pole modulus):
#: rounding of a closed loop whose gain cancels the port's dynamics exactly
#: leaves ~1e-16 relative, amplified by the grid's ~1e6 spread of |Ẑ0|; any
#: physical damping is orders of magnitude larger. (Not
#: :data:`~hinfblocks.synthesis.lmi.gkyp.SUPPLY_AT_INFINITY_RTOL`, which judges
#: one exactly computed matrix.)
LOSSLESS_PORT_RTOL = 1e-9

#: The grid verdict and the certificate disagree when the grid finds
#: Re Ẑ0 below -GRID_CONSISTENCY_RTOL x max|Ẑ0| on a certified range.
GRID_CONSISTENCY_RTOL = 1e-9


@dataclass(frozen=True)
class PassivityAnalysis:
    """The verdict on :math:`\\hat Z = Z/s` being positive real on a range, with its cross-checks.

    Attributes
    ----------
    certified : bool
        ``Z`` stable, :math:`Z(0) \\ge 0`, and :math:`\\operatorname{Re}\\hat Z_0 > 0`
        on the range proved by a KYP/GKYP certificate re-checked in NumPy, or
        :math:`\\hat Z_0 \\equiv 0` (``lossless``).
    lossless : bool
        :math:`\\hat Z_0` vanishes (to :data:`LOSSLESS_PORT_RTOL`): the port is a pure spring.
    dc_stiffness : float
        :math:`Z(0)` in N·m/rad.
    certificate : GkypCertificate or None
        For :math:`[\\hat Z_0; 1]^*\\Pi[\\hat Z_0; 1] < 0`,
        :math:`\\Pi = [0\\ -1; -1\\ 0]` (:func:`~hinfblocks.synthesis.gkyp.positive_real_supply`).
    grid : PassivityCheck
        The independent dense-grid check (:func:`check_passivity`).
    range : FrequencyRange
    status : str
    reason : str
        Why it is not certified ("" when it is).
    """

    certified: bool
    lossless: bool
    dc_stiffness: float
    certificate: object
    grid: PassivityCheck
    range: object
    status: str
    reason: str

    def summary(self) -> dict:
        """JSON-ready verdicts (public keys of the CLI)."""
        return {"certified": self.certified, "lossless": self.lossless,
                "dc_stiffness": self.dc_stiffness, "range": self.range.describe(),
                "grid_passive": self.grid.passive, "grid_min_real": self.grid.min_real,
                "grid_min_frequency": self.grid.frequency, "reason": self.reason}


def certify_passivity(impedance: StateSpace, rng=None, stats=None) -> PassivityAnalysis:
    """Certify that :math:`\\hat Z = Z/s` is positive real on ``rng`` (default: all frequencies).

    ``Z(0) >= 0`` is checked exactly; :math:`\\operatorname{Re}\\hat Z_0(j\\omega) > 0`
    by the GKYP lemma with the positive-real supply rate on :math:`\\hat Z_0`
    (the low range for a band, the KYP equality form
    :math:`PB = C^T,\\ A^TP + PA < 0` on the full axis, where the strictly
    proper :math:`\\hat Z_0` makes the strict LMI infeasible). Every verdict is
    set beside the dense grid of :func:`check_passivity`; a certificate the
    grid contradicts raises :class:`~hinfblocks.synthesis.errors.VerificationError`.
    An unstable ``Z`` is reported not passive (not certified).
    """
    rng = FrequencyRange.full() if rng is None else rng
    if rng.discrete or rng.kind not in ("low", "full"):
        raise ValueError(f"passivity is certified on a continuous band or the full axis; got a "
                         f"{rng.describe()}")
    band = rng.band
    grid = check_passivity(impedance, band)
    if not impedance.is_stable():
        return PassivityAnalysis(False, False, np.nan, None, grid, rng, FAILED,
                                 "the port's impedance is unstable")
    dc, remainder = velocity_impedance_remainder(impedance)
    scale_frequency = max(float(np.abs(impedance.poles()).max()), np.finfo(float).tiny)
    spread = 10.0**LOSSLESS_GRID_DECADES
    omega = np.geomspace(scale_frequency / spread, scale_frequency * spread, LOSSLESS_GRID_POINTS)
    size = float(np.abs(remainder.frequency_response(omega)).max())
    lossless = size <= LOSSLESS_PORT_RTOL * max(abs(dc), np.finfo(float).tiny) / scale_frequency
    if dc < 0:
        return PassivityAnalysis(False, lossless, dc, None, grid, rng, FAILED,
                                 f"Z(0) = {dc:.6g} N·m/rad < 0: the port pushes away at rest")
    if lossless:
        return PassivityAnalysis(True, True, dc, None, grid, rng, "solved", "")
    outcome = certify_inequality(remainder, rng, positive_real_supply(1), stats)
    certificate, status = outcome.certificate, outcome.status
    if certificate is not None and grid.min_real < -GRID_CONSISTENCY_RTOL * size:
        raise VerificationError(
            f"a positive-real certificate on the {rng.describe()} contradicts the grid: "
            f"Re Ẑ = {grid.min_real:.6g} at {grid.frequency:.6g} rad/s"
        )
    if certificate is not None:
        return PassivityAnalysis(True, False, dc, certificate, grid, rng, status, "")
    if grid.min_real < 0:
        reason = (f"Re Ẑ(jω) = {grid.min_real:.6g} N·m·s/rad < 0 at {grid.frequency:.6g} rad/s: "
                  "the port delivers energy there")
    else:
        reason = (f"no positive-real certificate ({status}) although the grid's min Re Ẑ is "
                  f"{grid.min_real:.6g}: Re Ẑ touches 0 (not strictly passive)")
    return PassivityAnalysis(False, False, dc, None, grid, rng, status, reason)

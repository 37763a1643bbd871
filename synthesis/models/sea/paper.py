"""The published data of Yu & Zou (2019), stored once, and what they imply about the gains used.

Table 1 lists, per desired stiffness :math:`Z_d = R K_s`, the level
:math:`\\gamma_e` of the design, the closed-loop gains at the band edge
:math:`\\omega_l` and the simulated and measured figures; eq. (31) prints the
gain used at :math:`0.6 K_s`; section 4.1 compares RFDS and FFDS in simulation.
:func:`implied_gains` recovers the effective gains :math:`(a, b)` a row's
printed :math:`|T_{we}(j\\omega_l)|` and :math:`|T_{wu}(j\\omega_l)|` fit, and
:func:`implied_gain_verdict` says whether those gains close a stable loop.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from ...systems.lti import is_stable
from .model import BAND_HZ, SeaParameters, characteristic_polynomial

__all__ = ["PAPER_FFDS", "PAPER_GAIN", "PAPER_RFDS", "PAPER_WATER_BED", "TABLE1", "TABLE1_GAMMA",
           "TABLE1_KEYS", "implied_gain_verdict", "implied_gains", "table1_row"]

#: The gain printed in eq. (31) for Z_d = 0.6 K_s, [K1, K2] on y = [τ_h, e].
PAPER_GAIN = (7.4, -1779.3)

#: Names of Table 1's columns, in order (units: N·m/rad for |T_we~|, |T_we|; rad/s per rad
#: for |T_wu|; N·m for errors, rad/s for speeds).
TABLE1_KEYS = ("gamma_e", "T_we_tilde_at_wl", "T_we_at_wl", "T_wu_at_wl", "sim_max_error",
               "sim_max_speed", "exp_max_error", "exp_max_speed")

#: Table 1 of the paper, per Z_d/K_s: γ_e, |T_we~(jω_l)|, |T_we(jω_l)|, |T_wu(jω_l)|,
#: simulated max |e| (N·m), simulated max ω_d (rad/s), experimental max |e|, max ω_d.
TABLE1 = {
    0.1: (0.143, 0.0364, 0.0169, 29.82, 0.0170, 30.02, 0.0171, 27.79),
    0.2: (0.132, 0.0320, 0.0148, 26.50, 0.0150, 26.87, 0.0119, 20.10),
    0.3: (0.120, 0.0286, 0.0133, 23.22, 0.0133, 23.24, 0.0092, 15.77),
    0.4: (0.108, 0.0240, 0.0111, 19.89, 0.0117, 21.02, 0.0085, 14.55),
    0.5: (0.094, 0.0200, 0.0093, 16.58, 0.0096, 17.25, 0.0076, 13.64),
    0.6: (0.080, 0.0160, 0.0074, 13.27, 0.0075, 13.42, 0.0060, 10.37),
    0.7: (0.066, 0.0122, 0.0057, 9.97, 0.0057, 10.00, 0.0044, 7.50),
    0.8: (0.050, 0.0090, 0.0042, 6.68, 0.0042, 6.69, 0.0034, 5.78),
    0.9: (0.030, 0.0058, 0.0027, 3.37, 0.0027, 3.37, 0.0031, 2.93),
    1.0: (0.001, 0.0000, 0.0000, 0.00, 0.0000, 0.00, 0.0017, 0.50),
}

#: Table 1's γ_e per Z_d/K_s: the level each design of the paper used.
TABLE1_GAMMA = {ratio: row[0] for ratio, row in TABLE1.items()}

#: Section 4.1, simulation at 0.6 K_s: (max |e| in N·m, sum of e² in (N·m)²) of RFDS and FFDS.
PAPER_RFDS = (0.0075, 0.1911)
PAPER_FFDS = (0.0126, 0.5887)

#: Section 4.1's water-bed claim for the printed gain: a peak of |T_we| (dB) and where (Hz).
PAPER_WATER_BED = (3.0, 12.4)

#: Grid of effective gains a searched by :func:`implied_gains` (the stable interval of the
#: nominal loop, -4.97 < a < 1750.33, with room on both sides), and its number of points.
IMPLIED_GAIN_GRID = (-5.0, 4000.0, 8001)


def table1_row(ratio: float) -> dict:
    """Table 1's row for ``ratio`` as a dict keyed by :data:`TABLE1_KEYS`."""
    if ratio not in TABLE1:
        raise ValueError(f"Table 1 has rows for Z_d/K_s in {sorted(TABLE1)}; got {ratio}")
    return dict(zip(TABLE1_KEYS, TABLE1[ratio], strict=True))


def implied_gains(ratio: float, t_we: float, t_wu: float, band_hz: float = BAND_HZ,
                  params: SeaParameters | None = None) -> list[dict]:
    """Effective gains (a, b) that fit the band-edge gains of a Table 1 row.

    For each :math:`a`, :math:`|T_{wu}| = |b| / |1 - aG_1(j\\omega_l)|` fixes :math:`|b|`;
    both signs are tried and the roots in :math:`a` of the :math:`|T_{we}|` residual
    (:math:`T_{we} = (K_s - K_d) + bG_1/(1 - aG_1)`) are collected on
    :data:`IMPLIED_GAIN_GRID`.

    Returns
    -------
    list of dict
        ``{"a", "b", "stable", "rightmost_pole"}`` per fit (``rightmost_pole``
        as ``[re, |im|]`` in 1/s); empty for a zero row (``t_wu == 0``).
    """
    params = params or SeaParameters()
    if t_wu == 0:
        return []
    ks = params.spring_stiffness
    kd = ratio * ks
    s = 2j * np.pi * band_hz
    g1 = np.polyval(params.g1_numerator, s) / np.polyval(params.g1_denominator, s)
    grid = np.linspace(*IMPLIED_GAIN_GRID)
    found = []
    for sign in (1.0, -1.0):
        def b_of(a, sign=sign):
            return sign * t_wu * abs(1 - a * g1)

        def residual(a, b_of=b_of):
            return abs((ks - kd) + b_of(a) * g1 / (1 - a * g1)) - t_we

        values = np.array([residual(a) for a in grid])
        for i in np.nonzero(np.sign(values[:-1]) != np.sign(values[1:]))[0]:
            a = brentq(residual, grid[i], grid[i + 1])
            found.append(_fit(a, b_of(a), kd, params))
    return found


def _fit(a: float, b: float, kd: float, params: SeaParameters) -> dict:
    k2 = (b - a * params.spring_stiffness) / kd if kd else 0.0
    roots = np.roots(characteristic_polynomial([a + k2, k2], params))
    rightmost = roots[np.argmax(roots.real)]
    return {"a": float(a), "b": float(b), "stable": is_stable(roots),
            "rightmost_pole": [float(rightmost.real), float(abs(rightmost.imag))]}


def implied_gain_verdict(candidates: list[dict]) -> str:
    """What a row's implied gains say about the loop the paper ran.

    ``"unstable"`` (every fit closes an unstable loop), ``"stable"`` (every
    one a stable loop), ``"ambiguous"`` (both kinds fit), or ``"no gain
    implied (zero rows)"`` when nothing fits.
    """
    if not candidates:
        return "no gain implied (zero rows)"
    stable = [c["stable"] for c in candidates]
    if not any(stable):
        return "unstable"
    return "stable" if all(stable) else "ambiguous"

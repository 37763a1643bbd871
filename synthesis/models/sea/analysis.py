"""Closed-loop figures of a SEA gain: the numbers the command line and the reports print.

* :func:`band_edge_gains`: :math:`|T_{w\\tilde e}|, |T_{we}|, |T_{wu}|` at
  :math:`\\omega_l` (Table 1's rows) of a closed loop.
* :func:`error_peak`: the water-bed peak of :math:`|T_{we}(j\\omega)|`.
* :func:`stable_gain_interval`: the interval of :math:`a = K_1 - K_2` with a
  stable loop (its ends are where a root crosses the imaginary axis).
* :func:`gain_from_effective_gains`: the gain :math:`[K_1, K_2]` of given
  effective gains :math:`(a, b)`.
* :func:`port_verdicts`: the passivity of the rendered port on the band and at
  all frequencies.
* :func:`slowest_pair`: the slowest complex pole pair of a loop.
* :func:`saturation_gaps`: where a saturated simulation leaves the linear
  prediction.
* :func:`gain_check`: the verdicts on a given gain (``hinfblocks sea check``).
* :func:`printed_gain_check`: the paper's printed gain of eq. (31), analysed.
* :func:`sampled_grid_peak`: a discrete design's band peak on a dense grid.
"""

from __future__ import annotations

import numpy as np

from ...errors import VerificationError
from ...lmi.gkyp import range_grid_peak
from ...lmi.passivity import certify_passivity
from ...sof.lab import lab_checks
from ...sof.verify import movable_poles, verify_gain
from ...systems.frequency_range import FrequencyRange
from ...systems.lti import is_stable
from ...systems.norms import peak_gain
from ...systems.plant import lft_lower
from .model import (
    SeaParameters,
    characteristic_polynomial,
    check_desired_stiffness,
    check_gain,
    closed_loop_responses,
    interaction_impedance,
)
from .paper import PAPER_GAIN
from .problems import sea_problem

__all__ = ["ERROR_PEAK_GRID", "band_edge_gains", "error_peak", "gain_check",
           "gain_from_effective_gains", "port_verdicts", "printed_gain_check",
           "sampled_grid_peak", "saturation_gaps", "slowest_pair", "stable_gain_interval"]

#: Frequency grid of :func:`error_peak`: log-spaced from 0.1 to 1000 rad/s, 20000 points
#: (the water bed of every design lies between 1 and 100 rad/s; 20000 points resolve its peak
#: to ~5e-4 relative in frequency).
ERROR_PEAK_GRID = (0.1, 1000.0, 20000)

#: A crossing frequency counts as real when its imaginary part is below this times its
#: modulus (roots of a degree-6 polynomial with O(1e4) coefficients: ~1e-12 accurate).
REAL_ROOT_RTOL = 1e-9


def band_edge_gains(closed, band_hz: float) -> dict:
    """:math:`|T_{w\\tilde e}|, |T_{we}|, |T_{wu}|` at :math:`\\omega_l = 2\\pi` ``band_hz``.

    ``closed`` is the closed loop (a generalized plant with input ``w`` and
    outputs ``e_tilde``, ``e_out``, ``u_out``). Returns ``{"e_tilde", "e", "u"}``.
    """
    response = closed.system.evaluate(2j * np.pi * band_hz)
    w = closed.input_slice("w")
    return {name: float(abs(response[closed.output_slice(signal), w][0, 0]))
            for name, signal in (("e_tilde", "e_tilde"), ("e", "e_out"), ("u", "u_out"))}


def error_peak(gain, desired_stiffness: float, params: SeaParameters | None = None) -> dict:
    """Peak of :math:`|T_{we}(j\\omega)|` on :data:`ERROR_PEAK_GRID`.

    Returns ``{"peak_db": 20 log10 of the peak (dB of N·m/rad), "frequency_hz": where}``.
    """
    w = np.geomspace(ERROR_PEAK_GRID[0], ERROR_PEAK_GRID[1], ERROR_PEAK_GRID[2])
    magnitude = np.abs(closed_loop_responses(gain, desired_stiffness, 1j * w, params)["e"])
    i = int(np.argmax(magnitude))
    return {"peak_db": float(20 * np.log10(magnitude[i])),
            "frequency_hz": float(w[i] / (2 * np.pi))}


def stable_gain_interval(params: SeaParameters | None = None) -> tuple[float, float]:
    """The interval of :math:`a = K_1 - K_2` around 0 where the SEA loop is stable.

    The loop's poles are the roots of :math:`D_1(s) - aN_1(s)`; a root is on the
    imaginary axis at :math:`s = j\\omega` exactly when
    :math:`a = D_1(j\\omega)/N_1(j\\omega)` is real, i.e. when
    :math:`\\operatorname{Im}[D_1(j\\omega)\\overline{N_1(j\\omega)}] = 0`. The
    ends are the nearest such :math:`a` below and above 0 (``-inf``/``inf`` if none);
    :math:`G_1` must be stable (then :math:`a = 0` is inside).
    """
    params = params or SeaParameters()
    if not params.g1().is_stable():
        raise ValueError("G1 must be stable for the loop with a = 0 to be stable")
    num = np.asarray(params.g1_numerator, float)
    den = np.asarray(params.g1_denominator, float)

    def in_omega(coefficients):  # p(jω) as a polynomial in ω: the coefficient of s^k gets j^k
        return coefficients * (1j ** np.arange(coefficients.size - 1, -1, -1))

    crossing = np.polymul(in_omega(den), np.conj(in_omega(num))).imag
    roots = np.roots(np.trim_zeros(crossing, "f")) if np.any(crossing) else np.array([])
    omegas = [0.0] + [r.real for r in roots
                      if abs(r.imag) <= REAL_ROOT_RTOL * max(1.0, abs(r)) and r.real > 0]
    ends = []
    for omega in omegas:
        n = np.polyval(num, 1j * omega)
        if abs(n) > 0:
            ends.append(float((np.polyval(den, 1j * omega) / n).real))
    below = [a for a in ends if a < 0]
    above = [a for a in ends if a > 0]
    return (max(below) if below else -np.inf, min(above) if above else np.inf)


def gain_from_effective_gains(a: float, b: float, desired_stiffness: float,
                              params: SeaParameters | None = None) -> list[float]:
    """The gain :math:`[K_1, K_2]` with :math:`K_1 - K_2 = a` and :math:`aK_s + K_2K_d = b`.

    Inverse of :func:`~hinfblocks.synthesis.models.sea.designs.effective_gains`;
    with :math:`K_d = 0` only :math:`a` matters and :math:`K_2 = 0` is returned.
    """
    params = params or SeaParameters()
    kd = check_desired_stiffness(desired_stiffness)
    k2 = (b - a * params.spring_stiffness) / kd if kd else 0.0
    return [a + k2, k2]


def port_verdicts(gain, ratio: float, band_hz: float, known=(),
                  params: SeaParameters | None = None) -> dict:
    """Passivity of the port of ``gain`` on the band (``"band"``) and at all frequencies.

    ``known`` are verdicts already certified for this port (a passive design's
    ``result.passivity``): one whose range matches is reused, the other ranges
    are certified here. Values are :meth:`PassivityAnalysis.summary` dicts.
    """
    params = params or SeaParameters()
    impedance = None
    out = {}
    for name, rng in (("band", FrequencyRange.low(2 * np.pi * band_hz)),
                      ("all", FrequencyRange.full())):
        verdict = next((v for v in known if v.range == rng), None)
        if verdict is None:
            if impedance is None:
                impedance = interaction_impedance(gain, ratio * params.spring_stiffness, params)
            verdict = certify_passivity(impedance, rng)
        out[name] = verdict.summary()
    return out


def slowest_pair(poles) -> complex | None:
    """The pole with :math:`\\operatorname{Im} > 0` of largest real part (``None`` if none)."""
    pairs = [complex(p) for p in np.asarray(poles).ravel() if complex(p).imag > 0]
    return max(pairs, key=lambda p: p.real) if pairs else None


def saturation_gaps(time, error, linear_error, linear_command, speed_limit: float) -> dict:
    """Where a saturated run leaves the linear prediction, and by how much.

    The first sample at which the linear prediction's command exceeds
    ``speed_limit`` splits the run; before it the two must agree (to the
    integrator's accuracy), after it the saturation acts.

    Returns
    -------
    dict
        ``first_saturation_s`` (None if never), ``max_gap_before_saturation`` and
        ``max_gap_after_saturation`` (N·m; None if never saturated).
    """
    over = np.nonzero(np.abs(linear_command) > speed_limit)[0]
    first = int(over[0]) if over.size else len(time)
    difference = np.abs(np.asarray(error) - np.asarray(linear_error))
    return {
        "first_saturation_s": float(time[first]) if over.size else None,
        "max_gap_before_saturation": float(difference[:first].max()),
        "max_gap_after_saturation": float(difference[first:].max()) if over.size else None,
    }


def gain_check(gain, stiffness_ratio: float, band_hz: float, decay: float,
               params: SeaParameters | None = None, weight=None,
               rate_hz: float | None = None) -> dict:
    """The verdicts on a given gain for the problem of :func:`sea_problem`.

    ``params`` and ``weight`` are those of :func:`sea_problem` (the paper's by
    default); ``rate_hz`` the controller rate at which the lab checks look at the
    sampled loop (``None``: not checked).

    Returns
    -------
    dict
        ``stable``, ``poles`` (complex, 1/s), ``movable_poles`` (the SEA
        loop's, complex), ``decay_ok`` (every movable pole left of ``-decay``),
        ``band_peak`` (level-set peak of :math:`|T_{w\\tilde e}|` on the band;
        ``inf`` when the loop has no finite peak), ``certified`` and
        ``reason`` (the GKYP certificate's verdict), ``at_band_edge``
        (:func:`band_edge_gains`), ``lab``
        (:meth:`~hinfblocks.synthesis.sof.lab.LabChecks.summary`).
    """
    K = check_gain(gain).reshape(1, 2)
    problem = sea_problem(stiffness_ratio, band_hz=band_hz, decay=decay, params=params,
                          weight=weight)
    closed = lft_lower(problem.plant, K)
    loop, _ = problem.decay_loop()
    moved = movable_poles(loop, K)
    try:
        peak = peak_gain(closed.subsystem(["e_tilde"], ["w"]), problem.objective.range.band).value
    except ValueError:  # an unstable loop: no finite peak
        peak = float("inf")
    try:
        verify_gain(problem, K, [None])
        certified, reason = True, ""
    except VerificationError as error:
        certified, reason = False, str(error)
    return {
        "stable": bool(closed.system.is_stable()),
        "poles": closed.system.poles(),
        "movable_poles": moved,
        "decay_ok": bool(moved.real.max() <= -decay) if moved.size else True,
        "band_peak": peak,
        "certified": certified,
        "reason": reason,
        "at_band_edge": band_edge_gains(closed, band_hz),
        "lab": lab_checks(problem, K, rate_hz).summary(),
    }


def sampled_grid_peak(discrete, rate_hz: float) -> float:
    """Band peak of :math:`|T_{w\\tilde e}|` of a discrete design on a dense grid."""
    band = FrequencyRange.low(discrete.checks[0].band[1]).sampled(1.0 / rate_hz)
    return range_grid_peak(discrete.closed_loop.subsystem(["e_tilde"], ["w"]), band)



def printed_gain_check(stiffness_ratio: float = 0.6, params: SeaParameters | None = None) -> dict:
    """The gain printed in eq. (31) at :math:`Z_d` = ``stiffness_ratio`` K_s, analysed.

    Returns
    -------
    dict
        ``gain``, ``poles`` (complex, 1/s), ``stable``, ``a`` (:math:`K_1 - K_2`),
        ``water_bed`` (:func:`error_peak`) and ``stable_a_interval``
        (:func:`stable_gain_interval`).
    """
    params = params or SeaParameters()
    roots = np.roots(characteristic_polynomial(PAPER_GAIN, params))
    return {"gain": list(PAPER_GAIN), "poles": roots, "stable": is_stable(roots),
            "a": PAPER_GAIN[0] - PAPER_GAIN[1],
            "water_bed": error_peak(PAPER_GAIN, stiffness_ratio * params.spring_stiffness,
                                    params),
            "stable_a_interval": list(stable_gain_interval(params))}

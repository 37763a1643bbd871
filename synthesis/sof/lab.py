"""Lab sanity of a static output-feedback gain: damping, decay, out-of-band peak, sampled loop.

A design can meet every bound of its problem and still be one a lab would regret: poles that
sit on the decay margin with almost no damping, a weighted response that is small on the band
and large just outside it, a loop that the controller's zero-order hold destabilizes. These
are reported, not imposed (the problem's bounds are what the synthesis certifies):

* the damping ratio :math:`\\zeta = -\\operatorname{Re}\\lambda / |\\lambda|` and the decay rate
  :math:`-\\operatorname{Re}\\lambda` (1/s) of the poles the gain moves (the problem's decay
  loop, :meth:`~hinfblocks.synthesis.sof.problem.SofProblem.decay_loop`: the fixed modes,
  e.g. a weight's pole that no measurement sees, are the plant's own); a discrete-time
  problem's poles :math:`z` count as their continuous equivalents :math:`\\log(z)/T`;
* the peak of the objective's channel outside the objective's frequency range
  (:func:`~hinfblocks.synthesis.systems.norms.peak_gain` on the complement; ``inf`` when the
  closed loop is unstable);
* given a controller rate :math:`f_s`, the spectral radius
  :math:`\\rho = \\max_i |\\lambda_i|` of the loop with the plant behind a zero-order hold
  of period :math:`T = 1/f_s` (:func:`~hinfblocks.synthesis.systems.lti.zoh_discretization`),
  stable when :math:`\\rho < 1`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..systems.lti import continuous_equivalent, is_stable
from ..systems.norms import peak_gain
from ..systems.plant import lft_lower
from .problem import SofProblem

__all__ = ["LOW_DAMPING_RATIO", "LabChecks", "damping_ratios", "lab_checks",
           "out_of_band_ranges"]

#: Damping ratio below which :meth:`LabChecks.warnings` names a pole: a mode that rings for
#: about 1/(2πζ) ≈ 3 periods or more (ζ = 0.05 keeps a step's overshoot at 85 %).
LOW_DAMPING_RATIO = 0.05


@dataclass(frozen=True)
class LabChecks:
    """What a lab wants to know about a gain beside its certified bounds.

    Attributes
    ----------
    min_damping_ratio : float
        Smallest :math:`\\zeta = -\\operatorname{Re}\\lambda/|\\lambda|` over the poles the
        gain moves (negative: a growing mode).
    least_damped_pole : complex
        Where it is (1/s; a discrete problem's continuous equivalent).
    slowest_decay_rate : float
        Smallest :math:`-\\operatorname{Re}\\lambda` over those poles, 1/s (negative: growth).
    slowest_pole : complex
        Where it is (1/s).
    out_of_band_peak : float or None
        Peak gain of the objective's channel outside its frequency range (``inf`` for an
        unstable loop; ``None`` when the objective covers every frequency).
    out_of_band_frequency : float or None
        Where that peak is, rad/s.
    rate_hz : float or None
        The controller rate the sampled loop was checked at (a discrete problem's own).
    sampled_spectral_radius : float or None
        :math:`\\max |z|` of the sampled (zero-order hold) closed loop at ``rate_hz``.
    sampled_stable : bool or None
        Whether that loop is stable (:math:`\\rho < 1` with the stability margin).
    """

    min_damping_ratio: float
    least_damped_pole: complex
    slowest_decay_rate: float
    slowest_pole: complex
    out_of_band_peak: float | None
    out_of_band_frequency: float | None
    rate_hz: float | None
    sampled_spectral_radius: float | None
    sampled_stable: bool | None

    def summary(self) -> dict:
        """JSON-ready fields (poles as ``[re, im]``; a non-finite peak stays ``inf``)."""
        def pair(z):
            return [float(np.real(z)), float(np.imag(z))]

        return {
            "min_damping_ratio": self.min_damping_ratio,
            "least_damped_pole": pair(self.least_damped_pole),
            "slowest_decay_rate": self.slowest_decay_rate,
            "slowest_pole": pair(self.slowest_pole),
            "out_of_band_peak": self.out_of_band_peak,
            "out_of_band_frequency": self.out_of_band_frequency,
            "rate_hz": self.rate_hz,
            "sampled_spectral_radius": self.sampled_spectral_radius,
            "sampled_stable": self.sampled_stable,
            "warnings": list(self.warnings()),
        }

    def warnings(self) -> tuple[str, ...]:
        """What a lab should hear before running the gain (empty when nothing stands out)."""
        out = []
        if self.sampled_stable is False:
            out.append(f"unstable behind a {self.rate_hz:g} Hz zero-order hold (spectral radius "
                       f"max|z| = {self.sampled_spectral_radius:.7g} >= 1): design for that rate")
        if self.min_damping_ratio < LOW_DAMPING_RATIO:
            out.append(f"lightly damped pole {self.least_damped_pole:.4g} (damping ratio "
                       f"{self.min_damping_ratio:.3g} < {LOW_DAMPING_RATIO:g})")
        return tuple(out)

    def __str__(self) -> str:
        text = (f"damping >= {self.min_damping_ratio:.3g} (pole {self.least_damped_pole:.4g}), "
                f"decay >= {self.slowest_decay_rate:.4g} 1/s")
        if self.out_of_band_peak is not None:
            where = ("" if self.out_of_band_frequency is None
                     else f" at {self.out_of_band_frequency:.4g} rad/s")
            text += f", out-of-band peak {self.out_of_band_peak:.4g}{where}"
        if self.rate_hz is not None:
            text += (f", at {self.rate_hz:g} Hz max|z| = {self.sampled_spectral_radius:.7g} ("
                     f"{'stable' if self.sampled_stable else 'UNSTABLE'})")
        return text


def damping_ratios(poles) -> np.ndarray:
    """:math:`\\zeta = -\\operatorname{Re}\\lambda/|\\lambda|` per pole (0 for a pole at 0)."""
    poles = np.asarray(poles, complex)
    modulus = np.abs(poles)
    return np.where(modulus > 0, -poles.real / np.where(modulus > 0, modulus, 1.0), 0.0)


def out_of_band_ranges(band: tuple[float, float], top: float) -> list[tuple[float, float]]:
    """The parts of :math:`[0, \\text{top}]` (rad/s) outside ``band = (lo, hi)``, non-empty ones."""
    lo, hi = float(band[0]), float(band[1])
    parts = [(0.0, lo), (hi, top)]
    return [(a, b) for a, b in parts if b > a]


def _out_of_band_peak(problem: SofProblem, closed) -> tuple[float | None, float | None]:
    bound = problem.objective
    top = np.pi / problem.sample_time if problem.discrete else np.inf
    ranges = out_of_band_ranges(bound.range.band, top)
    if not ranges:
        return None, None
    if not is_stable(closed.system.poles(), problem.sample_time):
        return float("inf"), None
    channel = closed.subsystem(list(bound.output), list(bound.input))
    peaks = [peak_gain(channel, band) for band in ranges]
    best = max(peaks, key=lambda peak: peak.value)
    return float(best.value), float(best.frequency)


def _sampled_radius(problem: SofProblem, K: np.ndarray, rate_hz: float | None):
    """``(rate, spectral radius, stable)`` of the loop behind a zero-order hold, or Nones."""
    # Imported here: sampled.py imports verify.py, which imports this module.
    from .sampled import check_rate, zoh_plant

    if problem.discrete:
        own = 1.0 / problem.sample_time
        if rate_hz is not None and not np.isclose(check_rate(rate_hz), own, rtol=1e-12):
            raise ValueError(f"the problem is sampled at {own:g} Hz; got rate_hz = {rate_hz}")
        rate, plant = own, problem.plant
    elif rate_hz is None:
        return None, None, None
    else:
        rate = check_rate(rate_hz)
        plant = zoh_plant(problem.plant, 1.0 / rate)
    closed = lft_lower(plant, K, problem.measured, problem.control)
    poles = closed.system.poles()
    radius = float(np.max(np.abs(poles))) if poles.size else 0.0
    return rate, radius, is_stable(poles, 1.0 / rate)


def lab_checks(problem: SofProblem, K, rate_hz: float | None = None) -> LabChecks:
    """The :class:`LabChecks` of the gain ``K`` on ``problem`` (any SOF problem).

    Parameters
    ----------
    problem : SofProblem
        Continuous or discrete time.
    K : array_like
        The gain, ``n_u x n_y``.
    rate_hz : float, optional
        Controller rate (Hz) at which to check the zero-order-hold loop of a continuous
        problem; a discrete problem is checked at its own rate (a different one is an error).

    Examples
    --------
    >>> from hinfblocks.synthesis.models.sea import sea_problem
    >>> lab = lab_checks(sea_problem(0.6), [[7.293, -370.63]], rate_hz=2000)
    >>> round(lab.min_damping_ratio, 3), lab.sampled_stable
    (0.431, True)
    """
    K = np.atleast_2d(np.asarray(K, float))
    expected = (problem.plant.size(problem.control), problem.plant.size(problem.measured))
    if K.shape != expected:
        raise ValueError(f"the gain must be {expected[0]} x {expected[1]} "
                         f"({problem.control!r} x {problem.measured!r}); got {K.shape}")
    # Imported here: verify.py imports this module.
    from .verify import movable_poles

    closed = lft_lower(problem.plant, K, problem.measured, problem.control)
    loop, _ = problem.decay_loop()
    moved = movable_poles(loop, K)
    poles = continuous_equivalent(moved if moved.size else closed.system.poles(),
                                  problem.sample_time)
    if poles.size:
        zeta = damping_ratios(poles)
        least, slowest = int(np.argmin(zeta)), int(np.argmax(poles.real))
        damping, least_pole = float(zeta[least]), complex(poles[least])
        decay, slowest_pole = float(-poles[slowest].real), complex(poles[slowest])
    else:  # a static loop: nothing to damp, nothing slow
        damping, least_pole, decay, slowest_pole = 1.0, complex("nan"), np.inf, complex("nan")
    peak, frequency = _out_of_band_peak(problem, closed)
    rate, radius, stable = _sampled_radius(problem, K, rate_hz)
    return LabChecks(
        min_damping_ratio=damping, least_damped_pole=least_pole, slowest_decay_rate=decay,
        slowest_pole=slowest_pole, out_of_band_peak=peak, out_of_band_frequency=frequency,
        rate_hz=rate,
        sampled_spectral_radius=radius, sampled_stable=stable)

"""Sampled-data problems: the generalized plant behind a zero-order hold, discrete GKYP bounds.

A controller running every :math:`T` s reads :math:`y(kT)` and holds
:math:`u` until the next sample. With every input held (zero-order hold) the
generalized plant (8) is exactly

.. math::

    x_{k+1} = A_d x_k + B_d \\begin{bmatrix} w_k \\\\ u_k \\end{bmatrix}, \\quad
    \\begin{bmatrix} A_d & B_d \\\\ 0 & I \\end{bmatrix}
    = \\exp\\!\\left(\\begin{bmatrix} A & B \\\\ 0 & 0 \\end{bmatrix} T\\right),

with :math:`C, D` unchanged (:func:`~hinfblocks.synthesis.systems.lti.zoh_discretization`).
For the control input this is the physics of the hold. The exogenous input
(e.g. the hand's motion) is not held in reality: the sampled model treats it
as piecewise constant, which for a band far below the Nyquist frequency
changes the band responses by :math:`O(\\omega T)` (at 5 Hz and 2 kHz,
:math:`\\omega_l T/2 = 0.8\\%`). A bound on the band :math:`|\\omega| \\le \\omega_l`
becomes the discrete range :math:`|\\theta| \\le \\omega_l T` of the GKYP
lemma (:meth:`~hinfblocks.synthesis.systems.frequency_range.FrequencyRange.sampled`),
which exists only for :math:`\\omega_l T < \\pi`: a rate below twice the band
is an error.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..lmi.gkyp import range_peak
from ..systems.bilinear import zoh_plant
from ..systems.plant import lft_lower
from .problem import GainBound, SofProblem
from .verify import channel_system

__all__ = ["check_rate", "zoh_plant", "sampled_problem", "sampled_peak"]


def check_rate(rate_hz: float, band_hz: float | None = None) -> float:
    """A sample rate in Hz: positive, finite, and above twice ``band_hz`` when given."""
    rate = float(rate_hz)
    if not (np.isfinite(rate) and rate > 0):
        raise ValueError(f"the sample rate must be a positive finite number of Hz; got {rate_hz}")
    if band_hz is not None and not rate > 2.0 * float(band_hz):
        raise ValueError(
            f"the sample rate {rate:g} Hz must exceed twice the band {float(band_hz):g} Hz "
            f"(Nyquist): got rate / band = {rate / float(band_hz):.3g}"
        )
    return rate


def sampled_problem(problem: SofProblem, rate_hz: float) -> SofProblem:
    """The discrete-time problem of ``problem`` for a controller at ``rate_hz`` Hz.

    The plant (and a decay-margin plant, if any) goes behind a zero-order
    hold; every bound's range becomes the discrete range of the same band
    (:math:`\\theta = \\omega T`); the decay margin :math:`\\sigma` keeps its
    meaning (poles :math:`|z| \\le e^{-\\sigma T}`). Passivity bounds concern
    the continuous port and are not carried over (the result has none).

    Raises
    ------
    ValueError
        For a continuous problem already sampled, a bad rate, or a rate not
        above twice the highest finite band edge.
    """
    if problem.discrete:
        raise ValueError(f"the problem is already sampled (T = {problem.sample_time} s)")
    edges = [b.range.omega2 if b.range.kind == "middle" else b.range.omega1
             for b in problem.bounds if b.range.kind != "full"]
    rate = check_rate(rate_hz, max(edges) / (2 * np.pi) if edges else None)
    period = 1.0 / rate

    def sampled(bound: GainBound) -> GainBound:
        return GainBound(bound.output, bound.input, bound.range.sampled(period), bound.bound,
                         bound.label)

    decay_plant = None if problem.decay.plant is None else zoh_plant(problem.decay.plant, period)
    return dataclasses.replace(
        problem, plant=zoh_plant(problem.plant, period), objective=sampled(problem.objective),
        constraints=tuple(sampled(c) for c in problem.constraints),
        decay=dataclasses.replace(problem.decay, plant=decay_plant), passivity=())


def sampled_peak(problem: SofProblem, K, bound: GainBound | None = None) -> float:
    """The band peak of ``bound`` (default the objective) of a discrete problem for the gain ``K``.

    Infinite when the sampled loop is unstable (the gain of a continuous
    design can lose stability behind the hold).
    """
    if not problem.discrete:
        raise ValueError("sampled_peak needs a discrete-time problem (see sampled_problem)")
    bound = bound or problem.objective
    closed = lft_lower(problem.plant, np.atleast_2d(np.asarray(K, float)), problem.measured,
                       problem.control)
    if not closed.system.is_stable():
        return float("inf")
    return range_peak(channel_system(closed, bound), bound.range).value

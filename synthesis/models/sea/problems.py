"""SEA stiffness-rendering designs (section 4 of Yu & Zou 2019) on the general SOF machinery.

:func:`sea_problem` states the paper's specification (3) on the plant of
:mod:`~hinfblocks.synthesis.models.sea.plant`, optionally with the control-effort
bound (4) and a high-frequency cap on :math:`|T_{we}|` (the water-bed peak),
and a decay margin on the SEA loop's poles; any method of
:func:`~hinfblocks.synthesis.sof.methods.sof_design` solves it.
"""

from __future__ import annotations

import numpy as np

from ...inputs import is_real_number
from ...lmi.gkyp import FrequencyRange
from ...sof.problem import DecayMargin, GainBound, PassivityBound, SofProblem
from .model import (
    BAND_HZ,
    WEIGHT_DENOMINATOR,
    WEIGHT_NUMERATOR,
    SeaParameters,
    weight_coefficients,
)
from .paper import TABLE1_GAMMA  # noqa: F401  (re-exported: Table 1's γ_e per Z_d/K_s)
from .plant import PORT_EFFORT, sea_generalized_plant

#: Where a passive design's port must be passive: the interaction band or all frequencies.
PASSIVE_BANDS = ("band", "all")
#: Default decay margin on the SEA loop poles, rad/s (the "Must show" value).
DEFAULT_DECAY = 0.5


def sea_problem(stiffness_ratio: float | None, *, band_hz: float = BAND_HZ,
                decay: float = DEFAULT_DECAY, gamma: float | None = None,
                effort_bound: float | None = None, waterbed_bound: float | None = None,
                waterbed_hz: float | None = None, params: SeaParameters | None = None,
                desired_stiffness: float | None = None,
                passive: str | None = None, weight=None) -> SofProblem:
    """The SEA stiffness-rendering problem for :math:`Z_d = R K_s`.

    Find :math:`u = Ky` with :math:`|T_{w\\tilde e}(j\\omega)| \\le \\gamma_e` for
    :math:`|\\omega| \\le \\omega_l = 2\\pi f_{band}` (eq. 3), where the plant
    (:func:`~hinfblocks.synthesis.models.sea.plant.sea_generalized_plant`) is

    .. math::

        \\tau_h = -K_s\\varphi_h + G_1(s)\\,\\omega_d, \\qquad
        e = -K_d\\varphi_h - \\tau_h, \\qquad \\tilde e = W_e(s)\\,e .

    Its signals, by name (what bounds and channels refer to):

    ``"w"``
        The exogenous input :math:`\\varphi_h`, the handle angle (rad).
    ``"u"``
        The control input :math:`\\omega_d`, the commanded motor speed (rad/s).
    ``"y"``
        The measurement :math:`[\\tau_h, e]` (N·m): interaction torque and torque error.
    ``"e_tilde"``
        The weighted torque error :math:`\\tilde e = W_e e` (the objective's output).
    ``"u_out"``
        :math:`\\omega_d` again, for the effort bound (4).
    ``"e_out"``
        The unweighted error :math:`e` (N·m), for the water-bed bound.
    ``"port_effort"``
        :math:`-\\tau_h` (only with ``passive``): ``w -> port_effort`` is the rendered
        impedance :math:`Z(s)`.

    Parameters
    ----------
    stiffness_ratio : float or None
        :math:`R = Z_d / K_s` (>= 0), with :math:`K_s` of ``params``.
    desired_stiffness : float, optional
        :math:`K_d` in N·m/rad instead of ``stiffness_ratio`` (for a perturbed
        plant, whose spring is not the nominal one, :math:`K_d` stays put).
    passive : {None, "band", "all"}
        Require the rendered port to be passive (:math:`\\hat Z = Z/s`
        positive real) on the interaction band or at all frequencies
        (:class:`~hinfblocks.synthesis.sof.problem.PassivityBound` on
        ``w -> port_effort``; the plant then carries that output).
    band_hz : float
        Interaction band :math:`\\omega_l / 2\\pi` in Hz (5 Hz in the paper).
    decay : float
        Decay margin σ (rad/s) on the SEA loop poles (roots of
        :math:`1 - (K_1 - K_2) G_1 = 0`); the weight's pole is not counted.
    gamma : float, optional
        Starting level :math:`\\gamma_e` of :math:`|T_{w\\tilde e}|` on the band.
    effort_bound : float, optional
        :math:`\\gamma_u` of eq. (4), rad/s per rad, on the same band.
    waterbed_bound, waterbed_hz : float, optional
        :math:`|T_{we}(j\\omega)| \\le` ``waterbed_bound`` (N·m/rad) for
        :math:`|\\omega| \\ge 2\\pi` ``waterbed_hz``.
    params : SeaParameters, optional
        :math:`K_s` and :math:`G_1`; the paper's by default.
    weight : tuple or transfer-function object, optional
        :math:`W_e(s)`: a ``(numerator, denominator)`` pair, a python-control or SciPy
        transfer function; proper and stable (a ValueError otherwise). Default the
        paper's :math:`(s + 60)/(s + 0.3)` (eq. 29).

    Examples
    --------
    >>> sea = SeaParameters(0.1, (-0.2, -500.0), (1.0, 120.0, 8000.0, 2000.0))
    >>> problem = sea_problem(0.6, params=sea, weight=([1, 30], [1, 0.1]), band_hz=8)
    >>> problem.objective.name, round(problem.objective.range.omega1, 4)
    ('gamma_e', 50.2655)
    """
    if not is_real_number(band_hz):
        raise TypeError(f"band_hz must be a number of Hz; got {type(band_hz).__name__}")
    if not (np.isfinite(band_hz) and band_hz > 0):
        raise ValueError(f"band_hz must be a positive finite frequency in Hz; got {band_hz}")
    if passive not in (None, *PASSIVE_BANDS):
        raise ValueError(f"passive must be None or one of {PASSIVE_BANDS}; got {passive!r}")
    weight_numerator, weight_denominator = weight_coefficients(
        weight if weight is not None else (WEIGHT_NUMERATOR, WEIGHT_DENOMINATOR))
    plant = sea_generalized_plant(desired_stiffness, stiffness_ratio=stiffness_ratio,
                                  params=params, weight_numerator=weight_numerator,
                                  weight_denominator=weight_denominator,
                                  port=passive is not None)
    omega_l = 2 * np.pi * band_hz
    objective = GainBound("e_tilde", "w", FrequencyRange.low(omega_l), gamma, "gamma_e")
    constraints = []
    if effort_bound is not None:
        constraints.append(GainBound("u_out", "w", FrequencyRange.low(omega_l), effort_bound,
                                     "gamma_u"))
    if (waterbed_bound is None) != (waterbed_hz is None):
        raise ValueError("give both waterbed_bound and waterbed_hz, or neither; got "
                         f"waterbed_bound={waterbed_bound}, waterbed_hz={waterbed_hz}")
    if waterbed_bound is not None:
        constraints.append(GainBound("e_out", "w", FrequencyRange.high(2 * np.pi * waterbed_hz),
                                     waterbed_bound, "gamma_we_high"))
    ports = ()
    if passive is not None:
        rng = FrequencyRange.low(omega_l) if passive == "band" else FrequencyRange.full()
        ports = (PassivityBound(PORT_EFFORT, "w", rng, f"passive_{passive}"),)
    return SofProblem(plant, objective, tuple(constraints), DecayMargin(decay), passivity=ports)

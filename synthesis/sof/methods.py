"""The entry points of static output feedback: a method by name, and a generic front.

:func:`sof_design` runs one of :data:`METHODS` on a
:class:`~hinfblocks.synthesis.sof.problem.SofProblem`; the names are those the
command line accepts (``hinfblocks sea design --method``). :func:`sof_problem` states a
problem on any plant from signal names and a band, and :func:`sof_synthesis` solves it:

.. math::

    \\min_K \\; \\gamma \\quad \\text{s.t.} \\quad
    \\sigma_{\\max}\\big(T_{zw}(j\\omega)\\big) \\le \\gamma \\ \\ (\\omega \\in \\Omega),
    \\qquad \\text{the constraints' bounds}, \\qquad u = K y,

on a plant whose measurement may see the control directly (:math:`D_{22} \\ne 0`): the
loop is then shifted, :math:`\\tilde K = K (I - D_{22} K)^{-1}` is designed on the plant
with :math:`D_{22} = 0` (the same closed loop), and :math:`K = \\tilde K (I + D_{22}
\\tilde K)^{-1}` is re-verified on the original plant.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import VerificationError
from ..lmi.gkyp import range_peak
from ..systems.frequency_range import FrequencyRange
from ..systems.lti import StateSpace, is_stable
from ..systems.plant import WELL_POSEDNESS_RCOND, GeneralizedPlant, lft_lower
from .lab import lab_checks
from .problem import DecayMargin, GainBound, SofProblem
from .refine import refined_synthesis
from .two_step import full_frequency_synthesis, two_step_synthesis
from .verify import SofResult, channel_system

__all__ = ["METHODS", "SHIFT_RTOL", "sof_design", "sof_problem", "sof_synthesis"]

#: The method names: the two-step heuristic, the heuristic then local refinement,
#: and the full-frequency H∞ baseline (the heuristic with the objective on every frequency).
METHODS = ("paper", "refined", "full-frequency")

#: Relative agreement asked of the band peaks of a loop-shifted design on the original
#: plant and on the shifted one: the two closed loops are the same system, their matrices
#: differ only by the rounding of :math:`(I + D_{22}\tilde K)^{-1}` (well conditioned,
#: see ``WELL_POSEDNESS_RCOND``), far below this.
SHIFT_RTOL = 1e-7
#: Absolute part of that comparison, for objectives cancelled to rounding (peaks ~1e-16).
SHIFT_ATOL = 1e-14


def sof_design(problem: SofProblem, method: str = "refined",
               gamma: float | None = None) -> SofResult:
    """Run the method ``method`` of :data:`METHODS` on ``problem``.

    Parameters
    ----------
    problem : SofProblem
    method : {"paper", "refined", "full-frequency"}
        ``"paper"``: :func:`~hinfblocks.synthesis.sof.two_step.two_step_synthesis`;
        ``"refined"``: :func:`~hinfblocks.synthesis.sof.refine.refined_synthesis`;
        ``"full-frequency"``: :func:`~hinfblocks.synthesis.sof.two_step.full_frequency_synthesis`.
    gamma : float, optional
        Starting level of the heuristic.

    Examples
    --------
    >>> from hinfblocks.synthesis.lmi.gkyp import FrequencyRange
    >>> from hinfblocks.synthesis.sof.problem import GainBound
    >>> from hinfblocks.synthesis.systems.plant import GeneralizedPlant
    >>> plant = GeneralizedPlant.from_blocks(
    ...     [[-1.0]], B={"w": [[1.0]], "u": [[1.0]]}, C={"z": [[1.0]], "y": [[1.0]]},
    ...     D={("z", "u"): [[0.1]]}, inputs=[("w", 1), ("u", 1)], outputs=[("z", 1), ("y", 1)])
    >>> result = sof_design(SofProblem(plant, GainBound("z", "w", FrequencyRange.full())))
    >>> bool(result.certified and result.verified_value <= result.design_level)
    True
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}; got {method!r}")
    if method == "paper":
        return two_step_synthesis(problem, gamma)
    if method == "full-frequency":
        return full_frequency_synthesis(problem, gamma)
    return refined_synthesis(problem, gamma=gamma)


def _frequency_range(band, sample_time: float | None, what: str) -> FrequencyRange:
    """``None`` (every frequency), a :class:`FrequencyRange` or ``(low, high)`` rad/s, in
    the plant's domain (a continuous band of a sampled plant is sampled)."""
    expected = (f"{what} must be None (every frequency), a FrequencyRange or a (low, high) "
                "pair in rad/s")
    if band is None:
        band = FrequencyRange.full()
    elif not isinstance(band, (FrequencyRange, str)) and np.shape(band) == (2,):
        try:
            low, high = (float(edge) for edge in band)
        except (TypeError, ValueError) as error:
            raise TypeError(f"{expected}; got {band!r}") from error
        if low == 0 and high == np.inf:
            band = FrequencyRange.full()
        elif low == 0:
            band = FrequencyRange.low(high)
        elif high == np.inf:
            band = FrequencyRange.high(low)
        else:
            band = FrequencyRange.middle(low, high)
    elif not isinstance(band, FrequencyRange):
        raise TypeError(f"{expected}; got {type(band).__name__}")
    if sample_time is not None and not band.discrete:
        band = band.sampled(sample_time)
    return band


def _gain_bound(goal, band, sample_time: float | None, what: str) -> GainBound:
    """A :class:`GainBound` from itself, ``(output, input)`` or ``(output, input, bound[,
    band])``."""
    if isinstance(goal, GainBound):
        if band is not None:
            raise ValueError(f"{what} is a GainBound with its own range; give no band beside it")
        return goal
    if not isinstance(goal, (tuple, list)) or len(goal) not in (2, 3, 4):
        raise TypeError(f"{what} must be a GainBound or an (output, input[, bound[, band]]) "
                        f"tuple of signal names; got {goal!r}")
    output, inputs, bound, own_band = (*goal, None, None)[:4]
    if own_band is not None:
        band = own_band
    return GainBound(output, inputs, _frequency_range(band, sample_time, what), bound)


def sof_problem(plant: GeneralizedPlant, objective=("z", "w"), band=None, *, constraints=(),
                decay=None, measured: str = "y", control: str = "u", passivity=(),
                min_margin: float | None = None,
                max_gain: float | None = None) -> SofProblem:
    """A static output-feedback problem ``u = K y`` on ``plant``, goals given by signal names.

    .. math::

        \\sigma_{\\max}\\big(T_{zw}(j\\omega)\\big) \\le \\gamma \\ \\text{on the band}
        \\ (\\text{minimized}), \\qquad
        \\sigma_{\\max}\\big(T_{z_k w_k}(j\\omega)\\big) \\le \\gamma_k \\ \\text{on their bands}.

    Parameters
    ----------
    plant : GeneralizedPlant
        With :math:`D_{22} = 0` (:func:`sof_synthesis` also takes :math:`D_{22} \\ne 0`).
        A plant of another library: ``GeneralizedPlant.from_system(...)`` first.
    objective : GainBound or (output, input)
        The channel whose peak :math:`\\gamma` is minimized; names are str or tuples of str.
    band : None, FrequencyRange or (low, high)
        Where the objective counts, rad/s: ``None`` every frequency, ``(0, w)`` low,
        ``(w1, w2)`` middle, ``(w, inf)`` high. A continuous band on a sampled plant is
        sampled at the plant's ``dt``.
    constraints : sequence of GainBound or (output, input, bound[, band])
        Fixed-level bounds (``band`` as above, default every frequency).
    decay : None, float or DecayMargin
        The decay margin σ in rad/s (``None``: the problem's default, see
        :data:`~hinfblocks.synthesis.sof.problem.DEFAULT_DECAY_RTOL`).
    measured, control : str
        The names of ``y`` and ``u``.
    passivity, min_margin, max_gain
        As :class:`~hinfblocks.synthesis.sof.problem.SofProblem`.

    Raises
    ------
    TypeError
        A plant that is not a :class:`GeneralizedPlant`, or goals of the wrong kind.
    ValueError
        Unknown signal names, bad bands or bounds (from :class:`SofProblem`).
    """
    if not isinstance(plant, GeneralizedPlant):
        raise TypeError(f"plant must be a GeneralizedPlant; got {type(plant).__name__}: build "
                        "it with GeneralizedPlant.from_system(system, nmeas=..., ncon=...) or "
                        "GeneralizedPlant.from_matrices(A, B1, B2, ...)")
    dt = plant.system.dt
    if isinstance(constraints, (GainBound, str)) or (
            isinstance(constraints, tuple) and constraints and isinstance(constraints[0], str)):
        raise TypeError("constraints must be a sequence of bounds (each a GainBound or an "
                        f"(output, input, bound[, band]) tuple); got {constraints!r}")
    bounds = tuple(_gain_bound(goal, None, dt, f"constraint {i}")
                   for i, goal in enumerate(constraints))
    if decay is not None and not isinstance(decay, DecayMargin):
        decay = DecayMargin(decay)
    return SofProblem(plant, _gain_bound(objective, band, dt, "objective"), bounds,
                      decay if decay is not None else DecayMargin(), measured, control,
                      tuple(passivity), min_margin, max_gain)


def _zero_d22(plant: GeneralizedPlant, measured: str, control: str) -> GeneralizedPlant:
    """``plant`` with its ``control -> measured`` feedthrough set to zero."""
    D = plant.system.D.copy()
    D[plant.output_slice(measured), plant.input_slice(control)] = 0.0
    s = plant.system
    return dataclasses.replace(plant, system=StateSpace(s.A, s.B, s.C, D, s.dt))


def _unshifted(result: SofResult, plant: GeneralizedPlant, problem: SofProblem,
               D22: np.ndarray) -> SofResult:
    """The design :math:`\\tilde K` of the shifted plant as :math:`K = \\tilde K(I + D_{22}
    \\tilde K)^{-1}` on ``plant``, re-verified there (poles, every bound's band peak)."""
    K_shifted = result.gain
    well_posed = np.eye(D22.shape[0]) + D22 @ K_shifted
    if np.linalg.cond(well_posed) * WELL_POSEDNESS_RCOND > 1:
        raise VerificationError(
            f"the shifted gain {K_shifted.tolist()} makes I + D22 K~ singular: no static gain "
            "on the original plant realizes it; relax the bounds or cap the gain (max_gain)")
    K = K_shifted @ np.linalg.inv(well_posed)
    if problem.max_gain is not None and np.linalg.norm(K, 2) > problem.max_gain:
        raise VerificationError(
            f"the gain {K.tolist()} of the original plant has |K|_2 = {np.linalg.norm(K, 2):.6g} "
            f"> max_gain = {problem.max_gain:g} (its shifted gain K~ met the cap)")
    closed = lft_lower(plant, K, problem.measured, problem.control)
    poles = closed.system.poles()
    if not is_stable(poles, problem.sample_time):
        raise VerificationError(f"the gain {K.tolist()} destabilizes the original plant "
                                "though K~ stabilizes the shifted one (ill-conditioned shift)")
    for bound, check in zip(problem.bounds, result.checks, strict=True):
        peak = range_peak(channel_system(closed, bound), bound.range).value
        if abs(peak - check.peak) > SHIFT_RTOL * check.peak + SHIFT_ATOL:
            raise VerificationError(
                f"{bound.name}: band peak {peak:.10g} on the original plant but "
                f"{check.peak:.10g} on the shifted one: the loop shift is ill-conditioned here")
    note = ("D22 != 0: the loop was shifted; K~ = K(I - D22 K)^-1 was designed and certified "
            "on the plant with D22 = 0 (the same closed loop), K re-verified on the original "
            "plant; margins are those of K~")
    return dataclasses.replace(result, controller=K, closed_loop=closed, poles=poles,
                               notes=(*result.notes, note))


def sof_synthesis(plant: GeneralizedPlant, objective=("z", "w"), band=None, *, constraints=(),
                  decay=None, method: str = "refined", measured: str = "y", control: str = "u",
                  gamma: float | None = None, passivity=(), min_margin: float | None = None,
                  max_gain: float | None = None, rate_hz: float | None = None) -> SofResult:
    """A verified static gain ``u = K y`` for any plant, goals given by signal names.

    States the problem with :func:`sof_problem` (same arguments) and runs ``method`` of
    :data:`METHODS` (:func:`sof_design`). A plant with :math:`D_{22} \\ne 0` is designed
    by loop shifting (module docstring): the result's ``controller`` is the gain of the
    original plant and its ``closed_loop`` that plant's :math:`F_l(P, K)`.

    Parameters
    ----------
    plant, objective, band, constraints, decay, measured, control, passivity, min_margin,
    max_gain
        As :func:`sof_problem`.
    method : {"paper", "refined", "full-frequency"}
    gamma : float, optional
        Starting level of the heuristic.
    rate_hz : float, optional
        The controller rate (Hz) at which the result's ``lab`` checks the zero-order-hold loop
        (:func:`~hinfblocks.synthesis.sof.lab.lab_checks`); default: not checked.

    Returns
    -------
    SofResult
        ``verified_value``: the objective's verified band peak (the closed-loop
        :math:`H_\\infty` norm for the full band).

    Examples
    --------
    >>> import hinfblocks.synthesis.systems.plant as pl
    >>> plant = pl.GeneralizedPlant.from_matrices(
    ...     [[0.0, 1.0], [-2.0, -0.5]], B1=[[0.0], [1.0]], B2=[[0.0], [1.0]],
    ...     C1=[[1.0, 0.0], [0.0, 0.0]], C2=[[1.0, 0.0]], D12=[[0.0], [0.1]])
    >>> design = sof_synthesis(plant, ("z", "w"))
    >>> design.certified, design.stable, design.gain.shape
    (True, True, (1, 1))
    """
    if not isinstance(plant, GeneralizedPlant):
        sof_problem(plant)  # raises the TypeError that says how to build one
    D22 = plant.D(measured, control)
    shifted = _zero_d22(plant, measured, control) if np.any(D22 != 0) else plant
    problem = sof_problem(shifted, objective, band, constraints=constraints, decay=decay,
                          measured=measured, control=control, passivity=passivity,
                          min_margin=min_margin, max_gain=max_gain)
    result = sof_design(problem, method, gamma)
    if rate_hz is not None:
        result = dataclasses.replace(result, lab=lab_checks(problem, result.gain, rate_hz))
    return result if shifted is plant else _unshifted(result, plant, problem, D22)

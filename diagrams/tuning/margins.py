"""Gain and phase margins of the loop opened at a margin goal's analysis point.

A :class:`~.goals.MarginGoal` is designed as a sensitivity bound (a gain goal from the point
to itself); after tuning, the loop opened at the point (:func:`~.linearize.loop_at`, or for
sampled blocks :func:`~.sampled.opened_at_point` behind the hold) gives the classical margins
(:func:`loop_margins`, python-control's crossings plus, for a discrete loop, those at
:math:`z = \\pm 1`: :func:`real_axis_crossings`), reported with the goal's check and
required to be at least the goal's (:func:`margins_met`).
"""

from __future__ import annotations

import numpy as np

from ...synthesis.systems.lti import StateSpace
from ...synthesis.systems.plant import GeneralizedPlant
from .goals import MarginGoal
from .linearize import CONTROL, MEASUREMENT, injection_name, loop_at, measurement_name
from .sampled import opened_at_point, sampled_closed_loop

__all__ = ["MARGIN_RTOL", "check_sampled_margins", "loop_margins", "margin_point",
           "margins_at_point", "margins_met", "real_axis_crossings", "sampled_margins"]

#: Margins computed on the opened loop may fall short of those asked by this much (relative;
#: the crossing frequencies are roots of the loop's polynomials, accurate to about 1e-9 for
#: the loops here, and the upward gain margin and the phase margin follow from the verified
#: sensitivity bound).
MARGIN_RTOL = 1e-6


def margins_at_point(diagram, ad, context, sources, goal) -> dict | None:
    """The classical margins (:func:`loop_margins`) of the loop opened at a margin goal's
    single-channel analysis point (:func:`~.linearize.loop_at`), or None for other goals."""
    point = margin_point(sources, goal)
    return None if point is None else loop_margins(loop_at(diagram, context, point, ad))


def check_sampled_margins(plants, goals) -> None:
    """A ValueError for a margin goal on a sampled loop whose cut plant passes a tuned block's
    output straight to a tuned block's input (:math:`D_{yu} \ne 0`, the one-sample delay of
    :func:`~hinfblocks.synthesis.systems.bilinear.zoh_delayed_plant`): the loop opened at a
    point on that path would need the point's own signal delayed like the held output, which
    the opened loop does not model yet (its margins would be the undelayed loop's, larger than
    the true ones)."""
    margins = [g.name for g in goals if isinstance(g, MarginGoal)]
    if margins and any(np.any(p.D(MEASUREMENT, CONTROL)) for p in plants):
        raise ValueError(f"the margin goals {margins} are not available on a sampled loop whose "
                         "plant passes a tuned block's output straight to a tuned block's input "
                         "(a feedthrough D_yu, or a sampled cascade): that path is a one-sample "
                         "delay, and the loop opened at a point on it is not modelled yet; ask "
                         "a gain goal on the sensitivity instead, or put dynamics on the path")


def sampled_margins(cut: GeneralizedPlant, gain: StateSpace, period: float, sources,
                     goal) -> dict | None:
    r"""The classical margins (:func:`loop_margins`, on the unit circle) of the discrete loop
    opened at a margin goal's single-channel analysis point, or None for other goals: the
    cut plant opened there (:func:`~.sampled.opened_at_point`) behind the hold, the opened
    signal :math:`\xi` held like every input, closed with the blocks' discrete law ``gain``:
    :math:`L_r(z)` from :math:`\xi_k` to the returning signal's samples. Exact for a point
    on a sampled block's input or output (the plant having no feedthrough :math:`D_{yu}`:
    :func:`check_sampled_margins`); elsewhere the held-injection model (:mod:`~.sampled`).
    The phase crossovers at :math:`z = \pm 1` are added (:func:`real_axis_crossings`)."""
    point = margin_point(sources, goal)
    if point is None:
        return None
    w, z = injection_name(point.name), measurement_name(point.name)
    opened = sampled_closed_loop(opened_at_point(cut, w, z), gain, period, MEASUREMENT,
                                 CONTROL)
    return loop_margins(opened.subsystem([z], [w]))


def margin_point(sources, goal):
    """A margin goal's analysis point when it has one channel (the margins are SISO), else
    None (and for other goals)."""
    if not isinstance(goal, MarginGoal):
        return None
    point = next(p for p in sources if p.name == goal.source)
    return point if point.kind == "analysis" and point.size == 1 else None


def margins_met(margins: dict | None, goal) -> bool:
    """Whether the opened loop's margins are at least the goal's (True without margins)."""
    return margins is None or (
        margins["gain_margin_db"] >= goal.gain_margin_db * (1 - MARGIN_RTOL)
        and margins["phase_margin_deg"] >= goal.phase_margin_deg * (1 - MARGIN_RTOL))


def loop_margins(opened: StateSpace) -> dict:
    """The classical margins of an opened loop :math:`L_r` (the returning signal per unit of
    the opened one; continuous, or discrete with ``dt``: then on the unit circle, frequencies
    in rad/s up to Nyquist), from python-control's ``stability_margins`` (an independent
    computation: the crossings of the opened loop's frequency response) of :math:`L = -L_r`.

    ``gain_margin_db``: the smallest gain increase (> 1) that destabilizes the loop, in dB (inf
    if none); ``gain_reduction_db``: the smallest decrease (< 1), as a positive number of dB (inf
    if none: a conditionally stable loop, a PID on a double integrator, has one);
    ``phase_margin_deg``: the smallest phase margin over the gain crossovers, as the distance
    of the crossover's phase from -180 deg either way (python-control's signed value, in
    [-180, 180), is negative at a crossover with phase lead, e.g. +70 deg: 110 deg of lead
    reach -180 before 250 of lag; a sampled loop's velocity feedback has one). The sensitivity
    bound guarantees the increase and the phase margin both ways
    (:func:`~.goals.sensitivity_bound`: :math:`|1 + L| \\ge 1/M_s`), the ones checked.
    """
    import control  # python-control, only where a margin goal asks (its import is slow)

    loop = control.ss(opened.A, -opened.B, opened.C, -opened.D,
                      0 if opened.dt is None else opened.dt)  # L = -L_r
    gms, pms, _, wpcs, wgcs, _ = (np.atleast_1d(np.asarray(v, float)) for v in
                                  control.stability_margins(loop, returnall=True))
    if opened.dt is not None:  # python-control skips a crossing at z = -1 (and z = 1)
        gms, wpcs = real_axis_crossings(opened, gms, wpcs)
    up, down = gms > 1, (gms > 0) & (gms < 1)
    pms = np.abs(pms)
    k_up = int(np.argmin(np.where(up, gms, np.inf))) if up.any() else None
    return {"gain_margin_db": 20.0 * np.log10(gms[k_up]) if k_up is not None else np.inf,
            "gain_reduction_db": -20.0 * np.log10(gms[down].max()) if down.any() else np.inf,
            "phase_margin_deg": float(pms.min()) if pms.size else np.inf,
            "phase_crossover": float(wpcs[k_up]) if k_up is not None else np.nan,
            "gain_crossover": float(wgcs[int(np.argmin(pms))]) if pms.size else np.nan}


def real_axis_crossings(opened: StateSpace, gms: np.ndarray, wpcs: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
    """``(gms, wpcs)`` with the discrete loop's (``opened`` = :math:`L_r`, :math:`L = -L_r`)
    phase crossovers at :math:`z = 1` and
    :math:`z = -1` (Nyquist) added: there :math:`L(z)` is real, and where it is negative
    (and finite: not a pole) the gain :math:`-1/L(z)` puts a closed-loop pole on the unit
    circle at that point, a margin python-control's crossing search does not report at the
    circle's ends (:math:`L = 0.2/(z + 0.5)`: :math:`L(-1) = -0.4`, margin 2.5, none
    reported)."""
    gms, wpcs = list(gms), list(wpcs)
    for z, omega in ((1.0, 0.0), (-1.0, np.pi / float(opened.dt))):
        try:
            with np.errstate(all="ignore"):
                value = complex(-opened.evaluate(z)[0, 0])
        except np.linalg.LinAlgError:  # a pole at z: no finite crossing there
            continue
        if np.isfinite(value) and value.real < 0 and not any(
                np.isclose(w, omega, rtol=1e-9, atol=1e-12) for w in wpcs):
            gms.append(-1.0 / value.real)
            wpcs.append(omega)
    return np.asarray(gms, float), np.asarray(wpcs, float)

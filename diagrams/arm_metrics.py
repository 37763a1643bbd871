"""Tracking metrics of a logged joint: RMS error, step overshoot, 10-90% rise time, peak torque."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SETTLING_BAND", "JointMetrics", "joint_metrics"]

#: Settling band, as a fraction of the step: the usual 2% criterion.
SETTLING_BAND = 0.02


@dataclass(frozen=True)
class JointMetrics:
    """Metrics of one joint over a run.

    Attributes
    ----------
    rms_error : float
        :math:`\\sqrt{\\tfrac{1}{T}\\int_0^T (\\theta_d - \\theta)^2\\,dt}` (trapezoidal), rad.
    max_abs_torque : float
        :math:`\\max |\\tau|`, N·m.
    overshoot_percent : float or None
        Largest overshoot past the new level over the reference steps, in % of
        the step (``None`` for a joint without steps).
    rise_time_s : float or None
        Mean 10-90% rise time over the steps, s (``nan`` if a step never
        reached 90% before the next one; ``None`` without steps).
    steps : int
        Number of reference steps measured.
    settling_time_s : float or None
        Mean over the steps of the time from the step until the angle stays within
        :data:`SETTLING_BAND` of the step of the new level, s (``nan`` if a step never
        settled before the next one; ``None`` without steps).
    """

    rms_error: float
    max_abs_torque: float
    overshoot_percent: float | None
    rise_time_s: float | None
    steps: int
    settling_time_s: float | None = None

    def to_dict(self) -> dict:
        def clean(v):
            return None if v is None or not np.isfinite(v) else float(v)

        return {"rms_error_rad": float(self.rms_error), "max_abs_torque_Nm": self.max_abs_torque,
                "overshoot_percent": clean(self.overshoot_percent),
                "rise_time_s": clean(self.rise_time_s), "steps": self.steps,
                "settling_time_s": clean(self.settling_time_s)}


def _first_crossing(t, progress, level) -> float:
    above = np.nonzero(progress >= level)[0]
    if above.size == 0:
        return np.nan
    i = above[0]
    if i == 0:
        return float(t[0])
    # Linear interpolation between the samples around the crossing.
    t0, t1, p0, p1 = t[i - 1], t[i], progress[i - 1], progress[i]
    return float(t0 + (level - p0) * (t1 - t0) / (p1 - p0))


def joint_metrics(t, reference, angle, torque, switch_times=None) -> JointMetrics:
    """Metrics of one joint from logged samples (any spacing; the RMS is time-weighted).

    For each reference step at ``switch_times[i]`` from level :math:`a` to
    :math:`b` (read off the reference just before and after), the progress
    :math:`(\\theta - a)/(b - a)` on the window up to the next step gives the
    overshoot :math:`\\max(\\text{progress}) - 1` and the times it first
    reaches 0.1 and 0.9.
    """
    t, reference = np.asarray(t, float), np.asarray(reference, float)
    angle, torque = np.asarray(angle, float), np.asarray(torque, float)
    rms = float(np.sqrt(np.trapezoid((reference - angle) ** 2, t) / (t[-1] - t[0])))
    peak = float(np.max(np.abs(torque)))
    if switch_times is None or len(switch_times) == 0:
        return JointMetrics(rms, peak, None, None, 0)
    edges = list(switch_times) + [t[-1]]
    overshoots, rises, settles = [], [], []
    for start, end in zip(edges[:-1], edges[1:], strict=True):
        before = reference[t < start]
        window = (t >= start) & (t < end)
        if before.size == 0 or window.sum() < 3:
            continue
        a, b = before[-1], reference[window][-1]
        if abs(b - a) < 1e-12:
            continue
        progress = (angle[window] - a) / (b - a)
        tw = t[window]
        overshoots.append(max(0.0, float(progress.max()) - 1.0) * 100.0)
        rises.append(_first_crossing(tw, progress, 0.9) - _first_crossing(tw, progress, 0.1))
        settles.append(_settling_time(tw, progress, start))
    if not overshoots:
        return JointMetrics(rms, peak, None, None, 0)
    return JointMetrics(rms, peak, float(max(overshoots)), float(np.mean(rises)), len(overshoots),
                        float(np.mean(settles)))


def _settling_time(t, progress, start: float) -> float:
    """Time from ``start`` after which ``|progress - 1| <= SETTLING_BAND`` to the window's end
    (``nan`` if the last sample is outside the band)."""
    outside = np.nonzero(np.abs(progress - 1.0) > SETTLING_BAND)[0]
    if outside.size == 0:
        return float(t[0] - start)
    if outside[-1] == progress.size - 1:
        return np.nan
    return float(t[outside[-1] + 1] - start)

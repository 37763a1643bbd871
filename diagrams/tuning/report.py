"""The goal views of a tuning: one panel per goal and operating point, like systune's.

A gain goal's panel is :math:`\\sigma_{\\max}` of its checked closed-loop channel (the tuned
diagram linearized again, weight included) over its band and a decade either side, with the
bound (or, for the soft goal, the achieved peak) and the band marked; a decay goal's panel is the
closed loop's poles with the line :math:`\\mathrm{Re}\\,s = -\\sigma`, a damping goal's the poles
with the sector's edges :math:`\\arg(-s) = \\pm\\arccos\\zeta`. A sampled check's poles are
:math:`z`: a decay goal's against the disk :math:`|z| = e^{-\\sigma T}`, a damping goal's
against the spiral :math:`z = e^{(-\\zeta \\pm j\\sqrt{1 - \\zeta^2})\\,\\omega_n T}` of constant
damping (the sector's edges sampled), with the unit circle.
"""

from __future__ import annotations

import numpy as np

from ...synthesis.systems.lti import continuous_equivalent
from ...synthesis.systems.norms import sigma_max_on
from .tuner import GoalCheck, TuningResult

__all__ = ["PLOT_POINTS", "SAMPLED_PLOT_DECADES", "goal_curve", "plot_goals"]

#: Frequencies of a gain goal's curve (log-spaced), plus its peak's.
PLOT_POINTS = 400
#: A sampled check's curve starts at least this many decades below its Nyquist frequency
#: (where its band and poles start higher): a held loop's response at low frequency is its
#: DC value, and three decades show where it leaves it.
SAMPLED_PLOT_DECADES = 3


def goal_curve(check: GoalCheck) -> tuple[np.ndarray, np.ndarray]:
    """``(ω in rad/s, σ_max)`` of a gain goal's checked channel over its band and a decade
    either side (the poles' decades for an unbounded band), the band's finite edges and the
    peak frequency included (a log axis leaves out ω = 0; a peak at ω = ∞, the feedthrough's,
    is the curve's right end approached). A sampled check's discrete channel is drawn on the
    unit circle, :math:`z = e^{j\\omega T}`, up to the Nyquist frequency :math:`\\pi/T`."""
    lo, hi = check.band
    T = check.sample_time
    with np.errstate(divide="ignore", invalid="ignore"):  # a deadbeat pole z = 0: s = -inf
        moduli = np.abs(continuous_equivalent(check.system.poles(), T))
    moduli = moduli[np.isfinite(moduli) & (moduli > 0)]
    bottom = lo / 10 if lo > 0 else (moduli.min() / 100 if moduli.size else 1e-2)
    top = hi * 10 if np.isfinite(hi) else (moduli.max() * 100 if moduli.size else 1e2)
    if T is not None:
        top = np.pi / T
        bottom = min(bottom, top / 10.0 ** SAMPLED_PLOT_DECADES)
    extra = [w for w in (lo, hi, check.where) if np.isfinite(w) and w <= top]
    omega = np.unique(np.concatenate([np.geomspace(bottom, top, PLOT_POINTS), extra]))
    if T is not None:
        return omega, check.system.sigma_max(omega)
    return omega, sigma_max_on(check.system, omega)


def plot_goals(result: TuningResult, path=None):
    """A figure with one panel per goal check; written to ``path`` (PNG, PDF, ...) if given.

    Returns the Matplotlib figure.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    checks = result.checks
    figure = Figure(figsize=(6.4, 2.6 * len(checks)))
    FigureCanvasAgg(figure)  # draws without touching the process's pyplot backend
    axes = figure.subplots(len(checks), 1, squeeze=False)
    for ax, check in zip(axes[:, 0], checks, strict=True):
        if check.kind in ("gain", "passivity"):  # a passivity check: its scattering's σ_max
            _gain_panel(ax, check)
        else:
            _pole_panel(ax, check)
        verdict = "met" if check.met else "NOT MET"
        ax.set_title(f"{check.goal} (operating point {check.operating_point}): {verdict}",
                     fontsize=9)
    figure.tight_layout()
    if path is not None:
        figure.savefig(path, dpi=120)
    return figure


def _gain_panel(ax, check: GoalCheck) -> None:
    omega, sigma = goal_curve(check)
    positive = omega > 0
    ax.loglog(omega[positive], sigma[positive], label="σ_max")
    level = check.required if check.required is not None else check.achieved
    ax.axhline(level, color="tab:red", linestyle="--",
               label="bound" if check.required is not None else "achieved peak")
    lo, hi = check.band
    ax.axvspan(max(lo, omega[positive][0]), min(hi, omega[-1]), color="tab:gray", alpha=0.15,
               label="band")
    ax.set_xlabel("ω (rad/s)")
    ax.legend(fontsize=7)


def _pole_panel(ax, check: GoalCheck) -> None:
    poles = check.poles if check.poles is not None else np.zeros(0)
    ax.plot(poles.real, poles.imag, "x", label="closed-loop poles")
    if check.kind == "decay" and check.sample_time is not None:  # the disk |z| <= e^{-σT}
        radius = np.exp(-check.required * check.sample_time)
        angle = np.linspace(0.0, 2 * np.pi, 361)
        ax.plot(radius * np.cos(angle), radius * np.sin(angle), color="tab:red",
                linestyle="--", label="|z| = exp(-σT)")
        ax.set_aspect("equal")
        ax.set_xlabel("Re z")
        ax.set_ylabel("Im z")
        ax.legend(fontsize=7)
        return
    if check.sample_time is not None:  # damping: the spiral of ζ on ln(z)/T, |arg z| <= π
        angle = np.linspace(0.0, np.pi, 181)
        radius = np.exp(-angle * check.required / np.sqrt(1.0 - check.required ** 2))
        circle = np.linspace(0.0, 2 * np.pi, 361)
        ax.plot(np.cos(circle), np.sin(circle), color="tab:gray", linewidth=0.5)
        for sign in (1.0, -1.0):
            ax.plot(radius * np.cos(angle), sign * radius * np.sin(angle), color="tab:red",
                    linestyle="--", label=f"damping {check.required:g}" if sign > 0 else None)
        ax.set_aspect("equal")
        ax.set_xlabel("Re z")
        ax.set_ylabel("Im z")
        ax.legend(fontsize=7)
        return
    if check.kind == "decay":
        ax.axvline(-check.required, color="tab:red", linestyle="--", label="Re s = -σ")
    else:  # the sector's edges, arg(-s) = ±arccos ζ, out to the farthest pole
        reach = float(np.abs(poles).max(initial=1.0))
        angle = np.arccos(check.required)
        ax.plot(-reach * np.cos(angle) * np.array([0, 1]),
                reach * np.sin(angle) * np.array([0, 1]), color="tab:red", linestyle="--",
                label=f"damping {check.required:g}")
        ax.plot(-reach * np.cos(angle) * np.array([0, 1]),
                -reach * np.sin(angle) * np.array([0, 1]), color="tab:red", linestyle="--")
    ax.set_xlabel("Re s (1/s)")
    ax.set_ylabel("Im s (rad/s)")
    ax.legend(fontsize=7)

"""Figures drawn by the command line (matplotlib, Agg backend: no screen needed).

Each function returns a matplotlib figure; the caller saves it through
:class:`~hinfblocks.cli.output.OutputFiles` (atomically, at the output's DPI).
"""

from __future__ import annotations

import matplotlib
import numpy as np

from ..synthesis.models.sea.model import BAND_HZ, SPRING_STIFFNESS, closed_loop_responses

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

__all__ = ["chirp_figure", "error_magnitude_figure", "impedance_figure"]

#: Frequencies of the Bode-like figures, rad/s (0.1 to 2000 rad/s, log-spaced).
FIGURE_OMEGA = np.geomspace(0.1, 2000, 4000)


def chirp_figure(result, extra_errors: dict | None = None):
    """The Fig. 3 panels of Yu & Zou (2019): τ_d and τ_h, the error e, the command ω_d.

    ``extra_errors`` maps a label to ``(time, error)`` drawn on the error panel
    (e.g. the full-frequency design's error, as the paper overlays it). A
    saturated run also shows the applied speed; a diverged one says where it stopped.
    """
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    axes[0].plot(result.time, result.tau_d, label=r"$\tau_d$ (desired)")
    axes[0].plot(result.time, result.tau_h, "--", label=r"$\tau_h$ (actual)")
    axes[0].set_ylabel("torque (N·m)")
    axes[0].legend(loc="upper left")
    axes[1].plot(result.time, result.error, label="e")
    for label, (time, error) in (extra_errors or {}).items():
        axes[1].plot(time, error, alpha=0.7, label=label)
    axes[1].set_ylabel("error e (N·m)")
    axes[1].legend(loc="upper left")
    axes[2].plot(result.time, result.omega_d, label=r"$\omega_d$ (commanded)")
    if result.speed_limit is not None:
        axes[2].plot(result.time, result.applied_speed, "--", label="after the speed limit")
        axes[2].legend(loc="upper left")
    axes[2].set_ylabel(r"$\omega_d$ (rad/s)")
    axes[2].set_xlabel("time (s)")
    verdict = "stable" if result.stable else "UNSTABLE"
    if result.run_verdict == "diverged":
        verdict += f", diverged at {result.time_reached:.3g} s"
    fig.suptitle(f"SEA chirp, K = [{result.gain[0]:.4g}, {result.gain[1]:.4g}], "
                 f"K_d = {result.desired_stiffness:.4g} N·m/rad ({verdict} loop)")
    fig.tight_layout()
    return fig


def error_magnitude_figure(gains: dict, ratio: float):
    """:math:`|T_{we}(j\\omega)|` in dB of each labelled gain at Z_d = ``ratio`` K_s (Fig. 4)."""
    w = FIGURE_OMEGA
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for label, gain in gains.items():
        mag = np.abs(closed_loop_responses(gain, ratio * SPRING_STIFFNESS, 1j * w)["e"])
        ax.semilogx(w / (2 * np.pi), 20 * np.log10(mag), label=label)
    ax.axvspan(w[0] / (2 * np.pi), BAND_HZ, color="0.9", label=f"0-{BAND_HZ:g} Hz band")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("|T_we(jω)| (dB, N·m/rad)")
    ax.set_title(f"Torque-error magnitude at Z_d = {ratio:g} K_s (cf. Fig. 4)")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return fig


def impedance_figure(gains: dict, ratio: float):
    """Bode plots of the rendered :math:`\\hat Z = Z/s` of each labelled gain and of
    :math:`\\hat Z_d = K_d/s` (Fig. 5), with :math:`Z = \\tau_h/(-\\varphi_h)` (eq. 1)."""
    w = FIGURE_OMEGA
    s = 1j * w
    kd = ratio * SPRING_STIFFNESS
    z_d = kd / s
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for label, gain in gains.items():
        z = -closed_loop_responses(gain, kd, s)["tau_h"] / s
        ax1.semilogx(w / (2 * np.pi), 20 * np.log10(np.abs(z)), label=label)
        ax2.semilogx(w / (2 * np.pi), np.degrees(np.angle(z)), label=label)
    ax1.semilogx(w / (2 * np.pi), 20 * np.log10(np.abs(z_d)), "k--", label="Ẑ_d = K_d/s")
    ax2.semilogx(w / (2 * np.pi), np.degrees(np.angle(z_d)), "k--", label="Ẑ_d")
    ax1.set_ylabel("magnitude (dB)")
    ax2.set_ylabel("phase (deg)")
    ax2.set_xlabel("frequency (Hz)")
    ax1.legend()
    ax1.set_title("Bode plots of Ẑ = Z/s and Ẑ_d (cf. Fig. 5)")
    fig.tight_layout()
    return fig

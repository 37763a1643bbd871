"""Figures drawn by the command line (matplotlib, Agg backend: no screen needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def plot_chirp(result, path: Path, extra_errors: dict | None = None) -> Path:
    """The Fig. 3 panels of Yu & Zou (2019): τ_d and τ_h, the error e, the command ω_d.

    ``extra_errors`` maps a label to ``(time, error)`` drawn on the error panel
    (e.g. the full-frequency design's error, as the paper overlays it).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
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
    axes[2].plot(result.time, result.omega_d)
    axes[2].set_ylabel(r"$\omega_d$ (rad/s)")
    axes[2].set_xlabel("time (s)")
    verdict = "stable" if result.stable else "UNSTABLE"
    fig.suptitle(f"SEA chirp, K = [{result.gain[0]:.4g}, {result.gain[1]:.4g}], "
                 f"K_d = {result.desired_stiffness:.4g} N·m/rad ({verdict} loop)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

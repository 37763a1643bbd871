"""The arm figures (matplotlib, Agg backend): a Fig. 4-like comparison of the LPV and LTI loops."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .output import FIGURE_DPI  # noqa: E402


def plot_arm_runs(runs: dict, path: Path, title: str, coordinates: str = "absolute") -> Path:
    """Joint angles against the references, torques and r for each labelled :class:`ArmRun`
    (``coordinates``: the runs' angles, ``"absolute"`` θ or ``"joint"`` q, for the labels)."""
    angle = "θ" if coordinates == "absolute" else "q"
    relative = "θ2 − θ1" if coordinates == "absolute" else "q2"
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    first = next(iter(runs.values()))
    for j in range(2):
        axes[0, j].plot(first.time, first.reference[:, j], "k--", lw=1, label="reference",
                        zorder=5)  # on top of the runs that follow it
        for label, run in runs.items():
            axes[0, j].plot(run.time, run.angles[:, j], label=label)
            axes[1, 0].plot(run.time, run.torques[:, j], label=f"{label}, τ{j + 1}")
        axes[0, j].set_ylabel(f"{angle}{j + 1} (rad)")
        axes[0, j].set_title(f"({'ab'[j]}) joint {j + 1}")
        axes[0, j].legend(loc="best", fontsize=8)
    axes[1, 0].set_ylabel("torque (N·m)")
    axes[1, 0].legend(loc="best", fontsize=7)
    for label, run in runs.items():
        axes[1, 1].plot(run.time, run.r, label=label)
    axes[1, 1].set_ylabel(f"r = cos({relative})")
    axes[1, 1].set_ylim(-1.05, 1.05)
    axes[1, 1].legend(loc="best", fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=FIGURE_DPI)
    plt.close(fig)
    return path

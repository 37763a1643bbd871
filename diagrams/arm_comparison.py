"""Controllers of a two-link arm compared on the same MultibodyPlant, references and torque limit.

Each controller runs in :func:`~hinfblocks.diagrams.multibody_arm_loop.simulate_multibody_arm`
(the URDF's MultibodyPlant as the plant, the torque saturation of the loop), and one row per
run records what a control engineer compares: the RMS tracking error and peak torque per joint,
how long the torques were saturated, the settling time of joint 1's steps and whether a
scheduled controller's parameter left its declared range. Computed torque with PD
(:class:`~hinfblocks.diagrams.multibody_arm_loop.ComputedTorque`) is compared *at the same peak
torque* as a reference controller: :func:`matched_computed_torque` finds its natural frequency
by bisection.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .arm_loop import ArmManoeuvre
from .multibody_arm_loop import ComputedTorque, MultibodyArmRun, simulate_multibody_arm

__all__ = ["PEAK_TORQUE_RTOL", "ComparisonRow", "compare_arm_controllers",
           "matched_computed_torque"]

#: Relative accuracy of the peak-torque match of :func:`matched_computed_torque`: 1% of a
#: 10 N·m peak is 0.1 N·m, well inside what distinguishes two controllers.
PEAK_TORQUE_RTOL = 0.01

#: Natural frequencies (rad/s) bracketing the bisection of :func:`matched_computed_torque`.
_FREQUENCY_BRACKET = (0.3, 100.0)


@dataclass(frozen=True)
class ComparisonRow:
    """One controller on one manoeuvre.

    Attributes
    ----------
    controller, manoeuvre : str
        Labels.
    rms_error : tuple of float
        Per joint, rad.
    max_abs_torque : tuple of float
        Per joint, the saturated command, N·m.
    saturated_fraction : float
        Fraction of the run with a torque at its limit.
    settling_time_s : float or None
        Joint 1's mean 2% settling time over its steps (``None``: never settled, or no steps).
    scheduling_left_range : bool
        Whether a scheduled controller's parameter left its declared range.
    run : MultibodyArmRun
        The run itself (not in :meth:`to_dict`).
    """

    controller: str
    manoeuvre: str
    rms_error: tuple
    max_abs_torque: tuple
    saturated_fraction: float
    settling_time_s: float | None
    scheduling_left_range: bool
    run: MultibodyArmRun

    @classmethod
    def of(cls, label: str, run: MultibodyArmRun) -> ComparisonRow:
        settle = run.joints[0].settling_time_s
        return cls(label, run.manoeuvre.name, tuple(j.rms_error for j in run.joints),
                   tuple(j.max_abs_torque for j in run.joints), run.saturated_fraction,
                   None if settle is None or not math.isfinite(settle) else settle,
                   any(e.left_range for e in run.scheduling_excursions), run)

    @property
    def peak_torque(self) -> float:
        """The larger joint's peak torque, N·m."""
        return max(self.max_abs_torque)

    def to_dict(self) -> dict:
        """JSON-ready (the run's own :meth:`~MultibodyArmRun.to_dict` under ``run``)."""
        return {"controller": self.controller, "manoeuvre": self.manoeuvre,
                "rms_error_rad": list(self.rms_error),
                "max_abs_torque_Nm": list(self.max_abs_torque),
                "saturated_fraction": self.saturated_fraction,
                "settling_time_s": self.settling_time_s,
                "scheduling_left_range": self.scheduling_left_range,
                "run": self.run.to_dict()}


def compare_arm_controllers(plant_or_urdf, controllers: Mapping[str, object],
                            manoeuvres: Sequence[ArmManoeuvre], *,
                            progress: Callable[[str], None] | None = None,
                            **loop_options) -> list[ComparisonRow]:
    """Every controller on every manoeuvre in the same loop; one :class:`ComparisonRow` each.

    Parameters
    ----------
    plant_or_urdf : MultibodyPlant, path or None
        As for :func:`~hinfblocks.diagrams.multibody_arm_loop.simulate_multibody_arm`.
    controllers : mapping of str to controller
        Labelled ScheduledController, StateSpace or ComputedTorque (from the error, in the
        loop's coordinates).
    manoeuvres : sequence of ArmManoeuvre
    progress : callable, optional
        Receives one line per run.
    **loop_options
        ``coordinates``, ``torque_limits``, ``gravity_compensation``: the same for every run.
    """
    if not controllers:
        raise ValueError("controllers must name at least one controller; got none")
    rows = []
    for manoeuvre in manoeuvres:
        for label, controller in controllers.items():
            run = simulate_multibody_arm(plant_or_urdf, controller, manoeuvre, **loop_options)
            rows.append(ComparisonRow.of(label, run))
            if progress is not None:
                progress(f"{manoeuvre.name}: {label}: RMS error "
                         f"{np.round(rows[-1].rms_error, 4).tolist()} rad, peak torque "
                         f"{rows[-1].peak_torque:.2f} N·m")
    return rows


def matched_computed_torque(plant_or_urdf, manoeuvre: ArmManoeuvre, peak_torque: float, *,
                            damping_ratio: float = 1.0, rtol: float = PEAK_TORQUE_RTOL,
                            max_iterations: int = 30, **loop_options) -> ComputedTorque:
    """Computed torque with PD whose peak torque on ``manoeuvre`` is ``peak_torque`` (N·m).

    Bisection on :math:`\\log\\omega` over [0.3, 100] rad/s (both joints the same ω and ζ)
    until the peak is within ``rtol`` of the target. The peak torque of computed torque does
    not decrease with ω: at low ω the feed-forward :math:`M\\ddot q_d + C\\dot q` dominates and
    it is flat (on the paper-smooth manoeuvre 8.62–8.63 N·m for ω from 0.3 to 3 rad/s: any ω
    there matches such a target), above it grows as stiffer error dynamics ask for more torque
    on the initial error.

    Raises
    ------
    ValueError
        A target outside what the bracket reaches (the message gives both ends), or a
        non-positive one.
    RuntimeError
        No match within ``max_iterations`` bisections.
    """
    if not (math.isfinite(peak_torque) and peak_torque > 0):
        raise ValueError(f"peak_torque must be a positive torque in N·m; got {peak_torque}")

    def peak(omega: float) -> float:
        controller = ComputedTorque(omega, damping_ratio)
        run = simulate_multibody_arm(plant_or_urdf, controller, manoeuvre, **loop_options)
        return float(max(j.max_abs_torque for j in run.joints))

    low, high = _FREQUENCY_BRACKET
    peak_low, peak_high = peak(low), peak(high)
    if not peak_low <= peak_torque <= peak_high:
        raise ValueError(f"computed torque cannot reach a peak of {peak_torque:.4g} N·m on "
                         f"{manoeuvre.name!r}: it ranges over [{peak_low:.4g}, {peak_high:.4g}] "
                         f"N·m for ω in {list(_FREQUENCY_BRACKET)} rad/s")
    for _ in range(max_iterations):
        omega = math.sqrt(low * high)
        value = peak(omega)
        if abs(value - peak_torque) <= rtol * peak_torque:
            return ComputedTorque(omega, damping_ratio)
        low, high = (omega, high) if value < peak_torque else (low, omega)
    raise RuntimeError(f"no computed-torque gain matched a peak of {peak_torque:.4g} N·m on "
                       f"{manoeuvre.name!r} within {rtol:g} in {max_iterations} bisections")

"""Tracking-grade weights for the arm: the scheduled controller that follows its references.

The paper's weights (eq. 5, :data:`~.plant.PAPER_Q`, :data:`~.plant.PAPER_RHO`) penalize the
state and the torque of a regulator; on a manoeuvre the controller they give is slow
(closed-loop poles near :math:`-0.3\\ \\text{s}^{-1}`) and lags its references. Here the same
exact LFT of the arm (:func:`~.plant.arm_lft`, ``exact=True``, any
:class:`~.plant.ArmEquations`, e.g. the URDF's) goes into the tracking plant of
:func:`hinfblocks.synthesis.lpv.tracking.tracking_plant`: both joint angles tracked with
integral action, the joint rates weighted, the torques' effort weighted, a disturbance on the
joint accelerations (the reference's own :math:`\\ddot\\theta_d`, and the velocity terms'
:math:`M^{-1}h` that the LPV model leaves out) and sensor noise.
:func:`design_arm_tracking` runs the LFT scheduled synthesis and the robust LTI baseline on it
and returns the controllers from the
error :math:`e = \\theta_d - \\theta` that a loop implements
(:func:`~hinfblocks.synthesis.lpv.tracking.with_integral_action`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ...lpv.robust_lti import RobustLtiDesign, robust_lti_synthesis
from ...lpv.synthesis import LftDesign, lft_synthesis
from ...lpv.tracking import TrackingWeights, tracking_plant, with_integral_action
from ...systems.plant import GeneralizedPlant
from .design import DEFAULT_ARM_BACKOFF
from .plant import N_STATES, N_TORQUES, ArmEquations, arm_lft

__all__ = ["ARM_TRACKING_WEIGHTS", "VERTICAL_ARM_TRACKING_WEIGHTS", "ArmTrackingDesigns",
           "arm_tracking_plant", "design_arm_tracking"]

#: Where the disturbance enters: the joint accelerations (rad/s²). A reference's own
#: acceleration θ̈_d enters the error dynamics there whatever r is (θ̈_d − M(r)⁻¹τ), and so do
#: the velocity terms' M⁻¹h; it does not pass the parameter channel.
ACCELERATION_INPUT = np.vstack([np.zeros((N_TORQUES, N_TORQUES)), np.eye(N_TORQUES)])

#: The arm's tracking weights (SI units: η in rad·s, e in rad, θ̇ in rad/s, τ in N·m, d in
#: rad/s², n in rad). W_i = W_e = 10 ask for about 0.1 rad·s and 0.1 rad per unit disturbance;
#: W_d = 2 rad/s² covers the reference accelerations of 1 rad minimum-jerk moves in 2 s
#: (peak 1.44 rad/s²) and the paper's sine (0.31 rad/s²); ρ = 0.1 lets the loop spend about
#: 10 N·m against it; the rate weight 1 damps the joints; the noises 0.02 rad (error) and
#: 0.01 rad·s (integral) keep the measurement channel regular: at 0.01 and 0.001 the robust
#: LTI baseline's central LMI solution at half the largest margin does not converge
#: (Clarabel: insufficient progress; it does at a quarter, see ``CENTRAL_MARGIN_FRACTIONS``).
#: On the paper's arm: γ_opt ≈ 1.88, peak torques ≈ 10 N·m on those moves (the
#: limit is 15 N·m). A roll-off
#: weight on τ (``roll_off_frequency`` 3–20 rad/s) was tried and left out: it put controller
#: poles at −100 to −1000 s⁻¹ for no better tracking.
ARM_TRACKING_WEIGHTS = TrackingWeights(
    integral=10.0, error=10.0, effort=0.1, disturbance=2.0, noise=0.02, integral_noise=0.01,
    state=np.hstack([np.zeros((N_TORQUES, N_TORQUES)), np.eye(N_TORQUES)]))


#: Tracking weights for the vertical arm of ``blocks/models/two_link_vertical.urdf`` (joint
#: coordinates, gravity compensated): its workspace moves are 2.4 rad in 2 s (peak
#: 3.5 rad/s², hence W_d = 4 rad/s²) on inertias about a fifth of the paper arm's, so the
#: effort costs less (ρ = 0.05) and the error weights are doubled (W_i = W_e = 20). With the
#: paper arm's weights the workspace error peaks at 0.19 rad; with these at 0.07 rad. Heavier
#: still (W_i = W_e = 40, W_d = 6, or ρ = 0.02) the central LMI solution does not converge.
VERTICAL_ARM_TRACKING_WEIGHTS = dataclasses.replace(
    ARM_TRACKING_WEIGHTS, integral=20.0, error=20.0, effort=0.05, disturbance=4.0)


def arm_tracking_plant(weights: TrackingWeights = ARM_TRACKING_WEIGHTS, *,
                       equations: ArmEquations | None = None) -> GeneralizedPlant:
    """The arm's exact LFT (:func:`~.plant.arm_lft`, ``exact=True``) in the tracking plant of
    :func:`~hinfblocks.synthesis.lpv.tracking.tracking_plant`, both joint angles tracked.

    Parameters
    ----------
    weights : TrackingWeights
        Default :data:`ARM_TRACKING_WEIGHTS`.
    equations : ArmEquations, optional
        The arm's equations (default the hand-written eq. (1); e.g. a URDF's).

    Returns
    -------
    GeneralizedPlant
        ``w_r, w = [d; n; n_s], u = τ`` → ``z_r, z, y = [η; e]`` with r ∈ [-1, 1].

    Examples
    --------
    >>> plant = arm_tracking_plant()
    >>> plant.n_states, plant.size("y"), plant.scheduling.ranges  # arm, integrals; [η, e]
    (6, 4, {'r': (-1.0, 1.0)})
    """
    lft = arm_lft(True, equations=equations)
    return tracking_plant(lft, N_STATES, tracked=[0, 1], weights=weights,
                          state_names=("theta1", "theta2", "theta1_dot", "theta2_dot"),
                          disturbance_input=ACCELERATION_INPUT)


@dataclass(frozen=True)
class ArmTrackingDesigns:
    """The scheduled tracking design and its robust LTI baseline on the same weights.

    Attributes
    ----------
    weights : TrackingWeights
    plant : GeneralizedPlant
        :func:`arm_tracking_plant`.
    scheduled : LftDesign
        Theorem 1, normalized form, on ``plant`` (its controller measures ``[η, e]``).
    robust : RobustLtiDesign or None
        r unmeasured, constant scalings (``None`` when not asked for).
    """

    weights: TrackingWeights
    plant: GeneralizedPlant
    scheduled: LftDesign
    robust: RobustLtiDesign | None

    @property
    def scheduled_controller(self):
        """The scheduled controller from :math:`e = \\theta_d - \\theta` (rad) to τ (N·m),
        the error's integrator included (a :class:`~hinfblocks.synthesis.lpv.ScheduledController`
        in r)."""
        return with_integral_action(self.scheduled.controller, N_TORQUES)

    @property
    def robust_controller(self):
        """The robust LTI controller from e to τ, integrator included (``None`` without it)."""
        return None if self.robust is None else with_integral_action(self.robust.controller,
                                                                     N_TORQUES)


def design_arm_tracking(weights: TrackingWeights = ARM_TRACKING_WEIGHTS, *,
                        backoff: float = DEFAULT_ARM_BACKOFF, with_lti: bool = True,
                        equations: ArmEquations | None = None, progress=None
                        ) -> ArmTrackingDesigns:
    """The LFT scheduled design and the robust LTI baseline on :func:`arm_tracking_plant`.

    Both are verified as their syntheses do: the frozen-parameter H∞ norm over r ∈ [-1, 1]
    (41 points) is below each design level, independently of the solver.

    Parameters
    ----------
    weights : TrackingWeights
    backoff : float
        Design γ over each optimum.
    with_lti : bool
        Also run the robust LTI search (about 10 s).
    equations : ArmEquations, optional
        As in :func:`arm_tracking_plant`.
    progress : callable, optional
        Receives the robust LTI search's progress lines.

    The optimum on the paper's arm with :data:`ARM_TRACKING_WEIGHTS` is γ_opt ≈ 1.88
    (``tests/cli/test_reproduce_urdf.py`` runs it with the URDF's equations).
    """
    plant = arm_tracking_plant(weights, equations=equations)
    scheduled = lft_synthesis(plant, backoff=backoff)
    robust = robust_lti_synthesis(plant, backoff=backoff, progress=progress) if with_lti else None
    return ArmTrackingDesigns(weights, plant, scheduled, robust)

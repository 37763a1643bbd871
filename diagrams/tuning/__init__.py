"""Tune the gains of a Drake diagram's blocks for goals, and verify them on the diagram.

The user builds a diagram from blocks, with :class:`~hinfblocks.blocks.tunable.TunableGain`
blocks where the gains go and :class:`~hinfblocks.blocks.tunable.AnalysisPoint` blocks on the
signals the goals name (:mod:`.points`), states :class:`GainGoal` and :class:`DecayGoal`
(:mod:`.goals`), and calls :func:`tune` (:mod:`.tuner`): it linearizes the diagram with the
tunable blocks cut out (:mod:`.linearize`), runs the structured H∞ engine, writes the tuned
values into the operating points' contexts and checks every goal on the re-linearized tuned
diagram; :func:`plot_goals` (:mod:`.report`) draws a panel per goal. Blocks sampled with a
zero-order hold (``TunableGain(..., period=T)``, a ``TunableController``, a PID as its Tustin
discretization, its τ fixed or tuned above T/2) are tuned on the exact ZOH model of the
diagram's continuous part with every input held (the goals' sources too), through the
scaled bilinear map, and checked in discrete time with the law the blocks run, the
continuous-input peak reported beside the held one (:mod:`.sampled`).
"""

from .goals import (
    DampingGoal,
    DecayGoal,
    GainGoal,
    Goal,
    MarginGoal,
    PassivityGoal,
    effort_goal,
    margin_goal,
    scattering,
    sensitivity_bound,
    tracking_goal,
)
from .linearize import linearize_between, loop_at
from .points import Point, resolve_point, resolve_tunable
from .report import plot_goals
from .tuner import GoalCheck, TuningResult, tune

__all__ = ["DampingGoal", "DecayGoal", "GainGoal", "Goal", "GoalCheck", "MarginGoal",
           "PassivityGoal", "Point", "TuningResult", "effort_goal", "linearize_between",
           "loop_at", "margin_goal", "plot_goals", "resolve_point", "resolve_tunable",
           "scattering", "sensitivity_bound", "tracking_goal", "tune"]

"""Factories that wire :mod:`hinfblocks.blocks` into closed loops, and their simulations.

The SEA stiffness loop (:func:`make_sea_loop`, :func:`simulate_chirp`; a gain unstable at the
controller's rate is refused, :func:`check_loop_stable`), the SEA coupled to
a human arm (:func:`simulate_coupled`), the scheduled arm loop (:class:`ArmLoop`,
:func:`simulate_arm`) and the linearization of a diagram at rest
(:func:`linearize_at_rest`); :mod:`hinfblocks.diagrams.tuning` tunes the
:class:`~hinfblocks.blocks.tunable.TunableGain` blocks of any diagram for goals, and
:mod:`hinfblocks.diagrams.symbolic` turns any Drake system, a MultibodyPlant from a URDF
included, into the engine's CasADi :class:`~hinfblocks.synthesis.lpv.SymbolicModel`
(:func:`symbolic_model`, :func:`multibody_model`, :func:`to_casadi`); :mod:`.urdf_arm` gives the
paper's arm from its URDF as the equations of the LPV/LFT chain (:func:`urdf_arm_equations`). A
new loop or simulation goes in a module of its own here.
"""

from importlib.metadata import PackageNotFoundError, version

from .arm_comparison import ComparisonRow, compare_arm_controllers, matched_computed_torque
from .arm_loop import (
    ArmLoop,
    ArmManoeuvre,
    ArmRun,
    minimum_jerk_manoeuvre,
    simulate_arm,
    sweep_manoeuvre,
    workspace_manoeuvre,
)
from .arm_metrics import JointMetrics, joint_metrics
from .coupled_sea import CoupledResult, simulate_coupled
from .linearization import linearize_at_rest
from .multibody_arm_loop import (
    ComputedTorque,
    MultibodyArmLoop,
    MultibodyArmRun,
    SchedulingExcursion,
    simulate_multibody_arm,
)
from .sea_loop import (
    ChirpResult,
    SeaLoopPorts,
    add_sea_loop,
    check_loop_stable,
    linearize_loop,
    loop_stability,
    make_sea_loop,
    simulate_chirp,
)
from .symbolic import MultibodyModel, multibody_model, symbolic_model, to_casadi
from .urdf_arm import (
    AFFINE_MASS_RTOL,
    ARM_URDF,
    VERTICAL_ARM_URDF,
    actuator_effort_limits,
    arm_urdf_plant,
    gravity_compensation_torque,
    urdf_arm_equations,
    vertical_arm_plant,
)

try:
    __version__ = version("hinfblocks")
except PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"

__all__ = [
    "AFFINE_MASS_RTOL",
    "ARM_URDF",
    "VERTICAL_ARM_URDF",
    "ArmLoop",
    "ArmManoeuvre",
    "ArmRun",
    "ChirpResult",
    "ComparisonRow",
    "ComputedTorque",
    "CoupledResult",
    "JointMetrics",
    "MultibodyArmLoop",
    "MultibodyArmRun",
    "MultibodyModel",
    "SchedulingExcursion",
    "SeaLoopPorts",
    "actuator_effort_limits",
    "add_sea_loop",
    "arm_urdf_plant",
    "check_loop_stable",
    "compare_arm_controllers",
    "gravity_compensation_torque",
    "joint_metrics",
    "linearize_at_rest",
    "linearize_loop",
    "loop_stability",
    "make_sea_loop",
    "matched_computed_torque",
    "minimum_jerk_manoeuvre",
    "multibody_model",
    "simulate_arm",
    "simulate_chirp",
    "simulate_coupled",
    "simulate_multibody_arm",
    "sweep_manoeuvre",
    "symbolic_model",
    "to_casadi",
    "urdf_arm_equations",
    "vertical_arm_plant",
    "workspace_manoeuvre",
]

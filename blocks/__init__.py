"""Drake systems for hinfblocks: named ports, SI units, AutoDiffXd- (and mostly
symbolic-) convertible.

Each block is a small Diagram of Drake C++ primitives or a TemplateSystem. The SEA chain
(:class:`MotorVelocityLoop`, :class:`CableSEA`, :class:`IdentifiedSEA`,
:class:`DesiredStiffness`; :class:`MotorInertia`, a motor to close a speed loop around), the
controllers (:class:`StaticOutputFeedback` for any gain,
:class:`LtiController` for any designed LTI controller, :class:`LftScheduledController`),
the plants (:class:`TwoLinkDirectDriveArm`, a MultibodyPlant of the same arm from
:func:`arm_multibody_plant`, :class:`HumanArm`), the sources (:class:`HandMotion`), the
tunable blocks (:class:`TunableGain`, :class:`TunableController`, :class:`AnalysisPoint`: what
:func:`hinfblocks.diagrams.tuning.tune` fills in and measures) and :func:`to_drake` (a system
or a designed controller as a Drake ``LinearSystem``). A new
block goes in a module of its own here.
"""

from importlib.metadata import PackageNotFoundError, version

from .arm import TwoLinkDirectDriveArm
from .arm_multibody import arm_multibody_plant
from .controllers import LtiController, StaticOutputFeedback
from .human import HumanArm, HumanArmParameters
from .interop import to_drake
from .lft_controller import LftScheduledController
from .motor import MotorInertia
from .sea import CableSEA, DesiredStiffness, IdentifiedSEA, MotorVelocityLoop
from .sources import HandMotion
from .tunable import AnalysisPoint, TunableController, TunableGain

try:
    __version__ = version("hinfblocks")
except PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"

__all__ = [
    "AnalysisPoint",
    "CableSEA",
    "DesiredStiffness",
    "HandMotion",
    "HumanArm",
    "HumanArmParameters",
    "IdentifiedSEA",
    "LftScheduledController",
    "LtiController",
    "MotorInertia",
    "MotorVelocityLoop",
    "StaticOutputFeedback",
    "TunableController",
    "TunableGain",
    "TwoLinkDirectDriveArm",
    "arm_multibody_plant",
    "to_drake",
]

"""Drake systems (named ports, SI units, AutoDiffXd-convertible) for hinfblocks."""

from .arm import TwoLinkDirectDriveArm
from .controllers import StaticOutputFeedback
from .human import HumanArm, HumanArmParameters
from .sea import CableSEA, DesiredStiffness, IdentifiedSEA, MotorVelocityLoop
from .sources import HandMotion

__all__ = [
    "CableSEA",
    "DesiredStiffness",
    "HandMotion",
    "HumanArm",
    "HumanArmParameters",
    "IdentifiedSEA",
    "MotorVelocityLoop",
    "StaticOutputFeedback",
    "TwoLinkDirectDriveArm",
]

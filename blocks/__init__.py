"""Drake systems (named ports, SI units, AutoDiffXd-convertible) for hinfblocks."""

from .arm import TwoLinkDirectDriveArm
from .controllers import StaticOutputFeedback
from .sea import CableSEA, DesiredStiffness, IdentifiedSEA, MotorVelocityLoop
from .sources import HandMotion

__all__ = [
    "CableSEA",
    "DesiredStiffness",
    "HandMotion",
    "IdentifiedSEA",
    "MotorVelocityLoop",
    "StaticOutputFeedback",
    "TwoLinkDirectDriveArm",
]

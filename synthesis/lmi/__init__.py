"""LMIs: the solver policy, shared cvxpy building blocks, GKYP analysis and passivity.

==============================  ================================================
module                          holds
==============================  ================================================
:mod:`.sdp`                     the one solver policy (Clarabel, SCS fall-back,
                                faults contained, :class:`SolverStats`)
:mod:`.blocks`                  Hermitian variables and the Φ/Ψ quadratic forms
                                shared by analysis and synthesis LMIs
:mod:`.structure`               symmetric parts, null spaces, commuting scalings
:mod:`.gkyp`                    generalized KYP certificates (:func:`certify`)
:mod:`.passivity`               port passivity, grid and certificate
==============================  ================================================
"""

from . import blocks, gkyp, passivity, sdp, structure
from .blocks import *  # noqa: F403
from .gkyp import *  # noqa: F403
from .passivity import *  # noqa: F403
from .sdp import *  # noqa: F403
from .structure import *  # noqa: F403

__all__ = list(dict.fromkeys(
    name for module in (sdp, blocks, structure, gkyp, passivity) for name in module.__all__
))

"""Systems and designed controllers as Drake ``LinearSystem`` primitives.

The engine (:mod:`hinfblocks.synthesis`) never imports Drake, so the conversion to Drake
lives here; the way back is ``StateSpace.from_system(linear_system)``
(:func:`~hinfblocks.synthesis.systems.interop.state_space_from`).
"""

from __future__ import annotations

from pydrake.systems.primitives import LinearSystem

from ..synthesis.systems.lti import StateSpace
from .controllers import is_design

__all__ = ["to_drake"]


def to_drake(system_or_design) -> LinearSystem:
    """A :class:`StateSpace`, a designed controller or another library's system as a Drake
    ``LinearSystem``.

    .. math::

        \\dot x = A x + B u, \\quad y = C x + D u \\qquad
        (x_{k+1} = A x_k + B u_k \\text{ with } \\texttt{time\\_period} = dt)

    A discrete system (``dt`` set) becomes a discrete ``LinearSystem`` with
    ``time_period = dt`` (s); a static gain a ``LinearSystem`` with no state. A
    :class:`~hinfblocks.synthesis.results.Design` gives its controller
    (:meth:`~hinfblocks.synthesis.results.Design.controller_system`).

    Raises
    ------
    TypeError
        For an object that is neither a system (see ``StateSpace.from_system``) nor a
        design with an LTI controller.

    Examples
    --------
    >>> drake = to_drake(StateSpace([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.01))
    >>> drake.time_period(), drake.A().tolist()
    (0.01, [[0.5]])
    """
    if is_design(system_or_design):
        system = system_or_design.controller_system()
    else:
        system = StateSpace.from_system(system_or_design)
    return LinearSystem(system.A, system.B, system.C, system.D,
                        0.0 if system.dt is None else system.dt)

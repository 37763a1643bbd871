"""Solver-independent check of an LFT-scheduled (or robust LTI) controller at frozen parameters.

For every point :math:`p` of a grid over the parameter range, the plant is
frozen, :math:`P(p) = F_u(P, \\Delta(p))`, the controller is frozen,
:math:`K(p) = F_l(K, \\Delta(p))` (or a fixed LTI :math:`K`), and the closed
loop :math:`F_l(P(p), K(p))` from ``w`` to ``z`` must be stable with

.. math::

    \\|F_l(P(p), K(p))\\|_\\infty \\le \\gamma,

the H∞ norm computed by :func:`hinfblocks.synthesis.systems.norms.hinf_norm`
(Hamiltonian level sets, no LMI solver). Frozen-parameter norms are a
necessary condition only: the LMIs certify arbitrarily fast parameter
variation, which no finite grid can.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..systems.lti import StateSpace
from ..systems.norms import hinf_norm
from ..systems.plant import GeneralizedPlant, lft_lower, lft_upper
from .scheduled import ParameterBlocks, ScheduledController

__all__ = [
    "DEFAULT_POINTS",
    "FROZEN_RTOL",
    "MULTI_PARAMETER_POINTS",
    "FrozenGridCheck",
    "frozen_closed_loop",
    "frozen_grid_check",
]

#: Relative slack between a frozen H∞ norm and γ (norm accuracy 1e-7).
FROZEN_RTOL = 1e-6

#: Default number of grid points for one parameter: 0.05 apart on [-1, 1], with r = 0 and
#: both ends on the grid.
DEFAULT_POINTS = 41

#: Default points per parameter with several parameters: the tensor grid has
#: 9^q points (81 for two), each an H∞ norm computation.
MULTI_PARAMETER_POINTS = 9


@dataclass(frozen=True)
class FrozenGridCheck:
    """Frozen-parameter closed loops over a grid.

    Attributes
    ----------
    parameters : ndarray, shape (N, q)
        The grid.
    norms : ndarray, shape (N,)
        :math:`\\|T_{zw}\\|_\\infty` at each point (``inf`` where unstable).
    spectral_abscissas : ndarray, shape (N,)
        Largest real part of a closed-loop pole at each point.
    gamma : float
        The bound checked against.
    worst_norm : float
    worst_parameter : ndarray
    passed : bool
        All stable and all norms ≤ γ (1 + :data:`FROZEN_RTOL`).
    """

    parameters: np.ndarray
    norms: np.ndarray
    spectral_abscissas: np.ndarray
    gamma: float
    worst_norm: float
    worst_parameter: np.ndarray
    passed: bool

    def describe(self) -> str:
        """One line for error messages and reports."""
        unstable = int(np.sum(~np.isfinite(self.norms)))
        return (f"{len(self.norms)} frozen points, worst H∞ norm {self.worst_norm:.6g} at "
                f"p = {np.round(self.worst_parameter, 4).tolist()} vs γ = {self.gamma:.6g}"
                + (f", {unstable} unstable" if unstable else ""))


def frozen_closed_loop(plant: GeneralizedPlant, controller, p, blocks: ParameterBlocks,
                       parameter: tuple[str, str] = ("z_r", "w_r"),
                       performance: tuple[str, str] = ("z", "w"),
                       measurement: str = "y", control: str = "u") -> StateSpace:
    """:math:`F_l(F_u(P, \\Delta(p)), K(p))` from ``w`` to ``z``.

    ``controller`` is a :class:`ScheduledController` (frozen at ``p``) or an
    LTI :class:`StateSpace` (used as is).
    """
    z_r, w_r = parameter
    frozen_plant = lft_upper(plant, blocks.delta(p), z_r, w_r)
    K = controller.frozen(p) if isinstance(controller, ScheduledController) else controller
    loop = lft_lower(frozen_plant, K, measurement, control)
    return loop.subsystem([performance[0]], [performance[1]])


def frozen_grid_check(plant: GeneralizedPlant, controller, gamma: float,
                      blocks: ParameterBlocks, points: int | None = None,
                      radius: float = 1.0, parameter: tuple[str, str] = ("z_r", "w_r"),
                      performance: tuple[str, str] = ("z", "w"), measurement: str = "y",
                      control: str = "u") -> FrozenGridCheck:
    """Check the closed loop on ``points`` values per parameter over ``[-radius, radius]``.

    ``points`` defaults to :data:`DEFAULT_POINTS` for one parameter and
    :data:`MULTI_PARAMETER_POINTS` per parameter otherwise.
    """
    if points is None:
        points = DEFAULT_POINTS if blocks.n_parameters == 1 else MULTI_PARAMETER_POINTS
    grid = blocks.grid(points, radius)
    norms, abscissas = [], []
    for p in grid:
        loop = frozen_closed_loop(plant, controller, p, blocks, parameter, performance,
                                  measurement, control)
        abscissas.append(loop.spectral_abscissa())
        norms.append(hinf_norm(loop).upper if loop.is_stable() else np.inf)
    norms, abscissas = np.array(norms), np.array(abscissas)
    k = int(np.argmax(norms))
    passed = bool(np.all(np.isfinite(norms)) and norms.max() <= gamma * (1 + FROZEN_RTOL))
    return FrozenGridCheck(grid, norms, abscissas, float(gamma), float(norms[k]), grid[k], passed)

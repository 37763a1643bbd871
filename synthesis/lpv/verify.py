"""Solver-independent check of an LFT-scheduled (or robust LTI) controller at frozen parameters.

For every point :math:`p` of a grid over the **declared** parameter range (raw units, the
plant's :class:`~hinfblocks.synthesis.systems.scheduling.ParameterChannel`), the plant is
frozen, :math:`P(p) = F_u(P, \\Delta(\\delta(p)))`, the controller is frozen,
:math:`K(p) = F_l(K, \\Delta(\\delta(p)))` (or a fixed LTI :math:`K`), and the closed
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
from ..systems.scheduling import ParameterChannel
from .scheduled import ScheduledController

__all__ = [
    "DEFAULT_POINTS",
    "FROZEN_RTOL",
    "MULTI_PARAMETER_POINTS",
    "FrozenGridCheck",
    "frozen_closed_loop",
    "frozen_grid_check",
    "plant_scheduling",
]

#: Relative slack between a frozen H∞ norm and γ (norm accuracy 1e-7).
FROZEN_RTOL = 1e-6

#: Default number of grid points for one parameter: 0.05 apart in the normalized δ ∈ [-1, 1]
#: (h/20 in raw units), with the center and both ends of the range on the grid.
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
        The grid, raw values :math:`p` (the user's units), columns in the order of
        ``parameter_names``.
    norms : ndarray, shape (N,)
        :math:`\\|T_{zw}\\|_\\infty` at each point (``inf`` where unstable).
    spectral_abscissas : ndarray, shape (N,)
        Largest real part of a closed-loop pole at each point.
    gamma : float
        The bound checked against.
    worst_norm : float
    worst_parameter : ndarray
        Raw values where the worst norm is.
    passed : bool
        All stable and all norms ≤ γ (1 + :data:`FROZEN_RTOL`).
    parameter_names : tuple of str
        The names of the columns of ``parameters``.
    """

    parameters: np.ndarray
    norms: np.ndarray
    spectral_abscissas: np.ndarray
    gamma: float
    worst_norm: float
    worst_parameter: np.ndarray
    passed: bool
    parameter_names: tuple[str, ...]

    @property
    def worst_values(self) -> dict[str, float]:
        """``{name: raw value}`` where the worst norm is."""
        return {n: float(v) for n, v in zip(self.parameter_names, self.worst_parameter,
                                             strict=True)}

    def describe(self) -> str:
        """One line for error messages and reports."""
        unstable = int(np.sum(~np.isfinite(self.norms)))
        at = ", ".join(f"{n} = {v:.6g}" for n, v in self.worst_values.items())
        return (f"{len(self.norms)} frozen points, worst H∞ norm {self.worst_norm:.6g} at "
                f"{at} vs γ = {self.gamma:.6g}" + (f", {unstable} unstable" if unstable else ""))


def plant_scheduling(plant: GeneralizedPlant, what: str = "the LFT synthesis") -> ParameterChannel:
    """The plant's :class:`ParameterChannel`, or a ValueError saying how to state it.

    Raises
    ------
    TypeError
        ``plant`` is not a :class:`GeneralizedPlant`.
    ValueError
        The plant carries no ``scheduling`` (no parameter names, ranges or repetitions).
    """
    if not isinstance(plant, GeneralizedPlant):
        raise TypeError(f"plant must be a GeneralizedPlant; got {type(plant).__name__}")
    if plant.scheduling is not None:
        return plant.scheduling
    sizes = dict(plant.inputs)
    k = sizes.get("w_r", "k")
    raise ValueError(
        f"{what} needs the parameter ranges of the plant's parameter channel, and this plant "
        "has none (plant.scheduling is None): state the channel's signals, each parameter's "
        "declared range and its repetitions k_i. Build the plant with "
        "ParameterLFT.generalized_plant(...), which keeps the LPV model's ranges; for a channel "
        "in raw units (w_r = diag(p_i I) z_r) use lpv.normalize_channel(plant, "
        f"{{'p': (lower, upper)}}, ({k},)); for a channel already in δ = (p - c)/h use "
        "plant.with_scheduling(ParameterChannel("
        f"{{'p': (lower, upper)}}, ({k},), output='z_r', input='w_r')); for a channel already "
        f"normalized to [-1, 1] use plant.with_scheduling(ParameterChannel.normalized(({k},)))"
    )


def frozen_closed_loop(plant: GeneralizedPlant, controller, values,
                       performance: tuple[str, str] = ("z", "w"),
                       measurement: str = "y", control: str = "u") -> StateSpace:
    """:math:`F_l(F_u(P, \\Delta(\\delta(p))), K(p))` from ``w`` to ``z``.

    ``values`` are the raw parameters, ``{name: value}`` (or a scalar or sequence in
    declaration order), inside the ranges of ``plant.scheduling``. ``controller`` is a
    :class:`ScheduledController` (frozen at ``values``) or an LTI :class:`StateSpace`
    (used as is).
    """
    channel = plant_scheduling(plant, "a frozen closed loop")
    values = channel.values(values)
    frozen_plant = lft_upper(plant, channel.delta(values), channel.output, channel.input)
    K = controller.frozen(values) if isinstance(controller, ScheduledController) else controller
    loop = lft_lower(frozen_plant, K, measurement, control)
    return loop.subsystem([performance[0]], [performance[1]])


def frozen_grid_check(plant: GeneralizedPlant, controller, gamma: float, *,
                      points: int | None = None, radius: float = 1.0,
                      performance: tuple[str, str] = ("z", "w"), measurement: str = "y",
                      control: str = "u") -> FrozenGridCheck:
    """Check the closed loop on ``points`` values per parameter over the declared range.

    The grid is :math:`p_i = c_i + h_i \\delta_i` on ``points`` equally spaced
    :math:`\\delta_i \\in [-\\rho, \\rho]` (``radius`` ρ = 1: the whole declared range
    of ``plant.scheduling``), reported in raw units. ``points`` defaults to
    :data:`DEFAULT_POINTS` for one varying parameter and :data:`MULTI_PARAMETER_POINTS` per
    parameter otherwise (a constant, zero-width parameter has one value and does not count).
    """
    channel = plant_scheduling(plant, "the frozen-parameter check")
    if points is None:
        varying = sum(q.half_width > 0 for q in channel.parameters)
        points = DEFAULT_POINTS if varying <= 1 else MULTI_PARAMETER_POINTS
    grid = channel.grid(points, radius)
    norms, abscissas = [], []
    for p in grid:
        loop = frozen_closed_loop(plant, controller, p, performance, measurement, control)
        abscissas.append(loop.spectral_abscissa())
        norms.append(hinf_norm(loop).upper if loop.is_stable() else np.inf)
    norms, abscissas = np.array(norms), np.array(abscissas)
    k = int(np.argmax(norms))
    passed = bool(np.all(np.isfinite(norms)) and norms.max() <= gamma * (1 + FROZEN_RTOL))
    return FrozenGridCheck(grid, norms, abscissas, float(gamma), float(norms[k]), grid[k], passed,
                           channel.names)

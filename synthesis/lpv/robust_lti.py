"""The robust LTI H∞ baseline: r not measured, the parameter block treated as uncertainty.

One LTI controller :math:`u = K y` for every frozen or time-varying
:math:`\\Delta = \\operatorname{diag}(\\delta_i I_{k_i})`, :math:`|\\delta_i| \\le 1` (the plant's
declared ranges, :math:`p_i = c_i + h_i \\delta_i`, from its ``scheduling``), certified by a
constant scaling :math:`L = \\operatorname{diag}(L_i)`, :math:`L_i \\succ 0` of size
:math:`k_i` (the commutant of Δ):

.. math::

    \\gamma^\\star = \\min_{L} \\gamma(L), \\qquad
    \\gamma(L) = \\min_{K} \\gamma \\ \\text{s.t.}\\
    \\left\\| \\begin{bmatrix} L^{1/2} & 0 \\\\ 0 & \\gamma^{-1/2} I \\end{bmatrix} F_l(P, K)
    \\begin{bmatrix} L^{-1/2} & 0 \\\\ 0 & \\gamma^{-1/2} I \\end{bmatrix} \\right\\|_\\infty < 1 .

For a fixed :math:`L`, :math:`\\gamma(L)` is a convex problem: the projected
LMIs of :mod:`hinfblocks.synthesis.hinf.projected` in :math:`X, Y, \\gamma` with
:math:`L` and :math:`J = L^{-1}` fixed (compiled once, :math:`L, J` DPP
Parameters, each re-solve about 10 ms on the arm). Over :math:`L` it is not
convex (:math:`L` and :math:`L^{-1}` both appear), so :math:`L` is searched:

* coordinates :math:`L_i = \\operatorname{expm}(S_i)`, :math:`S_i` symmetric,
  i.e. :math:`k_i(k_i+1)/2` numbers per block, 3 for the arm's
  :math:`r I_2`. The overall size of :math:`L` is *not* free: it weighs the
  parameter channel against the performance channel (on the arm, at
  :math:`L = \\operatorname{diag}(0.163, 0.580)`, :math:`\\gamma(cL)` is 37.0, 25.1
  and 91.3 for c = 0.1, 1, 10);
* a coarse grid, per block, of log-scale :math:`\\sigma` (:math:`S_i = \\sigma I`
  + shape) times, for 2x2 blocks, shapes
  :math:`s\\,[\\cos 2\\phi, \\sin 2\\phi; \\sin 2\\phi, -\\cos 2\\phi]` (half
  log-condition :math:`s`, eigenvector angle φ); other block sizes get the
  scale grid only;
* Nelder–Mead in the :math:`S_i` coordinates from the best grid point.

The result is an *upper bound* on :math:`\\gamma^\\star` (a verified controller
attains it; the search over a nonconvex landscape may miss a better
:math:`L`). A lower bound is the scheduled design's optimum (an LTI controller
is a scheduled controller that ignores p). On the arm the search gives 23.47
(approximate LFT) and 21.18 (exact LFT) in about 2.5 s each; the D-K iteration
from :math:`L = I` it replaces stopped at 25.05 and 27.90, and an earlier
Nelder–Mead over :math:`L` reached 25.86 on the exact plant.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.linalg import block_diag, expm
from scipy.optimize import minimize

from ..errors import SynthesisError, VerificationError
from ..hinf.projected import DEFAULT_BACKOFF, HinfDesign, ProjectedLmis, finish_lti_design
from ..hinf.standard_form import StandardForm
from ..results import Design
from ..systems.plant import GeneralizedPlant, lft_lower
from ..systems.scheduling import ParameterChannel
from .verify import FrozenGridCheck, frozen_grid_check, plant_scheduling

__all__ = [
    "GRID_ANGLES",
    "GRID_ANISOTROPIES",
    "GRID_LOG_SCALES",
    "RobustLtiDesign",
    "ScalingSearch",
    "robust_lti_synthesis",
    "scaling_from_coordinates",
    "search_scaling",
]

#: Log-scales σ of the coarse grid (:math:`L_i = e^{\\sigma} \\cdot` shape):
#: :math:`10^{-3} \\dots 10^{3}`, one per decade. The plants are balanced, so
#: the best scale is O(1) give or take a few decades (0.05-0.4 on the arm).
GRID_LOG_SCALES = tuple(np.log(10.0) * np.arange(-3, 4))

#: Half log-conditions :math:`s` of the 2x2 shapes (condition :math:`e^{2s}`:
#: 4.5 and 20), and the number of eigenvector angles φ on [0, π) (30° apart).
#: With the 7 scales: 7 x (1 + 2 x 6) = 91 grid scalings for one 2x2 block.
#: On the arm a 25 x 25 x 17 grid over (σ, S) showed a single basin; the
#: 91-point grid lands in it, and the refinement then agrees with longer,
#: tighter searches to 5e-5 relative (see the slow test).
GRID_ANISOTROPIES = (0.75, 1.5)
GRID_ANGLES = 6

#: Nelder–Mead from the best grid point: evaluation limit, first-simplex size
#: and stopping tolerance in the log coordinates (1e-2 changes L by 1%), and
#: relative γ tolerance (γ(L) is flat at its minimum: 1% in L moves it by
#: about 1e-4). A restart from where it stops gained less than 5e-5 on the arm.
REFINE_MAX_EVALUATIONS = 120
REFINE_SIMPLEX = 0.3
REFINE_XATOL = 1e-2
REFINE_FRTOL = 1e-4


@dataclass(frozen=True)
class ScalingSearch:
    """The search over constant scalings.

    Attributes
    ----------
    scaling : ndarray
        The best :math:`L` found.
    gamma : float
        :math:`\\gamma(L)` there (the probe's value).
    evaluations : int
        Number of scalings :math:`L` at which :math:`\\gamma(L)` was solved.
    grid_evaluations : int
        How many of them were the coarse grid.
    grid_gamma : float
        Best γ on the coarse grid.
    identity_gamma : float
        :math:`\\gamma(I)` (``inf`` if infeasible), for reference.
    failed : int
        Evaluations where the SDP was infeasible or the solver failed (counted as ∞).
    time_s : float
        Wall time of the search, s.
    """

    scaling: np.ndarray
    gamma: float
    evaluations: int
    grid_evaluations: int
    grid_gamma: float
    identity_gamma: float
    failed: int
    time_s: float


#: :attr:`Design.method` of a robust LTI design.
METHOD = "robust LTI H∞ with constant scalings (projected LMIs, search over L)"


@dataclass(frozen=True, kw_only=True, repr=False)
class RobustLtiDesign(Design):
    """A verified robust LTI H∞ design.

    The common fields are those of :class:`~hinfblocks.synthesis.results.Design`:
    ``controller`` (the LTI :class:`StateSpace` from ``y`` to ``u``, r not used),
    ``design_level`` (the γ it was built for), ``verified_value`` (the worst
    frozen-parameter H∞ norm of :attr:`frozen`; the scaled-norm check that certifies
    the whole range is ``design.verified_value``), ``poles`` (the closed loop's at the
    **nominal** parameter, the center :math:`\\delta = 0`), ``closed_loop`` (:math:`F_l(P, K)` as a
    :class:`GeneralizedPlant` that keeps the parameter channel ``(z_r, w_r)``),
    ``solver_stats`` (every SDP: the whole search over L and the final design) and
    ``design_time`` (search, final design and verification, s).

    Attributes
    ----------
    design : HinfDesign
        The constant-scaled design at the best scaling (controller, γ, scaled-norm check).
    gamma_optimal : float
        :math:`\\gamma(L)` at the best scaling found: an upper bound on the
        constant-scaling robust LTI optimum.
    scaling : ndarray
        The best :math:`L` found on the parameter channel.
    search : ScalingSearch
    frozen : FrozenGridCheck
        Frozen-parameter check of the LTI controller over the declared range (raw units).
    scheduling : ParameterChannel
        The plant's parameter channel (names, declared ranges, repetitions).
    """

    design: HinfDesign
    gamma_optimal: float
    scaling: np.ndarray
    search: ScalingSearch
    frozen: FrozenGridCheck
    scheduling: ParameterChannel

    extra_summary_fields = ("gamma_optimal", "scaling")

    def bound_statement(self) -> str:
        """What :attr:`gamma_optimal` is, in one sentence (for reports)."""
        s = self.search
        return (f"γ = {self.gamma_optimal:.4f} is an upper bound on the robust LTI optimum with "
                f"constant scalings, attained by a verified controller; found by a coarse grid of "
                f"{s.grid_evaluations} scalings L and Nelder–Mead refinement ({s.evaluations} L "
                f"evaluated, {s.time_s:.1f} s), a local search over a nonconvex problem that "
                "could miss a better L")


def _block_sizes(channel: ParameterChannel) -> list[int]:
    return [k * (k + 1) // 2 for k in channel.repetitions]


def scaling_from_coordinates(x, channel: ParameterChannel) -> np.ndarray:
    """:math:`L = \\operatorname{diag}(\\operatorname{expm}(S_i))`; ``x`` stacks the upper
    triangles (row by row) of the symmetric :math:`S_i`."""
    x = np.asarray(x, dtype=float)
    parts, start = [], 0
    for k, m in zip(channel.repetitions, _block_sizes(channel), strict=True):
        S = np.zeros((k, k))
        S[np.triu_indices(k)] = x[start:start + m]
        S = S + np.triu(S, 1).T
        parts.append(expm(S))
        start += m
    return block_diag(*parts)


def _grid_block(k: int) -> list[np.ndarray]:
    """The coarse-grid values of one block's coordinates (upper triangle of :math:`S_i`)."""
    shapes = [np.zeros((k, k))]
    if k == 2:
        for s in GRID_ANISOTROPIES:
            for phi in np.arange(GRID_ANGLES) * np.pi / GRID_ANGLES:
                c, d = np.cos(2 * phi), np.sin(2 * phi)
                shapes.append(s * np.array([[c, d], [d, -c]]))
    iu = np.triu_indices(k)
    return [(sigma * np.eye(k) + shape)[iu] for sigma in GRID_LOG_SCALES for shape in shapes]


def search_scaling(lmis: ProjectedLmis, channel: ParameterChannel,
                   progress: Callable[[str], None] | None = None) -> ScalingSearch:
    """Minimize :math:`\\gamma(L)` over constant scalings: coarse grid, then Nelder–Mead.

    ``lmis`` must be built with ``fixed_scaling=True``; each evaluation is one
    DPP re-solve (:meth:`ProjectedLmis.gamma_at_scaling`). ``progress``, if
    given, receives a line after the grid and after the refinement.

    Raises
    ------
    SynthesisError
        When :math:`\\gamma(L)` is infeasible at every scaling tried.
    """
    start = time.perf_counter()
    cache: dict[tuple, float] = {}

    def gamma(x) -> float:
        key = tuple(np.round(np.asarray(x, dtype=float), 12))
        if key not in cache:
            cache[key] = lmis.gamma_at_scaling(scaling_from_coordinates(x, channel))
        return cache[key]

    identity = gamma(np.zeros(sum(_block_sizes(channel))))
    grid = [np.concatenate(parts)
            for parts in itertools.product(*(_grid_block(k) for k in channel.repetitions))]
    values = np.array([gamma(x) for x in grid])
    grid_evaluations = len(cache)
    if not np.any(np.isfinite(values)):
        raise SynthesisError(
            f"robust LTI: the constant-scaled H∞ problem is infeasible at all "
            f"{grid_evaluations} scalings of the coarse grid (log-scales "
            f"{np.round(np.exp(GRID_LOG_SCALES), 4).tolist()}): no LTI controller was found "
            "that is robust over the whole parameter range; shrink the range or the weights")
    if progress is not None:
        progress(f"robust LTI: coarse grid of {grid_evaluations} scalings, best γ "
                 f"{values.min():.4f} ({time.perf_counter() - start:.1f} s); Nelder–Mead")
    x0 = grid[int(np.argmin(values))]
    minimize(gamma, x0, method="Nelder-Mead",
             options=dict(initial_simplex=np.vstack([x0, x0 + REFINE_SIMPLEX * np.eye(x0.size)]),
                          maxfev=REFINE_MAX_EVALUATIONS, xatol=REFINE_XATOL,
                          fatol=REFINE_FRTOL * values.min()))
    best_key = min(cache, key=cache.get)
    failed = sum(1 for v in cache.values() if not np.isfinite(v))
    if progress is not None:
        progress(f"robust LTI: best γ {cache[best_key]:.4f} after {len(cache)} scalings "
                 f"({time.perf_counter() - start:.1f} s)")
    return ScalingSearch(scaling_from_coordinates(best_key, channel), cache[best_key], len(cache),
                         grid_evaluations, float(values.min()), identity, failed,
                         time.perf_counter() - start)


def robust_lti_synthesis(plant: GeneralizedPlant, *,
                         performance: tuple[str, str] = ("z", "w"), measurement: str = "y",
                         control: str = "u", backoff: float = DEFAULT_BACKOFF,
                         points: int | None = None,
                         progress: Callable[[str], None] | None = None) -> RobustLtiDesign:
    """Robust LTI H∞ controller: the best constant scaling found by :func:`search_scaling`.

    Parameters
    ----------
    plant, performance, measurement, control
        As for :func:`hinfblocks.synthesis.lpv.synthesis.lft_synthesis` (the ranges and
        repetitions from ``plant.scheduling``; a plant without it raises ValueError).
    backoff : float
        Design γ over :math:`\\gamma(L)` at the best scaling.
    points : int, optional
        Frozen-grid points per parameter (default as in
        :func:`~hinfblocks.synthesis.lpv.verify.frozen_grid_check`).
    progress : callable, optional
        Receives progress lines of the search (see :func:`search_scaling`).

    Raises
    ------
    SynthesisError
        When no scaling gives a feasible problem, or the final solve fails.
    VerificationError
        When the final controller fails the scaled-norm or frozen-parameter check.
    """
    start = time.perf_counter()
    if not backoff >= 1:
        raise ValueError(f"backoff must be >= 1; got {backoff}")
    channel = plant_scheduling(plant, "the robust LTI synthesis")
    parameter = (channel.output, channel.input)
    form = StandardForm.from_plant(plant, parameter, performance, measurement, control)
    lmis = ProjectedLmis(form, fixed_scaling=True)
    search = search_scaling(lmis, channel, progress)
    lmis.set_scaling(search.scaling)
    optimum = lmis.minimize_gamma("robust LTI: γ at the best scaling found")
    design = finish_lti_design(lmis, form, search.scaling, optimum, backoff, None, start, plant,
                               parameter, performance, measurement, control)
    frozen = frozen_grid_check(plant, design.controller, design.design_level, points=points,
                               performance=performance, measurement=measurement,
                               control=control)
    if not frozen.passed:
        raise VerificationError(
            f"the robust LTI controller fails the frozen-parameter check: {frozen.describe()}"
        )
    closed = lft_lower(plant, design.controller, measurement, control)
    return RobustLtiDesign(
        controller=design.controller, method=METHOD, design_level=design.design_level,
        verified_value=frozen.worst_norm, certified=True, stable=True, poles=closed.system.poles(),
        solver_stats=lmis.stats, design_time=time.perf_counter() - start, closed_loop=closed,
        notes=("gamma_optimal is an upper bound: the search over L is local (nonconvex)",),
        design=design, gamma_optimal=optimum.gamma, scaling=search.scaling, search=search,
        frozen=frozen, scheduling=channel)

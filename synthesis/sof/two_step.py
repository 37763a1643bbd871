"""Finite-frequency static output-feedback synthesis: the paper's heuristic and the baselines.

:func:`two_step_synthesis` is the method of the SEA paper (section 3.4, after
Li & Gao 2014 and Hao & Duan 2016):

1. solve the full-information LMI (24)-(26) for :math:`[K_1, K_2]` at the level
   :math:`\\gamma`;
2. minimize :math:`\\varepsilon` in (27) with the multipliers fixed; at
   :math:`\\varepsilon \\le 0` return :math:`K = X^{-1}Y`, otherwise set
   :math:`K_1 = KC_y`, :math:`K_2 = KD_{yw}` and repeat;
3. after :math:`i_{\\max}` iterations (or when :math:`\\varepsilon` stalls),
   relax :math:`\\gamma \\leftarrow \\rho\\gamma` and go back to 1.

Stability is part of the specification: the decay-margin LMI of
:class:`~hinfblocks.synthesis.sof.problem.DecayMargin` sits in both steps,
and every gain is verified by
:func:`~hinfblocks.synthesis.sof.verify.verify_gain` before it is returned.
A gain already known to meet the specification (a given start, or
:math:`K = 0` on a plant whose open loop meets it) seeds step 2 at every
level at or above its own peak when step 1's multipliers fail there, and is
returned itself (certified) when no level gives a gain: the heuristic never
reports "relax further" on a problem that a known gain solves.
:func:`full_frequency_synthesis` is the full-frequency H∞ baseline (32)
through the same machinery. :func:`~hinfblocks.synthesis.sof.refine.refined_synthesis`
improves a gain locally.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from ..errors import SynthesisError, VerificationError
from ..lmi.gkyp import FrequencyRange, range_peak
from ..lmi.sdp import FAILED, SolverStats
from ..systems.lti import StateSpace
from ..systems.plant import lft_lower
from .lmis import SolveSession, full_information_lmi, iteration_lmi, structure
from .problem import GainBound, SofProblem
from .verify import (
    SofResult,
    channel_system,
    check_gain_limits,
    check_stability,
    sof_result,
)

__all__ = [
    "two_step_synthesis", "two_step_iteration", "full_information_level", "check_plant_set",
    "full_frequency_problem", "full_frequency_synthesis", "closed_loop_peak", "feasible_peak",
    "MAX_GAIN_UPDATES", "RELAXATION", "MAX_RELAXATIONS",
]

#: The paper's iteration limit i_max (section 4): step-2 LMI solves, each updating
#: the gain, at one γ before γ is relaxed. (Not the solver's
#: :data:`~hinfblocks.synthesis.lmi.sdp.SOLVER_MAX_ITERATIONS`.)
MAX_GAIN_UPDATES = 15
#: γ relaxation factor of step 3 (the paper does not give one): 20 % per
#: relaxation reaches a level 10x the start in 13 relaxations.
RELAXATION = 1.2
#: Relaxations before giving up.
MAX_RELAXATIONS = 40
#: ε counts as stalled when one iteration lowers it by less than this
#: (absolute; the LMIs are normalized to O(1) blocks): more iterations at this
#: level are then wasted and step 3 relaxes γ at once.
STALL_TOLERANCE = 1e-5
#: Exogenous inputs entering with ``||[B_w; D_zw; D_yw]||`` above this are
#: rescaled to norm 1 before the LMIs (COMPleib HF2D11 has 1.4e5): the
#: full-information step's variables are bounded (FI_VARIABLE_BOUND) and a
#: huge input direction pushes every useful solution beyond that bound.
INPUT_SCALE_THRESHOLD = 1e2
#: Relative accuracy of the bisection for the full-information level: the
#: level only seeds step 1, which relaxes it by RELAXATION steps anyway.
FI_LEVEL_RTOL = 0.02
#: The bisection stops going down below this fraction of the open-loop peak: a
#: channel a gain can cancel exactly (e.g. the SEA at K_d = K_s) has level 0.
FI_LEVEL_FLOOR = 1e-6


def _initial_reference(problem: SofProblem) -> float:
    """A scale for the objective's γ: the open-loop band peak when finite and positive."""
    channel = problem.channels()[0]
    system = StateSpace(problem.plant.A, channel.Bw, channel.Cz, channel.Dzw)
    try:
        value = range_peak(system, problem.objective.range).value
    except ValueError:
        value = np.inf
    return value if np.isfinite(value) and value > 0 else 1.0


def full_information_level(problem: SofProblem, stats: SolverStats | None = None,
                           loop=None, rtol: float = FI_LEVEL_RTOL, *,
                           session: SolveSession | None = None) -> float:
    """The smallest objective level at which the full-information LMI (24) is feasible.

    Bisection (relative accuracy ``rtol``) from the open-loop band peak; the
    default starting level of step 1. The LMI is only sufficient, so this is
    not a bound on what a static gain can reach.

    ``session`` shares the solves with the rest of a synthesis (default: a new
    :class:`~hinfblocks.synthesis.sof.lmis.SolveSession` on ``stats``).

    Raises :class:`SynthesisError` when no level up to 1e6 x the reference works.
    """
    loop = loop if loop is not None else problem.decay_loop()[0]
    session = session if session is not None else SolveSession(stats)
    lmi = full_information_lmi(structure(problem, loop))
    rest = [c.bound for c in problem.constraints]

    def feasible(level):
        lmi.set(problem, [level] + rest, loop, problem.decay.sigma)
        return session.solve(lmi.problem) != FAILED and lmi.F.value is not None

    upper = _initial_reference(problem)
    floor = FI_LEVEL_FLOOR * upper
    for _ in range(20):
        if feasible(upper):
            break
        upper *= 2.0
    else:
        raise SynthesisError(
            f"the full-information LMI (24) is infeasible for every level of "
            f"{problem.objective.name} up to {upper:.3g}: relax the constraints "
            f"{[c.describe() for c in problem.constraints]} or the decay margin "
            f"sigma={problem.decay.sigma:g}"
        )
    lower = upper / 2.0
    while feasible(lower):
        if lower < floor:
            return lower
        upper, lower = lower, lower / 2.0
    while upper / lower > 1 + rtol:
        middle = np.sqrt(upper * lower)
        upper, lower = (middle, lower) if feasible(middle) else (upper, middle)
    return upper


def check_plant_set(problems) -> tuple[SofProblem, ...]:
    """Validate a set of problems that one gain must solve: non-empty, one structure, one spec.

    Every problem must have the same signal partition and sizes, the same
    bounds (ranges and levels), decay margin and passivity bounds; only the
    plant data may differ. Raises ``ValueError`` saying what differs.
    """
    if isinstance(problems, SofProblem):
        problems = (problems,)
    problems = tuple(problems)
    if not problems:
        raise ValueError("the plant set is empty: give at least one plant (problem)")
    for index, problem in enumerate(problems):
        if not isinstance(problem, SofProblem):
            raise TypeError(f"plant set entry {index} must be a SofProblem; got "
                            f"{type(problem).__name__}")
    first = problems[0]
    signature = _signature(first)
    for index, problem in enumerate(problems[1:], start=1):
        other = _signature(problem)
        if other != signature:
            differing = [name for name, a, b in zip(_SIGNATURE_FIELDS, signature, other,
                                                    strict=True) if a != b]
            raise ValueError(
                f"the plant set is inconsistent: plant {index} differs from plant 0 in "
                f"{', '.join(differing)}; every plant needs the same signals, sizes and "
                "specification"
            )
    return problems


_SIGNATURE_FIELDS = ("inputs", "outputs", "states", "bounds", "decay margin", "passivity",
                     "measured/control", "min_margin/max_gain")


def _signature(problem: SofProblem) -> tuple:
    plant = problem.plant
    return (tuple(plant.inputs), tuple(plant.outputs), plant.n_states,
            tuple((b.output, b.input, b.range, b.bound) for b in problem.bounds),
            problem.decay.sigma, problem.passivity, (problem.measured, problem.control),
            (problem.min_margin, problem.max_gain))


def feasible_peak(problem: SofProblem, K, loop: StateSpace | None = None) -> float | None:
    """The objective's band peak (upper end) for ``K`` if ``K`` meets everything else, else None.

    "Everything else": a stable loop, the decay margin, every constraint bound,
    the gain cap and the perturbation margin of ``problem`` (no certificate is
    computed; a gain that passes is one the heuristic may start from).
    """
    K = np.atleast_2d(np.asarray(K, float))
    loop = loop if loop is not None else problem.decay_loop()[0]
    try:
        closed, _, _ = check_stability(problem, K, loop)
        check_gain_limits(problem, K, loop)
    except VerificationError:
        return None
    for bound in problem.constraints:
        if range_peak(channel_system(closed, bound), bound.range).value > bound.bound:
            return None
    objective = problem.objective
    return float(range_peak(channel_system(closed, objective), objective.range).upper)


def _known_gain(problem: SofProblem, start, loop) -> tuple[np.ndarray, float] | None:
    """``(K, peak)`` of the first feasible gain among ``start`` and :math:`K = 0`, or None."""
    m, ny = problem.Bu.shape[1], problem.Cy.shape[0]
    candidates = [] if start is None else [start.gain if isinstance(start, SofResult) else start]
    candidates.append(np.zeros((m, ny)))
    for K in candidates:
        K = np.atleast_2d(np.asarray(K, float))
        if K.shape != (m, ny):
            raise ValueError(f"the start gain must be {m}x{ny} (u x y); got {K.shape}")
        peak = feasible_peak(problem, K, loop)
        if peak is not None:
            return K, peak
    return None


def two_step_synthesis(problem: SofProblem, gamma: float | None = None, *, start=None,
                       max_iterations: int = MAX_GAIN_UPDATES, relaxation: float = RELAXATION,
                       max_relaxations: int = MAX_RELAXATIONS,
                       time_scale: float | None = None,
                       method: str = "paper") -> SofResult:
    """The paper's two-step heuristic with γ relaxation (eqs. 24-27, steps 1-3).

    A discrete-time problem (sampled plant, discrete ranges) runs the same
    steps with the discrete LMIs (:mod:`~hinfblocks.synthesis.sof.lmis`) and
    no time scaling. Passivity bounds are not part of the heuristic's LMIs:
    a problem with them raises ``ValueError`` (use
    :func:`~hinfblocks.synthesis.sof.refine.refined_synthesis`).

    Parameters
    ----------
    problem : SofProblem
    gamma : float, optional
        Starting level of the objective; default ``problem.objective.bound``,
        else the full-information minimum (:func:`full_information_level`).
    start : SofResult or ndarray, optional
        A gain believed to meet the specification. The first of ``start`` and
        :math:`K = 0` that does (:func:`feasible_peak`) seeds step 2 at the
        levels at or above its peak where step 1 fails, and is returned,
        certified at its own peak, if the heuristic finds no gain at all.
    max_iterations : int
        :math:`i_{\\max}` of step 3.
    relaxation : float
        Factor :math:`\\rho > 1` of each γ relaxation.
    max_relaxations : int
    time_scale : float, optional
        :math:`\\omega_0` (rad/s): the LMIs are solved for the problem in the
        time unit :math:`1/\\omega_0` (:meth:`SofProblem.time_scaled`; the gain
        is unchanged). Default: the plant's fastest mode. The fixed multiplier
        ``[I; I]`` of (25) weights :math:`\\dot x` and :math:`x` alike, which
        suits only a plant whose modes are O(1) in the time unit: on the SEA
        (modes up to 76 rad/s) it lowers the first successful level at
        0.6 K_s from about 0.11 to 0.026.
    method : str
        The ``method`` recorded in the result.

    Returns
    -------
    SofResult
        ``design_level`` is the level at which (27) reached ε <= 0.

    Raises
    ------
    SynthesisError
        When no level up to the last relaxation works and no known gain meets
        the specification; the message names the objective bound to relax (and
        the constraints and margin involved).
    """
    if problem.passivity:
        raise ValueError(
            "passivity bounds are not part of the heuristic's LMIs; use refined_synthesis, or "
            "drop them with problem.without_passivity()"
        )
    begin = time.perf_counter()
    stats = SolverStats()
    loop, _ = problem.decay_loop()
    rest = [b.bound for b in problem.constraints]
    known = _known_gain(problem, start, loop)

    def accept(K, level, total_iterations, history):
        return sof_result(problem, K, [level] + rest, method=method, stats=stats,
                          iterations=total_iterations, history=history, start_time=begin,
                          loop=loop)

    try:
        return two_step_iteration([problem], accept, gamma, stats, seed=known,
                                  max_iterations=max_iterations, relaxation=relaxation,
                                  max_relaxations=max_relaxations, time_scale=time_scale)
    except SynthesisError as error:
        if known is None:
            raise
        note = (f"the heuristic found no gain ({error}); the known gain that meets the "
                "specification is returned, certified at its own peak")
        try:
            return sof_result(problem, known[0], [None] + rest, method=method, stats=stats,
                              iterations=0, history=[known[1]], start_time=begin, loop=loop,
                              notes=(note,))
        except VerificationError:
            raise error from None


class _ScaledPlantSet:
    """The problems as the LMIs see them: time- and input-scaled, with decay loops and LMIs.

    All problems are time-scaled by the first one's fastest mode (or
    ``time_scale``) and input-scaled by one factor :math:`c`
    (:data:`INPUT_SCALE_THRESHOLD`); the objective's level :math:`\\gamma`
    of the original problems is :math:`\\gamma c` here.
    """

    def __init__(self, originals, stats: SolverStats, time_scale: float | None):
        self.originals = originals
        self.stats = stats
        self.session = SolveSession(stats)
        #: Step-2 SDPs solved so far, over all levels (the results' ``iterations``).
        self.iterations = 0
        first = originals[0]
        omega0 = first.natural_frequency() if time_scale is None else float(time_scale)
        size = first.exogenous_scale()
        self.c = 1.0 / size if size > INPUT_SCALE_THRESHOLD else 1.0
        scaled = [p.time_scaled(omega0) for p in originals]
        self.problems = [p.input_scaled(self.c) for p in scaled] if self.c != 1.0 else scaled
        self.loops = [p.decay_loop()[0] for p in self.problems]
        key = structure(self.problems[0], self.loops[0])
        self.full_information = full_information_lmi(key)
        self.iteration = iteration_lmi(key, len(self.problems))

    def starting_level(self, gamma: float | None) -> float:
        """``gamma``, else the objective's stated bound, else the full-information minimum."""
        if gamma is None:
            gamma = self.originals[0].objective.bound
        if gamma is None:
            gamma = full_information_level(self.problems[0], self.stats, self.loops[0],
                                           session=self.session) / self.c
        gamma = float(gamma)
        if not (np.isfinite(gamma) and gamma > 0):
            raise ValueError(f"gamma must be a positive finite level; got {gamma}")
        return gamma

    def levels(self, gamma: float) -> list[float]:
        """The scaled objective level and the constraints' levels."""
        return [gamma * self.c] + [bound.bound for bound in self.problems[0].constraints]

    def step1(self, gamma: float):
        """Step 1 on every plant: ``(multipliers, "")``, or ``(None, why it failed)``."""
        fi, multipliers = self.full_information, []
        for index, (problem, loop) in enumerate(zip(self.problems, self.loops, strict=True)):
            fi.set(problem, self.levels(gamma), loop, problem.decay.sigma)
            if self.session.solve(fi.problem) == FAILED or fi.F.value is None:
                return None, f"full-information LMI of plant {index} infeasible at {gamma:.6g}"
            try:
                multipliers.append(fi.gains())
            except np.linalg.LinAlgError:
                return None, f"singular F in plant {index}'s full-information solution"
        return multipliers, ""

    def multipliers_of(self, K) -> list:
        """Step 2's multipliers :math:`(KC_y, KD_{yw}, KC_s)` of a gain, per plant."""
        return [(K @ p.Cy, K @ p.Dyw, K @ loop.C)
                for p, loop in zip(self.problems, self.loops, strict=True)]

    def step2(self, gamma: float, multipliers, max_iterations: int):
        """Iterate eq. (27) at ``gamma``; yields ``(K, epsilon)`` until it stalls or fails.

        The reason it stopped is left in :attr:`stop_reason`.
        """
        it = self.iteration
        it.set_plant(self.problems, self.levels(gamma), self.loops, self.problems[0].decay.sigma)
        previous = np.inf
        self.stop_reason = f"no epsilon <= 0 in {max_iterations} iterations at {gamma:.6g}"
        for _ in range(max_iterations):
            it.set_multipliers(multipliers)
            self.iterations += 1
            if self.session.solve(it.problem) == FAILED or it.epsilon.value is None:
                self.stop_reason = f"iteration SDP failed ({it.problem.status}) at {gamma:.6g}"
                return
            epsilon = float(it.epsilon.value)
            try:
                K = it.gain()
            except np.linalg.LinAlgError:
                self.stop_reason = f"singular X at {gamma:.6g}"
                return
            yield K, epsilon
            if previous - epsilon < STALL_TOLERANCE:
                self.stop_reason = f"epsilon stalled at {epsilon:.3g} for level {gamma:.6g}"
                return
            previous = epsilon
            multipliers = self.multipliers_of(K)

    def failure(self, history, last_error: str) -> SynthesisError:
        """The error of a heuristic that found no gain: what to relax."""
        original = self.originals[0]
        many = len(self.originals) > 1
        plants = f" on all {len(self.originals)} plants" if many else ""
        return SynthesisError(
            f"the heuristic found no gain for {original.objective.name}{plants} up to the level "
            f"{history[-1]:.6g} after {len(history)} levels ({last_error}); relax "
            f"{original.objective.name} further"
            + (f", or the constraints {[c.describe() for c in original.constraints]}"
               if original.constraints else "")
            + (f", or the decay margin sigma={original.decay.sigma:g}"
               if original.decay.sigma else "")
            + (", or shrink the plant set" if many else "")
        )


def _try_level(plants: _ScaledPlantSet, gamma: float, multipliers, accept, history,
               max_iterations: int):
    """Step 2 at ``gamma`` from ``multipliers``: ``(result, "")`` or ``(None, why not)``."""
    last_error = ""
    for K, epsilon in plants.step2(gamma, multipliers, max_iterations):
        if epsilon <= 0:
            try:
                return accept(K, gamma, plants.iterations, list(history)), ""
            except VerificationError as error:
                last_error = f"epsilon <= 0 at {gamma:.6g} but {error}"
    return None, last_error or plants.stop_reason


def two_step_iteration(problems, accept, gamma: float | None = None,
                       stats: SolverStats | None = None, *, seed=None,
                       max_iterations: int = MAX_GAIN_UPDATES, relaxation: float = RELAXATION,
                       max_relaxations: int = MAX_RELAXATIONS,
                       time_scale: float | None = None):
    """Steps 1-3 for one gain shared by every problem of ``problems`` (one plant each).

    Step 1 solves the full-information LMI (24) of each plant at the level
    (one multiplier triple per plant); step 2 minimizes ε in (27) with one
    set of Lyapunov variables per plant and one :math:`X, Y` for all
    (:class:`~hinfblocks.synthesis.sof.lmis.IterationLmi`). All problems are
    time-scaled by the first one's fastest mode and input-scaled alike. At
    ε <= 0, ``accept(K, gamma, iterations, history)`` verifies the gain on the
    original problems and returns the result (a
    :class:`~hinfblocks.synthesis.errors.VerificationError` moves on).
    ``seed = (K, peak)``, a gain known to meet the specification with its
    objective peak: at levels from ``peak`` on where step 1's multipliers give
    no gain, step 2 is also tried from ``K``'s multipliers.

    Raises
    ------
    SynthesisError
        When no level up to the last relaxation gives a gain.
    """
    if not relaxation > 1:
        raise ValueError(f"relaxation must be > 1; got {relaxation}")
    if max_iterations < 1 or max_relaxations < 0:
        raise ValueError(
            f"max_iterations must be >= 1 and max_relaxations >= 0; got {max_iterations}, "
            f"{max_relaxations}"
        )
    stats = stats if stats is not None else SolverStats()
    plants = _ScaledPlantSet(check_plant_set(problems), stats, time_scale)
    gamma = plants.starting_level(gamma)
    history, last_error = [], ""
    for _ in range(max_relaxations + 1):
        history.append(gamma)
        starts = []
        multipliers, last_error = plants.step1(gamma)
        if multipliers is not None:
            starts.append(multipliers)
        if seed is not None and gamma >= seed[1]:
            starts.append(plants.multipliers_of(seed[0]))
        for index, start in enumerate(starts):
            result, reason = _try_level(plants, gamma, start, accept, history, max_iterations)
            if result is not None:
                return result
            if index == 0 and multipliers is not None:
                last_error = reason
        gamma *= relaxation
    raise plants.failure(history, last_error)


def full_frequency_problem(problem: SofProblem) -> SofProblem:
    """The same problem with the objective over all frequencies (eq. 32)."""
    obj = problem.objective
    whole = FrequencyRange("full", sample_time=obj.range.sample_time)
    full = GainBound(obj.output, obj.input, whole, obj.bound, obj.label)
    return dataclasses.replace(problem, objective=full)


def full_frequency_synthesis(problem: SofProblem, gamma: float | None = None,
                             **options) -> SofResult:
    """The full-frequency H∞ baseline (32): the objective bound on every frequency.

    Same heuristic (:func:`two_step_synthesis`) with the objective's range
    replaced by the whole axis; the result's ``band_peak`` is the H∞ norm of
    the objective channel.
    """
    return two_step_synthesis(full_frequency_problem(problem), gamma,
                           method="full-frequency", **options)


def closed_loop_peak(problem: SofProblem, K, bound: GainBound | None = None) -> float:
    """The band peak of ``bound`` (default the objective) for the gain ``K`` (no verification)."""
    bound = bound or problem.objective
    closed = lft_lower(problem.plant, np.atleast_2d(K), problem.measured, problem.control)
    return range_peak(channel_system(closed, bound), bound.range).value

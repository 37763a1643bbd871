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
:class:`~hinfblocks.synthesis.sof_problem.DecayMargin` sits in both steps,
and every gain is verified by
:func:`~hinfblocks.synthesis.sof_verify.verify_gain` before it is returned.
:func:`full_frequency_synthesis` is the full-frequency H∞ baseline (32)
through the same machinery. :func:`refined_synthesis` (in
:mod:`~hinfblocks.synthesis.sof_refine`) improves a gain locally.
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import SynthesisError, VerificationError
from ..lmi.gkyp import FrequencyRange, range_peak
from ..lmi.sdp import FAILED, SolverStats, solve
from ..systems.lti import StateSpace
from ..systems.plant import lft_lower
from .lmis import full_information_lmi, iteration_lmi, structure
from .problem import GainBound, SofProblem
from .verify import (
    SofResult,
    channel_system,
    is_certified,
    is_stable,
    verify_gain,
    verify_passivity,
)

#: The paper's iteration limit i_max (section 4).
MAX_ITERATIONS = 15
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
                           loop=None, rtol: float = FI_LEVEL_RTOL) -> float:
    """The smallest objective level at which the full-information LMI (24) is feasible.

    Bisection (relative accuracy ``rtol``) from the open-loop band peak; the
    default starting level of step 1. The LMI is only sufficient, so this is
    not a bound on what a static gain can reach.

    Raises :class:`SynthesisError` when no level up to 1e6 x the reference works.
    """
    loop = loop if loop is not None else problem.decay_loop()[0]
    lmi = full_information_lmi(structure(problem, loop))
    rest = [c.bound for c in problem.constraints]

    def feasible(level):
        lmi.set(problem, [level] + rest, loop, problem.decay.sigma)
        return solve(lmi.problem, stats, fallback=False) != FAILED and lmi.F.value is not None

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


def _result(problem, K, claimed, method, stats, iterations, history, start, loop,
            notes=(), floor: float = 0.0) -> SofResult:
    closed, checks, poles, moved = verify_gain(problem, K, claimed, stats, loop, floor=floor)
    passivity = verify_passivity(problem, closed, stats)
    return SofResult(
        gain=np.atleast_2d(np.asarray(K, float)), method=method, closed_loop=closed,
        claimed_bound=checks[0].claimed, band_peak=checks[0].peak, checks=checks,
        certified=is_certified(checks, passivity),
        stable=is_stable(poles, problem.sample_time), poles=poles, movable_poles=moved,
        decay_margin=problem.decay.sigma, stats=stats.summary(), iterations=iterations,
        gamma_history=tuple(history), synthesis_time=time.perf_counter() - start,
        notes=tuple(notes), passivity=passivity, sample_time=problem.sample_time,
    )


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
                     "measured/control")


def _signature(problem: SofProblem) -> tuple:
    plant = problem.plant
    return (tuple(plant.inputs), tuple(plant.outputs), plant.n_states,
            tuple((b.output, b.input, b.range, b.bound) for b in problem.bounds),
            problem.decay.sigma, problem.passivity, (problem.measured, problem.control))


def two_step_synthesis(problem: SofProblem, gamma: float | None = None, *,
                    max_iterations: int = MAX_ITERATIONS, relaxation: float = RELAXATION,
                    max_relaxations: int = MAX_RELAXATIONS,
                    time_scale: float | None = None,
                    method: str = "paper") -> SofResult:
    """The paper's two-step heuristic with γ relaxation (eqs. 24-27, steps 1-3).

    A discrete-time problem (sampled plant, discrete ranges) runs the same
    steps with the discrete LMIs (:mod:`~hinfblocks.synthesis.sof_lmis`) and
    no time scaling. Passivity bounds are not part of the heuristic's LMIs:
    a problem with them raises ``ValueError`` (use
    :func:`~hinfblocks.synthesis.sof_refine.refined_synthesis`).

    Parameters
    ----------
    problem : SofProblem
    gamma : float, optional
        Starting level of the objective; default ``problem.objective.bound``,
        else the full-information minimum (:func:`full_information_level`).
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

    Returns
    -------
    SofResult
        ``claimed_bound`` is the level at which (27) reached ε <= 0.

    Raises
    ------
    SynthesisError
        When no level up to the last relaxation works; the message names the
        objective bound to relax (and the constraints and margin involved).
    """
    if problem.passivity:
        raise ValueError(
            "passivity bounds are not part of the heuristic's LMIs; use refined_synthesis, or "
            "drop them with problem.without_passivity()"
        )
    start = time.perf_counter()
    stats = SolverStats()
    loop, _ = problem.decay_loop()

    def accept(K, gamma, total_iterations, history):
        return _result(problem, K, [gamma] + [b.bound for b in problem.constraints], method,
                       stats, total_iterations, history, start, loop)

    return two_step_iteration([problem], accept, gamma, stats, max_iterations=max_iterations,
                     relaxation=relaxation, max_relaxations=max_relaxations,
                     time_scale=time_scale)


def two_step_iteration(problems, accept, gamma: float | None = None,
                       stats: SolverStats | None = None, *,
                       max_iterations: int = MAX_ITERATIONS, relaxation: float = RELAXATION,
                       max_relaxations: int = MAX_RELAXATIONS,
                       time_scale: float | None = None):
    """Steps 1-3 for one gain shared by every problem of ``problems`` (one plant each).

    Step 1 solves the full-information LMI (24) of each plant at the level
    (one multiplier triple per plant); step 2 minimizes ε in (27) with one
    set of Lyapunov variables per plant and one :math:`X, Y` for all
    (:class:`~hinfblocks.synthesis.sof_lmis.IterationLmi`). All problems are
    time-scaled by the first one's fastest mode and input-scaled alike. At
    ε <= 0, ``accept(K, gamma, iterations, history)`` verifies the gain on the
    original problems and returns the result (a
    :class:`~hinfblocks.synthesis.errors.VerificationError` moves on).
    """
    if not relaxation > 1:
        raise ValueError(f"relaxation must be > 1; got {relaxation}")
    if max_iterations < 1 or max_relaxations < 0:
        raise ValueError(
            f"max_iterations must be >= 1 and max_relaxations >= 0; got {max_iterations}, "
            f"{max_relaxations}"
        )
    originals = check_plant_set(problems)
    original = originals[0]
    stats = stats if stats is not None else SolverStats()
    omega0 = original.natural_frequency() if time_scale is None else float(time_scale)
    size = original.exogenous_scale()
    c = 1.0 / size if size > INPUT_SCALE_THRESHOLD else 1.0
    scaled = [p.time_scaled(omega0) for p in originals]
    scaled = [p.input_scaled(c) for p in scaled] if c != 1.0 else scaled
    problem = scaled[0]
    loops = [p.decay_loop()[0] for p in scaled]
    key = structure(problem, loops[0])
    if gamma is None:
        gamma = original.objective.bound
    if gamma is None:
        gamma = full_information_level(problem, stats, loops[0]) / c
    gamma = float(gamma)
    if not (np.isfinite(gamma) and gamma > 0):
        raise ValueError(f"gamma must be a positive finite level; got {gamma}")
    fi = full_information_lmi(key)
    it = iteration_lmi(key, len(scaled))
    history, total_iterations, last_error = [], 0, ""
    for _ in range(max_relaxations + 1):
        history.append(gamma)
        gammas = [gamma * c] + [bound.bound for bound in problem.constraints]
        multipliers = []
        for index, (plant_problem, loop) in enumerate(zip(scaled, loops, strict=True)):
            fi.set(plant_problem, gammas, loop, plant_problem.decay.sigma)
            if solve(fi.problem, stats, fallback=False) == FAILED or fi.F.value is None:
                last_error = f"full-information LMI of plant {index} infeasible at {gamma:.6g}"
                break
            try:
                multipliers.append(fi.gains())
            except np.linalg.LinAlgError:
                last_error = f"singular F in plant {index}'s full-information solution"
                break
        if len(multipliers) < len(scaled):
            gamma *= relaxation
            continue
        it.set_plant(scaled, gammas, loops, problem.decay.sigma)
        previous = np.inf
        for _ in range(max_iterations):
            total_iterations += 1
            it.set_multipliers(multipliers)
            status = solve(it.problem, stats, fallback=False)
            if status == FAILED or it.epsilon.value is None:
                last_error = f"iteration SDP failed ({it.problem.status}) at {gamma:.6g}"
                break
            epsilon = float(it.epsilon.value)
            try:
                K = it.gain()
            except np.linalg.LinAlgError:
                last_error = f"singular X at {gamma:.6g}"
                break
            if epsilon <= 0:
                try:
                    return accept(K, gamma, total_iterations, history)
                except VerificationError as error:
                    last_error = f"epsilon <= 0 at {gamma:.6g} but {error}"
            if previous - epsilon < STALL_TOLERANCE:
                last_error = f"epsilon stalled at {epsilon:.3g} for level {gamma:.6g}"
                break
            previous = epsilon
            multipliers = [(K @ p.Cy, K @ p.Dyw, K @ loop.C)
                           for p, loop in zip(scaled, loops, strict=True)]
        gamma *= relaxation
    plants = f" on all {len(originals)} plants" if len(originals) > 1 else ""
    raise SynthesisError(
        f"the heuristic found no gain for {original.objective.name}{plants} up to the level "
        f"{history[-1]:.6g} after {len(history)} levels ({last_error}); relax "
        f"{original.objective.name} further"
        + (f", or the constraints {[c.describe() for c in original.constraints]}"
           if original.constraints else "")
        + (f", or the decay margin sigma={original.decay.sigma:g}" if original.decay.sigma else "")
        + (", or shrink the plant set" if len(originals) > 1 else "")
    )


def full_frequency_problem(problem: SofProblem) -> SofProblem:
    """The same problem with the objective over all frequencies (eq. 32)."""
    obj = problem.objective
    whole = FrequencyRange("full", sample_time=obj.range.sample_time)
    full = GainBound(obj.output, obj.input, whole, obj.bound, obj.label)
    return SofProblem(problem.plant, full, problem.constraints, problem.decay,
                      problem.measured, problem.control, problem.passivity)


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

"""Finite-frequency static output-feedback synthesis: the paper's heuristic and the baselines.

:func:`paper_synthesis` is the method of the SEA paper (section 3.4, after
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

from .errors import SynthesisError, VerificationError
from .gkyp import FrequencyRange
from .norms import peak_gain
from .plant import lft_lower
from .sdp import FAILED, SolverStats, solve
from .sof_lmis import full_information_lmi, iteration_lmi, structure
from .sof_problem import GainBound, SofProblem
from .sof_verify import SofResult, verify_gain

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
    from .lti import StateSpace

    system = StateSpace(problem.plant.A, channel.Bw, channel.Cz, channel.Dzw)
    try:
        value = peak_gain(system, problem.objective.range.band).value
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
    return SofResult(
        gain=np.atleast_2d(np.asarray(K, float)), method=method, closed_loop=closed,
        claimed_bound=checks[0].claimed, band_peak=checks[0].peak, checks=checks,
        certified=True, stable=True, poles=poles, movable_poles=moved,
        decay_margin=problem.decay.sigma, stats=stats.summary(), iterations=iterations,
        gamma_history=tuple(history), synthesis_time=time.perf_counter() - start,
        notes=tuple(notes),
    )


def paper_synthesis(problem: SofProblem, gamma: float | None = None, *,
                    max_iterations: int = MAX_ITERATIONS, relaxation: float = RELAXATION,
                    max_relaxations: int = MAX_RELAXATIONS,
                    time_scale: float | None = None,
                    method: str = "paper") -> SofResult:
    """The paper's two-step heuristic with γ relaxation (eqs. 24-27, steps 1-3).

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
    if not relaxation > 1:
        raise ValueError(f"relaxation must be > 1; got {relaxation}")
    if max_iterations < 1 or max_relaxations < 0:
        raise ValueError(
            f"max_iterations must be >= 1 and max_relaxations >= 0; got {max_iterations}, "
            f"{max_relaxations}"
        )
    start = time.perf_counter()
    stats = SolverStats()
    original = problem
    original_loop, _ = problem.decay_loop()
    omega0 = problem.natural_frequency() if time_scale is None else float(time_scale)
    problem = problem.time_scaled(omega0)
    size = problem.exogenous_scale()
    c = 1.0 / size if size > INPUT_SCALE_THRESHOLD else 1.0
    problem = problem.input_scaled(c) if c != 1.0 else problem
    loop, _ = problem.decay_loop()
    key = structure(problem, loop)
    if gamma is None:
        gamma = original.objective.bound
    if gamma is None:
        gamma = full_information_level(problem, stats, loop) / c
    gamma = float(gamma)
    if not (np.isfinite(gamma) and gamma > 0):
        raise ValueError(f"gamma must be a positive finite level; got {gamma}")
    fi = full_information_lmi(key)
    it = iteration_lmi(key)
    history, total_iterations, last_error = [], 0, ""
    for _ in range(max_relaxations + 1):
        history.append(gamma)
        gammas = [gamma * c] + [bound.bound for bound in problem.constraints]
        fi.set(problem, gammas, loop, problem.decay.sigma)
        if solve(fi.problem, stats, fallback=False) == FAILED or fi.F.value is None:
            last_error = f"full-information LMI infeasible at {gamma:.6g}"
            gamma *= relaxation
            continue
        try:
            K1, K2, K1s = fi.gains()
        except np.linalg.LinAlgError:
            last_error = f"singular F in the full-information solution at {gamma:.6g}"
            gamma *= relaxation
            continue
        it.set_plant(problem, gammas, loop, problem.decay.sigma)
        previous = np.inf
        for _ in range(max_iterations):
            total_iterations += 1
            it.set_multipliers(K1, K2, K1s)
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
                    return _result(original, K, [gamma] + [b.bound for b in original.constraints],
                                   method, stats,
                                   total_iterations, history, start, original_loop)
                except VerificationError as error:
                    last_error = f"epsilon <= 0 at {gamma:.6g} but {error}"
            if previous - epsilon < STALL_TOLERANCE:
                last_error = f"epsilon stalled at {epsilon:.3g} for level {gamma:.6g}"
                break
            previous = epsilon
            K1, K2, K1s = K @ problem.Cy, K @ problem.Dyw, K @ loop.C
        gamma *= relaxation
    raise SynthesisError(
        f"the heuristic found no gain for {original.objective.name} up to the level "
        f"{history[-1]:.6g} after {len(history)} levels ({last_error}); relax "
        f"{original.objective.name} further"
        + (f", or the constraints {[c.describe() for c in original.constraints]}"
           if original.constraints else "")
        + (f", or the decay margin sigma={original.decay.sigma:g}" if original.decay.sigma else "")
    )


def full_frequency_problem(problem: SofProblem) -> SofProblem:
    """The same problem with the objective over all frequencies (eq. 32)."""
    obj = problem.objective
    full = GainBound(obj.output, obj.input, FrequencyRange.full(), obj.bound, obj.label)
    return SofProblem(problem.plant, full, problem.constraints, problem.decay,
                      problem.measured, problem.control)


def full_frequency_synthesis(problem: SofProblem, gamma: float | None = None,
                             **options) -> SofResult:
    """The full-frequency H∞ baseline (32): the objective bound on every frequency.

    Same heuristic (:func:`paper_synthesis`) with the objective's range
    replaced by the whole axis; the result's ``band_peak`` is the H∞ norm of
    the objective channel.
    """
    return paper_synthesis(full_frequency_problem(problem), gamma,
                           method="full-frequency", **options)


def closed_loop_peak(problem: SofProblem, K, bound: GainBound | None = None) -> float:
    """The band peak of ``bound`` (default the objective) for the gain ``K`` (no verification)."""
    bound = bound or problem.objective
    closed = lft_lower(problem.plant, np.atleast_2d(K), problem.measured, problem.control)
    return peak_gain(closed.subsystem(list(bound.output), list(bound.input)),
                     bound.range.band).value

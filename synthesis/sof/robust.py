"""One static output-feedback gain for a set of plants: certified on each, checked on a sample.

The multi-plant problem: find :math:`K` such that for every plant :math:`p`
of a set, :math:`F_l(P_p, K)` is stable with the decay margin and meets
every bound (and passivity bound). It is solved on a finite *design set*
(e.g. the vertices of a parameter box plus the nominal plant):

1. the paper's heuristic with one set of Lyapunov variables per plant and one
   shared :math:`X, Y` (:func:`~hinfblocks.synthesis.sof.two_step.two_step_iteration`);
2. the local refinement of the worst band peak over the design set
   (:func:`~hinfblocks.synthesis.sof_refine.refine_gain`), which also moves a
   start that misses a margin on some plant into the feasible set;
3. verification and a GKYP certificate on every design plant
   (:func:`~hinfblocks.synthesis.sof_verify.verify_gain`): the claimed level
   is the largest certified level;
4. an independent check on a dense *sample* of the set: the worst band peak
   (and the smallest decay margin) over the sample by the level-set method.
   A sampled plant worse than the claim joins the design set and steps 2-4
   repeat (a scenario exchange), at most ``max_exchanges`` times.

A vertex set certifies the vertices, not the interior of the box (the closed
loop depends on the parameters nonlinearly); step 4 is what supports the
claim for the set, and the result says how many plants it looked at.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import SynthesisError, VerificationError
from ..lmi.gkyp import range_peak
from ..lmi.sdp import SolverStats
from ..systems.plant import lft_lower
from .problem import SofProblem
from .refine import objective_floor, refine_gain, refined_synthesis
from .two_step import _result, check_plant_set, two_step_iteration
from .verify import SofResult, channel_system, continuous_equivalent, movable_poles

#: Scenario exchanges (a sampled plant worse than the claim joins the design set).
MAX_EXCHANGES = 6
#: A sampled plant's peak counts as within the claim up to this relative
#: excess: the level-set peak is accurate to 1e-7 and the claim is certified
#: with its own slack above the design plants' peaks.
SAMPLE_RTOL = 1e-6


@dataclass(frozen=True)
class SampleCheck:
    """A gain evaluated on a sample of plants (no solver: poles and level-set peaks).

    Attributes
    ----------
    peaks : ndarray
        Objective band peak per plant (``inf`` where the loop is unstable).
    growth : ndarray
        Largest continuous-equivalent real part of the movable poles per plant (rad/s).
    worst_peak : float
    worst_index : int
    unstable : int
        Plants with an unstable closed loop.
    decay_missed : int
        Plants whose movable poles miss the decay margin.
    """

    peaks: np.ndarray
    growth: np.ndarray
    worst_peak: float
    worst_index: int
    unstable: int
    decay_missed: int

    def summary(self) -> dict:
        finite = self.peaks[np.isfinite(self.peaks)]
        return {"size": int(self.peaks.size), "worst_peak": self.worst_peak,
                "worst_index": self.worst_index, "unstable": self.unstable,
                "decay_missed": self.decay_missed,
                "worst_finite_peak": float(finite.max()) if finite.size else None,
                "median_peak": float(np.median(finite)) if finite.size else None,
                "worst_growth": float(self.growth.max())}


def check_sample(problems, K) -> SampleCheck:
    """Evaluate ``K`` on every problem of ``problems`` (objective peak, stability, decay margin)."""
    problems = check_plant_set(problems)
    K = np.atleast_2d(np.asarray(K, float))
    peaks, growth = [], []
    unstable = missed = 0
    for problem in problems:
        closed = lft_lower(problem.plant, K, problem.measured, problem.control)
        poles = continuous_equivalent(closed.system.poles(), problem.sample_time)
        loop, _ = problem.decay_loop()
        moved = continuous_equivalent(movable_poles(loop, K), problem.sample_time)
        growth.append(float(moved.real.max()) if moved.size else -np.inf)
        if poles.size and poles.real.max() >= 0:
            unstable += 1
            peaks.append(np.inf)
            continue
        missed += int(growth[-1] > -problem.decay.sigma + 1e-7)
        bound = problem.objective
        peaks.append(range_peak(channel_system(closed, bound), bound.range).value)
    peaks = np.array(peaks)
    worst = int(np.argmax(peaks))
    return SampleCheck(peaks, np.array(growth), float(peaks[worst]), worst, unstable, missed)


@dataclass(frozen=True)
class RobustSofResult:
    """A gain certified on every plant of a design set and checked on a sample.

    Attributes
    ----------
    gain : ndarray
    method : str
    claimed_bound : float
        The largest GKYP-certified objective level over the design plants.
    design_results : tuple of SofResult
        One verified, certified result per design plant (the nominal first).
    sample : SampleCheck or None
        The independent check on the sample (None without a sample).
    holds_on_sample : bool
        Every sampled loop stable, within the decay margin, and with a peak
        within the claimed bound.
    exchanges : int
        Sampled plants added to the design set.
    synthesis_time : float
    stats : dict
    notes : tuple of str
    """

    gain: np.ndarray
    method: str
    claimed_bound: float
    design_results: tuple[SofResult, ...]
    sample: SampleCheck | None
    holds_on_sample: bool
    exchanges: int
    synthesis_time: float
    stats: dict
    notes: tuple[str, ...] = ()

    @property
    def worst_design_peak(self) -> float:
        return max(r.band_peak for r in self.design_results)


def _holds(sample: SampleCheck | None, claimed: float) -> bool:
    if sample is None:
        return True
    return (sample.unstable == 0 and sample.decay_missed == 0
            and sample.worst_peak <= claimed * (1 + SAMPLE_RTOL))


def _worst_violation(check: SampleCheck, claimed: float, sigma: float) -> int:
    """The sampled plant that violates the claim or the decay margin the most (relative)."""
    peaks = np.where(np.isfinite(check.peaks), check.peaks, np.inf)
    excess = (peaks - claimed) / claimed
    missed = (check.growth + sigma) / max(sigma, 1.0)
    return int(np.argmax(np.maximum(excess, missed)))


def robust_synthesis(design, sample=None, *, method: str = "refined",
                     gamma: float | None = None, start=None,
                     max_exchanges: int = MAX_EXCHANGES) -> RobustSofResult:
    """One gain for every plant of ``design`` (certified) and of ``sample`` (checked).

    Parameters
    ----------
    design : sequence of SofProblem
        The design set (same structure and specification; the first is the
        nominal plant). Empty or inconsistent sets raise ``ValueError``.
    sample : sequence of SofProblem, optional
        Plants to check the result on (e.g. ≥ 200 random members of the set).
    method : {"refined", "paper"}
        ``"paper"``: the multi-plant heuristic only (no exchange: a sampled
        plant worse than the claim is reported, not fixed); ``"refined"``:
        heuristic (or ``start``), then refinement and exchanges.
    gamma : float, optional
        Starting level of the heuristic.
    start : ndarray, optional
        A starting gain for the refinement instead of the heuristic (it may
        miss margins on some plants).

    Raises
    ------
    SynthesisError
        When no gain is found for the design set; ``VerificationError`` when
        a design plant's certificate fails.
    """
    if method not in ("refined", "paper"):
        raise ValueError(f"method must be 'refined' or 'paper'; got {method!r}")
    begin = time.perf_counter()
    design = list(check_plant_set(design))
    sample = None if sample is None else list(check_plant_set(sample))
    if sample is not None:
        check_plant_set(design + sample)
    stats = SolverStats()
    notes = []
    loops = [p.decay_loop()[0] for p in design]

    def certify_all(K, claimed_first):
        results = []
        for problem, loop in zip(design, loops, strict=True):
            claimed = [claimed_first] + [c.bound for c in problem.constraints]
            results.append(_result(problem, K, claimed, method, stats, 0, [], begin, loop,
                                   floor=objective_floor(problem)))
        return results

    if start is None:
        def accept(K, level, iterations, history):
            return certify_all(K, level) if method == "paper" else K

        try:
            outcome = two_step_iteration([p.without_passivity() for p in design], accept, gamma,
                                         stats)
            notes.append("start: multi-plant heuristic (per-plant P, Q; shared X, Y)")
        except SynthesisError as error:
            if method == "paper":
                raise
            notes.append(f"start: the nominal design (the multi-plant heuristic failed: {error})")
            outcome = refined_synthesis(design[0].without_passivity(), gamma=gamma).gain
        if method == "paper":
            claimed = max(r.claimed_bound for r in outcome)
            check = check_sample(sample, outcome[0].gain) if sample is not None else None
            return RobustSofResult(outcome[0].gain, method, claimed, tuple(outcome), check,
                                   _holds(check, claimed), 0, time.perf_counter() - begin,
                                   stats.summary(), tuple(notes))
        K = outcome
    else:
        K = np.atleast_2d(np.asarray(start, float))
        notes.append("start: given gain")
    exchanges = 0
    while True:
        K, _ = refine_gain(design, K)
        # Certify every design plant at one level: the worst peak plus the smallest slack.
        levels = None
        for slack in (1e-4, 1e-3, 1e-2):
            worst = max(range_peak(_objective(p, K), p.objective.range).upper for p in design)
            level = max(worst * (1 + slack), max(objective_floor(p) for p in design))
            try:
                results = certify_all(K, level)
                levels = level
                break
            except VerificationError as error:
                last = error
        if levels is None:
            raise last
        check = check_sample(sample, K) if sample is not None else None
        if _holds(check, levels) or exchanges >= max_exchanges:
            break
        exchanges += 1
        index = _worst_violation(check, levels, design[0].decay.sigma)
        design.append(sample[index])
        loops.append(sample[index].decay_loop()[0])
        notes.append(f"exchange {exchanges}: sampled plant {index} (peak "
                     f"{check.peaks[index]:.6g}, growth {check.growth[index]:.4g} rad/s; claim "
                     f"{levels:.6g}) joins the design set")
    return RobustSofResult(K, method, levels, tuple(results), check, _holds(check, levels),
                           exchanges, time.perf_counter() - begin, stats.summary(), tuple(notes))


def _objective(problem: SofProblem, K):
    closed = lft_lower(problem.plant, K, problem.measured, problem.control)
    return channel_system(closed, problem.objective)

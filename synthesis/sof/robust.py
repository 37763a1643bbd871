"""One static output-feedback gain for a set of plants: certified on each, checked on a sample.

The multi-plant problem: find :math:`K` such that for every plant :math:`p`
of a set, :math:`F_l(P_p, K)` is stable with the decay margin and meets
every bound (and passivity bound). It is solved on a finite *design set*
(e.g. the vertices of a parameter box plus the nominal plant):

1. the paper's heuristic with one set of Lyapunov variables per plant and one
   shared :math:`X, Y` (:func:`~hinfblocks.synthesis.sof.two_step.two_step_iteration`);
2. the local refinement of the worst band peak over the design set
   (:func:`~hinfblocks.synthesis.sof.refine.refine_gain`), which also moves a
   start that misses a margin on some plant into the feasible set;
3. verification and a GKYP certificate on every design plant
   (:func:`~hinfblocks.synthesis.sof.verify.verify_gain`): the claimed level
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

import copy
import time
from dataclasses import dataclass

import numpy as np

from ..errors import SynthesisError, VerificationError
from ..lmi.gkyp import range_peak
from ..lmi.sdp import SolverStats
from ..results import Design
from ..systems.lti import continuous_equivalent
from ..systems.plant import lft_lower
from .problem import SofProblem
from .refine import objective_floor, refine_gain, refined_synthesis
from .two_step import check_plant_set, two_step_iteration
from .verify import CLAIM_SLACKS, SofResult, channel_system, movable_poles, sof_result

__all__ = ["RobustSofResult", "SampleCheck", "check_sample", "robust_synthesis",
           "MAX_EXCHANGES", "SAMPLE_RTOL"]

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
        loop, _ = problem.decay_loop()
        moved = continuous_equivalent(movable_poles(loop, K), problem.sample_time)
        growth.append(float(moved.real.max()) if moved.size else -np.inf)
        if not closed.system.is_stable():
            unstable += 1
            peaks.append(np.inf)
            continue
        missed += int(growth[-1] > -problem.decay.sigma + 1e-7)
        bound = problem.objective
        peaks.append(range_peak(channel_system(closed, bound), bound.range).value)
    peaks = np.array(peaks)
    worst = int(np.argmax(peaks))
    return SampleCheck(peaks, np.array(growth), float(peaks[worst]), worst, unstable, missed)


@dataclass(frozen=True, kw_only=True, repr=False)
class RobustSofResult(Design):
    """A gain certified on every plant of a design set and checked on a sample.

    A :class:`~hinfblocks.synthesis.results.Design`: ``controller`` is the
    shared gain :math:`K` (also :attr:`gain`); ``design_level`` the largest
    GKYP-certified objective level over the design plants (one level for all);
    ``verified_value`` the worst verified band peak over the design plants;
    ``certified`` and ``stable`` hold for every design plant; ``poles`` and
    ``closed_loop`` are the nominal (first) plant's.

    Attributes
    ----------
    design_results : tuple of SofResult
        One verified, certified result per design plant (the nominal first).
    sample : SampleCheck or None
        The independent check on the sample (None without a sample).
    holds_on_sample : bool
        Every sampled loop stable, within the decay margin, and with a peak
        within the design level.
    exchanges : int
        Sampled plants added to the design set.
    """

    design_results: tuple[SofResult, ...]
    sample: SampleCheck | None
    holds_on_sample: bool
    exchanges: int

    extra_summary_fields = ("gain", "holds_on_sample", "exchanges")

    @property
    def gain(self) -> np.ndarray:
        """The shared static gain :math:`K` (the same array as ``controller``)."""
        return self.controller


def _robust_result(K, method: str, level: float, results, check, exchanges: int,
                   stats: SolverStats, begin: float, notes) -> RobustSofResult:
    nominal = results[0]
    return RobustSofResult(
        controller=np.atleast_2d(np.asarray(K, float)), method=method, design_level=level,
        verified_value=max(r.verified_value for r in results),
        certified=all(r.certified for r in results), stable=all(r.stable for r in results),
        poles=nominal.poles, solver_stats=copy.deepcopy(stats),
        design_time=time.perf_counter() - begin, closed_loop=nominal.closed_loop,
        notes=tuple(notes), design_results=tuple(results), sample=check,
        holds_on_sample=_holds(check, level), exchanges=exchanges,
    )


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


class _DesignSet:
    """The design plants of :func:`robust_synthesis`, their decay loops and the shared stats."""

    def __init__(self, design, method: str, stats: SolverStats, begin: float):
        self.problems = list(design)
        self.loops = [p.decay_loop()[0] for p in self.problems]
        self.method, self.stats, self.begin = method, stats, begin

    def add(self, problem: SofProblem):
        """A sampled plant joins the design set."""
        self.problems.append(problem)
        self.loops.append(problem.decay_loop()[0])

    def certify_all(self, K, level) -> list[SofResult]:
        """Verify and certify ``K`` on every design plant with the objective level ``level``."""
        results = []
        for problem, loop in zip(self.problems, self.loops, strict=True):
            claimed = [level] + [c.bound for c in problem.constraints]
            results.append(sof_result(problem, K, claimed, method=self.method, stats=self.stats,
                                      iterations=0, history=[], start_time=self.begin,
                                      loop=loop, floor=objective_floor(problem)))
        return results

    def certify_at_one_level(self, K) -> tuple[float, list[SofResult]]:
        """The worst peak plus the smallest slack of :data:`CLAIM_SLACKS` certified on all."""
        worst = max(range_peak(_objective(p, K), p.objective.range).upper for p in self.problems)
        floor = max(objective_floor(p) for p in self.problems)
        last = None
        for slack in CLAIM_SLACKS:
            level = max(worst * (1 + slack), floor)
            try:
                return level, self.certify_all(K, level)
            except VerificationError as error:
                last = error
        raise last


def _heuristic_start(plants: _DesignSet, gamma, notes: list):
    """The multi-plant heuristic: its certified results (``"paper"``) or its gain (refined)."""
    paper = plants.method == "paper"

    def accept(K, level, iterations, history):
        return plants.certify_all(K, level) if paper else K

    try:
        outcome = two_step_iteration([p.without_passivity() for p in plants.problems], accept,
                                     gamma, plants.stats)
        notes.append("start: multi-plant heuristic (per-plant P, Q; shared X, Y)")
        return outcome
    except SynthesisError as error:
        if paper:
            raise
        notes.append(f"start: the nominal design (the multi-plant heuristic failed: {error})")
        return refined_synthesis(plants.problems[0].without_passivity(), gamma=gamma).gain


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
    max_exchanges : int
        Sampled plants that may join the design set.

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
    plants = _DesignSet(design, method, stats, begin)
    if start is not None:
        K = np.atleast_2d(np.asarray(start, float))
        notes.append("start: given gain")
    else:
        K = _heuristic_start(plants, gamma, notes)
    if method == "paper":
        results = K
        level = max(r.design_level for r in results)
        check = check_sample(sample, results[0].gain) if sample is not None else None
        return _robust_result(results[0].gain, method, level, results, check, 0, stats, begin,
                              notes)
    exchanges = 0
    while True:
        K = refine_gain(plants.problems, K).gain
        level, results = plants.certify_at_one_level(K)
        check = check_sample(sample, K) if sample is not None else None
        if _holds(check, level) or exchanges >= max_exchanges:
            break
        exchanges += 1
        index = _worst_violation(check, level, design[0].decay.sigma)
        plants.add(sample[index])
        notes.append(f"exchange {exchanges}: sampled plant {index} (peak "
                     f"{check.peaks[index]:.6g}, growth {check.growth[index]:.4g} rad/s; claim "
                     f"{level:.6g}) joins the design set")
    return _robust_result(K, method, level, results, check, exchanges, stats, begin, notes)


def _objective(problem: SofProblem, K):
    closed = lft_lower(problem.plant, K, problem.measured, problem.control)
    return channel_system(closed, problem.objective)

"""Solver-independent verification of a static output-feedback gain, and the result type.

Every gain a synthesis returns passes through :func:`verify_gain`: the closed
loop :math:`F_l(P, K)` is formed in NumPy, its poles checked (all stable,
the movable ones with real part :math:`\\le -\\sigma`), every bound's band
peak computed by the level-set method (:func:`~hinfblocks.synthesis.systems.norms.peak_gain`)
and compared with the claimed level, a GKYP certificate of each claimed
level found and re-checked (:func:`~hinfblocks.synthesis.lmi.gkyp.certify`), and
each passivity bound certified (:func:`~hinfblocks.synthesis.lmi.passivity.certify_passivity`).
A discrete-time problem is checked on the unit circle: poles inside the disk
:math:`|\\lambda| < 1` (the movable ones within :math:`e^{-\\sigma T}`), peaks
over :math:`\\theta = \\omega T`, certificates by the discrete GKYP lemma.
A failure raises :class:`~hinfblocks.synthesis.errors.VerificationError`.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass

import numpy as np

from ..errors import VerificationError
from ..lmi.gkyp import GkypCertificate, certify, range_peak
from ..lmi.passivity import PassivityAnalysis, certify_passivity
from ..lmi.sdp import SolverStats
from ..results import Design
from ..systems.lti import StateSpace, as_matrix, continuous_equivalent, is_stable
from ..systems.plant import GeneralizedPlant, lft_lower
from .lab import LabChecks, lab_checks
from .margins import PerturbationMargin, perturbation_margin
from .problem import SofProblem

__all__ = [
    "BoundCheck", "SofResult", "GainVerification", "sof_result", "verify_gain",
    "verify_passivity", "check_stability", "check_gain_limits", "movable_poles",
    "channel_system", "is_certified", "DECAY_SLACK", "CLAIM_SLACKS",
]

#: The movable poles may sit this far (rad/s, plus 1e-9 relative to σ) to the
#: right of -σ: eigenvalues of the small closed-loop matrices are accurate to
#: ~1e-12 relative to their norm, and the refinement targets -σ - DECAY_SLACK.
DECAY_SLACK = 1e-7
#: Relative slack above the verified peak at which a claimed level is
#: certified (tried in order): the LMIs' strictness margin makes the smallest
#: certifiable level exceed the exact peak by ~1e-6 relative here.
CLAIM_SLACKS = (1e-4, 1e-3, 1e-2)


@dataclass(frozen=True)
class BoundCheck:
    """One bound after verification: its claimed level, verified peak and certificate."""

    name: str
    range_kind: str
    band: tuple[float, float]
    claimed: float
    peak: float
    peak_frequency: float
    certificate: GkypCertificate | None


@dataclass(frozen=True, kw_only=True, repr=False)
class SofResult(Design):
    """A verified static output-feedback design ``u = K y``.

    A :class:`~hinfblocks.synthesis.results.Design`.
 The common fields: ``controller`` is the gain :math:`K` (``n_u x n_y``,
    also :attr:`gain`); ``design_level`` the objective's claimed level
    :math:`\\gamma` (certified by GKYP); ``verified_value`` the objective's
    verified band peak (level-set method), ``<= design_level``;
    ``closed_loop`` is :math:`F_l(P, K)` on the remaining signals;
    ``certified`` means every level's GKYP certificate has strict NumPy
    residuals and every passivity bound is certified (:func:`is_certified`);
    ``stable`` that every closed-loop pole decays (:func:`is_stable`).

    Attributes
    ----------
    checks : tuple of BoundCheck
        Objective first, then the constraints.
    movable_poles : ndarray
        The poles of the decay loop (those the gain moves).
    decay_margin : float
        The decay margin :math:`\\sigma` the design met (rad/s): the
        problem's, or its default when it stated none (see ``notes``).
    margins : PerturbationMargin
        Certified relative stability margins against perturbations of
        :math:`K` and of the loop's :math:`A` (:mod:`~hinfblocks.synthesis.sof.margins`).
    iterations : int
        SDP iterations of the heuristic / descent steps of the refinement.
    gamma_history : tuple of float
        The levels tried (heuristic: γ after each relaxation; refinement:
        peak per step).
    passivity : tuple of PassivityAnalysis
        One certified verdict per passivity bound of the problem.
    sample_time : float or None
        The sample time of a discrete-time design (its poles are then
        eigenvalues :math:`z`, not :math:`s`).
    lab : LabChecks or None
        Damping and decay of the moved poles, the objective's out-of-band peak and,
        given a controller rate, the zero-order-hold loop's spectral radius
        (:func:`~hinfblocks.synthesis.sof.lab.lab_checks`).
    """

    checks: tuple[BoundCheck, ...]
    movable_poles: np.ndarray
    decay_margin: float
    margins: PerturbationMargin
    iterations: int
    gamma_history: tuple[float, ...]
    passivity: tuple[PassivityAnalysis, ...] = ()
    sample_time: float | None = None
    lab: LabChecks | None = None

    extra_summary_fields = ("gain", "decay_margin", "margins", "iterations", "sample_time",
                            "lab")

    @property
    def gain(self) -> np.ndarray:
        """The static gain :math:`K` (the same array as ``controller``)."""
        return self.controller

    @property
    def certificate(self) -> GkypCertificate:
        """The objective's GKYP certificate."""
        return self.checks[0].certificate


def movable_poles(loop: StateSpace, K: np.ndarray) -> np.ndarray:
    """Eigenvalues of :math:`A_s + B_s K C_s` (sorted by real part, largest first)."""
    eig = np.linalg.eigvals(loop.A + loop.B @ K @ loop.C) if loop.n_states else np.zeros(0)
    return eig[np.argsort(-eig.real)]


def channel_system(closed: GeneralizedPlant, bound) -> StateSpace:
    """The closed-loop channel of ``bound`` (a gain or passivity bound): outputs x inputs."""
    return closed.subsystem(list(bound.output), list(bound.input))


def is_certified(checks, passivity=()) -> bool:
    """Whether every bound check holds a certificate whose NumPy residuals are strict.

    A certificate's ``lmi_max_eigenvalue`` (largest eigenvalue of the GKYP
    matrix at its P, Q, recomputed in NumPy) must be negative and its
    ``q_min_eigenvalue`` positive; every passivity verdict must be certified.
    """
    for check in checks:
        certificate = check.certificate
        if certificate is None or not (certificate.lmi_max_eigenvalue < 0
                                       and certificate.q_min_eigenvalue > 0):
            return False
    return all(verdict.certified for verdict in passivity)


def check_stability(problem: SofProblem, K, loop: StateSpace):
    """``(closed_loop, poles, movable_poles)``; raises if unstable or the decay margin is missed."""
    closed = lft_lower(problem.plant, K, problem.measured, problem.control)
    poles = closed.system.poles()
    T = problem.sample_time
    if not is_stable(poles, T):
        rightmost = poles[int(np.argmax(continuous_equivalent(poles, T).real))]
        raise VerificationError(
            f"the gain {K.tolist()} gives an unstable closed loop (rightmost pole "
            f"{rightmost:.6g}{'' if T is None else ' in z'}); relax the bounds or raise the "
            "iteration limit"
        )
    moved = movable_poles(loop, K)
    sigma = problem.decay.sigma
    moved_growth = continuous_equivalent(moved, T).real
    if moved.size and moved_growth.max() > -sigma + DECAY_SLACK + 1e-9 * sigma:
        raise VerificationError(
            f"the gain {K.tolist()} misses the decay margin sigma={sigma:g}: rightmost movable "
            f"pole {moved[int(np.argmax(moved_growth))]:.6g}; relax the decay margin"
        )
    return closed, poles, moved


def verify_passivity(problem: SofProblem, closed: GeneralizedPlant,
                     stats: SolverStats | None = None) -> tuple[PassivityAnalysis, ...]:
    """Certify every passivity bound of ``problem`` on the closed loop; raise if one fails."""
    verdicts = []
    for port in problem.passivity:
        analysis = certify_passivity(channel_system(closed, port), port.range, stats)
        if not analysis.certified:
            raise VerificationError(f"{port.name}: not certified passive: {analysis.reason}")
        verdicts.append(analysis)
    return tuple(verdicts)


@dataclass(frozen=True)
class GainVerification:
    """What :func:`verify_gain` checked: the closed loop, one check per bound, the poles.

    Attributes
    ----------
    closed_loop : GeneralizedPlant
        :math:`F_l(P, K)`.
    checks : tuple of BoundCheck
        Objective first, then the constraints.
    poles : ndarray
        Every closed-loop pole, sorted by real part.
    movable_poles : ndarray
        The decay loop's poles (largest real part first).
    margins : PerturbationMargin
        The loop's relative stability margins.
    """

    closed_loop: GeneralizedPlant
    checks: tuple[BoundCheck, ...]
    poles: np.ndarray
    movable_poles: np.ndarray
    margins: PerturbationMargin


def _check_bound(system: StateSpace, bound, level, floor: float,
                 stats: SolverStats | None, certify_level: bool = True) -> BoundCheck:
    """The band peak of one bound's channel and a GKYP certificate of its claimed level.

    With ``certify_level=False`` no LMI is solved: the claimed level is the level-set peak's
    upper end (a sound bound) or ``level``, and the check carries no certificate.
    """
    peak = range_peak(system, bound.range)
    if not certify_level:
        claimed = max(peak.upper, floor) if level is None else level
        if peak.value > claimed:
            raise VerificationError(
                f"{bound.name}: verified band peak {peak.value:.6g} at {peak.frequency:.6g} "
                f"rad/s exceeds the claimed level {claimed:.6g}")
        return BoundCheck(bound.name, bound.range.kind, bound.range.band, claimed, peak.value,
                          peak.frequency, None)
    levels = [level] if level is not None else [
        max(peak.upper * (1 + s), floor) for s in CLAIM_SLACKS]
    if peak.value > levels[-1]:
        raise VerificationError(
            f"{bound.name}: verified band peak {peak.value:.6g} at {peak.frequency:.6g} rad/s "
            f"exceeds the claimed level {levels[-1]:.6g}"
        )
    analysis = None
    for candidate in levels:
        analysis = certify(system, bound.range, candidate, stats)
        if analysis.certified:
            break
    if not analysis.certified:
        raise VerificationError(
            f"{bound.name}: no GKYP certificate of the level {levels[-1]:.6g} "
            f"(peak {peak.value:.6g}): {analysis.reason}"
        )
    return BoundCheck(bound.name, bound.range.kind, bound.range.band, analysis.bound,
                      peak.value, peak.frequency, analysis.certificate)


def check_gain_limits(problem: SofProblem, K, loop: StateSpace) -> PerturbationMargin:
    """The loop's margins; raises if they or :math:`\\|K\\|_2` miss the problem's limits.

    ``problem.required_margin`` bounds the joint margin from below,
    ``problem.max_gain`` (when set) the gain's spectral norm from above.
    """
    K = np.atleast_2d(np.asarray(K, float))
    if problem.max_gain is not None:
        norm = float(np.linalg.norm(K, 2))
        if norm > problem.max_gain:
            raise VerificationError(
                f"the gain {K.tolist()} has ||K||_2 = {norm:.6g} above the cap max_gain = "
                f"{problem.max_gain:g}: raise max_gain or relax the bounds"
            )
    margins = perturbation_margin(loop, K, problem.sample_time)
    if margins.joint < problem.required_margin:
        raise VerificationError(
            f"the gain {K.tolist()} keeps the loop stable only for relative perturbations of K "
            f"and A below {margins.joint:.3g} ({margins}); the problem asks for "
            f"min_margin = {problem.required_margin:g}: relax the bounds, ask a decay margin, "
            "or cap the gain (max_gain)"
        )
    return margins


def _claimed_levels(problem: SofProblem, claimed) -> tuple:
    """One level per bound: ``claimed`` as given, or the objective's (``None`` or a number)
    followed by the constraints' own bounds."""
    if claimed is None or isinstance(claimed, (int, float, np.number)):
        return (claimed, *(bound.bound for bound in problem.constraints))
    if not isinstance(claimed, (list, tuple, np.ndarray)):
        raise TypeError(f"claimed must be None, a level or one level per bound; got "
                        f"{type(claimed).__name__}")
    if len(claimed) != len(problem.bounds):
        raise ValueError(f"claimed has {len(claimed)} levels for {len(problem.bounds)} bounds "
                         f"({', '.join(bound.name for bound in problem.bounds)})")
    return tuple(claimed)


def verify_gain(problem: SofProblem, K, claimed=None, stats: SolverStats | None = None,
                loop: StateSpace | None = None, floor: float = 0.0,
                certify: bool = True) -> GainVerification:
    """Verify any gain ``K`` (``n_u x n_y``) against ``problem``, the public check of a gain.

    Closes :math:`F_l(P, K)` and checks, in NumPy: stability, the decay margin
    :math:`\\operatorname{Re}\\lambda \\le -\\sigma` of the movable poles, the limits
    on :math:`\\|K\\|_2` and the perturbation margin, and for each bound
    :math:`\\sigma_{\\max}(T(j\\omega)) \\le \\gamma_k` on its range (level-set peak and
    a GKYP certificate re-checked; with ``certify=False`` the level-set peak only, for plants
    whose certificate SDP would dominate the design — the checks then carry no certificate
    and the result is "verified, not certified").

    ``claimed`` gives one level per bound, or only the objective's (a number or ``None``;
    the constraints then keep their bounds). ``None`` for the objective means
    "the verified peak plus the smallest slack of :data:`CLAIM_SLACKS` that
    GKYP certifies", but at least ``floor`` (for an objective cancelled up
    to roundoff, whose exact peak is ~1e-16).

    Raises
    ------
    TypeError
        ``problem`` not a :class:`SofProblem`, ``K`` not a matrix of real numbers.
    ValueError
        ``K`` of the wrong shape, or a ``claimed`` of the wrong length.
    VerificationError
        Unstable loop, decay margin missed, a peak above its claimed level, no
        GKYP certificate of a claimed level, a gain above ``problem.max_gain``
        or a perturbation margin below ``problem.required_margin``.
    """
    if not isinstance(problem, SofProblem):
        raise TypeError(f"problem must be a SofProblem; got {type(problem).__name__}")
    K = as_matrix(K, "K", (problem.plant.size(problem.control),
                           problem.plant.size(problem.measured)))
    claimed = _claimed_levels(problem, claimed)
    loop = loop if loop is not None else problem.decay_loop()[0]
    closed, poles, moved = check_stability(problem, K, loop)
    margins = check_gain_limits(problem, K, loop)
    checks = tuple(_check_bound(channel_system(closed, bound), bound, level, floor, stats,
                                certify)
                   for bound, level in zip(problem.bounds, claimed, strict=True))
    return GainVerification(closed, checks, poles, moved, margins)


def _snapshot(stats: SolverStats) -> SolverStats:
    """A copy of ``stats`` that later solves (which keep adding to ``stats``) leave alone."""
    return copy.deepcopy(stats)


def sof_result(problem: SofProblem, K, claimed, *, method: str, stats: SolverStats,
               iterations: int, history, start_time: float, loop: StateSpace | None = None,
               notes=(), floor: float = 0.0, certify: bool = True) -> SofResult:
    """Verify ``K`` (:func:`verify_gain`, :func:`verify_passivity`); its :class:`SofResult`.

    ``claimed`` and ``floor`` are those of :func:`verify_gain`; ``stats`` the
    solver statistics so far (the result keeps a copy, with this
    verification's solves); ``start_time`` the ``time.perf_counter()`` at the
    start of the design; ``certify`` that of :func:`verify_gain`. The result's ``lab``
    (:func:`~hinfblocks.synthesis.sof.lab.lab_checks`) has no sampled-loop check (a discrete
    problem's at its own rate): :func:`~hinfblocks.synthesis.sof.methods.sof_synthesis`
    takes a controller rate. A problem whose decay margin is its default (not stated) gets a
    note saying so.
    """
    verified = verify_gain(problem, K, claimed, stats, loop, floor=floor, certify=certify)
    passivity = verify_passivity(problem, verified.closed_loop, stats)
    notes = tuple(notes)
    if not problem.decay.stated:
        notes += (f"decay margin not stated: the default sigma = {problem.decay.sigma:.4g} "
                  "rad/s (DEFAULT_DECAY_RTOL of the fastest plant mode)",)
    checks = verified.checks
    return SofResult(
        controller=np.atleast_2d(np.asarray(K, float)), method=method,
        design_level=checks[0].claimed, verified_value=checks[0].peak,
        certified=is_certified(checks, passivity),
        stable=is_stable(verified.poles, problem.sample_time), poles=verified.poles,
        solver_stats=_snapshot(stats), design_time=time.perf_counter() - start_time,
        closed_loop=verified.closed_loop, notes=notes, checks=checks,
        movable_poles=verified.movable_poles, decay_margin=problem.decay.sigma,
        margins=verified.margins, iterations=iterations, gamma_history=tuple(history),
        passivity=passivity, sample_time=problem.sample_time,
        lab=lab_checks(problem, K),
    )

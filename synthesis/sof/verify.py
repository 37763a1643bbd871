"""Solver-independent verification of a static output-feedback gain, and the result type.

Every gain a synthesis returns passes through :func:`verify_gain`: the closed
loop :math:`F_l(P, K)` is formed in NumPy, its poles checked (all stable,
the movable ones with real part :math:`\\le -\\sigma`), every bound's band
peak computed by the level-set method (:func:`~hinfblocks.synthesis.norms.peak_gain`)
and compared with the claimed level, a GKYP certificate of each claimed
level found and re-checked (:func:`~hinfblocks.synthesis.gkyp.certify`), and
each passivity bound certified (:func:`~hinfblocks.synthesis.passivity.certify_passivity`).
A discrete-time problem is checked on the unit circle: poles inside the disk
:math:`|\\lambda| < 1` (the movable ones within :math:`e^{-\\sigma T}`), peaks
over :math:`\\theta = \\omega T`, certificates by the discrete GKYP lemma.
A failure raises :class:`~hinfblocks.synthesis.errors.VerificationError`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import VerificationError
from ..lmi.gkyp import GkypCertificate, certify, range_peak
from ..lmi.passivity import PassivityAnalysis, certify_passivity
from ..lmi.sdp import SolverStats
from ..systems.lti import STABILITY_MARGIN, StateSpace
from ..systems.plant import GeneralizedPlant, lft_lower
from .problem import SofProblem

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
    certificate: GkypCertificate


@dataclass(frozen=True)
class SofResult:
    """A verified static output-feedback design ``u = K y``.

    Attributes
    ----------
    gain : ndarray
        :math:`K` (``n_u x n_y``).
    method : str
        ``"paper"``, ``"refined"`` or ``"full-frequency"``.
    closed_loop : GeneralizedPlant
        :math:`F_l(P, K)` on the remaining signals.
    claimed_bound : float
        The objective's claimed level :math:`\\gamma` (certified by GKYP).
    band_peak : float
        The objective's verified band peak (level-set method), ``<= claimed_bound``.
    checks : tuple of BoundCheck
        Objective first, then the constraints.
    certified : bool
        Every level's GKYP certificate has strict NumPy residuals and every
        passivity bound is certified (:func:`is_certified`).
    stable : bool
        Every closed-loop pole decays (:func:`is_stable`).
    poles : ndarray
        All closed-loop poles (complex), sorted by real part.
    movable_poles : ndarray
        The poles of the decay loop (those the gain moves).
    decay_margin : float
        The requested :math:`\\sigma` (rad/s).
    stats : dict
        Solver statistics (:meth:`SolverStats.summary`).
    iterations : int
        SDP iterations of the heuristic / descent steps of the refinement.
    gamma_history : tuple of float
        The levels tried (paper: γ after each relaxation; refined: peak per step).
    synthesis_time : float
        Wall-clock seconds of the whole synthesis including verification.
    notes : tuple of str
    passivity : tuple of PassivityAnalysis
        One certified verdict per passivity bound of the problem.
    sample_time : float or None
        The sample time of a discrete-time design (its poles are then
        eigenvalues :math:`z`, not :math:`s`).
    """

    gain: np.ndarray
    method: str
    closed_loop: GeneralizedPlant
    claimed_bound: float
    band_peak: float
    checks: tuple[BoundCheck, ...]
    certified: bool
    stable: bool
    poles: np.ndarray
    movable_poles: np.ndarray
    decay_margin: float
    stats: dict
    iterations: int
    gamma_history: tuple[float, ...]
    synthesis_time: float
    notes: tuple[str, ...] = ()
    passivity: tuple[PassivityAnalysis, ...] = ()
    sample_time: float | None = None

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


def is_stable(poles: np.ndarray, sample_time: float | None = None) -> bool:
    """Whether every pole decays by more than ``STABILITY_MARGIN`` (discrete: ``log(z)/T``)."""
    growth = continuous_equivalent(np.asarray(poles), sample_time).real
    return bool(growth.size == 0 or growth.max() < -STABILITY_MARGIN)


def continuous_equivalent(poles: np.ndarray, sample_time: float | None) -> np.ndarray:
    """:math:`\\log(z)/T` of discrete poles (rad/s); continuous poles unchanged."""
    if sample_time is None:
        return poles
    with np.errstate(divide="ignore"):
        return np.log(np.asarray(poles, complex)) / sample_time


def check_stability(problem: SofProblem, K, loop: StateSpace):
    """``(closed_loop, poles, movable_poles)``; raises if unstable or the decay margin is missed."""
    closed = lft_lower(problem.plant, K, problem.measured, problem.control)
    poles = closed.system.poles()
    T = problem.sample_time
    growth = continuous_equivalent(poles, T).real
    if poles.size and growth.max() >= -STABILITY_MARGIN:
        rightmost = poles[int(np.argmax(growth))]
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


def verify_gain(problem: SofProblem, K, claimed, stats: SolverStats | None = None,
                loop: StateSpace | None = None, floor: float = 0.0) -> tuple:
    """Verify ``K`` against ``problem`` with the claimed levels (objective first).

    ``claimed`` gives one level per bound; ``None`` for the objective means
    "the verified peak plus the smallest slack of :data:`CLAIM_SLACKS` that
    GKYP certifies", but at least ``floor`` (for an objective cancelled up
    to roundoff, whose exact peak is ~1e-16).
    Returns ``(closed_loop, checks, poles, movable_poles)``.

    Raises
    ------
    VerificationError
        Unstable loop, decay margin missed, a peak above its claimed level, or
        no GKYP certificate of a claimed level.
    """
    K = np.atleast_2d(np.asarray(K, float))
    loop = loop if loop is not None else problem.decay_loop()[0]
    closed, poles, moved = check_stability(problem, K, loop)
    checks = []
    for bound, level in zip(problem.bounds, claimed, strict=True):
        system = channel_system(closed, bound)
        peak = range_peak(system, bound.range)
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
        checks.append(BoundCheck(bound.name, bound.range.kind, bound.range.band,
                                 analysis.bound, peak.value, peak.frequency,
                                 analysis.certificate))
    return closed, tuple(checks), poles, moved

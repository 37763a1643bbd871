"""Structured H∞ synthesis of a controller structure on SOF problems: multi-start, verified.

:func:`structured_synthesis` tunes θ of a :class:`~.structures.ControllerStructure` (a static
gain with fixed zeros or tied entries, a fixed-order controller, a decentralized PID) for one
:class:`~hinfblocks.synthesis.sof.problem.SofProblem` or a set of them (one controller for every
plant): the objective bound is minimized, the constraint bounds are hard goals, the decay margin
holds on every plant. Several starts — the given ``initial`` θ (or θ = 0), then seeded random
points — each run :func:`~.engine.local_search`; they are independent, so they run on any
:class:`concurrent.futures.Executor` (``workers=`` makes a local process pool; a Dask
``distributed`` client's ``get_executor()`` or Ray's pool run them on a cluster) and give the
same result for a seed whatever runs them: every stage runs its BLAS on
:data:`BLAS_THREADS` thread (the thread count changes the rounding, and a flat optimum's θ
with it). The best
:data:`POLISHED_STARTS` are then polished by exchange rounds (:mod:`.exchange`). The best
start is verified like every static gain of the package, on the plant augmented for the
controller's states (:func:`~hinfblocks.synthesis.sof.verify.sof_result`: closed-loop
stability and decay margin, level-set band peaks, GKYP certificates re-checked in NumPy).
"""

from __future__ import annotations

import threading
import time
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from ..errors import SynthesisError, VerificationError
from ..lmi.sdp import SolverStats
from ..results import Design
from ..sof.problem import DecayMargin, SofProblem
from ..sof.refine import STABILITY_FLOOR, objective_floor
from ..sof.two_step import two_step_synthesis
from ..sof.verify import SofResult, sof_result
from ..systems.lti import StateSpace
from ..systems.norms import PEAK_RTOL, peak_gain
from ..systems.plant import GeneralizedPlant, lft_lower
from .engine import HARD_LEVEL, LocalResult, StructuredProblem, continue_search, local_search
from .exchange import polish_start
from .objective import LoopGoal, StructuredLoop
from .structures import AffineGain, ControllerStructure, augment, static_gain

__all__ = ["BLAS_THREADS", "CERTIFY_MAX_STATES", "DAMPING_ATOL", "DEFAULT_STARTS", "POLE_CAP",
           "StructuredDesign", "augmented_problem", "closed_loop_damping", "single_threaded_blas",
           "structured_synthesis"]

#: Starts of a design: the given (or zero) point and three seeded random ones.
DEFAULT_STARTS = 4
#: Soft-phase BFGS iterations of every start before the best ones are picked, and how many of
#: them then continue (for :data:`~.engine.PHASE_ITERATIONS` more): a start whose value after
#: this screen is far behind rarely ends ahead, and most of a start's cost is its soft phase.
#: On the 27 small COMPleib problems one continued start instead of two gave the same γ on 24,
#: a lower one on DIS4 (0.7329 vs 0.7344), 2e-5 higher on DIS3 and a different zero on AC1
#: (both below its floor), in 37 s instead of 43 s (with the polish's 300 SLSQP iterations);
#: a screen of 20 iterations lost on six problems.
SCREEN_ITERATIONS = 30
CONTINUED_STARTS = 1
#: The best starts (by value after their BFGS phases) that exchange rounds then polish
#: (:func:`~.exchange.polish_start`): BFGS finds the basin cheaply, the exchange reaches its
#: bottom, where several frequencies are active at once.
POLISHED_STARTS = 1
#: The closed loop's poles must stay within this multiple of the plant's fastest mode (rad/s):
#: an H∞ peak barely depends on a very fast pole, and without a cap the search can make the
#: loop too stiff to certify or to implement. The refinement caps at 1e3 times the larger of
#: that mode and its start's own spectral radius (:data:`~hinfblocks.synthesis.sof.refine.
#: SPECTRAL_CAP`); from the LMI heuristic's stiff gains its optima on COMPleib HE1, AC3 and DIS3
#: have poles at 3.3e3, 2.8e3 and 1.1e3 times that mode, lower γ than any gain inside 1e3.
POLE_CAP = 1e4
#: BLAS threads of the engine's linear algebra (starts, polish, verification). Its matrices
#: have at most a few hundred rows, where a second thread costs more in synchronization than it
#: saves (on this project's 2-core machine, n = 100 chain: eig 7.6 → 5.1 ms, the level-set QZ
#: 34 → 24 ms, the design 36 → 25 s), and one thread everywhere gives a design the same rounding
#: in this process and in any executor's workers (whose BLAS may run any number of threads).
BLAS_THREADS = 1
#: Above this many closed-loop states the GKYP certificate (an SDP in ~n² variables) is not
#: solved unless asked (``certify=True``): the result is then "verified, not certified" — its
#: level-set peaks and stability are checked, no LMI. Measured on mass–spring chains: at 50
#: states the certificate took ~28 s of a 34 s design.
CERTIFY_MAX_STATES = 30
#: The verified damping may fall below the one asked by this much: the search keeps every pole
#: strictly inside the sector, and the eigenvalues of the verification are accurate to rounding
#: (relative 1e-12 here) of the closed loop's scale.
DAMPING_ATOL = 1e-9


@dataclass(frozen=True, kw_only=True, repr=False)
class StructuredDesign(Design):
    """A verified structured design; the common fields of :class:`~.results.Design`.

    ``controller`` is the controller from ``y`` to ``u`` as a :class:`StateSpace` (no states
    for a static gain); ``design_level`` the objective's certified level, ``verified_value`` its
    level-set peak (of the worst plant).

    Attributes
    ----------
    structure : ControllerStructure
    theta : ndarray
        The tuned parameters.
    starts : tuple of LocalResult
        Every start's outcome, in start order.
    verifications : tuple of SofResult
        The verification on each plant (augmented for the controller's states), with its
        GKYP checks, moved poles, margins and lab checks.
    """

    structure: ControllerStructure
    theta: np.ndarray
    starts: tuple[LocalResult, ...]
    verifications: tuple[SofResult, ...]

    extra_summary_fields = ("theta",)


def _problems(problem) -> tuple[SofProblem, ...]:
    problems = (problem,) if isinstance(problem, SofProblem) else tuple(problem)
    if not problems or not all(isinstance(p, SofProblem) for p in problems):
        raise TypeError("problem must be a SofProblem or a non-empty sequence of them; got "
                        f"{type(problem).__name__}")
    for p in problems:
        if p.sample_time is not None or p.passivity:
            raise ValueError("structured_synthesis handles continuous-time gain bounds; this "
                             "problem is sampled or has passivity bounds: use refined_synthesis")
    return problems


def _groups(plant: GeneralizedPlant, skip: str, inputs: bool) -> list[str]:
    signals = plant.inputs if inputs else plant.outputs
    return [name for name, _ in signals if name != skip]


def _indices(plant: GeneralizedPlant, chosen, names, inputs: bool) -> np.ndarray:
    """Positions of the signal groups ``chosen`` inside the stacked ``names``."""
    offsets, start = {}, 0
    for name in names:
        offsets[name] = np.arange(start, start + plant.size(name))
        start += plant.size(name)
    return np.concatenate([offsets[name] for name in chosen]).astype(int)


def _loop_matrices(plant: GeneralizedPlant, measured: str, control: str) -> dict:
    ins, outs = _groups(plant, control, True), _groups(plant, measured, False)
    n = plant.n_states
    B1 = plant.B(*ins) if ins else np.zeros((n, 0))
    C1 = plant.C(*outs) if outs else np.zeros((0, n))
    return dict(A=plant.A, B1=B1, B2=plant.B(control), C1=C1, C2=plant.C(measured),
                D11=plant.D(outs, ins) if outs and ins else np.zeros((C1.shape[0], B1.shape[1])),
                D12=plant.D(outs, control) if outs else np.zeros((0, plant.size(control))),
                D21=plant.D(measured, ins) if ins else np.zeros((plant.size(measured), 0)))


def _goals(problem: SofProblem, hard_only: bool = False) -> list[LoopGoal]:
    plant = problem.plant
    ins, outs = _groups(plant, problem.control, True), _groups(plant, problem.measured, False)
    goals = []
    for k, bound in enumerate(problem.bounds):
        hard = k > 0 or hard_only
        goals.append(LoopGoal(_indices(plant, bound.output, outs, False),
                              _indices(plant, bound.input, ins, True), bound.range.band,
                              bound.bound if hard else 1.0, bound.name, hard))
    return goals


def _decay_loop(problem: SofProblem, structure: ControllerStructure) -> StructuredLoop:
    loop, _ = problem.decay_loop()
    n, m, p = loop.n_states, loop.n_inputs, loop.n_outputs
    matrices = dict(A=loop.A, B1=np.zeros((n, 0)), B2=loop.B, C1=np.zeros((0, n)), C2=loop.C,
                    D11=np.zeros((0, 0)), D12=np.zeros((0, m)), D21=np.zeros((p, 0)))
    return StructuredLoop(matrices, structure, ())


def _structured_problem(problems, structure: ControllerStructure, damping: float = 0.0,
                        constraints=()) -> StructuredProblem:
    loops = tuple(StructuredLoop(_loop_matrices(p.plant, p.measured, p.control), structure,
                                 _goals(p, hard)) for p, hard in
                  [(p, False) for p in problems] + [(c, True) for c in constraints])
    # a decay loop that is the whole u -> y loop in other coordinates (no fixed modes: the
    # same eigenvalues and eigenvalue gradients) is the full loop, sharing its eigensolves
    decay = tuple(full if _whole_loop(p, d) else d for p, full, d in zip(
        problems, loops[:len(problems)], (_decay_loop(p, structure) for p in problems),
        strict=True))
    sigma = max(p.decay.sigma for p in problems)
    speed = max(p.natural_frequency() for p in problems)
    return StructuredProblem(loops, decay, float(sigma), STABILITY_FLOOR * speed,
                             POLE_CAP * speed,
                             tuple(float(p.required_margin) for p in problems), float(damping))


def _whole_loop(problem: SofProblem, decay: StructuredLoop) -> bool:
    """Whether the decay loop is the synthesis plant's whole ``u -> y`` loop (no fixed modes)."""
    return problem.decay.plant is None and decay.A.shape[0] == \
        problem.plant.n_states + decay.structure.order


def _check_structure(problems, structure) -> ControllerStructure:
    p = problems[0]
    n_u, n_y = p.plant.size(p.control), p.plant.size(p.measured)
    if structure is None:
        return static_gain(n_u, n_y)
    if not isinstance(structure, ControllerStructure):
        raise TypeError(f"structure must be a ControllerStructure; got {type(structure).__name__}")
    if (structure.n_u, structure.n_y) != (n_u, n_y):
        raise ValueError(f"the structure maps {structure.n_y} measurements to {structure.n_u} "
                         f"controls; the plant has {n_y} ({p.measured!r}) and {n_u} "
                         f"({p.control!r})")
    return structure


def start_points(structured: StructuredProblem, count: int, seed: int, initial=None):
    """``[(kind, θ0)]``: the given point (or zero), then seeded random ones.

    The random scale is :math:`\\max(1, \\rho(A)) / (\\|B_2\\|\\,\\|C_2\\|)` of the first
    plant, the size of a gain that moves its poles by about their own magnitude.
    """
    structure = structured.structure
    loop = structured.loops[0]
    first = np.zeros(structure.n_params) if initial is None else \
        structure.check_theta(initial)
    points = [("given" if initial is not None else "zero", first)]
    radius = max(1.0, float(np.abs(np.linalg.eigvals(loop.A)).max(initial=0.0)))
    scale = radius / max(np.linalg.norm(loop.B2, 2) * np.linalg.norm(loop.C2, 2), 1e-300)
    for index in range(1, count):
        rng = np.random.default_rng([seed, index])
        points.append(("random", first + structure.random_theta(rng, scale)))
    return points


class _BlasLimit:
    """A process-wide BLAS thread limit held while any engine call of this process runs.

    BLAS thread counts are global to a process, so a limit that each call set and restored
    would race between the threads of a thread pool (one call's restore lifting another's
    limit); here the first call to enter sets it and the last to leave restores it. Other
    threads of the process run single-threaded BLAS meanwhile. A design holds the limit for
    every task it runs (a thread pool's included), a process pool's task sets it in its
    worker, and Dask's and Ray's workers start with single-threaded BLAS (their default
    environment). Whether a count set from a thread other than the main one reaches every
    thread depends on the BLAS build (one OpenBLAS here showed it only in that thread).
    """

    def __init__(self, threads: int):
        self._threads, self._lock, self._depth, self._limiter = threads, threading.Lock(), 0, None

    def __enter__(self):
        with self._lock:
            if self._depth == 0:
                self._limiter = threadpool_limits(limits=self._threads, user_api="blas")
            self._depth += 1

    def __exit__(self, *exc):
        with self._lock:
            self._depth -= 1
            if self._depth == 0:
                self._limiter.restore_original_limits()
                self._limiter = None


_BLAS_LIMIT = _BlasLimit(BLAS_THREADS)


def single_threaded_blas() -> _BlasLimit:
    """The engine's process-wide, re-entrant BLAS limit (:data:`BLAS_THREADS`) as a context
    manager, for work on the engine's small matrices outside a design (e.g. the tuner's
    checks): under load, threaded BLAS on them waits on its own threads (measured on this
    2-core machine beside two busy processes: a sampled tuning's checks 5.9 s threaded,
    0.18 s single-threaded)."""
    return _BLAS_LIMIT


def _single_threaded(function, *args):
    """``function(*args)`` with BLAS limited to :data:`BLAS_THREADS` (in whichever process)."""
    with _BLAS_LIMIT:
        return function(*args)


def _map(function, args, workers, executor) -> list:
    """``[function(*a) for a in args]`` on the executor, a local pool, or in this process,
    each call single-threaded (:func:`_single_threaded`)."""
    if executor is not None:
        if not isinstance(executor, Executor):
            raise TypeError("executor must be a concurrent.futures.Executor; got "
                            f"{type(executor).__name__}")
        return [f.result() for f in [executor.submit(_single_threaded, function, *a)
                                     for a in args]]
    if workers is not None and int(workers) > 1 and len(args) > 1:
        with ProcessPoolExecutor(max_workers=min(int(workers), len(args))) as pool:
            return [f.result() for f in [pool.submit(_single_threaded, function, *a)
                                         for a in args]]
    return [_single_threaded(function, *a) for a in args]


def _run(structured: StructuredProblem, points, workers, executor) -> list[LocalResult]:
    """Every start screened (:data:`SCREEN_ITERATIONS` soft iterations), the best
    :data:`CONTINUED_STARTS` continued, the best :data:`POLISHED_STARTS` polished.

    Each stage waits for the one before, so the starts it picks do not depend on who ran
    them (any executor gives the same result).
    """
    results = _map(local_search, [(structured, theta, i, kind, SCREEN_ITERATIONS)
                                  for i, (kind, theta) in enumerate(points)], workers, executor)
    stages = ((continue_search, CONTINUED_STARTS), (polish_start, POLISHED_STARTS))
    for stage, count in stages:
        best = sorted((r for r in results if np.isfinite(r.value)),
                      key=lambda r: (r.value, r.index))[:count]
        for result in _map(stage, [(structured, r) for r in best], workers, executor):
            results[result.index] = result
    return results


def augmented_problem(problem: SofProblem, order: int) -> SofProblem:
    """The SOF problem whose static gain :math:`\\Omega` is a controller of the given order.

    The plant gets ``order`` integrator states; ``control`` becomes :math:`[u; \\dot x_K]` and
    ``measured`` :math:`[y; x_K]` (:func:`~.structures.augment`); bounds and decay margin are
    the problem's (an explicit decay plant is augmented the same way).
    """
    if order == 0:
        return problem
    return SofProblem(_augmented_plant(problem.plant, problem, order), problem.objective,
                      problem.constraints, _augmented_decay(problem, order), problem.measured,
                      problem.control, min_margin=problem.min_margin, max_gain=problem.max_gain)


def _augmented_plant(plant: GeneralizedPlant, problem: SofProblem, order: int
                     ) -> GeneralizedPlant:
    m = _loop_matrices(plant, problem.measured, problem.control)
    A, B1, B2, C1, C2, D11, D12, D21 = augment(*m.values(), order)
    ins, outs = _groups(plant, problem.control, True), _groups(plant, problem.measured, False)
    inputs = [(n, plant.size(n)) for n in ins] + [(problem.control, B2.shape[1])]
    outputs = [(n, plant.size(n)) for n in outs] + [(problem.measured, C2.shape[0])]
    system = StateSpace(A, np.hstack([B1, B2]), np.vstack([C1, C2]),
                        np.block([[D11, D12], [D21, np.zeros((C2.shape[0], B2.shape[1]))]]))
    return GeneralizedPlant(system, inputs, outputs)


def _augmented_decay(problem: SofProblem, order: int) -> DecayMargin:
    decay = problem.decay
    if decay.plant is None:
        return DecayMargin(decay.sigma, None, decay.stated)
    return DecayMargin(decay.sigma, _augmented_plant(decay.plant, problem, order), decay.stated)


def closed_loop_damping(problem: SofProblem, structure: ControllerStructure, theta
                        ) -> tuple[float, complex]:
    """``(ζ, λ)``: the least damping :math:`-\\mathrm{Re}\\,\\lambda/|\\lambda|` of the problem's
    decay loop closed with :math:`\\Omega(\\theta)` (the loop the decay margin applies to: the
    plant's movable part, or its explicit decay plant), and that pole (a pole at 0 has
    damping 0).

    Parameters
    ----------
    problem : SofProblem
    structure : ControllerStructure
    theta : array_like
        The structure's parameters.

    Returns
    -------
    (float, complex)
        The least damping ratio (dimensionless; 1 with no pole) and its pole (1/s).
    """
    loop, _ = augmented_problem(problem, structure.order).decay_loop()
    poles = np.linalg.eigvals(loop.A + loop.B @ structure.omega(theta) @ loop.C) \
        if loop.n_states else np.zeros(0, complex)
    if not poles.size:
        return 1.0, complex(np.nan)
    modulus = np.abs(poles)
    zeta = np.divide(-poles.real, modulus, out=np.zeros(poles.size), where=modulus > 0)
    k = int(np.argmin(zeta))
    return float(zeta[k]), complex(poles[k])


def _check_constraints(constraints, structure, theta) -> None:
    """Each constraint plant closed with Ω(θ): stable, every bound met (level-set peaks)."""
    Omega = structure.omega(theta)
    for index, problem in enumerate(constraints):
        augmented = augmented_problem(problem, structure.order)
        closed = lft_lower(augmented.plant, Omega, augmented.measured, augmented.control)
        if not closed.system.is_stable():
            raise VerificationError(f"constraint plant {index}: the closed loop is unstable")
        for bound in augmented.bounds:
            peak = peak_gain(closed.subsystem(list(bound.output), list(bound.input)),
                             bound.range.band)
            if peak.upper > bound.bound * (1 + PEAK_RTOL):
                raise VerificationError(f"constraint plant {index}: {bound.name} peaks at "
                                        f"{peak.upper:.6g} > {bound.bound:g}")


def _check_damping(problems, structure, theta, damping: float) -> None:
    for index, problem in enumerate(problems):
        zeta, pole = closed_loop_damping(problem, structure, theta)
        if zeta < damping - DAMPING_ATOL:
            raise VerificationError(f"plant {index}: the pole {pole:.6g} has damping "
                                    f"{zeta:.6g} < {damping:g} asked")


def _verify(problems, structure, best: LocalResult, start_time: float, certify,
            damping: float = 0.0, constraints=()):
    """Each plant's :func:`sof_result` of Ω on the augmented problem (and the damping, and
    the constraint plants)."""
    if damping > 0:
        _check_damping(problems, structure, best.theta, damping)
    _check_constraints(constraints, structure, best.theta)
    Omega = structure.omega(best.theta)
    results = []
    for problem in problems:
        augmented = augmented_problem(problem, structure.order)
        wanted = certify if certify is not None else \
            augmented.plant.n_states <= CERTIFY_MAX_STATES
        notes = () if wanted else (
            f"verified, not certified: {augmented.plant.n_states} states > "
            f"CERTIFY_MAX_STATES = {CERTIFY_MAX_STATES} (level-set peaks and stability "
            "checked, no GKYP certificate; certify=True asks for one)",)
        results.append(sof_result(augmented, Omega, None, method="structured",
                                  stats=SolverStats(), iterations=best.iterations,
                                  history=(best.value,), start_time=start_time,
                                  floor=objective_floor(augmented), notes=notes,
                                  certify=wanted))
    return tuple(results)


def structured_synthesis(problem, structure: ControllerStructure | None = None, *,
                         starts: int = DEFAULT_STARTS, seed: int = 0, initial=None,
                         heuristic: bool = False, workers: int | None = None,
                         executor: Executor | None = None,
                         certify: bool | None = None, damping: float = 0.0,
                         constraints=()) -> StructuredDesign:
    """Tune a controller structure for one SOF problem or a set (see the module docstring).

    Parameters
    ----------
    problem : SofProblem or sequence of SofProblem
        Continuous-time gain bounds (objective minimized, constraints kept) and decay margin;
        several problems share the controller (their measured/control sizes must agree).
    structure : ControllerStructure, optional
        Default: a full static gain.
    starts : int
        Number of starts (≥ 1).
    seed : int
        Seed of the random starts (the result depends on it, not on who runs the starts).
    initial : array_like, optional
        θ of the first start (e.g. the gain of
        :func:`~hinfblocks.synthesis.sof.two_step.two_step_synthesis`, through
        ``structure.theta_of``); default zero.
    heuristic : bool
        Add a start at the two-step LMI heuristic's gain on the first problem
        (:func:`~hinfblocks.synthesis.sof.two_step.two_step_synthesis`, its θ by
        ``structure.theta_of``; static affine structures only). Its SDP bisection costs
        from a fraction of a second to tens of seconds on COMPleib-size plants, so it is off
        by default; when it finds no gain the design goes on without that start and says so.
    workers : int, optional
        Run the starts in a local process pool of this size.
    executor : concurrent.futures.Executor, optional
        Run the starts on this executor instead (a Dask or Ray executor included).
    certify : bool, optional
        Solve the GKYP certificate of every bound; default: when the closed loop has at most
        :data:`CERTIFY_MAX_STATES` states (beyond, "verified, not certified" with a note).
    damping : float
        Every pole the controller moves must have damping :math:`-\\mathrm{Re}\\,\\lambda/
        |\\lambda|` at least this (0 ≤ ζ < 1; 0: none): a sector constraint beside the decay
        margin, verified by :func:`closed_loop_damping`.
    constraints : sequence of SofProblem
        Further plants on which every bound, the objective's included, is a hard goal (its
        ``bound`` set): a loop of other dynamics that the controller must also keep, e.g. a
        port's scattering transform for passivity. Verified by level-set peaks on each closed
        loop, not certified; they do not enter the design's value.

    Raises
    ------
    SynthesisError
        When no start finds a stabilizing point meeting the hard goals.
    VerificationError
        When the best point fails the independent verification.

    Examples
    --------
    >>> from hinfblocks.synthesis.lmi.gkyp import FrequencyRange
    >>> from hinfblocks.synthesis.sof.problem import GainBound
    >>> plant = GeneralizedPlant.from_blocks(
    ...     [[1.0]], B={"w": [[1.0]], "u": [[1.0]]}, C={"z": [[1.0], [0.0]], "y": [[1.0]]},
    ...     D={("z", "u"): [[0.0], [1.0]]}, inputs=[("w", 1), ("u", 1)],
    ...     outputs=[("z", 2), ("y", 1)])
    >>> problem = SofProblem(plant, GainBound("z", "w", FrequencyRange.full()))
    >>> design = structured_synthesis(problem, starts=2)
    >>> design.certified, design.verified_value <= design.design_level
    (True, True)
    >>> design.controller.D.shape   # a static gain u = K y
    (1, 1)
    """
    damping = float(damping)
    if not 0.0 <= damping < 1.0:
        raise ValueError(f"damping must be a ratio in [0, 1); got {damping!r}")
    constraints = _constraint_problems(constraints)
    with _BLAS_LIMIT:
        return _synthesis(problem, structure, starts, seed, initial, heuristic, workers,
                          executor, certify, damping, constraints)


def _constraint_problems(constraints) -> tuple[SofProblem, ...]:
    constraints = tuple(constraints)
    for c in constraints:
        if not isinstance(c, SofProblem):
            raise TypeError(f"constraints must be SofProblems; got {type(c).__name__}")
        unset = [b.name for b in c.bounds if b.bound is None]
        if unset:
            raise ValueError(f"every bound of a constraint plant is hard and needs its bound; "
                             f"{unset} have none")
    return constraints


def _synthesis(problem, structure, starts, seed, initial, heuristic, workers, executor,
               certify, damping=0.0, constraints=()) -> StructuredDesign:
    start_time = time.perf_counter()
    problems = _problems(problem)
    structure = _check_structure(problems, structure)
    if constraints:
        _check_structure(list(constraints), structure)
    if int(starts) < 1:
        raise ValueError(f"starts must be a positive integer; got {starts}")
    structured = _structured_problem(problems, structure, damping, constraints)
    points = start_points(structured, int(starts), int(seed), initial)
    notes = ()
    if heuristic:
        theta, notes = _heuristic_start(problems[0], structure)
        points += [("heuristic", theta)] if theta is not None else []
    results = tuple(_run(structured, points, workers, executor))
    feasible = [r for r in results if np.isfinite(r.value)]
    if not feasible:
        reasons = "; ".join(f"start {r.index} ({r.kind}): {r.reason}" for r in results)
        hard = [r.hard for r in results if np.isfinite(r.hard)]
        best = (f"; the best start reached {min(hard):.6g} times the hard bounds (at most "
                f"{HARD_LEVEL} meets them)" if hard else "")
        raise SynthesisError(f"no start found a stabilizing controller meeting the hard goals: "
                             f"{reasons}{best}")
    best, verifications = _best_verified(problems, structure, feasible, start_time, certify,
                                         damping, constraints)
    return _design(structure, best, results, verifications, start_time, notes)


def _heuristic_start(problem: SofProblem, structure: ControllerStructure):
    """``(θ, notes)`` of the two-step heuristic's gain (θ None, with a note, if it has none)."""
    if not isinstance(structure, AffineGain) or structure.order:
        raise ValueError("heuristic=True needs a static gain structure (static_gain or "
                         f"AffineGain); got {type(structure).__name__} of order "
                         f"{structure.order}")
    try:
        gain = two_step_synthesis(problem).gain
    except (SynthesisError, VerificationError) as error:
        return None, (f"the LMI heuristic gave no start: {error}",)
    return structure.theta_of(gain), ()


def _best_verified(problems, structure, feasible, start_time: float, certify,
                   damping: float = 0.0, constraints=()):
    """The best start that passes verification, trying them in order of value."""
    failures = []
    for result in sorted(feasible, key=lambda r: (r.value, r.index)):
        try:
            return result, _verify(problems, structure, result, start_time, certify, damping,
                                   constraints)
        except VerificationError as error:
            failures.append(f"start {result.index} ({result.value:.6g}): {error}")
    raise VerificationError("no start's controller passed the verification: "
                            + "; ".join(failures))


def _design(structure, best: LocalResult, results, verifications, start_time: float,
            notes=()) -> StructuredDesign:
    worst = max(verifications, key=lambda v: v.verified_value)
    stats = SolverStats()
    for v in verifications:
        stats.merge(v.solver_stats)
    notes = tuple(notes) + tuple(note for v in verifications for note in v.notes)
    return StructuredDesign(
        controller=structure.controller(best.theta), method="structured H∞ (multi-start BFGS)",
        design_level=max(v.design_level for v in verifications),
        verified_value=worst.verified_value,
        certified=all(v.certified for v in verifications),
        stable=all(v.stable for v in verifications), poles=worst.poles, solver_stats=stats,
        design_time=time.perf_counter() - start_time, closed_loop=worst.closed_loop, notes=notes,
        structure=structure, theta=best.theta, starts=results, verifications=verifications)

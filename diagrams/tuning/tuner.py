"""Tune the gains of a diagram's tunable blocks for goals, and verify them on the diagram.

:func:`tune` linearizes the diagram at each operating point with its tunable blocks cut out
(:func:`~.linearize.linearize_between`), states the goals on that generalized plant (one
:class:`~hinfblocks.synthesis.sof.problem.SofProblem` per operating point, one gain set for
all), calls the structured engine
(:func:`~hinfblocks.synthesis.structured.structured_synthesis`), writes the tuned values into
the operating points' contexts, and verifies: it linearizes the *tuned* diagram again, without
cutting anything, and checks every goal on that closed loop (level-set band peaks, poles),
independently of the plant the design was made on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from pydrake.systems.framework import Diagram

from ...synthesis.errors import SynthesisError, VerificationError
from ...synthesis.sof.problem import DecayMargin, GainBound, SofProblem
from ...synthesis.structured import (
    AffineGain,
    BlockDiagonal,
    static_gain,
    structured_synthesis,
)
from ...synthesis.structured.design import StructuredDesign
from ...synthesis.systems.lti import StateSpace, balanced_coordinates, series
from ...synthesis.systems.norms import peak_gain
from ...synthesis.systems.plant import GeneralizedPlant
from .goals import DecayGoal, GainGoal, Goal
from .linearize import (
    CONTROL,
    MEASUREMENT,
    autodiff_copy,
    injection_name,
    linearize_between,
    measurement_name,
)
from .points import resolve_point, resolve_tunable

__all__ = ["AGREEMENT_RTOL", "GoalCheck", "TuningResult", "tune"]

#: The re-linearized tuned diagram and the design must give the same soft-goal peak to this
#: relative tolerance (both are level-set peaks accurate to 1e-7 of the same closed loop).
AGREEMENT_RTOL = 1e-6
#: A hard goal's achieved value may exceed its bound by this (relative): the verified peak's
#: accuracy.
BOUND_RTOL = 1e-7
#: A closed-loop eigenvalue within this distance (relative to its modulus, plus 1e-9) of a
#: fixed mode is that mode.
FIXED_MODE_RTOL = 1e-6


@dataclass(frozen=True)
class GoalCheck:
    """One goal at one operating point, checked on the re-linearized tuned diagram.

    ``required`` is the bound (``None`` for the soft goal, which is minimized),
    ``achieved`` the level-set peak (its sound upper end) or the slowest movable pole's
    decay rate (1/s), ``where`` the peak's frequency (rad/s) or that pole.
    """

    goal: str
    kind: str
    hard: bool
    operating_point: int
    required: float | None
    achieved: float
    where: complex | float
    met: bool

    def as_dict(self) -> dict:
        where = self.where
        return {"goal": self.goal, "kind": self.kind, "hard": self.hard,
                "operating_point": self.operating_point, "required": self.required,
                "achieved": _finite(self.achieved),
                "where": [_finite(where.real), _finite(where.imag)]
                if isinstance(where, complex) else _finite(where), "met": self.met}


def _finite(value):
    value = float(value)
    return value if np.isfinite(value) else None


@dataclass(frozen=True)
class TuningResult:
    """The tuned values, the structured design behind them and the goal checks.

    Attributes
    ----------
    gains : dict of str to ndarray
        Each tuned block's :math:`\\Omega(\\theta)` by its path in the diagram: the gain
        :math:`K` of a static gain, :math:`[D_K, C_K; B_K, A_K]` of a controller with states
        (:attr:`controllers` gives it as a system).
    theta : dict of str to ndarray
        Each block's parameters θ (what :meth:`apply` writes).
    design : StructuredDesign
        The engine's verified design on the cut plants.
    checks : tuple of GoalCheck
        Every goal at every operating point, on the re-linearized tuned diagram.
    """

    gains: dict
    theta: dict
    design: StructuredDesign
    checks: tuple[GoalCheck, ...]
    _blocks: dict

    @property
    def controllers(self) -> dict:
        """Each tuned block's controller :math:`(A_K, B_K, C_K, D_K)` from its inputs to its
        outputs (no states for a static gain), by path."""
        return {path: block.structure.controller(self.theta[path])
                for path, block in self._blocks.items()}

    @property
    def value(self) -> float:
        """The soft goal's worst achieved peak over the operating points."""
        return max(c.achieved for c in self.checks if not c.hard)

    def apply(self, context) -> None:
        """Write the tuned values into a root context of the diagram (any operating point)."""
        for path, block in self._blocks.items():
            block.set_theta(block.GetMyMutableContextFromRoot(context), self.theta[path])

    def report(self) -> str:
        """A table per goal: required, achieved, where it is active, met."""
        lines = [f"{'goal':<34}{'point':>6}{'required':>13}{'achieved':>13}  where"]
        for c in self.checks:
            required = "minimized" if c.required is None else f"{c.required:.6g}"
            where = f"{c.where:.4g}" if isinstance(c.where, complex) else f"{c.where:.4g} rad/s"
            mark = "" if c.met else "  NOT MET"
            lines.append(f"{c.goal:<34}{c.operating_point:>6}{required:>13}"
                         f"{c.achieved:>13.6g}  {where}{mark}")
        return "\n".join(lines)

    def as_dict(self) -> dict:
        """JSON-ready (strict: no NaN or infinity)."""
        return {"gains": {k: v.tolist() for k, v in self.gains.items()},
                "theta": {k: v.tolist() for k, v in self.theta.items()},
                "design_value": _finite(self.design.verified_value),
                "certified": bool(self.design.certified),
                "checks": [c.as_dict() for c in self.checks]}


def _check_goals(goals) -> tuple[list[GainGoal], list[DecayGoal]]:
    goals = list(goals)
    if not goals or not all(isinstance(g, Goal) for g in goals):
        raise TypeError("goals must be a non-empty sequence of GainGoal / DecayGoal; got "
                        f"{[type(g).__name__ for g in goals]}")
    gains = [g for g in goals if isinstance(g, GainGoal)]
    soft = [g for g in gains if not g.hard]
    if len(soft) != 1:
        raise ValueError(f"tune needs exactly one soft goal (a GainGoal without bound, the one "
                         f"minimized); got {len(soft)}: {[g.name for g in soft]}")
    names = [g.name for g in goals]
    if len(set(names)) != len(names):
        raise ValueError(f"goal names must be distinct; got {names}")
    gains.sort(key=lambda g: g.hard)  # the soft goal first: the problem's objective
    return gains, [g for g in goals if isinstance(g, DecayGoal)]


def _goal_output(k: int) -> str:
    return f"goal_{k}"


def _target_weight(goal: GainGoal, size: int) -> StateSpace:
    """The goal's weight, or the identity on its target's ``size`` signals."""
    if goal.weight is None:
        return StateSpace(np.zeros((0, 0)), np.zeros((0, size)), np.zeros((size, 0)),
                          np.eye(size))
    if goal.weight.n_inputs != size:
        raise ValueError(f"goal {goal.name!r}: the weight has {goal.weight.n_inputs} inputs; "
                         f"the target {goal.target!r} carries {size} signals")
    return goal.weight


def _goal_plant(plant: GeneralizedPlant, goals) -> GeneralizedPlant:
    """``plant`` with one output ``goal_k`` per gain goal, its target through its weight.

    A weight :math:`W = (A_W, B_W, C_W, D_W)` on the target :math:`z = C_t x + D_t [w; u]`
    adds the states :math:`\\dot x_W = A_W x_W + B_W z` and the output
    :math:`C_W x_W + D_W z`.
    """
    n, names = plant.n_states, [name for name, _ in plant.inputs]
    weights = [(_target_weight(g, plant.size(measurement_name(g.target))),
                plant.C(measurement_name(g.target)), plant.D(measurement_name(g.target), names))
               for g in goals]
    N = n + sum(W.n_states for W, _, _ in weights)
    A = np.zeros((N, N))
    A[:n, :n] = plant.A
    B = np.zeros((N, plant.system.n_inputs))
    B[:n] = np.hstack([plant.B(name) for name in names])
    rows_C, rows_D, start = [], [], n
    for W, C_t, D_t in weights:
        s = slice(start, start + W.n_states)
        A[s, :n], A[s, s], B[s] = W.B @ C_t, W.A, W.B @ D_t
        C = np.zeros((W.n_outputs, N))
        C[:, :n], C[:, s] = W.D @ C_t, W.C
        rows_C.append(C)
        rows_D.append(W.D @ D_t)
        start += W.n_states
    C_y = np.hstack([plant.C(MEASUREMENT), np.zeros((plant.size(MEASUREMENT), N - n))])
    system = StateSpace(A, B, np.vstack(rows_C + [C_y]),
                        np.vstack(rows_D + [plant.D(MEASUREMENT, names)]))
    outputs = [(_goal_output(k), W.n_outputs) for k, (W, _, _) in enumerate(weights)]
    return GeneralizedPlant(system, plant.inputs, outputs + [(MEASUREMENT, C_y.shape[0])])


def well_scaled(plant: GeneralizedPlant) -> GeneralizedPlant:
    """``plant`` in balanced coordinates (stable and minimal), else with :math:`A` balanced by
    a diagonal scaling (:func:`scipy.linalg.matrix_balance`).

    A static gain does not see the state coordinates, but the synthesis's perturbation margin
    (relative perturbations of :math:`A`) and its LMIs do: a diagram's realization (companion
    forms with entries of 1e3) left the SEA's tuned loop a margin of 4e-8 where the balanced
    plant's is far above the required 1e-6.
    """
    try:
        return plant.similarity(balanced_coordinates(plant.system))
    except (ValueError, np.linalg.LinAlgError):  # unstable, or not minimal (Cholesky fails)
        _, (scale, _) = scipy.linalg.matrix_balance(plant.A, permute=False, separate=True)
        return plant.similarity(np.diag(scale))


def _problem(plant: GeneralizedPlant, goals, decay) -> SofProblem:
    augmented = _goal_plant(well_scaled(plant), goals)
    bounds = [GainBound(_goal_output(k), injection_name(g.source), g.range, g.bound, g.name)
              for k, g in enumerate(goals)]
    rate = max((d.rate for d in decay), default=None)
    return SofProblem(augmented, bounds[0], tuple(bounds[1:]),
                      DecayMargin(rate) if rate is not None else DecayMargin(),
                      MEASUREMENT, CONTROL)


def _block_structure(blocks):
    """The structure of all tuned blocks side by side: one static gain with each block's ties
    when every block is a static gain, else their :class:`BlockDiagonal`."""
    if any(b.order or not isinstance(b.structure, AffineGain) for b in blocks):
        return BlockDiagonal(tuple(b.structure for b in blocks))
    n_u, n_y = sum(b.n_u for b in blocks), sum(b.n_y for b in blocks)
    ties = np.full((n_u, n_y), -1)
    row = col = offset = 0
    for b in blocks:
        local = np.full((b.n_u, b.n_y), -1)
        for k, E in enumerate(b.structure.basis):
            local[E != 0] = k + offset
        ties[row:row + b.n_u, col:col + b.n_y] = local
        row, col, offset = row + b.n_u, col + b.n_y, offset + b.n_params
    return static_gain(n_u, n_y, ties=ties)


def tune(diagram: Diagram, blocks, goals, *, operating_points=None, starts: int = 4,
         seed: int = 0, workers: int | None = None, executor=None) -> TuningResult:
    """Tune the blocks ``blocks`` of ``diagram`` for ``goals`` at every operating point.

    Parameters
    ----------
    diagram : Diagram
        The user's built diagram (double), continuous-time, AutoDiffXd-convertible.
    blocks : sequence of str
        Names (or paths) of its :class:`~hinfblocks.blocks.tunable.TunableGain` blocks.
    goals : sequence of GainGoal and DecayGoal
        Exactly one soft :class:`~.goals.GainGoal` (minimized); the others hard.
    operating_points : sequence of Context, optional
        Equilibria of the diagram (state, parameters, fixed inputs) where the goals must
        hold with one gain set; default its default context. Each gets the tuned values.
        The blocks' values in the first one are the first start.
    starts, seed, workers, executor
        As in :func:`~hinfblocks.synthesis.structured.structured_synthesis`.

    Raises
    ------
    ValueError
        A block or point that is not in the diagram, an operating point where it cannot be
        linearized.
    SynthesisError
        No gain meets the hard goals (the message names them and the best values found).
    VerificationError
        The re-linearized tuned diagram misses a goal or disagrees with the design.
    """
    if not isinstance(diagram, Diagram):
        raise TypeError(f"diagram must be a built Drake Diagram; got {type(diagram).__name__}")
    gain_goals, decay_goals = _check_goals(goals)
    names = [blocks] if isinstance(blocks, str) else list(blocks)
    if not names:
        raise ValueError("blocks must name at least one tunable block")
    resolved = [resolve_tunable(diagram, name) for name in names]
    paths = [path for path, _ in resolved]
    if len(set(paths)) != len(paths):
        raise ValueError(f"blocks name a tunable block twice: {names}")
    contexts = [diagram.CreateDefaultContext()] if operating_points is None else \
        list(operating_points)
    sources = _unique([resolve_point(diagram, g.source, True) for g in gain_goals])
    targets = _unique([resolve_point(diagram, g.target, False) for g in gain_goals])
    ad = autodiff_copy(diagram)
    plants = [linearize_between(diagram, c, sources, targets, paths, ad) for c in contexts]
    problems = [_problem(p, gain_goals, decay_goals) for p in plants]
    structure = _block_structure([b for _, b in resolved])
    theta0 = np.concatenate([b.theta(b.GetMyContextFromRoot(contexts[0])) for _, b in resolved])
    try:
        design = structured_synthesis(problems, structure, starts=starts, seed=seed,
                                      initial=theta0, workers=workers, executor=executor)
    except SynthesisError as error:
        raise SynthesisError(f"no gain of {paths} meets the hard goals "
                             f"{[g.name for g in gain_goals + decay_goals if g.hard]}: "
                             f"{error}") from None
    theta = _split(design.theta, [b for _, b in resolved], paths)
    result_blocks = dict(resolved)
    for c in contexts:
        for path, block in resolved:
            block.set_theta(block.GetMyMutableContextFromRoot(c), theta[path])
    checks = tuple(check for k, c in enumerate(contexts) for check in
                   _verify(diagram, ad, c, k, sources, targets, gain_goals, decay_goals,
                           problems[k]))
    _check_agreement(checks, design)
    gains = {path: block.structure.omega(theta[path]) for path, block in resolved}
    return TuningResult(gains, theta, design, checks, result_blocks)


def _unique(points):
    seen, out = set(), []
    for p in points:
        if p.name not in seen:
            seen.add(p.name)
            out.append(p)
    return out


def _split(theta, blocks, paths) -> dict:
    out, start = {}, 0
    for path, block in zip(paths, blocks, strict=True):
        out[path] = np.asarray(theta[start:start + block.n_params], float)
        start += block.n_params
    return out


def _verify(diagram, ad, context, index, sources, targets, gain_goals, decay_goals,
            problem) -> list[GoalCheck]:
    """Every goal on the tuned diagram linearized again at ``context`` (nothing cut)."""
    closed = linearize_between(diagram, context, sources, targets, (), ad)
    checks = []
    for goal in gain_goals:
        system = closed.subsystem([measurement_name(goal.target)], [injection_name(goal.source)])
        if goal.weight is not None:
            system = series(system, goal.weight)
        if not system.is_stable():
            checks.append(GoalCheck(goal.name, "gain", goal.hard, index, goal.bound, np.inf,
                                    np.nan, False))
            continue
        peak = peak_gain(system, goal.band)
        met = goal.bound is None or peak.upper <= goal.bound * (1 + BOUND_RTOL)
        checks.append(GoalCheck(goal.name, "gain", goal.hard, index, goal.bound, peak.upper,
                                peak.frequency, met))
    for goal in decay_goals:
        pole = _slowest_movable(closed.A, problem)
        achieved = -pole.real
        checks.append(GoalCheck(goal.name, "decay", True, index, goal.rate, achieved,
                                complex(pole), achieved >= goal.rate * (1 - 1e-9) - 1e-7))
    return checks


def _slowest_movable(A: np.ndarray, problem: SofProblem) -> complex:
    """The rightmost closed-loop eigenvalue that is not a fixed mode of the cut plant."""
    poles = list(np.linalg.eigvals(A)) if A.size else []
    _, fixed = problem.decay_loop()
    for mode in fixed:
        if not poles:
            break
        k = int(np.argmin([abs(p - mode) for p in poles]))
        if abs(poles[k] - mode) <= FIXED_MODE_RTOL * max(abs(mode), 1.0) + 1e-9:
            poles.pop(k)
    if not poles:
        return complex(-np.inf)
    return complex(max(poles, key=lambda p: p.real))


def _check_agreement(checks, design: StructuredDesign) -> None:
    failed = [c for c in checks if not c.met]
    if failed:
        raise VerificationError(
            "the tuned diagram, linearized again, misses "
            + "; ".join(f"{c.goal} at operating point {c.operating_point} (required "
                        f"{c.required}, achieved {c.achieved:.6g})" for c in failed))
    soft = max(c.achieved for c in checks if not c.hard)
    if abs(soft - design.verified_value) > AGREEMENT_RTOL * max(design.verified_value, 1e-300):
        raise VerificationError(
            f"the tuned diagram, linearized again, has a soft-goal peak {soft:.9g}; the design "
            f"on the cut plant verified {design.verified_value:.9g}")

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

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from pydrake.systems.framework import Context, Diagram

from ...blocks.tunable import discrete_controller
from ...synthesis.errors import SynthesisError, VerificationError
from ...synthesis.results import jsonable
from ...synthesis.sof.verify import DECAY_SLACK
from ...synthesis.structured import (
    structured_synthesis,
)
from ...synthesis.structured.design import DAMPING_ATOL, StructuredDesign, single_threaded_blas
from ...synthesis.systems.bilinear import (
    disk_decay_abscissa,
    zoh_delayed_plant,
)
from ...synthesis.systems.fixed_modes import movable_part
from ...synthesis.systems.lti import StateSpace, series
from ...synthesis.systems.norms import peak_gain
from ...synthesis.systems.plant import GeneralizedPlant
from ..sea_loop import uncontrollable_poles
from .goals import (
    DampingGoal,
    DecayGoal,
    GainGoal,
    Goal,
    PassivityGoal,
    scattering,
)
from .linearize import (
    CONTROL,
    MEASUREMENT,
    autodiff_copy,
    block_io,
    injection_name,
    linearize_between,
    measurement_name,
    operating_context,
)
from .margins import check_sampled_margins, margins_at_point, margins_met, sampled_margins
from .points import resolve_point, resolve_tunable, system_at
from .problems import (
    design_problems,
    goal_output,
    goal_plant,
    mapped_plants,
    mapped_structure,
    sampled_problem,
)
from .sampled import (
    DISK_RETRIES,
    block_discrete_law,
    continuous_input_peak,
    sample_period,
    sampled_closed_loop,
    sampled_damping,
    sampled_decay_rate,
    tightened_abscissa,
    tightened_damping,
)

__all__ = ["AGREEMENT_RTOL", "GoalCheck", "TuningResult", "tune"]

#: The re-linearized tuned diagram and the design must give the same soft-goal peak to this
#: relative tolerance (both are level-set peaks accurate to 1e-7 of the same closed loop).
AGREEMENT_RTOL = 1e-6
#: A hard goal's achieved value may exceed its bound by this (relative): the verified peak's
#: accuracy.
BOUND_RTOL = 1e-7
#: A tuned block's state must reproduce its operating output to this (relative) accuracy.
SETTLE_RTOL = 1e-9
#: A saturating block's operating output within this fraction of its limit is at the limit:
#: the saturation is a tie of min/max there, and rounding decides which side evaluates.
LIMIT_RTOL = 1e-9
#: A closed-loop eigenvalue within this distance (relative to its modulus, plus 1e-9) of a
#: fixed mode is that mode.
FIXED_MODE_RTOL = 1e-6
#: A verified decay rate may fall short of the goal's by this fraction (plus
#: :data:`~hinfblocks.synthesis.sof.verify.DECAY_SLACK`): the eigenvalues it comes from are
#: accurate to about 1e-12 relative to the closed-loop matrix's norm, and the engine targets
#: the rate itself.
DECAY_RTOL = 1e-9
#: A tightened decay half-plane must exceed the last one by this fraction to be worth a new
#: design: a smaller move is rounding (the abscissa comes from the missed pole's angle, known
#: to about 1e-13 relative) and would repeat the same design.
TIGHTENING_RTOL = 1e-12


@dataclass(frozen=True)
class GoalCheck:
    """One goal at one operating point, checked on the re-linearized tuned diagram.

    ``kind`` is ``"gain"``, ``"decay"``, ``"damping"`` or ``"passivity"``; ``required`` the
    bound (``None`` for the soft goal, which is minimized; the rate, the damping ratio, 1 for
    the scattering); ``achieved`` the level-set peak (its sound upper end), the slowest movable
    pole's decay rate (1/s), the least damping ratio of the movable poles, or the scattering's
    peak; ``where`` the peak's frequency (rad/s) or that pole. For sampled blocks a gain
    goal's ``achieved`` is the discrete peak of the ZOH model with every input held, its
    source too; ``continuous_input_peak`` is the same channel's sample-instant peak for a
    continuous source (a grid value, beside it); a damping check's ratio is that of the
    poles :math:`z` read as :math:`\\ln(z)/T`, a passivity check's scattering is the
    discrete port's on the unit circle, and a margin goal's margins are the discrete loop's
    opened at the point (:mod:`~.sampled`).
    """

    goal: str
    kind: str
    hard: bool
    operating_point: int
    required: float | None
    achieved: float
    where: complex | float
    met: bool
    #: The checked closed-loop channel (weight included) and its band (gain goals), or the
    #: closed loop's poles (decay goals): what :func:`~.report.plot_goals` draws.
    system: StateSpace | None = field(default=None, repr=False, compare=False)
    band: tuple[float, float] | None = field(default=None, repr=False, compare=False)
    poles: np.ndarray | None = field(default=None, repr=False, compare=False)
    #: Margin goals at a single-channel point: the loop opened there
    #: (:func:`~.linearize.loop_at`), ``gain_margin_db`` (the increase), ``gain_reduction_db``,
    #: ``phase_margin_deg`` and the crossover frequencies ``phase_crossover``,
    #: ``gain_crossover`` (rad/s; a margin without crossing is infinite).
    margins: dict | None = None
    #: The blocks' sample period in s for a sampled loop (``system`` is then the discrete
    #: channel, ``where`` a frequency in rad/s below Nyquist or a pole :math:`z`), else None.
    sample_time: float | None = None
    #: Sampled gain goals: ``achieved`` is the peak of the ZOH model, every input held (the
    #: goal's source too); this is the sample-instant peak for a *continuous* source
    #: (:func:`~.sampled.continuous_input_response`), on a grid over the band up to Nyquist
    #: (:func:`~.sampled.continuous_input_peak`: a lower bound, not certified), and its
    #: frequency in rad/s. None for continuous loops and other goals.
    continuous_input_peak: float | None = None
    continuous_input_frequency: float | None = None
    #: Sampled decay and damping goals: the movable closed-loop poles :math:`z` (what the
    #: retries use).
    movable_poles: np.ndarray | None = field(default=None, repr=False, compare=False)

    def as_dict(self) -> dict:
        where = self.where
        return {"goal": self.goal, "kind": self.kind, "hard": self.hard,
                "operating_point": self.operating_point, "required": self.required,
                "achieved": _finite(self.achieved),
                "where": [_finite(where.real), _finite(where.imag)]
                if isinstance(where, complex) else _finite(where), "met": self.met,
                "margins": None if self.margins is None else jsonable(self.margins),
                "sample_time": self.sample_time,
                "continuous_input_peak": None if self.continuous_input_peak is None else
                _finite(self.continuous_input_peak),
                "continuous_input_frequency": None if self.continuous_input_frequency is None
                else _finite(self.continuous_input_frequency)}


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
        The engine's verified design on the cut plants (for a cascade its ``controller`` is
        the equivalent one on the plant without the blocks' feedthrough,
        :class:`~hinfblocks.synthesis.structured.LoopFeedthrough`; for sampled blocks the
        continuous one on the bilinear map of the ZOH model, :mod:`~.sampled`; ``gains`` and
        :attr:`controllers` are the blocks' own).
    checks : tuple of GoalCheck
        Every goal at every operating point, on the re-linearized tuned diagram.
    contexts : tuple of Context
        The operating points' contexts with the tuned values in them (the caller's own, or
        those ``at`` built).
    operating_values : tuple
        The values ``at`` built the operating points from (empty without ``at``).
    period : float or None
        The tuned blocks' sample period in s (``None``: continuous); the design was then
        made on the bilinear map of the ZOH model and the checks are discrete-time
        (:mod:`~.sampled`).
    """

    gains: dict
    theta: dict
    design: StructuredDesign
    checks: tuple[GoalCheck, ...]
    _blocks: dict
    contexts: tuple = ()
    operating_values: tuple = ()
    period: float | None = None

    @property
    def controllers(self) -> dict:
        """Each tuned block's controller :math:`(A_K, B_K, C_K, D_K)` from its inputs to its
        outputs (no states for a static gain; discrete, ``dt = period``, when sampled), by
        path."""
        return {path: discrete_controller(block.structure, self.theta[path], self.period)
                for path, block in self._blocks.items()}

    @property
    def value(self) -> float:
        """The soft goal's worst achieved peak over the operating points."""
        return max(c.achieved for c in self.checks if not c.hard)

    def apply(self, context, diagram: Diagram | None = None) -> None:
        """Write the tuned values into ``context``: a root context of the tuned diagram or of
        a diagram containing it, or with ``diagram`` (the root system of ``context``) of
        another diagram with blocks of the same names (one built the same way). A tuned
        controller's own states are then put where it gives the output it gave before (its
        operating point stays an equilibrium), when its inputs can be evaluated in
        ``context``."""
        for path, block in self._blocks.items():
            if diagram is not None:
                block = system_at(diagram, path.rsplit("/", 1)[-1])
            block_context = block.GetMyMutableContextFromRoot(context)
            signals = _evaluated(block, context) if block.order else None
            block.set_theta(block_context, self.theta[path])
            if signals is not None:
                _settle(block, block_context, *signals, path, 0)

    def report(self) -> str:
        """A table per goal: required, achieved, where it is active, met."""
        lines = [f"{'goal':<34}{'point':>6}{'required':>13}{'achieved':>13}  where"]
        if self.period is not None:
            lines.insert(0, f"sampled every {self.period:g} s: discrete-time checks of the "
                            "ZOH model with every input held (the goals' sources too); "
                            "'continuous input': the sample-instant peak for a continuous "
                            "source, on a grid")
        for c in self.checks:
            required = "minimized" if c.required is None else f"{c.required:.6g}"
            where = f"{c.where:.4g}" if isinstance(c.where, complex) else f"{c.where:.4g} rad/s"
            mark = "" if c.met else "  NOT MET"
            if c.margins is not None:
                where += (f"; opened: {c.margins['gain_margin_db']:.4g} dB, "
                          f"{c.margins['phase_margin_deg']:.4g} deg")
            if c.continuous_input_peak is not None:
                where += (f"; continuous input {c.continuous_input_peak:.6g} at "
                          f"{c.continuous_input_frequency:.4g} rad/s")
            lines.append(f"{c.goal:<34}{c.operating_point:>6}{required:>13}"
                         f"{c.achieved:>13.6g}  {where}{mark}")
        return "\n".join(lines)

    def as_dict(self) -> dict:
        """JSON-ready (strict: no NaN or infinity)."""
        return {"gains": {k: v.tolist() for k, v in self.gains.items()},
                "theta": {k: v.tolist() for k, v in self.theta.items()},
                "design_value": _finite(self.design.verified_value),
                "certified": bool(self.design.certified),
                "operating_values": jsonable(list(self.operating_values)),
                "period": self.period,
                "checks": [c.as_dict() for c in self.checks]}


def _check_goals(goals) -> tuple[list[GainGoal], list[Goal]]:
    goals = list(goals)
    if not goals or not all(isinstance(g, Goal) for g in goals):
        raise TypeError("goals must be a non-empty sequence of GainGoal / DecayGoal / "
                        "DampingGoal / PassivityGoal; got "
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
    return gains, [g for g in goals if isinstance(g, DecayGoal | DampingGoal | PassivityGoal)]


def tune(diagram: Diagram, blocks, goals, *, operating_points=None, at=None, starts: int = 4,
         seed: int = 0, workers: int | None = None, executor=None) -> TuningResult:
    """Tune the blocks ``blocks`` of ``diagram`` for ``goals`` at every operating point.

    Parameters
    ----------
    diagram : Diagram
        The user's built diagram (double), AutoDiffXd-convertible, continuous-time but for
        the tuned blocks.
    blocks : sequence of str
        Names (or paths) of its :class:`~hinfblocks.blocks.tunable.TunableGain` and
        :class:`~hinfblocks.blocks.tunable.TunableController` blocks: all continuous, or all
        sampled with one period T (``period=T``; :mod:`~.sampled`: the design on the scaled
        bilinear map of the ZOH model, discrete-time checks; every goal kind, with the
        sampled meanings of damping, passivity and margins stated there). **A
        sampled design holds every input of the diagram's continuous part, the goals'
        sources too**: its peaks are those of disturbances and references that are
        themselves zero-order-hold signals of the same rate (the convention of
        ``hinfblocks sea design --rate``). For a continuous source each gain check also
        gives the sample-instant peak, :attr:`GoalCheck.continuous_input_peak` (on a grid;
        on the SEA at 200 Hz 0.0208 against the held 0.0185); it is reported, not
        designed for.
    goals : sequence of GainGoal, DecayGoal, DampingGoal and PassivityGoal
        Exactly one soft :class:`~.goals.GainGoal` (minimized); the others hard.
    operating_points : sequence of Context, or of values with ``at``, optional
        Equilibria of the diagram (state, parameters, fixed inputs) where the goals must
        hold with one gain set; default its default context. Each gets the tuned values.
        The blocks' values in the first one are the first start.
    at : callable, optional
        ``at(diagram, value) -> Context``: builds the operating point of each value of
        ``operating_points`` (a plant parameter or scheduling value, e.g. the arm's
        r = cos(θ₂ − θ₁) at rest; the contexts are in :attr:`TuningResult.contexts`).
    starts, seed, workers, executor
        As in :func:`~hinfblocks.synthesis.structured.structured_synthesis`.

    Raises
    ------
    TypeError
        A diagram that is not a built Diagram, goals or operating points of the wrong kind, an
        ``at`` that is not callable or does not return a Context.
    ValueError
        A block or point that is not in the diagram, an operating point where it cannot be
        linearized (not an equilibrium, a saturated block, ``at`` failing on a value);
        sampled blocks with mixed rates (or sampled and continuous ones), a band reaching
        their Nyquist frequency, a margin goal on a sampled loop with a feedthrough into a
        sampled block (:mod:`~.sampled`); a goal whose channel is zero for every gain.
    SynthesisError
        No gain meets the hard goals (the message names them and the best values found).
    VerificationError
        The re-linearized tuned diagram misses a goal or disagrees with the design (sampled
        blocks: verified with the discrete law the blocks themselves run; a missed decay
        disk or damping cone says why the retries stopped: no half-plane or cone reaches the
        pole, no tighter one, or :data:`~.sampled.DISK_RETRIES` used up).
    """
    with single_threaded_blas():  # the linearizations, the design and every check
        return _tune(diagram, blocks, goals, operating_points, at,
                     dict(starts=starts, seed=seed, workers=workers, executor=executor))


def _tune(diagram, blocks, goals, operating_points, at, options: dict) -> TuningResult:
    """:func:`tune`'s work, under the engine's BLAS limit."""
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
    period = sample_period(dict(resolved))
    contexts, values = _operating_contexts(diagram, operating_points, at)
    ports = [g for g in decay_goals if isinstance(g, PassivityGoal)]
    sources = _unique([resolve_point(diagram, g.source, True) for g in gain_goals + ports])
    targets = _unique([resolve_point(diagram, g.target, False) for g in gain_goals + ports])
    ad = autodiff_copy(diagram)
    plants = [linearize_between(diagram, c, sources, targets, paths, ad) for c in contexts]
    _check_goal_paths(plants, gain_goals + ports)
    operating = [operating_context(diagram, c) for c in contexts]
    _check_static_inputs(resolved, operating)
    initial = np.concatenate([b.theta(b.GetMyContextFromRoot(contexts[0]))
                              for _, b in resolved])
    blocks = [b for _, b in resolved]
    if period is None:
        problems, constraints, structure = design_problems(plants, blocks, gain_goals,
                                                            decay_goals)
        design = _synthesize(problems, structure, constraints, initial, options, paths,
                             gain_goals + decay_goals)
        theta = _split(design.theta, blocks, paths)
        _write(contexts, operating, resolved, theta)
        checks, note = tuple(check for k, c in enumerate(contexts) for check in
                             _verify(diagram, ad, c, k, sources, targets, gain_goals,
                                     decay_goals, plants[k])), ""
    else:
        design, theta, checks, note = _tune_sampled(
            (diagram, ad, contexts, operating, resolved), plants, (sources, targets),
            gain_goals, decay_goals, period, initial, options)
    _check_agreement(checks, design, note)
    gains = {path: block.structure.omega(theta[path]) for path, block in resolved}
    return TuningResult(gains, theta, design, checks, dict(resolved), tuple(contexts), values,
                        period)


def _tune_sampled(setting, plants, points, gain_goals, decay_goals, period: float, initial,
                  options):
    """``(design, theta, checks, note)`` of blocks sampled every ``period`` s: designs on the
    mapped plants (built once), verified on the discrete loop, again with a tightened decay
    half-plane while a disk is missed at poles one reaches (:func:`_tightened`) and with a
    tightened cone while a damping goal is (:func:`_tightened_damping`), at most
    :data:`~.sampled.DISK_RETRIES` times; ``note`` says why the retries stopped if a goal
    is still missed (empty otherwise). ``setting``: the diagram, its AutoDiff copy, the
    contexts, their operating points and the resolved blocks."""
    diagram, ad, contexts, operating, resolved = setting
    blocks, paths = [b for _, b in resolved], [path for path, _ in resolved]
    check_sampled_margins(plants, gain_goals)
    structure = mapped_structure(blocks, period)
    mapped = mapped_plants(plants, gain_goals, period,
                            [g for g in decay_goals if isinstance(g, PassivityGoal)])
    abscissa = ratio = None
    for attempt in range(DISK_RETRIES + 1):
        problem, seen = sampled_problem(mapped, len(plants), gain_goals, decay_goals, period,
                                         structure, abscissa)
        design = _synthesize([problem], seen, [], initial, options, paths,
                             gain_goals + decay_goals, ratio)
        theta = _split(design.theta, blocks, paths)
        _write(contexts, operating, resolved, theta)
        checks = tuple(check for k, c in enumerate(contexts) for check in
                       _verify_sampled(diagram, ad, c, k, points, resolved, gain_goals,
                                       decay_goals, period))
        proposal, note = _tightened(checks, period, abscissa)
        sharper, why = _tightened_damping(checks, ratio)
        note = "; ".join(text for text in (note, why) if text)
        if proposal is None and sharper is None:
            break
        if attempt == DISK_RETRIES:  # and why the other one stopped, if it did
            note = "; ".join(text for text in (
                _retries_used_up(abscissa, proposal, ratio, sharper), note) if text)
            break
        abscissa = abscissa if proposal is None else proposal
        ratio = ratio if sharper is None else sharper
        initial = design.theta
    return design, theta, checks, note


def _retries_used_up(abscissa, proposal, ratio, sharper) -> str:
    """Why :func:`_tune_sampled` stopped after :data:`~.sampled.DISK_RETRIES` retries: the
    last and the next decay half-plane (``abscissa``, ``proposal``) and damping cone
    (``ratio``, ``sharper``) where one was still to be tightened."""
    notes = []
    if proposal is not None:
        last = "the disk's tangent one" if abscissa is None else f"Re s <= -{abscissa:.6g} 1/s"
        notes.append(f"the disk is still missed after {DISK_RETRIES} retries (DISK_RETRIES; "
                     f"the last half-plane {last}, the next would be Re s <= "
                     f"-{proposal:.6g} 1/s)")
    if sharper is not None:
        last = "the goal's own ratio" if ratio is None else f"{ratio:.6g}"
        notes.append(f"the damping is still missed after {DISK_RETRIES} retries "
                     f"(DISK_RETRIES; the last cone on the bilinear map had {last}, the "
                     f"next would have {sharper:.6g})")
    return "; ".join(notes)


def _synthesize(problems, structure, constraints, initial, options, paths,
                goals, damping: float | None = None) -> StructuredDesign:
    """The structured engine's design (``options``: its starts, seed, workers, executor), or
    its SynthesisError naming the blocks and the goals. ``damping``: the engine's damping
    ratio (default the largest :class:`~.goals.DampingGoal`'s; a sampled loop's tightened
    cone: :func:`_tightened_damping`)."""
    if damping is None:
        damping = max((g.ratio for g in goals if isinstance(g, DampingGoal)), default=0.0)
    try:
        return structured_synthesis(problems, structure, initial=initial, damping=damping,
                                    constraints=constraints, **options)
    except SynthesisError as error:
        raise SynthesisError(f"tuning {paths} for the goals {[g.name for g in goals]} (hard: "
                             f"{[g.name for g in goals if g.hard]}): {error}") from None


def _write(contexts, operating, resolved, theta) -> None:
    """θ into every operating point's context, each block's own states where it keeps its
    output (``operating``: the points before θ changed)."""
    for k, (c, before) in enumerate(zip(contexts, operating, strict=True)):
        for path, block in resolved:
            y0, u0 = block_io(block, before)  # the operating point before θ changes
            block.set_theta(block.GetMyMutableContextFromRoot(c), theta[path])
            _settle(block, block.GetMyMutableContextFromRoot(c), y0, u0, path, k)


def _tightened(checks, period: float, current: float | None) -> tuple[float | None, str]:
    """``(abscissa, note)``: the next design's decay half-plane abscissa (1/s) when sampled
    decay checks missed their disks at movable poles a tighter half-plane reaches (the
    largest :func:`~.sampled.tightened_abscissa` over every movable pole outside its disk, at
    least the last one), else ``None`` with the reason as ``note`` (empty when every disk is
    met): a pole at :math:`|\\arg z| \\ge \\pi/2` no half-plane reaches, or a proposal no
    tighter than the last (:data:`TIGHTENING_RTOL`)."""
    needed = []
    for c in checks:
        if c.kind != "decay" or c.met or c.movable_poles is None:
            continue
        radius = np.exp(-c.required * period)
        for pole in c.movable_poles:
            if abs(pole) <= radius:
                continue
            sigma = tightened_abscissa(pole, c.required, period)
            if sigma is None:
                return None, (f"no tighter half-plane reaches the pole z = {complex(pole):.6g} "
                              f"(|arg z| = {abs(np.angle(pole)):.4g} >= pi/2), so the "
                              "retries stopped")
            needed.append(max(sigma, disk_decay_abscissa(c.required, period)))
    return _tighter(needed, current, lambda: f"the half-plane Re s <= -{current:.6g} 1/s")


def _tightened_damping(checks, current: float | None) -> tuple[float | None, str]:
    """``(ratio, note)``: the next design's damping ratio on the bilinear map when sampled
    damping checks missed their goal at movable poles a tighter cone reaches (the largest
    :func:`~.sampled.tightened_damping` over every movable pole below the goal's ratio, at
    least the last ratio), else ``None`` with the reason as ``note`` (empty when every
    damping goal is met): a pole on the negative real axis no cone reaches, or a proposal no
    tighter than the last (:data:`TIGHTENING_RTOL`)."""
    needed = []
    for c in checks:
        if c.kind != "damping" or c.met or c.movable_poles is None:
            continue
        zeta = sampled_damping(c.movable_poles)
        for pole in c.movable_poles[zeta < c.required - DAMPING_ATOL]:
            sharper = tightened_damping(pole, c.required)
            if sharper is None:
                return None, (f"no cone on the bilinear map reaches the pole z = "
                              f"{complex(pole):.6g} (on the negative real axis, arg z = pi: "
                              "its image is real, inside every cone), so the retries stopped")
            needed.append(max(sharper, c.required))
    return _tighter(needed, current,
                    lambda: f"the cone of damping {current:.6g} on the bilinear map")


def _tighter(needed, current: float | None, last) -> tuple[float | None, str]:
    """``(proposal, note)`` of :func:`_tightened` and :func:`_tightened_damping`: the largest
    of the levels ``needed`` and the ``current`` one, or ``None`` with the reason when
    nothing is needed (no reason) or the proposal is no tighter than ``current``
    (:data:`TIGHTENING_RTOL`; ``last()`` names the current level in that reason)."""
    if not needed:
        return None, ""
    proposal = max(max(needed), current or 0.0)
    if current is not None and proposal <= current * (1 + TIGHTENING_RTOL):
        return None, (f"{last()} already passes through the missed poles' angles and cannot "
                      "be tightened further, so the retries stopped")
    return proposal, ""


def _operating_contexts(diagram: Diagram, operating_points, at) -> tuple[list, tuple]:
    """The operating points' contexts, and the values ``at`` built them from."""
    if at is None:
        if operating_points is None:
            return [diagram.CreateDefaultContext()], ()
        contexts = list(operating_points)
        kinds = [type(c).__name__ for c in contexts if not isinstance(c, Context)]
        if not contexts or kinds:
            raise TypeError(f"operating_points must be a non-empty sequence of Contexts of the "
                            f"diagram (or values, with at=); got {kinds or 'none'}")
        return contexts, ()
    if not callable(at):
        raise TypeError(f"at must be a callable (diagram, value) -> Context; got "
                        f"{type(at).__name__}")
    values = () if operating_points is None else tuple(operating_points)
    if not values:
        raise ValueError("at= builds each operating point from a value of operating_points; "
                         "give at least one value")
    contexts = []
    for value in values:
        try:
            context = at(diagram, value)
        except Exception as error:  # the caller's function: its failure names the value
            raise ValueError(f"at(diagram, {value!r}) failed: {error}") from error
        if not isinstance(context, Context):
            raise TypeError(f"at(diagram, {value!r}) must return a Context of the diagram; got "
                            f"{type(context).__name__}")
        contexts.append(context)
    return contexts, values


def _evaluated(block, root_context):
    """:func:`~.linearize.block_io`, or None where an input is not connected or fixed (a
    context of a diagram whose exported inputs are free)."""
    try:
        return block_io(block, root_context)
    except RuntimeError:
        return None


def _check_goal_paths(plants, goals) -> None:
    """A ValueError for a goal whose channel is zero whatever the tuned blocks do, at every
    operating point: no path from its source to its target, neither directly nor through the
    tuned blocks (:math:`P_{zw} \\equiv 0` and :math:`P_{zu} \\equiv 0` or
    :math:`P_{yw} \\equiv 0`; a connection the user left out, e.g. an analysis point whose
    output drives nothing)."""
    for goal in goals:
        w, z = injection_name(goal.source), measurement_name(goal.target)
        if all(_zero(p, w, z) and (_zero(p, CONTROL, z) or _zero(p, w, MEASUREMENT))
               for p in plants):
            raise ValueError(f"the goal {goal.name!r} asks for a channel the diagram does not "
                             f"have: nothing injected at {goal.source!r} reaches "
                             f"{goal.target!r}, directly or through the tuned blocks (check "
                             "the connections of the points)")


def _zero(plant: GeneralizedPlant, source: str, target: str) -> bool:
    """Whether the transfer function from group ``source`` to ``target`` is identically zero
    (no feedthrough, no controllable and observable state:
    :func:`~hinfblocks.synthesis.systems.fixed_modes.movable_part`)."""
    A, B, C, D = plant.A, plant.B(source), plant.C(target), plant.D(target, source)
    return not np.any(D) and movable_part(A, B, C)[0].n_states == 0


def _check_static_inputs(resolved, operating) -> None:
    """A tuned static block must see a zero input at every operating point (``operating``:
    their :func:`~.linearize.operating_context`): ``K y_0`` with a new ``K`` would move the
    point (checked before the synthesis)."""
    for k, c in enumerate(operating):
        for path, block in resolved:
            _check_inside_limit(block, c, path, k)
            if block.order == 0:
                y0, _ = block_io(block, c)
                if np.any(np.abs(y0) > SETTLE_RTOL * max(1.0, np.abs(y0).max())):
                    raise ValueError(f"the tuned gain {path!r} sees the input {y0.tolist()} at "
                                     f"operating point {k}: a new gain would move the point; "
                                     "linearize where its input is zero, or tune a controller "
                                     "with an integrator")


def _check_inside_limit(block, root_context, path: str, index: int) -> None:
    """A saturating block (a PID with ``limit``) must be strictly inside its limit at the
    operating point: at the limit the linearization is the plain law's while the block holds
    its output (Drake's min/max pass the derivative on at a tie)."""
    limit = getattr(block, "limit", None)
    if limit is None:
        return
    _, u0 = block_io(block, root_context)
    if np.any(np.abs(u0) >= limit * (1 - LIMIT_RTOL)):
        raise ValueError(f"the tuned {path!r} is at its limit {limit.tolist()} at operating "
                         f"point {index} (output {u0.tolist()}): a saturated block does not "
                         "linearize to its law; choose an operating point inside the limit")


def _settle(block, block_context, y0, u0, path: str, index: int) -> None:
    """Put a tuned block's own states where it outputs ``u0`` at rest for the input ``y0``,
    so that the operating point stays an equilibrium; a ValueError if no state does.

    :math:`C_K x_K = u_0 - D_K y_0` and :math:`A_K x_K = -B_K y_0` (least squares; a static
    gain must give :math:`K y_0 = u_0` itself). A sampled block's rest is
    :math:`(A_K - I) x_K = -B_K y_0`, and its held output is set to :math:`u_0` too.
    """
    sampled = getattr(block, "period", None) is not None
    K = discrete_controller(block.structure, block.theta(block_context),
                            block.period if sampled else None)
    A = K.A - np.eye(K.n_states) if sampled else K.A
    lhs = np.vstack([K.C, A]) if K.n_states else np.zeros((K.n_outputs, 0))
    rhs = np.concatenate([u0 - K.D @ y0, -K.B @ y0]) if K.n_states else u0 - K.D @ y0
    x = np.linalg.lstsq(lhs, rhs, rcond=None)[0] if K.n_states else np.zeros(0)
    residual = np.abs(lhs @ x - rhs).max(initial=0.0)
    if residual > SETTLE_RTOL * max(1.0, np.abs(u0).max(initial=0.0), np.abs(y0).max(initial=0.0)):
        raise ValueError(f"the tuned {path!r} moves operating point {index}: no state of it "
                         f"outputs {u0.tolist()} at rest for the input {y0.tolist()} "
                         f"(residual {residual:.3g}); linearize where its output is zero, or "
                         "give it an integrator")
    if sampled:
        block_context.get_mutable_discrete_state(block._held_index).SetFromVector(u0)
        if K.n_states:
            block_context.get_mutable_discrete_state(block._state_index).SetFromVector(x)
    elif K.n_states:
        block_context.SetContinuousState(x)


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
            plant) -> list[GoalCheck]:
    """Every goal on the tuned diagram linearized again at ``context`` (nothing cut)."""
    closed = linearize_between(diagram, context, sources, targets, (), ad)
    checks = []
    for goal in gain_goals:
        system = closed.subsystem([measurement_name(goal.target)], [injection_name(goal.source)])
        if goal.weight is not None:
            system = series(system, goal.weight)
        if not system.is_stable():
            checks.append(GoalCheck(goal.name, "gain", goal.hard, index, goal.bound, np.inf,
                                    np.nan, False, system, goal.band))
            continue
        peak = peak_gain(system, goal.band)
        met = goal.bound is None or peak.upper <= goal.bound * (1 + BOUND_RTOL)
        margins = margins_at_point(diagram, ad, context, sources, goal)
        met = met and margins_met(margins, goal)
        checks.append(GoalCheck(goal.name, "gain", goal.hard, index, goal.bound, peak.upper,
                                peak.frequency, met, system, goal.band, margins=margins))
    for goal in decay_goals:
        if isinstance(goal, DampingGoal):
            checks.append(_damping_check(goal, index, closed.A, _movable_poles(closed.A, plant)))
            continue
        if isinstance(goal, PassivityGoal):
            checks.append(_passivity_check(goal, index, closed))
            continue
        pole = _slowest_movable(closed.A, plant)
        achieved = -pole.real
        met = achieved > 0 and achieved >= goal.rate * (1 - DECAY_RTOL) - DECAY_SLACK
        checks.append(GoalCheck(goal.name, "decay", True, index, goal.rate, achieved,
                                complex(pole), met,
                                poles=np.linalg.eigvals(closed.A) if closed.A.size else None))
    return checks


def _verify_sampled(diagram, ad, context, index, points, resolved, gain_goals, decay_goals,
                    period: float) -> list[GoalCheck]:
    r"""Every goal on the discrete closed loop of the tuned diagram sampled every ``period``
    s: its continuous part linearized again at ``context`` (the sampled blocks cut), with
    the goals' weights, behind the hold (:func:`~.sampled.sampled_closed_loop`, every input
    held, a ``u -> y`` feedthrough one sample late), closed with the discrete controllers the
    blocks themselves implement in ``context`` (:func:`~.sampled.block_discrete_law`). Gain
    goals: the discrete peak on the unit circle over the band
    (:func:`~hinfblocks.synthesis.systems.norms.peak_gain` of the ``dt = T`` channel, after
    the spectral radius is below :math:`1 - 10^{-9}`), and the sample-instant peak for a
    continuous source beside it (:func:`~.sampled.continuous_input_peak`), a margin goal's
    margins of the discrete loop opened at its point (:func:`~.margins.sampled_margins`); decay,
    damping and passivity goals: :func:`_sampled_pole_check`."""
    sources, targets = points
    paths = [path for path, _ in resolved]
    cut = linearize_between(diagram, context, sources, targets, paths, ad)
    gain = _side_by_side([block_discrete_law(b, context) for _, b in resolved], period)
    weighted = goal_plant(cut, gain_goals)
    closed = sampled_closed_loop(weighted, gain, period, MEASUREMENT, CONTROL)
    stable = closed.system.is_stable()
    checks = []
    for k, goal in enumerate(gain_goals):
        system = closed.subsystem([goal_output(k)], [injection_name(goal.source)])
        peak = peak_gain(system, goal.band) if stable else None
        achieved = np.inf if peak is None else peak.upper
        met = stable and (goal.bound is None or achieved <= goal.bound * (1 + BOUND_RTOL))
        margins = sampled_margins(cut, gain, period, sources, goal) if stable else None
        met = met and margins_met(margins, goal)
        continuous = continuous_input_peak(
            weighted, gain, period, MEASUREMENT, CONTROL, injection_name(goal.source),
            goal_output(k), goal.band, also=(peak.frequency,)) if stable else (np.inf, np.nan)
        checks.append(GoalCheck(goal.name, "gain", goal.hard, index, goal.bound, achieved,
                                np.nan if peak is None else peak.frequency, met, system,
                                goal.band, margins=margins, sample_time=period,
                                continuous_input_peak=continuous[0],
                                continuous_input_frequency=continuous[1]))
    loop = sampled_closed_loop(cut, gain, period, MEASUREMENT, CONTROL)
    movable = _movable_poles(loop.A, zoh_delayed_plant(cut, period, MEASUREMENT, CONTROL)) \
        if decay_goals else []
    return checks + [_sampled_pole_check(goal, index, loop, movable, period, stable)
                     for goal in decay_goals]


def _sampled_pole_check(goal, index: int, loop: GeneralizedPlant, movable, period: float,
                        stable: bool) -> GoalCheck:
    r"""A decay, damping or passivity goal on the discrete closed loop ``loop`` (``movable``:
    its poles without the fixed modes; ``stable``: the weighted loop's verdict): the movable
    poles in the disk :math:`|z| \le e^{-\alpha T}`, their damping read on
    :math:`\ln(z)/T` (:func:`_damping_check`), or the discrete port's scattering on the unit
    circle (:func:`_passivity_check`)."""
    if isinstance(goal, PassivityGoal):
        return _passivity_check(goal, index, loop)
    if isinstance(goal, DampingGoal):
        return _damping_check(goal, index, loop.A, movable, period, stable)
    achieved = sampled_decay_rate(movable, period)
    pole = complex(max(movable, key=abs)) if movable else complex(0.0)
    met = stable and achieved >= goal.rate * (1 - DECAY_RTOL) - DECAY_SLACK
    return GoalCheck(goal.name, "decay", True, index, goal.rate, achieved, pole, met,
                     poles=np.linalg.eigvals(loop.A) if loop.A.size else None,
                     sample_time=period, movable_poles=np.array(movable, complex))


def _side_by_side(controllers, period: float) -> StateSpace:
    """Discrete controllers block-diagonally (inputs, outputs and states stacked in order),
    ``dt = period``."""
    def diagonal(name):
        return scipy.linalg.block_diag(*[getattr(K, name) for K in controllers])

    return StateSpace(diagonal("A"), diagonal("B"), diagonal("C"), diagonal("D"), dt=period)


def _fixed_modes(plant: GeneralizedPlant) -> np.ndarray:
    """The cut plant's modes no tuned block moves: uncontrollable from ``u`` or unobservable
    at ``y`` (PBH tests; the goals' weights are not in this plant)."""
    loop = StateSpace(plant.A, plant.B(CONTROL), plant.C(MEASUREMENT),
                      np.zeros((plant.size(MEASUREMENT), plant.size(CONTROL))))
    dual = StateSpace(loop.A.T, loop.C.T, loop.B.T, loop.D.T)
    return np.concatenate([uncontrollable_poles(loop), uncontrollable_poles(dual)])


def _passivity_check(goal: PassivityGoal, index: int, closed: GeneralizedPlant) -> GoalCheck:
    """The scattering of the port plus its shortage δ on the re-linearized tuned diagram:
    :math:`T + T^H \\succeq -2\\delta I` when the port and that scattering are stable and its
    peak is at most 1 (a sampled loop's discrete port, ``dt`` kept: on the unit circle)."""
    port = closed.subsystem([measurement_name(goal.target)], [injection_name(goal.source)])
    shifted = StateSpace(port.A, port.B, port.C, port.D + goal.shortage * np.eye(port.n_inputs),
                         port.dt)
    wave = scattering(shifted, goal.reference)
    if not (port.is_stable() and wave.is_stable()):
        return GoalCheck(goal.name, "passivity", True, index, 1.0, np.inf, np.nan, False, wave,
                         (0.0, np.inf), sample_time=port.dt)
    peak = peak_gain(wave, (0.0, np.inf))
    return GoalCheck(goal.name, "passivity", True, index, 1.0, peak.upper, peak.frequency,
                     peak.upper <= 1.0 + BOUND_RTOL, wave, (0.0, np.inf), sample_time=port.dt)


def _damping_check(goal: DampingGoal, index: int, A: np.ndarray, movable,
                   period: float | None = None, stable: bool = True) -> GoalCheck:
    """The least damped closed-loop pole the tuned blocks move (``movable``, of the closed
    loop ``A``), against the goal's ratio; for a loop sampled every ``period`` s its poles
    :math:`z` read as :math:`\\ln(z)/T` (:func:`~.sampled.sampled_damping`), and the loop
    must be ``stable``."""
    movable = np.array(movable, complex)
    if period is None:
        modulus = np.abs(movable)
        zeta = np.divide(-movable.real, modulus, out=np.zeros(movable.size), where=modulus > 0)
    else:
        zeta = sampled_damping(movable)
    k = int(np.argmin(zeta)) if zeta.size else None
    achieved, where = (1.0, complex(np.nan)) if k is None else (float(zeta[k]), movable[k])
    return GoalCheck(goal.name, "damping", True, index, goal.ratio, achieved, complex(where),
                     stable and achieved >= goal.ratio - DAMPING_ATOL,
                     poles=np.linalg.eigvals(A) if A.size else None, sample_time=period,
                     movable_poles=movable if period is not None else None)


def _movable_poles(A: np.ndarray, plant: GeneralizedPlant) -> list:
    """The closed-loop eigenvalues without the cut plant's fixed modes."""
    poles = list(np.linalg.eigvals(A)) if A.size else []
    fixed = _fixed_modes(plant)
    for mode in fixed:
        if not poles:
            break
        k = int(np.argmin([abs(p - mode) for p in poles]))
        if abs(poles[k] - mode) <= FIXED_MODE_RTOL * max(abs(mode), 1.0) + 1e-9:
            poles.pop(k)
    return poles


def _slowest_movable(A: np.ndarray, plant: GeneralizedPlant) -> complex:
    """The rightmost closed-loop eigenvalue that is not a fixed mode of the cut plant."""
    poles = _movable_poles(A, plant)
    if not poles:
        return complex(-np.inf)
    return complex(max(poles, key=lambda p: p.real))


def _missed(check: GoalCheck) -> str:
    """What a missed check asked and got (the opened loop's margins for a margin goal)."""
    text = (f"{check.goal} at operating point {check.operating_point} (required "
            f"{check.required}, achieved {check.achieved:.6g}")
    if check.kind == "decay" and check.sample_time is not None:
        text += (f"; the slowest movable pole z = {check.where:.6g}, |z| = "
                 f"{abs(check.where):.6g} > e^(-rate T) = "
                 f"{np.exp(-check.required * check.sample_time):.6g}: the engine imposes the "
                 "half-plane Re s <= -(2/T) tanh(rate T/2) on the bilinear map, necessary for "
                 "the disk and exact for positive real poles, tightened at the missed poles' "
                 "angles when |arg z| < pi/2; sample faster, ask a lower rate or extend a gain "
                 "goal's band to Nyquist (band=None)")
    if check.kind == "damping" and check.sample_time is not None:
        text += (f"; the least damped movable pole z = {check.where:.6g} read as ln(z)/T: the "
                 "engine imposes the damping cone on the bilinear map's poles "
                 "(2/T)(z - 1)/(z + 1), necessary for the goal and exact as z -> 1, "
                 "tightened at the missed poles' angles, none on the negative real axis; "
                 "sample faster, ask less damping or extend a gain goal's band to Nyquist "
                 "(band=None)")
    if check.margins is not None:
        text += (f"; the loop opened there: gain margin {check.margins['gain_margin_db']:.4g} "
                 f"dB, phase margin {check.margins['phase_margin_deg']:.4g} deg")
    return text + ")"


def _check_agreement(checks, design: StructuredDesign, note: str = "") -> None:
    """A VerificationError when a check is missed (``note``: why a sampled design's decay
    retries stopped) or the soft goal's peak disagrees with the design's."""
    failed = [c for c in checks if not c.met]
    if failed:
        raise VerificationError("the tuned diagram, linearized again, misses "
                                + "; ".join(_missed(c) for c in failed)
                                + (f"; {note}" if note else ""))
    soft = max(c.achieved for c in checks if not c.hard)
    if abs(soft - design.verified_value) > AGREEMENT_RTOL * max(design.verified_value, 1e-300):
        raise VerificationError(
            f"the tuned diagram, linearized again, has a soft-goal peak {soft:.9g}; the design "
            f"on the cut plant verified {design.verified_value:.9g}")

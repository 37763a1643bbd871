"""The design problems of :func:`~.tuner.tune`: the cut plants with the goals' outputs.

Each gain goal becomes an output ``goal_k`` of the cut plant (its target through its weight:
:func:`goal_plant`), the plant is balanced (:func:`well_scaled`) and stated as a
:class:`~hinfblocks.synthesis.sof.problem.SofProblem` per operating point
(:func:`design_problems`, a cascade's feedthrough moved into the structure:
:func:`without_feedthrough`), a passivity goal as the port terminated by its reference
(:func:`scattering_problem`); for sampled blocks the same plants behind the hold on the scaled
bilinear map, stacked over the operating points (:func:`mapped_plants`,
:func:`sampled_problem`, :func:`mapped_structure`; :mod:`~.sampled`).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ...synthesis.sof.problem import DecayMargin, GainBound, SofProblem
from ...synthesis.structured import BlockDiagonal, LoopFeedthrough, Pid, static_gain
from ...synthesis.structured.sampled import AlgebraicFeedthrough, BilinearController, Repeated
from ...synthesis.systems.bilinear import disk_decay_abscissa, warped_band, zoh_bilinear_plant
from ...synthesis.systems.frequency_range import FrequencyRange
from ...synthesis.systems.lti import StateSpace, balanced_coordinates
from ...synthesis.systems.plant import GeneralizedPlant, terminate_port
from .goals import DecayGoal, GainGoal, PassivityGoal, band_range
from .linearize import CONTROL, MEASUREMENT, injection_name, measurement_name
from .points import is_gain
from .sampled import copy_name, stacked_plant

__all__ = ["block_structure", "design_problems", "goal_output", "goal_plant", "mapped_plants",
           "mapped_port", "mapped_structure", "port_plant", "sampled_problem",
           "scattering_problem", "sof_problem", "well_scaled", "without_feedthrough"]

def goal_output(k: int) -> str:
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


def goal_plant(plant: GeneralizedPlant, goals) -> GeneralizedPlant:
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
    outputs = [(goal_output(k), W.n_outputs) for k, (W, _, _) in enumerate(weights)]
    return GeneralizedPlant(system, plant.inputs, outputs + [(MEASUREMENT, C_y.shape[0])])


def well_scaled(plant: GeneralizedPlant) -> GeneralizedPlant:
    """``plant`` in balanced coordinates where its Gramians are positive definite (stable;
    a non-minimal plant may pass, with a worse-conditioned transformation), else with
    :math:`A` balanced by a diagonal scaling (:func:`scipy.linalg.matrix_balance`).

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


def sof_problem(plant: GeneralizedPlant, goals, decay) -> SofProblem:
    augmented = goal_plant(well_scaled(plant), goals)
    bounds = [GainBound(goal_output(k), injection_name(g.source), g.range, g.bound, g.name)
              for k, g in enumerate(goals)]
    rate = max((d.rate for d in decay if isinstance(d, DecayGoal)), default=None)
    return SofProblem(augmented, bounds[0], tuple(bounds[1:]),
                      DecayMargin(rate) if rate is not None else DecayMargin(),
                      MEASUREMENT, CONTROL)


def mapped_plants(plants, goals, period: float, ports=()) -> GeneralizedPlant:
    r"""The cut plants with the goals' weights behind the hold (every input held; a
    feedthrough from ``u`` to ``y`` read one sample late, :math:`y_k = C_y x_k + D_{yw} w_k +
    D_{yu} u_{k-1}`, as the blocks' updates read it:
    :func:`~hinfblocks.synthesis.systems.bilinear.zoh_delayed_plant`), mapped by
    :math:`s = (2/T)(z - 1)/(z + 1)`, balanced, and stacked over the operating points
    (:func:`~.sampled.stacked_plant`): the plant of every design of :func:`~.tuner.tune`'s retries.
    Each passivity goal of ``ports`` adds one more copy per operating point after them, its
    port terminated on the map (:func:`mapped_port`)."""
    copies = [well_scaled(zoh_bilinear_plant(goal_plant(p, goals), period,
                                             delayed=(MEASUREMENT, CONTROL))) for p in plants]
    copies += [mapped_port(p, goal, period) for goal in ports for p in plants]
    return stacked_plant(copies, (CONTROL, MEASUREMENT))


def mapped_port(plant: GeneralizedPlant, goal: PassivityGoal, period: float
                 ) -> GeneralizedPlant:
    r"""The cut plant's port plus its shortage (:func:`port_plant`) behind the hold (the
    port's source held too), mapped by :math:`s = (2/T)(z - 1)/(z + 1)` and terminated by
    its reference: the mapped loop on that copy is the scattering of the discrete port,
    :math:`S_c(s) = S_d(z(s))`, whose peak over the imaginary axis is :math:`S_d`'s over the
    unit circle (:mod:`~.sampled`). Its ``u -> y`` feedthrough (the loaded loop's
    :math:`P_d(-1)`) is its own, moved into the structure with the others'."""
    mapped = zoh_bilinear_plant(port_plant(plant, goal), period,
                                delayed=(MEASUREMENT, CONTROL))
    return well_scaled(terminate_port(mapped, injection_name(goal.source),
                                      measurement_name(goal.target), goal.reference))


def sampled_problem(mapped: GeneralizedPlant, copies: int, goals, decay, period: float,
                     structure, abscissa=None):
    r"""``(problem, structure)`` of a loop sampled every ``period`` s (:mod:`~.sampled`) on
    ``mapped`` (:func:`mapped_plants` of ``copies`` operating points, one copy of the gain
    per point: :class:`~hinfblocks.synthesis.structured.sampled.Repeated`): its feedthrough
    :math:`P_d(-1)` from ``u`` to ``y`` moved into the structure
    (:class:`~hinfblocks.synthesis.structured.sampled.AlgebraicFeedthrough`), the bands
    warped (:math:`\nu = (2/T)\tan(\omega T/2)`) and a decay rate α imposed as
    :math:`\mathrm{Re}\,s \le -(2/T)\tanh(\alpha T/2)` (or ``-abscissa``, a tighter one
    after a missed disk: :func:`~.tuner._tightened`). The passivity goals among ``decay`` bound the
    scattering on their copies (:func:`mapped_plants`) by 1, hard."""
    N = copies
    ports = [d for d in decay if isinstance(d, PassivityGoal)]
    total = N * (1 + len(ports))
    system = mapped.system
    D = system.D.copy()
    rows, columns = mapped.output_slice(MEASUREMENT), mapped.input_slice(CONTROL)
    seen = AlgebraicFeedthrough(Repeated(structure, total) if total > 1 else structure,
                                D[rows, columns])
    D[rows, columns] = 0.0
    stripped = GeneralizedPlant(StateSpace(system.A, system.B, system.C, D), mapped.inputs,
                                mapped.outputs)
    bounds = [GainBound(tuple(copy_name(goal_output(k), i, total) for i in range(N)),
                        tuple(copy_name(injection_name(g.source), i, total) for i in range(N)),
                        band_range(warped_band(g.band, period)), g.bound, g.name)
              for k, g in enumerate(goals)]
    bounds += [GainBound(tuple(copy_name(measurement_name(g.target), N * (1 + j) + i, total)
                               for i in range(N)),
                         tuple(copy_name(injection_name(g.source), N * (1 + j) + i, total)
                               for i in range(N)), FrequencyRange.full(), 1.0, g.name)
               for j, g in enumerate(ports)]
    rate = max((d.rate for d in decay if isinstance(d, DecayGoal)), default=None)
    if rate is None:
        margin = DecayMargin()
    else:
        margin = DecayMargin(max(disk_decay_abscissa(rate, period), abscissa or 0.0))
    return SofProblem(stripped, bounds[0], tuple(bounds[1:]), margin, MEASUREMENT,
                      CONTROL), seen


def block_structure(blocks):
    """The structure of all tuned blocks side by side: one static gain with each block's ties
    when every block is a :class:`~hinfblocks.blocks.tunable.TunableGain` (zero offset, a 0/1
    basis of disjoint entries), else their
    :class:`~hinfblocks.synthesis.structured.BlockDiagonal`."""
    if not all(is_gain(b) for b in blocks):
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


def mapped_structure(blocks, period: float):
    """The tuned blocks' structure as the engine sees it on the scaled bilinear map of their
    loop sampled every ``period`` s: a discrete structure with states through
    :class:`~hinfblocks.synthesis.structured.sampled.BilinearController`; a static gain as
    itself; a :class:`~hinfblocks.synthesis.structured.Pid` as itself (the block runs its
    Tustin discretization, whose image under the map is the continuous PID exactly:
    :func:`~hinfblocks.blocks.tunable.discrete_controller`)."""
    if all(is_gain(b) for b in blocks):
        return block_structure(blocks)
    mapped = tuple(b.structure if not b.order or isinstance(b.structure, Pid) else
                   BilinearController(b.structure, period) for b in blocks)
    return mapped[0] if len(mapped) == 1 else BlockDiagonal(mapped)


def without_feedthrough(plants, structure):
    """The plants without their ``u -> y`` feedthrough and the structure seen through it
    (:class:`~hinfblocks.synthesis.structured.LoopFeedthrough`): a cascade's outer block drives
    the inner one's input directly."""
    D22 = plants[0].D(MEASUREMENT, CONTROL)
    if not any(np.any(p.D(MEASUREMENT, CONTROL)) for p in plants):
        return plants, structure
    for k, plant in enumerate(plants[1:], start=1):
        if not np.allclose(plant.D(MEASUREMENT, CONTROL), D22, rtol=1e-12, atol=1e-12):
            raise ValueError(f"the tuned blocks' outputs reach their inputs through a "
                             f"feedthrough that differs between operating points 0 and {k}")
    try:
        seen = LoopFeedthrough(structure, D22)
    except ValueError:
        raise ValueError("the tuned blocks' outputs feed their own inputs without dynamics "
                         "between (an algebraic loop through them); the tuner needs each "
                         "such path to end in another block (a cascade)") from None
    stripped = []
    for plant in plants:
        system = plant.system
        D = system.D.copy()
        D[plant.output_slice(MEASUREMENT), plant.input_slice(CONTROL)] = 0.0
        stripped.append(GeneralizedPlant(StateSpace(system.A, system.B, system.C, D),
                                         plant.inputs, plant.outputs))
    return stripped, seen


def design_problems(plants, blocks, gain_goals, decay_goals):
    """``(problems, constraints, structure)`` the engine tunes for continuous blocks: on the
    cut plants, a cascade's feedthrough moved into the structure (sampled blocks:
    :func:`~.tuner._tune_sampled`)."""
    structure = block_structure(blocks)
    ports = [g for g in decay_goals if isinstance(g, PassivityGoal)]
    plants, structure = without_feedthrough(plants, structure)
    problems = [sof_problem(p, gain_goals, decay_goals) for p in plants]
    constraints = [scattering_problem(p, g) for p in plants for g in ports]
    return problems, constraints, structure


def scattering_problem(plant: GeneralizedPlant, goal: PassivityGoal) -> SofProblem:
    """The cut plant's port (plus its shortage δ: :math:`D_{zw} + \\delta I`) terminated by its
    reference (:func:`~hinfblocks.synthesis.systems.plant.terminate_port`), with only the
    port and the tuned blocks' signals: the closed loop on the port is its scattering
    (:func:`~.goals.scattering`), at most 1 (hard)."""
    w, z = injection_name(goal.source), measurement_name(goal.target)
    terminated = terminate_port(port_plant(plant, goal), w, z, goal.reference)
    D_yu = plant.D(MEASUREMENT, CONTROL)
    if np.any(np.abs(terminated.D(MEASUREMENT, CONTROL) - D_yu) >
              1e-12 * max(1.0, np.abs(D_yu).max(initial=0.0))):
        raise ValueError(f"goal {goal.name!r}: terminating the port changes the tuned blocks' "
                         "own feedthrough (the port reaches their inputs directly and their "
                         "outputs reach it directly)")
    return SofProblem(well_scaled(terminated), GainBound(z, w, FrequencyRange.full(), 1.0,
                                                         goal.name),
                      decay=DecayMargin(0.0), measured=MEASUREMENT, control=CONTROL)


def port_plant(plant: GeneralizedPlant, goal: PassivityGoal) -> GeneralizedPlant:
    """The cut plant's port plus its shortage δ (:math:`D_{zw} + \\delta I`), with only the
    port and the tuned blocks' signals; a ValueError if the port is not square."""
    w, z = injection_name(goal.source), measurement_name(goal.target)
    if plant.size(w) != plant.size(z):
        raise ValueError(f"goal {goal.name!r}: a port is square; {goal.source!r} injects "
                         f"{plant.size(w)} signals and {goal.target!r} carries {plant.size(z)}")
    D = np.block([[plant.D(z, w) + goal.shortage * np.eye(plant.size(w)), plant.D(z, CONTROL)],
                  [plant.D(MEASUREMENT, w), plant.D(MEASUREMENT, CONTROL)]])
    return GeneralizedPlant(StateSpace(plant.A, plant.B(w, CONTROL), plant.C(z, MEASUREMENT), D),
                            [(w, plant.size(w)), (CONTROL, plant.size(CONTROL))],
                            [(z, plant.size(z)), (MEASUREMENT, plant.size(MEASUREMENT))])

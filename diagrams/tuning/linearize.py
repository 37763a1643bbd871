"""The linearization of a diagram between points, with its tunable blocks cut out.

At an operating point (a Context of the diagram: time, continuous state, parameters, fixed
inputs) the diagram is converted to AutoDiffXd and differentiated with respect to

.. math::

    \\xi = [\\,\\delta x;\\ w_1; \\dots;\\ w_p;\\ u_1; \\dots;\\ u_q\\,],

the continuous state, a signal added at each injection point (an
:class:`~hinfblocks.blocks.tunable.AnalysisPoint`'s hook, or an exported input's value), and
the control of each cut tunable block (its hook :math:`v = u_{i,0} + u_i` with :math:`c = 1`:
its output at the operating point plus :math:`u_i`). The derivatives of :math:`\\dot x`, of
the measured points' signals :math:`z_j` and of the cut blocks' inputs :math:`y_i` give

.. math::

    \\dot{\\delta x} = A\\,\\delta x + B_w w + B_u u, \\qquad
    z = C_z \\delta x + D_{zw} w + D_{zu} u, \\qquad y = C_y \\delta x + D_{yw} w,

a :class:`~hinfblocks.synthesis.systems.plant.GeneralizedPlant` with inputs ``w_<point>`` and
``u``, outputs ``z_<point>`` and ``y``. Without cut blocks (the verification) it is the closed
loop from the injections to the measurements. No diagram is rebuilt and no port exported.
"""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import InitializeAutoDiff
from pydrake.systems.framework import Diagram

from ...synthesis.systems.lti import StateSpace
from ...synthesis.systems.plant import GeneralizedPlant
from ..linearization import EQUILIBRIUM_TOLERANCE, autodiff_jacobian
from .points import Point, system_at

__all__ = ["CONTROL", "MEASUREMENT", "block_io", "injection_name", "linearize_between",
           "loop_at", "measurement_name", "operating_context"]

#: The plant's input group of the cut blocks' controls and output group of their inputs.
CONTROL, MEASUREMENT = "u", "y"


def injection_name(point: str) -> str:
    """The plant's input group of a signal injected at the point called ``point``."""
    return f"w_{point}"


def measurement_name(point: str) -> str:
    """The plant's output group of the signal measured at the point called ``point``."""
    return f"z_{point}"


def autodiff_copy(diagram: Diagram) -> Diagram:
    """``diagram.ToAutoDiffXd()``, or a ValueError naming why it does not convert."""
    try:
        return diagram.ToAutoDiffXd()
    except RuntimeError as error:
        raise ValueError(f"the diagram does not convert to AutoDiffXd, so it cannot be "
                         f"linearized: {error}") from None


def _check_continuous(diagram: Diagram, context, cut=()) -> None:
    """Only the cut blocks may have discrete state (a sampled
    :class:`~hinfblocks.blocks.tunable.TunableGain`'s held output: cut, its output is the
    hook's, and what remains is continuous); any other discrete or abstract state is refused."""
    held = sum(system_at(diagram, path).GetMyContextFromRoot(context)
               .num_discrete_state_groups() for path in cut)
    if context.num_discrete_state_groups() > held or context.num_abstract_states():
        raise ValueError("the tuner linearizes continuous-time diagrams; this one has discrete "
                         "or abstract state (a zero-order hold, or a sampled tunable block "
                         "that is not cut): tune its continuous-time version, or make the "
                         "sampled part a tunable block with period=T among the tuned blocks")


def _fix_inputs(ad: Diagram, diagram: Diagram, operating, ad_context, variables, slices) -> None:
    """Every exported input at its value in ``operating`` (an :func:`operating_context`), plus
    the injected variables of the injection points that are exported inputs."""
    for i in range(diagram.num_input_ports()):
        port = diagram.get_input_port(i)
        value = np.asarray(port.Eval(operating), float).astype(object)
        if port.get_name() in slices:
            value = value + variables[slices[port.get_name()]]
        ad.get_input_port(i).FixValue(ad_context, value)


def _signal(ad: Diagram, ad_context, point: Point):
    if point.kind == "analysis":
        block = system_at(ad, point.path)
        return block.signal_output.Eval(block.GetMyContextFromRoot(ad_context))
    if point.kind in ("output", "input"):
        if point.kind == "input":
            raise ValueError(f"{point.name!r} is an exported input: it injects, it cannot be "
                             "measured (measure the signal it drives instead)")
        return ad.GetOutputPort(point.name).Eval(ad_context)
    owner = system_at(ad, point.path)
    return owner.GetOutputPort(point.port).Eval(owner.GetMyContextFromRoot(ad_context))


def _layout(n: int, injections, cut_sizes) -> tuple[dict, list, int]:
    """Slices of ξ: the injections by point name, the cut controls in order, and its size."""
    slices, start = {}, n
    for point in injections:
        slices[point.name] = slice(start, start + point.size)
        start += point.size
    controls = []
    for size in cut_sizes:
        controls.append(slice(start, start + size))
        start += size
    return slices, controls, start


def linearize_between(diagram: Diagram, context, injections, measurements, cut=(),
                      ad: Diagram | None = None) -> GeneralizedPlant:
    """The generalized plant of the module docstring at the operating point ``context``.

    Parameters
    ----------
    diagram : Diagram (double)
    context : Context of ``diagram``
        The operating point; it must be an equilibrium (:math:`|\\dot x| \\le`
        :data:`~hinfblocks.diagrams.linearization.EQUILIBRIUM_TOLERANCE`).
    injections, measurements : sequence of Point
        Distinct points (:func:`~.points.resolve_point`).
    cut : sequence of str
        Paths of the tunable blocks to cut out (their inputs stacked into ``y``, their
        controls into ``u``).
    ad : Diagram, optional
        ``diagram.ToAutoDiffXd()`` when the caller has it (a conversion per call otherwise).

    The cut blocks' own states (a PID's integrator and filter) are left out: the structure
    realizes them. A cut sampled block's held output (its discrete state) is replaced by the
    hook's control, so a diagram whose only discrete state is that of cut sampled blocks
    linearizes to its continuous part: the plant :math:`P(s)` the sampled blocks see
    (:mod:`~hinfblocks.diagrams.tuning.sampled` discretizes it).

    Raises
    ------
    ValueError
        Discrete state other than the cut blocks', a diagram that does not convert to
        AutoDiffXd, or an operating point that is not an equilibrium. (Feedthrough from the
        cut blocks' outputs to their inputs, a cascade's, stays in the plant's ``D`` from
        ``u`` to ``y``.)
    """
    _check_continuous(diagram, context, cut)
    ad = autodiff_copy(diagram) if ad is None else ad
    n = context.num_continuous_states()
    blocks = [system_at(ad, path) for path in cut]
    slices, controls, size = _layout(n, injections, [b.n_u for b in blocks])
    ad_context, xi, operating = _perturbed(diagram, context, ad, size, slices)
    for point in injections:
        if point.kind == "analysis":
            block = system_at(ad, point.path)
            block.set_hooks(block.GetMyMutableContextFromRoot(ad_context), 0.0,
                            xi[slices[point.name]])
    for path, block, columns in zip(cut, blocks, controls, strict=True):
        u0 = block_io(system_at(diagram, path), operating)[1]  # the cut block keeps its output
        block.set_hooks(block.GetMyMutableContextFromRoot(ad_context), 1.0, u0 + xi[columns])
    rows = [_state_rows(ad, ad_context, n, size)]
    rows += [autodiff_jacobian(_signal(ad, ad_context, point), size) for point in measurements]
    for block in blocks:
        block_context = block.GetMyContextFromRoot(ad_context)
        rows += [autodiff_jacobian(port.Eval(block_context), size) for port in block._in]
    drop = _cut_states(diagram, context, cut)  # a sampled block's states are discrete: none
    J = _without_states(np.vstack(rows), n, drop)
    n -= drop.size
    inputs = [(injection_name(p.name), p.size) for p in injections] + \
        ([(CONTROL, sum(b.n_u for b in blocks))] if blocks else [])
    outputs = [(measurement_name(p.name), p.size) for p in measurements] + \
        ([(MEASUREMENT, sum(b.n_y for b in blocks))] if blocks else [])
    return GeneralizedPlant(StateSpace(J[:n, :n], J[:n, n:], J[n:, :n], J[n:, n:]), inputs,
                            outputs)


def loop_at(diagram: Diagram, context, point: Point, ad: Diagram | None = None) -> StateSpace:
    """The loop opened at an analysis point: the transfer :math:`L_r` from the signal the
    opened point sends on to the one that comes back to it.

    The point's hooks are set to :math:`c = 1`, :math:`v = s_0 + \\xi` (its operating signal
    :math:`s_0` plus the perturbation), and the derivatives of :math:`\\dot x` and of the
    point's *input* give :math:`(A, B, C, D)` of :math:`\\xi \\mapsto` the returning signal.
    Closed, the point passes :math:`s = r + v`, so the sensitivity there is
    :math:`S = (I - L_r)^{-1}` and :math:`L = -L_r` is the loop gain of the negative-feedback
    convention (gain and phase margins).

    Parameters
    ----------
    diagram : Diagram (double)
    context : Context of ``diagram``
        The operating point (an equilibrium).
    point : Point
        An analysis point (:func:`~.points.resolve_point`).
    ad : Diagram, optional
        ``diagram.ToAutoDiffXd()`` when the caller has it.

    Returns
    -------
    StateSpace
        :math:`L_r` (sizes: the point's signal), in the diagram's state coordinates.

    Raises
    ------
    ValueError
        A point that is not an AnalysisPoint, discrete state, or an operating point that is
        not an equilibrium.
    """
    if point.kind != "analysis":
        raise ValueError(f"{point.name!r} is not an AnalysisPoint: only an analysis point "
                         "opens a loop")
    _check_continuous(diagram, context)
    ad = autodiff_copy(diagram) if ad is None else ad
    n = context.num_continuous_states()
    size = n + point.size
    ad_context, xi, operating = _perturbed(diagram, context, ad, size, {})
    point_block = system_at(diagram, point.path)
    s0 = np.asarray(point_block.signal_output.Eval(point_block.GetMyContextFromRoot(operating)),
                    float)
    block = system_at(ad, point.path)
    block.set_hooks(block.GetMyMutableContextFromRoot(ad_context), 1.0, s0 + xi[n:])
    returning = block.signal_input.Eval(block.GetMyContextFromRoot(ad_context))
    J = np.vstack([_state_rows(ad, ad_context, n, size), autodiff_jacobian(returning, size)])
    return StateSpace(J[:n, :n], J[:n, n:], J[n:, :n], J[n:, n:])


def _perturbed(diagram: Diagram, context, ad: Diagram, size: int, slices):
    """``(ad_context, ξ, operating)``: an AutoDiffXd context of ``ad`` at ``context`` with
    ``size`` derivative variables ξ, the first ``n`` added to the continuous state, the
    exported inputs fixed at their operating values (those named in ``slices`` plus their
    variables), and the :func:`operating_context` they came from."""
    ad_context = ad.CreateDefaultContext()
    ad_context.SetTimeStateAndParametersFrom(context)
    n = context.num_continuous_states()
    xi = InitializeAutoDiff(np.zeros(size)).reshape(-1)
    ad_context.SetContinuousState(context.get_continuous_state_vector().CopyToVector() + xi[:n])
    operating = operating_context(diagram, context)
    _fix_inputs(ad, diagram, operating, ad_context, xi, slices)
    return ad_context, xi, operating


def _state_rows(ad: Diagram, ad_context, n: int, size: int) -> np.ndarray:
    """The Jacobian rows of :math:`\\dot x` (``n`` of ``size`` columns), after checking that the
    operating point is an equilibrium."""
    if not n:
        return np.zeros((0, size))
    xdot = ad.EvalTimeDerivatives(ad_context).CopyToVector()
    _check_equilibrium(xdot)
    return autodiff_jacobian(xdot, size)


def operating_context(diagram: Diagram, context):
    """A copy of ``context`` with every exported input fixed: at its value, zero where the
    context has none (what the linearization assumes)."""
    copy = context.Clone()
    for i in range(diagram.num_input_ports()):
        port = diagram.get_input_port(i)
        if not port.HasValue(copy):
            port.FixValue(copy, np.zeros(port.size()))
    return copy


def block_io(block, root_context) -> tuple[np.ndarray, np.ndarray]:
    """``(y, u)``: a tunable block's inputs and outputs (floats) in a root context whose
    inputs can be evaluated (an :func:`operating_context`, a simulation's)."""
    block_context = block.GetMyContextFromRoot(root_context)
    y = np.concatenate([np.asarray(port.Eval(block_context), float) for port in block._in])
    u = np.concatenate([np.asarray(block.GetOutputPort(name).Eval(block_context), float)
                        for name, _ in block.outputs])
    return y, u


def _cut_states(diagram: Diagram, context, cut) -> np.ndarray:
    """Indices in the diagram's continuous state of the cut blocks' own states (a cut block's
    output no longer depends on them; the structure realizes them itself): found by marking
    each block's states in a probe context."""
    probe = context.Clone()
    probe.SetContinuousState(np.zeros(probe.num_continuous_states()))
    marks = []
    for path in cut:
        block_context = system_at(diagram, path).GetMyMutableContextFromRoot(probe)
        k = block_context.num_continuous_states()
        if k:
            block_context.SetContinuousState(len(marks) + 1.0 + np.arange(k))
            marks += list(range(len(marks), len(marks) + k))
    vector = probe.get_continuous_state_vector().CopyToVector()
    return np.flatnonzero(vector) if marks else np.zeros(0, int)


def _without_states(J: np.ndarray, n: int, drop: np.ndarray) -> np.ndarray:
    """The Jacobian without the rows (derivatives) and columns (states) of ``drop``."""
    if not drop.size:
        return J
    keep_rows = np.setdiff1d(np.arange(J.shape[0]), drop)
    keep_cols = np.setdiff1d(np.arange(J.shape[1]), drop)
    return J[np.ix_(keep_rows, keep_cols)]


def _check_equilibrium(xdot) -> None:
    values = np.array([v.value() for v in xdot], float)
    if values.size and np.max(np.abs(values)) > EQUILIBRIUM_TOLERANCE:
        k = int(np.argmax(np.abs(values)))
        raise ValueError(f"the operating point is not an equilibrium: |xdot| = "
                         f"{abs(values[k]):.3g} at state {k} (> {EQUILIBRIUM_TOLERANCE:g}); "
                         "linearize at an equilibrium (set the state and inputs of the "
                         "context)")

"""Jacobian linearization of a continuous Drake system about rest, robust to constant rows.

Drake's ``Linearize`` (pydrake 1.51) reads each state derivative's AutoDiff
gradient as if it always had one entry per variable; a derivative that depends
on none of them (for example a loop with a zero gain) carries an empty
gradient, and ``Linearize`` then crashes the process. This module does the same
AutoDiffXd linearization and reads an empty gradient as the zero row it means.
"""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import InitializeAutoDiff
from pydrake.systems.framework import System

from ..synthesis.systems.lti import StateSpace

__all__ = ["EQUILIBRIUM_TOLERANCE", "autodiff_jacobian", "linearize_at_rest"]

#: A rest point must have |ẋ| below this (same default as Drake's Linearize).
EQUILIBRIUM_TOLERANCE = 1e-6


def autodiff_jacobian(values, n_variables: int) -> np.ndarray:
    """The rows ``∂values/∂variables`` of AutoDiffXd ``values`` (an empty gradient: a zero row)."""
    rows = []
    for value in np.atleast_1d(values):
        derivatives = value.derivatives()
        rows.append(derivatives if derivatives.size else np.zeros(n_variables))
    return np.array(rows, dtype=float).reshape(-1, n_variables)


def linearize_at_rest(system: System, input_name: str, output_names) -> StateSpace:
    """The linearization of ``system`` at zero state and zero input.

    Parameters
    ----------
    system : System (double)
        A continuous-time system with every input port other than
        ``input_name`` absent (a closed loop exporting only its exogenous input).
    input_name : str
        The input port to linearize from.
    output_names : sequence of str
        Output ports whose rows are stacked in the result.

    Raises
    ------
    ValueError
        If the system has discrete state, other input ports, or zero state and
        input are not an equilibrium.
    """
    ad = system.ToAutoDiffXd()
    context = ad.CreateDefaultContext()
    if context.num_discrete_state_groups() or context.num_abstract_states():
        raise ValueError("linearize_at_rest needs a continuous-time system (no discrete state); "
                         "build the loop with rate_hz=None")
    other_inputs = [ad.get_input_port(i).get_name() for i in range(ad.num_input_ports())
                    if ad.get_input_port(i).get_name() != input_name]
    if other_inputs:
        raise ValueError(f"linearize_at_rest expects one input port ({input_name!r}); "
                         f"the system also has {other_inputs}")
    port = ad.GetInputPort(input_name)
    n, m = context.num_continuous_states(), port.size()
    variables = InitializeAutoDiff(np.zeros(n + m)).reshape(-1)
    context.SetContinuousState(variables[:n])
    port.FixValue(context, variables[n:])
    xdot = ad.EvalTimeDerivatives(context).CopyToVector()
    values = np.array([v.value() for v in xdot])
    if values.size and np.max(np.abs(values)) > EQUILIBRIUM_TOLERANCE:
        raise ValueError(f"zero state and input are not an equilibrium: |xdot| = "
                         f"{np.max(np.abs(values)):.3g}")
    jac_f = autodiff_jacobian(xdot, n + m) if n else np.zeros((0, n + m))
    jac_y = np.vstack([autodiff_jacobian(ad.GetOutputPort(name).Eval(context), n + m)
                       for name in output_names])
    return StateSpace(jac_f[:, :n], jac_f[:, n:], jac_y[:, :n], jac_y[:, n:])

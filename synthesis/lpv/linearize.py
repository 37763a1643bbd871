"""Jacobian linearization along an equilibrium family with CasADi, giving an LPV model.

For a model :math:`\\dot x = f(x, u, p)`, :math:`y = g(x, u, p)` with named
scheduling parameters :math:`p_i \\in [\\underline p_i, \\overline p_i]` and an
equilibrium family :math:`(x_e(p), u_e(p))` with :math:`f(x_e(p), u_e(p), p) = 0`,

.. math::

    A(p) = \\left.\\frac{\\partial f}{\\partial x}\\right|_{x_e(p), u_e(p), p}, \\quad
    B(p) = \\left.\\frac{\\partial f}{\\partial u}\\right|, \\quad
    C(p) = \\left.\\frac{\\partial g}{\\partial x}\\right|, \\quad
    D(p) = \\left.\\frac{\\partial g}{\\partial u}\\right|,

so that :math:`\\dot{\\hat x} = A(p) \\hat x + B(p) \\hat u`,
:math:`\\hat y = C(p) \\hat x + D(p) \\hat u` in the deviations
:math:`\\hat x = x - x_e(p)` etc. (Yu & Chen 2002, eq. 2). The Jacobians are
asked from CasADi by name (``f.factory("lin", ..., ["jac:xdot:x", ...])``) and
composed with the family into a :class:`casadi.Function` of the parameters.

The parameters keep their declared ranges in the user's units
(:class:`~hinfblocks.synthesis.systems.scheduling.SchedulingParameter`, re-exported here); the
LFT and the synthesis normalize them.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..systems.lti import StateSpace
from ..systems.scheduling import SchedulingParameter, as_parameters, check_parameter_values

__all__ = [
    "EQUILIBRIUM_TOLERANCE",
    "LPVModel",
    "SchedulingParameter",
    "SymbolicModel",
    "check_parameter_values",
    "linearize_family",
]

#: An equilibrium family must satisfy |f(x_e(p), u_e(p), p)| below this at the
#: sampled parameter values: exact equilibria give rounding-level residuals
#: (~1e-15 for states of size ~1); anything above 1e-9 is a wrong family.
EQUILIBRIUM_TOLERANCE = 1e-9


class _Symbols(dict):
    """Parameter symbols by name; an unknown name raises a KeyError listing the known ones."""

    def __missing__(self, key):
        raise KeyError(f"unknown scheduling parameter {key!r}; the parameters are {list(self)}")


def _symbols(parameters) -> _Symbols:
    return _Symbols({p.name: ca.SX.sym(p.name) for p in parameters})


@dataclass(frozen=True)
class SymbolicModel:
    """:math:`\\dot x = f(x, u, p)`, :math:`y = g(x, u, p)` as CasADi SX expressions.

    Build it with :meth:`from_function`. ``symbols`` maps each parameter name
    to its SX symbol.
    """

    states: ca.SX
    inputs: ca.SX
    xdot: ca.SX
    outputs: ca.SX
    parameters: tuple[SchedulingParameter, ...]
    symbols: Mapping[str, ca.SX]

    @classmethod
    def from_function(cls, dynamics: Callable, n_states: int, n_inputs: int,
                      parameters=(), output: Callable | None = None) -> SymbolicModel:
        """Trace ``dynamics(x, u, p)`` (and ``output(x, u, p)``, default ``y = x``) with CasADi.

        ``p`` is a dict of SX symbols by parameter name; ``parameters`` is a
        ``{name: (lower, upper)}`` mapping or a sequence of
        :class:`SchedulingParameter`.
        """
        parameters = as_parameters(parameters)
        x, u = ca.SX.sym("x", n_states), ca.SX.sym("u", n_inputs)
        symbols = _symbols(parameters)
        xdot = ca.SX(dynamics(x, u, symbols))
        if xdot.shape != (n_states, 1):
            raise ValueError(f"dynamics must return {n_states} derivatives; got shape {xdot.shape}")
        y = x if output is None else ca.SX(output(x, u, symbols))
        if y.shape[1] != 1:
            raise ValueError(f"output must return a column; got shape {y.shape}")
        return cls(x, u, xdot, y, parameters, symbols)

    @property
    def parameter_names(self) -> list[str]:
        return [p.name for p in self.parameters]

    def function(self) -> ca.Function:
        """``f(x, u, *p) -> (xdot, y)`` with named inputs and outputs."""
        syms = [self.symbols[n] for n in self.parameter_names]
        return ca.Function("model", [self.states, self.inputs, *syms], [self.xdot, self.outputs],
                           ["x", "u", *self.parameter_names], ["xdot", "y"])

    def jacobians(self) -> ca.Function:
        """``lin(x, u, *p) -> (A, B, C, D)``: the Jacobians at any point, by CasADi's factory."""
        return self.function().factory(
            "lin", ["x", "u", *self.parameter_names],
            ["jac:xdot:x", "jac:xdot:u", "jac:y:x", "jac:y:u"])


@dataclass(frozen=True)
class LPVModel:
    """State-space matrices that are CasADi functions of named, ranged scheduling parameters.

    ``function`` maps the parameters (inputs named by parameter) to
    ``A, B, C, D``; :meth:`evaluate` checks names and ranges first.
    """

    function: ca.Function
    parameters: tuple[SchedulingParameter, ...]

    @classmethod
    def from_expressions(cls, parameters, matrices: Callable) -> LPVModel:
        """An LPV model from ``matrices(p) -> (A, B, C, D)`` written with CasADi operations."""
        parameters = as_parameters(parameters)
        symbols = _symbols(parameters)
        A, B, C, D = (ca.SX(M) for M in matrices(symbols))
        return cls(_lpv_function(parameters, symbols, (A, B, C, D)), parameters)

    @property
    def parameter_names(self) -> list[str]:
        return [p.name for p in self.parameters]

    def matrices(self, values: Mapping[str, float] | None = None, **kwargs) -> dict:
        """``{"A", "B", "C", "D"}`` as NumPy arrays at the given parameter values."""
        checked = check_parameter_values(self.parameters, {**(values or {}), **kwargs})
        return self.unchecked_matrices(checked)

    def unchecked_matrices(self, values: Mapping[str, float]) -> dict:
        """:meth:`matrices` without the range check (e.g. to read off affine coefficients)."""
        result = self.function(**{name: values[name] for name in self.parameter_names})
        return {key: np.array(result[key], dtype=float) for key in ("A", "B", "C", "D")}

    def evaluate(self, values: Mapping[str, float] | None = None, **kwargs) -> StateSpace:
        """The frozen LTI model at the given parameter values."""
        m = self.matrices(values, **kwargs)
        return StateSpace(m["A"], m["B"], m["C"], m["D"])

    def system_matrix(self, values: Mapping[str, float] | None = None, **kwargs) -> np.ndarray:
        """:math:`\\begin{bmatrix} A & B \\\\ C & D \\end{bmatrix}` at the given values."""
        m = self.matrices(values, **kwargs)
        return np.block([[m["A"], m["B"]], [m["C"], m["D"]]])


def _lpv_function(parameters, symbols, matrices) -> ca.Function:
    names = [p.name for p in parameters]
    return ca.Function("lpv", [symbols[n] for n in names], list(matrices),
                       names, ["A", "B", "C", "D"])


def _sample_points(parameters: Sequence[SchedulingParameter]) -> list[dict]:
    """Box corners and midpoints: where an equilibrium family is checked."""
    grids = [sorted({p.lower, 0.5 * (p.lower + p.upper), p.upper}) for p in parameters]
    return [dict(zip([p.name for p in parameters], point, strict=True))
            for point in itertools.product(*grids)]


def linearize_family(model: SymbolicModel, equilibrium_state: Callable,
                     equilibrium_input: Callable,
                     tolerance: float = EQUILIBRIUM_TOLERANCE) -> LPVModel:
    """The Jacobian linearization along ``(x_e(p), u_e(p))`` as an :class:`LPVModel`.

    Parameters
    ----------
    model : SymbolicModel
    equilibrium_state, equilibrium_input : callable
        ``p -> x_e`` and ``p -> u_e`` written with CasADi operations on the
        dict ``p`` of parameter symbols.
    tolerance : float
        Largest accepted :math:`\\lVert f(x_e, u_e, p) \\rVert_\\infty` at the box
        corners and midpoints of the parameter range.

    Raises
    ------
    ValueError
        When the family is not an equilibrium at some sampled parameter value.
    """
    p = model.symbols
    names = model.parameter_names
    x_e, u_e = ca.SX(equilibrium_state(p)), ca.SX(equilibrium_input(p))
    if x_e.shape != model.states.shape or u_e.shape != model.inputs.shape:
        raise ValueError(
            f"the equilibrium family must give x_e of shape {model.states.shape} and u_e of "
            f"shape {model.inputs.shape}; got {x_e.shape} and {u_e.shape}"
        )
    syms = [p[n] for n in names]
    residual = ca.Function("residual", syms, [model.function()(x_e, u_e, *syms)[0]])
    for point in _sample_points(model.parameters):
        value = np.abs(np.array(residual(*point.values()), dtype=float)).max(initial=0.0)
        if not value <= tolerance:
            raise ValueError(
                f"the family is not an equilibrium at {point}: |f(x_e, u_e)| = {value:.3g} "
                f"> {tolerance:g}"
            )
    A, B, C, D = model.jacobians()(x_e, u_e, *syms)
    return LPVModel(_lpv_function(model.parameters, p, (A, B, C, D)), model.parameters)

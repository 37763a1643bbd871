"""Drake symbolic expressions as CasADi SX, so any Drake system becomes a :class:`SymbolicModel`.

Three layers, each usable on its own:

- :func:`to_casadi` translates a Drake :class:`pydrake.symbolic.Expression` (or a NumPy array
  of them) into a CasADi ``SX`` expression, given which CasADi symbol stands for each Drake
  :class:`~pydrake.symbolic.Variable`.
- :func:`symbolic_model` converts a float Drake system (a ``LeafSystem``, a ``TemplateSystem``,
  a ``Diagram`` of them) with ``ToSymbolic()``, evaluates its time derivatives and an output
  port on symbolic state and input, and returns the
  :class:`~hinfblocks.synthesis.lpv.SymbolicModel`

  .. math::

      \\dot x = f(x, u, p), \\qquad y = g(x, u, p),

  ready for :func:`~hinfblocks.synthesis.lpv.linearize_family`.
- :func:`multibody_model` does the same for a continuous ``MultibodyPlant`` from its
  mass matrix, bias term, gravity forces and actuation matrix (a plant's own symbolic time
  derivatives need a numeric factorization and do not exist for ``Expression``):

  .. math::

      M(q)\\,\\dot v + C(q, v)\\,v = \\tau_g(q) + B u, \\qquad
      \\dot x = \\begin{bmatrix} N(q)\\,v \\\\ M(q)^{-1}\\bigl(B u + \\tau_g(q) - C(q, v)\\,v\\bigr)
      \\end{bmatrix}, \\quad x = \\begin{bmatrix} q \\\\ v \\end{bmatrix}.

The engine (:mod:`hinfblocks.synthesis`) never sees Drake: only the CasADi expressions cross.
The translation walks each expression once with an explicit stack (no recursion limit) and
reuses the translation of every subexpression Drake shares between terms, so a
MultibodyPlant's expression DAG is not expanded into its (possibly exponentially larger) tree.
"""

from __future__ import annotations

import functools
import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pydrake.symbolic as sym
from pydrake.multibody.plant import MultibodyPlant_
from pydrake.systems.framework import PortDataType, System_

from ..synthesis.inputs import is_real_number
from ..synthesis.lpv import SymbolicModel
from ..synthesis.systems.scheduling import as_parameters

__all__ = ["MultibodyModel", "multibody_model", "symbolic_model", "to_casadi"]

_EK = sym.ExpressionKind
_FK = sym.FormulaKind

#: One-argument Drake operations and their CasADi counterparts, by the name used in errors.
_UNARY = {
    _EK.Sin: ("sin", ca.sin), _EK.Cos: ("cos", ca.cos), _EK.Tan: ("tan", ca.tan),
    _EK.Asin: ("asin", ca.asin), _EK.Acos: ("acos", ca.acos), _EK.Atan: ("atan", ca.atan),
    _EK.Sinh: ("sinh", ca.sinh), _EK.Cosh: ("cosh", ca.cosh), _EK.Tanh: ("tanh", ca.tanh),
    _EK.Exp: ("exp", ca.exp), _EK.Log: ("log", ca.log), _EK.Sqrt: ("sqrt", ca.sqrt),
    _EK.Abs: ("abs", ca.fabs),
}

#: Two-argument Drake operations.
_BINARY = {
    _EK.Div: ("division", operator.truediv), _EK.Pow: ("pow", ca.power),
    _EK.Atan2: ("atan2", ca.atan2), _EK.Min: ("min", ca.fmin), _EK.Max: ("max", ca.fmax),
}

#: Relational formulas (the conditions of if-then-else).
_RELATIONS = {
    _FK.Eq: operator.eq, _FK.Neq: operator.ne, _FK.Lt: operator.lt,
    _FK.Leq: operator.le, _FK.Gt: operator.gt, _FK.Geq: operator.ge,
}

#: Drake operations with no smooth CasADi counterpart, by the name used in errors.
_UNSUPPORTED = {
    _EK.Floor: "floor", _EK.Ceil: "ceil", _EK.UninterpretedFunction: "uninterpreted function",
    _EK.NaN: "NaN",
}

#: Drake formulas that are not conditions CasADi can evaluate.
_UNSUPPORTED_FORMULAS = {
    _FK.Forall: "forall", _FK.Isnan: "isnan", _FK.PositiveSemidefinite: "positive semidefinite",
    _FK.Var: "Boolean variable",
}

#: Characters of an offending expression quoted in an error message.
_QUOTE_LENGTH = 120


def _quote(node) -> str:
    """The node's text when its tree is small: ``to_string`` (and ``GetVariables``) of a
    shared expression walk its whole tree, which can be exponentially large."""
    if _expands(node):
        return f"an expression of more than {_QUOTE_NODES} nodes (not printed)"
    text = node.to_string()
    return text if len(text) <= _QUOTE_LENGTH else text[:_QUOTE_LENGTH] + "..."


#: A node with more than this many direct and nested arguments (shared ones counted again) is
#: not printed in an error message (its text can be exponentially long); the message says so.
_QUOTE_NODES = 200


def _expands(node) -> bool:
    """Whether the node's tree (shared subexpressions counted each time) has more than
    :data:`_QUOTE_NODES` nodes: a bounded walk, so an exponentially large tree stops early."""
    pending, seen = [node], 0
    while pending:
        item = pending.pop()
        seen += 1
        if seen > _QUOTE_NODES:
            return True
        if isinstance(item, sym.Expression) and item.get_kind() not in (_EK.Constant, _EK.Var):
            pending.extend(a for a in item.Unapply()[1] if isinstance(a, sym.Expression))
    return False


def _unsupported(name: str, node) -> ValueError:
    return ValueError(f"unsupported Drake symbolic operation {name!r} in {_quote(node)}; "
                      "to_casadi translates constants, variables, +, *, /, pow, sqrt, abs, "
                      "min, max, exp, log, the trigonometric and hyperbolic functions and "
                      "their inverses, atan2, and if-then-else on relations and and/or/not")


class _Node:
    """One Drake Expression or Formula on the translation stack: its kind, arguments, results."""

    __slots__ = ("node", "kind", "args", "values", "next", "key")

    def __init__(self, node):
        self.node = node
        self.kind = node.get_kind()
        if self.kind in _UNSUPPORTED or self.kind in _UNSUPPORTED_FORMULAS:
            raise _unsupported(_UNSUPPORTED.get(self.kind) or _UNSUPPORTED_FORMULAS[self.kind],
                               node)
        self.args = node.Unapply()[1]
        self.values = []
        self.next = 0
        # A cheap key that equal expressions share: kind, argument kinds and leaf values.
        self.key = (type(self.kind), self.kind, tuple(_leaf_key(a) for a in self.args))


def _leaf_key(arg):
    if isinstance(arg, sym.Variable):
        return ("var", arg.get_id())
    if isinstance(arg, (sym.Expression, sym.Formula)):
        return arg.get_kind()
    return float(arg)


class _Translator:
    """Drake nodes to CasADi, each shared subexpression translated once.

    Drake offers no hash of an expression in Python, so translated nodes are kept in buckets
    by ``_Node.key`` and found with ``EqualTo``, which is immediate for the same
    shared node (and for nodes whose cached structural hashes differ).
    """

    def __init__(self, variables: Mapping):
        self._variables = _variable_table(variables)
        self._names = sorted(v.get_name() for v in variables)
        self._memo: dict[tuple, list] = {}

    def translate(self, root) -> ca.SX:
        if isinstance(root, sym.Variable):
            return self._variable(root)
        if not isinstance(root, (sym.Expression, sym.Formula)):
            return ca.SX(_real(root))
        start = _Node(root)
        found = self._lookup(start)
        if found is not None:
            return found
        stack = [start]
        while True:
            frame = stack[-1]
            if frame.next < len(frame.args):
                arg = frame.args[frame.next]
                frame.next += 1
                child = self._leaf_or_frame(arg)
                if isinstance(child, _Node):
                    stack.append(child)
                else:
                    frame.values.append(child)
                continue
            stack.pop()
            value = self._build(frame)
            self._memo.setdefault(frame.key, []).append((frame.node, value))
            if not stack:
                return value
            stack[-1].values.append(value)

    def _leaf_or_frame(self, arg):
        """The translation of ``arg`` when it is a leaf or already known, else a frame for it."""
        if isinstance(arg, sym.Variable):
            return self._variable(arg)
        if not isinstance(arg, (sym.Expression, sym.Formula)):
            return ca.SX(_real(arg))
        frame = _Node(arg)
        found = self._lookup(frame)
        return frame if found is None else found

    def _lookup(self, frame: _Node):
        for node, value in self._memo.get(frame.key, ()):
            if node.EqualTo(frame.node):
                return value
        return None

    def _variable(self, variable) -> ca.SX:
        try:
            return self._variables[variable.get_id()]
        except KeyError:
            raise ValueError(
                f"the Drake variable {variable.get_name()!r} has no CasADi symbol in "
                f"`variables`; it maps {self._names}") from None

    def _build(self, frame: _Node) -> ca.SX:
        if isinstance(frame.node, sym.Formula):
            return _build_formula(frame)
        kind, values = frame.kind, frame.values
        if kind in _UNARY:
            return _UNARY[kind][1](values[0])
        if kind in _BINARY:
            return _BINARY[kind][1](values[0], values[1])
        if kind == _EK.Add:
            return functools.reduce(operator.add, values)
        if kind == _EK.Mul:
            return functools.reduce(operator.mul, values)
        if kind in (_EK.Constant, _EK.Var):
            return values[0]
        if kind == _EK.IfThenElse:
            return ca.if_else(values[0], values[1], values[2])
        raise _unsupported(str(kind), frame.node)


def _build_formula(frame: _Node) -> ca.SX:
    kind, values = frame.kind, frame.values
    if kind in _RELATIONS:
        return _RELATIONS[kind](values[0], values[1])
    if kind == _FK.And:
        return functools.reduce(ca.logic_and, values)
    if kind == _FK.Or:
        return functools.reduce(ca.logic_or, values)
    if kind == _FK.Not:
        return ca.logic_not(values[0])
    if kind in (_FK.True_, _FK.False_):
        return ca.SX(1.0 if kind == _FK.True_ else 0.0)
    raise _unsupported(str(kind), frame.node)


def _real(value) -> float:
    if not is_real_number(value):
        raise TypeError("to_casadi translates Drake Expressions, Formulas, Variables and real "
                        f"numbers; got {type(value).__name__}")
    return float(value)


def _variable_table(variables: Mapping) -> dict[int, ca.SX]:
    if not isinstance(variables, Mapping):
        raise TypeError("variables must map pydrake.symbolic.Variable to casadi.SX; got "
                        f"{type(variables).__name__}")
    table = {}
    for variable, symbol in variables.items():
        if not isinstance(variable, sym.Variable):
            raise TypeError("the keys of variables must be pydrake.symbolic.Variable; got "
                            f"{type(variable).__name__}")
        value = symbol if isinstance(symbol, ca.SX) else ca.SX(_real(symbol))
        if value.shape != (1, 1):
            raise ValueError(f"the CasADi symbol for {variable.get_name()!r} must be a scalar; "
                             f"got shape {value.shape}")
        table[variable.get_id()] = value
    return table


def to_casadi(expression, variables: Mapping) -> ca.SX:
    """Translate a Drake symbolic expression, or an array of them, into CasADi ``SX``.

    Every Drake operation maps to the CasADi function of the same meaning (``abs`` to
    ``fabs``, ``min``/``max`` to ``fmin``/``fmax``), and if-then-else to
    :math:`\\operatorname{if\\_else}(c, a, b)`:

    .. math::

        \\operatorname{ite}(c, a, b) = \\begin{cases} a & c \\\\ b & \\lnot c \\end{cases},

    whose derivative CasADi takes branch by branch, so the formula must be smooth (the same
    function on both sides) wherever it is linearized; the same holds for ``abs``, ``min`` and
    ``max`` at their kinks.

    Parameters
    ----------
    expression : pydrake.symbolic.Expression, Variable, Formula, float, or numpy.ndarray
        A scalar, or an array (0-, 1- or 2-dimensional, object dtype or real) of them.
    variables : Mapping[pydrake.symbolic.Variable, casadi.SX]
        The CasADi scalar (or a real number) standing for each Drake variable that occurs.

    Returns
    -------
    casadi.SX
        1×1 for a scalar, a column for a 1-D array, the same shape for a 2-D array.
        Shared subexpressions are translated once (one memo for the whole array).

    Raises
    ------
    ValueError
        Naming the operation for one CasADi cannot represent smoothly (``floor``, ``ceil``,
        uninterpreted functions, ``isnan``, ``forall``, ...), naming a variable that
        ``variables`` does not map, or for an array of more than two dimensions.
    TypeError
        For anything that is not a Drake symbolic object or a real number.

    Examples
    --------
    >>> import casadi as ca
    >>> import pydrake.symbolic as sym
    >>> q = sym.Variable("q")
    >>> s = ca.SX.sym("s")
    >>> e = to_casadi(sym.sin(q) ** 2 + sym.cos(q) ** 2, {q: s})
    >>> float(ca.Function("e", [s], [e])(0.7))
    1.0
    >>> to_casadi(sym.floor(q), {q: s})
    Traceback (most recent call last):
    ...
    ValueError: unsupported Drake symbolic operation 'floor' in floor(q); ...
    """
    translator = _Translator(variables)
    if not isinstance(expression, np.ndarray):
        return translator.translate(expression)
    if expression.ndim > 2:
        raise ValueError(f"to_casadi translates arrays of at most 2 dimensions; got shape "
                         f"{expression.shape}")
    table = expression.reshape(expression.shape + (1,) * (2 - expression.ndim))
    if table.size == 0:
        return ca.SX(*table.shape)
    return ca.vertcat(*[ca.horzcat(*[translator.translate(e) for e in row]) for row in table])


# --------------------------------------------------------------------------- systems


def _check_float_system(system, kind=System_[float], what="a float Drake System") -> str:
    if not isinstance(system, kind):
        raise TypeError(f"expected {what}; got {type(system).__name__}")
    return system.get_name() or type(system).__name__


def _check_continuous(system, name: str):
    context = system.CreateDefaultContext()
    if context.num_discrete_state_groups() or context.num_abstract_states():
        raise ValueError(
            f"expected a continuous-time system; {name!r} has "
            f"{context.num_discrete_state_groups()} discrete state groups and "
            f"{context.num_abstract_states()} abstract states")
    if context.num_continuous_states() == 0:
        raise ValueError(f"expected a system with continuous state; {name!r} has none")
    return context.num_continuous_states()


def _vector_inputs(system, name: str) -> list:
    ports = [system.get_input_port(i) for i in range(system.num_input_ports())]
    for port in ports:
        if port.get_data_type() != PortDataType.kVectorValued:
            raise ValueError(f"expected vector-valued input ports; {name!r} has the abstract "
                             f"input port {port.get_name()!r}")
    return ports


def _to_symbolic(system, name: str):
    try:
        return system.ToSymbolic()
    except RuntimeError as err:
        raise TypeError(f"the system {name!r} ({type(system).__name__}) does not convert to "
                        f"symbolic Expression scalars: {err}") from err


def _output_expressions(system, context, output_port: str | None, name: str):
    """The named output port evaluated symbolically, or None for ``y = x``."""
    if output_port is None:
        return None
    if not system.HasOutputPort(output_port):
        names = [system.get_output_port(i).get_name() for i in range(system.num_output_ports())]
        raise ValueError(f"{name!r} has no output port {output_port!r}; its output ports are "
                         f"{names}")
    port = system.GetOutputPort(output_port)
    if port.get_data_type() != PortDataType.kVectorValued:
        raise ValueError(f"expected a vector-valued output port; {output_port!r} of {name!r} "
                         "is abstract")
    return np.asarray(port.Eval(context), dtype=object)


def _drake_parameters(parameters, set_parameters, system, context) -> dict:
    """Fresh Drake variables for the parameters, handed to ``set_parameters`` if given."""
    variables = {p.name: sym.Variable(p.name) for p in parameters}
    if set_parameters is not None:
        set_parameters(system, context, dict(variables))
    return variables


def _translation(drake_variables, x, u, p, parameters, drake_parameters) -> dict:
    """``{Drake Variable: CasADi symbol}`` for the state, input and parameters."""
    table = {v: x[i] for i, v in enumerate(drake_variables["x"])}
    table.update({v: u[i] for i, v in enumerate(drake_variables["u"])})
    table.update({drake_parameters[q.name]: p[q.name] for q in parameters})
    return table


def symbolic_model(system, parameters=(), *, output_port: str | None = None,
                   set_parameters: Callable | None = None) -> SymbolicModel:
    """The :class:`~hinfblocks.synthesis.lpv.SymbolicModel` of a continuous float Drake system.

    The system is converted with ``ToSymbolic()``, its continuous state set to Drake variables
    :math:`x`, every input port fixed to Drake variables (stacked in port order into
    :math:`u`), and

    .. math::

        \\dot x = f(x, u, p), \\qquad y = g(x, u, p) \\;(\\text{default } y = x)

    evaluated by Drake and translated with :func:`to_casadi`. A ``MultibodyPlant`` is handed to
    :func:`multibody_model` (its ``model``).

    Parameters
    ----------
    system : pydrake.systems.framework.System_[float]
        A LeafSystem, TemplateSystem or Diagram with continuous state only, vector-valued
        input ports (any number, none included) and scalar conversion to ``Expression``.
    parameters : mapping or sequence of SchedulingParameter
        The model's scheduling parameters, ``{name: (lower, upper)}``. Without
        ``set_parameters`` they do not enter :math:`f` and :math:`g`; they enter through the
        equilibrium family of :func:`~hinfblocks.synthesis.lpv.linearize_family` (e.g.
        :math:`x_e(r)` for the arm).
    output_port : str, optional
        Name of a vector-valued output port to use as :math:`y`.
    set_parameters : callable, optional
        ``set_parameters(symbolic_system, symbolic_context, p)`` with ``p`` a dict of Drake
        Variables by parameter name: write them into the context's numeric parameters
        (e.g. ``context.get_mutable_numeric_parameter(0).SetAtIndex(0, p["k"])``), so that
        :math:`f` and :math:`g` depend on them.

    Returns
    -------
    SymbolicModel

    Raises
    ------
    TypeError
        For something that is not a float Drake System, or one that does not convert to
        ``Expression`` (the system is named).
    ValueError
        For discrete or abstract state, no continuous state, an abstract input port, an
        unknown output port (the valid names are listed), or an expression with an operation
        :func:`to_casadi` does not translate.

    Examples
    --------
    >>> import numpy as np
    >>> from pydrake.systems.primitives import LinearSystem
    >>> model = symbolic_model(LinearSystem([[-2.0]], [[3.0]], [[1.0]], [[0.0]]))
    >>> xdot, y = model.function()(0.5, 1.0)
    >>> float(xdot), float(y)                 # -2 * 0.5 + 3 * 1
    (2.0, 0.5)
    """
    name = _check_float_system(system)
    if isinstance(system, MultibodyPlant_[float]):
        return multibody_model(system, parameters, output_port=output_port,
                               set_parameters=set_parameters).model
    parameters = as_parameters(parameters)
    n_states = _check_continuous(system, name)
    ports = _vector_inputs(system, name)
    symbolic = _to_symbolic(system, name)
    context = symbolic.CreateDefaultContext()
    drake = {"x": sym.MakeVectorVariable(n_states, "x"), "u": []}
    context.SetContinuousState(drake["x"])
    for port in ports:
        variables = sym.MakeVectorVariable(port.size(), port.get_name()) if port.size() else []
        symbolic.get_input_port(port.get_index()).FixValue(context, np.asarray(variables))
        drake["u"].extend(variables)
    drake_parameters = _drake_parameters(parameters, set_parameters, symbolic, context)
    try:
        xdot = symbolic.EvalTimeDerivatives(context).CopyToVector()
    except RuntimeError as err:
        raise ValueError(f"Drake could not evaluate the time derivatives of {name!r} "
                         f"symbolically: {err}") from err
    y = _output_expressions(symbolic, context, output_port, name)

    def dynamics(x, u, p):
        return to_casadi(xdot, _translation(drake, x, u, p, parameters, drake_parameters))

    def output(x, u, p):
        return to_casadi(y, _translation(drake, x, u, p, parameters, drake_parameters))

    return SymbolicModel.from_function(dynamics, n_states, len(drake["u"]), parameters,
                                       None if y is None else output)


# --------------------------------------------------------------------------- multibody


@dataclass(frozen=True)
class MultibodyModel:
    """A MultibodyPlant's equations of motion as CasADi expressions (:func:`multibody_model`).

    .. math::

        M(q)\\,\\dot v + C(q, v)\\,v = \\tau_g(q) + B u

    Attributes
    ----------
    positions, velocities, actuation : casadi.SX
        The symbols :math:`q` (the first ``nq`` entries of ``model.states``), :math:`v` (the
        rest) and :math:`u` (``model.inputs``), in the plant's order; SI units of the joints
        (rad, m; rad/s, m/s; N·m, N).
    mass_matrix : casadi.SX
        :math:`M(q)`, ``nv × nv`` (kg·m², kg).
    bias : casadi.SX
        :math:`C(q, v)\\,v` (Drake's ``CalcBiasTerm``, on the left-hand side), ``nv × 1``.
    gravity : casadi.SX
        :math:`\\tau_g(q)` (Drake's ``CalcGravityGeneralizedForces``, on the right-hand
        side), ``nv × 1``.
    actuation_matrix : numpy.ndarray
        :math:`B`, ``nv × nu`` (Drake's ``MakeActuationMatrix``).
    model : SymbolicModel
        :math:`x = [q; v]`, :math:`\\dot x = [N(q) v;\\; M^{-1}(B u + \\tau_g - C v)]`.
    """

    positions: ca.SX
    velocities: ca.SX
    actuation: ca.SX
    mass_matrix: ca.SX
    bias: ca.SX
    gravity: ca.SX
    actuation_matrix: np.ndarray
    model: SymbolicModel

    def function(self) -> ca.Function:
        """``dynamics_terms(q, v, *p) -> (M, bias, gravity)`` with named inputs and outputs."""
        names = self.model.parameter_names
        return ca.Function(
            "dynamics_terms",
            [self.positions, self.velocities, *[self.model.symbols[n] for n in names]],
            [self.mass_matrix, self.bias, self.gravity],
            ["q", "v", *names], ["M", "bias", "gravity"])


def _check_plant_forces(plant, name: str):
    """Only gravity and actuation: anything else would be missing from :math:`\\dot x`."""
    if plant.num_force_elements() > 1:
        elements = [type(plant.get_force_element(i)).__name__
                    for i in range(1, plant.num_force_elements())]
        raise ValueError(f"multibody_model models gravity and actuation only; {name!r} has "
                         f"the force elements {elements}")
    for joint in (plant.get_joint(i) for i in plant.GetJointIndices()):
        if np.any(np.asarray(joint.default_damping_vector()) != 0):
            raise ValueError(f"multibody_model models gravity and actuation only; joint "
                             f"{joint.name()!r} of {name!r} has damping "
                             f"{np.asarray(joint.default_damping_vector()).tolist()}")


def _check_plant(plant) -> str:
    name = _check_float_system(plant, MultibodyPlant_[float], "a float MultibodyPlant")
    if not plant.is_finalized():
        raise ValueError(f"expected a finalized MultibodyPlant; call Finalize() on {name!r}")
    if plant.time_step() > 0:
        raise ValueError(f"expected a continuous MultibodyPlant (time_step = 0); {name!r} has "
                         f"time_step = {plant.time_step()} s")
    _check_plant_forces(plant, name)
    return name


def multibody_model(plant, parameters=(), *, output_port: str | None = None,
                    set_parameters: Callable | None = None) -> MultibodyModel:
    """The equations of motion of a continuous MultibodyPlant as CasADi expressions.

    With the plant's own sign conventions (``CalcBiasTerm`` is :math:`C(q, v) v` on the
    left, ``CalcGravityGeneralizedForces`` is :math:`\\tau_g` on the right),

    .. math::

        M(q)\\,\\dot v + C(q, v)\\,v = \\tau_g(q) + B u, \\qquad
        \\dot x = \\begin{bmatrix} N(q)\\,v \\\\
        \\operatorname{solve}\\bigl(M(q),\\; B u + \\tau_g(q) - C(q, v)\\,v\\bigr) \\end{bmatrix},

    with :math:`N(q)` Drake's ``MapVelocityToQDot`` and the solve done by CasADi
    (``ca.solve``), not a symbolic inverse. Contact is not modelled (the plant alone has no
    geometry query); force elements other than gravity, and joint damping, are refused.

    Parameters
    ----------
    plant : pydrake.multibody.plant.MultibodyPlant
        Finalized, float, ``time_step = 0``.
    parameters : mapping or sequence of SchedulingParameter
        As in :func:`symbolic_model`.
    output_port : str, optional
        A vector output port of the plant (e.g. ``"state"``) for :math:`y`; default
        :math:`y = x`.
    set_parameters : callable, optional
        ``set_parameters(symbolic_plant, symbolic_context, p)``, e.g.
        ``plant.GetBodyByName("link2").SetMass(context, p["m2"])``.

    Returns
    -------
    MultibodyModel

    Raises
    ------
    TypeError
        For anything but a float MultibodyPlant.
    ValueError
        For a plant that is not finalized, discrete, has force elements other than gravity or
        joint damping, or an unknown output port.

    Examples
    --------
    >>> import casadi as ca
    >>> from pydrake.multibody.plant import MultibodyPlant
    >>> from pydrake.multibody.tree import RevoluteJoint, SpatialInertia, UnitInertia
    >>> plant = MultibodyPlant(0.0)          # a point mass of 2 kg at 0.5 m: M = 0.5 kg·m²
    >>> bob = SpatialInertia(2.0, [0.5, 0, 0], UnitInertia.PointMass([0.5, 0, 0]))
    >>> body = plant.AddRigidBody("bob", bob)
    >>> joint = plant.AddJoint(RevoluteJoint("pin", plant.world_frame(), body.body_frame(),
    ...                                      [0, 0, 1]))
    >>> _ = plant.AddJointActuator("motor", joint)
    >>> plant.Finalize()
    >>> terms = multibody_model(plant)
    >>> M, bias, gravity = terms.function()(0.3, 1.0)
    >>> float(M), float(bias), float(gravity)
    (0.5, 0.0, 0.0)
    >>> xdot, _ = terms.model.function()([0.3, 1.0], 2.0)     # u / M
    >>> float(xdot[1])
    4.0
    """
    name = _check_plant(plant)
    parameters = as_parameters(parameters)
    symbolic = plant.ToSymbolic()
    context = symbolic.CreateDefaultContext()
    nq, nv, nu = plant.num_positions(), plant.num_velocities(), plant.num_actuated_dofs()
    drake = {"x": np.concatenate([sym.MakeVectorVariable(nq, "q"),
                                  sym.MakeVectorVariable(nv, "v")]), "u": []}
    symbolic.SetPositionsAndVelocities(context, drake["x"])
    drake_parameters = _drake_parameters(parameters, set_parameters, symbolic, context)
    v = drake["x"][nq:]
    expressions = (symbolic.CalcMassMatrix(context), symbolic.CalcBiasTerm(context),
                   symbolic.CalcGravityGeneralizedForces(context),
                   symbolic.MapVelocityToQDot(context, v))
    y = _output_expressions(symbolic, context, output_port, name)
    B = np.asarray(plant.MakeActuationMatrix(), dtype=float).reshape(nv, nu)
    terms = {}

    def dynamics(x, u, p):
        table = _translation(drake, x, u, p, parameters, drake_parameters)
        M, bias, gravity, qdot = (to_casadi(e, table) for e in expressions)
        terms.update(M=M, bias=bias, gravity=gravity, q=x[:nq], v=x[nq:], u=u)
        return ca.vertcat(qdot, ca.solve(M, ca.mtimes(ca.DM(B), u) + gravity - bias))

    def output(x, u, p):
        return to_casadi(y, _translation(drake, x, u, p, parameters, drake_parameters))

    model = SymbolicModel.from_function(dynamics, nq + nv, nu, parameters,
                                        None if y is None else output)
    return MultibodyModel(terms["q"], terms["v"], terms["u"], terms["M"], terms["bias"],
                          terms["gravity"], B, model)

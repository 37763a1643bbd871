"""Declared scheduling variables, quasi-LPV factorizations and the approximation error of an LPV
model, measured the same way for the quasi-LPV and for the Jacobian linearization.

**Scheduling variables** are named scalar functions of the state with declared ranges,
:math:`\\rho_i = \\varphi_i(x) \\in [\\underline\\rho_i, \\overline\\rho_i]`
(:class:`SchedulingVariable`), e.g. for the two-link arm :math:`r = \\cos(\\theta_2 - \\theta_1)`,
:math:`s_j = \\sin(\\theta_2 - \\theta_1)\\,\\dot\\theta_j`. They become the
:class:`~hinfblocks.synthesis.systems.scheduling.SchedulingParameter` s of the LPV model and the
parameter channel of its LFT, ranges included. They depend on the state only: a variable of the
input would close an algebraic loop through the scheduled controller.

**Quasi-LPV factorization** (:func:`quasi_lpv_factorization`): the full nonlinear
:math:`\\dot x = f(x, u)`, :math:`y = g(x, u)` written, with :math:`\\rho = \\varphi(x)`, as

.. math::

    E(\\rho)\\,\\dot x = A(\\rho)\\,x + B(\\rho)\\,u + c(\\rho), \\qquad
    y = C(\\rho)\\,x + D(\\rho)\\,u + d(\\rho),

every matrix affine in :math:`\\rho` (:math:`E = E_0 + \\sum_i \\rho_i E_i` etc.) and
:math:`E(\\rho)` invertible on the box of declared ranges. It is **global**: it holds at every
:math:`(x, u)` whose :math:`\\rho = \\varphi(x)` is in range, in the original coordinates, with no
equilibrium and no deviation variables; :math:`\\dot x = E(\\rho)^{-1}(A x + B u + c)` is the
model itself wherever the factorization is exact. The offset :math:`c(\\rho)` holds what is not
linear in :math:`(x, u)` but is affine in :math:`\\rho`: a gravity torque
:math:`m g l \\cos q_1` is :math:`\\rho \\cdot` a constant column with :math:`\\rho = \\cos q_1`.
Models with :math:`f(0, 0) = 0` and no such term fit with :math:`c = 0` (pass ``offset=False``
to exclude it from the fit); a nonzero offset enters the LPV and LFT as one more input column,
the constant 1 (``offset=True`` there), and is never dropped silently.

The coefficients are found by linear least squares over seeded samples of :math:`(x, u)` in an
:class:`OperatingBox`: with :math:`\\delta_i = (\\rho_i - c_i)/h_i \\in [-1, 1]` (center
:math:`c_i`, half-width :math:`h_i`) every row :math:`k` of

.. math::

    f_k = -\\sum_i \\delta_i (\\hat E_i f)_k
          + \\sum_{i \\ge 0} \\delta_i \\bigl(\\hat A_i x + \\hat B_i u + \\hat c_i\\bigr)_k,
    \\qquad \\delta_0 = 1,

is linear in the unknowns, with the **normalization** :math:`E(c) = I`. It loses nothing: a
factorization with :math:`E(c)` invertible (necessary for :math:`E` invertible on the box) is
turned into one with :math:`E(c) = I` by multiplying it by :math:`E(c)^{-1}`. Columns of
:math:`E` that multiply a component :math:`f_j` affine in :math:`(x, u)` (e.g. the kinematic rows
:math:`\\dot q = v` of a mechanical system) are fixed to the identity column: their terms
:math:`\\rho_i E_{i,:j} f_j` are already of the form of :math:`A, B, c`, so leaving them free
would only make the factorization non-unique. ``descriptor`` restricts the variables :math:`E`
may depend on. The regression columns are scaled to unit RMS; undetermined directions (rank
below the number of unknowns, e.g. a variable that is itself a state) get the minimum-norm
solution in those scaled coordinates and are counted in the result; fitted coefficients at the
rounding level are set to zero (:data:`COEFFICIENT_RTOL`), so that an exact factorization has
exactly the structure of the model and the LFT no more repetitions than it needs.

When this linear fit is not exact (:data:`EXACT_FIT_RTOL`; the variables cannot represent
:math:`f`), its coefficients are biased: the regressors :math:`\\delta_i f` contain the very
terms the variables miss. They are then refined by Levenberg-Marquardt (analytic Jacobian) on
the error that is reported, :math:`\\sum_k \\lVert f_k - E(\\rho_k)^{-1}(A x_k + B u_k +
c)\\rVert^2` over the fit samples, from the linear fit as the start: the result is the best
factorization in the declared variables in the least-squares sense of :math:`\\dot x` (a local
minimum, the start being a good one).

**The approximation error** (:class:`ApproximationError`) is measured in :math:`\\dot x` units on
an independent seeded validation set of the box,

.. math::

    e(x, u) = \\frac{\\lVert f(x, u) - \\hat f(x, u) \\rVert_2}{\\lVert f(x, u) \\rVert_2},

with :math:`\\hat f = E(\\rho)^{-1}(A(\\rho) x + B(\\rho) u + c(\\rho))` for the quasi-LPV and
:math:`\\hat f = A(p)(x - x_e(p)) + B(p)(u - u_e(p))` for the Jacobian linearization along an
equilibrium family (:func:`jacobian_lpv_error`, :math:`p` the family member of the sample's
scheduling value): max and RMS over the samples, the worst sample, and the worst absolute
error per component of :math:`\\dot x`. The same seed gives both methods the same samples
(:meth:`OperatingBox.validation_samples`).

**LFT extraction** (:meth:`QuasiLPVModel.lft`): :math:`E(\\rho)^{-1}[A, B]` is rational in
:math:`\\rho`; it is the descriptor form :math:`G_a + L N(\\rho)^{-1} R` of
:func:`~hinfblocks.synthesis.lpv.lft.descriptor_lft` with the affine
:math:`N = \\begin{bmatrix} E & -[A, B] \\\\ 0 & I \\end{bmatrix}`, reduced to the fewest
repetitions by :func:`~hinfblocks.synthesis.lpv.lft.reduce_lft` and checked against the
quasi-LPV system matrix with :func:`~hinfblocks.synthesis.lpv.lft.check_lft`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.optimize

from ..systems.scheduling import ParameterChannel, SchedulingParameter, check_parameter_values
from .lft import ParameterLFT, check_lft, descriptor_lft
from .linearize import LPVModel, SymbolicModel, linearize_family

__all__ = [
    "COEFFICIENT_RTOL",
    "DESCRIPTOR_RCOND",
    "EXACT_FIT_RTOL",
    "FIT_RCOND",
    "FIT_SAMPLES_PER_COEFFICIENT",
    "MIN_FIT_SAMPLES",
    "RELATIVE_FLOOR",
    "VALIDATION_SAMPLES",
    "ApproximationError",
    "OperatingBox",
    "QuasiLPVFactorization",
    "QuasiLPVModel",
    "SchedulingVariable",
    "jacobian_lpv_error",
    "quasi_lpv_factorization",
]

#: Singular values of the column-scaled regression matrix below this fraction of the largest
#: count as zero (undetermined directions of the factorization); rounding of exactly
#: representable data sits near 1e-15, far below.
FIT_RCOND = 1e-10

#: A fitted coefficient whose contribution (its RMS over the fit samples) is below this
#: fraction of the RMS of the fitted row is rounding and set to zero: exact factorizations
#: leave ~1e-15 there, and every nonzero coefficient matrix would cost LFT repetitions.
COEFFICIENT_RTOL = 1e-9

#: :math:`E(\rho)` counts as singular where :math:`\sigma_{min}/\sigma_{max}` falls below this
#: on the grid of the declared box: a condition number beyond 1e8 turns the rounding of
#: :math:`A x + B u` (~1e-16) into errors ~1e-8 in :math:`\dot x`, far above what an exact
#: factorization shows, and the LFT's inverse of :math:`E` becomes as ill-conditioned.
DESCRIPTOR_RCOND = 1e-8

#: Relative errors divide by :math:`\max(\lVert f \rVert, \text{floor})`, the floor this fraction
#: of the RMS of :math:`\lVert f \rVert` over the samples, so a sample where :math:`f` vanishes
#: (an equilibrium) gives a finite ratio instead of 0/0.
RELATIVE_FLOOR = 1e-6

#: An equation-error fit whose relative error in :math:`\dot x` is below this on every fit
#: sample is exact (rounding ~1e-15 times the conditioning of E); otherwise it is refined.
EXACT_FIT_RTOL = 1e-10

#: Default size of the validation set (seeded, independent of the fit samples).
VALIDATION_SAMPLES = 400

#: Default fit samples per unknown coefficient of a row. The refinement of an inexact fit
#: couples the rows (about n times the unknowns on n residuals a sample), so this leaves some
#: 25 residuals per unknown: for the arm in r alone (350 samples) the validation RMS error is
#: then 4% above its value with 2000 samples, against 12% above with 100 samples.
FIT_SAMPLES_PER_COEFFICIENT = 25

#: Fewest default fit samples, for small models.
MIN_FIT_SAMPLES = 200

#: Points per variable of the tensor grid on which :math:`E(\rho)` is checked (odd: the center
#: is on it); 3 beyond :data:`_FINE_GRID_VARIABLES` variables to keep the grid small.
_DESCRIPTOR_GRID_POINTS = 5
_FINE_GRID_VARIABLES = 5
_FIT_STREAM, _VALIDATION_STREAM = 0, 1

_KEYS = ("E", "A", "B", "c", "C", "D", "d")


def _range(name: str, lower, upper) -> tuple[float, float]:
    lower, upper = float(lower), float(upper)
    if not (math.isfinite(lower) and math.isfinite(upper) and lower < upper):
        raise ValueError(f"scheduling variable {name!r} needs a finite range lower < upper; "
                         f"got [{lower}, {upper}]")
    return lower, upper


@dataclass(frozen=True)
class SchedulingVariable:
    """A declared scheduling variable :math:`\\rho = \\varphi(x) \\in [\\underline\\rho,
    \\overline\\rho]`.

    Parameters
    ----------
    name : str
        An identifier; the name of the LPV parameter and of the LFT block.
    function : callable
        ``function(x) -> scalar`` written with CasADi operations on the state column ``x``
        (an ``SX`` of the model's states; state units, e.g. rad and rad/s).
    lower, upper : float
        The declared range, ``lower < upper``, in the variable's units. It must contain
        :math:`\\varphi(x)` on the operating box (checked at every sample).

    Examples
    --------
    >>> import casadi as ca
    >>> r = SchedulingVariable("r", lambda x: ca.cos(x[1] - x[0]), -1.0, 1.0)
    >>> r.parameter
    SchedulingParameter(name='r', lower=-1.0, upper=1.0)
    >>> float(ca.evalf(r.expression(ca.DM([0.0, 0.0]))))
    1.0
    """

    name: str
    function: Callable
    lower: float
    upper: float

    def __post_init__(self):
        if not callable(self.function):
            raise TypeError(f"scheduling variable {self.name!r}: function must be callable "
                            f"x -> CasADi scalar; got {type(self.function).__name__}")
        lower, upper = _range(self.name, self.lower, self.upper)
        SchedulingParameter(self.name, lower, upper)  # checks the name
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)

    @property
    def parameter(self) -> SchedulingParameter:
        """The :class:`SchedulingParameter` of the same name and range."""
        return SchedulingParameter(self.name, self.lower, self.upper)

    def expression(self, states) -> ca.SX:
        """:math:`\\varphi(x)` for the state column ``states`` (an ``SX`` symbol or numbers).

        Raises a TypeError when the function does not return a CasADi-convertible value and a
        ValueError when that is not a scalar, involves symbols other than the states, or does
        not depend on the state at all.
        """
        try:
            value = ca.SX(self.function(states))
        except (NotImplementedError, TypeError) as error:
            raise TypeError(f"scheduling variable {self.name!r}: function(x) must return a "
                            f"CasADi scalar expression of the state; got {error}") from error
        if value.shape != (1, 1):
            raise ValueError(f"scheduling variable {self.name!r} must be a scalar function of "
                             f"the state; got shape {value.shape}")
        if not isinstance(states, ca.SX) or not states.is_symbolic():
            return value
        others = [str(s) for s in ca.symvar(value) if not ca.depends_on(states, s)]
        if others:
            raise ValueError(f"scheduling variable {self.name!r} must be a function of the "
                             f"state alone; it also involves {others}")
        if not ca.depends_on(value, states):
            raise ValueError(f"scheduling variable {self.name!r} does not depend on the state: "
                             "a constant is not a scheduling variable")
        return value


def _as_variables(variables) -> tuple[SchedulingVariable, ...]:
    variables = tuple([variables] if isinstance(variables, SchedulingVariable) else variables)
    for v in variables:
        if not isinstance(v, SchedulingVariable):
            raise TypeError(f"variables must be SchedulingVariable objects; got "
                            f"{type(v).__name__}")
    names = [v.name for v in variables]
    if not names or len(set(names)) != len(names):
        raise ValueError(f"give at least one scheduling variable, with unique names; got {names}")
    return variables


def _bounds(bounds, what: str) -> tuple[tuple[float, float], ...]:
    result = []
    for i, pair in enumerate(bounds):
        lower, upper = (float(b) for b in pair)
        if not (math.isfinite(lower) and math.isfinite(upper) and lower <= upper):
            raise ValueError(f"{what} {i} needs a finite range lower <= upper; got {tuple(pair)}")
        result.append((lower, upper))
    return tuple(result)


@dataclass(frozen=True)
class OperatingBox:
    """The box of states and inputs where a factorization is fitted and its error measured.

    Parameters
    ----------
    states, inputs : sequence of (lower, upper)
        One finite range per state and per input, in their units (rad, rad/s, N·m, ...);
        ``lower == upper`` fixes a component.

    Examples
    --------
    >>> box = OperatingBox([(-1.0, 1.0), (0.0, 2.0)], [(0.0, 0.0)])
    >>> X, U = box.validation_samples(3, seed=0)
    >>> X.shape, U.tolist()
    ((3, 2), [[0.0], [0.0], [0.0]])
    """

    states: tuple[tuple[float, float], ...]
    inputs: tuple[tuple[float, float], ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "states", _bounds(self.states, "state"))
        object.__setattr__(self, "inputs", _bounds(self.inputs, "input"))
        if not self.states:
            raise ValueError("the operating box needs at least one state range")

    @property
    def n_states(self) -> int:
        return len(self.states)

    @property
    def n_inputs(self) -> int:
        return len(self.inputs)

    def sample(self, count: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """``count`` uniform samples ``(X, U)`` of shapes ``(count, n)`` and ``(count, m)``."""
        lo_x, hi_x = np.array(self.states).T
        X = rng.uniform(lo_x, hi_x, size=(count, self.n_states))
        if not self.n_inputs:
            return X, np.zeros((count, 0))
        lo_u, hi_u = np.array(self.inputs).T
        return X, rng.uniform(lo_u, hi_u, size=(count, self.n_inputs))

    def fit_samples(self, count: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """The samples a factorization is fitted on (seeded stream independent of validation)."""
        return self.sample(count, np.random.default_rng([seed, _FIT_STREAM]))

    def validation_samples(self, count: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """The samples every approximation error with this ``seed`` is measured on."""
        return self.sample(count, np.random.default_rng([seed, _VALIDATION_STREAM]))

    def check_model(self, model: SymbolicModel):
        """A ValueError unless the box has one range per state and per input of ``model``."""
        shape = (model.states.shape[0], model.inputs.shape[0])
        if (self.n_states, self.n_inputs) != shape:
            raise ValueError(f"the operating box has {self.n_states} state and {self.n_inputs} "
                             f"input ranges; the model has {shape[0]} states and {shape[1]} "
                             "inputs")


@dataclass(frozen=True)
class ApproximationError:
    """How far an LPV approximation :math:`\\hat f` is from the model's :math:`f` on samples.

    .. math::

        e_k = \\frac{\\lVert f(x_k, u_k) - \\hat f(x_k, u_k) \\rVert_2}
                    {\\max(\\lVert f(x_k, u_k) \\rVert_2, \\epsilon\\, \\bar f)}, \\qquad
        \\bar f = \\Bigl(\\tfrac1K \\sum_k \\lVert f_k \\rVert_2^2\\Bigr)^{1/2}

    (:math:`\\epsilon` = :data:`RELATIVE_FLOOR`), in the units of the compared quantity
    (:math:`\\dot x` for the state equation, :math:`y` for the outputs).

    Attributes
    ----------
    method : str
        Which approximation (e.g. ``"quasi-LPV in (r, s1, s2)"``, ``"Jacobian LPV"``).
    quantity : str
        ``"state derivative"`` or ``"output"``.
    samples, seed : int
        The validation set (:meth:`OperatingBox.validation_samples`).
    max_relative, rms_relative : float
        :math:`\\max_k e_k` and :math:`(\\frac1K\\sum_k e_k^2)^{1/2}`.
    max_absolute, rms_absolute : float
        The same for :math:`\\lVert f_k - \\hat f_k \\rVert_2` (the quantity's units).
    scale : float
        :math:`\\bar f`, the RMS size of the compared quantity.
    component_max_absolute : tuple of float
        :math:`\\max_k |f_{k,j} - \\hat f_{k,j}|` per component :math:`j`: which rows miss.
    worst_state, worst_input : tuple of float
        The sample of :math:`\\max_k e_k`.
    worst_scheduling : dict
        The scheduling variables at that sample.
    """

    method: str
    quantity: str
    samples: int
    seed: int
    max_relative: float
    rms_relative: float
    max_absolute: float
    rms_absolute: float
    scale: float
    component_max_absolute: tuple[float, ...]
    worst_state: tuple[float, ...]
    worst_input: tuple[float, ...]
    worst_scheduling: dict[str, float]

    def summary(self) -> str:
        """One line: the errors and where the worst one is."""
        where = ", ".join(f"{k}={v:.3g}" for k, v in self.worst_scheduling.items())
        state = ", ".join(f"{v:.3g}" for v in self.worst_state)
        return (f"{self.method}, {self.quantity}: relative error max {self.max_relative:.3g}, "
                f"RMS {self.rms_relative:.3g} over {self.samples} samples (absolute max "
                f"{self.max_absolute:.3g}, size RMS {self.scale:.3g}); worst at x = [{state}] "
                f"({where})")

    def to_dict(self) -> dict:
        """JSON-ready: every field."""
        return {"method": self.method, "quantity": self.quantity, "samples": self.samples,
                "seed": self.seed, "max_relative": self.max_relative,
                "rms_relative": self.rms_relative, "max_absolute": self.max_absolute,
                "rms_absolute": self.rms_absolute, "scale": self.scale,
                "component_max_absolute": list(self.component_max_absolute),
                "worst_state": list(self.worst_state), "worst_input": list(self.worst_input),
                "worst_scheduling": dict(self.worst_scheduling)}


def _error_statistics(method, quantity, target, predicted, X, U, R, variables,
                      seed) -> ApproximationError:
    residual = target - predicted
    absolute = np.linalg.norm(residual, axis=1)
    size = np.linalg.norm(target, axis=1)
    scale = float(np.sqrt(np.mean(size**2)))
    floor = RELATIVE_FLOOR * scale if scale > 0 else 1.0
    relative = absolute / np.maximum(size, floor)
    worst = int(np.argmax(relative))
    return ApproximationError(
        method, quantity, len(X), seed, float(relative[worst]),
        float(np.sqrt(np.mean(relative**2))), float(absolute.max()),
        float(np.sqrt(np.mean(absolute**2))), scale,
        tuple(float(v) for v in np.abs(residual).max(axis=0, initial=0.0)),
        tuple(float(v) for v in X[worst]), tuple(float(v) for v in U[worst]),
        {v.name: float(R[worst, i]) for i, v in enumerate(variables)})


def _model_function(model: SymbolicModel, variables) -> ca.Function:
    """``(x, u) -> (xdot, y, rho)`` after checking the model and the variables."""
    if not isinstance(model, SymbolicModel):
        raise TypeError(f"model must be a SymbolicModel; got {type(model).__name__}")
    equations = ca.vertcat(model.xdot, model.outputs)
    symbols = [model.symbols[name] for name in model.parameter_names]
    if symbols and ca.depends_on(equations, ca.vertcat(*symbols)):
        raise ValueError(f"the model's equations involve its parameters {model.parameter_names}; "
                         "this needs xdot = f(x, u), y = g(x, u): declare what they stand for "
                         "as scheduling variables of the state")
    rho = ca.vertcat(*[v.expression(model.states) for v in variables])
    return ca.Function("quasi_lpv_data", [model.states, model.inputs],
                       [model.xdot, model.outputs, rho])


def _evaluate(function: ca.Function, X, U) -> list[np.ndarray]:
    """The outputs of ``function`` at the rows of ``X, U``, one row per sample."""
    mapped = function.map(len(X))
    return [np.array(out, dtype=float).T for out in mapped(X.T, U.T)]


def _check_ranges(variables, R, X):
    for i, v in enumerate(variables):
        outside = np.flatnonzero((R[:, i] < v.lower) | (R[:, i] > v.upper))
        if outside.size:
            k = outside[0]
            raise ValueError(f"scheduling variable {v.name!r} = {R[k, i]:.6g} at the state "
                             f"x = {X[k].tolist()} lies outside its declared range "
                             f"[{v.lower}, {v.upper}]: widen the range or shrink the box")


def _sample_data(model, variables, X, U):
    """``(F, Y, R)`` at the samples, with the ranges of the variables checked."""
    F, Y, R = _evaluate(_model_function(model, variables), X, U)
    _check_ranges(variables, R, X)
    return F, Y, R


def _affine_stack(value, names, shape, what) -> np.ndarray:
    """``(G0, {name: Gi})`` or a constant matrix as an array ``(N + 1, *shape)``."""
    if isinstance(value, tuple) and len(value) == 2 and isinstance(value[1], Mapping):
        constant, coefficients = value
    else:
        constant, coefficients = value, {}
    unknown = sorted(set(coefficients) - set(names))
    if unknown:
        raise ValueError(f"{what}: unknown scheduling variable(s) {unknown}; the variables are "
                         f"{list(names)}")
    stack = np.zeros((len(names) + 1, *shape))
    for i, matrix in enumerate([constant] + [coefficients.get(n, 0.0) for n in names]):
        array = np.asarray(matrix, dtype=float)
        if array.ndim == 1 and len(shape) == 2 and shape[1] == 1:
            array = array[:, None]
        stack[i] = np.broadcast_to(array, shape) if array.ndim == 0 else _shaped(array, shape,
                                                                                 what)
    return stack


def _shaped(array, shape, what):
    if array.shape != shape or not np.all(np.isfinite(array)):
        raise ValueError(f"{what} must be finite of shape {shape}; got shape {array.shape}")
    return array


def _combine(stack: np.ndarray, R: np.ndarray) -> np.ndarray:
    """:math:`G_0 + \\sum_i \\rho_i G_i` at every row of ``R``: shape ``(K, *G.shape)``."""
    return stack[0][None] + np.tensordot(R, stack[1:], axes=(1, 0))


@dataclass(frozen=True, eq=False)
class QuasiLPVModel:
    """:math:`E(\\rho)\\dot x = A(\\rho)x + B(\\rho)u + c(\\rho)`, :math:`y = C(\\rho)x +
    D(\\rho)u + d(\\rho)`, :math:`\\rho = \\varphi(x)`, every matrix affine in the raw
    :math:`\\rho`.

    Build it with :meth:`from_affine` (a factorization written by hand) or get it from
    :func:`quasi_lpv_factorization`. Each coefficient array has shape ``(N + 1, rows, cols)``:
    index 0 the constant, index :math:`i` the coefficient of :math:`\\rho_i` in the order of
    ``variables``; the offsets ``c``, ``d`` are columns (``cols = 1``).

    :math:`E(\\rho)` must be invertible on the box of declared ranges: checked on a tensor grid
    (5 points per variable, 3 beyond 5 variables; not a proof between the points), and
    ``descriptor_certified`` says when the small-gain bound
    :math:`\\sum_i h_i \\lVert E(c)^{-1} E_i \\rVert_2 < 1` proves it on the whole box.
    """

    variables: tuple[SchedulingVariable, ...]
    E: np.ndarray
    A: np.ndarray
    B: np.ndarray
    c: np.ndarray
    C: np.ndarray
    D: np.ndarray
    d: np.ndarray
    descriptor_margin: float = field(init=False)
    descriptor_certified: bool = field(init=False)
    _scheduling: ca.Function = field(init=False, repr=False)

    def __post_init__(self):
        variables = _as_variables(self.variables)
        object.__setattr__(self, "variables", variables)
        for key in _KEYS:
            array = np.array(getattr(self, key), dtype=float)
            if array.ndim != 3 or array.shape[0] != len(variables) + 1:
                raise ValueError(f"{key} must have shape (N + 1, rows, cols) with N = "
                                 f"{len(variables)} variables; got {array.shape}")
            if not np.all(np.isfinite(array)):
                raise ValueError(f"{key} must be finite")
            array.setflags(write=False)
            object.__setattr__(self, key, array)
        self._check_shapes()
        x = ca.SX.sym("x", self.n_states)
        object.__setattr__(self, "_scheduling", ca.Function(
            "scheduling", [x], [ca.vertcat(*[v.expression(x) for v in variables])]))
        object.__setattr__(self, "descriptor_margin", self._descriptor_margin())
        object.__setattr__(self, "descriptor_certified", self._small_gain() < 1.0)

    @classmethod
    def from_affine(cls, variables, E, A, B, c=None, C=None, D=None, d=None) -> QuasiLPVModel:
        """A quasi-LPV model from raw affine matrices, each a constant matrix or
        ``(G0, {name: Gi})`` for :math:`G_0 + \\sum_i \\rho_i G_i`.

        ``c`` and ``d`` default to 0, ``C`` to the identity (``y = x``), ``D`` to 0.
        """
        variables = _as_variables(variables)
        names = [v.name for v in variables]
        n = np.asarray(A[0] if isinstance(A, tuple) else A, dtype=float).shape[0]
        m = np.asarray(B[0] if isinstance(B, tuple) else B, dtype=float).reshape(n, -1).shape[1]
        C = np.eye(n) if C is None else C
        p = np.asarray(C[0] if isinstance(C, tuple) else C, dtype=float).shape[0]
        shapes = {"E": (n, n), "A": (n, n), "B": (n, m), "c": (n, 1), "C": (p, n), "D": (p, m),
                  "d": (p, 1)}
        given = {"E": E, "A": A, "B": B, "c": 0.0 if c is None else c, "C": C,
                 "D": 0.0 if D is None else D, "d": 0.0 if d is None else d}
        stacks = {key: _affine_stack(given[key], names, shapes[key], key) for key in _KEYS}
        return cls(variables, **stacks)

    def _check_shapes(self):
        n, m, p = self.n_states, self.B.shape[2], self.C.shape[1]
        expected = {"E": (n, n), "A": (n, n), "B": (n, m), "c": (n, 1), "C": (p, n),
                    "D": (p, m), "d": (p, 1)}
        for key, shape in expected.items():
            if getattr(self, key).shape[1:] != shape:
                raise ValueError(f"{key} must have blocks of shape {shape}; got "
                                 f"{getattr(self, key).shape[1:]}")

    def _descriptor_margin(self) -> float:
        count = len(self.variables)
        points = _DESCRIPTOR_GRID_POINTS if count <= _FINE_GRID_VARIABLES else 3
        grid = ParameterChannel(self.parameters, (1,) * count).grid(points)
        singular = np.linalg.svd(_combine(self.E, grid), compute_uv=False)
        ratio = singular[:, -1] / np.maximum(singular[:, 0], np.finfo(float).tiny)
        worst = int(np.argmin(ratio))
        if not ratio[worst] > DESCRIPTOR_RCOND:
            point = dict(zip(self.names, grid[worst].tolist(), strict=True))
            raise ValueError(f"E(rho) is singular on the declared box: sigma_min/sigma_max = "
                             f"{ratio[worst]:.3g} at {point}; choose other variables, ranges or "
                             "descriptor variables")
        return float(ratio[worst])

    def _small_gain(self) -> float:
        center = np.array([q.center for q in self.parameters])
        E_c = _combine(self.E, center[None])[0]
        widths = [q.half_width for q in self.parameters]
        return float(sum(h * np.linalg.norm(np.linalg.solve(E_c, E_i), 2)
                         for h, E_i in zip(widths, self.E[1:], strict=True)))

    @property
    def parameters(self) -> tuple[SchedulingParameter, ...]:
        """The variables as :class:`SchedulingParameter` s (names and declared ranges)."""
        return tuple(v.parameter for v in self.variables)

    @property
    def names(self) -> list[str]:
        return [v.name for v in self.variables]

    @property
    def n_states(self) -> int:
        return self.A.shape[1]

    @property
    def has_offset(self) -> bool:
        """Whether :math:`c(\\rho)` or :math:`d(\\rho)` is nonzero."""
        return bool(np.any(self.c) or np.any(self.d))

    def affine(self, key: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """``(G0, {name: Gi})`` of one of ``"E", "A", "B", "c", "C", "D", "d"`` (raw)."""
        if key not in _KEYS:
            raise ValueError(f"unknown matrix {key!r}; choose from {list(_KEYS)}")
        stack = getattr(self, key)
        return stack[0].copy(), {n: stack[i + 1].copy() for i, n in enumerate(self.names)}

    def matrices(self, values: Mapping[str, float] | None = None, **kwargs) -> dict:
        """``{"E", "A", "B", "c", "C", "D", "d"}`` at raw values (names and ranges checked)."""
        checked = check_parameter_values(self.parameters, {**(values or {}), **kwargs})
        rho = np.array([[checked[n] for n in self.names]])
        return {key: _combine(getattr(self, key), rho)[0] for key in _KEYS}

    def system_matrix(self, values: Mapping[str, float] | None = None, offset: bool = False,
                      **kwargs) -> np.ndarray:
        """:math:`\\begin{bmatrix} E^{-1}A & E^{-1}B \\\\ C & D \\end{bmatrix}` at raw values,
        with the column :math:`[E^{-1}c; d]` appended when ``offset``."""
        self._check_offset(offset)
        m = self.matrices(values, **kwargs)
        top = np.hstack([m["A"], m["B"]] + ([m["c"]] if offset else []))
        bottom = np.hstack([m["C"], m["D"]] + ([m["d"]] if offset else []))
        return np.vstack([np.linalg.solve(m["E"], top), bottom])

    def to_dict(self) -> dict:
        """JSON-ready: the variables with their ranges and the raw coefficient stacks."""
        return {"variables": [{"name": v.name, "lower": v.lower, "upper": v.upper}
                              for v in self.variables],
                "coefficients": {key: getattr(self, key).tolist() for key in _KEYS},
                "descriptor_margin": self.descriptor_margin,
                "descriptor_certified": self.descriptor_certified}

    def _check_offset(self, offset: bool):
        if not offset and self.has_offset:
            raise ValueError("the factorization has an offset c(rho) or d(rho) that [A, B; C, D] "
                             "cannot hold: pass offset=True to keep it as the last input column "
                             "(the constant input 1)")

    def scheduling(self, x) -> dict[str, float]:
        """:math:`\\rho = \\varphi(x)` by name at one state (not range-checked)."""
        values = np.array(self._scheduling(np.asarray(x, dtype=float)), dtype=float).ravel()
        return dict(zip(self.names, values.tolist(), strict=True))

    def predict(self, X, U, R=None) -> tuple[np.ndarray, np.ndarray]:
        """:math:`\\hat f = E^{-1}(Ax + Bu + c)` and :math:`\\hat y = Cx + Du + d` at the rows
        of ``X``, ``U`` (``R``: the variables there, default :math:`\\varphi(x)`)."""
        X, U = np.atleast_2d(np.asarray(X, dtype=float)), np.asarray(U, dtype=float)
        U = U.reshape(len(X), -1)
        if R is None:
            R = np.array(self._scheduling.map(len(X))(X.T), dtype=float).T
        at = {key: _combine(getattr(self, key), R) for key in _KEYS}
        rhs = (np.einsum("kij,kj->ki", at["A"], X) + np.einsum("kij,kj->ki", at["B"], U)
               + at["c"][:, :, 0])
        xdot = np.linalg.solve(at["E"], rhs[:, :, None])[:, :, 0]
        y = (np.einsum("kij,kj->ki", at["C"], X) + np.einsum("kij,kj->ki", at["D"], U)
             + at["d"][:, :, 0])
        return xdot, y

    def approximation_errors(self, model: SymbolicModel, box: OperatingBox,
                             samples: int = VALIDATION_SAMPLES, seed: int = 0,
                             method: str | None = None) -> tuple[ApproximationError,
                                                                 ApproximationError]:
        """The state-derivative and output :class:`ApproximationError` against ``model`` on
        the validation samples of ``box`` (the variables' ranges checked at each)."""
        box.check_model(model)
        X, U = box.validation_samples(samples, seed)
        F, Y, R = _sample_data(model, self.variables, X, U)
        xdot, y = self.predict(X, U, R)
        if Y.shape[1] != y.shape[1]:
            raise ValueError(f"the model has {Y.shape[1]} outputs, the quasi-LPV {y.shape[1]}")
        method = method or f"quasi-LPV in ({', '.join(self.names)})"
        return (_error_statistics(method, "state derivative", F, xdot, X, U, R, self.variables,
                                  seed),
                _error_statistics(method, "output", Y, y, X, U, R, self.variables, seed))

    def lpv(self, offset: bool = False) -> LPVModel:
        """The :class:`LPVModel` :math:`[E^{-1}A, E^{-1}B; C, D]` (CasADi, rational in
        :math:`\\rho`) over the declared ranges; ``offset`` appends the offset column."""
        self._check_offset(offset)

        def affine(key, p):
            stack = getattr(self, key)
            return ca.DM(stack[0]) + sum((p[n] * ca.DM(stack[i + 1])
                                          for i, n in enumerate(self.names)), ca.SX(0))

        def matrices(p):
            top = ca.horzcat(affine("A", p), affine("B", p), *([affine("c", p)] if offset else []))
            xdot = ca.solve(affine("E", p), top)
            n = self.n_states
            D = ca.horzcat(affine("D", p), *([affine("d", p)] if offset else []))
            return xdot[:, :n], xdot[:, n:], affine("C", p), D

        return LPVModel.from_expressions(self.parameters, matrices)

    def lft(self, offset: bool = False, samples: int = 20, seed: int = 0) -> ParameterLFT:
        """The LFT :math:`G(\\rho) = F_u(S, \\Delta)` of :meth:`system_matrix`, with the fewest
        repetitions, checked against it at ``samples`` seeded values in the declared ranges.

        :math:`G = G_a + L N(\\rho)^{-1} R` with :math:`H = [A, B(, c)]`,

        .. math::

            N(\\rho) = \\begin{bmatrix} E(\\rho) & -H(\\rho) \\\\ 0 & I \\end{bmatrix}, \\quad
            N^{-1} = \\begin{bmatrix} E^{-1} & E^{-1} H \\\\ 0 & I \\end{bmatrix}, \\quad
            G_a = \\begin{bmatrix} 0 \\\\ [C, D(, d)] \\end{bmatrix}, \\quad
            L = \\begin{bmatrix} I & 0 \\\\ 0 & 0 \\end{bmatrix}, \\quad
            R = \\begin{bmatrix} 0 \\\\ I \\end{bmatrix},

        through :func:`~hinfblocks.synthesis.lpv.lft.descriptor_lft` (affine LFTs with
        :math:`k_i = \\operatorname{rank} N_i`, inverse, sum, reduction). The repetitions are then
        at most :math:`\\operatorname{rank}[E_i, -H_i] + \\operatorname{rank}[C_i, D_i]` and at
        least what the rational dependence needs: for the two-link arm in
        :math:`(r, s_1, s_2)`, :math:`E = \\operatorname{blkdiag}(I, M(r))` up to normalization
        gives :math:`k_r = \\operatorname{rank} M_1 = 2` (the entries of :math:`M(r)^{-1}` have
        the denominator :math:`ac - b^2 r^2` of degree 2, and an LFT in :math:`r I_k` has one
        of degree at most :math:`k`), and each :math:`s_j` enters one entry of the Coriolis
        matrix, :math:`k_{s_j} = 1`: 4 in all.
        """
        self._check_offset(offset)
        n = self.n_states
        H = np.concatenate([self.A, self.B] + ([self.c] if offset else []), axis=2)
        G = np.concatenate([self.C, self.D] + ([self.d] if offset else []), axis=2)
        q, p = H.shape[2], G.shape[1]
        N = np.zeros((len(self.names) + 1, n + q, n + q))
        N[:, :n, :n], N[:, :n, n:] = self.E, -H
        N[0, n:, n:] = np.eye(q)
        Ga = np.concatenate([np.zeros((len(self.names) + 1, n, q)), G], axis=1)
        L = np.zeros((n + p, n + q))
        L[:n, :n] = np.eye(n)
        R = np.vstack([np.zeros((n, q)), np.eye(q)])
        names = self.names
        lft = descriptor_lft((Ga[0], dict(zip(names, Ga[1:], strict=True))), L,
                             (N[0], dict(zip(names, N[1:], strict=True))), R, self.parameters)
        check_lft(lft, lambda values: self.system_matrix(values, offset), samples, seed,
                  what="the quasi-LPV system matrix")
        return lft


@dataclass(frozen=True, eq=False)
class QuasiLPVFactorization:
    """What :func:`quasi_lpv_factorization` found, with its measured approximation error.

    Attributes
    ----------
    quasi_lpv : QuasiLPVModel
        The fitted descriptor model (:math:`E(c) = I`).
    error, output_error : ApproximationError
        On the validation samples: :math:`\\dot x` and :math:`y`.
    coefficients : int
        Unknowns per row of the state equation's least-squares problem.
    rank : int
        Its numerical rank (:data:`FIT_RCOND`); ``coefficients - rank`` directions were
        undetermined and set by the minimum-norm rule.
    fit_samples : int
        Samples of the fit (seeded, independent of the validation set).
    free_columns : tuple of int
        The columns of :math:`E` that were fitted (the others multiply components of
        :math:`f` affine in :math:`(x, u)` and are identity columns).
    refined : bool
        Whether the linear (equation-error) fit was inexact on the fit samples and the
        coefficients were refined to minimize the :math:`\\dot x` error (see the module
        docstring); False for an exact factorization.
    """

    quasi_lpv: QuasiLPVModel
    error: ApproximationError
    output_error: ApproximationError
    coefficients: int
    rank: int
    fit_samples: int
    free_columns: tuple[int, ...]
    refined: bool

    def to_dict(self) -> dict:
        """JSON-ready: the model, both errors and the fit's size."""
        return {"quasi_lpv": self.quasi_lpv.to_dict(), "error": self.error.to_dict(),
                "output_error": self.output_error.to_dict(), "coefficients": self.coefficients,
                "rank": self.rank, "fit_samples": self.fit_samples,
                "free_columns": list(self.free_columns), "refined": self.refined}

    @property
    def undetermined(self) -> int:
        """Directions of the factorization the samples left undetermined."""
        return self.coefficients - self.rank

    def summary(self) -> str:
        """A few lines: the fit and the two errors."""
        return "\n".join([
            f"quasi-LPV factorization in ({', '.join(self.quasi_lpv.names)}): "
            f"{self.coefficients} unknowns per row, rank {self.rank}, {self.fit_samples} fit "
            f"samples{', refined' if self.refined else ''}; E(rho) min sigma ratio "
            f"{self.quasi_lpv.descriptor_margin:.3g}"
            + (" (invertible on the box by small gain)" if self.quasi_lpv.descriptor_certified
               else " (on the grid)"),
            self.error.summary(), self.output_error.summary()])


def _fixed_columns(model: SymbolicModel, offset: bool) -> set[int]:
    """Components of f affine in (x, u) (constant term only if the fit has an offset)."""
    z = ca.vertcat(model.states, model.inputs)
    fixed = set()
    for j in range(model.states.shape[0]):
        f_j = model.xdot[j]
        if ca.depends_on(ca.jacobian(f_j, z), z):
            continue
        constant = float(ca.evalf(ca.substitute(f_j, z, ca.DM.zeros(z.shape))))
        if offset or constant == 0.0:
            fixed.add(j)
    return fixed


def _descriptor_indices(descriptor, names) -> list[int]:
    if descriptor is None:
        return list(range(len(names)))
    descriptor = [descriptor] if isinstance(descriptor, str) else list(descriptor)
    unknown = [n for n in descriptor if n not in names]
    if unknown:
        raise ValueError(f"descriptor names unknown scheduling variable(s) {unknown}; the "
                         f"variables are {names}")
    return [i for i, n in enumerate(names) if n in descriptor]


def _linear_features(delta, X, U, offset):
    """:math:`\\delta_i \\cdot [x, u(, 1)]` for :math:`\\delta_0 = 1, \\delta_1, ...`."""
    count = len(X)
    weights = np.hstack([np.ones((count, 1)), delta])
    base = np.hstack([X, U] + ([np.ones((count, 1))] if offset else []))
    return (weights[:, :, None] * base[:, None, :]).reshape(count, -1)


def _least_squares(features, targets) -> tuple[np.ndarray, int]:
    """Column-scaled minimum-norm least squares, rounding-level coefficients set to zero."""
    scale = np.sqrt(np.mean(features**2, axis=0))
    scale[scale == 0] = 1.0
    theta, _, rank, _ = np.linalg.lstsq(features / scale, targets, rcond=FIT_RCOND)
    target_rms = np.sqrt(np.mean(targets**2, axis=0))
    theta[np.abs(theta) <= COEFFICIENT_RTOL * target_rms[None, :]] = 0.0
    return theta / scale[:, None], int(rank)


def _raw(stack: np.ndarray, parameters) -> np.ndarray:
    """Coefficients in :math:`\\delta_i = (\\rho_i - c_i)/h_i` turned into raw :math:`\\rho`."""
    raw = stack.copy()
    for i, q in enumerate(parameters, start=1):
        raw[i] = stack[i] / q.half_width
        raw[0] -= q.center / q.half_width * stack[i]
    return raw


@dataclass(frozen=True, eq=False)
class _StateFit:
    """The state equation's fit on samples, in the normalized :math:`\\delta`.

    Unknowns: :math:`\\hat H_q` (:math:`q = 0..N`, shape ``(n, width)``) with
    :math:`H(\\delta) = \\sum_q \\delta_q \\hat H_q`, :math:`\\delta_0 = 1`, acting on
    :math:`z = [x; u(; 1)]`, and the free columns of :math:`\\hat E_i` (descriptor variables
    only), :math:`E(\\delta) = I + \\sum_i \\delta_i \\hat E_i`.
    """

    delta: np.ndarray       # (K, N)
    z: np.ndarray           # (K, width)
    F: np.ndarray           # (K, n)
    descriptor: tuple[int, ...]
    free: tuple[int, ...]

    @property
    def weights(self) -> np.ndarray:
        return np.hstack([np.ones((len(self.z), 1)), self.delta])

    @property
    def shapes(self):
        n, width = self.F.shape[1], self.z.shape[1]
        return ((self.weights.shape[1], n, width), (len(self.descriptor), n, len(self.free)))

    def features(self) -> np.ndarray:
        """Regressors of the equation error, the same for every row of :math:`f`."""
        count = len(self.z)
        linear = (self.weights[:, :, None] * self.z[:, None, :]).reshape(count, -1)
        free = list(self.free)
        implicit = -self.delta[:, list(self.descriptor), None] * self.F[:, None, free]
        return np.hstack([linear, implicit.reshape(count, -1)])

    def from_regression(self, theta: np.ndarray) -> np.ndarray:
        """The unknown vector from the regression's coefficients (features x rows)."""
        (q, n, width), (nd, _, nf) = self.shapes
        H = theta[:q * width].reshape(q, width, n).transpose(0, 2, 1)
        E = theta[q * width:].reshape(nd, nf, n).transpose(0, 2, 1)
        return np.concatenate([H.ravel(), E.ravel()])

    def unpack(self, vector: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(H, E)``: stacks ``(N + 1, n, width)`` and ``(N + 1, n, n)`` with :math:`E_0 = I`."""
        (q, n, width), shape_e = self.shapes
        H = vector[:q * width * n].reshape(q, n, width)
        E = np.zeros((q, n, n))
        E[0] = np.eye(n)
        fitted = vector[q * width * n:].reshape(shape_e)
        for slot, i in enumerate(self.descriptor):
            E[i + 1][:, list(self.free)] = fitted[slot]
        return H, E

    def _predicted(self, vector):
        H, E = self.unpack(vector)
        at_e = np.tensordot(self.weights, E, axes=(1, 0))
        inverse = np.linalg.inv(at_e)
        rhs = np.einsum("kij,kj->ki", np.tensordot(self.weights, H, axes=(1, 0)), self.z)
        return np.einsum("kij,kj->ki", inverse, rhs), inverse

    def residual(self, vector) -> np.ndarray:
        """:math:`f - E^{-1} H z` at every sample, flattened (:math:`\\dot x` units)."""
        return (self.F - self._predicted(vector)[0]).ravel()

    def jacobian(self, vector) -> np.ndarray:
        """d residual / d unknowns: :math:`-\\delta_q z_b (E^{-1})_{:a}` for
        :math:`\\hat H_{q,ab}`, :math:`+\\delta_i \\hat f_j (E^{-1})_{:a}` for
        :math:`\\hat E_{i,aj}`."""
        predicted, inverse = self._predicted(vector)
        count, n = predicted.shape
        d_h = -np.einsum("kq,kb,kia->kiqab", self.weights, self.z, inverse)
        d_e = np.einsum("ks,kj,kia->kisaj", self.delta[:, list(self.descriptor)],
                        predicted[:, list(self.free)], inverse)
        return np.concatenate([d_h.reshape(count * n, -1), d_e.reshape(count * n, -1)], axis=1)

    def is_exact(self, vector) -> bool:
        """Whether the equation-error fit already reproduces :math:`f` to rounding."""
        error = np.linalg.norm(self.residual(vector).reshape(self.F.shape), axis=1)
        size = np.linalg.norm(self.F, axis=1)
        floor = RELATIVE_FLOOR * max(float(np.sqrt(np.mean(size**2))), np.finfo(float).tiny)
        return bool(np.max(error / np.maximum(size, floor)) <= EXACT_FIT_RTOL)

    def refine(self, start) -> np.ndarray:
        """Levenberg-Marquardt on :meth:`residual` from the equation-error fit ``start``."""
        try:
            result = scipy.optimize.least_squares(self.residual, start, jac=self.jacobian,
                                                  method="lm", x_scale="jac")
        except np.linalg.LinAlgError as error:
            raise ValueError("refining the inexact factorization met a singular E(rho) at a "
                             "fit sample: restrict the descriptor variables (descriptor=) or "
                             "declare other variables") from error
        return result.x


def _default_fit_samples(fit_samples, coefficients) -> int:
    count = max(MIN_FIT_SAMPLES, FIT_SAMPLES_PER_COEFFICIENT * coefficients) \
        if fit_samples is None else int(fit_samples)
    if count < coefficients:
        raise ValueError(f"fit_samples = {count} is fewer than the {coefficients} unknowns per "
                         "row")
    return count


def quasi_lpv_factorization(model: SymbolicModel, variables, box: OperatingBox, *,
                            descriptor: Sequence[str] | None = None, offset: bool = True,
                            fit_samples: int | None = None,
                            validation_samples: int = VALIDATION_SAMPLES,
                            seed: int = 0) -> QuasiLPVFactorization:
    """Fit :math:`E(\\rho)\\dot x = A(\\rho)x + B(\\rho)u + c(\\rho)`, :math:`y = C(\\rho)x +
    D(\\rho)u + d(\\rho)` to ``model`` in the declared ``variables`` and measure its error.

    See the module docstring for the least-squares problem, its normalization
    :math:`E(c) = I` and the error measure.

    Parameters
    ----------
    model : SymbolicModel
        :math:`\\dot x = f(x, u)`, :math:`y = g(x, u)`; its equations must not involve its
        own parameters (its parameter list, e.g. of an equilibrium family, is ignored).
    variables : sequence of SchedulingVariable
        :math:`\\rho = \\varphi(x)` with declared ranges (checked at every sample).
    box : OperatingBox
        Where the samples are drawn (one range per state and input of ``model``).
    descriptor : sequence of str, optional
        The variables :math:`E` may depend on (default all; ``()`` for :math:`E = I`).
    offset : bool
        Fit the offsets :math:`c(\\rho)`, :math:`d(\\rho)` (default True).
    fit_samples : int, optional
        Default :data:`FIT_SAMPLES_PER_COEFFICIENT` per unknown, at least
        :data:`MIN_FIT_SAMPLES`.
    validation_samples, seed : int
        The independent validation set (:meth:`OperatingBox.validation_samples`) and the seed
        of both sets.

    Returns
    -------
    QuasiLPVFactorization
        The :class:`QuasiLPVModel`, its errors on the validation set, the fit's rank.

    Raises
    ------
    TypeError
        ``model`` not a SymbolicModel, variables not SchedulingVariable, a variable's function
        not returning a CasADi expression.
    ValueError
        A variable not a scalar function of the state alone or outside its declared range on
        the box, an unknown ``descriptor`` name, a box of the wrong size, :math:`E(\\rho)`
        singular on the declared box.

    Examples
    --------
    :math:`\\dot x_1 = x_2`, :math:`\\dot x_2 = -x_1 - x_1^2 x_2 + u` is exactly
    :math:`A(\\rho) = [0, 1; -1, -\\rho]` in :math:`\\rho = x_1^2 \\in [0, 4]` (:math:`|x_1| \\le
    2`):

    >>> import casadi as ca
    >>> model = SymbolicModel.from_function(
    ...     lambda x, u, p: ca.vertcat(x[1], -x[0] - x[0] ** 2 * x[1] + u[0]), 2, 1)
    >>> rho = SchedulingVariable("rho", lambda x: x[0] ** 2, 0.0, 4.0)
    >>> fit = quasi_lpv_factorization(model, [rho], OperatingBox([(-2, 2), (-3, 3)], [(-1, 1)]))
    >>> fit.error.max_relative < 1e-12, fit.rank == fit.coefficients
    (True, True)
    >>> bool(np.allclose(fit.quasi_lpv.matrices(rho=3.0)["A"], [[0, 1], [-1, -3]]))
    True
    >>> fit.quasi_lpv.lft().repetitions
    {'rho': 1}
    """
    variables = _as_variables(variables)
    if not isinstance(box, OperatingBox):
        raise TypeError(f"box must be an OperatingBox; got {type(box).__name__}")
    _model_function(model, variables)  # checks the model and the variables first
    box.check_model(model)
    names = [v.name for v in variables]
    in_descriptor = _descriptor_indices(descriptor, names)
    n, m = model.states.shape[0], model.inputs.shape[0]
    fixed = _fixed_columns(model, offset)
    free = [j for j in range(n) if j not in fixed]
    width = n + m + (1 if offset else 0)
    coefficients = (len(names) + 1) * width + len(in_descriptor) * len(free)
    count = _default_fit_samples(fit_samples, coefficients)
    X, U = box.fit_samples(count, seed)
    F, Y, R = _sample_data(model, variables, X, U)
    parameters = tuple(v.parameter for v in variables)
    delta = np.column_stack([(R[:, i] - q.center) / q.half_width
                             for i, q in enumerate(parameters)])
    problem = _StateFit(delta, np.hstack([X, U] + ([np.ones((count, 1))] if offset else [])),
                        F, tuple(in_descriptor), tuple(free))
    theta, rank = _least_squares(problem.features(), F)
    start = problem.from_regression(theta)
    refined = not problem.is_exact(start)
    H, E = problem.unpack(problem.refine(start) if refined else start)
    theta_y, _ = _least_squares(_linear_features(delta, X, U, offset), Y)
    output = theta_y.reshape(len(names) + 1, width, -1).transpose(0, 2, 1)
    columns = (slice(0, n), slice(n, n + m), slice(n + m, width))
    zero_offset = np.zeros((len(names) + 1, n, 1))
    stacks = [E, *(H[:, :, cols] for cols in columns)] + [output[:, :, cols] for cols in columns]
    if not offset:
        stacks[3], stacks[6] = zero_offset, np.zeros((len(names) + 1, output.shape[1], 1))
    quasi = QuasiLPVModel(variables, **{key: _raw(value, parameters)
                                        for key, value in zip(_KEYS, stacks, strict=True)})
    error, output_error = quasi.approximation_errors(model, box, validation_samples, seed)
    return QuasiLPVFactorization(quasi, error, output_error, coefficients, rank, count,
                                 tuple(free), refined)


def _family_values(family, variables, model, R) -> np.ndarray:
    """The family parameters (rows, in the model's order) of every sample's variables."""
    names = [v.name for v in variables]
    if family is None:
        missing = [p for p in model.parameter_names if p not in names]
        if missing:
            raise ValueError(f"the family parameter(s) {missing} are not among the declared "
                             f"variables {names}; pass family=rho -> parameter values")
        columns = [names.index(p) for p in model.parameter_names]
        values = R[:, columns]
        for row in values:  # names are right; check the ranges
            check_parameter_values(model.parameters, dict(zip(model.parameter_names, row,
                                                              strict=True)))
        return values
    if not callable(family):
        raise TypeError(f"family must be callable rho -> parameter values; got "
                        f"{type(family).__name__}")
    rows = []
    for row in R:
        checked = check_parameter_values(model.parameters,
                                         family(dict(zip(names, row.tolist(), strict=True))))
        rows.append([checked[p] for p in model.parameter_names])
    return np.array(rows, dtype=float).reshape(len(R), len(model.parameter_names))


def jacobian_lpv_error(model: SymbolicModel, equilibrium_state: Callable,
                       equilibrium_input: Callable, variables, box: OperatingBox, *,
                       family: Callable | None = None, samples: int = VALIDATION_SAMPLES,
                       seed: int = 0) -> ApproximationError:
    """The :class:`ApproximationError` of the Jacobian LPV along an equilibrium family.

    At each validation sample :math:`(x, u)` of ``box``, with :math:`\\rho = \\varphi(x)` and
    the family member :math:`p = \\text{family}(\\rho)`,

    .. math::

        \\hat f(x, u) = A(p)\\,(x - x_e(p)) + B(p)\\,(u - u_e(p))

    (:func:`~hinfblocks.synthesis.lpv.linearize.linearize_family`; :math:`f(x_e, u_e) = 0`)
    against :math:`f(x, u)`: the same measure on the same samples as
    :meth:`QuasiLPVModel.approximation_errors` with equal ``samples`` and ``seed``.

    Parameters
    ----------
    model : SymbolicModel
        With the family's parameters (e.g. ``r`` for the arm).
    equilibrium_state, equilibrium_input : callable
        ``p -> x_e`` and ``p -> u_e`` as for ``linearize_family``.
    variables : sequence of SchedulingVariable
        The declared variables (reported at the worst sample; ranges checked).
    box : OperatingBox
    family : callable, optional
        ``{variable: value} -> {parameter: value}``; default: the model's parameters are
        declared variables of the same name.
    samples, seed : int
        The validation set.
    """
    variables = _as_variables(variables)
    lpv = linearize_family(model, equilibrium_state, equilibrium_input)
    box.check_model(model)
    X, U = box.validation_samples(samples, seed)
    F, _, R = _sample_data(model, variables, X, U)
    P = _family_values(family, variables, model, R)
    symbols = [model.symbols[name] for name in model.parameter_names]
    members = ca.Function("family", symbols, [ca.SX(equilibrium_state(model.symbols)),
                                              ca.SX(equilibrium_input(model.symbols))])
    x_e, u_e = (np.array(out, dtype=float).T for out in members.map(len(X))(*P.T))
    A, B = (np.array(out, dtype=float) for out in lpv.function.map(len(X))(*P.T)[:2])
    n, m = X.shape[1], U.shape[1]
    A = A.reshape(n, len(X), n).transpose(1, 0, 2)
    B = B.reshape(n, len(X), m).transpose(1, 0, 2)
    predicted = np.einsum("kij,kj->ki", A, X - x_e) + np.einsum("kij,kj->ki", B, U - u_e)
    return _error_statistics("Jacobian LPV", "state derivative", F, predicted, X, U, R,
                             variables, seed)

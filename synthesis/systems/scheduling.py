"""Scheduling parameters with declared ranges, and the parameter channel of a plant.

A scheduling parameter :math:`p_i \\in [\\underline p_i, \\overline p_i]` (in the user's units)
enters the synthesis normalized,

.. math::

    p_i = c_i + h_i \\delta_i, \\qquad \\delta_i \\in [-1, 1], \\qquad
    c_i = \\tfrac12(\\underline p_i + \\overline p_i), \\quad
    h_i = \\tfrac12(\\overline p_i - \\underline p_i),

and a plant's parameter channel closes the repeated scalar block

.. math::

    w_r = \\Delta(\\delta(p))\\, z_r, \\qquad
    \\Delta = \\operatorname{diag}(\\delta_1 I_{k_1}, \\dots, \\delta_q I_{k_q}).

:class:`ParameterChannel` is the one description of that channel: the signal names, the
parameters (names and raw ranges) and the repetitions :math:`k_i`. Everything that closes,
grids or checks the channel takes raw values by name and normalizes them here. A parameter of
zero width (:math:`h_i = 0`) is a constant: :math:`\\delta_i = 0` at its only value.

Nothing here imports CasADi or a solver.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "ParameterChannel",
    "SchedulingParameter",
    "as_parameters",
    "check_parameter_values",
]


@dataclass(frozen=True)
class SchedulingParameter:
    """A named scheduling parameter with its closed range ``[lower, upper]`` (user's units).

    Examples
    --------
    >>> p = SchedulingParameter("g_over_l", 10.0, 30.0)
    >>> p.center, p.half_width, p.normalize(25.0), p.denormalize(-1.0)
    (20.0, 10.0, 0.5, 10.0)
    """

    name: str
    lower: float
    upper: float

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ValueError(f"a parameter name must be an identifier; got {self.name!r}")
        lower, upper = float(self.lower), float(self.upper)
        if not (math.isfinite(lower) and math.isfinite(upper) and lower <= upper):
            raise ValueError(
                f"parameter {self.name!r} needs a finite range lower <= upper; "
                f"got [{self.lower}, {self.upper}]"
            )
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)

    @property
    def center(self) -> float:
        """:math:`c = (\\underline p + \\overline p) / 2`."""
        return 0.5 * (self.lower + self.upper)

    @property
    def half_width(self) -> float:
        """:math:`h = (\\overline p - \\underline p) / 2` (0: a constant)."""
        return 0.5 * (self.upper - self.lower)

    def check(self, value) -> float:
        """``value`` as a float, or a ValueError naming the parameter and its range."""
        value = float(value)
        if not (self.lower <= value <= self.upper):
            raise ValueError(
                f"parameter {self.name!r} = {value!r} is outside its range "
                f"[{self.lower}, {self.upper}]"
            )
        return value

    def saturate(self, value) -> float:
        """``value`` clipped to ``[lower, upper]``."""
        return min(max(float(value), self.lower), self.upper)

    def normalize(self, value) -> float:
        """:math:`\\delta = (p - c) / h` of a raw value in range (0 for a constant)."""
        value = self.check(value)
        return (value - self.center) / self.half_width if self.half_width > 0 else 0.0

    def denormalize(self, delta) -> float:
        """:math:`p = c + h \\delta`; exactly the declared ends at :math:`\\delta = \\pm 1`, and
        kept inside the range despite rounding for :math:`|\\delta| \\le 1`."""
        delta = float(delta)
        if delta in (-1.0, 1.0):
            return self.upper if delta > 0 else self.lower
        value = self.center + self.half_width * delta
        return self.saturate(value) if abs(delta) <= 1 else value


def as_parameters(parameters) -> tuple[SchedulingParameter, ...]:
    """Parameters from a sequence of :class:`SchedulingParameter` or ``{name: (lower, upper)}``.

    Raises a ValueError when two parameters share a name, a TypeError for anything else.
    """
    if isinstance(parameters, Mapping):
        parameters = [SchedulingParameter(name, *bounds) for name, bounds in parameters.items()]
    parameters = tuple(parameters)
    for q in parameters:
        if not isinstance(q, SchedulingParameter):
            raise TypeError("parameters must be SchedulingParameter objects or a "
                            f"{{name: (lower, upper)}} mapping; got {type(q).__name__}")
    names = [p.name for p in parameters]
    if len(set(names)) != len(names):
        raise ValueError(f"parameter names must be unique; got {names}")
    return parameters


def check_parameter_values(parameters: Sequence[SchedulingParameter], values) -> dict:
    """Validate a ``{name: value}`` mapping against named, ranged parameters.

    Raises a ValueError naming any unknown or missing parameter, or a value
    outside its range; returns the values as floats in declaration order.
    """
    values = dict(values)
    known = [p.name for p in parameters]
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ValueError(f"unknown scheduling parameter(s) {unknown}; the parameters are {known}")
    missing = [name for name in known if name not in values]
    if missing:
        raise ValueError(f"missing value(s) for scheduling parameter(s) {missing}")
    return {p.name: p.check(values[p.name]) for p in parameters}


@dataclass(frozen=True)
class ParameterChannel:
    """The parameter channel ``w_r = Δ(δ(p)) z_r`` of a plant or a scheduled controller.

    Parameters
    ----------
    parameters : sequence of SchedulingParameter or {name: (lower, upper)}
        The scheduling parameters with their declared (raw) ranges.
    repetitions : sequence of int
        :math:`k_i \\ge 0` per parameter; :math:`\\Delta = \\operatorname{diag}(\\delta_i
        I_{k_i})` has size :math:`\\sum k_i \\ge 1`.
    output, input : str
        The signal names of :math:`z_r` (an output of the plant) and :math:`w_r` (an input).

    Examples
    --------
    >>> channel = ParameterChannel({"g_over_l": (10.0, 30.0)}, (1,))
    >>> channel.delta({"g_over_l": 15.0})
    array([[-0.5]])
    >>> ParameterChannel.normalized((2,)).parameters[0]
    SchedulingParameter(name='p1', lower=-1.0, upper=1.0)
    """

    parameters: tuple[SchedulingParameter, ...]
    repetitions: tuple[int, ...]
    output: str = "z_r"
    input: str = "w_r"

    def __post_init__(self):
        parameters = as_parameters(self.parameters)
        reps = tuple(np.atleast_1d(np.asarray(self.repetitions)).tolist())
        if len(reps) != len(parameters) or any(int(k) != k or k < 0 for k in reps) \
                or sum(reps) < 1:
            raise ValueError(
                f"repetitions must be one non-negative integer k_i per parameter "
                f"({[q.name for q in parameters]}), summing to at least 1; got {self.repetitions!r}"
            )
        for name in (self.output, self.input):
            if not isinstance(name, str) or not name:
                raise ValueError(f"channel signal names must be non-empty strings; got {name!r}")
        object.__setattr__(self, "parameters", parameters)
        object.__setattr__(self, "repetitions", tuple(int(k) for k in reps))

    @classmethod
    def normalized(cls, repetitions, names: Sequence[str] | None = None, output: str = "z_r",
                   input: str = "w_r") -> ParameterChannel:
        """A channel whose parameters are already normalized to :math:`[-1, 1]`.

        ``names`` default to ``p1, p2, ...``; then :math:`\\delta_i = p_i`.
        """
        reps = tuple(np.atleast_1d(np.asarray(repetitions)).tolist())
        names = [f"p{i + 1}" for i in range(len(reps))] if names is None else list(names)
        return cls(tuple(SchedulingParameter(n, -1.0, 1.0) for n in names), reps, output, input)

    def renamed(self, output: str, input: str) -> ParameterChannel:
        """The same parameters and repetitions on other signal names."""
        return ParameterChannel(self.parameters, self.repetitions, output, input)

    @property
    def names(self) -> tuple[str, ...]:
        """The parameter names in declaration order."""
        return tuple(q.name for q in self.parameters)

    @property
    def n_parameters(self) -> int:
        return len(self.parameters)

    @property
    def size(self) -> int:
        """:math:`\\sum_i k_i`, the size of :math:`\\Delta` (of ``z_r`` and of ``w_r``)."""
        return sum(self.repetitions)

    @property
    def groups(self) -> np.ndarray:
        """Parameter index of each channel of :math:`\\Delta`."""
        return np.repeat(np.arange(self.n_parameters), self.repetitions)

    @property
    def ranges(self) -> dict[str, tuple[float, float]]:
        """``{name: (lower, upper)}`` in raw units."""
        return {q.name: (q.lower, q.upper) for q in self.parameters}

    def values(self, values) -> dict[str, float]:
        """Raw values as a checked ``{name: value}`` dict.

        ``values`` is a mapping by name, or (convenience) a scalar or sequence in
        declaration order.
        """
        if not isinstance(values, Mapping):
            flat = np.atleast_1d(np.asarray(values, dtype=float)).ravel()
            if flat.size != self.n_parameters:
                raise ValueError(f"expected {self.n_parameters} value(s) for the parameters "
                                 f"{list(self.names)}; got {flat.size}")
            values = dict(zip(self.names, flat.tolist(), strict=True))
        return check_parameter_values(self.parameters, values)

    def normalize(self, values) -> np.ndarray:
        """:math:`\\delta` (in declaration order) of raw values (see :meth:`values`)."""
        checked = self.values(values)
        return np.array([q.normalize(checked[q.name]) for q in self.parameters])

    def denormalize(self, delta) -> dict[str, float]:
        """Raw ``{name: c_i + h_i δ_i}`` of a normalized vector :math:`\\delta`."""
        delta = self._delta_vector(delta)
        return {q.name: q.denormalize(d) for q, d in zip(self.parameters, delta, strict=True)}

    def delta(self, values) -> np.ndarray:
        """:math:`\\Delta(\\delta(p))` at raw values (names and ranges checked)."""
        return self.normalized_delta(self.normalize(values))

    def normalized_delta(self, delta) -> np.ndarray:
        """:math:`\\operatorname{diag}(\\delta_i I_{k_i})` of a normalized :math:`\\delta`."""
        return np.diag(np.repeat(self._delta_vector(delta), self.repetitions))

    def _delta_vector(self, delta) -> np.ndarray:
        delta = np.atleast_1d(np.asarray(delta, dtype=float)).ravel()
        if delta.size != self.n_parameters:
            raise ValueError(f"expected {self.n_parameters} normalized value(s) for the "
                             f"parameters {list(self.names)}; got {delta.size}")
        return delta

    def normalized_grid(self, points: int, radius: float = 1.0) -> np.ndarray:
        """A tensor grid of ``points`` values per parameter of :math:`\\delta \\in
        [-\\rho, \\rho]^q`, shape ``(points**q, q)``; a constant parameter has only 0."""
        axes = [np.linspace(-radius, radius, points) if q.half_width > 0 else np.zeros(1)
                for q in self.parameters]
        return np.array(list(itertools.product(*axes)))

    def grid(self, points: int, radius: float = 1.0) -> np.ndarray:
        """:meth:`normalized_grid` in raw units, :math:`p_i = c_i + h_i \\delta_i`."""
        delta = self.normalized_grid(points, radius)
        return np.array([[q.denormalize(d) for q, d in zip(self.parameters, row, strict=True)]
                         for row in delta])

    def to_dict(self) -> dict:
        """JSON-ready: the signal names, the parameters with their raw ranges, the :math:`k_i`."""
        return {"output": self.output, "input": self.input,
                "parameters": [{"name": q.name, "lower": q.lower, "upper": q.upper}
                               for q in self.parameters],
                "repetitions": list(self.repetitions)}

    @classmethod
    def from_dict(cls, data: Mapping) -> ParameterChannel:
        """Inverse of :meth:`to_dict`."""
        parameters = tuple(SchedulingParameter(q["name"], q["lower"], q["upper"])
                           for q in data["parameters"])
        return cls(parameters, tuple(data["repetitions"]), data.get("output", "z_r"),
                   data.get("input", "w_r"))

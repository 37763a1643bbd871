"""One result shape for every design, and strict-JSON conversion.

Every synthesis function of :mod:`hinfblocks.synthesis` (static output
feedback, robust SOF, full-order H∞, robust LTI, LFT gain scheduling) returns
a subclass of :class:`Design`: the controller, the level it was designed for,
the value an independent NumPy/SciPy check found, the verdicts, the poles, the
solver statistics, the design time, the closed loop and notes. Subclasses add
what only their method has (GKYP certificates, frozen-parameter grids, ...).

:func:`jsonable` turns results (and anything made of arrays, numbers, complex
poles, dataclasses and mappings) into strict JSON values: no NaN or Infinity,
which become ``None``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .inputs import is_integer
from .lmi.sdp import SolverStats
from .systems.lti import StateSpace

__all__ = ["Design", "jsonable"]

#: Arrays with more entries than this are summarized by their shape in ``repr``.
REPR_MAX_ENTRIES = 8


def jsonable(value: Any) -> Any:
    """``value`` as strict JSON data (``json.dumps(..., allow_nan=False)`` accepts it).

    Arrays become nested lists, complex numbers ``[re, im]`` pairs, dataclasses
    and objects with ``to_dict()`` dictionaries, non-finite floats ``None``.

    Examples
    --------
    >>> jsonable({"peak": float("inf"), "poles": np.array([-1 + 2j])})
    {'peak': None, 'poles': [[-1.0, 2.0]]}
    """
    if value is None or isinstance(value, (bool, str)):
        return value
    if is_integer(value):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, (complex, np.complexfloating)):
        return [jsonable(float(value.real)), jsonable(float(value.imag))]
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.ndarray):
        return [jsonable(v) for v in value.tolist()] if value.ndim else jsonable(value.item())
    if hasattr(value, "to_dict") and callable(value.to_dict):
        return jsonable(value.to_dict())
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    raise TypeError(f"cannot convert {type(value).__name__} to JSON")


def _short(value: Any) -> str:
    if isinstance(value, np.ndarray) and value.size > REPR_MAX_ENTRIES:
        return f"<array {value.shape}>"
    if isinstance(value, np.ndarray):
        return np.array2string(value, precision=4, separator=", ", max_line_width=10_000)
    shape = getattr(value, "shape", None)
    return f"<{type(value).__name__} {shape}>" if shape is not None else f"<{type(value).__name__}>"


@dataclass(frozen=True, kw_only=True)
class Design:
    """The verified result of a controller synthesis (common to every method).

    Attributes
    ----------
    controller : ndarray or StateSpace or ScheduledController
        The controller: a static gain :math:`K` (``u = K y``), an LTI system
        from measurement to control, or an LFT-scheduled controller.
    method : str
        The synthesis method that produced it.
    design_level : float
        The bound :math:`\\gamma` the controller was designed for and that its
        certificates claim.
    verified_value : float
        The value an independent NumPy/SciPy check found (a level-set band
        peak, a frozen-parameter worst norm), at most ``design_level`` when
        ``certified``.
    certified : bool
        Every certificate re-checked strictly in NumPy.
    stable : bool
        Every closed-loop pole inside the stability region with margin.
    poles : ndarray
        Closed-loop poles (complex; :math:`s` in continuous time, :math:`z` in
        discrete time), sorted by real part.
    solver_stats : SolverStats
        Every SDP solved for this design.
    design_time : float
        Wall time of the whole design, verification included (s).
    closed_loop : object
        The closed loop on the remaining named signals (a
        :class:`~hinfblocks.synthesis.systems.plant.GeneralizedPlant` or
        :class:`~hinfblocks.synthesis.systems.lti.StateSpace`).
    notes : tuple of str
        Caveats found on the way (relaxations, fall-backs, ill-conditioning).
    """

    controller: Any
    method: str
    design_level: float
    verified_value: float
    certified: bool
    stable: bool
    poles: np.ndarray
    solver_stats: SolverStats
    design_time: float
    closed_loop: Any
    notes: tuple[str, ...] = ()

    #: Fields shown by :meth:`summary` and exported by :meth:`to_dict`, besides
    #: the common ones; subclasses extend it.
    extra_summary_fields = ()

    def controller_system(self) -> StateSpace:
        """The controller as an LTI :class:`StateSpace` from measurement to control.

        A static gain :math:`u = K y` becomes a system with no states and :math:`D = K`
        (in the closed loop's domain: with its sample time when the design is discrete);
        an LTI controller is returned as it is. A scheduled controller is not LTI: freeze
        it at parameter values first (``design.controller.frozen(p)``).

        Raises
        ------
        TypeError
            For a controller that is neither a gain matrix nor a :class:`StateSpace`.
        """
        controller = self.controller
        if isinstance(controller, StateSpace):
            return controller
        if isinstance(controller, np.ndarray) and controller.ndim == 2:
            return StateSpace.static(controller, self._closed_loop_dt())
        freeze = (": freeze it at parameter values, design.controller.frozen(p), to get one"
                  if callable(getattr(controller, "frozen", None)) else "")
        raise TypeError(f"the {type(self).__name__}'s controller is a "
                        f"{type(controller).__name__}, not an LTI system{freeze}")

    def _closed_loop_dt(self) -> float | None:
        """The design's sample time (s): a ``sample_time`` field, else the closed loop's ``dt``."""
        if getattr(self, "sample_time", None) is not None:
            return self.sample_time
        system = getattr(self.closed_loop, "system", self.closed_loop)
        return system.dt if isinstance(system, StateSpace) else None

    def to_control(self):
        """The controller as a python-control ``StateSpace`` (see :meth:`controller_system`)."""
        return self.controller_system().to_control()

    def to_scipy(self):
        """The controller as a SciPy ``StateSpace`` (see :meth:`controller_system`)."""
        return self.controller_system().to_scipy()

    def summary(self) -> str:
        """A few lines: method, levels, verdicts, slowest pole, solver work, time, notes."""
        poles = np.asarray(self.poles)
        slowest = poles[np.argmax(poles.real)] if poles.size else None
        stats = self.solver_stats
        lines = [
            f"{type(self).__name__} ({self.method}): design level {self.design_level:.6g}, "
            f"verified {self.verified_value:.6g}",
            f"  certified {self.certified}, stable {self.stable}, {poles.size} poles"
            + (f", slowest {slowest:.4g}" if slowest is not None else ""),
            f"  {stats.n_sdp} SDPs ({stats.solver_time:.3g} s in the solver), "
            f"design time {self.design_time:.3g} s",
        ]
        for name in self.extra_summary_fields:
            lines.append(f"  {name}: {_short(getattr(self, name))}"
                         if isinstance(getattr(self, name), np.ndarray)
                         else f"  {name}: {getattr(self, name)}")
        lines += [f"  note: {note}" for note in self.notes]
        return "\n".join(lines)

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(method={self.method!r}, "
                f"design_level={self.design_level:.6g}, verified_value={self.verified_value:.6g}, "
                f"certified={self.certified}, stable={self.stable}, "
                f"controller={_short(self.controller)})")

    def to_dict(self) -> dict:
        """The common fields (and ``extra_summary_fields``) as strict JSON data."""
        out = {
            "type": type(self).__name__,
            "method": self.method,
            # a gain matrix, a StateSpace's fields (A, B, C, D, dt), or the controller's to_dict()
            "controller": jsonable(self.controller),
            "design_level": jsonable(self.design_level),
            "verified_value": jsonable(self.verified_value),
            "certified": bool(self.certified),
            "stable": bool(self.stable),
            "poles": jsonable(np.asarray(self.poles)),
            "solver_stats": jsonable(self.solver_stats.summary()),
            "design_time": jsonable(self.design_time),
            "notes": list(self.notes),
        }
        for name in self.extra_summary_fields:
            out[name] = jsonable(getattr(self, name))
        return out

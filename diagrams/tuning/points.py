"""Where a tuning goal injects and measures in a diagram, and which blocks it tunes.

Names, resolved in a built :class:`~pydrake.systems.framework.Diagram`:

- a subsystem's name at any depth (``"controller"``), or its path from the diagram
  (``"loop/controller"``): a tunable block, or an
  :class:`~hinfblocks.blocks.tunable.AnalysisPoint` (inject at it, measure at it);
- an exported input port of the diagram (inject there: the signal is added to the port's
  value) or an exported output port (measure there);
- ``"block.port"``: the output port ``port`` of the subsystem ``block`` (measure there).
"""

from __future__ import annotations

from dataclasses import dataclass

from pydrake.systems.framework import Diagram, System

from ...blocks.tunable import AnalysisPoint_, TunableController_, TunableGain_

__all__ = ["Point", "find_system", "resolve_point", "resolve_tunable"]


def _walk(diagram: Diagram, prefix: str = ""):
    """``(path, system)`` of every subsystem of ``diagram``, depth first."""
    for system in diagram.GetSystems():
        path = f"{prefix}{system.get_name()}"
        yield path, system
        if isinstance(system, Diagram):
            yield from _walk(system, path + "/")


def _is_instance(system: System, template) -> bool:
    """Whether ``system`` is the TemplateSystem ``template`` for some scalar type."""
    return template.is_subclass_of_instantiation(type(system)) is not None


def find_system(diagram: Diagram, name: str) -> tuple[str, System] | None:
    """``(path, system)`` of the subsystem called ``name`` (a name or a path), or None.

    Raises ValueError if a bare name matches several subsystems (give its path).
    """
    found = [(path, system) for path, system in _walk(diagram)
             if path == name or (("/" not in name) and system.get_name() == name)]
    if len(found) > 1:
        raise ValueError(f"several subsystems are called {name!r}: "
                         f"{[path for path, _ in found]}; give its path")
    return found[0] if found else None


def system_at(diagram: Diagram, path: str) -> System:
    """The subsystem at ``path`` (from :func:`find_system`) in ``diagram`` or a scalar-converted
    copy of it (same names)."""
    return find_system(diagram, path)[1]


@dataclass(frozen=True)
class Point:
    """A resolved point: ``kind`` is ``"analysis"`` (an AnalysisPoint at ``path``),
    ``"input"`` / ``"output"`` (an exported port of the diagram) or ``"port"`` (the output
    port ``port`` of the subsystem at ``path``); ``size`` the signal's."""

    name: str
    kind: str
    size: int
    path: str = ""
    port: str = ""

    @property
    def injects(self) -> bool:
        return self.kind in ("analysis", "input")


def _available(diagram: Diagram) -> str:
    points = [path for path, system in _walk(diagram) if _is_instance(system, AnalysisPoint_)]
    inputs = [diagram.get_input_port(i).get_name() for i in range(diagram.num_input_ports())]
    outputs = [diagram.get_output_port(i).get_name() for i in range(diagram.num_output_ports())]
    return (f"analysis points {points}, exported inputs {inputs}, exported outputs {outputs}, "
            "or 'block.port' for a subsystem's output port")


def resolve_point(diagram: Diagram, name: str, inject: bool) -> Point:
    """The :class:`Point` called ``name``; ``inject``: it must take an injected signal.

    Raises ValueError naming what exists when there is no such point, or when a measurement
    only point (an exported output, a subsystem port) is asked to inject.
    """
    if not isinstance(name, str) or not name:
        raise TypeError(f"a point is named by a non-empty string; got {name!r}")
    found = find_system(diagram, name)
    if found is not None and _is_instance(found[1], AnalysisPoint_):
        return Point(name, "analysis", found[1].size, path=found[0])
    if diagram.HasInputPort(name):
        return Point(name, "input", diagram.GetInputPort(name).size())
    point = None
    if diagram.HasOutputPort(name):
        point = Point(name, "output", diagram.GetOutputPort(name).size())
    elif "." in name:
        block, port = name.rsplit(".", 1)
        owner = find_system(diagram, block)
        if owner is not None and owner[1].HasOutputPort(port):
            point = Point(name, "port", owner[1].GetOutputPort(port).size(), owner[0], port)
    if point is None:
        raise ValueError(f"no point {name!r} in the diagram; it has {_available(diagram)}")
    if inject:
        raise ValueError(f"{name!r} is a measurement point (an output); a goal's source must "
                         f"inject: an AnalysisPoint or an exported input ({_available(diagram)})")
    return point


def is_gain(system: System) -> bool:
    """Whether ``system`` is a :class:`~hinfblocks.blocks.tunable.TunableGain`."""
    return _is_instance(system, TunableGain_)


def is_tunable(system: System) -> bool:
    """Whether ``system`` is a :class:`~hinfblocks.blocks.tunable.TunableGain` or
    :class:`~hinfblocks.blocks.tunable.TunableController` (any scalar type)."""
    return _is_instance(system, TunableGain_) or _is_instance(system, TunableController_)


def resolve_tunable(diagram: Diagram, name: str) -> tuple[str, System]:
    """``(path, block)`` of the tunable block called ``name``, or a ValueError naming the
    tunable blocks the diagram has."""
    if not isinstance(name, str) or not name:
        raise TypeError(f"a tunable block is named by a non-empty string; got {name!r}")
    found = find_system(diagram, name)
    if found is None or not is_tunable(found[1]):
        tunable = [path for path, system in _walk(diagram) if is_tunable(system)]
        what = "no subsystem" if found is None else \
            f"{type(found[1]).__name__} (not a tunable block)"
        raise ValueError(f"{name!r} is {what} in the diagram; its tunable blocks are {tunable}")
    return found

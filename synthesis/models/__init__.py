"""The applications: each paper's model, plants, problems and published data, in one place.

``sea`` (Yu & Zou 2019, the cable-driven SEA), ``arm`` (Yu & Chen 2002, the two-link
direct-drive arm) and ``compleib`` (the COMPleib benchmark problems, read from a file the
caller names). A new plant goes in a module or subpackage of its own here; the engine
(:mod:`~hinfblocks.synthesis.systems`, ``lmi``, ``sof``, ``hinf``, ``lpv``) never imports it.
"""

from .._lazy import lazy_exports

_SOURCES = {
    ".arm": ("",),
    ".sea": ("",),
    ".compleib": ("compleib_plant", "compleib_problem", "load_compleib"),
}

#: Every name of ``_SOURCES`` (a submodule listed with ``""`` exports itself).
__all__ = [name or module.lstrip(".") for module, names in _SOURCES.items() for name in names]

__getattr__, __dir__ = lazy_exports(__name__, _SOURCES)

"""Lazy package exports: a name of a package's ``__all__`` is imported from its submodule on
first use (PEP 562), so that importing one module (a model's equations, say) does not import
the solvers behind the rest of the package."""

from __future__ import annotations

import importlib


def lazy_exports(package: str, sources: dict[str, tuple[str, ...]]):
    """``(__getattr__, __dir__)`` for ``package`` exporting ``sources``.

    ``sources`` maps a relative submodule (``".lti"``) to the names it provides; the
    name ``""`` of a submodule (``{".sof": ("",)}``) exports the submodule itself.
    """
    where = {}
    for module, names in sources.items():
        for name in names:
            where[name or module.lstrip(".")] = (module, bool(name))

    def __getattr__(name):
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        module, attribute = where[name]
        value = importlib.import_module(module, package)
        value = getattr(value, name) if attribute else value
        globals_of_package = importlib.import_module(package).__dict__
        globals_of_package[name] = value
        return value

    def __dir__():
        return sorted(set(importlib.import_module(package).__dict__) | set(where))

    return __getattr__, __dir__

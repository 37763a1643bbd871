"""The front doors: every name in each package's ``__all__`` imports and is documented.

The README's layout table lists the same subpackages (checked here too), and
the doctests of the main entry points run (``test_doctests.py``).
"""

from __future__ import annotations

import importlib
import inspect
import re
from pathlib import Path

import pytest

#: The packages whose ``__all__`` is public API (the front doors and their subpackages).
FRONT_DOORS = [
    "hinfblocks.synthesis",
    "hinfblocks.synthesis.systems",
    "hinfblocks.synthesis.lmi",
    "hinfblocks.synthesis.sof",
    "hinfblocks.synthesis.hinf",
    "hinfblocks.synthesis.lpv",
    "hinfblocks.synthesis.structured",
    "hinfblocks.synthesis.models",
    "hinfblocks.synthesis.models.sea",
    "hinfblocks.synthesis.models.arm",
    "hinfblocks.blocks",
    "hinfblocks.diagrams",
]
#: Shortest docstring accepted as documentation (a real summary sentence).
MIN_DOC_CHARS = 20
README = Path(__file__).resolve().parents[1] / "README.md"


def _public(module_name):
    module = importlib.import_module(module_name)
    names = getattr(module, "__all__", None)
    assert names, f"{module_name} has no __all__"
    return module, names


def _sources(module):
    """The source texts of ``module`` and, for a package, of every module below it."""
    root = Path(module.__file__)
    return [root.read_text(encoding="utf-8")] + (
        [p.read_text(encoding="utf-8") for p in root.parent.rglob("*.py")]
        if root.name == "__init__.py" else [])


def _constant_is_documented(module, name):
    pattern = re.compile(rf"^#:.*\n(?:#:.*\n)*{re.escape(name)}\b[^\n=]*=", flags=re.M)
    return any(pattern.search(text) for text in _sources(module))


@pytest.mark.parametrize("module_name", FRONT_DOORS)
def test_every_exported_name_imports_and_has_a_docstring(module_name):
    module, names = _public(module_name)
    assert len(set(names)) == len(names), f"{module_name}.__all__ repeats a name"
    undocumented = []
    for name in names:
        obj = getattr(module, name)  # AttributeError = a name in __all__ that is not there
        if inspect.ismodule(obj):
            continue
        if not (inspect.isclass(obj) or callable(obj)):
            # a constant: documented by a ``#:`` comment where it is assigned
            if not _constant_is_documented(module, name):
                undocumented.append(name)
            continue
        doc = inspect.getdoc(obj) or ""
        # dataclasses without a docstring get "Name(field, ...)" generated: not documentation
        generated = inspect.isclass(obj) and doc.startswith(f"{obj.__name__}(")
        if len(doc) < MIN_DOC_CHARS or generated:
            undocumented.append(name)
    assert not undocumented, f"{module_name}: no docstring on {undocumented}"


def test_version_is_available_at_run_time():
    from importlib.metadata import version

    import hinfblocks.blocks
    import hinfblocks.diagrams
    import hinfblocks.synthesis

    expected = version("hinfblocks")
    assert re.fullmatch(r"\d+\.\d+\.\d+.*", expected)
    for package in (hinfblocks.synthesis, hinfblocks.blocks, hinfblocks.diagrams):
        assert package.__version__ == expected


def test_the_readme_layout_table_names_every_subpackage():
    """The README's layout table, the synthesis subpackages on disk and the subpackages in
    ``hinfblocks.synthesis.__all__`` are the same set."""
    text = README.read_text(encoding="utf-8")
    listed = set(re.findall(r"^\| `synthesis/([a-z_]+)/` \|", text, flags=re.M))
    synthesis_dir = Path(importlib.import_module("hinfblocks.synthesis").__file__).parent
    present = {p.name for p in synthesis_dir.iterdir() if (p / "__init__.py").is_file()}
    module, names = _public("hinfblocks.synthesis")
    exported = {name for name in names if inspect.ismodule(getattr(module, name))}
    assert listed == present == exported


def test_the_synthesis_front_door_reaches_a_design_in_one_import():
    """A plain SOF design needs only ``hinfblocks.synthesis`` (issue 9: it took seven imports)."""
    import numpy as np

    import hinfblocks.synthesis as hs

    plant = hs.GeneralizedPlant.from_blocks(
        [[0.0, 1.0], [-2.0, -0.5]], B={"w": [[0.0], [1.0]], "u": [[0.0], [1.0]]},
        C={"z": [[1.0, 0.0], [0.0, 0.0]], "y": [[1.0, 0.0]]}, D={("z", "u"): [[0.0], [0.1]]},
        inputs=[("w", 1), ("u", 1)], outputs=[("z", 2), ("y", 1)],
    )
    problem = hs.SofProblem(plant, hs.GainBound("z", "w", hs.FrequencyRange.full()))
    design = hs.refined_synthesis(problem)
    assert isinstance(design, hs.Design)
    assert design.certified and design.stable
    assert design.verified_value <= design.design_level
    # independent of the level-set check: a dense grid of the closed loop stays below the bound
    closed = hs.lft_lower(plant, np.asarray(design.controller)).system
    omega = np.logspace(-3, 3, 4000)
    grid_peak = max(np.linalg.norm(closed.evaluate(1j * w), 2) for w in omega)
    assert grid_peak <= design.design_level * (1 + 1e-9)

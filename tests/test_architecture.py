"""The layering the README's layout table promises, read from the import statements.

The engine (``synthesis`` except ``synthesis/models``) never imports Drake, a model, the
simulation side or the CLI; ``models`` never imports Drake or the simulation side; ``blocks``
never imports ``diagrams`` or ``cli``; ``diagrams`` never imports ``cli``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ENGINE = ["synthesis/systems", "synthesis/lmi", "synthesis/sof", "synthesis/hinf",
          "synthesis/lpv", "synthesis/structured", "synthesis/results.py", "synthesis/errors.py"]
#: Folder (or file) -> import targets it must not reach (dotted prefixes after resolution).
FORBIDDEN = {
    **{part: ("pydrake", "hinfblocks.synthesis.models", "hinfblocks.blocks",
              "hinfblocks.diagrams", "hinfblocks.cli") for part in ENGINE},
    "synthesis/models": ("pydrake", "hinfblocks.blocks", "hinfblocks.diagrams", "hinfblocks.cli"),
    "blocks": ("hinfblocks.diagrams", "hinfblocks.cli"),
    "diagrams": ("hinfblocks.cli",),
}
PACKAGE_OF = {"synthesis": "hinfblocks.synthesis", "blocks": "hinfblocks.blocks",
              "diagrams": "hinfblocks.diagrams", "cli": "hinfblocks.cli"}


def _module_name(path: Path) -> list[str]:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    parts[0] = PACKAGE_OF[parts[0]]
    return parts if parts[-1] != "__init__" else parts[:-1]


def _imports(path: Path, source: str | None = None):
    """Every absolute module name ``path`` (or ``source`` placed there) imports, relative
    imports resolved."""
    here = _module_name(path)
    package = here if path.name == "__init__.py" else here[:-1]
    source = path.read_text(encoding="utf-8") if source is None else source
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                yield node.module
                continue
            base = ".".join(package[: len(package) - node.level + 1])
            yield f"{base}.{node.module}" if node.module else base
            if node.module is None:  # from . import x
                yield from (f"{base}.{alias.name}" for alias in node.names)


def _files(part: str):
    target = ROOT / part
    return [target] if target.suffix == ".py" else sorted(target.rglob("*.py"))


@pytest.mark.parametrize("part", sorted(FORBIDDEN))
def test_layers_import_only_downwards(part):
    files = _files(part)
    assert files, f"{part} holds no Python files"
    violations = [f"{path.relative_to(ROOT)} imports {name}"
                  for path in files for name in _imports(path)
                  if name.split(".")[0] in ("pydrake", "hinfblocks")
                  and name.startswith(FORBIDDEN[part])]
    assert not violations, violations


def test_the_checker_sees_a_violation():
    """The check above can fail: a relative import of a model from the engine is resolved
    to the forbidden name."""
    path = ROOT / "synthesis" / "sof" / "refine.py"
    source = path.read_text(encoding="utf-8") + "\nfrom ..models.sea import model\n"
    names = set(_imports(path, source))
    assert "hinfblocks.synthesis.models.sea" in names
    assert any(name.startswith(FORBIDDEN["synthesis/sof"]) for name in names)

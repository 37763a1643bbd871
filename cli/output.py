"""Where the command line writes: paths checked before the work, files written atomically.

Every file a command writes (reports, JSON, figures) goes through
:class:`OutputFiles`:

* the paths are checked when it is made, before any long computation: the
  folder exists or can be created, is a folder, a file can be created in it,
  and no target name is an existing folder;
* inside ``with outputs:`` every file is written into a hidden staging folder
  next to its target; on a normal exit each one replaces its target with
  ``os.replace`` (atomic on one file system), on any exception
  (``KeyboardInterrupt`` included) the staging folder and any folder made for
  the output are removed. A failed or interrupted run leaves nothing behind,
  and never a half-written file.

JSON is written strictly (:func:`strict_json`): a non-finite number becomes
``null`` and its dictionary gets a ``<key>_null_reason`` entry saying what it
was, so that strict parsers accept every file and every ``--json`` output.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["OutputError", "OutputFiles", "strict_data", "strict_json"]

#: Resolution of every figure the command line writes, dots per inch.
FIGURE_DPI = 110

#: Prefix of the staging folders (hidden, so a listing of the output shows none of them).
STAGING_PREFIX = ".hinfblocks-staging-"


class OutputError(ValueError):
    """An output path that cannot be written: the message names the path and the reason."""


def _reason(error: OSError) -> str:
    return error.strerror or type(error).__name__


class OutputFiles:
    """The files one command writes into one folder, checked now and committed together.

    Parameters
    ----------
    directory : str or Path
        The output folder (created when missing, with its parents).
    names : sequence of str
        The file names the command will write there (plain names, no folders).

    Raises
    ------
    OutputError
        ``directory`` is an existing file, cannot be created or written, or a
        name is an existing folder.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> outputs = OutputFiles(folder, ["a.txt"])
    >>> with outputs:
    ...     path = outputs.write_text("a.txt", "hello")
    >>> (folder / "a.txt").read_text()
    'hello'
    """

    def __init__(self, directory, names):
        self.directory = Path(directory)
        self.names = tuple(names)
        for name in self.names:
            if Path(name).name != name or name in ("", ".", ".."):
                raise ValueError(f"output names must be plain file names; got {name!r}")
        self._staging: Path | None = None
        self._created: list[Path] = []
        self._check()

    @classmethod
    def for_file(cls, path, suffix: str | None = None) -> OutputFiles:
        """One file, ``path``; with ``suffix`` (e.g. ``".png"``) a name without one gets it.

        A name with another extension is rejected (the format follows the
        extension). The name actually written is :attr:`target` of the only file.
        """
        text = str(path)
        path = Path(path)
        if text in ("", ".") or path.name in ("", "..") or text.endswith(os.sep):
            raise OutputError(f"{text!r} is not a file name")
        if path.is_dir():
            raise OutputError(f"{path}: is a folder; give a file name")
        if suffix is not None:
            if path.suffix == "":
                path = path.with_name(path.name + suffix)
            elif path.suffix.lower() != suffix:
                raise OutputError(f"{path}: expected a {suffix} file name; got {path.suffix!r}")
        return cls(path.parent, [path.name])

    @property
    def targets(self) -> dict[str, Path]:
        """Where each name ends up after the commit."""
        return {name: self.directory / name for name in self.names}

    @property
    def target(self) -> Path:
        """The only target of a one-file output (:meth:`for_file`)."""
        if len(self.names) != 1:
            raise ValueError(f"{len(self.names)} outputs; ask targets[name] for one of them")
        return self.directory / self.names[0]

    def _missing_directories(self) -> list[Path]:
        missing, folder = [], self.directory
        while not folder.exists() and folder != folder.parent:
            missing.append(folder)
            folder = folder.parent
        return missing[::-1]

    def _make_directories(self) -> list[Path]:
        if self.directory.exists() and not self.directory.is_dir():
            raise OutputError(f"{self.directory}: exists and is not a folder")
        created = []
        try:
            for folder in self._missing_directories():
                folder.mkdir()
                created.append(folder)
        except OSError as error:
            self._remove_directories(created)
            raise OutputError(f"cannot create the output folder {self.directory}: "
                              f"{_reason(error)}") from error
        return created

    @staticmethod
    def _remove_directories(created) -> None:
        for folder in reversed(created):
            try:
                folder.rmdir()
            except OSError:  # not empty any more: someone else wrote there; keep it
                return

    def _check(self) -> None:
        created = self._make_directories()
        try:
            for name, target in self.targets.items():
                if target.is_dir():
                    raise OutputError(f"{target}: is a folder; cannot write the file {name} there")
            try:
                Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=self.directory)).rmdir()
            except OSError as error:
                raise OutputError(f"cannot write in {self.directory}: {_reason(error)}") from error
        finally:
            self._remove_directories(created)

    def __enter__(self) -> OutputFiles:
        self._created = self._make_directories()
        try:
            self._staging = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=self.directory))
        except OSError as error:
            self._remove_directories(self._created)
            raise OutputError(f"cannot write in {self.directory}: {_reason(error)}") from error
        return self

    def __exit__(self, kind, value, traceback) -> None:
        try:
            if kind is None:
                self._commit()
        finally:
            shutil.rmtree(self._staging, ignore_errors=True)
            self._staging = None
            if kind is not None:
                self._remove_directories(self._created)

    def _commit(self) -> None:
        for name, target in self.targets.items():
            staged = self._staging / name
            if staged.exists():
                try:
                    os.replace(staged, target)
                except OSError as error:
                    raise OutputError(f"cannot write {target}: {_reason(error)}") from error

    def path(self, name: str) -> Path:
        """The staging path to write ``name`` to (inside ``with``); committed if it exists."""
        if self._staging is None:
            raise RuntimeError("write outputs inside `with outputs:`")
        if name not in self.names:
            raise ValueError(f"{name!r} is not one of the declared outputs {self.names}")
        return self._staging / name

    def write_text(self, name: str, text: str) -> Path:
        """Write ``text`` (UTF-8) as ``name``; returns the final path."""
        self.path(name).write_text(text, encoding="utf-8")
        return self.targets[name]

    def write_json(self, name: str, data, **dumps_options) -> Path:
        """Write ``data`` as strict JSON (:func:`strict_json`); returns the final path."""
        return self.write_text(name, strict_json(data, **dumps_options))

    def save_figure(self, name: str, figure) -> Path:
        """Save a matplotlib ``figure`` as ``name`` (format from the extension) and close it."""
        import matplotlib.pyplot as plt

        try:
            figure.savefig(self.path(name), dpi=FIGURE_DPI)
        finally:
            plt.close(figure)
        return self.targets[name]


def _non_finite_text(value: float) -> str:
    return "nan" if math.isnan(value) else ("+inf" if value > 0 else "-inf")


def _scan(value: Any) -> tuple[Any, list[str]]:
    """``value`` with non-finite numbers as ``None``, and the texts of those numbers."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value), []
    if isinstance(value, (float, np.floating)):
        number = float(value)
        return (number, []) if math.isfinite(number) else (None, [_non_finite_text(number)])
    if isinstance(value, np.integer):
        return int(value), []
    if isinstance(value, np.ndarray):
        return _scan(value.tolist())
    if isinstance(value, dict):
        return strict_data(value), []
    if isinstance(value, (list, tuple)):
        items, found = [], []
        for item in value:
            clean, texts = _scan(item)
            items.append(clean)
            found += texts
        return items, found
    return value, []


def strict_data(data: dict) -> dict:
    """A copy of ``data`` that strict JSON accepts: non-finite numbers become ``None``.

    Each key whose value was (or contained) a non-finite number gets a sibling
    ``<key>_null_reason`` saying which values were replaced.

    Examples
    --------
    >>> strict_data({"peak": float("inf"), "poles": [1.0, float("nan")]})
    {'peak': None, 'peak_null_reason': 'was +inf (not a JSON number)', \
'poles': [1.0, None], 'poles_null_reason': '1 entry was nan (not a JSON number)'}
    """
    out = {}
    for key, value in data.items():
        clean, found = _scan(value)
        out[str(key)] = clean
        if not found:
            continue
        if isinstance(clean, list):
            kinds = ", ".join(sorted(set(found)))
            count = f"{len(found)} entr{'y was' if len(found) == 1 else 'ies were'}"
            out[f"{key}_null_reason"] = f"{count} {kinds} (not a JSON number)"
        else:
            out[f"{key}_null_reason"] = f"was {found[0]} (not a JSON number)"
    return out


def strict_json(data, **dumps_options) -> str:
    """``json.dumps`` of :func:`strict_data` with ``allow_nan=False`` (so no NaN or Infinity)."""
    clean = strict_data(data) if isinstance(data, dict) else _scan(data)[0]
    return json.dumps(clean, allow_nan=False, **dumps_options)

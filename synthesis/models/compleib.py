"""COMPleib problems (Leibfritz 2004) as generalized plants for static output-feedback H∞.

The shared JSON file stores, per problem, ``A, B1, B, C1, C, D11, D12, D21``
with :math:`\\dot x = Ax + B_1 w + Bu`, :math:`z = C_1 x + D_{11} w + D_{12} u`,
:math:`y = Cx + D_{21} w` (:math:`D_{22} = 0`), and published SOF
:math:`H_\\infty` levels (HIFOO, hinfstruct) for some of them.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..lmi.gkyp import FrequencyRange
from ..sof.methods import sof_problem
from ..sof.problem import GainBound, SofProblem
from ..systems.plant import GeneralizedPlant

_KEYS = ("A", "B1", "B", "C1", "C", "D11", "D12", "D21")


def load_compleib(path) -> dict:
    """The JSON file as a dict (``problems``, ``published_sof_hinf``, ...)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"COMPleib file not found: {path}")
    data = json.loads(path.read_text())
    if "problems" not in data:
        raise ValueError(f"{path} has no 'problems' entry; keys are {sorted(data)}")
    return data


def compleib_plant(entry: dict) -> GeneralizedPlant:
    """A problem's plant with signals ``w``, ``u`` -> ``z``, ``y`` (the file's ``B``, ``C`` are
    :math:`B_2`, :math:`C_2`)."""
    missing = [key for key in _KEYS if key not in entry]
    if missing:
        raise ValueError(f"COMPleib entry lacks {missing}")
    M = {key: np.atleast_2d(np.asarray(entry[key], float)) for key in _KEYS}
    n = M["A"].shape[0]
    nw, nu = M["B1"].shape[1], M["B"].shape[1]
    nz, ny = M["C1"].shape[0], M["C"].shape[0]
    return GeneralizedPlant.from_matrices(
        M["A"], B1=M["B1"].reshape(n, nw), B2=M["B"].reshape(n, nu),
        C1=M["C1"].reshape(nz, n), C2=M["C"].reshape(ny, n), D11=M["D11"].reshape(nz, nw),
        D12=M["D12"].reshape(nz, nu), D21=M["D21"].reshape(ny, nw))


def compleib_problem(entry: dict) -> SofProblem:
    """Full-frequency :math:`\\|T_{zw}\\|_\\infty` with ``u = K y`` (strict stability only)."""
    objective = GainBound("z", "w", FrequencyRange.full(), None, "gamma")
    return sof_problem(compleib_plant(entry), objective, decay=0.0)

"""A user's SEA as a JSON file: the plant file of ``hinfblocks sea design|check|simulate --plant``.

The format (a public interface; SI units, coefficients highest power first)::

    {"spring_stiffness": 0.1,
     "g1": {"num": [-0.2, -500], "den": [1, 120, 8000, 2000]},
     "weight": {"num": [1, 30], "den": [1, 0.1]},
     "band_hz": 8, "speed_limit": 44}

``spring_stiffness``
    :math:`K_s` in N·m/rad (> 0). Required.
``g1``
    The identified :math:`G_1(s) = \\tau_h(s)/\\omega_d(s)` in N·m per rad/s, strictly
    proper (eq. 30 of the paper). Required.
``weight``
    The tracking-error weight :math:`W_e(s)` (eq. 29), proper and stable; default
    the paper's :math:`(s + 60)/(s + 0.3)`.
``band_hz``
    The interaction band :math:`0 \\dots f` in Hz; default 5.
``speed_limit``
    The motor's commanded-speed saturation in rad/s (``null``: none); default 44.

Anything else is an error: an unknown key, a wrong type (a string, a boolean, a
missing ``num``/``den``), a non-finite number, an improper :math:`G_1` or an unstable
weight each raise a ``ValueError`` whose message names the file and the key.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...inputs import is_real_number
from .model import SeaParameters, SeaSpecification

__all__ = ["OPTIONAL_KEYS", "REQUIRED_KEYS", "TRANSFER_FUNCTION_KEYS", "SeaSetup", "read_json_file",
           "load_sea_setup", "sea_setup_from_dict"]

#: Keys a plant file must have.
REQUIRED_KEYS = ("spring_stiffness", "g1")
#: Keys a plant file may have (the paper's value when absent).
OPTIONAL_KEYS = ("weight", "band_hz", "speed_limit")
#: Keys of a transfer function in a plant file.
TRANSFER_FUNCTION_KEYS = ("num", "den")


@dataclass(frozen=True)
class SeaSetup:
    """An SEA and what its design asks: the plant, the weight, band and speed limit.

    Attributes
    ----------
    params : SeaParameters
        :math:`K_s` and :math:`G_1`.
    specification : SeaSpecification
        :math:`W_e`, the band (Hz) and the speed limit (rad/s).
    source : str
        Where it came from (a file's path, or ``"paper"``).

    Examples
    --------
    >>> setup = sea_setup_from_dict({"spring_stiffness": 0.1,
    ...                              "g1": {"num": [-0.2, -500], "den": [1, 120, 8000, 2000]}})
    >>> setup.specification.band_hz, setup.specification.weight_denominator
    (5.0, (1.0, 0.3))
    """

    params: SeaParameters = field(default_factory=SeaParameters)
    specification: SeaSpecification = field(default_factory=SeaSpecification)
    source: str = "paper"

    def to_dict(self) -> dict:
        """The plant file of this SEA (every key written), plus ``source``."""
        spec = self.specification
        return {
            "spring_stiffness": self.params.spring_stiffness,
            "g1": {"num": list(self.params.g1_numerator), "den": list(self.params.g1_denominator)},
            "weight": {"num": list(spec.weight_numerator), "den": list(spec.weight_denominator)},
            "band_hz": spec.band_hz,
            "speed_limit": spec.speed_limit,
            "source": self.source,
        }


def _number(key: str, value, allow_none: bool = False):
    if value is None and allow_none:
        return None
    if not is_real_number(value):
        expected = "a number or null" if allow_none else "a number"
        raise ValueError(f"{key!r} must be {expected}; got {json.dumps(value)}")
    if not np.isfinite(value):
        raise ValueError(f"{key!r} must be finite; got {value}")
    return float(value)


def _transfer_function(key: str, value) -> tuple[tuple[float, ...], tuple[float, ...]]:
    if not isinstance(value, dict):
        raise ValueError(f"{key!r} must be an object {{\"num\": [...], \"den\": [...]}}; got "
                         f"{json.dumps(value)}")
    keys = set(value)
    if keys != set(TRANSFER_FUNCTION_KEYS):
        unknown, missing = sorted(keys - set(TRANSFER_FUNCTION_KEYS)), \
            sorted(set(TRANSFER_FUNCTION_KEYS) - keys)
        raise ValueError(f"{key!r} needs exactly the keys 'num' and 'den'"
                         + (f"; unknown {unknown}" if unknown else "")
                         + (f"; missing {missing}" if missing else ""))
    out = []
    for part in TRANSFER_FUNCTION_KEYS:
        coefficients = value[part]
        if not isinstance(coefficients, list) or not coefficients:
            raise ValueError(f"'{key}.{part}' must be a non-empty list of numbers (highest power "
                             f"first); got {json.dumps(coefficients)}")
        out.append(tuple(_number(f"{key}.{part}[{i}]", c) for i, c in enumerate(coefficients)))
    return out[0], out[1]


def sea_setup_from_dict(data, source: str = "paper") -> SeaSetup:
    """The :class:`SeaSetup` of a parsed plant file (see the module docstring for the format).

    Raises
    ------
    ValueError
        Not an object, a missing or unknown key, a wrong type, a non-finite number,
        an improper :math:`G_1`, an unstable or improper weight, a non-positive
        spring, band or speed limit.
    """
    if not isinstance(data, dict):
        raise ValueError(f"a plant file holds one JSON object; got {type(data).__name__}")
    unknown = sorted(set(data) - set(REQUIRED_KEYS) - set(OPTIONAL_KEYS))
    if unknown:
        raise ValueError(f"unknown keys {unknown}; a plant file has {list(REQUIRED_KEYS)} and "
                         f"optionally {list(OPTIONAL_KEYS)}")
    missing = [key for key in REQUIRED_KEYS if key not in data]
    if missing:
        raise ValueError(f"missing keys {missing} (required: {list(REQUIRED_KEYS)})")
    default = SeaSpecification()
    num, den = _transfer_function("g1", data["g1"])
    weight = (_transfer_function("weight", data["weight"]) if "weight" in data
              else (default.weight_numerator, default.weight_denominator))
    try:
        params = SeaParameters(_number("spring_stiffness", data["spring_stiffness"]), num, den)
        specification = SeaSpecification(
            *weight,
            band_hz=_number("band_hz", data.get("band_hz", default.band_hz)),
            speed_limit=_number("speed_limit", data.get("speed_limit", default.speed_limit),
                                allow_none=True))
    except TypeError as error:  # the checks of the dataclasses, on a value of the file
        raise ValueError(str(error)) from error
    return SeaSetup(params, specification, source)


def load_sea_setup(path) -> SeaSetup:
    """The :class:`SeaSetup` of the plant file at ``path`` (:func:`sea_setup_from_dict`).

    Raises
    ------
    ValueError
        The file is not UTF-8 JSON or not a valid plant file (the message starts with
        the path).
    OSError
        The file cannot be read.
    """
    return read_json_file(path, lambda data: sea_setup_from_dict(data, str(path)))


def read_json_file(path, convert):
    """``convert(data)`` of the JSON file at ``path``; every ValueError starts with the path.

    Raises
    ------
    ValueError
        The file is not UTF-8, not JSON, or ``convert`` refuses its data.
    OSError
        The file cannot be read.
    """
    try:
        return convert(json.loads(Path(path).read_text(encoding="utf-8")))
    except UnicodeDecodeError as error:
        raise ValueError(f"{path}: not a UTF-8 text file ({error.reason})") from error
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not JSON ({error.msg} at line {error.lineno}, column "
                         f"{error.colno})") from error
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from error

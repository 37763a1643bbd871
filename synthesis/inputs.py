"""Checks of user input shared by the whole package: what counts as a number.

Python's ``bool`` is an ``int``, so ``isinstance(True, int)`` holds; a flag passed where a
value goes (``period=True``) must be refused, not read as 1. NumPy scalars are numbers too.

Examples
--------
>>> is_real_number(0.5), is_real_number(np.float32(2)), is_real_number(True), is_real_number("1")
(True, True, False, False)
>>> is_integer(3), is_integer(np.int64(3)), is_integer(3.0), is_integer(False)
(True, True, False, False)
"""

from __future__ import annotations

import numpy as np

__all__ = ["is_integer", "is_real_number"]


def is_real_number(value) -> bool:
    """Whether ``value`` is a real scalar: a Python or NumPy integer or float, not a bool."""
    return isinstance(value, (int, float, np.integer, np.floating)) and \
        not isinstance(value, (bool, np.bool_))


def is_integer(value) -> bool:
    """Whether ``value`` is an integer scalar (Python or NumPy), not a bool."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))

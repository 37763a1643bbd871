"""Fixtures of the command-line tests.

``shared_arm_design``: the arm commands run end to end, but on the session's default arm
design (:func:`arm_designs` of ``tests/conftest.py``); any other (exact, back-off) is
designed once and memoized.
"""

import functools

import pytest

from hinfblocks.cli.commands import arm_design
from hinfblocks.synthesis.models.arm.design import DEFAULT_ARM_BACKOFF


@pytest.fixture(name="shared_arm_design", scope="module")
def shared_arm_design_fixture(arm_designs):
    """Patch ``design_arm`` of the arm commands to reuse the session's designs."""
    original = arm_design.design_arm
    cached = functools.cache(lambda exact, backoff: original(exact, backoff))

    def design_arm(exact=False, backoff=DEFAULT_ARM_BACKOFF, with_lti=True, progress=None):
        if (exact, backoff) == (arm_designs.exact, DEFAULT_ARM_BACKOFF):
            return arm_designs
        return cached(exact, backoff)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(arm_design, "design_arm", design_arm)
        yield

"""Shared test fixtures.

``assert_certificates_hold``: the independent NumPy re-check of a result's
certificates that the synthesis tests share.
"""

import numpy as np
import pytest

from hinfblocks.synthesis.lmi.gkyp import gkyp_matrix, range_peak


def _assert_certificates_hold(result, problem):
    """Each bound of ``problem``: the GKYP matrix at the returned (P, Q) is negative definite.

    Rebuilds the bound's channel from ``result.closed_loop``, maps it to the
    system the certificate was solved for, recomputes the LMI's largest
    eigenvalue and Q's smallest in NumPy, and checks the level-set band peak
    against the claimed level. Also rechecks that every pole is stable.
    """
    assert result.certified and result.stable
    assert len(result.checks) == len(problem.bounds)
    for bound, check in zip(problem.bounds, result.checks, strict=True):
        system = result.closed_loop.subsystem(list(bound.output), list(bound.input))
        certificate = check.certificate
        assert certificate.bound == check.claimed
        mapped, rng = certificate.certified_system(system)
        lmi = gkyp_matrix(mapped, rng, certificate.bound, certificate.P, certificate.Q,
                          certificate.supply)
        assert np.linalg.eigvalsh(lmi).max() < 0, bound.name
        if certificate.Q is not None:
            q = (certificate.Q + certificate.Q.conj().T) / 2
            assert np.linalg.eigvalsh(q).min() > 0, bound.name
        assert range_peak(system, bound.range).value <= check.claimed, bound.name
    modulus = np.abs(result.poles) if result.sample_time is not None else None
    if modulus is None:
        assert result.poles.real.max() < 0
    else:
        assert modulus.max() < 1


@pytest.fixture(name="assert_certificates_hold", scope="session")
def assert_certificates_hold_fixture():
    """The certificate re-check: call it as ``assert_certificates_hold(result, problem)``."""
    return _assert_certificates_hold


@pytest.fixture(name="arm_designs", scope="session")
def arm_designs_fixture():
    """The arm's designs on the approximate LFT at the default back-off (1.1), made once per
    session: the scheduled design, the robust LTI baseline (its search over scalings L takes
    most of the time) and the nominal optimum. Shared by the LPV, CLI, block and diagram tests."""
    from hinfblocks.synthesis.models.arm.design import DEFAULT_ARM_BACKOFF, design_arm

    return design_arm(exact=False, backoff=DEFAULT_ARM_BACKOFF)


def pytest_collection_modifyitems(config, items):
    """Keep every test that uses the session's arm designs on one pytest-xdist worker
    (``--dist loadgroup`` in pyproject): the designs take ~5 s, paid once instead of by
    each worker."""
    for item in items:
        if {"arm_designs", "shared_arm_design"} & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.xdist_group("arm_designs"))

"""Every solver call is contained (issue 10): panics, exceptions and garbage statuses injected.

A Clarabel panic is ``pyo3_runtime.PanicException``, a ``BaseException``; the
policy of :mod:`hinfblocks.synthesis.lmi.sdp` turns every fault into a failed
attempt, falls back, and raises :class:`SolverFault` (a ``SynthesisError``)
only when every solver raised; a compiled problem that faulted is rebuilt, and
the next call in the process gives the answer it gives in a fresh one.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from hinfblocks.synthesis.errors import SynthesisError
from hinfblocks.synthesis.lmi import gkyp, sdp
from hinfblocks.synthesis.lmi.gkyp import certify, smallest_bound
from hinfblocks.synthesis.lmi.sdp import (
    FAILED,
    INACCURATE,
    SOLVED,
    STRICT_MARGIN,
    SdpFailure,
    SolverFault,
    SolverStats,
    negative_definite,
    solve,
    solve_or_raise,
)
from hinfblocks.synthesis.systems.frequency_range import FrequencyRange
from hinfblocks.synthesis.systems.lti import StateSpace, transfer_function_to_state_space

# The 4-state system of issue 10 whose high-range certify made Clarabel panic
# ("Eigval error: Eigen(1)") and then panic on every later certify of its size.
PANIC_A = [[-0.28820068130520893, -2.367445082076631, -2.5459831183991777, 0.5358864233210271],
           [-1.5725077741093372, -1.8512826805645228, 1.9754697945929383, -0.9944834917229138],
           [2.5260357246541574, -1.3490029028766444, -1.2393333009016037, -0.24978818840834477],
           [0.12843979529826904, -1.1441980104467453, 1.1188955892648298, -3.4461839433764405]]
PANIC_B = [[-0.8179786528670795], [1.0834455403827081], [-1.1682136784048631],
           [0.2915720577087585]]
PANIC_C = [[-0.8589119877568796, 0.7985108425254621, -0.5074653656091516, 1.8436891396958357]]
PANIC_D = [[-0.1696997604553538]]
PANIC_RANGE_EDGE = 2.177782859214693
#: The dense-grid peak on ω ≥ PANIC_RANGE_EDGE (issue 10).
PANIC_PEAK = 4.742021766


class FakePanic(BaseException):
    """Stands in for ``pyo3_runtime.PanicException`` (derives from BaseException only)."""


def easy_system() -> StateSpace:
    """An unrelated 4-state system: 1/(s+1) + ... + 1/(s+4), peak on ω ≥ 2.18 below 1.3."""
    return StateSpace(np.diag([-1.0, -2.0, -3.0, -4.0]), np.ones((4, 1)), np.ones((1, 4)),
                      [[0.0]])


def lambda_max_problem():
    """min t s.t. A - t I << -margin I: optimum λmax(A) + margin (closed form)."""
    A = np.array([[1.0, 2.0], [2.0, -3.0]])
    t = cp.Variable()
    problem = cp.Problem(cp.Minimize(t), [negative_definite(A - t * np.eye(2))])
    return problem, float(np.linalg.eigvalsh(A).max()) + STRICT_MARGIN


def test_the_panic_repro_of_issue_10_returns_or_raises_synthesis_error():
    system = StateSpace(PANIC_A, PANIC_B, PANIC_C, PANIC_D)
    rng = FrequencyRange.high(PANIC_RANGE_EDGE)
    for factor in (0.999, 1 - 1e-5, 1 + 1e-5):
        try:
            analysis = certify(system, rng, factor * PANIC_PEAK)
        except SynthesisError:
            continue
        # Below the peak no certificate may exist; just above it, none needs to.
        assert not (factor < 1 and analysis.certified)
        assert analysis.peak.upper >= PANIC_PEAK * (1 - 1e-9)
    easy = easy_system()
    peak = gkyp.range_peak(easy, rng).value
    analysis = certify(easy, rng, 1.5 * peak)
    assert analysis.certified and analysis.stable, analysis.reason


def test_an_injected_panic_is_contained_and_the_problem_rebuilt(monkeypatch):
    system, rng = easy_system(), FrequencyRange.high(PANIC_RANGE_EDGE)
    bound = 1.5 * gkyp.range_peak(system, rng).value
    assert certify(system, rng, bound).certified
    key = ((rng.kind, rng.discrete), 4, 1, 1, False, False)
    before = gkyp._inequality_problem(*key)

    def panic(self, *args, **kwargs):
        raise FakePanic("Eigval error: Eigen(1)")

    monkeypatch.setattr(cp.Problem, "solve", panic)
    analysis = certify(system, rng, bound)
    assert not analysis.certified and analysis.status == FAILED
    assert "every solver failed with an exception" in analysis.reason
    assert "FakePanic: Eigval error" in analysis.reason and "GKYP LMI" in analysis.reason
    assert sdp.faulted(before.problem)
    with pytest.raises(SolverFault, match="GKYP bound minimization.*FakePanic"):
        smallest_bound(system, rng)
    monkeypatch.undo()
    after = gkyp._inequality_problem(*key)
    assert after is not before  # the faulted compiled problem was dropped
    assert certify(system, rng, bound).certified


@pytest.mark.parametrize("error", [FakePanic("panic"), RuntimeError("boom"),
                                   ValueError("bad data"), cp.error.SolverError("failed")])
def test_a_fault_of_clarabel_alone_falls_back_to_scs(monkeypatch, error):
    problem, expected = lambda_max_problem()
    original = cp.Problem.solve

    def clarabel_fails(self, *args, **kwargs):
        if kwargs.get("solver") == cp.CLARABEL:
            raise error
        return original(self, *args, **kwargs)

    monkeypatch.setattr(cp.Problem, "solve", clarabel_fails)
    stats = SolverStats()
    assert solve(problem, stats) == INACCURATE  # SCS's answer, to be checked by the caller
    assert stats.fallbacks == 1 and stats.n_sdp == 2
    assert problem.value == pytest.approx(expected, abs=1e-4)
    monkeypatch.undo()
    assert solve(problem) == SOLVED and problem.value == pytest.approx(expected, abs=1e-7)


def test_every_solver_raising_is_a_solver_fault_naming_the_problem(monkeypatch):
    problem, expected = lambda_max_problem()

    def crash(self, *args, **kwargs):
        raise RuntimeError(f"crash in {kwargs.get('solver')}")

    monkeypatch.setattr(cp.Problem, "solve", crash)
    with pytest.raises(SolverFault, match=r"the test LMI: every solver failed.*"
                                          r"CLARABEL: RuntimeError: crash in CLARABEL.*"
                                          r"SCS: RuntimeError: crash in SCS") as caught:
        solve(problem, what="the test LMI")
    assert isinstance(caught.value, SynthesisError) and len(caught.value.errors) == 2
    with pytest.raises(SolverFault, match="an SDP with 1 scalar variables"):
        solve(problem, fallback=False)
    with pytest.raises(SdpFailure, match=r"λmax: Clarabel did not solve it.*RuntimeError"):
        solve_or_raise(problem, "λmax")
    monkeypatch.undo()
    assert solve(problem) == SOLVED and problem.value == pytest.approx(expected, abs=1e-7)


def test_garbage_statuses_are_failures_not_answers(monkeypatch):
    problem, expected = lambda_max_problem()

    def garbage(self, *args, **kwargs):
        self._status = "garbage"
        return None

    monkeypatch.setattr(cp.Problem, "solve", garbage)
    stats = SolverStats()
    assert solve(problem, stats) == FAILED
    assert stats.statuses == {FAILED: 2} and stats.fallbacks == 1
    with pytest.raises(SdpFailure, match=r"status 'garbage'"):
        solve_or_raise(problem, "λmax")
    monkeypatch.undo()
    assert solve(problem) == SOLVED and problem.value == pytest.approx(expected, abs=1e-7)


@pytest.mark.parametrize("interrupt", [KeyboardInterrupt, SystemExit])
def test_interrupts_are_never_contained(monkeypatch, interrupt):
    problem, _ = lambda_max_problem()

    def stop(self, *args, **kwargs):
        raise interrupt()

    monkeypatch.setattr(cp.Problem, "solve", stop)
    with pytest.raises(interrupt):
        solve(problem)


def test_after_a_fault_the_solver_object_is_not_reused(monkeypatch):
    # The Clarabel object a panic left behind panics again when updated in place (issue 10):
    # the next Clarabel solve of the problem starts cold, later ones warm again.
    problem, expected = lambda_max_problem()
    original, calls = cp.Problem.solve, []

    def spy(self, *args, **kwargs):
        calls.append((kwargs.get("solver"), kwargs.get("warm_start")))
        if len(calls) == 1:
            raise FakePanic("Eigval error: Eigen(1)")
        return original(self, *args, **kwargs)

    monkeypatch.setattr(cp.Problem, "solve", spy)
    monkeypatch.setattr(sdp, "WARM_START", True)
    assert solve(problem) == INACCURATE  # Clarabel panicked, SCS answered
    assert sdp.faulted(problem)
    assert solve(problem) == SOLVED and problem.value == pytest.approx(expected, abs=1e-7)
    assert not sdp.faulted(problem)
    solve(problem)
    assert calls == [(cp.CLARABEL, True), (cp.SCS, True), (cp.CLARABEL, False),
                     (cp.CLARABEL, True)]


def test_cold_solves_give_the_same_answer_whatever_was_solved_before(monkeypatch):
    monkeypatch.setattr(sdp, "WARM_START", False)
    rng = FrequencyRange.low(1.0)
    lag = transfer_function_to_state_space([1.0, 2.0], [1.0, 0.3, 4.0])
    resonance = transfer_function_to_state_space([4.0, 0.0], [1.0, 0.1, 4.0])
    first = smallest_bound(lag, rng).gamma
    smallest_bound(resonance, rng)
    assert smallest_bound(lag, rng).gamma == first

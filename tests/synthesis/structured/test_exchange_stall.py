"""The exchange polish's stalled and limited rounds: a round that gains nothing with SLSQP's
first step far inside its box is solved again in units of the box, a round that ends at its
iteration limit is followed by one in units of a fraction of its step, and a solve in other
units is the same problem."""

from __future__ import annotations

import numpy as np
import pytest

import hinfblocks.synthesis.structured.exchange as exchange
from hinfblocks.synthesis.structured import static_gain, structured_synthesis
from hinfblocks.synthesis.structured.design import _structured_problem
from hinfblocks.synthesis.structured.exchange import (
    BOXED_ITERATIONS,
    EXCHANGE_RTOL,
    LIMITED_ROUND_UNIT,
    STALLED_STEP,
    exact_value,
    exchange_polish,
)

from .test_structured_synthesis import COMPLEIB, _control_norm, _scalar_problem


def _scalar_round(theta):
    problem = _structured_problem((_scalar_problem(),), static_gain(1, 1))
    theta = np.array([theta])
    return problem, exchange._Round(problem, theta), exact_value(problem, theta)


@pytest.mark.parametrize("radius", [0.05, 0.5])
def test_a_solve_in_other_units_reaches_the_same_sampled_minimum_inside_the_box(radius):
    """In units of the box (φ = rψ, |ψ| ≤ 1), of a fraction of it or of a larger scale, SLSQP
    solves the same sampled problem: from k = -4 every solve ends inside |φ| ≤ r at the same
    sampled peak, below the start's (the small box binds, the large one does not), and none
    reports its iteration limit."""
    _, rnd, f = _scalar_round(-4.0)
    peaks = {}
    for unit in (1.0, radius, 0.3 * radius, 7.0):
        phi, used, limited = rnd.solve(f, radius, unit=unit)
        assert 0 < used <= exchange.SLSQP_ITERATIONS and not limited
        assert np.abs(phi).max() <= radius * (1 + 1e-9)
        peaks[unit] = float(rnd.evaluate(phi, False)[0].max())
    start = float(rnd.evaluate(np.zeros(1), False)[0].max())
    for unit in (radius, 0.3 * radius, 7.0):
        assert peaks[unit] == pytest.approx(peaks[1.0], rel=1e-7)
    assert peaks[1.0] < start * (1 - 1e-3)


def test_a_stall_far_inside_the_box_is_solved_again_in_units_of_the_box(monkeypatch):
    """Scripted rounds (the exchange's decisions alone): a round gaining less than
    EXCHANGE_RTOL whose first step is below STALLED_STEP of its box makes the next round
    boxed, with the box it offered if its retries shrank it; a boxed round that gains is
    followed by a plain one; a stall with a step above STALLED_STEP, or of a boxed round,
    converges."""
    problem, _, f0 = _scalar_round(-4.0)
    theta = np.array([-4.0])
    tiny = 0.1 * EXCHANGE_RTOL * f0
    script = [  # (gain, next radius, first step over the box)
        (1e-2, 8.0, 1.0),            # a plain round that gains: the box grows
        (tiny, 1e-3, 0.5 * STALLED_STEP),  # stalls far inside its box 8, retries shrank it
        (1e-3, 16.0, 1.0),           # the boxed round gains
        (tiny, 32.0, 2 * STALLED_STEP),  # stalls nearer its box: converged
    ]
    calls = []

    def scripted(problem, theta, f, radius, budget, boxed=False, unit=1.0):
        gain, radius_next, first = script[len(calls)]
        calls.append((radius, boxed))
        return exchange._RoundStep(theta, f - gain, radius_next, 1, first)

    monkeypatch.setattr(exchange, "_trusted_round", scripted)
    result = exchange_polish(problem, theta)
    assert calls == [(None, False), (8.0, False), (8.0, True), (16.0, False)]
    assert result.reason == "converged" and result.rounds == 4
    assert result.f == pytest.approx(f0 - 1e-2 - 1e-3 - 2 * tiny, rel=1e-14)

    calls.clear()
    script[2] = (tiny, 16.0, 1.0)  # now the boxed round stalls too: converged there
    result = exchange_polish(problem, theta)
    assert calls == [(None, False), (8.0, False), (8.0, True)]
    assert result.reason == "converged" and result.rounds == 3


def test_a_boxed_round_is_capped_at_its_own_iterations(monkeypatch):
    """The boxed round's SLSQP gets BOXED_ITERATIONS (a plain one SLSQP_ITERATIONS)."""
    limits = []
    solve = exchange._Round.solve

    def recording(self, t0, radius, max_iterations=exchange.SLSQP_ITERATIONS, unit=1.0):
        limits.append((unit, max_iterations))
        return solve(self, t0, radius, max_iterations, unit)

    monkeypatch.setattr(exchange._Round, "solve", recording)
    problem, _, f = _scalar_round(-4.0)
    exchange._trusted_round(problem, np.array([-4.0]), f, 0.5, [10_000], boxed=True)
    exchange._trusted_round(problem, np.array([-4.0]), f, 0.5, [10_000], boxed=False,
                            unit=0.25)
    assert limits[0] == (0.5, BOXED_ITERATIONS)  # boxed: in units of the box
    assert limits[-1] == (0.25, exchange.SLSQP_ITERATIONS)


def test_a_round_at_its_iteration_limit_makes_the_next_one_solve_in_units_of_its_step(
        monkeypatch):
    """Scripted rounds: after a gaining round whose SLSQP ended at its limit with a step of
    size s, the next round's unit is LIMITED_ROUND_UNIT·s; after one that converged inside
    its limit it is 1 again."""
    problem, _, f0 = _scalar_round(-4.0)
    script = [(1e-2, 3.0, True), (1e-3, 5.0, False), (1e-4, 7.0, True), (0.0, 0.0, False)]
    units = []

    def scripted(problem, theta, f, radius, budget, boxed=False, unit=1.0):
        gain, size, limited = script[len(units)]
        units.append(unit)
        if not gain:
            return exchange._RoundStep(None, f, radius, 1, np.inf)
        return exchange._RoundStep(theta, f - gain, None, 1, np.inf, size, limited)

    monkeypatch.setattr(exchange, "_trusted_round", scripted)
    result = exchange_polish(problem, np.array([-4.0]))
    assert units == [1.0, LIMITED_ROUND_UNIT * 3.0, 1.0, LIMITED_ROUND_UNIT * 7.0]
    assert result.reason == "no round lowered the objective"


def test_a_round_reports_whether_its_slsqp_ended_at_the_limit(monkeypatch):
    """The scalar plant's first round from k = -4 converges within SLSQP's limit; with a
    limit of one iteration the same round is reported limited. Its size is the accepted
    step's |φ| (θ = θ₀ + Wφ)."""
    problem, rnd, f = _scalar_round(-4.0)
    free = exchange._trusted_round(problem, np.array([-4.0]), f, None, [10_000])
    assert free.theta is not None and free.f < f and not free.limited
    assert free.size == pytest.approx(abs((free.theta[0] + 4.0) / rnd.W[0, 0]), rel=1e-9)
    monkeypatch.setattr(exchange, "SLSQP_ITERATIONS", 1)
    one = exchange._trusted_round(problem, np.array([-4.0]), f, None, [10_000])
    assert one.theta is not None and one.f < f and one.limited


@pytest.mark.slow
@pytest.mark.skipif(not COMPLEIB.is_file(), reason="COMPleib data lives in ../shared "
                    "beside the repository")
@pytest.mark.parametrize("name, below", [("NN4", 1.35868), ("DIS4", 0.7320)])
def test_the_polish_goes_on_past_stalls_and_limited_rounds(name, below):
    """COMPleib NN4 (static 2 × 3 gain): the polish stalled at γ 1.35932 (a round gaining 7e-8
    in 5 SLSQP iterations, a step 3e-6 of its box); DIS4 (4 × 6): every plain round ended at
    its 300 SLSQP iterations gaining 1e-3 or less, and the polish stopped at 0.73278. With
    boxed rounds after stalls and rounds in units of a fraction of a limited round's step both
    go on below the two-step heuristic refined from its own gain (1.358687 and 0.732226).
    python-control agrees with the verified γ, and the poles stay under the cap."""
    from hinfblocks.synthesis.models.compleib import compleib_problem, load_compleib

    problem = compleib_problem(load_compleib(COMPLEIB)["problems"][name])
    design = structured_synthesis(problem, starts=4, seed=0)
    assert design.certified and design.stable
    assert design.verified_value < below
    assert _control_norm(problem.plant, design.controller) == pytest.approx(
        design.verified_value, rel=1e-6)
    assert np.abs(design.poles).max() <= 1e4 * problem.natural_frequency()

"""Damping, passivity and margin goals on sampled loops (issue #13): the relations the tuner
uses (damping read on ln(z)/T against the cone on the bilinear map, the loop opened at a point
from the plant closed there, the mapped port's scattering against the discrete one), each goal
tuned on a small diagram with a sampled TunableGain and its achieved value checked by an
independent method (the discrete loop from SciPy's cont2discrete, python-control's discrete
margins, a dense unit-circle grid of the port), and the sampled margins in the continuous
limit."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.signal
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, Demultiplexer, Gain, LinearSystem, Multiplexer

from hinfblocks.blocks import AnalysisPoint, TunableGain
from hinfblocks.diagrams.tuning import DampingGoal, GainGoal, PassivityGoal, margin_goal, tune
from hinfblocks.diagrams.tuning import problems as problems_module
from hinfblocks.diagrams.tuning import tuner as tuner_module
from hinfblocks.diagrams.tuning.sampled import (
    mapped_damping,
    opened_at_point,
    sampled_damping,
    tightened_damping,
)
from hinfblocks.synthesis.errors import VerificationError
from hinfblocks.synthesis.systems.lti import StateSpace
from hinfblocks.synthesis.systems.plant import GeneralizedPlant, lft_lower

#: A lightly damped oscillator ẍ = -x - 0.2 ẋ + u + d.
A_OSC = np.array([[0.0, 1.0], [-1.0, -0.2]])
B_OSC = np.array([[0.0], [1.0]])


def _loop(C, period, *, rho=0.5, A=A_OSC, B=B_OSC):
    """ẋ = A x + B (u + d), y = C x, u = K y sampled every ``period`` s (None: continuous),
    the AnalysisPoint ``loop`` on the gain's output (so on a sampled block's output), and
    z = [y; ρ u]; exported input d, output z."""
    A, B, C = (np.atleast_2d(np.asarray(m, float)) for m in (A, B, C))
    p = C.shape[0]
    builder = DiagramBuilder()
    adder = builder.AddNamedSystem("adder", Adder(2, 1))
    plant = builder.AddNamedSystem("plant", LinearSystem(A, B, C, np.zeros((p, 1))))
    gain = builder.AddNamedSystem("k", TunableGain([("y", p)], "u", period=period))
    point = builder.AddNamedSystem("loop", AnalysisPoint(1))
    effort = builder.AddNamedSystem("effort", Gain(rho, 1))
    mux = builder.AddNamedSystem("mux", Multiplexer([p, 1]))
    builder.Connect(adder.get_output_port(), plant.get_input_port())
    builder.Connect(plant.get_output_port(), gain.GetInputPort("y"))
    builder.Connect(gain.GetOutputPort("u"), point.signal_input)
    builder.Connect(point.signal_output, adder.get_input_port(0))
    builder.Connect(point.signal_output, effort.get_input_port())
    builder.Connect(plant.get_output_port(), mux.get_input_port(0))
    builder.Connect(effort.get_output_port(), mux.get_input_port(1))
    builder.ExportInput(adder.get_input_port(1), "d")
    builder.ExportOutput(mux.get_output_port(0), "z")
    return builder.Build()


def _zoh(A, B, period):
    """``(A_d, B_d)`` from SciPy's ``cont2discrete`` (zero-order hold)."""
    A, B = np.atleast_2d(A), np.atleast_2d(B)
    Ad, Bd, *_ = scipy.signal.cont2discrete((A, B, np.eye(A.shape[0]), np.zeros_like(B)),
                                            period, method="zoh")
    return Ad, Bd


def _damping_of_samples(z, period):
    """ζ of s = log(z)/T, NumPy's principal logarithm, from scratch."""
    s = np.log(np.asarray(z, complex)) / period
    return -s.real / np.abs(s)


# -- the relations ------------------------------------------------------------------------


def _sampled_pole(zeta, wnT):
    """z = e^{sT} of the continuous pole s = ω_n(-ζ + j sqrt(1 - ζ²)), T = 1."""
    return np.exp(wnT * (-zeta + 1j * np.sqrt(1 - zeta ** 2)))


@pytest.mark.parametrize("zeta", [0.2, 0.5, 0.8])
@pytest.mark.parametrize("wnT", [0.05, 0.5, 2.0])
def test_damping_on_log_z_and_the_cone_on_the_bilinear_map(zeta, wnT):
    # a continuous pole of damping ζ sampled: ζ(e^{sT}) = ζ; the cone through the goal's
    # boundary at its angle is its own mapped damping, and at least ζ (the first cone, ζ
    # itself, is necessary); exact relations, so also at ω_n T = 2, far from continuous
    z = _sampled_pole(zeta, wnT)
    assert sampled_damping([z])[0] == pytest.approx(zeta, rel=1e-12)
    mapped = 2.0 * (z - 1) / (z + 1)  # T = 1
    assert mapped_damping([z])[0] == pytest.approx(-mapped.real / abs(mapped), rel=1e-12)
    sharper = tightened_damping(z, zeta)
    assert sharper == pytest.approx(mapped_damping([z])[0], rel=1e-12) and sharper >= zeta


@pytest.mark.parametrize("zeta", [0.2, 0.5, 0.8])
@pytest.mark.parametrize("wnT", [0.05, 0.2, 0.5, 1.0])
def test_the_cone_is_the_damping_plus_its_second_order_term(zeta, wnT):
    # the cone's damping is ζ(1 + (1 - ζ²)(ω_n T)²/6) up to a fourth-order remainder whose
    # coefficient is at most 0.0049 (ω_n T)⁴ for these ζ and ω_n T <= 2 (measured): bounded
    # by 0.01 (ω_n T)⁴, below the second-order term it checks, ζ(1 - ζ²)/6 = 0.032..0.0625
    # times (ω_n T)², wherever ω_n T <= 1 (a coefficient 1/5 for 1/6 fails at ω_n T = 0.5).
    # Not at ω_n T = 2: the series is no longer a small correction there (the bound, 0.16,
    # would be a sixth of ζ's whole range)
    sharper = tightened_damping(_sampled_pole(zeta, wnT), zeta)
    assert abs(sharper - zeta * (1 + (1 - zeta ** 2) * wnT ** 2 / 6)) <= 0.01 * wnT ** 4


def test_the_goal_region_lies_inside_the_first_cone_and_the_negative_axis_has_no_cone():
    # necessity: every z in the unit disk with ζ(z) >= 0.4 has ζ_c(z) >= 0.4 (a dense polar
    # grid); a pole on the negative real axis maps to a real pole (ζ_c = 1) while its damping
    # on ln(z)/T is -ln r / sqrt(ln² r + π²): no cone below 1 excludes it
    r, phi = np.meshgrid(np.linspace(1e-3, 0.999, 400), np.linspace(0.0, np.pi, 400))
    z = (r * np.exp(1j * phi)).ravel()
    inside = sampled_damping(z) >= 0.4
    assert inside.sum() > 1000 and np.all(mapped_damping(z[inside]) >= 0.4 - 1e-12)
    assert sampled_damping([-0.5])[0] == pytest.approx(np.log(2) / np.hypot(np.log(2), np.pi))
    assert mapped_damping([-0.5])[0] == 1.0 and tightened_damping(-0.5, 0.3) is None
    assert sampled_damping([0.0])[0] == 1.0  # deadbeat


def test_the_loop_opened_at_a_point_is_the_plant_before_the_point_was_closed():
    # G: [ξ; q] -> [r; y], two states, an algebraic path ξ -> r of 0.3; closing the point
    # (s = r + v fed back as ξ, lft_lower) gives the plant the tuner linearizes, v -> s;
    # opening it again returns G as an input-output map (compared on a grid of s)
    rng = np.random.default_rng(3)
    A, B, C = rng.normal(size=(2, 2)) - 2 * np.eye(2), rng.normal(size=(2, 2)), \
        rng.normal(size=(2, 2))
    D = np.array([[0.3, 0.5], [0.2, 0.0]])  # rows r, y; columns ξ, q
    G = StateSpace(A, B, C, D)
    augmented = GeneralizedPlant(  # inputs v, q, ξ; outputs s = r + v, y, m = r + v
        StateSpace(A, np.hstack([np.zeros((2, 1)), B[:, 1:], B[:, :1]]), np.vstack([C, C[:1]]),
                   [[1.0, D[0, 1], D[0, 0]], [0.0, D[1, 1], D[1, 0]],
                    [1.0, D[0, 1], D[0, 0]]]),
        [("v", 1), ("q", 1), ("xi", 1)], [("s", 1), ("y", 1), ("m", 1)])
    closed = lft_lower(augmented, [[1.0]], "m", "xi")  # ξ = m
    recovered = opened_at_point(closed, "v", "s").system
    for p in 1j * np.geomspace(1e-2, 1e2, 7):
        np.testing.assert_allclose(recovered.evaluate(p), G.evaluate(p), rtol=1e-10,
                                   atol=1e-12)
    singular = GeneralizedPlant(StateSpace(closed.A, closed.system.B, closed.system.C,
                                           np.zeros((2, 2))), closed.inputs, closed.outputs)
    with pytest.raises(ValueError, match=r"the loop through the point 's' is not well posed"):
        opened_at_point(singular, "v", "s")


def test_the_mapped_ports_scattering_is_the_discrete_ones_on_the_circle():
    # the port terminated after the hold and the map (what the engine bounds) against the
    # discrete port's scattering (T_d + δ - ρ)/(T_d + δ + ρ) built with SciPy at the same
    # points: S_c(j ν) = S_d(e^{jωT}), ν = (2/T) tan(ωT/2)
    from hinfblocks.diagrams.tuning.linearize import CONTROL, MEASUREMENT

    period, rho, delta = 0.2, 2.0, 0.05
    A, B = A_OSC, B_OSC
    plant = GeneralizedPlant(StateSpace(A, np.hstack([B, B]), np.vstack([[0.0, 1.0], np.eye(2)]),
                                        np.zeros((3, 2))),
                             [("w_force", 1), (CONTROL, 1)], [("z_speed", 1), (MEASUREMENT, 2)])
    goal = PassivityGoal("force", "speed", reference=rho, shortage=delta)
    mapped = problems_module.mapped_port(plant, goal, period)
    Ad, Bd = _zoh(A, B, period)
    for omega in (0.1, 3.0, 15.0):
        z = np.exp(1j * omega * period)
        T_d = (np.array([[0.0, 1.0]]) @ np.linalg.solve(z * np.eye(2) - Ad, Bd))[0, 0] + delta
        nu = 2 / period * np.tan(omega * period / 2)
        S_c = mapped.subsystem(["z_speed"], ["w_force"]).evaluate(1j * nu)[0, 0]
        assert S_c == pytest.approx((T_d - rho) / (T_d + rho), rel=1e-9)


# -- the goals, tuned ---------------------------------------------------------------------


@pytest.mark.slow  # a design and its retry (0.3-0.4 s beside other work)
def test_a_sampled_damping_goal_binds_after_a_tightened_retry(monkeypatch):
    # position feedback on the oscillator sampled every 0.5 s: unconstrained, the optimum has
    # damping 0.175 on ln(z)/T; asking 0.25, the first design (the cone 0.25 on the map) leaves
    # a pole short of it, the retry's cone through that pole's angle (tightened_damping) meets
    # it: the damping of the discrete poles from SciPy's ZOH of the loop is at least 0.25 and
    # within 1e-3 of it (active)
    period, goal = 0.5, DampingGoal(0.25)
    ratios = []
    design = tuner_module._synthesize

    def recording(*args, **kwargs):
        ratios.append(args[7] if len(args) > 7 else kwargs.get("damping"))
        return design(*args, **kwargs)

    monkeypatch.setattr(tuner_module, "_synthesize", recording)
    result = tune(_loop([[1.0, 0.0]], period), ["k"], [GainGoal("d", "z"), goal], starts=1)
    Ad, Bd = _zoh(A_OSC, B_OSC, period)
    poles = np.linalg.eigvals(Ad + Bd @ result.gains["k"] @ np.array([[1.0, 0.0]]))
    zeta = _damping_of_samples(poles, period).min()
    check = result.checks[1]
    assert check.kind == "damping" and check.met and check.sample_time == period
    assert check.achieved == pytest.approx(zeta, rel=1e-9)
    assert 0.25 <= zeta <= 0.25 + 1e-3
    assert ratios[0] is None and len(ratios) == 2 and 0.25 < ratios[1] < 0.26  # one retry


def test_a_pole_on_the_negative_real_axis_cannot_be_damped_and_is_named():
    # the lag sampled every 0.5 s with a low band goal: the best gain drives the pole toward
    # z = -1 (the response near z = 1 falls), a real image on the map inside every cone, with
    # damping -ln|z| / sqrt(ln²|z| + π²) < 0.5 on ln(z)/T: the retries stop and say why
    goals = [GainGoal("d", "z", band=(0.0, 0.2)), DampingGoal(0.5)]
    with pytest.raises(VerificationError, match=r"damping 0\.5 at operating point 0 .* no cone "
                                                r"on the bilinear map reaches the pole z = "
                                                r"-0\.\d+.* negative real axis"):
        tune(_loop([[1.0]], 0.5, rho=0.01, A=[[-1.0]], B=[[1.0]]), ["k"], goals, starts=1)


@pytest.mark.slow  # a tuning with its margin checks (0.3-0.45 s beside other work)
def test_sampled_margins_are_python_controls_on_the_discrete_loop():
    # full state feedback on the oscillator sampled every 0.3 s with |S| <= 1.3066 at the
    # gain's output (6 dB, 45 deg) hard: the held sensitivity peak is active, and the
    # margins reported are python-control's on L(z) = -K (zI - A_d)^{-1} B_d built here from
    # SciPy's ZOH (a point on a sampled block's output: exact)
    period = 0.3
    goal = margin_goal("loop", gain_margin_db=6.0, phase_margin_deg=45.0)
    result = tune(_loop(np.eye(2), period, rho=1.0), ["k"], [GainGoal("d", "z"), goal],
                  starts=1)
    check = result.checks[1]
    assert check.met and check.sample_time == period
    assert goal.bound * (1 - 1e-3) <= check.achieved <= goal.bound  # the bound is active
    Ad, Bd = _zoh(A_OSC, B_OSC, period)
    L = control.ss(Ad, Bd, -result.gains["k"], 0, period)
    gm, pm, _, _, wgc, _ = control.stability_margins(L)
    assert check.margins["phase_margin_deg"] == pytest.approx(pm, rel=1e-6)
    assert check.margins["gain_crossover"] == pytest.approx(wgc, rel=1e-6)
    # the gain margin: python-control reports none (its crossing search skips z = -1), the
    # check adds L(-1) < 0; independently, the loop gain k at which a pole of A_d + k B_d K
    # leaves the unit disk, by bisection on the spectral radius (a pole leaves through -1)
    K = result.gains["k"]

    def radius(k):
        return np.abs(np.linalg.eigvals(Ad + k * Bd @ K)).max()

    lo, hi = 1.0, 100.0
    assert radius(lo) < 1.0 < radius(hi)
    for _ in range(200):
        lo, hi = (lo, (lo + hi) / 2) if radius((lo + hi) / 2) > 1.0 else ((lo + hi) / 2, hi)
    assert np.isinf(gm) or gm == pytest.approx(hi, rel=1e-6)
    assert check.margins["gain_margin_db"] == pytest.approx(20 * np.log10(hi), rel=1e-6)
    assert check.margins["phase_crossover"] == pytest.approx(np.pi / period)
    assert check.margins["phase_margin_deg"] >= 45.0
    z = np.exp(1j * np.linspace(0.0, np.pi, 20001))
    X = np.linalg.solve(z[:, None, None] * np.eye(2) - Ad, np.broadcast_to(Bd, (z.size, 2, 1)))
    S = 1.0 / (1.0 - (result.gains["k"] @ X)[:, 0, 0])  # 1/(1 + L), L = -K (zI - A_d)^{-1} B_d
    assert np.abs(S).max() <= check.achieved * (1 + 1e-9)


@pytest.mark.slow  # two tunings (0.7 s)
def test_sampled_margins_tend_to_the_continuous_ones_by_the_half_sample_lag():
    # with the gain tuned at T, the discrete loop's phase margin is the continuous loop's (same
    # gain, python-control) less the hold's half-sample lag ω_c T/2, to 2 % of that lag at
    # T = 1e-2 and 1e-3 s (measured: 8e-4 and 4e-5 of it); the crossovers agree to 1 %
    # (measured: 4e-4 and 4e-6)
    goal = margin_goal("loop", gain_margin_db=6.0, phase_margin_deg=45.0)
    for period in (1e-2, 1e-3):
        result = tune(_loop(np.eye(2), period, rho=1.0), ["k"], [GainGoal("d", "z"), goal],
                      starts=1)
        margins = result.checks[1].margins
        _, pm, _, _, wgc, _ = control.stability_margins(
            control.ss(A_OSC, B_OSC, -result.gains["k"], 0))
        lag = np.rad2deg(wgc * period / 2)
        assert pm - margins["phase_margin_deg"] == pytest.approx(lag, rel=2e-2)
        assert margins["gain_crossover"] == pytest.approx(wgc, rel=1e-2)


def _series_port_loop(period, series=0.3):
    """A mass on a spring, ẍ = -x - 0.2 ẋ + u + f, with u = K [x; ẋ] sampled every
    ``period`` s; the port is the force f (exported) to ``port.sum`` = ẋ + c f (a series
    damper c = ``series``), ``split.y0`` the position."""
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", LinearSystem(A_OSC, B_OSC, np.eye(2),
                                                         np.zeros((2, 1))))
    split = builder.AddNamedSystem("split", Demultiplexer(2))
    total = builder.AddNamedSystem("sum", Adder(2, 1))
    damper = builder.AddNamedSystem("damper", Gain(series, 1))
    port = builder.AddNamedSystem("port", Adder(2, 1))
    law = builder.AddNamedSystem("law", TunableGain([("y", 2)], "u", initial=[[-1.0, -1.0]],
                                                    period=period))
    builder.Connect(total.get_output_port(), plant.get_input_port())
    builder.Connect(plant.get_output_port(), split.get_input_port())
    builder.Connect(plant.get_output_port(), law.GetInputPort("y"))
    builder.Connect(law.GetOutputPort("u"), total.get_input_port(0))
    builder.ExportInput(total.get_input_port(1), "force")
    builder.ConnectInput("force", damper.get_input_port())
    builder.Connect(split.get_output_port(1), port.get_input_port(0))
    builder.Connect(damper.get_output_port(), port.get_input_port(1))
    return builder.Build()


@pytest.mark.slow  # 0.7 s
def test_a_sampled_passivity_goal_keeps_the_discrete_port_passive_on_a_dense_circle():
    # force -> position minimized at T = 0.2 s, the port force -> ẋ + 0.3 f passive (shortage
    # 1e-3): unconstrained the optimum's port dips to Re T_d = -29 near Nyquist; tuned, on a
    # dense grid of the unit circle of the discrete loop built with SciPy, Re T_d >= -δ and
    # reaches it (active), and the check's value is that grid's scattering peak
    period, c = 0.2, 0.3
    passivity = PassivityGoal("force", "port.sum")
    result = tune(_series_port_loop(period, c), ["law"],
                  [GainGoal("force", "split.y0"), passivity], starts=1)
    Ad, Bd = _zoh(A_OSC, B_OSC, period)
    z = np.exp(1j * np.linspace(0.0, np.pi, 20001))
    X = np.linalg.solve(z[:, None, None] * np.eye(2) - (Ad + Bd @ result.gains["law"]),
                        np.broadcast_to(Bd, (z.size, 2, 1)))
    port = X[:, 1, 0] + c
    assert port.real.min() >= -passivity.shortage * (1 + 1e-6)
    assert port.real.min() <= -0.5 * passivity.shortage  # active
    shifted = port + passivity.shortage
    grid = np.abs((shifted - 1) / (shifted + 1)).max()
    check = result.checks[1]
    assert check.kind == "passivity" and check.met and check.sample_time == period
    assert grid <= check.achieved <= grid * (1 + 1e-6)


@pytest.mark.slow  # Matplotlib's import (0.5 s)
def test_a_sampled_damping_panel_draws_the_spiral_of_constant_damping():
    # the panel's boundary is the goal's in z: every drawn point has damping ζ on ln(z)/T
    from types import SimpleNamespace

    from hinfblocks.diagrams.tuning import plot_goals
    from hinfblocks.diagrams.tuning.tuner import GoalCheck

    poles = np.array([0.8 + 0.3j, 0.8 - 0.3j])
    check = GoalCheck("damping 0.3", "damping", True, 0, 0.3, float(sampled_damping(poles).min()),
                      complex(poles[0]), True, poles=poles, sample_time=0.1)
    axes = plot_goals(SimpleNamespace(checks=(check,))).axes[0]
    spiral = [line for line in axes.get_lines() if line.get_label() == "damping 0.3"][0]
    z = spiral.get_xdata() + 1j * spiral.get_ydata()
    np.testing.assert_allclose(sampled_damping(z[1:]), 0.3, rtol=1e-9)
    assert axes.get_xlabel() == "Re z"

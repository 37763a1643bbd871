"""The solver-independent core: peak gains, LFTs, realizations."""

import numpy as np
import pytest

from hinfblocks.synthesis.systems.lti import (
    StateSpace,
    balanced_coordinates,
    is_stable,
    series,
    transfer_function_to_state_space,
    zoh_discretization,
)
from hinfblocks.synthesis.systems.norms import (
    discrete_peak_gain,
    grid_peak,
    hinf_norm,
    peak_gain,
    sigma_max_at,
    sigma_max_on,
    tracked_peak,
)
from hinfblocks.synthesis.systems.plant import GeneralizedPlant, lft_lower, lft_upper


def random_stable(rng, n, p, m):
    A = rng.normal(size=(n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + rng.uniform(0.1, 2.0)) * np.eye(n)
    return StateSpace(A, rng.normal(size=(n, m)), rng.normal(size=(p, n)), rng.normal(size=(p, m)))


def test_first_order_closed_forms():
    # G = 1/(s + 2): peak 1/2 at DC; on |ω| ≥ 3 the peak is 1/|3j + 2| = 1/√13.
    g = transfer_function_to_state_space([1.0], [1.0, 2.0])
    assert hinf_norm(g).value == pytest.approx(0.5, rel=1e-9)
    assert peak_gain(g, (3.0, np.inf)).value == pytest.approx(1 / np.sqrt(13), rel=1e-9)


def test_resonance_closed_form():
    # G = ω_n² / (s² + 2ζω_n s + ω_n²): peak 1/(2ζ√(1-ζ²)) at ω_n√(1-2ζ²).
    wn, zeta = 10.0, 0.05
    g = transfer_function_to_state_space([wn**2], [1.0, 2 * zeta * wn, wn**2])
    peak = hinf_norm(g)
    assert peak.value == pytest.approx(1 / (2 * zeta * np.sqrt(1 - zeta**2)), rel=1e-8)
    assert peak.frequency == pytest.approx(wn * np.sqrt(1 - 2 * zeta**2), rel=1e-4)
    # Below the resonance band the peak sits at the band edge.
    edge = peak_gain(g, (0.0, 5.0))
    assert edge.value == pytest.approx(abs(g.evaluate(5j)[0, 0]), rel=1e-9)


@pytest.mark.parametrize("seed", range(8))
def test_peak_gain_against_a_dense_grid(seed):
    rng = np.random.default_rng(seed)
    g = random_stable(rng, 5, 2, 3)
    for band in [(0.0, np.inf), (0.0, 1.0), (0.5, 4.0), (2.0, np.inf)]:
        peak = peak_gain(g, band)
        grid = grid_peak(g, band, points=20000)
        assert grid <= peak.upper * (1 + 1e-9)
        assert peak.value == pytest.approx(grid, rel=1e-3)


def test_peak_gain_rejects_poles_on_the_axis_in_the_band():
    integrator = transfer_function_to_state_space([1.0], [1.0, 0.0])
    with pytest.raises(ValueError, match="pole on the imaginary axis"):
        peak_gain(integrator, (0.0, 1.0))
    with pytest.raises(ValueError, match="stable systems only"):
        hinf_norm(transfer_function_to_state_space([1.0], [1.0, -1.0]))


def test_lft_lower_equals_the_transfer_function_formula():
    rng = np.random.default_rng(3)
    sys = random_stable(rng, 4, 3, 3)
    plant = GeneralizedPlant(sys, [("w", 1), ("u", 2)], [("z", 1), ("y", 2)])
    controller = random_stable(rng, 2, 2, 2)
    closed = lft_lower(plant, controller)
    for s in [0.3j, 2.0j, 1 + 5j]:
        P = sys.evaluate(s)
        P11, P12, P21, P22 = P[:1, :1], P[:1, 1:], P[1:, :1], P[1:, 1:]
        K = controller.evaluate(s)
        expected = P11 + P12 @ K @ np.linalg.solve(np.eye(2) - P22 @ K, P21)
        np.testing.assert_allclose(closed.system.evaluate(s), expected, rtol=1e-9)
    assert closed.inputs == (("w", 1),) and closed.outputs == (("z", 1),)


def test_lft_upper_equals_the_formula_and_checks_well_posedness():
    rng = np.random.default_rng(4)
    sys = random_stable(rng, 3, 4, 4)
    plant = GeneralizedPlant(sys, [("w_r", 2), ("w", 2)], [("z_r", 2), ("z", 2)])
    delta = 0.4 * np.eye(2)
    closed = lft_upper(plant, delta)
    s = 1.5j
    P = sys.evaluate(s)
    M11, M12, M21, M22 = P[:2, :2], P[:2, 2:], P[2:, :2], P[2:, 2:]
    expected = M22 + M21 @ delta @ np.linalg.solve(np.eye(2) - M11 @ delta, M12)
    np.testing.assert_allclose(closed.system.evaluate(s), expected, rtol=1e-9)
    singular = GeneralizedPlant(StateSpace.static(np.eye(2)), [("w_r", 1), ("w", 1)],
                                [("z_r", 1), ("z", 1)])
    with pytest.raises(ValueError, match="not well posed"):
        lft_upper(singular, [[1.0]])


def test_named_partitions_and_their_errors():
    plant = GeneralizedPlant.from_blocks(
        A=[[-1.0]], B={"w": [[1.0]], "u": [[2.0]]}, C={"z": [[3.0]], "y": [[4.0]]},
        D={("z", "u"): [[5.0]]}, inputs=[("w", 1), ("u", 1)], outputs=[("z", 1), ("y", 1)])
    assert plant.B("u")[0, 0] == 2.0 and plant.D("z", "u")[0, 0] == 5.0
    assert plant.D("y", "w")[0, 0] == 0.0
    with pytest.raises(KeyError, match="no input signal 'v'"):
        plant.B("v")
    with pytest.raises(ValueError, match=r"B\['u'\] must have shape"):
        GeneralizedPlant.from_blocks(A=[[-1.0]], B={"u": [[1.0, 2.0]]}, C={}, D={},
                                     inputs=[("u", 1)], outputs=[("y", 1)])
    with pytest.raises(ValueError, match="blocks name unknown signals"):
        GeneralizedPlant.from_blocks(A=[[-1.0]], B={"q": [[1.0]]}, C={}, D={},
                                     inputs=[("u", 1)], outputs=[("y", 1)])
    with pytest.raises(ValueError, match="the controller must map 'y'"):
        lft_lower(plant, np.ones((2, 2)))


def test_balanced_coordinates_balance_the_gramians():
    from scipy.linalg import solve_continuous_lyapunov

    g = transfer_function_to_state_space([-0.1064, -279.4], [1.0, 81.64, 5821.0, 1389.0])
    balanced = g.similarity(balanced_coordinates(g))
    Wc = solve_continuous_lyapunov(balanced.A, -balanced.B @ balanced.B.T)
    Wo = solve_continuous_lyapunov(balanced.A.T, -balanced.C.T @ balanced.C)
    np.testing.assert_allclose(Wc, Wo, atol=1e-10 * np.abs(Wc).max())
    np.testing.assert_allclose(Wc, np.diag(np.diag(Wc)), atol=1e-10 * np.abs(Wc).max())
    omega = np.geomspace(0.1, 1e3, 30)
    np.testing.assert_allclose(balanced.frequency_response(omega), g.frequency_response(omega),
                               rtol=1e-9)


@pytest.mark.parametrize("seed", [0] + [pytest.param(s, marks=pytest.mark.slow) for s in (1, 2, 3)])
def test_discrete_peak_gain_against_a_dense_grid_on_the_unit_circle(seed):
    rng = np.random.default_rng(100 + seed)
    n, p, m = 4, 2, 2
    A = rng.normal(size=(n, n))
    A *= 0.9 / np.max(np.abs(np.linalg.eigvals(A)))
    B, C, D = rng.normal(size=(n, m)), rng.normal(size=(p, n)), rng.normal(size=(p, m))
    for band in [(0.0, np.pi), (0.0, 0.3), (0.5, 2.0)]:
        theta = np.linspace(*band, 20001)
        pencils = np.exp(1j * theta)[:, None, None] * np.eye(n) - A
        responses = C @ np.linalg.solve(pencils, np.broadcast_to(B, (theta.size, n, m))) + D
        grid = np.linalg.svd(responses, compute_uv=False)[:, 0].max()
        peak = discrete_peak_gain(A, B, C, D, band)
        assert grid <= peak.upper * (1 + 1e-9)
        assert peak.value == pytest.approx(grid, rel=1e-4)
        assert band[0] - 1e-12 <= peak.frequency <= band[1] + 1e-12


def test_zoh_discretization_of_a_first_order_lag():
    # 1/(s + a) sampled every T: A_d = e^{-aT}, B_d = (1 - e^{-aT}) / a.
    a, T = 3.0, 0.01
    sampled = zoh_discretization(transfer_function_to_state_space([1.0], [1.0, a]), T)
    assert sampled.dt == T and sampled.discrete
    assert sampled.A[0, 0] == pytest.approx(np.exp(-a * T), rel=1e-14)
    assert sampled.B[0, 0] == pytest.approx((1 - np.exp(-a * T)) / a, rel=1e-12)
    with pytest.raises(ValueError, match="period must be a positive"):
        zoh_discretization(transfer_function_to_state_space([1.0], [1.0, a]), 0.0)


# -- discrete time on the system (issue 9) ---------------------------------------------------
def test_sample_time_is_carried_and_checked():
    lag = StateSpace([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.01)
    assert lag.discrete and lag.dt == 0.01 and lag.nyquist == pytest.approx(np.pi / 0.01)
    assert StateSpace([[-1.0]], [[1.0]], [[1.0]], [[0.0]], dt=0).dt is None
    for bad in (-1.0, np.inf, np.nan, True, "0.1"):
        with pytest.raises(ValueError, match="dt must be None or 0"):
            StateSpace([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=bad)
    # Derived systems keep the sample time.
    assert lag.select([0], [0]).dt == 0.01 and lag.similarity(np.array([[2.0]])).dt == 0.01


def test_one_stability_test_for_both_domains():
    # z = 0.9 is stable in discrete time and unstable in continuous time; z = -1.2 neither.
    assert is_stable([0.9 + 0.0j], dt=0.1) and not is_stable([0.9 + 0.0j])
    assert not is_stable([-1.2], dt=0.1) and is_stable([-1.2])
    assert not is_stable([1.0 - 1e-12], dt=0.1)  # inside the unit circle, but within the margin
    assert is_stable([], dt=0.1) and is_stable(np.zeros(0))
    system = StateSpace(np.diag([0.5, -0.99]), np.ones((2, 1)), np.ones((1, 2)), [[0.0]], dt=1e-3)
    assert system.is_stable() and is_stable(system) and not is_stable(system.with_sample_time(None))
    assert system.spectral_abscissa() == pytest.approx(np.log(0.99) / 1e-3)
    assert system.poles()[0] == pytest.approx(0.5)  # sorted by real part in both domains
    with pytest.raises(ValueError, match="contradicts the system's sample time"):
        is_stable(system, dt=0.5)


def test_discrete_frequency_response_is_the_transfer_function_on_the_unit_circle():
    T = 0.05
    system = zoh_discretization(random_stable(np.random.default_rng(3), 3, 2, 2), T)
    omega = np.array([0.0, 1.0, 30.0, np.pi / T])
    response = system.frequency_response(omega)
    for k, w in enumerate(omega):
        np.testing.assert_allclose(response[k], system.evaluate(np.exp(1j * w * T)), rtol=1e-12)


def test_discrete_peak_gain_in_rad_per_second_matches_the_normalized_one():
    T = 0.02
    system = zoh_discretization(random_stable(np.random.default_rng(4), 4, 1, 2), T)
    peak = peak_gain(system, (0.0, 40.0))
    normalized = discrete_peak_gain(system.A, system.B, system.C, system.D, (0.0, 40.0 * T))
    assert peak.value == pytest.approx(normalized.value, rel=1e-12)
    assert peak.frequency == pytest.approx(normalized.frequency / T, rel=1e-9)
    grid = grid_peak(system, (0.0, 40.0), points=20000)
    assert grid <= peak.upper * (1 + 1e-12) and peak.value == pytest.approx(grid, rel=1e-4)
    # The full band ends at the Nyquist frequency.
    assert peak_gain(system).upper >= grid_peak(system, (0.0, np.inf), points=20000)


def test_combining_domains_is_an_error_and_lfts_keep_the_sample_time():
    T = 0.01
    discrete = zoh_discretization(transfer_function_to_state_space([1.0], [1.0, 2.0]), T)
    continuous = transfer_function_to_state_space([1.0], [1.0, 3.0])
    with pytest.raises(ValueError, match="different domains"):
        series(discrete, continuous)
    with pytest.raises(ValueError, match="needs a continuous system"):
        zoh_discretization(discrete, T)
    plant = GeneralizedPlant.from_blocks(
        [[0.9]], {"w": [[1.0]], "u": [[1.0]]}, {"z": [[1.0]], "y": [[1.0]]}, {},
        [("w", 1), ("u", 1)], [("z", 1), ("y", 1)], dt=T)
    closed = lft_lower(plant, [[-0.5]])
    assert closed.system.dt == T and closed.subsystem(["z"], ["w"]).dt == T
    assert closed.system.A[0, 0] == pytest.approx(0.4)
    with pytest.raises(ValueError, match="different domains"):
        lft_lower(plant, continuous)


def test_movable_part_of_a_long_chain_keeps_every_mode():
    """A 50-body chain driven at one end: its Krylov vectors decay geometrically, and the
    staircase must still return an orthonormal basis and the chain's own spectrum (before
    reorthogonalization it lost orthogonality and reported a +0.13 rad/s mode on 20 states)."""
    from hinfblocks.synthesis.models.chain import mass_spring_chain
    from hinfblocks.synthesis.systems.fixed_modes import movable_part

    for masses in (10, 50):
        plant = mass_spring_chain(masses)
        minimal, T, fixed = movable_part(plant.A, plant.B("u"), plant.C("y"))
        assert fixed.size == 0 and minimal.n_states == 2 * masses
        assert np.linalg.norm(T.T @ T - np.eye(T.shape[1])) < 1e-10
        np.testing.assert_allclose(np.sort_complex(minimal.poles()),
                                   np.sort_complex(plant.system.poles()), rtol=1e-9, atol=1e-9)


def test_pbh_finds_exactly_the_uncontrollable_and_unobservable_modes():
    from hinfblocks.synthesis.systems.fixed_modes import pbh_fixed_modes

    A = np.diag([-1.0, -2.0, -3.0])
    B = np.array([[1.0], [0.0], [1.0]])   # mode -2 not reached
    C = np.array([[1.0, 1.0, 0.0]])       # mode -3 not seen
    np.testing.assert_allclose(np.sort(pbh_fixed_modes(A, B, C, 1e-9).real), [-3.0, -2.0])


def test_a_system_without_inputs_or_outputs_has_zero_gain_everywhere():
    """No inputs (or no outputs): every σ_max is 0, and the peak functions say so instead of
    indexing an empty singular-value array."""
    A = np.array([[-1.0, 2.0], [0.0, -3.0]])
    for system in (StateSpace(A, np.zeros((2, 0)), np.eye(2), np.zeros((2, 0))),
                   StateSpace(A, np.eye(2), np.zeros((0, 2)), np.zeros((0, 2)))):
        assert sigma_max_at(system, 1.0) == 0.0 and sigma_max_at(system, np.inf) == 0.0
        np.testing.assert_array_equal(sigma_max_on(system, [0.0, 2.0, np.inf]), 0.0)
        assert peak_gain(system).value == 0.0
        assert tracked_peak(system, (0.0, np.inf)).value == 0.0

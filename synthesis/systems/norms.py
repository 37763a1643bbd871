"""Peak gains of LTI systems over a frequency band, computed without any LMI solver.

The peak of :math:`\\sigma_{\\max}(G(j\\omega))` over a band
:math:`\\omega_{lo} \\le \\omega \\le \\omega_{hi}` (``omega_hi = inf`` gives the
:math:`H_\\infty` norm of a stable system) is found by the level-set method of
Boyd, Balakrishnan & Kabamba (1989) in the quadratically convergent form of
Bruinsma & Steinbuch (1990): for a level :math:`\\gamma` that is not a singular
value of :math:`D`, with :math:`R = \\gamma^2 I - D^T D`,

.. math::

    H(\\gamma) = \\begin{bmatrix} A + B R^{-1} D^T C & B R^{-1} B^T \\\\
                 -C^T (I + D R^{-1} D^T) C & -(A + B R^{-1} D^T C)^T \\end{bmatrix}

has the eigenvalue :math:`j\\omega` exactly when :math:`\\gamma` is a singular
value of :math:`G(j\\omega)`. Restricting the crossings to the band gives the
band-limited peak used for finite-frequency specifications. The crossings are
computed as the finite eigenvalues of the equivalent pencil (no :math:`R^{-1}`;
see :func:`_crossings`), and every result is cross-checked on a grid refined by
a local search (:func:`peak_gain`), so that the upper end bounds the true peak
also just above :math:`\\sigma_{\\max}(D)`, for nearly lossless modes, very
fast poles and badly scaled data.

This module also builds the frequency grid of every dense-grid check
(:func:`frequency_grid`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigvals
from scipy.optimize import minimize_scalar

from .lti import StateSpace, bilinear_equivalent

__all__ = [
    "PEAK_RTOL", "GRID_FLOOR", "GRID_CEILING", "PeakGain", "peak_gain", "hinf_norm",
    "grid_peak", "frequency_grid", "discrete_peak_gain", "bilinear_equivalent",
    "LEVEL_SET", "GRID_RESTART", "tracked_peak", "sigma_max_at", "sigma_max_on",
    "log_frequency_maximum",
]

#: Relative accuracy of a computed peak: the true peak lies in
#: ``[value, value * (1 + PEAK_RTOL)]``.
PEAK_RTOL = 1e-7

#: A finite eigenvalue of the level-set pencil counts as a crossing (a trial
#: frequency) when its real part is below this fraction of ``max(1, |λ|)``.
#: Generous on purpose: a false crossing only adds a trial frequency, a missed
#: one would stop the search early. The pencil's eigenvalues are backward
#: stable (QZ: simple crossings about 1e-13 off the axis where the Hamiltonian
#: with :math:`R^{-1}` put them 1e-6 off), but a nearly double crossing (a
#: level just below a local peak) splits off the axis by ~sqrt(eps x cond).
#: Measured on 580 random systems (tests/.../test_peak_gain_soundness.py): with
#: the pencil not yet equilibrated, 1e-6 missed such pairs on 6 of 190 with
#: fast poles; equilibrated, none at 1e-6; 1e-4 keeps a factor 100 in hand.
CROSSING_RTOL = 1e-4

#: A pole closer than this (relative to its modulus, plus
#: :data:`AXIS_POLE_ATOL`) to the imaginary axis inside the band makes the
#: peak infinite.
AXIS_POLE_RTOL = 1e-10
#: Absolute part of the axis-pole test (rad/s), for poles at the origin.
AXIS_POLE_ATOL = 1e-12

#: :func:`tracked_peak` (an optimizer's inner loop) tests its levels γ on the Hamiltonian
#: matrix, half the cost of the pencil's QZ, while :math:`\sigma_{\max}(D) \le` this times γ:
#: :math:`R = \gamma^2 I - D^TD` is then conditioned better than 1/(1 - 0.25) = 4/3, far from
#: the near-singular :math:`R` that pushed crossings off the axis. :func:`peak_gain` (the
#: verification) always uses the pencil.
HAMILTONIAN_D_RATIO = 0.5

#: Row/column equilibration sweeps of the level-set pencil: each halves the
#: log-spread of the norms; 8 bring a 1e12 spread to within a factor 4.
EQUILIBRATION_SWEEPS = 8

#: A level within this fraction of a singular value of D is moved up by
#: ``4 * rtol``: at a singular value of D the pencil has an infinite
#: eigenvalue of higher multiplicity and the finite ones lose accuracy.
D_SINGULAR_RTOL = 1e-12

#: The cross-check grid: points per decade over the decades the system's
#: dynamics span (its pole moduli, widened by :data:`GRID_MARGIN_DECADES`).
CHECK_POINTS_PER_DECADE = 30
#: Decades added below the slowest and above the fastest pole modulus.
GRID_MARGIN_DECADES = 2.0
#: Cap on the cross-check grid's size (a system spanning 20 decades).
CHECK_MAX_POINTS = 600
#: Local maxima of the cross-check grid refined by a bounded scalar search.
REFINED_MAXIMA = 3
#: The search's tolerance in log ω: 1e-10 relative in frequency, where σ is
#: flat to ~1e-20 relative at a smooth maximum.
LOCAL_SEARCH_XATOL = 1e-10
#: :func:`tracked_peak` refines its start frequency within this factor of it.
TRACK_WINDOW = 1.2

#: Default lowest positive frequency of a log-spaced grid (rad/s) and the
#: highest when the band is unbounded: the band responses of the plants here
#: (poles from ~1e-2 to ~1e4 rad/s) are flat beyond both.
GRID_FLOOR = 1e-4
#: The highest grid frequency (rad/s) on an unbounded band (see :data:`GRID_FLOOR`).
GRID_CEILING = 1e6

#: ``PeakGain.method`` of a peak bracketed by the level-set test.
LEVEL_SET = "level set"
#: ``PeakGain.method`` when the cross-check grid (refined by a local search)
#: found more than the level set's upper end and the level set was restarted
#: from the grid's point: the bracket then rests on the grid and the restart.
GRID_RESTART = "level set restarted from the grid"


@dataclass(frozen=True)
class PeakGain:
    """The peak of :math:`\\sigma_{\\max}(G(\\lambda))` over a band.

    Attributes
    ----------
    value : float
        A value attained at ``frequency``; the true peak is within
        ``[value, upper]``.
    upper : float
        An upper bound: no level crossing above it in the band.
    frequency : float
        Where ``value`` is attained (rad/s); ``inf`` for the feedthrough.
    method : str
        :data:`LEVEL_SET`, or :data:`GRID_RESTART` when the cross-check grid
        contradicted the first level-set bracket (an ill-conditioned pencil).
    note : str
        What the cross-check saw ("" when it agreed).
    """

    value: float
    upper: float
    frequency: float
    method: str = LEVEL_SET
    note: str = ""


def frequency_grid(band: tuple[float, float], points: int, spacing: str = "log",
                   floor: float = GRID_FLOOR, ceiling: float = GRID_CEILING) -> np.ndarray:
    """The frequency grid (rad/s) of every dense-grid check over a band.

    Parameters
    ----------
    band : (float, float)
        ``(lo, hi)`` in rad/s; an infinite ``hi`` ends the grid at ``ceiling``.
    points : int
        Number of log-spaced points (``"log"``), or of log- plus linear-spaced
        points together (``"log+linear"``, half each).
    spacing : {"log", "log+linear"}
        ``"log"``: ``lo`` and ``points`` points from ``max(lo, floor)`` to the
        top, geometrically spaced. ``"log+linear"``: the sorted union of
        ``points // 2`` linear and ``points // 2`` geometric points (a band
        ending at a Nyquist frequency, where the response is not flat).
    """
    lo, hi = float(band[0]), float(band[1])
    top = hi if np.isfinite(hi) else ceiling
    if spacing == "log":
        return np.concatenate([[lo], np.geomspace(max(lo, floor), top, points)])
    if spacing == "log+linear":
        return np.unique(np.concatenate([np.linspace(lo, top, points // 2),
                                         np.geomspace(max(lo, floor), top, points // 2)]))
    raise ValueError(f"spacing must be 'log' or 'log+linear'; got {spacing!r}")


def sigma_max_at(system: StateSpace, omega: float) -> float:
    """:math:`\\sigma_{\\max}(G(j\\omega))` of a continuous system at one ω (rad/s; the
    feedthrough's at ``inf``)."""
    if not system.D.size:  # no inputs or no outputs: the gain is zero
        return 0.0
    if np.isinf(omega):
        return float(np.linalg.svd(system.D, compute_uv=False)[0])
    # svd(...)[0] is norm(..., 2) without its axis handling (the same LAPACK call and value)
    return float(np.linalg.svd(system.evaluate(1j * omega), compute_uv=False)[0])


def _equilibrated(M: np.ndarray, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(D_l M D_r, D_l N D_r)`` with diagonal powers of 2 that even out row and column norms.

    The pencil's eigenvalues do not change (no rounding either); without it a
    system with fast poles in badly scaled coordinates (``B`` ~ 1e-3, ``C`` ~
    1e2, ``A`` ~ 1e6) gave crossings 1e-3 off the axis, 1e-11 with it.
    """
    squared = (np.abs(M) + np.abs(N)) ** 2
    left, right = np.ones(len(M)), np.ones(len(M))
    for _ in range(EQUILIBRATION_SWEEPS):  # row and column 2-norms of diag(l) |M| diag(r)
        rows = left * np.sqrt(squared @ right**2)
        row_steps = np.round(0.5 * np.log2(np.where(rows > 0, rows, 1.0)))
        left = left / 2.0 ** row_steps
        cols = right * np.sqrt(left**2 @ squared)
        col_steps = np.round(0.5 * np.log2(np.where(cols > 0, cols, 1.0)))
        right = right / 2.0 ** col_steps
        if not (row_steps.any() or col_steps.any()):
            break  # a sweep that moves nothing: every later sweep would repeat it
    return left[:, None] * M * right[None, :], left[:, None] * N * right[None, :]


def _crossings(system: StateSpace, gamma: float) -> np.ndarray:
    """Frequencies ω ≥ 0 at which ``gamma`` may be a singular value of G(jω).

    The finite eigenvalues :math:`j\\omega` of the pencil :math:`M - \\lambda N`,

    .. math::

        M = \\begin{bmatrix} A & 0 & B & 0 \\\\ 0 & -A^T & 0 & -C^T \\\\
            0 & B^T & -\\gamma I & D^T \\\\ C & 0 & D & -\\gamma I \\end{bmatrix},
        \\quad N = \\operatorname{diag}(I, I, 0, 0),

    (:math:`\\lambda x = Ax + Bu,\\ \\lambda q = -A^Tq - C^Tv,\\ \\gamma u = B^Tq + D^Tv,\\
    \\gamma v = Cx + Du`), computed by QZ without forming
    :math:`R^{-1} = (\\gamma^2 I - D^TD)^{-1}`, which near :math:`\\sigma_{\\max}(D)`
    is ill-conditioned and pushes crossings off the axis; the pencil is
    equilibrated first (:func:`_equilibrated`).
    """
    A, B, C, D = system.A, system.B, system.C, system.D
    n, (p, m) = system.n_states, D.shape
    M = np.zeros((2 * n + m + p, 2 * n + m + p))
    M[:n, :n], M[:n, 2 * n:2 * n + m] = A, B
    M[n:2 * n, n:2 * n], M[n:2 * n, 2 * n + m:] = -A.T, -C.T
    M[2 * n:2 * n + m, n:2 * n], M[2 * n:2 * n + m, 2 * n + m:] = B.T, D.T
    M[2 * n:2 * n + m, 2 * n:2 * n + m] = -gamma * np.eye(m)
    M[2 * n + m:, :n], M[2 * n + m:, 2 * n:2 * n + m] = C, D
    M[2 * n + m:, 2 * n + m:] = -gamma * np.eye(p)
    N = np.zeros_like(M)
    N[:2 * n, :2 * n] = np.eye(2 * n)
    eig = eigvals(*_equilibrated(M, N))
    return _axis_frequencies(eig[np.isfinite(eig)])


def _hamiltonian_crossings(system: StateSpace, gamma: float) -> np.ndarray:
    r""":func:`_crossings` from the Hamiltonian matrix, where :math:`\sigma_{\max}(D)` is at
    most :data:`HAMILTONIAN_D_RATIO` γ (the pencil's elsewhere).

    .. math::

        H = \begin{bmatrix} A_R & \gamma B R^{-1} B^T \\ -\gamma C^T S^{-1} C & -A_R^T
            \end{bmatrix}, \quad A_R = A + B R^{-1} D^T C,\ R = \gamma^2 I - D^TD,\
            S = \gamma^2 I - DD^T,

    whose imaginary eigenvalues :math:`j\omega` are the frequencies where γ is a singular
    value of :math:`G(j\omega)` (Boyd, Balakrishnan & Kabamba, 1989): a standard eigenproblem
    of order 2n, half the cost of the pencil's QZ. :math:`R` and :math:`S` are conditioned
    better than 4/3 here (the near-singular :math:`R` that moved crossings off the axis, see
    :data:`CROSSING_RTOL`, takes the pencil).
    """
    D = system.D
    if D.size and np.linalg.svd(D, compute_uv=False)[0] > HAMILTONIAN_D_RATIO * gamma:
        return _crossings(system, gamma)
    return _axis_frequencies(np.linalg.eigvals(_hamiltonian(system, gamma)))


def _axis_frequencies(eig: np.ndarray) -> np.ndarray:
    """``|Im λ|`` of the eigenvalues within :data:`CROSSING_RTOL` of the imaginary axis."""
    on_axis = np.abs(eig.real) <= CROSSING_RTOL * np.maximum(1.0, np.abs(eig))
    return np.unique(np.abs(eig[on_axis].imag))


def _hamiltonian(system: StateSpace, gamma: float) -> np.ndarray:
    """:math:`H` of :func:`_hamiltonian_crossings` (γ above σ_max(D))."""
    A, B, C, D = system.A, system.B, system.C, system.D
    (p, m) = D.shape
    R_inv_Bt = np.linalg.solve(gamma**2 * np.eye(m) - D.T @ D, B.T)
    A_R = A + R_inv_Bt.T @ D.T @ C
    lower = -gamma * C.T @ np.linalg.solve(gamma**2 * np.eye(p) - D @ D.T, C)
    upper = gamma * B @ R_inv_Bt
    # the blocks written into one array (np.block's values, without its nesting checks)
    n = A_R.shape[0]
    H = np.empty((2 * n, 2 * n), np.result_type(A_R, upper, lower))
    H[:n, :n], H[:n, n:], H[n:, :n], H[n:, n:] = A_R, upper, lower, -A_R.T
    return H


def _check_band(system: StateSpace, band, poles=None) -> tuple[float, float]:
    lo, hi = float(band[0]), float(band[1])
    if not (0.0 <= lo < hi):
        raise ValueError(f"band must satisfy 0 <= lo < hi; got ({lo}, {hi})")
    poles = system.poles() if poles is None else np.asarray(poles, dtype=complex)
    near_axis = np.abs(poles.real) <= AXIS_POLE_RTOL * np.abs(poles) + AXIS_POLE_ATOL
    in_band = (np.abs(poles.imag) >= lo) & (np.abs(poles.imag) <= hi)
    if np.any(near_axis & in_band):
        raise ValueError(
            f"the system has a pole on the imaginary axis inside the band ({lo}, {hi}) rad/s: "
            f"{poles[near_axis & in_band][0]:.6g}; its peak gain is infinite"
        )
    return lo, hi


def _trial_frequencies(system: StateSpace, lo: float, hi: float) -> list[float]:
    """Band edges, the pole frequencies inside the band and two interior points."""
    trial = [lo] + ([hi] if np.isfinite(hi) else [np.inf])
    trial += [abs(p.imag) for p in system.poles() if lo <= abs(p.imag) <= hi]
    trial += [abs(p) for p in system.poles() if lo <= abs(p) <= hi]
    return trial + [lo + (min(hi, GRID_CEILING) - lo) * f for f in (0.1, 0.5)]


def _level_set(system: StateSpace, lo: float, hi: float, lower: float, frequency: float,
               rtol: float, max_iterations: int, sigma=None, crossings=None
               ) -> tuple[float, float, float]:
    """Bruinsma–Steinbuch iteration from a value ``lower`` attained at ``frequency``.

    ``sigma``: :math:`\\sigma_{\\max}` at an array of frequencies (default: one evaluation
    of the system each); ``crossings``: the level test (default :func:`_crossings`, or
    :func:`_hamiltonian_crossings`). Returns ``(value, upper, frequency)``.
    """
    crossings = _crossings if crossings is None else crossings
    if sigma is None:
        def sigma(frequencies):
            return np.array([sigma_max_at(system, w) for w in frequencies])
    d_singular = np.linalg.svd(system.D, compute_uv=False) if system.D.size else np.zeros(0)
    for _ in range(max_iterations):
        gamma = (1.0 + 2.0 * rtol) * lower
        if np.any(np.abs(d_singular - gamma) <= D_SINGULAR_RTOL * gamma):
            gamma *= 1.0 + 4.0 * rtol
        omegas = crossings(system, gamma)
        omegas = omegas[(omegas >= lo) & (omegas <= hi)]
        if omegas.size == 0:
            return lower, gamma, frequency
        points = np.unique(np.concatenate([[lo], omegas, [hi] if np.isfinite(hi) else []]))
        mids = 0.5 * (points[:-1] + points[1:]) if points.size > 1 else points
        # The crossings themselves too: a nearly double one (a level just below a local
        # peak) comes out as one frequency, with the interval above the level around it.
        candidates = np.concatenate([mids, omegas])
        values = sigma(candidates)
        k = int(np.argmax(values))
        if values[k] <= lower * (1.0 + rtol):
            return lower, gamma, frequency
        lower, frequency = float(values[k]), float(candidates[k])
    raise RuntimeError(
        f"peak_gain did not converge in {max_iterations} iterations (last value {lower:.6g})"
    )


def _check_grid(system: StateSpace, lo: float, hi: float) -> np.ndarray:
    """The cross-check grid: the decades of the dynamics inside the band, pole frequencies."""
    moduli = np.abs(system.poles())
    moduli = moduli[moduli > 0]
    slow = moduli.min() if moduli.size else 1.0
    fast = moduli.max() if moduli.size else 1.0
    bottom = max(lo, slow * 10**-GRID_MARGIN_DECADES)
    top = min(hi, fast * 10**GRID_MARGIN_DECADES)
    extra = [lo] + ([hi] if np.isfinite(hi) else [])
    extra += [abs(p.imag) for p in system.poles() if lo <= abs(p.imag) <= hi]
    if not bottom < top:  # the band lies outside the dynamics' decades: its ends and poles
        return np.unique(extra)
    decades = np.log10(top / bottom)
    count = int(min(CHECK_MAX_POINTS, max(20, CHECK_POINTS_PER_DECADE * decades)))
    return np.unique(np.concatenate([np.geomspace(bottom, top, count), extra]))


def _grid_search(system: StateSpace, lo: float, hi: float) -> tuple[float, float]:
    """``(value, frequency)``: the best point of the cross-check grid after a local search."""
    grid = _check_grid(system, lo, hi)
    values = system.sigma_max(grid)
    best = int(np.argmax(values))
    value, frequency = float(values[best]), float(grid[best])
    interior = np.flatnonzero((values[1:-1] >= values[:-2]) & (values[1:-1] >= values[2:])) + 1
    for k in interior[np.argsort(-values[interior])][:REFINED_MAXIMA]:
        found = log_frequency_maximum(lambda w: sigma_max_at(system, w),
                                      max(grid[k - 1], np.finfo(float).tiny), grid[k + 1])
        if found[0] > value:
            value, frequency = found
    return value, frequency


def log_frequency_maximum(function, lo: float, hi: float,
                          xatol: float = LOCAL_SEARCH_XATOL) -> tuple[float, float]:
    """``(value, ω)``: a bounded scalar search for the maximum of ``function(ω)`` over
    ``0 < lo <= ω <= hi`` (rad/s) in :math:`\\log\\omega`, to ``xatol`` in the logarithm."""
    found = minimize_scalar(lambda x: -function(float(np.exp(x))),
                            bounds=(np.log(lo), np.log(hi)), method="bounded",
                            options={"xatol": xatol})
    return float(-found.fun), float(np.exp(found.x))


def _bracket(system: StateSpace, lo: float, hi: float, trial, rtol: float,
             max_iterations: int) -> tuple[float, float, float]:
    """``(value, upper, frequency)`` of the level set started from the best trial frequency
    (all zero when the response vanishes at every trial frequency)."""
    values = [sigma_max_at(system, w) for w in trial]
    best = int(np.argmax(values))
    if values[best] == 0.0:
        return 0.0, 0.0, trial[best]
    return _level_set(system, lo, hi, values[best], trial[best], rtol, max_iterations)


def _continuous_peak(system: StateSpace, lo: float, hi: float, rtol: float,
                     max_iterations: int) -> PeakGain:
    """The level-set bracket, cross-checked on a grid; the grid's bracket if they disagree."""
    value, upper, frequency = _bracket(system, lo, hi, _trial_frequencies(system, lo, hi),
                                       rtol, max_iterations)
    if upper == 0.0:
        return PeakGain(0.0, 0.0, frequency)
    grid_value, grid_frequency = _grid_search(system, lo, hi)
    if grid_value <= upper:
        return PeakGain(value, upper, frequency)
    # The level set missed a crossing (an ill-conditioned pencil): restart it from the
    # grid's better point, which it can only raise.
    value, upper, frequency = _level_set(system, lo, hi, grid_value, grid_frequency, rtol,
                                         max_iterations)
    note = (f"the level-set test stopped below the grid value {grid_value:.9g} at "
            f"{grid_frequency:.6g} rad/s (an ill-conditioned pencil); restarted from it")
    return PeakGain(value, upper, frequency, GRID_RESTART, note)


def peak_gain(system: StateSpace, band: tuple[float, float] = (0.0, np.inf),
              rtol: float = PEAK_RTOL, max_iterations: int = 100) -> PeakGain:
    """The peak of :math:`\\sigma_{\\max}(G(\\lambda))` for ``band[0] <= ω <= band[1]`` (rad/s).

    The level-set method on the equilibrated pencil of :func:`_crossings`, then
    cross-checked against a grid over the decades
    of the system's dynamics refined by a local search: when the grid finds
    more than the level set's upper end (an ill-conditioned pencil), the
    level set restarts from that point and the result says so (``method``
    :data:`GRID_RESTART`, ``note``).

    Parameters
    ----------
    system : StateSpace
        Need not be stable (a finite-frequency peak is defined for any system
        without poles on the imaginary axis inside the band), but the full-band
        value is the :math:`H_\\infty` norm only for a stable system. A
        discrete-time system (``dt`` set) is evaluated on the unit circle,
        :math:`\\lambda = e^{j\\omega dt}`, and the band ends at the Nyquist
        frequency :math:`\\pi/dt`.
    band : (float, float)
        Angular frequencies in rad/s, ``0 <= lo < hi <= inf``.

    Raises
    ------
    ValueError
        For a malformed band, or a pole on the imaginary axis (unit circle)
        inside the band (the peak is infinite there).

    Examples
    --------
    >>> from hinfblocks.synthesis.systems.lti import transfer_function_to_state_space
    >>> lag = transfer_function_to_state_space([1.0], [1.0, 2.0])
    >>> round(peak_gain(lag, (3.0, np.inf)).value, 6)  # 1/|3j + 2|
    0.27735
    """
    if system.discrete:
        return _discrete_peak(system, band, rtol)
    lo, hi = _check_band(system, band)
    if system.n_states == 0:
        value = sigma_max_at(system, 0.0)
        return PeakGain(value, value, lo)
    return _continuous_peak(system, lo, hi, rtol, max_iterations)


def tracked_peak(system: StateSpace, band: tuple[float, float], frequencies=(),
                 rtol: float = PEAK_RTOL, max_iterations: int = 100, poles=None,
                 sigma=None, ceiling: float = np.inf) -> PeakGain:
    """The level-set peak of a continuous system started from given frequencies (rad/s).

    The bracket of :func:`peak_gain` without its cross-check grid: the level-set iteration
    starts from the best of ``frequencies`` (e.g. the peak frequencies of a previous, nearby
    system — an optimizer's last iterate), the band edges and the pole frequencies, and its
    upper end bounds the peak as far as the level test's crossings are trusted (the
    Hamiltonian's, :func:`_hamiltonian_crossings`, or the pencil's; the Hamiltonian can miss a
    nearly double crossing of a badly scaled system: with poles at 1e6–1e9 rad/s and states
    scaled by 10^±5 an upper end 2.5e-6 below the peak was seen). Cheaper than
    :func:`peak_gain` by the grid (of up to :data:`CHECK_MAX_POINTS` points and
    :data:`REFINED_MAXIMA` local searches); meant for the inner loop of an optimizer whose
    final point :func:`peak_gain` (the pencil, and a grid) checks. ``poles``: the system's
    poles when the caller has them already (they decide whether a pole on the axis makes the
    peak infinite).
    ``sigma``: the caller's :math:`\\sigma_{\\max}` at an array of frequencies (e.g. from
    an eigendecomposition it has, O(n) per frequency instead of a solve); with it, the best
    start frequency is first refined to its local maximum (:func:`_local_maximum`). Without
    it, the σ values of each level come from one stacked solve. The upper end stays the
    level-set test's (the crossings come from the level test, not from ``sigma``). ``ceiling``:
    when the start value already exceeds it, that value (a lower bound of the peak) is returned
    at once with ``upper = inf`` (an optimizer that rejects any point above the ceiling needs
    no more).
    """
    if system.discrete:
        raise ValueError("tracked_peak is for continuous-time systems; use peak_gain")
    lo, hi = _check_band(system, band, poles)
    if system.n_states == 0:
        value = sigma_max_at(system, 0.0)
        return PeakGain(value, value, lo)
    tracked = [w for w in frequencies if lo <= w <= hi]
    trial = tracked + ([lo] + ([hi] if np.isfinite(hi) else [np.inf]) if tracked
                       else _trial_frequencies(system, lo, hi))
    refine = sigma is not None
    if sigma is None:
        def sigma(frequencies):
            return sigma_max_on(system, frequencies)
    values = sigma(np.asarray(trial, float))
    best = int(np.argmax(values))
    if values[best] == 0.0:
        return PeakGain(0.0, 0.0, trial[best])
    value, frequency = float(values[best]), float(trial[best])
    if refine and value <= ceiling:
        value, frequency = _local_maximum(sigma, value, frequency, lo, hi)
    if value > ceiling:
        return PeakGain(value, np.inf, frequency)
    return PeakGain(*_level_set(system, lo, hi, value, frequency, rtol, max_iterations, sigma,
                                _hamiltonian_crossings))


def sigma_max_on(system: StateSpace, frequencies) -> np.ndarray:
    """:math:`\\sigma_{\\max}(G(j\\omega))` at several ω (rad/s) by one stacked solve (the
    feedthrough's at ``inf``): the per-call overhead of :func:`sigma_max_at`, once."""
    frequencies = np.asarray(frequencies, float)
    values = np.zeros(frequencies.size)
    if not system.D.size:  # no inputs or no outputs: the gain is zero
        return values
    finite = np.isfinite(frequencies)
    if (~finite).any():
        values[~finite] = sigma_max_at(system, np.inf)
    if finite.any():
        pencil = 1j * frequencies[finite, None, None] * np.eye(system.n_states) - system.A
        X = np.linalg.solve(pencil, np.broadcast_to(system.B, (int(finite.sum()),
                                                             *system.B.shape)))
        values[finite] = np.linalg.svd(system.C @ X + system.D, compute_uv=False)[:, 0]
    return values


def _local_maximum(sigma, value: float, frequency: float, lo: float, hi: float):
    """``(value, frequency)`` after a bounded search of ``sigma`` within
    :data:`TRACK_WINDOW` of ``frequency`` (an interior point of the band): a level test at
    the local maximum usually finds no crossing, one eigensolve instead of two."""
    if not (np.isfinite(frequency) and lo < frequency < hi and frequency > 0):
        return value, frequency
    found = log_frequency_maximum(lambda w: float(sigma(np.array([w]))[0]),
                                  max(lo, frequency / TRACK_WINDOW, np.finfo(float).tiny),
                                  min(hi, frequency * TRACK_WINDOW))
    return found if found[0] > value else (value, frequency)


def _discrete_peak(system: StateSpace, band, rtol: float) -> PeakGain:
    """:func:`peak_gain` of a discrete system through its bilinear equivalent (ω in rad/s)."""
    lo, hi = float(band[0]), min(float(band[1]), system.nyquist)
    if not (0.0 <= lo < hi):
        raise ValueError(f"band must satisfy 0 <= lo < hi <= pi/dt = {system.nyquist:.6g} "
                         f"rad/s; got ({band[0]}, {band[1]})")
    theta_lo, theta_hi = lo * system.dt, hi * system.dt
    continuous = bilinear_equivalent(system)
    top = np.inf if theta_hi >= np.pi else np.tan(theta_hi / 2.0)
    peak = peak_gain(continuous, (np.tan(theta_lo / 2.0), top), rtol)
    frequency = 2.0 * float(np.arctan(peak.frequency)) / system.dt
    return PeakGain(peak.value, peak.upper, frequency, peak.method, peak.note)


def hinf_norm(system: StateSpace, rtol: float = PEAK_RTOL) -> PeakGain:
    """The :math:`H_\\infty` norm of a stable system; raises for an unstable one."""
    if not system.is_stable():
        raise ValueError(
            "the H-infinity norm is defined here for stable systems only; "
            f"spectral abscissa {system.spectral_abscissa():.6g}"
        )
    return peak_gain(system, (0.0, np.inf), rtol)


def grid_peak(system: StateSpace, band: tuple[float, float], points: int = 4000) -> float:
    """The largest :math:`\\sigma_{\\max}` on a dense grid over the band (an independent check).

    :func:`frequency_grid` (log-spaced from ``max(lo, 1e-4)``, plus ``lo``
    itself, up to ``1e6`` rad/s plus the feedthrough when ``hi`` is infinite);
    a discrete system's band ends at its Nyquist frequency and its grid is
    log- plus linear-spaced.
    """
    lo, hi = float(band[0]), float(band[1])
    if system.discrete:
        grid = frequency_grid((lo, min(hi, system.nyquist)), points, "log+linear")
        return float(system.sigma_max(grid).max())
    peak = float(system.sigma_max(frequency_grid((lo, hi), points)).max())
    if not np.isfinite(hi):
        peak = max(peak, sigma_max_at(system, np.inf))
    return peak


def discrete_peak_gain(A, B, C, D, band: tuple[float, float] = (0.0, np.pi),
                       rtol: float = PEAK_RTOL) -> PeakGain:
    """Peak of :math:`\\sigma_{\\max}(G(e^{j\\theta}))` over ``band[0] <= θ <= band[1]`` rad/sample.

    ``x[k+1] = A x[k] + B u[k], y = C x + D u``; the band is in normalized
    frequency, :math:`0 \\le \\theta_{lo} < \\theta_{hi} \\le \\pi` (multiply by
    the sample rate for rad/s): :func:`peak_gain` of the system with ``dt = 1``;
    the returned ``frequency`` is θ.
    """
    lo, hi = float(band[0]), float(band[1])
    if not (0.0 <= lo < hi <= np.pi):
        raise ValueError(f"band must satisfy 0 <= lo < hi <= pi (rad/sample); got ({lo}, {hi})")
    return peak_gain(StateSpace(A, B, C, D, dt=1.0), (lo, hi), rtol)

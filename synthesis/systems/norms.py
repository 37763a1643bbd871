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
band-limited peak used for finite-frequency specifications.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .lti import StateSpace

#: Relative accuracy of a computed peak: the true peak lies in
#: ``[value, value * (1 + PEAK_RTOL)]``.
PEAK_RTOL = 1e-7

#: An eigenvalue of the Hamiltonian counts as imaginary when its real part is
#: below this fraction of its modulus. Generous on purpose: a false crossing
#: only adds a trial frequency, a missed one would stop the search early.
IMAGINARY_AXIS_RTOL = 1e-6

#: A pole closer than this (relative to its modulus, plus an absolute 1e-12)
#: to the imaginary axis inside the band makes the peak infinite.
AXIS_POLE_RTOL = 1e-10


@dataclass(frozen=True)
class PeakGain:
    """The peak of :math:`\\sigma_{\\max}(G(j\\omega))` over a band.

    Attributes
    ----------
    value : float
        A value attained at ``frequency``; the true peak is within
        ``[value, upper]``.
    upper : float
        A certified upper bound (no level crossing above it in the band).
    frequency : float
        Where ``value`` is attained (rad/s); ``inf`` for the feedthrough.
    """

    value: float
    upper: float
    frequency: float


def _sigma_max(system: StateSpace, omega: float) -> float:
    if np.isinf(omega):
        return float(np.linalg.norm(system.D, 2)) if system.D.size else 0.0
    return float(np.linalg.norm(system.evaluate(1j * omega), 2))


def _crossings(system: StateSpace, gamma: float) -> np.ndarray:
    """Frequencies ω ≥ 0 at which ``gamma`` is a singular value of G(jω)."""
    A, B, C, D = system.A, system.B, system.C, system.D
    R = gamma**2 * np.eye(D.shape[1]) - D.T @ D
    R_inv = np.linalg.inv(R)
    A_h = A + B @ R_inv @ D.T @ C
    H = np.block(
        [
            [A_h, B @ R_inv @ B.T],
            [-C.T @ (np.eye(D.shape[0]) + D @ R_inv @ D.T) @ C, -A_h.T],
        ]
    )
    eig = np.linalg.eigvals(H)
    on_axis = np.abs(eig.real) <= IMAGINARY_AXIS_RTOL * np.maximum(1.0, np.abs(eig))
    return np.unique(np.abs(eig[on_axis].imag))


def peak_gain(system: StateSpace, band: tuple[float, float] = (0.0, np.inf),
              rtol: float = PEAK_RTOL, max_iterations: int = 100) -> PeakGain:
    """The peak of :math:`\\sigma_{\\max}(G(j\\omega))` for ``band[0] <= ω <= band[1]``.

    Parameters
    ----------
    system : StateSpace
        Need not be stable (a finite-frequency peak is defined for any system
        without poles on the imaginary axis inside the band), but the full-band
        value is the :math:`H_\\infty` norm only for a stable system.
    band : (float, float)
        Angular frequencies in rad/s, ``0 <= lo < hi <= inf``.

    Raises
    ------
    ValueError
        For a malformed band, or a pole on the imaginary axis inside the band
        (the peak is infinite there).
    """
    lo, hi = float(band[0]), float(band[1])
    if not (0.0 <= lo < hi):
        raise ValueError(f"band must satisfy 0 <= lo < hi; got ({lo}, {hi})")
    poles = system.poles()
    near_axis = np.abs(poles.real) <= AXIS_POLE_RTOL * np.abs(poles) + 1e-12
    in_band = (np.abs(poles.imag) >= lo) & (np.abs(poles.imag) <= hi)
    if np.any(near_axis & in_band):
        raise ValueError(
            f"the system has a pole on the imaginary axis inside the band ({lo}, {hi}) rad/s: "
            f"{poles[near_axis & in_band][0]:.6g}; its peak gain is infinite"
        )
    if system.n_states == 0:
        value = _sigma_max(system, 0.0)
        return PeakGain(value, value, lo)
    # Initial trial frequencies: band edges, the pole frequencies inside the band.
    trial = [lo] + ([hi] if np.isfinite(hi) else [np.inf])
    trial += [abs(p.imag) for p in poles if lo <= abs(p.imag) <= hi]
    trial += [lo + (min(hi, 1e6) - lo) * f for f in (0.1, 0.5)]
    values = [_sigma_max(system, w) for w in trial]
    best = int(np.argmax(values))
    lower, frequency = values[best], trial[best]
    if lower == 0.0:
        return PeakGain(0.0, 0.0, frequency)
    d_singular = np.linalg.svd(system.D, compute_uv=False) if system.D.size else np.zeros(0)
    for _ in range(max_iterations):
        gamma = (1.0 + 2.0 * rtol) * lower
        if np.any(np.abs(d_singular - gamma) <= 1e-12 * gamma):
            gamma *= 1.0 + 4.0 * rtol
        omegas = _crossings(system, gamma)
        omegas = omegas[(omegas >= lo) & (omegas <= hi)]
        if omegas.size == 0:
            return PeakGain(lower, gamma, frequency)
        points = np.unique(np.concatenate([[lo], omegas, [hi] if np.isfinite(hi) else []]))
        mids = 0.5 * (points[:-1] + points[1:]) if points.size > 1 else points
        mid_values = np.array([_sigma_max(system, w) for w in mids])
        k = int(np.argmax(mid_values))
        if mid_values[k] <= lower * (1.0 + rtol):
            return PeakGain(lower, gamma, frequency)
        lower, frequency = float(mid_values[k]), float(mids[k])
    raise RuntimeError(
        f"peak_gain did not converge in {max_iterations} iterations (last value {lower:.6g})"
    )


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

    Log-spaced from ``max(lo, 1e-4)`` (plus ``lo`` itself), and up to
    ``1e6`` rad/s plus the feedthrough when ``hi`` is infinite.
    """
    lo, hi = float(band[0]), float(band[1])
    top = hi if np.isfinite(hi) else 1e6
    grid = np.concatenate([[lo], np.geomspace(max(lo, 1e-4), top, points)])
    peak = float(system.sigma_max(grid).max())
    if not np.isfinite(hi):
        peak = max(peak, _sigma_max(system, np.inf))
    return peak


def bilinear_equivalent(A, B, C, D) -> StateSpace:
    """The continuous system with the same frequency response as a discrete one, remapped.

    With :math:`z = (1 + s)/(1 - s)` the unit circle :math:`z = e^{j\\theta}`
    maps onto :math:`s = j\\tan(\\theta/2)`, so
    :math:`G_d(e^{j\\theta}) = G_c(j\\tan(\\theta/2))` for

    .. math::

        A_c = (A + I)^{-1}(A - I), \\quad B_c = \\sqrt{2}\\,(A + I)^{-1}B, \\quad
        C_c = \\sqrt{2}\\,C(A + I)^{-1}, \\quad D_c = D - C(A + I)^{-1}B.

    Raises if :math:`-1` is an eigenvalue of ``A`` (then no such map exists).
    """
    A, B, C, D = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, C, D))
    n = A.shape[0]
    shifted = A + np.eye(n)
    if np.linalg.cond(shifted) > 1e12:
        raise ValueError("the discrete system has an eigenvalue at z = -1; "
                         "its bilinear equivalent does not exist")
    inv_B = np.linalg.solve(shifted, B)
    inv_A = np.linalg.solve(shifted, A - np.eye(n))
    C_inv = np.linalg.solve(shifted.T, C.T).T
    return StateSpace(inv_A, np.sqrt(2.0) * inv_B, np.sqrt(2.0) * C_inv, D - C @ inv_B)


def discrete_peak_gain(A, B, C, D, band: tuple[float, float] = (0.0, np.pi),
                       rtol: float = PEAK_RTOL) -> PeakGain:
    """Peak of :math:`\\sigma_{\\max}(G(e^{j\\theta}))` over ``band[0] <= θ <= band[1]`` rad/sample.

    ``x[k+1] = A x[k] + B u[k], y = C x + D u``; the band is in normalized
    frequency, :math:`0 \\le \\theta_{lo} < \\theta_{hi} \\le \\pi` (multiply by
    the sample rate for rad/s). Computed through :func:`bilinear_equivalent`
    and :func:`peak_gain`; the returned ``frequency`` is θ.
    """
    lo, hi = float(band[0]), float(band[1])
    if not (0.0 <= lo < hi <= np.pi):
        raise ValueError(f"band must satisfy 0 <= lo < hi <= pi (rad/sample); got ({lo}, {hi})")
    continuous = bilinear_equivalent(A, B, C, D)
    top = np.inf if hi >= np.pi else np.tan(hi / 2.0)
    peak = peak_gain(continuous, (np.tan(lo / 2.0), top), rtol)
    return PeakGain(peak.value, peak.upper, 2.0 * float(np.arctan(peak.frequency)))

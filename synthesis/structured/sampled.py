"""Structures for a sampled controller designed through the bilinear map of its loop.

A controller sampled every :math:`T` s on a plant behind a zero-order hold is a discrete loop;
the continuous engine designs it on the scaled bilinear map
:math:`s = (2/T)(z - 1)/(z + 1)` of that loop (:mod:`~hinfblocks.synthesis.systems.bilinear`;
every input of the plant held, the exogenous ones too). Three structures carry a discrete structure
:math:`\\theta \\mapsto \\Omega_d(\\theta)` there:

- :class:`BilinearController`: a discrete controller :math:`(A_d, B_d, C_d, D_d) =
  \\Omega_d(\\theta)` seen as the continuous one :math:`K_c(s) = K_d((1 + sT/2)/(1 - sT/2))` of
  the same order (a static gain is itself);
- :class:`AlgebraicFeedthrough`: a structure seen through the mapped loop's feedthrough
  :math:`D_{22} = P_d(-1)`, which closes an algebraic loop through it;
- :class:`Repeated`: one structure on the diagonal ``copies`` times with the same θ (one
  gain for the stacked plants of several operating points).

and one for the PID a sampled block runs with its filter time constants tuned:

- :class:`FlooredPid`: a :class:`~hinfblocks.synthesis.structured.structures.Pid` whose
  :math:`\\tau_i` stay above a floor, :math:`\\tau_i = \\tau_{\\min,i}(1 + e^{\\varphi_i})`;
  :func:`sampled_pid` gives the one of a period :math:`T`, floor :data:`TUSTIN_TAU_FLOOR`
  :math:`\\cdot T`; :func:`~.structures.per_channel` reads its per-channel arguments (one
  value, or one per channel).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..inputs import is_integer
from ..systems.bilinear import NYQUIST_MODE_RTOL, checked_period
from .structures import (
    BlockDiagonal,
    ControllerStructure,
    LoopFeedthrough,
    Pid,
    adopt_sizes,
    checked_structure,
    per_channel,
)

__all__ = ["ALGEBRAIC_LOOP_RTOL", "FILTER_START_SPREAD", "TUSTIN_TAU_FLOOR",
           "AlgebraicFeedthrough", "BilinearController", "FlooredPid", "Repeated",
           "sampled_pid"]

#: :math:`\sigma_{\min}(I - \Omega D)` below this fraction of
#: :math:`\max(1, \|I - \Omega D\|)` is an ill-posed loop: :math:`(I - \Omega D)^{-1}`
#: would amplify the rounding of Ω (1e-16 relative) beyond 1e-6 in the controller the engine
#: sees; a θ there is a point the engine cannot evaluate (the discrete loop has a pole at
#: :math:`z = -1`). Scale-aware, unlike a condition number: a loop :math:`10^{-12} I` is
#: singular here, though perfectly conditioned.
ALGEBRAIC_LOOP_RTOL = 1e-10
#: The floor of a sampled PID's tuned filter time constant, in sample periods: at
#: :math:`\tau = T/2` the Tustin filter's pole :math:`z_F = (2\tau - T)/(2\tau + T)` is at 0
#: and the filtered derivative is the backward difference :math:`k_d (y_k - y_{k-1})/T`;
#: below, :math:`z_F < 0` (a mode that alternates in sign every sample, ringing at Nyquist),
#: and as :math:`\tau \to 0`, :math:`z_F \to -1` while the mapped loop's feedthrough
#: :math:`k_p + k_d/\tau` grows without bound (where a tuned :math:`\log\tau` reached
#: ill-posed loops and underflowed).
TUSTIN_TAU_FLOOR = 0.5
#: Standard deviation of the random starts' :math:`\varphi` of a :class:`FlooredPid` about
#: the given one (:math:`\tau - \tau_{\min}` varies by :math:`e^{\pm 2}` at one deviation):
#: the gains' scale, which the engine passes, says nothing about a time constant.
FILTER_START_SPREAD = 2.0


def _relative_sigma_min(matrix: np.ndarray) -> float:
    """:math:`\\sigma_{\\min} / \\max(1, \\sigma_{\\max})` of a square matrix (1 if empty, NaN
    if not finite: a θ that overflowed, on which this gives no verdict and the inverse
    passes the non-finite entries on)."""
    if not matrix.size:
        return 1.0
    if not np.all(np.isfinite(matrix)):
        return np.nan
    singular = np.linalg.svd(matrix, compute_uv=False)
    return float(singular[-1] / max(1.0, singular[0]))


@dataclass(frozen=True)
class AlgebraicFeedthrough(LoopFeedthrough):
    """:class:`~hinfblocks.synthesis.structured.structures.LoopFeedthrough` for any
    feedthrough :math:`D_{22}`.

    The bilinear map of a sampled loop has a feedthrough :math:`D_{22} = P_d(-1)` from ``u``
    to ``y`` even when the continuous plant has none, and it reaches the controller's input
    from its own output: :math:`\\Omega D_{22}` is not nilpotent, which ``LoopFeedthrough``
    (a cascade's feedthrough) refuses. This is the same map,

    .. math::

        \\tilde\\Omega = (I - \\Omega D)^{-1}\\Omega, \\qquad
        \\partial\\tilde\\Omega = (I - \\Omega D)^{-1}\\, \\partial\\Omega\\,
        (I + D\\tilde\\Omega),

    for a general :math:`D = \\operatorname{diag}(D_{22}, 0)`, defined where the loop is
    well-posed (:math:`\\sigma_{\\min}(I - \\Omega D)` above :data:`ALGEBRAIC_LOOP_RTOL`
    times :math:`\\max(1, \\|I - \\Omega D\\|)`). For the mapped sampled
    loop that is where the discrete closed loop has no pole at :math:`z = -1`
    (:math:`s = \\infty`): every stable one is well-posed, and a θ where it is not raises
    :class:`numpy.linalg.LinAlgError` (a ValueError): a point where the closed loop does not
    exist, which the engine reads as infeasible
    (:meth:`~hinfblocks.synthesis.structured.objective.StructuredLoop.defined_at`; its line
    search backs off from it, a start there is not stabilized).

    Parameters
    ----------
    structure : ControllerStructure
    feedthrough : array_like, shape (n_y, n_u)
        :math:`D_{22}`.

    Examples
    --------
    A static gain :math:`k = 2` through :math:`D_{22} = 0.25`: :math:`\\tilde k = 2/(1 - 0.5)`.

    >>> from hinfblocks.synthesis.structured import static_gain
    >>> seen = AlgebraicFeedthrough(static_gain(1, 1), [[0.25]])
    >>> float(seen.omega([2.0])[0, 0])
    4.0
    """

    def _check_loop(self) -> None:
        """Any feedthrough: the loop's well-posedness is checked where it is evaluated
        (:meth:`_inverse`), since it depends on θ."""

    def _inverse(self, Omega):
        loop = np.eye(Omega.shape[0]) - Omega @ self.feedthrough
        relative = _relative_sigma_min(loop)
        if relative < ALGEBRAIC_LOOP_RTOL:
            raise np.linalg.LinAlgError(
                "the loop through the feedthrough is not well-posed at this θ: I - Ω D is "
                f"singular (sigma_min / max(1, norm) = {relative:.3g} < "
                f"{ALGEBRAIC_LOOP_RTOL:g})")
        return np.linalg.inv(loop)


@dataclass(frozen=True)
class BilinearController(ControllerStructure):
    r"""A discrete controller structure sampled every ``period`` s seen as its continuous
    scaled bilinear equivalent.

    :math:`\Omega_d(\theta) = [D_d, C_d; B_d, A_d]` (:math:`x_{k+1} = A_d x_k + B_d y_k`,
    :math:`u_k = C_d x_k + D_d y_k`) becomes, with :math:`M = (A_d + I)^{-1}` and
    :math:`c = 2/T`,

    .. math::

        A_c = c\, M (A_d - I) = c (I - 2M), \quad B_c = \sqrt{2c}\, M B_d, \quad
        C_c = \sqrt{2c}\, C_d M, \quad D_c = D_d - C_d M B_d,

    :math:`K_c(s) = K_d((1 + sT/2)/(1 - sT/2))`, so that the continuous loop of the mapped
    plant (:func:`~hinfblocks.synthesis.systems.bilinear.zoh_bilinear_plant`, same period)
    with :math:`K_c` is the discrete loop with :math:`K_d` (same order; a static gain,
    order 0, is itself). Its derivatives, with :math:`dM = -M\, dA_d\, M`:

    .. math::

        dA_c = 2c\, M\, dA_d\, M, \quad dB_c = \sqrt{2c} (dM B_d + M dB_d), \quad
        dC_c = \sqrt{2c} (dC_d M + C_d dM),

        dD_c = dD_d - dC_d M B_d - C_d\, dM\, B_d - C_d M\, dB_d .

    A controller pole at :math:`z = -1` has no image (a LinAlgError; :math:`\sigma_{\min}
    (A_d + I)` relative to :math:`\max(1, \|A_d + I\|)` below
    :data:`~hinfblocks.synthesis.systems.bilinear.NYQUIST_MODE_RTOL`).

    Parameters
    ----------
    structure : ControllerStructure
        The discrete controller's structure.
    period : float
        The sample period :math:`T` in s.

    Examples
    --------
    :math:`x_{k+1} = 0.5 x_k + y_k`, :math:`u_k = x_k`: :math:`K_d(z) = 1/(z - 0.5)`, and
    :math:`K_c(0) = K_d(1) = 2`:

    >>> from hinfblocks.synthesis.structured import fixed_order
    >>> mapped = BilinearController(fixed_order(1, 1, 1), 0.1)
    >>> K = mapped.controller([0.0, 1.0, 1.0, 0.5])   # D, C, B, A row by row
    >>> round(float(K.evaluate(0.0)[0, 0]), 12)
    2.0
    """

    structure: ControllerStructure
    period: float
    n_u: int = field(init=False)
    n_y: int = field(init=False)
    order: int = field(init=False)
    n_params: int = field(init=False)

    def __post_init__(self):
        adopt_sizes(self)
        object.__setattr__(self, "period", checked_period(self.period))

    def _parts(self, Omega):
        m, p = self.n_u, self.n_y
        return Omega[m:, p:], Omega[m:, :p], Omega[:m, p:], Omega[:m, :p]

    def _resolvent(self, A):
        shifted = A + np.eye(self.order)
        relative = _relative_sigma_min(shifted)
        if relative < NYQUIST_MODE_RTOL:
            raise np.linalg.LinAlgError(
                f"the discrete controller has a pole at z = -1 (sigma_min(A_d + I) / max(1, "
                f"norm) = {relative:.3g} < {NYQUIST_MODE_RTOL:g}): it has no bilinear "
                "equivalent")
        return np.linalg.inv(shifted)

    def omega(self, theta) -> np.ndarray:
        Omega = self.structure.omega(theta)
        if not self.order:
            return Omega
        A, B, C, D = self._parts(Omega)
        M = self._resolvent(A)
        scale = 2.0 / self.period
        root = np.sqrt(2.0 * scale)
        return np.block([[D - C @ M @ B, root * C @ M],
                         [root * M @ B, scale * (np.eye(self.order) - 2.0 * M)]])

    def omega_derivatives(self, theta) -> np.ndarray:
        derivatives = self.structure.omega_derivatives(theta)
        if not self.order:
            return derivatives
        A, B, C, _ = self._parts(self.structure.omega(theta))
        M = self._resolvent(A)
        scale = 2.0 / self.period
        root = np.sqrt(2.0 * scale)
        out = np.empty_like(derivatives)
        for k, dOmega in enumerate(derivatives):
            dA, dB, dC, dD = self._parts(dOmega)
            dM = -M @ dA @ M
            out[k] = np.block([[dD - dC @ M @ B - C @ dM @ B - C @ M @ dB,
                                root * (dC @ M + C @ dM)],
                               [root * (dM @ B + M @ dB), -2.0 * scale * dM]])
        return out

    def random_theta(self, rng: np.random.Generator, scale: float) -> np.ndarray:
        return self.structure.random_theta(rng, scale)


@dataclass(frozen=True)
class Repeated(ControllerStructure):
    r"""One structure ``copies`` times on the diagonal, every copy with the same θ.

    :math:`\Omega(\theta)` is :class:`~hinfblocks.synthesis.structured.structures.
    BlockDiagonal` of the copies at :math:`[\theta; \dots; \theta]`, and
    :math:`\partial\Omega/\partial\theta_k` the sum of the copies' derivatives: the
    controller of a stack of plants (one per operating point) that applies one gain set to
    each.

    Examples
    --------
    >>> from hinfblocks.synthesis.structured import static_gain
    >>> Repeated(static_gain(1, 1), 2).omega([3.0]).tolist()
    [[3.0, 0.0], [0.0, 3.0]]
    """

    structure: ControllerStructure
    copies: int
    n_u: int = field(init=False)
    n_y: int = field(init=False)
    order: int = field(init=False)
    n_params: int = field(init=False)

    def __post_init__(self):
        checked_structure(self.structure)
        copies = self.copies
        if not is_integer(copies):
            raise TypeError(f"copies must be a positive integer; got "
                            f"{type(copies).__name__} {copies!r}")
        if copies < 1:
            raise ValueError(f"copies must be a positive integer; got {copies!r}")
        object.__setattr__(self, "_diagonal", BlockDiagonal((self.structure,) * int(copies)))
        for name in ("n_u", "n_y", "order"):
            object.__setattr__(self, name, getattr(self._diagonal, name))
        object.__setattr__(self, "n_params", self.structure.n_params)

    def omega(self, theta) -> np.ndarray:
        return self._diagonal.omega(np.tile(self.check_theta(theta), self.copies))

    def omega_derivatives(self, theta) -> np.ndarray:
        stacked = self._diagonal.omega_derivatives(np.tile(self.check_theta(theta),
                                                           self.copies))
        return stacked.reshape(self.copies, self.n_params, *stacked.shape[1:]).sum(axis=0)

    def random_theta(self, rng: np.random.Generator, scale: float) -> np.ndarray:
        return self.structure.random_theta(rng, scale)


@dataclass(frozen=True)
class FlooredPid(Pid):
    r"""A :class:`~hinfblocks.synthesis.structured.structures.Pid` whose filter time
    constants are tuned above a floor :math:`\tau_{\min,i}` (s).

    θ is :math:`(k_p, k_i, k_d)` per channel, then :math:`\varphi` per channel with

    .. math::

        \tau_i = \tau_{\min,i}\,(1 + e^{\varphi_i}) \ge \tau_{\min,i}, \qquad
        \frac{\partial\Omega}{\partial\varphi_i} = \frac{\tau_i - \tau_{\min,i}}{\tau_i}
        \,\frac{\partial\Omega}{\partial\log\tau_i}

    (:math:`\varphi = 0`: :math:`\tau = 2\tau_{\min}`): every θ is a PID with its filter
    at or above the floor, so the engine needs no bound, and :math:`\tau` never underflows
    (a tuned :math:`\log\tau` did). It does reach the floor in floating point: for
    :math:`\varphi_i \le -53 \ln 2 \approx -36.7` (:math:`e^{\varphi_i} \le 2^{-53}`, lost
    beside 1) :math:`\tau_i = \tau_{\min,i}` exactly and :math:`\partial\Omega/\partial
    \varphi_i = 0`, a flat direction the gradient does not leave; :math:`\varphi_i = +\infty`
    is :math:`\tau_i = \infty`, no derivative action. Everything else (Ω, the realization,
    ``gains``) is the Pid's.

    Parameters
    ----------
    channels : int
    tau_floor : float or sequence of float
        :math:`\tau_{\min}` in s (> 0), one or one per channel (keyword).

    Examples
    --------
    >>> pid = FlooredPid(1, tau_floor=0.005)
    >>> float(pid.gains([1.0, 2.0, 0.1, 0.0])[3][0])   # φ = 0: τ = 2 τ_min
    0.01
    >>> pid.theta_of_gains(1.0, 2.0, 0.1, 0.015).round(12).tolist()   # φ = log 2
    [1.0, 2.0, 0.1, 0.69314718056]
    """

    tau_floor: tuple[float, ...] = field(kw_only=True)

    def __post_init__(self):
        super().__post_init__()
        if self.tau is not None:
            raise ValueError(f"a FlooredPid tunes its filter time constants (tau=None); got "
                             f"tau={self.tau}")
        floor = per_channel(self.tau_floor, self.channels, "tau_floor")
        if not np.all(np.isfinite(floor) & (floor > 0)):
            raise ValueError(f"tau_floor must be positive finite time constants in s; got "
                             f"{self.tau_floor!r}")
        object.__setattr__(self, "tau_floor", tuple(floor.tolist()))

    def gains(self, theta) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(kp, ki, kd, tau)`` per channel at θ, with
        :math:`\\tau = \\tau_{\\min}(1 + e^{\\varphi})`."""
        theta = self.check_theta(theta)
        q = self.channels
        with np.errstate(over="ignore"):  # e^φ = inf: τ = inf, no derivative action
            tau = np.asarray(self.tau_floor) * (1.0 + np.exp(theta[3 * q:]))
        return theta[:q], theta[q:2 * q], theta[2 * q:3 * q], tau

    def omega_derivatives(self, theta) -> np.ndarray:
        derivatives = super().omega_derivatives(theta)  # the last rows: ∂/∂(log τ)
        tau = self.gains(theta)[3]
        q = self.channels
        with np.errstate(invalid="ignore"):
            share = np.where(np.isfinite(tau), 1.0 - np.asarray(self.tau_floor) / tau, 1.0)
        derivatives[3 * q:] *= share[:, None, None]
        return derivatives

    def theta_of_gains(self, kp, ki, kd, tau=None) -> np.ndarray:
        r"""θ for given finite gains and filter time constants (s), each finite and above its
        floor (:math:`\varphi = \log(\tau/\tau_{\min} - 1)`); each one value or one per
        channel (:func:`~.structures.per_channel`)."""
        if tau is None:
            raise ValueError("this PID tunes tau: give tau")
        q = self.channels
        gains = np.concatenate([per_channel(v, q, name)
                                for v, name in ((kp, "kp"), (ki, "ki"), (kd, "kd"))])
        if not np.all(np.isfinite(gains)):
            raise ValueError(f"kp, ki, kd must be finite; got {gains.reshape(3, q).tolist()}")
        tau = per_channel(tau, q, "tau")
        floor = np.asarray(self.tau_floor)
        if not np.all(np.isfinite(tau) & (tau > floor)):
            raise ValueError(f"tau must be finite and above the floor {list(self.tau_floor)} s; "
                             f"got {tau.tolist()}")
        return np.concatenate([gains, np.log(tau / floor - 1.0)])

    def random_theta(self, rng: np.random.Generator, scale: float) -> np.ndarray:
        """Gains of the given scale and :math:`\\varphi` of spread :data:`FILTER_START_SPREAD`."""
        q = self.channels
        return np.concatenate([scale * rng.standard_normal(3 * q),
                               FILTER_START_SPREAD * rng.standard_normal(q)])


def sampled_pid(structure: Pid, period: float) -> Pid:
    """The PID a block sampled every ``period`` s runs for ``structure``: a Pid whose τ is
    tuned becomes the :class:`FlooredPid` with the floor :data:`TUSTIN_TAU_FLOOR` ``·
    period``; a Pid with fixed τ, or already floored, is itself.

    Raises
    ------
    TypeError
        ``structure`` is not a :class:`~hinfblocks.synthesis.structured.structures.Pid`, or
        ``period`` not a number.
    ValueError
        ``period`` not positive and finite.

    Examples
    --------
    >>> sampled_pid(Pid(2), 0.01).tau_floor
    (0.005, 0.005)
    """
    if not isinstance(structure, Pid):
        raise TypeError(f"structure must be a Pid; got {type(structure).__name__}")
    period = checked_period(period)
    if isinstance(structure, FlooredPid) or structure.tau is not None:
        return structure
    return FlooredPid(structure.channels, tau_floor=TUSTIN_TAU_FLOOR * period)

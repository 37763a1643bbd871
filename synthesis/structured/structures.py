"""Controller structures as one parametrization θ ↦ K(θ), realized on an augmented plant.

A controller of order :math:`n_K` with state :math:`x_K`,

.. math::

    \\dot x_K = A_K x_K + B_K y, \\qquad u = C_K x_K + D_K y,

is the static gain

.. math::

    \\Omega = \\begin{bmatrix} D_K & C_K \\\\ B_K & A_K \\end{bmatrix}, \\qquad
    \\begin{bmatrix} u \\\\ \\dot x_K \\end{bmatrix} = \\Omega
    \\begin{bmatrix} y \\\\ x_K \\end{bmatrix}

of the plant augmented with :math:`n_K` integrators (:func:`augment`). Every structure here
gives :math:`\\Omega(\\theta)` and its derivative :math:`\\partial\\Omega/\\partial\\theta_i`, so
one engine tunes static gains with fixed zeros or tied entries, fixed-order controllers and
decentralized PIDs alike. A structure is *affine* when :math:`\\Omega(\\theta) = \\Omega_0 +
\\sum_i \\theta_i \\Omega_i` (all but a PID whose filter time constant is tuned).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from ..systems.lti import StateSpace, as_matrix

__all__ = [
    "AffineGain",
    "BlockDiagonal",
    "ControllerStructure",
    "LoopFeedthrough",
    "Pid",
    "augment",
    "fixed_order",
    "per_channel",
    "proportional_integral",
    "static_gain",
]


class ControllerStructure(ABC):
    """The interface every structure implements (see the module docstring).

    Attributes
    ----------
    n_u, n_y, order : int
        Controls, measurements and controller states.
    n_params : int
        Length of θ.
    """

    n_u: int
    n_y: int
    order: int
    n_params: int

    @abstractmethod
    def omega(self, theta) -> np.ndarray:
        """:math:`\\Omega(\\theta)`, shape ``(n_u + order, n_y + order)``."""

    @abstractmethod
    def omega_derivatives(self, theta) -> np.ndarray:
        """:math:`\\partial \\Omega / \\partial \\theta_i` stacked: ``(n_params, rows, cols)``."""

    def controller(self, theta) -> StateSpace:
        """The controller :math:`(A_K, B_K, C_K, D_K)` from ``y`` to ``u`` at θ."""
        Omega = self.omega(theta)
        m, p = self.n_u, self.n_y
        return StateSpace(Omega[m:, p:], Omega[m:, :p], Omega[:m, p:], Omega[:m, :p])

    def check_theta(self, theta) -> np.ndarray:
        """θ as a finite float vector of length :attr:`n_params`, or a ValueError."""
        theta = np.asarray(theta, dtype=float).ravel()
        if theta.size != self.n_params or not np.all(np.isfinite(theta)):
            raise ValueError(f"{type(self).__name__} needs {self.n_params} finite parameters; "
                             f"got {theta.size} ({theta.tolist()[:6]}...)")
        return theta

    def random_theta(self, rng: np.random.Generator, scale: float) -> np.ndarray:
        """A random θ of the given scale (a multi-start point)."""
        return scale * rng.standard_normal(self.n_params)


@dataclass(frozen=True)
class AffineGain(ControllerStructure):
    """:math:`\\Omega(\\theta) = \\Omega_0 + \\sum_i \\theta_i \\Omega_i` for given matrices.

    Parameters
    ----------
    offset : ndarray, shape (n_u + order, n_y + order)
        :math:`\\Omega_0`.
    basis : ndarray, shape (n_params, n_u + order, n_y + order)
        :math:`\\Omega_i`.
    n_u, n_y, order : int
    """

    offset: np.ndarray
    basis: np.ndarray
    n_u: int
    n_y: int
    order: int = 0
    n_params: int = field(init=False)

    def __post_init__(self):
        rows, cols = self.n_u + self.order, self.n_y + self.order
        offset = as_matrix(self.offset, "offset", (rows, cols))
        basis = np.asarray(self.basis, dtype=float).reshape(-1, rows, cols)
        if not np.all(np.isfinite(basis)):
            raise ValueError("basis must be finite")
        object.__setattr__(self, "offset", offset)
        object.__setattr__(self, "basis", basis)
        object.__setattr__(self, "n_params", basis.shape[0])

    def omega(self, theta) -> np.ndarray:
        # np.tensordot(θ, basis, axes=1)'s own reshapes and one product (the same numbers,
        # without its Python bookkeeping: the engine forms Ω at every θ it visits)
        flat = np.dot(self.check_theta(theta).reshape(1, -1),
                      self.basis.reshape(self.n_params, self.offset.size))
        return self.offset + flat.reshape(self.offset.shape)

    def omega_derivatives(self, theta) -> np.ndarray:
        return self.basis

    def theta_of(self, Omega) -> np.ndarray:
        """The least-squares θ of a given :math:`\\Omega` (exact when it has the structure)."""
        target = np.asarray(Omega, float) - self.offset
        flat = self.basis.reshape(self.n_params, -1).T
        return np.linalg.lstsq(flat, target.ravel(), rcond=None)[0]


def static_gain(n_u: int, n_y: int, free=None, ties=None) -> AffineGain:
    """A static gain :math:`u = K y` with fixed zeros and tied entries.

    Parameters
    ----------
    n_u, n_y : int
        Shape of :math:`K`.
    free : array_like of bool, shape (n_u, n_y), optional
        Entries that are tuned (``False``: fixed at zero); default all.
    ties : array_like of int, shape (n_u, n_y), optional
        A parameter index per entry (``-1``: fixed zero); entries with the same index are
        equal. Overrides ``free``.

    Examples
    --------
    >>> structure = static_gain(1, 2, free=[[True, False]])
    >>> structure.n_params, structure.omega([3.0]).tolist()
    (1, [[3.0, 0.0]])
    """
    n_u, n_y = int(n_u), int(n_y)
    if ties is None:
        mask = np.ones((n_u, n_y), bool) if free is None else np.asarray(free, bool)
        if mask.shape != (n_u, n_y):
            raise ValueError(f"free must have shape ({n_u}, {n_y}); got {mask.shape}")
        ties = np.full((n_u, n_y), -1)
        ties[mask] = np.arange(int(mask.sum()))
    ties = np.asarray(ties)
    if ties.shape != (n_u, n_y) or not np.issubdtype(ties.dtype, np.integer):
        raise ValueError(f"ties must be integers of shape ({n_u}, {n_y}); got {ties.shape}")
    used = np.unique(ties[ties >= 0])
    if used.size and not np.array_equal(used, np.arange(used.size)):
        raise ValueError(f"ties must number the parameters 0..k-1; got {used.tolist()}")
    basis = np.array([(ties == i).astype(float) for i in range(used.size)])
    return AffineGain(np.zeros((n_u, n_y)), basis.reshape(used.size, n_u, n_y), n_u, n_y)


def fixed_order(order: int, n_u: int, n_y: int) -> AffineGain:
    """A full controller of the given order: every entry of :math:`A_K, B_K, C_K, D_K` tuned.

    ``order = 0`` is a full static gain.
    """
    order = int(order)
    if order < 0:
        raise ValueError(f"order must be a non-negative integer; got {order}")
    rows, cols = n_u + order, n_y + order
    basis = np.eye(rows * cols).reshape(rows * cols, rows, cols)
    return AffineGain(np.zeros((rows, cols)), basis, int(n_u), int(n_y), order)


def proportional_integral(channels: int) -> AffineGain:
    r"""Decentralized PI: :math:`u_i = k_{p,i}\, y_i + k_{i,i} \int y_i`, no derivative term.

    Realized with an integrator :math:`\dot x_I = y_i` per channel: :math:`\Omega =
    \begin{bmatrix} \operatorname{diag} k_p & \operatorname{diag} k_i \\ I & 0
    \end{bmatrix}`; θ is :math:`(k_p, k_i)` per channel (affine).

    Examples
    --------
    >>> pi = proportional_integral(1)
    >>> pi.controller([2.0, 5.0]).frequency_response([1.0])[0, 0, 0]   # 2 + 5/j
    np.complex128(2-5j)
    """
    q = int(channels)
    if q < 1:
        raise ValueError(f"channels must be a positive integer; got {channels}")
    offset = np.zeros((2 * q, 2 * q))
    offset[q:, :q] = np.eye(q)
    basis = np.zeros((2 * q, 2 * q, 2 * q))
    i = np.arange(q)
    basis[i, i, i] = 1.0
    basis[q + i, i, q + i] = 1.0
    return AffineGain(offset, basis, q, q, q)


@dataclass(frozen=True)
class Pid(ControllerStructure):
    """Decentralized PID with a first-order derivative filter on each of ``channels`` loops.

    Channel :math:`i` maps :math:`y_i` to :math:`u_i` by

    .. math::

        K_i(s) = k_{p,i} + \\frac{k_{i,i}}{s} + \\frac{k_{d,i}\\, s}{\\tau_i s + 1},

    realized with an integrator :math:`\\dot x_I = y_i` and a filter
    :math:`\\dot x_F = (y_i - x_F)/\\tau_i`: :math:`u_i = (k_p + k_d/\\tau)\\,y_i + k_i x_I -
    (k_d/\\tau)\\, x_F`. θ is :math:`(k_p, k_i, k_d)` per channel, then :math:`\\log\\tau`
    per channel when ``tau`` is ``None`` (tuned; positive by construction).

    Parameters
    ----------
    channels : int
    tau : float or sequence of float or None
        Fixed filter time constants in s (> 0), or ``None`` to tune them.
    """

    channels: int
    tau: tuple[float, ...] | None = None
    n_u: int = field(init=False)
    n_y: int = field(init=False)
    order: int = field(init=False)
    n_params: int = field(init=False)

    def __post_init__(self):
        q = int(self.channels)
        if q < 1:
            raise ValueError(f"channels must be a positive integer; got {self.channels}")
        if self.tau is not None:
            tau = np.broadcast_to(np.asarray(self.tau, float), (q,))
            if not np.all(np.isfinite(tau) & (tau > 0)):
                raise ValueError(f"tau must be positive time constants in s; got {self.tau}")
            object.__setattr__(self, "tau", tuple(tau.tolist()))
        for name, value in (("n_u", q), ("n_y", q), ("order", 2 * q),
                            ("n_params", 3 * q + (q if self.tau is None else 0))):
            object.__setattr__(self, name, value)

    def gains(self, theta) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(kp, ki, kd, tau)`` per channel at θ."""
        theta = self.check_theta(theta)
        q = self.channels
        kp, ki, kd = theta[:q], theta[q:2 * q], theta[2 * q:3 * q]
        tau = np.exp(theta[3 * q:]) if self.tau is None else np.asarray(self.tau)
        return kp, ki, kd, tau

    def _omega(self, kp, ki, kd, tau) -> np.ndarray:
        q = self.channels
        Omega = np.zeros((3 * q, 3 * q))  # rows [u; xI'; xF'], columns [y; xI; xF]
        i = np.arange(q)
        Omega[i, i] = kp + kd / tau
        Omega[i, q + i] = ki
        Omega[i, 2 * q + i] = -kd / tau
        Omega[q + i, i] = 1.0
        Omega[2 * q + i, i] = 1.0 / tau
        Omega[2 * q + i, 2 * q + i] = -1.0 / tau
        return Omega

    def omega(self, theta) -> np.ndarray:
        return self._omega(*self.gains(theta))

    def omega_derivatives(self, theta) -> np.ndarray:
        kp, ki, kd, tau = self.gains(theta)
        q = self.channels
        i = np.arange(q)
        D = np.zeros((self.n_params, 3 * q, 3 * q))
        D[i, i, i] = 1.0
        D[q + i, i, q + i] = 1.0
        D[2 * q + i, i, i] = 1.0 / tau
        D[2 * q + i, i, 2 * q + i] = -1.0 / tau
        if self.tau is None:  # d/d(log τ) = τ d/dτ
            k = 3 * q + i
            D[k, i, i] = -kd / tau
            D[k, i, 2 * q + i] = kd / tau
            D[k, 2 * q + i, i] = -1.0 / tau
            D[k, 2 * q + i, 2 * q + i] = 1.0 / tau
        return D

    def theta_of_gains(self, kp, ki, kd, tau=None) -> np.ndarray:
        """θ for given gains (and τ when it is tuned): each one value or one per channel,
        finite, τ > 0 (a ValueError or TypeError naming the one that is not)."""
        parts = [per_channel(v, self.channels, name) for v, name in
                 ((kp, "kp"), (ki, "ki"), (kd, "kd"))]
        for part, name in zip(parts, ("kp", "ki", "kd"), strict=True):
            if not np.all(np.isfinite(part)):
                raise ValueError(f"{name} must be finite; got {part.tolist()}")
        if self.tau is None:
            if tau is None:
                raise ValueError("this PID tunes tau: give tau")
            taus = per_channel(tau, self.channels, "tau")
            if not np.all(np.isfinite(taus) & (taus > 0)):
                raise ValueError(f"tau must be positive and finite (s); got {taus.tolist()}")
            parts.append(np.log(taus))
        return np.concatenate(parts)


def per_channel(value, channels: int, what: str) -> np.ndarray:
    """``value``, one number or one per channel, as ``channels`` floats.

    Raises
    ------
    TypeError
        ``value`` is not a number or a sequence of numbers (a string, None, ...).
    ValueError
        Neither one value nor ``channels`` of them.

    Examples
    --------
    >>> per_channel(0.5, 2, "tau").tolist()
    [0.5, 0.5]
    """
    try:
        values = np.asarray(value)
        numbers = values.dtype.kind in "iuf"
    except ValueError:  # a ragged sequence
        numbers = False
    if not numbers:
        raise TypeError(f"{what} must be a number or a sequence of numbers; got "
                        f"{type(value).__name__} {value!r}")
    values = values.astype(float).reshape(-1)
    if values.size not in (1, channels):
        expected = "1 value (one channel)" if channels == 1 else \
            f"1 value or {channels} (one per channel)"
        raise ValueError(f"{what} must be {expected}; got {values.size}: {values.tolist()}")
    return np.broadcast_to(values, (channels,)).copy()


@dataclass(frozen=True)
class BlockDiagonal(ControllerStructure):
    r"""Several structures side by side: :math:`u_i = K_i(\theta_i)\, y_i`, no cross terms.

    With :math:`u = [u_1; \dots]`, :math:`y = [y_1; \dots]`, :math:`x_K = [x_1; \dots]` and
    :math:`\theta = [\theta_1; \dots]`, each part's :math:`D_i, C_i, B_i, A_i` sit on the
    diagonal of the blocks of :math:`\Omega` (e.g. the tunable blocks of one diagram, one
    of them a PID and another a static gain).

    Examples
    --------
    >>> both = BlockDiagonal((static_gain(1, 2), Pid(1, tau=0.1)))
    >>> (both.n_u, both.n_y, both.order, both.n_params)
    (2, 3, 2, 5)
    """

    parts: tuple[ControllerStructure, ...]
    n_u: int = field(init=False)
    n_y: int = field(init=False)
    order: int = field(init=False)
    n_params: int = field(init=False)

    def __post_init__(self):
        parts = tuple(self.parts)
        if not parts or not all(isinstance(p, ControllerStructure) for p in parts):
            raise TypeError("parts must be a non-empty sequence of ControllerStructure; got "
                            f"{[type(p).__name__ for p in parts]}")
        object.__setattr__(self, "parts", parts)
        for name in ("n_u", "n_y", "order", "n_params"):
            object.__setattr__(self, name, sum(getattr(p, name) for p in parts))

    def _places(self):
        r"""Per part: its θ slice and the rows/columns of :math:`\Omega` its own rows and
        columns go to."""
        u = y = x = t = 0
        for p in self.parts:
            rows = np.r_[np.arange(u, u + p.n_u), self.n_u + np.arange(x, x + p.order)]
            cols = np.r_[np.arange(y, y + p.n_y), self.n_y + np.arange(x, x + p.order)]
            yield p, slice(t, t + p.n_params), rows, cols
            u, y, x, t = u + p.n_u, y + p.n_y, x + p.order, t + p.n_params

    def omega(self, theta) -> np.ndarray:
        theta = self.check_theta(theta)
        Omega = np.zeros((self.n_u + self.order, self.n_y + self.order))
        for part, params, rows, cols in self._places():
            Omega[np.ix_(rows, cols)] = part.omega(theta[params])
        return Omega

    def omega_derivatives(self, theta) -> np.ndarray:
        theta = self.check_theta(theta)
        D = np.zeros((self.n_params, self.n_u + self.order, self.n_y + self.order))
        for part, params, rows, cols in self._places():
            D[params][:, rows[:, None], cols[None, :]] = part.omega_derivatives(theta[params])
        return D

    def random_theta(self, rng: np.random.Generator, scale: float) -> np.ndarray:
        return np.concatenate([p.random_theta(rng, scale) for p in self.parts])


def checked_structure(structure) -> ControllerStructure:
    """``structure``, or a TypeError naming what came: the one check of the structures that
    wrap another."""
    if not isinstance(structure, ControllerStructure):
        raise TypeError(f"structure must be a ControllerStructure; got "
                        f"{type(structure).__name__}")
    return structure


def adopt_sizes(wrapper) -> ControllerStructure:
    """Check ``wrapper.structure`` and give the (frozen) wrapper its sizes ``n_u, n_y, order,
    n_params``; returns the wrapped structure."""
    base = checked_structure(wrapper.structure)
    for name in ("n_u", "n_y", "order", "n_params"):
        object.__setattr__(wrapper, name, getattr(base, name))
    return base


@dataclass(frozen=True)
class LoopFeedthrough(ControllerStructure):
    r"""A structure seen through the plant's own feedthrough :math:`D_{22}` from ``u`` to ``y``.

    With :math:`y = \tilde y + D_{22} u` (:math:`\tilde y` the measurement without it), the
    controller :math:`u = \Omega(\theta)\, y` is :math:`u = \tilde\Omega(\theta)\,\tilde y` with

    .. math::

        \tilde\Omega = (I - \Omega D)^{-1}\Omega, \qquad
        \partial\tilde\Omega = (I - \Omega D)^{-1}\, \partial\Omega\, (I + D\tilde\Omega),

    :math:`D = \operatorname{diag}(D_{22}, 0)` (the controller's states are measured without
    feedthrough): the engine tunes :math:`\theta` on the plant without :math:`D_{22}`. Only for
    a feedthrough that closes no algebraic loop through the structure (:math:`\Omega D`
    nilpotent for every θ, e.g. a cascade: the outer controller's output is the inner one's
    reference), where the inverse always exists.

    Parameters
    ----------
    structure : ControllerStructure
    feedthrough : array_like, shape (n_y, n_u)
        :math:`D_{22}`.
    """

    structure: ControllerStructure
    feedthrough: np.ndarray
    n_u: int = field(init=False)
    n_y: int = field(init=False)
    order: int = field(init=False)
    n_params: int = field(init=False)

    def __post_init__(self):
        base = adopt_sizes(self)
        D22 = as_matrix(self.feedthrough, "feedthrough", (base.n_y, base.n_u))
        D = np.zeros((base.n_y + base.order, base.n_u + base.order))
        D[:base.n_y, :base.n_u] = D22
        object.__setattr__(self, "feedthrough", D)
        self._check_loop()

    def _check_loop(self) -> None:
        """Refuse a feedthrough that closes an algebraic loop through the structure (the
        inverse could then fail for some θ)."""
        if not _nilpotent(_pattern(self.structure) @ (self.feedthrough != 0)):
            raise ValueError("the feedthrough closes an algebraic loop through the structure "
                             "(u reaches y and comes back without dynamics)")

    def _inverse(self, Omega):
        return np.linalg.inv(np.eye(Omega.shape[0]) - Omega @ self.feedthrough)

    def omega(self, theta) -> np.ndarray:
        Omega = self.structure.omega(theta)
        return self._inverse(Omega) @ Omega

    def omega_derivatives(self, theta) -> np.ndarray:
        Omega = self.structure.omega(theta)
        M = self._inverse(Omega)
        right = np.eye(Omega.shape[1]) + self.feedthrough @ (M @ Omega)
        return M @ self.structure.omega_derivatives(theta) @ right

    def random_theta(self, rng: np.random.Generator, scale: float) -> np.ndarray:
        return self.structure.random_theta(rng, scale)


def _pattern(structure: ControllerStructure) -> np.ndarray:
    r"""Where :math:`\Omega(\theta)` may be nonzero (at a random θ and at θ = 0), as 0/1."""
    rng = np.random.default_rng(0)
    probes = [np.zeros(structure.n_params), rng.standard_normal(structure.n_params)]
    pattern = sum(np.abs(structure.omega(t)) for t in probes)
    pattern += np.abs(structure.omega_derivatives(probes[1])).sum(axis=0)
    return (pattern != 0).astype(float)


def _nilpotent(adjacency: np.ndarray) -> bool:
    """Whether a 0/1 adjacency matrix has no cycle (its power of its size vanishes)."""
    power = np.eye(adjacency.shape[0])
    for _ in range(adjacency.shape[0]):
        power = np.minimum(power @ adjacency, 1.0)
    return not power.any()


def augment(A, B1, B2, C1, C2, D11, D12, D21, order: int):
    """The plant with ``order`` integrators whose static gain :math:`\\Omega` is the controller.

    Returns ``(A, B1, B2, C1, C2, D11, D12, D21)`` of the augmented plant: states
    :math:`[x; x_K]`, control :math:`[u; \\dot x_K]`, measurement :math:`[y; x_K]`.
    """
    n, k = A.shape[0], int(order)
    if k == 0:
        return A, B1, B2, C1, C2, D11, D12, D21
    Z = np.zeros
    A_a = np.block([[A, Z((n, k))], [Z((k, n)), Z((k, k))]])
    B1_a = np.vstack([B1, Z((k, B1.shape[1]))])
    B2_a = np.block([[B2, Z((n, k))], [Z((k, B2.shape[1])), np.eye(k)]])
    C1_a = np.hstack([C1, Z((C1.shape[0], k))])
    C2_a = np.block([[C2, Z((C2.shape[0], k))], [Z((k, n)), np.eye(k)]])
    D12_a = np.hstack([D12, Z((D12.shape[0], k))])
    D21_a = np.vstack([D21, Z((k, D21.shape[1]))])
    return A_a, B1_a, B2_a, C1_a, C2_a, D11, D12_a, D21_a

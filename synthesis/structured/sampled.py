"""Structures for a sampled controller designed through the bilinear map of its loop.

A controller sampled every :math:`T` s on a plant behind a zero-order hold is a discrete loop;
the continuous engine designs it on the bilinear map :math:`z = (1 + s)/(1 - s)` of that loop
(:mod:`~hinfblocks.synthesis.systems.bilinear`). Three structures carry a discrete structure
:math:`\\theta \\mapsto \\Omega_d(\\theta)` there:

- :class:`BilinearController`: a discrete controller :math:`(A_d, B_d, C_d, D_d) =
  \\Omega_d(\\theta)` seen as the continuous one :math:`K_c(s) = K_d((1 + s)/(1 - s))` of the
  same order (a static gain is itself);
- :class:`AlgebraicFeedthrough`: a structure seen through the mapped loop's feedthrough
  :math:`D_{22} = P_d(-1)`, which closes an algebraic loop through it;
- :class:`Repeated`: one structure on the diagonal ``copies`` times with the same θ (one
  gain for the stacked plants of several operating points).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..systems.lti import as_matrix
from ..systems.plant import WELL_POSEDNESS_RCOND
from .structures import BlockDiagonal, ControllerStructure, LoopFeedthrough

__all__ = ["AlgebraicFeedthrough", "BilinearController", "Repeated"]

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
    well-posed (:math:`I - \\Omega D` invertible, reciprocal condition number above
    :data:`~hinfblocks.synthesis.systems.plant.WELL_POSEDNESS_RCOND`). For the mapped sampled
    loop that is where the discrete closed loop has no pole at :math:`z = -1`
    (:math:`s = \\infty`): every stable one is well-posed, and a θ where it is not raises
    :class:`numpy.linalg.LinAlgError` (a ValueError), a point the engine cannot evaluate.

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

    def __post_init__(self):
        base = self.structure
        D22 = as_matrix(self.feedthrough, "feedthrough", (base.n_y, base.n_u))
        D = np.zeros((base.n_y + base.order, base.n_u + base.order))
        D[:base.n_y, :base.n_u] = D22
        object.__setattr__(self, "feedthrough", D)
        for name in ("n_u", "n_y", "order", "n_params"):
            object.__setattr__(self, name, getattr(base, name))

    def _inverse(self, Omega):
        loop = np.eye(Omega.shape[0]) - Omega @ self.feedthrough
        if 1.0 / np.linalg.cond(loop) < WELL_POSEDNESS_RCOND:
            raise np.linalg.LinAlgError(
                "the loop through the feedthrough is not well-posed at this θ: I - Ω D is "
                f"singular (condition number {np.linalg.cond(loop):.3g})")
        return np.linalg.inv(loop)


@dataclass(frozen=True)
class BilinearController(ControllerStructure):
    r"""A discrete controller structure seen as its continuous bilinear equivalent.

    :math:`\Omega_d(\theta) = [D_d, C_d; B_d, A_d]` (:math:`x_{k+1} = A_d x_k + B_d y_k`,
    :math:`u_k = C_d x_k + D_d y_k`) becomes, with :math:`M = (A_d + I)^{-1}`,

    .. math::

        A_c = M (A_d - I) = I - 2M, \quad B_c = \sqrt 2\, M B_d, \quad
        C_c = \sqrt 2\, C_d M, \quad D_c = D_d - C_d M B_d,

    :math:`K_c(s) = K_d((1 + s)/(1 - s))`, so that the continuous loop of the mapped plant
    with :math:`K_c` is the discrete loop with :math:`K_d` (same order; a static gain,
    order 0, is itself). Its derivatives, with :math:`dM = -M\, dA_d\, M`:

    .. math::

        dA_c = 2 M\, dA_d\, M, \quad dB_c = \sqrt 2 (dM B_d + M dB_d), \quad
        dC_c = \sqrt 2 (dC_d M + C_d dM),

        dD_c = dD_d - dC_d M B_d - C_d\, dM\, B_d - C_d M\, dB_d .

    A controller pole at :math:`z = -1` has no image (a LinAlgError).

    Examples
    --------
    :math:`x_{k+1} = 0.5 x_k + y_k`, :math:`u_k = x_k`: :math:`K_d(z) = 1/(z - 0.5)`, and
    :math:`K_c(0) = K_d(1) = 2`:

    >>> from hinfblocks.synthesis.structured import fixed_order
    >>> mapped = BilinearController(fixed_order(1, 1, 1))
    >>> K = mapped.controller([0.0, 1.0, 1.0, 0.5])   # D, C, B, A row by row
    >>> round(float(K.evaluate(0.0)[0, 0]), 12)
    2.0
    """

    structure: ControllerStructure
    n_u: int = field(init=False)
    n_y: int = field(init=False)
    order: int = field(init=False)
    n_params: int = field(init=False)

    def __post_init__(self):
        if not isinstance(self.structure, ControllerStructure):
            raise TypeError(f"structure must be a ControllerStructure; got "
                            f"{type(self.structure).__name__}")
        for name in ("n_u", "n_y", "order", "n_params"):
            object.__setattr__(self, name, getattr(self.structure, name))

    def _parts(self, Omega):
        m, p = self.n_u, self.n_y
        return Omega[m:, p:], Omega[m:, :p], Omega[:m, p:], Omega[:m, :p]

    def _resolvent(self, A):
        shifted = A + np.eye(self.order)
        if self.order and 1.0 / np.linalg.cond(shifted) < WELL_POSEDNESS_RCOND:
            raise np.linalg.LinAlgError("the discrete controller has a pole at z = -1: it "
                                        "has no bilinear equivalent")
        return np.linalg.inv(shifted)

    def omega(self, theta) -> np.ndarray:
        Omega = self.structure.omega(theta)
        if not self.order:
            return Omega
        A, B, C, D = self._parts(Omega)
        M = self._resolvent(A)
        root = np.sqrt(2.0)
        return np.block([[D - C @ M @ B, root * C @ M], [root * M @ B, np.eye(self.order) -
                                                          2.0 * M]])

    def omega_derivatives(self, theta) -> np.ndarray:
        derivatives = self.structure.omega_derivatives(theta)
        if not self.order:
            return derivatives
        A, B, C, _ = self._parts(self.structure.omega(theta))
        M = self._resolvent(A)
        root = np.sqrt(2.0)
        out = np.empty_like(derivatives)
        for k, dOmega in enumerate(derivatives):
            dA, dB, dC, dD = self._parts(dOmega)
            dM = -M @ dA @ M
            out[k] = np.block([[dD - dC @ M @ B - C @ dM @ B - C @ M @ dB,
                                root * (dC @ M + C @ dM)],
                               [root * (dM @ B + M @ dB), -2.0 * dM]])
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
        copies = self.copies
        if isinstance(copies, bool) or not isinstance(copies, int | np.integer) or copies < 1:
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

"""Repeated scalar parameter blocks and the LFT gain-scheduled controller u = F_l(K, Δ) y.

The parameter block is :math:`\\Delta(p) = \\operatorname{diag}(p_1 I_{k_1}, \\dots, p_q I_{k_q})`
with every :math:`p_i` normalized to :math:`[-1, 1]` (or :math:`[-\\rho, \\rho]`).
The controller is an LTI system with the same parameter channel,

::

              ┌──────────────┐
      u   <───┤              │<───  y        (control / measurement)
     z_Kr <───┤      K       │<───  w_Kr = Δ(p) z_Kr
              └──────────────┘

.. math::

    \\begin{bmatrix} \\dot x_K \\\\ u \\\\ z_{Kr} \\end{bmatrix} =
    \\begin{bmatrix} A_K & B_{K1} & B_{Kr} \\\\ C_{K1} & D_{K11} & D_{K1r} \\\\
                     C_{Kr} & D_{Kr1} & D_{Krr} \\end{bmatrix}
    \\begin{bmatrix} x_K \\\\ y \\\\ w_{Kr} \\end{bmatrix},

and its frozen matrices (Yu & Chen eq. 10, with the printed typos
:math:`D_{Krr}(t) \\to D_{Krr}\\,r` and :math:`[C_{Kr}\\ D_{K1r}] \\to [C_{Kr}\\ D_{Kr1}]`
corrected; eq. 9's bottom row is :math:`[D_{Kr1}\\ D_{Krr}]`):

.. math::

    \\begin{bmatrix} A_K(p) & B_K(p) \\\\ C_K(p) & D_K(p) \\end{bmatrix} =
    \\begin{bmatrix} A_K & B_{K1} \\\\ C_{K1} & D_{K11} \\end{bmatrix} +
    \\begin{bmatrix} B_{Kr} \\\\ D_{K1r} \\end{bmatrix} \\Delta(p)
    (I - D_{Krr} \\Delta(p))^{-1} [C_{Kr}\\ D_{Kr1}].
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..systems.lti import StateSpace, as_matrix

__all__ = [
    "WELL_POSEDNESS_TOL",
    "ParameterBlocks",
    "ScheduledController",
    "WellPosedness",
    "well_posedness",
]

#: ``I - D Δ`` counts as singular below this smallest singular value: the
#: frozen matrices would then carry errors of order 1e-10 / this.
WELL_POSEDNESS_TOL = 1e-8


@dataclass(frozen=True)
class ParameterBlocks:
    """Repetition counts :math:`k_i` of :math:`\\Delta = \\operatorname{diag}(p_i I_{k_i})`.

    Attributes
    ----------
    sizes : tuple of int
        :math:`(k_1, \\dots, k_q)`, each ≥ 1.
    """

    sizes: tuple[int, ...]

    def __post_init__(self):
        sizes = tuple(np.atleast_1d(np.asarray(self.sizes)).tolist())
        if not sizes or any(int(k) != k or k < 1 for k in sizes):
            raise ValueError(
                f"parameter block sizes must be positive integers k_i; got {self.sizes!r}"
            )
        object.__setattr__(self, "sizes", tuple(int(k) for k in sizes))

    @property
    def n_parameters(self) -> int:
        return len(self.sizes)

    @property
    def size(self) -> int:
        """:math:`\\sum k_i`, the size of Δ."""
        return sum(self.sizes)

    @property
    def groups(self) -> np.ndarray:
        """Parameter index of each channel of Δ."""
        return np.repeat(np.arange(self.n_parameters), self.sizes)

    def delta(self, p) -> np.ndarray:
        """:math:`\\Delta(p)` for a parameter vector ``p`` (a scalar for one parameter)."""
        p = np.atleast_1d(np.asarray(p, dtype=float)).ravel()
        if p.size != self.n_parameters:
            raise ValueError(
                f"expected {self.n_parameters} parameter value(s) for blocks {self.sizes}; "
                f"got {p.size}"
            )
        return np.diag(np.repeat(p, self.sizes))

    def grid(self, points: int, radius: float = 1.0) -> np.ndarray:
        """A tensor grid of ``points`` values per parameter on :math:`[-\\rho, \\rho]^q`."""
        axis = np.linspace(-radius, radius, points)
        return np.array(list(itertools.product(axis, repeat=self.n_parameters)))


@dataclass(frozen=True)
class WellPosedness:
    """How far :math:`I - D \\Delta(p)` is from singular over a parameter range.

    Attributes
    ----------
    min_singular_value : float
        Smallest :math:`\\sigma_{\\min}(I - D\\Delta(p))` found.
    worst_parameter : ndarray
        Where it was found.
    exact : bool
        True for one parameter, where singularity is decided exactly from
        the eigenvalues of :math:`D` (singular iff a real eigenvalue has
        :math:`|\\lambda| \\ge 1/\\rho`); otherwise from a grid and the vertices.
    well_posed : bool
    """

    min_singular_value: float
    worst_parameter: np.ndarray
    exact: bool
    well_posed: bool


def well_posedness(D: np.ndarray, blocks: ParameterBlocks, radius: float = 1.0,
                   points: int = 41) -> WellPosedness:
    """Check :math:`I - D \\Delta(p)` for :math:`p \\in [-\\rho, \\rho]^q`."""
    D = np.atleast_2d(np.asarray(D, dtype=float))
    eye = np.eye(blocks.size)
    grid = blocks.grid(points, radius)
    sigmas = np.array([np.linalg.svd(eye - D @ blocks.delta(p), compute_uv=False).min()
                       for p in grid])
    k = int(np.argmin(sigmas))
    worst, sigma = grid[k], float(sigmas[k])
    exact = blocks.n_parameters == 1
    if exact:
        eig = np.linalg.eigvals(D) if D.size else np.zeros(0)
        real = eig[np.abs(eig.imag) <= 1e-12 * np.maximum(1.0, np.abs(eig))].real
        hits = real[np.abs(real) * radius >= 1.0 - 1e-12]
        if hits.size:
            worst, sigma = np.array([1.0 / hits[np.argmax(np.abs(hits))]]), 0.0
    return WellPosedness(sigma, np.atleast_1d(worst), exact,
                         bool(sigma > WELL_POSEDNESS_TOL))


@dataclass(frozen=True)
class ScheduledController:
    """An LFT gain-scheduled controller (see the module docstring).

    Attributes
    ----------
    AK, BK, CK, DK : ndarray
        The LTI :math:`K` with inputs ``[y, w_Kr]`` and outputs ``[u, z_Kr]``
        (``BK`` is :math:`[B_{K1}, B_{Kr}]`, ``CK`` is :math:`[C_{K1}; C_{Kr}]`).
    n_y, n_u : int
        Sizes of the measurement and of the control signal.
    blocks : ParameterBlocks
        Structure of :math:`\\Delta(p)`; ``blocks.size`` is the parameter channel size.
    """

    AK: np.ndarray
    BK: np.ndarray
    CK: np.ndarray
    DK: np.ndarray
    n_y: int
    n_u: int
    blocks: ParameterBlocks

    def __post_init__(self):
        n = np.atleast_2d(np.asarray(self.AK)).shape[0] if np.size(self.AK) else 0
        k = self.blocks.size
        n_in, n_out = self.n_y + k, self.n_u + k
        object.__setattr__(self, "AK", as_matrix(self.AK, "AK", (n, n)) if n else np.zeros((0, 0)))
        object.__setattr__(self, "BK", as_matrix(self.BK, "BK", (n, n_in)) if n
                           else np.zeros((0, n_in)))
        object.__setattr__(self, "CK", as_matrix(self.CK, "CK", (n_out, n)) if n
                           else np.zeros((n_out, 0)))
        object.__setattr__(self, "DK", as_matrix(self.DK, "DK", (n_out, n_in)))

    @property
    def n_states(self) -> int:
        return self.AK.shape[0]

    @property
    def n_r(self) -> int:
        """Size of the controller's parameter channel."""
        return self.blocks.size

    @property
    def lti(self) -> StateSpace:
        """:math:`K` itself, from ``[y, w_Kr]`` to ``[u, z_Kr]``."""
        return StateSpace(self.AK, self.BK, self.CK, self.DK)

    @property
    def D_rr(self) -> np.ndarray:
        """:math:`D_{Krr}`, the feedthrough of the parameter channel."""
        return self.DK[self.n_u:, self.n_y:]

    def well_posedness(self, radius: float = 1.0, points: int = 41) -> WellPosedness:
        """:math:`I - D_{Krr} \\Delta(p)` over :math:`[-\\rho, \\rho]^q`."""
        return well_posedness(self.D_rr, self.blocks, radius, points)

    def frozen(self, p) -> StateSpace:
        """The LTI controller :math:`F_l(K, \\Delta(p))` from ``y`` to ``u`` (eq. 10).

        Raises
        ------
        ValueError
            When :math:`I - D_{Krr}\\Delta(p)` is singular at ``p``.
        """
        delta = self.blocks.delta(p)
        n, ny, nu = self.n_states, self.n_y, self.n_u
        loop = np.eye(self.n_r) - self.D_rr @ delta
        sigma = np.linalg.svd(loop, compute_uv=False).min()
        if sigma <= WELL_POSEDNESS_TOL:
            raise ValueError(
                f"the scheduled controller is not well posed at p = {np.ravel(p).tolist()}: "
                f"I - D_Krr Δ is singular (smallest singular value {sigma:.3g})"
            )
        base = np.block([[self.AK, self.BK[:, :ny]], [self.CK[:nu], self.DK[:nu, :ny]]])
        left = np.vstack([self.BK[:, ny:], self.DK[:nu, ny:]])
        right = np.hstack([self.CK[nu:], self.DK[nu:, :ny]])
        M = base + left @ delta @ np.linalg.solve(loop, right)
        return StateSpace(M[:n, :n], M[:n, n:], M[n:, :n], M[n:, n:])

    def to_dict(self) -> dict:
        """JSON-ready: ``AK, BK, CK, DK`` (inputs ``[y, w_Kr]``, outputs ``[u, z_Kr]``), sizes."""
        return {"AK": self.AK.tolist(), "BK": self.BK.tolist(), "CK": self.CK.tolist(),
                "DK": self.DK.tolist(), "n_r": self.n_r, "n_y": self.n_y, "n_u": self.n_u,
                "parameter_blocks": list(self.blocks.sizes),
                "inputs": ["y", "w_Kr"], "outputs": ["u", "z_Kr"],
                "parameter_loop": "w_Kr = diag(p_i I_k_i) z_Kr"}

    @classmethod
    def from_dict(cls, data: dict) -> ScheduledController:
        """Inverse of :meth:`to_dict`."""
        blocks = ParameterBlocks(tuple(data.get("parameter_blocks", [data["n_r"]])))
        return cls(np.asarray(data["AK"]), np.asarray(data["BK"]), np.asarray(data["CK"]),
                   np.asarray(data["DK"]), int(data["n_y"]), int(data["n_u"]), blocks)

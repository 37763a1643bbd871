"""A generalized plant in the partition the H∞ LMIs use, and the LMIs built on it.

::

               ┌──────────────┐
    z_d  <─────┤              │<─────  w_d     scaled channels (w_d = Δ z_d, scaling L)
    z_p  <─────┤      P       │<─────  w_p     performance channels (bound γ)
    y    <─────┤              │<─────  u       measurement / control
               └──────────────┘

.. math::

    \\dot x = A x + B_d w_d + B_p w_p + B_u u, \\quad
    z_d = C_d x + D_{dd} w_d + D_{dp} w_p + D_{du} u, \\quad
    z_p = C_p x + D_{pd} w_d + D_{pp} w_p + D_{pu} u, \\quad
    y = C_y x + D_{yd} w_d + D_{yp} w_p .

(:math:`D_{yu} = 0` is required.) The closed loop with a controller
:math:`\\Omega = [A_K, B_K; C_K, D_K]` of the plant's order satisfies the
*scaled bounded-real inequality*

.. math::

    \\begin{bmatrix} A_{cl}^T P + P A_{cl} & P B_{cl} & C_{cl}^T \\\\
    B_{cl}^T P & -\\operatorname{diag}(S_d, \\gamma I) & D_{cl}^T \\\\
    C_{cl} & D_{cl} & -\\operatorname{diag}(T_d, \\gamma I) \\end{bmatrix} \\prec 0,

with :math:`S_d = w L`, :math:`T_d = w L^{-1}` for a scaling :math:`L` that
commutes with Δ. The parameter-channel weight is :math:`w = 1` for the form
that certifies :math:`\\|\\Delta\\| \\le 1` (linear in γ), and :math:`w = \\gamma`
in Yu & Chen's eqs. (12)-(13) (which certify :math:`\\|\\Delta\\| \\le 1/\\gamma`).
Its two projections (Gahinet & Apkarian 1994; Yu & Chen eqs. 12-13) are the
*Y-LMI* (rows :math:`x, w_d, w_p, z_d, z_p`, projected on
:math:`\\ker [C_y, D_{yd}, D_{yp}]`)

.. math::

    \\begin{bmatrix} A^T Y + Y A & Y B_d & Y B_p & C_d^T L & C_p^T \\\\
    B_d^T Y & -w L & 0 & D_{dd}^T L & D_{pd}^T \\\\
    B_p^T Y & 0 & -\\gamma I & D_{dp}^T L & D_{pp}^T \\\\
    L C_d & L D_{dd} & L D_{dp} & -w L & 0 \\\\
    C_p & D_{pd} & D_{pp} & 0 & -\\gamma I \\end{bmatrix}

and the *X-LMI* (rows :math:`x, z_d, z_p, w_d, w_p`, projected on
:math:`\\ker [B_u^T, D_{du}^T, D_{pu}^T]`)

.. math::

    \\begin{bmatrix} A X + X A^T & X C_d^T & X C_p^T & B_d J & B_p \\\\
    C_d X & -w J & 0 & D_{dd} J & D_{dp} \\\\
    C_p X & 0 & -\\gamma I & D_{pd} J & D_{pp} \\\\
    J B_d^T & J D_{dd}^T & J D_{pd}^T & -w J & 0 \\\\
    B_p^T & D_{dp}^T & D_{pp}^T & 0 & -\\gamma I \\end{bmatrix},

where :math:`Y` is the plant block of :math:`P`, :math:`X` that of
:math:`P^{-1}`, and :math:`J` the matching block of the inverse scaling.
(The paper prints :math:`D_{r1}` where :math:`D_{1r}` belongs in row 3 of
(12) and row 2 of (13).)
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from ..lmi.structure import null_basis, sym
from ..systems.lti import StateSpace
from ..systems.plant import GeneralizedPlant

__all__ = [
    "StandardForm",
    "scaled_bounded_real_matrix",
    "x_lmi",
    "y_lmi",
]


@dataclass(frozen=True)
class StandardForm:
    """The matrices of the partition in the module docstring (NumPy arrays)."""

    A: np.ndarray
    Bd: np.ndarray
    Bp: np.ndarray
    Bu: np.ndarray
    Cd: np.ndarray
    Cp: np.ndarray
    Cy: np.ndarray
    Ddd: np.ndarray
    Ddp: np.ndarray
    Ddu: np.ndarray
    Dpd: np.ndarray
    Dpp: np.ndarray
    Dpu: np.ndarray
    Dyd: np.ndarray
    Dyp: np.ndarray

    @classmethod
    def from_plant(cls, plant: GeneralizedPlant, scaled: tuple[str, str] | None = None,
                   performance: tuple[str, str] = ("z", "w"), measurement: str = "y",
                   control: str = "u") -> StandardForm:
        """Partition ``plant`` by signal names.

        Parameters
        ----------
        scaled : (str, str) or None
            ``(z_d, w_d)``, the names of the scaled output and input groups,
            or ``None`` for a plain H∞ problem.
        performance : (str, str)
            ``(z_p, w_p)``.
        """
        z_p, w_p = performance
        n = plant.n_states
        if scaled is None:
            kd_out = kd_in = 0
            Bd, Cd = np.zeros((n, 0)), np.zeros((0, n))
            Ddd = np.zeros((0, 0))
            Ddp, Ddu = np.zeros((0, plant.size(w_p))), np.zeros((0, plant.size(control)))
            Dpd, Dyd = np.zeros((plant.size(z_p), 0)), np.zeros((plant.size(measurement), 0))
        else:
            z_d, w_d = scaled
            kd_out, kd_in = plant.size(z_d), plant.size(w_d)
            if kd_out != kd_in:
                raise ValueError(
                    f"scaled channels must be square: {z_d!r} has {kd_out} outputs but "
                    f"{w_d!r} has {kd_in} inputs"
                )
            Bd, Cd = plant.B(w_d), plant.C(z_d)
            Ddd, Ddp, Ddu = plant.D(z_d, w_d), plant.D(z_d, w_p), plant.D(z_d, control)
            Dpd, Dyd = plant.D(z_p, w_d), plant.D(measurement, w_d)
        Dyu = plant.D(measurement, control)
        if np.any(Dyu != 0):
            raise ValueError(
                f"the LMI synthesis needs D[{measurement!r}, {control!r}] = 0 "
                f"(strictly proper measurement); got max |D| = {np.abs(Dyu).max():.3g}"
            )
        return cls(plant.A, Bd, plant.B(w_p), plant.B(control), Cd, plant.C(z_p),
                   plant.C(measurement), Ddd, Ddp, Ddu, Dpd, plant.D(z_p, w_p),
                   plant.D(z_p, control), Dyd, plant.D(measurement, w_p))

    # sizes ------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def kd(self) -> int:
        return self.Bd.shape[1]

    @property
    def mp(self) -> int:
        return self.Bp.shape[1]

    @property
    def pp(self) -> int:
        return self.Cp.shape[0]

    @property
    def mu(self) -> int:
        return self.Bu.shape[1]

    @property
    def py(self) -> int:
        return self.Cy.shape[0]

    # stacked blocks -----------------------------------------------------------------
    @property
    def Bw(self) -> np.ndarray:
        return np.hstack([self.Bd, self.Bp])

    @property
    def Cz(self) -> np.ndarray:
        return np.vstack([self.Cd, self.Cp])

    @property
    def Dzw(self) -> np.ndarray:
        return np.block([[self.Ddd, self.Ddp], [self.Dpd, self.Dpp]])

    @property
    def Dzu(self) -> np.ndarray:
        return np.vstack([self.Ddu, self.Dpu])

    @property
    def Dyw(self) -> np.ndarray:
        return np.hstack([self.Dyd, self.Dyp])

    def y_null(self) -> np.ndarray:
        """Orthonormal basis :math:`N_Y` of :math:`\\ker [C_y, D_{yd}, D_{yp}]`."""
        return null_basis(np.hstack([self.Cy, self.Dyd, self.Dyp]))

    def x_null(self) -> np.ndarray:
        """Orthonormal basis :math:`N_X` of :math:`\\ker [B_u^T, D_{du}^T, D_{pu}^T]`."""
        return null_basis(np.hstack([self.Bu.T, self.Ddu.T, self.Dpu.T]))

    # closed loop ----------------------------------------------------------------------
    def loop_matrices(self):
        """The constant matrices of :math:`A_{cl} = A_0 + \\tilde B \\Omega \\tilde C`, etc.

        Returns ``(A0, Bt, Ct, B0, D21t, C0, D12t, Dzw)`` for the closed-loop
        state :math:`[x; x_K]` with a controller of the plant's order.
        """
        n, mu, py, mw, pz = self.n, self.mu, self.py, self.kd + self.mp, self.kd + self.pp
        A0 = np.block([[self.A, np.zeros((n, n))], [np.zeros((n, 2 * n))]])
        Bt = np.block([[np.zeros((n, n)), self.Bu], [np.eye(n), np.zeros((n, mu))]])
        Ct = np.block([[np.zeros((n, n)), np.eye(n)], [self.Cy, np.zeros((py, n))]])
        B0 = np.vstack([self.Bw, np.zeros((n, mw))])
        D21t = np.vstack([np.zeros((n, mw)), self.Dyw])
        C0 = np.hstack([self.Cz, np.zeros((pz, n))])
        D12t = np.hstack([np.zeros((pz, n)), self.Dzu])
        return A0, Bt, Ct, B0, D21t, C0, D12t, self.Dzw

    def closed_loop(self, Omega: np.ndarray) -> StateSpace:
        """:math:`F_l(P, K)` from ``[w_d, w_p]`` to ``[z_d, z_p]`` for the controller Ω."""
        A0, Bt, Ct, B0, D21t, C0, D12t, Dzw = self.loop_matrices()
        return StateSpace(A0 + Bt @ Omega @ Ct, B0 + Bt @ Omega @ D21t,
                          C0 + D12t @ Omega @ Ct, Dzw + D12t @ Omega @ D21t)


def _assemble(rows: list[list], keep: list[int]):
    return cp.bmat([[rows[i][j] for j in keep] for i in keep])


def y_lmi(form: StandardForm, Y, L, gamma, weight=1.0):
    """The projected Y-LMI of the module docstring (a symmetric cvxpy expression).

    ``L`` is the scaling of the scaled channels (variable, parameter or
    constant), ``gamma`` the performance level, ``weight`` the parameter
    channel weight :math:`w`. Returns ``None`` when the projection is empty.
    """
    f = form
    n, kd, mp, pp = f.n, f.kd, f.mp, f.pp
    Z = np.zeros
    if kd:
        CdL, DddL, DdpL = f.Cd.T @ L, f.Ddd.T @ L, f.Ddp.T @ L
    else:
        CdL, DddL, DdpL = Z((n, 0)), Z((0, 0)), Z((mp, 0))
        L = Z((0, 0))
    rows = [
        [f.A.T @ Y + Y @ f.A, Y @ f.Bd, Y @ f.Bp, CdL, f.Cp.T],
        [f.Bd.T @ Y, -weight * L, Z((kd, mp)), DddL, f.Dpd.T],
        [f.Bp.T @ Y, Z((mp, kd)), -gamma * np.eye(mp), DdpL, f.Dpp.T],
        [CdL.T, DddL.T, DdpL.T, -weight * L, Z((kd, pp))],
        [f.Cp, f.Dpd, f.Dpp, Z((pp, kd)), -gamma * np.eye(pp)],
    ]
    keep = [0, 1, 2, 3, 4] if kd else [0, 2, 4]
    M = _assemble(rows, keep)
    N = f.y_null()
    T = _projector(N, kd + pp)
    if T.shape[1] == 0:
        return None
    return sym(T.T @ M @ T)


def x_lmi(form: StandardForm, X, J, gamma, weight=1.0):
    """The projected X-LMI of the module docstring (a symmetric cvxpy expression)."""
    f = form
    n, kd, mp, pp = f.n, f.kd, f.mp, f.pp
    Z = np.zeros
    if kd:
        BdJ, DddJ, DpdJ = f.Bd @ J, f.Ddd @ J, f.Dpd @ J
    else:
        BdJ, DddJ, DpdJ = Z((n, 0)), Z((0, 0)), Z((pp, 0))
        J = Z((0, 0))
    rows = [
        [f.A @ X + X @ f.A.T, X @ f.Cd.T, X @ f.Cp.T, BdJ, f.Bp],
        [f.Cd @ X, -weight * J, Z((kd, pp)), DddJ, f.Ddp],
        [f.Cp @ X, Z((pp, kd)), -gamma * np.eye(pp), DpdJ, f.Dpp],
        [BdJ.T, DddJ.T, DpdJ.T, -weight * J, Z((kd, mp))],
        [f.Bp.T, f.Ddp.T, f.Dpp.T, Z((mp, kd)), -gamma * np.eye(mp)],
    ]
    keep = [0, 1, 2, 3, 4] if kd else [0, 2, 4]
    M = _assemble(rows, keep)
    N = f.x_null()
    T = _projector(N, kd + mp)
    if T.shape[1] == 0:
        return None
    return sym(T.T @ M @ T)


def _projector(N: np.ndarray, n_free: int) -> np.ndarray:
    """:math:`\\operatorname{diag}(N, I)` with ``n_free`` identity columns."""
    rows, cols = N.shape
    return np.block([[N, np.zeros((rows, n_free))], [np.zeros((n_free, cols)), np.eye(n_free)]])


def scaled_bounded_real_matrix(A, B, C, D, P, L, gamma, kd: int):
    """The scaled bounded-real matrix of a system, with the output scaling Schur-complemented.

    Rows :math:`x, w_d, w_p, z_d, z_p`:

    .. math::

        \\begin{bmatrix} A^T P + P A & P B_d & P B_p & C_d^T L & C_p^T \\\\
        B_d^T P & -L & 0 & D_{dd}^T L & D_{pd}^T \\\\
        B_p^T P & 0 & -\\gamma I & D_{dp}^T L & D_{pp}^T \\\\
        L C_d & L D_{dd} & L D_{dp} & -L & 0 \\\\
        C_p & D_{pd} & D_{pp} & 0 & -\\gamma I \\end{bmatrix} \\prec 0

    is equivalent to the scaled bounded-real inequality with
    :math:`S = \\operatorname{diag}(L, \\gamma I)`,
    :math:`T = \\operatorname{diag}(L^{-1}, \\gamma I)`,
    i.e. :math:`\\|\\operatorname{diag}(L^{1/2}, \\gamma^{-1/2} I)\\, G\\,
    \\operatorname{diag}(L^{-1/2}, \\gamma^{-1/2} I)\\|_\\infty < 1` with :math:`P \\succ 0`.
    The first ``kd`` inputs and outputs are the scaled channels. Works for
    NumPy values and cvxpy expressions (``A``, ``B``, ``C``, ``D`` may be parameters).
    """
    mp, pp = B.shape[1] - kd, C.shape[0] - kd
    Bd, Bp = B[:, :kd], B[:, kd:]
    Cd, Cp = C[:kd, :], C[kd:, :]
    Ddd, Ddp, Dpd, Dpp = D[:kd, :kd], D[:kd, kd:], D[kd:, :kd], D[kd:, kd:]
    Z = np.zeros
    rows = [
        [A.T @ P + P @ A, P @ Bd, P @ Bp, Cd.T @ L, Cp.T],
        [Bd.T @ P, -L, Z((kd, mp)), Ddd.T @ L, Dpd.T],
        [Bp.T @ P, Z((mp, kd)), -gamma * np.eye(mp), Ddp.T @ L, Dpp.T],
        [L @ Cd, L @ Ddd, L @ Ddp, -L, Z((kd, pp))],
        [Cp, Dpd, Dpp, Z((pp, kd)), -gamma * np.eye(pp)],
    ]
    keep = [0, 1, 2, 3, 4] if kd else [0, 2, 4]
    if isinstance(P, np.ndarray) and isinstance(L, np.ndarray) and np.isscalar(gamma):
        return np.block([[np.asarray(rows[i][j], dtype=float) for j in keep] for i in keep])
    return sym(_assemble(rows, keep))

"""The LFT gain-scheduled controller u = F_l(K, Δ) y and the well-posedness of Δ loops.

The parameter block is :math:`\\Delta(p) = \\operatorname{diag}(\\delta_1 I_{k_1}, \\dots,
\\delta_q I_{k_q})` with the raw parameters normalized, :math:`p_i = c_i + h_i \\delta_i`,
:math:`\\delta_i \\in [-1, 1]` (or :math:`[-\\rho, \\rho]`), as described by a
:class:`~hinfblocks.synthesis.systems.scheduling.ParameterChannel`; everything here takes the
raw values :math:`p` by name (in the user's units) and normalizes them. The controller is
an LTI system with the same parameter channel,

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

from dataclasses import dataclass

import numpy as np

from ..systems.lti import StateSpace, as_matrix
from ..systems.scheduling import ParameterChannel

__all__ = [
    "WELL_POSEDNESS_TOL",
    "ScheduledController",
    "WellPosedness",
    "well_posedness",
]

#: ``I - D Δ`` counts as singular below this smallest singular value: the
#: frozen matrices would then carry errors of order 1e-10 / this.
WELL_POSEDNESS_TOL = 1e-8


@dataclass(frozen=True)
class WellPosedness:
    """How far :math:`I - D \\Delta(p)` is from singular over a parameter range.

    Attributes
    ----------
    min_singular_value : float
        Smallest :math:`\\sigma_{\\min}(I - D\\Delta(p))` found.
    worst_parameter : ndarray
        Where it was found, raw values :math:`p` in declaration order.
    exact : bool
        True for one parameter, where singularity is decided exactly from
        the eigenvalues of :math:`D` (singular iff a real eigenvalue has
        :math:`|\\lambda| \\ge 1/\\rho`, at :math:`\\delta = 1/\\lambda`); otherwise from a
        grid and the vertices.
    well_posed : bool
    parameter_names : tuple of str
        The names of the entries of ``worst_parameter``.
    """

    min_singular_value: float
    worst_parameter: np.ndarray
    exact: bool
    well_posed: bool
    parameter_names: tuple[str, ...]

    @property
    def worst_values(self) -> dict[str, float]:
        """``{name: raw value}`` where the smallest singular value is (rounded to 1e-6)."""
        return {n: round(float(v), 6) for n, v in zip(self.parameter_names,
                                                      self.worst_parameter, strict=True)}


def well_posedness(D: np.ndarray, channel: ParameterChannel, radius: float = 1.0,
                   points: int = 41) -> WellPosedness:
    """Check :math:`I - D \\Delta(\\delta)` for :math:`\\delta \\in [-\\rho, \\rho]^q`, i.e. the
    raw :math:`p_i \\in [c_i - \\rho h_i, c_i + \\rho h_i]`."""
    D = np.atleast_2d(np.asarray(D, dtype=float))
    eye = np.eye(channel.size)
    grid = channel.normalized_grid(points, radius)
    sigmas = np.array([np.linalg.svd(eye - D @ channel.normalized_delta(d),
                                     compute_uv=False).min() for d in grid])
    k = int(np.argmin(sigmas))
    worst, sigma = grid[k], float(sigmas[k])
    exact = channel.n_parameters == 1
    if exact and channel.parameters[0].half_width > 0:  # (zero width: δ ≡ 0, I - DΔ = I)
        eig = np.linalg.eigvals(D) if D.size else np.zeros(0)
        real = eig[np.abs(eig.imag) <= 1e-12 * np.maximum(1.0, np.abs(eig))].real
        hits = real[np.abs(real) * radius >= 1.0 - 1e-12]
        if hits.size:
            worst, sigma = np.array([1.0 / hits[np.argmax(np.abs(hits))]]), 0.0
    raw = np.array(list(channel.denormalize(worst).values()))
    return WellPosedness(sigma, raw, exact, bool(sigma > WELL_POSEDNESS_TOL), channel.names)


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
    scheduling : ParameterChannel
        The parameters (names, raw ranges) and repetitions of :math:`\\Delta(\\delta(p))`
        on the controller's channel ``(z_Kr, w_Kr)``; ``scheduling.size`` is its size.

    Examples
    --------
    A static controller :math:`u = -(1 + \\delta)\\, y` with :math:`p \\in [10, 30]`:

    >>> from hinfblocks.synthesis.systems.scheduling import ParameterChannel
    >>> K = ScheduledController(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)),
    ...                         [[-1.0, -1.0], [1.0, 0.0]], 1, 1,
    ...                         ParameterChannel({"p": (10.0, 30.0)}, (1,), "z_Kr", "w_Kr"))
    >>> K.frozen({"p": 30.0}).D
    array([[-2.]])
    """

    AK: np.ndarray
    BK: np.ndarray
    CK: np.ndarray
    DK: np.ndarray
    n_y: int
    n_u: int
    scheduling: ParameterChannel

    def __post_init__(self):
        if not isinstance(self.scheduling, ParameterChannel):
            raise TypeError("scheduling must be a ParameterChannel; got "
                            f"{type(self.scheduling).__name__}")
        n = np.atleast_2d(np.asarray(self.AK)).shape[0] if np.size(self.AK) else 0
        k = self.scheduling.size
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
        return self.scheduling.size

    @property
    def lti(self) -> StateSpace:
        """:math:`K` itself, from ``[y, w_Kr]`` to ``[u, z_Kr]``."""
        return StateSpace(self.AK, self.BK, self.CK, self.DK)

    @property
    def D_rr(self) -> np.ndarray:
        """:math:`D_{Krr}`, the feedthrough of the parameter channel."""
        return self.DK[self.n_u:, self.n_y:]

    def well_posedness(self, radius: float = 1.0, points: int = 41) -> WellPosedness:
        """:math:`I - D_{Krr} \\Delta(\\delta)` over :math:`\\delta \\in [-\\rho, \\rho]^q`."""
        return well_posedness(self.D_rr, self.scheduling, radius, points)

    def frozen(self, values) -> StateSpace:
        """The LTI controller :math:`F_l(K, \\Delta(\\delta(p)))` from ``y`` to ``u`` (eq. 10).

        ``values`` are the raw parameters: ``{name: value}`` (or, for convenience, a scalar
        or sequence in declaration order), inside their declared ranges.

        Raises
        ------
        ValueError
            An unknown, missing or out-of-range parameter; :math:`I - D_{Krr}\\Delta` singular.
        """
        delta = self.scheduling.delta(values)
        p = list(self.scheduling.values(values).items())
        n, ny, nu = self.n_states, self.n_y, self.n_u
        loop = np.eye(self.n_r) - self.D_rr @ delta
        sigma = np.linalg.svd(loop, compute_uv=False).min()
        if sigma <= WELL_POSEDNESS_TOL:
            raise ValueError(
                f"the scheduled controller is not well posed at {p}: "
                f"I - D_Krr Δ is singular (smallest singular value {sigma:.3g})"
            )
        base = np.block([[self.AK, self.BK[:, :ny]], [self.CK[:nu], self.DK[:nu, :ny]]])
        left = np.vstack([self.BK[:, ny:], self.DK[:nu, ny:]])
        right = np.hstack([self.CK[nu:], self.DK[nu:, :ny]])
        M = base + left @ delta @ np.linalg.solve(loop, right)
        return StateSpace(M[:n, :n], M[:n, n:], M[n:, :n], M[n:, n:])

    def to_dict(self) -> dict:
        """JSON-ready: ``AK, BK, CK, DK`` (inputs ``[y, w_Kr]``, outputs ``[u, z_Kr]``), sizes,
        and ``scheduling`` (the parameters with their raw ranges)."""
        return {"AK": self.AK.tolist(), "BK": self.BK.tolist(), "CK": self.CK.tolist(),
                "DK": self.DK.tolist(), "n_r": self.n_r, "n_y": self.n_y, "n_u": self.n_u,
                "parameter_blocks": list(self.scheduling.repetitions),
                "inputs": ["y", "w_Kr"], "outputs": ["u", "z_Kr"],
                "parameter_loop": "w_Kr = diag(delta_i I_k_i) z_Kr, "
                                  "delta_i = (p_i - c_i) / h_i",
                "scheduling": self.scheduling.to_dict()}

    @classmethod
    def from_dict(cls, data: dict) -> ScheduledController:
        """Inverse of :meth:`to_dict`; data without ``scheduling`` (written before the ranges
        were recorded) is read as parameters normalized to [-1, 1]."""
        if "scheduling" in data:
            channel = ParameterChannel.from_dict(data["scheduling"])
        else:
            channel = ParameterChannel.normalized(
                tuple(data.get("parameter_blocks", [data["n_r"]])), output="z_Kr", input="w_Kr")
        return cls(np.asarray(data["AK"]), np.asarray(data["BK"]), np.asarray(data["CK"]),
                   np.asarray(data["DK"]), int(data["n_y"]), int(data["n_u"]), channel)

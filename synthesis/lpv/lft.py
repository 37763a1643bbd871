"""Linear fractional representations of parameter-dependent matrices (upper LFTs in Δ).

A matrix function :math:`G(p)` of raw parameters :math:`p_i \\in [\\underline p_i,
\\overline p_i]` is represented, always in the normalized coordinates
:math:`p_i = c_i + h_i \\delta_i`, :math:`\\delta_i \\in [-1, 1]`
(:class:`~hinfblocks.synthesis.systems.scheduling.SchedulingParameter`), as the upper LFT
(Yu & Chen 2002, section 1; Zhou & Doyle)

.. math::

    G(p) = F_u(S, \\Delta) = S_{22} + S_{21} \\Delta (I - S_{11} \\Delta)^{-1} S_{12},
    \\qquad \\Delta = \\operatorname{diag}(\\delta_1 I_{k_1}, \\dots, \\delta_N I_{k_N}),

so that :math:`S_{22} = G(c)` is the value at the center of the range. The constructors take
the raw parameters and normalize them themselves: an affine :math:`G_0 + \\sum_i p_i G_i` is
:math:`(G_0 + \\sum_i c_i G_i) + \\sum_i \\delta_i (h_i G_i)`; a parameter of zero width is a
constant and gets no block. :meth:`ParameterLFT.evaluate` and :meth:`ParameterLFT.delta` take
raw values by name. I.e. :math:`z = S_{11} w + S_{12} u`, :math:`y = S_{21} w + S_{22} u`,
:math:`w = \\Delta z`. Used on the system matrix
:math:`G = \\begin{bmatrix} A & B \\\\ C & D \\end{bmatrix}` of an LPV model it
gives the parameter channel ``w_r = Δ z_r`` of a generalized plant
(:meth:`ParameterLFT.state_space_blocks`).

Construction (each step keeps the repetition counts :math:`k_i` small):

* affine :math:`G(p) = G_0 + \\sum_i p_i G_i`: :math:`G_i = U_i V_i` with
  :math:`k_i = \\operatorname{rank} G_i`, which is the least possible
  (:math:`\\partial G / \\partial p_i |_0 = S_{21,i} S_{12,i}`). :math:`U_i` are
  :math:`\\operatorname{rank} G_i` columns of :math:`G_i` chosen by pivoted QR, so
  that when :math:`G_i` has only that many nonzero columns,
  :math:`V_i` selects them: the parameter output picks up the signals the
  parameter multiplies (the paper's :math:`z_r = u`);
* rational in the descriptor form :math:`G(p) = G_a(p) + L N(p)^{-1} R` with
  :math:`G_a, N` affine (e.g. :math:`M(r)^{-1}` for a mechanical system): LFT
  inverse, embedding and sum;
* reduction: the structured (block-diagonal) reachability and observability
  decomposition of :math:`(S_{11}, S_{12}, S_{21})`. For one parameter,
  :math:`F_u(S, pI) = S_{22} + S_{21} (p^{-1} I - S_{11})^{-1} S_{12}` is a state-space
  realization in :math:`\\lambda = 1/p`, and the reduction is Kalman's minimal
  realization: :math:`k` equals the McMillan degree, the least possible. For
  several parameters it is the minimal realization in the sense of
  Beck, Doyle & Glover (1996) (parameters treated as non-commuting).
* normalization: per parameter block a similarity :math:`T_i` (which commutes
  with :math:`p_i I`) making :math:`S_{12,i}` equal to the identity on its pivot
  columns when it has full row rank.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..systems.lti import StateSpace, as_matrix
from ..systems.plant import GeneralizedPlant
from ..systems.scheduling import (
    ParameterChannel,
    SchedulingParameter,
    as_parameters,
    check_parameter_values,
)
from .linearize import LPVModel

__all__ = [
    "EVALUATION_RTOL",
    "RANK_RTOL",
    "ParameterLFT",
    "affine_coefficients",
    "affine_lft",
    "check_lft",
    "column_factorization",
    "descriptor_lft",
    "lft_embed",
    "lft_inverse",
    "lft_sum",
    "lpv_to_lft",
    "normalize_channel",
    "normalize_lft",
    "reduce_lft",
]

#: Singular values below this fraction of the largest one count as zero when
#: ranks are taken (coefficient blocks and reachable subspaces): inputs are
#: exact up to a few roundings (~1e-15 relative), far below this.
RANK_RTOL = 1e-10

#: An LFT is accepted when it matches its reference to this relative accuracy
#: at random parameter values: the construction costs a few solves with
#: condition numbers of order 10, i.e. errors ~1e-14.
EVALUATION_RTOL = 1e-10


@dataclass(frozen=True)
class ParameterLFT:
    """:math:`G(p) = F_u(S, \\Delta)`, :math:`\\Delta = \\operatorname{diag}(\\delta_i I_{k_i})`.

    Parameters
    ----------
    S11, S12, S21, S22 : ndarray
        The coefficient matrix blocks in the normalized coordinates
        :math:`\\delta_i = (p_i - c_i)/h_i` (see the module docstring); :math:`S_{22} = G(c)`.
    blocks : sequence of (name, k)
        The parameter blocks of :math:`\\Delta` in declaration order; a name may appear once.
    parameters : sequence of SchedulingParameter
        Names and raw ranges of every parameter (also those with ``k = 0``).
    """

    S11: np.ndarray
    S12: np.ndarray
    S21: np.ndarray
    S22: np.ndarray
    blocks: tuple[tuple[str, int], ...]
    parameters: tuple[SchedulingParameter, ...]

    def __post_init__(self):
        k = sum(size for _, size in self.blocks)
        S22 = as_matrix(self.S22, "S22")
        p, m = S22.shape
        object.__setattr__(self, "S22", S22)
        object.__setattr__(self, "S11", _matrix(self.S11, "S11", (k, k)))
        object.__setattr__(self, "S12", _matrix(self.S12, "S12", (k, m)))
        object.__setattr__(self, "S21", _matrix(self.S21, "S21", (p, k)))
        object.__setattr__(self, "blocks", tuple((str(n), int(s)) for n, s in self.blocks))
        object.__setattr__(self, "parameters", tuple(self.parameters))
        for name in ("S11", "S12", "S21", "S22"):  # shared by caches: keep them immutable
            getattr(self, name).setflags(write=False)
        known = {q.name for q in self.parameters}
        names = [n for n, _ in self.blocks]
        if len(set(names)) != len(names) or not set(names) <= known:
            raise ValueError(f"blocks {names} must be distinct names among {sorted(known)}")

    @property
    def delta_size(self) -> int:
        """:math:`\\sum_i k_i`, the size of :math:`\\Delta`."""
        return self.S11.shape[0]

    @property
    def repetitions(self) -> dict[str, int]:
        """:math:`k_i` by parameter name (0 for a parameter that does not appear)."""
        sizes = dict(self.blocks)
        return {q.name: sizes.get(q.name, 0) for q in self.parameters}

    def delta(self, values: Mapping[str, float]) -> np.ndarray:
        """:math:`\\Delta(\\delta(p))` at the given raw values (names and ranges checked)."""
        checked = check_parameter_values(self.parameters, values)
        return self._delta(checked)

    def _delta(self, values) -> np.ndarray:
        by_name = {q.name: q for q in self.parameters}
        diagonal = [np.full(k, by_name[name].normalize(values[name])) for name, k in self.blocks]
        return np.diag(np.concatenate(diagonal)) if diagonal else np.zeros((0, 0))

    def channel(self, output: str = "z_r", input: str = "w_r") -> ParameterChannel:
        """The :class:`ParameterChannel` of this LFT's :math:`\\Delta` on the signals
        ``(output, input)`` (every parameter, with its :math:`k_i`, 0 included)."""
        repetitions = self.repetitions
        return ParameterChannel(self.parameters, tuple(repetitions[q.name] for q in
                                                       self.parameters), output, input)

    def evaluate(self, values: Mapping[str, float] | None = None, **kwargs) -> np.ndarray:
        """:math:`F_u(S, \\Delta(\\delta(p)))` at the given raw parameter values (checked)."""
        checked = check_parameter_values(self.parameters, {**(values or {}), **kwargs})
        return self._evaluate(checked)

    def _evaluate(self, values) -> np.ndarray:
        delta = self._delta(values)
        if not self.delta_size:
            return self.S22.copy()
        inner = np.linalg.solve(np.eye(self.delta_size) - self.S11 @ delta, self.S12)
        return self.S22 + self.S21 @ delta @ inner

    def state_space_blocks(self, n_states: int) -> dict[str, np.ndarray]:
        """Split an LFT of :math:`[A, B; C, D]` into the parameter-channel blocks of eq. (5).

        Returns ``A, B, C, D`` (the nominal: the center :math:`p = c`,
        :math:`\\delta = 0`), ``B_r`` and ``D_yr`` (rows of :math:`S_{21}`), ``C_r`` and
        ``D_ru`` (columns of :math:`S_{12}`) and ``D_rr = S11``, so that
        :math:`\\dot x = A x + B_r w_r + B u`, :math:`z_r = C_r x + D_{rr} w_r + D_{ru} u`,
        :math:`y = C x + D_{yr} w_r + D u`.
        """
        n = n_states
        return {"A": self.S22[:n, :n], "B": self.S22[:n, n:], "C": self.S22[n:, :n],
                "D": self.S22[n:, n:], "B_r": self.S21[:n], "D_yr": self.S21[n:],
                "C_r": self.S12[:, :n], "D_ru": self.S12[:, n:], "D_rr": self.S11}

    def generalized_plant(self, n_states: int, inputs, outputs,
                          parameter: tuple[str, str] = ("z_r", "w_r"),
                          state_names=None) -> GeneralizedPlant:
        """The generalized plant of an LFT of :math:`[A, B; C, D]` whose inputs and outputs are
        the plant's named groups, with the parameter channel prepended.

        ::

            z_r <──┤     ├<── w_r = Δ(δ(p)) z_r
            out <──┤  P  ├<── in            (the groups of ``outputs``, ``inputs``)

        Parameters
        ----------
        n_states : int
            Number of states (the rows of :math:`A`).
        inputs, outputs : sequence of (name, size)
            The groups of the columns of :math:`B` and of the rows of :math:`C`, in order,
            e.g. ``[("w", 1), ("u", 1)]`` and ``[("z", 2), ("y", 1)]``.
        parameter : (str, str)
            Names of the channel's output :math:`z_r` and input :math:`w_r`.

        Returns
        -------
        GeneralizedPlant
            inputs ``[(w_r, k), *inputs]``, outputs ``[(z_r, k), *outputs]``, and
            ``scheduling`` the :meth:`channel` on ``parameter`` (the raw ranges kept).

        Examples
        --------
        :math:`\\dot x = p x + w + u`, :math:`y = x`, :math:`p \\in [2, 4]`:

        >>> lft = affine_lft([[0.0, 1.0, 1.0], [1.0, 0.0, 0.0]],
        ...                  {"p": [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]}, {"p": (2.0, 4.0)})
        >>> plant = lft.generalized_plant(1, inputs=[("w", 1), ("u", 1)], outputs=[("y", 1)])
        >>> plant.inputs, plant.scheduling.ranges
        ((('w_r', 1), ('w', 1), ('u', 1)), {'p': (2.0, 4.0)})
        >>> float(plant.A[0, 0]), plant.scheduling.delta({"p": 4.0}).item()  # A(3); δ(4)
        (3.0, 1.0)
        """
        b = self.state_space_blocks(n_states)
        k = self.delta_size
        z_r, w_r = parameter
        inputs = [(w_r, k), *(inputs.items() if isinstance(inputs, Mapping) else inputs)]
        outputs = [(z_r, k), *(outputs.items() if isinstance(outputs, Mapping) else outputs)]
        n_in, n_out = sum(s for _, s in inputs), sum(s for _, s in outputs)
        if (n_out, n_in) != (k + self.S22.shape[0] - n_states, k + self.S22.shape[1] - n_states):
            raise ValueError(
                f"the groups give {n_out - k} outputs and {n_in - k} inputs, but the LFT of "
                f"[A, B; C, D] has shape {self.S22.shape} with {n_states} states"
            )
        system = StateSpace(b["A"], np.hstack([b["B_r"], b["B"]]),
                            np.vstack([b["C_r"], b["C"]]),
                            np.block([[b["D_rr"], b["D_ru"]], [b["D_yr"], b["D"]]]))
        return GeneralizedPlant(system, inputs, outputs, state_names,
                                scheduling=self.channel(z_r, w_r))


def _matrix(value, name, shape):
    array = np.asarray(value, dtype=float)
    if array.size == 0:
        return np.zeros(shape)
    return as_matrix(array, name, shape)


def _rank(matrix: np.ndarray, rtol: float) -> int:
    if matrix.size == 0:
        return 0
    s = np.linalg.svd(matrix, compute_uv=False)
    return int(np.sum(s > rtol * s[0])) if s[0] > 0 else 0


def column_factorization(matrix, rtol: float = RANK_RTOL) -> tuple[np.ndarray, np.ndarray]:
    """``G = U @ V``: ``U`` is ``rank(G)`` columns of ``G`` (pivoted QR), ``V`` the fit.

    ``V`` is the identity on the chosen columns, so a matrix with only
    ``rank(G)`` nonzero columns gets a selector ``V``.
    """
    G = np.asarray(matrix, dtype=float)
    k = _rank(G, rtol)
    if k == 0:
        return np.zeros((G.shape[0], 0)), np.zeros((0, G.shape[1]))
    _, _, pivots = scipy.linalg.qr(G, pivoting=True, mode="economic")
    chosen = np.sort(pivots[:k])
    U = G[:, chosen]
    V = np.linalg.lstsq(U, G, rcond=None)[0]
    V[:, chosen] = np.eye(k)
    return U, V


def affine_lft(constant, coefficients: Mapping[str, np.ndarray], parameters,
               rtol: float = RANK_RTOL) -> ParameterLFT:
    """:math:`G(p) = G_0 + \\sum_i p_i G_i` (raw :math:`p`) as an LFT in the normalized
    :math:`\\delta`, with :math:`k_i = \\operatorname{rank} G_i`.

    .. math::

        G(p) = \\Bigl(G_0 + \\sum_i c_i G_i\\Bigr) + \\sum_i \\delta_i\\, h_i G_i,

    so a parameter of zero width (:math:`h_i = 0`) is folded into the constant.
    ``parameters`` is a sequence of :class:`SchedulingParameter` or a
    ``{name: (lower, upper)}`` mapping (raw ranges); ``coefficients`` must name only those.

    Examples
    --------
    >>> lft = affine_lft([[1.0]], {"p": [[2.0]]}, {"p": (10.0, 30.0)})
    >>> float(lft.S22[0, 0]), lft.evaluate(p=10.0).item()
    (41.0, 21.0)
    """
    parameters = as_parameters(parameters)
    G0 = as_matrix(constant, "constant")
    _check_names(coefficients, parameters)
    raw = {q.name: as_matrix(coefficients[q.name], f"coefficient {q.name!r}", G0.shape)
           for q in parameters if q.name in coefficients}
    G0 = G0 + sum((q.center * raw[q.name] for q in parameters if q.name in raw),
                  np.zeros_like(G0))
    blocks, U_list, V_list = [], [], []
    for q in parameters:
        if q.name not in raw:
            continue
        U, V = column_factorization(q.half_width * raw[q.name], rtol)
        if U.shape[1]:
            blocks.append((q.name, U.shape[1]))
            U_list.append(U)
            V_list.append(V)
    k = sum(s for _, s in blocks)
    S21 = np.hstack(U_list) if U_list else np.zeros((G0.shape[0], 0))
    S12 = np.vstack(V_list) if V_list else np.zeros((0, G0.shape[1]))
    return ParameterLFT(np.zeros((k, k)), S12, S21, G0, tuple(blocks), parameters)


def _check_names(coefficients: Mapping, parameters):
    known = [q.name for q in parameters]
    unknown = sorted(set(coefficients) - set(known))
    if unknown:
        raise ValueError(f"unknown scheduling parameter(s) {unknown}; the parameters are {known}")


def lft_inverse(lft: ParameterLFT) -> ParameterLFT:
    """:math:`F_u(S, \\Delta)^{-1}` on the same :math:`\\Delta`.

    Needs :math:`S_{22}` invertible, i.e. the matrix at the **center** of the parameter range
    (:math:`\\delta = 0`, :math:`p = c`), not at :math:`p = 0`.

    From :math:`y = S_{21} w + S_{22} u`: :math:`u = S_{22}^{-1}(y - S_{21} w)`, so
    :math:`S' = \\begin{bmatrix} S_{11} - S_{12} S_{22}^{-1} S_{21} & S_{12} S_{22}^{-1} \\\\
    -S_{22}^{-1} S_{21} & S_{22}^{-1} \\end{bmatrix}`.
    """
    S22 = lft.S22
    if S22.shape[0] != S22.shape[1] or _rank(S22, RANK_RTOL) < S22.shape[0]:
        raise ValueError(
            f"the LFT can only be inverted when its value at the center of the parameter range "
            f"(S22, shape {S22.shape}) is square and invertible"
        )
    inv = np.linalg.inv(S22)
    return ParameterLFT(lft.S11 - lft.S12 @ inv @ lft.S21, lft.S12 @ inv, -inv @ lft.S21, inv,
                        lft.blocks, lft.parameters)


def lft_embed(lft: ParameterLFT, left, right, constant=None) -> ParameterLFT:
    """:math:`K + L\\,F_u(S, \\Delta)\\,R` for constant ``K`` (default 0), ``L``, ``R``."""
    L, R = as_matrix(left, "left"), as_matrix(right, "right")
    if L.shape[1] != lft.S22.shape[0] or R.shape[0] != lft.S22.shape[1]:
        raise ValueError(
            f"left {L.shape} and right {R.shape} do not fit an LFT of shape {lft.S22.shape}"
        )
    K = np.zeros((L.shape[0], R.shape[1])) if constant is None else as_matrix(
        constant, "constant", (L.shape[0], R.shape[1]))
    return ParameterLFT(lft.S11, lft.S12 @ R, L @ lft.S21, K + L @ lft.S22 @ R,
                        lft.blocks, lft.parameters)


def lft_sum(first: ParameterLFT, second: ParameterLFT) -> ParameterLFT:
    """:math:`F_u(S, \\Delta_1) + F_u(T, \\Delta_2)` with the blocks of equal name merged.

    The merged :math:`\\Delta` is a permutation of
    :math:`\\operatorname{diag}(\\Delta_1, \\Delta_2)`; call :func:`reduce_lft` afterwards.
    """
    if first.parameters != second.parameters:
        raise ValueError("both LFTs must be over the same scheduling parameters")
    if first.S22.shape != second.S22.shape:
        raise ValueError(f"cannot add LFTs of shapes {first.S22.shape} and {second.S22.shape}")
    k1 = first.delta_size
    S11 = scipy.linalg.block_diag(first.S11, second.S11)
    S12 = np.vstack([first.S12, second.S12])
    S21 = np.hstack([first.S21, second.S21])
    offsets1 = _offsets(first.blocks, 0)
    offsets2 = _offsets(second.blocks, k1)
    order, blocks = [], []
    for q in first.parameters:
        rows = offsets1.get(q.name, []) + offsets2.get(q.name, [])
        if rows:
            order.extend(rows)
            blocks.append((q.name, len(rows)))
    P = np.asarray(order, dtype=int)
    return ParameterLFT(S11[np.ix_(P, P)], S12[P], S21[:, P], first.S22 + second.S22,
                        tuple(blocks), first.parameters)


def _offsets(blocks, start) -> dict[str, list[int]]:
    result = {}
    for name, k in blocks:
        result[name] = list(range(start, start + k))
        start += k
    return result


def _structured_reachable(S11, S12, blocks, rtol) -> list[np.ndarray]:
    """Orthonormal bases :math:`Q_i` of the smallest :math:`S_{11}`-invariant
    :math:`\\oplus_i V_i \\supseteq \\operatorname{Im} S_{12}`."""
    spans = _offsets(blocks, 0)
    bases = {name: np.zeros((len(rows), 0)) for name, rows in spans.items()}
    while True:
        Q = _block_basis(bases, blocks)
        generators = np.hstack([S12, S11 @ Q])
        grown = False
        new = {}
        for name, rows in spans.items():
            part = generators[rows]
            k = _rank(part, rtol) if part.size else 0
            if k > bases[name].shape[1]:
                grown = True
            u = np.linalg.svd(part, full_matrices=False)[0][:, :k] if k else part[:, :0]
            new[name] = u
        bases = new
        if not grown:
            return [bases[name] for name, _ in blocks]


def _block_basis(bases, blocks) -> np.ndarray:
    return scipy.linalg.block_diag(*[bases[name] for name, _ in blocks]) if blocks else \
        np.zeros((0, 0))


def _project(lft: ParameterLFT, bases: Sequence[np.ndarray]) -> ParameterLFT:
    """Restrict the LFT to the block-diagonal orthonormal basis ``diag(bases)``."""
    T = scipy.linalg.block_diag(*bases)
    blocks = tuple((name, b.shape[1]) for (name, _), b in zip(lft.blocks, bases, strict=True))
    kept = tuple(item for item in blocks if item[1])
    return ParameterLFT(T.T @ lft.S11 @ T, T.T @ lft.S12, lft.S21 @ T, lft.S22, kept,
                        lft.parameters)


def reduce_lft(lft: ParameterLFT, rtol: float = RANK_RTOL) -> ParameterLFT:
    """Remove the structurally unreachable and unobservable parts of an LFT, then normalize.

    Keeps :math:`F_u(S, \\Delta)` unchanged: with :math:`T` block diagonal and
    orthonormal spanning the reachable subspace, :math:`\\Delta T = T \\Delta'` and
    :math:`S_{11} T = T T^\\top S_{11} T`, so every term
    :math:`S_{21} (\\Delta S_{11})^j \\Delta S_{12}` of the Neumann series is preserved;
    the observable part is the same construction on the transposes.
    """
    if not lft.delta_size:
        return lft
    reach = _structured_reachable(lft.S11, lft.S12, lft.blocks, rtol)
    reduced = _project(lft, reach)
    if reduced.delta_size:
        observe = _structured_reachable(reduced.S11.T, reduced.S21.T, reduced.blocks, rtol)
        reduced = _project(reduced, observe)
    return normalize_lft(reduced, rtol)


def normalize_lft(lft: ParameterLFT, rtol: float = RANK_RTOL) -> ParameterLFT:
    """Per block, :math:`S_{12,i} \\to T_i S_{12,i}`, the identity on its pivot columns.

    :math:`T = \\oplus T_i` commutes with :math:`\\Delta`, so
    :math:`(T S_{11} T^{-1}, T S_{12}, S_{21} T^{-1})` represents the same matrix
    function. Blocks whose :math:`S_{12,i}` is not of full row rank are left alone.
    """
    transforms, identities = [], []
    for rows in _offsets(lft.blocks, 0).values():
        part = lft.S12[rows]
        k = len(rows)
        if _rank(part, rtol) < k:
            transforms.append(np.eye(k))
            continue
        _, _, pivots = scipy.linalg.qr(part, pivoting=True, mode="economic")
        chosen = np.sort(pivots[:k])
        transforms.append(np.linalg.inv(part[:, chosen]))
        identities.append((rows, chosen))
    if not transforms:
        return lft
    T = scipy.linalg.block_diag(*transforms)
    T_inv = np.linalg.inv(T)
    S12 = T @ lft.S12
    for rows, chosen in identities:  # exact by construction; remove the rounding
        S12[np.ix_(rows, chosen)] = np.eye(len(rows))
    return ParameterLFT(T @ lft.S11 @ T_inv, S12, lft.S21 @ T_inv, lft.S22, lft.blocks,
                        lft.parameters)


def descriptor_lft(affine_part: tuple, left, denominator: tuple, right, parameters,
                   rtol: float = RANK_RTOL) -> ParameterLFT:
    """:math:`G(p) = G_a(p) + L\\,N(p)^{-1} R` with :math:`G_a`, :math:`N` affine, as a reduced LFT.

    Parameters
    ----------
    affine_part : (G0, {name: Gi})
        :math:`G_a(p) = G_0 + \\sum_i p_i G_i`.
    left, right : ndarray
        Constant :math:`L`, :math:`R`.
    denominator : (N0, {name: Ni})
        :math:`N(p) = N_0 + \\sum_i p_i N_i`, square, invertible at the center
        :math:`p = c` of the range (:func:`lft_inverse`).
    parameters : sequence of SchedulingParameter or {name: (lower, upper)}
        The raw ranges; the result is in the normalized :math:`\\delta`.

    The inverse of an affine LFT needs :math:`k_i = \\operatorname{rank} N_i`
    repetitions; the sum then :math:`+ \\operatorname{rank} G_i`; the reduction
    removes what is not needed.
    """
    parameters = as_parameters(parameters)
    G = affine_lft(affine_part[0], affine_part[1], parameters, rtol)
    N = affine_lft(denominator[0], denominator[1], parameters, rtol)
    rational = lft_embed(lft_inverse(N), left, right)
    return reduce_lft(lft_sum(G, rational), rtol)


def affine_coefficients(lpv: LPVModel) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Raw ``(G0, {name: Gi})``, :math:`G(p) = G_0 + \\sum_i p_i G_i`, of an LPV model's system
    matrix, by evaluation at the center :math:`c` and at :math:`c + h_i e_i`.

    .. math::

        G_i = \\bigl(G(c + h_i e_i) - G(c)\\bigr) / h_i, \\qquad
        G_0 = G(c) - \\sum_i c_i G_i;

    a parameter of zero width gets :math:`G_i = 0` (its value is in :math:`G(c)`). Every
    evaluation is inside the declared range. Whether the model is affine is checked by
    :func:`lpv_to_lft`.
    """
    center = {q.name: q.center for q in lpv.parameters}

    def system(values):
        m = lpv.unchecked_matrices(values)
        return np.block([[m["A"], m["B"]], [m["C"], m["D"]]])

    Gc = system(center)
    coefficients = {q.name: (system({**center, q.name: q.upper}) - Gc) / q.half_width
                    if q.half_width > 0 else np.zeros_like(Gc) for q in lpv.parameters}
    G0 = Gc - sum((q.center * coefficients[q.name] for q in lpv.parameters), np.zeros_like(Gc))
    return G0, coefficients


def lpv_to_lft(lpv: LPVModel, rtol: float = RANK_RTOL, samples: int = 20,
               seed: int = 0, eval_rtol: float = EVALUATION_RTOL) -> ParameterLFT:
    """The LFT (normalized :math:`\\delta`) of an LPV model that is affine in its raw parameters,
    checked against the model at seeded random raw values in the declared ranges.

    Raises
    ------
    ValueError
        When the model is not affine in the parameters (the affine LFT does not
        reproduce it at random parameter values); rational models go through
        :func:`descriptor_lft`.
    """
    G0, coefficients = affine_coefficients(lpv)
    lft = reduce_lft(affine_lft(G0, coefficients, lpv.parameters, rtol), rtol)
    check_lft(lft, lambda values: lpv.system_matrix(values), samples, seed, eval_rtol,
              what="the LPV model (is it affine in the parameters?)")
    return lft


def check_lft(lft: ParameterLFT, reference: Callable[[dict], np.ndarray], samples: int = 20,
              seed: int = 0, rtol: float = EVALUATION_RTOL, what: str = "the reference") -> float:
    """Largest relative error of ``lft`` against ``reference`` at seeded random values in range.

    The error at one point is :math:`\\lVert F_u - G \\rVert_F / \\max(1, \\lVert G \\rVert_F)`;
    raises a ValueError when it exceeds ``rtol`` anywhere, else returns the maximum.
    """
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(samples):
        values = {q.name: rng.uniform(q.lower, q.upper) for q in lft.parameters}
        expected = np.asarray(reference(values), dtype=float)
        got = lft.evaluate(values)
        error = np.linalg.norm(got - expected) / max(1.0, np.linalg.norm(expected))
        if not error <= rtol:
            raise ValueError(
                f"the LFT does not reproduce {what} at {values}: relative error {error:.3g} "
                f"> {rtol:g}"
            )
        worst = max(worst, error)
    return worst


def normalize_channel(plant: GeneralizedPlant, parameters, repetitions,
                      parameter: tuple[str, str] = ("z_r", "w_r")) -> GeneralizedPlant:
    """A plant whose channel closes the **raw** :math:`w_r = \\operatorname{diag}(p_i I_{k_i})
    z_r`, rewritten on the normalized :math:`\\delta` with its ``scheduling`` attached.

    With :math:`\\Delta_{raw} = \\Delta_c + H \\Delta_\\delta`,
    :math:`\\Delta_c = \\operatorname{diag}(c_i I_{k_i})`, :math:`H = \\operatorname{diag}(h_i
    I_{k_i})`, and :math:`S` the plant seen as an LFT on its channel
    (:math:`S_{11} = D_{rr}` etc.), closing the center gives, with
    :math:`M = (I - S_{11} \\Delta_c)^{-1}`,

    .. math::

        S_{11}' = H M S_{11}, \\quad S_{12}' = H M S_{12}, \\quad
        S_{21}' = S_{21} (I + \\Delta_c M S_{11}), \\quad
        S_{22}' = S_{22} + S_{21} \\Delta_c M S_{12},

    i.e. the same plant for every :math:`p` in the range (signal order, sample time and
    state names kept).

    Parameters
    ----------
    plant : GeneralizedPlant
    parameters : sequence of SchedulingParameter or {name: (lower, upper)}
        The declared (raw) ranges, in the order of the channel's blocks.
    repetitions : sequence of int
        :math:`k_i` per parameter.
    parameter : (str, str)
        The channel's output :math:`z_r` and input :math:`w_r`.

    Raises
    ------
    ValueError
        Sizes that do not fit the channel, or :math:`I - D_{rr}\\Delta_c` singular (the
        raw loop is not well posed at the center of the range).
    """
    channel = ParameterChannel(parameters, repetitions, *parameter)
    plant.with_scheduling(channel)  # checks the channel's sizes against the plant
    n, system = plant.n_states, plant.system
    G = np.block([[system.A, system.B], [system.C, system.D]])
    rows_r = n + np.arange(system.n_outputs)[plant.output_slice(channel.output)]
    cols_r = n + np.arange(system.n_inputs)[plant.input_slice(channel.input)]
    rows_o = np.setdiff1d(np.arange(G.shape[0]), rows_r)
    cols_o = np.setdiff1d(np.arange(G.shape[1]), cols_r)
    S11, S12 = G[np.ix_(rows_r, cols_r)], G[np.ix_(rows_r, cols_o)]
    S21, S22 = G[np.ix_(rows_o, cols_r)], G[np.ix_(rows_o, cols_o)]
    centers = np.diag(np.repeat([q.center for q in channel.parameters], channel.repetitions))
    widths = np.diag(np.repeat([q.half_width for q in channel.parameters], channel.repetitions))
    loop = np.eye(channel.size) - S11 @ centers
    if _rank(loop, RANK_RTOL) < channel.size:
        raise ValueError(f"the raw parameter loop is not well posed at the center "
                         f"{channel.denormalize(np.zeros(channel.n_parameters))}: I - D_rr Δ_c "
                         "is singular")
    M11, M12 = np.linalg.solve(loop, S11), np.linalg.solve(loop, S12)
    G[np.ix_(rows_r, cols_r)], G[np.ix_(rows_r, cols_o)] = widths @ M11, widths @ M12
    G[np.ix_(rows_o, cols_r)] = S21 + S21 @ centers @ M11
    G[np.ix_(rows_o, cols_o)] = S22 + S21 @ centers @ M12
    rebuilt = StateSpace(G[:n, :n], G[:n, n:], G[n:, :n], G[n:, n:], system.dt)
    return GeneralizedPlant(rebuilt, plant.inputs, plant.outputs, plant.state_names, channel)

"""Continuous-time LTI systems in state-space form, evaluated in plain NumPy.

.. math::

    \\dot x = A x + B u, \\qquad y = C x + D u, \\qquad
    G(s) = C (sI - A)^{-1} B + D.

This module is the solver-independent ground on which every verification in
:mod:`hinfblocks.synthesis` stands: poles, frequency responses and the
stability verdict are computed from the matrices alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: A pole counts as stable when its real part is below ``-STABILITY_MARGIN``:
#: eigenvalues of the matrices we handle are accurate to about 1e-9 relative to
#: ``norm(A)`` (for norms up to ~1e3), so anything closer to the axis than this
#: is not a trustworthy "stable" verdict.
STABILITY_MARGIN = 1e-9


def as_matrix(value, name: str, shape: tuple[int | None, int | None] | None = None) -> np.ndarray:
    """Return ``value`` as a finite 2-D float array, or raise naming ``name``.

    ``shape`` entries that are ``None`` are not checked.
    """
    array = np.atleast_2d(np.asarray(value, dtype=float))
    if array.ndim != 2:
        raise ValueError(f"{name} must be a 2-D matrix; got an array with shape {array.shape}")
    if shape is not None:
        for axis, expected in enumerate(shape):
            if expected is not None and array.shape[axis] != expected:
                raise ValueError(
                    f"{name} must have shape {tuple('any' if s is None else s for s in shape)}; "
                    f"got {array.shape}"
                )
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite; got non-finite entries")
    return array


@dataclass(frozen=True)
class StateSpace:
    """A continuous-time LTI system :math:`G(s) = C (sI - A)^{-1} B + D`.

    A system with no states (a static gain) has ``A`` of shape ``(0, 0)``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def __post_init__(self):
        D = np.atleast_2d(np.asarray(self.D, dtype=float))
        n_out, n_in = D.shape
        A = np.asarray(self.A, dtype=float)
        A = np.atleast_2d(A) if A.size else np.zeros((0, 0))
        n = A.shape[0]
        object.__setattr__(self, "A", as_matrix(A, "A", (n, n)) if n else np.zeros((0, 0)))
        object.__setattr__(
            self, "B", as_matrix(self.B, "B", (n, n_in)) if n else np.zeros((0, n_in))
        )
        object.__setattr__(
            self, "C", as_matrix(self.C, "C", (n_out, n)) if n else np.zeros((n_out, 0))
        )
        object.__setattr__(self, "D", as_matrix(D, "D"))

    @classmethod
    def static(cls, gain) -> StateSpace:
        """A static gain ``y = gain @ u`` as a system with no states."""
        gain = np.atleast_2d(np.asarray(gain, dtype=float))
        p, m = gain.shape
        return cls(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((p, 0)), gain)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.D.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.D.shape[0]

    def poles(self) -> np.ndarray:
        """Eigenvalues of ``A``, sorted by real part (largest first)."""
        eig = np.linalg.eigvals(self.A) if self.n_states else np.zeros(0, complex)
        return eig[np.argsort(-eig.real)]

    def is_stable(self, margin: float = STABILITY_MARGIN) -> bool:
        """True when every pole has real part below ``-margin``."""
        return bool(np.all(self.poles().real < -margin))

    def spectral_abscissa(self) -> float:
        """The largest real part of a pole (``-inf`` for a static system)."""
        return float(self.poles().real.max()) if self.n_states else -np.inf

    def evaluate(self, s: complex) -> np.ndarray:
        """The transfer matrix :math:`G(s)` at one complex point."""
        if not self.n_states:
            return self.D.astype(complex)
        resolvent = np.linalg.solve(s * np.eye(self.n_states) - self.A, self.B)
        return self.C @ resolvent + self.D

    def frequency_response(self, omega) -> np.ndarray:
        """:math:`G(j\\omega)` for each angular frequency (rad/s); shape ``(len(omega), p, m)``.

        Computed through a Hessenberg-free eigen-decomposition when ``A`` is
        diagonalizable and well conditioned, else by one solve per frequency.
        """
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        if not self.n_states:
            return np.broadcast_to(self.D.astype(complex), (omega.size, *self.D.shape)).copy()
        eigvals, eigvecs = np.linalg.eig(self.A)
        if np.linalg.cond(eigvecs) < 1e6:
            left = self.C @ eigvecs
            right = np.linalg.solve(eigvecs, self.B)
            denom = 1.0 / (1j * omega[:, None] - eigvals[None, :])
            return np.einsum("pk,fk,km->fpm", left, denom, right) + self.D
        eye = np.eye(self.n_states)
        return np.array(
            [self.C @ np.linalg.solve(1j * w * eye - self.A, self.B) + self.D for w in omega]
        )

    def sigma_max(self, omega) -> np.ndarray:
        """Largest singular value of :math:`G(j\\omega)` on a frequency grid."""
        response = self.frequency_response(omega)
        if response.shape[1] == 1 or response.shape[2] == 1:
            return np.sqrt(np.sum(np.abs(response) ** 2, axis=(1, 2)))
        return np.linalg.svd(response, compute_uv=False)[:, 0]

    def select(self, outputs=None, inputs=None) -> StateSpace:
        """The subsystem from the given input indices to the given output indices."""
        outputs = slice(None) if outputs is None else outputs
        inputs = slice(None) if inputs is None else inputs
        return StateSpace(self.A, self.B[:, inputs], self.C[outputs, :], self.D[outputs][:, inputs])

    def similarity(self, T: np.ndarray) -> StateSpace:
        """The same input-output map in the coordinates ``x = T x_new``."""
        T_inv = np.linalg.inv(T)
        return StateSpace(T_inv @ self.A @ T, T_inv @ self.B, self.C @ T, self.D)


def series(first: StateSpace, second: StateSpace) -> StateSpace:
    """``second(s) @ first(s)``: the output of ``first`` drives ``second``."""
    if first.n_outputs != second.n_inputs:
        raise ValueError(
            f"series: first has {first.n_outputs} outputs but second has {second.n_inputs} inputs"
        )
    n1, n2 = first.n_states, second.n_states
    A = np.block([[first.A, np.zeros((n1, n2))], [second.B @ first.C, second.A]])
    B = np.vstack([first.B, second.B @ first.D])
    C = np.hstack([second.D @ first.C, second.C])
    return StateSpace(A, B, C, second.D @ first.D)


def transfer_function_to_state_space(numerator, denominator) -> StateSpace:
    """A SISO transfer function (coefficients, highest power first) in controllable form.

    Raises if the transfer function is improper or the denominator's leading
    coefficient is zero.
    """
    num = np.trim_zeros(np.atleast_1d(np.asarray(numerator, dtype=float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(denominator, dtype=float)), "f")
    if den.size == 0:
        raise ValueError("denominator must have a non-zero coefficient")
    if num.size > den.size:
        raise ValueError(
            f"transfer function must be proper: numerator degree {num.size - 1} > "
            f"denominator degree {den.size - 1}"
        )
    num, den = num / den[0], den / den[0]
    n = den.size - 1
    num = np.concatenate([np.zeros(den.size - num.size), num]) if num.size else np.zeros(den.size)
    d = num[0]
    if n == 0:
        return StateSpace.static([[d]])
    remainder = num[1:] - d * den[1:]
    A = np.zeros((n, n))
    A[0, :] = -den[1:]
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    C = remainder.reshape(1, n)
    return StateSpace(A, B, C, [[d]])


def balanced_coordinates(system: StateSpace) -> np.ndarray:
    """A state transformation ``T`` (``x = T x_bal``) that balances a stable minimal system.

    Balanced truncation's square-root method: the controllability and
    observability Gramians of the result are equal and diagonal. Used to make
    LMI variables well scaled (their sizes then follow the Hankel singular
    values instead of the raw coefficients of a companion form).
    """
    from scipy.linalg import cholesky, solve_continuous_lyapunov, svd

    if not system.is_stable():
        raise ValueError(
            "balanced_coordinates needs a stable system; "
            f"its spectral abscissa is {system.spectral_abscissa():.3g}"
        )
    Wc = solve_continuous_lyapunov(system.A, -system.B @ system.B.T)
    Wo = solve_continuous_lyapunov(system.A.T, -system.C.T @ system.C)
    Lc = cholesky((Wc + Wc.T) / 2, lower=True)
    Lo = cholesky((Wo + Wo.T) / 2, lower=True)
    U, hsv, Vt = svd(Lo.T @ Lc)
    return Lc @ Vt.T @ np.diag(hsv**-0.5)


def zoh_discretization(system: StateSpace, period: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization :math:`(A_d, B_d)` for a sample period in s.

    .. math::

        x[k+1] = A_d x[k] + B_d u[k], \\qquad
        \\begin{bmatrix} A_d & B_d \\\\ 0 & I \\end{bmatrix}
        = \\exp\\!\\left(\\begin{bmatrix} A & B \\\\ 0 & 0 \\end{bmatrix} T\\right),

    exact at the sample instants when :math:`u` is held constant over each
    period; :math:`C` and :math:`D` are unchanged.
    """
    from scipy.linalg import expm

    period = float(period)
    if not np.isfinite(period) or period <= 0:
        raise ValueError(f"period must be a positive number of seconds; got {period}")
    n, m = system.n_states, system.n_inputs
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n], augmented[:n, n:] = system.A, system.B
    exponential = expm(augmented * period)
    return exponential[:n, :n], exponential[:n, n:]

"""LTI systems in state-space form, continuous or discrete time, evaluated in plain NumPy.

.. math::

    \\dot x = A x + B u \\ (\\text{or } x_{k+1} = A x_k + B u_k), \\qquad y = C x + D u,
    \\qquad G(\\lambda) = C (\\lambda I - A)^{-1} B + D.

A system carries its sample time ``dt`` (as in python-control): ``None`` (or 0
on input) is continuous time, :math:`\\lambda = s = j\\omega`; a positive ``dt``
in s is discrete time, :math:`\\lambda = z = e^{j\\omega\\,dt}`. Poles, the
stability verdict (:func:`is_stable`, the one stability test of the package) and
frequency responses follow it.

This module is the solver-independent ground on which every verification in
:mod:`hinfblocks.synthesis` stands: poles, frequency responses and the
stability verdict are computed from the matrices alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..inputs import is_real_number

__all__ = [
    "STABILITY_MARGIN", "StateSpace", "as_matrix", "check_sample_time", "common_sample_time",
    "continuous_equivalent", "is_stable", "series", "transfer_function_to_state_space",
    "balanced_coordinates", "bilinear_equivalent", "real_array", "zoh_discretization",
]

#: A pole counts as stable when its real part is below ``-STABILITY_MARGIN``
#: (continuous time) or its modulus below ``1 - STABILITY_MARGIN`` (discrete
#: time): eigenvalues of the matrices we handle are accurate to about 1e-9
#: relative to ``norm(A)`` (for norms up to ~1e3), so anything closer to the
#: axis (the unit circle) than this is not a trustworthy "stable" verdict.
STABILITY_MARGIN = 1e-9

#: Above this condition number of its eigenvector matrix, ``A`` is treated as
#: not diagonalizable and a frequency response is computed by one linear solve
#: per frequency (the modal sum then loses more than ~1e-10 relative).
MODAL_CONDITION_LIMIT = 1e6

#: ``A + I`` counts as singular (a pole at z = -1, no bilinear equivalent)
#: above this condition number: its inverse would carry no correct digit.
BILINEAR_CONDITION_LIMIT = 1e12


def check_sample_time(dt) -> float | None:
    """``dt`` as ``None`` (continuous time: ``None`` or 0) or a positive float (s); else raise."""
    if dt is None or (not isinstance(dt, bool) and isinstance(dt, (int, float)) and dt == 0):
        return None
    if not is_real_number(dt):
        raise ValueError(f"dt must be None or 0 (continuous) or a sample time in s; got {dt!r}")
    value = float(dt)
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"dt must be None or 0 (continuous) or a positive finite sample time "
                         f"in s; got {dt!r}")
    return value


def common_sample_time(*dts: float | None) -> float | None:
    """The one sample time of systems that are combined; ``None`` for continuous ones.

    Raises when a continuous and a discrete system, or two discrete systems with
    different sample times, would be combined.
    """
    found = {dt for dt in dts if dt is not None}
    if len(found) > 1 or (found and None in dts):
        raise ValueError(f"systems of different domains cannot be combined: sample times {dts} "
                         "(None: continuous time)")
    return found.pop() if found else None


def continuous_equivalent(poles, dt: float | None = None) -> np.ndarray:
    """:math:`\\log(z)/dt` of discrete poles (rad/s, growth rates); continuous poles unchanged."""
    poles = np.asarray(poles, dtype=complex)
    if dt is None:
        return poles
    with np.errstate(divide="ignore"):
        return np.log(poles) / dt


def is_stable(poles_or_system, dt: float | None = None, margin: float = STABILITY_MARGIN) -> bool:
    """The stability test: every pole has Re < -margin, or (discrete) modulus < 1 - margin.

    Parameters
    ----------
    poles_or_system : StateSpace or array_like
        A system (its ``dt`` is used and ``dt`` must not be given) or its poles.
    dt : float or None
        Sample time of the poles in s (``None``: continuous time).
    margin : float
        Distance kept from the imaginary axis (1/s) or the unit circle (dimensionless).
    """
    if isinstance(poles_or_system, StateSpace):
        if dt is not None and check_sample_time(dt) != poles_or_system.dt:
            raise ValueError(f"dt = {dt} contradicts the system's sample time "
                             f"{poles_or_system.dt}")
        poles, dt = poles_or_system.poles(), poles_or_system.dt
    else:
        poles, dt = np.asarray(poles_or_system, dtype=complex).ravel(), check_sample_time(dt)
    if poles.size == 0:
        return True
    if dt is None:
        return bool(np.all(poles.real < -margin))
    return bool(np.all(np.abs(poles) < 1.0 - margin))


def real_array(value, name: str) -> np.ndarray:
    """``value`` as a float array, or a ``TypeError`` naming ``name`` and what came."""
    if value is None or isinstance(value, (str, bytes, dict, set)) or _foreign(value):
        raise TypeError(f"{name} must be a matrix of real numbers (array_like); got "
                        f"{_describe(value)}")
    try:
        array = np.asarray(value)
    except ValueError as error:  # a ragged nesting
        raise ValueError(f"{name} must be a rectangular matrix; got {value!r}") from error
    if array.dtype.kind in "biuf":
        return np.asarray(array, dtype=float)
    if array.dtype.kind == "O":  # e.g. a list of Python number objects
        try:
            return array.astype(float)
        except (TypeError, ValueError):
            pass
    raise TypeError(f"{name} must be a matrix of real numbers (array_like); got "
                    f"{_describe(value)} with {array.dtype} entries")


def _foreign(value) -> str | None:
    """The library and class of a python-control, SciPy or Drake system, else ``None``."""
    if isinstance(value, (np.ndarray, list, tuple, int, float)):
        return None
    from .interop import foreign_system_name

    return foreign_system_name(value)


def _describe(value) -> str:
    return _foreign(value) or type(value).__name__


def as_matrix(value, name: str, shape: tuple[int | None, int | None] | None = None) -> np.ndarray:
    """Return ``value`` as a finite 2-D float array, or raise naming ``name``.

    ``shape`` entries that are ``None`` are not checked. A value that is not an array of
    real numbers (``None``, a string, a system object, complex entries) is a ``TypeError``;
    a ragged nesting, a wrong shape or a non-finite entry a ``ValueError``.
    """
    array = np.atleast_2d(real_array(value, name))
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
    """An LTI system :math:`G(\\lambda) = C (\\lambda I - A)^{-1} B + D`, continuous or discrete.

    A system with no states (a static gain) has ``A`` of shape ``(0, 0)``. All four
    matrices are required (``B``, ``C``, ``D`` default to ``None`` only so that
    ``StateSpace(other_library_system)`` fails with a ``TypeError`` pointing to
    :meth:`from_system`); a system of python-control, SciPy or Drake comes in through
    :meth:`from_system` and goes out through :meth:`to_control`, :meth:`to_scipy` (and
    ``hinfblocks.blocks.to_drake``).

    Attributes
    ----------
    A, B, C, D : ndarray
    dt : float or None
        ``None`` (continuous time; 0 is accepted and stored as ``None``) or the
        sample time in s of a discrete-time system :math:`x_{k+1} = Ax_k + Bu_k`.

    Examples
    --------
    >>> g = StateSpace([[-1.0]], [[1.0]], [[1.0]], [[0.0]])
    >>> g.is_stable(), g.discrete
    (True, False)
    >>> StateSpace([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.01).is_stable()
    True
    """

    A: np.ndarray
    B: np.ndarray = None
    C: np.ndarray = None
    D: np.ndarray = None
    dt: float | None = None

    def __post_init__(self):
        self._check_arguments()
        D = np.atleast_2d(real_array(self.D, "D"))
        n_out, n_in = D.shape
        A = real_array(self.A, "A")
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
        object.__setattr__(self, "dt", check_sample_time(self.dt))

    def _check_arguments(self):
        """A system object of another library, or missing matrices: a ``TypeError`` that says
        what ``StateSpace`` takes."""
        foreign = _foreign(self.A)
        if foreign is not None:
            raise TypeError(f"StateSpace(A, B, C, D, dt) takes matrices; got a {foreign}: "
                            "convert it with StateSpace.from_system(system)")
        missing = [name for name in "ABCD" if getattr(self, name) is None]
        if missing:
            raise TypeError(f"StateSpace(A, B, C, D, dt) needs the four matrices; got no "
                            f"{', '.join(missing)} (a system of another library goes to "
                            "StateSpace.from_system)")

    @classmethod
    def from_system(cls, system) -> StateSpace:
        """A python-control, SciPy or Drake LTI system as a ``StateSpace`` (same ``dt``).

        See :func:`~hinfblocks.synthesis.systems.interop.state_space_from`.

        Examples
        --------
        >>> import control
        >>> g = StateSpace.from_system(control.tf([1.0], [1.0, 1.0]))
        >>> g.n_states, g.dt
        (1, None)
        """
        from .interop import state_space_from

        return state_space_from(system)

    def to_control(self):
        """This system as a python-control ``StateSpace`` (``dt = 0`` in continuous time)."""
        from .interop import to_control

        return to_control(self)

    def to_scipy(self):
        """This system as a SciPy ``StateSpace`` (``lti``, or ``dlti`` with this ``dt``)."""
        from .interop import to_scipy

        return to_scipy(self)

    @classmethod
    def static(cls, gain, dt: float | None = None) -> StateSpace:
        """A static gain ``y = gain @ u`` as a system with no states."""
        gain = np.atleast_2d(np.asarray(gain, dtype=float))
        p, m = gain.shape
        return cls(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((p, 0)), gain, dt)

    @property
    def n_states(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        """Number of inputs."""
        return self.D.shape[1]

    @property
    def n_outputs(self) -> int:
        """Number of outputs."""
        return self.D.shape[0]

    @property
    def discrete(self) -> bool:
        """True for a discrete-time system (``dt`` set)."""
        return self.dt is not None

    @property
    def nyquist(self) -> float:
        """:math:`\\pi/dt` in rad/s (``inf`` in continuous time)."""
        return np.pi / self.dt if self.discrete else np.inf

    def with_sample_time(self, dt: float | None) -> StateSpace:
        """The same matrices read in the domain of ``dt`` (``None``: continuous time)."""
        return StateSpace(self.A, self.B, self.C, self.D, dt)

    def poles(self) -> np.ndarray:
        """Eigenvalues of ``A``, sorted by real part (largest first), in either domain.

        (In discrete time the least stable pole is the one of largest modulus,
        not necessarily the first: use :func:`is_stable` or :meth:`spectral_abscissa`.)
        """
        eig = np.linalg.eigvals(self.A) if self.n_states else np.zeros(0, complex)
        return eig[np.argsort(-eig.real)]

    def is_stable(self, margin: float = STABILITY_MARGIN) -> bool:
        """:func:`is_stable` of this system's poles in its domain."""
        return is_stable(self.poles(), self.dt, margin)

    def spectral_abscissa(self) -> float:
        """The largest growth rate of a pole in 1/s (``-inf`` for a static system).

        :math:`\\max \\operatorname{Re} s` of the poles; in discrete time of their
        continuous equivalents :math:`\\log(z)/dt`.
        """
        if not self.n_states:
            return -np.inf
        return float(continuous_equivalent(self.poles(), self.dt).real.max())

    def point(self, omega) -> np.ndarray:
        """:math:`\\lambda` at ω (rad/s): :math:`j\\omega`, or :math:`e^{j\\omega\\,dt}`."""
        omega = np.asarray(omega, dtype=float)
        return np.exp(1j * omega * self.dt) if self.discrete else 1j * omega

    def evaluate(self, s: complex) -> np.ndarray:
        """The transfer matrix :math:`G(\\lambda)` at one complex point :math:`\\lambda`."""
        if not self.n_states:
            return self.D.astype(complex)
        resolvent = np.linalg.solve(s * np.eye(self.n_states) - self.A, self.B)
        return self.C @ resolvent + self.D

    def frequency_response(self, omega) -> np.ndarray:
        """:math:`G(j\\omega)` (or :math:`G(e^{j\\omega dt})`) for each ω in rad/s.

        Shape ``(len(omega), p, m)``. Computed through an eigen-decomposition
        when ``A`` is diagonalizable and well conditioned, else by one solve per
        frequency.
        """
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        if not self.n_states:
            return np.broadcast_to(self.D.astype(complex), (omega.size, *self.D.shape)).copy()
        points = self.point(omega)
        eigvals, eigvecs = np.linalg.eig(self.A)
        if np.linalg.cond(eigvecs) < MODAL_CONDITION_LIMIT:
            left = self.C @ eigvecs
            right = np.linalg.solve(eigvecs, self.B)
            denom = 1.0 / (points[:, None] - eigvals[None, :])
            return np.einsum("pk,fk,km->fpm", left, denom, right) + self.D
        eye = np.eye(self.n_states)
        return np.array([self.C @ np.linalg.solve(z * eye - self.A, self.B) + self.D
                         for z in points])

    def sigma_max(self, omega) -> np.ndarray:
        """Largest singular value of the frequency response on a grid of ω (rad/s)."""
        response = self.frequency_response(omega)
        if response.shape[1] == 1 or response.shape[2] == 1:
            return np.sqrt(np.sum(np.abs(response) ** 2, axis=(1, 2)))
        return np.linalg.svd(response, compute_uv=False)[:, 0]

    def select(self, outputs=None, inputs=None) -> StateSpace:
        """The subsystem from the given input indices to the given output indices."""
        outputs = slice(None) if outputs is None else outputs
        inputs = slice(None) if inputs is None else inputs
        return StateSpace(self.A, self.B[:, inputs], self.C[outputs, :],
                          self.D[outputs][:, inputs], self.dt)

    def similarity(self, T: np.ndarray) -> StateSpace:
        """The same input-output map in the coordinates ``x = T x_new``."""
        T_inv = np.linalg.inv(T)
        return StateSpace(T_inv @ self.A @ T, T_inv @ self.B, self.C @ T, self.D, self.dt)


def series(first: StateSpace, second: StateSpace) -> StateSpace:
    """``second(s) @ first(s)``: the output of ``first`` drives ``second``."""
    if first.n_outputs != second.n_inputs:
        raise ValueError(
            f"series: first has {first.n_outputs} outputs but second has {second.n_inputs} inputs"
        )
    dt = common_sample_time(*(g.dt for g in (first, second) if g.n_states))
    n1, n2 = first.n_states, second.n_states
    A = np.block([[first.A, np.zeros((n1, n2))], [second.B @ first.C, second.A]])
    B = np.vstack([first.B, second.B @ first.D])
    C = np.hstack([second.D @ first.C, second.C])
    return StateSpace(A, B, C, second.D @ first.D, dt)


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


def bilinear_equivalent(system: StateSpace) -> StateSpace:
    """The continuous system with the same frequency response as a discrete one, remapped.

    With :math:`z = (1 + s)/(1 - s)` the unit circle :math:`z = e^{j\\theta}`
    maps onto :math:`s = j\\tan(\\theta/2)`, so
    :math:`G_d(e^{j\\theta}) = G_c(j\\tan(\\theta/2))` for

    .. math::

        A_c = (A + I)^{-1}(A - I), \\quad B_c = \\sqrt{2}\\,(A + I)^{-1}B, \\quad
        C_c = \\sqrt{2}\\,C(A + I)^{-1}, \\quad D_c = D - C(A + I)^{-1}B.

    ``system`` is read as discrete whatever its ``dt`` (the result is continuous).
    Raises if :math:`-1` is an eigenvalue of ``A`` (then no such map exists).
    """
    A, B, C, D = system.A, system.B, system.C, system.D
    n = A.shape[0]
    shifted = A + np.eye(n)
    if np.linalg.cond(shifted) > BILINEAR_CONDITION_LIMIT:
        raise ValueError("the discrete system has an eigenvalue at z = -1; "
                         "its bilinear equivalent does not exist")
    inv_B = np.linalg.solve(shifted, B)
    inv_A = np.linalg.solve(shifted, A - np.eye(n))
    C_inv = np.linalg.solve(shifted.T, C.T).T
    return StateSpace(inv_A, np.sqrt(2.0) * inv_B, np.sqrt(2.0) * C_inv, D - C @ inv_B)


def balanced_coordinates(system: StateSpace) -> np.ndarray:
    """A state transformation ``T`` (``x = T x_bal``) that balances a stable minimal system.

    Balanced truncation's square-root method: the controllability and
    observability Gramians of the result are equal and diagonal (for a
    discrete-time system, those of its :func:`bilinear_equivalent`). Used to make LMI variables well
    scaled (their sizes then follow the Hankel singular values instead of the
    raw coefficients of a companion form).
    """
    from scipy.linalg import cholesky, solve_continuous_lyapunov, svd

    if not system.is_stable():
        raise ValueError(
            "balanced_coordinates needs a stable system; "
            f"its spectral abscissa is {system.spectral_abscissa():.3g}"
        )
    if system.discrete:
        # The bilinear map keeps both Gramians (with its sqrt(2) scaling) and commutes with
        # state transformations: a T balancing the equivalent balances the discrete system.
        return balanced_coordinates(bilinear_equivalent(system))
    Wc = solve_continuous_lyapunov(system.A, -system.B @ system.B.T)
    Wo = solve_continuous_lyapunov(system.A.T, -system.C.T @ system.C)
    Lc = cholesky((Wc + Wc.T) / 2, lower=True)
    Lo = cholesky((Wo + Wo.T) / 2, lower=True)
    U, hsv, Vt = svd(Lo.T @ Lc)
    return Lc @ Vt.T @ np.diag(hsv**-0.5)


def zoh_discretization(system: StateSpace, period: float) -> StateSpace:
    """Exact zero-order-hold discretization of a continuous system; the result has ``dt = period``.

    .. math::

        x[k+1] = A_d x[k] + B_d u[k], \\qquad
        \\begin{bmatrix} A_d & B_d \\\\ 0 & I \\end{bmatrix}
        = \\exp\\!\\left(\\begin{bmatrix} A & B \\\\ 0 & 0 \\end{bmatrix} T\\right),

    exact at the sample instants when :math:`u` is held constant over each
    period (s); :math:`C` and :math:`D` are unchanged.

    Examples
    --------
    >>> lag = StateSpace([[-1.0]], [[1.0]], [[1.0]], [[0.0]])
    >>> sampled = zoh_discretization(lag, 0.1)
    >>> sampled.dt, round(float(sampled.A[0, 0]), 6)
    (0.1, 0.904837)
    """
    from scipy.linalg import expm

    if system.discrete:
        raise ValueError(f"zoh_discretization needs a continuous system; this one has "
                         f"dt = {system.dt} s")
    period = float(period)
    if not np.isfinite(period) or period <= 0:
        raise ValueError(f"period must be a positive number of seconds; got {period}")
    n, m = system.n_states, system.n_inputs
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n], augmented[:n, n:] = system.A, system.B
    exponential = expm(augmented * period)
    return StateSpace(exponential[:n, :n], exponential[:n, n:], system.C, system.D, period)

"""Generalized plants for reference tracking with integral action, and the controllers they give.

The plant is an LPV model in LFT form, :math:`[A, B; C, D](p) = F_u(S, \\Delta(\\delta(p)))`
(a :class:`~hinfblocks.synthesis.lpv.lft.ParameterLFT` of its system matrix); ``tracked``
picks the outputs :math:`y_t = C_t x` that follow a reference. In deviation coordinates the
reference is the origin, the tracking error is :math:`e = -C_t x` and what makes it nonzero is
a disturbance at the plant input: on a robot arm, :math:`M(q)\\ddot q_d` of the reference and
the velocity terms the LPV model leaves out both enter as torques. The plant built here is

::

            ┌───────────────────────────┐
    z_r <───┤                           │<─── w_r = Δ(δ(p)) z_r
    z   <───┤ x' = A x + B u + B_d W_d d│<─── w = [d; n; n_s]  disturbance, noises
    y   <───┤   η' = e_m                │<─── u
            └───────────────────────────┘

.. math::

    e_m = -C_t x + W_n n, \\qquad y = \\begin{bmatrix} \\eta + W_s n_s \\\\ e_m \\end{bmatrix},
    \\qquad
    z = \\begin{bmatrix} W_i \\eta \\\\ W_e (-C_t x) \\\\ W_x x \\\\ z_u \\end{bmatrix},


with the measured error's integral :math:`\\eta` a state of the plant *and* a measurement:
that is what puts an exact integrator in the controller (a weight with a pole at
:math:`s = 0` on :math:`e` alone would be an undetectable mode no controller stabilizes).
The effort output is :math:`z_u = W_u(s)\\, u` with the roll-off weight

.. math::

    W_u(s) = \\rho\\,\\frac{s + \\omega_u}{\\varepsilon s + \\omega_u}, \\qquad
    \\varepsilon = 1 / \\text{roll-off ratio},

:math:`\\rho` at low frequency and :math:`\\rho/\\varepsilon` above
:math:`\\omega_u / \\varepsilon`, so the controller's gain falls off where the model is no longer
trusted (a constant :math:`\\rho` without a roll-off frequency). The controller designed on
this plant takes ``[η, e_m]``; :func:`with_integral_action` folds the integrator into it,
giving the controller from the error alone that a loop implements,

.. math::

    K_e(s) = K(s) \\begin{bmatrix} I / s \\\\ I \\end{bmatrix}.

The frozen-parameter closed loops of the two are the same system, so a norm bound verified on
this plant holds for the implemented controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import block_diag

from ..inputs import is_integer, is_real_number
from ..systems.lti import StateSpace
from ..systems.plant import GeneralizedPlant
from .lft import ParameterLFT
from .scheduled import ScheduledController

__all__ = ["TrackingWeights", "tracking_plant", "with_integral_action"]


def _positive_vector(value, name: str, size: int, allow_zero: bool = False) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    array = np.full(size, float(array)) if array.ndim == 0 else array.ravel()
    lowest_ok = (array >= 0) if allow_zero else (array > 0)
    if array.size != size or not np.all(np.isfinite(array)) or not np.all(lowest_ok):
        kind = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name} must be a {kind} number or {size} of them; got "
                         f"{np.asarray(value).tolist()}")
    return array


@dataclass(frozen=True, eq=False)
class TrackingWeights:
    """The weights of :func:`tracking_plant` (scalars apply to every channel).

    Attributes
    ----------
    integral : float or sequence
        :math:`W_i` on the error's integral :math:`\\eta` (1/(unit·s)): the low-frequency
        tracking demand.
    error : float or sequence
        :math:`W_e` on the error (1/unit).
    effort : float or sequence
        :math:`\\rho` of :math:`W_u` on each control input (1/unit of u).
    disturbance : float or sequence
        :math:`W_d`, the size of the disturbance per channel (units of u, or of the
        ``disturbance_input`` columns of :func:`tracking_plant`).
    noise : float or sequence
        :math:`W_n`, the sensor noise per tracked output (its unit); > 0 keeps the
        measurement channel regular.
    integral_noise : float or sequence
        :math:`W_s`, a fictitious noise on the integral's measurement (units of :math:`\\eta`),
        > 0: without it the measurement ``η`` is noise-free and the H∞ problem singular
        (:math:`D_{21}` rank-deficient), whose central LMI solution grows without bound.
        The implemented controller integrates exactly, i.e. runs the designed loop with
        :math:`n_s = 0`, which cannot raise the norm: the verified bound still holds.
    state : array, optional
        :math:`W_x`, rows weighting the state (e.g. the joint rates), shape ``(k, n)``.
    roll_off_frequency : float, optional
        :math:`\\omega_u` (rad/s) where :math:`W_u` starts to rise; ``None`` for a constant
        :math:`W_u = \\rho`.
    roll_off_ratio : float
        High- over low-frequency gain of :math:`W_u` (> 1), used with ``roll_off_frequency``.
    """

    integral: object = 1.0
    error: object = 1.0
    effort: object = 1.0
    disturbance: object = 1.0
    noise: object = 1e-2
    integral_noise: object = 1e-3
    state: object = None
    roll_off_frequency: float | None = None
    roll_off_ratio: float = 10.0

    def __post_init__(self):
        for name in ("integral", "error", "effort", "disturbance", "noise", "integral_noise"):
            value = np.asarray(getattr(self, name), dtype=object)
            if not all(is_real_number(v) for v in value.ravel()) or value.size == 0:
                raise TypeError(f"the {name} weight must be a number or a sequence of numbers; "
                                f"got {getattr(self, name)!r}")
        frequency = self.roll_off_frequency
        if frequency is not None and not is_real_number(frequency):
            raise TypeError(f"roll_off_frequency must be a number (rad/s) or None; got "
                            f"{frequency!r}")
        if frequency is not None and not (np.isfinite(frequency) and frequency > 0):
            raise ValueError(f"roll_off_frequency must be a positive frequency in rad/s or "
                             f"None; got {frequency}")
        if not is_real_number(self.roll_off_ratio):
            raise TypeError(f"roll_off_ratio must be a number; got {self.roll_off_ratio!r}")
        if not (np.isfinite(self.roll_off_ratio) and self.roll_off_ratio > 1):
            raise ValueError(f"roll_off_ratio must be > 1; got {self.roll_off_ratio}")


def _effort_weight(weights: TrackingWeights, n_u: int) -> StateSpace:
    """:math:`W_u(s) = \\rho (s + \\omega_u) / (\\varepsilon s + \\omega_u)` per input, as
    ``A = -\\omega_u/\\varepsilon``, ``B = 1``, ``C = \\rho (1 - 1/\\varepsilon)\\omega_u/
    \\varepsilon``, ``D = \\rho / \\varepsilon`` (no state for a constant weight)."""
    rho = _positive_vector(weights.effort, "the effort weight", n_u)
    if weights.roll_off_frequency is None:
        return StateSpace(np.zeros((0, 0)), np.zeros((0, n_u)), np.zeros((n_u, 0)), np.diag(rho))
    eps = 1.0 / weights.roll_off_ratio
    pole = weights.roll_off_frequency / eps
    return StateSpace(-pole * np.eye(n_u), np.eye(n_u), np.diag(rho * (1 - 1 / eps) * pole),
                      np.diag(rho / eps))


def _tracked_rows(tracked, n_outputs: int) -> np.ndarray:
    entries = np.asarray(tracked, dtype=object).ravel()
    if not all(is_integer(v) for v in entries):
        raise TypeError(f"tracked must be integer indices of the model's outputs; got "
                        f"{np.asarray(tracked).tolist()}")
    rows = entries.astype(int)
    if rows.size == 0 or len(set(rows.tolist())) != rows.size or not np.all(
            (rows >= 0) & (rows < n_outputs)):
        raise ValueError(f"tracked must be distinct indices of the model's {n_outputs} outputs; "
                         f"got {np.asarray(tracked).tolist()}")
    return rows


def _state_weight(weights: TrackingWeights, n: int) -> np.ndarray:
    if weights.state is None:
        return np.zeros((0, n))
    matrix = np.atleast_2d(np.asarray(weights.state, dtype=float))
    if matrix.shape[1] != n or not np.all(np.isfinite(matrix)):
        raise ValueError(f"the state weight must be finite with {n} columns (one per state); "
                         f"got shape {matrix.shape}")
    return matrix


def _check_state_count(n_states, lft: ParameterLFT) -> None:
    """``0 < n_states`` and rows and columns left for the outputs and inputs."""
    if not is_integer(n_states):
        raise TypeError(f"n_states must be an integer; got {n_states!r}")
    rows, columns = lft.S22.shape
    if not 0 < n_states < min(rows, columns):
        raise ValueError(f"n_states must leave outputs and inputs in the LFT's [A, B; C, D] of "
                         f"shape {lft.S22.shape}: 0 < n_states < {min(rows, columns)}; got "
                         f"{n_states}")


def _disturbance_path(blocks: dict, disturbance_input, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(B_d, D_rd)``: the disturbance's columns in the state equation and the parameter
    channel (those of u by default)."""
    if disturbance_input is None:
        return blocks["B"], blocks["D_ru"]
    B_d = np.atleast_2d(np.asarray(disturbance_input, dtype=float))
    if B_d.shape[0] != n or not np.all(np.isfinite(B_d)):
        raise ValueError(f"disturbance_input must be finite with {n} rows (one per state); "
                         f"got shape {B_d.shape}")
    return B_d, np.zeros((blocks["D_ru"].shape[0], B_d.shape[1]))


def tracking_plant(lft: ParameterLFT, n_states: int, tracked, weights: TrackingWeights,
                   state_names=None, disturbance_input=None) -> GeneralizedPlant:
    """The tracking generalized plant of the module docstring for an LPV model in LFT form.

    Parameters
    ----------
    lft : ParameterLFT
        The LFT of the model's system matrix :math:`[A, B; C, D]` with ``n_states`` states
        (e.g. :func:`~hinfblocks.synthesis.lpv.lft.lpv_to_lft` of a Jacobian LPV); its outputs
        must not depend on u (:math:`D = 0` and no parameter path from u to them).
    n_states : int
        Rows of :math:`A`.
    tracked : sequence of int
        The model outputs that follow a reference (:math:`C_t` selects them).
    weights : TrackingWeights
    state_names : sequence of str, optional
        Names of the model's states (the integrals and the roll-off states are appended).
    disturbance_input : array, optional
        :math:`B_d` (``n_states × n_d``): the disturbance enters as :math:`\\dot x = \\dots +
        B_d W_d d`, past the parameter channel (e.g. an acceleration on a mechanical
        system's rate rows). Default: at the plant input, :math:`B(p)(u + W_d d)`, through the
        parameter channel as u is.

    Returns
    -------
    GeneralizedPlant
        Inputs ``[("w_r", k), ("w", n_d + 2m), ("u", n_u)]`` (``w = [d; n; n_s]``), outputs
        ``[("z_r", k), ("z", ...), ("y", 2m)]`` (``y = [η; e_m]``), ``m`` tracked outputs,
        the LFT's scheduling channel with its declared ranges.

    Examples
    --------
    A mass :math:`\\ddot q = u / m`, :math:`m \\in [1, 2]` kg (the LFT of :math:`1/m` in the
    parameter :math:`\\mu = 1/m \\in [0.5, 1]`), tracking its position:

    >>> from hinfblocks.synthesis.lpv import affine_lft, lft_synthesis
    >>> lft = affine_lft([[0, 1, 0], [0, 0, 0], [1, 0, 0], [0, 1, 0]],
    ...                  {"mu": [[0, 0, 0], [0, 0, 1], [0, 0, 0], [0, 0, 0]]},
    ...                  {"mu": (0.5, 1.0)})
    >>> plant = tracking_plant(lft, 2, tracked=[0], weights=TrackingWeights(integral=1.0))
    >>> plant.outputs[-1], plant.n_states
    (('y', 2), 3)
    >>> design = lft_synthesis(plant, backoff=1.1)
    >>> controller = with_integral_action(design.controller, 1)
    >>> controller.n_y, controller.n_states == design.controller.n_states + 1
    (1, True)
    """
    if not isinstance(lft, ParameterLFT):
        raise TypeError(f"lft must be a ParameterLFT; got {type(lft).__name__}")
    if not isinstance(weights, TrackingWeights):
        raise TypeError(f"weights must be a TrackingWeights; got {type(weights).__name__}")
    _check_state_count(n_states, lft)
    b = lft.state_space_blocks(n_states)
    n, n_u = n_states, b["B"].shape[1]
    rows = _tracked_rows(tracked, b["C"].shape[0])
    if np.any(b["D"][rows]) or np.any(b["D_yr"][rows]):
        raise ValueError("the tracked outputs must not depend on u or on the parameter channel "
                         "(D = 0, D_yr = 0 on those rows)")
    m, k = rows.size, lft.delta_size
    C_t = b["C"][rows]
    W_i = np.diag(_positive_vector(weights.integral, "the integral weight", m))
    W_e = np.diag(_positive_vector(weights.error, "the error weight", m, allow_zero=True))
    W_n = np.diag(_positive_vector(weights.noise, "the noise weight", m))
    W_x = _state_weight(weights, n)
    W_u = _effort_weight(weights, n_u)
    n_w = W_u.n_states
    A = block_diag(b["A"], np.zeros((m, m)), W_u.A)
    A[n:n + m, :n] = -C_t
    B_u = np.vstack([b["B"], np.zeros((m, n_u)), W_u.B])
    B_d, D_rd = _disturbance_path(b, disturbance_input, n)
    W_d = np.diag(_positive_vector(weights.disturbance, "the disturbance weight", B_d.shape[1]))
    n_d = W_d.shape[0]
    B_w = np.hstack([np.vstack([B_d @ W_d, np.zeros((m + n_w, n_d))]),
                     np.vstack([np.zeros((n, m)), W_n, np.zeros((n_w, m))]),
                     np.zeros((n + m + n_w, m))])
    B_r = np.vstack([b["B_r"], np.zeros((m + n_w, k))])
    C_r = np.hstack([b["C_r"], np.zeros((k, m + n_w))])
    C_z = np.vstack([np.hstack([np.zeros((m, n)), W_i, np.zeros((m, n_w))]),
                     np.hstack([-W_e @ C_t, np.zeros((m, m + n_w))]),
                     np.hstack([W_x, np.zeros((W_x.shape[0], m + n_w))]),
                     np.hstack([np.zeros((n_u, n + m)), W_u.C])])
    D_zu = np.vstack([np.zeros((2 * m + W_x.shape[0], n_u)), W_u.D])
    C_y = np.vstack([np.hstack([np.zeros((m, n)), np.eye(m), np.zeros((m, n_w))]),
                     np.hstack([-C_t, np.zeros((m, m + n_w))])])
    W_s = np.diag(_positive_vector(weights.integral_noise, "the integral noise weight", m))
    D_yw = np.vstack([np.hstack([np.zeros((m, n_d + m)), W_s]),
                      np.hstack([np.zeros((m, n_d)), W_n, np.zeros((m, m))])])
    names = None if state_names is None else (
        *state_names, *[f"integral_{i}" for i in range(m)], *[f"roll_off_{i}" for i in range(n_w)])
    return GeneralizedPlant.from_blocks(
        A, B={"w_r": B_r, "w": B_w, "u": B_u}, C={"z_r": C_r, "z": C_z, "y": C_y},
        D={("z_r", "w_r"): b["D_rr"], ("z_r", "u"): b["D_ru"],
           ("z_r", "w"): np.hstack([D_rd @ W_d, np.zeros((k, 2 * m))]), ("z", "u"): D_zu,
           ("y", "w"): D_yw},
        inputs=[("w_r", k), ("w", n_d + 2 * m), ("u", n_u)],
        outputs=[("z_r", k), ("z", C_z.shape[0]), ("y", 2 * m)],
        state_names=names, scheduling=lft.channel("z_r", "w_r"))


def with_integral_action(controller, n_integrated: int):
    """The controller from the error alone, :math:`K_e = K\\,[I/s;\\ I]`, with the integrator
    :math:`\\dot\\eta = e` appended to its state.

    Parameters
    ----------
    controller : ScheduledController or StateSpace
        Designed on :func:`tracking_plant`: measurement ``[η, e]`` (``2 n_integrated``
        signals), scheduling channel (if any) after them.
    n_integrated : int
        Number of tracked outputs.

    Returns
    -------
    ScheduledController or StateSpace
        The same kind, measurement ``e``; state ``[x_K, η]``.
    """
    if not is_integer(n_integrated):
        raise TypeError(f"n_integrated must be an integer; got {n_integrated!r}")
    m = int(n_integrated)
    if isinstance(controller, ScheduledController):
        n_y, n_u, k = controller.n_y, controller.n_u, controller.n_r
        AK, BK, CK, DK = controller.AK, controller.BK, controller.CK, controller.DK
    elif isinstance(controller, StateSpace):
        n_y, n_u, k = controller.n_inputs, controller.n_outputs, 0
        AK, BK, CK, DK = controller.A, controller.B, controller.C, controller.D
    else:
        raise TypeError(f"controller must be a ScheduledController or a StateSpace; got "
                        f"{type(controller).__name__}")
    if m < 1 or n_y != 2 * m:
        raise ValueError(f"a controller designed on a tracking plant with {m} tracked outputs "
                         f"measures 2·{m} signals [η, e]; this one measures {n_y}")
    n = AK.shape[0]
    A = np.block([[AK, BK[:, :m]], [np.zeros((m, n + m))]])
    B = np.block([[BK[:, m:2 * m], BK[:, 2 * m:]], [np.eye(m), np.zeros((m, k))]])
    C = np.hstack([CK, DK[:, :m]])
    D = DK[:, m:]
    if isinstance(controller, StateSpace):
        return StateSpace(A, B, C, D)
    return ScheduledController(A, B, C, D, m, n_u, controller.scheduling)

"""The arm loop of Yu & Chen (2002), section 4, integrated with SciPy: a Drake-independent
reference, with a switch for the velocity terms that the LPV model leaves out.

.. math::

    M(r)\\,\\ddot\\theta + \\kappa\\, h(\\theta, \\dot\\theta) = \\tau, \\qquad
    \\tau = F_l(K, r)\\,(\\theta_d - \\theta), \\qquad r = \\cos(\\theta_2 - \\theta_1),

eq. (1) with :math:`\\kappa = 1`; :math:`\\kappa = 0` drops the Coriolis/centrifugal
terms :math:`h = [-b\\dot\\theta_2^2 \\sin(\\theta_2-\\theta_1);\\ b\\dot\\theta_1^2
\\sin(\\theta_2-\\theta_1)]`, which the LPV model of eq. (4) does not contain
(it keeps :math:`M(r)` exactly). The controller is a
:class:`~hinfblocks.synthesis.lpv.scheduled.ScheduledController` frozen at the
current r (eq. 10) or an LTI :class:`~hinfblocks.synthesis.systems.lti.StateSpace`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ...lpv.scheduled import ScheduledController
from .model import ArmParameters, arm_dynamics, scheduling_parameter

__all__ = ["JUMP_GAP", "LoopTrajectory", "simulate_loop"]

#: Each piece between reference jumps is integrated up to this short of the
#: jump (s), so no Runge–Kutta stage samples the reference's next level; the
#: state moves by about 1e-9 rad over the gap.
JUMP_GAP = 1e-9


@dataclass(frozen=True)
class LoopTrajectory:
    """Samples of :func:`simulate_loop`.

    Attributes
    ----------
    time : ndarray, shape (N,)
        s.
    arm_state : ndarray, shape (N, 4)
        :math:`(\\theta_1, \\theta_2, \\dot\\theta_1, \\dot\\theta_2)`, rad and rad/s.
    reference : ndarray, shape (N, 2)
        :math:`\\theta_d`, rad.
    """

    time: np.ndarray
    arm_state: np.ndarray
    reference: np.ndarray

    @property
    def error(self) -> np.ndarray:
        """:math:`\\theta_d - \\theta`, rad, shape (N, 2)."""
        return self.reference - self.arm_state[:, :2]

    def rms_error(self) -> np.ndarray:
        """Time-weighted (trapezoidal) RMS of each joint's error, rad."""
        span = self.time[-1] - self.time[0]
        return np.sqrt(np.trapezoid(self.error**2, self.time, axis=0) / span)


def _loop_rhs(controller, references: Callable[[float], np.ndarray], params: ArmParameters,
              velocity_terms: bool):
    """The right-hand side of the loop, state ``[θ, θ̇, x_K]``."""
    scheduled = isinstance(controller, ScheduledController)

    def rhs(t, state):
        x, xk = state[:4], state[4:]
        y = np.asarray(references(t), dtype=float) - x[:2]
        K = controller.frozen(scheduling_parameter(x[0], x[1])) if scheduled else controller
        u = K.C @ xk + K.D @ y
        arm = x if velocity_terms else np.concatenate([x[:2], np.zeros(2)])
        accelerations = arm_dynamics(arm, u, params)[2:]
        return np.concatenate([x[2:], accelerations, K.A @ xk + K.B @ y])

    return rhs


def _piece_samples(t_eval, start: float, end: float, stop: float, duration: float):
    """The output instants of ``t_eval`` integrated on the piece ``[start, stop]`` (or ``None``)."""
    if t_eval is None:
        return None
    t_eval = np.asarray(t_eval, dtype=float)
    return t_eval[(t_eval >= start) & ((t_eval < end) | (end == duration)) & (t_eval <= stop)]


def simulate_loop(controller, references: Callable[[float], np.ndarray], switch_times,
                  duration: float, initial_state, params: ArmParameters | None = None,
                  velocity_terms: bool = True, t_eval=None, rtol: float = 1e-8,
                  atol: float = 1e-10) -> LoopTrajectory:
    """Integrate the loop of the module docstring with ``solve_ivp`` (RK45).

    Parameters
    ----------
    controller : ScheduledController or StateSpace
        From ``y = θ_d − θ`` to the torques; its state starts at zero.
    references : callable
        ``t -> θ_d(t)`` (2 values, rad); may jump only at ``switch_times``.
    switch_times : sequence of float
        Instants (s) of the reference's jumps; the integration restarts there.
    duration : float
        s.
    initial_state : 4 floats
        :math:`(\\theta, \\dot\\theta)` at t = 0.
    params : ArmParameters, optional
    velocity_terms : bool
        Keep :math:`h` (eq. 1) or drop it (the LPV model's dynamics).
    t_eval : array, optional
        Output instants (default: the solver's steps).
    rtol, atol : float
        ``solve_ivp`` tolerances.
    """
    params = ArmParameters() if params is None else params
    rhs = _loop_rhs(controller, references, params, velocity_terms)
    state = np.concatenate([np.asarray(initial_state, dtype=float), np.zeros(controller.n_states)])
    edges = [0.0, *[float(t) for t in switch_times], float(duration)]
    times, states = [], []
    for start, end in zip(edges[:-1], edges[1:], strict=True):
        stop = end - JUMP_GAP if end < duration else end
        inside = _piece_samples(t_eval, start, end, stop, duration)
        solution = solve_ivp(rhs, (start, stop), state, t_eval=None if inside is None
                             else np.union1d(inside, [stop]), rtol=rtol, atol=atol)
        if solution.status != 0:
            raise RuntimeError(f"solve_ivp failed on [{start}, {stop}] s: {solution.message}")
        keep = slice(None) if inside is None else np.isin(solution.t, inside)
        times.append(solution.t[keep])
        states.append(solution.y.T[keep])
        state = solution.y[:, -1]
    t = np.concatenate(times)
    x = np.vstack(states)
    reference = np.array([references(ti) for ti in t]).reshape(len(t), 2)
    return LoopTrajectory(t, x[:, :4], reference)

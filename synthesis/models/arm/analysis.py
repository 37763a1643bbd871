"""What the arm's LPV model leaves out, measured: the model error of each choice of scheduling
variables, the velocity terms h of eq. (1) on a manoeuvre, and the loops' sensitivity to an
unmodelled torque.

The LPV model of eq. (4) keeps :math:`M(r)` but drops
:math:`h = [-b\\dot\\theta_2^2 \\sin(\\theta_2-\\theta_1);\\ b\\dot\\theta_1^2
\\sin(\\theta_2-\\theta_1)]` (:func:`~hinfblocks.synthesis.models.arm.model.bias_terms`).
:func:`velocity_term_study` integrates the loop with and without h
(:func:`~hinfblocks.synthesis.models.arm.simulation.simulate_loop`) and splits the joint-1
error into the part h causes and the rest; :func:`torque_sensitivity` is the frozen
loop's response :math:`|\\theta_1/d_1|(j\\omega)` to a torque :math:`d_1` added to
:math:`\\tau_1`, closed by :func:`~hinfblocks.synthesis.systems.plant.lft_lower`.

A manoeuvre here is any object with ``joint1(t)``, ``joint2(t)`` (rad),
``switch_times()``, ``duration`` (s) and ``initial_state`` (as
:class:`hinfblocks.diagrams.arm_loop.ArmManoeuvre`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ...inputs import is_integer, is_real_number
from ...lpv.quasi_lpv import (
    OperatingBox,
    SchedulingVariable,
    jacobian_lpv_error,
    quasi_lpv_factorization,
)
from ...lpv.scheduled import ScheduledController
from ...systems.plant import GeneralizedPlant, lft_lower, lft_upper
from .model import ArmParameters, bias_terms, scheduling_parameter
from .simulation import simulate_loop

__all__ = [
    "R_SPLIT",
    "SENSITIVITY_OMEGAS",
    "STUDY_ATOL",
    "STUDY_RTOL",
    "VELOCITY_SAMPLES",
    "reference_r_range",
    "gravity_through_scheduling",
    "scheduling_choice_errors",
    "torque_sensitivity",
    "velocity_term_study",
]

#: Samples of the SciPy runs of the velocity-term study (5 ms apart over 16 s).
VELOCITY_SAMPLES = 3201

#: ``solve_ivp`` tolerances of the study: tight enough that the difference of the runs
#: with and without h (the error h causes, ~0.1 rad) is not integration noise.
STUDY_RTOL, STUDY_ATOL = 1e-8, 1e-10

#: Frequencies (rad/s) of the torque-sensitivity comparison: DC, and the band of
#: h₁ = -b θ̇₂² sin(θ2 − θ1) on the sweep (θ̇₂ varies at 2π/16 and 2π/8 rad/s).
SENSITIVITY_OMEGAS = (0.0, 0.5)

#: |r| splitting the sweep into the part near r = 0 (where |sin(θ2 − θ1)| and so h₁ are
#: largest) and the rest; the study's keys ``..._below_half_..``/``..._above_half_..`` name it.
R_SPLIT = 0.5

#: Samples of the reference over the manoeuvre for :func:`reference_r_range`.
REFERENCE_SAMPLES = 4001


def reference_r_range(manoeuvre, samples: int = REFERENCE_SAMPLES) -> list[float]:
    """``[min, max]`` of :math:`r = \\cos(\\theta_{2d} - \\theta_{1d})` along the references."""
    t = np.linspace(0, manoeuvre.duration, samples)
    r = scheduling_parameter(manoeuvre.joint1(t), manoeuvre.joint2(t))
    return [float(r.min()), float(r.max())]


def _with_torque_disturbance(plant: GeneralizedPlant) -> GeneralizedPlant:
    """``plant`` with an input ``d`` (N·m) added to :math:`\\tau_1` and an output
    ``theta1`` (rad, the first state) besides ``y`` and ``u``."""
    n, u = plant.n_states, plant.input_slice("u")
    torque1 = slice(u.start, u.start + 1)
    B = plant.system.B
    return GeneralizedPlant.from_blocks(
        plant.A, B={"d": B[:, torque1], "u": plant.B("u")},
        C={"theta1": np.eye(1, n), "y": plant.C("y")},
        D={("y", "d"): plant.system.D[plant.output_slice("y"), torque1],
           ("y", "u"): plant.D("y", "u")},
        inputs=[("d", 1), ("u", plant.size("u"))], outputs=[("theta1", 1), ("y", plant.size("y"))])


def torque_sensitivity(plant: GeneralizedPlant, controller, r: float, omegas) -> list[float]:
    """:math:`|\\theta_1 / d_1|(j\\omega)` (rad per N·m) of the loop frozen at ``r``, for a
    torque disturbance :math:`d_1` added to :math:`\\tau_1` (an unmodelled torque such as h₁).

    ``controller`` is a :class:`ScheduledController` (frozen at ``r``) or an LTI
    :class:`~hinfblocks.synthesis.systems.lti.StateSpace`.
    """
    frozen = lft_upper(plant, plant.scheduling.delta({"r": r}))
    K = controller.frozen(r) if isinstance(controller, ScheduledController) else controller
    loop = lft_lower(_with_torque_disturbance(frozen), K).subsystem(["theta1"], ["d"])
    return [float(abs(loop.evaluate(1j * w)[0, 0])) for w in omegas]


def _rms(signal: np.ndarray, t: np.ndarray) -> float:
    """Time-weighted (trapezoidal) RMS over ``t``."""
    return float(np.sqrt(np.trapezoid(signal**2, t) / t[-1]))


def _h1_statistics(t: np.ndarray, arm_state: np.ndarray, params: ArmParameters) -> dict:
    """Size of h₁ along a trajectory: RMS, peak (time, r) and RMS either side of :data:`R_SPLIT`."""
    h1 = bias_terms(arm_state.T, params)[0]
    r = scheduling_parameter(arm_state[:, 0], arm_state[:, 1])
    peak = int(np.argmax(np.abs(h1)))
    near_zero = np.abs(r) < R_SPLIT
    return {
        "h1_rms_Nm": _rms(h1, t),
        "h1_max_Nm": float(np.abs(h1).max()),
        "h1_peak_time_s": float(t[peak]),
        "h1_peak_r": float(r[peak]),
        "h1_rms_over_r_abs_below_half_Nm": float(np.sqrt(np.mean(h1[near_zero] ** 2))),
        "h1_rms_over_r_abs_above_half_Nm": float(np.sqrt(np.mean(h1[~near_zero] ** 2))),
    }


def velocity_term_study(plant: GeneralizedPlant, controller, manoeuvre,
                        params: ArmParameters | None = None,
                        samples: int = VELOCITY_SAMPLES) -> dict:
    """Joint errors of ``controller`` on ``manoeuvre`` with and without the velocity terms h.

    Returns
    -------
    dict
        ``rms_scipy`` and ``rms_without_velocity_terms`` (per joint, rad);
        ``joint1_rms_error_caused_by_h`` (RMS of the difference of the two runs' joint-1
        errors, rad) and ``joint1_cross_term_rad2`` (:math:`\\frac{2}{T}\\int e_0 e_h\\,dt`,
        its cross term with the error without h); the :func:`_h1_statistics` of the run with
        h; ``torque_sensitivity_r0`` (:func:`torque_sensitivity` at r = 0, where
        :math:`|\\sin(\\theta_2 - \\theta_1)| = 1`, keyed by ``"<ω> rad/s"``).
    """
    params = ArmParameters() if params is None else params
    t = np.linspace(0.0, manoeuvre.duration, samples)
    args = (lambda ti: [manoeuvre.joint1(ti), manoeuvre.joint2(ti)], manoeuvre.switch_times(),
            manoeuvre.duration, manoeuvre.initial_state, params)
    full = simulate_loop(controller, *args, t_eval=t, rtol=STUDY_RTOL, atol=STUDY_ATOL)
    plain = simulate_loop(controller, *args, velocity_terms=False, t_eval=t, rtol=STUDY_RTOL,
                          atol=STUDY_ATOL)
    own, caused = plain.error[:, 0], full.error[:, 0] - plain.error[:, 0]
    sensitivity = torque_sensitivity(plant, controller, 0.0, SENSITIVITY_OMEGAS)
    return {
        "rms_scipy": full.rms_error().tolist(),
        "rms_without_velocity_terms": plain.rms_error().tolist(),
        "joint1_rms_error_caused_by_h": _rms(caused, t),
        "joint1_cross_term_rad2": float(2 * np.trapezoid(own * caused, t) / t[-1]),
        **_h1_statistics(t, full.arm_state, params),
        "torque_sensitivity_r0": {f"{w:g} rad/s": value
                                  for w, value in zip(SENSITIVITY_OMEGAS, sensitivity,
                                                      strict=True)},
    }


def _check_box(velocity, torque, samples) -> None:
    for name, value in (("velocity", velocity), ("torque", torque)):
        if not is_real_number(value):
            raise TypeError(f"{name} must be a number; got {value!r}")
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive bound (rad/s, N·m); got {value}")
    if not is_integer(samples) or samples < 1:
        raise ValueError(f"samples must be a positive integer; got {samples!r}")


def _arm_variables(coordinates: str, velocity: float):
    """r = cos φ and s_i = sin φ·ẋ_i, φ the elbow's relative angle in ``coordinates``."""
    if not isinstance(coordinates, str):
        raise TypeError(f"coordinates must be a str, 'absolute' or 'joint'; got {coordinates!r}")
    if coordinates not in ("absolute", "joint"):
        raise ValueError(f"coordinates must be 'absolute' or 'joint'; got {coordinates!r}")

    def angle(x):
        return x[1] - x[0] if coordinates == "absolute" else x[1]

    r = SchedulingVariable("r", lambda x: ca.cos(angle(x)), -1.0, 1.0)
    s = [SchedulingVariable(f"s{i + 1}", lambda x, i=i: ca.sin(angle(x)) * x[2 + i],
                            -velocity, velocity) for i in range(2)]
    return r, s


def _arm_box(velocity: float, torque: float) -> OperatingBox:
    return OperatingBox([(-np.pi, np.pi)] * 2 + [(-velocity, velocity)] * 2,
                        [(-torque, torque)] * 2)


def gravity_through_scheduling(model, holding_torque, velocity: float = 2.0,
                               torque: float = 50.0, samples: int = 400, seed: int = 0) -> dict:
    """A vertical arm's full dynamics, gravity included, as a quasi-LPV model in declared
    variables, and the gravity feed-forward it gives against the plant's own.

    In joint coordinates the variables are :math:`r = \\cos q_2`, :math:`s_i = \\sin q_2\\,
    \\dot q_i` and the gravity terms :math:`g_1 = \\cos q_1`, :math:`g_{12} = \\cos(q_1 + q_2)`;
    gravity enters as the offset :math:`c(\\rho) = c_0 + \\sum_i \\rho_i c_i` of
    :math:`E(\\rho)\\dot x = A(\\rho)x + B(\\rho)u + c(\\rho)`. At rest the torque that holds the
    arm is :math:`u = -B(\\rho)^{+}c(\\rho)` (the kinematic rows of ``c`` are zero), which is
    compared with ``holding_torque(q)`` at the validation samples.

    Parameters
    ----------
    model : SymbolicModel
        :math:`x = [q; \\dot q]`, :math:`u` the joint torques, gravity included.
    holding_torque : callable
        ``q -> τ`` (N·m), e.g. :func:`hinfblocks.diagrams.urdf_arm.gravity_compensation_torque`.
    velocity, torque, samples, seed
        The sampled box and validation set, as in :func:`scheduling_choice_errors`.

    Returns
    -------
    dict
        ``error`` (the factorization's :class:`ApproximationError`, as a dict) and
        ``feedforward_max_difference`` (N·m, worst over the samples), ``feedforward_scale``
        (the largest holding torque there, N·m).
    """
    _check_box(velocity, torque, samples)
    r, s = _arm_variables("joint", velocity)
    gravity = [SchedulingVariable("g1", lambda x: ca.cos(x[0]), -1.0, 1.0),
               SchedulingVariable("g12", lambda x: ca.cos(x[0] + x[1]), -1.0, 1.0)]
    box = _arm_box(velocity, torque)
    fit = quasi_lpv_factorization(model, [r, *s, *gravity], box, validation_samples=samples,
                                  seed=seed)
    X, _ = box.validation_samples(samples, seed)
    worst, scale = 0.0, 0.0
    for q in X[:, :2]:
        x = np.concatenate([q, np.zeros(2)])
        at = fit.quasi_lpv.matrices(fit.quasi_lpv.scheduling(x))
        held = -np.linalg.lstsq(at["B"], at["c"].ravel() + at["A"] @ x, rcond=None)[0]
        reference = np.asarray(holding_torque(q), dtype=float).ravel()
        worst = max(worst, float(np.abs(held - reference).max()))
        scale = max(scale, float(np.abs(reference).max()))
    return {"error": fit.error.to_dict(), "feedforward_max_difference": worst,
            "feedforward_scale": scale}


def scheduling_choice_errors(equations, coordinates: str = "absolute", velocity: float = 2.0,
                             torque: float = 5.0, samples: int = 400, seed: int = 0) -> dict:
    """The model error of three LPV choices for a two-link arm, on the same seeded samples.

    The declared variables are :math:`r = \\cos\\phi`, :math:`s_i = \\sin\\phi\\,\\dot x_i`
    with :math:`\\phi = \\theta_2 - \\theta_1` (absolute angles) or :math:`q_2` (joint
    coordinates), :math:`|\\dot x_i| \\le` ``velocity`` rad/s (so :math:`|s_i| \\le`
    ``velocity``), any angles, :math:`|u_i| \\le` ``torque`` N·m. The choices:

    * ``jacobian_r``: the Jacobian LPV along :math:`x_e = (0, -\\arccos r, 0, 0)`
      (:func:`~hinfblocks.synthesis.lpv.quasi_lpv.jacobian_lpv_error`), what the designs use;
    * ``quasi_r``: the least-squares quasi-LPV factorization in ``r`` alone (fitted on its
      own samples; on the validation samples it need not beat the Jacobian LPV);
    * ``quasi_r_s``: the quasi-LPV factorization in :math:`(r, s_1, s_2)`, exact for a
      two-link arm without gravity (its velocity terms are :math:`\\sin\\phi` times products
      of rates).

    Parameters
    ----------
    equations : ArmEquations
        ``equations.model`` is used (its parameter ``r`` names the family of ``jacobian_r``).
    coordinates : {"absolute", "joint"}
        Which angle :math:`\\phi` is.

    Returns
    -------
    dict
        ``{choice: ApproximationError}``, and ``"box"``: the sampled ranges.
    """
    _check_box(velocity, torque, samples)
    r, s = _arm_variables(coordinates, velocity)
    box = _arm_box(velocity, torque)
    model = equations.model
    options = {"validation_samples": samples, "seed": seed}
    return {
        "jacobian_r": jacobian_lpv_error(model, lambda p: ca.vertcat(0, -ca.acos(p["r"]), 0, 0),
                                         lambda p: ca.vertcat(0, 0), [r], box, samples=samples,
                                         seed=seed),
        "quasi_r": quasi_lpv_factorization(model, [r], box, **options).error,
        "quasi_r_s": quasi_lpv_factorization(model, [r, *s], box, **options).error,
        "box": {"angles_rad": [-np.pi, np.pi], "rates_rad_s": [-velocity, velocity],
                "torques_Nm": [-torque, torque]},
    }

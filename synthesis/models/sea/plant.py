"""The generalized plant of the SEA stiffness-rendering problem (Yu & Zou 2019, eqs. 5-8).

::

                         ┌──────────────────────────┐
     e_tilde = W_e e <───┤                          │
     u_out   = ω_d   <───┤                          │<─── w = φ_h   (handle angle, rad)
     e_out   = e     <───┤            P             │
                         │                          │
     y = [τ_h, e]    <───┤                          │<─── u = ω_d   (commanded speed, rad/s)
                         └──────────────────────────┘

with :math:`\\tau_h = -K_s\\varphi_h + G_1(s)\\,\\omega_d` (N·m) and the torque
error :math:`e = \\tau_d - \\tau_h = -K_d\\varphi_h - \\tau_h` (N·m), i.e. eq. (6):

.. math::

    \\begin{bmatrix} \\tilde e \\\\ \\omega_d \\\\ \\tau_h \\\\ e \\end{bmatrix} =
    \\begin{bmatrix} (K_s - K_d) W_e & -G_1 W_e \\\\ 0 & 1 \\\\
                     -K_s & G_1 \\\\ K_s - K_d & -G_1 \\end{bmatrix}
    \\begin{bmatrix} \\varphi_h \\\\ \\omega_d \\end{bmatrix},
    \\qquad W_e(s) = \\frac{s + 60}{s + 0.3}.

Signal groups (by name): inputs ``"w"`` (1) and ``"u"`` (1); performance
outputs ``"e_tilde"`` (1), ``"u_out"`` (1), ``"e_out"`` (1, the unweighted
error, used for the high-frequency water-bed bound on :math:`T_{we}`) and
``"port_effort"`` (1, only with ``port=True``: :math:`-\\tau_h`, so that the
closed loop's ``w -> port_effort`` is the rendered impedance
:math:`Z = \\tau_h/(-\\varphi_h)` of eq. (1), the port of a passivity bound); the
measurement ``"y"`` (2) = :math:`[\\tau_h, e]`. The paper's :math:`z = [\\tilde e, u]` is
:data:`Z_SIGNALS`.

The realization is balanced (equal, diagonal Gramians of the whole plant), so
that LMI variables are well scaled; the state has no physical labels then.
The weight's pole at -0.3 is unobservable from ``y``: it is a fixed mode of
every static output-feedback loop, and the poles a gain can move are the
three roots of :math:`D_1(s) - (K_1 - K_2) N_1(s)` (see
:func:`hinfblocks.synthesis.sea_model.closed_loop_responses`).
"""

from __future__ import annotations

import numpy as np

from ...systems.lti import StateSpace, balanced_coordinates, transfer_function_to_state_space
from ...systems.plant import GeneralizedPlant
from .model import (
    WEIGHT_DENOMINATOR,
    WEIGHT_NUMERATOR,
    SeaParameters,
    resolve_desired_stiffness,
)

__all__ = ["INPUTS", "OUTPUTS", "PORT_EFFORT", "Z_SIGNALS", "sea_generalized_plant",
           "sea_loop_plant"]

#: The paper's performance vector z = [ẽ, u] as output signal names.
Z_SIGNALS = ("e_tilde", "u_out")
#: Signal group sizes of :func:`sea_generalized_plant`.
INPUTS = (("w", 1), ("u", 1))
OUTPUTS = (("e_tilde", 1), ("u_out", 1), ("e_out", 1), ("y", 2))
#: The output (``port=True``) whose closed-loop map from ``w`` is the rendered impedance Z(s).
PORT_EFFORT = "port_effort"


def sea_generalized_plant(desired_stiffness: float | None = None, *,
                          stiffness_ratio: float | None = None,
                          params: SeaParameters | None = None,
                          weight_numerator=WEIGHT_NUMERATOR,
                          weight_denominator=WEIGHT_DENOMINATOR,
                          balanced: bool = True, port: bool = False) -> GeneralizedPlant:
    """The SEA generalized plant (8) for a desired stiffness K_d = Z_d (N·m/rad).

    Parameters
    ----------
    desired_stiffness : float, optional
        :math:`K_d` in N·m/rad.
    stiffness_ratio : float, optional
        :math:`Z_d/K_s` instead of ``desired_stiffness`` (exactly one is given).
    params : SeaParameters, optional
        :math:`K_s` and :math:`G_1` (eq. 30); the paper's values by default.
    weight_numerator, weight_denominator : sequence of float
        :math:`W_e(s)` (eq. 29), proper and stable.
    balanced : bool
        Return the balanced realization (default) or the canonical one
        (state ``[x_G1 (controllable form), x_We]``; always for an unstable
        :math:`G_1`, which has no balanced realization).
    port : bool
        Add the output ``"port_effort"`` (:math:`-\\tau_h`) for passivity
        bounds. The balancing ignores it (it repeats a row of ``y``), so the
        realization is the same with or without it.

    Returns
    -------
    GeneralizedPlant
        Inputs ``w``, ``u``; outputs ``e_tilde``, ``u_out``, ``e_out``, ``y``.
    """
    params = params or SeaParameters()
    kd = resolve_desired_stiffness(stiffness_ratio, desired_stiffness, params)
    we = transfer_function_to_state_space(weight_numerator, weight_denominator)
    if not we.is_stable():
        raise ValueError(f"the weight W_e must be stable; its poles are {we.poles()}")
    plant = _canonical_plant(params, we, kd, port)
    if not balanced or not params.g1().is_stable():  # balancing needs a stable plant
        return plant
    # Balanced on every output but the port's (a copy of -τ_h, which y carries already).
    rows = np.ones(plant.system.n_outputs, bool)
    if port:
        rows[plant.output_slice(PORT_EFFORT)] = False
    return plant.similarity(balanced_coordinates(plant.system.select(outputs=rows)))


def _canonical_plant(params: SeaParameters, we: StateSpace, kd: float,
                     port: bool) -> GeneralizedPlant:
    """The plant (8) in the state ``[x_G1 (controllable form), x_We]``."""
    ks = params.spring_stiffness
    g1 = params.g1()
    n1, nw = g1.n_states, we.n_states
    # e = (K_s - K_d) w - C1 x1 drives the weight: x_w' = A_w x_w + B_w e, ẽ = C_w x_w + D_w e.
    A = np.block([[g1.A, np.zeros((n1, nw))], [-we.B @ g1.C, we.A]])
    c_e = np.hstack([-g1.C, np.zeros((1, nw))])
    c_tau = np.hstack([g1.C, np.zeros((1, nw))])
    port_rows = {PORT_EFFORT: -c_tau} if port else {}
    port_feedthrough = {(PORT_EFFORT, "w"): [[ks]]} if port else {}
    outputs = OUTPUTS[:3] + ((PORT_EFFORT, 1),) + OUTPUTS[3:] if port else OUTPUTS
    return GeneralizedPlant.from_blocks(
        A,
        B={"w": np.vstack([np.zeros((n1, 1)), we.B * (ks - kd)]),
           "u": np.vstack([g1.B, np.zeros((nw, 1))])},
        C={"e_tilde": we.D @ c_e + np.hstack([np.zeros((1, n1)), we.C]),
           "e_out": c_e,
           **port_rows,
           "y": np.vstack([c_tau, c_e])},
        D={("e_tilde", "w"): we.D * (ks - kd),
           ("u_out", "u"): [[1.0]],
           ("e_out", "w"): [[ks - kd]],
           **port_feedthrough,
           ("y", "w"): [[-ks], [ks - kd]]},
        inputs=INPUTS,
        outputs=outputs,
        state_names=tuple(f"x_G1_{i}" for i in range(n1)) + tuple(f"x_We_{i}" for i in range(nw)),
    )


def sea_loop_plant(params: SeaParameters | None = None) -> GeneralizedPlant:
    """The part of the SEA loop a static gain can move: ``u = ω_d -> y = [τ_h, e]``.

    :math:`y = [G_1; -G_1]\\,u` in a balanced realization of :math:`G_1`
    (3 states). Closing ``u = K y`` on it gives exactly the roots of
    :math:`D_1(s) - (K_1 - K_2) N_1(s)`; pass it as the decay-margin plant to
    apply a margin to these poles only.
    """
    params = params or SeaParameters()
    g1 = params.g1()
    system = StateSpace(g1.A, g1.B, np.vstack([g1.C, -g1.C]), np.zeros((2, 1)))
    plant = GeneralizedPlant(system, (("u", 1),), (("y", 2),))
    if not g1.is_stable():
        return plant
    return plant.similarity(balanced_coordinates(g1))

"""The generalized plant of Yu & Chen (2002), eq. (5), for the two-link direct-drive arm.

::

              ┌──────────────┐
    z_r <─────┤              │<───── w_r = r · z_r   (parameter channel, Δ = r I_k)
     z  <─────┤      P       │<───── w               (disturbance)
     y  <─────┤              │<───── u = τ            (joint torques, N·m)
              └──────────────┘

.. math::

    \\dot x = A x + B_r w_r + B_1 w + B_2 u, \\quad
    z_r = C_r x + D_{rr} w_r + D_{r2} u, \\quad
    z = C_1 x + D_{12} u, \\quad
    y = C_2 x + D_{21} w,

with :math:`x = [\\hat\\theta_1, \\hat\\theta_2, \\dot\\theta_1, \\dot\\theta_2]`,
:math:`C_1 = [\\operatorname{diag}(\\sqrt{q}); 0_{2\\times4}]`,
:math:`D_{12} = [0_{4\\times2}; \\operatorname{diag}(\\sqrt{\\rho})]`,
:math:`B_1 = [0; I_2]`, :math:`C_2 = [-I_2, 0]`, :math:`D_{21} = I_2`.

Two parameter channels:

* ``exact=False`` — the paper's approximation :math:`\\det M \\approx ac`
  (eq. 3–4): :math:`B = B_2 + r B_r`, :math:`C_r = 0`, :math:`D_{rr} = 0`,
  :math:`D_{r2} = I_2`, :math:`k = 2`;
* ``exact=True`` — the exact linearization :math:`B = [0; M(r)^{-1}]`: the same
  :math:`B_2, B_r, C_r, D_{r2}` and :math:`D_{rr} = -M_1 M_0^{-1}
  = -\\begin{bmatrix} 0 & b/c \\\\ b/a & 0 \\end{bmatrix}`, :math:`k = 2`, because
  :math:`(M_0 + r M_1)^{-1} = M_0^{-1} - r M_0^{-1} M_1 M_0^{-1} (I + r M_1 M_0^{-1})^{-1}`.

Closing :math:`w_r = r z_r` with
``lft_upper(plant, r * np.eye(k), "z_r", "w_r")`` gives the LPV plant at
``r`` (the upper LFT :math:`F_u(P, rI)` of eq. 6).
"""

from __future__ import annotations

import numpy as np

from .arm_model import ArmParameters, mass_matrix_coefficients
from .plant import GeneralizedPlant

#: Paper's weights (section 4): q on the four states, ρ on the two torques.
PAPER_Q = (2.25, 9.0, 1.0, 16.0)
PAPER_RHO = (1.44, 1.44)

N_STATES = 4
N_TORQUES = 2


def _weights(values, name: str, size: int) -> np.ndarray:
    array = np.asarray(values, dtype=float).ravel()
    if array.size != size or not np.all(np.isfinite(array)) or np.any(array < 0):
        raise ValueError(
            f"{name} must be {size} finite non-negative weights; got {list(np.ravel(values))}"
        )
    return array


def arm_parameter_block_size(exact: bool = False) -> int:
    """Size ``k`` of the parameter block :math:`\\Delta = r I_k` (2 for both forms)."""
    return 2


def arm_parameter_channel(exact: bool = False, params: ArmParameters | None = None) -> dict:
    """The state-space blocks of :math:`A, B_2, B_r, C_r, D_{rr}, D_{r2}` (see module docstring)."""
    params = ArmParameters() if params is None else params
    M0, M1 = mass_matrix_coefficients(params)
    M0_inv = np.linalg.inv(M0)
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 4))]])
    B2 = np.vstack([np.zeros((2, 2)), M0_inv])
    Br = np.vstack([np.zeros((2, 2)), -M0_inv @ M1 @ M0_inv])
    Drr = -M1 @ M0_inv if exact else np.zeros((2, 2))
    return {"A": A, "B2": B2, "Br": Br, "Cr": np.zeros((2, 4)), "Drr": Drr, "Dr2": np.eye(2)}


def arm_generalized_plant(exact: bool = False, params: ArmParameters | None = None,
                          q=PAPER_Q, rho=PAPER_RHO) -> GeneralizedPlant:
    """The generalized plant of eq. (5) with signal groups ``w_r, w, u`` → ``z_r, z, y``.

    Parameters
    ----------
    exact : bool
        ``False`` for the paper's approximation :math:`\\det M \\approx ac`,
        ``True`` for the exact :math:`B(r) = [0; M(r)^{-1}]`.
    params : ArmParameters, optional
        Inertias (default: the paper's).
    q : 4 non-negative floats
        State weights of the performance output, :math:`z_{1..4} = \\sqrt{q_i} x_i`.
    rho : 2 non-negative floats
        Torque weights, :math:`z_{5,6} = \\sqrt{\\rho_j} u_j`.

    Returns
    -------
    GeneralizedPlant
        inputs ``[("w_r", k), ("w", 2), ("u", 2)]``, outputs
        ``[("z_r", k), ("z", 6), ("y", 2)]``, ``k = arm_parameter_block_size(exact)``.
    """
    q = _weights(q, "q", N_STATES)
    rho = _weights(rho, "rho", N_TORQUES)
    blocks = arm_parameter_channel(exact, params)
    k = arm_parameter_block_size(exact)
    C1 = np.vstack([np.diag(np.sqrt(q)), np.zeros((2, N_STATES))])
    D12 = np.vstack([np.zeros((N_STATES, 2)), np.diag(np.sqrt(rho))])
    B1 = np.vstack([np.zeros((2, 2)), np.eye(2)])
    C2 = np.hstack([-np.eye(2), np.zeros((2, 2))])
    return GeneralizedPlant.from_blocks(
        blocks["A"],
        B={"w_r": blocks["Br"], "w": B1, "u": blocks["B2"]},
        C={"z_r": blocks["Cr"], "z": C1, "y": C2},
        D={("z_r", "w_r"): blocks["Drr"], ("z_r", "u"): blocks["Dr2"],
           ("z", "u"): D12, ("y", "w"): np.eye(2)},
        inputs=[("w_r", k), ("w", 2), ("u", N_TORQUES)],
        outputs=[("z_r", k), ("z", 6), ("y", 2)],
        state_names=("theta1", "theta2", "theta1_dot", "theta2_dot"),
    )

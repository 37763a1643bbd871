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

Both are built by :mod:`hinfblocks.synthesis.lpv.lft` from the LPV models of
:func:`arm_lpv` (CasADi) and checked against them at random ``r``; the closed
forms above are what that construction returns (pinned by the tests).

Every function takes the arm's equations from the hand-written eq. (1) by default, or from an
:class:`ArmEquations` (``equations=``): any model of the arm (in absolute angles, or e.g. a serial
arm's joint angles; :class:`ArmEquations` says what is required) with the mass matrix
coefficients :math:`M_0, M_1` read off that model's own mass matrix (e.g.
:func:`hinfblocks.diagrams.urdf_arm.urdf_arm_equations` from the URDF), through the same chain.

Closing :math:`w_r = r z_r` with
``lft_upper(plant, plant.scheduling.delta({"r": r}), "z_r", "w_r")`` gives the LPV plant at
``r`` (the upper LFT :math:`F_u(P, rI)` of eq. 6; r ∈ [-1, 1] is its own normalized δ).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ...lpv.lft import ParameterLFT, check_lft, descriptor_lft, lpv_to_lft
from ...lpv.linearize import LPVModel, SymbolicModel, linearize_family
from ...systems.plant import GeneralizedPlant
from .model import (
    R_RANGE,
    ArmParameters,
    arm_dynamics,
    mass_matrix_coefficients,
    scheduling_parameter,
)

__all__ = [
    "ERROR_GRID_POINTS",
    "N_STATES",
    "N_TORQUES",
    "PAPER_Q",
    "PAPER_RHO",
    "ArmEquations",
    "approximation_error",
    "arm_equations",
    "arm_generalized_plant",
    "arm_lft",
    "arm_lpv",
    "arm_parameter_block_size",
    "arm_symbolic_model",
]

#: Paper's weights (section 4): q on the four states.
PAPER_Q = (2.25, 9.0, 1.0, 16.0)
#: Paper's weights (section 4): ρ on the two joint torques.
PAPER_RHO = (1.44, 1.44)

N_STATES = 4
N_TORQUES = 2

#: Points of the uniform r-grid on [-1, 1] on which the approximation error is
#: maximized; the grid contains r = ±1, where the closed form b²r²/(ac) peaks.
ERROR_GRID_POINTS = 2001


def _weights(values, name: str, size: int) -> np.ndarray:
    array = np.asarray(values, dtype=float).ravel()
    if array.size != size or not np.all(np.isfinite(array)) or np.any(array < 0):
        raise ValueError(
            f"{name} must be {size} finite non-negative weights; got {list(np.ravel(values))}"
        )
    return array


def _params(params: ArmParameters | None) -> ArmParameters:
    if params is None:
        return ArmParameters()
    if not isinstance(params, ArmParameters):
        raise TypeError(f"params must be an ArmParameters; got {type(params).__name__}")
    return params


def arm_symbolic_model(params: ArmParameters | None = None, parameters=None,
                       scheduling_output: bool = False) -> SymbolicModel:
    """Eq. (1) traced with CasADi (:func:`~.arm_model.arm_dynamics` with ``m=casadi``).

    ``parameters`` (default ``{"r": (-1, 1)}``) are the scheduling parameters of
    the equilibrium family to be used; the output is the state, followed by
    :math:`r = \\cos(\\theta_2 - \\theta_1)` when ``scheduling_output`` (the outputs of
    the Drake block :class:`~hinfblocks.blocks.arm.TwoLinkDirectDriveArm`).
    """
    params = _params(params)
    parameters = {"r": R_RANGE} if parameters is None else parameters

    def output(x, u, p):
        return ca.vertcat(x, scheduling_parameter(x[0], x[1], ca)) if scheduling_output else x

    return SymbolicModel.from_function(lambda x, u, p: arm_dynamics(x, u, params, m=ca),
                                       N_STATES, N_TORQUES, parameters, output)


@dataclass(frozen=True, eq=False)
class ArmEquations:
    """The arm's equations as the LPV/LFT chain reads them, from whatever source.

    .. math::

        M(\\xi)\\,\\ddot\\xi + h(\\xi, \\dot\\xi) = u, \\qquad
        M = M_0 + r M_1, \\quad r \\in [-1, 1],

    in any coordinates :math:`\\xi` meeting what the chain checks (below): e.g. the paper's
    absolute angles :math:`\\theta` (:math:`r = \\cos(\\theta_2 - \\theta_1)`, eq. (1)) or
    a serial arm's joint angles :math:`q` (:math:`r = \\cos q_2`), with gravity absent or
    compensated (:func:`hinfblocks.diagrams.urdf_arm.urdf_arm_equations`).

    Attributes
    ----------
    model : SymbolicModel
        :math:`\\dot x = f(x, u)` with 4 states :math:`x = [\\xi_1, \\xi_2, \\dot\\xi_1,
        \\dot\\xi_2]` (rad and rad/s), 2 inputs :math:`u` (N·m), output :math:`y = x`, and
        the one scheduling parameter ``r`` on ``R_RANGE`` (checked here). ``r`` enters through
        the family :math:`x_e = (0, -\\arccos r, 0, 0)`, :math:`u_e = 0` of :func:`arm_lpv`,
        which must be an equilibrium (checked by ``arm_lpv(exact=True)``);
        ``arm_lft(exact=True)`` also requires the Jacobians there to be :math:`A, C, D`
        independent of ``r`` and :math:`B(r) = [0; M(r)^{-1}]` (checked against the LFT).
    M0, M1 : numpy.ndarray
        The 2×2 symmetric coefficients (kg·m²) of the model's mass matrix in its coordinates;
        :math:`M(r)` must be positive definite on :math:`[-1, 1]` (checked at :math:`r = \\pm 1`,
        enough for an affine :math:`M`). That they are the model's own is verified by
        :func:`arm_lft` (``exact=True``, against the model's Jacobians).
    source : str
        Where the equations come from, for messages.

    Compared by identity (``eq=False``), hence hashable: :func:`arm_lft` caches one LFT per
    object.
    """

    model: SymbolicModel
    M0: np.ndarray
    M1: np.ndarray
    source: str = "the given equations"

    def __post_init__(self):
        if not isinstance(self.model, SymbolicModel):
            raise TypeError(f"model must be a SymbolicModel; got {type(self.model).__name__}")
        shapes = (self.model.states.shape, self.model.inputs.shape)
        if shapes != ((N_STATES, 1), (N_TORQUES, 1)):
            raise ValueError(f"the arm model of {self.source} must have {N_STATES} states and "
                             f"{N_TORQUES} inputs; got shapes {shapes}")
        ranges = [(p.name, (p.lower, p.upper)) for p in self.model.parameters]
        if ranges != [("r", R_RANGE)]:
            raise ValueError(f"the arm model of {self.source} must have the one parameter r on "
                             f"{R_RANGE}; got {ranges}")
        outputs = self.model.outputs
        if outputs.shape != (N_STATES, 1) or not ca.is_equal(outputs, self.model.states):
            raise ValueError(f"the arm model of {self.source} must have the output y = x")
        for name in ("M0", "M1"):
            object.__setattr__(self, name, self._coefficient(name))
        for r in R_RANGE:
            if np.linalg.eigvalsh(self.M0 + r * self.M1)[0] <= 0:
                raise ValueError(f"M(r) = M0 + r M1 of {self.source} must be positive definite "
                                 f"on {R_RANGE}; it is not at r = {r}")

    def _coefficient(self, name: str) -> np.ndarray:
        value = getattr(self, name)
        array = np.array(value, dtype=float)
        square = array.shape == (N_TORQUES, N_TORQUES)
        if not (square and np.all(np.isfinite(array)) and np.array_equal(array, array.T)):
            raise ValueError(f"{name} of {self.source} must be a finite symmetric "
                             f"{N_TORQUES}x{N_TORQUES} matrix; got {np.asarray(value).tolist()}")
        array.setflags(write=False)
        return array


@functools.lru_cache(maxsize=16)
def arm_equations(params: ArmParameters | None = None) -> ArmEquations:
    """The hand-written eq. (1): :func:`arm_symbolic_model` with
    :func:`~.arm_model.mass_matrix_coefficients` (the chain's default source)."""
    params = _params(params)
    M0, M1 = mass_matrix_coefficients(params)
    return ArmEquations(arm_symbolic_model(params), M0, M1, f"eq. (1) with {params}")


def _equations(params: ArmParameters | None, equations: ArmEquations | None) -> ArmEquations:
    if equations is None:
        return arm_equations(_params(params))
    if not isinstance(equations, ArmEquations):
        raise TypeError(f"equations must be an ArmEquations; got {type(equations).__name__}")
    if params is not None:
        raise ValueError(f"give params or equations, not both: {equations.source} carries its "
                         f"own inertias; got params={params}")
    return equations


def _approximate_input_rows(equations: ArmEquations, r: ca.SX) -> ca.SX:
    """The paper's eq. (3): :math:`\\operatorname{adj} M(r) / \\det M_0`, i.e. :math:`\\det M(r)
    \\approx \\det M_0 = ac`."""
    M0 = equations.M0
    M = ca.DM(M0) + r * ca.DM(equations.M1)
    det = M0[0, 0] * M0[1, 1] - M0[0, 1] * M0[1, 0]
    rows = [[M[1, 1] / det, -M[0, 1] / det], [-M[1, 0] / det, M[0, 0] / det]]
    return ca.vertcat(ca.horzcat(*rows[0]), ca.horzcat(*rows[1]))


def arm_lpv(exact: bool = False, params: ArmParameters | None = None, *,
            equations: ArmEquations | None = None) -> LPVModel:
    """The arm linearized about :math:`(\\theta_e, 0)`, :math:`\\tau_e = 0`, as an LPV model in r.

    ``exact=True``: CasADi Jacobians of the model along the family
    :math:`\\theta_{1e} = 0`, :math:`\\theta_{2e} = -\\arccos r` (the paper's
    :math:`\\theta_{2e} - \\theta_{1e} \\in [-\\pi, 0]`); the Jacobians depend on
    :math:`\\theta_e` only through ``r``. ``exact=False``: the paper's eq. (3),
    :math:`A = [0, I; 0, 0]`, :math:`B = [0; \\operatorname{adj} M(r) / \\det M_0]`
    (:math:`\\det M_0 = ac`). Output :math:`y = x`.

    ``equations`` (an :class:`ArmEquations`, instead of ``params``) is the source of the model
    and of :math:`M_0, M_1`; default the hand-written eq. (1) with ``params``.
    """
    equations = _equations(params, equations)
    if exact:
        return linearize_family(equations.model,
                                lambda p: ca.vertcat(0, -ca.acos(p["r"]), 0, 0),
                                lambda p: ca.vertcat(0, 0))

    def matrices(p):
        A = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 4))]])
        B = ca.vertcat(ca.SX.zeros(2, 2), _approximate_input_rows(equations, p["r"]))
        return A, B, np.eye(N_STATES), np.zeros((N_STATES, N_TORQUES))

    return LPVModel.from_expressions({"r": R_RANGE}, matrices)


@functools.lru_cache(maxsize=16)
def arm_lft(exact: bool = False, params: ArmParameters | None = None, *,
            equations: ArmEquations | None = None) -> ParameterLFT:
    """The LFT :math:`[A, B(r); C, D] = F_u(S, r I_k)` of :func:`arm_lpv`, checked against it.

    ``exact=False``: the affine eq. (3) through :func:`~.lft.lpv_to_lft`
    (:math:`k = \\operatorname{rank} B_r = 2`). ``exact=True``: the descriptor form
    :math:`[A, 0; C, D] + L M(r)^{-1} R` with :math:`M(r) = M_0 + r M_1` from the
    equations (default :func:`~.arm_model.mass_matrix_coefficients`;
    :math:`k = \\operatorname{rank} M_1 = 2`, the least possible: the entries of
    :math:`M(r)^{-1}` have the denominator :math:`ac - b^2 r^2` of degree 2 in ``r``, and an
    LFT in :math:`r I_k` has one of degree at most ``k``). Either is verified against the
    CasADi LPV at random ``r``. ``equations`` as in :func:`arm_lpv`.
    """
    equations = _equations(params, equations)
    lpv = arm_lpv(exact, equations=equations)
    if not exact:
        return lpv_to_lft(lpv)
    nominal = lpv.system_matrix(r=0.0)
    nominal[:N_STATES, N_STATES:] = 0.0
    left = np.vstack([np.zeros((2, 2)), np.eye(2), np.zeros((N_STATES, 2))])
    right = np.hstack([np.zeros((2, N_STATES)), np.eye(N_TORQUES)])
    lft = descriptor_lft((nominal, {}), left, (equations.M0, {"r": equations.M1}), right,
                         lpv.parameters)
    check_lft(lft, lambda values: lpv.system_matrix(values),
              what=f"the exact arm LPV of {equations.source}")
    return lft


def arm_parameter_block_size(exact: bool = False) -> int:
    """Size ``k`` of the parameter block :math:`\\Delta = r I_k` (2 for both forms)."""
    return arm_lft(exact).delta_size


def approximation_error(params: ArmParameters | None = None,
                        n_grid: int = ERROR_GRID_POINTS) -> dict:
    """Worst relative error of the paper's :math:`B(r)` (eq. 3) against the exact one (eq. 2).

    .. math::

        e(r) = \\frac{\\lVert B_{\\text{approx}}(r) - B(r) \\rVert_2}{\\lVert B(r) \\rVert_2},
        \\qquad \\max_{r \\in [-1, 1]} e(r) = \\frac{b^2}{ac}

    (spectral norms; :math:`B_{\\text{approx}} = (1 - b^2 r^2/ac) B`, so every norm and every
    entry gives the same ratio). Evaluated from the two LFTs on a uniform grid.

    Returns
    -------
    dict
        ``max_rel_error`` (grid maximum), ``argmax_r``, ``closed_form`` (:math:`b^2/ac`).
    """
    params = _params(params)
    approx, exact = arm_lft(False, params), arm_lft(True, params)
    grid = np.linspace(*R_RANGE, n_grid)
    errors = []
    for r in grid:
        B_approx = approx.evaluate(r=r)[:N_STATES, N_STATES:]
        B_exact = exact.evaluate(r=r)[:N_STATES, N_STATES:]
        errors.append(np.linalg.norm(B_approx - B_exact, 2) / np.linalg.norm(B_exact, 2))
    worst = int(np.argmax(errors))
    return {"max_rel_error": float(errors[worst]), "argmax_r": float(grid[worst]),
            "closed_form": params.coupling_ratio}


def arm_generalized_plant(exact: bool = False, params: ArmParameters | None = None,
                          q=PAPER_Q, rho=PAPER_RHO, *,
                          equations: ArmEquations | None = None) -> GeneralizedPlant:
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
    equations : ArmEquations, optional
        The arm's model and mass-matrix coefficients from another source (e.g. the URDF,
        :func:`hinfblocks.diagrams.urdf_arm.urdf_arm_equations`), instead of ``params``.

    Returns
    -------
    GeneralizedPlant
        inputs ``[("w_r", k), ("w", 2), ("u", 2)]``, outputs
        ``[("z_r", k), ("z", 6), ("y", 2)]``, ``k = arm_parameter_block_size(exact)``,
        ``scheduling`` the channel of r ∈ [-1, 1] (already normalized: δ = r).
    """
    q = _weights(q, "q", N_STATES)
    rho = _weights(rho, "rho", N_TORQUES)
    if equations is None:
        lft = arm_lft(bool(exact), _params(params))
    else:
        lft = arm_lft(bool(exact), equations=_equations(params, equations))
    blocks = lft.state_space_blocks(N_STATES)
    k = blocks["D_rr"].shape[0]
    C1 = np.vstack([np.diag(np.sqrt(q)), np.zeros((2, N_STATES))])
    D12 = np.vstack([np.zeros((N_STATES, 2)), np.diag(np.sqrt(rho))])
    B1 = np.vstack([np.zeros((2, 2)), np.eye(2)])
    C2 = np.hstack([-np.eye(2), np.zeros((2, 2))])
    return GeneralizedPlant.from_blocks(
        np.array(blocks["A"]),
        B={"w_r": blocks["B_r"], "w": B1, "u": blocks["B"]},
        C={"z_r": blocks["C_r"], "z": C1, "y": C2},
        D={("z_r", "w_r"): blocks["D_rr"], ("z_r", "u"): blocks["D_ru"],
           ("z", "u"): D12, ("y", "w"): np.eye(2)},
        inputs=[("w_r", k), ("w", 2), ("u", N_TORQUES)],
        outputs=[("z_r", k), ("z", 6), ("y", 2)],
        state_names=("theta1", "theta2", "theta1_dot", "theta2_dot"),
        scheduling=lft.channel("z_r", "w_r"),
    )

"""LFT gain-scheduled H∞ synthesis: Yu & Chen (2002) Theorem 1 and Steps 1-5.

After Apkarian & Gahinet (1995) and Packard (1994).

The plant closes a repeated scalar parameter block :math:`w_r = \\Delta(p) z_r`,
:math:`\\Delta(p) = \\operatorname{diag}(p_i I_{k_i})`, :math:`p_i \\in [-1, 1]`; the
controller :math:`u = F_l(K, \\Delta(p))\\, y` shares it (see
:mod:`hinfblocks.synthesis.scheduled`). With :math:`K` seen as an LTI controller
of the augmented plant :math:`P_a` (Yu & Chen eq. 16-17, Fig. 3; our channel
order ``[w_r, w_Kr]``)

::

              ┌────────────────────────┐
    [z_r ]    │  z_r  = P(w_r, w, u)   │    [w_r ]
    [z_Kr] <──┤  z_Kr = ū₂             │<── [w_Kr]     w_d = diag(Δ, Δ) z_d
    z      <──┤  z    = P(w_r, w, u)   │<── w
    [y   ]    │  y    = P(w_r, w, u)   │    [u ]
    [w_Kr] <──┤  ȳ₂   = w_Kr           │<── [ū₂]       ū = K ȳ
              └────────────────────────┘

the LPV problem becomes a constant-scaled H∞ problem: find :math:`X_{cl} \\succ 0`
and :math:`\\bar L \\succ 0` commuting with :math:`\\operatorname{diag}(\\Delta, \\Delta)`
such that the scaled bounded-real inequality holds with input weight
:math:`\\operatorname{diag}(w\\bar L, \\gamma I)` and output weight
:math:`\\operatorname{diag}(w\\bar L^{-1}, \\gamma I)`.

Two forms of the parameter-channel weight :math:`w`:

* ``form="normalized"`` (default): :math:`w = 1`. The LMIs are linear in γ,
  γ is minimized in one SDP, and the result certifies the whole range
  :math:`|p_i| \\le 1` (for arbitrarily fast variation of :math:`p(t)`).
* ``form="paper"``: :math:`w = \\gamma`, Yu & Chen's (12)-(13) as printed
  (:math:`\\gamma J_3, \\gamma L_3`). This is bilinear in γ (minimized by
  bisection), and what it certifies is performance γ for :math:`|p_i| \\le 1/\\gamma`
  only: :math:`\\|\\operatorname{diag}(\\bar L^{1/2}, I)\\, T
  \\operatorname{diag}(\\bar L^{-1/2}, I)\\|_\\infty < \\gamma` is the small-gain
  condition for :math:`\\|\\Delta\\| \\le 1/\\gamma`.

Theorem 1 (12)-(15) are :func:`hinfblocks.synthesis.standard_form.x_lmi`,
:func:`~hinfblocks.synthesis.standard_form.y_lmi` on the plant with the scaled
channel ``(z_r, w_r)`` and scalings :math:`L_3, J_3` in the commutant of
:math:`\\Delta`, plus :math:`[X, I; I, Y] \\succ 0` and :math:`[L_3, I; I, J_3] \\succ 0`.
Steps 2-5: :math:`X_{cl}` from :math:`(X, Y)` (eq. 27), :math:`\\bar L` from
:math:`(J_3, L_3)` (eq. 28) with :math:`\\bar J = \\bar L^{-1}`, Ω from LMI (20) on
:math:`P_a`, and the scheduled controller (eq. 10).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import SynthesisError, VerificationError
from ..hinf.projected import (
    DEFAULT_BACKOFF,
    ProjectedLmis,
    design_gamma,
    reconstruct_lyapunov,
    solve_controller_lmi,
)
from ..hinf.standard_form import StandardForm
from ..lmi.sdp import SolveRecord
from ..systems.lti import StateSpace
from ..systems.plant import GeneralizedPlant
from .scheduled import ParameterBlocks, ScheduledController, WellPosedness, well_posedness
from .verify import FrozenGridCheck, frozen_grid_check

#: Relative width at which the bisection of the paper's form stops.
BISECTION_RTOL = 1e-4

FORMS = ("normalized", "paper")


@dataclass(frozen=True)
class LftDesign:
    """A verified LFT gain-scheduled H∞ design.

    Attributes
    ----------
    controller : ScheduledController
    gamma_optimal : float
        Smallest γ of Theorem 1 in the chosen form.
    gamma_design : float
        The γ the controller was built for.
    form : str
        ``"normalized"`` or ``"paper"``.
    certified_radius : float
        The parameter range certified: :math:`|p_i| \\le` this (1 for the
        normalized form, :math:`1/\\gamma_{design}` for the paper's).
    frozen : FrozenGridCheck
        The solver-independent frozen-parameter check over the certified range.
    controller_lmi_max_eigenvalue : float
        Largest eigenvalue of LMI (20) at the returned Ω (negative).
    controller_well_posedness, plant_well_posedness : WellPosedness
        :math:`I - D_{Krr}\\Delta` and :math:`I - D_{rr}\\Delta` over the range.
    condition_numbers : dict
        ``X``, ``Y``, ``X_cl``, ``L3``, ``J3``, ``L_bar``: 2-norm condition numbers.
    lyapunov : ndarray
        :math:`X_{cl}`.
    scaling : ndarray
        :math:`\\bar L` on ``[z_r, z_Kr]``.
    solver_stats : tuple of SolveRecord
    design_time_s : float
        Synthesis wall time (Steps 1-5), s.
    verify_time_s : float
        Wall time of the frozen-grid check, s.
    """

    controller: ScheduledController
    gamma_optimal: float
    gamma_design: float
    form: str
    certified_radius: float
    frozen: FrozenGridCheck
    controller_lmi_max_eigenvalue: float
    controller_well_posedness: WellPosedness
    plant_well_posedness: WellPosedness
    condition_numbers: dict
    lyapunov: np.ndarray
    scaling: np.ndarray
    solver_stats: tuple[SolveRecord, ...] = field(repr=False)
    design_time_s: float = 0.0
    verify_time_s: float = 0.0


def check_parameter_blocks(plant: GeneralizedPlant, blocks, parameter: tuple[str, str]
                           ) -> ParameterBlocks:
    """Validate ``blocks`` against the plant's parameter channel sizes."""
    blocks = blocks if isinstance(blocks, ParameterBlocks) else ParameterBlocks(tuple(blocks))
    z_r, w_r = parameter
    k_out, k_in = plant.size(z_r), plant.size(w_r)
    if not (k_out == k_in == blocks.size):
        raise ValueError(
            f"parameter block sizes {blocks.sizes} (total {blocks.size}) do not match the plant's "
            f"parameter channel: {z_r!r} has {k_out} outputs and {w_r!r} has {k_in} inputs"
        )
    return blocks


def augmented_plant(plant: GeneralizedPlant, blocks: ParameterBlocks,
                    parameter: tuple[str, str] = ("z_r", "w_r"),
                    performance: tuple[str, str] = ("z", "w"), measurement: str = "y",
                    control: str = "u") -> GeneralizedPlant:
    """:math:`P_a` of the module docstring, partitioned as

    inputs ``[("w_d", 2k), ("w", m), ("u_a", m_u + k)]``, outputs
    ``[("z_d", 2k), ("z", p), ("y_a", p_y + k)]`` with ``w_d = [w_r; w_Kr]``,
    ``z_d = [z_r; z_Kr]``, ``u_a = [u; z_Kr]``, ``y_a = [y; w_Kr]``.
    """
    f = StandardForm.from_plant(plant, parameter, performance, measurement, control)
    k = blocks.size
    n, mp, pp, mu, py = f.n, f.mp, f.pp, f.mu, f.py
    Z = np.zeros
    B_wd = np.hstack([f.Bd, Z((n, k))])
    B_ua = np.hstack([f.Bu, Z((n, k))])
    C_zd = np.vstack([f.Cd, Z((k, n))])
    C_ya = np.vstack([f.Cy, Z((k, n))])
    D = {
        ("z_d", "w_d"): np.block([[f.Ddd, Z((k, k))], [Z((k, 2 * k))]]),
        ("z_d", "w"): np.vstack([f.Ddp, Z((k, mp))]),
        ("z_d", "u_a"): np.block([[f.Ddu, Z((k, k))], [Z((k, mu)), np.eye(k)]]),
        ("z", "w_d"): np.hstack([f.Dpd, Z((pp, k))]),
        ("z", "w"): f.Dpp,
        ("z", "u_a"): np.hstack([f.Dpu, Z((pp, k))]),
        ("y_a", "w_d"): np.block([[f.Dyd, Z((py, k))], [Z((k, k)), np.eye(k)]]),
        ("y_a", "w"): np.vstack([f.Dyp, Z((k, mp))]),
    }
    return GeneralizedPlant.from_blocks(
        f.A, B={"w_d": B_wd, "w": f.Bp, "u_a": B_ua}, C={"z_d": C_zd, "z": f.Cp, "y_a": C_ya},
        D=D, inputs=[("w_d", 2 * k), ("w", mp), ("u_a", mu + k)],
        outputs=[("z_d", 2 * k), ("z", pp), ("y_a", py + k)],
    )


def _bisect_paper_form(lmis: ProjectedLmis, upper: float) -> float:
    """Smallest γ at which the paper's form (12)-(15) is feasible, by bisection."""
    lo, hi = 0.0, upper
    while not lmis.feasible(hi):
        lo, hi = hi, 2 * hi
        if hi > 1e8:
            raise SynthesisError("the paper's form (12)-(15) is infeasible for every γ ≤ 1e8 "
                                 "(bisection upper bracket); check the plant")
    while hi - lo > BISECTION_RTOL * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if lmis.feasible(mid) else (mid, hi)
    return hi


def lft_synthesis(plant: GeneralizedPlant, blocks, parameter: tuple[str, str] = ("z_r", "w_r"),
                  performance: tuple[str, str] = ("z", "w"), measurement: str = "y",
                  control: str = "u", form: str = "normalized",
                  backoff: float = DEFAULT_BACKOFF, gamma: float | None = None,
                  points: int | None = None, verify: bool = True) -> LftDesign:
    """LFT gain-scheduled H∞ controller for ``plant`` by Theorem 1 and Steps 2-5.

    Parameters
    ----------
    plant : GeneralizedPlant
        With parameter channel ``parameter = (z_r, w_r)`` (``w_r = Δ z_r``),
        performance channel ``(z, w)``, measurement ``y`` and control ``u``
        (:math:`D_{yu} = 0`). Parameters normalized to :math:`[-1, 1]`.
    blocks : ParameterBlocks or sequence of int
        Repetition counts :math:`k_i` (summing to the size of ``w_r``).
    form : {"normalized", "paper"}
        See the module docstring.
    backoff : float
        ``gamma_design = backoff * gamma_optimal`` (≥ 1; 1.05-1.1 gives a
        well-conditioned reconstruction).
    gamma : float, optional
        Explicit design γ, overriding ``backoff``.
    points : int, optional
        Frozen-grid points per parameter (default 41 for one parameter, 9 otherwise).
    verify : bool
        Run the frozen-grid check (raises :class:`VerificationError` on failure).

    Raises
    ------
    ValueError
        Parameter blocks that do not match the plant; a plant LFT not well
        posed on the range; a bad ``form`` or ``backoff``.
    SynthesisError
        ``gamma`` below the feasible optimum (the message gives the optimum);
        solver failure (the message says what was tried).
    VerificationError
        The rebuilt controller fails LMI (20) or the frozen-parameter check.
    """
    start = time.perf_counter()
    if form not in FORMS:
        raise ValueError(f"form must be one of {FORMS}; got {form!r}")
    if not backoff >= 1:
        raise ValueError(f"backoff must be >= 1; got {backoff}")
    blocks = check_parameter_blocks(plant, blocks, parameter)
    f = StandardForm.from_plant(plant, parameter, performance, measurement, control)
    plant_wp = well_posedness(f.Ddd, blocks)
    if not plant_wp.well_posed:
        raise ValueError(
            f"the plant's LFT is not well posed on the parameter range [-1, 1]: I - D_rr Δ(p) is "
            f"singular at p = {np.round(plant_wp.worst_parameter, 6).tolist()}"
        )
    lmis = ProjectedLmis(f, groups=blocks.groups, weight=form)
    stats = []
    if form == "normalized":
        optimum = lmis.minimize_gamma("Theorem 1 (normalized form): minimizing γ")
        gamma_opt = optimum.gamma
        stats.append(optimum.stats)
    else:
        normalized = ProjectedLmis(f, groups=blocks.groups).minimize_gamma(
            "Theorem 1 (normalized form, to bracket the paper's form)")
        gamma_opt = _bisect_paper_form(lmis, normalized.gamma * (1 + 10 * BISECTION_RTOL))
    gamma_design = design_gamma(gamma_opt, backoff, gamma, f"Theorem 1 ({form} form)")
    solution = lmis.central(max(gamma_design, gamma_opt), "Theorem 1: central solution")
    stats.append(solution.stats)
    # Step 2: closed-loop Lyapunov matrix; Step 3: scalings (same construction, eq. 28).
    X_cl = reconstruct_lyapunov(solution.X, solution.Y)
    L_bar = reconstruct_lyapunov(solution.J, solution.L)
    J_bar = np.linalg.inv(L_bar)
    J_bar = 0.5 * (J_bar + J_bar.T)
    weight = gamma_design if form == "paper" else 1.0
    # Step 4: LMI (20) on the augmented plant.
    aug = augmented_plant(plant, blocks, parameter, performance, measurement, control)
    form_aug = StandardForm.from_plant(aug, ("z_d", "w_d"), (performance[0], performance[1]),
                                       "y_a", "u_a")
    step4 = solve_controller_lmi(form_aug, X_cl, weight * L_bar, weight * J_bar, gamma_design)
    stats.append(step4.stats)
    # Step 5: the scheduled controller.
    n, ny, nu = f.n, f.py, f.mu
    Omega = step4.Omega
    controller = ScheduledController(Omega[:n, :n], Omega[:n, n:], Omega[n:, :n], Omega[n:, n:],
                                     ny, nu, blocks)
    design_time = time.perf_counter() - start
    radius = 1.0 if form == "normalized" else 1.0 / gamma_design
    controller_wp = controller.well_posedness(radius)
    if not controller_wp.well_posed:
        raise VerificationError(
            f"the scheduled controller is not well posed on |p| <= {radius:.4g}: I - D_Krr Δ(p) "
            f"is singular at p = {np.round(controller_wp.worst_parameter, 6).tolist()}; "
            "increase the back-off"
        )
    conditions = {"X": np.linalg.cond(solution.X), "Y": np.linalg.cond(solution.Y),
                  "X_cl": np.linalg.cond(X_cl), "L3": np.linalg.cond(solution.L),
                  "J3": np.linalg.cond(solution.J), "L_bar": np.linalg.cond(L_bar)}
    verify_start = time.perf_counter()
    frozen = frozen_grid_check(plant, controller, gamma_design, blocks, points, radius,
                               parameter, performance, measurement, control) if verify else None
    if frozen is not None and not frozen.passed:
        raise VerificationError(
            f"the rebuilt scheduled controller fails the frozen-parameter check: "
            f"{frozen.describe()}; increase the back-off"
        )
    return LftDesign(controller, gamma_opt, gamma_design, form, radius, frozen,
                     step4.max_eigenvalue, controller_wp, plant_wp,
                     {k: float(v) for k, v in conditions.items()}, X_cl, L_bar, tuple(stats),
                     design_time, time.perf_counter() - verify_start)


def augmented_closed_loop(plant: GeneralizedPlant, controller: ScheduledController,
                          parameter: tuple[str, str] = ("z_r", "w_r"),
                          performance: tuple[str, str] = ("z", "w"), measurement: str = "y",
                          control: str = "u") -> StateSpace:
    """:math:`F_l(P_a, K)` from ``[w_r, w_Kr, w]`` to ``[z_r, z_Kr, z]`` (for scaled analysis)."""
    aug = augmented_plant(plant, controller.blocks, parameter, performance, measurement, control)
    form_aug = StandardForm.from_plant(aug, ("z_d", "w_d"), performance, "y_a", "u_a")
    Omega = np.block([[controller.AK, controller.BK], [controller.CK, controller.DK]])
    return form_aug.closed_loop(Omega)


def augmented_groups(blocks: ParameterBlocks) -> np.ndarray:
    """Parameter index of each channel of ``[z_r, z_Kr]`` (both carry Δ)."""
    return np.concatenate([blocks.groups, blocks.groups])


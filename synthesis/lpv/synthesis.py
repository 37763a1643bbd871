"""LFT gain-scheduled H∞ synthesis: Yu & Chen (2002) Theorem 1 and Steps 1-5.

After Apkarian & Gahinet (1995) and Packard (1994).

The plant closes a repeated scalar parameter block :math:`w_r = \\Delta(\\delta(p)) z_r`,
:math:`\\Delta = \\operatorname{diag}(\\delta_i I_{k_i})`, with the raw parameters normalized by
their declared ranges, :math:`p_i = c_i + h_i \\delta_i`, :math:`\\delta_i \\in [-1, 1]`: the
ranges come from the plant's ``scheduling``
(:class:`~hinfblocks.synthesis.systems.scheduling.ParameterChannel`), and a plant without it is
refused. The controller :math:`u = F_l(K, \\Delta(\\delta(p)))\\, y` shares the channel (see
:mod:`hinfblocks.synthesis.lpv.scheduled`). With :math:`K` seen as an LTI controller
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
  γ is minimized in one SDP, and the result certifies the whole declared range
  :math:`|\\delta_i| \\le 1` (for arbitrarily fast variation of :math:`p(t)`).
* ``form="paper"``: :math:`w = \\gamma`, Yu & Chen's (12)-(13) as printed
  (:math:`\\gamma J_3, \\gamma L_3`). This is bilinear in γ (minimized by
  bisection), and what it certifies is performance γ for :math:`|\\delta_i| \\le 1/\\gamma`
  only (:math:`|p_i - c_i| \\le h_i/\\gamma`): :math:`\\|\\operatorname{diag}(\\bar L^{1/2}, I)\\, T
  \\operatorname{diag}(\\bar L^{-1/2}, I)\\|_\\infty < \\gamma` is the small-gain
  condition for :math:`\\|\\Delta\\| \\le 1/\\gamma`.

Theorem 1 (12)-(15) are :func:`hinfblocks.synthesis.hinf.standard_form.x_lmi`,
:func:`~hinfblocks.synthesis.hinf.standard_form.y_lmi` on the plant with the scaled
channel ``(z_r, w_r)`` and scalings :math:`L_3, J_3` in the commutant of
:math:`\\Delta`, plus :math:`[X, I; I, Y] \\succ 0` and :math:`[L_3, I; I, J_3] \\succ 0`.
Steps 2-5: :math:`X_{cl}` from :math:`(X, Y)` (eq. 27), :math:`\\bar L` from
:math:`(J_3, L_3)` (eq. 28) with :math:`\\bar J = \\bar L^{-1}`, Ω from LMI (20) on
:math:`P_a`, and the scheduled controller (eq. 10).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import SynthesisError, VerificationError
from ..hinf.projected import (
    DEFAULT_BACKOFF,
    ControllerLmiSolution,
    ProjectedLmis,
    ProjectedSolution,
    design_gamma,
    reconstruct_lyapunov,
    solve_controller_lmi,
)
from ..hinf.standard_form import StandardForm
from ..lmi.sdp import SolverStats
from ..results import Design
from ..systems.lti import StateSpace
from ..systems.plant import GeneralizedPlant, lft_lower
from ..systems.scheduling import ParameterChannel
from .scheduled import ScheduledController, WellPosedness, well_posedness
from .verify import FrozenGridCheck, frozen_grid_check, plant_scheduling

__all__ = [
    "BISECTION_RTOL",
    "FORMS",
    "LftDesign",
    "augmented_closed_loop",
    "augmented_groups",
    "augmented_plant",
    "lft_synthesis",
    "scheduled_closed_loop",
]

#: Relative width at which the bisection of the paper's form stops.
BISECTION_RTOL = 1e-4

#: Upper end of the bracket searched by the bisection of the paper's form: γ beyond this
#: means the plant, not γ, is the problem (the normalized optimum brackets it from below).
BISECTION_MAX_GAMMA = 1e8

FORMS = ("normalized", "paper")


@dataclass(frozen=True, kw_only=True, repr=False)
class LftDesign(Design):
    """A verified LFT gain-scheduled H∞ design.

    The common fields are those of :class:`~hinfblocks.synthesis.results.Design`:
    ``controller`` (a :class:`ScheduledController`), ``design_level`` (the γ the
    controller was built for), ``verified_value`` (the worst frozen-parameter H∞
    norm of :attr:`frozen`; ``nan`` when the check was skipped), ``certified``
    (the frozen-parameter check ran and passed), ``stable`` (every frozen closed loop
    of the grid is stable; without the check, the nominal one), ``poles`` (the
    closed-loop poles at the **nominal** parameter, the center :math:`\\delta = 0`,
    :math:`p = c`), ``closed_loop``
    (:func:`scheduled_closed_loop`: the LFT closed loop with its scheduling channel
    ``w_d = diag(Δ, Δ) z_d``), ``solver_stats`` (every SDP, the bisection of the
    paper's form included) and ``design_time`` (Steps 1-5 and the check, s).

    Attributes
    ----------
    gamma_optimal : float
        Smallest γ of Theorem 1 in the chosen form.
    form : str
        ``"normalized"`` or ``"paper"``.
    certified_radius : float
        The normalized range certified: :math:`|\\delta_i| \\le` this (1 for the
        normalized form, :math:`1/\\gamma_{design}` for the paper's); in raw units
        :attr:`certified_ranges`.
    frozen : FrozenGridCheck or None
        The solver-independent frozen-parameter check over the certified range, in raw
        units (``None`` with ``verify=False``).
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
    verify_time : float
        Wall time of the frozen-grid check, s (part of ``design_time``).
    scheduling : ParameterChannel
        The plant's parameter channel: the parameters with their declared (raw) ranges.
    """

    gamma_optimal: float
    form: str
    certified_radius: float
    frozen: FrozenGridCheck | None
    controller_lmi_max_eigenvalue: float
    controller_well_posedness: WellPosedness
    plant_well_posedness: WellPosedness
    condition_numbers: dict
    lyapunov: np.ndarray
    scaling: np.ndarray
    verify_time: float
    scheduling: ParameterChannel

    extra_summary_fields = ("gamma_optimal", "form", "certified_radius", "certified_ranges",
                            "verify_time")

    @property
    def certified_ranges(self) -> dict[str, tuple[float, float]]:
        """``{name: (lower, upper)}``, raw units: :math:`c_i \\pm h_i \\rho`, ρ the
        :attr:`certified_radius` (the declared ranges for the normalized form)."""
        rho = self.certified_radius
        return {q.name: (q.denormalize(-rho), q.denormalize(rho))
                for q in self.scheduling.parameters}

    @property
    def synthesis_time(self) -> float:
        """Wall time of Steps 1-5 alone (``design_time`` without the frozen check), s."""
        return self.design_time - self.verify_time


def augmented_plant(plant: GeneralizedPlant, performance: tuple[str, str] = ("z", "w"),
                    measurement: str = "y", control: str = "u") -> GeneralizedPlant:
    """:math:`P_a` of the module docstring, partitioned as

    inputs ``[("w_d", 2k), ("w", m), ("u_a", m_u + k)]``, outputs
    ``[("z_d", 2k), ("z", p), ("y_a", p_y + k)]`` with ``w_d = [w_r; w_Kr]``,
    ``z_d = [z_r; z_Kr]``, ``u_a = [u; z_Kr]``, ``y_a = [y; w_Kr]``, the parameter channel
    ``(z_r, w_r)`` being the plant's ``scheduling``.
    """
    channel = plant_scheduling(plant, "the augmented plant")
    f = StandardForm.from_plant(plant, (channel.output, channel.input), performance,
                                measurement, control)
    k = channel.size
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
        if hi > BISECTION_MAX_GAMMA:
            raise SynthesisError(f"the paper's form (12)-(15) is infeasible for every γ ≤ "
                                 f"{BISECTION_MAX_GAMMA:g} (bisection upper bracket); "
                                 "check the plant")
    while hi - lo > BISECTION_RTOL * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if lmis.feasible(mid) else (mid, hi)
    return hi


def _plant_well_posedness(form: StandardForm, channel: ParameterChannel) -> WellPosedness:
    """:math:`I - D_{rr}\\Delta` on the declared range; raises ``ValueError`` if singular."""
    plant_wp = well_posedness(form.Ddd, channel)
    if not plant_wp.well_posed:
        raise ValueError(
            f"the plant's LFT is not well posed on the declared parameter range "
            f"{channel.ranges}: I - D_rr Δ is singular at "
            f"{plant_wp.worst_values}"
        )
    return plant_wp


def _optimal_gamma(lmis: ProjectedLmis, form: StandardForm, channel: ParameterChannel) -> float:
    """Theorem 1's smallest γ: one SDP (normalized form) or a bisection (the paper's form,
    bracketed by the normalized optimum). Every SDP is recorded in ``lmis.stats``."""
    if lmis.weight == "normalized":
        return lmis.minimize_gamma("Theorem 1 (normalized form): minimizing γ").gamma
    normalized = ProjectedLmis(form, groups=channel.groups, stats=lmis.stats).minimize_gamma(
        "Theorem 1 (normalized form, to bracket the paper's form)")
    return _bisect_paper_form(lmis, normalized.gamma * (1 + 10 * BISECTION_RTOL))


def _scheduled_controller(lmis: ProjectedLmis, solution: ProjectedSolution,
                          aug: GeneralizedPlant, gamma_design: float,
                          performance: tuple[str, str], channel: ParameterChannel):
    """Steps 2-5: ``(controller, Step-4 solution, X_cl, L_bar)`` from the central solution.

    Step 2: the closed-loop Lyapunov matrix; Step 3: the scalings (the same
    construction, eq. 28); Step 4: LMI (20) on the augmented plant ``aug``;
    Step 5: the scheduled controller (on the channel ``(z_Kr, w_Kr)``, same parameters).
    """
    f = lmis.form
    X_cl = reconstruct_lyapunov(solution.X, solution.Y)
    L_bar = reconstruct_lyapunov(solution.J, solution.L)
    J_bar = np.linalg.inv(L_bar)
    J_bar = 0.5 * (J_bar + J_bar.T)
    weight = gamma_design if lmis.weight == "paper" else 1.0
    form_aug = StandardForm.from_plant(aug, ("z_d", "w_d"), performance, "y_a", "u_a")
    step4 = solve_controller_lmi(form_aug, X_cl, weight * L_bar, weight * J_bar, gamma_design,
                                 lmis.stats)
    n, Omega = f.n, step4.Omega
    controller = ScheduledController(Omega[:n, :n], Omega[:n, n:], Omega[n:, :n], Omega[n:, n:],
                                     f.py, f.mu, channel.renamed("z_Kr", "w_Kr"))
    return controller, step4, X_cl, L_bar


def _controller_well_posedness(controller: ScheduledController, radius: float) -> WellPosedness:
    """:math:`I - D_{Krr}\\Delta` on the certified range; raises if singular."""
    controller_wp = controller.well_posedness(radius)
    if not controller_wp.well_posed:
        raise VerificationError(
            f"the scheduled controller is not well posed on |δ| <= {radius:.4g}: I - D_Krr Δ "
            f"is singular at {controller_wp.worst_values}; increase the back-off"
        )
    return controller_wp


def _condition_numbers(solution: ProjectedSolution, X_cl: np.ndarray, L_bar: np.ndarray) -> dict:
    matrices = {"X": solution.X, "Y": solution.Y, "X_cl": X_cl, "L3": solution.L,
                "J3": solution.J, "L_bar": L_bar}
    return {name: float(np.linalg.cond(M)) for name, M in matrices.items()}


def _check_options(form: str, backoff: float) -> None:
    if form not in FORMS:
        raise ValueError(f"form must be one of {FORMS}; got {form!r}")
    if not backoff >= 1:
        raise ValueError(f"backoff must be >= 1; got {backoff}")


def _frozen_check(plant: GeneralizedPlant, controller: ScheduledController, gamma: float,
                  points: int | None, radius: float, performance, measurement,
                  control) -> FrozenGridCheck:
    """:func:`frozen_grid_check` over the certified range; raises if it fails."""
    frozen = frozen_grid_check(plant, controller, gamma, points=points, radius=radius,
                               performance=performance, measurement=measurement,
                               control=control)
    if not frozen.passed:
        raise VerificationError(
            f"the rebuilt scheduled controller fails the frozen-parameter check: "
            f"{frozen.describe()}; increase the back-off"
        )
    return frozen


def lft_synthesis(plant: GeneralizedPlant, *,
                  performance: tuple[str, str] = ("z", "w"), measurement: str = "y",
                  control: str = "u", form: str = "normalized",
                  backoff: float = DEFAULT_BACKOFF, gamma: float | None = None,
                  points: int | None = None, verify: bool = True) -> LftDesign:
    """LFT gain-scheduled H∞ controller for ``plant`` by Theorem 1 and Steps 2-5.

    Parameters
    ----------
    plant : GeneralizedPlant
        With its parameter channel in ``plant.scheduling`` (signals ``(z_r, w_r)``,
        ``w_r = Δ(δ(p)) z_r``, the parameters' declared ranges and repetitions; e.g. from
        :meth:`~hinfblocks.synthesis.lpv.lft.ParameterLFT.generalized_plant`), performance
        channel ``(z, w)``, measurement ``y`` and control ``u`` (:math:`D_{yu} = 0`).
    form : {"normalized", "paper"}
        See the module docstring.
    backoff, gamma : float
        ``design_level = backoff * gamma_optimal`` (≥ 1; 1.05-1.1 gives a well-conditioned
        reconstruction), or the explicit design γ ``gamma``.
    points : int, optional
        Frozen-grid points per parameter (default 41 for one varying parameter, 9 otherwise).
    verify : bool
        Run the frozen-grid check (raises :class:`VerificationError` on failure).

    Raises
    ------
    ValueError
        A plant without ``scheduling`` (the message says how to state the ranges), blocks
        that do not match it, a plant LFT not well posed on the range, a bad ``form`` or
        ``backoff``.
    SynthesisError
        ``gamma`` below the optimum (the message gives it); solver failure.
    VerificationError
        The rebuilt controller fails LMI (20) or the frozen-parameter check.

    Examples
    --------
    :math:`\\dot x = p x + w_1 + u`, :math:`z = [x; u]`, :math:`y = x + w_2`,
    :math:`p \\in [0, 2]` (normalized: :math:`p = 1 + \\delta`):

    >>> plant = GeneralizedPlant.from_blocks(
    ...     [[1.0]], B={"w_r": [[1.0]], "w": [[1.0, 0.0]], "u": [[1.0]]},
    ...     C={"z_r": [[1.0]], "z": [[1.0], [0.0]], "y": [[1.0]]},
    ...     D={("z", "u"): [[0.0], [1.0]], ("y", "w"): [[0.0, 1.0]]},
    ...     inputs=[("w_r", 1), ("w", 2), ("u", 1)], outputs=[("z_r", 1), ("z", 2), ("y", 1)],
    ...     scheduling=ParameterChannel({"p": (0.0, 2.0)}, (1,)))
    >>> design = lft_synthesis(plant, backoff=1.1)
    >>> design.certified, design.verified_value <= design.design_level
    (True, True)
    >>> design.frozen.parameters[[0, -1], 0].tolist()
    [0.0, 2.0]
    """
    start = time.perf_counter()
    _check_options(form, backoff)
    channel = plant_scheduling(plant, "the LFT synthesis")
    f = StandardForm.from_plant(plant, (channel.output, channel.input), performance,
                                measurement, control)
    plant_wp = _plant_well_posedness(f, channel)
    lmis = ProjectedLmis(f, groups=channel.groups, weight=form)
    gamma_opt = _optimal_gamma(lmis, f, channel)
    gamma_design = design_gamma(gamma_opt, backoff, gamma, f"Theorem 1 ({form} form)")
    solution = lmis.central(max(gamma_design, gamma_opt), "Theorem 1: central solution")
    aug = augmented_plant(plant, performance, measurement, control)
    controller, step4, X_cl, L_bar = _scheduled_controller(lmis, solution, aug, gamma_design,
                                                           performance, channel)
    radius = 1.0 if form == "normalized" else 1.0 / gamma_design
    controller_wp = _controller_well_posedness(controller, radius)
    verify_start = time.perf_counter()
    frozen = _frozen_check(plant, controller, gamma_design, points, radius, performance,
                           measurement, control) if verify else None
    end = time.perf_counter()
    closed = scheduled_closed_loop(plant, controller, performance, measurement, control)
    return _lft_design(controller, closed, frozen, lmis.stats, step4, end - start,
                       end - verify_start, gamma_opt=gamma_opt, gamma_design=gamma_design,
                       form=form, radius=radius, controller_wp=controller_wp, plant_wp=plant_wp,
                       conditions=_condition_numbers(solution, X_cl, L_bar), X_cl=X_cl,
                       L_bar=L_bar, channel=channel)


def _lft_design(controller: ScheduledController, closed: GeneralizedPlant,
                frozen: FrozenGridCheck | None, stats: SolverStats, step4: ControllerLmiSolution,
                design_time: float, verify_time: float, *, gamma_opt: float, gamma_design: float,
                form: str, radius: float, controller_wp: WellPosedness,
                plant_wp: WellPosedness, conditions: dict, X_cl: np.ndarray,
                L_bar: np.ndarray, channel: ParameterChannel) -> LftDesign:
    """Assemble the :class:`LftDesign` (verdicts, nominal poles and notes)."""
    nominal = closed.system  # w_d = 0: the loop at the center δ = 0
    notes = []
    if frozen is None:
        notes.append("frozen-parameter check skipped (verify=False): not certified")
    if form == "paper":
        notes.append(f"the paper's form certifies |δ| <= 1/γ = {radius:.4g} only")
    stable = bool(np.all(np.isfinite(frozen.norms))) if frozen is not None \
        else nominal.is_stable()
    return LftDesign(
        controller=controller, method=f"LFT gain scheduling ({form} form, projected LMIs)",
        design_level=gamma_design,
        verified_value=frozen.worst_norm if frozen is not None else float("nan"),
        certified=frozen is not None, stable=stable, poles=nominal.poles(), solver_stats=stats,
        design_time=design_time, closed_loop=closed, notes=tuple(notes), gamma_optimal=gamma_opt,
        form=form, certified_radius=radius, frozen=frozen,
        controller_lmi_max_eigenvalue=step4.max_eigenvalue,
        controller_well_posedness=controller_wp, plant_well_posedness=plant_wp,
        condition_numbers=conditions, lyapunov=X_cl, scaling=L_bar, verify_time=verify_time,
        scheduling=channel)


def scheduled_closed_loop(plant: GeneralizedPlant, controller: ScheduledController,
                          performance: tuple[str, str] = ("z", "w"), measurement: str = "y",
                          control: str = "u") -> GeneralizedPlant:
    """The LFT closed loop :math:`F_l(P_a, K)` with its scheduling channel, by signal names.

    Inputs ``[("w_d", 2k), ("w", m)]``, outputs ``[("z_d", 2k), ("z", p)]`` with
    ``w_d = [w_r; w_Kr]``, ``z_d = [z_r; z_Kr]``: closing
    ``lft_upper(loop, block_diag(Δ, Δ), "z_d", "w_d")`` with
    ``Δ = plant.scheduling.delta(values)`` gives the frozen closed loop at the raw
    ``values``, and its state matrix is the nominal (center, :math:`\\delta = 0`) loop's.
    """
    _check_controller_parameters(plant, controller)
    aug = augmented_plant(plant, performance, measurement, control)
    return lft_lower(aug, controller.lti, "y_a", "u_a")


def _check_controller_parameters(plant: GeneralizedPlant, controller: ScheduledController):
    channel = plant_scheduling(plant, "closing a scheduled controller")
    theirs = controller.scheduling
    if (theirs.parameters, theirs.repetitions) != (channel.parameters, channel.repetitions):
        raise ValueError(
            f"the controller is scheduled on {theirs.ranges} with repetitions "
            f"{theirs.repetitions}, the plant on {channel.ranges} with {channel.repetitions}"
        )


def augmented_closed_loop(plant: GeneralizedPlant, controller: ScheduledController,
                          performance: tuple[str, str] = ("z", "w"), measurement: str = "y",
                          control: str = "u") -> StateSpace:
    """:math:`F_l(P_a, K)` from ``[w_r, w_Kr, w]`` to ``[z_r, z_Kr, z]`` (for scaled analysis)."""
    _check_controller_parameters(plant, controller)
    aug = augmented_plant(plant, performance, measurement, control)
    form_aug = StandardForm.from_plant(aug, ("z_d", "w_d"), performance, "y_a", "u_a")
    Omega = np.block([[controller.AK, controller.BK], [controller.CK, controller.DK]])
    return form_aug.closed_loop(Omega)


def augmented_groups(channel: ParameterChannel) -> np.ndarray:
    """Parameter index of each channel of ``[z_r, z_Kr]`` (both carry Δ)."""
    return np.concatenate([channel.groups, channel.groups])


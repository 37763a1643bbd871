"""``hinfblocks reproduce arm``: the reproduction report of Yu & Chen (2002), sections 3-4.

Writes ``arm_report.md``, ``arm_report.json``, ``arm_fig4_paper.png`` and
``arm_fig4_sweep.png`` into ``--out`` (checked first, written atomically); progress on
stderr. JSON keys (public):
``gamma`` (ours, the paper's, the DC lower bound by r, the paper's literal
form and what it certifies, whether each form refuses the paper's γ), ``lti`` (robust and
nominal LTI γ, ratio), ``simulation`` (per manoeuvre and controller: metrics and r range),
``exact_vs_approximate``, ``backoff_conditioning``, ``slow_poles``,
``sweep_velocity_terms`` (per controller: joint RMS from Drake, from SciPy with and without
the velocity terms h of eq. (1), the joint-1 error h causes and its cross term, h₁'s size,
the frozen torque sensitivity at r = 0), ``paper_typos``, ``settings``.

The numbers come from :mod:`hinfblocks.synthesis.models.arm` (designs, bounds, studies) and
the Drake experiment of :mod:`hinfblocks.diagrams.arm_loop`; the Markdown is generated from
the JSON alone.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from ...diagrams.arm_loop import ArmManoeuvre, simulate_arm, sweep_manoeuvre
from ...synthesis.lpv.synthesis import lft_synthesis
from ...synthesis.lpv.verify import frozen_closed_loop, frozen_grid_check
from ...synthesis.models.arm.analysis import R_SPLIT, reference_r_range, velocity_term_study
from ...synthesis.models.arm.bounds import dc_lower_bound, dc_lower_bound_over_range
from ...synthesis.models.arm.design import (
    DEFAULT_ARM_BACKOFF,
    PAPER_GAMMA,
    ArmDesigns,
    design_arm,
    rejects_gamma,
)
from ...synthesis.models.arm.model import ArmParameters
from ...synthesis.models.arm.plant import PAPER_Q, PAPER_RHO, arm_generalized_plant
from ..arm_plots import plot_arm_runs
from ..commands.arm_design import joint_table
from ..output import OutputFiles

#: Back-offs at which the reconstruction's conditioning is reported.
BACKOFFS = (1.001, 1.01, 1.05, 1.1)

#: Frozen r at which the closed-loop poles are listed.
POLE_R = (-1.0, 0.0, 1.0)

#: Frozen r at which the DC lower bound is tabulated.
DC_BOUND_R = (-1, -0.5, 0, 0.5, 1)

#: The files written into ``--out``.
OUTPUT_NAMES = ("arm_report.md", "arm_report.json", "arm_fig4_paper.png", "arm_fig4_sweep.png")

PAPER_TYPOS = [
    "(9): the bottom row of K(s) should read [D_Kr1 D_Krr] (printed [D_K1 D_K1r]).",
    "(10): (I - D_Krr(t))^-1 should be (I - D_Krr r(t))^-1, and the last block "
    "[C_Kr D_K1r] should be [C_Kr D_Kr1].",
    "(12) row 3 / (13) row 2: D_r1 printed where D_1r belongs (the z-row coupling to w_r).",
    "(19): C-bar = [[I, 0], [C2-bar, 0]] should be [[0, I], [C2-bar, 0]] for the closed-loop "
    "state [x; x_K] (the paper's form would feed x, not x_K, to the controller state).",
    "Proof of Theorem 1: B_3 printed for B_r, and (27) X_cl T_2 = T_1 should be X_cl T_1 = T_2 "
    "(with T_1 = [X I; M^T 0], T_2 = [I Y; 0 N^T]).",
    "(12)-(13) carry γ J_3 and γ L_3: bilinear in γ and certifying |r| <= 1/γ, not |r| <= 1.",
]


def progress(message: str):
    print(f"[reproduce arm] {message}", file=sys.stderr, flush=True)


# -- the numbers ------------------------------------------------------------------------------
def _settings(params: ArmParameters, frozen_points: int) -> dict:
    return {"q": list(PAPER_Q), "rho": list(PAPER_RHO),
            "parameters": {"a": params.a, "b": params.b, "c": params.c},
            "backoff": DEFAULT_ARM_BACKOFF, "frozen_points": frozen_points}


def _gamma_section(approx: ArmDesigns, paper_form) -> dict:
    scheduled = approx.scheduled
    bound, bound_r = dc_lower_bound_over_range(False)
    return {
        "ours_optimal": scheduled.gamma_optimal,
        "ours_design": scheduled.design_level,
        "frozen_worst_norm": scheduled.frozen.worst_norm,
        "paper": PAPER_GAMMA,
        "dc_lower_bound": bound, "dc_lower_bound_r": bound_r,
        "dc_lower_bound_by_r": {f"{r:g}": dc_lower_bound(r) for r in DC_BOUND_R},
        "paper_form_optimal": paper_form.gamma_optimal,
        "paper_form_certified_radius": paper_form.certified_radius,
        "paper_gamma_certified_radius_if_feasible": 1.0 / PAPER_GAMMA,
        "paper_gamma_rejected": {"normalized": rejects_gamma(scheduled),
                                 "paper": rejects_gamma(paper_form)},
    }


def _lti_section(approx: ArmDesigns) -> dict:
    robust = approx.robust
    return {
        "robust_gamma": robust.gamma_optimal, "robust_frozen_worst_norm": robust.frozen.worst_norm,
        "robust_bound": robust.bound_statement(), "robust_scaling": robust.scaling.tolist(),
        "robust_scalings_evaluated": robust.search.evaluations,
        "robust_grid_scalings": robust.search.grid_evaluations,
        "robust_identity_scaling_gamma": robust.search.identity_gamma,
        "robust_search_time_s": robust.search.time_s, "nominal_gamma_r0": approx.nominal_gamma,
        "ratio_robust_to_scheduled": robust.gamma_optimal / approx.scheduled.gamma_optimal,
    }


def _exact_section(approx: ArmDesigns, exact: ArmDesigns, params: ArmParameters) -> dict:
    """The approximate design checked on the exact plant, and both designs' γ."""
    scheduled = approx.scheduled
    cross = frozen_grid_check(arm_generalized_plant(exact=True), scheduled.controller,
                              scheduled.design_level)
    return {
        "gamma_optimal_approximate": scheduled.gamma_optimal,
        "gamma_optimal_exact": exact.scheduled.gamma_optimal,
        "robust_lti_gamma_approximate": approx.robust.gamma_optimal,
        "robust_lti_gamma_exact": exact.robust.gamma_optimal,
        "approximate_controller_on_exact_plant_worst_frozen_norm": cross.worst_norm,
        "approximate_controller_on_exact_plant_stable": bool(np.all(np.isfinite(cross.norms))),
        "exact_controller_worst_frozen_norm": exact.scheduled.frozen.worst_norm,
        "approx_relative_input_error": params.coupling_ratio,
    }


def _conditioning_section(plant) -> list[dict]:
    rows = []
    for backoff in BACKOFFS:
        d = lft_synthesis(plant, backoff=backoff)
        rows.append({"backoff": backoff, "gamma_design": d.design_level,
                     "frozen_worst_norm": d.frozen.worst_norm,
                     "lmi20_max_eigenvalue": d.controller_lmi_max_eigenvalue,
                     **{f"cond_{k}": v for k, v in d.condition_numbers.items()}})
    return rows


def _slow_poles(plant, controllers: dict) -> dict:
    """Spectral abscissa of each controller's loop frozen at each r of :data:`POLE_R`."""
    return {f"{kind}, r = {r:g}":
            float(frozen_closed_loop(plant, controller, {"r": r}).spectral_abscissa())
            for kind, controller in controllers.items() for r in POLE_R}


def _simulations(plant, controllers: dict, outputs: OutputFiles) -> tuple[dict, dict, dict]:
    """``(simulation, figures, sweep_velocity_terms)``: both manoeuvres in Drake, their
    figures, and the velocity-term study of the sweep (SciPy)."""
    simulation, figures, velocity = {}, {}, {}
    for manoeuvre in (ArmManoeuvre(), sweep_manoeuvre()):
        progress(f"simulating the {manoeuvre.name} manoeuvre (both controllers)")
        runs = {kind: simulate_arm(controllers[kind], manoeuvre) for kind in ("lpv", "lti")}
        simulation[manoeuvre.name] = {
            "reference_r_range": reference_r_range(manoeuvre),
            "initial_state": list(manoeuvre.initial_state),
            **{k: v.to_dict() for k, v in runs.items()}}
        name = f"arm_fig4_{manoeuvre.name}.png"
        plot_arm_runs({"LFT gain-scheduled": runs["lpv"], "robust LTI": runs["lti"]},
                      outputs.path(name),
                      f"Arm, {manoeuvre.name} manoeuvre: LFT gain-scheduled vs robust LTI H∞")
        figures[manoeuvre.name] = str(outputs.targets[name])
        if manoeuvre.name == "sweep":
            progress("sweep: SciPy with and without the velocity terms h of eq. (1)")
            velocity = {kind: {"rms_drake": [j.rms_error for j in runs[kind].joints],
                               "max_abs_torque_Nm": [j.max_abs_torque for j in runs[kind].joints],
                               **velocity_term_study(plant, controllers[kind], manoeuvre)}
                        for kind in ("lpv", "lti")}
    return simulation, figures, velocity


def run(args) -> dict:
    outputs = OutputFiles(args.out, OUTPUT_NAMES)
    start = time.perf_counter()
    params = ArmParameters()
    designs = {}
    for exact in (False, True):
        name = "exact" if exact else "approximate"
        progress(f"designing on the {name} LFT (scheduled + robust LTI search over L)")
        designs[name] = design_arm(exact, DEFAULT_ARM_BACKOFF, progress=progress)
    approx = designs["approximate"]
    plant = arm_generalized_plant(exact=False)
    controllers = {"lpv": approx.scheduled.controller, "lti": approx.robust.controller}
    progress("paper's literal form (12)-(15): bisection on γ")
    paper_form = lft_synthesis(plant, form="paper", backoff=DEFAULT_ARM_BACKOFF)
    report = {"settings": _settings(params, len(approx.scheduled.frozen.norms)),
              "gamma": _gamma_section(approx, paper_form), "lti": _lti_section(approx)}
    progress("cross-checking the approximate design on the exact plant")
    report["exact_vs_approximate"] = _exact_section(approx, designs["exact"], params)
    progress("conditioning against back-off")
    report["backoff_conditioning"] = _conditioning_section(plant)
    report["slow_poles"] = _slow_poles(
        plant, {"scheduled": controllers["lpv"], "robust LTI": controllers["lti"]})
    with outputs:
        report["simulation"], report["figures"], report["sweep_velocity_terms"] = \
            _simulations(plant, controllers, outputs)
        report["paper_typos"] = PAPER_TYPOS
        report["elapsed_s"] = time.perf_counter() - start
        outputs.write_json("arm_report.json", report, indent=2)
        outputs.write_text("arm_report.md", format_report(report))
    progress(f"done in {report['elapsed_s']:.1f} s: {outputs.targets['arm_report.md']}")
    return report


# -- the prose --------------------------------------------------------------------------------
def _verdict_sweep(sim: dict) -> str:
    lpv, lti = sim["lpv"]["joints"], sim["lti"]["joints"]
    better = [lpv[j]["rms_error_rad"] < lti[j]["rms_error_rad"] for j in range(2)]
    gains = [100 * (1 - lpv[j]["rms_error_rad"] / lti[j]["rms_error_rad"]) for j in range(2)]
    if all(better):
        return (f"the scheduled controller tracks better on both joints (RMS error "
                f"{gains[0]:.0f}% and {gains[1]:.0f}% lower)")
    if not any(better):
        return ("the scheduled controller does NOT track better than the robust LTI one here "
                f"(RMS error changes {-gains[0]:+.0f}%, {-gains[1]:+.0f}%)")
    return (f"mixed: RMS error {gains[0]:+.0f}% (joint 1), {gains[1]:+.0f}% (joint 2) lower with "
            "scheduling")


def _word(ours: float, theirs: float) -> str:
    return "better" if ours < theirs else "worse"


def _h1_sentences(lpv: dict) -> str:
    return (
        "What the LPV model leaves out is the velocity term "
        f"h₁ = −b θ̇₂² sin(θ2 − θ1) of eq. (1): on the sweep it reaches {lpv['h1_max_Nm']:.2f} "
        f"N·m at t = {lpv['h1_peak_time_s']:.1f} s (r = {lpv['h1_peak_r']:.2f}), RMS "
        f"{lpv['h1_rms_Nm']:.2f} overall, {lpv['h1_rms_over_r_abs_below_half_Nm']:.2f} while "
        f"|r| < {R_SPLIT:g} and {lpv['h1_rms_over_r_abs_above_half_Nm']:.2f} while "
        f"|r| ≥ {R_SPLIT:g} (peak control torque {max(lpv['max_abs_torque_Nm']):.2f} N·m). ")


def _sensitivity_text(lpv: dict, lti: dict) -> str:
    """``|θ1/τ1|`` of both loops at each frequency of the study."""
    parts = []
    for i, (label, value) in enumerate(lpv["torque_sensitivity_r0"].items()):
        where = "DC" if i == 0 and label.startswith("0 ") else label
        parts.append(f"{value:.2f} vs {lti['torque_sensitivity_r0'][label]:.2f}"
                     + (" rad/(N·m)" if i == 0 else "") + f" at {where}")
    return ", ".join(parts)


def _velocity_paragraph(v: dict) -> str:
    lpv, lti = v["lpv"], v["lti"]
    plain = [lpv["rms_without_velocity_terms"], lti["rms_without_velocity_terms"]]
    anti = lti["joint1_cross_term_rad2"] < min(0.0, lpv["joint1_cross_term_rad2"])
    return (
        "Why joint 1 differs here (investigated). The loop is not at fault: a SciPy "
        "integration of the same equations gives joint-1 RMS "
        f"{lpv['rms_scipy'][0]:.4f} (LPV) and {lti['rms_scipy'][0]:.4f} (LTI) against Drake's "
        f"{lpv['rms_drake'][0]:.4f} and {lti['rms_drake'][0]:.4f}, and the Drake block is tested "
        "against F_l(K, r) of eq. (10). " + _h1_sentences(lpv)
        + f"Without h the scheduled controller tracks joint 1 {_word(plain[0][0], plain[1][0])}: "
        f"RMS {plain[0][0]:.4f} vs {plain[1][0]:.4f}. The joint-1 error h causes is "
        f"{lpv['joint1_rms_error_caused_by_h']:.3f} (LPV) vs "
        f"{lti['joint1_rms_error_caused_by_h']:.3f} rad RMS (frozen torque sensitivity "
        f"|θ1/τ1| at r = 0: {_sensitivity_text(lpv, lti)} — no integral action in either "
        "loop, both slow); its cross term with the rest of the error is "
        f"{lpv['joint1_cross_term_rad2']:+.3f} (LPV) and {lti['joint1_cross_term_rad2']:+.3f} "
        "rad² (LTI)"
        + (", i.e. for the LTI loop h happens to cancel part of the tracking error. "
           if anti else ". ")
        + f"Joint 2 without h: {plain[0][1]:.3f} (LPV) vs {plain[1][1]:.3f} rad "
        f"({_word(plain[0][1], plain[1][1])} with scheduling). The H∞ criterion weights θ, θ̇ "
        "and τ, not tracking (the reference is not an input of the design), so a lower γ need "
        "not mean better tracking."
    )


def _rejection_line(g: dict) -> str:
    rejected = g["paper_gamma_rejected"]
    if all(rejected.values()):
        return f"- Both forms reject γ = {g['paper']} with 'below the feasible optimum'."
    accepted = [form for form, refused in rejected.items() if not refused]
    return f"- γ = {g['paper']} is accepted by the {' and '.join(accepted)} form."


def _gamma_markdown(r: dict) -> list[str]:
    g, s = r["gamma"], r["settings"]
    by_r = g["dc_lower_bound_by_r"]
    dc_verdict = ("unreachable" if g["paper"] < g["dc_lower_bound"]
                  else "not excluded by this bound")
    return [
        "## γ: ours against the paper's",
        "",
        f"- Paper: optimal γ = {g['paper']} (mincx on (12)-(15)).",
        f"- Ours, Theorem 1 in the form that certifies |r| ≤ 1 (weight 1 on the parameter "
        f"channel, linear in γ): **γ_opt = {g['ours_optimal']:.4f}**; design γ "
        f"{g['ours_design']:.4f}; worst frozen-r H∞ norm on {s['frozen_points']} points "
        f"{g['frozen_worst_norm']:.4f}.",
        "- DC lower bound (any stabilizing controller): the arm is a double integrator with w "
        "entering as acceleration (B1 = [0; I]), so at DC θ̇ = 0, B(r)u + w = 0 and "
        "u(0) = -B(r)^-1 w; the torque rows of z alone give ||T_zw||∞ ≥ "
        "σmax(diag(√ρ) B(r)^-1):",
        "",
        "| r | " + " | ".join(by_r) + " |",
        "|---|" + "---|" * len(by_r),
        "| bound | " + " | ".join(f"{v:.4f}" for v in by_r.values()) + " |",
        "",
        f"  At r = 0 the bound is {math.sqrt(s['rho'][0]):g}·a = {by_r['0']:.4f}; over |r| ≤ 1 "
        f"it is {g['dc_lower_bound']:.4f}. **γ = {g['paper']} is {dc_verdict}** for the plant "
        "and weights as printed.",
        f"- The paper's literal form (γJ3, γL3) is bilinear in γ; by bisection its optimum is "
        f"{g['paper_form_optimal']:.4f}, and what it certifies is |r| ≤ 1/γ (= "
        f"{g['paper_form_certified_radius']:.4f} at the design γ, {s['backoff']:g}·γ_opt;"
        f" even γ = {g['paper']} would certify only "
        f"|r| ≤ {g['paper_gamma_certified_radius_if_feasible']:.4f}).",
        _rejection_line(g),
        "",
    ]


def _lti_markdown(r: dict) -> list[str]:
    g, lti = r["gamma"], r["lti"]
    k = len(lti["robust_scaling"])
    return [
        "## Scheduled against LTI",
        "",
        f"- Robust LTI (r unmeasured, one LTI controller, constant scaling L on the parameter "
        f"channel): {lti['robust_bound']}. L found: "
        f"{np.round(lti['robust_scaling'], 4).tolist()} (γ at L = I: "
        f"{lti['robust_identity_scaling_gamma']:.2f}; the overall size of L matters, so the "
        f"search is over all {k * (k + 1) // 2} entries). Worst frozen norm "
        f"{lti['robust_frozen_worst_norm']:.4f}. The robust LTI optimum lies between the "
        f"scheduled γ_opt {g['ours_optimal']:.4f} (an LTI controller is a scheduled one that "
        f"ignores r) and this value.",
        f"- Scheduled γ_opt is **{100 * (1 - 1 / lti['ratio_robust_to_scheduled']):.0f}% lower** "
        f"(robust LTI / scheduled = {lti['ratio_robust_to_scheduled']:.3f}).",
        f"- Nominal LTI optimum at r = 0 (no robustness): {lti['nominal_gamma_r0']:.4f}.",
        "",
    ]


def _simulation_markdown(r: dict) -> list[str]:
    lines = ["## Simulation (Drake; the arm of eq. 1, not the linearization)", ""]
    for name, sim in r["simulation"].items():
        lines += [f"### {name} manoeuvre (initial state {sim['initial_state']})", "",
                  f"Reference r = cos(θ2d − θ1d) range: [{sim['reference_r_range'][0]:.3f}, "
                  f"{sim['reference_r_range'][1]:.3f}].", ""]
        for kind in ("lpv", "lti"):
            s = sim[kind]
            lines += [f"{kind.upper()}: simulated r in [{s['r_range'][0]:.3f}, "
                      f"{s['r_range'][1]:.3f}], {s['realtime_factor']:.0f}x real time", "",
                      "```", joint_table(s["joints"]), "```", ""]
        lines += [f"Finding: {_verdict_sweep(sim)}.", ""]
        if name == "sweep" and r.get("sweep_velocity_terms"):
            lines += [_velocity_paragraph(r["sweep_velocity_terms"]), ""]
    return lines


def _exact_markdown(r: dict) -> list[str]:
    ex = r["exact_vs_approximate"]
    return [
        "## Exact against approximate LFT (M_e ≈ ac)",
        "",
        f"- Approximation's relative input-matrix error b²/(ac) = "
        f"{ex['approx_relative_input_error']:.4f}.",
        f"- γ_opt: approximate {ex['gamma_optimal_approximate']:.4f}, exact "
        f"{ex['gamma_optimal_exact']:.4f} (the approximation costs "
        f"{100 * (ex['gamma_optimal_approximate'] / ex['gamma_optimal_exact'] - 1):.1f}% in γ); "
        f"robust LTI: approximate {ex['robust_lti_gamma_approximate']:.4f}, exact "
        f"{ex['robust_lti_gamma_exact']:.4f}.",
        f"- The approximate design on the exact plant at frozen r: worst H∞ norm "
        f"{ex['approximate_controller_on_exact_plant_worst_frozen_norm']:.4f} (stable: "
        f"{ex['approximate_controller_on_exact_plant_stable']}); the exact design's own "
        f"{ex['exact_controller_worst_frozen_norm']:.4f}.",
        "",
    ]


def _conditioning_markdown(r: dict) -> list[str]:
    lines = [
        "## Back-off and conditioning of the reconstruction",
        "",
        "| back-off | design γ | worst frozen | LMI (20) λmax | cond X_cl | cond L̄ | cond Y |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in r["backoff_conditioning"]:
        lines.append(f"| {row['backoff']} | {row['gamma_design']:.4f} | "
                     f"{row['frozen_worst_norm']:.4f} | {row['lmi20_max_eigenvalue']:.2e} | "
                     f"{row['cond_X_cl']:.3g} | {row['cond_L_bar']:.3g} | {row['cond_Y']:.3g} |")
    return lines + [""]


def format_report(r: dict) -> str:
    """The Markdown report, generated from the JSON report ``r`` alone."""
    lines = ["# Yu & Chen (2002): LFT gain-scheduled H∞ control of a two-link arm — reproduction",
             ""]
    lines += _gamma_markdown(r) + _lti_markdown(r) + _simulation_markdown(r)
    lines += _exact_markdown(r) + _conditioning_markdown(r)
    lines += ["## Slow closed-loop poles (largest real part at frozen r)", ""]
    lines += [f"- {k}: {v:.4f}" for k, v in r["slow_poles"].items()]
    lines += ["", "## Typos found in the paper", ""] + [f"- {t}" for t in r["paper_typos"]]
    lines += ["", "Figures: " + ", ".join(r["figures"].values()), ""]
    return "\n".join(lines)


def register(groups) -> None:
    parser = groups["reproduce"].add_parser(
        "arm", help="Yu & Chen (2002): γ, scheduled vs LTI, Fig. 4, exact vs approximate LFT",
        description="Reproduce the arm paper's results with our verified designs.")
    parser.add_argument("--out", default="results", help="output folder (default ./results)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run, format=format_report, output_names=OUTPUT_NAMES)

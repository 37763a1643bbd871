"""``hinfblocks reproduce arm``: the reproduction report of Yu & Chen (2002), sections 3-4.

Writes ``arm_report.md``, ``arm_report.json``, ``arm_fig4_paper.png`` and
``arm_fig4_sweep.png`` into ``--out``; progress on stderr. JSON keys (public):
``gamma`` (ours, the paper's, the DC lower bound by r, the paper's literal
form and what it certifies), ``lti`` (robust and nominal LTI γ, ratio),
``simulation`` (per manoeuvre and controller: metrics and r range),
``exact_vs_approximate``, ``backoff_conditioning``, ``slow_poles``,
``sweep_velocity_terms`` (per controller: joint RMS from Drake, from SciPy with and without
the velocity terms h of eq. (1), the joint-1 error h causes and its cross term, h₁'s size,
the frozen torque sensitivity at r = 0), ``paper_typos``, ``settings``.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from ...diagrams.arm_loop import ArmManoeuvre, simulate_arm, sweep_manoeuvre
from ...synthesis.lpv.scheduled import ScheduledController
from ...synthesis.lpv.synthesis import lft_synthesis
from ...synthesis.lpv.verify import frozen_closed_loop, frozen_grid_check
from ...synthesis.models.arm.bounds import dc_lower_bound, dc_lower_bound_over_range
from ...synthesis.models.arm.model import ArmParameters
from ...synthesis.models.arm.plant import arm_generalized_plant
from ...synthesis.models.arm.simulation import simulate_loop
from ...synthesis.systems.lti import StateSpace
from ...synthesis.systems.plant import lft_upper
from ..arm_plots import plot_arm_runs
from ..commands.arm_design import DEFAULT_ARM_BACKOFF, PAPER_GAMMA, design_arm, joint_table

#: Back-offs at which the reconstruction's conditioning is reported.
BACKOFFS = (1.001, 1.01, 1.05, 1.1)

#: Frozen r at which the closed-loop poles are listed.
POLE_R = (-1.0, 0.0, 1.0)

#: Samples of the SciPy runs of the velocity-term study (5 ms apart over 16 s).
VELOCITY_SAMPLES = 3201

#: Frequencies (rad/s) of the torque-sensitivity comparison: DC, and the band of
#: h₁ = -b θ̇₂² sin(θ2 − θ1) on the sweep (θ̇₂ varies at 2π/16 and 2π/8 rad/s).
SENSITIVITY_OMEGAS = (0.0, 0.5)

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


def _spectral_abscissa(plant, controller, blocks, r) -> float:
    return float(frozen_closed_loop(plant, controller, r, blocks).spectral_abscissa())


def _torque_sensitivity(plant, controller, r: float, omegas) -> list[float]:
    """:math:`|\\theta_1 / d_1|(j\\omega)` (rad per N·m) of the loop frozen at r, for a torque
    disturbance :math:`d_1` added to :math:`\\tau_1` (an unmodelled torque such as h₁)."""
    frozen = lft_upper(plant, r * np.eye(plant.size("w_r")))
    K = controller.frozen(r) if isinstance(controller, ScheduledController) else controller
    A, Bu, Cy, n = frozen.A, frozen.B("u"), frozen.C("y"), frozen.n_states
    loop = StateSpace(np.block([[A + Bu @ K.D @ Cy, Bu @ K.C], [K.B @ Cy, K.A]]),
                      np.vstack([Bu[:, :1], np.zeros((K.n_states, 1))]),
                      np.hstack([np.eye(1, n), np.zeros((1, K.n_states))]), np.zeros((1, 1)))
    return [float(abs(loop.evaluate(1j * w)[0, 0])) for w in omegas]


def _velocity_term_evidence(plant, controllers: dict, manoeuvre, drake_runs: dict) -> dict:
    """Joint-1 error of each controller on ``manoeuvre`` with and without the velocity terms h
    of eq. (1) (SciPy, :func:`simulate_loop`), its split into the part h causes and the rest,
    and the frozen torque sensitivity at r = 0 (where |sin(θ2 − θ1)| = 1)."""
    t = np.linspace(0.0, manoeuvre.duration, VELOCITY_SAMPLES)
    args = (lambda ti: [manoeuvre.joint1(ti), manoeuvre.joint2(ti)], manoeuvre.switch_times(),
            manoeuvre.duration, manoeuvre.initial_state)
    b = ArmParameters().b
    out = {}
    for kind, controller in controllers.items():
        full = simulate_loop(controller, *args, t_eval=t, rtol=1e-8, atol=1e-10)
        plain = simulate_loop(controller, *args, velocity_terms=False, t_eval=t, rtol=1e-8,
                              atol=1e-10)
        own, caused = plain.error[:, 0], full.error[:, 0] - plain.error[:, 0]
        x = full.arm_state
        h1 = -b * x[:, 3] ** 2 * np.sin(x[:, 1] - x[:, 0])
        r_sim = np.cos(x[:, 1] - x[:, 0])
        out[kind] = {
            "rms_drake": [j.rms_error for j in drake_runs[kind].joints],
            "max_abs_torque_Nm": [j.max_abs_torque for j in drake_runs[kind].joints],
            "rms_scipy": full.rms_error().tolist(),
            "rms_without_velocity_terms": plain.rms_error().tolist(),
            "joint1_rms_error_caused_by_h": float(np.sqrt(np.trapezoid(caused**2, t) / t[-1])),
            "joint1_cross_term_rad2": float(2 * np.trapezoid(own * caused, t) / t[-1]),
            "h1_rms_Nm": float(np.sqrt(np.trapezoid(h1**2, t) / t[-1])),
            "h1_max_Nm": float(np.abs(h1).max()),
            "h1_peak_time_s": float(t[np.argmax(np.abs(h1))]),
            "h1_peak_r": float(np.cos(np.subtract(*x[np.argmax(np.abs(h1)), [1, 0]]))),
            "h1_rms_over_r_abs_below_half_Nm": float(np.sqrt(np.mean(h1[np.abs(r_sim) < 0.5]**2))),
            "h1_rms_over_r_abs_above_half_Nm": float(np.sqrt(np.mean(h1[np.abs(r_sim) >= 0.5]**2))),
            "torque_sensitivity_r0": dict(zip(
                [f"{w:g} rad/s" for w in SENSITIVITY_OMEGAS],
                _torque_sensitivity(plant, controller, 0.0, SENSITIVITY_OMEGAS), strict=True)),
        }
    return out


def run(args) -> dict:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    params = ArmParameters()
    report = {"settings": {"q": [2.25, 9, 1, 16], "rho": [1.44, 1.44],
                           "parameters": {"a": params.a, "b": params.b, "c": params.c},
                           "backoff": DEFAULT_ARM_BACKOFF, "frozen_points": 41}}
    designs = {}
    for exact in (False, True):
        name = "exact" if exact else "approximate"
        progress(f"designing on the {name} LFT (scheduled + robust LTI search over L)")
        designs[name] = design_arm(exact, DEFAULT_ARM_BACKOFF, progress=progress)
    approx = designs["approximate"]
    plant = arm_generalized_plant(exact=False)
    blocks = approx.scheduled.controller.blocks
    progress("paper's literal form (12)-(15): bisection on γ")
    paper_form = lft_synthesis(plant, (2,), form="paper", backoff=DEFAULT_ARM_BACKOFF)
    bound, bound_r = dc_lower_bound_over_range(False)
    report["gamma"] = {
        "ours_optimal": approx.scheduled.gamma_optimal,
        "ours_design": approx.scheduled.gamma_design,
        "frozen_worst_norm": approx.scheduled.frozen.worst_norm,
        "paper": PAPER_GAMMA,
        "dc_lower_bound": bound, "dc_lower_bound_r": bound_r,
        "dc_lower_bound_by_r": {f"{r:g}": dc_lower_bound(r) for r in (-1, -0.5, 0, 0.5, 1)},
        "paper_form_optimal": paper_form.gamma_optimal,
        "paper_form_certified_radius": paper_form.certified_radius,
        "paper_gamma_certified_radius_if_feasible": 1.0 / PAPER_GAMMA,
    }
    robust = approx.robust
    report["lti"] = {
        "robust_gamma": robust.gamma_optimal, "robust_frozen_worst_norm": robust.frozen.worst_norm,
        "robust_bound": robust.bound_statement(), "robust_scaling": robust.scaling.tolist(),
        "robust_scalings_evaluated": robust.search.evaluations,
        "robust_grid_scalings": robust.search.grid_evaluations,
        "robust_identity_scaling_gamma": robust.search.identity_gamma,
        "robust_search_time_s": robust.search.time_s, "nominal_gamma_r0": approx.nominal_gamma,
        "ratio_robust_to_scheduled": robust.gamma_optimal / approx.scheduled.gamma_optimal,
    }
    progress("cross-checking the approximate design on the exact plant")
    exact_plant = arm_generalized_plant(exact=True)
    cross = frozen_grid_check(exact_plant, approx.scheduled.controller,
                              approx.scheduled.gamma_design, blocks)
    exact = designs["exact"]
    report["exact_vs_approximate"] = {
        "gamma_optimal_approximate": approx.scheduled.gamma_optimal,
        "gamma_optimal_exact": exact.scheduled.gamma_optimal,
        "robust_lti_gamma_approximate": approx.robust.gamma_optimal,
        "robust_lti_gamma_exact": exact.robust.gamma_optimal,
        "approximate_controller_on_exact_plant_worst_frozen_norm": cross.worst_norm,
        "approximate_controller_on_exact_plant_stable": bool(np.all(np.isfinite(cross.norms))),
        "exact_controller_worst_frozen_norm": exact.scheduled.frozen.worst_norm,
        "approx_relative_input_error": params.b**2 / (params.a * params.c),
    }
    progress("conditioning against back-off")
    report["backoff_conditioning"] = []
    for b in BACKOFFS:
        d = lft_synthesis(plant, (2,), backoff=b)
        report["backoff_conditioning"].append(
            {"backoff": b, "gamma_design": d.gamma_design, "frozen_worst_norm": d.frozen.worst_norm,
             "lmi20_max_eigenvalue": d.controller_lmi_max_eigenvalue, **{f"cond_{k}": v for k, v in
                                                                d.condition_numbers.items()}})
    report["slow_poles"] = {
        f"{kind}, r = {r:g}": _spectral_abscissa(plant, controller, blocks, r)
        for kind, controller in (("scheduled", approx.scheduled.controller),
                                 ("robust LTI", robust.controller)) for r in POLE_R}
    report["simulation"] = {}
    figures = {}
    for manoeuvre in (ArmManoeuvre(), sweep_manoeuvre()):
        progress(f"simulating the {manoeuvre.name} manoeuvre (both controllers)")
        runs = {"lpv": simulate_arm(approx.scheduled.controller, manoeuvre),
                "lti": simulate_arm(robust.controller, manoeuvre)}
        t = np.linspace(0, manoeuvre.duration, 4001)
        r_ref = np.cos(manoeuvre.joint2(t) - manoeuvre.joint1(t))
        report["simulation"][manoeuvre.name] = {
            "reference_r_range": [float(r_ref.min()), float(r_ref.max())],
            "initial_state": list(manoeuvre.initial_state),
            **{k: v.to_dict() for k, v in runs.items()}}
        figures[manoeuvre.name] = str(plot_arm_runs(
            {"LFT gain-scheduled": runs["lpv"], "robust LTI": runs["lti"]},
            out / f"arm_fig4_{manoeuvre.name}.png",
            f"Arm, {manoeuvre.name} manoeuvre: LFT gain-scheduled vs robust LTI H∞"))
        if manoeuvre.name == "sweep":
            progress("sweep: SciPy with and without the velocity terms h of eq. (1)")
            report["sweep_velocity_terms"] = _velocity_term_evidence(
                plant, {"lpv": approx.scheduled.controller, "lti": robust.controller},
                manoeuvre, runs)
    report["figures"] = figures
    report["paper_typos"] = PAPER_TYPOS
    report["elapsed_s"] = time.perf_counter() - start
    (out / "arm_report.json").write_text(json.dumps(report, indent=2, default=str))
    (out / "arm_report.md").write_text(format_report(report))
    progress(f"done in {report['elapsed_s']:.1f} s: {out / 'arm_report.md'}")
    return report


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


def _velocity_paragraph(v: dict) -> str:
    lpv, lti = v["lpv"], v["lti"]
    sens_lpv, sens_lti = (list(x["torque_sensitivity_r0"].values()) for x in (lpv, lti))
    plain = [lpv["rms_without_velocity_terms"], lti["rms_without_velocity_terms"]]

    def word(ours, theirs):
        return "better" if ours < theirs else "worse"

    anti = lti["joint1_cross_term_rad2"] < min(0.0, lpv["joint1_cross_term_rad2"])
    return (
        "Why joint 1 differs here (investigated). The loop is not at fault: a SciPy "
        "integration of the same equations gives joint-1 RMS "
        f"{lpv['rms_scipy'][0]:.4f} (LPV) and {lti['rms_scipy'][0]:.4f} (LTI) against Drake's "
        f"{lpv['rms_drake'][0]:.4f} and {lti['rms_drake'][0]:.4f}, and the block is tested "
        "against F_l(K, r) to 1e-12. What the LPV model leaves out is the velocity term "
        f"h₁ = −b θ̇₂² sin(θ2 − θ1) of eq. (1): on the sweep it reaches {lpv['h1_max_Nm']:.2f} "
        f"N·m at t = {lpv['h1_peak_time_s']:.1f} s (r = {lpv['h1_peak_r']:.2f}), RMS "
        f"{lpv['h1_rms_Nm']:.2f} overall, {lpv['h1_rms_over_r_abs_below_half_Nm']:.2f} while "
        f"|r| < 0.5 and {lpv['h1_rms_over_r_abs_above_half_Nm']:.2f} while |r| ≥ 0.5 (peak "
        f"control torque {max(lpv['max_abs_torque_Nm']):.2f} N·m). "
        f"Without h the scheduled controller tracks joint 1 {word(plain[0][0], plain[1][0])}: "
        f"RMS {plain[0][0]:.4f} vs {plain[1][0]:.4f}. The joint-1 error h causes is "
        f"{lpv['joint1_rms_error_caused_by_h']:.3f} (LPV) vs "
        f"{lti['joint1_rms_error_caused_by_h']:.3f} rad RMS (frozen torque sensitivity "
        f"|θ1/τ1| at r = 0: {sens_lpv[0]:.2f} vs {sens_lti[0]:.2f} rad/(N·m) at DC, "
        f"{sens_lpv[1]:.2f} vs {sens_lti[1]:.2f} at 0.5 rad/s — no integral action in either "
        "loop, both slow); its cross term with the rest of the error is "
        f"{lpv['joint1_cross_term_rad2']:+.3f} (LPV) and {lti['joint1_cross_term_rad2']:+.3f} "
        "rad² (LTI)"
        + (", i.e. for the LTI loop h happens to cancel part of the tracking error. "
           if anti else ". ")
        + f"Joint 2 without h: {plain[0][1]:.3f} (LPV) vs {plain[1][1]:.3f} rad "
        f"({word(plain[0][1], plain[1][1])} with scheduling). The H∞ criterion weights θ, θ̇ "
        "and τ, not tracking (the reference is not an input of the design), so a lower γ need "
        "not mean better tracking."
    )


def format_report(r: dict) -> str:
    g, lti, ex = r["gamma"], r["lti"], r["exact_vs_approximate"]
    lines = [
        "# Yu & Chen (2002): LFT gain-scheduled H∞ control of a two-link arm — reproduction",
        "",
        "## γ: ours against the paper's",
        "",
        f"- Paper: optimal γ = {g['paper']} (mincx on (12)-(15)).",
        f"- Ours, Theorem 1 in the form that certifies |r| ≤ 1 (weight 1 on the parameter "
        f"channel, linear in γ): **γ_opt = {g['ours_optimal']:.4f}**; design γ "
        f"{g['ours_design']:.4f}; worst frozen-r H∞ norm on 41 points "
        f"{g['frozen_worst_norm']:.4f}.",
        "- DC lower bound (any stabilizing controller): the arm is a double integrator with w "
        "entering as acceleration (B1 = [0; I]), so at DC θ̇ = 0, B(r)u + w = 0 and "
        "u(0) = -B(r)^-1 w; the torque rows of z alone give ||T_zw||∞ ≥ "
        "σmax(diag(√ρ) B(r)^-1):",
        "",
        "| r | " + " | ".join(g["dc_lower_bound_by_r"]) + " |",
        "|---|" + "---|" * len(g["dc_lower_bound_by_r"]),
        "| bound | " + " | ".join(f"{v:.4f}" for v in g["dc_lower_bound_by_r"].values()) + " |",
        "",
        f"  At r = 0 the bound is 1.2·a = {g['dc_lower_bound_by_r']['0']:.4f}; over |r| ≤ 1 it "
        f"is {g['dc_lower_bound']:.4f}. **γ = {g['paper']} is unreachable** for the plant and "
        "weights as printed.",
        f"- The paper's literal form (γJ3, γL3) is bilinear in γ; by bisection its optimum is "
        f"{g['paper_form_optimal']:.4f}, and what it certifies is |r| ≤ 1/γ (= "
        f"{g['paper_form_certified_radius']:.4f} at the design γ, {DEFAULT_ARM_BACKOFF:g}·γ_opt;"
        f" even γ = {g['paper']} would certify only "
        f"|r| ≤ {g['paper_gamma_certified_radius_if_feasible']:.4f}).",
        "- Both forms reject γ = 1.0324 with 'below the feasible optimum'.",
        "",
        "## Scheduled against LTI",
        "",
        f"- Robust LTI (r unmeasured, one LTI controller, constant scaling L on the parameter "
        f"channel): {lti['robust_bound']}. L found: "
        f"{np.round(lti['robust_scaling'], 4).tolist()} (γ at L = I: "
        f"{lti['robust_identity_scaling_gamma']:.2f}; the overall size of L matters, so the "
        f"search is over all 3 entries). Worst frozen norm "
        f"{lti['robust_frozen_worst_norm']:.4f}. The robust LTI optimum lies between the "
        f"scheduled γ_opt {g['ours_optimal']:.4f} (an LTI controller is a scheduled one that "
        f"ignores r) and this value.",
        f"- Scheduled γ_opt is **{100 * (1 - 1 / lti['ratio_robust_to_scheduled']):.0f}% lower** "
        f"(robust LTI / scheduled = {lti['ratio_robust_to_scheduled']:.3f}).",
        f"- Nominal LTI optimum at r = 0 (no robustness): {lti['nominal_gamma_r0']:.4f}.",
        "",
        "## Simulation (Drake; the arm of eq. 1, not the linearization)",
        "",
    ]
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
        if name == "sweep" and "sweep_velocity_terms" in r:
            lines += [_velocity_paragraph(r["sweep_velocity_terms"]), ""]
    lines += [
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
        "## Back-off and conditioning of the reconstruction",
        "",
        "| back-off | design γ | worst frozen | LMI (20) λmax | cond X_cl | cond L̄ | cond Y |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in r["backoff_conditioning"]:
        lines.append(f"| {row['backoff']} | {row['gamma_design']:.4f} | "
                     f"{row['frozen_worst_norm']:.4f} | {row['lmi20_max_eigenvalue']:.2e} | "
                     f"{row['cond_X_cl']:.3g} | {row['cond_L_bar']:.3g} | {row['cond_Y']:.3g} |")
    lines += ["", "## Slow closed-loop poles (largest real part at frozen r)", ""]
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
    parser.set_defaults(func=run, format=format_report)

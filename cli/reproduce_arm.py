"""``hinfblocks reproduce arm``: the reproduction report of Yu & Chen (2002), sections 3-4.

Writes ``arm_report.md``, ``arm_report.json``, ``arm_fig4_paper.png`` and
``arm_fig4_sweep.png`` into ``--out``; progress on stderr. JSON keys (public):
``gamma`` (ours, the paper's, the DC lower bound by r, the paper's literal
form and what it certifies), ``lti`` (robust and nominal LTI γ, ratio),
``simulation`` (per manoeuvre and controller: metrics and r range),
``exact_vs_approximate``, ``backoff_conditioning``, ``slow_poles``,
``paper_typos``, ``settings``.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from ..diagrams.arm_loop import ArmManoeuvre, simulate_arm, sweep_manoeuvre
from ..synthesis.arm_bounds import dc_lower_bound, dc_lower_bound_over_range
from ..synthesis.arm_model import ArmParameters
from ..synthesis.arm_plant import arm_generalized_plant
from ..synthesis.lft_synthesis import lft_synthesis
from ..synthesis.lft_verify import frozen_closed_loop, frozen_grid_check
from .arm_design import DEFAULT_ARM_BACKOFF, PAPER_GAMMA, design_arm, joint_table
from .arm_plots import plot_arm_runs

#: Back-offs at which the reconstruction's conditioning is reported.
BACKOFFS = (1.001, 1.01, 1.05, 1.1)

#: Frozen r at which the closed-loop poles are listed.
POLE_R = (-1.0, 0.0, 1.0)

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


def _poles(plant, controller, blocks, r) -> list:
    loop = frozen_closed_loop(plant, controller, r, blocks)
    poles = loop.poles()
    return [float(poles.real.max()), [complex(p) for p in poles[:3]]]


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
             "lmi20_max_eigenvalue": d.lmi20_max_eigenvalue, **{f"cond_{k}": v for k, v in
                                                                d.condition_numbers.items()}})
    report["slow_poles"] = {
        f"{kind}, r = {r:g}": _poles(plant, controller, blocks, r)[0]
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

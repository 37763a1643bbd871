"""``hinfblocks arm design`` and ``hinfblocks arm simulate``: the LFT gain-scheduled arm controller.

``arm design [--exact] [--backoff 1.1] [--json]`` — Theorem 1 of Yu & Chen (2002)
in the form that certifies :math:`|r| \\le 1`, Steps 2-5, the frozen-r check,
and the LTI baselines. JSON keys (public):

* ``gamma_optimal``, ``gamma_design``, ``backoff``, ``form`` (``"approximate"``/``"exact"``);
* ``frozen_worst_norm``, ``frozen_worst_r``, ``frozen_points`` — the worst
  :math:`\\|T_{zw}\\|_\\infty` of the closed loop at frozen r on the grid;
* ``lti_robust_gamma`` (robust LTI, r unmeasured, constant scalings: the best
  γ(L) found by a grid + Nelder–Mead search over L, an upper bound on the
  robust LTI optimum), ``lti_robust_bound`` (that statement in words),
  ``lti_robust_scaling`` (the L found), ``lti_robust_scalings_evaluated``,
  ``lti_robust_grid_scalings``, ``lti_robust_search_time_s``,
  ``lti_robust_gamma_design``, ``lti_robust_frozen_worst_norm``,
  ``lti_nominal_gamma`` (the nominal H∞ optimum at r = 0);
* ``dc_lower_bound`` (largest over :math:`|r| \\le 1`), ``dc_lower_bound_r0``,
  ``paper_gamma`` (1.0324);
* ``design_time_s`` (Steps 1-5), ``verify_time_s``, ``condition_numbers``,
  ``controller_lmi_max_eigenvalue``, ``controller_well_posedness`` (smallest
  :math:`\\sigma_{\\min}(I - r D_{Krr})` on [-1, 1]);
* ``controller`` — ``AK, BK, CK, DK`` with inputs ``[y, w_Kr]`` and outputs
  ``[u, z_Kr]``, ``w_Kr = r z_Kr``, and ``n_r``, so that
  :math:`F_l(K, r)` can be rebuilt from the JSON alone;
* ``lti_controller`` — ``A, B, C, D`` of the robust LTI controller (y → u).

``arm simulate [--controller lpv|lti] [--exact] [--backoff 1.1] [--json] [--plot FILE.png]``
— the experiment of section 4 in Drake; JSON keys ``controller``,
``manoeuvre``, ``initial_state``, ``r_range``, ``joints`` (per joint
``rms_error_rad``, ``overshoot_percent``, ``rise_time_s``, ``max_abs_torque_Nm``,
``steps``), ``wall_time_s``, ``realtime_factor``, ``plot``, ``both`` (with
``--plot``: the metrics of both controllers).
"""

from __future__ import annotations

import argparse

from ...diagrams.arm_loop import ArmManoeuvre, simulate_arm
from ...synthesis.models.arm.bounds import dc_lower_bound, dc_lower_bound_over_range
from ...synthesis.models.arm.design import (
    DEFAULT_ARM_BACKOFF,
    PAPER_GAMMA,
    ArmDesigns,
    design_arm,
)
from ..arm_plots import plot_arm_runs
from ..output import OutputFiles


def design_summary(designs: ArmDesigns, backoff: float) -> dict:
    """The JSON of ``arm design`` (keys in the module docstring)."""
    d, robust = designs.scheduled, designs.robust
    bound, bound_r = dc_lower_bound_over_range(designs.exact)
    return {
        "form": "exact" if designs.exact else "approximate",
        "gamma_optimal": d.gamma_optimal,
        "gamma_design": d.design_level,
        "backoff": backoff,
        "frozen_worst_norm": d.frozen.worst_norm,
        "frozen_worst_r": float(d.frozen.worst_parameter[0]),
        "frozen_points": int(len(d.frozen.norms)),
        "lti_robust_gamma": robust.gamma_optimal,
        "lti_robust_bound": robust.bound_statement(),
        "lti_robust_scaling": robust.scaling.tolist(),
        "lti_robust_scalings_evaluated": robust.search.evaluations,
        "lti_robust_grid_scalings": robust.search.grid_evaluations,
        "lti_robust_search_time_s": robust.search.time_s,
        "lti_robust_gamma_design": robust.design_level,
        "lti_robust_frozen_worst_norm": robust.frozen.worst_norm,
        "lti_nominal_gamma": designs.nominal_gamma,
        "dc_lower_bound": bound,
        "dc_lower_bound_r": bound_r,
        "dc_lower_bound_r0": dc_lower_bound(0.0, designs.exact),
        "paper_gamma": PAPER_GAMMA,
        "design_time_s": d.synthesis_time,
        "verify_time_s": d.verify_time,
        "lti_robust_design_time_s": robust.design_time,
        "condition_numbers": d.condition_numbers,
        "lmi20_max_eigenvalue": d.controller_lmi_max_eigenvalue,
        "controller_well_posedness": d.controller_well_posedness.min_singular_value,
        "controller": d.controller.to_dict(),
        "lti_controller": {"A": robust.controller.A.tolist(), "B": robust.controller.B.tolist(),
                           "C": robust.controller.C.tolist(), "D": robust.controller.D.tolist()},
    }


def run_design(args) -> dict:
    return design_summary(design_arm(args.exact, args.backoff), args.backoff)


def _against_dc_bound(s: dict) -> str:
    """Where the paper's γ lies against the DC lower bound over the range."""
    if s["paper_gamma"] < s["dc_lower_bound"]:
        return "below the DC bound: unreachable"
    return "not below the DC bound"


def format_design(s: dict) -> str:
    c = s["condition_numbers"]
    rows = [
        ("optimal γ (Theorem 1, normalized form)", f"{s['gamma_optimal']:.5f}"),
        (f"design γ (back-off {s['backoff']:g})", f"{s['gamma_design']:.5f}"),
        (f"worst frozen-r H∞ norm ({s['frozen_points']} points)",
         f"{s['frozen_worst_norm']:.5f} at r = {s['frozen_worst_r']:g}"),
        ("DC lower bound, any controller",
         f"{s['dc_lower_bound']:.4f} at r = {s['dc_lower_bound_r']:g} "
         f"({s['dc_lower_bound_r0']:.4f} at r = 0)"),
        ("paper's γ", f"{s['paper_gamma']} ({_against_dc_bound(s)})"),
        ("robust LTI γ (r unmeasured, upper bound)",
         f"{s['lti_robust_gamma']:.5f} ({s['lti_robust_gamma'] / s['gamma_optimal']:.3f}x "
         f"the scheduled γ; best of {s['lti_robust_scalings_evaluated']} scalings L)"),
        ("nominal LTI γ at r = 0", f"{s['lti_nominal_gamma']:.5f}"),
    ]
    width = max(len(label) for label, _ in rows)
    lines = [f"LFT gain-scheduled H∞ design for the arm ({s['form']} LFT, |r| <= 1 certified)"]
    lines += [f"  {label.ljust(width)}  {value}" for label, value in rows]
    lines += [
        f"  design time {s['design_time_s']:.3f} s, frozen check {s['verify_time_s']:.3f} s; "
        f"LMI (20) max eigenvalue {s['lmi20_max_eigenvalue']:.3g}",
        f"  cond: X_cl {c['X_cl']:.3g}, L_bar {c['L_bar']:.3g}, Y {c['Y']:.3g}, X {c['X']:.3g}; "
        f"min σ(I - r D_Krr) = {s['controller_well_posedness']:.3f}",
        f"  robust LTI: {s['lti_robust_bound']}",
    ]
    return "\n".join(lines)


def run_simulate(args) -> dict:
    plot = OutputFiles.for_file(args.plot, ".png") if args.plot is not None else None
    need_lti = args.controller == "lti" or plot is not None
    designs = design_arm(args.exact, args.backoff, with_lti=need_lti)
    manoeuvre = ArmManoeuvre()
    runs = {"lpv": simulate_arm(designs.scheduled.controller, manoeuvre)}
    if need_lti:
        runs["lti"] = simulate_arm(designs.robust.controller, manoeuvre)
    result = dict(runs[args.controller].to_dict())
    result["manoeuvre_definition"] = _manoeuvre_text(manoeuvre)
    result["plot"] = None
    if plot is not None:
        with plot:
            plot_arm_runs({"LFT gain-scheduled": runs["lpv"], "robust LTI": runs["lti"]},
                          plot.path(plot.target.name),
                          "Arm experiment (Yu & Chen 2002, Fig. 4 manoeuvre)")
        result["plot"] = str(plot.target)
        result["both"] = {k: v.to_dict() for k, v in runs.items()}
    return result


def _manoeuvre_text(m: ArmManoeuvre) -> str:
    joint1 = (f"θ1d = {m.joint1_offset:g} + {m.joint1_amplitude:g} sgn sin(2π·"
              f"{m.joint1_frequency_hz:g} t)")
    joint2 = (f"θ2d = {m.joint2_offset:g} + {m.joint2_amplitude:g} sin(2π·"
              f"{m.joint2_frequency_hz:g} t)")
    if m.joint2_sweep:
        joint2 += f" + {m.joint2_sweep:.4g}/2 (1 - cos(2π t/{m.duration:g}))"
    return f"{joint1}; {joint2}; {m.duration:g} s from (θ1, θ2, θ1', θ2') = {m.initial_state}"


def format_simulate(s: dict) -> str:
    lines = [f"Arm experiment, {s['controller'].upper()} controller: {s['manoeuvre_definition']}",
             f"  r range [{s['r_range'][0]:.4f}, {s['r_range'][1]:.4f}]; "
             f"{s['realtime_factor']:.0f}x real time"]
    lines.append(joint_table(s["joints"]))
    if s.get("plot"):
        lines.append(f"  plot: {s['plot']}")
    return "\n".join(lines)


def joint_table(joints: list[dict]) -> str:
    def f(v, spec):
        return "-" if v is None else format(v, spec)

    rows = ["  joint  RMS error (rad)  overshoot (%)  rise 10-90% (s)  max |τ| (N·m)"]
    for j, m in enumerate(joints, start=1):
        overshoot, rise = f(m["overshoot_percent"], ".2f"), f(m["rise_time_s"], ".3f")
        rows.append(f"  {j:>5}  {m['rms_error_rad']:>15.4f}  {overshoot:>13}  {rise:>15}"
                    f"  {m['max_abs_torque_Nm']:>13.3f}")
    return "\n".join(rows)


def _backoff(text: str) -> float:
    value = float(text)
    if not value >= 1.0:
        raise argparse.ArgumentTypeError(
            f"--backoff must be >= 1 (design γ over the optimum); got {text}")
    return value


def register(groups) -> None:
    design = groups["arm"].add_parser(
        "design", help="LFT gain-scheduled H∞ controller (Theorem 1, Steps 2-5) and LTI baselines",
        description="Minimize γ in Theorem 1 of Yu & Chen (2002) in the form that certifies "
                    "|r| <= 1, rebuild the scheduled controller, check it at frozen r, and "
                    "compare with the robust and nominal LTI H∞ designs.")
    design.add_argument("--exact", action="store_true",
                        help="the exact LFT B(r) = M(r)^-1 instead of the paper's det M ~ ac")
    design.add_argument("--backoff", type=_backoff, default=DEFAULT_ARM_BACKOFF,
                        help=f"design γ over the optimum (default {DEFAULT_ARM_BACKOFF:g})")
    design.add_argument("--json", action="store_true", help="print one JSON object")
    design.set_defaults(func=run_design, format=format_design)
    simulate = groups["arm"].add_parser(
        "simulate", help="the arm experiment of section 4 in Drake (scheduled or LTI controller)",
        description="Simulate the arm of eq. (1) with the LFT gain-scheduled (lpv) or the robust "
                    "LTI (lti) controller on the paper's manoeuvre and report per-joint metrics.")
    simulate.add_argument("--controller", choices=("lpv", "lti"), default="lpv")
    simulate.add_argument("--exact", action="store_true",
                          help="design on the exact LFT of the arm")
    simulate.add_argument("--backoff", type=_backoff, default=DEFAULT_ARM_BACKOFF)
    simulate.add_argument("--plot", metavar="FILE.png", default=None,
                          help="write a Fig. 4-like plot of both controllers")
    simulate.add_argument("--json", action="store_true", help="print one JSON object")
    simulate.set_defaults(func=run_simulate, format=format_simulate)

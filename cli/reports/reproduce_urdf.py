"""``hinfblocks reproduce urdf``: from a URDF to a scheduled controller that tracks (issue 14).

Two arms, each a MultibodyPlant parsed from its URDF and used *as the plant* of the closed loop
(:mod:`hinfblocks.diagrams.multibody_arm_loop`, torque saturation, Drake's Simulator):

* the paper's horizontal arm (``blocks/models/two_link_horizontal.urdf``), absolute angles,
  15 N·m per torque: first the check that its LPV/LFT and γ_opt equal those of the
  hand-written eq. (1), then the comparison;
* a vertical two-link arm with gravity (``blocks/models/two_link_vertical.urdf``), joint
  coordinates, the URDF's effort limits, the gravity torque at the measured configuration
  fed forward and the scheduled model the gravity-compensated arm.

Compared on each, at the same torque limit: the paper-weights scheduled controller (eq. 5
weights), the tracking-weights scheduled controller and the robust LTI controller on the same
tracking weights (:mod:`hinfblocks.synthesis.models.arm.tracking`), and computed torque with PD
at the same peak torque as the tracking scheduled controller. On the paper's step manoeuvre,
which is torque-limited, the minimum move time for that limit is reported beside them.

Writes ``urdf_report.md``, ``urdf_report.json``, ``urdf_horizontal.png`` and
``urdf_vertical.png`` into ``--out`` (checked first, written atomically); progress on stderr.
JSON keys (public): ``horizontal`` and ``vertical``, each with ``designs`` (keyed
``paper_weights_scheduled``, ``tracking_scheduled``, ``tracking_robust_lti``; each
``gamma_optimal``, ``design_level``, ``frozen_worst_norm``, ``certified``), ``rows`` (one per
controller, the same names and ``computed_torque_pd``, and manoeuvre: ``controller``,
``manoeuvre``, ``rms_error_rad``, ``max_abs_error_rad``, ``max_abs_torque_Nm``,
``saturated_fraction``, ``settling_time_s``, ``scheduling_left_range``), ``rms_ratio`` (per
smooth manoeuvre and joint: paper-weights over tracking RMS error), ``computed_torque`` (its
matched natural frequency), ``torque_limits_Nm``, ``tracking_weights``;
``scheduling_choices`` (the model error of the Jacobian LPV in r and of the quasi-LPV
factorizations in r and in (r, s₁, s₂): ``max_relative``, ``rms_relative``, ...);
``horizontal.model_check`` (LFT differences and γ_opt from the URDF and from eq. (1)) and
``horizontal.minimum_move_time``; ``settings``; ``figures``.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from ...blocks.arm_multibody import ABSOLUTE_TO_JOINT
from ...diagrams.arm_comparison import compare_arm_controllers, matched_computed_torque
from ...diagrams.arm_loop import (
    ArmManoeuvre,
    minimum_jerk_manoeuvre,
    sweep_manoeuvre,
    workspace_manoeuvre,
)
from ...diagrams.multibody_arm_loop import ComputedTorque
from ...diagrams.symbolic import multibody_model
from ...diagrams.urdf_arm import (
    actuator_effort_limits,
    arm_urdf_plant,
    gravity_compensation_torque,
    urdf_arm_equations,
    vertical_arm_plant,
)
from ...synthesis.models.arm.analysis import gravity_through_scheduling, scheduling_choice_errors
from ...synthesis.models.arm.bounds import minimum_move_time
from ...synthesis.models.arm.design import DEFAULT_ARM_BACKOFF, design_arm
from ...synthesis.models.arm.plant import arm_equations, arm_lft
from ...synthesis.models.arm.tracking import (
    ARM_TRACKING_WEIGHTS,
    VERTICAL_ARM_TRACKING_WEIGHTS,
    design_arm_tracking,
)
from ..arm_plots import plot_arm_runs
from ..output import OutputFiles

#: The files written into ``--out``.
OUTPUT_NAMES = ("urdf_report.md", "urdf_report.json", "urdf_horizontal.png", "urdf_vertical.png")

#: Torque limit of the paper's arm, per torque τ₁, τ₂ (N·m): the issue's stated limit; the
#: paper's own step manoeuvre asks for hundreds of N·m of the tracking controller.
HORIZONTAL_TORQUE_LIMIT = 15.0

#: Duration of the minimum-jerk joint-1 moves of the smooth manoeuvres, s.
MOVE_TIME = 2.0

#: The improvement in RMS tracking error the tracking weights must bring on smooth references.
RMS_IMPROVEMENT_TARGET = 3.0

#: The vertical arm's stated tracking error on its workspace manoeuvre, rad: the largest
#: |θ_d − θ| of either joint (measured 0.07 rad; with the paper arm's weights 0.19).
VERTICAL_ERROR_BOUND = 0.1

#: r-grid points on which the URDF's LFT is compared with eq. (1)'s.
MODEL_CHECK_POINTS = 41

#: γ_opt from the URDF and from eq. (1) agree to this (relative): the LFTs agree to 3e-16,
#: but Clarabel ends the γ-minimizing SDP at reduced accuracy (measured 4.2e-6 apart).
GAMMA_RTOL = 3e-5

#: The scheduling choices are sampled at rates up to this factor over the references' largest
#: (the arm lags and overshoots a little), and torques up to the limit.
RATE_MARGIN = 1.2

#: Samples of a manoeuvre's reference rates for that bound.
RATE_SAMPLES = 3201

#: The controllers' JSON names, and their labels in the tables and figures.
PAPER, TRACKING, ROBUST, COMPUTED = ("paper_weights_scheduled", "tracking_scheduled",
                                     "tracking_robust_lti", "computed_torque_pd")
LABELS = {PAPER: "paper weights, scheduled", TRACKING: "tracking weights, scheduled",
          ROBUST: "tracking weights, robust LTI", COMPUTED: "computed torque + PD"}


def progress(message: str):
    print(f"[reproduce urdf] {message}", file=sys.stderr, flush=True)


# -- the numbers ------------------------------------------------------------------------------
def _model_check(equations) -> tuple[dict, object]:
    """The URDF's LFTs against eq. (1)'s on an r-grid, γ_opt of both forms from each, and the
    URDF's exact-form design (the paper-weights controller of the comparison)."""
    grid = np.linspace(-1.0, 1.0, MODEL_CHECK_POINTS)
    check, designs = {"gamma_rtol": GAMMA_RTOL}, {}
    for exact in (False, True):
        name = "exact" if exact else "approximate"
        urdf, hand = arm_lft(exact, equations=equations), arm_lft(exact, equations=arm_equations())
        check[f"lft_max_difference_{name}"] = float(max(
            np.abs(urdf.evaluate(r=r) - hand.evaluate(r=r)).max() for r in grid))
        for source, eq in (("urdf", equations), ("hand_written", None)):
            designs[name, source] = design_arm(exact, with_lti=False, equations=eq).scheduled
            check[f"gamma_optimal_{name}_{source}"] = designs[name, source].gamma_optimal
        urdf_gamma, hand_gamma = (check[f"gamma_optimal_{name}_{k}"] for k in
                                  ("urdf", "hand_written"))
        check[f"gamma_agrees_{name}"] = abs(urdf_gamma - hand_gamma) <= GAMMA_RTOL * hand_gamma
    return check, designs["exact", "urdf"]


def _design_entry(design) -> dict:
    return {"gamma_optimal": design.gamma_optimal, "design_level": design.design_level,
            "frozen_worst_norm": design.verified_value, "certified": design.certified,
            "frozen_points": int(len(design.frozen.norms)),
            "slowest_decay_rate": float(-np.max(np.real(design.poles)))}


def _designs(equations, weights, paper=None) -> tuple[dict, dict]:
    """The three controllers from the error and their design records (``paper``: the
    paper-weights design if already made)."""
    if paper is None:
        paper = design_arm(True, with_lti=False, equations=equations).scheduled
    tracking = design_arm_tracking(weights, equations=equations)
    controllers = {PAPER: paper.controller, TRACKING: tracking.scheduled_controller,
                   ROBUST: tracking.robust_controller}
    records = {PAPER: _design_entry(paper), TRACKING: _design_entry(tracking.scheduled),
               ROBUST: _design_entry(tracking.robust)}
    return controllers, records


def _row_entry(row) -> dict:
    data = row.to_dict()
    run = data.pop("run")
    data["max_abs_error_rad"] = np.abs(row.run.reference - row.run.angles).max(axis=0).tolist()
    data["max_abs_command_Nm"] = np.abs(row.run.unsaturated_torques).max(axis=0).tolist()
    data["max_abs_actuator_torque_Nm"] = run["max_abs_actuator_torque_Nm"]
    data["r_range"] = run["r_range"]
    return data


def _rms_ratios(rows, manoeuvres) -> dict:
    by = {(r.controller, r.manoeuvre): r for r in rows}
    return {m.name: [by[PAPER, m.name].rms_error[j] / by[TRACKING, m.name].rms_error[j]
                     for j in range(2)]
            for m in manoeuvres if m.joint1_move_time > 0}


def _computed_torque(plant, row, manoeuvre, decay: float, plain: dict):
    """``(controller, how)``: computed torque at the tracking controller's peak torque on
    ``manoeuvre`` (``"peak"``) when that controller stays inside the limits and a gain reaches
    it; else (``"unreachable"``, ``"saturated"``) with the tracking design's slowest decay rate
    as its (critically damped) natural frequency."""
    if row.saturated_fraction > 0.0:
        return ComputedTorque(decay), "saturated"
    progress(f"computed torque: matching a peak torque of {row.peak_torque:.2f} N·m on "
             f"{manoeuvre.name}")
    try:
        return matched_computed_torque(plant, manoeuvre, row.peak_torque, **plain), "peak"
    except ValueError as error:  # no gain reaches it: its feed-forward sets its peak
        progress(f"computed torque: {error}; using the tracking design's decay instead")
    return ComputedTorque(decay), "unreachable"


def _computed_torque_rows(plant, rows, manoeuvres, loop: dict, decay: float
                          ) -> tuple[list, list]:
    """Computed torque on each manoeuvre (:func:`_computed_torque`), and how each was set."""
    plain = {**loop, "gravity_compensation": False}
    tracking = {r.manoeuvre: r for r in rows if r.controller == TRACKING}
    out, gains = [], []
    for manoeuvre in manoeuvres:
        row = tracking[manoeuvre.name]
        controller, how = _computed_torque(plant, row, manoeuvre, decay, plain)
        out += compare_arm_controllers(plant, {COMPUTED: controller}, [manoeuvre],
                                       progress=progress, **plain)
        gains.append({"manoeuvre": manoeuvre.name, "set_by": how,
                      "tracking_peak_Nm": row.peak_torque,
                      "natural_frequency_rad_s": controller.natural_frequency[0],
                      "damping_ratio": controller.damping_ratio[0]})
    return out, gains


def _compare(plant, equations, weights, manoeuvres, loop: dict, paper=None
             ) -> tuple[dict, list]:
    """Designs, the runs of every controller on every manoeuvre, computed torque matched."""
    controllers, records = _designs(equations, weights, paper)
    rows = compare_arm_controllers(plant, controllers, manoeuvres, progress=progress, **loop)
    computed, gains = _computed_torque_rows(plant, rows, manoeuvres, loop,
                                            records[TRACKING]["slowest_decay_rate"])
    rows += computed
    section = {"designs": records, "tracking_weights": _weights(weights),
               "rows": [_row_entry(r) for r in rows],
               "rms_ratio": _rms_ratios(rows, manoeuvres), "computed_torque": gains}
    return section, rows


def _horizontal(outputs: OutputFiles) -> dict:
    plant = arm_urdf_plant()
    equations = urdf_arm_equations(plant)
    progress("the paper's arm from its URDF: LFTs and γ_opt against eq. (1)")
    check, paper = _model_check(equations)
    manoeuvres = [minimum_jerk_manoeuvre(ArmManoeuvre(), MOVE_TIME),
                  minimum_jerk_manoeuvre(sweep_manoeuvre(), MOVE_TIME), ArmManoeuvre()]
    limits = [HORIZONTAL_TORQUE_LIMIT] * 2
    section, rows = _compare(plant, equations, ARM_TRACKING_WEIGHTS, manoeuvres,
                             {"coordinates": "absolute", "torque_limits": limits}, paper)
    step = 2 * ArmManoeuvre().joint1_amplitude
    bound = minimum_move_time(step, HORIZONTAL_TORQUE_LIMIT, equations.M0, equations.M1)
    section.update(model_check=check, torque_limits_Nm=limits, limit_coordinates="absolute",
                   scheduling_choices=_choices(equations, "absolute", manoeuvres, limits),
                   minimum_move_time={**bound, "step_rad": step,
                                      "manoeuvre": manoeuvres[-1].name})
    _plot(rows, manoeuvres[1].name, outputs, "urdf_horizontal.png",
          "The paper's arm (URDF, MultibodyPlant): sweep with minimum-jerk moves", "absolute")
    return section


def _vertical(outputs: OutputFiles) -> dict:
    plant = vertical_arm_plant()
    equations = urdf_arm_equations(plant, coordinates="joint", gravity="compensated")
    limits = actuator_effort_limits(plant).tolist()
    manoeuvres = [workspace_manoeuvre(move_time=MOVE_TIME)]
    progress(f"the vertical arm: designs and runs (limits {limits} N·m, gravity fed forward)")
    section, rows = _compare(plant, equations, VERTICAL_ARM_TRACKING_WEIGHTS, manoeuvres,
                             {"coordinates": "joint", "torque_limits": limits,
                              "gravity_compensation": True})
    progress("gravity through the scheduled model: quasi-LPV with gravity variables")
    gravity = gravity_through_scheduling(
        multibody_model(plant).model, gravity_compensation_torque(plant, coordinates="joint"),
        velocity=_rate_bound(manoeuvres, "joint"), torque=max(limits))
    section.update(torque_limits_Nm=limits, limit_coordinates="joint",
                   scheduling_choices=_choices(equations, "joint", manoeuvres, limits),
                   gravity_through_scheduling=gravity)
    _plot(rows, manoeuvres[0].name, outputs, "urdf_vertical.png",
          "The vertical arm (URDF, MultibodyPlant, gravity fed forward): workspace manoeuvre",
          "joint")
    return section


def _rate_bound(manoeuvres, coordinates: str) -> float:
    """The references' largest joint rate in the design coordinates (rad/s), with
    :data:`RATE_MARGIN`: the box the scheduling choices are sampled on."""
    joint_from = np.eye(2) if coordinates == "absolute" else ABSOLUTE_TO_JOINT
    largest = 0.0
    for m in manoeuvres:
        t = np.linspace(0.0, m.duration, RATE_SAMPLES)
        rates = joint_from @ np.vstack([m.joint1_rate(t), m.joint2_rate(t)])
        largest = max(largest, float(np.abs(rates).max()))
    return RATE_MARGIN * largest


def _choices(equations, coordinates: str, manoeuvres, limits) -> dict:
    progress(f"model error of the scheduling choices ({coordinates} coordinates)")
    errors = scheduling_choice_errors(equations, coordinates,
                                      velocity=_rate_bound(manoeuvres, coordinates),
                                      torque=max(limits))
    return {name: value if name == "box" else value.to_dict() for name, value in errors.items()}


def _plot(rows, manoeuvre: str, outputs: OutputFiles, name: str, title: str,
          coordinates: str) -> None:
    runs = {LABELS[r.controller]: r.run for r in rows if r.manoeuvre == manoeuvre}
    plot_arm_runs(runs, outputs.path(name), title, coordinates=coordinates)


def run(args) -> dict:
    outputs = OutputFiles(args.out, OUTPUT_NAMES)
    start = time.perf_counter()
    report = {"settings": {"backoff": DEFAULT_ARM_BACKOFF, "move_time_s": MOVE_TIME,
                           "rms_target": RMS_IMPROVEMENT_TARGET,
                           "vertical_error_bound_rad": VERTICAL_ERROR_BOUND}}
    with outputs:
        report["horizontal"] = _horizontal(outputs)
        report["vertical"] = _vertical(outputs)
        report["figures"] = {"horizontal": str(outputs.targets["urdf_horizontal.png"]),
                             "vertical": str(outputs.targets["urdf_vertical.png"])}
        report["elapsed_s"] = time.perf_counter() - start
        outputs.write_json("urdf_report.json", report, indent=2)
        outputs.write_text("urdf_report.md", format_report(report))
    progress(f"done in {report['elapsed_s']:.1f} s: {outputs.targets['urdf_report.md']}")
    return report


def _weights(w) -> dict:
    return {"integral": w.integral, "error": w.error, "effort": w.effort,
            "disturbance_rad_s2": w.disturbance, "noise_rad": w.noise,
            "integral_noise": w.integral_noise, "rate_weight": np.asarray(w.state).tolist()}


# -- the prose --------------------------------------------------------------------------------
def _pair(values, spec: str) -> str:
    return ", ".join(format(v, spec) for v in values)


def _table(section: dict) -> list[str]:
    lines = ["| manoeuvre | controller | RMS error (rad) | max abs error (rad) | peak command "
             "(N·m) | peak actuator torque (N·m) | saturated | joint-1 settling (s) |",
             "|---|---|---|---|---|---|---|---|"]
    for row in section["rows"]:
        settle = row["settling_time_s"]
        lines.append(
            f"| {row['manoeuvre']} | {LABELS[row['controller']]} | "
            f"{_pair(row['rms_error_rad'], '.4f')} | {_pair(row['max_abs_error_rad'], '.4f')} | "
            f"{_pair(row['max_abs_command_Nm'], '.2f')} | "
            f"{_pair(row['max_abs_actuator_torque_Nm'], '.2f')} | "
            f"{100 * row['saturated_fraction']:.0f}% | "
            f"{'-' if settle is None else f'{settle:.2f}'} |")
    return lines + ["", "Peak command: what the controller asked before the saturation. Settling: "
                    "the mean over joint 1's moves of the time from the move's start until the "
                    "angle stays within 2% of the step (the move itself included); '-' where a "
                    "move never settled before the next one."]


def _design_lines(section: dict) -> list[str]:
    lines = ["| design | γ_opt | design γ | worst frozen H∞ norm | frozen r points | certified |",
             "|---|---|---|---|---|---|"]
    for name, d in section["designs"].items():
        lines.append(f"| {LABELS[name]} | {d['gamma_optimal']:.4f} | {d['design_level']:.4f} | "
                     f"{d['frozen_worst_norm']:.4f} | {d['frozen_points']} | {d['certified']} |")
    return lines


def _ratio_lines(section: dict, target: float) -> list[str]:
    lines = []
    for name, ratio in section["rms_ratio"].items():
        rows = {r["controller"]: r for r in section["rows"] if r["manoeuvre"] == name}
        rms = {k: r["rms_error_rad"] for k, r in rows.items()}
        inside = rows[TRACKING]["saturated_fraction"] == 0.0
        verdict = "met" if min(ratio) >= target and inside else "NOT met"
        versus = [rms[ROBUST][j] / rms[TRACKING][j] for j in range(2)]
        lines.append(f"- {name}: RMS error of the paper-weights controller over the tracking "
                     f"one: {ratio[0]:.1f}× (joint 1), {ratio[1]:.1f}× (joint 2), the tracking "
                     f"controller {'inside' if inside else 'NOT inside'} the limits (peak "
                     f"command {max(rows[TRACKING]['max_abs_command_Nm']):.2f} N·m); the "
                     f"{target:g}× target is {verdict}. The robust LTI controller on the same "
                     f"weights: {versus[0]:.2f}× and {versus[1]:.2f}× the scheduled one's. "
                     f"{_computed_torque_phrase(rms)}")
    return lines


def _computed_torque_phrase(rms: dict) -> str:
    ct, tracking = rms[COMPUTED], rms[TRACKING]
    better = all(ct[j] < tracking[j] for j in range(2))
    return (f"Computed torque (the plant's exact model and the reference's acceleration): RMS "
            f"{ct[0]:.4f}, {ct[1]:.4f} rad, {'below' if better else 'not below'} the "
            f"scheduled controller's on both joints.")


def _computed_torque_lines(section: dict) -> list[str]:
    lines = []
    decay = section["designs"][TRACKING]["slowest_decay_rate"]
    for g in section["computed_torque"]:
        reason = {
            "peak": f"at the tracking controller's peak torque {g['tracking_peak_Nm']:.2f} N·m",
            "unreachable": f"no gain reaches the tracking controller's peak torque "
                           f"{g['tracking_peak_Nm']:.2f} N·m (its feed-forward, the exact "
                           "inverse dynamics, sets its peak)",
            "saturated": "the tracking controller saturates here"}[g["set_by"]]
        how = reason if g["set_by"] == "peak" else (
            f"{reason}: ω is the tracking design's slowest closed-loop decay rate, "
            f"{decay:.3f} s⁻¹")
        lines.append(f"- Computed torque on {g['manoeuvre']}: ω = "
                     f"{g['natural_frequency_rad_s']:.3f} rad/s, ζ = {g['damping_ratio']:g}, "
                     f"{how}.")
    return lines


#: The scheduling choices in the report's words.
CHOICES = {"jacobian_r": "Jacobian LPV in r (what the designs use)",
           "quasi_r": "quasi-LPV in r (least squares)", "quasi_r_s": "quasi-LPV in r, s₁, s₂"}


def _choice_lines(section: dict) -> list[str]:
    choices = section["scheduling_choices"]
    box = choices["box"]
    lines = [f"Model error of each choice of scheduling variables (r = cos φ, s_i = sin φ·ẋ_i; "
             f"rates within {box['rates_rad_s'][1]:.3g} rad/s, 1.2× the references' largest, "
             f"torques within {box['torques_Nm'][1]:g} N·m, any angles; ‖f − f̂‖/‖f‖ on "
             "seeded samples):", "",
             "| choice | max relative | RMS relative |", "|---|---|---|"]
    for key, label in CHOICES.items():
        e = choices[key]
        lines.append(f"| {label} | {e['max_relative']:.3g} | {e['rms_relative']:.3g} |")
    return lines + [""]


def _limit_text(section: dict) -> str:
    limits = _pair(section["torque_limits_Nm"], "g")
    if section["limit_coordinates"] == "absolute":
        return (f"torques limited to {limits} N·m on the paper's τ₁, τ₂ (the direct-drive arm's "
                "motor torques; the URDF's serial shoulder actuator applies τ₁ + τ₂)")
    return f"torques limited to {limits} N·m on the joint actuators (the URDF's effort limits)"


def _step_lines(h: dict) -> list[str]:
    bound = h["minimum_move_time"]
    rows = [r for r in h["rows"] if r["manoeuvre"] == bound["manoeuvre"]]
    limited = [LABELS[r["controller"]] for r in rows if r["saturated_fraction"] > 0]
    return [f"- On {bound['manoeuvre']} ({bound['step_rad']:g} rad steps) the torque limit is "
            f"reached by: {', '.join(limited) or 'none'}. The fastest rest-to-rest "
            f"{bound['step_rad']:g} rad move of joint 1 within the limit takes "
            f"{bound['time_s']:.3f} s (bang-bang at {bound['max_acceleration']:.2f} rad/s², "
            "velocity terms neglected: a yardstick, not a certificate); compare the settling "
            "times above."]


def _horizontal_markdown(h: dict, target: float) -> list[str]:
    c = h["model_check"]
    agree = c["gamma_agrees_approximate"] and c["gamma_agrees_exact"]
    return [
        "## The paper's arm from its URDF",
        "",
        f"- LFT from the URDF against eq. (1), largest entry difference over {MODEL_CHECK_POINTS} "
        f"r: {c['lft_max_difference_approximate']:.2e} (approximate), "
        f"{c['lft_max_difference_exact']:.2e} (exact).",
        f"- γ_opt, approximate form: URDF {c['gamma_optimal_approximate_urdf']:.6f}, eq. (1) "
        f"{c['gamma_optimal_approximate_hand_written']:.6f}; exact form: URDF "
        f"{c['gamma_optimal_exact_urdf']:.6f}, eq. (1) "
        f"{c['gamma_optimal_exact_hand_written']:.6f}: "
        f"{'the same' if agree else 'NOT the same'} to {c['gamma_rtol']:g} (relative; the "
        "solver's accuracy on this SDP).",
        "",
        *_choice_lines(h),
        *_design_lines(h), "",
        f"Runs on the MultibodyPlant, {_limit_text(h)}; the smooth manoeuvres start on the "
        "references:", "",
        *_table(h), "",
        *_ratio_lines(h, target), *_computed_torque_lines(h), *_step_lines(h), "",
    ]


def _vertical_markdown(v: dict, target: float, bound: float) -> list[str]:
    tracking = next(r for r in v["rows"] if r["controller"] == TRACKING)
    worst = max(tracking["max_abs_error_rad"])
    g = v["gravity_through_scheduling"]
    return [
        "## A vertical two-link arm with gravity",
        "",
        f"Joint coordinates, {_limit_text(v)}, the gravity torque at the measured configuration "
        "fed forward, the scheduled model the gravity-compensated arm. The full arm, gravity "
        "included, is a quasi-LPV model in (r, s₁, s₂, cos q₁, cos(q₁ + q₂)) with gravity its "
        f"offset c(ρ) (max relative error {g['error']['max_relative']:.2g}); the feed-forward "
        f"it gives at rest equals the plant's own to {g['feedforward_max_difference']:.2g} N·m "
        f"(of up to {g['feedforward_scale']:.3g} N·m).",
        "",
        *_choice_lines(v),
        *_design_lines(v), "",
        *_table(v), "",
        f"- The tracking scheduled controller follows the workspace manoeuvre within "
        f"{worst:.4f} rad (RMS {_pair(tracking['rms_error_rad'], '.4f')} rad): the stated bound "
        f"{bound:g} rad is {'met' if worst <= bound else 'NOT met'}.",
        *_ratio_lines(v, target), *_computed_torque_lines(v), "",
    ]


def format_report(r: dict) -> str:
    """The Markdown report, generated from the JSON report ``r`` alone."""
    settings = r["settings"]
    lines = ["# From a URDF to a scheduled controller that tracks", ""]
    lines += _horizontal_markdown(r["horizontal"], settings["rms_target"])
    lines += _vertical_markdown(r["vertical"], settings["rms_target"],
                                settings["vertical_error_bound_rad"])
    lines += ["Figures: " + ", ".join(r["figures"].values()), ""]
    return "\n".join(lines)


def register(groups) -> None:
    parser = groups["reproduce"].add_parser(
        "urdf", help="URDF arms: tracking-weight scheduling against the paper's weights, "
                     "robust LTI and computed torque on the MultibodyPlant",
        description="From a URDF to a scheduled controller that tracks (horizontal and "
                    "vertical two-link arms).")
    parser.add_argument("--out", default="results", help="output folder (default ./results)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run, format=format_report, output_names=OUTPUT_NAMES)

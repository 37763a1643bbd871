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

from ...diagrams.arm_comparison import compare_arm_controllers, matched_computed_torque
from ...diagrams.arm_loop import (
    ArmManoeuvre,
    minimum_jerk_manoeuvre,
    sweep_manoeuvre,
    workspace_manoeuvre,
)
from ...diagrams.urdf_arm import (
    actuator_effort_limits,
    arm_urdf_plant,
    urdf_arm_equations,
    vertical_arm_plant,
)
from ...synthesis.models.arm.analysis import scheduling_choice_errors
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

#: r-grid points on which the URDF's LFT is compared with eq. (1)'s.
MODEL_CHECK_POINTS = 41

#: The controllers' JSON names, and their labels in the tables and figures.
PAPER, TRACKING, ROBUST, COMPUTED = ("paper_weights_scheduled", "tracking_scheduled",
                                     "tracking_robust_lti", "computed_torque_pd")
LABELS = {PAPER: "paper weights, scheduled", TRACKING: "tracking weights, scheduled",
          ROBUST: "tracking weights, robust LTI", COMPUTED: "computed torque + PD"}


def progress(message: str):
    print(f"[reproduce urdf] {message}", file=sys.stderr, flush=True)


# -- the numbers ------------------------------------------------------------------------------
def _model_check(equations) -> dict:
    """The URDF's LFTs against eq. (1)'s on an r-grid, and γ_opt of both forms from each."""
    grid = np.linspace(-1.0, 1.0, MODEL_CHECK_POINTS)
    check = {}
    for exact in (False, True):
        name = "exact" if exact else "approximate"
        urdf, hand = arm_lft(exact, equations=equations), arm_lft(exact, equations=arm_equations())
        check[f"lft_max_difference_{name}"] = float(max(
            np.abs(urdf.evaluate(r=r) - hand.evaluate(r=r)).max() for r in grid))
        for source, eq in (("urdf", equations), ("hand_written", None)):
            design = design_arm(exact, with_lti=False, equations=eq).scheduled
            check[f"gamma_optimal_{name}_{source}"] = design.gamma_optimal
    return check


def _design_entry(design) -> dict:
    return {"gamma_optimal": design.gamma_optimal, "design_level": design.design_level,
            "frozen_worst_norm": design.verified_value, "certified": design.certified}


def _designs(equations, weights) -> tuple[dict, dict]:
    """The three controllers from the error and their design records."""
    paper = design_arm(True, with_lti=False, equations=equations).scheduled
    tracking = design_arm_tracking(weights, equations=equations)
    controllers = {PAPER: paper.controller, TRACKING: tracking.scheduled_controller,
                   ROBUST: tracking.robust_controller}
    records = {PAPER: _design_entry(paper), TRACKING: _design_entry(tracking.scheduled),
               ROBUST: _design_entry(tracking.robust)}
    return controllers, records


def _row_entry(row) -> dict:
    data = row.to_dict()
    data.pop("run")
    data["max_abs_error_rad"] = np.abs(row.run.reference - row.run.angles).max(axis=0).tolist()
    return data


def _rms_ratios(rows, manoeuvres) -> dict:
    by = {(r.controller, r.manoeuvre): r for r in rows}
    return {m.name: [by[PAPER, m.name].rms_error[j] / by[TRACKING, m.name].rms_error[j]
                     for j in range(2)]
            for m in manoeuvres if m.joint1_move_time > 0}


def _compare(plant, equations, weights, manoeuvres, loop: dict) -> tuple[dict, list]:
    """Designs, the runs of every controller on every manoeuvre, computed torque matched."""
    controllers, records = _designs(equations, weights)
    rows = compare_arm_controllers(plant, controllers, manoeuvres, progress=progress, **loop)
    target = next(r for r in rows if r.controller == TRACKING).peak_torque
    progress(f"computed torque: matching a peak torque of {target:.2f} N·m "
             f"on {manoeuvres[0].name}")
    plain = {**loop, "gravity_compensation": False}
    computed = matched_computed_torque(plant, manoeuvres[0], target, **plain)
    rows += compare_arm_controllers(plant, {COMPUTED: computed}, manoeuvres, progress=progress,
                                    **plain)
    section = {"designs": records, "tracking_weights": _weights(weights),
               "rows": [_row_entry(r) for r in rows],
               "rms_ratio": _rms_ratios(rows, manoeuvres),
               "computed_torque": {"natural_frequency_rad_s": computed.natural_frequency[0],
                                   "damping_ratio": computed.damping_ratio[0]}}
    return section, rows


def _horizontal(outputs: OutputFiles) -> dict:
    plant = arm_urdf_plant()
    equations = urdf_arm_equations(plant)
    progress("the paper's arm from its URDF: LFTs and γ_opt against eq. (1)")
    check = _model_check(equations)
    manoeuvres = [minimum_jerk_manoeuvre(ArmManoeuvre(), MOVE_TIME),
                  minimum_jerk_manoeuvre(sweep_manoeuvre(), MOVE_TIME), ArmManoeuvre()]
    limits = [HORIZONTAL_TORQUE_LIMIT] * 2
    section, rows = _compare(plant, equations, ARM_TRACKING_WEIGHTS, manoeuvres,
                             {"coordinates": "absolute", "torque_limits": limits})
    step = 2 * ArmManoeuvre().joint1_amplitude
    section.update(model_check=check, torque_limits_Nm=limits,
                   scheduling_choices=_choices(equations, "absolute"),
                   minimum_move_time=minimum_move_time(step, HORIZONTAL_TORQUE_LIMIT,
                                                       equations.M0, equations.M1))
    _plot(rows, manoeuvres[1].name, outputs, "urdf_horizontal.png",
          "The paper's arm (URDF, MultibodyPlant): sweep with minimum-jerk moves")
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
    section.update(torque_limits_Nm=limits, scheduling_choices=_choices(equations, "joint"))
    _plot(rows, manoeuvres[0].name, outputs, "urdf_vertical.png",
          "The vertical arm (URDF, MultibodyPlant, gravity fed forward): workspace manoeuvre")
    return section


def _choices(equations, coordinates: str) -> dict:
    progress(f"model error of the scheduling choices ({coordinates} coordinates)")
    errors = scheduling_choice_errors(equations, coordinates)
    return {name: value if name == "box" else value.to_dict() for name, value in errors.items()}


def _plot(rows, manoeuvre: str, outputs: OutputFiles, name: str, title: str) -> None:
    runs = {LABELS[r.controller]: r.run for r in rows if r.manoeuvre == manoeuvre}
    plot_arm_runs(runs, outputs.path(name), title)


def run(args) -> dict:
    outputs = OutputFiles(args.out, OUTPUT_NAMES)
    start = time.perf_counter()
    report = {"settings": {"backoff": DEFAULT_ARM_BACKOFF, "move_time_s": MOVE_TIME,
                           "rms_target": RMS_IMPROVEMENT_TARGET}}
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
def _table(section: dict) -> list[str]:
    lines = ["| manoeuvre | controller | RMS error (rad) | max abs error (rad) | peak torque (N·m) "
             "| saturated | joint-1 settling (s) |", "|---|---|---|---|---|---|---|"]
    for row in section["rows"]:
        settle = row["settling_time_s"]
        lines.append(
            f"| {row['manoeuvre']} | {LABELS[row['controller']]} | "
            f"{row['rms_error_rad'][0]:.4f}, {row['rms_error_rad'][1]:.4f} | "
            f"{row['max_abs_error_rad'][0]:.4f}, {row['max_abs_error_rad'][1]:.4f} | "
            f"{row['max_abs_torque_Nm'][0]:.2f}, {row['max_abs_torque_Nm'][1]:.2f} | "
            f"{100 * row['saturated_fraction']:.0f}% | "
            f"{'-' if settle is None else f'{settle:.2f}'} |")
    return lines


def _design_lines(section: dict) -> list[str]:
    lines = ["| design | γ_opt | design γ | worst frozen H∞ norm (41 r) | certified |",
             "|---|---|---|---|---|"]
    for name, d in section["designs"].items():
        lines.append(f"| {LABELS[name]} | {d['gamma_optimal']:.4f} | {d['design_level']:.4f} | "
                     f"{d['frozen_worst_norm']:.4f} | {d['certified']} |")
    return lines


def _ratio_lines(section: dict) -> list[str]:
    lines = []
    for name, ratio in section["rms_ratio"].items():
        verdict = "met" if min(ratio) >= RMS_IMPROVEMENT_TARGET else "NOT met"
        rows = {r["controller"]: r["rms_error_rad"] for r in section["rows"]
                if r["manoeuvre"] == name}
        versus = [rows[ROBUST][j] / rows[TRACKING][j] for j in range(2)]
        lines.append(f"- {name}: RMS error of the paper-weights controller over the tracking "
                     f"one: {ratio[0]:.1f}× (joint 1), {ratio[1]:.1f}× (joint 2); the "
                     f"{RMS_IMPROVEMENT_TARGET:g}× target is {verdict}. The robust LTI "
                     f"controller on the same weights: {versus[0]:.2f}× and {versus[1]:.2f}× "
                     f"the scheduled one's. {_computed_torque_phrase(rows)}")
    return lines


def _computed_torque_phrase(rows: dict) -> str:
    ct, tracking = rows[COMPUTED], rows[TRACKING]
    better = all(ct[j] < tracking[j] for j in range(2))
    return (f"Computed torque (the plant's exact model and the reference's acceleration): RMS "
            f"{ct[0]:.4f}, {ct[1]:.4f} rad, {'below' if better else 'not below'} the "
            f"scheduled controller's on both joints.")


#: The scheduling choices in the report's words.
CHOICES = {"jacobian_r": "Jacobian LPV in r (what the designs use)",
           "quasi_r": "quasi-LPV in r", "quasi_r_s": "quasi-LPV in r, s₁, s₂"}


def _choice_lines(section: dict) -> list[str]:
    choices = section["scheduling_choices"]
    box = choices["box"]
    lines = [f"Model error of each choice of scheduling variables (r = cos φ, s_i = sin φ·ẋ_i; "
             f"rates within {box['rates_rad_s'][1]:g} rad/s, torques within "
             f"{box['torques_Nm'][1]:g} N·m, any angles; ‖f − f̂‖/‖f‖ on seeded samples):", "",
             "| choice | max relative | RMS relative |", "|---|---|---|"]
    for key, label in CHOICES.items():
        e = choices[key]
        lines.append(f"| {label} | {e['max_relative']:.3g} | {e['rms_relative']:.3g} |")
    return lines + [""]


def _horizontal_markdown(h: dict) -> list[str]:
    c, bound = h["model_check"], h["minimum_move_time"]
    ct = h["computed_torque"]
    return [
        "## The paper's arm from its URDF",
        "",
        f"- LFT from the URDF against eq. (1), largest entry difference over {MODEL_CHECK_POINTS} "
        f"r: {c['lft_max_difference_approximate']:.2e} (approximate), "
        f"{c['lft_max_difference_exact']:.2e} (exact).",
        f"- γ_opt, approximate form: URDF {c['gamma_optimal_approximate_urdf']:.6f}, eq. (1) "
        f"{c['gamma_optimal_approximate_hand_written']:.6f}; exact form: URDF "
        f"{c['gamma_optimal_exact_urdf']:.6f}, eq. (1) "
        f"{c['gamma_optimal_exact_hand_written']:.6f}.",
        "",
        *_choice_lines(h),
        *_design_lines(h), "",
        f"Runs on the MultibodyPlant, torques limited to {h['torque_limits_Nm'][0]:g} N·m; "
        f"computed torque at ω = {ct['natural_frequency_rad_s']:.3f} rad/s (ζ = "
        f"{ct['damping_ratio']:g}), the tracking controller's peak torque on the first manoeuvre:",
        "",
        *_table(h), "",
        *_ratio_lines(h),
        f"- The paper's steps (1 rad) are torque-limited: the fastest rest-to-rest 1 rad move "
        f"of joint 1 at {h['torque_limits_Nm'][0]:g} N·m takes {bound['time_s']:.3f} s "
        f"(bang-bang at {bound['max_acceleration']:.2f} rad/s², velocity terms neglected: a "
        "yardstick, not a certificate); compare the settling times above.",
        "",
    ]


def _vertical_markdown(v: dict) -> list[str]:
    tracking = next(r for r in v["rows"] if r["controller"] == TRACKING)
    return [
        "## A vertical two-link arm with gravity",
        "",
        f"Joint coordinates, effort limits {v['torque_limits_Nm']} N·m (the URDF's), the "
        "gravity torque at the measured configuration fed forward, the scheduled model the "
        "gravity-compensated arm.",
        "",
        *_choice_lines(v),
        *_design_lines(v), "",
        *_table(v), "",
        f"- The tracking scheduled controller follows the workspace manoeuvre within "
        f"{max(tracking['max_abs_error_rad']):.4f} rad (RMS {tracking['rms_error_rad'][0]:.4f}, "
        f"{tracking['rms_error_rad'][1]:.4f} rad).",
        *_ratio_lines(v), "",
    ]


def format_report(r: dict) -> str:
    """The Markdown report, generated from the JSON report ``r`` alone."""
    lines = ["# From a URDF to a scheduled controller that tracks", ""]
    lines += _horizontal_markdown(r["horizontal"]) + _vertical_markdown(r["vertical"])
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

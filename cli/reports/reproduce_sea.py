"""``hinfblocks reproduce sea``: the reproduction report of Yu & Zou (2019), Table 1 and Figs. 3-5.

Writes ``sea_report.md``, ``sea_report.json`` and ``sea_fig3_chirp.png``,
``sea_fig4_error_magnitude.png``, ``sea_fig5_impedance_bode.png`` (and the lab
figures) into ``--out``; the paths are checked before the work and the files
written together at the end (:class:`~hinfblocks.cli.output.OutputFiles`).
JSON keys (public): ``rows`` (per Table 1 row: ``paper`` values,
``paper_gain_candidates`` with their stability, ``paper_verdict``, ``ours_paper``
and ``ours_refined`` designs), ``rfds_vs_ffds``, ``paper_gain_check``, ``lab``
(robust, passive and 2 kHz designs, see
:mod:`hinfblocks.cli.reports.reproduce_sea_lab`), ``figures``, ``settings``.
The published data and what they imply come from
:mod:`hinfblocks.synthesis.models.sea.paper`.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

from ...synthesis.models.sea.analysis import band_edge_gains, error_peak, printed_gain_check
from ...synthesis.models.sea.model import BAND_HZ, SAMPLE_RATE_HZ, SPRING_STIFFNESS
from ...synthesis.models.sea.paper import (
    PAPER_FFDS,
    PAPER_GAIN,
    PAPER_RFDS,
    PAPER_WATER_BED,
    TABLE1,
    TABLE1_GAMMA,
    implied_gain_verdict,
    implied_gains,
    table1_row,
)
from ...synthesis.models.sea.problems import DEFAULT_DECAY, sea_problem
from ...synthesis.sof.methods import sof_design
from ...synthesis.sof.refine import refined_synthesis
from ..commands.sea_design import pairs
from ..output import OutputFiles
from ..plots import chirp_figure, error_magnitude_figure, impedance_figure
from .reproduce_sea_lab import LAB_FIGURES, lab_figures, lab_markdown, lab_report

KS = SPRING_STIFFNESS
#: The stiffness ratio of the paper's printed gain, its RFDS/FFDS comparison and Figs. 3-5.
COMPARISON_RATIO = 0.6
#: The chirp of section 4.1 (the simulation's defaults), as the report states it.
CHIRP_TEXT = "1 rad, 0 -> 5 Hz over 10 s"

#: The figures of the main report, by their key in ``figures``.
FIGURES = {"fig3": "sea_fig3_chirp.png", "fig4": "sea_fig4_error_magnitude.png",
           "fig5": "sea_fig5_impedance_bode.png"}
#: Every file the report writes.
OUTPUT_NAMES = ("sea_report.md", "sea_report.json", *FIGURES.values(), *LAB_FIGURES.values())


def progress(message: str):
    print(f"[reproduce sea] {message}", file=sys.stderr, flush=True)


def chirp(gain, ratio):
    """The 2 kHz chirp simulation of a gain (the report's simulation column)."""
    from ...diagrams.sea_loop import simulate_chirp

    # The report shows every gain's run, stable or not (its "stable" says which).
    return simulate_chirp(list(gain), ratio, rate_hz=SAMPLE_RATE_HZ, allow_unstable=True)


def design_summary(result, ratio, sim=None) -> dict:
    """The JSON row of one design; ``sim`` is its :func:`chirp` (run here when not given)."""
    out = {
        "gain": [float(k) for k in result.gain[0]],
        "claimed_bound": result.design_level,
        "band_peak": result.verified_value,
        "certified": bool(result.certified),
        "stable": bool(result.stable),
        "movable_poles": pairs(result.movable_poles),
        "at_band_edge": band_edge_gains(result.closed_loop, BAND_HZ),
        "synthesis_time_s": result.design_time,
        "n_sdp": result.solver_stats.n_sdp,
    }
    sim = sim if sim is not None else chirp(result.gain[0], ratio)
    out["chirp"] = {"max_abs_error": sim.max_abs_error, "sum_sq_error": sim.sum_sq_error,
                    "max_abs_speed": sim.max_abs_speed, "sample_time": sim.sample_time,
                    "stable": sim.stable}
    return out


def table1_row_report(ratio: float):
    """``(row, refined design, its chirp)`` of one Table 1 row: the paper's values, the gains
    they imply, and our heuristic and refined designs at its γ_e."""
    paper = table1_row(ratio)
    candidates = implied_gains(ratio, paper["T_we_at_wl"], paper["T_wu_at_wl"])
    problem = sea_problem(ratio, decay=DEFAULT_DECAY)
    ours_paper = sof_design(problem, "paper", TABLE1_GAMMA[ratio])
    # The refinement from the paper design just computed (what sof_design(problem, "refined",
    # gamma) would recompute); its time includes that heuristic's, as its n_sdp does.
    ours_refined = refined_synthesis(problem, ours_paper)
    ours_refined = dataclasses.replace(
        ours_refined, design_time=ours_refined.design_time + ours_paper.design_time)
    sim_refined = chirp(ours_refined.gain[0], ratio)
    row = {
        "stiffness_ratio": ratio,
        "paper": paper,
        "paper_gain_candidates": candidates,
        "paper_verdict": implied_gain_verdict(candidates),
        "ours_paper": design_summary(ours_paper, ratio),
        "ours_refined": design_summary(ours_refined, ratio, sim_refined),
    }
    return row, ours_refined, sim_refined


def rfds_vs_ffds(rfds, sim_r):
    """``(comparison, FFDS design, its chirp)``: section 4.1's comparison at 0.6 K_s."""
    ratio = COMPARISON_RATIO
    ffds = sof_design(sea_problem(ratio, decay=DEFAULT_DECAY), "full-frequency")
    sim_f = chirp(ffds.gain[0], ratio)
    comparison = {
        "rfds": {"gain": rfds.gain[0].tolist(), "max_abs_error": sim_r.max_abs_error,
                 "sum_sq_error": sim_r.sum_sq_error,
                 "water_bed": error_peak(rfds.gain[0], ratio * KS)},
        "ffds": {"gain": ffds.gain[0].tolist(), "max_abs_error": sim_f.max_abs_error,
                 "sum_sq_error": sim_f.sum_sq_error, "hinf_norm": ffds.verified_value,
                 "water_bed": error_peak(ffds.gain[0], ratio * KS)},
        "sample_time": sim_r.sample_time,
        "paper": {"rfds": list(PAPER_RFDS), "ffds": list(PAPER_FFDS)},
    }
    return comparison, ffds, sim_f


def paper_gain_check() -> dict:
    """The printed gain of eq. (31): its poles, effective gain a, water bed, stable interval."""
    check = printed_gain_check(COMPARISON_RATIO)
    return check | {"poles": pairs(check["poles"])}


def write_report(outputs: OutputFiles, report: dict, sims: dict) -> None:
    """Draw the figures and write the JSON and Markdown report into ``outputs``."""
    progress("figures")
    (rfds, sim_r), (ffds, sim_f) = sims["rfds"], sims["ffds"]
    figures = {
        "fig3": outputs.save_figure(FIGURES["fig3"], chirp_figure(
            sim_r, {"e (full-frequency design)": (sim_f.time, sim_f.error)})),
        "fig4": outputs.save_figure(FIGURES["fig4"], error_magnitude_figure(
            {"RFDS (refined)": rfds.gain[0], "FFDS (full frequency)": ffds.gain[0],
             "paper's K (unstable loop)": PAPER_GAIN}, COMPARISON_RATIO)),
        "fig5": outputs.save_figure(FIGURES["fig5"], impedance_figure(
            {"Ẑ (RFDS)": rfds.gain[0], "Ẑ (FFDS)": ffds.gain[0]}, COMPARISON_RATIO)),
        **lab_figures(outputs, report["lab"]),
    }
    report["figures"] = {name: str(path) for name, path in figures.items()}
    outputs.write_json("sea_report.json", report, indent=1)
    outputs.write_text("sea_report.md", markdown(report))


def run(args) -> dict:
    outputs = OutputFiles(args.out, OUTPUT_NAMES)  # checked before the work
    start = time.perf_counter()
    rows, refined = [], {}
    for i, ratio in enumerate(sorted(TABLE1)):
        progress(f"Table 1 row {i + 1}/{len(TABLE1)}: Z_d = {ratio:g} K_s")
        row, *refined[ratio] = table1_row_report(ratio)
        rows.append(row)
    progress(f"RFDS vs FFDS at {COMPARISON_RATIO:g} K_s")
    rfds, sim_r = refined[COMPARISON_RATIO]  # that row's refined design and its chirp
    comparison, ffds, sim_f = rfds_vs_ffds(rfds, sim_r)
    progress("the paper's printed gain")
    report = {
        "settings": {"band_hz": BAND_HZ, "decay": DEFAULT_DECAY, "rate_hz": SAMPLE_RATE_HZ,
                     "chirp": CHIRP_TEXT, "wall_time_s": 0.0},
        "rows": rows,
        "rfds_vs_ffds": comparison,
        "paper_gain_check": paper_gain_check(),
        "lab": lab_report(rows, progress, rfds),
        "figures": {},
    }
    with outputs:
        report["settings"]["wall_time_s"] = time.perf_counter() - start
        write_report(outputs, report, {"rfds": (rfds, sim_r), "ffds": (ffds, sim_f)})
    report["report"] = str(outputs.targets["sea_report.md"])
    progress(f"done in {time.perf_counter() - start:.1f} s: {report['report']}")
    return report


def _paper_gain_lines(report: dict) -> list[str]:
    check = report["paper_gain_check"]
    a_min, a_max = check["stable_a_interval"]
    claimed_db, claimed_hz = PAPER_WATER_BED
    return [
        "## The paper's printed gain (eq. 31)",
        "",
        f"K = {check['gain']} gives a = K1 - K2 = {check['a']:.1f}; the SEA loop is stable only "
        f"for {a_min:.2f} < a < {a_max:.2f}. Poles: "
        + ", ".join(f"{re:.4g}{im:+.4g}j" for re, im in check["poles"])
        + f" -> **{'stable' if check['stable'] else 'UNSTABLE'}**. Its |T_we| peaks at "
        f"{check['water_bed']['frequency_hz']:.2f} Hz ({check['water_bed']['peak_db']:.1f} dB): "
        f"the paper's '{claimed_db:g} dB water-bed peak at {claimed_hz:g} Hz' is this "
        f"{'stable' if check['stable'] else 'unstable'} pole pair.",
        "",
    ]


def _table1_lines(report: dict) -> list[str]:
    lines = [
        "## Table 1, row by row",
        "",
        "| Z_d/K_s | paper γ_e | paper abs(T_we~(jω_l)) | paper sim max e | implied gains | "
        "ours (paper method): peak / abs(T_we~(jω_l)) / max e | "
        "ours (refined): peak / abs(T_we~(jω_l)) / max e / sum e² |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in report["rows"]:
        p, op, orf = row["paper"], row["ours_paper"], row["ours_refined"]
        lines.append(
            f"| {row['stiffness_ratio']:g} | {p['gamma_e']:.3f} | {p['T_we_tilde_at_wl']:.4f} | "
            f"{p['sim_max_error']:.4f} | {row['paper_verdict']} "
            f"({len(row['paper_gain_candidates'])} fits) | {op['band_peak']:.4f} / "
            f"{op['at_band_edge']['e_tilde']:.4f} / "
            f"{op['chirp']['max_abs_error']:.4f} | {orf['band_peak']:.4f} / "
            f"{orf['at_band_edge']['e_tilde']:.4f} / {orf['chirp']['max_abs_error']:.4f} / "
            f"{orf['chirp']['sum_sq_error']:.4f} |"
        )
    designs = [row[k] for row in report["rows"] for k in ("ours_paper", "ours_refined")]
    every = ("Every one of our gains is" if all(d["stable"] and d["certified"] for d in designs)
             else "Not every one of our gains is")
    lines += [
        "",
        "'implied gains': the effective gains (a, b) that reproduce the row's printed "
        "abs(T_we(jω_l)) and abs(T_wu(jω_l)); 'unstable' means every such gain closes an unstable "
        f"loop, so the row's small errors come from a loop that would diverge. {every} "
        f"stable (SEA loop poles left of -{report['settings']['decay']:g} rad/s) and "
        "GKYP-certified; their band peaks are the verified maxima over the whole band, not the "
        "value at ω_l only.",
        "",
    ]
    return lines


def _comparison_lines(report: dict) -> list[str]:
    c = report["rfds_vs_ffds"]
    return [
        f"## RFDS vs FFDS at Z_d = {COMPARISON_RATIO:g} K_s (simulation)",
        "",
        f"| design | max abs(e) (N·m) | sum e² (N·m)², every {c['sample_time']:g} s | "
        "abs(T_we) peak |",
        "|---|---|---|---|",
        f"| ours RFDS (refined) | {c['rfds']['max_abs_error']:.4f} | "
        f"{c['rfds']['sum_sq_error']:.4f} | {c['rfds']['water_bed']['peak_db']:.1f} dB at "
        f"{c['rfds']['water_bed']['frequency_hz']:.2f} Hz |",
        f"| ours FFDS | {c['ffds']['max_abs_error']:.4f} | {c['ffds']['sum_sq_error']:.4f} | "
        f"{c['ffds']['water_bed']['peak_db']:.1f} dB at "
        f"{c['ffds']['water_bed']['frequency_hz']:.2f} Hz |",
        f"| paper RFDS | {c['paper']['rfds'][0]:.4f} | {c['paper']['rfds'][1]:.4f} | - |",
        f"| paper FFDS | {c['paper']['ffds'][0]:.4f} | {c['paper']['ffds'][1]:.4f} | - |",
        "",
    ]


def markdown(report: dict) -> str:
    """The Markdown report, every number taken from ``report``."""
    settings = report["settings"]
    lines = [
        "# Reproduction: Yu & Zou (2019), stiffness control of a cable SEA with RFDS",
        "",
        f"Band 0-{settings['band_hz']:g} Hz, decay margin {settings['decay']:g} rad/s on the "
        f"SEA loop poles, chirp {settings['chirp']}, controller at {settings['rate_hz']:g} Hz.",
        "",
    ]
    lines += _paper_gain_lines(report) + _table1_lines(report) + _comparison_lines(report)
    lines += lab_markdown(report["lab"], settings) + ["", "## Figures", ""]
    lines += [f"![{name}]({Path(path).name})" for name, path in report["figures"].items()]
    return "\n".join(lines) + "\n"


def format_report(report: dict) -> str:
    c = report["rfds_vs_ffds"]
    lines = ["SEA reproduction (Yu & Zou 2019)", f"  report: {report['report']}",
             "  Z_d/K_s  paper-verdict  ours-refined-peak  ours-refined-max|e|  paper-sim-max|e|"]
    for row in report["rows"]:
        lines.append(f"  {row['stiffness_ratio']:<7g}  {row['paper_verdict']:<13}  "
                     f"{row['ours_refined']['band_peak']:<17.4g}  "
                     f"{row['ours_refined']['chirp']['max_abs_error']:<19.4g}  "
                     f"{row['paper']['sim_max_error']:.4g}")
    lines.append(f"  RFDS vs FFDS at {COMPARISON_RATIO:g} K_s: max|e| "
                 f"{c['rfds']['max_abs_error']:.4g} vs {c['ffds']['max_abs_error']:.4g} N·m; "
                 f"sum e^2 {c['rfds']['sum_sq_error']:.4g} vs {c['ffds']['sum_sq_error']:.4g} "
                 "(N·m)^2")
    robust, sampled = report["lab"]["robust"], report["lab"]["sampled"]
    sample = robust["sample"]
    lines.append(f"  robust ({robust['plant_set']}): claim {robust['claimed_bound']:.4g}, worst "
                 f"of {sample['size']} sampled plants {sample['worst_peak']:.4g}; nominal gain "
                 f"unstable on {robust['nominal_sample']['unstable']} of them")
    lines.append(f"  {sampled['rate_hz']:g} Hz: discrete design peak "
                 f"{sampled['discrete_band_peak']:.5g}, continuous design run sampled "
                 f"{sampled['continuous_sampled_peak']:.5g}")
    return "\n".join(lines)


def register(groups) -> None:
    parser = groups["reproduce"].add_parser(
        "sea", help="Yu & Zou (2019): Table 1, RFDS vs FFDS, Figs. 3-5",
        description="Reproduce the SEA paper's results with our verified designs.",
    )
    parser.add_argument("--out", default="results", help="output folder (default ./results)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run, format=format_report, output_names=OUTPUT_NAMES)

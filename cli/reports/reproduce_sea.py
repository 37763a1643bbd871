"""``hinfblocks reproduce sea``: the reproduction report of Yu & Zou (2019), Table 1 and Figs. 3-5.

Writes ``sea_report.md``, ``sea_report.json`` and ``sea_fig3_chirp.png``,
``sea_fig4_error_magnitude.png``, ``sea_fig5_impedance_bode.png`` into
``--out``. JSON keys (public): ``rows`` (per Table 1 row: ``paper`` values,
``paper_gain_candidates`` with their stability, ``paper_verdict``, ``ours_paper``
and ``ours_refined`` designs), ``rfds_vs_ffds``, ``paper_gain_check``,
``lab`` (issue 6: robust, passive and 2 kHz designs, see
:mod:`hinfblocks.cli.reproduce_sea_lab`), ``figures``, ``settings``.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from ...synthesis.models.sea.design import DEFAULT_DECAY, TABLE1_GAMMA, design, sea_problem
from ...synthesis.models.sea.model import (
    BAND_HZ,
    SAMPLE_RATE_HZ,
    SeaParameters,
    characteristic_polynomial,
    closed_loop_responses,
)
from ...synthesis.sof.refine import refined_synthesis
from ..commands.sea_design import band_edge_gains, pairs
from .reproduce_sea_lab import lab_figures, lab_markdown, lab_report

PARAMS = SeaParameters()
KS = PARAMS.spring_stiffness
#: The gain printed in eq. (31) for Z_d = 0.6 K_s.
PAPER_GAIN = (7.4, -1779.3)
#: Table 1 of the paper, per Z_d/K_s: γ_e, |T_we~(jω_l)|, |T_we(jω_l)|, |T_wu(jω_l)|,
#: simulated max |e| (N·m), simulated max ω_d (rad/s), experimental max |e|, max ω_d.
TABLE1 = {
    0.1: (0.143, 0.0364, 0.0169, 29.82, 0.0170, 30.02, 0.0171, 27.79),
    0.2: (0.132, 0.0320, 0.0148, 26.50, 0.0150, 26.87, 0.0119, 20.10),
    0.3: (0.120, 0.0286, 0.0133, 23.22, 0.0133, 23.24, 0.0092, 15.77),
    0.4: (0.108, 0.0240, 0.0111, 19.89, 0.0117, 21.02, 0.0085, 14.55),
    0.5: (0.094, 0.0200, 0.0093, 16.58, 0.0096, 17.25, 0.0076, 13.64),
    0.6: (0.080, 0.0160, 0.0074, 13.27, 0.0075, 13.42, 0.0060, 10.37),
    0.7: (0.066, 0.0122, 0.0057, 9.97, 0.0057, 10.00, 0.0044, 7.50),
    0.8: (0.050, 0.0090, 0.0042, 6.68, 0.0042, 6.69, 0.0034, 5.78),
    0.9: (0.030, 0.0058, 0.0027, 3.37, 0.0027, 3.37, 0.0031, 2.93),
    1.0: (0.001, 0.0000, 0.0000, 0.00, 0.0000, 0.00, 0.0017, 0.50),
}
TABLE1_KEYS = ("gamma_e", "T_we_tilde_at_wl", "T_we_at_wl", "T_wu_at_wl", "sim_max_error",
               "sim_max_speed", "exp_max_error", "exp_max_speed")
#: Section 4.1: RFDS vs FFDS at 0.6 K_s in simulation (max |e| N·m, sum e² (N·m)²).
PAPER_RFDS = (0.0075, 0.1911)
PAPER_FFDS = (0.0126, 0.5887)


def progress(message: str):
    print(f"[reproduce sea] {message}", file=sys.stderr, flush=True)


def implied_gains(ratio: float, t_we: float, t_wu: float, band_hz: float = BAND_HZ):
    """Effective gains (a, b) consistent with Table 1's |T_we(jω_l)| and |T_wu(jω_l)|.

    For each a, |T_wu| = |b| / |1 - a G1(jω_l)| fixes |b|; both signs are tried
    and the roots in a of the |T_we| residual are collected. Returns a list of
    ``{"a", "b", "stable", "rightmost_pole"}``.
    """
    if t_wu == 0:
        return []
    kd = ratio * KS
    s = np.array([2j * np.pi * band_hz])
    g1 = (np.polyval(PARAMS.g1_numerator, s) / np.polyval(PARAMS.g1_denominator, s))[0]
    found = []
    for sign in (1.0, -1.0):
        def residual(a, sign=sign):
            b = sign * t_wu * abs(1 - a * g1)
            return abs((KS - kd) + b * g1 / (1 - a * g1)) - t_we

        grid = np.linspace(-5.0, 4000.0, 8001)
        values = np.array([residual(a) for a in grid])
        for i in np.nonzero(np.sign(values[:-1]) != np.sign(values[1:]))[0]:
            a = brentq(residual, grid[i], grid[i + 1])
            b = sign * t_wu * abs(1 - a * g1)
            k2 = (b - a * KS) / kd if kd else 0.0
            roots = np.roots(characteristic_polynomial([a + k2, k2]))
            found.append({"a": float(a), "b": float(b), "stable": bool(roots.real.max() < 0),
                          "rightmost_pole": [float(roots[np.argmax(roots.real)].real),
                                             float(abs(roots[np.argmax(roots.real)].imag))]})
    return found


def chirp(gain, ratio):
    from ...diagrams.sea_loop import simulate_chirp

    return simulate_chirp(list(gain), ratio, rate_hz=SAMPLE_RATE_HZ)


def design_summary(result, ratio, sim=None) -> dict:
    """The JSON row of one design; ``sim`` is its :func:`chirp` (run here when not given)."""
    out = {
        "gain": [float(k) for k in result.gain[0]],
        "claimed_bound": result.claimed_bound,
        "band_peak": result.band_peak,
        "certified": bool(result.certified),
        "stable": bool(result.stable),
        "movable_poles": pairs(result.movable_poles),
        "at_band_edge": band_edge_gains(result.closed_loop, BAND_HZ),
        "synthesis_time_s": result.synthesis_time,
        "n_sdp": result.stats["n_sdp"],
    }
    sim = sim if sim is not None else chirp(result.gain[0], ratio)
    out["chirp"] = {"max_abs_error": sim.max_abs_error, "sum_sq_error": sim.sum_sq_error,
                    "max_abs_speed": sim.max_abs_speed, "sample_time": sim.sample_time,
                    "stable": sim.stable}
    return out


def water_bed(gain, ratio):
    """Peak of |T_we(jω)| over 0.1-1000 rad/s: value (dB of N·m/rad), frequency (Hz)."""
    w = np.geomspace(0.1, 1000, 20000)
    mag = np.abs(closed_loop_responses(gain, ratio * KS, 1j * w)["e"])
    i = int(np.argmax(mag))
    return {"peak_db": float(20 * np.log10(mag[i])), "frequency_hz": float(w[i] / (2 * np.pi))}


def figures(out: Path, rfds, ffds, sim_r, sim_f, ratio) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..plots import plot_chirp

    paths = {}
    paths["fig3"] = str(plot_chirp(sim_r, out / "sea_fig3_chirp.png",
                                   {"e (full-frequency design)": (sim_f.time, sim_f.error)}))
    w = np.geomspace(0.1, 2000, 4000)
    s = 1j * w
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for label, gain in (("RFDS (refined)", rfds), ("FFDS (full frequency)", ffds),
                        ("paper's K (unstable loop)", PAPER_GAIN)):
        mag = np.abs(closed_loop_responses(gain, ratio * KS, s)["e"])
        ax.semilogx(w / (2 * np.pi), 20 * np.log10(mag), label=label)
    ax.axvspan(w[0] / (2 * np.pi), BAND_HZ, color="0.9", label="0-5 Hz band")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("|T_we(jω)| (dB, N·m/rad)")
    ax.set_title(f"Torque-error magnitude at Z_d = {ratio:g} K_s (cf. Fig. 4)")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    path = out / "sea_fig4_error_magnitude.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    paths["fig4"] = str(path)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    kd = ratio * KS
    z_d = kd / s
    for label, gain in (("Ẑ (RFDS)", rfds), ("Ẑ (FFDS)", ffds)):
        z = -closed_loop_responses(gain, kd, s)["tau_h"] / s  # Z = τ_h / (-φ_h), eq. (1)
        ax1.semilogx(w / (2 * np.pi), 20 * np.log10(np.abs(z)), label=label)
        ax2.semilogx(w / (2 * np.pi), np.degrees(np.angle(z)), label=label)
    ax1.semilogx(w / (2 * np.pi), 20 * np.log10(np.abs(z_d)), "k--", label="Ẑ_d = K_d/s")
    ax2.semilogx(w / (2 * np.pi), np.degrees(np.angle(z_d)), "k--", label="Ẑ_d")
    ax1.set_ylabel("magnitude (dB)")
    ax2.set_ylabel("phase (deg)")
    ax2.set_xlabel("frequency (Hz)")
    ax1.legend()
    ax1.set_title("Bode plots of Ẑ = Z/s and Ẑ_d (cf. Fig. 5)")
    fig.tight_layout()
    path = out / "sea_fig5_impedance_bode.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    paths["fig5"] = str(path)
    return paths


def run(args) -> dict:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    rows, refined = [], {}
    for i, (ratio, values) in enumerate(sorted(TABLE1.items())):
        progress(f"Table 1 row {i + 1}/{len(TABLE1)}: Z_d = {ratio:g} K_s")
        paper = dict(zip(TABLE1_KEYS, values, strict=True))
        candidates = implied_gains(ratio, paper["T_we_at_wl"], paper["T_wu_at_wl"])
        if not candidates:
            verdict = "no gain implied (zero rows)"
        elif all(not c["stable"] for c in candidates):
            verdict = "unstable"
        elif all(c["stable"] for c in candidates):
            verdict = "stable"
        else:
            verdict = "ambiguous"
        problem = sea_problem(ratio, decay=DEFAULT_DECAY)
        ours_paper = design(problem, "paper", TABLE1_GAMMA[ratio])
        # The refinement from the paper design just computed (what design(problem,
        # "refined", gamma) would recompute); its time includes that heuristic's, as its
        # n_sdp does.
        ours_refined = refined_synthesis(problem, ours_paper)
        ours_refined = dataclasses.replace(
            ours_refined, synthesis_time=ours_refined.synthesis_time + ours_paper.synthesis_time)
        sim_refined = chirp(ours_refined.gain[0], ratio)
        refined[ratio] = (ours_refined, sim_refined)
        rows.append({
            "stiffness_ratio": ratio,
            "paper": paper,
            "paper_gain_candidates": candidates,
            "paper_verdict": verdict,
            "ours_paper": design_summary(ours_paper, ratio),
            "ours_refined": design_summary(ours_refined, ratio, sim_refined),
        })
    progress("RFDS vs FFDS at 0.6 K_s")
    rfds, sim_r = refined[0.6]  # the 0.6 K_s row's refined design and chirp
    ffds = design(sea_problem(0.6, decay=DEFAULT_DECAY), "full-frequency")
    sim_f = chirp(ffds.gain[0], 0.6)
    comparison = {
        "rfds": {"gain": rfds.gain[0].tolist(), "max_abs_error": sim_r.max_abs_error,
                 "sum_sq_error": sim_r.sum_sq_error, "water_bed": water_bed(rfds.gain[0], 0.6)},
        "ffds": {"gain": ffds.gain[0].tolist(), "max_abs_error": sim_f.max_abs_error,
                 "sum_sq_error": sim_f.sum_sq_error, "hinf_norm": ffds.band_peak,
                 "water_bed": water_bed(ffds.gain[0], 0.6)},
        "sample_time": sim_r.sample_time,
        "paper": {"rfds": list(PAPER_RFDS), "ffds": list(PAPER_FFDS)},
    }
    progress("the paper's printed gain")
    roots = np.roots(characteristic_polynomial(PAPER_GAIN))
    paper_check = {"gain": list(PAPER_GAIN), "poles": pairs(roots),
                   "stable": bool(roots.real.max() < 0),
                   "a": PAPER_GAIN[0] - PAPER_GAIN[1],
                   "water_bed": water_bed(PAPER_GAIN, 0.6)}
    lab = lab_report(rows, progress, rfds)
    progress("figures")
    figs = figures(out, rfds.gain[0], ffds.gain[0], sim_r, sim_f, 0.6)
    figs.update(lab_figures(out, lab))
    report = {
        "settings": {"band_hz": BAND_HZ, "decay": DEFAULT_DECAY, "rate_hz": SAMPLE_RATE_HZ,
                     "chirp": "1 rad, 0 -> 5 Hz over 10 s", "wall_time_s": 0.0},
        "rows": rows,
        "rfds_vs_ffds": comparison,
        "paper_gain_check": paper_check,
        "lab": lab,
        "figures": figs,
    }
    report["settings"]["wall_time_s"] = time.perf_counter() - start
    (out / "sea_report.json").write_text(json.dumps(report, indent=1))
    (out / "sea_report.md").write_text(markdown(report))
    progress(f"done in {report['settings']['wall_time_s']:.1f} s: {out / 'sea_report.md'}")
    report["report"] = str(out / "sea_report.md")
    return report


def markdown(report: dict) -> str:
    check = report["paper_gain_check"]
    lines = [
        "# Reproduction: Yu & Zou (2019), stiffness control of a cable SEA with RFDS",
        "",
        f"Band 0-{report['settings']['band_hz']:g} Hz, decay margin "
        f"{report['settings']['decay']:g} rad/s on the SEA loop poles, chirp "
        f"{report['settings']['chirp']}, controller at {report['settings']['rate_hz']:g} Hz.",
        "",
        "## The paper's printed gain (eq. 31)",
        "",
        f"K = {check['gain']} gives a = K1 - K2 = {check['a']:.1f}; the SEA loop is stable only "
        "for -4.97 < a < 1750.33. Poles: "
        + ", ".join(f"{re:.4g}{im:+.4g}j" for re, im in check["poles"])
        + f" -> **{'stable' if check['stable'] else 'UNSTABLE'}**. Its |T_we| peaks at "
        f"{check['water_bed']['frequency_hz']:.2f} Hz ({check['water_bed']['peak_db']:.1f} dB): "
        "the paper's '3 dB water-bed peak at 12.4 Hz' is this unstable pole pair.",
        "",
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
    lines += [
        "",
        "'implied gains': the effective gains (a, b) that reproduce the row's printed "
        "abs(T_we(jω_l)) and abs(T_wu(jω_l)); 'unstable' means every such gain closes an unstable "
        "loop, so the row's small errors come from a loop that would diverge. Every one of our "
        "gains is stable (SEA loop poles left of -0.5 rad/s) and GKYP-certified; their band "
        "peaks are the verified maxima over the whole band, not the value at ω_l only.",
        "",
        "## RFDS vs FFDS at Z_d = 0.6 K_s (simulation)",
        "",
    ]
    c = report["rfds_vs_ffds"]
    lines += [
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
    lines += lab_markdown(report["lab"]) + ["", "## Figures", ""]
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
    lines.append(f"  RFDS vs FFDS at 0.6 K_s: max|e| {c['rfds']['max_abs_error']:.4g} vs "
                 f"{c['ffds']['max_abs_error']:.4g} N·m; sum e^2 {c['rfds']['sum_sq_error']:.4g} "
                 f"vs {c['ffds']['sum_sq_error']:.4g} (N·m)^2")
    robust, sampled = report["lab"]["robust"], report["lab"]["sampled"]
    sample = robust["sample"]
    lines.append(f"  robust (spring ±20%, poles ±10%): claim {robust['claimed_bound']:.4g}, worst "
                 f"of {sample['size']} sampled plants {sample['worst_peak']:.4g}; nominal gain "
                 f"unstable on {robust['nominal_sample']['unstable']} of them")
    lines.append(f"  2 kHz: discrete design peak {sampled['discrete_band_peak']:.5g}, continuous "
                 f"design run sampled {sampled['continuous_sampled_peak']:.5g}")
    return "\n".join(lines)


def register(groups) -> None:
    parser = groups["reproduce"].add_parser(
        "sea", help="Yu & Zou (2019): Table 1, RFDS vs FFDS, Figs. 3-5",
        description="Reproduce the SEA paper's results with our verified designs.",
    )
    parser.add_argument("--out", default="results", help="output folder (default ./results)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run, format=format_report)

"""The issue-6 sections of ``hinfblocks reproduce sea``: robust, passive and 2 kHz designs.

:func:`lab_report` computes them (JSON-ready, key ``lab`` of ``sea_report.json``):

``robust``
    At 0.6 K_s, spring k ∈ 1 ± 0.2 and G₁'s pole groups ± 10 %: the robust
    gain (certified on the 9 vertex plants, checked on 256 random plants),
    the multi-plant heuristic alone, and the nominal design on the same sample.
``passivity``
    Per Table 1 row: our refined design's (a, b), band / all-frequency
    verdicts, the passive designs' band peaks (the cost of passivity), and
    the paper's gains (printed, and those Table 1 implies); a stiffer-than-
    the-spring example (1.2 K_s) where band passivity binds; coupled
    simulations with passive hands.
``sampled``
    At 2 kHz: the discrete design against the continuous design run through
    the hold, and Drake chirps with the ±44 rad/s saturation against the
    linear (sample-exact) prediction.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...blocks.human import HumanArmParameters
from ...synthesis.models.sea.design import TABLE1_GAMMA, design, sea_problem
from ...synthesis.models.sea.lab import (
    effective_gains,
    passivity_crossover,
    robust_sea_design,
    sampled_loop_response,
    sampled_sea_design,
)
from ...synthesis.models.sea.model import BAND_HZ, SPEED_LIMIT, SPRING_STIFFNESS
from ...synthesis.models.sea.plant_set import SeaPlantSet
from ...synthesis.sof.refine import refined_synthesis
from ..commands.sea_lab import port_verdicts

KS = SPRING_STIFFNESS
RATE_HZ = 2000.0
SPRING_TOLERANCE, POLE_TOLERANCE, SAMPLES = 0.2, 0.1, 256
#: A light hand (kg·m², N·m·s/rad, N·m/rad) whose coupled resonance lies beyond the
#: crossover where Re Ẑ < 0, and the default (typical) hand, whose lies in the band.
LIGHT_HAND = HumanArmParameters(inertia=5e-6, damping=1e-5, stiffness=0.0)
TYPICAL_HAND = HumanArmParameters()
#: Chirp amplitudes (rad): 1 keeps |ω_d| below 44 rad/s at 0.6 K_s, 4 drives it past.
AMPLITUDES = (1.0, 4.0)


def _verdicts(gain, ratio):
    return port_verdicts(gain, ratio, BAND_HZ)


def robust_section(progress) -> dict:
    progress("robust design over the spring / pole box")
    plant_set = SeaPlantSet(SPRING_TOLERANCE, POLE_TOLERANCE)
    refined = robust_sea_design(0.6, plant_set, samples=SAMPLES, gamma=TABLE1_GAMMA[0.6])
    heuristic = robust_sea_design(0.6, plant_set, samples=SAMPLES, method="paper",
                                  gamma=TABLE1_GAMMA[0.6])
    out = refined.summary()
    out["heuristic_only"] = {"gain": heuristic.robust.gain[0].tolist(),
                             "claimed_bound": heuristic.robust.claimed_bound,
                             "sample": heuristic.robust.sample.summary()}
    out["sample_peaks"] = {"robust": refined.robust.sample.peaks.tolist(),
                           "nominal": refined.nominal_sample.peaks.tolist()}
    return out


def passivity_section(rows, progress) -> dict:
    out = {"crossover_rad_s": passivity_crossover(), "rows": []}
    for row in rows:
        ratio = row["stiffness_ratio"]
        progress(f"passivity at Z_d = {ratio:g} K_s")
        ours = row["ours_refined"]["gain"]
        a, b = effective_gains(ours, ratio * KS)
        band = refined_synthesis(sea_problem(ratio, passive="band"), np.array([ours]))
        every = refined_synthesis(sea_problem(ratio, passive="all"), np.array([ours]))
        paper = []
        for candidate in row["paper_gain_candidates"]:
            # The effective gains (a, b) Table 1 implies, as K = [a + K2, K2].
            k2 = (candidate["b"] - candidate["a"] * KS) / (ratio * KS)
            verdict = (_verdicts([candidate["a"] + k2, k2], ratio)["band"]["certified"]
                       if candidate["stable"] else False)
            paper.append({"a": candidate["a"], "b": candidate["b"],
                          "stable": candidate["stable"], "band_passive": verdict})
        out["rows"].append({
            "stiffness_ratio": ratio, "a": a, "b": b, "ours": _verdicts(ours, ratio),
            "band_peak": row["ours_refined"]["band_peak"],
            "passive_band_peak": band.band_peak, "passive_all_peak": every.band_peak,
            "passive_all_lossless": bool(every.passivity[0].lossless),
            "paper_candidates": paper,
        })
    progress("passivity beyond K_s and coupled simulations")
    free = design(sea_problem(1.2), "refined")
    bound = refined_synthesis(sea_problem(1.2, passive="band"), free)
    out["stiffer_than_spring"] = {
        "stiffness_ratio": 1.2, "free_gain": free.gain[0].tolist(),
        "free_band_peak": free.band_peak, "free_b": effective_gains(free.gain[0], 1.2 * KS)[1],
        "free": _verdicts(free.gain[0], 1.2),
        "passive_gain": bound.gain[0].tolist(), "passive_band_peak": bound.band_peak,
        "passive_b": effective_gains(bound.gain[0], 1.2 * KS)[1],
    }
    from ...diagrams.coupled_sea import simulate_coupled

    band_gain = refined_synthesis(sea_problem(0.6, passive="band"), gamma=0.08).gain[0]
    lossless = refined_synthesis(sea_problem(0.6, passive="all"), gamma=0.08).gain[0]
    cases = [("band-passive design, typical hand", band_gain, 0.6, TYPICAL_HAND, 3.0),
             ("band-passive design, light hand", band_gain, 0.6, LIGHT_HAND, 1.0),
             ("all-frequency passive (lossless) design, light hand", lossless, 0.6, LIGHT_HAND,
              3.0),
             ("unconstrained design at 1.2 K_s (b < 0), typical hand", free.gain[0], 1.2,
              TYPICAL_HAND, 3.0)]
    out["coupled"] = []
    for label, gain, ratio, hand, duration in cases:
        result = simulate_coupled(list(gain), ratio, human=hand, duration=duration)
        out["coupled"].append({"case": label, "gain": list(map(float, gain)),
                               "energy_never_grows": bool(result.energy_never_grows),
                               "max_delivered_J": float(max(0.0, -result.min_absorbed)),
                               "initial_energy_J": result.initial_energy,
                               "duration_s": duration})
    out["paper_printed_gain"] = _verdicts([7.4, -1779.3], 0.6)
    return out


def sampled_section(progress, continuous) -> dict:
    """The 2 kHz design beside ``continuous`` (the refined 0.6 K_s design) run sampled."""
    from ...diagrams.sea_loop import simulate_chirp

    progress("2 kHz sampled-data design and saturated chirps")
    result = sampled_sea_design(0.6, RATE_HZ, gamma=TABLE1_GAMMA[0.6], continuous=continuous)
    out = result.summary()
    kd = 0.6 * KS
    out["chirps"] = []
    for name, gain in (("discrete design", result.discrete.gain[0]),
                       ("continuous design", result.continuous.gain[0])):
        for amplitude in AMPLITUDES:
            sim = simulate_chirp(list(gain), 0.6, rate_hz=RATE_HZ, speed_limit=SPEED_LIMIT,
                                 amplitude=amplitude, discrete_plant=False)
            linear = sampled_loop_response(gain, kd, sim.phi_h, RATE_HZ)
            over = np.nonzero(np.abs(linear["commanded"]) > SPEED_LIMIT)[0]
            first = int(over[0]) if over.size else sim.time.size
            difference = np.abs(sim.error - linear["error"])
            out["chirps"].append({
                "design": name, "amplitude": amplitude, "max_abs_error": sim.max_abs_error,
                "sum_sq_error": sim.sum_sq_error, "max_abs_speed": sim.max_abs_speed,
                "first_saturation_s": float(sim.time[first]) if over.size else None,
                "max_gap_before_saturation": float(difference[:first].max()),
                "max_gap_after_saturation": (float(difference[first:].max()) if over.size
                                             else None),
                "series": {"time": sim.time[::20].tolist(), "error": sim.error[::20].tolist(),
                           "linear": linear["error"][::20].tolist()}
                if amplitude == AMPLITUDES[-1] and name == "discrete design" else None,
            })
    return out


def lab_report(rows, progress, continuous) -> dict:
    """The three sections, computed (rows: the Table 1 rows of the main report).

    ``continuous`` is the main report's refined 0.6 K_s design (the sampled
    section compares the 2 kHz design with it).
    """
    return {"robust": robust_section(progress), "passivity": passivity_section(rows, progress),
            "sampled": sampled_section(progress, continuous)}


def lab_figures(out: Path, lab: dict) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = {}
    robust = lab["robust"]
    fig, ax = plt.subplots(figsize=(8, 4))
    peaks = {k: np.array(v) for k, v in robust["sample_peaks"].items()}
    finite = np.concatenate([p[np.isfinite(p)] for p in peaks.values()])
    bins = np.linspace(finite.min(), finite.max(), 40)
    for name, p in peaks.items():
        unstable = int(np.sum(~np.isfinite(p)))
        ax.hist(p[np.isfinite(p)], bins=bins, alpha=0.6,
                label=f"{name} gain ({unstable} of {p.size} loops unstable)")
    ax.axvline(robust["claimed_bound"], color="k", ls="--", label="robust claim (certified)")
    ax.set_xlabel("band peak of |T_wẽ| over the sampled plants")
    ax.set_ylabel("plants")
    ax.set_title("0.6 K_s, spring 1 ± 0.2, G1 poles 1 ± 0.1: 256 random plants")
    ax.legend()
    fig.tight_layout()
    paths["robust_sample"] = str(out / "sea_lab_robust_sample.png")
    fig.savefig(paths["robust_sample"], dpi=110)
    plt.close(fig)
    chirp = next(c for c in lab["sampled"]["chirps"] if c["series"] is not None)
    fig, ax = plt.subplots(figsize=(8, 4))
    series = chirp["series"]
    ax.plot(series["time"], series["error"], label="Drake, 2 kHz ZOH, ±44 rad/s saturation")
    ax.plot(series["time"], series["linear"], "--", label="linear prediction (no saturation)")
    if chirp["first_saturation_s"] is not None:
        ax.axvline(chirp["first_saturation_s"], color="k", lw=0.8,
                   label="|ω_d| first reaches 44 rad/s")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("torque error e (N·m)")
    ax.set_title(f"Chirp of {chirp['amplitude']:g} rad, discrete design at 0.6 K_s")
    ax.legend()
    fig.tight_layout()
    paths["saturation"] = str(out / "sea_lab_saturation.png")
    fig.savefig(paths["saturation"], dpi=110)
    plt.close(fig)
    return paths


def _paper_verdict(candidates) -> str:
    """Table 1's implied gains: unstable (so not passive), or their band-passivity verdict."""
    if not candidates:
        return "none (zero row)"
    stable = [c for c in candidates if c["stable"]]
    if not stable:
        return "not passive (unstable loop)"
    passive = sum(c["band_passive"] for c in stable)
    return (f"{len(stable)} stable fit(s), {passive} band passive"
            + (f", {len(candidates) - len(stable)} unstable" if len(stable) < len(candidates)
               else ""))


def lab_markdown(lab: dict) -> list[str]:
    r, p, s = lab["robust"], lab["passivity"], lab["sampled"]
    lines = [
        "## Robust to the spring (issue 6)",
        "",
        f"Z_d = 0.6 K_s, band 0-5 Hz, decay margin 0.5 rad/s, {r['plant_set']}; K_d stays "
        "0.6 x the nominal K_s. One gain, a GKYP certificate per design plant (nominal + 8 "
        "vertices, each with its own (P, Q)), then the level-set peak on "
        f"{r['sample']['size']} random plants of the box (seed 0).",
        "",
        "| gain | K | claimed (certified) | worst over the sample | unstable | decay missed |",
        "|---|---|---|---|---|---|",
        f"| robust (refined) | [{r['gain'][0]:.4g}, {r['gain'][1]:.5g}] | "
        f"{r['claimed_bound']:.4f} | {r['sample']['worst_peak']:.4f} | "
        f"{r['sample']['unstable']} | {r['sample']['decay_missed']} |",
        f"| multi-plant heuristic only | [{r['heuristic_only']['gain'][0]:.4g}, "
        f"{r['heuristic_only']['gain'][1]:.5g}] | {r['heuristic_only']['claimed_bound']:.4f} | "
        f"{r['heuristic_only']['sample']['worst_peak']:.4f} | "
        f"{r['heuristic_only']['sample']['unstable']} | "
        f"{r['heuristic_only']['sample']['decay_missed']} |",
        f"| nominal design | [{r['nominal_gain'][0]:.4g}, {r['nominal_gain'][1]:.5g}] | "
        f"{r['nominal_band_peak']:.4f} (nominal plant) | {r['nominal_sample']['worst_peak']:.4g}"
        f" (worst stable: {r['nominal_sample']['worst_finite_peak']:.4f}) | "
        f"{r['nominal_sample']['unstable']} | {r['nominal_sample']['decay_missed']} |",
        "",
        "The nominal design sits on its decay margin (poles at -0.5 ± 77j); a softer spring or "
        "slower G1 poles push that pair across the axis. The robust gain trades nominal peak "
        f"({r['nominal_band_peak']:.4f} -> {r['worst_design_peak']:.4f} worst design plant) for "
        "a certified bound on every vertex that holds on every sampled plant.",
        "",
        "## Passive toward the human (issue 6)",
        "",
        "Ẑ = Z/s is positive real when Z(0) >= 0 and Re Ẑ0 > 0, Ẑ0 = (Z - Z(0))/s "
        "(GKYP certificate with Π = [0 -1; -1 0] on the band; the KYP equality form PB = C^T, "
        "A^T P + PA < 0 on the whole axis). With a = K1 - K2, b = a K_s + K2 K_d: "
        "Re Ẑ(jω) = b Im[N1 conj(D1)] / (ω |D1 - a N1|²), and Im[N1 conj(D1)] changes sign at "
        f"ω_p = {p['crossover_rad_s']:.2f} rad/s for every gain. So: band passivity <=> b >= 0 "
        "(and Z(0) >= 0); passivity at all frequencies <=> b = 0, the port Z = K_s (a pure "
        "spring, no rendering). The paper's Fig. 5 argument (phase of Ẑ within ±90° at low "
        "frequency) is band passivity only, and was made for an unstable loop.",
        "",
        "| Z_d/K_s | our b | band passive | all freq. | band peak | passive-band peak | "
        "passive-all peak (lossless) | paper's implied gains |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in p["rows"]:
        ours = row["ours"]
        paper = row["paper_candidates"]
        lines.append(
            f"| {row['stiffness_ratio']:g} | {row['b']:.4g} | "
            f"{'certified' if ours['band']['certified'] else 'no'} | "
            f"{'certified' if ours['all']['certified'] else 'no'} | {row['band_peak']:.4f} | "
            f"{row['passive_band_peak']:.4f} | {row['passive_all_peak']:.4f} "
            f"({'yes' if row['passive_all_lossless'] else 'no'}) | "
            + _paper_verdict(paper) + " |")
    st = p["stiffer_than_spring"]
    printed = p["paper_printed_gain"]["band"]
    lines += [
        "",
        f"The paper's printed gain: band verdict '{printed['reason']}'. Beyond the table, "
        f"Z_d = 1.2 K_s: the unconstrained optimum has b = {st['free_b']:.3g} < 0 (band peak "
        f"{st['free_band_peak']:.4f}, not passive); requiring band passivity gives b = "
        f"{st['passive_b']:.3g} and band peak {st['passive_band_peak']:.4f}: a stiffness above "
        "the physical spring cannot be rendered passively.",
        "",
        "Coupled to a passive hand (mass-spring-damper, exact energy meter):",
        "",
        "| case | energy never grows | most energy delivered (J) | initial (J) |",
        "|---|---|---|---|",
    ]
    for case in p["coupled"]:
        lines.append(f"| {case['case']} | {'yes' if case['energy_never_grows'] else 'NO'} | "
                     f"{case['max_delivered_J']:.3g} | {case['initial_energy_J']:.3g} |")
    lines += [
        "",
        "## Designed at 2 kHz (issue 6)",
        "",
        f"Zero-order-hold plant at {s['rate_hz']:g} Hz, discrete GKYP on |θ| <= ω_l T; decay "
        "margin as |z| <= exp(-0.5 T). Poles are given as log(z)/T.",
        "",
        "| design | K | band peak at 2 kHz | certified | slowest pair (rad/s) |",
        "|---|---|---|---|---|",
        f"| discrete (heuristic + refinement on the ZOH plant) | "
        f"[{s['discrete_gain'][0]:.4g}, {s['discrete_gain'][1]:.5g}] | "
        f"{s['discrete_band_peak']:.5f} | {s['discrete_claimed_bound']:.5f} | "
        f"{s['discrete_poles_continuous_equivalent'][0][0]:.3f} ± "
        f"{abs(s['discrete_poles_continuous_equivalent'][0][1]):.2f}j |",
        f"| continuous design run sampled | [{s['continuous_gain'][0]:.4g}, "
        f"{s['continuous_gain'][1]:.5g}] | {s['continuous_sampled_peak']:.5f} (continuous "
        f"{s['continuous_band_peak']:.5f}) | - | "
        + ", ".join(f"{re:.3f}{im:+.2f}j" for re, im in
                    s["continuous_sampled_poles_continuous_equivalent"] if im > 0) + " |",
        "",
        "Drake chirps (continuous plant, 2 kHz ZOH controller, ±44 rad/s saturation) against "
        "the sample-exact linear prediction:",
        "",
        "| design | amplitude (rad) | max abs(e) (N·m) | sum e² | max abs(ω_d) (rad/s) | "
        "first saturation (s) | gap before | gap after |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in s["chirps"]:
        after, first = c["max_gap_after_saturation"], c["first_saturation_s"]
        lines.append(
            f"| {c['design']} | {c['amplitude']:g} | {c['max_abs_error']:.4f} | "
            f"{c['sum_sq_error']:.4f} | {c['max_abs_speed']:.2f} | "
            f"{'-' if first is None else f'{first:.3f}'} | "
            f"{c['max_gap_before_saturation']:.1e} | {'-' if after is None else f'{after:.1e}'} |")
    return lines

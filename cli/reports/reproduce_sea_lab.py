"""The lab sections of ``hinfblocks reproduce sea``: robust, passive and 2 kHz designs.

:func:`lab_report` computes them (JSON-ready, key ``lab`` of ``sea_report.json``):

``robust``
    At 0.6 K_s, spring k ∈ 1 ± 0.2 and G₁'s pole groups ± 10 %: the robust
    gain (certified on the vertex plants, checked on 256 random plants),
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

Every number in the Markdown (:func:`lab_markdown`) is read from these sections.
"""

from __future__ import annotations

import numpy as np

from ...blocks.human import HumanArmParameters
from ...synthesis.models.sea.analysis import (
    gain_from_effective_gains,
    port_verdicts,
    saturation_gaps,
    slowest_pair,
)
from ...synthesis.models.sea.designs import (
    effective_gains,
    passivity_crossover,
    robust_sea_design,
    sampled_loop_response,
    sampled_sea_design,
)
from ...synthesis.models.sea.model import BAND_HZ, SPEED_LIMIT, SPRING_STIFFNESS
from ...synthesis.models.sea.paper import PAPER_GAIN, TABLE1_GAMMA
from ...synthesis.models.sea.plant_set import SeaPlantSet
from ...synthesis.models.sea.problems import sea_problem
from ...synthesis.sof.methods import sof_design
from ...synthesis.sof.refine import refined_synthesis
from ..output import OutputFiles
from ..plots import plt

KS = SPRING_STIFFNESS
RATE_HZ = 2000.0
#: The stiffness ratio of the robust, coupled and sampled studies.
RATIO = 0.6
#: A stiffness above the spring's, where band passivity binds.
STIFFER_RATIO = 1.2
SPRING_TOLERANCE, POLE_TOLERANCE, SAMPLES, SEED = 0.2, 0.1, 256, 0
#: A light hand (kg·m², N·m·s/rad, N·m/rad) whose coupled resonance lies beyond the
#: crossover where Re Ẑ < 0, and the default (typical) hand, whose lies in the band.
LIGHT_HAND = HumanArmParameters(inertia=5e-6, damping=1e-5, stiffness=0.0)
TYPICAL_HAND = HumanArmParameters()
#: Chirp amplitudes (rad): 1 keeps |ω_d| below 44 rad/s at 0.6 K_s, 4 drives it past.
AMPLITUDES = (1.0, 4.0)
#: Every 20th sample of the largest saturated chirp goes into the report (10 ms apart).
SERIES_STRIDE = 20
#: The report says a pole "sits on the decay margin" within this fraction of the margin.
ON_MARGIN_RTOL = 0.01
#: The figures of the lab sections, by their key in the report's ``figures``.
LAB_FIGURES = {"robust_sample": "sea_lab_robust_sample.png",
               "saturation": "sea_lab_saturation.png"}


def _verdicts(gain, ratio):
    return port_verdicts(gain, ratio, BAND_HZ)


def robust_section(progress) -> dict:
    progress("robust design over the spring / pole box")
    plant_set = SeaPlantSet(SPRING_TOLERANCE, POLE_TOLERANCE)
    refined = robust_sea_design(RATIO, plant_set, samples=SAMPLES, seed=SEED,
                                gamma=TABLE1_GAMMA[RATIO])
    heuristic = robust_sea_design(RATIO, plant_set, samples=SAMPLES, seed=SEED, method="paper",
                                  gamma=TABLE1_GAMMA[RATIO])
    out = refined.summary()
    out["heuristic_only"] = {"gain": heuristic.robust.gain[0].tolist(),
                             "claimed_bound": heuristic.robust.design_level,
                             "sample": heuristic.robust.sample.summary()}
    out["sample_peaks"] = {"robust": refined.robust.sample.peaks.tolist(),
                           "nominal": refined.nominal_sample.peaks.tolist()}
    pair = slowest_pair(refined.nominal.movable_poles)
    out["nominal_slowest_pole"] = None if pair is None else [pair.real, pair.imag]
    out["stiffness_ratio"], out["sample_seed"] = RATIO, SEED
    return out


def _paper_candidates(row) -> list[dict]:
    """The effective gains (a, b) Table 1 implies for ``row``, with their band verdicts."""
    ratio = row["stiffness_ratio"]
    out = []
    for candidate in row["paper_gain_candidates"]:
        gain = gain_from_effective_gains(candidate["a"], candidate["b"], ratio * KS)
        verdict = _verdicts(gain, ratio)["band"]["certified"] if candidate["stable"] else False
        out.append({"a": candidate["a"], "b": candidate["b"], "stable": candidate["stable"],
                    "band_passive": verdict})
    return out


def _passivity_row(row) -> dict:
    ratio = row["stiffness_ratio"]
    ours = row["ours_refined"]["gain"]
    a, b = effective_gains(ours, ratio * KS)
    band = refined_synthesis(sea_problem(ratio, passive="band"), np.array([ours]))
    every = refined_synthesis(sea_problem(ratio, passive="all"), np.array([ours]))
    return {
        "stiffness_ratio": ratio, "a": a, "b": b, "ours": _verdicts(ours, ratio),
        "band_peak": row["ours_refined"]["band_peak"],
        "passive_band_peak": band.verified_value, "passive_all_peak": every.verified_value,
        "passive_all_lossless": bool(every.passivity[0].lossless),
        "paper_candidates": _paper_candidates(row),
    }


def _stiffer_than_spring():
    """``(section, free design)``: the unconstrained and the band-passive design at 1.2 K_s."""
    ratio = STIFFER_RATIO
    free = sof_design(sea_problem(ratio), "refined")
    bound = refined_synthesis(sea_problem(ratio, passive="band"), free)
    return {
        "stiffness_ratio": ratio, "free_gain": free.gain[0].tolist(),
        "free_band_peak": free.verified_value,
        "free_b": effective_gains(free.gain[0], ratio * KS)[1],
        "free": _verdicts(free.gain[0], ratio),
        "passive_gain": bound.gain[0].tolist(), "passive_band_peak": bound.verified_value,
        "passive_b": effective_gains(bound.gain[0], ratio * KS)[1],
    }, free


def _coupled_cases(free) -> list[dict]:
    """The SEA coupled to passive hands: does the port ever deliver net energy?"""
    from ...diagrams.coupled_sea import simulate_coupled

    gamma = TABLE1_GAMMA[RATIO]
    band_gain = refined_synthesis(sea_problem(RATIO, passive="band"), gamma=gamma).gain[0]
    lossless = refined_synthesis(sea_problem(RATIO, passive="all"), gamma=gamma).gain[0]
    cases = [("band-passive design, typical hand", band_gain, RATIO, TYPICAL_HAND, 3.0),
             ("band-passive design, light hand", band_gain, RATIO, LIGHT_HAND, 1.0),
             ("all-frequency passive (lossless) design, light hand", lossless, RATIO, LIGHT_HAND,
              3.0),
             (f"unconstrained design at {STIFFER_RATIO:g} K_s (b < 0), typical hand",
              free.gain[0], STIFFER_RATIO, TYPICAL_HAND, 3.0)]
    out = []
    for label, gain, ratio, hand, duration in cases:
        result = simulate_coupled(list(gain), ratio, human=hand, duration=duration)
        out.append({"case": label, "gain": list(map(float, gain)),
                    "energy_never_grows": bool(result.energy_never_grows),
                    "max_delivered_J": float(max(0.0, -result.min_absorbed)),
                    "initial_energy_J": result.initial_energy, "duration_s": duration})
    return out


def passivity_section(rows, progress) -> dict:
    out = {"crossover_rad_s": passivity_crossover(), "rows": []}
    for row in rows:
        progress(f"passivity at Z_d = {row['stiffness_ratio']:g} K_s")
        out["rows"].append(_passivity_row(row))
    progress("passivity beyond K_s and coupled simulations")
    out["stiffer_than_spring"], free = _stiffer_than_spring()
    out["coupled"] = _coupled_cases(free)
    out["paper_printed_gain"] = _verdicts(list(PAPER_GAIN), RATIO)
    return out


def _saturated_chirp(name, gain, amplitude) -> dict:
    """A Drake chirp of ``gain`` with the speed limit, against the linear sampled prediction."""
    from ...diagrams.sea_loop import simulate_chirp

    sim = simulate_chirp(list(gain), RATIO, rate_hz=RATE_HZ, speed_limit=SPEED_LIMIT,
                         amplitude=amplitude, discrete_plant=False, allow_unstable=True)
    linear = sampled_loop_response(gain, RATIO * KS, sim.phi_h, RATE_HZ)
    series = None
    if amplitude == AMPLITUDES[-1] and name == "discrete design":
        series = {"time": sim.time[::SERIES_STRIDE].tolist(),
                  "error": sim.error[::SERIES_STRIDE].tolist(),
                  "linear": linear["error"][::SERIES_STRIDE].tolist()}
    return {
        "design": name, "amplitude": amplitude, "max_abs_error": sim.max_abs_error,
        "sum_sq_error": sim.sum_sq_error,
        # ω_d as the paper writes it: the controller's command (before the limit).
        "max_abs_speed": sim.max_abs_commanded_speed,
        **saturation_gaps(sim.time, sim.error, linear["error"], linear["commanded"],
                          SPEED_LIMIT),
        "max_abs_applied_speed": sim.max_abs_speed, "saturated_time_s": sim.saturated_time,
        "speed_limit": SPEED_LIMIT,
        "series": series,
    }


def sampled_section(progress, continuous) -> dict:
    """The 2 kHz design beside ``continuous`` (the refined 0.6 K_s design) run sampled."""
    progress(f"{RATE_HZ:g} Hz sampled-data design and saturated chirps")
    result = sampled_sea_design(RATIO, RATE_HZ, gamma=TABLE1_GAMMA[RATIO], continuous=continuous)
    out = result.summary()
    out["chirps"] = [_saturated_chirp(name, gain, amplitude)
                     for name, gain in (("discrete design", result.discrete.gain[0]),
                                        ("continuous design", result.continuous.gain[0]))
                     for amplitude in AMPLITUDES]
    return out


def lab_report(rows, progress, continuous) -> dict:
    """The three sections, computed (rows: the Table 1 rows of the main report).

    ``continuous`` is the main report's refined 0.6 K_s design (the sampled
    section compares the 2 kHz design with it).
    """
    return {"robust": robust_section(progress), "passivity": passivity_section(rows, progress),
            "sampled": sampled_section(progress, continuous)}


def _robust_sample_figure(robust: dict):
    fig, ax = plt.subplots(figsize=(8, 4))
    peaks = {k: np.array(v, float) for k, v in robust["sample_peaks"].items()}
    finite = np.concatenate([p[np.isfinite(p)] for p in peaks.values()])
    bins = np.linspace(finite.min(), finite.max(), 40)
    for name, p in peaks.items():
        unstable = int(np.sum(~np.isfinite(p)))
        ax.hist(p[np.isfinite(p)], bins=bins, alpha=0.6,
                label=f"{name} gain ({unstable} of {p.size} loops unstable)")
    ax.axvline(robust["claimed_bound"], color="k", ls="--", label="robust claim (certified)")
    ax.set_xlabel("band peak of |T_wẽ| over the sampled plants")
    ax.set_ylabel("plants")
    ax.set_title(f"{robust['stiffness_ratio']:g} K_s, {robust['plant_set']}: "
                 f"{robust['sample']['size']} random plants")
    ax.legend()
    fig.tight_layout()
    return fig


def _saturation_figure(chirp: dict, rate_hz: float):
    fig, ax = plt.subplots(figsize=(8, 4))
    series, limit = chirp["series"], chirp["speed_limit"]
    ax.plot(series["time"], series["error"],
            label=f"Drake, {rate_hz / 1000:g} kHz ZOH, ±{limit:g} rad/s saturation")
    ax.plot(series["time"], series["linear"], "--", label="linear prediction (no saturation)")
    if chirp["first_saturation_s"] is not None:
        ax.axvline(chirp["first_saturation_s"], color="k", lw=0.8,
                   label=f"|ω_d| first reaches {limit:g} rad/s")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("torque error e (N·m)")
    ax.set_title(f"Chirp of {chirp['amplitude']:g} rad, discrete design at {RATIO:g} K_s")
    ax.legend()
    fig.tight_layout()
    return fig


def lab_figures(outputs: OutputFiles, lab: dict) -> dict:
    """Draw the lab figures into ``outputs``; returns ``{key: final path}``."""
    chirp = next(c for c in lab["sampled"]["chirps"] if c["series"] is not None)
    return {
        "robust_sample": outputs.save_figure(LAB_FIGURES["robust_sample"],
                                             _robust_sample_figure(lab["robust"])),
        "saturation": outputs.save_figure(LAB_FIGURES["saturation"],
                                          _saturation_figure(chirp, lab["sampled"]["rate_hz"])),
    }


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


def _robust_lines(r: dict, settings: dict) -> list[str]:
    nominal, h = r["nominal_sample"], r["heuristic_only"]
    pole = r["nominal_slowest_pole"]
    if pole is None:
        where = "has no complex pole pair"
    else:
        on_margin = abs(pole[0] + settings["decay"]) <= ON_MARGIN_RTOL * settings["decay"]
        where = (f"{'sits on its decay margin' if on_margin else 'has its slowest pair'} "
                 f"(slowest poles at {pole[0]:.2g} ± {pole[1]:.0f}j)")
    return [
        "## Robust to the spring",
        "",
        f"Z_d = {r['stiffness_ratio']:g} K_s, band 0-{settings['band_hz']:g} Hz, decay margin "
        f"{settings['decay']:g} rad/s, {r['plant_set']}; K_d stays {r['stiffness_ratio']:g} x "
        f"the nominal K_s. One gain, a GKYP certificate per design plant (nominal + "
        f"{r['design_plants'] - 1} vertices, each with its own (P, Q)), then the level-set peak "
        f"on {r['sample']['size']} random plants of the box (seed {r['sample_seed']}).",
        "",
        "| gain | K | claimed (certified) | worst over the sample | unstable | decay missed |",
        "|---|---|---|---|---|---|",
        f"| robust (refined) | [{r['gain'][0]:.4g}, {r['gain'][1]:.5g}] | "
        f"{r['claimed_bound']:.4f} | {r['sample']['worst_peak']:.4f} | "
        f"{r['sample']['unstable']} | {r['sample']['decay_missed']} |",
        f"| multi-plant heuristic only | [{h['gain'][0]:.4g}, {h['gain'][1]:.5g}] | "
        f"{h['claimed_bound']:.4f} | {h['sample']['worst_peak']:.4f} | "
        f"{h['sample']['unstable']} | {h['sample']['decay_missed']} |",
        f"| nominal design | [{r['nominal_gain'][0]:.4g}, {r['nominal_gain'][1]:.5g}] | "
        f"{r['nominal_band_peak']:.4f} (nominal plant) | {nominal['worst_peak']:.4g}"
        f" (worst stable: {nominal['worst_finite_peak']:.4f}) | "
        f"{nominal['unstable']} | {nominal['decay_missed']} |",
        "",
        f"The nominal design {where}; a softer spring or slower G1 poles push that pair across "
        "the axis. The robust gain trades nominal peak "
        f"({r['nominal_band_peak']:.4f} -> {r['worst_design_peak']:.4f} worst design plant) for "
        "a certified bound on every vertex that "
        + ("holds on every sampled plant." if r["holds_on_sample"] else
           "does NOT hold on every sampled plant."),
        "",
    ]


def _passivity_lines(p: dict) -> list[str]:
    lines = [
        "## Passive toward the human",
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
        lines.append(
            f"| {row['stiffness_ratio']:g} | {row['b']:.4g} | "
            f"{'certified' if ours['band']['certified'] else 'no'} | "
            f"{'certified' if ours['all']['certified'] else 'no'} | {row['band_peak']:.4f} | "
            f"{row['passive_band_peak']:.4f} | {row['passive_all_peak']:.4f} "
            f"({'yes' if row['passive_all_lossless'] else 'no'}) | "
            + _paper_verdict(row["paper_candidates"]) + " |")
    st = p["stiffer_than_spring"]
    lines += [
        "",
        f"The paper's printed gain: band verdict '{p['paper_printed_gain']['band']['reason']}'. "
        f"Beyond the table, Z_d = {st['stiffness_ratio']:g} K_s: the unconstrained optimum has "
        f"b = {st['free_b']:.3g} {'<' if st['free_b'] < 0 else '>='} 0 (band peak "
        f"{st['free_band_peak']:.4f}, {'certified' if st['free']['band']['certified'] else 'not'}"
        f" passive); requiring band passivity gives b = {st['passive_b']:.3g} and band peak "
        f"{st['passive_band_peak']:.4f}: a stiffness above the physical spring cannot be "
        "rendered passively.",
        "",
        "Coupled to a passive hand (mass-spring-damper, exact energy meter):",
        "",
        "| case | energy never grows | most energy delivered (J) | initial (J) |",
        "|---|---|---|---|",
    ]
    for case in p["coupled"]:
        lines.append(f"| {case['case']} | {'yes' if case['energy_never_grows'] else 'NO'} | "
                     f"{case['max_delivered_J']:.3g} | {case['initial_energy_J']:.3g} |")
    return lines + [""]


def _sampled_lines(s: dict, settings: dict) -> list[str]:
    limit = s["chirps"][0]["speed_limit"]
    slow = s["discrete_poles_continuous_equivalent"][0]
    lines = [
        f"## Designed at {s['rate_hz'] / 1000:g} kHz",
        "",
        f"Zero-order-hold plant at {s['rate_hz']:g} Hz, discrete GKYP on |θ| <= ω_l T; decay "
        f"margin as |z| <= exp(-{settings['decay']:g} T). Poles are given as log(z)/T.",
        "",
        f"| design | K | band peak at {s['rate_hz'] / 1000:g} kHz | certified | "
        "slowest pair (rad/s) |",
        "|---|---|---|---|---|",
        f"| discrete (heuristic + refinement on the ZOH plant) | "
        f"[{s['discrete_gain'][0]:.4g}, {s['discrete_gain'][1]:.5g}] | "
        f"{s['discrete_band_peak']:.5f} | {s['discrete_claimed_bound']:.5f} | "
        f"{slow[0]:.3f} ± {abs(slow[1]):.2f}j |",
        f"| continuous design run sampled | [{s['continuous_gain'][0]:.4g}, "
        f"{s['continuous_gain'][1]:.5g}] | {s['continuous_sampled_peak']:.5f} (continuous "
        f"{s['continuous_band_peak']:.5f}) | - | "
        + ", ".join(f"{re:.3f}{im:+.2f}j" for re, im in
                    s["continuous_sampled_poles_continuous_equivalent"] if im > 0) + " |",
        "",
        f"Drake chirps (continuous plant, {s['rate_hz'] / 1000:g} kHz ZOH controller, "
        f"±{limit:g} rad/s saturation) against the sample-exact linear prediction:",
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


def lab_markdown(lab: dict, settings: dict) -> list[str]:
    """The lab sections of the Markdown report (``settings``: the report's band and decay)."""
    return (_robust_lines(lab["robust"], settings) + _passivity_lines(lab["passivity"])
            + _sampled_lines(lab["sampled"], settings))

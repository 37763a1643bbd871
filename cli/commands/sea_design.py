"""``hinfblocks sea design`` and ``hinfblocks sea check``: finite-frequency SOF designs for the SEA.

``sea design`` JSON keys (public): ``gain`` ([K1, K2] on y = [τ_h, e]),
``band_peak`` (verified max of :math:`|T_{w\\tilde e}|` on the band),
``claimed_bound`` (GKYP-certified level), ``certified``, ``stable``,
``poles`` ([re, im] pairs, 1/s), ``movable_poles``, ``synthesis_time_s``,
``method``, ``stiffness_ratio``, ``band_hz``, ``decay``, ``at_band_edge``
(:math:`|T_{w\\tilde e}|, |T_{we}|, |T_{wu}|` at :math:`\\omega_l`, the
paper's Table 1 rows), ``constraints`` (per extra bound: claimed, peak),
``solver`` (SDP count, time in Clarabel vs cvxpy) and ``chirp`` (the chirp
simulation: ``max_abs_error`` N·m, ``sum_sq_error`` (N·m)², ``sample_time``
s, ``max_abs_speed`` rad/s, ``stable``), or ``null`` with ``--no-simulate``;
``plant`` (the SEA designed for, in the format of the ``--plant`` file, plus
``source``) and ``lab`` (:meth:`~hinfblocks.synthesis.sof.lab.LabChecks.summary`:
``min_damping_ratio``, ``least_damped_pole``, ``slowest_decay_rate`` 1/s,
``slowest_pole``, ``out_of_band_peak`` and ``out_of_band_frequency`` rad/s of
:math:`|T_{w\\tilde e}|` beyond the band, ``rate_hz`` (``--rate``, else 2000),
``sampled_spectral_radius``, ``sampled_stable``, ``warnings``).

``--plant FILE.json`` designs for your SEA
(:mod:`~hinfblocks.synthesis.models.sea.plant_file`: spring, G₁, weight, band,
speed limit): the design, chirp, passivity, robust and sampled sections all run
on that plant; ``--plants``/the tolerances then describe a set around it.
Every section of ``--plants`` without ``--plant`` runs on the list's first plant.

With ``--spring-tolerance``/``--pole-tolerance``/``--plants`` the gain is one
robust gain for the plant set (key ``robust``), with ``--passive`` the port is
required passive (``--passive-band band|all``), with ``--rate`` the 2 kHz
(or other rate) sampled-data design is added (key ``sampled``); the key
``passivity`` always gives the gain's passivity verdicts. See
:mod:`hinfblocks.cli.commands.sea_sections` for these keys.

``sea check`` JSON keys: ``stable``, ``poles``, ``band_peak``, ``movable_poles``,
``decay_ok``, ``certified``, ``reason``, ``at_band_edge``, ``gain``, ``stiffness_ratio``,
``plant`` and ``lab`` (at ``--rate``, default 2000 Hz).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ...synthesis.models.sea.analysis import band_edge_gains, gain_check
from ...synthesis.models.sea.model import (
    BAND_HZ,
    SAMPLE_RATE_HZ,
    WEIGHT_DENOMINATOR,
    WEIGHT_NUMERATOR,
    SeaParameters,
)
from ...synthesis.models.sea.paper import TABLE1_GAMMA
from ...synthesis.models.sea.problems import (
    DEFAULT_DECAY,
    PASSIVE_BANDS,
    sea_problem,
)
from ...synthesis.sof.lab import lab_checks
from ...synthesis.sof.methods import METHODS, sof_design
from . import sea_sections
from .sea_simulate import parse_gain


def pairs(values) -> list[list[float]]:
    return [[float(np.real(v)), float(np.imag(v))] for v in values]


def chirp_summary(gain, ratio: float, params: SeaParameters | None = None) -> dict:
    """The chirp simulation of the SEA diagram on ``params`` (2 kHz controller, 10 s, 0 → 5 Hz,
    linear: no speed limit); a loop unstable at 2 kHz is run and reported (``stable``)."""
    from ...diagrams.sea_loop import simulate_chirp

    result = simulate_chirp(list(gain), ratio, rate_hz=SAMPLE_RATE_HZ, params=params,
                            allow_unstable=True)
    return {key: result.summary()[key] for key in
            ("max_abs_error", "sum_sq_error", "sample_time", "max_abs_speed", "stable")}


def result_summary(result, ratio: float, band_hz: float, simulate: bool,
                   params: SeaParameters | None = None) -> dict:
    return {
        "method": result.method,
        "stiffness_ratio": ratio,
        "band_hz": band_hz,
        "decay": result.decay_margin,
        "gain": [float(k) for k in result.gain[0]],
        "claimed_bound": result.design_level,
        "band_peak": result.verified_value,
        "certified": bool(result.certified),
        "stable": bool(result.stable),
        "poles": pairs(result.poles),
        "movable_poles": pairs(result.movable_poles),
        "synthesis_time_s": result.design_time,
        "at_band_edge": band_edge_gains(result.closed_loop, band_hz),
        "constraints": [{"name": c.name, "claimed": c.claimed, "peak": c.peak}
                        for c in result.checks[1:]],
        "solver": result.solver_stats.summary(),
        "perturbation_margin": result.margins.summary(),
        "chirp": chirp_summary(result.gain[0], ratio, params) if simulate else None,
    }


def _design_options(args, setup) -> dict:
    """The :func:`sea_problem` options of ``sea design``'s arguments and plant."""
    passive = args.passive_band if args.passive else None
    if passive is not None and args.method != "refined":
        raise ValueError(f"--passive needs --method refined (the passivity bound is imposed by "
                         f"the refinement); got --method {args.method}")
    spec = setup.specification
    return dict(band_hz=spec.band_hz, decay=args.decay, effort_bound=args.effort_bound,
                waterbed_bound=args.waterbed_bound, waterbed_hz=args.waterbed_hz,
                passive=passive, weight=(spec.weight_numerator, spec.weight_denominator))


def run_design(args) -> dict:
    setup = sea_sections.setup_from_args(args)
    band_hz = setup.specification.band_hz
    options = _design_options(args, setup)
    if args.rate is not None:
        sea_sections.check_rate(args.rate, band_hz)
    plant_set = sea_sections.plant_set_from_args(args, setup.params if args.plant else None)
    if plant_set is not None and plant_set.nominal != setup.params:  # a list's first plant
        setup = dataclasses.replace(setup, params=plant_set.nominal,
                                    source=f"{args.plants} (first plant)")
    params = setup.params
    gamma = args.gamma
    if gamma is None and setup.params == SeaParameters() and options["weight"] == (
            WEIGHT_NUMERATOR, WEIGHT_DENOMINATOR):  # Table 1's levels: the paper's SEA and W_e
        gamma = TABLE1_GAMMA.get(round(args.stiffness_ratio, 6))
    problem = sea_problem(args.stiffness_ratio, params=params, **options)
    robust = None
    if plant_set is not None:
        robust, robust_result = sea_sections.robust_section(
            args.stiffness_ratio, plant_set, args.samples, args.seed,
            "paper" if args.method == "paper" else "refined", gamma, **options)
        result = robust_result.robust.design_results[0]
    else:
        result = sof_design(problem, args.method, gamma)
    summary = result_summary(result, args.stiffness_ratio, band_hz, not args.no_simulate,
                             params)
    summary["plant"] = setup.to_dict()
    summary["lab"] = lab_checks(problem, result.gain, args.rate or SAMPLE_RATE_HZ).summary()
    summary["robust"] = robust
    # A nominal passive design already certified its range (a robust one: on its own plants).
    summary["passivity"] = sea_sections.passivity_section(
        result.gain[0], args.stiffness_ratio, band_hz,
        result.passivity if plant_set is None else (), params)
    summary["sampled"] = None
    if args.rate is not None:
        summary["sampled"], _ = sea_sections.sampled_section(
            args.stiffness_ratio, args.rate, result, plant_set, args.samples, args.seed,
            params=params, **options)
    return summary


def run_check(args) -> dict:
    gain = parse_gain(args.gain)
    setup = sea_sections.setup_from_args(args)
    spec = setup.specification
    check = gain_check(gain, args.stiffness_ratio, spec.band_hz, args.decay, setup.params,
                       (spec.weight_numerator, spec.weight_denominator), args.rate)
    return {
        "gain": gain,
        "stiffness_ratio": args.stiffness_ratio,
        "band_hz": spec.band_hz,
        "decay": args.decay,
        "plant": setup.to_dict(),
        **check,
        "poles": pairs(check["poles"]),
        "movable_poles": pairs(check["movable_poles"]),
    }


def _poles_text(poles) -> str:
    return ", ".join(f"{re:.4g}{im:+.4g}j" for re, im in poles)


def format_design(summary: dict) -> str:
    edge = summary["at_band_edge"]
    lines = [
        f"SEA {summary['method']} design, Z_d = {summary['stiffness_ratio']:g} K_s, band "
        f"0-{summary['band_hz']:g} Hz, decay margin {summary['decay']:g} rad/s",
        f"  gain K = [K1, K2]   [{summary['gain'][0]:.6g}, {summary['gain'][1]:.6g}]",
        f"  claimed bound       {summary['claimed_bound']:.6g}  (GKYP certified: "
        f"{'yes' if summary['certified'] else 'NO'})",
        f"  verified band peak  {summary['band_peak']:.6g}  (max |T_we~| on the band)",
        f"  at omega_l          |T_we~| {edge['e_tilde']:.4g}   |T_we| {edge['e']:.4g}   "
        f"|T_wu| {edge['u']:.4g}",
        f"  closed loop         {'STABLE' if summary['stable'] else 'UNSTABLE'}; poles "
        + _poles_text(summary["poles"]),
    ]
    for c in summary["constraints"]:
        lines.append(f"  constraint {c['name']:<9} peak {c['peak']:.6g} <= {c['claimed']:.6g}")
    solver = summary["solver"]
    lines.append(f"  synthesis           {summary['synthesis_time_s']:.3f} s, "
                 f"{solver['n_sdp']} SDPs ({solver['solver_time_s']:.3f} s in Clarabel, "
                 f"{solver['cvxpy_time_s']:.3f} s in cvxpy)")
    chirp = summary["chirp"]
    if chirp is not None:
        lines.append(f"  chirp (2 kHz)       max |e| {chirp['max_abs_error']:.4g} N·m, sum e^2 "
                     f"{chirp['sum_sq_error']:.4g} (N·m)^2 every {chirp['sample_time']:g} s, "
                     f"max |omega_d| {chirp['max_abs_speed']:.4g} rad/s")
    lines += sea_sections.format_sections(summary)
    lines += format_lab(summary["lab"])
    lines += format_plant(summary["plant"])
    return "\n".join(lines)


def format_check(summary: dict) -> str:
    edge = summary["at_band_edge"]
    lines = [
        f"SEA gain check, K = [{summary['gain'][0]:.6g}, {summary['gain'][1]:.6g}], Z_d = "
        f"{summary['stiffness_ratio']:g} K_s",
        f"  closed loop        {'STABLE' if summary['stable'] else 'UNSTABLE'}; poles "
        + _poles_text(summary["poles"]),
        f"  band peak          {summary['band_peak']:.6g} "
        f"(max |T_we~| on 0-{summary['band_hz']:g} Hz)",
        f"  at omega_l         |T_we~| {edge['e_tilde']:.4g}   |T_we| {edge['e']:.4g}   "
        f"|T_wu| {edge['u']:.4g}",
        f"  decay margin {summary['decay']:g}   {'met' if summary['decay_ok'] else 'MISSED'}",
        f"  certified          {'yes' if summary['certified'] else 'no: ' + summary['reason']}",
    ]
    lines += format_lab(summary["lab"])
    lines += format_plant(summary["plant"])
    if not summary["stable"]:
        lines.append("  warning: an unstable loop's band peak says nothing about its behaviour")
    return "\n".join(lines)


def format_plant(plant: dict) -> list[str]:
    """One line naming the SEA used when it is not the paper's."""
    if plant["source"] == "paper":
        return []
    g1, we = plant["g1"], plant["weight"]
    return [f"  plant               {plant['source']}: K_s {plant['spring_stiffness']:g} N·m/rad, "
            f"G1 {g1['num']}/{g1['den']}, W_e {we['num']}/{we['den']}"]


def format_lab(lab: dict) -> list[str]:
    """The lab checks (:meth:`~hinfblocks.synthesis.sof.lab.LabChecks.summary`) as lines."""
    re, im = lab["least_damped_pole"]
    lines = [f"  lab: damping       min zeta {lab['min_damping_ratio']:.3g} at {re:.4g}{im:+.4g}j, "
             f"slowest decay {lab['slowest_decay_rate']:.4g} 1/s"]
    if lab["out_of_band_peak"] is not None:
        where = ("" if lab["out_of_band_frequency"] is None
                 else f" at {lab['out_of_band_frequency']:.4g} rad/s")
        lines.append(f"  lab: out of band   |T_we~| peak {lab['out_of_band_peak']:.4g}{where}")
    if lab["rate_hz"] is not None:
        lines.append(f"  lab: at {lab['rate_hz']:g} Hz    zero-order-hold loop max|z| = "
                     f"{lab['sampled_spectral_radius']:.7g} "
                     f"({'stable' if lab['sampled_stable'] else 'UNSTABLE'})")
    lines += [f"  warning: {text}" for text in lab["warnings"]]
    return lines


def _common(parser):
    parser.add_argument("--stiffness-ratio", type=float, required=True,
                        help="desired stiffness as Z_d / K_s (e.g. 0.6)")
    parser.add_argument("--plant", metavar="FILE.json", default=None,
                        help="your SEA: a JSON file with spring_stiffness (N·m/rad), g1 "
                             "{num, den}, optional weight {num, den}, band_hz, speed_limit "
                             "(default: the paper's SEA)")
    parser.add_argument("--band-hz", type=float, default=None,
                        help=f"interaction band 0..f in Hz (default: the --plant file's, else "
                             f"{BAND_HZ:g})")
    parser.add_argument("--decay", type=float, default=DEFAULT_DECAY,
                        help="decay margin in rad/s on the SEA loop poles "
                             f"(default {DEFAULT_DECAY:g})")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _add_lab_options(parser) -> None:
    """The options of the robust, passive and sampled-data designs."""
    robust = parser.add_argument_group(
        "robust design", "one gain for a set of plants: certified on the vertices of the "
        "tolerance box (or on each listed plant), checked on a random sample of it")
    robust.add_argument("--spring-tolerance", type=float, default=None,
                        help="springs k*K_s with k in 1 +/- this (in [0, 1)); scales -K_s phi_h "
                             "and G1, K_d stays")
    robust.add_argument("--pole-tolerance", type=float, default=None,
                        help="each G1 pole group (the real pole, the complex pair) scaled by "
                             "1 +/- this (in [0, 1))")
    robust.add_argument("--plants", default=None,
                        help="JSON file: a list of plants ({'spring_factor': k} or "
                             "{'spring_stiffness', 'g1_numerator', 'g1_denominator'})")
    robust.add_argument("--samples", type=int, default=sea_sections.DEFAULT_SAMPLES,
                        help="random plants of the box the gain is checked on "
                             f"(default {sea_sections.DEFAULT_SAMPLES})")
    robust.add_argument("--seed", type=int, default=0, help="seed of that sample (default 0)")
    lab = parser.add_argument_group("passivity and sampled-data design")
    lab.add_argument("--passive", action="store_true",
                     help="require the rendered port (Z/s) to be positive real (needs "
                          "--method refined)")
    lab.add_argument("--passive-band", choices=PASSIVE_BANDS, default="band",
                     help="where --passive applies: the interaction band (default) or all "
                          "frequencies")
    lab.add_argument("--rate", type=float, default=None,
                     help="also design on the zero-order-hold plant at this controller rate "
                          "in Hz (discrete GKYP; e.g. 2000) and run the design sampled")


def register(groups) -> None:
    parser = groups["sea"].add_parser(
        "design", help="finite-frequency static output-feedback design (generalized KYP)",
        description="Design u = K y for |T_we~(jw)| <= gamma_e on the band (eq. 3), verify it "
                    "(stability, level-set peak, GKYP certificate) and simulate the chirp.",
    )
    _common(parser)
    parser.add_argument("--gamma", type=float, default=None,
                        help="starting gamma_e (default: the paper's Table 1 value for that "
                             "ratio, else the full-information level)")
    parser.add_argument("--method", choices=METHODS, default="refined",
                        help="paper heuristic, paper + local refinement (default), or the "
                             "full-frequency H-infinity baseline (32)")
    parser.add_argument("--effort-bound", type=float, default=None,
                        help="impose |T_wu| <= this on the band (eq. 4; the paper's 44)")
    parser.add_argument("--waterbed-bound", type=float, default=None,
                        help="impose |T_we| <= this above --waterbed-hz (caps the water-bed peak)")
    parser.add_argument("--waterbed-hz", type=float, default=None)
    parser.add_argument("--no-simulate", action="store_true", help="skip the chirp simulation")
    _add_lab_options(parser)
    parser.set_defaults(func=run_design, format=format_design)
    check = groups["sea"].add_parser(
        "check", help="verify a given static gain (stability, band peak, certificate)",
        description="Verify u = K y on the SEA: closed-loop poles, band peak of |T_we~|, decay "
                    "margin and a GKYP certificate.",
    )
    check.add_argument("--gain", required=True,
                       help="static gain K1,K2 on y = [tau_h, e] (write --gain=-1.6,-1705 "
                            "when K1 is negative)")
    _common(check)
    check.add_argument("--rate", type=float, default=SAMPLE_RATE_HZ,
                       help="controller rate in Hz at which the lab checks look at the "
                            f"zero-order-hold loop (default {SAMPLE_RATE_HZ:g})")
    check.set_defaults(func=run_check, format=format_check)

"""``hinfblocks sea simulate``: the chirp simulation of the SEA stiffness-rendering loop.

JSON keys (public): ``max_abs_error`` (N·m), ``sum_sq_error`` ((N·m)², over the
samples), ``sample_time`` (s), ``max_abs_speed`` (rad/s, after the speed
limit), ``stable`` (bool), ``poles`` ([re, im] pairs, 1/s, continuous loop),
plus ``continuous_stable``, ``sampled_poles`` ([re, im] of z with ``--rate``,
else null), ``gain``, ``desired_stiffness``, ``model``, ``rate_hz``,
``duration`` (s, as asked), ``max_abs_commanded_speed`` (rad/s, before the
limit), ``speed_limit``, ``saturated_time_s``, ``run_verdict`` (``"diverged"``
when the divergence guard stopped the run, else ``"bounded"``),
``time_reached`` (s), ``divergence_threshold`` (N·m), ``samples``,
``log_decimation``, ``plant`` (the SEA simulated, in the ``--plant`` file's format) and,
with ``--plot``, ``plot`` (the file written). ``stable``
is the linearized verdict on the loop simulated (the sampled-data loop with
``--rate``); ``run_verdict`` the verdict of the run itself.

A gain whose loop is unstable at the controller's rate (continuous without ``--rate``) is
refused unless ``--allow-unstable``. With ``--plant FILE.json`` the loop is that SEA's
(:mod:`hinfblocks.synthesis.models.sea.plant_file`), saturated at the file's
``speed_limit`` unless ``--speed-limit`` says otherwise.
"""

from __future__ import annotations

from ...diagrams.sea_loop import (
    INTEGRATORS,
    SEA_MODELS,
    ChirpResult,
    check_loop_stable,
    simulate_chirp,
)
from ...synthesis.models.sea.plant_file import SeaSetup, load_sea_setup
from ..output import OutputFiles
from ..plots import chirp_figure


def parse_gain(text: str) -> list[float]:
    """``"K1,K2"`` → ``[K1, K2]``; the count is checked by the synthesis code."""
    try:
        return [float(part) for part in text.split(",")]
    except ValueError as error:
        raise ValueError(
            f"--gain must be comma-separated numbers like 7.293,-370.63; got {text!r}"
        ) from error


def run(args) -> dict:
    plot = OutputFiles.for_file(args.plot, ".png") if args.plot else None  # checked first
    setup = load_sea_setup(args.plant) if args.plant else SeaSetup()
    speed_limit = args.speed_limit
    if speed_limit is None and args.plant:
        speed_limit = setup.specification.speed_limit
    gain = parse_gain(args.gain)
    if not args.allow_unstable:
        check_loop_stable(gain, args.rate, setup.params, override="--allow-unstable")
    result: ChirpResult = simulate_chirp(
        gain, args.stiffness_ratio, model=args.model, rate_hz=args.rate,
        duration=args.duration, speed_limit=speed_limit, integrator=args.integrator,
        params=setup.params, allow_unstable=True,  # checked just above
    )
    summary = result.summary()
    summary["plant"] = setup.to_dict()
    if plot is not None:
        with plot:
            summary["plot"] = str(plot.save_figure(plot.target.name, chirp_figure(result)))
    return summary


def _run_lines(summary: dict) -> list[str]:
    lines = []
    if summary["speed_limit"] is not None:
        lines.append(f"  saturation     |omega_d| beyond {summary['speed_limit']:g} rad/s for "
                     f"{summary['saturated_time_s']:.4g} s (largest command "
                     f"{summary['max_abs_commanded_speed']:.6g} rad/s)")
    if summary["run_verdict"] == "diverged":
        lines.append(f"  run            DIVERGED: |e| passed {summary['divergence_threshold']:.3g} "
                     f"N·m at t = {summary['time_reached']:.4g} s; stopped there")
    else:
        lines.append(f"  run            bounded over {summary['time_reached']:g} s")
    if summary["log_decimation"] > 1:
        lines.append(f"  log            every {summary['log_decimation']}th of "
                     f"{summary['samples']} samples kept (figures over all of them)")
    return lines


def format_summary(summary: dict) -> str:
    rate = "continuous" if summary["rate_hz"] is None else f"{summary['rate_hz']:g} Hz"
    lines = [
        f"SEA chirp simulation: K = [{summary['gain'][0]:.6g}, {summary['gain'][1]:.6g}], "
        f"K_d = {summary['desired_stiffness']:.6g} N·m/rad, model {summary['model']}, "
        f"controller {rate}, {summary['duration']:g} s",
        f"  max |e|        {summary['max_abs_error']:.6g} N·m",
        f"  sum e^2        {summary['sum_sq_error']:.6g} (N·m)^2 over samples every "
        f"{summary['sample_time']:g} s",
        f"  max |omega_d|  {summary['max_abs_speed']:.6g} rad/s"
        + ("" if summary["speed_limit"] is None else " (after the limit)"),
        f"  closed loop    {'STABLE' if summary['stable'] else 'UNSTABLE'} (linearized)",
        "  poles          " + ", ".join(f"{re:.4g}{im:+.4g}j" for re, im in summary["poles"])
        + ("" if summary["sampled_poles"] is None else "  (continuous loop)"),
    ]
    if summary["sampled_poles"] is not None:
        radius = max(abs(complex(re, im)) for re, im in summary["sampled_poles"])
        lines.append(f"  sampled loop   max |z| = {radius:.9f} at {summary['rate_hz']:g} Hz")
    lines += _run_lines(summary)
    if not summary["stable"] and summary["run_verdict"] == "bounded":
        lines.append("  warning: the linearized loop is unstable; these figures grow without "
                     "bound with a longer run" + ("" if summary["speed_limit"] is None else
                                                  " or stay bounded only by the saturation"))
    if summary["plant"]["source"] != "paper":
        lines.append(f"  plant          {summary['plant']['source']}")
    if "plot" in summary:
        lines.append(f"  plot           {summary['plot']}")
    return "\n".join(lines)


def register(groups) -> None:
    parser = groups["sea"].add_parser(
        "simulate", help="simulate the hand's chirp through the stiffness-rendering loop",
        description="Simulate the 1 rad linear chirp (0 -> 5 Hz) of section 4.1 through the "
                    "closed loop of Fig. 2 in Drake and report the paper's figures. A run whose "
                    "error diverges is stopped early and says so.",
    )
    parser.add_argument("--gain", required=True, help="static gain K1,K2 on y = [tau_h, e]")
    parser.add_argument("--stiffness-ratio", type=float, required=True,
                        help="desired stiffness as Z_d / K_s (e.g. 0.6)")
    parser.add_argument("--duration", type=float, default=10.0, help="seconds (default 10)")
    parser.add_argument("--rate", type=float, default=None,
                        help="controller sample rate in Hz (zero-order hold, above 10 Hz: twice "
                             "the chirp's 5 Hz); default continuous, which is what reproduces "
                             "the paper's simulation figures")
    parser.add_argument("--model", choices=SEA_MODELS, default="identified",
                        help="identified G1 (default) or the physical cable chain")
    parser.add_argument("--plant", metavar="FILE.json", default=None,
                        help="your SEA: a JSON plant file (spring_stiffness, g1, optional "
                             "weight, band_hz, speed_limit; see sea design --help)")
    parser.add_argument("--speed-limit", type=float, default=None,
                        help="saturate the commanded speed at +/- this many rad/s (e.g. 44; "
                             "default: the --plant file's speed_limit, else none)")
    parser.add_argument("--allow-unstable", action="store_true",
                        help="simulate a gain whose loop is unstable at the controller's rate "
                             "(refused otherwise), e.g. the paper's printed gain")
    parser.add_argument("--integrator", choices=INTEGRATORS, default=INTEGRATORS[0])
    parser.add_argument("--plot", metavar="FILE.png",
                        help="draw the Fig. 3 panels to this PNG file (.png added when the name "
                             "has no extension)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run, format=format_summary)

"""The lab-ready parts of ``hinfblocks sea design``: plant sets, passivity, the 2 kHz design.

JSON sections (public keys), each carrying the certificates' verdicts and the
worst cases the independent checks found:

``robust``
    ``plant_set``, ``design_plants``, ``gain``, ``claimed_bound`` (largest
    GKYP-certified level over the design plants), ``certified_plants``,
    ``sample`` (``size``, ``worst_peak``, ``unstable``, ``decay_missed``, ...:
    the level-set check on random members of the set), ``holds_on_sample``,
    ``nominal_gain``, ``nominal_band_peak``, ``nominal_sample`` (the nominal
    design on the same sample).
``passivity``
    per range (``band``, ``all``): ``certified``, ``lossless``,
    ``dc_stiffness``, ``grid_passive``, ``grid_min_real`` (N·m·s/rad) and
    ``grid_min_frequency`` (rad/s), ``reason``; and ``crossover_rad_s``
    (where Re Ẑ flips sign for every static gain with b ≠ 0).
``sampled``
    ``rate_hz``; the design's gain run sampled (``continuous_sampled_peak``,
    its continuous-equivalent poles) and the discrete design on the ZOH plant
    (``discrete_gain``, ``discrete_band_peak`` verified, ``discrete_claimed_bound``
    certified by the discrete GKYP lemma, ``discrete_grid_peak``, ``discrete_lab``: the
    discrete design's lab checks at its own rate).
"""

from __future__ import annotations

import dataclasses

from ...synthesis.models.sea.analysis import port_verdicts, sampled_grid_peak
from ...synthesis.models.sea.designs import (
    DEFAULT_SAMPLES,
    passivity_crossover,
    robust_sea_design,
    sampled_sea_design,
)
from ...synthesis.models.sea.model import BAND_HZ, SeaParameters
from ...synthesis.models.sea.plant_file import SeaSetup, load_sea_setup, read_json_file
from ...synthesis.models.sea.plant_set import SeaPlantSet, plants_from_records
from ...synthesis.sof.sampled import check_rate

__all__ = ["DEFAULT_SAMPLES", "check_rate", "format_sections", "load_plant_list",
           "passivity_section", "plant_set_from_args", "robust_section", "sampled_section",
           "setup_from_args"]


def setup_from_args(args) -> SeaSetup:
    """The SEA of ``--plant FILE`` (else the paper's), with ``--band-hz`` when given."""
    setup = load_sea_setup(args.plant) if args.plant else SeaSetup()
    band_hz = getattr(args, "band_hz", None)
    if band_hz is None:
        return setup
    return dataclasses.replace(setup, specification=dataclasses.replace(
        setup.specification, band_hz=band_hz))


def load_plant_list(path: str, nominal: SeaParameters | None = None) -> list[SeaParameters]:
    """Plants from a JSON list file of ``{"spring_factor": k}`` or ``{"spring_stiffness": ..,
    "g1_numerator": [..], "g1_denominator": [..]}`` objects (:func:`plants_from_records`).

    Raises
    ------
    ValueError
        The file is not JSON or not a list of such plants (the message starts with the path).
    OSError
        The file cannot be read.
    """
    return read_json_file(path, lambda records: plants_from_records(records, nominal))


def plant_set_from_args(args, nominal: SeaParameters | None = None) -> SeaPlantSet | None:
    """The set of ``--spring-tolerance``/``--pole-tolerance`` or ``--plants`` (None: nominal).

    With ``nominal`` (the ``--plant`` file's SEA) the box is around it, a listed
    ``spring_factor`` scales it, and the list's design set starts with it (so the
    first design plant, whose verification the report shows, is that nominal).
    """
    if args.plants:
        if args.spring_tolerance or args.pole_tolerance:
            raise ValueError("give --plants or the tolerances, not both")
        plants = load_plant_list(args.plants, nominal)
        if nominal is None:
            return SeaPlantSet.from_list(plants)
        return SeaPlantSet.from_list((nominal, *(p for p in plants if p != nominal)), nominal)
    if args.spring_tolerance is None and args.pole_tolerance is None:
        return None
    return SeaPlantSet(args.spring_tolerance or 0.0, args.pole_tolerance or 0.0,
                       nominal=nominal or SeaParameters())


def robust_section(ratio: float, plant_set: SeaPlantSet, samples: int, seed: int,
                   method: str, gamma, **problem_options):
    """``(summary, robust design)`` of :func:`robust_sea_design`."""
    result = robust_sea_design(ratio, plant_set, samples=samples, seed=seed, method=method,
                               gamma=gamma, **problem_options)
    return result.summary(), result


def passivity_section(gain, ratio: float, band_hz: float, known=(),
                      params: SeaParameters | None = None) -> dict:
    """The port of ``gain`` on ``params`` (default the paper's SEA): certified (or not) on the
    band and at all frequencies, with grids.

    ``known``: verdicts to reuse (:func:`port_verdicts`).
    """
    params = params or SeaParameters()
    out = port_verdicts(gain, ratio, band_hz, known, params)
    out["crossover_rad_s"] = passivity_crossover(params)
    return out


def sampled_section(ratio: float, rate_hz: float, continuous, plant_set=None, samples=256,
                    seed=0, params: SeaParameters | None = None, **problem_options):
    """``(summary, design)``: the discrete design at ``rate_hz`` vs ``continuous`` run sampled."""
    result = sampled_sea_design(ratio, rate_hz, continuous=continuous, plant_set=plant_set,
                                samples=samples, seed=seed, params=params, **problem_options)
    summary = result.summary()
    summary["discrete_grid_peak"] = sampled_grid_peak(result.discrete, rate_hz)
    summary["discrete_passivity"] = passivity_section(
        result.discrete.gain[0], ratio, problem_options.get("band_hz", BAND_HZ), (),
        params or (plant_set.nominal if plant_set is not None else None))
    return summary, result


def format_sections(summary: dict) -> list[str]:
    """Human-readable lines for the lab sections present in a ``sea design`` summary."""
    lines = []
    robust = summary.get("robust")
    if robust:
        sample, nominal = robust["sample"], robust["nominal_sample"]
        lines += [
            f"  plant set           {robust['plant_set']}: {robust['design_plants']} design "
            f"plants certified ({robust['certified_plants']}), claim {robust['claimed_bound']:.6g}",
            f"  sampled check       {sample['size']} plants: worst peak {sample['worst_peak']:.6g}"
            f" ({'within' if robust['holds_on_sample'] else 'ABOVE'} the claim), "
            f"{sample['unstable']} unstable",
            f"  nominal gain        worst over the same sample {nominal['worst_peak']:.6g}, "
            f"{nominal['unstable']} unstable, {nominal['decay_missed']} miss the decay margin",
        ]
    passivity = summary.get("passivity")
    if passivity:
        for name in ("band", "all"):
            p = passivity[name]
            verdict = ("lossless (pure spring)" if p["lossless"] else
                       "certified passive" if p["certified"] else "NOT passive")
            lines.append(f"  passivity ({name:<4})    {verdict}; grid min Re Ẑ "
                         f"{p['grid_min_real']:.3g} N·m·s/rad at {p['grid_min_frequency']:.4g} "
                         "rad/s")
    sampled = summary.get("sampled")
    if sampled:
        lines += [
            f"  at {sampled['rate_hz']:g} Hz          discrete design peak "
            f"{sampled['discrete_band_peak']:.6g} (certified "
            f"{sampled['discrete_claimed_bound']:.6g}); the design run sampled: "
            f"{sampled['continuous_sampled_peak']:.6g}",
        ]
        lab = sampled["discrete_lab"]
        lines.append(f"  discrete design     min zeta {lab['min_damping_ratio']:.3g}, max|z| "
                     f"{lab['sampled_spectral_radius']:.7g} "
                     f"({'stable' if lab['sampled_stable'] else 'UNSTABLE'})")
    return lines

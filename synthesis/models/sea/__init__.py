"""The cable-driven series elastic actuator of Yu & Zou (2019): its equations and identified
plant (the one source), generalized plants and plant sets, a user's SEA from a JSON plant file,
the paper's published data, the design problems and the lab-ready designs (robust, passive,
sampled)."""

from ..._lazy import lazy_exports

_SOURCES = {
    ".analysis": ("gain_check", "port_verdicts", "stable_gain_interval"),
    ".designs": (
        "RobustSeaDesign",
        "SampledSeaDesign",
        "effective_gains",
        "passivity_crossover",
        "robust_sea_design",
        "sampled_loop_response",
        "sampled_sea_design",
    ),
    ".model": ("SeaParameters", "SeaSpecification", "characteristic_polynomial",
               "interaction_impedance", "weight", "weight_coefficients"),
    ".paper": ("TABLE1", "implied_gains", "table1_row"),
    ".plant": ("sea_generalized_plant", "sea_loop_plant"),
    ".plant_file": ("SeaSetup", "load_sea_setup", "sea_setup_from_dict"),
    ".plant_set": ("SeaPlantSet", "plants_from_records"),
    ".problems": ("sea_problem",),
}

#: Every name of ``_SOURCES`` (a submodule listed with ``""`` exports itself).
__all__ = [name or module.lstrip(".") for module, names in _SOURCES.items() for name in names]

__getattr__, __dir__ = lazy_exports(__name__, _SOURCES)

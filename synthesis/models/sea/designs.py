"""SEA designs a lab can run: robust to the spring, passive toward the human, designed at 2 kHz.

* :func:`robust_sea_design`: one gain for every plant of a
  :class:`~hinfblocks.synthesis.models.sea.plant_set.SeaPlantSet` (certified on the
  vertices, checked on a dense random sample), beside the nominal design's
  worst case over the same sample.
* :func:`sampled_sea_design`: the design on the zero-order-hold plant at the
  controller's rate with the discrete GKYP lemma, beside the continuous
  design run sampled.
* :func:`sampled_loop_response`: the exact sample-instant recursion of the
  sampled SEA loop (the linear prediction a Drake simulation is compared with).

Passive designs are :func:`~hinfblocks.synthesis.models.sea.problems.sea_problem`
with ``passive="band"`` or ``"all"``. For this plant the answer has a closed
form: with :math:`G_1 = N_1/D_1` and :math:`a = K_1 - K_2`,
:math:`b = aK_s + K_2K_d`,

.. math::

    Z(s) = K_s + \\frac{b\\,N_1}{D_1 - aN_1}, \\qquad
    \\operatorname{Re}\\hat Z_0(j\\omega) = \\frac{\\operatorname{Im} Z(j\\omega)}{\\omega}
    = \\frac{b\\,\\operatorname{Im}[N_1(j\\omega)\\overline{D_1(j\\omega)}]}
           {\\omega\\,|D_1 - aN_1|^2}

(:math:`a` cancels in the numerator since :math:`N_1\\bar N_1` is real), and
for eq. (30) :math:`\\operatorname{Im}[N_1\\bar D_1] = \\omega(c_0 - c_2\\omega^2)`
with :math:`c_0 = 279.4\\cdot5821 - 0.1064\\cdot1389`,
:math:`c_2 = 279.4 - 0.1064\\cdot81.64`: the sign of :math:`\\operatorname{Re}\\hat Z`
flips at :math:`\\omega_p = \\sqrt{c_0/c_2} \\approx 77.5` rad/s (12.3 Hz) for
*every* static gain (:func:`passivity_crossover`). Band passivity (5 Hz)
needs :math:`b \\ge 0`; passivity at all frequencies needs :math:`b = 0`, a
port that renders :math:`Z = K_s` exactly (no stiffness change).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...sof.methods import sof_design
from ...sof.refine import refined_synthesis
from ...sof.robust import RobustSofResult, SampleCheck, check_sample, robust_synthesis
from ...sof.sampled import check_rate, sampled_peak, sampled_problem
from ...sof.verify import SofResult
from ...systems.lti import continuous_equivalent, zoh_discretization
from ...systems.plant import lft_lower
from .model import BAND_HZ, SeaParameters, check_gain, resolve_desired_stiffness
from .plant_set import SeaPlantSet
from .problems import DEFAULT_DECAY, sea_problem

#: Default size of the random sample a robust design is checked on.
DEFAULT_SAMPLES = 256


def passivity_crossover(params: SeaParameters | None = None) -> float:
    """:math:`\\omega_p` (rad/s): where :math:`\\operatorname{Im}[N_1\\bar D_1](j\\omega)` flips.

    The largest positive root of :math:`\\operatorname{Im}[N_1(j\\omega)\\overline{D_1(j\\omega)}]`
    (``nan`` if it keeps one sign): beyond it no static gain with :math:`b \\ne 0`
    is passive.
    """
    params = params or SeaParameters()

    def in_omega(coefficients):
        # p(jω) as a polynomial in ω: the coefficient of s^k picks up j^k.
        c = np.asarray(coefficients, complex)
        return c * (1j ** np.arange(c.size - 1, -1, -1))

    product = np.polymul(in_omega(params.g1_numerator), np.conj(in_omega(params.g1_denominator)))
    roots = np.roots(np.trim_zeros(product.imag, "f"))
    real = roots[(np.abs(roots.imag) <= 1e-9 * np.abs(roots)) & (roots.real > 0)].real
    return float(real.max()) if real.size else float("nan")


def effective_gains(gain, desired_stiffness: float, params: SeaParameters | None = None):
    """``(a, b)`` with :math:`a = K_1 - K_2`, :math:`b = aK_s + K_2K_d`: all the loop depends on."""
    params = params or SeaParameters()
    k1, k2 = check_gain(gain)
    a = k1 - k2
    return a, a * params.spring_stiffness + k2 * desired_stiffness


@dataclass(frozen=True)
class RobustSeaDesign:
    """A robust SEA design beside the nominal design, both checked on one sample of the set.

    Attributes
    ----------
    robust : RobustSofResult
    nominal : SofResult
        The single-plant design for the nominal plant.
    nominal_sample : SampleCheck
        The nominal gain on the same sample (typically unstable on part of it).
    plant_set : SeaPlantSet
    desired_stiffness : float
        :math:`K_d` (N·m/rad), the same for every plant.
    """

    robust: RobustSofResult
    nominal: SofResult
    nominal_sample: SampleCheck
    plant_set: SeaPlantSet
    desired_stiffness: float

    def summary(self) -> dict:
        r = self.robust
        return {
            "plant_set": self.plant_set.describe(),
            "design_plants": len(r.design_results),
            "gain": [float(k) for k in r.gain[0]],
            "claimed_bound": r.design_level,
            "certified_plants": sum(bool(x.certified) for x in r.design_results),
            "worst_design_peak": r.verified_value,
            "sample": r.sample.summary() if r.sample is not None else None,
            "holds_on_sample": r.holds_on_sample,
            "exchanges": r.exchanges,
            "nominal_gain": [float(k) for k in self.nominal.gain[0]],
            "nominal_band_peak": self.nominal.verified_value,
            "nominal_sample": self.nominal_sample.summary(),
            "synthesis_time_s": r.design_time,
            "notes": list(r.notes),
        }


def plant_problems(stiffness_ratio: float, params_list, nominal: SeaParameters | None = None,
                   **problem_options) -> list:
    """One :func:`sea_problem` per plant, all with :math:`K_d = R K_s` of the ``nominal`` spring."""
    params_list = list(params_list)
    if not params_list:
        raise ValueError("the plant set is empty: give at least one plant")
    kd = resolve_desired_stiffness(stiffness_ratio, None, nominal or SeaParameters())
    return [sea_problem(None, desired_stiffness=kd, params=p, **problem_options)
            for p in params_list]


def robust_sea_design(stiffness_ratio: float, plant_set: SeaPlantSet, *,
                      samples: int = DEFAULT_SAMPLES, seed: int = 0, method: str = "refined",
                      gamma: float | None = None, **problem_options) -> RobustSeaDesign:
    """One gain for every plant of ``plant_set``, certified on its vertices, checked on a sample.

    The design set is the box's vertices with the nominal first (or the
    user's list); the check set ``samples`` uniform random members of the box
    (seeded; for a list, the list itself). ``problem_options`` go to
    :func:`~hinfblocks.synthesis.models.sea.problems.sea_problem` (band, decay, passive, ...).
    """
    nominal_params = plant_set.nominal
    kd = resolve_desired_stiffness(stiffness_ratio, None, nominal_params)
    design_params = plant_set.parameters("vertices")
    sample_params = plant_set.parameters("sample", samples, seed) if plant_set.is_box \
        else design_params
    design_problems = plant_problems(stiffness_ratio, design_params, nominal_params,
                                     **problem_options)
    sample_problems = plant_problems(stiffness_ratio, sample_params, nominal_params,
                                     **problem_options)
    nominal_problem = sea_problem(None, desired_stiffness=kd, params=nominal_params,
                                  **problem_options)
    nominal = (refined_synthesis(nominal_problem, gamma=gamma) if method == "refined"
               else sof_design(nominal_problem, method, gamma))
    robust = robust_synthesis(design_problems, sample_problems, method=method, gamma=gamma)
    return RobustSeaDesign(robust, nominal, check_sample(sample_problems, nominal.gain),
                           plant_set, kd)


@dataclass(frozen=True)
class SampledSeaDesign:
    """A design at the controller's rate beside the continuous design run through the hold.

    Attributes
    ----------
    rate_hz : float
    discrete : SofResult
        Designed and certified on the zero-order-hold plant (discrete GKYP);
        for a plant set, the nominal plant's result of ``discrete_robust``.
    continuous : SofResult
        The continuous-time design.
    discrete_robust : RobustSofResult or None
        With a plant set: the discrete gain certified on the sampled vertex
        plants and checked on a sampled random sample of the set.
    continuous_sampled_peak : float
        The continuous gain's band peak on the sampled loop (``inf`` if unstable).
    continuous_sampled_poles : ndarray
        Continuous-equivalent poles :math:`\\log(z)/T` of that sampled loop.
    """

    rate_hz: float
    discrete: SofResult
    continuous: SofResult
    continuous_sampled_peak: float
    continuous_sampled_poles: np.ndarray
    discrete_robust: RobustSofResult | None = None

    def summary(self) -> dict:
        def pairs(values):
            return [[float(v.real), float(v.imag)] for v in values]

        T = 1.0 / self.rate_hz
        return {
            "rate_hz": self.rate_hz,
            "discrete_gain": [float(k) for k in self.discrete.gain[0]],
            "discrete_band_peak": self.discrete.verified_value,
            "discrete_claimed_bound": self.discrete.design_level,
            "discrete_certified": bool(self.discrete.certified),
            "discrete_lab": None if self.discrete.lab is None else self.discrete.lab.summary(),
            "discrete_poles_continuous_equivalent": pairs(
                continuous_equivalent(self.discrete.movable_poles, T)),
            "continuous_gain": [float(k) for k in self.continuous.gain[0]],
            "continuous_band_peak": self.continuous.verified_value,
            "continuous_sampled_peak": self.continuous_sampled_peak,
            "continuous_sampled_poles_continuous_equivalent": pairs(
                self.continuous_sampled_poles),
            "discrete_robust": None if self.discrete_robust is None else {
                "claimed_bound": self.discrete_robust.design_level,
                "design_plants": len(self.discrete_robust.design_results),
                "sample": (self.discrete_robust.sample.summary()
                           if self.discrete_robust.sample is not None else None),
                "holds_on_sample": self.discrete_robust.holds_on_sample,
            },
        }


def sampled_sea_design(stiffness_ratio: float, rate_hz: float, *, method: str = "refined",
                       gamma: float | None = None, continuous: SofResult | None = None,
                       plant_set: SeaPlantSet | None = None, samples: int = DEFAULT_SAMPLES,
                       seed: int = 0, params: SeaParameters | None = None,
                       **problem_options) -> SampledSeaDesign:
    """Design at ``rate_hz`` on the ZOH plant (discrete GKYP); compare the continuous design.

    The discrete design is the same method on the sampled problem: the
    heuristic with the discrete LMIs (:mod:`~hinfblocks.synthesis.sof.lmis`),
    then the refinement on the unit circle, verified and certified by the
    discrete GKYP lemma; with ``plant_set``, on every sampled vertex plant
    (:func:`~hinfblocks.synthesis.robust_sof.robust_synthesis`, checked on a
    sampled random sample). ``params`` is the plant (default the plant set's
    nominal, else the paper's); ``problem_options`` go to :func:`sea_problem`
    (passivity bounds are continuous-time and not carried over).
    """
    band_hz = problem_options.get("band_hz", BAND_HZ)
    rate = check_rate(rate_hz, band_hz)
    options = {k: v for k, v in problem_options.items() if k != "passive"}
    if params is None and plant_set is not None:
        params = plant_set.nominal
    problem = sea_problem(stiffness_ratio, params=params, **options)
    if continuous is None:
        continuous = sof_design(problem, method, gamma)
    discrete_problem = sampled_problem(problem, rate)
    robust = None
    if plant_set is None:
        discrete = sof_design(discrete_problem, method, gamma)
    else:
        kd = resolve_desired_stiffness(stiffness_ratio, None, plant_set.nominal)

        def sampled_set(params_list):
            return [sampled_problem(sea_problem(None, desired_stiffness=kd, params=p, **options),
                                    rate) for p in params_list]

        check = plant_set.parameters("sample", samples, seed) if plant_set.is_box else None
        robust = robust_synthesis(sampled_set(plant_set.parameters("vertices")),
                                  None if check is None else sampled_set(check),
                                  method="paper" if method == "paper" else "refined",
                                  gamma=gamma)
        discrete = robust.design_results[0]
    closed = lft_lower(discrete_problem.plant, continuous.gain)
    poles = continuous_equivalent(closed.system.poles(), 1.0 / rate)
    return SampledSeaDesign(rate, discrete, continuous,
                            sampled_peak(discrete_problem, continuous.gain), poles, robust)


def sampled_loop_response(gain, desired_stiffness: float, handle_angle: np.ndarray,
                          rate_hz: float, params: SeaParameters | None = None,
                          speed_limit: float | None = None) -> dict[str, np.ndarray]:
    """The sampled SEA loop at its sample instants, from the handle angle's samples.

    With :math:`G_1` behind the zero-order hold (:math:`A_d, B_d`), and the
    handle entering :math:`\\tau_h` only through the spring:

    .. math::

        \\tau_h[k] = C_1x[k] - K_s\\varphi_h[k], \\quad e[k] = -K_d\\varphi_h[k] - \\tau_h[k],
        \\quad \\omega_d[k] = K_1\\tau_h[k] + K_2e[k], \\quad x[k+1] = A_dx[k] + B_d\\,\\omega_d[k]

    (exact for the continuous plant at :math:`t = kT` whatever the hand does
    between samples; ``speed_limit`` clips :math:`\\omega_d` as the saturation
    block does; without it this is the linear prediction).

    Returns
    -------
    dict
        ``"tau_h"``, ``"error"``, ``"omega_d"`` (applied, after the limit),
        ``"commanded"`` (before it).
    """
    params = params or SeaParameters()
    k1, k2 = check_gain(gain)
    g1 = params.g1()
    sampled = zoh_discretization(g1, 1.0 / check_rate(rate_hz))
    Ad, Bd = sampled.A, sampled.B
    C = g1.C[0]
    ks = params.spring_stiffness
    phi = np.asarray(handle_angle, float)
    x = np.zeros(g1.n_states)
    tau, err, applied, commanded = (np.empty(phi.size) for _ in range(4))
    for k, angle in enumerate(phi):
        tau[k] = C @ x - ks * angle
        err[k] = -desired_stiffness * angle - tau[k]
        commanded[k] = k1 * tau[k] + k2 * err[k]
        u = commanded[k] if speed_limit is None else np.clip(commanded[k], -speed_limit,
                                                               speed_limit)
        applied[k] = u
        x = Ad @ x + Bd[:, 0] * u
    return {"tau_h": tau, "error": err, "omega_d": applied, "commanded": commanded}


__all__ = ["DEFAULT_DECAY", "DEFAULT_SAMPLES", "RobustSeaDesign", "SampledSeaDesign",
           "effective_gains", "passivity_crossover", "plant_problems", "robust_sea_design",
           "sampled_loop_response", "sampled_sea_design"]

"""Arm benchmark: LFT gain-scheduled design time, and the 16 s experiment in Drake vs SciPy.

Run: ``python benchmarks/bench_arm.py``. Targets: design (Steps 1-5) ≤ 0.5 s;
the Drake loop ≥ 50x real time; the robust LTI search over scalings ≤ 5 s.
The SciPy reference integrates the same equations (eq. 1 and
u = F_l(K, r)(θ_d − θ)) with ``solve_ivp`` (RK45 at the Drake integrator's
tolerance), piecewise between the reference's jumps.
"""

from __future__ import annotations

import time

import numpy as np

from hinfblocks.diagrams.arm_loop import INTEGRATOR_ACCURACY, ArmManoeuvre, simulate_arm
from hinfblocks.synthesis.lpv.robust_lti import robust_lti_synthesis
from hinfblocks.synthesis.lpv.synthesis import lft_synthesis
from hinfblocks.synthesis.models.arm.plant import arm_generalized_plant
from hinfblocks.synthesis.models.arm.simulation import simulate_loop

REPEATS = 5


def scipy_experiment(controller, manoeuvre: ArmManoeuvre, rtol: float) -> float:
    """Wall time of the same closed loop with ``solve_ivp``."""
    start = time.perf_counter()
    simulate_loop(controller, lambda t: [manoeuvre.joint1(t), manoeuvre.joint2(t)],
                  manoeuvre.switch_times(), manoeuvre.duration, manoeuvre.initial_state,
                  rtol=rtol, atol=rtol)
    return time.perf_counter() - start


def main() -> None:
    plant = arm_generalized_plant()
    design_times, verify_times = [], []
    for _ in range(REPEATS):
        d = lft_synthesis(plant, backoff=1.1)
        design_times.append(d.synthesis_time)
        verify_times.append(d.verify_time)
    exact_times = [lft_synthesis(arm_generalized_plant(exact=True), backoff=1.1)
                   .synthesis_time for _ in range(REPEATS)]
    searches = [robust_lti_synthesis(plant, backoff=1.1).search for _ in range(3)]
    manoeuvre = ArmManoeuvre()
    drake_walls = [simulate_arm(d.controller, manoeuvre).wall_time_s for _ in range(REPEATS)]
    scipy_walls = [scipy_experiment(d.controller, manoeuvre, INTEGRATOR_ACCURACY)
                   for _ in range(2)]
    print("Arm benchmark (median of runs; this machine)")
    print(f"{'item':<52}{'value':>12}  target")
    print(f"{'LFT design, approximate LFT (Steps 1-5), s':<52}{np.median(design_times):>12.3f}"
          "  <= 0.5")
    print(f"{'LFT design, exact LFT (Steps 1-5), s':<52}{np.median(exact_times):>12.3f}  <= 0.5")
    print(f"{'frozen-r check, 41 points, s':<52}{np.median(verify_times):>12.3f}")
    label = f"robust LTI search, {searches[0].evaluations} scalings L, s"
    print(f"{label:<52}{np.median([s.time_s for s in searches]):>12.3f}  <= 5")
    drake = manoeuvre.duration / np.median(drake_walls)
    scipy = manoeuvre.duration / np.median(scipy_walls)
    print(f"{'Drake diagram, 16 s experiment, x real time':<52}{drake:>12.1f}  >= 50")
    print(f"{'SciPy solve_ivp (RK45), same equations, x real time':<52}{scipy:>12.1f}")
    print(f"(integrator accuracy {INTEGRATOR_ACCURACY:g} in both)")


if __name__ == "__main__":
    main()

"""Your own series elastic actuator from a JSON file: design, check, Drake simulation.

    python examples/own_sea.py [plant.json]      # default: own_sea.json beside this script

The file gives K_s (N·m/rad), the identified G1(s) = tau_h/omega_d, the error weight W_e, the
band (Hz) and the speed limit (rad/s); see hinfblocks.synthesis.models.sea.plant_file. The same
file drives `hinfblocks sea design|check|simulate --plant own_sea.json`.
"""

import sys
from pathlib import Path

from hinfblocks.diagrams.sea_loop import simulate_chirp
from hinfblocks.synthesis.models.sea.analysis import gain_check
from hinfblocks.synthesis.models.sea.plant_file import load_sea_setup
from hinfblocks.synthesis.models.sea.problems import sea_problem
from hinfblocks.synthesis.sof.lab import lab_checks
from hinfblocks.synthesis.sof.methods import sof_design

RATIO = 0.6  # render Z_d = 0.6 K_s
RATE_HZ = 1000.0  # the lab's controller rate (zero-order hold)
# Decay margin (rad/s): with the default 0.5 the refined gain leaves a pole pair at
# -0.5 ± 91j (damping 0.005) that a 1 kHz hold destabilizes; 10 rad/s keeps it damped.
DECAY = 10.0

path = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).with_name("own_sea.json")
sea = load_sea_setup(path)
spec = sea.specification
weight = (spec.weight_numerator, spec.weight_denominator)
problem = sea_problem(RATIO, params=sea.params, weight=weight, band_hz=spec.band_hz, decay=DECAY)
design = sof_design(problem, "refined")  # verified and GKYP-certified, or an error
k1, k2 = design.gain[0]
print(f"gain K = [{k1:.6g}, {k2:.6g}], band peak |T_we~| = {design.verified_value:.4g} "
      f"(certified {design.design_level:.4g}) on 0-{spec.band_hz:g} Hz")

check = gain_check(design.gain[0], RATIO, spec.band_hz, DECAY, sea.params, weight, RATE_HZ)
lab = lab_checks(problem, design.gain, RATE_HZ)
print(f"check: stable {check['stable']}, certified {check['certified']}; lab: damping "
      f"{lab.min_damping_ratio:.3g}, out-of-band peak {lab.out_of_band_peak:.3g}, "
      f"max|z| at {RATE_HZ:g} Hz = {lab.sampled_spectral_radius:.6f}")

# The 10 s hand chirp (0 -> 5 Hz) through the Drake diagram, controller at RATE_HZ, saturated.
run = simulate_chirp(list(design.gain[0]), RATIO, rate_hz=RATE_HZ, params=sea.params,
                     speed_limit=spec.speed_limit)
print(f"Drake chirp: max |e| = {run.max_abs_error:.4g} N·m, max |omega_d| = "
      f"{run.max_abs_speed:.4g} rad/s (limit {spec.speed_limit:g}), stable {run.stable}")

"""Time the 10 s SEA chirp through the Drake diagram and through independent SciPy simulations.

Run: ``python benchmarks/bench_sea_chirp.py [--gain K1,K2] [--stiffness-ratio R] [--repeat N]``.

The SciPy references are built from the transfer-function algebra of
:mod:`hinfblocks.synthesis.models.sea.model` (not from the diagram):

* continuous controller: ``solve_ivp`` (RK45, rtol 1e-9) on the closed loop;
* 2 kHz sampled controller: exact sampled-data recursion (matrix exponential,
  the chirp taken first-order-hold between samples, ω_d held).

Prints wall times, real-time factors, the Drake/SciPy ratio and the largest
difference in max |e| (N·m), so speed is never bought with accuracy unseen.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from hinfblocks.blocks.sources import chirp_phase
from hinfblocks.diagrams.sea_loop import simulate_chirp
from hinfblocks.synthesis.models.sea.model import SeaParameters

DURATION = 10.0
RATE_HZ = 2000.0


def loop_matrices(gain, kd, params):
    """G1's realization and the loop law ω_d = a τ_h − b' φ_h.

    With τ_h = C x − K_s φ_h and e = −K_d φ_h − τ_h, ω_d = K1 τ_h + K2 e
    = (K1 − K2) τ_h − K2 K_d φ_h = a C x − (a K_s + K2 K_d) φ_h.
    """
    g1 = params.g1()
    ks = params.spring_stiffness
    k1, k2 = gain
    a = k1 - k2
    # ω_d = a τ_h − K2 K_d φ_h = a C x − (a K_s + K2 K_d) φ_h
    return g1.A, g1.B, g1.C, ks, a, a * ks + k2 * kd


def scipy_continuous(gain, kd, params):
    A, B, C, ks, a, b = loop_matrices(gain, kd, params)
    t_eval = np.arange(0.0, DURATION + 1e-12, 1.0 / RATE_HZ)

    def rhs(t, x):
        phi = np.sin(chirp_phase(t, 0.0, 5.0, DURATION))
        return A @ x + B[:, 0] * (a * (C @ x)[0] - b * phi)

    sol = solve_ivp(rhs, (0.0, DURATION), np.zeros(A.shape[0]), t_eval=t_eval, rtol=1e-9,
                    atol=1e-12, method="RK45")
    phi = np.sin(chirp_phase(sol.t, 0.0, 5.0, DURATION))
    tau_h = (C @ sol.y)[0] - ks * phi
    return -kd * phi - tau_h


def scipy_sampled(gain, kd, params):
    A, B, C, ks, a, b = loop_matrices(gain, kd, params)
    n, h = A.shape[0], 1.0 / RATE_HZ
    # Augmented exponential: states x, held input ω_d; only ω_d drives G1.
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n] = A, B[:, 0]
    E = expm(M * h)
    Ad, Bd = E[:n, :n], E[:n, n]
    t = np.arange(0.0, DURATION + 1e-12, h)
    phi = np.sin(chirp_phase(t, 0.0, 5.0, DURATION))
    x = np.zeros(n)
    error = np.empty_like(t)
    for k in range(t.size):
        tau_h = C[0] @ x - ks * phi[k]
        error[k] = -kd * phi[k] - tau_h
        omega_d = gain[0] * tau_h + gain[1] * error[k]
        x = Ad @ x + Bd * omega_d
    return error


def best_of(function, repeat):
    times, value = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        value = function()
        times.append(time.perf_counter() - start)
    return min(times), value


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gain", default="7.293,-370.63")
    parser.add_argument("--stiffness-ratio", type=float, default=0.6)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    gain = [float(v) for v in args.gain.split(",")]
    params = SeaParameters()
    kd = args.stiffness_ratio * params.spring_stiffness
    simulate_chirp(gain, args.stiffness_ratio, duration=0.1)  # warm-up (imports, first build)

    rows = []
    for label, rate, integrator, discrete, reference in [
        ("2 kHz, exact discrete plant (default)", RATE_HZ, "runge_kutta3", True, scipy_sampled),
        ("2 kHz ZOH + continuous plant, runge_kutta3", RATE_HZ, "runge_kutta3", False,
         scipy_sampled),
        ("2 kHz ZOH + continuous plant, runge_kutta2", RATE_HZ, "runge_kutta2", False,
         scipy_sampled),
        ("continuous controller, runge_kutta3", None, "runge_kutta3", False, scipy_continuous),
    ]:
        drake_time, result = best_of(lambda r=rate, i=integrator, d=discrete: simulate_chirp(
            gain, args.stiffness_ratio, rate_hz=r, duration=DURATION, integrator=i,
            discrete_plant=d), args.repeat)
        scipy_time, error = best_of(lambda f=reference: f(gain, kd, params), 1)
        rows.append((label, drake_time, DURATION / drake_time, scipy_time, scipy_time / drake_time,
                     abs(result.max_abs_error - np.max(np.abs(error)))))
    print(f"10 s chirp, K = {gain}, Z_d = {args.stiffness_ratio} K_s "
          f"(Drake: best of {args.repeat}, includes building the diagram and linearizing)")
    print(f"{'Drake loop':46s} {'Drake s':>8s} {'x real':>7s} {'SciPy s':>8s} {'SciPy/Drake':>11s} "
          f"{'|d max e| N·m':>13s}")
    for label, dt, factor, st, ratio, diff in rows:
        print(f"{label:46s} {dt:8.3f} {factor:7.1f} {st:8.3f} {ratio:11.1f} {diff:13.2e}")


if __name__ == "__main__":
    main()

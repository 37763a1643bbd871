"""Speed of the SEA static output-feedback designs: one design at 0.6 K_s and the Table 1 sweep.

Prints, per method, wall time, number of SDPs and the time inside Clarabel vs
in cvxpy (parameter substitution + retrieval), after one warm-up run that
compiles the cvxpy problems (they are cached per structure and re-solved with
Parameters). No chirp simulations.

    python benchmarks/bench_sof.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import time

from hinfblocks.synthesis.models.sea.problems import TABLE1_GAMMA, sea_problem
from hinfblocks.synthesis.sof.methods import sof_design


def run_one(method: str, ratio: float):
    start = time.perf_counter()
    result = sof_design(sea_problem(ratio), method, TABLE1_GAMMA[ratio])
    return time.perf_counter() - start, result


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args(argv)
    methods = ("paper", "refined", "full-frequency")
    for method in methods:  # warm-up: compile every problem structure once
        run_one(method, 0.6)
    print("one design at Z_d = 0.6 K_s (best of", args.repeat, "after warm-up)")
    print(f"{'method':<15}{'wall s':>9}{'SDPs':>6}{'Clarabel s':>12}{'cvxpy s':>9}"
          f"{'band peak':>12}")
    for method in methods:
        runs = [run_one(method, 0.6) for _ in range(args.repeat)]
        wall, result = min(runs, key=lambda r: r[0])
        s = result.solver_stats.summary()
        print(f"{method:<15}{wall:>9.3f}{s['n_sdp']:>6}{s['solver_time_s']:>12.3f}"
              f"{s['cvxpy_time_s']:>9.3f}{result.verified_value:>12.5g}")
    print("\nTable 1 sweep (10 rows, Z_d = 0.1 ... 1.0 K_s)")
    print(f"{'method':<15}{'wall s':>9}{'SDPs':>6}{'Clarabel s':>12}{'cvxpy s':>9}")
    for method in ("paper", "refined"):
        start = time.perf_counter()
        totals = [0, 0.0, 0.0]
        for ratio in sorted(TABLE1_GAMMA):
            _, result = run_one(method, ratio)
            s = result.solver_stats.summary()
            totals[0] += s["n_sdp"]
            totals[1] += s["solver_time_s"]
            totals[2] += s["cvxpy_time_s"]
        wall = time.perf_counter() - start
        print(f"{method:<15}{wall:>9.3f}{totals[0]:>6}{totals[1]:>12.3f}{totals[2]:>9.3f}")


if __name__ == "__main__":
    main()

"""COMPleib through the structured engine: multi-start nonsmooth static H∞, verified.

Prints, per problem, the verified γ of :func:`hinfblocks.synthesis.structured.structured_synthesis`
(a full static gain, ``--starts`` starts, seed ``--seed``), γ over the full-order optimum of our
projected LMIs (no static gain can beat the true full-order optimum; the LMIs' strictness margin
can put their value just above it), each start's value, the wall time, and with ``--reference``
the γ of today's two-step heuristic + refinement on the same problem and whether ours is lower,
equal (within 1e-6, or both zero to rounding) or higher; then the total and median time
(and the counts).

    python benchmarks/bench_structured.py [PATH] [--starts 4] [--seed 0] [--workers N]
        [--problems AC1,HE2] [--heuristic] [--reference]

(default PATH: ../shared/benchmarks/compleib/compleib_small.json beside the repository root)
"""

from __future__ import annotations

import argparse
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from contextlib import nullcontext

import numpy as np
from bench_compleib import DEFAULT, full_order_bound  # the same data and full-order bound

from hinfblocks.synthesis.errors import SynthesisError, VerificationError
from hinfblocks.synthesis.models.compleib import compleib_problem, load_compleib
from hinfblocks.synthesis.sof.refine import objective_floor, refined_synthesis
from hinfblocks.synthesis.sof.two_step import two_step_synthesis
from hinfblocks.synthesis.structured import structured_synthesis

#: γ values within this relative difference count as equal: the level-set peaks are accurate to
#: 1e-7 (``PEAK_RTOL``), and two gains at one optimum verify a few times that apart.
EQUAL_RTOL = 1e-6
#: Values below this fraction of the objective floor (1e-8 of the open-loop scale) are zero to
#: rounding (AC1's optimum): two of them are equal. Not the floor itself: on TF1 (an open loop
#: of scale 5e7) the floor is 0.49997, and the refinement stops at it while 0.38 exists.
ZERO_FRACTION = 1e-3


def reference_gamma(problem) -> float:
    """Today's method: the two-step heuristic, then the refinement."""
    try:
        return refined_synthesis(problem, two_step_synthesis(problem)).verified_value
    except SynthesisError:
        return float("nan")


def run_one(name, entry, args):
    problem = compleib_problem(entry)
    start = time.perf_counter()
    try:
        design = structured_synthesis(problem, starts=args.starts, seed=args.seed,
                                      heuristic=args.heuristic, executor=args.executor)
        gamma, starts = design.verified_value, [s.value for s in design.starts]
    except (SynthesisError, VerificationError) as error:
        gamma, starts = float("nan"), []
        print(f"{name}: {error}")
    wall = time.perf_counter() - start
    reference = reference_gamma(problem) if args.reference else float("nan")
    verdict = compared(gamma, reference, objective_floor(problem))
    bound = full_order_bound(entry)
    shown = " ".join(f"{v:.4g}" for v in starts)
    print(f"{name:<8}{problem.plant.n_states:>3}{gamma:>13.7g}{gamma / bound:>9.4f}"
          f"{reference:>13.7g}{verdict:>10}{wall:>8.2f}  {shown}", flush=True)
    return wall, verdict


def compared(gamma: float, reference: float, floor: float) -> str:
    """``lower``/``equal``/``higher`` than the reference (within :data:`EQUAL_RTOL`; both below
    :data:`ZERO_FRACTION` of the problem's objective floor count as equal), or ``""``."""
    if not (np.isfinite(gamma) and np.isfinite(reference)):
        return ""
    if max(gamma, reference) <= ZERO_FRACTION * floor or \
            abs(gamma - reference) <= EQUAL_RTOL * reference:
        return "equal"
    return "lower" if gamma < reference else "higher"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("path", nargs="?", default=str(DEFAULT))
    parser.add_argument("--starts", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=None,
                        help="run each design's starts on one pool of this many processes")
    parser.add_argument("--problems", default=None, help="comma-separated names (default all)")
    parser.add_argument("--heuristic", action="store_true",
                        help="add a start at the two-step LMI heuristic's gain (slow)")
    parser.add_argument("--reference", action="store_true",
                        help="also run the two-step heuristic + refinement (slow)")
    args = parser.parse_args(argv)
    problems = load_compleib(args.path)["problems"]
    names = args.problems.split(",") if args.problems else list(problems)
    print(f"{'problem':<8}{'n':>3}{'γ':>13}{'γ/full':>9}{'reference':>13}{'vs ref':>10}"
          f"{'wall s':>8}  starts")
    # one pool for the sweep (a pool per design would pay its start-up on every problem)
    with ProcessPoolExecutor(args.workers) if args.workers else nullcontext() as pool:
        args.executor = pool
        rows = [run_one(name, problems[name], args) for name in names]
    walls = [wall for wall, _ in rows]
    print(f"\ntotal {sum(walls):.1f} s, median {statistics.median(walls):.2f} s per problem")
    if args.reference:
        counts = {k: sum(v == k for _, v in rows) for k in ("lower", "equal", "higher")}
        print("against the reference: " + ", ".join(f"{n} {k}" for k, n in counts.items()))


if __name__ == "__main__":
    main()

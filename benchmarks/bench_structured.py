"""COMPleib through the structured engine: multi-start nonsmooth static H∞, verified.

Prints, per problem, the verified γ of :func:`hinfblocks.synthesis.structured.structured_synthesis`
(a full static gain, ``--starts`` starts, seed ``--seed``), γ over the full-order optimum of our
projected LMIs (no static gain can beat the true full-order optimum; the LMIs' strictness margin
can put their value just above it), each start's value, the wall time, and with ``--reference``
the γ of today's two-step heuristic + refinement on the same problem; then the total and median
time.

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

from bench_compleib import DEFAULT, full_order_bound  # the same data and full-order bound

from hinfblocks.synthesis.errors import SynthesisError, VerificationError
from hinfblocks.synthesis.models.compleib import compleib_problem, load_compleib
from hinfblocks.synthesis.sof.refine import refined_synthesis
from hinfblocks.synthesis.sof.two_step import two_step_synthesis
from hinfblocks.synthesis.structured import structured_synthesis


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
    bound = full_order_bound(entry)
    shown = " ".join(f"{v:.4g}" for v in starts)
    print(f"{name:<8}{problem.plant.n_states:>3}{gamma:>12.6g}{gamma / bound:>9.4f}"
          f"{reference:>12.6g}{wall:>8.2f}  {shown}", flush=True)
    return wall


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
    print(f"{'problem':<8}{'n':>3}{'γ':>12}{'γ/full':>9}{'reference':>12}{'wall s':>8}  starts")
    # one pool for the sweep (a pool per design would pay its start-up on every problem)
    with ProcessPoolExecutor(args.workers) if args.workers else nullcontext() as pool:
        args.executor = pool
        walls = [run_one(name, problems[name], args) for name in names]
    print(f"\ntotal {sum(walls):.1f} s, median {statistics.median(walls):.2f} s per problem")


if __name__ == "__main__":
    main()

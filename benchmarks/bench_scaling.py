"""Structured H∞ design time against state dimension on seeded mass–spring–damper chains.

For n = 2N states (:func:`hinfblocks.synthesis.models.chain.mass_spring_chain`: force on the last
mass, positions of the first and middle masses measured), prints the verified γ and the wall time
of a static gain and of a second-order controller by
:func:`~hinfblocks.synthesis.structured.structured_synthesis` (``--starts`` starts).

    python benchmarks/bench_scaling.py [--states 10,20,50,100] [--starts 2] [--no-dynamic]
"""

from __future__ import annotations

import argparse
import time

from hinfblocks.synthesis.models.chain import mass_spring_chain
from hinfblocks.synthesis.sof.methods import sof_problem
from hinfblocks.synthesis.structured import fixed_order, structured_synthesis


def timed(problem, structure, starts: int):
    start = time.perf_counter()
    design = structured_synthesis(problem, structure, starts=starts)
    return design.verified_value, time.perf_counter() - start, design.certified


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", default="10,20,50,100")
    parser.add_argument("--starts", type=int, default=2)
    parser.add_argument("--no-dynamic", action="store_true", help="static gains only")
    args = parser.parse_args(argv)
    print(f"{'n':>4}{'static γ':>12}{'s':>8}{'cert':>6}{'order-2 γ':>12}{'s':>8}{'cert':>6}")
    for n in (int(v) for v in args.states.split(",")):
        # The chain's slowest mode decays at ~1e-4 1/s against |A| ~ 300: even its open loop
        # is destabilized by a 3e-7 relative perturbation of A, so no perturbation margin is
        # asked (min_margin=0); stability with the engine's floor only (decay 0).
        problem = sof_problem(mass_spring_chain(n // 2), ("z", "w"), decay=0.0, min_margin=0.0)
        static = timed(problem, None, args.starts)
        dynamic = (float("nan"), float("nan"), False) if args.no_dynamic else \
            timed(problem, fixed_order(2, 1, 2), args.starts)
        print(f"{n:>4}{static[0]:>12.6g}{static[1]:>8.2f}{static[2]!s:>6}"
              f"{dynamic[0]:>12.6g}{dynamic[1]:>8.2f}{dynamic[2]!s:>6}", flush=True)


if __name__ == "__main__":
    main()

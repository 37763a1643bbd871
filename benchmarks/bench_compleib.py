"""COMPleib: static output-feedback H∞ by the SEA paper's machinery, per problem.

Prints, per problem, the verified H∞ norm of the paper heuristic's gain (full
frequency, eq. 32) and of the refined gain, the full-order optimum from our
projected LMIs (:class:`hinfblocks.synthesis.hinf.projected.ProjectedLmis`, γ minimized
in one SDP; no static gain can do better than the true full-order optimum), the
published HIFOO / hinfstruct γ where the file gives one, wall time and SDP count.
The LMIs carry a strictness margin, so on badly scaled data their γ can come out
above the true optimum: a full-order value above our verified static γ is marked
``*`` (the static γ, checked by level sets, is the trustworthy number there).

    python benchmarks/bench_compleib.py [PATH]

(default PATH: ../shared/benchmarks/compleib/compleib_small.json beside the repository root)
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from hinfblocks.synthesis.errors import SynthesisError
from hinfblocks.synthesis.hinf.projected import ProjectedLmis
from hinfblocks.synthesis.hinf.standard_form import StandardForm
from hinfblocks.synthesis.models.compleib import compleib_plant, compleib_problem, load_compleib
from hinfblocks.synthesis.sof.refine import refined_synthesis
from hinfblocks.synthesis.sof.two_step import two_step_synthesis

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROOT.parent / "shared" / "benchmarks" / "compleib" / "compleib_small.json"


def full_order_bound(entry) -> float:
    """γ_opt of the full-order projected LMIs (no controller reconstruction needed)."""
    form = StandardForm.from_plant(compleib_plant(entry), None, ("z", "w"), "y", "u")
    try:
        return ProjectedLmis(form).minimize_gamma("COMPleib full-order bound").gamma
    except SynthesisError:
        return float("nan")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("path", nargs="?", default=str(DEFAULT))
    args = parser.parse_args(argv)
    data = load_compleib(args.path)
    published = data.get("published_sof_hinf", {})
    print(f"{'problem':<8}{'n':>3}{'paper γ':>12}{'refined γ':>12}{'full-order':>12}"
          f"{'HIFOO':>10}{'hinfstruct':>11}{'wall s':>8}{'SDPs':>6}")
    successes = 0
    for name, entry in data["problems"].items():
        start = time.perf_counter()
        problem = compleib_problem(entry)
        try:
            paper = two_step_synthesis(problem)
            refined = refined_synthesis(problem, paper)
            paper_gamma, gamma = paper.verified_value, refined.verified_value
            sdps = refined.solver_stats.n_sdp
            successes += 1
        except SynthesisError as error:
            paper_gamma = gamma = float("nan")
            sdps = 0
            print(f"{name}: {error}")
        wall = time.perf_counter() - start
        ref = published.get(name, {})
        bound = full_order_bound(entry)
        mark = "*" if bound > gamma else " "
        print(f"{name:<8}{problem.plant.n_states:>3}{paper_gamma:>12.5g}{gamma:>12.5g}"
              f"{bound:>11.5g}{mark}{ref.get('HIFOO', float('nan')):>10.5g}"
              f"{ref.get('hinfstruct', float('nan')):>11.5g}{wall:>8.2f}{sdps:>6}", flush=True)
    print(f"\nstabilizing verified gains: {successes}/{len(data['problems'])}")


if __name__ == "__main__":
    main()

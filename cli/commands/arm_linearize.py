"""``hinfblocks arm linearize``: the arm's LPV model, its LFT in r, the approximation's error.

JSON keys (public):

* ``form`` — ``"approximate"`` (the paper's eq. 3, :math:`\\det M \\approx ac`) or ``"exact"``;
* ``parameters`` — ``{"a", "b", "c"}`` in kg·m²;
* ``delta_size`` — the size :math:`k` of :math:`\\Delta = r I_k`; ``repetitions`` — ``{"r": k}``;
* ``lpv`` — ``A`` and ``B`` at ``r = -1, 0, 1`` (``B_at_r``, keyed by the value as text),
  from the CasADi linearization;
* ``lft`` — the parameter-channel blocks of eq. (5): ``A``, ``B_2``, ``B_r``, ``C_r``,
  ``D_rr``, ``D_r2`` (nested lists, rows first);
* ``lft_check_max_rel_error`` — worst relative Frobenius error of the LFT against the
  LPV model at 20 seeded random ``r``;
* ``approx_max_rel_error`` — :math:`\\max_{|r| \\le 1} \\lVert B_{\\text{approx}}(r) - B(r)\\rVert_2
  / \\lVert B(r) \\rVert_2` on a 2001-point grid, ``approx_argmax_r`` where it occurs, and
  ``approx_error_closed_form`` :math:`= b^2/(ac)`.
"""

from __future__ import annotations

import numpy as np

from ...synthesis.lpv.lft import check_lft
from ...synthesis.models.arm.model import ArmParameters
from ...synthesis.models.arm.plant import N_STATES, approximation_error, arm_lft, arm_lpv

#: Values of r at which the LPV input matrix is printed.
SHOWN_R = (-1.0, 0.0, 1.0)


def _rows(matrix) -> list:
    """Nested lists of a matrix, with -0.0 printed as 0.0."""
    return (np.asarray(matrix, dtype=float) + 0.0).tolist()


def run(args) -> dict:
    params = ArmParameters(args.a, args.b, args.c)
    lpv, lft = arm_lpv(args.exact, params), arm_lft(args.exact, params)
    blocks = lft.state_space_blocks(N_STATES)
    error = approximation_error(params)
    return {
        "form": "exact" if args.exact else "approximate",
        "parameters": {"a": params.a, "b": params.b, "c": params.c},
        "delta_size": lft.delta_size,
        "repetitions": lft.repetitions,
        "lpv": {"A": _rows(lpv.matrices(r=0.0)["A"]),
                "B_at_r": {f"{r:g}": _rows(lpv.matrices(r=r)["B"]) for r in SHOWN_R}},
        "lft": {"A": _rows(blocks["A"]), "B_2": _rows(blocks["B"]),
                "B_r": _rows(blocks["B_r"]), "C_r": _rows(blocks["C_r"]),
                "D_rr": _rows(blocks["D_rr"]), "D_r2": _rows(blocks["D_ru"])},
        "lft_check_max_rel_error": check_lft(lft, lambda v: lpv.system_matrix(v),
                                             what="the arm LPV"),
        "approx_max_rel_error": error["max_rel_error"],
        "approx_argmax_r": error["argmax_r"],
        "approx_error_closed_form": error["closed_form"],
    }


def _matrix(name: str, rows) -> list[str]:
    text = np.array2string(np.asarray(rows), precision=6, suppress_small=True,
                           floatmode="maxprec")
    return [f"  {name}:"] + ["    " + line for line in text.splitlines()]


def format_summary(summary: dict) -> str:
    p = summary["parameters"]
    lines = [
        f"Two-link direct-drive arm, {summary['form']} LPV model in r = cos(theta2 - theta1) "
        f"(a = {p['a']:g}, b = {p['b']:g}, c = {p['c']:g} kg·m^2)",
        "LPV: " + ("CasADi Jacobians of eq. (1) along theta_e = (0, -acos r), tau_e = 0"
                   if summary["form"] == "exact" else "eq. (3), B = [0; adj M(r) / (ac)]"),
        *_matrix("A", summary["lpv"]["A"]),
    ]
    for r, B in summary["lpv"]["B_at_r"].items():
        lines += _matrix(f"B(r = {r})", B)
    lines.append(f"LFT F_u(P, r I_{summary['delta_size']}) = S22 + S21 r (I - S11 r)^-1 S12, "
                 f"Delta size {summary['delta_size']}:")
    for name, rows in summary["lft"].items():
        lines += _matrix(name, rows)
    lines += [
        f"  LFT vs LPV at random r: max relative error {summary['lft_check_max_rel_error']:.2e}",
        "Paper's approximation det M ~ ac (eq. 3) against the exact B(r):",
        f"  max |r|<=1 ||B_approx - B||_2 / ||B||_2 = {summary['approx_max_rel_error']:.6f} "
        f"at r = {summary['approx_argmax_r']:g} (closed form b^2/(ac) = "
        f"{summary['approx_error_closed_form']:.6f})",
    ]
    return "\n".join(lines)


def register(groups) -> None:
    parser = groups["arm"].add_parser(
        "linearize", help="the arm's LPV model, its LFT in r and the approximation error",
        description="Linearize eq. (1) about (theta_e, 0) with CasADi, write the result as an "
                    "LPV model in r = cos(theta2 - theta1) and as an upper LFT in r (eqs. 2-6), "
                    "and measure the paper's approximation det M ~ ac.",
    )
    parser.add_argument("--exact", action="store_true",
                        help="the exact B(r) = [0; M(r)^-1] instead of the paper's approximation")
    parser.add_argument("--a", type=float, default=ArmParameters().a,
                        help=f"kg·m^2 (default {ArmParameters().a:g})")
    parser.add_argument("--b", type=float, default=ArmParameters().b,
                        help=f"kg·m^2 (default {ArmParameters().b:g})")
    parser.add_argument("--c", type=float, default=ArmParameters().c,
                        help=f"kg·m^2 (default {ArmParameters().c:g})")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run, format=format_summary)

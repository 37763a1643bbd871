"""Entry point of the ``hinfblocks`` console script.

Subcommands live in small modules; each exposes ``register(groups)``, where
``groups`` maps a command group (``"sea"``, ``"arm"``, ``"reproduce"``) to an
argparse sub-parser collection. A subcommand's handler returns a JSON-ready
dict; ``--json`` prints it as one JSON object, otherwise the subcommand's
``format`` function turns it into a human table.

``hinfblocks reproduce`` with no target runs every registered reproduction in
turn (both papers) into one output folder.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys

#: Modules that add subcommands, in the order their help is listed.
SUBCOMMAND_MODULES = [
    "hinfblocks.cli.commands.sea_simulate",
    "hinfblocks.cli.commands.sea_design",
    "hinfblocks.cli.reports.reproduce_sea",
    "hinfblocks.cli.commands.arm_linearize",
    "hinfblocks.cli.commands.arm_design",
    "hinfblocks.cli.reports.reproduce_arm",
]

GROUPS = {
    "sea": "the cable-driven series elastic actuator (Yu & Zou 2019)",
    "arm": "the two-link direct-drive arm (Yu & Chen 2002)",
    "reproduce": "reproduce the papers' results with our controllers (Markdown + JSON + PNG)",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hinfblocks",
        description="Robust-control design and simulation for SEAs and manipulators on Drake.",
    )
    top = parser.add_subparsers(dest="group", metavar="{" + ",".join(GROUPS) + "}")
    top.required = True
    groups = {}
    for name, help_text in GROUPS.items():
        group_parser = top.add_parser(name, help=help_text, description=help_text)
        sub = group_parser.add_subparsers(dest="command", metavar="COMMAND")
        sub.required = name != "reproduce"
        if name == "reproduce":
            group_parser.add_argument("--out", default="results",
                                      help="output folder (default: ./results)")
            group_parser.add_argument("--json", action="store_true",
                                      help="print one JSON object instead of tables")
            group_parser.set_defaults(func=None)
        groups[name] = sub
    for module in SUBCOMMAND_MODULES:
        importlib.import_module(module).register(groups)
    parser.set_defaults(reproductions=groups["reproduce"].choices)
    return parser


def _run_all_reproductions(args) -> tuple[dict, str]:
    """``hinfblocks reproduce`` with no target: every reproduction, one after another."""
    results, texts = {}, []
    for name, sub_parser in args.reproductions.items():
        sub_args = sub_parser.parse_args(["--out", args.out])
        result = sub_args.func(sub_args)
        results[name] = result
        texts.append(sub_args.format(result))
    return results, "\n\n".join(texts)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.group == "reproduce" and args.func is None:
            result, text = _run_all_reproductions(args)
        else:
            result = args.func(args)
            text = None if args.json else args.format(result)
    except (ValueError, RuntimeError) as error:
        print(f"hinfblocks: error: {error}", file=sys.stderr)
        return 2
    try:
        print(json.dumps(result) if args.json else text)
    except BrokenPipeError:  # the reader (e.g. `| head`) closed the pipe: not an error
        sys.stderr.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())

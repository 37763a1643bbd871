"""Entry point of the ``hinfblocks`` console script.

Subcommands live in small modules; each exposes ``register(groups)``, where
``groups`` maps a command group (``"sea"``, ``"arm"``, ``"reproduce"``) to an
argparse sub-parser collection. A subcommand's handler returns a JSON-ready
dict; ``--json`` prints it as one JSON object, otherwise the subcommand's
``format`` function turns it into a human table.

``hinfblocks reproduce`` with no target runs every registered reproduction in
turn (both papers) into one output folder.

The contract of every command: a failure (bad arguments, unreadable or
unwritable files, malformed input files, a solver or verification failure)
prints one line ``hinfblocks: error: ...`` on stderr and exits with status 2,
never a traceback; an interruption (Ctrl-C) prints one line and exits with
status 130. Output paths are checked before the work starts and written
atomically (:mod:`hinfblocks.cli.output`), so a failed run leaves no files.
``--json`` output is strict JSON (no NaN or Infinity).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ..synthesis.errors import SynthesisError
from .output import OutputFiles, strict_json

#: Modules that add subcommands, in the order their help is listed.
SUBCOMMAND_MODULES = [
    "hinfblocks.cli.commands.sea_simulate",
    "hinfblocks.cli.commands.sea_design",
    "hinfblocks.cli.reports.reproduce_sea",
    "hinfblocks.cli.commands.arm_linearize",
    "hinfblocks.cli.commands.arm_design",
    "hinfblocks.cli.reports.reproduce_arm",
    "hinfblocks.cli.reports.reproduce_urdf",
]

GROUPS = {
    "sea": "the cable-driven series elastic actuator (Yu & Zou 2019)",
    "arm": "the two-link direct-drive arm (Yu & Chen 2002)",
    "reproduce": "reproduce the papers' results with our controllers (Markdown + JSON + PNG)",
}


#: Exit status of a failed command (argparse's own for bad arguments).
EXIT_FAILURE = 2
#: Exit status of an interrupted command (128 + SIGINT, the shell's convention).
EXIT_INTERRUPTED = 130

#: The errors a command reports as one line: bad input (ValueError, TypeError,
#: KeyError from malformed files), file-system failures (OSError) and solver or
#: verification failures (SynthesisError, a RuntimeError).
REPORTED_ERRORS = (ValueError, TypeError, KeyError, OSError, RuntimeError, SynthesisError)


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr (exit status 2), usage aside."""

    def error(self, message: str):
        self.exit(EXIT_FAILURE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def error_text(error: BaseException) -> str:
    """One line for ``error``: an OSError names its file and reason, others their message."""
    if isinstance(error, OSError) and error.strerror:
        where = error.filename if error.filename is not None else ""
        text = f"{where}: {error.strerror}" if where else error.strerror
    elif isinstance(error, KeyError):
        text = f"missing key {error.args[0]!r}" if error.args else "missing key"
    else:
        text = str(error) or type(error).__name__
    return " ".join(text.split())


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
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
    """``hinfblocks reproduce`` with no target: every reproduction, one after another.

    Every reproduction's output files are checked before the first one starts.
    """
    results, texts = {}, []
    runs = {name: sub_parser.parse_args(["--out", args.out])
            for name, sub_parser in args.reproductions.items()}
    for sub_args in runs.values():
        OutputFiles(sub_args.out, getattr(sub_args, "output_names", ()))
    for name, sub_args in runs.items():
        result = sub_args.func(sub_args)
        results[name] = result
        texts.append(sub_args.format(result))
    return results, "\n\n".join(texts)


def _run(args) -> tuple[dict, str | None]:
    if args.group == "reproduce" and args.func is None:
        return _run_all_reproductions(args)
    result = args.func(args)
    return result, None if args.json else args.format(result)


def main(argv: list[str] | None = None) -> int:
    """Run the command line on ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    args = build_parser().parse_args(argv)  # a bad argument: one line, SystemExit(2)
    try:
        result, text = _run(args)
        output = strict_json(result) if args.json else text
    except KeyboardInterrupt:
        print("hinfblocks: interrupted; no output files were written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except REPORTED_ERRORS as error:
        print(f"hinfblocks: error: {error_text(error)}", file=sys.stderr)
        return EXIT_FAILURE
    except Exception as error:  # a bug, but the contract still holds: one line, status 2
        print(f"hinfblocks: internal error ({type(error).__name__}): {error_text(error)}",
              file=sys.stderr)
        return EXIT_FAILURE
    try:
        print(output)
    except BrokenPipeError:  # the reader (e.g. `| head`) closed the pipe: not an error
        sys.stderr.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())

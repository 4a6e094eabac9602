"""The ``ssomotion`` command: one sub-command per job.

Each sub-command lives in ``ssomotion/commands/<name>.py`` and exposes
``register(subparsers)``, which adds its parser and sets ``func(args) -> int``.
User errors (:class:`~ssomotion.errors.SSOMotionError`) print one line on stderr and exit
with code 2; Ctrl-C exits with 130 and leaves no partial output (writers are atomic).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from ssomotion.errors import SSOMotionError

#: Command modules, in the order ``ssomotion --help`` lists them.
COMMAND_MODULES = (
    "demo",
    "scene",
    "triplane",
    "semantics",
    "data",
    "body",
    "train",
    "synthesize",
    "export",
    "evaluate",
    "view",
    "cost",
    "bench",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ssomotion", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"ssomotion.commands.{name}")
        except ModuleNotFoundError as e:
            if e.name == f"ssomotion.commands.{name}":
                continue  # command not built yet
            raise
        module.register(sub)
    return parser


class _OneLineFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        return f"{record.levelname.lower()}: {record.getMessage()}"


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:
        # argparse gives a positional list that follows options nothing (`evaluate merge -o
        # OUT a b`): sub-commands with such a list (``trailing_positionals``) take the rest.
        dest = getattr(args, "trailing_positionals", None)
        if dest is None or any(e.startswith("-") for e in extra):
            parser.error(f"unrecognized arguments: {' '.join(extra)}")
        setattr(args, dest, list(getattr(args, dest) or []) + extra)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_OneLineFormatter())
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, handlers=[handler], force=True)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except SSOMotionError as e:
        print(f"ssomotion {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ssomotion {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())

"""The ``uasnav`` command: thin. It parses arguments and calls library functions.

Each subpackage contributes its subcommands through a ``commands.register(subparsers)``
function, so this file never grows with the features. User mistakes (any
:class:`~uasnav.errors.UasnavError`) print one line on stderr and exit with code 2; no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

from uasnav import __version__
from uasnav.errors import UasnavError

# Modules that each define register(subparsers: argparse._SubParsersAction) -> None.
COMMAND_MODULES: tuple[str, ...] = (
    "uasnav.world.commands",
    "uasnav.sim.commands",
    "uasnav.vision.commands",
    "uasnav.agent.commands",
    "uasnav.missions.commands",
)

EXIT_USER_ERROR = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        # argparse already exits 2; keep its one-line format but name the program.
        self.print_usage(sys.stderr)
        self.exit(EXIT_USER_ERROR, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="uasnav",
        description="SITL multirotor simulator and GPS-denied visual navigation agent.",
    )
    parser.add_argument("--version", action="version", version=f"uasnav {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv for debug)")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for module_name in COMMAND_MODULES:
        module = importlib.import_module(module_name)
        module.register(subparsers)
    return parser


def _configure_logging(verbosity: int) -> None:
    level = logging.WARNING if verbosity <= 0 else logging.INFO if verbosity == 1 else logging.DEBUG
    logging.basicConfig(level=level, format="%(asctime)s %(levelname)s %(name)s: %(message)s")


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None or not hasattr(args, "handler"):
        parser.print_help()
        return EXIT_USER_ERROR
    _configure_logging(args.verbose)
    try:
        result = args.handler(args)
    except UasnavError as error:
        print(f"uasnav: error: {error}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("uasnav: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # Output piped into a reader that stopped (``| head``): not an error of the command.
        sys.stderr.close()
        return 0
    return int(result or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

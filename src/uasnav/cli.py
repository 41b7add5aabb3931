"""The ``uasnav`` command: thin. It parses arguments and calls library functions.

Each subpackage contributes its subcommands through a ``commands.register(subparsers)``
function, so this file never grows with the features. User mistakes print one line on stderr
and exit with code 2, with no traceback, for every subcommand alike: any
:class:`~uasnav.errors.UasnavError`, and a pydantic ``ValidationError`` from a config record
built out of command-line values (named by the option that carried the value, e.g.
``--camera-rate``).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import math
import signal
import sys
from collections.abc import Callable, Sequence
from typing import Any

from pydantic import ValidationError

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


def number_argument(requirement: str, accept: Callable[[float], bool]) -> Callable[[str], float]:
    """An argparse ``type``: a number that ``accept`` takes (NaN never), else one line
    ``<requirement>, got '<text>'`` (exit 2, as every refused option)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if math.isnan(value) or not accept(value):
            raise argparse.ArgumentTypeError(f"{requirement}, got {text!r}")
        return value

    return parse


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


def _one_line(text: str) -> str:
    """The message on one line (a multi-line message would read as several errors)."""
    return "; ".join(line.strip() for line in text.splitlines() if line.strip()) or "(no message)"


def _chosen_parser(parser: argparse.ArgumentParser, args: argparse.Namespace) -> argparse.ArgumentParser:
    """The (sub)parser that parsed the chosen subcommand, e.g. the one of ``uasnav world build``."""
    current = parser
    for _ in range(8):  # subcommands nest two deep; bounded anyway
        subparsers = [a for a in current._actions if isinstance(a, argparse._SubParsersAction)]
        if not subparsers:
            break
        chosen = getattr(args, subparsers[0].dest or "", None)
        if chosen not in subparsers[0].choices:
            break
        current = subparsers[0].choices[chosen]
    return current


def _option_for(parser: argparse.ArgumentParser, field: str) -> str | None:
    """The option whose value became config field ``field`` (``camera_rate_hz`` <- ``--camera-rate``)."""
    best: tuple[int, str] | None = None
    for action in parser._actions:
        dest = action.dest
        if not action.option_strings or not dest or dest == "help":
            continue
        matches = field == dest or field.startswith(dest + "_")  # the field may add a unit suffix
        if matches and (best is None or len(dest) > best[0]):
            best = (len(dest), max(action.option_strings, key=len))
    return best[1] if best is not None else None


def validation_error_line(error: ValidationError, parser: argparse.ArgumentParser) -> str:
    """A config ``ValidationError`` raised from CLI values, as one line naming the options."""
    problems = []
    for item in error.errors():
        loc = [str(part) for part in item["loc"]]
        option = _option_for(parser, loc[-1]) if loc else None
        name = option or f"{error.title}.{'.'.join(loc) or '<root>'}"
        got: Any = item.get("input")
        shown = repr(got)
        problems.append(f"{name}: {item['msg']}" + (f" (got {shown})" if len(shown) <= 80 else ""))
    return f"{parser.prog}: " + "; ".join(problems)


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
        print(f"uasnav: error: {_one_line(str(error))}", file=sys.stderr)
        return EXIT_USER_ERROR
    except ValidationError as error:
        # A config record built directly from command-line values (SimConfig, SweepSpec, ...).
        line = validation_error_line(error, _chosen_parser(parser, args))
        print(f"uasnav: error: {_one_line(line)}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt as interrupt:
        # Ctrl-C, or SIGINT/SIGTERM turned into SignalInterrupt while a command was starting.
        signum = getattr(interrupt, "signum", signal.SIGINT)
        print(f"uasnav: interrupted ({signal.Signals(signum).name})", file=sys.stderr)
        return 128 + int(signum)
    except BrokenPipeError:
        # Output piped into a reader that stopped (``| head``): not an error of the command.
        sys.stderr.close()
        return 0
    return int(result or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

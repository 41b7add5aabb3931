"""`uasnav` subcommands contributed by `uasnav.sim` (thin: parse, call the library)."""

from __future__ import annotations

import argparse
from typing import Any


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    """Add this subpackage's subcommands to the `uasnav` parser."""

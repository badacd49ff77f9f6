"""Command-line helpers shared by the subcommands and the studies (no other imports): argparse
``type`` checks and the one form of an error line.

Kept out of :mod:`spvmpi.cli` so that library modules (e.g. :mod:`spvmpi.studies.bench`) can
validate their options without depending on the command line.
"""
from __future__ import annotations

import argparse
import math


def at_least(kind, lowest, strict: bool = False):
    """An argparse ``type``: a number of ``kind`` (int or float) that is >= ``lowest`` (> with
    ``strict``); a bad value exits with status 2 and a message naming the option and range."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
        if not (value > lowest if strict else value >= lowest):
            raise argparse.ArgumentTypeError(
                f"{text} is out of range: must be {'>' if strict else '>='} {lowest:g}")
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
        return value
    return parse


def print_error(message: str) -> None:
    """The one form of a user-facing failure of every subcommand: ``error: <message>`` on one
    line of stderr (the caller returns exit status 2 or 3; spvmpi.cli)."""
    import sys

    print(f"error: {' '.join(str(message).split())}", file=sys.stderr)

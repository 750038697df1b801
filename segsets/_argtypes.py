"""argparse value types shared by the segsets commands: one message style, one place.

Each converter raises :class:`argparse.ArgumentTypeError` naming the option, what was expected
and what was given, which the parser turns into one line and exit status 2.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

__all__ = ["horizon", "nonneg_int", "number", "positive_int"]


def positive_int(name: str) -> Callable[[str], int]:
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: expected a positive integer, got "
                                             f"{text!r}") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"{name}: expected a positive integer, got {v}")
        return v
    return conv


def nonneg_int(name: str) -> Callable[[str], int]:
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: expected an integer >= 0, got "
                                             f"{text!r}") from None
        if v < 0:
            raise argparse.ArgumentTypeError(f"{name}: expected an integer >= 0, got {v}")
        return v
    return conv


def number(name: str, *, positive: bool) -> Callable[[str], float]:
    """A finite float, ``> 0`` when ``positive`` else ``>= 0``."""
    bound = "> 0" if positive else ">= 0"

    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: expected a number {bound}, got {text!r}"
                                             ) from None
        if not (math.isfinite(v) and (v > 0 if positive else v >= 0)):
            raise argparse.ArgumentTypeError(f"{name}: expected a finite number {bound}, got "
                                             f"{text}")
        return v
    return conv


def horizon(text: str) -> str | int:
    """``--horizon``: a positive integer or ``auto``."""
    return "auto" if text == "auto" else positive_int("--horizon")(text)

"""argparse value types shared by the segsets commands: one message style, one place.

Each converter raises :class:`argparse.ArgumentTypeError` naming the option, what was expected
and what was given, which the parser turns into one line and exit status 2.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

from segsets.errors import ParameterError
from segsets.limits import check_magnitude

__all__ = ["horizon", "nonneg_int", "number", "positive_int", "probability"]

#: digits beyond which an integer argument is refused before it is converted (int("9"*5000)
#: is slow and no count segsets accepts has more than a few digits)
_MAX_DIGITS = 30


def positive_int(
    name: str, *, limit: int | None = None, why: str = "see segsets.limits"
) -> Callable[[str], int]:
    """A positive integer, at most ``limit`` when given (the message says ``why``).

    Parameters
    ----------
    name : str
        Option name used in the messages (``--runs``).
    limit : int, optional, keyword-only
        Largest value accepted.
    why : str, keyword-only
        Reason for the limit, said when it is exceeded.
    """

    def conv(text: str) -> int:
        v = _int(text, f"{name}: expected a positive integer")
        if v < 1:
            raise argparse.ArgumentTypeError(f"{name}: expected a positive integer, got {v}")
        if limit is not None and v > limit:
            raise argparse.ArgumentTypeError(f"{name}: {v} exceeds the limit {limit} ({why})")
        return v

    return conv


def _int(text: str, expected: str) -> int:
    """``int(text)``, refusing absurdly long digit strings before converting them."""
    try:
        if len(text.strip()) > _MAX_DIGITS:
            raise ValueError
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{expected}, got {_short(text)}") from None


def _short(text: str) -> str:
    return repr(text) if len(text) <= 40 else repr(text[:37] + "...")


def nonneg_int(name: str) -> Callable[[str], int]:
    def conv(text: str) -> int:
        v = _int(text, f"{name}: expected an integer >= 0")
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
            raise argparse.ArgumentTypeError(
                f"{name}: expected a number {bound}, got {_short(text)}"
            ) from None
        if not (math.isfinite(v) and (v > 0 if positive else v >= 0)):
            raise argparse.ArgumentTypeError(
                f"{name}: expected a finite number {bound}, got {_short(text)}"
            )
        try:
            return check_magnitude(name, v)
        except ParameterError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return conv


def probability(name: str) -> Callable[[str], float]:
    """A number in the open interval (0, 1) (a tail probability such as γ); NaN is refused."""

    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{name}: expected a number in (0, 1), got {_short(text)}"
            ) from None
        if not 0.0 < v < 1.0:  # NaN fails this comparison too
            raise argparse.ArgumentTypeError(
                f"{name}: expected a number in the open interval (0, 1), got {_short(text)}"
            )
        return v

    return conv


def horizon(text: str) -> str | int:
    """``--horizon``: a positive integer at most MAX_HORIZON, or ``auto``."""
    from segsets.limits import check_horizon

    if text == "auto":
        return "auto"
    v = _int(text, "--horizon: expected a positive integer or 'auto'")
    try:
        return check_horizon(v, name="--horizon")
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None

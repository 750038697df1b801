"""The axes of the campaign spec language: their TOML forms, domains and registry.

A scalar axis (``rho``, ``lam``, ``horizon``, ``q_scale``, ``r_scale``, or one added with
:func:`register_axis`) is read from a number, a list, ``{linspace = [lo, hi, n]}``,
``{geomspace = [lo, hi, n]}`` or (integers) ``{range = [lo, hi(, step)]}``. Each form's count
is known before any value is made, so the cell limit is checked without allocating. See
:mod:`segsets.campaign` for the whole spec.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from segsets._validate import as_int
from segsets.errors import SegsetsError

__all__ = ["Axis", "CampaignError", "axis_values", "register_axis"]


class CampaignError(SegsetsError, ValueError):
    """A campaign spec is malformed or asks for an impossible cell; or the cluster is unusable."""


CampaignError.__module__ = "segsets.campaign"  # its public home (messages, doctests, pickling)


def _num(where: str, x: Any) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise CampaignError(f"{where}: expected a finite number, got {x!r}")
    return float(x)


def _span(where: str, raw: Any, *, count: bool) -> tuple[float, float, int]:
    """``[lo, hi, n]`` (``count``) or ``[lo, hi]``, refusing empty and reversed ranges."""
    want = 3 if count else 2
    if not isinstance(raw, list) or len(raw) != want:
        form = "[lo, hi, n]" if count else "[lo, hi]"
        raise CampaignError(f"{where}: expected {form}, got {raw!r}")
    lo, hi = _num(where, raw[0]), _num(where, raw[1])
    n = as_int(where, raw[2], error=CampaignError) if count else 2
    if n < 1:
        raise CampaignError(f"{where}: empty range: n = {n} points")
    if lo > hi:
        raise CampaignError(f"{where}: empty range: lo = {lo:g} > hi = {hi:g}")
    if count and n == 1 and lo != hi:
        raise CampaignError(f"{where}: n = 1 needs lo == hi, got [{lo:g}, {hi:g}]")
    if count and n > 1 and lo == hi:
        raise CampaignError(f"{where}: {n} points in the empty range [{lo:g}, {hi:g}]")
    return lo, hi, n


def _float_form(where: str, raw: Any) -> tuple[int, Callable[[], tuple[float, ...]]]:
    """Check the form of a float axis; return its number of values and how to make them.

    The count is known before a single value exists, so an axis of 10¹⁸ points is refused
    (by the cell limit) without allocating it.
    """
    if isinstance(raw, dict):
        if len(raw) != 1 or next(iter(raw)) not in ("linspace", "geomspace"):
            raise CampaignError(
                f"{where}: expected a number, a list, {{linspace = [lo, hi, n]}} "
                f"or {{geomspace = [lo, hi, n]}}, got {raw!r}"
            )
        how, spec = next(iter(raw.items()))
        lo, hi, n = _span(f"{where}.{how}", spec, count=True)
        if how == "geomspace":
            if lo <= 0:
                raise CampaignError(f"{where}.geomspace: expected lo > 0, got {lo:g}")
            return n, lambda: tuple(float(v) for v in np.geomspace(lo, hi, n))
        return n, lambda: tuple(float(v) for v in np.linspace(lo, hi, n))
    vals = raw if isinstance(raw, list) else [raw]
    if not vals:
        raise CampaignError(f"{where}: empty list of values")
    return len(vals), lambda: tuple(_num(f"{where}[{i}]", v) for i, v in enumerate(vals))


def _float_axis(where: str, raw: Any) -> tuple[float, ...]:
    return _float_form(where, raw)[1]()


def _int_form(where: str, raw: Any) -> tuple[int, Callable[[], tuple[int, ...]]]:
    """Check the form of an integer axis; return its number of values and how to make them."""
    if isinstance(raw, dict):
        if (
            set(raw) != {"range"}
            or not isinstance(raw["range"], list)
            or len(raw["range"]) not in (2, 3)
        ):
            raise CampaignError(
                f"{where}: expected an integer, a list, or "
                f"{{range = [lo, hi]}} / {{range = [lo, hi, step]}}, got {raw!r}"
            )
        r = [as_int(f"{where}.range", v, error=CampaignError) for v in raw["range"]]
        step = r[2] if len(r) == 3 else 1
        if step < 1:
            raise CampaignError(f"{where}.range: expected a positive step, got {step}")
        if r[0] > r[1]:
            raise CampaignError(f"{where}.range: empty range: lo = {r[0]} > hi = {r[1]}")
        return (r[1] - r[0]) // step + 1, lambda: tuple(range(r[0], r[1] + 1, step))
    vals = raw if isinstance(raw, list) else [raw]
    if not vals:
        raise CampaignError(f"{where}: empty list of values")
    return len(vals), lambda: tuple(
        as_int(f"{where}[{i}]", v, error=CampaignError) for i, v in enumerate(vals)
    )


def _int_axis(where: str, raw: Any) -> tuple[int, ...]:
    return _int_form(where, raw)[1]()


def _float_count(where: str, raw: Any) -> int:
    return _float_form(where, raw)[0]


def _int_count(where: str, raw: Any) -> int:
    return _int_form(where, raw)[0]


def _positive(where: str, v: float) -> None:
    if v <= 0:
        raise CampaignError(f"{where}: expected a positive value, got {v:g}")


def _lam(where: str, v: float) -> None:
    if not 0 < v <= 1:
        raise CampaignError(f"{where}: expected λ in (0, 1], got {v:g}")


def _horizon(where: str, v: int) -> None:
    if v < 1:
        raise CampaignError(f"{where}: expected a horizon >= 1, got {v}")


@dataclass(frozen=True)
class Axis:
    """A scalar sweep axis: how to read it from TOML, check a value, and its default.

    ``parse(where, raw) -> tuple`` reads the TOML value; ``check(where, value)`` raises
    :class:`CampaignError` for a value outside the domain; ``default(formation, robot)``
    is the value when the spec does not sweep the axis. ``count(where, raw) -> int``, if
    given, checks the form and returns the number of values *without making them*, so
    that a spec over the cell limit is refused before any allocation (without it, the
    axis is parsed first and then counted).

    Attributes
    ----------
    name : str
        The key under ``[axes]`` and in each cell's parameters.
    parse, check, default : callable
        As above.
    description : str
        One line for listings.
    count : callable or None
        As above.
    """

    name: str
    parse: Callable[[str, Any], tuple]
    check: Callable[[str, Any], None]
    default: Callable[[Any, Any], Any]
    description: str = ""
    count: Callable[[str, Any], int] | None = None


_AXES: dict[str, Axis] = {}


def register_axis(axis: Axis, *, replace: bool = False) -> Axis:
    """Make a scalar axis available to cell kinds (``e0`` is built in and special)."""
    if axis.name == "e0" or (axis.name in _AXES and not replace):
        raise CampaignError(f"axis: {axis.name!r} is already registered")
    _AXES[axis.name] = axis
    return axis


for _ax in (
    Axis("rho", _float_axis, _positive, lambda fm, rb: fm.rho, "half-width ρ of Ω̃_e", _float_count),
    Axis("lam", _float_axis, _lam, lambda fm, rb: fm.lam, "λ of the λ-CIS", _float_count),
    Axis("horizon", _int_axis, _horizon, lambda fm, rb: fm.horizon, "horizon N", _int_count),
    Axis(
        "q_scale", _float_axis, _positive, lambda fm, rb: 1.0, "Q = q_scale · Q_robot", _float_count
    ),
    Axis(
        "r_scale", _float_axis, _positive, lambda fm, rb: 1.0, "R = r_scale · R_robot", _float_count
    ),
):
    register_axis(_ax)
del _ax


def axis_values(name: str, raw: Any) -> tuple:
    """The values of the registered scalar axis ``name`` given by the TOML value ``raw``.

    Examples
    --------
    >>> axis_values("q_scale", {"geomspace": [1.0, 100.0, 3]})
    (1.0, 10.0, 100.0)
    >>> axis_values("horizon", {"range": [8, 12, 2]})
    (8, 10, 12)
    >>> axis_values("lam", [0.5, 1.5])
    Traceback (most recent call last):
    ...
    segsets.campaign.CampaignError: axes.lam[1]: expected λ in (0, 1], got 1.5
    """
    if name not in _AXES:
        raise CampaignError(f"axes: unknown axis {name!r}; known: {sorted(['e0', *_AXES])}")
    ax = _AXES[name]
    where = f"axes.{name}"
    vals = ax.parse(where, raw)
    for i, v in enumerate(vals):
        ax.check(f"{where}[{i}]" if len(vals) > 1 or isinstance(raw, list) else where, v)
    if len(set(vals)) != len(vals):
        dup = next(v for v in vals if vals.count(v) > 1)
        raise CampaignError(f"{where}: duplicate value {dup!r} (each cell once)")
    return vals

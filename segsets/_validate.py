"""Argument checking shared by every public function: one place, one message style.

Every error names the argument, what was expected and what was given.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from segsets.errors import DimensionError, ParameterError

__all__ = [
    "as_choice",
    "as_int",
    "as_matrix",
    "as_scalar",
    "as_vector",
    "check_keys",
    "check_lambda",
]


def _finite(name: str, arr: NDArray[np.float64]) -> NDArray[np.float64]:
    if not np.isfinite(arr).all():
        raise DimensionError(f"{name}: expected finite numbers, got NaN or inf in {arr.tolist()!r}")
    return arr


def as_vector(name: str, x: ArrayLike, n: int | None = None) -> NDArray[np.float64]:
    """Return ``x`` as a finite float vector of length ``n`` (any length if ``None``).

    Parameters
    ----------
    name : str
        The argument's name (messages start with it).
    x : array_like
        The value; a scalar is a vector of length 1.
    n : int, optional
        The length required.
    """
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DimensionError(f"{name}: expected a vector of numbers, got {x!r}") from exc
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise DimensionError(f"{name}: expected a vector, got an array of shape {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise DimensionError(f"{name}: expected length {n}, got length {arr.shape[0]}")
    return _finite(name, arr)


def as_matrix(
    name: str, M: ArrayLike, shape: tuple[int | None, int | None] = (None, None)
) -> NDArray[np.float64]:
    """Return ``M`` as a finite 2-D float array whose shape matches ``shape`` (``None`` = any).

    Parameters
    ----------
    name : str
        The argument's name (messages start with it).
    M : array_like
        The value; a 1-D array is one row when ``shape[0] == 1``.
    shape : (int or None, int or None), optional
        The shape required (``None``: any size on that axis).
    """
    try:
        arr = np.asarray(M, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DimensionError(f"{name}: expected a matrix of numbers, got {M!r}") from exc
    if arr.ndim == 1 and shape[0] == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2:
        raise DimensionError(f"{name}: expected a 2-D matrix, got an array of shape {arr.shape}")
    for axis, want in enumerate(shape):
        if want is not None and arr.shape[axis] != want:
            exp = tuple("*" if s is None else s for s in shape)
            raise DimensionError(f"{name}: expected shape {exp}, got {arr.shape}")
    return _finite(name, arr)


def as_scalar(
    name: str,
    x: Any,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Return ``x`` as a finite float inside the given interval.

    Parameters
    ----------
    name : str
        The argument's name (messages start with it).
    x : object
        The value.
    low, high : float, optional
        The interval's ends (``None``: unbounded).
    low_open, high_open : bool, optional
        Exclude that end.
    """
    try:
        v = float(x)
    except (TypeError, ValueError) as exc:
        raise DimensionError(f"{name}: expected a number, got {x!r}") from exc
    if not np.isfinite(v):
        raise DimensionError(f"{name}: expected a finite number, got {v}")
    bad_low = low is not None and (v <= low if low_open else v < low)
    bad_high = high is not None and (v >= high if high_open else v > high)
    if bad_low or bad_high:
        lo = "(" if low_open else "["
        hi = ")" if high_open else "]"
        rng = f"{lo}{'-inf' if low is None else low}, {'inf' if high is None else high}{hi}"
        raise ParameterError(f"{name}: expected a number in {rng}, got {v}")
    return v


def check_lambda(lam: Any) -> float:
    """λ of a λ-contractive set: a number in (0, 1]."""
    return as_scalar("lam", lam, low=0.0, high=1.0, low_open=True)


def as_int(
    name: str,
    x: Any,
    *,
    low: int | None = None,
    high: int | None = None,
    error: type[Exception] = ParameterError,
) -> int:
    """Return ``x`` as an ``int`` in ``[low, high]`` (``None``: unbounded on that side).

    Parameters
    ----------
    name : str
        What the value is (the message starts with it), e.g. ``"campaign.seed"``.
    x : object
        The value; an ``int`` or a numpy integer. ``bool`` and integral floats are refused,
        so that ``true`` or ``10.0`` in a file is a typo caught, not a value guessed.
    low, high : int, optional
        Inclusive bounds.
    error : type, optional
        The exception raised (default :class:`~segsets.errors.ParameterError`); a module
        with its own error class (``CampaignError``, ``FormationError``) passes it.

    Examples
    --------
    >>> as_int("horizon", 3, low=1)
    3
    >>> as_int("workers", 0, low=1)
    Traceback (most recent call last):
    ...
    segsets.errors.ParameterError: workers: expected a positive integer, got 0
    """
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)):
        raise error(f"{name}: expected an integer, got {x!r}")
    v = int(x)
    if (low is not None and v < low) or (high is not None and v > high):
        if high is None and low == 1:
            want = "a positive integer"
        elif high is None and low == 0:
            want = "a non-negative integer"
        elif high is None:
            want = f"an integer >= {low}"
        elif low is None:
            want = f"an integer <= {high}"
        else:
            want = f"an integer in [{low}, {high}]"
        raise error(f"{name}: expected {want}, got {v}")
    return v


def as_choice(
    name: str, x: Any, choices: Collection[Any], *, error: type[Exception] = ParameterError
) -> Any:
    """Return ``x`` if it is one of ``choices``, else raise ``error`` listing them.

    Parameters
    ----------
    name : str
        The argument's name (messages start with it).
    x : object
        The value.
    choices : collection
        The values allowed, listed in this order in the message.
    error : type, optional
        The exception raised (default :class:`~segsets.errors.ParameterError`).

    Examples
    --------
    >>> as_choice("--format", "csv", ("parquet", "netcdf"))
    Traceback (most recent call last):
    ...
    segsets.errors.ParameterError: --format: expected one of ['parquet', 'netcdf'], got 'csv'
    """
    try:
        ok = x in choices
    except TypeError:  # an unhashable value asked of a set
        ok = False
    if not ok:
        raise error(f"{name}: expected one of {list(choices)}, got {x!r}")
    return x


def check_keys(
    where: str,
    table: Any,
    allowed: Collection[str],
    required: Sequence[str] = (),
    *,
    what: str = "key",
    note: str = "",
    error: type[Exception] = ParameterError,
) -> Mapping[str, Any]:
    """Check a parsed table (TOML, JSON) for unknown and missing keys; return it.

    Unknown keys are refused first, all of them in one message, so that a typo is named
    rather than reported as the missing key it was meant to be.

    Parameters
    ----------
    where : str
        Where the table is, the start of every message, e.g. ``"spec.toml: [campaign]"``.
    table : object
        The table; anything but a mapping is refused.
    allowed : collection of str
        Every key the table may have (the required ones included).
    required : sequence of str, optional
        Keys that must be present, checked in this order.
    what : str, optional
        What a key is called in the messages (``"key"``, ``"table"``, ``"top-level key"``).
    note : str, optional
        Appended to the unknown/missing part of the message, e.g. ``" for kind 'certify'"``.
    error : type, optional
        The exception raised (default :class:`~segsets.errors.ParameterError`).

    Examples
    --------
    >>> check_keys("f.toml: [sets]", {"lam": 0.9, "rhoo": 1}, {"lam", "rho"})
    Traceback (most recent call last):
    ...
    segsets.errors.ParameterError: f.toml: [sets]: unknown key(s) ['rhoo']; allowed: ['lam', 'rho']
    >>> check_keys("f.toml: [sets]", {"lam": 0.9}, {"lam", "rho"}, ("rho",))
    Traceback (most recent call last):
    ...
    segsets.errors.ParameterError: f.toml: [sets]: missing key 'rho'
    """
    if not isinstance(table, Mapping):
        raise error(f"{where}: expected a table, got {type(table).__name__}")
    unknown = set(table) - set(allowed)
    if unknown:
        raise error(
            f"{where}: unknown {what}(s) {sorted(unknown)}{note}; allowed: {sorted(allowed)}"
        )
    for key in required:
        if key not in table:
            raise error(f"{where}: missing {what} '{key}'{note}")
    return table

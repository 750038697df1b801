"""Argument checking shared by every public function: one place, one message style.

Every error names the argument, what was expected and what was given.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from segsets.errors import DimensionError, ParameterError

__all__ = ["as_matrix", "as_scalar", "as_vector", "check_lambda"]


def _finite(name: str, arr: NDArray[np.float64]) -> NDArray[np.float64]:
    if not np.isfinite(arr).all():
        raise DimensionError(f"{name}: expected finite numbers, got NaN or inf in {arr.tolist()!r}")
    return arr


def as_vector(name: str, x: ArrayLike, n: int | None = None) -> NDArray[np.float64]:
    """Return ``x`` as a finite float vector of length ``n`` (any length if ``None``)."""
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
    """Return ``M`` as a finite 2-D float array whose shape matches ``shape`` (``None`` = any)."""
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
    """Return ``x`` as a finite float inside the given interval."""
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

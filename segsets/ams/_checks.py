"""Argument checks and array records shared by the AMS modules (private)."""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from segsets._validate import as_int
from segsets.errors import DimensionError, ParameterError
from segsets.tolerance import COV_TOL

__all__: list[str] = []

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


# --------------------------------------------------------------------------- validation


def _as_float_array(x: ArrayLike, name: str) -> FloatArray:
    """Return ``x`` as a float64 array, refusing non-numeric (strings, booleans, complex
    numbers: a complex Σ would otherwise lose its imaginary part with only a warning) or
    non-finite input."""
    try:
        raw = np.asarray(x)
    except (TypeError, ValueError) as exc:
        raise DimensionError(f"{name} must be a real numeric array; got {x!r}") from exc
    if np.iscomplexobj(raw):
        raise DimensionError(f"{name} must be real; got a complex array (dtype {raw.dtype})")
    if raw.dtype.kind in "USVb" or (
        raw.dtype.kind == "O"
        and any(isinstance(v, str | bytes | bool | complex) for v in raw.ravel().tolist())
    ):
        raise DimensionError(
            f"{name} must be a real numeric array; got dtype {raw.dtype} ({x!r:.60})"
        )
    try:
        a = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise DimensionError(f"{name} must be a real numeric array; got {x!r}") from exc
    if not np.all(np.isfinite(a)):
        raise DimensionError(f"{name} must be finite; got non-finite entries (NaN or inf)")
    return a


def _check_window_length(w: Any, name: str = "w") -> int:
    """A count (window length, robots): an integer >= 1, else ParameterError (a scalar
    parameter out of range, as errors.py documents; it used to be DimensionError)."""
    return as_int(name, w, low=1)


def _check_gamma(gamma: Any) -> float:
    """γ: a real number (not a string, not a bool) in the open interval (0, 1)."""
    if isinstance(gamma, bool) or not isinstance(gamma, int | float | np.integer | np.floating):
        raise ParameterError(
            f"gamma must be a number in (0, 1); got {gamma!r} ({type(gamma).__name__})"
        )
    g = float(gamma)
    if not 0.0 < g < 1.0:  # NaN fails this comparison too
        raise ParameterError(f"gamma must lie in the open interval (0, 1); got {gamma!r}")
    return g


def _readonly(a: FloatArray) -> FloatArray:
    a = np.array(a, dtype=np.float64, copy=True)
    a.setflags(write=False)
    return a


def _check_tol(tol: Any) -> float:
    """``tol`` of the symmetry/PSD checks: a finite number in [0, 1) (NaN would switch them off)."""
    if isinstance(tol, bool) or not isinstance(tol, int | float | np.integer | np.floating):
        raise ParameterError(f"tol must be a real number in [0, 1); got {tol!r}")
    t = float(tol)
    if not (math.isfinite(t) and 0.0 <= t < 1.0):
        raise ParameterError(
            f"tol must be a finite relative tolerance in [0, 1) (e.g. the default "
            f"COV_TOL = {COV_TOL:g}); got {tol!r}"
        )
    return t


def _symmetric_psd(S: ArrayLike, name: str, d: int | None, tol: float) -> FloatArray:
    """Validate a symmetric PSD matrix (within ``tol``, relative) and return it symmetrised."""
    A = _as_float_array(S, name)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise DimensionError(f"{name} must be a non-empty square matrix; got shape {A.shape}")
    if d is not None and A.shape[0] != d:
        raise DimensionError(f"{name} must have shape ({d}, {d}); got {A.shape}")
    scale = float(np.max(np.abs(A)))
    if scale > 0.0:  # work on A / 2^e (exact) so that A + Aᵀ and the eigensolver cannot overflow
        A = np.ldexp(A, -math.frexp(scale)[1])
    asym = float(np.max(np.abs(A - A.T)))
    s2 = float(np.max(np.abs(A)))
    if asym > tol * s2:
        raise DimensionError(
            f"{name} must be symmetric; max |{name} - {name}.T| = {asym:.3g} "
            f"exceeds {tol:.1g} * max|{name}| = {tol * scale:.3g}"
        )
    A = 0.5 * (A + A.T)
    lam_min = float(np.linalg.eigvalsh(A)[0])
    if lam_min < -tol * s2:
        raise DimensionError(
            f"{name} must be positive semidefinite; its smallest eigenvalue is "
            f"{lam_min * scale / s2 if s2 else lam_min:.6g}"
        )
    if scale > 0.0:
        with np.errstate(over="ignore"):
            A = np.ldexp(A, math.frexp(scale)[1])
        if not np.all(np.isfinite(A)):  # pragma: no cover - A was finite and only rescaled
            raise ParameterError(f"{name}: entries too large for double precision")
    return A


def _sqrt_psd(M: FloatArray) -> FloatArray:
    lam, V = np.linalg.eigh(M)
    return (V * np.sqrt(np.clip(lam, 0.0, None))) @ V.T


def _spectrum(Sigma: ArrayLike, M: ArrayLike | None, tol: Any) -> FloatArray:
    """Eigenvalues (descending, clipped at 0) of ``M^{1/2} Σ M^{1/2}``, i.e. of ``MΣ``.

    Raises ParameterError when ``tol`` is not a finite number in [0, 1), or when an
    eigenvalue overflows double precision (Σ or M too large; rescale the data).
    """
    tol = _check_tol(tol)
    S = _symmetric_psd(Sigma, "Sigma", None, tol)
    if M is not None:
        Mm = _symmetric_psd(M, "M", S.shape[0], tol)
        R = _sqrt_psd(Mm)
        with np.errstate(over="ignore", invalid="ignore"):
            S = R @ S @ R
            S = 0.5 * S + 0.5 * S.T
    with np.errstate(over="ignore", invalid="ignore"):
        e = math.frexp(float(np.max(np.abs(S))) or 1.0)[1] if np.all(np.isfinite(S)) else 0
        lam = (
            np.ldexp(np.linalg.eigvalsh(np.ldexp(S, -e)), e)[::-1]
            if np.all(np.isfinite(S))
            else np.array([np.inf])
        )
    if not np.all(np.isfinite(lam)):
        raise ParameterError(
            "Sigma: an eigenvalue of M Σ exceeds double precision (about "
            "1.8e308); rescale the deviations"
        )
    return np.clip(lam, 0.0, None)


def _finite_alpha(alpha: float) -> float:
    if not math.isfinite(alpha):
        raise ParameterError(
            f"Sigma: the threshold α = {alpha} overflows double precision "
            f"(Σ of magnitude near 1e308); rescale the deviations"
        )
    return alpha


# --------------------------------------------------------------------------- window statistics


class _ArrayRecord:
    """Mixin: field-wise equality that compares arrays by value (records are not hashable)."""

    __hash__ = None  # type: ignore[assignment]

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        for f in fields(self):  # type: ignore[arg-type]
            a, b = getattr(self, f.name), getattr(other, f.name)
            if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
                if not np.array_equal(np.asarray(a), np.asarray(b)):
                    return False
            elif a != b:
                return False
        return True

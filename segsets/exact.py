r"""Exact rational re-checking of certificates — the checker of segsets.

Every claim an optimiser makes (a vertex set, a containment, an invariance, a margin) is
re-verified here in exact rational arithmetic, and "certified" means that such a check
passed. Nothing in this module calls a solver: no LP, no ``scipy.optimize``, no cvxpy.
Floats enter only in two roles:

* as **data**: every float of an input array is taken as the exact rational it denotes
  (``Fraction(0.1) == Fraction(3602879701896397, 36028797018963968)``), so a check speaks
  about the numbers the caller actually holds, not about the decimals they were typed as;
* as **hints**: float vertices tell :func:`exact_vertices` which rows to intersect, but a
  hint is only ever a guess that is then verified; a wrong hint costs time, never truth.

Numbers
-------
Internally an H-representation is held as primitive integer rows (each float row
``[a_i | b_i]`` times the power of two that clears its denominators, divided by the gcd),
and an exact point as integer numerators over one positive common denominator. Slacks,
ratio tests and determinants are then plain Python integer arithmetic (fraction-free
Gaussian elimination of Bareiss), which is one to two orders of magnitude faster than
``Fraction`` arithmetic and exact all the same. Public functions take and return
:class:`fractions.Fraction`. Conversions of float arrays are cached by content (an LRU keyed
on the array's bytes), so re-checking the same set repeatedly pays the conversion once.

Tolerances
----------
There are none in any verdict. The single float tolerance, ``tol_hint`` of
:func:`exact_vertices`, only chooses which rows a hint seems to lie on; the verdict on the
resulting point is exact. A check that fails by rounding (a float certificate that misses
by 1e-17) fails here: shrink the float certificate by :data:`~segsets.tolerance.CERT_MARGIN`
and check again, as :mod:`segsets.tolerance` prescribes.

Results
-------
Checks return an :class:`ExactCheck` (``ok``, ``what``, ``worst``, ``detail``), whose
truthiness is refused on purpose: read ``.ok``. Preconditions that make a check impossible
(an empty, unbounded or flat polytope where a full-dimensional polytope is needed) raise an
:class:`ExactCheckError` subclass that is also the matching :mod:`segsets.errors` error.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache
from itertools import combinations, islice
from numbers import Rational
from operator import mul
from typing import Any

import numpy as np
import numpy.typing as npt

from segsets.errors import (
    DimensionError,
    EmptySetError,
    ParameterError,
    SegsetsError,
    UnboundedSetError,
)
from segsets.tolerance import CERT_MARGIN, HINT_TOL

__all__ = [
    "ExactCheck",
    "ExactCheckError",
    "ExactEmptyError",
    "ExactFlatError",
    "ExactUnboundedError",
    "affine_image",
    "exact_vertices",
    "facet_margin_sq",
    "halfspace_slack",
    "is_positive_definite",
    "lambda_cis_check",
    "lambda_min_lower_bound",
    "points_in_halfspaces",
    "quad_form",
    "reach_check",
    "rollout",
    "subset_check",
    "support_exact",
    "to_fractions",
]

ExactPoint = tuple[Fraction, ...]

#: A point as (integer numerators, positive common denominator), in lowest terms.
_Pt = tuple[tuple[int, ...], int]


# ---------------------------------------------------------------------------- errors


class ExactCheckError(SegsetsError):
    """An exact check could not be carried out (its input breaks a precondition)."""


class ExactEmptyError(ExactCheckError, EmptySetError):
    """The polytope handed to an exact check is empty (proved exactly)."""


class ExactUnboundedError(ExactCheckError, UnboundedSetError):
    """The polyhedron handed to an exact check is unbounded (proved exactly)."""


class ExactFlatError(ExactCheckError, ValueError):
    """The polytope handed to an exact check is lower-dimensional (proved exactly).

    Callers handle flat sets another way (e.g. in their affine hull); the exact vertices
    found are attached as :attr:`vertices`.
    """

    def __init__(self, message: str, *, vertices: list[ExactPoint] | None = None) -> None:
        super().__init__(message)
        self.vertices = vertices if vertices is not None else []


# ---------------------------------------------------------------------------- result


@dataclass(frozen=True)
class ExactCheck:
    """The verdict of one exact check.

    Attributes
    ----------
    ok : bool
        The claim holds, in exact rational arithmetic.
    what : str
        The claim that was checked, in words.
    worst : Fraction or None
        The worst exact slack over everything checked (``>= 0`` means satisfied unless
        the function documents a strict claim, such as :func:`facet_margin_sq`); ``None``
        when nothing had to be checked.
    detail : str
        Where the worst case is (which point, which row), with a float rendering.

    Notes
    -----
    ``bool(check)`` raises :class:`TypeError`: a verdict used as ``if check:`` is too easy
    to confuse with "a check was made". Read ``check.ok``.

    Examples
    --------
    >>> c = ExactCheck(True, "x in box", Fraction(1, 2), "row 0")
    >>> c.ok, c.worst
    (True, Fraction(1, 2))
    >>> bool(c)
    Traceback (most recent call last):
    ...
    TypeError: ExactCheck has no truth value; read .ok (here ok=True)
    """

    ok: bool
    what: str
    worst: Fraction | None
    detail: str

    def __bool__(self) -> bool:
        raise TypeError(f"ExactCheck has no truth value; read .ok (here ok={self.ok})")

    def require(self) -> ExactCheck:
        """Return ``self`` if ``ok``, else raise :class:`ExactCheckError` with the detail."""
        if not self.ok:
            raise ExactCheckError(f"{self.what}: {self.detail}")
        return self


# ---------------------------------------------------------------------- conversions


def _as_array(x: Any, name: str, ndim: int) -> np.ndarray:
    """``x`` as a float64 or object (int/Fraction/float) array of ``ndim`` dims, all finite."""
    try:
        arr = np.asarray(x)
    except (TypeError, ValueError) as exc:
        raise DimensionError(f"{name}: expected a {ndim}-D array of numbers, got {x!r}") from exc
    kind = arr.dtype.kind
    if kind == "f":
        if arr.dtype.itemsize > 8:
            raise DimensionError(
                f"{name}: expected float64 or narrower, got dtype {arr.dtype} "
                "(its values are not Python floats)"
            )
        arr = arr.astype(np.float64, copy=False)
        bad = ~np.isfinite(arr)
        if bad.any():
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            raise DimensionError(
                f"{name}: expected finite numbers, got {arr[idx]} at "
                f"index {idx if arr.ndim != 1 else idx[0]}"
            )
    elif kind in "iub":
        arr = arr.astype(object)
    elif kind == "O":
        for idx, v in np.ndenumerate(arr):
            if isinstance(v, Rational):
                continue
            if isinstance(v, float | np.floating) and math.isfinite(v):
                continue
            raise DimensionError(
                f"{name}: expected finite real numbers, got {v!r} at index "
                f"{idx if arr.ndim != 1 else idx[0]}"
            )
    else:
        raise DimensionError(f"{name}: expected real numbers, got dtype {arr.dtype}")
    if arr.ndim != ndim:
        raise DimensionError(f"{name}: expected a {ndim}-D array, got shape {arr.shape}")
    return arr


def _frac(v: Any) -> Fraction:
    return v if type(v) is Fraction else Fraction(v)


@lru_cache(maxsize=512)
def _fracs_cached(shape: tuple[int, ...], data: bytes) -> Any:
    flat = tuple(map(Fraction, np.frombuffer(data, dtype=np.float64).tolist()))
    if len(shape) <= 1:
        return flat if shape else flat[0]
    n = shape[1]
    return tuple(flat[i * n : (i + 1) * n] for i in range(shape[0]))


#: Arrays up to this many entries are converted once and cached by content.
_CACHE_MAX_SIZE = 10_000


def _cacheable(*arrs: np.ndarray) -> bool:
    return all(a.dtype == np.float64 and a.size <= _CACHE_MAX_SIZE for a in arrs)


def _bytes(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a).tobytes()


def _fracs(arr: np.ndarray) -> Any:
    """Nested tuples of Fractions of a validated array (cached for small float64 arrays)."""
    if arr.dtype == np.float64:
        if arr.size <= _CACHE_MAX_SIZE:
            return _fracs_cached(arr.shape, _bytes(arr))
        return _fracs_cached.__wrapped__(arr.shape, _bytes(arr))
    if arr.ndim == 0:
        return _frac(arr.item())
    if arr.ndim == 1:
        return tuple(_frac(v) for v in arr.tolist())
    return tuple(tuple(_frac(v) for v in row) for row in arr.tolist())


def to_fractions(x: npt.ArrayLike | Fraction, *, name: str = "x") -> Fraction | list:
    """Convert a float scalar, vector or matrix to exact Fractions.

    Every float is a dyadic rational and ``Fraction(float)`` is exact, so nothing is
    rounded: the result denotes exactly the numbers held by ``x``. Ints and Fractions
    pass through unchanged.

    Parameters
    ----------
    x : float, array_like of shape (n,) or (m, n)
        Finite real numbers (floats, ints or Fractions).
    name : str, keyword-only
        The argument's name, for error messages.

    Returns
    -------
    Fraction, list of Fraction, or list of lists of Fraction
        Matching the number of dimensions of ``x``.

    Raises
    ------
    DimensionError
        ``x`` holds NaN or inf, is not real, or has more than two dimensions.

    Examples
    --------
    >>> to_fractions(0.5)
    Fraction(1, 2)
    >>> to_fractions([[1.0, 0.0], [0.0, -1.0]])
    [[Fraction(1, 1), Fraction(0, 1)], [Fraction(0, 1), Fraction(-1, 1)]]
    >>> to_fractions(0.1) == Fraction(1, 10)
    False
    >>> to_fractions([1.0, float("nan")], name="b")
    Traceback (most recent call last):
    ...
    segsets.errors.DimensionError: b: expected finite numbers, got nan at index 1
    """
    arr = np.asarray(x) if not isinstance(x, Rational | float) else None
    if arr is None or arr.ndim == 0:
        return _fracs(_as_array(x, name, 0))
    if arr.ndim > 2:
        raise DimensionError(f"{name}: expected a scalar, vector or matrix, got shape {arr.shape}")
    out = _fracs(_as_array(x, name, arr.ndim))
    return list(out) if arr.ndim == 1 else [list(r) for r in out]


def _pt(fs: Sequence[Fraction]) -> _Pt:
    """Fractions → (numerators, common denominator); already in lowest terms."""
    den = math.lcm(*(f.denominator for f in fs))
    return tuple(f.numerator * (den // f.denominator) for f in fs), den


def _canon(num: Sequence[int], den: int) -> _Pt:
    if den < 0:
        num, den = [-v for v in num], -den
    g = math.gcd(den, *num)
    if g != 1:
        num, den = [v // g for v in num], den // g
    return tuple(num), den


def _to_exact(p: _Pt) -> ExactPoint:
    num, den = p
    return tuple(Fraction(v, den) for v in num)


def _dot(r: Sequence[int], x: Sequence[int]) -> int:
    return sum(map(mul, r, x))


def _vector(x: Any, name: str, n: int | None = None) -> _Pt:
    arr = _as_array(x, name, 1)
    if n is not None and arr.shape[0] != n:
        raise DimensionError(f"{name}: expected length {n}, got length {arr.shape[0]}")
    return _pt(_fracs(arr))


def _points(P: Any, name: str, n: int | None) -> list[_Pt]:
    """A list of exact points (rows of a float array, or sequences of Fractions)."""
    if hasattr(P, "__len__") and len(P) == 0:
        return []
    arr = _as_array(P, name, 2)
    if n is not None and arr.shape[1] != n:
        raise DimensionError(f"{name}: expected points of length {n}, got shape {arr.shape}")
    return [_pt(row) for row in _fracs(arr)]


@dataclass(frozen=True, eq=False)
class _Mat:
    """A matrix as integer rows over one positive common denominator."""

    rows: tuple[tuple[int, ...], ...]
    den: int
    shape: tuple[int, int]


def _mat_from_fracs(F: tuple) -> _Mat:
    den = math.lcm(*(f.denominator for r in F for f in r))
    rows = tuple(tuple(f.numerator * (den // f.denominator) for f in r) for r in F)
    return _Mat(rows, den, (len(F), len(F[0]) if F else 0))


@lru_cache(maxsize=256)
def _mat_cached(shape: tuple[int, int], data: bytes) -> _Mat:
    return _mat_from_fracs(_fracs_cached(shape, data))


def _matrix(M: Any, name: str, shape: tuple[int | None, int | None] = (None, None)) -> _Mat:
    arr = _as_array(M, name, 2)
    for axis, want in enumerate(shape):
        if want is not None and arr.shape[axis] != want:
            exp = tuple("*" if s is None else s for s in shape)
            raise DimensionError(f"{name}: expected shape {exp}, got {arr.shape}")
    if _cacheable(arr):
        return _mat_cached(arr.shape, _bytes(arr))
    return _mat_from_fracs(_fracs(arr))


def _matvec(M: _Mat, x: _Pt) -> _Pt:
    num, den = x
    return _canon([_dot(r, num) for r in M.rows], M.den * den)


def _add(x: _Pt, y: _Pt) -> _Pt:
    (xn, xd), (yn, yd) = x, y
    return _canon([a * yd + c * xd for a, c in zip(xn, yn)], xd * yd)


# ------------------------------------------------------------------- H-representations


@dataclass(frozen=True, eq=False)
class _HRep:
    """``A x <= b`` as primitive integer rows.

    Row ``i`` of the input is ``w_i · [A_i | b_i]`` with ``w_i = wnum_i / wden_i > 0``.
    ``erows`` lists one index per distinct non-zero row and ``EA``, ``Eb`` those rows
    (vertex enumeration works with positions in them); ``zero_bad`` is the first row
    reading ``0 <= b_i < 0``, if any.
    """

    n: int
    A: tuple[tuple[int, ...], ...]
    b: tuple[int, ...]
    wnum: tuple[int, ...]
    wden: tuple[int, ...]
    erows: tuple[int, ...]
    EA: tuple[tuple[int, ...], ...]
    Eb: tuple[int, ...]
    zero_bad: int | None
    Af: np.ndarray
    bf: np.ndarray


def _build_hrep(Afr: tuple, bfr: tuple, Af: np.ndarray, bf: np.ndarray) -> _HRep:
    A, b, wn, wd = [], [], [], []
    seen: dict[tuple, int] = {}
    erows: list[int] = []
    zero_bad = None
    for i, (arow, bi) in enumerate(zip(Afr, bfr)):
        ent = (*arow, bi)
        L = math.lcm(*(f.denominator for f in ent))
        ints = [f.numerator * (L // f.denominator) for f in ent]
        g = math.gcd(*ints) or 1
        if g != 1:
            ints = [v // g for v in ints]
        row, rhs = tuple(ints[:-1]), ints[-1]
        A.append(row)
        b.append(rhs)
        wn.append(g)
        wd.append(L)
        if any(row):
            if (row, rhs) not in seen:
                seen[(row, rhs)] = i
                erows.append(i)
        elif rhs < 0 and zero_bad is None:
            zero_bad = i
    Af = np.array(Af, dtype=float)
    bf = np.array(bf, dtype=float)
    Af.setflags(write=False)
    bf.setflags(write=False)
    return _HRep(
        len(Afr[0]),
        tuple(A),
        tuple(b),
        tuple(wn),
        tuple(wd),
        tuple(erows),
        tuple(A[i] for i in erows),
        tuple(b[i] for i in erows),
        zero_bad,
        Af,
        bf,
    )


@lru_cache(maxsize=256)
def _hrep_cached(shape: tuple[int, int], adata: bytes, bdata: bytes) -> _HRep:
    Afr = _fracs_cached(shape, adata)
    bfr = _fracs_cached((shape[0],), bdata)
    Af = np.frombuffer(adata, dtype=np.float64).reshape(shape)
    bf = np.frombuffer(bdata, dtype=np.float64)
    return _build_hrep(Afr, bfr, Af, bf)


def _hrep(A: Any, b: Any, names: tuple[str, str] = ("A", "b")) -> _HRep:
    Aa = _as_array(A, names[0], 2)
    ba = _as_array(b, names[1], 1)
    m, n = Aa.shape
    if m == 0 or n == 0:
        raise DimensionError(
            f"{names[0]}: expected at least one row and one column, got shape {Aa.shape}"
        )
    if ba.shape != (m,):
        raise DimensionError(
            f"{names[1]}: expected shape ({m},) to match {names[0]} of shape "
            f"{Aa.shape}, got {ba.shape}"
        )
    if _cacheable(Aa, ba):
        return _hrep_cached(Aa.shape, _bytes(Aa), _bytes(ba))
    return _build_hrep(_fracs(Aa), _fracs(ba), Aa.astype(float), ba.astype(float))


def _min_slack(H: _HRep, x: _Pt) -> tuple[Fraction, int]:
    """The exact ``min_i (b_i − a_i·x)`` in the input's own row scaling, and its row."""
    num, den = x
    best_i, best_p, best_q = -1, 0, 1
    for i, (row, bi, w, q) in enumerate(zip(H.A, H.b, H.wnum, H.wden)):
        p = w * (bi * den - _dot(row, num))  # slack_i = p / (q · den)
        if best_i < 0 or p * best_q < best_p * q:
            best_i, best_p, best_q = i, p, q
    return Fraction(best_p, best_q * den), best_i


# ---------------------------------------------------------------- exact linear algebra


def _det(M: Sequence[Sequence[int]]) -> int:
    """Determinant of a square integer matrix (Bareiss, exact divisions)."""
    a = [list(r) for r in M]
    n = len(a)
    if n == 0:
        return 1
    sign, prev = 1, 1
    for k in range(n - 1):
        if a[k][k] == 0:
            for i in range(k + 1, n):
                if a[i][k]:
                    a[k], a[i] = a[i], a[k]
                    sign = -sign
                    break
            else:
                return 0
        akk, rk = a[k][k], a[k]
        for i in range(k + 1, n):
            ri, aik = a[i], a[i][k]
            for j in range(k + 1, n):
                ri[j] = (akk * ri[j] - aik * rk[j]) // prev
        prev = akk
    return sign * a[n - 1][n - 1]


def _solve(M: Sequence[Sequence[int]], rhs: Sequence[int]) -> _Pt | None:
    """The exact solution of the square integer system ``M x = rhs``; None if singular.

    Bareiss forward elimination (every division exact), then back substitution for
    ``y = D x`` with ``D = ±det M``: ``y`` is integral by Cramer's rule.
    """
    n = len(M)
    a = [[*M[i], rhs[i]] for i in range(n)]
    prev = 1
    for k in range(n):
        if a[k][k] == 0:
            for i in range(k + 1, n):
                if a[i][k]:
                    a[k], a[i] = a[i], a[k]
                    break
            else:
                return None
        akk, rk = a[k][k], a[k]
        for i in range(k + 1, n):
            ri, aik = a[i], a[i][k]
            for j in range(k + 1, n + 1):
                ri[j] = (akk * ri[j] - aik * rk[j]) // prev
            ri[k] = 0
        prev = akk
    D = a[n - 1][n - 1]
    y = [0] * n
    for j in range(n - 1, -1, -1):
        rj = a[j]
        s = rj[n] * D - sum(rj[t] * y[t] for t in range(j + 1, n))
        y[j] = s // rj[j]
    return _canon(y, D)


def _null_vector(T: Sequence[Any], n: int) -> tuple[int, ...]:
    """The generalised cross product of ``n − 1`` integer rows (zero iff they are dependent).

    ``d_j = (−1)^j det(T without column j)``, so ``T d = 0``.
    """
    if n == 1:
        return (1,)
    if n == 2:
        ((p, q),) = T
        return (q, -p)
    if n == 3:
        (a1, a2, a3), (b1, b2, b3) = T
        return (a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1)
    return tuple((-1) ** j * _det([r[:j] + r[j + 1 :] for r in T]) for j in range(n))


class _Basis:
    """Incremental exact rank: an integer echelon basis of the rows added so far."""

    def __init__(self) -> None:
        self.rows: list[list[int]] = []
        self.pivots: list[int] = []

    def add(self, r: Iterable[int]) -> bool:
        """Add ``r`` if it is independent of the basis; say whether it was."""
        r = list(r)
        for pc, br in zip(self.pivots, self.rows):
            if r[pc]:
                f, g = br[pc], r[pc]
                r = [f * x - g * y for x, y in zip(r, br)]
        piv = next((j for j, v in enumerate(r) if v), None)
        if piv is None:
            return False
        g = math.gcd(*r)
        self.rows.append([v // g for v in r])
        self.pivots.append(piv)
        return True

    def __len__(self) -> int:
        return len(self.rows)


def _primitive(d: Sequence[int]) -> tuple[int, ...]:
    g = math.gcd(*d)
    return tuple(v // g for v in d)


# ------------------------------------------------------------------------ slacks


def halfspace_slack(A: npt.ArrayLike, b: npt.ArrayLike, x: npt.ArrayLike) -> Fraction:
    """The exact smallest slack ``min_i (b_i − a_i·x)`` of a point against ``A x <= b``.

    No tolerance: the sign of the result decides membership exactly. The slack is in the
    rows' own scaling (a distance when the rows have unit norm, as segsets keeps them).

    Parameters
    ----------
    A : array_like, shape (m, n)
    b : array_like, shape (m,)
    x : array_like, shape (n,)
        Floats (taken as exact rationals), ints or Fractions.

    Returns
    -------
    Fraction
        ``>= 0`` exactly when ``x`` satisfies every row.

    Examples
    --------
    >>> A = [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]
    >>> halfspace_slack(A, [1.0, 1.0, 1.0, 1.0], [0.5, 0.0])
    Fraction(1, 2)
    >>> halfspace_slack(A, [1.0, 1.0, 1.0, 1.0], [1.0, 1.0])
    Fraction(0, 1)
    """
    H = _hrep(A, b)
    return _min_slack(H, _vector(x, "x", H.n))[0]


def _fmt(q: Fraction) -> str:
    """A float rendering of an exact value (the exact value itself if it underflows)."""
    f = float(q)
    return f"{f:.6g}" if f or not q else f"{q} (exact; below float range)"


def _points_check(H: _HRep, pts: list[_Pt], what: str, noun: str) -> ExactCheck:
    m = len(H.b)
    if not pts:
        return ExactCheck(True, what, None, f"no {noun}s to check (vacuously true)")
    worst: Fraction | None = None
    wk, wi = -1, -1
    for k, p in enumerate(pts):
        s, i = _min_slack(H, p)
        if worst is None or s < worst:
            worst, wk, wi = s, k, i
    assert worst is not None  # pts is non-empty
    ok = worst >= 0
    if ok:
        detail = (
            f"all {len(pts)} {noun}s satisfy all {m} rows; smallest slack "
            f"{_fmt(worst)} ({noun} {wk}, row {wi})"
        )
    else:
        detail = f"{noun} {wk} violates row {wi} by {_fmt(-worst)}"
    return ExactCheck(ok, what, worst, detail)


def points_in_halfspaces(A: npt.ArrayLike, b: npt.ArrayLike, points: Any) -> ExactCheck:
    """Exactly check that every point satisfies every row of ``A x <= b``.

    Parameters
    ----------
    A : array_like, shape (m, n)
    b : array_like, shape (m,)
    points : array_like, shape (k, n), or a sequence of exact points
        An empty collection is vacuously inside (``ok=True``, ``worst=None``).

    Returns
    -------
    ExactCheck
        ``worst`` is the smallest slack over all points and rows.

    Examples
    --------
    >>> A = [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]
    >>> c = points_in_halfspaces(A, [1.0] * 4, [[0.0, 0.0], [1.0, -1.0]])
    >>> c.ok, c.worst
    (True, Fraction(0, 1))
    >>> points_in_halfspaces(A, [1.0] * 4, [[1.5, 0.0]]).detail
    'point 0 violates row 0 by 0.5'
    """
    H = _hrep(A, b)
    return _points_check(H, _points(points, "points", H.n), "points in {A x <= b}", "point")


def subset_check(V_exact_or_float: Any, A_Q: npt.ArrayLike, b_Q: npt.ArrayLike) -> ExactCheck:
    """Exactly check ``P ⊆ Q`` from the vertices of ``P`` and the rows of ``Q``.

    ``P = conv(V)`` lies in the convex ``Q`` exactly when every vertex does. The verdict
    is about ``conv(V)``: it certifies ``P ⊆ Q`` when ``V`` contains every vertex of ``P``
    (as returned by :func:`exact_vertices`, never merely by a float enumeration).

    Parameters
    ----------
    V_exact_or_float : sequence of exact points, or array_like of shape (k, n)
    A_Q : array_like, shape (m, n)
    b_Q : array_like, shape (m,)

    Returns
    -------
    ExactCheck
        ``worst`` is the smallest slack of a vertex against a row of ``Q``.

    Examples
    --------
    >>> A = [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]
    >>> V = exact_vertices(A, [0.5] * 4, [[0.5, 0.5]])
    >>> subset_check(V, A, [1.0] * 4).ok, subset_check(V, A, [0.25] * 4).ok
    (True, False)
    """
    H = _hrep(A_Q, b_Q, ("A_Q", "b_Q"))
    return _points_check(H, _points(V_exact_or_float, "V", H.n), "P ⊆ Q (vertices of P)", "vertex")


# --------------------------------------------------------------------- vertices


def _eslacks(H: _HRep, x: _Pt) -> list[int]:
    """Integer slack numerators ``Eb_k den − EA_k·num`` over the enumeration rows."""
    num, den = x
    return [bk * den - sum(map(mul, ak, num)) for ak, bk in zip(H.EA, H.Eb)]


def _feasible(H: _HRep, x: _Pt) -> bool:
    """``x`` satisfies every row exactly (stops at the first violated row)."""
    num, den = x
    return all(bk * den >= sum(map(mul, ak, num)) for ak, bk in zip(H.EA, H.Eb))


def _cone_edges(H: _HRep, S: Sequence[int]) -> set[tuple[int, ...]]:
    """Extreme rays of the tangent cone ``{d : A_S d <= 0}`` at a vertex (rank A_S = n).

    Each extreme ray of a pointed cone in R^n is cut out by ``n − 1`` independent tight
    rows, so the rays are among the null vectors of the (n−1)-subsets of ``S``: a null
    vector ``d`` (or ``−d``) is a ray when every row of ``S`` has ``a_s·d <= 0``. For a
    simple vertex (``|S| = n``) this is the ``n`` directions ``A_S d = −c e_k``; for a
    degenerate one, in any dimension, it costs ``C(|S|, n−1)`` small determinants.
    """
    n = H.n
    AS = [H.EA[k] for k in S]
    out: set[tuple[int, ...]] = set()
    for T in combinations(AS, n - 1):
        d = _null_vector(T, n)
        if not any(d):
            continue
        vals = [sum(map(mul, a, d)) for a in AS]
        if all(v <= 0 for v in vals):
            out.add(_primitive(d))
        elif all(v >= 0 for v in vals):
            out.add(_primitive([-v for v in d]))
    return out


def _walk_step(H: _HRep, v: _Pt, slack: list[int], d: Sequence[int]) -> _Pt | None:
    """The far end of the edge from ``v`` along ``d`` (exact ratio test); None for a ray."""
    best_s, best_g = -1, 0
    for ak, s in zip(H.EA, slack):
        g = sum(map(mul, ak, d))
        if g > 0 and (best_s < 0 or s * best_g < best_s * g):
            best_s, best_g = s, g
    if best_s < 0:
        return None
    num, den = v
    # v + (s / (den g)) d  =  (g num + s d) / (den g)
    return _canon([best_g * x + best_s * y for x, y in zip(num, d)], den * best_g)


def _vertex_from_hint(
    H: _HRep,
    h: np.ndarray,
    tol: float,
    Ae: np.ndarray,
    be: np.ndarray,
    norms: np.ndarray,
    max_tries: int = 64,
) -> _Pt | None:
    """Intersect the rows a float hint seems to lie on; return the exact vertex or None."""
    n = H.n
    fs = np.abs(be - Ae @ h) / norms
    near = np.flatnonzero(fs <= tol * (1.0 + float(np.max(np.abs(h)))))
    if len(near) < n:
        return None
    cand = near[np.argsort(fs[near], kind="stable")].tolist()
    # the n closest independent rows first, then other n-subsets of the near rows
    basis, first = _Basis(), []
    for k in cand:
        if basis.add(H.EA[k]):
            first.append(k)
            if len(first) == n:
                break
    if len(first) < n:
        return None
    tries = [tuple(first)]
    if len(cand) > n:
        tries += [c for c in islice(combinations(cand, n), max_tries) if c != tries[0]]
    for S in tries:
        p = _solve([H.EA[k] for k in S], [H.Eb[k] for k in S])
        if p is not None and _feasible(H, p):
            return p
    return None


def _purify(H: _HRep, x: _Pt) -> _Pt | None:
    """From an exactly feasible point, move along null directions of its tight rows until
    ``n`` independent rows are tight: a vertex (at most ``n`` ratio tests, no LP)."""
    n = H.n
    for _ in range(n + 1):
        sl = _eslacks(H, x)
        if any(s < 0 for s in sl):
            return None
        basis = _Basis()
        for k, s in enumerate(sl):
            if s == 0:
                basis.add(H.EA[k])
        if len(basis) == n:
            return x
        for j in range(n):  # complete the tight rows to n − 1 independent ones
            if len(basis) >= n - 1:
                break
            basis.add([int(t == j) for t in range(n)])
        d = _null_vector(basis.rows, n)
        nxt = _walk_step(H, x, sl, d)
        if nxt is None:
            nxt = _walk_step(H, x, sl, [-v for v in d])
        if nxt is None:  # pragma: no cover - excluded by rank A = n, checked before
            return None
        x = nxt
    return None  # pragma: no cover


def _brute_force_vertex(H: _HRep, max_subsets: int) -> _Pt:
    """The first basic feasible point over all n-subsets of rows, or an emptiness proof."""
    n, me = H.n, len(H.EA)
    total = math.comb(me, n)
    if total > max_subsets:
        raise ExactCheckError(
            f"hint_vertices: expected at least one hint near a vertex, got none usable; the "
            f"exact fallback would try C({me}, {n}) = {total} row subsets, more than "
            f"max_subsets = {max_subsets}. Pass float vertices as hints, or raise max_subsets"
        )
    for S in combinations(range(me), n):
        p = _solve([H.EA[k] for k in S], [H.Eb[k] for k in S])
        if p is not None and _feasible(H, p):
            return p
    raise ExactEmptyError(
        f"A, b: expected a non-empty polytope, got an empty one (exactly: the {me} distinct "
        f"rows have rank {n} and none of their {total} basic solutions satisfies them all)"
    )


def exact_vertices(
    A: npt.ArrayLike,
    b: npt.ArrayLike,
    hint_vertices: npt.ArrayLike | None,
    *,
    tol_hint: float = HINT_TOL,
    max_subsets: int = 200_000,
) -> list[ExactPoint]:
    """The exact vertex set of the bounded, full-dimensional polytope ``{x : A x <= b}``.

    Guided by float hints, proved complete without a solver.

    1. **Hints.** For a hint ``h``, the rows with ``|b_i − a_i·h| / ‖a_i‖ <= tol_hint ·
       (1 + ‖h‖∞)`` are taken as active; ``n`` independent ones (closest first; other
       ``n``-subsets of the near rows if that point fails) are intersected exactly, and the
       point is accepted if it satisfies **all** rows exactly. Wrong hints are skipped.
       Hints are tried in order until one gives an exact vertex: one is all the walk
       needs, since it visits (and verifies) every vertex anyway.
    2. **Walk.** At each exact vertex ``v`` with exact active set ``S`` (zero slack), every
       edge direction ``d`` — an extreme ray of ``{d : A_S d <= 0}``, found from the
       ``(n−1)``-subsets of ``S`` (for a simple vertex, the ``n`` solutions of
       ``A_S d = −e_k``; for a degenerate vertex, in any dimension, ``C(|S|, n−1)`` small
       determinants) — is followed to ``v + t d`` with the exact ratio test
       ``t = min_{a_i·d > 0} (b_i − a_i·v) / (a_i·d)``. Neighbours not yet known are added
       and walked in turn, so the walk also enumerates vertices the hints missed.
    3. **Completeness.** The set found is non-empty and closed under adjacency; the graph of
       a polytope is connected (Balinski), so it is all the vertices and
       ``conv(vertices) = {x : A x <= b}``. Full dimension is then checked exactly
       (the vertices' affine hull is R^n).

    If no hint yields a vertex, a feasible hint is pushed to a vertex exactly (ratio tests
    along null directions of its tight rows); failing that, all ``C(m', n)`` subsets of
    the ``m'`` distinct rows are tried (up to ``max_subsets``), which also proves
    emptiness.

    Parameters
    ----------
    A : array_like, shape (m, n)
    b : array_like, shape (m,)
        Floats are taken as exact rationals; ints and Fractions are accepted too. Zero rows
        ``0 <= b_i`` with ``b_i >= 0`` and repeated rows (positive multiples) are harmless.
    hint_vertices : array_like, shape (k, n), or None
        Float guesses of the vertices; any subset, with wrong points, may be given.
    tol_hint : float, keyword-only
        Which rows a hint is taken to lie on (scaled as above). It only guides the search;
        no verdict depends on it.
    max_subsets : int, keyword-only
        Cap on the brute-force fallback used when no hint helps.

    Returns
    -------
    list of tuple of Fraction
        The vertices, each once, in lexicographic order.

    Raises
    ------
    ExactEmptyError
        The polytope is empty (a row ``0 <= b_i < 0``, or no basic solution is feasible).
    ExactUnboundedError
        The set is unbounded: an edge with no blocking row, or rows of rank < n.
    ExactFlatError
        The polytope is lower-dimensional (its exact vertices are attached).
    ExactCheckError
        No hint helped and the brute force would exceed ``max_subsets``.
    DimensionError
        Shapes do not match or an entry is not finite.

    Notes
    -----
    Cost, with ``m`` rows, ``n`` dimensions and ``V`` vertices: per vertex one slack
    vector (``m n`` integer products) and per edge one ratio test (``m n``), i.e.
    ``O(V m n²)`` for simple polytopes, plus ``C(|S|, n−1)`` determinants of order
    ``n − 1`` at a degenerate vertex with ``|S|`` active rows. Integers grow with the
    denominators of the vertices (about ``n`` times the bits of the input floats). The
    brute-force fallback costs ``C(m, n)`` solves of order ``n``.

    Examples
    --------
    >>> A = [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]
    >>> V = exact_vertices(A, [1.0, 1.0, 2.0, 2.0], [[1.0, 2.0]])   # one hint suffices
    >>> [tuple(map(int, v)) for v in V]
    [(-1, -2), (-1, 2), (1, -2), (1, 2)]
    """
    H = _hrep(A, b)
    n = H.n
    if not (isinstance(tol_hint, float | int) and math.isfinite(tol_hint)):
        raise DimensionError(f"tol_hint: expected a positive finite number, got {tol_hint!r}")
    if tol_hint <= 0:
        raise ParameterError(f"tol_hint: expected a positive finite number, got {tol_hint!r}")
    if H.zero_bad is not None:
        i = H.zero_bad
        raise ExactEmptyError(
            f"A, b: expected a non-empty polytope, got row {i} reading 0 <= {float(H.bf[i])!r}"
        )
    basis = _Basis()
    for a in H.EA:
        if basis.add(a) and len(basis) == n:
            break
    if len(basis) < n:
        raise ExactUnboundedError(
            f"A: expected rows spanning R^{n} (a bounded set), got rank {len(basis)}; the set "
            f"contains a line if it is non-empty"
        )
    if hint_vertices is None:
        hints = np.zeros((0, n))
    else:
        try:
            hints = np.asarray(hint_vertices, dtype=float)
        except (TypeError, ValueError) as exc:
            raise DimensionError(
                f"hint_vertices: expected a (k, {n}) array of numbers, got {hint_vertices!r}"
            ) from exc
        if hints.size == 0:
            hints = np.zeros((0, n))
        if hints.ndim != 2 or hints.shape[1] != n:
            raise DimensionError(f"hint_vertices: expected shape (k, {n}), got {hints.shape}")
        if not np.isfinite(hints).all():
            raise DimensionError("hint_vertices: expected finite numbers, got NaN or inf")

    Ae, be = H.Af[list(H.erows)], H.bf[list(H.erows)]
    norms = np.linalg.norm(Ae, axis=1)
    norms[norms == 0] = 1.0  # a float row may underflow to zero; it is only a hint
    # One exact vertex is all the walk needs: it visits every vertex anyway.
    start = next(
        (
            p
            for h in hints
            if (p := _vertex_from_hint(H, h, float(tol_hint), Ae, be, norms)) is not None
        ),
        None,
    )
    if start is None:
        start = next((p for h in hints if (p := _purify(H, _pt(_fracs(h)))) is not None), None)
    if start is None:
        start = _brute_force_vertex(H, max_subsets)

    seen = {start}
    queue = deque([start])
    walked: set[tuple[_Pt, tuple[int, ...]]] = set()  # (w, −d) for each edge v → w done
    while queue:
        v = queue.popleft()
        sl = _eslacks(H, v)
        S = [k for k, s in enumerate(sl) if s == 0]
        for d in _cone_edges(H, S):
            if (v, d) in walked:  # this edge was walked from its other end, which is known
                continue
            w = _walk_step(H, v, sl, d)
            if w is None:
                raise ExactUnboundedError(
                    f"A, b: expected a bounded polytope, got an unbounded edge from vertex "
                    f"{[float(q) for q in _to_exact(v)]} along {list(d)} (no row blocks it)"
                )
            walked.add((w, tuple(-x for x in d)))
            if w not in seen:
                seen.add(w)
                queue.append(w)

    verts = sorted(_to_exact(p) for p in seen)
    p0 = next(iter(seen))
    aff = _Basis()
    for num, den in seen:
        if aff.add([x * p0[1] - y * den for x, y in zip(num, p0[0])]) and len(aff) == n:
            break
    if len(aff) < n:
        raise ExactFlatError(
            f"A, b: expected a full-dimensional polytope, got a flat one: its {len(verts)} exact "
            f"vertices span an affine subspace of dimension {len(aff)} < {n}",
            vertices=verts,
        )
    return verts


# ---------------------------------------------------------------------- algebra


def affine_image(
    M: npt.ArrayLike, x: npt.ArrayLike, *, c: npt.ArrayLike | None = None
) -> ExactPoint:
    """The exact product ``M x`` (plus ``c`` if given).

    Parameters
    ----------
    M : array_like, shape (p, n)
    x : array_like, shape (n,)
    c : array_like, shape (p,), keyword-only, optional

    Returns
    -------
    tuple of Fraction, length p

    Examples
    --------
    >>> affine_image([[2.0, 0.0], [0.0, 0.5]], [1.0, 1.0], c=[0.0, 0.25])
    (Fraction(2, 1), Fraction(3, 4))
    """
    Mm = _matrix(M, "M")
    y = _matvec(Mm, _vector(x, "x", Mm.shape[1]))
    if c is not None:
        y = _add(y, _vector(c, "c", Mm.shape[0]))
    return _to_exact(y)


def _inputs(inputs: Any, m: int) -> list[_Pt]:
    arr = np.asarray(inputs, dtype=object) if not isinstance(inputs, np.ndarray) else inputs
    if arr.size == 0:
        return []
    if arr.ndim == 1 and m == 1:
        arr = arr.reshape(-1, 1)
    return _points(arr, "inputs", m)


def _rollout(Am: _Mat, Bm: _Mat, e: _Pt, us: list[_Pt]) -> list[_Pt]:
    out = [e]
    for u in us:
        e = _add(_matvec(Am, e), _matvec(Bm, u))
        out.append(e)
    return out


def _system(A: Any, B: Any) -> tuple[_Mat, _Mat]:
    Am = _matrix(A, "A")
    n = Am.shape[0]
    if Am.shape != (n, n):
        raise DimensionError(f"A: expected a square matrix, got shape {Am.shape}")
    Bm = _matrix(B, "B", (n, None))
    return Am, Bm


def rollout(
    A: npt.ArrayLike, B: npt.ArrayLike, e0: npt.ArrayLike, inputs: npt.ArrayLike
) -> list[ExactPoint]:
    """Exact states of ``e[k+1] = A e[k] + B u[k]`` from ``e[0] = e0``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, p)
    e0 : array_like, shape (n,)
    inputs : array_like, shape (N, p)
        ``u[0], …, u[N−1]``; a vector of length ``N`` is accepted when ``p == 1``.

    Returns
    -------
    list of tuple of Fraction
        ``[e[0], e[1], …, e[N]]`` (``N + 1`` states).

    Examples
    --------
    >>> states = rollout([[1.0, 0.0], [0.0, 1.0]], [[0.5, 0.0], [0.0, 0.5]], [1.0, 1.0],
    ...                  [[-1.0, 0.0], [-1.0, -2.0]])
    >>> [tuple(map(float, e)) for e in states]
    [(1.0, 1.0), (0.5, 1.0), (0.0, 0.0)]
    """
    Am, Bm = _system(A, B)
    e = _vector(e0, "e0", Am.shape[0])
    return [_to_exact(s) for s in _rollout(Am, Bm, e, _inputs(inputs, Bm.shape[1]))]


def quad_form(x: npt.ArrayLike, Q: npt.ArrayLike) -> Fraction:
    """The exact quadratic form ``xᵀ Q x``.

    Examples
    --------
    >>> quad_form([1.0, 2.0], [[2.0, 0.5], [0.5, 1.0]])
    Fraction(8, 1)
    """
    Qm = _matrix(Q, "Q")
    n = Qm.shape[0]
    if Qm.shape != (n, n):
        raise DimensionError(f"Q: expected a square matrix, got shape {Qm.shape}")
    num, den = _vector(x, "x", n)
    return Fraction(_dot(num, [_dot(r, num) for r in Qm.rows]), Qm.den * den * den)


def _symmetric(Q: Any) -> _Mat:
    Qm = _matrix(Q, "Q")
    n = Qm.shape[0]
    if n == 0 or Qm.shape != (n, n):
        raise DimensionError(f"Q: expected a non-empty square matrix, got shape {Qm.shape}")
    R = Qm.rows
    for i in range(n):
        for j in range(i + 1, n):
            if R[i][j] != R[j][i]:
                raise DimensionError(
                    f"Q: expected an exactly symmetric matrix, got Q[{i},{j}] = "
                    f"{Fraction(R[i][j], Qm.den)} != Q[{j},{i}] = {Fraction(R[j][i], Qm.den)}; "
                    f"symmetrise first, e.g. (Q + Q.T) / 2"
                )
    return Qm


def _sylvester(R: Sequence[Sequence[int]]) -> bool:
    """All leading principal minors > 0 (Bareiss without pivoting: pivot k is minor k+1)."""
    a = [list(r) for r in R]
    n, prev = len(a), 1
    for k in range(n):
        akk = a[k][k]
        if akk <= 0:
            return False
        rk = a[k]
        for i in range(k + 1, n):
            ri, aik = a[i], a[i][k]
            for j in range(k + 1, n):
                ri[j] = (akk * ri[j] - aik * rk[j]) // prev
        prev = akk
    return True


def is_positive_definite(Q: npt.ArrayLike) -> bool:
    """Exactly decide whether the symmetric matrix ``Q`` is positive definite.

    Sylvester's criterion (every leading principal minor is positive), with the minors
    computed by fraction-free elimination. Symmetry is checked exactly first.

    Raises
    ------
    DimensionError
        ``Q`` is not square or not exactly symmetric (symmetrise with ``(Q + Q.T) / 2``,
        which is exactly symmetric in floats).

    Examples
    --------
    >>> is_positive_definite([[2.0, 1.0], [1.0, 2.0]])
    True
    >>> is_positive_definite([[1.0, 2.0], [2.0, 1.0]])
    False
    """
    return _sylvester(_symmetric(Q).rows)


def _shifted_pd(Qm: _Mat, q: Fraction) -> bool:
    # Q − qI = (s·Qi − p·L·I) / (L s) with q = p/s, Q = Qi/L
    p, s = q.numerator, q.denominator
    pl = p * Qm.den
    R = [[s * v - (pl if i == j else 0) for j, v in enumerate(r)] for i, r in enumerate(Qm.rows)]
    return _sylvester(R)


def lambda_min_lower_bound(Q: npt.ArrayLike) -> Fraction:
    """A certified ``q`` with ``Q − q I`` exactly positive definite, so ``q < λ_min(Q)``.

    Starts from the float ``λ_min`` less the margin ``CERT_MARGIN · |λ_min|`` and checks
    ``Q − q I`` exactly (Sylvester); each failure multiplies the margin by 16, until it
    exceeds ``16⁴ · CERT_MARGIN · max|λ|`` (the float error of ``λ_min`` is of order
    ``eps · max|λ|``). Should every try fail, Gershgorin's
    ``min_i (Q_ii − Σ_{j≠i} |Q_ij|) − 1`` is returned, which strict diagonal dominance
    always certifies.

    The bound is strict and certified, not sharp: ``q < λ_min(Q)`` always, so ``q`` is
    negative when ``Q`` is only positive semidefinite (or indefinite), and ``q > 0``
    proves ``Q`` positive definite with ``xᵀ Q x >= q ‖x‖²``.

    Raises
    ------
    DimensionError
        ``Q`` is not square or not exactly symmetric.

    Examples
    --------
    >>> q = lambda_min_lower_bound([[2.0, 0.0], [0.0, 3.0]])
    >>> 2 - 1e-6 < q < 2
    True
    """
    Qm = _symmetric(Q)
    n = Qm.shape[0]
    with np.errstate(over="ignore"):
        Qf = np.array([[float(Fraction(v, Qm.den)) for v in r] for r in Qm.rows])
    if np.isfinite(Qf).all():
        lam = np.linalg.eigvalsh(Qf)
        scale = float(np.max(np.abs(lam))) or 1.0
        margin = CERT_MARGIN * (abs(float(lam[0])) or scale)
        while margin <= 16**4 * CERT_MARGIN * scale:
            q = Fraction(float(lam[0]) - margin)
            if _shifted_pd(Qm, q):
                return q
            margin *= 16
    R = Qm.rows
    g = (
        min(
            Fraction(R[i][i] - sum(abs(R[i][j]) for j in range(n) if j != i), Qm.den)
            for i in range(n)
        )
        - 1
    )
    if not _shifted_pd(Qm, g):  # pragma: no cover - strict diagonal dominance
        raise ExactCheckError("Q: Gershgorin's bound failed the exact check (a bug)")
    return g


# ---------------------------------------------------------------- support, margins


def support_exact(V_exact: Any, a: npt.ArrayLike) -> Fraction:
    """The exact support value ``max_v a·v`` over the points ``V`` (of ``conv V``).

    Examples
    --------
    >>> support_exact([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]], [1.0, 0.5])
    Fraction(3, 2)
    """
    an, ad = _vector(a, "a")
    pts = _points(V_exact, "V_exact", len(an))
    if not pts:
        raise DimensionError("V_exact: expected at least one point, got none")
    return max(Fraction(_dot(an, num), ad * den) for num, den in pts)


def facet_margin_sq(
    A_theta: npt.ArrayLike, b_theta: npt.ArrayLike, V_omega_exact: Any
) -> ExactCheck:
    """A certified ``d²`` for the distance ``d`` from ``conv(V)`` to the boundary of Θ.

    With ``h_i = max_v a_i·v``, returns (in ``worst``) exactly
    ``min_i sign(b_i − h_i) (b_i − h_i)² / ‖a_i‖²``, over the rows with ``a_i ≠ 0``.
    ``ok`` is True exactly when every ``b_i − h_i > 0``, i.e. ``conv(V)`` lies in the
    interior of ``Θ = {A_θ x <= b_θ}``; then ``worst > 0``.

    Exactness: for ``x ∈ Θ`` the distance to the complement of Θ (a union of open
    half-spaces) is ``min_i (b_i − a_i·x)/‖a_i‖`` over **all** rows — a redundant row's
    half-space contains Θ, so its term is never the smaller one. Hence, for ``conv(V)``
    in the interior, ``worst`` is the exact squared distance between ``conv(V)`` and
    ``∂Θ``, whether or not the rows are facets; it is a lower bound for any ``Ω ⊆ conv(V)``
    and exact for ``Ω = conv(V)`` (``V`` must contain every vertex of Ω, e.g. from
    :func:`exact_vertices`; extra points of Ω do no harm).

    Parameters
    ----------
    A_theta : array_like, shape (m, n)
        Rows of Θ (any non-zero rows; they need not be facets or unit vectors).
    b_theta : array_like, shape (m,)
        Right-hand sides of Θ.
    V_omega_exact : sequence of points
        Every vertex of Ω (exact rationals or floats read exactly), e.g. from
        :func:`exact_vertices`.

    Raises
    ------
    DimensionError
        Shapes mismatch, no points, or every row of ``A_θ`` is zero.

    Examples
    --------
    >>> A = [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]
    >>> V = [[0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5], [0.5, -0.5]]
    >>> c = facet_margin_sq(A, [1.0, 1.0, 2.0, 2.0], V)
    >>> c.ok, c.worst
    (True, Fraction(1, 4))
    """
    H = _hrep(A_theta, b_theta, ("A_theta", "b_theta"))
    pts = _points(V_omega_exact, "V_omega_exact", H.n)
    if not pts:
        raise DimensionError("V_omega_exact: expected at least one point, got none")
    what = "conv(V) in the interior of Θ, squared margin"
    best: Fraction | None = None
    bi_ = -1
    for i, (row, bi) in enumerate(zip(H.A, H.b)):
        nrm = _dot(row, row)
        if nrm == 0:
            if bi < 0:
                return ExactCheck(
                    False, what, Fraction(-1), f"row {i} reads 0 <= negative (Θ is empty)"
                )
            continue
        # min over points of the slack (bi den − row·num) / den, by cross-multiplication
        sn: int | None = None
        sd = 1
        for num, den in pts:
            s = bi * den - _dot(row, num)
            if sn is None or s * sd < sn * den:
                sn, sd = s, den
        assert sn is not None  # pts is non-empty (checked above)
        val = Fraction(sn * abs(sn), nrm * sd * sd)
        if best is None or val < best:
            best, bi_ = val, i
    if best is None:
        raise DimensionError("A_theta: expected at least one non-zero row, got none")
    if best > 0:
        return ExactCheck(
            True,
            what,
            best,
            f"smallest margin² {_fmt(best)} at row {bi_} (margin {math.sqrt(float(best)):.6g})",
        )
    how = (
        "touches it (margin 0)"
        if best == 0
        else (f"crosses it (signed squared margin {_fmt(best)})")
    )
    return ExactCheck(
        False, what, best, f"conv(V) is not in the interior of Θ: at row {bi_} it {how}"
    )


# ------------------------------------------------------------- certificate checks


def lambda_cis_check(
    A: npt.ArrayLike,
    B: npt.ArrayLike,
    U_A: npt.ArrayLike,
    U_b: npt.ArrayLike,
    Om_A: npt.ArrayLike,
    Om_b: npt.ArrayLike,
    lam: Fraction | float,
    e_s: npt.ArrayLike,
    V_exact: Any,
    witnesses: npt.ArrayLike,
) -> ExactCheck:
    """Exactly check that ``Ω = {Om_A e <= Om_b}`` is λ-contractive about ``e_s``.

    For every vertex ``v_k`` of Ω with witness input ``w_k``: ``U_A w_k <= U_b`` and
    ``A v_k + B w_k ∈ e_s + λ(Ω − e_s)``, i.e. ``Om_A (A v_k + B w_k − e_s) <=
    λ (Om_b − Om_A e_s)``. By convexity (a point of Ω is a convex combination of
    vertices, and so is its input) this proves λ-contraction of ``conv(V)``; it certifies
    Ω when ``V`` holds all its vertices (:func:`exact_vertices`).

    Parameters
    ----------
    A, B : array_like, shapes (n, n) and (n, p)
        The dynamics ``e⁺ = A e + B u``.
    U_A, U_b : array_like, shapes (q, p) and (q,)
        The admissible inputs ``{U_A u <= U_b}``.
    Om_A, Om_b : array_like, shapes (r, n) and (r,)
        The set Ω ``= {Om_A e <= Om_b}`` checked.
    lam : Fraction or float in (0, 1]
        The contraction factor λ.
    e_s : array_like, shape (n,)
        The contraction centre.
    V_exact : sequence of exact points (k, n)
        The vertices of Ω (e.g. :func:`exact_vertices`); at least one.
    witnesses : array_like, shape (k, p)
        One input per vertex, in the same order.

    Every number is read exactly (floats as their binary value).

    Returns
    -------
    ExactCheck
        ``worst`` is the smallest slack (in Ω's row scaling over λ, and U's rows).

    Examples
    --------
    >>> box = [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]
    >>> V = exact_vertices(box, [1.0] * 4, [[1.0, 1.0]])
    >>> W = [[-float(x) for x in v] for v in V]          # u = -e: the next state is 0.5 e
    >>> I, half = [[1.0, 0.0], [0.0, 1.0]], [[0.5, 0.0], [0.0, 0.5]]
    >>> lambda_cis_check(I, half, box, [1.0] * 4, box, [1.0] * 4, 0.5, [0.0, 0.0], V, W).ok
    True
    """
    Am, Bm = _system(A, B)
    n, p = Am.shape[0], Bm.shape[1]
    HU = _hrep(U_A, U_b, ("U_A", "U_b"))
    HO = _hrep(Om_A, Om_b, ("Om_A", "Om_b"))
    if HU.n != p or HO.n != n:
        raise DimensionError(f"U_A, Om_A: expected {p} and {n} columns, got {HU.n} and {HO.n}")
    lamq = _frac(to_fractions(lam, name="lam"))
    if not 0 < lamq <= 1:
        raise ParameterError(f"lam: expected a number in (0, 1], got {lamq}")
    es = _vector(e_s, "e_s", n)
    V = _points(V_exact, "V_exact", n)
    W = _points(witnesses, "witnesses", p)
    if len(W) != len(V):
        raise DimensionError(f"witnesses: expected one per vertex ({len(V)}), got {len(W)}")
    if not V:
        raise DimensionError("V_exact: expected the vertices of Omega, got none")
    cu = _points_check(HU, W, "witness inputs in U", "witness")
    # y ∈ e_s + λ(Ω − e_s)  ⇔  e_s + (y − e_s)/λ ∈ Ω
    minus_es = (tuple(-t for t in es[0]), es[1])
    nxt = []
    for v, w in zip(V, W):
        y = _add(_matvec(Am, v), _matvec(Bm, w))
        dn, dd = _add(y, minus_es)  # z = e_s + (y − e_s) / λ
        nxt.append(_add(es, _canon([x * lamq.denominator for x in dn], dd * lamq.numerator)))
    co = _points_check(HO, nxt, "A v + B w in e_s + λ(Ω − e_s)", "vertex")
    what = f"Ω is λ-contractive about e_s (λ = {float(lamq):.12g}), vertex witnesses"
    assert cu.worst is not None and co.worst is not None  # V is non-empty (checked above)
    if not cu.ok:
        return ExactCheck(False, what, cu.worst, f"input: {cu.detail}")
    if not co.ok:
        return ExactCheck(
            False, what, co.worst * lamq, f"successor (scaled back to Ω): {co.detail}"
        )
    worst = min(cu.worst, co.worst * lamq)
    return ExactCheck(True, what, worst, f"inputs: {cu.detail}; successors: {co.detail}")


def reach_check(
    A: npt.ArrayLike,
    B: npt.ArrayLike,
    e0: npt.ArrayLike | Sequence[Fraction],
    inputs: npt.ArrayLike,
    V_A: npt.ArrayLike,
    V_b: npt.ArrayLike,
    E_A: npt.ArrayLike,
    E_b: npt.ArrayLike,
    T_A: npt.ArrayLike,
    T_b: npt.ArrayLike,
) -> ExactCheck:
    """Exactly check that ``inputs`` steer ``e0`` into the target inside ``E``.

    With the exact rollout ``e[0] = e0, …, e[N]`` (:func:`rollout`): every ``u[k]`` is in
    ``V = {V_A u <= V_b}``, the states ``e[0], …, e[N−1]`` are in ``E``, and ``e[N]`` is
    in the target ``{T_A e <= T_b}`` — the definition ``Θ_k = Pre(Θ_{k−1})``, ``Θ_0`` the
    target. With ``N = 0`` only ``e0`` in the target is checked.

    Parameters
    ----------
    A, B : array_like, shapes (n, n) and (n, m)
        The dynamics ``e[k+1] = A e[k] + B u[k]``.
    e0 : array_like, shape (n,)
        The initial error.
    inputs : array_like, shape (N, m)
        The input sequence to check.
    V_A, V_b : array_like, shapes (p, m) and (p,)
        The admissible inputs ``{V_A u <= V_b}``.
    E_A, E_b : array_like, shapes (q, n) and (q,)
        The state constraints ``{E_A e <= E_b}``.
    T_A, T_b : array_like, shapes (r, n) and (r,)
        The target ``{T_A e <= T_b}``.

    Every number is read exactly (floats as their binary value).

    Examples
    --------
    >>> box = [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]
    >>> I, h = [[1.0, 0.0], [0.0, 1.0]], [[0.5, 0.0], [0.0, 0.5]]
    >>> reach_check(I, h, [3.0, 0.0], [[-1.0, 0.0], [-1.0, 0.0]], box, [1.0] * 4,
    ...             box, [5.0] * 4, box, [2.0] * 4).ok
    True
    """
    Am, Bm = _system(A, B)
    n, p = Am.shape[0], Bm.shape[1]
    HV = _hrep(V_A, V_b, ("V_A", "V_b"))
    HE = _hrep(E_A, E_b, ("E_A", "E_b"))
    HT = _hrep(T_A, T_b, ("T_A", "T_b"))
    if HV.n != p or HE.n != n or HT.n != n:
        raise DimensionError(
            f"V_A, E_A, T_A: expected {p}, {n}, {n} columns, got {HV.n}, {HE.n}, {HT.n}"
        )
    us = _inputs(inputs, p)
    states = _rollout(Am, Bm, _vector(e0, "e0", n), us)
    parts = [
        ("inputs in V", _points_check(HV, us, "", "input")),
        ("states in E", _points_check(HE, states[:-1], "", "state")),
        ("final state in target", _points_check(HT, states[-1:], "", "state")),
    ]
    what = f"{len(us)}-step input sequence reaches the target inside E"
    bad = [(k, c) for k, c in parts if not c.ok]
    worsts = [c.worst for _, c in parts if c.worst is not None]
    if bad:
        k, c = bad[0]
        return ExactCheck(False, what, c.worst, f"{k}: {c.detail}")
    return ExactCheck(True, what, min(worsts), "; ".join(f"{k}: {c.detail}" for k, c in parts))

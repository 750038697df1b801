"""The :class:`Polytope` value and its algebra (the named functions behind the operators).

See :mod:`segsets.polytope` for the operator table. Vertex enumeration and hulls live in
:mod:`segsets.polytope._vertices`, solver calls in :mod:`segsets.polytope._solvers`,
projection in :mod:`segsets.polytope._project` and the boundedness proofs in
:mod:`segsets.polytope._bounded`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from segsets._validate import as_matrix, as_scalar, as_vector
from segsets.errors import (
    DimensionError,
    EmptySetError,
    UnboundedSetError,
)
from segsets.polytope._bounded import _bounded_certificate, _is_bounded_rows
from segsets.polytope._project import (
    _facet_rows,
    _fourier_motzkin,
    _project_polygon,
    _projection_dims,
    _projection_method,
)
from segsets.polytope._solvers import _chebyshev_lp, _lp, _project_qp
from segsets.polytope._vertices import (
    _checked_vertices,
    _compute_vertices,
    _convex_hull,
    _dual_hull_vertices,
    _extreme_points,
    _hrep_from_points,
    _hull_of_points,
    _interior,
    _normalise,
    _polygon_rows,
)
from segsets.tolerance import COND_MAX, FLAT_TOL, GEOM_TOL, ROUNDING_TOL

__all__ = [
    "Ball",
    "Polytope",
    "cartesian_product",
    "image",
    "intersection",
    "is_subset",
    "minkowski_sum",
    "pontryagin_difference",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Ball:
    """A Euclidean ball: the Chebyshev ball of a polytope (largest inscribed ball)."""

    center: FloatArray
    radius: float


class Polytope:
    """A bounded convex polytope ``{x ∈ R^n : A x <= b}`` (immutable, hashable).

    Do not call the constructor; use :meth:`from_halfspaces`, :meth:`from_vertices`,
    :meth:`box` or :meth:`cube`. The set may be empty (an intersection can be), but is
    always bounded: a public constructor refuses an unbounded H-representation.

    Attributes
    ----------
    A : ndarray, shape (m, n), read-only
        Rows of unit Euclidean norm.
    b : ndarray, shape (m,), read-only
    """

    __slots__ = ("_A", "__weakref__", "_b", "_cache")
    _A: FloatArray
    _b: FloatArray
    _cache: dict[str, Any]
    __array_ufunc__ = None  # let ``ndarray @ Polytope`` reach __rmatmul__

    def __init__(
        self,
        A: FloatArray,
        b: FloatArray,
        *,
        _vertices: FloatArray | None = None,
        _token: object = None,
    ) -> None:
        """Internal: the public constructors call this with rows already normalised.

        Parameters
        ----------
        A, b : ndarray, shapes (m, n) and (m,)
            Unit rows describing a bounded set (copied and made read-only).
        _vertices : ndarray, shape (k, n), keyword-only
            The vertices, when known (cached).
        _token : object, keyword-only
            The module's private token; anything else raises :class:`TypeError`.
        """
        if _token is not _PRIVATE:
            raise TypeError(
                "Polytope() is not called directly; use Polytope.from_halfspaces(A, b), "
                "Polytope.from_vertices(V), Polytope.box(lower, upper) or Polytope.cube(n, r)"
            )
        A = np.array(A, dtype=float)
        b = np.array(b, dtype=float)
        A.setflags(write=False)
        b.setflags(write=False)
        object.__setattr__(self, "_A", A)
        object.__setattr__(self, "_b", b)
        cache: dict[str, Any] = {}
        if _vertices is not None:
            V = np.array(_vertices, dtype=float)
            V.setflags(write=False)
            cache["vertices"] = V
        object.__setattr__(self, "_cache", cache)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("Polytope is immutable")

    # ---------------------------------------------------------------- constructors

    @classmethod
    def _trusted(
        cls,
        A: FloatArray,
        b: FloatArray,
        vertices: FloatArray | None = None,
        normalised: bool = False,
    ) -> Polytope:
        """Build from rows known to describe a bounded set (internal use)."""
        if not normalised:
            A, b = _normalise(A, b)
        return cls(A, b, _vertices=vertices, _token=_PRIVATE)

    @classmethod
    def from_halfspaces(cls, A: ArrayLike, b: ArrayLike) -> Polytope:
        """The polytope ``{x : A x <= b}``.

        Rows are scaled to unit norm. Boundedness is proved by a least-squares certificate
        (2-D: the rows' directions leave no angular gap of π) with no LP; when that fails,
        by one qhull call on the dual points (up to 4-D; the vertices found are kept), and
        last by Stiemke's LP. The set may be empty.

        Parameters
        ----------
        A : array_like, shape (m, n)
        b : array_like, shape (m,)

        Raises
        ------
        DimensionError
            Shapes disagree, or an entry is NaN or infinite.
        UnboundedSetError
            The set is non-empty and unbounded.

        Examples
        --------
        >>> P = Polytope.from_halfspaces([[1, 0], [-1, 0], [0, 2], [0, -2]], [1, 1, 2, 2])
        >>> P.b.tolist()
        [1.0, 1.0, 1.0, 1.0]
        """
        Am = as_matrix("A", A)
        bv = as_vector("b", b, Am.shape[0])
        if Am.shape[1] < 1:
            raise DimensionError(f"A: expected at least one column, got shape {Am.shape}")
        An, bn = _normalise(Am, bv)
        P = cls(An, bn, _token=_PRIVATE)
        if _bounded_certificate(An):
            return P
        n = An.shape[1]
        if 2 <= n <= 4 and (point := _interior(P, solve=True)) is not None:
            # non-empty, and one qhull call on the dual points decides boundedness; keep
            # the vertices it found (the dual hull has one facet per vertex: low dim only)
            V = _checked_vertices(_dual_hull_vertices(An, *point), An, bn)
            if V is not None:
                V.setflags(write=False)
                P._cache["vertices"] = V
                return P
        if not _is_bounded_rows(An) and _lp(np.zeros(An.shape[1]), An, bn) is not None:
            raise UnboundedSetError(
                f"A, b: expected a bounded polytope, got an unbounded set in R^{Am.shape[1]} "
                f"described by {Am.shape[0]} half-spaces"
            )
        return P

    @classmethod
    def from_vertices(cls, V: ArrayLike) -> Polytope:
        """The convex hull of the rows of ``V`` (shape (k, n), k >= 1).

        Examples
        --------
        >>> T = Polytope.from_vertices([[0, 0], [1, 0], [0, 1], [0.2, 0.2]])
        >>> len(T.vertices)
        3
        """
        Vm = as_matrix("V", V)
        if Vm.shape[0] < 1 or Vm.shape[1] < 1:
            raise EmptySetError(f"V: expected at least one point, got shape {Vm.shape}")
        ext, A, b = _hull_of_points(Vm)
        return cls(A, b, _vertices=ext, _token=_PRIVATE)

    @classmethod
    def box(cls, lower: ArrayLike, upper: ArrayLike) -> Polytope:
        """The axis-aligned box ``{x : lower <= x <= upper}``.

        Examples
        --------
        >>> Polytope.box([0, 0], [2, 1]).volume()
        2.0
        """
        lo = as_vector("lower", lower)
        hi = as_vector("upper", upper, lo.shape[0])
        if np.any(hi < lo):
            raise EmptySetError(f"upper: expected upper >= lower elementwise, got {lo} and {hi}")
        n = lo.shape[0]
        A = np.vstack([np.eye(n), -np.eye(n)])
        b = np.concatenate([hi, -lo])
        V = None
        if n <= 12:
            corners = np.array(np.meshgrid(*[[l, h] for l, h in zip(lo, hi)], indexing="ij"))
            V = (
                _extreme_points(corners.reshape(n, -1).T)
                if n <= 2
                else (np.unique(corners.reshape(n, -1).T, axis=0))
            )
        return cls(A, b, _vertices=V, _token=_PRIVATE)

    @classmethod
    def cube(cls, n: int, radius: float, *, center: ArrayLike | None = None) -> Polytope:
        """The ∞-norm ball ``{x : ‖x - center‖∞ <= radius}`` in ``R^n``.

        Parameters
        ----------
        n : int
            Dimension (a positive integer).
        radius : float
            Half-width, ``>= 0``.
        center : array_like, shape (n,), keyword-only
            Centre; the origin by default.

        Examples
        --------
        >>> Polytope.cube(2, 0.5).volume()
        1.0
        """
        if int(n) != n or n < 1:
            raise DimensionError(f"n: expected a positive integer, got {n!r}")
        r = as_scalar("radius", radius, low=0.0)
        c = np.zeros(int(n)) if center is None else as_vector("center", center, int(n))
        return cls.box(c - r, c + r)

    # ------------------------------------------------------------------ basic data

    @property
    def A(self) -> FloatArray:
        return self._A

    @property
    def b(self) -> FloatArray:
        return self._b

    @property
    def dim(self) -> int:
        """Dimension ``n`` of the ambient space."""
        return int(self._A.shape[1])

    @property
    def n_halfspaces(self) -> int:
        return int(self._A.shape[0])

    def __repr__(self) -> str:
        extra = ""
        V = self._cache.get("vertices")
        if V is not None:
            extra = f", vertices={len(V)}"
        return f"Polytope(dim={self.dim}, halfspaces={self.n_halfspaces}{extra})"

    def __eq__(self, other: object) -> bool:
        """Exact equality of the stored representations (no LP). See :meth:`equals`."""
        if not isinstance(other, Polytope):
            return NotImplemented
        return (
            self._A.shape == other._A.shape
            and bool(np.array_equal(self._A, other._A))
            and bool(np.array_equal(self._b, other._b))
        )

    def __hash__(self) -> int:
        # + 0.0 turns -0.0 into 0.0: == (array_equal) does not tell them apart, so neither may hash
        return hash((self._A.shape, (self._A + 0.0).tobytes(), (self._b + 0.0).tobytes()))

    def __reduce__(self) -> tuple[Any, ...]:
        return (_rebuild, (self._A, self._b, self._cache.get("vertices")))

    # ----------------------------------------------------------- cached properties

    def chebyshev_ball(self) -> Ball:
        """The largest inscribed Euclidean ball (one LP, cached).

        Raises
        ------
        EmptySetError
            The polytope is empty.

        Examples
        --------
        >>> B = Polytope.box([0, 0], [4, 2]).chebyshev_ball()
        >>> B.radius
        1.0
        """
        ball = self._chebyshev()
        if ball is None:
            raise EmptySetError("polytope: expected a non-empty set, got an empty one")
        return ball

    def _chebyshev(self) -> Ball | None:
        if "cheb" not in self._cache:
            found = _chebyshev_lp(self._A, self._b)
            ball = None
            if found is not None:
                ball = Ball(center=found[0], radius=found[1])
                ball.center.setflags(write=False)
            self._cache["cheb"] = ball
        return self._cache["cheb"]

    @property
    def is_empty(self) -> bool:
        """``True`` when no point satisfies every row (cached).

        No LP when the origin or the least-squares point is inside; otherwise Clarabel's
        Chebyshev point, and HiGHS decides when that finds none.
        """
        if "vertices" in self._cache:
            return len(self._cache["vertices"]) == 0
        if self.dim == 1:
            return len(self.vertices) == 0
        if _interior(self, solve=True) is not None:
            return False
        return self._chebyshev() is None

    @property
    def is_bounded(self) -> bool:
        """Always ``True``: public constructors refuse unbounded sets."""
        return True

    @property
    def is_full_dimensional(self) -> bool:
        """``True`` when the Chebyshev radius exceeds :data:`~segsets.tolerance.FLAT_TOL`."""
        if self.dim >= 2 and _interior(self, solve=True) is not None:
            return True  # a point with every slack > FLAT_TOL: the ball about it fits
        ball = self._chebyshev()
        return ball is not None and ball.radius > FLAT_TOL

    @property
    def vertices(self) -> FloatArray:
        """Vertices, shape (k, n), read-only; in 2-D in counter-clockwise order.

        Computed on first use (qhull) and cached. An empty polytope has ``k = 0``.
        """
        V = self._cache.get("vertices")
        if V is None:
            source = self._cache.pop("vertices_from", None)
            V = np.array(source()) if source is not None else _compute_vertices(self)
            V.setflags(write=False)
            self._cache["vertices"] = V
        return V

    def interior_point(self) -> FloatArray:
        """The Chebyshev centre (a point of the relative interior when the set is flat)."""
        return self.chebyshev_ball().center

    # ------------------------------------------------------------------ predicates

    def contains(self, x: ArrayLike, *, tol: float = GEOM_TOL) -> bool | NDArray[np.bool_]:
        """Membership of one point (shape (n,)) or many (shape (k, n)), vectorised.

        Permissive: a point whose worst violation is at most ``tol`` counts as inside.

        Examples
        --------
        >>> P = Polytope.cube(2, 1.0)
        >>> P.contains([[0, 0], [1, 1], [1.1, 0]]).tolist()
        [True, True, False]
        """
        X = np.asarray(x, dtype=float)
        single = X.ndim == 1
        X2 = np.atleast_2d(X)
        if X2.ndim != 2 or X2.shape[1] != self.dim:
            raise DimensionError(
                f"x: expected a point of length {self.dim} or an array (k, {self.dim}), "
                f"got shape {X.shape}"
            )
        if not np.all(np.isfinite(X2)):
            raise DimensionError("x: expected finite coordinates, got NaN or inf")
        ok = np.all(X2 @ self._A.T - self._b <= tol, axis=1)
        return bool(ok[0]) if single else ok

    def __contains__(self, x: ArrayLike) -> bool:
        return bool(self.contains(x))

    def support(self, d: ArrayLike) -> float | FloatArray:
        """Support function ``h_P(d) = max_{x ∈ P} d·x`` of one direction or many.

        Exact from the vertices; ``-inf`` for an empty polytope.

        Examples
        --------
        >>> float(Polytope.cube(2, 1.0).support([1, 1]))
        2.0
        """
        D = np.asarray(d, dtype=float)
        single = D.ndim == 1
        D2 = np.atleast_2d(D)
        if D2.shape[1] != self.dim:
            raise DimensionError(
                f"d: expected direction(s) of length {self.dim}, got shape {D.shape}"
            )
        V = self.vertices
        if len(V) == 0:
            out = np.full(D2.shape[0], -np.inf)
        else:
            out = (D2 @ V.T).max(axis=1)
        return float(out[0]) if single else out

    def is_subset(self, other: Polytope, *, tol: float = GEOM_TOL) -> bool:
        """``self ⊆ other``: every vertex of ``self`` within ``tol`` of ``other``'s rows.

        Permissive by ``tol`` (a query, not a safety claim; certified containment is
        :func:`segsets.exact.subset_check`).
        """
        return is_subset(self, other, tol=tol)

    def __le__(self, other: Polytope) -> bool:
        if not isinstance(other, Polytope):
            return NotImplemented
        return is_subset(self, other)

    def __ge__(self, other: Polytope) -> bool:
        if not isinstance(other, Polytope):
            return NotImplemented
        return is_subset(other, self)

    def __lt__(self, other: object) -> bool:
        raise TypeError("P < Q is ambiguous for sets; use P <= Q and not P.equals(Q)")

    def __gt__(self, other: object) -> bool:
        raise TypeError("P > Q is ambiguous for sets; use P >= Q and not P.equals(Q)")

    def __bool__(self) -> bool:
        raise TypeError("the truth value of a Polytope is ambiguous; use P.is_empty")

    def __or__(self, other: object) -> Polytope:
        raise TypeError(
            "a union of polytopes is not convex; use Polytope.from_vertices on both "
            "vertex sets for the convex hull"
        )

    __ror__ = __or__

    def equals(self, other: Polytope, *, tol: float = GEOM_TOL) -> bool:
        """Set equality within ``tol``: ``self ⊆ other`` and ``other ⊆ self`` (permissive)."""
        return is_subset(self, other, tol=tol) and is_subset(other, self, tol=tol)

    # ------------------------------------------------------------------- algebra

    def __and__(self, other: Polytope) -> Polytope:
        if not isinstance(other, Polytope):
            return NotImplemented
        return intersection(self, other)

    def _shift(self, other: Any, op: str) -> FloatArray | None:
        """``other`` as the vector of ``P + v`` / ``P - v``; ``None`` when it is not numeric.

        A numeric array of the wrong shape raises :class:`DimensionError` naming both
        dimensions (rather than falling through to Python's "unsupported operand").
        """
        if other is None:
            return None
        try:
            arr = np.asarray(other, dtype=float)
        except (TypeError, ValueError):
            return None
        if arr.ndim > 1 or arr.size != self.dim:  # (a scalar is a vector in 1-D)
            got = "a scalar" if arr.ndim == 0 else f"shape {arr.shape}"
            raise DimensionError(
                f"P {op} v: expected a vector v of length {self.dim} (the dimension of P), "
                f"got {got}"
            )
        return as_vector("v", arr, self.dim)

    def __add__(self, other: Any) -> Polytope:
        if isinstance(other, Polytope):
            return minkowski_sum(self, other)
        v = self._shift(other, "+")
        return NotImplemented if v is None else self.translate(v)

    __radd__ = __add__

    def __sub__(self, other: Any) -> Polytope:
        if isinstance(other, Polytope):
            return pontryagin_difference(self, other)
        v = self._shift(other, "-")
        return NotImplemented if v is None else self.translate(-v)

    def __rmatmul__(self, M: Any) -> Polytope:
        return image(M, self)

    def __mul__(self, a: Any) -> Polytope:
        if isinstance(a, (int, float, np.integer, np.floating)):
            return self.scale(float(a))
        if isinstance(a, np.ndarray) and a.ndim == 0:
            return self.scale(as_scalar("a", a))
        if isinstance(a, (list, tuple, np.ndarray)):
            shape = np.shape(a)
            raise DimensionError(f"a * P: expected a scalar factor a, got shape {shape}")
        return NotImplemented

    __rmul__ = __mul__

    def __neg__(self) -> Polytope:
        return self.scale(-1.0)

    def translate(self, v: ArrayLike) -> Polytope:
        """``{x + v : x ∈ P}``."""
        t = as_vector("v", v, self.dim)
        V = self._cache.get("vertices")
        return Polytope._trusted(
            self._A, self._b + self._A @ t, None if V is None else V + t, normalised=True
        )

    def scale(self, a: float, *, about: ArrayLike | None = None) -> Polytope:
        """``{c + a (x - c) : x ∈ P}`` with ``c = about`` (the origin by default).

        Examples
        --------
        >>> Polytope.cube(2, 1.0).scale(0.5, about=[1, 1]).vertices.min(axis=0).tolist()
        [0.0, 0.0]
        """
        a = as_scalar("a", a)
        if about is not None:
            c = as_vector("about", about, self.dim)
            return self.translate(-c).scale(a).translate(c)
        V = self._cache.get("vertices")
        if a == 0.0:
            if self.is_empty:
                return self
            return Polytope.from_vertices(np.zeros((1, self.dim)))
        if a > 0:
            return Polytope._trusted(
                self._A, a * self._b, None if V is None else a * V, normalised=True
            )
        return Polytope._trusted(
            -self._A, -a * self._b, None if V is None else a * V, normalised=True
        )

    def preimage(self, M: ArrayLike) -> Polytope:
        """``{x : M x ∈ P}`` for ``M`` of shape (n, k); raises if that set is unbounded."""
        Mm = as_matrix("M", M, (self.dim, None))
        return Polytope.from_halfspaces(self._A @ Mm, self._b)

    def product(self, other: Polytope) -> Polytope:
        """Cartesian product ``P × Q``; see :func:`cartesian_product`."""
        return cartesian_product(self, other)

    def project(self, dims: ArrayLike, *, method: str = "auto") -> Polytope:
        """Exact orthogonal projection onto the coordinates ``dims``.

        ``method="vertices"`` enumerates the vertices (qhull) and takes the hull of their
        coordinates ``dims``; ``"fourier-motzkin"`` eliminates the other coordinates one at
        a time (:func:`_fourier_motzkin`), removing redundant rows after each step, and
        never enumerates vertices. ``"auto"`` picks by the measurement below.

        Measured (``python benchmarks/sets.py --only proj``, median ms; rows marked (old)
        are from commit d47e95d, before vertex enumeration stopped paying an LP, so their
        vertex column is now lower still):

        ===============================================  ========  ===============
        input                                            vertices  fourier-motzkin
        ===============================================  ========  ===============
        random hull 3-D (40 points, 38 rows) → 2-D           0.75            762
        random hull 4-D (12 points, 36 rows) → 2-D           0.94            510
        lifted (e, u) 6-D, 20 rows → 2-D (pre, A sing.)      0.95            111
        (old) random hull 4-D (60 points, 142 rows) → 2-D     4.1          36030
        (old) the same lifted set → 4-D (its e-part)         28.7             51
        cube 8-D (16 rows) → 6-D                              5.7             72
        cube 9-D (18 rows) → 7-D                               49             50
        cube 10-D (20 rows) → 8-D                            1069             70
        ===============================================  ========  ===============

        Rule (``"auto"``): Fourier–Motzkin for ``dim >= 9`` with at most ``4·dim`` rows
        and no cached vertices (vertex count grows like ``2^dim`` while FM's rows stay
        few: from 9-D to 10-D the vertex path grew 22× and FM's 1.4×), vertex enumeration
        otherwise: below 9-D it won every measured case, by 13–10⁴×, since FM pays one
        HiGHS LP (~1 ms) per candidate row per elimination. (Before vertex enumeration
        stopped paying an LP, the 8-D cube took 1052 ms that way and the rule was 7-D.)

        Examples
        --------
        >>> Polytope.box([0, 1, 2], [1, 2, 3]).project([2]).vertices.ravel().tolist()
        [2.0, 3.0]
        >>> Polytope.box([0, 1, 2], [1, 2, 3]).project([2], method="fourier-motzkin").equals(
        ...     Polytope.box([2], [3]))
        True
        """
        idx = _projection_dims(dims, self.dim)
        if _projection_method(self, idx, method) == "vertices":
            V = self.vertices
            if len(V) == 0:
                return _empty(idx.size)
            return _from_points(V[:, idx], full_dim=_known_full_dim(self))
        if self.is_empty:
            return _empty(idx.size)
        A, b = _fourier_motzkin(self._A, self._b, idx)
        return Polytope._trusted(A, b)

    def minimal(self, *, tol: float = GEOM_TOL) -> Polytope:
        """The same set with redundant rows removed (irredundant H-representation).

        For a full-dimensional set a row is kept when the vertices on it span a facet
        (affine rank ``n - 1``), once per facet; a flat set gets the hull's rows.
        """
        if "minimal" in self._cache:
            return self._cache["minimal"]
        V = self.vertices
        if len(V) == 0:
            out = self
        elif not self.is_full_dimensional or self.dim == 1:
            A, b = _hrep_from_points(V)
            out = Polytope._trusted(A, b, V, normalised=True)
        else:
            keep = _facet_rows(self._A, self._b, V, tol)
            out = Polytope._trusted(self._A[keep], self._b[keep], V, normalised=True)
        self._cache["minimal"] = out
        return out

    # ---------------------------------------------------------------- measurements

    def volume(self) -> float:
        """Lebesgue measure in ``R^n`` (length in 1-D, area in 2-D); 0 for a flat set."""
        V = self.vertices
        if len(V) == 0:
            return 0.0
        if self.dim == 1:
            return float(V.max() - V.min())
        if not self.is_full_dimensional:
            return 0.0
        return float(_convex_hull(V).volume)

    def bounding_box(self) -> Polytope:
        """The smallest axis-aligned box containing the set."""
        V = self.vertices
        if len(V) == 0:
            raise EmptySetError("polytope: expected a non-empty set for its bounding box")
        return Polytope.box(V.min(axis=0), V.max(axis=0))

    def project_point(self, x: ArrayLike) -> FloatArray:
        """The point of the set nearest to ``x`` in the Euclidean norm.

        Exact in 1-D and 2-D (closed-form projection on the edges); a QP (Clarabel)
        in higher dimension.

        Examples
        --------
        >>> Polytope.cube(2, 1.0).project_point([3, 0.5]).tolist()
        [1.0, 0.5]
        """
        p = as_vector("x", x, self.dim)
        V = self.vertices
        if len(V) == 0:
            raise EmptySetError("polytope: cannot project onto an empty set")
        if np.all(self._A @ p - self._b <= 0.0):
            return p.copy()
        if self.dim == 1:
            return np.clip(p, V.min(), V.max())
        if self.dim == 2:
            return _project_polygon(V, p)
        return _project_qp(self._A, self._b, p)

    def distance(self, x: ArrayLike) -> float:
        """Euclidean distance from ``x`` to the set (0 inside)."""
        p = as_vector("x", x, self.dim)
        return float(np.linalg.norm(p - self.project_point(p)))


_PRIVATE = object()


def _rebuild(A: FloatArray, b: FloatArray, V: FloatArray | None) -> Polytope:
    return Polytope(A, b, _vertices=V, _token=_PRIVATE)


def _empty(n: int) -> Polytope:
    A = np.zeros((2, n))
    A[0, 0], A[1, 0] = 1.0, -1.0
    return Polytope(A, np.array([-1.0, -1.0]), _vertices=np.zeros((0, n)), _token=_PRIVATE)


def _same_dim(P: Polytope, Q: Polytope, what: str) -> None:
    if not isinstance(P, Polytope) or not isinstance(Q, Polytope):
        raise TypeError(
            f"{what}: expected two Polytope values, got {type(P).__name__} and {type(Q).__name__}"
        )
    if P.dim != Q.dim:
        raise DimensionError(
            f"{what}: expected polytopes of the same dimension, got {P.dim} and {Q.dim}"
        )


def intersection(P: Polytope, Q: Polytope) -> Polytope:
    """``P ∩ Q`` (rows concatenated; call :meth:`Polytope.minimal` to prune)."""
    _same_dim(P, Q, "intersection")
    return Polytope._trusted(np.vstack([P.A, Q.A]), np.concatenate([P.b, Q.b]), normalised=True)


def minkowski_sum(P: Polytope, Q: Polytope) -> Polytope:
    """``P ⊕ Q = {p + q}``: the hull of the pairwise vertex sums.

    Examples
    --------
    >>> S = minkowski_sum(Polytope.cube(2, 1.0), Polytope.cube(2, 0.5))
    >>> S.equals(Polytope.cube(2, 1.5))
    True
    """
    _same_dim(P, Q, "minkowski_sum")
    VP, VQ = P.vertices, Q.vertices
    if len(VP) == 0 or len(VQ) == 0:
        return _empty(P.dim)
    if len(VQ) == 1:
        return P.translate(VQ[0])
    if len(VP) == 1:
        return Q.translate(VP[0])
    if P.dim == 2 and len(VP) >= 3 and len(VQ) >= 3:
        # 2-D vertex lists of 3 or more are hull output: proper ccw polygons (no LP needed)
        return _minkowski_2d(VP, VQ)
    S = (VP[:, None, :] + VQ[None, :, :]).reshape(-1, P.dim)
    return _from_points(S, full_dim=_known_full_dim(P) or _known_full_dim(Q))


def _known_full_dim(P: Polytope) -> bool:
    """``True`` when a cached computation already showed ``P`` full-dimensional."""
    if P._cache.get("cheap") is not None:
        return True
    ball = P._cache.get("cheb")
    return ball is not None and ball.radius > FLAT_TOL


def _from_points(V: FloatArray, *, full_dim: bool = False) -> Polytope:
    """:meth:`Polytope.from_vertices` for points segsets computed (finite, shape checked)."""
    ext, A, b = _hull_of_points(V, full_dim=full_dim)
    return Polytope(A, b, _vertices=ext, _token=_PRIVATE)


def _minkowski_2d(VP: FloatArray, VQ: FloatArray) -> Polytope:
    """Minkowski sum of two convex polygons (ccw vertices) by merging their edges.

    The edges of P ⊕ Q are those of P and of Q sorted by angle (parallel ones joined), so
    walking them from the sum of the two lowest vertices gives the vertices in ccw order,
    and each edge gives a facet: normal ``(e_y, −e_x)/‖e‖`` through its first vertex. This
    is linear in the number of vertices and needs neither qhull nor an LP.
    """

    def edges_from_lowest(V: FloatArray) -> tuple[FloatArray, FloatArray]:
        i = int(np.lexsort((V[:, 0], V[:, 1]))[0])  # lowest, then leftmost
        W = np.concatenate([V[i:], V[: i + 1]])  # closed walk from the lowest vertex
        return W[0], W[1:] - W[:-1]

    p0, EP = edges_from_lowest(VP)
    q0, EQ = edges_from_lowest(VQ)
    E = np.vstack([EP, EQ])
    E = E[np.abs(E).max(axis=1) > 0.0]
    # From the lowest vertex the edge angles increase through [0, 2π): the first edge
    # has e_y >= 0 and the last e_y <= 0, exactly, so no edge wraps round.
    ang = np.arctan2(E[:, 1], E[:, 0])
    ang = np.where(ang < 0.0, ang + 2.0 * np.pi, ang)
    order = np.argsort(ang, kind="stable")
    E, ang = E[order], ang[order]
    starts = np.flatnonzero(np.concatenate([[True], np.diff(ang) > ROUNDING_TOL]))
    first = ang[starts]
    E = np.add.reduceat(E, starts, axis=0)  # join parallel edges
    start = p0 + q0
    if len(E) > 3 and (2.0 * np.pi - first[-1]) + first[0] <= ROUNDING_TOL:
        # the last edge (just below 2π) is parallel to the first (just above 0): join them
        start = start - E[-1]
        E = np.vstack([E[-1] + E[0], E[1:-1]])
    V = start + np.vstack([np.zeros((1, 2)), np.cumsum(E[:-1], axis=0)])
    N, b = _polygon_rows(V, E)
    return Polytope._trusted(N, b, V, normalised=True)


def pontryagin_difference(P: Polytope, Q: Polytope) -> Polytope:
    """``P ⊖ Q = {x : x + Q ⊆ P}``, i.e. rows ``a_i x <= b_i - h_Q(a_i)``.

    This is **not** ``P ⊕ (-Q)``. The result may be empty.

    Examples
    --------
    >>> pontryagin_difference(Polytope.cube(2, 1.0), Polytope.cube(2, 0.25)).equals(
    ...     Polytope.cube(2, 0.75))
    True
    """
    _same_dim(P, Q, "pontryagin_difference")
    if Q.is_empty:
        raise EmptySetError("Q: expected a non-empty subtrahend, got an empty set")
    h = Q.support(P.A)
    return Polytope._trusted(P.A, P.b - h, normalised=True)


def image(M: ArrayLike, P: Polytope) -> Polytope:
    """``{M x : x ∈ P}`` for ``M`` of shape (k, n).

    An invertible square ``M`` maps the rows (``A M⁻¹``); otherwise the vertices.
    """
    Mm = as_matrix("M", M, (None, P.dim))
    if Mm.shape[0] == Mm.shape[1] and np.linalg.cond(Mm) < COND_MAX:
        Minv = np.linalg.inv(Mm)
        reflect = Mm.shape[0] == 2 and np.linalg.det(Mm) < 0

        def mapped() -> FloatArray:
            V = P.vertices @ Mm.T
            return V[::-1] if reflect else V  # a reflection turns ccw into cw; keep ccw

        out = Polytope._trusted(P.A @ Minv, P.b, mapped() if "vertices" in P._cache else None)
        if "vertices" not in P._cache:
            # Vertices on demand from P's (cached on P, so an image of the same input set
            # taken again, as in a recursion X ⊕ (−B U), enumerates U once, not each time).
            out._cache["vertices_from"] = mapped
        return out
    V = P.vertices
    if len(V) == 0:
        return _empty(Mm.shape[0])
    return Polytope.from_vertices(V @ Mm.T)


def cartesian_product(P: Polytope, Q: Polytope) -> Polytope:
    """``P × Q ⊂ R^{n+m}``."""
    if not isinstance(P, Polytope) or not isinstance(Q, Polytope):
        raise TypeError("cartesian_product: expected two Polytope values")
    n, m = P.dim, Q.dim
    A = np.block([[P.A, np.zeros((P.n_halfspaces, m))], [np.zeros((Q.n_halfspaces, n)), Q.A]])
    return Polytope._trusted(A, np.concatenate([P.b, Q.b]), normalised=True)


def is_subset(P: Polytope, Q: Polytope, *, tol: float = GEOM_TOL) -> bool:
    """``P ⊆ Q``, checked at the vertices of ``P`` against the rows of ``Q``.

    Permissive: a vertex violating a row of ``Q`` by at most ``tol`` counts as inside.

    Parameters
    ----------
    P, Q : Polytope
        Sets of the same dimension.
    tol : float, keyword-only
        Permitted violation of a row of ``Q`` (default :data:`~segsets.tolerance.GEOM_TOL`).
    """
    _same_dim(P, Q, "is_subset")
    V = P.vertices
    if len(V) == 0:
        return True
    return bool((V @ Q.A.T - Q.b <= tol).all())

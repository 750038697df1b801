"""The ``Polytope`` value: bounded convex polytopes in any dimension and their algebra.

A :class:`Polytope` is an immutable, hashable value ``{x : A x <= b}`` whose rows are
normalised to unit Euclidean norm, so that a slack ``b_i - a_i x`` is a distance.
Vertices, the Chebyshev ball and emptiness are computed on first use and cached;
caches never change an answer. ``repr`` never solves an LP or enumerates vertices.

The H-representation is primary. Hulls come from :class:`scipy.spatial.ConvexHull`
(the 2-D dual hull of vertex enumeration: GEOS through shapely) and LPs from HiGHS
(:func:`scipy.optimize.linprog`).
qhull's convention ``[A, -b]`` (``A x - b <= 0``) is converted in exactly one place,
:func:`_qhull_equations_to_hrep`.

Vertices of ``{x : A x <= b}`` come from one hull of the dual points ``a_i / s_i``, the
rows scaled by their slacks at an interior point. That point is found without an LP when
it can be: the origin, or the least-squares point of ``A x = b`` (:func:`_cheap_interior`);
otherwise Clarabel solves the Chebyshev LP for it, and HiGHS when that fails. Whatever the
point, qhull's vertices are accepted only when every row holds and every vertex lies on
``n`` rows (:func:`_checked_vertices`); else the Chebyshev centre from HiGHS and
:class:`scipy.spatial.HalfspaceIntersection` are used. ``from_halfspaces`` proves
boundedness by a least-squares certificate (:func:`_bounded_certificate`) before it falls
back on qhull or the Stiemke LP. Measured in ``benchmarks/sets.py``.

Operators are thin sugar over the named functions:

======================  ===========================================================
``P + Q``               :func:`minkowski_sum` (``P + v`` translates by a vector)
``P - Q``               :func:`pontryagin_difference`, ``{x : x + Q ⊆ P}`` — **not**
                        ``P + (-Q)``; ``P - v`` translates by ``-v``
``M @ P``               :func:`image` ``{M x : x ∈ P}``
``P.preimage(M)``       ``{x : M x ∈ P}``
``a * P``               scaling about the origin
``P & Q``               :func:`intersection`
``x in P``              membership (permissive by :data:`~segsets.tolerance.GEOM_TOL`)
``P <= Q``              :func:`is_subset` (permissive by the same tolerance)
======================  ===========================================================

``P | Q`` (a union is not convex), ``P < Q`` and ``bool(P)`` raise :class:`TypeError`.
``P == Q`` compares the stored representations exactly (cheap, hashable);
:meth:`Polytope.equals` compares the sets, within a tolerance.

Examples
--------
>>> from segsets import Polytope
>>> P = Polytope.box([-1, -1], [1, 1])
>>> P
Polytope(dim=2, halfspaces=4, vertices=4)
>>> P.vertices.shape
(4, 2)
>>> [0.5, 0.5] in P, [2, 0] in P
(True, False)
>>> Q = P + Polytope.box([-0.5, -0.5], [0.5, 0.5])
>>> float(Q.support([1, 0]))
1.5
>>> R = P - Polytope.box([-0.5, -0.5], [0.5, 0.5])
>>> round(R.volume(), 12)
1.0
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

from segsets._validate import as_matrix, as_scalar, as_vector
from segsets.errors import (
    DimensionError,
    EmptySetError,
    ParameterError,
    SolverError,
    UnboundedSetError,
)
from segsets.tolerance import FLAT_TOL, GEOM_TOL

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


# --------------------------------------------------------------------------- LP helper


_TIGHT = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}


def _lp(
    c: FloatArray,
    A_ub: FloatArray,
    b_ub: FloatArray,
    bounds: Any = None,
    A_eq: FloatArray | None = None,
    b_eq: FloatArray | None = None,
    tight: bool = False,
) -> Any:
    """Solve an LP with HiGHS; return the result, or ``None`` when infeasible.

    ``tight=True`` lowers HiGHS's feasibility tolerances to 1e-10 (for witnesses that
    an exact checker will re-verify). Any status other than optimal or infeasible
    (unbounded, iteration limit, numerical trouble) raises :class:`SolverError` with
    HiGHS's own message.
    """
    n = c.shape[0]
    if bounds is None:
        bounds = [(None, None)] * n
    res = linprog(
        c,
        A_ub=A_ub,
        b_ub=b_ub,
        A_eq=A_eq,
        b_eq=b_eq,
        bounds=bounds,
        method="highs",
        options=_TIGHT if tight else None,
    )
    if res.status == 0:
        return res
    if res.status == 2:
        return None
    raise SolverError(f"LP failed (HiGHS status {res.status}): {res.message}")


# --------------------------------------------------------------------- H/V conversions


def _normalise(A: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Scale rows to unit norm; drop zero rows that hold (``0 <= b``), keep an infeasible one."""
    norms = np.sqrt(np.einsum("ij,ij->i", A, A))
    zero = norms <= 1e-14
    if zero.any():
        if (b[zero] < -GEOM_TOL).any():
            # 0 <= b with b < 0: the set is empty; keep one canonical infeasible row.
            n = A.shape[1]
            e = np.zeros((2, n))
            e[0, 0], e[1, 0] = 1.0, -1.0
            return e, np.array([-1.0, -1.0])
        A, b, norms = A[~zero], b[~zero], norms[~zero]
    return A / norms[:, None], b / norms


#: qhull options tried, in order, when its defaults fail on nearly degenerate points: exact
#: pre-merges, then wide merges allowed (found: 4-D Minkowski sums of 80 and 1353 points
#: where the defaults stop with "QH6271 topology error ... wide merge due to dupridge").
#: Never "Qbb": it rescales the last coordinate, and SciPy returns the facet equations in
#: the rescaled coordinates (rows off by 1.0 and 2.7 on those two sums, found at 400
#: examples), after rescaling the caller's array in place.
_QHULL_RETRY_OPTIONS = ("Qx", "Q12")


def _convex_hull(points: FloatArray) -> ConvexHull:
    """:class:`scipy.spatial.ConvexHull`, retried with :data:`_QHULL_RETRY_OPTIONS`.

    A retried hull is kept only if every point satisfies its facet equations within
    GEOM_TOL (relative to the points' size): options that let qhull merge widely can leave
    points outside. Raises :class:`QhullError` when every attempt fails (e.g. flat input).
    """
    try:
        return ConvexHull(points)
    except QhullError as first:
        if "QH6154" in str(first) or "QH6214" in str(first):
            raise  # flat input, or too few points: no option helps
        tol = GEOM_TOL * max(1.0, float(abs(points).max()))
        for opt in _QHULL_RETRY_OPTIONS:
            try:
                hull = ConvexHull(points, qhull_options=opt)
            except QhullError:
                continue
            eq = hull.equations
            if float((points @ eq[:, :-1].T + eq[:, -1]).max()) <= tol:
                return hull
        raise


def _qhull_equations_to_hrep(equations: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Convert qhull's facet equations ``[a, c]`` (``a x + c <= 0``) to ``A x <= b``.

    This is the only place where qhull's sign convention is turned round. qhull
    triangulates facets in dimension >= 3, so coplanar facets are merged here.
    """
    # qhull's normals have unit length already, and the simplices of one triangulated
    # facet carry bitwise-equal copies of its equation: keep one
    equations = equations[_unique_rows(equations)]
    return equations[:, :-1], -equations[:, -1]


def _affine_basis(points: FloatArray, tol: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Affine hull of ``points``: origin, orthonormal basis (n×d), normal complement (n×(n-d))."""
    x0 = points.mean(axis=0)
    X = points - x0
    scale = max(1.0, float(np.abs(points).max()))
    # Only Vt (n×n) is needed: full_matrices=True would also build U, a k×k matrix.
    # With k < n the reduced Vt lacks rows of the complement, so ask for the full one.
    _, s, Vt = np.linalg.svd(X, full_matrices=X.shape[0] < X.shape[1])
    d = int(np.sum(s > tol * scale * max(1, points.shape[0]) ** 0.5))
    return x0, Vt[:d].T, Vt[d:].T


def _hrep_from_points(points: FloatArray, tol: float = FLAT_TOL) -> tuple[FloatArray, FloatArray]:
    """H-representation of the convex hull of ``points`` (any affine dimension)."""
    n = points.shape[1]
    if n == 1:
        lo, hi = float(points.min()), float(points.max())
        return np.array([[1.0], [-1.0]]), np.array([hi, -lo])
    x0, basis, normals = _affine_basis(points, tol)
    d = basis.shape[1]
    if d == n:
        try:
            hull = _convex_hull(points)
        except QhullError as exc:  # pragma: no cover - qhull failing on a full-dim set
            raise SolverError(f"qhull failed on the hull of {len(points)} points: {exc}") from exc
        return _qhull_equations_to_hrep(hull.equations)
    rows_A: list[FloatArray] = []
    rows_b: list[FloatArray] = []
    if d > 0:
        Z = (points - x0) @ basis
        Ad, bd = _hrep_from_points(Z, tol)
        # z = basisᵀ (x - x0):  Ad basisᵀ x <= bd + Ad basisᵀ x0
        rows_A.append(Ad @ basis.T)
        rows_b.append(bd + Ad @ basis.T @ x0)
    W = normals.T
    rows_A += [W, -W]
    rows_b += [W @ x0, -(W @ x0)]
    A, b = np.vstack(rows_A), np.concatenate(rows_b)
    return _normalise(A, b)


def _hull_of_points(
    points: FloatArray, tol: float = FLAT_TOL, *, full_dim: bool = False
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Extreme points (2-D: counter-clockwise) and rows of ``conv(points)``, one hull call.

    (GEOS was tried for 2-D: once its output was checked, which it needs, since it returned
    a ring that is not convex for a subnormal coordinate, it was slower than qhull.)
    ``full_dim=True`` says the hull is known to be full-dimensional (e.g. a Minkowski sum
    with a full-dimensional term), so the affine-rank test is skipped.

    A full-dimensional hull comes from one qhull call giving both vertices and facets;
    flat hulls go through their affine hull (:func:`_extreme_points`,
    :func:`_hrep_from_points`).
    """
    n = points.shape[1]
    if n >= 2 and len(points) > n and (full_dim or _clearly_full_dimensional(points, tol)):
        try:
            hull = _convex_hull(points)
        except QhullError as exc:  # pragma: no cover - qhull failing on a full-dim set
            raise SolverError(f"qhull failed on the hull of {len(points)} points: {exc}") from exc
        V = points[hull.vertices]  # 2-D: counter-clockwise
        # vertices closer than GEOM_TOL (relative) are one, as vertex enumeration from
        # rows has them (else a product with this set would count them once, the set
        # twice: found in 2-D, then in 3-D with (1e-12, 0, 0) and (0, 0, 0))
        W = V if _clearly_apart(V) else _drop_near_duplicates(V)
        if n == 2 and len(W) < len(V) and len(W) >= 3:
            A, b = _polygon_rows(W)  # the order is kept, so the rows follow from the edges
            return W, A, b
        A, b = _qhull_equations_to_hrep(hull.equations)
        return (W if len(W) > n else V), A, b
    ext = _extreme_points(points, tol)
    A, b = _hrep_from_points(ext, tol)
    return ext, A, b


def _clearly_full_dimensional(points: FloatArray, tol: float) -> bool:
    """``True`` when the points' affine hull is R^n by far more than :func:`_affine_basis`'s
    threshold, judged from the n×n scatter matrix (no SVD of the k×n points).

    Its eigenvalues are the squared singular values of the centred points, but squaring
    loses their small end to rounding, so only a margin of 1000× the SVD test's threshold
    counts; anything closer returns ``False`` and the caller takes the SVD path.
    """
    X = points - points.mean(axis=0)
    w = np.linalg.eigvalsh(X.T @ X)
    scale = max(1.0, float(abs(points).max()))
    return float(w[0]) > (1e3 * tol * scale) ** 2 * len(points)


def _polygon_rows(V: FloatArray, E: FloatArray | None = None) -> tuple[FloatArray, FloatArray]:
    """Unit rows of a convex polygon from its counter-clockwise vertices, one per edge.

    ``E`` (edge ``i`` runs from ``V[i]`` to ``V[i+1]``) is taken from ``V`` unless given.
    """
    if E is None:
        E = np.concatenate([V[1:], V[:1]]) - V
    N = np.column_stack([E[:, 1], -E[:, 0]])
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    return N, np.einsum("ij,ij->i", N, V)


def _extreme_points(
    points: FloatArray, tol: float = FLAT_TOL, *, full_dim: bool = False
) -> FloatArray:
    """The extreme points of ``conv(points)``; in 2-D in counter-clockwise order.

    ``full_dim=True`` says the hull is known to be full-dimensional (the points are the
    vertices of a set whose Chebyshev radius exceeds ``FLAT_TOL``): the affine-rank test,
    whose threshold is not the radius test, is then skipped.
    """
    if len(points) == 0:
        return points
    n = points.shape[1]
    if n == 1:
        lo, hi = points.min(), points.max()
        return np.array([[lo], [hi]]) if hi - lo > tol else np.array([[lo]])
    if full_dim:
        x0, basis = points[0], np.eye(n)
    else:
        x0, basis, _ = _affine_basis(points, tol)
    d = basis.shape[1]
    if d == 0:
        return x0[None, :]
    if d == n:
        try:
            hull = _convex_hull(points)
        except QhullError as exc:  # pragma: no cover
            raise SolverError(f"qhull failed on the hull of {len(points)} points: {exc}") from exc
        return points[hull.vertices]
    Z = (points - x0) @ basis
    ext = _extreme_points(Z, tol)
    return x0 + ext @ basis.T


# ------------------------------------------------------------------------- the value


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
    __array_ufunc__ = None  # let ``ndarray @ Polytope`` reach __rmatmul__

    def __init__(
        self,
        A: FloatArray,
        b: FloatArray,
        *,
        _vertices: FloatArray | None = None,
        _token: object = None,
    ) -> None:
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
            n = self.dim
            c = np.zeros(n + 1)
            c[-1] = -1.0
            A_ub = np.hstack([self._A, np.ones((self.n_halfspaces, 1))])
            bounds = [(None, None)] * n + [(0.0, None)]
            try:
                res = _lp(c, A_ub, self._b, bounds=bounds, tight=True)
            except SolverError:
                # HiGHS can stall at its tightest tolerances (status 4); its default ones
                # do, and the radius below is re-derived from the centre either way.
                res = _lp(c, A_ub, self._b, bounds=bounds)
            ball = None
            if res is not None:
                x = np.asarray(res.x[:n])
                # HiGHS's solution is feasible to a tolerance only: take the radius the
                # centre really has (rows are unit vectors: the least slack is that radius).
                r = float(np.min(self._b - self._A @ x)) if self.n_halfspaces else 0.0
                ball = Ball(center=x, radius=max(0.0, min(r, float(res.x[-1]))))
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

    def __add__(self, other: Any) -> Polytope:
        if isinstance(other, Polytope):
            return minkowski_sum(self, other)
        try:
            v = as_vector("v", other, self.dim)
        except DimensionError:
            return NotImplemented
        return self.translate(v)

    __radd__ = __add__

    def __sub__(self, other: Any) -> Polytope:
        if isinstance(other, Polytope):
            return pontryagin_difference(self, other)
        try:
            v = as_vector("v", other, self.dim)
        except DimensionError:
            return NotImplemented
        return self.translate(-v)

    def __rmatmul__(self, M: Any) -> Polytope:
        return image(M, self)

    def __mul__(self, a: Any) -> Polytope:
        if isinstance(a, (int, float, np.integer, np.floating)):
            return self.scale(float(a))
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
        idx = np.asarray(dims, dtype=int).ravel()
        if idx.size == 0 or np.any(idx < 0) or np.any(idx >= self.dim) or len(set(idx)) != idx.size:
            raise DimensionError(
                f"dims: expected distinct coordinates in 0..{self.dim - 1}, got {idx.tolist()}"
            )
        if method not in ("auto", "vertices", "fourier-motzkin"):
            raise ParameterError(
                f"method: expected 'auto', 'vertices' or 'fourier-motzkin', got {method!r}"
            )
        if method == "auto":
            method = _auto_projection_method(self, idx)
        if method == "vertices":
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
        n = self.dim
        if len(V) == 0:
            out = self
        elif not self.is_full_dimensional or n == 1:
            A, b = _hrep_from_points(V)
            out = Polytope._trusted(A, b, V, normalised=True)
        else:
            scale = max(1.0, float(np.abs(V).max()))
            slack = self._b[:, None] - self._A @ V.T  # (m, k)
            tight = slack <= tol * scale * 10
            keep: list[int] = []
            seen: set[bytes] = set()
            for i in range(self.n_halfspaces):
                on = V[tight[i]]
                if len(on) < n:
                    continue
                if n > 1 and np.linalg.matrix_rank(on[1:] - on[0], tol=1e-9 * scale) < n - 1:
                    continue
                key = np.packbits(tight[i]).tobytes()
                if key in seen:
                    continue
                seen.add(key)
                keep.append(i)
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


# ------------------------------------------------------------------- projection (FM)


def _auto_projection_method(P: Polytope, idx: NDArray[np.int_]) -> str:
    """The faster projection method for ``P`` by the rule in :meth:`Polytope.project`."""
    if P.dim >= 9 and P.n_halfspaces <= 4 * P.dim and "vertices" not in P._cache:
        return "fourier-motzkin"
    return "vertices"


def _dedup_rows(A: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Normalise rows, drop zero rows (``0 <= b`` holds on a non-empty set) and duplicates.

    Rows with the same direction (to 1e-12) keep only the smallest right-hand side.
    """
    norms = np.linalg.norm(A, axis=1)
    keep = norms > 1e-12
    A, b = A[keep] / norms[keep, None], b[keep] / norms[keep]
    if len(A) == 0:
        return A, b
    keys = np.round(A, 12)
    order = np.lexsort((b, *keys.T[::-1]))  # by direction, then by b ascending
    A, b, keys = A[order], b[order], keys[order]
    first = np.ones(len(A), dtype=bool)
    first[1:] = np.any(keys[1:] != keys[:-1], axis=1)
    return A[first], b[first]


def _remove_redundant(
    A: FloatArray, b: FloatArray, tol: float = GEOM_TOL
) -> tuple[FloatArray, FloatArray]:
    """Drop rows implied by the others: row i goes iff ``max a_i x`` over the rest ``<= b_i + tol``.

    The LP keeps row i relaxed to ``a_i x <= b_i + 1`` so that it stays bounded when the
    remaining rows alone are not; rows found redundant are removed as the scan proceeds.
    """
    m = len(A)
    active = np.ones(m, dtype=bool)
    scale = max(1.0, float(np.abs(b).max())) if m else 1.0
    for i in range(m):
        active[i] = False
        Ai = np.vstack([A[active], A[i]])
        bi = np.concatenate([b[active], [b[i] + 1.0]])
        res = _lp(-A[i], Ai, bi)
        if res is None or -res.fun > b[i] + tol * scale:
            active[i] = True
    return A[active], b[active]


def _fourier_motzkin(
    A: FloatArray, b: FloatArray, idx: NDArray[np.int_]
) -> tuple[FloatArray, FloatArray]:
    """Rows of the projection of the non-empty ``{x : A x <= b}`` onto coordinates ``idx``.

    Eliminates the other coordinates one at a time (the one with the fewest new rows
    ``|pos| · |neg|`` first): each row with a positive coefficient is combined with each
    row with a negative one so that the coordinate cancels; rows with a zero coefficient
    are kept. After each elimination duplicates are removed, then redundant rows by LP.
    The columns of the result are in the order of ``idx``.
    """
    A, b = _remove_redundant(*_dedup_rows(np.asarray(A, float), np.asarray(b, float)))
    cols = list(range(A.shape[1]))
    elim = [c for c in cols if c not in set(idx.tolist())]
    while elim:
        j_best, best = 0, None
        for j, c in enumerate(elim):
            k = cols.index(c)
            cost = int(np.sum(A[:, k] > 1e-12)) * int(np.sum(A[:, k] < -1e-12))
            if best is None or cost < best:
                j_best, best = j, cost
        c = elim.pop(j_best)
        k = cols.index(c)
        a = A[:, k]
        pos, neg, zero = a > 1e-12, a < -1e-12, np.abs(a) <= 1e-12
        Ap, bp = A[pos] / a[pos, None], b[pos] / a[pos]  # x_k <= bp - (rest)
        An, bn = A[neg] / -a[neg, None], b[neg] / -a[neg]  # -x_k <= bn - (rest)
        newA = (Ap[:, None, :] + An[None, :, :]).reshape(-1, A.shape[1])
        newb = (bp[:, None] + bn[None, :]).ravel()
        A = np.delete(np.vstack([A[zero], newA]), k, axis=1)
        b = np.concatenate([b[zero], newb])
        cols.pop(k)
        A, b = _remove_redundant(*_dedup_rows(A, b))
    order = [cols.index(int(c)) for c in idx]
    return A[:, order], b


def _rebuild(A: FloatArray, b: FloatArray, V: FloatArray | None) -> Polytope:
    return Polytope(A, b, _vertices=V, _token=_PRIVATE)


def _empty(n: int) -> Polytope:
    A = np.zeros((2, n))
    A[0, 0], A[1, 0] = 1.0, -1.0
    return Polytope(A, np.array([-1.0, -1.0]), _vertices=np.zeros((0, n)), _token=_PRIVATE)


def _bounded_certificate(A: FloatArray) -> bool:
    """``True`` when a cheap certificate proves ``{x : A x <= b}`` bounded (any ``b``).

    In the plane: the rows' directions leave no angular gap of π or more. Otherwise:

    ``y = 1 − A A⁺ 1`` is the projection of the ones vector onto the null space of ``Aᵀ``.
    If ``d`` were a direction of recession (``A d <= 0``, ``‖d‖ = 1``), then
    ``(Aᵀy)·d = Σ y_i a_i·d <= −y_min ‖A d‖₁ <= −y_min σ_min(A)``, so
    ``y_min σ_min > ‖Aᵀ y‖`` rules every such ``d`` out (σ_min bounded below by
    ``‖(AᵀA)⁻¹‖_F^{-1/2}``). The test asks for that with a
    margin (twice the residual, plus ``1e-9 ‖y‖∞``, so a set bounded only through rows
    tilted by ~1e-14 goes to the LP); ``False`` means "not proved": ask the Stiemke LP.
    No LP, no hull: one n×n inverse.
    """
    m, n = A.shape
    if m <= n:
        return False
    if n == 2:
        # in the plane: bounded iff the rows' directions leave no gap of π or more (then
        # every direction d is within π/2 of some row a_i, and a_i·d > 0)
        ang = np.arctan2(A[:, 1], A[:, 0])
        ang.sort()
        gap = max(float((ang[1:] - ang[:-1]).max()), 2.0 * np.pi - float(ang[-1] - ang[0]))
        return gap < np.pi - 1e-9
    G = A.T @ A
    try:
        Gi = np.linalg.inv(G)
    except np.linalg.LinAlgError:
        return False
    # σ_min(A)² = 1/‖G⁻¹‖₂ >= 1/‖G⁻¹‖_F; rank-deficient (or nearly): the LP decides
    with np.errstate(over="ignore", invalid="ignore"):
        gi = float(np.sqrt((Gi * Gi).sum()))
    if not np.isfinite(gi) or gi * float(np.trace(G)) > 1e12:
        return False
    y = 1.0 - A @ (Gi @ A.sum(axis=0))  # 1 minus the least-squares fit of A z = 1
    resid = float(np.linalg.norm(A.T @ y))
    return float(y.min()) / np.sqrt(gi) > 2.0 * resid + 1e-9 * float(abs(y).max())


def _is_bounded_rows(A: FloatArray) -> bool:
    """Bounded iff rank A = n and some y >= 1 has Aᵀ y = 0 (Stiemke's alternative)."""
    m, n = A.shape
    if m <= n or np.linalg.matrix_rank(A) < n:
        return False
    res = _lp(
        np.zeros(m),
        np.zeros((1, m)),
        np.zeros(1),
        bounds=[(1.0, None)] * m,
        A_eq=A.T,
        b_eq=np.zeros(n),
    )
    return res is not None


#: A point found without an LP (:func:`_cheap_interior`) is used as qhull's interior point
#: when its least slack exceeds FLAT_TOL and is at least this fraction of its largest.
#: A long thin box about its centre has a ratio of (width / length) and qhull's vertices
#: from there are exact to ~1e-13 (measured down to 2e-8); whatever the ratio, the vertices
#: qhull returns are accepted only after :func:`_checked_vertices` (every row satisfied,
#: every vertex on at least n rows, both to GEOM_TOL), and the LPs are used otherwise.
CHEAP_INTERIOR_RATIO = 1e-8


def _cheap_interior(A: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray] | None:
    """A point well inside ``{x : A x <= b}`` found without an LP, with its slacks.

    Tries the origin (inside every set of the paper: errors about ``e_s = 0``), then the
    least-squares point of ``A x = b`` (the point nearest, in the sum of squared distances,
    to all facet hyperplanes: the symmedian point of a triangle, translation-equivariant).
    A candidate is taken when its least slack exceeds :data:`FLAT_TOL` and is at least
    :data:`CHEAP_INTERIOR_RATIO` times its largest; ``None`` means "use the Chebyshev LP".
    """
    m, n = A.shape
    if m <= n:
        return None

    def clearly_inside(s: FloatArray) -> bool:
        lo, hi = float(s.min()), float(s.max())
        return lo > FLAT_TOL and lo >= CHEAP_INTERIOR_RATIO * hi

    if clearly_inside(b):  # the origin, whose slacks are b
        return np.zeros(n), b
    try:  # normal equations: n×n, and the candidate is checked below anyway
        x = np.linalg.solve(A.T @ A, A.T @ b)
    except np.linalg.LinAlgError:
        return None
    s = b - A @ x
    return (x, s) if clearly_inside(s) else None


def _interior_by_clarabel(A: FloatArray, b: FloatArray) -> FloatArray | None:
    """A point with every slack above FLAT_TOL from Clarabel's solve of the Chebyshev LP.

    Interior-point iterates end near the centre of the optimal face, a good point for
    qhull. Only the returned point is used, after its slacks are recomputed here; any
    status but solved, or a point without clear slack, gives ``None`` (HiGHS decides).
    """
    import clarabel
    from scipy import sparse

    m, n = A.shape
    G = np.zeros((m + 1, n + 1))
    G[:m, :n] = A
    G[:m, n] = 1.0
    G[m, n] = -1.0
    q = np.zeros(n + 1)
    q[n] = -1.0
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    try:
        solver = clarabel.DefaultSolver(
            sparse.csc_matrix((n + 1, n + 1)),
            q,
            sparse.csc_matrix(G),
            np.append(b, 0.0),
            [clarabel.NonnegativeConeT(m + 1)],
            settings,
        )
        sol = solver.solve()
    except Exception:  # pragma: no cover - any Clarabel failure: HiGHS decides
        return None
    if str(sol.status) not in ("Solved", "AlmostSolved"):
        return None
    x = np.asarray(sol.x[:n], dtype=float)
    if not np.isfinite(x).all() or float((b - A @ x).min()) <= FLAT_TOL:
        return None
    return x


def _interior(P: Polytope, *, solve: bool = False) -> tuple[FloatArray, FloatArray] | None:
    """A point of ``P`` with every slack above FLAT_TOL, and its slacks, or ``None``; cached.

    :func:`_cheap_interior` first; with ``solve=True`` and no cheap point,
    :func:`_interior_by_clarabel`. ``None`` then means "ask HiGHS" (P may be empty or flat).
    """
    cache = P._cache
    if "cheap" not in cache:
        cache["cheap"] = _cheap_interior(P._A, P._b)
    if cache["cheap"] is None and solve and "clarabel" not in cache:
        cache["clarabel"] = True
        x = _interior_by_clarabel(P._A, P._b)
        if x is not None:
            cache["cheap"] = (x, P._b - P._A @ x)
    return cache["cheap"]


def _dual_hull_vertices(A: FloatArray, x0: FloatArray, s: FloatArray) -> FloatArray | None:
    """Vertices of ``{x : A x <= b}`` from one qhull call, given slacks ``s > 0`` at ``x0``.

    The set is ``x0 + {y : (a_i / s_i)·y <= 1}``, the polar of ``conv{a_i / s_i}``: it is
    bounded exactly when the origin is inside that hull, and then each hull facet
    ``n·d + c = 0`` (``c < 0``) is the vertex ``x0 + n / (−c)``. Returns ``None`` when the
    dual hull is degenerate or the origin is not clearly inside it (unbounded, or too close
    to call): the caller then decides with LPs.
    """
    D = A / s[:, None]
    if D.shape[1] == 2:
        return _dual_polygon_vertices(D, x0)
    try:
        hull = _convex_hull(D)
    except QhullError:
        return None
    eq = hull.equations
    off = eq[:, -1]
    # The origin is inside the dual hull by at least this much (qhull's own rounding is
    # ~1e-15 relative to the dual points' size).
    if not (off < -1e-9 * float(abs(D).max())).all():
        return None
    # qhull triangulates a non-simplicial dual facet into simplices that carry the same
    # equation: those copies are one vertex of P with more than n active rows
    return _drop_near_duplicates(x0 + eq[:, :-1] / (-off)[:, None])


#: Weights of :func:`_clearly_apart`: square roots of distinct primes, linearly independent
#: over the rationals, so lattice-like points (a cube's ±1 corners) project apart.
_SCREEN = np.sqrt(np.array([2.0, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37]))


def _clearly_apart(V: FloatArray, tol: float = GEOM_TOL) -> bool:
    """``True`` proves that :func:`_drop_near_duplicates` would return ``V`` unchanged.

    Rows closer than its pitch in every coordinate have projections onto ``r`` closer
    than ``‖r‖₁ pitch``; sorted projections further apart than twice that (rounding is
    ~1e-16 of the scale, the pitch 1e-9 of it) leave no such pair. One sort instead of
    two lexsorts, for point sets where near-duplicates are rare (a hull's vertices);
    ``False`` only means "look closer".
    """
    n = V.shape[1]
    if len(V) < 2:
        return True
    if n > len(_SCREEN):
        return False
    r = _SCREEN[:n]
    p = V @ r
    p.sort()
    pitch = tol * max(1.0, float(abs(V).max()))
    return bool((np.diff(p) > 2.0 * float(r.sum()) * pitch).all())


def _drop_near_duplicates(V: FloatArray, tol: float = GEOM_TOL) -> FloatArray:
    """``V`` without rows within ``tol`` (relative to its scale) of an earlier row.

    Nearly coplanar dual points that qhull keeps apart give two vertices a rounding error
    apart where P has one vertex on more than n rows.
    """
    if len(V) < 2:
        return V
    # Rows equal after rounding to a grid of pitch tol, on the grid or on the grid moved by
    # half a pitch: two points closer than tol/2 in every coordinate share a cell in at
    # least one of the two. Each group keeps its first row (the sort is stable).
    G = V / (tol * max(1.0, float(abs(V).max())))
    keep = _unique_rows(np.round(G)) & _unique_rows(np.round(G + 0.5))
    return V if keep.all() else V[keep]


def _checked_vertices(V: FloatArray | None, A: FloatArray, b: FloatArray) -> FloatArray | None:
    """``V`` if it passes as the vertex list of ``{x : A x <= b}``, else ``None``.

    Every point must satisfy every row, and lie on at least ``n`` of them, within
    ``GEOM_TOL`` (relative to the set's size): a vertex that qhull's rounding moved off
    the boundary, or a row it dropped as coplanar in the dual, fails one of the two.
    """
    if V is None or len(V) <= A.shape[1]:
        return None
    tol = GEOM_TOL * max(1.0, float(abs(V).max()))
    slack = b - V @ A.T  # (k, m)
    if (slack < -tol).any():
        return None
    if ((slack <= tol).sum(axis=1) < A.shape[1]).any():
        return None
    return V


_EPS = float(np.finfo(float).eps)


def _dual_polygon_vertices(D: FloatArray, x0: FloatArray) -> FloatArray | None:
    """2-D case of :func:`_dual_hull_vertices`: the dual hull from GEOS (shapely).

    GEOS drops collinear points and returns a ring; turned counter-clockwise, each edge
    ``d1 → d2`` is the primal vertex ``y`` with ``d1·y = d2·y = 1`` (Cramer's rule), and
    those come counter-clockwise too. ``None`` when the hull is not a polygon or the origin
    is not inside it by a clear margin (the set may be unbounded: the caller decides).
    """
    hull = shapely.convex_hull(shapely.multipoints(D))
    if not isinstance(hull, shapely.Polygon):
        return None
    ring = hull.exterior
    R = shapely.get_coordinates(ring)  # closed: the last point is the first
    if not shapely.is_ccw(ring):
        R = R[::-1]
    size = float(abs(D).max())
    # (plain slicing and array methods here: this runs for every 2-D vertex enumeration)
    d = R[1:] - R[:-1]  # the dual edges d1 → d2
    length = np.hypot(d[:, 0], d[:, 1])

    def keep_only(keep: NDArray[np.bool_]) -> bool:
        """Keep the ring points where ``keep`` holds; ``False`` if no polygon is left."""
        nonlocal R, d, length
        R = R[:-1][keep]
        if len(R) < 3:
            return False
        R = np.vstack([R, R[:1]])
        d = R[1:] - R[:-1]
        length = np.hypot(d[:, 0], d[:, 1])
        return True

    # Rows equal but for rounding give dual points a few ulps apart: one vertex, not two
    # (their "intersection" would be noise). Keep the first of each such run.
    if (length <= 1e-12 * size).any() and not keep_only(length > 1e-12 * size):
        return None
    # A dual point on the line through its neighbours but for rounding (64 ulps of the
    # size) is a row through their vertex: three rows tilted ~1e-10 apart through one point
    # gave two copies of it 1.3e-6 apart. Drop it, as qhull merges such points in n-D.
    dp = d[np.arange(len(d)) - 1]  # the edge into each ring point
    w = dp + d
    off = abs(dp[:, 0] * d[:, 1] - dp[:, 1] * d[:, 0]) / np.hypot(w[:, 0], w[:, 1])
    if (off <= 64 * _EPS * size).any() and not keep_only(off > 64 * _EPS * size):
        return None
    det = R[:-1, 0] * R[1:, 1] - R[:-1, 1] * R[1:, 0]  # origin's distance to edge × length
    if not (det > (1e-9 * size) * length).all():
        return None
    k = len(det)
    V = np.empty((k + 2, 2))  # Cramer: d1·v = d2·v = 1; two more rows close the polygon
    V[:k, 0] = d[:, 1] / det
    V[:k, 1] = -d[:, 0] / det
    V[k:] = V[:2]
    # A vertex of nearly parallel rows is ill-conditioned: accept the polygon only if it is
    # convex and counter-clockwise (every turn left), as a polygon of vertices must be.
    E = V[1:] - V[:-1]
    turn = E[:-1, 0] * E[1:, 1] - E[:-1, 1] * E[1:, 0]
    if (turn < -1e-12 * float(abs(V).max()) ** 2).any():
        return None
    return V[:k] + x0


def _unique_rows(X: FloatArray) -> NDArray[np.bool_]:
    """Mask keeping the first (lowest index) of each set of equal rows: one stable lexsort."""
    order = np.lexsort(X.T[::-1])
    Xs = X[order]
    dup = np.zeros(len(X), dtype=bool)
    dup[order[1:]] = (Xs[1:] == Xs[:-1]).all(axis=1)
    return ~dup


def _vertices_1d(A: FloatArray, b: FloatArray) -> FloatArray:
    a = A[:, 0]
    hi = np.min(b[a > 0] / a[a > 0]) if np.any(a > 0) else np.inf
    lo = np.max(b[a < 0] / a[a < 0]) if np.any(a < 0) else -np.inf
    if hi < lo - FLAT_TOL:
        return np.zeros((0, 1))
    return np.array([[lo], [hi]]) if hi - lo > FLAT_TOL else np.array([[0.5 * (lo + hi)]])


def _compute_vertices(P: Polytope) -> FloatArray:
    n = P.dim
    A, b = P.A, P.b
    if n == 1:
        return _vertices_1d(A, b)
    point = _interior(P, solve=True)
    if point is not None:
        V = _checked_vertices(_dual_hull_vertices(A, *point), A, b)
        if V is not None:
            return V
    ball = P._chebyshev()
    if ball is None:
        return np.zeros((0, n))
    if ball.radius > FLAT_TOL:
        try:
            hs = HalfspaceIntersection(np.hstack([A, -b[:, None]]), ball.center)
        except QhullError as exc:  # pragma: no cover - radius check makes this rare
            raise SolverError(f"qhull failed to enumerate vertices: {exc}") from exc
        pts = hs.intersections
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        return _extreme_points(pts, full_dim=True)
    return _flat_vertices(P, ball.center)


def _flat_vertices(P: Polytope, x0: FloatArray) -> FloatArray:
    """Vertices of a non-empty, lower-dimensional polytope via its affine hull."""
    A, b = P.A, P.b
    n = P.dim
    eq: list[int] = []
    for i in range(P.n_halfspaces):
        res = _lp(A[i], A, b)
        if res is None:  # pragma: no cover - P is non-empty
            return np.zeros((0, n))
        if b[i] - res.fun <= 10 * FLAT_TOL * max(1.0, abs(b[i])):
            eq.append(i)
    Aeq = A[eq]
    _, s, Vt = np.linalg.svd(Aeq, full_matrices=True)
    rank = int(np.sum(s > 1e-9))
    N = Vt[rank:].T  # basis of the affine hull directions
    # a point of the affine hull: least squares on the equalities from x0
    x0 = x0 - np.linalg.pinv(Aeq) @ (Aeq @ x0 - b[eq])
    if N.shape[1] == 0:
        return x0[None, :]
    Az = A @ N
    bz = b - A @ x0
    keep = np.linalg.norm(Az, axis=1) > 1e-9
    sub = Polytope._trusted(Az[keep], bz[keep])
    Z = sub.vertices
    return x0 + Z @ N.T


def _project_polygon(V: FloatArray, p: FloatArray) -> FloatArray:
    """Nearest point to ``p`` on the convex polygon with ccw vertices ``V`` (p outside)."""
    if len(V) == 1:
        return V[0].copy()
    P0 = V
    P1 = np.roll(V, -1, axis=0)
    if len(V) == 2:
        P0, P1 = V[:1], V[1:]
    D = P1 - P0
    L2 = np.einsum("ij,ij->i", D, D)
    t = np.clip(np.einsum("ij,ij->i", p - P0, D) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    Q = P0 + t[:, None] * D
    R = Q - p
    d2 = np.einsum("ij,ij->i", R, R)
    # Near a vertex the squared distance is flat: the foot on an edge and the vertex next
    # to it can tie in floating point while lying 1e-9 apart (found at 400 examples). A
    # foot inside an edge is never farther than that edge's ends, so among (rounding)
    # ties it is the projection.
    m = float(d2.min())
    tie = d2 <= m * (1.0 + 64 * _EPS)
    inner = tie & (t > 0.0) & (t < 1.0)
    k = int(np.argmax(inner)) if inner.any() else int(np.argmin(d2))
    return Q[k]


def _project_qp(A: FloatArray, b: FloatArray, p: FloatArray) -> FloatArray:
    import clarabel
    from scipy import sparse

    n = p.shape[0]
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = 1e-12
    settings.tol_feas = 1e-12
    solver = clarabel.DefaultSolver(
        sparse.identity(n, format="csc"),
        -p,
        sparse.csc_matrix(A),
        b,
        [clarabel.NonnegativeConeT(A.shape[0])],
        settings,
    )
    sol = solver.solve()
    if str(sol.status) not in ("Solved", "AlmostSolved"):
        raise SolverError(f"projection QP failed (Clarabel status {sol.status})")
    return np.asarray(sol.x)


# --------------------------------------------------------------- free functions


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
    starts = np.flatnonzero(np.concatenate([[True], np.diff(ang) > 1e-12]))
    first = ang[starts]
    E = np.add.reduceat(E, starts, axis=0)  # join parallel edges
    start = p0 + q0
    if len(E) > 3 and (2.0 * np.pi - first[-1]) + first[0] <= 1e-12:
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
    if Mm.shape[0] == Mm.shape[1] and np.linalg.cond(Mm) < 1e10:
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
    """
    _same_dim(P, Q, "is_subset")
    V = P.vertices
    if len(V) == 0:
        return True
    return bool((V @ Q.A.T - Q.b <= tol).all())

"""Vertex enumeration and hulls: the H- and V-representations of a polytope, both ways.

Vertices of ``{x : A x <= b}`` come from one hull of the dual points ``a_i / s_i``, the
rows scaled by their slacks at an interior point (:func:`_dual_hull_vertices`; 2-D:
GEOS through shapely, :func:`_dual_polygon_vertices`). That point is found without an
LP when it can be (:func:`_cheap_interior`), else by Clarabel, else HiGHS
(:func:`_interior`, :func:`_compute_vertices`). Hulls of points come from
:class:`scipy.spatial.ConvexHull` (:func:`_convex_hull`, :func:`_hull_of_points`);
qhull's convention ``[A, -b]`` is converted in exactly one place,
:func:`_qhull_equations_to_hrep`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

from segsets.errors import SolverError
from segsets.polytope._solvers import _interior_by_clarabel, _lp
from segsets.tolerance import (
    CHEAP_INTERIOR_RATIO,
    FLAT_TOL,
    GEOM_TOL,
    PROOF_MARGIN,
    RANK_TOL,
    ROUNDING_TOL,
    ROUNDING_ULPS,
    ZERO_ROW_TOL,
)

if TYPE_CHECKING:
    from segsets.polytope._value import Polytope

FloatArray = NDArray[np.float64]


def _normalise(A: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Scale rows to unit norm; drop zero rows that hold (``0 <= b``), keep an infeasible one."""
    norms = np.sqrt(np.einsum("ij,ij->i", A, A))
    zero = norms <= ZERO_ROW_TOL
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


# -------------------------------------------------------------- the interior point


def _cheap_interior(A: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray] | None:
    """A point well inside ``{x : A x <= b}`` found without an LP, with its slacks.

    Tries the origin (inside every set of the paper: errors about ``e_s = 0``), then the
    least-squares point of ``A x = b`` (the point nearest, in the sum of squared distances,
    to all facet hyperplanes: the symmedian point of a triangle, translation-equivariant).
    A candidate is taken when its least slack exceeds :data:`FLAT_TOL` and is at least
    :data:`~segsets.tolerance.CHEAP_INTERIOR_RATIO` times its largest; ``None`` means "use
    the Chebyshev LP".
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
        x = np.asarray(np.linalg.solve(A.T @ A, A.T @ b), dtype=np.float64)
    except np.linalg.LinAlgError:
        return None
    s = b - A @ x
    return (x, s) if clearly_inside(s) else None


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
    if not (off < -PROOF_MARGIN * float(abs(D).max())).all():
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
    if (length <= ROUNDING_TOL * size).any() and not keep_only(length > ROUNDING_TOL * size):
        return None
    # A dual point on the line through its neighbours but for rounding (64 ulps of the
    # size) is a row through their vertex: three rows tilted ~1e-10 apart through one point
    # gave two copies of it 1.3e-6 apart. Drop it, as qhull merges such points in n-D.
    dp = d[np.arange(len(d)) - 1]  # the edge into each ring point
    w = dp + d
    off = abs(dp[:, 0] * d[:, 1] - dp[:, 1] * d[:, 0]) / np.hypot(w[:, 0], w[:, 1])
    if (off <= ROUNDING_ULPS * size).any() and not keep_only(off > ROUNDING_ULPS * size):
        return None
    det = R[:-1, 0] * R[1:, 1] - R[:-1, 1] * R[1:, 0]  # origin's distance to edge × length
    if not (det > (PROOF_MARGIN * size) * length).all():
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
    if (turn < -ROUNDING_TOL * float(abs(V).max()) ** 2).any():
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
    from segsets.polytope._value import Polytope  # the value module imports this one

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
    rank = int(np.sum(s > RANK_TOL))
    N = Vt[rank:].T  # basis of the affine hull directions
    # a point of the affine hull: least squares on the equalities from x0
    x0 = x0 - np.linalg.pinv(Aeq) @ (Aeq @ x0 - b[eq])
    if N.shape[1] == 0:
        return x0[None, :]
    Az = A @ N
    bz = b - A @ x0
    keep = np.linalg.norm(Az, axis=1) > RANK_TOL
    sub = Polytope._trusted(Az[keep], bz[keep])
    Z = sub.vertices
    return x0 + Z @ N.T

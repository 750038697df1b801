"""Tests of segsets.polytope: closed forms, operators, value semantics, bad input, properties.

Random polytopes are built by construction (hulls of random points together with the
corners of a small box, random boxes, random half-spaces around a ball inside a box),
never filtered with ``assume``. Vertex sets are compared without regard to order.
"""

from __future__ import annotations

import itertools
import math
import pickle

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.spatial import ConvexHull, QhullError

from segsets import Polytope
from segsets.errors import DimensionError, EmptySetError, ParameterError, UnboundedSetError
from segsets.polytope import (
    cartesian_product,
    image,
    intersection,
    is_subset,
    minkowski_sum,
    pontryagin_difference,
)
from segsets.tolerance import FLAT_TOL, GEOM_TOL

TOL = 1e-7  # for chains of float operations (qhull, LPs, QPs)


# ----------------------------------------------------------------------------- helpers


def same_points(V: np.ndarray, W: np.ndarray, tol: float = TOL) -> bool:
    """Two point sets are equal up to order: same count, each point near one of the other."""
    V, W = np.asarray(V, float), np.asarray(W, float)
    if V.shape != W.shape:
        return False
    if len(V) == 0:
        return True
    D = np.linalg.norm(V[:, None, :] - W[None, :, :], axis=2)
    return bool(np.all(D.min(axis=1) <= tol) and np.all(D.min(axis=0) <= tol))


def same_vertex_set(V: np.ndarray, W: np.ndarray, tol: float = TOL) -> bool:
    """Vertex lists of one set agree up to order, ``tol``, and ill-conditioned vertices.

    A vertex of one list that is near no vertex of the other must lie within ``tol`` of
    the other list's hull, and either on its boundary (within ``tol``) or within ``tol``
    of the hull of the remaining vertices of its own list. The first case is a vertex
    slid along an edge between nearly parallel facets, where its place is ill-conditioned
    although the set moves by less than ``tol`` (kept example: ``ILL_CONDITIONED_PAIR``);
    a spurious vertex strictly inside the other hull fails both.
    """
    V, W = np.asarray(V, float), np.asarray(W, float)
    if (len(V) == 0) != (len(W) == 0):
        return False
    if len(V) == 0:
        return True
    D = np.linalg.norm(V[:, None, :] - W[None, :, :], axis=2)
    for X, Y, far in ((V, W, D.min(axis=1) > tol), (W, V, D.min(axis=0) > tol)):
        if not np.any(far):
            continue
        other = Polytope.from_vertices(Y)
        for i in np.flatnonzero(far):
            slack = float(np.min(other.b - other.A @ X[i]))
            if slack < -tol:
                return False
            if slack <= tol:
                continue  # on the other hull's boundary
            rest = np.delete(X, i, axis=0)
            if not Polytope.from_vertices(rest).contains(X[i], tol=tol):
                return False
    return True


#: Found by hypothesis (``test_minkowski_commutative``): the cube plus a set whose first
#: three rows are tilted by 8.6e-7 from ``x <= 1``. Where they meet, a vertex's place
#: along the edge moves by 1.3e-6 between enumerations while the set moves by ~1e-12.
ILL_CONDITIONED_Q = (
    [
        [0.9999999999992559, 8.626058926854295e-07, 8.626058926854295e-07],
        [0.9999999999996281, 0.0, 8.626051485974663e-07],
        [0.9999999999992559, 8.626051485971453e-07, 8.626051485971453e-07],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [-1.0, 0.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, -1.0],
    ],
    [1.0, 1.0, 1.0, 1.5, 1.5, 1.5, 1.5, 1.5, 1.5],
)


def fresh(P: Polytope) -> Polytope:
    """The same H-representation without any cached vertices (forces a new enumeration)."""
    return Polytope.from_halfspaces(P.A, P.b)


def assert_consistent(P: Polytope, tol: float = TOL) -> None:
    """The stored rows and the stored vertices describe the same set.

    The rows are re-enumerated from scratch and compared with the hull of the cached
    vertices (whose rows qhull recomputes): a wrong row that the cached vertices still
    satisfy is caught, unlike with ``P.equals(fresh(P))``.
    """
    rows = fresh(P)
    hull = Polytope.from_vertices(P.vertices) if len(P.vertices) else rows
    assert rows.equals(hull, tol=tol), (
        f"rows give vertices\n{rows.vertices}\nbut the cache holds\n{P.vertices}"
    )
    assert same_vertex_set(rows.vertices, P.vertices, tol)


def simplex(n: int) -> Polytope:
    """conv(0, e_1, ..., e_n)."""
    return Polytope.from_vertices(np.vstack([np.zeros(n), np.eye(n)]))


def triangle() -> Polytope:
    return Polytope.from_vertices([[0, 0], [1, 0], [0, 1]])


def box_corners(lo, hi) -> np.ndarray:
    return np.array(list(itertools.product(*zip(lo, hi))), dtype=float)


# ------------------------------------------------------------------------ strategies

coord = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
width = st.floats(0.05, 1.0)
dims = st.integers(1, 4)


@st.composite
def hull_polytopes(draw, n: int) -> Polytope:
    """conv(random points ∪ corners of a box of half-width >= 0.05): full-dimensional."""
    k = draw(st.integers(0, 8))
    pts = draw(hnp.arrays(np.float64, (k, n), elements=coord))
    c = draw(hnp.arrays(np.float64, (n,), elements=coord))
    w = draw(width)
    return Polytope.from_vertices(np.vstack([pts, box_corners(c - w, c + w)]))


@st.composite
def boxes(draw, n: int) -> Polytope:
    lo = draw(hnp.arrays(np.float64, (n,), elements=coord))
    w = draw(hnp.arrays(np.float64, (n,), elements=st.floats(0.05, 2.0)))
    return Polytope.box(lo, lo + w)


@st.composite
def halfspace_polytopes(draw, n: int) -> Polytope:
    """Random half-spaces at distance >= 0.1 from a centre, clipped by a box (so bounded)."""
    k = draw(st.integers(0, 8))
    N = draw(hnp.arrays(np.float64, (k, n), elements=coord))
    N = np.vstack([N, np.eye(n)[None, 0]]) if k == 0 else N
    # rows with a tiny norm would be far away after normalisation: keep the norm >= 0.1
    norms = np.linalg.norm(N, axis=1)
    N = np.where(norms[:, None] < 0.1, np.eye(n)[0] + N, N)
    off = draw(hnp.arrays(np.float64, (len(N),), elements=st.floats(0.1, 1.0)))
    b = off * np.linalg.norm(N, axis=1)
    c = draw(hnp.arrays(np.float64, (n,), elements=coord))
    A = np.vstack([N, np.eye(n), -np.eye(n)])
    bb = np.concatenate([b, np.full(2 * n, 1.5)])
    return Polytope.from_halfspaces(A, bb).translate(c)


def polytopes(n: int) -> st.SearchStrategy[Polytope]:
    return st.one_of(hull_polytopes(n), boxes(n), halfspace_polytopes(n))


@st.composite
def pairs(draw, max_dim: int = 4) -> tuple[Polytope, Polytope]:
    n = draw(st.integers(1, max_dim))
    return draw(polytopes(n)), draw(polytopes(n))


@st.composite
def invertible(draw, n: int) -> np.ndarray:
    """A diagonally dominant matrix with random diagonal signs (det may be negative)."""
    R = draw(hnp.arrays(np.float64, (n, n), elements=coord))
    signs = np.array(draw(st.lists(st.sampled_from([-1.0, 1.0]), min_size=n, max_size=n)))
    return R + np.diag(signs * (np.abs(R).sum(axis=1) + 0.5))


# ========================================================================= closed forms


class TestBox:
    P = Polytope.box([0, 0], [2, 1])

    def test_rows_are_unit_and_read_only(self):
        """Rows have unit norm; A and b cannot be written."""
        np.testing.assert_allclose(np.linalg.norm(self.P.A, axis=1), 1.0)
        assert not self.P.A.flags.writeable and not self.P.b.flags.writeable
        with pytest.raises(ValueError):
            self.P.A[0, 0] = 5.0

    def test_vertices_ccw(self):
        """A 2-D box has its four corners, counter-clockwise."""
        V = self.P.vertices
        assert same_points(V, [[0, 0], [2, 0], [2, 1], [0, 1]])
        area2 = np.sum(V[:, 0] * np.roll(V[:, 1], -1) - np.roll(V[:, 0], -1) * V[:, 1])
        assert area2 > 0

    def test_measurements(self):
        """Volume 2, Chebyshev ball (1, 0.5) radius 0.5, bounding box is itself."""
        assert self.P.volume() == pytest.approx(2.0)
        ball = self.P.chebyshev_ball()
        assert ball.radius == pytest.approx(0.5)
        assert ball.center[1] == pytest.approx(0.5)
        assert 0.5 <= ball.center[0] <= 1.5
        assert self.P.bounding_box().equals(self.P)
        assert self.P.interior_point() in self.P

    def test_support(self):
        """h(d) = max over corners."""
        assert self.P.support([1, 1]) == pytest.approx(3.0)
        np.testing.assert_allclose(self.P.support([[1, 0], [-1, 0], [0, -1]]), [2, 0, 0])

    def test_contains(self):
        """Vectorised membership, permissive by tol."""
        X = [[1, 0.5], [2, 1], [2 + 1e-12, 1], [2.1, 0], [-1, -1]]
        assert self.P.contains(X).tolist() == [True, True, True, False, False]
        assert not self.P.contains([2 + 1e-6, 0])
        assert self.P.contains([2 + 1e-6, 0], tol=1e-5)

    def test_project_point_and_distance(self):
        """Nearest point of a box is the clipped point."""
        np.testing.assert_allclose(self.P.project_point([3, 3]), [2, 1])
        np.testing.assert_allclose(self.P.project_point([1, -2]), [1, 0])
        np.testing.assert_allclose(self.P.project_point([1, 0.5]), [1, 0.5])
        assert self.P.distance([3, 3]) == pytest.approx(math.sqrt(5))
        assert self.P.distance([1, 0.5]) == 0.0

    def test_minimal_keeps_four_rows(self):
        """Doubled rows and a redundant row are pruned to the four facets."""
        A = np.vstack([self.P.A, self.P.A, [[1, 1]]])
        b = np.concatenate([self.P.b, self.P.b, [10]])
        M = Polytope.from_halfspaces(A, b).minimal()
        assert M.n_halfspaces == 4
        assert M.equals(self.P)

    def test_cube(self):
        """cube(n, r, center) is the ∞-ball."""
        C = Polytope.cube(3, 0.5, center=[1, 1, 1])
        assert C.equals(Polytope.box([0.5] * 3, [1.5] * 3))
        assert C.volume() == pytest.approx(1.0)

    def test_degenerate_box_is_flat(self):
        """lower == upper on one axis gives a flat box of zero volume."""
        F = Polytope.box([0, 0, 0], [1, 1, 0])
        assert not F.is_full_dimensional
        assert F.volume() == 0.0
        assert same_points(F.vertices, box_corners([0, 0, 0], [1, 1, 0])[[0, 2, 4, 6]])


class TestTriangle:
    T = triangle()

    def test_vertices(self):
        """The three corners; an interior generator point is dropped."""
        assert same_points(self.T.vertices, [[0, 0], [1, 0], [0, 1]])
        T2 = Polytope.from_vertices([[0, 0], [1, 0], [0, 1], [0.2, 0.2], [0.5, 0.5]])
        assert len(T2.vertices) == 3 and T2.equals(self.T)

    def test_area_and_inradius(self):
        """Area 1/2; incircle radius (2 - √2)/2 at (r, r)."""
        r = (2 - math.sqrt(2)) / 2
        assert self.T.volume() == pytest.approx(0.5)
        ball = self.T.chebyshev_ball()
        assert ball.radius == pytest.approx(r)
        np.testing.assert_allclose(ball.center, [r, r], atol=1e-9)

    def test_project_point(self):
        """Projection on the hypotenuse, on a vertex, on a leg."""
        np.testing.assert_allclose(self.T.project_point([1, 1]), [0.5, 0.5])
        np.testing.assert_allclose(self.T.project_point([2, -1]), [1, 0])
        np.testing.assert_allclose(self.T.project_point([-1, 0.5]), [0, 0.5])
        assert self.T.distance([1, 1]) == pytest.approx(math.sqrt(2) / 2)

    def test_minkowski_with_box(self):
        """T ⊕ [-1/2, 1/2]² is [-1/2, 3/2]² less the corner above x + y = 2: area 4 − 1/2."""
        S = self.T + Polytope.cube(2, 0.5)
        assert same_points(
            S.vertices, [[-0.5, -0.5], [1.5, -0.5], [1.5, 0.5], [0.5, 1.5], [-0.5, 1.5]]
        )
        assert S.volume() == pytest.approx(3.5)
        assert_consistent(S)

    def test_pontryagin_with_box(self):
        """T ⊖ [0, 0.1]² = {x >= 0, y >= 0, x + y <= 0.8} (closed form)."""
        D = self.T - Polytope.box([0, 0], [0.1, 0.1])
        assert same_points(D.vertices, [[0, 0], [0.8, 0], [0, 0.8]])

    def test_reflection_keeps_ccw_order(self):
        """diag(1, -1) @ T has counter-clockwise vertices like every 2-D polytope."""
        R = np.diag([1.0, -1.0]) @ self.T
        V = R.vertices
        area2 = np.sum(V[:, 0] * np.roll(V[:, 1], -1) - np.roll(V[:, 0], -1) * V[:, 1])
        assert area2 > 0

    def test_reflection_then_minkowski(self):
        """(diag(1,-1) T) ⊕ Q has the right rows: (0.5, 0.5) is not in it.

        Found by hand: the reflected triangle's cached vertices were clockwise, so the
        2-D Minkowski sum built its facet normals pointing inwards.
        """
        R = np.diag([1.0, -1.0]) @ self.T
        Q = Polytope.from_vertices([[0, 0], [0.1, 0.05], [0.05, 0.1]])
        S = R + Q
        assert [0.5, 0.5] not in S
        assert_consistent(S)
        ref = Polytope.from_vertices((R.vertices[:, None] + Q.vertices[None]).reshape(-1, 2))
        assert same_points(fresh(S).vertices, ref.vertices)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_simplex_closed_forms(n):
    """conv(0, e_i): n+1 vertices, volume 1/n!, support of 1 is 1, inradius 1/(n + √n)."""
    S = simplex(n)
    assert len(S.vertices) == n + 1
    assert S.volume() == pytest.approx(1 / math.factorial(n))
    assert S.support(np.ones(n)) == pytest.approx(1.0)
    assert S.chebyshev_ball().radius == pytest.approx(1 / (n + math.sqrt(n)))
    assert S.minimal().n_halfspaces == n + 1
    assert_consistent(S)


@pytest.mark.parametrize("angle", [0.0, 0.3, np.pi / 4, np.pi / 2, 2.0, np.pi, -1.0])
def test_minkowski_2d_edge_merge(angle):
    """Square ⊕ rotated triangle: ccw vertices, parallel edges joined, rows match the hull."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s], [s, c]])
    T = R @ triangle()
    Sq = Polytope.box([0, 0], [2, 1])
    S = Sq + T
    ref = Polytope.from_vertices((Sq.vertices[:, None] + T.vertices[None]).reshape(-1, 2))
    assert same_vertex_set(S.vertices, ref.vertices, 1e-12)
    assert S.equals(ref, tol=1e-12) and fresh(S).equals(ref, tol=1e-12)
    V = S.vertices
    e1, e2 = np.roll(V, -1, axis=0) - V, np.roll(V, -2, axis=0) - np.roll(V, -1, axis=0)
    cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    assert np.all(cross > 0)  # strictly convex, counter-clockwise
    assert S.n_halfspaces == len(V)
    assert S.volume() == pytest.approx(ref.volume(), rel=1e-12)


def test_minkowski_2d_of_boxes_joins_parallel_edges():
    """Box ⊕ box is a box with four vertices and four rows."""
    S = Polytope.box([0, 0], [2, 1]) + Polytope.box([-1, -3], [0, 0])
    assert same_points(S.vertices, box_corners([-1, -3], [2, 1]))
    assert S.n_halfspaces == 4


class TestInterval:
    I = Polytope.box([-1], [3])

    def test_basics(self):
        """[-1, 3]: length 4, ends, Chebyshev (1, 2)."""
        assert self.I.volume() == pytest.approx(4.0)
        assert same_points(self.I.vertices, [[-1], [3]])
        ball = self.I.chebyshev_ball()
        assert (ball.center[0], ball.radius) == pytest.approx((1.0, 2.0))
        assert 0 in self.I and 3.5 not in self.I

    def test_algebra(self):
        """Sum, difference, image, translation and projection of intervals."""
        J = Polytope.box([0], [1])
        assert (self.I + J).equals(Polytope.box([-1], [4]))
        assert (self.I - Polytope.box([-1], [1])).equals(Polytope.box([0], [2]))
        assert (np.array([[-2.0]]) @ self.I).equals(Polytope.box([-6], [2]))
        assert (self.I + 1).equals(Polytope.box([0], [4]))
        assert self.I.project_point([5]).tolist() == [3.0]
        assert self.I.distance([-3]) == pytest.approx(2.0)
        assert (self.I & Polytope.box([2], [9])).equals(Polytope.box([2], [3]))

    def test_from_halfspaces_and_point(self):
        """Rows 2x <= 6, -x <= 1 give [-1, 3]; a degenerate interval is a point."""
        P = Polytope.from_halfspaces([[2], [-1]], [6, 1])
        assert P.equals(self.I) and P.b.tolist() == [3.0, 1.0]
        pt = Polytope.from_halfspaces([[1], [-1]], [2, -2])
        assert same_points(pt.vertices, [[2]])
        assert pt.volume() == 0.0 and not pt.is_full_dimensional


@pytest.mark.parametrize("n", [3, 4])
def test_boxes_3d_4d(n):
    """Boxes in R^3, R^4: 2^n corners, product of widths, projection, Minkowski, difference."""
    lo = np.arange(n, dtype=float)
    hi = lo + np.arange(1, n + 1)
    P = Polytope.box(lo, hi)
    assert same_points(P.vertices, box_corners(lo, hi))
    assert P.volume() == pytest.approx(math.factorial(n))
    assert fresh(P).volume() == pytest.approx(math.factorial(n))
    assert P.project([0, n - 1]).equals(Polytope.box(lo[[0, n - 1]], hi[[0, n - 1]]))
    assert (P + Polytope.cube(n, 0.5)).equals(Polytope.box(lo - 0.5, hi + 0.5))
    assert (P - Polytope.cube(n, 0.25)).equals(Polytope.box(lo + 0.25, hi - 0.25))
    assert P.support(np.ones(n)) == pytest.approx(hi.sum())
    ball = P.chebyshev_ball()
    assert ball.radius == pytest.approx(0.5)
    np.testing.assert_allclose(P.project_point(hi + 1), hi, atol=1e-7)
    assert P.distance(hi + 1) == pytest.approx(math.sqrt(n), rel=1e-7)


class TestFlat:
    def test_segment_2d(self):
        """A segment in R^2: two vertices, zero area, radius 0, nearest points."""
        S = Polytope.from_vertices([[0, 0], [1, 1], [0.5, 0.5]])
        assert same_points(S.vertices, [[0, 0], [1, 1]])
        assert not S.is_full_dimensional and not S.is_empty
        assert S.volume() == 0.0
        assert S.chebyshev_ball().radius == pytest.approx(0.0, abs=1e-9)
        assert [0.25, 0.25] in S and [0.25, 0.3] not in S
        np.testing.assert_allclose(S.project_point([1, 0]), [0.5, 0.5])
        np.testing.assert_allclose(S.project_point([3, 3]), [1, 1])
        assert S.support([1, 0]) == pytest.approx(1.0)
        assert S.minimal().equals(S)
        assert_consistent(S)

    def test_segment_sums(self):
        """Two crossing segments sum to a square; segment ⊕ box is a hexagon (closed form)."""
        S1 = Polytope.from_vertices([[0, 0], [1, 0]])
        S2 = Polytope.from_vertices([[0, 0], [0, 1]])
        assert (S1 + S2).equals(Polytope.box([0, 0], [1, 1]))
        assert (S1 + S2).volume() == pytest.approx(1.0)
        D = Polytope.from_vertices([[0, 0], [1, 1]]) + Polytope.cube(2, 0.5)
        assert D.volume() == pytest.approx(1 + math.sqrt(2) * math.sqrt(2))  # square + strip
        assert_consistent(D)

    def test_box_minus_segment(self):
        """[0, 2]² ⊖ [0, 1]×{0} = [0, 1]×[0, 2]."""
        D = Polytope.box([0, 0], [2, 2]) - Polytope.from_vertices([[0, 0], [1, 0]])
        assert D.equals(Polytope.box([0, 0], [1, 2]))

    def test_flat_from_halfspaces_3d(self):
        """{0 <= x <= 1, y = 0, z = 0} from rows: a segment in R^3."""
        A = np.vstack([np.eye(3), -np.eye(3)])
        S = Polytope.from_halfspaces(A, [1, 0, 0, 0, 0, 0])
        assert same_points(S.vertices, [[0, 0, 0], [1, 0, 0]])
        assert S.volume() == 0.0 and not S.is_full_dimensional
        np.testing.assert_allclose(S.project_point([2, 1, 1]), [1, 0, 0], atol=1e-7)
        assert S.distance([0.5, 0, 3]) == pytest.approx(3.0, rel=1e-7)
        assert S.minimal().equals(S)
        assert S.minimal().n_halfspaces <= S.n_halfspaces

    def test_square_in_3d(self):
        """A unit square in the plane z = 1 of R^3 (from vertices and from rows)."""
        V = [[0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]]
        S = Polytope.from_vertices(V)
        assert same_points(S.vertices, V)
        assert_consistent(S)
        assert S.project([0, 1]).equals(Polytope.box([0, 0], [1, 1]))
        assert S.project([0, 1]).volume() == pytest.approx(1.0)
        assert (S + Polytope.box([0, 0, -1], [0, 0, 0])).volume() == pytest.approx(1.0)

    @pytest.mark.parametrize("pt", [[2.0, -1.0], [1.0, 2.0, 3.0]])
    def test_point(self, pt):
        """A single point: one vertex, zero volume, sums translate, distance is the norm."""
        n = len(pt)
        P = Polytope.from_vertices([pt])
        assert same_points(P.vertices, [pt])
        assert P.volume() == 0.0 and not P.is_full_dimensional
        assert (P + Polytope.cube(n, 1.0)).equals(Polytope.cube(n, 1.0, center=pt))
        assert (Polytope.cube(n, 1.0) + P).equals(Polytope.cube(n, 1.0, center=pt))
        assert P.distance(np.zeros(n)) == pytest.approx(np.linalg.norm(pt), rel=1e-7)
        Q = Polytope.from_halfspaces(
            np.vstack([np.eye(n), -np.eye(n)]), np.concatenate([pt, np.negative(pt)])
        )
        assert same_points(Q.vertices, [pt])
        assert Q.equals(P)
        assert_consistent(P)


def test_tiny_full_dimensional_set_keeps_its_vertices():
    """A thin triangle of inradius 1.05e-9 (> FLAT_TOL) is full-dimensional: 3 vertices, area.

    Found by hypothesis (scaling by ~1e-9): the vertex enumeration re-tested the affine rank
    of qhull's points with another threshold, kept 2 of the 3 vertices, and volume() then
    raised a QhullError.
    """
    h = 2.1e-9  # conv{(0, 0), (1, 0), (0.5, h)}
    P = Polytope.from_halfspaces([[0, -1], [-h, 0.5], [h, 0.5]], [0, 0, h])
    assert P.chebyshev_ball().radius == pytest.approx(h / 2, rel=1e-6)
    assert P.is_full_dimensional
    assert same_points(P.vertices, [[0, 0], [1, 0], [0.5, h]], tol=1e-12)
    assert P.volume() == pytest.approx(h / 2, rel=1e-9)


def test_chebyshev_ball_is_inside_to_rounding():
    """The Chebyshev ball is inside P to rounding, not to HiGHS's 1e-7 feasibility tolerance.

    Found by hypothesis: for this square with a bottom kinked by 7.7e-8, HiGHS returned a
    centre and radius that overshot the right facet by 7.7e-8.
    """
    A = [[7.70096206e-08, -1], [0, 1], [1, 0], [-1, 0], [-7.70096325e-08, -1]]
    b = [7.70096206e-08, 2, 1, 1, 7.70096325e-08]
    P = Polytope.from_halfspaces(A, b)
    ball = P.chebyshev_ball()
    assert np.all(P.A @ ball.center + ball.radius <= P.b + 1e-12)
    assert ball.radius == pytest.approx(1.0, abs=1e-7)


def test_hull_of_many_points_does_not_build_a_k_by_k_matrix():
    """conv of 5000 points in R^3 allocates far less than the 200 MB of a 5000×5000 matrix.

    Found by the λ-CIS benchmark: the affine-hull SVD asked for full_matrices=True, so the
    hull of k vertex sums built a k×k U (7 GB for the 4-D double integrator's sums).
    """
    import tracemalloc

    pts = np.random.default_rng(0).normal(size=(5000, 3))
    tracemalloc.start()
    try:
        P = Polytope.from_vertices(pts)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 50e6
    assert np.all(P.contains(pts, tol=1e-9))


_TIGHT_LP_STALLS_A = np.array(
    [
        [-1.0, -0.0, 0.0, -0.0],
        [0.4999999999999999, 0.4999999999999999, 0.4999999999999999, 0.5000000000000003],
        [-1.0, 0.0, -9.52582057678342e-09, 0.0],
        [0.0, -0.0, 0.0, -1.0],
        [0.43643578120549054, 0.43643578120549054, 0.4364357812054898, -0.6546536692409662],
        [-0.8479983003745803, -0.5299989458119923, -8.077879602007833e-09, 6.276448751599674e-16],
        [0.0, -4.267213619494706e-09, -4.267213619494706e-09, -1.0],
        [-0.0, 0.0, -4.267213693509575e-09, -1.0],
        [0.4850712510797343, 0.48507125107973437, -2.853360284827431e-09, -0.7276068737662411],
        [0.5240974274638108, 0.32756088908195574, -3.0829260259694782e-09, -0.7861461381127902],
        [0.6467616681809111, 0.4042260371916849, -5.421384399935034e-09, 0.6467616681809085],
        [0.5773502691896256, 0.5773502691896256, -4.839553608304361e-09, 0.5773502691896262],
        [-1.8475208142801356e-10, 0.5773502691896256, 0.5773502691896256, 0.5773502691896262],
        [-2.2627421977144593e-10, 0.7071067811865475, -7.071067333495583e-10, 0.7071067811865477],
        [-3.1999999750180524e-10, -1.1999999706692824e-09, -1.00000000636315e-09, 1.0],
        [5.458563122638896e-16, 3.337104669690566e-16, -1.0, -1.2610739003980753e-15],
        [-0.0, 0.7071067811865476, 0.7071067811865476, 0.0],
        [-0.0, 1.0, -0.0, 0.0],
        [0.543075387480829, 0.3394221126232685, 0.5430753874808288, 0.5430753874808288],
        [-2.262741682132046e-10, -8.485281134128813e-10, 0.7071067811865472, 0.7071067811865478],
        [-0.8479983003745803, -0.5299989458119921, -0.0, 0.0],
        [-0.3544373867492863, 0.5398685453806746, 0.5398685453806746, 0.539868545380675],
        [-0.3592106034017569, 0.5388159062251674, 0.5388159062251674, 0.5388159062251681],
        [-0.42640143198440056, 0.6396021493091044, -1.3325044848369492e-09, 0.6396021493091051],
        [-0.4210723659961343, 0.641364975109499, -1.315851169696533e-09, 0.6413649751094997],
        [-0.524097424708363, -0.3275608920805313, -1.6378043932249278e-09, 0.786146138700349],
        [-0.5191270380030824, -0.3244544003741984, -1.622272000138263e-09, 0.7907189516458839],
        [-0.40720712723403374, -0.2545044557937934, 0.6202458534770346, 0.6202458534770351],
        [-0.4120209613073341, -0.2575131021046493, 0.6180314432485696, 0.6180314432485704],
        [0.46420708379891723, 0.2901294246436933, 0.4642070837989167, -0.6963106229677457],
        [-0.0, -4.267213619494706e-09, -0.0, -1.0],
        [3.450490902120774e-17, -1.0, 1.5968933251060316e-24, 2.971976253335692e-16],
        [-0.0, 0.0, 1.0, 0.0],
    ]
)
_TIGHT_LP_STALLS_B = np.array(
    [
        0.20000001444498072,
        1.9989503817004692,
        0.200000002537705,
        0.5500000064008206,
        1.744826941004978,
        -0.492899020038105,
        0.5499999957327866,
        0.5500000010668035,
        1.3329276555208374,
        1.194497041969384,
        1.474067336219527,
        1.586501239406468,
        1.5011107006147144,
        0.9545941546018392,
        0.09999999850000008,
        0.25000000000000144,
        1.8384776310850237,
        1.35,
        1.9165949126219162,
        0.9545941544250621,
        -0.49289900994075503,
        1.178030142574132,
        1.1764147301818704,
        0.5969620062439145,
        0.5977960833810964,
        -0.6583973920828072,
        -0.6569624713765636,
        0.2599810474361412,
        0.2549379712252369,
        1.6382567787820046,
        0.5500000010668036,
        0.2500000000000001,
        1.35,
    ]
)


def test_chebyshev_ball_when_the_tight_lp_stalls():
    """A 4-D Minkowski sum (found by hypothesis) whose tight Chebyshev LP HiGHS gives up on.

    With feasibility tolerances of 1e-10 HiGHS returns status 4 for these rows; the ball
    must still come out (from the default tolerances), inside the set to rounding.
    """
    P = Polytope.from_halfspaces(_TIGHT_LP_STALLS_A, _TIGHT_LP_STALLS_B)
    ball = P.chebyshev_ball()
    assert ball.radius == pytest.approx(0.26607243, abs=1e-6)
    assert np.all(P.A @ ball.center + ball.radius <= P.b + 1e-12)
    assert len(P.vertices) > 0 and P.volume() > 0


class TestEmpty:
    E = Polytope.cube(2, 1.0) & Polytope.cube(2, 1.0, center=[5, 5])

    def test_empty_properties(self):
        """No vertices, zero volume, support -inf, subset of anything."""
        assert self.E.is_empty
        assert self.E.vertices.shape == (0, 2)
        assert self.E.volume() == 0.0
        assert self.E.support([1, 0]) == -math.inf
        assert self.E <= Polytope.cube(2, 1.0)
        assert not Polytope.cube(2, 1.0) <= self.E
        assert [0, 0] not in self.E

    def test_algebra_with_empty(self):
        """⊕ with ∅ is ∅; ∅ ⊖ Q is ∅; image and projection of ∅ are ∅."""
        B = Polytope.cube(2, 1.0)
        assert (B + self.E).is_empty and (self.E + B).is_empty
        assert (self.E - B).is_empty
        assert (np.ones((1, 2)) @ self.E).is_empty
        assert self.E.project([0]).is_empty
        assert self.E.minimal().is_empty

    @pytest.mark.parametrize(
        "call",
        [
            lambda E: E.chebyshev_ball(),
            lambda E: E.interior_point(),
            lambda E: E.bounding_box(),
            lambda E: E.project_point([0, 0]),
            lambda E: Polytope.cube(2, 1.0) - E,
        ],
        ids=["chebyshev", "interior_point", "bounding_box", "project_point", "pontryagin"],
    )
    def test_needs_non_empty(self, call):
        """Operations that need a point raise EmptySetError naming the set."""
        with pytest.raises(EmptySetError, match="empty"):
            call(self.E)

    def test_infeasible_zero_row(self):
        """A row 0·x <= -1 makes the set empty (even when the other rows are unbounded)."""
        P = Polytope.from_halfspaces([[0, 0], [1, 0]], [-1, 1])
        assert P.is_empty


# ============================================================================ operators


B2 = Polytope.cube(2, 1.0)
H2 = Polytope.cube(2, 0.5)


@pytest.mark.parametrize(
    ("expr", "expected"),
    [
        (lambda: B2 + H2, Polytope.cube(2, 1.5)),
        (lambda: minkowski_sum(B2, H2), Polytope.cube(2, 1.5)),
        (lambda: B2 - H2, Polytope.cube(2, 0.5)),
        (lambda: pontryagin_difference(B2, H2), Polytope.cube(2, 0.5)),
        (lambda: B2 + np.array([1.0, 2.0]), Polytope.box([0, 1], [2, 3])),
        (lambda: np.array([1.0, 2.0]) + B2, Polytope.box([0, 1], [2, 3])),
        (lambda: [1.0, 2.0] + B2, Polytope.box([0, 1], [2, 3])),  # noqa: RUF005
        (lambda: B2 - [1.0, 2.0], Polytope.box([-2, -3], [0, -1])),
        (lambda: np.diag([2.0, 3.0]) @ B2, Polytope.box([-2, -3], [2, 3])),
        (lambda: image(np.diag([2.0, 3.0]), B2), Polytope.box([-2, -3], [2, 3])),
        (lambda: np.array([[1.0, 1.0]]) @ B2, Polytope.box([-2], [2])),
        (lambda: B2.preimage(np.diag([2.0, 4.0])), Polytope.box([-0.5, -0.25], [0.5, 0.25])),
        (lambda: 3 * B2, Polytope.cube(2, 3.0)),
        (lambda: B2 * 3, Polytope.cube(2, 3.0)),
        (lambda: np.float64(0.5) * B2, Polytope.cube(2, 0.5)),
        (lambda: -Polytope.box([0, 0], [1, 2]), Polytope.box([-1, -2], [0, 0])),
        (lambda: 0 * B2, Polytope.from_vertices([[0.0, 0.0]])),
        (lambda: B2 & Polytope.box([0, 0], [5, 5]), Polytope.box([0, 0], [1, 1])),
        (lambda: intersection(B2, Polytope.box([0, 0], [5, 5])), Polytope.box([0, 0], [1, 1])),
        (lambda: B2.translate([1, 1]), Polytope.box([0, 0], [2, 2])),
        (lambda: B2.scale(2.0, about=[1, 1]), Polytope.box([-3, -3], [1, 1])),
        (lambda: B2.product(Polytope.box([5], [6])), Polytope.box([-1, -1, 5], [1, 1, 6])),
        (
            lambda: cartesian_product(Polytope.box([5], [6]), B2),
            Polytope.box([5, -1, -1], [6, 1, 1]),
        ),
        (lambda: Polytope.box([0, 1, 2], [1, 2, 3]).project([2, 0]), Polytope.box([2, 0], [3, 1])),
    ],
    ids=lambda x: "",
)
def test_operator_closed_forms(expr, expected):
    """Each operator and named function against a closed form; the rows agree with vertices."""
    R = expr()
    assert isinstance(R, Polytope)
    assert R.equals(expected, tol=1e-9)
    assert_consistent(R)


def test_predicates_as_operators():
    """<=, >=, in, is_subset, equals."""
    small = Polytope.cube(2, 0.5)
    assert small <= B2 and B2 >= small
    assert not B2 <= small and not small >= B2
    assert is_subset(small, B2) and small.is_subset(B2)
    assert [0.9, -0.9] in B2 and (0.9, 2) not in B2
    assert B2.equals(Polytope.from_vertices(B2.vertices[::-1]))
    assert not B2.equals(small)
    assert (B2 + Polytope.cube(2, 1e-12)).equals(B2)  # permissive by GEOM_TOL
    assert not (B2 + Polytope.cube(2, 1e-6)).equals(B2)


@pytest.mark.parametrize(
    ("expr", "hint"),
    [
        (lambda: B2 | H2, "union"),
        (lambda: 3 | B2, "union"),
        (lambda: B2 < H2, "<="),
        (lambda: B2 > H2, ">="),
        (lambda: bool(B2), "is_empty"),
        (lambda: B2 if B2 else None, "is_empty"),
        (lambda: not B2, "is_empty"),
    ],
    ids=["or", "ror", "lt", "gt", "bool", "if", "not"],
)
def test_refused_operators(expr, hint):
    """|, <, > and truthiness raise TypeError with a hint of what to use instead."""
    with pytest.raises(TypeError, match=hint):
        expr()


@pytest.mark.parametrize(
    "expr",
    [
        lambda: B2 & 3,
        lambda: B2 + "a",
        lambda: B2 + None,
        lambda: B2 * B2,
        lambda: B2 * "x",
        lambda: [1, 2] - B2,
        lambda: B2 @ np.eye(2),
        lambda: B2 <= 3,
        lambda: B2 >= 3,
    ],
    ids=["and-int", "add-str", "add-none", "mul-set", "mul-str", "rsub", "matmul", "le", "ge"],
)
def test_foreign_operands(expr):
    """An operand of a type the operator does not take gives TypeError."""
    with pytest.raises(TypeError):
        expr()


@pytest.mark.parametrize(
    ("expr", "match"),
    [
        (lambda: B2 + [1, 2, 3], r"P \+ v: expected a vector v of length 2 .*got shape \(3,\)"),  # noqa: RUF005
        (lambda: [1, 2, 3] + B2, r"P \+ v: expected a vector v of length 2 .*got shape \(3,\)"),  # noqa: RUF005
        (lambda: np.ones(3) + B2, r"P \+ v: .*length 2 .*got shape \(3,\)"),
        (lambda: B2 + 1.0, r"P \+ v: expected a vector v of length 2 .*got a scalar"),
        (lambda: B2 - [1, 2, 3], r"P - v: expected a vector v of length 2 .*got shape \(3,\)"),
        (lambda: B2 - np.ones((1, 2)), r"P - v: .*length 2 .*got shape \(1, 2\)"),
        (lambda: B2 + [1.0, np.inf], r"v: expected finite numbers"),  # noqa: RUF005
        (lambda: B2 * [1, 2], r"a \* P: expected a scalar factor a, got shape \(2,\)"),
        (lambda: [1, 2] * B2, r"a \* P: expected a scalar factor a, got shape \(2,\)"),
        (lambda: np.ones((3, 3)) @ B2, r"M: expected shape \('\*', 2\), got \(3, 3\)"),
        (lambda: B2 + Polytope.cube(3, 1.0), r"minkowski_sum.*2 and 3"),
        (lambda: B2 - Polytope.cube(3, 1.0), r"pontryagin_difference.*2 and 3"),
        (lambda: B2 & Polytope.cube(3, 1.0), r"intersection.*2 and 3"),
        (lambda: B2 <= Polytope.cube(3, 1.0), r"is_subset.*2 and 3"),
        (lambda: B2 >= Polytope.cube(3, 1.0), r"is_subset.*3 and 2"),
        (lambda: B2.equals(Polytope.cube(3, 1.0)), r"is_subset.*2 and 3"),
        (lambda: [1, 2, 3] in B2, r"x: expected a point of length 2"),
    ],
    ids=[
        "add-list",
        "radd-list",
        "radd-array",
        "add-scalar",
        "sub-list",
        "sub-matrix",
        "add-inf",
        "mul-list",
        "rmul-list",
        "rmatmul",
        "add-set",
        "sub-set",
        "and-set",
        "le-set",
        "ge-set",
        "equals-set",
        "in",
    ],
)
def test_operand_of_the_wrong_dimension(expr, match):
    """A numeric operand of the wrong dimension gives DimensionError naming the dimensions,
    not Python's "unsupported operand type(s)"."""
    with pytest.raises(DimensionError, match=match):
        expr()


def test_operators_with_numeric_operands():
    """Translation by lists and arrays from either side, and scaling by a 0-d array."""
    for v in ([1, 2], (1, 2), np.array([1.0, 2.0])):
        assert (B2 + v).equals(Polytope.box([0, 1], [2, 3]))
        assert (v + B2).equals(Polytope.box([0, 1], [2, 3]))
        assert (B2 - v).equals(Polytope.box([-2, -3], [0, -1]))
    assert (B2 * np.array(2.0)).equals(Polytope.cube(2, 2.0))
    assert (np.float64(0.5) * B2).equals(Polytope.cube(2, 0.5))


def test_equality_across_dimensions_is_false():
    """== is value equality: sets of different dimension (or a non-set) are unequal, no error."""
    assert B2 != Polytope.cube(3, 1.0)
    assert not (B2 == Polytope.cube(3, 1.0))
    assert B2 != [1, 2]


def test_dimension_mismatch_messages():
    """A dimension mismatch names the operation and both dimensions."""
    with pytest.raises(DimensionError, match=r"minkowski_sum.*2 and 3"):
        B2 + Polytope.cube(3, 1.0)
    with pytest.raises(DimensionError, match=r"pontryagin_difference.*2 and 3"):
        B2 - Polytope.cube(3, 1.0)
    with pytest.raises(DimensionError, match=r"M: expected shape \('\*', 2\), got \(2, 3\)"):
        np.ones((2, 3)) @ B2
    with pytest.raises(DimensionError, match="x: expected a point of length 2"):
        B2.contains([1, 2, 3])
    with pytest.raises(DimensionError, match="d: expected direction"):
        B2.support([1, 2, 3])
    with pytest.raises(DimensionError, match="dims: expected distinct coordinates"):
        B2.project([0, 0])
    with pytest.raises(DimensionError, match="dims"):
        B2.project([2])


# ======================================================================= value semantics


def test_structural_equality_and_hash():
    """== compares the stored rows exactly; equal values hash equal; same set, other rows ≠."""
    P = Polytope.box([0, 0], [1, 1])
    Q = Polytope.box([0, 0], [1, 1])
    assert P == Q and hash(P) == hash(Q) and len({P, Q}) == 1
    R = Polytope.from_halfspaces(P.A[::-1], P.b[::-1])
    assert R != P and R.equals(P)
    assert P != "box" and P != 1
    assert (P == "box") is False


def test_hash_agrees_with_eq_on_signed_zeros():
    """Equal values hash equal even when one stores -0.0 where the other stores 0.0.

    Found by hand: -box gives rows with -0.0 entries; the same rows built by
    from_halfspaces hold 0.0; == said equal but the hashes differed.
    """
    N = -Polytope.box([0, 0], [1, 2])
    Q = Polytope.from_halfspaces(N.A + 0.0, N.b + 0.0)
    assert N == Q
    assert hash(N) == hash(Q)
    assert len({N, Q}) == 1


def test_immutable():
    """Attributes cannot be set or deleted; arrays and cached vertices are read-only."""
    P = Polytope.box([0, 0], [1, 1])
    with pytest.raises(AttributeError):
        P.A = np.eye(2)
    with pytest.raises(AttributeError):
        P.foo = 1
    with pytest.raises(ValueError):
        P.b[0] = 3.0
    with pytest.raises(ValueError):
        P.vertices[0, 0] = 3.0
    F = Polytope.from_halfspaces(P.A, P.b)
    with pytest.raises(ValueError):
        F.vertices[0, 0] = 3.0
    with pytest.raises(ValueError):
        F.chebyshev_ball().center[0] = 3.0


def test_input_arrays_are_copied():
    """Changing the caller's arrays afterwards does not change the polytope."""
    A = np.vstack([np.eye(2), -np.eye(2)])
    b = np.ones(4)
    V = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    P = Polytope.from_halfspaces(A, b)
    T = Polytope.from_vertices(V)
    A[0, 0], b[0], V[1, 0] = 9.0, 9.0, 9.0
    assert P.equals(Polytope.cube(2, 1.0)) and T.equals(triangle())


def test_constructor_is_private():
    """Polytope() directly raises TypeError naming the public constructors."""
    with pytest.raises(TypeError, match="from_halfspaces"):
        Polytope(np.eye(2), np.ones(2))


def test_repr_never_computes():
    """repr of a fresh from_halfspaces polytope leaves the cache empty (no LP, no qhull)."""
    P = Polytope.from_halfspaces(np.vstack([np.eye(3), -np.eye(3)]), np.ones(6))
    assert "vertices" not in P._cache and "cheb" not in P._cache
    cache = dict(P._cache)
    assert repr(P) == "Polytope(dim=3, halfspaces=6)"
    assert P._cache == cache
    _ = P.vertices
    assert repr(P) == "Polytope(dim=3, halfspaces=6, vertices=8)"


@pytest.mark.parametrize(
    "P",
    [
        Polytope.box([0, 0], [1, 2]),
        Polytope.from_halfspaces([[1, 0], [0, 1], [-1, -1]], [1, 1, 1]),
        Polytope.from_vertices([[0, 0, 0], [1, 0, 0], [0, 0, 1]]),
        Polytope.cube(2, 1.0) & Polytope.cube(2, 1.0, center=[5, 5]),
    ],
    ids=["box", "hrep", "flat3d", "empty"],
)
def test_pickle_round_trip(P):
    """pickle gives back an equal value with the same hash and the same set."""
    Q = pickle.loads(pickle.dumps(P))
    assert Q == P and hash(Q) == hash(P)
    assert same_points(Q.vertices, P.vertices)
    assert not Q.A.flags.writeable and not Q.vertices.flags.writeable
    with pytest.raises(AttributeError):
        Q.foo = 1


def test_caches_never_change_an_answer():
    """Answers before and after vertices/ball are cached are the same."""
    A = [[1, 2], [-1, 0.5], [0, -1], [1, -1]]
    b = [2, 1, 1, 1.5]
    P1 = Polytope.from_halfspaces(A, b)
    P2 = Polytope.from_halfspaces(A, b)
    pts = np.random.default_rng(0).uniform(-3, 3, size=(50, 2))
    before = P1.contains(pts)
    P1.vertices, P1.chebyshev_ball(), P1.minimal()
    np.testing.assert_array_equal(P1.contains(pts), before)
    assert P1.volume() == pytest.approx(P2.volume())
    assert P1 == P2


# ============================================================================ bad input


@pytest.mark.parametrize(
    ("call", "exc", "match"),
    [
        (
            lambda: Polytope.from_halfspaces([[1, np.nan], [0, 1]], [1, 1]),
            DimensionError,
            r"A: expected finite numbers",
        ),
        (
            lambda: Polytope.from_halfspaces([[1, 0], [0, 1]], [1, np.inf]),
            DimensionError,
            r"b: expected finite numbers",
        ),
        (
            lambda: Polytope.from_halfspaces([[1, 0], [0, 1]], [1, 1, 1]),
            DimensionError,
            r"b: expected length 2, got length 3",
        ),
        (
            lambda: Polytope.from_halfspaces([1, 0], [1]),
            DimensionError,
            r"A: expected a 2-D matrix, got an array of shape \(2,\)",
        ),
        (
            lambda: Polytope.from_halfspaces([["a", 0]], [1]),
            DimensionError,
            r"A: expected a matrix of numbers",
        ),
        (
            lambda: Polytope.from_halfspaces(np.zeros((4, 0)), np.zeros(4)),
            DimensionError,
            r"A: expected at least one column",
        ),
        (
            lambda: Polytope.from_halfspaces([[1, 0], [-1, 0]], [1, 1]),
            UnboundedSetError,
            r"A, b: expected a bounded polytope, got an unbounded set in R\^2 described by 2",
        ),
        (
            lambda: Polytope.from_halfspaces(np.zeros((0, 3)), np.zeros(0)),
            UnboundedSetError,
            r"R\^3 described by 0 half-spaces",
        ),
        (lambda: Polytope.from_vertices([[0, np.nan]]), DimensionError, r"V: expected finite"),
        (
            lambda: Polytope.from_vertices(np.zeros((0, 2))),
            EmptySetError,
            r"V: expected at least one point, got shape \(0, 2\)",
        ),
        (lambda: Polytope.from_vertices([1, 2, 3]), DimensionError, r"V: expected a 2-D matrix"),
        (
            lambda: Polytope.box([0, 0], [1]),
            DimensionError,
            r"upper: expected length 2, got length 1",
        ),
        (lambda: Polytope.box([0, 2], [1, 1]), EmptySetError, r"upper: expected upper >= lower"),
        (lambda: Polytope.box([0, np.nan], [1, 1]), DimensionError, r"lower: expected finite"),
        (lambda: Polytope.cube(0, 1.0), DimensionError, r"n: expected a positive integer, got 0"),
        (lambda: Polytope.cube(2.5, 1.0), DimensionError, r"n: expected a positive integer"),
        (lambda: Polytope.cube(2, -1.0), ParameterError, r"radius: expected a number in \[0.0"),
        (
            lambda: Polytope.cube(2, 1.0, center=[0, 0, 0]),
            DimensionError,
            r"center: expected length",
        ),
        (lambda: B2.translate([1, np.nan]), DimensionError, r"v: expected finite"),
        (lambda: B2.scale(np.inf), DimensionError, r"a: expected a finite number"),
        (lambda: B2.scale(2.0, about=[1]), DimensionError, r"about: expected length 2"),
        (lambda: B2.contains([np.nan, 0]), DimensionError, r"x: expected finite"),
        (lambda: B2.project_point([np.nan, 0]), DimensionError, r"x: expected finite"),
        (
            lambda: B2.project_point([0, 0, 0]),
            DimensionError,
            r"x: expected length 2, got length 3",
        ),
        (
            lambda: B2.preimage(np.ones((3, 2))),
            DimensionError,
            r"M: expected shape \(2, '\*'\), got \(3, 2\)",
        ),
        (lambda: B2.preimage(np.array([[1.0], [1.0]])), None, None),
        (
            lambda: B2.preimage(np.array([[1.0, 1.0], [1.0, 1.0]])),
            UnboundedSetError,
            r"expected a bounded polytope",
        ),
        (lambda: np.array([[1.0, np.inf], [0, 1]]) @ B2, DimensionError, r"M: expected finite"),
    ],
    ids=lambda x: "",
)
def test_bad_input(call, exc, match):
    """Bad input raises the documented error whose message names the argument."""
    if exc is None:
        call()
        return
    with pytest.raises(exc, match=match):
        call()


def test_errors_are_value_errors():
    """The error tree subclasses ValueError so generic handlers catch it."""
    for exc in (DimensionError, EmptySetError, ParameterError, UnboundedSetError):
        assert issubclass(exc, ValueError)


# ============================================================================ cvxpy check


@pytest.mark.parametrize(("n", "seed"), [(2, 0), (3, 1), (3, 2), (4, 3)])
def test_project_point_matches_cvxpy(n, seed):
    """project_point agrees with a cvxpy QP (cvxpy is used only here, in the test)."""
    import cvxpy as cp  # a dependency of segsets: the test must not skip silently

    rng = np.random.default_rng(seed)
    P = Polytope.from_vertices(rng.uniform(-1, 1, size=(12, n)))
    for x in rng.uniform(-3, 3, size=(4, n)):
        y = cp.Variable(n)
        cp.Problem(cp.Minimize(cp.sum_squares(y - x)), [P.A @ y <= P.b]).solve()
        np.testing.assert_allclose(P.project_point(x), y.value, atol=1e-5)


# ============================================================================ properties


@given(pairs())
@example(PQ=(Polytope.cube(3, 1.0), Polytope.from_halfspaces(*ILL_CONDITIONED_Q)))
def test_minkowski_commutative(PQ):
    """P ⊕ Q and Q ⊕ P are the same set, and both have rows that match their vertices."""
    P, Q = PQ
    S, T = P + Q, Q + P
    assert S.equals(T, tol=TOL)
    assert fresh(S).equals(fresh(T), tol=TOL)
    assert_consistent(S)


@given(pairs(), hnp.arrays(np.float64, (5, 4), elements=coord))
def test_support_additive(PQ, D):
    """h_{P⊕Q}(d) = h_P(d) + h_Q(d), evaluated from the rows of P ⊕ Q (fresh vertices)."""
    P, Q = PQ
    D = D[:, : P.dim]
    S = fresh(P + Q)
    np.testing.assert_allclose(S.support(D), P.support(D) + Q.support(D), atol=TOL)


#: Found with 400 examples: (P ⊖ Q) ⊕ Q in 4-D is 1353 points on which qhull's default
#: options stop with a topology error ("wide merge due to dupridge"); the retry succeeds.
DUPRIDGE_P = [[-0.9424966226641933, 0.0, 0.8671875, 0.0], [0.0, -0.451171875, -0.0625, 0.0]] + [
    [x, y, z, w]
    for x in (-1.2872834748648576, 0.7126965251351425)
    for y in (9.99999999995449e-06, 1.99999)
    for z in (-1.4925622271475398, 0.5074177728524603)
    for w in (-0.99999, 0.99999)
]
DUPRIDGE_Q = (
    np.vstack(
        [
            [
                [0.0, 0.5871680223233905, 0.5723782462501691, 0.5723782462501691],
                [0.5773502691896257, 0.0, 0.5773502691896257, 0.5773502691896257],
                [0.5, 0.5, 0.5, 0.5],
                [
                    -6.942863823122118e-10,
                    0.5089039297037415,
                    0.5089039297037415,
                    -0.6942863823122116,
                ],
            ],
            np.eye(4),
            -np.eye(4),
        ]
    ),
    np.array([0.10000000000000002, 0.1, 0.1, 0.58984375, *[1.5] * 8]),
)


#: With the cube of side 2 × 0.6366…, M P ⊕ 0.1·simplex is 80 points in 4-D that stop
#: qhull's defaults the same way (found at 400 examples with test_image_then_minkowski).
DUPRIDGE_M = [
    [-1.187500000001, 0.0, 0.0, 1e-12],
    [0.0, -0.859375, -0.34375, 0.015625],
    [-0.34375, -0.34375, -1.1875, 0.0],
    [-0.625, 0.75, -0.5, -2.375],
]


def _dupridge_case(case):
    if case == "1353 points":
        Q = Polytope.from_halfspaces(*DUPRIDGE_Q).scale(0.3311889677805333)
        P = Polytope.from_vertices(DUPRIDGE_P) - Q
    else:
        P = np.array(DUPRIDGE_M) @ Polytope.cube(4, 0.6366132932923638)
        Q = Polytope.from_vertices(0.1 * np.vstack([np.zeros(4), np.eye(4)]))
    return P, Q


class _DefaultsFail:
    """``ConvexHull`` whose default options fail with QH6271, as they did on the machine
    where these inputs were found. Whether they fail depends on the qhull build and the
    CPU, so the failure is injected: the retry path runs on every machine."""

    def __init__(self):
        self.calls = []

    def __call__(self, points, qhull_options=None, **kw):
        self.calls.append(qhull_options)
        if qhull_options is None:
            raise QhullError("QH6271 qhull topology error (injected): wide merge due to dupridge")
        return ConvexHull(points, qhull_options=qhull_options, **kw)


@pytest.mark.parametrize("case", ["1353 points", "80 points"])
def test_retried_hull_rows_hold_every_point(case, monkeypatch):
    """Where qhull's defaults fail (QH6271, injected), the retried hull's rows still contain
    every summed point: the retry once used "Qbb", whose equations come in rescaled
    coordinates."""
    import segsets.polytope._vertices as poly

    P, Q = _dupridge_case(case)
    pts = (P.vertices[:, None] + Q.vertices[None]).reshape(-1, 4)
    fake = _DefaultsFail()
    monkeypatch.setattr(poly, "ConvexHull", fake)
    hull = poly._convex_hull(pts)
    assert fake.calls[0] is None and fake.calls[1] in poly._QHULL_RETRY_OPTIONS
    eq = hull.equations
    assert (pts @ eq[:, :-1].T + eq[:, -1]).max() <= 1e-9
    S = P + Q  # the whole Minkowski path, through the retry
    assert (S.A @ pts.T - S.b[:, None]).max() <= 1e-9
    assert (S.A @ S.vertices.T - S.b[:, None]).max() <= 1e-9
    monkeypatch.undo()
    assert S.equals(Polytope.from_vertices(pts), tol=TOL)


def test_retry_refuses_a_hull_that_leaves_points_out(monkeypatch):
    """A retried hull whose rows leave a point outside is not kept: every option is tried,
    and the first failure is raised (injected failure and an injected bad hull)."""
    import segsets.polytope._vertices as poly

    pts = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]])

    class BadHull:
        equations = np.array([[1.0, 0, 0, -0.5]])  # x <= 0.5 leaves (1, 0, 0) out

    calls = []

    def fake(points, qhull_options=None, **kw):
        calls.append(qhull_options)
        if qhull_options is None:
            raise QhullError("QH6271 injected")
        return BadHull()

    monkeypatch.setattr(poly, "ConvexHull", fake)
    with pytest.raises(QhullError, match="QH6271 injected"):
        poly._convex_hull(pts)
    assert calls == [None, *poly._QHULL_RETRY_OPTIONS]


@given(pairs(), st.floats(0.1, 0.6))
@example(
    (Polytope.from_vertices(DUPRIDGE_P), Polytope.from_halfspaces(*DUPRIDGE_Q)), 0.3311889677805333
)
def test_pontryagin_then_minkowski_inside(PQ, s):
    """(P ⊖ Q) ⊕ Q ⊆ P, with Q shrunk so that the difference is often non-empty."""
    P, Q = PQ
    Q = Q.scale(s)
    D = P - Q
    assert (D + Q).is_subset(P, tol=TOL)


@given(pairs(), st.floats(0.1, 0.6))
@example(  # shrunk: the edge-merging 2-D sum joined two edges that were not parallel
    (
        Polytope.from_vertices([[-0.5, 0.5], [-0.5, -0.5], [0, -1], [0.5, -0.5], [0.5, 0.5]]),
        Polytope.from_vertices([[-0.5, 0.5], [-0.5, -0.5], [0, -1], [0.5, -0.5], [0.5, 0.5]]),
    ),
    0.5,
)
def test_minkowski_then_pontryagin_contains(PQ, s):
    """(P ⊕ Q) ⊖ Q ⊇ P."""
    P, Q = PQ
    Q = Q.scale(s)
    assert P.is_subset((P + Q) - Q, tol=TOL)


@given(pairs(), hnp.arrays(np.float64, (6, 4), elements=st.floats(-2, 2)), st.floats(0.1, 0.6))
def test_pontryagin_membership(PQ, X, s):
    """x ∈ P ⊖ Q ⇔ x + Q ⊆ P: the worst row violation is the same on both sides."""
    P, Q = PQ
    Q = Q.scale(s)
    X = X[:, : P.dim]
    D = P - Q
    viol_D = (X @ D.A.T - D.b).max(axis=1)
    viol_shift = np.array([((x + Q.vertices) @ P.A.T - P.b).max() for x in X])
    np.testing.assert_allclose(viol_D, viol_shift, atol=1e-9)
    for x, v in zip(X, viol_D):
        if abs(v) > 1e-6:  # away from the boundary both tests answer the same
            assert (x in D) == bool(np.all(P.contains(x + Q.vertices)))
    if not D.is_empty:  # the Chebyshev centre of D is inside; shifting Q there stays in P
        c = D.chebyshev_ball().center
        assert np.all(P.contains(c + Q.vertices, tol=TOL))


@given(dims.flatmap(polytopes))
def test_vertex_facet_round_trip(P):
    """from_vertices(P.vertices) equals P; from_halfspaces(P.A, P.b) has the same vertices."""
    assert Polytope.from_vertices(P.vertices).equals(P, tol=TOL)
    assert same_vertex_set(fresh(P).vertices, P.vertices)
    assert same_vertex_set(Polytope.from_vertices(P.vertices).vertices, P.vertices)


@given(dims.flatmap(polytopes))
def test_minimal(P):
    """minimal() is the same set with no more rows, each row a facet, and idempotent."""
    M = P.minimal()
    assert M.n_halfspaces <= P.n_halfspaces
    assert M.equals(P, tol=TOL)
    assert fresh(M).equals(P, tol=TOL)
    V = P.vertices
    tight = np.abs(V @ M.A.T - M.b) <= 1e-7
    assert np.all(tight.sum(axis=0) >= P.dim)  # every row touches at least n vertices
    assert M.minimal().n_halfspaces == M.n_halfspaces


@st.composite
def polytope_and_matrix(draw):
    n = draw(dims)
    return draw(polytopes(n)), draw(invertible(n))


@given(polytope_and_matrix())
def test_image_inverse(PM):
    """M⁻¹(M P) = P for invertible M (including reflections); rows match vertices."""
    P, M = PM
    R = M @ P
    assert_consistent(R)
    assert (np.linalg.inv(M) @ R).equals(P, tol=TOL)
    assert R.volume() == pytest.approx(abs(np.linalg.det(M)) * P.volume(), rel=1e-6, abs=1e-9)


@given(polytope_and_matrix())
@example(  # rows equal but for one ulp of b: their dual points were two hull vertices
    (
        Polytope.from_halfspaces(
            [[1, 0], [1, 0], [1, 0], [0, 1], [-1, 0], [0, -1]],
            [0.10937499999999999, 0.109375, 1.5, 1.5, 1.5, 1.5],
        ),
        np.array([[-3.5, -1.0], [-1.0, -3.5]]),
    ),
)
def test_preimage_is_image_of_inverse(PM):
    """P.preimage(M) = M⁻¹ P."""
    P, M = PM
    assert P.preimage(M).equals(np.linalg.inv(M) @ P, tol=TOL)


@given(polytope_and_matrix(), st.integers(0, 2))
@example(  # shrunk: a reflection made the cached 2-D vertices clockwise (fixed in image)
    (Polytope.from_vertices([[0, 0], [1.5, 0.5], [1.5, 1.5], [0.5, 1.5]]), np.diag([-0.5, 0.5])),
    0,
)
@example(  # found with 400 examples: the sum's 80 points stop qhull's defaults (dupridge)
    #         and the old retry ("Qbb") returned rows that missed points by 2.7
    (Polytope.cube(4, 0.6366132932923638), np.array(DUPRIDGE_M)),
    0,
)
def test_image_then_minkowski(PM, k):
    """(M P) ⊕ Q computed by the operator matches the hull of vertex sums (any det sign)."""
    P, M = PM
    Q = Polytope.from_vertices(0.1 * np.vstack([np.zeros(P.dim), np.eye(P.dim)]) + k * 0.01)
    R = M @ P
    S = R + Q
    ref = Polytope.from_vertices((R.vertices[:, None] + Q.vertices[None]).reshape(-1, P.dim))
    assert fresh(S).equals(ref, tol=TOL)


@st.composite
def product_factors(draw):
    n = draw(st.integers(1, 3))
    m = draw(st.integers(1, 4 - n))
    return draw(polytopes(n)), draw(polytopes(m))


@given(product_factors())
@example(  # found with 400 examples: the same in 3-D, hull vertices 1e-12 apart
    (
        Polytope.from_vertices(
            [
                [1e-12, 0.0, 0.0],
                [0.0, 0.0, 0.0],
                [0.5, 0.5, 1.5],
                [0.5, 1.5, 0.5],
                [0.5, 1.5, 1.5],
                [1.5, 0.5, 0.5],
                [1.5, 0.5, 1.5],
                [1.5, 1.5, 0.5],
                [1.5, 1.5, 1.5],
            ]
        ),
        Polytope.box([-1.0], [1.0]),
    ),
)
@example(  # found with 400 examples: hull vertices 1e-10 apart, one in 3-D and two in 2-D
    (
        Polytope.from_vertices([[1e-10, 0.0], [1.5, 0.5], [1.5, 1.5], [0.5, 1.5], [0.0, 0.0]]),
        Polytope.box([-1.0], [1.0]),
    ),
)
@example(  # GEOS kept (−2.2e-308, 0) between (0, 2) and (0, −1): collinear, not a vertex
    (
        Polytope.from_vertices(
            [[2.0, 0.0], [2.0, 2.0], [0.0, 2.0], [-2.2250738585072014e-308, 0.0], [0.0, -1.0]]
        ),
        Polytope.box([-1.0], [1.0]),
    ),
)
@example(  # with that subnormal GEOS returned a ring that is not convex (qhull is asked)
    (
        Polytope.from_vertices(
            [
                [-0.75, -1.25],
                [0.28321407076881255, 0.28321407076881255],
                [-0.75, -0.75],
                [-2.2250738585072014e-308, 0.0],
                [-1.25, -0.75],
                [-1.25, -1.25],
            ]
        ),
        Polytope.box([-1.0], [1.0]),
    ),
)
@example(  # found with 400 examples: three rows tilted 1e-10 apart through one vertex; in
    #         2-D it came out twice, 1.3e-6 apart (GEOS kept the rounding-collinear dual point)
    (
        Polytope.from_halfspaces(
            [
                [1.0, 0.0],
                [1.0, 2e-10],
                [1.0, 9.999999999e-11],
                [1.0, 0.0],
                [0.0, 1.0],
                [-1.0, -0.0],
                [-0.0, -1.0],
            ],
            [1.09375, 1.09375000001875, 1.093750000009375, 1.59375, 1.59375, 1.40625, 1.40625],
        ),
        Polytope.box([-1.0], [1.0]),
    ),
)
@example(  # found with 400 examples: (−1e-9, 0, 0) and (0, 0, 0), 0.7 of the merge pitch
    #         apart: merged in 3-D, kept in the 4-D product (the count is not asserted there)
    (
        Polytope.from_vertices(
            [
                [-1e-9, 0.0, 0.0],
                [0.0, 0.0, 0.0],
                [0.375, 0.375, 1.375],
                [0.375, 1.375, 0.375],
                [0.375, 1.375, 1.375],
                [1.375, 0.375, 0.375],
                [1.375, 0.375, 1.375],
                [1.375, 1.375, 0.375],
                [1.375, 1.375, 1.375],
            ]
        ),
        Polytope.box([-1.0], [1.0]),
    ),
)
def test_project_product(PQ):
    """Projecting P × Q on the first n (last m) coordinates gives back P (Q), and the
    product's vertices are the pairs of the factors' vertices.

    The count is asserted unless some pair of vertices lies in the band where merging
    near-duplicates is decided by rounding (between a quarter and ten times the pitch
    GEOM_TOL × scale): points closer than that are one vertex everywhere, points further
    apart two, and in between the two enumerations may judge a pair differently.
    """
    P, Q = PQ
    n, m = P.dim, Q.dim
    X = P.product(Q)
    assert X.project(range(n)).equals(P, tol=TOL)
    assert X.project(range(n, n + m)).equals(Q, tol=TOL)
    sets = (P.vertices, Q.vertices, X.vertices)
    pitches = [GEOM_TOL * max(1.0, float(abs(V).max())) for V in sets]
    if not any(in_merge_band(V, min(pitches) / 4, 10 * max(pitches)) for V in sets):
        assert len(X.vertices) == len(P.vertices) * len(Q.vertices)


def in_merge_band(V: np.ndarray, lo: float, hi: float) -> bool:
    """Some pair of rows of ``V`` is between ``lo`` and ``hi`` apart (max-norm)."""
    D = abs(V[:, None, :] - V[None, :, :]).max(axis=2)
    D = D[np.triu_indices(len(V), 1)]
    return bool(((D >= lo) & (D <= hi)).any())


@given(product_factors())
def test_product_volume(PQ):
    """vol(P × Q) = vol(P) vol(Q), for boxes (bounding boxes) and for the polytopes themselves."""
    P, Q = PQ
    B1, B2 = P.bounding_box(), Q.bounding_box()
    assert B1.product(B2).volume() == pytest.approx(B1.volume() * B2.volume(), rel=1e-9)
    assert cartesian_product(P, Q).volume() == pytest.approx(P.volume() * Q.volume(), rel=1e-6)


@given(dims.flatmap(polytopes))
@example(
    Polytope.from_halfspaces(  # shrunk: HiGHS's centre overshot a facet by 7.7e-8 (fixed)
        [[7.70096206e-08, -1], [0, 1], [1, 0], [-1, 0], [-7.70096325e-08, -1]],
        [7.70096206e-08, 2, 1, 1, 7.70096325e-08],
    )
)
def test_chebyshev_ball_inside(P):
    """The Chebyshev ball lies in P: every row's slack at the centre is at least the radius."""
    ball = P.chebyshev_ball()
    assert ball.radius > 0.01
    assert np.all(P.A @ ball.center + ball.radius <= P.b + 1e-12)
    assert ball.center in P


@st.composite
def polytope_and_points(draw):
    n = draw(dims)
    P = draw(polytopes(n))
    X = draw(hnp.arrays(np.float64, (4, n), elements=st.floats(-3, 3)))
    return P, X


@given(polytope_and_points())
@example(  # found with 400 examples: the foot (1, 1e-9) and the vertex (1, 0) tie in distance
    (Polytope.box([1.0, 0.0], [3.0, 2.0]), np.full((4, 2), 1e-9))
)
def test_project_point_is_nearest(PX):
    """y = proj_P(x) ∈ P and (x − y)·(v − y) <= 0 for every vertex v (the optimality test)."""
    P, X = PX
    scale = 1e-9 if P.dim <= 2 else 1e-6  # closed form in 1-D/2-D, a QP above
    for x in X:
        y = P.project_point(x)
        assert P.contains(y, tol=scale)
        assert np.all((P.vertices - y) @ (x - y) <= scale * max(1.0, np.linalg.norm(x - y)))
        dist_v = np.linalg.norm(P.vertices - x, axis=1).min()
        assert P.distance(x) <= dist_v + scale


@given(polytope_and_points(), st.floats(-2, 2))
@example(  # found with 400 examples: a 1-D set scaled to a width of 2.5e-12 is a point
    (Polytope.from_halfspaces([[1.0], [-1.0], [1.0]], [1.25, 1.25, 2.0]), np.zeros((4, 1))),
    1e-12,
)
@example(  # shrunk: a 1e-9 copy lost vertices to a second flatness test (fixed)
    (
        Polytope.from_halfspaces(
            np.vstack([[[1.0, -1.0]], np.eye(2), -np.eye(2)]), [0.1, 1.5, 1.5, 1.5, 1.5]
        ),
        np.zeros((4, 2)),
    ),
    1e-9,
)
def test_scale_about_point(PX, a):
    """P.scale(a, about=c) has vertices c + a (V − c); volume scales by |a|^n."""
    P, X = PX
    c = X[0]
    S = P.scale(a, about=c)
    expected = c + a * (P.vertices - c)
    assert Polytope.from_vertices(expected).equals(S, tol=TOL)
    assert fresh(S).equals(S, tol=TOL)
    # a set thinner than FLAT_TOL is flat by the tolerance policy: its volume is 0
    flat = 2 * FLAT_TOL * max(1.0, float(np.ptp(expected, axis=0).max())) ** (P.dim - 1)
    assert S.volume() == pytest.approx(abs(a) ** P.dim * P.volume(), rel=1e-6, abs=1e-12 + flat)


@given(pairs())
def test_intersection_is_greatest_lower_bound(PQ):
    """P ∩ Q ⊆ P, P ∩ Q ⊆ Q, and vertices of P inside Q are in P ∩ Q."""
    P, Q = PQ
    R = P & Q
    assert R <= P and R <= Q
    inside = P.vertices[Q.contains(P.vertices)]
    assert np.all(R.contains(inside))
    assert R.is_empty == (len(R.vertices) == 0)


# ------------------------------------------------------------ projection: Fourier–Motzkin


def _fm_equals_vertices(P: Polytope, dims: list[int]) -> None:
    fm = P.project(dims, method="fourier-motzkin")
    vx = P.project(dims, method="vertices")
    assert fm.dim == len(dims)
    assert fm.equals(vx, tol=1e-7)


@pytest.mark.parametrize("dims", [[0], [2], [0, 1], [2, 0], [0, 1, 2], [3, 1]])
def test_fm_projection_box_and_simplex(dims: list[int]) -> None:
    _fm_equals_vertices(Polytope.box([0, -1, 2, -3], [1, 2, 3, 4]), dims)
    simplex = Polytope.from_vertices(np.vstack([np.zeros(4), 2.0 * np.eye(4)]))
    _fm_equals_vertices(simplex, dims)


@settings(max_examples=8, deadline=None)
@given(st.integers(3, 4), st.integers(0, 2**32 - 1), st.data())
def test_fm_projection_random_hull(n: int, seed: int, data: st.DataObject) -> None:
    rng = np.random.default_rng(seed)
    P = Polytope.from_vertices(rng.normal(size=(n + 6, n)))
    k = data.draw(st.integers(1, min(3, n - 1)))
    dims = data.draw(st.permutations(range(n)))[:k]
    _fm_equals_vertices(P, list(dims))


def test_fm_projection_lifted_pre_set() -> None:
    """The lifted (e, u) set of sets.pre for a singular A, projected on e."""
    A = np.kron(np.eye(2), np.array([[1.0, 0.5], [0.0, 0.0]]))
    B = np.kron(np.eye(2), np.array([[0.125], [0.5]]))
    X, U, E = Polytope.cube(4, 1.0), Polytope.cube(2, 0.5), Polytope.cube(4, 1.0)
    Al = np.vstack(
        [
            np.hstack([X.A @ A, X.A @ B]),
            np.hstack([np.zeros((4, 4)), U.A]),
            np.hstack([E.A, np.zeros((8, 2))]),
        ]
    )
    bl = np.concatenate([X.b, U.b, E.b])
    L = Polytope.from_halfspaces(Al, bl)
    _fm_equals_vertices(L, [0, 1, 2, 3])
    _fm_equals_vertices(L, [0, 1])


def test_fm_projection_empty_and_bad_method() -> None:
    empty = Polytope.box([0, 0, 0], [1, 1, 1]) & Polytope.box([2, 2, 2], [3, 3, 3])
    assert empty.project([0, 1], method="fourier-motzkin").is_empty
    with pytest.raises(ParameterError):
        Polytope.cube(3, 1.0).project([0], method="qhull")


def test_project_auto_uses_fm_in_high_dimension() -> None:
    """The measured rule: a 10-D cube by Fourier–Motzkin, an 8-D one by vertices."""
    P = Polytope.from_halfspaces(Polytope.cube(10, 1.0).A, Polytope.cube(10, 1.0).b)
    Q = P.project(list(range(8)))
    assert "vertices" not in P._cache  # FM: the 1024 vertices were never enumerated
    assert Q.equals(Polytope.cube(8, 1.0))
    P8 = Polytope.from_halfspaces(Polytope.cube(8, 1.0).A, Polytope.cube(8, 1.0).b)
    assert P8.project(list(range(6))).equals(Polytope.cube(6, 1.0))
    assert "vertices" in P8._cache  # 5.7 ms by vertices against 72 ms by FM

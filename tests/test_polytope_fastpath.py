"""The LP-free path to vertices: a cheap interior point and one qhull call on the dual.

``from_halfspaces``, ``vertices``, ``is_empty`` and ``is_full_dimensional`` skip HiGHS when
the origin or the least-squares point of ``A x = b`` is well inside the set
(:func:`segsets.polytope._vertices._cheap_interior`). These tests check that the shortcut gives the
same answers as the Chebyshev-LP path it replaces, that it is really taken (the LP helper
is made to fail), and that it hands every case it cannot decide back to the LPs.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from segsets import Polytope
from segsets.errors import UnboundedSetError
from segsets.polytope import _bounded, _solvers, _vertices
from segsets.tolerance import GEOM_TOL

coord = st.floats(-3.0, 3.0, allow_nan=False, width=64)


def lp_path_vertices(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Vertices by the Chebyshev centre (one HiGHS LP) and qhull's HalfspaceIntersection."""
    from scipy.spatial import HalfspaceIntersection

    P = Polytope._trusted(A, b)
    ball = P._chebyshev()
    assert ball is not None and ball.radius > 1e-6
    hs = HalfspaceIntersection(np.hstack([P.A, -P.b[:, None]]), ball.center)
    return _vertices._extreme_points(hs.intersections, full_dim=True)


def same_points(V: np.ndarray, W: np.ndarray, tol: float) -> bool:
    if V.shape != W.shape:
        return False
    D = np.linalg.norm(V[:, None, :] - W[None, :, :], axis=2)
    return bool(np.all(D.min(axis=1) <= tol) and np.all(D.min(axis=0) <= tol))


@st.composite
def shifted_hulls(draw, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows of the hull of random points (well spread), moved by a random offset."""
    from scipy.spatial import ConvexHull

    k = draw(st.integers(n + 1, 12))
    pts = draw(hnp.arrays(np.float64, (k, n), elements=coord))
    pts = np.vstack([pts, np.eye(n) * 4.0, -np.eye(n) * 4.0])  # full-dimensional
    eq = ConvexHull(pts).equations
    t = draw(hnp.arrays(np.float64, (n,), elements=st.floats(-50.0, 50.0, width=64)))
    A, b = eq[:, :-1], -eq[:, -1]
    return A, b + A @ t


#: Found with 400 examples: two facets of a hull tilted 1e-8 from each other. Where they
#: meet, a vertex's place is ill-conditioned: it moves by 6e-8 between the two paths
#: while the set moves by ~1e-15.
NEARLY_COPLANAR = (
    np.array(
        [
            [-0.5773502691896258, -0.5773502691896258, -0.5773502691896258],
            [0.5773502691896258, -0.5773502691896258, -0.5773502691896258],
            [-0.5773502691896258, -0.5773502691896258, 0.5773502691896258],
            [0.5773502749250854, -0.5773502749250854, 0.5773502577187063],
            [0.5773502577187063, -0.5773502749250854, 0.5773502749250854],
            [0.5773502691896258, 0.5773502691896258, -0.5773502691896258],
            [-0.5773502691896258, 0.5773502691896258, -0.5773502691896258],
            [-0.5773502691896258, 0.5773502691896258, 0.5773502691896258],
            [0.7071067811865475, 0.7071067811865475, 0.0],
            [0.0, 0.7071067811865475, 0.7071067811865475],
            [0.7071067811865475, 0.0, 0.7071067811865475],
            [0.7071067811865475, 0.0, 0.7071067811865475],
        ]
    ),
    np.array(
        [
            1.1547005383792517,
            3.4641016151377553,
            1.1547005383792517,
            3.4641016495505124,
            3.4641016151377544,
            3.4641016151377553,
            1.1547005383792517,
            1.1547005383792517,
            4.242640687119285,
            2.82842712474619,
            4.242640687119285,
            4.242640687119285,
        ]
    ),
)


def hausdorff_within(V: np.ndarray, W: np.ndarray, tol: float) -> bool:
    """conv(V) and conv(W) within ``tol`` of each other: each list's points satisfy the
    other hull's rows to ``tol`` (vertex positions themselves may be ill-conditioned)."""
    for X, Y in ((V, W), (W, V)):
        H = Polytope.from_vertices(Y)
        if not (X @ H.A.T - H.b <= tol).all():
            return False
    return True


@given(st.integers(2, 4).flatmap(shifted_hulls))
@example((np.vstack([np.eye(3), -np.eye(3)]), np.array([10.1, 500.0, 0.5, -9.9, 500.0, 0.5])))
@example(NEARLY_COPLANAR)
def test_vertices_match_the_lp_path(Ab):
    """Whichever path from_halfspaces takes, its vertices describe the Chebyshev path's set,
    satisfy every row, and, where every vertex is well separated, are the same points."""
    A, b = Ab
    P = Polytope.from_halfspaces(A, b)
    W = lp_path_vertices(A, b)
    V = np.asarray(P.vertices)
    scale = max(1.0, float(np.abs(W).max()))
    assert hausdorff_within(V, W, 1e-9 * scale)
    assert np.all(P.A @ V.T <= P.b[:, None] + 1e-9 * scale)
    gaps = np.linalg.norm(W[:, None] - W[None], axis=2)
    np.fill_diagonal(gaps, np.inf)
    if gaps.min() > 1e-3 * scale:
        assert same_points(V, W, 1e-6 * scale)


def _no_lp(*args, **kwargs):
    raise AssertionError("an LP was solved on the LP-free path")


@pytest.mark.parametrize("n", [2, 3, 4])
@pytest.mark.parametrize("shift", [0.0, 7.5])
def test_no_lp_when_a_cheap_interior_point_exists(monkeypatch, n, shift):
    """About the origin, or moved (least-squares point): construction, vertices, emptiness,
    full dimension and volume solve no LP."""
    rng = np.random.default_rng(n)
    from scipy.spatial import ConvexHull

    eq = ConvexHull(rng.normal(size=(30, n))).equations
    A, b = eq[:, :-1], -eq[:, -1] + eq[:, :-1] @ np.full(n, shift)
    monkeypatch.setattr(_solvers, "linprog", _no_lp)
    P = Polytope.from_halfspaces(A, b)
    Q = P & Polytope.cube(n, 100.0, center=np.full(n, shift))  # nothing cached
    for X in (P, Q):
        assert not X.is_empty
        assert X.is_full_dimensional
        assert X.volume() > 0.0
    assert Q.vertices.shape == P.vertices.shape


def test_thin_box_far_from_origin_needs_no_lp(monkeypatch):
    """A 0.1 × 1000 × 1 box off the origin: its least-squares point is the centre (slack
    ratio 1e-4), and qhull's vertices from there are the corners to rounding."""
    import itertools

    A = np.vstack([np.eye(3), -np.eye(3)])
    b = np.array([10.05, 500.0, 0.5, -9.95, 500.0, 0.5])
    x, s = _vertices._cheap_interior(A, b)
    np.testing.assert_allclose(x, [10.0, 0.0, 0.0], atol=1e-12)
    assert s.min() / s.max() < 1e-3
    monkeypatch.setattr(_solvers, "linprog", _no_lp)
    P = Polytope.from_halfspaces(A, b)
    corners = np.array(list(itertools.product((9.95, 10.05), (-500, 500), (-0.5, 0.5))))
    assert same_points(np.asarray(P.vertices), corners, 1e-11)


def _flat_hull_rows(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A hull of random points squashed 1000× along z and moved: the least-squares point
    of its rows falls outside it, so no LP-free candidate exists."""
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(40, 3)) * np.array([1.0, 1.0, 1e-3]) + np.array([5.0, -3.0, 2.0])
    eq = ConvexHull(pts).equations
    return _vertices._normalise(eq[:, :-1], -eq[:, -1])


@pytest.mark.parametrize("seed", [0, 2, 3])  # (seed 1: its least-squares point is inside)
def test_flat_hull_uses_clarabel_then_highs(monkeypatch, seed):
    """No cheap point: Clarabel's Chebyshev point feeds qhull (no HiGHS LP); without
    Clarabel's point, HiGHS's. Both give the vertices of the Chebyshev path."""
    A, b = _flat_hull_rows(seed)
    assert _vertices._cheap_interior(A, b) is None
    W = lp_path_vertices(A, b)
    tol = 1e-9 * max(1.0, float(np.abs(W).max()))
    with monkeypatch.context() as mp:
        mp.setattr(_solvers, "linprog", _no_lp)
        P = Polytope.from_halfspaces(A, b)
        assert same_points(np.asarray(P.vertices), W, tol)
        assert not P.is_empty and P.is_full_dimensional  # from the cached point, no LP
    monkeypatch.setattr(_vertices, "_interior_by_clarabel", lambda A, b: None)
    assert same_points(np.asarray(Polytope.from_halfspaces(A, b).vertices), W, tol)


def test_checked_vertices_rejects_off_boundary_and_infeasible_points():
    """The acceptance test of qhull's output: all rows hold, each point is on n rows."""
    C = Polytope.cube(2, 1.0)
    V = np.array(C.vertices)
    assert _vertices._checked_vertices(V, C.A, C.b) is V
    moved_out = V.copy()
    moved_out[0] *= 1.0 + 1e-6
    assert _vertices._checked_vertices(moved_out, C.A, C.b) is None
    moved_in = V.copy()
    moved_in[0] *= 1.0 - 1e-6
    assert _vertices._checked_vertices(moved_in, C.A, C.b) is None
    assert _vertices._checked_vertices(None, C.A, C.b) is None


@pytest.mark.parametrize(
    ("A", "b"),
    [
        ([[1, 0], [0, 1], [-1, -1]], [1, 1, 5]),  # a triangle: bounded
        ([[1, 0], [0, 1], [-1, 0]], [1, 1, 1]),  # a half-strip: unbounded
        ([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], [1, 1, 1, 1, 1]),
        ([[1, 0], [-1, 0], [0, 1], [0, -1], [1, 1e-12]], [1, 1, 1, 1, 1]),
    ],
)
def test_boundedness_agrees_with_stiemke(A, b):
    """from_halfspaces' decision (certificate, dual hull or LP) agrees with Stiemke's LP."""
    An, _ = _vertices._normalise(np.array(A, float), np.array(b, float))
    bounded = _bounded._is_bounded_rows(An)
    if bounded:
        assert Polytope.from_halfspaces(A, b).n_halfspaces == len(b)
    else:
        with pytest.raises(UnboundedSetError):
            Polytope.from_halfspaces(A, b)


def test_nearly_unbounded_is_handed_to_the_lp():
    """Rows bounded only through a 1e-14 tilt: qhull declines, the Stiemke LP decides."""
    A = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [1.0, -1e-14]])
    An, bn = _vertices._normalise(A, np.ones(4))
    cheap = _vertices._cheap_interior(An, bn)
    assert cheap is not None
    assert _vertices._dual_hull_vertices(An, *cheap) is None
    assert not _bounded._bounded_certificate(An)
    assert not _bounded._is_bounded_rows(An)  # at HiGHS's tolerances: unbounded
    with pytest.raises(UnboundedSetError):
        Polytope.from_halfspaces(A, np.ones(4))


@given(hnp.arrays(np.float64, (6,), elements=st.floats(-2.0, 2.0, width=64)))
def test_one_dimensional_closed_form(c):
    """1-D: vertices and emptiness from the rows directly; unbounded when one-sided."""
    lo, hi = sorted(c[:2])
    P = Polytope.from_halfspaces([[1.0], [-1.0], [2.0]], [hi, -lo, 2 * hi + abs(c[2])])
    assert not P.is_empty
    np.testing.assert_allclose(
        P.vertices.ravel(), [lo, hi] if hi - lo > 1e-9 else [0.5 * (lo + hi)], atol=1e-12
    )
    E = Polytope.from_halfspaces([[1.0], [-1.0]], [lo - 1.0, -hi])
    assert E.is_empty and len(E.vertices) == 0
    with pytest.raises(UnboundedSetError):
        Polytope.from_halfspaces([[1.0], [3.0]], [hi, hi])


def test_from_vertices_2d_merges_points_apart_by_a_subnormal():
    """Found by hypothesis: GEOS kept (7e-181, 0) and (0, 0) as two hull vertices, and
    the edge between them had no normal. They are one vertex."""
    V = [[7.17866389e-181, 0.0], [1.5, 0.5], [1.5, 1.5], [0.5, 1.5], [0.0, 0.0]]
    P = Polytope.from_vertices(V)
    assert len(P.vertices) == 4
    assert np.isfinite(P.A).all() and np.isfinite(P.b).all()
    assert P.contains(np.array(V)).all()
    assert P.equals(Polytope.from_vertices(V[1:]), tol=1e-12)


@given(
    st.integers(2, 4).flatmap(
        lambda n: hnp.arrays(np.float64, (7, n), elements=st.floats(-1.0, 1.0, width=64))
    ),
    st.booleans(),
)
@example(
    np.array(
        [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [1.0, -1e-14], [0.0, 1.0], [1.0, 1.0], [-1.0, 1.0]]
    ),
    False,
)
@example(
    np.vstack(
        [[1e-106, 1e-106, 0.25, 1e-106]]
        + [[1.0, 1e-106, 1e-106, 1e-106]] * 5
        + [[1e-106, 1.0, 1e-106, 1e-106]]
    ),
    False,
)  # no e_4 part: inv overflows
def test_certificate_is_sound(N, one_sided):
    """The bounded-certificate never says "bounded" where the Stiemke LP says otherwise,
    and always refuses rows that all lie in one closed half-space (a recession direction).
    """
    norms = np.linalg.norm(N, axis=1)
    if np.any(norms < 1e-3):
        return
    A = N / norms[:, None]
    if one_sided:  # flip rows so that every a_i·d <= 0 for d = e_1
        A = np.where(A[:, :1] > 0, -A, A)
    if _bounded._bounded_certificate(A):
        assert _bounded._is_bounded_rows(A)
    if one_sided:
        assert not _bounded._bounded_certificate(A)


def _cross_polytope(n: int) -> tuple[np.ndarray, np.ndarray]:
    """{x : Σ ±x_i <= 1}: 2^n rows, 2n vertices, each on 2^(n-1) rows."""
    import itertools

    A = np.array(list(itertools.product((-1.0, 1.0), repeat=n)))
    return A, np.ones(len(A))


def _degenerate_cases() -> list[tuple[str, np.ndarray, np.ndarray, int]]:
    """(name, A, b, vertex count) for vertices on more than n rows, and repeated rows."""
    cube_A = np.vstack([np.eye(3), -np.eye(3)])
    pyramid_A = np.array([[0, 0, -1], [1, 0, 1], [-1, 0, 1], [0, 1, 1], [0, -1, 1.0]])
    out = [
        ("square pyramid (apex on 4 rows)", pyramid_A, np.array([0, 1, 1, 1, 1.0]), 5),
        (
            "cube, rows repeated and one ulp apart",
            np.vstack([cube_A, cube_A[:2]]),
            np.r_[np.ones(6), 1.0, np.nextafter(1.0, 2.0)],
            8,
        ),
        (
            "cube cut through a corner (x+y+z <= 3)",
            np.vstack([cube_A, [[1, 1, 1.0]]]),
            np.r_[np.ones(6), 3.0],
            8,
        ),
    ]
    for n in (3, 4):
        A, b = _cross_polytope(n)
        out.append((f"cross-polytope {n}-D", A, b, 2 * n))
    A, b = _cross_polytope(3)
    out.append(("cross-polytope 3-D moved", A, b + A @ np.array([4.0, -1.0, 2.5]), 6))
    return out


@pytest.mark.parametrize(
    ("name", "A", "b", "k"), _degenerate_cases(), ids=[c[0] for c in _degenerate_cases()]
)
def test_degenerate_vertices_counted_once(name, A, b, k):
    """A vertex where more than n rows meet is one vertex, as on the Chebyshev path."""
    P = Polytope.from_halfspaces(A, b)
    assert len(P.vertices) == k, name
    W = lp_path_vertices(A, b)
    assert same_points(np.asarray(P.vertices), W, 1e-9 * max(1.0, float(np.abs(W).max())))


def tilted_cube(n: int, seed: int, eps: float = 2e-7, k: int = 8):
    """[-1, 1]^n plus k copies of its rows tilted and moved by about eps (as the λ-CIS
    iteration makes them); the same construction as ``benchmarks/sets.py``'s."""
    rng = np.random.default_rng(seed)
    A0 = np.vstack([np.eye(n), -np.eye(n)])
    T = A0[rng.integers(0, 2 * n, k)] + eps * rng.normal(size=(k, n))
    return np.vstack([A0, T]), np.concatenate([np.ones(2 * n), 1.0 + eps * rng.normal(size=k)])


@pytest.mark.parametrize("n", [2, 3, 4])
@pytest.mark.parametrize("seed", range(6))
def test_rows_tilted_by_1e7_give_the_right_vertices(n, seed):
    """Rows within 1e-7 of parallel: cddlib's floating-point H → V (pytope's) returns a
    wrong vertex set for most of these seeds (e.g. half the square's area, no error); the
    vertices here must match HiGHS' support function in every direction tried."""
    from scipy.optimize import linprog

    A, b = tilted_cube(n, seed)
    V = Polytope.from_halfspaces(A, b).vertices
    assert len(V) >= 2**n
    for c in np.random.default_rng(100 + seed).normal(size=(12, n)):
        lp = linprog(-c, A_ub=A, b_ub=b, bounds=[(None, None)] * n, method="highs")
        assert abs(float((V @ c).max()) + lp.fun) <= 1e-6 * np.abs(c).sum()


@st.composite
def near_duplicate_points(draw: st.DrawFn) -> np.ndarray:
    """Points in 1–13-D, some repeated, moved by a few ulps, or by about the pitch."""
    n = draw(st.integers(1, 13))
    k = draw(st.integers(2, 12))
    V = draw(hnp.arrays(float, (k, n), elements=st.floats(-3, 3, width=64)))
    copies = draw(
        st.lists(
            st.tuples(st.integers(0, k - 1), st.sampled_from([0.0, 1e-15, 3e-10, 2e-9, 1e-6])),
            max_size=4,
        )
    )
    return np.vstack([V] + [V[i] + step * np.arange(1, n + 1) / n for i, step in copies])


@given(near_duplicate_points())
@example(np.array([[1e-12, 0.0, 0.0], [0.0, 0.0, 0.0], [1.5, 1.5, 1.5]]))
def test_clearly_apart_only_when_nothing_would_merge(V):
    """The one-sort screen is sound: when it says "apart", no two rows are within the
    near-duplicate pitch in every coordinate, so the merge would change nothing."""
    if _vertices._clearly_apart(V):
        pitch = GEOM_TOL * max(1.0, float(abs(V).max()))
        D = abs(V[:, None, :] - V[None, :, :]).max(axis=2)
        np.fill_diagonal(D, np.inf)
        assert (D >= pitch).all()
        assert np.array_equal(_vertices._drop_near_duplicates(V), V)


def test_clearly_apart_settles_distinct_vertices():
    """A random hull's and a 4-cube's vertices pass the screen; a near-copy does not."""
    cube = np.array(np.meshgrid(*[[-1.0, 1.0]] * 4)).reshape(4, -1).T
    assert _vertices._clearly_apart(np.random.default_rng(5).normal(size=(40, 3)))
    assert _vertices._clearly_apart(cube)
    assert not _vertices._clearly_apart(np.vstack([cube, cube[:1] + 1e-13]))

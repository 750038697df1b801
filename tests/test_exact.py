"""Tests of segsets.exact: the exact rational checker (no solver anywhere in it).

scipy appears here only as an independent float reference.
"""

from __future__ import annotations

import itertools
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial import ConvexHull, HalfspaceIntersection

from segsets import exact as ex
from segsets.errors import DimensionError, EmptySetError, SegsetsError, UnboundedSetError

F = Fraction


def box(lo, hi):
    """Rows of the box lo <= x <= hi (unit rows)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    n = len(lo)
    return np.vstack([np.eye(n), -np.eye(n)]), np.concatenate([hi, -lo])


def vset(V):
    return {tuple(F(x) for x in v) for v in V}


def floats(V):
    return np.array([[float(x) for x in v] for v in V])


def close_sets(X, Y, tol):
    """Every point of X is within tol of a point of Y and vice versa."""
    D = np.linalg.norm(X[:, None, :] - Y[None, :, :], axis=2)
    return D.min(axis=1).max() <= tol and D.min(axis=0).max() <= tol


# ------------------------------------------------------------------- conversions


def test_to_fractions_is_exact_for_scalar_vector_matrix():
    """Each float becomes the exact rational it denotes, in the same nesting."""
    assert ex.to_fractions(0.1) == F(3602879701896397, 36028797018963968)
    assert ex.to_fractions([0.5, -2.0]) == [F(1, 2), F(-2)]
    M = ex.to_fractions(np.array([[0.25, 1.0], [3.0, -0.125]]))
    assert M == [[F(1, 4), F(1)], [F(3), F(-1, 8)]]
    assert isinstance(M, list) and isinstance(M[0], list)


def test_to_fractions_passes_fractions_and_ints_through():
    """Fractions and ints (including big ones) are not rounded through float."""
    big = 2**80 + 1
    assert ex.to_fractions([F(1, 3), big]) == [F(1, 3), F(big)]
    assert ex.to_fractions(np.array([1, 2, 3])) == [F(1), F(2), F(3)]


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_to_fractions_rejects_non_finite_naming_the_argument(bad):
    """NaN and ±inf raise DimensionError whose message names the argument."""
    with pytest.raises(DimensionError, match=r"^b_theta: expected finite"):
        ex.to_fractions([1.0, bad], name="b_theta")
    with pytest.raises(DimensionError, match=r"^x: "):
        ex.to_fractions(bad)


def test_to_fractions_rejects_more_than_two_dimensions():
    """Only scalars, vectors and matrices are converted."""
    with pytest.raises(DimensionError, match="shape"):
        ex.to_fractions(np.zeros((2, 2, 2)))


def test_conversion_cache_follows_array_content():
    """Mutating an array in place after a check changes the next answer (content-keyed cache)."""
    A, b = box([0, 0], [1, 1])
    assert vset(ex.exact_vertices(A, b, None)) == vset([(0, 0), (1, 0), (0, 1), (1, 1)])
    b[0] = 2.0
    assert vset(ex.exact_vertices(A, b, None)) == vset([(0, 0), (2, 0), (0, 1), (2, 1)])


# ----------------------------------------------------------------------- verdicts


def test_exact_check_refuses_truthiness():
    """bool(ExactCheck) raises TypeError pointing at .ok."""
    c = ex.ExactCheck(False, "claim", F(-1), "row 0")
    with pytest.raises(TypeError, match=r"\.ok"):
        bool(c)
    with pytest.raises(TypeError):
        if c:  # pragma: no cover - the test is that this raises
            pass


def test_exact_check_is_frozen_and_require_raises_on_failure():
    """An ExactCheck is immutable; require() raises ExactCheckError when not ok."""
    c = ex.ExactCheck(False, "claim", F(-1), "row 0 violated")
    with pytest.raises(AttributeError):
        c.ok = True  # type: ignore[misc]
    with pytest.raises(ex.ExactCheckError, match="claim: row 0 violated"):
        c.require()
    ok = ex.ExactCheck(True, "claim", F(0), "")
    assert ok.require() is ok


def test_error_classes_join_the_segsets_tree():
    """Exact precondition failures are also the matching segsets errors."""
    assert issubclass(ex.ExactCheckError, SegsetsError)
    assert issubclass(ex.ExactEmptyError, EmptySetError)
    assert issubclass(ex.ExactUnboundedError, UnboundedSetError)
    assert issubclass(ex.ExactFlatError, ex.ExactCheckError)


# ------------------------------------------------------------------------ slacks


def test_halfspace_slack_on_a_box():
    """The slack is min_i (b_i − a_i·x), exactly, in the rows' own scaling."""
    A, b = box([-1, -1], [1, 1])
    assert ex.halfspace_slack(A, b, [0.5, 0.25]) == F(1, 2)
    assert ex.halfspace_slack(A, b, [1.0, 0.0]) == 0
    assert ex.halfspace_slack(2 * A, 2 * b, [0.5, 0.25]) == 1  # scaling is kept
    assert ex.halfspace_slack(A, b, [2.0, 0.0]) == -1


def test_halfspace_slack_sees_rounding_that_floats_hide():
    """0.1 + 0.2 exceeds 0.3 by one ulp: exactly negative, not 'about zero'."""
    s = ex.halfspace_slack([[1.0]], [0.3], [0.1 + 0.2])
    assert s < 0
    assert s == F(0.3) - F(0.1 + 0.2)


def test_points_in_halfspaces_reports_worst_point_and_row():
    """ok iff every point satisfies every row; worst is the smallest slack overall."""
    A, b = box([-1, -1], [1, 1])
    c = ex.points_in_halfspaces(A, b, [[0, 0], [0.5, 1.0]])
    assert c.ok and c.worst == 0
    c = ex.points_in_halfspaces(A, b, [[0, 0], [0.5, 1.25], [-1.5, 0]])
    assert not c.ok and c.worst == F(-1, 2)
    assert "point 2 violates row 2" in c.detail


def test_points_in_halfspaces_with_no_points_is_vacuous():
    """An empty point set is inside anything, with worst None."""
    A, b = box([-1], [1])
    c = ex.points_in_halfspaces(A, b, np.zeros((0, 1)))
    assert c.ok and c.worst is None


def test_shapes_are_checked_with_names():
    """Mismatched shapes raise DimensionError naming the argument and both shapes."""
    A, b = box([-1, -1], [1, 1])
    with pytest.raises(DimensionError, match=r"^b: expected shape \(4,\)"):
        ex.halfspace_slack(A, b[:3], [0, 0])
    with pytest.raises(DimensionError, match=r"^x: expected length 2"):
        ex.halfspace_slack(A, b, [0, 0, 0])
    with pytest.raises(DimensionError, match=r"^points: expected points of length 2"):
        ex.points_in_halfspaces(A, b, [[0, 0, 0]])
    with pytest.raises(DimensionError, match=r"^hint_vertices: expected shape"):
        ex.exact_vertices(A, b, [[0, 0, 0]])


# ---------------------------------------------------------------------- vertices


def _cube(n, r=1.0):
    return box([-r] * n, [r] * n)


def _cross(n):
    A = np.array(list(itertools.product([-1.0, 1.0], repeat=n)))
    return A, np.ones(len(A))


CASES = {
    "interval": (*box([-1], [2]), [(-1,), (2,)]),
    "square": (*box([0, 0], [1, 2]), [(0, 0), (1, 0), (0, 2), (1, 2)]),
    "triangle": (
        np.array([[-1.0, 0], [0, -1], [1, 1]]),
        np.array([0.0, 0, 1]),
        [(0, 0), (1, 0), (0, 1)],
    ),
    # non-dyadic vertex: the exact answer is 1/4, not the float nearest to it
    "thirds": (
        np.array([[-1.0, 0], [0, -1], [1, 3], [3, 1]]),
        np.array([0.0, 0, 1, 1]),
        [(0, 0), (F(1, 3), 0), (0, F(1, 3)), (F(1, 4), F(1, 4))],
    ),
    "square_redundant": (
        np.vstack([box([0, 0], [1, 1])[0], [[1, 1], [1, 0], [0.6, 0.8]]]),
        np.concatenate([box([0, 0], [1, 1])[1], [5, 3, 10]]),
        [(0, 0), (1, 0), (0, 1), (1, 1)],
    ),
    # three rows through (1, 1): x <= 1, y <= 1, x + y <= 2
    "square_degenerate": (
        np.vstack([box([0, 0], [1, 1])[0], [[1, 1]]]),
        np.concatenate([box([0, 0], [1, 1])[1], [2]]),
        [(0, 0), (1, 0), (0, 1), (1, 1)],
    ),
    # the same halfspace three times, scaled
    "square_repeated_rows": (
        np.vstack([box([0, 0], [1, 1])[0], [[2, 0], [0.5, 0]]]),
        np.concatenate([box([0, 0], [1, 1])[1], [2, 0.5]]),
        [(0, 0), (1, 0), (0, 1), (1, 1)],
    ),
    "pentagon_cut": (
        np.vstack([box([0, 0], [1, 1])[0], [[1, 1]]]),
        np.concatenate([box([0, 0], [1, 1])[1], [1.5]]),
        [(0, 0), (1, 0), (0, 1), (1, F(1, 2)), (F(1, 2), 1)],
    ),
    "cube": (*_cube(3), list(itertools.product([-1, 1], repeat=3))),
    "simplex3": (
        np.array([[-1.0, 0, 0], [0, -1, 0], [0, 0, -1], [1, 1, 1]]),
        np.array([0.0, 0, 0, 1]),
        [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)],
    ),
    # degenerate in 3-D: four facets at each vertex
    "octahedron": (
        *_cross(3),
        [tuple(s * e for e in row) for row in np.eye(3, dtype=int) for s in (1, -1)],
    ),
    # degenerate apex: four facets meet at (0, 0, 1)
    "pyramid": (
        np.array([[0.0, 0, -1], [1, 0, 1], [-1, 0, 1], [0, 1, 1], [0, -1, 1]]),
        np.array([0.0, 1, 1, 1, 1]),
        [(1, 1, 0), (1, -1, 0), (-1, 1, 0), (-1, -1, 0), (0, 0, 1)],
    ),
    # cube with an extra tight row through the corner (1, 1, 1)
    "cube_degenerate_corner": (
        np.vstack([_cube(3)[0], [[1, 1, 1]]]),
        np.concatenate([_cube(3)[1], [3]]),
        list(itertools.product([-1, 1], repeat=3)),
    ),
    "box4": (
        *box([0, 0, 0, 0], [1, 2, 3, 4]),
        list(itertools.product([0, 1], [0, 2], [0, 3], [0, 4])),
    ),
    # degenerate in 4-D: eight facets at each of the eight vertices
    "cross4": (
        *_cross(4),
        [tuple(s * e for e in row) for row in np.eye(4, dtype=int) for s in (1, -1)],
    ),
}


def _hints(mode, V, rng):
    Vf = floats(V)
    if mode == "all":
        return Vf
    if mode == "one":  # the walk must recover the others
        return Vf[-1:]
    if mode == "none":  # exact brute-force start
        return None
    if mode == "noisy":
        return Vf + 1e-12 * rng.standard_normal(Vf.shape)
    if mode == "wrong_first":  # junk before one good hint
        n = Vf.shape[1]
        junk = np.vstack([np.full(n, 50.0), 0.1 * np.ones(n), -7.0 * np.ones(n)])
        return np.vstack([junk, Vf[:1]])
    if mode == "interior_only":  # a feasible non-vertex point, pushed to a vertex exactly
        return Vf.mean(axis=0, keepdims=True)
    raise AssertionError(mode)


@pytest.mark.parametrize("mode", ["all", "one", "none", "noisy", "wrong_first", "interior_only"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_exact_vertices_table(case, mode):
    """The exact vertex set is found whatever the hints (all, one, none, noisy, wrong)."""
    A, b, expected = CASES[case]
    V = ex.exact_vertices(A, b, _hints(mode, expected, np.random.default_rng(0)))
    assert vset(V) == vset(expected)
    assert len(V) == len(expected)
    assert V == sorted(V)
    assert all(isinstance(x, Fraction) for v in V for x in v)


def test_exact_vertices_accepts_fraction_rows():
    """Rows given as Fractions are used as they are (a 1/3 is not rounded)."""
    A = [[F(-1), F(0)], [F(0), F(-1)], [F(1), F(1)]]
    V = ex.exact_vertices(A, [F(0), F(0), F(1, 3)], [[0.3, 0.0]])
    assert vset(V) == vset([(0, 0), (F(1, 3), 0), (0, F(1, 3))])


def test_wrong_hints_are_ignored():
    """Hints outside P, inside P, or at an infeasible crossing of rows change nothing."""
    A, b, expected = CASES["pentagon_cut"]
    # (1, 1) is where x <= 1 and y <= 1 cross, but it violates x + y <= 1.5
    for hints in ([[1.0, 1.0]], [[1.0, 1.0], [9.0, -3.0]], [[0.2, 0.3]], [[9.0, 9.0]]):
        assert vset(ex.exact_vertices(A, b, hints)) == vset(expected)


def test_exact_vertices_empty():
    """An empty polytope raises ExactEmptyError, with or without (useless) hints."""
    A, b = box([0, 0], [1, 1])
    b = b.copy()
    b[1] = -2.0  # y <= -2 and y >= 0
    for hints in (None, [[0.0, 0.0]], [[1.0, -2.0]]):
        with pytest.raises(ex.ExactEmptyError, match="empty"):
            ex.exact_vertices(A, b, hints)
    with pytest.raises(ex.ExactEmptyError, match="row 3"):
        ex.exact_vertices(
            np.vstack([box([0], [1])[0], [[0.0], [0.0]]]), [1.0, 0.0, 0.0, -1.0], None
        )


def test_exact_vertices_unbounded():
    """An unbounded set raises ExactUnboundedError: a ray from a vertex, or rank < n."""
    A, b = box([0, 0], [1, 1])
    with pytest.raises(ex.ExactUnboundedError, match="unbounded edge"):
        ex.exact_vertices(A[[0, 1, 3]], b[[0, 1, 3]], [[1.0, 1.0]])
    with pytest.raises(ex.ExactUnboundedError, match="unbounded edge"):
        ex.exact_vertices(np.array([[-1.0, 0, 0], [0, -1, 0], [0, 0, -1]]), np.zeros(3), None)
    with pytest.raises(ex.ExactUnboundedError, match="rank 1"):
        ex.exact_vertices(A[[0, 2]], b[[0, 2]], [[1.0, 1.0]])


def test_exact_vertices_flat():
    """A lower-dimensional polytope raises ExactFlatError carrying its exact vertices."""
    A, b = box([0, 0], [1, 1])
    seg = b.copy()
    seg[2] = -1.0  # x >= 1 and x <= 1: the segment x = 1
    with pytest.raises(ex.ExactFlatError, match="dimension 1 < 2") as info:
        ex.exact_vertices(A, seg, [[1.0, 1.0]])
    assert vset(info.value.vertices) == vset([(1, 0), (1, 1)])
    with pytest.raises(ex.ExactFlatError, match="dimension 0 < 2"):
        ex.exact_vertices(A, np.zeros(4), None)
    A3, b3 = box([0, 0, 0], [1, 1, 0])  # a square in the plane z = 0
    with pytest.raises(ex.ExactFlatError, match="dimension 2 < 3") as info:
        ex.exact_vertices(A3, b3, [[1.0, 1.0, 0.0]])
    assert len(info.value.vertices) == 4


def test_brute_force_fallback_is_capped():
    """With no usable hint and too many row subsets, a clear ExactCheckError is raised."""
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    A = np.c_[np.cos(t), np.sin(t)]
    with pytest.raises(ex.ExactCheckError, match="max_subsets"):
        ex.exact_vertices(A, np.ones(40), None, max_subsets=100)
    assert len(ex.exact_vertices(A, np.ones(40), None)) == 40


def _circle_polygon(k, weights, r, c, phase):
    w = np.asarray(weights[:k])
    theta = phase + np.concatenate([[0.0], np.cumsum(2 * np.pi * w / w.sum())[:-1]])
    P = np.asarray(c) + r * np.c_[np.cos(theta), np.sin(theta)]
    E = np.roll(P, -1, axis=0) - P
    A = np.c_[E[:, 1], -E[:, 0]]
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    b = np.einsum("ij,ij->i", A, P)
    return A, b, P


@given(
    k=st.integers(3, 12),
    weights=st.lists(st.floats(1.0, 1.9), min_size=12, max_size=12),
    r=st.floats(0.5, 10.0),
    c=st.tuples(st.floats(-5, 5), st.floats(-5, 5)),
    phase=st.floats(0, 2 * np.pi),
    mask=st.lists(st.booleans(), min_size=12, max_size=12),
)
def test_polygons_agree_with_qhull(k, weights, r, c, phase, mask):
    """Random polygons (rows through consecutive points of a circle): the exact vertices
    match scipy's HalfspaceIntersection within 1e-9, from any subset of hints."""
    A, b, P = _circle_polygon(k, weights, r, c, phase)
    hints = P[np.asarray(mask[:k])]
    V = floats(ex.exact_vertices(A, b, hints))
    ref = HalfspaceIntersection(np.c_[A, -b], np.asarray(c)).intersections
    assert len(V) == k
    assert close_sets(V, ref, 1e-9 * (1 + r + np.abs(c).max()))
    assert ex.points_in_halfspaces(A, b, ex.exact_vertices(A, b, hints)).ok


@given(seed=st.integers(0, 2**32 - 1), npts=st.integers(6, 24), keep=st.integers(0, 3))
def test_sphere_hulls_in_3d(seed, npts, keep):
    """Hulls of random points on a sphere: float facet planes need not meet in the hull
    points, so a float vertex may split into several exact ones — all within 1e-9 of it,
    every hull point is matched, and the walk finds them from ``keep`` hints."""
    rng = np.random.default_rng(seed)
    P = rng.standard_normal((npts, 3))
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    hull = ConvexHull(P)
    A, b = hull.equations[:, :3], -hull.equations[:, 3]
    Vx = ex.exact_vertices(A, b, P[hull.vertices[:keep]])
    assert close_sets(floats(Vx), P[hull.vertices], 1e-9)
    assert ex.points_in_halfspaces(A, b, Vx).ok
    # every exact vertex has n independent tight rows (it is a vertex, not just a point)
    for v in Vx[:5]:
        tight = [i for i in range(len(b)) if ex.halfspace_slack(A[i : i + 1], b[i : i + 1], v) == 0]
        assert np.linalg.matrix_rank(A[tight]) == 3


# -------------------------------------------------------------------- containment


def test_subset_check_from_exact_vertices():
    """P ⊆ Q iff P's exact vertices satisfy Q's rows; touching is inside."""
    A, b = box([-1, -1], [1, 1])
    V = ex.exact_vertices(A, 0.5 * b, None)
    assert ex.subset_check(V, A, b).ok
    assert ex.subset_check(V, A, 0.5 * b).worst == 0
    c = ex.subset_check(V, A, 0.25 * b)
    assert not c.ok and c.worst == F(-1, 4)
    assert ex.subset_check(floats(V), A, b).ok  # float vertices are taken as exact too


# ------------------------------------------------------------------------- algebra


def test_affine_image_is_exact():
    """M x (+ c) is computed without rounding: 0.1·3 is not 0.3 here either."""
    y = ex.affine_image([[0.1, 0.0], [1.0, 1.0]], [3.0, 0.5], c=[0.0, 0.25])
    assert y == (F(0.1) * 3, F(15, 4))
    assert y[0] != F(0.3) and y[0] == 3 * F(0.1)


def test_rollout_with_integers_is_integer_exact():
    """e[k+1] = A e[k] + B u[k] with integer data gives the integer states."""
    A = np.array([[1, 1], [0, 1]], dtype=float)
    B = np.array([[0.0], [1.0]])
    states = ex.rollout(A, B, [0.0, 0.0], [1.0, 1.0, -2.0])  # p == 1: a vector is fine
    assert states == [(0, 0), (0, 1), (1, 2), (3, 0)]
    assert ex.rollout(A, B, [1.0, 2.0], np.zeros((0, 1))) == [(1, 2)]


@given(
    seed=st.integers(0, 2**32 - 1), n=st.integers(1, 4), p=st.integers(1, 3), N=st.integers(0, 8)
)
def test_rollout_matches_float_rollout(seed, n, p, N):
    """The exact rollout agrees with the float recursion to rounding."""
    rng = np.random.default_rng(seed)
    A, B = rng.uniform(-1.2, 1.2, (n, n)), rng.uniform(-1, 1, (n, p))
    e, U = rng.uniform(-3, 3, n), rng.uniform(-1, 1, (N, p))
    exact = floats(ex.rollout(A, B, e, U))
    ref = [e]
    for u in U:
        ref.append(A @ ref[-1] + B @ u)
    ref = np.array(ref)
    assert exact.shape == (N + 1, n)
    assert np.allclose(exact, ref, rtol=1e-10, atol=1e-10 * (1 + np.abs(ref).max()))


def test_quad_form_is_exact():
    """xᵀQx exactly, including a non-symmetric Q (its symmetric part counts)."""
    assert ex.quad_form([1.0, 2.0], [[2.0, 0.5], [0.5, 1.0]]) == 8
    assert ex.quad_form([1.0, 1.0], [[0.0, 1.0], [0.0, 0.0]]) == 1
    assert ex.quad_form([0.1], [[1.0]]) == F(0.1) ** 2


def test_positive_definite_exact_in_a_case_floats_cannot_settle():
    """[[1, 1], [1, 1 + 2⁻⁵²]] has determinant 2⁻⁵² > 0: PD; [[1, 1], [1, 1]] is not."""
    Q = np.array([[1.0, 1.0], [1.0, 1.0 + 2.0**-52]])
    assert ex.is_positive_definite(Q)
    assert not ex.is_positive_definite(np.ones((2, 2)))
    assert not ex.is_positive_definite([[0.0]])
    assert ex.lambda_min_lower_bound(np.ones((2, 2))) < 0


def test_positive_definite_requires_exact_symmetry():
    """A matrix that is not exactly symmetric is refused, naming the entry."""
    with pytest.raises(DimensionError, match=r"Q\[0,1\]"):
        ex.is_positive_definite([[1.0, 0.1], [0.1 + 1e-17 + 2e-17, 1.0]])
    with pytest.raises(DimensionError, match="square"):
        ex.is_positive_definite([[1.0, 0.0]])


def _sym(seed, n, signs):
    rng = np.random.default_rng(seed)
    U, _ = np.linalg.qr(rng.standard_normal((n, n)))
    lam = np.array(signs[:n]) * rng.uniform(0.1, 10.0, n)
    Q = U @ np.diag(lam) @ U.T
    return (Q + Q.T) / 2, lam


@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 5),
    signs=st.lists(st.sampled_from([-1.0, 1.0, 1.0]), min_size=5, max_size=5),
)
def test_sylvester_agrees_with_eigenvalues(seed, n, signs):
    """Exact Sylvester's criterion agrees with numpy's eigenvalues (bounded away from 0)."""
    Q, lam = _sym(seed, n, signs)
    assert ex.is_positive_definite(Q) == bool(lam.min() > 0)
    assert ex.is_positive_definite(Q) == bool(np.linalg.eigvalsh(Q).min() > 0)


@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 5),
    signs=st.lists(st.sampled_from([-1.0, 1.0, 1.0]), min_size=5, max_size=5),
)
def test_lambda_min_lower_bound_is_certified_and_tight(seed, n, signs):
    """Q − qI is exactly positive definite, and q is within 1e-6 of λ_min."""
    Q, _ = _sym(seed, n, signs)
    q = ex.lambda_min_lower_bound(Q)
    lmin = np.linalg.eigvalsh(Q).min()
    shifted = [[F(Q[i, j]) - (q if i == j else 0) for j in range(n)] for i in range(n)]
    assert ex.is_positive_definite(np.array(shifted, dtype=object))
    assert lmin - 1e-6 * np.abs(Q).max() < q < lmin + 1e-12


# ------------------------------------------------------------------ support, margins


def test_support_exact_on_a_box():
    """max_v a·v over the box's vertices."""
    V = ex.exact_vertices(*box([-1, -2], [1, 2]), None)
    assert ex.support_exact(V, [1.0, 0.5]) == 2
    assert ex.support_exact(V, [F(1, 3), 0]) == F(1, 3)
    with pytest.raises(DimensionError):
        ex.support_exact([], [1.0, 0.0])


def test_facet_margin_of_a_box_in_a_box():
    """The squared margin is min_i (b_i − h_i)² / ‖a_i‖², exactly; redundant rows and
    unnormalised rows do not change it (it is the exact squared distance)."""
    A, b = box([-1, -2], [1, 2])
    V = ex.exact_vertices(*box([-0.5, -0.5], [0.5, 0.5]), None)
    c = ex.facet_margin_sq(A, b, V)
    assert c.ok and c.worst == F(1, 4)
    A2 = np.vstack([3 * A, [[1.0, 1.0]]])
    c2 = ex.facet_margin_sq(A2, np.concatenate([3 * b, [10.0]]), V)
    assert c2.ok and c2.worst == F(1, 4)
    # a diagonal row at distance (1.5 − 1)/√2 from the corner (0.5, 0.5)
    c3 = ex.facet_margin_sq(np.vstack([A, [[1.0, 1.0]]]), np.concatenate([b, [1.5]]), V)
    assert c3.worst == F(1, 8)


def test_facet_margin_not_interior():
    """Touching Θ's boundary gives ok False with worst 0; leaving Θ gives worst < 0."""
    A, b = box([-1, -1], [1, 1])
    touching = ex.facet_margin_sq(A, b, [[1.0, 0.0]])
    assert not touching.ok and touching.worst == 0
    outside = ex.facet_margin_sq(A, b, [[1.5, 0.0], [0.0, 0.0]])
    assert not outside.ok and outside.worst == -F(1, 4)


# --------------------------------------------------------------- certificate checks


def test_lambda_cis_check_on_a_box():
    """u = −e/2 makes the unit box 1/2-contractive for e⁺ = e + u; λ = 0.4 is refused."""
    A, b = box([-1, -1], [1, 1])
    V = ex.exact_vertices(A, b, None)
    W = -0.5 * floats(V)
    I = np.eye(2)
    c = ex.lambda_cis_check(I, I, A, b, A, b, F(1, 2), [0.0, 0.0], V, W)
    assert c.ok and c.worst == 0
    c = ex.lambda_cis_check(I, I, A, b, A, b, 0.4, [0.0, 0.0], V, W)
    assert not c.ok and c.worst < 0
    Ubad = 0.25 * b  # inputs of size 0.5 are not admissible in |u| <= 0.25
    assert not ex.lambda_cis_check(I, I, A, Ubad, A, b, F(1, 2), [0.0, 0.0], V, W).ok


def test_reach_check_rolls_out_exactly():
    """Inputs in V, states in E, last state in the target — each failure is caught."""
    A, b = box([-1, -1], [1, 1])
    I, h = np.eye(2), 0.5 * np.eye(2)
    U = [[-1.0, 0.0], [-1.0, 0.0]]
    assert ex.reach_check(I, h, [3.0, 0.0], U, A, b, A, 5 * b, A, 2 * b).ok
    assert not ex.reach_check(I, h, [3.0, 0.0], U, A, b, A, 5 * b, A, 1.9 * b).ok
    assert not ex.reach_check(I, h, [3.0, 0.0], U, A, b, A, 2.9 * b, A, 2 * b).ok
    assert not ex.reach_check(I, h, [3.0, 0.0], U, A, 0.5 * b, A, 5 * b, A, 2 * b).ok


# --------------------------------------------------------------------- internals


@given(
    rows=st.lists(
        st.lists(st.integers(-(10**12), 10**12), min_size=4, max_size=4), min_size=4, max_size=4
    ),
    rhs=st.lists(st.integers(-(10**12), 10**12), min_size=4, max_size=4),
    n=st.integers(1, 4),
)
def test_fraction_free_solve_and_det(rows, rhs, n):
    """Bareiss elimination: M x = rhs holds exactly by substitution, and det(M) = 0
    exactly when no solution is returned; det agrees with a Fraction elimination."""
    M = [r[:n] for r in rows[:n]]
    r = rhs[:n]
    sol = ex._solve(M, r)
    det = ex._det(M)
    # reference determinant by Fraction Gaussian elimination
    a = [[F(v) for v in row] for row in M]
    ref = F(1)
    for k in range(n):
        p = next((i for i in range(k, n) if a[i][k] != 0), None)
        if p is None:
            ref = F(0)
            break
        if p != k:
            a[k], a[p] = a[p], a[k]
            ref = -ref
        ref *= a[k][k]
        for i in range(k + 1, n):
            f = a[i][k] / a[k][k]
            a[i] = [x - f * y for x, y in zip(a[i], a[k])]
    assert det == ref
    if det == 0:
        assert sol is None
    else:
        num, den = sol
        assert den > 0
        assert all(sum(m * x for m, x in zip(row, num)) == bi * den for row, bi in zip(M, r))

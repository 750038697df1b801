"""Claims about the collision avoidance of Sec. III-C, checked by property-based search.

Claim 1 (soundness of the corrected linearisation). For any linearisation point p0, any
frozen neighbour q, any desired position x_d and any r_min > 0, every error e with
``g @ e <= c`` for ``halfspace(p0, q, x_d, r_min)`` puts the robot at x_d - e at distance
at least r_min from q. Reason: the norm is convex, so its linearisation at p0 (or any
subgradient when p0 = q) under-estimates it everywhere: ||x - q|| >= n^T (x - q) >= r_min.
The check allows floating-point rounding only (1e-9 relative to the magnitudes involved);
an MPC absorbs that, and its solver's feasibility tolerance, with ``margin=``.

Claim 2 (the printed form is unsound). For every configuration (any distance d >= 0
between p0 and q, detected or not) the inequality printed in Sec. III-C,
``b^T e[k_c|k] >= (r_min d - d^2) + b^T e[k_c|k-1]``, read with the paper's e = x_d - x,
admits a predicted position strictly closer than r_min to q; for d >= r_min / 2 it admits
the neighbour's own position (e = e_prev + b satisfies it iff 2 d^2 >= r_min d). The
shrunk counterexamples found by hypothesis are kept as explicit examples. With e replaced
by -e (the convention e = x - x_d) the printed form is d times the corrected one (Claim 3).

Claim 4 (detection by k-d trees is exact). ``detect`` returns exactly what a brute-force
all-pairs scan with the same strict test (math.dist < r_min) returns; the same holds for
``close_pairs`` and ``pairwise_min_distance``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from segsets.collision import (
    close_pairs,
    detect,
    halfspace,
    pairwise_min_distance,
    paper_halfspace,
)

DIM = st.integers(1, 3)
COORD = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
R_MIN = st.floats(0.05, 5.0)


def _vec(d: int) -> st.SearchStrategy[np.ndarray]:
    return hnp.arrays(float, d, elements=COORD)


@st.composite
def halfspace_cases(draw):
    """(p0, q, x_d, r_min, e): p0 sometimes equal to q, x_d independent (a moving desired)."""
    d = draw(DIM)
    q = draw(_vec(d))
    p0 = draw(st.one_of(st.just(q.copy()), _vec(d)))
    return p0, q, draw(_vec(d)), draw(R_MIN), draw(_vec(d))


@given(halfspace_cases())
def test_corrected_halfspace_is_conservative(case):
    """Every error admitted by halfspace() keeps the robot at least r_min from the neighbour."""
    p0, q, x_d, r_min, e = case
    h = halfspace(p0, q, x_d, r_min)
    g = h.row
    e = e + min(0.0, h.c - g @ e) * g  # project onto the half-space when outside
    scale = 1.0 + np.abs(x_d).max() + np.abs(q).max() + np.abs(e).max() + r_min
    assert h.slack(e) >= -1e-12 * scale
    assert math.dist(x_d - e, q) >= r_min - 1e-9 * scale


@st.composite
def printed_cases(draw):
    """(q, u, ratio, r_min, e_prev): p0 = q + ratio r_min u, ratio 0 or in [0.01, 20]."""
    d = draw(DIM)
    u = draw(hnp.arrays(float, d, elements=st.floats(-1.0, 1.0)).filter(lambda v: v @ v > 0.01))
    ratio = draw(st.one_of(st.just(0.0), st.floats(0.01, 20.0)))
    return draw(_vec(d)), u, ratio, draw(R_MIN), draw(_vec(d))


@given(printed_cases())
@example((np.zeros(2), np.array([1.0, 0.0]), 0.0, 1.0, np.zeros(2)))  # d = 0: it reads 0 >= 0
@example((np.array([0.0, 1.0]), np.array([0.0, -1.0]), 1.0, 1.0, np.array([0.0, 1.0])))
@example((np.array([0.0, 0.5]), np.array([0.0, -1.0]), 0.5, 1.0, np.zeros(2)))  # d = r_min / 2
def test_paper_printed_form_admits_a_closer_position(case):
    """The printed inequality always admits a position strictly closer than r_min.

    Witnesses strictly inside it, with n = b/d: e_prev when d = 0 (the form is 0 >= 0);
    e_prev + r_min n when 0 < d <= r_min (slack d^2 > 0, distance r_min - d); e_prev + b when
    d > r_min (slack d (2d - r_min) > 0, the neighbour's own position).
    """
    q, u, ratio, r_min, e_prev = case
    p0 = q + ratio * r_min * u / np.linalg.norm(u)
    x_d = p0 + e_prev  # a constant desired position, as in the paper
    printed = paper_halfspace(p0, q, e_prev, r_min)
    b = p0 - q
    dist = float(np.linalg.norm(b))
    if dist == 0.0:
        e = e_prev
    elif dist <= r_min:
        e = e_prev + r_min * b / dist
    else:
        e = e_prev + b
    assert printed.slack(e) >= 0.0  # admitted by the printed form
    assert math.dist(x_d - e, q) < r_min  # yet closer than r_min
    assert halfspace(p0, q, x_d, r_min).slack(e) < 0.0  # and refused by the corrected one


@given(printed_cases())
def test_printed_form_is_corrected_form_for_opposite_error_sign(case):
    """paper_halfspace with e -> -e equals d times halfspace (the convention e = x - x_d)."""
    q, u, ratio, r_min, e_prev = case
    p0 = q + max(ratio, 0.01) * r_min * u / np.linalg.norm(u)
    dist = float(np.linalg.norm(p0 - q))
    ours = halfspace(p0, q, p0 + e_prev, r_min)
    printed = paper_halfspace(p0, q, -e_prev, r_min)
    scale = 1.0 + dist * (np.abs(e_prev).max() + dist + r_min)
    np.testing.assert_allclose(-printed.row, dist * ours.row, atol=1e-12 * scale)
    assert printed.c == pytest.approx(dist * ours.c, abs=1e-9 * scale)


# --------------------------------------------------------------------------- detection


def _brute_force(paths: np.ndarray, r_min: float) -> list[tuple]:
    """All pairs at every step, the same strict test math.dist < r_min, first step >= 1."""
    n, horizon, _ = paths.shape
    out = []
    for i in range(n):
        for step in range(1, horizon):
            hits = [
                (i, j, step, math.dist(paths[i, step], paths[j, step]))
                for j in range(n)
                if j != i and math.dist(paths[i, step], paths[j, step]) < r_min
            ]
            if hits:
                out.extend(hits)
                break
    return out


@st.composite
def configurations(draw):
    """(paths, r_min): float or small-integer coordinates (integers hit d = r_min exactly)."""
    n = draw(st.integers(0, 12))
    horizon = draw(st.integers(2, 5))
    d = draw(DIM)
    integer = draw(st.booleans())
    elements = st.integers(-3, 3).map(float) if integer else st.floats(-3.0, 3.0)
    paths = draw(hnp.arrays(float, (n, horizon, d), elements=elements))
    r_min = draw(st.integers(1, 3).map(float) if integer else st.floats(0.1, 3.0))
    return paths, r_min


def _as_tuples(hits) -> list[tuple]:
    return [(h.robot, h.neighbour, h.step, h.distance) for h in hits]


@given(configurations())
def test_detect_equals_brute_force(config):
    """detect() (one k-d tree per step) equals the all-pairs scan, pair by pair and step by step."""
    paths, r_min = config
    hits = detect(paths, r_min)
    assert _as_tuples(hits) == _brute_force(paths, r_min)
    for h in hits:
        assert h.position == tuple(paths[h.robot, h.step])
        assert h.neighbour_position == tuple(paths[h.neighbour, h.step])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_detect_equals_brute_force_for_250_robots(seed: int):
    """At scale (250 robots, N = 5, density giving many conflicts) detect() is still exact."""
    rng = np.random.default_rng(seed)
    paths = rng.uniform(0.0, 40.0, size=(250, 1, 2)) + np.cumsum(
        rng.normal(scale=0.5, size=(250, 6, 2)), axis=1
    )
    assert _as_tuples(detect(paths, 1.0)) == _brute_force(paths, 1.0)


@given(configurations())
def test_close_pairs_and_min_distance_equal_brute_force(config):
    """close_pairs() and pairwise_min_distance() equal all-pairs scans at every step."""
    paths, r = config
    for pts in paths.transpose(1, 0, 2):
        pairs = [
            (a, b)
            for a, b in itertools.combinations(range(len(pts)), 2)
            if math.dist(pts[a], pts[b]) < r
        ]
        assert [tuple(p) for p in close_pairs(pts, r).tolist()] == pairs
        brute = min(
            (math.dist(pts[a], pts[b]) for a, b in itertools.combinations(range(len(pts)), 2)),
            default=math.inf,
        )
        assert pairwise_min_distance(pts) == brute

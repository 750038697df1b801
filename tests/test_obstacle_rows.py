"""``safe_rows`` builds all of an obstacle's rows at once; each is still the per-row rule.

The rule (``segsets.avoidance`` module docstring, step 4), for the row at prediction step
``j`` with reference point ``p`` (the committed point, or the shifted whole plan beyond
N_c): the normal points from the obstacle's closest point to ``p`` (reversed when ``p`` is
inside; ``(1, 0)`` when it is on the boundary), turned by ``turn`` for a turning robot, and
the row reads ``n · e[step] <= n · xd[step] − h_O(n) − clearance``. Here each row is
recomputed one at a time from the obstacle's public ``closest_point``, ``distance`` and
``support`` and compared with the batch.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import event, example, given
from hypothesis import strategies as st

from segsets.avoidance import Obstacle, safe_rows
from segsets.tolerance import SAFETY_MARGIN

_COVERAGE = {"examples": 0, "inside": 0, "boundary": 0}


def _per_row(P, i, xd, ob, *, k, turn, spin, commit, ahead):
    """The obstacle's rows of robot ``i`` one at a time (the loop the batch replaced)."""
    N = P.shape[1] - 1
    M = N if commit is None else max(1, min(commit, N))
    js = list(range(1, N + 1)) + (list(range(M + 1, N + 1)) if ob.moving else [])
    at = list(range(1, N + 1)) + [M] * (len(js) - N)
    cl = ob.clearance * (1.0 + SAFETY_MARGIN) + SAFETY_MARGIN
    rot = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    g, c, m, kinds = [], [], [], []
    for row, (j, jc) in enumerate(zip(js, at)):
        p = P[i, j]
        ref = ahead[i, j] if ahead is not None and j > M and row < N else p
        q = ob.closest_point(ref, k + j)
        v = ref - q
        nv = float(np.hypot(*v))
        inside = ob.distance(ref, k + j) <= 0.0
        kinds.append("boundary" if nv <= 0 else "inside" if inside else "outside")
        if nv <= 0:
            v, nv = np.array([1.0, 0.0]), 1.0
        nn = v / nv * (-1.0 if inside else 1.0)
        if spin:
            nn = rot @ nn
        h = ob.support(nn, k + j)
        g.append(nn)
        c.append(float(nn @ xd[jc]) - h - cl)
        m.append(float(nn @ p) - h - cl)
    return np.array(g), np.array(at), np.array(c), np.array(m), kinds


_SQUARE = [[-0.5, -0.5], [0.5, -0.5], [0.6, 0.4], [-0.4, 0.5]]


@st.composite
def _case(draw):
    N = draw(st.integers(1, 6))
    n = draw(st.integers(1, 3))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    shape = draw(st.sampled_from(["disc", "polygon"]))
    moving = draw(st.booleans())
    wp = [[0.0, 0.0, 0.0], [6.0, 1.5, -1.0]] if moving else None
    if shape == "disc":
        ob = Obstacle.disc([0.0, 0.0], 0.5, clearance=0.2, waypoints=wp)
    else:
        ob = Obstacle.polygon(_SQUARE, clearance=0.2, waypoints=wp)
    k = draw(st.integers(0, 4))
    # points around the obstacle at its row times: outside, inside and exactly on it
    P = rng.uniform(-1.6, 1.6, (n, N + 1, 2)) + ob.reference(k + np.arange(N + 1))[None]
    where = draw(st.sampled_from(["random", "reference", "vertex"]))
    j = draw(st.integers(1, N))
    if where == "reference":  # a disc's centre (the normal is (1, 0) then)
        P[0, j] = ob.reference(k + j)
    elif where == "vertex":  # exactly on the boundary (0.5 · 0.5 / 0.5 is 0.5): distance 0
        P[0, j] = ob.reference(k + j) + (ob.vertices[0] if shape == "polygon" else [0.5, 0.0])
    ahead = rng.uniform(-1.6, 1.6, P.shape) if draw(st.booleans()) else None
    commit = draw(st.one_of(st.none(), st.integers(1, N)))
    turn = draw(st.sampled_from([0.0, 0.4]))
    turning = np.array([draw(st.booleans()) for _ in range(n)])
    xd = rng.normal(size=(N + 1, 2))
    return P, xd, ob, k, turn, turning, commit, ahead


@given(_case())
@example(
    (
        np.zeros((1, 3, 2)),
        np.zeros((3, 2)),
        Obstacle.disc([0.0, 0.0], 0.5, clearance=0.1),
        0,
        0.4,
        np.array([True]),
        None,
        None,
    )
)  # every point at the centre of a disc, turned
def test_batch_rows_are_the_per_row_rule(case):
    P, xd, ob, k, turn, turning, commit, ahead = case
    rows = safe_rows(
        P, 0, xd, 0.4, (ob,), k=k, turning=turning, turn=turn, pairs=False,
        commit=commit, ahead=ahead,
    )  # fmt: skip
    spin = bool(turn and turning[0])
    g, at, c, m, kinds = _per_row(
        P, 0, xd, ob, k=k, turn=turn, spin=spin, commit=commit, ahead=ahead
    )
    _COVERAGE["examples"] += 1
    for kind in set(kinds) - {"outside"}:
        _COVERAGE[kind] += 1
        event(f"a row from a point {kind} the obstacle")
    assert rows.step.tolist() == at.tolist()
    assert rows.other.tolist() == [-1] * len(at)
    np.testing.assert_allclose(rows.g, g, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows.c, c, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows.margin, m, rtol=0, atol=1e-12)


def test_batch_rows_property_reached_its_premise():
    """Rows from points inside and on the boundary occurred in at least 10 % of examples."""
    if _COVERAGE["examples"] == 0:
        test_batch_rows_are_the_per_row_rule()
    n = _COVERAGE["examples"]
    assert _COVERAGE["inside"] >= 0.1 * n, _COVERAGE
    assert _COVERAGE["boundary"] >= 0.1 * n, _COVERAGE

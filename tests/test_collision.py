"""Unit tests of segsets.collision: detection, the corrected half-space, stacking, slots."""

from __future__ import annotations

import math

import numpy as np
import pytest

from segsets.collision import (
    CollisionSlots,
    Detection,
    close_pairs,
    constraint,
    detect,
    halfspace,
    pairwise_min_distance,
    paper_halfspace,
    predicted_positions,
    stacked,
    to_slots,
)
from segsets.errors import DimensionError, ParameterError, SegsetsError


def _prediction(A: np.ndarray, B: np.ndarray, N: int) -> tuple[np.ndarray, np.ndarray]:
    """Upsilon (N d x d) and Psi (N d x N d) of E = Upsilon e0 + Psi U for e+ = A e + B u."""
    d = A.shape[0]
    Y = np.vstack([np.linalg.matrix_power(A, j) for j in range(1, N + 1)])
    P = np.zeros((N * d, N * d))
    for r in range(N):
        for s in range(r + 1):
            P[r * d : (r + 1) * d, s * d : (s + 1) * d] = np.linalg.matrix_power(A, r - s) @ B
    return Y, P


def _head_on() -> np.ndarray:
    """Two robots on the x-axis closing at 0.5 per step; apart 2.0, 1.0, 0.0 at rows 1..3."""
    x = np.array([-1.5, -1.0, -0.5, 0.0])
    z = np.zeros(4)
    return np.stack([np.column_stack([x, z]), np.column_stack([-x, z])])


# --------------------------------------------------------------------------- positions


def test_predicted_positions_constant_desired():
    """x[j] = x_d - e[j] with a constant desired position broadcast over the horizon."""
    E = np.array([[0.0, 0.0], [1.0, -1.0], [2.0, 0.5]])
    np.testing.assert_array_equal(predicted_positions([1.0, 2.0], E), [[1, 2], [0, 3], [-1, 1.5]])


def test_predicted_positions_moving_desired():
    """A desired trajectory (a follower's moving leader) is subtracted row by row."""
    xd = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    E = np.array([[0.0, 1.0], [0.0, 1.0], [1.0, 1.0]])
    np.testing.assert_array_equal(predicted_positions(xd, E), [[0, -1], [1, -1], [1, -1]])


# --------------------------------------------------------------------------- detection


def test_head_on_detection():
    """Head-on pair: both robots detect each other at the first step with distance < r_min."""
    hits = detect(_head_on(), 1.5)
    assert [(h.robot, h.neighbour, h.step) for h in hits] == [(0, 1, 2), (1, 0, 2)]
    assert hits[0].distance == pytest.approx(1.0)
    np.testing.assert_array_equal(hits[0].b, [-1.0, 0.0])
    np.testing.assert_array_equal(hits[1].b, [1.0, 0.0])
    assert hits[0].position == (-0.5, 0.0) and hits[0].neighbour_position == (0.5, 0.0)


def test_head_on_constraint_moves_robots_apart():
    """The corrected half-space of the head-on pair pushes each robot away from the other.

    Robot 0 (x_d = 0, e_prev = 0.5 e_1 at step 2, neighbour frozen at (0.5, 0)) gets
    n = -e_1 and c = n @ (x_d - q) - r_min = 0.5 - 1.5 = -1: -e_x <= -1, i.e. its
    position x_d - e has x <= -1, at distance >= 1.5 from the neighbour.
    """
    h0, h1 = (constraint(h, [0.0, 0.0], 1.5) for h in detect(_head_on(), 1.5))
    assert h0.step == 2
    assert h0.halfspace.g == pytest.approx((-1.0, 0.0)) and h0.halfspace.c == pytest.approx(-1.0)
    assert h1.halfspace.g == pytest.approx((1.0, 0.0)) and h1.halfspace.c == pytest.approx(-1.0)
    e_prev = np.array([0.5, 0.0])
    assert h0.halfspace.slack(e_prev) < 0  # the old prediction is excluded
    boundary = np.array([1.0, 3.0])  # g @ e = c exactly
    assert h0.halfspace.slack(boundary) == pytest.approx(0.0)
    assert math.dist([0.0, 0.0] - boundary, [0.5, 0.0]) >= 1.5


def test_three_robots():
    """Robot 1 between 0 and 2 reports both neighbours; 0 and 2 (2.0 apart) report only robot 1."""
    row1 = [[-1.0, 0.0], [0.0, 0.0], [1.0, 0.0]]
    far = [[-9.0, 0.0], [0.0, 5.0], [9.0, 0.0]]
    paths = np.stack([far, row1], axis=1)
    hits = detect(paths, 1.2)
    assert [(h.robot, h.neighbour, h.step) for h in hits] == [
        (0, 1, 1),
        (1, 0, 1),
        (1, 2, 1),
        (2, 1, 1),
    ]


def test_no_detection_when_apart():
    """Robots whose predicted positions stay at least r_min apart produce no detection."""
    paths = _head_on() + np.array([[[0.0, 0.0]], [[0.0, 3.0]]])
    assert detect(paths, 2.9) == []


def test_exactly_r_min_is_not_a_detection():
    """Activation is strict, d_ij < r_min: a pair exactly r_min apart (3-4-5) is not flagged."""
    paths = np.array([[[0.0, 0.0], [0.0, 0.0]], [[9.0, 9.0], [3.0, 4.0]]])
    assert detect(paths, 5.0) == []
    assert len(detect(paths, np.nextafter(5.0, 6.0))) == 2


def test_first_step_rule():
    """k_c,i is the first step >= 1 with a conflict; later conflicts and row 0 are ignored."""
    paths = np.array(
        [
            [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]],  # robot 0 stays
            [[0.1, 0.0], [5.0, 0.0], [5.0, 0.0], [0.5, 0.0]],  # close at row 0 and at step 3
            [[9.0, 0.0], [9.0, 0.0], [0.0, 0.5], [9.0, 0.0]],  # close at step 2
        ]
    )
    hits = detect(paths, 1.0)
    assert [(h.robot, h.neighbour, h.step) for h in hits] == [(0, 2, 2), (1, 0, 3), (2, 0, 2)]


def test_detect_scales_to_many_robots():
    """300 robots on a spread grid with a few planted conflicts: exactly those are found."""
    g = np.arange(20) * 3.0
    base = np.array([[x, y] for x in g for y in g[:15]])
    paths = np.repeat(base[:, None, :], 6, axis=1)
    paths[7, 4] = paths[8, 4] + [0.0, 0.2]
    hits = detect(paths, 1.0)
    assert [(h.robot, h.neighbour, h.step) for h in hits] == [(7, 8, 4), (8, 7, 4)]


# --------------------------------------------------------------------------- half-spaces


def test_paper_printed_form_admits_a_collision():
    """The printed Sec. III-C inequality admits a position on top of the neighbour.

    Counterexample (r_min = 1, x_d,i = (0, 0), e_i[k_c|k-1] = 0, neighbour frozen at
    q = (0, 0.5)): b = (0, -0.5), d = 0.5, and the printed
    b^T e >= (r_min d - d^2) + b^T e_prev reads -0.5 e_y >= 0.25, satisfied by
    e = (0, -0.5), whose position x_d - e = (0, 0.5) = q: distance 0 < r_min.

    Corrected statement (e = x_d - x): b^T e_i[k_c|k] <= b^T e_i[k_c|k-1] - (r_min d - d^2),
    i.e. with n = b/d, n^T e <= n^T (x_d,i - q) - r_min, here -e_y <= -0.5 (position y <= -0.5);
    it excludes this e and every point closer than r_min.
    """
    p0, q, xd, e = np.zeros(2), np.array([0.0, 0.5]), np.zeros(2), np.array([0.0, -0.5])
    printed = paper_halfspace(p0, q, np.zeros(2), 1.0)
    assert printed.slack(e) >= 0.0
    assert math.dist(xd - e, q) == 0.0
    corrected = halfspace(p0, q, xd, 1.0)
    assert corrected.slack(e) < 0.0
    assert corrected.g == pytest.approx((0.0, -1.0)) and corrected.c == pytest.approx(-0.5)


def test_paper_printed_form_is_right_for_the_opposite_error_sign():
    """The printed inequality with e -> -e (the convention e = x - x_d) is d times ours."""
    p0, q, e_prev = np.array([0.3, -0.2]), np.array([-0.1, 0.4]), np.array([0.7, 0.1])
    ours = halfspace(p0, q, p0 + e_prev, 1.0)
    printed = paper_halfspace(p0, q, -e_prev, 1.0)  # in the e = x - x_d convention
    dist = math.dist(p0, q)
    np.testing.assert_allclose(-np.asarray(printed.g), dist * ours.row)  # e -> -e flips g
    assert printed.c == pytest.approx(dist * ours.c)


def test_constant_desired_matches_paper_right_hand_side():
    """Constant x_d: c = n^T e_prev + d - r_min (the paper's RHS over d, sign fixed)."""
    p0, q, e_prev = np.array([1.0, 2.0]), np.array([1.3, 2.4]), np.array([-0.2, 0.6])
    h = halfspace(p0, q, p0 + e_prev, 1.0)
    n = (p0 - q) / 0.5
    assert h.c == pytest.approx(n @ e_prev + 0.5 - 1.0)
    assert np.linalg.norm(h.row) == pytest.approx(1.0)


def test_moving_desired_uses_the_constrained_step():
    """With a moving x_d, the desired position at the constrained time k + k_c must be used.

    Robot 0's desired position moves by +1 in x per step; its old prediction e = 0 puts it
    at (0, 0) at step 1 of the old prediction, next to a neighbour frozen at (0.5, 0). The
    new error e[1|k] is at time k+1, where x_d = (1, 0): taking x_d from the old alignment
    (time k, x_d = (0, 0)) gives a half-space whose boundary point is only 0.0 from q.
    """
    paths = np.array([[[-1.0, 0.0], [0.0, 0.0]], [[0.5, 0.0], [0.5, 0.0]]])
    hit = detect(paths, 1.0)[0]
    new_desired = np.array([[1.0, 0.0], [1.0, 0.0]])  # x_d,0[j|k], time k + j
    right = constraint(hit, new_desired, 1.0).halfspace
    wrong = halfspace(hit.position, hit.neighbour_position, [0.0, 0.0], 1.0)
    e_right, e_wrong = right.c * right.row, wrong.c * wrong.row  # boundary points nearest 0
    assert math.dist(new_desired[1] - e_right, hit.neighbour_position) == pytest.approx(1.0)
    assert math.dist(new_desired[1] - e_wrong, hit.neighbour_position) == pytest.approx(0.0)


def test_coincident_positions_push_the_pair_apart():
    """d_ij = 0: the tie direction is +e_1 for the lower index, -e_1 for the higher, still safe."""
    paths = np.zeros((2, 2, 2))
    h0, h1 = (constraint(h, [0.0, 0.0], 1.0).halfspace for h in detect(paths, 1.0))
    assert h0.g == (1.0, 0.0) and h1.g == (-1.0, 0.0)
    assert h0.c == -1.0 and h1.c == -1.0
    assert paper_halfspace(np.zeros(2), np.zeros(2), np.zeros(2), 1.0).c == 0.0  # 0 >= 0


def test_margin_adds_clearance():
    """margin shifts c down by exactly margin (the constraint then keeps r_min + margin)."""
    args = ([0.0, 0.0], [0.3, 0.4], [0.0, 0.0], 1.0)
    assert halfspace(*args, margin=0.25).c == pytest.approx(halfspace(*args).c - 0.25)


def test_one_dimensional_positions():
    """d = 1 works: robots on a line, the constraint keeps them r_min apart along it."""
    paths = np.array([[[0.0], [0.0]], [[3.0], [0.4]]])
    (h0, h1) = (constraint(h, [0.0], 1.0).halfspace for h in detect(paths, 1.0))
    assert h0.g == (-1.0,) and h0.c == pytest.approx(-0.6)
    assert h1.g == (1.0,) and h1.c == pytest.approx(-1.0)


# --------------------------------------------------------------------------- stacked form


def _a_constraint(step: int):
    det = Detection(0, 1, step, 0.5, (0.0, 0.0), (0.3, 0.4))
    return constraint(det, [0.2, -0.1], 1.0)


@pytest.mark.parametrize("step", [1, 2, 4])
def test_stacked_row_is_the_same_constraint(step: int):
    """A_coll U - b_coll = g @ e[k_c|k] - c for E = Upsilon e0 + Psi U, at any U."""
    rng = np.random.default_rng(step)
    A = np.array([[1.0, 0.1], [0.0, 0.9]])
    Y, P = _prediction(A, 0.5 * np.eye(2), 4)
    item = _a_constraint(step)
    e0 = rng.normal(size=2)
    row = stacked(item, Y, P, e0)
    assert row.A.shape == (1, 8) and row.b.shape == (1,)
    for _ in range(5):
        U = rng.normal(size=8)
        E = (Y @ e0 + P @ U).reshape(4, 2)
        lhs = row.A @ U - row.b
        np.testing.assert_allclose(lhs, [item.halfspace.row @ E[step - 1] - item.halfspace.c])


def test_stacked_rejects_step_beyond_horizon():
    """A constraint at k_c = 3 cannot be stacked into a horizon N = 2."""
    Y, P = _prediction(np.eye(2), np.eye(2), 2)
    with pytest.raises(DimensionError, match=r"step.*N = 2.*3"):
        stacked(_a_constraint(3), Y, P, np.zeros(2))


# --------------------------------------------------------------------------- slots


def _constraints_at(distances: list[float], steps: list[int]) -> list:
    out = []
    for j, (dist, step) in enumerate(zip(distances, steps), start=1):
        det = Detection(0, j, step, dist, (0.0, 0.0), (dist, 0.0))
        out.append(constraint(det, [0.0, 0.0], 1.0))
    return out


def test_slots_padding():
    """Fewer constraints than slots: the rest are inactive 0 <= 1 rows."""
    slots = to_slots(_constraints_at([0.5], [2]), 3, 4, 2)
    assert slots.G.shape == (3, 4, 2) and slots.c.shape == (3,)
    np.testing.assert_array_equal(slots.G[0, 1], [-1.0, 0.0])
    assert not slots.G[0, [0, 2, 3]].any() and not slots.G[1:].any()
    np.testing.assert_array_equal(slots.c, [-0.5, 1.0, 1.0])
    assert slots.n_active == 1 and slots.dropped == 0
    assert not slots.G.flags.writeable and not slots.c.flags.writeable


def test_slots_truncation_keeps_the_nearest():
    """More constraints than slots: the S nearest are kept, nearest first, the rest counted."""
    slots = to_slots(_constraints_at([0.9, 0.2, 0.6, 0.4], [1, 2, 3, 1]), 2, 3, 2)
    assert [it.detection.distance for it in slots.kept] == [0.2, 0.4]
    assert slots.dropped == 2
    np.testing.assert_array_equal(slots.G[0, 1], [-1.0, 0.0])  # distance 0.2 at step 2
    np.testing.assert_array_equal(slots.G[1, 0], [-1.0, 0.0])  # distance 0.4 at step 1


def test_slots_zero_slots_and_empty():
    """S = 0 drops everything; no constraints fills every slot with 0 <= 1."""
    assert to_slots(_constraints_at([0.5], [1]), 0, 2, 2).dropped == 1
    empty = to_slots([], 2, 2, 2)
    assert empty.n_active == 0 and not empty.G.any() and (empty.c == 1.0).all()


def test_slots_stacked_matches_each_constraint():
    """CollisionSlots.stacked rows equal stacked() of each kept constraint; empty rows 0 <= 1."""
    Y, P = _prediction(np.array([[1.0, 0.2], [0.0, 1.0]]), np.eye(2), 3)
    items = _constraints_at([0.3, 0.7], [3, 1])
    e0 = np.array([0.4, -0.3])
    rows = to_slots(items, 3, 3, 2).stacked(Y, P, e0)
    assert rows.A.shape == (3, 6) and rows.b.shape == (3,)
    for s, it in enumerate(items):
        one = stacked(it, Y, P, e0)
        np.testing.assert_allclose(rows.A[s], one.A[0])
        np.testing.assert_allclose(rows.b[s], one.b[0])
    assert not rows.A[2].any() and rows.b[2] == 1.0


def test_slots_reject_mixed_robots_and_bad_steps():
    """to_slots refuses another robot's constraints, steps beyond N, rows of another dimension."""
    mine = _constraints_at([0.5], [1])
    theirs = constraint(Detection(3, 0, 1, 0.5, (0.0, 0.0), (0.5, 0.0)), [0.0, 0.0], 1.0)
    with pytest.raises(ParameterError, match="one robot"):
        to_slots([*mine, theirs], 2, 2, 2)
    with pytest.raises(DimensionError, match=r"step <= N = 1, got 2"):
        to_slots(_constraints_at([0.5], [2]), 2, 1, 2)
    with pytest.raises(DimensionError, match="d = 3, got 2"):
        to_slots(mine, 2, 2, 3)
    with pytest.raises(ParameterError, match=r"S: expected an integer >= 0, got -1"):
        to_slots(mine, -1, 2, 2)


def test_collision_slots_is_frozen():
    """CollisionSlots cannot be rebound."""
    slots = to_slots([], 1, 1, 2)
    assert isinstance(slots, CollisionSlots)
    with pytest.raises(AttributeError):
        slots.dropped = 3  # type: ignore[misc]


# --------------------------------------------------------------------------- metrics


def test_close_pairs_and_min_distance():
    """close_pairs is strict and ordered; pairwise_min_distance is the smallest gap."""
    pts = np.array([[0.0, 0.0], [3.0, 4.0], [0.0, 1.0], [3.0, 4.5]])
    np.testing.assert_array_equal(close_pairs(pts, 1.0), [[1, 3]])
    np.testing.assert_array_equal(close_pairs(pts, 1.1), [[0, 2], [1, 3]])
    assert pairwise_min_distance(pts) == 0.5
    assert pairwise_min_distance(pts[:1]) == math.inf
    assert close_pairs(pts[:1], 1.0).shape == (0, 2)


# --------------------------------------------------------------------------- bad input


BAD = [
    (
        lambda: detect(np.zeros((2, 3)), 1.0),
        DimensionError,
        r"paths: expected .* got shape \(2, 3\)",
    ),
    (lambda: detect(np.zeros((2, 1, 2)), 1.0), DimensionError, r"paths: .*N >= 1.*\(2, 1, 2\)"),
    (lambda: detect(np.zeros((2, 3, 0)), 1.0), DimensionError, r"paths: .*d >= 1.*\(2, 3, 0\)"),
    (lambda: detect(np.full((2, 3, 2), np.nan), 1.0), DimensionError, "paths: expected finite"),
    (
        lambda: detect(np.zeros((2, 3, 2)), 0.0),
        ParameterError,
        "r_min: expected a positive .* got 0.0",
    ),
    (lambda: detect(np.zeros((2, 3, 2)), -1.0), ParameterError, "r_min: .* got -1.0"),
    (lambda: detect(np.zeros((2, 3, 2)), np.nan), DimensionError, "r_min: .* got nan"),
    (lambda: predicted_positions([0.0, 0.0], np.zeros(3)), DimensionError, r"E_pred: .* \(3,\)"),
    (
        lambda: predicted_positions(np.zeros((2, 2)), np.zeros((3, 2))),
        DimensionError,
        r"x_d: expected shape \(2,\) or \(3, 2\).* got \(2, 2\)",
    ),
    (
        lambda: halfspace([0.0, 0.0], [1.0], [0.0, 0.0], 1.0),
        DimensionError,
        r"neighbour_position: expected shape \(2,\).* got \(1,\)",
    ),
    (
        lambda: halfspace([0.0, 0.0], [0.0, 0.0], [0.0, 0.0], 1.0, tie_normal=[0.0, 0.0]),
        DimensionError,
        "tie_normal: expected a non-zero",
    ),
    (
        lambda: halfspace([0.0, 0.0], [1.0, 0.0], [0.0, np.inf], 1.0),
        DimensionError,
        "desired: expected finite",
    ),
    (
        lambda: halfspace([0.0, 0.0], [1.0, 0.0], [0.0, 0.0], 1.0, margin=-0.1),
        ParameterError,
        "margin: expected a non-negative",
    ),
    (
        lambda: constraint(Detection(0, 1, 3, 0.5, (0.0, 0.0), (0.5, 0.0)), np.zeros((3, 2)), 1.0),
        DimensionError,
        r"desired: .*N >= 3, got \(3, 2\)",
    ),
    (lambda: close_pairs(np.zeros(4), 1.0), DimensionError, r"positions: .* got shape \(4,\)"),
    (lambda: close_pairs(np.zeros((3, 2)), -2.0), ParameterError, "r: expected a positive"),
    (lambda: pairwise_min_distance([[0.0, np.nan]]), DimensionError, "positions: expected finite"),
    (
        lambda: stacked(_a_constraint(1), np.zeros((4, 2)), np.zeros((4, 3)), np.zeros(2)),
        DimensionError,
        r"Psi: expected shape \(4, 4\), got \(4, 3\)",
    ),
    (
        lambda: to_slots([], 1, 2, 2).stacked(np.zeros((6, 2)), np.zeros((6, 6)), np.zeros(2)),
        DimensionError,
        r"Upsilon: expected shape \(4, 2\), got \(6, 2\)",
    ),
]


@pytest.mark.parametrize(("call", "error", "message"), BAD)
def test_bad_input_is_refused_with_a_message(call, error, message):
    """Every bad argument raises the documented SegsetsError subclass (a ValueError too),
    naming it and both shapes."""
    with pytest.raises(error, match=message) as info:
        call()
    assert type(info.value) is error and isinstance(info.value, SegsetsError)

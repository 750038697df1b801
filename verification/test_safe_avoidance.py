"""The safe avoidance scheme (segsets.avoidance): what it guarantees, proved and then checked.

Claim (stated in :mod:`segsets.avoidance`). Under nominal dynamics (no noise, no relocation),
for the single-integrator position model, with convex obstacles of known motion and a
start at which every pair is >= r_min apart and every robot >= its clearance from every
obstacle: at every sampled step every pair is >= r_min apart and every robot keeps its
clearance from every static obstacle (and from moving ones while it plans).

Two ways of sharing a pair's margin are offered (``[avoidance] planning``).

*Sequential* (the default). The robots plan in turn at each step; robot i keeps the whole r
from every other robot's *latest* trajectory L_l (its new plan if it has planned at this
step, else its committed one), on the line through L_l(j) normal to P_i(j) − L_l(j).

S1. *A row keeps the whole margin.* A plan keeping the row has nᵀ(x_i − L_l) >= r, so
    ‖x_i − L_l‖ >= r (``test_sequential_rows_keep_the_whole_margin``).
S2. *The committed trajectory keeps its rows* when it is >= r from every latest trajectory:
    its slack is ‖P_i − L_l‖ cos θ − r >= 0 for the turn θ allowed
    (``test_sequential_committed_keeps_its_rows``).
S3. *Invariant.* Before each robot plans, the latest trajectories are pairwise >= r apart
    at every prediction step: at the start of a step they are the committed ones; a robot
    replaces its own by a plan that keeps its rows (S1) or keeps its committed one. So S2
    applies to every robot in turn, and at the end of the step every pair of new plans is
    separated (``test_sequential_step_keeps_the_latest_trajectories_apart``, which plays
    whole steps). The new committed trajectories are those plans, shifted and held.

*Simultaneous* (the split rule, for robots that cannot plan in turn):

1. *Shared lines.* Robots i and l build their row at prediction step j from the same two
   committed points, so the same line: if both keep their rows, nᵀ(x_i − x_l) >= r, so
   ‖x_i − x_l‖ >= r — whatever both decide at the same step (``test_rows_of_a_pair_...``).
2. *Committed trajectories keep the rows.* A row's committed slack is (‖d‖ − r)/2 >= 0
   when the committed points are >= r apart, so a robot that falls back onto its committed
   trajectory keeps every row it was given (``test_committed_trajectories_keep_...``).
3. *Induction.* Each robot follows a plan that keeps its rows (the plan is checked against
   every row that can bind; the rest are pruned exactly by the reach bound) or its
   committed trajectory; by 1 and 2 every pair of the new step is separated, and the new
   committed trajectories are the plans (or the committed ones), so the hypothesis holds
   at k + 1. At k = 0 the committed trajectories are the start, held, separated by
   assumption.
4. *Obstacles.* A row n·x >= h_O(n) + c bounds dist(x, O) >= c for convex O, for any unit n.

*The right-hand rule* (``bias``, :data:`segsets.sim.PASS_RIGHT`). Every pair's line is
turned counter-clockwise by the bias, limited like the deadlock turn (so the committed
trajectories keep their rows, S2 and step 2). Both robots of a pair turn their own normals
by the same angle, which turns one line (step 1), and S1 holds for any unit normal. The
proof-step tests above run with it.

*Commitment horizon* (``[avoidance] commit = N_c``, default 4). A plan commits its robot only
to its first N_c steps, then to holding still (``commitment``); committed trajectories are
the commitments shifted by one (held from N_c − 1 on), and rows constrain j = 1 … N_c.

C1. Every latest trajectory is held from N_c on, so two of them are as far apart at every
    j > N_c as at N_c, which the rows at N_c bound: S3 holds at every j = 1 … N with rows
    only up to N_c (``test_sequential_step_keeps_the_latest_trajectories_apart`` with
    ``commit``), and the closed-loop property runs with N_c < N and N_c = N.

*The roundabout* (``[avoidance] roundabout``; by default ``"crowded"``: open only where
many robots' ways meet). It changes only the point a
robot's MPC aims at (:func:`segsets.avoidance.roundabout_point`), never a row or a
fallback, so nothing above depends on it; the closed-loop property runs with it on and off,
and checks that it routed robots in a stated share of the examples.

*Detached followers* (:data:`segsets.sim.FOLLOWER_FAR`, session 12). A follower far from its
slot aims at its final slot instead of its leader: again only the point its MPC aims at. The
closed-loop property runs formations of leaders and of leader–follower pairs, and checks
that followers were detached in a stated share of the examples.

*Giving way* (:data:`segsets.sim.GIVE_WAY`, session 13). A robot parked on its target steps
off the straight way of a robot passing it (:func:`segsets.avoidance.give_way_points`): once
more only the point its MPC aims at. The closed-loop property runs formations with robots
parked across the others' way, and checks that a parked robot gave way in a stated share of
the examples.

Between samples (straight segments, steps of length <= δ) a pair keeps
sqrt(r² − δ²) (``test_between_samples_chord_bound``).

The closed-loop check is a property test over dense random formations (rings swapping
sides, head-on pairs, crossings, a moving obstacle through the middle): the exact post-run
certificate (:func:`segsets.avoidance.certify_safety`, Fractions from the logged floats)
must pass for "safe" on every example; the paper's scheme fails it on a kept example.
"""

from __future__ import annotations

import math
from unittest import mock

import numpy as np
import pytest
from hypothesis import event, example, given
from hypothesis import strategies as st

import segsets.sim as sim
from segsets.avoidance import (
    Obstacle,
    between_samples,
    certify_safety,
    commitment,
    committed,
    roundabout_point,
    safe_rows,
)
from segsets.formation import FormationError, parse_formation
from segsets.metrics import evaluate
from segsets.sim import Perturbation, simulate

R_MIN = 0.4


# ------------------------------------------------------------------------ proof steps


@st.composite
def _two_committed(draw):
    """Two committed trajectories >= r apart at every step, with their desired positions."""
    N = draw(st.integers(2, 6))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    P = np.zeros((2, N + 1, 2))
    P[0] = np.cumsum(rng.normal(0, 0.3, (N + 1, 2)), axis=0)
    for j in range(N + 1):
        a = rng.uniform(0, 2 * math.pi)
        P[1, j] = P[0, j] + rng.uniform(R_MIN, 1.5) * np.array([math.cos(a), math.sin(a)])
    xd = rng.normal(0, 2, (2, N + 1, 2))
    turn = draw(st.sampled_from([0.0, 0.4]))
    return P, xd, turn


@given(_two_committed(), st.integers(0, 2**32 - 1))
def test_rows_of_a_pair_separate_any_two_plans_that_keep_them(data, seed):
    """Step 1: any two plans keeping their rows (random, projected onto the rows) are
    >= r_min apart at every prediction step, with or without the right-hand turn."""
    P, xd, turn = data
    N = P.shape[1] - 1
    rng = np.random.default_rng(seed)
    turning = np.array([turn > 0, False])
    X = []
    for i in (0, 1):  # both robots turn their own normals by the same bias: one line
        rows = safe_rows(P, i, xd[i], R_MIN, (), turning=turning, turn=turn, bias=0.3)
        x = P[i] + rng.normal(0, 1.0, P[i].shape)  # a random plan in positions
        for r in range(len(rows)):  # pushed onto its rows
            j = rows.step[r]
            e = xd[i, j] - x[j]
            v = rows.g[r] @ e - rows.c[r]
            if v > 0:
                x[j] = x[j] + v * rows.g[r]
        E = xd[i] - x
        assert rows.violation(E).max() <= 1e-12
        X.append(x)
    d = np.linalg.norm(X[0][1:] - X[1][1:], axis=-1)
    event(f"turned: {turn > 0}")
    assert d.min() >= R_MIN * (1 - 1e-12)
    assert N >= 2


@given(_two_committed())
def test_committed_trajectories_keep_their_rows(data):
    """Step 2: each committed trajectory keeps every row built from it (slack >= 0), so a
    robot falling back onto it is still on its side of every shared line."""
    P, xd, turn = data
    turning = np.array([True, True]) if turn else None
    for i in (0, 1):
        for bias in (0.0, 0.3):
            rows = safe_rows(P, i, xd[i], R_MIN, (), turning=turning, turn=turn, bias=bias)
            assert rows.violation(xd[i] - P[i]).max() <= 1e-12
            assert rows.margin.min() >= -1e-12


@st.composite
def _latest_around(draw):
    """Robot 0's committed trajectory and n − 1 latest trajectories >= r from it."""
    N = draw(st.integers(2, 6))
    n = draw(st.integers(2, 5))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    P = np.zeros((n, N + 1, 2))
    P[0] = np.cumsum(rng.normal(0, 0.3, (N + 1, 2)), axis=0)
    for l in range(1, n):
        for j in range(N + 1):
            a = rng.uniform(0, 2 * math.pi)
            P[l, j] = P[0, j] + rng.uniform(R_MIN, 1.5) * np.array([math.cos(a), math.sin(a)])
    xd = rng.normal(0, 2, (N + 1, 2))
    turn = draw(st.sampled_from([0.0, 0.4]))
    return P, xd, turn


def _pushed(rows, xd, x):
    """A plan in positions pushed onto its rows one by one (the last row pushed may undo
    an earlier one; callers check the rows afterwards)."""
    x = x.copy()
    for r in range(len(rows)):
        j = rows.step[r]
        v = rows.g[r] @ (xd[j] - x[j]) - rows.c[r]
        if v > 0:
            x[j] = x[j] + v * rows.g[r]
    return x


_SEQ: dict[str, int] = {"examples": 0, "kept": 0}


@given(_latest_around(), st.integers(0, 2**32 - 1))
def test_sequential_rows_keep_the_whole_margin(data, seed):
    """S1: a plan of robot 0 that keeps its sequential rows is >= r_min from every other
    robot's latest trajectory at every prediction step (with or without the turn)."""
    L, xd, turn = data
    n = L.shape[0]
    rng = np.random.default_rng(seed)
    turning = np.zeros(n, dtype=bool)
    turning[0] = turn > 0
    rows = safe_rows(L, 0, xd, R_MIN, (), turning=turning, turn=turn, latest=L, bias=turn / 2)
    assert len(rows) == (n - 1) * (L.shape[1] - 1)
    x = _pushed(rows, xd, L[0] + rng.normal(0, 1.0, L[0].shape))
    kept = rows.violation(xd - x).max() <= 1e-12
    event(f"the pushed plan keeps every row: {kept}")
    _SEQ["examples"] += 1
    _SEQ["kept"] += kept
    if kept:
        d = np.linalg.norm(x[None, 1:] - L[1:, 1:], axis=-1)
        assert d.min() >= R_MIN * (1 - 1e-12)


@given(_latest_around())
def test_sequential_committed_keeps_its_rows(data):
    """S2: robot 0's committed trajectory keeps every sequential row (slack >= 0) when it is
    >= r from every latest trajectory, also with the turn (limited to keep it)."""
    L, xd, turn = data
    n = L.shape[0]
    rows = safe_rows(L, 0, xd, R_MIN, (), turning=np.ones(n, dtype=bool), turn=turn, latest=L)
    assert rows.violation(xd - L[0]).max() <= 1e-12
    assert rows.margin.min() >= -1e-12
    rows = safe_rows(L, 0, xd, R_MIN, (), latest=L, bias=turn)  # the right-hand rule
    assert rows.violation(xd - L[0]).max() <= 1e-12
    assert rows.margin.min() >= -1e-12


@given(
    st.integers(2, 6),
    st.integers(0, 2**32 - 1),
    st.sampled_from([0.0, 0.4]),
    st.sampled_from([None, 1, 2]),
)
def test_sequential_step_keeps_the_latest_trajectories_apart(n, seed, turn, commit):
    """S3 (and C1 with ``commit``), played: from committed trajectories pairwise >= r apart,
    robots plan in turn (a random plan near the committed one, kept only if it keeps its
    rows, else the committed one); after every robot, and so at the end, all are pairwise
    >= r_min apart at every prediction step, also beyond N_c where no row was given."""
    rng = np.random.default_rng(seed)
    N = 4
    Nc = N if commit is None else commit
    # committed trajectories: robots on a grid 2 r_min apart, drifting together
    base = np.array([[2 * R_MIN * (i % 3), 2 * R_MIN * (i // 3)] for i in range(n)])
    drift = np.cumsum(rng.normal(0, 0.1, (N + 1, 2)), axis=0)
    L = commitment(base[:, None, :] + drift[None], Nc)
    xd = L + rng.normal(0, 1.0, L.shape)  # desired positions somewhere else
    turning = rng.random(n) < 0.5
    planned = 0
    for i in rng.permutation(n):
        rows = safe_rows(
            L, i, xd[i], R_MIN, (), turning=turning, turn=turn, latest=L, commit=commit, bias=0.3
        )
        assert set(rows.step.tolist()) <= set(range(1, Nc + 1))
        x = _pushed(rows, xd[i], L[i] + rng.normal(0, 0.4, L[i].shape))
        if rows.violation(xd[i] - x).max() <= 1e-12:
            L[i] = commitment(x, Nc)
            planned += 1
        D = np.linalg.norm(L[:, None, 1:] - L[None, :, 1:], axis=-1)
        D[np.arange(n), np.arange(n)] = np.inf
        assert D.min() >= R_MIN * (1 - 1e-12)
    event(f"robots that took a new plan: {planned > 0}")
    _SEQ["examples"] += 1
    _SEQ["kept"] += planned > 0


def test_sequential_property_reaches_its_premise():
    """S1 and S3 assert something only for plans that keep their rows: at least a third of
    their examples took such a plan (recorded by the two tests above)."""
    if _SEQ["examples"] == 0:
        test_sequential_rows_keep_the_whole_margin()
        test_sequential_step_keeps_the_latest_trajectories_apart()
    assert _SEQ["kept"] >= _SEQ["examples"] / 3, _SEQ


def test_obstacle_rows_bound_the_distance():
    """Step 4: a plan keeping an obstacle row is >= the clearance from it (disc and
    polygon, also after a turn of the line)."""
    rng = np.random.default_rng(3)
    obs = (
        Obstacle.disc([0.0, 0.0], 1.0, clearance=0.3),
        Obstacle.polygon([[-1, -1], [1, -1], [1.5, 1], [-1, 1]], clearance=0.3),
    )
    for ob in obs:
        for turn in (0.0, 0.5):
            P = np.array([[[3.0, 0.2]] * 4])
            xd = np.zeros((4, 2))
            rows = safe_rows(P, 0, xd, R_MIN, (ob,), turning=np.array([True]), turn=turn)
            for _ in range(200):
                x = rng.uniform(-4, 4, 2)
                e = xd - x
                if all(rows.g[r] @ e[rows.step[r]] <= rows.c[r] for r in range(len(rows))):
                    assert ob.distance(x, 0.0) >= ob.clearance - 1e-12


def test_between_samples_chord_bound():
    """Two robots >= r apart at both ends of a step, each moving <= δ on a straight
    segment, stay >= sqrt(r² − δ²) apart (sampled check, worst case attained)."""
    rng = np.random.default_rng(0)
    r, delta = 0.4, 0.15
    worst = math.inf
    for _ in range(4000):
        a0 = rng.normal(0, 1, 2)
        b0 = a0 + r * (1 + rng.uniform(0, 0.2)) * _unit(rng)
        a1 = a0 + rng.uniform(0, delta) * _unit(rng)
        b1 = b0 + rng.uniform(0, delta) * _unit(rng)
        if np.linalg.norm(a1 - b1) < r:
            continue
        s = np.linspace(0, 1, 201)[:, None]
        d = np.linalg.norm((a0 + s * (a1 - a0)) - (b0 + s * (b1 - b0)), axis=1).min()
        worst = min(worst, d)
        assert d >= between_samples(r, delta) - 1e-12
    # attained: a swap of length 2δ about the midpoint
    assert between_samples(r, delta) == pytest.approx(math.sqrt(r * r - delta * delta))
    assert worst < r


def _unit(rng):
    a = rng.uniform(0, 2 * math.pi)
    return np.array([math.cos(a), math.sin(a)])


# ------------------------------------------------------------------ the certificate


def test_certificate_is_exact_at_r_min():
    """A pair exactly r_min apart (as floats) passes; one ulp closer fails."""
    r = 0.4
    x = np.array([[[0.0, 0.0], [r, 0.0]]])
    assert certify_safety(x, [1, 2], r, ()).certified
    y = np.array([[[0.0, 0.0], [np.nextafter(r, 0.0), 0.0]]])
    c = certify_safety(y, [1, 2], r, ())
    assert not c.certified and c.pair_violations == 1


def test_certificate_decides_obstacles_exactly():
    """A point on a polygon's clearance boundary passes, inside fails; discs likewise."""
    sq = Obstacle.polygon([[0, 0], [1, 0], [1, 1], [0, 1]], clearance=0.5)
    on = np.array([[[1.5, 0.5]]])
    assert certify_safety(on, [1], 0.4, (sq,)).certified
    assert not certify_safety(np.array([[[1.25, 0.5]]]), [1], 0.4, (sq,)).certified
    assert not certify_safety(np.array([[[0.5, 0.5]]]), [1], 0.4, (sq,)).certified
    disc = Obstacle.disc([0, 0], 1.0, clearance=0.25)
    assert certify_safety(np.array([[[1.25, 0.0]]]), [1], 0.4, (disc,)).certified
    assert not certify_safety(np.array([[[1.2, 0.0]]]), [1], 0.4, (disc,)).certified


# -------------------------------------------------------------- closed-loop property


def _formation(
    kind: str,
    n: int,
    seed: int,
    moving: bool,
    scheme: str,
    planning: str = "sequential",
    commit: int | None = None,
    roundabout: bool = False,
    grouped: bool = False,
):
    rng = np.random.default_rng(seed)
    starts, goals = [], []
    if kind == "ring":  # a ring swapping sides (every path through the middle)
        ang = 2 * math.pi * np.arange(n) / n + rng.uniform(0, 0.3)
        R = 2.0
        for a in ang:
            p = R * np.array([math.cos(a), math.sin(a)])
            starts.append(p)
            goals.append(-p + rng.uniform(-0.15, 0.15, 2))
    elif kind == "head-on":  # pairs on one line, facing each other
        for i in range(n):
            y = 1.1 * (i // 2)
            s = 2.0 if i % 2 else -2.0
            starts.append(np.array([s, y]))
            goals.append(np.array([-s, y + rng.uniform(-0.05, 0.05)]))
    elif kind == "parked":  # robots parked on their targets across the others' way
        for i in range(n):
            if i % 2:
                y = 0.55 * (i // 2) - 0.25 * (n // 2) + rng.uniform(-0.05, 0.05)
                starts.append(np.array([0.0, y]))
                goals.append(np.array([0.0, y]))
            else:
                y = 0.9 * (i // 2) - 0.45 * (n // 2) + rng.uniform(-0.2, 0.2)
                starts.append(np.array([-2.2, y]))
                goals.append(np.array([2.2, y + rng.uniform(-0.3, 0.3)]))
    else:  # crossing: two streams at right angles
        for i in range(n):
            off = 0.9 * (i // 2) - 0.45 * (n // 2)
            if i % 2:
                starts.append(np.array([-2.2, off]))
                goals.append(np.array([2.2, off + rng.uniform(-0.1, 0.1)]))
            else:
                starts.append(np.array([off, -2.2]))
                goals.append(np.array([off + rng.uniform(-0.1, 0.1), 2.2]))
    obstacles = []
    if moving:  # a cart driving through the middle
        obstacles.append(
            {
                "name": "cart",
                "disc": [-5.0, 0.35],
                "radius": 0.3,
                "clearance": 0.2,
                "velocity": [2.0, 0.0],
            }
        )
    return _leaders(
        starts,
        goals,
        {"scheme": scheme, "planning": planning}
        | ({} if commit is None else {"commit": commit})
        | {"roundabout": "auto" if roundabout else False},
        obstacles=obstacles,
        grouped=grouped,
    )


def _leaders(
    starts,
    goals,
    avoidance: dict,
    *,
    u_max: float = 2.5,
    horizon: int = 12,
    obstacles=(),
    grouped: bool = False,
):
    """A formation of single leaders (robot i + 1 from ``starts[i]`` to ``goals[i]``), with
    this ``[avoidance]`` table: the formations of the closed-loop claims below. ``grouped``:
    robot 2k + 2 follows robot 2k + 1 instead (its goal unused), starting where it was
    drawn, which is mostly far from its slot."""
    if grouped:
        groups = [
            {
                "leader": i + 1,
                "goal": np.asarray(goals[i], dtype=float).tolist(),
                "followers": [i + 2] if i + 1 < len(goals) else [],
            }
            for i in range(0, len(goals), 2)
        ]
    else:
        groups = [
            {"leader": i + 1, "goal": np.asarray(g, dtype=float).tolist()}
            for i, g in enumerate(goals)
        ]
    return parse_formation(
        {
            "dynamics": {"h": 0.2},
            "constraints": {"u_max": u_max, "e_max": 30.0},
            "sets": {"lam": 0.65, "rho": 0.1},
            "mpc": {"horizon": horizon},
            "formation": {"r": 0.4, "r_min": R_MIN},
            "avoidance": avoidance,
            "groups": groups,
            "robots": [
                {"id": i + 1, "position": np.asarray(s, dtype=float).tolist(), "Q": 15.0, "R": 10.0}
                for i, s in enumerate(starts)
            ],
            "obstacles": list(obstacles),
        }
    )


_COVERAGE: dict[str, int] = {
    "examples": 0,
    "active": 0,
    "routed": 0,
    "detached": 0,
    "gave way": 0,
}


@given(
    st.sampled_from(["ring", "head-on", "crossing", "parked"]),
    st.integers(2, 6),
    st.integers(0, 10**6),
    st.booleans(),
    st.sampled_from(["sequential", "simultaneous"]),
    st.sampled_from([None, 2, 12]),
    st.booleans(),
    st.booleans(),
)
@example("head-on", 2, 0, False, "sequential", None, False, False)
@example("ring", 6, 1, True, "sequential", None, False, False)
@example("ring", 6, 1, True, "simultaneous", None, False, False)
@example("ring", 6, 1, True, "sequential", 12, False, False)
@example("ring", 6, 1, True, "sequential", None, True, False)
@example("head-on", 4, 0, False, "sequential", None, False, True)
@example("ring", 6, 1, True, "simultaneous", None, True, True)
@example("parked", 5, 0, False, "sequential", None, False, False)
@example("parked", 6, 2, True, "simultaneous", None, True, False)
# pairs drawn this densely may have target regions closer than r_min (warned; the claim is
# about collisions, not convergence)
@pytest.mark.filterwarnings("ignore::segsets.formation.TargetConflictWarning")
def test_safe_scheme_is_certified_collision_free(
    kind, n, seed, moving, planning, commit, roundabout, grouped
):
    """The claim, in closed loop: the exact certificate passes for every dense formation,
    with and without a moving obstacle, under both ways of planning, committing 2 steps,
    the default 4, or the whole horizon (12), with and without the roundabout (which moves
    only the point a robot aims at, never a row), of leaders or of leader–follower pairs
    (whose followers, far from their slots, aim at their final slots: again only an aim),
    with robots parked across the others' way (which step aside: an aim too).
    (Premise reached: rows were active in a stated share of the examples, the roundabout
    routed robots in some, followers were detached in some and parked robots gave way in
    some, checked by the next test.)"""
    fm = _formation(kind, n, seed, moving, "safe", planning, commit, roundabout, grouped)
    points: list[object] = []  # what the roundabout returned, robot by robot and step by step
    detached: list[bool] = []  # whether any follower was detached, step by step

    def spy(*args):
        points.append(roundabout_point(*args))
        return points[-1]

    real_far, real_way = sim.detached_followers, sim.give_way_points
    gave: list[bool] = []  # whether a parked robot stepped aside, step by step

    def spy_far(*args):
        far = real_far(*args)
        detached.append(bool(far.any()))
        return far

    def spy_way(*args, **kw):
        pts = real_way(*args, **kw)
        gave.append(bool(np.isfinite(pts).all(axis=1).any()))
        return pts

    with (
        mock.patch.object(sim, "roundabout_point", spy),
        mock.patch.object(sim, "detached_followers", spy_far),
        mock.patch.object(sim, "give_way_points", spy_way),
    ):
        res = simulate(fm, steps=45)
    _COVERAGE["gave way"] += any(gave)
    event(f"{kind}: a parked robot gave way: {any(gave)}")
    assert grouped or not any(detached)  # leaders only: nobody to detach
    _COVERAGE["detached"] += any(detached)
    event(f"grouped: {grouped}, a follower detached: {any(detached)}")
    assert roundabout or not points  # with the roundabout off the rule never runs
    routed = any(w is not None for w in points)
    _COVERAGE["routed"] += routed
    event(f"roundabout on: {roundabout}, routed a robot: {routed}")
    static = tuple(o for o in res.obstacles if not o.moving)
    cert = certify_safety(res.positions, res.ids, fm.r_min, static)
    active = bool((res.n_constraints > 0).any())
    _COVERAGE["examples"] += 1
    _COVERAGE["active"] += active
    event(f"{kind}, {planning}, rows active: {active}")
    event(f"deadlock: {any(e.kind == 'deadlock' for e in res.events)}")
    assert cert.certified, cert
    assert cert.min_pair_distance >= fm.r_min
    # moving obstacles: kept by every robot that plans; the stated exception is a robot on
    # its committed trajectory (holding still at its end), which nothing can move away
    full = certify_safety(res.positions, res.ids, fm.r_min, res.obstacles)
    for k, rid, _ in full.violations:
        i = res.index(rid)
        event("a moving obstacle ran into a robot on its committed trajectory")
        assert res.mode[k - 1, i] == "committed", (k, rid)


def test_safe_scheme_property_reached_its_premise():
    """At least 80 % of the closed-loop examples above had active half-spaces (a claim about
    avoidance proves nothing on formations that never come close), in at least 10 % the
    roundabout was on and ran a robot in relaxed mode, in at least 10 % a follower was
    detached, and in at least 10 % a parked robot gave way."""
    if _COVERAGE["examples"] == 0:
        test_safe_scheme_is_certified_collision_free()
    assert _COVERAGE["active"] >= 0.8 * _COVERAGE["examples"], _COVERAGE
    assert _COVERAGE["routed"] >= 0.1 * _COVERAGE["examples"], _COVERAGE
    assert _COVERAGE["detached"] >= 0.1 * _COVERAGE["examples"], _COVERAGE
    assert _COVERAGE["gave way"] >= 0.1 * _COVERAGE["examples"], _COVERAGE


def test_paper_scheme_fails_the_certificate_on_a_kept_example():
    """Kept counterexample: the paper's scheme lets a head-on pair pass closer than r_min
    (the same formation is certified under "safe", above)."""
    fm = _formation("head-on", 2, 0, False, "paper")
    res = simulate(fm, steps=45)
    cert = certify_safety(res.positions, res.ids, fm.r_min, ())
    assert not cert.certified and cert.min_pair_distance < fm.r_min
    safe = simulate(_formation("head-on", 2, 0, False, "safe"), steps=45)
    assert certify_safety(safe.positions, safe.ids, fm.r_min, ()).certified


def test_leaders_keep_finite_time_convergence():
    """A head-on pair of leaders under "safe" both reach Ω_e. Committing whole plans
    (``commit = N``), the shifted plan with the held last point is feasible for the new rows,
    so Theorem 1's argument goes through; with the default N_c < N that argument is gone,
    and the pair still converges here (it is not claimed in general)."""
    for commit in (12, None):
        res = simulate(_formation("head-on", 2, 0, False, "safe", commit=commit))
        assert res.in_omega(res.steps).all(), commit


def test_start_closer_than_r_min_is_refused():
    """The guarantee starts from a separated start: "safe" refuses one that is not."""
    from segsets.errors import InfeasibleError

    fm = parse_formation(
        {
            "dynamics": {"h": 0.2},
            "constraints": {"u_max": 2.5, "e_max": 30.0},
            "sets": {"lam": 0.65, "rho": 0.1},
            "mpc": {"horizon": 12},
            "formation": {"r": 0.4, "r_min": R_MIN},
            "groups": [{"leader": 1, "goal": [2.0, 0.0]}, {"leader": 2, "goal": [-2.0, 0.0]}],
            "robots": [
                {"id": 1, "position": [0.0, 0.0], "Q": 15.0, "R": 10.0},
                {"id": 2, "position": [0.1, 0.0], "Q": 15.0, "R": 10.0},
            ],
        }
    )
    with pytest.raises(InfeasibleError, match=r"robots 1 and 2 start 0\.1 apart"):
        simulate(fm, steps=2)


@pytest.mark.parametrize(
    "extra, match",
    [
        ({"disc": [0.0, 0.0], "radius": 0.5, "clearance": 0.2}, "starts 0 from obstacle"),
        ({"disc": [2.0, 0.0], "radius": 0.5, "clearance": 0.2}, "covers robot 1's whole target"),
        ({"polygon": [[0, 0], [1, 0], [0.5, 0.2], [1, 1]], "clearance": 0.2}, "convex"),
        ({"disc": [5.0, 5.0], "radius": 0.5}, "missing key 'clearance'"),
        (
            {"disc": [5.0, 5.0], "radius": 0.5, "clearance": 0.2, "polygon": [[0, 0]]},
            "exactly one of polygon or disc",
        ),
    ],
)
def test_obstacle_errors(extra, match):
    """A start inside a clearance, a covered target, a non-convex polygon and malformed
    entries are refused with one line naming the obstacle."""
    with pytest.raises(FormationError, match=match):
        parse_formation(
            {
                "dynamics": {"h": 0.2},
                "constraints": {"u_max": 2.5, "e_max": 30.0},
                "sets": {"lam": 0.65, "rho": 0.1},
                "mpc": {"horizon": 12},
                "formation": {"r": 0.4, "r_min": R_MIN},
                "groups": [{"leader": 1, "goal": [2.0, 0.0]}],
                "robots": [{"id": 1, "position": [0.0, 0.0], "Q": 15.0, "R": 10.0}],
                "obstacles": [{"name": "o", **extra}],
            }
        )


def test_commitment_horizon_shifts_and_holds():
    """committed(commit=N_c): the previous plan's points min(j+1, N_c), row 0 now; a plan's
    commitment is itself up to N_c, then held; N_c >= N is the whole plan."""
    prev = np.arange(2 * 6 * 2, dtype=float).reshape(2, 6, 2)  # N = 5
    x = np.array([[-1.0, -1.0], [-2.0, -2.0]])
    P = committed(prev, x, 5, commit=3)
    assert np.array_equal(P[:, 0], x)
    assert np.array_equal(P[:, 1:3], prev[:, 2:4])
    assert all(np.array_equal(P[:, j], prev[:, 3]) for j in range(2, 6))
    assert np.array_equal(committed(prev, x, 5, commit=9), committed(prev, x, 5))
    c = commitment(prev[0], 3)
    assert np.array_equal(c[:4], prev[0, :4]) and np.array_equal(c[5], prev[0, 3])
    # the shifted commitment is the commitment shifted
    Pc = committed(commitment(prev, 3), x, 5)
    assert np.array_equal(Pc, P)


def test_commitment_horizon_obstacle_rows():
    """With N_c < N an obstacle keeps its rows on every e[j] (they steer the plan and
    reserve no room); a moving one also has rows on the held point e[N_c] at its later
    times."""
    N, Nc = 6, 2
    P = np.zeros((1, N + 1, 2))
    xd = np.zeros((N + 1, 2))
    still = Obstacle.disc([1.0, 0.0], 0.2, clearance=0.1)
    cart = Obstacle.disc([1.0, 0.0], 0.2, clearance=0.1, waypoints=[[0, 1, 0], [10, -1, 0]])
    rows = safe_rows(P, 0, xd, R_MIN, (still,), commit=Nc)
    assert rows.step.tolist() == [1, 2, 3, 4, 5, 6]
    rows = safe_rows(P, 0, xd, R_MIN, (cart,), commit=Nc)
    assert rows.step.tolist() == [1, 2, 3, 4, 5, 6, 2, 2, 2, 2]
    # each row on e[N_c] keeps a held point that keeps it clear of the cart at its time
    rng = np.random.default_rng(0)
    kept = 0
    for x in rng.uniform(-2.0, 2.0, (400, 2)):
        E = np.zeros((N + 1, 2))
        E[Nc] = xd[Nc] - x
        v = rows.violation(E)
        for r, t in zip(range(6, 10), range(3, 7)):
            if v[r] <= 0:
                kept += 1
                assert cart.distance(x, t) >= 0.1
    assert kept >= 400  # the premise is reached for most points and rows


def test_committed_shifts_and_holds():
    """committed(): the previous prediction shifted by one, the last point held, row 0 now."""
    prev = np.arange(2 * 4 * 2, dtype=float).reshape(2, 4, 2)
    x = np.array([[-1.0, -1.0], [-2.0, -2.0]])
    P = committed(prev, x, 3)
    assert np.array_equal(P[:, 0], x)
    assert np.array_equal(P[:, 1:3], prev[:, 2:4])
    assert np.array_equal(P[:, 3], prev[:, 3])
    assert np.array_equal(committed(None, x, 3)[:, 2], x)


def test_remark3_check_covers_obstacles():
    """A relocation that puts a robot inside an obstacle's clearance is flagged by the
    Remark 3 check (with the obstacle's name); one that does not is clear."""

    fm = parse_formation(
        {
            "dynamics": {"h": 0.2},
            "constraints": {"u_max": 2.5, "e_max": 30.0},
            "sets": {"lam": 0.65, "rho": 0.1},
            "mpc": {"horizon": 12},
            "formation": {"r": 0.4, "r_min": R_MIN},
            "groups": [{"leader": 1, "goal": [2.0, 0.0]}],
            "robots": [{"id": 1, "position": [-2.0, 0.0], "Q": 15.0, "R": 10.0}],
            "obstacles": [{"name": "post", "disc": [-1.0, 3.0], "radius": 0.6, "clearance": 0.2}],
        }
    )
    res = simulate(
        fm, steps=6, perturbations=[Perturbation(2, 1, (0.0, 3.0)), Perturbation(4, 1, (0.0, -3.0))]
    )
    first, second = res.remark3
    assert not first.clear_of_obstacles and first.obstacle == "post"
    assert second.clear_of_obstacles and second.obstacle is None


def _relocated_pair(planning: str):
    """Two slow leaders side by side, 1.0 apart, driving 1.5 m in parallel (u_max = 0.5: a
    step moves at most 0.1 per axis, less than the 0.2 the relocation below takes away)."""
    return _leaders(
        [(0.0, 0.0), (0.0, 1.0)],
        [(1.5, 0.0), (1.5, 1.0)],
        {"scheme": "safe", "planning": planning},
        u_max=0.5,
        horizon=20,
    )


@pytest.mark.parametrize("planning", ["sequential", "simultaneous"])
def test_a_pair_relocated_below_r_min_moves_apart_and_converges(planning):
    """Outside the assumption: a relocation leaves a pair closer than r_min. Its rows then
    keep the committed distance instead of r_min (which no plan could reach at once), so the
    pair never comes closer, separates to r_min, and both robots converge without falling
    back. With rows at r_min no plan can keep them (a step moves too little), so both robots
    followed their committed trajectories, which with N_c < N hold still: here for a few
    steps under one of the two rules; in the perturbed Waffle Pi run of the README (robots 3
    and 4) for the remaining 179 steps."""

    fm = _relocated_pair(planning)
    res0 = simulate(fm, steps=4)
    k0 = 3
    gap = res0.positions[k0 - 1, 1] - res0.positions[k0 - 1, 0]  # before the jump
    jump = (0.2 * gap / np.linalg.norm(gap)) - gap  # to 0.2 from robot 1 (nominal motion)
    res = simulate(fm, max_steps=200, perturbations=(Perturbation(k0, 2, tuple(jump)),))
    d = np.linalg.norm(res.positions[:, 0] - res.positions[:, 1], axis=1)
    assert d[k0] < R_MIN  # the premise of this test: the relocation broke r_min
    below = np.flatnonzero(d < R_MIN)
    assert below.min() == k0
    after = d[k0:]
    sep = int(np.argmax(after >= R_MIN))  # steps until the pair is r_min apart again
    assert sep > 0 and np.all(np.diff(after[: sep + 1]) >= -1e-9), after[: sep + 1]
    assert np.all(after[sep:] >= R_MIN)
    assert evaluate(res).all_converged
    assert not (res.mode == "committed").any()

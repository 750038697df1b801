"""The deadlock detector of segsets.sim: outside Ω_e, neither moving nor coming closer."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
from _formations import spec
from hypothesis import event, example, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point

import segsets.sim as sim
from segsets.formation import parse_formation
from segsets.polytope import Polytope


def _robot(idx: int) -> SimpleNamespace:
    omega = Polytope.box([-0.1, -0.1], [0.1, 0.1])
    return SimpleNamespace(idx=idx, sets=SimpleNamespace(Omega=omega))


def _errors(paths: list[list[float]]) -> list[np.ndarray]:
    """Per-step error arrays (n, 2) from per-robot x-errors (y = 0)."""
    steps = len(paths[0])
    return [np.array([[p[k], 0.0] for p in paths]) for k in range(steps)]


def test_no_progress_outside_omega_is_a_deadlock_and_progress_is_not():
    W = sim.DEADLOCK_WINDOW
    robots = [_robot(0), _robot(1), _robot(2), _robot(3)]
    es = np.zeros((4, 2))
    E = _errors(
        [
            [2.0] * (W + 1),  # stuck outside Ω_e: a deadlock
            list(np.linspace(2.0, 1.0, W + 1)),  # closing in (a follower whose leader comes)
            [0.05] * (W + 1),  # still, but inside Ω_e: converged
            list(np.linspace(2.0, 2.0 - 0.5 * sim.DEADLOCK_MOVE * 0.4, W + 1)),  # creeping
        ]
    )
    X = [np.zeros((4, 2))] * (W + 1)  # nobody moves (robot 1's leader closes its gap)
    stuck = sim._deadlocked(X, E, W, robots, es, r_min=0.4)
    assert stuck.tolist() == [True, False, False, True]
    # a robot that moves (a detour) without coming closer is not reported either
    X = [np.array([[0.1 * k, 0.0]] * 4) for k in range(W + 1)]
    assert not sim._deadlocked(X, E, W, robots, es, r_min=0.4).any()


def test_a_robot_that_was_in_omega_during_the_window_is_not_stuck(monkeypatch):
    """Issue #13's deadlock is "no progress over a window while outside Ω". Robot 0 stands
    aside (outside Ω_e), goes back to its target in Ω_e, and steps aside to the same point
    again, as a parked robot that gives way twice does; robot 1 is outside Ω_e all along.
    Both have the same first and last state. Only robot 1 is stuck; with DEADLOCK_WHOLE_WINDOW off
    (outside Ω_e at the last state only, the rule before session 15) both were."""
    W = sim.DEADLOCK_WINDOW
    robots = [_robot(0), _robot(1)]
    es = np.zeros((2, 2))
    E = _errors([[0.2] + [0.0] * (W - 1) + [0.2], [0.2] * (W + 1)])
    X = [np.array([[-e[0, 0], 0.0], [-e[1, 0], 0.0]]) for e in E]  # the error is −position
    box = Polytope.box([-0.1, -0.1], [0.1, 0.1])
    inside = [np.array([box.contains(e[i]) for i in range(2)]) for e in E]
    assert inside[W - 1][0] and not inside[0][0] and not inside[W][0]  # the premise
    assert np.linalg.norm(X[W] - X[0], axis=1).max() == 0.0  # back where it stood
    assert sim.DEADLOCK_WHOLE_WINDOW  # the default
    for log in (None, inside):  # computed from E, or the caller's per-state record
        assert sim._deadlocked(X, E, W, robots, es, 0.4, inside=log).tolist() == [False, True]
    monkeypatch.setattr(sim, "DEADLOCK_WHOLE_WINDOW", False)
    for log in (None, inside):
        assert sim._deadlocked(X, E, W, robots, es, 0.4, inside=log).tolist() == [True, True]


def test_simulate_gives_the_tests_omega_membership_at_every_state(monkeypatch):
    """The closed loop passes the deadlock and stall tests its record of who was in Ω_e at
    each state 0..k, the same as the run's own ``in_omega``."""
    seen: list[tuple[int, list[np.ndarray]]] = []
    real = sim._deadlocked

    def spy(X, Etrue, k, *args, inside=None, **kw):
        seen.append((k, [np.array(a) for a in inside]))
        return real(X, Etrue, k, *args, inside=inside, **kw)

    monkeypatch.setattr(sim, "_deadlocked", spy)
    fm = parse_formation(
        spec(
            [{"leader": 1, "goal": [2.0, 0.0]}, {"leader": 2, "goal": [-2.0, 0.3]}],
            {1: [-2.0, 0.0], 2: [2.0, 0.3]},
            horizon=20,
            avoidance={"scheme": "safe", "roundabout": False},
        )
    )
    res = sim.simulate(fm, max_steps=40)
    assert len(seen) > sim.DEADLOCK_WINDOW  # the premise: the tests ran at many steps
    for k, log in seen:
        assert len(log) == k + 1
        for t, member in enumerate(log):
            assert member.tolist() == res.in_omega(t).tolist(), (k, t)


def test_a_waiting_follower_is_not_flagged_in_closed_loop():
    """Regression: the detector measured how far a robot *moved*, so a follower that waited
    for its leader to close the gap (benchmarks/avoidance.py, 19 robots, off) was reported
    as deadlocked; progress is now measured in its error."""
    import math
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from avoidance import random_formation

    rng = np.random.default_rng(0)
    sizes = sorted(int(round(math.exp(rng.uniform(math.log(5), math.log(60))))) for _ in range(20))
    fm, sets = random_formation(sizes[11], 11)
    res = sim.simulate(fm, sets=sets, avoidance="off", max_steps=60)
    W = sim.DEADLOCK_WINDOW
    still = np.linalg.norm(np.diff(res.positions[:W], axis=0), axis=2) < 1e-6  # (W-1, n)
    waited = np.flatnonzero(still.sum(axis=0) >= W - 2)
    assert len(waited), "the premise: some robot stands still over a window"
    assert not any(e.kind == "deadlock" for e in res.events)


def test_escape_point_is_the_clear_point_nearest_the_target():
    """Nothing in the way: the point 6 r_min straight towards the target (the nearest one)."""
    r = 0.4
    x = np.array([[0.0, 0.0], [5.0, 5.0]])
    q = sim._escape_point(x, 0, np.array([10.0, 0.0]), r)
    assert np.allclose(q, [6 * r, 0.0])


def test_escape_point_detours_around_a_wall_towards_the_target():
    """A wall of robots across the way to the target: the chosen point's straight way keeps
    1.1 r_min from every robot (checked on 201 points of it), and no other candidate with a
    clear way (checked the same way) is nearer the target."""
    r = 0.4
    wall = np.array([[0.5, y] for y in np.arange(-1.2, 1.21, 0.4)])
    x = np.vstack([[0.0, 0.0], wall])
    target = np.array([3.0, 0.0])
    t = np.linspace(0, 1, 201)[:, None]

    def clear(q):
        way = t * q[None]
        return np.linalg.norm(way[:, None] - wall[None], axis=2).min() >= 1.1 * r - 1e-9

    q = sim._escape_point(x, 0, target, r)
    assert clear(q)
    assert not clear(np.array([6 * r, 0.0]))  # the premise: the straight way is blocked
    ang = 2 * np.pi * np.arange(24) / 24
    cands = [rad * r * np.array([np.cos(a), np.sin(a)]) for rad in (2, 4, 6) for a in ang]
    best = min(np.linalg.norm(c - target) for c in cands if clear(c))
    assert np.linalg.norm(q - target) <= best + 1e-9


def test_escape_point_pressed_against_a_neighbour_moves_off_it_to_the_right():
    """A robot pressed at r_min against the robot ahead of it, its target beyond: every
    way forward comes nearer that robot, every way sideways or back does not. The nearest
    such point to the target is 2 r_min aside, on either side equally, and the tie goes to
    the right. (Requiring 1.1 r_min from the way's start, as before, made every way of a
    pressed robot blocked: it always took the side step back.)"""
    r = 0.4
    x = np.array([[0.0, 0.0], [r, 0.0]])
    assert np.allclose(sim._escape_point(x, 0, np.array([10.0, 0.0]), r), [0.0, -2 * r])
    # head on, each facing the other: both turn to their own right, so they do not meet
    q1 = sim._escape_point(x, 1, np.array([-10.0, 0.0]), r)
    assert np.allclose(q1, [r, 2 * r])
    # the rule before session 14 (ESCAPE_FROM_CONTACT = False): no way out, the side step
    q0 = sim._escape_point(x, 0, np.array([10.0, 0.0]), r, from_contact=False)
    s = sim.DEADLOCK_SIDESTEP * r
    assert np.allclose(q0, [-0.5 * s, -s])


def test_escape_point_ties_within_a_tenth_of_r_min_go_right():
    """Nothing in the way, the target far off between the 0° and 15° directions and a hair
    nearer the 15° one: the 0° point, to the right, is taken, because it is farther by less
    than 0.1 r_min."""
    r = 0.4
    x = np.array([[0.0, 0.0], [-5.0, -5.0]])
    a = np.deg2rad(7.6)
    target = 10.0 * np.array([np.cos(a), np.sin(a)])
    left, right = 6 * r * np.array([np.cos(np.pi / 12), np.sin(np.pi / 12)]), [6 * r, 0.0]
    gap = np.linalg.norm(right - target) - np.linalg.norm(left - target)
    assert 0 < gap < 0.1 * r  # the premise: the left one is the nearer, by less than 0.1 r_min
    assert np.allclose(sim._escape_point(x, 0, target, r), right)


_ESC = {"examples": 0, "pressed, a way out": 0}
_R = 0.4


@st.composite
def _crowds(draw):
    """Robot 0 at the origin and 1–12 others at least r_min from it, often pressed against
    it (within 1.1 r_min), with a target anywhere within 10 r_min."""
    pts = []
    for _ in range(draw(st.integers(1, 12))):
        a = draw(st.floats(0.0, 2 * math.pi))
        d = draw(st.one_of(st.floats(1.0, 1.1), st.floats(1.0, 6.0))) * _R
        pts.append([d * math.cos(a), d * math.sin(a)])
    target = [draw(st.floats(-10 * _R, 10 * _R)), draw(st.floats(-10 * _R, 10 * _R))]
    return np.vstack([[0.0, 0.0], pts]), np.array(target)


def _clearance(p, q, others):
    """Each other robot's distance from the straight way p → q (shapely, not the rule's
    own arithmetic)."""
    way = LineString([p, q])
    return np.array([way.distance(Point(o)) for o in others])


# at least 60 examples whatever the profile: over 60 random seeds at 30 the share pressed
# with a way out fell to 0.19 (1 seed below the premise's 0.2); over 40 at 60, to 0.25
@settings(max_examples=max(60, settings.default.max_examples))
@given(_crowds())
# pressed head on against one robot: the way out is sideways (kept: the premise below must
# not rest on which examples a hypothesis version draws)
@example((np.array([[0.0, 0.0], [_R, 0.0]]), np.array([10 * _R, 0.0])))
def test_escape_point_keeps_its_way_clear_and_is_near_the_target(crowd):
    """The chosen point's way comes no nearer any robot than 1.1 r_min or than it is now;
    no candidate with a way clear (by a hair more) is nearer the target by more than
    0.1 r_min; with none clear, the side step (premise: a stated share of examples has
    robot 0 pressed, closer than 1.1 r_min to some robot, and a way out; next test)."""
    x, target = crowd
    others = x[1:]
    now = np.linalg.norm(others, axis=1)
    need = np.minimum(1.1 * _R, now)
    q = sim._escape_point(x, 0, target, _R)
    ang = 2 * np.pi * np.arange(24) / 24
    cands = [rad * _R * np.array([np.cos(a), np.sin(a)]) for rad in (2.0, 4.0, 6.0) for a in ang]
    # clear by a hair more: each robot is passed 1.1 r_min + 1e-9 off, or is one it is
    # pressed against and the way leads strictly away from it (then its nearest point is
    # the start)

    def strictly_clear(c):
        away = (others - x[0]) @ (c - x[0]) < -1e-9
        return ((_clearance(x[0], c, others) >= 1.1 * _R + 1e-9) | (away & (now < 1.1 * _R))).all()

    clear = [c for c in cands if strictly_clear(c)]
    _ESC["examples"] += 1
    side = x[0] + sim._sidestep(target - x[0], np.zeros(2), _R)
    if np.allclose(q, side) and not any(np.allclose(q, c) for c in cands):
        assert not clear
        event("no way out: the side step")
        return
    assert (_clearance(x[0], q, others) >= need - 1e-9).all()
    if clear:
        best = min(float(np.linalg.norm(c - target)) for c in clear)
        assert np.linalg.norm(q - target) <= best + 0.1 * _R + 1e-9
    if now.min() < 1.1 * _R:
        _ESC["pressed, a way out"] += 1
        event("pressed, a way out")
    else:
        event("free, a way out")


def test_escape_point_property_reached_its_premise():
    """At least 20 % of the examples had robot 0 pressed and a way out."""
    if _ESC["examples"] == 0:
        test_escape_point_keeps_its_way_clear_and_is_near_the_target()
    assert _ESC["pressed, a way out"] >= 0.2 * _ESC["examples"], _ESC


def test_escape_point_boxed_in_falls_back_to_the_right_hand_side_step():
    """Robots all around at r_min: no way is clear, so the right-hand side step (to the
    right of, and behind, the way to the target)."""
    r = 0.4
    ring = r * np.column_stack(
        [np.cos(np.arange(12) * np.pi / 6), np.sin(np.arange(12) * np.pi / 6)]
    )
    x = np.vstack([[0.0, 0.0], ring])
    q = sim._escape_point(x, 0, np.array([10.0, 0.0]), r)
    s = sim.DEADLOCK_SIDESTEP * r
    assert np.allclose(q, [-0.5 * s, -s])


def test_an_early_escape_resolves_a_stall_before_it_is_a_deadlock(monkeypatch):
    """Kept formation (benchmarks/avoidance.py --layout uniform, 19 robots, formation 8):
    escaping only on a reported deadlock (STALL_WINDOW = 0) lets a robot stand 8 steps and
    reports a deadlock; escaping after a 3-step stall resolves it first. Both runs stay
    certified safe and converge. Followers always track their leader here
    (``FOLLOWER_FAR = 0``) and parked robots stay (``GIVE_WAY = 0``): with detached
    followers, the default since session 12, or with giving way, the default since session
    13, the formation does not jam, so neither rule has a stall to resolve."""
    import sys
    from pathlib import Path

    from segsets.avoidance import certify_safety
    from segsets.metrics import evaluate

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from avoidance import random_formation

    monkeypatch.setattr(sim, "FOLLOWER_FAR", 0.0)
    monkeypatch.setattr(sim, "GIVE_WAY", 0.0)
    fm, sets = random_formation(19, 8, "uniform")
    out = {}
    for stall in (0, sim.STALL_WINDOW):
        monkeypatch.setattr(sim, "STALL_WINDOW", stall)
        res = sim.simulate(fm, sets=sets, avoidance="safe", max_steps=120)
        assert certify_safety(res.positions, res.ids, fm.r_min, res.obstacles).certified
        assert evaluate(res).all_converged
        out[stall] = sum(e.kind == "deadlock" for e in res.events)
    assert sim.STALL_WINDOW > 0
    assert out[0] >= 1 and out[sim.STALL_WINDOW] == 0, out

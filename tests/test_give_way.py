"""Parked robots give way (``segsets.sim.GIVE_WAY``): a robot parked on its target steps off
the straight way of a robot that is passing, and goes back once it has passed."""

from __future__ import annotations

import numpy as np
import pytest
from _formations import spec

import segsets.sim as sim
from segsets.avoidance import certify_safety, give_way_points
from segsets.errors import DimensionError, ParameterError
from segsets.formation import parse_formation

R = 0.4
KW = {"clear": 1.5, "near": 3.0, "most": 2.0}


def _ways(x, targets, parked):
    x = np.asarray(x, dtype=float)
    parked = np.asarray(parked, dtype=bool)
    return give_way_points(x, targets, parked, ~parked, R, **KW)


def test_a_parked_target_moves_off_the_way_to_the_clearance():
    """Robot 0 parked 0.1 below the way of robot 1 (from (−1, 0) to (3, 0)) goes to 0.6
    (1.5 r_min) below it; the mover gets no point."""
    pts = _ways([[0.0, -0.1], [-1.0, 0.0]], [[0.0, -0.1], [3.0, 0.0]], [True, False])
    np.testing.assert_allclose(pts[0], [0.0, -0.6])
    assert np.isinf(pts[1]).all()


@pytest.mark.parametrize(
    ("mover", "target", "why"),
    [
        ((1.0, 0.0), (3.0, 0.0), "the mover has passed it (foot behind the way's start)"),
        ((-1.0, 0.0), (-0.3, 0.0), "the way ends before it"),
        ((-1.5, 0.0), (3.0, 0.0), "the mover is farther than near · r_min (1.2)"),
        ((-0.8, 0.7), (3.0, 0.7), "the way passes 0.7 > 1.5 r_min from the target"),
        ((-1.0, 0.0), (-1.0, 0.0), "the mover is on its target (no way)"),
    ],
)
def test_a_parked_robot_stays_when(mover, target, why):
    """Each case fails exactly one condition: the movers but the far one are within
    near · r_min of the parked robot."""
    if "farther" not in why:
        assert np.hypot(*mover) <= KW["near"] * R
    pts = _ways([[0.0, 0.0], mover], [[0.0, 0.0], target], [True, False])
    assert np.isinf(pts).all(), why


def test_a_target_on_the_way_steps_to_the_movers_left():
    """Movers keep right (the right-hand rule), so a target on the way itself steps to the
    mover's left: up, for a mover heading +x; down for one heading −x."""
    up = _ways([[0.0, 0.0], [-1.0, 0.0]], [[0.0, 0.0], [3.0, 0.0]], [True, False])
    down = _ways([[0.0, 0.0], [1.0, 0.0]], [[0.0, 0.0], [-3.0, 0.0]], [True, False])
    np.testing.assert_allclose(up[0], [0.0, 0.6])
    np.testing.assert_allclose(down[0], [0.0, -0.6])


def test_offsets_of_several_ways_add_up_and_are_capped():
    """Two movers whose ways pass 0.1 above and 0.1 to the right of the target push it
    0.5 down and 0.5 left; with ``most`` = 1 (0.4 m) the sum is scaled back to 0.4 m."""
    x = [[0.0, 0.0], [-1.0, 0.1], [0.1, -1.0]]
    targets = [[0.0, 0.0], [3.0, 0.1], [0.1, 3.0]]
    parked = np.array([True, False, False])
    pts = give_way_points(x, targets, parked, ~parked, R, **KW)
    np.testing.assert_allclose(pts[0], [-0.5, -0.5])
    capped = give_way_points(x, targets, parked, ~parked, R, **(KW | {"most": 1.0}))
    np.testing.assert_allclose(capped[0], 0.4 * np.array([-1.0, -1.0]) / np.sqrt(2))


def test_the_rule_off_and_nobody_moving():
    x, targets = [[0.0, 0.0], [-1.0, 0.0]], [[0.0, 0.0], [3.0, 0.0]]
    parked = np.array([True, False])
    off = give_way_points(x, targets, parked, ~parked, R, **(KW | {"clear": 0.0}))
    assert np.isinf(off).all()
    still = give_way_points(x, targets, parked, np.zeros(2, dtype=bool), R, **KW)
    assert np.isinf(still).all()
    # a robot flagged both parked and moving is parked: it clears no way for itself
    both = give_way_points(x, targets, [True, True], [True, True], R, **KW)
    assert np.isinf(both).all()


@pytest.mark.parametrize(
    ("x", "targets", "parked", "err"),
    [
        ([[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]], [True], DimensionError),
        ([[0.0, 0.0]], [[0.0, 0.0], [1.0, 1.0]], [True], DimensionError),
        ([[0.0, 0.0]], [[0.0, 0.0]], [True, False], DimensionError),
        ([[np.nan, 0.0]], [[0.0, 0.0]], [True], DimensionError),
    ],
)
def test_bad_shapes_and_values_are_refused(x, targets, parked, err):
    with pytest.raises(err):
        give_way_points(x, targets, parked, np.zeros(len(parked), dtype=bool), R, **KW)


@pytest.mark.parametrize(
    "bad", [{"clear": -1.0}, {"near": np.inf}, {"most": np.nan}, {"r_min": 0.0}]
)
def test_bad_parameters_are_refused(bad):
    args = {"r_min": R} | KW | bad
    with pytest.raises(ParameterError):
        give_way_points([[0.0, 0.0]], [[0.0, 0.0]], [True], [False], **args)


def _wall(y_mover):
    """Three single robots parked on their targets 0.55 apart across x = 0 (a wall: the gaps
    are narrower than 2 r_min), and robot 4 from (−3, y) to (3, y) straight through it."""
    ys = (-0.55, 0.0, 0.55)
    positions = {i + 1: [0.0, y] for i, y in enumerate(ys)} | {4: [-3.0, y_mover]}
    groups = [{"leader": i + 1, "goal": [0.0, y]} for i, y in enumerate(ys)]
    groups.append({"leader": 4, "goal": [3.0, y_mover]})
    return _formation(groups, positions)


def _formation(groups, positions):
    """A safe-scheme formation of these groups and robots (no roundabout)."""
    return parse_formation(
        spec(
            groups,
            positions,
            horizon=20,
            r_min=R,
            avoidance={"scheme": "safe", "roundabout": False},
        )
    )


# the wall's target regions are 0.35 apart (warned: closer than r_min); they start there
@pytest.mark.filterwarnings("ignore::segsets.formation.TargetConflictWarning")
@pytest.mark.parametrize("y_mover", [0.0, 0.1])
def test_a_wall_of_parked_robots_opens_for_a_passer(monkeypatch, y_mover):
    """With the rule the middle robot steps aside, the passer walks nearly straight (6 m),
    and the parked robots are back in Ω_e; without it the passer goes round the wall (8 m,
    10 steps later). Both runs certified collision-free and segregated."""
    default = sim.GIVE_WAY
    assert default > 0  # the rule is on by default
    fm = _wall(y_mover)
    walk, done, away, out = {}, {}, {}, {}
    for gw in (default, 0.0):
        monkeypatch.setattr(sim, "GIVE_WAY", gw)
        res = sim.simulate(fm, max_steps=80)
        assert certify_safety(res.positions, res.ids, fm.r_min, ()).certified, gw
        inn = np.array([res.in_omega(k) for k in range(res.steps + 1)])
        assert inn[-1].all(), gw
        m = res.index(4)
        walk[gw] = float(np.linalg.norm(np.diff(res.positions[:, m], axis=0), axis=1).sum())
        done[gw] = next(k for k in range(res.steps + 1) if inn[k:, m].all())
        wall = [res.index(j) for j in (1, 2, 3)]
        moved = res.positions[:, wall] - res.positions[0, wall]
        away[gw] = float(np.linalg.norm(moved, axis=2).max())
        out[gw] = int((~inn[:, wall]).sum())
    assert walk[default] <= 6.2 and walk[0.0] >= 7.5
    assert done[default] + 5 <= done[0.0]
    assert away[default] > 0.5 * R and out[default] > 0  # one stepped out of Ω_e, aside
    assert out[0.0] == 0  # without the rule nobody leaves its target region


def _tracking_follower():
    """Leader 1 from (0.5, 0) to (0.5, −8), its follower 2 at its slot (0, 0), in Ω_e while
    the leader is far from its goal; leader 3 from (0, −1) straight up through that slot to
    (0, 3)."""
    return _formation(
        [
            {"leader": 1, "goal": [0.5, -8.0], "followers": [2]},
            {"leader": 3, "goal": [0.0, 3.0]},
        ],
        {1: [0.5, 0.0], 2: [0.0, 0.0], 3: [0.0, -1.0]},
    )


def test_a_follower_tracking_its_arriving_leader_gives_way_too(monkeypatch):
    """Follower 2 stands in Ω_e at its slot, on leader 3's way, while its own leader is far
    from its goal. By default (GIVE_WAY_TRACKING) it steps to the mover's left (−x) at once;
    with the session-13 rule (only robots whose leader is in Ω_e too) it keeps tracking its
    leader down into the mover. Both runs certified collision-free, every robot in Ω_e at
    the end."""
    assert sim.GIVE_WAY_TRACKING  # the default
    fm = _tracking_follower()
    first_dx = {}
    for tracking in (True, False):
        monkeypatch.setattr(sim, "GIVE_WAY_TRACKING", tracking)
        res = sim.simulate(fm, max_steps=80)
        assert certify_safety(res.positions, res.ids, fm.r_min, ()).certified, tracking
        assert res.in_omega(0)[res.index(2)] and not res.in_omega(0)[res.index(1)]  # premise
        assert res.in_omega(res.steps).all(), tracking
        f = res.index(2)
        first_dx[tracking] = float(res.positions[1, f, 0] - res.positions[0, f, 0])
    assert first_dx[True] < -0.15  # aside, to the mover's left (0.22 m here)
    assert abs(first_dx[False]) < 0.05  # straight down with its leader (0.02 m aside here)


@pytest.mark.filterwarnings("ignore::segsets.formation.TargetConflictWarning")
def test_the_paper_scheme_is_unchanged_by_the_rule(monkeypatch):
    """Only the safe scheme gives way: the paper scheme's run is the same with it on and
    off."""
    fm = _wall(0.0)
    runs = []
    for gw in (sim.GIVE_WAY, 0.0):
        monkeypatch.setattr(sim, "GIVE_WAY", gw)
        runs.append(sim.simulate(fm, avoidance="paper", max_steps=40).positions)
    np.testing.assert_array_equal(runs[0], runs[1])


if __name__ == "__main__":  # pragma: no cover
    pytest.main([__file__])

"""Formation files: the schema is enforced, slots are assigned as documented."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from segsets.formation import FormationError, load_formation, parse_formation

BASE = """
[dynamics]
h = 0.2
[constraints]
u_max = 2.5
e_max = 60.0
[sets]
lam = 0.65
rho = 0.1
[mpc]
horizon = 10
[formation]
r = 0.4
r_min = 0.4
[[groups]]
leader = 1
goal = [0.0, 0.0]
followers = [2, 3]
[[robots]]
id = 1
position = [1.0, 1.0]
Q = 15
R = 10
[[robots]]
id = 2
initial_error = [0.5, 0.1]
Q = 25
R = 10
[[robots]]
id = 3
initial_error = [-0.5, 0.0]
Q = 25
R = 10
"""


def _write(tmp_path, text):
    p = tmp_path / "f.toml"
    p.write_text(textwrap.dedent(text))
    return p


def test_paper_scenario_as_printed():
    """The paper's Sec. V-A file parses: 2 leaders, 3 followers, starts as printed errors."""
    fm = load_formation("scenarios/paper_simulation.toml")
    assert [rb.role for rb in fm.robots] == ["leader", "follower", "leader", "follower", "follower"]
    assert fm.robot(1).e0.tolist() == [20.0, 5.0]
    assert fm.horizon == 10 and fm.lam == 0.65 and fm.u_max == 2.5
    # starts read as errors put robots 2 and 4 at the same initial position (a collision at k=0)
    assert np.allclose(fm.robot(2).x0, fm.robot(4).x0)


def test_positions_reading():
    """position = x[0]: a leader's e0 = x_s − x0, a follower's e0 = x_leader[0] − x0."""
    fm = load_formation("scenarios/paper_simulation_positions.toml")
    assert fm.robot(1).e0.tolist() == [0.0, 5.0]
    assert fm.robot(5).e0.tolist() == [-5.0, 25.0]


def test_slots_on_circle_and_matching(tmp_path):
    """Two followers get opposite slots at distance r; matching follows their initial errors."""
    fm = load_formation(_write(tmp_path, BASE))
    s2, s3 = fm.robot(2).e_s, fm.robot(3).e_s
    assert math.isclose(np.linalg.norm(s2), 0.4) and math.isclose(np.linalg.norm(s3), 0.4)
    assert np.linalg.norm(s2 - s3) >= 0.4
    assert s2[0] > 0 > s3[0]  # robot 2 starts at +x, robot 3 at −x
    assert fm.robot(1).e0.tolist() == [-1.0, -1.0]


def test_too_many_followers(tmp_path):
    """7 followers cannot keep r_min = r apart on a circle of radius r (at most 6 fit)."""
    text = BASE.replace("followers = [2, 3]", "followers = [2, 3, 4, 5, 6, 7, 8]")
    for i in range(4, 9):
        text += f"\n[[robots]]\nid = {i}\ninitial_error = [0.1, 0.{i}]\nQ = 1\nR = 1\n"
    with pytest.raises(FormationError, match="at most 6 fit"):
        load_formation(_write(tmp_path, text))


@pytest.mark.parametrize(
    "edit, match",
    [
        (("h = 0.2", "h = nan"), "finite"),
        (("h = 0.2", 'h = "x"'), "expected a number"),
        (("lam = 0.65", "lam = 1.5"), r"\(0, 1\]"),
        (("rho = 0.1", "rho = -1"), "positive"),
        (("horizon = 10", "horizon = 0"), "positive integer"),
        (("u_max = 2.5", "u_max = 2.5\nbogus = 1"), "unknown key"),
        (("followers = [2, 3]", "followers = [2, 9]"), "not defined"),
        (("position = [1.0, 1.0]", "position = [1.0, 1.0, 3.0]"), "shape"),
        (("position = [1.0, 1.0]", "position = [100.0, 1.0]"), "outside the error set"),
        (("R = 10\n[[robots]]\nid = 2", "R = 0\n[[robots]]\nid = 2"), "positive definite"),
        (("[sets]", "[sets]\n[sets2]"), "unknown top-level"),
        (("[sets]", '[avoidance]\nplanning = "parallel"\n[sets]'), "avoidance.planning"),
        (("[sets]", "[avoidance]\ncommit = 0\n[sets]"), "avoidance.commit"),
        (("[sets]", "[avoidance]\ncommit = 2.5\n[sets]"), "avoidance.commit"),
        (("[sets]", "[avoidance]\ncommit = true\n[sets]"), "avoidance.commit"),
    ],
)
def test_bad_files(tmp_path, edit, match):
    """Each malformed file raises FormationError whose one-line message names the key."""
    old, new = edit
    assert old in BASE
    with pytest.raises(FormationError, match=match) as ei:
        load_formation(_write(tmp_path, BASE.replace(old, new, 1)))
    assert "\n" not in str(ei.value)


def test_avoidance_planning_key(tmp_path):
    """``[avoidance] planning`` reaches the Formation; sequential is the default."""
    assert load_formation(_write(tmp_path, BASE)).avoidance_planning == "sequential"
    text = BASE.replace("[sets]", '[avoidance]\nplanning = "simultaneous"\n[sets]', 1)
    assert load_formation(_write(tmp_path, text)).avoidance_planning == "simultaneous"


def test_avoidance_commit_key(tmp_path):
    """``[avoidance] commit`` reaches the Formation; absent, the simulator's default."""
    assert load_formation(_write(tmp_path, BASE)).avoidance_commit is None
    text = BASE.replace("[sets]", "[avoidance]\ncommit = 6\n[sets]", 1)
    assert load_formation(_write(tmp_path, text)).avoidance_commit == 6


def test_malformed_toml(tmp_path):
    with pytest.raises(FormationError, match="malformed TOML"):
        load_formation(_write(tmp_path, "[dynamics\nh = 1"))


def test_missing_file(tmp_path):
    with pytest.raises(FormationError, match="cannot read"):
        load_formation(tmp_path / "nope.toml")


def test_robot_in_no_group(tmp_path):
    text = BASE + "\n[[robots]]\nid = 9\ninitial_error = [0.0, 0.0]\nQ = 1\nR = 1\n"
    with pytest.raises(FormationError, match="belong to no group"):
        load_formation(_write(tmp_path, text))


def test_parse_requires_tables():
    with pytest.raises(FormationError, match=r"missing table \[dynamics\]"):
        parse_formation({})


def _two_leaders(goal2, *, scheme="safe", follower=False):
    """Two groups, leaders at goals (0, 0) and ``goal2`` (rho 0.1, r_min 0.4)."""
    data = {
        "dynamics": {"h": 0.2},
        "constraints": {"u_max": 2.5, "e_max": 20.0},
        "sets": {"lam": 0.65, "rho": 0.1},
        "mpc": {"horizon": 10},
        "formation": {"r": 0.5, "r_min": 0.4},
        "avoidance": {"scheme": scheme},
        "groups": [
            {"leader": 1, "goal": [0.0, 0.0], "followers": [3] if follower else []},
            {"leader": 2, "goal": list(goal2), "followers": []},
        ],
        "robots": [
            {"id": 1, "position": [0.0, 3.0], "Q": 15.0, "R": 10.0},
            {"id": 2, "position": [3.0, 3.0], "Q": 15.0, "R": 10.0},
        ]
        + ([{"id": 3, "position": [1.0, 4.0], "Q": 15.0, "R": 10.0}] if follower else []),
    }
    return parse_formation(data)


def test_target_conflicts_box_distance():
    """Two ρ-boxes (ρ = 0.1) whose centres are 0.55 apart along x come 0.35 apart: a
    conflict at r_min = 0.4; along the diagonal the same centre distance gives boxes
    0.55 − 0.2√2 ≈ 0.267 apart per the Euclidean gap of the per-axis gaps."""
    from segsets.formation import target_conflicts

    (c,) = target_conflicts(_two_leaders([0.55, 0.0]))
    assert (c.a, c.b) == (1, 2) and c.gap == pytest.approx(0.35)
    assert target_conflicts(_two_leaders([0.61, 0.0])) == []  # 0.41 apart
    d = 0.55 / math.sqrt(2)
    (c,) = target_conflicts(_two_leaders([d, d]))
    assert c.gap == pytest.approx(math.sqrt(2) * (d - 0.2))
    assert "robots 1 and 2" in c.describe(0.4) and "\n" not in c.describe(0.4)


def test_target_conflicts_follower_box_and_same_group():
    """A follower's region is a 2ρ-box around goal − e_s; its own leader never conflicts."""
    from segsets.formation import target_conflicts, target_region

    fm = _two_leaders([5.0, 0.0], follower=True)
    assert target_conflicts(fm) == []  # leader 1 and its follower 3 are 0.5 apart: one group
    f = fm.robot(3)
    centre, half = target_region(fm.groups[0].goal, f.e_s, "follower", fm.rho)
    assert half == pytest.approx(0.2)
    # put group 2's goal 0.5 from the follower's target centre: boxes 0.5 − 0.3 = 0.2 apart
    away = centre - np.asarray(fm.groups[0].goal)  # from the leader's goal to the centre
    fm2 = _two_leaders((centre + 0.5 * away / np.linalg.norm(away)).tolist(), follower=True)
    found = target_conflicts(fm2)
    assert [(c.a, c.b) for c in found] == [(2, 3)] and found[0].gap == pytest.approx(0.2)


def test_target_gap_keeps_every_box_pair_apart():
    """Centres target_gap apart in any direction give boxes >= r_min apart (both followers)."""
    from segsets.formation import target_gap

    g = target_gap(0.4, 0.1)
    for a in np.linspace(0, 2 * math.pi, 73):
        delta = g * np.array([math.cos(a), math.sin(a)])
        gap = np.linalg.norm(np.maximum(np.abs(delta) - 0.4, 0.0))  # two 2ρ-boxes
        assert gap >= 0.4 - 1e-12


def test_simulate_warns_on_conflicting_targets():
    """The safe scheme warns once (it keeps r_min, so it may not converge); off does not."""
    import warnings

    from segsets.formation import TargetConflictWarning
    from segsets.sim import simulate

    fm = _two_leaders([0.55, 0.0])
    with pytest.warns(TargetConflictWarning, match="robots 1 and 2"):
        simulate(fm, steps=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error", TargetConflictWarning)
        simulate(fm, steps=1, avoidance="off")
        simulate(_two_leaders([3.0, 0.0]), steps=1)

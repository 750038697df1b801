"""Detached followers (``segsets.sim.FOLLOWER_FAR``): a follower far from its slot heads for
its final slot instead of chasing its leader, and tracks its leader again near it."""

from __future__ import annotations

import numpy as np
import pytest
from _formations import spec

import segsets.sim as sim
from segsets.avoidance import certify_safety
from segsets.formation import parse_formation


def _pair(follower_start):
    """Leader 1 from the origin to (6, 0); follower 2 starts at ``follower_start``."""
    return parse_formation(
        spec(
            [{"leader": 1, "goal": [6.0, 0.0], "followers": [2]}],
            {1: [0.0, 0.0], 2: follower_start},
            horizon=20,
            avoidance={"scheme": "safe"},
        )
    )


def _final_gap(res):
    """The follower's distance from its final slot (its leader's goal − e_s), per state."""
    i = res.index(2)
    final = res.goals[i] - res.e_s[i]
    return np.linalg.norm(res.positions[:, i] - final, axis=1)


def test_a_follower_ahead_of_its_leader_goes_straight_to_its_final_slot(monkeypatch):
    """Started 3.9 m from its final slot and 8.5 m from its leader: it goes nearly straight
    to the final slot and never moves away from it; with the rule off (FOLLOWER_FAR = 0) it
    tracks its leader's predicted path and goes round by it (1.5 m farther here). Both runs
    end in Ω_e, certified collision-free."""
    default = sim.FOLLOWER_FAR
    assert default > 0  # the rule is on by default
    fm = _pair((8.0, 3.0))
    gaps, paths = {}, {}
    for far in (default, 0.0):
        monkeypatch.setattr(sim, "FOLLOWER_FAR", far)
        res = sim.simulate(fm, max_steps=80)
        assert certify_safety(res.positions, res.ids, fm.r_min, ()).certified
        assert res.in_omega(res.steps).all(), far
        gaps[far] = _final_gap(res)
        walk = np.diff(res.positions[:, res.index(2)], axis=0)
        paths[far] = float(np.linalg.norm(walk, axis=1).sum())
    start = gaps[0.0][0]
    assert np.all(np.diff(gaps[default]) <= 0.05)  # closes in (a static aim: no overshoot)
    assert paths[default] <= start + 0.3  # nearly the straight way
    assert paths[0.0] > start + 1.0  # the way round by the leader


def test_detached_followers_counts_from_the_slot_in_r_min(monkeypatch):
    monkeypatch.setattr(sim, "FOLLOWER_FAR", 4.0)
    e_s = np.array([[0.5, 0.0]] * 3)
    e = e_s + np.array([[1.6, 0.0], [1.61, 0.0], [9.0, 0.0]])
    lead = np.array([False, False, True])
    assert sim.detached_followers(e, e_s, lead, 0.4).tolist() == [False, True, False]
    monkeypatch.setattr(sim, "FOLLOWER_FAR", 0.0)  # the rule off: no follower is detached
    assert sim.detached_followers(e, e_s, lead, 0.4).tolist() == [False, False, False]


def test_the_paper_scheme_is_unchanged_by_the_rule(monkeypatch):
    """Only the safe scheme detaches followers: the paper scheme's run is the same with the
    rule on and off."""
    fm = _pair((6.0, 1.0))
    runs = []
    for far in (4.0, 0.0):
        monkeypatch.setattr(sim, "FOLLOWER_FAR", far)
        runs.append(sim.simulate(fm, avoidance="paper", max_steps=60).positions)
    np.testing.assert_array_equal(runs[0], runs[1])


if __name__ == "__main__":  # pragma: no cover
    pytest.main([__file__])

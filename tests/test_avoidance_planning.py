"""The safe scheme's two planning rules on the case that separates them: a leader pushing its
own follower ahead of it (the follower's slot lies on the leader's way)."""

from __future__ import annotations

import pytest
from _formations import spec

from segsets.avoidance import certify_safety
from segsets.formation import parse_formation
from segsets.metrics import evaluate
from segsets.sim import simulate


def _tandem(planning: str):
    # the slot e_s = (0.5, 0) puts the follower at x_leader − e_s: ahead, on the way
    return parse_formation(
        spec(
            [{"leader": 1, "goal": [-5.0, 0.0], "followers": [2]}],
            {1: [0.0, 0.0], 2: [-0.5, 0.0]},
            horizon=12,
            avoidance={"scheme": "safe", "planning": planning},
        )
    )


@pytest.fixture(scope="module")
def runs():
    """Both planning rules, the follower not giving way to its arriving leader
    (``GIVE_WAY_TRACKING = False``): with it the follower steps off its leader's way and
    both rules take 14–16 steps, so the runs would no longer compare the rules alone."""
    import segsets.sim as sim

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sim, "GIVE_WAY_TRACKING", False)
        return {p: simulate(_tandem(p), max_steps=150) for p in ("sequential", "simultaneous")}


def test_a_follower_in_its_arriving_leaders_way_steps_aside(runs):
    """By default (GIVE_WAY_TRACKING) the follower, in Ω_e at its slot ahead of its leader,
    gives way: under the split rule the leader is then in Ω_e in under half the steps it
    needs when the follower does not (measured: 16 against 70)."""
    res = simulate(_tandem("simultaneous"), max_steps=150)
    assert certify_safety(res.positions, res.ids, 0.4, ()).certified
    default = evaluate(res).leaders_omega
    pinned = evaluate(runs["simultaneous"]).leaders_omega
    assert default is not None and pinned is not None
    assert default <= 0.5 * pinned, (default, pinned)


def test_both_rules_are_certified_and_converge(runs):
    for res in runs.values():
        assert certify_safety(res.positions, res.ids, 0.4, ()).certified
        assert evaluate(res).all_converged


def test_sequential_planning_lets_the_leader_push_its_follower_at_speed(runs):
    """The split rule gives each robot half the gap's slack per replan, so the pair creeps;
    sequential planning gives the leader all of it (measured: 33 against 70 steps)."""
    seq = evaluate(runs["sequential"]).leaders_omega
    sim_ = evaluate(runs["simultaneous"]).leaders_omega
    assert seq is not None and sim_ is not None
    assert seq <= 0.6 * sim_, (seq, sim_)


def test_commit_key_reaches_the_rows(monkeypatch):
    """``[avoidance] commit`` is the N_c of every safe row and committed trajectory (capped at
    the horizon), and the right-hand rule's bias is PASS_RIGHT; the default is
    segsets.sim.SAFE_COMMIT."""
    from dataclasses import replace

    import segsets.sim as sim

    seen: list[tuple[int | None, float]] = []
    real = sim.safe_rows

    def spy(*a, **kw):
        seen.append((kw.get("commit"), kw.get("bias", 0.0)))
        return real(*a, **kw)

    monkeypatch.setattr(sim, "safe_rows", spy)
    fm = _tandem("sequential")  # horizon 12
    for commit, want in ((None, sim.SAFE_COMMIT), (7, 7), (99, 12)):
        seen.clear()
        sim.simulate(replace(fm, avoidance_commit=commit), steps=2)
        assert {c for c, _ in seen} == {want}, commit
        assert {b for _, b in seen} == {sim.PASS_RIGHT}

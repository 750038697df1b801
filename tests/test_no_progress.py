"""segsets.metrics.no_progress: the issue's deadlock ("no progress over a window while outside
Ω"), measured after the run from the logged errors."""

from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import segsets.sim as sim
from segsets.errors import ParameterError
from segsets.metrics import NoProgress, no_progress

W = 8  # the window used below (the simulator's default, checked in the first test)
R_MIN = 0.4


def _run(dist: list[list[float]], *, relocations=()) -> SimpleNamespace:
    """A logged run whose robot ``i`` is ``dist[i][k]`` from its steady error (along x) at
    state ``k``; Ω_e: within 0.1 of it."""
    d = np.array(dist, dtype=float).T  # (T+1, n)
    errors = np.stack([d, np.zeros_like(d)], axis=2)
    return SimpleNamespace(
        errors=errors,
        e_s=np.zeros((d.shape[1], 2)),
        r_min=R_MIN,
        ids=np.arange(1, d.shape[1] + 1),
        perturbations=tuple(SimpleNamespace(step=s, robot=r) for s, r in relocations),
        in_omega=lambda k, tol: np.abs(d[k]) < 0.1,
    )


def test_the_window_and_gain_are_the_simulators_deadlock_test():
    assert sim.DEADLOCK_WINDOW == W
    run = _run([[5.0] * 20])
    assert no_progress(run) == no_progress(run, window=W, gain=sim.DEADLOCK_MOVE)


def test_a_robot_that_stops_outside_omega_for_a_while():
    """Worked by hand: 10, 9, …, 5 at states 0–5, then 5 until state 20, then 4, 3, …, 0.
    State k is flagged when d[k−8] − d[k] < 0.02: first at 13 (d[5] = d[13] = 5; at 12,
    d[4] − d[12] = 1), last at 20 (d[12] = d[20] = 5; at 21, d[13] − d[21] = 1)."""
    d = [10.0 - k for k in range(6)] + [5.0] * 15 + [4.0, 3.0, 2.0, 1.0, 0.0]
    assert d[20] == 5.0 and d[21] == 4.0
    assert no_progress(_run([d])) == (NoProgress(robot=1, first=13, last=20),)
    assert no_progress(_run([d]))[0].steps == 8


def test_progress_standing_still_in_omega_and_creeping_in():
    """Closing in is progress; standing in Ω_e is not a lack of it; creeping in at less than
    0.02 per 8 steps is (from state 8 to the end)."""
    T = 30
    closing = list(np.linspace(3.0, 0.0, T + 1))
    inside = [0.05] * (T + 1)
    creeping = [2.0 - 0.001 * k for k in range(T + 1)]
    found = no_progress(_run([closing, inside, creeping]))
    assert found == (NoProgress(robot=3, first=W, last=T),)


def test_a_relocation_is_not_a_lack_of_progress():
    """A robot closing in at 0.5 a step, thrown back to where it started at state 10, and
    closing in again: the windows that hold the jump (states 10–17) would show no progress;
    they are skipped."""
    d = [12.0 - 0.5 * k for k in range(10)] + [12.0 - 0.5 * (k - 10) for k in range(10, 30)]
    assert no_progress(_run([d])) == (NoProgress(robot=1, first=10, last=17),)
    assert no_progress(_run([d], relocations=[(10, 1)])) == ()


def test_bad_window_or_gain_is_one_clear_error():
    for kw in ({"window": 0}, {"gain": -1.0}, {"gain": float("nan")}):
        with pytest.raises(ParameterError, match="no_progress"):
            no_progress(_run([[1.0] * 10]), **kw)


def test_every_reported_deadlock_lies_in_a_stretch_without_progress(monkeypatch):
    """The simulator's deadlock test (outside Ω_e, neither moved nor came closer) implies
    this one (outside Ω_e, did not come closer), so every deadlock event of a run lies in a
    stretch that no_progress reports for that robot. Kept formation (benchmarks/
    avoidance.py --layout uniform, 19 robots, formation 8; tests/test_deadlock.py), escaping
    only on reported deadlocks so that one is reported (premise), and with followers that
    always track their leader (``FOLLOWER_FAR = 0``) and parked robots that stay
    (``GIVE_WAY = 0``): with detached followers (the default since session 12) or giving
    way (since session 13), this formation does not jam at all."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from avoidance import random_formation

    monkeypatch.setattr(sim, "STALL_WINDOW", 0)
    monkeypatch.setattr(sim, "FOLLOWER_FAR", 0.0)
    monkeypatch.setattr(sim, "GIVE_WAY", 0.0)
    fm, sets = random_formation(19, 8, "uniform")
    res = sim.simulate(fm, sets=sets, avoidance="safe", max_steps=120)
    events = [e for e in res.events if e.kind == "deadlock"]
    assert events, "the premise: a deadlock is reported"
    stretches = no_progress(res)
    for e in events:
        assert any(s.robot == e.robot and s.first <= e.step <= s.last for s in stretches), e
    off = sim.simulate(fm, sets=sets, avoidance="off", max_steps=120)
    assert no_progress(off) == ()  # without avoidance nobody waits on this formation

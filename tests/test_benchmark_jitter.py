"""``benchmarks/avoidance.py``'s formations under ``jitter``: the same formation, with every
start moved by at most the jitter, and nothing else changed."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest


def _generator():
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from avoidance import random_formation

    return random_formation


def _starts_goals(fm):
    starts = np.array([r.x0 for r in fm.robots])
    goals = np.array([g.goal for g in fm.groups])
    return starts, goals


@pytest.mark.parametrize("layout", ["reflect", "uniform"])
def test_jitter_moves_only_the_starts_and_only_by_eps(layout):
    eps = 1e-6
    random_formation = _generator()
    base, _ = random_formation(12, 5, layout)
    same, _ = random_formation(12, 5, layout, jitter=0.0, jitter_seed=3)
    a, _ = random_formation(12, 5, layout, jitter=eps, jitter_seed=1)
    b, _ = random_formation(12, 5, layout, jitter=eps, jitter_seed=2)
    s0, g0 = _starts_goals(base)
    np.testing.assert_array_equal(_starts_goals(same)[0], s0)  # no jitter: the formation
    for fm in (a, b):
        s, g = _starts_goals(fm)
        np.testing.assert_array_equal(g, g0)  # goals and groups as without jitter
        assert [gr.followers for gr in fm.groups] == [gr.followers for gr in base.groups]
        assert 0 < np.abs(s - s0).max() <= eps
    assert not np.array_equal(_starts_goals(a)[0], _starts_goals(b)[0])  # seeds differ


def _sweep():
    _generator()
    import avoidance_sweep

    return avoidance_sweep


def test_sweep_repeats_runs_every_formation_at_each_jitter_seed(capsys):
    main = _sweep().main
    argv = ["--set", "small", "--first", "1", "--layouts", "uniform", "--steps", "40"]
    assert main([*argv, "--jobs", "1", "--jitter", "1e-3", "--repeats", "2"]) == 0
    out = capsys.readouterr().out
    assert "n =   5 (jitter seed 0)" in out and "n =   5 (jitter seed 1)" in out
    assert "per-seed medians" in out and "(2 seeds)" in out


@pytest.mark.parametrize(
    ("extra", "said"),
    [
        (["--repeats", "2"], "--repeats: expected 1, or more with --jitter > 0, got 2"),
        (["--repeats", "0", "--jitter", "1e-3"], "--repeats: expected 1"),
        (["--jitter", "nan"], "--jitter: expected a non-negative number, got nan"),
        (["--give-way", "-2"], "--give-way: expected a non-negative number, got -2.0"),
        (["--follower-far", "inf"], "--follower-far: expected a non-negative number, got inf"),
        (["--escape-from-contact", "2"], "--escape-from-contact: invalid choice"),
    ],
)
def test_sweep_refuses_repeats_without_jitter_and_bad_jitter(extra, said, capsys):
    with pytest.raises(SystemExit) as err:
        _sweep().main(["--set", "small", *extra])
    assert err.value.code == 2
    assert said in capsys.readouterr().err

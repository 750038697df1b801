"""The one-query detection of segsets.collision.detect against the per-step, per-pair code
it replaced (kept here verbatim as the reference), on random formations.

The formations are dense on purpose (robots packed at about r_min, paths that cross, some
points repeated exactly, some pairs at exactly r_min apart, which is not a conflict), so
that most robots detect something and first-conflict steps vary.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from segsets.collision import Detection, _array, _close_pairs, _positive, detect


def reference_detect(paths, r_min):
    """The pre-vectorisation segsets.collision.detect (one k-d tree per step)."""
    P = _array("paths", paths, "an array of shape (n_robots, N+1, d) with N >= 1", 3)
    r = _positive("r_min", r_min)
    n = P.shape[0]
    found: list[Detection] = []
    pending = np.ones(n, dtype=bool)
    for step in range(1, P.shape[1]):
        if not pending.any():
            break
        pts = P[:, step]
        pairs, dist = _close_pairs(pts, r)
        hit: list[tuple[int, int, float]] = []
        for (a, b), dab in zip(pairs.tolist(), dist.tolist()):
            if pending[a]:
                hit.append((a, b, dab))
            if pending[b]:
                hit.append((b, a, dab))
        for a, b, dab in hit:
            found.append(Detection(a, b, step, dab, tuple(pts[a].tolist()), tuple(pts[b].tolist())))
        for a, _, _ in hit:
            pending[a] = False
    found.sort(key=lambda h: (h.robot, h.neighbour))
    return found


def random_paths(rng, n, N, d=2, r=0.4):
    """``n`` robots on straight paths of ``N`` steps, packed at about ``r`` (``n >= 4``)."""
    side = math.sqrt(n) * r * 1.2
    x0 = rng.uniform(0, side, size=(n, d))
    v = rng.normal(0, 0.5 * r, size=(n, d))
    t = np.arange(N + 1)[None, :, None]
    P = x0[:, None, :] + v[:, None, :] * t
    # exact repeats and exact r apart, which the tree's slack must not turn into conflicts
    j = min(3, N)
    P[1, j] = P[0, j]
    P[2, 1] = P[3, 1] + np.eye(d)[0] * r
    return P


@pytest.mark.parametrize("seed", range(8))
def test_same_detections_as_the_per_pair_code(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 120))
    N = int(rng.integers(1, 12))
    d = 2 if seed % 4 else 3
    P = random_paths(rng, n, N, d=d)
    new, old = detect(P, 0.4), reference_detect(P, 0.4)
    assert new == old
    # the premise: these formations do detect, at several first-conflict steps
    assert len(old) >= 2
    if N >= 4:
        assert len({h.step for h in old}) >= 2 or len(old) >= n // 2


def test_premise_share_of_robots_detecting():
    """Across the draws above most robots detect something (the comparison is not vacuous)."""
    total = hits = 0
    for seed in range(8):
        rng = np.random.default_rng(seed)
        n, N = int(rng.integers(5, 120)), int(rng.integers(1, 12))
        P = random_paths(rng, n, N, d=2 if seed % 4 else 3)
        total += n
        hits += len({h.robot for h in reference_detect(P, 0.4)})
    assert hits >= 0.3 * total


def test_edge_cases_agree():
    one = np.zeros((1, 4, 2))
    assert detect(one, 0.4) == reference_detect(one, 0.4) == []
    far = np.stack([np.zeros((3, 2)), np.full((3, 2), 10.0)])
    assert detect(far, 0.4) == reference_detect(far, 0.4) == []
    same = np.zeros((3, 3, 2))  # every robot on one point at every step
    assert detect(same, 0.4) == reference_detect(same, 0.4)
    assert {(h.robot, h.neighbour, h.step) for h in detect(same, 0.4)} == {
        (a, b, 1) for a in range(3) for b in range(3) if a != b
    }

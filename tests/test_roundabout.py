"""The roundabout rule (``[avoidance] roundabout``): its geometry, its scenario key, and what
it does in closed loop on a ring swapping sides (the safety claim with it on is part of
``verification/test_safe_avoidance.py``)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from _formations import spec
from hypothesis import assume, event, example, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point

import segsets.sim
from segsets.avoidance import (
    ROUNDABOUT_ENTER,
    certify_safety,
    crossing_count,
    roundabout_point,
)
from segsets.errors import DimensionError, ParameterError
from segsets.formation import FormationError, parse_formation
from segsets.metrics import evaluate
from segsets.sim import ROUNDABOUT_KAPPA, simulate

_coord = st.floats(-5.0, 5.0, allow_nan=False)
_COVERAGE = {"examples": 0, "routed": 0, "arc": 0}


@st.composite
def _ways(draw):
    """A robot, its target and the disc's radius. The target is mostly across the centre (a
    scaled reflection plus noise), sometimes anywhere; the radius is mostly 0.3–0.95 times
    the nearer of the robot's and the target's distances from the centre (both outside the
    disc), sometimes any in [0.2, 3] (either may lie inside). With the radius always drawn
    from [0.2, 3], independently of the ways, the premise below (a share routed) rested on
    which examples a seed happened to draw: at 30 examples 19 of 80 random seeds fell
    below it (the derandomised one passed)."""
    p = np.array([draw(_coord), draw(_coord)])
    if draw(st.booleans()) or draw(st.booleans()):
        g = -draw(st.floats(0.3, 2.0)) * p + np.array([draw(_noise), draw(_noise)])
    else:
        g = np.array([draw(_coord), draw(_coord)])
    near = min(float(np.linalg.norm(p)), float(np.linalg.norm(g)))
    if near > 0.2 and (draw(st.booleans()) or draw(st.booleans())):
        a = draw(st.floats(0.3, 0.95)) * near
    else:
        a = draw(st.floats(0.2, 3.0))
    return p, g, a


_noise = st.floats(-1.0, 1.0, allow_nan=False)


# pure geometry, so it draws at least 200 examples whatever the profile: over 80 random
# seeds the share routed fell to 0.10 at 30 examples (9 seeds below the premise's 0.2), and
# to 0.24 at 200 (median 0.39)
@settings(max_examples=max(200, settings.default.max_examples))
@given(_ways(), st.floats(0.05, 8.0))
# on the arc (tangent √3 < L = 2): kept so the premise below does not rest on which examples
# a hypothesis version happens to draw (6.155 drew none on the arc, 6.177 some)
@example((np.array([2.0, 0.0]), np.array([-2.0, 0.0]), 1.0), 2.0)
def test_the_point_lies_on_the_anticlockwise_way_around_the_disc(way, L):
    """Where the rule routes: the point is never inside the disc, it is ``L`` from the robot
    when on the first tangent and on the circle otherwise, and it is reached turning
    anticlockwise about the centre (premise: a stated share of examples is routed, and
    some reach the arc; next test)."""
    p, g, a = way
    c = np.zeros(2)
    w = roundabout_point(p, g, c, a, L)
    _COVERAGE["examples"] += 1
    seg = g - p
    t = float(np.clip(-p @ seg / max(float(seg @ seg), 1e-300), 0.0, 1.0))
    crosses = float(np.linalg.norm(p + t * seg)) < ROUNDABOUT_ENTER * a
    outside = np.linalg.norm(p) >= ROUNDABOUT_ENTER * a and np.linalg.norm(g) > a
    if not (crosses and outside):
        assert w is None
        event("not routed")
        return
    d = max(float(np.linalg.norm(p)), a)
    tangent = math.sqrt(d * d - a * a)
    if w is None:  # only when the lookahead reaches the target
        event("routed: target within reach")
        assert L > tangent
        return
    _COVERAGE["routed"] += 1
    assert np.linalg.norm(w) >= a * (1 - 1e-9)
    if L <= tangent:
        event("routed: on the tangent")
        assert np.linalg.norm(w - p) == pytest.approx(L, rel=1e-9)
        # anticlockwise: the point is to the left of the ray from the centre through p
        assert p[0] * w[1] - p[1] * w[0] > -1e-9
    elif np.linalg.norm(w) <= a * (1 + 1e-9):
        event("routed: on the arc")
        _COVERAGE["arc"] += 1
    else:  # on the last tangent: within L of p, and the target lies straight on from it
        event("routed: on the last tangent")
        assert np.linalg.norm(w - p) <= L * (1 + 1e-9)
        assert np.linalg.norm(w - g) < np.linalg.norm(p - g) + L


def test_geometry_property_reached_its_premise():
    """At least 20 % of the examples were routed and some reached the arc."""
    if _COVERAGE["examples"] == 0:
        test_the_point_lies_on_the_anticlockwise_way_around_the_disc()
    assert _COVERAGE["routed"] >= 0.2 * _COVERAGE["examples"], _COVERAGE
    assert _COVERAGE["arc"] > 0, _COVERAGE


def test_the_way_around_the_unit_disc():
    """A robot at (2, 0) crossing to (−2, 0) around the unit disc: the tangent √3 to the
    circle at 60°, the arc to 120°, the tangent √3 to the target; past the whole way
    (2√3 + π/3) the point is None (head for the target)."""
    p, g, c = [2.0, 0.0], [-2.0, 0.0], [0.0, 0.0]
    s3 = math.sqrt(3)
    top = roundabout_point(p, g, c, 1.0, s3 + math.pi / 6)  # half-way round the arc
    assert top is not None
    np.testing.assert_allclose(top, [0.0, 1.0], atol=1e-12)
    leaving = roundabout_point(p, g, c, 1.0, s3 + math.pi / 3 + s3 / 2)
    assert leaving is not None  # half-way down the last tangent
    np.testing.assert_allclose(leaving, (np.array([-0.5, s3 / 2]) + g) / 2, atol=1e-12)
    assert roundabout_point(p, g, c, 1.0, 2 * s3 + math.pi / 3 + 1e-6) is None
    # a target inside the disc, a robot deep inside it, radius 0: no routing
    assert roundabout_point(p, [0.1, 0.0], c, 1.0, 0.5) is None
    assert roundabout_point([0.5, 0.0], g, c, 1.0, 0.5) is None
    assert roundabout_point(p, g, c, 0.0, 0.5) is None


def _ring_data(roundabout, n: int = 6) -> dict:
    """Six robots on a circle of radius 2, each going to its antipode (through the centre);
    ``roundabout=None``: no key (the default)."""
    ang = 2 * math.pi * np.arange(n) / n + 0.1
    starts = [2.0 * np.array([math.cos(a), math.sin(a)]) for a in ang]
    return spec(
        [{"leader": i + 1, "goal": (-s).tolist()} for i, s in enumerate(starts)],
        {i + 1: s.tolist() for i, s in enumerate(starts)},
        horizon=12,
        r=0.4,
        avoidance={"scheme": "safe"} | ({} if roundabout is None else {"roundabout": roundabout}),
    )


def _ring(roundabout):
    return parse_formation(_ring_data(roundabout))


def _centroid() -> tuple[float, float]:
    """The starts' and goals' centroid, computed as "auto" does (≈ 0, not exactly)."""
    fm = _ring(None)
    pts = [rb.x0 for rb in fm.robots] + [g.goal for g in fm.groups]
    c = np.vstack(pts).mean(axis=0)
    return (float(c[0]), float(c[1]))


@pytest.fixture(scope="module")
def ring_runs():
    return {rb: simulate(_ring(rb), max_steps=150) for rb in (False, "auto", _centroid())}


def test_a_ring_swapping_sides_goes_round_the_centre(ring_runs):
    """Six robots crossing through the centre: with the roundabout every robot keeps clear
    of the centre (its disc has radius ROUNDABOUT_KAPPA·2; a robot heads for its target again once
    the straight way clears 0.9 of it, and pair rows press it inward), without it they pass
    close by; both runs are certified and converge.
    "auto" finds the centre the starts and goals share, so it equals the explicit one."""
    auto, explicit = ring_runs["auto"], ring_runs[_centroid()]
    np.testing.assert_array_equal(auto.positions, explicit.positions)
    for rb, res in ring_runs.items():
        assert certify_safety(res.positions, res.ids, 0.4, ()).certified, rb
        assert evaluate(res).all_converged, rb
    least = {
        rb: float(np.linalg.norm(res.positions, axis=2).min()) for rb, res in ring_runs.items()
    }
    disc = ROUNDABOUT_KAPPA * 2.0  # every robot starts and ends 2 from the centre
    assert least["auto"] >= 0.4 * disc, least
    assert least[False] < 0.3, least


def _small_disc():
    """Robot 1 from (3, 0.1) to (−0.5, 0.1), its way 0.1 from the roundabout's centre (0, 0)
    and its target 0.51 from it: its disc has radius 0.25 < r_min. Robot 2 from (0.3, −3) to
    (0, 3), its disc 1.5."""
    return parse_formation(
        spec(
            [{"leader": 1, "goal": [-0.5, 0.1]}, {"leader": 2, "goal": [0.0, 3.0]}],
            {1: [3.0, 0.1], 2: [0.3, -3.0]},
            horizon=12,
            r=0.4,
            avoidance={"scheme": "safe", "roundabout": [0.0, 0.0]},
        )
    )


@pytest.mark.parametrize("least", [1.0, 0.0])
def test_a_robot_with_a_disc_below_r_min_heads_for_its_target(monkeypatch, least):
    """ROUNDABOUT_MIN: a robot whose disc is smaller than ROUNDABOUT_MIN·r_min is not
    routed. Its lookahead was the disc's radius, 0.25 m here, and routed it crawls: 0.6 m in
    its first 4 steps against 1.9 m straight. Robot 2's disc is large: routed either way.
    Both runs are certified and converge."""
    assert segsets.sim.ROUNDABOUT_MIN == 0.0  # the default: off (README, session 16)
    monkeypatch.setattr(segsets.sim, "ROUNDABOUT_MIN", least)
    fm = _small_disc()
    seen = []
    routed = segsets.sim.roundabout_point

    def spy(p, *args):
        seen.append(np.array(p, dtype=float))
        return routed(p, *args)

    monkeypatch.setattr(segsets.sim, "roundabout_point", spy)
    res = simulate(fm, max_steps=60)
    assert certify_safety(res.positions, res.ids, 0.4, ()).certified
    assert evaluate(res).all_converged
    calls = {}
    for rid in (1, 2):
        trace = res.positions[: res.steps, res.index(rid)]
        calls[rid] = sum(any(np.array_equal(q, t) for t in trace) for q in seen)
    assert calls[2] > 0  # the premise: the roundabout is open and routes robot 2
    moved = float(np.linalg.norm(res.positions[4, res.index(1)] - res.positions[0, res.index(1)]))
    if least:
        assert calls[1] == 0 and moved > 1.5
    else:
        assert calls[1] > 0 and moved < 1.0


def test_roundabout_acts_only_under_the_safe_scheme():
    """Under "paper" or "off" the key changes nothing."""
    for scheme in ("paper", "off"):
        with_key = simulate(replace(_ring("auto"), avoidance=scheme), steps=20)
        without = simulate(replace(_ring(False), avoidance=scheme), steps=20)
        np.testing.assert_array_equal(with_key.positions, without.positions)


@pytest.mark.parametrize(
    ("value", "want"),
    [
        (None, "crowded"),  # no key: the default
        (False, None),
        ("auto", "auto"),
        ("crowded", "crowded"),
        ([1.0, -2.0], (1.0, -2.0)),
    ],
)
def test_roundabout_key(value, want):
    assert _ring(value).avoidance_roundabout == want


@pytest.mark.parametrize(
    ("value", "match"),
    [
        ("yes", 'expected "auto", "crowded", false or a centre'),
        (True, 'expected "auto", "crowded", false or a centre'),
        ([1.0], r"expected shape \(2,\)"),
        ([1.0, float("nan")], "finite"),
        ([True, False], 'expected "auto", "crowded", false or a centre'),
        (3.0, 'expected "auto", "crowded", false or a centre'),
    ],
)
def test_bad_roundabout_key_is_one_clear_error(value, match):
    with pytest.raises(FormationError, match=match):
        _ring(value)


# ----------------------------------------------------------------- "crowded": when it opens

_CROSSING = {"examples": 0, "some": 0}


# cheap, so at least 200 examples whatever the profile: over 60 random seeds at 30 the share
# with some ways counted and some not fell to 0.13 (6 seeds below the premise's 0.3); over
# 40 at 200, to 0.33 (median 0.52)
@settings(max_examples=max(200, settings.default.max_examples))
@given(
    st.lists(st.tuples(_coord, _coord, _coord, _coord), min_size=1, max_size=12),
    st.tuples(_noise, _noise),
    st.floats(0.1, 3.0),
)
# found over random seeds (session 15): a way 2.3e-205 long through the centre, which
# shapely measured at distance inf; crossing_count counts it (distance 0)
@example([(0.0, 0.0, 0.0, 2.285649772088513e-205)], (0.0, 0.0), 1.0)
def test_crossing_count_agrees_with_shapely(ways, centre, within):
    """crossing_count counts the segments start→target that pass within ``within`` of the
    centre: the same count as shapely's point–segment distance (away from ties; premise: a
    stated share of examples counts some ways and leaves others out, next test)."""
    starts = np.array([w[:2] for w in ways])
    targets = np.array([w[2:] for w in ways])
    # a way of zero length (its squared length may underflow: GEOS then says inf) is its
    # start point
    dist = [
        LineString([s, t]).distance(Point(centre))
        if LineString([s, t]).length > 0
        else Point(s).distance(Point(centre))
        for s, t in zip(starts, targets, strict=True)
    ]
    assume(all(abs(d - within) > 1e-9 for d in dist))
    want = sum(d < within for d in dist)
    _CROSSING["examples"] += 1
    if 0 < want < len(ways):
        _CROSSING["some"] += 1
        event("some ways counted, some not")
    assert crossing_count(starts, targets, centre, within) == want


def test_crossing_property_reached_its_premise():
    """At least 30 % of the examples counted some ways and left others out."""
    if _CROSSING["examples"] == 0:
        test_crossing_count_agrees_with_shapely()
    assert _CROSSING["some"] >= 0.3 * _CROSSING["examples"], _CROSSING


def test_crossing_count_refuses_bad_input():
    with pytest.raises(DimensionError, match="do not match"):
        crossing_count(np.zeros((3, 2)), np.zeros((2, 2)), [0.0, 0.0], 1.0)
    with pytest.raises(DimensionError, match="finite"):
        crossing_count([[0.0, float("nan")]], [[1.0, 1.0]], [0.0, 0.0], 1.0)
    for within in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ParameterError, match="within"):
            crossing_count([[0.0, 0.0]], [[1.0, 1.0]], [0.0, 0.0], within)


def test_crowded_opens_the_roundabout_only_where_enough_ways_meet(ring_runs, monkeypatch):
    """The six-robot ring: all six ways pass through the centre, fewer than
    ROUNDABOUT_CROWD, so "crowded" runs exactly as without a roundabout; with the threshold
    at six (injected) it runs exactly as "auto". The result says which centre was used."""
    assert segsets.sim.ROUNDABOUT_CROWD > 6
    assert (
        crossing_count(
            [rb.x0 for rb in _ring(None).robots],
            [g.goal for g in _ring(None).groups],
            _centroid(),
            segsets.sim.ROUNDABOUT_NEAR * 0.4,
        )
        == 6
    )
    closed = simulate(_ring("crowded"), max_steps=150)
    assert closed.roundabout is None and ring_runs[False].roundabout is None
    np.testing.assert_array_equal(closed.positions, ring_runs[False].positions)
    monkeypatch.setattr(segsets.sim, "ROUNDABOUT_CROWD", 6)
    opened = simulate(_ring("crowded"), max_steps=150)
    np.testing.assert_array_equal(opened.positions, ring_runs["auto"].positions)
    assert opened.roundabout == pytest.approx(_centroid())
    monkeypatch.setattr(segsets.sim, "ROUNDABOUT_CROWD", 7)
    assert simulate(_ring("crowded"), steps=1).roundabout is None

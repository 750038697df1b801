"""Tests of segsets.metrics: each definition against a brute-force or closed-form value."""

from __future__ import annotations

import doctest
import itertools
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import segsets.metrics as metrics_module
from segsets import Polytope
from segsets.errors import DimensionError, ParameterError
from segsets.formation import parse_formation
from segsets.metrics import (
    collision_instances,
    convergence_step,
    evaluate,
    first_stay,
    min_pair_distance,
    predicted_collision_instances,
    rms_profile,
)
from segsets.sim import Perturbation, simulate


def test_doctests():
    assert doctest.testmod(metrics_module, optionflags=doctest.ELLIPSIS).failed == 0


@given(st.lists(st.booleans(), min_size=1, max_size=30))
def test_first_stay_definition(flags):
    """first_stay = min k with flags[k:] all True; None when the last flag is False."""
    a = np.array(flags)
    expect = next((k for k in range(len(a)) if a[k:].all()), None)
    assert first_stay(a) == expect


def test_convergence_restarts_after_leaving():
    box = Polytope.cube(2, 1.0)
    E = np.array([[2.0, 0.0], [0.5, 0.0], [0.0, 0.0], [1.5, 0.0], [0.9, 0.9], [0.0, 0.2]])
    assert convergence_step(E, box) == 4
    assert convergence_step(E[:4], box) is None
    assert convergence_step(np.array([[1.0 + 5e-8, 0.0]]), box) == 0  # permissive tol
    assert convergence_step(np.array([[1.0 + 5e-8, 0.0]]), box, tol=0.0) is None
    with pytest.raises(DimensionError):
        convergence_step(np.zeros((3, 3)), box)


def test_rms_profile_closed_form():
    u = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0], [0.0, 0.0]])
    v, a = rms_profile(u, 0.5)
    assert v == pytest.approx(math.sqrt(3 / 4))
    # differences (−1, 1), (0, 0), (0, −1), over h = 0.5: squared norms 8, 0, 4
    assert a == pytest.approx(math.sqrt(12 / 3))
    v1, a1 = rms_profile(u[:1], 0.5)
    assert v1 == 1.0 and math.isnan(a1)
    with pytest.raises(ParameterError, match="h: expected a positive sampling time"):
        rms_profile(u, 0.0)
    with pytest.raises(DimensionError, match="h: expected a positive sampling time"):
        rms_profile(u, math.nan)


positions = hnp.arrays(
    float,
    st.tuples(st.integers(1, 4), st.integers(2, 6), st.just(2)),
    elements=st.floats(-2.0, 2.0),
)


def _brute(P: np.ndarray, r: float) -> int:
    return sum(
        1
        for k in range(P.shape[0])
        for i, j in itertools.combinations(range(P.shape[1]), 2)
        if math.dist(P[k, i], P[k, j]) < r
    )


@settings(max_examples=60, deadline=None)
@given(positions, st.floats(0.1, 2.0))
def test_collision_instances_match_brute_force(P, r):
    """N_c actual = number of (state, pair) closer than r_min − tol, all pairs scanned."""
    assert collision_instances(P, r, tol=0.0) == _brute(P, r)
    assert collision_instances(P, r) == _brute(P, r - metrics_module.NC_TOL)


@settings(max_examples=60, deadline=None)
@given(positions)
def test_min_pair_distance_matches_brute_force(P):
    best = min(
        (math.dist(P[k, i], P[k, j]), k)
        for k in range(P.shape[0])
        for i, j in itertools.combinations(range(P.shape[1]), 2)
    )
    got = min_pair_distance(P)
    assert got.distance == pytest.approx(best[0], abs=1e-12)
    i, j = got.pair
    assert i < j and math.dist(P[got.step, i], P[got.step, j]) == pytest.approx(
        got.distance, abs=1e-12
    )


def test_predicted_instances_count_each_pair_once_per_step():
    # T = 2 steps, 3 robots, N = 2; pair (0, 1) close at j = 1 and 2 of step 0 (counts once),
    # pair (1, 2) close only at j = 0 of step 1 (row 0 is not a prediction: not counted)
    P = np.zeros((2, 3, 3, 2))
    P[:, 1, :, 0] = 5.0
    P[:, 2, :, 0] = 10.0
    P[0, 1, 1:, 0] = 0.1
    P[1, 2, 0, 0] = 5.1
    assert predicted_collision_instances(P, 0.4) == 1
    with pytest.raises(DimensionError):
        predicted_collision_instances(P[0], 0.4)


@pytest.fixture(scope="module")
def result():
    fm = parse_formation(
        {
            "dynamics": {"h": 0.2},
            "constraints": {"u_max": 2.5, "e_max": 20.0},
            "sets": {"lam": 0.65, "rho": 0.1},
            "mpc": {"horizon": 8},
            "formation": {"r": 0.4, "r_min": 0.4},
            "groups": [{"leader": 1, "goal": [0.0, 0.0], "followers": [2]}],
            "robots": [
                {"id": 1, "position": [2.0, 1.0], "Q": 15.0, "R": 10.0},
                {"id": 2, "position": [3.0, 2.5], "Q": 25.0, "R": 10.0},
            ],
        }
    )
    return simulate(fm, steps=25, perturbations=[Perturbation(12, 2, (0.5, 0.0))])


def test_evaluate(result):
    """Per-type maxima, per-robot values, and JSON without NaN."""
    m = evaluate(result)
    lead, fol = m.robots
    assert (lead.role, fol.role) == ("leader", "follower")
    assert m.leaders_omega == lead.k_omega and m.followers_omega == fol.k_omega
    assert fol.k_omega is not None and fol.k_omega > 12  # the relocation restarted it
    assert lead.k_theta1 <= lead.k_omega
    for r in m.robots:
        v, a = rms_profile(result.u[:, result.index(r.id)], result.h)
        assert (r.v_rms, r.a_rms) == (v, a)
    assert m.min_distance.distance == pytest.approx(min_pair_distance(result.positions).distance)
    d = json.loads(json.dumps(m.to_dict(), allow_nan=False))
    assert d["followers_omega"] == fol.k_omega and d["min_distance"]["pair"] == [1, 2]
    assert m.all_converged


def test_single_robot_metrics_are_json_ready():
    fm = parse_formation(
        {
            "dynamics": {"h": 0.2},
            "constraints": {"u_max": 2.5, "e_max": 20.0},
            "sets": {"lam": 0.65, "rho": 0.1},
            "mpc": {"horizon": 8},
            "formation": {"r": 0.4, "r_min": 0.4},
            "groups": [{"leader": 1, "goal": [0.0, 0.0]}],
            "robots": [{"id": 1, "position": [1.0, 0.0], "Q": 15.0, "R": 10.0}],
        }
    )
    m = evaluate(simulate(fm, steps=1))
    d = json.loads(json.dumps(m.to_dict(), allow_nan=False))
    assert d["min_distance"]["distance"] is None and d["robots"][0]["a_rms"] is None
    assert m.followers_theta1 is None

"""Tests of segsets.calibrate: the nominal deviation data set and the bounds made from it.

A small formation (one leader, one follower, N = 8) keeps every calibration to a second or
two; the properties tested do not depend on the formation's size.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from segsets.ams import AMSBounds, calibrate_from_deviations
from segsets.calibrate import (
    FAST_RUNS,
    FAST_STEPS,
    DeviationData,
    calibrate,
    check_bounds_match,
    nominal_deviations,
    resolve_horizon,
    varied_start,
)
from segsets.errors import InfeasibleError, ParameterError
from segsets.formation import load_formation, parse_formation
from segsets.sets import min_steps
from segsets.sim import formation_sets

SMALL = {
    "scenario": {"name": "small"},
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


@pytest.fixture(scope="module")
def fm():
    return parse_formation(SMALL, source="small.toml")


@pytest.fixture(scope="module")
def sets(fm):
    return formation_sets(fm)


@pytest.fixture(scope="module")
def data(fm, sets) -> DeviationData:
    return nominal_deviations(
        fm, runs=3, steps=14, spread=0.5, seed=3, workers=1, progress=False, sets=sets
    )


def test_bounds_json_round_trip_from_a_real_calibration(fm, sets, tmp_path):
    """A real (tiny) calibration writes JSON that reads back equal, provenance included."""
    b = calibrate(
        fm,
        gamma=0.01,
        window=3,
        runs=2,
        steps=12,
        spread=0.5,
        seed=5,
        workers=1,
        progress=False,
        sets=sets,
        notes="tiny",
    )
    p = tmp_path / "bounds.json"
    b.to_json(p)
    back = AMSBounds.from_json(p)
    assert back == b
    assert back.provenance["robot_ids"] == [1, 2] and back.notes == "tiny"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["bounds.json"]


def test_provenance_records_the_data_set(data):
    """γ, w, data-set size, seed, noise, horizon (and its origin) and robots are recorded."""
    b = data.bounds(0.001, 4)
    pv = b.provenance
    assert (b.gamma, b.w, b.seed, b.n_runs) == (0.001, 4, 3, 3)
    assert b.n_windows == 3 * (13 - 4 + 1)
    assert pv["deviations_per_robot"] == 3 * 13 == data.n_samples
    assert (pv["noise_std"], pv["horizon"], pv["horizon_source"]) == (0.05, 8, "file")
    assert (pv["runs"], pv["steps"], pv["seed"], pv["start_spread"]) == (3, 14, 3, 0.5)
    assert pv["perturbations"] == "none" and pv["trigger"] == "AlwaysMeasured"
    assert pv["robot_ids"] == [1, 2] and pv["scenario"] == "small"


def test_bounds_equal_calibrate_from_deviations_on_the_same_series(data):
    """The bounds are exactly calibrate_from_deviations on the recorded series."""
    b = data.bounds(0.01, 3)
    ref = calibrate_from_deviations(list(data.series), 0.01, 3)
    np.testing.assert_array_equal(b.alpha, ref.alpha)
    assert b.alpha_central == ref.alpha_central
    np.testing.assert_array_equal(b.Sigma_central, ref.Sigma_central)


def test_same_seed_same_data_whatever_the_workers(fm, sets, data):
    """Run r is seeded by SeedSequence(seed, spawn_key=(r,)): 2 worker processes give the
    very same data set as 1, and another seed gives different (held-out) data."""
    two = nominal_deviations(
        fm, runs=3, steps=14, spread=0.5, seed=3, workers=2, progress=False, sets=sets
    )
    for a, b in zip(two.series, data.series):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(two.starts, data.starts)
    other = nominal_deviations(
        fm, runs=1, steps=14, spread=0.5, seed=4, workers=1, progress=False, sets=sets
    )
    assert not np.array_equal(other.series[0], data.series[0])


def test_series_are_deviations_from_step_one(data):
    """Each run gives δ̄[1..T−1] of every robot: finite, non-negative, read-only."""
    for s in data.series:
        assert s.shape == (13, 2)
        assert np.all(np.isfinite(s)) and np.all(s >= 0)
        assert not s.flags.writeable


def test_varied_starts_are_feasible_and_varied(fm, sets, data):
    """Every drawn start has every robot in Θ_N (min_steps <= N), within the spread box."""
    x0 = np.array([rb.x0 for rb in fm.robots])
    assert data.starts.shape == (3, 2, 2)
    assert np.all(np.abs(data.starts - x0) <= 0.5 + 1e-12)
    assert not np.allclose(data.starts[0], data.starts[1])
    for st in data.starts:
        v = varied_start(fm, st - x0)
        for rb in v.robots:
            assert min_steps(fm.system, sets[rb.id].Omega, rb.e0, K=8).steps <= 8


def test_zero_spread_keeps_the_printed_starts(fm, sets):
    """spread = 0: every run starts at the file's positions."""
    d = nominal_deviations(fm, runs=2, steps=5, spread=0.0, workers=1, progress=False, sets=sets)
    x0 = np.array([rb.x0 for rb in fm.robots])
    np.testing.assert_array_equal(d.starts, np.stack([x0, x0]))


def test_varied_start_recomputes_the_errors(fm):
    """A leader's error is x_s − x0, a follower's x0_L − x0 (the leader's moved start)."""
    D = np.array([[0.5, -0.25], [-1.0, 0.75]])
    v = varied_start(fm, D)
    lead, fol = v.robots
    np.testing.assert_allclose(lead.x0, [2.5, 0.75])
    np.testing.assert_allclose(lead.e0, [0.0, 0.0] - lead.x0)
    np.testing.assert_allclose(fol.x0, [2.0, 3.25])
    np.testing.assert_allclose(fol.e0, lead.x0 - fol.x0)
    with pytest.raises(ParameterError, match="displacement"):
        varied_start(fm, np.zeros((3, 2)))


def test_deviation_scale_matches_the_noise_model(fm, sets):
    """For A = I, B = hI, δ̄ = ‖ν_e[k] − ν_e[k−1]‖: Rayleigh with scale σ√2 for the leader
    (mean σ√π) and 2σ for the follower (mean σ√(2π)); checked within 4 standard errors."""
    sigma = 0.05
    d = nominal_deviations(
        fm,
        runs=6,
        steps=30,
        spread=0.5,
        seed=11,
        noise_std=sigma,
        workers=1,
        progress=False,
        sets=sets,
    )
    X = np.concatenate(d.series)
    for i, scale in ((0, sigma * math.sqrt(2)), (1, 2 * sigma)):
        mean = scale * math.sqrt(math.pi / 2)
        sd = scale * math.sqrt(2 - math.pi / 2)
        se = sd * math.sqrt(3.0 / X.shape[0])  # lag-one correlation: inflate by √3 (loose)
        assert abs(X[:, i].mean() - mean) <= 4 * se, (i, X[:, i].mean(), mean)


def test_fast_mode_shrinks_the_defaults(fm, sets, monkeypatch):
    """SEGSETS_FAST=1: FAST_RUNS runs of FAST_STEPS steps unless given."""
    monkeypatch.setenv("SEGSETS_FAST", "1")
    d = nominal_deviations(fm, spread=0.5, workers=1, progress=False, sets=sets)
    assert d.n_runs == FAST_RUNS and d.steps == FAST_STEPS
    d2 = nominal_deviations(fm, runs=1, steps=6, spread=0.5, workers=1, progress=False, sets=sets)
    assert (d2.n_runs, d2.steps) == (1, 6)


@pytest.mark.parametrize(
    ("kwargs", "err", "match"),
    [
        ({"noise_std": 0.0}, ParameterError, "noise_std: expected > 0"),
        ({"noise_std": -1.0}, ParameterError, "noise_std"),
        ({"runs": 0}, ParameterError, "runs"),
        ({"steps": 1}, ParameterError, "steps"),
        ({"seed": -1}, ParameterError, "seed"),
        ({"spread": float("nan")}, ParameterError, "spread"),
        ({"workers": 0}, ParameterError, "workers"),
        ({"horizon": 0}, ParameterError, "horizon"),
        ({"horizon": 1}, InfeasibleError, "no varied start"),
    ],
)
def test_bad_arguments_are_refused(fm, sets, kwargs, err, match):
    """Bad arguments raise a named error (an impossible horizon: InfeasibleError)."""
    base = {"runs": 1, "steps": 5, "spread": 0.5, "workers": 1, "progress": False, "sets": sets}
    with pytest.raises(err, match=match):
        nominal_deviations(fm, **{**base, **kwargs})


@pytest.mark.parametrize(("gamma", "window"), [(0.0, 3), (1.0, 3), (0.01, 0)])
def test_calibrate_refuses_bad_gamma_and_window_before_simulating(fm, gamma, window, monkeypatch):
    """γ ∉ (0, 1) or w < 1 is refused (ParameterError) before any simulation runs."""
    import segsets.calibrate as cal

    def boom(*a, **k):
        raise AssertionError("simulated")

    monkeypatch.setattr(cal, "nominal_deviations", boom)
    with pytest.raises(ParameterError):
        calibrate(fm, gamma=gamma, window=window, progress=False)


def test_resolve_horizon_says_when_the_file_is_infeasible():
    """The paper's file (N = 10) is infeasible: None gives the smallest feasible N = 40 and
    says why; "auto" the same; an integer is taken as given."""
    from pathlib import Path

    paper = load_formation(
        Path(__file__).resolve().parents[1] / "scenarios" / "paper_simulation.toml"
    )
    N, src = resolve_horizon(paper)
    assert N == 40 and "infeasible as printed" in src and "N = 40" in src
    assert resolve_horizon(paper, horizon="auto")[0] == 40
    assert resolve_horizon(paper, horizon=41) == (41, "given")


def test_check_bounds_match(data):
    """Bounds for other robots (count or recorded ids) are refused with the ids named."""
    b = data.bounds(0.01, 3)
    check_bounds_match(b, [1, 2])
    with pytest.raises(ParameterError, match="calibrated for robots"):
        check_bounds_match(b, [1, 3])
    with pytest.raises(ParameterError, match="2 robot"):
        check_bounds_match(b, [1])

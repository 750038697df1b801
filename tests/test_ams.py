"""Unit and property tests of segsets.ams (the Chernoff-bound AMS statistics and triggers)."""

from __future__ import annotations

import itertools
import json
import math
import os

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.special import lambertw
from scipy.stats import chi2

from segsets.ams import (
    HEURISTIC_THRESHOLD,
    IDENTITY_RTOL,
    AlwaysMeasured,
    AMSBounds,
    CentralisedChernoff,
    DecentralisedChernoff,
    HeuristicTrigger,
    HoeffdingTrigger,
    Trigger,
    calibrate_from_deviations,
    chernoff_tail_bound,
    chernoff_threshold,
    chi_statistic,
    detection_delay,
    deviation,
    estimate_window_stats,
    hoeffding_threshold,
    stack_windows,
    windows,
)
from segsets.errors import DimensionError, ParameterError, SegsetsError

# --------------------------------------------------------------------------- helpers


def isotropic_alpha(L: float, d: int, s2: float) -> float:
    """Closed form for Σ = s2·I_d: α = −d·s2·W₋₁(−exp(−1 − 2L/d)), L = ln(1/γ)."""
    return float(-d * s2 * lambertw(-math.exp(-1.0 - 2.0 * L / d), k=-1).real)


def isotropic_zeta(L: float, d: int, s2: float) -> float:
    """Closed-form minimiser for Σ = s2·I_d: ζ* = (1 + 1/W)/(2 s2)."""
    W = lambertw(-math.exp(-1.0 - 2.0 * L / d), k=-1).real
    return float((1.0 + 1.0 / W) / (2.0 * s2))


def trace_identity(Sigma: np.ndarray, zeta: float, M: np.ndarray | None = None) -> float:
    """tr(MΣ(I − 2ζMΣ)⁻¹), computed directly with a dense inverse."""
    MS = Sigma if M is None else M @ Sigma
    d = MS.shape[0]
    return float(np.trace(MS @ np.linalg.inv(np.eye(d) - 2.0 * zeta * MS)))


@st.composite
def psd_matrices(draw, min_dim: int = 1, max_dim: int = 8) -> np.ndarray:
    """Σ = L Lᵀ + εI by construction (always symmetric positive definite)."""
    d = draw(st.integers(min_dim, max_dim))
    L = draw(hnp.arrays(np.float64, (d, d), elements=st.floats(-3.0, 3.0, width=64)))
    eps = draw(st.floats(1e-3, 1.0))
    S = L @ L.T + eps * np.eye(d)
    return 0.5 * (S + S.T)


gammas = st.floats(-10.0, -0.05).map(lambda e: 10.0**e)


# --------------------------------------------------------------------------- deviation


def test_deviation_is_euclidean_norm_of_difference():
    """δ̄ is the Euclidean norm of ē − e[1|k−1] over the last axis."""
    assert float(deviation([3.0, 4.0], [0.0, 0.0])) == 5.0
    a = np.arange(24.0).reshape(2, 3, 4)
    b = np.ones((2, 3, 4))
    np.testing.assert_allclose(deviation(a, b), np.sqrt(((a - b) ** 2).sum(axis=-1)))
    assert deviation(a, b).shape == (2, 3)


@pytest.mark.parametrize(
    ("a", "b"),
    [
        ([1.0, 2.0], [1.0, 2.0, 3.0]),
        (1.0, 2.0),
        ([np.nan, 0.0], [0.0, 0.0]),
        ([0.0, 0.0], [np.inf, 0.0]),
        (["x", "y"], [0.0, 0.0]),
    ],
)
def test_deviation_rejects_bad_input(a, b):
    """Mismatched shapes, scalars, non-finite or non-numeric input raise DimensionError."""
    with pytest.raises(DimensionError):
        deviation(a, b)


# --------------------------------------------------------------------------- windows


def test_windows_1d_oldest_first():
    """windows(series, w)[j] is series[j : j + w]."""
    x = np.arange(6.0)
    W = windows(x, 3)
    assert W.shape == (4, 3)
    for j in range(4):
        np.testing.assert_array_equal(W[j], x[j : j + 3])


def test_windows_2d_per_robot_aligned():
    """For a (steps, robots) array, windows(...)[j, i] is robot i's steps j … j + w − 1."""
    x = np.arange(20.0).reshape(10, 2)
    W = windows(x, 4)
    assert W.shape == (7, 2, 4)
    for j in range(7):
        for i in range(2):
            np.testing.assert_array_equal(W[j, i], x[j : j + 4, i])


def test_windows_full_length_and_unit_window():
    """w = T gives one window; w = 1 gives the series itself."""
    x = np.array([1.0, 2.0, 3.0])
    np.testing.assert_array_equal(windows(x, 3), [[1.0, 2.0, 3.0]])
    np.testing.assert_array_equal(windows(x, 1), x[:, None])


def test_windows_result_is_writable_copy():
    """The windows are a copy: writing to them never changes the series."""
    x = np.arange(5.0)
    W = windows(x, 2)
    W[0, 0] = 99.0
    assert x[0] == 0.0


@pytest.mark.parametrize(
    ("series", "w"),
    [
        (np.arange(5.0), 0),
        (np.arange(5.0), -1),
        (np.arange(5.0), 6),
        (np.arange(5.0), 2.0),
        (np.arange(5.0), True),
        (np.zeros((3, 2, 2)), 1),
        (np.array(1.0), 1),
        (np.array([1.0, np.nan, 2.0]), 2),
        (np.array([1.0, np.inf, 2.0]), 2),
    ],
)
def test_windows_rejects_bad_input(series, w):
    """w not an integer >= 1 raises ParameterError (a scalar parameter, as errors.py says);
    w > T, wrong rank, or non-finite data raise DimensionError."""
    bad_w = isinstance(w, bool) or not isinstance(w, int) or w < 1
    with pytest.raises(ParameterError if bad_w else DimensionError):
        windows(series, w)


def test_stack_windows_is_robot_major_and_time_aligned():
    """A stacked window is [d_1, …, d_n], every d_i covering the same steps."""
    x = np.array([[1.0, 10.0, 100.0], [2.0, 20.0, 200.0], [3.0, 30.0, 300.0]])
    S = stack_windows(x, 2)
    np.testing.assert_array_equal(
        S, [[1.0, 2.0, 10.0, 20.0, 100.0, 200.0], [2.0, 3.0, 20.0, 30.0, 200.0, 300.0]]
    )


def test_stack_windows_list_of_series_equals_array():
    """A list of per-robot series gives the same stacking as the (steps, robots) array."""
    x = np.random.default_rng(3).normal(size=(9, 4))
    np.testing.assert_array_equal(stack_windows(list(x.T), 3), stack_windows(x, 3))


def test_stack_windows_rejects_unequal_lengths():
    """Robots whose series cover different numbers of steps cannot be aligned."""
    with pytest.raises(DimensionError, match="same steps"):
        stack_windows([np.arange(5.0), np.arange(4.0)], 2)


def test_stack_windows_rejects_empty():
    """No robot at all is refused."""
    with pytest.raises(DimensionError):
        stack_windows([], 2)


# --------------------------------------------------------------------------- window statistics


def test_estimate_window_stats_matches_numpy():
    """Mean and covariance equal numpy's mean and unbiased np.cov."""
    X = np.random.default_rng(0).normal(size=(50, 4))
    s = estimate_window_stats(X)
    np.testing.assert_allclose(s.mean, X.mean(axis=0))
    np.testing.assert_allclose(s.cov, np.cov(X, rowvar=False))
    assert (s.n_windows, s.w, s.robots, s.dim) == (50, 4, 1, 4)
    np.testing.assert_array_equal(s.cov, s.cov.T)


def test_estimate_window_stats_3d_stacks_robot_major():
    """3-D windows (N, n, w) are stacked robot-major, like stack_windows."""
    x = np.random.default_rng(1).normal(size=(30, 3))
    s3 = estimate_window_stats(windows(x, 2))
    s2 = estimate_window_stats(stack_windows(x, 2), robots=3)
    assert (s3.robots, s3.w) == (3, 2)
    assert s3 == s2


def test_window_stats_arrays_are_read_only():
    """WindowStats is frozen and its arrays cannot be written."""
    s = estimate_window_stats(np.random.default_rng(0).normal(size=(5, 2)))
    with pytest.raises(ValueError):
        s.mean[0] = 1.0
    with pytest.raises(AttributeError):
        s.w = 3  # type: ignore[misc]


@pytest.mark.parametrize(
    ("X", "robots"),
    [
        (np.zeros((1, 3)), 1),
        (np.zeros(5), 1),
        (np.zeros((4, 3)), 2),
        (np.full((4, 2), np.nan), 1),
        (np.zeros((4, 2)), 0),
    ],
)
def test_estimate_window_stats_rejects_bad_input(X, robots):
    """Fewer than 2 windows, wrong rank, d not a multiple of robots, NaN raise DimensionError;
    robots < 1 ParameterError."""
    with pytest.raises(ParameterError if robots < 1 else DimensionError):
        estimate_window_stats(X, robots=robots)


# --------------------------------------------------------------------------- Chernoff: closed forms


@pytest.mark.parametrize("d", [1, 2, 3, 6])
@pytest.mark.parametrize("gamma", [0.5, 0.05, 1e-2, 1e-4, 1e-8])
@pytest.mark.parametrize("s2", [0.3, 2.0])
def test_isotropic_sigma_matches_lambert_w_closed_form(d, gamma, s2):
    """For Σ = σ²I_d, α = −dσ² W₋₁(−e^{−1−2L/d}) and ζ* = (1 + 1/W)/(2σ²), L = ln(1/γ)."""
    thr = chernoff_threshold(s2 * np.eye(d), gamma)
    L = math.log(1.0 / gamma)
    assert thr.alpha == pytest.approx(isotropic_alpha(L, d, s2), rel=1e-10)
    assert thr.zeta == pytest.approx(isotropic_zeta(L, d, s2), rel=1e-7)


@pytest.mark.parametrize("gamma", [0.3, 0.05, 1e-2, 1e-3, 1e-6])
@pytest.mark.parametrize("s2", [0.01, 1.0, 7.0])
def test_one_dimensional_exact_tail_is_below_gamma(gamma, s2):
    """In 1-D, χ = σ²χ²₁ and the exact tail P[σ²χ²₁ ≥ α] = chi2.sf(α/σ², 1) is ≤ γ."""
    thr = chernoff_threshold([[s2]], gamma)
    exact = chi2.sf(thr.alpha / s2, df=1)
    assert exact <= gamma
    assert thr.alpha > s2 * chi2.isf(gamma, df=1)


def test_alpha_increases_as_gamma_decreases():
    """For a fixed Σ, a smaller tail probability gives a larger threshold."""
    S = np.array([[2.0, 0.3, 0.1], [0.3, 1.0, 0.2], [0.1, 0.2, 0.5]])
    alphas = [chernoff_threshold(S, g).alpha for g in (0.5, 0.1, 1e-2, 1e-3, 1e-4, 1e-8)]
    assert all(a < b for a, b in itertools.pairwise(alphas))


@pytest.mark.parametrize("gamma", [0.9, 0.5, 1e-2, 1e-6, 1e-100, 5e-324])
def test_optimality_identity_at_the_optimum(gamma):
    """At ζ*, α = tr(MΣ(I − 2ζ*MΣ)⁻¹), even for γ near 1 and at the smallest float γ."""
    S = np.array([[1.0, 0.4], [0.4, 0.3]])
    thr = chernoff_threshold(S, gamma)
    assert thr.identity_residual <= IDENTITY_RTOL
    assert thr.alpha == pytest.approx(trace_identity(S, thr.zeta), rel=1e-8)
    assert 0.0 < thr.t < 1.0
    assert thr.zeta == pytest.approx(thr.t / (2 * thr.lambda_max))


def test_result_records_spectrum():
    """The result carries γ and the descending eigenvalues of MΣ; trace = E[χ]."""
    thr = chernoff_threshold(np.diag([1.0, 3.0, 2.0]), 0.01)
    np.testing.assert_allclose(thr.eigenvalues, [3.0, 2.0, 1.0])
    assert thr.lambda_max == 3.0
    assert thr.trace == pytest.approx(6.0)
    assert thr.gamma == 0.01


def test_rank_deficient_sigma_equals_its_range():
    """Zero eigenvalues contribute nothing: diag(s, 0, 0) has the 1-D threshold of s."""
    a3 = chernoff_threshold(np.diag([2.0, 0.0, 0.0]), 0.01).alpha
    a1 = chernoff_threshold([[2.0]], 0.01).alpha
    assert a3 == pytest.approx(a1, rel=1e-9)


def test_default_weight_is_identity():
    """M omitted equals M = I."""
    S = np.array([[1.0, 0.5], [0.5, 2.0]])
    assert chernoff_threshold(S, 0.01).alpha == pytest.approx(
        chernoff_threshold(S, 0.01, M=np.eye(2)).alpha, rel=1e-9
    )


def test_block_diagonal_weight_scales_like_sigma():
    """M = c·I gives the threshold of cΣ (α is 1-homogeneous in MΣ)."""
    S = np.array([[1.0, 0.5], [0.5, 2.0]])
    a = chernoff_threshold(S, 0.01, M=3.0 * np.eye(2)).alpha
    assert a == pytest.approx(chernoff_threshold(3.0 * S, 0.01).alpha, rel=1e-9)


def test_tail_bound_edge_cases():
    """The tail bound is 1 at or below E[χ], and 0 beyond 0 when χ ≡ 0."""
    assert chernoff_tail_bound(np.eye(3), 3.0) == 1.0
    assert chernoff_tail_bound(np.eye(3), 0.1) == 1.0
    assert chernoff_tail_bound(np.zeros((2, 2)), 0.1) == 0.0
    assert chernoff_tail_bound(np.zeros((2, 2)), 0.0) == 1.0
    assert chernoff_tail_bound(np.eye(2), 1e20) == 0.0


# --------------------------------------------------------------------------- Chernoff: bad input

GOOD = np.eye(2)


@pytest.mark.parametrize(
    ("Sigma", "gamma", "M", "match"),
    [
        (np.ones((2, 3)), 0.01, None, "square"),
        (np.ones(3), 0.01, None, "square"),
        (np.zeros((0, 0)), 0.01, None, "non-empty"),
        (np.ones((2, 2, 2)), 0.01, None, "square"),
        (np.array([[1.0, 0.5], [0.0, 1.0]]), 0.01, None, "symmetric"),
        (np.array([[1.0, 2.0], [2.0, 1.0]]), 0.01, None, "semidefinite"),
        (-np.eye(2), 0.01, None, "semidefinite"),
        (np.array([[np.nan, 0.0], [0.0, 1.0]]), 0.01, None, "finite"),
        (np.array([[np.inf, 0.0], [0.0, 1.0]]), 0.01, None, "finite"),
        (GOOD, 0.0, None, "gamma"),
        (GOOD, 1.0, None, "gamma"),
        (GOOD, -0.1, None, "gamma"),
        (GOOD, 1.5, None, "gamma"),
        (GOOD, float("nan"), None, "gamma"),
        (GOOD, "small", None, "gamma"),
        (GOOD, 0.01, np.eye(3), "shape"),
        (GOOD, 0.01, np.ones(2), "square"),
        (GOOD, 0.01, -np.eye(2), "semidefinite"),
        (GOOD, 0.01, np.array([[1.0, 1.0], [0.0, 1.0]]), "symmetric"),
        (GOOD, 0.01, np.array([[1.0, np.nan], [np.nan, 1.0]]), "finite"),
        (np.zeros((3, 3)), 0.01, None, "no positive eigenvalue"),
        (np.diag([1.0, 0.0]), 0.01, np.diag([0.0, 1.0]), "no positive eigenvalue"),
    ],
)
def test_chernoff_threshold_rejects_bad_input(Sigma, gamma, M, match):
    """Malformed Σ, a mismatched or non-PSD M, and χ ≡ 0 raise DimensionError; γ outside
    (0, 1) ParameterError (errors.py: a scalar parameter out of range)."""
    with pytest.raises(ParameterError if match == "gamma" else DimensionError, match=match):
        chernoff_threshold(Sigma, gamma, M=M)


def test_errors_are_segsets_value_errors():
    """The errors are both SegsetsError (for the CLI) and ValueError (for callers)."""
    with pytest.raises(SegsetsError):
        chernoff_threshold(GOOD, 2.0)
    with pytest.raises(ValueError):
        chernoff_threshold(GOOD, 2.0)


def test_psd_tolerance_accepts_rounding():
    """A negative eigenvalue at the rounding level is accepted (permissive tolerance)."""
    v = np.array([1.0, -1.0]) / math.sqrt(2)
    S = np.eye(2) - (1.0 + 1e-13) * np.outer(v, v)  # eigenvalues 1, -1e-13
    thr = chernoff_threshold(S, 0.01)
    assert thr.eigenvalues.min() == 0.0
    with pytest.raises(DimensionError):
        chernoff_threshold(S, 0.01, tol=1e-15)


# --------------------------------------------------------------------------- statistic, Hoeffding


def test_chi_statistic_vectorised_equals_loop():
    """χ over many windows equals the per-window quadratic form, with and without M."""
    rng = np.random.default_rng(5)
    X = rng.normal(size=(7, 3, 4))
    mu = rng.normal(size=4)
    A = rng.normal(size=(4, 4))
    M = A @ A.T
    chi = chi_statistic(X, mu)
    chiM = chi_statistic(X, mu, M=M)
    assert chi.shape == (7, 3)
    for idx in np.ndindex(7, 3):
        c = X[idx] - mu
        assert chi[idx] == pytest.approx(c @ c)
        assert chiM[idx] == pytest.approx(c @ M @ c)


def test_chi_statistic_per_robot_means_broadcast():
    """mu of shape (n, w) centres each robot of windows (N, n, w) with its own mean."""
    rng = np.random.default_rng(6)
    X = rng.normal(size=(5, 2, 3))
    mu = rng.normal(size=(2, 3))
    chi = chi_statistic(X, mu)
    for i in range(2):
        np.testing.assert_allclose(chi[:, i], chi_statistic(X[:, i], mu[i]))


@pytest.mark.parametrize(
    ("window", "mu", "M"),
    [
        (np.zeros(3), np.zeros(2), None),
        (np.zeros((4, 3)), np.zeros((2, 3)), None),
        (np.zeros(3), np.zeros(3), np.eye(2)),
        (np.array([np.nan, 0.0]), np.zeros(2), None),
        (np.zeros(2), 0.0, None),
    ],
)
def test_chi_statistic_rejects_bad_input(window, mu, M):
    """Disagreeing lengths, non-broadcasting means, a wrong M, NaN raise DimensionError."""
    with pytest.raises(DimensionError):
        chi_statistic(window, mu, M=M)


def test_hoeffding_threshold_formula_and_broadcast():
    """The threshold is μ̂ + (b − a)√(ln(1/γ)/(2w)), broadcast per robot."""
    mu = np.array([0.1, 0.2])
    a = np.array([0.0, 0.1])
    b = np.array([1.0, 0.5])
    got = hoeffding_threshold(mu, a, b, 0.01, 3)
    np.testing.assert_allclose(got, mu + (b - a) * math.sqrt(math.log(100.0) / 6.0))
    assert float(hoeffding_threshold(1.0, 2.0, 2.0, 0.01, 3)) == 1.0


@pytest.mark.parametrize(
    ("mu", "a", "b", "gamma", "w"),
    [
        (0.0, 1.0, 0.0, 0.01, 3),
        (0.0, 0.0, 1.0, 0.0, 3),
        (0.0, 0.0, 1.0, 0.01, 0),
        (np.zeros(2), np.zeros(3), 1.0, 0.01, 3),
        (np.nan, 0.0, 1.0, 0.01, 3),
    ],
)
def test_hoeffding_threshold_rejects_bad_input(mu, a, b, gamma, w):
    """a > b, non-broadcasting shapes, NaN raise DimensionError; γ outside (0, 1) or w < 1
    ParameterError."""
    bad_scalar = not 0.0 < gamma < 1.0 or w < 1
    with pytest.raises(ParameterError if bad_scalar else DimensionError):
        hoeffding_threshold(mu, a, b, gamma, w)


def test_heuristic_threshold_is_papers_value():
    """The fixed heuristic threshold of Table IV is 3."""
    assert HEURISTIC_THRESHOLD == 3.0


# --------------------------------------------------------------------------- triggers


def test_every_trigger_satisfies_the_protocol():
    """All five triggers are Trigger instances (update, reset, last_statistic)."""
    trigs = [
        DecentralisedChernoff([1.0], [[0.0, 0.0]], 2),
        CentralisedChernoff(1.0, [0.0, 0.0], 2),
        HeuristicTrigger(),
        HoeffdingTrigger([1.0], 2),
        AlwaysMeasured(),
    ]
    for t in trigs:
        assert isinstance(t, Trigger)


def test_decentralised_waits_for_full_window_then_fires_per_robot():
    """Nothing fires in the first w − 1 steps; then robot i fires iff χ_i ≥ α_i."""
    trig = DecentralisedChernoff([1.0, 1.0], np.zeros((2, 3)), 3, rule="paper")
    seq = [[5.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 1.0]]
    fired = [trig.update(x).tolist() for x in seq]
    # The spike of robot 0 at step 0 is inside the first full window (step 2) only.
    assert fired == [
        [False, False],
        [False, False],
        [True, False],
        [False, False],
        [False, False],
        [False, True],
    ]


def test_decentralised_nan_statistic_until_full():
    """last_statistic is NaN before the window is full, then the χ values."""
    trig = DecentralisedChernoff([1.0], [[0.0, 0.0, 0.0]], 3, rule="paper")
    trig.update([1.0])
    assert np.isnan(trig.last_statistic).all()
    assert trig.window is None
    trig.update([1.0])
    trig.update([2.0])
    np.testing.assert_allclose(trig.last_statistic, [6.0])


def test_perturbation_persists_for_w_steps():
    """A trigger does not clear its window: one spike keeps χ ≥ α for exactly w steps."""
    w = 4
    trig = DecentralisedChernoff([1.0], np.zeros((1, w)), w, rule="paper")
    seq = [0.0] * 5 + [2.0] + [0.0] * 8
    fired = [bool(trig.update([x])[0]) for x in seq]
    assert sum(fired) == w
    assert fired.index(True) == 5


def test_ring_buffer_keeps_last_w_oldest_first_across_wraps():
    """After many pushes the window is the last w inputs, oldest first."""
    trig = DecentralisedChernoff([1e9, 1e9], np.zeros((2, 3)), 3, rule="paper")
    for k in range(11):
        trig.update([k, 100 + k])
    np.testing.assert_array_equal(trig.window, [[8.0, 9.0, 10.0], [108.0, 109.0, 110.0]])


def test_decentralised_statistic_equals_chi_of_windows():
    """Step by step, last_statistic equals chi_statistic of the offline windows."""
    rng = np.random.default_rng(11)
    x = rng.normal(size=(20, 3))
    mu = rng.normal(size=(3, 4))
    A = rng.normal(size=(3, 4, 4))
    M = A @ np.swapaxes(A, 1, 2)
    trig = DecentralisedChernoff([1.0, 2.0, 3.0], mu, 4, M=M, rule="paper")
    W = windows(x, 4)
    for k in range(20):
        fired = trig.update(x[k])
        if k < 3:
            assert not fired.any()
            continue
        want = np.array([chi_statistic(W[k - 3, i], mu[i], M=M[i]) for i in range(3)])
        np.testing.assert_allclose(trig.last_statistic, want)
        np.testing.assert_array_equal(fired, want >= [1.0, 2.0, 3.0])


def test_reset_empties_the_window():
    """After reset the trigger waits w − 1 steps again."""
    trig = DecentralisedChernoff([0.5], [[0.0, 0.0]], 2, rule="paper")
    trig.update([1.0])
    assert trig.update([1.0]).all()
    trig.reset()
    assert not trig.update([1.0]).any()
    assert trig.update([1.0]).all()


def test_centralised_fires_all_together_on_stacked_window():
    """One χ over [d_1, …, d_n] (robot-major) against one α triggers every robot."""
    mu = np.array([1.0, 2.0, 10.0, 20.0])  # robot 0 window mean (1, 2), robot 1 (10, 20)
    trig = CentralisedChernoff(0.5, mu, 2, rule="paper")
    assert not trig.update([1.0, 10.0]).any()
    assert trig.last_statistic.shape == ()
    assert not trig.update([2.0, 20.0]).any()  # exactly the mean: χ = 0
    assert float(trig.last_statistic) == 0.0
    fired = trig.update([3.0, 30.0])  # window (2, 3 | 20, 30): χ = 1 + 1 + 100 + 100
    assert fired.tolist() == [True, True]
    assert float(trig.last_statistic) == pytest.approx(202.0)


def test_centralised_statistic_equals_chi_of_stacked_windows():
    """Step by step, the centralised χ equals chi_statistic of stack_windows."""
    rng = np.random.default_rng(12)
    x = rng.normal(size=(15, 3))
    mu = rng.normal(size=6)
    trig = CentralisedChernoff(1.0, mu, 2, rule="paper")
    S = stack_windows(x, 2)
    for k in range(15):
        trig.update(x[k])
        if k >= 1:
            assert float(trig.last_statistic) == pytest.approx(float(chi_statistic(S[k - 1], mu)))


def test_heuristic_fires_on_threshold_from_first_step():
    """The heuristic has no window: δ̄_i ≥ 3 fires at once, equality included."""
    trig = HeuristicTrigger(rule="paper")
    assert trig.update([3.0, 2.999]).tolist() == [True, False]
    np.testing.assert_array_equal(trig.last_statistic, [3.0, 2.999])
    assert trig.n_robots == 2
    with pytest.raises(DimensionError):
        trig.update([1.0, 2.0, 3.0])
    assert HeuristicTrigger(threshold=0.5).update([0.6]).tolist() == [True]


def test_hoeffding_fires_on_window_mean():
    """The Hoeffding trigger compares the mean of the last w deviations with its threshold."""
    trig = HoeffdingTrigger([1.0, 2.0], 3, rule="paper")
    seq = [[3.0, 3.0], [0.0, 3.0], [0.0, 0.0], [0.0, 6.0]]
    fired = [trig.update(x).tolist() for x in seq]
    assert fired == [[False, False], [False, False], [True, True], [False, True]]
    np.testing.assert_allclose(trig.last_statistic, [0.0, 3.0])


def test_always_measured_always_true():
    """Without AMS every robot is always fed its measured state."""
    trig = AlwaysMeasured()
    for x in ([0.0, 0.0, 0.0], [9.0, 9.0, 9.0]):
        assert trig.update(x).tolist() == [True, True, True]


@pytest.mark.parametrize(
    "make",
    [
        lambda: DecentralisedChernoff([1.0, 1.0], np.zeros((2, 2)), 2),
        lambda: CentralisedChernoff(1.0, np.zeros(4), 2),
        lambda: HoeffdingTrigger([1.0, 1.0], 2),
        lambda: HeuristicTrigger(n_robots=2),
    ],
)
@pytest.mark.parametrize("bad", [[1.0], [1.0, 2.0, 3.0], [[1.0, 2.0]], [1.0, np.nan]])
def test_update_rejects_wrong_shape_or_nan(make, bad):
    """update() refuses a step of the wrong shape or with NaN."""
    with pytest.raises(DimensionError):
        make().update(bad)


@pytest.mark.parametrize(
    "make",
    [
        lambda: DecentralisedChernoff([1.0, -1.0], np.zeros((2, 2)), 2),
        lambda: DecentralisedChernoff([1.0, 1.0], np.zeros((2, 3)), 2),
        lambda: DecentralisedChernoff([1.0], np.zeros((1, 2)), 2, M=np.eye(3)),
        lambda: CentralisedChernoff(0.0, np.zeros(4), 2),
        lambda: CentralisedChernoff(1.0, np.zeros(5), 2),
        lambda: CentralisedChernoff(1.0, np.zeros(4), 2, M=np.eye(3)),
        lambda: HoeffdingTrigger([[1.0]], 2),
        lambda: HeuristicTrigger(threshold=float("nan")),
    ],
)
def test_trigger_constructors_reject_bad_parameters(make):
    """Non-positive α, mismatched μ̂ or M, NaN thresholds raise DimensionError."""
    with pytest.raises(DimensionError):
        make()


def test_trigger_constructors_refuse_w_below_one():
    """w = 0 is a scalar parameter out of range: ParameterError (it was DimensionError)."""
    with pytest.raises(ParameterError, match="w: expected a positive integer, got 0"):
        DecentralisedChernoff([1.0], np.zeros((1, 2)), 0)


# --------------------------------------------------------------------------- calibration, JSON


def _runs(seed: int = 0, n_runs: int = 4, T: int = 30, n: int = 3) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [np.abs(rng.normal(0.5, 0.2, size=(T, n))) for _ in range(n_runs)]


def test_calibration_uses_windows_within_runs_only():
    """Windows never straddle two runs: the statistics are those of the per-run windows pooled."""
    runs = _runs()
    runs[1] = runs[1] + 10.0  # a cross-run window would mix levels 0.5 and 10.5
    b = calibrate_from_deviations(runs, 0.01, 3)
    W = np.concatenate([windows(x, 3) for x in runs])
    assert b.n_windows == sum(len(x) - 2 for x in runs) == W.shape[0]
    for i in range(3):
        s = estimate_window_stats(W[:, i])
        np.testing.assert_allclose(b.mu[i], s.mean)
        np.testing.assert_allclose(b.Sigma[i], s.cov)
        assert b.alpha[i] == pytest.approx(chernoff_threshold(s.cov, 0.01).alpha)
    sc = estimate_window_stats(np.concatenate([stack_windows(x, 3) for x in runs]), robots=3)
    np.testing.assert_allclose(b.mu_central, sc.mean)
    np.testing.assert_allclose(b.Sigma_central, sc.cov)
    assert b.alpha_central == pytest.approx(chernoff_threshold(sc.cov, 0.01).alpha)


def test_calibration_hoeffding_from_observed_range():
    """The Hoeffding thresholds use each robot's mean deviation and observed [min, max]."""
    runs = _runs()
    b = calibrate_from_deviations(runs, 0.05, 4)
    allx = np.concatenate(runs)
    np.testing.assert_allclose(b.hoeffding_range[:, 0], allx.min(axis=0))
    np.testing.assert_allclose(b.hoeffding_range[:, 1], allx.max(axis=0))
    np.testing.assert_allclose(
        b.hoeffding, hoeffding_threshold(allx.mean(axis=0), allx.min(0), allx.max(0), 0.05, 4)
    )


def test_calibration_records_provenance_and_builds_triggers():
    """γ, w, runs, seed and notes are recorded; the factories build matching triggers."""
    b = calibrate_from_deviations(_runs(), 0.01, 3, seed=42, notes="nominal")
    assert (b.gamma, b.w, b.n_runs, b.seed, b.notes, b.n_robots) == (0.01, 3, 4, 42, "nominal", 3)
    dec, cen, hoe = b.decentralised_trigger(), b.centralised_trigger(), b.hoeffding_trigger()
    np.testing.assert_array_equal(dec.alpha, b.alpha)
    assert cen.alpha == b.alpha_central and cen.n_robots == 3
    np.testing.assert_array_equal(hoe.thresholds, b.hoeffding)


def test_centralised_alpha_dominates_decentralised():
    """Each Σ_i is a principal submatrix of the stacked Σ, so α_central ≥ every α_i."""
    b = calibrate_from_deviations(_runs(n_runs=8), 0.01, 3)
    assert b.alpha_central >= b.alpha.max()


@pytest.mark.parametrize(
    ("runs", "w", "match"),
    [
        (np.zeros((10, 2)), 3, "list of runs"),
        ([], 3, "at least one run"),
        ([np.ones((10, 2)), np.ones((10, 3))], 3, "same number of robots"),
        ([np.ones((2, 2))], 3, "fewer than w"),
        ([np.ones((3, 2))], 3, "at least 2 windows"),
        ([np.zeros((3, 2, 2))], 2, "2-D"),
        ([np.full((10, 2), np.nan)], 3, "finite"),
        ([np.ones((10, 2))], 3, "robot 0"),
    ],
)
def test_calibration_rejects_bad_runs(runs, w, match):
    """A bare array, no run, mixed robot counts, short runs, NaN, or constant data raise."""
    with pytest.raises(DimensionError, match=match):
        calibrate_from_deviations(runs, 0.01, w)


def test_json_round_trip_is_exact(tmp_path):
    """to_json then from_json gives an equal AMSBounds (floats round-trip exactly)."""
    b = calibrate_from_deviations(_runs(), 0.01, 3, seed=7, notes="é ok")
    p = tmp_path / "ams.json"
    b.to_json(p)
    assert AMSBounds.from_json(p) == b
    b2 = calibrate_from_deviations(_runs(seed=1), 0.05, 2)
    b2.to_json(p)  # overwrite in place
    assert AMSBounds.from_json(p) == b2
    assert AMSBounds.from_json(p) != b
    assert sorted(os.listdir(tmp_path)) == ["ams.json"]  # no temporary file left behind


def test_provenance_round_trips_and_is_read_only(tmp_path):
    """provenance is stored as its JSON round trip (tuples become lists), survives to_json /
    from_json and pickling, and its top level cannot be changed."""
    import pickle

    prov = {"noise_std": 0.05, "robot_ids": (1, 2, 3), "horizon": {"used": 41}}
    b = calibrate_from_deviations(_runs(), 0.01, 3, provenance=prov)
    assert b.provenance == {"noise_std": 0.05, "robot_ids": [1, 2, 3], "horizon": {"used": 41}}
    p = tmp_path / "ams.json"
    b.to_json(p)
    assert AMSBounds.from_json(p) == b
    assert pickle.loads(pickle.dumps(b)) == b
    with pytest.raises(TypeError, match="read-only"):
        b.provenance["noise_std"] = 1.0  # type: ignore[index]
    assert calibrate_from_deviations(_runs(), 0.01, 3).provenance == {}


@pytest.mark.parametrize("bad", [[1, 2], {"x": float("nan")}, {"x": object()}])
def test_provenance_must_be_a_finite_json_object(bad):
    """A provenance that is not a mapping, or holds NaN or a non-JSON value, is refused."""
    with pytest.raises(DimensionError, match="provenance"):
        calibrate_from_deviations(_runs(), 0.01, 3, provenance=bad)


def test_json_write_failure_leaves_no_temp_file(tmp_path, monkeypatch):
    """If the final replace fails, the temporary file is removed and the target untouched."""
    b = calibrate_from_deviations(_runs(), 0.01, 3)
    p = tmp_path / "ams.json"
    p.write_text("old")

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        b.to_json(p)
    assert sorted(os.listdir(tmp_path)) == ["ams.json"]
    assert p.read_text() == "old"


def _edited(tmp_path, edit) -> str:
    b = calibrate_from_deviations(_runs(), 0.01, 3)
    data = b.to_dict()
    edit(data)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(data))
    return str(p)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda d: d.pop("alpha"), "missing field.*alpha"),
        (lambda d: d.update(extra=1), "unknown field.*extra"),
        (lambda d: d.update(format="other"), "format"),
        (lambda d: d.update(version=99), "version"),
        (lambda d: d.update(gamma=1.5), "gamma"),
        (lambda d: d.update(w=0), "w: expected a positive integer"),
        (lambda d: d.update(w=3.0), "w must be an integer"),
        (lambda d: d.update(mu=[[0.0]]), "mu must have shape"),
        (lambda d: d.update(Sigma_central=[[1.0]]), "Sigma_central must have shape"),
        (lambda d: d.update(alpha=[1.0, -1.0, 1.0]), "alpha must be positive"),
        (lambda d: d.update(alpha_central=0.0), "alpha_central"),
        (lambda d: d["Sigma"][0][0].__setitem__(1, 99.0), r"Sigma\[0\] must be symmetric"),
        (lambda d: d.update(hoeffding_range=[[1.0, 0.0]] * 3), "hoeffding_range"),
        (lambda d: d.update(n_windows=0), "n_windows"),
        (lambda d: d.update(seed="x"), "seed"),
        (lambda d: d.update(notes=3), "notes"),
    ],
)
def test_from_json_names_the_bad_field(tmp_path, edit, match):
    """Loading validates every field and the error names the field at fault."""
    scalar = (
        "gamma",
        "w: expected a positive integer",
        "w must be an integer",
        "n_windows",
        "seed",
    )
    with pytest.raises(ParameterError if match in scalar else DimensionError, match=match):
        AMSBounds.from_json(_edited(tmp_path, edit))


def test_from_json_rejects_invalid_json(tmp_path):
    """A file that is not JSON gives a DimensionError naming the file."""
    p = tmp_path / "x.json"
    p.write_text("{not json")
    with pytest.raises(DimensionError, match="not valid JSON"):
        AMSBounds.from_json(p)


def test_nonfinite_bounds_cannot_be_written(tmp_path):
    """A bound with a NaN is refused at construction, so invalid JSON is never written."""
    b = calibrate_from_deviations(_runs(), 0.01, 3)
    data = b.to_dict()
    data["alpha"] = [float("nan")] * 3
    with pytest.raises(DimensionError, match="alpha must be finite"):
        AMSBounds.from_dict(data)


# --------------------------------------------------------------------------- properties


@given(psd_matrices(), gammas)
def test_property_identity_holds_at_optimum(S, gamma):
    """For any PSD Σ (d ≤ 8) and γ, α = tr(Σ(I − 2ζ*Σ)⁻¹) at the returned ζ*."""
    thr = chernoff_threshold(S, gamma)
    assert thr.identity_residual <= IDENTITY_RTOL
    assert thr.alpha == pytest.approx(trace_identity(S, thr.zeta), rel=1e-7)


@given(psd_matrices(), gammas)
def test_property_bound_equals_gamma_at_alpha(S, gamma):
    """The Chernoff tail bound evaluated at α is γ: α is exactly the γ-level threshold."""
    thr = chernoff_threshold(S, gamma)
    assert chernoff_tail_bound(S, thr.alpha) == pytest.approx(gamma, rel=1e-8)


@given(psd_matrices(), gammas)
def test_property_alpha_is_the_minimum_over_zeta(S, gamma):
    """No ζ on a fine grid of (0, 1/(2λ_max)) gives a smaller threshold than α."""
    thr = chernoff_threshold(S, gamma)
    lam = thr.eigenvalues
    t = np.linspace(1e-4, 1 - 1e-6, 2001)
    zeta = t / (2 * lam[0])
    logdet = np.log1p(-2 * zeta[:, None] * lam[None, :]).sum(axis=1)
    grid = -(np.log(gamma) + 0.5 * logdet) / zeta
    assert thr.alpha <= grid.min() * (1 + 1e-12)


@given(psd_matrices(), gammas)
def test_property_alpha_between_one_dimensional_brackets(S, gamma):
    """α_1D(λ_max) ≤ α(Σ) ≤ α_1D(tr Σ), and α > 2λ_max ln(1/γ), α > tr Σ = E[χ]."""
    thr = chernoff_threshold(S, gamma)
    lo = chernoff_threshold([[thr.lambda_max]], gamma).alpha
    hi = chernoff_threshold([[thr.trace]], gamma).alpha
    assert lo * (1 - 1e-9) <= thr.alpha <= hi * (1 + 1e-9)
    assert thr.alpha > 2 * thr.lambda_max * math.log(1 / gamma)
    assert thr.alpha > thr.trace


@given(psd_matrices(), gammas, st.floats(1e-3, 1e3))
def test_property_alpha_is_positively_homogeneous(S, gamma, c):
    """α(cΣ) = c·α(Σ) for c > 0."""
    assert chernoff_threshold(c * S, gamma).alpha == pytest.approx(
        c * chernoff_threshold(S, gamma).alpha, rel=1e-9
    )


@given(psd_matrices(), gammas, gammas)
def test_property_alpha_monotone_in_gamma(S, g1, g2):
    """γ₁ < γ₂ implies α(γ₁) ≥ α(γ₂)."""
    lo, hi = sorted((g1, g2))
    assert chernoff_threshold(S, lo).alpha >= chernoff_threshold(S, hi).alpha * (1 - 1e-12)


@given(psd_matrices(min_dim=2), gammas, st.data())
def test_property_principal_submatrix_lowers_alpha(S, gamma, data):
    """Dropping coordinates (a principal submatrix of Σ) never raises α."""
    d = S.shape[0]
    keep = data.draw(st.lists(st.integers(0, d - 1), min_size=1, max_size=d - 1, unique=True))
    sub = S[np.ix_(keep, keep)]
    assert chernoff_threshold(sub, gamma).alpha <= chernoff_threshold(S, gamma).alpha * (1 + 1e-12)


@given(psd_matrices(), psd_matrices(), gammas)
def test_property_weight_equals_symmetrised_product(S, Mraw, gamma):
    """α(Σ, M) = α(M^{1/2}ΣM^{1/2}, I) = α(Σ^{1/2}MΣ^{1/2}, I)."""
    d = min(S.shape[0], Mraw.shape[0])
    S, M = S[:d, :d], Mraw[:d, :d]

    def sqrtm(A):
        lam, V = np.linalg.eigh(A)
        return (V * np.sqrt(np.clip(lam, 0, None))) @ V.T

    a = chernoff_threshold(S, gamma, M=M).alpha
    R, Q = sqrtm(M), sqrtm(S)
    assert a == pytest.approx(chernoff_threshold(R @ S @ R, gamma, tol=1e-7).alpha, rel=1e-7)
    assert a == pytest.approx(chernoff_threshold(Q @ M @ Q, gamma, tol=1e-7).alpha, rel=1e-7)


@given(psd_matrices(), gammas, st.integers(0, 2**32 - 1))
def test_property_rotation_invariance(S, gamma, seed):
    """α depends on Σ only through its spectrum: α(QΣQᵀ) = α(Σ) for orthogonal Q."""
    d = S.shape[0]
    Q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(d, d)))
    R = Q @ S @ Q.T
    assert chernoff_threshold(0.5 * (R + R.T), gamma, tol=1e-7).alpha == pytest.approx(
        chernoff_threshold(S, gamma).alpha, rel=1e-8
    )


@given(
    hnp.arrays(np.float64, st.integers(1, 40), elements=st.floats(0.0, 10.0)),
    st.integers(1, 6),
)
def test_property_decentralised_trigger_matches_offline_chi(series, w):
    """Fed a series step by step, the trigger fires exactly when the offline χ of the window ≥ α."""
    mu = np.full(w, 1.0)
    trig = DecentralisedChernoff([2.0], mu[None], w, rule="paper")
    fired = [bool(trig.update([x])[0]) for x in series]
    if len(series) < w:
        assert not any(fired)
        return
    chi = chi_statistic(windows(series, w), mu)
    assert fired[: w - 1] == [False] * (w - 1)
    assert fired[w - 1 :] == (chi >= 2.0).tolist()


# --------------------------------------------------------------------------- detection delay


@pytest.mark.parametrize(
    ("fired", "step", "delay"),
    [
        ([True, False, True], 0, 0),
        ([True, False, True], 1, 1),
        ([True, False, True], 2, 0),
        ([True, True, False, False], 2, None),
        ([False] * 5, 0, None),
    ],
)
def test_detection_delay_is_steps_to_first_trigger_at_or_after(fired, step, delay):
    """D_t = min{k >= step : fired[k]} − step; triggers before the event do not count."""
    assert detection_delay(fired, step) == delay


@pytest.mark.parametrize(
    ("fired", "step"), [([[True]], 0), ([True], 1), ([True], -1), ([True], 0.0)]
)
def test_detection_delay_refuses_bad_input(fired, step):
    """A 2-D log or a step outside the log raises DimensionError."""
    with pytest.raises(DimensionError):
        detection_delay(fired, step)


# --------------------------------------------------------------------------- exact threshold (#14)


@given(
    lam=st.floats(1e-3, 1e3),
    gamma=st.floats(-6.0, -0.5).map(lambda e: 10.0**e),
    d=st.integers(1, 12),
)
def test_exact_threshold_brackets_the_isotropic_quantile(lam, gamma, d):
    """Σ = λ I_d: χ/λ ~ χ²_d, so the quantile is λ·chi2.isf(γ, d); exact_threshold brackets
    it within a relative gap of 1e-5, with its tail bound <= γ."""
    from segsets.ams import exact_threshold

    t = exact_threshold(lam * np.eye(d), gamma)
    q = lam * chi2.isf(gamma, d)
    assert t.alpha_lower <= q * (1 + 1e-12) and q <= t.alpha * (1 + 1e-12)
    assert t.rel_gap <= 1e-5 and t.tail_upper <= gamma


@given(Sigma=psd_matrices(max_dim=5), gamma=st.floats(-4.0, -1.0).map(lambda e: 10.0**e))
def test_exact_threshold_never_exceeds_chernoff(Sigma, gamma):
    """The Chernoff α bounds the tail, so the quantile (and the exact α, to its gap) is
    below it; the exact α is also above the mean tr(Σ) for γ <= 0.1."""
    from segsets.ams import exact_threshold

    t = exact_threshold(Sigma, gamma)
    c = chernoff_threshold(Sigma, gamma)
    assert t.alpha_lower <= c.alpha and t.alpha <= c.alpha * (1 + 1e-5)
    assert t.alpha > np.trace(Sigma)


def test_exact_threshold_rank_deficient_and_weighted():
    """A zero eigenvalue contributes nothing (the floor only widens the bracket); M enters as
    the spectrum of MΣ (diag(2, 0)·I = diag(2, 0): 2·chi2.isf(γ, 1))."""
    from segsets.ams import exact_threshold

    t = exact_threshold(np.diag([1.0, 0.0]), 0.01, M=np.diag([2.0, 1.0]))
    q = 2.0 * chi2.isf(0.01, 1)
    assert t.alpha_lower <= q <= t.alpha and t.rel_gap < 1e-2


# --------------------------------------------------------------------------- empirical (#14)


def test_conformal_rank_is_exact_and_refuses_too_few():
    """k = ⌈(n+1)(1−γ)⌉ in exact arithmetic; fewer than conformal_min_windows(γ) scores
    are refused with ParameterError naming how many are needed."""
    from segsets.ams import conformal_min_windows, conformal_rank, empirical_threshold

    assert conformal_rank(99, 0.01) == 99 and conformal_rank(98, 0.01) == 99
    assert conformal_rank(9999, 1e-4) == 9999
    for g in (0.5, 0.1, 0.01, 1e-3, 1e-4, 0.3):
        n = conformal_min_windows(g)
        assert conformal_rank(n, g) <= n and conformal_rank(n - 1, g) > n - 1
    with pytest.raises(ParameterError, match="needs at least 99"):
        empirical_threshold(np.arange(98.0), 0.01)
    a = empirical_threshold(np.arange(99.0)[::-1], 0.01)
    assert a > 98.0 and np.nextafter(98.0, np.inf) == a  # fires exactly on χ > s_(k)


def test_empirical_threshold_with_ties_keeps_the_guarantee():
    """All scores equal: the threshold sits just above them, so a new equal score (ties)
    does not fire."""
    from segsets.ams import empirical_threshold

    assert empirical_threshold(np.ones(200), 0.01) > 1.0


def test_calibration_stores_exact_and_training_conditional_thresholds(tmp_path):
    """calibrate_from_deviations: exact α per robot and stacked equal exact_threshold(Σ);
    the empirical α is pac_threshold of the χ of the block windows of runs 1, 2, 3, 5, …
    around the μ̂ of runs 0, 4, …; the exact check counts the blocks reaching α_exact;
    all survive JSON; the triggers take threshold=."""
    from segsets.ams import block_windows, exact_threshold, pac_rank

    rng = np.random.default_rng(4)
    runs = [np.abs(rng.normal(0.1, 0.05, (400, 2))) for _ in range(5)]
    b = calibrate_from_deviations(runs, 0.01, 3, horizon=12)
    # scoring runs 1, 2, 3: windows 0, 4, 8, … of 398 → 100 blocks each
    assert b.horizon == 12 and b.n_conformal == 3 * 100 and b.delta == 0.05
    for i in range(2):
        assert b.alpha_exact[i] == exact_threshold(b.Sigma[i], 0.01).alpha
        assert b.alpha_exact[i] < b.alpha[i]
    assert b.alpha_central_exact == exact_threshold(b.Sigma_central, 0.01).alpha
    Wf = np.concatenate([windows(runs[r], 3) for r in (0, 4)])
    Wb = np.concatenate([block_windows(runs[r], 3) for r in (1, 2, 3)])
    mu = Wf.mean(axis=0)
    sc = np.einsum("kij,kij->ki", Wb - mu, Wb - mu)  # the same arithmetic as the calibration
    k = pac_rank(Wb.shape[0], 0.01, delta=0.05)
    assert k == 300  # (0.99)^300 = 0.049 <= δ, and k = 299 has tail 0.197 > δ
    for i in range(2):
        assert b.alpha_empirical[i] == np.nextafter(np.sort(sc[:, i])[k - 1], np.inf)
        assert (sc[:, i] >= b.alpha_empirical[i]).sum() <= Wb.shape[0] - k
    np.testing.assert_array_equal(b.mu_empirical, mu)
    sx = np.einsum("kij,kij->ki", Wb - b.mu, Wb - b.mu)
    np.testing.assert_array_equal(b.exact_exceedances, (sx >= b.alpha_exact).sum(axis=0))
    np.testing.assert_array_equal(b.exact_verified(), b.exact_exceedances == 0)
    p = tmp_path / "b.json"
    b.to_json(p)
    assert AMSBounds.from_json(p) == b
    trig = b.decentralised_trigger(threshold="empirical")
    np.testing.assert_array_equal(trig.alpha, b.alpha_empirical)
    assert b.centralised_trigger(threshold="exact").alpha == b.alpha_central_exact
    with pytest.raises(ParameterError, match="threshold"):
        b.thresholds(threshold="gaussian")


def test_empirical_refused_with_too_few_blocks_or_one_run():
    """One run, or too few blocks for γ at δ: no empirical threshold; asking for it says how
    many blocks are needed and the smallest γ the calibration supports; the exact threshold
    is then not verified and nothing claims P ≤ γ on the real deviations for it."""
    from segsets.ams import pac_smallest_gamma

    rng = np.random.default_rng(5)
    one = calibrate_from_deviations([np.abs(rng.normal(0.1, 0.05, (60, 2)))], 0.01, 3)
    assert one.alpha_empirical is None and one.n_conformal == 0
    few = calibrate_from_deviations([np.abs(rng.normal(0.1, 0.05, (30, 2)))] * 4, 0.01, 3)
    assert few.alpha_empirical is None and few.n_conformal == 3 * 7
    g_min = f"{pac_smallest_gamma(21, delta=0.05):.3g}"
    with pytest.raises(ParameterError, match=rf"at least 299 .*had 21; they support γ >= {g_min}"):
        few.decentralised_trigger(threshold="empirical")
    assert not few.exact_verified().any() and not few.claims_rate("exact")
    assert few.claims_rate("chernoff") and not few.claims_rate("empirical")
    assert "NOT verified" in few.claim("exact") and few.claim("empirical").startswith("refused")


def test_version_1_bounds_files_are_still_read(tmp_path):
    """A file of format version 1 (no exact/empirical fields, horizon in provenance) reads;
    its exact thresholds are computed from Σ, the empirical ones are None."""
    b = calibrate_from_deviations(_runs(), 0.01, 3, provenance={"horizon": 41})
    d = b.to_dict()
    for key in (
        "alpha_exact",
        "alpha_central_exact",
        "mu_empirical",
        "alpha_empirical",
        "mu_central_empirical",
        "alpha_central_empirical",
        "n_conformal",
        "horizon",
        "delta",
        "exact_exceedances",
        "exact_central_exceedances",
    ):
        d.pop(key)
    d["version"] = 1
    p = tmp_path / "v1.json"
    p.write_text(json.dumps(d))
    old = AMSBounds.from_json(p)
    np.testing.assert_array_equal(old.alpha_exact, b.alpha_exact)
    assert old.alpha_central_exact == b.alpha_central_exact and old.horizon == 41
    assert old.alpha_empirical is None and not old.claims_rate("exact")
    d["version"] = 4
    p.write_text(json.dumps(d))
    with pytest.raises(DimensionError, match="version"):
        AMSBounds.from_json(p)


def test_version_2_files_lose_their_marginal_empirical_thresholds(tmp_path):
    """A version-2 file (split-conformal thresholds on overlapping windows, whose marginal
    guarantee did not hold on held-out runs) reads without them and without the exact check."""
    b = calibrate_from_deviations(_runs(), 0.01, 3)
    d = b.to_dict()
    for key in ("delta", "exact_exceedances", "exact_central_exceedances"):
        d.pop(key)
    d["version"] = 2
    d["alpha_empirical"] = [1.0] * b.n_robots
    d["mu_empirical"] = b.mu.tolist()
    d["mu_central_empirical"] = b.mu_central.tolist()
    d["alpha_central_empirical"] = 1.0
    p = tmp_path / "v2.json"
    p.write_text(json.dumps(d))
    old = AMSBounds.from_json(p)
    assert old.alpha_empirical is None and old.delta is None and old.n_conformal is None
    np.testing.assert_array_equal(old.alpha_exact, b.alpha_exact)
    with pytest.raises(ParameterError, match="recalibrate"):
        old.thresholds(threshold="empirical")
    assert "not checked" in old.claim("exact") and not old.claims_rate("exact")
    d["delta"] = 0.05
    p.write_text(json.dumps(d))
    with pytest.raises(DimensionError, match="cannot carry"):
        AMSBounds.from_json(p)


# --------------------------------------------------------------------------- edge inputs (#14)


@pytest.mark.parametrize("fn", ["chernoff_threshold", "exact_threshold", "chernoff_tail_bound"])
@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"Sigma": [[1.0, 2.0], [2.0, 1.0]], "tol": float("nan")}, ParameterError, "tol"),
        ({"Sigma": np.eye(2), "tol": -1}, ParameterError, r"tol must be a finite .* \[0, 1\)"),
        ({"Sigma": np.eye(2), "tol": "1e-9"}, ParameterError, "tol"),
        ({"Sigma": np.eye(2) * (1 + 1j)}, DimensionError, "Sigma must be real"),
        ({"Sigma": np.eye(2) + 0j}, DimensionError, "Sigma must be real"),
        ({"Sigma": [["1", "0"], ["0", "1"]]}, DimensionError, "Sigma must be a real numeric"),
    ],
)
def test_edge_inputs_of_the_thresholds(fn, kwargs, error, match):
    """tol = NaN no longer switches the symmetry/PSD checks off ([[1, 2], [2, 1]] used to give
    α = 38.27); tol < 0 says what tol must be; a complex or string Σ is refused (not cast
    with a ComplexWarning)."""
    import warnings

    import segsets.ams as ams

    f = getattr(ams, fn)
    second = 5.0 if fn == "chernoff_tail_bound" else 0.01
    kwargs = dict(kwargs)
    S = kwargs.pop("Sigma")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(error, match=match):
            f(S, second, **kwargs)


@pytest.mark.parametrize("fn", ["chernoff_threshold", "exact_threshold"])
@pytest.mark.parametrize(
    ("gamma", "match"),
    [
        ("0.01", r"number in \(0, 1\); got '0.01'"),
        (True, "got True"),
        (None, "got None"),
        (2.0, "open interval"),
        (np.nan, "open interval"),
    ],
)
def test_gamma_must_be_a_number_in_the_open_unit_interval(fn, gamma, match):
    """γ as a string or bool is refused (it used to be accepted via float()); every bad γ is
    a ParameterError, as errors.py documents for scalar parameters."""
    import segsets.ams as ams

    with pytest.raises(ParameterError, match=match):
        getattr(ams, fn)(np.eye(2), gamma)


@pytest.mark.parametrize("fn", ["chernoff_threshold", "exact_threshold"])
def test_huge_sigma_is_scaled_not_called_degenerate(fn):
    """Σ = 1e300·I gives 1e300 × the threshold of I (no overflow inside); Σ = 1e308·I, whose
    α exceeds the double range, says so instead of "no positive eigenvalue"."""
    import warnings

    import segsets.ams as ams

    f = getattr(ams, fn)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert f(1e300 * np.eye(2), 0.01).alpha == pytest.approx(
            1e300 * f(np.eye(2), 0.01).alpha, rel=1e-9
        )
        with pytest.raises(ParameterError, match="overflows double precision"):
            f(1e308 * np.eye(2), 0.01)
        assert ams.chernoff_tail_bound(1e308 * np.eye(2), 1e308) == 1.0


# --------------------------------------------------------------------------- training-conditional


@pytest.mark.parametrize("delta", [0.0, 1.0, "0.05", True, float("nan")])
def test_pac_functions_refuse_a_bad_delta(delta):
    """δ outside (0, 1), a string or a bool: ParameterError naming delta."""
    from segsets.ams import pac_min_scores, pac_threshold

    with pytest.raises(ParameterError, match="delta"):
        pac_threshold(np.arange(1000.0), 0.01, delta=delta)
    with pytest.raises(ParameterError, match="delta"):
        pac_min_scores(0.01, delta=delta)


def test_pac_threshold_refuses_too_few_scores_and_says_the_supported_gamma():
    """298 scores at γ = 0.01, δ = 0.05 (299 needed): one error with the count and γ_min."""
    from segsets.ams import pac_smallest_gamma, pac_threshold

    with pytest.raises(ParameterError, match=r"at least 299 .*got 298 .*γ >= 0\.01"):
        pac_threshold(np.arange(298.0), 0.01)
    assert pac_smallest_gamma(298) > 0.01 > pac_smallest_gamma(299)
    with pytest.raises(DimensionError, match="1-D"):
        pac_threshold(np.zeros((300, 2)), 0.01)


def test_block_windows_never_share_a_step():
    """Consecutive block windows of one run are w + 1 steps apart and never overlap."""
    from segsets.ams import block_windows

    x = np.arange(23.0)
    B = block_windows(x, 4)
    assert B.shape == (4, 4) and np.all(B[1:, 0] - B[:-1, -1] == 2.0)
    np.testing.assert_array_equal(B[:, 0], [0.0, 5.0, 10.0, 15.0])

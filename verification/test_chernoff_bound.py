"""Claims about the Chernoff threshold of Sec. IV (reconstructed), each checked by one test.

Notation: χ = (d − μ̂)ᵀ M (d − μ̂), L = ln(1/γ), λ_i the eigenvalues of MΣ, and
α(L) = min_ζ (L + g(ζ))/ζ with g(ζ) = −½ Σ ln(1 − 2ζλ_i) (this is the paper's
α = min_ζ −(1/ζ) ln(γ √det(I − 2ζMΣ))).

(a) Validity. For Gaussian windows d − μ ~ N(0, Σ) the Monte Carlo tail P̂[χ ≥ α]
    stays below γ plus four binomial standard errors, for γ ∈ {1e-3, 1e-2, 5e-2} and
    several Σ (isotropic, AR(1)-correlated, rank-deficient, 15-dimensional as for the
    centralised trigger of 5 robots with w = 3). The bound is loose: in 1-D the exact
    tail at α is γ/40 … γ/20. Also end to end: α, μ̂, Σ estimated
    from nominal Gaussian runs keep the false-trigger rate on fresh runs under γ.
    Limitation found: the guarantee rests on Gaussian windows. Real deviations are
    norms (δ̄ = ‖v[k] − v[k−1]‖ for nominal dynamics with measurement noise v), which
    are skewed; at the paper's γ = 0.01 the rate is still well under γ, but at
    γ = 1e-4, w = 6 it exceeds γ (about 2.5 γ).
(b) α decreases as γ grows (strictly), with slope dα/dL = 1/ζ* (envelope theorem).
(c) α increases with w for stationary AR(1) windows (Table III's claim) — indeed
    for any nested windows: Σ_w is a principal submatrix of Σ_{w+1}, so by Cauchy
    interlacing each sorted eigenvalue grows and one is added, which raises g(ζ)
    pointwise and shrinks the ζ-interval.
(d) α is concave in L = ln(1/γ): it is a pointwise minimum over ζ of functions
    affine in L. Asymptotically it is affine with slope 2λ_max. Surprise: Table III's
    w = 3 column (3.6531, 3.1310, 2.7395 at L = ln 1e4, ln 1e3, ln 1e2) is strictly
    convex in L, so it cannot come from an exact minimisation of this bound for one Σ;
    its w = 6 column is concave, as it must be.
(e) Versus Markov (P[χ ≥ α] ≤ tr(MΣ)/α): for every Σ and every γ < γ₀ ≈ 0.149 the
    Chernoff threshold is smaller than Markov's tr(MΣ)/γ (equivalently the Chernoff
    bound at α, which is γ, is below tr(MΣ)/α). γ₀ is the crossover of the worst case,
    rank one (Schur-convexity of g in λ). Above γ₀ Markov can win: it is not
    "always tighter".
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.special import lambertw
from scipy.stats import chi2

from segsets.ams import (
    calibrate_from_deviations,
    chernoff_tail_bound,
    chernoff_threshold,
    chi_statistic,
    windows,
)

N_MC = 200_000
GAMMAS = (1e-3, 1e-2, 5e-2)


def ar1_cov(w: int, rho: float, s2: float = 1.0) -> np.ndarray:
    """Covariance of w consecutive samples of a stationary AR(1) with innovation variance s2."""
    i = np.arange(w)
    return s2 / (1 - rho**2) * rho ** np.abs(i[:, None] - i[None, :])


def random_cov(d: int, seed: int, spread: float = 2.0) -> np.ndarray:
    """A random covariance with log-spread eigenvalues (condition number 10**spread)."""
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.normal(size=(d, d)))
    lam = 10.0 ** rng.uniform(-spread, 0.0, size=d)
    S = (Q * lam) @ Q.T
    return 0.5 * (S + S.T)


SIGMAS = {
    "iid_w3": 0.5 * np.eye(3),
    "ar1_w3_rho0.8": ar1_cov(3, 0.8),
    "ar1_w6_rho0.9": ar1_cov(6, 0.9, 0.1),
    "rank1_d4": np.outer([1.0, 2.0, 0.0, -1.0], [1.0, 2.0, 0.0, -1.0]),
    "random_d15": random_cov(15, seed=3),
}


def alpha1d(L: float) -> float:
    """Rank-one closed form α/λ = −W₋₁(−e^{−1−2L})."""
    return float(-lambertw(-math.exp(-1.0 - 2.0 * L), k=-1).real)


# --------------------------------------------------------------------------- (a) validity


@pytest.mark.parametrize("name", sorted(SIGMAS))
def test_a_monte_carlo_tail_below_gamma(name):
    """(a) For d ~ N(0, Σ), P̂[χ ≥ α(γ)] ≤ γ + 4·√(γ(1−γ)/N) for γ ∈ {1e-3, 1e-2, 5e-2}."""
    S = SIGMAS[name]
    rng = np.random.default_rng(20240601)
    lam, V = np.linalg.eigh(S)
    R = V * np.sqrt(np.clip(lam, 0.0, None))
    d = rng.standard_normal((N_MC, S.shape[0])) @ R.T
    chi = chi_statistic(d, np.zeros(S.shape[0]))
    for gamma in GAMMAS:
        alpha = chernoff_threshold(S, gamma).alpha
        rate = float(np.mean(chi >= alpha))
        margin = 4.0 * math.sqrt(gamma * (1 - gamma) / N_MC)
        assert rate <= gamma + margin, (name, gamma, rate)


@pytest.mark.parametrize("gamma", GAMMAS)
def test_a_bound_is_conservative_by_a_factor_20_to_40_in_one_dimension(gamma):
    """(a) The bound is valid but loose: for χ = σ²χ²₁ the exact tail at α(γ) lies between
    γ/40 and γ/20 for γ ∈ {1e-3, 1e-2, 5e-2} (so nominal false triggers are much rarer than γ)."""
    exact = chi2.sf(chernoff_threshold([[2.5]], gamma).alpha / 2.5, df=1)
    assert gamma / 40 < exact < gamma / 20


def _gaussian_ar1_runs(rng, n_runs: int, T: int, n: int, rho: float = 0.6) -> list[np.ndarray]:
    z = rng.normal(size=(n_runs, T, n)) * 0.3
    x = np.empty_like(z)
    x[:, 0] = z[:, 0] / math.sqrt(1 - rho**2)
    for k in range(1, T):
        x[:, k] = rho * x[:, k - 1] + z[:, k]
    return list(x + 1.0)


def _rates(bounds, runs: list[np.ndarray]) -> tuple[np.ndarray, float, int]:
    W = np.concatenate([windows(x, bounds.w) for x in runs])  # (N, n, w)
    dec = (chi_statistic(W, bounds.mu) >= bounds.alpha).mean(axis=0)
    chi_c = chi_statistic(W.reshape(W.shape[0], -1), bounds.mu_central)
    return dec, float(np.mean(chi_c >= bounds.alpha_central)), W.shape[0]


@pytest.mark.parametrize("gamma", [1e-3, 1e-2])
def test_a_calibrated_false_trigger_rate_gaussian(gamma):
    """(a) Calibrated on nominal Gaussian AR(1) runs (5 robots, w = 3), the decentralised and
    centralised false-trigger rates on fresh runs are ≤ γ + 4·√(γ w / N) (w inflates the
    binomial variance for overlapping windows)."""
    rng = np.random.default_rng(7)
    b = calibrate_from_deviations(_gaussian_ar1_runs(rng, 200, 100, 5), gamma, 3, seed=7)
    dec, cen, N = _rates(b, _gaussian_ar1_runs(rng, 2000, 100, 5))
    margin = 4.0 * math.sqrt(gamma * b.w / N)
    assert np.all(dec <= gamma + margin), dec
    assert cen <= gamma + margin, cen


def _norm_deviation_runs(rng, n_runs: int, T: int, n: int = 1) -> list[np.ndarray]:
    """δ̄[k] = ‖v[k] − v[k−1]‖ with v ~ N(0, 0.1²I₂): nominal deviations of e[k+1] = e[k] + B u
    (A = I) when the MPC is fed noisy measured states, so e[1|k−1] carries v[k−1]."""
    v = rng.normal(size=(n_runs, T + 1, n, 2)) * 0.1
    return list(np.linalg.norm(v[:, 1:] - v[:, :-1], axis=-1))


def test_a_norm_deviations_at_paper_gamma_stay_below_gamma():
    """(a) For realistic, non-Gaussian norm deviations at the paper's γ = 0.01, w = 3, the
    false-trigger rate on fresh runs is below γ (the Gaussian model is adequate there)."""
    rng = np.random.default_rng(11)
    b = calibrate_from_deviations(_norm_deviation_runs(rng, 300, 100, 5), 0.01, 3)
    dec, cen, N = _rates(b, _norm_deviation_runs(rng, 600, 100, 5))
    margin = 4.0 * math.sqrt(0.01 * 3 / N)
    assert np.all(dec <= 0.01 + margin), dec
    assert cen <= 0.01 + margin, cen


def test_a_norm_deviations_break_the_bound_at_small_gamma():
    """(a, limitation) For norm deviations at γ = 1e-4, w = 6, the false-trigger rate exceeds
    γ + 4·√(γ w / N): δ̄ is a skewed norm, not Gaussian, and the guarantee does not carry over.
    (With 190k calibration windows the estimation error of Σ cannot explain it.)"""
    rng = np.random.default_rng(5)
    gamma, w = 1e-4, 6
    b = calibrate_from_deviations(_norm_deviation_runs(rng, 2000, 100), gamma, w)
    dec, _, N = _rates(b, _norm_deviation_runs(rng, 2000, 1000))
    margin = 4.0 * math.sqrt(gamma * w / N)
    assert dec[0] > gamma + margin, (dec, gamma + margin)


# --------------------------------------------------------------------------- (b) monotone in γ


@pytest.mark.parametrize("name", sorted(SIGMAS))
def test_b_alpha_strictly_decreases_as_gamma_grows(name):
    """(b) On a grid γ ∈ [1e-12, 0.9], α(γ) is strictly decreasing."""
    gam = np.logspace(-12, math.log10(0.9), 60)
    alpha = np.array([chernoff_threshold(SIGMAS[name], g).alpha for g in gam])
    assert np.all(np.diff(alpha) < 0)


@pytest.mark.parametrize("name", sorted(SIGMAS))
def test_b_slope_in_log_inverse_gamma_is_one_over_zeta(name):
    """(b) dα/dL = 1/ζ*(L) > 0 (envelope theorem), checked by central differences."""
    for L in (0.5, 3.0, 10.0):
        h = 1e-4
        up = chernoff_threshold(SIGMAS[name], math.exp(-(L + h))).alpha
        dn = chernoff_threshold(SIGMAS[name], math.exp(-(L - h))).alpha
        zeta = chernoff_threshold(SIGMAS[name], math.exp(-L)).zeta
        assert (up - dn) / (2 * h) == pytest.approx(1.0 / zeta, rel=1e-5)


# --------------------------------------------------------------------------- (c) monotone in w


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.9, -0.6])
@pytest.mark.parametrize("gamma", [1e-4, 1e-3, 1e-2])
def test_c_alpha_increases_with_window_length_ar1(rho, gamma):
    """(c) For stationary AR(1) windows, α(w) is strictly increasing in w = 1, …, 12."""
    alpha = [chernoff_threshold(ar1_cov(w, rho), gamma).alpha for w in range(1, 13)]
    assert all(a < b for a, b in itertools.pairwise(alpha))


def test_c_calibrated_alpha_increases_from_w3_to_w6():
    """(c) Data-driven, as in Table III: centralised and every decentralised α calibrated on
    the same nominal runs is larger for w = 6 than for w = 3, at γ = 1e-4, 1e-3, 1e-2."""
    runs = _norm_deviation_runs(np.random.default_rng(3), 100, 60, 5)
    for gamma in (1e-4, 1e-3, 1e-2):
        b3 = calibrate_from_deviations(runs, gamma, 3)
        b6 = calibrate_from_deviations(runs, gamma, 6)
        assert b6.alpha_central > b3.alpha_central
        assert np.all(b6.alpha > b3.alpha)


# --------------------------------------------------------------------------- (d) shape in ln(1/γ)


@pytest.mark.parametrize("name", sorted(SIGMAS))
def test_d_alpha_is_concave_in_log_inverse_gamma(name):
    """(d) Second differences of α on an even grid L ∈ [0.01, 50] are ≤ 0 (up to rounding)."""
    L = np.linspace(0.01, 50.0, 400)
    alpha = np.array([chernoff_threshold(SIGMAS[name], math.exp(-x)).alpha for x in L])
    second = alpha[2:] - 2 * alpha[1:-1] + alpha[:-2]
    assert np.all(second <= 1e-9 * alpha[1:-1])
    assert second.min() < 0  # strictly concave somewhere, not merely affine


@pytest.mark.parametrize("name", sorted(SIGMAS))
def test_d_alpha_is_asymptotically_affine_with_slope_two_lambda_max(name):
    """(d) As L → ∞ the slope 1/ζ* of α(L) decreases to 2λ_max (within 1% at L = 700, near
    the smallest float γ)."""
    lam_max = float(np.linalg.eigvalsh(SIGMAS[name])[-1])
    slopes = [1.0 / chernoff_threshold(SIGMAS[name], math.exp(-L)).zeta for L in (10, 100, 700)]
    assert slopes[0] > slopes[1] > slopes[2] > 2 * lam_max
    assert slopes[2] == pytest.approx(2 * lam_max, rel=1e-2)


def test_d_paper_table_iii_w3_column_is_not_concave():
    """(d) Table III, w = 3: the second difference in L (step ln 10) is +0.1306 > 0, which no
    exact Chernoff threshold of a fixed Σ can produce; the w = 6 column's is −0.0528 ≤ 0.
    Both columns do satisfy the printed monotonicity claims (γ↓ ⇒ α↑, w↑ ⇒ α↑)."""
    w3 = np.array([2.7395, 3.1310, 3.6531])  # γ = 1e-2, 1e-3, 1e-4 (L increasing)
    w6 = np.array([4.0963, 4.8639, 5.5787])
    assert w3[2] - 2 * w3[1] + w3[0] == pytest.approx(0.1306, abs=1e-4)
    assert w6[2] - 2 * w6[1] + w6[0] == pytest.approx(-0.0528, abs=1e-4)
    assert np.all(np.diff(w3) > 0) and np.all(np.diff(w6) > 0) and np.all(w6 > w3)


# --------------------------------------------------------------------------- (e) versus Markov


def _markov_crossover() -> float:
    """γ₀ solving α_rank1(γ₀)/λ = 1/γ₀, i.e. −W₋₁(−e^{−1−2L}) = e^L."""
    L0 = brentq(lambda L: alpha1d(L) - math.exp(L), 1e-3, 5.0)
    return math.exp(-L0)


def test_e_markov_crossover_value():
    """(e) The rank-one crossover γ₀ where Chernoff and Markov thresholds coincide is ≈ 0.149."""
    assert _markov_crossover() == pytest.approx(0.1490, abs=5e-4)


@pytest.mark.parametrize("seed", range(6))
def test_e_chernoff_tighter_than_markov_below_crossover(seed):
    """(e) For random Σ (d = 1 … 15) and every γ ≤ 0.99·γ₀, α < tr(Σ)/γ and, equivalently,
    the Chernoff bound at α (= γ) is below Markov's tr(Σ)/α."""
    rng = np.random.default_rng(seed)
    g0 = _markov_crossover()
    for d in (1, 2, 3, 6, 15):
        S = random_cov(d, seed=int(rng.integers(1 << 30)), spread=3.0)
        tr = float(np.trace(S))
        for gamma in np.logspace(-10, math.log10(0.99 * g0), 25):
            alpha = chernoff_threshold(S, gamma).alpha
            assert alpha < tr / gamma
            assert chernoff_tail_bound(S, alpha) < tr / alpha


def test_e_markov_can_be_tighter_above_crossover():
    """(e) Not always tighter: for rank-one Σ and γ = 0.3 > γ₀, Markov's threshold is smaller,
    while for an isotropic 15-dimensional Σ Chernoff still wins at γ = 0.3."""
    rank1 = np.diag([1.0, 0.0, 0.0])
    assert chernoff_threshold(rank1, 0.3).alpha > 1.0 / 0.3
    assert chernoff_threshold(np.eye(15), 0.3).alpha < 15.0 / 0.3

r"""Claims of the two thresholds beside Chernoff's (issue #14).

**Exact** (:func:`segsets.ams.exact_threshold`). For ``χ = Σ λ_i z_i²`` (z i.i.d. N(0, 1)),
the returned ``[alpha_lower, alpha]`` contains the (1 − γ)-quantile, and
``P[χ ≥ alpha] <= γ``. *Proof.* Ruben's mixture ``P[χ <= x] = Σ_k a_k F_{d+2k}(x/β)``
with ``β = min λ`` has ``a_k >= 0``, ``Σ a_k = 1`` (power series of
``a_0 Π(1 − g_j s)^{−1/2}`` at ``s = 1``, ``g_j = 1 − β/λ_j ∈ [0, 1)``); ``S_{d+2k}`` is
increasing in k, so the K-term partial sum plus the neglected mass R bounds the tail above
and the partial sum plus ``R·S_{d+2K}`` bounds it below. Raising eigenvalues makes χ
stochastically larger and dropping them smaller, so the floor at ``λ_max/EXACT_KAPPA``
keeps both directions. The returned points are *checked* against the bounds (not only
found by a root search). The remaining caveat is floating-point evaluation of the χ²
survival functions, covered by ``EXACT_FP_MARGIN`` = 1e-12 at the γ used here. ∎
Checked here against an independent closed form (eigenvalues in equal pairs make χ a
hypoexponential sum) and by Monte Carlo on the calibrated covariances.

**Empirical** (:func:`segsets.ams.empirical_threshold`). If the n calibration scores and a
new score are exchangeable, ``P[χ_new > s_(k)] <= (n + 1 − k)/(n + 1) <= γ`` with
``k = ⌈(n + 1)(1 − γ)⌉``. *Proof.* ``χ_new > s_(k)`` means at least k of the n others lie
strictly below it, so its rank among all n + 1 (ties broken at random) is at least k + 1;
by exchangeability each rank has probability 1/(n + 1). ∎ Checked on i.i.d. heavy-tailed
scores, where it is also nearly tight. Windows of one closed-loop run overlap and are not
exchangeable; what that costs on real deviations is measured by
``paper_figures/table_false_triggers.py``.

**Training-conditional** (:func:`segsets.ams.pac_threshold`, what ``AMSBounds`` calls
"empirical"). For n independent scores from F and ``k`` the smallest rank with
``P[Bin(n, 1 − γ) >= k] <= δ``, ``P[1 − F(s_(k)) > γ] <= δ``. *Proof.* With
``X_j = F⁻¹(U_j)``, ``F(s_(k)) >= U_(k)``, and ``U_(k) < 1 − γ`` iff at least k of the
``U_j`` lie below ``1 − γ``, a ``Bin(n, 1 − γ)`` count. ∎ Checked: the rank against an
exact rational binomial tail, and the guarantee on heavy-tailed i.i.d. scores, where the
marginal rule visibly fails it.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from segsets.ams import (
    EXACT_KAPPA,
    check_threshold,
    chernoff_threshold,
    conformal_rank,
    empirical_threshold,
    exact_threshold,
    pac_min_scores,
    pac_rank,
    pac_smallest_gamma,
    pac_threshold,
)
from verification import _ams_support as sup


def paired_tail(lam: np.ndarray, x: float) -> float:
    """Closed form for eigenvalues in equal pairs: with distinct λ_i, each twice,
    χ = Σ_i λ_i (z² + z'²) = Σ_i 2λ_i E_i (E_i standard exponential), a hypoexponential
    sum: P[χ > x] = Σ_i Π_{j≠i} μ_j/(μ_j − μ_i) · exp(−μ_i x), μ_i = 1/(2λ_i)."""
    mu = 1.0 / (2.0 * np.asarray(lam, dtype=float))
    out = 0.0
    for i in range(mu.size):
        c = np.prod([mu[j] / (mu[j] - mu[i]) for j in range(mu.size) if j != i])
        out += c * math.exp(-mu[i] * x)
    return float(out)


#: distinct eigenvalues, each used twice (spreads 4, 20 and 1e5: the last meets the floor)
PAIRS = [np.array([1.0, 0.25]), np.array([1.0, 0.5, 0.2, 0.05]), np.array([1.0, 0.3, 1e-5])]


@pytest.mark.parametrize("gamma", [1e-2, 1e-3, 1e-4])
@pytest.mark.parametrize("k", range(len(PAIRS)))
def test_exact_threshold_agrees_with_a_closed_form(gamma, k):
    """Against the closed form of paired eigenvalues (an independent method): the true tail
    at alpha is <= γ and at alpha_lower >= γ; the bracket is narrow (< 1e-5 relative, or
    < 1e-2 when an eigenvalue lies below the floor λ_max/EXACT_KAPPA = λ_max/100)."""
    lam = PAIRS[k]
    t = exact_threshold(np.diag(np.repeat(lam, 2)), gamma)
    assert paired_tail(lam, t.alpha) <= gamma * (1 + 1e-9)
    assert paired_tail(lam, t.alpha_lower) >= gamma * (1 - 1e-9)
    assert t.rel_gap < (1e-5 if lam.max() / lam.min() < EXACT_KAPPA else 1e-2), t.rel_gap
    assert t.alpha < chernoff_threshold(np.diag(np.repeat(lam, 2)), gamma).alpha


def test_exact_threshold_on_the_calibrated_windows_monte_carlo():
    """On the paper scenario's calibrated Σ_i (w = 3) and the stacked Σ: Gaussian windows
    exceed the exact α at a rate <= γ + 4 standard errors (200 000 draws), and the
    Chernoff α is 1.3–2.1× the exact one at γ = 0.01."""
    b = sup.bounds()
    rng = np.random.default_rng(11)
    n = 200_000
    for S, a_ex, a_ch in [
        *zip(b.Sigma, b.alpha_exact, b.alpha, strict=True),
        (b.Sigma_central, b.alpha_central_exact, b.alpha_central),
    ]:
        lam = np.clip(np.linalg.eigvalsh(S), 0, None)
        chi = (rng.standard_normal((n, lam.size)) ** 2) @ lam
        rate = float(np.mean(chi >= a_ex))
        assert rate <= b.gamma + 4 * math.sqrt(b.gamma * (1 - b.gamma) / n), rate
        assert 1.3 <= a_ch / a_ex <= 2.1, a_ch / a_ex
        assert a_ex == exact_threshold(S, b.gamma).alpha
        assert a_ch == chernoff_threshold(S, b.gamma).alpha


@pytest.mark.parametrize(("n", "gamma"), [(99, 0.01), (250, 0.01), (1999, 0.002)])
def test_conformal_guarantee_on_exchangeable_scores(n, gamma):
    """I.i.d. lognormal scores (heavy tailed, no Gaussian anywhere): over 20 000 trials the
    new score exceeds the threshold at a rate within 4 standard errors of
    (n + 1 − k)/(n + 1) <= γ — the guarantee holds and is tight."""
    rng = np.random.default_rng(3)
    trials = 20_000 if n < 1000 else 4000
    k = conformal_rank(n, gamma)
    exact = (n + 1 - k) / (n + 1)
    assert exact <= gamma
    hits = 0
    for _ in range(trials):
        s = rng.lognormal(0.0, 1.5, n + 1)
        hits += s[-1] >= empirical_threshold(s[:-1], gamma)
    se = math.sqrt(exact * (1 - exact) / trials)
    assert abs(hits / trials - exact) <= 4 * se + 1 / trials, (hits / trials, exact)


# --------------------------------------------------------------------------- training-conditional


def _binom_tail_exact(n: int, q: Fraction, k: int) -> Fraction:
    """P[Bin(n, q) >= k] in exact rational arithmetic (no scipy)."""
    return sum(
        (Fraction(math.comb(n, j)) * q**j * (1 - q) ** (n - j) for j in range(k, n + 1)),
        Fraction(0),
    )


@pytest.mark.parametrize(
    ("n", "gamma", "delta"), [(60, 0.05, 0.1), (200, 0.02, 0.05), (40, 0.1, 0.2)]
)
def test_pac_rank_is_the_smallest_rank_whose_binomial_tail_is_at_most_delta(n, gamma, delta):
    """k = pac_rank(n, γ, δ) has P[Bin(n, 1 − γ) >= k] <= δ < P[Bin(n, 1 − γ) >= k − 1],
    checked in exact rational arithmetic (γ, δ read as their binary values)."""
    k = pac_rank(n, gamma, delta=delta)
    q, d = 1 - Fraction(gamma), Fraction(delta)
    assert k is not None and _binom_tail_exact(n, q, k) <= d
    assert k == 1 or _binom_tail_exact(n, q, k - 1) > d


def test_pac_sizes_agree_with_their_definitions():
    """pac_min_scores is the least n with (1 − γ)^n <= δ; pac_smallest_gamma(n) the least γ
    with it (up to the rounding of 1 − γ); pac_rank is None exactly below pac_min_scores."""
    for g, d in [(0.01, 0.05), (0.001, 0.05), (0.05, 0.1), (1e-4, 0.01)]:
        n = pac_min_scores(g, delta=d)
        assert (1 - g) ** n <= d < (1 - g) ** (n - 1)
        assert pac_rank(n, g, delta=d) is not None and pac_rank(n - 1, g, delta=d) is None
        gm = pac_smallest_gamma(n, delta=d)
        assert gm <= g and (1 - gm) ** n <= d
        assert (1 - gm * (1 - 1e-9)) ** n > d  # minimal up to the rounding of 1 − γ


@pytest.mark.parametrize(("n", "gamma", "delta"), [(500, 0.01, 0.1), (2000, 0.005, 0.05)])
def test_pac_threshold_is_training_conditional_and_the_marginal_rule_is_not(n, gamma, delta):
    """I.i.d. Pareto scores, P[X > x] = x^(−3) (heavy tailed, no Gaussian anywhere): over 400
    calibration sets the share whose threshold has true rate > γ is at most δ (within 3
    binomial standard errors) for pac_threshold; for the marginal split-conformal threshold
    it is far above δ (its rate is ≈ γ on average, so about half the sets exceed γ)."""
    rng = np.random.default_rng(11)
    trials = 400
    bad_pac = bad_marg = 0
    for _ in range(trials):
        s = rng.pareto(3.0, n) + 1.0
        bad_pac += pac_threshold(s, gamma, delta=delta) ** -3.0 > gamma
        bad_marg += empirical_threshold(s, gamma) ** -3.0 > gamma
    se = math.sqrt(delta * (1 - delta) / trials)
    assert bad_pac / trials <= delta + 3 * se, bad_pac / trials
    assert bad_marg / trials > 0.3, bad_marg / trials


def test_check_threshold_verifies_exactly_the_thresholds_above_the_pac_order_statistic():
    """check_threshold(s, α).verified ⇔ α > s_(k) (so α >= pac_threshold(s)): the rate of a
    verified α is at most that of the PAC threshold, on the same 1 − δ event."""
    rng = np.random.default_rng(2)
    s = rng.lognormal(0.0, 1.0, 400)
    k = pac_rank(s.size, 0.01, delta=0.05)
    sk = np.sort(s)[k - 1]
    for a in (sk, float(np.nextafter(sk, np.inf)), 0.5 * sk, 2 * sk, float(s.max()) + 1.0):
        c = check_threshold(s, a, 0.01, delta=0.05)
        assert c.verified == (a > sk) and c.allowed == s.size - k
        assert c.exceedances == int(np.sum(s >= a))
    assert not check_threshold(s[:100], 1e9, 0.01).verified  # too few scores to tell

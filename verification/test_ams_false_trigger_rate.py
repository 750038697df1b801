"""False triggers of the calibrated Chernoff triggers on nominal runs (Sec. IV, Remark 5).

Claim checked: "γ is the tail probability that quantifies outlier likelihood when computing
α ... higher γ implies higher chance of false triggers" — i.e. on nominal data (no
perturbation) a trigger calibrated at γ fires with probability at most γ. Data: the paper's
scenario at the closest faithful horizon (:mod:`verification._ams_support`), noise
σ = 0.05, calibrated on runs of seed 0, tested on held-out runs of seed 1000.

Margin. Windows overlap (w consecutive windows share samples), so the binomial standard
error is inflated by √w: a rate r̂ over N windows "stays below γ" when
``r̂ <= γ + 4·√(γ(1 − γ)·w / N)`` (four inflated standard errors; the same rule as
``verification/test_chernoff_bound.py``).

(a1) Model. For the paper's model (A = I, B = hI) the simulator's nominal deviation is
     exactly ``δ̄_i[k] = ‖ν_i[k] − ν_i[j]‖``, ν_i the noise of robot i's measured error
     (``ē − e``) and j the last step at which robot i was fed its measurement (``j = k − 1``
     when always measured). Checked to 1e-9 in both cases. So nominal deviations are norms
     of Gaussian differences — Rayleigh-distributed, not Gaussian — whatever the MPC does.
(a2) Held-out simulations, offline: the false-trigger rates of every decentralised α_i and
     of the centralised α, over all windows of the held-out runs, stay below γ = 0.01 plus
     the margin. Measured: 0–0.009 (centralised 0.004) over 912 windows per robot in the
     default run; 0–0.02 (centralised 0.01) over 296 with SEGSETS_FAST.
(a3) Held-out simulations, in the loop: with the trigger deciding what the MPC is fed, the
     fraction of evaluated steps that trigger stays below γ plus the margin. Measured: no
     false trigger at all in 342 (fast: 111) evaluated steps, for both triggers. In the
     loop an untriggered robot's deviations all share the noise of its last fed
     measurement, ``δ̄[k] = ‖ν[k] − ν[j]‖``, a window law other than the calibration's;
     it fires *less* often (a model Monte Carlo gives ≈ 0.1–0.2 γ at γ = 0.01).
(a4) Tail, with the exact noise model of (a1) and the simulation-calibrated α (2·10^5 …
     1.2·10^6 windows): **the guarantee holds at the paper's γ = 0.01, and fails further
     out**. At γ = 0.01 every rate is below γ (0.15–0.7 γ). At γ = 1e-4 the centralised
     rate exceeds γ by far more than the margin (≈ 6–7 γ) and so does the worst
     decentralised one (≈ 4–5 γ). Reason: the bound assumes Gaussian windows; the
     upper tail of a Rayleigh norm is much heavier than that of the Gaussian with its mean
     and variance (at 4 scale units: e^{−8} ≈ 3·10^{-4} against ≈ 10^{-5}). Corrected
     statement: for norm deviations the Chernoff α is a valid false-trigger bound at
     γ = 0.01 (with a factor ≈ 2 to spare) but not a tail guarantee for γ ≤ 1e-4; the
     centralised 15-dimensional statistic is the first to break (already at γ = 1e-3,
     ≈ 1.8–2 γ, reported, not asserted; decentralised 0.3–1.6 γ there).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from segsets.ams import HeuristicTrigger, chi_statistic, windows
from segsets.sim import simulate
from verification import _ams_support as sup


def margin(gamma: float, w: int, N: int) -> float:
    """Four standard errors of a binomial rate over N windows, inflated by √w (overlap)."""
    return 4.0 * math.sqrt(gamma * (1.0 - gamma) * w / N)


def offline_rates(bounds, series) -> tuple[np.ndarray, float, int]:
    """False-trigger rates (per robot decentralised, centralised) over all windows."""
    W = np.concatenate([windows(x, bounds.w) for x in series])  # (N, n, w)
    dec = (chi_statistic(W, bounds.mu) >= bounds.alpha).mean(axis=0)
    cen = float(
        np.mean(chi_statistic(W.reshape(W.shape[0], -1), bounds.mu_central) >= bounds.alpha_central)
    )
    return dec, cen, W.shape[0]


# --------------------------------------------------------------------------- (a1) model


def _noise_of_errors(res) -> np.ndarray:
    return np.asarray(res.measured) - np.asarray(res.errors[:-1])


def test_a1_nominal_deviation_is_a_difference_of_measurement_noises():
    """(a1) Always measured: δ̄[k] = ‖ν[k] − ν[k−1]‖; never triggered (threshold 1e9):
    δ̄[k] = ‖ν[k] − ν[0]‖ — both to 1e-9, fallback steps of the MPC included."""
    fm, sets = sup.formation()
    res = simulate(fm, steps=30, noise_std=sup.NOISE, rng=5, horizon=sup.horizon(), sets=sets)
    nu = _noise_of_errors(res)
    np.testing.assert_allclose(
        res.deviation[1:], np.linalg.norm(nu[1:] - nu[:-1], axis=-1), rtol=0, atol=1e-9
    )
    blind = simulate(
        fm,
        steps=30,
        noise_std=sup.NOISE,
        rng=5,
        horizon=sup.horizon(),
        sets=sets,
        trigger=HeuristicTrigger(threshold=1e9, rule="paper"),
    )
    nu = _noise_of_errors(blind)
    np.testing.assert_allclose(
        blind.deviation[1:], np.linalg.norm(nu[1:] - nu[0], axis=-1), rtol=0, atol=1e-9
    )


# --------------------------------------------------------------------------- (a2) offline


def test_a2_held_out_offline_false_trigger_rate_below_gamma():
    """(a2) On held-out nominal runs (seed 1000; calibration seed 0), every decentralised
    rate and the centralised rate at γ = 0.01, w = 3 is <= γ + 4·√(γ(1−γ)w/N)."""
    b = sup.bounds()
    held = sup.held_out_data()
    assert held.seed != b.seed
    dec, cen, N = offline_rates(b, held.series)
    m = margin(sup.GAMMA, sup.W, N)
    print(
        f"\n(a2) N = {N} windows per robot; decentralised {np.round(dec, 4).tolist()}, "
        f"centralised {cen:.4f}; bound γ + margin = {sup.GAMMA + m:.4f}"
    )
    assert np.all(dec <= sup.GAMMA + m), dec
    assert cen <= sup.GAMMA + m, cen


# --------------------------------------------------------------------------- (a3) in the loop


@pytest.mark.parametrize("mode", ["decentralised", "centralised"])
def test_a3_in_loop_false_trigger_rate_below_gamma(mode):
    """(a3) With the trigger in the loop on nominal held-out runs (no relocation), the
    fraction of evaluated (full-window) steps that trigger is <= γ + margin."""
    fm, sets = sup.formation()
    b = sup.bounds()
    runs, steps = (3, 40) if sup.fast() else (6, 60)
    fired = []
    for r in range(runs):
        trig = b.trigger(mode, rule="paper")  # the statistic's own rate, no cap
        rng = np.random.default_rng(np.random.SeedSequence(sup.HELD_OUT_SEED + 1, spawn_key=(r,)))
        res = simulate(
            fm,
            steps=steps,
            noise_std=sup.NOISE,
            rng=rng,
            horizon=sup.horizon(),
            sets=sets,
            trigger=trig,
        )
        ev = np.asarray(res.trigger[sup.W :])  # steps k >= w: window full
        fired.append(ev if mode == "decentralised" else ev[:, :1])
    F = np.concatenate(fired)
    rate = F.mean(axis=0)
    m = margin(sup.GAMMA, sup.W, F.shape[0])
    print(
        f"\n(a3) {mode}: {F.shape[0]} evaluated steps, rate {np.round(rate, 4).tolist()}, "
        f"bound {sup.GAMMA + m:.4f}"
    )
    assert np.all(rate <= sup.GAMMA + m), rate


# --------------------------------------------------------------------------- (a4) the tail


def noise_model_series(fm, rng: np.random.Generator, runs: int, T: int) -> list[np.ndarray]:
    """Nominal deviations of (a1)'s exact model, always measured: ‖ν[k] − ν[k−1]‖."""
    nu = rng.normal(0.0, sup.NOISE, size=(runs, T + 1, len(fm.robots), 2))
    ne = sup.error_noise(fm, nu)
    return list(np.linalg.norm(ne[:, 1:] - ne[:, :-1], axis=-1))


def model_rates(
    fm, bounds, rng: np.random.Generator, runs: int, T: int, chunk: int = 200
) -> tuple[np.ndarray, float, int]:
    """offline_rates over ``runs`` model runs, drawn and counted ``chunk`` runs at a time."""
    hits_d, hits_c, N = np.zeros(len(fm.robots)), 0.0, 0
    for start in range(0, runs, chunk):
        dec, cen, n = offline_rates(
            bounds, noise_model_series(fm, rng, min(chunk, runs - start), T)
        )
        hits_d += dec * n
        hits_c += cen * n
        N += n
    return hits_d / N, hits_c / N, N


@pytest.mark.slow
def test_a4_tail_holds_at_paper_gamma_and_fails_at_small_gamma():
    """(a4) Simulation-calibrated bounds against 4·10^5 (γ = 0.01), 2·10^5 (1e-3) and 1.2·10^6
    (1e-4) windows of the exact noise model: at γ = 0.01 every rate <= γ; at γ = 1e-4 the
    centralised and the worst decentralised rate exceed γ + margin (Gaussian premise fails)."""
    fm, _ = sup.formation()
    data = sup.calibration_data()
    rng = np.random.default_rng(20250101)
    report = {}
    for gamma, runs in ((1e-2, 400), (1e-3, 200), (1e-4, 1200)):
        b = data.bounds(gamma, sup.W)
        dec, cen, N = model_rates(fm, b, rng, runs, 1000)
        m = margin(gamma, sup.W, N)
        report[gamma] = (dec / gamma, cen / gamma, N, m / gamma)
        print(
            f"\n(a4) γ = {gamma:g}: N = {N}; rate/γ decentralised "
            f"{np.round(dec / gamma, 2).tolist()}, centralised {cen / gamma:.2f}; "
            f"margin/γ {m / gamma:.3f}"
        )
        if gamma == 1e-2:
            assert np.all(dec <= gamma) and cen <= gamma  # holds, without needing the margin
        if gamma == 1e-4:
            assert cen > gamma + m, (cen, gamma + m)
            assert dec.max() > gamma + m, (dec, gamma + m)

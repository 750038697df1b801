r"""Claim: under the capped feed rule, AMS never costs convergence; under the paper's rule it can.

Setting and notation (the simulator's, :mod:`segsets.sim`)
-----------------------------------------------------------
For robot *i* at step *k*: true error ``e[k]`` (after that step's relocations), measured
error ``ē[k] = e[k] + ν[k]`` (``ν`` the noise of the measured *error*: ``−n_i`` for a
leader, ``n_L − n_i`` for a follower, ``n`` the position noise), applied error input
``u_e[k]``, fed error ``e_f[k]`` (``ē[k]`` when the trigger says "measured", else the
prediction ``e[1|k−1]``). The error dynamics are ``e[k+1] = A e[k] + B u_e[k] + r[k+1]``
with ``r[k]`` the jump of the true error caused by the relocations of step *k* (``−p`` for
the relocated robot, ``+p_L`` for the followers of a relocated leader; 0 at every other
step). Every plan the simulator applies (MPC plan, its tail, or holding still) starts
from the fed error: **(P)** ``e[1|k] = A e_f[k] + B u_e[k]``. Step 0 is always measured.

Rules (:data:`segsets.ams.AMS_RULES`): ``"paper"`` feeds the measurement only when the
statistic reaches its threshold; ``"capped"`` also feeds it whenever the robot has been
fed predictions for ``K`` (``max_predicted``) steps in a row.

Lemma 1 (the cap). Under ``"capped"``, for any deviations and any statistic, no robot is
fed a prediction in more than ``K`` consecutive steps; so the last measured step
``m(k) <= k`` satisfies ``k − m(k) <= K`` for every k.
*Proof.* The trigger keeps, per robot, the number ``c`` of consecutive predicted feeds; it
forces the measurement when ``c >= K`` and resets ``c`` to 0 on every measured feed, so
``c <= K`` after every update. ∎ (Checked for every trigger class on arbitrary deviation
sequences, hypothesis.)

Lemma 2 (the offset). Let ``ε[k] = e_f[k] − e[k]``. Then ``ε[k] = ν[k]`` at a measured
step and ``ε[k] = A ε[k−1] − r[k]`` at a predicted one, hence
``ε[k] = A^{k−m} ν[m] − Σ_{j=m+1}^{k} A^{k−j} r[j]`` with ``m = m(k)``.
*Proof.* Predicted: ``e_f[k] = e[1|k−1] = A e_f[k−1] + B u_e[k−1]`` by (P), and
``e[k] = A e[k−1] + B u_e[k−1] + r[k]``; subtract. Measured: by definition. Unroll. ∎
(Checked to 1e-9 on logged closed-loop runs, fallback steps included.)

Theorem (reduction to the always-measured loop). Let ``k_r`` be the step of the last
relocation (``−1`` without any), ``η = sup_k ‖ν[k]‖`` and ``c_K = max_{0<=j<=K} ‖A^j‖``.
Under ``"capped"``, for every ``k >= k_r + K`` every robot's fed error is its true error
plus ``ν'[k] = A^{k−m(k)} ν[m(k)]``, ``‖ν'[k]‖ <= c_K η``: the AMS closed loop from
``k_r + K`` on *is* the always-measured closed loop (``--ams off``) driven by the
measurement-error sequence ``ν'`` (the MPC, the collision avoidance and the fallbacks see
only fed errors and plans). For the paper's dynamics ``A = I``, ``c_K = 1`` and ``ν'[k] =
ν[m(k)]``: the same noise values, each repeated at most ``K + 1`` times.
*Proof.* Lemma 1 gives ``m(k) >= k − K >= k_r``, so no ``r[j]``, ``j ∈ (m(k), k]``, is
non-zero in Lemma 2. ∎

Corollary (convergence). Assume (A1) Remark 3: after every relocation each robot's error
is in Θ_N (checked by the simulator, ``res.remark3``); (A2) the always-measured loop
converges for every measurement-error sequence bounded by ``c_K η`` from every state
reached at ``k_r + K`` — every true error enters Ω_e and stays. Then under ``"capped"``
every robot's true error ends in Ω_e, and does so no later than the always-measured loop
started at ``k_r + K`` with ``ν'`` does. **(A2) needs the noise to be bounded**: with
Gaussian ``ν``, η is infinite and the statement holds only on the event ``sup ‖ν‖ <= η``
(for the run's T steps and n robots, of probability ``>= 1 − T·n·P[‖ν‖ > η]``). (A2) is an
assumption about the MPC under measurement errors, the same one ``--ams off`` rests on; it
is not proved here. What AMS adds — the only thing it can change — is bounded by the
Theorem: no new error beyond ``c_K η``, no offset living longer than K steps.

Proposition (the paper's rule has no such bound). Under ``"paper"`` with the decentralised
trigger, a constant deviation ``δ̄ ≡ c`` never fires when ``Σ_j (c − μ̂_j)² < α``, i.e. for
``c < c* = mean(μ̂) + √(α/w − var(μ̂))`` (``var`` the population variance of μ̂'s entries).
Without noise a constant offset ``ε`` gives ``δ̄ ≡ ‖ε‖`` (Lemma 2 with ``A = I``), so an
offset of norm below ``c*`` is fed for ever: the robot keeps it and, when ``‖ε‖`` exceeds its
distance to the boundary of Ω_e, ends outside Ω_e. Constructed below with bounds calibrated
on the robot's own noisy nominal runs; the README's example shows the same with noise
(robot 4 keeps an offset of 0.112 < c*).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from segsets.ams import (
    AMS_RULES,
    CentralisedChernoff,
    DecentralisedChernoff,
    HeuristicTrigger,
    HoeffdingTrigger,
    calibrate_from_deviations,
)
from segsets.calibrate import nominal_deviations
from segsets.errors import ParameterError
from segsets.formation import parse_formation
from segsets.metrics import evaluate
from segsets.sim import MEMBER_TOL, Perturbation, formation_sets, simulate

SIGMA = 0.05
K = 3


def small_formation():
    """One leader at (2, 1) going to the origin and two followers (ρ = 0.1, N = 8)."""
    robots = [
        {"id": 1, "position": [2.0, 1.0], "Q": 15.0, "R": 10.0},
        {"id": 2, "position": [3.0, 2.5], "Q": 25.0, "R": 10.0},
        {"id": 3, "position": [3.2, -0.5], "Q": 25.0, "R": 10.0},
    ]
    return parse_formation(
        {
            "dynamics": {"h": 0.2},
            "constraints": {"u_max": 2.5, "e_max": 20.0},
            "sets": {"lam": 0.65, "rho": 0.1},
            "mpc": {"horizon": 8, "cost": "set"},
            "formation": {"r": 0.4, "r_min": 0.4},
            # the paper's avoidance, as in its scenario (this file is about AMS, not avoidance)
            "avoidance": {"scheme": "paper"},
            "groups": [{"leader": 1, "goal": [0.0, 0.0], "followers": [2, 3]}],
            "robots": robots,
        }
    )


_CACHE: dict = {}


def _setup():
    if not _CACHE:
        fm = small_formation()
        sets = formation_sets(fm)
        data = nominal_deviations(
            fm,
            runs=3,
            steps=30,
            noise_std=SIGMA,
            seed=0,
            horizon=8,
            progress=False,
            sets=sets,
            workers=1,
        )
        _CACHE.update(fm=fm, sets=sets, bounds=data.bounds(0.01, 3))
    return _CACHE["fm"], _CACHE["sets"], _CACHE["bounds"]


# --------------------------------------------------------------------------- Lemma 1

_LEMMA1: dict[str, int] = {"cases": 0, "cap_used": 0}


def _make(kind: str, rule: str, n: int, w: int, level: float, K_: int):
    mu = np.zeros((n, w))
    if kind == "decentralised":
        return DecentralisedChernoff(np.full(n, level), mu, w, rule=rule, max_predicted=K_)
    if kind == "centralised":
        return CentralisedChernoff(level, mu.ravel(), w, rule=rule, max_predicted=K_)
    if kind == "hoeffding":
        return HoeffdingTrigger(np.full(n, level), w, rule=rule, max_predicted=K_)
    return HeuristicTrigger(threshold=level, n_robots=n, rule=rule, max_predicted=K_)


# cheap, so at least 120 examples whatever the profile: over 30 random seeds at 30 the
# share with the cap used fell to 0.30 (2 seeds below the premise's third); at 120, to 0.37
@settings(max_examples=max(120, settings.default.max_examples))
@given(
    kind=st.sampled_from(["decentralised", "centralised", "hoeffding", "heuristic"]),
    n=st.integers(1, 3),
    w=st.integers(1, 4),
    K_=st.integers(0, 6),
    level=st.floats(0.01, 5.0),
    data=st.data(),
)
def test_lemma1_no_prediction_is_fed_more_than_K_steps(kind, n, w, K_, level, data):
    """Lemma 1: under "capped" every run of predicted feeds is at most K long; the same
    trigger under "paper" differs only where its statistic alone left a robot predicted
    for more than K steps (then the cap fed the measurement, and said so in last_forced)."""
    T = data.draw(st.integers(1, 40))
    devs = data.draw(
        st.lists(st.lists(st.floats(0.0, 3.0), min_size=n, max_size=n), min_size=T, max_size=T)
    )
    capped, paper = _make(kind, "capped", n, w, level, K_), _make(kind, "paper", n, w, level, K_)
    run = np.zeros(n, dtype=int)
    paper_run = np.zeros(n, dtype=int)
    used = False
    for d in devs:
        fc, fp = capped.update(d), paper.update(d)
        run = np.where(fc, 0, run + 1)
        paper_run = np.where(fp, 0, paper_run + 1)
        assert (run <= K_).all()
        assert (fc | ~fp).all()  # the cap only adds measurements
        np.testing.assert_array_equal(capped.last_forced, fc & ~fp)
        assert not paper.last_forced.any()
        used |= bool((fc & ~fp).any())
    _LEMMA1["cases"] += 1
    _LEMMA1["cap_used"] += int(used)
    event("cap forced a measurement" if used else "statistic alone kept every run <= K")


def test_lemma1_premise_is_reached():
    """At least a third of the Lemma-1 examples have the cap actually force a measurement
    (otherwise the property would hold vacuously)."""
    _LEMMA1.update(cases=0, cap_used=0)
    test_lemma1_no_prediction_is_fed_more_than_K_steps()
    assert _LEMMA1["cases"] >= 10
    assert _LEMMA1["cap_used"] >= _LEMMA1["cases"] / 3, _LEMMA1


def test_rule_and_cap_are_validated():
    """A rule outside AMS_RULES, or a negative / non-integer K, is refused naming it."""
    assert AMS_RULES == ("capped", "paper")
    with pytest.raises(ParameterError, match="rule"):
        DecentralisedChernoff([1.0], [[0.0]], 1, rule="smooth")
    with pytest.raises(ParameterError, match="max_predicted"):
        DecentralisedChernoff([1.0], [[0.0]], 1, max_predicted=-1)
    with pytest.raises(ParameterError, match="max_predicted"):
        HeuristicTrigger(max_predicted=2.5)


# --------------------------------------------------------------------------- Lemma 2, Theorem


def _offsets(res, A, B):
    """ε = fed − true, ν = measured − true, r = relocation jumps, from a logged run."""
    E = np.asarray(res.errors)
    T = res.steps
    eps = np.asarray(res.fed) - E[:T]
    nu = np.asarray(res.measured) - E[:T]
    r = np.zeros_like(eps)
    r[1:] = E[1:T] - (E[: T - 1] @ A.T + np.asarray(res.u_e)[: T - 1] @ B.T)
    return eps, nu, r


@pytest.mark.parametrize("rule", AMS_RULES)
def test_lemma2_and_theorem_on_a_logged_run(rule):
    """(P), Lemma 2 to 1e-9 at every step of a noisy run with relocations; under "capped"
    the Theorem: from k_r + K on, ε[k] = ν[m(k)] exactly (A = I) and ‖ε‖ <= max ‖ν‖."""
    fm, sets, b = _setup()
    A, B = np.asarray(fm.system.A), np.asarray(fm.system.B)
    perts = (Perturbation(12, 1, (0.3, -0.2)), Perturbation(14, 2, (-0.2, 0.25)))
    res = simulate(
        fm,
        steps=40,
        noise_std=SIGMA,
        rng=3,
        horizon=8,
        sets=sets,
        perturbations=perts,
        trigger=b.decentralised_trigger(rule=rule, max_predicted=K),
    )
    assert all(c.in_theta_N for c in res.remark3)  # (A1)
    P1 = np.asarray(res.plans)[:, :, 1, :]
    fed, ue = np.asarray(res.fed), np.asarray(res.u_e)
    np.testing.assert_allclose(P1, fed @ A.T + ue @ B.T, rtol=0, atol=1e-9)  # (P)
    eps, nu, r = _offsets(res, A, B)
    feed = np.asarray(res.trigger)
    assert feed[0].all()
    for k in range(1, res.steps):
        want = np.where(feed[k][:, None], nu[k], eps[k - 1] @ A.T - r[k])
        np.testing.assert_allclose(eps[k], want, rtol=0, atol=1e-9)
    assert np.abs(r[[12, 14]]).max() > 0.1 and np.abs(np.delete(r, [12, 14], axis=0)).max() < 1e-9
    if rule == "capped":
        k_r = 14
        for i in range(res.n_robots):
            m = -1
            for k in range(res.steps):
                if feed[k, i]:
                    m = k
                assert k - m <= K  # Lemma 1
                if k >= k_r + K:
                    np.testing.assert_allclose(eps[k, i], nu[m, i], rtol=0, atol=1e-9)
        eta = np.linalg.norm(nu, axis=-1).max()
        assert np.linalg.norm(eps[k_r + K :], axis=-1).max() <= eta + 1e-9
    else:
        # the paper's rule: some robot keeps a relocation offset for more than K steps
        longest = 0
        for i in range(res.n_robots):
            run = 0
            for f in feed[14:, i]:
                run = 0 if f else run + 1
                longest = max(longest, run)
        assert longest > K


# --------------------------------------------------------------------------- Proposition


def _c_star(mu: np.ndarray, alpha: float) -> float:
    w = mu.size
    return float(mu.mean() + np.sqrt(alpha / w - mu.var()))


def test_proposition_paper_rule_keeps_an_invisible_offset_for_ever():
    """Proposition: with bounds calibrated on the leader's noisy nominal runs, a noise-free
    relocation of the converged leader by an offset with ρ < ‖p‖ < c* is never detected
    under "paper" — the leader ends outside Ω_e; under "capped" it ends in Ω_e."""
    fm, sets, b = _setup()
    c_star = _c_star(np.asarray(b.mu[0]), float(b.alpha[0]))
    rho = fm.rho
    assert c_star > 1.2 * rho, (c_star, rho)  # the invisible offsets leave Ω_e
    size = 0.5 * (rho + min(c_star, 3 * rho)) * 1.1
    p = Perturbation(30, 1, (size, 0.0))
    out = {}
    for rule in AMS_RULES:
        res = simulate(
            fm,
            steps=80,
            noise_std=0.0,
            horizon=8,
            sets=sets,
            perturbations=(p,),
            trigger=b.decentralised_trigger(rule=rule, max_predicted=K),
        )
        i = 0
        dev = np.asarray(res.deviation)[31:, i]
        out[rule] = (
            bool(res.omegas[i].contains(np.asarray(res.errors)[-1, i], tol=MEMBER_TOL)),
            bool(np.asarray(res.trigger)[31:, i].any()),
            dev,
        )
    in_paper, fired_paper, dev = out["paper"]
    assert not fired_paper and not in_paper
    np.testing.assert_allclose(dev, size, rtol=0, atol=1e-9)  # δ̄ ≡ ‖ε‖, below c*
    assert out["capped"][0] and out["capped"][1]


# --------------------------------------------------------------------------- with noise


def test_corollary_capped_rule_converges_with_noise_and_relocations():
    """Corollary, observed: on 2 noise seeds with relocations within Remark 3, every robot of
    the small formation ends in Ω_e under the capped decentralised and centralised triggers
    (the README's paper scenario on 20 seeds: ``python -m paper_figures._ams --seeds 20``)."""
    fm, sets, b = _setup()
    perts = (Perturbation(12, 1, (0.3, -0.2)), Perturbation(14, 2, (-0.2, 0.25)))
    for kind in ("decentralised", "centralised"):
        for seed in range(2):
            res = simulate(
                fm,
                noise_std=SIGMA,
                rng=seed,
                horizon=8,
                sets=sets,
                perturbations=perts,
                max_steps=150,
                trigger=b.trigger(kind, max_predicted=K),
            )
            assert all(c.in_theta_N for c in res.remark3)
            assert evaluate(res).all_converged, (kind, seed)


def test_calibrated_bounds_make_a_trigger_for_every_rule():
    """AMSBounds.trigger passes the rule through; an unknown kind is refused."""
    b = calibrate_from_deviations([np.random.default_rng(0).normal(1, 0.1, (30, 2))], 0.01, 3)
    assert b.trigger("decentralised", rule="paper").rule == "paper"
    assert b.trigger("centralised").rule == "capped"
    with pytest.raises(ParameterError, match="kind"):
        b.trigger("both")

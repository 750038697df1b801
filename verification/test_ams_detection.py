r"""Detection of relocations of the paper's size by the AMS triggers (Sec. IV, Table IV's D_t).

Data: the paper's scenario at the closest faithful horizon, noise σ = 0.05, bounds
calibrated at γ = 0.01, w = 3 (:mod:`verification._ams_support`).

Detection delay (precise). For a relocation of robot i at step k_p,
``D_t = min{k ≥ k_p : robot i is triggered at k} − k_p`` (:func:`segsets.ams.detection_delay`);
None when it never is. The simulator moves the robot *before* the measurement of step k_p,
so D_t = 0 means the relocation is fed back in its own step. (The paper does not define
D_t; its smallest value, 1, may count the step of the relocation as one.)

(b1) Every relocation with ‖p‖∞ = 0.6 exactly — the largest the paper allows — of one robot
     at a time (robots 1…5 at k = 8, 14, 20, 26, 32; 6 ≥ 2w steps apart so that no window
     holds two events; the other coordinate and the signs drawn, seeded) is detected by the
     decentralised trigger of the moved robot, and by the centralised trigger, with
     D_t ≤ w − 1: within one window. (Measured: D_t = 0 for every event.)
(b2) Why (computed): while a relocation is not fed back, the deviation keeps the offset —
     ``δ̄_i[k] = ‖Δe + ν_i[k] − ν_i[j]‖`` (the identity of test_ams_false_trigger_rate (a1)
     with the jump added) — so the window statistic grows like ``w·(‖Δe‖ − μ̂_i)²``. The
     size that fills a window past α_i, ``s_i = max μ̂_i + √(α_i / w)``, is below 0.35 for
     every robot: far below a jump of ‖Δe‖ ≥ 0.6.
(b3) The paper's comparison "Chernoff detects faster than heuristic and Hoeffding"
     (Table IV, D_t = 1 against 6 and 3): on the same events, the decentralised Chernoff
     delay is never larger than Hoeffding's. The heuristic threshold 3 on δ̄ never fires on
     any of them — not slow but blind: a single relocation with ‖p‖∞ ≤ 0.6 moves an error
     by at most 0.6·√2 ≈ 0.85 (a follower whose leader also moves: 1.2·√2 ≈ 1.7), and
     every deviation of these runs stays below 3 (asserted).
(b4) The paper's own draw (Scenario 1/2: every robot, ‖p‖∞ ≤ 0.6 uniform, k = 8, 10, 12,
     seed 0): the first relocation (k = 8) of every robot is detected by both Chernoff
     triggers within w − 1 steps.
"""

from __future__ import annotations

import numpy as np
import pytest

from segsets.ams import HeuristicTrigger, detection_delay
from segsets.sim import PAPER_PERTURBATION, Perturbation, simulate
from verification import _ams_support as sup

EVENT_STEPS = (8, 14, 20, 26, 32)
STEPS = 40
SIZE = 0.6


def edge_relocations(ids: list[int], seed: int) -> tuple[Perturbation, ...]:
    """Robot ids[j] jumps at EVENT_STEPS[j] by p with ‖p‖∞ = 0.6 (one coordinate ±0.6)."""
    rng = np.random.default_rng(seed)
    out = []
    for k, rid in zip(EVENT_STEPS, ids):
        p = rng.uniform(-SIZE, SIZE, 2)
        p[int(rng.integers(2))] = SIZE if rng.uniform() < 0.5 else -SIZE
        out.append(Perturbation(k, rid, tuple(p.tolist())))
    return tuple(out)


def _trigger(mode: str):
    b = sup.bounds()
    return {
        "decentralised": b.decentralised_trigger,
        "centralised": b.centralised_trigger,
        "hoeffding": b.hoeffding_trigger,
        "heuristic": HeuristicTrigger,
    }[mode](rule="paper")


SEEDS = (0,) if sup.fast() else (0, 1, 2)
MODES = ("decentralised", "centralised", "hoeffding", "heuristic")


def _run(mode: str, seed: int):
    fm, sets = sup.formation()
    perts = edge_relocations([rb.id for rb in fm.robots], seed)
    res = simulate(
        fm,
        steps=STEPS,
        noise_std=sup.NOISE,
        rng=100 + seed,
        horizon=sup.horizon(),
        sets=sets,
        trigger=_trigger(mode),
        perturbations=perts,
    )
    assert all(c.in_theta_N for c in res.remark3)  # Remark 3 holds for every relocation
    return res, perts


_CACHE: dict[tuple[str, int], tuple] = {}


def run(mode: str, seed: int):
    if (mode, seed) not in _CACHE:
        _CACHE[(mode, seed)] = _run(mode, seed)
    return _CACHE[(mode, seed)]


def delays(res, perts) -> list[int | None]:
    return [detection_delay(res.trigger[:, res.index(p.robot)], p.step) for p in perts]


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("mode", ["decentralised", "centralised"])
def test_b1_largest_relocations_detected_within_one_window(mode, seed):
    """(b1) Every ‖p‖∞ = 0.6 relocation is detected by the moved robot's trigger with
    0 <= D_t <= w − 1."""
    res, perts = run(mode, seed)
    d = delays(res, perts)
    print(f"\n(b1) {mode}, seed {seed}: D_t per event {d}")
    assert all(x is not None and 0 <= x <= sup.W - 1 for x in d), d


def test_b2_detectable_size_is_well_below_the_relocations():
    """(b2) s_i = max μ̂_i + √(α_i / w) < 0.35 for every robot (a jump that fills one window
    past α_i), so relocations of ‖Δe‖ >= 0.6 are large for every decentralised trigger."""
    b = sup.bounds()
    s = b.mu.max(axis=1) + np.sqrt(b.alpha / b.w)
    print(f"\n(b2) detectable sizes s_i = {np.round(s, 3).tolist()}")
    assert np.all(s < 0.35), s


@pytest.mark.parametrize("seed", SEEDS)
def test_b3_chernoff_no_slower_than_hoeffding_and_heuristic_blind(seed):
    """(b3) Per event, D_t(decentralised Chernoff) <= D_t(Hoeffding) (None = never counts as
    ∞); the heuristic threshold 3 detects none, and every deviation of its run is < 3."""
    res_c, perts = run("decentralised", seed)
    res_h, _ = run("hoeffding", seed)
    res_u, _ = run("heuristic", seed)
    dc, dh, du = delays(res_c, perts), delays(res_h, perts), delays(res_u, perts)
    print(f"\n(b3) seed {seed}: D_t Chernoff {dc}, Hoeffding {dh}, heuristic {du}")

    def inf(x: int | None) -> float:
        return np.inf if x is None else float(x)

    assert all(inf(c) <= inf(h) for c, h in zip(dc, dh)), (dc, dh)
    assert all(x is None for x in du), du
    assert float(np.nanmax(res_u.deviation)) < 3.0


@pytest.mark.parametrize("mode", ["decentralised", "centralised"])
def test_b4_paper_draw_first_relocation_detected(mode):
    """(b4) The paper's Scenario 1/2 draw (all robots, k = 8, 10, 12, ‖p‖∞ <= 0.6, seed 0):
    the k = 8 relocation of every robot is detected with D_t <= w − 1."""
    fm, sets = sup.formation()
    perts = PAPER_PERTURBATION.draw([rb.id for rb in fm.robots])
    res = simulate(
        fm,
        steps=20,
        noise_std=sup.NOISE,
        rng=7,
        horizon=sup.horizon(),
        sets=sets,
        trigger=_trigger(mode),
        perturbations=perts,
    )
    d = {rb.id: detection_delay(res.trigger[:, i], 8) for i, rb in enumerate(fm.robots)}
    print(
        f"\n(b4) {mode}: D_t from k = 8 per robot {d}; |p| at k = 8: "
        f"{[round(float(np.linalg.norm(p.displacement)), 3) for p in perts if p.step == 8]}"
    )
    assert all(x is not None and x <= sup.W - 1 for x in d.values()), d

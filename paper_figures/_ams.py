"""Runs shared by Tables III–IV and Figs. 3–4 (AMS, Sec. IV and V-A Scenario 2), computed once.

Setting (decided here, said in every output through :func:`setting_note`)
------------------------------------------------------------------------
* Scenario ``scenarios/paper_simulation.toml`` (Sec. V-A, starts read as printed errors).
* **Horizon**: the printed N = 10 is infeasible (every start outside Θ_10); the smallest
  feasible horizon is 40 (:func:`segsets.sim.auto_horizon`); the runs use **41**, one step
  more, because with measurement noise the *measured* first error of a leader whose
  printed start needs exactly 40 steps leaves Θ_40 about half of the time (4σ√2 < h·u_max
  = 0.5, so one step covers the noise). Nothing else changed.
* **Noise**: σ = :data:`segsets.calibrate.DEFAULT_NOISE_STD` = 0.05 on every measured
  position, in calibration and in the Scenario 2 runs (the paper prints no level).
* **Calibration**: :func:`segsets.calibrate.nominal_deviations`, seed 0 — 24 runs × 60
  steps (fast: 4 × 30), varied starts (box ±2), no relocations, always measured; Table III
  and every trigger below use this one data set.
* **Scenario 2**: collision avoidance on, the paper's relocations
  :data:`segsets.sim.PAPER_PERTURBATION` (every robot, k = 8, 10, 12, ‖p‖∞ <= 0.6,
  uniform in the box, seed 0), the same noise draw (``rng`` seed) for every method, fixed
  length T = 60 steps (fast: 40) so that rms values cover the same steps.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from paper_figures import ROOT, progress_enabled

#: Methods of Table IV / Fig. 3, in table order: key -> label.
METHODS = {
    "off": "No AMS (always measured)",
    "heuristic": "Heuristic [9] (δ̄ ≥ 3)",
    "hoeffding": "Hoeffding bound [31]",
    "centralised": "Cen. Chernoff bound (IV-B)",
    "decentralised": "Dec. Chernoff bound (IV-A)",
}

GAMMA = 0.01
W = 3
CAL_SEED = 0
FULL_CAL = (24, 60)
FAST_CAL = (4, 30)
FULL_STEPS = 60
FAST_STEPS = 40


@dataclass(frozen=True)
class Setting:
    formation: Any
    sets: Any
    horizon: int
    auto: int
    noise: float


@cache
def setting() -> Setting:
    from segsets.calibrate import DEFAULT_NOISE_STD
    from segsets.formation import load_formation
    from segsets.sim import auto_horizon, formation_sets

    fm = load_formation(ROOT / "scenarios" / "paper_simulation.toml")
    sets = formation_sets(fm)
    ah = auto_horizon(fm, sets=sets)
    return Setting(fm, sets, ah.horizon + 1, ah.horizon, DEFAULT_NOISE_STD)


def setting_note(fast: bool) -> str:
    """One paragraph saying which variant of the paper's scenario ran (for every output)."""
    s = setting()
    runs, steps = FAST_CAL if fast else FULL_CAL
    T = FAST_STEPS if fast else FULL_STEPS
    return (
        f"Scenario `scenarios/paper_simulation.toml`. **Horizon N = {s.horizon}**: the "
        f"printed N = {s.formation.horizon} is infeasible (every start outside "
        f"Θ_{s.formation.horizon}); the smallest feasible horizon is {s.auto}, plus one "
        f"step so that the noisy first measurement stays in Θ_N — the closest faithful "
        f"variant. Measurement noise σ = {s.noise:g} on positions (not printed in the "
        f"paper). Bounds calibrated on {runs} nominal runs × {steps} steps (varied "
        f"starts, no relocations, seed {CAL_SEED}). Scenario 2 runs: T = {T} steps, "
        f"collision avoidance on, relocations ‖p‖∞ <= 0.6 of every robot at k = 8, 10, 12 "
        f"(seed 0)." + (" *Fast mode (SEGSETS_FAST): short runs.*" if fast else "")
    )


@cache
def calibration_data(fast: bool) -> Any:
    """The nominal deviation data set of every bound (seed 0)."""
    from segsets.calibrate import nominal_deviations

    s = setting()
    runs, steps = FAST_CAL if fast else FULL_CAL
    return nominal_deviations(
        s.formation,
        runs=runs,
        steps=steps,
        noise_std=s.noise,
        seed=CAL_SEED,
        horizon=s.horizon,
        progress=progress_enabled(),
        sets=s.sets,
    )


@cache
def bounds(fast: bool, gamma: float = GAMMA, w: int = W) -> Any:
    return calibration_data(fast).bounds(gamma, w)


def make_trigger(method: str, fast: bool, w: int = W) -> Any:
    """A fresh trigger of ``method`` (None for "off": always measured)."""
    from segsets.ams import HeuristicTrigger

    if method == "off":
        return None
    if method == "heuristic":
        return HeuristicTrigger(rule="paper")
    b = bounds(fast, GAMMA, w)
    # Table IV and Figs. 3-4 evaluate the paper's feed rule (statistic only)
    return {
        "hoeffding": b.hoeffding_trigger,
        "centralised": b.centralised_trigger,
        "decentralised": b.decentralised_trigger,
    }[method](rule="paper")


def paper_relocations() -> tuple:
    from segsets.sim import PAPER_PERTURBATION

    return PAPER_PERTURBATION.draw([rb.id for rb in setting().formation.robots])


@cache
def scenario2(
    method: str, fast: bool, seed: int = 0, w: int = W, relocations: tuple | None = None
) -> Any:
    """Scenario 2 with ``method``'s trigger; noise drawn from ``rng`` seed ``seed``."""
    from segsets.sim import simulate

    s = setting()
    perts = paper_relocations() if relocations is None else relocations
    return simulate(
        s.formation,
        steps=FAST_STEPS if fast else FULL_STEPS,
        collision=True,
        perturbations=perts,
        noise_std=s.noise,
        rng=seed,
        horizon=s.horizon,
        sets=s.sets,
        trigger=make_trigger(method, fast, w),
    )


#: Default-rule variants evaluated beside Table IV: key -> (trigger, threshold), label.
CAPPED = {
    "off": ((None, None), "No AMS (always measured)"),
    "decentralised": (("decentralised", "chernoff"), "Dec. Chernoff, capped"),
    "centralised": (("centralised", "chernoff"), "Cen. Chernoff, capped"),
    "decentralised_exact": (("decentralised", "exact"), "Dec. exact, capped"),
    "centralised_exact": (("centralised", "exact"), "Cen. exact, capped"),
}
FAST_CAPPED = ("off", "decentralised", "centralised")


@cache
def scenario2_settled(method: str, fast: bool, seed: int = 0) -> Any:
    """Scenario 2 with the **default** feed rule (capped) of ``method`` (a key of
    :data:`CAPPED`), run until every robot has settled in Ω_e (at most 400 steps; fast: 40)."""
    from segsets.ams import DEFAULT_AMS_RULE
    from segsets.sim import DEFAULT_MAX_STEPS, simulate

    s = setting()
    (kind, thr), _ = CAPPED[method]
    trig = (
        None
        if kind is None
        else bounds(fast, GAMMA, W).trigger(kind, threshold=thr, rule=DEFAULT_AMS_RULE)
    )
    return simulate(
        s.formation,
        collision=True,
        perturbations=paper_relocations(),
        noise_std=s.noise,
        rng=seed,
        horizon=s.horizon,
        sets=s.sets,
        trigger=trig,
        max_steps=FAST_STEPS if fast else DEFAULT_MAX_STEPS,
    )


def profiles(result: Any, index: int) -> tuple[np.ndarray, np.ndarray]:
    """``‖u[k]‖`` (k = 0..T−1) and ``‖(u[k+1] − u[k]) / h‖`` (k = 0..T−2) of one robot."""
    u = np.asarray(result.u[:, index], dtype=float)
    return np.linalg.norm(u, axis=1), np.linalg.norm(np.diff(u, axis=0) / result.h, axis=1)


# --------------------------------------------------------------------------- convergence seeds


def readme_convergence(
    seeds: int = 20,
    *,
    rule: str | None = None,
    fast: bool = False,
    trigger: str = "decentralised",
    threshold: str = "chernoff",
    echo: bool = True,
) -> list[dict[str, Any]]:
    """The README's AMS example on ``seeds`` noise seeds: does every robot converge?

    ``segsets ams calibrate scenarios/paper_simulation.toml --gamma 0.01 --window 3
    --horizon 41`` (24 nominal runs × 60 steps, seed 0; fast: 4 × 30), then, for every seed
    s, ``segsets simulate ... --perturb paper --noise 0.05 --horizon 41 --ams TRIGGER
    --bounds ... --seed s`` (run until settled, at most 400 steps). ``rule`` is the feed
    rule (default :data:`segsets.ams.DEFAULT_AMS_RULE`). Returns one row per seed: steps,
    whether every robot converged, the robots that did not, and the measured feeds.
    """
    from segsets.ams import DEFAULT_AMS_RULE
    from segsets.calibrate import calibrate
    from segsets.metrics import evaluate
    from segsets.sim import simulate

    s = setting()
    runs, steps = FAST_CAL if fast else FULL_CAL
    b = calibrate(
        s.formation,
        gamma=GAMMA,
        window=W,
        runs=runs,
        steps=steps,
        noise_std=s.noise,
        seed=CAL_SEED,
        horizon=s.horizon,
        progress=False,
        sets=s.sets,
    )
    rule = DEFAULT_AMS_RULE if rule is None else rule
    rows = []
    for seed in range(seeds):
        trig = b.trigger(trigger, threshold=threshold, rule=rule)
        res = simulate(
            s.formation,
            collision=True,
            perturbations=paper_relocations(),
            noise_std=s.noise,
            rng=seed,
            horizon=s.horizon,
            sets=s.sets,
            trigger=trig,
        )
        met = evaluate(res)
        bad = [int(r.id) for r in met.robots if r.k_omega is None]
        row = {
            "seed": seed,
            "rule": rule,
            "trigger": trigger,
            "threshold": threshold,
            "steps": int(res.steps),
            "all_converged": bool(met.all_converged),
            "not_converged": bad,
            "measured_share": float(np.mean(res.trigger[1:])),
        }
        rows.append(row)
        if echo:
            print(
                f"seed {seed:>2}: {row['steps']:>3} steps, every robot converged: "
                f"{'yes' if row['all_converged'] else 'NO ' + str(bad)}, measured fed "
                f"{100 * row['measured_share']:.0f}% of robot-steps",
                flush=True,
            )
    return rows


if __name__ == "__main__":  # pragma: no cover - a script
    import argparse
    import json

    ap = argparse.ArgumentParser(description="The README's AMS example on many noise seeds.")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--rule", default=None)
    ap.add_argument("--trigger", default="decentralised")
    ap.add_argument("--threshold", default="chernoff")
    ap.add_argument("--fast", action="store_true")
    ap.add_argument("--json", default=None, help="write the rows as JSON here")
    a = ap.parse_args()
    out = readme_convergence(
        a.seeds, rule=a.rule, fast=a.fast, trigger=a.trigger, threshold=a.threshold
    )
    ok = sum(r["all_converged"] for r in out)
    print(
        f"{a.trigger} / {a.threshold} / rule {out[0]['rule']}: every robot converged on "
        f"{ok} of {len(out)} seeds; steps min {min(r['steps'] for r in out)}, max "
        f"{max(r['steps'] for r in out)}"
    )
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1))

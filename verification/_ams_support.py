"""Shared data of the AMS verification files (no test lives here).

The paper's Sec. V-A scenario (``scenarios/paper_simulation.toml``) with measurement noise
σ = :data:`segsets.calibrate.DEFAULT_NOISE_STD`. Its printed horizon N = 10 is infeasible
for every robot; the closest faithful variant is the smallest feasible horizon (40) plus
**one step** (:func:`horizon`), so that the noisy first measurement of a leader whose
printed start needs exactly 40 steps stays in Θ_N (4σ√2 < h·u_max = 0.5).

Calibration runs use seed :data:`CAL_SEED`; held-out runs seed :data:`HELD_OUT_SEED`, an
independent SeedSequence stream. Sizes shrink when ``SEGSETS_FAST`` is set or the
hypothesis profile is ``ci``. Everything is computed once per test session.
"""

from __future__ import annotations

import os
from functools import cache
from pathlib import Path

import numpy as np

from segsets.ams import AMSBounds
from segsets.calibrate import DEFAULT_NOISE_STD, DeviationData, nominal_deviations
from segsets.formation import Formation, load_formation
from segsets.sim import auto_horizon, formation_sets

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "paper_simulation.toml"
NOISE = DEFAULT_NOISE_STD
CAL_SEED = 0
HELD_OUT_SEED = 1000
GAMMA = 0.01
W = 3


def fast() -> bool:
    """Short runs: SEGSETS_FAST set, or the ``ci`` hypothesis profile."""
    return (
        os.environ.get("SEGSETS_FAST", "") not in ("", "0")
        or os.environ.get("SEGSETS_HYPOTHESIS_PROFILE", "") == "ci"
    )


#: (runs, steps) of the calibration and of the held-out data sets.
def sizes() -> tuple[tuple[int, int], tuple[int, int]]:
    return ((8, 40), (8, 40)) if fast() else ((16, 60), (16, 60))


@cache
def formation() -> tuple[Formation, dict]:
    fm = load_formation(SCENARIO)
    return fm, formation_sets(fm)


@cache
def horizon() -> int:
    """Smallest feasible horizon + 1 (noise margin at k = 0), see the module docstring."""
    fm, sets = formation()
    return auto_horizon(fm, sets=sets).horizon + 1


@cache
def calibration_data() -> DeviationData:
    fm, sets = formation()
    (runs, steps), _ = sizes()
    return nominal_deviations(
        fm,
        runs=runs,
        steps=steps,
        noise_std=NOISE,
        seed=CAL_SEED,
        horizon=horizon(),
        progress=False,
        sets=sets,
    )


@cache
def held_out_data() -> DeviationData:
    fm, sets = formation()
    _, (runs, steps) = sizes()
    return nominal_deviations(
        fm,
        runs=runs,
        steps=steps,
        noise_std=NOISE,
        seed=HELD_OUT_SEED,
        horizon=horizon(),
        progress=False,
        sets=sets,
    )


@cache
def bounds(gamma: float = GAMMA, w: int = W) -> AMSBounds:
    return calibration_data().bounds(gamma, w)


def error_noise(fm: Formation, nu: np.ndarray) -> np.ndarray:
    """Noise of the measured *errors* from the noise of measured positions ``nu`` (..., n, d).

    A leader's measured error is ``x_s − x̄`` (noise ``−ν_i``); a follower's ``x̄_L − x̄_f``
    (noise ``ν_L − ν_f``) — :mod:`segsets.sim`'s measurement model.
    """
    pos = {rb.id: i for i, rb in enumerate(fm.robots)}
    out = np.empty_like(nu)
    for i, rb in enumerate(fm.robots):
        out[..., i, :] = (
            -nu[..., i, :] if rb.role == "leader" else nu[..., pos[rb.leader], :] - nu[..., i, :]
        )
    return out

"""Claim: the closed loop ends segregated — every error in Ω_e, followers at distance r from
their leader, followers of a group at least r_min apart (Sec. II, Remark 1, eq. (2)).

Checked on the paper's Sec. V-A scenario in both readings of its starts
(``scenarios/paper_simulation.toml``: initial errors as printed; ``..._positions.toml``:
read as positions), with collision avoidance off (Table II, row 1) and on, at the smallest
feasible horizon (the printed N = 10 is infeasible for every robot).

What is asserted, and why
-------------------------
1. Every robot's final error lies in its Ω_e (membership permissive by MEMBER_TOL = 1e-7).
2. Followers of one group end at least r_min apart: their slots are r·(cos θ, sin θ) with
   θ evenly spread, 2 r sin(π/n_f) apart, and each follower is within its ρ-box.
3. **"Followers at distance r from their leader."** Ω_e = e_s ⊕ [−ρ, ρ]², so a follower in
   Ω_e is at distance ‖e‖ ∈ [r − √2ρ, r + √2ρ] from its leader — *not* r, and, because
   the paper takes r = r_min (0.4), not necessarily ≥ r_min: the claim "segregated ⇒
   collision-free", i.e. (2) for the leader–follower pair, is **false as stated**. The
   smallest distance inside Ω_e is computed (``min_{e ∈ Ω_e} ‖e‖`` = r − ρ = 0.3 for the
   paper's axis-aligned slots; r − √2ρ in general), and a constructed run shows a follower
   ending in Ω_e at 0.316 < r_min (literal reading of cost (7), which steers to the point
   of Ω_e nearest to the current error; avoidance off). Asserted instead: the corrected
   statement ``r − √2ρ <= ‖x_f − x_L‖ <= r + √2ρ`` for every run. In the paper's runs the
   followers happen to end at (about) their slots, so ``>= r_min − tol`` is also observed
   there and asserted as an observation of those runs, not as a consequence of Ω_e.
4. With collision avoidance on, the constructed follower ends at >= r_min − tol: the
   leader–follower half-space of Sec. III-C holds it off the inner part of Ω_e.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from segsets.formation import load_formation, parse_formation
from segsets.sim import MEMBER_TOL, auto_horizon, formation_sets, simulate

ROOT = Path(__file__).resolve().parent.parent
TOL = 1e-6
CASES = [
    ("paper_simulation.toml", False),
    ("paper_simulation.toml", True),
    ("paper_simulation_positions.toml", False),
    ("paper_simulation_positions.toml", True),
]


def _run(name: str, collision: bool):
    fm = load_formation(ROOT / "scenarios" / name)
    sets = formation_sets(fm)
    N = auto_horizon(fm, sets=sets).horizon
    return fm, simulate(fm, horizon=N, collision=collision, sets=sets, avoidance="paper")


def _final_leader_distances(res) -> dict[int, float]:
    P = np.asarray(res.positions)[-1]
    out = {}
    for i in range(res.n_robots):
        if res.roles[i] == "follower":
            out[int(res.ids[i])] = float(np.linalg.norm(P[i] - P[res.index(int(res.leaders[i]))]))
    return out


@pytest.fixture(scope="module", params=CASES, ids=lambda c: f"{c[0][:-5]}-coll{int(c[1])}")
def run(request):
    return _run(*request.param)


def test_every_robot_ends_in_omega(run):
    """Claim 1: every final error is in its Ω_e (both readings, avoidance off and on)."""
    _fm, res = run
    inside = res.in_omega(res.steps)
    assert inside.all(), f"robots not in Ω_e at the end: {res.ids[~inside].tolist()}"


def test_followers_of_a_group_are_r_min_apart(run):
    """Claim 2: followers of the same group end at least r_min apart."""
    fm, res = run
    P = np.asarray(res.positions)[-1]
    for g in set(res.groups.tolist()):
        fol = [i for i in range(res.n_robots) if res.groups[i] == g and res.roles[i] == "follower"]
        for a in fol:
            for b in fol:
                if a < b:
                    d = float(np.linalg.norm(P[a] - P[b]))
                    assert d >= fm.r_min - TOL, (res.ids[a], res.ids[b], d)


def test_follower_leader_distance_corrected_statement(run):
    """Claim 3, corrected: r − √2ρ <= ‖x_f − x_L‖ <= r + √2ρ at the end (follows from Ω_e);
    the stronger '>= r_min' is an observation of these runs (see the module docstring)."""
    fm, res = run
    band = math.sqrt(2) * fm.rho
    for rid, d in _final_leader_distances(res).items():
        assert fm.r - band - MEMBER_TOL <= d <= fm.r + band + MEMBER_TOL, (rid, d)
        assert d >= fm.r_min - TOL, (rid, d)  # observed in the paper's runs only


def test_omega_admits_followers_closer_than_r_min():
    """Claim 3 as stated is false: Ω_e contains errors with ‖e‖ < r_min (= r), down to r − ρ
    for the paper's slots (computed by projecting the origin onto Ω_e)."""
    fm = load_formation(ROOT / "scenarios" / "paper_simulation.toml")
    sets = formation_sets(fm)
    for rb in fm.robots:
        if rb.role != "follower":
            continue
        closest = float(np.linalg.norm(sets[rb.id].Omega.project_point(np.zeros(2))))
        assert closest == pytest.approx(fm.r - fm.rho, abs=1e-9)
        assert closest < fm.r_min
        assert closest >= fm.r - math.sqrt(2) * fm.rho - 1e-12


def _inner_approach(collision: bool):
    """A follower whose nearest point of Ω_e is on the leader's side (literal cost)."""
    fm = parse_formation(
        {
            "dynamics": {"h": 0.2},
            "constraints": {"u_max": 2.5, "e_max": 20.0},
            "sets": {"lam": 0.65, "rho": 0.1},
            "mpc": {"horizon": 6, "cost": "literal"},
            "formation": {"r": 0.4, "r_min": 0.4},
            "groups": [{"leader": 1, "goal": [0.0, 0.0], "followers": [2]}],
            "robots": [
                {"id": 1, "position": [0.0, 0.0], "Q": 15.0, "R": 10.0},
                {"id": 2, "initial_error": [0.2, 0.4], "Q": 25.0, "R": 10.0},
            ],
        }
    )
    return fm, simulate(fm, collision=collision, avoidance="paper")


def test_counterexample_follower_in_omega_closer_than_r_min():
    """Claim 3 as stated fails in closed loop: without avoidance the follower ends in Ω_e at
    ≈ 0.316 < r_min from its leader (the corrected band still holds)."""
    fm, res = _inner_approach(False)
    assert res.in_omega(res.steps).all()
    d = _final_leader_distances(res)[2]
    assert d < fm.r_min - 0.05, d
    assert d >= fm.r - math.sqrt(2) * fm.rho - MEMBER_TOL
    assert np.linalg.norm(res.errors[0, 1]) > fm.r_min  # it did not start in collision


def test_avoidance_keeps_the_constructed_follower_off_its_leader():
    """Claim 4: with Sec. III-C avoidance on, the same follower ends in Ω_e at >= r_min − tol."""
    fm, res = _inner_approach(True)
    assert res.in_omega(res.steps).all()
    assert _final_leader_distances(res)[2] >= fm.r_min - TOL

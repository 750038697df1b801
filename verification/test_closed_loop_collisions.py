"""Claim (Sec. II eq. (2), Sec. III-C, Sec. V-A): with on-demand collision avoidance every
pair of robots stays at least r_min apart at every step, and every robot still converges.

Checked in closed loop (:func:`segsets.sim.simulate`, default avoidance: detection by
:func:`segsets.collision.detect` on the previous step's predicted paths, the corrected
half-space on e_i[k_c|k] for every detected neighbour, S = 4 slots, off when nothing is
predicted), distances tested with a tolerance TOL = 1e-6 (an active constraint holds a
pair at r_min to solver accuracy).

Findings
--------
* **Holds** for the paper's scenario with the starts read as positions
  (``paper_simulation_positions.toml``, smallest feasible horizon N = 50), without and with
  the Scenario 1 relocations: every pair >= r_min − TOL at every step, all converge.
* **Holds** for a constructed encounter: two leaders whose straight paths cross at
  nearly the same time (skewed by 0.2, horizon 5 steps above the minimum). Without
  avoidance they pass 0.2 apart (a collision, shown); with it, >= r_min − TOL.
* **Fails** for the paper's scenario as printed (``paper_simulation.toml``, starts as
  initial errors, N = 40): (i) robots 2 and 4 *start at the same point* (−5, −5) — e0 =
  (5, 10) behind leader 1 at (0, 5) and e0 = (10, 5) behind leader 3 at (5, 0) — so (2)
  fails at k = 0 for any controller; (ii) later steps also bring pairs below r_min. The
  mechanisms, seen in the logs: a constraint is imposed one step *after* the predicted
  conflict (the paper's e_i[k_c|k], neighbour frozen at time k−1+k_c); it is released as
  soon as the avoiding plan no longer predicts a conflict, and the next plan returns
  (on-demand chattering); conflicts created by this step's re-planning of both robots are
  not predicted at all; and a robot whose constrained problem is infeasible follows the
  tail of its last plan, which ignores the new conflict. The leaders need exactly N = 40
  steps, so every constraint that slows them makes their problem infeasible.
* **Fails** for a constructed exactly head-on pair (N = 17): the chattering above lets
  them pass 0.04 apart.

Corrected statements asserted where the claim fails: every robot converges; each MPC plan
satisfies the half-spaces it was given (so the planned position at the constrained step is
>= r_min − TOL from the neighbour's frozen position — the guarantee the method does give);
avoidance strictly reduces the collision-prone instances N_c (actual) compared with
avoidance off.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from segsets.formation import load_formation, parse_formation
from segsets.metrics import evaluate
from segsets.sim import PAPER_PERTURBATION, auto_horizon, formation_sets, simulate

ROOT = Path(__file__).resolve().parent.parent
TOL = 1e-6


def _pair_distances(res) -> np.ndarray:
    """(T+1, n_pairs) distances of all unordered pairs."""
    P = np.asarray(res.positions)
    iu = np.triu_indices(P.shape[1], 1)
    return np.linalg.norm(P[:, iu[0]] - P[:, iu[1]], axis=-1)


def _paper(name: str, *, collision: bool, perturbed: bool):
    fm = load_formation(ROOT / "scenarios" / name)
    sets = formation_sets(fm)
    N = auto_horizon(fm, sets=sets).horizon
    perts = PAPER_PERTURBATION.draw([rb.id for rb in fm.robots]) if perturbed else ()
    return fm, simulate(
        fm, horizon=N, collision=collision, perturbations=perts, sets=sets, avoidance="paper"
    )


def _two_leaders(p1, g1, p2, g2, extra: int):
    fm = parse_formation(
        {
            "dynamics": {"h": 0.2},
            "constraints": {"u_max": 2.5, "e_max": 30.0},
            "sets": {"lam": 0.65, "rho": 0.1},
            "mpc": {"horizon": 10},
            "formation": {"r": 0.4, "r_min": 0.4},
            "groups": [{"leader": 1, "goal": g1}, {"leader": 2, "goal": g2}],
            "robots": [
                {"id": 1, "position": p1, "Q": 15.0, "R": 10.0},
                {"id": 2, "position": p2, "Q": 15.0, "R": 10.0},
            ],
        }
    )
    return fm, auto_horizon(fm).horizon + extra


SKEWED = ([-3.0, 0.0], [3.0, 0.0], [0.2, -3.0], [0.2, 3.0])
HEAD_ON = ([-3.0, 0.0], [3.0, 0.0], [3.0, 0.0], [-3.0, 0.0])


@pytest.mark.parametrize("perturbed", [False, True], ids=["nominal", "scenario1"])
def test_positions_reading_keeps_r_min(perturbed):
    """Holds: starts read as positions, avoidance on, every pair >= r_min − TOL, all converge."""
    fm, res = _paper("paper_simulation_positions.toml", collision=True, perturbed=perturbed)
    d = _pair_distances(res)
    assert d.min() >= fm.r_min - TOL, f"min distance {d.min():.6f}"
    assert res.in_omega(res.steps).all()
    assert evaluate(res).all_converged


def test_constructed_crossing_collides_without_avoidance():
    """The constructed encounter is a collision when avoidance is off."""
    fm, N = _two_leaders(*SKEWED, extra=5)
    res = simulate(fm, horizon=N, collision=False)
    assert _pair_distances(res).min() < fm.r_min - 0.1
    assert evaluate(res).n_c_actual > 0


def test_constructed_crossing_avoided():
    """Holds: with avoidance on, the same encounter keeps >= r_min − TOL; both converge."""
    fm, N = _two_leaders(*SKEWED, extra=5)
    res = simulate(fm, horizon=N, collision=True, avoidance="paper")
    assert _pair_distances(res).min() >= fm.r_min - TOL
    assert res.in_omega(res.steps).all()
    assert len(res.collisions) > 0  # the avoidance actually acted


def test_counterexample_head_on():
    """Fails: an exactly head-on pair (N = 17) still passes closer than r_min with avoidance on;
    both still converge."""
    fm, N = _two_leaders(*HEAD_ON, extra=5)
    res = simulate(fm, horizon=N, collision=True, avoidance="paper")
    assert _pair_distances(res).min() < fm.r_min - 0.1
    assert res.in_omega(res.steps).all()


@pytest.fixture(scope="module")
def printed():
    """The paper's scenario as printed, N = 40, avoidance on and off."""
    return (
        _paper("paper_simulation.toml", collision=True, perturbed=False),
        _paper("paper_simulation.toml", collision=False, perturbed=False),
    )


def test_counterexample_printed_scenario_starts_in_collision(printed):
    """Fails at k = 0 for any controller: robots 2 and 4 start at the same point (−5, −5)."""
    (_fm, res), _ = printed
    x2, x4 = res.positions[0, res.index(2)], res.positions[0, res.index(4)]
    assert np.allclose(x2, [-5.0, -5.0]) and np.allclose(x4, [-5.0, -5.0])


def test_counterexample_printed_scenario_later_steps(printed):
    """Fails after the start too: some pair is closer than r_min at some step k >= 2."""
    (fm, res), _ = printed
    d = _pair_distances(res)[2:]
    assert d.min() < fm.r_min - 0.01


def test_printed_scenario_corrected_statements(printed):
    """Corrected: all converge; every plan keeps its half-spaces; N_c drops with avoidance."""
    (fm, on), (_, off) = printed
    assert on.in_omega(on.steps).all() and off.in_omega(off.steps).all()
    checked = 0
    for c in on.collisions:
        i = on.index(c.robot)
        if on.mode[c.step, i] != "mpc":
            continue  # a robot on its tail does not honour new slots
        e = on.plans[c.step, i, c.constrained_step]
        x = on.predicted_positions[c.step, i, c.constrained_step]
        assert c.c - np.dot(c.g, e) >= -TOL
        assert np.linalg.norm(x - np.asarray(c.neighbour_position)) >= fm.r_min - TOL
        checked += 1
    assert checked > 0
    n_on, n_off = evaluate(on).n_c_actual, evaluate(off).n_c_actual
    assert n_on < n_off, (n_on, n_off)

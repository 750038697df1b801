"""Tests of segsets.sim: the closed loop's bookkeeping, timing, hooks, fallbacks and files.

Small formations (one or two groups, short horizons) keep every test fast; the paper's
scenario appears only where its numbers are the point (the infeasible first solve).
"""

from __future__ import annotations

import doctest
import math
from pathlib import Path

import numpy as np
import pytest
from _formations import spec as formation_spec

import segsets.sim as sim_module
from segsets.errors import DimensionError, InfeasibleError, ParameterError
from segsets.formation import load_formation, parse_formation
from segsets.mpc import FiniteTimeMPC, MPCSolution
from segsets.sim import (
    PAPER_PERTURBATION,
    Perturbation,
    PerturbationSpec,
    auto_horizon,
    load_log,
    parse_perturbation_spec,
    simulate,
)

ROOT = Path(__file__).resolve().parent.parent
H = 0.2


def group_formation(
    *, horizon: int = 8, cost: str = "set", followers: int = 2, e_max: float = 20.0
) -> object:
    """One leader at (2, 1) going to the origin, followers behind it."""
    robots = [{"id": 1, "position": [2.0, 1.0], "Q": 15.0, "R": 10.0}]
    starts = [[3.0, 2.5], [3.2, -0.5], [1.0, 2.6]]
    for k in range(followers):
        robots.append({"id": 2 + k, "position": starts[k], "Q": 25.0, "R": 10.0})
    return parse_formation(
        {
            "dynamics": {"h": H},
            "constraints": {"u_max": 2.5, "e_max": e_max},
            "sets": {"lam": 0.65, "rho": 0.1},
            "mpc": {"horizon": horizon, "cost": cost},
            "formation": {"r": 0.4, "r_min": 0.4},
            "groups": [
                {"leader": 1, "goal": [0.0, 0.0], "followers": list(range(2, 2 + followers))}
            ],
            "robots": robots,
        }
    )


@pytest.fixture(scope="module")
def fm():
    return group_formation()


@pytest.fixture(scope="module")
def run(fm):
    return simulate(fm, steps=15)


def test_doctests():
    """The module's examples run."""
    assert doctest.testmod(sim_module, optionflags=doctest.ELLIPSIS).failed == 0


def test_shapes(run):
    """Every log array has the documented shape."""
    T, n, N = 15, 3, 8
    assert run.steps == T and run.n_robots == n and run.horizon == N
    assert run.positions.shape == (T + 1, n, 2) and run.errors.shape == (T + 1, n, 2)
    for a in (run.measured, run.fed, run.u, run.u_e):
        assert a.shape == (T, n, 2)
    assert run.plans.shape == (T, n, N + 1, 2) == run.predicted_positions.shape
    for a in (run.n_constraints, run.status, run.mode, run.solve_time, run.trigger, run.deviation):
        assert a.shape == (T, n)
    assert run.step_time.shape == (T,)
    assert not run.positions.flags.writeable


def test_positions_follow_the_applied_velocity(run):
    """x[k+1] = x[k] + h u[k] (A = I, B = hI), with no relocation."""
    assert np.allclose(run.positions[1:], run.positions[:-1] + H * run.u, atol=1e-12)


def test_error_is_desired_minus_position(run):
    """e = x_d − x: x_s for the leader, the leader's position for followers."""
    P, E = run.positions, run.errors
    assert np.allclose(E[:, 0], -P[:, 0], atol=1e-12)  # goal (0, 0)
    for f in (1, 2):
        assert np.allclose(E[:, f], P[:, 0] - P[:, f], atol=1e-12)


def test_error_dynamics_are_exact_and_decoupled(run):
    """e[k+1] = e[k] + h u_e[k] for every robot, followers included (the timing decision)."""
    assert np.allclose(run.errors[1:], run.errors[:-1] + H * run.u_e, atol=1e-10)


def test_follower_input_uses_the_leaders_applied_input(run):
    """u_f = u_L[k] − u_e,f[k] with the leader's applied input of the same step; u_L = −u_e,L."""
    assert np.allclose(run.u[:, 0], -run.u_e[:, 0], atol=1e-12)
    for f in (1, 2):
        assert np.allclose(run.u[:, f], run.u[:, 0] - run.u_e[:, f], atol=1e-12)


def test_plans_start_at_the_fed_error_and_predict_the_next(run):
    """plans[k, i, 0] is the fed error; without noise plans[k, i, 1] equals e[k+1]."""
    assert np.allclose(run.plans[:, :, 0], run.fed, atol=1e-12)
    assert np.allclose(run.plans[:, :, 1], run.errors[1:], atol=1e-9)
    assert np.allclose(run.deviation[1:], 0.0, atol=1e-9)
    assert np.isnan(run.deviation[0]).all()


def test_predicted_positions(run):
    """Positions predicted = x_d predicted − e predicted; a follower's x_d is its leader's."""
    PP, E = run.predicted_positions, run.plans
    assert np.allclose(PP[:, 0], -E[:, 0], atol=1e-12)
    assert np.allclose(PP[:, 1], PP[:, 0] - E[:, 1], atol=1e-12)


def test_converges_and_settles(fm):
    """steps=None runs until every robot has been in Ω_e for SETTLE_STEPS states."""
    res = simulate(fm)
    inside = np.array([res.in_omega(k) for k in range(res.steps + 1)])
    assert inside[-sim_module.SETTLE_STEPS :].all()
    assert not inside[-sim_module.SETTLE_STEPS - 1].all()
    assert res.held == () and res.n_fallbacks == 0


def test_deterministic(fm, run):
    """Same inputs, same run (controllers are cached across runs: no hidden state)."""
    again = simulate(fm, steps=15)
    assert np.array_equal(again.positions, run.positions)
    assert np.array_equal(again.u_e, run.u_e)


def test_printed_paper_scenario_is_infeasible():
    """The paper's scenario as printed (N = 10): the first solve raises, naming robot and N."""
    fm = load_formation(ROOT / "scenarios" / "paper_simulation.toml")
    with pytest.raises(InfeasibleError, match=r"robot 1 .*smallest feasible horizon is N = 40"):
        simulate(fm, steps=2, collision=False)
    ah = auto_horizon(fm)
    assert ah.horizon == 40 and ah.outside == (1, 2, 3, 4, 5) and not ah.file_feasible
    assert ah.needs == {1: 40, 2: 20, 3: 40, 4: 19, 5: 21}
    res = simulate(fm, steps=2, collision=False, horizon=ah.horizon)
    assert res.horizon == 40


# ------------------------------------------------------------------ relocations


def test_relocation_moves_the_robot_and_is_logged(fm):
    """A relocation at step k moves positions[k] by p; Remark 3 is checked for the robot
    and (for a leader) its followers; the event is logged."""
    p = Perturbation(4, 1, (0.3, -0.2))
    res = simulate(fm, steps=8, perturbations=[p])
    base = simulate(fm, steps=8)
    assert np.allclose(res.positions[:4], base.positions[:4])
    assert np.allclose(res.positions[4, 0], base.positions[4, 0] + [0.3, -0.2])
    assert [c.robot for c in res.remark3] == [1, 2, 3]
    assert all(c.step == 4 and c.in_theta_N for c in res.remark3)
    assert any(e.kind == "perturbation" and e.robot == 1 for e in res.events)
    # the error jump: leader −p, its followers +p
    assert np.allclose(res.errors[4, 0] - base.errors[4, 0], [-0.3, 0.2])
    assert np.allclose(res.errors[4, 1] - base.errors[4, 1], [0.3, -0.2])


def test_remark3_reports_a_relocation_out_of_theta_N(fm):
    """A large jump (6 in x, N = 8: Θ_8 is the box 4.1) leaves Θ_N: in_theta_N False."""
    res = simulate(fm, steps=6, perturbations=[Perturbation(2, 1, (-6.0, 0.0))])
    lead = next(c for c in res.remark3 if c.robot == 1)
    assert not lead.in_theta_N and lead.steps is None


@pytest.mark.parametrize(
    "bad, match",
    [
        (Perturbation(20, 1, (0.1, 0.1)), "not before the end"),
        (Perturbation(2, 9, (0.1, 0.1)), "no robot with id 9"),
        (Perturbation(2, 1, (0.1, 0.1, 0.1)), "length 2"),
    ],
)
def test_bad_perturbations_are_refused(fm, bad, match):
    with pytest.raises((ParameterError, DimensionError), match=match):
        simulate(fm, steps=10, perturbations=[bad])


def test_perturbation_value_checks():
    with pytest.raises(ParameterError):
        Perturbation(-1, 1, (0.0, 0.0))
    with pytest.raises(ParameterError):
        Perturbation(1, 1, (math.nan, 0.0))


# ------------------------------------------------------------------ spec parsing


def test_spec_parsing():
    s = parse_perturbation_spec("robots=2,4;steps=8,10,12;size=0.6;seed=3;kind=edge")
    assert s == PerturbationSpec((2, 4), (8, 10, 12), 0.6, 3, "edge")
    assert parse_perturbation_spec("paper") is PAPER_PERTURBATION
    assert parse_perturbation_spec(" steps=1 ; size=0.5 ;").robots is None
    assert parse_perturbation_spec("robots=all;steps=1;size=0.5").robots is None


@pytest.mark.parametrize(
    "spec, match",
    [
        ("", "expected 'paper'"),
        ("steps=1", "missing key 'size'"),
        ("size=1", "missing key 'steps'"),
        ("steps=1;size=0.5;foo=1", "unknown key 'foo'"),
        ("steps=1;steps=2;size=0.5", "given twice"),
        ("steps=a;size=0.5", "comma-separated integers"),
        ("steps=1;size=big", "expected a number"),
        ("steps=1;size=0", "positive"),
        ("steps=1,1;size=0.5", "distinct"),
        ("steps=-1;size=0.5", ">= 0"),
        ("steps=1;size=0.5;kind=ring", "'box' or 'edge'"),
        ("steps=1;size=0.5;seed=1,2", "one integer"),
        ("robots=2,2;steps=1;size=0.5", "distinct robot ids"),
        ("steps 1", "key=value"),
    ],
)
def test_spec_errors(spec, match):
    with pytest.raises(ParameterError, match=match):
        parse_perturbation_spec(spec)


def test_spec_draw_is_seeded_and_bounded():
    """Draws depend only on the seed; box draws are in ‖p‖∞ <= size, edge draws on it."""
    ids = [1, 2, 3, 4, 5]
    a, b = PAPER_PERTURBATION.draw(ids), PAPER_PERTURBATION.draw(ids)
    assert a == b and len(a) == 15
    assert [p.step for p in a] == [8] * 5 + [10] * 5 + [12] * 5
    assert all(max(map(abs, p.displacement)) <= 0.6 for p in a)
    edge = PerturbationSpec(None, (1, 2), 0.5, 7, "edge").draw(ids)
    assert all(max(map(abs, p.displacement)) == pytest.approx(0.5) for p in edge)
    assert PerturbationSpec(None, (1,), 0.5, 8).draw(ids) != PerturbationSpec(
        None, (1,), 0.5, 9
    ).draw(ids)
    with pytest.raises(ParameterError, match="no robot with id"):
        PerturbationSpec((7,), (1,), 0.5).draw(ids)


# ------------------------------------------------------------------ noise, trigger


def test_noise_needs_rng_and_is_reproducible(fm):
    with pytest.raises(ParameterError, match="rng"):
        simulate(fm, steps=3, noise_std=0.01)
    a = simulate(fm, steps=6, noise_std=0.01, rng=np.random.default_rng(5))
    b = simulate(fm, steps=6, noise_std=0.01, rng=5)
    c = simulate(fm, steps=6, noise_std=0.01, rng=6)
    assert np.array_equal(a.positions, b.positions)
    assert not np.array_equal(a.positions, c.positions)
    assert not np.allclose(a.measured, a.errors[:-1])  # measurements are noisy
    assert np.all(a.deviation[1:] > 0)


class NeverMeasured:
    """A trigger that always feeds the prediction; records what it was given."""

    def __init__(self):
        self.seen = []

    def update(self, deviations):
        self.seen.append(np.asarray(deviations).copy())
        return np.zeros(len(deviations), dtype=bool)


def test_trigger_hook_decides_what_the_mpc_is_fed(fm):
    """False = the MPC gets e[1|k−1]; the trigger sees δ̄[k] of every robot from k = 1."""
    trig = NeverMeasured()
    res = simulate(fm, steps=6, noise_std=0.02, rng=1, trigger=trig)
    assert len(trig.seen) == 5 and all(s.shape == (3,) for s in trig.seen)
    assert res.trigger[0].all() and not res.trigger[1:].any()
    assert np.allclose(res.fed[1:], res.plans[:-1, :, 1], atol=1e-12)
    assert np.allclose(res.fed[0], res.measured[0])
    dev = np.linalg.norm(res.measured[1:] - res.plans[:-1, :, 1], axis=-1)
    assert np.allclose(res.deviation[1:], dev)
    assert np.allclose(np.array(trig.seen), dev)
    assert res.trigger_name == "NeverMeasured"


def test_bad_trigger(fm):
    class Wrong:
        def update(self, d):
            return np.ones(2, dtype=bool)

    with pytest.raises(DimensionError, match="shape"):
        simulate(fm, steps=3, trigger=Wrong())
    with pytest.raises(ParameterError, match="update"):
        simulate(fm, steps=3, trigger=object())


def test_argument_validation(fm):
    for kw, match in [
        ({"steps": 0}, "steps"),
        ({"horizon": 0}, "horizon"),
        ({"noise_std": -1.0}, "noise_std"),
        ({"collision_slots": -1}, "slots"),
        ({"detection": "all"}, "detection"),
        ({"timing": "late"}, "timing"),
        ({"rng": "seed"}, "rng"),
    ]:
        with pytest.raises(ParameterError, match=match):
            simulate(fm, **kw)
    with pytest.raises(ParameterError, match="Formation"):
        simulate("scenarios/paper_simulation.toml")


# ------------------------------------------------------------------ fallbacks


def test_tail_fallback_when_collision_slots_make_the_problem_infeasible():
    """Two leaders head-on with the minimal horizon: a constrained problem is infeasible;
    the robot follows the tail of its last plan (logged), never crashes, and converges."""
    fm = parse_formation(
        formation_spec(
            [{"leader": 1, "goal": [3.0, 0.0]}, {"leader": 2, "goal": [-3.0, 0.0]}],
            {1: [-3.0, 0.0], 2: [3.0, 0.0]},
            horizon=12,
            r=0.4,
            h=H,
        )
    )
    res = simulate(fm, avoidance="paper")
    tails = np.argwhere(res.mode == "tail")
    assert len(tails) > 0 and res.held == ()
    k, i = tails[0]
    assert res.status[k, i].startswith("infeasible")
    k0 = max(j for j in range(k) if res.mode[j, i] == "mpc")
    # the tail input is the previous plan's input shifted: e[1|k] = e[0|k] + h u_e
    # and the last plan predicted e[k−k0+1 | k0] − e[k−k0 | k0] = h u_e as well
    step = res.plans[k0, i, k - k0 + 1] - res.plans[k0, i, k - k0]
    assert np.allclose(H * res.u_e[k, i], step, atol=1e-12)
    assert any(e.kind == "tail" and e.step == k for e in res.events)
    assert res.in_omega(res.steps).all()


def test_hold_when_no_tail_is_left(monkeypatch):
    """Solves failing for longer than N: tail for N−1 steps, then hold still (u = 0, i.e.
    u_e = u_d), reported in `held`; the robot resumes once a solve succeeds."""
    orig = FiniteTimeMPC.solve
    calls = {"n": 0}

    def flaky(self, e0, **kw):
        calls["n"] += 1
        if 3 <= calls["n"] <= 8:  # steps 2..7 fail
            return MPCSolution(
                "infeasible",
                "forced",
                None,
                None,
                math.nan,
                None,
                None,
                None,
                None,
                None,
                0.0,
                0,
                "fast",
            )
        return orig(self, e0, **kw)

    fm = group_formation(horizon=4, followers=0)
    monkeypatch.setattr(FiniteTimeMPC, "solve", flaky)
    res = simulate(fm, steps=12, avoidance="paper")
    assert res.mode[:2, 0].tolist() == ["mpc", "mpc"]
    assert res.mode[2:5, 0].tolist() == ["tail"] * 3  # k − k0 = 1, 2, 3 < N = 4
    assert res.mode[5:8, 0].tolist() == ["hold"] * 3
    assert res.mode[8, 0] == "mpc"
    assert np.allclose(res.u[5:8, 0], 0.0) and np.allclose(res.u_e[5:8, 0], 0.0)
    assert np.allclose(res.positions[6:9, 0], res.positions[5, 0])
    assert res.held == (1,) and res.n_fallbacks == 6
    kinds = [e.kind for e in res.events]
    assert kinds == ["tail", "hold", "resumed"]


# ------------------------------------------------------------------ files


def test_save_and_load(run, tmp_path):
    """save() writes log.npz and summary.csv; the log round-trips without pickles."""
    p_log, p_sum = run.save(tmp_path / "out")
    assert p_log.name == "log.npz" and p_sum.name == "summary.csv"
    z = load_log(tmp_path / "out")
    assert np.array_equal(z["positions"], run.positions)
    assert z["status"].dtype.kind == "U" and z["mode"][0, 0] == "mpc"
    lines = p_sum.read_text().splitlines()
    assert lines[0].startswith("id,role,leader") and len(lines) == 1 + run.n_robots
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["log.npz", "summary.csv"]


def test_save_is_atomic(run, tmp_path, monkeypatch):
    """An interrupt while writing leaves neither a half-written file nor a temporary."""
    out = tmp_path / "out"
    run.save(out)
    before = (out / "log.npz").read_bytes()

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez_compressed", boom)
    with pytest.raises(KeyboardInterrupt):
        run.save(out)
    assert (out / "log.npz").read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == ["log.npz", "summary.csv"]
    fresh = tmp_path / "fresh"
    with pytest.raises(KeyboardInterrupt):
        run.save(fresh)
    assert list(fresh.iterdir()) == []


def test_collision_records_and_slots():
    """Detections become logged half-spaces; a solved plan satisfies each of them."""
    fm = parse_formation(
        formation_spec(
            [{"leader": 1, "goal": [3.0, 0.0]}, {"leader": 2, "goal": [0.2, 3.0]}],
            {1: [-3.0, 0.0], 2: [0.2, -3.0]},
            horizon=17,
            r=0.4,
            h=H,
        )
    )
    res = simulate(fm, avoidance="paper")
    assert res.collisions and (res.n_constraints > 0).any()
    for c in res.collisions:
        i = res.index(c.robot)
        assert c.neighbour != c.robot and 1 <= c.constrained_step <= res.horizon
        assert res.n_constraints[c.step, i] >= 1
        if res.mode[c.step, i] == "mpc":
            e = res.plans[c.step, i, c.constrained_step]
            assert c.c - np.dot(c.g, e) >= -1e-7
    off = simulate(fm, collision=False)
    assert off.collisions == () and off.collision_slots == 0
    assert (off.n_constraints == 0).all()


def test_ams_triggers_plug_in_and_their_statistic_is_logged(fm):
    """segsets.ams triggers work as the hook; χ is logged per step (NaN until the window fills)."""
    from segsets.ams import CentralisedChernoff, DecentralisedChernoff

    dec = DecentralisedChernoff([1e-6] * 3, np.zeros((3, 2)), 2)
    res = simulate(fm, steps=6, noise_std=0.01, rng=2, trigger=dec)
    assert res.trigger_statistic.shape == (6, 3)
    assert np.isnan(res.trigger_statistic[:2]).all()  # k = 0, and the first update
    assert np.isfinite(res.trigger_statistic[2:]).all()
    assert res.trigger[2:].all() and not res.trigger[1].any()  # tiny α: fires once full
    cen = CentralisedChernoff(1e9, np.zeros(3 * 2), 2)
    res = simulate(fm, steps=4, noise_std=0.01, rng=2, trigger=cen)
    assert res.trigger_statistic.shape[0] == 4 and not res.trigger[1:].any()
    assert res.arrays()["trigger_statistic"].shape == res.trigger_statistic.shape

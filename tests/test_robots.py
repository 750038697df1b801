"""segsets.robots: the look-ahead inverse, the limits, the fold, the plant hook of simulate."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _formations import SMALL
from _robot_formations import FAST_ROBOT, dense_formation

from segsets.errors import ParameterError
from segsets.formation import FormationError, load_formation, parse_formation
from segsets.robots import (
    BODY_GAP,
    MODELS,
    KinematicPlant,
    RobotModel,
    advance_pose,
    between_samples_deviation,
    body_centre,
    command,
    fold,
    fold_formation,
    look_ahead,
    resolve_model,
    speed_budget,
    start_targets,
)
from segsets.sim import auto_horizon, formation_sets, simulate

WAFFLE = MODELS["turtlebot3-waffle-pi"]


def test_waffle_pi_defaults_are_the_published_limits():
    assert (WAFFLE.v_max, WAFFLE.omega_max, WAFFLE.radius) == (0.26, 1.82, 0.15)
    assert WAFFLE.offset == pytest.approx(0.26 / 1.82, abs=1e-4)


def test_exact_inverse_lands_on_the_point_model():
    rng = np.random.default_rng(3)
    P = np.column_stack([rng.normal(size=(200, 2)), rng.uniform(-7, 7, 200)])
    U = rng.normal(size=(200, 2)) * 0.2
    for h in (0.05, 0.2, 0.7):
        vw, scale = command(P, U, h=h, offset=0.14)
        assert np.all(scale == 1.0)
        got = look_ahead(advance_pose(P, vw, h), 0.14)
        np.testing.assert_allclose(got, look_ahead(P, 0.14) + h * U, rtol=0, atol=1e-12)


def test_small_steps_give_the_continuous_law():
    # (v, ω) -> (u·heading, u·normal / d) as h -> 0 (Siciliano et al. §11.6.2)
    P = np.array([[0.3, -0.2, 0.7]])
    u = np.array([[0.1, -0.05]])
    vw, _ = command(P, u, h=1e-6, offset=0.2)
    th = 0.7
    v = u[0] @ [math.cos(th), math.sin(th)]
    w = u[0] @ [-math.sin(th), math.cos(th)] / 0.2
    np.testing.assert_allclose(vw[0], [v, w], rtol=1e-5)


def test_budget_is_tight_and_limits_scale_commands_down():
    h = 0.2
    s = speed_budget(WAFFLE, h)
    # a straight-ahead and a sideways command at exactly the budget meet one limit each
    P = np.zeros((2, 3))
    U = np.array([[s, 0.0], [0.0, s]])
    vw, scale = command(P, U, h=h, offset=WAFFLE.offset, v_max=WAFFLE.v_max, omega_max=1e9)
    assert np.all(scale == 1.0) and abs(vw[0, 0]) <= WAFFLE.v_max * (1 + 1e-12)
    vw, scale = command(P, 1.2 * U, h=h, offset=WAFFLE.offset, v_max=WAFFLE.v_max, omega_max=1.82)
    assert np.all(scale < 1.0)
    assert np.all(np.abs(vw[:, 0]) <= WAFFLE.v_max + 1e-12)
    assert np.all(np.abs(vw[:, 1]) <= WAFFLE.omega_max + 1e-12)


def test_fold_values_for_the_experiment():
    f = fold(WAFFLE, h=0.2, u_max=0.22, r_min=0.3, r=0.3, rho=0.05)
    assert f.u_max == pytest.approx(f.speed / (2 * math.sqrt(2)))
    assert f.u_max < 0.22
    # bodies within R_b + d of their points, kept BODY_GAP apart between samples
    need = 2 * (WAFFLE.radius + WAFFLE.offset) + 2 * f.deviation + BODY_GAP
    assert math.sqrt(f.r_min**2 - f.step_length**2) == pytest.approx(need)
    assert f.body_clearance == pytest.approx(BODY_GAP)
    assert f.r == pytest.approx(f.r_min + math.sqrt(2) * 0.05)
    lone = fold(WAFFLE, h=0.2, u_max=0.22, r_min=0.3, r=0.3, rho=0.05, followers=False)
    assert lone.u_max == pytest.approx(f.speed / math.sqrt(2))
    # a formation already inside the budget keeps its values
    big = fold(WAFFLE, h=0.2, u_max=0.01, r_min=2.0, r=3.0, rho=0.05)
    assert (big.u_max, big.r_min, big.r) == (0.01, 2.0, 3.0)


def test_fold_formation_scales_slots_and_shrinks_U():
    fm = load_formation("scenarios/paper_experiment.toml")
    ff, f = fold_formation(fm, model=WAFFLE)
    assert ff.u_max == f.u_max and ff.r_min == f.r_min and ff.r == f.r
    for a, b in zip(fm.robots, ff.robots, strict=True):
        if a.role == "follower":
            assert np.linalg.norm(b.e_s) == pytest.approx(f.r)
            np.testing.assert_allclose(b.e_s / f.r, a.e_s / fm.r)
        np.testing.assert_array_equal(a.x0, b.x0)
    assert max(abs(v) for v in ff.system.U.vertices.ravel()) == pytest.approx(f.u_max)


@pytest.mark.parametrize(
    ("kwargs", "what"),
    [
        ({"v_max": 0.0}, "robot.v_max"),
        ({"omega_max": -1.0}, "robot.omega_max"),
        ({"offset": 0.0}, "robot.offset"),
        ({"offset": -0.1}, "robot.offset"),
        ({"radius": -0.1}, "robot.radius"),
        ({"v_max": float("nan")}, "robot.v_max"),
        ({"v_max": 5e3}, "limits above 1e3"),
    ],
)
def test_nonsense_limits_are_refused(kwargs, what):
    vals = {"name": "x", "v_max": 0.2, "omega_max": 1.0, "radius": 0.1, "offset": 0.1} | kwargs
    with pytest.raises(ParameterError, match=what):
        RobotModel(**vals)


def test_unknown_model_and_missing_custom_values():
    with pytest.raises(ParameterError, match="unknown robot model 'roomba'"):
        resolve_model("roomba")
    with pytest.raises(ParameterError, match="needs"):
        resolve_model("custom", overrides={"v_max": 0.2})
    with pytest.raises(ParameterError, match="unknown key"):
        resolve_model("turtlebot3-waffle-pi", overrides={"wheel": 3})


def test_robot_table_in_a_formation_file():
    import tomllib

    data = tomllib.loads(SMALL)
    data["robot"] = {"model": "turtlebot3-waffle-pi", "offset": 0.1}
    fm = parse_formation(data)
    assert fm.robot_model.offset == 0.1 and fm.robot_model.v_max == 0.26
    data["robot"] = {"model": "turtlebot3-waffle-pi", "offst": 0.1}
    with pytest.raises(FormationError, match=r"\[robot\]: unknown key"):
        parse_formation(data)
    data["robot"] = {"model": "nope"}
    with pytest.raises(FormationError, match=r"robot\.model: unknown robot model"):
        parse_formation(data)
    data["robot"] = {"model": "turtlebot3-waffle-pi", "offset": 0.0}
    with pytest.raises(FormationError, match=r"robot\.offset"):
        parse_formation(data)


class PointPlant:
    """The point model as a plant: must reproduce simulate's default bit for bit."""

    def reset(self, x0, A, B):
        self.A, self.B, self.x = A, B, x0.copy()

    def relocate(self, i, p):
        self.x[i] += p

    def advance(self, k, u):
        self.x = self.x @ self.A.T + u @ self.B.T
        return self.x


def test_plant_hook_is_transparent():
    import tomllib

    from segsets.sim import Perturbation

    fm = parse_formation(tomllib.loads(SMALL))
    perts = (Perturbation(3, 2, (0.2, -0.1)),)
    a = simulate(fm, steps=8, perturbations=perts)
    b = simulate(fm, steps=8, perturbations=perts, plant=PointPlant())
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.u, b.u)


def test_kinematic_plant_follows_the_point_model():
    fm, f = fold_formation(dense_formation(0), model=resolve_model("custom", overrides=_fast()))
    sets = formation_sets(fm)
    N = auto_horizon(fm, sets=sets).horizon
    point = simulate(fm, steps=12, horizon=N, sets=sets)
    T = start_targets(fm)
    plant = KinematicPlant(f.model, targets=lambda x: T)
    robot = simulate(fm, steps=12, horizon=N, sets=sets, plant=plant)
    assert plant.limited == 0
    # the exact inverse reproduces x + h u to rounding; the MPC sees the same states up to
    # that rounding, which the QP solver (accuracy ~1e-7) may amplify: agreement to 1e-5
    np.testing.assert_allclose(np.diff(robot.positions, axis=0), fm.h * robot.u, atol=1e-12)
    np.testing.assert_allclose(robot.positions, point.positions, rtol=0, atol=1e-5)
    np.testing.assert_allclose(
        look_ahead(plant.pose_log()[-1], f.model.offset), robot.positions[-1]
    )


def _fast():
    return {k: v for k, v in FAST_ROBOT.items() if k != "model"}


def _arc_min_gap(plant: KinematicPlant, samples: int = 16) -> float:
    """Least gap of two bodies along every logged step's arcs (between the samples too)."""
    P = plant.pose_log()
    best = math.inf
    for k, vw in enumerate(plant.commands):
        start = P[k]
        for j in range(samples + 1):
            C = advance_pose(start, vw, plant.h * j / samples)[:, :2]
            d = np.linalg.norm(C[:, None] - C[None, :], axis=-1)
            d[np.diag_indices(len(C))] = np.inf
            best = min(best, float(d.min()) - 2 * plant.model.radius)
    return best


@pytest.mark.parametrize("seed", [0, 1])
def test_bodies_keep_the_gap_on_dense_formations(seed):
    fm, f = fold_formation(dense_formation(seed))
    T = start_targets(fm)
    plant = KinematicPlant(f.model, targets=lambda x: T)
    N = auto_horizon(fm).horizon
    simulate(fm, steps=20, avoidance="safe", plant=plant, horizon=N)
    assert plant.limited == 0
    assert _arc_min_gap(plant) >= f.body_clearance - 1e-9


def test_relocation_turns_about_the_point():
    plant = KinematicPlant(WAFFLE, heading_noise=0.5, rng=1)
    plant.reset(np.array([[0.0, 0.0], [1.0, 1.0]]), np.eye(2), 0.2 * np.eye(2))
    before = look_ahead(plant.pose, WAFFLE.offset)
    plant.relocate(1, np.array([0.3, -0.2]))
    after = look_ahead(plant.pose, WAFFLE.offset)
    np.testing.assert_allclose(after[1], before[1] + [0.3, -0.2], atol=1e-12)
    assert plant.relocations[0][2] != 0.0
    np.testing.assert_allclose(
        body_centre(after, plant.pose[:, 2], WAFFLE.offset), plant.pose[:, :2], atol=1e-12
    )


def test_plant_refuses_other_models():
    plant = KinematicPlant(WAFFLE)
    with pytest.raises(ParameterError, match="A = I, B = hI"):
        plant.reset(np.zeros((1, 2)), 1.1 * np.eye(2), 0.2 * np.eye(2))
    with pytest.raises(ParameterError, match="model"):
        KinematicPlant("turtlebot")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="offset"):
        command(np.zeros((1, 3)), np.zeros((1, 2)), h=0.2, offset=0.0)


def test_between_samples_deviation_bounds_the_arc():
    h = 0.2
    s = speed_budget(WAFFLE, h)
    eps = between_samples_deviation(WAFFLE, h)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(200):
        th = rng.uniform(-np.pi, np.pi)
        phi = rng.uniform(-np.pi, np.pi)
        u = s * np.array([[math.cos(phi), math.sin(phi)]])
        P = np.array([[0.0, 0.0, th]])
        vw, _ = command(P, u, h=h, offset=WAFFLE.offset)
        p0 = look_ahead(P, WAFFLE.offset)[0]
        for t in np.linspace(0, h, 21):
            p = look_ahead(advance_pose(P, vw, t), WAFFLE.offset)[0]
            worst = max(worst, float(np.linalg.norm(p - (p0 + t * u[0]))))
    assert 0 < worst <= eps

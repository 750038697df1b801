"""``segsets simulate --robot / --plant``: outputs, the Table II report, bad input (exit 2)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from _formations import SMALL

from segsets.cli import main

ROOT = Path(__file__).resolve().parent.parent
EXPERIMENT = str(ROOT / "scenarios" / "paper_experiment.toml")

FAST = """
[robot]
model = "custom"
v_max = 1.0
omega_max = 4.0
radius = 0.1
offset = 0.25
"""


@pytest.fixture
def small_robot(tmp_path: Path) -> Path:
    p = tmp_path / "small.toml"
    p.write_text(SMALL.replace("u_max = 2.5", "u_max = 0.35") + FAST)
    return p


def test_robot_run_writes_figures_and_reports(small_robot, tmp_path, capsys):
    out = tmp_path / "r"
    rc = main(["simulate", str(small_robot), "--robot", "file", "--out", str(out), "--steps", "4"])
    assert rc == 0
    names = sorted(p.name for p in out.iterdir())
    assert {"poses.npy", "robots.png", "snapshots.png", "metrics.json"} <= set(names)
    m = json.loads((out / "metrics.json").read_text())
    rb = m["robot"]
    assert rb["plant"] == "kinematic" and rb["limited_commands"] == 0
    assert rb["fold"]["u_max"] < 0.35 and rb["fold"]["r_min"] > 0.4
    text = capsys.readouterr().out
    assert "speed budget" in text and "Table II" not in text  # not the experiment


def test_experiment_run_reports_table2_beside_the_paper(tmp_path, capsys):
    out = tmp_path / "e"
    argv = ["simulate", EXPERIMENT, "--robot", "turtlebot3-waffle-pi", "--out", str(out)]
    rc = main([*argv, "--steps", "2", "--avoidance", "off", "--perturb", "none"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "paper 'Obst., Prtb., No AMS': 15, 16, 17 — reachable only with h >= 0.653 s" in text
    assert "paper 'Obst., Prtb. and AMS': 12, 13, 14 — reachable only with h >= 0.804 s" in text
    assert "leaders need >= 23 steps whatever h is" in text
    assert "robot 2 (follower): look-ahead point (-0.22, 1.60)" in text
    m = json.loads((out / "metrics.json").read_text())
    assert m["robot"]["fold"]["u_max"] == pytest.approx(0.0914, abs=1e-4)


def test_ams_runs_on_robots(small_robot, tmp_path, capsys):
    """AMS and the robot layer combine: bounds calibrated on the formation drive the trigger
    of a folded differential-drive run (some steps fed the prediction, the first measured)."""
    import numpy as np

    bounds = tmp_path / "bounds.json"
    argv = ["ams", "calibrate", str(small_robot), "--gamma", "0.01", "--window", "3"]
    assert main([*argv, "--out", str(bounds)]) == 0
    out = tmp_path / "ams"
    rc = main(
        ["simulate", str(small_robot), "--robot", "file", "--ams", "decentralised",
         "--bounds", str(bounds), "--out", str(out), "--steps", "10"]
    )  # fmt: skip
    assert rc == 0
    capsys.readouterr()
    m = json.loads((out / "metrics.json").read_text())
    assert m["settings"]["trigger"] == "DecentralisedChernoff" and m["robot"]["fold"]
    fed = np.load(out / "log.npz")["trigger"]
    assert fed[0].all() and not fed.all()  # measured at k = 0, predictions fed later


def test_realtime_run_reports_misses(small_robot, tmp_path, capsys):
    out = tmp_path / "rt"
    rc = main(
        ["simulate", str(small_robot), "--robot", "file", "--realtime", "--out", str(out),
         "--steps", "2"]
    )  # fmt: skip
    assert rc == 0
    rt = json.loads((out / "metrics.json").read_text())["robot"]["realtime"]
    assert rt["steps"] == 2 and len(rt["compute"]) == 2  # times are not asserted
    assert "real time: period 0.2 s" in capsys.readouterr().out


def test_experiment_perturbations_and_the_h_they_need():
    from segsets.experiment import experiment_perturbations, required_sampling_time
    from segsets.formation import load_formation

    perts, heading = experiment_perturbations([1, 2, 3, 4, 5], seed=3)
    assert sorted(p.robot for p in perts) == [2, 4] and heading == pytest.approx(0.7854, abs=1e-4)
    assert all(5 <= p.step <= 30 for p in perts)
    assert all(max(abs(v) for v in p.displacement) <= 0.5 for p in perts)
    assert perts == experiment_perturbations([1, 2, 3, 4, 5], seed=3)[0]  # seeded
    with pytest.raises(Exception, match="has no robot"):
        experiment_perturbations([1, 3])
    fm = load_formation(EXPERIMENT)
    # leaders in Ω_e by step 16: robot 1 must close 2.35 − ρ per axis at 0.22·h per step
    need = required_sampling_time(fm, leaders=16, followers=18, v_max=0.26)
    assert need.binding == 1
    assert need.h_box == pytest.approx((2.35 - 0.05) / (16 * 0.22))
    # and at the file's h = 0.2 s the printed U gives min_steps 53 > 16 (segsets certify)
    assert (2.35 - 0.05) / (0.2 * 0.22) > 16
    # folded for the Waffle Pi, a step moves an error <= d/√2 per axis whatever h is
    from segsets.experiment import folded_min_steps
    from segsets.robots import MODELS, fold

    d = MODELS["turtlebot3-waffle-pi"].offset
    assert folded_min_steps(fm, d)[1] == 23
    for h in (0.1, 0.2, 0.65, 1.0, 2.0, 5.0):
        f = fold(MODELS["turtlebot3-waffle-pi"], h=h, u_max=0.22, r_min=0.3, r=0.3, rho=0.05)
        assert h * f.u_max <= d / 2**0.5 + 1e-12


@pytest.mark.parametrize(
    ("argv", "msg"),
    [
        (["--robot", "roomba"], "unknown robot model 'roomba'"),
        (["--robot", "file"], "no [robot] table"),
    ],
)
def test_bad_robot_input_is_one_line_exit_2(tmp_path, capsys, argv, msg):
    p = tmp_path / "s.toml"
    p.write_text(SMALL)
    out = tmp_path / "o"
    rc = main(["simulate", str(p), "--out", str(out), *argv])
    err = capsys.readouterr().err
    assert rc == 2 and msg in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_bad_robot_table_is_exit_2(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text(SMALL + FAST.replace("offset = 0.25", "offset = -0.25"))
    rc = main(["simulate", str(p), "--out", str(tmp_path / "o"), "--robot", "file"])
    err = capsys.readouterr().err
    assert rc == 2 and "robot.offset" in err and len(err.strip().splitlines()) == 1


def test_missing_irsim_is_one_clear_error(small_robot, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "irsim", None)  # import irsim raises ImportError
    out = tmp_path / "o"
    rc = main(["simulate", str(small_robot), "--plant", "irsim", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "'ir-sim' is not installed" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()

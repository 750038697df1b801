"""Tests of ``segsets simulate`` (segsets.cli_sim): outputs, the horizon rule, error rules.

Every bad input must give exit status 2, one line on stderr, and write nothing at all.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from _formations import SMALL

import segsets.cli_sim as cli_sim
from segsets.cli import main
from segsets.sim import load_log

ROOT = Path(__file__).resolve().parent.parent
PAPER = str(ROOT / "scenarios" / "paper_simulation.toml")


@pytest.fixture
def small(tmp_path: Path) -> Path:
    p = tmp_path / "small.toml"
    p.write_text(SMALL)
    return p


def _listing(d: Path) -> list[str]:
    return sorted(str(p.relative_to(d)) for p in d.rglob("*"))


def test_simulate_writes_everything(small, tmp_path, capsys):
    out = tmp_path / "runs" / "a"
    rc = main(
        [
            "simulate",
            str(small),
            "--out",
            str(out),
            "--steps",
            "14",
            "--perturb",
            "robots=2;steps=5;size=0.3;seed=1",
        ]
    )
    assert rc == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "log.npz",
        "metrics.json",
        "summary.csv",
        "trajectory.png",
    ]
    m = json.loads((out / "metrics.json").read_text())
    assert m["horizon"] == {"file": 8, "used": 8, "source": "file"} and m["changes"] == []
    assert m["steps"] == 14 and m["perturbations"][0]["robot"] == 2
    assert m["settings"]["perturb_resolved"].startswith("robots=2;steps=5;size=0.3;seed=1")
    assert m["settings"]["trigger"] == "AlwaysMeasured"
    assert {"leaders_omega", "n_c_actual", "n_c_predicted", "min_distance"} <= set(m["metrics"])
    assert m["remark3"] and m["remark3"][0]["in_theta_N"] is True
    assert load_log(out)["positions"].shape == (15, 2, 2)
    assert (out / "trajectory.png").read_bytes()[:4] == b"\x89PNG"
    text = capsys.readouterr().out
    assert "small: 14 steps" in text and "wrote" in text
    assert not [p for p in tmp_path.rglob(".*tmp*")]  # no temporary left


def test_paper_scenario_says_what_it_changed(tmp_path, capsys):
    """As printed (N = 10) every start is outside Θ_N: the command says so, runs N = 40,
    and records the change."""
    out = tmp_path / "paper"
    rc = main(["simulate", PAPER, "--out", str(out), "--no-collision", "--steps", "3"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "infeasible" in text and "N = 40" in text and "changed: mpc.horizon 10 -> 40" in text
    m = json.loads((out / "metrics.json").read_text())
    (ch,) = m["changes"]
    assert (ch["what"], ch["from"], ch["to"]) == ("mpc.horizon", 10, 40)
    assert "Θ_N" in ch["why"] and m["horizon"]["used"] == 40
    assert m["min_steps"] == {"1": 40, "2": 20, "3": 40, "4": 19, "5": 21}


def test_horizon_auto(small, tmp_path):
    out = tmp_path / "o"
    assert (
        main(["simulate", str(small), "--out", str(out), "--steps", "2", "--horizon", "auto"]) == 0
    )
    m = json.loads((out / "metrics.json").read_text())
    assert m["horizon"]["source"].startswith("auto") and m["horizon"]["used"] <= 8


BAD = [
    (["--horizon", "10", "--steps", "2"], "robot 1"),  # infeasible, as given
    (["--perturb", "steps=3"], "missing key 'size'"),
    (["--perturb", "robots=9;steps=1;size=0.5"], "no robot with id"),
    (["--perturb", "paper", "--steps", "5"], "not before the end of the run"),
    (["--roundabout", "middle", "--steps", "2"], "--roundabout: expected auto, crowded, off or"),
    (["--roundabout", "1,nan", "--steps", "2"], "--roundabout: expected auto, crowded, off or"),
]


@pytest.mark.parametrize("extra, match", BAD)
def test_bad_input_exit_2_nothing_written(tmp_path, capsys, extra, match):
    before = _listing(tmp_path)
    out = tmp_path / "out"
    rc = main(["simulate", PAPER, "--out", str(out), *extra])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("segsets: error:") and match in err
    assert "Traceback" not in err
    assert _listing(tmp_path) == before and not out.exists()


def test_bad_file_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[dynamics\n")
    for path in (bad, tmp_path / "missing.toml"):
        rc = main(["simulate", str(path), "--out", str(tmp_path / "o")])
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1 and not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "extra", [["--noise", "-1"], ["--steps", "0"], ["--horizon", "x"], ["--seed", "-2"], []]
)
def test_bad_options_exit_2(small, tmp_path, capsys, extra):
    argv = ["simulate", str(small), *extra]
    if extra:
        argv += ["--out", str(tmp_path / "o")]  # else: --out is missing
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines()[-1].startswith("segsets: error:")
    assert not (tmp_path / "o").exists()


def test_existing_directory_needs_force(small, tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    rc = main(["simulate", str(small), "--out", str(out), "--steps", "2"])
    assert rc == 2 and "--force" in capsys.readouterr().err
    assert _listing(out) == ["keep.txt"]
    assert main(["simulate", str(small), "--out", str(out), "--steps", "2", "--force"]) == 0
    assert "keep.txt" not in _listing(out) and "metrics.json" in _listing(out)
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["simulate", str(small), "--out", str(empty), "--steps", "2"]) == 0


def test_interrupt_writes_nothing(small, tmp_path, monkeypatch, capsys):
    """An interrupt while writing: exit 130, no DIR, no temporary directory."""

    def boom(run, directory):
        (directory / "log.npz").write_bytes(b"partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_sim, "write_outputs", boom)
    before = _listing(tmp_path)
    rc = main(["simulate", str(small), "--out", str(tmp_path / "o"), "--steps", "2"])
    assert rc == 130 and "nothing written" in capsys.readouterr().err
    assert _listing(tmp_path) == before


def test_noise_and_seed_are_recorded_and_reproducible(small, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for d in (a, b):
        assert (
            main(
                [
                    "simulate",
                    str(small),
                    "--out",
                    str(d),
                    "--steps",
                    "5",
                    "--noise",
                    "0.01",
                    "--seed",
                    "3",
                ]
            )
            == 0
        )
    assert np.array_equal(load_log(a)["measured"], load_log(b)["measured"])
    m = json.loads((a / "metrics.json").read_text())
    assert m["settings"]["noise"] == 0.01 and m["settings"]["seed"] == 3


def test_extension_points(small, tmp_path, monkeypatch):
    """An added option reaches metrics.json; an added trigger factory is used."""
    from segsets.ams import HeuristicTrigger

    def add(p):
        p.add_argument("--demo-threshold", type=float, default=None)

    def make(args, formation, sets):
        if args.demo_threshold is None:
            return None
        return HeuristicTrigger(threshold=args.demo_threshold)

    monkeypatch.setattr(cli_sim, "ARGUMENTS", [*cli_sim.ARGUMENTS, add])
    monkeypatch.setattr(cli_sim, "TRIGGERS", [make])
    out = tmp_path / "o"
    assert (
        main(["simulate", str(small), "--out", str(out), "--steps", "3", "--demo-threshold", "3"])
        == 0
    )
    m = json.loads((out / "metrics.json").read_text())
    assert m["settings"]["demo_threshold"] == 3.0 and m["settings"]["trigger"] == "HeuristicTrigger"


def test_avoidance_flag_and_safety_certificate(tmp_path, capsys):
    """--avoidance safe on the positions reading: metrics.json says safety_certified true,
    with the minimum distances, and the summary line says so; the paper scheme is the file's
    default."""
    out = tmp_path / "safe"
    assert (
        main(
            [
                "simulate",
                "scenarios/paper_simulation_positions.toml",
                "--out",
                str(out),
                "--avoidance",
                "safe",
                "--steps",
                "20",
            ]
        )
        == 0
    )
    m = json.loads((out / "metrics.json").read_text())
    assert m["avoidance"] == "safe" and m["safety_certified"] is True
    assert m["min_pair_distance"] >= 0.4 and m["pair_violations"] == 0
    assert m["between_samples_lower_bound"] <= m["min_pair_distance"]
    assert "safety certified" in capsys.readouterr().out
    out2 = tmp_path / "paper"
    assert (
        main(
            [
                "simulate",
                "scenarios/paper_simulation_positions.toml",
                "--out",
                str(out2),
                "--steps",
                "3",
            ]
        )
        == 0
    )
    assert json.loads((out2 / "metrics.json").read_text())["avoidance"] == "paper"


def test_safe_refuses_the_printed_scenario(tmp_path, capsys):
    """The scenario as printed starts robots 2 and 4 on one point: "safe" refuses it, naming
    the pair (no scheme can keep it apart), and writes nothing."""
    out = tmp_path / "o"
    assert (
        main(
            [
                "simulate",
                "scenarios/paper_simulation.toml",
                "--out",
                str(out),
                "--avoidance",
                "safe",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "robots 2 and 4 start 0 apart" in err and err.count("\n") == 1
    assert not out.exists()


def test_animate_writes_a_gif(small, tmp_path, capsys):
    """--animate adds trajectory.gif (a GIF with several frames) to the outputs."""
    from PIL import Image

    out = tmp_path / "anim"
    assert main(["simulate", str(small), "--out", str(out), "--steps", "6", "--animate"]) == 0
    gif = out / "trajectory.gif"
    with Image.open(gif) as im:
        assert im.format == "GIF" and getattr(im, "n_frames", 1) >= 5
    assert "trajectory.gif" in capsys.readouterr().out


def test_conflicting_targets_warn_in_one_line(tmp_path, capsys):
    """Two groups' target regions closer than r_min: one warning line on stderr, and the
    run goes on (the safe scheme may still converge)."""
    text = SMALL.replace("followers = [2]", "followers = []").replace(
        "[[robots]]\nid = 1",
        "[[groups]]\nleader = 2\ngoal = [0.55, 0.0]\nfollowers = []\n[[robots]]\nid = 1",
    )
    path = tmp_path / "conflict.toml"
    path.write_text(text)
    out = tmp_path / "o"
    assert main(["simulate", str(path), "--out", str(out), "--steps", "2"]) == 0
    err = [ln for ln in capsys.readouterr().err.splitlines() if "warning" in ln]
    assert len(err) == 1 and err[0].startswith("segsets: warning: robots 1 and 2")
    assert (out / "metrics.json").exists()


def test_roundabout_option_reaches_the_run(small, tmp_path):
    """``--roundabout`` overrides the file's key and is recorded in metrics.json, with the
    centre the run used ("crowded" on a formation this small: none)."""
    for value, want, used in (
        ("auto", "auto", True),
        ("crowded", "crowded", False),
        ("1.5,-2", [1.5, -2.0], True),
        ("off", None, False),
    ):
        out = tmp_path / f"o-{value}"
        args = ["simulate", str(small), "--out", str(out), "--steps", "2"]
        assert main([*args, "--avoidance", "safe", "--roundabout", value]) == 0
        metrics = json.loads((out / "metrics.json").read_text())
        assert metrics["roundabout"] == want
        centre = metrics["roundabout_centre"]
        assert (centre is not None) == used, (value, centre)
        if isinstance(want, list):
            assert centre == want


def test_metrics_json_records_the_stretches_without_progress(small, tmp_path, monkeypatch, capsys):
    """``no_progress`` in metrics.json and the printed summary: stretches injected (the small
    run has none of its own), summed up per robot and by the longest."""
    import segsets.metrics
    from segsets.metrics import NoProgress

    out = tmp_path / "o"
    args = ["simulate", str(small), "--out", str(out), "--avoidance", "safe", "--steps", "3"]
    assert main(args) == 0
    assert json.loads((out / "metrics.json").read_text())["no_progress"] == {
        "robots": 0,
        "longest": 0,
        "longest_robot": None,
        "stretches": [],
    }
    fake = (NoProgress(2, 8, 10), NoProgress(2, 14, 20), NoProgress(1, 9, 9))
    monkeypatch.setattr(segsets.metrics, "no_progress", lambda res: fake)
    capsys.readouterr()
    assert main([*args[:3], str(tmp_path / "p"), *args[4:]]) == 0
    assert "no progress (outside Ω_e" in capsys.readouterr().out
    npg = json.loads((tmp_path / "p" / "metrics.json").read_text())["no_progress"]
    assert (npg["robots"], npg["longest"], npg["longest_robot"]) == (2, 7, 2)
    assert npg["stretches"][1] == {"robot": 2, "first": 14, "last": 20}

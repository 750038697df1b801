"""Tests of ``segsets ams calibrate`` and ``segsets simulate --ams`` (segsets.cli_ams).

Every bad input must give exit status 2, one line on stderr, and write nothing at all.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from _formations import SMALL

from segsets.ams import AMSBounds
from segsets.cli import main

#: One robot only: bounds of SMALL do not fit it.
SOLO = (
    SMALL.split("[[groups]]")[0]
    + """
[[groups]]
leader = 1
goal = [0.0, 0.0]
[[robots]]
id = 1
position = [2.0, 1.0]
Q = 15.0
R = 10.0
"""
)


def run(argv: list[str]) -> int:
    """``segsets`` exit status, whether the error came from argparse (SystemExit) or not."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


CAL = ["--runs", "2", "--steps", "12", "--spread", "0.5", "--workers", "1"]


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("ams_cli")
    (d / "small.toml").write_text(SMALL)
    (d / "solo.toml").write_text(SOLO)
    bounds = d / "bounds.json"
    assert run(["ams", "calibrate", str(d / "small.toml"), "--out", str(bounds), *CAL]) == 0
    return {"dir": d, "small": d / "small.toml", "solo": d / "solo.toml", "bounds": bounds}


def _one_error_line(capsys, *needles: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    for n in needles:
        assert n in err[0], err[0]
    return err[0]


def test_calibrate_writes_bounds(files, tmp_path, capsys):
    """Exit 0; the JSON reads back as AMSBounds with γ, w, noise and robots recorded; the
    summary names α_i and the centralised α."""
    out = tmp_path / "b.json"
    rc = run(
        [
            "ams",
            "calibrate",
            str(files["small"]),
            "--out",
            str(out),
            "--gamma",
            "0.001",
            "--window",
            "4",
            "--noise",
            "0.04",
            "--seed",
            "9",
            *CAL,
        ]
    )
    assert rc == 0
    b = AMSBounds.from_json(out)
    assert (b.gamma, b.w, b.seed, b.n_runs) == (0.001, 4, 9, 2)
    assert b.provenance["noise_std"] == 0.04 and b.provenance["robot_ids"] == [1, 2]
    assert b.provenance["horizon"] == 8 and b.horizon == 8
    text = capsys.readouterr().out
    assert "α chernoff" in text and "α exact" in text and "α empirical" in text
    assert "centralised (2×4 window): chernoff" in text and f"wrote {out}" in text
    # γ = 0.001, δ = 0.05 and 2 runs × 12 steps: run 1's 3 blocks are far too few
    assert (
        "empirical, decentralised: refused: at γ = 0.001, δ = 0.05 it needs at least 2995" in text
    )
    assert "exact, decentralised: P ≤ γ for Gaussian windows" in text and "NOT verified" in text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.json"]


def test_calibrate_says_when_the_file_horizon_is_infeasible(tmp_path, capsys, monkeypatch):
    """On the paper's scenario (N = 10 infeasible) the command says it runs N = 40."""
    paper = Path(__file__).resolve().parents[1] / "scenarios" / "paper_simulation.toml"
    import segsets.calibrate as cal

    seen = {}

    def fake(fm, **kw):  # do not spend time simulating: only the horizon decision matters
        seen.update(kw)
        raise cal.ParameterError("stop here")

    monkeypatch.setattr(cal, "calibrate", fake)
    rc = run(["ams", "calibrate", str(paper), "--out", str(tmp_path / "b.json")])
    assert rc == 2
    out = capsys.readouterr().out
    assert "closest faithful variant" in out and "N = 40" in out
    assert seen["horizon"] is None and not (tmp_path / "b.json").exists()
    assert seen["delta"] is None  # the library default δ
    rc = run(["ams", "calibrate", str(paper), "--out", str(tmp_path / "b.json"), "--delta", "0.2"])
    assert rc == 2 and seen["delta"] == 0.2


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--gamma", "1.5"], "--gamma"),
        (["--gamma", "0"], "--gamma"),
        (["--gamma", "x"], "--gamma"),
        (["--delta", "1"], "--delta"),
        (["--delta", "nan"], "--delta"),
        (["--window", "0"], "--window"),
        (["--noise", "0"], "--noise"),
        (["--runs", "-1"], "--runs"),
        (["--horizon", "zero"], "--horizon"),
    ],
)
def test_calibrate_bad_options_exit_2_and_write_nothing(files, tmp_path, capsys, extra, needle):
    """Bad γ, window, noise, runs or horizon: exit 2, one line, nothing written."""
    out = tmp_path / "b.json"
    assert run(["ams", "calibrate", str(files["small"]), "--out", str(out), *extra]) == 2
    _one_error_line(capsys, needle)
    assert list(tmp_path.iterdir()) == []


def test_calibrate_refuses_to_overwrite_without_force(files, tmp_path, capsys):
    """An existing --out is kept untouched without --force, replaced with it."""
    out = tmp_path / "b.json"
    out.write_text("old")
    assert run(["ams", "calibrate", str(files["small"]), "--out", str(out), *CAL]) == 2
    _one_error_line(capsys, "exists")
    assert out.read_text() == "old"
    assert run(["ams", "calibrate", str(files["small"]), "--out", str(out), *CAL, "--force"]) == 0
    assert AMSBounds.from_json(out).n_robots == 2


def test_calibrate_missing_folder_or_scenario(files, tmp_path, capsys):
    """A missing output folder or scenario file: exit 2, nothing written."""
    assert (
        run(["ams", "calibrate", str(files["small"]), "--out", str(tmp_path / "no" / "b.json")])
        == 2
    )
    _one_error_line(capsys, "does not exist")
    assert (
        run(["ams", "calibrate", str(tmp_path / "none.toml"), "--out", str(tmp_path / "b.json")])
        == 2
    )
    capsys.readouterr()
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------- simulate --ams


@pytest.mark.parametrize(
    ("mode", "trigger"),
    [
        ("off", "AlwaysMeasured"),
        ("heuristic", "HeuristicTrigger"),
        ("decentralised", "DecentralisedChernoff"),
        ("centralised", "CentralisedChernoff"),
        ("hoeffding", "HoeffdingTrigger"),
    ],
)
def test_simulate_ams_modes_run(files, tmp_path, mode, trigger):
    """Every mode runs end to end; metrics.json names the trigger and the options."""
    out = tmp_path / "run"
    args = [
        "simulate",
        str(files["small"]),
        "--out",
        str(out),
        "--steps",
        "12",
        "--noise",
        "0.05",
        "--ams",
        mode,
        "--perturb",
        "robots=2;steps=6;size=0.6;seed=1",
    ]
    if mode in ("decentralised", "centralised", "hoeffding"):
        args += ["--bounds", str(files["bounds"])]
    assert run(args) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["settings"]["trigger"] == trigger and m["settings"]["ams"] == mode


def test_simulate_heuristic_threshold_is_used(files, tmp_path):
    """--heuristic-threshold replaces 3: a tiny threshold feeds the measurement every step."""
    import numpy as np

    from segsets.sim import load_log

    out = tmp_path / "run"
    assert (
        run(
            [
                "simulate",
                str(files["small"]),
                "--out",
                str(out),
                "--steps",
                "10",
                "--noise",
                "0.05",
                "--ams",
                "heuristic",
                "--heuristic-threshold",
                "1e-9",
            ]
        )
        == 0
    )
    trig = load_log(out)["trigger"]
    assert np.all(trig)
    out2 = tmp_path / "run2"
    assert (
        run(
            [
                "simulate",
                str(files["small"]),
                "--out",
                str(out2),
                "--steps",
                "10",
                "--noise",
                "0.05",
                "--ams",
                "heuristic",
                "--ams-rule",
                "paper",
            ]
        )
        == 0
    )
    assert not np.any(load_log(out2)["trigger"][1:])  # δ̄ ≈ 0.1 never reaches 3


@pytest.mark.parametrize("K", [0, 2])
def test_simulate_ams_rule_capped_feeds_the_measurement_every_K_plus_1_steps(files, tmp_path, K):
    """--ams-rule capped (the default) with a threshold that never fires: the measurement
    is fed exactly when a robot has been fed K predictions in a row; the rule is recorded."""
    import numpy as np

    from segsets.sim import load_log

    out = tmp_path / "run"
    assert (
        run(
            [
                "simulate",
                str(files["small"]),
                "--out",
                str(out),
                "--steps",
                "12",
                "--noise",
                "0.05",
                "--ams",
                "heuristic",
                "--heuristic-threshold",
                "1e4",
                "--max-predicted",
                str(K),
            ]
        )
        == 0
    )
    trig = load_log(out)["trigger"]
    want = np.array([k % (K + 1) == 0 for k in range(12)])
    assert (trig == want[:, None]).all()
    m = json.loads((out / "metrics.json").read_text())
    assert m["settings"]["ams_rule"] == "capped" and m["settings"]["max_predicted"] == K


def test_simulate_max_predicted_needs_the_capped_rule(files, tmp_path, capsys):
    """--max-predicted with --ams-rule paper: exit 2, one line, nothing written."""
    out = tmp_path / "run"
    assert (
        run(
            [
                "simulate",
                str(files["small"]),
                "--out",
                str(out),
                "--steps",
                "6",
                "--ams",
                "heuristic",
                "--ams-rule",
                "paper",
                "--max-predicted",
                "3",
            ]
        )
        == 2
    )
    _one_error_line(capsys, "--max-predicted")
    assert not out.exists()


def _bad_bounds(d: Path) -> dict[str, Path]:
    good = json.loads((d / "bounds.json").read_text())
    out = {}
    out["not_json"] = d / "not.json"
    out["not_json"].write_text("{nope")
    out["wrong"] = d / "wrong.json"
    out["wrong"].write_text(json.dumps({**good, "gamma": 2.0}))
    out["binary"] = d / "bin.json"
    out["binary"].write_bytes(b"\xff\xfe\x00")
    return out


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--ams", "centralised"], "needs --bounds"),
        (["--ams", "hoeffding"], "needs --bounds"),
        (["--ams", "off", "--bounds", "{bounds}"], "only used with"),
        (["--ams", "heuristic", "--bounds", "{bounds}"], "only used with"),
        (["--ams", "centralised", "--heuristic-threshold", "2"], "--heuristic-threshold"),
        (["--ams", "heuristic", "--heuristic-threshold", "-1"], "--heuristic-threshold"),
        (["--ams", "sometimes"], "--ams"),
        (["--ams", "decentralised", "--bounds", "{missing}"], "cannot read"),
        (["--ams", "decentralised", "--bounds", "{not_json}"], "not valid JSON"),
        (["--ams", "decentralised", "--bounds", "{wrong}"], "gamma"),
        (["--ams", "decentralised", "--bounds", "{binary}"], "--bounds"),
    ],
)
def test_simulate_ams_errors_exit_2_and_write_nothing(files, tmp_path, capsys, extra, needle):
    """Missing/invalid bounds, options that do not fit the mode: exit 2, one line, no DIR."""
    names = {
        "bounds": files["bounds"],
        "missing": tmp_path / "missing.json",
        **_bad_bounds(files["dir"]),
    }
    extra = [x.format(**{k: str(v) for k, v in names.items()}) for x in extra]
    out = tmp_path / "run"
    assert run(["simulate", str(files["small"]), "--out", str(out), "--steps", "6", *extra]) == 2
    _one_error_line(capsys, needle)
    assert not out.exists()


def test_simulate_refuses_bounds_of_other_robots(files, tmp_path, capsys):
    """Bounds calibrated for 2 robots on a 1-robot scenario: exit 2, nothing written."""
    out = tmp_path / "run"
    assert (
        run(
            [
                "simulate",
                str(files["solo"]),
                "--out",
                str(out),
                "--steps",
                "6",
                "--ams",
                "decentralised",
                "--bounds",
                str(files["bounds"]),
            ]
        )
        == 2
    )
    _one_error_line(capsys, "calibrated for 2 robot")
    assert not out.exists()


def test_simulate_notes_a_noise_mismatch(files, tmp_path, capsys):
    """Bounds calibrated at σ = 0.05 used with --noise 0.02: a note on stderr, the run goes on."""
    out = tmp_path / "run"
    assert (
        run(
            [
                "simulate",
                str(files["small"]),
                "--out",
                str(out),
                "--steps",
                "6",
                "--noise",
                "0.02",
                "--ams",
                "centralised",
                "--bounds",
                str(files["bounds"]),
            ]
        )
        == 0
    )
    assert "calibrated with measurement noise σ = 0.05" in capsys.readouterr().err


def test_simulate_refuses_bounds_of_another_horizon(files, tmp_path, capsys):
    """Bounds record their horizon (8 here); a run at N = 9 is refused in one line, exit 2,
    nothing written; at N = 8 it runs."""
    b = AMSBounds.from_json(files["bounds"])
    assert b.horizon == 8
    out = tmp_path / "run"
    assert (
        run(
            [
                "simulate",
                str(files["small"]),
                "--out",
                str(out),
                "--steps",
                "6",
                "--ams",
                "decentralised",
                "--bounds",
                str(files["bounds"]),
                "--horizon",
                "9",
            ]
        )
        == 2
    )
    _one_error_line(capsys, "calibrated at horizon N = 8", "this run uses N = 9")
    assert not out.exists()
    assert (
        run(
            [
                "simulate",
                str(files["small"]),
                "--out",
                str(out),
                "--steps",
                "6",
                "--ams",
                "decentralised",
                "--bounds",
                str(files["bounds"]),
                "--horizon",
                "8",
            ]
        )
        == 0
    )


@pytest.mark.parametrize("threshold", ["chernoff", "exact"])
def test_simulate_threshold_choice_reaches_the_trigger(files, tmp_path, capsys, threshold):
    """--threshold picks the α the trigger compares with (recorded in metrics.json); with
    exact bounds that the calibration did not verify, a note says P ≤ γ holds only for
    Gaussian windows (nothing claims it for the real deviations)."""
    import numpy as np

    from segsets.sim import load_log

    out = tmp_path / "run"
    assert (
        run(
            [
                "simulate",
                str(files["small"]),
                "--out",
                str(out),
                "--steps",
                "8",
                "--noise",
                "0.05",
                "--ams",
                "decentralised",
                "--bounds",
                str(files["bounds"]),
                "--threshold",
                threshold,
                "--ams-rule",
                "paper",
            ]
        )
        == 0
    )
    b = AMSBounds.from_json(files["bounds"])
    err = capsys.readouterr().err
    assert not b.claims_rate("exact")  # a 2-run calibration is far too small to verify it
    assert ("note: --threshold exact: P ≤ γ for Gaussian windows" in err) == (threshold == "exact")
    alpha = b.thresholds(threshold=threshold)[0]
    log = load_log(out)
    stat = log["trigger_statistic"][1:]
    fired = log["trigger"][1:]
    full = np.isfinite(stat).all(axis=1)
    assert (fired[full] == (stat[full] >= alpha)).all()
    assert json.loads((out / "metrics.json").read_text())["settings"]["ams_threshold"] == threshold


def test_simulate_empirical_without_enough_windows_and_threshold_misuse(files, tmp_path, capsys):
    """--threshold empirical with bounds that have none, or --threshold with --ams hoeffding:
    exit 2, one line naming the problem."""
    out = tmp_path / "run"
    assert (
        run(
            [
                "simulate",
                str(files["small"]),
                "--out",
                str(out),
                "--steps",
                "6",
                "--ams",
                "decentralised",
                "--bounds",
                str(files["bounds"]),
                "--threshold",
                "empirical",
            ]
        )
        == 2
    )
    _one_error_line(capsys, "empirical", "needs at least 299 independent calibration blocks")
    assert (
        run(
            [
                "simulate",
                str(files["small"]),
                "--out",
                str(out),
                "--steps",
                "6",
                "--ams",
                "hoeffding",
                "--bounds",
                str(files["bounds"]),
                "--threshold",
                "exact",
            ]
        )
        == 2
    )
    _one_error_line(capsys, "--threshold")
    assert not out.exists()

"""Progress of long work (issue #11): plain lines when stderr is not a terminal, quiet libraries.

Under pytest stderr is captured (not a terminal), so what is asserted here is exactly what a
log file or a CI transcript gets. No test asserts times: only that lines are present, carry
the right counts and contain no carriage return (a tqdm bar redrawn in place).
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest
from _formations import SMALL

from segsets.calibrate import nominal_deviations
from segsets.cli import main
from segsets.errors import InfeasibleError
from segsets.formation import parse_formation
from segsets.sim import simulate


@pytest.fixture(scope="module")
def small():
    return parse_formation(tomllib.loads(SMALL), source="small.toml")


def _lines(err: str) -> list[str]:
    assert "\r" not in err
    return [ln for ln in err.splitlines() if ln.strip()]


def test_simulate_reports_steps_and_converged_robots(small, capsys):
    """Run to convergence: the count of steps (no fake total such as /400) and converged i/n."""
    res = simulate(small, progress=True)
    lines = _lines(capsys.readouterr().err)
    assert lines, "no progress line"
    last = lines[-1]
    assert re.match(rf"small: {res.steps} steps, converged 2/2 \[\d+ s\]$", last), last
    assert all(re.match(r"small: \d+ steps, converged [0-2]/2 \[", ln) for ln in lines), lines


def test_simulate_fixed_length_reports_the_total(small, capsys):
    simulate(small, steps=6, progress=True)
    assert _lines(capsys.readouterr().err)[-1].startswith("small: 6/6 steps, converged ")


def test_simulate_is_quiet_by_default(small, capsys):
    simulate(small, steps=3)
    assert capsys.readouterr().err == ""


def test_failed_run_prints_no_progress_line(small, capsys):
    """An error must stay the only word: no 'final' progress line for a run that failed."""
    with pytest.raises(InfeasibleError):
        simulate(small, horizon=1, progress=True)
    assert capsys.readouterr().err == ""


def test_calibration_reports_runs(small, capsys):
    nominal_deviations(small, runs=2, steps=6, workers=1, progress=True)
    lines = _lines(capsys.readouterr().err)
    assert lines[-1].startswith("calibrate small: 2/2 runs")
    nominal_deviations(small, runs=1, steps=6, workers=1)
    assert capsys.readouterr().err == ""


def test_cli_simulate_reports_progress_when_not_a_terminal(tmp_path: Path, capsys):
    f = tmp_path / "small.toml"
    f.write_text(SMALL)
    assert main(["simulate", str(f), "--out", str(tmp_path / "run")]) == 0
    lines = _lines(capsys.readouterr().err)
    assert any(re.match(r"small: \d+ steps, converged 2/2", ln) for ln in lines), lines


def test_cli_calibrate_reports_progress_when_not_a_terminal(tmp_path: Path, capsys):
    f = tmp_path / "small.toml"
    f.write_text(SMALL)
    rc = main(
        [
            "ams",
            "calibrate",
            str(f),
            "--out",
            str(tmp_path / "b.json"),
            "--runs",
            "2",
            "--steps",
            "6",
            "--workers",
            "1",
        ]
    )
    assert rc == 0
    assert any(ln.startswith("calibrate small: 2/2 runs") for ln in _lines(capsys.readouterr().err))

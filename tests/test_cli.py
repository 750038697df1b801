"""`segsets certify`: table and JSON output, --horizon, one-line errors with exit status 2."""

from __future__ import annotations

import json

import pytest
from _formations import SMALL

from segsets.cli import main

FIELDS = {
    "id",
    "role",
    "initial_error",
    "horizon",
    "in_feasible_set",
    "min_steps",
    "V0",
    "d_m",
    "tau_paper",
    "tau_certified",
    "certified",
    "tau_observed",
}


def test_certify_as_printed_reports_infeasible(capsys):
    """As printed (N = 10), every start is outside Θ_N; the JSON says so robot by robot."""
    assert main(["certify", "scenarios/paper_simulation.toml", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["robots"]) == 5
    for r in out["robots"]:
        assert FIELDS <= set(r)
        assert r["in_feasible_set"] is False and r["certified"] is False
        assert r["tau_certified"] is None
    assert [r["min_steps"] for r in out["robots"]] == [40, 20, 40, 19, 21]


def test_certify_auto_horizon(capsys):
    """--horizon auto picks the largest min_steps; every robot is then certified and
    τ_observed <= τ_certified."""
    assert main(["certify", "scenarios/paper_simulation.toml", "--json", "--horizon", "auto"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["horizon"] == 40 and out["horizon_from"] == "auto"
    for r in out["robots"]:
        assert r["in_feasible_set"] and r["certified"], r["reasons"]
        assert r["min_steps"] <= r["tau_observed"] <= r["tau_certified"]


def test_certify_table(capsys):
    assert main(["certify", "scenarios/paper_experiment.toml", "--horizon", "auto"]) == 0
    out = capsys.readouterr().out
    assert "τ certified" in out and "paper_experiment" in out


@pytest.mark.parametrize(
    "argv, match",
    [
        (["certify", "missing.toml"], "cannot read"),
        (["certify", "scenarios/paper_simulation.toml", "--horizon", "x"], "--horizon"),
        (["certify", "scenarios/paper_simulation.toml", "--horizon", "0"], "positive"),
    ],
)
def test_certify_errors(capsys, argv, match):
    """Bad input: exit status 2, one line on stderr, nothing on stdout."""
    assert main(argv) == 2
    cap = capsys.readouterr()
    assert match in cap.err and cap.err.count("\n") == 1 and cap.out == ""


def test_unknown_command_exit_2(capsys):
    """A usage error is returned as status 2 (main never raises SystemExit)."""
    assert main(["frobnicate"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_certify_reports_both_bounds_and_region(capsys, tmp_path):
    """tau_certified is the smaller certified bound of tau_bounds; --region adds one τ per robot
    for every start within R (each vertex of the region has a witness)."""
    f = tmp_path / "small.toml"
    f.write_text(SMALL)
    assert main(["certify", str(f), "--json", "--region", "0.5"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["region_radius"] == 0.5
    for r in out["robots"]:
        b = r["tau_bounds"]
        # the value-shaped ladder is there only where certify's "auto" built it
        assert (
            {"theorem1_corrected", "ladder"}
            <= set(b)
            <= {
                "theorem1_corrected",
                "ladder",
                "value_ladder",
                "multistep",
            }
        )
        assert r["tau_certified"] == min(v["tau"] for v in b.values() if v["certified"])
        assert r["min_steps"] <= r["tau_observed"] <= b["ladder"]["tau"]
        assert b["ladder"]["tau"] <= 1.5 * r["tau_observed"] + 2
        assert r["tau_observed"] <= r["tau_certified_region"]
    assert main(["certify", str(f), "--region", "0.5"]) == 0
    table = capsys.readouterr().out
    assert "τ ladder" in table and "τ region (R = 0.5)" in table
    assert f"[{out['robots'][0]['min_steps']}, {out['robots'][0]['tau_certified']}]" in table


@pytest.mark.parametrize("module", ["segsets.cli_sim", "segsets.cli_ams"])
def test_a_broken_command_module_fails_loudly(monkeypatch, module):
    """An import error in a command's module is raised, not swallowed (the parser used to
    drop ``segsets simulate`` silently when segsets.cli_sim did not import)."""
    import sys

    from segsets.cli import build_parser

    assert {"simulate", "ams"} <= set(build_parser()._subparsers._group_actions[0].choices)
    monkeypatch.setitem(sys.modules, module, None)  # importing it now raises ImportError
    monkeypatch.delattr("segsets." + module.split(".")[1], raising=False)
    with pytest.raises(ImportError):
        build_parser()

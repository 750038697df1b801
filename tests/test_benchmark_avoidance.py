"""``benchmarks/avoidance.py`` as a script: records that resume, the report, the figure, and
one clear error for a bad records file."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

ARGS = ["--count", "2", "--min-robots", "5", "--max-robots", "6", "--steps", "40"]


def _main():
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from avoidance import main

    return main


def test_records_resume_report_and_figure(tmp_path, capsys, monkeypatch):
    main = _main()
    rec = tmp_path / "runs.jsonl"
    assert main([*ARGS, "--index", "1", "--records", str(rec)]) == 0
    first = [json.loads(line) for line in rec.read_text().splitlines()]
    assert [r["index"] for r in first] == [1]
    assert {"off", "paper", "safe"} <= set(first[0])
    out = capsys.readouterr()
    assert "1 of the 2 not run yet" in out.out
    # the same command again: formation 1 is not run again, formation 0 is
    assert main([*ARGS, "--records", str(rec)]) == 0
    lines = [json.loads(line) for line in rec.read_text().splitlines()]
    assert sorted(r["index"] for r in lines) == [0, 1] and lines[0] == first[0]
    out = capsys.readouterr()
    assert "1 formations from" in out.err and "[1/1] formation 0" in out.err
    assert "not run yet" not in out.out
    # the report and the figure from the records alone
    fig = tmp_path / "avoid.png"
    assert main([*ARGS, "--records", str(rec), "--report", "--figure", str(fig)]) == 0
    out = capsys.readouterr()
    assert "| safe | 5–20 | 2 |" in out.out and "[1/" not in out.err
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # other settings do not reuse these records, nor does a changed default
    assert main([*ARGS, "--steps", "41", "--records", str(rec), "--report"]) == 1
    assert "no formations" in capsys.readouterr().err
    import segsets.sim as sim

    far = sim.FOLLOWER_FAR
    assert main([*ARGS, "--follower-far", "0", "--records", str(rec), "--report"]) == 1
    assert sim.FOLLOWER_FAR == far  # the override is undone when main returns
    assert main([*ARGS, "--give-way", "0", "--records", str(rec), "--report"]) == 1
    contact = sim.ESCAPE_FROM_CONTACT
    assert main([*ARGS, "--escape-from-contact", "0", "--records", str(rec), "--report"]) == 1
    assert sim.ESCAPE_FROM_CONTACT is contact
    assert main([*ARGS, "--give-way-tracking", "0", "--records", str(rec), "--report"]) == 1
    assert sim.GIVE_WAY_TRACKING is True
    capsys.readouterr()
    monkeypatch.setattr(sim, "FOLLOWER_FAR", far + 1.0)  # as if the default had changed
    assert main([*ARGS, "--records", str(rec), "--report"]) == 1
    assert "no formations" in capsys.readouterr().err


def test_records_from_before_an_added_setting_are_reused_at_its_old_value(tmp_path, capsys):
    """A record whose key predates a setting of ADDED_SETTINGS (here ROUNDABOUT_MIN, added in
    session 16) ran under that setting's old value: it is reused and reported while the
    setting has that value, and not under another."""
    main = _main()
    from avoidance import ADDED_SETTINGS

    rec = tmp_path / "runs.jsonl"
    assert main([*ARGS, "--index", "1", "--records", str(rec)]) == 0
    r = json.loads(rec.read_text())
    assert r["key"]["settings"]["ROUNDABOUT_MIN"] == ADDED_SETTINGS["ROUNDABOUT_MIN"]
    del r["key"]["settings"]["ROUNDABOUT_MIN"]  # as written before the setting existed
    rec.write_text(json.dumps(r) + "\n")
    capsys.readouterr()
    assert main([*ARGS, "--index", "1", "--records", str(rec)]) == 0
    err = capsys.readouterr().err
    assert "1 formations from" in err and "[1/" not in err  # reused, not run again
    assert main([*ARGS, "--roundabout-min", "1", "--records", str(rec), "--report"]) == 1
    assert "no formations" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("extra", "text", "message"),
    [
        (["--report"], "{not json\n", "is not a JSON line"),
        (["--report", "--figure", "x.txt"], "", "--figure: expected a .png"),
        (["--index", "7"], "", "--index: expected integers in [0, 1]"),
        (["--report", "--figure", "no/such/dir/f.png"], "", "--figure: no directory"),
        (["--report", "--give-way", "-1"], "", "--give-way: expected a non-negative"),
        (["--report", "--follower-far", "nan"], "", "--follower-far: expected a non-negative"),
        (["--report", "--roundabout-min", "-1"], "", "--roundabout-min: expected a non-negative"),
        (["--report", "--escape-from-contact", "2"], "", "--escape-from-contact: invalid choice"),
    ],
)
def test_bad_input_is_one_clear_error(tmp_path, capsys, extra, text, message):
    rec = tmp_path / "runs.jsonl"
    rec.write_text(text)
    with pytest.raises(SystemExit) as exc:
        _main()([*ARGS, "--records", str(rec), *extra])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err

"""``benchmarks/avoidance_paired.py``: settings paired formation by formation, with the sign
test, on records of ``benchmarks/avoidance.py``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import avoidance_paired as paired


def _rec(j, n, off, safe, overrides=None, steps=150):
    """A record as avoidance.py writes it (the fields the comparison reads); ``safe`` None:
    the run hit the step cap."""
    key = {"seed": 0, "layout": "reflect", "steps": steps, "overrides": overrides or {}}
    key["roundabout"] = "crowded"
    return {
        "index": j,
        "n": n,
        "key": key,
        "off": {"t_seg": off, "steps": off + 5},
        "safe": {"t_seg": safe, "steps": steps if safe is None else safe + 5},
    }


def test_pairs_counts_and_sign_test():
    base = [_rec(j, 30 + j, 20, 40) for j in range(6)]
    # the other setting: sooner on 0-3, later on 4, unconverged on 5 (a loss), and one
    # formation the base never ran (not paired)
    other = [_rec(j, 30 + j, 20, t, {"ROUNDABOUT_KAPPA": 1.0}) for j, t in enumerate([30] * 4)]
    other += [
        _rec(4, 34, 20, 50, {"ROUNDABOUT_KAPPA": 1.0}),
        _rec(5, 35, 20, None, {"ROUNDABOUT_KAPPA": 1.0}),
        _rec(9, 60, 20, 30, {"ROUNDABOUT_KAPPA": 1.0}),
    ]
    (c,) = paired.compare(base + other)
    assert (c["sooner"], c["later"], c["tied"]) == (4, 2, 0)
    assert len(c["rows"]) == 6 and c["median_base"] == 2.0 and c["median_other"] == 1.5
    assert c["rows"][5]["other"] == (150 / 20, False)  # the cap, as a lower bound
    assert c["p"] == pytest.approx(22 / 32)  # P(|X − 3| >= 1), X ~ Bin(6, ½)
    assert "roundabout_kappa 1.0" in c["other"] and "step cap 150" in c["base"]
    # a minimum size keeps only the larger formations
    (c,) = paired.compare(base + other, min_robots=34)
    assert len(c["rows"]) == 2 and (c["sooner"], c["later"]) == (0, 2)


def test_records_made_under_different_defaults_are_two_settings():
    """Two files without overrides whose records carry different defaults in force (the
    second made after GIVE_WAY was added): two settings, named by what differs."""
    old = [_rec(j, 30 + j, 20, 40) for j in range(3)]
    new = [_rec(j, 30 + j, 20, 30) for j in range(3)]
    for r in old:
        r["key"]["settings"] = {"FOLLOWER_FAR": 4.0}
    for r in new:
        r["key"]["settings"] = {"FOLLOWER_FAR": 4.0, "GIVE_WAY": 2.0}
    (c,) = paired.compare(old + new)
    assert (c["sooner"], c["later"], c["tied"]) == (3, 0, 0)
    assert "give_way unset" in c["base"] and "give_way 2.0" in c["other"]
    assert "follower_far" not in c["base"]  # the same in both: not part of the name


def test_two_unconverged_runs_tie_and_one_setting_pairs_nothing(tmp_path, capsys):
    recs = [_rec(0, 30, 20, None), _rec(0, 30, 20, None, {"PASS_RIGHT": 0.0})]
    (c,) = paired.compare(recs)
    assert (c["sooner"], c["later"], c["tied"], c["p"]) == (0, 0, 1, 1.0)
    f = tmp_path / "one.jsonl"
    f.write_text(json.dumps(_rec(0, 30, 20, 40)) + "\n")
    assert paired.main([str(f)]) == 1
    assert "fewer than two settings" in capsys.readouterr().err


def test_records_of_avoidance_py_end_to_end(tmp_path, capsys):
    import avoidance

    rec = tmp_path / "runs.jsonl"
    base = ["--count", "2", "--max-robots", "6", "--steps", "40", "--schemes", "off,safe"]
    assert avoidance.main([*base, "--index", "0", "--records", str(rec)]) == 0
    assert avoidance.main([*base, "--index", "0", "--pass-right", "0", "--records", str(rec)]) == 0
    capsys.readouterr()
    assert paired.main([str(rec)]) == 0
    out = capsys.readouterr().out
    assert "other: pass_right 0.0" in out and "| reflect | 0 | 5 |" in out
    assert "1 formations: median" in out and "sign test p =" in out


@pytest.mark.parametrize(
    ("text", "message"),
    [("{oops\n", "is not a JSON line"), ("[1, 2]\n", "is not a record of")],
)
def test_bad_records_are_one_clear_error(tmp_path, capsys, text, message):
    f = tmp_path / "bad.jsonl"
    f.write_text(text)
    with pytest.raises(SystemExit) as exc:
        paired.main([str(f)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_missing_file_is_one_clear_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        paired.main([str(tmp_path / "nowhere.jsonl")])
    assert exc.value.code == 2 and "cannot read" in capsys.readouterr().err

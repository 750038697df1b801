"""``paper_figures/table_false_triggers.py`` (issue #14): false-trigger rates with intervals
and detection delays of the three AMS thresholds, in fast mode; and the goal of #14 — every
method that claims P ≤ γ meets it on held-out runs — on the full table's cached runs."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from paper_figures import table_false_triggers as tft
from segsets.ams import conformal_rank, empirical_threshold, windows

#: the runs of the full table (40 calibration runs seed 0, 120 held-out runs seed 1000, the
#: detection runs), saved by ``python -m paper_figures.table_false_triggers --save-data``
RUNS = Path(__file__).parent / "data" / "ams_false_trigger_runs.npz"


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("tft")
    paths = tft.main(d, fast=True)
    assert sorted(p.name for p in paths) == ["table_false_triggers.csv", "table_false_triggers.md"]
    return d


def test_clopper_pearson_closed_forms():
    """k = 0: [0, 1 − (α/2)^{1/n}]; k = n: [(α/2)^{1/n}, 1]; the interval holds k/n."""
    lo, hi = tft.clopper_pearson(0, 100)
    assert lo == 0.0 and hi == pytest.approx(1 - 0.025 ** (1 / 100), rel=1e-9)
    lo, hi = tft.clopper_pearson(100, 100)
    assert hi == 1.0 and lo == pytest.approx(0.025 ** (1 / 100), rel=1e-9)
    lo, hi = tft.clopper_pearson(7, 810)
    assert lo < 7 / 810 < hi


def test_every_cell_is_present_and_consistent(out):
    """3 γ × 2 triggers × 3 methods; each computed cell has 0 <= hits <= n, its interval
    around the rate, 'meets' exactly when the interval reaches γ, and Chernoff's α >= the
    exact α; every refused cell is an empirical one that says how many windows it needs."""
    rows = list(csv.DictReader((out / "table_false_triggers.csv").open()))
    assert len(rows) == 18
    assert {(r["gamma"], r["trigger"], r["method"]) for r in rows} == {
        (str(g), t, m)
        for g in tft.GAMMAS
        for t in tft.TRIGGERS
        for m in ("chernoff", "exact", "empirical")
    }
    by = {(r["gamma"], r["trigger"], r["method"]): r for r in rows}
    for r in rows:
        if r["refused"]:
            assert r["method"] == "empirical" and "calibration blocks" in r["refused"]
            assert "they support γ >=" in r["refused"] and r["claims"] == "False"
            continue
        k, n, g = int(r["hits"]), int(r["n"]), float(r["gamma"])
        assert 0 <= k <= n and math.isclose(float(r["rate"]), k / n)
        assert float(r["lo"]) <= k / n <= float(r["hi"])
        assert (r["meets"] == "True") == (float(r["lo"]) <= g)
        assert (r["goal_ok"] == "True") == (r["meets"] == "True" or r["claims"] == "False")
        if r["method"] == "exact":
            assert float(by[(r["gamma"], r["trigger"], "chernoff")]["alpha"]) > float(r["alpha"])
    md = (out / "table_false_triggers.md").read_text()
    assert "## Checks (computed)" in md and "exact detects at least as fast as Chernoff" in md


@pytest.fixture(scope="module")
def full():
    data = tft.load_data(RUNS)
    return data, tft.compute(False, data=data)


def test_every_method_that_claims_p_below_gamma_meets_it_on_held_out_runs(full):
    """The goal of issue #14 on the full table's runs: no cell claims P ≤ γ on the real
    deviations while its held-out interval lies above γ. Not vacuous: chernoff claims every
    cell and empirical claims at γ = 1e-2 for both triggers."""
    _, d = full
    assert tft.goal_failures(d["rows"]) == []
    claiming = {(r["method"], r["gamma"]) for r in d["rows"] if r["claims"]}
    assert {("chernoff", g) for g in tft.GAMMAS} <= claiming and ("empirical", 0.01) in claiming
    assert len(d["rows"]) == 18


def test_the_goal_check_fails_for_the_claims_it_replaced(full):
    """The same check on the same runs fails for what the methods used to claim: the
    split-conformal rank on overlapping windows (μ̂ from the even runs, scores from the odd)
    and the exact Gaussian quantile taken as P ≤ γ on the real deviations."""
    data, d = full
    W = tft.W
    Wh = np.concatenate([windows(x, W) for x in data["held"]], axis=0)
    fit = np.concatenate([windows(x, W) for x in data["cal"][0::2]], axis=0)
    sc_runs = np.concatenate([windows(x, W) for x in data["cal"][1::2]], axis=0)
    mu = fit.mean(axis=0)
    g = 0.01
    assert conformal_rank(sc_runs.shape[0], g) <= sc_runs.shape[0]
    scores = np.einsum("kij,kij->ki", sc_runs - mu, sc_runs - mu)
    alpha = [empirical_threshold(scores[:, i], g) for i in range(mu.shape[0])]
    old = tft.rate_row(g, "decentralised", "empirical", alpha, mu, Wh, claims=True)
    assert tft.goal_failures([old]) != []  # 1.20γ [1.08, 1.32]: above γ
    forced = [dict(r, claims=True, goal_ok=r["meets"]) for r in d["rows"] if r["method"] == "exact"]
    assert len(tft.goal_failures(forced)) == len(forced)  # exact's rate is 2-20 γ everywhere

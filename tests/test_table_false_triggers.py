"""``paper_figures/table_false_triggers.py`` (issue #14): false-trigger rates with intervals
and detection delays of the three AMS thresholds, in fast mode."""

from __future__ import annotations

import csv
import math

import pytest

from paper_figures import table_false_triggers as tft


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
            assert r["method"] == "empirical" and "conformal windows" in r["refused"]
            continue
        k, n, g = int(r["hits"]), int(r["n"]), float(r["gamma"])
        assert 0 <= k <= n and math.isclose(float(r["rate"]), k / n)
        assert float(r["lo"]) <= k / n <= float(r["hi"])
        assert (r["meets"] == "True") == (float(r["lo"]) <= g)
        if r["method"] == "exact":
            assert float(by[(r["gamma"], r["trigger"], "chernoff")]["alpha"]) > float(r["alpha"])
    md = (out / "table_false_triggers.md").read_text()
    assert "## Checks (computed)" in md and "exact detects at least as fast as Chernoff" in md

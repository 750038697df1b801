"""Two settings of a scheme on the same formations, paired: is the difference chance?

    python benchmarks/avoidance_paired.py FILE [FILE ...] [--scheme safe] [--min-robots N]

Reads the ``--records`` files of ``benchmarks/avoidance.py`` (one JSON line per formation,
each with the settings it ran under), groups the records by setting (the overrides, the
roundabout and the step cap; formations are matched by seed, layout, index and size), and
compares every setting with the first one found, formation by formation: t_seg / off of the
scheme under both, which one segregated sooner, and a two-sided sign test over the
formations where they differ (``scipy.stats.binomtest``). A run that did not converge is
shown at its lower bound, steps / off, with a ``+``, and loses to one that did (two that
did not are a tie).

Why paired: one formation's ratio moves by up to 0.9 when its starts move by 1 mm (README,
session 11), so medians over a dozen formations cannot tell most settings apart; the sign
test says how often a split like 7 of 15 arises by chance (p = 1 there). Produce the
records with, e.g.::

    python benchmarks/avoidance.py --index 90,95,100 --schemes off,safe --steps 150 \\
        --records runs.jsonl
    python benchmarks/avoidance.py --index 90,95,100 --schemes off,safe --steps 150 \\
        --kappa 1 --records runs.jsonl
    python benchmarks/avoidance_paired.py runs.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from avoidance import record_key  # benchmarks/ is on sys.path (the script's own directory)
from scipy.stats import binomtest


def _label(key: dict, varying: Sequence[str] = ()) -> str:
    """A setting's name from a record's key: its overrides, the defaults in force that differ
    between the records compared (``varying``; "unset": the record predates that setting),
    roundabout and step cap."""
    overrides = key.get("overrides", {})
    parts = [f"{k.lower()} {v}" for k, v in sorted(overrides.items())]
    settings = key.get("settings", {})
    parts += [f"{k.lower()} {settings.get(k, 'unset')}" for k in varying if k not in overrides]
    parts.append(f"roundabout {key.get('roundabout')}")
    parts.append(f"step cap {key.get('steps')}")
    return ", ".join(parts)


def _varying(records: list[dict]) -> list[str]:
    """The settings in force (``key["settings"]``, written since session 12) whose values
    differ between ``records``, or that some records lack: records made under different
    defaults are different settings even with the same overrides."""
    all_settings = [record_key(rec).get("settings", {}) for rec in records]
    names = sorted(set().union(*all_settings)) if all_settings else []
    return [n for n in names if len({repr(s.get(n)) for s in all_settings}) > 1]


def _ratio(rec: dict, scheme: str) -> tuple[float, bool] | None:
    """(t_seg / off, converged) of ``scheme`` in ``rec``; steps / off if it did not
    converge; None when off did not converge (no ratio)."""
    off = rec["off"].get("t_seg")
    run = rec[scheme]
    if not off:
        return None
    if run.get("t_seg"):
        return run["t_seg"] / off, True
    return run["steps"] / off, False


def compare(records: list[dict], scheme: str = "safe", min_robots: int = 0) -> list[dict]:
    """Every setting in ``records`` against the first: one dict per setting compared, with
    the paired rows, the two medians, the counts and the sign test's p-value."""
    settings: dict[str, dict] = {}
    varying = _varying(records)
    for rec in records:
        key = record_key(rec)
        if scheme not in rec or "off" not in rec or rec.get("n", 0) < min_robots:
            continue
        label = _label(key, varying)
        where = (key.get("seed"), key.get("layout"), rec["index"], rec["n"])
        settings.setdefault(label, {})[where] = rec
    labels = list(settings)
    out = []
    for other in labels[1:]:
        base, alt = settings[labels[0]], settings[other]
        rows, sooner, later, tied = [], 0, 0, 0
        for where in sorted(set(base) & set(alt), key=lambda w: (str(w[1]), w[2])):
            a, b = _ratio(base[where], scheme), _ratio(alt[where], scheme)
            if a is None or b is None:
                continue
            if not a[1] and not b[1]:
                tied += 1
            elif a[1] and b[1] and a[0] == b[0]:
                tied += 1
            elif (b[1] and not a[1]) or (a[1] and b[1] and b[0] < a[0]):
                sooner += 1
            else:
                later += 1
            rows.append({"where": where, "base": a, "other": b})
        differ = sooner + later
        out.append(
            {
                "base": labels[0],
                "other": other,
                "rows": rows,
                "median_base": float(np.median([r["base"][0] for r in rows])) if rows else None,
                "median_other": float(np.median([r["other"][0] for r in rows])) if rows else None,
                "sooner": sooner,
                "later": later,
                "tied": tied,
                "p": float(binomtest(sooner, differ, 0.5).pvalue) if differ else 1.0,
            }
        )
    return out


def _cell(v: tuple[float, bool]) -> str:
    return f"{v[0]:.2f}" + ("" if v[1] else "+")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("records", type=Path, nargs="+", help="--records files of avoidance.py")
    ap.add_argument("--scheme", choices=("safe", "paper"), default="safe")
    ap.add_argument("--min-robots", type=int, default=0, metavar="N")
    a = ap.parse_args(argv)
    records: list[dict] = []
    for path in a.records:
        try:
            text = path.read_text()
        except OSError as exc:
            ap.error(f"{path}: cannot read ({exc.strerror})")
        for line_no, line in enumerate(text.splitlines(), 1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                ap.error(f"{path}:{line_no} is not a JSON line")
            if not isinstance(rec, dict) or not isinstance(rec.get("index"), int):
                ap.error(f"{path}:{line_no} is not a record of benchmarks/avoidance.py")
            records.append(rec)
    result = compare(records, a.scheme, a.min_robots)
    if not result:
        print("fewer than two settings in these records: nothing to pair", file=sys.stderr)
        return 1
    for c in result:
        print(f"\nbase:  {c['base']}\nother: {c['other']}\n")
        print(f"| layout | formation | robots | {a.scheme} / off, base | other |")
        print("|---|---|---|---|---|")
        for r in c["rows"]:
            _seed, layout, j, n = r["where"]
            print(f"| {layout} | {j} | {n} | {_cell(r['base'])} | {_cell(r['other'])} |")
        if not c["rows"]:
            print("no formation in common")
            continue
        print(
            f"\n{len(c['rows'])} formations: median {c['median_base']:.2f} (base) against "
            f"{c['median_other']:.2f}; other sooner in {c['sooner']}, later in {c['later']}, "
            f"tied in {c['tied']}; two-sided sign test p = {c['p']:.3g}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

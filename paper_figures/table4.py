r"""Table IV: heuristic, Hoeffding, centralised and decentralised Chernoff AMS compared.

Setting: :mod:`paper_figures._ams` (scenario as printed, N = 41 = smallest feasible 40 + 1
for the noisy first measurement, σ = 0.05, the paper's Scenario 1/2 relocations, T = 60
steps, bounds γ = 0.01, w = 3 from one nominal data set). Every method runs on the **same**
relocations and the **same** noise draw. A "No AMS" row (always measured; the paper's
Scenario 1) is added for reference.

Metrics, as in the paper "for Robot 5" (robot id 5, a follower of leader 3)
------------------------------------------------------------------------------
Bound
    The threshold the method compares with: 3 on δ̄_5[k] (heuristic); robot 5's Hoeffding
    threshold ``μ̂_5 + (b_5 − a_5)√(ln(1/γ)/(2w))`` on the window mean; the centralised α
    on the stacked χ; robot 5's α_5 on χ_5.
N_T
    Number of steps ``k ∈ {1, …, T − 1}`` at which robot 5 was triggered (fed its
    measurement; the trigger is not consulted at k = 0). No AMS: every step, T − 1.
v_rms, a_rms
    :func:`segsets.metrics.rms_profile` of robot 5's applied velocity ``u_5``:
    ``v_rms = √(mean_k ‖u[k]‖²)`` over k = 0..T−1 and
    ``a_rms = √(mean_k ‖(u[k+1] − u[k])/h‖²)`` over the T − 1 differences.
D_t
    :func:`segsets.ams.detection_delay` of robot 5 from k = 8, the first relocation that
    changes its error (its own and its leader's): steps to its first trigger at or after
    k = 8; 0 = fed back in the very step (the relocation precedes that step's measurement);
    "never" when it is not triggered again. No AMS: 0 by construction.
N_c
    Collision-prone instances over the run, all robots: (state k = 0..T, pair) with
    distance < r_min − 10⁻⁶ (:func:`segsets.metrics.collision_instances`), and the same on
    the paths predicted at every step (:func:`~segsets.metrics.predicted_collision_instances`).
    With r = r_min = 0.4 a follower at its slot sits exactly r_min from its leader, so noise
    alone makes such pairs "collision-prone" for a while; the counts mean less than in the
    paper.

The qualitative claims of Sec. V-A/V-C are evaluated on ``S`` noise seeds (10; fast 2),
each claim as a strict ordering per seed, reported as "holds in k of S seeds" and on the
seed means — computed, never tuned. A last section repeats the comparison under the
**default** feed rule (capped, K = 5; Chernoff and exact thresholds), each run until every
robot settled, and counts the paper's smoothness ordering per seed. Output: ``table4.md``,
``table4.csv`` (seed 0, the paper's columns) and ``table4_seeds.csv`` (every seed, every
method, robots 1, 2, 5).
"""

from __future__ import annotations

import argparse
import csv
import io
import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np

from paper_figures import ROOT, fast_mode, reporter
from paper_figures._ams import METHODS, W, bounds, scenario2, setting, setting_note
from segsets.ams import HEURISTIC_THRESHOLD, detection_delay
from segsets.metrics import collision_instances, predicted_collision_instances, rms_profile
from segsets.sim import atomic_write

#: Table IV as printed: Bound, N_T, v_rms, a_rms, D_t, N_c.
PAPER = {
    "heuristic": (3.0, 2, 2.8753, 3.1159, 6, 3),
    "hoeffding": (2.1833, 2, 2.5186, 2.8046, 3, 2),
    "centralised": (2.7395, 2, 2.1715, 2.1184, 1, 2),
    "decentralised": (0.7834, 1, 1.2628, 1.4664, 1, 2),
}

ROBOT = 5
FIRST_EVENT = 8
FULL_SEEDS = tuple(range(10))
FAST_SEEDS = (0, 1)


def bound_of(method: str, fast: bool) -> float | None:
    s = setting()
    i = [rb.id for rb in s.formation.robots].index(ROBOT)
    b = bounds(fast)
    return {
        "off": None,
        "heuristic": HEURISTIC_THRESHOLD,
        "hoeffding": float(b.hoeffding[i]),
        "centralised": float(b.alpha_central),
        "decentralised": float(b.alpha[i]),
    }[method]


def row(method: str, fast: bool, seed: int) -> dict[str, Any]:
    """The metrics of one run (robot 5 for the per-robot ones; robots 1 and 2 for Fig. 3)."""
    res = scenario2(method, fast, seed)
    out: dict[str, Any] = {
        "method": method,
        "seed": seed,
        "steps": res.steps,
        "bound": bound_of(method, fast),
    }
    k_quiet = max(p.step for p in res.perturbations) + W
    for rid in (1, 2, ROBOT):
        i = res.index(rid)
        v, a = rms_profile(res.u[:, i], res.h)
        out[f"v_rms_{rid}"], out[f"a_rms_{rid}"] = v, a
        out[f"a_rms_quiet_{rid}"] = rms_profile(res.u[k_quiet:, i], res.h)[1]
        out[f"N_T_{rid}"] = int(res.trigger[1:, i].sum())
    i5 = res.index(ROBOT)
    out["N_T"] = out[f"N_T_{ROBOT}"]
    out["v_rms"], out["a_rms"] = out[f"v_rms_{ROBOT}"], out[f"a_rms_{ROBOT}"]
    out["D_t"] = detection_delay(res.trigger[:, i5], FIRST_EVENT)
    ev = sorted({p.step for p in res.perturbations})
    out["D_t_events"] = [detection_delay(res.trigger[:, i5], k) for k in ev]
    out["N_c"] = collision_instances(res.positions, res.r_min)
    out["N_c_predicted"] = predicted_collision_instances(res.predicted_positions, res.r_min)
    out["final_in_omega"] = int(res.in_omega(res.steps).sum())
    out["n_robots"] = res.n_robots
    out["triggers_all"] = int(res.trigger[1:].sum())
    return out


def _inf(x: int | None) -> float:
    return math.inf if x is None else float(x)


def claims(rows: list[dict[str, Any]], seeds: tuple[int, ...]) -> list[dict[str, Any]]:
    """Each qualitative claim of the paper as a strict ordering, per seed and on the means."""
    by = {(r["method"], r["seed"]): r for r in rows}

    def order(key: str, methods: tuple[str, ...], lower: bool = True) -> tuple[int, bool]:
        ok = 0
        for s in seeds:
            vals = [by[(m, s)][key] for m in methods]
            vals = [_inf(v) if key.startswith("D_t") else v for v in vals]
            ok += all(a < b for a, b in itertools.pairwise(vals))
        means = [
            float(
                np.mean(
                    [
                        _inf(by[(m, s)][key]) if key.startswith("D_t") else by[(m, s)][key]
                        for s in seeds
                    ]
                )
            )
            for m in methods
        ]
        return ok, all(a < b for a, b in itertools.pairwise(means))

    out = []
    smooth = ("decentralised", "centralised", "off")
    for rid in (1, 2, ROBOT):
        for key in ("a_rms", "v_rms"):
            k, mean_ok = order(f"{key}_{rid}", smooth)
            out.append(
                {
                    "claim": f"{key} of robot {rid}: decentralised < centralised < no AMS "
                    f"(Sec. V-A, Fig. 3)",
                    "holds_in": k,
                    "of": len(seeds),
                    "on_means": mean_ok,
                }
            )
    for rid in (1, 2, ROBOT):
        for m in ("decentralised", "centralised"):
            k, mean_ok = order(f"a_rms_{rid}", (m, "off"))
            out.append(
                {
                    "claim": f"a_rms of robot {rid}: {m} Chernoff < no AMS (weaker: AMS "
                    f"smooths at all)",
                    "holds_in": k,
                    "of": len(seeds),
                    "on_means": mean_ok,
                }
            )
        k, mean_ok = order(f"a_rms_quiet_{rid}", smooth)
        out.append(
            {
                "claim": f"diagnostic, not the paper's metric — a_rms of robot {rid} after "
                f"the last relocation's window (k >= 15): dec. < cen. < no AMS",
                "holds_in": k,
                "of": len(seeds),
                "on_means": mean_ok,
            }
        )
    for key in ("a_rms", "v_rms"):
        k, mean_ok = order(key, ("decentralised", "centralised", "hoeffding", "heuristic"))
        out.append(
            {
                "claim": f"{key} of robot 5: Dec. < Cen. Chernoff < Hoeffding < heuristic "
                f"(Table IV)",
                "holds_in": k,
                "of": len(seeds),
                "on_means": mean_ok,
            }
        )
    ok = sum(
        _inf(by[("decentralised", s)]["D_t"])
        < _inf(by[("hoeffding", s)]["D_t"])
        < _inf(by[("heuristic", s)]["D_t"])
        for s in seeds
    )
    okc = sum(
        _inf(by[("centralised", s)]["D_t"])
        < _inf(by[("hoeffding", s)]["D_t"])
        < _inf(by[("heuristic", s)]["D_t"])
        for s in seeds
    )
    ok_le = sum(
        max(_inf(by[("decentralised", s)]["D_t"]), _inf(by[("centralised", s)]["D_t"]))
        <= min(_inf(by[("hoeffding", s)]["D_t"]), _inf(by[("heuristic", s)]["D_t"]))
        for s in seeds
    )
    out.append(
        {
            "claim": "D_t of robot 5: Dec. Chernoff < Hoeffding < heuristic (strict)",
            "holds_in": ok,
            "of": len(seeds),
            "on_means": None,
        }
    )
    out.append(
        {
            "claim": "D_t of robot 5: Cen. Chernoff < Hoeffding < heuristic (strict)",
            "holds_in": okc,
            "of": len(seeds),
            "on_means": None,
        }
    )
    out.append(
        {
            "claim": "D_t of robot 5: both Chernoff <= Hoeffding and <= heuristic (never = ∞)",
            "holds_in": ok_le,
            "of": len(seeds),
            "on_means": None,
        }
    )
    ok = sum(by[("decentralised", s)]["N_T"] < by[("centralised", s)]["N_T"] for s in seeds)
    out.append(
        {
            "claim": "N_T of robot 5: decentralised < centralised (Table IV: 1 < 2)",
            "holds_in": ok,
            "of": len(seeds),
            "on_means": None,
        }
    )
    return out


def verdict(cl: list[dict[str, Any]]) -> str:
    """One paragraph: claims holding in >= 80 % of the seeds, in <= 20 %, and the rest."""
    held = [c["claim"] for c in cl if c["holds_in"] >= 0.8 * c["of"]]
    failed = [c["claim"] for c in cl if c["holds_in"] <= 0.2 * c["of"]]
    mixed = [c["claim"] for c in cl if c["claim"] not in held + failed]

    def lst(x: list[str]) -> str:
        return "; ".join(x) if x else "none"

    return (
        f"**Held** (in at least 80 % of the seeds): {lst(held)}. **Did not hold** (in at "
        f"most 20 %): {lst(failed)}. **Mixed**: {lst(mixed)}. The heuristic and Hoeffding "
        f"rows are the smoothest for the wrong reason: they rarely or never feed a "
        f"measurement back, so their robots keep the relocation offsets (see the last "
        f"column)."
    )


#: Seeds of the default-rule section (fewer than the paper's table: runs go until settled).
CAPPED_SEEDS = tuple(range(5))
CAPPED_FAST_SEEDS = (0,)


def capped_rows(fast: bool) -> dict[str, Any]:
    """Table IV's metrics under the **default** feed rule (capped, K = 5), every run until
    every robot settled; v_rms / a_rms over the first T steps (the paper table's T) so that
    every method covers the same steps."""
    from paper_figures._ams import CAPPED, FAST_CAPPED, FAST_STEPS, FULL_STEPS, scenario2_settled
    from segsets.metrics import evaluate

    seeds = CAPPED_FAST_SEEDS if fast else CAPPED_SEEDS
    methods = FAST_CAPPED if fast else tuple(CAPPED)
    T = FAST_STEPS if fast else FULL_STEPS
    rows = []
    for seed in seeds:
        for m in methods:
            res = scenario2_settled(m, fast, seed)
            met = evaluate(res)
            r: dict[str, Any] = {
                "method": m,
                "seed": seed,
                "steps": res.steps,
                "converged": bool(met.all_converged),
                "in_omega": int(res.in_omega(res.steps).sum()),
            }
            for rid in (1, 2, ROBOT):
                i = res.index(rid)
                r[f"v_rms_{rid}"], r[f"a_rms_{rid}"] = rms_profile(res.u[:T, i], res.h)
                r[f"N_T_{rid}"] = int(res.trigger[1:T, i].sum())
            r["D_t"] = detection_delay(res.trigger[:, res.index(ROBOT)], FIRST_EVENT)
            rows.append(r)
    by = {(r["method"], r["seed"]): r for r in rows}
    orderings = []
    for dec, cen in (
        ("decentralised", "centralised"),
        ("decentralised_exact", "centralised_exact"),
    ):
        if dec not in methods:
            continue
        for rid in (1, 2, ROBOT):
            ok = sum(
                by[(dec, s)][f"a_rms_{rid}"]
                < by[(cen, s)][f"a_rms_{rid}"]
                < by[("off", s)][f"a_rms_{rid}"]
                for s in seeds
            )
            orderings.append(
                {
                    "claim": f"a_rms of robot {rid}: {CAPPED[dec][1]} < {CAPPED[cen][1]} < no AMS",
                    "holds_in": ok,
                    "of": len(seeds),
                }
            )
    return {
        "rows": rows,
        "seeds": seeds,
        "methods": methods,
        "T": T,
        "orderings": orderings,
        "labels": {m: CAPPED[m][1] for m in methods},
    }


def compute(fast: bool) -> dict[str, Any]:
    seeds = FAST_SEEDS if fast else FULL_SEEDS
    rows = []
    with reporter(total=len(seeds) * len(METHODS), desc="table4", unit="run") as bar:
        for s in seeds:
            for m in METHODS:
                rows.append(row(m, fast, s))
                bar.update(1, seed=s)
    b = bounds(fast)
    return {
        "rows": rows,
        "seeds": seeds,
        "claims": claims(rows, seeds),
        "alpha": b.alpha.tolist(),
        "alpha_central": b.alpha_central,
        "capped": capped_rows(fast),
    }


def capped_markdown(c: dict[str, Any]) -> list[str]:
    """The default-rule section of table4.md."""
    out = [
        "",
        "## With the default feed rule (capped, K = 5) — every run until settled",
        "",
        f"Same scenario, relocations and bounds; the triggers feed the measurement when "
        f"the statistic fires **or** after 5 predictions in a row "
        f"(`verification/test_ams_convergence_rule.py`). Each run goes until every robot "
        f"settled in Ω_e; v_rms, a_rms and N_T of robot 5 over the first T = {c['T']} "
        f"steps (as above; over the whole run when it settled earlier). Mean over "
        f"{len(c['seeds'])} noise seed(s) {list(c['seeds'])}.",
        "",
        "| method | every robot converged | steps to settle (mean) | N_T | v_rms | a_rms | D_t |",
        "|---|---|---|---|---|---|---|",
    ]
    for m in c["methods"]:
        rs = [r for r in c["rows"] if r["method"] == m]
        conv = sum(r["converged"] for r in rs)
        dts = [r["D_t"] for r in rs]
        dt = (
            "never"
            if all(d is None for d in dts)
            else f"{np.mean([d for d in dts if d is not None]):.1f}"
        )
        out.append(
            f"| {c['labels'][m]} | {conv} of {len(rs)} | "
            f"{np.mean([r['steps'] for r in rs]):.1f} | "
            f"{np.mean([r[f'N_T_{ROBOT}'] for r in rs]):.1f} | "
            f"{np.mean([r[f'v_rms_{ROBOT}'] for r in rs]):.4f} | "
            f"{np.mean([r[f'a_rms_{ROBOT}'] for r in rs]):.4f} | {dt} |"
        )
    out += [
        "",
        "The paper's smoothness ordering (decentralised < centralised < no AMS) under "
        "the default rule:",
        "",
        "| claim | holds in |",
        "|---|---|",
    ]
    for o in c["orderings"]:
        out.append(f"| {o['claim']} | {o['holds_in']} of {o['of']} seeds |")
    return out


def _f(v: Any, nd: int = 4) -> str:
    if v is None:
        return "never"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def _p(v: Any) -> str:
    return "—" if v is None else (f"{v:g}" if isinstance(v, float) else str(v))


HEAD = ("Bound", "N_T", "v_rms", "a_rms", "D_t", "N_c")


def markdown(data: dict[str, Any], fast: bool) -> str:
    rows0 = [r for r in data["rows"] if r["seed"] == 0]
    seeds = data["seeds"]
    out = [
        "# Table IV: performance of the AMS triggers on identical relocations (robot 5)",
        "",
        setting_note(fast),
        "",
        "Each cell: **ours** / paper. Noise seed 0. Definitions below the table.",
        "",
        "| Method | " + " | ".join(HEAD) + " | N_c predicted | robots in Ω_e at T |",
        "|---|" + "---|" * (len(HEAD) + 2),
    ]
    for r in rows0:
        pap = PAPER.get(r["method"], (None,) * 6)
        ours = (r["bound"], r["N_T"], r["v_rms"], r["a_rms"], r["D_t"], r["N_c"])
        cells = [
            f"**{_f(o) if o is not None or k != 0 else '—'}** / {_p(p)}"
            for k, (o, p) in enumerate(zip(ours, pap))
        ]
        cells[0] = f"**{'—' if r['bound'] is None else _f(r['bound'])}** / {_p(pap[0])}"
        out.append(
            f"| {METHODS[r['method']]} | "
            + " | ".join(cells)
            + f" | {r['N_c_predicted']} | {r['final_in_omega']}/{r['n_robots']} |"
        )
    out += [
        "",
        f"Mean over {len(seeds)} noise seed(s) {list(seeds)} (same relocations):",
        "",
        "| Method | N_T | v_rms | a_rms | D_t (never = ∞) | N_c | robots in Ω_e at T |",
        "|---|---|---|---|---|---|---|",
    ]
    for m in METHODS:
        rs = [r for r in data["rows"] if r["method"] == m]
        dts = [_inf(r["D_t"]) for r in rs]
        dt = (
            "∞"
            if any(math.isinf(x) for x in dts) and all(math.isinf(x) for x in dts)
            else f"{np.mean([x for x in dts if math.isfinite(x)]):.2f}"
            + (
                f" ({sum(math.isinf(x) for x in dts)} never)"
                if any(math.isinf(x) for x in dts)
                else ""
            )
        )
        out.append(
            f"| {METHODS[m]} | {np.mean([r['N_T'] for r in rs]):.1f} | "
            f"{np.mean([r['v_rms'] for r in rs]):.4f} | "
            f"{np.mean([r['a_rms'] for r in rs]):.4f} | {dt} | "
            f"{np.mean([r['N_c'] for r in rs]):.1f} | "
            f"{np.mean([r['final_in_omega'] for r in rs]):.1f}/{rs[0]['n_robots']} |"
        )
    out += [
        "",
        "## The paper's qualitative claims, computed",
        "",
        verdict(data["claims"]),
        "",
        "| claim | holds in | on the seed means |",
        "|---|---|---|",
    ]
    for c in data["claims"]:
        mean = "—" if c["on_means"] is None else ("yes" if c["on_means"] else "no")
        out.append(f"| {c['claim']} | {c['holds_in']} of {c['of']} seeds | {mean} |")
    out += capped_markdown(data["capped"])
    out += [
        "",
        "## Definitions",
        "",
        "- **Bound**: the threshold each method compares with — 3 on δ̄_5 (heuristic), "
        "robot 5's Hoeffding threshold on its window mean, the centralised α on the "
        "stacked χ, robot 5's α_5 on χ_5 (γ = 0.01, w = 3).",
        "- **N_T**: steps k = 1..T−1 at which robot 5 was fed its measurement (no AMS: "
        "every step).",
        "- **v_rms, a_rms**: √mean‖u_5[k]‖² over k = 0..T−1 and √mean‖(u_5[k+1] − "
        "u_5[k])/h‖² over the T − 1 differences (applied velocity input).",
        f"- **D_t**: steps from k = {FIRST_EVENT} (the first relocation changing robot 5's "
        "error) to robot 5's first trigger at or after it; 0 = fed back in that very step "
        "(our relocation precedes the step's measurement — the paper's smallest value, 1, "
        "may count that step); never = not triggered again.",
        "- **N_c**: (state, pair) closer than r_min − 10⁻⁶ over states 0..T, all robots "
        "(actual positions); *N_c predicted*: (step, pair) whose predicted paths come "
        "that close. With r = r_min = 0.4 a follower at its slot sits exactly r_min from "
        "its leader, so noise alone makes such pairs count.",
        "- **robots in Ω_e at T**: true errors inside Ω_e at the last state. A robot that "
        "is not triggered after a relocation keeps the offset: it believes it converged "
        "while its true error stays out of Ω_e (why the heuristic and Hoeffding rows "
        "look smooth).",
        "",
        "Paper values: Table IV of the letter (not reproducible exactly: its data set, "
        "noise level and run length are not given).",
    ]
    return "\n".join(out) + "\n"


def write(data: dict[str, Any], out: Path, fast: bool) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    md = markdown(data, fast).encode("utf-8")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["method", "column", "ours", "paper"])
    for r in data["rows"]:
        if r["seed"] != 0:
            continue
        pap = PAPER.get(r["method"], (None,) * 6)
        ours = (r["bound"], r["N_T"], r["v_rms"], r["a_rms"], r["D_t"], r["N_c"])
        for h, o, p in zip(HEAD, ours, pap):
            w.writerow(
                [
                    r["method"],
                    h,
                    "" if o is None else (f"{o:.6g}" if isinstance(o, float) else o),
                    "" if p is None else p,
                ]
            )
    main_csv = buf.getvalue().encode("utf-8")
    buf = io.StringIO()
    keys = [k for k in data["rows"][0] if k != "D_t_events"] + ["D_t_events"]
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(keys)
    for r in data["rows"]:
        w.writerow(
            [
                ""
                if r[k] is None
                else (
                    f"{r[k]:.6g}"
                    if isinstance(r[k], float)
                    else (";".join(_f(x) for x in r[k]) if isinstance(r[k], list) else r[k])
                )
                for k in keys
            ]
        )
    seeds_csv = buf.getvalue().encode("utf-8")
    return [
        atomic_write(out / "table4.md", lambda fh: fh.write(md)),
        atomic_write(out / "table4.csv", lambda fh: fh.write(main_csv)),
        atomic_write(out / "table4_seeds.csv", lambda fh: fh.write(seeds_csv)),
    ]


def main(out: Path, *, fast: bool = False) -> list[Path]:
    return write(compute(fast), Path(out), fast)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="Table IV (AMS comparison)")
    ap.add_argument("--out", type=Path, default=ROOT / "paper_figures" / "out")
    ap.add_argument("--fast", action="store_true")
    a = ap.parse_args()
    for f in main(a.out, fast=fast_mode(a.fast)):
        print(f)

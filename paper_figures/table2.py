"""Table II (simulation rows): convergence steps, the paper's numbers, ours, and why they differ.

Rows reproduced (Sec. V-A): "No Obst., No Prtb." (collision avoidance off, no relocations)
and "Obst., Prtb., No AMS" (avoidance on, the paper's Scenario 1 relocations
:data:`segsets.sim.PAPER_PERTURBATION`), each for the starts as printed
(``scenarios/paper_simulation.toml``, initial *errors*) and read as initial positions
(``scenarios/paper_simulation_positions.toml``). The "Obst., Prtb." row is also run with
obstacles (``scenarios/paper_simulation_obstacles.toml``: positions reading, obstacles
*chosen by us* across the robots' paths, since the letter prints none), under the paper's
avoidance scheme and under the safe one. Horizon: the smallest that makes every
start feasible (:func:`segsets.sim.auto_horizon`); the printed N = 10 is infeasible for
every robot in both readings.

Columns, per robot type (maximum over the robots of that type, Table II's convention):

* ``paper``: the numbers of the extracted text. Each extracted row holds only three
  numbers for four columns — "27 28 29" and "30 31 33" — read here as Leaders Θ_1,
  Leaders Ω_e, Followers Θ_1; **Followers Ω_e is missing from the extraction** (in every
  row, the experiment rows included).
* ``ours``: the first step from which the error stays in the set
  (:func:`segsets.metrics.convergence_step`).
* ``min_steps``: the fewest steps in which *any* admissible controller (‖u_e‖∞ <= u_max)
  can bring the robot's error into the set from its start (:func:`segsets.sets.min_steps`
  to Ω_e, and to Θ_1(Ω_e, Φ) for the Θ_1 columns). For the relocation row the bound also
  accounts for the relocations (exact for A = I: the error at step τ is
  ``e[0] + Σ_{k_p <= τ} Δe_p + h Σ u_e``, so τ is possible only if
  ``e[0] + Σ_{k_p <= τ} Δe_p ∈ Θ_τ``; E's constraints, inactive here, are ignored, which
  keeps it a lower bound).
* ``why``: computed, never tuned: ``paper < min_steps`` means the printed number is
  unreachable under the printed constraints.

Output: ``table2.md`` and ``table2.csv``.
"""

from __future__ import annotations

import argparse
import csv
import io
from pathlib import Path
from typing import Any

import numpy as np

from paper_figures import ROOT, fast_mode, paper_run, reporter
from segsets.avoidance import certify_safety
from segsets.errors import SegsetsError
from segsets.metrics import evaluate
from segsets.sets import min_steps
from segsets.sim import atomic_write

#: The extracted text of Table II, simulation rows: (Leaders Θ_1, Leaders Ω_e,
#: Followers Θ_1, Followers Ω_e); None = missing from the extraction.
PAPER = {
    "nominal": ("No Obst., No Prtb.", (27, 28, 29, None)),
    "scenario1": ("Obst., Prtb., No AMS", (30, 31, 33, None)),
}
EXTRACTED_TEXT = {"nominal": "27 28 29", "scenario1": "30 31 33"}

COLUMNS = (("leader", "theta1"), ("leader", "omega"), ("follower", "theta1"), ("follower", "omega"))
LABELS = ("Leaders Θ_1", "Leaders Ω_e", "Followers Θ_1", "Followers Ω_e")


def _deltas(fm: Any, res: Any) -> dict[int, list[tuple[int, np.ndarray]]]:
    """Per robot id: the changes of its error by the relocations, (step, Δe)."""
    out: dict[int, list[tuple[int, np.ndarray]]] = {rb.id: [] for rb in fm.robots}
    for p in res.perturbations:
        d = np.asarray(p.displacement)
        rb = fm.robot(p.robot)
        out[p.robot].append((p.step, -d))  # e = x_d − x: own jump
        if rb.role == "leader":
            for f in fm.robots:
                if f.role == "follower" and f.leader == rb.id:
                    out[f.id].append((p.step, d))  # x_d of a follower is its leader
    return out


def lower_bound(
    system: Any, target: Any, e0: np.ndarray, deltas: list[tuple[int, np.ndarray]], K: int = 2000
) -> int:
    """The fewest steps to ``target`` from ``e0`` with the error jumps ``deltas`` (A = I)."""
    if not deltas:
        return int(min_steps(system, target, e0, K=K).steps)
    if not np.array_equal(system.A, np.eye(system.n)):
        raise ValueError("the relocation-aware bound is implemented for A = I only")
    for tau in range(K + 1):
        e = e0 + sum((d for k, d in deltas if k <= tau), np.zeros_like(e0))
        try:
            if min_steps(system, target, e, K=tau if tau > 0 else 1).steps <= tau:
                return tau
        except SegsetsError:  # not reachable within tau steps
            continue
    raise ValueError(f"not reachable within {K} steps")


def compute(fast: bool) -> list[dict[str, Any]]:
    """One record per (reading, row) with the paper's, our and the bound's numbers."""
    rows = []
    cases = [
        (reading, row) for reading in ("errors", "positions") for row in ("nominal", "scenario1")
    ]
    # the chosen obstacles (paper_simulation_obstacles.toml), paper scheme and safe scheme
    cases += [("obstacles", "scenario1"), ("obstacles, safe", "scenario1")]
    with reporter(total=len(cases), desc="table2", unit="run") as bar:
        runs = {}
        for case in cases:
            runs[case] = paper_run(*case, fast)
            bar.update(1)
    for reading, row in cases:
        fm, ah, sets, res = runs[(reading, row)]
        m = evaluate(res)
        dl = _deltas(fm, res)
        ours = (m.leaders_theta1, m.leaders_omega, m.followers_theta1, m.followers_omega)
        bound = []
        for role, which in COLUMNS:
            vals = []
            for rb in fm.robots:
                if rb.role != role:
                    continue
                ds = sets[rb.id]
                tgt = ds.theta1 if which == "theta1" else ds.Omega
                vals.append(lower_bound(fm.system, tgt, rb.e0, dl[rb.id]))
            bound.append(max(vals))
        label, paper = PAPER[row]
        why = [_why(p, o, b, fm) for p, o, b in zip(paper, ours, bound)]
        rows.append(
            {
                "reading": reading,
                "scenario": fm.source,
                "row": label,
                "horizon": ah.horizon,
                "file_horizon": fm.horizon,
                "steps": res.steps,
                "extracted_text": EXTRACTED_TEXT[row],
                "paper": paper,
                "ours": ours,
                "min_steps": tuple(bound),
                "why": why,
                "n_c_actual": m.n_c_actual,
                "min_distance": m.min_distance.distance,
                "fallback_steps": res.n_fallbacks,
                "converged": m.all_converged,
                "avoidance": res.avoidance if res.collision else "off",
                "safety_certified": certify_safety(
                    res.positions, res.ids, fm.r_min, res.obstacles
                ).certified,
            }
        )
    return rows


def _why(paper: int | None, ours: int | None, bound: int, fm: Any) -> str:
    cons = f"‖u_e‖∞ <= {fm.u_max:g}, h = {fm.h:g}"
    if paper is None:
        return (
            f"paper: missing from the extracted text; ours {ours} >= min_steps {bound}"
            if ours is not None
            else "paper: missing; ours: not converged in the run"
        )
    if ours == paper:
        return ""
    if paper < bound:
        return f"min_steps = {bound} > {paper}: unreachable with {cons}"
    if ours is None:
        return f"ours did not converge within the run (min_steps = {bound} <= paper {paper})"
    return (
        f"not explained by the bound: min_steps = {bound} <= paper {paper}; ours {ours} "
        f"({'slower' if ours > paper else 'faster'}) with the printed Q, R and our "
        f"unprinted choices (ρ = {fm.rho:g}, set cost, N = auto)"
    )


def _cell(v: Any) -> str:
    return "—" if v is None else str(v)


def markdown(rows: list[dict[str, Any]], fast: bool) -> str:
    out = [
        "# Table II (simulation rows): convergence time steps",
        "",
        "First step from which the error stays in the set; maximum over the robots of each "
        "type. `paper` = the extracted text (each row shows only three numbers, "
        '"27 28 29" and "30 31 33", read as the first three columns; the fourth column, '
        "Followers Ω_e, is missing from the extraction). `min_steps` = fewest steps any "
        "admissible controller needs (relocations included for the Obst./Prtb. row). "
        "Horizon: the smallest feasible one (the printed N = 10 is infeasible).",
        "",
    ]
    if fast:
        out += [
            "*fast mode (SEGSETS_FAST): runs capped at "
            f"{__import__('paper_figures').FAST_MAX_STEPS} steps*",
            "",
        ]
    head = ["starts read as", "row", "N", "column", "paper", "ours", "min_steps", "why"]
    out.append("| " + " | ".join(head) + " |")
    out.append("|" + "|".join("---" for _ in head) + "|")
    for r in rows:
        for j, lab in enumerate(LABELS):
            out.append(
                "| "
                + " | ".join(
                    [
                        r["reading"] if j == 0 else "",
                        r["row"] if j == 0 else "",
                        f"{r['horizon']} (file {r['file_horizon']})" if j == 0 else "",
                        lab,
                        _cell(r["paper"][j]),
                        _cell(r["ours"][j]),
                        _cell(r["min_steps"][j]),
                        r["why"][j],
                    ]
                )
                + " |"
            )
    out += ["", "Run details:", ""]
    for r in rows:
        out.append(
            f"- {r['reading']} / {r['row']}: {r['steps']} steps, N = {r['horizon']}, "
            f"avoidance '{r['avoidance']}', min distance {r['min_distance']:.3f} "
            f"(r_min = 0.4), safety certified (exact): {r['safety_certified']}, "
            f"N_c actual {r['n_c_actual']}, MPC without solution at "
            f"{r['fallback_steps']} (step, robot), all converged: {r['converged']}"
        )
    out += [
        "",
        "The obstacles of the `obstacles` rows are chosen by us (the letter prints "
        "none): see `scenarios/paper_simulation_obstacles.toml`. Their min_steps ignore "
        "the obstacles, so they stay lower bounds.",
    ]
    return "\n".join(out) + "\n"


def write(rows: list[dict[str, Any]], out: Path, fast: bool) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    md = markdown(rows, fast).encode("utf-8")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(
        [
            "reading",
            "row",
            "horizon",
            "file_horizon",
            "column",
            "extracted_text",
            "paper",
            "ours",
            "min_steps",
            "why",
        ]
    )
    for r in rows:
        for j, lab in enumerate(LABELS):
            w.writerow(
                [
                    r["reading"],
                    r["row"],
                    r["horizon"],
                    r["file_horizon"],
                    lab,
                    r["extracted_text"],
                    _cell(r["paper"][j]),
                    _cell(r["ours"][j]),
                    r["min_steps"][j],
                    r["why"][j],
                ]
            )
    data = buf.getvalue().encode("utf-8")
    return [
        atomic_write(out / "table2.md", lambda fh: fh.write(md)),
        atomic_write(out / "table2.csv", lambda fh: fh.write(data)),
    ]


def main(out: Path, *, fast: bool = False) -> list[Path]:
    return write(compute(fast), Path(out), fast)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="Table II (simulation rows)")
    ap.add_argument("--out", type=Path, default=ROOT / "paper_figures" / "out")
    ap.add_argument("--fast", action="store_true")
    a = ap.parse_args()
    for f in main(a.out, fast=fast_mode(a.fast)):
        print(f)

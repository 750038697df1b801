r"""Table III: the centralised Chernoff bound α for γ ∈ {1e-4, 1e-3, 1e-2} and w ∈ {3, 6}.

Ours: :func:`segsets.ams.chernoff_threshold` of the stacked (5 robots × w) window
covariance of one nominal data set (:mod:`paper_figures._ams`: noise σ = 0.05, horizon
41, seed 0), for every (γ, w), beside the paper's values.

What can and cannot be compared
-------------------------------
* **Scale.** For the paper's model the nominal deviations are norms of measurement-noise
  differences (verification/test_ams_false_trigger_rate.py (a1)), so Σ ∝ σ² and α ∝ σ²
  exactly (α is 1-homogeneous in Σ). The paper prints no noise level, so absolute values
  cannot match; the table gives the σ* at which our α(γ = 0.01, w = 3) would equal the
  paper's 2.7395 (``σ* = σ·√(α_paper/α_ours)``).
* **Shape** (σ-free): the ratios ``α(γ)/α(0.01)`` and ``α(w = 6)/α(w = 3)``, and the
  printed claims "lower γ ⇒ higher α" and "higher w ⇒ higher α".
* **Concavity in L = ln(1/γ)** (a theorem): ``α(L) = min_ζ (L + g(ζ))/ζ`` with
  ``g(ζ) = −½ Σ ln(1 − 2ζλ_i)`` is a pointwise minimum of functions affine in L, hence
  concave: on the grid L = ln 1e2, ln 1e3, ln 1e4 (step ln 10) the second difference
  ``α(1e-4) − 2α(1e-3) + α(1e-2)`` is ≤ 0 for *any* Σ. The paper's w = 3 column has
  +0.1306 > 0, so it cannot come from this minimisation for one Σ; its w = 6 column
  (−0.0528) can.

Also: the decentralised α_i (γ = 0.01, w = 3) beside the paper's α_1…α_5.
Output: ``table3.md``, ``table3.csv``.
"""

from __future__ import annotations

import argparse
import csv
import io
import itertools
import math
from pathlib import Path
from typing import Any

from paper_figures import ROOT, fast_mode
from paper_figures._ams import bounds, calibration_data, setting, setting_note
from segsets.sim import atomic_write

GAMMAS = (1e-4, 1e-3, 1e-2)
WINDOWS = (3, 6)

#: Table III as printed: (γ, w) -> α (centralised).
PAPER = {
    (1e-4, 3): 3.6531,
    (1e-3, 3): 3.1310,
    (1e-2, 3): 2.7395,
    (1e-4, 6): 5.5787,
    (1e-3, 6): 4.8639,
    (1e-2, 6): 4.0963,
}

#: Sec. V-A: decentralised bounds α_1 … α_5 (γ = 0.01, w = 3).
PAPER_DEC = (1.1405, 1.2277, 1.3173, 1.4932, 0.7834)


def second_difference(col: dict[float, float]) -> float:
    """``α(1e-4) − 2α(1e-3) + α(1e-2)`` (even grid in L = ln(1/γ), step ln 10)."""
    return col[1e-4] - 2.0 * col[1e-3] + col[1e-2]


def compute(fast: bool) -> dict[str, Any]:
    data = calibration_data(fast)
    ours = {(g, w): float(data.bounds(g, w).alpha_central) for g in GAMMAS for w in WINDOWS}
    sd_ours = {w: second_difference({g: ours[(g, w)] for g in GAMMAS}) for w in WINDOWS}
    sd_paper = {w: second_difference({g: PAPER[(g, w)] for g in GAMMAS}) for w in WINDOWS}
    ratio_g = {
        (g, w): (ours[(g, w)] / ours[(1e-2, w)], PAPER[(g, w)] / PAPER[(1e-2, w)])
        for g in GAMMAS
        for w in WINDOWS
    }
    ratio_w = {g: (ours[(g, 6)] / ours[(g, 3)], PAPER[(g, 6)] / PAPER[(g, 3)]) for g in GAMMAS}
    mono_g = {
        w: (
            all(ours[(a, w)] > ours[(b, w)] for a, b in itertools.pairwise(GAMMAS)),
            all(PAPER[(a, w)] > PAPER[(b, w)] for a, b in itertools.pairwise(GAMMAS)),
        )
        for w in WINDOWS
    }
    mono_w = (
        all(ours[(g, 6)] > ours[(g, 3)] for g in GAMMAS),
        all(PAPER[(g, 6)] > PAPER[(g, 3)] for g in GAMMAS),
    )
    s = setting()
    sigma_star = s.noise * math.sqrt(PAPER[(1e-2, 3)] / ours[(1e-2, 3)])
    b = bounds(fast)
    return {
        "ours": ours,
        "sd_ours": sd_ours,
        "sd_paper": sd_paper,
        "ratio_g": ratio_g,
        "ratio_w": ratio_w,
        "mono_g": mono_g,
        "mono_w": mono_w,
        "sigma_star": sigma_star,
        "noise": s.noise,
        "dec": [float(a) for a in b.alpha],
        "ids": [rb.id for rb in s.formation.robots],
        "roles": [rb.role for rb in s.formation.robots],
        "n_windows": b.n_windows,
        "n_runs": b.n_runs,
    }


def _yn(x: bool) -> str:
    return "yes" if x else "**no**"


def markdown(d: dict[str, Any], fast: bool) -> str:
    o, P = d["ours"], PAPER
    out = [
        "# Table III: variation of the centralised Chernoff bound α with γ and w",
        "",
        setting_note(fast) + f" Data set: {d['n_runs']} runs, {d['n_windows']} windows "
        "per robot (w = 3).",
        "",
        "| γ | α ours (w = 3) | α paper (w = 3) | α ours (w = 6) | α paper (w = 6) | "
        "α(γ)/α(0.01) ours / paper, w = 3 | ours / paper, w = 6 | α(w=6)/α(w=3) ours / "
        "paper |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for g in GAMMAS:
        r3, r6, rw = d["ratio_g"][(g, 3)], d["ratio_g"][(g, 6)], d["ratio_w"][g]
        out.append(
            f"| {g:g} | {o[(g, 3)]:.4f} | {P[(g, 3)]:.4f} | {o[(g, 6)]:.4f} | "
            f"{P[(g, 6)]:.4f} | {r3[0]:.3f} / {r3[1]:.3f} | {r6[0]:.3f} / {r6[1]:.3f} | "
            f"{rw[0]:.3f} / {rw[1]:.3f} |"
        )
    out += ["", "## Checks (computed)", "", "| property | ours | paper |", "|---|---|---|"]
    for w in WINDOWS:
        out.append(
            f"| w = {w}: lower γ ⇒ higher α | {_yn(d['mono_g'][w][0])} | {_yn(d['mono_g'][w][1])} |"
        )
    out.append(f"| higher w ⇒ higher α (every γ) | {_yn(d['mono_w'][0])} | {_yn(d['mono_w'][1])} |")
    for w in WINDOWS:
        so, sp = d["sd_ours"][w], d["sd_paper"][w]
        out.append(
            f"| w = {w}: concave in ln(1/γ), second difference α(1e-4) − 2α(1e-3) + "
            f"α(1e-2) ≤ 0 | {so:+.4f} ({_yn(so <= 0)}) | {sp:+.4f} ({_yn(sp <= 0)}) |"
        )
    out += [
        "",
        "Any α of this Chernoff minimisation is concave in L = ln(1/γ): α(L) = min_ζ "
        "(L + g(ζ))/ζ, g(ζ) = −½ Σ ln(1 − 2ζλ_i), is a pointwise minimum of functions "
        "affine in L. So its second difference on an even L-grid is ≤ 0 for every Σ. "
        f"The paper's w = 3 column has second difference {d['sd_paper'][3]:+.4f} > 0: it "
        "cannot come from this minimisation for one covariance (a transcription error, "
        "or each γ computed on different data). Its w = 6 column is concave.",
        "",
        f"Scale: α ∝ σ² here (deviations are norms of noise differences), so absolute "
        f"values depend on the unprinted noise level. Ours at σ = {d['noise']:g}; our "
        f"α(γ = 0.01, w = 3) would equal the paper's 2.7395 at σ* ≈ "
        f"{d['sigma_star']:.3f}. The ratio columns do not depend on σ.",
        "",
        "## Decentralised bounds (γ = 0.01, w = 3)",
        "",
        "| robot | role | α_i ours | α_i paper | α_i / α_central ours | paper |",
        "|---|---|---|---|---|---|",
    ]
    ac = o[(1e-2, 3)]
    for i, rid in enumerate(d["ids"]):
        out.append(
            f"| {rid} | {d['roles'][i]} | {d['dec'][i]:.4f} | {PAPER_DEC[i]:.4f} | "
            f"{d['dec'][i] / ac:.3f} | {PAPER_DEC[i] / P[(1e-2, 3)]:.3f} |"
        )
    out += [
        "",
        "Ours: a follower's measured error carries its own and its leader's noise "
        "(variance 2σ² per axis against σ² for a leader), so its α_i is about twice a "
        "leader's. The paper's α_i show no such pattern (its smallest, α_5, belongs to a "
        "follower), so its noise model differs from ours in a way the text does not "
        "say.",
    ]
    return "\n".join(out) + "\n"


def write(d: dict[str, Any], out: Path, fast: bool) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    md = markdown(d, fast).encode("utf-8")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(
        [
            "gamma",
            "w",
            "alpha_ours",
            "alpha_paper",
            "ratio_to_gamma_0.01_ours",
            "ratio_to_gamma_0.01_paper",
            "second_difference_ours",
            "second_difference_paper",
        ]
    )
    for win in WINDOWS:
        for g in GAMMAS:
            r = d["ratio_g"][(g, win)]
            w.writerow(
                [
                    f"{g:g}",
                    win,
                    f"{d['ours'][(g, win)]:.6g}",
                    PAPER[(g, win)],
                    f"{r[0]:.6g}",
                    f"{r[1]:.6g}",
                    f"{d['sd_ours'][win]:.6g}",
                    f"{d['sd_paper'][win]:.6g}",
                ]
            )
    data = buf.getvalue().encode("utf-8")
    return [
        atomic_write(out / "table3.md", lambda fh: fh.write(md)),
        atomic_write(out / "table3.csv", lambda fh: fh.write(data)),
    ]


def main(out: Path, *, fast: bool = False) -> list[Path]:
    return write(compute(fast), Path(out), fast)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="Table III (α against γ and w)")
    ap.add_argument("--out", type=Path, default=ROOT / "paper_figures" / "out")
    ap.add_argument("--fast", action="store_true")
    a = ap.parse_args()
    for f in main(a.out, fast=fast_mode(a.fast)):
        print(f)

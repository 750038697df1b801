r"""False triggers and detection delay of the three AMS thresholds (issue #14; not in the paper).

For each threshold method (``chernoff`` — the paper's; ``exact`` — the Gaussian quantile of
the same statistic; ``empirical`` — split conformal) and trigger (decentralised,
centralised) at γ ∈ {1e-2, 1e-3, 1e-4}:

False-trigger rate
    On **held-out** nominal runs (:func:`segsets.calibrate.nominal_deviations`, seed 1000;
    the bounds come from seed 0): the share of full windows whose statistic reaches the
    threshold, ``χ_i ≥ α_i`` pooled over robots (decentralised) or ``χ ≥ α`` (centralised),
    given as a multiple of γ with a 95 % Clopper–Pearson interval. Windows of one run
    overlap, so hits are positively correlated and the interval (which assumes independent
    windows) is too narrow; read it as a lower bound on the uncertainty. A method "meets
    P ≤ γ" when the interval's lower end is at most γ.
Detection delay D_t
    On the paper's relocations (every robot, k = 8, 10, 12, ‖p‖∞ <= 0.6, seed 0) in the
    always-measured loop (so that every method sees the *same* deviations): per robot, the
    steps from the first relocation that changes its error (its own or its leader's) to the
    first window with statistic ≥ threshold; mean over robots and noise seeds, and the
    share of (robot, seed) pairs never detected within the run.
Empirical at small γ
    The split-conformal threshold needs ``⌈1/γ⌉ − 1`` windows in the conformal half of the
    calibration runs; where there are fewer it is refused (a row says how many it needs).

Output: ``table_false_triggers.md`` and ``.csv``. Run:
``python -m paper_figures.table_false_triggers [--fast] [--out DIR]``.
"""

from __future__ import annotations

import argparse
import csv
import io
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import beta as beta_dist

from paper_figures import ROOT, fast_mode
from paper_figures._ams import W, paper_relocations, setting
from segsets.ams import THRESHOLD_METHODS, conformal_min_windows, windows
from segsets.errors import ParameterError
from segsets.sim import atomic_write

GAMMAS = (1e-2, 1e-3, 1e-4)
TRIGGERS = ("decentralised", "centralised")
CAL_SEED, HELD_OUT_SEED = 0, 1000
#: (calibration runs, steps), (held-out runs, steps), detection seeds, detection run length
FULL = {"cal": (40, 60), "held": (120, 60), "seeds": 5, "T": 40}
FAST = {"cal": (4, 30), "held": (4, 30), "seeds": 1, "T": 24}  # cal = _ams.FAST_CAL


def clopper_pearson(k: int, n: int, conf: float = 0.95) -> tuple[float, float]:
    """Exact binomial interval for k hits in n trials."""
    a = 1.0 - conf
    lo = 0.0 if k == 0 else float(beta_dist.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(beta_dist.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


def _statistic(Wn: np.ndarray, mu: np.ndarray, central: bool) -> np.ndarray:
    """χ per window: (N, n) per robot, or (N,) stacked robot-major."""
    if central:
        X = Wn.reshape(Wn.shape[0], -1) - mu
        return np.einsum("ki,ki->k", X, X)
    C = Wn - mu
    return np.einsum("kij,kij->ki", C, C)


def _first_change(fm: Any, perts: tuple) -> dict[int, int]:
    """Per robot index, the first step whose relocation changes its error."""
    ids = [rb.id for rb in fm.robots]
    lead = {rb.id: rb.leader for rb in fm.robots}
    out: dict[int, int] = {}
    for p in perts:
        for i, rid in enumerate(ids):
            if rid == p.robot or (lead[rid] == p.robot and rid != p.robot):
                out[i] = min(out.get(i, p.step), p.step)
    return out


def compute(fast: bool) -> dict[str, Any]:
    from segsets.calibrate import nominal_deviations
    from segsets.sim import simulate

    cfg = FAST if fast else FULL
    s = setting()
    common = {"noise_std": s.noise, "horizon": s.horizon, "progress": False, "sets": s.sets}
    if fast:  # the data set Tables III-IV use in fast mode (computed once per process)
        from paper_figures._ams import calibration_data

        cal = calibration_data(True)
    else:
        cal = nominal_deviations(
            s.formation, runs=cfg["cal"][0], steps=cfg["cal"][1], seed=CAL_SEED, **common
        )
    held = nominal_deviations(
        s.formation, runs=cfg["held"][0], steps=cfg["held"][1], seed=HELD_OUT_SEED, **common
    )
    Wh = np.concatenate([windows(np.asarray(x), W) for x in held.series], axis=0)
    perts = paper_relocations()
    first = _first_change(s.formation, perts)
    det_runs = [
        simulate(
            s.formation,
            steps=cfg["T"],
            perturbations=perts,
            noise_std=s.noise,
            rng=seed,
            horizon=s.horizon,
            sets=s.sets,
        )
        for seed in range(cfg["seeds"])
    ]
    det_W = [windows(np.asarray(r.deviation)[1:], W) for r in det_runs]  # window j ends at j+W
    rows = []
    ratios = []
    for g in GAMMAS:
        b = cal.bounds(g, W)
        for i, rid in enumerate([rb.id for rb in s.formation.robots] + ["stacked"]):
            ch = b.alpha[i] if rid != "stacked" else b.alpha_central
            ex = b.alpha_exact[i] if rid != "stacked" else b.alpha_central_exact
            em = None
            if b.alpha_empirical is not None:
                em = b.alpha_empirical[i] if rid != "stacked" else b.alpha_central_empirical
            ratios.append(
                {
                    "gamma": g,
                    "robot": rid,
                    "chernoff": float(ch),
                    "exact": float(ex),
                    "empirical": None if em is None else float(em),
                }
            )
        for trig in TRIGGERS:
            central = trig == "centralised"
            for m in THRESHOLD_METHODS:
                row: dict[str, Any] = {"gamma": g, "trigger": trig, "method": m}
                try:
                    alpha, mu = b.thresholds(m, central=central)
                except ParameterError:
                    row["refused"] = (
                        f"needs {conformal_min_windows(g)} conformal windows, has {b.n_conformal}"
                    )
                    rows.append(row)
                    continue
                alpha = np.asarray(alpha, dtype=float)
                chi = _statistic(Wh, np.asarray(mu), central)
                hits = int(np.sum(chi >= (alpha if central else alpha[None, :])))
                n = int(chi.size)
                lo, hi = clopper_pearson(hits, n)
                delays, missed = [], 0
                for Wd in det_W:
                    chd = _statistic(Wd, np.asarray(mu), central)
                    fired = chd >= alpha if central else chd >= alpha[None, :]
                    for i, k0 in first.items():
                        f = fired if central else fired[:, i]
                        ends = np.arange(f.shape[0]) + W  # step of each window's last δ̄
                        hit = np.flatnonzero(f & (ends >= k0))
                        if hit.size:
                            delays.append(int(ends[hit[0]] - k0))
                        else:
                            missed += 1
                row.update(
                    alpha=float(np.max(alpha)) if not central else float(alpha),
                    alpha_mean=float(np.mean(alpha)),
                    hits=hits,
                    n=n,
                    rate=hits / n,
                    lo=lo,
                    hi=hi,
                    meets=lo <= g,
                    delay=float(np.mean(delays)) if delays else float("nan"),
                    missed=missed,
                    pairs=len(first) * len(det_W),
                )
                rows.append(row)
    return {
        "rows": rows,
        "ratios": ratios,
        "cfg": cfg,
        "n_held": int(Wh.shape[0]),
        "n_cal_runs": cal.n_runs,
        "noise": s.noise,
        "horizon": s.horizon,
    }


def _fmt_rate(r: dict[str, Any]) -> str:
    g = r["gamma"]
    return f"{r['rate'] / g:.2f}γ [{r['lo'] / g:.2f}, {r['hi'] / g:.2f}]"


def markdown(d: dict[str, Any], fast: bool) -> str:
    cfg = d["cfg"]
    out = [
        "# False triggers and detection delay of the AMS thresholds",
        "",
        f"Scenario `scenarios/paper_simulation.toml`, N = {d['horizon']}, σ = "
        f"{d['noise']:g}, w = {W}. Bounds from {cfg['cal'][0]} nominal runs × "
        f"{cfg['cal'][1]} steps (seed {CAL_SEED}; empirical: μ̂ from the even runs, "
        f"scores from the odd); false triggers on {cfg['held'][0]} held-out runs × "
        f"{cfg['held'][1]} steps (seed {HELD_OUT_SEED}, {d['n_held']} windows per robot); "
        f"detection on the paper's relocations, {cfg['seeds']} noise seed(s), always "
        f"measured, T = {cfg['T']}." + (" *Fast mode: small data sets.*" if fast else ""),
        "",
        "Rate as a multiple of γ with its 95 % Clopper–Pearson interval (windows treated "
        "as independent; they overlap, so the true uncertainty is larger). *Meets* = the "
        "interval reaches γ. D_t = mean steps from a robot's first relocation to the first "
        "window over threshold; *missed* = (robot, seed) pairs never detected.",
        "",
        "| γ | trigger | method | α (max over robots) | false-trigger rate | meets P ≤ γ | "
        "D_t | missed |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in d["rows"]:
        if "refused" in r:
            out.append(
                f"| {r['gamma']:g} | {r['trigger']} | {r['method']} | — | refused "
                f"({r['refused']}) | — | — | — |"
            )
            continue
        out.append(
            f"| {r['gamma']:g} | {r['trigger']} | {r['method']} | {r['alpha']:.4g} | "
            f"{_fmt_rate(r)} ({r['hits']}/{r['n']}) | {'yes' if r['meets'] else '**no**'}"
            f" | {r['delay']:.2f} | {r['missed']}/{r['pairs']} |"
        )
    out += [
        "",
        "What each method claims: *chernoff* and *exact* bound P[χ ≥ α] for **Gaussian** "
        "windows (chernoff by the moment bound, exact as the quantile itself, so exact has "
        "no slack against non-Gaussian tails); *empirical* is distribution-free but its "
        "P ≤ γ is **marginal** — an average over calibration data sets, for exchangeable "
        "windows; a single calibration set's rate scatters around (n+1−k)/(n+1) ≈ γ, and "
        "overlapping windows of one run are not exchangeable.",
    ]
    out += [
        "",
        "## Thresholds side by side (α chernoff / exact / empirical, and ratios)",
        "",
        "| γ | robot | α chernoff | α exact | α empirical | chernoff / exact | "
        "chernoff / empirical |",
        "|---|---|---|---|---|---|---|",
    ]
    for q in d["ratios"]:
        em = q["empirical"]
        em_s = "—" if em is None else f"{em:.4g}"
        ratio = "—" if em is None else f"{q['chernoff'] / em:.3f}"
        out.append(
            f"| {q['gamma']:g} | {q['robot']} | {q['chernoff']:.4g} | {q['exact']:.4g} | "
            f"{em_s} | {q['chernoff'] / q['exact']:.3f} | {ratio} |"
        )
    out += ["", "## Checks (computed)", ""]
    for line in checks(d):
        out.append(f"- {line}")
    return "\n".join(out) + "\n"


def checks(d: dict[str, Any]) -> list[str]:
    """The issue's goals, evaluated: which methods meet P ≤ γ, and exact vs Chernoff delay."""
    by = {(r["gamma"], r["trigger"], r["method"]): r for r in d["rows"]}
    lines = []
    for m in THRESHOLD_METHODS:
        done = [r for r in d["rows"] if r["method"] == m and "refused" not in r]
        bad = [f"γ = {r['gamma']:g} {r['trigger']}" for r in done if not r["meets"]]
        lines.append(
            f"{m}: meets P ≤ γ in {len(done) - len(bad)} of {len(done)} cells"
            + (f" (not: {', '.join(bad)})" if bad else "")
        )
    for g in GAMMAS:
        for t in TRIGGERS:
            e, c = by[(g, t, "exact")], by[(g, t, "chernoff")]
            if "refused" in e or "refused" in c:
                continue
            ok = (e["delay"] <= c["delay"] or np.isnan(c["delay"])) and e["missed"] <= c["missed"]
            lines.append(
                f"γ = {g:g}, {t}: exact detects at least as fast as Chernoff: "
                f"{'yes' if ok else '**no**'} (D_t {e['delay']:.2f} vs "
                f"{c['delay']:.2f}, missed {e['missed']} vs {c['missed']})"
            )
    return lines


def write(d: dict[str, Any], out: Path, fast: bool) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    md = markdown(d, fast).encode("utf-8")
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    cols = [
        "gamma",
        "trigger",
        "method",
        "alpha",
        "hits",
        "n",
        "rate",
        "lo",
        "hi",
        "meets",
        "delay",
        "missed",
        "pairs",
        "refused",
    ]
    wr.writerow(cols)
    for r in d["rows"]:
        wr.writerow([r.get(c, "") for c in cols])
    paths = [out / "table_false_triggers.md", out / "table_false_triggers.csv"]
    atomic_write(paths[0], lambda fh: fh.write(md))
    atomic_write(paths[1], lambda fh: fh.write(buf.getvalue().encode("utf-8")))
    return paths


def main(out: Path, *, fast: bool = False) -> list[Path]:
    return write(compute(fast), Path(out), fast)


if __name__ == "__main__":  # pragma: no cover - a script
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fast", action="store_true")
    ap.add_argument("--out", default=str(ROOT / "runs" / "paper_figures"))
    a = ap.parse_args()
    for p in main(Path(a.out), fast=fast_mode(a.fast)):
        print(p)
    print((Path(a.out) / "table_false_triggers.md").read_text())

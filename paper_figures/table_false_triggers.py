r"""False triggers and detection delay of the three AMS thresholds (issue #14; not in the paper).

For each threshold method (``chernoff`` — the paper's; ``exact`` — the Gaussian quantile of
the same statistic; ``empirical`` — training-conditional conformal) and trigger
(decentralised, centralised) at γ ∈ {1e-2, 1e-3, 1e-4}:

False-trigger rate
    On **held-out** nominal runs (:func:`segsets.calibrate.nominal_deviations`, seed 1000;
    the bounds come from seed 0): the share of full windows whose statistic reaches the
    threshold, ``χ_i ≥ α_i`` pooled over robots (decentralised) or ``χ ≥ α`` (centralised),
    given as a multiple of γ with a 95 % Clopper–Pearson interval. Windows of one run
    overlap, so hits are positively correlated and the interval (which assumes independent
    windows) is too narrow; read it as a lower bound on the uncertainty.
Claims and the goal
    Each cell says whether the method claims P ≤ γ on the real deviations there
    (:meth:`segsets.ams.AMSBounds.claims_rate`): chernoff always (the paper's claim); exact
    only where the calibration blocks verify the Gaussian quantile
    (:meth:`~segsets.ams.AMSBounds.exact_verified`); empirical whenever it exists (with
    probability ≥ 1 − δ). The goal of issue #14 — every claim met on the held-out runs,
    within its interval — holds when :func:`goal_failures` is empty.
Detection delay D_t
    On the paper's relocations (every robot, k = 8, 10, 12, ‖p‖∞ <= 0.6, seed 0) in the
    always-measured loop (so that every method sees the *same* deviations): per robot, the
    steps from the first relocation that changes its error (its own or its leader's) to the
    first window with statistic ≥ threshold; mean over robots and noise seeds, and the
    share of (robot, seed) pairs never detected within the run.
Empirical at small γ
    The training-conditional threshold needs ``n`` independent calibration blocks with
    ``(1 − γ)^n <= δ`` (:func:`segsets.ams.pac_min_scores`); where there are fewer it is
    refused, and the row says the smallest γ the calibration supports.

Output: ``table_false_triggers.md`` and ``.csv``. Run:
``python -m paper_figures.table_false_triggers [--fast] [--out DIR] [--data FILE.npz |
--save-data FILE.npz]``; ``--data tests/data/ams_false_trigger_runs.npz`` reuses the runs
of the full table (saved with ``--save-data``) instead of simulating them again.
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
from segsets._io import atomic_write
from segsets.ams import DEFAULT_DELTA, THRESHOLD_METHODS, pac_rank, windows
from segsets.errors import ParameterError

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


def simulate_data(fast: bool) -> dict[str, Any]:
    """The nominal calibration and held-out deviation runs, and the detection runs' deviations."""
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
    perts = paper_relocations()
    det = [
        np.asarray(
            simulate(
                s.formation,
                steps=cfg["T"],
                perturbations=perts,
                noise_std=s.noise,
                rng=seed,
                horizon=s.horizon,
                sets=s.sets,
            ).deviation
        )
        for seed in range(cfg["seeds"])
    ]
    return {
        "cal": [np.asarray(x) for x in cal.series],
        "held": [np.asarray(x) for x in held.series],
        "det": det,
        "cfg": cfg,
        "noise": s.noise,
        "horizon": s.horizon,
    }


def save_data(d: dict[str, Any], path: Path) -> None:
    """Store :func:`simulate_data`'s runs as one ``.npz`` (the cached fixture of the tests)."""
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        cal=np.stack(d["cal"]),
        held=np.stack(d["held"]),
        det=np.stack(d["det"]),
        meta=np.array([f"horizon={d['horizon']} noise_std={d['noise']} cfg={d['cfg']}"]),
    )
    atomic_write(Path(path), lambda fh: fh.write(buf.getvalue()))


def load_data(path: Path) -> dict[str, Any]:
    """Inverse of :func:`save_data` (the configuration is read back from ``meta``)."""
    import ast

    z = np.load(Path(path))
    meta = dict(kv.split("=", 1) for kv in str(z["meta"][0]).split(" ", 2))
    cfg = ast.literal_eval(meta["cfg"]) if "cfg" in meta else dict(FULL)
    return {
        "cal": list(z["cal"]),
        "held": list(z["held"]),
        "det": list(z["det"]),
        "cfg": cfg,
        "noise": float(meta["noise_std"]),
        "horizon": int(meta["horizon"]),
    }


def rate_row(
    gamma: float, trigger: str, method: str, alpha: Any, mu: Any, Wh: np.ndarray, *, claims: bool
) -> dict[str, Any]:
    """False-trigger rate on the held-out windows ``Wh`` (N, n, w) of one threshold.

    Parameters
    ----------
    gamma, trigger, method : float, str, str
        The cell.
    alpha, mu : array_like
        Threshold(s) and centre of the statistic (per robot, or stacked for "centralised").
    Wh : numpy.ndarray
        Held-out windows.
    claims : bool, keyword-only
        Whether the method claims P ≤ γ on the real deviations here; ``goal_ok`` is then
        ``lo <= γ`` (the rate is not shown above γ at 95 %), else True.
    """
    central = trigger == "centralised"
    a = np.asarray(alpha, dtype=float)
    chi = _statistic(Wh, np.asarray(mu), central)
    hits = int(np.sum(chi >= (a if central else a[None, :])))
    n = int(chi.size)
    lo, hi = clopper_pearson(hits, n)
    meets = lo <= gamma
    return {
        "gamma": gamma,
        "trigger": trigger,
        "method": method,
        "alpha": float(a) if central else float(np.max(a)),
        "alpha_mean": float(np.mean(a)),
        "hits": hits,
        "n": n,
        "rate": hits / n,
        "lo": lo,
        "hi": hi,
        "meets": meets,
        "claims": bool(claims),
        "goal_ok": bool(meets or not claims),
    }


def goal_failures(rows: list[dict[str, Any]]) -> list[str]:
    """Cells whose method claims P ≤ γ on the real deviations but whose held-out interval
    lies above γ (issue #14's goal: this list is empty)."""
    return [
        f"γ = {r['gamma']:g} {r['trigger']} {r['method']}: {_fmt_rate(r)}"
        for r in rows
        if "refused" not in r and r["claims"] and not r["goal_ok"]
    ]


def compute(fast: bool, *, data: dict[str, Any] | None = None) -> dict[str, Any]:
    """Every cell of the table, from ``data`` (:func:`load_data`) or fresh simulations."""
    from segsets.ams import calibrate_from_deviations

    d = simulate_data(fast) if data is None else data
    cfg = d["cfg"]
    s = setting()
    Wh = np.concatenate([windows(np.asarray(x), W) for x in d["held"]], axis=0)
    perts = paper_relocations()
    first = _first_change(s.formation, perts)
    det_W = [windows(np.asarray(r)[1:], W) for r in d["det"]]  # window j ends at j+W
    rows = []
    ratios = []
    checks_exact = []
    for g in GAMMAS:
        b = calibrate_from_deviations(d["cal"], g, W, horizon=d["horizon"])
        checks_exact.append(
            {
                "gamma": g,
                "n_blocks": b.n_conformal,
                "exceed": None if b.exact_exceedances is None else b.exact_exceedances.tolist(),
                "exceed_central": b.exact_central_exceedances,
                "allowed": None
                if pac_rank(b.n_conformal or 1, g, delta=b.delta or DEFAULT_DELTA) is None
                else (b.n_conformal or 0)
                - pac_rank(b.n_conformal or 1, g, delta=b.delta or DEFAULT_DELTA),
            }
        )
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
                try:
                    alpha, mu = b.thresholds(threshold=m, central=central)
                except ParameterError:
                    rows.append(
                        {
                            "gamma": g,
                            "trigger": trig,
                            "method": m,
                            "refused": b.empirical_refusal(),
                            "claims": False,
                        }
                    )
                    continue
                row = rate_row(g, trig, m, alpha, mu, Wh, claims=b.claims_rate(m, central=central))
                alpha = np.asarray(alpha, dtype=float)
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
                    delay=float(np.mean(delays)) if delays else float("nan"),
                    missed=missed,
                    pairs=len(first) * len(det_W),
                )
                rows.append(row)
    return {
        "rows": rows,
        "ratios": ratios,
        "checks_exact": checks_exact,
        "delta": DEFAULT_DELTA,
        "cfg": cfg,
        "n_held": int(Wh.shape[0]),
        "n_cal_runs": len(d["cal"]),
        "noise": d["noise"],
        "horizon": d["horizon"],
    }


def _fmt_rate(r: dict[str, Any]) -> str:
    g = r["gamma"]
    return f"{r['rate'] / g:.2f}γ [{r['lo'] / g:.2f}, {r['hi'] / g:.2f}]"


def markdown(d: dict[str, Any], fast: bool) -> str:
    cfg = d["cfg"]
    dl = d["delta"]
    out = [
        "# False triggers and detection delay of the AMS thresholds",
        "",
        f"Scenario `scenarios/paper_simulation.toml`, N = {d['horizon']}, σ = "
        f"{d['noise']:g}, w = {W}. Bounds from {d['n_cal_runs']} nominal runs × "
        f"{cfg['cal'][1]} steps (seed {CAL_SEED}; empirical: μ̂ from runs 0, 4, 8, …, "
        f"scores from one window every {W + 1} steps of the other runs); false triggers on "
        f"{cfg['held'][0]} held-out runs × {cfg['held'][1]} steps (seed {HELD_OUT_SEED}, "
        f"{d['n_held']} windows per robot); detection on the paper's relocations, "
        f"{cfg['seeds']} noise seed(s), always measured, T = {cfg['T']}."
        + (" *Fast mode: small data sets.*" if fast else ""),
        "",
        "Rate as a multiple of γ with its 95 % Clopper–Pearson interval (windows treated "
        "as independent; they overlap, so the true uncertainty is larger and the goal check "
        "below is, if anything, too strict). *Claims* = the method claims P ≤ γ on the real "
        "deviations here (chernoff: the paper's claim, always; exact: only where the "
        f"calibration blocks verify the Gaussian quantile at δ = {dl:g}; empirical: "
        f"P(rate ≤ γ) ≥ 1 − δ = {1 - dl:g} whenever it exists). *Goal* = a claiming cell's "
        "interval reaches γ. D_t = mean steps from a robot's first relocation to the first "
        "window over threshold; *missed* = (robot, seed) pairs never detected.",
        "",
        "| γ | trigger | method | α (max over robots) | false-trigger rate | claims P ≤ γ | "
        "goal | D_t | missed |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in d["rows"]:
        if "refused" in r:
            out.append(
                f"| {r['gamma']:g} | {r['trigger']} | {r['method']} | — | refused "
                f"({r['refused']}) | no | — | — | — |"
            )
            continue
        goal = ("yes" if r["goal_ok"] else "**no**") if r["claims"] else "—"
        out.append(
            f"| {r['gamma']:g} | {r['trigger']} | {r['method']} | {r['alpha']:.4g} | "
            f"{_fmt_rate(r)} ({r['hits']}/{r['n']}) | {'yes' if r['claims'] else 'no'} | "
            f"{goal} | {r['delay']:.2f} | {r['missed']}/{r['pairs']} |"
        )
    out += [
        "",
        "What each method claims: *chernoff* bounds P[χ ≥ α] for **Gaussian** windows by the "
        "moment bound (the paper's claim; it has slack); *exact* is the Gaussian quantile "
        "itself, so its P ≤ γ is a statement about the Gaussian model — it is claimed for the "
        "real deviations only when the calibration runs verify it (below); *empirical* is the "
        "training-conditional conformal threshold: P(false-trigger rate ≤ γ) ≥ 1 − δ over the "
        "calibration runs, for independent calibration blocks, no distributional assumption; "
        "it is refused when the calibration cannot support γ at δ.",
        "",
        "## Check of the Gaussian (exact) quantile on the calibration blocks",
        "",
        "Blocks reaching α_exact (per robot, then the stacked window) against the most a "
        f"threshold may have and still be verified at δ = {dl:g} (n − k of the PAC rank; '—': "
        "too few blocks to verify anything at this γ).",
        "",
        "| γ | blocks | reaching α_exact (robots) | stacked | allowed | verified |",
        "|---|---|---|---|---|---|",
    ]
    for c in d["checks_exact"]:
        allowed = "—" if c["allowed"] is None else str(c["allowed"])
        ok = c["allowed"] is not None and max(c["exceed"] + [c["exceed_central"]]) <= c["allowed"]
        out.append(
            f"| {c['gamma']:g} | {c['n_blocks']} | {', '.join(map(str, c['exceed']))} | "
            f"{c['exceed_central']} | {allowed} | {'yes' if ok else 'no'} |"
        )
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
    """The issue's goals, evaluated: every claim met on held-out runs; exact vs Chernoff delay."""
    by = {(r["gamma"], r["trigger"], r["method"]): r for r in d["rows"]}
    bad = goal_failures(d["rows"])
    claimed = [r for r in d["rows"] if r.get("claims")]
    lines = [
        f"every method that claims P ≤ γ meets it on the held-out runs: "
        f"{'yes' if not bad else '**no**'} ({len(claimed) - len(bad)} of {len(claimed)} "
        f"claiming cells" + (f"; not: {'; '.join(bad)}" if bad else "") + ")"
    ]
    for m in THRESHOLD_METHODS:
        done = [r for r in d["rows"] if r["method"] == m and "refused" not in r]
        over = [f"γ = {r['gamma']:g} {r['trigger']}" for r in done if not r["meets"]]
        lines.append(
            f"{m}: rate not shown above γ in {len(done) - len(over)} of {len(done)} cells"
            + (f" (above: {', '.join(over)})" if over else "")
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
        "claims",
        "goal_ok",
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


def main(out: Path, *, fast: bool = False, data: Path | None = None) -> list[Path]:
    return write(compute(fast, data=None if data is None else load_data(data)), Path(out), fast)


if __name__ == "__main__":  # pragma: no cover - a script
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fast", action="store_true")
    ap.add_argument("--out", default=str(ROOT / "runs" / "paper_figures"))
    ap.add_argument("--data", default=None, help="runs saved by --save-data (skip simulating)")
    ap.add_argument("--save-data", default=None, help="save the simulated runs to this .npz")
    a = ap.parse_args()
    fast = fast_mode(a.fast)
    if a.save_data:
        sim = simulate_data(fast)
        save_data(sim, Path(a.save_data))
        paths = write(compute(fast, data=sim), Path(a.out), fast)
    else:
        paths = main(Path(a.out), fast=fast, data=None if a.data is None else Path(a.data))
    for p in paths:
        print(p)
    print((Path(a.out) / "table_false_triggers.md").read_text())

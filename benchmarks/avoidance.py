"""Collision avoidance schemes side by side: paper, safe, off, on the same random formations.

    python benchmarks/avoidance.py [--count 200] [--min-robots 5] [--max-robots 200]
                                   [--seed 0] [--steps 120] [--json FILE]
                                   [--deadlock WINDOW,SIDESTEP,HOLD] [--layout reflect|uniform]
                                   [--schemes off,paper,safe] [--stall WINDOW]
                                   [--commit N_C] [--pass-right RAD]
                                   [--roundabout off|auto|crowded] [--kappa K]
                                   [--follower-far R] [--give-way C]
                                   [--jobs J] [--records FILE [--report]] [--index J,...]
                                   [--figure FILE.png]

For a seeded set of random dense formations (``count`` of them, sizes log-uniform in
[min-robots, max-robots]; robots start at least 1.5 r_min apart in a square arena whose
side grows with √n, and every group's goal is another group's start region, so paths
cross; ``--layout uniform`` puts the goals anywhere in the arena instead of reflecting
the starts through its centre), each scheme runs the same closed loop and the script
prints, per scheme and size band:

* **violations**: runs whose exact safety certificate fails (any pair < r_min at any step);
* **deadlocks**: runs in which the simulator reported a deadlock (a robot outside Ω_e that
  neither moved nor came closer over :data:`segsets.sim.DEADLOCK_WINDOW` steps);
* **no progress**: runs in which some robot outside Ω_e came less than 0.05 r_min closer
  over that window, moving or not (:func:`segsets.metrics.no_progress`, the issue's
  definition of a deadlock), and the median and largest, over the runs, of the run's
  longest such stretch in steps;
* **fallbacks**: (step, robot) without a plan of that step (tail, hold, committed);
* **time to segregation / off**: steps until every robot stays in Ω_e, over the same run
  without avoidance (only runs where both converged);
* **not converged**: runs that hit the step cap;
* **solve ms / step**: wall time in the MPC solves per step, and the whole step.

Ratios are against ``off`` run in the same process on the same formation. Numbers quoted
in the README come from this script.

The full set (200 formations of 5–200 robots) takes hours, so ``--jobs J`` runs J
formations at once (largest first) and ``--records FILE`` appends one JSON line per
formation as it finishes: run the same command again and the formations already in FILE
(same seed, layout, step cap and settings) are not run again. ``--report`` prints the table
from FILE without running anything, and says how many formations are still missing.
``--index J,...`` runs only those formations of the set (0 is the smallest), e.g. one run
again with a larger ``--steps``. ``--figure FILE`` draws every formation's t_seg / off and
its longest stretch without progress against its size, one colour per scheme (a run that
did not converge is drawn at its lower bound, step cap / off, as an open triangle; a run
that violates r_min is ringed), with or without ``--report``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from segsets.avoidance import certify_safety  # noqa: E402
from segsets.formation import follower_slots, parse_formation, target_gap  # noqa: E402
from segsets.metrics import evaluate, no_progress, no_progress_summary  # noqa: E402
from segsets.sim import auto_horizon, formation_sets, simulate  # noqa: E402

R_MIN = 0.4
R_SLOT = 0.5  # the formations' r
RHO = 0.1  # the formations' ρ
#: Between target centres of different groups (:func:`segsets.formation.target_gap`): each
#: robot ends within 2√2ρ of its target centre, so with this gap every final configuration
#: keeps r_min across groups (1.5 r_min, used first, let converged robots stand on a target).
TARGET_GAP = target_gap(R_MIN, RHO)


LAYOUTS = ("reflect", "uniform")
#: ``--roundabout`` of the avoidance scripts: "crowded" is the toolkit's default
ROUNDABOUT_MODES = ("off", "auto", "crowded")


def with_roundabout(fm, mode: str):
    """``fm`` with ``[avoidance] roundabout`` set to ``mode`` (one of ROUNDABOUT_MODES)."""
    return dataclasses.replace(fm, avoidance_roundabout=None if mode == "off" else mode)


def random_formation(
    n: int, seed: int, layout: str = "reflect", *, jitter: float = 0.0, jitter_seed: int = 0
):
    """n robots in groups of 1–3, starts >= 1.5 r_min apart; goals across the arena
    (``"reflect"``: the leader's start reflected through the centre, so every path crosses
    the middle) or anywhere in it (``"uniform"``).

    ``jitter > 0`` moves every start by an offset uniform in ``[−jitter, jitter]²`` (drawn
    from ``jitter_seed``) after the goals are chosen: the same formation, perturbed by far
    less than anything physical, to measure how much a run's outcome depends on chance
    (``avoidance_sweep.py --jitter``)."""
    rng = np.random.default_rng(seed)
    side = 1.6 * math.sqrt(n) + 2.0
    pts: list[np.ndarray] = []
    while len(pts) < n:
        p = rng.uniform(0, side, 2)
        if all(np.linalg.norm(p - q) >= 1.5 * R_MIN for q in pts):
            pts.append(p)
    ids = list(range(1, n + 1))
    rng.shuffle(ids)
    groups, robots, k = [], [], 0
    targets: list[np.ndarray] = []  # every placed robot's target centre
    while k < n:
        size = int(min(n - k, rng.integers(1, 4)))
        members = ids[k : k + size]
        k += size
        lead = members[0]
        # the goal: the reflection of the leader's start through the arena's centre, moved
        # until the group's target centres (goal, and goal − e_s for its slots) keep
        # TARGET_GAP from every other group's: otherwise no collision-free final
        # configuration need exist, and a scheme that keeps r_min cannot converge
        slots = follower_slots(size - 1, R_SLOT)
        spread = 0.3
        for _ in range(1000):
            if layout == "reflect":
                goal = side - pts[lead - 1] + rng.uniform(-spread, spread, 2)
            else:
                goal = rng.uniform(0.5, side - 0.5, 2)
            mine = [goal] + [goal - s for s in slots]
            if all(np.linalg.norm(t - q) >= TARGET_GAP for t in mine for q in targets):
                break
            spread = min(spread * 1.05, side / 2)
        else:  # pragma: no cover - the arena always has room at this density
            raise RuntimeError(f"no goal found for group {len(groups) + 1} of random-{n}-{seed}")
        targets.extend(mine)
        groups.append({"leader": lead, "goal": goal.tolist(), "followers": members[1:]})
    if jitter > 0:
        shake = np.random.default_rng([seed, jitter_seed]).uniform(-jitter, jitter, (n, 2))
        pts = [p + dp for p, dp in zip(pts, shake)]
    for i in range(1, n + 1):
        robots.append({"id": i, "position": pts[i - 1].tolist(), "Q": 15.0, "R": 10.0})
    data = {
        "scenario": {"name": f"random-{n}-{seed}"},
        "dynamics": {"h": 0.2},
        "constraints": {"u_max": 2.5, "e_max": 4 * side + 10},
        "sets": {"lam": 0.65, "rho": RHO},
        "mpc": {"horizon": 10},
        "formation": {"r": R_SLOT, "r_min": R_MIN},
        "groups": groups,
        "robots": robots,
    }
    fm = parse_formation(data)
    sets = formation_sets(fm)
    N = auto_horizon(fm, sets=sets).horizon
    return fm.with_horizon(N), sets


def run(fm, sets, scheme: str, steps: int) -> dict:
    t0 = time.perf_counter()
    res = simulate(fm, sets=sets, avoidance=scheme, max_steps=steps)
    wall = time.perf_counter() - t0
    cert = certify_safety(res.positions, res.ids, fm.r_min, res.obstacles)
    met = evaluate(res)
    conv = [v for v in (met.leaders_omega, met.followers_omega) if v is not None]
    stalls = no_progress_summary(no_progress(res))
    return {
        "violation": not cert.certified,
        "min_distance": cert.min_pair_distance,
        "deadlock": any(e.kind == "deadlock" for e in res.events),
        "fallbacks": res.n_fallbacks,
        "converged": bool(met.all_converged),
        "t_seg": max(conv) if conv and met.all_converged else None,
        "solve_ms_step": 1e3 * float(res.solve_time.sum(axis=1).mean()),
        "step_ms": 1e3 * float(np.mean(res.step_time)),
        "steps": res.steps,
        "wall_s": wall,
        "roundabout": res.roundabout is not None,
        "no_progress_robots": stalls["robots"],
        "no_progress_longest": stalls["longest"],
    }


def figure(rows: list[dict], schemes: tuple[str, ...], path: Path, title: str) -> Path:
    """Draw the records ``rows``: t_seg / off and the longest no-progress stretch against
    the formation's size, per scheme (``--figure``); written whole or not at all."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from segsets.sim import atomic_write

    fig, (ax_t, ax_p) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    colours = {"paper": "tab:orange", "safe": "tab:blue", "off": "tab:gray"}
    for scheme in schemes:
        if scheme == "off":
            continue
        c = colours.get(scheme, "k")
        done = [
            (r["n"], r[scheme]["t_seg"] / r["off"]["t_seg"], r[scheme]["violation"])
            for r in rows
            if r[scheme]["t_seg"] and r["off"]["t_seg"]
        ]
        # not converged: the ratio is at least (steps run) / off
        capped = [
            (r["n"], r[scheme]["steps"] / r["off"]["t_seg"], r[scheme]["violation"])
            for r in rows
            if not r[scheme]["converged"] and r["off"]["t_seg"]
        ]
        for pts, mk, fill, lab in (
            (done, "o", c, f"{scheme} ({len(done)} converged)"),
            (capped, "^", "none", f"{scheme}, not converged: ≥ cap / off ({len(capped)})"),
        ):
            if not pts:
                continue
            n, y, viol = (np.array(v) for v in zip(*pts))
            ax_t.scatter(n, y, marker=mk, s=22, facecolors=fill, edgecolors=c, label=lab)
            if viol.any():
                ax_t.scatter(
                    n[viol],
                    y[viol],
                    marker="o",
                    s=70,
                    facecolors="none",
                    edgecolors="k",
                    linewidths=0.6,
                )
        np_rows = [r for r in rows if "no_progress_longest" in r[scheme]]
        if np_rows:
            ax_p.scatter(
                [r["n"] for r in np_rows],
                [r[scheme]["no_progress_longest"] for r in np_rows],
                s=18,
                color=c,
                label=scheme,
            )
    if any(r[s]["violation"] for r in rows for s in schemes if s != "off"):
        ax_t.scatter(
            [],
            [],
            marker="o",
            s=70,
            facecolors="none",
            edgecolors="k",
            linewidths=0.6,
            label="ringed: violates r_min",
        )
    ax_t.axhline(1.0, color="k", lw=0.6)
    ax_t.axhline(1.3, color="k", lw=0.6, ls="--", label="1.3× off (the goal)")
    ax_t.set(
        xscale="log",
        xlabel="robots",
        ylabel="t_seg / t_seg(off)",
        title="time to segregation against no avoidance",
    )
    ax_t.legend(fontsize=7)
    ax_p.set(
        xscale="log",
        xlabel="robots",
        ylabel="steps",
        title="longest stretch without progress (0: none)",
    )
    ax_p.legend(fontsize=7)
    sizes = [r["n"] for r in rows]
    ticks = [t for t in (5, 10, 20, 50, 100, 200) if min(sizes) <= t <= max(sizes)]
    for ax in (ax_t, ax_p):
        if len(ticks) >= 2:  # a log axis spanning the set: label the round sizes
            ax.set_xticks(ticks, [str(t) for t in ticks])
            ax.minorticks_off()
    fig.suptitle(title, fontsize=9)
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip(".").lower(), dpi=130)
    plt.close(fig)
    return atomic_write(path, lambda fh: fh.write(buf.getvalue()))


#: Settings added to SETTINGS after records were kept, with the value that is the scheme
#: before them: a record whose key lacks one ran under that value (so records stay usable).
ADDED_SETTINGS = {"ROUNDABOUT_MIN": 0.0}


def record_key(rec: dict) -> dict:
    """A record's key with the ADDED_SETTINGS it predates filled in (their old values)."""
    key = rec.get("key")
    if not isinstance(key, dict) or not isinstance(key.get("settings"), dict):
        return key if isinstance(key, dict) else {}
    return {**key, "settings": {**ADDED_SETTINGS, **key["settings"]}}


#: segsets.sim's settings a record depends on (its key holds their values)
SETTINGS = (
    "SAFE_COMMIT",
    "PASS_RIGHT",
    "STALL_WINDOW",
    "ROUNDABOUT_KAPPA",
    "ROUNDABOUT_LOOKAHEAD",
    "ROUNDABOUT_CROWD",
    "ROUNDABOUT_NEAR",
    "FOLLOWER_FAR",
    "GIVE_WAY",
    "GIVE_WAY_NEAR",
    "GIVE_WAY_MOST",
    "DEADLOCK_WINDOW",
    "DEADLOCK_SIDESTEP",
    "DEADLOCK_HOLD",
    "ESCAPE_FROM_CONTACT",
    "GIVE_WAY_TRACKING",
    "DEADLOCK_WHOLE_WINDOW",
    "ROUNDABOUT_MIN",
)


#: segsets.sim's rule sizes the scripts can override: flag, setting, metavar, and what it is
RULE_SIZES = (
    (
        "--follower-far",
        "FOLLOWER_FAR",
        "R",
        "a follower this many r_min from its slot heads for its final slot; 0: always track "
        "the leader, the scheme before session 12",
    ),
    (
        "--give-way",
        "GIVE_WAY",
        "C",
        "a parked robot steps this many r_min off a passing robot's way; 0: parked robots "
        "stay, the scheme before session 13",
    ),
    (
        "--roundabout-min",
        "ROUNDABOUT_MIN",
        "D",
        "a robot whose roundabout disc is smaller than this many r_min heads for its target; "
        "0 (the default): every robot whose way passes near the centre is routed",
    ),
)

#: segsets.sim's on/off rules the scripts can switch off: flag, setting, and what 0 gives
SWITCHES = (
    (
        "--give-way-tracking",
        "GIVE_WAY_TRACKING",
        "a follower gives way only once its leader is in Ω_e too, the scheme before session 14",
    ),
    (
        "--escape-from-contact",
        "ESCAPE_FROM_CONTACT",
        "a stuck robot's way out must keep 1.1 r_min from every robot from its start on, the "
        "scheme before session 14",
    ),
    (
        "--deadlock-whole-window",
        "DEADLOCK_WHOLE_WINDOW",
        "the deadlock and stall tests ask that a robot is outside Ω_e at the window's last "
        "state only, the rule before session 15",
    ),
)


def _dest(flag: str) -> str:
    return flag[2:].replace("-", "_")


def add_rules(ap: argparse.ArgumentParser) -> None:
    """Add an option per entry of RULE_SIZES (a number) and of SWITCHES (``{0,1}``); not
    given: the setting as it is."""
    for flag, name, metavar, what in RULE_SIZES:
        ap.add_argument(
            flag,
            type=float,
            default=None,
            metavar=metavar,
            help=f"override segsets.sim's {name} ({what})",
        )
    for flag, name, zero in SWITCHES:
        ap.add_argument(
            flag,
            type=int,
            choices=(0, 1),
            default=None,
            metavar="{0,1}",
            help=f"override segsets.sim's {name} (0: {zero})",
        )


def rule_overrides(ap: argparse.ArgumentParser, a: argparse.Namespace) -> dict:
    """The options of :func:`add_rules` as overrides of segsets.sim (None: not given); a
    negative or non-finite size is one clear error (``ap.error``)."""
    out: dict = {}
    for flag, name, _, _ in RULE_SIZES:
        v = getattr(a, _dest(flag))
        if v is not None and not (math.isfinite(v) and v >= 0):
            ap.error(f"{flag}: expected a non-negative number, got {v}")
        out[name] = v
    for flag, name, _ in SWITCHES:
        v = getattr(a, _dest(flag))
        out[name] = None if v is None else bool(v)
    return out


def _settings() -> dict:
    """The values of SETTINGS in segsets.sim now."""
    import segsets.sim as sim

    return {name: getattr(sim, name) for name in SETTINGS}


def _override(overrides: dict) -> None:
    """Set segsets.sim's module settings (in this process, and in each worker)."""
    import segsets.sim as sim

    for name in SETTINGS:
        if overrides.get(name) is not None:
            setattr(sim, name, overrides[name])
    if overrides.get("DEADLOCK") is not None:
        sim.DEADLOCK_WINDOW, sim.DEADLOCK_SIDESTEP, sim.DEADLOCK_HOLD = overrides["DEADLOCK"]


def _formation(job: tuple) -> dict:
    """Formation ``index`` of the set, run under every scheme."""
    j, n, seed, layout, schemes, steps, roundabout = job
    fm, sets = random_formation(n, seed * 100003 + j, layout)
    fm = with_roundabout(fm, roundabout)
    rec: dict = {"index": j, "n": n, "horizon": fm.horizon}
    for scheme in schemes:
        rec[scheme] = run(fm, sets, scheme, steps)
    return rec


def main(argv: list[str] | None = None) -> int:
    """The script; segsets.sim's settings are as before when it returns (for callers in
    the same process, such as the tests)."""
    import segsets.sim as sim

    saved = _settings()
    try:
        return _main(argv)
    finally:
        for name, value in saved.items():
            setattr(sim, name, value)


def _main(argv: list[str] | None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=200)
    ap.add_argument("--min-robots", type=int, default=5)
    ap.add_argument("--max-robots", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=120, help="step cap per run")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument(
        "--layout",
        choices=LAYOUTS,
        default="reflect",
        help="goals: reflections of the starts through the centre (every path crosses the "
        "middle), or uniform in the arena",
    )
    ap.add_argument(
        "--deadlock",
        default=None,
        metavar="WINDOW,SIDESTEP,HOLD",
        help="override segsets.sim's DEADLOCK_WINDOW, DEADLOCK_SIDESTEP and "
        "DEADLOCK_HOLD (to compare settings on the same formations)",
    )
    ap.add_argument(
        "--schemes",
        default="off,paper,safe",
        help="comma-separated schemes to run (off is always run: the ratios need it)",
    )
    ap.add_argument(
        "--stall",
        type=int,
        default=None,
        metavar="WINDOW",
        help="override segsets.sim's STALL_WINDOW (0: escape only on a reported deadlock)",
    )
    ap.add_argument(
        "--commit",
        type=int,
        default=None,
        metavar="N_C",
        help="override segsets.sim's SAFE_COMMIT (the safe scheme's commitment horizon; "
        "a value >= the horizon commits whole plans, the scheme before session 8)",
    )
    ap.add_argument(
        "--pass-right",
        type=float,
        default=None,
        metavar="RAD",
        help="override segsets.sim's PASS_RIGHT (the right-hand rule's turn; 0: none)",
    )
    ap.add_argument(
        "--roundabout",
        choices=ROUNDABOUT_MODES,
        default="crowded",
        help="[avoidance] roundabout on every formation (safe scheme): 'crowded' (the "
        "toolkit's default: open where many ways meet), 'auto' (always) or 'off'",
    )
    ap.add_argument(
        "--kappa",
        type=float,
        default=None,
        metavar="K",
        help="override segsets.sim's ROUNDABOUT_KAPPA (the roundabout disc's radius factor)",
    )
    add_rules(ap)
    ap.add_argument("--jobs", type=int, default=1, help="formations run at once")
    ap.add_argument(
        "--index",
        default=None,
        metavar="J,...",
        help="run only these formations of the set (0: the smallest)",
    )
    ap.add_argument(
        "--records",
        type=Path,
        default=None,
        metavar="FILE",
        help="append one JSON line per finished formation; formations already there "
        "(same settings) are not run again",
    )
    ap.add_argument(
        "--report",
        action="store_true",
        help="print the table from --records without running anything",
    )
    ap.add_argument(
        "--figure",
        type=Path,
        default=None,
        metavar="FILE",
        help="draw t_seg / off and the longest no-progress stretch against size (png, pdf, svg)",
    )
    a = ap.parse_args(argv)
    if a.commit is not None and a.commit < 1:
        ap.error(f"--commit: expected a positive integer, got {a.commit}")
    if a.jobs < 1:
        ap.error(f"--jobs: expected a positive integer, got {a.jobs}")
    rules = rule_overrides(ap, a)
    if a.report and a.records is None:
        ap.error("--report needs --records FILE")
    if a.figure is not None and a.figure.suffix.lower() not in (".png", ".pdf", ".svg"):
        ap.error(f"--figure: expected a .png, .pdf or .svg file, got {str(a.figure)!r}")
    for opt, out in (("--figure", a.figure), ("--json", a.json)):
        if out is not None and not out.resolve().parent.is_dir():
            ap.error(f"{opt}: no directory {str(out.resolve().parent)!r} to write {out.name} in")
    schemes = tuple(dict.fromkeys(["off", *(x.strip() for x in a.schemes.split(",") if x)]))
    bad = [x for x in schemes if x not in ("off", "paper", "safe")]
    if bad:
        ap.error(f"--schemes: expected off, paper or safe, got {', '.join(bad)}")
    deadlock = None
    if a.deadlock:
        try:
            w, side, hold = a.deadlock.split(",")
            deadlock = (int(w), float(side), int(hold))
        except ValueError:
            ap.error(f"--deadlock: expected WINDOW,SIDESTEP,HOLD, got {a.deadlock!r}")
    overrides = {
        "SAFE_COMMIT": a.commit,
        "PASS_RIGHT": a.pass_right,
        "STALL_WINDOW": a.stall,
        "DEADLOCK": deadlock,
        "ROUNDABOUT_KAPPA": a.kappa,
        **rules,
    }
    _override(overrides)
    rng = np.random.default_rng(a.seed)
    lo, hi = math.log(a.min_robots), math.log(a.max_robots)
    sizes = sorted(int(round(math.exp(rng.uniform(lo, hi)))) for _ in range(a.count))
    # what a record must match to be reused: everything that changes a run
    key = {
        "seed": a.seed,
        "layout": a.layout,
        "steps": a.steps,
        "overrides": {k: v for k, v in overrides.items() if v is not None},
    }
    key["roundabout"] = a.roundabout
    # and the scheme's settings in force (defaults or overridden): a record made before a
    # default changed is not reused for, or reported with, runs under the new one
    key["settings"] = _settings()
    done: dict[int, dict] = {}
    if a.records is not None and a.records.exists():
        for line_no, line in enumerate(a.records.read_text().splitlines(), 1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                ap.error(f"--records: {a.records}:{line_no} is not a JSON line")
            j = rec.get("index")
            if (
                record_key(rec) == key
                and isinstance(j, int)
                and 0 <= j < len(sizes)
                and rec.get("n") == sizes[j]
                and all(s in rec for s in schemes)
            ):
                done[j] = rec
    only = set(range(len(sizes)))
    if a.index is not None:
        try:
            only = {int(t) for t in a.index.split(",") if t.strip()}
        except ValueError:
            ap.error(f"--index: expected comma-separated integers, got {a.index!r}")
        if not only or not only <= set(range(len(sizes))):
            ap.error(f"--index: expected integers in [0, {len(sizes) - 1}], got {a.index!r}")
        done = {j: r for j, r in done.items() if j in only}
    todo = [] if a.report else [j for j in sorted(only) if j not in done]
    if done:
        print(f"{len(done)} formations from {a.records}", file=sys.stderr)
    t_all = time.perf_counter()
    jobs = [
        (j, sizes[j], a.seed, a.layout, schemes, a.steps, a.roundabout) for j in todo[::-1]
    ]  # largest first
    with Pool(min(a.jobs, max(1, len(jobs))), initializer=_override, initargs=(overrides,)) as pool:
        for k, rec in enumerate(pool.imap_unordered(_formation, jobs, chunksize=1)):
            rec["key"] = key
            done[rec["index"]] = rec
            if a.records is not None:
                with a.records.open("a") as fh:  # one whole line per finished formation
                    fh.write(json.dumps(rec) + "\n")
            print(
                f"[{k + 1}/{len(jobs)}] formation {rec['index']}, n = {rec['n']:3d}, "
                f"N = {rec['horizon']:2d}: "
                + ", ".join(
                    f"{s} {'VIOL' if rec[s]['violation'] else 'ok'}"
                    f"{' DEADLOCK' if rec[s]['deadlock'] else ''} fb {rec[s]['fallbacks']}"
                    for s in schemes
                    if s != "off"
                )
                + f" [{time.perf_counter() - t_all:.0f} s]",
                file=sys.stderr,
                flush=True,
            )
    rows = [done[j] for j in sorted(done)]
    if not rows:
        print(f"no formations in {a.records} match these settings", file=sys.stderr)
        return 1
    missing = len(sizes) - len(rows)
    bands = [(a.min_robots, 20), (21, 60), (61, a.max_robots)]
    print(
        f"\n{len(rows)} random formations ({a.layout} goals), sizes {rows[0]['n']}–"
        f"{rows[-1]['n']} robots (seed {a.seed}, step cap {a.steps})"
        + (f"; {missing} of the {len(sizes)} not run yet" if missing else "")
        + "\n"
    )
    print(
        "| scheme | robots | runs | violations | deadlocks | no progress (runs; longest, "
        "median, max) | not converged | fallbacks (mean) | t_seg / off (median, max) | "
        "solve ms/step | step ms |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for scheme in schemes:
        for b0, b1 in bands:
            sel = [r for r in rows if b0 <= r["n"] <= b1]
            if not sel:
                continue
            rs = [r[scheme] for r in sel]
            ratios = [
                r[scheme]["t_seg"] / r["off"]["t_seg"]
                for r in sel
                if r[scheme]["t_seg"] and r["off"]["t_seg"]
            ]
            rt = f"{np.median(ratios):.2f}, {max(ratios):.2f}" if ratios else "–"
            longest = [x["no_progress_longest"] for x in rs if "no_progress_longest" in x]
            npg = (
                f"{sum(v > 0 for v in longest)}; {np.median(longest):.0f}, {max(longest)}"
                if longest
                else "–"  # records from before the measure
            )
            print(
                f"| {scheme} | {b0}–{b1} | {len(rs)} | {sum(x['violation'] for x in rs)} | "
                f"{sum(x['deadlock'] for x in rs)} | {npg} | "
                f"{sum(not x['converged'] for x in rs)} | "
                f"{np.mean([x['fallbacks'] for x in rs]):.1f} | {rt} | "
                f"{np.median([x['solve_ms_step'] for x in rs]):.1f} | "
                f"{np.median([x['step_ms'] for x in rs]):.1f} |"
            )
    if a.json:
        from segsets.sim import atomic_write

        atomic_write(a.json, lambda fh: fh.write(json.dumps(rows, indent=1).encode()))
    if a.figure is not None:
        where = figure(
            rows,
            schemes,
            a.figure,
            f"{len(rows)} random formations ({a.layout} goals, seed {a.seed}, step cap "
            f"{a.steps})" + (f"; {missing} of {len(sizes)} not run yet" if missing else ""),
        )
        print(f"figure: {where}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

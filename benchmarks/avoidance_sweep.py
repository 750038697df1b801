"""The safe scheme's settings on the development formations the README's sweep used.

    python benchmarks/avoidance_sweep.py [--commit N_C] [--pass-right RAD]
                                         [--roundabout off|auto|crowded] [--kappa K]
                                         [--follower-far R] [--give-way C]
                                         [--give-way-tracking 0|1] [--escape-from-contact 0|1]
                                         [--deadlock-whole-window 0|1]
                                         [--layouts uniform,reflect] [--jobs 2]
                                         [--steps 150] [--first K] [--set large|small|all]
                                         [--jitter EPS --jitter-seed S [--repeats K]]

Twelve formations of ``benchmarks/avoidance.py``'s generator, seeds 101–106 (25, 33, 41, 48,
55 and 60 robots) in both layouts, none of them in that script's seed-0 or seed-1 sets, run
with and without avoidance; ``--set small`` runs six smaller ones instead (seeds 107–112: 5,
8, 11, 14, 17 and 20 robots), ``--set all`` both. ``--commit`` and ``--pass-right`` override
``segsets.sim.SAFE_COMMIT`` and ``PASS_RIGHT`` (``--commit 1000 --pass-right 0``: the
whole-plan scheme of session 7), ``--roundabout`` sets ``[avoidance] roundabout`` (default
"crowded", the toolkit's; "off" reproduces the runs before session 10), ``--kappa``
``segsets.sim.ROUNDABOUT_KAPPA`` and ``--follower-far`` ``segsets.sim.FOLLOWER_FAR`` (0:
followers always track their leader, the runs before session 12), ``--give-way``
``segsets.sim.GIVE_WAY`` (0: parked robots stay on their targets, the runs before session
13), ``--give-way-tracking 0`` ``segsets.sim.GIVE_WAY_TRACKING`` and ``--escape-from-contact 0``
``segsets.sim.ESCAPE_FROM_CONTACT`` (the runs before session 14), ``--deadlock-whole-window
0`` ``segsets.sim.DEADLOCK_WHOLE_WINDOW`` (before session 15). ``--jitter EPS`` moves every
start by up to EPS metres (uniform, from ``--jitter-seed``) after the goals are chosen; runs
of one setting at a few jitter seeds show how much of a difference between two settings is
chance, and ``--repeats K`` runs seeds S … S+K−1 in one go (the medians are then over all
runs, and the range of the per-seed medians is printed). Prints
per run t_seg(safe) / t_seg(off), deadlock events and fallbacks, then per layout the median
and maximum of the ratio and the runs that did not converge within ``--steps``. The
session-8 table of the README comes from this script.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from multiprocessing import Pool
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from avoidance import ROUNDABOUT_MODES, add_rules, rule_overrides

#: (robots, seed) per layout
SET = [(25, 101), (33, 102), (41, 103), (48, 104), (55, 105), (60, 106)]
SMALL = [(5, 107), (8, 108), (11, 109), (14, 110), (17, 111), (20, 112)]
SETS = {"large": SET, "small": SMALL, "all": SMALL + SET}
LAYOUTS = ("uniform", "reflect")


@dataclass(frozen=True)
class Job:
    """One development formation under one setting (what a worker runs)."""

    n: int
    seed: int
    layout: str
    commit: int | None  # SAFE_COMMIT (None: as it is)
    bias: float | None  # PASS_RIGHT
    steps: int
    kappa: float | None  # ROUNDABOUT_KAPPA
    roundabout: str
    jitter: float
    jitter_seed: int
    rules: dict  # avoidance.rule_overrides


def _one(job: Job) -> tuple:
    from avoidance import _override, random_formation, run, with_roundabout

    _override(
        {
            "SAFE_COMMIT": job.commit,
            "PASS_RIGHT": job.bias,
            "ROUNDABOUT_KAPPA": job.kappa,
            **job.rules,
        }
    )
    fm, sets = random_formation(
        job.n, job.seed, job.layout, jitter=job.jitter, jitter_seed=job.jitter_seed
    )
    fm = with_roundabout(fm, job.roundabout)
    return (
        job.n,
        job.layout,
        job.jitter_seed,
        run(fm, sets, "off", job.steps),
        run(fm, sets, "safe", job.steps),
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--commit", type=int, default=None, metavar="N_C")
    ap.add_argument("--pass-right", type=float, default=None, metavar="RAD")
    ap.add_argument(
        "--roundabout",
        choices=ROUNDABOUT_MODES,
        default="crowded",
        help="[avoidance] roundabout: 'crowded' (the default), 'auto' (always) or 'off'",
    )
    ap.add_argument(
        "--kappa",
        type=float,
        default=None,
        metavar="K",
        help="override segsets.sim.ROUNDABOUT_KAPPA (the roundabout disc's radius factor)",
    )
    add_rules(ap)
    ap.add_argument("--layouts", default=",".join(LAYOUTS), help="comma-separated layouts")
    ap.add_argument("--steps", type=int, default=150, help="step cap per run")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--first", type=int, default=None, help="formations per layout")
    ap.add_argument("--set", choices=sorted(SETS), default="large", help="which formations")
    ap.add_argument(
        "--jitter",
        type=float,
        default=0.0,
        metavar="EPS",
        help="move every start by up to EPS metres (random, from --jitter-seed): how much "
        "of a difference between settings is chance",
    )
    ap.add_argument("--jitter-seed", type=int, default=0, metavar="S")
    ap.add_argument(
        "--repeats",
        type=int,
        default=1,
        metavar="K",
        help="with --jitter: run every formation at jitter seeds S … S+K−1 and print the "
        "median over all runs and the range of the per-seed medians",
    )
    a = ap.parse_args(argv)
    if not (a.jitter >= 0 and np.isfinite(a.jitter)):
        ap.error(f"--jitter: expected a non-negative number, got {a.jitter}")
    if a.repeats < 1 or (a.repeats > 1 and a.jitter == 0):
        ap.error(f"--repeats: expected 1, or more with --jitter > 0, got {a.repeats}")
    if a.commit is not None and a.commit < 1:
        ap.error(f"--commit: expected a positive integer, got {a.commit}")
    rules = rule_overrides(ap, a)
    layouts = [x.strip() for x in a.layouts.split(",") if x.strip()]
    if not layouts or any(x not in LAYOUTS for x in layouts):
        ap.error(f"--layouts: expected some of {', '.join(LAYOUTS)}, got {a.layouts!r}")
    jobs = [
        Job(
            n=n,
            seed=s,
            layout=lay,
            commit=a.commit,
            bias=a.pass_right,
            steps=a.steps,
            kappa=a.kappa,
            roundabout=a.roundabout,
            jitter=a.jitter,
            jitter_seed=a.jitter_seed + rep,
            rules=rules,
        )
        for lay in layouts
        for n, s in SETS[a.set][: a.first]  # None: all
        for rep in range(a.repeats)
    ]
    with Pool(max(1, a.jobs)) as pool:
        out = pool.map(_one, jobs, chunksize=1)
    by_seed: dict[tuple[str, int], list[float]] = {}  # (layout, jitter seed) -> ratios
    fallbacks = 0
    for n, lay, js, off, safe in out:
        r = safe["t_seg"] / off["t_seg"] if safe["t_seg"] and off["t_seg"] else float("nan")
        by_seed.setdefault((lay, js), []).append(r)
        fallbacks += safe["fallbacks"]
        tag = f" (jitter seed {js})" if a.repeats > 1 else ""
        print(
            f"{lay:8s} n = {n:3d}{tag}: off {off['t_seg']}, safe {safe['t_seg']}, ratio {r:.2f}, "
            f"deadlock {safe['deadlock']}, no progress {safe['no_progress_longest']} steps, "
            f"fallbacks {safe['fallbacks']}, "
            f"violation {safe['violation']}, roundabout open {safe['roundabout']}"
        )
    for lay in layouts:
        runs = [w for (ly, _), w in sorted(by_seed.items()) if ly == lay]
        x = np.concatenate(runs)
        seeds = ""
        if a.repeats > 1:
            med = [float(np.nanmedian(w)) for w in runs]
            seeds = f", per-seed medians {min(med):.2f}–{max(med):.2f} ({a.repeats} seeds)"
        print(
            f"{lay}: median {np.nanmedian(x):.2f}, max {np.nanmax(x):.2f}, "
            f"not converged {int(np.isnan(x).sum())}{seeds}"
        )
    print(f"fallbacks {fallbacks}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Differential drives in IR-SIM under segsets' safe scheme: a larger seeded set of dense
random formations than the tests run (``tests/test_irsim_plant.py`` runs seeds 0 and 2).

    python benchmarks/diffdrive.py [--count 20] [--steps 40] [--plant irsim|kinematic]
                                   [--avoidance safe|paper|off] [--json FILE]

Each formation (``tests/_robot_formations.dense_formation``: three robots in a 1.8 m square,
every pair just above the folded r_min apart, leaders sent across the middle) is folded for
the generic fast robot of that module (v_max 1 m/s, ω_max 4 rad/s, radius 0.1 m, offset
0.25 m) and run with ``--avoidance safe`` (or the scheme given, for contrast). Per run
the script prints IR-SIM's contacts (its own collision detection, every sub-step), the
commands a limit scaled down, the least gap between two bodies at the logged steps, and
whether every robot ended in Ω_e; then the totals. Numbers quoted in the README come from
this script.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from _robot_formations import dense_formation  # noqa: E402

from segsets.robots import KinematicPlant, fold_formation, start_targets  # noqa: E402
from segsets.sim import auto_horizon, simulate  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--plant", choices=("irsim", "kinematic"), default="irsim")
    ap.add_argument("--avoidance", choices=("safe", "paper", "off"), default="safe")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    rows = []
    for seed in range(a.count):
        fm, f = fold_formation(dense_formation(seed))
        T = start_targets(fm)
        if a.plant == "irsim":
            from segsets.irsim_plant import IRSimPlant

            plant: KinematicPlant = IRSimPlant(f.model, targets=lambda x, T=T: T)
        else:
            plant = KinematicPlant(f.model, targets=lambda x, T=T: T)
        t0 = time.perf_counter()
        res = simulate(
            fm, steps=a.steps, horizon=auto_horizon(fm).horizon, avoidance=a.avoidance, plant=plant
        )
        contacts = plant.contact_steps() if hasattr(plant, "contact_steps") else []
        row = {
            "seed": seed,
            "contacts": len(contacts),
            "limited": plant.limited,
            "min_body_gap": plant.min_body_gap(),
            "guaranteed_gap": f.body_clearance,
            "converged": bool(res.in_omega(-1).all()),
            "deadlocks": sum(e.kind == "deadlock" for e in res.events),
            "seconds": time.perf_counter() - t0,
        }
        rows.append(row)
        print(
            f"seed {seed:3d}: IR-SIM contacts {row['contacts']}, limited {row['limited']}, "
            f"least body gap {row['min_body_gap']:.4f} m (guaranteed "
            f"{row['guaranteed_gap']:.4f}), converged {row['converged']}, "
            f"deadlocks {row['deadlocks']}, {row['seconds']:.1f} s",
            flush=True,
        )
    print(
        f"{a.avoidance}: {len(rows)} runs: {sum(r['contacts'] for r in rows)} contacts, "
        f"{sum(r['limited'] for r in rows)} limited commands, least body gap "
        f"{min(r['min_body_gap'] for r in rows):.4f} m, "
        f"{sum(r['converged'] for r in rows)} converged within {a.steps} steps"
    )
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

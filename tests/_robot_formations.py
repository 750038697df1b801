"""Small differential-drive formations shared by the robot tests (seeded, dense)."""

from __future__ import annotations

import numpy as np

from segsets.formation import parse_formation, target_gap

#: A generic robot with short horizons (the Waffle Pi's 0.09 m/s folded U needs N > 100).
FAST_ROBOT = {"model": "custom", "v_max": 1.0, "omega_max": 4.0, "radius": 0.1, "offset": 0.25}


def dense_formation(
    seed: int, *, n_pairs_gap: float = 0.85, scheme: str = "safe", targets_apart: bool = True
):
    """Three robots drawn in a 1.8 m square, every pair > ``n_pairs_gap`` apart (just above
    the folded r_min of :data:`FAST_ROBOT`, 0.79 m), leaders sent across the middle: one
    group of a leader and a follower, and a lone leader. Draws whose two groups' folded
    target centres are closer than r_min + 4√2ρ are drawn again (each robot ends within
    2√2ρ of its centre, so otherwise no collision-free final configuration need exist);
    ``targets_apart=False`` keeps the first draw (the formations before that check)."""
    rng = np.random.default_rng(seed)
    while True:
        P = rng.uniform(-0.9, 0.9, size=(3, 2))
        d = [np.linalg.norm(P[i] - P[j]) for i in range(3) for j in range(i)]
        if min(d) <= n_pairs_gap:
            continue
        fm = _dense(seed, P, scheme)
        if not targets_apart or _targets_apart(fm):
            return fm


def _targets_apart(fm) -> bool:
    """The two groups' target centres, folded for the robot, keep r_min + 4√2ρ."""
    from segsets.robots import fold_formation

    ff, _ = fold_formation(fm)
    goal = {g.leader: np.asarray(g.goal) for g in ff.groups}
    cent = {
        rs.id: goal[rs.id] if rs.role == "leader" else goal[rs.leader] - np.asarray(rs.e_s)
        for rs in ff.robots
    }
    grp = {rs.id: rs.group for rs in ff.robots}
    gap = target_gap(ff.r_min, ff.rho)
    return all(
        np.linalg.norm(cent[a] - cent[b]) >= gap for a in cent for b in cent if grp[a] != grp[b]
    )


def _dense(seed: int, P: np.ndarray, scheme: str):
    G = -0.6 * P[[0, 2]]
    data = {
        "scenario": {"name": f"dense-{seed}"},
        "dynamics": {"h": 0.2},
        "constraints": {"u_max": 0.35, "e_max": 4.0},
        "sets": {"lam": 0.65, "rho": 0.05},
        "mpc": {"horizon": 10},
        "formation": {"r": 0.3, "r_min": 0.3},
        "avoidance": {"scheme": scheme},
        "robot": dict(FAST_ROBOT),
        "groups": [
            {"leader": 1, "goal": G[0].tolist(), "followers": [2]},
            {"leader": 3, "goal": G[1].tolist(), "followers": []},
        ],
        "robots": [{"id": i + 1, "position": P[i].tolist(), "Q": 10.0, "R": 5.0} for i in range(3)],
    }
    return parse_formation(data, source=f"dense-{seed}")

"""Small formation files shared by the CLI tests (one place, so they cannot drift apart)."""

#: Two robots, one group, a feasible horizon: quick to simulate and to calibrate.
SMALL = """
[scenario]
name = "small"
[dynamics]
h = 0.2
[constraints]
u_max = 2.5
e_max = 20.0
[sets]
lam = 0.65
rho = 0.1
[mpc]
horizon = 8
[formation]
r = 0.4
r_min = 0.4
[[groups]]
leader = 1
goal = [0.0, 0.0]
followers = [2]
[[robots]]
id = 1
position = [2.0, 1.0]
Q = 15.0
R = 10.0
[[robots]]
id = 2
position = [3.0, 2.5]
Q = 25.0
R = 10.0
"""


def spec(groups, positions, *, horizon, r=0.5, r_min=0.4, avoidance=None, h=0.2):
    """The formation mapping the closed-loop tests share: single-integrator robots at
    ``positions`` (``{id: [x, y]}``, Q = 15, R = 10, in that order), these ``groups``,
    u_max = 2.5, e_max = 30, λ = 0.65, ρ = 0.1; ``avoidance``: the ``[avoidance]`` table
    (None: none)."""
    out = {
        "dynamics": {"h": h},
        "constraints": {"u_max": 2.5, "e_max": 30.0},
        "sets": {"lam": 0.65, "rho": 0.1},
        "mpc": {"horizon": horizon},
        "formation": {"r": r, "r_min": r_min},
        "groups": groups,
        "robots": [
            {"id": i, "position": list(p), "Q": 15.0, "R": 10.0} for i, p in positions.items()
        ],
    }
    if avoidance is not None:
        out["avoidance"] = avoidance
    return out

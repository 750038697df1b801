"""A formation read from TOML: dynamics, sets, groups, robots (Sec. II and V of the paper).

Schema (every key is checked; unknown keys are refused so that a typo never passes
silently)::

    [scenario]                     # optional
    name = "paper_simulation"
    description = "..."

    [dynamics]                     # either h (A = I, B = h I, the paper's model) ...
    h = 0.2
    # A = [[1, 0], [0, 1]]         # ... or A and B explicitly
    # B = [[0.2, 0], [0, 0.2]]

    [constraints]
    u_max = 2.5                    # U = {u : ‖u‖∞ <= u_max}
    e_max = 60.0                   # E = {e : ‖e‖∞ <= e_max} (scalar or one per axis)

    [sets]
    lam = 0.65                     # λ of the λ-CIS, in (0, 1]
    rho = 0.1                      # half-width of Ω̃_e (Remark 1), > 0

    [mpc]
    horizon = 10                   # N
    cost = "set"                   # "set" or "literal" (see segsets.mpc)
    solver = "clarabel"            # QP backend: "clarabel", "daqp" or "auto" (segsets.mpc)

    [formation]
    r = 0.4                        # leader–follower distance ‖e_s‖ for followers
    r_min = 0.4                    # minimum inter-robot distance (2)
    slot_offset_deg = 0.0          # optional: angle of the first follower slot

    [[groups]]
    leader = 1
    goal = [20.0, 10.0]            # x_s of the leader
    followers = [2]

    [[robots]]
    id = 1
    initial_error = [20.0, 5.0]    # e[0] = x_d − x ... or: position = [x, y]
    Q = 15.0                       # scalar (Q·I) or a matrix
    R = 10.0

    [avoidance]                    # optional
    scheme = "safe"                # "safe" (default), "paper" (Sec. III-C) or "off"
    slots = 16                     # optional: half-space slots per robot and step
    planning = "sequential"        # safe scheme: "sequential" (default) or "simultaneous"
    commit = 4                     # safe scheme: steps of a plan a robot commits to
    roundabout = "crowded"         # safe scheme: "crowded" (default), "auto", [x, y], false

    [[obstacles]]                  # optional, any number: convex, with a clearance
    name = "block"
    polygon = [[4.0, 1.0], [6.0, 1.0], [6.0, 3.0], [4.0, 3.0]]   # ... or:
    # disc = [5.0, 2.0]            # centre, with
    # radius = 1.0
    clearance = 0.2                # distance every robot keeps from it (> 0)
    velocity = [0.0, -0.5]         # optional: constant velocity (per second; needs h) ...
    # waypoints = [[0.0, 5.0, 2.0], [4.0, 5.0, -2.0]]   # ... or (t [s], x, y) of its centre

    [robot]                        # optional: the differential-drive robot (segsets.robots)
    model = "turtlebot3-waffle-pi" # a built-in model, or "custom" with all four below
    v_max = 0.26                   # optional overrides: |v| (m/s), |ω| (rad/s),
    omega_max = 1.82               # footprint radius (m), look-ahead offset d > 0 (m)
    radius = 0.15
    offset = 0.1429

The ``[robot]`` table is only read by ``segsets simulate --robot`` (and
:func:`segsets.robots.fold_formation`); the point-model run ignores it.

A start closer to an obstacle than its clearance, and a static obstacle that (with its
clearance) covers a robot's whole target region (a leader's ``x_s − Ω_e``, a follower's
``x_s − e_s ⊕ 2ρ-box``), are refused. Two groups whose target regions come closer than
``r_min`` (:func:`target_conflicts`) are not refused, since the robots may still end apart,
but ``simulate`` warns under the safe scheme, which keeps r_min and may then not converge.

Follower slots
--------------
‖e_s‖ = r fixes a follower's distance to its leader, not its direction. The ``n_f``
followers of a group get the slots ``e_s = r (cos θ_j, sin θ_j)`` with
``θ_j = θ_0 + 2π j / n_f``, so neighbouring slots are ``2 r sin(π / n_f)`` apart; a
group whose slots would be closer than ``r_min`` is refused. Followers are assigned
to slots by a minimum-cost matching (:func:`scipy.optimize.linear_sum_assignment`) of
the squared distance between each follower's initial error and each slot.
With the error ``e = x_d − x`` and a follower's desired state its leader's position,
a follower at its slot sits at ``x_leader − e_s``.

Starts
------
``initial_error`` gives ``e[0]`` directly. ``position`` gives ``x[0]``; then a leader's
error is ``x_s − x[0]`` and a follower's is ``x_leader[0] − x[0]`` (its leader's start,
itself derived first).
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linear_sum_assignment

from segsets._validate import as_choice, check_keys
from segsets.backends import DEFAULT_SOLVER, SOLVERS
from segsets.errors import SegsetsError
from segsets.limits import (
    MAX_DESCRIPTION,
    MAX_FILE_BYTES,
    MAX_HORIZON,
    MAX_MAGNITUDE,
    MAX_NAME,
    MAX_WEIGHT,
    MIN_LENGTH,
    check_horizon,
    check_magnitude,
)
from segsets.polytope import Polytope
from segsets.sets import LinearSystem
from segsets.tolerance import FLOOR_SLACK, LENGTH_TOL, MATRIX_TOL, SLOT_ZERO

__all__ = [
    "Formation",
    "FormationError",
    "RobotSpec",
    "TargetConflict",
    "TargetConflictWarning",
    "follower_slots",
    "load_formation",
    "parse_formation",
    "target_conflicts",
    "target_gap",
    "target_region",
]

FloatArray = NDArray[np.float64]


class FormationError(SegsetsError, ValueError):
    """A formation file is malformed, incomplete, or describes an impossible formation."""


@dataclass(frozen=True, eq=False)
class RobotSpec:
    """One robot of a formation.

    Attributes
    ----------
    id : int
        The robot's id (``[[robots]] id``).
    role : {"leader", "follower"}
        Its role in its group.
    group : int
        Index of its group in :attr:`Formation.groups`.
    leader : int
        Id of its leader (its own id for a leader).
    e_s : ndarray, shape (n,)
        Steady error: 0 for a leader, its slot ``r (cos θ, sin θ)`` for a follower.
    e0 : ndarray, shape (n,)
        Initial error ``e[0] = x_d[0] − x[0]``.
    x0 : ndarray, shape (n,)
        Initial position ``x[0]``.
    Q, R : ndarray, shapes (n, n) and (m, m)
        MPC weights of the error and the input (a scalar in the file means ``Q·I``).
    """

    id: int
    role: str  # "leader" or "follower"
    group: int  # index into Formation.groups
    leader: int  # id of its leader (itself for a leader)
    e_s: FloatArray  # steady error: 0 for leaders, r (cos θ, sin θ) for followers
    e0: FloatArray  # initial error e[0] = x_d[0] − x[0]
    x0: FloatArray  # initial position
    Q: FloatArray
    R: FloatArray


@dataclass(frozen=True, eq=False)
class Group:
    leader: int
    goal: FloatArray
    followers: tuple[int, ...]


@dataclass(frozen=True, eq=False)
class Formation:
    """A validated formation: one :class:`~segsets.sets.LinearSystem` shared by all robots.

    Read by :func:`load_formation` / :func:`parse_formation` (the schema is in the module
    docstring); times in seconds.

    Attributes
    ----------
    name, description : str
        ``[scenario] name`` and ``description``.
    system : segsets.sets.LinearSystem
        The error dynamics with ``U`` (from ``u_max``) and ``E`` (from ``e_max``).
    h : float or None
        Sampling time ``[dynamics] h`` (``A = I, B = hI``); None when A and B are given.
    u_max : float
        ``U = {‖u‖∞ <= u_max}``.
    e_max : ndarray, shape (n,)
        Half-widths of the box ``E``, per axis.
    lam : float
        λ of the λ-CIS Ω_e, in (0, 1].
    rho : float
        Half-width of Ω̃_e (Remark 1), ``> 0``.
    horizon : int
        The MPC horizon ``N`` of the file.
    cost : {"set", "literal"}
        The MPC cost (:mod:`segsets.mpc`).
    r : float
        Leader–follower distance ``‖e_s‖`` of the followers.
    r_min : float
        Minimum inter-robot distance (the paper's (2)).
    groups : tuple of Group
        Each group's leader id, goal ``x_s`` and follower ids.
    robots : tuple of RobotSpec
        The robots, in ascending id.
    source : str
        Where it was read from (a path; ``"<formation>"`` for a parsed table; default "").
    avoidance : {"safe", "paper", "off"}
        ``[avoidance] scheme`` (default "safe", :mod:`segsets.avoidance`).
    avoidance_slots : int or None
        ``[avoidance] slots``; None: the scheme's default.
    avoidance_planning : {"sequential", "simultaneous"}
        ``[avoidance] planning``: how the safe scheme's robots share a pair's margin
        (:mod:`segsets.avoidance`); default "sequential".
    avoidance_commit : int or None
        ``[avoidance] commit``: the safe scheme's commitment horizon N_c, the steps of a
        plan a robot commits to (:func:`segsets.avoidance.committed`); None: the default
        :data:`segsets.sim.SAFE_COMMIT` (capped at the horizon).
    avoidance_roundabout : "auto", "crowded", (float, float) or None
        ``[avoidance] roundabout``: under the safe scheme, robots whose straight way passes
        near this centre go around it counter-clockwise
        (:func:`segsets.avoidance.roundabout_point`); "auto": the centroid of the starts
        and final targets; "crowded": that centroid, but only when at least
        :data:`segsets.sim.ROUNDABOUT_CROWD` straight ways pass within
        :data:`segsets.sim.ROUNDABOUT_NEAR`·r_min of it (the default, when the file has
        no such key); None (``false``): no roundabout.
    obstacles : tuple of segsets.avoidance.Obstacle
        The ``[[obstacles]]`` (default none).
    solver : {"clarabel", "daqp", "auto"}
        ``[mpc] solver``, the QP backend (default :data:`~segsets.backends.DEFAULT_SOLVER`).
    robot_model : segsets.robots.RobotModel or None
        The differential-drive model of a ``[robot]`` table (read by ``--robot`` and
        :func:`segsets.robots.fold_formation`); None without one.
    """

    name: str
    description: str
    system: LinearSystem
    h: float | None
    u_max: float
    e_max: FloatArray
    lam: float
    rho: float
    horizon: int
    cost: str
    r: float
    r_min: float
    groups: tuple[Group, ...]
    robots: tuple[RobotSpec, ...]
    source: str = ""
    avoidance: str = "safe"
    avoidance_slots: int | None = None
    avoidance_planning: str = "sequential"
    avoidance_commit: int | None = None
    avoidance_roundabout: str | tuple[float, float] | None = "crowded"
    obstacles: tuple[Any, ...] = ()
    solver: str = DEFAULT_SOLVER
    robot_model: Any = None  # segsets.robots.RobotModel of a [robot] table, or None

    def robot(self, rid: int) -> RobotSpec:
        for rb in self.robots:
            if rb.id == rid:
                return rb
        raise FormationError(f"robot: no robot with id {rid}")

    def with_horizon(self, N: int) -> Formation:
        from dataclasses import replace

        return replace(self, horizon=int(N))


_TOP = {
    "scenario",
    "dynamics",
    "constraints",
    "sets",
    "mpc",
    "formation",
    "groups",
    "robots",
    "avoidance",
    "obstacles",
    "robot",
}
_KEYS = {
    "scenario": {"name", "description"},
    "dynamics": {"h", "A", "B"},
    "constraints": {"u_max", "e_max"},
    "sets": {"lam", "rho"},
    "mpc": {"horizon", "cost", "solver"},
    "formation": {"r", "r_min", "slot_offset_deg"},
    "avoidance": {"scheme", "slots", "planning", "commit", "roundabout"},
    "robot": {"model", "v_max", "omega_max", "radius", "offset"},
}
_OBSTACLE_KEYS = {"name", "polygon", "disc", "radius", "clearance", "velocity", "waypoints"}
_ROBOT_KEYS = {"id", "initial_error", "position", "Q", "R"}
_GROUP_KEYS = {"leader", "goal", "followers"}


def load_formation(path: str | Path) -> Formation:
    """Read and validate a formation TOML file.

    Raises
    ------
    FormationError
        With one line saying what is wrong and where (file and key).
    """
    return parse_formation(read_toml(path, FormationError, "formation file"), source=str(path))


def read_toml(path: str | Path, error: type[SegsetsError], what: str) -> dict[str, Any]:
    """Parse a TOML file, turning I/O and syntax errors into one line of ``error``.

    Parameters
    ----------
    path : str or Path
        The file (at most :data:`~segsets.limits.MAX_FILE_BYTES`).
    error : type of SegsetsError
        The error raised for an unreadable, oversized or malformed file.
    what : str
        What the file is, for the message (e.g. ``"formation file"``).
    """
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            # the size first: read(n) would allocate n bytes even for a 1 kB file
            size = os.fstat(fh.fileno()).st_size
            if size > MAX_FILE_BYTES:
                raw, too_big = b"", True
            else:
                raw = fh.read() if size else fh.read(MAX_FILE_BYTES + 1)
                too_big = len(raw) > MAX_FILE_BYTES
    except OSError as exc:
        raise error(f"{p}: cannot read the {what} ({exc.strerror})") from exc
    if too_big:
        raise error(
            f"{p}: the {what} is larger than {MAX_FILE_BYTES // 2**20} MiB; a "
            f"formation of 1000 robots is about 100 kB (see segsets.limits)"
        )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(
            f"{p}: the {what} is not UTF-8 text (byte {exc.start}: "
            f"{raw[exc.start : exc.start + 1]!r}); TOML files are UTF-8"
        ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{p}: malformed TOML: {str(exc)[:200]}") from None


def _num(
    where: str,
    x: Any,
    *,
    positive: bool = False,
    low: float | None = None,
    high: float | None = None,
    limit: float = MAX_MAGNITUDE,
) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise FormationError(f"{where}: expected a number, got {_short(x)}")
    try:
        v = float(x)
    except OverflowError:  # an integer beyond any float
        raise FormationError(f"{where}: expected a finite number, got {_short(x)}") from None
    if not math.isfinite(v):
        raise FormationError(f"{where}: expected a finite number, got {v}")
    if positive and v <= 0:
        raise FormationError(f"{where}: expected a positive number, got {v}")
    _magnitude(where, v, limit, positive_min=MIN_LENGTH if positive else None)
    if (low is not None and v < low) or (high is not None and v > high):
        raise FormationError(f"{where}: expected a number in [{low}, {high}], got {v}")
    return v


def _short(x: Any) -> str:
    text = repr(x)
    return text if len(text) <= 60 else text[:57] + "..."


def _magnitude(where: str, v: float, limit: float, *, positive_min: float | None = None) -> None:
    """:func:`segsets.limits.check_magnitude`, raised as a FormationError."""
    try:
        check_magnitude(where, v, limit=limit, positive_min=positive_min)
    except SegsetsError as exc:
        raise FormationError(str(exc)) from None


def _arr(
    where: str, x: Any, shape: tuple[int, ...] | None = None, *, limit: float = MAX_MAGNITUDE
) -> FloatArray:
    try:
        a = np.array(x, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise FormationError(f"{where}: expected numbers, got {_short(x)}") from None
    if a.dtype == object or not np.all(np.isfinite(a)):
        raise FormationError(f"{where}: expected finite numbers, got {_short(x)}")
    if shape is not None and a.shape != shape:
        raise FormationError(f"{where}: expected shape {shape}, got {a.shape}")
    if a.size:
        _magnitude(where, float(np.abs(a).max()), limit)
    return a


def _weight(where: str, x: Any, n: int, *, definite: bool) -> FloatArray:
    if isinstance(x, (int, float)) and not isinstance(x, bool):
        M = _num(where, x, limit=MAX_WEIGHT) * np.eye(n)
    else:
        M = _arr(where, x, (n, n), limit=MAX_WEIGHT)
    if not np.allclose(M, M.T, atol=MATRIX_TOL):
        raise FormationError(f"{where}: expected a symmetric matrix, got {M.tolist()}")
    ev = np.linalg.eigvalsh(M)
    if definite and ev.min() <= 0:
        raise FormationError(
            f"{where}: expected a positive definite matrix, got eigenvalues {ev.round(6).tolist()}"
        )
    if not definite and ev.min() < -MATRIX_TOL:
        raise FormationError(
            f"{where}: expected a positive semi-definite matrix, got "
            f"eigenvalues {ev.round(6).tolist()}"
        )
    return M


def _table(data: dict[str, Any], key: str, src: str, required: bool = True) -> dict[str, Any]:
    t = data.get(key)
    if t is None:
        if required:
            raise FormationError(f"{src}: missing table [{key}]")
        return {}
    if not isinstance(t, dict):
        raise FormationError(f"{src}: [{key}] must be a table, got {type(t).__name__}")
    check_keys(f"{src}: [{key}]", t, _KEYS[key], error=FormationError)
    return t


def _req(t: dict[str, Any], key: str, where: str) -> Any:
    if key not in t:
        raise FormationError(f"{where}: missing key '{key}'")
    return t[key]


def parse_formation(data: dict[str, Any], *, source: str = "<formation>") -> Formation:
    """Validate a parsed TOML document (see the module docstring for the schema)."""
    src = source
    if not isinstance(data, dict):
        raise FormationError(f"{src}: expected a TOML document")
    check_keys(src, data, _TOP, what="top-level key", error=FormationError)
    sc = _table(data, "scenario", src, required=False)
    dyn = _table(data, "dynamics", src)
    con = _table(data, "constraints", src)
    st = _table(data, "sets", src)
    mp = _table(data, "mpc", src)
    fm = _table(data, "formation", src)

    # dynamics
    h: float | None = None
    if "h" in dyn:
        if "A" in dyn or "B" in dyn:
            raise FormationError(f"{src}: [dynamics] give either h or A and B, not both")
        h = _num(f"{src}: dynamics.h", dyn["h"], positive=True)
        A, B = np.eye(2), h * np.eye(2)
    else:
        if "A" not in dyn or "B" not in dyn:
            raise FormationError(f"{src}: [dynamics] needs h, or both A and B")
        A = _arr(f"{src}: dynamics.A", dyn["A"])
        if A.ndim != 2 or A.shape[0] != A.shape[1]:
            raise FormationError(
                f"{src}: dynamics.A: expected a square matrix, got shape {A.shape}"
            )
        B = _arr(f"{src}: dynamics.B", dyn["B"])
        if B.ndim != 2 or B.shape[0] != A.shape[0]:
            raise FormationError(
                f"{src}: dynamics.B: expected shape ({A.shape[0]}, m), got {B.shape}"
            )
    n, m = A.shape[0], B.shape[1]
    if n != 2:
        raise FormationError(
            f"{src}: dynamics: robots move in the plane, so A must be 2×2 (positions), got {n}×{n}"
        )

    u_max = _num(
        f"{src}: constraints.u_max", _req(con, "u_max", f"{src}: [constraints]"), positive=True
    )
    step = float(np.abs(B).sum(axis=1).max()) * u_max  # largest ‖B u‖∞ over U
    _magnitude(f"{src}: constraints.u_max × dynamics", step, MAX_MAGNITUDE)
    em_raw = _req(con, "e_max", f"{src}: [constraints]")
    if isinstance(em_raw, list):
        e_max = _arr(f"{src}: constraints.e_max", em_raw, (n,))
    else:
        e_max = np.full(n, _num(f"{src}: constraints.e_max", em_raw))
    if np.any(e_max <= 0):
        raise FormationError(
            f"{src}: constraints.e_max: expected positive values, got {e_max.tolist()}"
        )
    system = LinearSystem(A, B, Polytope.cube(m, u_max), Polytope.box(-e_max, e_max))

    lam = _num(f"{src}: sets.lam", _req(st, "lam", f"{src}: [sets]"))
    if not 0 < lam <= 1:
        raise FormationError(f"{src}: sets.lam: expected a number in (0, 1], got {lam}")
    rho = _num(f"{src}: sets.rho", _req(st, "rho", f"{src}: [sets]"), positive=True)

    N_raw = _req(mp, "horizon", f"{src}: [mpc]")
    if isinstance(N_raw, bool) or not isinstance(N_raw, int) or N_raw < 1:
        raise FormationError(
            f"{src}: mpc.horizon: expected a positive integer, got {_short(N_raw)}"
        )
    try:
        check_horizon(N_raw, name=f"{src}: mpc.horizon")
    except SegsetsError as exc:
        raise FormationError(str(exc)) from None
    cost = mp.get("cost", "set")
    if cost not in ("set", "literal"):
        raise FormationError(f"{src}: mpc.cost: expected 'set' or 'literal', got {cost!r}")
    solver = mp.get("solver", DEFAULT_SOLVER)
    if not isinstance(solver, str) or solver not in SOLVERS:
        raise FormationError(
            f"{src}: mpc.solver: expected one of {', '.join(map(repr, SOLVERS))}, "
            f"got {_short(solver)}"
        )

    r = _num(f"{src}: formation.r", _req(fm, "r", f"{src}: [formation]"), positive=True)
    r_min = _num(f"{src}: formation.r_min", _req(fm, "r_min", f"{src}: [formation]"), positive=True)
    offset = math.radians(_num(f"{src}: formation.slot_offset_deg", fm.get("slot_offset_deg", 0.0)))

    # robots
    robots_raw = data.get("robots")
    if not isinstance(robots_raw, list) or not robots_raw:
        raise FormationError(f"{src}: expected at least one [[robots]] entry")
    specs: dict[int, dict[str, Any]] = {}
    for where, rt in _entries(robots_raw, f"{src}: robots", _ROBOT_KEYS):
        rid = _req(rt, "id", where)
        if isinstance(rid, bool) or not isinstance(rid, int):
            raise FormationError(f"{where}.id: expected an integer, got {rid!r}")
        if rid in specs:
            raise FormationError(f"{where}.id: duplicate robot id {rid}")
        has_e, has_x = "initial_error" in rt, "position" in rt
        if has_e == has_x:
            raise FormationError(f"{where}: give exactly one of initial_error or position")
        start = _arr(
            f"{where}.{'initial_error' if has_e else 'position'}",
            rt["initial_error" if has_e else "position"],
            (n,),
        )
        Q = _weight(f"{where}.Q", _req(rt, "Q", where), n, definite=False)
        R = _weight(f"{where}.R", _req(rt, "R", where), m, definite=True)
        specs[rid] = {"start": start, "is_error": has_e, "Q": Q, "R": R, "where": where}

    # groups
    groups_raw = data.get("groups")
    if not isinstance(groups_raw, list) or not groups_raw:
        raise FormationError(f"{src}: expected at least one [[groups]] entry")
    groups: list[Group] = []
    owner: dict[int, tuple[int, str]] = {}
    for g, (where, gt) in enumerate(_entries(groups_raw, f"{src}: groups", _GROUP_KEYS)):
        lead = _req(gt, "leader", where)
        goal = _arr(f"{where}.goal", _req(gt, "goal", where), (n,))
        fol = gt.get("followers", [])
        if not isinstance(fol, list) or any(
            isinstance(f, bool) or not isinstance(f, int) for f in fol
        ):
            raise FormationError(f"{where}.followers: expected a list of robot ids, got {fol!r}")
        for rid, role in [(lead, "leader"), *[(f, "follower") for f in fol]]:
            if rid not in specs:
                raise FormationError(f"{where}: robot {rid!r} is not defined in [[robots]]")
            if rid in owner:
                raise FormationError(
                    f"{where}: robot {rid} already belongs to group {owner[rid][0]}"
                )
            owner[rid] = (g, role)
        groups.append(Group(int(lead), goal, tuple(int(f) for f in fol)))
    missing = set(specs) - set(owner)
    if missing:
        raise FormationError(f"{src}: robot(s) {sorted(missing)} belong to no group")

    # starts, slots
    robots: list[RobotSpec] = []
    E = system.E
    for g, gr in enumerate(groups):
        s = specs[gr.leader]
        e0 = s["start"] if s["is_error"] else gr.goal - s["start"]
        x0 = gr.goal - e0
        _check_in_E(E, e0, s["where"])
        robots.append(
            RobotSpec(gr.leader, "leader", g, gr.leader, np.zeros(n), e0, x0, s["Q"], s["R"])
        )
        nf = len(gr.followers)
        if nf == 0:
            continue
        if nf >= 2 and 2 * r * math.sin(math.pi / nf) < r_min - LENGTH_TOL:
            raise FormationError(
                f"{src}: groups[{g}]: {nf} followers cannot sit at distance r = {r} from their "
                f"leader and {r_min} (r_min) apart: neighbouring slots are 2 r sin(π/{nf}) = "
                f"{2 * r * math.sin(math.pi / nf):.4g} apart; at most "
                f"{_max_followers(r, r_min)} fit"
            )
        if r < r_min - LENGTH_TOL:
            raise FormationError(
                f"{src}: formation.r = {r} is smaller than r_min = {r_min}: a "
                f"follower at its slot would collide with its leader"
            )
        slots = follower_slots(nf, r, offset=offset)
        e0s = []
        for f in gr.followers:
            sf = specs[f]
            e0s.append(sf["start"] if sf["is_error"] else x0 - sf["start"])
        C = np.array([[float(np.sum((e - sl) ** 2)) for sl in slots] for e in e0s])
        rows, cols = linear_sum_assignment(C)
        for i, j in zip(rows, cols):
            f = gr.followers[i]
            sf = specs[f]
            e0 = e0s[i]
            _check_in_E(E, e0, sf["where"])
            robots.append(
                RobotSpec(f, "follower", g, gr.leader, slots[j], e0, x0 - e0, sf["Q"], sf["R"])
            )
    robots.sort(key=lambda rb: rb.id)
    for rb in robots:
        if not E.contains(rb.e_s):
            raise FormationError(
                f"{src}: robot {rb.id}: its steady error {rb.e_s.tolist()} lies outside E"
            )
    av = _table(data, "avoidance", src, required=False)
    scheme = av.get("scheme", "safe")
    if scheme not in ("safe", "paper", "off"):
        raise FormationError(
            f"{src}: avoidance.scheme: expected 'safe', 'paper' or 'off', got {_short(scheme)}"
        )
    n_slots = _optional_int(av, "slots", 0, 256, f"{src}: avoidance")
    planning = as_choice(
        f"{src}: avoidance.planning",
        av.get("planning", "sequential"),
        ("sequential", "simultaneous"),
        error=FormationError,
    )
    commit = _optional_int(
        av, "commit", 1, MAX_HORIZON, f"{src}: avoidance", " (steps of a plan a robot commits to)"
    )
    roundabout = (
        _roundabout(av["roundabout"], n, f"{src}: avoidance.roundabout")
        if "roundabout" in av
        else "crowded"  # the default: open where many ways meet
    )
    obstacles = _obstacles(data.get("obstacles", []), src, h)
    robot = _robot(data, src)
    _check_obstacles(obstacles, robots, groups, rho, src)
    name = _text(f"{src}: scenario.name", sc.get("name", Path(source).stem), MAX_NAME)
    description = _text(f"{src}: scenario.description", sc.get("description", ""), MAX_DESCRIPTION)
    return Formation(
        name=name,
        description=description,
        system=system,
        h=h,
        u_max=u_max,
        e_max=e_max,
        lam=lam,
        rho=rho,
        horizon=int(N_raw),
        cost=cost,
        solver=solver,
        r=r,
        r_min=r_min,
        groups=tuple(groups),
        robots=tuple(robots),
        source=source,
        avoidance=str(scheme),
        avoidance_slots=n_slots,
        avoidance_planning=str(planning),
        avoidance_commit=commit,
        avoidance_roundabout=roundabout,
        obstacles=obstacles,
        robot_model=robot,
    )


def _robot(data: dict[str, Any], src: str) -> Any:
    """The ``[robot]`` table as a :class:`segsets.robots.RobotModel` (None without one)."""
    if "robot" not in data:
        return None
    from segsets.robots import DEFAULT_MODEL, resolve_model

    t = _table(data, "robot", src)
    name = t.get("model", DEFAULT_MODEL)
    if not isinstance(name, str):
        raise FormationError(f"{src}: robot.model: expected a model name, got {_short(name)}")
    ov = {k: _num(f"{src}: robot.{k}", v) for k, v in t.items() if k != "model"}
    try:
        return resolve_model(name, overrides=ov, where=f"{src}: robot.model")
    except SegsetsError as exc:
        raise FormationError(f"{src}: {exc}") from None


def _entries(raw: list[Any], where: str, allowed: set[str]) -> list[tuple[str, dict[str, Any]]]:
    """The tables of an array of tables, each checked for unknown keys: (where, table)."""
    out = []
    for i, t in enumerate(raw):
        w = f"{where}[{i}]"
        if not isinstance(t, dict):
            raise FormationError(f"{w}: expected a table")
        check_keys(w, t, allowed, error=FormationError)
        out.append((w, t))
    return out


def _obstacles(raw: Any, src: str, h: float | None) -> tuple[Any, ...]:
    """The ``[[obstacles]]`` entries as :class:`segsets.avoidance.Obstacle` (times in steps)."""
    from segsets.avoidance import Obstacle

    if not isinstance(raw, list):
        raise FormationError(f"{src}: obstacles: expected [[obstacles]] tables")
    out = []
    for o, (where, ob) in enumerate(_entries(raw, f"{src}: obstacles", _OBSTACLE_KEYS)):
        name = _text(f"{where}.name", ob.get("name", f"obstacle {o + 1}"), MAX_NAME)
        cl = _num(f"{where}.clearance", _req(ob, "clearance", where), positive=True)
        if ("polygon" in ob) == ("disc" in ob):
            raise FormationError(f"{where}: give exactly one of polygon or disc")
        if "velocity" in ob and "waypoints" in ob:
            raise FormationError(f"{where}: give velocity or waypoints, not both")
        if ("velocity" in ob or "waypoints" in ob) and h is None:
            raise FormationError(
                f"{where}: a moving obstacle's times are in seconds, which "
                f"needs dynamics.h (the sampling time)"
            )
        if "polygon" in ob:
            V = _arr(f"{where}.polygon", ob["polygon"])
            if V.ndim != 2 or V.shape[1] != 2 or len(V) < 3:
                raise FormationError(
                    f"{where}.polygon: expected at least 3 points [x, y], got shape {V.shape}"
                )
            ref = V.mean(axis=0)
        else:
            ref = _arr(f"{where}.disc", ob["disc"], (2,))
            radius = _num(f"{where}.radius", _req(ob, "radius", where), positive=True)
        wp = None
        if "velocity" in ob:
            v = _arr(f"{where}.velocity", ob["velocity"], (2,))
            assert h is not None  # a moving obstacle without h was refused above
            # (t in steps): the reference point moves by h·v per step, far past any run
            T = 10 * MAX_HORIZON
            wp = np.array([[0.0, *ref], [float(T), *(ref + T * h * v)]])
        elif "waypoints" in ob:
            W = _arr(f"{where}.waypoints", ob["waypoints"])
            if W.ndim != 2 or W.shape[1] != 3 or len(W) < 1:
                raise FormationError(
                    f"{where}.waypoints: expected rows [t, x, y], got shape {W.shape}"
                )
            assert h is not None  # a moving obstacle without h was refused above
            W = W.copy()
            W[:, 0] = W[:, 0] / h
            wp = W
        try:
            if "polygon" in ob:  # waypoints move its reference point, the vertices' mean
                out.append(Obstacle.polygon(V, clearance=cl, name=name, waypoints=wp))
            else:
                out.append(Obstacle.disc(ref, radius, clearance=cl, name=name, waypoints=wp))
        except SegsetsError as exc:
            raise FormationError(f"{where}: {exc}") from None
    return tuple(out)


def target_region(
    goal: ArrayLike, e_s: ArrayLike, role: str, rho: float
) -> tuple[FloatArray, float]:
    """A box that holds every position where a robot can end in Ω_e: ``(centre, half-width)``.

    Ω̃_e lies in the ρ-box (Remark 1, :func:`segsets.sets.small_lambda_cis`), so a leader
    ends in ``x_s − Ω_e``, within ρ of ``x_s`` per axis, and a follower, at ``x_leader − e``
    with both errors in their Ω_e, within 2ρ of ``x_s − e_s`` per axis.

    Parameters
    ----------
    goal : array_like (d,)
        The group's goal ``x_s``.
    e_s : array_like (d,)
        The robot's steady error (0 for a leader).
    role : {"leader", "follower"}
    rho : float
        The sets' ρ.
    """
    centre = np.asarray(goal, dtype=float) - np.asarray(e_s, dtype=float)
    return centre, (rho if role == "leader" else 2.0 * rho)


def target_gap(r_min: float, rho: float, *, d: int = 2) -> float:
    """A distance between two robots' target centres that keeps every pair of their
    possible final positions ``>= r_min`` apart, whatever their roles: ``r_min + 4√d ρ``
    (each ends within ``2√d ρ`` of its centre, :func:`target_region`). Random formations
    (``benchmarks/avoidance.py``, the robot tests) are drawn with it.

    Parameters
    ----------
    r_min : float
        The distance every pair keeps.
    rho : float
        The sets' ρ.
    d : int, keyword-only
        The position dimension.

    Examples
    --------
    >>> round(target_gap(0.4, 0.1), 6)
    0.965685
    """
    return r_min + 4.0 * math.sqrt(d) * rho


class TargetConflictWarning(UserWarning):
    """Warned by :func:`segsets.sim.simulate` under the safe scheme for a formation with a
    :class:`TargetConflict` (the first one, and how many there are)."""


@dataclass(frozen=True)
class TargetConflict:
    """Two robots of different groups whose target regions (:func:`target_region`) come
    closer than r_min: some final configuration has them closer than r_min, so a scheme
    that keeps r_min (``avoidance = "safe"``) need not converge.

    Attributes
    ----------
    a, b : int
        Robot ids.
    gap : float
        The distance between their target boxes (0 when they overlap).
    """

    a: int
    b: int
    gap: float

    def describe(self, r_min: float) -> str:
        return (
            f"robots {self.a} and {self.b} (different groups) have target regions "
            f"{self.gap:.3g} apart, closer than r_min = {r_min:g}: they may end closer than "
            f"r_min, and a scheme that keeps r_min (safe) may not converge"
        )


def target_conflicts(formation: Formation) -> list[TargetConflict]:
    """The pairs of robots of different groups whose target regions come closer than
    ``r_min`` (box distance, :func:`target_region`), closest first."""
    goal = {g.leader: np.asarray(g.goal, dtype=float) for g in formation.groups}
    boxes = [
        (rb, *target_region(goal[rb.leader], rb.e_s, rb.role, formation.rho))
        for rb in formation.robots
    ]
    if not boxes:
        return []
    C = np.array([b[1] for b in boxes])
    H = np.array([b[2] for b in boxes])
    G = np.array([b[0].group for b in boxes])
    from scipy.spatial import cKDTree

    # two boxes closer than r_min have centres closer than r_min + the two half-diagonals
    reach = formation.r_min + 2.0 * math.sqrt(C.shape[1]) * float(H.max())
    out = []
    for i, j in sorted(cKDTree(C).query_pairs(reach)):
        if G[i] == G[j]:
            continue
        gap = float(np.linalg.norm(np.maximum(np.abs(C[i] - C[j]) - H[i] - H[j], 0.0)))
        if gap < formation.r_min:
            a, b = sorted((boxes[i][0].id, boxes[j][0].id))
            out.append(TargetConflict(a, b, gap))
    return sorted(out, key=lambda c: (c.gap, c.a, c.b))


def _check_obstacles(
    obstacles: tuple[Any, ...], robots: list[RobotSpec], groups: list[Group], rho: float, src: str
) -> None:
    """A start within an obstacle's clearance, or a target region it covers, is refused."""
    for ob in obstacles:
        for rb in robots:
            d = ob.distance(rb.x0, 0.0)
            if d < ob.clearance:
                raise FormationError(
                    f"{src}: robot {rb.id} starts {d:.4g} from obstacle "
                    f"{ob.name!r}, closer than its clearance {ob.clearance:g}"
                )
        if ob.moving:
            continue
        for rb in robots:
            centre, half = target_region(groups[rb.group].goal, rb.e_s, rb.role, rho)
            corners = centre + half * np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]])
            if all(ob.distance(c, 0.0) < ob.clearance for c in corners):
                raise FormationError(
                    f"{src}: obstacle {ob.name!r} (with its clearance "
                    f"{ob.clearance:g}) covers robot {rb.id}'s whole target "
                    f"region around {centre.round(6).tolist()}: Ω_e is "
                    f"unreachable"
                )


def _optional_int(
    table: dict[str, Any], key: str, lo: int, hi: int, where: str, what: str = ""
) -> int | None:
    """``table[key]``: absent (None) or an integer in ``[lo, hi]`` (a bool is refused)."""
    v = table.get(key)
    if v is not None and (isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi):
        raise FormationError(
            f"{where}.{key}: expected an integer in [{lo}, {hi}]{what}, got {_short(v)}"
        )
    return v


def _roundabout(v: Any, n: int, where: str) -> str | tuple[float, float] | None:
    """A given ``[avoidance] roundabout``: false (None), "auto", "crowded", or a centre
    ``[x, y]``."""
    if v is None or v is False:
        return None
    if n != 2:
        raise FormationError(f"{where}: a roundabout needs 2-D positions (this system has {n})")
    if v in ("auto", "crowded"):
        return str(v)
    if isinstance(v, (list, tuple)) and not any(isinstance(t, bool) for t in v):
        c = _arr(where, v, (2,))
        return (float(c[0]), float(c[1]))
    raise FormationError(
        f'{where}: expected "auto", "crowded", false or a centre [x, y], got {_short(v)}'
    )


def _text(where: str, x: Any, limit: int) -> str:
    if not isinstance(x, str):
        raise FormationError(f"{where}: expected a string, got {_short(x)}")
    if len(x) > limit:
        raise FormationError(
            f"{where}: {len(x)} characters exceed the limit {limit} (it is "
            f"printed in titles and headers; see segsets.limits)"
        )
    return x


def follower_slots(nf: int, r: float, *, offset: float = 0.0) -> FloatArray:
    """The steady errors of a group's ``nf`` follower slots, ``r (cos θ_j, sin θ_j)`` with
    ``θ_j = offset + 2π j / nf`` (the module docstring); a follower at slot ``j`` sits at
    ``x_leader − e_s``.

    Parameters
    ----------
    nf : int
        Number of followers.
    r : float
        Distance of a slot from the leader.
    offset : float, keyword-only
        ``θ_0`` in radians (``[formation] slot_offset_deg``, converted).

    Examples
    --------
    >>> follower_slots(2, 0.5).tolist()
    [[0.5, 0.0], [-0.5, 0.0]]
    """
    th = offset + 2 * math.pi * np.arange(nf) / nf
    slots = r * np.column_stack([np.cos(th), np.sin(th)])
    slots[np.abs(slots) < SLOT_ZERO * r] = 0.0  # cos(π/2) is 6e-17, not 0
    return slots


def _max_followers(r: float, r_min: float) -> int:
    if r_min > 2 * r:
        return 1
    return max(1, int(math.floor(math.pi / math.asin(min(1.0, r_min / (2 * r))) + FLOOR_SLACK)))


def _check_in_E(E: Polytope, e0: FloatArray, where: str) -> None:
    if not E.contains(e0):
        raise FormationError(
            f"{where}: initial error {e0.tolist()} lies outside the error set E (constraints.e_max)"
        )

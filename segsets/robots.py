r"""Differential-drive robots under segsets' point-model MPC: kinematics, limits, margins.

The MPC of segsets plans single-integrator velocities ``u`` for points in the plane
(``x⁺ = x + h u``). A differential-drive robot (a TurtleBot3) cannot move sideways: its
pose ``(c, θ)`` (axle centre ``c``, heading ``θ``) obeys the unicycle model
``ċ = v (cos θ, sin θ)``, ``θ̇ = ω``. This module makes the robot carry a point that *is*
a single integrator, bounds what the robot's limits and body add, and folds that into the
formation the MPC is told.

The look-ahead point
--------------------
The controlled point is ``p = c + d (cos θ, sin θ)``, a distance ``d > 0`` (the *offset*)
ahead of the axle on the robot's axis. Its velocity is ``ṗ = R(θ) (v, d ω)``, with
``R(θ)`` the rotation by ``θ``, an invertible map of ``(v, ω)`` for ``d > 0``: this is the
input–output linearisation of the unicycle about a point off the wheel axle (Siciliano,
Sciavicco, Villani, Oriolo, *Robotics: Modelling, Planning and Control*, Springer 2009,
§11.6.2, "input/output linearization" with the point B at distance b along the sagittal
axis; the same point is the "near-identity diffeomorphism" of Lawton, Beard and Young,
IEEE Trans. Robot. Autom. 19(6), 2003, in formations). Applied *continuously*,
``(v, ω) = (u·(cos θ, sin θ), u·(−sin θ, cos θ)/d)`` makes ``ṗ = u`` exactly.

A robot is commanded at discrete times, with ``(v, ω)`` held for a step ``h`` (a
zero-order hold), and then the continuous law is only approximate. This module uses the
**exact discrete inverse** instead (derived here; :func:`command`): with ``(v, ω)``
constant over ``[0, h]`` the robot drives an arc of angle ``a = ω h`` and length
``L = v h``, and the point's displacement, in the frame of the robot at the start, is

    Δ = 2 sin(a/2) · R(a/2) · (L / a, d)                         (arc of the point)

(the centre's chord ``L·sinc(a/2)`` along the mid-angle ``a/2``, plus the turn of the
offset). Solving for a given displacement ``Δ = h R(θ)ᵀ u`` gives, in closed form,

    a = 2 atan2(Δ_y, Δ_x + 2d),     L = (Δ_x cos(a/2) + Δ_y sin(a/2)) / sinc(a/2),

so the point lands **exactly** at ``p + h u`` at the end of the step: the sampled
look-ahead points obey segsets' model ``x⁺ = x + h u`` with no discretisation error.

Limits
------
``|v| <= v_max`` and ``|ω| <= ω_max``. With ``D = h‖u‖₂ < 2d`` the angle ``|a|/2`` is at
most ``α = asin(D / 2d)`` (the angle under which a disc of radius ``D`` is seen from
``2d``), and ``|L| <= D / sinc(α) = 2dα``. So the limits cannot bind while
``α <= min(ω_max h/2, v_max h/(2d), π/2)``, i.e. while ``‖u‖₂`` is at most the **speed
budget** (:func:`speed_budget`)

    s = (2d / h) · sin(min(ω_max h / 2, v_max h / (2d), π/2))

(→ ``min(v_max, d ω_max)`` as ``h → 0``, the continuous law's condition). A command above
the budget is scaled down along its arc (:func:`command` reports it; a plant counts it).

Between samples the point leaves the straight segment from ``p`` to ``p + hu`` by at
most ``ε = d α_max² / √2`` (:func:`between_samples_deviation`; the second derivative of
the point is ``ω R'(θ)(v, dω)``, of norm ``<= 4√2 d α²/h²``, and linear interpolation of a
curve with ``‖p̈‖ <= M`` errs by at most ``M h²/8``).

The guarantee (:func:`fold`)
----------------------------
What the MPC is told (``U`` and ``r_min``, and ``r`` for followers) is changed so that

1. **no limit binds**: every applied velocity of the point model stays in the budget.
   A leader applies ``u = −u_e`` with ``‖u_e‖∞ <= ū``, so ``‖u‖₂ <= √2 ū``; a follower
   applies its leader's velocity minus its own ``u_e``, ``‖u‖₂ <= 2√2 ū``. So
   ``ū' = min(ū, s/(2√2))`` (``s/√2`` when there are no followers). Then the sampled
   look-ahead points follow the point model **exactly**, and every point-model result of
   segsets holds for them verbatim: the Θ_N feasibility and finite-time convergence of
   the MPC (Theorem 1, corrected), and the safe scheme's separation ``>= r_min'`` at every
   sample (:mod:`segsets.avoidance`);
2. **the bodies never touch**: a body is a disc of radius ``R_b`` (the footprint radius)
   around the axle centre, so it lies in the disc of radius ``R_b + d`` around the
   look-ahead point. Two points ``>= r_min'`` apart at both ends of a step, each moving
   ``<= δ = h s`` (:func:`segsets.avoidance.between_samples`), stay ``>= √(r_min'² − δ²)``
   apart on the straight segments, so ``>= √(r_min'² − δ²) − 2ε`` on the arcs. Hence
   ``r_min' = max(r_min, √((2(R_b + d) + 2ε + g)² + δ²))`` with a gap ``g`` keeps the
   bodies ``>= g`` apart at **all** times;
3. **the formation is still reachable**: a follower in Ω_e is at least ``r − √2 ρ`` from
   its leader (Ω_e lies in the ρ-box around its slot), so ``r' = max(r, r_min' + √2 ρ)``
   keeps the terminal set compatible with the pair margin.

Assumptions: the unicycle model without slip; the command reaches the robot at the
sampling instant (zero latency, as with the paper's central computer) and is held for the
step; positions of the look-ahead point are measured exactly (noise is the point model's
``--noise``); relocations keep pairs ``>= r_min'`` apart (a relocation is a teleport the
controller cannot prevent). Under these the guarantee is exact; what IR-SIM adds (Euler
sub-steps) is bounded in :mod:`segsets.irsim_plant` and tested there.

Examples
--------
>>> m = MODELS["turtlebot3-waffle-pi"]
>>> round(speed_budget(m, 0.2), 4)
0.2586
>>> pose = np.array([[0.0, 0.0, 0.0]])
>>> vw, scale = command(pose, np.array([[0.1, 0.1]]), h=0.2, offset=m.offset)
>>> p1 = look_ahead(advance_pose(pose, vw, 0.2), m.offset)
>>> bool(np.allclose(p1, look_ahead(pose, m.offset) + 0.2 * np.array([0.1, 0.1])))
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from segsets.errors import ParameterError
from segsets.tolerance import GEOM_TOL, LIMIT_SLACK, UNIT_ENTRY_TOL

__all__ = [
    "BODY_GAP",
    "DEFAULT_MODEL",
    "MODELS",
    "Fold",
    "KinematicPlant",
    "Plant",
    "RobotModel",
    "advance_pose",
    "between_samples_deviation",
    "body_centre",
    "command",
    "fold",
    "fold_formation",
    "initial_poses",
    "look_ahead",
    "min_body_gap",
    "resolve_model",
    "speed_budget",
    "start_targets",
]

FloatArray = NDArray[np.float64]

#: Gap kept between two robot bodies at all times by :func:`fold` (metres): a design
#: margin, not a numerical tolerance.
BODY_GAP: float = 0.01


def min_body_gap(poses: ArrayLike, radius: float) -> float:
    """Least gap between two body discs of ``radius`` over logged poses (negative: overlap).

    ``poses`` has shape ``(T + 1, n, 3)`` (x, y, θ of the axle centres); ``inf`` for one robot.
    """
    P = np.asarray(poses, dtype=float)
    if P.shape[1] < 2:
        return math.inf
    C = P[:, :, :2]
    d = np.linalg.norm(C[:, :, None, :] - C[:, None, :, :], axis=-1)
    iu = np.triu_indices(P.shape[1], 1)
    return float(d[:, iu[0], iu[1]].min() - 2 * radius)


@dataclass(frozen=True)
class RobotModel:
    """A differential-drive robot: limits, footprint and the look-ahead offset.

    Attributes
    ----------
    name : str
    v_max : float
        Largest linear speed ``|v|`` (m/s).
    omega_max : float
        Largest angular speed ``|ω|`` (rad/s).
    radius : float
        Footprint radius (m): the body lies in the disc of this radius around the axle centre.
    offset : float
        Look-ahead distance ``d > 0`` (m) of the controlled point ahead of the axle.
    """

    name: str
    v_max: float
    omega_max: float
    radius: float
    offset: float

    def __post_init__(self) -> None:
        for key in ("v_max", "omega_max", "offset"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ParameterError(f"robot.{key}: expected a finite number > 0, got {v!r}")
            if v <= 0:
                raise ParameterError(f"robot.{key}: expected a number > 0, got {v!r}")
        r = self.radius
        if isinstance(r, bool) or not isinstance(r, int | float) or not math.isfinite(r) or r < 0:
            raise ParameterError(f"robot.radius: expected a finite number >= 0, got {r!r}")
        if self.v_max > 1e3 or self.omega_max > 1e3 or self.offset > 1e3 or r > 1e3:
            raise ParameterError(
                f"robot {self.name!r}: limits above 1e3 (m/s, rad/s, m) are not a robot "
                f"(v_max {self.v_max}, omega_max {self.omega_max}, offset {self.offset}, "
                f"radius {r})"
            )


def _waffle_pi() -> RobotModel:
    # ROBOTIS e-Manual, TurtleBot3 specifications: Waffle Pi max translational velocity
    # 0.26 m/s, max rotational velocity 1.82 rad/s (104.27 deg/s), size 281 x 306 mm
    # (half-width 0.153 m): footprint radius 0.15 m as the task states. Offset: where the
    # two limits meet, d = v_max / omega_max, so the speed budget is (almost) all of v_max.
    return RobotModel("turtlebot3-waffle-pi", 0.26, 1.82, 0.15, round(0.26 / 1.82, 4))


#: Built-in models (``--robot NAME``); a formation file may give its own in ``[robot]``.
MODELS: dict[str, RobotModel] = {"turtlebot3-waffle-pi": _waffle_pi()}

DEFAULT_MODEL = "turtlebot3-waffle-pi"


def resolve_model(
    name: str, *, overrides: dict[str, Any] | None = None, where: str = "--robot"
) -> RobotModel:
    """The model ``name`` (a key of :data:`MODELS`, or ``"custom"``), with ``overrides``.

    ``overrides`` are the keys of a formation's ``[robot]`` table other than ``model``
    (``v_max``, ``omega_max``, ``radius``, ``offset``); ``"custom"`` needs all four.

    Parameters
    ----------
    name : str
        A key of :data:`MODELS` (e.g. ``"turtlebot3-waffle-pi"``) or ``"custom"``.
    overrides : dict, keyword-only, optional
        Values replacing the model's: ``v_max`` (m/s), ``omega_max`` (rad/s), ``radius``
        (m), ``offset`` (look-ahead distance ``d``, m); default None: none.
    where : str, keyword-only
        The argument an unknown ``name`` is reported under (default ``"--robot"``).

    Returns
    -------
    RobotModel

    Raises
    ------
    ParameterError
        An unknown model name, a missing value of a custom model, or a nonsense limit.
    """
    ov = dict(overrides or {})
    fields = ("v_max", "omega_max", "radius", "offset")
    unknown = set(ov) - set(fields)
    if unknown:
        raise ParameterError(f"robot: unknown key(s) {sorted(unknown)}; allowed: {list(fields)}")
    if name == "custom":
        missing = [f for f in fields if f not in ov]
        if missing:
            raise ParameterError(f"robot: model 'custom' needs {missing}")
        return RobotModel("custom", *(ov[f] for f in fields))
    if name not in MODELS:
        raise ParameterError(
            f"{where}: unknown robot model {name!r}; known: {sorted(MODELS)} or 'custom' "
            f"(a [robot] table with v_max, omega_max, radius, offset)"
        )
    base = MODELS[name]
    vals = {f: ov.get(f, getattr(base, f)) for f in fields}
    return RobotModel(base.name, **vals)


# ----------------------------------------------------------------------- kinematics


def _poses(poses: Any) -> FloatArray:
    P = np.asarray(poses, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or not np.isfinite(P).all():
        raise ParameterError(f"poses: expected a finite (n, 3) array of (x, y, θ), got {P.shape}")
    return P


def look_ahead(poses: Any, offset: float) -> FloatArray:
    """The controlled points ``c + d (cos θ, sin θ)`` of poses ``(n, 3)``."""
    P = _poses(poses)
    return P[:, :2] + offset * np.column_stack([np.cos(P[:, 2]), np.sin(P[:, 2])])


def body_centre(points: Any, headings: Any, offset: float) -> FloatArray:
    """Axle centres of robots whose look-ahead points are ``points`` (the inverse map).

    Parameters
    ----------
    points : array_like, shape (n, 2)
        The look-ahead points (m).
    headings : array_like, shape (n,)
        Each robot's heading θ (rad).
    offset : float
        Look-ahead distance ``d`` (m).

    Returns
    -------
    ndarray, shape (n, 2)
        ``points − d (cos θ, sin θ)``.
    """
    X, th = np.asarray(points, dtype=float), np.asarray(headings, dtype=float)
    return X - offset * np.column_stack([np.cos(th), np.sin(th)])


def _sinc_half(a: FloatArray) -> FloatArray:
    """``sin(a/2) / (a/2)``, 1 at 0."""
    return np.sinc(a / (2.0 * np.pi))


def advance_pose(poses: Any, vw: Any, t: float) -> FloatArray:
    """Poses after ``t`` seconds of constant ``(v, ω)`` per robot (the exact unicycle arc).

    Parameters
    ----------
    poses : array_like, shape (n, 3)
        ``(x, y, θ)`` of each axle centre (m, m, rad).
    vw : array_like, shape (n, 2)
        Linear velocity ``v`` (m/s) and turn rate ``ω`` (rad/s) of each robot, held for ``t``.
    t : float
        Duration (s).

    Returns
    -------
    ndarray, shape (n, 3)
        The poses at the end of the arcs (headings not wrapped).
    """
    P = _poses(poses)
    V = np.asarray(vw, dtype=float).reshape(-1, 2)
    th = P[:, 2]
    a = V[:, 1] * t
    L = V[:, 0] * t
    # centre: chord L·sinc(a/2) along the mid-angle θ + a/2
    chord = L * _sinc_half(a)
    mid = th + a / 2.0
    out = P.copy()
    out[:, 0] += chord * np.cos(mid)
    out[:, 1] += chord * np.sin(mid)
    out[:, 2] = th + a
    return out


def command(
    poses: Any,
    u: Any,
    *,
    h: float,
    offset: float,
    v_max: float = math.inf,
    omega_max: float = math.inf,
) -> tuple[FloatArray, FloatArray]:
    """``(v, ω)`` per robot, held for ``h``, that moves each look-ahead point by ``h u``.

    The exact discrete inverse of the module docstring. A command over a limit is scaled
    down (``v`` and ``ω`` by one factor: the same arc, shorter).

    Parameters
    ----------
    poses : array (n, 3)
        ``(x, y, θ)`` of each axle centre.
    u : array (n, 2)
        Desired velocity of each look-ahead point over the step.
    h : float
        Step (s), > 0.
    offset : float
        Look-ahead distance ``d`` (m), > 0.
    v_max, omega_max : float
        Limits (default none).

    Returns
    -------
    vw : array (n, 2)
    scale : array (n,)
        1 where no limit bound; the factor applied otherwise.
    """
    if not (isinstance(h, int | float) and math.isfinite(h) and h > 0):
        raise ParameterError(f"h: expected a number > 0, got {h!r}")
    if not (isinstance(offset, int | float) and math.isfinite(offset) and offset > 0):
        raise ParameterError(f"offset: expected a number > 0, got {offset!r}")
    P = _poses(poses)
    U = np.asarray(u, dtype=float).reshape(-1, 2)
    if U.shape[0] != P.shape[0] or not np.isfinite(U).all():
        raise ParameterError(f"u: expected a finite ({P.shape[0]}, 2) array, got {U.shape}")
    c, s = np.cos(P[:, 2]), np.sin(P[:, 2])
    dx = h * (c * U[:, 0] + s * U[:, 1])  # displacement in the robot's frame
    dy = h * (-s * U[:, 0] + c * U[:, 1])
    a = 2.0 * np.arctan2(dy, dx + 2.0 * offset)
    L = (dx * np.cos(a / 2.0) + dy * np.sin(a / 2.0)) / _sinc_half(a)
    v, w = L / h, a / h
    av, aw = np.abs(v), np.abs(w)
    # only commands over a limit are divided (a tiny |v| must not overflow v_max / |v|)
    sv = np.where(av > v_max, v_max / np.where(av > v_max, av, 1.0), 1.0)
    sw = np.where(aw > omega_max, omega_max / np.where(aw > omega_max, aw, 1.0), 1.0)
    scale = np.minimum(sv, sw)
    return np.column_stack([v * scale, w * scale]), scale


def _alpha_max(model: RobotModel, h: float) -> float:
    d = model.offset
    return min(model.omega_max * h / 2.0, model.v_max * h / (2.0 * d), math.pi / 2.0)


def speed_budget(model: RobotModel, h: float) -> float:
    """The largest ``‖u‖₂`` that :func:`command` meets within the limits, at step ``h``."""
    if not (isinstance(h, int | float) and math.isfinite(h) and h > 0):
        raise ParameterError(f"h: expected a number > 0, got {h!r}")
    return 2.0 * model.offset / h * math.sin(_alpha_max(model, h))


def between_samples_deviation(model: RobotModel, h: float) -> float:
    """Bound on how far a point leaves its straight segment within a step in the budget."""
    return model.offset * _alpha_max(model, h) ** 2 / math.sqrt(2.0)


def initial_poses(points: Any, targets: Any, offset: float) -> FloatArray:
    """Poses whose look-ahead points are ``points``, each facing its ``targets`` row.

    The paper prints no headings; this module's choice: every robot starts facing the
    point it first heads for (heading 0 when it is already there).

    Parameters
    ----------
    points : array_like, shape (n, 2)
        The look-ahead points (the controlled points' starts, m).
    targets : array_like, shape (n, 2)
        The point each robot faces (e.g. :func:`start_targets`).
    offset : float
        Look-ahead distance ``d`` (m).

    Returns
    -------
    ndarray, shape (n, 3)
        ``(x, y, θ)`` of each axle centre.
    """
    X, T = np.asarray(points, dtype=float), np.asarray(targets, dtype=float)
    d = T - X
    th = np.where(np.hypot(d[:, 0], d[:, 1]) > GEOM_TOL, np.arctan2(d[:, 1], d[:, 0]), 0.0)
    return np.column_stack([body_centre(X, th, offset), th])


# ----------------------------------------------------------------------- the fold


@dataclass(frozen=True)
class Fold:
    """What the MPC is told for a robot model at step ``h`` (see the module docstring).

    Attributes
    ----------
    model : RobotModel
    h : float
    speed : float
        Speed budget ``s`` (:func:`speed_budget`).
    factor : float
        ``‖u‖₂ <= factor · ū`` for every applied velocity (``2√2`` with followers, else ``√2``).
    u_max, r_min, r : float
        The folded ``ū'``, ``r_min'``, ``r'``.
    file_u_max, file_r_min, file_r : float
        The formation's values.
    step_length : float
        ``δ = h s``, the longest step of a point.
    deviation : float
        ``ε`` (:func:`between_samples_deviation`).
    body_clearance : float
        The guaranteed least gap between two bodies at all times (``>= BODY_GAP``).
    """

    model: RobotModel
    h: float
    speed: float
    factor: float
    u_max: float
    r_min: float
    r: float
    file_u_max: float
    file_r_min: float
    file_r: float
    step_length: float
    deviation: float
    body_clearance: float

    def lines(self) -> list[str]:
        """Human-readable lines: the limits, the budget, and each change."""
        m = self.model
        return [
            f"robot {m.name}: |v| <= {m.v_max:g} m/s, |ω| <= {m.omega_max:g} rad/s, "
            f"footprint radius {m.radius:g} m, look-ahead offset d = {m.offset:g} m",
            f"  speed budget at h = {self.h:g} s: ‖u‖₂ <= s = {self.speed:.4f} m/s "
            f"(exact discrete look-ahead inverse, no limit binds below it)",
            f"  U: ‖u_e‖∞ <= {self.file_u_max:g} -> {self.u_max:.4f} "
            f"(= s / {self.factor:.4f}: applied ‖u‖₂ <= {self.factor:.4f}·ū)",
            f"  r_min: {self.file_r_min:g} -> {self.r_min:.4f} (bodies within R_b + d = "
            f"{m.radius + m.offset:.4f} of their points, step δ = {self.step_length:.4f}, "
            f"arc deviation ε = {self.deviation:.2e}, gap {BODY_GAP:g})",
            f"  r: {self.file_r:g} -> {self.r:.4f} (a follower in Ω_e is >= r − √2ρ from its "
            f"leader)",
        ]

    def to_dict(self) -> dict[str, Any]:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "model"}
        d["model"] = dict(self.model.__dict__)
        return d


def fold(
    model: RobotModel,
    *,
    h: float,
    u_max: float,
    r_min: float,
    r: float,
    rho: float,
    followers: bool = True,
) -> Fold:
    """The formation values for ``model`` that keep the guarantee of the module docstring.

    Parameters
    ----------
    model : RobotModel
    h : float
        Sampling time (s).
    u_max, r_min, r, rho : float
        The formation's ``ū``, ``r_min``, ``r`` and ``ρ``.
    followers : bool
        Whether any robot is a follower (its applied velocity adds its leader's).
    """
    s = speed_budget(model, h)
    factor = 2.0 * math.sqrt(2.0) if followers else math.sqrt(2.0)
    u_new = min(float(u_max), s / factor)
    step = h * s
    eps = between_samples_deviation(model, h)
    need = 2.0 * (model.radius + model.offset) + 2.0 * eps + BODY_GAP
    r_min_new = max(float(r_min), math.sqrt(need**2 + step**2))
    r_new = max(float(r), r_min_new + math.sqrt(2.0) * float(rho))
    clearance = math.sqrt(r_min_new**2 - step**2) - 2.0 * eps - 2.0 * (model.radius + model.offset)
    return Fold(
        model, float(h), s, factor, u_new, r_min_new, r_new, float(u_max), float(r_min),
        float(r), step, eps, clearance,
    )  # fmt: skip


def fold_formation(formation: Any, *, model: RobotModel | None = None) -> tuple[Any, Fold]:
    """The formation the MPC is told for ``model`` (default: the file's ``[robot]``).

    ``U``, ``r_min`` and ``r`` become :func:`fold`'s; the followers' slots keep their
    directions and take the new ``r`` (the slot matching does not depend on ``r``).

    Raises
    ------
    ParameterError
        No model and no ``[robot]`` table, or a formation without ``h`` (the point model
        ``A = I, B = hI`` is what the look-ahead point realises).
    """
    from dataclasses import replace

    from segsets.formation import Formation
    from segsets.polytope import Polytope
    from segsets.sets import LinearSystem

    if not isinstance(formation, Formation):
        raise ParameterError(f"formation: expected a Formation, got {type(formation).__name__}")
    mdl = model if model is not None else formation.robot_model
    if mdl is None:
        mdl = MODELS[DEFAULT_MODEL]
    if not isinstance(mdl, RobotModel):
        raise ParameterError(f"model: expected a RobotModel, got {type(mdl).__name__}")
    if formation.h is None:
        raise ParameterError(
            "formation: a robot run needs [dynamics] h (the point model x⁺ = x + h u)"
        )
    has_f = any(rb.role == "follower" for rb in formation.robots)
    f = fold(
        mdl,
        h=formation.h,
        u_max=formation.u_max,
        r_min=formation.r_min,
        r=formation.r,
        rho=formation.rho,
        followers=has_f,
    )
    sys_ = formation.system
    system = LinearSystem(sys_.A, sys_.B, Polytope.cube(sys_.m, f.u_max), sys_.E)
    scale = f.r / formation.r
    robots = tuple(replace(rb, e_s=np.asarray(rb.e_s) * scale) for rb in formation.robots)
    out = replace(
        formation,
        system=system,
        u_max=f.u_max,
        r_min=f.r_min,
        r=f.r,
        robots=robots,
        robot_model=mdl,
    )
    return out, f


def start_targets(formation: Any) -> FloatArray:
    """Where each robot first heads: its goal (a leader) or its slot behind its leader's
    start (a follower), ``x_d[0] − e_s`` — the headings :func:`initial_poses` faces."""
    x0 = {rb.id: np.asarray(rb.x0, dtype=float) for rb in formation.robots}
    goals = [np.asarray(g.goal, dtype=float) for g in formation.groups]
    return np.array(
        [
            goals[rb.group] if rb.role == "leader" else x0[rb.leader] - np.asarray(rb.e_s)
            for rb in formation.robots
        ]
    )


# ----------------------------------------------------------------------- plants


class Plant(Protocol):
    """What :func:`segsets.sim.simulate` drives instead of ``x⁺ = A x + B u`` (``plant=``).

    ``reset`` is called once before step 0 with the start positions of the controlled
    points and the model matrices; ``relocate`` for each relocation of step ``k`` (after
    segsets moved its copy of the point by ``p``); ``advance`` at the end of step ``k``
    with the applied velocities, and returns the positions of the controlled points at
    step ``k + 1``.
    """

    def reset(self, x0: FloatArray, A: FloatArray, B: FloatArray) -> None:
        """Start a run: the robots' controlled points at ``x0``.

        Parameters
        ----------
        x0 : ndarray, shape (n, 2)
            Start positions of the controlled (look-ahead) points, in the formation's order.
        A, B : ndarray, shapes (2, 2)
            The point model the MPC plans with; a robot plant needs ``A = I, B = hI`` and
            takes its step ``h`` from ``B`` (:func:`point_model_step`).
        """
        ...

    def relocate(self, i: int, p: FloatArray) -> None: ...

    def advance(self, k: int, u: FloatArray) -> FloatArray: ...


def point_model_step(A: Any, B: Any) -> float:
    """``h`` of ``A = I``, ``B = hI``; a :class:`ParameterError` for any other model."""
    A_, B_ = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    h = float(B_[0, 0]) if B_.shape == (2, 2) else float("nan")
    if not (
        A_.shape == (2, 2) and np.array_equal(A_, np.eye(2)) and h > 0
        and np.allclose(B_, h * np.eye(2), rtol=0, atol=UNIT_ENTRY_TOL)
    ):  # fmt: skip
        raise ParameterError(
            "plant: a robot plant needs the position model x⁺ = x + h u (A = I, B = hI)"
        )
    return h


class KinematicPlant:
    """Unicycles under the exact look-ahead inverse (:func:`command`), integrated exactly.

    Parameters
    ----------
    model : RobotModel
    targets : callable or None
        ``targets(x0) -> (n, 2)``: the points the robots face at the start
        (:func:`initial_poses`); default: heading 0.
    heading_noise : float
        Largest heading change (rad) a relocation adds, drawn uniformly from ``rng``; the
        body turns about its look-ahead point, so the point moves by exactly ``p``.
    rng : numpy.random.Generator or int, optional

    Attributes
    ----------
    poses : list of arrays (n, 3)
        The pose at every step (after that step's relocations).
    commands : list of arrays (n, 2)
        ``(v, ω)`` sent at every step.
    limited : int
        (step, robot) commands a limit scaled down.
    """

    def __init__(
        self,
        model: RobotModel,
        *,
        targets: Any = None,
        heading_noise: float = 0.0,
        rng: Any = None,
    ) -> None:
        if not isinstance(model, RobotModel):
            raise ParameterError(f"model: expected a RobotModel, got {type(model).__name__}")
        hn = float(heading_noise)
        if not math.isfinite(hn) or not 0 <= hn <= math.pi:
            raise ParameterError(f"heading_noise: expected a number in [0, π], got {heading_noise}")
        self.model = model
        self.targets = targets
        self.heading_noise = hn
        self.rng = np.random.default_rng(rng)
        self.h = 0.0
        self.pose = np.zeros((0, 3))
        self.poses: list[FloatArray] = []
        self.commands: list[FloatArray] = []
        self.limited = 0
        self.relocations: list[tuple[int, int, float]] = []
        self._k = 0

    # the world -----------------------------------------------------------
    def _set_poses(self, poses: FloatArray) -> None:
        self.pose = poses

    def _drive(self, vw: FloatArray) -> None:
        self.pose = advance_pose(self.pose, vw, self.h)

    # the protocol --------------------------------------------------------
    def reset(self, x0: FloatArray, A: FloatArray, B: FloatArray) -> None:
        """Place the unicycles so that their look-ahead points are at ``x0``; clear the logs.

        Each robot faces its ``targets`` row (heading 0 without ``targets``).

        Parameters
        ----------
        x0 : ndarray, shape (n, 2)
            Start positions of the look-ahead points (m).
        A, B : ndarray, shapes (2, 2)
            The point model; must be ``A = I, B = hI`` (``h`` becomes the step, s).

        Raises
        ------
        ParameterError
            Any other model.
        """
        self.h = point_model_step(A, B)
        X = np.asarray(x0, dtype=float)
        T = X if self.targets is None else np.asarray(self.targets(X), dtype=float)
        self._set_poses(initial_poses(X, T, self.model.offset))
        self.poses = [self.pose.copy()]
        self.commands, self.limited, self.relocations, self._k = [], 0, [], 0

    def relocate(self, i: int, p: FloatArray) -> None:
        P = self.pose.copy()
        point = look_ahead(P[i : i + 1], self.model.offset)[0] + np.asarray(p, dtype=float)
        dth = float(self.rng.uniform(-self.heading_noise, self.heading_noise))
        th = P[i, 2] + dth
        P[i, :2] = body_centre(point[None, :], [th], self.model.offset)[0]
        P[i, 2] = th
        self._set_poses(P)
        self.relocations.append((self._k, i, dth))
        self.poses[-1] = self.pose.copy()

    def advance(self, k: int, u: FloatArray) -> FloatArray:
        self._k = k + 1
        m = self.model
        vw, scale = command(
            self.pose, u, h=self.h, offset=m.offset, v_max=m.v_max, omega_max=m.omega_max
        )
        self.limited += int(np.sum(scale < 1.0 - LIMIT_SLACK))
        self.commands.append(vw)
        self._drive(vw)
        self.poses.append(self.pose.copy())
        return look_ahead(self.pose, m.offset)

    # reading -------------------------------------------------------------
    def pose_log(self) -> FloatArray:
        """Poses ``(T + 1, n, 3)``."""
        return np.array(self.poses)

    def min_body_gap(self) -> float:
        """Least gap between two body discs at the logged steps (negative: overlap)."""
        return min_body_gap(self.pose_log(), self.model.radius)

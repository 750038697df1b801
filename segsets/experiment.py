r"""Sec. V-B of the letter (the TurtleBot3 experiment): its perturbations, its Table II rows,
and the sampling time its printed step counts would need.

What the letter prints (Sec. V-B, Table II): 5 TurtleBot3 Waffle Pi robots, starts and
leader goals, ``‖u_e‖∞ <= 0.22`` m/s, ``N = 10``, ``r_min = r = 0.3`` m, the weights, and
"perturbations ``‖p‖∞ <= 0.5`` ... in Robots 2 and 4 as random displacement from their
current position and orientation at random instances". Table II's experiment rows give
three numbers each, read (as :mod:`paper_figures.table2` reads the simulation rows) as
leaders Θ_1, leaders Ω_e, followers Θ_1: **15, 16, 17** without AMS and **12, 13, 14**
with AMS.

Not printed, chosen here and said (:data:`PERTURBATION_CHOICES`): each of robots 2 and 4
is relocated once, at a step drawn uniformly from ``[5, 30]``, by a displacement drawn
uniformly from the box ``‖p‖∞ <= 0.5``, and (on a robot plant) its heading is turned by an
angle drawn uniformly from ``[−π/4, π/4]`` about its look-ahead point; all from one seed.

The step counts and the sampling time
-------------------------------------
``h`` is not printed for the experiment. Whatever controller is used, an error needs at
least ``(‖e[0] − e_s‖∞ − ρ) / (h ū)`` steps to enter the ρ-box Ω̃_e ⊇ Ω_e (each step moves
it by at most ``h ū`` per axis), so a printed arrival step ``k`` is reachable only when

    h >= (‖e[0] − e_s‖∞ − ρ) / (k ū)                           (:func:`required_sampling_time`)

(a necessary condition, perturbations only add to it). A robot that drives at most
``v_max`` needs, with the same reading, ``h >= (‖e[0] − e_s‖₂ − √2 ρ) / (k v_max)``.

With the fold of :mod:`segsets.robots` no ``h`` helps beyond a point: a folded step moves an
error by at most ``h ū'(h) = h s(h) / (2√2) = 2d sin(α(h)) / (2√2) <= d / √2`` per axis
(``s`` the speed budget), so at least ``(‖e[0] − e_s‖∞ − ρ) / (d/√2)`` steps are needed
whatever ``h`` is (:func:`folded_min_steps`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from segsets.errors import ParameterError

__all__ = [
    "PAPER_TABLE2_EXPERIMENT",
    "PERTURBATION_CHOICES",
    "SamplingTime",
    "experiment_perturbations",
    "folded_min_steps",
    "required_sampling_time",
]

#: Table II, experiment rows: (leaders Θ_1, leaders Ω_e, followers Θ_1), as extracted.
PAPER_TABLE2_EXPERIMENT: dict[str, tuple[int, int, int]] = {
    "Obst., Prtb., No AMS": (15, 16, 17),
    "Obst., Prtb. and AMS": (12, 13, 14),
}

#: The unprinted choices of :func:`experiment_perturbations`.
PERTURBATION_CHOICES: dict[str, Any] = {
    "robots": (2, 4),
    "steps": (5, 30),
    "size": 0.5,
    "heading": math.pi / 4,
}


def experiment_perturbations(robot_ids: Any, *, seed: int = 0) -> tuple[Any, float]:
    """Sec. V-B's relocations (see :data:`PERTURBATION_CHOICES`) and the heading bound.

    Returns the :class:`segsets.sim.Perturbation` tuple and the largest heading change
    (rad) a robot plant should add at each (its own draw, from the same seed).

    Raises
    ------
    ParameterError
        The formation has no robot 2 or 4.
    """
    from segsets.sim import Perturbation

    ids = [int(i) for i in robot_ids]
    want = PERTURBATION_CHOICES["robots"]
    missing = [r for r in want if r not in ids]
    if missing:
        raise ParameterError(
            f"--perturb experiment: Sec. V-B perturbs robots {list(want)}, the formation "
            f"has no robot {missing}"
        )
    rng = np.random.default_rng(seed)
    lo, hi = PERTURBATION_CHOICES["steps"]
    size = PERTURBATION_CHOICES["size"]
    out = []
    for r in want:
        k = int(rng.integers(lo, hi + 1))
        p = rng.uniform(-size, size, size=2)
        out.append(Perturbation(k, r, tuple(float(v) for v in p)))
    return tuple(out), float(PERTURBATION_CHOICES["heading"])


@dataclass(frozen=True)
class SamplingTime:
    """The least ``h`` for which printed arrival steps are reachable (module docstring).

    Attributes
    ----------
    h_box : float
        With the formation's ``ū`` (per axis, the point model).
    h_speed : float or None
        With a robot's ``v_max`` (None without a robot).
    binding : int
        Id of the robot that sets ``h_box``.
    need : dict
        Per robot id: ``(distance ‖e[0] − e_s‖∞ − ρ, steps k)``.
    """

    h_box: float
    h_speed: float | None
    binding: int
    need: dict[int, tuple[float, int]]


def required_sampling_time(
    formation: Any, *, leaders: int, followers: int, v_max: float | None = None
) -> SamplingTime:
    """The least ``h`` with which leaders can be in Ω_e by step ``leaders`` and followers by
    step ``followers`` (a necessary condition; see the module docstring).

    Parameters
    ----------
    formation : segsets.formation.Formation
    leaders, followers : int
        Arrival steps in Ω_e (≥ 1).
    v_max : float, optional
        A robot's speed limit, for ``h_speed``.
    """
    for name, v in (("leaders", leaders), ("followers", followers)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ParameterError(f"{name}: expected an integer >= 1, got {v!r}")
    rho, ub = float(formation.rho), float(formation.u_max)
    need: dict[int, tuple[float, int]] = {}
    h_box, h_speed, binding = 0.0, 0.0, formation.robots[0].id
    for rb in formation.robots:
        k = leaders if rb.role == "leader" else followers
        e = np.asarray(rb.e0, dtype=float) - np.asarray(rb.e_s, dtype=float)
        dist = max(0.0, float(np.abs(e).max()) - rho)
        need[rb.id] = (dist, k)
        if dist / (k * ub) > h_box:
            h_box, binding = dist / (k * ub), rb.id
        if v_max is not None:
            d2 = max(0.0, float(np.linalg.norm(e)) - math.sqrt(2.0) * rho)
            h_speed = max(h_speed, d2 / (k * float(v_max)))
    return SamplingTime(h_box, h_speed if v_max is not None else None, binding, need)


def folded_min_steps(formation: Any, offset: float) -> dict[int, int]:
    """Per robot id, the fewest steps to Ω̃_e at *any* ``h`` once folded for a robot with
    look-ahead ``offset`` (module docstring): ``⌈(‖e[0] − e_s‖∞ − ρ) / (d/√2)⌉``."""
    if not (isinstance(offset, int | float) and math.isfinite(offset) and offset > 0):
        raise ParameterError(f"offset: expected a number > 0, got {offset!r}")
    reach = float(offset) / math.sqrt(2.0)
    out = {}
    for rb in formation.robots:
        e = np.asarray(rb.e0, dtype=float) - np.asarray(rb.e_s, dtype=float)
        out[rb.id] = math.ceil(max(0.0, float(np.abs(e).max()) - formation.rho) / reach)
    return out

"""One closed-loop step of one robot: solve the MPC on what it is fed, or fall back.

This is the single place where a robot turns its error into an input. Both closed loops of
segsets call it: :func:`segsets.sim.simulate` (every robot of a formation, every step; and so
calibration, :mod:`segsets.calibrate`) and :func:`segsets.bound.nominal_run` (one robot on
the nominal dynamics; and so ``certify``'s observed τ and the campaigns' nominal cells). So
the two cannot drift apart: the literal cost's ``u_prev`` (eq. (6)) once reached one and not
the other.

A step is a pure function of its arguments. Everything a robot carries from one step to the
next is in its :class:`Memory` (the last feasible plan, for the fallback, and ``u_e[1|k]``,
for the literal cost), which the step returns anew; the controller
(:class:`segsets.mpc.FiniteTimeMPC`) keeps nothing between solves.

Fallback (never a crash)
------------------------
A solve without a solution at ``k >= 1`` makes the robot follow the **shifted tail** of its
last feasible plan (made at ``k0``: ``u_e = U_{k0}[k − k0]``) while ``k − k0 < N``
(``mode = "tail"``); with no tail left it **holds still** (``u = 0``, i.e. ``u_e = u_d``,
``mode = "hold"``). It keeps solving at every step and resumes when a solve succeeds. The
*first* solve (``first=True``) instead checks Theorem 1's hypothesis ``e[0] ∈ Θ_N`` and
raises :class:`~segsets.errors.InfeasibleError`.

Examples
--------
>>> import numpy as np
>>> from types import SimpleNamespace
>>> from segsets import Polytope
>>> from segsets.mpc import FiniteTimeMPC
>>> U = Polytope.cube(2, 2.5)
>>> leader = SimpleNamespace(A=np.eye(2), B=0.2 * np.eye(2), U=U, E=Polytope.cube(2, 50.0))
>>> mpc = FiniteTimeMPC(leader, Polytope.cube(2, 0.5), U, np.eye(2), np.eye(2), 10)
>>> s = robot_step(mpc, [3.0, 2.0], Memory(), k=0, hold_input=np.zeros(2), first=True)
>>> s.mode, s.u_e.round(6).tolist(), s.memory.k
('mpc', [-2.5, -2.5], 0)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from segsets.errors import DimensionError
from segsets.mpc import FiniteTimeMPC, MPCSolution

__all__ = ["Memory", "Step", "fall_back", "robot_step", "roll", "shifted"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Memory:
    """What one robot carries from a step to the next (and nothing else is kept anywhere).

    Attributes
    ----------
    plan : ndarray (N, m) or None
        The input sequence of the last feasible plan, for the shifted-tail fallback.
    k : int
        The step that plan was made at (−1: none yet).
    mode : {"mpc", "tail", "hold", "committed"}
        What the robot did at the last step.
    u_next : ndarray (m,) or None
        ``u_e[1|k]`` of the sequence the robot followed at step k: the literal cost's
        ``u_prev`` at step k + 1 (eq. (6)); None after holding still, or before any step.
    """

    plan: FloatArray | None = None
    k: int = -1
    mode: str = "mpc"
    u_next: FloatArray | None = None


@dataclass(frozen=True, eq=False)
class Step:
    """The outcome of :func:`robot_step`.

    Attributes
    ----------
    u_e : ndarray (m,)
        The error input applied at this step.
    E : ndarray (N+1, n) or None
        The predicted errors ``e[0..N|k]`` of what the robot follows (its plan or the
        tail); None when it holds still (the caller knows the motion: ``u = 0``).
    mode : {"mpc", "tail", "hold", "committed"}
    status : str
        The solver's status of this step's solve.
    solution : MPCSolution
        This step's solve (its arrays are None unless it succeeded).
    event : (kind, detail) or None
        ``("tail" | "hold" | "resumed", text)`` when the mode changed at this step.
    memory : Memory
        What the robot carries to the next step.
    """

    u_e: FloatArray
    E: FloatArray | None
    mode: str
    status: str
    solution: MPCSolution
    event: tuple[str, str] | None
    memory: Memory


def roll(A: FloatArray, B: FloatArray, e0: FloatArray, U: FloatArray) -> FloatArray:
    """Errors ``e[0..len(U)]`` of ``e⁺ = A e + B u`` from ``e0`` under the inputs ``U``.

    Parameters
    ----------
    A : ndarray (n, n)
        The error dynamics' state matrix.
    B : ndarray (n, m)
        The error dynamics' input matrix.
    e0 : ndarray (n,)
        The start error (row 0 of the result).
    U : ndarray (L, m)
        The inputs, one row per step.

    Returns
    -------
    ndarray (L+1, n)
        The error sequence, ``e0`` first.
    """
    E = np.empty((U.shape[0] + 1, e0.shape[0]))
    E[0] = e0
    for j in range(U.shape[0]):
        E[j + 1] = A @ E[j] + B @ U[j]
    return E


def shifted(memory: Memory, k: int, N: int) -> FloatArray | None:
    """The last feasible plan shifted to step ``k`` (zeros appended), or None.

    The warm start of the active-set backend (:meth:`FiniteTimeMPC.solve`'s
    ``warm_start``): ``U_{k0}[k − k0:]`` followed by ``k − k0`` zero inputs, the sequence
    the shifted-tail fallback would follow. None without a plan or once it is used up.

    Parameters
    ----------
    memory : Memory
        What the robot carried from its last step; ``memory.plan`` (N, m) is the last
        feasible plan, computed at step ``memory.k``.
    k : int
        The current step index.
    N : int
        The horizon (the plan's length).

    Returns
    -------
    ndarray (N, m) or None
        The shifted plan, or None when there is no plan or ``k − memory.k`` is not in
        ``1..N−1``.
    """
    if memory.plan is None:
        return None
    j = int(k) - memory.k
    if j < 1 or j >= N:
        return None
    P = memory.plan
    out = np.zeros_like(P)
    out[: N - j] = P[j:]
    return out


def _second(U: FloatArray) -> FloatArray:
    """``u[1]`` of a sequence (``u[0]`` when the horizon is 1, as N = 1 has no second)."""
    return (U[1] if U.shape[0] > 1 else U[0]).copy()


def robot_step(
    mpc: FiniteTimeMPC,
    e_fed: ArrayLike,
    memory: Memory,
    *,
    k: int,
    hold_input: ArrayLike,
    collision: Any = None,
    first: bool = False,
    fallback: tuple[FloatArray, FloatArray] | None = None,
    step_rows: Any = None,
) -> Step:
    """Solve robot's MPC at ``e_fed`` (with ``collision``), or fall back; see the module.

    Parameters
    ----------
    mpc : FiniteTimeMPC
        The robot's controller (it keeps no state, so it may be shared).
    e_fed : array_like (n,)
        What the MPC is fed: the measured error, or under AMS the prediction.
    memory : Memory
        What the robot carried from the previous step (``Memory()`` at the first).
    k : int
        The step index (for the tail's offset).
    hold_input : array_like (m,)
        The error input that makes the robot stand still (``u_e = u_d``, so ``u = 0``).
    collision : None, (G, c) or CollisionSlots
        This step's half-spaces (:meth:`FiniteTimeMPC.solve`).
    step_rows : None or (steps, g, c)
        This step's per-step rows (the safe scheme's, :meth:`FiniteTimeMPC.solve`).
    first : bool
        Use :meth:`FiniteTimeMPC.first_solve`: refuse a start outside Θ_N.
    fallback : (u_e (m,), E (N+1, n)), optional
        What to do if the solve fails, instead of the tail: the safe avoidance scheme's
        committed trajectory (:mod:`segsets.avoidance`), ``mode = "committed"``.

    Raises
    ------
    InfeasibleError
        ``first`` and the start is outside Θ_N (or the slots make it infeasible).
    """
    e = np.asarray(e_fed, dtype=float)
    u_hold = np.asarray(hold_input, dtype=float)
    if u_hold.shape != (mpc.m,):
        raise DimensionError(f"hold_input: expected shape ({mpc.m},), got {u_hold.shape}")
    u_prev = memory.u_next if mpc.cost == "literal" else None
    if first:
        sol = mpc.first_solve(e, u_prev=u_prev, collision=collision, step_rows=step_rows)
    else:
        # no warm start: measured on these QPs, DAQP started from the shifted plan saves
        # about one of ~6 active-set iterations and costs more time than it saves
        # (python benchmarks/scaling.py --warm --sizes 10 prints the comparison)
        sol = mpc.solve(e, u_prev=u_prev, collision=collision, step_rows=step_rows)
    if sol.ok:
        U = sol.U
        assert U is not None  # a solved problem has a plan
        event = None
        if memory.mode in ("tail", "hold", "committed"):
            event = ("resumed", f"MPC solved again ({sol.status}) after {memory.mode}")
        mem = Memory(U, int(k), "mpc", _second(U))
        return Step(U[0].copy(), sol.E, "mpc", sol.status, sol, event, mem)
    return fall_back(mpc, e, memory, sol, k=k, hold_input=u_hold, fallback=fallback)


def fall_back(
    mpc: FiniteTimeMPC,
    e_fed: ArrayLike,
    memory: Memory,
    sol: MPCSolution,
    *,
    k: int,
    hold_input: ArrayLike,
    fallback: tuple[FloatArray, FloatArray] | None = None,
    why: str | None = None,
) -> Step:
    """The step of a robot whose plan is not used (see the module docstring).

    ``fallback`` (the committed trajectory of the safe scheme) wins over the tail; ``why``
    replaces the solver status in the event text (e.g. "its half-spaces do not fit").

    Parameters
    ----------
    mpc : FiniteTimeMPC
        The robot's controller (its ``A``, ``B``, ``N``, ``m`` roll the tail).
    e_fed : array_like (n,)
        The error the MPC was fed (start of the tail's predicted errors).
    memory : Memory
        What the robot carried from the previous step (its last plan and mode).
    sol : MPCSolution
        The failed (or unused) solve; its status goes into the step and the event text.
    k : int, keyword-only
        The step index (for the tail's offset into the last plan).
    hold_input : array_like (m,), keyword-only
        The error input that makes the robot stand still (``u_e = u_d``, so ``u = 0``).
    fallback : (u_e (m,), E (N+1, n)), optional, keyword-only
        The safe scheme's committed trajectory; used instead of the tail when given.
    why : str, optional, keyword-only
        Replaces ``"MPC status …"`` as the reason in the event text.

    Returns
    -------
    Step
        Mode ``"committed"``, ``"tail"`` or ``"hold"``, with an event on a change of mode.
    """
    e = np.asarray(e_fed, dtype=float)
    u_hold = np.asarray(hold_input, dtype=float)
    reason = why or f"MPC status {sol.status!r}"
    event: tuple[str, str] | None = None
    if fallback is not None:
        u_fb, E_fb = (np.asarray(a, dtype=float) for a in fallback)
        if memory.mode != "committed":
            event = ("committed", f"{reason}: following its committed trajectory")
        mem = Memory(memory.plan, memory.k, "committed", None)
        return Step(u_fb.copy(), E_fb, "committed", sol.status, sol, event, mem)
    j = int(k) - memory.k
    if memory.plan is not None and j < mpc.N:
        tail = np.vstack([memory.plan[j:], np.zeros((j, mpc.m))])
        if memory.mode != "tail":
            event = ("tail", f"{reason}: following the tail of the plan of step {memory.k}")
        mem = Memory(memory.plan, memory.k, "tail", _second(tail))
        return Step(
            tail[0].copy(), roll(mpc.A, mpc.B, e, tail), "tail", sol.status, sol, event, mem
        )
    if memory.mode != "hold":
        event = ("hold", f"{reason} and no tail left: holding still (u = 0)")
    mem = Memory(memory.plan, memory.k, "hold", None)
    return Step(u_hold.copy(), None, "hold", sol.status, sol, event, mem)

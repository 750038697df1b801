"""Shared machinery of the Theorem 1 verification suite (no test lives here).

Instances are built *by construction* so that every draw satisfies the theorem's
hypothesis ``e[0] ∈ Θ_N(Ω_e, U)``: the initial error is obtained by running the dynamics
backwards for N steps from a point of Ω with admissible inputs, inside a large E.
Two families: the paper's integrator (A = I, B = hI) and general invertible (A, B).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from hypothesis import strategies as st

from segsets.bound import NominalRun, nominal_run
from segsets.mpc import FiniteTimeMPC
from segsets.polytope import Polytope
from segsets.sets import DesiredSets, LinearSystem, desired_sets

E_HALF = 60.0  # E: a large box, as in the paper's "closed set containing the origin"


@dataclass(frozen=True, eq=False)
class Instance:
    system: LinearSystem
    sets: DesiredSets
    Q: np.ndarray
    R: np.ndarray
    N: int
    e0: np.ndarray
    label: str = ""

    def mpc(self, cost: str) -> FiniteTimeMPC:
        return FiniteTimeMPC(self.system, self.sets.Omega, self.sets.phi, self.Q, self.R, self.N,
                             cost=cost)

    def run(self, cost: str, max_steps: int = 200) -> tuple[FiniteTimeMPC, NominalRun]:
        m = self.mpc(cost)
        return m, nominal_run(m, self.e0, omega=self.sets.Omega, theta1=self.sets.theta1,
                              max_steps=max_steps)


def paper_leader(e0, *, rho: float = 0.1, lam: float = 0.65, Q: float = 15.0, R: float = 10.0,
                 N: int = 10, e_s=(0.0, 0.0)) -> Instance:
    """The paper's Sec. V-A robot model (h = 0.2, ‖u‖∞ <= 2.5) with its weights."""
    system = LinearSystem.integrator(0.2, 2.5, E_HALF)
    ds = desired_sets(system, np.asarray(e_s, float), rho, lam)
    return Instance(system, ds, Q * np.eye(2), R * np.eye(2), N, np.asarray(e0, float),
                    "paper leader" if not any(e_s) else "paper follower")


def _spd(draw, scale: float) -> np.ndarray:
    a = draw(st.floats(-1.0, 1.0))
    ev = draw(st.lists(st.floats(0.2, 3.0), min_size=2, max_size=2))
    c, s = np.cos(a), np.sin(a)
    V = np.array([[c, -s], [s, c]])
    return scale * (V @ np.diag(ev) @ V.T)


def _backward_start(draw, system: LinearSystem, Omega: Polytope, N: int) -> np.ndarray:
    """e0 = a point reached backwards from Ω in N steps with inputs in U (so e0 ∈ Θ_N)."""
    V = Omega.vertices
    w = np.array(draw(st.lists(st.floats(0.0, 1.0), min_size=len(V), max_size=len(V)))) + 1e-3
    e = (w / w.sum()) @ V
    Uv = system.U.vertices
    Ainv = np.linalg.inv(system.A)
    for _ in range(N):
        wu = np.array(draw(st.lists(st.floats(0.0, 1.0), min_size=len(Uv), max_size=len(Uv))))
        wu = wu + 1e-3
        u = 0.98 * (wu / wu.sum()) @ Uv  # strictly inside U
        e = Ainv @ (e - system.B @ u)
    return e


@st.composite
def integrator_instances(draw) -> Instance:
    """The paper's model with drawn h, u_max, λ, ρ, e_s, Q, R, N and a start in Θ_N."""
    h = draw(st.sampled_from([0.1, 0.2, 0.5]))
    u_max = draw(st.floats(0.5, 3.0))
    lam = draw(st.sampled_from([0.3, 0.65, 0.9, 1.0]))
    rho = draw(st.floats(0.05, 0.5))
    follower = draw(st.booleans())
    e_s = np.zeros(2)
    if follower:
        ang = draw(st.floats(0.0, 2 * np.pi))
        e_s = draw(st.floats(0.2, 1.0)) * np.array([np.cos(ang), np.sin(ang)])
    system = LinearSystem.integrator(h, u_max, E_HALF)
    ds = desired_sets(system, e_s, rho, lam)
    N = draw(st.integers(1, 8))
    q = draw(st.sampled_from([0.05, 1.0, 15.0, 100.0]))
    r = draw(st.sampled_from([0.05, 1.0, 10.0, 100.0]))
    e0 = _backward_start(draw, system, ds.Omega, N)
    return Instance(system, ds, _spd(draw, q), _spd(draw, r), N, e0, "integrator")


@st.composite
def general_instances(draw) -> Instance:
    """Non-identity dynamics: A = s·Rot(θ) (mildly (un)stable), B a well-conditioned 2×2."""
    th = draw(st.floats(-0.5, 0.5))
    s = draw(st.floats(0.9, 1.05))
    A = s * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    b = draw(st.lists(st.floats(-0.3, 0.3), min_size=2, max_size=2))
    B = 0.2 * np.array([[1.0, b[0]], [b[1], 1.0]])
    system = LinearSystem(A, B, Polytope.cube(2, 2.0), Polytope.cube(2, E_HALF))
    lam = draw(st.sampled_from([0.65, 0.9, 1.0]))
    rho = draw(st.floats(0.1, 0.5))
    ds = desired_sets(system, np.zeros(2), rho, lam)
    N = draw(st.integers(1, 6))
    q = draw(st.sampled_from([1.0, 15.0]))
    r = draw(st.sampled_from([1.0, 10.0]))
    e0 = _backward_start(draw, system, ds.Omega, N)
    return Instance(system, ds, _spd(draw, q), _spd(draw, r), N, e0, "general")


def stage_term(mpc: FiniteTimeMPC, sol) -> float:
    """The printed decrement term (e_kd[1] − e*[1|k])ᵀ Q (e_kd[1] − e*[1|k]).

    Set reading: e_kd[1] is the projection witness y_1 ∈ Ω of the optimal plan; literal
    reading: the fixed desired point e_kd of (5).
    """
    target = sol.Y[0] if mpc.cost == "set" else sol.e_kd
    d = target - sol.E[1]
    return float(d @ mpc.Q @ d)


def lambda_min(M: np.ndarray) -> float:
    return float(np.linalg.eigvalsh(M).min())


#: Absolute slack granted to solver-accuracy comparisons (Clarabel at 1e-9 tolerances).
SOLVER_SLACK = 1e-6

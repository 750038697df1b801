"""The differential-drive guarantee of :mod:`segsets.robots`, step by step.

Claim (module docstring of segsets.robots): with the exact look-ahead inverse and the folded
``U``, ``r_min``,

* G1 the look-ahead point lands exactly on ``p + h u`` (the point model);
* G2 no velocity limit binds while ``‖u‖₂ <= s`` (the speed budget);
* G3 between samples the point stays within ``ε`` of its straight segment;
* G4 the body lies in the disc of radius ``R_b + d`` around the point;
* G5 hence two robots whose points are ``>= r_min'`` apart at both ends of a step, each in
  the budget, keep their bodies ``>= BODY_GAP`` apart at every time of the step.

Each property draws a robot model and a step ``h`` over wide ranges (not only the Waffle
Pi), records with ``hypothesis.event`` whether the example is where the bound is tight
(speed near the budget; turns near the limit; points near r_min'), and fails below a stated
share of such examples (:func:`covered`).
"""

from __future__ import annotations

import functools
import math
from collections import Counter

import numpy as np
from hypothesis import event, example, given
from hypothesis import strategies as st

from segsets.robots import (
    BODY_GAP,
    RobotModel,
    advance_pose,
    between_samples_deviation,
    command,
    fold,
    look_ahead,
    speed_budget,
)

_COUNTS: list[Counter] = []


def premise(name: str, met: bool) -> bool:
    event(f"{name}: {'met' if met else 'not met'}")
    if _COUNTS:
        _COUNTS[-1]["examples" if name == "_" else name] += bool(met)
    return met


def covered(**shares: float):
    """Fail unless each premise held in at least its share of the examples run."""

    def deco(test):
        @functools.wraps(test)
        def wrapper(*a, **k):
            c: Counter = Counter()
            _COUNTS.append(c)
            try:
                test(*a, **k)
            finally:
                _COUNTS.pop()
            n = c["examples"]
            print(f"coverage of {test.__name__}: {dict(c)}")
            assert n > 0
            for name, need in shares.items():
                assert c[name] / n >= need, f"{name}: {c[name]}/{n} below {need:.0%}"

        return wrapper

    return deco


models = st.builds(
    RobotModel,
    name=st.just("drawn"),
    v_max=st.floats(0.1, 2.0),
    omega_max=st.floats(0.5, 6.0),
    radius=st.floats(0.0, 0.3),
    offset=st.floats(0.02, 0.5),
)
steps = st.floats(0.02, 1.0)
angles = st.floats(-math.pi, math.pi)
#: Speed as a share of the budget: hypothesis favours small floats, so the tight end (the
#: budget itself, where G2 is sharp) is drawn on purpose in about half of the examples.
fractions = st.one_of(st.floats(0.9, 1.0), st.just(1.0), st.floats(0.0, 1.0))


def _u(model: RobotModel, h: float, frac: float, phi: float) -> np.ndarray:
    s = speed_budget(model, h)
    return frac * s * np.array([[math.cos(phi), math.sin(phi)]])


@covered(tight=0.15)
@given(models, steps, fractions, angles, angles)
@example(RobotModel("w", 0.26, 1.82, 0.15, 0.1429), 0.2, 1.0, math.pi / 2, 0.0)
# kept (stress, seed 7): a denormal sideways speed overflowed v_max / |v| in the scaling
@example(RobotModel("drawn", 1.0, 1.0, 0.0, 0.5), 1.0, 1.0, 2.225073858507e-311, 0.0)
def test_g1_g2_exact_landing_and_no_binding_limit(model, h, frac, phi, th):
    premise("_", True)
    premise("tight", frac >= 0.9)
    P = np.array([[0.0, 0.0, th]])
    u = _u(model, h, frac, phi)
    vw, scale = command(
        P, u, h=h, offset=model.offset, v_max=model.v_max, omega_max=model.omega_max
    )
    assert scale[0] >= 1.0 - 1e-9  # G2
    assert abs(vw[0, 0]) <= model.v_max * (1 + 1e-9)
    assert abs(vw[0, 1]) <= model.omega_max * (1 + 1e-9)
    p1 = look_ahead(advance_pose(P, vw, h), model.offset)
    np.testing.assert_allclose(p1, look_ahead(P, model.offset) + h * u, atol=1e-12)  # G1


@covered(tight=0.15)
@given(models, steps, fractions, angles, angles)
def test_g3_between_samples_deviation(model, h, frac, phi, th):
    premise("_", True)
    premise("tight", frac >= 0.9)
    P = np.array([[0.0, 0.0, th]])
    u = _u(model, h, frac, phi)
    vw, _ = command(P, u, h=h, offset=model.offset)
    p0 = look_ahead(P, model.offset)[0]
    eps = between_samples_deviation(model, h)
    for t in np.linspace(0.0, h, 17):
        p = look_ahead(advance_pose(P, vw, t), model.offset)[0]
        assert np.linalg.norm(p - (p0 + t * u[0])) <= eps * (1 + 1e-9) + 1e-12
    # G4: the axle centre is d behind the point, so the body disc is inside R_b + d
    c = advance_pose(P, vw, h)[0, :2]
    p = look_ahead(advance_pose(P, vw, h), model.offset)[0]
    assert abs(np.linalg.norm(p - c) - model.offset) <= 1e-12


@covered(near=0.3, checked=0.5)
@given(
    models,
    steps,
    st.floats(0.0, 0.3),
    angles,
    st.tuples(fractions, angles, angles),
    st.tuples(fractions, angles, angles),
)
def test_g5_bodies_keep_the_gap_between_samples(model, h, extra, bearing, a, b):
    """Two points r_min' + extra apart, each driven in the budget for one step: if they
    are still r_min' apart at the end (the safe scheme's guarantee), the bodies are at
    least BODY_GAP apart at every time of the step (checked on a fine time grid)."""
    premise("_", True)
    f = fold(model, h=h, u_max=1e9, r_min=1e-6, r=1e-6, rho=1e-6)
    pa = np.zeros(2)
    pb = (f.r_min + extra) * np.array([math.cos(bearing), math.sin(bearing)])
    ua, ub = _u(model, h, a[0], a[1]), _u(model, h, b[0], b[1])
    ends = np.linalg.norm((pb + h * ub[0]) - (pa + h * ua[0]))
    premise("near", extra <= 0.05 * f.r_min)
    if not premise("checked", ends >= f.r_min):  # the scheme would not allow this step
        return
    Pa = np.array([[*(pa - model.offset * np.array([math.cos(a[2]), math.sin(a[2])])), a[2]]])
    Pb = np.array([[*(pb - model.offset * np.array([math.cos(b[2]), math.sin(b[2])])), b[2]]])
    va, _ = command(Pa, ua, h=h, offset=model.offset)
    vb, _ = command(Pb, ub, h=h, offset=model.offset)
    for t in np.linspace(0.0, h, 33):
        ca = advance_pose(Pa, va, t)[0, :2]
        cb = advance_pose(Pb, vb, t)[0, :2]
        assert np.linalg.norm(ca - cb) - 2 * model.radius >= BODY_GAP - 1e-9

"""The value-shaped ladder bound (issue #12), claim by claim, on 2-D general plants.

``segsets.bound.value_ladder`` builds levels shaped like V*'s sublevel sets; the proof is
in ``segsets.bound`` (F4', "Value-shaped levels") and in ``notebooks/theorem1_proof_check.py``.
Under the corrected Theorem 1's assumptions (set reading of (7), Q ≻ 0, R ≻ 0, certified
Ω, Φ, Θ_1, e[0] ∈ Θ_N, exact MPC):

W1. *Levels.* Every level's stored witness plans sit exactly at the exact vertices of its
    stored rows, are admissible and cost at most M_i; each margin d_i is at most the exact
    Q-distance from Ω to its rows (:func:`recheck_ladder`, no solver). A tampered witness,
    level value, margin or row is rejected.
W2. *Margin lemma.* Whenever ``V*(e[k+1]) > M̄(r)`` the stage cost is at least ``g(r)``.
W3. *Comparison lemma.* ``V*(e[k]) <= ṽ_k`` along the closed loop.
W4. *Bound.* ``min_steps(e[0]) <= τ_observed <= τ_value_ladder`` and ``<= τ_certified``.

Plants: the paper's integrator and a rotation with **one**
input (the family where the classic ladder loses most), starts drawn in outer layers of
``Θ_N`` by :mod:`verification._support`; coverage by :func:`verification._support.covered`.
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import example, given

from segsets.bound import (
    VALUE_LADDER,
    certify,
    descent_values,
    recheck_ladder,
)
from verification._support import (
    PER_FAMILY,
    SOLVER_SLACK,
    Instance,
    covered,
    instances,
    note_instance,
    paper_leader,
    premise,
)

#: Ladder options for the suite (the claims hold for any; fewer levels are faster).
OPTS = {"levels": 8, "polygon": 8, "value_levels": "always"}
#: 2-D families of the suite's strategies.
FAMILIES_2D = ("integrator", "rotation1")


def _rho(lad, w: float) -> float:
    """A float r with ``M̄(r) < w`` whenever such r exists (sup over the interpolant)."""
    R = [float(r) for r in lad.radii]
    M = [float(m) for m in lad.M]
    if w > M[-1]:
        return R[-1]
    i = next(j for j in range(len(M)) if M[j] >= w)
    if i == 0:
        return 0.0
    return R[i - 1] + (w - M[i - 1]) / (M[i] - M[i - 1]) * (R[i] - R[i - 1])


def _check(inst: Instance) -> None:
    k0 = note_instance(inst)
    premise("two_layers_out", k0 >= 2)
    cert = certify(inst.system, inst.sets, inst.Q, inst.R, inst.N, inst.e0, **OPTS)
    b = cert.tau_bounds[VALUE_LADDER]
    if not premise("value_ladder_certified", b["certified"]):
        return
    lad = cert.ladders[VALUE_LADDER]
    # W1
    chk = recheck_ladder(lad, inst.system, inst.sets, inst.Q, inst.R)
    assert all(chk.values()), chk
    _, run = inst.run("set", max_steps=3 * b["tau"] + 10)
    # W4
    assert run.tau is not None
    assert k0 <= run.tau <= b["tau"], (run.tau, b["tau"])
    assert cert.tau_certified is not None and run.tau <= cert.tau_certified <= b["tau"]
    # W3
    vt = descent_values(Fraction(cert.V0_upper), lad)
    for k, v in enumerate(run.values):
        bound = float(vt[k]) if k < len(vt) else 0.0
        assert v <= bound + SOLVER_SLACK * max(1.0, bound), (k, v, bound)
    # W2
    Qs = 0.5 * (inst.Q + inst.Q.T)
    hit = False
    for k in range(len(run.values) - 1):
        v1 = run.values[k + 1]
        if v1 <= SOLVER_SLACK * max(1.0, run.values[0]):
            continue
        dd = run.errors[k + 1] - run.plans[k].Y[0]
        dist_sq = float(dd @ Qs @ dd)
        r = _rho(lad, v1 - SOLVER_SLACK * max(1.0, v1))
        floor = float(lad.g(Fraction(r)))
        assert dist_sq >= floor - SOLVER_SLACK * max(1.0, dist_sq), (k, dist_sq, floor)
        hit = True
    premise("margin_lemma_exercised", hit)


@pytest.mark.parametrize("family", FAMILIES_2D)
def test_value_ladder_claims(family):
    """W1–W4 for each 2-D family (one hypothesis run per family)."""

    @covered(two_layers_out=0.5, value_ladder_certified=0.8, margin_lemma_exercised=0.3)
    @PER_FAMILY
    @given(inst=instances(family))
    @example(
        inst=dataclasses.replace(paper_leader([1.0, -0.6], N=6), label="integrator", layer=None)
    )
    def run(inst):
        _check(inst)

    run()


def _paper_cert():
    inst = paper_leader([1.0, -0.6], N=6)
    cert = certify(inst.system, inst.sets, inst.Q, inst.R, inst.N, inst.e0, **OPTS)
    return inst, cert, cert.ladders[VALUE_LADDER]


def test_recheck_rejects_tampered_value_ladder():
    """W1 can fail: each ingredient of the exact re-check rejects a tampered copy."""
    inst, _cert, lad = _paper_cert()
    ok = recheck_ladder(lad, inst.system, inst.sets, inst.Q, inst.R)
    assert all(ok.values()), ok
    i = len(lad.M) // 2
    A, b = lad.rows[i - 1]
    x, U, Y, Vp = lad.witnesses[i - 1][0]
    bad_U = np.array(U, float).copy()
    bad_U[0] = bad_U[0] * 1.5 + 0.1  # another plan from the same vertex: costs more
    tampered = {
        "plans_and_costs": dataclasses.replace(lad, M=(*lad.M[:i], lad.M[i] / 2, *lad.M[i + 1 :])),
        "margins": dataclasses.replace(
            lad, margins=(*lad.margins[:i], lad.margins[i] * 2, *lad.margins[i + 1 :])
        ),
        "vertices": dataclasses.replace(
            lad,
            rows=(*lad.rows[: i - 1], (A, (b[0] * Fraction(11, 10), *b[1:])), *lad.rows[i:]),
        ),
        "margin_0": dataclasses.replace(lad, margins=(lad.margins[0] * 2, *lad.margins[1:])),
    }
    w = list(lad.witnesses)
    w[i - 1] = ((x, bad_U, Y, Vp), *w[i - 1][1:])
    tampered["plans_and_costs "] = dataclasses.replace(lad, witnesses=tuple(w))
    for what, bad in tampered.items():
        got = recheck_ladder(bad, inst.system, inst.sets, inst.Q, inst.R)
        assert not got[what.strip()], (what, got)


def test_auto_builds_value_ladder_only_when_it_can_matter():
    """``value_levels="auto"`` (the default) skips the value ladder where the ladder is within
    1.5× of min_steps, ``"never"`` never builds it (same ladder), and certify rejects an
    unknown choice with a named error."""
    from segsets.errors import SegsetsError

    inst = paper_leader([1.0, -0.6], N=6)
    auto = certify(
        inst.system, inst.sets, inst.Q, inst.R, inst.N, inst.e0, levels=8, value_levels="auto"
    )
    lt, ms = auto.tau_ladder, auto.min_steps
    assert (VALUE_LADDER in auto.tau_bounds) == (lt is None or lt > 1.5 * ms)
    never = certify(
        inst.system, inst.sets, inst.Q, inst.R, inst.N, inst.e0, levels=8, value_levels="never"
    )
    assert VALUE_LADDER not in never.tau_bounds and never.tau_ladder == lt
    with pytest.raises(SegsetsError, match="value_levels"):
        certify(inst.system, inst.sets, inst.Q, inst.R, inst.N, inst.e0, value_levels="yes")

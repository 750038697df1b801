"""Shared pytest configuration: hypothesis profiles chosen by SEGSETS_HYPOTHESIS_PROFILE.

``dev`` (default) and ``ci`` are both derandomised so that every run draws the same
examples; ``ci`` draws fewer so the whole suite stays within a few minutes on two cores.
Counterexamples found while developing are kept as explicit ``@example`` decorators.

``stress`` is for hunting, never for CI: 400 examples, random unless a seed is given, e.g.
``SEGSETS_HYPOTHESIS_PROFILE=stress python -m pytest tests/test_polytope.py
--hypothesis-seed=21`` (about 1.5 min for the polytope, sets and exact tests). Runs like
that found every @example marked "found with 400 examples".
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "dev",
    max_examples=60,
    derandomize=True,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "ci",
    max_examples=30,
    derandomize=True,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "stress",
    max_examples=400,
    derandomize=False,
    deadline=None,
    print_blob=True,
    suppress_health_check=list(HealthCheck),
)
settings.load_profile(os.environ.get("SEGSETS_HYPOTHESIS_PROFILE", "dev"))

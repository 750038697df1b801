"""segsets — exact polyhedral sets, finite-time MPC and Chernoff-bound AMS for
multi-robot segregation (Gupta, Kumar, Tripathy, Shah), with certified bounds.
"""

from __future__ import annotations

from segsets.errors import (
    DimensionError,
    EmptySetError,
    InfeasibleError,
    ParameterError,
    RunFailedError,
    SegsetsError,
    SolverError,
    UnboundedSetError,
)
from segsets.polytope import Ball, Polytope

__all__ = [
    "Ball",
    "DimensionError",
    "EmptySetError",
    "InfeasibleError",
    "ParameterError",
    "Polytope",
    "RunFailedError",
    "SegsetsError",
    "SolverError",
    "UnboundedSetError",
]
__version__ = "0.1.0"

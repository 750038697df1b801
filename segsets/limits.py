"""The sizes and magnitudes segsets accepts, and why: one place, like :mod:`segsets.tolerance`.

A request beyond these limits is refused at once with a :class:`~segsets.errors.ParameterError`
whose message names the argument, the limit and the number asked for, instead of exhausting
the machine (or the solvers' precision) first. The limits are set for a machine of the size
this project is built on (2 cores, 24 GiB) and for double precision with the absolute
tolerances of :mod:`segsets.tolerance`.

Horizon N (:data:`MAX_HORIZON`)
    The stacked prediction matrices (4) take ``8·N²·n·m`` bytes per robot (Ψ is
    ``Nn × Nm``), and the QP built from them as much again several times over; the
    controllable sets Θ_1 … Θ_N are computed one per step. N = 1000 is 31 MiB per planar
    robot for Ψ alone, and 100 000 would be 298 GiB. The paper uses N = 10; its scenario
    needs N = 40 (``segsets certify --horizon auto``).
Closed-loop steps (:data:`MAX_STEPS`)
    A run logs every robot's plan at every step (``8·steps·robots·N·n`` bytes): 20 000
    steps of 200 robots at N = 10 is 640 MB. The default run stops on convergence, or at
    400 steps.
Calibration runs (:data:`MAX_RUNS`)
    Each run is a whole closed loop (about a second for the paper's five robots); 10 000
    runs is several hours on two cores, and the Chernoff threshold needs far fewer.
AMS window and workers (:data:`MAX_WINDOW`, :data:`MAX_WORKERS`)
    A window spans w consecutive steps of one run, and the centralised trigger estimates
    an ``nw × nw`` covariance; worker processes beyond a few per core only add memory.
Magnitudes (:data:`MAX_MAGNITUDE`, :data:`MIN_LENGTH`, :data:`MAX_WEIGHT`)
    Geometric predicates use the absolute tolerance GEOM_TOL = 1e-9. A coordinate of
    magnitude x carries a rounding error of about x·2.2e-16, which must stay well below
    that tolerance: at 1e5 it is 2e-11. So every length, time step, position or error in a
    formation (and ``--noise``, relocation sizes) must have magnitude at most 1e5, and a
    length that must be positive (ρ, r, r_min, u_max, h) at least 1e-6 = 1000·GEOM_TOL, so
    that Ω_e is not flat under the tolerance. Weights Q and R enter only the cost, which is
    solved to a relative accuracy: their entries may reach 1e8.
Names and descriptions (:data:`MAX_NAME`, :data:`MAX_DESCRIPTION`)
    They are printed in titles and file headers (a 10 MB name once made a 94-megapixel
    figure title).
Formation and spec files (:data:`MAX_FILE_BYTES`)
    A formation of 1000 robots is about 100 kB of TOML.
"""

from __future__ import annotations

import math
from typing import Any

from segsets.errors import ParameterError

__all__ = [
    "MAX_DESCRIPTION",
    "MAX_FILE_BYTES",
    "MAX_HORIZON",
    "MAX_MAGNITUDE",
    "MAX_NAME",
    "MAX_RUNS",
    "MAX_STEPS",
    "MAX_WEIGHT",
    "MAX_WINDOW",
    "MAX_WORKERS",
    "MIN_LENGTH",
    "check_count",
    "check_horizon",
    "check_magnitude",
    "prediction_bytes",
]

MAX_HORIZON: int = 1000
MAX_STEPS: int = 20_000
MAX_RUNS: int = 10_000
MAX_WINDOW: int = 1000
MAX_WORKERS: int = 256
MAX_MAGNITUDE: float = 1e5
MIN_LENGTH: float = 1e-6
MAX_WEIGHT: float = 1e8
MAX_NAME: int = 200
MAX_DESCRIPTION: int = 10_000
MAX_FILE_BYTES: int = 16 * 2**20


def prediction_bytes(N: int, *, n: int = 2, m: int = 2) -> int:
    """Bytes of the stacked prediction matrix Ψ of eq. (4): ``8·N²·n·m``.

    Parameters
    ----------
    N : int
        Prediction horizon.
    n, m : int
        State and input dimensions.
    """
    return 8 * int(N) ** 2 * int(n) * int(m)


def _human(nbytes: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if nbytes < 1024 or unit == "PiB":
            return f"{nbytes:.3g} {unit}" if unit != "B" else f"{int(nbytes)} B"
        nbytes /= 1024
    return f"{nbytes:.3g} PiB"  # pragma: no cover


def check_horizon(N: int, *, name: str = "N", n: int = 2, m: int = 2) -> int:
    """``N`` if ``1 <= N <= MAX_HORIZON``, else a :class:`ParameterError` naming ``name``.

    Parameters
    ----------
    N : int
        The horizon asked for.
    name : str
        What the message calls it (a CLI flag or a file key).
    n, m : int
        State and input dimensions (only for the memory estimate in the message).

    Examples
    --------
    >>> check_horizon(40)
    40
    >>> check_horizon(100000, name="--horizon")
    Traceback (most recent call last):
    ...
    segsets.errors.ParameterError: --horizon: 100000 exceeds the limit 1000 (the prediction
    matrices take O(N²·n·m) memory: 298 GiB for Ψ alone at N = 100000)
    """
    N = int(N)
    if N < 1:
        raise ParameterError(f"{name}: expected a positive integer horizon, got {N}")
    if N > MAX_HORIZON:
        size = _human(prediction_bytes(N, n=n, m=m)) if N < 10**12 else "more than any machine has"
        raise ParameterError(
            f"{name}: {N} exceeds the limit {MAX_HORIZON} (the prediction "
            f"matrices take O(N²·n·m) memory: {size} for Ψ alone at N = {N})"
        )
    return N


def check_count(name: str, k: int, limit: int, why: str) -> int:
    """``k`` if ``1 <= k <= limit``, else a :class:`ParameterError` saying ``why``.

    Parameters
    ----------
    name : str
        What the message calls the count.
    k : int
        The count asked for.
    limit : int
        Its largest admissible value.
    why : str
        The reason for the limit, quoted in the message.
    """
    k = int(k)
    if k < 1:
        raise ParameterError(f"{name}: expected a positive integer, got {k}")
    if k > limit:
        raise ParameterError(f"{name}: {k} exceeds the limit {limit} ({why})")
    return k


def check_magnitude(
    name: str, x: Any, *, limit: float = MAX_MAGNITUDE, positive_min: float | None = None
) -> float:
    """``float(x)`` if finite with ``|x| <= limit`` (and ``x >= positive_min`` when given).

    Parameters
    ----------
    name : str
        What the message calls the value.
    x : object
        The value (anything ``float`` accepts; NaN and infinities are refused).
    limit : float
        Largest admissible magnitude.
    positive_min : float, optional
        When given, the value must be at least this (a positive length or time step).

    Examples
    --------
    >>> check_magnitude("dynamics.h", 0.2, positive_min=MIN_LENGTH)
    0.2
    >>> check_magnitude("dynamics.h", 1e300)
    Traceback (most recent call last):
    ...
    segsets.errors.ParameterError: dynamics.h: 1e+300 exceeds the largest magnitude segsets
    computes with, 100000 (see segsets.limits)
    """
    v = float(x)
    if not math.isfinite(v):
        raise ParameterError(f"{name}: expected a finite number, got {v}")
    if abs(v) > limit:
        raise ParameterError(
            f"{name}: {v:g} exceeds the largest magnitude segsets computes "
            f"with, {limit:g} (see segsets.limits)"
        )
    if positive_min is not None and v < positive_min:
        raise ParameterError(
            f"{name}: {v:g} is below the smallest positive value segsets "
            f"computes with, {positive_min:g} (see segsets.limits)"
        )
    return v

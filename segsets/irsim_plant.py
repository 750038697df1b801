r"""IR-SIM as the world: segsets is the controller, IR-SIM moves the robots and counts contacts.

`IR-SIM <https://github.com/hanruihua/ir-sim>`_ (PyPI ``ir-sim``, import ``irsim``) is an
independent Python simulator of robots, obstacles and collisions. Here each robot is an
IR-SIM robot with ``kinematics: diff`` (a unicycle), a circular footprint of the model's
radius and the model's velocity limits (IR-SIM clips to them), in a world with
``collision_mode: unobstructed``: IR-SIM detects every overlap of two bodies with its own
geometry (shapely) and sets the robots' collision flags, and the robots keep going (the
controller, not the simulator, must keep them apart). :class:`IRSimPlant` is a
:class:`segsets.robots.Plant`; :class:`segsets.fleet.IRSimFleet` wraps the same world as a
:class:`segsets.fleet.Fleet`.

How IR-SIM integrates
---------------------
IR-SIM steps ``[x, y, θ]⁺ = [x, y, θ] + dt·(v cos θ, v sin θ, ω)`` (explicit Euler, read
from ``irsim.lib.algorithm.kinematics.differential_kinematics``), and a control step of
``h`` is ``M = h / dt`` such steps with ``(v, ω)`` held. The heading is then exact at every
sub-step (ω is constant), and the axle centre's displacement over a sub-step differs from
the exact arc by at most ``|v||ω| dt²/2``; so over a control step the look-ahead point (which
moves with the centre plus the exact heading term) is at most

    e_Euler = v_max ω_max h dt / 2                                      (:func:`euler_bound`)

from where segsets' exact model puts it, and for the *same* ``(v, ω)`` commands the two
drift apart by at most ``K·e_Euler`` after ``K`` steps (the headings stay equal, so the
errors only add). That is the tolerance of the agreement test
(``tests/test_irsim_plant.py``). In closed loop the controller re-plans from IR-SIM's
positions each step, so the mismatch enters as a per-step disturbance of at most
``e_Euler`` (4.7e-4 m for the Waffle Pi at h = 0.2 s, dt = 0.01 s), not as a drift.

Importing irsim switches the matplotlib backend and prints to stdout; it is imported here
only, lazily, with stdout captured and the previous backend restored
(:func:`segsets.plot.backend_kept`), and its logger set to
``ERROR``. Without the package, :func:`require_irsim` raises one :class:`IRSimMissingError`
(exit 2 at the CLI) saying how to install it (``pip install "segsets[robots]"``).
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import tempfile
from typing import Any

import numpy as np
from numpy.typing import NDArray

from segsets.errors import ParameterError
from segsets.robots import KinematicPlant, RobotModel

__all__ = ["IRSimMissingError", "IRSimPlant", "IRSimWorld", "euler_bound", "require_irsim"]

FloatArray = NDArray[np.float64]

#: IR-SIM sub-steps per control step by default (dt = h / 20).
DEFAULT_SUBSTEPS: int = 20


class IRSimMissingError(ParameterError):
    """The optional package ``ir-sim`` is not installed."""


def require_irsim() -> Any:
    """Import ``irsim`` quietly (see the module docstring); its module, or one clear error."""
    from segsets.plot import backend_kept  # the one module that imports matplotlib

    buf = io.StringIO()
    try:
        with backend_kept(), contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
            import irsim
    except ImportError:
        raise IRSimMissingError(
            "--plant irsim: the optional package 'ir-sim' is not installed "
            "(pip install 'ir-sim>=2.12', or pip install -e '.[robots]')"
        ) from None
    return irsim


def euler_bound(model: RobotModel, h: float, dt: float) -> float:
    """Per control step, how far IR-SIM's Euler sub-steps put a point from the exact arc.

    ``e_Euler = v_max · ω_max · h · dt / 2`` (see the module docstring).

    Parameters
    ----------
    model : RobotModel
        Gives the limits ``v_max`` (m/s) and ``omega_max`` (rad/s).
    h : float
        The control step (s).
    dt : float
        IR-SIM's step (s), ``h / substeps``.

    Returns
    -------
    float
        The bound (m).
    """
    return model.v_max * model.omega_max * h * dt / 2.0


def _yaml(model: RobotModel, poses: FloatArray, dt: float) -> str:
    lo = np.floor(poses[:, :2].min(axis=0)) - 5.0
    size = np.ceil(poses[:, :2].max(axis=0)) + 5.0 - lo
    lines = [
        "world:",
        f"  height: {float(size[1])!r}",
        f"  width: {float(size[0])!r}",
        f"  step_time: {dt!r}",
        f"  sample_time: {dt!r}",
        f"  offset: [{float(lo[0])!r}, {float(lo[1])!r}]",
        "  collision_mode: unobstructed",
        "robot:",
    ]
    for x, y, th in poses:
        lines += [
            "  - kinematics: {name: diff}",
            f"    shape: {{name: circle, radius: {float(model.radius)!r}}}",
            f"    state: [{float(x)!r}, {float(y)!r}, {float(th)!r}]",
            f"    vel_max: [{float(model.v_max)!r}, {float(model.omega_max)!r}]",
            f"    vel_min: [{-float(model.v_max)!r}, {-float(model.omega_max)!r}]",
        ]
    return "\n".join(lines) + "\n"


class IRSimWorld:
    """A headless IR-SIM environment of ``n`` differential-drive robots.

    Parameters
    ----------
    model : RobotModel
    poses : array (n, 3)
        Start poses ``(x, y, θ)`` of the axle centres.
    dt : float
        IR-SIM's step (s).

    Attributes
    ----------
    contacts : list of (substep, i, j)
        Every sub-step at which IR-SIM flagged robots ``i < j`` (indices) in contact.
    """

    def __init__(self, model: RobotModel, poses: Any, *, dt: float) -> None:
        irsim = require_irsim()
        P = np.asarray(poses, dtype=float)
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
            raise ParameterError(f"dt: expected a number > 0, got {dt!r}")
        self.model, self.dt, self.n = model, float(dt), P.shape[0]
        fd, path = tempfile.mkstemp(suffix=".yaml", prefix="segsets-irsim-")
        try:
            with os.fdopen(fd, "w") as fh:
                fh.write(_yaml(model, P, self.dt))
            buf = io.StringIO()
            with contextlib.redirect_stdout(buf):
                self.env = irsim.make(path, headless=True, log_level="ERROR")
        finally:
            os.unlink(path)
        self.robots = list(self.env.robot_list)
        if len(self.robots) != self.n:  # pragma: no cover - IR-SIM contract
            raise ParameterError(f"IR-SIM built {len(self.robots)} robots, expected {self.n}")
        self._index = {r.name: i for i, r in enumerate(self.robots)}
        self.substeps = 0
        self.contacts: list[tuple[int, int, int]] = []

    def poses(self) -> FloatArray:
        """The robots' ``(x, y, θ)`` as IR-SIM has them."""
        return np.array([np.asarray(r.state, dtype=float).ravel()[:3] for r in self.robots])

    def set_poses(self, poses: Any) -> None:
        """Teleport robots (a relocation)."""
        for r, p in zip(self.robots, np.asarray(poses, dtype=float), strict=True):
            r.set_state([float(p[0]), float(p[1]), float(p[2])])

    def step(self, vw: Any, *, count: int = 1) -> None:
        """``count`` IR-SIM steps with ``(v, ω)`` per robot held; contacts recorded."""
        acts = [np.asarray(a, dtype=float).reshape(2, 1) for a in np.asarray(vw, dtype=float)]
        ids = list(range(self.n))
        for _ in range(int(count)):
            self.env.step(acts, action_id=ids)
            self.substeps += 1
            for i, r in enumerate(self.robots):
                if r.collision:
                    for o in r.collision_obj:
                        j = self._index.get(o.name)
                        if j is not None and i < j:
                            self.contacts.append((self.substeps, i, j))

    def close(self) -> None:
        with contextlib.suppress(Exception), contextlib.redirect_stdout(io.StringIO()):
            self.env.end(0)


class IRSimPlant(KinematicPlant):
    """:class:`~segsets.robots.KinematicPlant` whose world is IR-SIM (``M`` sub-steps a step).

    Parameters
    ----------
    model : RobotModel
    substeps : int
        IR-SIM steps per control step (``dt = h / substeps``).
    targets, heading_noise, rng
        As for :class:`~segsets.robots.KinematicPlant`.

    Attributes
    ----------
    world : IRSimWorld
        Built at ``reset``; its ``contacts`` are IR-SIM's.
    """

    def __init__(
        self,
        model: RobotModel,
        *,
        substeps: int = DEFAULT_SUBSTEPS,
        targets: Any = None,
        heading_noise: float = 0.0,
        rng: Any = None,
    ) -> None:
        super().__init__(model, targets=targets, heading_noise=heading_noise, rng=rng)
        if isinstance(substeps, bool) or not isinstance(substeps, int) or not 1 <= substeps:
            raise ParameterError(f"substeps: expected an integer >= 1, got {substeps!r}")
        if substeps > 10_000:
            raise ParameterError(f"substeps: at most 10000, got {substeps}")
        self.substeps = substeps
        self.world: IRSimWorld | None = None
        require_irsim()  # fail before any work when the package is missing

    def _set_poses(self, poses: FloatArray) -> None:
        if self.world is None:
            self.world = IRSimWorld(self.model, poses, dt=self.h / self.substeps)
        else:
            self.world.set_poses(poses)
        self.pose = self.world.poses()

    def _drive(self, vw: FloatArray) -> None:
        assert self.world is not None
        self.world.step(vw, count=self.substeps)
        self.pose = self.world.poses()

    def reset(self, x0: FloatArray, A: FloatArray, B: FloatArray) -> None:
        """Close any previous IR-SIM world and start a new one with the robots at ``x0``.

        As :meth:`segsets.robots.KinematicPlant.reset`; the world (IR-SIM step
        ``dt = h / substeps``) is built when the poses are first set.

        Parameters
        ----------
        x0 : ndarray, shape (n, 2)
            Start positions of the look-ahead points (m).
        A, B : ndarray, shapes (2, 2)
            The point model; must be ``A = I, B = hI``.
        """
        if self.world is not None:
            self.world.close()
            self.world = None
        super().reset(x0, A, B)

    def contact_steps(self) -> list[tuple[int, int, int]]:
        """``(control step, i, j)`` with an IR-SIM contact of robots ``i < j`` in that step."""
        if self.world is None:
            return []
        M = self.substeps
        return sorted({((s - 1) // M, i, j) for s, i, j in self.world.contacts})

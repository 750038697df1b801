"""The robot figures of segsets.plot (Fig. 5/6 style) and the animation with headings."""

from __future__ import annotations

import numpy as np
from _robot_formations import dense_formation

from segsets.plot import (
    robot_snapshots_figure,
    robot_trajectory_figure,
    save_figure,
    write_robot_animation,
)
from segsets.robots import KinematicPlant, fold_formation, start_targets
from segsets.sim import Perturbation, auto_horizon, simulate


def _run():
    fm, f = fold_formation(dense_formation(0))
    T = start_targets(fm)
    plant = KinematicPlant(f.model, targets=lambda x: T, heading_noise=0.3, rng=0)
    res = simulate(
        fm,
        steps=6,
        horizon=auto_horizon(fm).horizon,
        plant=plant,
        perturbations=(Perturbation(3, 2, (0.1, 0.05)),),
    )
    return res, plant.pose_log(), f.model.radius


def test_robot_figures_draw_bodies_headings_and_perturbations(tmp_path):
    res, poses, radius = _run()
    fig = robot_trajectory_figure(res, poses, radius)
    ax = fig.axes[0]
    circles = [p for p in ax.patches if type(p).__name__ == "Circle"]
    # n final bodies + one dashed circle per perturbation + one circle per final group
    assert len(circles) == res.n_robots + len(res.perturbations) + len(set(res.groups))
    assert any(p.get_linestyle() == "--" for p in circles)
    arrows = [t for t in ax.texts if getattr(t, "arrow_patch", None) is not None]
    assert len(arrows) == res.n_robots + len(res.perturbations)  # headings + jumps
    snaps = robot_snapshots_figure(res, poses, radius)
    titles = [a.get_title() for a in snaps.axes]
    assert "step 3: robot 2 perturbed" in titles and titles[0] == "step 0"
    p = save_figure(fig, tmp_path / "robots.png")
    assert p.stat().st_size > 0


def test_robot_animation_has_one_frame_per_step(tmp_path):
    from PIL import Image

    res, poses, radius = _run()
    out = write_robot_animation(res, poses, radius, tmp_path / "a.gif")
    with Image.open(out) as im:
        assert im.n_frames == poses.shape[0]
    assert not list(tmp_path.glob(".*frames*"))
    assert np.isfinite(poses).all()

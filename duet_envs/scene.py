"""Scene composition: a task's MJCF (which includes the arena) with both robots attached.

Robots are attached under the prefixes "g1/" and "vega1/" at the world origin: G1's pelvis is a
mocap body placed at reset, Vega1's base joints (slide x, slide y, hinge yaw) are world
coordinates. Nothing here depends on the episode: the model compiles once per env.

The third-person camera "overview" (`render_mode="rgb_array"`) is the arena's; a task moves it to
frame its own scene with its `overview_camera` class variable, (position, look-at point) in world
metres, which `build_scene` turns into the camera's pose (level: the image's horizontal axis
stays parallel to the floor).
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from duet_envs._assets import asset_path
from duet_envs.robots import ROBOTS

OVERVIEW_CAMERA = "overview"


def look_at_xyaxes(position: Sequence[float], target: Sequence[float]) -> np.ndarray:
    """MuJoCo's `xyaxes` (the camera frame's x and y axes, world) of a camera at `position`
    looking at `target`, its x axis level (MuJoCo cameras look along their -z)."""
    forward = np.asarray(target, float) - np.asarray(position, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, (0.0, 0.0, 1.0))
    if np.linalg.norm(right) < 1e-9:
        raise ValueError("an overview camera looking straight up or down has no level image axis")
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return np.concatenate([right, up])


def build_scene(scene_file: str, *, offscreen_size: tuple[int, int] = (480, 640),
                overview_camera: tuple[Sequence[float], Sequence[float]] | None = None) -> mujoco.MjSpec:
    """Load `assets/<scene_file>` and attach both robots. `offscreen_size` is (height, width) of
    the largest image any renderer of this model will draw. `overview_camera`: (position,
    look-at point) of the third-person camera (world, m); None keeps the arena's."""
    spec = mujoco.MjSpec.from_file(str(asset_path(scene_file)))
    for name, robot in ROBOTS.items():
        frame = spec.worldbody.add_frame(name=f"{name}_mount")
        spec.attach(robot.build(), prefix=f"{name}/", frame=frame)
    height, width = offscreen_size
    spec.visual.global_.offheight = max(int(spec.visual.global_.offheight), int(height))
    spec.visual.global_.offwidth = max(int(spec.visual.global_.offwidth), int(width))
    if overview_camera is not None:
        position, target = overview_camera
        camera = spec.camera(OVERVIEW_CAMERA)
        camera.pos = np.asarray(position, float)
        camera.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
        camera.alt.xyaxes = look_at_xyaxes(position, target)
    return spec


def compile_task_scene(task_cls, *, offscreen_size: tuple[int, int] = (480, 640)) -> mujoco.MjModel:
    """`task_cls`'s scene as every env compiles it: both robots attached, its overview camera
    placed, its `edit_scene` applied. `offscreen_size` as `build_scene`'s."""
    spec = build_scene(task_cls.scene_file, offscreen_size=offscreen_size,
                       overview_camera=getattr(task_cls, "overview_camera", None))
    task_cls.edit_scene(spec)
    return spec.compile()

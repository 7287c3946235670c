"""Scene composition: a task's MJCF (which includes the arena) with both robots attached.

Robots are attached under the prefixes "g1/" and "vega1/" at the world origin: G1's pelvis is a
mocap body placed at reset, Vega1's base joints (slide x, slide y, hinge yaw) are world
coordinates. Nothing here depends on the episode: the model compiles once per env.
"""

from __future__ import annotations

import mujoco

from duet_envs._assets import asset_path
from duet_envs.robots import ROBOTS


def build_scene(scene_file: str, *, offscreen_size: tuple[int, int] = (480, 640)) -> mujoco.MjSpec:
    """Load `assets/<scene_file>` and attach both robots. `offscreen_size` is (height, width) of
    the largest image any renderer of this model will draw."""
    spec = mujoco.MjSpec.from_file(str(asset_path(scene_file)))
    for name, robot in ROBOTS.items():
        frame = spec.worldbody.add_frame(name=f"{name}_mount")
        spec.attach(robot.build(), prefix=f"{name}/", frame=frame)
    height, width = offscreen_size
    spec.visual.global_.offheight = max(int(spec.visual.global_.offheight), int(height))
    spec.visual.global_.offwidth = max(int(spec.visual.global_.offwidth), int(width))
    return spec

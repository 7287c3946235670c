"""The third-person view (`render_mode="rgb_array"`, camera "overview") frames both robots in every
task: their roots (and the floor under them), heads, hands and pose keypoints project inside the
image with a margin at reset, over several seeds; the rendered frame is not blank and shows both
robots."""

import mujoco
import numpy as np
import pytest

from duet_envs.env import RENDER_SIZE, DuetEnv
from duet_envs.registration import TASKS

MARGIN = 0.04  # of the image's width and height, on each side
SEEDS = range(5)


def project(model, data, camera: int, points: np.ndarray) -> np.ndarray:
    """Pixel coordinates (u right, v down) of world `points` (n, 3) in a RENDER_SIZE image of a
    pinhole `camera` (its pose from data.cam_xpos / cam_xmat, its fovy from the model); NaN for
    points behind it."""
    height, width = RENDER_SIZE
    rot = data.cam_xmat[camera].reshape(3, 3)  # columns: the camera's x (right), y (up), z (backward)
    local = (points - data.cam_xpos[camera]) @ rot
    depth = -local[:, 2]
    tan_y = np.tan(np.radians(model.cam_fovy[camera]) / 2)
    x = local[:, 0] / depth / (tan_y * width / height)
    y = local[:, 1] / depth / tan_y
    uv = np.stack([(1 + x) / 2 * width, (1 - y) / 2 * height], axis=1)
    uv[depth <= 0] = np.nan
    return uv


def robot_points(env) -> dict[str, np.ndarray]:
    """What must be in view of each robot: its root and the floor under it, its head (camera),
    hands (grasp sites) and pose keypoints."""
    d = env.data
    out = {}
    for name, h in env.robots.items():
        root = d.xpos[h.root_body]
        out[name] = np.concatenate([root[None], [[root[0], root[1], 0.0]], d.cam_xpos[h.camera][None],
                                    d.site_xpos[h.grasp_sites], d.site_xpos[h.keypoint_sites]])
    return out


@pytest.mark.parametrize("task", list(TASKS))
def test_the_overview_frames_both_robots_at_reset(task):
    env = DuetEnv(task=task, render_mode="rgb_array")
    camera = env.model.camera("overview").id
    height, width = RENDER_SIZE
    for seed in SEEDS:
        env.reset(seed=seed)
        for name, points in robot_points(env).items():
            uv = project(env.model, env.data, camera, points)
            assert np.isfinite(uv).all(), f"{task} seed {seed}: part of {name} is behind the overview camera"
            inside = ((uv[:, 0] >= MARGIN * width) & (uv[:, 0] <= (1 - MARGIN) * width)
                      & (uv[:, 1] >= MARGIN * height) & (uv[:, 1] <= (1 - MARGIN) * height))
            assert inside.all(), (f"{task} seed {seed}: {name} points {np.round(uv[~inside]).tolist()} outside the "
                                  f"{width} x {height} overview with a {MARGIN:.0%} margin")
    # The frame itself: not blank, and both robots visible (segmentation: each robot's geoms cover
    # a fair share of the image).
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (height, width, 3) and frame.dtype == np.uint8 and frame.std() > 5.0
    renderer = mujoco.Renderer(env.model, height, width)
    renderer.enable_segmentation_rendering()
    renderer.update_scene(env.data, camera="overview")
    seg = renderer.render()
    renderer.close()
    geoms = seg[..., 0][seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)]
    bodies = env.model.geom_bodyid[geoms]
    for name in env.robots:
        prefix = f"{name}/"
        mine = np.array([(env.model.body(b).name or "").startswith(prefix) for b in range(env.model.nbody)])
        share = mine[bodies].sum() / (height * width)
        assert share > 0.01, f"{task}: {name} covers {share:.2%} of the overview frame"
    # The projection agrees with the renderer: G1's head camera lies on G1's head, in view.
    u, v = project(env.model, env.data, camera, env.data.cam_xpos[env.robots["g1"].camera][None])[0]
    patch = seg[max(int(v) - 6, 0):int(v) + 7, max(int(u) - 6, 0):int(u) + 7]
    patch_geoms = patch[..., 0][patch[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)]
    assert any((env.model.body(env.model.geom_bodyid[g]).name or "").startswith("g1/") for g in patch_geoms)
    env.close()

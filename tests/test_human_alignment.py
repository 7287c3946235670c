"""The simulated people land in the robots' frame: after R_role (derived from each recording's
master camera) every person faces +x with the left shoulder on +y, and a person walking forward
gives a positive vx, as the robots do; recordings state their R_role and it survives the disk."""

import json

import numpy as np
import pytest

from duet_envs.constants import CONTROL_HZ
from duet_envs.human.pipeline.pose import (HUMAN_SPEED_SCALE, base_velocity, euler_intrinsic_xyz, human_pose,
                                           role_rotation_deg, rotation_intrinsic_xyz)
from duet_envs.human.sim.alignment import alignment, camera_axes
from duet_envs.human.sim.record import simulated_role_rotation_deg
from duet_envs.human.sim.scene import HumanScene, human_tasks
from duet_envs.registration import make_task

ROLES = ("g1", "vega1")
TASKS = [t for t in human_tasks() if not t.endswith("-OOD")]


@pytest.fixture(scope="module", params=TASKS)
def played(request):
    """(task, camera pose, the first 3 s of seed 0's people: world keypoints per role)."""
    scene = HumanScene(request.param, master_size=(48, 64), head_size=16)
    ep = scene.run(0, render=False, keep_vertices=False, max_seconds=3.0)
    yield request.param, scene.master_pose(), {r: ep.control_keypoints[r] for r in ROLES}
    scene.close()


def _rotations(task, camera_rot):
    return [rotation_intrinsic_xyz(d) for d in simulated_role_rotation_deg(task, camera_rot)]


def test_every_person_faces_x_with_the_left_shoulder_on_y(played):
    task, (cam_pos, cam_rot), world = played
    for role, rotation in zip(ROLES, _rotations(task, cam_rot)):
        a = alignment(camera_axes(world[role], cam_pos, cam_rot), rotation)
        assert a["faces_x"] == 1.0 and a["left_on_y"] == 1.0, (task, role, a)


def _walk(keypoints: np.ndarray, yaw: float, speed: float, frames: int, turn: float = 0.0) -> np.ndarray:
    """(frames, 70, 3): one person's keypoints turned to face world heading `yaw`, then walked
    forward at `speed` (m/s) and turned at `turn` (rad/s) about their mid-hip, at CONTROL_HZ."""
    from duet_envs.human.mhr70 import LEFT_HIP, LEFT_SHOULDER, RIGHT_HIP, RIGHT_SHOULDER

    across = keypoints[LEFT_SHOULDER] - keypoints[RIGHT_SHOULDER]
    facing = np.arctan2(-across[0], across[1])  # (left x up) points forward
    centre = keypoints[[LEFT_HIP, RIGHT_HIP]].mean(axis=0) * [1.0, 1.0, 0.0]
    out = []
    for i in range(frames):
        t = i / CONTROL_HZ
        a = yaw - facing + turn * t
        rz = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
        out.append((keypoints - centre) @ rz.T + centre + speed * t * np.array([np.cos(yaw), np.sin(yaw), 0.0]))
    return np.asarray(out)


def test_walking_forward_gives_positive_vx_and_turning_left_positive_wz(played):
    task, (cam_pos, cam_rot), world = played
    yaw = make_task(task).working_yaw[1]
    rotation = _rotations(task, cam_rot)[1]
    walked = camera_axes(_walk(world["vega1"][0], yaw, 0.5, 10), cam_pos, cam_rot)
    v = base_velocity(walked, rotation, 1.0 / CONTROL_HZ)
    assert np.allclose(v[:, 0], 0.5 * HUMAN_SPEED_SCALE, atol=1e-6) and np.allclose(v[:, 1:], 0.0, atol=1e-6)
    turned = camera_axes(_walk(world["vega1"][0], yaw, 0.0, 10, turn=0.4), cam_pos, cam_rot)
    assert np.allclose(base_velocity(turned, rotation, 1.0 / CONTROL_HZ)[:, 2], 0.4 * HUMAN_SPEED_SCALE, atol=1e-6)


def test_the_papers_angles_mirror_some_people_here():
    # Why recordings state their own R_role: with this simulation's cameras the paper's angles
    # turn Board Tilting's people to face -x.
    scene = HumanScene("BoardTilting", master_size=(48, 64), head_size=16)
    ep = scene.run(0, render=False, keep_vertices=False, max_seconds=1.0)
    cam_pos, cam_rot = scene.master_pose()
    scene.close()
    for role, degrees in zip(ROLES, role_rotation_deg("BoardTilting")):
        a = alignment(camera_axes(ep.control_keypoints[role], cam_pos, cam_rot), rotation_intrinsic_xyz(degrees))
        assert a["faces_x"] == 0.0, (role, a)


def test_euler_angles_round_trip():
    rng = np.random.default_rng(0)
    for degrees in [*rng.uniform(-170, 170, (20, 3)) * [1, 0.5, 1], (10.0, 90.0, 0.0), (0.0, -90.0, 0.0)]:
        r = rotation_intrinsic_xyz(degrees)
        assert np.allclose(rotation_intrinsic_xyz(euler_intrinsic_xyz(r)), r, atol=1e-9)


def test_human_pose_uses_the_stated_rotation_or_the_papers():
    rng = np.random.default_rng(1)
    people = rng.normal(size=(2, 4, 70, 3))
    stated = ((0.0, 0.0, 30.0), (5.0, 0.0, -60.0))
    assert np.array_equal(human_pose(*people, "BoardTilting", 0.1),
                          human_pose(*people, "BoardTilting", 0.1, role_rotation_deg("BoardTilting")))
    assert not np.allclose(human_pose(*people, "BoardTilting", 0.1), human_pose(*people, "BoardTilting", 0.1, stated))


def test_recordings_state_their_role_rotation(tmp_path):
    from duet_envs.human.pipeline.recording import RecordingError, read_recording, write_recording
    from duet_envs.human.sim.record import simulated_recording

    scene = HumanScene("DollPassing", master_size=(48, 64), head_size=16)
    ep = scene.run(0, max_seconds=0.5)
    scene.close()
    rec, _ = simulated_recording(ep)
    assert np.allclose(rec.role_rotation_deg, simulated_role_rotation_deg("DollPassing", ep.master_pose[1]))
    path = write_recording(tmp_path / "rec", rec, clip_seconds=0.5)
    back, meta = read_recording(path)
    assert np.allclose(back.role_rotation_deg, rec.role_rotation_deg)
    meta["role_rotation_deg"] = {"g1": [0, 0]}
    (path / "recording.json").write_text(json.dumps(meta))
    with pytest.raises(RecordingError, match="role_rotation_deg"):
        read_recording(path)

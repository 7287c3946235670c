"""Retargeting human keypoints to the robots (duet_envs.retarget)."""

import numpy as np
import pytest

from duet_envs.retarget import (
    CONFIGS,
    HUMAN_HAND,
    Retargeter,
    check_keypoints,
    estimate_height,
    human_frames,
    robot_as_human,
)
from duet_envs.robots import ROBOTS


def _configurations(robot, n, rng):
    """Arm configurations around home (rad), waist / torso at home."""
    r = ROBOTS[robot]
    out = []
    for _ in range(n):
        q = r.home_qpos().copy()
        q[r.arm_mask()] += rng.uniform(-0.4, 0.4, r.arm_mask().sum())
        out.append(np.clip(q, r.joint_limits[:, 0], r.joint_limits[:, 1]))
    return out


@pytest.mark.parametrize("robot", ["g1", "vega1"])
def test_the_robots_own_keypoints_retarget_back_to_its_hands(robot):
    rng = np.random.default_rng(0)
    retarget = Retargeter(robot)
    for q in _configurations(robot, 3, rng):
        keypoints = robot_as_human(robot, q)
        assert keypoints.shape == (70, 3)
        retarget.reset()
        solved = retarget(keypoints)
        assert solved.shape == (ROBOTS[robot].n_joints,)
        error = np.linalg.norm(retarget.hand_positions(solved) - retarget.hand_positions(q), axis=1)
        assert error.max() < 1e-3, error  # metres
        # Their orientations too: the hand frames carry them.
        for site in ROBOTS[robot].grasp_sites:
            _, rot = retarget.frame_pose(site)
            want = retarget.fk(q).site(site).xmat.reshape(3, 3)
            assert np.degrees(np.arccos(np.clip((np.trace(rot.T @ want) - 1) / 2, -1, 1))) < 1.0


@pytest.mark.parametrize("robot", ["g1", "vega1"])
def test_nine_joints_place_the_hands_along_the_forearms(robot):
    """The nine joints hold no hand: the tables lead with the hand placed a human hand's length
    along the forearm (that target is reached); the robot's hand itself lands within a hand's
    length of where it was, its wrist pose not being in the nine joints."""
    rng = np.random.default_rng(1)
    retarget = Retargeter(robot)
    wrists = ROBOTS[robot].keypoints[1:3]
    for q in _configurations(robot, 2, rng):
        nine = robot_as_human(robot, q, form="nine")
        assert nine.shape == (9, 3) and np.allclose(nine[0], 0.0)
        retarget.reset()
        solved = retarget(nine)
        errors = retarget.position_errors()
        sites = ROBOTS[robot].grasp_sites
        assert max(errors[sites[0]], errors[sites[1]]) < 5e-3
        # The hand target: HUMAN_HAND beyond the wrist's, along the person's elbow-to-wrist line;
        # the wrist's target is the robot's own wrist (scale 1).
        for site, wrist, w, e in zip(sites, wrists, (1, 2), (3, 4)):
            forearm = nine[w] - nine[e]
            wrist_target = retarget.last_targets[wrist][0]
            np.testing.assert_allclose(wrist_target, retarget.fk(q).site(wrist).xpos, atol=1e-9)
            np.testing.assert_allclose(retarget.last_targets[site][0],
                                       wrist_target + HUMAN_HAND * forearm / np.linalg.norm(forearm), atol=1e-9)
        assert solved.shape == (ROBOTS[robot].n_joints,)


def test_height_scale_and_offsets_follow_the_table():
    retarget = Retargeter("g1")
    keypoints = robot_as_human("g1", ROBOTS["g1"].home_qpos())
    base = retarget.targets(keypoints)
    taller = Retargeter("g1", human_height=2.0 * CONFIGS["g1"].reference_height).targets(keypoints)
    offset = np.array(CONFIGS["g1"].root_offset)
    for name, (p, _) in base.items():
        # Twice the height: half the distance from the root, for every entry.
        np.testing.assert_allclose(taller[name][0] - offset, _without_offset(base, name, p, offset) / 2
                                   + _offset_part(name, base), atol=1e-9)
    # A person shifted and turned in the world retargets to the same targets (root frame).
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    moved = keypoints @ turn.T + np.array([2.0, -1.0, 0.3])
    for name, (p, r) in Retargeter("g1").targets(moved).items():
        np.testing.assert_allclose(p, base[name][0], atol=1e-9)
        np.testing.assert_allclose(r, base[name][1], atol=1e-9)


def _offset_part(name, targets):
    match = next(m for m in CONFIGS["g1"].mhr70 if m.robot == name)
    return targets[name][1] @ np.asarray(match.position_offset)


def _without_offset(targets, name, p, offset):
    return p - offset - _offset_part(name, targets)


def test_human_frames_and_height():
    keypoints = robot_as_human("vega1", ROBOTS["vega1"].home_qpos())
    frames = human_frames(keypoints)
    for p, r in frames.values():
        assert p.shape == (3,)
        if r is not None:
            np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-9)
            assert np.linalg.det(r) == pytest.approx(1.0)
    assert frames["root"][0][2] == pytest.approx(0.0)  # on the ground, under the mid-hip
    # robot_as_human puts the neck at 0.82 H + 0.05 (shoulders plus a neck): the estimate is in range.
    assert 1.6 < estimate_height(keypoints) < 1.9


def test_bad_keypoints_give_clear_errors():
    retarget = Retargeter("vega1")
    with pytest.raises(ValueError, match=r"shape \(17, 3\), expected \(70, 3\) \(mhr70\) or \(9, 3\)"):
        retarget(np.zeros((17, 3)))
    keypoints = robot_as_human("vega1", ROBOTS["vega1"].home_qpos())
    keypoints[41, 1] = np.nan
    with pytest.raises(ValueError, match=r"NaN or inf at keypoint \[41\]"):
        retarget(keypoints)
    seq = np.zeros((4, 9, 3))
    seq[2, 5, 0] = np.inf
    with pytest.raises(ValueError, match=r"NaN or inf at \(frame, keypoint\) \[\[2, 5\]\]"):
        retarget.retarget_sequence(seq)
    with pytest.raises(ValueError, match="expected \\(T, 70, 3\\) or \\(T, 9, 3\\)"):
        retarget.retarget_sequence(np.zeros((70, 3)))
    with pytest.raises(ValueError, match="numeric array"):
        check_keypoints([["a", "b", "c"]] * 9)
    collapsed = np.zeros((70, 3))  # every point on one spot: no hips to take a heading from
    with pytest.raises(ValueError, match="degenerate human keypoints: the hips' horizontal span"):
        retarget(collapsed)
    with pytest.raises(ValueError, match="human_height"):
        Retargeter("g1", human_height=-1.0)
    with pytest.raises(ValueError, match="config is for 'g1'"):
        Retargeter("vega1", CONFIGS["g1"])


def test_a_sequence_is_warm_started_and_deterministic():
    q0 = ROBOTS["g1"].home_qpos()
    frames = np.stack([robot_as_human("g1", q0 + 0.02 * t * ROBOTS["g1"].arm_mask()) for t in range(5)])
    a = Retargeter("g1").retarget_sequence(frames)
    b = Retargeter("g1").retarget_sequence(frames)
    assert a.shape == (5, 17) and np.array_equal(a, b)


def _human_dataset(path, frames=10):
    from duet_envs.human.pipeline.dataset import write_human_dataset
    from duet_envs.retarget import nine_joints_of

    people = {}
    for name in ROBOTS:
        q0 = ROBOTS[name].home_qpos()
        people[name] = np.stack([robot_as_human(name, q0 + 0.03 * t * ROBOTS[name].arm_mask()) for t in range(frames)])
    pose = np.concatenate([nine_joints_of(people["g1"]).reshape(frames, 27),
                           nine_joints_of(people["vega1"]).reshape(frames, 27),
                           np.tile([0.15, 0.0, 0.3], (frames, 1))], axis=1)
    images = np.arange(frames, dtype=np.uint8)[:, None, None, None] * np.ones((1, 8, 8, 3), np.uint8)
    write_human_dataset(path, "BoardTilting", [{"pose": pose, "g1_rgb": images, "vega1_rgb": images, "seed": 0}])
    return pose


@pytest.mark.parametrize("source", ["pose", "simulation"])
def test_a_human_dataset_becomes_a_joint_space_robot_dataset(tmp_path, source):
    from duet_envs.datasets import DemoDataset
    from duet_envs.retarget import retarget_human_dataset

    pose = _human_dataset(tmp_path / "human.hdf5")
    summary = retarget_human_dataset(tmp_path / "human.hdf5", tmp_path / "robot.hdf5", source=source)
    assert summary["episodes"] == 1 and summary["vega1_hand_error_mm"]["mean"] >= 0.0
    with DemoDataset(tmp_path / "robot.hdf5", task="BoardTilting") as ds:
        assert ds.modality == "robot" and ds.meta["source"] == f"retargeted-human:{source}"
        assert not ds.meta["retarget"]["replayable"] and ds.lengths.tolist() == [15]  # 9 intervals x 1.5 + 1
        ep = ds.episode(0)
        assert ep["action/joints"].shape == (15, 41) and ep["milestones"].shape == (15, 2)
        # Human speed -> robot speed: the base velocity divided by 1.5.
        np.testing.assert_allclose(ep["action/base_velocity"], np.tile([0.1, 0.0, 0.2], (15, 1)), atol=1e-6)
        # Images are the human's, nearest in time.
        assert ds.images(0, "g1_rgb", slice(None))[:, 0, 0, 0].tolist() == [0, 1, 1, 2, 3, 3, 4, 5, 5, 6, 7, 7, 8, 9, 9]
        # The pose is the robots' own (forward kinematics), head-relative: the head entries are 0.
        assert np.allclose(ep["obs/pose"][:, 0:3], 0.0) and np.allclose(ep["obs/pose"][:, 27:30], 0.0)
        window = ds.window(0, 3, history=2, horizon=4)
        assert window["action_joints"].shape == (4, 41)
    if source == "pose":
        assert summary["g1_hand_error_mm"]["frames"] == "hands along the forearm"
        assert np.array_equal(pose.shape, (10, 57))


def test_converting_a_robot_dataset_is_refused(tmp_path):
    from duet_envs.retarget import retarget_human_dataset

    _human_dataset(tmp_path / "human.hdf5", frames=3)
    retarget_human_dataset(tmp_path / "human.hdf5", tmp_path / "robot.hdf5", time_scale=1.0)
    with pytest.raises(ValueError, match="modality 'robot', expected a human dataset"):
        retarget_human_dataset(tmp_path / "robot.hdf5", tmp_path / "again.hdf5")
    with pytest.raises(ValueError, match="unknown source"):
        retarget_human_dataset(tmp_path / "human.hdf5", tmp_path / "x.hdf5", source="video")
    with pytest.raises(FileExistsError):
        retarget_human_dataset(tmp_path / "human.hdf5", tmp_path / "robot.hdf5")

"""Simulated human demonstrators: the body, the scene scored by the task's milestones, the cameras,
the simulated estimator through the pipeline, the recording layout and the commands."""

import json
import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

import duet_envs
from duet_envs.human.sim import body as B

# Exact depth: these tests hold the pipeline to the truth (tests/test_depth.py has the noisy kind).
SMALL = dict(master_size=(240, 320), head_size=16, depth_noise=False)


@pytest.fixture(scope="module")
def scene():
    from duet_envs.human.sim.scene import HumanScene

    s = HumanScene("BoardTilting", **SMALL)
    yield s
    s.close()


@pytest.fixture(scope="module")
def short_episode(scene):
    return scene.run(seed=3, max_seconds=0.5)


def test_capsule_mesh_is_closed_and_outward():
    verts, faces = B.capsule_mesh(0.1, 0.05)
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    volume = np.sum(np.einsum("ij,ij->i", a, np.cross(b, c))) / 6
    assert volume == pytest.approx(np.pi * 0.05 ** 2 * 0.2 + 4 / 3 * np.pi * 0.05 ** 3, rel=0.01)
    # Closed: every edge is shared by exactly two faces, in opposite directions.
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    forward = {tuple(e) for e in edges.tolist()}
    assert len(forward) == len(edges) and all((b_, a_) in forward for a_, b_ in forward)


def test_skeleton_keypoints_follow_the_mhr70_convention_and_human_proportions():
    p = B.Posture(0.3, -0.2, 0.5, hands=B.rest_hands(0.3, -0.2, 0.5))
    sk = B.forward(p)
    kp = sk.keypoints
    assert kp.shape == (70, 3) and np.isfinite(kp).all() and sk.reach_error == 0.0
    fwd, left = np.array([np.cos(0.5), np.sin(0.5), 0]), np.array([-np.sin(0.5), np.cos(0.5), 0])
    # Left points lie to the person's left: shoulders 5/6, elbows 7/8, hips 9/10, wrists 62/41, ears 3/4.
    for li, ri in ((5, 6), (7, 8), (9, 10), (62, 41), (3, 4), (67, 68), (13, 14)):
        assert (kp[li] - kp[ri]) @ left > 0.05, (li, ri)
    assert (kp[0] - kp[69]) @ fwd > 0.05            # the nose ahead of the neck
    assert kp[69][2] == pytest.approx(B.HIP_HEIGHT + B.SPINE)  # neck 1.44 m: taller than G1 (1.32 m overall)
    arm = np.linalg.norm(kp[5] - kp[7]) + np.linalg.norm(kp[7] - kp[62])
    assert arm == pytest.approx(B.UPPER_ARM + B.FOREARM)      # 0.55 m, G1's is 0.38 m
    # Pelvis is the mean of the hips, the wrists are the hand chains' roots.
    assert np.allclose((kp[9] + kp[10]) / 2, [0.3, -0.2, B.HIP_HEIGHT])
    assert np.linalg.norm(kp[62] - kp[42]) < 0.2 and np.linalg.norm(kp[41] - kp[21]) < 0.2


def test_two_link_ik_reaches_and_clamps():
    root = np.zeros(3)
    mid, reached = B.two_link(root, np.array([0.3, 0.0, -0.3]), 0.29, 0.26, np.array([0, 0, -1.0]))
    assert np.allclose(reached, [0.3, 0.0, -0.3])
    assert np.linalg.norm(mid) == pytest.approx(0.29) and np.linalg.norm(reached - mid) == pytest.approx(0.26)
    _, far = B.two_link(root, np.array([2.0, 0, 0]), 0.29, 0.26, np.array([0, 0, -1.0]))
    assert np.linalg.norm(far) == pytest.approx(0.55, abs=1e-5)


def test_the_people_carry_the_robots_names_so_the_tasks_contact_queries_work(scene):
    from duet_envs.tasks.contacts import finger_pad_geoms, robot_geoms

    m = scene.model
    for role in ("g1", "vega1"):
        pads = finger_pad_geoms(m, role)
        assert len(pads) == 2 and all(m.geom_contype[g] for hand in pads for g in hand)
        assert robot_geoms(m, role)
    # Bodies other than the hands never collide.
    torso = m.body("g1/torso").id
    assert all(m.geom_contype[g] == 0 for g in range(m.ngeom) if m.geom_bodyid[g] == torso)


def test_board_tilting_by_two_people_scored_by_the_task(scene):
    """The whole 13 s plan without rendering: the task's own milestones are reached, through
    contacts (the board is tilted only while the grips hold it)."""
    ep = scene.run(seed=0, render=False, keep_vertices=False)
    assert ep.info["milestones"] == {"partial_containment": True, "full_containment": True}
    assert not ep.info["physics_unstable"]
    assert ep.milestones.shape == (130, 2) and not ep.milestones[0].any() and ep.milestones[-1].all()
    assert ep.control_keypoints["g1"].shape == (130, 70, 3)


def test_doll_passing_by_two_people_hands_over_by_friction():
    from duet_envs.human.sim.scene import HumanScene
    from duet_envs.registration import make_task

    s = HumanScene("DollPassing", **SMALL)
    ep = s.run(seed=1, render=False, keep_vertices=False)
    assert ep.info["milestones"] == {"initial_grasp": True, "successful_handover": True}
    # The doll was first held by Vega1's person alone, later by G1's alone (the handover).
    first = np.argmax(ep.milestones[:, 0])
    assert 0 < first < np.argmax(ep.milestones[:, 1]) and len(ep.milestones) == 10 * make_task("DollPassing").human_episode_seconds
    assert ep.info["g1_holds_doll"] and not ep.info["vega1_holds_doll"]


def test_trash_collection_bin_carried_by_two_pinches_and_swept_into():
    from duet_envs.human.sim.scene import HumanScene

    s = HumanScene("TrashCollection", **SMALL)
    ep = s.run(seed=2, render=False, keep_vertices=False)
    assert ep.info["milestones"] == {"single_item": True, "both_items": True} and ep.info["bin_upright"]
    # The bin was carried: it started far from the table and ended at the expert's goal.
    from duet_envs.tasks import trash_collection as T

    assert np.linalg.norm(s.data.body("bin").xpos[:2] - T.BIN_GOAL_XY) < 0.05
    assert np.linalg.norm(ep.control_keypoints["vega1"][0, 9, :2] - ep.control_keypoints["vega1"][-1, 9, :2]) > 1.0


def test_box_organization_sweep_pick_place_and_nudge():
    from duet_envs.human.sim.scene import HumanScene, human_tasks

    assert {"TrashCollection", "BoxOrganization", "BoardTilting", "DollPassing"} <= set(human_tasks())
    s = HumanScene("BoxOrganization", **SMALL)
    ep = s.run(seed=1, render=False, keep_vertices=False)
    assert ep.info["milestones"] == {"clear_and_secure": True, "in_bound_placement": True}
    # The box was set down past the boundary line first; G1's nudge brought it inside.
    names = ep.milestone_names
    assert ep.milestones[:, names.index("clear_and_secure")].argmax() < ep.milestones[:, names.index("in_bound_placement")].argmax()


def test_same_seed_same_objects_as_the_robot_env_and_reproducible(scene):
    from duet_envs.env import DuetEnv

    env = DuetEnv("BoardTilting")
    env.reset(seed=5)
    scene.reset(5)
    for name in ("board", "item_block", "item_notepad"):
        np.testing.assert_array_equal(env.data.body(name).xpos, scene.data.body(name).xpos)
    env.close()
    from duet_envs.human.sim.scene import ground_truth_keypoints

    a = ground_truth_keypoints("BoardTilting", 5, scene=scene)
    ep = scene.run(5, max_seconds=0.2)
    np.testing.assert_array_equal(ep.keypoints["g1"][0], a["g1"][0])
    b = ground_truth_keypoints("BoardTilting", 5, scene=scene)
    assert a["g1"].shape == (130, 70, 3)
    np.testing.assert_array_equal(a["vega1"], b["vega1"])
    assert not np.allclose(a["g1"], ground_truth_keypoints("BoardTilting", 6, scene=scene)["g1"])


def test_cameras_see_both_people_and_depth_matches_the_mesh(scene, short_episode):
    from duet_envs.human.sim.estimator import detect, project, world_to_optical

    ep = short_episode
    assert ep.master_rgb.shape == (7, 240, 320, 3) and ep.master_depth.shape == (7, 240, 320)
    assert ep.head_rgb["g1"].shape == (7, 16, 16, 3) and np.all(np.diff(ep.times) == pytest.approx(1 / 15))
    dets = dict(detect(ep.segmentation[0]))
    assert set(dets) == {7, 3}
    assert dets[7][0] < dets[3][0]        # the G1 person on the image's left
    # The rendered depth at the mesh's nearest-vertex pixels is the vertices' depth.
    pos, rot = ep.master_pose
    v = world_to_optical(ep.vertices["g1"][0], pos, rot)
    px = np.round(project(v, ep.master_intrinsics)).astype(int)
    zb = np.full((240, 320), np.inf)
    ok = (px[:, 0] >= 0) & (px[:, 0] < 320) & (px[:, 1] >= 0) & (px[:, 1] < 240)
    np.minimum.at(zb, (px[ok, 1], px[ok, 0]), v[ok, 2])
    mask = np.isfinite(zb) & (ep.segmentation[0] == 1)
    ratio = ep.master_depth[0][mask] / zb[mask]
    assert mask.sum() > 500 and abs(np.median(ratio) - 1) < 2e-3


def test_noise_free_estimates_give_back_the_true_joints(short_episode):
    from duet_envs.human.sim.estimator import EstimatorNoise
    from duet_envs.human.pipeline.pose import NINE_JOINTS
    from duet_envs.human.pipeline.process import run_pipeline
    from duet_envs.human.sim.record import simulated_recording

    rec, truth = simulated_recording(short_episode, EstimatorNoise.named("none"), seed=0)
    est = rec.estimates[0][7]
    assert est.keypoints_3d.shape == (70, 3) and est.focal == pytest.approx(400.0)  # sqrt(320^2 + 240^2)
    res = run_pipeline(rec)
    assert res.binding == {"g1": 7, "vega1": 3}
    for role in ("g1", "vega1"):
        err = np.linalg.norm(res.keypoints[role][:, list(NINE_JOINTS)] - truth["keypoints"][role][:, list(NINE_JOINTS)], axis=-1)
        # 2 cm at this quarter-size image (the nearest-vertex z-buffer's bias grows with the pixel's
        # footprint); benchmarks/human_accuracy.py measures about 2 mm at the paper's 640 x 480.
        assert res.valid[role].all() and err.mean() < 0.02, (role, err.mean())
        scale = np.array([f.scale for f in res.fits[role]])
        assert np.allclose(scale, truth["scales"][role], rtol=0.01)
    assert res.pose.shape == (5, 57) and np.isfinite(res.pose).all()
    # Noise moves the estimate, not the truth.
    noisy, _ = simulated_recording(short_episode, EstimatorNoise(), seed=0)
    assert not np.allclose(noisy.estimates[0][7].keypoints_3d, est.keypoints_3d)


def test_simulate_then_process_end_to_end_and_the_dataset_reads(tmp_path):
    from duet_envs.cli import main
    from duet_envs.datasets import DemoDataset
    from duet_envs.human.pipeline.recording import read_ground_truth

    rec = tmp_path / "recs" / "ep0"
    assert main(["human", "simulate", "--task", "BoardTilting", "--seed", "2", "--out", str(rec), "--seconds", "0.7",
                 "--image-size", "16", "--master-width", "320", "--master-height", "240", "--noise", "none"]) == 0
    meta = json.loads((rec / "recording.json").read_text())
    assert meta["format"] == "duet-human-recording" and meta["cameras"]["master"]["width"] == 320
    assert read_ground_truth(rec)["g1"].shape == (10, 70, 3)
    out = tmp_path / "human.hdf5"
    assert main(["human", "process", str(tmp_path / "recs"), "--task", "BoardTilting", "--out", str(out)]) == 0
    with DemoDataset(out, task="BoardTilting") as ds:
        assert ds.modality == "human" and len(ds) == 1 and ds.lengths.tolist() == [7]
        w = ds.window(0, 2, history=2, horizon=4)
        assert w["images"].shape == (2, 2, 16, 16, 3) and w["action_pose"].shape == (4, 57)
        assert "action_joints" not in w
    # Bad input: a missing SAM frame is named, and nothing is written.
    (rec / "sam3d" / "frame_000003.npz").unlink()
    assert main(["human", "process", str(rec), "--task", "BoardTilting", "--out", str(tmp_path / "x.hdf5")]) == 2
    assert not (tmp_path / "x.hdf5").exists()
    assert main(["human", "process", str(rec), "--task", "DollPassing", "--out", str(tmp_path / "y.hdf5")]) == 2


def test_recording_errors_are_clear(tmp_path):
    from duet_envs.human.pipeline.recording import (
        RecordingError,
        read_recording,
        track_people_yolo,
    )

    with pytest.raises(RecordingError, match="no such recording"):
        read_recording(tmp_path / "nothing")
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "recording.json").write_text(json.dumps({"format": "other"}))
    with pytest.raises(RecordingError, match="format 'other'"):
        read_recording(tmp_path / "r")
    try:
        import ultralytics  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match=r"duet-envs\[yolo\]"):
            track_people_yolo(np.zeros((1, 8, 8, 3), np.uint8), tmp_path / "w.pt")
    else:
        with pytest.raises(FileNotFoundError, match="no YOLO weights"):
            track_people_yolo(np.zeros((1, 8, 8, 3), np.uint8), tmp_path / "w.pt")


def test_realsense_adapter_names_its_extra(tmp_path):
    from duet_envs.human.pipeline.recording import RecordingError, read_realsense_bag

    try:
        import pyrealsense2  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match=r"duet-envs\[realsense\]"):
            read_realsense_bag(tmp_path / "a.bag")
    else:
        with pytest.raises(RecordingError, match="no such RealSense"):
            read_realsense_bag(tmp_path / "a.bag")


def test_demos_record_source_human_reports_at(tmp_path, capsys):
    from duet_envs.datasets import DemoDataset
    from duet_envs.human.sim.record import record_human

    out = tmp_path / "h.hdf5"
    # A clip cut to 1 s cannot succeed: keep it anyway to exercise the whole path quickly.
    summary = record_human("BoardTilting", 1, 0, out, image_size=16, master_size=(240, 320), keep_failures=True,
                           max_seconds=1.0, progress=False)
    assert summary["attempts"] == 1 and summary["episodes_kept"] == 1 and summary["successes"] == 0
    assert summary["amortised_time_per_success_s"] is None
    with DemoDataset(out) as ds:
        assert ds.meta["modality"] == "human" and ds.meta["recording"]["attempts"] == 1
        assert ds.episode(0)["milestones"].shape == (10, 2)
        assert ds.lengths.tolist() == [10]
        # The objects' poses per step, as a robot dataset stores them: at step 0 the layout that
        # the robot env draws for the same seed.
        objects = ds.episode(0)["obs/objects"]
        assert ds.meta["features"]["obs/objects"] == [objects.shape[1]] and objects.shape[0] == 10
    robot = duet_envs.make("BoardTilting")
    robot_obs, _ = robot.reset(seed=0)
    np.testing.assert_allclose(objects[0], robot_obs["objects"], atol=1e-6)
    robot.close()
    with pytest.raises(ValueError, match="unknown task"):
        record_human("NoSuchTask", 1, 0, tmp_path / "z.hdf5")


def test_a_human_recording_without_head_cameras_has_the_same_pose_and_no_images(tmp_path):
    """--image-size 0 (the state track's sets): the master camera's pipeline is the same, so the
    pose and objects are those of a recording with head cameras, bit for bit; no image is stored,
    and a training window reads the rest."""
    from duet_envs.datasets import DemoDataset
    from duet_envs.human.sim.record import record_human

    kw = dict(master_size=(240, 320), keep_failures=True, max_seconds=1.0, progress=False)
    record_human("BoardTilting", 1, 0, tmp_path / "with.hdf5", image_size=16, **kw)
    record_human("BoardTilting", 1, 0, tmp_path / "without.hdf5", image_size=0, **kw)
    with DemoDataset(tmp_path / "with.hdf5") as a, DemoDataset(tmp_path / "without.hdf5") as b:
        assert a.has_images and not b.has_images
        assert b.meta["image_size"] == [0, 0] and "obs/g1_rgb" not in b.meta["features"]
        ea, eb = a.episode(0), b.episode(0)
        assert sorted(eb) == sorted(k for k in ea if not k.endswith("_rgb"))
        for key in eb:
            np.testing.assert_array_equal(ea[key], eb[key])
        window = b.window(0, 3, history=2, horizon=4, images=False)
        assert window["action_pose"].shape == (4, 57) and "images" not in window
    with pytest.raises(ValueError, match="record it with an image size above 0"):
        record_human("BoardTilting", 1, 0, tmp_path / "raw.hdf5", image_size=0, recording_dir=tmp_path / "raw", **kw)


def test_estimates_made_while_running_equal_those_from_stored_frames(scene):
    from duet_envs.human.sim.estimator import EstimatorNoise
    from duet_envs.human.sim.record import FrameEstimates, simulated_recording

    frames = FrameEstimates(scene.master_size, EstimatorNoise(), 4)
    ep = scene.run(seed=4, max_seconds=0.3, on_frame=frames)
    online, _ = simulated_recording(ep, seed=4, frames=frames)
    stored, _ = simulated_recording(ep, EstimatorNoise(), seed=4)
    for a, b in zip(online.estimates, stored.estimates):
        assert a.keys() == b.keys()
        for tid in a:
            np.testing.assert_array_equal(a[tid].vertices, b[tid].vertices)
            np.testing.assert_array_equal(a[tid].keypoints_2d, b[tid].keypoints_2d)

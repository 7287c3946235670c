"""The human pipeline's geometry on constructed data with known answers."""

import numpy as np
import pytest

from duet_envs.human.pipeline import calibration as cal
from duet_envs.human.pipeline import pose as hp

W, H = 640, 480


def _body(n=4000, seed=0):
    """A body-sized ellipsoid surface (m), body-centred, and 70 keypoints inside it."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    verts = d * [0.25, 0.8, 0.15]
    kps = rng.uniform(-1, 1, size=(70, 3)) * [0.2, 0.7, 0.1]
    return verts, kps


def _project(points, f, cx, cy):
    return np.stack([f * points[:, 0] / points[:, 2] + cx, f * points[:, 1] / points[:, 2] + cy], axis=1)


def test_zbuffer_keeps_the_nearest_in_bounds_vertex():
    verts = np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 1.0], [10.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    zb = cal.zbuffer(verts, 500.0, W, H)
    assert zb[H // 2, W // 2] == 1.0
    assert np.isinf(zb).sum() == W * H - 1  # out of bounds and behind the camera are dropped


def test_erosion_shrinks_a_box_by_two_pixels_but_not_at_the_image_border():
    mask = np.zeros((20, 30), bool)
    mask[5:15, 0:10] = True
    eroded = cal.erode(mask)
    assert eroded[7:13, 0:8].all() and not eroded[6].any() and not eroded[:, 8:].any()


def test_scale_recovered_from_depth_with_occluders_and_fallback():
    verts, _ = _body()
    cam_t = np.array([0.1, 0.0, 2.0])
    f = 600.0
    z_sam = cal.zbuffer(verts + cam_t, f, W, H)
    true_scale = 1.37
    rng = np.random.default_rng(1)
    depth = np.where(np.isfinite(z_sam), true_scale * z_sam + rng.normal(0, 0.005, z_sam.shape), 0.0)
    occluded = rng.random(z_sam.shape) < 0.1
    depth[occluded & (depth > 0)] -= 0.5  # an arm in front: outside tau_abs, rejected
    ys, xs = np.nonzero(np.isfinite(z_sam))
    bbox = np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], float)
    fit = cal.depth_scale(z_sam, depth, bbox)
    assert fit.eroded and fit.inliers >= 20 and abs(fit.scale - true_scale) < 0.005
    tiny = np.array([xs.min(), ys.min(), xs.min() + 8, ys.min() + 8], float)
    assert cal.depth_scale(z_sam, depth, tiny) is None  # too few pixels even un-eroded


def test_calibrated_keypoints_are_metric_in_world_axes():
    verts, kps = _body()
    cam_t = np.array([0.0, 0.1, 1.8])
    f_sam = 700.0
    master = cal.Intrinsics(fx=610.0, fy=610.0, cx=322.0, cy=238.0, width=W, height=H)
    true_scale = 1.2
    # The real body is the SAM body scaled about the camera centre: same projection, depth x s.
    z_sam = cal.zbuffer(verts + cam_t, f_sam, W, H)
    depth = np.where(np.isfinite(z_sam), true_scale * z_sam, 0.0)
    ys, xs = np.nonzero(np.isfinite(z_sam))
    bbox = np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], float)
    lifted = kps + cam_t
    kp2d = _project(lifted, f_sam, W / 2, H / 2)
    points, fit = cal.calibrate_person(kps, verts, cam_t, f_sam, kp2d, bbox, depth, master)
    assert fit.scale == pytest.approx(true_scale, rel=1e-3)
    # World x (forward) is the optical depth, metric: s * z~.
    np.testing.assert_allclose(points[:, 0], true_scale * lifted[:, 2], rtol=1e-3)
    # Back-projection through the master intrinsics of the SAM 2-D keypoints.
    u_back = master.fx * (-points[:, 1]) / points[:, 0] + master.cx
    np.testing.assert_allclose(u_back, kp2d[:, 0], atol=1e-6)


def test_optical_to_world_is_a_proper_rotation():
    r = cal.OPTICAL_TO_WORLD
    np.testing.assert_allclose(r @ r.T, np.eye(3))
    assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(cal.optical_to_world(np.array([[1.0, 2.0, 3.0]])), [[3.0, -1.0, -2.0]])


def test_smoothing_ignores_invalid_samples():
    t = np.arange(10, dtype=float)
    traj = np.repeat(t[:, None, None], 3, axis=2).repeat(2, axis=1)  # (10, 2, 3)
    valid = np.ones((10, 2), bool)
    traj[4, 0] = 1000.0
    valid[4, 0] = False
    out = cal.smooth_valid(traj, valid, 3)
    assert out[4, 0, 0] == pytest.approx(4.0)  # mean of 3 and 5, the outlier ignored
    assert out[5, 1, 2] == pytest.approx(5.0)
    with pytest.raises(ValueError, match="odd"):
        cal.smooth_valid(traj, valid, 4)


def test_intrinsic_xyz_and_the_pose_layout():
    r = hp.rotation_intrinsic_xyz((0, 0, 90))
    np.testing.assert_allclose(r @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    r2 = hp.rotation_intrinsic_xyz((90, 0, 90))  # intrinsic: x first, then the new z
    np.testing.assert_allclose(r2, hp.rotation_intrinsic_xyz((90, 0, 0)) @ hp.rotation_intrinsic_xyz((0, 0, 90)))
    rng = np.random.default_rng(0)
    people = rng.normal(size=(2, 5, 70, 3))
    pose = hp.human_pose(people[0], people[1], "BoardTilting", dt=0.1)
    assert pose.shape == (5, 57)
    np.testing.assert_allclose(pose[:, 0:3], 0.0, atol=1e-12)  # neck-recentred
    np.testing.assert_allclose(pose[:, 27:30], 0.0, atol=1e-12)


def test_base_velocity_of_a_walking_turning_person():
    t = np.arange(20) * 0.1
    keypoints = np.zeros((20, 70, 3))
    yaw = 0.3 * t  # turning at 0.3 rad/s while walking 0.5 m/s along x, past +-pi once unwrapped
    yaw = yaw + np.pi - 0.2
    for k, (x, a) in enumerate(zip(0.5 * t, yaw)):
        across = np.array([np.cos(a), np.sin(a), 0.0]) * 0.15
        keypoints[k, hp.LEFT_HIP] = [x, 0, 0.9] + across
        keypoints[k, hp.RIGHT_HIP] = [x, 0, 0.9] - across
    v = hp.base_velocity(keypoints, np.eye(3), dt=0.1)
    np.testing.assert_allclose(v[:, 0], 0.667 * 0.5, atol=1e-9)
    np.testing.assert_allclose(v[:, 1], 0.0, atol=1e-9)
    np.testing.assert_allclose(v[:, 2], 0.667 * 0.3, atol=1e-9)


def test_roles_frozen_by_box_centre_and_missing_boxes_reused():
    from duet_envs.human.pipeline.tracking import assign_roles

    left, right = np.array([10, 0, 50, 100.0]), np.array([300, 0, 340, 100.0])
    frames = [
        [(7, left)],                          # one person only: no binding yet
        [(9, right), (7, left)],              # detections in any order: bound by centre x
        [(7, right + 5), (9, left - 5)],      # they cross: roles follow the track ids
        [(9, left)],                          # 7 missed: its last box is reused
    ]
    boxes, detected = assign_roles(frames)
    assert np.isnan(boxes["g1"][0]).all() and not detected["g1"][0]
    np.testing.assert_array_equal(boxes["g1"][1], left)      # track 7, the leftmost at binding
    np.testing.assert_array_equal(boxes["vega1"][1], right)  # track 9
    np.testing.assert_array_equal(boxes["g1"][2], right + 5)
    np.testing.assert_array_equal(boxes["g1"][3], right + 5)
    assert not detected["g1"][3]
    assert detected["vega1"].tolist() == [False, True, True, True]


def test_nearest_frame_alignment_and_10hz_resampling():
    from duet_envs.human.pipeline.tracking import nearest_frames, resample

    master = np.arange(0, 1, 1 / 15)
    head = master + 0.02
    np.testing.assert_array_equal(nearest_frames(master, head), np.arange(len(master)))
    t = np.arange(0, 2.0 + 1e-9, 1 / 15)
    values = np.stack([t, 2 * t], axis=1)
    values[5, 0] = np.nan  # a gap is bridged
    grid, out = resample(t, values, 10.0)
    np.testing.assert_allclose(grid, np.arange(21) / 10)
    np.testing.assert_allclose(out, np.stack([grid, 2 * grid], axis=1), atol=1e-9)


def test_human_dataset_has_no_joint_block(tmp_path):
    from duet_envs.datasets import DemoDataset
    from duet_envs.human.pipeline.dataset import write_human_dataset

    t = 30
    episode = {"pose": np.random.default_rng(0).normal(size=(t, 57)), "g1_rgb": np.zeros((t, 8, 8, 3), np.uint8),
               "vega1_rgb": np.zeros((t, 8, 8, 3), np.uint8)}
    path = tmp_path / "human.hdf5"
    assert write_human_dataset(path, "BoardTilting", [episode, episode]) == 2
    with DemoDataset(path, task="BoardTilting") as ds:
        assert ds.modality == "human" and len(ds) == 2 and ds.lengths.tolist() == [30, 30]
        window = ds.window(1, 3, history=3, horizon=40)
        assert "action_joints" not in window and window["action_pose"].shape == (40, 57)
        assert set(ds.stats) == {"obs_pose"}
    with pytest.raises(ValueError, match=r"pose has shape \(30, 50\)"):
        write_human_dataset(tmp_path / "bad.hdf5", "BoardTilting", [dict(episode, pose=np.zeros((30, 50)))])


def _sam_like(true_points, true_vertices, scale, f_sam, master, cam_t):
    """A SAM-style estimate of a body whose true camera-frame points are given: the pseudo-camera
    frame is the truth shrunk by `scale` along each pixel ray, so that SAM's own projection (f_sam,
    image centre) lands on the true pixels of the master image."""
    from duet_envs.human.pipeline.estimate import BodyEstimate

    def pseudo(points):
        u = master.fx * points[:, 0] / points[:, 2] + master.cx
        v = master.fy * points[:, 1] / points[:, 2] + master.cy
        z = points[:, 2] / scale
        return np.stack([(u - W / 2) / f_sam * z, (v - H / 2) / f_sam * z, z], axis=1)

    kp_cam, v_cam = pseudo(true_points), pseudo(true_vertices)
    kp2d = np.stack([master.fx * true_points[:, 0] / true_points[:, 2] + master.cx,
                     master.fy * true_points[:, 1] / true_points[:, 2] + master.cy], axis=1)
    u = master.fx * true_vertices[:, 0] / true_vertices[:, 2] + master.cx
    v = master.fy * true_vertices[:, 1] / true_vertices[:, 2] + master.cy
    bbox = np.array([u.min(), v.min(), u.max(), v.max()])
    return BodyEstimate(bbox=bbox, focal=f_sam, keypoints_3d=kp_cam - cam_t, keypoints_2d=kp2d,
                        vertices=v_cam - cam_t, cam_t=cam_t)


def test_end_to_end_two_people_recover_their_metric_joints():
    """Two people, one partly in front of the other, a master camera with other intrinsics than
    SAM's: the calibrated nine joints equal the truth (the method is exact without noise)."""
    from duet_envs.human.pipeline.estimate import calibrate_frame, from_sam3d_output

    master = cal.Intrinsics(fx=605.0, fy=603.0, cx=318.0, cy=243.0, width=W, height=H)
    people = {}
    depth_points = []
    for role, (offset, scale, seed) in {"g1": ((-0.35, 0.0, 2.2), 1.3, 1), "vega1": ((0.3, 0.05, 3.0), 0.8, 2)}.items():
        verts, kps = _body(6000, seed)
        true_v, true_k = verts + offset, kps * 0.9 + offset
        people[role] = (true_k, _sam_like(true_k, true_v, scale, 800.0, master, np.array([0.0, 0.0, 1.5])))
        depth_points.append(true_v)
    # The master depth image: the true bodies' nearest surface through the master intrinsics.
    everyone = np.concatenate(depth_points)
    u = np.round(master.fx * everyone[:, 0] / everyone[:, 2] + master.cx).astype(int)
    v = np.round(master.fy * everyone[:, 1] / everyone[:, 2] + master.cy).astype(int)
    depth = np.full(H * W, np.inf)
    np.minimum.at(depth, v * W + u, everyone[:, 2])
    depth = np.where(np.isfinite(depth), depth, 0.0).reshape(H, W)

    estimate = people["g1"][1]
    as_dict = {"bbox": estimate.bbox, "focal_length": estimate.focal, "pred_keypoints_3d": estimate.keypoints_3d,
               "pred_keypoints_2d": estimate.keypoints_2d, "pred_vertices": estimate.vertices, "pred_cam_t": estimate.cam_t}
    converted = from_sam3d_output(as_dict)
    for field in ("bbox", "keypoints_3d", "keypoints_2d", "vertices", "cam_t"):
        np.testing.assert_array_equal(getattr(converted, field), getattr(estimate, field))
    assert converted.focal == estimate.focal
    results = calibrate_frame({r: est for r, (_, est) in people.items()}, depth, master)
    for role, (truth, _) in people.items():
        points, fit = results[role]
        expected = cal.optical_to_world(truth)
        error = np.linalg.norm(points[list(hp.NINE_JOINTS)] - expected[list(hp.NINE_JOINTS)], axis=1)
        assert error.max() < 0.005, (role, error.max(), fit)
    with pytest.raises(ValueError, match="lacks"):
        from_sam3d_output({"bbox": [0, 0, 1, 1]})


def test_mhr70_indices_of_the_nine_joints_and_the_pelvis():
    # neck 69, left/right wrist 62/41, left/right elbow 7/8, left/right shoulder 5/6, hips 9/10.
    assert hp.NINE_JOINTS == (69, 62, 41, 7, 8, 5, 6, 9, 10)
    assert (hp.LEFT_HIP, hp.RIGHT_HIP) == (9, 10)
    from duet_envs.human.sim import body

    assert body.WRIST == {"right": 41, "left": 62} and body.NECK == 69 and body.N_MHR70 == 70
    assert body.HAND_FIRST["right"] + 20 == body.WRIST["right"] and body.HAND_FIRST["left"] + 20 == body.WRIST["left"]


def test_zbuffer_of_an_analytic_plane_and_sphere():
    f = 500.0
    # A fronto-parallel plane at z = 2 m sampled densely: every covered pixel reads 2 m.
    g = np.linspace(-0.5, 0.5, 801)
    x, y = np.meshgrid(g, g)
    plane = np.stack([x.ravel(), y.ravel(), np.full(x.size, 2.0)], axis=1)
    zb = cal.zbuffer(plane, f, W, H)
    covered = np.isfinite(zb)
    assert covered[H // 2 - 100:H // 2 + 100, W // 2 - 100:W // 2 + 100].all()
    np.testing.assert_allclose(zb[covered], 2.0)
    # A sphere of radius 0.3 m centred 3 m ahead: the nearest vertex per pixel is on the front
    # surface, z = c - sqrt(r^2 - rho^2) along the ray through the pixel (to the pixel's size).
    rng = np.random.default_rng(0)
    d = rng.normal(size=(400000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    sphere = d * 0.3 + [0.0, 0.0, 3.0]
    zb = cal.zbuffer(sphere, f, W, H)
    v, u = np.nonzero(np.isfinite(zb))
    rx, ry = (u - W / 2) / f, (v - H / 2) / f
    # Ray (rx, ry, 1) t meets the sphere |p - c| = r at the smaller root.
    a = rx ** 2 + ry ** 2 + 1
    b = -2 * 3.0
    c = 9.0 - 0.09
    disc = b * b - 4 * a * c
    # Within 0.18 m of the axis (away from the limb, where the surface is steep): the nearest of
    # the vertices inside a 6 mm pixel is within the pixel's depth range of the ray's point.
    inner = rx ** 2 + ry ** 2 < 0.06 ** 2
    t = (-b - np.sqrt(disc[inner])) / (2 * a[inner])
    np.testing.assert_allclose(zb[v[inner], u[inner]], t, atol=5e-3)
    assert inner.sum() > 1000
    assert zb[H // 2, W // 2] == pytest.approx(2.7, abs=2e-3)


def test_scale_falls_back_to_the_median_below_20_inliers():
    verts, _ = _body()
    z_sam = cal.zbuffer(verts + [0.0, 0.0, 2.0], 600.0, W, H)
    ys, xs = np.nonzero(np.isfinite(z_sam))
    bbox = np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], float)
    # Half the pixels see the body at ratio 1, half at ratio 2: the median ratio is 1.5, and no
    # pixel agrees with 1.5 x z_sam within tau_abs (the body is 2-3 m away): no inliers.
    valid = cal.erode(cal.box_mask(bbox, H, W)) & np.isfinite(z_sam)
    idx = np.flatnonzero(valid)
    idx = idx[: len(idx) // 2 * 2]
    depth = np.zeros(z_sam.shape)
    flat = depth.reshape(-1)
    flat[idx[0::2]] = z_sam.reshape(-1)[idx[0::2]]
    flat[idx[1::2]] = 2.0 * z_sam.reshape(-1)[idx[1::2]]
    fit = cal.depth_scale(z_sam, depth, bbox)
    assert fit is not None and fit.inliers == 0 and fit.scale == fit.initial
    assert fit.initial == pytest.approx(1.5, abs=0.01)
    # A box whose eroded mask has < 500 valid pixels but the full box has more: the un-eroded box.
    small = z_sam.copy()
    small[:, :] = np.inf
    small[100:112, 100:160] = 2.0  # 720 pixels; eroded by 2 on each side: 8 x 56 = 448
    fit = cal.depth_scale(small, np.where(np.isfinite(small), 2.4, 0.0), np.array([100, 100, 160, 112.0]))
    assert not fit.eroded and fit.pixels == 720 and fit.scale == pytest.approx(1.2)


def test_projection_round_trip():
    from duet_envs.human.sim.estimator import project

    master = cal.Intrinsics(fx=615.0, fy=612.0, cx=319.5, cy=241.0, width=W, height=H)
    rng = np.random.default_rng(3)
    points = rng.uniform([-1, -1, 1.5], [1, 1, 5], size=(100, 3))
    back = cal.back_project(project(points, master), points[:, 2], master)
    np.testing.assert_allclose(back, points, atol=1e-12)


def test_base_velocity_on_a_straight_line_and_a_circle_across_pi():
    dt = 0.1
    n = 60
    t = np.arange(n) * dt
    # Straight: 0.4 m/s along world y, hips across x, no turning.
    kp = np.zeros((n, 70, 3))
    kp[:, hp.LEFT_HIP] = np.stack([0.15 + 0 * t, 0.4 * t, 0.9 + 0 * t], axis=1)
    kp[:, hp.RIGHT_HIP] = np.stack([-0.15 + 0 * t, 0.4 * t, 0.9 + 0 * t], axis=1)
    v = hp.base_velocity(kp, np.eye(3), dt)
    np.testing.assert_allclose(v, np.tile([0.0, 0.667 * 0.4, 0.0], (n, 1)), atol=1e-9)
    # Circle: radius 1 m at 0.8 rad/s, facing along the path (hips across the radius); the
    # inter-hip azimuth passes +-pi twice in 6 s, the unwrapped rate stays 0.8 rad/s.
    omega, r = 0.8, 1.0
    a = omega * t + 2.5
    centre = np.stack([r * np.cos(a), r * np.sin(a), 0.9 + 0 * t], axis=1)
    radial = np.stack([np.cos(a), np.sin(a), 0 * t], axis=1) * 0.15
    kp[:, hp.LEFT_HIP] = centre - radial
    kp[:, hp.RIGHT_HIP] = centre + radial
    v = hp.base_velocity(kp, np.eye(3), dt)
    chord = 2 * r * np.sin(omega * dt / 2) / dt  # finite differences of a circle
    np.testing.assert_allclose(np.linalg.norm(v[:, :2], axis=1), 0.667 * chord, rtol=1e-9)
    np.testing.assert_allclose(v[:, 2], 0.667 * omega, rtol=1e-9)

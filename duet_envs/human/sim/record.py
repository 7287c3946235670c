"""Recording human datasets from the simulated demonstrators, through the real pipeline.

    duet demos record --task BoardTilting --source human --episodes 10 --out demos/board_human.hdf5

Per attempt (seed S + i): the two people play the task's plan in the task's scene
(duet_envs.human.sim.scene), scored by the task's own milestones; the master camera's RGB-D frames go
through the simulated detector and body estimator (duet_envs.human.sim.estimator) into the paper's
pipeline (duet_envs.human.pipeline.process), whose 10 Hz pose and the head cameras' images are the dataset
episode (duet_envs.human.pipeline.dataset: modality "human", no joint block). As for robots, only
successful attempts are kept by default, and the metadata holds attempts, successes and AT, the
amortised time per success (total wall time / successes; here simulation, rendering and the
pipeline, where the paper's human AT is the time to stage and film a clip).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from duet_envs.human.sim.estimator import EstimatorNoise, SimulatedBodyEstimator, detect
from duet_envs.human.pipeline.process import ROLES, Recording, run_pipeline


class FrameEstimates:
    """The simulated detector and estimator, frame by frame: call it with (scene, person ids,
    skeletons) after each master frame (HumanScene.run's on_frame) or feed it stored frames."""

    def __init__(self, image_size: tuple[int, int], noise: EstimatorNoise | None, seed: int):
        self.estimator = SimulatedBodyEstimator(image_size, noise, seed=seed)
        self.detections, self.estimates = [], []
        self.scales = {r: [] for r in ROLES}

    def add(self, segmentation, keypoints: dict, vertices: dict, camera_pos, camera_rot, intrinsics) -> None:
        from duet_envs.human.sim.estimator import TRACK_IDS

        role_of = {v: k for k, v in TRACK_IDS.items()}
        dets = detect(segmentation)
        self.detections.append(dets)
        frame, scale = {}, {r: np.nan for r in ROLES}
        for tid, box in dets:
            role = role_of[tid]
            frame[tid], scale[role] = self.estimator.estimate(keypoints[role], vertices[role], box, camera_pos,
                                                              camera_rot, intrinsics)
        self.estimates.append(frame)
        for r in ROLES:
            self.scales[r].append(scale[r])

    def __call__(self, scene, segmentation, skeletons) -> None:
        pos, rot = scene.master_pose()
        self.add(segmentation, {r: sk.keypoints for r, sk in skeletons.items()},
                 {r: scene.mesh.vertices(sk).astype(np.float32) for r, sk in skeletons.items()}, pos, rot,
                 scene.master_intrinsics)


def simulated_role_rotation_deg(task: str, camera_rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R_role (intrinsic XYZ, deg) of (G1's person, Vega1's person) for a simulated master camera
    of optical rotation `camera_rot` (world): into each robot's frame at the task's working
    heading (`Task.working_yaw`)."""
    from duet_envs.human.pipeline.pose import euler_intrinsic_xyz, role_rotation_from_camera
    from duet_envs.registration import make_task

    yaws = make_task(task).working_yaw
    return tuple(euler_intrinsic_xyz(role_rotation_from_camera(camera_rot, yaw)) for yaw in yaws)


def simulated_recording(episode, noise: EstimatorNoise | None = None, seed: int = 0,
                        frames: FrameEstimates | None = None):
    """A Recording of a simulated Episode (detector and estimator simulated), and the truth the
    benchmark compares against: {"scales": {role: (T,)}, "keypoints": {role: (T, 70, 3)} in the
    master camera's world axes (x forward, y left, z up), "detected": {role: (T,) bool}}.
    frames: estimates made while the episode ran (FrameEstimates as its on_frame); otherwise
    they are made here from the episode's stored meshes."""
    from duet_envs.human.sim.alignment import camera_axes

    cam_pos, cam_rot = episode.master_pose
    if frames is None:
        if not episode.vertices["g1"]:
            raise ValueError("the episode was run without keep_vertices; the estimator needs the body meshes")
        frames = FrameEstimates(episode.master_depth.shape[1:], noise, seed)
        for i in range(len(episode.times)):
            frames.add(episode.segmentation[i], {r: episode.keypoints[r][i] for r in ROLES},
                       {r: episode.vertices[r][i] for r in ROLES}, cam_pos, cam_rot, episode.master_intrinsics)
    if len(frames.estimates) != len(episode.times):
        raise ValueError(f"{len(frames.estimates)} estimated frames for {len(episode.times)} master frames")
    truth = {r: camera_axes(np.asarray(episode.keypoints[r]).reshape(-1, 70, 3), cam_pos, cam_rot) for r in ROLES}
    rec = Recording(task=episode.task, master=episode.master_intrinsics, times=episode.times,
                    depth=episode.master_depth, color=episode.master_rgb,
                    heads={r: (episode.head_times[r], episode.head_rgb[r]) for r in ROLES}
                    if all(episode.head_rgb[r].shape[1] for r in ROLES) else {},
                    detections=frames.detections, estimates=frames.estimates,
                    role_rotation_deg=simulated_role_rotation_deg(episode.task, cam_rot))
    scales = {r: np.asarray(frames.scales[r], float) for r in ROLES}
    return rec, {"scales": scales, "keypoints": truth, "detected": {r: np.isfinite(scales[r]) for r in ROLES}}


def record_human(task: str, episodes: int, seed: int, out: str | Path, *, image_size: int = 224,
                 noise: str | EstimatorNoise = "default", keep_failures: bool = False,
                 max_attempts: int | None = None, overwrite: bool = False, progress: bool = True,
                 master_size: tuple[int, int] = (480, 640), recording_dir: str | Path | None = None,
                 max_seconds: float | None = None, depth_noise: str = "d435",
                 resume: bool = False) -> dict[str, Any]:
    """Record `episodes` kept human episodes into `out`; returns the summary stored in the metadata.

    The attempt loop is the robots' (`duet_envs.datasets.record.record_attempts`): attempt i uses
    seed + i, and an attempt succeeds when the task's milestones are all reached without the
    physics going unstable. Only kept attempts go through the estimator's pipeline.

    image_size: the head cameras' square images (px); 0: no head cameras (the episodes hold no
        images: a set for the state track, which reads none, recorded without two of each master
        frame's renders). master_size: the master camera's (height, width) (px).
    noise: the simulated estimator's noise ("default", "none" or an EstimatorNoise).
    depth_noise: "d435": the master depth as a RealSense D435 gives it (the pipeline then applies
        the paper's depth filters); "none": exact depth.
    recording_dir: also write each kept attempt's raw recording (duet_envs.human.pipeline.recording layout)
        to recording_dir/episode_<i>, which `duet human process` reads.
    max_seconds: cut each clip short (s; tests).
    resume: continue an interrupted (or shorter) recording in `out` made with the same settings
        (`duet_envs.datasets.record.record`)."""
    from duet_envs.datasets.meta import human_meta
    from duet_envs.datasets.record import Attempt, record_attempts
    from duet_envs.datasets.writer import DatasetWriter
    from duet_envs.fingerprint import fingerprint_of
    from duet_envs.human.pipeline.dataset import episode_arrays
    from duet_envs.human.sim.scene import HumanScene
    from duet_envs.registration import canonical_task_name

    task = canonical_task_name(task)
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    noise = EstimatorNoise.named(noise) if isinstance(noise, str) else noise
    if depth_noise not in ("d435", "none"):
        raise ValueError(f"depth_noise must be 'd435' or 'none', got {depth_noise!r}")
    if image_size == 0 and recording_dir is not None:
        raise ValueError("a raw recording (recording_dir, --recording-dir) holds the head cameras' frames: "
                         "record it with an image size above 0")
    scene = HumanScene(task, master_size=master_size, head_size=image_size, depth_noise=depth_noise == "d435")
    names = [m.name for m in scene.task.milestones]
    rotation = simulated_role_rotation_deg(task, scene.master_pose()[1])
    meta = human_meta(task, (image_size, image_size), names, source="simulated-humans",
                      fingerprint=fingerprint_of(task), objects_size=scene.task.object_observation_size, extra={
        "clip_seconds": scene.clip_seconds,
        "role_rotation_deg": {"g1": [float(a) for a in rotation[0]], "vega1": [float(a) for a in rotation[1]],
                              "source": "master camera extrinsics"},
        "depth_noise": depth_noise,
        "estimator_noise": {"keypoints_3d": noise.keypoints_3d, "keypoints_2d": noise.keypoints_2d,
                            "vertices": noise.vertices, "cam_t": list(noise.cam_t),
                            "scale_range": list(noise.scale_range)}})
    try:
        writer = DatasetWriter(out, meta, overwrite=overwrite, resume=resume)
    except BaseException:
        scene.close()
        raise

    def attempt(episode_seed: int) -> Attempt:
        # The estimator runs as the frames come (the meshes of a whole clip are not kept).
        frames = FrameEstimates(scene.master_size, noise, episode_seed)
        ep = scene.run(episode_seed, max_seconds=max_seconds, master_rgb=recording_dir is not None,
                       keep_vertices=False, on_frame=frames)

        def episode(index: int) -> dict[str, np.ndarray]:
            rec, _ = simulated_recording(ep, noise, seed=episode_seed, frames=frames)
            result = run_pipeline(rec)
            arrays = episode_arrays(result.episode())
            n = len(arrays["obs/pose"])
            # The milestones latched at each env step, aligned with the pipeline's frames (both
            # at CONTROL_HZ).
            steps = ep.milestones
            idx = np.clip(np.arange(n), 0, len(steps) - 1)
            arrays["milestones"] = steps[idx] if len(steps) else np.zeros((n, len(names)), bool)
            # The objects' poses at the start of each step, as the robot datasets' obs/objects
            # (a real recording has none: nothing measures them).
            arrays["obs/objects"] = ep.objects[np.clip(np.arange(n), 0, len(ep.objects) - 1)]
            if recording_dir is not None:
                from duet_envs.human.pipeline.recording import write_recording

                write_recording(Path(recording_dir) / f"episode_{index}", rec, clip_seconds=scene.clip_seconds,
                                ground_truth={r: ep.keypoints[r] for r in ROLES}, overwrite=overwrite or resume)
            return arrays

        return Attempt(bool(ep.success and not ep.info["physics_unstable"]), float(ep.info["points"]), episode)

    try:
        return record_attempts(writer, attempt, task=task, episodes=episodes, seed=seed,
                               max_attempts=max_attempts, keep_failures=keep_failures, progress=progress,
                               desc=f"record {task} (humans)")
    finally:
        scene.close()

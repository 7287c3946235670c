"""Converting a human dataset into a joint-space robot dataset by retargeting each frame."""

from __future__ import annotations

import numpy as np

from duet_envs.errors import DuetValueError
from duet_envs.retarget.frames import N_MHR70, N_NINE
from duet_envs.retarget.solver import Retargeter
from duet_envs.robots import ROBOTS

HUMAN_TIME_SCALE = 1.5  # the paper: human clips run 1.5 x faster than the robots' ("Data Preprocessing")
SOURCES = ("pose", "simulation")


def _resample(values: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Linear interpolation of (T, ...) samples at fractional frame indices `times`."""
    lo = np.clip(np.floor(times).astype(int), 0, len(values) - 1)
    hi = np.clip(lo + 1, 0, len(values) - 1)
    w = (times - lo).reshape(-1, *([1] * (values.ndim - 1)))
    return (1 - w) * values[lo] + w * values[hi]


def retarget_human_dataset(path, out, *, source: str = "pose", time_scale: float = HUMAN_TIME_SCALE,
                           overwrite: bool = False, progress: bool = False) -> dict:
    """Turn a human dataset (modality "human") into a joint-space robot dataset: an extra baseline
    for the paper's experiment (retargeted human data, robot-only training), beside its pose-space
    pretraining. Returns a summary with the retargeting errors.

    source: "pose": the dataset's own pose (the nine joints per person, what a real human dataset
        holds); the pose space carries no hand state, so the grasp commands are 0 (open) and the
        hands continue the forearms by HUMAN_HAND. "simulation": the
        simulated demonstrators' ground truth for each episode's seed (duet_envs.human.sim.scene):
        all 70 mhr70 keypoints (hand orientations) and the plan's grip as grasp commands.
    time_scale: human clips are this much faster than the robots' (the paper's 1.5): episodes are
        resampled to this many times their length (keypoints and grasp linearly, images nearest)
        and base velocities divided by it, so the robots move at robot speed.

    Per episode: obs/pose is the robots' pose by forward kinematics of the retargeted joints (and
    the person's base velocity); action/joints[t] the joint targets of step t + 1 (the action
    leads to the next pose, as in the recorded datasets) with the grasp commands; the images and
    milestones are the human episode's. The result is not replayable in the simulator (the robots
    never ran it); meta["retarget"] says so and holds the errors, meta["recording"] the human
    dataset's collection effort.
    """
    from duet_envs.action import ActionLayout
    from duet_envs.datasets import DemoDataset
    from duet_envs.constants import CONTROL_HZ, POSE_SIZE
    from duet_envs.datasets.meta import action_arrays, robot_meta
    from duet_envs.datasets.writer import DatasetWriter
    from duet_envs.pose import BASE_VELOCITY_SLICE, G1_SLICE, VEGA1_SLICE
    from duet_envs.registration import make_task

    if source not in SOURCES:
        raise DuetValueError(f"unknown source {source!r}; expected one of {SOURCES}")
    if not np.isfinite(time_scale) or time_scale <= 0:
        raise DuetValueError(f"time_scale must be positive, got {time_scale}")
    layout = ActionLayout(ROBOTS.values(), "joint")
    slices = {"g1": G1_SLICE, "vega1": VEGA1_SLICE}
    errors: dict[str, list[float]] = {"g1": [], "vega1": []}
    with DemoDataset(path) as human:
        if human.modality != "human":
            raise DuetValueError(f"{path}: modality {human.modality!r}, expected a human dataset")
        task = human.meta["task"]
        milestones = human.meta.get("milestones") or [m.name for m in make_task(task).milestones]
        size = human.meta["image_size"]
        meta = robot_meta(task, f"retargeted-human:{source}", size, milestones, layout,
                          fps=human.meta.get("fps", CONTROL_HZ),
                          extra={"recording": human.meta.get("recording"),
                                 "retarget": {"human_dataset": str(path), "source": source, "time_scale": time_scale,
                                              "replayable": False}})
        writer = DatasetWriter(out, meta, overwrite=overwrite)
        scene = None
        for e in range(len(human)):
            arrays = human.episode(e)
            attrs = human.episode_attrs(e)
            pose = arrays["obs/pose"].astype(np.float64)
            length = len(pose)
            people: dict[str, np.ndarray] = {}
            grasp = {name: np.zeros((length, 2)) for name in ROBOTS}
            if source == "pose":
                for name in ROBOTS:
                    people[name] = pose[:, slices[name]].reshape(length, N_NINE, 3)
            else:
                from duet_envs.human.sim.body import forward
                from duet_envs.human.sim.scene import HumanScene

                scene = scene or HumanScene(task, master_size=(48, 64), head_size=8)
                scene.reset(int(attrs["seed"]))
                for name in ROBOTS:
                    postures = [scene.plan.posture(name, k / meta["fps"]) for k in range(length)]
                    people[name] = np.stack([forward(p).keypoints for p in postures])
                    grasp[name] = np.array([[p.grip["left"], p.grip["right"]] for p in postures])
            n_out = round((length - 1) * time_scale) + 1
            times = np.arange(n_out) / time_scale
            nearest = np.clip(np.round(times).astype(int), 0, length - 1)
            base = _resample(pose[:, BASE_VELOCITY_SLICE], times) / time_scale
            robot_pose = np.zeros((n_out, POSE_SIZE))
            full = np.zeros((n_out, layout.size))
            parts: dict[str, dict[str, np.ndarray]] = {name: {} for name in ROBOTS}
            for seg in layout.segments:  # column views, per robot and kind
                parts[seg.robot][seg.kind] = full[:, seg.start:seg.stop]
            for name, robot in ROBOTS.items():
                retarget = Retargeter(name)
                seq = _resample(people[name], times)
                q = np.zeros((n_out, robot.n_joints))
                for t in range(n_out):
                    q[t] = retarget(seq[t])
                    kind = "mhr70" if seq.shape[1] == N_MHR70 else "nine_joint"
                    errors[name] += [v for k, v in retarget.position_errors().items() if k in REPORTED_FRAMES[kind][name]]
                    d = retarget.fk(q[t])
                    kp = np.stack([d.site(s).xpos for s in robot.keypoints])
                    robot_pose[t, slices[name]] = (kp - kp[0]).ravel()
                lead = np.minimum(np.arange(n_out) + 1, n_out - 1)
                parts[name]["joints"][:] = q[lead]
                parts[name]["grasp"][:] = np.clip(_resample(grasp[name], times)[lead], 0.0, 1.0)
                if "base" in parts[name]:
                    parts[name]["base"][:] = base[lead]
            robot_pose[:, BASE_VELOCITY_SLICE] = base
            marks = arrays.get("milestones")
            marks = marks[nearest] if marks is not None else np.zeros((n_out, len(milestones)), bool)
            writer.add_episode({"obs/g1_rgb": human.images(e, "g1_rgb", slice(None))[nearest],
                                "obs/vega1_rgb": human.images(e, "vega1_rgb", slice(None))[nearest],
                                "obs/pose": robot_pose.astype(np.float32), **action_arrays(full, layout),
                                "milestones": marks},
                               {"seed": int(attrs.get("seed", e)), "task": task,
                                "success": bool(attrs.get("success", True)), "points": float(attrs.get("points", 0.0))})
            if progress:
                print(f"episode {e}: {length} human frames -> {n_out} robot steps")
        if scene is not None:
            scene.close()
    summary = {"episodes": len(human), "source": source, "time_scale": time_scale}
    for name, values in errors.items():
        v = np.asarray(values) * 1000
        frames = "hands" if source == "simulation" else "hands along the forearm"
        summary[f"{name}_hand_error_mm"] = ({"frames": frames, "mean": float(v.mean()), "p95": float(np.percentile(v, 95)),
                                             "max": float(v.max())} if len(v) else None)
    meta_retarget = dict(meta["retarget"], errors=summary)
    writer.finalize(retarget=meta_retarget)
    return summary


# The matched frames whose error a conversion reports: the hands (mhr70), or from the nine joints
# the hands placed along the forearms (the nine joints hold no hand).
REPORTED_FRAMES = {"mhr70": {"g1": ("left_hand_grasp", "right_hand_grasp"), "vega1": ("L_hand_grasp", "R_hand_grasp")},
                   "nine_joint": {"g1": ("left_hand_grasp", "right_hand_grasp"), "vega1": ("L_hand_grasp", "R_hand_grasp")}}

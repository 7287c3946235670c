"""Do the simulated people land in the robots' frame? R_role as the paper gives it against R_role
derived from each recording's master camera, per task and role.

    MUJOCO_GL=egl python benchmarks/human_alignment.py [--seeds 3] [--task T ...] [--json PATH]

For each task with simulated demonstrators and seeds 0 .. N-1: the people play the plan (no
rendering); their true keypoints, seen through the master camera's world-convention axes (what the
pipeline's calibration recovers, without its estimation error), are mapped by each R_role into the
57-number pose (duet_envs.human.pipeline.pose.human_pose). Reported:
- alignment (duet_envs.human.sim.alignment): the fraction of frames in which each person faces +x
  and has the left shoulder on +y, and, for Vega1's person, the fraction of forward-walking frames
  (facing the robot's working heading) with a positive vx; the robots do all three in every frame.
- trajectory distance: the robot expert's pose on the same seeds beside the people's, both
  resampled to 50 matching phases of the clip (t / clip length), each modality normalised by its
  own mean and standard deviation per dimension (as training normalises them), then the mean over
  phases of the Euclidean distance per keypoint (normalised units), averaged over each robot's
  nine keypoints and over Vega1's base velocity.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

import duet_envs
from duet_envs.constants import BASE_VELOCITY_SLICE, CONTROL_HZ, G1_SLICE, VEGA1_SLICE
from duet_envs.human.pipeline.pose import human_pose, role_rotation_deg, rotation_intrinsic_xyz
from duet_envs.human.sim.alignment import alignment, camera_axes, walking_vx
from duet_envs.human.sim.record import simulated_role_rotation_deg
from duet_envs.human.sim.scene import HumanScene, human_tasks
from duet_envs.policy import resolve_policy
from duet_envs.registration import make_task

ROLES = ("g1", "vega1")
PHASES = 50


def robot_poses(task: str, seeds) -> list[np.ndarray]:
    """The scripted experts' (T, 57) pose per seed (every step of a full clip)."""
    env = duet_envs.make(task, obs_mode="pose")
    expert = resolve_policy("expert", task)
    out = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        expert.reset(env=env.unwrapped, seed=seed)
        poses, done = [obs["pose"]], False
        while not done:
            obs, _, terminated, truncated, _ = env.step(expert(obs))
            poses.append(obs["pose"])
            done = terminated or truncated
        out.append(np.asarray(poses))
    env.close()
    return out


def at_phases(pose: np.ndarray, n: int = PHASES) -> np.ndarray:
    """(n, D): `pose` (T, D) linearly resampled at n evenly spaced phases of its clip."""
    t = np.linspace(0.0, 1.0, len(pose))
    s = np.linspace(0.0, 1.0, n)
    return np.stack([np.interp(s, t, pose[:, d]) for d in range(pose.shape[1])], axis=1)


def normalised(poses: list[np.ndarray]) -> list[np.ndarray]:
    stacked = np.concatenate(poses)
    mean, std = stacked.mean(axis=0), np.maximum(stacked.std(axis=0), 1e-6)
    return [(p - mean) / std for p in poses]


def distances(human: list[np.ndarray], robot: list[np.ndarray]) -> dict[str, float]:
    h = normalised([at_phases(p) for p in human])
    r = normalised([at_phases(p) for p in robot])
    out = {}
    for name, sl in (("g1", G1_SLICE), ("vega1", VEGA1_SLICE)):
        per_kp = [np.linalg.norm((a[:, sl] - b[:, sl]).reshape(PHASES, 9, 3), axis=2).mean(axis=0) for a, b in zip(h, r)]
        out[name] = float(np.mean(per_kp))
    out["base"] = float(np.mean([np.linalg.norm(a[:, BASE_VELOCITY_SLICE] - b[:, BASE_VELOCITY_SLICE], axis=1).mean()
                                 for a, b in zip(h, r)]))
    return out


def measure(task: str, seeds) -> dict:
    scene = HumanScene(task, master_size=(48, 64), head_size=16)
    working_yaw = make_task(task).working_yaw
    rows = {"paper": {"deg": [list(map(float, d)) for d in role_rotation_deg(task)]}, "derived": {}}
    people = []
    for seed in seeds:
        ep = scene.run(seed, render=False, keep_vertices=False)
        cam_pos, cam_rot = scene.master_pose()
        world = {r: ep.control_keypoints[r] for r in ROLES}
        camera = {r: camera_axes(world[r], cam_pos, cam_rot) for r in ROLES}
        people.append((world, camera))
        rows["derived"]["deg"] = [np.round(d, 2).tolist() for d in simulated_role_rotation_deg(task, cam_rot)]
    scene.close()
    robot = robot_poses(task, seeds)
    for name, row in rows.items():
        mats = [rotation_intrinsic_xyz(d) for d in row["deg"]]
        for i, role in enumerate(ROLES):
            a = [alignment(camera[role], mats[i]) for _, camera in people]
            row[role] = {k: float(np.mean([x[k] for x in a])) for k in a[0]}
        walks = [walking_vx(world["vega1"], camera["vega1"], mats[1], working_yaw[1], 1.0 / CONTROL_HZ)
                 for world, camera in people]
        frames = sum(n for _, n in walks)
        row["vega1"]["vx_positive_walking"] = (float(sum(f * n for f, n in walks if n) / frames) if frames
                                               else float("nan"))
        row["vega1"]["walking_frames"] = frames
        human = [human_pose(camera["g1"], camera["vega1"], task, 1.0 / CONTROL_HZ, row["deg"])
                 for world, camera in people]
        row["distance"] = distances(human, robot)
    return rows


def table(results: dict) -> str:
    lines = ["| task | R_role | G1's person: faces +x / left on +y | Vega1's person: faces +x / left on +y / vx > 0 walking (frames) | distance to the robots' pose: G1 / Vega1 / base |",
             "|---|---|---|---|---|"]
    for task, rows in results.items():
        for name, row in rows.items():
            g, v, d = row["g1"], row["vega1"], row["distance"]
            vx = "n/a" if not v["walking_frames"] else f"{v['vx_positive_walking']:.2f}"
            lines.append(f"| {task} | {name} {row['deg']} | {g['faces_x']:.2f} / {g['left_on_y']:.2f} | "
                         f"{v['faces_x']:.2f} / {v['left_on_y']:.2f} / {vx} ({v['walking_frames']}) | "
                         f"{d['g1']:.2f} / {d['vega1']:.2f} / {d['base']:.2f} |")
    return "\n".join(lines)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--task", nargs="+", default=None)
    p.add_argument("--json", default=None)
    args = p.parse_args()
    tasks = args.task or [t for t in human_tasks() if not t.endswith("-OOD")]
    results = {t: measure(t, range(args.seeds)) for t in tasks}
    print(table(results))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

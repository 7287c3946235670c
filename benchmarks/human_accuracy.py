"""Accuracy of the human pipeline against the simulation's ground truth, per task.

    MUJOCO_GL=egl python benchmarks/human_accuracy.py --seeds 3 [--plan-seeds 20] [--append]

For each task with simulated demonstrators: the people play the plan (seeds 0 .. N-1, full clip,
master 640 x 480 at 15 Hz); the simulated estimator feeds the paper's pipeline (depth filters on);
the recovered keypoints are compared with the truth in the master camera's world axes. Three
conditions: the estimator noise-free on exact depth; its default noise on exact depth; its default
noise on the depth a D435 gives (duet_envs.human.pipeline.depth.D435Noise, the default of the
simulated master camera). Reported:
- scale error: mean |s / s_true - 1| of the depth calibration's scale (%);
- MPJPE: mean per-joint position error of the nine joints (mm), per frame as calibrated, and after
  the pipeline's smoothing; "pose space": the same neck-recentred (what the 57-number pose holds);
- the plans' success (the task's own milestones) over --plan-seeds seeds, without rendering.
Floors: noise-free MPJPE < 5 mm, default noise (either depth) < 40 mm.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from duet_envs.human.sim.estimator import EstimatorNoise
from duet_envs.human.pipeline.pose import NINE_JOINTS
from duet_envs.human.pipeline.process import ROLES, run_pipeline
from duet_envs.human.sim.record import simulated_recording
from duet_envs.human.sim.scene import HumanScene, human_tasks

J = list(NINE_JOINTS)


def errors(result, truth) -> dict[str, list[float]]:
    out = {"scale": [], "raw": [], "smoothed": [], "pose": []}
    for role in ROLES:
        ok = result.valid[role]
        scale = np.array([f.scale if f else np.nan for f in result.fits[role]])
        out["scale"].extend(np.abs(scale[ok] / truth["scales"][role][ok] - 1).tolist())
        t = truth["keypoints"][role]
        out["raw"].extend(np.linalg.norm(result.keypoints[role][ok][:, J] - t[ok][:, J], axis=-1).ravel().tolist())
        sm = result.smoothed[role]
        good = np.isfinite(sm[:, J]).all(axis=(1, 2))
        out["smoothed"].extend(np.linalg.norm(sm[good][:, J] - t[good][:, J], axis=-1).ravel().tolist())
        rel = lambda k: k[:, J] - k[:, [69]]
        out["pose"].extend(np.linalg.norm(rel(result.keypoints[role][ok]) - rel(t[ok]), axis=-1).ravel().tolist())
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", nargs="+", default=list(t for t in human_tasks() if not t.endswith("-OOD")))
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--plan-seeds", type=int, default=20)
    parser.add_argument("--append", action="store_true", help="append the table to benchmarks/RESULTS.md")
    args = parser.parse_args(argv)
    rows = []
    conditions = {"none": ("none", False), "default": ("default", False), "default, D435 depth": ("default", True)}
    for task in args.task:
        scenes = {noisy: HumanScene(task, depth_noise=noisy) for noisy in (False, True)}
        points = [scenes[False].run(s, render=False, keep_vertices=False).info["points"] for s in range(args.plan_seeds)]
        acc = {name: {"scale": [], "raw": [], "smoothed": [], "pose": []} for name in conditions}
        start = time.perf_counter()
        for seed in range(args.seeds):
            episodes = {noisy: scene.run(seed) for noisy, scene in scenes.items()}
            for name, (noise, noisy) in conditions.items():
                rec, truth = simulated_recording(episodes[noisy], EstimatorNoise.named(noise), seed=seed)
                for k, v in errors(run_pipeline(rec), truth).items():
                    acc[name][k].extend(v)
            del episodes
        wall = time.perf_counter() - start
        for scene in scenes.values():
            scene.close()
        success = float(np.mean(np.array(points) == 1.0))
        for name, a in acc.items():
            rows.append((task, name, 100 * np.mean(a["scale"]), 1000 * np.mean(a["raw"]), 1000 * np.mean(a["smoothed"]),
                         1000 * np.mean(a["pose"]), 1000 * np.percentile(a["raw"], 95)))
        print(f"{task}: plan success {success:.0%} over {args.plan_seeds} seeds (mean points {np.mean(points):.2f}); "
              f"{args.seeds} seeds rendered (exact and D435 depth) in {wall:.0f} s", flush=True)
        rows.append((task, "plan", success, np.mean(points), args.plan_seeds))
    lines = ["| task | estimator noise, depth | scale error % | MPJPE mm (per frame) | MPJPE mm (smoothed) | "
             "pose space mm (neck-recentred) | 95th pct mm | floor |", "|---|---|---|---|---|---|---|---|"]
    plan_lines = []
    for row in rows:
        if row[1] == "plan":
            plan_lines.append(f"- {row[0]}: the human plan succeeds in {row[2]:.0%} of {row[4]} seeds "
                              f"(mean points {row[3]:.2f}), scored by the task's milestones.")
            continue
        task, name, scale, raw, smooth, pose, p95 = row
        floor = "< 5 mm" if name == "none" else "< 40 mm"
        met = (raw < 5) if name == "none" else (raw < 40)
        lines.append(f"| {task} | {name} | {scale:.3f} | {raw:.1f} | {smooth:.1f} | {pose:.1f} | {p95:.1f} | "
                     f"{floor}: {'met' if met else 'NOT met'} |")
    text = "\n".join(lines + [""] + plan_lines)
    print(text)
    if args.append:
        results = Path(__file__).with_name("RESULTS.md")
        with results.open("a") as f:
            f.write(f"\n## `python benchmarks/human_accuracy.py --seeds {args.seeds} --plan-seeds {args.plan_seeds}` "
                    "(human pipeline vs simulation ground truth, master 640 x 480, 15 Hz)\n\n")
            f.write(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

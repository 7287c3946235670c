"""Retargeting error on the simulated human demonstrations, and the teleop loop's cost (issue 9).

    python benchmarks/retarget.py [--task BoardTilting] [--episodes 4] [--seed 0]
                                  [--human-dataset PATH | --record N] [--teleop-ticks N]
                                  [--operators N] [--json PATH]

What is measured, per robot, over every 10 Hz frame of `episodes` simulated demonstrations
(duet_envs.human.sim.scene, seeds seed .. seed + episodes - 1):

1. mhr70 ground truth: the demonstrators' own 70 keypoints (`ground_truth_keypoints`) retargeted
   with the mhr70 tables; error = |robot grasp site - its target| (mm), the target being the
   person's hand (grasp site) mapped by the table (root frame, scales, offsets); also split into
   hands reaching (more than 0.15 m ahead of the hips) and hands at rest beside the thighs.
2. nine joints, ground truth: the same people reduced to the pose space's nine joints
   (neck-relative, heading from the hips); error at the frames the nine-joint tables lead with
   (the hands placed a human hand's length along the forearm: the hands' own pose is not in the
   nine joints), and the robot hands' distance from the hand targets the mhr70 table gives for
   the same frame (how well the pose space alone places the hands).
3. nine joints through the paper's pipeline: a human dataset recorded by `record_human` (the
   simulated detector and body estimator with its default noise, depth calibration, 10 Hz
   resampling) converted by `retarget_human_dataset(source="pose")`: the error of the hands
   placed along the forearm; and `source="simulation"` (ground truth hands and grip) on the same
   episodes, time-stretched by 1.5.

Also: milliseconds per frame of one Retargeter call (warm-started, one core); with
`--teleop-ticks N`, the milliseconds per tick of a live keyboard session (SDL's dummy video
driver, not real time: env step in end-effector mode, 224 x 224 dataset images, the window's
views rendered and drawn), with and without the third-person view: a live session keeps its
10 Hz only below 100 ms. With `--operators N`: scripted operators (duet_envs.teleop.operator)
do Board Tilting through the teleop interface alone (controller states, the paper's mapping, the
jog limits) on seeds seed .. seed + N - 1: success rate and points of the kept takes.
The robots' root follows their own controllers, so errors are in each robot's root frame.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from duet_envs.retarget import (
    REPORTED_FRAMES,
    Retargeter,
    human_frames,
    nine_joints_of,
    retarget_human_dataset,
)
from duet_envs.robots import ROBOTS


def stats(values_mm) -> dict[str, float] | None:
    v = np.asarray(values_mm, float)
    if v.size == 0:
        return None
    return {"mean": float(v.mean()), "median": float(np.median(v)), "p95": float(np.percentile(v, 95)),
            "max": float(v.max()), "n": int(v.size)}


def ground_truth(task: str, seeds: list[int]) -> dict:
    from duet_envs.human.sim.scene import HumanScene, ground_truth_keypoints

    scene = HumanScene(task, master_size=(48, 64), head_size=8)
    out = {"mhr70": {n: [] for n in ROBOTS}, "nine": {n: [] for n in ROBOTS}, "ms_per_frame": {n: [] for n in ROBOTS},
           "reaching": {n: [] for n in ROBOTS}, "resting": {n: [] for n in ROBOTS},
           "nine_vs_true": {n: [] for n in ROBOTS}}
    for seed in seeds:
        people = ground_truth_keypoints(task, seed, scene=scene)
        for name in ROBOTS:
            for kind, frames in (("mhr70", people[name]), ("nine", nine_joints_of(people[name]))):
                retarget = Retargeter(name)
                reported = REPORTED_FRAMES["mhr70" if kind == "mhr70" else "nine_joint"][name]
                start = time.perf_counter()
                truth = Retargeter(name)  # the mhr70 table's hand targets, for the nine-joint path
                for k, frame in enumerate(frames):
                    solved = retarget(frame)
                    errors = retarget.position_errors()
                    out[kind][name] += [1000 * errors[f] for f in reported]
                    if kind == "nine":
                        hands = truth.targets(people[name][k])
                        reached = retarget.hand_positions(solved)
                        for site, p in zip(ROBOTS[name].grasp_sites, reached):
                            out["nine_vs_true"][name].append(1000 * float(np.linalg.norm(p - hands[site][0])))
                    if kind == "mhr70":
                        # Split by what the hand does: reaching ahead of the hips (working), or
                        # hanging beside the thigh (standing at rest).
                        human = human_frames(frame)
                        origin, heading = human["root"]
                        for f, side in zip(reported, ("left", "right")):
                            ahead = (heading.T @ (human[f"{side}_hand"][0] - origin))[0]
                            out["reaching" if ahead > 0.15 else "resting"][name].append(1000 * errors[f])
                if kind == "mhr70":
                    out["ms_per_frame"][name].append(1000 * (time.perf_counter() - start) / len(frames))
    scene.close()
    return {"mhr70_hands_mm": {n: stats(v) for n, v in out["mhr70"].items()},
            "mhr70_hands_reaching_mm": {n: stats(v) for n, v in out["reaching"].items()},
            "mhr70_hands_resting_mm": {n: stats(v) for n, v in out["resting"].items()},
            "nine_joint_reported_mm": {n: stats(v) for n, v in out["nine"].items()},
            "nine_joint_hands_vs_mhr70_targets_mm": {n: stats(v) for n, v in out["nine_vs_true"].items()},
            "ms_per_frame": {n: float(np.median(v)) for n, v in out["ms_per_frame"].items()},
            "frames_per_person": len(people["g1"]), "episodes": len(seeds)}


def pipeline(human_dataset: str) -> dict:
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for source in ("pose", "simulation"):
            summary = retarget_human_dataset(human_dataset, os.path.join(tmp, f"{source}.hdf5"), source=source)
            out[source] = {n: summary[f"{n}_hand_error_mm"] for n in ROBOTS}
            out["episodes"] = summary["episodes"]
    return out


def teleop_tick_ms(task: str, ticks: int) -> dict[str, float]:
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    import pygame

    from duet_envs.cli.teleop import run_live

    out = {}
    for view in ("ego", "third"):
        presses = {0: "1", 1: "9", 2: "w"}  # G1 on, Vega1 on, G1's left hand forward

        def before(i, presses=presses):
            if i in presses:
                pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.key.key_code(presses[i]), mod=0))

        with tempfile.TemporaryDirectory() as tmp:
            run_live(task, os.path.join(tmp, "t.hdf5"), device="keyboard", view=view, max_ticks=5, realtime=False,
                     before_tick=before, progress=False)  # warm up: compile, renderers
            start = time.perf_counter()
            run_live(task, os.path.join(tmp, "u.hdf5"), device="keyboard", view=view, max_ticks=ticks,
                     realtime=False, before_tick=before, progress=False)
            out[view] = 1000 * (time.perf_counter() - start) / ticks
    return out


def board_tilting_operators(session, delay: float = 2.5):
    """Per tick, both operators' controller states for Board Tilting (a generator).

    The hands follow the scripted expert's plan (duet_policies.experts.board_tilting, its hand-target
    arc, with a shorter hold), `delay` seconds late: Vega1's operator first drives to the working
    spot on the drive layer (the sticks cannot drive and jog at once), then switches to the arms
    (View). Tick 0: G1's operator starts (Menu), Vega1's records (Y); tick 1: Vega1's starts (X).
    The caller keeps the take (Vega1's Left Axis Click) when it wants."""
    from duet_envs.robots.vega1 import VEGA1
    from duet_envs.tasks import board_tilting as T
    from duet_envs.teleop.devices import ControllerState
    from duet_envs.teleop.operator import JogOperator
    from duet_policies.experts.board_tilting import BoardTiltingExpert, BoardTiltingPlan
    from duet_policies.experts.common import drive_base, to_root

    expert = BoardTiltingExpert(plan=BoardTiltingPlan(tilt_end=11.0, hold_end=14.0, lower_end=17.0, release_end=17.5))
    expert.reset(env=session.env)
    plan = expert.plan
    operators = {name: JogOperator(name, expert.hand[name], session.env.dt) for name in ("g1", "vega1")}
    yield {"g1": ControllerState.make({"menu"}), "vega1": ControllerState.make({"y"})}
    yield {"g1": ControllerState(), "vega1": ControllerState.make({"x"})}
    tick = 2
    while True:
        t = max(0.0, tick * session.env.dt - delay)
        closing = (t - plan.approach_end) / (plan.close_end - plan.approach_end)
        grasp = float(np.clip(closing, 0.0, 1.0)) if t < plan.lower_end else 0.0
        states = {}
        for name, op in operators.items():
            if name == "vega1" and session.operators[name].layer == "drive":
                base = session.env.proprioception(name)["vega1_base"]
                goal = T.VEGA1_WORK
                off = np.hypot(base[0] - goal.x, base[1] - goal.y) + abs((base[2] - goal.yaw + np.pi) % (2 * np.pi) - np.pi)
                if off < 0.03 and np.abs(base[3:]).max() < 0.05:
                    states[name] = ControllerState.make({"view"})  # there: sticks to the arms
                else:
                    command = drive_base(base, (goal.x, goal.y), goal.yaw, VEGA1.base_velocity_limits)
                    states[name] = op.drive(command, VEGA1.base_velocity_limits)
                continue
            # The expert's world target for this hand at time t (privileged, as the expert's own).
            position, rotation = to_root(*session.env.root_pose(name), *expert._hand_target(name, t))
            states[name] = op.arms(session.operators[name].targets[op.hand], position, rotation, grasp)
        yield states
        tick += 1


def scripted_operators(task: str, seeds: list[int]) -> dict:
    from duet_envs.teleop.devices import ControllerState
    from duet_envs.teleop.session import TeleopSession

    if task not in ("BoardTilting", "BoardTilting-OOD"):
        raise ValueError("scripted operators exist for BoardTilting only")
    points, successes = [], 0
    with tempfile.TemporaryDirectory() as tmp:
        for seed in seeds:
            session = TeleopSession(task, os.path.join(tmp, f"{seed}.hdf5"), seed=seed, image_size=16)
            script = board_tilting_operators(session)
            for tick in range(session.env.max_episode_steps + 1):
                session.tick(tick * session.env.dt, next(script))
            session.tick((session.env.max_episode_steps + 1) * session.env.dt,
                         {"vega1": ControllerState.make({"left_axis_click"})})
            summary = session.close()
            successes += summary["successes"]
            points.append(float(session.info["points"]))
    return {"seeds": seeds, "successes": successes, "points": points}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", default="BoardTilting")
    p.add_argument("--episodes", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--human-dataset", default=None, help="a recorded human dataset for part 3")
    p.add_argument("--record", type=int, default=0,
                   help="record this many human episodes for part 3 (master camera 320 x 240; about 80 s each)")
    p.add_argument("--teleop-ticks", type=int, default=0, help="time this many ticks of a live keyboard session")
    p.add_argument("--operators", type=int, default=0, help="scripted operators on this many Board Tilting seeds")
    p.add_argument("--json", default=None)
    args = p.parse_args()
    seeds = list(range(args.seed, args.seed + args.episodes))
    result = {"task": args.task}
    if seeds:
        result["ground_truth"] = ground_truth(args.task, seeds)
    human = args.human_dataset
    if human is None and args.record:
        from duet_envs.human.sim.record import record_human

        human = os.path.join(tempfile.mkdtemp(), "human.hdf5")
        record_human(args.task, args.record, args.seed, human, image_size=32, master_size=(240, 320), progress=False)
    if human is not None:
        result["pipeline"] = pipeline(human)
    if args.teleop_ticks:
        result["teleop_ms_per_tick"] = teleop_tick_ms(args.task, args.teleop_ticks)
    if args.operators:
        result["scripted_operators"] = scripted_operators(args.task, list(range(args.seed, args.seed + args.operators)))
    print(json.dumps(result, indent=2))
    if args.json:
        from duet_envs.io import write_json_atomic

        write_json_atomic(args.json, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

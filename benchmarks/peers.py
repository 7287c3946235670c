"""Our tasks against the closest peers, side by side, with one protocol.

    python benchmarks/peers.py --setup          # once: a separate venv with the peers (PyPI)
    python benchmarks/peers.py [--out benchmarks/peers.md]

Peers: gym-aloha (ALOHA bimanual insertion, 50 Hz control, dm_control) and robosuite
(TwoArmHandover with two Pandas, 20 Hz). They pin other MuJoCo and NumPy versions than ours, so
they run in their own virtual environment (`benchmarks/.peers-venv`, made by `--setup` from
benchmarks/peers-requirements.txt); this script calls itself there with `--peer NAME` and reads
the JSON it prints.

Protocol, the same for everyone, one process on one core:
- state: env steps per second with state observations only, median of 3 timed windows after a
  warm-up; simulated seconds per wall second = steps/s x control period.
- cameras: the same with two 224 x 224 RGB cameras rendered every step.
- reset: median wall time of a reset (fresh seed each time).
gym-aloha always renders three 480 x 640 images inside its observation; for "state" that
rendering is switched off (its task's get_observation without images), and "cameras" renders
two 224 x 224 images (the top and angle cameras), so the comparison measures the simulator, not
the wrapper's fixed choices. robosuite uses its own camera observations (agentview and the
first robot's eye-in-hand camera) at 224 x 224.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
PEERS_VENV = HERE / ".peers-venv"
WINDOWS = 3


def _median_rate(step, steps: int) -> float:
    rates = []
    for _ in range(WINDOWS):
        start = time.perf_counter()
        for _ in range(steps):
            step()
        rates.append(steps / (time.perf_counter() - start))
    return statistics.median(rates)


def _median_ms(fn, n: int) -> float:
    times = []
    for i in range(n):
        start = time.perf_counter()
        fn(i)
        times.append((time.perf_counter() - start) * 1000)
    return statistics.median(times)


# --------------------------------------------------------------------------- ours
def measure_ours(task: str, steps: int) -> dict:
    import duet_envs

    out = {"name": f"duet-envs {task}", "control_hz": 10}
    for mode, n in (("state", steps), ("cameras", max(steps // 8, 20))):
        env = duet_envs.make(task, obs_mode="state" if mode == "state" else "rgb", image_size=224)
        env.reset(seed=0)
        action = env.hold_action()
        for _ in range(5):
            env.step(action)
        out[f"{mode}_steps_per_s"] = _median_rate(lambda: env.step(action), n)
        if mode == "state":
            out["reset_ms"] = _median_ms(lambda i: env.reset(seed=i + 1), 30)
        env.close()
    return out


# --------------------------------------------------------------------------- peers
def measure_aloha(steps: int) -> dict:
    import gymnasium as gym
    import gym_aloha  # noqa: F401  (registers the ids)
    import numpy as np

    env = gym.make("gym_aloha/AlohaInsertion-v0", obs_type="pixels_agent_pos")
    env.reset(seed=0)
    inner = env.unwrapped._env  # the dm_control control.Environment
    task = inner.task
    state_only = {"render": False}

    def get_observation(physics_):
        out = collections.OrderedDict()
        out["qpos"] = task.get_qpos(physics_)
        out["qvel"] = task.get_qvel(physics_)
        out["env_state"] = task.get_env_state(physics_)
        if state_only["render"]:
            out["images"] = {"top": physics_.render(height=224, width=224, camera_id="top"),
                             "angle": physics_.render(height=224, width=224, camera_id="angle")}
        return out

    task.get_observation = get_observation
    rng = np.random.default_rng(0)
    low, high = env.action_space.low, env.action_space.high
    action = (low + high) / 2 + 0.01 * rng.standard_normal(low.shape)
    out = {"name": "gym-aloha AlohaInsertion-v0", "control_hz": 50}
    for mode, n in (("state", steps), ("cameras", max(steps // 8, 20))):
        state_only["render"] = mode == "cameras"
        inner.reset()
        for _ in range(5):
            inner.step(action)
        out[f"{mode}_steps_per_s"] = _median_rate(lambda: inner.step(action), n)
    state_only["render"] = False
    from gym_aloha.tasks.sim import BOX_POSE
    from gym_aloha.utils import sample_insertion_pose

    def reset(i):  # the wrapper's reset, without its three 480 x 640 renders
        BOX_POSE[0] = np.concatenate(sample_insertion_pose(i + 1))
        inner.reset()

    out["reset_ms"] = _median_ms(reset, 10)
    return out


def measure_robosuite(steps: int) -> dict:
    import robosuite as suite

    out = {"name": "robosuite TwoArmHandover (2 x Panda)", "control_hz": 20}
    for mode in ("state", "cameras"):
        cams = mode == "cameras"
        env = suite.make("TwoArmHandover", robots=["Panda", "Panda"], has_renderer=False,
                         has_offscreen_renderer=cams, use_camera_obs=cams, control_freq=20,
                         camera_names=["agentview", "robot0_eye_in_hand"], camera_heights=224,
                         camera_widths=224, horizon=100000)
        env.reset()
        low, high = env.action_spec
        action = (low + high) / 2
        for _ in range(5):
            env.step(action)
        n = steps // 4 if not cams else max(steps // 16, 20)
        out[f"{mode}_steps_per_s"] = _median_rate(lambda: env.step(action), n)
        if not cams:
            out["reset_ms"] = _median_ms(lambda i: env.reset(), 5)
        env.close()
    return out


PEERS = {"aloha": measure_aloha, "robosuite": measure_robosuite}


# --------------------------------------------------------------------------- driver
def setup() -> None:
    subprocess.run([sys.executable, "-m", "venv", str(PEERS_VENV)], check=True)
    pip = [str(PEERS_VENV / "bin" / "python"), "-m", "pip", "install", "--quiet"]
    subprocess.run(pip + ["--upgrade", "pip"], check=True)
    subprocess.run(pip + ["-r", str(HERE / "peers-requirements.txt")], check=True)


def run_peer(name: str, steps: int, python: str) -> dict:
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    proc = subprocess.run([python, __file__, "--peer", name, "--steps", str(steps)], env=env,
                          capture_output=True, text=True, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def table(rows: list[dict], ours_first: list[dict]) -> str:
    lines = ["| env | control Hz | state steps/s | state sim s/s | 2 x 224^2 cameras steps/s | reset ms |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['name']} | {r['control_hz']} | {r['state_steps_per_s']:.0f} | "
                     f"{r['state_steps_per_s'] / r['control_hz']:.1f} | {r['cameras_steps_per_s']:.1f} | "
                     f"{r['reset_ms']:.2f} |")
    peers = [r for r in rows if not r["name"].startswith("duet-envs")]
    if peers and ours_first:
        lines += ["", "Ratios ours / theirs (simulated seconds per wall second, state; steps/s, cameras; "
                  "reset time theirs / ours):", "",
                  "| ours | vs | sim s/s ratio | camera steps/s ratio | reset speed-up |", "|---|---|---|---|---|"]
        for o in ours_first:
            for p in peers:
                lines.append(
                    f"| {o['name']} | {p['name']} | "
                    f"{(o['state_steps_per_s'] / o['control_hz']) / (p['state_steps_per_s'] / p['control_hz']):.1f} | "
                    f"{o['cameras_steps_per_s'] / p['cameras_steps_per_s']:.1f} | {p['reset_ms'] / o['reset_ms']:.0f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--setup", action="store_true", help="create the peers' venv and exit")
    parser.add_argument("--peer", choices=sorted(PEERS), help=argparse.SUPPRESS)
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--peers-python", default=str(PEERS_VENV / "bin" / "python"))
    parser.add_argument("--out", default=None, help="write the markdown table here")
    args = parser.parse_args()
    if args.setup:
        setup()
        return
    if args.peer:
        print(json.dumps(PEERS[args.peer](args.steps)))
        return
    from duet_envs.registration import TASKS

    ours = [measure_ours(task, args.steps) for task in TASKS if not task.endswith("-OOD")]
    peers = []
    if Path(args.peers_python).exists():
        peers = [run_peer(name, args.steps, args.peers_python) for name in PEERS]
    else:
        print(f"(no peers: {args.peers_python} missing; run with --setup first)", file=sys.stderr)
    text = table(ours + peers, ours)
    print(text)
    if args.out:
        from duet_envs.io import write_text_atomic

        write_text_atomic(args.out, "# Speed against the peers\n\nMade by `python benchmarks/peers.py`; "
                          "protocol in its docstring. Machine: 2 cores, software rendering (llvmpipe).\n\n"
                          + text + "\n")


if __name__ == "__main__":
    main()

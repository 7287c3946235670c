"""A short expert rollout, the evaluator's results.json, the command line, the docs."""

import json
import os
from pathlib import Path

import numpy as np
import pytest

import duet_envs
from duet_envs.action import action_doc
from duet_envs.cli import main
from duet_envs.evaluation.evaluator import wilson_interval
from duet_envs.policy import resolve_policy
from duet_envs.robots import ROBOTS

ROOT = Path(__file__).resolve().parents[1]


def test_expert_reaches_the_first_milestone():
    env = duet_envs.make("BoardTilting")
    expert = resolve_policy("expert", "BoardTilting")
    obs, info = env.reset(seed=11)
    expert.reset(env=env, seed=11)
    for _ in range(110):
        obs, reward, terminated, truncated, info = env.step(expert(obs))
        if info["milestones"]["partial_containment"]:
            break
    assert info["milestones"]["partial_containment"], info
    assert info["board_on_table"]
    env.close()


def test_duet_eval_writes_results(tmp_path, capsys):
    code = main(["eval", "--task", "BoardTilting", "--policy", "zero", "--episodes", "2", "--seed", "5",
                 "--out", str(tmp_path), "--quiet"])
    assert code == 0
    results = json.loads((tmp_path / "results.json").read_text())
    r = results["tasks"]["BoardTilting"]
    assert results["policy"] == "zero"
    assert r["episodes"] == 2 and r["seed"] == 5
    assert [e["seed"] for e in r["per_episode"]] == [5, 6]
    assert r["points_total"] == sum(e["points"] for e in r["per_episode"]) == 0.0
    assert r["milestones"] == {"partial_containment": 0, "full_containment": 0}
    assert all(e["steps"] == 200 for e in r["per_episode"])
    out = capsys.readouterr().out
    assert "| BoardTilting |" in out and "0 / 2" in out


def test_unknown_policy_is_a_clear_error(capsys):
    assert main(["eval", "--task", "BoardTilting", "--policy", "nobody", "--episodes", "1", "--quiet"]) == 2
    assert "unknown policy 'nobody'" in capsys.readouterr().err


def test_wilson_interval():
    lo, hi = wilson_interval(10, 10)
    assert hi == pytest.approx(1.0) and 0.69 < lo < 0.73
    lo, hi = wilson_interval(5, 10)
    assert lo < 0.5 < hi


def test_action_doc_is_up_to_date():
    text = (ROOT / "docs" / "action.md").read_text()
    assert text == action_doc(ROBOTS.values()), "run `duet action-table --write docs/action.md`"


def test_env_suite_does_not_import_torch_or_policies():
    import subprocess
    import sys

    code = ("import sys, duet_envs; e = duet_envs.make('BoardTilting'); e.reset(seed=0); "
            "print('torch' in sys.modules, any(m.startswith('policies') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]


def test_results_do_not_depend_on_the_number_of_workers():
    from duet_envs.evaluation.evaluator import evaluate_task

    one = evaluate_task("BoardTilting", "random", 3, seed=7, workers=1, progress=False)
    two = evaluate_task("BoardTilting", "random", 3, seed=7, workers=2, progress=False)
    assert one["per_episode"] == two["per_episode"]


def test_random_policy_is_seeded():
    env = duet_envs.make("BoardTilting")
    policy = resolve_policy("random", "BoardTilting")
    actions = []
    for _ in range(2):
        obs, _ = env.reset(seed=3)
        policy.reset(env=env, seed=3)
        actions.append(policy(obs))
    assert env.action_space.contains(actions[0].astype(np.float32))
    np.testing.assert_array_equal(actions[0], actions[1])
    env.close()


def test_the_readmes_custom_policy_runs(tmp_path, monkeypatch, capsys):
    readme = (ROOT / "README.md").read_text()
    start = readme.index("```python\nimport numpy as np\n\n\nclass Clap")
    code = readme[start + len("```python\n"):readme.index("```", start + 10)]
    (tmp_path / "my_policy.py").write_text(code)
    monkeypatch.syspath_prepend(str(tmp_path))
    assert main(["eval", "--task", "BoardTilting", "--policy", "my_policy:Clap", "--episodes", "1",
                 "--quiet"]) == 0
    assert "| BoardTilting |" in capsys.readouterr().out


def test_decentralised_policies_one_per_robot():
    from duet_envs.evaluation.evaluator import evaluate_task

    # Each robot's part of the expert, run as two separate agents, still solves the task.
    r = evaluate_task("BoardTilting", "g1=expert,vega1=expert", 1, seed=0, progress=False)
    assert r["success_rate"] == 1.0
    mixed = resolve_policy("g1=expert,vega1=zero", "BoardTilting")
    env = duet_envs.make("BoardTilting")
    obs, _ = env.reset(seed=0)
    mixed.reset(env=env, seed=0)
    start = {name: env.proprioception(name)[f"{name}_qpos"].copy() for name in env.robots}
    base = obs["vega1_base"][:3].copy()
    for _ in range(30):
        obs, *_ = env.step(mixed(obs))
    assert np.abs(env.proprioception("g1")["g1_qpos"] - start["g1"]).max() > 0.1  # G1 works
    assert np.abs(env.proprioception("vega1")["vega1_qpos"] - start["vega1"]).max() < 0.02  # Vega1 holds
    np.testing.assert_allclose(obs["vega1_base"][:3], base, atol=1e-3)
    env.close()
    with pytest.raises(ValueError, match="one policy per agent"):
        resolve_policy("g1=expert", "BoardTilting")


class _LeftHandWave:
    """An agent policy seeing only G1's own observation (the PettingZoo view)."""

    def __init__(self, task, agent):
        self.agent = agent

    def reset(self, *, env, seed, agent):
        self.hold = env.hold_action()[env.layout.agent_slices[agent]]

    def __call__(self, observation):
        assert set(observation) >= {"qpos", "qvel", "grasp", "pose"} and observation["pose"].shape == (27,)
        return self.hold


def test_agent_policies_see_their_own_observation():
    policy = resolve_policy("g1=tests.test_expert_and_eval:_LeftHandWave,vega1=zero", "BoardTilting")
    env = duet_envs.make("BoardTilting")
    obs, _ = env.reset(seed=0)
    policy.reset(env=env, seed=0)
    action = policy(obs)
    np.testing.assert_allclose(action, env.hold_action())
    env.close()


def test_eval_films_the_first_episode(tmp_path):
    av = pytest.importorskip("av")
    assert main(["eval", "--task", "DollPassing", "--policy", "zero", "--episodes", "2", "--seed", "3",
                 "--out", str(tmp_path), "--video", "--workers", "2", "--quiet"]) == 0
    videos = sorted((tmp_path / "videos").iterdir())
    assert [v.name for v in videos] == ["DollPassing_seed3.mp4"]
    with av.open(str(videos[0])) as container:
        n = sum(1 for _ in container.decode(video=0))
    assert n == 301  # the reset frame and one per step


def test_ray_backend_gives_the_same_results_as_local():
    pytest.importorskip("ray")
    from duet_envs.evaluation.evaluator import evaluate_task

    local = evaluate_task("BoardTilting", "random", 2, seed=11, workers=1, progress=False)
    on_ray = evaluate_task("BoardTilting", "random", 2, seed=11, workers=2, progress=False, backend="ray")
    assert on_ray["per_episode"] == local["per_episode"]
    with pytest.raises(ValueError, match="unknown backend"):
        evaluate_task("BoardTilting", "random", 1, seed=0, backend="slurm")


def _listening_sockets() -> dict[str, tuple[str, int]]:
    """{socket inode: (address hex, port)} of the TCP sockets listening on this machine (Linux)."""
    out = {}
    for path in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(path) as f:
            for line in list(f)[1:]:
                local, state, inode = line.split()[1], line.split()[3], line.split()[9]
                if state == "0A":  # LISTEN
                    address, port = local.split(":")
                    out[inode] = (address, int(port, 16))
    return out


def _socket_inodes_of_children() -> set[str]:
    """The socket inodes open in this process and all its descendants (Linux's /proc)."""
    children: dict[int, list[int]] = {}
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{pid}/stat") as f:
                children.setdefault(int(f.read().rsplit(")", 1)[1].split()[1]), []).append(int(pid))
        except OSError:
            pass
    family, todo = set(), [os.getpid()]
    while todo:
        pid = todo.pop()
        family.add(pid)
        todo.extend(children.get(pid, []))
    inodes = set()
    for pid in family:
        try:
            for fd in os.listdir(f"/proc/{pid}/fd"):
                link = os.readlink(f"/proc/{pid}/fd/{fd}")
                if link.startswith("socket:["):
                    inodes.add(link[8:-1])
        except OSError:
            pass
    return inodes


LOOPBACK_HEX = {"0100007F", "0000000000000000FFFF00000100007F", "00000000000000000000000001000000"}


@pytest.mark.skipif(not os.path.exists("/proc/net/tcp"), reason="reads Linux's /proc")
def test_a_local_ray_listens_on_loopback_only():
    pytest.importorskip("ray")
    from duet_envs.evaluation.evaluator import ray_session

    with ray_session() as ray:
        ray.get([ray.remote(lambda: 1).remote() for _ in range(2)])  # workers up, with their servers
        listening = _listening_sockets()
        ours = [listening[i] for i in _socket_inodes_of_children() if i in listening]
    assert len(ours) >= 3  # the GCS, the raylet, the workers: the check saw Ray's servers
    assert all(address in LOOPBACK_HEX for address, _ in ours), ours


@pytest.mark.parametrize("task", sorted(duet_envs.TASKS))
def test_dense_reward_ranks_the_expert_above_random_and_zero_and_rises_with_each_milestone(task):
    """reward_mode="dense": per step in [0, 1], never below k / n once k of n milestones are
    achieved, and the expert's return beats doing nothing and acting at random (seed 0 here; seeds
    0-2 in benchmarks/RESULTS.md)."""
    returns = {}
    for name in ("expert", "random", "zero"):
        env = duet_envs.make(task, reward_mode="dense")
        policy = resolve_policy(name, task)
        obs, _ = env.reset(seed=0)
        policy.reset(env=env, seed=0)
        total, n = 0.0, len(env.task.milestones)
        while True:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            achieved = sum(info["milestones"].values())
            assert 0.0 <= reward <= 1.0 and reward >= achieved / n - 1e-12
            total += reward
            if terminated or truncated:
                break
        returns[name] = total
        env.close()
    assert returns["expert"] > returns["random"] and returns["expert"] > returns["zero"], returns


def test_reward_modes_are_named_and_sparse_is_the_points():
    with pytest.raises(ValueError, match=r"unknown reward_mode 'shaped'; expected one of \('sparse', 'dense'\)"):
        duet_envs.make("BoardTilting", reward_mode="shaped")
    env = duet_envs.make("BoardTilting")
    expert = resolve_policy("expert", "BoardTilting")
    obs, _ = env.reset(seed=0)
    expert.reset(env=env, seed=0)
    total = 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(expert(obs))
        total += reward
        if terminated or truncated:
            break
    assert total == info["points"]  # sparse: the points gained, summed, are the paper's score

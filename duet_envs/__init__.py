"""duet-envs: the DUET paper's two-robot tasks (Unitree G1 + Dexmate Vega1) in MuJoCo.

    import gymnasium as gym, duet_envs
    env = gym.make("Duet/BoardTilting-v0", obs_mode="rgb")            # centralised
    penv = duet_envs.parallel_env("BoardTilting", obs_mode="state")    # PettingZoo, agents g1, vega1
"""

import os

# Offscreen rendering without a display; a user's own choice (glfw, osmesa) wins.
os.environ.setdefault("MUJOCO_GL", "egl")

from duet_envs.registration import ENV_IDS, TASKS, canonical_task_name, register_envs  # noqa: E402

__version__ = "0.2.0"


def make(task: str, **kwargs):
    """The centralised env for `task` (a name such as "BoardTilting" or a Gymnasium id)."""
    from duet_envs.env import DuetEnv

    return DuetEnv(task=canonical_task_name(task), **kwargs)


def parallel_env(task: str, **kwargs):
    """The PettingZoo ParallelEnv for `task`, agents "g1" and "vega1"."""
    from duet_envs.parallel import DuetParallelEnv

    return DuetParallelEnv(task=canonical_task_name(task), **kwargs)


register_envs()

__all__ = ["ENV_IDS", "TASKS", "make", "parallel_env", "__version__"]

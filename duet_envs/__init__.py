"""duet-envs: the DUET paper's two-robot tasks (Unitree G1 + Dexmate Vega1) in MuJoCo.

    import gymnasium as gym, duet_envs
    env = gym.make("Duet/BoardTilting-v0", obs_mode="rgb")            # centralised
    penv = duet_envs.parallel_env("BoardTilting", obs_mode="state")    # PettingZoo, agents g1, vega1
    venv = duet_envs.make_vec("BoardTilting", num_envs=4)              # DuetVectorEnv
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


def make_vec(task: str, num_envs: int = 1, **kwargs):
    """A `DuetVectorEnv` of `num_envs` envs of `task`: the parent steps a share of them, worker
    processes the rest (keyword arguments: `duet_envs.vector.make_vector_env`, `wrappers=`
    among them). `gym.make_vec` gives gymnasium's own vector envs."""
    from duet_envs.vector.env import make_vector_env

    return make_vector_env(task, num_envs, **kwargs)


register_envs()

__all__ = ["ENV_IDS", "TASKS", "make", "make_vec", "parallel_env", "__version__"]

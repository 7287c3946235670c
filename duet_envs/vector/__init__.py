"""Vectorising the Duet envs.

`gymnasium.vector` vectorises the centralised env directly (`gym.vector.AsyncVectorEnv` over
`gym.make("Duet/...-v0")`). The PettingZoo ParallelEnv has two agents with different spaces
(G1's action has 19 numbers, Vega1's 25, and Dict observations), which SuperSuit's
`pettingzoo_env_to_vec_env_v1` refuses as they are (it stacks agents, so their spaces must match).
`parallel_to_gym` wraps the ParallelEnv as one Gymnasium env whose action and observation are
Dicts keyed by agent; that vectorises with `gymnasium.vector` like any env, each worker process
running one ParallelEnv. `supersuit_agents` / `supersuit_vector_env` take SuperSuit's own route
instead (flatten, pad, one row per agent), for parameter-sharing learners.

With rgb observations, give `AsyncVectorEnv` `context="spawn"` (or "forkserver"): a child forked
from a process that has already rendered inherits its EGL context and hangs.

`DuetVectorEnv` is a `gymnasium.vector.VectorEnv` with `SyncVectorEnv`'s semantics whose parent
process steps a share of the sub-envs itself while worker processes step the rest, so that it
scales across cores where `AsyncVectorEnv`'s per-step round trip does not (benchmarks/vector.py
compares them). `duet_envs.make_vec("Duet/BoardTilting-v0", num_envs=N, wrappers=[...])` builds
one (`make_vector_env`); `gym.make_vec` builds gymnasium's own sync (default) or async vector envs.

Modules:
    adapters: `ParallelToGym` / `parallel_to_gym`, the PettingZoo view as one Gymnasium env.
    supersuit: `supersuit_agents`, `supersuit_vector_env`, SuperSuit's route.
    env: `DuetVectorEnv`, `make_vector_env`.
    group: the sub-envs one process hosts, and the worker processes' main loop.
    ipc: shared memory and the parent-worker link (step results, info record layout, signals).
    infos: batching infos as `gymnasium.vector.VectorEnv` does (`merge_infos`, `concatenate_infos`).
"""

from duet_envs.vector.adapters import ParallelToGym, parallel_to_gym
from duet_envs.vector.env import DuetVectorEnv, make_vector_env
from duet_envs.vector.infos import concatenate_infos, merge_infos
from duet_envs.vector.supersuit import supersuit_agents, supersuit_vector_env

__all__ = [
    "DuetVectorEnv",
    "ParallelToGym",
    "concatenate_infos",
    "make_vector_env",
    "merge_infos",
    "parallel_to_gym",
    "supersuit_agents",
    "supersuit_vector_env",
]

"""SuperSuit's route for the PettingZoo view: flatten, pad, one row per agent.

SuperSuit's `pettingzoo_env_to_vec_env_v1` stacks agents, so their spaces must match; the
ParallelEnv's two agents have different ones. `supersuit_agents` homogenises them with SuperSuit's
own wrappers and `supersuit_vector_env` builds SuperSuit's vector env over copies of a task, for
parameter-sharing learners. Both need the `marl` extra.
"""

from __future__ import annotations

from gymnasium import spaces


def supersuit_agents(penv):
    """The ParallelEnv through SuperSuit's usual homogenising wrappers, for parameter-sharing
    multi-agent learners: each agent's Dict observation flattened into one float64 Box
    (`gymnasium.spaces.flatten`, keys in the Dict space's order), then observations and actions
    padded to the larger agent's (`pad_observations_v0`: zeros after G1's numbers;
    `pad_action_space_v0`: G1 reads the first 19 of the 25 action numbers). The result is what
    `supersuit.pettingzoo_env_to_vec_env_v1` takes (one row per agent). Needs the `marl` extra."""
    try:
        import supersuit
    except ImportError as err:
        raise ImportError("supersuit_agents needs SuperSuit: pip install 'duet-envs[marl]'") from err

    flat = supersuit.observation_lambda_v0(
        penv, lambda obs, space: spaces.flatten(space, obs), lambda space: spaces.flatten_space(space))
    return supersuit.pad_action_space_v0(supersuit.pad_observations_v0(flat))


def supersuit_vector_env(task: str, num_envs: int = 1, *, num_cpus: int = 0, base_class: str = "gymnasium",
                         **env_kwargs):
    """`num_envs` copies of the task's ParallelEnv as one vector env of `2 * num_envs` agent rows
    (env 0's G1, env 0's Vega1, env 1's G1, ...), SuperSuit's way: `supersuit_agents`, then
    `pettingzoo_env_to_vec_env_v1` and `concat_vec_envs_v1(..., num_cpus, base_class)` ("gymnasium",
    or "stable_baselines3" for its VecEnv); `reset(seed=s)` seeds copy i with s + i.
    SuperSuit's semantics, not gymnasium's: an episode's last step resets the env in the same
    call (the last observation in each row's info as "terminal_observation"), infos are a list of
    dicts, one per row. With `num_cpus` > 0 the copies run in SuperSuit's worker processes, which
    trade a pipe round trip per step as `gymnasium.vector.AsyncVectorEnv` does (benchmarks/vector.py
    measures both; `DuetVectorEnv` over `parallel_to_gym` is the fast way across cores). Three
    quirks of SuperSuit 3.11's worker processes: `reset` returns the infos as it packs them for
    the pipe, [(row, info) for the non-empty ones] per process; and it seeds process p with s + p,
    whose copies then take s + p, s + p + 1, ..., so with more copies than processes two copies
    share a seed (4 copies on 2 processes: copies 1 and 2 both get s + 1; keep num_envs <= num_cpus,
    or num_cpus 0); and it starts them with the default method, fork on Linux before Python 3.14,
    so with rgb observations make it before anything renders in the process (a forked child
    inherits the EGL context and hangs)."""
    from duet_envs import parallel_env

    agents = supersuit_agents(parallel_env(task, **env_kwargs))  # (raises the install hint without SuperSuit)
    import supersuit

    markov = supersuit.pettingzoo_env_to_vec_env_v1(agents)
    return supersuit.concat_vec_envs_v1(markov, int(num_envs), num_cpus=int(num_cpus), base_class=base_class)

"""A share of DuetVectorEnv's sub-envs hosted in one process, and a worker process's main loop.

The parent hosts the first group itself; each worker process runs `_group_worker` (the spawn
target, so it must stay importable by its module path) over its own group.
"""

from __future__ import annotations

import gymnasium as gym
from gymnasium.vector.utils import batch_space, iterate, read_from_shared_memory

from duet_envs.vector.infos import merge_infos
from duet_envs.vector.ipc import _all_views, _copy_tree, _Link, _row_writer, _StepResults


class _EnvGroup:
    """Some of a vector env's sub-envs, hosted in one process (a worker, or the parent), with
    gymnasium's autoreset modes: next-step (the step after an episode ends resets that env
    instead of stepping it, returning the reset observation, reward 0 and no termination),
    same-step, or none (the caller resets ended envs with a reset mask).

    Observations go straight into numpy views of the shared memory, made once (gymnasium's
    `write_to_shared_memory` rebuilds them on every call), and the group merges its own infos
    (`merge_infos`), so the parent only concatenates the groups'.
    """

    def __init__(self, env_fns, first_index: int, space, shm, num_envs: int, results, action_space, action_shm,
                 autoreset_mode: gym.vector.AutoresetMode = gym.vector.AutoresetMode.NEXT_STEP):
        self.envs = [fn() for fn in env_fns]
        self.next_step = autoreset_mode == gym.vector.AutoresetMode.NEXT_STEP
        self.same_step = autoreset_mode == gym.vector.AutoresetMode.SAME_STEP
        self.first = first_index
        self.views = read_from_shared_memory(space, shm, n=num_envs)
        self.results = _StepResults(*results, num_envs)
        self.rows = slice(first_index, first_index + len(self.envs))
        self.layout = None
        # Per env, next-step autoreset: its episode ended at the last step, so this step resets it.
        self.ended = [False] * len(self.envs)
        # The batch of actions the parent writes into shared memory each step, and this group's
        # rows of it: made once where they are views (arrays; the shared memory stays put), else
        # (a Discrete row is a numpy scalar, a copy) read again at each step.
        self.action_batch_space = batch_space(action_space, num_envs)
        self.actions = read_from_shared_memory(action_space, action_shm, n=num_envs)
        rows = self._action_rows()
        self.action_rows = rows if all(_all_views(row) for row in rows) else None
        self._write = _row_writer(self.views)

    def _action_rows(self) -> list:
        return list(iterate(self.action_batch_space, self.actions))[self.rows]

    def reset(self, seeds, options, mask=None):
        """Reset the group's envs (those with `mask` True, if given: the others keep their
        observations, and their infos are left out as SyncVectorEnv leaves them out)."""
        infos = []
        for j, (env, seed) in enumerate(zip(self.envs, seeds)):
            if mask is not None and not mask[j]:
                infos.append(None)
                continue
            obs, info = env.reset(seed=seed, options=options)
            self._write(self.first + j, obs)
            self.ended[j] = False
            infos.append(info)
        return merge_infos(infos)

    def step(self, layout=None):
        """Step the group on its rows of the shared actions; rewards and terminations go to
        shared memory, and so do the infos when every env's matches the info layout (then None is
        returned; else the group's batched infos)."""
        if layout is not None:
            self.layout = layout
        results = self.results
        actions = self.action_rows if self.action_rows is not None else self._action_rows()
        infos = []
        for j, env in enumerate(self.envs):
            row = self.first + j
            if self.ended[j]:
                obs, info = env.reset()
                reward, terminated, truncated = 0.0, False, False
            else:
                # A copy of the row: an env may keep the array it is given.
                obs, reward, terminated, truncated, info = env.step(_copy_tree(actions[j]))
                if self.same_step and (terminated or truncated):
                    # As SyncVectorEnv: the episode's last observation and info under final_obs
                    # and final_info, the reset's observation and info in their place.
                    final = {"final_obs": obs, "final_info": info}
                    obs, info = env.reset()
                    info = {**final, **info}
            self._write(row, obs)
            results.rewards[row] = reward
            results.terminated[row] = terminated
            results.truncated[row] = truncated
            self.ended[j] = self.next_step and bool(terminated or truncated)
            infos.append(info)
        self.last_infos = infos
        if self.layout is not None and self.layout.write(results.info_buffer, self.first, infos):
            return None
        return merge_infos(infos)

    def call(self, name, args, kwargs):
        out = []
        for env in self.envs:
            # Wrappers (TimeLimit) no longer forward attributes in gymnasium 1.x.
            attr = env.get_wrapper_attr(name) if hasattr(env, "get_wrapper_attr") else getattr(env, name)
            out.append(attr(*args, **kwargs) if callable(attr) else attr)
        return out

    def set(self, name, values):
        for env, value in zip(self.envs, values):
            if hasattr(env, "set_wrapper_attr"):
                env.set_wrapper_attr(name, value)
            else:
                setattr(env, name, value)

    def close(self):
        for env in self.envs:
            env.close()



def _group_worker(conn, env_fns, first_index, num_envs, space, shm, results, action_space, action_shm,
                  to_worker, to_parent, spin_s, autoreset_mode) -> None:
    import traceback

    group = None
    link = _Link(conn, outgoing=to_parent, incoming=to_worker, spin_s=spin_s)
    try:
        group = _EnvGroup(env_fns.fn, first_index, space, shm, num_envs, results, action_space, action_shm,
                          autoreset_mode)
        link.send(("ok", None))
        while True:
            message = link.receive()
            if message is None:  # a step: the actions are in shared memory
                infos = group.step()
                link.send(None if infos is None else ("ok", infos))
                continue
            command, payload = message
            if command == "step":  # a step that brings the info layout
                infos = group.step(payload)
                link.send(None if infos is None else ("ok", infos))
            elif command == "reset":
                link.send(("ok", group.reset(*payload)))
            elif command == "call":
                link.send(("ok", group.call(*payload)))
            elif command == "set":
                link.send(("ok", group.set(*payload)))
            elif command == "close":
                break
    except (KeyboardInterrupt, EOFError):
        pass
    except Exception:  # noqa: BLE001 - sent to the parent, which raises it with the traceback
        link.send(("error", traceback.format_exc()))
    finally:
        if group is not None:
            group.close()
        conn.close()

"""Vectorising the PettingZoo view.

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
process steps a share of the sub-envs itself while worker processes step the rest: at our ~0.6 ms
state-only step it scales across cores where `AsyncVectorEnv`'s per-step round trip does not
(benchmarks/vector.py compares them). `duet_envs.make_vec` builds either.
"""

from __future__ import annotations

import itertools
import time
from multiprocessing.reduction import ForkingPickler

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector.utils import (
    CloudpickleWrapper,
    batch_space,
    create_shared_memory,
    iterate,
    read_from_shared_memory,
)


class ParallelToGym(gym.Env):
    """A Gymnasium env over a PettingZoo ParallelEnv: actions and observations keyed by agent.

    The reward is the team reward (both agents receive the same); the episode ends when any
    agent's does. `info` is the first agent's (all agents share it).
    """

    def __init__(self, penv):
        self.penv = penv
        agents = penv.possible_agents
        self.action_space = spaces.Dict({a: penv.action_space(a) for a in agents})
        self.observation_space = spaces.Dict({a: penv.observation_space(a) for a in agents})
        self.metadata = dict(penv.metadata)
        self.render_mode = penv.render_mode

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        obs, infos = self.penv.reset(seed=seed, options=options)
        return obs, infos[self.penv.possible_agents[0]]

    def step(self, action):
        agents = list(self.penv.agents)
        obs, rewards, terms, truncs, infos = self.penv.step({a: action[a] for a in agents})
        first = agents[0]
        return obs, float(rewards[first]), bool(any(terms.values())), bool(any(truncs.values())), infos[first]

    def hold_action(self) -> dict[str, np.ndarray]:
        """Per agent, the action holding its robot where it is (see DuetEnv.hold_action)."""
        full = self.penv.env.hold_action()
        return {a: full[self.penv.env.layout.agent_slices[a]].astype(np.float32) for a in self.penv.possible_agents}

    def render(self):
        return self.penv.render()

    def close(self):
        self.penv.close()


def parallel_to_gym(penv) -> ParallelToGym:
    return ParallelToGym(penv)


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
    measures both; `DuetVectorEnv` over `parallel_to_gym` is the fast way across cores). Two
    quirks of SuperSuit 3.11's worker processes: `reset` returns the infos as it packs them for
    the pipe, [(row, info) for the non-empty ones] per process; and it seeds process p with s + p,
    whose copies then take s + p, s + p + 1, ..., so with more copies than processes two copies
    share a seed (seen: 4 copies on 2 processes, copies 1 and 2 alike; keep num_envs <= num_cpus,
    or num_cpus 0); and it starts them with the default method, fork on Linux before Python 3.14,
    so with rgb observations make it before anything renders in the process (a forked child
    inherits the EGL context and hangs)."""
    from duet_envs import parallel_env

    agents = supersuit_agents(parallel_env(task, **env_kwargs))  # (raises the install hint without SuperSuit)
    import supersuit

    markov = supersuit.pettingzoo_env_to_vec_env_v1(agents)
    return supersuit.concat_vec_envs_v1(markov, int(num_envs), num_cpus=int(num_cpus), base_class=base_class)



# ---------------------------------------------------------------------------- DuetVectorEnv
class _EnvGroup:
    """Some of a vector env's sub-envs, hosted in one process (a worker, or the parent), with
    gymnasium's autoreset modes: next-step (the step after an episode ends resets that env
    instead of stepping it, returning the reset observation, reward 0 and no termination),
    same-step, or none (the caller resets ended envs with a reset mask).

    Observations go straight into numpy views of the shared memory, made once (gymnasium's
    `write_to_shared_memory` rebuilds them on every call, ~0.1 ms per env step here), and the
    group merges its own infos (`merge_infos`), so the parent only concatenates the groups'.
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


def _copy_tree(value):
    """A copy of a (nested) observation or action of arrays: what deepcopy gives, without its memo."""
    if type(value) is np.ndarray:
        return value.copy()
    if isinstance(value, dict):
        return {key: _copy_tree(sub) for key, sub in value.items()}
    if isinstance(value, tuple):
        return tuple(_copy_tree(sub) for sub in value)
    return value.copy() if hasattr(value, "copy") else value  # numpy arrays and scalars; else immutable


def _all_views(value) -> bool:
    """Whether every leaf of a (nested) value is a numpy array viewing another's memory."""
    if isinstance(value, dict):
        return all(_all_views(sub) for sub in value.values())
    if isinstance(value, tuple):
        return all(_all_views(sub) for sub in value)
    return isinstance(value, np.ndarray) and value.base is not None


def _transport_space(space: spaces.Space) -> spaces.Space:
    """The space actions travel in between processes: float Boxes as float64, so that whatever
    float precision the caller passes reaches every env unrounded (SyncVectorEnv hands envs the
    caller's own rows); other spaces as they are."""
    if isinstance(space, spaces.Dict):
        return spaces.Dict({key: _transport_space(sub) for key, sub in space.items()})
    if isinstance(space, spaces.Tuple):
        return spaces.Tuple([_transport_space(sub) for sub in space])
    if isinstance(space, spaces.Box) and np.issubdtype(space.dtype, np.floating):
        return spaces.Box(space.low.astype(np.float64), space.high.astype(np.float64), dtype=np.float64)
    return space


def _write_batch(views, value, num_envs: int, name: str = "actions") -> None:
    """views[...] = value for a (nested) batch, with the shapes checked first: numpy would
    broadcast one env's action to every env without a word."""
    if isinstance(views, dict):
        if not isinstance(value, dict) or set(value) != set(views):
            got = sorted(value) if isinstance(value, dict) else type(value).__name__
            raise ValueError(f"step: {name} must be a dict with keys {sorted(views)}, got {got}")
        for key, sub in views.items():
            _write_batch(sub, value[key], num_envs, f"{name}[{key!r}]")
    elif isinstance(views, tuple):
        if len(value) != len(views):
            raise ValueError(f"step: {name} must have {len(views)} parts, got {len(value)}")
        for k, (sub, item) in enumerate(zip(views, value)):
            _write_batch(sub, item, num_envs, f"{name}[{k}]")
    else:
        array = np.asarray(value)
        if array.shape != views.shape:
            raise ValueError(f"step: {name} has shape {array.shape}, expected {views.shape} "
                             f"({num_envs} envs)")
        views[...] = array


def _row_writer(views):
    """A function (index, value) doing `_assign(views, index, value)`; for a flat dict of arrays
    (our observations) without walking the structure on every call."""
    if isinstance(views, dict) and all(isinstance(sub, np.ndarray) for sub in views.values()):
        items = list(views.items())

        def write(index: int, value) -> None:
            for key, view in items:
                view[index] = value[key]

        return write
    return lambda index, value: _assign(views, index, value)


def _assign(views, index: int, value) -> None:
    """views[index] = value through a (nested) observation of shared-memory arrays."""
    if isinstance(views, dict):
        for key, sub in views.items():
            _assign(sub, index, value[key])
    elif isinstance(views, tuple):
        for sub, item in zip(views, value):
            _assign(sub, index, item)
    else:
        views[index] = value


class _InfoBatcher(gym.vector.VectorEnv):
    """Only for `VectorEnv._add_info` (gymnasium's info batching, `_key` masks included) over a
    group of `num_envs` envs."""

    def __init__(self, num_envs: int):
        self.num_envs = num_envs


def merge_infos(infos: list[dict | None]) -> dict:
    """The envs' infos batched as a VectorEnv of len(infos) envs batches them (None: an env that
    gave none, as one left out of a masked reset)."""
    batcher, merged = _InfoBatcher(len(infos)), {}
    for i, info in enumerate(infos):
        if info is not None:
            merged = batcher._add_info(merged, info, i)
    return merged


def concatenate_infos(parts: list[dict], sizes: list[int]) -> dict:
    """Batched infos of consecutive groups of envs (sizes[k] envs in parts[k]) as one batch, the
    same arrays `VectorEnv._add_info` builds over all the envs: a key missing from a group is
    zeros there (None for object arrays) and False in its mask; the dtype and shape are those of
    the first group holding the key."""
    total = sum(sizes)
    keys = list(dict.fromkeys(key for part in parts for key in part))
    out = {}
    for key in keys:
        values = [part.get(key) for part in parts]
        first = next(v for v in values if v is not None)
        if isinstance(first, dict):
            out[key] = concatenate_infos([v if isinstance(v, dict) else {} for v in values], sizes)
            continue
        if first.dtype == object:
            array = np.full((total, *first.shape[1:]), None, dtype=object)
        else:
            array = np.zeros((total, *first.shape[1:]), dtype=first.dtype)
        start = 0
        for value, size in zip(values, sizes):
            if value is not None:
                array[start:start + size] = value
            start += size
        out[key] = array
    return out


class _StepResults:
    """Numpy views of the shared arrays a vector step's results go through: rewards,
    terminations and truncations (one per env), and a byte buffer for the infos (`_InfoLayout`)."""

    INFO_BYTES_PER_ENV = 4096

    def __init__(self, rewards, terminated, truncated, info_buffer, num_envs: int):
        self.rewards = np.frombuffer(rewards, dtype=np.float64, count=num_envs)
        self.terminated = np.frombuffer(terminated, dtype=np.bool_, count=num_envs)
        self.truncated = np.frombuffer(truncated, dtype=np.bool_, count=num_envs)
        self.info_buffer = np.frombuffer(info_buffer, dtype=np.uint8).reshape(num_envs, -1)

    @staticmethod
    def allocate(ctx, num_envs: int) -> tuple:
        return (ctx.RawArray("d", num_envs), ctx.RawArray("b", num_envs), ctx.RawArray("b", num_envs),
                ctx.RawArray("b", num_envs * _StepResults.INFO_BYTES_PER_ENV))


class _InfoLayout:
    """A fixed layout for infos that keep the same keys and value types from step to step (ours
    do: milestones, points, counters): each value is written into a per-env row of a shared byte
    buffer, and the batch is read back as the arrays and `_key` masks `VectorEnv._add_info`
    builds, sparing the pipe its pickled arrays. An info that does not fit the layout (a reset's,
    or new keys) goes through the pipe instead.

    `keys` is the key structure: (the dict's keys in order, {key: sub-structure for dict values});
    `leaves` are (key path, value type, dtype, shape, byte offset) in `_add_info`'s order. A row
    of the buffer is one numpy record (`record`): a write assigns its fields at once, a read of a
    batch is one copy and a view per field.
    """

    def __init__(self, keys, leaves, size: int):
        self.keys, self.leaves, self.size = keys, leaves, size
        self._row_records = {}
        self.record = np.dtype({"names": [f"f{i}" for i in range(len(leaves))],
                                "formats": [(dtype, shape) if shape else dtype for _, _, dtype, shape, _ in leaves],
                                "offsets": [offset for *_, offset in leaves], "itemsize": size})
        self._kinds = [(kind, dtype, shape) for _, kind, dtype, shape, _ in leaves]
        self._mask_count = self._count_keys(keys)
        # How `read` assembles a batch: per dict level, (key, mask key, record field, sub-plan).
        fields = {path: f"f{i}" for i, (path, *_) in enumerate(leaves)}

        def plan(level, path):
            names, nested = level
            return [(key, f"_{key}", fields.get((*path, key)),
                     plan(nested[key], (*path, key)) if key in nested else None) for key in names]

        self._plan = plan(keys, ())

    @staticmethod
    def _count_keys(keys) -> int:
        names, nested = keys
        return len(names) + sum(_InfoLayout._count_keys(sub) for sub in nested.values())

    def __getstate__(self):  # the per-row records are rebuilt in each process
        return {"keys": self.keys, "leaves": self.leaves, "size": self.size}

    def __setstate__(self, state):
        self.__init__(state["keys"], state["leaves"], state["size"])

    @classmethod
    def of(cls, info: dict, capacity: int) -> _InfoLayout | None:
        """The layout of `info`, or None where a value has no fixed size (objects, strings)."""
        leaves, offset = [], 0

        def build(d, path):
            nonlocal offset
            nested = {}
            for key, value in d.items():
                if key == "final_obs":
                    return None
                if isinstance(value, dict):
                    sub = build(value, (*path, key))
                    if sub is None:
                        return None
                    nested[key] = sub
                    continue
                # VectorEnv._add_info's rule: Python and numpy scalars batch to their type's dtype,
                # arrays to theirs; anything else to an object array, which has no fixed size.
                if type(value) in (int, float, bool) or isinstance(value, np.number):
                    dtype, shape = np.dtype(type(value)), ()
                elif isinstance(value, np.ndarray) and value.dtype != object:
                    dtype, shape = value.dtype, value.shape
                else:
                    return None
                offset = -(-offset // dtype.alignment) * dtype.alignment
                nbytes = dtype.itemsize * int(np.prod(shape, dtype=np.int64))
                leaves.append(((*path, key), type(value), dtype, shape, offset))
                offset += nbytes
            return (tuple(d), nested)

        keys = build(info, ())
        # Rows a multiple of 8 bytes: every field of every row then stays aligned.
        offset = -(-offset // 8) * 8
        if keys is None or offset > capacity:
            return None
        return cls(keys, leaves, offset)

    def values(self, info: dict) -> list | None:
        """The info's leaf values in layout order, or None if it does not fit the layout."""
        out = []
        if not self._collect(self.keys, info, out):
            return None
        for value, (kind, dtype, shape) in zip(out, self._kinds):
            if type(value) is not kind or (kind is np.ndarray and (value.dtype != dtype or value.shape != shape)):
                return None
        return out

    @staticmethod
    def _collect(keys, info: dict, out: list) -> bool:
        """Append the leaves of `info` (keys in the layout's order) to `out`; False if its keys differ."""
        names, nested = keys
        if tuple(info) != names:
            return False
        if not nested:
            out.extend(info.values())
            return True
        for key, value in info.items():
            if key in nested:
                if not (isinstance(value, dict) and _InfoLayout._collect(nested[key], value, out)):
                    return False
            else:
                out.append(value)
        return True

    def write(self, buffer: np.ndarray, first_row: int, infos: list[dict]) -> bool:
        """Write the infos into rows first_row, ...; False (nothing written) if one does not fit."""
        rows = [self.values(info) for info in infos]
        if any(values is None for values in rows):
            return False
        if self.leaves:  # (no leaves: nothing to write)
            for j, values in enumerate(rows):
                row = first_row + j
                record = self._row_records.get(row)
                if record is None:
                    record = self._row_records[row] = buffer[row, :self.size].view(self.record)
                record[0] = tuple(values)
        return True

    def read(self, buffer: np.ndarray, rows: slice) -> dict:
        """The batched infos of `rows`, with all-True masks (every env had every key). Each value
        is a field of one fresh record array (strided, aligned), each mask a row of one fresh
        boolean block: the values `VectorEnv._add_info` gives, at one copy for the whole batch."""
        block = buffer[rows, :self.size]
        # (No leaves, as in {} or {"a": {}}: no record to view, only the masks.)
        records = block.copy().view(self.record)[:, 0] if self.leaves else None
        masks = iter(np.ones((self._mask_count, block.shape[0]), dtype=np.bool_))

        def assemble(plan):
            out = {}
            for key, mask_key, field, sub in plan:
                out[key] = records[field] if sub is None else assemble(sub)
                out[mask_key] = next(masks)
            return out

        return assemble(self._plan)


class _Signal:
    """One direction of a parent-worker link: its sender posts, its receiver waits for the post.

    A post bumps a shared counter, saying whether a message waits in the pipe (a step's actions
    and results travel in shared memory, so most posts carry none). The receiver spins on the
    counter for `spin_s`: on this 2-core VM a round trip through a pipe between two blocked
    processes takes 80-90 us (each wake-up halts and restarts a virtual CPU: the guest's halt
    polling is off), 95-125 us beyond the work when both sides work 0.5 ms, against 4-6 us for a
    reply seen while spinning. Only then does it mark itself asleep and block on the pipe, and a
    post that finds it asleep sends an empty wake-up message. The lock makes "bump, then look for
    a sleeper" and "mark asleep, then look at the counter" exclusive, so no post can slip between
    a receiver's last look and its sleep.
    """

    def __init__(self, ctx):
        self.count = ctx.RawValue("q", 0)
        self.with_message = ctx.RawValue("b", 0)
        self.asleep = ctx.RawValue("b", 0)
        self.lock = ctx.Lock()


class _Link:
    """One end of a parent-worker pipe with its two signals: `send` posts on `outgoing`,
    `wait`/`receive` take what `incoming` announces. Messages are pickled by hand so that an empty
    byte string can be the wake-up."""

    _WAKE = b""

    def __init__(self, conn, outgoing: _Signal, incoming: _Signal, spin_s: float):
        self.conn, self.outgoing, self.incoming, self.spin_s = conn, outgoing, incoming, spin_s
        self.seen = 0  # posts on `incoming` taken so far
        self._stashed = []  # messages read while waiting for their post

    def send(self, message=None) -> None:
        """Post; with a message, it goes into the pipe first (the receiver reads it once it sees the post)."""
        out = self.outgoing
        if message is not None:
            self.conn.send_bytes(ForkingPickler.dumps(message))
        out.with_message.value = message is not None
        with out.lock:
            out.count.value += 1
            sleeping = out.asleep.value
        if sleeping:
            self.conn.send_bytes(self._WAKE)

    def wait(self, alive=None, poll_s: float = 0.25) -> None:
        """Return once the next post on `incoming` has come. `alive`, if given, is asked every
        `poll_s` while blocked; False raises ConnectionError (the other side died without a word)."""
        signal = self.incoming
        if signal.count.value == self.seen and self.spin_s > 0:
            deadline = time.perf_counter() + self.spin_s
            while signal.count.value == self.seen and time.perf_counter() < deadline:
                pass
        while True:
            with signal.lock:
                if signal.count.value != self.seen:
                    signal.asleep.value = 0
                    break
                signal.asleep.value = 1
            if not self.conn.poll(poll_s):
                if alive is not None and not alive():
                    raise ConnectionError("the other end died")
                continue
            data = self.conn.recv_bytes()  # EOFError when the other end is gone
            if data != self._WAKE:
                self._stashed.append(data)
        self.seen += 1

    def receive(self, alive=None):
        """Wait for the next post (`alive` as in `wait`); its message, or None if it carries none."""
        self.wait(alive)
        return self._message() if self.incoming.with_message.value else None

    def _message(self):
        while not self._stashed:
            data = self.conn.recv_bytes()
            if data != self._WAKE:
                self._stashed.append(data)
        return ForkingPickler.loads(self._stashed.pop(0))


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


class DuetVectorEnv(gym.vector.VectorEnv):
    """A `gymnasium.vector.VectorEnv` that keeps both cores busy at about 1 ms per env step.

    `gymnasium.vector.AsyncVectorEnv` runs every sub-env in a worker process while the parent
    waits: per step, each worker and then the parent are woken from a pipe, the infos travel
    pickled, the worker rebuilds its shared-memory views and the parent merges the infos. With a
    zero-cost env of our spaces and infos that is about 0.29 ms per vector step on this machine
    (this class: 0.02 ms at 1 env, 0.04 at 2), against a 0.55 ms state-only env step. Here the
    parent hosts the first group of sub-envs itself and steps them while the workers step theirs.
    Actions, observations, rewards, terminations and (while their keys and value types stay
    fixed, `_InfoLayout`) infos travel through shared memory, and a step is signalled by a shared
    counter each side spins on (`_Signal`): the pipe carries only what has no fixed layout
    (resets' and odd infos, `call`, errors) and wake-ups for a process that has stopped spinning.
    Actions reach every sub-env as float64 where the space is a float Box (exactly the caller's
    numbers, whatever their precision). The semantics are `SyncVectorEnv`'s: next-step autoreset
    (or same-step, or none), `reset(seed=int)` seeds env i with seed + i,
    `options["reset_mask"]` resets some envs only, infos merged with the `_key` masks; the same
    seeds and actions give the same arrays bit for bit (tests compare it with `SyncVectorEnv`).

    Args:
        env_fns: callables making each sub-env (picklable: workers are spawned).
        num_workers: processes besides the parent (default: one per core beyond the first, at
            most one per remaining env). Sub-envs are split into contiguous groups, the parent
            hosting the first.
        context: multiprocessing start method; "spawn" by default (a child forked from a process
            that has rendered inherits its EGL context and hangs).
        copy: return copies of the observations (else views into shared memory, overwritten by
            the next step).
        spin_s: seconds a waiting process busy-waits before blocking in the pipe (workers between
            steps, the parent for their results). Waking a blocked process costs 40-60 us on this
            2-core VM, and spinning costs the env on the other core nothing measurable; 0 disables
            spinning (use that with more processes than cores).
        autoreset_mode: gymnasium's `AutoresetMode` (or its name): NEXT_STEP (the default: the
            step after an episode ends resets that env), SAME_STEP (the ending step resets it and
            returns the episode's last observation and info as infos["final_obs"] and
            infos["final_info"]) or DISABLED (the caller resets ended envs with
            `reset(options={"reset_mask": mask})`; stepping one it has not reset is a ValueError).
    """

    def __init__(self, env_fns, *, num_workers: int | None = None, context: str = "spawn", copy: bool = True,
                 spin_s: float = 0.002, autoreset_mode: str | gym.vector.AutoresetMode = "NextStep"):
        import multiprocessing as mp
        import os

        env_fns = list(env_fns)
        if not env_fns:
            raise ValueError("DuetVectorEnv needs at least one env function")
        modes = gym.vector.AutoresetMode
        try:
            mode = autoreset_mode if isinstance(autoreset_mode, modes) else modes(autoreset_mode)
        except ValueError:
            mode = None
        if mode is None:
            raise ValueError(f"DuetVectorEnv: autoreset_mode must be one of {[m.value for m in modes]}, "
                             f"got {autoreset_mode!r}")
        self.autoreset_mode = mode
        self._disabled = mode == modes.DISABLED
        self.num_envs = len(env_fns)
        # Autoreset Disabled: envs whose episode ended and that the caller has not reset yet.
        self._awaiting_reset = np.zeros(self.num_envs, dtype=bool)
        if num_workers is None:
            num_workers = max(0, (os.cpu_count() or 1) - 1)
        num_workers = max(0, min(num_workers, self.num_envs - 1))
        bounds = np.linspace(0, self.num_envs, num_workers + 2).round().astype(int)
        groups = [(int(a), int(b)) for a, b in itertools.pairwise(bounds)]
        self.copy = copy
        self.closed = False

        ctx = mp.get_context(context)
        # The parent's group is built first: its spaces define the batch.
        self._shm = None
        self._local = None
        self._conns = []
        self._processes = []
        self._groups = groups
        self._sizes = [b - a for a, b in groups]
        # The info layout, once known (from the first step's infos); sent to the workers with the next step.
        self._info_layout, self._layout_to_send, self._layout_tried = None, None, False
        self._spin_s = float(spin_s)
        try:
            local_env = env_fns[0]()
            self.single_observation_space = local_env.observation_space
            self.single_action_space = local_env.action_space
            self.metadata = dict(getattr(local_env, "metadata", {}))
            self.metadata["autoreset_mode"] = mode
            self.render_mode = getattr(local_env, "render_mode", None)
            self.observation_space = batch_space(self.single_observation_space, self.num_envs)
            self.action_space = batch_space(self.single_action_space, self.num_envs)
            self._shm = create_shared_memory(self.single_observation_space, n=self.num_envs, ctx=ctx)
            self._observations = read_from_shared_memory(self.single_observation_space, self._shm, n=self.num_envs)
            transport = _transport_space(self.single_action_space)
            action_shm = create_shared_memory(transport, n=self.num_envs, ctx=ctx)
            self._actions = read_from_shared_memory(transport, action_shm, n=self.num_envs)
            shared_results = _StepResults.allocate(ctx, self.num_envs)
            for slot, (a, b) in enumerate(groups[1:]):
                parent_conn, child_conn = ctx.Pipe()
                to_worker, to_parent = _Signal(ctx), _Signal(ctx)
                process = ctx.Process(target=_group_worker, daemon=True,
                                      args=(child_conn, CloudpickleWrapper(env_fns[a:b]), a, self.num_envs,
                                            self.single_observation_space, self._shm, shared_results,
                                            transport, action_shm, to_worker, to_parent, self._spin_s,
                                            mode))
                process.start()
                child_conn.close()
                self._conns.append(_Link(parent_conn, outgoing=to_worker, incoming=to_parent, spin_s=self._spin_s))
                self._processes.append(process)
            a, b = groups[0]
            self._local = _EnvGroup([lambda: local_env] + env_fns[a + 1:b], a, self.single_observation_space,
                                    self._shm, self.num_envs, shared_results, transport, action_shm, mode)
            self._results = self._local.results
            for slot in range(len(self._conns)):
                self._receive(slot)
        except BaseException:
            self.close()
            raise

    # -- plumbing
    def _died(self, slot: int) -> RuntimeError:
        process = self._processes[slot]
        process.join(1)
        return RuntimeError(f"DuetVectorEnv worker {slot} died (exit code {process.exitcode}; see its stderr)")

    def _send(self, slot: int, message=None) -> None:
        """Tell worker `slot` to act: a step on the shared actions (no message), or a command."""
        try:
            self._conns[slot].send(message)
        except (BrokenPipeError, ConnectionResetError):
            raise self._died(slot) from None

    def _receive(self, slot: int):
        """Worker `slot`'s reply: its payload, or None (a step whose results are all in shared memory)."""
        # A worker that dies without replying (killed, crashed, or failed to start) may not close
        # the pipe: with spawn the parent can still hold a copy of its end. So the wait asks.
        try:
            reply = self._conns[slot].receive(self._processes[slot].is_alive)
        except (ConnectionError, EOFError):
            raise self._died(slot) from None
        if reply is None:
            return None
        status, payload = reply
        if status == "error":
            raise RuntimeError(f"a DuetVectorEnv worker failed:\n{payload}")
        return payload

    def _split(self, values):
        return [values[a:b] for a, b in self._groups]

    def _gather(self, local):
        """[local(), then each worker's reply] for a command just sent to every worker. An error,
        here or in a worker, is raised only once every worker has replied: a reply left unread
        would be taken for the next command's."""
        error, results = None, []
        try:
            results.append(local())
        except Exception as err:  # noqa: BLE001 - raised below, after the workers' replies
            error = err
            results.append(None)
        for slot in range(len(self._conns)):
            try:
                results.append(self._receive(slot))
            except RuntimeError as err:
                error = error or err
                results.append(None)
        if error is not None:
            raise error
        return results

    # -- the VectorEnv API
    def reset(self, *, seed=None, options=None):
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"reset: {len(seeds)} seeds for {self.num_envs} envs")
        mask = None
        if options is not None and "reset_mask" in options:
            # As SyncVectorEnv checks it; the other options reach the envs (the caller's dict
            # is left as it was).
            mask = options["reset_mask"]
            options = {key: value for key, value in options.items() if key != "reset_mask"}
            if not isinstance(mask, np.ndarray):
                raise TypeError(f"`options['reset_mask']` must be a numpy array, got {type(mask)}")
            if mask.shape != (self.num_envs,):
                raise ValueError(f"`options['reset_mask']` must have shape `({self.num_envs},)`, got {mask.shape}")
            if mask.dtype != np.bool_:
                raise TypeError(f"`options['reset_mask']` must have `dtype=np.bool_`, got {mask.dtype}")
            if not mask.any():
                raise ValueError(f"`options['reset_mask']` must contain at least one True value, got {mask}")
        parts = self._split(seeds)
        masks = self._split(mask) if mask is not None else [None] * len(parts)
        for slot, (part, part_mask) in enumerate(zip(parts[1:], masks[1:])):
            self._send(slot, ("reset", (part, options, part_mask)))
        groups = self._gather(lambda: self._local.reset(parts[0], options, masks[0]))
        if mask is None:
            self._awaiting_reset[:] = False
        else:
            self._awaiting_reset[mask] = False
        infos = concatenate_infos(groups, self._sizes)
        obs = _copy_tree(self._observations) if self.copy else self._observations
        return obs, infos

    def step(self, actions):
        if self._disabled and self._awaiting_reset.any():
            raise ValueError(f"step: envs {np.flatnonzero(self._awaiting_reset).tolist()} ended and have not been "
                             f"reset (autoreset_mode Disabled): reset them with options={{'reset_mask': mask}}")
        _write_batch(self._actions, actions, self.num_envs)
        layout, self._layout_to_send = self._layout_to_send, None
        for slot in range(len(self._conns)):
            self._send(slot, None if layout is None else ("step", layout))
        group_infos = self._gather(lambda: self._local.step(layout))
        rewards = self._results.rewards.copy()
        terminated = self._results.terminated.copy()
        truncated = self._results.truncated.copy()
        if not self._layout_tried:
            self._layout_tried = True
            self._info_layout = _InfoLayout.of(self._local.last_infos[0], _StepResults.INFO_BYTES_PER_ENV)
            self._layout_to_send = self._info_layout
        buffer = self._results.info_buffer
        if all(part is None for part in group_infos):
            infos = self._info_layout.read(buffer, slice(0, self.num_envs))
        elif len(group_infos) == 1:
            infos = group_infos[0]
        else:
            bounds = self._groups
            infos = concatenate_infos([self._info_layout.read(buffer, slice(a, b)) if part is None else part
                                       for part, (a, b) in zip(group_infos, bounds)], self._sizes)
        if self._disabled:
            self._awaiting_reset |= terminated | truncated
        obs = _copy_tree(self._observations) if self.copy else self._observations
        return obs, rewards, terminated, truncated, infos

    def get_attr(self, name: str) -> tuple:
        """`name` of every sub-env, in order (called, if callable: as SyncVectorEnv's get_attr)."""
        return self.call(name)

    def set_attr(self, name: str, values) -> None:
        """Set `name` on every sub-env: `values` one per env (a list or tuple of num_envs), or
        one value for all."""
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"set_attr: {len(values)} values for {self.num_envs} envs")
        parts = self._split(list(values))
        for slot, part in enumerate(parts[1:]):
            self._send(slot, ("set", (name, part)))
        self._gather(lambda: self._local.set(name, parts[0]))

    def render(self) -> tuple:
        """Each sub-env's `render()`, in order (as SyncVectorEnv gives them)."""
        return self.call("render")

    def call(self, name: str, *args, **kwargs) -> tuple:
        """Call (or read) `name` on every sub-env, in order."""
        for slot in range(len(self._conns)):
            self._send(slot, ("call", (name, args, kwargs)))
        return tuple(itertools.chain.from_iterable(self._gather(lambda: self._local.call(name, args, kwargs))))

    def close_extras(self, **kwargs) -> None:
        for slot in range(len(self._conns)):
            try:
                self._send(slot, ("close", None))
            except (RuntimeError, OSError):  # a dead worker: nothing to tell
                pass
        for process in self._processes:
            process.join(timeout=10)
            if process.is_alive():
                process.terminate()
        for link in self._conns:
            link.conn.close()
        if self._local is not None:
            self._local.close()
        self._conns, self._processes, self._local = [], [], None


class _DuetEnvFactory:
    """A picklable sub-env maker: DuetEnv(task, **kwargs), time-limited like `gym.make` would."""

    def __init__(self, task: str, max_episode_steps: int | None, kwargs: dict):
        self.task, self.max_episode_steps, self.kwargs = task, max_episode_steps, dict(kwargs)

    def __call__(self):
        from duet_envs.env import DuetEnv

        env = DuetEnv(task=self.task, **self.kwargs)
        if self.max_episode_steps is not None and self.max_episode_steps != env.max_episode_steps:
            env = gym.wrappers.TimeLimit(env, self.max_episode_steps)
        return env


def make_vector_env(num_envs: int = 1, *, task: str, max_episode_steps: int | None = None,
                    num_workers: int | None = None, autoreset_mode: str | gym.vector.AutoresetMode = "NextStep",
                    **env_kwargs) -> DuetVectorEnv:
    """The registered ids' vector entry point: `gym.make_vec("Duet/BoardTilting-v0", num_envs=2)`
    builds a DuetVectorEnv of DuetEnv(task, **env_kwargs) (`autoreset_mode="SameStep"` among the
    keyword arguments for same-step autoreset: gymnasium hands a custom vector env everything
    there); `vectorization_mode="async"` or `"sync"` gives gymnasium's own vector envs instead."""
    from duet_envs.registration import canonical_task_name

    factory = _DuetEnvFactory(canonical_task_name(task), max_episode_steps, env_kwargs)
    return DuetVectorEnv([factory] * int(num_envs), num_workers=num_workers, autoreset_mode=autoreset_mode)

"""DuetVectorEnv, and `make_vector_env` (`duet_envs.make_vec`), which builds one.

`duet_envs.make_vec("Duet/BoardTilting-v0", num_envs=N, wrappers=[...])` builds a DuetVectorEnv;
`gym.make_vec` builds gymnasium's own vector envs (the ids register no vector entry point).
"""

from __future__ import annotations

import itertools

import gymnasium as gym
import numpy as np
from gymnasium.vector.utils import CloudpickleWrapper, batch_space, create_shared_memory, read_from_shared_memory

from duet_envs.vector.group import _EnvGroup, _group_worker
from duet_envs.vector.infos import concatenate_infos
from duet_envs.vector.ipc import _copy_tree, _InfoLayout, _Link, _Signal, _StepResults, _transport_space, _write_batch


SPIN_S = 0.002  # s a waiting process busy-waits, where the processes fit the CPUs
STARTUP_TIMEOUT_S = 300.0  # s: a worker's first reply (spawned, imported, envs built) on a loaded machine


class DuetVectorEnv(gym.vector.VectorEnv):
    """A `gymnasium.vector.VectorEnv` whose parent process steps a share of the sub-envs itself.

    `gymnasium.vector.AsyncVectorEnv` runs every sub-env in a worker process while the parent
    waits: per step, each worker and then the parent are woken from a pipe, the infos travel
    pickled, the worker rebuilds its shared-memory views and the parent merges the infos; with
    envs as fast as ours that overhead is a large part of a step. Here the parent hosts the
    first group of sub-envs itself and steps them while the workers step theirs.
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
            steps, the parent for their results), which spares it the cost of being woken from a
            blocking read; 0 disables spinning. Default: 0.002 s when the processes (parent and
            workers) fit the CPUs this process may use, else 0, since a spinning process would
            take a core from an env (or from a learner beside it).
        autoreset_mode: gymnasium's `AutoresetMode` (or its name): NEXT_STEP (the default: the
            step after an episode ends resets that env), SAME_STEP (the ending step resets it and
            returns the episode's last observation and info as infos["final_obs"] and
            infos["final_info"]) or DISABLED (the caller resets ended envs with
            `reset(options={"reset_mask": mask})`; stepping one it has not reset is a ValueError).
        timeout_s: seconds the parent waits for a worker's reply before taking it as hung (a
            stopped or deadlocked process): TimeoutError, and the vector env is closed. None
            waits as long as the worker lives. The default is far beyond any step or reset; a
            worker's start (imports, scene compilation) is allowed at least STARTUP_TIMEOUT_S.
    """

    def __init__(self, env_fns, *, num_workers: int | None = None, context: str = "spawn", copy: bool = True,
                 spin_s: float | None = None, autoreset_mode: str | gym.vector.AutoresetMode = "NextStep",
                 timeout_s: float | None = 600.0):
        import multiprocessing as mp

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
            num_workers = max(0, usable_cpus() - 1)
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
        if spin_s is None:
            spin_s = SPIN_S if num_workers + 1 <= usable_cpus() else 0.0
        self._spin_s = float(spin_s)
        if timeout_s is not None and not timeout_s > 0:
            raise ValueError(f"DuetVectorEnv: timeout_s must be positive or None, got {timeout_s!r}")
        self._timeout_s = timeout_s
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
                self._receive(slot, startup=True)
        except BaseException:
            self.close()
            raise

    # -- plumbing
    def _died(self, slot: int) -> RuntimeError:
        process = self._processes[slot]
        process.join(1)
        return RuntimeError(f"DuetVectorEnv worker {slot} died (exit code {process.exitcode}; see its stderr). Workers "
                            "are started with spawn, which re-imports the main script: a script that makes a vector "
                            "env needs its code under `if __name__ == \"__main__\":`")

    def _send(self, slot: int, message=None) -> None:
        """Tell worker `slot` to act: a step on the shared actions (no message), or a command."""
        try:
            self._conns[slot].send(message)
        except (BrokenPipeError, ConnectionResetError):
            raise self._died(slot) from None

    def _receive(self, slot: int, startup: bool = False):
        """Worker `slot`'s reply: its payload, or None (a step whose results are all in shared memory).
        startup: the worker's first reply, after it has imported and built its envs, which on a
        loaded machine takes far longer than a step: at least STARTUP_TIMEOUT_S is allowed."""
        # A worker that dies without replying (killed, crashed, or failed to start) may not close
        # the pipe: with spawn the parent can still hold a copy of its end. So the wait asks.
        timeout = self._timeout_s
        if startup and timeout is not None:
            timeout = max(timeout, STARTUP_TIMEOUT_S)
        try:
            reply = self._conns[slot].receive(self._processes[slot].is_alive, timeout_s=timeout)
        except (ConnectionError, EOFError):
            raise self._died(slot) from None
        except TimeoutError:
            self.close(terminate=True)
            raise TimeoutError(f"DuetVectorEnv worker {slot} sent no reply within {timeout:g} s (hung or "
                               "stopped); the vector env is closed") from None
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

    def close_extras(self, terminate: bool = False, **kwargs) -> None:
        """Ask each worker to close (terminate: do not ask, a hung worker cannot answer), then
        end any that is still alive: SIGTERM, and SIGKILL for one that is stopped."""
        if not terminate:
            for slot in range(len(self._conns)):
                try:
                    self._send(slot, ("close", None))
                except (RuntimeError, OSError):  # a dead worker: nothing to tell
                    pass
        for process in self._processes:
            process.join(timeout=0 if terminate else 10)
            if process.is_alive():
                process.terminate()
                process.join(timeout=2)
            if process.is_alive():
                process.kill()
                process.join(timeout=2)
        for link in self._conns:
            link.conn.close()
        if self._local is not None:
            self._local.close()
        self._conns, self._processes, self._local = [], [], None


class _DuetEnvFactory:
    """A picklable sub-env maker: DuetEnv(task, **kwargs) time-limited as `gym.make` would (its
    episode length the limit's), then `wrappers` applied in order."""

    def __init__(self, task: str, max_episode_steps: int | None, kwargs: dict, wrappers=()):
        self.task, self.max_episode_steps, self.kwargs = task, max_episode_steps, dict(kwargs)
        self.wrappers = tuple(wrappers or ())

    def __call__(self):
        from duet_envs.registration import ENV_IDS

        env = gym.make(ENV_IDS[self.task], max_episode_steps=self.max_episode_steps, disable_env_checker=True,
                       **self.kwargs)
        for wrapper in self.wrappers:
            env = wrapper(env)
        return env


def make_vector_env(task: str, num_envs: int = 1, *, wrappers=None, max_episode_steps: int | None = None,
                    num_workers: int | None = None, autoreset_mode: str | gym.vector.AutoresetMode = "NextStep",
                    timeout_s: float | None = 600.0, **env_kwargs) -> DuetVectorEnv:
    """A DuetVectorEnv of `num_envs` envs of `task` (a name or an id: "Duet/BoardTilting-v0"),
    each `gym.make(id, max_episode_steps=..., **env_kwargs)` with `wrappers` (callables taking
    and returning an env, as `gym.make_vec`'s) applied in order. Also `duet_envs.make_vec`.
    `gym.make_vec(id, ...)` gives gymnasium's own SyncVectorEnv / AsyncVectorEnv instead."""
    from duet_envs.registration import canonical_task_name

    factory = _DuetEnvFactory(canonical_task_name(task), max_episode_steps, env_kwargs, wrappers)
    return DuetVectorEnv([factory] * int(num_envs), num_workers=num_workers, autoreset_mode=autoreset_mode,
                         timeout_s=timeout_s)


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity, which containers and taskset limit), not
    the machine's count."""
    import os

    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # no sched_getaffinity (macOS, Windows)
        return os.cpu_count() or 1

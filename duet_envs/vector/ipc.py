"""What travels between DuetVectorEnv's parent and its worker processes, and how.

Actions and observations live in shared memory (`gymnasium.vector.utils.create_shared_memory`),
written and read through numpy views made once; `_transport_space` is the space actions travel in.
Rewards, terminations, truncations and a per-env byte buffer for infos are shared arrays too
(`_StepResults`); infos whose keys and value types stay fixed are written into that buffer as one
numpy record per env (`_InfoLayout`). A step is announced by a shared counter each side spins on
before blocking in the pipe (`_Signal`, `_Link`); the pipe carries only what has no fixed layout.
"""

from __future__ import annotations

import time
from multiprocessing.reduction import ForkingPickler

import numpy as np
from gymnasium import spaces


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
    counter for `spin_s`: a post seen while spinning is taken at once, whereas a process blocked
    on the pipe must first be woken, which takes far longer. Only then does it mark itself asleep
    and block on the pipe, and a post that finds it asleep sends an empty wake-up message. The
    lock makes "bump, then look for a sleeper" and "mark asleep, then look at the counter"
    exclusive, so no post can slip between a receiver's last look and its sleep.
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

    def wait(self, alive=None, poll_s: float = 0.25, timeout_s: float | None = None) -> None:
        """Return once the next post on `incoming` has come. `alive`, if given, is asked every
        `poll_s` while blocked; False raises ConnectionError (the other side died without a word).
        timeout_s: TimeoutError when no post has come within it (the other side is alive but hung
        or stopped); None waits as long as it lives."""
        signal = self.incoming
        start = time.perf_counter()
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
                if timeout_s is not None and time.perf_counter() - start > timeout_s:
                    raise TimeoutError(f"no reply within {timeout_s:g} s")
                continue
            data = self.conn.recv_bytes()  # EOFError when the other end is gone
            if data != self._WAKE:
                self._stashed.append(data)
        self.seen += 1

    def receive(self, alive=None, timeout_s: float | None = None):
        """Wait for the next post (`alive`, `timeout_s` as in `wait`); its message, or None if it
        carries none."""
        self.wait(alive, timeout_s=timeout_s)
        return self._message() if self.incoming.with_message.value else None

    def _message(self):
        while not self._stashed:
            data = self.conn.recv_bytes()
            if data != self._WAKE:
                self._stashed.append(data)
        return ForkingPickler.loads(self._stashed.pop(0))

"""Robustness: bad input, corrupt files, killed processes and full disks, tried as a fuzzer would.

    python benchmarks/robustness.py [--seed 0] [--trials 20] [--json OUT.json]

Each family tries many cases and counts those that held, a case holding when the suite either
does the right thing (a valid input works; an out-of-range target is clipped) or refuses with
one clear error, never a traceback of its own, a crash, a hang, or data that differs from what
was written:

| family | a case | held when |
|---|---|---|
| actions | a random bad action (shape, dtype, NaN/inf at random indices, huge values) | ValueError, or clipped with a finite observation |
| seeds | a seed of each odd kind | a valid one resets, an invalid one is a DuetError |
| kwargs | an odd constructor argument | a DuetError naming it |
| lifecycle | a step before reset, after the end, with unknown agents | ResetNeeded or ValueError |
| corrupt datasets | `--flip` random bytes flipped in a recorded dataset | DatasetError, or every array read back equal |
| corrupt checkpoints | `--flip` random bytes flipped in an ACT checkpoint | CheckpointError, or every tensor equal (needs torch) |
| killed recordings | `duet demos record` killed with SIGKILL at a random moment | readable, every kept episode equal to the uninterrupted run's, and `--resume` finishes it |
| full disk | a recording onto a 16 MB tmpfs (mounted where the machine allows it, else an injected ENOSPC) | exit 2, one line, the finished episodes readable |
| hung worker | a vector-env worker stopped with SIGSTOP | TimeoutError within the timeout |

Seeded (`--seed`): the same cases every run. Results go to benchmarks/RESULTS.md and the
README's reliability paragraph.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import duet_envs  # noqa: E402
from duet_envs.errors import DuetError  # noqa: E402

TASKS = ("BoardTilting", "TrashCollection", "BoxOrganization", "DollPassing")


class Family:
    """Counts of one family's cases; `check(name, fn)` runs a case, which returns True if it held."""

    def __init__(self, name: str):
        self.name, self.tried, self.held, self.broke = name, 0, 0, []

    def check(self, case: str, fn) -> None:
        self.tried += 1
        try:
            ok = bool(fn())
        except Exception as err:  # noqa: BLE001 (a case that raised what it should not)
            ok, case = False, f"{case}: {type(err).__name__}: {err}"[:200]
        self.held += ok
        if not ok:
            self.broke.append(case)


def duet_cli(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "duet_envs.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=REPO)


def one_clear_line(done: subprocess.CompletedProcess) -> bool:
    lines = done.stderr.strip().splitlines()
    return done.returncode == 2 and len(lines) >= 1 and lines[-1].startswith("duet: error:") and \
        "Traceback" not in done.stderr


# ---------------------------------------------------------------------------------- families
def actions(rng, trials: int) -> Family:
    fam = Family("actions")
    for task in TASKS:
        env = duet_envs.make(task)
        env.reset(seed=0)
        n = env.action_space.shape[0]
        for i in range(trials):
            kind = rng.integers(6)
            a = env.action_space.sample().astype(np.float64)
            if kind == 0:
                bad, valid = rng.normal(size=int(rng.integers(1, 2 * n))), False
                valid = bad.shape == (n,)
            elif kind == 1:
                # bool, complex, text and object arrays are not actions (even an object array of floats)
                bad, valid = a.astype([bool, complex, str, object][int(rng.integers(4))]), False
            elif kind == 2:
                bad = a.copy()
                bad[rng.choice(n, size=int(rng.integers(1, 4)), replace=False)] = rng.choice([np.nan, np.inf, -np.inf])
                valid = False
            elif kind == 3:
                bad, valid = a * 10.0 ** rng.integers(1, 12), True  # out of range: clipped
            elif kind == 4:
                bad, valid = a.reshape(1, -1), False
            else:
                bad, valid = list(a), True

            def case(bad=bad, valid=valid):
                try:
                    obs, *_ = env.step(bad)
                except ValueError:
                    return not valid
                except DuetError:
                    env.reset(seed=0)  # an episode that ended: start another
                    return True
                return valid and all(np.all(np.isfinite(v)) for v in obs.values())
            fam.check(f"{task} action kind {kind}", case)
        env.close()
    return fam


def seeds() -> Family:
    fam = Family("seeds")
    env = duet_envs.make("BoardTilting")
    for seed, valid in [(0, True), (np.int64(7), True), (2**40, True), (None, True), (True, False), (-1, False),
                        (1.5, False), ("3", False), ([1], False), (np.float64(2.0), False)]:
        def case(seed=seed, valid=valid):
            try:
                env.reset(seed=seed)
            except DuetError:
                return not valid
            return valid
        fam.check(f"seed {seed!r}", case)

    def same_seed_same_episode():
        a, _ = env.reset(seed=11)
        b, _ = env.reset(seed=11)
        return all(np.array_equal(a[k], b[k]) for k in a)
    fam.check("same seed, same observation", same_seed_same_episode)
    env.close()
    return fam


def kwargs() -> Family:
    fam = Family("kwargs")
    odd = [{"obs_mode": "depth"}, {"obs_mode": None}, {"control_mode": "torque"}, {"render_mode": "human"},
           {"image_size": 64.5, "obs_mode": "rgb"}, {"image_size": "64", "obs_mode": "rgb"},
           {"image_size": 10000, "obs_mode": "rgb"}, {"image_size": (2, 2, 2)}, {"image_size": (64, 4)},
           {"image_size": True}, {"terminate_on_success": "no"}, {"terminate_on_success": 1}]
    for kw in odd:
        def case(kw=kw):
            try:
                duet_envs.make("BoardTilting", **kw).close()
            except DuetError as err:
                return any(k in str(err) for k in kw)
            return False
        fam.check(f"kwargs {kw}", case)

    def unknown_task():
        try:
            duet_envs.make("Juggling")
        except DuetError as err:
            return "Juggling" in str(err)
        return False
    fam.check("unknown task", unknown_task)
    return fam


def lifecycle() -> Family:
    from gymnasium.error import ResetNeeded

    fam = Family("lifecycle")

    def raises(fn, kind):
        try:
            fn()
        except kind:
            return True
        return False

    env = duet_envs.make("BoardTilting")
    hold = np.zeros(env.action_space.shape)
    fam.check("gymnasium: step before reset", lambda: raises(lambda: env.step(hold), ResetNeeded))

    def after_the_end():
        env.reset(seed=0)
        env.max_episode_steps = 2
        env.step(env.validate_action(env.action_space.sample()))
        env.step(env.validate_action(env.action_space.sample()))
        return raises(lambda: env.step(hold), ResetNeeded)
    fam.check("gymnasium: step after truncation", after_the_end)
    penv = duet_envs.parallel_env("BoardTilting")
    fam.check("pettingzoo: step before reset", lambda: raises(lambda: penv.step({}), ResetNeeded))
    penv.reset(seed=0)
    parts = {a: penv.action_space(a).sample() for a in penv.agents}
    fam.check("pettingzoo: unknown agent", lambda: raises(lambda: penv.step({**parts, "h1": 0}), ValueError))
    fam.check("pettingzoo: missing agent", lambda: raises(lambda: penv.step({"g1": parts["g1"]}), ValueError))

    def all_done():
        penv.env.max_episode_steps = 1
        penv.step(parts)
        return penv.agents == [] and raises(lambda: penv.step({}), ResetNeeded)
    fam.check("pettingzoo: step after every agent is done", all_done)
    return fam


def _flip(path: Path, rng, n: int, start: int = 0) -> None:
    raw = bytearray(path.read_bytes())
    for i in rng.choice(np.arange(start, len(raw)), size=n, replace=False):
        raw[i] ^= int(rng.integers(1, 256))
    path.write_bytes(bytes(raw))


def _arrays(path: Path) -> dict[str, np.ndarray]:
    from duet_envs.datasets import DemoDataset

    out = {}
    with DemoDataset(path) as ds:
        for e in range(len(ds)):
            out.update({f"{e}/{k}": v for k, v in ds.episode(e).items()})
            if ds.has_images:
                for cam in ("g1_rgb", "vega1_rgb"):
                    out[f"{e}/{cam}"] = ds.images(e, cam, slice(None))
            out[f"{e}/states"] = ds.states(e) if hasattr(ds, "states") else None
    return out


def corrupt_datasets(rng, trials: int, flips: int, tmp: Path) -> Family:
    from duet_envs.datasets import DatasetError
    from duet_envs.datasets.record import record

    fam = Family("corrupt datasets")
    clean = tmp / "clean.hdf5"
    record("BoardTilting", 2, seed=3, out=clean, image_size=16, progress=False)
    reference = _arrays(clean)
    for i in range(trials):
        def case(i=i):
            bad = tmp / f"flipped_{i}.hdf5"
            shutil.copy(clean, bad)
            _flip(bad, rng, flips)
            try:
                got = _arrays(bad)
            except DatasetError:
                return True
            return got.keys() == reference.keys() and all(
                (a is None and b is None) or np.array_equal(a, b) for a, b in ((got[k], reference[k]) for k in got))
        fam.check(f"dataset with {flips} flipped bytes, trial {i}", case)
    return fam


def corrupt_checkpoints(rng, trials: int, flips: int, tmp: Path) -> Family | None:
    try:
        import torch
        from duet_policies.act.configuration import ACTConfig
        from duet_policies.act.modeling import CheckpointError, DualHeadACT, load_model, save_model
    except ImportError:
        return None
    fam = Family("corrupt checkpoints")
    torch.manual_seed(0)
    config = ACTConfig(task="BoardTilting", image_size=32, history=2, image_history=2, horizon=8, dim_model=32,
                       n_heads=2, dim_feedforward=64, n_encoder_layers=1, n_decoder_layers=1, n_vae_encoder_layers=1,
                       latent_dim=8, head_hidden=32, pretrained_backbone=False, joint_dim=41)
    model = DualHeadACT(config, pretrained=False)
    stats = {"robot": {"pose_mean": np.zeros(57, np.float32), "pose_std": np.ones(57, np.float32)}}
    clean = save_model(tmp / "clean.safetensors", model, stats, {"step": 1})
    reference = model.state_dict()
    header = 8 + int.from_bytes(clean.read_bytes()[:8], "little")
    for i in range(trials):
        def case(i=i):
            bad = tmp / f"flipped_{i}.safetensors"
            shutil.copy(clean, bad)
            _flip(bad, rng, flips, start=0 if i % 4 == 0 else header)  # every fourth trial hits the header too
            try:
                loaded, _, _ = load_model(bad)
            except CheckpointError:
                return True
            got = loaded.state_dict()
            return all(torch.equal(got[k], reference[k]) for k in reference)
        fam.check(f"checkpoint with {flips} flipped bytes, trial {i}", case)
    return fam


def killed_recordings(rng, trials: int, tmp: Path) -> Family:
    from duet_envs.datasets import DatasetError, DemoDataset

    fam = Family("killed recordings")
    args = ["demos", "record", "--task", "BoardTilting", "--episodes", "3", "--seed", "5", "--image-size", "0",
            "--quiet", "--keep-failures"]
    whole = tmp / "whole.hdf5"
    start = time.perf_counter()
    assert duet_cli(*args, "--out", whole).returncode == 0
    duration = time.perf_counter() - start
    reference = _arrays(whole)
    for i in range(trials):
        def case(i=i):
            out = tmp / f"killed_{i}.hdf5"
            proc = subprocess.Popen([sys.executable, "-m", "duet_envs.cli", *args, "--out", str(out)], cwd=REPO,
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            time.sleep(float(rng.uniform(0.3, 1.0)) * duration)
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            if out.exists():
                try:
                    got = _arrays(out)
                except DatasetError:
                    return False  # a kill must leave a readable file
                if any(not np.array_equal(v, reference[k]) for k, v in got.items() if v is not None):
                    return False
            if duet_cli(*args, "--out", out, "--resume").returncode != 0:  # continues it, or starts it afresh
                return False
            got = _arrays(out)
            with DemoDataset(out) as ds:
                complete = len(ds) == 3
            return complete and got.keys() == reference.keys() and all(
                v is None or np.array_equal(v, reference[k]) for k, v in got.items())
        fam.check(f"recording killed, trial {i}", case)
    return fam


def full_disk(tmp: Path) -> Family:
    fam = Family("full disk")
    mount = tmp / "small"
    mount.mkdir()
    mounted = os.geteuid() == 0 and subprocess.run(["mount", "-t", "tmpfs", "-o", "size=16m", "tmpfs", str(mount)],
                                                   capture_output=True).returncode == 0
    try:
        if mounted:
            def case():
                out = mount / "d.hdf5"
                done = duet_cli("demos", "record", "--task", "BoardTilting", "--episodes", "20", "--seed", "5",
                                "--image-size", "32", "--quiet", "--keep-failures", "--out", out)
                if not one_clear_line(done):
                    return False
                from duet_envs.datasets import DemoDataset

                with DemoDataset(out) as ds:
                    return len(ds) >= 1 and ds.meta.get("recording", {}).get("episodes_kept") == len(ds)
            fam.check("recording onto a 16 MB tmpfs", case)
        else:
            # No mount here: the writer's own check, fed a disk with no room.
            import duet_envs.datasets.writer as writer

            def case():
                real = writer.shutil.disk_usage
                writer.shutil.disk_usage = lambda p: type(real(p))(real(p).total, real(p).total, 1000)
                try:
                    from duet_envs.cli import main

                    return main(["demos", "record", "--task", "BoardTilting", "--episodes", "1", "--image-size",
                                 "0", "--quiet", "--out", str(tmp / "full.hdf5")]) == 2
                finally:
                    writer.shutil.disk_usage = real
            fam.check("recording with an injected full disk", case)
    finally:
        if mounted:
            subprocess.run(["umount", str(mount)], capture_output=True)
    fam.mounted = mounted
    return fam


def hung_worker() -> Family:
    import gymnasium as gym

    from duet_envs.vector import DuetVectorEnv

    fam = Family("hung worker")

    def case():
        venv = DuetVectorEnv([lambda: gym.make("Duet/BoardTilting-v0")] * 2, timeout_s=3)
        worker = venv._processes[0]
        try:
            venv.reset(seed=0)
            os.kill(worker.pid, signal.SIGSTOP)
            start = time.perf_counter()
            try:
                venv.step(np.zeros(venv.action_space.shape, np.float32))
            except TimeoutError:
                return time.perf_counter() - start < 15
            return False
        finally:
            if worker.is_alive():
                os.kill(worker.pid, signal.SIGKILL)
            venv.close()
    fam.check("SIGSTOP on a worker", case)
    return fam


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--trials", type=int, default=20, help="cases per randomised family (per task for actions)")
    p.add_argument("--flip", type=int, default=50, help="bytes flipped per corrupt file")
    p.add_argument("--kills", type=int, default=8, help="recordings killed")
    p.add_argument("--json", default=None, help="also write the table as JSON here")
    args = p.parse_args(argv)
    try:
        # torchvision loads triton, whose LLVM clashes with the one Mesa's llvmpipe loaded for
        # EGL rendering: imported after a render, it crashes the process. So before any render.
        import duet_policies.act.modeling  # noqa: F401
    except ImportError:
        pass
    rng = np.random.default_rng(args.seed)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp_dir:
        tmp = Path(tmp_dir)
        families = [actions(rng, args.trials), seeds(), kwargs(), lifecycle()]
        (tmp / "d").mkdir(), (tmp / "c").mkdir(), (tmp / "k").mkdir(), (tmp / "f").mkdir()
        families.append(corrupt_datasets(rng, args.trials, args.flip, tmp / "d"))
        checkpoints = corrupt_checkpoints(rng, args.trials, 4 * args.flip, tmp / "c")
        if checkpoints is not None:
            families.append(checkpoints)
        families.append(killed_recordings(rng, args.kills, tmp / "k"))
        families.append(full_disk(tmp / "f"))
        families.append(hung_worker())
    print("| family | cases | held |\n|---|---|---|")
    for fam in families:
        print(f"| {fam.name} | {fam.tried} | {fam.held} |")
    total, held = sum(f.tried for f in families), sum(f.held for f in families)
    print(f"| all | {total} | {held} |")
    print(f"({time.perf_counter() - start:.0f} s; full disk on a real tmpfs: "
          f"{'yes' if getattr(families[-2], 'mounted', False) else 'no, injected'})")
    for fam in families:
        for case in fam.broke:
            print(f"BROKE {fam.name}: {case}")
    if args.json:
        from duet_envs.io import write_json_atomic

        write_json_atomic(args.json, {"seed": args.seed, "families": [
            {"name": f.name, "tried": f.tried, "held": f.held, "broke": f.broke} for f in families]})
    return 0 if held == total else 1


if __name__ == "__main__":
    sys.exit(main())

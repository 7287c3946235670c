"""The RL baselines' floor: a trained policy's mean dense return against `random`'s and `zero`'s.

    python benchmarks/rl/evaluate.py sb3:runs/rl/ppo_trash/best [rllib:runs/rl/mappo_trash ...]
        [--episodes 50] [--seed 100000] [--out runs/rl/evaluation.json]

Every policy of a task (the trained ones named, and the built-in `random`, uniform over the
normalised action space, and `zero`, holding still) plays the same `--episodes` seeds from
`--seed` (the held-out test range) in the env the run trained in (its `run.json`'s env kwargs:
state observations, dense reward, its control mode), deterministic actions for the trained ones.
Prints per policy the mean dense return with its 95 % interval, the ratio to random's, the
success rate and each milestone's rate, and writes it all (per episode too) to `--out`.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))  # benchmarks.rl

from benchmarks.rl.common import dense_returns  # noqa: E402
from duet_envs.constants import TEST_SEED  # noqa: E402
from duet_envs.io import write_json_atomic  # noqa: E402
from duet_envs.policy import resolve_policy  # noqa: E402
from duet_envs.provenance import provenance  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", help="sb3:RUN or rllib:RUN")
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--seed", type=int, default=TEST_SEED)
    p.add_argument("--out", type=Path, default=None, help="JSON of every score (default: beside the first run)")
    args = p.parse_args(argv)
    if args.episodes < 2:
        p.error("--episodes must be at least 2 (an interval needs two)")
    results = {"seed": args.seed, "episodes": args.episodes, "provenance": provenance(), "tasks": {}}
    for spec in args.runs:
        if ":" not in spec:
            p.error(f"{spec!r}: name a run as sb3:RUN or rllib:RUN")
        meta = json.loads((Path(spec.split(":", 1)[1]) / "run.json").read_text())
        task, kwargs = meta["task"], meta["env_kwargs"]
        entry = results["tasks"].setdefault(task, {"env_kwargs": kwargs, "policies": {}})
        if entry["env_kwargs"] != kwargs:
            p.error(f"{spec}: trained with {kwargs}, another run of {task} with {entry['env_kwargs']}")
        entry["policies"][spec] = dict(dense_returns(task, resolve_policy(spec, task), kwargs, args.episodes, args.seed),
                                       env_steps=meta["env_steps"], wall_s=meta["wall_s"])
    for task, entry in results["tasks"].items():
        for name in ("random", "zero"):
            entry["policies"][name] = dense_returns(task, resolve_policy(name, task), entry["env_kwargs"],
                                                    args.episodes, args.seed)
        base = entry["policies"]["random"]["mean_return"]
        print(f"\n{task} ({entry['env_kwargs']['control_mode']}, {args.episodes} episodes from seed {args.seed})")
        print("| policy | mean dense return (95 % CI) | x random | success | milestone rates |")
        print("|---|---|---|---|---|")
        for name, r in entry["policies"].items():
            r["ratio_to_random"] = r["mean_return"] / base if base > 0 else float("inf")
            rates = ", ".join(f"{m} {v:.0%}" for m, v in r["milestone_rates"].items())
            print(f"| {name} | {r['mean_return']:.1f} ({r['return_ci95'][0]:.1f}-{r['return_ci95'][1]:.1f}) | "
                  f"{r['ratio_to_random']:.2f} | {r['success_rate']:.0%} | {rates} |")
    out = args.out or Path(args.runs[0].split(":", 1)[1]) / "evaluation.json"
    write_json_atomic(out, results)
    print(f"\nwrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Does every task need both robots? Both experts, each expert alone, and the strongest
single-robot strategy per robot, on every registered task and variant.

    python benchmarks/collaboration.py --episodes 50 --workers 2 --out benchmarks/collaboration

Rows per task (the same seeds S .. S + N - 1 for every row):
- `both experts`: the scripted experts (`expert`);
- `G1 expert alone` / `Vega1 expert alone`: that robot's part of the expert, the other robot
  holding its reset posture (`g1=expert,vega1=zero` and the reverse);
- `G1 strongest solo` / `Vega1 strongest solo`: `duet_policies.solo:g1` / `:vega1`, the strongest
  single-robot strategy written for the task (where it is the expert alone, the row says so and is
  not run twice).
Floors: both experts at least 90 % success; every solo row at most 5 % success. The table (success
with its 95 % Wilson interval, mean points, physics-unstable episodes) is printed as markdown and
written with the raw results to `--out` (collaboration.md, collaboration.json).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROWS = (
    ("both experts", "expert"),
    ("G1 expert alone", "g1=expert,vega1=zero"),
    ("Vega1 expert alone", "g1=zero,vega1=expert"),
    ("G1 strongest solo", "duet_policies.solo:g1"),
    ("Vega1 strongest solo", "duet_policies.solo:vega1"),
)
BOTH_FLOOR, SOLO_CEILING = 0.90, 0.05


def _same_as_expert_alone(task: str, robot: str) -> bool:
    from duet_policies.solo import ExpertAlone, strategy

    return isinstance(strategy(task, robot), ExpertAlone)


def run(tasks, episodes: int, seed: int, workers: int) -> dict:
    from duet_envs.evaluation.evaluator import evaluate_task

    table: dict[str, dict[str, dict]] = {}
    for task in tasks:
        table[task] = {}
        for label, policy in ROWS:
            robot = "g1" if label.startswith("G1 strongest") else "vega1" if label.startswith("Vega1 strongest") else None
            if robot and _same_as_expert_alone(task, robot):
                alone = "G1 expert alone" if robot == "g1" else "Vega1 expert alone"
                table[task][label] = dict(table[task][alone], same_as=alone)
                continue
            result = evaluate_task(task, policy, episodes, seed, workers=workers, progress=False)
            table[task][label] = {k: result[k] for k in ("episodes", "seed", "success_rate", "success_rate_ci95",
                                                         "points_mean", "physics_unstable_episodes")}
            print(f"{task:22s} {label:22s} {result['success_rate']:.0%}", file=sys.stderr, flush=True)
    return table


def markdown(table: dict) -> str:
    lines = ["| task | " + " | ".join(label for label, _ in ROWS) + " |", "|---|" + "---|" * len(ROWS)]
    for task, rows in table.items():
        cells = []
        for label, _ in ROWS:
            r = rows[label]
            low, high = r["success_rate_ci95"]
            cell = f"{r['success_rate']:.0%} ({low:.0%}-{high:.0%}), {r['points_mean']:.2f} pts"
            if r["physics_unstable_episodes"]:
                cell += f", {r['physics_unstable_episodes']} unstable"
            if "same_as" in r:
                cell = f"= {r['same_as']}"
            cells.append(cell)
        lines.append(f"| {task} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def check(table: dict) -> list[str]:
    """The floors the table misses, one line each."""
    misses = []
    for task, rows in table.items():
        if rows["both experts"]["success_rate"] < BOTH_FLOOR:
            misses.append(f"{task}: both experts {rows['both experts']['success_rate']:.0%} < {BOTH_FLOOR:.0%}")
        for label, _ in ROWS[1:]:
            if rows[label]["success_rate"] > SOLO_CEILING:
                misses.append(f"{task}: {label} {rows[label]['success_rate']:.0%} > {SOLO_CEILING:.0%}")
    return misses


def main(argv=None) -> int:
    from duet_envs.registration import TASKS

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", nargs="+", default=list(TASKS), help="tasks (default: every registered task)")
    p.add_argument("--episodes", type=int, default=50, help="episodes per row")
    p.add_argument("--seed", type=int, default=0, help="episode i uses seed + i")
    p.add_argument("--workers", type=int, default=1, help="parallel processes per row")
    p.add_argument("--out", default=None, help="directory for collaboration.md and collaboration.json")
    args = p.parse_args(argv)
    table = run(args.task, args.episodes, args.seed, args.workers)
    text = markdown(table)
    misses = check(table)
    print(text)
    print("\n".join(["", "floors missed:"] + misses) if misses else "\nevery floor met")
    if args.out:
        from duet_envs.io import write_json_atomic, write_text_atomic

        out = Path(args.out)
        write_text_atomic(out / "collaboration.md", text + "\n")
        write_json_atomic(out / "collaboration.json", {"episodes": args.episodes, "seed": args.seed, "table": table})
    return 1 if misses else 0


if __name__ == "__main__":
    sys.exit(main())

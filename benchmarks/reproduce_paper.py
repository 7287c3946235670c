"""The paper's central experiment, rerun in simulation: DUET against robot-only baselines.

    python benchmarks/reproduce_paper.py --task BoardTilting [--task ...] --root runs/paper
        [--config cpu|state|RECIPE.json] [--steps N] [--train-seeds 0,1,2] [--val-every N]
        [--time-limit MIN] [--episodes 50] [--workers 2] [--no-matched-total] [--no-ood]
        [--vary-tempo F] [--perturb-base F]

The state-track recipes that learned each task, with the recording options their robot
demonstrations need, are in benchmarks/recipes/README.md.

Per task, the paper's three recipes ("DUET Performance", the evaluation table), and the
robot-only ones again at DUET's total training steps:

| recipe | data | training |
|---|---|---|
| DUET | 60 human demos, 30 robot demos | stage 1 (`--stage pretrain`) on the human demos, stage 2 (`--stage finetune --init`) on the robot demos |
| Robot-only (50) | 50 robot demos | stage 2 from scratch (`--stage robot-only`), as many steps as DUET's stage 2 |
| Robot-only (30) | 30 robot demos | the same |
| Robot-only (50 or 30), total steps | the same | as many steps as DUET's two stages together: the shorter run continued |
| DUET, shuffled pose targets (the ablation) | as DUET | as DUET, stage 1 with `--shuffle-pose-targets`: each future pose chunk another episode's, so stage 1 is visual pretraining without the motion prior |

The protocol: three disjoint seed ranges (duet_envs.constants: robot and human demonstrations,
validation, test). Each model trains with validation (`duet train --val-every`): every
`--val-every` steps its checkpoint is scored in simulation on `--val-episodes` validation
episodes, and the best (success, then points, then the earliest) is the one tested, on
`--episodes` test episodes from `--eval-seed` (the paper ran 10 hardware trials; 50 here). One
model per recipe and training seed (`--train-seeds`, three by default); the table gives per
recipe the success rate's mean and standard deviation over seeds, the pooled rate with its 95 %
Wilson interval, and an exact McNemar p-value against DUET on the same (training seed, test
seed) trials. Each run keeps `validation.csv` and `curves.png` (training loss and validation
scores against steps). Where a task has an OOD variant (Box Organization, Board Tilting: the
paper's generalisation test, `Task.variant_of`), every tested checkpoint is also scored on the
variant, on the same test seeds (rows TASK-OOD; the paper shows these only in a figure, so their
paper columns are empty; `--no-ood` skips them). The robot demos are the scripted expert's
(`duet demos record`), the human demos the simulated demonstrators' through the paper's pose
pipeline (`duet demos record --source human`); the 30-demo set is recorded with the same seed as
the 50-demo one, so it holds exactly its first 30 episodes.

Every stage is a `duet` command run in a subprocess and skipped when its output is complete, so
an interrupted run resumes where it stopped: a model whose training command was killed continues
with `duet train --resume`; one that stopped at `--time-limit` counts as trained (its budget is
spent). Outputs under ROOT/TASK/: data/*.hdf5, models/<recipe>/seed<S>/ (run dirs),
eval/<recipe>/seed<S>/results.json (and eval/<TASK-OOD>/<recipe>/seed<S>/ on a variant);
ROOT/reproduce_paper.md and .json hold the table, the paper's real-world numbers beside ours, and
the collection effort E = N_H AT_H + N_R AT_R (minutes) with the paper's amortised times and with
the ones measured while recording here.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np

from duet_envs.constants import HUMAN_DEMO_SEED, ROBOT_DEMO_SEED, TEST_SEED, VALIDATION_SEED
from duet_envs.evaluation import effort
from duet_envs.evaluation.evaluator import mcnemar_exact, wilson_interval
from duet_envs.io import write_json_atomic, write_text_atomic
from duet_envs.registration import TASKS, canonical_task_name, make_task

# The paper's real-world results (appendix "Detail Evaluation Metrics", 10 trials each):
# milestone counts (first, second), points, successes.
PAPER_RESULTS = {
    "TrashCollection": {"DUET": (9, 4, 6.5, 4), "Robot-only (50)": (9, 4, 6.5, 4), "Robot-only (30)": (10, 3, 6.5, 3)},
    "BoxOrganization": {"DUET": (10, 6, 8.0, 6), "Robot-only (50)": (9, 5, 7.0, 5), "Robot-only (30)": (8, 3, 5.5, 3)},
    "BoardTilting": {"DUET": (10, 7, 8.5, 7), "Robot-only (50)": (7, 6, 6.5, 6), "Robot-only (30)": (6, 3, 4.5, 3)},
    "DollPassing": {"DUET": (8, 3, 5.5, 3), "Robot-only (50)": (9, 2, 5.5, 2), "Robot-only (30)": (7, 1, 4.0, 1)},
}
PAPER_TRIALS = 10
RECIPES = ("DUET", "Robot-only (50)", "Robot-only (30)")
RECIPE_DIRS = {"DUET": "duet", "Robot-only (50)": "robot_only_50", "Robot-only (30)": "robot_only_30"}


def duet(*args: str) -> None:
    """Run a `duet` command in a subprocess (its own memory; torch only where it is needed)."""
    command = [sys.executable, "-m", "duet_envs.cli", *map(str, args)]
    print("+ duet " + " ".join(map(str, args)), flush=True)
    subprocess.run(command, check=True, cwd=REPO)


def dataset_complete(path: Path, episodes: int, task: str, diversity: dict[str, float] | None = None) -> bool:
    """`path` holds at least `episodes` episodes recorded in the task's current scene (its
    fingerprint); a stale dataset is moved aside to PATH.stale, not deleted. `diversity`: the
    recorder's options (`duet demos record --vary-tempo ... --perturb-base ...`) the dataset must
    have been recorded with; one recorded otherwise is an error, left where it is."""
    if not path.is_file():
        return False
    from duet_envs.datasets import DemoDataset
    from duet_envs.fingerprint import fingerprint_of

    try:
        with DemoDataset(path) as ds:
            fresh, n = ds.meta.get("fingerprint") == fingerprint_of(task), len(ds)
            recorded = ds.meta.get("diversity", {})
    except (OSError, ValueError):
        return False  # an interrupted recording: `duet demos record --resume` continues it
    if not fresh:
        print(f"= {path}: recorded in another version of the scene; moved to {path.name}.stale", flush=True)
        path.replace(path.with_name(path.name + ".stale"))
        return False
    other = {k: recorded.get(k, 0.0) for k, v in (diversity or {}).items() if recorded.get(k, 0.0) != v}
    if other:
        raise SystemExit(f"{path}: recorded with {other}, not {({k: diversity[k] for k in other})}: "
                         "give those options, or move the file away to record it anew")
    return n >= episodes


def stored_at(path: Path) -> float | None:
    """The amortised collection time per kept episode (s) the recorder stored."""
    from duet_envs.datasets import DemoDataset

    with DemoDataset(path) as ds:
        return ds.meta.get("recording", {}).get("amortised_time_per_success_s")


DONE_MARKER = "reproduce_done.json"
# Robot-only trained as long as DUET's two stages together (matched total steps), beside the
# same recipe at DUET's stage-2 steps (matched stage-2 steps): the run continues the recipe's
# run (copied, then `--resume`d to the longer budget), so its first part is that run bit for bit.
MATCHED_TOTAL = {"Robot-only (50), total steps": "Robot-only (50)", "Robot-only (30), total steps": "Robot-only (30)"}
# The ablation of stage 1: DUET with the human pose targets shuffled across episodes
# (`duet train --shuffle-pose-targets`): the human images and poses, without the motion prior.
ABLATION = "DUET, shuffled pose targets"
RECIPE_DIRS.update({"Robot-only (50), total steps": "robot_only_50_total",
                    "Robot-only (30), total steps": "robot_only_30_total", ABLATION: "duet_shuffled"})
ALL_RECIPES = RECIPES + (ABLATION,) + tuple(MATCHED_TOTAL)


def run_finished(run: Path, steps: int | None) -> bool:
    """Trained to its step count, or its training command ended normally at --time-limit (the
    model's budget is spent: the cpu config's "at most 30 minutes per model")."""
    marker = run / DONE_MARKER
    if marker.is_file():
        return steps is None or json.loads(marker.read_text()).get("steps_asked") in (None, steps)
    last = run / "checkpoints" / "last.json"
    if not last.is_file():
        return False
    done = json.loads(last.read_text())["step"]
    if steps is None:
        steps = json.loads((run / "run.json").read_text())["config"]["steps"]
    return done >= steps


def trained_steps(run: Path) -> int:
    return int(json.loads((run / "run.json").read_text())["config"]["steps"])


def train(run: Path, stage: str, data: Path, args, seed: int, init: Path | None = None,
          steps: int | None = None, extra: tuple[str, ...] = ()) -> None:
    """One model: `duet train` with the validation protocol (every --val-every steps on the
    validation seeds; the best checkpoint is the one tested), resumed where a kill left it."""
    steps = args.steps if steps is None else steps
    if run_finished(run, steps):
        print(f"= {run}: trained", flush=True)
        return
    command = ["train", "--stage", stage, "--data", data, "--config", args.config, "--out", run,
               "--seed", str(seed), "--quiet", *extra]
    if stage != "pretrain":
        command += ["--val-every", str(args.val_every), "--val-episodes", str(args.val_episodes),
                    "--val-seed", str(args.val_seed)]
    if init is not None:
        command += ["--init", init]
    if steps is not None:
        command += ["--steps", str(steps)]
    if args.time_limit is not None:
        command += ["--time-limit", str(args.time_limit)]
    if args.threads is not None:
        command += ["--threads", str(args.threads)]
    if (run / "checkpoints" / "last.json").is_file():
        command.append("--resume")  # a command killed mid-run, or a longer budget: continue it
    elif run.exists():
        shutil.rmtree(run)  # killed before its first checkpoint: nothing to resume
    duet(*command)
    last = json.loads((run / "checkpoints" / "last.json").read_text())
    write_json_atomic(run / DONE_MARKER, {"step": last["step"], "steps_asked": steps, "time_limit_min": args.time_limit})


def extend(source: Path, run: Path, stage: str, data: Path, args, seed: int, steps: int) -> None:
    """The matched-total-steps model: `source`'s run continued to `steps` in a copy of it."""
    if not run_finished(run, steps):
        if not (run / "checkpoints" / "last.json").is_file():
            shutil.rmtree(run, ignore_errors=True)
            shutil.copytree(source, run)
            (run / DONE_MARKER).unlink(missing_ok=True)
    train(run, stage, data, args, seed, steps=steps)


def variants_of(task: str) -> list[str]:
    """The registered variants of `task` (`Task.variant_of`) that its models are also scored on."""
    return [name for name in TASKS if make_task(name).variant_of == task]


def best_checkpoint_dir(run: Path) -> Path:
    """The checkpoint validation chose (duet_policies.act.train.best_checkpoint, read here without
    importing torch)."""
    best = json.loads((run / "checkpoints" / "best.json").read_text())
    return run / "checkpoints" / best["dir"]


def run_task(task: str, root: Path, args) -> dict:
    base = root / task
    data, models, evals = base / "data", base / "models", base / "eval"
    for d in (data, models, evals):
        d.mkdir(parents=True, exist_ok=True)
    size = str(args.image_size)

    n_human, n_small, n_large = args.demos
    robot = {n: data / f"robot_{n}.hdf5" for n in (n_small, n_large)}
    diversity = {"vary_tempo": args.vary_tempo, "perturb_base": args.perturb_base}
    for n, path in robot.items():
        if not dataset_complete(path, n, task, diversity):
            duet("demos", "record", "--task", task, "--episodes", n, "--seed", args.data_seed,
                 "--image-size", size, "--vary-tempo", args.vary_tempo, "--perturb-base", args.perturb_base,
                 "--out", path, "--resume", "--quiet")
    human = data / f"human_{n_human}.hdf5"
    if not dataset_complete(human, n_human, task):
        duet("demos", "record", "--task", task, "--source", "human", "--episodes", n_human, "--seed", args.human_seed,
             "--image-size", size, "--out", human, "--resume", "--quiet")

    results: dict[str, dict[str, dict]] = {recipe: {} for recipe in ALL_RECIPES}
    variants = variants_of(task) if args.ood else []
    variant_results = {v: {recipe: {} for recipe in ALL_RECIPES} for v in variants}
    best_steps: dict[str, dict[str, int]] = {recipe: {} for recipe in ALL_RECIPES}
    for seed in args.train_seeds:
        tag = f"seed{seed}"
        runs = {recipe: models / RECIPE_DIRS[recipe] / tag for recipe in ALL_RECIPES}
        pretrain = models / "duet_pretrain" / tag
        train(pretrain, "pretrain", human, args, seed)
        train(runs["DUET"], "finetune", robot[n_small], args, seed, init=pretrain)
        shuffled = models / "duet_pretrain_shuffled" / tag
        train(shuffled, "pretrain", human, args, seed, extra=("--shuffle-pose-targets",))
        train(runs[ABLATION], "finetune", robot[n_small], args, seed, init=shuffled)
        train(runs["Robot-only (50)"], "robot-only", robot[n_large], args, seed)
        train(runs["Robot-only (30)"], "robot-only", robot[n_small], args, seed)
        total = trained_steps(pretrain) + trained_steps(runs["DUET"])
        if args.matched_total:
            for recipe, shorter in MATCHED_TOTAL.items():
                extend(runs[shorter], runs[recipe], "robot-only", robot[n_large if "50" in recipe else n_small],
                       args, seed, total)
        for recipe in ALL_RECIPES if args.matched_total else RECIPES + (ABLATION,):
            chosen = best_checkpoint_dir(runs[recipe])
            for scored, into in ((task, results), *((v, variant_results[v]) for v in variants)):
                out = (evals if scored == task else evals / scored) / RECIPE_DIRS[recipe] / tag
                if not (out / "results.json").is_file():
                    duet("eval", "--task", scored, "--policy", chosen, "--episodes", args.episodes,
                         "--seed", args.eval_seed, "--workers", args.workers, "--out", out, "--quiet")
                into[recipe][tag] = json.loads((out / "results.json").read_text())["tasks"][scored]
            best_steps[recipe][tag] = int(chosen.name)

    at_robot, at_human = stored_at(robot[n_large]), stored_at(human)
    return {"results": results, "variants": variant_results, "best_steps": best_steps,
            "at_robot_s": at_robot, "at_human_s": at_human,
            "train_wall_s": {r: {t: _train_wall(models / RECIPE_DIRS[r] / t) for t in results[r]} for r in ALL_RECIPES},
            "pretrain_wall_s": {f"seed{s}": _train_wall(models / "duet_pretrain" / f"seed{s}") for s in args.train_seeds}}


def _train_wall(run: Path) -> float | None:
    log = run / "log.csv"
    if not log.is_file():
        return None
    rows = list(csv.DictReader(log.open()))
    return float(rows[-1]["wall_s"]) if rows else None


def pooled(per_seed: dict[str, dict]) -> dict:
    """A recipe's results over its training seeds: success per seed (mean and standard deviation
    across seeds), the pooled success rate with its Wilson interval over every test episode, the
    points, and each (training seed, test seed) outcome for the paired test."""
    rates = [r["success_rate"] for r in per_seed.values()]
    outcomes = {(tag, e["seed"]): bool(e["success"]) for tag, r in per_seed.items() for e in r["per_episode"]}
    n, k = len(outcomes), sum(outcomes.values())
    return {"seeds": len(rates), "success_mean": float(np.mean(rates)) if rates else float("nan"),
            "success_sd": float(np.std(rates, ddof=1)) if len(rates) > 1 else float("nan"),
            "success_pooled": k / n if n else float("nan"), "ci95": wilson_interval(k, n), "episodes": n,
            "points_mean": float(np.mean([r["points_total"] / r["episodes"] for r in per_seed.values()])) if rates else float("nan"),
            "outcomes": outcomes}


def paired_p(a: dict, b: dict) -> float | None:
    """Exact McNemar p-value of two recipes on their shared (training seed, test seed) trials."""
    shared = sorted(set(a["outcomes"]) & set(b["outcomes"]))
    if not shared:
        return None
    only_a = sum(a["outcomes"][t] and not b["outcomes"][t] for t in shared)
    only_b = sum(b["outcomes"][t] and not a["outcomes"][t] for t in shared)
    return mcnemar_exact(only_a, only_b)


def table(all_tasks: dict, demos: tuple[int, int, int] = (60, 30, 50)) -> str:
    n_human, n_small, n_large = demos
    recipe_data = {"DUET": (n_human, n_small), ABLATION: (n_human, n_small), "Robot-only (50)": (0, n_large),
                   "Robot-only (30)": (0, n_small),
                   "Robot-only (50), total steps": (0, n_large), "Robot-only (30), total steps": (0, n_small)}
    header = ("| task | recipe | seeds | success, mean (sd) over seeds | pooled success (95 % CI) | p vs DUET "
              "| mean points | best steps | paper: success (/10) | paper: points (/10) | effort, paper's AT (min) "
              "| effort, AT measured here (min) |")
    lines = [header, "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    # Each task's rows, then its variants' (the same models on the variant: no paper numbers).
    scored = [row for task, entry in all_tasks.items()
              for row in [(task, task, entry["results"], entry)]
              + [(variant, task, results, entry) for variant, results in entry.get("variants", {}).items()]]
    for label, task, task_results, entry in scored:
        stats = {recipe: pooled(task_results.get(recipe, {})) for recipe in ALL_RECIPES}
        for recipe in ALL_RECIPES:
            st = stats[recipe]
            if not st["seeds"]:
                continue
            lo, hi = st["ci95"]
            p = None if recipe == "DUET" else paired_p(stats["DUET"], st)
            paper = PAPER_RESULTS[task].get(recipe) if label == task else None
            nh, nr = recipe_data[recipe]
            e_paper = effort.effort_seconds(nh, effort.PAPER_AT_HUMAN_S[task], nr, effort.PAPER_AT_ROBOT_S[task]) / 60
            if entry["at_robot_s"] is not None and entry["at_human_s"] is not None:
                e_ours = f"{effort.effort_seconds(nh, entry['at_human_s'], nr, entry['at_robot_s']) / 60:.2f}"
            else:
                e_ours = "n/a"
            sd = "" if st["seeds"] < 2 else f" ({100 * st['success_sd']:.0f})"
            steps = ", ".join(str(v) for v in entry["best_steps"][recipe].values())
            lines.append(f"| {label} | {recipe} | {st['seeds']} | {100 * st['success_mean']:.0f} %{sd} | "
                         f"{100 * st['success_pooled']:.0f} % ({100 * lo:.0f}-{100 * hi:.0f} %) of {st['episodes']} | "
                         f"{'' if p is None else f'{p:.3g}'} | {st['points_mean']:.2f} | {steps} | "
                         f"{'' if paper is None else f'{paper[3]}/{PAPER_TRIALS}'} | "
                         f"{'' if paper is None else f'{paper[2]:g}'} | {e_paper:.2f} | {e_ours} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", action="append", required=True, help="a task (repeat), or 'all'")
    parser.add_argument("--root", type=Path, default=Path("runs/reproduce_paper"))
    parser.add_argument("--config", default="cpu", help="ACT config for every model (cpu, paper, or a JSON file)")
    parser.add_argument("--steps", type=int, default=None, help="training steps per model (default: the config's)")
    parser.add_argument("--time-limit", type=float, default=None,
                        help="minutes per training command; a model cut short resumes on the next run")
    parser.add_argument("--threads", type=int, default=None,
                        help="torch threads per training command (default torch's: one per core). Give 1 when "
                             "something else runs on the cores: oversubscribed, torch's threads wait on each other "
                             "(measured: 2 threads beside a busy recorder trained 10x slower than at the start)")
    parser.add_argument("--no-matched-total", dest="matched_total", action="store_false",
                        help="skip the robot-only models trained as long as DUET's two stages together (the "
                             "costliest two per seed); the table then compares at matched stage-2 steps only")
    parser.add_argument("--no-ood", dest="ood", action="store_false",
                        help="do not also score the models on their task's OOD variant (Box Organization, Board "
                             "Tilting: the paper's generalisation test)")
    parser.add_argument("--episodes", type=int, default=50, help="evaluation episodes per model")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--image-size", type=int, default=64, help="recorded image size (the cpu config's 64)")
    parser.add_argument("--demos", default="60,30,50", metavar="H,R_SMALL,R_LARGE",
                        help="demo counts: human, robot for DUET and the small baseline, robot for the large "
                             "baseline (the paper's 60,30,50; smaller only to smoke-test the pipeline)")
    parser.add_argument("--vary-tempo", type=float, default=0.1,
                        help="robot demonstrations: `duet demos record --vary-tempo` (its default 0.1)")
    parser.add_argument("--perturb-base", type=float, default=0.0,
                        help="robot demonstrations: `duet demos record --perturb-base` (its default 0)")
    parser.add_argument("--data-seed", type=int, default=ROBOT_DEMO_SEED, help="robot demonstrations' seeds")
    parser.add_argument("--human-seed", type=int, default=HUMAN_DEMO_SEED, help="human demonstrations' seeds")
    parser.add_argument("--train-seeds", default="0,1,2", help="training seeds, one model per recipe and seed "
                        "(default 0,1,2)")
    parser.add_argument("--val-every", type=int, default=None,
                        help="steps between validations of a model (default: a fifth of --steps, else 250)")
    parser.add_argument("--val-episodes", type=int, default=10, help="validation episodes per checkpoint")
    parser.add_argument("--val-seed", type=int, default=VALIDATION_SEED,
                        help="validation seeds, disjoint from the data's and the test's")
    parser.add_argument("--eval-seed", type=int, default=TEST_SEED, help="evaluation seeds, disjoint from the data's")
    args = parser.parse_args(argv)
    try:
        args.demos = tuple(int(x) for x in args.demos.split(","))
        assert len(args.demos) == 3 and min(args.demos) > 0
    except (ValueError, AssertionError):
        parser.error(f"--demos takes three positive counts like 60,30,50, not {args.demos!r}")
    try:
        args.train_seeds = [int(x) for x in args.train_seeds.split(",")]
        assert args.train_seeds and min(args.train_seeds) >= 0 and len(set(args.train_seeds)) == len(args.train_seeds)
    except (ValueError, AssertionError):
        parser.error(f"--train-seeds takes distinct non-negative seeds like 0,1,2, not {args.train_seeds!r}")
    if args.val_every is None:
        args.val_every = max(1, args.steps // 5) if args.steps else 250
    tasks = (["TrashCollection", "BoxOrganization", "BoardTilting", "DollPassing"] if args.task == ["all"]
             else [canonical_task_name(t) for t in args.task])
    unknown = [t for t in tasks if t not in PAPER_RESULTS]
    if unknown:
        parser.error(f"the paper's experiment covers {sorted(PAPER_RESULTS)}, not {unknown}")
    args.root.mkdir(parents=True, exist_ok=True)
    summary_path = args.root / "reproduce_paper.json"

    def read_summary() -> dict:
        return json.loads(summary_path.read_text()) if summary_path.is_file() else {}

    for task in tasks:
        start = time.perf_counter()
        entry = run_task(task, args.root, args)
        # Read again before writing: another invocation (another task, same root) may have
        # written its entry meanwhile. wall_s adds up this script's time over resumed runs.
        summary = read_summary()
        entry["wall_s"] = round((summary.get(task) or {}).get("wall_s", 0.0) + time.perf_counter() - start, 1)
        entry["config"] = args.config
        summary[task] = entry
        write_json_atomic(summary_path, summary)
    summary = read_summary()
    md = ("# The paper's experiment in simulation\n\n"
          f"Config `{args.config}`, "
          + (f"{args.steps} training steps per model, " if args.steps else "")
          + (f"at most {args.time_limit:g} min per training command, " if args.time_limit else "")
          + f"demos (human, robot small, robot large) {args.demos}, "
          f"training seeds {', '.join(map(str, args.train_seeds))}, validation every {args.val_every} steps on "
          f"{args.val_episodes} episodes from seed {args.val_seed} (the best checkpoint tested), test seeds "
          f"{args.eval_seed}+i. p: exact McNemar test against DUET on the same (training seed, test seed) trials. "
          "Paper: real-world hardware, 10 trials per model.\n\n" + table(summary, args.demos))
    write_text_atomic(args.root / "reproduce_paper.md", md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())

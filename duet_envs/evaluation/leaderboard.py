"""The leaderboard: several policies on every task with the same seeds, side by side.

    duet leaderboard --entry expert --entry random --entry zero --episodes 10 --out leaderboard/

Writes `leaderboard.json` (every entry's results.json block per task), `leaderboard.md` (success
rate with its 95 % interval and points per task and entry) and `leaderboard.png` (bar charts of
success rate and points per task and entry, like the paper's results figure; needs matplotlib,
the `plot` extra).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from duet_envs.evaluation.evaluator import evaluate
from duet_envs.io import write_json_atomic, write_text_atomic
from duet_envs.provenance import provenance
from duet_envs.registration import TASKS


def run_leaderboard(entries: Sequence[str], tasks: Sequence[str] | None = None, episodes: int = 10,
                    seed: int = 0, workers: int = 1, out: str | Path | None = None,
                    progress: bool = False) -> dict[str, Any]:
    """Evaluate every entry on every task (same seeds for all); write the files when `out`."""
    tasks = list(tasks or [t for t in TASKS])
    board = {"episodes": episodes, "seed": seed, "tasks": tasks, "provenance": provenance(), "entries": {}}
    for entry in entries:
        board["entries"][entry] = evaluate(tasks, entry, episodes, seed, workers=workers, progress=progress)["tasks"]
    if out is not None:
        out = Path(out)
        write_json_atomic(out / "leaderboard.json", board)
        write_text_atomic(out / "leaderboard.md", markdown(board) + "\n")
        plot(board, out / "leaderboard.png")
    return board


def written_files(out: str | Path) -> str:
    """What `run_leaderboard(out=...)` wrote, in words, saying plainly when there is no chart."""
    out = Path(out)
    names = [str(out / "leaderboard.md"), str(out / "leaderboard.json")]
    if (out / "leaderboard.png").is_file():
        return f"wrote {names[0]}, {names[1]} and {out / 'leaderboard.png'}"
    return (f"wrote {names[0]} and {names[1]}; no chart: matplotlib is not installed "
            "(pip install 'duet-envs[plot]')")


def markdown(board: dict[str, Any]) -> str:
    tasks = board["tasks"]
    head = "| entry | " + " | ".join(tasks) + " | mean success |"
    lines = [f"Success rate (95 % interval) and points over {board['episodes']} episodes per task, seeds "
             f"{board['seed']}..{board['seed'] + board['episodes'] - 1}.", "", head,
             "|---|" + "---|" * (len(tasks) + 1)]
    for entry, results in board["entries"].items():
        cells = []
        for task in tasks:
            r = results[task]
            lo, hi = r["success_rate_ci95"]
            cells.append(f"{100 * r['success_rate']:.0f} % ({100 * lo:.0f}-{100 * hi:.0f}), {r['points_total']:g} pts")
        mean = sum(results[t]["success_rate"] for t in tasks) / len(tasks)
        lines.append(f"| {entry} | " + " | ".join(cells) + f" | {100 * mean:.0f} % |")
    return "\n".join(lines)


def plot(board: dict[str, Any], path: str | Path) -> Path | None:
    """Bar charts of success rate and points per task and entry; None without matplotlib."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    import numpy as np

    tasks, entries = board["tasks"], list(board["entries"])
    x = np.arange(len(tasks))
    width = 0.8 / max(len(entries), 1)
    fig, axes = plt.subplots(1, 2, figsize=(max(8, 1.6 * len(tasks) * 2), 4.6), layout="constrained")
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, entry in enumerate(entries):
        results = board["entries"][entry]
        colour = colours[k % len(colours)]
        rates = np.array([100 * results[t]["success_rate"] for t in tasks])
        ci = np.array([[100 * v for v in results[t]["success_rate_ci95"]] for t in tasks])
        points = np.array([results[t]["points_total"] for t in tasks])
        at = x + k * width
        axes[0].bar(at, rates, width, color=colour, label=entry,
                    yerr=np.stack([rates - ci[:, 0], ci[:, 1] - rates]), capsize=3, ecolor="0.25")
        axes[1].bar(at, points, width, color=colour, label=entry)
        # A bar of height zero is invisible: label it, so a zero reads as a result, not a gap.
        for ax, values, top in ((axes[0], rates, 100.0), (axes[1], points, max(1.0, float(board["episodes"])))):
            for where in at[values == 0]:
                ax.text(where, 0.01 * top, "0", ha="center", va="bottom", color=colour, fontsize=9,
                        fontweight="bold")
    for ax, label in zip(axes, ("success rate (%), 95 % interval", f"points (of {board['episodes']})")):
        ax.set_xticks(x + width * (len(entries) - 1) / 2, tasks, rotation=20, ha="right")
        ax.set_ylabel(label)
    axes[0].set_ylim(0, 100)
    axes[1].set_ylim(0, max(1.0, float(board["episodes"])))
    fig.suptitle(f"Duet leaderboard: {board['episodes']} episodes per task and entry, seeds "
                 f"{board['seed']}..{board['seed'] + board['episodes'] - 1}")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(entries), 4), frameon=False)
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    tmp.replace(path)
    return path

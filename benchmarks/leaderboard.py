"""The leaderboard over every task: `python benchmarks/leaderboard.py --entry expert --entry random`.

Same as `duet leaderboard`; see duet_envs/evaluation/leaderboard.py for what it writes."""

from duet_envs.cli import main

if __name__ == "__main__":
    import sys

    sys.exit(main(["leaderboard", *sys.argv[1:]]))

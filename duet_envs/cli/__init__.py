"""The `duet` command line: one entry point, subcommands.

    duet tasks                                   list tasks, ids, milestones
    duet eval --task BoardTilting --policy expert --episodes 50 --seed 0 --out results/
    duet leaderboard --entry expert --entry random --episodes 10 --out leaderboard/
    duet effort --paper                          the paper's collection-effort table
    duet action-table [--write docs/action.md]   the action's index table
    duet demos record --task BoardTilting --episodes 10 --seed 0 --out demos/board.hdf5
    duet demos info demos/board.hdf5
    duet demos replay demos/board.hdf5 --episode 0
    duet demos video demos/board.hdf5 --episode 0 --out board.mp4
    duet demos export demos/board.hdf5 --format lerobot --out lerobot/board   (extra: lerobot)
    duet human process|simulate|import-realsense ...   human-human demonstrations (duet human --help)
    duet teleop --task BoardTilting --out demos/teleop.hdf5                  (extra: teleop)
    duet train --stage robot-only --data demos/board.hdf5 --out runs/board   (extra: act)
    duet retarget demos/human.hdf5 --out demos/retargeted.hdf5

Each family of subcommands is a module here with `register(subparsers)`: eval (eval,
leaderboard), demos, info (tasks, effort, action-table), human, teleop, retarget, and delegated
(train: its parser lives with its code, in the policies package).

Errors: a `duet_envs.errors.DuetError` (bad input: an unknown task or policy, a missing file, a
missing extra) is printed as one line, `duet: error: MESSAGE`, and the command exits 2, as
argparse does for a bad option; any other exception is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import sys

from duet_envs.cli import delegated, demos, human, info, retarget, teleop
from duet_envs.cli import eval as evaluation
from duet_envs.cli.args import ArgumentParser, HelpFormatter, report_errors

FAMILIES = (evaluation, demos, info, human, teleop, retarget, delegated)


def build_parser() -> argparse.ArgumentParser:
    """The `duet` parser, every subcommand registered."""
    from duet_envs import __version__

    parser = ArgumentParser(prog="duet", description=__doc__.split("\n\n")[0],
                            epilog="Examples:\n\n" + __doc__.split("\n\n")[1], formatter_class=HelpFormatter)
    parser.add_argument("--version", action="version", version=f"duet-envs {__version__}",
                        help="print the version and exit")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for family in FAMILIES:
        family.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run `duet ARGV...`; returns the exit status (2 for bad input, printed as one line)."""
    argv = list(sys.argv[1:] if argv is None else argv)

    def command():
        if argv and argv[0] in delegated.COMMANDS:
            # Their own parsers see everything after the command, `--help` included (argparse's
            # REMAINDER would drop a leading option).
            return delegated.run(argv[0], argv[1:])
        args = build_parser().parse_args(argv)
        return args.func(args)

    return report_errors(command)

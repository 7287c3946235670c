"""`duet train`: a command whose parser lives with its code, in the policies package.

`duet train ARGS...` calls `main(ARGS)` of the function named by an import string, imported only
when the command runs: it imports torch, which duet_envs never does.
"""

from __future__ import annotations

import argparse

from duet_envs.cli.args import require_module

# name -> (import string of its main(argv) -> int, help, (module, extra) it needs or None).
COMMANDS: dict[str, tuple[str, str, tuple[str, str] | None]] = {
    "train": ("duet_policies.act.train:main", "train the dual-head ACT (pretrain / finetune / robot-only)",
              ("torch", "act")),
}


def run(name: str, argv: list[str]) -> int:
    """Run the delegated command `name` on `argv` (everything after the command's name)."""
    from duet_envs.registration import load

    entry, _, needs = COMMANDS[name]
    if needs is not None:
        require_module(*needs, f"duet {name}")
    return int(load(entry)(list(argv)) or 0)


def _cmd_delegated(args) -> int:
    return run(args.command, args.rest)


def register(subparsers) -> None:
    # Listed for `duet --help`; `duet_envs.cli.main` hands their arguments over before argparse sees
    # them, so that their own parsers get everything, `--help` included.
    for name, (_, help_text, _) in COMMANDS.items():
        p = subparsers.add_parser(name, help=help_text, add_help=False)
        p.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
        p.set_defaults(func=_cmd_delegated)

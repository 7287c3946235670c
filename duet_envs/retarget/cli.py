"""`python -m duet_envs.retarget ...`: the same command as `duet retarget` (duet_envs.cli.retarget)."""

from __future__ import annotations


def main(argv: list[str] | None = None) -> int:
    """Run `duet retarget ARGV...`; returns the exit status."""
    from duet_envs.cli.retarget import main as retarget_main

    return retarget_main(argv)

"""`python -m duet_envs.retarget`: see `duet_envs.retarget.cli`."""

from duet_envs.retarget.cli import main

raise SystemExit(main())

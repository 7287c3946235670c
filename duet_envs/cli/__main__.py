"""`python -m duet_envs.cli ...` is `duet ...`."""

import sys

from duet_envs.cli import main

sys.exit(main())

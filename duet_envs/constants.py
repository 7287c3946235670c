"""The suite's shared constants: one home for the numbers every layer agrees on.

- `CONTROL_HZ`: the env step's rate (Hz), the paper's 10 Hz policy and recording rate.
- `AGENTS`: the two agents' names, in action order; also the MJCF prefixes of their bodies.
- The paper's pose space (appendix "Data Preprocessing"): `N_KEYPOINTS` keypoints per robot,
  3 numbers each, then Vega1's base velocity command (vx, vy, wz): `POSE_SIZE` = 57 numbers,
  sliced by `G1_SLICE`, `VEGA1_SLICE` and `BASE_VELOCITY_SLICE`.
"""

from __future__ import annotations

CONTROL_HZ = 10
AGENTS = ("g1", "vega1")

N_KEYPOINTS = 9
POSE_SIZE = 2 * 3 * N_KEYPOINTS + 3
G1_SLICE = slice(0, 3 * N_KEYPOINTS)
VEGA1_SLICE = slice(3 * N_KEYPOINTS, 6 * N_KEYPOINTS)
BASE_VELOCITY_SLICE = slice(6 * N_KEYPOINTS, POSE_SIZE)

# The observation and control modes every env accepts.
OBS_MODES = ("state", "pose", "rgb")
CONTROL_MODES = ("joint", "ee")

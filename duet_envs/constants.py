"""The suite's shared constants: one home for the numbers every layer agrees on.

- `CONTROL_HZ`: the env step's rate (Hz), the paper's 10 Hz policy and recording rate.
- `AGENTS`: the two agents' names, in action order; also the MJCF prefixes of their bodies.
- The paper's pose space (appendix "Data Preprocessing"): `N_KEYPOINTS` keypoints per robot,
  3 numbers each, then Vega1's base velocity command (vx, vy, wz): `POSE_SIZE` = 57 numbers,
  sliced by `G1_SLICE`, `VEGA1_SLICE` and `BASE_VELOCITY_SLICE`.
- Seed ranges, set here only: episode (or attempt) i of a use is reset with its range's start + i,
  and each range is `SEED_RANGE_SIZE` wide, so that uses never share a scene:

  | range | start | used by (default `--seed`) |
  |---|---|---|
  | robot demonstrations | `ROBOT_DEMO_SEED` = 0 | `duet demos record`, `duet teleop`, reproduce_paper's `--data-seed` |
  | evaluation (held out) | `TEST_SEED` = 100,000 | reproduce_paper's `--eval-seed` |
  | human demonstrations | `HUMAN_DEMO_SEED` = 200,000 | `duet demos record --source human`, `duet human simulate`, reproduce_paper's `--human-seed` |
  | reinforcement learning | `RL_TRAIN_SEED` = 300,000 | the RL baselines' training envs (benchmarks/rl): env i's first reset |
  | validation | `VALIDATION_SEED` = 400,000 | `duet train --val-every`'s checkpoint scoring (the best one is then tested on `TEST_SEED`) |

  `duet eval --seed` starts at 0, the robot demonstrations' range, so that the experts' tables
  stay comparable; score a learned policy with `--seed 100000`.
"""

from __future__ import annotations

CONTROL_HZ = 10
AGENTS = ("g1", "vega1")

N_KEYPOINTS = 9
POSE_SIZE = 2 * 3 * N_KEYPOINTS + 3
G1_SLICE = slice(0, 3 * N_KEYPOINTS)
VEGA1_SLICE = slice(3 * N_KEYPOINTS, 6 * N_KEYPOINTS)
BASE_VELOCITY_SLICE = slice(6 * N_KEYPOINTS, POSE_SIZE)

SEED_RANGE_SIZE = 100_000
ROBOT_DEMO_SEED = 0
TEST_SEED = 100_000
HUMAN_DEMO_SEED = 200_000
RL_TRAIN_SEED = 300_000
VALIDATION_SEED = 400_000

# The observation and control modes every env accepts. "joint_delta" and "ee_delta": normalised
# actions in [-1, 1] for learners (ManiSkill's pd_joint_delta_pos and pd_ee_delta_pose): joint
# targets move by at most JOINT_DELTA_RAD per step, hand targets by EE_DELTA_M and EE_DELTA_RAD;
# grasps and the base command are their ranges mapped onto [-1, 1].
OBS_MODES = ("state", "pose", "rgb")
# "sparse": the points gained at the step (the paper's 0 / 0.5 / 1 score, summed over an episode);
# "dense": a staged, shaped reward in [0, 1] per step (duet_envs.tasks.shaping).
REWARD_MODES = ("sparse", "dense")
CONTROL_MODES = ("joint", "ee", "joint_delta", "ee_delta")
JOINT_DELTA_RAD = 0.1  # rad per 10 Hz step at |a| = 1: 1 rad/s, within both robots' joint speeds
# "ee_delta": per hand a change of the grasp site's target pose (root frame), [-1, 1] scaled to
# at most EE_DELTA_M per axis (0.3 m/s at 10 Hz; the scripted experts' hands reach 0.3-0.7 m/s)
# and EE_DELTA_RAD (1 rad/s).
EE_DELTA_M = 0.03
EE_DELTA_RAD = 0.1

# Finite observation bounds (the env's observation_space; each observation is clipped to them).
# Joint positions: the joint's limits widened by OBS_JOINT_MARGIN_RAD (a soft MuJoCo limit gives
# way by hundredths of a radian under load). Head-relative keypoints lie within OBS_KEYPOINT_M of
# the head (both robots are under 1.5 m from head to hand or hip). The others are far beyond
# anything a stable episode reaches: a world position within OBS_WORLD_M of the origin (the
# scenes span a few metres), Vega1's unwrapped yaw within OBS_YAW_RAD (16 turns), speeds under
# OBS_JOINT_SPEED rad/s and OBS_BASE_SPEED m/s or rad/s.
OBS_JOINT_MARGIN_RAD = 0.2
OBS_JOINT_SPEED = 50.0
OBS_KEYPOINT_M = 2.5
OBS_WORLD_M = 20.0
OBS_YAW_RAD = 100.0
OBS_BASE_SPEED = 10.0

"""Scripted expert for T1 Trash Collection.

Plan (seconds of the 30 s clip):
1. 0.5 - 9.0  Vega1 drives its held bin from its start to the table's -y edge along a smooth
              path (a minimum-jerk reference tracked with feedback), arms still.
   Meanwhile G1 raises its open right hand in front of its chest, clear of the table's end
   (0 - 2.5 s), then brings it over the start of its sweep line (2.5 - 5 s).
2. G1 waits for the bin: its sweep starts once the bin is within BIN_READY_TOL of its goal and
   Vega1 has slowed down (and not before SWEEP_EARLIEST). This is the task's timing coupling.
3. G1 lowers the hand, fingertips just above the table, fingers pointing down and open (two
   prongs 8 cm apart along the sweep line), and sweeps across the table toward -y, past the edge:
   both pieces fall into the bin. Then it lifts the hand away.
Vega1 holds the bin at the edge for the rest of the clip.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from duet_envs.robots.ik import ArmIK
from duet_envs.robots.g1 import G1
from duet_envs.robots.vega1 import VEGA1
from duet_envs.tasks import trash_collection as T
from duet_policies.experts.common import LeadCompensator, phase, to_root

# Paddle orientation of G1's grasp site in the world: fingertips down (x = -z), fingers opening
# along the sweep line (z = world x), so that the two open fingers form a rake across it.
PADDLE = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])


@dataclasses.dataclass
class TrashCollectionPlan:
    drive_start: float = 0.5
    drive_end: float = 9.0
    sweep_earliest: float = 7.0
    lower_time: float = 1.0
    sweep_time: float = 3.5
    lift_time: float = 1.0
    bin_ready_tol: float = 0.03   # m, bin within this of its goal
    base_speed_ready: float = 0.05  # m/s
    raise_end: float = 2.5
    hover_end: float = 5.0
    raise_forward: float = 0.1    # m in front of the pelvis: behind the table's end
    hover: float = 0.10           # m above the sweep height while waiting
    fingertip_clearance: float = 0.006  # m above the table
    sweep_past_edge: float = 0.05  # m beyond the table's -y edge
    start_behind: float = 0.05    # m behind (+y of) the trash farthest from the edge
    drive_gain: float = 2.0       # 1/s, feedback on the base reference


class TrashCollectionExpert:
    def __init__(self, task: str = "TrashCollection", plan: TrashCollectionPlan | None = None):
        self.plan = plan or TrashCollectionPlan()
        # The waist holds still: left free, IK swings the waist yaw to its limit to reach, and the
        # other hand hits the table.
        self.ik = ArmIK(G1, frozen=("waist_yaw", "waist_roll", "waist_pitch"))
        self.hand = 1  # G1's right hand

    def reset(self, *, env, seed=None) -> None:
        self.env = env
        self.dt = env.dt
        self.t = 0.0
        self.sweep_start: float | None = None
        d = env.data
        trash = np.array([d.body(n).xpos.copy() for n in T.TRASH])
        p = self.plan
        self.sweep_x = float(trash[:, 0].mean())
        self.sweep_z = T.TABLE_TOP_Z + p.fingertip_clearance + G1.gripper.finger_length / 2
        self.y_start = float(trash[:, 1].max()) + T.TRASH_HALF[1] + p.start_behind
        self.y_end = -T.TABLE_HALF_XY[1] - p.sweep_past_edge
        self.ik.reset(env.proprioception("g1")["g1_qpos"])
        root_pos, _ = env.root_pose("g1")
        self.hand_start = d.site_xpos[env.robots["g1"].grasp_sites[self.hand]].copy()
        self.hand_raised = np.array([root_pos[0] + p.raise_forward, self.y_start, self.sweep_z + 2 * p.hover])
        self.base_start = env.proprioception("vega1")["vega1_base"][:3].copy()
        goal = T.VEGA1_WORK
        self.base_goal = np.array([goal.x, goal.y, goal.yaw])
        self.base_lead = LeadCompensator(self.dt)
        self.base_lead.reset(np.zeros(3))
        self.vega1_hold = env.task.vega1_hold_qpos.copy()

    def _base_reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Reference base pose (x, y, yaw, world) and its rate at time t."""
        p = self.plan
        s = phase(t, p.drive_start, p.drive_end)
        s_next = phase(t + self.dt, p.drive_start, p.drive_end)
        delta = self.base_goal - self.base_start
        delta[2] = (delta[2] + np.pi) % (2 * np.pi) - np.pi
        return self.base_start + s * delta, (s_next - s) * delta / self.dt

    def _base_command(self, base_obs: np.ndarray) -> np.ndarray:
        ref, rate = self._base_reference(self.t)
        err = ref - base_obs[:3]
        err[2] = (err[2] + np.pi) % (2 * np.pi) - np.pi
        world = rate + self.plan.drive_gain * err
        yaw = base_obs[2]
        c, s = np.cos(yaw), np.sin(yaw)
        cmd = np.array([c * world[0] + s * world[1], -s * world[0] + c * world[1], world[2]])
        return np.clip(self.base_lead(cmd), -np.asarray(VEGA1.base_velocity_limits),
                       np.asarray(VEGA1.base_velocity_limits))

    def _bin_ready(self, base_obs: np.ndarray) -> bool:
        d = self.env.data
        bin_xy = d.body("bin").xpos[:2]
        close = np.linalg.norm(bin_xy - np.array(T.BIN_GOAL_XY)) < self.plan.bin_ready_tol
        return bool(close and np.linalg.norm(base_obs[3:5]) < self.plan.base_speed_ready)

    def _hand_target(self, t: float) -> np.ndarray:
        p = self.plan
        hover = np.array([self.sweep_x, self.y_start, self.sweep_z + p.hover])
        if self.sweep_start is None:
            # Up first, then forward: a hand moving straight to the hover point would catch the
            # underside of the table's end (IK knows nothing of collisions).
            up = self.hand_start + (self.hand_raised - self.hand_start) * phase(t, 0.0, p.raise_end)
            return up + (hover - self.hand_raised) * phase(t, p.raise_end, p.hover_end)
        t0 = self.sweep_start
        t1 = t0 + p.lower_time
        t2 = t1 + p.sweep_time
        t3 = t2 + p.lift_time
        y = self.y_start + (self.y_end - self.y_start) * phase(t, t1, t2)
        z = self.sweep_z + p.hover * (1.0 - phase(t, t0, t1)) + 2 * p.hover * phase(t, t2, t3)
        return np.array([self.sweep_x, y, z])

    def __call__(self, observation) -> np.ndarray:
        env, p = self.env, self.plan
        base_obs = observation["vega1_base"]
        if self.sweep_start is None and self.t >= p.sweep_earliest and self._bin_ready(base_obs):
            self.sweep_start = self.t
        action = np.zeros(env.action_space.shape)
        parts = env.layout.split(action)
        root_pos, root_rot = env.root_pose("g1")
        self.ik.set_target(self.hand, *to_root(root_pos, root_rot, self._hand_target(self.t), PADDLE))
        parts["g1"]["joints"][:] = self.ik.solve(self.dt, iterations=4)
        parts["vega1"]["joints"][:] = self.vega1_hold
        parts["vega1"]["grasp"][:] = 1.0
        parts["vega1"]["base"][:] = self._base_command(base_obs)
        self.t += self.dt
        return action

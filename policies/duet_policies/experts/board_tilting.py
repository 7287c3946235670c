"""Scripted expert for T3 Board Tilting.

Plan (times in seconds of the 20 s clip, all scaled by the episode's timing jitter):
1. 0 - 3.0   Vega1 drives to its working spot at the board's +x end; both robots bring one hand
             (G1 left, Vega1 right) to a pre-grasp 10 cm outside the board's far (+y) corner.
2. 3.0 - 5.0 Both hands slide in over the overhanging board end, fingers above and below it.
3. 5.0 - 6.0 Both grippers close.
4. 6.0 - 12  Together they lift the far edge along the same arc: the board turns about the
             table's -y edge, up to TILT_DEG; the items slide off into the bin.
5. 12 - 15   Hold the tilt while the last items slide.
6. 15 - 18.5 Lower the board back onto the table, then open.

Coordination is by a shared clock: both hands follow the same tilt angle at every step. The
board's pose at reset is privileged information the expert reads from the simulator (as ACT's
scripted experts do); the hands then follow the planned arc in closed form.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from duet_envs.robots.g1 import G1
from duet_envs.robots.vega1 import VEGA1
from duet_envs.tasks import board_tilting as T
from duet_policies.experts.common import LeadCompensator, drive_base, phase, rot_z, to_root
from duet_envs.robots.ik import ArmIK


@dataclasses.dataclass
class BoardTiltingPlan:
    """Expert parameters. Times are seconds from the start of the episode."""

    reach_end: float = 3.0
    approach_end: float = 5.0
    close_end: float = 6.0
    tilt_end: float = 12.0
    hold_end: float = 15.0
    lower_end: float = 18.0
    release_end: float = 18.5
    tilt_deg: float = T.TILT_DEG
    pregrasp_back: float = T.PREGRASP_BACK  # m, how far outside the board end the hands wait
    # m, grasp site inside the board end, per robot: Vega1's palm sits closer behind its fingers
    # (deeper and it pushes the board's end panel, which then pitches in the pinch).
    grasp_depth: dict = dataclasses.field(default_factory=lambda: {"g1": 0.03, "vega1": 0.02})
    grasp_inset: float = T.GRASP_INSET  # m, grasp site inside the board's far edge


class BoardTiltingExpert:
    def __init__(self, task: str = "BoardTilting", plan: BoardTiltingPlan | None = None):
        self.plan = plan or BoardTiltingPlan()
        g1_frozen = ("waist_roll", "waist_pitch")
        vega_frozen = tuple(j for j in VEGA1.joints if j not in VEGA1.arm_joints)
        self.ik = {"g1": ArmIK(G1, frozen=g1_frozen), "vega1": ArmIK(VEGA1, frozen=vega_frozen)}
        self.hand = {name: G1.grippers.index(side) if name == "g1" else VEGA1.grippers.index(side)
                     for name, side in T.GRASP_HAND.items()}  # G1 left hand, Vega1 right hand
        self.env = None

    def reset(self, *, env, seed=None) -> None:
        self.env = env
        self.dt = env.dt
        self.t = 0.0
        d = env.data
        board = d.body("board")
        board_pos = board.xpos.copy()
        board_rot = board.xmat.reshape(3, 3).copy()
        p = self.plan
        grasps = {name: T.corner_grasps(board_pos, board_rot, depth, p.grasp_inset)[name]
                  for name, depth in p.grasp_depth.items()}
        self.grasp_world = {name: pos for name, (pos, _) in grasps.items()}
        self.grasp_rot = {name: rot for name, (_, rot) in grasps.items()}
        self.approach = {name: self.grasp_rot[name][:, 0] for name in self.grasp_rot}
        self.pivot, self.axis = T.tilt_hinge(board_pos, board_rot)
        for name, ik in self.ik.items():
            ik.reset(env.proprioception(name)[f"{name}_qpos"])
        self.lead = LeadCompensator(self.dt)
        self.lead.reset(env.proprioception("vega1")["vega1_qpos"])

    def _hand_target(self, name: str, t: float) -> tuple[np.ndarray, np.ndarray]:
        p = self.plan
        grasp, rot = self.grasp_world[name], self.grasp_rot[name]
        out = 1.0 - phase(t, p.reach_end, p.approach_end)
        pos = grasp - self.approach[name] * p.pregrasp_back * out
        angle = np.radians(p.tilt_deg) * (phase(t, p.close_end, p.tilt_end) - phase(t, p.hold_end, p.lower_end))
        return T.tilted(self.pivot, self.axis, angle, pos, rot)

    def __call__(self, observation) -> np.ndarray:
        env, p, t = self.env, self.plan, self.t
        action = np.zeros(env.action_space.shape)
        parts = env.layout.split(action)
        grasp = phase(t, p.approach_end, p.close_end) * (1.0 - phase(t, p.lower_end, p.release_end))
        for name, ik in self.ik.items():
            root_pos, root_rot = env.root_pose(name)
            if name == "vega1":
                # Plan in the working spot's frame while driving: the hand then arrives with the base.
                goal = T.VEGA1_WORK
                root_pos = np.array([goal.x, goal.y, root_pos[2]])
                root_rot = rot_z(goal.yaw)
            pos, rot = self._hand_target(name, t)
            ik.set_target(self.hand[name], *to_root(root_pos, root_rot, pos, rot))
            q = ik.solve(self.dt, iterations=2)
            parts[name]["joints"][:] = self.lead(q) if name == "vega1" else q
            parts[name]["grasp"][self.hand[name]] = grasp
        parts["vega1"]["base"][:] = drive_base(observation["vega1_base"], (T.VEGA1_WORK.x, T.VEGA1_WORK.y),
                                               T.VEGA1_WORK.yaw, VEGA1.base_velocity_limits)
        self.t += self.dt
        return action

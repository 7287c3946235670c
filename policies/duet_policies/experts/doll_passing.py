"""Scripted expert for T4 Doll Passing.

Plan (times in seconds of the 30 s clip):
1. 0 - 3.0    Vega1 drives up to the stool, facing the doll's left side; its left hand goes above
              a pre-grasp 12 cm out from the doll's hips.
2. 3.0 - 6.0  The hand comes down to the hips' height and slides in, pads either side of the hips.
3. 6.0 - 7.0  Vega1 closes; 7.0 - 8.5 it lifts the doll 17.5 cm (the legs swing down to hang).
4. 8.5 - 13   Vega1 drives about 0.5 m sideways to face G1, holding the doll out at the handover
              point, 0.42 m in front of G1's pelvis. From 10 s G1's left hand reaches a pre-grasp 13 cm short of
              the doll's chest.
5. 13 - 15    G1's hand slides in along the doll's actual pose (read from the simulator as it is
              then); 15 - 16 G1 closes.
6. 16 - 16.8  Vega1 opens (the release); 16.8 - 18.5 it draws its hand straight back out, then
              returns it to its start posture while G1 draws the doll in toward its chest.

Coordination is by a shared clock, with the capture keyed to where the doll really is: the doll's
pose at reset and at the start of G1's approach is privileged information the expert reads from
the simulator (as ACT's scripted experts do). Vega1's hand targets are planned in the frame of the
base pose it is driving to, so the hand arrives with the base; once the base is near that pose,
they move into the frame of the base where it actually stands, so that a base a few centimetres
off its spot (DART's noise on the base) still puts the hand where the plan does in the world.
Each hand motion runs from the previous target to the next along a minimum-jerk profile
(positions straight, rotations slerped).
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import mujoco
import numpy as np

from duet_envs.robots.ik import ArmIK
from duet_envs.robots.g1 import G1
from duet_envs.robots.vega1 import BASE_HEIGHT, VEGA1
from duet_envs.tasks import doll_passing as T
from duet_envs.tasks.base import RootPose
from duet_policies.experts.common import LeadCompensator, drive_base, phase, rot_z, to_root

Pose = tuple[np.ndarray, np.ndarray]  # position (m) and rotation matrix, in a robot's root frame


@dataclasses.dataclass
class DollPassingPlan:
    """Expert parameters. Times are seconds from the start of the episode; lengths in metres."""

    reach_end: float = 3.0
    lower_end: float = 4.5
    approach_end: float = 6.0
    close_end: float = 7.0
    lift_end: float = 8.5
    g1_reach_start: float = 10.0
    g1_reach_end: float = 13.0
    g1_approach_end: float = 15.0
    g1_close_end: float = 16.0
    release_end: float = 16.8
    withdraw_end: float = 18.5
    retreat_end: float = 21.0
    # Vega1's grasp site in its base frame at pickup and at the handover: in front of the left
    # shoulder, where the arm reaches a horizontal grasp with room to spare.
    vega1_reach: tuple[float, float] = (0.46, 0.12)
    pregrasp_back: float = 0.12   # hand's wait before sliding in, along its approach
    pregrasp_up: float = 0.10     # and above that, so the hand comes down beside the doll
    lift: float = 0.175           # torso centre from its rest height to the handover height
    withdraw: float = 0.14        # Vega1's hand back out along its approach after the release
    handover_in_g1: tuple[float, float] = (0.42, 0.0)  # doll's torso centre, G1's pelvis frame
    g1_pregrasp_back: float = 0.13
    g1_draw_in: float = 0.10      # G1 brings the doll this far toward itself once it holds it
    # Grasp sites in the doll's frame: Vega1 at the hips from the doll's left, G1 at the chest
    # from its right, 1 cm short of centre so that the palm (2.5 cm behind the site) stays 5 mm
    # clear of the 6 cm wide torso's side.
    vega1_grasp_point: tuple[float, float, float] = (0.0, 0.01, -0.03)
    g1_grasp_point: tuple[float, float, float] = (0.0, -0.01, 0.035)
    # Each pad closes to this far inside the torso's face (m). A pinch with both fingers at their
    # force limit holds the doll anywhere along the closing axis, so it drifts in the hand; a set
    # squeeze (10 N per pad on Vega1, 8 N on G1, well under the limits) keeps it centred.
    squeeze: float = 0.004
    # Vega1's hand targets follow the base's actual pose fully within compensate_near of its
    # planned spot, not at all beyond compensate_far (m): see DollPassingExpert._on_actual_base.
    compensate_near: float = 0.05
    compensate_far: float = 0.15


@dataclasses.dataclass
class Segment:
    """A hand motion from the previous target to `target()` (evaluated when the motion starts)."""

    start: float
    end: float
    target: Callable[[], Pose]


def interpolate(a: Pose, b: Pose, s: float) -> Pose:
    """The pose a fraction `s` of the way from `a` to `b`: positions straight, rotations slerped."""
    qa, qb, q, dq = np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4)
    mujoco.mju_mat2Quat(qa, a[1].ravel())
    mujoco.mju_mat2Quat(qb, b[1].ravel())
    mujoco.mju_subQuat(dq[:3], qb, qa)  # rotation vector taking a to b, in a's frame
    q[:] = qa
    mujoco.mju_quatIntegrate(q, dq[:3], s)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, q)
    return (1.0 - s) * a[0] + s * b[0], rot.reshape(3, 3)


def vega1_site_rotation(doll_rot: np.ndarray) -> np.ndarray:
    """Vega1's grasp-site axes for a grasp from the doll's left: approach -y, closing +x (doll)."""
    x, y, z = doll_rot.T
    return np.stack([-y, -z, x], axis=1)


def g1_site_rotation(doll_rot: np.ndarray) -> np.ndarray:
    """G1's grasp-site axes for a grasp from the doll's right: approach +y, closing -x (doll).
    Of the two closing senses this one leaves G1's waist and left wrist pitch nearly straight."""
    x, y, z = doll_rot.T
    return np.stack([y, -z, -x], axis=1)


class DollPassingExpert:
    def __init__(self, task: str = "DollPassing", plan: DollPassingPlan | None = None):
        self.plan = plan or DollPassingPlan()
        g1_frozen = ("waist_roll", "waist_pitch")
        vega_frozen = tuple(j for j in VEGA1.joints if j not in VEGA1.arm_joints)
        self.ik = {"g1": ArmIK(G1, frozen=g1_frozen), "vega1": ArmIK(VEGA1, frozen=vega_frozen)}
        self.hand = {"g1": 0, "vega1": 0}  # both left hands
        # The grasp command that closes each gripper to the plan's squeeze on the torso.
        q_squeezed = T.TORSO_HALF[0] - self.plan.squeeze
        self.closed = {r.name: (r.gripper.q_open - q_squeezed) / (r.gripper.q_open - r.gripper.q_close)
                       for r in (G1, VEGA1)}
        self.env = None

    # ------------------------------------------------------------------ planning
    def _vega1_base_for(self, doll_pos: np.ndarray, doll_rot: np.ndarray) -> RootPose:
        """The base pose that puts Vega1's grasp site at the plan's reach, facing the approach."""
        approach = -doll_rot[:, 1]
        yaw = float(np.arctan2(approach[1], approach[0]))
        site = doll_pos + doll_rot @ np.array(self.plan.vega1_grasp_point)
        x, y = site[:2] - rot_z(yaw)[:2, :2] @ np.array(self.plan.vega1_reach)
        return RootPose(float(x), float(y), yaw)

    def reset(self, *, env, seed=None) -> None:
        self.env = env
        self.dt = env.dt
        self.t = 0.0
        p = self.plan
        d = env.data
        doll_pos = d.body("doll").xpos.copy()
        doll_rot = d.body("doll").xmat.reshape(3, 3).copy()
        self.pickup_base = self._vega1_base_for(doll_pos, doll_rot)
        # The handover: the doll upright at the handover point, its left side toward Vega1.
        g1_pos, g1_rot = env.root_pose("g1")
        g1_yaw = float(np.arctan2(g1_rot[1, 0], g1_rot[0, 0]))
        hx, hy = p.handover_in_g1
        present_pos = g1_pos + g1_rot @ np.array([hx, hy, 0.0])
        present_pos[2] = T.DOLL_REST_Z + p.lift
        self.present_rot = rot_z(g1_yaw + T.DOLL_NOMINAL_YAW)
        self.present_pos = present_pos
        self.handover_base = self._vega1_base_for(present_pos, self.present_rot)

        # Vega1's targets, in the frame of the base pose it is at or driving to. Both base poses
        # put the grasp at the same place relative to the base, so the arm holds still in transit.
        site_z = float((doll_pos + doll_rot @ np.array(p.vega1_grasp_point))[2]) - BASE_HEIGHT
        grasp = np.array([*p.vega1_reach, site_z])
        rot = rot_z(self.pickup_base.yaw).T @ vega1_site_rotation(doll_rot)
        up, back = np.array([0.0, 0.0, 1.0]), np.array([-1.0, 0.0, 0.0])
        for name, ik in self.ik.items():
            ik.reset(env.proprioception(name)[f"{name}_qpos"])
        vega_home = self.ik["vega1"].hand_pose(self.hand["vega1"])
        lifted = grasp + up * p.lift
        self.segments = {
            "vega1": [
                Segment(0.0, p.reach_end, lambda: (grasp + back * p.pregrasp_back + up * p.pregrasp_up, rot)),
                Segment(p.reach_end, p.lower_end, lambda: (grasp + back * p.pregrasp_back, rot)),
                Segment(p.lower_end, p.approach_end, lambda: (grasp, rot)),
                Segment(p.close_end, p.lift_end, lambda: (lifted, rot)),
                Segment(p.release_end, p.withdraw_end, lambda: (lifted + back * p.withdraw, rot)),
                Segment(p.withdraw_end, p.retreat_end, lambda: vega_home),
            ],
            "g1": [
                Segment(p.g1_reach_start, p.g1_reach_end,
                        lambda: self._g1_grasp(self.present_pos, self.present_rot, p.g1_pregrasp_back)),
                Segment(p.g1_reach_end, p.g1_approach_end, lambda: self._g1_grasp(*self._doll_pose(), 0.0)),
                Segment(p.withdraw_end, p.retreat_end, self._g1_draw_in),
            ],
        }
        self.current = {name: ik.hand_pose(self.hand[name]) for name, ik in self.ik.items()}
        self.segment_index = {name: -1 for name in self.ik}
        self.start_pose = dict(self.current)
        self.goal_pose: dict[str, Pose] = dict(self.current)
        self.lead = LeadCompensator(self.dt)
        self.lead.reset(env.proprioception("vega1")["vega1_qpos"])

    def _doll_pose(self) -> Pose:
        body = self.env.data.body("doll")
        return body.xpos.copy(), body.xmat.reshape(3, 3).copy()

    def _g1_grasp(self, doll_pos: np.ndarray, doll_rot: np.ndarray, back: float) -> Pose:
        """G1's grasp-site pose (pelvis frame) on the doll's chest, `back` metres short along the approach."""
        site = doll_pos + doll_rot @ np.array(self.plan.g1_grasp_point) - doll_rot[:, 1] * back
        return to_root(*self.env.root_pose("g1"), site, g1_site_rotation(doll_rot))

    def _g1_draw_in(self) -> Pose:
        pos, rot = self.start_pose["g1"]
        toward = -rot[:, 0] * self.plan.g1_draw_in
        return pos + toward, rot

    def _hand_target(self, name: str, t: float) -> Pose:
        segments = self.segments[name]
        index = max((i for i, s in enumerate(segments) if s.start <= t), default=-1)
        if index < 0:
            return self.current[name]
        if index != self.segment_index[name]:
            self.segment_index[name] = index
            self.start_pose[name] = self.current[name]
            self.goal_pose[name] = segments[index].target()
        seg = segments[index]
        return interpolate(self.start_pose[name], self.goal_pose[name], phase(t, seg.start, seg.end))

    def _on_actual_base(self, target: Pose, planned: RootPose, base_obs: np.ndarray) -> Pose:
        """Vega1's hand target (planned base frame) moved into the frame of the base where it
        stands, near the planned pose: the hand goes where the plan puts it in the world, so a
        base a few centimetres off its spot (DART's noise on the base) still grasps and hands
        over. The correction fades in from `compensate_far` to `compensate_near` of the spot, so
        that in transit the arm holds still in the base's frame, as planned."""
        p = self.plan
        x, y, yaw = base_obs[:3]
        off = np.array([planned.x - x, planned.y - y])
        w = 1.0 - phase(float(np.hypot(*off)), p.compensate_near, p.compensate_far)
        if w <= 0.0:
            return target
        dyaw = w * ((planned.yaw - yaw + np.pi) % (2 * np.pi) - np.pi)
        d = w * (rot_z(-yaw)[:2, :2] @ off)  # planned origin in the actual base frame
        turn = rot_z(dyaw)
        pos, rot = target
        return turn @ pos + np.array([d[0], d[1], 0.0]), turn @ rot

    # ------------------------------------------------------------------ acting
    def __call__(self, observation) -> np.ndarray:
        env, p, t = self.env, self.plan, self.t
        action = np.zeros(env.action_space.shape)
        parts = env.layout.split(action)
        base_goal = self.pickup_base if t < p.lift_end else self.handover_base
        grasp = {
            "vega1": self.closed["vega1"] * phase(t, p.approach_end, p.close_end)
            * (1.0 - phase(t, p.g1_close_end, p.release_end)),
            "g1": self.closed["g1"] * phase(t, p.g1_approach_end, p.g1_close_end),
        }
        for name, ik in self.ik.items():
            self.current[name] = self._hand_target(name, t)
            target = self.current[name]
            if name == "vega1":
                target = self._on_actual_base(target, base_goal, observation["vega1_base"])
            ik.set_target(self.hand[name], *target)
            q = ik.solve(self.dt, iterations=2)
            parts[name]["joints"][:] = self.lead(q) if name == "vega1" else q
            parts[name]["grasp"][self.hand[name]] = grasp[name]
        parts["vega1"]["base"][:] = drive_base(observation["vega1_base"], (base_goal.x, base_goal.y),
                                               base_goal.yaw, VEGA1.base_velocity_limits)
        self.t += self.dt
        return action

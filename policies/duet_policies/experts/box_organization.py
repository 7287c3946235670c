"""Scripted expert for T2 Box Organization.

Plan (times in seconds of the 60 s clip):
G1
1. 0 - 2.0    Close both hands into fists; the sweeping hand (`sweep_hand`: the left, pushing the
              object to +y, wherever it lies, so that the demonstrations show one way to do it)
              rises above the table's edge.
2. 2.0 - 7.0  It goes over the object's inner side and down, the palm 8 mm above the table.
3. 7.0 - 11   It sweeps the object sideways, out of the workspace region.
4. 11 - 14.5  It backs off, withdraws toward G1 and waits, with the other hand, in front of the chest.
5. 29.5 - 37  Both fists go behind the box's near face, one either side of its centre, and push
              it `nudge_margin` past the boundary line into the region.
6. 37 - 40.5  They back off and return to the chest.
Vega1
1. 0 - 5.5    The base drives to its grasp spot facing the box's tabs; the hands go to a
              pre-grasp 10 cm outside the tabs, fingers open above and below them.
2. 5.5 - 8.5  The hands slide over the tabs and close.
3. 8.5 - 12   Lift the box clear of the stand and of G1's object, and hold.
4. 12 - 20.5  Carry: the base strafes to the table and rolls in; the hands hold still in its frame.
5. 20.5 - 25.5 Set the box down with its near face `place_overshoot` (randomised) past the
              boundary line, the paper's "perception boundary", and open.
6. 25.5 - 29.5 Withdraw the hands along the tabs, then tuck them up.

Coordination is by a shared clock. The object's and the box's poses are privileged
information the expert reads from the simulator (as ACT's scripted experts do): the sweep and the
pick are planned at reset, the set-down when the box is in the hands (from where the box sits in
them), the nudge from where the box came to rest. Hands follow minimum-jerk paths between
keyframes; Vega1's hand keyframes are in its planned base frame, so they ride along while the base
drives and stay put in the world while it stands. The set-down spot is drawn from a generator
seeded with `reset`'s seed.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from duet_envs.robots.ik import ArmIK
from duet_envs.robots.g1 import G1
from duet_envs.robots.vega1 import VEGA1
from duet_envs.tasks import box_organization as T
from duet_policies.experts.common import LeadCompensator, axis_angle, drive_base, phase, rot_z, to_root

G1_PALM_HALF_SIDE = G1.gripper.palm_half[1]  # m: G1's palm box half-width
G1_PALM_BEHIND_SITE = G1.gripper.site_ahead_of_palm  # m: the palm's centre behind the grasp site
# The pads' tips lie half a finger ahead of the grasp site.
G1_FINGERTIP = G1.gripper.finger_length / 2
VEGA1_FINGER_HALF = VEGA1.gripper.finger_length / 2
# Vega1 grasp site facing -x with fingers above and below: site axes in the box's frame are
# approach -x, side +y, closing -z.
VEGA1_GRIP_ROT = np.diag([-1.0, 1.0, -1.0])


def _rotation_log(rot: np.ndarray) -> tuple[np.ndarray, float]:
    """Unit axis and angle (rad, 0 .. pi) of a rotation matrix."""
    skew = np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
    cos = (np.trace(rot) - 1.0) / 2.0
    angle = float(np.arctan2(np.linalg.norm(skew) / 2.0, cos))
    if angle < 1e-9:
        return np.array([0.0, 0.0, 1.0]), 0.0
    if angle > np.pi - 1e-3:
        # Near a half turn the skew part vanishes: the axis is the column of R + I with the most norm.
        sym = rot + np.eye(3)
        axis = sym[:, np.argmax(np.linalg.norm(sym, axis=0))]
        return axis / np.linalg.norm(axis), angle
    return skew / np.linalg.norm(skew), angle


class Track:
    """A path through keyframes (time s, position, optional rotation matrix), minimum-jerk between
    consecutive keyframes and held before the first and after the last. Rotations turn about one
    fixed axis per segment."""

    def __init__(self, t: float, pos, rot=None):
        self.keys = [(float(t), np.array(pos, float), None if rot is None else np.array(rot, float))]

    def to(self, t: float, pos=None, rot=None) -> "Track":
        """Append a keyframe at `t`; a position or rotation left out stays as it was."""
        _, p, r = self.keys[-1]
        self.keys.append((float(t), p if pos is None else np.array(pos, float),
                          r if rot is None else np.array(rot, float)))
        return self

    @property
    def last(self) -> tuple[np.ndarray, np.ndarray | None]:
        return self.keys[-1][1], self.keys[-1][2]

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray | None]:
        for (ta, pa, ra), (tb, pb, rb) in zip(self.keys, self.keys[1:]):
            if t < tb:
                u = phase(t, ta, tb)
                if ra is None:
                    return pa + u * (pb - pa), None
                axis, angle = _rotation_log(ra.T @ rb)
                return pa + u * (pb - pa), ra @ axis_angle(axis, u * angle)
        return self.last


@dataclasses.dataclass
class BoxOrganizationPlan:
    """Expert parameters. Times are seconds from the start of the episode; lengths in metres."""

    # G1's sweep. sweep_hand: "left" (pushes the object to +y), "right" (to -y), or "nearer" (the
    # hand on the side of the region's nearer edge).
    sweep_hand: str = "left"
    raise_end: float = 2.0
    sweep_reach_end: float = 4.5
    sweep_lower_end: float = 6.0
    sweep_contact_end: float = 7.0
    sweep_end: float = 11.0
    sweep_release_end: float = 11.5
    sweep_withdraw_end: float = 13.0
    ready_end: float = 14.5
    # Vega1's pick, carry and set-down.
    drive_end: float = 4.0
    pregrasp_end: float = 5.5
    grasp_in_end: float = 7.5
    close_end: float = 8.5
    lift_end: float = 11.0
    carry_start: float = 12.0
    transfer_end: float = 18.0
    approach_end: float = 20.5
    lower_end: float = 23.0
    set_down_end: float = 24.5
    open_end: float = 25.5
    withdraw_end: float = 27.5
    tuck_end: float = 29.5
    # G1's nudge.
    nudge_start: float = 29.5
    nudge_reach_end: float = 32.0
    nudge_lower_end: float = 33.5
    nudge_end: float = 37.0
    nudge_back_end: float = 38.0
    nudge_ready_end: float = 40.5
    # Geometry.
    push_height: float = 0.82     # grasp site height of G1's pushes: palm 8 mm above the table
    hover_height: float = 0.92    # G1 hands travelling above the table
    ready: tuple[float, float, float] = (0.03, 0.22, 0.16)  # G1 hands waiting, pelvis frame (y mirrored)
    sweep_clearance: float = 0.02  # gap between palm and object before the sweep
    sweep_to_y: float = 0.27      # |y| the object's centre is swept to (world)
    sweep_backoff: float = 0.015  # the palm steps off the swept object before withdrawing
    withdraw_x: float = 0.12      # G1's sweeping hand withdraws to this far ahead of the pelvis
    tip_gap: float = 0.005        # Vega1's fingertips stop this short of the box's face
    pregrasp_back: float = 0.10   # Vega1's hands wait this far outside the tabs
    grasp_reach: float = 0.45     # Vega1 grasp site ahead of the base origin at the stand
    place_reach: float = 0.47     # ... and at the table
    carry_clearance: float = 0.28  # the box's bottom above the stand's top while carried
    transfer_back: float = 0.10   # Vega1 strafes to the table this far behind its placing spot
    set_down_hover: float = 0.02  # the box's bottom above the table before the last, slow descent
    set_down_press: float = 0.004  # hands aim this far below contact, so the box lands
    hand_withdraw: float = 0.12   # Vega1's hands slide back off the tabs this far
    # Vega1's hands after placing: x, y (mirrored) in the base frame, height above the floor.
    tuck: tuple[float, float, float] = (0.30, 0.18, 0.90)
    # The box's near face past the line: it lands up to 3 mm short of its target, and should still
    # be past the line so that G1's nudge is needed.
    place_overshoot: tuple[float, float] = (0.01, 0.04)
    place_y: tuple[float, float] = (-0.02, 0.02)  # the box's centre y on the table (world)
    nudge_spread: float = 0.06    # G1's fists either side of the box's centre
    nudge_back: float = 0.06      # G1's fists start this far behind the box's near face
    nudge_margin: float = 0.03    # the box's near face ends this far inside the line


class BoxOrganizationExpert:
    def __init__(self, task: str = "BoxOrganization", plan: BoxOrganizationPlan | None = None):
        self.plan = plan or BoxOrganizationPlan()
        g1_frozen = ("waist_roll",)
        vega_frozen = tuple(j for j in VEGA1.joints if j not in VEGA1.arm_joints)
        self.ik = {"g1": ArmIK(G1, frozen=g1_frozen), "vega1": ArmIK(VEGA1, frozen=vega_frozen)}
        self.env = None

    # ------------------------------------------------------------------ planning
    def reset(self, *, env, seed=None) -> None:
        self.env = env
        self.dt = env.dt
        self.t = 0.0
        self.rng = np.random.default_rng(seed)
        for name, ik in self.ik.items():
            ik.reset(env.proprioception(name)[f"{name}_qpos"])
        self.lead = LeadCompensator(self.dt)
        self.lead.reset(env.proprioception("vega1")["vega1_qpos"])
        self.base_lead = LeadCompensator(self.dt)
        self.base_lead.reset(np.zeros(3))
        self.set_down_planned = False
        self.nudge_planned = False
        self._plan_g1_sweep()
        self._plan_vega1_pick()

    def _plan_g1_sweep(self) -> None:
        p, d = self.plan, self.env.data
        root_pos, root_rot = self.env.root_pose("g1")
        fist = root_rot  # grasp site axes = pelvis axes: approach forward, fingers above and below
        obj = d.body("object").xpos.copy()
        # Which hand sweeps, and toward which side edge of the region: the left hand pushes to +y.
        s = T.sweep_sign(p.sweep_hand, obj[1])
        self.sweep_hand = 0 if s > 0 else 1
        yaw = np.arctan2(d.body("object").xmat[3], d.body("object").xmat[0])
        reach_y = T.OBJECT_HALF[0] * (abs(np.cos(yaw)) + abs(np.sin(yaw))) + G1_PALM_HALF_SIDE
        x = obj[0] + G1_PALM_BEHIND_SITE  # the palm's side centred on the object's
        contact = np.array([x, obj[1] - s * reach_y, p.push_height])
        outside = contact - [0.0, s * p.sweep_clearance, 0.0]
        swept = np.array([x, s * (p.sweep_to_y - T.OBJECT_HALF[1] - G1_PALM_HALF_SIDE), p.push_height])
        self.g1_tracks = []
        for hand in range(2):
            start_pos, start_rot = self.ik["g1"].hand_pose(hand)
            track = Track(0.0, root_pos + root_rot @ start_pos, root_rot @ start_rot)
            ready = self._g1_ready(hand)
            if hand == self.sweep_hand:
                backed = swept - [0.0, s * p.sweep_backoff, 0.0]
                withdrawn = np.array([root_pos[0] + p.withdraw_x, backed[1], p.push_height])
                (track.to(p.raise_end, ready, fist)
                 .to(p.sweep_reach_end, [*outside[:2], p.hover_height])
                 .to(p.sweep_lower_end, outside)
                 .to(p.sweep_contact_end, contact)
                 .to(p.sweep_end, swept)
                 .to(p.sweep_release_end, backed)
                 .to(p.sweep_withdraw_end, withdrawn)
                 .to(p.ready_end, ready))
            else:
                track.to(p.sweep_withdraw_end).to(p.ready_end, ready, fist)
            self.g1_tracks.append(track)

    def _g1_ready(self, hand: int) -> np.ndarray:
        root_pos, root_rot = self.env.root_pose("g1")
        x, y, z = self.plan.ready
        return root_pos + root_rot @ np.array([x, y if hand == 0 else -y, z])

    def _plan_g1_nudge(self) -> None:
        """Push the box's near face from where it rests to `nudge_margin` inside the boundary line."""
        p, d = self.plan, self.env.data
        task = self.env.task
        corners = np.concatenate([T.box_corners(self.env.model, d, g) for g in task.box_geoms])
        near_x = corners[:, 0].min()
        box_y = d.body("box").xpos[1]
        target_x = T.REGION_LOW[0] + p.nudge_margin - G1_FINGERTIP
        contact_x = near_x - G1_FINGERTIP
        for hand, track in enumerate(self.g1_tracks):
            y = box_y + (p.nudge_spread if hand == 0 else -p.nudge_spread)
            behind = np.array([contact_x - p.nudge_back, y, p.push_height])
            pushed = np.array([max(target_x, contact_x), y, p.push_height])
            (track.to(p.nudge_start)
             .to(p.nudge_reach_end, [*behind[:2], p.hover_height])
             .to(p.nudge_lower_end, behind)
             .to(p.nudge_end, pushed)
             .to(p.nudge_back_end, pushed - [p.nudge_back, 0.0, 0.0])
             .to(p.nudge_ready_end, self._g1_ready(hand)))

    def _plan_vega1_pick(self) -> None:
        p, env, d = self.plan, self.env, self.env.data
        box_pos = d.body("box").xpos.copy()
        box_rot = d.body("box").xmat.reshape(3, 3).copy()
        box_yaw = float(np.arctan2(box_rot[1, 0], box_rot[0, 0]))
        base = env.proprioception("vega1")["vega1_base"]
        self.base_z = env.root_pose("vega1")[0][2]
        # Facing the tabs (the box's +x face): base yaw = box yaw + pi, unwrapped near the start.
        grasp_yaw = base[2] + (box_yaw + np.pi - base[2] + np.pi) % (2 * np.pi) - np.pi
        place_yaw = base[2] + (np.pi - base[2] + np.pi) % (2 * np.pi) - np.pi
        grip_x = T.BOX_HALF[0] + p.tip_gap + VEGA1_FINGER_HALF
        grips = [np.array([grip_x, tab[1], tab[2]]) for tab in T.TAB_CENTERS]
        grasp_xy = (box_pos + box_rot @ [grip_x + p.grasp_reach, 0.0, 0.0])[:2]
        self.grasp_base = np.array([*grasp_xy, grasp_yaw])

        overshoot = self.rng.uniform(*p.place_overshoot)
        place_y = self.rng.uniform(*p.place_y)
        self.box_target = np.array([T.REGION_LOW[0] - overshoot + T.BOX_HALF[0], place_y,
                                    T.TABLE_TOP_Z + T.BOX_HALF[2] - p.set_down_press])
        self.place_base = np.array([self.box_target[0] + grip_x + p.place_reach, place_y, place_yaw])
        transfer = self.place_base + [p.transfer_back, 0.0, 0.0]
        self.base_track = (Track(0.0, base[:3]).to(p.drive_end, self.grasp_base)
                           .to(p.carry_start).to(p.transfer_end, transfer).to(p.approach_end, self.place_base))

        # Each hand takes the tab on its side of the base: the left hand the one at base +y.
        base_rot = self._base_frame(self.grasp_base)[1]
        self.vega1_tracks = []
        for hand in range(2):
            side = 1.0 if hand == 0 else -1.0
            tab = max(grips, key=lambda g: side * (base_rot.T @ (box_rot @ g))[1])
            grip_pos = box_pos + box_rot @ tab
            grip_rot = box_rot @ VEGA1_GRIP_ROT
            pre = grip_pos + box_rot @ [p.pregrasp_back, 0.0, 0.0]
            lifted = grip_pos + [0.0, 0.0, p.carry_clearance]
            start_pos, start_rot = self.ik["vega1"].hand_pose(hand)
            track = (Track(0.0, start_pos, start_rot)
                     .to(p.drive_end, self._in_base(self.grasp_base, pre), base_rot.T @ grip_rot)
                     .to(p.pregrasp_end)
                     .to(p.grasp_in_end, self._in_base(self.grasp_base, grip_pos))
                     .to(p.close_end)
                     .to(p.lift_end, self._in_base(self.grasp_base, lifted))
                     .to(p.approach_end))
            self.vega1_tracks.append(track)

    def _plan_vega1_set_down(self) -> None:
        """Set-down keyframes from where the box sits in the hands now (the hands' commanded poses
        in the box's frame), so that the box, not the hands, lands on target."""
        p, d = self.plan, self.env.data
        box_pos = d.body("box").xpos.copy()
        box_rot = d.body("box").xmat.reshape(3, 3)
        base_pos, base_rot = self._base_frame(self.base_track(self.t)[0])
        place_rot = self._base_frame(self.place_base)[1]
        for hand, track in enumerate(self.vega1_tracks):
            pos, rot = track(self.t)
            world_pos, world_rot = base_pos + base_rot @ pos, base_rot @ rot
            in_box_pos, in_box_rot = box_rot.T @ (world_pos - box_pos), box_rot.T @ world_rot
            # The box lands square to the line: its axes along the world's.
            down = self.box_target + in_box_pos
            hover = down + [0.0, 0.0, p.set_down_hover + p.set_down_press]
            # Straight back first: rising under the tab, the lower finger would lift and drag the box.
            back = down + [p.hand_withdraw, 0.0, 0.0]
            side = 1.0 if hand == 0 else -1.0
            tuck = np.array([p.tuck[0], side * p.tuck[1], p.tuck[2] - self.base_z])
            (track.to(p.lower_end, self._in_base(self.place_base, hover), place_rot.T @ in_box_rot)
             .to(p.set_down_end, self._in_base(self.place_base, down))
             .to(p.open_end)
             .to(p.withdraw_end, self._in_base(self.place_base, back))
             .to(p.tuck_end, tuck))

    def _base_frame(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation of Vega1's base frame at base pose (x, y, yaw)."""
        return np.array([pose[0], pose[1], self.base_z]), rot_z(pose[2])

    def _in_base(self, pose: np.ndarray, world_pos: np.ndarray) -> np.ndarray:
        """A world point in Vega1's base frame at base pose (x, y, yaw)."""
        base_pos, base_rot = self._base_frame(pose)
        return base_rot.T @ (np.asarray(world_pos) - base_pos)

    # ------------------------------------------------------------------ acting
    def __call__(self, observation) -> np.ndarray:
        env, p, t = self.env, self.plan, self.t
        if not self.set_down_planned and t >= p.carry_start:
            self._plan_vega1_set_down()
            self.set_down_planned = True
        if not self.nudge_planned and t >= p.nudge_start:
            self._plan_g1_nudge()
            self.nudge_planned = True
        action = np.zeros(env.action_space.shape)
        parts = env.layout.split(action)

        root_pos, root_rot = env.root_pose("g1")
        ik = self.ik["g1"]
        for hand, track in enumerate(self.g1_tracks):
            ik.set_target(hand, *to_root(root_pos, root_rot, *track(t)))
        parts["g1"]["joints"][:] = ik.solve(self.dt, iterations=2)
        parts["g1"]["grasp"][:] = phase(t, 0.0, p.raise_end)

        # Vega1: keyframes in the planned base frame, solved from where the base actually is.
        planned = self.base_track(t)[0]
        base_pos, base_rot = self._base_frame(planned)
        root_pos, root_rot = env.root_pose("vega1")
        ik = self.ik["vega1"]
        for hand, track in enumerate(self.vega1_tracks):
            pos, rot = track(t)
            ik.set_target(hand, *to_root(root_pos, root_rot, base_pos + base_rot @ pos, base_rot @ rot))
        parts["vega1"]["joints"][:] = self.lead(ik.solve(self.dt, iterations=2))
        closed = phase(t, p.grasp_in_end, p.close_end) * (1.0 - phase(t, p.set_down_end, p.open_end))
        parts["vega1"]["grasp"][:] = closed

        # Base: the planned velocity fed forward (lead-compensated for the command smoothing), plus
        # drive_base's feedback toward the planned pose.
        velocity = (self.base_track(t + self.dt)[0] - planned) / self.dt
        yaw = observation["vega1_base"][2]
        c, s = np.cos(yaw), np.sin(yaw)
        forward = np.array([c * velocity[0] + s * velocity[1], -s * velocity[0] + c * velocity[1], velocity[2]])
        feedback = drive_base(observation["vega1_base"], planned[:2], planned[2], VEGA1.base_velocity_limits)
        limits = np.asarray(VEGA1.base_velocity_limits)
        parts["vega1"]["base"][:] = np.clip(self.base_lead(forward) + feedback, -limits, limits)
        self.t += self.dt
        return action

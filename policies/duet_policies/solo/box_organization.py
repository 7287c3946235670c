"""Single-robot strategies for T2 Box Organization, the other robot holding its reset posture.

- `BoxBulldozer` (Vega1, `duet_policies.solo:vega1` on this task): Vega1 picks and carries the
  box as the expert does, then, instead of setting it down, lowers it to just above the table on
  the far side of G1's object and drives it through the object's place, pushing the object out of
  the workspace region across the boundary line; it then pulls the box back entirely inside the
  region and sets it down there, so that no nudge is needed. It clears the object and places the
  box on most seeds, and scores nothing: the task counts the object as cleared only if G1 cleared
  it, and the box's push is Vega1 interfering (`info["vega1_interfered"]`). Without touching the
  object or G1, Vega1 has no way to move the object (the task file's collaboration note).
- G1 cannot reach the box on its stand: its strongest is its part of the expert
  (`duet_policies.solo.ExpertAlone`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from duet_envs.tasks import box_organization as T
from duet_policies.experts.box_organization import BoxOrganizationExpert, BoxOrganizationPlan


@dataclasses.dataclass
class BulldozePlan(BoxOrganizationPlan):
    """The expert's plan with the set-down replaced by a push (times in s, lengths in m)."""

    lower_end: float = 23.0      # the box hovers beyond the object's +x side
    push_end: float = 27.0       # ... and is driven through it toward G1
    back_end: float = 29.5       # ... then pulled back inside the region
    set_down_end: float = 31.0
    open_end: float = 32.0
    withdraw_end: float = 34.0
    tuck_end: float = 36.0
    nudge_start: float = 59.0    # (G1 holds still; its nudge is never used)
    push_hover: float = 0.01     # the box's bottom above the table while it pushes
    push_gap: float = 0.03       # the box's face starts this far from the object's corner
    push_past: float = 0.08      # the box's near face ends this far past the boundary line
    inside_margin: float = 0.03  # ... and is set down this far inside it


class BoxBulldozer(BoxOrganizationExpert):
    """Vega1 alone clears G1's object with the box it carries, then places the box (module
    docstring)."""

    def __init__(self, task: str = "BoxOrganization"):
        super().__init__(task, plan=BulldozePlan())

    def reset(self, *, env, seed=None) -> None:
        super().reset(env=env, seed=seed)
        self.hold = env.hold_action()
        self.g1_slice = env.layout.agent_slices["g1"]

    def _plan_vega1_set_down(self) -> None:
        p, d = self.plan, self.env.data
        box_pos = d.body("box").xpos.copy()
        box_rot = d.body("box").xmat.reshape(3, 3)
        obj = d.body("object").xpos.copy()
        base_pos, base_rot = self._base_frame(self.base_track(self.t)[0])
        place_rot = self._base_frame(self.place_base)[1]
        y = self.box_target[1]
        z_hover = T.TABLE_TOP_Z + T.BOX_HALF[2] + p.push_hover
        z_down = self.box_target[2]
        # The object's farthest reach toward +x whatever its yaw (half-diagonal), then the gap.
        start_x = obj[0] + np.hypot(T.OBJECT_HALF[0], T.OBJECT_HALF[1]) + p.push_gap + T.BOX_HALF[0]
        push_x = T.REGION_LOW[0] - p.push_past + T.BOX_HALF[0]
        final_x = T.REGION_LOW[0] + p.inside_margin + T.BOX_HALF[0]
        for hand, track in enumerate(self.vega1_tracks):
            pos, rot = track(self.t)
            world_pos, world_rot = base_pos + base_rot @ pos, base_rot @ rot
            in_box_pos, in_box_rot = box_rot.T @ (world_pos - box_pos), box_rot.T @ world_rot
            at = lambda x, z: self._in_base(self.place_base, np.array([x, y, z]) + in_box_pos)  # noqa: E731
            down = np.array([final_x, y, z_down]) + in_box_pos
            back = down + [p.hand_withdraw, 0.0, 0.0]
            side = 1.0 if hand == 0 else -1.0
            tuck = np.array([p.tuck[0], side * p.tuck[1], p.tuck[2] - self.base_z])
            (track.to(p.lower_end, at(start_x, z_hover), place_rot.T @ in_box_rot)
             .to(p.push_end, at(push_x, z_hover))
             .to(p.back_end, at(final_x, z_hover))
             .to(p.set_down_end, at(final_x, z_down))
             .to(p.open_end)
             .to(p.withdraw_end, self._in_base(self.place_base, back))
             .to(p.tuck_end, tuck))

    def __call__(self, observation) -> np.ndarray:
        action = super().__call__(observation)
        action[self.g1_slice] = self.hold[self.g1_slice]
        return action

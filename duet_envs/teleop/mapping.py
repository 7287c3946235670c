"""The paper's controller mapping (appendix "Dual-Operator Interface Mapping", its controller-mapping
table), per robot, on a virtual pair of PICO controllers.

Every input device (two gamepads, the two halves of one keyboard, a recorded input log, a VR pose
stream) is first turned into the state of one operator's PICO controller pair
(`duet_envs.teleop.devices.ControllerState`); this table then turns controller states into robot
and system actions, the same for every device:

| action | G1 operator | Vega1 operator |
|---|---|---|
| Toggle teleoperation (start / pause) | Menu | X |
| Record data | Right Grip + A | Y |
| Reset to initial pose and pause | A + X | A |
| Camera view (zoom in / out) | B | B |
| Close hand | Trigger | Trigger |
| Open hand | Grip | Grip |
| Keep recorded data | Left Grip + X | Left Axis Click |
| Yaw control (wz) | N/A | Left Axis |
| Velocity control (vx, vy) | N/A | Right Axis |

Reading of the table, where the paper leaves it open (and why):
- Buttons act on the tick their chord completes: all of a binding's buttons held, at least one of
  them not held on the previous tick. A grip counts as held above GRIP_HELD (it is analog).
- One system action per operator per tick: when two chords complete together (G1's A + X and
  Left Grip + X share X), the first in PRIORITY fires: reset before keep before record before
  toggle before zoom, so that the safe action wins.
- Trigger and grip are per hand: the left trigger closes the left hand, the right grip opens the
  right hand. The grasp command follows the trigger up (g = max(g, trigger), a continuous
  signal as in the paper) and stays closed when the trigger is released, until the grip opens it
  (g = 0). That is what "Grip: open hand" needs to mean for a hand that stays closed while carrying.
- Vega1's sticks: left axis x -> wz (stick left turns left, +wz), right axis -> (vx, vy) (stick up
  drives forward, stick left drives left), full deflection = the base's velocity limits
  (0.6 m/s, 0.6 m/s, 1.0 rad/s); a radial dead zone of STICK_DEADZONE. The command goes through
  Vega1's actuators, whose filter is the paper's EMA (`duet_envs.robots.vega1`).

Simulation additions (the paper's operators move their hands in VR; a gamepad or keyboard has no
hand tracking, so the hands are jogged, in the robot's root frame):
- Arms: G1's sticks (N/A in the table) jog its hands: left axis the left hand, right axis the right
  hand (stick up = forward, +x; stick left = left, +y), d-pad up / down lifts and lowers both hands
  (z), d-pad left / right turns both hands about the robot's y axis (-, +: a hand hanging down
  tips forward with left, one pointing up with right), or about its x axis while the right axis
  click is held (a click neither column of the table uses), or about its z axis while the
  robot's YAW_MODIFIER is held (left turns the hands to the robot's left; G1's Y and Vega1's
  Menu, buttons that robot's column of the table does not use). Without yaw a hand could not
  square up to an edge that is not parallel to the robot's own axes. Vega1's sticks drive the base as the
  table says; its View button (not a PICO button) switches its sticks to jogging its hands the
  same way and back ("arms" and "drive" layers).
- Speeds at full deflection: JOG_SPEED (m/s) horizontally, LIFT_SPEED (m/s) vertically,
  WRIST_SPEED (rad/s) turning. Otherwise the hands hold their orientation.
- With a pose stream (the paper's VR path, `--device pose-stream`) the hands follow the retargeted
  human instead and the sticks keep their table meaning.
"""

from __future__ import annotations

import dataclasses

# The virtual PICO controller pair, as `ControllerState` names its inputs.
BUTTONS = ("menu", "a", "b", "x", "y", "left_axis_click", "right_axis_click", "view")
ANALOG = ("left_trigger", "right_trigger", "left_grip", "right_grip")
AXES = ("left_axis", "right_axis", "dpad")

SYSTEM_ACTIONS = ("toggle_teleop", "record", "reset", "zoom", "keep")
PRIORITY = ("reset", "keep", "record", "toggle_teleop", "zoom")
GRIP_HELD = 0.5          # grip value above which it counts as a held button (and opens the hand)
STICK_DEADZONE = 0.15    # radial dead zone of the sticks (fraction of full deflection)
JOG_SPEED = 0.25         # m/s of a hand at full stick deflection (simulation addition)
LIFT_SPEED = 0.20        # m/s of the hands with the d-pad held (simulation addition)
WRIST_SPEED = 1.0        # rad/s of the hands' turn with the d-pad held left or right (simulation addition)
YAW_MODIFIER = {"g1": "y", "vega1": "menu"}  # held: the d-pad turns the hands about z (simulation addition)


@dataclasses.dataclass(frozen=True)
class Binding:
    """One row of the table for one robot: `action` fires when the chord `inputs` completes.

    paper: the table's wording for this entry."""

    action: str
    inputs: tuple[str, ...]
    paper: str


G1_BINDINGS = (
    Binding("toggle_teleop", ("menu",), "Menu"),
    Binding("record", ("right_grip", "a"), "Right Grip + A"),
    Binding("reset", ("a", "x"), "A + X"),
    Binding("zoom", ("b",), "B"),
    Binding("keep", ("left_grip", "x"), "Left Grip + X"),
)
VEGA1_BINDINGS = (
    Binding("toggle_teleop", ("x",), "X"),
    Binding("record", ("y",), "Y"),
    Binding("reset", ("a",), "A"),
    Binding("zoom", ("b",), "B"),
    Binding("keep", ("left_axis_click",), "Left Axis Click"),
)
BINDINGS = {"g1": G1_BINDINGS, "vega1": VEGA1_BINDINGS}
# Continuous entries of the table, the same for both robots except the base.
CONTINUOUS = {
    "g1": {"close_hand": "Trigger", "open_hand": "Grip", "yaw": "N/A", "velocity": "N/A"},
    "vega1": {"close_hand": "Trigger", "open_hand": "Grip", "yaw": "Left Axis", "velocity": "Right Axis"},
}


def held(state, name: str) -> bool:
    """Whether input `name` (a button or a grip) counts as held in `state`."""
    if name in ANALOG:
        return state.analog[ANALOG.index(name)] > GRIP_HELD
    return name in state.buttons


def fired(robot: str, previous, current) -> str | None:
    """The system action (or None) that `robot`'s operator fires on this tick."""
    firing = set()
    for b in BINDINGS[robot]:
        now = all(held(current, i) for i in b.inputs)
        before = previous is not None and all(held(previous, i) for i in b.inputs)
        if now and not before:
            firing.add(b.action)
    for action in PRIORITY:
        if action in firing:
            return action
    return None


def deadzone(x: float, y: float) -> tuple[float, float]:
    """A stick's (x, y) with the radial dead zone removed and rescaled to reach 1 at the rim."""
    r = (x * x + y * y) ** 0.5
    if r <= STICK_DEADZONE:
        return 0.0, 0.0
    k = min(1.0, (r - STICK_DEADZONE) / (1.0 - STICK_DEADZONE)) / r
    return x * k, y * k


def base_command(state, limits) -> tuple[float, float, float]:
    """Vega1's (vx, vy, wz) from the sticks: right axis -> (vx, vy), left axis x -> wz.

    Axes are (x right, y up) in [-1, 1]: stick up = forward (+vx), stick left = left (+vy) and
    turning left (+wz)."""
    rx, ry = deadzone(*state.axes[1])
    lx, _ = deadzone(*state.axes[0])
    return (ry * limits[0], -rx * limits[1], -lx * limits[2])


def markdown_table() -> str:
    """The table above, built from the bindings (docs/teleop.md prints it; a test compares)."""
    names = {"toggle_teleop": "Toggle teleoperation (start / pause)", "record": "Record data",
             "reset": "Reset to initial pose and pause", "zoom": "Camera view (zoom in / out)",
             "keep": "Keep recorded data"}
    rows = ["| action | G1 operator | Vega1 operator |", "|---|---|---|"]
    by = {r: {b.action: b.paper for b in BINDINGS[r]} for r in BINDINGS}
    for action in ("toggle_teleop", "record", "reset", "zoom"):
        rows.append(f"| {names[action]} | {by['g1'][action]} | {by['vega1'][action]} |")
    rows.append(f"| Close hand | {CONTINUOUS['g1']['close_hand']} | {CONTINUOUS['vega1']['close_hand']} |")
    rows.append(f"| Open hand | {CONTINUOUS['g1']['open_hand']} | {CONTINUOUS['vega1']['open_hand']} |")
    rows.append(f"| {names['keep']} | {by['g1']['keep']} | {by['vega1']['keep']} |")
    rows.append(f"| Yaw control (wz) | {CONTINUOUS['g1']['yaw']} | {CONTINUOUS['vega1']['yaw']} |")
    rows.append(f"| Velocity control (vx, vy) | {CONTINUOUS['g1']['velocity']} | {CONTINUOUS['vega1']['velocity']} |")
    return "\n".join(rows)

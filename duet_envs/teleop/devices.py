"""Input devices, each turned into one operator's virtual PICO controller pair per tick.

- `GamepadDevice`: one gamepad through pygame's joystick API (SDL 2), one per operator.
- `KeyboardHalf`: one half of a shared keyboard (G1's operator the left half, Vega1's the right).
- `InputLog`: a recorded session's per-tick controller states (and pose-stream keypoints), for
  replay (headless, deterministic) and tests; every live session writes one (`LogWriter`).
- `PoseStream`: per-tick human keypoints (the paper's VR path), with optional controller states.

`ControllerState` is what the mapping (`duet_envs.teleop.mapping`) reads: buttons held, analog
triggers and grips in [0, 1], sticks and d-pad as (x right, y up) in [-1, 1].

pygame is imported only by the live devices (the `teleop` extra); a log replays without it.

Gamepad layout: `XBOX_LAYOUT` is SDL 2's joystick numbering of an Xbox-style pad on Linux (axes 0/1
left stick, 2 left trigger, 3/4 right stick, 5 right trigger, triggers -1 released .. 1 pressed;
buttons A 0, B 1, X 2, Y 3, LB 4, RB 5, Back 6, Start 7, left stick 9, right stick 10; hat 0 the
d-pad). Another pad's numbering goes in a JSON file of the same form (`--gamepad-layout`). The
pad's inputs take the PICO names of the same place: LT/RT the triggers, LB/RB the grips, Start
the Menu button, Back the View button, stick clicks the axis clicks.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from duet_envs.teleop.mapping import ANALOG, BUTTONS

LOG_FORMAT = "duet-teleop-log"
LOG_VERSION = 1


@dataclasses.dataclass(frozen=True)
class ControllerState:
    """One operator's controllers on one tick.

    buttons: names (mapping.BUTTONS) held. analog: (left trigger, right trigger, left grip, right
    grip) in [0, 1]. axes: (left stick, right stick, d-pad), each (x right, y up) in [-1, 1]."""

    buttons: frozenset = frozenset()
    analog: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    axes: tuple[tuple[float, float], ...] = ((0.0, 0.0), (0.0, 0.0), (0.0, 0.0))

    def __post_init__(self):
        unknown = set(self.buttons) - set(BUTTONS)
        if unknown:
            raise ValueError(f"unknown controller buttons {sorted(unknown)}; expected some of {BUTTONS}")
        values = np.asarray(self.analog, float)
        axes = np.asarray(self.axes, float)
        if values.shape != (4,) or axes.shape != (3, 2):
            raise ValueError(f"controller state: analog has shape {values.shape} (expected (4,)), "
                             f"axes {axes.shape} (expected (3, 2))")
        if not (np.isfinite(values).all() and np.isfinite(axes).all()):
            raise ValueError("controller state holds NaN or inf")

    @classmethod
    def make(cls, buttons=(), left_trigger=0.0, right_trigger=0.0, left_grip=0.0, right_grip=0.0,
             left_axis=(0.0, 0.0), right_axis=(0.0, 0.0), dpad=(0.0, 0.0)) -> ControllerState:
        """A state by name, for scripts and tests."""
        return cls(frozenset(buttons), (float(left_trigger), float(right_trigger), float(left_grip), float(right_grip)),
                   (tuple(map(float, left_axis)), tuple(map(float, right_axis)), tuple(map(float, dpad))))

    def to_json(self) -> dict[str, Any]:
        # Floats go through json's repr, which round-trips exactly: a replay sees the same numbers.
        return {"b": sorted(self.buttons), "an": list(self.analog), "ax": [list(a) for a in self.axes]}

    @classmethod
    def from_json(cls, obj: Mapping[str, Any]) -> ControllerState:
        try:
            return cls(frozenset(obj.get("b", ())), tuple(float(v) for v in obj.get("an", (0, 0, 0, 0))),
                       tuple(tuple(float(v) for v in a) for a in obj.get("ax", ((0, 0), (0, 0), (0, 0)))))
        except (TypeError, AttributeError) as err:
            raise ValueError(f"malformed controller state {obj!r}: {err}") from None


NEUTRAL = ControllerState()


def require_pygame():
    """Import pygame (the `teleop` extra), or raise an ImportError that says what to install."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
    except ImportError as err:
        raise ImportError("live teleoperation (gamepads, keyboard, windows) needs pygame: "
                          "pip install 'duet-envs[teleop]'; replaying an input log (--input LOG) does not") from err
    return pygame


# ---------------------------------------------------------------------------------------- keyboard
# pygame key names (pygame.key.key_code) per virtual input. Left half: G1's operator; right half:
# Vega1's. Sticks: up, down, left, right.
KEYBOARD_HALVES = {
    "left": {
        "left_axis": ("w", "s", "a", "d"), "right_axis": ("t", "g", "f", "h"), "dpad": ("r", "v", "x", "b"),
        "left_trigger": "q", "right_trigger": "e", "left_grip": "z", "right_grip": "c",
        "menu": "1", "a": "2", "b": "3", "x": "4", "y": "5",
        "left_axis_click": "left shift", "right_axis_click": "left ctrl", "view": "tab",
    },
    "right": {
        "left_axis": ("i", "k", "j", "l"), "right_axis": ("up", "down", "left", "right"), "dpad": ("p", ";", "[", "]"),
        "left_trigger": "u", "right_trigger": "o", "left_grip": "m", "right_grip": ".",
        "menu": "-", "a": "7", "b": "8", "x": "9", "y": "0",
        "left_axis_click": "n", "right_axis_click": "/", "view": "right shift",
    },
}


class KeyboardHalf:
    """One operator's half of a shared keyboard. Keys are digital: a stick key is full deflection,
    a trigger or grip key is 1 while held. Key state comes from the KEYDOWN / KEYUP events the
    session hands to `handle` (so synthetic events drive it exactly like a real keyboard)."""

    def __init__(self, side: str, keymap: Mapping[str, Any] | None = None):
        if side not in KEYBOARD_HALVES and keymap is None:
            raise ValueError(f"unknown keyboard half {side!r}; expected 'left' or 'right'")
        pygame = require_pygame()
        self.keymap = dict(keymap or KEYBOARD_HALVES[side])
        code = lambda name: None if name is None else pygame.key.key_code(name)
        self._codes = {k: (tuple(code(n) for n in v) if isinstance(v, tuple) else code(v))
                       for k, v in self.keymap.items()}
        self._down: set[int] = set()
        self._pygame = pygame

    def handle(self, event) -> None:
        if event.type == self._pygame.KEYDOWN:
            self._down.add(event.key)
        elif event.type == self._pygame.KEYUP:
            self._down.discard(event.key)

    def state(self) -> ControllerState:
        d = self._down
        on = lambda c: c is not None and c in d
        buttons = frozenset(b for b in BUTTONS if on(self._codes.get(b)))
        analog = tuple(1.0 if on(self._codes.get(a)) else 0.0 for a in ANALOG)
        axes = []
        for name in ("left_axis", "right_axis", "dpad"):
            up, down, left, right = self._codes[name]
            axes.append((float(on(right)) - float(on(left)), float(on(up)) - float(on(down))))
        return ControllerState(buttons, analog, tuple(axes))


# ---------------------------------------------------------------------------------------- gamepads
XBOX_LAYOUT = {
    "axes": {"left_x": 0, "left_y": 1, "left_trigger": 2, "right_x": 3, "right_y": 4, "right_trigger": 5},
    "trigger_range": [-1.0, 1.0],  # raw value released, pressed
    "buttons": {"a": 0, "b": 1, "x": 2, "y": 3, "left_grip": 4, "right_grip": 5, "view": 6, "menu": 7,
                "left_axis_click": 9, "right_axis_click": 10},
    "hat": 0,
}


def load_layout(path: str | Path | None) -> dict[str, Any]:
    """A gamepad layout from a JSON file of XBOX_LAYOUT's form (missing keys from XBOX_LAYOUT)."""
    if path is None:
        return json.loads(json.dumps(XBOX_LAYOUT))
    try:
        custom = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise ValueError(f"gamepad layout {path}: {err}") from None
    layout = json.loads(json.dumps(XBOX_LAYOUT))
    for key, value in custom.items():
        if key not in layout:
            raise ValueError(f"gamepad layout {path}: unknown key {key!r}; expected {sorted(layout)}")
        layout[key] = {**layout[key], **value} if isinstance(layout[key], dict) else value
    return layout


class GamepadDevice:
    """One gamepad, by SDL instance id. Its state is tracked from the JOY* events the session hands
    to `handle` (real pads and synthetic events alike); `open(index)` opens a connected pad."""

    def __init__(self, instance_id: int, layout: Mapping[str, Any] | None = None):
        self.pygame = require_pygame()
        self.instance_id = int(instance_id)
        self.layout = dict(layout or XBOX_LAYOUT)
        lo, _ = self.layout["trigger_range"]
        self._axes: dict[int, float] = {self.layout["axes"][k]: lo for k in ("left_trigger", "right_trigger")}
        self._buttons: set[int] = set()
        self._hat = (0, 0)
        self.joystick = None

    @classmethod
    def open(cls, index: int, layout: Mapping[str, Any] | None = None) -> GamepadDevice:
        pygame = require_pygame()
        pygame.joystick.init()
        count = pygame.joystick.get_count()
        if index >= count:
            raise ValueError(f"gamepad {index} not found: {count} connected (two are needed, one per "
                               f"operator; or use --device keyboard)")
        joystick = pygame.joystick.Joystick(index)
        joystick.init()
        device = cls(joystick.get_instance_id(), layout)
        device.joystick = joystick
        # Start from the pad's present readings: SDL sends events only on change, and a trigger
        # at rest reads -1 on some drivers and 0 on others until first pressed.
        pygame.event.pump()
        for axis in range(joystick.get_numaxes()):
            device._axes[axis] = float(joystick.get_axis(axis))
        for button in range(joystick.get_numbuttons()):
            if joystick.get_button(button):
                device._buttons.add(button)
        if joystick.get_numhats() > device.layout["hat"]:
            device._hat = tuple(joystick.get_hat(device.layout["hat"]))
        return device

    def handle(self, event) -> None:
        pg = self.pygame
        if getattr(event, "instance_id", getattr(event, "joy", None)) != self.instance_id:
            return
        if event.type == pg.JOYAXISMOTION:
            self._axes[event.axis] = float(event.value)
        elif event.type == pg.JOYBUTTONDOWN:
            self._buttons.add(event.button)
        elif event.type == pg.JOYBUTTONUP:
            self._buttons.discard(event.button)
        elif event.type == pg.JOYHATMOTION and event.hat == self.layout["hat"]:
            self._hat = tuple(event.value)

    def state(self) -> ControllerState:
        ax, lay = self._axes, self.layout["axes"]
        lo, hi = self.layout["trigger_range"]
        trig = lambda k: float(np.clip((ax.get(lay[k], lo) - lo) / (hi - lo), 0.0, 1.0))
        grip = {name: 1.0 if self.layout["buttons"][name] in self._buttons else 0.0
                for name in ("left_grip", "right_grip")}
        buttons = frozenset(name for name, idx in self.layout["buttons"].items()
                            if name in BUTTONS and idx in self._buttons)
        # SDL's stick y grows downward; the virtual controller's grows upward.
        stick = lambda kx, ky: (ax.get(lay[kx], 0.0), -ax.get(lay[ky], 0.0))
        return ControllerState(buttons, (trig("left_trigger"), trig("right_trigger"), grip["left_grip"], grip["right_grip"]),
                               (stick("left_x", "left_y"), stick("right_x", "right_y"),
                                (float(self._hat[0]), float(self._hat[1]))))


# ---------------------------------------------------------------------------------------- logs
class LogWriter:
    """Collects a session's ticks; `save()` writes them atomically as JSON lines (header first)."""

    def __init__(self, path: str | Path, header: Mapping[str, Any]):
        self.path = Path(path)
        self.header = {"format": LOG_FORMAT, "version": LOG_VERSION, **header}
        self.lines: list[str] = [json.dumps(self.header)]

    def add(self, t: float, states: Mapping[str, ControllerState], keypoints: Mapping[str, np.ndarray] | None = None):
        entry: dict[str, Any] = {"t": float(t), **{name: s.to_json() for name, s in states.items()}}
        if keypoints is not None:
            entry["keypoints"] = {name: np.asarray(k, float).tolist() for name, k in keypoints.items()}
        self.lines.append(json.dumps(entry))

    def save(self, end_time: float | None = None) -> Path:
        from duet_envs.io import write_text_atomic

        lines = self.lines + ([json.dumps({"end": float(end_time)})] if end_time is not None else [])
        return write_text_atomic(self.path, "\n".join(lines) + "\n")


@dataclasses.dataclass
class Tick:
    """One logged tick: session time (s), each operator's controller state, optional keypoints."""

    t: float
    states: dict[str, ControllerState]
    keypoints: dict[str, np.ndarray] | None = None


class InputLog:
    """A recorded input log (JSON lines: a header, one object per tick, an optional end marker)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"{self.path}: no such input log")
        lines = [line for line in self.path.read_text().splitlines() if line.strip()]
        try:
            entries = [json.loads(line) for line in lines]
        except json.JSONDecodeError as err:
            raise ValueError(f"{self.path}: not an input log (line {err.lineno}: {err.msg})") from None
        if not entries or entries[0].get("format") != LOG_FORMAT:
            raise ValueError(f"{self.path}: not a {LOG_FORMAT} file")
        if int(entries[0].get("version", -1)) != LOG_VERSION:
            raise ValueError(f"{self.path}: input log version {entries[0].get('version')}, this reads {LOG_VERSION}")
        self.header = entries[0]
        self.end_time = None
        self.ticks: list[Tick] = []
        for n, e in enumerate(entries[1:], start=2):
            if "end" in e:
                self.end_time = float(e["end"])
                continue
            try:
                states = {name: ControllerState.from_json(e[name]) for name in ("g1", "vega1")}
                kp = ({k: np.asarray(v, float) for k, v in e["keypoints"].items()} if "keypoints" in e else None)
                self.ticks.append(Tick(float(e["t"]), states, kp))
            except (KeyError, ValueError) as err:
                raise ValueError(f"{self.path}: line {n}: bad tick ({err})") from None

    def __iter__(self) -> Iterator[Tick]:
        return iter(self.ticks)

    def __len__(self) -> int:
        return len(self.ticks)


class PoseStream:
    """Human keypoints per tick for both operators (the VR path): arrays g1 and vega1 of shape
    (T, 70, 3) (mhr70, world: x forward, y left, z up, m) or (T, 9, 3) (the nine joints, head-
    relative, in the robot's frame), from an .npz file or in memory; optional controller states
    per tick (`states`, a list of {"g1": ControllerState, "vega1": ...}).


    Without controller states, the stream's operators are scripted like a recorded demonstration:
    on the first tick G1's operator starts teleoperation (Menu) and Vega1's starts a take (Y), on
    the second Vega1's starts teleoperation (X), on the last Vega1's keeps the take (Left Axis
    Click); `grasp` ({"g1": (T, 2), "vega1": (T, 2)} in [0, 1]) then becomes the triggers, and a
    grasp below 0.05 the grips (open).
    """

    def __init__(self, g1: np.ndarray, vega1: np.ndarray, states: list[Mapping[str, ControllerState]] | None = None,
                 grasp: Mapping[str, np.ndarray] | None = None):
        self.keypoints = {"g1": np.asarray(g1, float), "vega1": np.asarray(vega1, float)}
        lengths = {k: len(v) for k, v in self.keypoints.items()}
        if len(set(lengths.values())) != 1:
            raise ValueError(f"pose stream: the two people have different lengths {lengths}")
        self.states = states
        if states is not None and len(states) != lengths["g1"]:
            raise ValueError(f"pose stream: {len(states)} controller states for {lengths['g1']} frames")
        self.grasp = None if grasp is None else {k: np.asarray(grasp[k], float).reshape(lengths["g1"], 2)
                                                 for k in ("g1", "vega1")}

    @classmethod
    def load(cls, path: str | Path) -> PoseStream:
        try:
            with np.load(path) as z:
                grasp = {k: z[f"{k}_grasp"] for k in ("g1", "vega1")} if "g1_grasp" in z else None
                return cls(z["g1"], z["vega1"], grasp=grasp)
        except (OSError, KeyError, ValueError) as err:
            raise ValueError(f"pose stream {path}: {err} (expected an .npz with arrays 'g1' and 'vega1')") from None

    def __len__(self) -> int:
        return len(self.keypoints["g1"])

    def frame(self, i: int) -> tuple[dict[str, ControllerState], dict[str, np.ndarray]]:
        if self.states is not None:
            states = dict(self.states[i])
        else:
            last = len(self) - 1
            buttons = {"g1": {"menu"} if i == 0 else set(),
                       "vega1": {"y"} if i == 0 else {"x"} if i == 1 else {"left_axis_click"} if i == last else set()}
            states = {}
            for name in ("g1", "vega1"):
                g = self.grasp[name][i] if self.grasp is not None else np.zeros(2)
                grips = [1.0 if v < 0.05 else 0.0 for v in g] if self.grasp is not None else [0.0, 0.0]
                states[name] = ControllerState.make(buttons[name], left_trigger=g[0], right_trigger=g[1],
                                                    left_grip=grips[0], right_grip=grips[1])
        return states, {k: v[i] for k, v in self.keypoints.items()}

"""Dual-operator teleoperation in simulation (the paper's "Teleoperation Pipeline").

    duet teleop --task BoardTilting --out demos/teleop.hdf5 --device keyboard
    duet teleop --task BoardTilting --input demos/teleop.teleop.jsonl --out demos/replayed.hdf5

`mapping` holds the paper's controller mapping, `devices` the inputs (gamepads, keyboard halves,
input logs, pose streams), `session` the operator workflow and the dataset, `viewer` the window,
`operator` scripted operators (controller inputs toward wanted hand poses), `cli` the command.
docs/teleop.md is the user's page.
"""

from duet_envs.teleop.devices import ControllerState, InputLog, PoseStream
from duet_envs.teleop.session import TeleopSession, replay_log

__all__ = ["ControllerState", "InputLog", "PoseStream", "TeleopSession", "replay_log"]

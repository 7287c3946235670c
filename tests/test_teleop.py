"""Dual-operator teleoperation: the paper's controller mapping, devices, the session, its dataset.

Synthetic input: controller states scripted tick by tick, and pygame events (keyboard, joystick)
posted under SDL's dummy video driver.
"""

import json
import os
import sys

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import numpy as np
import pytest

from duet_envs.datasets import DemoDataset
from duet_envs.datasets.record import replay
from duet_envs.teleop import mapping
from duet_envs.teleop.devices import ControllerState, InputLog, LogWriter
from duet_envs.teleop.session import TeleopSession, replay_log

C = ControllerState.make
N = ControllerState()
TASK = "BoardTilting"


@pytest.fixture
def session(tmp_path):
    s = TeleopSession(TASK, tmp_path / "teleop.hdf5", image_size=16)
    yield s
    s.close()


class Driver:
    """Ticks a session at 10 Hz with scripted states."""

    def __init__(self, session):
        self.s = session
        self.i = 0

    def __call__(self, g1=N, vega1=N, n=1):
        events = []
        for _ in range(n):
            events += self.s.tick(self.i / 10, {"g1": g1, "vega1": vega1})
            self.i += 1
        return events


def press(robot, action):
    """The chord of `action` for `robot`'s operator, as the table gives it."""
    binding = next(b for b in mapping.BINDINGS[robot] if b.action == action)
    grips = {i: 1.0 for i in binding.inputs if i in mapping.ANALOG}
    return C([i for i in binding.inputs if i not in mapping.ANALOG], **grips)


# ---------------------------------------------------------------------------------------- the table
def test_table_is_the_papers():
    paper = {  # the paper's controller-mapping table, G1 and Vega1 columns
        "toggle_teleop": ("Menu", "X"), "record": ("Right Grip + A", "Y"), "reset": ("A + X", "A"),
        "zoom": ("B", "B"), "keep": ("Left Grip + X", "Left Axis Click"),
    }
    for action, (g1, vega1) in paper.items():
        assert next(b.paper for b in mapping.G1_BINDINGS if b.action == action) == g1
        assert next(b.paper for b in mapping.VEGA1_BINDINGS if b.action == action) == vega1
    table = mapping.markdown_table()
    assert table in mapping.__doc__
    with open(os.path.join(os.path.dirname(__file__), "..", "docs", "teleop.md")) as f:
        assert table in f.read()


@pytest.mark.parametrize("robot", ["g1", "vega1"])
def test_toggle_starts_and_pauses_the_operator(session, robot):
    drive = Driver(session)
    other = "vega1" if robot == "g1" else "g1"
    assert drive(**{robot: press(robot, "toggle_teleop")}) == [f"0.0s {robot}: teleop on"]
    assert session.operators[robot].active and not session.operators[other].active
    drive(**{robot: N})
    assert session.info["steps"] == 2  # an active operator advances the simulation
    drive(**{robot: press(robot, "toggle_teleop")})
    assert not session.operators[robot].active
    drive(n=3)
    assert session.info["steps"] == 2  # both paused, no take: the scene stands still


@pytest.mark.parametrize("robot", ["g1", "vega1"])
def test_record_starts_a_take_from_a_scene_reset(session, robot):
    drive = Driver(session)
    drive(g1=press("g1", "toggle_teleop"), n=1)
    drive(n=4)
    assert session.info["steps"] == 5 and session.scene_seed == 0
    events = drive(**{robot: press(robot, "record")})
    assert session.recording and events[0].endswith(f"{robot}: recording take 1 (seed 1)")
    assert session.scene_seed == 1 and session.info["steps"] == 1  # reset, then this tick's step
    assert drive(**{robot: N}) == [] and drive(**{robot: press(robot, "record")})[0].endswith("already recording")


@pytest.mark.parametrize("robot", ["g1", "vega1"])
def test_reset_returns_to_initial_pose_and_pauses(session, robot):
    drive = Driver(session)
    initial = {n: session.env.hand_poses(n).copy() for n in ("g1", "vega1")}
    drive(g1=press("g1", "toggle_teleop"), vega1=press("vega1", "toggle_teleop"))
    drive(g1=C(left_axis=(0, 1)), vega1=C(right_axis=(0, 1)), n=8)
    drive(vega1=press("vega1", "record"))
    drive(g1=C(left_axis=(0, 1)), n=3)
    assert not np.allclose(session.env.hand_poses("g1"), initial["g1"], atol=1e-3)
    events = drive(**{robot: press(robot, "reset")})
    assert events[0].endswith(f"{robot}: reset to initial pose (seed 2), paused")
    assert not session.operators["g1"].active and not session.operators["vega1"].active
    assert not session.recording and session.pending is not None  # ended, waiting for keep
    # The next scene's initial pose: what a reset with its seed gives, and the targets hold it.
    import duet_envs

    fresh = duet_envs.make(TASK)
    fresh.reset(seed=2)
    for name in ("g1", "vega1"):
        np.testing.assert_array_equal(session.env.hand_poses(name), fresh.hand_poses(name))
        np.testing.assert_array_equal(session.operators[name].targets, fresh.hand_poses(name))
    assert session.env.proprioception("vega1")["vega1_base"][3:].tolist() == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("robot", ["g1", "vega1"])
def test_zoom_toggles_the_operators_view_only(session, robot):
    drive = Driver(session)
    drive(**{robot: press(robot, "zoom")})
    assert session.operators[robot].zoom
    drive(**{robot: N})
    drive(**{robot: press(robot, "zoom")})
    assert not session.operators[robot].zoom
    from duet_envs.teleop.viewer import zoomed

    frame = np.arange(8 * 8 * 3, dtype=np.uint8).reshape(8, 8, 3)
    out = zoomed(frame, 2.0)
    assert out.shape == frame.shape and np.array_equal(out[::2, ::2], frame[2:6, 2:6])


@pytest.mark.parametrize("robot", ["g1", "vega1"])
def test_keep_writes_the_take(tmp_path, robot):
    s = TeleopSession(TASK, tmp_path / "d.hdf5", image_size=16)
    drive = Driver(s)
    assert drive(**{robot: press(robot, "keep")})[0].endswith("nothing to keep")
    drive(vega1=press("vega1", "record"), g1=press("g1", "toggle_teleop"))
    drive(g1=C(right_axis=(0.5, 1), right_trigger=1.0), n=6)
    events = drive(**{robot: press(robot, "keep")})
    assert events[0].endswith("kept episode 0 (not a success, 0 points)")
    assert s.kept == 1 and s.pending is None and not s.recording
    summary = s.close(t_end=3.0)
    assert summary["episodes_kept"] == 1 and summary["amortised_time_per_kept_s"] == pytest.approx(3.0)
    with DemoDataset(tmp_path / "d.hdf5", task=TASK) as ds:
        assert len(ds) == 1 and ds.lengths[0] == 7  # the record tick and six more steps


def test_chords_need_every_button_and_the_safe_action_wins(session):
    drive = Driver(session)
    assert drive(g1=C(["a"])) == []                      # A alone: nothing for G1
    assert drive(g1=C(["a"], right_grip=1.0))[0].endswith("g1: recording take 1 (seed 0)")  # grip joins
    drive(g1=N)
    # Left Grip + X (keep) and A + X (reset) complete together: reset wins.
    events = drive(g1=C(["a", "x"], left_grip=1.0))
    assert len(events) == 1 and "reset to initial pose" in events[0]
    assert drive(g1=C(["a", "x"], left_grip=1.0)) == []  # held, not pressed again
    assert mapping.held(C(left_grip=0.4), "left_grip") is False


@pytest.mark.parametrize("robot", ["g1", "vega1"])
def test_trigger_closes_grip_opens_each_hand(session, robot):
    drive = Driver(session)
    drive(**{robot: press(robot, "toggle_teleop")})
    op = session.operators[robot]
    drive(**{robot: C(left_trigger=0.6)})
    assert op.grasp.tolist() == [0.6, 0.0]
    drive(**{robot: C(left_trigger=0.3, right_trigger=1.0)}, n=8)
    assert op.grasp.tolist() == [0.6, 1.0]  # the hand stays as closed as the trigger went
    closure = session.env.proprioception(robot)[f"{robot}_grasp"]
    assert closure[1] > 0.5 and closure[0] > 0.3  # the fingers followed
    drive(**{robot: C(right_grip=1.0)})
    assert op.grasp.tolist() == [0.6, 0.0]
    drive(**{robot: C(left_grip=1.0)})
    assert op.grasp.tolist() == [0.0, 0.0]


def test_vega1_sticks_drive_the_base_through_its_ema(session):
    from duet_envs.robots.vega1 import EMA_TIME_CONSTANT

    drive = Driver(session)
    drive(vega1=press("vega1", "toggle_teleop"))
    drive(vega1=C(right_axis=(0.0, 1.0), left_axis=(-1.0, 0.0)))  # forward, turning left
    assert session.operators["vega1"].base.tolist() == pytest.approx([0.6, 0.0, 1.0])
    env, h = session.env, session.env.robots["vega1"]
    smoothed = env.data.act[env.model.actuator_actadr[h.base_act]]
    # The paper's EMA on the command: after 0.1 s, 1 - exp(-0.1 / tau) of the way.
    np.testing.assert_allclose(smoothed, np.array([0.6, 0.0, 1.0]) * (1 - np.exp(-0.1 / EMA_TIME_CONSTANT)), rtol=1e-6)
    yaw0 = env.proprioception("vega1")["vega1_base"][2]
    drive(vega1=C(left_axis=(-1.0, 0.0)), n=5)
    assert env.proprioception("vega1")["vega1_base"][2] > yaw0 + 0.3
    drive(vega1=C(right_axis=(0.0, -1.0)), n=10)  # stick down: backward
    assert env.proprioception("vega1")["vega1_base"][3] < -0.5
    drive(vega1=C(right_axis=(-1.0, 0.0)))
    assert session.operators["vega1"].base.tolist() == pytest.approx([0.0, 0.6, 0.0])  # stick left: +vy
    drive(vega1=C(right_axis=(0.1, 0.1)))
    assert session.operators["vega1"].base.tolist() == [0.0, 0.0, 0.0]  # inside the dead zone


def test_hands_are_jogged_by_g1s_sticks_and_vega1s_arms_layer(session):
    drive = Driver(session)
    drive(g1=press("g1", "toggle_teleop"), vega1=press("vega1", "toggle_teleop"))
    g1_before, v_before = session.env.hand_poses("g1").copy(), session.env.hand_poses("vega1").copy()
    drive(g1=C(left_axis=(0, 1), dpad=(0, 1)), vega1=C(["view"]))
    assert session.operators["vega1"].layer == "arms"
    drive(g1=C(left_axis=(0, 1), dpad=(0, 1)), vega1=C(right_axis=(-1, 0)), n=8)
    g1_after, v_after = session.env.hand_poses("g1"), session.env.hand_poses("vega1")
    assert g1_after[0, 0] - g1_before[0, 0] > 0.05 and g1_after[0, 2] - g1_before[0, 2] > 0.05  # forward, up
    assert abs(g1_after[1, 0] - g1_before[1, 0]) < 0.01                                       # right hand still
    assert v_after[1, 1] - v_before[1, 1] > 0.05                                              # right hand left
    assert session.operators["vega1"].base.tolist() == [0.0, 0.0, 0.0]


def test_a_paused_robot_holds(session):
    drive = Driver(session)
    drive(g1=press("g1", "toggle_teleop"))
    before = session.env.hand_poses("vega1").copy()
    drive(vega1=C(right_axis=(0, 1), right_trigger=1.0), g1=N, n=5)
    assert session.operators["vega1"].grasp.tolist() == [0.0, 0.0]
    np.testing.assert_allclose(session.env.hand_poses("vega1")[:, :3], before[:, :3], atol=3e-3)


def test_the_clip_end_ends_the_take_and_pauses(session):
    drive = Driver(session)
    drive(g1=press("g1", "toggle_teleop"), vega1=press("vega1", "record"))
    drive(n=session.env.max_episode_steps + 5)
    assert session.info["steps"] == session.env.max_episode_steps
    assert not session.recording and session.pending is not None
    assert not session.operators["g1"].active
    assert any("clip over" in e for e in session.events)


# ---------------------------------------------------------------------------------------- dataset
def _script(n_steps=12):
    """A scripted two-operator take: toggle both, record, move, close a hand, keep."""
    ticks = [({"menu"}, {"x"}, {}, {}), ((), {"y"}, {}, {})]
    for i in range(n_steps):
        ticks.append(((), (), {"left_axis": (0.2, 1.0), "right_trigger": min(1.0, i / 5)},
                      {"right_axis": (0.3, 0.8), "left_axis": (0.4, 0.0)}))
    ticks.append(((), {"left_axis_click"}, {}, {}))
    return [{"g1": C(b1, **k1), "vega1": C(b2, **k2)} for b1, b2, k1, k2 in ticks]


def _write_log(path, ticks, seed=0):
    log = LogWriter(path, {"task": TASK, "seed": seed, "image_size": 16, "device": "script", "control": "ee"})
    for i, states in enumerate(ticks):
        log.add(0.1 * i + 0.013 * (i % 3), states)  # wall-clock jitter, as a live session logs
    return log.save(end_time=12.5)


def test_a_kept_episode_is_a_valid_teleop_dataset_episode(tmp_path):
    log = _write_log(tmp_path / "s.teleop.jsonl", _script())
    summary = replay_log(log, tmp_path / "d.hdf5")
    assert summary["episodes_kept"] == 1 and summary["amortised_time_per_kept_s"] == pytest.approx(12.5)
    assert summary["successes"] == 0 and summary["amortised_time_per_success_s"] is None  # nothing succeeded
    with DemoDataset(tmp_path / "d.hdf5", task=TASK) as ds:
        assert ds.meta["source"] == "teleop" and ds.meta["modality"] == "robot"
        assert ds.meta["recording"]["amortised_time_per_kept_s"] == pytest.approx(12.5)
        ep = ds.episode(0)
        assert ep["action/joints"].shape == (13, 41) and ds._file["data/demo_0/action/full"].shape == (13, 44)
        sticks = C(right_axis=(0.3, 0.8), left_axis=(0.4, 0.0))
        expected = mapping.base_command(sticks, (0.6, 0.6, 1.0))
        assert expected[0] > 0.4 and expected[1] < -0.1 and expected[2] < -0.2  # forward, right, turning right
        np.testing.assert_allclose(ep["action/base_velocity"][-1], expected, rtol=1e-6)
        w = ds.window(0, 5, history=2, horizon=4)
        assert w["images"].shape == (2, 2, 16, 16, 3) and w["action_joints"].shape == (4, 41)
        assert ds.images(0, "g1_rgb", slice(None)).shape == (13, 16, 16, 3)
        assert "action/ee" in ds._file["data/demo_0"] and ds.stats["action_joints"]["std"].shape == (41,)
    # `duet demos replay` re-simulates the joint-space actions from the seed: same milestones.
    assert replay(tmp_path / "d.hdf5", 0)["match"]


def test_replaying_a_log_is_bit_for_bit(tmp_path):
    log = _write_log(tmp_path / "s.teleop.jsonl", _script(8))
    replay_log(log, tmp_path / "a.hdf5")
    replay_log(log, tmp_path / "b.hdf5")
    with DemoDataset(tmp_path / "a.hdf5") as a, DemoDataset(tmp_path / "b.hdf5") as b:
        for key in ("obs/pose", "action/full", "action/ee", "milestones"):
            assert np.array_equal(a._file["data/demo_0"][key][()], b._file["data/demo_0"][key][()]), key
        assert np.array_equal(a.images(0, "vega1_rgb", slice(None)), b.images(0, "vega1_rgb", slice(None)))
    # And the joint-space actions reproduce the session's simulation exactly.
    import duet_envs

    s = TeleopSession(TASK, tmp_path / "c.hdf5", image_size=16)
    for i, states in enumerate(_script(8)[:-1]):
        s.tick(i / 10, states)
    final = s.env.state().copy()
    s.close()
    with DemoDataset(tmp_path / "a.hdf5") as a:
        actions, seed = a._file["data/demo_0/action/full"][()], int(a.episode_attrs(0)["seed"])
    env = duet_envs.make(TASK)
    env.reset(seed=seed)
    for action in actions:
        env.step(action)
    assert np.array_equal(env.state(), final)


def test_bad_logs_give_clear_errors(tmp_path):
    bad = tmp_path / "bad.jsonl"
    bad.write_text("not json\n")
    with pytest.raises(ValueError, match="not an input log"):
        InputLog(bad)
    bad.write_text(json.dumps({"format": "something-else"}) + "\n")
    with pytest.raises(ValueError, match="not a duet-teleop-log"):
        InputLog(bad)
    log = _write_log(tmp_path / "s.teleop.jsonl", _script(2))
    with pytest.raises(ValueError, match="recorded on task 'BoardTilting', not 'DollPassing'"):
        replay_log(log, tmp_path / "x.hdf5", task="DollPassing")
    lines = log.read_text().splitlines()
    lines[3] = json.dumps({"t": 0.3, "g1": {"b": ["jump"]}, "vega1": {}})
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match="line 4: bad tick .*unknown controller buttons"):
        InputLog(bad)
    with pytest.raises(FileNotFoundError):
        InputLog(tmp_path / "missing.jsonl")
    with pytest.raises(ValueError, match="NaN"):
        C(left_axis=(float("nan"), 0))
    (tmp_path / "x.hdf5").write_bytes(b"")
    with pytest.raises(FileExistsError):  # an existing dataset is never overwritten unasked
        replay_log(log, tmp_path / "x.hdf5")


def test_log_replay_needs_no_pygame(tmp_path, monkeypatch):
    log = _write_log(tmp_path / "s.teleop.jsonl", _script(2))
    monkeypatch.setitem(sys.modules, "pygame", None)  # import pygame now fails
    assert replay_log(log, tmp_path / "d.hdf5")["episodes_kept"] == 1
    from duet_envs.teleop.devices import KeyboardHalf

    with pytest.raises(ImportError, match=r"needs pygame: pip install 'duet-envs\[teleop\]'"):
        KeyboardHalf("left")


# ---------------------------------------------------------------------------------------- devices
def test_keyboard_halves_map_keys_to_each_operators_controller():
    pygame = pytest.importorskip("pygame")
    pygame.display.init()
    from duet_envs.teleop.devices import KeyboardHalf

    left, right = KeyboardHalf("left"), KeyboardHalf("right")
    for key in ("1", "w", "e", "c", "9", "up", "j", "u"):
        event = pygame.event.Event(pygame.KEYDOWN, key=pygame.key.key_code(key))
        left.handle(event)
        right.handle(event)
    g1, vega1 = left.state(), right.state()
    assert g1.buttons == {"menu"} and g1.analog == (0.0, 1.0, 0.0, 1.0) and g1.axes[0] == (0.0, 1.0)
    assert vega1.buttons == {"x"} and vega1.analog == (1.0, 0.0, 0.0, 0.0)
    assert vega1.axes[0] == (-1.0, 0.0) and vega1.axes[1] == (0.0, 1.0)
    left.handle(pygame.event.Event(pygame.KEYUP, key=pygame.key.key_code("1")))
    assert left.state().buttons == frozenset()
    assert mapping.fired("vega1", None, vega1) == "toggle_teleop"


def test_gamepads_map_sdl_events_by_instance_id():
    pygame = pytest.importorskip("pygame")
    pygame.display.init()
    from duet_envs.teleop.devices import GamepadDevice

    pad = GamepadDevice(instance_id=3)
    events = [pygame.event.Event(pygame.JOYBUTTONDOWN, instance_id=3, button=7),   # Start -> Menu
              pygame.event.Event(pygame.JOYBUTTONDOWN, instance_id=3, button=5),   # RB -> right grip
              pygame.event.Event(pygame.JOYAXISMOTION, instance_id=3, axis=5, value=1.0),  # RT pressed
              pygame.event.Event(pygame.JOYAXISMOTION, instance_id=3, axis=1, value=-1.0),  # left stick up
              pygame.event.Event(pygame.JOYHATMOTION, instance_id=3, hat=0, value=(0, -1)),
              pygame.event.Event(pygame.JOYBUTTONDOWN, instance_id=4, button=0)]   # another pad's A
    for e in events:
        pad.handle(e)
    s = pad.state()
    assert s.buttons == {"menu"} and s.analog == (0.0, 1.0, 0.0, 1.0)
    assert s.axes == ((0.0, 1.0), (0.0, 0.0), (0.0, -1.0))
    pad.handle(pygame.event.Event(pygame.JOYBUTTONUP, instance_id=3, button=7))
    assert "menu" not in pad.state().buttons


def test_live_keyboard_session_with_windows_saves_a_log_that_replays(tmp_path):
    pygame = pytest.importorskip("pygame")
    from duet_envs.cli.teleop import run_live

    script = {0: [("down", "1"), ("down", "9")], 1: [("up", "1"), ("up", "9"), ("down", "0")],
              2: [("up", "0"), ("down", "w"), ("down", "e"), ("down", "up")], 3: [("down", "3")],
              8: [("up", "w"), ("up", "up"), ("down", "n")], 9: [("up", "n")]}

    def before_tick(i):
        for kind, key in script.get(i, []):
            pygame.event.post(pygame.event.Event(pygame.KEYDOWN if kind == "down" else pygame.KEYUP,
                                                 key=pygame.key.key_code(key), mod=0))

    summary = run_live(TASK, tmp_path / "live.hdf5", device="keyboard", view="third", image_size=16,
                       max_ticks=11, realtime=False, before_tick=before_tick, panel=(48, 64), progress=False)
    assert summary["episodes_kept"] == 1
    assert any("g1: zoom in" in e for e in summary["events"])
    replay_log(summary["log"], tmp_path / "replayed.hdf5")
    with DemoDataset(tmp_path / "live.hdf5") as a, DemoDataset(tmp_path / "replayed.hdf5") as b:
        assert a.lengths.tolist() == [7]
        for key in ("obs/pose", "action/full", "obs/g1_rgb"):
            assert np.array_equal(a._file["data/demo_0"][key][()], b._file["data/demo_0"][key][()])
        assert a.episode(0)["action/joints"][-1][18] == 1.0  # G1's right hand closed by "e"


def test_viewer_shows_ego_views_zoomed_and_a_third_view(session):
    pytest.importorskip("pygame")
    from duet_envs.teleop.viewer import Viewer, zoomed

    viewer = Viewer(session, view="third", panel=(40, 60))
    assert viewer.screen.get_size() == (180, 40 + 22)
    plain = viewer.frame("vega1")
    session.operators["vega1"].zoom = True
    assert np.array_equal(viewer.frame("vega1"), zoomed(plain))
    viewer.show()
    viewer.close()


def test_pose_stream_drives_the_robots_by_retargeting(tmp_path):
    from duet_envs.retarget import Retargeter, robot_as_human
    from duet_envs.robots import ROBOTS
    from duet_envs.cli.teleop import run_live
    from duet_envs.teleop.devices import PoseStream

    T = 6
    people = {}
    for name in ("g1", "vega1"):
        q = ROBOTS[name].home_qpos()
        people[name] = np.stack([robot_as_human(name, q + 0.05 * t * ROBOTS[name].arm_mask()) for t in range(T)])
    stream = PoseStream(people["g1"], people["vega1"])
    summary = run_live(TASK, tmp_path / "vr.hdf5", device="pose-stream", stream=stream, headless=True,
                       realtime=False, image_size=16, progress=False)
    assert summary["episodes_kept"] == 1
    retarget = Retargeter("vega1")
    expected = retarget.retarget_sequence(people["vega1"][1:T - 1])
    with DemoDataset(tmp_path / "vr.hdf5") as ds:
        joints = ds.episode(0)["action/joints"]
        assert ds.meta["teleop"]["control"] == "pose-stream"
    # Vega1 starts teleoperating on the second tick; the take's last tick is the keep.
    np.testing.assert_allclose(joints[1:, 19:39], expected, atol=1e-4)  # IK tolerance


def test_dpad_left_right_turns_both_hands_about_the_robots_y_axis(session):
    import mujoco

    def rot(quat):
        out = np.zeros(9)
        mujoco.mju_quat2Mat(out, quat)
        return out.reshape(3, 3)

    drive = Driver(session)
    drive(g1=press("g1", "toggle_teleop"))
    before = session.operators["g1"].targets[:, 3:].copy()
    drive(g1=C(dpad=(-1.0, 0.0)), n=5)  # 5 ticks x 0.1 s x 1 rad/s
    c, s = np.cos(-0.5), np.sin(-0.5)
    for hand in range(2):
        turn = rot(session.operators["g1"].targets[hand, 3:]) @ rot(before[hand]).T
        np.testing.assert_allclose(turn, [[c, 0, s], [0, 1, 0], [-s, 0, c]], atol=1e-9)
    # The hand follows: its approach axis (x) tips forward from hanging down.
    drive(g1=N, n=10)
    assert rot(session.env.hand_poses("g1")[0, 3:])[0, 0] > rot(before[0])[0, 0] + 0.3
    # With the right axis click held, the d-pad rolls the hands about the robot's x axis.
    before = session.operators["g1"].targets[:, 3:].copy()
    drive(g1=C(["right_axis_click"], dpad=(1.0, 0.0)), n=3)
    c, s = np.cos(0.3), np.sin(0.3)
    turn = rot(session.operators["g1"].targets[1, 3:]) @ rot(before[1]).T
    np.testing.assert_allclose(turn, [[1, 0, 0], [0, c, -s], [0, s, c]], atol=1e-9)
    # With the yaw modifier held (G1's Y), d-pad left turns the hands to the robot's left (+z).
    before = session.operators["g1"].targets[:, 3:].copy()
    drive(g1=C([mapping.YAW_MODIFIER["g1"]], dpad=(-1.0, 0.0)), n=2)
    c, s = np.cos(0.2), np.sin(0.2)
    for hand in range(2):
        turn = rot(session.operators["g1"].targets[hand, 3:]) @ rot(before[hand]).T
        np.testing.assert_allclose(turn, [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=1e-9)
    assert session.operators["g1"].active  # Y held fired nothing: still teleoperating


@pytest.mark.xfail(strict=True, reason="through the jog interface G1's pinch does not lift the flexible board's "
                   "light end panel on this seed (1 of 4 seeds succeeds; benchmarks/RESULTS.md)")
def test_scripted_operators_do_board_tilting_through_the_interface(tmp_path):
    """Two scripted operators (controller states only: the paper's mapping, the jog limits, a
    digital d-pad) tilt the board; the kept take is a success, and its log and its dataset both
    replay it."""
    from benchmarks.retarget import board_tilting_operators

    s = TeleopSession(TASK, tmp_path / "ops.hdf5", seed=0, image_size=16)
    log = LogWriter(tmp_path / "ops.teleop.jsonl", {"task": TASK, "seed": 0, "image_size": 16, "device": "script",
                                                    "control": "ee"})
    script = board_tilting_operators(s)
    for tick in range(s.env.max_episode_steps + 2):
        states = next(script) if tick <= s.env.max_episode_steps else {"g1": N, "vega1": C({"left_axis_click"})}
        log.add(tick / 10, states)
        s.tick(tick / 10, states)
    summary = s.close()
    assert summary["successes"] == 1 and summary["amortised_time_per_success_s"] == pytest.approx(20.1)
    assert any("vega1: sticks arms" in e for e in s.events)  # drove first, then the arms
    replayed = replay_log(log.save(), tmp_path / "again.hdf5")
    assert replayed["successes"] == 1
    assert replay(tmp_path / "ops.hdf5", 0)["match"]

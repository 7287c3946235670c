"""`duet teleop`: two operators drive the two robots and record robot demonstrations.

    duet teleop --task BoardTilting --out demos/teleop.hdf5                      # two gamepads
    duet teleop --task BoardTilting --out demos/teleop.hdf5 --device keyboard    # one keyboard, two halves
    duet teleop --input demos/teleop.teleop.jsonl --out demos/replayed.hdf5      # replay a log, headless
    duet teleop --task BoardTilting --device pose-stream --stream people.npz --out demos/vr.hdf5

Every live session saves its input log (default: OUT with the suffix .teleop.jsonl), after each
kept episode and at the end; replaying it gives the same dataset bit for bit. The controller
mapping is in docs/teleop.md and duet_envs.teleop.mapping. Quit with Esc or by closing the window.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path

from duet_envs.cli.args import (
    add_parser,
    check_overwrite,
    existing_file,
    non_negative_int,
    output_file,
    positive_float,
    positive_int,
    require_module,
    standalone_main,
    task_name,
)
from duet_envs.constants import CONTROL_HZ
from duet_envs.errors import DuetValueError

DEVICES = ("gamepads", "keyboard", "log", "pose-stream")


def default_log_path(out: str | Path) -> Path:
    out = Path(out)
    return out.with_name(out.stem + ".teleop.jsonl")


def run_live(task: str, out: str | Path, *, device: str = "gamepads", view: str = "ego", seed: int = 0,
             image_size: int = 224, overwrite: bool = False, save_log: str | Path | None = None,
             stream=None, gamepad_layout: str | None = None, max_seconds: float | None = None,
             max_ticks: int | None = None, realtime: bool = True, headless: bool = False,
             panel: tuple[int, int] = (360, 480), before_tick: Callable[[int], None] | None = None,
             progress: bool = True) -> dict:
    """A live session: devices polled at 10 Hz, the window updated, the log saved.

    stream: a `devices.PoseStream` (device "pose-stream"). max_ticks, realtime=False, before_tick
    (called with the tick index before its events are read: tests post synthetic events there)
    let a script run the live loop under SDL's dummy video driver."""
    from duet_envs.teleop import devices as dev
    from duet_envs.teleop.session import TeleopSession

    if device not in ("gamepads", "keyboard", "pose-stream"):
        raise DuetValueError(f"live device must be gamepads, keyboard or pose-stream, not {device!r}")
    pygame = None if (device == "pose-stream" and headless) else dev.require_pygame()
    if device == "pose-stream" and stream is None:
        raise DuetValueError("--device pose-stream needs --stream FILE.npz (keypoints per tick for g1 and vega1)")
    if pygame is not None:
        pygame.display.init()
    inputs = {}
    if device == "gamepads":
        pygame.joystick.init()
        layout = dev.load_layout(gamepad_layout)
        inputs = {name: dev.GamepadDevice.open(i, layout) for i, name in enumerate(("g1", "vega1"))}
    elif device == "keyboard":
        inputs = {"g1": dev.KeyboardHalf("left"), "vega1": dev.KeyboardHalf("right")}
    control = "pose-stream" if device == "pose-stream" else "ee"
    session = TeleopSession(task, out, control=control, seed=seed, image_size=image_size, overwrite=overwrite,
                            device=device)
    log = dev.LogWriter(save_log or default_log_path(out),
                        {"task": session.task, "seed": seed, "image_size": image_size, "device": device,
                         "control": control, "hz": CONTROL_HZ, "created": time.strftime("%Y-%m-%dT%H:%M:%S")})
    viewer = None
    if not headless:
        from duet_envs.teleop.viewer import Viewer

        viewer = Viewer(session, view=view, panel=panel)
    clock = pygame.time.Clock() if (pygame is not None and realtime) else None
    start = time.perf_counter()
    tick = 0
    t = 0.0
    try:
        while True:
            if max_ticks is not None and tick >= max_ticks:
                break
            if device == "pose-stream" and tick >= len(stream):
                break
            if before_tick is not None:
                before_tick(tick)
            quit_requested = False
            if pygame is not None:
                for event in pygame.event.get():
                    if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE):
                        quit_requested = True
                    for d in inputs.values():
                        d.handle(event)
            if quit_requested:
                break
            # Session time: the wall clock live, ticks of 0.1 s when not in real time.
            t = time.perf_counter() - start if realtime else tick / CONTROL_HZ
            if max_seconds is not None and t > max_seconds:
                break
            keypoints = None
            if device == "pose-stream":
                states, keypoints = stream.frame(tick)
            else:
                states = {name: d.state() for name, d in inputs.items()}
            log.add(t, states, keypoints)
            events = session.tick(t, states, keypoints)
            for e in events:
                if progress:
                    print(e, flush=True)
                if " kept episode " in e:
                    log.save()
            if viewer is not None:
                viewer.show()
            if clock is not None:
                clock.tick(CONTROL_HZ)
            tick += 1
    finally:
        summary = session.close(t)
        log.save(end_time=t)
        if viewer is not None:
            viewer.close()
    summary["log"] = str(log.path)
    summary["events"] = session.events
    return summary


def register(subparsers) -> None:
    p = add_parser(subparsers, "teleop", "two operators drive the two robots; records robot demos",
                   description=__doc__, epilog="Controller mapping: docs/teleop.md")
    p.add_argument("--task", type=task_name, default=None,
                   help="task name (default: the log's, when replaying; required live)")
    p.add_argument("--out", required=True, type=output_file, help="the robot dataset to write (HDF5)")
    p.add_argument("--input", metavar="LOG", type=existing_file, default=None,
                   help="replay this input log headless (implies --device log; default: a live session)")
    p.add_argument("--device", choices=DEVICES, default=None, help="default: gamepads, or log with --input")
    p.add_argument("--view", choices=("ego", "third"), default="ego",
                   help="ego: each operator's egocentric view; third: a third-person view beside them")
    p.add_argument("--seed", type=non_negative_int, default=0, help="the k-th scene of the session uses seed + k")
    p.add_argument("--image-size", type=positive_int, default=224, help="the dataset's egocentric images (pixels)")
    p.add_argument("--save-log", type=output_file, default=None, help="where the live session's input log goes "
                   "(default: OUT with suffix .teleop.jsonl)")
    p.add_argument("--stream", type=existing_file, default=None,
                   help="pose stream (.npz with g1 and vega1 keypoints) for --device pose-stream (default: none)")
    p.add_argument("--gamepad-layout", type=existing_file, default=None,
                   help="JSON file with another gamepad's numbering (default: the built-in layout)")
    p.add_argument("--max-seconds", type=positive_float, default=None,
                   help="end the live session after this long (default: when the operators quit)")
    p.add_argument("--headless", action="store_true", help="no window (pose streams)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing OUT")
    p.add_argument("--quiet", action="store_true", help="do not print the session's events")
    p.set_defaults(func=_cmd_teleop)


def _cmd_teleop(args) -> int:
    device = args.device or ("log" if args.input else "gamepads")
    check_overwrite(args.out, args.overwrite)
    if device == "log":
        if not args.input:
            raise DuetValueError("--device log needs --input LOG")
        from duet_envs.teleop.session import replay_log

        summary = replay_log(args.input, args.out, overwrite=args.overwrite, task=args.task)
        if not args.quiet:
            for e in summary["events"]:
                print(e)
    else:
        if args.input:
            raise DuetValueError(f"--input replays a log; it does not go with --device {device}")
        if not args.task:
            raise DuetValueError("--task is required for a live session")
        if not (device == "pose-stream" and args.headless):
            require_module("pygame", "teleop", "live teleoperation (gamepads, keyboard, windows)")
        stream = None
        if device == "pose-stream":
            if not args.stream:
                raise DuetValueError("--device pose-stream needs --stream FILE.npz")
            from duet_envs.teleop.devices import PoseStream

            stream = PoseStream.load(args.stream)
        summary = run_live(args.task, args.out, device=device, view=args.view, seed=args.seed,
                           image_size=args.image_size, overwrite=args.overwrite, save_log=args.save_log,
                           stream=stream, gamepad_layout=args.gamepad_layout, max_seconds=args.max_seconds,
                           headless=args.headless, progress=not args.quiet)
        print(f"input log: {summary['log']}")
    fmt = lambda v: "n/a" if v is None else f"{v:.1f} s"
    print(f"takes {summary['takes']}, kept {summary['episodes_kept']} ({summary['successes']} successes), "
          f"session {summary['wall_time_s']:.1f} s, {fmt(summary['amortised_time_per_kept_s'])} per kept episode, "
          f"AT {fmt(summary['amortised_time_per_success_s'])} per success")
    print(f"wrote {args.out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """`duet teleop ARGV...`, with the `duet` command's error handling."""
    return standalone_main(register, "teleop", argv)


if __name__ == "__main__":
    sys.exit(main())

"""An episode's two egocentric cameras, side by side, as an MP4 (PyAV, the `video` extra)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from duet_envs.constants import CONTROL_HZ
from duet_envs.datasets.reader import DemoDataset


def write_mp4(frames: np.ndarray, out: str | Path, fps: int) -> Path:
    """Write (T, H, W, 3) uint8 frames to `out` as H.264 (atomically: a temporary file, renamed)."""
    try:
        import av
    except ImportError as err:
        raise ImportError("videos need PyAV: pip install 'duet-envs[video]'") from err
    out = Path(out)
    height, width = frames.shape[1:3]
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp{out.suffix}")
    with av.open(str(tmp), mode="w") as container:
        stream = container.add_stream("libx264", rate=fps)
        # H.264 in yuv420p needs even dimensions.
        stream.width, stream.height = width + width % 2, height + height % 2
        stream.pix_fmt = "yuv420p"
        for frame in frames:
            if frame.shape[:2] != (stream.height, stream.width):
                frame = np.pad(frame, ((0, stream.height - height), (0, stream.width - width), (0, 0)))
            for packet in stream.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(frame), format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    tmp.replace(out)
    return out


def episode_video(path: str | Path, episode: int, out: str | Path, fps: int | None = None) -> Path:
    """Write episode `episode` of dataset `path` to `out` (H.264, G1's camera left, Vega1's right),
    at `fps` frames per second (default the dataset's recording rate)."""
    with DemoDataset(path) as ds:
        if not 0 <= episode < len(ds):
            raise IndexError(f"episode {episode} not in {path} ({len(ds)} episodes)")
        fps = fps or int(ds.meta.get("fps", CONTROL_HZ))
        left = ds.images(episode, "g1_rgb", slice(None))
        right = ds.images(episode, "vega1_rgb", slice(None))
    return write_mp4(np.concatenate([left, right], axis=2), out, fps)  # (T, H, 2W, 3)

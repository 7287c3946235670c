"""The operators' window: each operator's egocentric view side by side (G1 left, Vega1 right),
a third-person view beside them on request, and a status line per operator (pygame).

The paper streams G1's RealSense (1920 x 1080) and Vega1's ZED (2560 x 720) to each operator's
headset; here both views share one window on the host, rendered from the robots' cameras at
`panel` size. Zoom is the operator's view only: the centre 1 / ZOOM of the frame, scaled up.
"""

from __future__ import annotations

import mujoco
import numpy as np

from duet_envs.teleop.devices import require_pygame
from duet_envs.teleop.session import OPERATORS, ZOOM

STATUS_HEIGHT = 22


def zoomed(frame: np.ndarray, factor: float = ZOOM) -> np.ndarray:
    """The centre 1/factor of `frame` (H, W, 3), scaled back to (H, W) by nearest pixels."""
    h, w = frame.shape[:2]
    ch, cw = round(h / factor), round(w / factor)
    y0, x0 = (h - ch) // 2, (w - cw) // 2
    rows = y0 + (np.arange(h) * ch) // h
    cols = x0 + (np.arange(w) * cw) // w
    return frame[rows][:, cols]


class Viewer:
    """One pygame window over a `TeleopSession`. view: "ego" or "third". panel: (height, width)."""

    def __init__(self, session, view: str = "ego", panel: tuple[int, int] = (360, 480)):
        if view not in ("ego", "third"):
            raise ValueError(f"unknown view {view!r}; expected 'ego' or 'third'")
        self.pygame = pygame = require_pygame()
        self.session = session
        env = session.env
        # The env's offscreen buffer is at least 480 x 640 (its third-person render size).
        height = min(panel[0], env.model.vis.global_.offheight)
        width = min(panel[1], env.model.vis.global_.offwidth)
        self.panel = (height, width)
        self.panels = list(OPERATORS) + (["third"] if view == "third" else [])
        self.renderer = mujoco.Renderer(env.model, height, width)
        pygame.display.init()
        self.screen = pygame.display.set_mode((width * len(self.panels), height + STATUS_HEIGHT))
        pygame.display.set_caption(f"duet teleop: {session.task}")
        try:
            pygame.font.init()
            self.font = pygame.font.Font(None, 20)
        except Exception:  # noqa: BLE001 - a window without text is still a window
            self.font = None

    def frame(self, panel: str) -> np.ndarray:
        """The (H, W, 3) image a panel shows now: a robot's camera (zoomed if its operator asked)
        or the third-person view."""
        env = self.session.env
        camera = "overview" if panel == "third" else env.robots[panel].camera
        self.renderer.update_scene(env.data, camera=camera)
        image = self.renderer.render()
        if panel != "third" and self.session.operators[panel].zoom:
            image = zoomed(image)
        return image

    def status(self, panel: str) -> str:
        s = self.session
        if panel == "third":
            return f"t {s.t:.0f}s  takes {s.takes}  kept {s.kept}  points {s.info.get('points', 0):g}"
        op = s.operators[panel]
        rec = "REC" if s.recording else ("take ended" if s.pending else "")
        return f"{panel}: {'ACTIVE' if op.active else 'paused'} {op.layer} {'zoom' if op.zoom else ''} {rec}"

    def show(self) -> None:
        pg = self.pygame
        self.screen.fill((20, 20, 24))
        h, w = self.panel
        for i, panel in enumerate(self.panels):
            surface = pg.surfarray.make_surface(np.ascontiguousarray(self.frame(panel).transpose(1, 0, 2)))
            self.screen.blit(surface, (i * w, 0))
            if self.font is not None:
                colour = (230, 80, 80) if self.session.recording else (220, 220, 220)
                self.screen.blit(self.font.render(self.status(panel), True, colour), (i * w + 6, h + 3))
        pg.display.flip()

    def close(self) -> None:
        self.renderer.close()
        self.pygame.display.quit()

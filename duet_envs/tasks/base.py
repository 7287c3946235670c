"""What a task supplies to the env: its scene, clip length, reset distribution and milestones.

A task is a small set of hooks (in dm_control's manner): `initialize_episode` draws the episode's
start from the env's seeded generator and writes it into the physics, `update` follows whatever
the milestones need across steps, `predicates` evaluates the named milestone predicates on the
current state, `object_observation` gives the object states of the `state` observation mode.
"""

from __future__ import annotations

import abc
import dataclasses
from typing import ClassVar

import mujoco
import numpy as np

from duet_envs.tasks.milestones import Milestone


@dataclasses.dataclass(frozen=True)
class RootPose:
    """A robot's root pose on the floor: x, y (m, world) and yaw (rad, about world z)."""

    x: float
    y: float
    yaw: float


@dataclasses.dataclass(frozen=True)
class UniformBox:
    """A uniform distribution over an axis-aligned box: `low` .. `high`, per component."""

    low: tuple[float, ...]
    high: tuple[float, ...]

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(np.asarray(self.low, float), np.asarray(self.high, float))


class Task(abc.ABC):
    """Base class of the four tasks. Subclasses set the class variables and the hooks."""

    name: ClassVar[str]
    scene_file: ClassVar[str]
    episode_seconds: ClassVar[float]
    milestones: ClassVar[tuple[Milestone, ...]]
    object_names: ClassVar[tuple[str, ...]] = ()

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self._object_ids = np.array([model.body(n).id for n in self.object_names], dtype=int)

    # --- hooks -----------------------------------------------------------------------------
    @classmethod
    def edit_scene(cls, spec: mujoco.MjSpec) -> None:
        """Change the scene before it compiles (variants: colours, masses, frictions)."""

    @abc.abstractmethod
    def initialize_episode(self, env, rng: np.random.Generator) -> None:
        """Draw the episode's start from `rng` and write it into `env.data` (before mj_forward)."""

    def update(self, data: mujoco.MjData) -> None:
        """Called after every env step (and after reset) to follow state across steps."""

    def predicates(self, data: mujoco.MjData) -> dict[str, bool]:
        """The milestone predicates on the current state, by milestone name."""
        return {m.name: bool(m.predicate(self, data)) for m in self.milestones}

    def diagnostics(self, data: mujoco.MjData) -> dict[str, float | int | bool]:
        """Extra task facts for `info` (counts, flags)."""
        return {}

    # --- objects ---------------------------------------------------------------------------
    def object_observation(self, data: mujoco.MjData) -> np.ndarray:
        """Position (m, world) and orientation quaternion (w, x, y, z) of each object, flattened."""
        ids = self._object_ids  # looked up once: a named lookup per object and step costs more than the copy
        return np.concatenate([data.xpos[ids], data.xquat[ids]], axis=1).ravel()

    @property
    def object_observation_size(self) -> int:
        return 7 * len(self.object_names)

    @property
    def max_episode_steps(self) -> int:
        from duet_envs.env import CONTROL_HZ

        return int(round(self.episode_seconds * CONTROL_HZ))


def free_dof(model: mujoco.MjModel, body: str) -> int:
    """Address in qvel of a free-jointed body's 6 velocities (linear first, world frame)."""
    return int(model.jnt_dofadr[model.body(body).jntadr[0]])


def perturbed(pose: RootPose, offset: UniformBox, rng: np.random.Generator) -> RootPose:
    """`pose` moved by one draw (dx, dy, dyaw) of `offset`."""
    dx, dy, dyaw = offset.sample(rng)
    return RootPose(pose.x + dx, pose.y + dy, pose.yaw + dyaw)


def home_with_arm_noise(robot, rng: np.random.Generator, noise: float) -> np.ndarray:
    """A robot's home posture with uniform noise of +-`noise` rad on each arm joint."""
    home = robot.home_qpos()
    return home + rng.uniform(-noise, noise, size=home.shape) * robot.arm_mask()


def set_free_body(model: mujoco.MjModel, data: mujoco.MjData, body: str,
                  pos: np.ndarray, quat: np.ndarray) -> None:
    """Place a free-jointed body at `pos` (m, world) with orientation `quat` (w, x, y, z), at rest."""
    jnt = model.body(body).jntadr[0]
    qadr = model.jnt_qposadr[jnt]
    vadr = model.jnt_dofadr[jnt]
    data.qpos[qadr:qadr + 3] = pos
    data.qpos[qadr + 3:qadr + 7] = quat
    data.qvel[vadr:vadr + 6] = 0.0


def yaw_quat(yaw: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of a rotation by `yaw` rad about world z."""
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])

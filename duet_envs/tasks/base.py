"""What a task supplies: its scene, its facts, its reset distribution and its milestones.

A task is a small set of hooks that take the physics, not the env (in dm_control's manner):
`initialize_episode(physics, rng)` draws the episode's start from a seeded generator and writes it
into the physics, `update(data)` follows whatever the milestones need across steps, `predicates`
evaluates the named milestone predicates on the current state, `object_observation` gives the
object states of the `state` observation mode. `Physics` is what the hooks receive: the model,
the data and one `RobotSlot` per robot (the env passes the robots' handles; the simulated human
scene passes slots for its people). Nothing here imports the env.

Each task's file is the one home of its facts, as class variables: clip lengths (robot and
human), a one-sentence description, the paper's training-table and amortised-time numbers, the
human role rotation, the simulated master camera, and the import strings of its scripted expert
and its simulated human plan (this package names policies only by import strings).
"""

from __future__ import annotations

import abc
import dataclasses
from typing import ClassVar, Mapping, Protocol

import mujoco
import numpy as np

from duet_envs.constants import CONTROL_HZ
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


class RobotSlot(Protocol):
    """One robot's place in a scene, as a task's `initialize_episode` writes into it.

    robot:        the robot's description (`duet_envs.robots.Robot`): joints, limits, home.
    finger_qpos:  (hands, 2) qpos addresses of each hand's finger joints.
    grasp_sites:  (hands,) site ids of the grasp sites (between each hand's pads).
    place(data, pose): put the root at `pose` (RootPose, world), at rest.
    set_joints(data, qpos, grasp=None): set and hold the joint positions (rad, action order) and
        the hands' grasp commands (0 open .. 1 closed).
    """

    robot: object
    finger_qpos: np.ndarray
    grasp_sites: np.ndarray

    def place(self, data: mujoco.MjData, pose: "RootPose") -> None: ...

    def set_joints(self, data: mujoco.MjData, qpos: np.ndarray, grasp: np.ndarray | None = None) -> None: ...


@dataclasses.dataclass(frozen=True)
class Physics:
    """What a task's hooks receive: the compiled model, its data, and a slot per robot by agent
    name ("g1", "vega1")."""

    model: mujoco.MjModel
    data: mujoco.MjData
    robots: Mapping[str, RobotSlot]

    def place_robot(self, name: str, pose: "RootPose") -> None:
        self.robots[name].place(self.data, pose)

    def set_robot_joints(self, name: str, qpos: np.ndarray, grasp: np.ndarray | None = None) -> None:
        self.robots[name].set_joints(self.data, qpos, grasp)


class Task(abc.ABC):
    """Base class of the four tasks. Subclasses set the class variables and the hooks.

    Class variables (the task's facts):
        name:                 the registered name ("BoardTilting"; variants "BoardTilting-OOD").
        variant_of:           a variant's task (the paper's generalisation test: other objects on the
                              same geometry), whose learned policies act on the variant unchanged;
                              None for the four tasks themselves.
        scene_file:           the MJCF scene, relative to assets/.
        description:          one sentence: what the two robots do (a dataset's task text).
        episode_seconds:      the paper's robot clip length (s); the episode's step limit.
        human_episode_seconds: the paper's human clip length (s): the robots' divided by 1.5.
        milestones:           the ordered milestones (0.5 points each).
        object_names:         bodies whose poses the `state` observation carries, in order.
        paper_act:            (B, K, H) of the paper's training table: batch size, pose history
                              and chunk length (10 Hz steps).
        paper_amortised_seconds: (robot, human) amortised time per successful demonstration (s),
                              the paper's collection-effort table.
        role_rotation_deg:    the paper's R_role per person (G1's, Vega1's): intrinsic XYZ Euler
                              angles (deg) that map a person filmed by the paper's master camera
                              into the robot's frame.
        master_camera:        the simulated master camera: (position, look-at point), world, m.
        working_yaw:          (G1's, Vega1's) world heading (rad) while each does its part: the
                              frame a simulated recording's R_role maps each person into
                              (duet_envs.human.pipeline.pose.role_rotation_from_camera).
        expert:               import string of the scripted expert ("module:Class").
        human_plan:           import string of the simulated people's plan, or None.
        revision:             the task's revision, part of its fingerprint (duet_envs.fingerprint):
                              bump it by hand when the task's scripted rules change (milestones,
                              forfeits, reset ranges) so that older datasets and runs show as stale.
        overview_camera:      the third-person camera "overview": (position, look-at point), world,
                              m, framing both robots; None keeps the arena's (duet_envs.scene).
        watches_physics_steps: whether `physics_step` is called after every physics step (the env
                              then steps one timestep at a time, not a control step's at once).
    """

    name: ClassVar[str]
    variant_of: ClassVar[str | None] = None
    scene_file: ClassVar[str]
    description: ClassVar[str]
    episode_seconds: ClassVar[float]
    human_episode_seconds: ClassVar[float]
    milestones: ClassVar[tuple[Milestone, ...]]
    object_names: ClassVar[tuple[str, ...]] = ()
    paper_act: ClassVar[tuple[int, int, int]]
    paper_amortised_seconds: ClassVar[tuple[float, float]]
    role_rotation_deg: ClassVar[tuple[tuple[float, float, float], tuple[float, float, float]]]
    master_camera: ClassVar[tuple[tuple[float, float, float], tuple[float, float, float]]]
    working_yaw: ClassVar[tuple[float, float]]
    expert: ClassVar[str]
    human_plan: ClassVar[str | None] = None
    revision: ClassVar[int] = 1
    overview_camera: ClassVar[tuple[tuple[float, float, float], tuple[float, float, float]] | None] = None
    watches_physics_steps: ClassVar[bool] = False

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self._object_ids = np.array([model.body(n).id for n in self.object_names], dtype=int)

    # --- hooks -----------------------------------------------------------------------------
    @classmethod
    def edit_scene(cls, spec: mujoco.MjSpec) -> None:
        """Change the scene before it compiles (variants: colours, masses, frictions)."""

    @abc.abstractmethod
    def initialize_episode(self, physics: Physics, rng: np.random.Generator) -> None:
        """Draw the episode's start from `rng` and write it into `physics` (before mj_forward)."""

    def physics_step(self, data: mujoco.MjData) -> None:
        """Called after every physics step (`mj_step`, one timestep) when `watches_physics_steps`
        is set, before `update`: for facts a 0.1 s step could miss (a contact that comes and goes
        within it). `data.contact` then holds every contact that produced force in that step."""

    def update(self, data: mujoco.MjData) -> None:
        """Called after every env step (and after reset) to follow state across steps."""

    def forfeited(self, data: mujoco.MjData) -> bool:
        """Whether the episode has lost every point for good (checked after `update`, every step).
        Default: never."""
        return False

    def predicates(self, data: mujoco.MjData) -> dict[str, bool]:
        """The milestone predicates on the current state, by milestone name."""
        return {m.name: bool(m.predicate(self, data)) for m in self.milestones}

    def progress(self, data: mujoco.MjData, stage: int) -> float:
        """Shaped progress in [0, 1] toward milestone `stage` + 1 (stage = milestones achieved so
        far), for `reward_mode="dense"` (`duet_envs.tasks.shaping`). Each task tables its terms."""
        return 0.0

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

    @classmethod
    def clip_steps(cls) -> int:
        """The robot clip length in env steps (10 Hz)."""
        return int(round(cls.episode_seconds * CONTROL_HZ))

    @classmethod
    def human_clip_steps(cls) -> int:
        """The paper's human clip length in 10 Hz steps (the robots' divided by 1.5)."""
        return int(round(cls.human_episode_seconds * CONTROL_HZ))

    @property
    def max_episode_steps(self) -> int:
        return self.clip_steps()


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

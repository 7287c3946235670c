"""Simulated human-human demonstrations: two people in a task scene, three RGB-D cameras.

    from duet_envs.human.sim.scene import HumanScene, ground_truth_keypoints
    scene = HumanScene("BoardTilting")
    episode = scene.run(seed=0)                  # milestones, camera frames, ground truth
    kps = ground_truth_keypoints("BoardTilting", seed=0)   # {"g1": (T, 70, 3), "vega1": ...}

The scene is the task's own MJCF (its `edit_scene` hook applied) with two people
(duet_envs.human.sim.body) instead of the robots, attached under the robots' prefixes "g1/" and
"vega1/" with the robots' finger names, so that the task's milestone predicates (contacts of
finger pads, "no Vega1 geom touches") run unchanged on the people: an episode is scored by the same
code as the robots'. The task's `initialize_episode` draws the objects from the same seeded
generator as `DuetEnv.reset(seed)` (gymnasium's seeding), so seed s lays out the same objects for
the robots and for the people; the people's own variation comes from a second stream.

Time: physics at the robots' step (the arena's); the hands (mocap bodies) follow the plan at every physics step,
the milestones are latched every 0.1 s as `DuetEnv.step` does; the cameras run at 15 Hz
(the paper's RealSense rate), the head cameras a few milliseconds out of phase with the master
(the soft time alignment the pipeline undoes by nearest-frame matching).

Cameras: the master (640 x 480, fovy 42.6 degrees: fx = fy = 615 px, a RealSense D435's colour
camera; principal point at the image centre) stands where both people are in view, the G1
person on the image's left (the paper binds roles by sorting boxes by centre x); depth is MuJoCo's
linear depth (m, along the optical axis), 0 where nothing is within MAX_DEPTH, then, by default,
the noise, dropouts and 1 mm quantisation of a D435's depth (`depth_noise`;
duet_envs.human.pipeline.depth.D435Noise, from a stream seeded by the episode's seed: about
1.0 cm of noise at 2 m here), which the pipeline's depth filters then meet. A head camera on
each person (58 degrees, forward and 20 degrees down from the head). Shadows, MSAA and
reflections stay off (the arena's render settings): the pipeline needs none of them, and they
only add render time.

Ground truth for other consumers (retargeting): `ground_truth_keypoints(task, seed)` returns per
person the 70 mhr70 keypoints per 10 Hz step, world frame (x, y, z in metres, z up), at
t = k / 10, k = 0 .. clip * 10 - 1 (the human dataset's frames); `Episode.control_keypoints`
holds the same, `Episode.keypoints` the same at the camera frames.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import mujoco
import numpy as np

from duet_envs.errors import DuetValueError
from duet_envs.constants import AGENTS, CONTROL_HZ
from duet_envs.registration import load
from duet_envs.scene import look_at_xyaxes
from duet_envs.tasks.base import Physics, RootPose
from duet_envs.tasks.milestones import MilestoneLatch
from duet_envs.human.sim.body import (
    GRIP,
    GRIP_GROUP,
    SIDES,
    BodyMesh,
    build_person,
    forward,
)
from duet_envs.human.pipeline.calibration import Intrinsics
from duet_envs.human.pipeline.depth import D435Noise

CAMERA_HZ = 15.0
MASTER_SIZE = (480, 640)            # (height, width)
MASTER_FOVY_DEG = 2 * np.degrees(np.arctan(240.0 / 615.0))
MAX_DEPTH = 8.0                      # m: a RealSense D435 reads nothing beyond about this
HEAD_PHASE_S = {"g1": 0.011, "vega1": 0.023}
ROLES = AGENTS  # each person stands in for the robot of the same name


def human_tasks() -> tuple[str, ...]:
    """The tasks that have simulated human demonstrators (a `human_plan` in their task file)."""
    from duet_envs.registration import TASKS, make_task

    return tuple(name for name in TASKS if make_task(name).human_plan)


class _PersonSlot:
    """A person's place in the human scene, as a task's `initialize_episode` writes into it: the
    robot's description (so that the task's draws are the same as for the robots), the grip's
    finger joints and grasp sites (named as the robot's), the root pose kept in `placed` (a plan
    may start its person where the task placed the robot) and joint positions ignored (a person
    has no robot joints)."""

    def __init__(self, model: mujoco.MjModel, name: str, placed: dict[str, RootPose]):
        from duet_envs.robots import ROBOTS

        self.robot = ROBOTS[name]
        self.name = name
        self.placed = placed
        self.finger_qpos = np.array([[model.jnt_qposadr[model.joint(f"{name}/{f}").id] for f in pair]
                                     for pair in self.robot.finger_joints])
        self.grasp_sites = np.array([model.site(f"{name}/{s}").id for s in self.robot.grasp_sites])

    def place(self, data, pose: RootPose) -> None:
        self.placed[self.name] = pose

    def set_joints(self, data, qpos, grasp=None) -> None:
        pass


@dataclasses.dataclass
class Episode:
    """One simulated human episode.

    times:      (T,) master camera timestamps (s from the episode's start)
    master_rgb: (T, H, W, 3) uint8 (None if not rendered); master_depth: (T, H, W) float32 m (0 invalid)
    segmentation: (T, H, W) int8: 0 nobody, 1 the G1 person, 2 the Vega1 person (visible pixels)
    head_times: {role: (T,)}; head_rgb: {role: (T, h, w, 3) uint8}
    keypoints:  {role: (T, 70, 3)} mhr70, world (m) at the master frames
    control_keypoints: {role: (steps, 70, 3)} the same at the 10 Hz steps, t = k / 10
    vertices:   {role: list of (V, 3)} world mesh vertices at the master frames (if kept)
    milestones: (steps, n) bool latched per 0.1 s step; info: the last step's milestone info
    objects:    (steps, n) the task's object observation (`Task.object_observation`, as the robot
                datasets' obs/objects) at the start of each 0.1 s step, t = k / 10
    """

    task: str
    seed: int
    times: np.ndarray
    master_rgb: np.ndarray | None
    master_depth: np.ndarray
    segmentation: np.ndarray
    head_times: dict[str, np.ndarray]
    head_rgb: dict[str, np.ndarray]
    keypoints: dict[str, np.ndarray]
    vertices: dict[str, list]
    control_keypoints: dict[str, np.ndarray]
    milestones: np.ndarray
    milestone_names: list[str]
    objects: np.ndarray
    info: dict[str, Any]
    master_intrinsics: Intrinsics
    master_pose: tuple[np.ndarray, np.ndarray]   # camera position (3,) and optical rotation (3, 3), world
    head_intrinsics: Intrinsics

    @property
    def success(self) -> bool:
        return bool(self.info["is_success"])


class HumanScene:
    """A task scene with two simulated people and the three cameras.

    task: a task with a human plan (`human_tasks()`); master_size: (height, width) of the master
    camera (the paper's 640 x 480 by default; smaller in tests); head_size: the head cameras'
    (height, width), the dataset's egocentric image size; 0 or (0, 0): no head cameras are
    rendered (their frames are empty, `head_intrinsics` None)."""

    def __init__(self, task: str = "BoardTilting", master_size: tuple[int, int] = MASTER_SIZE,
                 head_size: tuple[int, int] | int = 224, depth_noise: bool = True):
        from duet_envs.registration import canonical_task_name, make_task
        from duet_envs.robots import ROBOTS

        task = canonical_task_name(task)
        task_cls = make_task(task)
        if not task_cls.human_plan:
            raise DuetValueError(f"no simulated human demonstrators for {task!r}; they exist for {sorted(human_tasks())}")
        if isinstance(head_size, (int, np.integer)):
            head_size = (int(head_size), int(head_size))
        self.task_name = task
        self.master_size = tuple(int(v) for v in master_size)
        self.head_size = tuple(int(v) for v in head_size)
        spec = mujoco.MjSpec.from_file(str(__import__("duet_envs._assets", fromlist=["asset_path"]).asset_path(
            task_cls.scene_file)))
        self.mesh = BodyMesh()
        for role in ROLES:
            frame = spec.worldbody.add_frame(name=f"{role}_mount")
            spec.attach(build_person(role, self.mesh, ROBOTS[role].finger_joints), prefix=f"{role}/", frame=frame)
        pos, target = task_cls.master_camera
        h, w = self.master_size
        # fovy scales with the image height so that fx = 615 px at 640 x 480 whatever the size.
        spec.worldbody.add_camera(name="master", pos=list(pos), xyaxes=list(look_at_xyaxes(pos, target)), fovy=MASTER_FOVY_DEG)
        spec.visual.global_.offheight = max(int(spec.visual.global_.offheight), h, self.head_size[0])
        spec.visual.global_.offwidth = max(int(spec.visual.global_.offwidth), w, self.head_size[1])
        spec.visual.map.znear = 0.005
        task_cls.edit_scene(spec)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.task = task_cls(self.model)
        self.clip_seconds = task_cls.human_episode_seconds
        self.plan = load(task_cls.human_plan)()
        self.n_substeps = int(round(1.0 / CONTROL_HZ / self.model.opt.timestep))
        self.placed: dict[str, RootPose] = {}
        self.physics = Physics(self.model, self.data, {name: _PersonSlot(self.model, name, self.placed) for name in ROLES})
        self._latch = MilestoneLatch(self.task.milestones)
        self._mocap = {role: {seg: int(self.model.body_mocapid[self.model.body(f"{role}/{seg}").id])
                              for seg in self._segments()} for role in ROLES}
        self._grip_act = {role: [[self.model.actuator(f"{role}/{f}").id for f in pair]
                                 for pair in ROBOTS[role].finger_joints] for role in ROLES}
        self._person_of_body = np.zeros(self.model.nbody, np.int8)
        for b in range(self.model.nbody):
            name = self.model.body(b).name
            for k, role in enumerate(ROLES):
                if name.startswith(f"{role}/"):
                    self._person_of_body[b] = k + 1
        self.master_camera = self.model.camera("master").id
        self.head_cameras = {role: self.model.camera(f"{role}/head_camera").id for role in ROLES}
        self.master_intrinsics = camera_intrinsics(self.model, self.master_camera, *self.master_size)
        # The master's depth as a D435 gives it (duet_envs.human.pipeline.depth); None: exact.
        self.depth_noise = D435Noise(fx=self.master_intrinsics.fx) if depth_noise else None
        self._depth_rng = np.random.default_rng(0)
        # (0, 0): no head cameras (a recording for the state track, which reads no images).
        self.head_intrinsics = (camera_intrinsics(self.model, self.head_cameras["g1"], *self.head_size)
                                if all(self.head_size) else None)
        self._option = mujoco.MjvOption()
        self._option.geomgroup[GRIP_GROUP] = 0
        self._master_renderer: mujoco.Renderer | None = None
        self._head_renderer: mujoco.Renderer | None = None
        # The master camera's pose is known from the start (`master_pose`).
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)

    @staticmethod
    def _segments():
        from duet_envs.human.sim.body import SEGMENTS

        return SEGMENTS

    # -- episode ------------------------------------------------------------------------------
    def reset(self, seed: int) -> None:
        from gymnasium.utils import seeding

        mujoco.mj_resetData(self.model, self.data)
        # The depth noise has a stream of its own, so the plan's draws do not depend on it.
        self._depth_rng = np.random.default_rng([int(seed), 435])
        self.placed.clear()
        rng, _ = seeding.np_random(seed)  # DuetEnv.reset(seed)'s generator: the same object layout
        self.task.initialize_episode(self.physics, rng)
        mujoco.mj_forward(self.model, self.data)
        self.plan.reset(self, np.random.default_rng([int(seed), 0x48554D]))
        self.t = 0.0
        self._apply(self.t, full_body=True)
        # Grips start on their targets, fingers where their command puts them.
        for role in ROLES:
            for side in SIDES:
                jnt = self.model.body(f"{role}/{side}_grip").jntadr[0]
                adr = self.model.jnt_qposadr[jnt]
                m = self._mocap[role][f"{side}_hand"]
                self.data.qpos[adr:adr + 3] = self.data.mocap_pos[m]
                self.data.qpos[adr + 3:adr + 7] = self.data.mocap_quat[m]
            for hand, side in enumerate(SIDES):
                q = GRIP.joint_target(np.array(self._posture(role, 0.0).grip[side]))
                start = getattr(self.plan, "initial_finger_q", lambda r, s: None)(role, side)
                q = q if start is None else max(float(q), start)
                for a in self._grip_act[role][hand]:
                    self.data.qpos[self.model.jnt_qposadr[self.model.actuator_trnid[a, 0]]] = q
        mujoco.mj_forward(self.model, self.data)
        self.task.update(self.data)
        self._latch.reset()
        self._latch.update(self.task, self.data)

    def _posture(self, role: str, t: float):
        return self.plan.posture(role, t)

    def skeletons(self, t: float) -> dict:
        return {role: forward(self._posture(role, t)) for role in ROLES}

    def _apply(self, t: float, full_body: bool) -> dict | None:
        """Set the hands (and, with full_body, every segment) and grip commands for time t."""
        skeletons = {}
        for role in ROLES:
            posture = self._posture(role, t)
            if full_body:
                sk = forward(posture)
                skeletons[role] = sk
                frames = sk.frames
            else:
                from duet_envs.human.sim.body import GRIP as _G

                frames = {f"{side}_hand": (posture.hands[side][0] - posture.hands[side][1][:, 0] * _G.site_ahead_of_palm,
                                           posture.hands[side][1]) for side in SIDES}
            quat = np.zeros(4)
            for seg, (origin, rot) in frames.items():
                m = self._mocap[role][seg]
                self.data.mocap_pos[m] = origin
                mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot).ravel())
                self.data.mocap_quat[m] = quat
            for hand, side in enumerate(SIDES):
                self.data.ctrl[self._grip_act[role][hand]] = GRIP.joint_target(np.array(posture.grip[side]))
        return skeletons

    def _bad_warnings(self) -> int:
        w = self.data.warning
        return int(w[mujoco.mjtWarning.mjWARN_BADQACC].number + w[mujoco.mjtWarning.mjWARN_BADQPOS].number
                   + w[mujoco.mjtWarning.mjWARN_BADQVEL].number)

    @property
    def achieved(self) -> dict[str, bool]:
        """Milestone name -> achieved so far this episode."""
        return self._latch.achieved

    def info(self) -> dict[str, Any]:
        out = self._latch.info()
        out.update(self.task.diagnostics(self.data))
        return out

    # -- cameras ------------------------------------------------------------------------------
    def render_master(self, color: bool = True) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
        """(rgb (H, W, 3) uint8 or None without `color`, depth (H, W) float32 m with 0 = invalid,
        person ids (H, W) int8)."""
        if self._master_renderer is None:
            self._master_renderer = mujoco.Renderer(self.model, *self.master_size)
        r = self._master_renderer
        rgb = None
        if color:
            r.update_scene(self.data, camera=self.master_camera, scene_option=self._option)
            rgb = r.render()
        r.enable_depth_rendering()
        r.update_scene(self.data, camera=self.master_camera, scene_option=self._option)
        depth = r.render().astype(np.float32)
        r.disable_depth_rendering()
        r.enable_segmentation_rendering()
        r.update_scene(self.data, camera=self.master_camera, scene_option=self._option)
        seg = r.render()
        r.disable_segmentation_rendering()
        depth[~(depth < MAX_DEPTH)] = 0.0
        if self.depth_noise is not None:
            depth = self.depth_noise.apply(depth, self._depth_rng)
        ids = seg[..., 0]
        is_geom = (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids >= 0)
        person = np.zeros(ids.shape, np.int8)
        person[is_geom] = self._person_of_body[self.model.geom_bodyid[ids[is_geom]]]
        return rgb, depth, person

    def render_head(self, role: str) -> np.ndarray:
        if self._head_renderer is None:
            self._head_renderer = mujoco.Renderer(self.model, *self.head_size)
        self._head_renderer.update_scene(self.data, camera=self.head_cameras[role], scene_option=self._option)
        return self._head_renderer.render()

    def master_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The master camera's position and optical-frame rotation (columns: x right, y down,
        z forward, in world), after mj_forward/kinematics."""
        pos = self.data.cam_xpos[self.master_camera].copy()
        rot = self.data.cam_xmat[self.master_camera].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
        return pos, rot

    def run(self, seed: int, *, render: bool = True, keep_vertices: bool = True,
            max_seconds: float | None = None, callback=None, master_rgb: bool = True,
            on_frame=None) -> Episode:
        """Play one episode: the plan, the physics, the milestones, and (with render) the frames of
        the three cameras. max_seconds cuts the clip short (tests); callback(scene) runs after every
        0.1 s step; on_frame(scene, person ids (H, W), skeletons) after every master frame (an
        estimator can run there instead of keeping every frame's meshes); master_rgb=False skips the master's colour image (the pipeline reads its depth
        only; the colour is for a real detector)."""
        self.reset(seed)
        dt = self.model.opt.timestep
        clip = self.clip_seconds if max_seconds is None else min(self.clip_seconds, max_seconds)
        n_steps = int(round(clip * CONTROL_HZ))
        n_frames = int(np.floor(clip * CAMERA_HZ + 1e-9))
        frame_times = np.arange(n_frames) / CAMERA_HZ
        head_times = {role: frame_times + HEAD_PHASE_S[role] if all(self.head_size) else frame_times[:0]
                      for role in ROLES}
        rgb, depth, seg = [], [], []
        heads = {role: [] for role in ROLES}
        keypoints = {role: [] for role in ROLES}
        vertices = {role: [] for role in ROLES}
        milestones = []
        names = [m.name for m in self.task.milestones]
        # Events on the physics clock: camera frames and head frames, in time order.
        events = sorted([(t, 0, None) for t in frame_times] + [(t, 1, role) for role in ROLES for t in head_times[role]])
        k_event = 0
        step_count = 0
        substep = 0
        unstable = False
        warnings_before = self._bad_warnings()
        control_keypoints = {role: [] for role in ROLES}
        objects = []
        while step_count < n_steps:
            if substep % self.n_substeps == 0:
                for role, sk in self.skeletons(self.t).items():
                    control_keypoints[role].append(sk.keypoints)
                objects.append(self.task.object_observation(self.data))
            while render and k_event < len(events) and events[k_event][0] <= self.t + 1e-9:
                t_ev, kind, role = events[k_event]
                k_event += 1
                skel = self._apply(self.t, full_body=True)
                mujoco.mj_kinematics(self.model, self.data)
                mujoco.mj_camlight(self.model, self.data)
                if kind == 0:
                    a, b, c = self.render_master(color=master_rgb)
                    rgb.append(a)
                    depth.append(b)
                    seg.append(c)
                    for r in ROLES:
                        keypoints[r].append(skel[r].keypoints)
                        if keep_vertices:
                            vertices[r].append(self.mesh.vertices(skel[r]).astype(np.float32))
                    if on_frame is not None:
                        on_frame(self, c, skel)
                else:
                    heads[role].append(self.render_head(role))
            self._apply(self.t, full_body=False)
            mujoco.mj_step(self.model, self.data)
            if self.task.watches_physics_steps:
                self.task.physics_step(self.data)
            substep += 1
            self.t = substep * dt
            if self._bad_warnings() > warnings_before or not (
                    np.isfinite(self.data.qpos).all() and np.isfinite(self.data.qvel).all()):
                # As DuetEnv: an instability ends the episode (MuJoCo may have reset the state).
                unstable = True
                break
            if substep % self.n_substeps == 0:
                step_count += 1
                self.task.update(self.data)
                self._latch.update(self.task, self.data)
                milestones.append([self.achieved[n] for n in names])
                self.plan.observe(self, self.t)
                if callback is not None:
                    callback(self)
        info = self.info()
        info["physics_unstable"] = unstable
        if unstable:
            info["is_success"] = False
        mujoco.mj_forward(self.model, self.data)
        n = len(rgb)
        h, w = self.master_size
        return Episode(
            task=self.task_name, seed=int(seed), times=frame_times[:n],
            master_rgb=np.asarray(rgb, np.uint8).reshape(n, h, w, 3) if master_rgb else None,
            master_depth=np.asarray(depth, np.float32).reshape(n, h, w),
            segmentation=np.asarray(seg, np.int8).reshape(n, h, w),
            head_times={r: head_times[r][:len(heads[r])] for r in ROLES},
            head_rgb={r: np.asarray(heads[r], np.uint8).reshape(len(heads[r]), *self.head_size, 3) for r in ROLES},
            keypoints={r: np.asarray(keypoints[r]).reshape(n, 70, 3) for r in ROLES}, vertices=vertices,
            control_keypoints={r: np.asarray(control_keypoints[r]).reshape(-1, 70, 3) for r in ROLES},
            milestones=np.asarray(milestones, bool).reshape(len(milestones), len(names)), milestone_names=names,
            objects=np.asarray(objects, np.float64).reshape(len(objects), self.task.object_observation_size),
            info=info, master_intrinsics=self.master_intrinsics, master_pose=self.master_pose(),
            head_intrinsics=self.head_intrinsics)

    def close(self) -> None:
        for r in (self._master_renderer, self._head_renderer):
            if r is not None:
                r.close()
        self._master_renderer = self._head_renderer = None


def camera_intrinsics(model: mujoco.MjModel, camera: int, height: int, width: int) -> Intrinsics:
    """Pinhole intrinsics of a MuJoCo camera rendered at (height, width): square pixels, the
    vertical field of view fixing the focal length, the principal point at the image centre. Pixel
    coordinates here put pixel i's centre at i (the convention of the pipeline's z-buffer), so the
    centre is at (W - 1) / 2, (H - 1) / 2."""
    fovy = np.radians(model.cam_fovy[camera])
    f = (height / 2) / np.tan(fovy / 2)
    return Intrinsics(fx=float(f), fy=float(f), cx=(width - 1) / 2, cy=(height - 1) / 2, width=int(width),
                      height=int(height))


def ground_truth_keypoints(task: str, seed: int, scene: HumanScene | None = None) -> dict[str, np.ndarray]:
    """Per person ("g1", "vega1"), the 70 mhr70 keypoints (T, 70, 3) of episode `seed` of `task`,
    world frame (x, y, z in metres, z up), at the 10 Hz steps t = k / 10, k = 0 .. clip * 10 - 1
    (the same instants as the human dataset's frames). The episode is simulated without rendering
    (a plan may look at where an object really is, e.g. the doll before the handover). Pass a
    `scene` to reuse its compiled model."""
    scene = scene or HumanScene(task, master_size=(48, 64), head_size=8)
    return scene.run(seed, render=False, keep_vertices=False).control_keypoints

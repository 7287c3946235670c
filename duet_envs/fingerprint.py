"""Task fingerprints: which physics a dataset, a trained run or a result was made against.

A dataset recorded (or a policy trained) before a change to a task's physics or rules describes
other physics: replaying it no longer reaches its milestones, and a policy trained on it learns
the old scene. `task_fingerprint(model, task_cls)` is a short hex digest (16 hex characters of a
SHA-256) of:

- the task's `name` (so that variants, BoardTilting-OOD, get their own) and its `revision`
  (`Task.revision`, a class variable bumped by hand when the task's scripted rules change:
  milestones, forfeits, reset ranges that do not show in the scene);
- the compiled scene's physics, as numbers (`PHYSICS_FIELDS`): the simulation options
  (timestep, integrator, cone, impratio, gravity, solver settings, flags), every body (tree,
  pose, mass, inertia, mocap), joint (type, axis, position, range, stiffness, solver
  parameters) and degree of freedom (armature, damping, friction loss), every geom (type, size,
  pose, body, contype / conaffinity, condim, priority, friction, solver parameters, margin, gap),
  site (the grasp and task sites), mesh (vertices, faces), actuator (transmission, dynamics,
  gain and bias types and parameters, gear, ranges), tendon, equality, contact pair and
  exclusion, qpos0; and the element names (bodies, joints, geoms, sites, actuators);
- the egocentric cameras' placement (cameras mounted on a robot: body, pose, fovy, mode), the
  viewpoint of the images the datasets store.

Not covered: colours, materials, textures, lights, the world's cameras (the third-person
"overview") and render settings: they change no trajectory (BoardTilting-OOD differs from
BoardTilting by its name).

Canonical bytes, so that the digest is the same in every process and on every machine that
compiles the scene to the same numbers: each array is taken from the compiled `MjModel` (no
pointers), integers as little-endian int64, floats as little-endian float32 after flushing
|x| < 1e-12 to +0.0 (the last bits of the compiler's float64 arithmetic, which may differ between
platforms, do not count; no text formatting of floats is involved); each array's field name and
shape go into the hash before its bytes. A MuJoCo upgrade that compiles the scene to other
numbers changes the fingerprint, rightly: that is other physics.

`fingerprint_of(task)` is the fingerprint of the env `DuetEnv(task)` builds, without building an
env (the scene compiled once per process and task). `check_fingerprint` is what the consumers of
stored data do (`duet demos replay`, `duet train`, `duet eval --policy RUN`): a stored
fingerprint other than the current one, or none (a file older than fingerprints), raises
`StaleFingerprintError` unless `allow_stale` (the `--allow-stale` option), which warns instead.
"""

from __future__ import annotations

import functools
import hashlib
import warnings

import mujoco
import numpy as np

from duet_envs.errors import DuetValueError

SCHEMA = b"duet-task-fingerprint/1"
DIGEST_CHARS = 16
TINY = 1e-12

# MjModel fields hashed, by element (attribute names of mujoco.MjModel). A field that the
# installed MuJoCo lacks is skipped.
PHYSICS_FIELDS: tuple[str, ...] = (
    "qpos0", "qpos_spring",
    "body_parentid", "body_mocapid", "body_pos", "body_quat", "body_ipos", "body_iquat", "body_mass",
    "body_inertia", "body_gravcomp",
    "jnt_type", "jnt_bodyid", "jnt_qposadr", "jnt_pos", "jnt_axis", "jnt_limited", "jnt_range", "jnt_stiffness",
    "jnt_margin", "jnt_solref", "jnt_solimp", "jnt_actfrclimited", "jnt_actfrcrange", "jnt_actgravcomp",
    "dof_armature", "dof_damping", "dof_frictionloss", "dof_solref", "dof_solimp",
    "geom_type", "geom_bodyid", "geom_dataid", "geom_contype", "geom_conaffinity", "geom_condim", "geom_priority",
    "geom_solmix", "geom_solref", "geom_solimp", "geom_margin", "geom_gap", "geom_friction", "geom_size",
    "geom_pos", "geom_quat", "geom_fluid",
    "site_type", "site_bodyid", "site_size", "site_pos", "site_quat",
    "mesh_vertadr", "mesh_vertnum", "mesh_faceadr", "mesh_facenum", "mesh_vert", "mesh_face",
    "hfield_size", "hfield_nrow", "hfield_ncol", "hfield_data",
    "actuator_trntype", "actuator_dyntype", "actuator_gaintype", "actuator_biastype", "actuator_trnid",
    "actuator_ctrllimited", "actuator_forcelimited", "actuator_actlimited", "actuator_dynprm",
    "actuator_gainprm", "actuator_biasprm", "actuator_ctrlrange", "actuator_forcerange", "actuator_actrange",
    "actuator_gear", "actuator_cranklength", "actuator_actearly",
    "tendon_adr", "tendon_num", "tendon_limited", "tendon_range", "tendon_stiffness", "tendon_damping",
    "tendon_frictionloss", "tendon_lengthspring", "tendon_solref_lim", "tendon_solimp_lim", "tendon_margin",
    "wrap_type", "wrap_objid", "wrap_prm",
    "eq_type", "eq_obj1id", "eq_obj2id", "eq_active0", "eq_solref", "eq_solimp", "eq_data",
    "pair_dim", "pair_geom1", "pair_geom2", "pair_signature", "pair_solref", "pair_solreffriction",
    "pair_solimp", "pair_margin", "pair_gap", "pair_friction",
    "exclude_signature",
)
OPTION_FIELDS: tuple[str, ...] = (
    "timestep", "impratio", "tolerance", "ls_tolerance", "noslip_tolerance", "ccd_tolerance", "gravity", "wind",
    "magnetic", "density", "viscosity", "o_margin", "o_solref", "o_solimp", "o_friction", "integrator", "cone",
    "jacobian", "solver", "iterations", "ls_iterations", "noslip_iterations", "ccd_iterations", "disableflags",
    "enableflags", "disableactuator",
)
CAMERA_FIELDS: tuple[str, ...] = ("cam_bodyid", "cam_mode", "cam_pos", "cam_quat", "cam_fovy")
NAMED_ELEMENTS = (mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_GEOM,
                  mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_ACTUATOR)


class StaleFingerprintError(DuetValueError):
    """A dataset or run whose task fingerprint is not the current env's (or that has none)."""


class StaleFingerprintWarning(UserWarning):
    """The same, let through by `--allow-stale`."""


def _canonical(value) -> tuple[str, bytes]:
    a = np.asarray(value)
    if a.dtype.kind == "f":
        a = a.astype(np.float64)
        a = np.where(np.abs(a) < TINY, 0.0, a) + 0.0  # + 0.0: -0.0 becomes +0.0
        return "f4", np.ascontiguousarray(a, dtype="<f4").tobytes()
    if a.dtype.kind in "iub":
        return "i8", np.ascontiguousarray(a, dtype="<i8").tobytes()
    raise TypeError(f"cannot fingerprint an array of dtype {a.dtype}")


def _update(h, label: str, value) -> None:
    kind, data = _canonical(value)
    h.update(f"{label}|{kind}|{np.shape(value)}|".encode())
    h.update(data)


def task_fingerprint(model: mujoco.MjModel, task_cls) -> str:
    """The fingerprint of `task_cls` (a Task class) on its compiled scene `model`: 16 hex
    characters (what it covers: the module docstring)."""
    h = hashlib.sha256(SCHEMA)
    h.update(f"|task={task_cls.name}|revision={int(getattr(task_cls, 'revision', 1))}|".encode())
    for field in OPTION_FIELDS:
        if hasattr(model.opt, field):
            _update(h, f"opt.{field}", getattr(model.opt, field))
    for field in PHYSICS_FIELDS:
        if hasattr(model, field):
            _update(h, field, getattr(model, field))
    mounted = np.flatnonzero(model.cam_bodyid != 0)  # the robots' cameras, not the world's
    for field in CAMERA_FIELDS:
        _update(h, field, getattr(model, field)[mounted])
    for obj in NAMED_ELEMENTS:
        count = {mujoco.mjtObj.mjOBJ_BODY: model.nbody, mujoco.mjtObj.mjOBJ_JOINT: model.njnt,
                 mujoco.mjtObj.mjOBJ_GEOM: model.ngeom, mujoco.mjtObj.mjOBJ_SITE: model.nsite,
                 mujoco.mjtObj.mjOBJ_ACTUATOR: model.nu}[obj]
        names = "\0".join(mujoco.mj_id2name(model, obj, i) or "" for i in range(count))
        h.update(f"|names.{obj.name}|".encode() + names.encode())
    return h.hexdigest()[:DIGEST_CHARS]


@functools.lru_cache(maxsize=None)
def fingerprint_of(task: str) -> str:
    """The fingerprint `DuetEnv(task).fingerprint` has, without building an env (task: a name or
    a registered id). Computed once per process and task."""
    from duet_envs.registration import canonical_task_name, make_task
    from duet_envs.scene import compile_task_scene

    task_cls = make_task(canonical_task_name(task))
    return task_fingerprint(compile_task_scene(task_cls), task_cls)


def check_fingerprint(stored: str | None, current: str, *, source: str, task: str, kind: str = "dataset",
                      allow_stale: bool = False) -> bool:
    """Check a stored fingerprint against the current env's. Returns True when they match;
    otherwise raises `StaleFingerprintError` (one line naming `source`, the stored and the
    current fingerprint, and the remedy), or with `allow_stale` warns
    (`StaleFingerprintWarning`) and returns False.

    source: the file or run directory. kind: "dataset" (remedy: re-record it) or "run"
    (remedy: retrain it on data recorded now)."""
    if stored == current:
        return True
    redo = "re-record it" if kind == "dataset" else "retrain it on data recorded now"
    if not stored:
        what = (f"{source}: this {kind} has no task fingerprint (it predates fingerprints), so it may describe "
                f"other physics than the current {task} env (fingerprint {current})")
    else:
        what = (f"{source}: this {kind} was made with {task} fingerprint {stored}, the current env's is {current} "
                f"(the task's physics or rules changed since)")
    if not allow_stale:
        raise StaleFingerprintError(f"{what}; {redo}, or pass --allow-stale to use it anyway")
    warnings.warn(f"{what}; using it anyway (--allow-stale)", StaleFingerprintWarning, stacklevel=2)
    return False

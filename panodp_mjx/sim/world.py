"""Builds one MJCF world (drones + obstacles) with mujoco.MjSpec and records its static index metadata.

Every simulated world, whatever its layout, is made here, so the model structure is the same everywhere:

* option: Euler integrator, timestep = ctrl_dt / n_substeps, contacts and constraints disabled (collisions are
  metrics, not physics), gravity (0, 0, -g); opt.jacobian and eulerdamp from DynamicsConfig (jacobian,
  implicit_damping).
* worldbody: an optional floor plane (geom group 0), static obstacles (geom group 0) and mocap obstacle bodies
  (geom group 0, one geom each).
* drone_i (i = 0..N-1): a body at its start position with three slide joints (world x, y, z) named
  ``drone_i_x/y/z`` and one collision-proxy sphere ``drone_i_proxy`` (group 1, radius r). Visual geoms, if any,
  live in group 2 (not sensed). qpos of drone i is its displacement from the start, so
  ``pos_w = body_pos + qpos[qpos_adr]``; qvel is its world velocity.
* three actuators per drone (``drone_i_ax/ay/az``): general, dyntype filterexact with time constant 1/k (thrust
  lag), gain = mass, so ``ctrl`` is the commanded thrust acceleration in m/s^2 (world frame, gravity included)
  and ``act`` is the lagged thrust acceleration.
* dof damping = mass * k_drag gives drag -k_drag*v per unit mass; the wind part +k_drag*wind and random
  disturbances enter through ``qfrc_applied``.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import mujoco
import numpy as np

from panodp_mjx.config import DynamicsConfig
from panodp_mjx.errors import SceneError

AXES = ("x", "y", "z")
GROUP_OBSTACLE = 0
GROUP_DRONE = 1
GROUP_VISUAL = 2

GEOM_TYPES = {
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    "box": mujoco.mjtGeom.mjGEOM_BOX,
}


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """One obstacle geom. size follows MuJoCo's convention for the type (sphere: (r,), capsule: (r, half_len),
    ellipsoid: (a, b, c), box: half extents). quat is (w, x, y, z). mocap: the geom sits on its own mocap body."""

    type: str
    pos: tuple
    size: tuple
    quat: tuple = (1.0, 0.0, 0.0, 0.0)
    mocap: bool = False
    motion: tuple | None = None  # mocap only: (amp_x, amp_y, amp_z, freq_hz, phase_rad), pos(t)=pos+amp*sin(2pi f t+phase)
    name: str | None = None
    rgba: tuple = (0.55, 0.55, 0.6, 1.0)


@dataclasses.dataclass(frozen=True)
class WorldInfo:
    """Static (NumPy) metadata of a compiled world; resolved once, never searched in traced code."""

    n_drones: int
    drone_body: np.ndarray  # (N,) body ids
    drone_geom: np.ndarray  # (N,) collision-proxy geom ids
    qpos_adr: np.ndarray  # (N, 3)
    dof_adr: np.ndarray  # (N, 3)
    actuator: np.ndarray  # (N, 3)
    start_w: np.ndarray  # (N, 3)
    goal_w: np.ndarray  # (N, 3)
    drone_radius: float
    obstacle_geom: np.ndarray  # (M,) obstacle geom ids (static and mocap), floor excluded
    obstacle_mocap: np.ndarray  # (M,) mocap index of each obstacle geom's body, -1 if static
    floor_geom: int  # -1 if no floor
    mass: float
    mocap_center: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))  # (Nm, 3)
    mocap_motion: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 5)))  # (Nm, 5)


@dataclasses.dataclass(frozen=True)
class World:
    """A compiled world: the MjModel, its spec (for export) and its metadata."""

    spec: mujoco.MjSpec
    model: mujoco.MjModel
    info: WorldInfo

    def to_xml(self) -> str:
        return self.spec.to_xml()


def drone_name(i: int) -> str:
    return f"drone_{i}"


def build_world(
    start_w: np.ndarray,
    goal_w: np.ndarray,
    obstacles: Sequence[Obstacle] = (),
    dyn: DynamicsConfig = DynamicsConfig(),
    drone_radius: float = 0.15,
    floor: bool = True,
    floor_size: float = 0.0,
    name: str = "panodp_world",
    drone_visual: bool = False,
) -> World:
    """Builds and compiles a world.

    Args:
      start_w: (N, 3) start positions (world frame, m).
      goal_w: (N, 3) goal positions, stored as metadata and as a numeric field ``goals`` in the MJCF.
      obstacles: obstacle geoms.
      dyn: dynamics config (timestep, mass, nominal lag and drag = mean of their ranges).
      drone_radius: collision-proxy sphere radius (m).
      floor: add a ground plane at z = 0 (sensed).
      floor_size: half extent of the floor plane; 0 = infinite.
      name: model name.
      drone_visual: add a primitive quadrotor visual (group 2) to every drone body.
    """
    start_w = np.asarray(start_w, dtype=np.float64).reshape(-1, 3)
    goal_w = np.asarray(goal_w, dtype=np.float64).reshape(-1, 3)
    n = start_w.shape[0]
    if goal_w.shape != start_w.shape:
        raise ValueError(f"goal_w shape {goal_w.shape} != start_w shape {start_w.shape}")

    spec = mujoco.MjSpec()
    spec.modelname = name
    spec.option.timestep = dyn.sim_dt
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    spec.option.gravity = [0.0, 0.0, -dyn.gravity_mps2]
    spec.option.jacobian = {"auto": mujoco.mjtJacobian.mjJAC_AUTO, "dense": mujoco.mjtJacobian.mjJAC_DENSE,
                            "sparse": mujoco.mjtJacobian.mjJAC_SPARSE}[dyn.jacobian]
    off = mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    if not dyn.implicit_damping:
        off |= mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    spec.option.disableflags = int(off)
    # mjx.ray indexes mat_rgba unconditionally: a model needs at least one material.
    spec.add_material(name="obstacle_mat", rgba=[0.55, 0.55, 0.6, 1.0])
    spec.add_material(name="drone_mat", rgba=[0.2, 0.45, 0.9, 1.0])
    spec.add_material(name="floor_mat", rgba=[0.85, 0.85, 0.82, 1.0])
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    spec.stat.extent = float(max(10.0, np.abs(start_w).max() * 2.2 if n else 10.0))

    wb = spec.worldbody
    wb.add_light(name="sun", pos=[0, 0, 60], dir=[0, 0, -1], type=int(mujoco.mjtLightType.mjLIGHT_DIRECTIONAL), diffuse=[0.7, 0.7, 0.7])
    if floor:
        wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[floor_size, floor_size, 0.1],
                    material="floor_mat", group=GROUP_OBSTACLE, contype=0, conaffinity=0)

    for j, ob in enumerate(obstacles):
        if ob.type not in GEOM_TYPES:
            raise ValueError(f"obstacle {j}: type {ob.type!r} not in {sorted(GEOM_TYPES)}")
        size = list(ob.size) + [0.0] * (3 - len(ob.size))
        gname = ob.name or f"obstacle_{j}"
        kw = dict(name=gname, type=GEOM_TYPES[ob.type], size=size, rgba=list(ob.rgba), group=GROUP_OBSTACLE,
                  contype=0, conaffinity=0)
        if ob.mocap:
            body = wb.add_body(name=f"{gname}_body", pos=list(ob.pos), quat=list(ob.quat), mocap=True)
            body.add_geom(**kw)
        else:
            wb.add_geom(pos=list(ob.pos), quat=list(ob.quat), **kw)

    k_nom = 0.5 * (dyn.lag_rate[0] + dyn.lag_rate[1])
    drag_nom = 0.5 * (dyn.drag[0] + dyn.drag[1])
    for i in range(n):
        nm = drone_name(i)
        body = wb.add_body(name=nm, pos=start_w[i].tolist())
        for a, axis in zip(AXES, np.eye(3)):
            body.add_joint(name=f"{nm}_{a}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis.tolist(),
                           damping=dyn.mass_kg * drag_nom)
        body.add_geom(name=f"{nm}_proxy", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[drone_radius, 0, 0],
                      material="drone_mat", group=GROUP_DRONE, mass=dyn.mass_kg, contype=0, conaffinity=0)
        if drone_visual:
            from panodp_mjx.sim import quadrotor  # optional visual model (rendering only)
            quadrotor.add_visual(body, drone_radius)
        for a in AXES:
            act = spec.add_actuator(name=f"{nm}_a{a}", target=f"{nm}_{a}")
            act.trntype = mujoco.mjtTrn.mjTRN_JOINT
            act.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
            act.dynprm = [1.0 / k_nom] + [0.0] * 9
            act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
            act.gainprm = [dyn.mass_kg] + [0.0] * 9
            act.biastype = mujoco.mjtBias.mjBIAS_NONE
    if n:
        spec.add_numeric(name="goals", data=goal_w.ravel().tolist())
    moving = [ob for ob in obstacles if ob.mocap]
    if moving:  # obstacle motion patterns travel with exported scene files
        motion = np.array([ob.motion or (0.0, 0.0, 0.0, 0.0, 0.0) for ob in moving], float)
        spec.add_numeric(name="mocap_motion", data=motion.ravel().tolist())
    model = spec.compile()
    info = _make_info(model, n, start_w, goal_w, drone_radius, dyn.mass_kg, len(obstacles))
    info = dataclasses.replace(
        info,
        mocap_center=np.array([ob.pos for ob in moving], float).reshape(-1, 3),
        mocap_motion=np.array([ob.motion or (0.0, 0.0, 0.0, 0.0, 0.0) for ob in moving], float).reshape(-1, 5),
    )
    return World(spec=spec, model=model, info=info)


def _make_info(model: mujoco.MjModel, n: int, start_w, goal_w, radius: float, mass: float, n_obs: int) -> WorldInfo:
    def jid(name):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

    body = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, drone_name(i)) for i in range(n)], int)
    geom = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{drone_name(i)}_proxy")
                     for i in range(n)], int)
    joints = np.array([[jid(f"{drone_name(i)}_{a}") for a in AXES] for i in range(n)], int).reshape(n, 3)
    acts = np.array([[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{drone_name(i)}_a{a}")
                      for a in AXES] for i in range(n)], int).reshape(n, 3)
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    drone_set = set(geom.tolist())
    obs = [g for g in range(model.ngeom)
           if g != floor and g not in drone_set and model.geom_group[g] == GROUP_OBSTACLE]
    obs = np.array(obs, int)
    mocap = np.array([model.body_mocapid[model.geom_bodyid[g]] for g in obs], int)
    return WorldInfo(
        n_drones=n, drone_body=body, drone_geom=geom,
        qpos_adr=model.jnt_qposadr[joints] if n else np.zeros((0, 3), int),
        dof_adr=model.jnt_dofadr[joints] if n else np.zeros((0, 3), int),
        actuator=acts, start_w=np.asarray(start_w), goal_w=np.asarray(goal_w), drone_radius=float(radius),
        obstacle_geom=obs, obstacle_mocap=mocap, floor_geom=int(floor), mass=float(mass),
    )


def _check_drones(model: mujoco.MjModel, n: int) -> None:
    """Every drone_<i> body (i < n) has what build_world gives it: proxy sphere, three slide joints, three actuators."""
    def has(kind, name):
        return mujoco.mj_name2id(model, kind, name) >= 0

    need = "docs/SCENES.md: drone bodies drone_0 ... drone_{N-1} as written by `panodp scene`"
    for i in range(n):
        nm = drone_name(i)
        missing = ([f"geom {nm}_proxy"] if not has(mujoco.mjtObj.mjOBJ_GEOM, f"{nm}_proxy") else []) + \
                  [f"joint {nm}_{a}" for a in AXES if not has(mujoco.mjtObj.mjOBJ_JOINT, f"{nm}_{a}")] + \
                  [f"actuator {nm}_a{a}" for a in AXES if not has(mujoco.mjtObj.mjOBJ_ACTUATOR, f"{nm}_a{a}")]
        if missing:
            raise SceneError(f"body '{nm}' is named like a drone but lacks {', '.join(missing)} ({need}; "
                             "rename an obstacle body that is not a drone)")
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, "goals")
    if gid >= 0 and model.numeric_size[gid] != 3 * n:
        raise SceneError(f"numeric 'goals' has {model.numeric_size[gid]} values, need 3 x {n} drones = {3 * n} "
                         f"(a drone_<i> body added or removed by hand? {need})")


def scene_info(model: mujoco.MjModel, path: str) -> WorldInfo:
    """`info_from_model` of a scene file's model that must hold at least one drone; errors name the file.

    Raises:
      SceneError: as info_from_model, prefixed with `path`, or the model has no drone_<i> body.
    """
    try:
        info = info_from_model(model)
    except SceneError as e:
        raise SceneError(f"{path}: {e}") from None
    if info.n_drones == 0:
        raise SceneError(f"{path}: no drone bodies (drone_0, drone_1, ... with slide joints; docs/SCENES.md)")
    return info


def info_from_model(model: mujoco.MjModel) -> WorldInfo:
    """Recovers WorldInfo from a model built by build_world (e.g. loaded back from exported XML).

    Raises:
      SceneError: a drone_<i> body without its proxy geom, slide joints or actuators, or a `goals` numeric of
        another size than 3 N (the caller adds the file name).
    """
    n = 0
    while mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, drone_name(n)) >= 0:
        n += 1
    _check_drones(model, n)
    start = np.array([model.body_pos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, drone_name(i))]
                      for i in range(n)]).reshape(n, 3)
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, "goals")
    if gid >= 0:
        adr, sz = model.numeric_adr[gid], model.numeric_size[gid]
        goal = np.array(model.numeric_data[adr:adr + sz]).reshape(n, 3)
    else:
        goal = start.copy()
    radius = float(model.geom_size[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "drone_0_proxy"), 0]) if n else 0.15
    mass = float(model.body_mass[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "drone_0")]) if n else 1.0
    info = _make_info(model, n, start, goal, radius, mass, 0)
    if model.nmocap:
        centers = np.array([model.body_pos[b] for b in range(model.nbody) if model.body_mocapid[b] >= 0])
        order = np.argsort([model.body_mocapid[b] for b in range(model.nbody) if model.body_mocapid[b] >= 0])
        mid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, "mocap_motion")
        motion = (np.array(model.numeric_data[model.numeric_adr[mid]:model.numeric_adr[mid] + model.numeric_size[mid]])
                  .reshape(-1, 5) if mid >= 0 else np.zeros((model.nmocap, 5)))
        info = dataclasses.replace(info, mocap_center=centers[order].reshape(-1, 3), mocap_motion=motion)
    return info

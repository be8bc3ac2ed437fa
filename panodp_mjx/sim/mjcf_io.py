"""MJCF in and out: user obstacle files read into Obstacles, scenes written as plain MJCF, and the rounding that
makes a written scene load back bit-identical (docs/STRESS-BENCHMARK.md, docs/SCENES.md).

* `load_obstacles_xml`: sphere / capsule / ellipsoid / box geoms of a user MJCF file, at their global poses, to be
  merged into a generated scene (`scene.circle_swap`, `bamboo.bamboo_forest`).
* `write_scene`: a world as a self-contained MJCF file; `load_scene_world`: such a file (or a hand-written scene) as
  a World.
* `quantize_for_xml`, `quantize_obstacle`: generated coordinates rounded to the precision of MuJoCo's XML writer.

Frames: world frame (z up, floor at z = 0), lengths in m.
"""

from __future__ import annotations

import dataclasses
import os

import mujoco
import numpy as np

from panodp_mjx import mjcf_input
from panodp_mjx.errors import SceneError
from panodp_mjx.sim.world import GEOM_TYPES, Obstacle, World, scene_info

# mujoco.MjSpec.to_xml writes numbers with this many significant digits.
XML_SIGNIFICANT_DIGITS = 6
XML_ZERO_BELOW = 1e-9  # ... and writes some values below ~1e-12 as 0: round such round-off to 0

ALLOWED_USER_GEOMS = tuple(sorted(GEOM_TYPES))
GEOM_SIZE_COUNT = {"sphere": 1, "capsule": 2, "ellipsoid": 3, "box": 3}  # size entries MuJoCo reads per geom type


def quantize_for_xml(x) -> np.ndarray:
    """Rounds to XML_SIGNIFICANT_DIGITS significant digits, the precision of MuJoCo's XML writer, so a scene
    written by `write_scene` loads back bit-identical to the generated one (changes are < 1e-5 relative)."""
    x = np.asarray(x, np.float64)
    out = np.array([float(f"{v:.{XML_SIGNIFICANT_DIGITS}g}") for v in x.ravel()]).reshape(x.shape)
    return np.where(np.abs(out) < XML_ZERO_BELOW, 0.0, out)


def quantize_obstacle(ob: Obstacle) -> Obstacle:
    """The obstacle with position, size, orientation and motion rounded by `quantize_for_xml`."""
    return dataclasses.replace(
        ob, pos=tuple(quantize_for_xml(ob.pos).tolist()), size=tuple(quantize_for_xml(ob.size).tolist()),
        quat=tuple(quantize_for_xml(ob.quat).tolist()),
        motion=None if ob.motion is None else tuple(quantize_for_xml(ob.motion).tolist()))


# ---------------------------------------------------------------------------------------------------------------
# User obstacle files, scene files.


def _geom_type_name(t: int) -> str:
    return mujoco.mjtGeom(int(t)).name.removeprefix("mjGEOM_").lower()


def load_obstacles_xml(path: str | os.PathLike) -> list[Obstacle]:
    """Reads the obstacle geoms of a user MJCF file, at their global poses after compilation.

    Accepted: sphere, capsule, ellipsoid and box geoms on the worldbody, on static bodies (no joints) and on mocap
    bodies (these become mocap Obstacles without motion). Planes are skipped (the world has its own floor); lights,
    cameras, sites, actuators etc. are ignored. Obstacle names are `user_<geom name>` or `user_geom<index>`.

    Raises:
      SceneError: unreadable file, not MJCF (URDF, HTML, empty), an include / file= path outside the file's
        folder (mjcf_input.check_file; allowed for a mjcf_input.AllowOutside path), invalid MJCF, a joint anywhere
        (names the body and joint), or a geom of another type (names the geom and lists the allowed types).
    """
    mjcf_input.check_file(path, "obstacle")
    path = os.fspath(path)
    try:
        model = mujoco.MjModel.from_xml_path(path)
    except ValueError as e:
        raise SceneError(f"{path}: invalid MJCF ({str(e).strip()})") from None
    if model.njnt:
        j = 0
        body = model.body(int(model.jnt_bodyid[j])).name or f"#{model.jnt_bodyid[j]}"
        joint = model.joint(j).name or f"#{j}"
        jtype = mujoco.mjtJoint(int(model.jnt_type[j])).name.removeprefix("mjJNT_").lower()
        raise SceneError(
            f"{path}: <body name='{body}'> has <joint name='{joint}'> (type {jtype}); obstacle bodies must be "
            f"static (no joints) or mocap=\"true\" ({model.njnt} joint(s) in the file)")
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    obstacles = []
    for g in range(model.ngeom):
        tname = _geom_type_name(model.geom_type[g])
        gname = model.geom(g).name
        if tname == "plane":
            continue
        if tname not in GEOM_TYPES:
            raise SceneError(
                f"{path}: <geom name='{gname}'> (geom index {g}) has type='{tname}'; allowed types: "
                f"{', '.join(ALLOWED_USER_GEOMS)} (planes are ignored)")
        root = int(model.body_weldid[model.geom_bodyid[g]])
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, data.geom_xmat[g])
        for what, value in (("position", data.geom_xpos[g]), ("size", model.geom_size[g]), ("orientation", quat)):
            if not np.all(np.isfinite(value)):
                raise SceneError(f"{path}: <geom name='{gname}'> (geom index {g}): {what} {np.round(value, 6).tolist()} "
                                 "is not finite (NaN or inf in its own or a parent body's pos / size / quat / euler)")
        n_size = GEOM_SIZE_COUNT[tname]
        obstacles.append(Obstacle(
            type=tname, pos=tuple(data.geom_xpos[g].tolist()), size=tuple(model.geom_size[g, :n_size].tolist()),
            quat=tuple(quat.tolist()), mocap=root != 0 and model.body_mocapid[root] >= 0,
            name=f"user_{gname}" if gname else f"user_geom{g}", rgba=tuple(model.geom_rgba[g].tolist())))
    return obstacles


def write_scene(world: World, path: str | os.PathLike) -> str:
    """Writes the world as a self-contained MJCF (drones drone_0..drone_{N-1}, goals in numeric `goals`).

    Loading it back with mujoco.MjModel.from_xml_path and world.info_from_model gives the same starts, goals and
    obstacle geom ids. Obstacle motion patterns are not stored in the file (see WorldInfo.mocap_motion).
    """
    path = os.fspath(path)
    try:
        with open(path, "w") as f:
            f.write(world.to_xml())
    except OSError as e:
        raise SceneError(f"{path}: cannot write scene ({e.strerror})") from None
    return path


def load_scene_world(path: str) -> World:
    """A scene file (from `panodp scene` or hand-written, docs/SCENES.md) as a World (mjcf_input.check_file first)."""
    mjcf_input.check_file(path, "scene")
    try:
        spec = mujoco.MjSpec.from_file(path)
        model = spec.compile()
    except ValueError as e:
        raise SceneError(f"{path}: not a valid MJCF scene ({str(e).strip()})") from None
    return World(spec=spec, model=model, info=scene_info(model, path))

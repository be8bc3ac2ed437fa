"""`panodp depth`: one drone's camera images, ray geometry and panorama from a scene file, as .npz."""

from __future__ import annotations

import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from panodp_mjx import mjcf_input
from panodp_mjx.sim import dynamics, observation, panorama, raycast, sensing
from panodp_mjx.sim.cameras import camera_dirs_b
from panodp_mjx.config import DynamicsConfig, PanoramaConfig, SensorConfig
from panodp_mjx.errors import SceneError
from panodp_mjx.sim.world import drone_name, scene_info


def load_scene(path: str) -> mujoco.MjModel:
    """Loads an MJCF scene, turning MuJoCo's errors into SceneError naming the file (mjcf_input.check_file first)."""
    mjcf_input.check_file(path, "scene")
    try:
        return mujoco.MjModel.from_xml_path(path)
    except ValueError as e:
        raise SceneError(f"{path}: not a valid MJCF scene ({e})") from None


def export_depth(scene_path: str, agent: int, out: str, sensor: SensorConfig = SensorConfig(),
                 pano: PanoramaConfig = PanoramaConfig(), dyn: DynamicsConfig = DynamicsConfig()) -> str:
    """Senses from drone `agent` at the scene's initial state (hovering, heading toward its goal).

    Writes `depth` (C, H0, W0) m, `origin` (3,) world ray origin, `dirs` (C, H0, W0, 3) unit world directions,
    `panorama` (H, W) m (stitched, before preprocessing), `body` (name of the drone body whose geoms are
    excluded) and `geomgroup` (6 flags).
    """
    m = load_scene(scene_path)
    info = scene_info(m, scene_path)
    if not 0 <= agent < info.n_drones:
        raise SceneError(f"{scene_path}: --agent {agent} out of range; the scene has drones 0..{info.n_drones - 1}")
    mx = mjx.put_model(m)
    d = dynamics.init_data(mx, info, dyn)
    pos, _ = dynamics.pos_vel(mx, d, info)
    delta = jnp.asarray(info.goal_w, jnp.float32) - pos
    yaw = jnp.arctan2(delta[:, 1], delta[:, 0])
    rot = observation.attitude(dynamics.thrust_w(d, info), yaw)
    geoms = raycast.SensedGeoms.from_model(m, info, sensor)
    depth = sensing.sense_depth(geoms, mx, d, pos, rot, sensor)[agent]
    dirs = np.einsum("ij,chwj->chwi", np.asarray(rot[agent]), camera_dirs_b(sensor))
    pano_img = panorama.stitch(panorama.Stitcher.create(sensor, pano), depth) if sensor.n_cams > 1 else depth[0]
    os.makedirs(os.path.dirname(os.path.abspath(out)) or ".", exist_ok=True)
    np.savez(out, depth=np.asarray(depth), origin=np.asarray(pos[agent]), dirs=dirs.astype(np.float32),
             panorama=np.asarray(pano_img), body=np.array(drone_name(agent)),
             geomgroup=np.array(sensor.geomgroup, np.uint8))
    return out

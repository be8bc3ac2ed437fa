"""Cameras of `panodp render`'s views: the overhead and chase view cameras, and `CameraPose`, which projects world
points into a rendered frame (for the overlays drawn on top of it).

Frames: world frame (z up), m, deg for MuJoCo's camera angles; pixels x right, y down, centres at +0.5.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import mujoco
import numpy as np

from panodp_mjx.studies.replay import Trajectory
from panodp_mjx.sim.world import WorldInfo

MIN_DRONE_PX = 16.0  # auto drone scale: a drone is drawn at least this many pixels wide in the overhead view
MAX_AUTO_SCALE = 6.0
CHASE_DISTANCE_R = 12.0  # chase camera distance in drone radii
CHASE_ELEVATION_DEG = -18.0
CHASE_YAW_SMOOTHING = 0.15  # exponential smoothing of the chase camera's heading per sample
OVERHEAD_MARGIN_M = 3.0  # the overhead view frames the starts and goals plus this margin
TOP_DOWN_NEAR_M = 0.1  # near plane of `CameraPose.top_down`


# ---------------------------------------------------------------------------------------------------------------
# Projection.


@dataclasses.dataclass(frozen=True)
class CameraPose:
    """A perspective OpenGL camera (MuJoCo's mjvGLCamera) for projecting world points into the frame.

    pos, forward, up: (3,) world frame. near, top, bottom, center: frustum at the near plane (m); the horizontal
    half width is (top - bottom) / 2 * width / height (MuJoCo derives it from the aspect ratio).
    """

    pos: np.ndarray
    forward: np.ndarray
    up: np.ndarray
    near: float
    top: float
    bottom: float
    center: float
    width: int
    height: int

    @classmethod
    def from_scene(cls, scn: mujoco.MjvScene, width: int, height: int) -> "CameraPose":
        cams = [scn.camera[0], scn.camera[1]]
        mean = lambda name: np.mean([np.array(getattr(c, name), np.float64) for c in cams], axis=0)  # noqa: E731
        c0 = cams[0]
        return cls(pos=mean("pos"), forward=mean("forward"), up=mean("up"), near=float(c0.frustum_near),
                   top=float(c0.frustum_top), bottom=float(c0.frustum_bottom), center=float(c0.frustum_center),
                   width=int(width), height=int(height))

    @classmethod
    def top_down(cls, center_w: Sequence[float], altitude_m: float, fovy_deg: float, width: int,
                 height: int) -> "CameraPose":
        """A camera at center_w + altitude z looking straight down, image right = world +x, up = world +y."""
        near = TOP_DOWN_NEAR_M
        top = near * math.tan(math.radians(fovy_deg) / 2)
        return cls(pos=np.asarray(center_w, np.float64) + np.array([0.0, 0.0, altitude_m]),
                   forward=np.array([0.0, 0.0, -1.0]), up=np.array([0.0, 1.0, 0.0]), near=near, top=top,
                   bottom=-top, center=0.0, width=int(width), height=int(height))

    def project(self, points_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (P, 2) (x right, y down, pixel centres at +0.5) of world points (P, 3), and (P,)
        whether each lies in front of the camera and inside the frame."""
        p = np.asarray(points_w, np.float64).reshape(-1, 3) - self.pos
        right = np.cross(self.forward, self.up)
        z = p @ self.forward
        zs = np.where(z > 1e-9, z, 1e-9)
        xn = (p @ right) * self.near / zs
        yn = (p @ self.up) * self.near / zs
        half_w = 0.5 * (self.top - self.bottom) * self.width / self.height
        u = (xn - (self.center - half_w)) / (2 * half_w) * self.width
        v = (self.top - yn) / (self.top - self.bottom) * self.height
        px = np.stack([u, v], -1)
        inside = (z > self.near) & (u >= 0) & (u < self.width) & (v >= 0) & (v < self.height)
        return px, inside


# ---------------------------------------------------------------------------------------------------------------
# Cameras of the two views.


def overhead_camera(info: WorldInfo, width: int, height_main: int, elevation_deg: float,
                    fovy_deg: float) -> mujoco.MjvCamera:
    """Free camera framing every start and goal (+ OVERHEAD_MARGIN_M) from elevation_deg, for a main view of
    width x height_main pixels."""
    pts = np.concatenate([info.start_w, info.goal_w])
    lo, hi = pts.min(0) - OVERHEAD_MARGIN_M, pts.max(0) + OVERHEAD_MARGIN_M
    centre = 0.5 * (lo + hi)
    half_y, half_x = 0.5 * (hi[1] - lo[1]), 0.5 * (hi[0] - lo[0])
    aspect = width / max(1, height_main)
    tan_half = math.tan(math.radians(fovy_deg) / 2)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = [centre[0], centre[1], 0.0]
    cam.distance = max(half_y, half_x / aspect) / tan_half + float(hi[2])
    cam.azimuth = 90.0  # image up = world +y, image right = world +x (top-down)
    cam.elevation = elevation_deg
    return cam


def auto_drone_scale(info: WorldInfo, cam: mujoco.MjvCamera, fovy_deg: float, height_main: int) -> float:
    """Visual scale so a drone spans >= MIN_DRONE_PX pixels in the overhead view (between 1 and MAX_AUTO_SCALE)."""
    metres_per_px = 2.0 * cam.distance * math.tan(math.radians(fovy_deg) / 2) / max(1, height_main)
    return float(np.clip(MIN_DRONE_PX * metres_per_px / (2.0 * info.drone_radius), 1.0, MAX_AUTO_SCALE))


def chase_yaws(traj: Trajectory, agent: int) -> np.ndarray:
    """Smoothed heading (T+1,) of the chase camera (rad)."""
    out = np.empty(traj.n_samples)
    yaw = float(traj.yaw[0, agent])
    for k in range(traj.n_samples):
        err = math.atan2(math.sin(traj.yaw[k, agent] - yaw), math.cos(traj.yaw[k, agent] - yaw))
        yaw += CHASE_YAW_SMOOTHING * err
        out[k] = yaw
    return out


def chase_camera(drone_radius: float) -> mujoco.MjvCamera:
    """Free camera CHASE_DISTANCE_R drone radii from its target at CHASE_ELEVATION_DEG (lookat and azimuth are set
    every frame: the chased drone and `chase_yaws`)."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance = CHASE_DISTANCE_R * drone_radius
    cam.elevation = CHASE_ELEVATION_DEG
    return cam

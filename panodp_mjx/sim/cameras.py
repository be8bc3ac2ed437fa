"""Pinhole camera ray directions in the drone body frame (conventions in docs/ARCHITECTURE.md)."""

from __future__ import annotations

import math

import numpy as np

from panodp_mjx.config import SensorConfig


def camera_dirs_cam(sensor: SensorConfig) -> np.ndarray:
    """Unit ray directions in the camera frame (x right, y down, z forward), shape (H0, W0, 3)."""
    f = sensor.focal_px
    c = (np.arange(sensor.width) + 0.5 - sensor.width / 2.0) / f
    r = (np.arange(sensor.height) + 0.5 - sensor.height / 2.0) / f
    x, y = np.meshgrid(c, r)  # (H0, W0)
    v = np.stack([x, y, np.ones_like(x)], axis=-1)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def cam_to_body(yaw_deg: float) -> np.ndarray:
    """Rotation (3, 3) mapping camera-frame vectors to body-frame vectors for a camera at body yaw `yaw_deg`.

    Camera z (forward) -> body (cos a, sin a, 0); camera x (right) -> body (sin a, -cos a, 0); camera y (down)
    -> body -z.
    """
    a = math.radians(yaw_deg)
    fwd = np.array([math.cos(a), math.sin(a), 0.0])
    right = np.array([math.sin(a), -math.cos(a), 0.0])
    down = np.array([0.0, 0.0, -1.0])
    return np.stack([right, down, fwd], axis=1)


def camera_dirs_b(sensor: SensorConfig) -> np.ndarray:
    """Unit ray directions of every camera pixel in the body frame, shape (C, H0, W0, 3), float32."""
    cam = camera_dirs_cam(sensor)
    out = np.stack([cam @ cam_to_body(y).T for y in sensor.cam_yaws_deg], axis=0)
    return out.astype(np.float32)

"""Depth sensing entry point: the configured caster (`SensorConfig.backend`) for every drone's cameras."""

from __future__ import annotations

import jax

from panodp_mjx.sim import depth_kernel, raycast
from panodp_mjx.config import SensorConfig


def resolve_backend(sensor: SensorConfig) -> str:
    """"jax" or "kernel": ``sensor.backend``, with "auto" = the kernel on GPUs, the JAX caster elsewhere."""
    if sensor.backend != "auto":
        return sensor.backend
    return "kernel" if jax.default_backend() == "gpu" else "jax"


def sense_depth(geoms: raycast.SensedGeoms, mx, d, origin_w: jax.Array, R_wb: jax.Array,
                sensor: SensorConfig, self_index: jax.Array | None = None) -> jax.Array:
    """Depth images (N, C, H0, W0) in m (conventions: docs/ARCHITECTURE.md), no gradient.

    Args:
      geoms: static geom table (`raycast.SensedGeoms.from_model`). mx, d: the world's MJX model and data.
      origin_w: (N, 3) camera centres (drone positions), world frame (m). R_wb: (N, 3, 3) body-to-world rotations.
      sensor: cameras, range and backend.
      self_index: (N,) drone index of each row (its own geoms are invisible to it); default ``arange(N)``.
    """
    if resolve_backend(sensor) == "kernel":
        return depth_kernel.sense_depth(geoms, mx, d, origin_w, R_wb, sensor, self_index=self_index)
    return raycast.sense_depth(geoms, mx, d, origin_w, R_wb, sensor, self_index)

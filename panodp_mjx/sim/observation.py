"""Yaw-frame helpers, body attitude from thrust, and the 10-D onboard state vector (paper Eq. state_vec).

Yaw frame `_yaw`: the world rotated by the drone's yaw psi about z (x forward-horizontal, y left, z up).
Body frame `_b`: z = normalised thrust, x = heading (cos psi, sin psi, 0) made orthogonal to z, y = z x x.
All functions take the drone axis N first and also work for any extra leading axes.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

_EPS = 1e-6
STATE_DIM = 10


def yaw_rotation(yaw: jax.Array) -> jax.Array:
    """Rotation (N, 3, 3) about z by yaw (N,) rad, mapping yaw-frame vectors to world vectors."""
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    z, o = jnp.zeros_like(c), jnp.ones_like(c)
    rows = [jnp.stack([c, -s, z], -1), jnp.stack([s, c, z], -1), jnp.stack([z, z, o], -1)]
    return jnp.stack(rows, -2)


def to_yaw(v_w: jax.Array, yaw: jax.Array) -> jax.Array:
    """World vectors (N, 3) -> yaw frame (N, 3)."""
    return jnp.einsum("...ji,...j->...i", yaw_rotation(yaw), v_w)


def from_yaw(v_yaw: jax.Array, yaw: jax.Array) -> jax.Array:
    """Yaw-frame vectors (N, 3) -> world (N, 3)."""
    return jnp.einsum("...ij,...j->...i", yaw_rotation(yaw), v_yaw)


def _safe_normalize(v: jax.Array, fallback: jax.Array) -> tuple[jax.Array, jax.Array]:
    """v / |v|, or `fallback` where |v| < eps (NaN-free gradients: the norm only sees non-degenerate inputs)."""
    sq = jnp.sum(v * v, axis=-1, keepdims=True)
    small = sq < _EPS**2
    v_safe = jnp.where(small, fallback, v)
    return v_safe / jnp.sqrt(jnp.sum(v_safe * v_safe, axis=-1, keepdims=True)), small[..., 0]


def attitude(thrust_w: jax.Array, yaw: jax.Array) -> jax.Array:
    """Body-to-world rotation R_wb (N, 3, 3) (columns = body x, y, z in world) from thrust (N, 3) and yaw (N,).

    z_b = normalize(thrust) (world up when |thrust| ~ 0); x_b = Gram-Schmidt of the heading (cos psi, sin psi, 0)
    against z_b; y_b = z_b x x_b. If the thrust is horizontal along the heading, y_b falls back to the horizontal
    left direction (-sin psi, cos psi, 0).
    """
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    zero, one = jnp.zeros_like(c), jnp.ones_like(c)
    heading = jnp.stack([c, s, zero], -1)
    left = jnp.stack([-s, c, zero], -1)
    up = jnp.stack([zero, zero, one], -1)
    z_b, _ = _safe_normalize(thrust_w, up)
    y_b, _ = _safe_normalize(jnp.cross(z_b, heading), left)
    x_b = jnp.cross(y_b, z_b)
    return jnp.stack([x_b, y_b, z_b], -1)


def goal_command_w(pos_w: jax.Array, goal_w: jax.Array, v_max: jax.Array | float) -> jax.Array:
    """Speed-clamped goal-directed velocity command (N, 3), world frame: unit(goal - pos) * min(v_max, distance).

    v_max: (N,) or scalar, m/s. Zero at the goal, with a finite gradient there.
    """
    delta = goal_w - pos_w
    dist = jnp.sqrt(jnp.maximum(jnp.sum(delta * delta, axis=-1, keepdims=True), _EPS**2))
    unit = delta / dist
    return unit * jnp.minimum(dist, jnp.asarray(v_max, delta.dtype)[..., None])


def state_vector(vel_w: jax.Array, cmd_vel_w: jax.Array, R_wb: jax.Array, yaw: jax.Array,
                 margin: jax.Array | float) -> jax.Array:
    """Onboard state s (N, 10) = [v_yaw (3); v_cmd_yaw (3); (R e_z) in the yaw frame (3); margin (1)].

    Args:
      vel_w: (N, 3) velocity, world frame, m/s.
      cmd_vel_w: (N, 3) speed-clamped goal velocity command (see goal_command_w), world frame, m/s.
      R_wb: (N, 3, 3) body-to-world attitude; its third column (thrust axis) encodes pitch and roll.
      yaw: (N,) rad.
      margin: (N,) or scalar safety margin m, metres.
    """
    z_b = R_wb[..., :, 2]
    m = jnp.broadcast_to(jnp.asarray(margin, vel_w.dtype), yaw.shape)[..., None]
    return jnp.concatenate([to_yaw(vel_w, yaw), to_yaw(cmd_vel_w, yaw), to_yaw(z_b, yaw), m], axis=-1)


__all__ = ["yaw_rotation", "to_yaw", "from_yaw", "attitude", "goal_command_w", "state_vector", "STATE_DIM"]

"""Euclidean norms shared by the physics, the metrics, the planners and the losses: one of each formula."""

from __future__ import annotations

import jax
import jax.numpy as jnp

CLIP_EPS = 1e-9  # clip_norm divides by max(|x|, CLIP_EPS): a zero vector stays zero


def safe_norm(x: jax.Array, axis: int = -1) -> jax.Array:
    """Euclidean norm with a zero (not NaN) gradient at x = 0."""
    sq = jnp.sum(x * x, axis=axis)
    pos = sq > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)


def clip_norm(x: jax.Array, max_norm) -> jax.Array:
    """Scales the last axis of x down to norm <= max_norm (a scalar, or an array that broadcasts against x[..., 0]).

    Directions are kept; vectors already within max_norm are unchanged.
    """
    nrm = jnp.linalg.norm(x, axis=-1, keepdims=True)
    max_norm = jnp.asarray(max_norm)[..., None] if jnp.ndim(max_norm) else max_norm
    return x * jnp.minimum(1.0, max_norm / jnp.maximum(nrm, CLIP_EPS))

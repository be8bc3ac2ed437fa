"""Panoramic depth: stitching operator S, camera failure and preprocessing (paper Sec. III-B, Eqs. 2-6).

Conventions (docs/ARCHITECTURE.md):
  * Panorama pixel (row v, col u) of an H x W panorama samples the direction with azimuth
    theta = 2 pi (u + 0.5) / W (clockwise from body forward, so columns run front -> right -> back -> left)
    and elevation phi = ((v + 0.5) / H - 1/2) alpha_v (positive down, rows top -> bottom): pixel centres at +0.5,
    so columns 0 and W-1 sit symmetrically about the forward direction and the panorama wraps seamlessly.
    Body-frame direction: (cos phi cos theta, -cos phi sin theta, -sin phi).
  * Camera k (body yaw a_k, counter-clockwise) has centre azimuth phi_k = -a_k (mod 2 pi). The paper's Eq. (reproj)
    gives the continuous image coordinate (c_x, c_y) whose pixel centres are at +0.5 (as in cameras.py): the ray
    through pixel (r, c) has c_x = c + 0.5, c_y = r + 0.5. Bilinear sampling therefore reads pixel x = c_x - 0.5.
  * Increasing c_x (image right) is increasing clockwise azimuth; increasing c_y (image down) is increasing phi.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from panodp_mjx.config import PanoramaConfig, SensorConfig


def pano_angles(pano: PanoramaConfig) -> tuple[np.ndarray, np.ndarray]:
    """Azimuth theta (W,) in [0, 2 pi) (clockwise) and elevation phi (H,) (positive down) of pixel centres, rad."""
    theta = 2.0 * np.pi * (np.arange(pano.width) + 0.5) / pano.width
    phi = ((np.arange(pano.height) + 0.5) / pano.height - 0.5) * math.radians(pano.vfov_deg)
    return theta, phi


def pano_dirs_b(pano: PanoramaConfig) -> np.ndarray:
    """Body-frame unit direction of every panorama pixel, shape (H, W, 3), float32."""
    theta, phi = pano_angles(pano)
    ph, th = np.meshgrid(phi, theta, indexing="ij")  # (H, W)
    d = np.stack([np.cos(ph) * np.cos(th), -np.cos(ph) * np.sin(th), -np.sin(ph)], axis=-1)
    return d.astype(np.float32)


def cam_azimuths(sensor: SensorConfig) -> np.ndarray:
    """Clockwise centre azimuth phi_k = -cam_yaws_deg[k] of every camera, in [0, 2 pi), shape (C,)."""
    return np.mod(-np.radians(np.asarray(sensor.cam_yaws_deg, dtype=np.float64)), 2.0 * np.pi)


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wraps angles to [-pi, pi)."""
    return np.mod(np.asarray(a) + np.pi, 2.0 * np.pi) - np.pi


def reprojection(sensor: SensorConfig, pano: PanoramaConfig) -> dict[str, np.ndarray]:
    """Per-camera reprojection of every panorama pixel (NumPy, float64; paper Eqs. reproj_cx, reprojection, blend).

    Returns a dict of (C, H, W) arrays:
      cx, cy: continuous image coordinates (pixel centres at +0.5); arbitrary where not `valid`.
      valid: |wrap(theta - phi_k)| < alpha/2 and 0 <= c_y <= H0.
      blend: cos^2(pi (theta - phi_k) / alpha) where valid, else 0.
    """
    theta, phi = pano_angles(pano)
    ph, th = np.meshgrid(phi, theta, indexing="ij")  # (H, W)
    alpha = math.radians(sensor.fov_deg)
    f = sensor.focal_px
    rel = wrap_angle(th[None] - cam_azimuths(sensor)[:, None, None])  # (C, H, W)
    in_fov = np.abs(rel) < alpha / 2.0
    rel_safe = np.where(in_fov, rel, 0.0)
    cx = f * np.tan(rel_safe) + sensor.width / 2.0
    cy = f * np.sin(ph) / (np.cos(ph) * np.cos(rel_safe)) + sensor.height / 2.0
    valid = in_fov & (cy >= 0.0) & (cy <= sensor.height)
    blend = np.where(valid, np.cos(np.pi * rel / alpha) ** 2, 0.0)
    return {"cx": cx, "cy": cy, "valid": valid, "blend": blend}


def _bilinear(c: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bilinear corners (lo, hi) and weight of hi at continuous coordinate c (centres at +0.5), edge clamped."""
    x = np.clip(c - 0.5, 0.0, size - 1.0)
    lo = np.minimum(np.floor(x).astype(np.int64), size - 1)
    hi = np.minimum(lo + 1, size - 1)
    return lo, hi, x - lo


@struct.dataclass
class Stitcher:
    """The stitching operator S as a fixed gather: P[v, u] = sum_j weight[v, u, j] * D.flat[index[v, u, j]].

    index (H, W, S*4) int32 indexes the flattened (C*H0*W0) camera stack, weight (H, W, S*4) float32 already
    includes the normalised blend weight w_k / sum_k w_k times the bilinear corner weight; S is the largest number
    of cameras valid at one pixel (2 for four 100-degree cameras). A pytree: pass it to jit or close over it.
    nearest: PanoramaConfig.stitch == "min" (each camera contributes the nearest of its positive-weight corners,
    weighted by its blend weight, instead of the bilinear mix).
    """

    index: jax.Array
    weight: jax.Array
    n_cams: int = struct.field(pytree_node=False)
    cam_hw: tuple[int, int] = struct.field(pytree_node=False)
    pano_hw: tuple[int, int] = struct.field(pytree_node=False)
    nearest: bool = struct.field(pytree_node=False, default=False)

    @classmethod
    def create(cls, sensor: SensorConfig, pano: PanoramaConfig) -> "Stitcher":
        """Precomputes the gather (NumPy) for cameras `sensor` and panorama `pano`.

        Pixels inside some camera's azimuth sector but outside every camera's image vertically (only possible
        when vfov_deg exceeds the cameras' vertical FOV) read the azimuthally nearest camera with c_y clamped to
        the image edge.

        Raises:
          ValueError: the cameras do not cover every panorama azimuth.
        """
        rp = reprojection(sensor, pano)
        theta, _ = pano_angles(pano)
        c, h, w = rp["blend"].shape
        h0, w0 = sensor.height, sensor.width
        rel = np.abs(wrap_angle(theta[None] - cam_azimuths(sensor)[:, None]))  # (C, W)
        alpha = math.radians(sensor.fov_deg)
        uncovered = np.all(rel >= alpha / 2.0, axis=0)
        if uncovered.any():
            raise ValueError(
                f"cameras {sensor.cam_yaws_deg} with fov {sensor.fov_deg} deg leave {int(uncovered.sum())} of "
                f"{w} panorama columns uncovered; stitching needs full 360-degree coverage")

        blend = rp["blend"].copy()
        cy = rp["cy"].copy()
        empty = blend.sum(axis=0) <= 0.0  # (H, W)
        if empty.any():
            nearest = np.argmin(rel, axis=0)  # (W,)
            vv, uu = np.nonzero(empty)
            k = nearest[uu]
            blend[k, vv, uu] = 1.0
            cy[k, vv, uu] = np.clip(cy[k, vv, uu], 0.0, float(h0))
        norm = blend / blend.sum(axis=0, keepdims=True)  # (C, H, W)

        x0, x1, wx = _bilinear(rp["cx"], w0)
        y0, y1, wy = _bilinear(cy, h0)
        cam = np.arange(c)[:, None, None] * (h0 * w0)
        corners_idx = np.stack([cam + y0 * w0 + x0, cam + y0 * w0 + x1, cam + y1 * w0 + x0, cam + y1 * w0 + x1],
                               axis=-1)
        corners_w = np.stack([(1 - wy) * (1 - wx), (1 - wy) * wx, wy * (1 - wx), wy * wx], -1) * norm[..., None]

        n_slots = int((norm > 0).sum(axis=0).max())
        # (S, H, W): per pixel, the cameras with positive weight first.
        order = np.argsort(-(norm > 0).astype(np.int8), axis=0, kind="stable")[:n_slots]
        idx = np.take_along_axis(corners_idx, order[..., None], axis=0)  # (S, H, W, 4)
        wts = np.take_along_axis(corners_w, order[..., None], axis=0)
        idx = np.where(wts > 0, idx, 0)
        idx = np.moveaxis(idx, 0, 2).reshape(h, w, n_slots * 4)
        wts = np.moveaxis(wts, 0, 2).reshape(h, w, n_slots * 4)
        return cls(index=jnp.asarray(idx, jnp.int32), weight=jnp.asarray(wts, jnp.float32), n_cams=c,
                   cam_hw=(h0, w0), pano_hw=(h, w), nearest=pano.stitch == "min")


def _stitch_pixels_first(st: Stitcher, depth: jax.Array) -> jax.Array:
    """Camera depth (..., C, H0, W0) -> the panorama with the pixel axes leading, (H, W, ...), metres.

    The gather reads camera pixels along the leading axis, so the drones of a batch are the contiguous minor axes:
    on a GPU every index then reads whole memory sectors, where gathering along the last axis of (..., C*H0*W0)
    reads one float per sector from rows C*H0*W0 floats apart.
    """
    if depth.shape[-3:] != (st.n_cams, *st.cam_hw):
        raise ValueError(f"depth has camera shape {depth.shape[-3:]}, stitcher expects {(st.n_cams, *st.cam_hw)}")
    lead = depth.shape[:-3]
    ones = (1,) * len(lead)
    h, w = st.pano_hw
    k = st.index.shape[-1]
    flat = jnp.moveaxis(jnp.reshape(depth, (*lead, -1)).astype(jnp.float32), -1, 0)  # (C*H0*W0, ...)
    samples = jnp.reshape(jnp.take(flat, jnp.reshape(st.index, (-1,)), axis=0, mode="clip"), (h, w, k, *lead))
    wts = jnp.reshape(st.weight, (h, w, k, *ones))
    if not st.nearest:
        return jnp.sum(samples * wts, axis=2)
    corners = jnp.reshape(samples, (h, w, k // 4, 4, *lead))
    w4 = jnp.reshape(wts, (h, w, k // 4, 4, *ones))
    near = jnp.min(jnp.where(w4 > 0, corners, jnp.inf), axis=3)  # (H, W, S, ...)
    slot_w = jnp.sum(w4, axis=3)  # the camera's normalised blend weight
    return jnp.sum(jnp.where(slot_w > 0, near, 0.0) * slot_w, axis=2)


def _pixels_last(x: jax.Array) -> jax.Array:
    """(H, W, ...) -> (..., H, W)."""
    return jnp.moveaxis(x, (0, 1), (-2, -1))


def stitch(st: Stitcher, depth: jax.Array) -> jax.Array:
    """Stitches camera depth images (..., C, H0, W0) into the equirectangular panorama (..., H, W), metres."""
    return _pixels_last(_stitch_pixels_first(st, depth))


def fail_cameras(depth: jax.Array, failed: jax.Array, failed_depth_m: float = 100.0) -> jax.Array:
    """Replaces the images of failed cameras by a constant max-range reading (paper Sec. IV-D).

    Args:
      depth: (..., C, H0, W0) metres.
      failed: (C,) or (..., C) bool, broadcast against the leading axes of depth.
      failed_depth_m: depth written into every pixel of a failed camera.
    """
    failed = jnp.asarray(failed, bool)[..., None, None]
    return jnp.where(failed, jnp.asarray(failed_depth_m, depth.dtype), depth)


def inverse_depth(depth: jax.Array, cfg: PanoramaConfig) -> jax.Array:
    """psi(clamp(d, d_min, d_max)) = beta / d - gamma."""
    d = jnp.clip(depth.astype(jnp.float32), cfg.d_min_m, cfg.d_max_m)
    return cfg.beta / d - cfg.gamma


def max_pool(x: jax.Array, pool: tuple[int, int], first: bool = False) -> jax.Array:
    """Non-overlapping max-pool of the last two axes (first=True: the first two) by windows `pool` (which must
    divide them)."""
    p0, p1 = pool
    h, w = x.shape[:2] if first else x.shape[-2:]
    if h % p0 or w % p1:
        raise ValueError(f"pool {pool} does not divide image shape {(h, w)}")
    if first:
        return jnp.max(jnp.reshape(x, (h // p0, p0, w // p1, p1, *x.shape[2:])), axis=(1, 3))
    x = jnp.reshape(x, (*x.shape[:-2], h // p0, p0, w // p1, p1))
    return jnp.max(x, axis=(-3, -1))


def preprocess(pano: jax.Array, cfg: PanoramaConfig, rng: jax.Array | None = None) -> jax.Array:
    """Paper Eq. (preprocess): MaxPool(psi(clamp(P)) + eps), eps ~ N(0, noise_std^2) only when rng is given.

    Max-pooling inverse depth keeps the nearest depth of each window, so thin near structures survive.

    Args:
      pano: (..., H, W) depth in metres.
      cfg: clamp range, beta/gamma, noise_std and pool window.
      rng: PRNG key for the training noise, or None (evaluation).
    Returns:
      (..., H / pool[0], W / pool[1]) float32.
    """
    x = inverse_depth(pano, cfg)
    if rng is not None:
        x = x + cfg.noise_std * jax.random.normal(rng, x.shape, jnp.float32)
    return max_pool(x, cfg.pool)


def panorama_input(st: Stitcher, depth: jax.Array, cfg: PanoramaConfig, rng: jax.Array | None = None,
                   failed: jax.Array | None = None) -> jax.Array:
    """Camera depth (..., C, H0, W0) -> [fail_cameras] -> stitch -> preprocess: the PanoDP policy input
    (..., H / pool[0], W / pool[1]).

    Equal to `preprocess(stitch(st, depth), cfg, rng)` (the same noise draw), computed with the pixel axes leading
    until after the pool, so the full-resolution panorama is never transposed (see _stitch_pixels_first).
    """
    if failed is not None:
        depth = fail_cameras(depth, failed, cfg.failed_depth_m)
    x = inverse_depth(_stitch_pixels_first(st, depth), cfg)  # (H, W, ...)
    h, w = x.shape[:2]
    if rng is not None:  # drawn in preprocess's shape, so both orders add the same noise
        noise = jax.random.normal(rng, (*x.shape[2:], h, w), jnp.float32)
        x = x + cfg.noise_std * jnp.moveaxis(noise, (-2, -1), (0, 1))
    return _pixels_last(max_pool(x, cfg.pool, first=True))


def forward_input(depth: jax.Array, cfg: PanoramaConfig, rng: jax.Array | None = None) -> jax.Array:
    """DPD-dagger input: `preprocess` of the single forward image (..., 1, H0, W0) -> (..., H0/p0, W0/p1).

    No stitching; 48 x 64 with the default (4, 4) pool gives 12 x 16.
    """
    if depth.shape[-3] != 1:
        raise ValueError(f"forward_input expects one camera on axis -3, got depth shape {depth.shape}")
    return preprocess(depth[..., 0, :, :], cfg, rng)


def views_input(depth: jax.Array, cfg: PanoramaConfig, rng: jax.Array | None = None) -> jax.Array:
    """concat_mlp input: every camera image (..., C, H0, W0) preprocessed like the panorama (clamp, psi, noise,
    `cfg.pool` max-pool) and the C pooled views stacked along rows: (..., C * H0/p0, W0/p1), camera k in rows
    [k H0/p0, (k + 1) H0/p0). Flattened row-major this is the concatenation of the flattened views. No stitching.
    """
    x = preprocess(depth, cfg, rng)  # (..., C, h, w)
    return jnp.reshape(x, (*x.shape[:-3], x.shape[-3] * x.shape[-2], x.shape[-1]))


__all__ = [
    "Stitcher", "stitch", "fail_cameras", "preprocess", "panorama_input", "forward_input", "views_input",
    "inverse_depth", "max_pool", "pano_angles", "pano_dirs_b", "cam_azimuths", "reprojection", "wrap_angle",
]

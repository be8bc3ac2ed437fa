"""Fused depth-camera ray casting as one Pallas kernel: rays made in the kernel, every sensed geom tested per tile.

The GPU path of `raycast.sense_depth` (``SensorConfig.backend``); `raycast` stays the CPU path and the reference.
Same frames, units and result as `raycast.sense_depth`: depth (N, C, H0, W0) in m, ``d_max`` where nothing is hit,
drone n's own geoms invisible to its rays, consistent with ``mujoco.mj_ray``.

Design:

* **One program = one drone × one camera tile** of ``tile`` = (rows, cols) pixels (powers of two, Triton's rule);
  the grid is (drones, cameras, tile rows, tile cols) and ``vmap`` over worlds adds a leading grid axis (Pallas'
  batching rule). The image is padded up to whole tiles and cropped after.
* **Rays in registers**: each program makes its pixel directions from the pinhole intrinsics (as
  `cameras.camera_dirs_cam`) and the drone's body-to-world rotation; no (rays × 3) array exists in memory.
* **Per-drone candidate lists** (XLA, before the kernel): for each drone and type group, the geoms that are not
  its own and whose bounding sphere comes within ``d_max``, nearest surface first, at most
  ``SensorConfig.kernel_candidates`` (`jax.lax.top_k`). *Approximation*: a drone with more qualifying geoms of a
  type than that drops the farthest; with at most that many (every training world; a bench reports the count in
  big scenes) the result is exact. Two layouts of the same lists, the same result: indices into the type's table
  (default), or ``gathered``: each drone's candidates as contiguous rows with their geometry relative to the drone
  precomputed (`candidate_rows`), so a loop step makes no dependent index load.
* **Geoms as scalars**: each type group is a small (G, 16) table (centre, rotation, size, bounding radius) read
  one row at a time with scalar loads (cached, uniform over the program). A program walks its drone's list while
  the next geom's surface distance is within the farthest depth its tile still reads (the list is sorted, so the
  rest cannot be nearer: an exact early exit); a geom is ray-tested only when its bounding sphere meets the tile's
  cone (the conservative cosine test of `raycast.select_candidates`; the tile cones are static, computed on the
  host in the body frame and rotated in the kernel), as a ``lax.cond`` on a scalar. Planes are never culled.
* **Ray math**: the component forms of `raycast` (``*_xyz``), one copy of the formulas for both paths, written
  without matmuls (exact float32 on GPUs).

On the CPU the same kernel runs in Pallas interpret mode (tests at toy size); it is not the CPU fast path.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from jax.experimental import pallas as pl

from panodp_mjx.sim import raycast
from panodp_mjx.sim.cameras import camera_dirs_b
from panodp_mjx.config import SensorConfig

ROW = 16  # floats per geom / drone table row (a power of two)
C_MAT, C_SIZE, C_RB = 3, 12, 15  # geom table columns: centre 0:3, rotation (row-major) 3:12, size 12:15, rbound 15
DEFAULT_TILE = (8, 16)
DEFAULT_WARPS = 1
DEFAULT_GATHERED = False


def _next_pow2(n: int) -> int:
    return 1 << max(0, (int(n) - 1).bit_length())


def kernel_tile(sensor: SensorConfig, tile: tuple[int, int] | None = None) -> tuple[int, int]:
    """(rows, cols) of one program's tile: powers of two, at most the image side rounded up to a power of two."""
    th, tw = tile or DEFAULT_TILE
    for v in (th, tw):
        if v < 1 or v & (v - 1):
            raise ValueError(f"depth_kernel: tile sides must be powers of two, got {(th, tw)}")
    return min(th, _next_pow2(sensor.height)), min(tw, _next_pow2(sensor.width))


def tile_cones(sensor: SensorConfig, tile: tuple[int, int]) -> np.ndarray:
    """(C, TR, TC, 4) float32: per camera tile, the body-frame cone axis (3) and cosine of its half angle.

    Computed in float64 over the tile's real pixels (padding excluded) with `raycast.CONE_COS_SLACK` subtracted.
    """
    th, tw = tile
    dirs = camera_dirs_b(sensor).astype(np.float64)  # (C, H, W, 3)
    c, h, w, _ = dirs.shape
    tr, tc = -(-h // th), -(-w // tw)
    out = np.zeros((c, tr, tc, 4), np.float32)
    for ci in range(c):
        for i in range(tr):
            for j in range(tc):
                d = dirs[ci, i * th:(i + 1) * th, j * tw:(j + 1) * tw].reshape(-1, 3)
                s = d.sum(0)
                axis = s / np.linalg.norm(s)
                cos_half = float(np.clip((d @ axis).min(), -1.0, 1.0)) - raycast.CONE_COS_SLACK
                out[ci, i, j] = (*axis, cos_half)
    return out


def _pack_group(group: raycast.TypeGroup, arrays) -> jax.Array:
    """(Gp, 16) float32 table [centre, rotation (row-major), size, rbound], rows padded to a power of two."""
    center, xmat, size, rbound = arrays
    g = group.size
    table = jnp.concatenate([center, xmat.reshape(g, 9), size, rbound[:, None]], axis=1).astype(jnp.float32)
    return jnp.pad(table, ((0, _next_pow2(g) - g), (0, 0)))


def candidate_lists(group: raycast.TypeGroup, arrays, origin_w, self_index, d_max: float, k: int) -> jax.Array:
    """(N, Kp) int32: per drone, the group's geoms it may see (not its own, bounding sphere within d_max), nearest
    surface first, -1 after the last; Kp = min(k, G) rounded up to a power of two."""
    center, _, _, rbound = arrays
    rel = center[None, :, :] - origin_w[:, None, :]
    surf = jnp.sqrt(raycast._dot(rel, rel)) - rbound[None, :]
    ok = (surf <= d_max) & (jnp.asarray(group.owner)[None, :] != self_index[:, None])
    kk = min(k, group.size)
    score, idx = jax.lax.top_k(jnp.where(ok, -surf, -jnp.inf), kk)
    idx = jnp.where(score > -jnp.inf, idx, -1).astype(jnp.int32)
    return jnp.pad(idx, ((0, 0), (0, _next_pow2(kk) - kk)), constant_values=-1)


G_P, G_MAT, G_SIZE, G_RB, G_DIST, G_SURF, G_SIN, G_COS, G_IN = 0, 3, 12, 15, 16, 17, 18, 19, 20
GROW = 32  # floats per gathered candidate row (a power of two)


def candidate_rows(group: raycast.TypeGroup, arrays, origin_w, self_index, d_max: float, k: int) -> jax.Array:
    """(N, Kp, 32) float32: per drone, its `candidate_lists` geoms as rows, nearest first: the origin relative to
    the geom centre (origin - centre), rotation (row-major), size, bounding radius, centre distance, surface
    distance (inf past the list's end), sine and cosine of the bounding sphere's half angle, inside flag (1: the
    origin is inside the bounding sphere). One contiguous row per loop step: the kernel makes no index load."""
    center, xmat, size, rbound = arrays
    idx = candidate_lists(group, arrays, origin_w, self_index, d_max, k)  # (N, Kp)
    live = idx >= 0
    g = jnp.maximum(idx, 0)
    p = origin_w[:, None, :] - center[g]  # (N, Kp, 3)
    rb = rbound[g]
    dist, inside, dist_safe, sin_r, cos_r = _bound_angle(p[..., 0], p[..., 1], p[..., 2], rb)
    surf = jnp.where(live, dist - rb, jnp.inf)
    n, kp = idx.shape
    rows = jnp.concatenate([p, xmat[g].reshape(n, kp, 9), size[g], rb[..., None], dist_safe[..., None],
                            surf[..., None], sin_r[..., None], cos_r[..., None],
                            inside.astype(jnp.float32)[..., None]], axis=-1).astype(jnp.float32)
    return jnp.pad(rows, ((0, 0), (0, 0), (0, GROW - rows.shape[-1])))


def _plane_owner(group: raycast.TypeGroup) -> jax.Array:
    owner = np.full((_next_pow2(group.size),), raycast.NO_OWNER, np.int32)
    owner[:group.size] = group.owner
    return jnp.asarray(owner)


# ----------------------------------------------------------------------------------------------------------------
# The kernel.


def _to_local(m, x, y, z):
    """R^T (x, y, z) for a rotation given as 9 row-major scalars (elementwise: exact float32 on GPUs)."""
    return (x * m[0] + y * m[3] + z * m[6], x * m[1] + y * m[4] + z * m[7], x * m[2] + y * m[5] + z * m[8])


def _bound_angle(px, py, pz, rb):
    """(distance, inside, safe distance, sine, cosine of the half angle) of a bounding sphere of radius rb seen from
    an origin at p = origin - centre (components; arrays or kernel scalars)."""
    dist = jnp.sqrt(px * px + py * py + pz * pz)
    inside = dist <= rb
    dist_safe = jnp.where(inside, 1.0, dist)
    sin_r = jnp.where(inside, 1.0, rb / dist_safe)
    return dist, inside, dist_safe, sin_r, jnp.sqrt(jnp.maximum(1.0 - sin_r * sin_r, 0.0))


def _in_cone(px, py, pz, dist_safe, sin_r, cos_r, inside, ax, ay, az, cos_h, sin_h):
    """Whether a bounding sphere (seen at half angle asin(sin_r) from the origin) meets the tile's cone."""
    cos_sum = cos_h * cos_r - sin_h * sin_r
    sin_sum = sin_h * cos_r + cos_h * sin_r
    everywhere = (sin_sum <= 0.0) & (cos_sum < 0.0)
    cos_c = -(px * ax + py * ay + pz * az) / dist_safe
    return inside | everywhere | (cos_c >= cos_sum)


def _hit_xyz(gtype, px, py, pz, vx, vy, vz, m, s0, s1, s2):
    """Ray parameter of the first hit (inf: none); p is origin - centre in the world frame, m the rotation."""
    if gtype == raycast.SPHERE:
        return raycast.sphere_xyz(px, py, pz, vx, vy, vz, s0)
    m = m()
    lpx, lpy, lpz = _to_local(m, px, py, pz)
    lvx, lvy, lvz = _to_local(m, vx, vy, vz)
    return raycast.HIT_XYZ[gtype](lpx, lpy, lpz, lvx, lvy, lvz, s0, s1, s2)


def _lower_if(in_cone, gtype, px, py, pz, vx, vy, vz, m, size, run, far):
    """(running depth, its tile maximum) lowered by one geom's hits when its bounding sphere meets the tile's cone
    (a scalar ``lax.cond``: the rotation ``m()`` and ``size()`` are loaded only then)."""
    def hit(state):
        run, _ = state
        run = jnp.minimum(run, _hit_xyz(gtype, px, py, pz, vx, vy, vz, m, *size()))
        return run, jnp.max(run)

    return jax.lax.cond(in_cone, hit, lambda state: state, (run, far))


def _gathered_loop(rows, gtype, vx, vy, vz, ax, ay, az, cos_h, sin_h):
    """(cond, body) of the while loop over one drone's candidate rows (`candidate_rows`), nearest first."""
    n_cand = rows.shape[0]

    def surface(j):
        return jnp.where(j < n_cand, rows[jnp.minimum(j, n_cand - 1), G_SURF], jnp.inf)

    def more(carry):
        j, run, far = carry
        return surface(j) <= far

    def step(carry):
        j, run, far = carry
        px, py, pz = rows[j, G_P], rows[j, G_P + 1], rows[j, G_P + 2]
        in_cone = _in_cone(px, py, pz, rows[j, G_DIST], rows[j, G_SIN], rows[j, G_COS], rows[j, G_IN] > 0.5,
                           ax, ay, az, cos_h, sin_h)

        run, far = _lower_if(in_cone, gtype, px, py, pz, vx, vy, vz,
                             lambda: [rows[j, G_MAT + k] for k in range(9)],
                             lambda: [rows[j, G_SIZE + k] for k in range(3)], run, far)
        return j + 1, run, far

    return more, step


def _indexed_loop(cand, table, gtype, ox, oy, oz, vx, vy, vz, ax, ay, az, cos_h, sin_h):
    """(cond, body) of the while loop over one drone's candidate indices (`candidate_lists`) into the group table."""
    n_cand = cand.shape[0]

    def surface(j):
        """(geom row, surface distance from the origin; inf past the list's end)."""
        g = cand[jnp.minimum(j, n_cand - 1)]
        gs = jnp.maximum(g, 0)
        px, py, pz = ox - table[gs, 0], oy - table[gs, 1], oz - table[gs, 2]
        dist = jnp.sqrt(px * px + py * py + pz * pz)
        live = (j < n_cand) & (g >= 0)
        return gs, jnp.where(live, dist - table[gs, C_RB], jnp.inf)

    def more(carry):
        j, run, far = carry
        return surface(j)[1] <= far

    def step(carry):
        j, run, far = carry
        g, _ = surface(j)
        px, py, pz = ox - table[g, 0], oy - table[g, 1], oz - table[g, 2]
        _, inside, dist_safe, sin_r, cos_r = _bound_angle(px, py, pz, table[g, C_RB])
        in_cone = _in_cone(px, py, pz, dist_safe, sin_r, cos_r, inside, ax, ay, az, cos_h, sin_h)

        run, far = _lower_if(in_cone, gtype, px, py, pz, vx, vy, vz,
                             lambda: [table[g, C_MAT + k] for k in range(9)],
                             lambda: [table[g, C_SIZE + k] for k in range(3)], run, far)
        return j + 1, run, far

    return more, step


def _make_kernel(geoms: raycast.SensedGeoms, sensor: SensorConfig, tile: tuple[int, int], gathered: bool):
    th, tw = tile
    f = sensor.focal_px
    half_w, half_h = sensor.width / 2.0, sensor.height / 2.0
    d_max = float(sensor.d_max_m)
    types = tuple((g.geom_type, g.size) for g in geoms.groups)

    def kernel(cam_ref, cone_ref, drone_ref, *refs):
        out_ref = refs[-1]
        group_refs = refs[:-1]
        t_row, t_col = pl.program_id(2), pl.program_id(3)
        # pixel directions, camera frame (x right, y down, z forward), then body, then world
        rows = (t_row * th + jax.lax.broadcasted_iota(jnp.int32, (th, tw), 0)).astype(jnp.float32)
        cols = (t_col * tw + jax.lax.broadcasted_iota(jnp.int32, (th, tw), 1)).astype(jnp.float32)
        x = (cols + 0.5 - half_w) / f
        y = (rows + 0.5 - half_h) / f
        inv = 1.0 / jnp.sqrt(x * x + y * y + 1.0)
        ca, sa = cam_ref[0], cam_ref[1]
        bx, by, bz = (x * sa + ca) * inv, (sa - x * ca) * inv, -y * inv
        ox, oy, oz = drone_ref[0], drone_ref[1], drone_ref[2]
        r = [drone_ref[3 + k] for k in range(9)]  # R_wb row-major
        vx = bx * r[0] + by * r[1] + bz * r[2]
        vy = bx * r[3] + by * r[4] + bz * r[5]
        vz = bx * r[6] + by * r[7] + bz * r[8]
        # the tile's cone, world frame
        cx_b, cy_b, cz_b, cos_h = cone_ref[0], cone_ref[1], cone_ref[2], cone_ref[3]
        ax = cx_b * r[0] + cy_b * r[1] + cz_b * r[2]
        ay = cx_b * r[3] + cy_b * r[4] + cz_b * r[5]
        az = cx_b * r[6] + cy_b * r[7] + cz_b * r[8]
        sin_h = jnp.sqrt(jnp.maximum(1.0 - cos_h * cos_h, 0.0))
        me = drone_ref[12].astype(jnp.int32)  # the casting drone's index (its own geoms are invisible)

        running = jnp.full((th, tw), d_max, jnp.float32)
        it = iter(group_refs)
        for gtype, count in types:
            if gtype == raycast.PLANE:
                table, owner = next(it), next(it)

                def plane(i, run, table=table, owner=owner):
                    def hit(run):
                        m = [table[i, C_MAT + k] for k in range(9)]
                        px, py, pz = ox - table[i, 0], oy - table[i, 1], oz - table[i, 2]
                        lpx, lpy, lpz = _to_local(m, px, py, pz)
                        lvx, lvy, lvz = _to_local(m, vx, vy, vz)
                        return jnp.minimum(run, raycast.plane_xyz(lpx, lpy, lpz, lvx, lvy, lvz, table[i, C_SIZE],
                                                                  table[i, C_SIZE + 1]))
                    return jax.lax.cond(owner[i] != me, hit, lambda run: run, run)

                running = jax.lax.fori_loop(0, count, plane, running)
                continue
            if gathered:
                more, step = _gathered_loop(next(it), gtype, vx, vy, vz, ax, ay, az, cos_h, sin_h)
            else:
                table = next(it)
                more, step = _indexed_loop(next(it), table, gtype, ox, oy, oz, vx, vy, vz, ax, ay, az, cos_h, sin_h)
            _, running, _ = jax.lax.while_loop(more, step, (jnp.int32(0), running, jnp.max(running)))
        out_ref[...] = running

    return kernel


def _on_cpu() -> bool:
    return jax.default_backend() == "cpu"


def _sense(geoms, arrays, origin_w, R_wb, self_index, sensor, tile, num_warps, interpret, gathered):
    n = origin_w.shape[0]
    th, tw = tile
    c, h, w = sensor.n_cams, sensor.height, sensor.width
    tr, tc = -(-h // th), -(-w // tw)
    yaw = np.radians(np.asarray(sensor.cam_yaws_deg, np.float64))
    cam = jnp.asarray(np.stack([np.cos(yaw), np.sin(yaw)], axis=1).astype(np.float32))  # (C, 2)
    cones = jnp.asarray(tile_cones(sensor, tile))  # (C, TR, TC, 4)
    drones = jnp.concatenate([origin_w, R_wb.reshape(n, 9), self_index.astype(jnp.float32)[:, None],
                              jnp.zeros((n, ROW - 13), jnp.float32)], axis=1)  # (N, 16)
    operands, specs = [cam, cones, drones], [
        pl.BlockSpec((None, 2), lambda i, j, a, b: (j, 0)),
        pl.BlockSpec((None, None, None, 4), lambda i, j, a, b: (j, a, b, 0)),
        pl.BlockSpec((None, ROW), lambda i, j, a, b: (i, 0)),
    ]
    for group, arr in zip(geoms.groups, arrays):
        if gathered and group.geom_type != raycast.PLANE:
            rows = candidate_rows(group, arr, origin_w, self_index, sensor.d_max_m, sensor.kernel_candidates)
            operands.append(rows)
            specs.append(pl.BlockSpec((None,) + rows.shape[1:], lambda i, j, a, b: (i, 0, 0)))
            continue
        table = _pack_group(group, arr)
        operands.append(table)
        specs.append(pl.BlockSpec(table.shape, lambda i, j, a, b: (0, 0)))
        if group.geom_type == raycast.PLANE:
            owner = _plane_owner(group)
            operands.append(owner)
            specs.append(pl.BlockSpec(owner.shape, lambda i, j, a, b: (0,)))
        else:
            cand = candidate_lists(group, arr, origin_w, self_index, sensor.d_max_m, sensor.kernel_candidates)
            operands.append(cand)
            specs.append(pl.BlockSpec((None, cand.shape[1]), lambda i, j, a, b: (i, 0)))
    params = None
    if not interpret:
        from jax.experimental.pallas import triton as pltriton
        params = pltriton.CompilerParams(num_warps=num_warps, num_stages=1)
    out = pl.pallas_call(
        _make_kernel(geoms, sensor, tile, gathered),
        out_shape=jax.ShapeDtypeStruct((n, c, tr * th, tc * tw), jnp.float32),
        grid=(n, c, tr, tc),
        in_specs=specs,
        out_specs=pl.BlockSpec((None, None, th, tw), lambda i, j, a, b: (i, j, a, b)),
        interpret=interpret,
        compiler_params=params,
        name="panodp_depth",
    )(*operands)
    return out[:, :, :h, :w]


def sense_depth(geoms: raycast.SensedGeoms, mx, d, origin_w: jax.Array, R_wb: jax.Array, sensor: SensorConfig,
                *, self_index: jax.Array | None = None, tile: tuple[int, int] | None = None,
                num_warps: int = DEFAULT_WARPS, interpret: bool | None = None,
                gathered: bool = DEFAULT_GATHERED) -> jax.Array:
    """Depth images (N, C, H0, W0) in m, as `raycast.sense_depth` but exact (no candidate limit) and fused.

    Args:
      geoms, mx, d: the world's static geom table, MJX model and data (kinematics run).
      origin_w: (N, 3) camera centres, world frame (m). R_wb: (N, 3, 3) body-to-world rotations.
      self_index: (N,) drone index of each row (its geoms are not seen); default ``arange(N)``.
      sensor: the cameras (``max_candidates``, ``cull_tile_px``, ``candidate_block``, ``drone_chunk`` unused).
      tile: (rows, cols) pixels per program, powers of two (default `DEFAULT_TILE`).
      num_warps: Triton warps per program (GPU only).
      interpret: run in Pallas interpret mode; default: on the CPU only.
      gathered: candidates as contiguous per-drone rows (`candidate_rows`) instead of indices into the type's
        table (`candidate_lists`); same result.
    """
    if interpret is None:
        interpret = _on_cpu()
    origin_w = jax.lax.stop_gradient(jnp.asarray(origin_w, jnp.float32))
    R_wb = jax.lax.stop_gradient(jnp.asarray(R_wb, jnp.float32))
    n = origin_w.shape[0]
    self_index = jnp.arange(n, dtype=jnp.int32) if self_index is None else jnp.asarray(self_index, jnp.int32)
    arrays = raycast._world_arrays(geoms, mx, d)
    return _sense(geoms, arrays, origin_w, R_wb, self_index, sensor, kernel_tile(sensor, tile), int(num_warps),
                  bool(interpret), bool(gathered))


__all__ = ["sense_depth", "tile_cones", "kernel_tile", "candidate_lists", "candidate_rows", "DEFAULT_TILE",
           "DEFAULT_WARPS", "DEFAULT_GATHERED"]

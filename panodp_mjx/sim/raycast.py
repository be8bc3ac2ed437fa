"""Batched, culled depth ray casting against one MJX world, consistent with ``mujoco.mj_ray``.

Frames and units: every position and direction is in the world frame (m); rays are ``origin_w + x * dir_w`` with
unit ``dir_w`` and ``x`` the distance along the ray (m). A ray that hits nothing within ``d_max`` reads ``d_max``.

Design (one world; vmap over worlds outside):

* **Static geom table** (`SensedGeoms`, NumPy, built once): the geoms the sensor sees (``mj_ray``'s filters:
  geom group flags and visibility (alpha) from the host model), grouped by geom type, each with the index of the
  drone that owns it (drone i's proxy and every geom on drone i's body → i; -1 otherwise). Traced code never
  branches on data: the groups are Python-level loops over static index arrays.
* **Planes** (the floor) are intersected analytically with every ray, never culled.
* **Culling** (per drone and per ray *bundle*: `sense_depth` makes one bundle per camera tile,
  ``SensorConfig.cull_tile_px``): of each type group, only the K = ``max_candidates`` geoms with the smallest
  surface distance (centre distance − bounding radius) are ray-tested, keeping only geoms that are not the drone's
  own, lie within ``d_max`` of the origin and whose bounding sphere meets the bundle's cone (axis = mean ray
  direction, half angle = largest ray angle to it; a conservative test). Selection is ``jax.lax.top_k``.
  *Approximation*: a geom beyond the K nearest qualifying geoms of its type (for that drone and bundle) is
  invisible to the bundle. When K >= the number of sensed geoms of every type the result is exact; smaller
  bundles (tiles) need a smaller K for the same accuracy.
* **Intersection**: the K candidates of a type are visited in blocks of ``cand_block`` by ``lax.scan``; inside a
  block the candidates are unrolled, each an elementwise op on the (drones, bundles, rays) running minimum, so XLA
  fuses them and no (drones × rays × candidates) array is ever built; drones can further be processed in chunks
  of ``chunk`` by ``lax.map``. The per-type ray math follows MJX's ``ray.py`` (``mjx._src.ray.ray_geom`` is the
  reference) in a numerically steadier form (the discriminant from the closest-approach point) and without
  matmuls (GPUs run float32 matmuls in TF32), so float32 agrees with MuJoCo's float64 ``mj_ray`` to ~1e-5 m.

Depth is an input to the policy, not a differentiable path: every input is ``stop_gradient``ed here.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from panodp_mjx.sim.cameras import camera_dirs_b
from panodp_mjx.config import SensorConfig
from panodp_mjx.errors import SceneError
from panodp_mjx.sim.world import WorldInfo

GeomType = mujoco.mjtGeom
MINVAL = mujoco.mjMINVAL  # MuJoCo's "zero" for divisions and discriminants
N_GROUPS = mujoco.mjNGROUP
# Types whose geoms are culled and ray-tested, in evaluation order. Planes are handled apart (never culled).
PLANE, SPHERE, CAPSULE, ELLIPSOID, BOX = (int(t) for t in (
    GeomType.mjGEOM_PLANE, GeomType.mjGEOM_SPHERE, GeomType.mjGEOM_CAPSULE, GeomType.mjGEOM_ELLIPSOID,
    GeomType.mjGEOM_BOX))
SUPPORTED_TYPES = (PLANE, SPHERE, CAPSULE, ELLIPSOID, BOX)  # plain ints (compare with model.geom_type)
NO_OWNER = -1
CONE_COS_SLACK = 1e-4  # slack (in cosine) of the conservative bundle-cone test (float32 rounding)
FAR_M = 1e6  # cast_dense_mjx moves excluded geoms this far away (any hit there is beyond d_max)
DEFAULT_CAND_BLOCK = SensorConfig.candidate_block  # candidates per scan step (unrolled inside the step)


# ----------------------------------------------------------------------------------------------------------------
# Static geom table.


def bounding_radius(geom_type: int, size):
    """Radius (m) of a sphere about the geom centre enclosing the geom, from MuJoCo sizes ``size`` (..., 3).

    Works on NumPy and JAX arrays (so per-world sizes of a batched model are honoured). Planes: +inf.
    """
    xp = jnp if isinstance(size, jax.Array) else np
    if geom_type == SPHERE:
        return size[..., 0]
    if geom_type == CAPSULE:
        return size[..., 0] + size[..., 1]
    if geom_type == ELLIPSOID:
        return xp.max(size, axis=-1)
    if geom_type == BOX:
        return xp.sqrt(xp.sum(size * size, axis=-1))
    if geom_type == PLANE:
        return xp.full(size.shape[:-1], xp.inf)
    raise SceneError(f"bounding_radius: unsupported geom type {geom_type}")


@dataclasses.dataclass(frozen=True, eq=False)
class TypeGroup:
    """The sensed geoms of one geom type.

    Attributes:
      geom_type: the ``mujoco.mjtGeom`` value.
      geom_id: (G,) model geom ids.
      owner: (G,) owning drone index, ``NO_OWNER`` (-1) for geoms that belong to no drone.
      rbound: (G,) bounding radius (m) from the host model's sizes (informative: `cast` recomputes it from
        ``mx.geom_size`` so per-world sizes are honoured).
    """

    geom_type: int
    geom_id: np.ndarray
    owner: np.ndarray
    rbound: np.ndarray

    @property
    def size(self) -> int:
        return int(self.geom_id.shape[0])


@dataclasses.dataclass(frozen=True, eq=False)
class SensedGeoms:
    """Static (NumPy) description of what a depth sensor sees in a world; built once by `from_model`.

    Hashable and a leaf-less pytree, so it can be closed over, passed as a static argument or through vmap.

    Attributes:
      n_drones: drones of the world (rows of `cast`'s ``origin_w`` index them).
      groups: one `TypeGroup` per supported type present (plane first), in `SUPPORTED_TYPES` order.
      geom_owner: (ngeom,) owning drone of every model geom (-1: none), sensed or not.
      geomgroup: the six group flags used.
      ngeom: number of model geoms.
    """

    n_drones: int
    groups: tuple
    geom_owner: np.ndarray
    geomgroup: tuple
    ngeom: int

    @classmethod
    def from_model(cls, m: mujoco.MjModel, info: WorldInfo, sensor: SensorConfig) -> "SensedGeoms":
        """Builds the table from a host model and its `WorldInfo`.

        A geom is sensed when, as in ``mj_ray``, its group flag in ``sensor.geomgroup`` is set (group clamped to
        0..5) and it is visible (geom alpha, or its material's alpha, nonzero). Sensed geoms of a type other than
        plane / sphere / capsule / ellipsoid / box raise `SceneError` naming the geom.
        """
        owner = _geom_owner(m, info)
        sensed = _sensed_mask(m, sensor.geomgroup)
        for g in np.nonzero(sensed)[0]:
            if int(m.geom_type[g]) not in SUPPORTED_TYPES:
                name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, int(g)) or f"#{g}"
                tname = mujoco.mjtGeom(int(m.geom_type[g])).name
                raise SceneError(
                    f"raycast: sensed geom {name!r} (id {g}) has type {tname}; supported: "
                    f"{[mujoco.mjtGeom(t).name for t in SUPPORTED_TYPES]}. Put it in a group the sensor ignores or change its type.")
        groups = []
        for t in SUPPORTED_TYPES:
            ids = np.nonzero(sensed & (m.geom_type == t))[0].astype(np.int32)
            if ids.size:
                groups.append(TypeGroup(geom_type=int(t), geom_id=ids, owner=owner[ids].astype(np.int32),
                                        rbound=np.asarray(bounding_radius(int(t), m.geom_size[ids]), np.float64)))
        return cls(n_drones=int(info.n_drones), groups=tuple(groups), geom_owner=owner.astype(np.int32),
                   geomgroup=tuple(int(f) for f in sensor.geomgroup), ngeom=int(m.ngeom))

    def group(self, geom_type: int) -> TypeGroup | None:
        """The group of `geom_type`, or None if no sensed geom has that type."""
        for g in self.groups:
            if g.geom_type == geom_type:
                return g
        return None

    @property
    def n_sensed(self) -> int:
        return sum(g.size for g in self.groups)

    def _key(self) -> tuple:
        return (self.n_drones, self.geomgroup, self.ngeom, self.geom_owner.tobytes(),
                tuple((g.geom_type, g.geom_id.tobytes()) for g in self.groups))

    def __hash__(self) -> int:
        return hash(self._key())

    def __eq__(self, other) -> bool:
        return isinstance(other, SensedGeoms) and self._key() == other._key()


jax.tree_util.register_static(SensedGeoms)


def _geom_owner(m: mujoco.MjModel, info: WorldInfo) -> np.ndarray:
    """(ngeom,) drone index owning each geom: drone i's proxy and any geom on drone i's body → i, else -1."""
    owner = np.full(m.ngeom, NO_OWNER, np.int64)
    for i, body in enumerate(np.asarray(info.drone_body)):
        owner[m.geom_bodyid == body] = i
    for i, g in enumerate(np.asarray(info.drone_geom)):
        owner[g] = i
    return owner


def _sensed_mask(m: mujoco.MjModel, geomgroup: Sequence[int]) -> np.ndarray:
    """(ngeom,) bool: geoms ``mj_ray`` would test for this group mask (visibility + group; bodies aside)."""
    flags = np.asarray(geomgroup, bool)
    group = np.clip(m.geom_group, 0, N_GROUPS - 1)
    matid = m.geom_matid
    alpha = np.where(matid >= 0, m.mat_rgba[np.maximum(matid, 0), 3] if m.nmat else 0.0, m.geom_rgba[:, 3])
    return flags[group] & (alpha != 0)


# ----------------------------------------------------------------------------------------------------------------
# Per-type ray math in local geom frames, in component form (one copy of the formulas for this module and the
# fused kernel, `depth_kernel`): px, py, pz the ray origin and vx, vy, vz its direction in the geom frame, s0, s1,
# s2 the MuJoCo sizes; all broadcast elementwise (scalars and arrays mix). Each returns the distance (in units of
# |v|) to the first surface point with x >= 0, or +inf. The ``hit_*`` wrappers take stacked (..., 3) vectors.


def _dot(a, b):
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _roots(t, h2):
    """Roots t -/+ sqrt(h2) of a quadratic given its vertex t and squared half-gap h2; +inf if h2 < 0 or root < 0."""
    h = jnp.sqrt(jnp.maximum(h2, 0.0))
    real = h2 >= 0.0
    x0, x1 = t - h, t + h
    return jnp.where(real & (x0 >= 0), x0, jnp.inf), jnp.where(real & (x1 >= 0), x1, jnp.inf)


def _first(x0, x1):
    return jnp.where(x0 == jnp.inf, x1, x0)


def _ball_roots(px, py, pz, vx, vy, vz, vv, r2):
    """Roots of |p + x v|^2 = r2 from components (vv = |v|^2 > 0), via the closest-approach point."""
    t = -(px * vx + py * vy + pz * vz) / vv
    qx, qy, qz = px + t * vx, py + t * vy, pz + t * vz
    return _roots(t, (r2 - (qx * qx + qy * qy + qz * qz)) / vv)


def sphere_xyz(px, py, pz, vx, vy, vz, s0, s1=None, s2=None):
    """Sphere of radius s0 at the origin (rotation-invariant: world-frame p, v are fine)."""
    return _first(*_ball_roots(px, py, pz, vx, vy, vz, vx * vx + vy * vy + vz * vz, s0 * s0))


def ellipsoid_xyz(px, py, pz, vx, vy, vz, s0, s1, s2):
    """Axis-aligned ellipsoid with semi-axes s0, s1, s2: sum_j (p_j + x v_j)^2 / s_j^2 = 1 via the closest-approach
    point (no cancellation in h2)."""
    i0, i1, i2 = (1.0 / jnp.square(jnp.where(s > 0, s, MINVAL)) for s in (s0, s1, s2))
    a = vx * i0 * vx + vy * i1 * vy + vz * i2 * vz
    ok = a > MINVAL
    a_safe = jnp.where(ok, a, 1.0)
    t = -(px * i0 * vx + py * i1 * vy + pz * i2 * vz) / a_safe
    qx, qy, qz = px + t * vx, py + t * vy, pz + t * vz
    h2 = (1.0 - (qx * i0 * qx + qy * i1 * qy + qz * i2 * qz)) / a_safe
    return _first(*_roots(t, jnp.where(ok, h2, -1.0)))


def capsule_xyz(px, py, pz, vx, vy, vz, s0, s1, s2=None):
    """Capsule along z: radius s0, cylinder half length s1 (MJX's case order, same result)."""
    r2, h = s0 * s0, s1
    zero = jnp.zeros_like(vz)
    # round side: the 2-D circle problem in xy (no hit when the ray is parallel to the axis)
    a = vx * vx + vy * vy
    side_ok = a > MINVAL
    x0, x1 = _ball_roots(px, py, zero, vx, vy, zero, jnp.where(side_ok, a, 1.0), r2)
    x = jnp.where(side_ok, _first(x0, x1), jnp.inf)
    x = jnp.where(jnp.abs(pz + jnp.where(x == jnp.inf, 0.0, x) * vz) <= h, x, jnp.inf)
    # caps: half spheres at z = +h (accept z >= h) and z = -h (accept z <= -h)
    vv = vx * vx + vy * vy + vz * vz
    for sign in (1.0, -1.0):
        for xc in _ball_roots(px, py, pz - sign * h, vx, vy, vz, vv, r2):
            z = pz + jnp.where(xc == jnp.inf, 0.0, xc) * vz
            x = jnp.where((sign * z >= h) & (xc < x), xc, x)
    return x


def box_xyz(px, py, pz, vx, vy, vz, s0, s1, s2):
    """Box with half extents s0, s1, s2 (slab form of MJX's six-face test)."""
    near, far = [], []
    for p, v, s in ((px, vx, s0), (py, vy, s1), (pz, vz, s2)):
        v_safe = v + MINVAL * (v == 0)
        t1, t2 = (-s - p) / v_safe, (s - p) / v_safe
        near.append(jnp.minimum(t1, t2))
        far.append(jnp.maximum(t1, t2))
    t_near = jnp.maximum(jnp.maximum(near[0], near[1]), near[2])
    t_far = jnp.minimum(jnp.minimum(far[0], far[1]), far[2])
    hit = (t_near <= t_far) & (t_far >= 0)
    return jnp.where(hit, jnp.where(t_near >= 0, t_near, t_far), jnp.inf)


def plane_xyz(px, py, pz, vx, vy, vz, s0, s1, s2=None):
    """Plane z = 0 seen from its front (+z) side; s0, s1 > 0 bound a rectangle, <= 0 means infinite."""
    vz_safe = vz + MINVAL * (vz == 0)
    x = -pz / vz_safe
    valid = (vz <= -MINVAL) & (x >= 0)
    xv = jnp.where(valid, x, 0.0)
    hx, hy = px + xv * vx, py + xv * vy
    valid &= ((s0 <= 0) | (jnp.abs(hx) <= s0)) & ((s1 <= 0) | (jnp.abs(hy) <= s1))
    return jnp.where(valid, x, jnp.inf)


HIT_XYZ = {PLANE: plane_xyz, SPHERE: sphere_xyz, CAPSULE: capsule_xyz, ELLIPSOID: ellipsoid_xyz, BOX: box_xyz}


def _stacked(fn):
    def hit(p, v, size):
        return fn(p[..., 0], p[..., 1], p[..., 2], v[..., 0], v[..., 1], v[..., 2],
                  size[..., 0], size[..., 1], size[..., 2])
    hit.__name__ = fn.__name__.replace("_xyz", "")
    hit.__doc__ = f"`{fn.__name__}` on stacked (..., 3) origins p, directions v and sizes."
    return hit


hit_plane, hit_sphere, hit_capsule, hit_ellipsoid, hit_box = (
    _stacked(f) for f in (plane_xyz, sphere_xyz, capsule_xyz, ellipsoid_xyz, box_xyz))
HIT_FN = {PLANE: hit_plane, SPHERE: hit_sphere, CAPSULE: hit_capsule, ELLIPSOID: hit_ellipsoid, BOX: hit_box}
ROTATION_INVARIANT = (SPHERE,)


def _to_local(xmat, vec):
    """R^T vec for rotations xmat (..., 3, 3) (columns = local axes in world) and vectors vec (..., 3).

    Written elementwise (not as a matmul) so it stays exact float32 on GPUs, where matmuls default to TF32.
    """
    return vec[..., 0:1] * xmat[..., 0, :] + vec[..., 1:2] * xmat[..., 1, :] + vec[..., 2:3] * xmat[..., 2, :]


def _from_local(xmat, vec):
    """R vec (local -> world), elementwise like `_to_local`."""
    return vec[..., 0:1] * xmat[..., :, 0] + vec[..., 1:2] * xmat[..., :, 1] + vec[..., 2:3] * xmat[..., :, 2]


# ----------------------------------------------------------------------------------------------------------------
# Culling.


def bundle_cones(dirs_w):
    """Cone enclosing each ray bundle: unit axis (..., 3) = normalised mean direction and the cosine (...,) of
    its half angle (the largest ray angle to the axis).

    Args:
      dirs_w: (..., R, 3) unit ray directions (world frame).
    """
    s = jnp.sum(dirs_w, axis=-2)
    n = jnp.sqrt(_dot(s, s))[..., None]
    fallback = jnp.zeros_like(s).at[..., 0].set(1.0)
    axis = jnp.where(n > MINVAL, s / jnp.where(n > MINVAL, n, 1.0), fallback)
    cos_half = jnp.min(_dot(dirs_w, axis[..., None, :]), axis=-1)
    return axis, jnp.clip(cos_half, -1.0, 1.0)


def select_candidates(center_w, rbound, owner, origin_w, self_index, axis_w, cos_half, d_max, k):
    """Indices of the k geoms of one type group each (drone, bundle) must test, nearest surface first.

    A geom qualifies for drone n, bundle b when it is not owned by ``self_index[n]``, its bounding sphere comes
    within ``d_max`` of the origin and meets the bundle's cone: angle(axis, centre) <= half + asin(rbound/dist)
    (a ray of the bundle can only hit the sphere then), or the origin is inside it. The test is done on cosines
    (no inverse trigonometry on the (n, B, G) array) with a small conservative slack.

    Args:
      center_w: (G, 3) geom centres (world, m).  rbound: (G,) bounding radii (m).  owner: (G,) owning drone.
      origin_w: (n, 3) ray origins.  self_index: (n,) drone index of each origin.
      axis_w: (n, B, 3) bundle axes.  cos_half: (n, B) cosines of the bundle half angles.
      d_max: range (m).  k: static number of candidates, <= G.

    Returns:
      idx (n, B, k) int32 into the group, valid (n, B, k) bool.
    """
    rel = center_w[None, :, :] - origin_w[:, None, :]  # (n, G, 3)
    dist = jnp.sqrt(_dot(rel, rel))
    surf = dist - rbound[None, :]
    ok = (surf <= d_max) & (jnp.asarray(owner)[None, :] != self_index[:, None])  # (n, G)
    inside = dist <= rbound[None, :]
    dist_safe = jnp.where(inside, 1.0, dist)
    sin_r = jnp.where(inside, 1.0, rbound[None, :] / dist_safe)  # angular radius r of the bounding sphere
    cos_r = jnp.sqrt(jnp.maximum(1.0 - sin_r * sin_r, 0.0))
    cos_h = cos_half[..., None]  # (n, B, 1)
    sin_h = jnp.sqrt(jnp.maximum(1.0 - cos_h * cos_h, 0.0))
    cos_sum = cos_h * cos_r[:, None, :] - sin_h * sin_r[:, None, :]  # cos(h + r), (n, B, G)
    sin_sum = sin_h * cos_r[:, None, :] + cos_h * sin_r[:, None, :]
    everywhere = (sin_sum <= 0.0) & (cos_sum < 0.0)  # h + r >= pi: the cone covers every direction
    cos_c = _dot(rel[:, None, :, :], axis_w[:, :, None, :]) / dist_safe[:, None, :]
    in_cone = inside[:, None, :] | everywhere | (cos_c >= cos_sum - CONE_COS_SLACK)
    ok = ok[:, None, :] & in_cone
    score, idx = jax.lax.top_k(jnp.where(ok, -surf[:, None, :], -jnp.inf), k)
    return idx.astype(jnp.int32), score > -jnp.inf


# ----------------------------------------------------------------------------------------------------------------
# Casting.


def _world_arrays(geoms: SensedGeoms, mx: mjx.Model, d: mjx.Data):
    """Per type group: centres (G,3), rotations (G,3,3), sizes (G,3), bounding radii (G,) of this world."""
    out = []
    for g in geoms.groups:
        size = mx.geom_size[g.geom_id]
        out.append((jax.lax.stop_gradient(d.geom_xpos[g.geom_id]), jax.lax.stop_gradient(d.geom_xmat[g.geom_id]),
                    jax.lax.stop_gradient(size), jax.lax.stop_gradient(bounding_radius(g.geom_type, size))))
    return out


def _planes_min(group: TypeGroup, arrays, origin_w, dirs_w, self_index):
    """(n, B, R) nearest plane hit (inf: none); planes are never culled."""
    center, xmat, size, _ = arrays
    p = _to_local(xmat[None], origin_w[:, None, :] - center[None])  # (n, P, 3)
    v = _to_local(xmat[None, None, None], dirs_w[..., None, :])  # (n, B, R, P, 3)
    x = HIT_FN[group.geom_type](p[:, None, None], v, size[None, None, None])
    own = jnp.asarray(group.owner)[None, :] == self_index[:, None]  # (n, P)
    return jnp.min(jnp.where(own[:, None, None, :], jnp.inf, x), axis=-1)


def _candidates_min(group: TypeGroup, arrays, origin_w, dirs_w, self_index, axis_w, cos_half, d_max, k,
                    cand_block, running):
    """Lowers `running` (n, B, R) by the hits of group's K culled candidates, visited in blocks by lax.scan."""
    center, xmat, size, rbound = arrays
    k = min(k, group.size)
    idx, valid = select_candidates(center, rbound, group.owner, origin_w, self_index, axis_w, cos_half, d_max, k)
    block = max(1, min(cand_block, k))
    n_blocks = -(-k // block)
    pad = n_blocks * block - k
    if pad:
        idx = jnp.pad(idx, ((0, 0), (0, 0), (0, pad)))
        valid = jnp.pad(valid, ((0, 0), (0, 0), (0, pad)))
    rel = center[idx] - origin_w[:, None, None, :]  # (n, B, K, 3): centre - origin
    rotated = group.geom_type not in ROTATION_INVARIANT
    c_xmat = xmat[idx] if rotated else jnp.zeros(idx.shape + (0,), rel.dtype)
    p_local = _to_local(c_xmat, -rel) if rotated else -rel
    c_size = size[idx]
    hit = HIT_FN[group.geom_type]

    def split(a):  # (n, B, K, ...) -> (n_blocks, n, B, block, ...)
        a = a.reshape(a.shape[:2] + (n_blocks, block) + a.shape[3:])
        return jnp.moveaxis(a, 2, 0)

    def body(run, blk):
        # Candidates of the block one after another (unrolled): every op is elementwise on (n, B, R), so XLA
        # fuses the block into few loops and never builds an (n, B, R, block) array.
        p_b, m_b, s_b, ok_b = blk
        for j in range(block):
            v = _to_local(m_b[:, :, j, None], dirs_w) if rotated else dirs_w  # (n, B, R, 3)
            x = hit(p_b[:, :, j, None], v, s_b[:, :, j, None])  # (n, B, R)
            run = jnp.minimum(run, jnp.where(ok_b[:, :, j, None], x, jnp.inf))
        return run, None

    xs = (split(p_local), split(c_xmat), split(c_size), split(valid))
    if n_blocks == 1:
        return body(running, jax.tree.map(lambda a: a[0], xs))[0]
    return jax.lax.scan(body, running, xs)[0]


def _cast_drones(geoms, arrays, origin_w, dirs_w, self_index, d_max, k, cand_block):
    """cast() for a set of n drones with bundles: dirs_w (n, B, R, 3) -> (n, B, R)."""
    running = jnp.full(dirs_w.shape[:-1], d_max, dirs_w.dtype)
    axis_w, cos_half = bundle_cones(dirs_w)
    for group, arr in zip(geoms.groups, arrays):
        if group.geom_type == PLANE:
            running = jnp.minimum(running, _planes_min(group, arr, origin_w, dirs_w, self_index))
        else:
            running = _candidates_min(group, arr, origin_w, dirs_w, self_index, axis_w, cos_half, d_max, k,
                                      cand_block, running)
    return running


def cast(
    geoms: SensedGeoms,
    mx: mjx.Model,
    d: mjx.Data,
    origin_w: jax.Array,
    dirs_w: jax.Array,
    d_max: float,
    max_candidates: int,
    chunk: int = 0,
    *,
    self_index: jax.Array | None = None,
    cand_block: int = DEFAULT_CAND_BLOCK,
) -> jax.Array:
    """Distance (m) along each unit ray to the first sensed geom, ``d_max`` where none is hit within ``d_max``.

    Geom poses come from ``d.geom_xpos`` / ``d.geom_xmat`` (run kinematics first) and sizes from
    ``mx.geom_size`` (a batched model with per-world sizes works under vmap). The rays of drone ``self_index[n]``
    ignore that drone's geoms. Equivalent to ``mujoco.mj_ray`` with ``bodyexclude`` = the drone's body and the
    sensor's geomgroup, up to the culling approximation (module docstring; exact when ``max_candidates`` >= the
    size of every type group).

    Args:
      geoms: static geom table of this world's model.
      mx, d: the world's MJX model and data.
      origin_w: (N, 3) ray origins, world frame (m).
      dirs_w: (N, R, 3) unit directions, or (N, B, R, 3) for B bundles (e.g. cameras) culled separately.
      d_max: range (m).
      max_candidates: K, geoms ray-tested per drone, bundle and geom type.
      chunk: drones per ``lax.map`` chunk (bounds memory); 0 = all at once.
      self_index: (N,) drone index of each origin row; default ``arange(N)`` (row n = drone n).
      cand_block: candidates tested per scan step (memory ∝ N·R·cand_block).

    Returns:
      (N, R) or (N, B, R) distances, ``dirs_w``'s dtype, no gradient.
    """
    origin_w = jax.lax.stop_gradient(jnp.asarray(origin_w))
    dirs_w = jax.lax.stop_gradient(jnp.asarray(dirs_w))
    bundled = dirs_w.ndim == 4
    if not bundled:
        dirs_w = dirs_w[:, None]
    n = origin_w.shape[0]
    if self_index is None:
        self_index = jnp.arange(n, dtype=jnp.int32)
    self_index = jnp.asarray(self_index, jnp.int32)
    arrays = _world_arrays(geoms, mx, d)

    def run(o, v, s):
        return _cast_drones(geoms, arrays, o, v, s, d_max, max_candidates, cand_block)

    if chunk <= 0 or chunk >= n:
        out = run(origin_w, dirs_w, self_index)
    else:
        n_chunks = -(-n // chunk)
        pad = n_chunks * chunk - n

        def chunked(a):
            a = jnp.concatenate([a, jnp.repeat(a[-1:], pad, axis=0)]) if pad else a
            return a.reshape((n_chunks, chunk) + a.shape[1:])

        out = jax.lax.map(lambda xs: run(*xs), (chunked(origin_w), chunked(dirs_w), chunked(self_index)))
        out = out.reshape((n_chunks * chunk,) + out.shape[2:])[:n]
    return out if bundled else out[:, 0]


def tiled_camera_dirs_b(sensor: SensorConfig) -> np.ndarray:
    """Body-frame pixel directions grouped into culling tiles, shape (C * tiles, th * tw, 3), float32.

    Tile order: camera, tile row, tile column; pixels row-major inside a tile (`untile_depth` inverts it).
    """
    dirs = camera_dirs_b(sensor)  # (C, H, W, 3)
    c, h, w, _ = dirs.shape
    th, tw = sensor.cull_tile_hw
    dirs = dirs.reshape(c, h // th, th, w // tw, tw, 3).transpose(0, 1, 3, 2, 4, 5)
    return np.ascontiguousarray(dirs.reshape(c * (h // th) * (w // tw), th * tw, 3))


def tiled_camera_dirs_w(R_wb: jax.Array, sensor: SensorConfig) -> jax.Array:
    """World-frame tiled pixel directions (N, C * tiles, th * tw, 3) for body-to-world rotations R_wb (N, 3, 3).

    Elementwise rotation (no matmul: exact float32 on GPUs, where an einsum would run in TF32).
    """
    dirs_b = jnp.asarray(tiled_camera_dirs_b(sensor))  # (B, T, 3)
    return _from_local(jax.lax.stop_gradient(R_wb).astype(dirs_b.dtype)[:, None, None], dirs_b[None])


def untile_depth(tiled: jax.Array, sensor: SensorConfig) -> jax.Array:
    """(N, C * tiles, th * tw) -> (N, C, H0, W0), inverse of `tiled_camera_dirs_b`'s pixel order."""
    th, tw = sensor.cull_tile_hw
    c, h, w = sensor.n_cams, sensor.height, sensor.width
    x = tiled.reshape(-1, c, h // th, w // tw, th, tw).transpose(0, 1, 2, 4, 3, 5)
    return x.reshape(-1, c, h, w)


def sense_depth(geoms: SensedGeoms, mx: mjx.Model, d: mjx.Data, origin_w: jax.Array, R_wb: jax.Array,
                sensor: SensorConfig, self_index: jax.Array | None = None) -> jax.Array:
    """Depth images (N, C, H0, W0) in m of every drone's cameras (conventions: docs/ARCHITECTURE.md).

    Each culling tile (``sensor.cull_tile_hw``) of each camera is one `cast` bundle with its own K =
    ``sensor.max_candidates`` candidates per geom type; drones in chunks of ``sensor.drone_chunk``.

    Args:
      geoms, mx, d: as for `cast`.
      origin_w: (N, 3) camera centres (drone positions), world frame (m).
      R_wb: (N, 3, 3) body-to-world rotations.
      sensor: cameras, range and culling settings.
      self_index: (N,) drone index of each row (as for `cast`); default ``arange(N)``.
    """
    dirs_w = tiled_camera_dirs_w(R_wb, sensor)
    depth = cast(geoms, mx, d, origin_w, dirs_w, sensor.d_max_m, sensor.max_candidates, sensor.drone_chunk,
                 self_index=self_index, cand_block=sensor.candidate_block)
    return untile_depth(depth, sensor)


def cast_dense_mjx(mx: mjx.Model, d: mjx.Data, origin_w: jax.Array, dirs_w: jax.Array, d_max: float,
                   geomgroup: Sequence[int], geom_owner: np.ndarray, self_index: np.ndarray | None = None):
    """Dense reference (benchmarks/tests only): ``vmap(mjx.ray)`` over every ray and every geom.

    ``mjx.ray``'s ``bodyexclude`` must be static, so drone n's own geoms (``geom_owner == self_index[n]``) are
    excluded by moving them `FAR_M` along their local z axis in a per-drone copy of ``d.geom_xpos``. ``mjx.ray``
    uses matmuls: on GPUs run it under ``jax.default_matmul_precision("highest")`` for float32 accuracy.

    Args:
      origin_w: (N, 3); dirs_w: (N, R, 3) unit; d_max: range (m); geomgroup: six flags;
      geom_owner: (ngeom,) owning drone per geom (`SensedGeoms.geom_owner`); self_index: (N,) default arange.

    Returns:
      (N, R) distances clamped to d_max.
    """
    n = origin_w.shape[0]
    self_index = np.arange(n) if self_index is None else np.asarray(self_index)
    own = jnp.asarray(np.asarray(geom_owner)[None, :] == self_index[:, None])  # (N, ngeom)
    geomgroup = tuple(int(f) for f in geomgroup)

    def per_drone(own_n, o, dirs):
        xpos = jnp.where(own_n[:, None], d.geom_xpos + FAR_M * d.geom_xmat[:, :, 2], d.geom_xpos)
        d_n = d.replace(geom_xpos=xpos)
        dist, _ = jax.vmap(lambda v: mjx.ray(mx, d_n, o, v, geomgroup=geomgroup))(dirs)
        return jnp.where(dist < 0, d_max, jnp.minimum(dist, d_max))

    return jax.vmap(per_drone)(own, jnp.asarray(origin_w), jnp.asarray(dirs_w))


__all__ = [
    "SensedGeoms", "TypeGroup", "bounding_radius", "bundle_cones", "select_candidates", "cast", "sense_depth",
    "tiled_camera_dirs_b", "tiled_camera_dirs_w", "untile_depth",
    "cast_dense_mjx", "hit_plane", "hit_sphere", "hit_capsule", "hit_ellipsoid", "hit_box", "HIT_XYZ",
]

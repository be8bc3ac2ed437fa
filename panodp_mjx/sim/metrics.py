"""Clearance geometry (drones, obstacles, floor) and the paper's episode metrics SR / CR / MFCT / arrival / speed.

Geometry is pure JAX (jit / vmap / grad). All distances are surface-to-surface in metres, world frame, signed
(negative = penetration). Drones are spheres (their collision proxies), so a drone's clearance to an obstacle is
the signed distance from its centre to the obstacle surface minus its radius, which is exact for every type
except the ellipsoid (see `ellipsoid_distance`).

Metric definitions (paper Sec. IV, "Metrics"); a *violation* of agent i at a sample is clearance_i < margin:

* SR = N_safe / N: fraction of (active) agents with no violation at any sample of the episode.
* CR = number of new collision events / episode_s. An event is agent i going from not-violating to violating
  (the first sample counts as preceded by "not violating"), whatever the other party (drone, obstacle,
  floor). Events are counted per agent: one drone-drone contact is two events, one per agent. With
  freeze-on-collision (`freeze=True`, every evaluation) an agent leaves the episode at its first violation, so
  only that violation is its event: a frozen drone that a moving obstacle passes through is not hit again.
  With static obstacles this changes nothing (a frozen drone stays in violation, so it has no second
  not-violating -> violating transition); with moving obstacles CR becomes the first-collision rate.
* MFCT = mean over the agents that ever violate of the time of their first violation; episode_s if none does.
* n_first_drone / n_first_obstacle / n_first_floor (`MetricAccumulator` only, when `update` gets `cause`):
  agents whose first violation had its smallest clearance to a drone / an obstacle / the floor.
* arrival = fraction of agents that were within the arrive radius of their goal at *some* sample (an agent
  that reached its goal and was hit afterwards still counts; with freeze-on-collision a collider cannot
  arrive afterwards). `arrival_safe` = arrived and never violated.
* speed = mean over agents of their mean speed (m/s) over their flying samples, by default the samples before
  their first arrival and up to and including their first violation (the step into a collision is flown, the
  freeze comes after it). Agents with no flying sample are left out.

Time convention: sample k (0-based) of a (T, N) trajectory is the state at the *end* of control step k, at
time (k + 1) * dt, so episode_s = T * dt and a violation at the last sample has time episode_s. This matches a
`lax.scan` rollout that records after each step (env.apply_action passes t = (step + 1) * ctrl_dt).
Agents outside `active` (parked slots) are left out of every count and denominator.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct

from panodp_mjx.sim.norms import safe_norm
from panodp_mjx.sim.world import WorldInfo

FAR = 1.0e6  # distance (m) reported when there is nothing to collide with (no obstacle, no other drone)
ELLIPSOID_NEWTON_STEPS = 10
TYPE_NAMES = ("sphere", "capsule", "ellipsoid", "box")
_TYPE_IDS = {
    "sphere": int(mujoco.mjtGeom.mjGEOM_SPHERE),
    "capsule": int(mujoco.mjtGeom.mjGEOM_CAPSULE),
    "ellipsoid": int(mujoco.mjtGeom.mjGEOM_ELLIPSOID),
    "box": int(mujoco.mjtGeom.mjGEOM_BOX),
}


# ---------------------------------------------------------------------------------------------------------------
# Primitive signed distances in the geom's local frame. q: (..., 3) point in the local frame, s: (3,) or
# (..., 3) MuJoCo sizes. All return (...,).


def sphere_distance(q: jax.Array, s: jax.Array) -> jax.Array:
    """Exact signed distance to a sphere of radius s[0] centred at the origin."""
    return safe_norm(q) - s[..., 0]


def capsule_distance(q: jax.Array, s: jax.Array) -> jax.Array:
    """Exact signed distance to a capsule (radius s[0], half-length s[1] of its segment along local z)."""
    z = jnp.clip(q[..., 2], -s[..., 1], s[..., 1])
    return safe_norm(q - jnp.stack([jnp.zeros_like(z), jnp.zeros_like(z), z], axis=-1)) - s[..., 0]


def box_distance(q: jax.Array, s: jax.Array) -> jax.Array:
    """Exact signed distance to a box of half extents s (distance to the nearest face inside)."""
    e = jnp.abs(q) - s
    outside = safe_norm(jnp.maximum(e, 0.0))
    inside = jnp.minimum(jnp.max(e, axis=-1), 0.0)
    return outside + inside


def ellipsoid_distance(q: jax.Array, s: jax.Array, newton_steps: int = ELLIPSOID_NEWTON_STEPS) -> jax.Array:
    """Signed distance to an ellipsoid of semi-axes s; conservative outside, sign-exact everywhere.

    Outside (|q/s| > 1): the closest surface point is x(t) = s^2 q / (s^2 + t) at the root t* > 0 of
    |v(t)| = 1, v = s q / (s^2 + t). H(t) = 1 / |v(t)| - 1 is increasing and concave in t (a power mean of
    order -2 of the affine s_i^2 + t), so Newton's method on H started at a lower bound t0 <= t*
    (t0 = max(0, max_i(s_i |q_i| - s_i^2), |s q| - s_max^2)) increases monotonically towards t* without
    overshooting, and |q - x(t)| increases with t: the returned distance is never larger than the true one
    (conservative) and converges quadratically. With `newton_steps` = 10 it is exact to float32 round-off
    (~1e-5 m) for aspect ratios up to 50 and points up to 40 m away (measured against float64 bisection).
    The gradient is the exact outward normal (q - x) / |q - x| (x held constant under autodiff: envelope
    theorem).
    Inside: (|q/s| - 1) * s_min, a smooth under-estimate of the penetration depth (|value| <= true depth,
    gradient pointing outward).
    """
    s = jnp.broadcast_to(s, q.shape)
    y = jnp.abs(q)
    k = safe_norm(q / s)
    outside = k > 1.0
    s_min = jnp.min(s, axis=-1)
    s_max = jnp.max(s, axis=-1)
    s2 = s * s

    # Outside branch, evaluated on a safe point for inside queries (no NaNs in either branch's gradient).
    y_out = jnp.where(outside[..., None], y, jnp.stack([2.0 * s_max, 0 * s_max, 0 * s_max], axis=-1))
    y_c = jax.lax.stop_gradient(y_out)
    t = jnp.maximum(jnp.maximum(jnp.max(s * y_c - s2, axis=-1), safe_norm(s * y_c) - s_max * s_max), 0.0)

    def newton(_, t):
        v = s * y_c / (s2 + t[..., None])
        nv = jnp.maximum(safe_norm(v), 1e-12)
        h = 1.0 / nv - 1.0  # H(t) = 1 / |v(t)| - 1: concave, increasing, H(t0) <= 0
        dh = jnp.sum(v * v / (s2 + t[..., None]), axis=-1) / nv ** 3
        return jnp.maximum(t - h / jnp.maximum(dh, 1e-12), t)

    t = jax.lax.fori_loop(0, newton_steps, newton, t)
    x = jax.lax.stop_gradient(s2 * y_c / (s2 + t[..., None]))
    d_out = safe_norm(y_out - x)
    d_in = (k - 1.0) * s_min
    return jnp.where(outside, d_out, d_in)


_PRIMITIVES = {
    "sphere": sphere_distance,
    "capsule": capsule_distance,
    "ellipsoid": ellipsoid_distance,
    "box": box_distance,
}


# ---------------------------------------------------------------------------------------------------------------
# Obstacle set of a world.


@struct.dataclass
class ObstacleGeoms:
    """Static index data of a world's collision geometry, built once (no traced array inside).

    Attributes:
      geom: (M,) obstacle geom ids in `WorldInfo.obstacle_geom` order (static and mocap, floor excluded).
      slots: per type in TYPE_NAMES, the positions in `geom` of that type's geoms.
      has_floor: the world has the z = 0 floor plane.
      drone_geom: (N,) drone collision-proxy geom ids (for `clearance_from_data`).
    Poses come from `d.geom_xpos` / `d.geom_xmat` and sizes from `mx.geom_size` at call time, so moving (mocap)
    obstacles and batched models (vmapped geom_size) work.
    """

    geom: tuple = struct.field(pytree_node=False, default=())
    slots: tuple = struct.field(pytree_node=False, default=((), (), (), ()))
    has_floor: bool = struct.field(pytree_node=False, default=True)
    drone_geom: tuple = struct.field(pytree_node=False, default=())

    @classmethod
    def create(cls, model: mujoco.MjModel, info: WorldInfo) -> "ObstacleGeoms":
        """Groups the world's obstacle geoms by type. Raises ValueError on an unsupported type (plane, mesh, ...)."""
        geom = tuple(int(g) for g in np.asarray(info.obstacle_geom).reshape(-1))
        slots = []
        for name in TYPE_NAMES:
            slots.append(tuple(j for j, g in enumerate(geom) if int(model.geom_type[g]) == _TYPE_IDS[name]))
        covered = sum(len(x) for x in slots)
        if covered != len(geom):
            bad = [g for j, g in enumerate(geom) if not any(j in x for x in slots)]
            raise ValueError(f"obstacle geoms {bad} have types {[int(model.geom_type[g]) for g in bad]}; "
                             f"supported: {TYPE_NAMES}")
        return cls(geom=geom, slots=tuple(slots), has_floor=bool(info.floor_geom >= 0),
                   drone_geom=tuple(int(g) for g in np.asarray(info.drone_geom).reshape(-1)))

    @property
    def n(self) -> int:
        return len(self.geom)

    def type_geoms(self, name: str) -> np.ndarray:
        """Geom ids of one type, in slot order."""
        sl = self.slots[TYPE_NAMES.index(name)]
        return np.asarray([self.geom[j] for j in sl], dtype=np.int32)


def _poses(d_or_poses: Any) -> tuple[jax.Array, jax.Array]:
    if isinstance(d_or_poses, (tuple, list)):
        xpos, xmat = d_or_poses
    else:
        xpos, xmat = d_or_poses.geom_xpos, d_or_poses.geom_xmat
    xpos = jnp.asarray(xpos)
    xmat = jnp.asarray(xmat)
    return xpos, xmat.reshape(xmat.shape[:-1] + (3, 3)) if xmat.shape[-1] == 9 else xmat


def _map_chunks(fn, points: jax.Array, chunk: int) -> jax.Array:
    """fn over the leading axis of points in chunks of `chunk` rows with lax.map (0 = all at once)."""
    n = points.shape[0]
    if chunk <= 0 or n <= chunk:
        return fn(points)
    n_chunks = -(-n // chunk)
    pad = n_chunks * chunk - n
    padded = jnp.concatenate([points, jnp.broadcast_to(points[:1], (pad,) + points.shape[1:])], axis=0)
    out = jax.lax.map(fn, padded.reshape((n_chunks, chunk) + points.shape[1:]))
    return jax.tree_util.tree_map(lambda x: x.reshape((n_chunks * chunk,) + x.shape[2:])[:n], out)


def geom_distances(og: ObstacleGeoms, mx: Any, d_or_poses: Any, points_w: jax.Array) -> jax.Array:
    """Signed distance (N, M) from each point to each obstacle surface, columns in `og.geom` order.

    Args:
      og: obstacle index data.
      mx: mjx.Model (or anything with `geom_size` (ngeom, 3)); may be one world of a batched model.
      d_or_poses: mjx.Data after kinematics, or a tuple (geom_xpos (ngeom, 3), geom_xmat (ngeom, 3, 3)).
      points_w: (N, 3) world points.
    """
    points_w = jnp.asarray(points_w)
    if og.n == 0:
        return jnp.zeros((points_w.shape[0], 0), points_w.dtype)
    xpos, xmat = _poses(d_or_poses)
    size = jnp.asarray(mx.geom_size)
    cols, order = [], []
    for name, sl in zip(TYPE_NAMES, og.slots):
        if not sl:
            continue
        ids = np.asarray([og.geom[j] for j in sl], dtype=np.int32)
        c, r, s = xpos[ids], xmat[ids], size[ids]  # (Mt, 3), (Mt, 3, 3), (Mt, 3)
        q = jnp.einsum("mji,nmj->nmi", r, points_w[:, None, :] - c[None])  # local = R^T (p - c)
        cols.append(_PRIMITIVES[name](q, s[None]))
        order.extend(sl)
    out = jnp.concatenate(cols, axis=1)
    inv = np.argsort(np.asarray(order))
    return out[:, inv]


def obstacle_distance(og: ObstacleGeoms, mx: Any, d_or_poses: Any, points_w: jax.Array, chunk: int = 0
                      ) -> jax.Array:
    """Signed distance (N,) from each world point to the nearest obstacle surface (FAR if no obstacle).

    Exact for sphere, capsule and box, conservative (never too large) outside ellipsoids; floor not included
    (see `floor_distance`). Memory is (chunk or N) x M x a few floats; `chunk` > 0 maps over point chunks.
    """
    points_w = jnp.asarray(points_w)
    if og.n == 0:
        return jnp.full(points_w.shape[:1], FAR, points_w.dtype)
    return _map_chunks(lambda p: jnp.min(geom_distances(og, mx, d_or_poses, p), axis=1), points_w, chunk)


def obstacle_distance_and_normal(og: ObstacleGeoms, mx: Any, d_or_poses: Any, points_w: jax.Array,
                                 chunk: int = 0) -> tuple[jax.Array, jax.Array]:
    """(distance (N,), outward unit normal (N, 3)) of the nearest obstacle: the normalised gradient of
    `obstacle_distance` w.r.t. the point (zeros where there is no obstacle)."""
    def one(p):
        return obstacle_distance(og, mx, d_or_poses, p[None])[0]

    def block(p):
        dist, g = jax.vmap(jax.value_and_grad(one))(p)
        n = safe_norm(g)
        return dist, g / jnp.where(n > 0, n, 1.0)[:, None]

    return _map_chunks(block, jnp.asarray(points_w), chunk)


def bounding_radius(og: ObstacleGeoms, mx: Any) -> jax.Array:
    """(M,) radius of each obstacle's bounding sphere about its geom centre, in `og.geom` order."""
    if og.n == 0:
        return jnp.zeros((0,), jnp.float32)
    size = jnp.asarray(mx.geom_size)[np.asarray(og.geom, dtype=np.int32)]
    rad = {"sphere": size[:, 0], "capsule": size[:, 0] + size[:, 1], "ellipsoid": jnp.max(size, axis=-1),
           "box": safe_norm(size)}
    kind = np.zeros(og.n, dtype=np.int32)
    for i, sl in enumerate(og.slots):
        kind[list(sl)] = i
    table = jnp.stack([rad[name] for name in TYPE_NAMES], axis=0)  # (4, M)
    return table[kind, np.arange(og.n)]


def floor_distance(points_w: jax.Array) -> jax.Array:
    """Signed distance (N,) to the z = 0 floor plane: the height z."""
    return jnp.asarray(points_w)[..., 2]


def drone_distances(pos_w: jax.Array, radius: jax.Array | float, active: jax.Array | None = None,
                    chunk: int = 0) -> jax.Array:
    """Minimum surface-to-surface clearance (N,) of each drone to any other drone: min_j |p_i - p_j| - r_i - r_j.

    Args:
      pos_w: (N, 3) drone centres.
      radius: (N,) or scalar proxy radii.
      active: (N,) bool, drones present in the world (default all). Inactive (parked) drones are ignored as
        neighbours and get clearance FAR themselves. Drones frozen after a collision that stay in the scene as
        obstacles must be passed as active.
      chunk: rows per chunk (0 = all at once). All at once materialises (N, N, 3) differences: N = 4096 is 16 M
        pairs, ~200 MB of float32 differences plus 64 MB of distances; chunk = 256 keeps it at (256, N, 3).
    Differentiable (gradient 0, not NaN, at coincident drones).
    """
    pos_w = jnp.asarray(pos_w)
    n = pos_w.shape[0]
    radius = jnp.broadcast_to(jnp.asarray(radius, pos_w.dtype), (n,))
    active = jnp.ones((n,), bool) if active is None else jnp.asarray(active, bool)
    idx = jnp.arange(n)

    def rows(block):
        p, r, i, a = block
        dist = safe_norm(p[:, None, :] - pos_w[None]) - r[:, None] - radius[None]
        ok = active[None] & (i[:, None] != idx[None])
        c = jnp.min(jnp.where(ok, dist, FAR), axis=1, initial=FAR)
        return jnp.where(a, c, FAR)

    blocks = (pos_w, radius, idx, active)
    if chunk <= 0 or n <= chunk:
        return rows(blocks)
    n_chunks = -(-n // chunk)
    pad = n_chunks * chunk - n

    def split(x):
        x = jnp.concatenate([x, jnp.broadcast_to(x[:1], (pad,) + x.shape[1:])], axis=0)
        return x.reshape((n_chunks, chunk) + x.shape[1:])

    return jax.lax.map(rows, tuple(split(x) for x in blocks)).reshape(-1)[:n]


@struct.dataclass
class Clearance:
    """Per-drone clearances (N,) in metres, surface to surface (drone radius subtracted); FAR = nothing there."""

    drone: jax.Array
    obstacle: jax.Array
    floor: jax.Array

    @property
    def total(self) -> jax.Array:
        return jnp.minimum(jnp.minimum(self.drone, self.obstacle), self.floor)


CAUSES = ("unknown", "drone", "obstacle", "floor")  # MetricAccumulator.first_cause codes


def first_violation_counts(rows) -> list[int] | None:
    """[drone, obstacle, floor] first violations summed over metric dicts (map rows with `n_first_*`); None if a
    row lacks the record (written before it existed) or there are no rows."""
    if not rows or any(r.get(f"n_first_{CAUSES[1]}") is None for r in rows):
        return None
    return [int(sum(r[f"n_first_{c}"] for r in rows)) for c in CAUSES[1:]]


def violation_cause(c: Clearance) -> jax.Array:
    """(N,) int32 `CAUSES` index of the smallest of each drone's three clearances (ties: drone, then obstacle)."""
    stacked = jnp.stack([c.drone, c.obstacle, c.floor], axis=-1)
    return (jnp.argmin(stacked, axis=-1) + 1).astype(jnp.int32)


def clearance_terms(og: ObstacleGeoms, mx: Any, d_or_poses: Any, pos_w: jax.Array, radius: jax.Array | float,
                    active: jax.Array | None = None, chunk: int = 0) -> Clearance:
    """Clearance of each drone to the other drones, to the obstacles and to the floor, separately.

    Args: as `clearance`.
    """
    pos_w = jnp.asarray(pos_w)
    n = pos_w.shape[0]
    radius = jnp.broadcast_to(jnp.asarray(radius, pos_w.dtype), (n,))
    active = jnp.ones((n,), bool) if active is None else jnp.asarray(active, bool)
    c_drone = drone_distances(pos_w, radius, active, chunk)
    c_obs = jnp.where(active, obstacle_distance(og, mx, d_or_poses, pos_w, chunk) - radius, FAR)
    c_floor = jnp.where(active, floor_distance(pos_w) - radius, FAR) if og.has_floor else jnp.full((n,), FAR)
    return Clearance(drone=c_drone, obstacle=c_obs, floor=c_floor)


def clearance(og: ObstacleGeoms, mx: Any, d_or_poses: Any, pos_w: jax.Array, radius: jax.Array | float,
              active: jax.Array | None = None, chunk: int = 0) -> jax.Array:
    """Per drone (N,) minimum surface-to-surface clearance over other drones, obstacles and the floor.

    A violation is clearance < margin.

    Args:
      og: obstacle index data (`ObstacleGeoms.create`).
      mx: mjx.Model (possibly one world of a batched model); sizes read from geom_size.
      d_or_poses: mjx.Data after kinematics (obstacle poses from geom_xpos / geom_xmat) or (xpos, xmat).
      pos_w: (N, 3) drone centres, world frame.
      radius: (N,) or scalar drone proxy radius.
      active: (N,) drones present (default all); inactive ones are ignored and get FAR.
      chunk: drones per chunk for the pairwise and obstacle terms (0 = all at once).
    """
    return clearance_terms(og, mx, d_or_poses, pos_w, radius, active, chunk).total


def clearance_from_data(og: ObstacleGeoms, mx: Any, d: Any, active: jax.Array | None = None, chunk: int = 0
                        ) -> jax.Array:
    """`clearance` with drone centres from d.geom_xpos and radii from mx.geom_size of the proxy geoms."""
    ids = np.asarray(og.drone_geom, dtype=np.int32)
    xpos, _ = _poses(d)
    return clearance(og, mx, d, xpos[ids], jnp.asarray(mx.geom_size)[ids, 0], active, chunk)


# ---------------------------------------------------------------------------------------------------------------
# Episode metrics.

# The per-episode metrics every result file reports, in this order (episode.evaluate, stress, agree, the tables).
METRIC_KEYS = ("sr", "cr", "mfct", "arrival", "arrival_safe", "speed")


def _is_jax(*xs) -> bool:
    return any(isinstance(x, jax.Array) for x in xs)


def _summary(xp, ever, first_t, n_events, arrived, speed_sum, flying_steps, active, episode_s) -> dict:
    """Shared final formulas (xp = numpy or jax.numpy); see the module docstring."""
    n_agents = xp.sum(active)
    ever = ever & active
    n_collided = xp.sum(ever)
    denom = xp.maximum(n_agents, 1)
    nan = float("nan")
    sr = xp.where(n_agents > 0, (n_agents - n_collided) / denom, nan)
    mfct = xp.where(n_collided > 0, xp.sum(xp.where(ever, first_t, 0.0)) / xp.maximum(n_collided, 1), episode_s)
    arrived = arrived & active
    n_arrived = xp.sum(arrived)
    arrival = xp.where(n_agents > 0, n_arrived / denom, nan)
    arrival_safe = xp.where(n_agents > 0, xp.sum(arrived & ~ever) / denom, nan)
    has = (flying_steps > 0) & active
    per_agent = xp.where(has, speed_sum / xp.maximum(flying_steps, 1), 0.0)
    n_has = xp.sum(has)
    speed = xp.where(n_has > 0, xp.sum(per_agent) / xp.maximum(n_has, 1), 0.0)
    return {
        "sr": sr, "cr": n_events / episode_s, "mfct": mfct, "arrival": arrival, "speed": speed,
        "arrival_safe": arrival_safe, "n_agents": n_agents, "n_collided": n_collided,
        "n_safe": n_agents - n_collided, "n_events": n_events, "n_arrived": n_arrived,
        "episode_s": xp.asarray(episode_s, dtype=xp.float32) if xp is jnp else float(episode_s),
    }


def _to_python(m: dict) -> dict:
    return {k: (int(v) if k.startswith("n_") else float(v)) for k, v in m.items()}


def episode_metrics(violation, arrived, speed=None, dt: float = 1.0 / 15.0, active_mask=None, *, pos_w=None,
                    flying=None, freeze: bool = False) -> dict:
    """SR, CR, MFCT, arrival and speed of one episode from stored per-step arrays (definitions: module doc).

    Args:
      violation: (T, N) bool, clearance < margin at each sample (sample k at time (k + 1) * dt).
      arrived: (T, N) bool "within the arrive radius at sample k", or (N,) bool "reached the goal at some
        sample" (then arrival does not stop the speed average).
      speed: (T, N) speeds in m/s, or None when pos_w is given.
      dt: sample period in seconds (the control period).
      active_mask: (N,) bool agents taking part (default all).
      pos_w: (T, N, 3) positions, used when speed is None: speed at sample k >= 1 is |p_k - p_{k-1}| / dt;
        sample 0 does not count.
      flying: (T, N) bool samples that enter the speed average (default: before the first arrival and up to
        and including the first violation).
      freeze: agents freeze at their first violation: only it is counted as an event (module doc, CR).
    Returns:
      dict with `sr`, `cr`, `mfct`, `arrival`, `speed`, `arrival_safe`, `n_agents`, `n_collided`, `n_safe`,
      `n_events`, `n_arrived`, `episode_s`: Python numbers for NumPy inputs, JAX scalars otherwise (jittable).
    """
    use_jax = _is_jax(violation, arrived, speed, active_mask, pos_w, flying)
    xp = jnp if use_jax else np
    v = xp.asarray(violation, dtype=bool)
    t_len, n = v.shape
    active = xp.ones((n,), bool) if active_mask is None else xp.asarray(active_mask, dtype=bool)
    v = v & active[None]
    arrived = xp.asarray(arrived, dtype=bool)
    first_sample = xp.zeros((t_len,), bool)
    first_sample = first_sample.at[0].set(True) if use_jax else np.arange(t_len) == 0
    if speed is None:
        if pos_w is None:
            raise ValueError("episode_metrics needs speed or pos_w")
        p = xp.asarray(pos_w)
        step = xp.sqrt(xp.sum((p[1:] - p[:-1]) ** 2, axis=-1)) / dt
        speed = xp.concatenate([xp.zeros((1, n), step.dtype), step], axis=0)
        no_speed = first_sample
    else:
        speed = xp.asarray(speed)
        no_speed = xp.zeros((t_len,), bool)

    def before(x):  # x true at some sample strictly before k
        c = xp.cumsum(x.astype(xp.int32), axis=0) - x.astype(xp.int32)
        return c > 0

    if arrived.ndim == 2:
        arrived_ever = xp.any(arrived, axis=0)
        arrived_before = before(arrived)
    else:
        arrived_ever = arrived
        arrived_before = xp.zeros((t_len, n), bool)
    if flying is None:
        flying = ~before(v) & ~arrived_before
    flying = xp.asarray(flying, dtype=bool) & active[None] & ~no_speed[:, None]

    ever = xp.any(v, axis=0)
    first_t = (xp.argmax(v, axis=0) + 1) * dt
    prev = xp.concatenate([xp.zeros((1, n), bool), v[:-1]], axis=0)
    n_events = xp.sum(v & ~before(v)) if freeze else xp.sum(v & ~prev)
    speed_sum = xp.sum(xp.where(flying, speed, 0.0), axis=0)
    flying_steps = xp.sum(flying, axis=0)
    m = _summary(xp, ever, first_t, n_events, arrived_ever, speed_sum, flying_steps, active, t_len * dt)
    return m if use_jax else _to_python(m)


@struct.dataclass
class MetricAccumulator:
    """Running episode statistics of one world, updated once per sample inside lax.scan (no (T, N) storage).

    ever_violated, prev_violation, arrived, active: (N,) bool; first_violation_t, speed_sum: (N,) float32
    (seconds, m/s summed); flying_steps: (N,) int32; n_events: () int32; first_cause: (N,) int32, what the
    agent's first violation was with (`CAUSES`: 0 not given / no violation, 1 drone, 2 obstacle, 3 floor).
    """

    ever_violated: jax.Array
    first_violation_t: jax.Array
    prev_violation: jax.Array
    n_events: jax.Array
    arrived: jax.Array
    speed_sum: jax.Array
    flying_steps: jax.Array
    active: jax.Array
    first_cause: jax.Array

    @classmethod
    def init(cls, n: int, active: jax.Array | None = None) -> "MetricAccumulator":
        """Empty statistics for n agents; `active` (N,) marks the agents counted (default all)."""
        f = jnp.zeros((n,), bool)
        return cls(ever_violated=f, first_violation_t=jnp.zeros((n,), jnp.float32), prev_violation=f,
                   n_events=jnp.zeros((), jnp.int32), arrived=f, speed_sum=jnp.zeros((n,), jnp.float32),
                   flying_steps=jnp.zeros((n,), jnp.int32),
                   active=jnp.ones((n,), bool) if active is None else jnp.asarray(active, bool),
                   first_cause=jnp.zeros((n,), jnp.int32))

    def update(self, violation: jax.Array, arrived_now: jax.Array, speed: jax.Array, t: jax.Array | float,
               flying: jax.Array | None = None, freeze: bool = False, cause: jax.Array | None = None
               ) -> "MetricAccumulator":
        """Adds one sample.

        Args:
          violation: (N,) bool clearance < margin at this sample.
          arrived_now: (N,) bool within the arrive radius now (or already arrived: it is OR-ed in).
          speed: (N,) speed in m/s at this sample.
          t: time of this sample in seconds ((k + 1) * dt for sample k).
          flying: (N,) bool sample enters the speed average; default: not yet arrived at an earlier sample and
            not yet violated at an earlier sample (the same default as `episode_metrics`).
          freeze: agents freeze at their first violation: only it is counted as an event (module doc, CR).
          cause: (N,) int, the `CAUSES` index of what each agent's clearance is smallest to at this sample
            (`violation_cause`); kept for an agent's first violation. None: not recorded (counted as 0).
        """
        acc = self
        v = jnp.asarray(violation, bool) & acc.active
        if flying is None:
            flying = ~acc.ever_violated & ~acc.arrived
        flying = jnp.asarray(flying, bool) & acc.active
        new_first = v & ~acc.ever_violated
        event = new_first if freeze else v & ~acc.prev_violation
        return acc.replace(
            ever_violated=acc.ever_violated | v,
            first_violation_t=jnp.where(new_first, jnp.asarray(t, jnp.float32), acc.first_violation_t),
            prev_violation=v,
            n_events=acc.n_events + jnp.sum(event).astype(jnp.int32),
            arrived=acc.arrived | (jnp.asarray(arrived_now, bool) & acc.active),
            speed_sum=acc.speed_sum + jnp.where(flying, jnp.asarray(speed, jnp.float32), 0.0),
            flying_steps=acc.flying_steps + flying.astype(jnp.int32),
            first_cause=acc.first_cause if cause is None else
            jnp.where(new_first, jnp.asarray(cause, jnp.int32), acc.first_cause),
        )

    def finalize(self, episode_s: float | jax.Array, active: jax.Array | None = None) -> dict:
        """The metric dict of `episode_metrics` (JAX scalars) for an episode of `episode_s` seconds.

        `active` (N,) overrides the mask given to `init`.
        """
        acc = self
        act = acc.active if active is None else jnp.asarray(active, bool)
        m = _summary(jnp, acc.ever_violated, acc.first_violation_t, acc.n_events, acc.arrived, acc.speed_sum,
                     acc.flying_steps, act, jnp.asarray(episode_s, jnp.float32))
        first = acc.ever_violated & act
        for k, name in enumerate(CAUSES[1:], start=1):
            m[f"n_first_{name}"] = jnp.sum(first & (acc.first_cause == k))
        return m


def to_floats(m: dict) -> dict:
    """A metric dict with Python numbers (ints for the `n_*` counts)."""
    return _to_python(m)

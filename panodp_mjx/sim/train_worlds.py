"""Training worlds: one fixed-structure MJX template and a pure JAX sampler of per-world layouts
(docs/STRESS-BENCHMARK.md, "Training worlds").

* `train_template`: one world with n drone slots and M sphere slots, all parked out of the way.
* `sample_train_world(s)`: groups of 4-8 drones swapping sides through a random obstacle field, one of 8 fixed swap
  patterns (`SWAP_PATTERNS`, `swap_patterns_xy`), random scene yaw about the arena centre (`scene.ARENA_CENTER_W`).
* `apply_train_world`: one layout written into the template's mjx.Model (vmap it for W worlds).

Frames: world frame (z up, floor at z = 0), lengths in m, angles in rad, speeds in m/s.
"""

from __future__ import annotations

import flax.struct
import jax
import jax.numpy as jnp
import numpy as np

from panodp_mjx.config import DynamicsConfig, SceneConfig
from panodp_mjx.errors import SceneError
from panodp_mjx.sim.scene import ALTITUDE_MARGIN_M, ARENA_CENTER_W
from panodp_mjx.sim.world import Obstacle, World, WorldInfo, build_world

TRAIN_N_DRONES = 8
TRAIN_MAX_OBSTACLES = 64
TRAIN_CANDIDATES_PER_SLOT = 4  # obstacle candidates drawn per slot before clear-disc rejection
N_SWAP_PATTERNS = 8
SWAP_PATTERNS = ("parallel", "mirror", "swap", "swap-mirror", "interleave", "cross", "circle", "shuffle")
PARK_DRONE_Z_M = -50.0  # inactive drone slots, below the floor: never sensed by active drones
PARK_DRONE_SPACING_M = 5.0  # parked drones are this far apart along x (no spurious drone-drone contacts)
PARK_OBSTACLE_Z_M = -100.0  # unused obstacle slots
PARK_OBSTACLE_SPACING_M = 5.0
CROSS_SIDES = 4  # pattern 'cross': slots go round-robin on the four sides +-x, +-y of the square


def _parked(n: int, z: float, spacing: float) -> np.ndarray:
    """(n, 3) distinct parking spots along x at altitude z (m)."""
    return np.stack([spacing * np.arange(n, dtype=np.float64), np.zeros(n), np.full(n, z)], -1)


def train_template(n_drones: int = TRAIN_N_DRONES, max_obstacles: int = TRAIN_MAX_OBSTACLES,
                   dyn: DynamicsConfig = DynamicsConfig(), drone_radius: float = SceneConfig().drone_radius_m,
                   placeholder_radius_m: float = SceneConfig().obstacle_radius_m[1]) -> World:
    """The fixed-structure training world: n_drones drone slots and max_obstacles sphere slots, all parked.

    Per-world layouts from `sample_train_worlds` are written into its mjx.Model by `apply_train_world`; the
    template's own starts / goals (info.start_w, info.goal_w) are the parking spots, not a layout.
    """
    if n_drones < 1 or max_obstacles < 0:
        raise SceneError(f"train_template: need n_drones >= 1 and max_obstacles >= 0, got {n_drones}, {max_obstacles}")
    park = _parked(n_drones, PARK_DRONE_Z_M, PARK_DRONE_SPACING_M)
    obstacles = [Obstacle(type="sphere", pos=tuple(p), size=(placeholder_radius_m,), name=f"obstacle_{j}")
                 for j, p in enumerate(_parked(max_obstacles, PARK_OBSTACLE_Z_M, PARK_OBSTACLE_SPACING_M).tolist())]
    return build_world(park, park, obstacles, dyn=dyn, drone_radius=drone_radius, floor=True, name="train_template")


@flax.struct.dataclass
class TrainWorlds:
    """Batched training-world layouts (world frame, m); leading axis W (or none for a single world).

    Attributes:
      body_pos: (W, n, 3) drone body positions = starts (inactive slots parked at z = PARK_DRONE_Z_M).
      goal_w: (W, n, 3) goals (inactive: = start).
      obstacle_pos: (W, M, 3) sphere centres (unused slots parked at z = PARK_OBSTACLE_Z_M).
      obstacle_radius: (W, M) sphere radii.
      obstacle_active: (W, M) bool, slot holds a real obstacle.
      active: (W, n) bool, drone slot is in the group.
      yaw: (W,) scene rotation psi ~ U(-psi_max, psi_max) applied about z around the arena centre (rad).
      pattern: (W,) int32 swap pattern index into SWAP_PATTERNS.
      max_speed: (W,) group max speed ~ U(max_speed_mps) (m/s).
      side_distance: (W,) distance D between the two sides (m).
    """

    body_pos: jax.Array
    goal_w: jax.Array
    obstacle_pos: jax.Array
    obstacle_radius: jax.Array
    obstacle_active: jax.Array
    active: jax.Array
    yaw: jax.Array
    pattern: jax.Array
    max_speed: jax.Array
    side_distance: jax.Array


def _lateral(rank: jax.Array, count: jax.Array, gap: jax.Array) -> jax.Array:
    """Centred lateral offset of slot `rank` among `count` slots `gap` apart."""
    return (rank - 0.5 * (count - 1)) * gap


def swap_patterns_xy(slot: jax.Array, g: jax.Array, half_d: jax.Array, gap: jax.Array,
                     shuffle_rank: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Start and goal xy of every slot for each of the 8 swap patterns (local frame, before yaw).

    Side A is the line x = -D/2, side B is x = +D/2, drones on a side are `gap` apart along y.
      0 parallel: all on A, goals on B at the same y.     1 mirror: all on A, goals on B at -y (paths cross).
      2 swap: first ceil(g/2) on A, rest on B, head-on.   3 swap-mirror: as 2 with goals at -y.
      4 interleave: even slots on A, odd on B (offset by gap/2), swap.
      5 cross: slots round-robin on the four sides +-x, +-y at D/2, each straight across to the opposite side.
      6 circle: g slots on a circle of radius D/2, goals antipodal.
      7 shuffle: all on A, goals on B in a random order (shuffle_rank).

    Args:
      slot: (n,) slot indices; g: active group size (slots >= g are ignored by the caller).
      half_d: D/2; gap: drone gap on a side; shuffle_rank: (n,) random permutation rank of the active slots.

    Returns:
      start_xy, goal_xy: (P, n, 2), P = N_SWAP_PATTERNS.
    """
    g = g.astype(jnp.float32)
    slot = slot.astype(jnp.float32)

    def line(x, y):
        return jnp.stack([jnp.broadcast_to(x, y.shape), y], -1)

    y_all = _lateral(slot, g, gap)
    n_a = jnp.ceil(g / 2)
    on_a = slot < n_a
    y_split = jnp.where(on_a, _lateral(slot, n_a, gap), _lateral(slot - n_a, g - n_a, gap))
    x_split = jnp.where(on_a, -half_d, half_d)
    even = jnp.mod(slot, 2) == 0
    n_even = jnp.ceil(g / 2)
    y_inter = jnp.where(even, _lateral(jnp.floor(slot / 2), n_even, gap),
                        _lateral(jnp.floor(slot / 2), g - n_even, gap) + 0.5 * gap)
    x_inter = jnp.where(even, -half_d, half_d)
    side = jnp.mod(slot, CROSS_SIDES)
    per_side = jnp.ceil((g - side) / CROSS_SIDES)
    lat = _lateral(jnp.floor(slot / CROSS_SIDES), per_side, gap)
    ang = side * (jnp.pi / 2)
    u = jnp.stack([jnp.cos(ang), jnp.sin(ang)], -1)  # from the start side towards the opposite side
    v = jnp.stack([-jnp.sin(ang), jnp.cos(ang)], -1)  # along the side
    cross = -half_d * u + lat[:, None] * v
    cross_goal = half_d * u + lat[:, None] * v
    phi = 2.0 * jnp.pi * slot / g
    circ = half_d * jnp.stack([jnp.cos(phi), jnp.sin(phi)], -1)
    y_shuffle = _lateral(shuffle_rank.astype(jnp.float32), g, gap)

    starts = [line(-half_d, y_all), line(-half_d, y_all), line(x_split, y_split), line(x_split, y_split),
              line(x_inter, y_inter), cross, circ, line(-half_d, y_all)]
    goals = [line(half_d, y_all), line(half_d, -y_all), line(-x_split, y_split), line(-x_split, -y_split),
             line(-x_inter, y_inter), cross_goal, -circ, line(half_d, y_shuffle)]
    return jnp.stack(starts), jnp.stack(goals)


def _rotate_xy(p: jax.Array, yaw: jax.Array) -> jax.Array:
    """Rotates (..., 3) points about the vertical axis through ARENA_CENTER_W by yaw (rad)."""
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    x, y = p[..., 0] - ARENA_CENTER_W[0], p[..., 1] - ARENA_CENTER_W[1]
    return jnp.stack([c * x - s * y + ARENA_CENTER_W[0], s * x + c * y + ARENA_CENTER_W[1], p[..., 2]], -1)


def sample_train_world(rng: jax.Array, n_drones: int, n_obstacles: int, cfg: SceneConfig = SceneConfig(),
                       max_speed_mps: tuple[float, float] = DynamicsConfig().max_speed_mps) -> TrainWorlds:
    """One random training world (pure JAX; shapes static in n_drones, n_obstacles).

    Layout (local frame, then rotated by psi ~ U(-train_yaw_max_rad, +train_yaw_max_rad) about z):
      * group size g ~ U{train_group_size}, slots >= g parked; pattern ~ U{0..7} (`swap_patterns_xy`);
        side distance D ~ U(train_side_distance_m), drone gap ~ U(train_drone_gap_m), start and goal
        altitudes ~ U(train_altitude_m) per drone; group max speed ~ U(max_speed_mps).
      * obstacles: rho ~ U(train_density), count round(rho D^2 / density_area_m2) clipped to n_obstacles, spheres
        of radius U(obstacle_radius_m) uniform in the D x D square between the sides, altitude U(train_altitude_m
        widened by ALTITUDE_MARGIN_M), surfaces >= train_clear_radius_m (horizontally) from every active start /
        goal; TRAIN_CANDIDATES_PER_SLOT candidates per slot, slots without a valid candidate stay parked.
    """
    keys = jax.random.split(rng, 12)
    g = jax.random.randint(keys[0], (), cfg.train_group_size[0], cfg.train_group_size[1] + 1)
    g = jnp.minimum(g, n_drones)
    pattern = jax.random.randint(keys[1], (), 0, N_SWAP_PATTERNS)
    side_d = jax.random.uniform(keys[2], (), minval=cfg.train_side_distance_m[0], maxval=cfg.train_side_distance_m[1])
    gap = jax.random.uniform(keys[3], (), minval=cfg.train_drone_gap_m[0], maxval=cfg.train_drone_gap_m[1])
    yaw = jax.random.uniform(keys[4], (), minval=-cfg.train_yaw_max_rad, maxval=cfg.train_yaw_max_rad)
    v_max = jax.random.uniform(keys[5], (), minval=max_speed_mps[0], maxval=max_speed_mps[1])

    slot = jnp.arange(n_drones)
    active = slot < g
    order_key = jnp.where(active, jax.random.uniform(keys[6], (n_drones,)), jnp.inf)
    shuffle_rank = jnp.argsort(jnp.argsort(order_key))
    starts_xy, goals_xy = swap_patterns_xy(slot, g, 0.5 * side_d, gap, shuffle_rank)  # (P, n, 2)
    alt = cfg.train_altitude_m
    z_start = jax.random.uniform(keys[7], (n_drones,), minval=alt[0], maxval=alt[1])
    z_goal = jax.random.uniform(keys[8], (n_drones,), minval=alt[0], maxval=alt[1])
    start = jnp.concatenate([starts_xy[pattern], z_start[:, None]], -1)
    goal = jnp.concatenate([goals_xy[pattern], z_goal[:, None]], -1)

    n_cand = max(1, n_obstacles * TRAIN_CANDIDATES_PER_SLOT)
    rho = jax.random.uniform(keys[9], (), minval=cfg.train_density[0], maxval=cfg.train_density[1])
    n_obs = jnp.minimum(jnp.round(rho * side_d ** 2 / cfg.density_area_m2), n_obstacles).astype(jnp.int32)
    half_d = 0.5 * side_d
    lo = jnp.stack([-half_d, -half_d, jnp.float32(max(0.0, alt[0] - ALTITUDE_MARGIN_M))])
    hi = jnp.stack([half_d, half_d, jnp.float32(alt[1] + ALTITUDE_MARGIN_M)])
    cand = jax.random.uniform(keys[10], (n_cand, 3), minval=lo, maxval=hi)
    cand_r = jax.random.uniform(keys[11], (n_cand,), minval=cfg.obstacle_radius_m[0], maxval=cfg.obstacle_radius_m[1])
    anchors = jnp.concatenate([start, goal])[:, :2]
    anchor_on = jnp.concatenate([active, active])
    dist = jnp.linalg.norm(cand[:, None, :2] - anchors[None], axis=-1)
    dist = jnp.min(jnp.where(anchor_on[None], dist, jnp.inf), axis=1)
    valid = dist - cand_r >= cfg.train_clear_radius_m
    pick = jnp.argsort(jnp.where(valid, 0, 1), stable=True)[:n_obstacles]  # valid candidates first
    obs_on = valid[pick] & (jnp.arange(n_obstacles) < n_obs)

    park_drone = jnp.asarray(_parked(n_drones, PARK_DRONE_Z_M, PARK_DRONE_SPACING_M), jnp.float32)
    park_obs = jnp.asarray(_parked(n_obstacles, PARK_OBSTACLE_Z_M, PARK_OBSTACLE_SPACING_M), jnp.float32)
    start = jnp.where(active[:, None], _rotate_xy(start, yaw), park_drone)
    goal = jnp.where(active[:, None], _rotate_xy(goal, yaw), park_drone)
    obs_pos = jnp.where(obs_on[:, None], _rotate_xy(cand[pick], yaw), park_obs)
    obs_r = jnp.where(obs_on, cand_r[pick], cfg.obstacle_radius_m[1])
    return TrainWorlds(body_pos=start, goal_w=goal, obstacle_pos=obs_pos, obstacle_radius=obs_r,
                       obstacle_active=obs_on, active=active, yaw=yaw, pattern=pattern, max_speed=v_max,
                       side_distance=side_d)


def sample_train_worlds(rng: jax.Array, template_info: WorldInfo, n_worlds: int, cfg: SceneConfig = SceneConfig(),
                        max_speed_mps: tuple[float, float] = DynamicsConfig().max_speed_mps) -> TrainWorlds:
    """n_worlds independent training worlds for the template (pure JAX: jit with template_info, n_worlds closed
    over or static). See `sample_train_world` for the layout."""
    n_obs = len(template_info.obstacle_geom)
    return jax.vmap(lambda k: sample_train_world(k, template_info.n_drones, n_obs, cfg, max_speed_mps))(
        jax.random.split(rng, n_worlds))


def apply_train_world(mx, info: WorldInfo, tw: TrainWorlds):
    """Writes one world's layout into the template's mjx.Model (drone body_pos, sphere geom_pos / size / bounds).

    `jax.vmap(apply_train_world, in_axes=(None, None, 0))` gives a fully batched model (training.py).
    """
    obs = info.obstacle_geom
    if tw.obstacle_pos.shape[-2] != len(obs) or tw.body_pos.shape[-2] != info.n_drones:
        raise SceneError(f"apply_train_world: layout has {tw.body_pos.shape[-2]} drones / {tw.obstacle_pos.shape[-2]} "
                         f"obstacles, template has {info.n_drones} / {len(obs)}")
    r = tw.obstacle_radius.astype(mx.geom_size.dtype)
    return mx.replace(
        body_pos=mx.body_pos.at[info.drone_body].set(tw.body_pos.astype(mx.body_pos.dtype)),
        geom_pos=mx.geom_pos.at[obs].set(tw.obstacle_pos.astype(mx.geom_pos.dtype)),
        geom_size=mx.geom_size.at[obs, 0].set(r),
        geom_rbound=mx.geom_rbound.at[obs].set(r),
        geom_aabb=mx.geom_aabb.at[obs, 3:].set(jnp.broadcast_to(r[:, None], (len(obs), 3))),
    )

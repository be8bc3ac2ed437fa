"""Circle-swap layout (docs/STRESS-BENCHMARK.md): drone ring, obstacle placement, scene rotation, validation.

Every world is built by `world.build_world`; this module only decides where drones, goals and obstacles go.

* Circle swap (`circle_swap`): N drones on a ring of radius R(N) = max(min_ring_radius_m, k sqrt(N)), split into
  altitude layers so neighbours on a layer are >= spacing_m apart along the arc; every goal is diametrically
  opposite on the same layer. Random spheres fill the crossing disc (radius R) at density rho_obs (spheres per
  density_area_m2), outside obstacle-free clear discs around every start and goal; a fraction is moving (mocap).
  The whole scene is then rotated by yaw_rad about z around the arena centre (the world origin).
* Validation (`check_start_spacing`, `check_obstacles_clear`): drones too close at start / goal, user obstacles
  that touch a start or goal; shared with `bamboo.py`.
* User obstacle files and MJCF export are `mjcf_io.py`'s job, the training worlds `train_worlds.py`'s. Building
  the evaluation world of cfg.layout by name (`make_scene`, `SCENE_LAYOUTS`) is `layouts.py`'s job: it imports
  this module and `bamboo.py`.

Frames: world frame (z up, floor at z = 0), lengths in m, angles in rad, speeds in m/s.
"""

from __future__ import annotations

import argparse
import math
import os
from typing import Sequence

import mujoco
import numpy as np

from panodp_mjx.config import DynamicsConfig, EvalConfig, SceneConfig
from panodp_mjx.errors import SceneError
from panodp_mjx.sim.mjcf_io import load_obstacles_xml, quantize_for_xml, quantize_obstacle
from panodp_mjx.sim.world import GEOM_TYPES, Obstacle, World, build_world

# Arena centre (world frame, m): the ring, the crossing disc and the scene rotation are centred here.
ARENA_CENTER_W = (0.0, 0.0)
# Obstacle centres span the flight altitudes extended by this much below and above (m).
ALTITUDE_MARGIN_M = 1.0
# Two drones' proxy spheres must be at least 2 * drone_radius + START_MARGIN_M apart at start / goal (m);
# a user obstacle's surface must stay START_MARGIN_M away from every start / goal proxy sphere.
START_MARGIN_M = 0.1
# Candidate batches of the rejection sampler and how many batches it draws before giving up.
SAMPLING_BATCH_MIN = 256
SAMPLING_MAX_ROUNDS = 64
# Moving (mocap) obstacles: pos(t) = pos + amp * sin(2 pi f t + phase).
DYNAMIC_AMPLITUDE_XY_M = (1.0, 3.0)  # horizontal amplitude range, random direction
DYNAMIC_AMPLITUDE_Z_M = (0.0, 0.5)  # vertical amplitude range
DYNAMIC_FREQ_HZ = (0.05, 0.2)  # peak speed 2 pi f |amp| <= 3.8 m/s
STATIC_RGBA = (0.55, 0.55, 0.6, 1.0)
DYNAMIC_RGBA = (0.9, 0.5, 0.2, 1.0)


# ---------------------------------------------------------------------------------------------------------------
# Circle-swap geometry (pure NumPy / Python).


def ring_radius(n_agents: int, cfg: SceneConfig = SceneConfig()) -> float:
    """Ring radius R(N) = max(min_ring_radius_m, ring_radius_per_sqrt_agent_m * sqrt(N)) in m."""
    return float(max(cfg.min_ring_radius_m, cfg.ring_radius_per_sqrt_agent_m * math.sqrt(n_agents)))


def layer_counts(n_agents: int, cfg: SceneConfig = SceneConfig()) -> list[int]:
    """Drones per altitude layer: the fewest layers whose arc spacing 2 pi R / n_layer is >= spacing_m.

    Drones are split as evenly as possible (earlier layers get the extra drone).
    """
    radius = ring_radius(n_agents, cfg)
    capacity = max(1, int(math.floor(2.0 * math.pi * radius / cfg.spacing_m + 1e-9)))
    n_layers = -(-n_agents // capacity)
    base, extra = divmod(n_agents, n_layers)
    return [base + (1 if layer < extra else 0) for layer in range(n_layers)]


def layer_altitudes(n_layers: int, cfg: SceneConfig = SceneConfig()) -> np.ndarray:
    """(L,) altitude of every layer: layer_height_m + l * layer_gap_m (m)."""
    return cfg.layer_height_m + cfg.layer_gap_m * np.arange(n_layers, dtype=np.float64)


def obstacle_count(n_agents: int, cfg: SceneConfig = SceneConfig(), density: float | None = None) -> int:
    """Number of generated spheres: round(rho_obs * pi R^2 / density_area_m2) (crossing disc of radius R)."""
    rho = cfg.density if density is None else density
    radius = ring_radius(n_agents, cfg)
    return int(round(rho * math.pi * radius ** 2 / cfg.density_area_m2))


def obstacle_altitude_range(n_agents: int, cfg: SceneConfig = SceneConfig()) -> tuple[float, float]:
    """(z_min, z_max) of sphere centres: the flight layers extended by ALTITUDE_MARGIN_M, z_min >= 0 (m)."""
    z = layer_altitudes(len(layer_counts(n_agents, cfg)), cfg)
    return float(max(0.0, z[0] - ALTITUDE_MARGIN_M)), float(z[-1] + ALTITUDE_MARGIN_M)


def ring_layout(cfg: SceneConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unrotated ring starts and antipodal goals.

    Drone order is layer-major: layer 0 first, counter-clockwise from +x. Layer l is turned by l / L of its
    angular step so layers are staggered.

    Returns:
      start_w (N, 3), goal_w (N, 3) in the world frame (m), layer (N,) layer index of every drone.
    """
    counts = layer_counts(cfg.n_agents, cfg)
    radius = ring_radius(cfg.n_agents, cfg)
    z = layer_altitudes(len(counts), cfg)
    starts, layers = [], []
    for layer, n_l in enumerate(counts):
        step = 2.0 * np.pi / n_l
        theta = step * (np.arange(n_l) + layer / len(counts))
        starts.append(np.stack([radius * np.cos(theta), radius * np.sin(theta), np.full(n_l, z[layer])], -1))
        layers.append(np.full(n_l, layer))
    start = np.concatenate(starts) + np.array([*ARENA_CENTER_W, 0.0])
    goal = _antipode(start)
    return start, goal, np.concatenate(layers)


def _antipode(p_w: np.ndarray) -> np.ndarray:
    """Point reflected through the arena centre's vertical axis (same altitude)."""
    c = np.array([*ARENA_CENTER_W, 0.0])
    out = 2.0 * c - p_w
    out[..., 2] = p_w[..., 2]
    return out


def yaw_matrix(yaw_rad: float) -> np.ndarray:
    """(3, 3) rotation about world z by yaw_rad (counter-clockwise seen from above)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotate_points(p_w: np.ndarray, yaw_rad: float) -> np.ndarray:
    """Rotates (..., 3) points about the vertical axis through ARENA_CENTER_W."""
    c = np.array([*ARENA_CENTER_W, 0.0])
    return (np.asarray(p_w, np.float64) - c) @ yaw_matrix(yaw_rad).T + c


def rotate_obstacle(ob: Obstacle, yaw_rad: float) -> Obstacle:
    """The obstacle turned with the scene: position, orientation and motion amplitude rotated about z."""
    pos = tuple(rotate_points(np.array(ob.pos), yaw_rad).tolist())
    q_yaw = np.array([math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2)])
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, q_yaw, np.asarray(ob.quat, np.float64))
    motion = ob.motion
    if motion is not None:
        amp = yaw_matrix(yaw_rad) @ np.asarray(motion[:3], np.float64)
        motion = (*amp.tolist(), *motion[3:])
    return Obstacle(type=ob.type, pos=pos, size=ob.size, quat=tuple(quat.tolist()), mocap=ob.mocap,
                    motion=motion, name=ob.name, rgba=ob.rgba)


def _horizontal_distance(points_w: np.ndarray, anchors_w: np.ndarray) -> np.ndarray:
    """(P,) horizontal distance of every point to its nearest anchor (m)."""
    diff = points_w[:, None, :2] - anchors_w[None, :, :2]
    return np.sqrt(np.min(np.sum(diff ** 2, -1), axis=1))


def sample_spheres(rng: np.random.Generator, n: int, radius_m: float, z_range: tuple[float, float],
                   r_range: tuple[float, float], anchors_w: np.ndarray,
                   clear_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Rejection-samples n spheres uniformly in a disc, surfaces >= clear_m (horizontally) from every anchor.

    Args:
      rng: NumPy generator (the draw sequence depends only on its state and the arguments).
      n: number of spheres.
      radius_m: radius of the disc around ARENA_CENTER_W holding the sphere centres.
      z_range: (min, max) altitude of the centres.
      r_range: (min, max) sphere radius.
      anchors_w: (P, 3) starts and goals.
      clear_m: clear-disc radius.

    Returns:
      centres (n, 3) and radii (n,).

    Raises:
      SceneError: when SAMPLING_MAX_ROUNDS batches could not place n spheres.
    """
    centres, radii = [np.zeros((0, 3))], [np.zeros(0)]
    placed = 0
    for _ in range(SAMPLING_MAX_ROUNDS):
        if placed >= n:
            break
        m = max(SAMPLING_BATCH_MIN, 2 * (n - placed))
        rho = radius_m * np.sqrt(rng.uniform(size=m))
        theta = rng.uniform(0.0, 2.0 * np.pi, size=m)
        z = rng.uniform(*z_range, size=m)
        r = rng.uniform(*r_range, size=m)
        c = np.stack([rho * np.cos(theta) + ARENA_CENTER_W[0], rho * np.sin(theta) + ARENA_CENTER_W[1], z], -1)
        ok = _horizontal_distance(c, anchors_w) - r >= clear_m if len(anchors_w) else np.ones(m, bool)
        take = np.flatnonzero(ok)[: n - placed]
        centres.append(c[take])
        radii.append(r[take])
        placed += len(take)
    if placed < n:
        raise SceneError(
            f"SceneConfig.density: could place only {placed} of {n} obstacles in the crossing disc of radius "
            f"{radius_m:.1f} m outside the clear discs (clear_radius_m); lower density or clear_radius_m")
    return np.concatenate(centres), np.concatenate(radii)


def sphere_motions(rng: np.random.Generator, centres_w: np.ndarray, radii: np.ndarray, anchors_w: np.ndarray,
                   clear_m: float) -> np.ndarray:
    """(K, 5) motion (amp_x, amp_y, amp_z, freq_hz, phase_rad) of moving spheres.

    Horizontal amplitude: random direction, magnitude U(DYNAMIC_AMPLITUDE_XY_M) shrunk so the sphere never enters
    a clear disc; vertical amplitude U(DYNAMIC_AMPLITUDE_Z_M); frequency U(DYNAMIC_FREQ_HZ); phase U(0, 2 pi).
    """
    k = len(radii)
    direction = rng.uniform(0.0, 2.0 * np.pi, size=k)
    amp_xy = rng.uniform(*DYNAMIC_AMPLITUDE_XY_M, size=k)
    amp_z = rng.uniform(*DYNAMIC_AMPLITUDE_Z_M, size=k)
    freq = rng.uniform(*DYNAMIC_FREQ_HZ, size=k)
    phase = rng.uniform(0.0, 2.0 * np.pi, size=k)
    if len(anchors_w) and k:
        slack = _horizontal_distance(centres_w, anchors_w) - radii - clear_m
        amp_xy = np.clip(np.minimum(amp_xy, slack), 0.0, None)
    return np.stack([amp_xy * np.cos(direction), amp_xy * np.sin(direction), amp_z, freq, phase], -1)


def random_obstacles(cfg: SceneConfig, start_w: np.ndarray, goal_w: np.ndarray) -> list[Obstacle]:
    """The seeded, unrotated sphere field of a circle swap (static spheres, then a dynamic_fraction moving).

    The sphere positions and radii depend only on (seed, N, density, geometry fields); which spheres move and how
    uses an independent stream, so changing dynamic_fraction never changes the map itself.
    """
    pos_seed, motion_seed = np.random.SeedSequence(cfg.seed).spawn(2)
    n = obstacle_count(cfg.n_agents, cfg)
    anchors = np.concatenate([start_w, goal_w])
    centres, radii = sample_spheres(np.random.default_rng(pos_seed), n, ring_radius(cfg.n_agents, cfg),
                                    obstacle_altitude_range(cfg.n_agents, cfg), cfg.obstacle_radius_m, anchors,
                                    cfg.clear_radius_m)
    rng_motion = np.random.default_rng(motion_seed)
    moving = np.sort(rng_motion.permutation(n)[: int(round(cfg.dynamic_fraction * n))])
    motion = sphere_motions(rng_motion, centres[moving], radii[moving], anchors, cfg.clear_radius_m)
    motion_of = {int(j): tuple(float(x) for x in mo) for j, mo in zip(moving, motion)}
    obstacles = []
    for j in range(n):
        mo = motion_of.get(j)
        obstacles.append(Obstacle(type="sphere", pos=tuple(centres[j].tolist()), size=(float(radii[j]),),
                                  mocap=mo is not None, motion=mo, rgba=STATIC_RGBA if mo is None else DYNAMIC_RGBA))
    return obstacles


def check_start_spacing(start_w: np.ndarray, drone_radius: float, what: str = "start") -> None:
    """Refuses two drones closer than 2 * drone_radius + START_MARGIN_M (centre distance, m)."""
    n = len(start_w)
    if n < 2:
        return
    best, i, j = np.inf, 0, 0
    for lo in range(0, n, 512):  # blocks of rows: memory ~ 512 x N, not N x N
        d = np.linalg.norm(start_w[lo:lo + 512, None] - start_w[None], axis=-1)
        d[np.arange(d.shape[0]), lo + np.arange(d.shape[0])] = np.inf
        k = int(np.argmin(d))
        if d.flat[k] < best:
            best, (i, j) = float(d.flat[k]), (lo + k // n, k % n)
    limit = 2.0 * drone_radius + START_MARGIN_M
    if best < limit:
        raise SceneError(
            f"SceneConfig.spacing_m / layer_gap_m: drone {min(i, j)} and drone {max(i, j)} {what}s are "
            f"{best:.3f} m apart, need >= 2 * drone_radius_m + {START_MARGIN_M} = {limit:.3f} m")


def check_obstacles_clear(obstacles: Sequence[Obstacle], start_w: np.ndarray, goal_w: np.ndarray,
                          drone_radius: float, source: str) -> None:
    """Refuses obstacles that touch a drone's proxy sphere (inflated by START_MARGIN_M) at a start or goal.

    Exact signed distances come from mujoco.mj_geomDistance on a probe model; a bounding-sphere test filters pairs.

    Args:
      obstacles: obstacles at their initial poses (world frame).
      start_w, goal_w: (N, 3) drone starts and goals.
      drone_radius: proxy radius (m).
      source: where the obstacles come from (named in the error, e.g. the user's file).
    """
    if not obstacles:
        return
    probe_r = drone_radius + START_MARGIN_M
    spec = mujoco.MjSpec()
    for ob in obstacles:
        size = list(ob.size) + [0.0] * (3 - len(ob.size))
        spec.worldbody.add_geom(type=GEOM_TYPES[ob.type], pos=list(ob.pos), quat=list(ob.quat), size=size)
    anchors = np.concatenate([start_w, goal_w])
    for p in anchors:
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, pos=p.tolist(), size=[probe_r, 0, 0])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    m = len(obstacles)
    centre, rbound = data.geom_xpos[:m], model.geom_rbound[:m]
    near = np.linalg.norm(anchors[:, None] - centre[None], axis=-1) < rbound[None] + probe_r
    n = len(start_w)
    for a, o in zip(*np.nonzero(near)):
        dist = mujoco.mj_geomDistance(model, data, int(o), int(m + a), 1.0, None)
        if dist < 0.0:
            ob = obstacles[o]
            kind, idx = ("start", a) if a < n else ("goal", a - n)
            raise SceneError(
                f"{source}: obstacle {ob.name or o!r} ({ob.type} at {np.round(ob.pos, 3).tolist()}) overlaps drone "
                f"{idx}'s {kind} at {np.round(anchors[a], 3).tolist()}: its surface must stay >= drone_radius_m + "
                f"{START_MARGIN_M} = {probe_r:.3f} m from it; move or remove the obstacle")


def circle_swap(cfg: SceneConfig, dyn: DynamicsConfig = DynamicsConfig(),
                obstacles_xml: str | os.PathLike | None = None, drone_visual: bool = False) -> World:
    """Builds the circle-swap benchmark world (docs/STRESS-BENCHMARK.md).

    Args:
      cfg: scene geometry; n_agents, density, seed, yaw_rad, dynamic_fraction and the ring fields are used.
      dyn: dynamics config (timestep, mass, nominal lag / drag).
      obstacles_xml: optional user MJCF whose obstacle geoms (`mjcf_io.load_obstacles_xml`) are added, given in the
        arena frame: they are rotated with the scene by yaw_rad.
      drone_visual: add primitive quadrotor visuals (rendering only).

    Returns:
      The compiled world; drone i is `drone_i`, goal_w[i] is its antipode on the same layer. Coordinates are
      rounded by `mjcf_io.quantize_for_xml` (< 1e-5 relative) so `mjcf_io.write_scene` round-trips exactly.

    Raises:
      ConfigError: bad SceneConfig fields (raised when the config is built).
      SceneError: starts closer than 2 * drone_radius_m + START_MARGIN_M, obstacles that cannot be placed, or
        bad / overlapping user obstacles.
    """
    if not isinstance(cfg, SceneConfig):
        raise SceneError(f"circle_swap: cfg must be a SceneConfig, got {type(cfg).__name__}")
    start, goal, _ = ring_layout(cfg)
    check_start_spacing(start, cfg.drone_radius_m, "start")
    obstacles = random_obstacles(cfg, start, goal)
    user = load_obstacles_xml(obstacles_xml) if obstacles_xml is not None else []
    start = quantize_for_xml(rotate_points(start, cfg.yaw_rad))
    goal = quantize_for_xml(rotate_points(goal, cfg.yaw_rad))
    obstacles = [quantize_obstacle(rotate_obstacle(ob, cfg.yaw_rad)) for ob in obstacles]
    user = [quantize_obstacle(rotate_obstacle(ob, cfg.yaw_rad)) for ob in user]
    check_obstacles_clear(user, start, goal, cfg.drone_radius_m, str(obstacles_xml))
    return build_world(start, goal, obstacles + user, dyn=dyn, drone_radius=cfg.drone_radius_m, floor=True,
                       name=f"circle_swap_n{cfg.n_agents}_seed{cfg.seed}", drone_visual=drone_visual)


def episode_length_s(radius_m: float, ev: EvalConfig = EvalConfig(), dyn: DynamicsConfig = DynamicsConfig()) -> float:
    """Episode length (s): ev.episode_s if set, else min(time_factor * 2R / v_min, max_episode_s).

    v_min is ev.speed_mps when the speed is fixed, else the lower end of dyn.max_speed_mps (ev.episode_speed
    'min') or its midpoint ('mean').
    """
    if ev.episode_s is not None:
        return float(ev.episode_s)
    lo, hi = dyn.max_speed_mps
    v_min = ev.speed_mps if ev.speed_mps is not None else (lo if ev.episode_speed == "min" else 0.5 * (lo + hi))
    return float(min(ev.time_factor * 2.0 * radius_m / v_min, ev.max_episode_s))


# ---------------------------------------------------------------------------------------------------------------
# Benchmark table (docs/STRESS-BENCHMARK.md).


def benchmark_table(ns: Sequence[int] = (64, 128, 256, 512), cfg: SceneConfig = SceneConfig(),
                    density: float = 1.0) -> str:
    """Markdown table of the circle-swap geometry for every N (ring radius, layers, spacing, obstacles, episode
    length with the default EvalConfig and v_min = lower end of DynamicsConfig.max_speed_mps)."""
    ev, v_min = EvalConfig(), DynamicsConfig().max_speed_mps[0]
    rows = ["| N | R (m) | layers | drones / layer | min arc spacing (m) | layer altitudes (m) | obstacle z (m) "
            f"| crossing disc (m²) | obstacles at ρ={density:g} | 2R / v_min (s) | episode (s) |",
            "| ---: | ---: | ---: | --- | ---: | --- | --- | ---: | ---: | ---: | ---: |"]
    for n in ns:
        radius = ring_radius(n, cfg)
        counts = layer_counts(n, cfg)
        z = layer_altitudes(len(counts), cfg)
        z_lo, z_hi = obstacle_altitude_range(n, cfg)
        rows.append(
            f"| {n} | {radius:.2f} | {len(counts)} | {', '.join(map(str, counts))} | "
            f"{2 * math.pi * radius / max(counts):.2f} | {', '.join(f'{v:g}' for v in z)} | {z_lo:g}–{z_hi:g} | "
            f"{math.pi * radius ** 2:.0f} | {obstacle_count(n, cfg, density)} | {2 * radius / v_min:.1f} | "
            f"{episode_length_s(radius, ev):.1f} |")
    return "\n".join(rows)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="circle-swap benchmark geometry")
    parser.add_argument("--table", action="store_true", help="print the geometry table of docs/STRESS-BENCHMARK.md")
    parser.add_argument("--n", type=int, nargs="+", default=[64, 128, 256, 512])
    parser.add_argument("--density", type=float, default=1.0)
    args = parser.parse_args(argv)
    if args.table:
        print(benchmark_table(args.n, density=args.density))
    else:
        parser.print_help()


if __name__ == "__main__":
    main()

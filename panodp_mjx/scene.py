"""Scene layouts: the circle-swap benchmark, randomised training worlds, user obstacle files (docs/STRESS-BENCHMARK.md).

Every world is built by `world.build_world`; this module only decides where drones, goals and obstacles go.

* Circle swap (`circle_swap`): N drones on a ring of radius R(N) = max(min_ring_radius_m, k sqrt(N)), split into
  altitude layers so neighbours on a layer are >= spacing_m apart along the arc; every goal is diametrically
  opposite on the same layer. Random spheres fill the crossing disc (radius R) at density rho_obs (spheres per
  density_area_m2), outside obstacle-free clear discs around every start and goal; a fraction is moving (mocap).
  The whole scene is then rotated by yaw_rad about z around the arena centre (the world origin).
* Training worlds (`train_template`, `sample_train_worlds`, `apply_train_world`): one fixed-structure MJX model
  with n drone slots and M sphere slots, and a pure JAX sampler of per-world layouts (groups of 4-8 drones
  swapping sides through a random obstacle field, one of 8 fixed swap patterns, random scene yaw).
* User obstacles (`load_obstacles_xml`): sphere / capsule / ellipsoid / box geoms of a user MJCF file, merged
  into a generated scene.
* `write_scene` exports a world as plain MJCF. Building the evaluation world of cfg.layout by name
  (`make_scene`, `SCENE_LAYOUTS`) is `layouts.py`'s job: it imports this module and `bamboo.py`.

Frames: world frame (z up, floor at z = 0), lengths in m, angles in rad, speeds in m/s.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
from typing import Sequence

import flax.struct
import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from panodp_mjx.config import DynamicsConfig, EvalConfig, SceneConfig
from panodp_mjx import mjcf_input
from panodp_mjx.errors import SceneError
from panodp_mjx.world import GEOM_TYPES, Obstacle, World, WorldInfo, build_world

# Arena centre (world frame, m): the ring, the crossing disc and the scene rotation are centred here.
ARENA_CENTER_W = (0.0, 0.0)
# Extra floor / arena extent beyond the ring radius (m), for rendering and plots.
ARENA_MARGIN_M = 5.0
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
# mujoco.MjSpec.to_xml writes numbers with this many significant digits.
XML_SIGNIFICANT_DIGITS = 6
XML_ZERO_BELOW = 1e-9  # ... and writes some values below ~1e-12 as 0: round such round-off to 0
STATIC_RGBA = (0.55, 0.55, 0.6, 1.0)
DYNAMIC_RGBA = (0.9, 0.5, 0.2, 1.0)

# Training worlds.
TRAIN_N_DRONES = 8
TRAIN_MAX_OBSTACLES = 64
TRAIN_CANDIDATES_PER_SLOT = 4  # obstacle candidates drawn per slot before clear-disc rejection
N_SWAP_PATTERNS = 8
SWAP_PATTERNS = ("parallel", "mirror", "swap", "swap-mirror", "interleave", "cross", "circle", "shuffle")
PARK_DRONE_Z_M = -50.0  # inactive drone slots, below the floor: never sensed by active drones
PARK_DRONE_SPACING_M = 5.0  # parked drones are this far apart along x (no spurious drone-drone contacts)
PARK_OBSTACLE_Z_M = -100.0  # unused obstacle slots
PARK_OBSTACLE_SPACING_M = 5.0

ALLOWED_USER_GEOMS = tuple(sorted(GEOM_TYPES))


# ---------------------------------------------------------------------------------------------------------------
# Circle-swap geometry (pure NumPy / Python).


def ring_radius(n_agents: int, cfg: SceneConfig = SceneConfig()) -> float:
    """Ring radius R(N) = max(min_ring_radius_m, ring_radius_per_sqrt_agent_m * sqrt(N)) in m."""
    return float(max(cfg.min_ring_radius_m, cfg.ring_radius_per_sqrt_agent_m * math.sqrt(n_agents)))


def arena_radius(n_agents: int, cfg: SceneConfig = SceneConfig()) -> float:
    """Horizontal radius of the arena (ring radius + ARENA_MARGIN_M), m."""
    return ring_radius(n_agents, cfg) + ARENA_MARGIN_M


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


def quantize_for_xml(x) -> np.ndarray:
    """Rounds to XML_SIGNIFICANT_DIGITS significant digits, the precision of MuJoCo's XML writer, so a scene
    written by `write_scene` loads back bit-identical to the generated one (changes are < 1e-5 relative)."""
    x = np.asarray(x, np.float64)
    out = np.array([float(f"{v:.{XML_SIGNIFICANT_DIGITS}g}") for v in x.ravel()]).reshape(x.shape)
    return np.where(np.abs(out) < XML_ZERO_BELOW, 0.0, out)


def quantize_obstacle(ob: Obstacle) -> Obstacle:
    """The obstacle with position, size, orientation and motion rounded by `quantize_for_xml`."""
    return dataclasses.replace(
        ob, pos=tuple(quantize_for_xml(ob.pos).tolist()), size=tuple(quantize_for_xml(ob.size).tolist()),
        quat=tuple(quantize_for_xml(ob.quat).tolist()),
        motion=None if ob.motion is None else tuple(quantize_for_xml(ob.motion).tolist()))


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
      obstacles_xml: optional user MJCF whose obstacle geoms (`load_obstacles_xml`) are added, given in the
        arena frame: they are rotated with the scene by yaw_rad.
      drone_visual: add primitive quadrotor visuals (rendering only).

    Returns:
      The compiled world; drone i is `drone_i`, goal_w[i] is its antipode on the same layer. Coordinates are
      rounded by `quantize_for_xml` (< 1e-5 relative) so `write_scene` round-trips exactly.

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
# User obstacle files.


def _geom_type_name(t: int) -> str:
    return mujoco.mjtGeom(int(t)).name.removeprefix("mjGEOM_").lower()


def load_obstacles_xml(path: str | os.PathLike) -> list[Obstacle]:
    """Reads the obstacle geoms of a user MJCF file, at their global poses after compilation.

    Accepted: sphere, capsule, ellipsoid and box geoms on the worldbody, on static bodies (no joints) and on mocap
    bodies (these become mocap Obstacles without motion). Planes are skipped (the world has its own floor); lights,
    cameras, sites, actuators etc. are ignored. Obstacle names are `user_<geom name>` or `user_geom<index>`.

    Raises:
      SceneError: unreadable file, not MJCF (URDF, HTML, empty), an include / file= path outside the file's
        folder (mjcf_input.check_file; allowed for a mjcf_input.AllowOutside path), invalid MJCF, a joint anywhere (names the body and joint), or a geom of another
        type (names the geom and lists the allowed types).
    """
    mjcf_input.check_file(path, "obstacle")
    path = os.fspath(path)
    try:
        model = mujoco.MjModel.from_xml_path(path)
    except ValueError as e:
        raise SceneError(f"{path}: invalid MJCF ({str(e).strip()})") from None
    if model.njnt:
        j = 0
        body = model.body(int(model.jnt_bodyid[j])).name or f"#{model.jnt_bodyid[j]}"
        joint = model.joint(j).name or f"#{j}"
        jtype = mujoco.mjtJoint(int(model.jnt_type[j])).name.removeprefix("mjJNT_").lower()
        raise SceneError(
            f"{path}: <body name='{body}'> has <joint name='{joint}'> (type {jtype}); obstacle bodies must be "
            f"static (no joints) or mocap=\"true\" ({model.njnt} joint(s) in the file)")
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    obstacles = []
    for g in range(model.ngeom):
        tname = _geom_type_name(model.geom_type[g])
        gname = model.geom(g).name
        if tname == "plane":
            continue
        if tname not in GEOM_TYPES:
            raise SceneError(
                f"{path}: <geom name='{gname}'> (geom index {g}) has type='{tname}'; allowed types: "
                f"{', '.join(ALLOWED_USER_GEOMS)} (planes are ignored)")
        root = int(model.body_weldid[model.geom_bodyid[g]])
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, data.geom_xmat[g])
        for what, value in (("position", data.geom_xpos[g]), ("size", model.geom_size[g]), ("orientation", quat)):
            if not np.all(np.isfinite(value)):
                raise SceneError(f"{path}: <geom name='{gname}'> (geom index {g}): {what} {np.round(value, 6).tolist()} "
                                 "is not finite (NaN or inf in its own or a parent body's pos / size / quat / euler)")
        n_size = {"sphere": 1, "capsule": 2}.get(tname, 3)
        obstacles.append(Obstacle(
            type=tname, pos=tuple(data.geom_xpos[g].tolist()), size=tuple(model.geom_size[g, :n_size].tolist()),
            quat=tuple(quat.tolist()), mocap=root != 0 and model.body_mocapid[root] >= 0,
            name=f"user_{gname}" if gname else f"user_geom{g}", rgba=tuple(model.geom_rgba[g].tolist())))
    return obstacles


def write_scene(world: World, path: str | os.PathLike) -> str:
    """Writes the world as a self-contained MJCF (drones drone_0..drone_{N-1}, goals in numeric `goals`).

    Loading it back with mujoco.MjModel.from_xml_path and world.info_from_model gives the same starts, goals and
    obstacle geom ids. Obstacle motion patterns are not stored in the file (see WorldInfo.mocap_motion).
    """
    path = os.fspath(path)
    try:
        with open(path, "w") as f:
            f.write(world.to_xml())
    except OSError as e:
        raise SceneError(f"{path}: cannot write scene ({e.strerror})") from None
    return path


# ---------------------------------------------------------------------------------------------------------------
# Training worlds (pure JAX sampler over one fixed-structure template).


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
    side = jnp.mod(slot, 4)
    per_side = jnp.ceil((g - side) / 4)
    lat = _lateral(jnp.floor(slot / 4), per_side, gap)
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

    `jax.vmap(apply_train_world, in_axes=(None, None, 0))` gives a fully batched model; `batch_train_worlds`
    batches only the changed fields.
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


BATCHED_MODEL_FIELDS = ("body_pos", "geom_pos", "geom_size", "geom_rbound", "geom_aabb")


def batch_train_worlds(mx, info: WorldInfo, tws: TrainWorlds):
    """Batched model of W layouts and its vmap in_axes (0 on BATCHED_MODEL_FIELDS, None elsewhere).

    Use as `jax.vmap(mjx.step, in_axes=(in_axes, 0))(mx_batched, data_batched)`.
    """
    full = jax.vmap(apply_train_world, in_axes=(None, None, 0))(mx, info, tws)
    batched = mx.replace(**{f: getattr(full, f) for f in BATCHED_MODEL_FIELDS})
    in_axes = jax.tree_util.tree_map(lambda _: None, mx)
    in_axes = in_axes.replace(**{f: 0 for f in BATCHED_MODEL_FIELDS})
    return batched, in_axes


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

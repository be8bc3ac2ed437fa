"""Bamboo-forest OOD layout: dense thin leaning stalks (capsules) with optional box leaves, and its wind field.

The paper's qualitative out-of-distribution test (Fig. demo_bamboo): a policy trained among spheres crosses a forest
of thin structures under stochastic wind. Registered as layout 'bamboo' in `layouts.SCENE_LAYOUTS`, so
`panodp eval --layout bamboo` and `panodp render --layout bamboo` build it with `layouts.make_scene`.

Layout (world frame, z up, m; config `SceneConfig` + `SceneConfig.bamboo` = `BambooConfig`), before the scene
rotation by SceneConfig.yaw_rad about the arena centre:

* pattern 'swap': the forest is the rectangle |x| <= forest_length_m / 2, |y| <= W / 2 with
  W = max(forest_width_m, start-line width + 2 entry_gap_m). Group A (ceil(N/2) drones) starts on the line
  x = -X, group B on x = +X, X = forest_length_m / 2 + entry_gap_m; drones on a line are spacing_m apart in y
  (group B offset by spacing_m / 2), lines longer than max_line_width_m are split into altitude layers
  layer_height_m + l layer_gap_m. Every drone flies straight across to the same (y, z) on the other side.
* pattern 'circle': the circle-swap ring of `scene.ring_layout` (radius R(N)) around a forest disc of radius
  R - entry_gap_m; goals antipodal.
* stalks: round(stalks_per_m2 * SceneConfig.density * forest area) bases uniform in the forest; each stalk has a
  diameter U(stalk_diameter_m), height U(stalk_height_m), leans by U(0, lean_max_deg) toward a uniform direction,
  and is a chain of collinear capsules ~segment_length_m long (geom group 0, sensed). Stalks whose axis comes
  horizontally closer than clear_radius_m (+ its radius) to a start or goal are redrawn.
* leaves: leaves_per_stalk thin boxes (half extents leaf_half_size_m) per stalk, attached between
  leaf_min_height_frac of the height and the top, pointing outward in a random direction and drooping 10-40 deg.
* seeding: the stalks use one stream of SeedSequence(SceneConfig.seed), the leaves another, so changing the leaf
  settings never moves a stalk.

Wind (`make_gust`): a `wind.WindField` (config `BambooConfig.wind`) whose gusts are drawn in the forest box; pass
it to `Env.create(gust=...)`. It is used in this layout only.
"""

from __future__ import annotations

import math
import os

import jax.numpy as jnp
import numpy as np

from panodp_mjx.sim import mjcf_io, scene as scene_lib
from panodp_mjx.sim import wind as wind_lib
from panodp_mjx.config import DynamicsConfig, SceneConfig
from panodp_mjx.errors import SceneError
from panodp_mjx.sim.world import Obstacle, World, build_world

STALK_RGBA_LO = np.array([0.35, 0.50, 0.18, 1.0])  # stalk colours are drawn between these two (rendering only)
STALK_RGBA_HI = np.array([0.62, 0.68, 0.30, 1.0])
LEAF_RGBA = (0.24, 0.52, 0.16, 1.0)
LEAF_DROOP_DEG = (10.0, 40.0)
GUST_ALTITUDE_MARGIN_M = 1.0  # gust centres span the flight altitudes widened by this much


def _sides(n: int, cfg: SceneConfig) -> tuple[np.ndarray, np.ndarray]:
    """Lateral offsets y (n,) and altitudes z (n,) of n drones on one start line (layers of <= capacity)."""
    b = cfg.bamboo
    capacity = max(1, int(math.floor(b.max_line_width_m / cfg.spacing_m + 1e-9)) + 1)
    n_layers = max(1, -(-n // capacity))
    base, extra = divmod(n, n_layers)
    ys, zs = [], []
    for layer in range(n_layers):
        n_l = base + (1 if layer < extra else 0)
        ys.append((np.arange(n_l) - 0.5 * (n_l - 1)) * cfg.spacing_m)
        zs.append(np.full(n_l, cfg.layer_height_m + layer * cfg.layer_gap_m))
    return np.concatenate(ys), np.concatenate(zs)


def forest_width(cfg: SceneConfig) -> float:
    """Forest extent across the crossing direction for pattern 'swap' (m)."""
    y_a, _ = _sides(-(-cfg.n_agents // 2), cfg)
    line = float(np.ptp(y_a)) + 0.5 * cfg.spacing_m if len(y_a) else 0.0
    return max(cfg.bamboo.forest_width_m, line + 2.0 * cfg.bamboo.entry_gap_m)


def drone_layout(cfg: SceneConfig) -> tuple[np.ndarray, np.ndarray]:
    """Unrotated starts and goals (N, 3) of the drones (module docstring), world frame (m)."""
    b = cfg.bamboo
    if b.pattern == "circle":
        start, goal, _ = scene_lib.ring_layout(cfg)
        return start, goal
    n_a = -(-cfg.n_agents // 2)
    x = 0.5 * b.forest_length_m + b.entry_gap_m
    y_a, z_a = _sides(n_a, cfg)
    y_b, z_b = _sides(cfg.n_agents - n_a, cfg)
    y_b = y_b + 0.5 * cfg.spacing_m
    start = np.concatenate([np.stack([np.full(n_a, -x), y_a, z_a], -1),
                            np.stack([np.full(len(y_b), x), y_b, z_b], -1)])
    goal = start.copy()
    goal[:, 0] *= -1.0
    return start + np.array([*scene_lib.ARENA_CENTER_W, 0.0]), goal + np.array([*scene_lib.ARENA_CENTER_W, 0.0])


def forest_area_m2(cfg: SceneConfig) -> float:
    """Area of the forest floor (m^2)."""
    b = cfg.bamboo
    if b.pattern == "circle":
        return math.pi * forest_radius(cfg) ** 2
    return b.forest_length_m * forest_width(cfg)


def forest_radius(cfg: SceneConfig) -> float:
    """Forest disc radius of pattern 'circle' (m)."""
    return max(0.5, scene_lib.ring_radius(cfg.n_agents, cfg) - cfg.bamboo.entry_gap_m)


def forest_box(cfg: SceneConfig) -> tuple[np.ndarray, np.ndarray]:
    """Unrotated (lo, hi) corners (3,) of the forest box at flight altitudes (gust centres are drawn here), m."""
    b = cfg.bamboo
    if b.pattern == "circle":
        half = np.array([forest_radius(cfg)] * 2)
    else:
        half = np.array([0.5 * b.forest_length_m, 0.5 * forest_width(cfg)])
    start, _ = drone_layout(cfg)
    z_lo = max(0.0, float(start[:, 2].min()) - GUST_ALTITUDE_MARGIN_M)
    z_hi = float(start[:, 2].max()) + GUST_ALTITUDE_MARGIN_M
    c = np.array(scene_lib.ARENA_CENTER_W)
    return np.array([*(c - half), z_lo]), np.array([*(c + half), z_hi])


def stalk_count(cfg: SceneConfig) -> int:
    """Number of stalks: round(stalks_per_m2 * density * forest area)."""
    return int(round(cfg.bamboo.stalks_per_m2 * cfg.density * forest_area_m2(cfg)))


def _segment_xy_distance(anchors_xy: np.ndarray, base_xy: np.ndarray, top_xy: np.ndarray) -> np.ndarray:
    """(S,) horizontal distance of every stalk segment base->top (S, 2) to its nearest anchor (P, 2)."""
    seg = top_xy - base_xy  # (S, 2)
    rel = anchors_xy[None] - base_xy[:, None]  # (S, P, 2)
    len2 = np.maximum(np.sum(seg ** 2, -1), 1e-12)[:, None]
    u = np.clip(np.sum(rel * seg[:, None], -1) / len2, 0.0, 1.0)
    closest = base_xy[:, None] + u[..., None] * seg[:, None]
    return np.min(np.linalg.norm(anchors_xy[None] - closest, axis=-1), axis=1)


def _sample_bases(rng: np.random.Generator, m: int, cfg: SceneConfig) -> np.ndarray:
    """m uniform stalk bases (m, 2) in the unrotated forest footprint."""
    b = cfg.bamboo
    c = np.array(scene_lib.ARENA_CENTER_W)
    if b.pattern == "circle":
        rho = forest_radius(cfg) * np.sqrt(rng.uniform(size=m))
        th = rng.uniform(0.0, 2.0 * np.pi, size=m)
        return c + np.stack([rho * np.cos(th), rho * np.sin(th)], -1)
    half = np.array([0.5 * b.forest_length_m, 0.5 * forest_width(cfg)])
    return c + rng.uniform(-half, half, size=(m, 2))


def sample_stalks(rng: np.random.Generator, n: int, cfg: SceneConfig, anchors_w: np.ndarray) -> dict:
    """Rejection-samples n stalks clear of the anchors (starts and goals).

    Returns:
      dict of arrays: base (n, 3) at z = 0, axis (n, 3) unit, height (n,), radius (n,), lean (n,) rad and
      lean_dir (n,) rad.

    Raises:
      SceneError: when scene.SAMPLING_MAX_ROUNDS batches could not place n stalks.
    """
    b = cfg.bamboo
    keys = ("base", "axis", "height", "radius", "lean", "lean_dir")
    out = {k: [] for k in keys}
    placed = 0
    anchors_xy = np.asarray(anchors_w)[:, :2]
    for _ in range(scene_lib.SAMPLING_MAX_ROUNDS):
        if placed >= n:
            break
        m = max(scene_lib.SAMPLING_BATCH_MIN, 2 * (n - placed))
        base_xy = _sample_bases(rng, m, cfg)
        height = rng.uniform(*b.stalk_height_m, size=m)
        radius = 0.5 * rng.uniform(*b.stalk_diameter_m, size=m)
        lean = np.radians(rng.uniform(0.0, b.lean_max_deg, size=m))
        lean_dir = rng.uniform(0.0, 2.0 * np.pi, size=m)
        axis = np.stack([np.sin(lean) * np.cos(lean_dir), np.sin(lean) * np.sin(lean_dir), np.cos(lean)], -1)
        top_xy = base_xy + height[:, None] * axis[:, :2]
        if len(anchors_xy):
            ok = _segment_xy_distance(anchors_xy, base_xy, top_xy) - radius >= b.clear_radius_m
        else:
            ok = np.ones(m, bool)
        take = np.flatnonzero(ok)[: n - placed]
        base = np.concatenate([base_xy, np.zeros((m, 1))], -1)
        for k, v in zip(keys, (base, axis, height, radius, lean, lean_dir)):
            out[k].append(v[take])
        placed += len(take)
    if placed < n:
        raise SceneError(
            f"SceneConfig.bamboo: could place only {placed} of {n} stalks clear of the starts and goals "
            f"(clear_radius_m = {b.clear_radius_m} m); lower density / stalks_per_m2 or clear_radius_m")
    return {k: np.concatenate(v) if v else np.zeros((0,)) for k, v in out.items()}


def _quat_z_to(axis: np.ndarray) -> np.ndarray:
    """(w, x, y, z) rotation taking +z to the unit vector `axis` (3,)."""
    lean = math.acos(float(np.clip(axis[2], -1.0, 1.0)))
    horiz = math.hypot(float(axis[0]), float(axis[1]))
    if horiz < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    u = np.array([-axis[1], axis[0], 0.0]) / horiz  # z x axis, normalised
    return np.array([math.cos(lean / 2), *(math.sin(lean / 2) * u)])


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def stalk_obstacles(stalks: dict, cfg: SceneConfig, rng_colour: np.random.Generator) -> list[Obstacle]:
    """Each stalk as a chain of collinear capsules (names stalk_<i>_<j>)."""
    b = cfg.bamboo
    obstacles = []
    for i in range(len(stalks["height"])):
        h, r, axis, base = stalks["height"][i], stalks["radius"][i], stalks["axis"][i], stalks["base"][i]
        n_seg = max(1, int(round(h / b.segment_length_m))) if b.segment_length_m > 0 else 1
        seg = h / n_seg
        quat = tuple(_quat_z_to(axis).tolist())
        rgba = tuple((STALK_RGBA_LO + rng_colour.uniform() * (STALK_RGBA_HI - STALK_RGBA_LO)).tolist())
        for j in range(n_seg):
            centre = base + (j + 0.5) * seg * axis
            obstacles.append(Obstacle(type="capsule", pos=tuple(centre.tolist()), size=(float(r), 0.5 * seg),
                                      quat=quat, name=f"stalk_{i}_{j}", rgba=rgba))
    return obstacles


def leaf_obstacles(rng: np.random.Generator, stalks: dict, cfg: SceneConfig, anchors_w: np.ndarray) -> list[Obstacle]:
    """leaves_per_stalk thin boxes per stalk (names leaf_<i>_<k>); leaves too close to an anchor are dropped."""
    b = cfg.bamboo
    n, k = len(stalks["height"]), b.leaves_per_stalk
    if n == 0 or k == 0:
        return []
    frac = rng.uniform(b.leaf_min_height_frac, 1.0, size=(n, k))
    heading = rng.uniform(0.0, 2.0 * np.pi, size=(n, k))
    droop = np.radians(rng.uniform(*LEAF_DROOP_DEG, size=(n, k)))
    half_len = b.leaf_half_size_m[0]
    anchors_xy = np.asarray(anchors_w)[:, :2]
    obstacles = []
    for i in range(n):
        for j in range(k):
            attach = stalks["base"][i] + frac[i, j] * stalks["height"][i] * stalks["axis"][i]
            out_h = np.array([math.cos(heading[i, j]), math.sin(heading[i, j]), 0.0])
            long_axis = math.cos(droop[i, j]) * out_h + np.array([0.0, 0.0, -math.sin(droop[i, j])])
            centre = attach + stalks["radius"][i] * out_h + half_len * long_axis
            if len(anchors_xy):
                gap = np.min(np.linalg.norm(anchors_xy - centre[:2], axis=-1)) - half_len
                if gap < b.clear_radius_m:
                    continue
            q_yaw = np.array([math.cos(heading[i, j] / 2), 0.0, 0.0, math.sin(heading[i, j] / 2)])
            q_pitch = np.array([math.cos(droop[i, j] / 2), 0.0, math.sin(droop[i, j] / 2), 0.0])
            obstacles.append(Obstacle(type="box", pos=tuple(centre.tolist()), size=tuple(b.leaf_half_size_m),
                                      quat=tuple(_quat_mul(q_yaw, q_pitch).tolist()), name=f"leaf_{i}_{j}",
                                      rgba=LEAF_RGBA))
    return obstacles


def forest_obstacles(cfg: SceneConfig, start_w: np.ndarray, goal_w: np.ndarray) -> list[Obstacle]:
    """The seeded, unrotated stalks and leaves of the forest."""
    stalk_seed, leaf_seed, colour_seed = np.random.SeedSequence(cfg.seed).spawn(3)
    anchors = np.concatenate([start_w, goal_w])
    stalks = sample_stalks(np.random.default_rng(stalk_seed), stalk_count(cfg), cfg, anchors)
    return (stalk_obstacles(stalks, cfg, np.random.default_rng(colour_seed))
            + leaf_obstacles(np.random.default_rng(leaf_seed), stalks, cfg, anchors))


def bamboo_forest(cfg: SceneConfig, dyn: DynamicsConfig = DynamicsConfig(),
                  obstacles_xml: str | os.PathLike | None = None, drone_visual: bool = False) -> World:
    """Builds the bamboo-forest world (module docstring). Same signature as `scene.circle_swap`.

    Args:
      cfg: scene config; n_agents, density, seed, yaw_rad, spacing_m, layer_height_m, layer_gap_m,
        drone_radius_m and cfg.bamboo are used.
      dyn: dynamics config. obstacles_xml: optional user obstacles (arena frame, rotated with the scene).
      drone_visual: add quadrotor visuals (rendering only).

    Raises:
      SceneError: drones too close, stalks that cannot be placed, bad or overlapping user obstacles.
    """
    if not isinstance(cfg, SceneConfig):
        raise SceneError(f"bamboo_forest: cfg must be a SceneConfig, got {type(cfg).__name__}")
    start, goal = drone_layout(cfg)
    scene_lib.check_start_spacing(start, cfg.drone_radius_m, "start")
    scene_lib.check_start_spacing(goal, cfg.drone_radius_m, "goal")
    obstacles = forest_obstacles(cfg, start, goal)
    user = mjcf_io.load_obstacles_xml(obstacles_xml) if obstacles_xml is not None else []
    start = mjcf_io.quantize_for_xml(scene_lib.rotate_points(start, cfg.yaw_rad))
    goal = mjcf_io.quantize_for_xml(scene_lib.rotate_points(goal, cfg.yaw_rad))
    obstacles = [mjcf_io.quantize_obstacle(scene_lib.rotate_obstacle(ob, cfg.yaw_rad)) for ob in obstacles]
    user = [mjcf_io.quantize_obstacle(scene_lib.rotate_obstacle(ob, cfg.yaw_rad)) for ob in user]
    scene_lib.check_obstacles_clear(user, start, goal, cfg.drone_radius_m, str(obstacles_xml))
    return build_world(start, goal, obstacles + user, dyn=dyn, drone_radius=cfg.drone_radius_m, floor=True,
                       name=f"bamboo_{cfg.bamboo.pattern}_n{cfg.n_agents}_seed{cfg.seed}", drone_visual=drone_visual)


def make_gust(cfg: SceneConfig, seed: int) -> wind_lib.WindField:
    """The bamboo forest's wind field for one episode: `wind.make_field(cfg.bamboo.wind, seed)` with gust centres
    in the forest box (rotated with the scene). Pass it to `Env.create(gust=...)`.

    Args:
      cfg: the scene config the world was built from (layout 'bamboo').
      seed: episode seed (each episode gets its own realisation).
    """
    lo, hi = forest_box(cfg)
    field = wind_lib.make_field(cfg.bamboo.wind, seed, lo, hi)
    if cfg.yaw_rad and field.gust_center.shape[0]:
        centre = scene_lib.rotate_points(np.asarray(field.gust_center, np.float64), cfg.yaw_rad)
        field = field.replace(gust_center=jnp.asarray(centre, jnp.float32))
    return field


__all__ = ["bamboo_forest", "make_gust", "drone_layout", "forest_box", "forest_obstacles", "stalk_count",
           "sample_stalks"]

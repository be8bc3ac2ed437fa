"""Depth-sensing throughput: culled `raycast.sense_depth` vs the dense ``vmap(mjx.ray)`` reference.

Layouts:
  train  W worlds × N drones (vmapped over a batched model with per-world obstacle poses and sizes),
         ~30-60 obstacles per world (spheres, vertical capsules, boxes).
  big    one world of N drones on rings with ~500 sphere obstacles (circle-swap scale).

The dense reference materialises rays × geoms, so it runs on a reduced scope (a few worlds / drones, same rays
per drone), stated in the table; its output doubles as the accuracy check of the culled caster on that scope.

  python bench/bench_sensing.py --layout train [--worlds 8 --res 32] [--json out.json]
  python bench/bench_sensing.py --layout big [--res 32]
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import math
import statistics
import time

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from panodp_mjx.sim import raycast
from panodp_mjx.sim.cameras import camera_dirs_b
from panodp_mjx.config import SensorConfig
from panodp_mjx.sim.world import Obstacle, build_world

ACCURACY_TOL_M = 0.01  # a pixel "differs" from the dense reference by more than this
TRAIN_HALF_EXTENT_M = 12.0  # training world: obstacles and drones in a 24 m × 24 m square
TRAIN_HEIGHT_M = (0.5, 5.0)
TRAIN_TYPE_CYCLE = ("sphere", "sphere", "sphere", "capsule", "box")  # obstacle type mix of a training world
BIG_RING_SPACING_M = 2.0  # arc spacing of drones on one ring
BIG_LAYERS = 4
BIG_LAYER_Z_M = (2.0, 3.5, 5.0, 6.5)
MAX_TILT_RAD = 0.3  # drone attitude: random yaw, tilt up to this


# ----------------------------------------------------------------------------------------------------------------
# Scenes.


def random_attitudes(rng, n: int) -> np.ndarray:
    """(n, 3, 3) body-to-world rotations: uniform yaw, tilt about a random horizontal axis up to MAX_TILT_RAD."""
    out = np.zeros((n, 9))
    for i in range(n):
        psi = rng.uniform(-math.pi, math.pi)
        yaw = np.array([math.cos(psi / 2), 0.0, 0.0, math.sin(psi / 2)])
        axis = np.array([*rng.normal(size=2), 0.0])
        axis /= np.linalg.norm(axis)
        tilt = rng.uniform(0, MAX_TILT_RAD)
        q_tilt = np.array([math.cos(tilt / 2), *(math.sin(tilt / 2) * axis)])
        q = np.zeros(4)
        mujoco.mju_mulQuat(q, q_tilt, yaw)
        mujoco.mju_quat2Mat(out[i], q)
    return out.reshape(n, 3, 3).astype(np.float32)


def _train_obstacle(rng, kind: str, pos) -> Obstacle:
    if kind == "sphere":
        return Obstacle("sphere", pos, (rng.uniform(0.4, 1.2),))
    if kind == "capsule":  # vertical pillar
        return Obstacle("capsule", (pos[0], pos[1], 2.5), (rng.uniform(0.2, 0.6), 2.5))
    return Obstacle("box", pos, tuple(rng.uniform(0.3, 1.0, 3)), quat=(math.cos(0.3), 0, 0, math.sin(0.3)))


def _random_xyz(rng, n: int) -> np.ndarray:
    lo = [-TRAIN_HALF_EXTENT_M, -TRAIN_HALF_EXTENT_M, TRAIN_HEIGHT_M[0]]
    hi = [TRAIN_HALF_EXTENT_M, TRAIN_HALF_EXTENT_M, TRAIN_HEIGHT_M[1]]
    return rng.uniform(lo, hi, (n, 3))


def train_scene(rng, n_worlds: int, n_drones: int, n_obstacles: int, type_cycle=TRAIN_TYPE_CYCLE):
    """W training worlds sharing one model structure: per-world obstacle poses / sizes and drone positions.

    Obstacle j has type ``type_cycle[j % len(type_cycle)]`` ("sphere", "capsule" or "box").
    Returns (model, info, mx_batched, in_axes, d_batched, origin (W,N,3), R_wb (W,N,3,3)).
    """
    start = _random_xyz(rng, n_drones)
    kinds = [type_cycle[j % len(type_cycle)] for j in range(n_obstacles)]
    obstacles = [_train_obstacle(rng, k, tuple(p)) for k, p in zip(kinds, _random_xyz(rng, n_obstacles))]
    world = build_world(start, start, obstacles)
    m, info = world.model, world.info
    geom_pos = np.repeat(m.geom_pos[None], n_worlds, 0)
    geom_size = np.repeat(m.geom_size[None], n_worlds, 0)
    for w in range(n_worlds):
        new = [_train_obstacle(rng, k, tuple(p)) for k, p in zip(kinds, _random_xyz(rng, n_obstacles))]
        for g, ob in zip(info.obstacle_geom, new):
            geom_pos[w, g] = ob.pos
            geom_size[w, g, :len(ob.size)] = ob.size
    mx = mjx.put_model(m)
    mx_b = mx.replace(geom_pos=jnp.asarray(geom_pos, jnp.float32), geom_size=jnp.asarray(geom_size, jnp.float32))
    in_axes = jax.tree.map(lambda _: None, mx).replace(geom_pos=0, geom_size=0)
    qpos = np.zeros((n_worlds, m.nq), np.float32)
    qpos[:, info.qpos_adr.ravel()] = (_random_xyz(rng, n_worlds * n_drones).reshape(n_worlds, -1)
                                      - np.tile(start.ravel(), (n_worlds, 1)))
    d0 = mjx.make_data(mx)

    def kin(mx_w, q):
        return mjx.kinematics(mx_w, d0.replace(qpos=q))

    d_b = jax.jit(jax.vmap(kin, in_axes=(in_axes, 0)))(mx_b, jnp.asarray(qpos))
    origin = d_b.geom_xpos[:, info.drone_geom]
    R_wb = random_attitudes(rng, n_worlds * n_drones).reshape(n_worlds, n_drones, 3, 3)
    return m, info, mx_b, in_axes, d_b, origin, jnp.asarray(R_wb)


def big_scene(rng, n_drones: int, n_obstacles: int):
    """One world: drones on BIG_LAYERS rings (arc spacing BIG_RING_SPACING_M), spheres inside the rings.

    Returns (model, info, mx, d, origin (N,3), R_wb (N,3,3)).
    """
    per_layer = -(-n_drones // BIG_LAYERS)
    radius = per_layer * BIG_RING_SPACING_M / (2 * math.pi)
    layer = np.arange(n_drones) // per_layer
    ang = 2 * math.pi * (np.arange(n_drones) % per_layer) / per_layer + 0.5 * layer * (2 * math.pi / per_layer)
    z = np.asarray(BIG_LAYER_Z_M)[layer % len(BIG_LAYER_Z_M)]
    start = np.stack([radius * np.cos(ang), radius * np.sin(ang), z], axis=1)
    rho = (radius - 2.0) * np.sqrt(rng.uniform(0, 1, n_obstacles))
    phi = rng.uniform(0, 2 * math.pi, n_obstacles)
    obs = [Obstacle("sphere", (r * math.cos(p), r * math.sin(p), rng.uniform(0.5, 7.0)), (rng.uniform(0.4, 1.2),))
           for r, p in zip(rho, phi)]
    world = build_world(start, -start, obs)
    mx = mjx.put_model(world.model)
    data = mujoco.MjData(world.model)
    mujoco.mj_kinematics(world.model, data)  # in C: tracing mjx.kinematics grows ~quadratically with the bodies
    d = mjx.put_data(world.model, data)
    return world.model, world.info, mx, d, d.geom_xpos[world.info.drone_geom], jnp.asarray(
        random_attitudes(rng, n_drones))


# ----------------------------------------------------------------------------------------------------------------
# Timing.


@dataclasses.dataclass
class Timing:
    compile_s: float
    median_s: float
    out: jax.Array


def timed(fn, *args, repeats: int) -> Timing:
    """Compile + warm-up, then the median wall time of `repeats` calls (block_until_ready each)."""
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(fn(*args))
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t)
    return Timing(compile_s, statistics.median(times), out)


def row(method: str, config: str, scope: str, n_obs: int, sensor: SensorConfig, t: Timing) -> dict:
    rays = n_obs * sensor.n_cams * sensor.width * sensor.height
    print(f"  measured {method} [{config}] on {scope}: {1e3 * t.median_s:.2f} ms (compile {t.compile_s:.1f} s)",
          flush=True)
    return dict(method=method, config=config, scope=scope, observations=n_obs, rays=rays, compile_s=t.compile_s,
                ms=1e3 * t.median_s, rays_per_s=rays / t.median_s, images_per_s=n_obs * sensor.n_cams / t.median_s,
                obs_per_s=n_obs / t.median_s)


def accuracy(culled: np.ndarray, dense: np.ndarray) -> dict:
    err = np.abs(np.asarray(culled, np.float64) - np.asarray(dense, np.float64))
    return dict(max_abs_m=float(err.max()), frac_pixels_off=float((err > ACCURACY_TOL_M).mean()))


# ----------------------------------------------------------------------------------------------------------------
# Layout runs.


def dirs_world(R_wb, sensor: SensorConfig):
    """(..., C*H0*W0, 3) world ray directions of every pixel, flattened like sense_depth's image."""
    dirs_b = jnp.asarray(camera_dirs_b(sensor)).reshape(-1, 3)
    return jnp.einsum("...ij,rj->...ri", R_wb, dirs_b, precision=jax.lax.Precision.HIGHEST)


def culled_config(sensor: SensorConfig) -> str:
    th, tw = sensor.cull_tile_hw
    return f"K={sensor.max_candidates} tile={th}x{tw} block={sensor.candidate_block} chunk={sensor.drone_chunk}"


def run_train(args, sensors: list, rng) -> dict:
    """Culled caster for every sensor variant on W vmapped worlds; dense reference on the first worlds."""
    m, info, mx_b, in_axes, d_b, origin, R_wb = train_scene(rng, args.worlds, args.drones, args.obstacles)
    geoms = raycast.SensedGeoms.from_model(m, info, sensors[0])
    scope = f"{args.worlds} worlds x {args.drones} drones"
    rows, culled_out = [], []
    for sensor in sensors:
        def one_world(mx_w, d_w, o, R, sensor=sensor):
            return raycast.sense_depth(geoms, mx_w, d_w, o, R, sensor)

        t = timed(jax.jit(jax.vmap(one_world, in_axes=(in_axes, 0, 0, 0))), mx_b, d_b, origin, R_wb,
                  repeats=args.repeats)
        rows.append(row("culled", culled_config(sensor), scope, args.worlds * args.drones, sensor, t))
        culled_out.append(t.out)
    if args.dense_worlds > 0:
        wd = min(args.dense_worlds, args.worlds)
        sensor = sensors[0]
        mx_d = jax.tree.map(lambda a, ax: a if ax is None else a[:wd], mx_b, in_axes)

        def dense_world(mx_w, d_w, o, R):
            return raycast.cast_dense_mjx(mx_w, d_w, o, dirs_world(R, sensor), sensor.d_max_m, geoms.geomgroup,
                                          geoms.geom_owner)

        t = timed(jax.jit(jax.vmap(dense_world, in_axes=(in_axes, 0, 0, 0))), mx_d,
                  jax.tree.map(lambda a: a[:wd], d_b), origin[:wd], R_wb[:wd], repeats=args.repeats)
        rows.append(row("dense vmap(mjx.ray)", "all geoms", f"{wd} worlds x {args.drones} drones",
                        wd * args.drones, sensor, t))
        dense = np.asarray(t.out)
        for r, out in zip(rows, culled_out):
            r["accuracy_vs_dense"] = accuracy(np.asarray(out[:wd]).reshape(dense.shape), dense)
    return dict(rows=rows, geoms_per_world=geoms.n_sensed, groups=group_sizes(geoms))


def run_big(args, sensors: list, rng) -> dict:
    """Culled caster for every sensor variant on one big world; dense reference on a few of its drones."""
    m, info, mx, d, origin, R_wb = big_scene(rng, args.drones, args.obstacles)
    geoms = raycast.SensedGeoms.from_model(m, info, sensors[0])
    scope = f"1 world x {args.drones} drones"
    rows, culled_out = [], []
    for sensor in sensors:
        fn = jax.jit(lambda mx, d, o, R, sensor=sensor: raycast.sense_depth(geoms, mx, d, o, R, sensor))
        t = timed(fn, mx, d, origin, R_wb, repeats=args.repeats)
        r = row("culled", culled_config(sensor), scope, args.drones, sensor, t)
        r["sensing_steps_per_s"] = 1e3 / r["ms"]
        rows.append(r)
        culled_out.append(t.out)
    if args.dense_drones > 0:
        sensor = sensors[0]
        nd = min(args.dense_drones, args.drones)
        pick = np.arange(0, args.drones, max(1, args.drones // nd))[:nd]
        fn = jax.jit(lambda mx, d, o, R: raycast.cast_dense_mjx(
            mx, d, o, dirs_world(R, sensor), sensor.d_max_m, geoms.geomgroup, geoms.geom_owner, self_index=pick))
        t = timed(fn, mx, d, origin[pick], R_wb[pick], repeats=args.repeats)
        rows.append(row("dense vmap(mjx.ray)", "all geoms", f"1 world, {nd} of {args.drones} drones", nd, sensor,
                        t))
        dense = np.asarray(t.out)
        for r, out in zip(rows, culled_out):
            r["accuracy_vs_dense"] = accuracy(np.asarray(out)[pick].reshape(dense.shape), dense)
    return dict(rows=rows, geoms_per_world=geoms.n_sensed, groups=group_sizes(geoms))


def group_sizes(geoms) -> dict:
    return {mujoco.mjtGeom(g.geom_type).name.removeprefix("mjGEOM_").lower(): g.size for g in geoms.groups}


# ----------------------------------------------------------------------------------------------------------------
# CLI.

LAYOUT_DEFAULTS = {  # worlds, drones, obstacles, dense scope
    "train": dict(worlds=128, drones=8, obstacles=45, dense_worlds=2, dense_drones=0),
    "big": dict(worlds=1, drones=512, obstacles=500, dense_worlds=0, dense_drones=4),
}


def int_list(text: str) -> list:
    return [int(x) for x in text.split(",") if x]


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--layout", choices=sorted(LAYOUT_DEFAULTS), default="train")
    p.add_argument("--worlds", type=int, help="train: worlds (vmapped)")
    p.add_argument("--drones", type=int, help="drones per world")
    p.add_argument("--obstacles", type=int, help="obstacles per world")
    p.add_argument("--res", type=int, default=64, help="camera width = height (pixels)")
    p.add_argument("--cams", type=int, default=4, help="cameras per drone (evenly spaced yaws)")
    defaults = SensorConfig()
    p.add_argument("--k", type=int_list, default=[defaults.max_candidates],
                   help="max_candidates per type and tile; a comma list sweeps")
    p.add_argument("--tile", type=int_list, default=[defaults.cull_tile_px], help="cull_tile_px (0 = camera); list")
    p.add_argument("--cand-block", type=int_list, default=[defaults.candidate_block], help="candidate_block; list")
    p.add_argument("--chunk", type=int_list, default=[defaults.drone_chunk], help="drone_chunk (0 = all); list")
    p.add_argument("--dense-worlds", type=int, help="train: worlds for the dense reference (0 = skip)")
    p.add_argument("--dense-drones", type=int, help="big: drones for the dense reference (0 = skip)")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", help="write the results to this file")
    args = p.parse_args(argv)
    for k, v in LAYOUT_DEFAULTS[args.layout].items():
        if getattr(args, k) is None:
            setattr(args, k, v)
    return args


def print_table(res: dict) -> None:
    print(f"device: {res['device']}   date: {res['date']}   jax {res['jax']}")
    print(f"layout: {res['layout']}   cameras: {res['cameras']}   sensed geoms/world: {res['geoms_per_world']} "
          f"{res['groups']}")
    hdr = (f"{'method':<20}{'config':<38}{'scope':<28}{'compile s':>10}{'ms/call':>10}{'Mrays/s':>9}"
           f"{'images/s':>10}{'obs/s':>9}{'max|d| m':>10}{'px>1cm %':>9}")
    print(hdr)
    print("-" * len(hdr))
    for r in res["rows"]:
        a = r.get("accuracy_vs_dense")
        acc = f"{a['max_abs_m']:>10.2e}{100 * a['frac_pixels_off']:>9.3f}" if a else f"{'':>19}"
        print(f"{r['method']:<20}{r['config']:<38}{r['scope']:<28}{r['compile_s']:>10.1f}{r['ms']:>10.2f}"
              f"{r['rays_per_s'] / 1e6:>9.1f}{r['images_per_s']:>10.0f}{r['obs_per_s']:>9.0f}{acc}")
    print("images = camera images; obs = one drone's full camera set; accuracy columns: culled vs the dense "
          f"reference on the dense scope (px>1cm: pixels off by more than {ACCURACY_TOL_M} m)")
    if res["layout"] == "big":
        for r in res["rows"]:
            if r["method"] == "culled":
                print(f"sensing-only control steps/s, {r['config']}: {r['sensing_steps_per_s']:.1f}")


def sensor_variants(args) -> list:
    yaws = tuple(360.0 * k / args.cams for k in range(args.cams))
    return [SensorConfig(cam_yaws_deg=yaws, width=args.res, height=args.res, max_candidates=k, cull_tile_px=t,
                         candidate_block=b, drone_chunk=c)
            for k in args.k for t in args.tile for b in args.cand_block for c in args.chunk]


def main(argv=None) -> dict:
    args = parse_args(argv)
    jax.config.update("jax_default_matmul_precision", "highest")  # mjx.ray's matmuls: no TF32 in the reference
    sensors = sensor_variants(args)
    rng = np.random.default_rng(args.seed)
    res = (run_train if args.layout == "train" else run_big)(args, sensors, rng)
    dev = jax.devices()[0]
    res.update(device=f"{dev.platform}: {dev.device_kind}", date=datetime.datetime.now().isoformat(timespec="seconds"),
               jax=jax.__version__, layout=args.layout, args=vars(args),
               cameras=f"{args.cams} x {args.res}x{args.res}")
    print_table(res)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=2)
    return res


if __name__ == "__main__":
    main()

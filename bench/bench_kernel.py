"""The fused depth kernel (`panodp_mjx.sim.depth_kernel`) against mujoco.mj_ray and against the JAX caster.

    python bench/bench_kernel.py parity [--scenes 16 --drones 8 --obstacles 40 --res 64] [--json out.json]
    python bench/bench_kernel.py speed  [--worlds 128 --drones 8 --res 64 --tiles 16x16,8x16 --warps 2,4]
    python bench/bench_kernel.py big    [--drones 4096 --obstacles 4000 --res 64]

parity: random scenes with every sensed geom type (floor plane, spheres, capsules, ellipsoids, boxes at random
orientations, a moved mocap body, peer drones), each drone's four cameras at a random attitude; every pixel of the
kernel and of the JAX caster (exact K) against MuJoCo's C ``mj_ray`` in float64: the share of pixels within
TOL_M, the largest error, and the hit/miss flips (one says hit within d_max, the other miss) with their rate.
speed: sensing time and rays/s on the training layout (W worlds x N drones, 27 sphere + 9 capsule + 9 box
obstacles and the N drone spheres per world), the JAX caster at K = 16 / 64 and the kernel per tile and warp count,
all in one process (same card). big: one world of N drones on rings with spheres inside, the kernel alone.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
from bench_sensing import TRAIN_TYPE_CYCLE, big_scene, timed, train_scene  # noqa: E402  same folder
from test_raycast import make_scene, mj_ray_depth, random_rotation  # noqa: E402  the tests' scenes, mj_ray

from panodp_mjx import jsonio  # noqa: E402
from panodp_mjx.sim import depth_kernel, raycast  # noqa: E402
from panodp_mjx.sim.cameras import camera_dirs_b  # noqa: E402
from panodp_mjx.config import SensorConfig  # noqa: E402
from panodp_mjx.provenance import device_kind, today  # noqa: E402

TOL_M = 1e-4


def compare(got: np.ndarray, ref: np.ndarray, d_max: float) -> dict:
    err = np.abs(np.asarray(got, np.float64) - ref)
    hit_g, hit_r = got < d_max - TOL_M, ref < d_max - TOL_M
    flips = hit_g != hit_r
    both = hit_g & hit_r
    return dict(pixels=int(err.size), frac_within_tol=float((err <= TOL_M).mean()), max_abs_m=float(err.max()),
                max_abs_both_hit_m=float(err[both].max()) if both.any() else 0.0,
                flips=int(flips.sum()), flip_rate=float(flips.mean()),
                max_abs_non_flip_m=float(err[~flips].max()) if (~flips).any() else 0.0)


def parity(a) -> dict:
    sensor = SensorConfig(width=a.res, height=a.res)
    rows = {"kernel": [], "jax": []}
    for seed in range(a.scenes):
        world, data, mx, d = make_scene(1000 + seed, n_drones=a.drones, n_obs=a.obstacles)
        geoms = raycast.SensedGeoms.from_model(world.model, world.info, sensor)
        origin = np.asarray(data.geom_xpos[world.info.drone_geom], np.float32)
        R_wb = random_rotation(np.random.default_rng(2000 + seed), origin.shape[0]).astype(np.float32)
        dirs_w = np.einsum("nij,chwj->nchwi", R_wb, camera_dirs_b(sensor))
        ref = mj_ray_depth(world.model, data, origin, dirs_w, world.info.drone_body, sensor.geomgroup,
                           sensor.d_max_m)
        exact = SensorConfig(width=a.res, height=a.res, max_candidates=10_000, backend="jax")
        fk = jax.jit(lambda mx, d, o, R: depth_kernel.sense_depth(geoms, mx, d, o, R, sensor))
        fj = jax.jit(lambda mx, d, o, R: raycast.sense_depth(geoms, mx, d, o, R, exact))
        rows["kernel"].append(compare(np.asarray(fk(mx, d, origin, R_wb)), ref, sensor.d_max_m))
        rows["jax"].append(compare(np.asarray(fj(mx, d, origin, R_wb)), ref, sensor.d_max_m))
    out = {}
    for name, rs in rows.items():
        px = sum(r["pixels"] for r in rs)
        out[name] = dict(pixels=px, frac_within_tol=sum(r["frac_within_tol"] * r["pixels"] for r in rs) / px,
                         max_abs_m=max(r["max_abs_m"] for r in rs),
                         max_abs_non_flip_m=max(r["max_abs_non_flip_m"] for r in rs),
                         flips=sum(r["flips"] for r in rs), flip_rate=sum(r["flips"] for r in rs) / px)
        print(f"parity {name}: {px} pixels, {100 * out[name]['frac_within_tol']:.4f} % within {TOL_M} m, "
              f"max |err| {out[name]['max_abs_m']:.2e} m (non-flip {out[name]['max_abs_non_flip_m']:.2e}), "
              f"hit/miss flips {out[name]['flips']} ({out[name]['flip_rate']:.1e})", flush=True)
    return dict(task="parity", scenes=a.scenes, drones=a.drones, obstacles=a.obstacles, res=a.res, tol_m=TOL_M,
                **out)


def _tiles(s: str):
    return [tuple(int(v) for v in t.split("x")) for t in s.split(",") if t]


def speed(a) -> dict:
    sensor = SensorConfig(width=a.res, height=a.res)
    rng = np.random.default_rng(0)
    m, info, mx_b, in_axes, d_b, origin, R_wb = train_scene(rng, a.worlds, a.drones, 45, TRAIN_TYPE_CYCLE)
    geoms = raycast.SensedGeoms.from_model(m, info, sensor)
    rays = a.worlds * a.drones * sensor.n_cams * a.res * a.res
    rows = []

    def run(name, fn):
        f = jax.jit(jax.vmap(fn, in_axes=(in_axes, 0, 0, 0)))
        t = timed(f, mx_b, d_b, origin, R_wb, repeats=a.repeats)
        rows.append(dict(method=name, ms=1e3 * t.median_s, rays_per_s=rays / t.median_s, compile_s=t.compile_s))
        print(f"speed {name}: {1e3 * t.median_s:.2f} ms, {rays / t.median_s / 1e9:.2f} G rays/s "
              f"(compile {t.compile_s:.1f} s)", flush=True)
        return np.asarray(t.out)

    outs = {}
    for k in a.k:
        s = SensorConfig(width=a.res, height=a.res, max_candidates=k, backend="jax")
        outs[f"jax K={k}"] = run(f"jax K={k}", lambda mx, d, o, R, s=s: raycast.sense_depth(geoms, mx, d, o, R, s))
    for lay in a.layouts:
        for tile in _tiles(a.tiles):
            for w in a.warps:
                name = f"kernel {lay} tile={tile[0]}x{tile[1]} warps={w}"
                outs[name] = run(name, lambda mx, d, o, R, tile=tile, w=w, g=lay == "gathered":
                                 depth_kernel.sense_depth(geoms, mx, d, o, R, sensor, tile=tile, num_warps=w,
                                                          gathered=g))
    ref_name = f"jax K={max(a.k)}"
    kernels = [n for n in outs if n.startswith("kernel")]
    for name in kernels[1:]:
        print(f"  {name} vs {kernels[0]}: max |diff| {np.abs(outs[name] - outs[kernels[0]]).max():.2e} m", flush=True)
    for name, o in outs.items():
        if name.startswith("kernel"):
            diff = np.abs(o - outs[ref_name])
            print(f"  {name} vs {ref_name}: max |diff| {diff.max():.2e} m, pixels > {TOL_M} m: "
                  f"{(diff > TOL_M).mean():.2e} (the JAX caster's K limit hides geoms)", flush=True)
    return dict(task="speed", worlds=a.worlds, drones=a.drones, res=a.res, rays=rays, rows=rows)


def big(a) -> dict:
    sensor = SensorConfig(width=a.res, height=a.res)
    rng = np.random.default_rng(0)
    m, info, mx, d, origin, R_wb = big_scene(rng, a.drones, a.obstacles)
    geoms = raycast.SensedGeoms.from_model(m, info, sensor)
    rays = a.drones * sensor.n_cams * a.res * a.res
    most = {}
    for g, arr in zip(geoms.groups, raycast._world_arrays(geoms, mx, d)):
        if g.geom_type != raycast.PLANE:
            idx = depth_kernel.candidate_lists(g, arr, origin, jnp.arange(a.drones), sensor.d_max_m, g.size)
            most[mujoco.mjtGeom(g.geom_type).name] = int(jnp.max(jnp.sum(idx >= 0, axis=1)))
    print(f"big: most geoms within d_max of one drone, per type: {most} (kernel_candidates "
          f"{sensor.kernel_candidates}: exact if none is larger)", flush=True)
    rows = []
    for lay, tile, w in ((lay, tile, w) for lay in a.layouts for tile in _tiles(a.tiles) for w in a.warps):
        f = jax.jit(lambda mx, d, o, R, tile=tile, w=w, g=lay == "gathered": depth_kernel.sense_depth(
            geoms, mx, d, o, R, sensor, tile=tile, num_warps=w, gathered=g))
        t = timed(f, mx, d, origin, R_wb, repeats=a.repeats)
        rows.append(dict(layout=lay, tile=tile, warps=w, ms=1e3 * t.median_s, rays_per_s=rays / t.median_s,
                         compile_s=t.compile_s))
        print(f"big N={a.drones}, {a.obstacles} spheres, kernel {lay} tile={tile[0]}x{tile[1]} w={w}: "
              f"{1e3 * t.median_s:.1f} ms per sensing call, {rays / t.median_s / 1e9:.2f} G rays/s "
              f"(compile {t.compile_s:.1f} s)", flush=True)
    return dict(task="big", drones=a.drones, obstacles=a.obstacles, res=a.res, rows=rows, most_in_range=most,
                kernel_candidates=sensor.kernel_candidates)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("task", choices=("parity", "speed", "big"))
    p.add_argument("--scenes", type=int, default=16)
    p.add_argument("--drones", type=int, default=8)
    p.add_argument("--obstacles", type=int, default=40)
    p.add_argument("--worlds", type=int, default=128)
    p.add_argument("--res", type=int, default=64)
    p.add_argument("--k", type=lambda s: [int(v) for v in s.split(",")], default=[16, 64])
    p.add_argument("--tiles", default="16x16,8x16,8x8,16x32")
    p.add_argument("--warps", type=lambda s: [int(v) for v in s.split(",")], default=[1, 2, 4])
    p.add_argument("--layouts", type=lambda s: s.split(","), default=["indexed", "gathered"],
                   help="candidate layouts of the kernel: indexed (indices into the type tables), gathered (rows)")
    p.add_argument("--repeats", type=int, default=10)
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    res = {"parity": parity, "speed": speed, "big": big}[a.task](a)
    res.update(device=device_kind(), date=today(), jax=jax.__version__, mujoco=mujoco.__version__)
    if a.json:
        jsonio.write_json(res, a.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

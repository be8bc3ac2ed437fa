"""Where the sensing time goes: the parts of `raycast.sense_depth` timed one by one on the training layout.

Parts (each jitted alone, vmapped over the W worlds like the full call):
  dirs      world-frame tiled pixel directions + untiling (no casting)
  cones     dirs + bundle cones
  select    dirs + cones + candidate selection (top_k) of every geom type group
  full K    the whole sense_depth at K candidates (each K in --k)

    python bench/bench_sensing_parts.py [--worlds 128 --res 64 --k 1,16,64] [--json out.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np

from bench_sensing import int_list, timed, train_scene  # same folder (python bench/...)
from panodp_mjx import raycast
from panodp_mjx.config import SensorConfig
from panodp_mjx.provenance import device_kind, today


def parts(geoms, sensor):
    """name -> fn(mx_w, d_w, origin, R_wb) for one world (vmapped by the caller)."""

    def dirs(mx, d, o, R):
        return raycast.untile_depth(raycast.tiled_camera_dirs_w(R, sensor)[..., 0], sensor)

    def cones(mx, d, o, R):
        axis, cos_half = raycast.bundle_cones(raycast.tiled_camera_dirs_w(R, sensor))
        return axis.sum() + cos_half.sum()

    def select(mx, d, o, R):
        axis, cos_half = raycast.bundle_cones(raycast.tiled_camera_dirs_w(R, sensor))
        arrays = raycast._world_arrays(geoms, mx, d)
        self_index = jnp.arange(o.shape[0], dtype=jnp.int32)
        tot = 0.0
        for g, (center, _, _, rbound) in zip(geoms.groups, arrays):
            if g.geom_type == raycast.PLANE:
                continue
            idx, valid = raycast.select_candidates(center, rbound, g.owner, o, self_index, axis, cos_half,
                                                   sensor.d_max_m, min(sensor.max_candidates, g.size))
            tot = tot + idx.sum() + valid.sum()
        return tot

    return {"dirs": dirs, "cones": cones, "select": select}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--worlds", type=int, default=128)
    p.add_argument("--drones", type=int, default=8)
    p.add_argument("--obstacles", type=int, default=45)
    p.add_argument("--res", type=int, default=64)
    p.add_argument("--k", type=int_list, default=[1, 16, 64])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    rng = np.random.default_rng(0)
    m, info, mx_b, in_axes, d_b, origin, R_wb = train_scene(rng, a.worlds, a.drones, a.obstacles)
    base = SensorConfig(width=a.res, height=a.res)
    geoms = raycast.SensedGeoms.from_model(m, info, base)
    rays = a.worlds * a.drones * base.n_cams * a.res * a.res
    rows = []

    def measure(name, fn):
        t = timed(jax.jit(jax.vmap(fn, in_axes=(in_axes, 0, 0, 0))), mx_b, d_b, origin, R_wb, repeats=a.repeats)
        rows.append({"part": name, "ms": 1e3 * t.median_s, "compile_s": t.compile_s,
                     "rays_per_s": rays / t.median_s})
        print(f"  {name:<12} {1e3 * t.median_s:9.3f} ms  (compile {t.compile_s:.1f} s)", flush=True)

    k0 = dataclasses.replace(base, max_candidates=max(a.k))
    for name, fn in parts(geoms, k0).items():
        measure(f"{name} K={k0.max_candidates}" if name == "select" else name, fn)
    for k in a.k:
        s = dataclasses.replace(base, max_candidates=k)
        measure(f"full K={k}", lambda mx, d, o, R, s=s: raycast.sense_depth(geoms, mx, d, o, R, s))
    res = {"device": device_kind(), "date": today(), "worlds": a.worlds, "drones": a.drones, "res": a.res,
           "rays": rays, "groups": {int(g.geom_type): g.size for g in geoms.groups}, "rows": rows}
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

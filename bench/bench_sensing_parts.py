"""Where the sensing time goes: the parts of `raycast.sense_depth` timed one by one on the training layout.

Parts (each jitted alone, vmapped over the W worlds like the full call):
  dirs      world-frame tiled pixel directions + untiling (no casting)
  cones     dirs + bundle cones
  select    dirs + cones + candidate selection (top_k) of every geom type group
  full K    the whole sense_depth at K candidates (each K in --k)

K is per geom type and capped by the type's geom count, so on the mixed layout (27 spheres + 8 drone spheres,
9 capsules, 9 boxes per world) K > 9 adds sphere candidates only; `--types sphere` makes every obstacle a sphere,
so the difference between the two layouts prices capsule and box candidates. `--trace DIR` also records a
jax.profiler trace of the largest-K call (a Perfetto JSON under DIR, kernel times by name: `--summarize DIR`).

    python bench/bench_sensing_parts.py [--worlds 128 --res 64 --k 1,16,64] [--types mixed|sphere] [--json out.json]
    python bench/bench_sensing_parts.py --summarize DIR      # top kernels of a saved trace
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import glob
import gzip
import json
import os

import jax
import jax.numpy as jnp
import numpy as np

from bench_sensing import TRAIN_TYPE_CYCLE, int_list, timed, train_scene  # same folder (python bench/...)
from panodp_mjx import jsonio
from panodp_mjx.sim import raycast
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


TYPE_CYCLES = {"mixed": TRAIN_TYPE_CYCLE, "sphere": ("sphere",)}


def trace_events(trace_dir: str):
    """The complete device / host events (ph "X", with a duration; Python frames left out) of the Perfetto
    trace(s) under trace_dir."""
    files = (glob.glob(os.path.join(trace_dir, "**", "perfetto_trace.json.gz"), recursive=True)
             or glob.glob(os.path.join(trace_dir, "**", "*.trace.json.gz"), recursive=True))
    if not files:
        raise SystemExit(f"{trace_dir}: no *.trace.json.gz / perfetto_trace.json.gz found")
    for f in files:
        with gzip.open(f, "rt") as fh:
            events = json.load(fh)
        events = events.get("traceEvents", events) if isinstance(events, dict) else events
        for e in events:
            if e.get("ph") == "X" and "dur" in e and not str(e.get("name", "")).startswith("$"):  # not Python
                yield e


def summarize_trace(trace_dir: str, top: int = 25) -> list:
    """[(kernel name, total ms, calls)] of the device events in the Perfetto trace(s) under trace_dir."""
    total, calls = collections.Counter(), collections.Counter()
    for e in trace_events(trace_dir):
        total[e.get("name", "?")] += e["dur"] / 1e3
        calls[e.get("name", "?")] += 1
    rows = [(n, ms, calls[n]) for n, ms in total.most_common(top)]
    for n, ms, c in rows:
        print(f"{ms:10.3f} ms {c:6d} x  {n[:110]}")
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--worlds", type=int, default=128)
    p.add_argument("--drones", type=int, default=8)
    p.add_argument("--obstacles", type=int, default=45)
    p.add_argument("--res", type=int, default=64)
    p.add_argument("--k", type=int_list, default=[1, 16, 64])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--types", choices=sorted(TYPE_CYCLES), default="mixed", help="obstacle types of the worlds")
    p.add_argument("--trace", default=None, metavar="DIR", help="also trace the largest-K call into DIR")
    p.add_argument("--summarize", default=None, metavar="DIR", help="only print the top kernels of a saved trace")
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    if a.summarize:
        summarize_trace(a.summarize)
        return 0
    rng = np.random.default_rng(0)
    m, info, mx_b, in_axes, d_b, origin, R_wb = train_scene(rng, a.worlds, a.drones, a.obstacles,
                                                            TYPE_CYCLES[a.types])
    base = SensorConfig(width=a.res, height=a.res)
    geoms = raycast.SensedGeoms.from_model(m, info, base)
    rays = a.worlds * a.drones * base.n_cams * a.res * a.res
    rows = []

    def measure(name, fn):
        """Times fn vmapped over the worlds; returns the compiled (warm) function."""
        fn = jax.jit(jax.vmap(fn, in_axes=(in_axes, 0, 0, 0)))
        t = timed(fn, mx_b, d_b, origin, R_wb, repeats=a.repeats)
        rows.append({"part": name, "ms": 1e3 * t.median_s, "compile_s": t.compile_s,
                     "rays_per_s": rays / t.median_s})
        print(f"  {name:<12} {1e3 * t.median_s:9.3f} ms  (compile {t.compile_s:.1f} s)", flush=True)
        return fn

    k0 = dataclasses.replace(base, max_candidates=max(a.k))
    for name, fn in parts(geoms, k0).items():
        measure(f"{name} K={k0.max_candidates}" if name == "select" else name, fn)
    full = {}
    for k in a.k:
        s = dataclasses.replace(base, max_candidates=k)
        full[k] = measure(f"full K={k}", lambda mx, d, o, R, s=s: raycast.sense_depth(geoms, mx, d, o, R, s))
    if a.trace:
        fn = full[max(a.k)]  # already compiled and warm
        with jax.profiler.trace(a.trace, create_perfetto_trace=True):
            for _ in range(3):
                jax.block_until_ready(fn(mx_b, d_b, origin, R_wb))
        summarize_trace(a.trace)
    res = {"device": device_kind(), "date": today(), "worlds": a.worlds, "drones": a.drones, "res": a.res,
           "types": a.types,
           "rays": rays, "groups": {int(g.geom_type): g.size for g in geoms.groups}, "rows": rows}
    if a.json:
        jsonio.write_json(res, a.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The policy input of one training control step, two ways: `preprocess(stitch(depth))` (the panorama built with
the drones leading, (..., H, W), then clamp, psi, noise and max-pool) against `panorama_input` (the same operator
with the pixel axes leading until after the pool; the training path since 2026-12-17). Both vmapped over the W
worlds like the training rollout, with the training noise, on random depth of the training layout
(W worlds x 8 drones x 4 cameras). Prints and writes the median time of each and their largest difference.
Three more rows split `panorama_input`'s time: without the noise, with the noise drawn by the `unsafe_rbg` PRNG
instead of threefry (another stream of the same distribution), and the noise draw alone.

    python bench/bench_stitch.py [--worlds 128 --drones 8 --res 64 --repeats 20] [--json out.json]
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np

from bench_sensing import timed  # same folder (python bench/...)
from panodp_mjx import jsonio
from panodp_mjx.config import PanoramaConfig, SensorConfig
from panodp_mjx.provenance import device_kind, today
from panodp_mjx.sim import panorama


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--worlds", type=int, default=128)
    p.add_argument("--drones", type=int, default=8)
    p.add_argument("--res", type=int, default=64, help="camera width = height, pixels")
    p.add_argument("--repeats", type=int, default=20)
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    sensor, pano = SensorConfig(width=a.res, height=a.res), PanoramaConfig()
    st = panorama.Stitcher.create(sensor, pano)
    shape = (a.worlds, a.drones, sensor.n_cams, sensor.height, sensor.width)
    depth = jax.random.uniform(jax.random.PRNGKey(0), shape, jnp.float32, 0.2, 30.0)
    keys = jax.random.split(jax.random.PRNGKey(1), a.worlds)
    rbg = jax.random.split(jax.random.key(1, impl="unsafe_rbg"), a.worlds)
    noise_shape = (a.drones, pano.height, pano.width)
    ways = {  # name: (function of (depth, key), keys)
        "preprocess(stitch)": (lambda d, k: panorama.preprocess(panorama.stitch(st, d), pano, k), keys),
        "panorama_input": (lambda d, k: panorama.panorama_input(st, d, pano, k), keys),
        "panorama_input, no noise": (lambda d, k: panorama.panorama_input(st, d, pano, None), keys),
        "panorama_input, unsafe_rbg noise": (lambda d, k: panorama.panorama_input(st, d, pano, k), rbg),
        "noise draw alone": (lambda d, k: jax.random.normal(k, noise_shape, jnp.float32), keys),
    }
    rows, outs = [], {}
    for name, (fn, ks) in ways.items():
        t = timed(jax.jit(jax.vmap(fn)), depth, ks, repeats=a.repeats)
        outs[name] = np.asarray(t.out)
        rows.append({"way": name, "ms": 1e3 * t.median_s, "compile_s": t.compile_s})
        print(f"  {name}: {1e3 * t.median_s:.3f} ms (compile {t.compile_s:.1f} s)", flush=True)
    diff = float(np.abs(outs["panorama_input"] - outs["preprocess(stitch)"]).max())
    print(f"device={device_kind()} worlds={a.worlds} drones={a.drones} res={a.res}: "
          + ", ".join(f"{r['way']} {r['ms']:.3f} ms" for r in rows) + f"; max |difference| of the first two {diff:.2e}")
    if a.json:
        jsonio.write_json({"device": device_kind(), "date": today(), "worlds": a.worlds, "drones": a.drones,
                           "res": a.res, "pano_hw": [pano.height, pano.width], "rows": rows,
                           "max_abs_diff": diff}, a.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

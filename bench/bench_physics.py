"""Physics only: one control step (4 x mjx.step + kinematics) of N drones, no sensing, no policy.

    python bench/bench_physics.py --agents 512
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from panodp_mjx.sim import dynamics
from panodp_mjx.config import DynamicsConfig
from panodp_mjx.sim.world import build_world


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--agents", type=int, default=512)
    p.add_argument("--steps", type=int, default=20)
    a = p.parse_args(argv)
    n = a.agents
    start = np.random.default_rng(0).random((n, 3)) * 50
    w = build_world(start, start[::-1])
    mx, dyn = mjx.put_model(w.model), DynamicsConfig()
    d = dynamics.init_data(mx, w.info, dyn)
    drag = jnp.full((n,), 0.4)
    f = jax.jit(lambda d, acc: dynamics.control_step(mx, d, w.info, dyn, acc, acc * 0, acc * 0, drag))
    acc = jnp.zeros((n, 3))
    t = time.perf_counter()
    jax.block_until_ready(f(d, acc))
    compile_s = time.perf_counter() - t
    t = time.perf_counter()
    for _ in range(a.steps):
        d = f(d, acc)
    jax.block_until_ready(d)
    ms = (time.perf_counter() - t) / a.steps * 1e3
    print(f"device={jax.devices()[0].device_kind} N={n}: compile {compile_s:.1f} s, control step {ms:.2f} ms "
          f"({1e3 / ms:.0f} steps/s), physics only")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

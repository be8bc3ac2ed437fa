"""Physics only: one control step (4 x mjx.step + kinematics) of N drones, no sensing, no policy.

    python bench/bench_physics.py --agents 512 [--worlds W] [--jacobian auto|dense|sparse] [--steps S]

--worlds W vmaps the control step over W copies of the world (the training layout: 128 worlds of 8 drones) and
also times its gradient (d final positions / d commands), the part a training iteration differentiates.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from panodp_mjx.sim import dynamics
from panodp_mjx.config import JACOBIANS, DynamicsConfig
from panodp_mjx.sim.world import build_world


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--agents", type=int, default=512)
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--worlds", type=int, default=0, help="vmap over this many worlds and time the gradient too")
    p.add_argument("--jacobian", choices=JACOBIANS, default=None, help="DynamicsConfig.jacobian (default: its default)")
    a = p.parse_args(argv)
    n = a.agents
    start = np.random.default_rng(0).random((n, 3)) * 50
    dyn = DynamicsConfig() if a.jacobian is None else DynamicsConfig(jacobian=a.jacobian)
    w = build_world(start, start[::-1], dyn=dyn)
    mx = mjx.put_model(w.model)
    d = dynamics.init_data(mx, w.info, dyn)
    drag = jnp.full((n,), 0.4)
    step = lambda d, acc: dynamics.control_step(mx, d, w.info, dyn, acc, acc * 0, acc * 0, drag)
    acc = jnp.zeros((n, 3))
    label = f"N={n} jacobian={dyn.jacobian}"
    if a.worlds:
        label += f" worlds={a.worlds}"
        d = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (a.worlds, *x.shape)), d)
        acc = jnp.zeros((a.worlds, n, 3))
        f = jax.jit(jax.vmap(step))

        def final_pos(acc):
            return jnp.sum(jax.vmap(step)(d, acc).qpos)
        g = jax.jit(jax.grad(final_pos))
    else:
        f, g = jax.jit(step), None
    t = time.perf_counter()
    jax.block_until_ready(f(d, acc))
    compile_s = time.perf_counter() - t
    t = time.perf_counter()
    for _ in range(a.steps):
        d = f(d, acc)
    jax.block_until_ready(d)
    ms = (time.perf_counter() - t) / a.steps * 1e3
    msg = f"control step {ms:.2f} ms ({1e3 / ms:.0f} steps/s)"
    if g is not None:
        jax.block_until_ready(g(acc))
        t = time.perf_counter()
        for _ in range(a.steps):
            out = g(acc)
        jax.block_until_ready(out)
        msg += f", its gradient {(time.perf_counter() - t) / a.steps * 1e3:.2f} ms"
    print(f"device={jax.devices()[0].device_kind} {label}: compile {compile_s:.1f} s, {msg}, physics only")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

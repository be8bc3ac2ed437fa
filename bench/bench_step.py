"""Control steps/s with full sensing: W training worlds x 8 drones (vmapped), and one big circle-swap scene.

Each control step = 4 x 64 x 64 depth rays per drone, stitching, preprocessing, the PanoDP policy (random
weights: same cost as trained ones), and n_substeps x mjx.step. Timed over a jitted lax.scan of `--steps`.

    python bench/bench_step.py --layout train --worlds 128          # 128 x 8 drones
    python bench/bench_step.py --layout big --agents 512            # one N = 512 scene, ~500 spheres
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jnp
from mujoco import mjx

from panodp_mjx.policy import network as policy
from panodp_mjx.sim import env as env_lib, scene, sensing, train_worlds
from panodp_mjx.config import SENSOR_BACKENDS, DynamicsConfig, PanoramaConfig, SceneConfig, SensorConfig
from panodp_mjx.policy.controller import PolicyController


def _controller(sensor, pano):
    pcfg = policy.policy_config("panodp", pano=pano)
    return PolicyController(pcfg=pcfg, params=policy.init_params(pcfg, jax.random.PRNGKey(0)), sensor=sensor,
                            pano=pano)


def _checksum(out):
    """A scalar that depends on every step (keeps XLA from dropping the work)."""
    state, carry, _ = out
    return jnp.sum(state.d.qpos) + jnp.sum(carry)


def _time(fn, *args, repeats=3):
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    compile_s = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    times.sort()
    return compile_s, times[len(times) // 2]


def bench_train_layout(worlds: int, steps: int, res: int, k: int, backend: str = "auto") -> dict:
    sensor = SensorConfig(width=res, height=res, max_candidates=k, backend=backend)
    pano = PanoramaConfig()
    dyn = DynamicsConfig()
    template = train_worlds.train_template(n_drones=8, max_obstacles=48, dyn=dyn)
    env = env_lib.Env.create(template, dyn=dyn, sensor=sensor, pano=pano, freeze_on_collision=False)
    ctrl = _controller(sensor, pano)
    base = mjx.put_model(template.model)
    tw = train_worlds.sample_train_worlds(jax.random.PRNGKey(0), template.info, worlds, SceneConfig(layout="train"))
    mxs = jax.vmap(train_worlds.apply_train_world, in_axes=(None, None, 0))(base, template.info, tw)
    keys = jax.random.split(jax.random.PRNGKey(1), worlds)

    def init(mx, w, key):
        return env_lib.start_episode(env, mx, key, key, v_max=w.max_speed, goal_w=w.goal_w, active=w.active)

    mxs, states = jax.jit(jax.vmap(init))(mxs, tw, keys)
    carry = jnp.zeros((worlds, 8, ctrl.pcfg.hidden))
    run = env_lib.make_rollout(env, ctrl, steps, record=False)
    vrun = jax.jit(jax.vmap(lambda m, s, c, k: _checksum(run(m, s, c, k))))
    compile_s, t = _time(vrun, mxs, states, carry, keys)
    drones = worlds * 8
    rays = drones * sensor.n_cams * res * res
    return {"layout": f"train {worlds}x8", "backend": sensing.resolve_backend(sensor), "drones": drones, "rays_per_step": rays, "compile_s": compile_s,
            "ctrl_steps_per_s": steps / t, "rays_per_s": rays * steps / t, "frames_per_s": drones * 4 * steps / t}


def bench_big(agents: int, steps: int, res: int, k: int, chunk: int, backend: str = "auto") -> dict:
    sensor = SensorConfig(width=res, height=res, max_candidates=k, drone_chunk=chunk, backend=backend)
    pano = PanoramaConfig()
    dyn = DynamicsConfig()
    world = scene.circle_swap(SceneConfig(n_agents=agents, density=1.0, seed=0), dyn)
    env = env_lib.Env.create(world, dyn=dyn, sensor=sensor, pano=pano)
    ctrl = _controller(sensor, pano)
    mx, state = env_lib.start_episode(env, mjx.put_model(world.model), jax.random.PRNGKey(0), jax.random.PRNGKey(1))
    carry = ctrl.init(agents, None)
    run = env_lib.make_rollout(env, ctrl, steps, record=False)
    f = jax.jit(lambda m, s, c, kk: _checksum(run(m, s, c, kk)))
    compile_s, t = _time(f, mx, state, carry, jax.random.PRNGKey(2))
    rays = agents * sensor.n_cams * res * res
    return {"layout": f"circle-swap N={agents}", "backend": sensing.resolve_backend(sensor), "drones": agents, "obstacles": int(len(world.info.obstacle_geom)),
            "rays_per_step": rays, "compile_s": compile_s, "ctrl_steps_per_s": steps / t,
            "rays_per_s": rays * steps / t, "frames_per_s": agents * 4 * steps / t}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--layout", choices=["train", "big", "both"], default="both")
    p.add_argument("--worlds", type=int, default=128)
    p.add_argument("--agents", type=int, default=512)
    p.add_argument("--steps", type=int, default=30)
    p.add_argument("--res", type=int, default=64)
    p.add_argument("--k", type=int, default=SensorConfig().max_candidates)
    p.add_argument("--chunk", type=int, default=0, help="drones per sensing chunk in the big scene (0 = all)")
    p.add_argument("--backend", choices=SENSOR_BACKENDS, default="auto", help="sensor backend")
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    dev = jax.devices()[0].device_kind
    rows = []
    if a.layout in ("train", "both"):
        rows.append(bench_train_layout(a.worlds, a.steps, a.res, a.k, a.backend))
    if a.layout in ("big", "both"):
        rows.append(bench_big(a.agents, a.steps, a.res, a.k, a.chunk, a.backend))
    print(f"device={dev} date={time.strftime('%Y-%m-%d')} res={a.res} K={a.k} steps={a.steps}")
    print(f"backend={rows[0]['backend'] if rows else a.backend}")
    print(f"{'layout':<24} {'drones':>7} {'ctrl steps/s':>13} {'G rays/s':>9} {'frames/s':>10} {'compile s':>10}")
    for r in rows:
        print(f"{r['layout']:<24} {r['drones']:>7} {r['ctrl_steps_per_s']:>13.1f} {r['rays_per_s'] / 1e9:>9.3f} "
              f"{r['frames_per_s']:>10.0f} {r['compile_s']:>10.1f}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"device": dev, "rows": rows, "args": vars(a)}, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

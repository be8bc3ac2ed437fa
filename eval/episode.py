"""Runs circle-swap (or any layout) evaluation episodes for one controller and reports the paper's metrics."""

from __future__ import annotations

import dataclasses
import json
import math
import time
from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx
from tqdm.auto import tqdm

from panodp_mjx import dynamics, env as env_lib, metrics
from panodp_mjx.config import DynamicsConfig, EvalConfig, PanoramaConfig, SceneConfig, SensorConfig
from panodp_mjx.controllers import Controller, make
from panodp_mjx.world import World

METRIC_KEYS = ("sr", "cr", "mfct", "arrival", "speed")


@dataclasses.dataclass(frozen=True)
class EpisodeResult:
    """Metrics of one episode plus what is needed to render it (trajectory, if recorded)."""

    metrics: dict
    wall_s: float
    steps: int
    trajectory: Any = None  # env.StepInfo stacked over time (NumPy), if recorded


def ring_radius(world: World) -> float:
    """Mean horizontal distance of the starts from their centroid (m)."""
    s = world.info.start_w
    return float(np.mean(np.linalg.norm(s[:, :2] - s[:, :2].mean(0), axis=-1)))


def episode_steps(world: World, dyn: DynamicsConfig, ev: EvalConfig) -> int:
    """Episode length in control steps (scene.episode_length_s of the world's ring radius)."""
    from panodp_mjx.scene import episode_length_s
    seconds = episode_length_s(max(ring_radius(world), 1.0), ev, dyn)
    return max(1, int(math.ceil(seconds * dyn.ctrl_hz)))


def controller_sensor(controller: Controller) -> SensorConfig | None:
    """The sensor a controller needs (None: no sensing)."""
    if not controller.needs_panorama:
        return None
    return getattr(controller, "sensor", None) or SensorConfig()


def run_episode(
    world: World,
    controller: Controller,
    seed: int = 0,
    dyn: DynamicsConfig = DynamicsConfig(),
    ev: EvalConfig = EvalConfig(),
    pano: PanoramaConfig | None = None,
    failed_cams: Sequence[int] = (),
    chunk: int = 64,
    record: bool = False,
    progress: bool = True,
    desc: str = "",
    gust: Any = None,
) -> EpisodeResult:
    """Runs one episode of `world` under `controller` in jitted chunks of `chunk` control steps.

    The episode ends after `episode_steps` or as soon as every drone has arrived or is frozen (only when no
    obstacle moves); CR and MFCT use the nominal episode length either way.

    Args:
      world: the scene. controller: any registered controller. seed: episode RNG (speeds, wind, noise).
      dyn, ev: configs; ev.speed_mps fixes every drone's speed, None draws v ~ U(dyn.max_speed_mps) per drone.
      pano: panorama config (default: the controller's own, else PanoramaConfig()). failed_cams: camera indices replaced by max range before stitching.
      chunk: control steps per jitted call (progress granularity). record: keep the per-step StepInfo.
      gust: optional spatio-temporal wind field (Env.create's `gust`), e.g. bamboo.make_gust.
    """
    pano = pano or getattr(controller, "pano", None) or PanoramaConfig()
    env = env_lib.Env.create(world, dyn=dyn, sensor=controller_sensor(controller), pano=pano, eval_cfg=ev,
                             failed_cams=tuple(failed_cams), gust=gust)
    rng = jax.random.PRNGKey(seed)
    k_par, k_reset, k_ctrl, k_run = jax.random.split(rng, 4)
    params = dynamics.sample_params(k_par, dyn, env.n, v_max=ev.speed_mps)
    mx = env_lib.episode_model(env, mjx.put_model(world.model), params)
    state = env_lib.reset(env, mx, k_reset, params)
    carry = controller.init(env.n, k_ctrl)
    total = episode_steps(world, dyn, ev)
    run = env_lib.make_rollout(env, controller, chunk, record=record)
    moving = world.info.mocap_motion.shape[0] > 0
    outs, done, t0 = [], 0, time.perf_counter()
    bar = tqdm(total=total, desc=desc or controller.name, unit="step", disable=not progress, leave=False)
    while done < total:
        k_run, key = jax.random.split(k_run)
        state, carry, out = run(mx, state, carry, key, jnp.int32(total))
        n = min(chunk, total - done)
        if record:
            outs.append(jax.tree_util.tree_map(lambda x: np.asarray(x[:n]), out))
        done += n
        bar.update(n)
        finished = bool(jnp.all(state.arrived | state.frozen | ~state.active))
        bar.set_postfix(sr=f"{1.0 - float(jnp.mean(state.acc.ever_violated)):.2f}",
                        arrived=f"{float(jnp.mean(state.arrived)):.2f}")
        if finished and not moving:
            break
    bar.close()
    # Steps past `total` are no-ops inside the rollout. After an early stop (every drone arrived or frozen, static
    # obstacles) nothing can change any more, so the metrics use the nominal episode length for every method.
    episode_s = total * dyn.ctrl_dt
    m = metrics.MetricAccumulator.finalize(state.acc, episode_s)
    m = {k: float(v) for k, v in m.items()}
    traj = jax.tree_util.tree_map(lambda *x: np.concatenate(x), *outs) if record and outs else None
    return EpisodeResult(metrics=m, wall_s=time.perf_counter() - t0, steps=int(state.step), trajectory=traj)


def evaluate(
    controller_name: str,
    n_agents: int = 64,
    density: float = 1.0,
    speed: float | None = None,
    maps: int = 3,
    seed: int = 0,
    layout: str = "circle-swap",
    obstacles_xml: str | None = None,
    dyn: DynamicsConfig = DynamicsConfig(),
    ev: EvalConfig = EvalConfig(),
    controller_kwargs: dict | None = None,
    failed_cams: Sequence[int] = (),
    dynamic_fraction: float = 0.0,
    progress: bool = True,
    world_fn: Callable[[SceneConfig], World] | None = None,
) -> dict:
    """Evaluates a controller on `maps` independently generated maps (map m uses scene seed seed + m).

    Returns {"maps": [per-map metrics], "mean": {...}, "std": {...}, "config": {...}}.
    """
    from panodp_mjx import scene as scene_lib

    controller = make(controller_name, **(controller_kwargs or {}))
    ev = dataclasses.replace(ev, speed_mps=speed)
    per_map = []
    for m in range(maps):
        cfg = SceneConfig(layout=layout, n_agents=n_agents, density=density, seed=seed + m,
                          dynamic_fraction=dynamic_fraction)
        world = world_fn(cfg) if world_fn else scene_lib.make_scene(cfg, dyn, obstacles_xml=obstacles_xml)
        gust = None
        if layout == "bamboo":  # the bamboo forest comes with its stochastic wind field (never seen in training)
            from panodp_mjx import bamboo
            gust = bamboo.make_gust(cfg, seed + m)
        res = run_episode(world, controller, seed=seed + m, dyn=dyn, ev=ev, failed_cams=failed_cams, gust=gust,
                          progress=progress, desc=f"{controller_name} map {m + 1}/{maps}")
        row = {k: res.metrics[k] for k in METRIC_KEYS}
        row.update(n_collided=res.metrics.get("n_collided"), episode_s=res.metrics.get("episode_s"),
                   wall_s=res.wall_s, steps=res.steps, seed=seed + m)
        per_map.append(row)
    mean = {k: float(np.mean([r[k] for r in per_map])) for k in METRIC_KEYS}
    std = {k: float(np.std([r[k] for r in per_map])) for k in METRIC_KEYS}
    return {"maps": per_map, "mean": mean, "std": std,
            "config": {"controller": controller_name, "layout": layout, "agents": n_agents, "density": density,
                       "speed": speed, "maps": maps, "seed": seed, "device": jax.devices()[0].device_kind}}


def format_table(result: dict) -> str:
    """A fixed-width text table of per-map and mean metrics (SR and arrival in %)."""
    head = f"{'map':>5} {'SR %':>7} {'CR /s':>7} {'MFCT s':>8} {'arrive %':>9} {'speed':>7} {'wall s':>7}"
    lines = [head, "-" * len(head)]
    for i, r in enumerate(result["maps"]):
        lines.append(f"{i:>5} {100 * r['sr']:7.1f} {r['cr']:7.3f} {r['mfct']:8.1f} {100 * r['arrival']:9.1f} "
                     f"{r['speed']:7.2f} {r['wall_s']:7.1f}")
    m, s = result["mean"], result["std"]
    lines.append("-" * len(head))
    lines.append(f"{'mean':>5} {100 * m['sr']:7.1f} {m['cr']:7.3f} {m['mfct']:8.1f} {100 * m['arrival']:9.1f} "
                 f"{m['speed']:7.2f}")
    lines.append(f"{'std':>5} {100 * s['sr']:7.1f} {s['cr']:7.3f} {s['mfct']:8.1f} {100 * s['arrival']:9.1f} "
                 f"{s['speed']:7.2f}")
    return "\n".join(lines)


def write_json(result: dict, path: str) -> None:
    with open(path, "w") as f:
        json.dump(result, f, indent=2)

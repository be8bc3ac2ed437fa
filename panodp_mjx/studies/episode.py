"""Evaluation episodes of one controller with the paper's metrics, and `panodp eval` (`EvalRun`, `run(cfg)`)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import time
from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx
from tqdm.auto import tqdm

from panodp_mjx import jsonio, mjcf_input
from panodp_mjx.sim import env as env_lib, metrics
from panodp_mjx.config import (MAX_MAPS, DynamicsConfig, EvalConfig, PanoramaConfig, SceneConfig, SensorConfig, _check,
                               _check_episode_s, _check_finite, _check_policy_option_fields, _check_scene_fields,
                               _is_int, random_speed_field)
from panodp_mjx.controllers import Controller, make
from panodp_mjx.sim.metrics import METRIC_KEYS
from panodp_mjx.provenance import device_kind, today, versions
from panodp_mjx.studies.protocol import DEFAULT_PROTOCOL, PROTOCOL_NAMES, get_protocol
from panodp_mjx.sim.world import World

EVAL_LAYOUTS = ("circle-swap", "bamboo")  # the generated layouts `panodp eval` runs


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
    from panodp_mjx.sim.scene import episode_length_s
    seconds = episode_length_s(max(ring_radius(world), 1.0), ev, dyn)
    return max(1, int(math.ceil(seconds * dyn.ctrl_hz)))


def controller_views(controller: Controller) -> bool:
    """The controller's policy takes the pooled camera views (concat_mlp), not the stitched panorama."""
    return getattr(getattr(controller, "pcfg", None), "image_input", None) == "views"


def controller_sensor(controller: Controller) -> SensorConfig | None:
    """The sensor a controller needs (None: no sensing)."""
    if not controller.needs_panorama:
        return None
    return getattr(controller, "sensor", None) or SensorConfig()


def env_fingerprint(env: env_lib.Env) -> str:
    """A digest of everything an `Env` bakes into a compiled rollout.

    Obstacle poses and sizes live in the mjx.Model (a traced argument), not in the Env, so the maps of one
    circle-swap configuration (same N, same obstacle count and types) share a fingerprint; so do different fixed
    speeds (the speed enters through the sampled drone parameters, also traced). `speed_mps` and `episode_s` are
    read on the host only and are left out. An Env with a gust field never matches another.
    """
    h = hashlib.sha1()
    for f in dataclasses.fields(env.info):
        v = np.asarray(getattr(env.info, f.name))
        h.update(f"{f.name}{v.dtype}{v.shape}".encode())
        h.update(v.tobytes())
    ev = dataclasses.replace(env.eval_cfg, speed_mps=None, episode_s=None)
    h.update(repr((env.dyn, env.sensor, env.pano, ev, env.obstacles, env.failed_cams, env.freeze_on_collision,
                   env.noise, env.views)).encode())
    if env.sensed is not None:
        h.update(repr(env.sensed._key()).encode())
    if env.gust is not None:
        h.update(f"gust{id(env.gust)}".encode())
    return h.hexdigest()


class RolloutCache:
    """Controllers and compiled rollouts kept across episodes (the maps and speeds of one configuration).

    Without it every episode builds its controller and traces and compiles its rollout afresh; with it, episodes
    whose Env has the same `env_fingerprint` (and the same controller object, chunk length and record flag) reuse
    one compiled function. Pass one instance to `evaluate` / `run_episode` calls that should share work.
    """

    def __init__(self):
        self._controllers: dict = {}
        self._rollouts: dict = {}
        self.compiles = 0  # rollouts built (each is traced and compiled once)

    def controller(self, name: str, kwargs: dict | None = None) -> Controller:
        key = (name, json.dumps(kwargs or {}, sort_keys=True, default=str))
        if key not in self._controllers:
            self._controllers[key] = make(name, **(kwargs or {}))
        return self._controllers[key]

    def rollout(self, env: env_lib.Env, controller: Controller, chunk: int, record: bool,
                batched: bool = False) -> Callable:
        """env_lib.make_rollout(...), or with batched=True its jit(vmap(...)) over a leading map axis."""
        key = (env_fingerprint(env), id(controller), chunk, record, batched)
        hit = self._rollouts.get(key)
        if hit is not None and hit[0] is controller:  # the controller is kept alive in the entry: ids stay unique
            return hit[1]
        run = env_lib.make_rollout(env, controller, chunk, record=record)
        if batched:
            run = jax.jit(jax.vmap(run))
        self._rollouts[key] = (controller, run)
        self.compiles += 1
        return run


def _make_env(world, controller, dyn, ev, pano, failed_cams, gust) -> env_lib.Env:
    pano = pano or getattr(controller, "pano", None) or PanoramaConfig()
    return env_lib.Env.create(world, dyn=dyn, sensor=controller_sensor(controller), pano=pano, eval_cfg=ev,
                              failed_cams=tuple(failed_cams), gust=gust, views=controller_views(controller))


def _episode_start(env, world, controller, seed, ev):
    """(episode model, initial state, controller carry, rollout key) of episode `seed` (env.start_rollout)."""
    mx = env_lib.shareable_model(mjx.put_model(world.model))
    return env_lib.start_rollout(env, mx, controller, jax.random.PRNGKey(seed), v_max=ev.speed_mps)


def _show_progress(bar, state) -> None:
    """Live SR and arrival (over all drones, and maps if batched) on an episode's progress bar."""
    bar.set_postfix(sr=f"{1.0 - float(jnp.mean(state.acc.ever_violated)):.2f}",
                    arrived=f"{float(jnp.mean(state.arrived)):.2f}")


def shared_env(envs: Sequence[env_lib.Env]) -> env_lib.Env | None:
    """envs[0] if all Envs can run as one vmapped batch (same fingerprint, static obstacles), else None."""
    if not envs or len({env_fingerprint(e) for e in envs}) != 1 or envs[0].info.mocap_motion.shape[0]:
        return None
    return envs[0]


def _finalize(state, total: int, dyn: DynamicsConfig) -> dict:
    # Steps past `total` are no-ops inside the rollout. After an early stop (every drone arrived or frozen, static
    # obstacles) nothing can change any more, so the metrics use the nominal episode length for every method.
    m = metrics.MetricAccumulator.finalize(state.acc, total * dyn.ctrl_dt)
    return {k: float(v) for k, v in m.items()}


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
    cache: RolloutCache | None = None,
    env: env_lib.Env | None = None,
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
      cache: reuse the compiled rollout of an earlier episode with the same static Env (see RolloutCache).
      env: the Env of (world, controller, dyn, ev, pano, failed_cams, gust) if the caller already built it.
    """
    env = env or _make_env(world, controller, dyn, ev, pano, failed_cams, gust)
    mx, state, carry, k_run = _episode_start(env, world, controller, seed, ev)
    total = episode_steps(world, dyn, ev)
    run = (cache.rollout(env, controller, chunk, record) if cache is not None
           else env_lib.make_rollout(env, controller, chunk, record=record))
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
        _show_progress(bar, state)
        if finished and not moving:
            break
    bar.close()
    m = _finalize(state, total, dyn)
    traj = jax.tree_util.tree_map(lambda *x: np.concatenate(x), *outs) if record and outs else None
    return EpisodeResult(metrics=m, wall_s=time.perf_counter() - t0, steps=int(state.step), trajectory=traj)


def run_episodes(
    worlds: Sequence[World],
    controller: Controller,
    seeds: Sequence[int],
    dyn: DynamicsConfig = DynamicsConfig(),
    ev: EvalConfig = EvalConfig(),
    pano: PanoramaConfig | None = None,
    failed_cams: Sequence[int] = (),
    chunk: int = 64,
    progress: bool = True,
    desc: str = "",
    cache: RolloutCache | None = None,
    env: env_lib.Env | None = None,
) -> list[EpisodeResult]:
    """Runs episode `seeds[b]` of `worlds[b]` for every b in one vmapped rollout (maps of one configuration).

    Same episodes as `run_episode` with the same seeds (same keys, same per-chunk early stop: a map whose drones
    have all arrived or frozen gets its step limit set to its current step, so later chunks leave it unchanged),
    but the B maps advance together, which on a GPU costs about what one map costs. Every world must have the same
    `env_fingerprint` (same N, obstacle count and types, static obstacles): raises ValueError otherwise.
    Not recorded (use `run_episode(record=True)` for rendering). Each result's wall_s is the batch's wall time / B.
    `env`: the shared Env if the caller already checked the worlds with `shared_env`.
    """
    if len(worlds) != len(seeds) or not worlds:
        raise ValueError(f"run_episodes: need one seed per world, got {len(worlds)} worlds and {len(seeds)} seeds")
    if env is None:
        env = shared_env([_make_env(w, controller, dyn, ev, pano, failed_cams, None) for w in worlds])
    if env is None:
        raise ValueError("run_episodes: the worlds differ in static content (drone count, obstacle count or types) "
                         "or have moving obstacles; run them with run_episode")
    starts = [_episode_start(env, w, controller, s, ev) for w, s in zip(worlds, seeds)]
    stack = lambda *x: jnp.stack(x)
    mx, state, carry, k_run = (jax.tree_util.tree_map(stack, *part) for part in zip(*starts))
    totals = np.asarray([episode_steps(w, dyn, ev) for w in worlds], np.int32)
    longest = int(totals.max())
    limit = jnp.asarray(totals)
    run = (cache.rollout(env, controller, chunk, False, batched=True) if cache is not None
           else jax.jit(jax.vmap(env_lib.make_rollout(env, controller, chunk, record=False))))
    split = jax.vmap(jax.random.split)
    done, t0 = 0, time.perf_counter()
    bar = tqdm(total=longest, desc=desc or controller.name, unit="step", disable=not progress, leave=False)
    while done < longest:
        keys = split(k_run)
        k_run, key = keys[:, 0], keys[:, 1]
        state, carry, _ = run(mx, state, carry, key, limit)
        n = min(chunk, longest - done)
        done += n
        bar.update(n)
        finished = np.asarray(jnp.all(state.arrived | state.frozen | ~state.active, axis=-1))
        limit = jnp.where(jnp.asarray(finished), jnp.minimum(limit, state.step), limit)
        _show_progress(bar, state)
        if finished.all() or bool(jnp.all(state.step >= limit)):
            break
    bar.close()
    wall = (time.perf_counter() - t0) / len(worlds)
    out = []
    for b in range(len(worlds)):
        sb = jax.tree_util.tree_map(lambda x: x[b], state)
        out.append(EpisodeResult(metrics=_finalize(sb, int(totals[b]), dyn), wall_s=wall, steps=int(sb.step)))
    return out


def batch_maps_by_default() -> bool:
    """`evaluate`'s batch_maps default: maps of a run share one vmapped rollout on accelerators, not on the CPU."""
    return jax.default_backend() != "cpu"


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
    cache: RolloutCache | None = None,
    batch_maps: bool | None = None,
    scene_overrides: dict | None = None,
) -> dict:
    """Evaluates a controller on `maps` independently generated maps (map m uses scene seed seed + m).

    The maps share one controller. When their static Env matches (the circle-swap maps of one configuration do)
    and batch_maps is on, they run together in one vmapped rollout (`run_episodes`; each map's wall_s is then the
    batch's wall time / maps); otherwise one after the other, sharing one compile where possible. batch_maps None
    (default) = on for accelerators, off on the CPU: there the batch ran PanoDP's sensing about 2x slower per
    map-step than one map at a time (N = 64, 3 maps, 2026-12-15), while on a GPU the maps share kernel launches.
    Results are the same either way. Pass `cache` to share controllers and compiles with other calls too.

    `scene_overrides`: extra SceneConfig fields of every map (a protocol's geometry, `panodp_mjx.studies.protocol`).

    Returns {"maps": [per-map metrics], "mean": {...}, "std": {...}, "config": {...}}.
    """
    from panodp_mjx.sim import layouts

    cache = cache if cache is not None else RolloutCache()
    controller = cache.controller(controller_name, controller_kwargs)
    ev = dataclasses.replace(ev, speed_mps=speed)
    worlds, gusts = [], []
    for m in range(maps):
        cfg = SceneConfig(layout=layout, n_agents=n_agents, density=density, seed=seed + m,
                          dynamic_fraction=dynamic_fraction, **(scene_overrides or {}))
        worlds.append(world_fn(cfg) if world_fn else layouts.make_scene(cfg, dyn, obstacles_xml=obstacles_xml))
        gust = None
        if layout == "bamboo":  # the bamboo forest comes with its stochastic wind field (never seen in training)
            from panodp_mjx.sim import bamboo
            gust = bamboo.make_gust(cfg, seed + m)
        gusts.append(gust)
    seeds = [seed + m for m in range(maps)]
    envs = [_make_env(w, controller, dyn, ev, None, failed_cams, g) for w, g in zip(worlds, gusts)]
    if batch_maps is None:
        batch_maps = batch_maps_by_default()
    shared = shared_env(envs) if batch_maps and maps > 1 and all(g is None for g in gusts) else None
    batchable = shared is not None
    if batchable:
        results = run_episodes(worlds, controller, seeds, dyn=dyn, ev=ev, failed_cams=failed_cams,
                               progress=progress, desc=f"{controller_name} x {maps} maps", cache=cache, env=shared)
    else:
        results = [run_episode(w, controller, seed=s, dyn=dyn, ev=ev, failed_cams=failed_cams, gust=g,
                               progress=progress, desc=f"{controller_name} map {m + 1}/{maps}", cache=cache,
                               env=e)
                   for m, (w, g, s, e) in enumerate(zip(worlds, gusts, seeds, envs))]
    per_map = []
    for s, res in zip(seeds, results):
        row = {k: res.metrics[k] for k in METRIC_KEYS}
        row.update(n_collided=res.metrics.get("n_collided"), episode_s=res.metrics.get("episode_s"),
                   **{f"n_first_{c}": res.metrics.get(f"n_first_{c}") for c in metrics.CAUSES[1:]},
                   wall_s=res.wall_s, steps=res.steps, seed=s, batched=batchable)
        per_map.append(row)
    mean = {k: float(np.mean([r[k] for r in per_map])) for k in METRIC_KEYS}
    std = {k: float(np.std([r[k] for r in per_map])) for k in METRIC_KEYS}
    return {"maps": per_map, "mean": mean, "std": std,
            "config": {"controller": controller_name, "layout": layout, "agents": n_agents, "density": density,
                       "speed": speed, "maps": maps, "seed": seed, "device": device_kind(),
                       "controller_options": dict(controller_kwargs or {}), "date": today(),
                       "versions": versions()}}


@dataclasses.dataclass(frozen=True)
class EvalRun:
    """Options of `panodp eval` (`--config FILE.yaml`, `--set key=value` and the flags of the same names).

    One run of `evaluate` under a stress-test protocol; the episode parameters themselves (margin, episode rule)
    come from the protocol's `EvalConfig`.

    Attributes:
      controller: controller name (required: no default); checkpoint, camera_width, backend, stitch: its policy
        options (controllers.base.POLICY_OPTIONS: learned controllers only, stitch panodp only; null: the policy's).
      layout, agents, density, seed, dynamic, obstacles: the generated scene of map 0 (SceneConfig layout,
        n_agents, density, seed, dynamic_fraction; obstacles: an MJCF file whose obstacle geoms are merged into
        every map); map m uses scene seed seed + m.
      allow_outside_includes: let the obstacles file read include / file= paths outside its folder.
      speed: drone speed, m/s (null: v ~ U(max_speed_mps) = U[0.75, 3.25] per drone).
      maps: number of maps.
      episode_s: episode length, s (null: the protocol's automatic length).
      protocol: stress-test protocol (studies/protocol.py PROTOCOL_NAMES).
      json: write the results JSON here (null: none).
      quiet: no progress bar.
    """

    controller: str | None = None
    layout: str = "circle-swap"
    agents: int = 64
    density: float = 1.0
    seed: int = 0
    dynamic: float = 0.0
    obstacles: str | None = None
    allow_outside_includes: bool = False
    speed: float | None = random_speed_field(None)
    maps: int = 3
    episode_s: float | None = None
    checkpoint: str | None = None
    camera_width: int | None = None
    backend: str | None = None
    stitch: str | None = None
    json: str | None = None
    quiet: bool = False
    protocol: str = DEFAULT_PROTOCOL

    def __post_init__(self):
        from panodp_mjx.controllers.base import CONTROLLER_NAMES
        c = "EvalRun"
        _check_finite(self, c)
        _check(self.controller is not None, c, "controller",
               f"is required (--controller NAME, or controller: NAME in --config / --set); allowed: "
               f"{', '.join(CONTROLLER_NAMES)}")
        _check(self.controller in CONTROLLER_NAMES, c, "controller",
               f"unknown controller {self.controller!r}; allowed: {', '.join(CONTROLLER_NAMES)}")
        _check_scene_fields(self, c, EVAL_LAYOUTS)
        _check(self.speed is None or self.speed > 0, c, "speed", f"must be > 0 (m/s) or null, got {self.speed!r}")
        _check(_is_int(self.maps) and 1 <= self.maps <= MAX_MAPS, c, "maps",
               f"must be an integer in [1, {MAX_MAPS}], got {self.maps!r}")
        _check_episode_s(self, c)
        _check_policy_option_fields(self, c)
        self._policy_kwargs(name=lambda key: f"{c}.{key}:")
        _check(self.protocol in PROTOCOL_NAMES, c, "protocol",
               f"unknown protocol {self.protocol!r}; allowed: {', '.join(PROTOCOL_NAMES)}")
        for name in ("obstacles", "json", "checkpoint"):
            v = getattr(self, name)
            _check(v is None or (isinstance(v, str) and v != ""), c, name, f"must be a path or null, got {v!r}")
        for name in ("allow_outside_includes", "quiet"):
            v = getattr(self, name)
            _check(isinstance(v, bool), c, name, f"must be true or false, got {v!r}")

    def _policy_kwargs(self, name: Callable[[str], str] = lambda key: key) -> dict:
        from panodp_mjx.controllers.base import policy_kwargs
        options = {"checkpoint": self.checkpoint, "camera_width": self.camera_width, "backend": self.backend,
                   "stitch": self.stitch}
        return policy_kwargs(self.controller, options, name=name)

    def controller_kwargs(self) -> dict:
        """`controllers.make` keywords of the policy options that are set."""
        return self._policy_kwargs()


def evaluate_run(cfg: EvalRun, cache: RolloutCache | None = None) -> dict:
    """`evaluate` of the run `cfg` under its protocol (scene geometry on circle-swap maps, margin and episode rule).

    Returns `evaluate`'s result with the protocol added: "protocol" (its parameters) and config["protocol"] (its
    name).
    """
    protocol = get_protocol(cfg.protocol)
    result = evaluate(cfg.controller, n_agents=cfg.agents, density=cfg.density, speed=cfg.speed, maps=cfg.maps,
                      seed=cfg.seed, layout=cfg.layout,
                      obstacles_xml=mjcf_input.allow_outside(cfg.obstacles, cfg.allow_outside_includes),
                      controller_kwargs=cfg.controller_kwargs(), ev=protocol.eval_config(episode_s=cfg.episode_s),
                      dynamic_fraction=cfg.dynamic, progress=not cfg.quiet, cache=cache,
                      scene_overrides=protocol.scene_overrides() if cfg.layout == "circle-swap" else None)
    result["protocol"] = protocol.as_dict()
    result["config"]["protocol"] = protocol.name
    return result


def run(cfg: EvalRun) -> int:
    """`panodp eval`: evaluates `cfg`, prints its settings line and metrics table, writes cfg.json if set."""
    result = evaluate_run(cfg)
    print(f"protocol={cfg.protocol} controller={cfg.controller} layout={cfg.layout} N={cfg.agents} "
          f"rho={cfg.density} speed={'U[0.75,3.25]' if cfg.speed is None else cfg.speed} maps={cfg.maps} "
          f"seed={cfg.seed} device={result['config']['device']}")
    print(format_table(result))
    if cfg.json:
        os.makedirs(os.path.dirname(os.path.abspath(cfg.json)), exist_ok=True)
        write_json(result, cfg.json)
        print(f"wrote {cfg.json}")
    return 0


def format_table(result: dict) -> str:
    """A fixed-width text table of per-map and mean metrics (SR, arrival and success-with-arrival in %)."""
    head = (f"{'map':>5} {'SR %':>7} {'CR /s':>7} {'MFCT s':>8} {'arrive %':>9} {'SR+arr %':>9} {'speed':>7} "
            f"{'wall s':>7}")
    lines = [head, "-" * len(head)]

    def safe(r):
        return 100 * r.get("arrival_safe", float("nan"))
    for i, r in enumerate(result["maps"]):
        lines.append(f"{i:>5} {100 * r['sr']:7.1f} {r['cr']:7.3f} {r['mfct']:8.1f} {100 * r['arrival']:9.1f} "
                     f"{safe(r):9.1f} {r['speed']:7.2f} {r['wall_s']:7.1f}")
    m, s = result["mean"], result["std"]
    lines.append("-" * len(head))
    lines.append(f"{'mean':>5} {100 * m['sr']:7.1f} {m['cr']:7.3f} {m['mfct']:8.1f} {100 * m['arrival']:9.1f} "
                 f"{safe(m):9.1f} {m['speed']:7.2f}")
    lines.append(f"{'std':>5} {100 * s['sr']:7.1f} {s['cr']:7.3f} {s['mfct']:8.1f} {100 * s['arrival']:9.1f} "
                 f"{safe(s):9.1f} {s['speed']:7.2f}")
    causes = metrics.first_violation_counts(result["maps"])
    if causes and sum(causes):
        lines.append("first violations by what they hit, all maps: " + ", ".join(
            f"{c} {n}" for n, c in zip(causes, metrics.CAUSES[1:])))
    return "\n".join(lines)


def write_json(result: dict, path: str) -> None:
    """Strict JSON (non-finite numbers as null), written atomically."""
    jsonio.write_json(result, path)

"""Playground-style environments over the project's world: `make(name, **config)` -> `reset(rng)` / `step(state, a)`.

The interface is MuJoCo Playground's `MjxEnv` (which Brax's training wrappers accept) without importing it:
`reset(rng) -> State`, `step(state, action) -> State`, `State(data, obs, reward, done, metrics, info)`,
`observation_size`, `action_size`. One env is one world of N drones; the simulation is `env.reset`,
`env.observe` and `env.apply_action` (sensing, `mjx.step` dynamics, clearance and arrival metrics): no second
simulator. Both functions are pure, so `jax.jit` and `jax.vmap` (over a leading world axis) apply.

  data     `EpisodeData`: everything of the episode, so auto-reset wrappers that restore `data` and `obs` (Playground's
           `wrap_for_brax_training`) restart it whole: `data.sim` the world's `env.EnvState` (mjx.Data in
           `data.sim.d`, yaw, goals, drone parameters, status, metrics), the velocity history of l_v and, for
           train_worlds, the world's layout. `info` holds only the PRNG key (and what wrappers add).
  obs      {"panorama": (N, h, w) pooled preprocessed depth, "state": (N, 10) state vector} (yaw frame).
  action   (N, 3) commanded accelerations in each drone's yaw frame, m/s^2 without gravity (zero hovers), or the
           same flattened to (3 N,) as Brax's networks emit; or (N, 6) = a policy's action6 (the last three
           columns, its velocity estimate, enter the l_v_hat term).
  reward   scalar: minus the paper's weighted loss of this step (Eq. loss, terms averaged over the flying drones);
           every unweighted term is in metrics as l_v, l_v_hat, l_col, l_obj, l_acc, l_jrk.
  done     1.0 when every drone has arrived or is frozen (circle_swap) or the step limit is reached.

Names: "circle_swap" (the evaluation scene of `SceneConfig`, fixed map, colliding drones freeze) and
"train_worlds" (a fresh random training world per reset, as `training.py` samples them, no freezing).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Dict, Optional, Tuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from mujoco import mjx

from panodp_mjx.learn import losses, training
from panodp_mjx.policy import network as policy
from panodp_mjx.sim import dynamics, env as env_lib, layouts, observation, scene, train_worlds
from panodp_mjx.config import (DynamicsConfig, EvalConfig, PanoramaConfig, SceneConfig, SensorConfig, _check,
                               from_dict, to_dict)
from panodp_mjx.errors import ConfigError, InputError
from panodp_mjx.learn.losses import LossConfig

ENV_NAMES = ("circle_swap", "train_worlds")


@struct.dataclass
class EpisodeData:
    """The episode's evolving state: sim (env.EnvState), vel_hist (avg_window, N, 3) the last velocities (world
    frame, m/s; slot step % avg_window) of l_v's running mean, layout (train_worlds.TrainWorlds, train_worlds only)."""

    sim: env_lib.EnvState
    vel_hist: jax.Array
    layout: Any = None


@struct.dataclass
class State:
    """Playground's `mjx_env.State` layout (see the module docstring)."""

    data: EpisodeData
    obs: Dict[str, jax.Array]
    reward: jax.Array
    done: jax.Array
    metrics: Dict[str, jax.Array]
    info: Dict[str, Any]

    @property
    def pipeline_state(self) -> EpisodeData:
        """Brax's name for `data` (brax.envs.wrappers read and replace it): Brax's wrappers work without Playground."""
        return self.data


def _replace(self: State, **changes) -> State:
    """dataclasses.replace that also takes Brax's `pipeline_state` for `data`."""
    if "pipeline_state" in changes:
        changes["data"] = changes.pop("pipeline_state")
    return dataclasses.replace(self, **changes)


State.replace = _replace  # after the decorator, which installs its own replace


@dataclasses.dataclass(frozen=True)
class CircleSwapConfig:
    """circle_swap: the evaluation scene (`scene`: N, density, map seed), eval semantics (`eval`: fixed speed or
    U(dyn.max_speed_mps), arrive radius, margin, freezing, episode length), sensing, dynamics and loss weights.

    Attributes:
      episode_steps: control steps before done (None: the evaluation length of the scene's ring,
        scene.episode_length_s).
      noise: add the training noise to the panorama.
    """

    scene: SceneConfig = SceneConfig(layout="circle-swap", n_agents=8)
    sensor: SensorConfig = SensorConfig()
    pano: PanoramaConfig = PanoramaConfig()
    dyn: DynamicsConfig = DynamicsConfig()
    eval: EvalConfig = EvalConfig()
    loss: LossConfig = LossConfig()
    episode_steps: Optional[int] = None
    noise: bool = False

    def __post_init__(self):
        c = "CircleSwapConfig"
        _check(self.scene.layout == "circle-swap", c, "scene.layout", "must be 'circle-swap'")
        _check(self.sensor.n_cams > 1, c, "sensor", "needs several cameras (the observation is a panorama)")
        _check(self.episode_steps is None or self.episode_steps >= 1, c, "episode_steps", "must be >= 1 or None")


@dataclasses.dataclass(frozen=True)
class TrainWorldsConfig:
    """train_worlds: a random training world per reset (training.py's worlds: `scene` group sizes, densities,
    rotation), `drones_per_world` drone slots, `max_obstacles` sphere slots, safety margins U(margin_range).

    Attributes:
      horizon: control steps before done (training's T).
      noise: add the training noise to the panorama (training does).
    """

    drones_per_world: int = 8
    max_obstacles: int = 48
    horizon: int = 165
    margin_range: Tuple[float, float] = (0.1, 0.3)
    noise: bool = True
    scene: SceneConfig = SceneConfig(layout="train")
    sensor: SensorConfig = SensorConfig()
    pano: PanoramaConfig = PanoramaConfig()
    dyn: DynamicsConfig = DynamicsConfig()
    eval: EvalConfig = EvalConfig(freeze_on_collision=False)
    loss: LossConfig = LossConfig()

    def __post_init__(self):
        c = "TrainWorldsConfig"
        _check(self.scene.layout == "train", c, "scene.layout", "must be 'train'")
        _check(self.sensor.n_cams > 1, c, "sensor", "needs several cameras (the observation is a panorama)")
        _check(self.drones_per_world >= 1 and self.scene.train_group_size[1] <= self.drones_per_world, c,
               "drones_per_world", f"must be >= scene.train_group_size max ({self.scene.train_group_size[1]})")
        _check(self.max_obstacles >= 0, c, "max_obstacles", "must be >= 0")
        _check(self.horizon >= 1, c, "horizon", "must be >= 1")
        lo, hi = self.margin_range
        _check(0 <= lo <= hi, c, "margin_range", "need 0 <= min <= max")


def _ring_radius(start_w: np.ndarray) -> float:
    """Mean horizontal distance of the starts from their centroid (m), as panodp_mjx.studies.episode.ring_radius."""
    return float(np.mean(np.linalg.norm(start_w[:, :2] - start_w[:, :2].mean(0), axis=-1)))


class PanoDPEnv:
    """One world of N drones behind Playground's interface (build with `make`)."""

    def __init__(self, name: str, cfg, world, sim: env_lib.Env, episode_steps: int):
        self.name, self.cfg, self.world, self.sim = name, cfg, world, sim
        self.episode_steps = int(episode_steps)
        self._base_mx = mjx.put_model(world.model)
        self._window = cfg.loss.avg_window

    # -- sizes ---------------------------------------------------------------------------------------------------
    @property
    def n_drones(self) -> int:
        return self.sim.n

    @property
    def dt(self) -> float:
        """Control period (s)."""
        return self.cfg.dyn.ctrl_dt

    @property
    def action_shape(self) -> Tuple[int, int]:
        """(N, 3): one yaw-frame acceleration per drone."""
        return (self.n_drones, policy.ACCEL_DIM)

    @property
    def action_size(self) -> int:
        """Length of the flattened action (Brax / Playground convention): 3 N."""
        return int(np.prod(self.action_shape))

    @property
    def observation_size(self) -> Dict[str, Tuple[int, ...]]:
        """{"panorama": (N, h, w), "state": (N, 10)}, from jax.eval_shape of reset."""
        obs = jax.eval_shape(self.reset, jax.random.PRNGKey(0)).obs
        return {k: tuple(v.shape) for k, v in obs.items()}

    # -- episode model -----------------------------------------------------------------------------------------
    def _episode_model(self, data: EpisodeData) -> mjx.Model:
        mx = self._base_mx
        if data.layout is not None:
            mx = train_worlds.apply_train_world(mx, self.world.info, data.layout)
        return env_lib.episode_model(self.sim, mx, data.sim.params)

    def _start(self, rng: jax.Array) -> EpisodeData:
        """A new episode's data."""
        cfg, n = self.cfg, self.n_drones
        k_world, k_par, k_margin, k_reset = jax.random.split(rng, 4)
        if self.name == "circle_swap":
            _, sim = env_lib.start_episode(self.sim, self._base_mx, k_par, k_reset, v_max=cfg.eval.speed_mps)
            return EpisodeData(sim=sim, vel_hist=self._empty_hist())
        tw = train_worlds.sample_train_world(k_world, n, len(self.world.info.obstacle_geom), cfg.scene,
                                             cfg.dyn.max_speed_mps)
        mx_w = train_worlds.apply_train_world(self._base_mx, self.world.info, tw)
        margin = jax.random.uniform(k_margin, (n,), jnp.float32, *cfg.margin_range)
        _, sim = env_lib.start_episode(self.sim, mx_w, k_par, k_reset, v_max=tw.max_speed, goal_w=tw.goal_w,
                                       active=tw.active, margin=margin)
        return EpisodeData(sim=sim, vel_hist=self._empty_hist(), layout=tw)

    def _empty_hist(self) -> jax.Array:
        return jnp.zeros((self._window, self.n_drones, 3), jnp.float32)

    # -- interface ---------------------------------------------------------------------------------------------
    def reset(self, rng: jax.Array) -> State:
        """A new episode: drone parameters (and for train_worlds the world) drawn from `rng`."""
        rng, k_start, k_obs = jax.random.split(rng, 3)
        data = self._start(k_start)
        obs = env_lib.observe(self.sim, self._episode_model(data), data.sim, True, k_obs)
        zero = jnp.zeros((), jnp.float32)
        metrics = {**{f"l_{k}": zero for k in losses.TERMS}, "sr": zero + 1.0, "arrival": zero}
        return State(data=data, obs={"panorama": obs.panorama, "state": obs.state_vec}, reward=zero, done=zero,
                     metrics=metrics, info={"rng": rng})

    def _action(self, action: jax.Array) -> Tuple[jax.Array, Optional[jax.Array]]:
        """(accel_yaw (N, 3), vel_est_yaw (N, 3) or None) from any accepted action shape (checked at trace time)."""
        n = self.n_drones
        shape = tuple(action.shape)
        if shape == (3 * n,):
            return action.reshape(n, 3).astype(jnp.float32), None
        if shape == (n, 3):
            return action.astype(jnp.float32), None
        if shape == (n, 6):
            return action[:, :3].astype(jnp.float32), action[:, 3:].astype(jnp.float32)
        raise InputError(f"{self.name}.step: action must be ({n}, 3) yaw-frame accelerations (or ({3 * n},) "
                         f"flattened, or ({n}, 6) a policy's action6), got {shape}")

    def step(self, state: State, action: jax.Array) -> State:
        """One control period under `action` (see the module docstring); pure."""
        a_yaw, v_hat_yaw = self._action(jnp.asarray(action))
        ep = state.data
        sim = ep.sim
        rng, k_obs, k_dyn = jax.random.split(state.info["rng"], 3)
        mx = self._episode_model(ep)
        vel_yaw_before = observation.to_yaw(dynamics.pos_vel(mx, sim.d, self.sim.info)[1], sim.yaw)
        new, out = env_lib.apply_action(self.sim, mx, sim, observation.from_yaw(a_yaw, sim.yaw), k_dyn)
        hist = ep.vel_hist.at[sim.step % self._window].set(out.vel_w)
        v_bar = hist.sum(0) / jnp.minimum(sim.step + 1, self._window).astype(jnp.float32)
        terms = self._loss_terms(mx, sim, new, out, v_bar, vel_yaw_before, v_hat_yaw)
        w = self.cfg.loss.weights()
        reward = -sum(w[k] * terms[k] for k in losses.TERMS)
        obs = env_lib.observe(self.sim, mx, new, True, k_obs)
        count = jnp.maximum(jnp.sum(new.active), 1)
        metrics = {**{f"l_{k}": v for k, v in terms.items()},
                   "sr": 1.0 - jnp.sum(new.acc.ever_violated & new.active) / count,
                   "arrival": jnp.sum(new.arrived & new.active) / count}
        finished = jnp.all(new.arrived | new.frozen | ~new.active) if self.name == "circle_swap" else False
        done = (finished | (new.step >= self.episode_steps)).astype(jnp.float32)
        return State(data=ep.replace(sim=new, vel_hist=hist), obs={"panorama": obs.panorama, "state": obs.state_vec},
                     reward=reward, done=done, metrics=metrics, info={**state.info, "rng": rng})

    def _loss_terms(self, mx, sim, new, out, v_bar, vel_yaw, v_hat_yaw) -> Dict[str, jax.Array]:
        """The six terms of Eq. (loss) for this one step over the drones flying at its start (training.py's
        per-step quantities with T = 1; l_v_hat is 0 without a velocity estimate in the action)."""
        radius = self.sim.info.drone_radius
        d_drone, v_drone = training.nearest_drone_terms(out.pos_w, out.vel_w, radius, sim.active)
        d_obj, v_obj = training.nearest_obstacle_terms(self.sim, mx, new.d, out.pos_w, out.vel_w, radius)
        one = lambda x: x[None]
        inp = losses.LossInputs(
            vel_w=one(v_bar), vel_des_w=one(out.goal_vel_w), vel_yaw=one(vel_yaw),
            vel_est_yaw=one(vel_yaw if v_hat_yaw is None else v_hat_yaw), accel_w=one(out.accel_cmd_w),
            dist_drone=one(d_drone - sim.margin), v_app_drone=one(v_drone), dist_obj=one(d_obj - sim.margin),
            v_app_obj=one(v_obj), active=sim.active & ~sim.frozen, accel_prev_w=sim.prev_accel_w)
        cfg = self.cfg.loss
        terms = {"v": losses.term_v(inp, dataclasses.replace(cfg, avg_window=1)),  # v_bar is already averaged
                 "v_hat": losses.term_v_hat(inp), "col": losses.term_col(inp, cfg), "obj": losses.term_obj(inp),
                 "acc": losses.term_acc(inp), "jrk": losses.term_jrk(inp, self.dt)}
        terms["jrk"] = jnp.where(sim.step > 0, terms["jrk"], 0.0)  # no command before the first step
        return terms


def _overrides(cls, config: dict) -> dict:
    """`config` as plain data, a nested dict updating the default nested config (scene={"n_agents": 4} keeps the
    default scene's other fields) and a dataclass value replacing it."""
    defaults = {f.name: f.default for f in dataclasses.fields(cls)}
    out = {}
    for key, value in config.items():
        if dataclasses.is_dataclass(value):
            value = to_dict(value)
        elif isinstance(value, dict) and dataclasses.is_dataclass(defaults.get(key)):
            value = {**to_dict(defaults[key]), **value}
        out[key] = value
    return out


def make(name: str, **config) -> PanoDPEnv:
    """A Playground-style env by name.

    Args:
      name: "circle_swap" or "train_worlds".
      **config: fields of CircleSwapConfig / TrainWorldsConfig; a nested config as a dict of the fields to change
        (`scene={"n_agents": 16}`) or as a whole dataclass (`sensor=SensorConfig(width=32, height=32)`); unknown
        keys are refused by name.
    Raises:
      ConfigError: unknown name or key, or an invalid value.
    """
    if name not in ENV_NAMES:
        raise ConfigError(f"envs.make: unknown env {name!r}; names: {list(ENV_NAMES)}")
    if name == "circle_swap":
        cfg = from_dict(CircleSwapConfig, _overrides(CircleSwapConfig, config), where="envs.make('circle_swap')")
        world = layouts.make_scene(cfg.scene, cfg.dyn)
        sim = env_lib.Env.create(world, dyn=cfg.dyn, sensor=cfg.sensor, pano=cfg.pano, eval_cfg=cfg.eval,
                                 noise=cfg.noise)
        steps = cfg.episode_steps or max(1, math.ceil(
            scene.episode_length_s(max(_ring_radius(world.info.start_w), 1.0), cfg.eval, cfg.dyn) * cfg.dyn.ctrl_hz))
        return PanoDPEnv(name, cfg, world, sim, steps)
    cfg = from_dict(TrainWorldsConfig, _overrides(TrainWorldsConfig, config), where="envs.make('train_worlds')")
    world = train_worlds.train_template(n_drones=cfg.drones_per_world, max_obstacles=cfg.max_obstacles,
                                        dyn=cfg.dyn, drone_radius=cfg.scene.drone_radius_m)
    sim = env_lib.Env.create(world, dyn=cfg.dyn, sensor=cfg.sensor, pano=cfg.pano, eval_cfg=cfg.eval,
                             freeze_on_collision=False, noise=cfg.noise)
    return PanoDPEnv(name, cfg, world, sim, cfg.horizon)


__all__ = ["State", "EpisodeData", "PanoDPEnv", "CircleSwapConfig", "TrainWorldsConfig", "make", "ENV_NAMES"]

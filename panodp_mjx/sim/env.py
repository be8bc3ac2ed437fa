"""Pure reset / observe / step of one world of drones, the episode start, and jitted rollouts with lax.scan.

An `Env` holds only static things (world metadata, sensor tables, configs); everything that changes is in
`EnvState`. All functions take one world (drone axis N); vmap them for many worlds.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from mujoco import mjx

from panodp_mjx.sim import dynamics, metrics, observation, panorama, raycast, sensing
from panodp_mjx.config import DynamicsConfig, EvalConfig, PanoramaConfig, SensorConfig
from panodp_mjx.controllers.base import Controller, Observation, ObstacleState
from panodp_mjx.sim.world import World, WorldInfo


@struct.dataclass
class EnvState:
    """Everything that changes during an episode of one world (N drones).

    d: MJX data. yaw: (N,) heading (rad, CCW from world +x). goal_w: (N, 3). params: per-drone physics.
    wind_w: (N, 3) wind velocity. margin: (N,) safety margin (m). active: (N,) drone takes part (False =
    parked slot). frozen: (N,) stopped after a collision (eval). arrived: (N,) has reached its goal.
    step: control step index. acc: metric accumulator. prev_accel_w: last command (N, 3).
    """

    d: mjx.Data
    yaw: jax.Array
    goal_w: jax.Array
    params: dynamics.DroneParams
    wind_w: jax.Array
    margin: jax.Array
    active: jax.Array
    frozen: jax.Array
    arrived: jax.Array
    step: jax.Array
    acc: metrics.MetricAccumulator
    prev_accel_w: jax.Array


@struct.dataclass
class StepInfo:
    """Per-step outputs (N, ...) for losses, logs and rendering."""

    pos_w: jax.Array
    vel_w: jax.Array
    accel_cmd_w: jax.Array
    goal_vel_w: jax.Array
    clear_drone: jax.Array  # clearance to the nearest other drone (m)
    clear_obstacle: jax.Array  # clearance to the nearest obstacle or floor (m)
    violation: jax.Array
    frozen: jax.Array
    arrived: jax.Array
    yaw: jax.Array
    thrust_w: jax.Array  # lagged thrust acceleration (N, 3): with yaw it gives the attitude (rendering)


@dataclasses.dataclass(frozen=True, eq=False)
class Env:
    """Static description of one world type: metadata, sensor and panorama tables, configs.

    Attributes:
      info: world metadata (indices resolved at build time).
      dyn, sensor, pano, eval_cfg: configs. sensor None means no sensing (privileged controllers).
      sensed: ray-cast geometry tables (None without a sensor).
      stitcher: panorama tables (None without a sensor or for a single forward camera).
      obstacles: obstacle tables for clearance.
      failed_cams: cameras replaced by pano.failed_depth_m before stitching.
      freeze_on_collision: a colliding drone stops and stays an obstacle.
      noise: add the preprocessing noise (training) or not (evaluation).
      views: the policy image is the pooled camera views stacked along rows (concat_mlp,
        `panorama.views_input`) instead of the stitched panorama.
      gust: optional spatio-temporal wind field with a method `velocity(t, pos_w (N, 3)) -> (N, 3)` (m/s),
        added to the per-episode constant wind (e.g. panodp_mjx.sim.wind for the bamboo forest).
    """

    info: WorldInfo
    dyn: DynamicsConfig
    sensor: SensorConfig | None
    pano: PanoramaConfig
    eval_cfg: EvalConfig
    sensed: Any
    stitcher: Any
    obstacles: metrics.ObstacleGeoms
    failed_cams: tuple = ()
    freeze_on_collision: bool = True
    noise: bool = False
    gust: Any = None
    views: bool = False

    @classmethod
    def create(cls, world: World, dyn: DynamicsConfig = DynamicsConfig(), sensor: SensorConfig | None = None,
               pano: PanoramaConfig = PanoramaConfig(), eval_cfg: EvalConfig = EvalConfig(),
               failed_cams: tuple = (), freeze_on_collision: bool | None = None, noise: bool = False,
               gust: Any = None, views: bool = False) -> "Env":
        sensed = stitcher = None
        if sensor is not None:
            sensed = raycast.SensedGeoms.from_model(world.model, world.info, sensor)
            if sensor.n_cams > 1:
                stitcher = panorama.Stitcher.create(sensor, pano)
        return cls(info=world.info, dyn=dyn, sensor=sensor, pano=pano, eval_cfg=eval_cfg, sensed=sensed,
                   stitcher=stitcher, obstacles=metrics.ObstacleGeoms.create(world.model, world.info),
                   failed_cams=tuple(failed_cams),
                   freeze_on_collision=eval_cfg.freeze_on_collision if freeze_on_collision is None
                   else freeze_on_collision, noise=noise, gust=gust,
                   views=bool(views) and sensor is not None and sensor.n_cams > 1)

    @property
    def n(self) -> int:
        return self.info.n_drones


def shareable_model(mx: mjx.Model) -> mjx.Model:
    """`mx` with the static (host-side, hashed-by-jit) fields that differ between maps of one layout made equal.

    MJX keeps `names` and `geom_rbound_hfield` as static NumPy data, so two maps that differ only in obstacle
    positions would otherwise compile twice. Rollouts read neither (names are looked up on the host MjModel; there
    are no height fields), so they are blanked and jit reuses one compile across such maps (see
    panodp_mjx.studies.episode.RolloutCache).
    """
    impl = mx._impl
    if hasattr(impl, "geom_rbound_hfield"):
        impl = impl.replace(geom_rbound_hfield=np.zeros_like(np.asarray(impl.geom_rbound_hfield)))
    return mx.replace(names=b"", _impl=impl)


def episode_model(env: Env, mx: mjx.Model, params: dynamics.DroneParams) -> mjx.Model:
    """The per-episode model: drone parameters written into the base model."""
    return dynamics.apply_params(mx, env.info, params)


def reset(env: Env, mx: mjx.Model, rng: jax.Array, params: dynamics.DroneParams, goal_w: jax.Array | None = None,
          active: jax.Array | None = None, margin: jax.Array | None = None) -> EnvState:
    """Initial state of an episode. `mx` must already be the episode model (see episode_model).

    Args:
      env: static env. mx: episode model. rng: key for wind. params: drone parameters.
      goal_w: (N, 3) goals (default: the world's). active: (N,) (default all). margin: (N,) (default
        eval_cfg.margin_m).
    """
    n = env.n
    goal_w = jnp.asarray(env.info.goal_w, jnp.float32) if goal_w is None else goal_w
    active = jnp.ones((n,), bool) if active is None else active
    margin = jnp.full((n,), env.eval_cfg.margin_m, jnp.float32) if margin is None else margin
    wind = jax.random.normal(rng, (3,)) * jnp.asarray(env.dyn.wind_std_mps, jnp.float32)
    d = dynamics.init_data(mx, env.info, env.dyn)
    pos, _ = dynamics.pos_vel(mx, d, env.info)
    delta = goal_w - pos
    yaw = jnp.arctan2(delta[:, 1], delta[:, 0])
    return EnvState(d=d, yaw=yaw, goal_w=goal_w, params=params, wind_w=jnp.broadcast_to(wind, (n, 3)),
                    margin=margin, active=active, frozen=~active, arrived=jnp.zeros((n,), bool),
                    step=jnp.zeros((), jnp.int32), acc=metrics.MetricAccumulator.init(n, active),
                    prev_accel_w=jnp.zeros((n, 3), jnp.float32))


def start_episode(env: Env, mx: mjx.Model, k_params: jax.Array, k_reset: jax.Array,
                  v_max: float | jax.Array | None = None, goal_w: jax.Array | None = None,
                  active: jax.Array | None = None, margin: jax.Array | None = None) -> tuple[mjx.Model, EnvState]:
    """The start of every episode (evaluation, studies, training, envs): drone parameters drawn, written into the
    model, and the initial state.

    Args:
      env: static env. mx: the world's model before drone parameters (e.g. a training world written into the
        template). k_params: key of `dynamics.sample_params`. k_reset: key of `reset` (wind).
      v_max: every drone's speed (scalar or (N,)), or None to draw it per drone from env.dyn.max_speed_mps.
      goal_w, active, margin: as in `reset` (defaults: the world's goals, all drones, eval_cfg.margin_m).
    Returns:
      (episode model, initial state).
    """
    params = dynamics.sample_params(k_params, env.dyn, env.n, v_max=v_max)
    mx = episode_model(env, mx, params)
    return mx, reset(env, mx, k_reset, params, goal_w=goal_w, active=active, margin=margin)


def start_rollout(env: Env, mx: mjx.Model, controller: Controller, key: jax.Array,
                  v_max: float | jax.Array | None = None, goal_w: jax.Array | None = None,
                  active: jax.Array | None = None) -> tuple[mjx.Model, EnvState, Any, jax.Array]:
    """A controller's episode from one key, split into (parameters, reset, controller, rollout) in that order.

    Returns (episode model, initial state, controller carry, key for `make_rollout`'s function); `start_episode`
    documents the other arguments.
    """
    k_par, k_reset, k_ctrl, k_run = jax.random.split(key, 4)
    mx, state = start_episode(env, mx, k_par, k_reset, v_max=v_max, goal_w=goal_w, active=active)
    return mx, state, controller.init(env.n, k_ctrl), k_run


def _obstacle_state(env: Env, mx: mjx.Model, d: mjx.Data, t: jax.Array) -> ObstacleState:
    ids = env.info.obstacle_geom
    if ids.size == 0:
        z = jnp.zeros((0, 3), jnp.float32)
        return ObstacleState(pos_w=z, vel_w=z, radius=jnp.zeros((0,), jnp.float32))
    pos = d.geom_xpos[ids]
    vel = jnp.zeros_like(pos)
    mocap = env.info.obstacle_mocap
    if env.info.mocap_motion.shape[0]:
        mv = _mocap_velocity(env.info, t)
        vel = jnp.where((mocap >= 0)[:, None], mv[np.maximum(mocap, 0)], 0.0)
    return ObstacleState(pos_w=pos, vel_w=vel, radius=metrics.bounding_radius(env.obstacles, mx))


def _mocap_position(info: WorldInfo, t: jax.Array) -> jax.Array:
    m = jnp.asarray(info.mocap_motion, jnp.float32)
    phase = 2 * jnp.pi * m[:, 3] * t + m[:, 4]
    return jnp.asarray(info.mocap_center, jnp.float32) + m[:, :3] * jnp.sin(phase)[:, None]


def _mocap_velocity(info: WorldInfo, t: jax.Array) -> jax.Array:
    m = jnp.asarray(info.mocap_motion, jnp.float32)
    w = 2 * jnp.pi * m[:, 3]
    return m[:, :3] * (w * jnp.cos(w * t + m[:, 4]))[:, None]


def sense(env: Env, mx: mjx.Model, state: EnvState, rng: jax.Array | None = None) -> tuple[jax.Array, jax.Array]:
    """Depth images (N, C, H0, W0) and the policy image (pooled panorama, forward image or stacked views),
    stop-gradiented."""
    pos, _ = dynamics.pos_vel(mx, state.d, env.info)
    rot = observation.attitude(dynamics.thrust_w(state.d, env.info), state.yaw)
    with jax.named_scope("sensing"):
        depth = sensing.sense_depth(env.sensed, mx, state.d, pos, rot, env.sensor)
    depth = jax.lax.stop_gradient(depth)
    if env.failed_cams:
        failed = np.zeros(env.sensor.n_cams, bool)
        failed[list(env.failed_cams)] = True
        depth = panorama.fail_cameras(depth, failed, env.pano.failed_depth_m)
    key = rng if env.noise else None
    with jax.named_scope("stitch"):
        if env.views:
            image = panorama.views_input(depth, env.pano, key)
        elif env.stitcher is None:
            image = panorama.forward_input(depth, env.pano, key)
        else:
            image = panorama.panorama_input(env.stitcher, depth, env.pano, key)
    return depth, jax.lax.stop_gradient(image)


def observe(env: Env, mx: mjx.Model, state: EnvState, need_image: bool, rng: jax.Array | None = None,
            keep_depth: bool = False) -> Observation:
    """The Observation of every drone at the current state."""
    d = state.d
    pos, vel = dynamics.pos_vel(mx, d, env.info)
    rot = observation.attitude(dynamics.thrust_w(d, env.info), state.yaw)
    cmd = observation.goal_command_w(pos, state.goal_w, state.params.v_max)
    # The violation margin is also the policies' margin input, unless the evaluation sets another input value.
    m_in = state.margin if env.eval_cfg.input_margin_m is None else jnp.full_like(state.margin,
                                                                                  env.eval_cfg.input_margin_m)
    svec = observation.state_vector(vel, cmd, rot, state.yaw, m_in)
    t = state.step.astype(jnp.float32) * env.dyn.ctrl_dt
    depth = image = None
    if need_image:
        depth, image = sense(env, mx, state, rng)
    return Observation(state_vec=svec, yaw=state.yaw, pos_w=pos, vel_w=vel, goal_w=state.goal_w,
                       v_max=state.params.v_max, radius=jnp.full((env.n,), env.info.drone_radius, jnp.float32),
                       active=state.active & ~state.frozen, obstacles=_obstacle_state(env, mx, d, t), t=t,
                       panorama=image, depth=depth if keep_depth else None)


def _steer_yaw(yaw: jax.Array, pos: jax.Array, goal: jax.Array, max_step: float) -> jax.Array:
    delta = goal - pos
    target = jnp.arctan2(delta[:, 1], delta[:, 0])
    err = jnp.angle(jnp.exp(1j * (target - yaw)))
    near = jnp.linalg.norm(delta[:, :2], axis=-1) < 0.5
    return yaw + jnp.where(near, 0.0, jnp.clip(err, -max_step, max_step))


def apply_action(env: Env, mx: mjx.Model, state: EnvState, accel_w: jax.Array, rng: jax.Array
                 ) -> tuple[EnvState, StepInfo]:
    """Advances the world by one control period under world-frame acceleration commands (N, 3)."""
    info, dyn = env.info, env.dyn
    d = state.d
    pos0, vel0 = dynamics.pos_vel(mx, d, info)
    stopped = state.frozen
    accel_w = jnp.where(stopped[:, None], 0.0, accel_w)
    t_next = (state.step + 1).astype(jnp.float32) * dyn.ctrl_dt
    if info.mocap_motion.shape[0]:
        d = d.replace(mocap_pos=_mocap_position(info, t_next))
    noise = jax.random.normal(rng, (env.n, 3)) * dyn.disturbance_std_mps2
    wind = state.wind_w if env.gust is None else state.wind_w + env.gust.velocity(t_next, pos0)
    d = dynamics.control_step(mx, d, info, dyn, accel_w, wind, noise, state.params.drag)
    # Frozen drones (collided in evaluation, or parked slots) hold position, hover thrust, zero velocity.
    hold = stopped[:, None]
    qpos = d.qpos.at[info.qpos_adr].set(jnp.where(hold, state.d.qpos[info.qpos_adr], d.qpos[info.qpos_adr]))
    qvel = d.qvel.at[info.dof_adr].set(jnp.where(hold, 0.0, d.qvel[info.dof_adr]))
    hover = jnp.zeros((env.n, 3)).at[:, 2].set(dyn.gravity_mps2)
    act = d.act.at[info.actuator].set(jnp.where(hold, hover, d.act[info.actuator]))
    d = d.replace(qpos=qpos, qvel=qvel, act=act)
    if env.freeze_on_collision:
        d = mjx.kinematics(mx, d)

    pos, vel = dynamics.pos_vel(mx, d, info)
    c = metrics.clearance_terms(env.obstacles, mx, d, pos, info.drone_radius, state.active)
    c_drone, c_obs = c.drone, jnp.minimum(c.obstacle, c.floor)
    violation = (jnp.minimum(c_drone, c_obs) < state.margin) & state.active
    flying = state.active & ~state.frozen & ~state.arrived
    dist_goal = jnp.linalg.norm(pos - state.goal_w, axis=-1)
    arrived = state.arrived | ((dist_goal < env.eval_cfg.arrive_radius_m) & state.active & ~state.frozen)
    frozen = state.frozen | (violation if env.freeze_on_collision else False)
    speed = jnp.linalg.norm(vel, axis=-1)
    acc = metrics.MetricAccumulator.update(state.acc, violation, arrived, speed, t_next, flying,
                                         freeze=env.freeze_on_collision, cause=metrics.violation_cause(c))
    yaw = _steer_yaw(state.yaw, pos, state.goal_w, dyn.yaw_rate_radps * dyn.ctrl_dt)
    new = state.replace(d=d, yaw=yaw, frozen=frozen, arrived=arrived, step=state.step + 1, acc=acc,
                        prev_accel_w=accel_w)
    goal_vel = observation.goal_command_w(pos0, state.goal_w, state.params.v_max)
    out = StepInfo(pos_w=pos, vel_w=vel, accel_cmd_w=accel_w, goal_vel_w=goal_vel, clear_drone=c_drone,
                   clear_obstacle=c_obs, violation=violation, frozen=frozen, arrived=arrived, yaw=yaw,
                   thrust_w=dynamics.thrust_w(d, info))
    return new, out


def step(env: Env, mx: mjx.Model, controller: Controller, state: EnvState, carry: Any, rng: jax.Array):
    """observe → controller → apply_action. Returns (state, carry, StepInfo)."""
    k_obs, k_act, k_dyn = jax.random.split(rng, 3)
    obs = observe(env, mx, state, controller.needs_panorama, k_obs)
    carry, accel_w = controller.act(carry, obs, k_act)
    state, out = apply_action(env, mx, state, accel_w, k_dyn)
    return state, carry, out


def make_rollout(env: Env, controller: Controller, n_steps: int, record: bool = True) -> Callable:
    """A jitted function (mx, state, carry, rng, limit) -> (state, carry, StepInfo stacked over n_steps or None).

    Steps at or beyond `limit` (a traced int: the episode length) leave state and carry unchanged, so one compiled
    chunk length serves any episode length exactly.
    """

    @jax.jit
    def run(mx, state, carry, rng, limit=jnp.iinfo(jnp.int32).max):
        def body(c, key):
            state, carry = c
            new_state, new_carry, out = step(env, mx, controller, state, carry, key)
            live = state.step < limit
            keep = lambda a, b: jax.tree_util.tree_map(lambda x, y: jnp.where(live, x, y), a, b)
            return (keep(new_state, state), keep(new_carry, carry)), (out if record else None)

        keys = jax.random.split(rng, n_steps)
        (state, carry), outs = jax.lax.scan(body, (state, carry), keys)
        return state, carry, outs

    return run

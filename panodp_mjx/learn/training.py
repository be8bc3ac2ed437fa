"""Differentiable-physics training step: batched random worlds, policy rollout through mjx.step, loss, AdamW.

`make_trainer(tc)` returns a `Trainer` whose `step(ts, key)` is one jitted iteration: sample W fresh training
worlds (pure JAX), write them into a batched mjx.Model, roll the shared policy out for T control steps in every
world (observation → encoder → action → mjx.step → next state) with per-step gradient decay, evaluate the six
loss terms, and apply one AdamW update (skipped, and counted, when the loss or a gradient is not finite).
Worlds are sharded over all visible devices with jax.sharding (parameters replicated).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct
from jax.ad_checkpoint import checkpoint_name
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P
from mujoco import mjx

from panodp_mjx.learn import losses
from panodp_mjx.policy import network as policy
from panodp_mjx.sim import dynamics, env as env_lib, metrics, observation, train_worlds
from panodp_mjx.config import (DynamicsConfig, PanoramaConfig, SceneConfig, SensorConfig, _check)
from panodp_mjx.learn.losses import LossConfig
from panodp_mjx.sim.norms import safe_norm


REMAT_MODES = ("step", "policy")  # TrainConfig.remat


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Everything one training run needs (YAML files in train/configs map onto it).

    Attributes:
      name: run name. variant: policy variant (panodp, dpd, no_gru, no_circular, concat_mlp).
      batch_drones: B, drones per iteration (= worlds × drones_per_world).
      drones_per_world: drone slots per world; each world activates U{scene.train_group_size} of them.
      horizon: T control steps per rollout. iters: total iterations (cosine schedule length).
      lr, lr_final: AdamW learning rate, cosine-annealed from lr to lr_final. weight_decay: AdamW decay.
      grad_clip: global-norm clip (0 = off). grad_decay: gamma_g; per simulated second if
        grad_decay_per_second (DPD), else per control step.
      margin_range: per-drone safety margin U(min, max) (m).
      max_obstacles: sphere slots per training world. seed: run seed.
      scene: training-world geometry (layout 'train'; group sizes, densities, psi_max = train_yaw_max_rad).
      dpd_layout: CNN layout of variant dpd (policy.DPD_LAYOUTS: "reference" or "pano_strides").
      conv_dtype: operand type of the policy's convolutions (policy.CONV_DTYPES: "float32" or "bfloat16", the
        latter accumulating in float32; PolicyConfig.conv_dtype).
      remat: what the backward pass recomputes (REMAT_MODES): "step" recomputes each control step from its
        carry (physics included; only the policy image is stored), "policy" recomputes only the policy network
        and stores the physics' intermediates (more memory, no second physics forward pass).
      checkpoint_every: iterations between checkpoints (0 = by time only). checkpoint_minutes: wall minutes
        between checkpoints (whichever comes first; one more at the end). log_every: iterations between log lines.
    """

    name: str = "panodp"
    variant: str = "panodp"
    batch_drones: int = 1024
    drones_per_world: int = 8
    horizon: int = 165
    iters: int = 50000
    lr: float = 1e-3
    lr_final: float = 1e-5
    weight_decay: float = 1e-4
    grad_clip: float = 1.0
    grad_decay: float = 0.4
    grad_decay_per_second: bool = True
    margin_range: tuple = (0.1, 0.3)
    max_obstacles: int = 48
    seed: int = 0
    dpd_layout: str = "reference"
    conv_dtype: str = "float32"
    remat: str = "step"
    checkpoint_every: int = 100
    checkpoint_minutes: float = 5.0
    log_every: int = 10
    scene: SceneConfig = SceneConfig(layout="train")
    sensor: SensorConfig = SensorConfig()
    pano: PanoramaConfig = PanoramaConfig()
    dyn: DynamicsConfig = DynamicsConfig()
    loss: LossConfig = LossConfig()

    @property
    def n_worlds(self) -> int:
        return self.batch_drones // self.drones_per_world

    def __post_init__(self):
        c = "TrainConfig"
        _check(self.variant in policy.VARIANTS, c, "variant", f"{self.variant!r} not in {policy.VARIANTS}")
        _check(self.batch_drones >= 1 and self.batch_drones % self.drones_per_world == 0, c, "batch_drones",
               f"must be a positive multiple of drones_per_world={self.drones_per_world}, got {self.batch_drones}")
        _check(self.scene.layout == "train", c, "scene.layout", "must be 'train'")
        _check(self.scene.train_group_size[1] <= self.drones_per_world, c, "scene.train_group_size",
               f"max group size must be <= drones_per_world={self.drones_per_world}")
        _check(self.horizon >= 1, c, "horizon", "must be >= 1")
        _check(self.iters >= 1, c, "iters", "must be >= 1")
        _check(self.checkpoint_every >= 0, c, "checkpoint_every", f"must be >= 0 (0 = by time only), got "
               f"{self.checkpoint_every}")
        _check(self.checkpoint_minutes > 0, c, "checkpoint_minutes", f"must be > 0, got {self.checkpoint_minutes}")
        _check(self.log_every >= 1, c, "log_every", f"must be >= 1, got {self.log_every}")
        _check(self.lr > 0 and 0 <= self.lr_final <= self.lr, c, "lr/lr_final", "need 0 <= lr_final <= lr, lr > 0")
        _check(self.grad_clip >= 0, c, "grad_clip", "must be >= 0")
        _check(0 < self.grad_decay <= 1, c, "grad_decay", "must lie in (0, 1]")
        lo, hi = self.margin_range
        _check(0 <= lo <= hi, c, "margin_range", "need 0 <= min <= max")
        _check(self.dpd_layout in policy.DPD_LAYOUTS, c, "dpd_layout",
               f"{self.dpd_layout!r} not in {sorted(policy.DPD_LAYOUTS)}")
        _check(self.conv_dtype in policy.CONV_DTYPES, c, "conv_dtype",
               f"{self.conv_dtype!r} not in {policy.CONV_DTYPES}")
        _check(self.remat in REMAT_MODES, c, "remat", f"{self.remat!r} not in {REMAT_MODES}")
        _check((self.variant == "dpd") == (self.sensor.n_cams == 1), c, "sensor",
               "dpd needs one forward camera (sensor.cam_yaws_deg: [0.0]); panoramic variants need several")

    @property
    def step_decay(self) -> float:
        """Gradient-decay factor applied once per control step."""
        return self.grad_decay ** self.dyn.ctrl_dt if self.grad_decay_per_second else self.grad_decay


@struct.dataclass
class TrainState:
    """What a checkpoint holds: parameters, optimizer state, iteration, RNG, skipped-step count."""

    params: Any
    opt_state: Any
    step: jax.Array
    rng: jax.Array
    skipped: jax.Array


@dataclasses.dataclass(frozen=True, eq=False)
class Trainer:
    """Static pieces of a run and its jitted step."""

    tc: TrainConfig
    pcfg: policy.PolicyConfig
    env: env_lib.Env
    template: Any  # World
    optimizer: optax.GradientTransformation
    mesh: Mesh
    step: Any  # jitted (TrainState) -> (TrainState, dict)
    loss: Any  # jitted (params, key) -> (total loss, aux dict), no update: for evaluation on fixed worlds

    def init_state(self) -> TrainState:
        rng = jax.random.PRNGKey(self.tc.seed)
        k_param, rng = jax.random.split(rng)
        params = policy.init_params(self.pcfg, k_param)
        ts = TrainState(params=params, opt_state=self.optimizer.init(params), step=jnp.zeros((), jnp.int32),
                        rng=rng, skipped=jnp.zeros((), jnp.int32))
        return jax.device_put(ts, NamedSharding(self.mesh, P()))


def lr_schedule(tc: TrainConfig) -> optax.Schedule:
    """Learning rate against the number of applied updates: cosine from tc.lr to tc.lr_final over tc.iters."""
    return optax.cosine_decay_schedule(tc.lr, tc.iters, alpha=tc.lr_final / tc.lr)


def make_optimizer(tc: TrainConfig) -> optax.GradientTransformation:
    sched = lr_schedule(tc)
    parts = [optax.clip_by_global_norm(tc.grad_clip)] if tc.grad_clip > 0 else []
    return optax.chain(*parts, optax.adamw(sched, weight_decay=tc.weight_decay))


def at_schedule_step(opt_state, n: int):
    """opt_state with the learning-rate schedule's counter set to n (Adam's own counter and moments untouched):
    a fresh optimizer that continues a schedule at iteration n (trainer.run continue_schedule)."""
    is_sched = lambda s: isinstance(s, optax.ScaleByScheduleState)
    fix = lambda s: s._replace(count=jnp.full_like(s.count, n)) if is_sched(s) else s
    return jax.tree_util.tree_map(fix, opt_state, is_leaf=is_sched)


def nearest_drone_terms(pos_w, vel_w, radius, active):
    """(clearance to the nearest active other drone, approach speed toward it), (N,) each; differentiable."""
    n = pos_w.shape[0]
    rel = pos_w[None, :, :] - pos_w[:, None, :]  # j - i
    dist = safe_norm(rel) - 2.0 * radius
    mask = active[None, :] & ~jnp.eye(n, dtype=bool)
    dist = jnp.where(mask, dist, jnp.inf)
    j = jnp.argmin(jax.lax.stop_gradient(dist), axis=1)
    idx = jnp.arange(n)
    c = dist[idx, j]
    u = rel[idx, j] / jnp.maximum(safe_norm(rel[idx, j])[:, None], 1e-6)
    closing = -jnp.sum((vel_w[j] - vel_w) * u, axis=-1)  # > 0 when approaching
    has = jnp.isfinite(c)
    return jnp.where(has, c, 100.0), jnp.where(has, jax.nn.relu(closing), 0.0)


def nearest_obstacle_terms(env: env_lib.Env, mx, d, pos_w, vel_w, radius):
    """(clearance to the nearest obstacle or the floor, approach speed toward it), (N,) each."""
    floor_c = metrics.floor_distance(pos_w) - radius
    floor_v = jax.nn.relu(-vel_w[:, 2])
    if env.info.obstacle_geom.size == 0:
        return floor_c, floor_v
    dist, normal = metrics.obstacle_distance_and_normal(env.obstacles, mx, d, pos_w)
    c = dist - radius
    v = jax.nn.relu(-jnp.sum(vel_w * jax.lax.stop_gradient(normal), axis=-1))
    use_floor = floor_c < c
    return jnp.where(use_floor, floor_c, c), jnp.where(use_floor, floor_v, v)


def _world_rollout(tr_static, params, mx_w, tw, key):
    """One world's T-step rollout under the policy; returns per-step loss inputs (T, n, ...) and altitude.

    The episode starts as every other does (env.start_episode); the loop is its own scan, not env.make_rollout,
    because training needs what a Controller step does not give: the policy's velocity estimate and the
    observation for the loss inputs of every step, the gradient decay of the carried state, and the remat
    policies (TrainConfig.remat) around the step.
    """
    tc, pcfg, env = tr_static
    info = env.info
    n = info.n_drones
    k_par, k_margin, k_reset, k_roll = jax.random.split(key, 4)
    margin = jax.random.uniform(k_margin, (n,), jnp.float32, *tc.margin_range)
    mx_e, state = env_lib.start_episode(env, mx_w, k_par, k_reset, v_max=tw.max_speed, goal_w=tw.goal_w,
                                        active=tw.active, margin=margin)
    h = policy.initial_carry(pcfg, n)
    radius = info.drone_radius
    decay = tc.step_decay
    apply_policy = lambda p, h, im, sv: policy.apply(p, pcfg, h, im, sv)
    if tc.remat == "policy":  # the backward pass recomputes the network only; physics residuals are stored
        apply_policy = jax.checkpoint(apply_policy)

    def body(carry, k):
        state, h = carry
        k_obs, k_dyn = jax.random.split(k)
        # named scopes: the parts of a profiler trace (bench/bench_train.py --trace)
        with jax.named_scope("observe"):
            obs = env_lib.observe(env, mx_e, state, True, k_obs)
        image = checkpoint_name(obs.panorama, "policy_image")
        with jax.named_scope("policy"):
            h, a_yaw, v_hat_yaw = apply_policy(params, h, image, obs.state_vec)
        a_w = observation.from_yaw(a_yaw, state.yaw)
        with jax.named_scope("physics"):
            state, out = env_lib.apply_action(env, mx_e, state, a_w, k_dyn)
        state = state.replace(d=dynamics.decay_gradient(state.d, decay))
        with jax.named_scope("clearance"):
            d_drone, v_drone = nearest_drone_terms(out.pos_w, out.vel_w, radius, state.active)
            d_obj, v_obj = nearest_obstacle_terms(env, mx_e, state.d, out.pos_w, out.vel_w, radius)
        per = dict(vel_w=out.vel_w, vel_des_w=out.goal_vel_w, vel_yaw=observation.to_yaw(obs.vel_w, obs.yaw),
                   vel_est_yaw=v_hat_yaw, accel_w=a_w, dist_drone=d_drone - state.margin, v_app_drone=v_drone,
                   dist_obj=d_obj - state.margin, v_app_obj=v_obj, altitude=out.pos_w[:, 2])
        return (state, h), per

    if tc.remat == "step":  # the backward pass recomputes each step from its carry, keeping the policy image
        body = jax.checkpoint(body, policy=jax.checkpoint_policies.save_only_these_names("policy_image"))
    _, per = jax.lax.scan(body, (state, h), jax.random.split(k_roll, tc.horizon))
    return per, tw.active


def _merge_worlds(x):
    """(W, T, n, ...) -> (T, W*n, ...)."""
    x = jnp.swapaxes(x, 0, 1)
    return x.reshape((x.shape[0], x.shape[1] * x.shape[2]) + x.shape[3:])


def make_trainer(tc: TrainConfig, devices=None) -> Trainer:
    """Builds the template world, env, policy config, optimizer, device mesh and the jitted step."""
    devices = list(devices or jax.devices())
    if tc.n_worlds % len(devices):
        raise ValueError(f"TrainConfig.batch_drones: {tc.n_worlds} worlds do not split over {len(devices)} devices")
    mesh = Mesh(np.array(devices), ("data",))
    template = train_worlds.train_template(n_drones=tc.drones_per_world, max_obstacles=tc.max_obstacles,
                                           dyn=tc.dyn, drone_radius=tc.scene.drone_radius_m)
    pcfg = policy.policy_config(tc.variant, pano=tc.pano, sensor=tc.sensor, dpd_layout=tc.dpd_layout,
                                conv_dtype=tc.conv_dtype)
    env = env_lib.Env.create(template, dyn=tc.dyn, sensor=tc.sensor, pano=tc.pano, freeze_on_collision=False,
                             noise=True, views=pcfg.image_input == "views")
    optimizer = make_optimizer(tc)
    base_mx = mjx.put_model(template.model)
    static = (tc, pcfg, env)
    world_sharding = NamedSharding(mesh, P("data"))
    replicated = NamedSharding(mesh, P())

    def loss_fn(params, key):
        k_world, k_roll = jax.random.split(key)
        tw = train_worlds.sample_train_worlds(k_world, template.info, tc.n_worlds, tc.scene, tc.dyn.max_speed_mps)
        tw = jax.lax.with_sharding_constraint(tw, world_sharding)
        mxs = jax.vmap(train_worlds.apply_train_world, in_axes=(None, None, 0))(base_mx, template.info, tw)
        keys = jax.lax.with_sharding_constraint(jax.random.split(k_roll, tc.n_worlds), world_sharding)
        per, active = jax.vmap(lambda m, w, k: _world_rollout(static, params, m, w, k))(mxs, tw, keys)
        per = jax.tree_util.tree_map(_merge_worlds, per)
        active = active.reshape(-1)
        altitude = per.pop("altitude")
        inp = losses.LossInputs(active=active, **per)
        with jax.named_scope("losses"):
            total, terms = losses.total_loss(inp, tc.loss, tc.dyn.ctrl_dt)
            table = losses.table_metrics(inp, altitude, tc.loss, tc.dyn.ctrl_dt,
                                         altitude_ref=0.5 * sum(tc.scene.train_altitude_m))
        return total, {"terms": terms, "table": table}

    def train_step(ts: TrainState):
        rng, key = jax.random.split(ts.rng)
        (loss, aux), grads = jax.value_and_grad(loss_fn, has_aux=True)(ts.params, key)
        gnorm = optax.tree.norm(grads)
        finite = jnp.isfinite(loss) & jnp.isfinite(gnorm)
        with jax.named_scope("optimizer"):
            updates, opt_state = optimizer.update(grads, ts.opt_state, ts.params)
            new_params = optax.apply_updates(ts.params, updates)
        keep = lambda new, old: jax.tree_util.tree_map(lambda a, b: jnp.where(finite, a, b), new, old)
        ts = TrainState(params=keep(new_params, ts.params), opt_state=keep(opt_state, ts.opt_state),
                        step=ts.step + 1, rng=rng, skipped=ts.skipped + (~finite).astype(jnp.int32))
        log = {"loss": loss, "grad_norm": gnorm, "finite": finite, **{f"l_{k}": v for k, v in aux["terms"].items()},
               **aux["table"]}
        return ts, log

    step = jax.jit(train_step, in_shardings=(replicated,), out_shardings=(replicated, replicated), donate_argnums=0)
    return Trainer(tc=tc, pcfg=pcfg, env=env, template=template, optimizer=optimizer, mesh=mesh, step=step,
                   loss=jax.jit(loss_fn))

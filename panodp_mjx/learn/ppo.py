"""`panodp train --algo ppo`: Brax PPO (`brax.training.agents.ppo.train`) on the Playground-style env (envs.py).

The network shares the PanoDP encoder (`policy.PanoPolicy`, no copy): the actor is `PanoPolicy` of the `no_gru`
variant (circular CNN + state embedding + a dense layer in place of the GRU: feed-forward, since Brax's PPO has no
recurrent state) applied to every drone with shared weights (decentralised: a drone's action depends on its own
panorama and state only); its six outputs per drone are read as three means and three scale parameters of a
tanh-squashed Gaussian (Brax's NormalTanhDistribution: std = softplus(raw + offset) + 0.001, the offset giving
`init_noise_std` at initialisation), laid out as Brax's flat action: [means (3 N), scales (3 N)], each the (N, 3)
array flattened. The env receives action_scale_mps2 * tanh(sample) as (3 N,) yaw-frame accelerations. The value
network embeds every drone with its own `PanoPolicy.embed` (the same encoder, separate weights), averages over the
drones and maps the mean through an MLP to one value per world. The reward is the env's: minus the paper's weighted
loss of the step, summed over the world's drones' mean.

Logs (one row per Brax evaluation, `num_evals` in all, into RUN/log.jsonl and TensorBoard event files): env_steps,
wall_s, episodes ("eval": Brax's evaluator, num_eval_envs fresh episodes; "train": run_evals = false, the mean of
the last <= 100 training episodes Brax's logger kept, no row before training), return (episode sum of rewards),
the env's metrics per episode: sr and arrival at the episode's end, l_v, l_v_hat, l_col, l_obj, l_acc, l_jrk as
per-step means, episode_length, and Brax's training losses (policy_loss, v_loss, entropy_loss, sps, ...).
Writes RUN/policy/ (params.msgpack = the actor's PanoPolicy weights, meta.json with algo = "ppo"),
RUN/config.yaml, RUN/summary.json. `load_policy(RUN/policy)` gives the deterministic controller
a = action_scale_mps2 * tanh(mean).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import time
from typing import Any, Optional, Tuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import linen as nn

from panodp_mjx import jsonio, resources
from panodp_mjx.learn import envs
from panodp_mjx.policy import checkpoint, network as policy
from panodp_mjx.config import _check, from_dict, load_yaml, to_dict
from panodp_mjx.errors import ConfigError

CONFIG_DIR = resources.config_dir()  # train/configs (installed: package data panodp_mjx/configs)
LOG_FILE = "log.jsonl"
CONFIG_FILE = "config.yaml"
POLICY_DIR = "policy"
INSTALL_HINT = "pip install 'panodp-mjx[rl]'"
# The panorama's observation key as PPO sees it: Brax's observation normaliser skips "pixels/" keys (it assumes
# 1-D features per key); the state vector keeps the env's name.
PANORAMA_KEY = "pixels/panorama"
# Metrics whose Brax episode sum is divided by the episode length (per-step means): the loss terms.
_PER_STEP = tuple(f"l_{k}" for k in ("v", "v_hat", "col", "obj", "acc", "jrk"))
# Metrics reported at the episode's end (as increments, so Brax's episode sums are the final values).
_AT_END = ("sr", "arrival")


def require_brax():
    """The brax.training.agents.ppo.train module, or ConfigError naming the install command."""
    try:
        from brax.training.agents.ppo import train as ppo_train
    except ImportError as e:
        raise ConfigError(f"--algo ppo needs Brax ({e}): {INSTALL_HINT}") from None
    _jax_compat()
    return ppo_train


def _device_put_replicated(x, devices):
    """jax.device_put_replicated as Brax needs it: x stacked on a new leading axis, one slice per device, sharded
    over a mesh axis named like Brax's pmap axis ("i"). (jax._src.api's version names the axis otherwise, so the
    arrays' sharding differs from what Brax's pmapped functions return, and each of them compiles twice.)"""
    devices = list(devices)
    sharding = jax.sharding.NamedSharding(jax.sharding.Mesh(np.array(devices), ("i",)),
                                          jax.sharding.PartitionSpec("i"))
    def put(a):
        a = jnp.asarray(a)
        a = a.astype(a.dtype)  # not weak-typed, as Brax's pmapped outputs (else a second compile too)
        return jax.device_put(jnp.stack([a] * len(devices)), sharding)

    return jax.tree_util.tree_map(put, x)


def _jax_compat() -> None:
    """Brax 0.14.2 (the newest on PyPI) calls jax.device_put_replicated, which JAX 0.10 turned into an
    AttributeError (an accelerated deprecation): provide it."""
    try:
        jax.device_put_replicated  # noqa: B018
    except AttributeError:
        jax.device_put_replicated = _device_put_replicated


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """One PPO run (YAML files train/configs/ppo*.yaml map onto it; unknown keys are refused by name).

    Attributes:
      algo: must be "ppo" (marks the file as a PPO config; `--algo bptt` refuses it).
      name: run name. env: "train_worlds" or "circle_swap"; the env's config is the field of that name (the other
        must stay at its default).
      hidden, conv_channels: the PanoDP network's width and convolution channels (policy.PolicyConfig; the input
        size is the env's pooled panorama).
      value_hidden: hidden layer widths of the value MLP (after the mean over drones).
      init_noise_std: pre-tanh std of the action distribution at initialisation.
      action_scale_mps2: acceleration of a unit (tanh-squashed) action; None: the env's dyn.max_accel_mps2.
      episode_length: Brax's episode length in control steps; None: the env's (episode_steps / horizon).
      num_timesteps ... deterministic_eval: `brax.training.agents.ppo.train` arguments of the same names
        (num_timesteps counts env steps, one env = one world of N drones). run_evals = false skips Brax's
        evaluator (its compilation): the logged episode metrics are then those of the training episodes
        (stochastic policy; Brax keeps the last 100).
    """

    algo: str = "ppo"
    name: str = "ppo"
    env: str = "train_worlds"
    train_worlds: envs.TrainWorldsConfig = envs.TrainWorldsConfig()
    circle_swap: envs.CircleSwapConfig = envs.CircleSwapConfig()
    hidden: int = 192
    conv_channels: Tuple[int, ...] = (32, 64, 128)
    value_hidden: Tuple[int, ...] = (256, 256)
    init_noise_std: float = 0.5
    action_scale_mps2: Optional[float] = None
    episode_length: Optional[int] = None
    num_timesteps: int = 1_000_000
    num_envs: int = 256
    unroll_length: int = 16
    batch_size: int = 256
    num_minibatches: int = 4
    num_updates_per_batch: int = 4
    learning_rate: float = 3e-4
    entropy_cost: float = 1e-3
    discounting: float = 0.97
    gae_lambda: float = 0.95
    clipping_epsilon: float = 0.2
    reward_scaling: float = 1.0
    max_grad_norm: Optional[float] = 1.0
    normalize_advantage: bool = True
    num_evals: int = 10
    run_evals: bool = True
    num_eval_envs: int = 64
    deterministic_eval: bool = True
    seed: int = 0

    def __post_init__(self):
        c = "PPOConfig"
        _check(self.algo == "ppo", c, "algo", f"must be 'ppo', got {self.algo!r}")
        _check(self.env in envs.ENV_NAMES, c, "env", f"{self.env!r} is not one of {list(envs.ENV_NAMES)}")
        other = "circle_swap" if self.env == "train_worlds" else "train_worlds"
        _check(getattr(self, other) == getattr(PPOConfig, other), c, other,
               f"given, but env is {self.env!r} (set env: {other} to use it)")
        object.__setattr__(self, "conv_channels", tuple(int(v) for v in self.conv_channels))
        object.__setattr__(self, "value_hidden", tuple(int(v) for v in self.value_hidden))
        self.policy_config()  # the network must fit the env's panorama (PolicyConfig's checks)
        _check(self.init_noise_std > 0.001, c, "init_noise_std", "must be > 0.001 (Brax's min_std)")
        _check(self.action_scale_mps2 is None or self.action_scale_mps2 > 0, c, "action_scale_mps2",
               "must be > 0 or null")
        _check(self.episode_length is None or self.episode_length >= 1, c, "episode_length", "must be >= 1 or null")
        for name in ("num_timesteps", "num_envs", "unroll_length", "batch_size", "num_minibatches",
                     "num_updates_per_batch", "num_eval_envs"):
            _check(isinstance(getattr(self, name), int) and getattr(self, name) >= 1, c, name, "must be an int >= 1")
        _check(self.num_evals >= 2, c, "num_evals", "must be >= 2 (an evaluation before and after training)")
        _check(self.batch_size * self.num_minibatches % self.num_envs == 0, c, "batch_size",
               f"batch_size * num_minibatches ({self.batch_size * self.num_minibatches}) must be a multiple of "
               f"num_envs ({self.num_envs})")
        _check(self.learning_rate > 0, c, "learning_rate", "must be > 0")
        _check(0 < self.discounting <= 1 and 0 <= self.gae_lambda <= 1, c, "discounting/gae_lambda",
               "need 0 < discounting <= 1, 0 <= gae_lambda <= 1")
        _check(self.max_grad_norm is None or self.max_grad_norm > 0, c, "max_grad_norm", "must be > 0 or null")

    @property
    def env_config(self):
        """The selected env's config (TrainWorldsConfig or CircleSwapConfig)."""
        return getattr(self, self.env)

    def policy_config(self) -> policy.PolicyConfig:
        """The actor's (and value encoder's) PanoPolicy config: no_gru on the env's pooled panorama."""
        return policy.policy_config("no_gru", pano=self.env_config.pano, hidden=self.hidden,
                                    conv_channels=self.conv_channels)

    def action_scale(self) -> float:
        return float(self.action_scale_mps2 or self.env_config.dyn.max_accel_mps2)


def available_configs() -> list[str]:
    """Names of the PPO configs in train/configs (the files with `algo: ppo`)."""
    from panodp_mjx.learn import trainer
    return sorted(n for n in (f[:-5] for f in os.listdir(CONFIG_DIR) if f.endswith(".yaml"))
                  if trainer.config_algo(os.path.join(CONFIG_DIR, f"{n}.yaml")) == "ppo")


def load_config(name_or_path: str, overrides: dict | None = None) -> PPOConfig:
    """A PPOConfig from a YAML path or a name in train/configs; unknown keys and bad values are refused by name."""
    path = name_or_path if os.path.isfile(name_or_path) else os.path.join(CONFIG_DIR, f"{name_or_path}.yaml")
    if not os.path.isfile(path):
        raise ConfigError(f"{name_or_path}: no such config file or name; PPO configs: {available_configs()}")
    from panodp_mjx.learn import trainer
    if trainer.config_algo(path) != "ppo":
        raise ConfigError(f"{name_or_path}: not a PPO config (no `algo: ppo`; a BPTT config runs with --algo bptt); "
                          f"PPO configs: {available_configs()}")
    pc = load_yaml(PPOConfig, path)
    if overrides:
        pc = from_dict(PPOConfig, {**to_dict(pc), **overrides}, where=path)
    return pc


# ---------------------------------------------------------------------------------------------------------------
# Env adapter: scaled actions and episode-end metrics.


class PPOEnv:
    """The PanoDP env as PPO sees it: actions in [-1, 1]^(3 N) scaled to accelerations; sr and arrival reported as
    increments (at a step whose incoming state starts an episode the previous level is 0), so Brax's episode sums
    are their values at the episode's end; the loss terms renamed `l_*_per_step` (Brax divides their episode sums by
    the episode length). Everything else is the wrapped env's (`env`)."""

    def __init__(self, env: envs.PanoDPEnv, action_scale: float):
        self.env, self.action_scale = env, float(action_scale)

    @property
    def observation_size(self):
        size = dict(self.env.observation_size)
        return {PANORAMA_KEY: size.pop("panorama"), **size}

    @staticmethod
    def _obs(obs: dict) -> dict:
        obs = dict(obs)
        return {PANORAMA_KEY: obs.pop("panorama"), **obs}

    @staticmethod
    def _env_obs(obs: dict) -> dict:
        obs = dict(obs)
        return {"panorama": obs.pop(PANORAMA_KEY), **obs}

    @property
    def action_size(self) -> int:
        return self.env.action_size

    @property
    def unwrapped(self):
        return self.env

    def _metrics(self, metrics: dict, prev: dict) -> dict:
        out = {f"{k}_per_step": metrics[k] for k in _PER_STEP}
        out.update({k: metrics[k] - prev[k] for k in _AT_END})
        return out

    def reset(self, rng: jax.Array):
        s = self.env.reset(rng)
        zero = {k: jnp.zeros((), jnp.float32) for k in _AT_END}
        metrics = {**{f"{k}_per_step": s.metrics[k] for k in _PER_STEP}, **zero}
        return s.replace(obs=self._obs(s.obs), metrics=metrics,
                         info={**s.info, "level": {k: s.metrics[k] for k in _AT_END}})

    def step(self, state, action: jax.Array):
        start = state.data.sim.step == 0  # a fresh (or auto-reset) episode: its levels start from 0
        prev = {k: jnp.where(start, 0.0, v) for k, v in state.info["level"].items()}
        s = self.env.step(state.replace(obs=self._env_obs(state.obs)), self.action_scale * jnp.asarray(action))
        # Keys that wrappers added to the incoming metrics (EvalWrapper's "reward") stay: scan carries need them.
        return s.replace(obs=self._obs(s.obs), metrics={**state.metrics, **self._metrics(s.metrics, prev)},
                         info={**s.info, "level": {k: s.metrics[k] for k in _AT_END}})


# ---------------------------------------------------------------------------------------------------------------
# Networks.


def _std_offset(init_std: float) -> float:
    """x with softplus(x) + 0.001 = init_std (Brax's scale transform)."""
    y = init_std - 0.001
    return float(y + math.log(-math.expm1(-y)))


class Actor(nn.Module):
    """Per-drone PanoPolicy (shared weights) -> Brax's flat [loc (3 N), scale (3 N)] (see the module docstring)."""

    pcfg: policy.PolicyConfig
    std_offset: float

    @nn.compact
    def __call__(self, obs):
        pano, state = obs[PANORAMA_KEY], obs["state"]
        carry = jnp.zeros(state.shape[:-1] + (self.pcfg.hidden,), jnp.float32)  # no_gru ignores it
        _, mean, raw = policy.PanoPolicy(self.pcfg, name="policy")(carry, pano, state)
        lead = mean.shape[:-2]
        return jnp.concatenate([mean.reshape(lead + (-1,)), (raw + self.std_offset).reshape(lead + (-1,))], -1)


class Critic(nn.Module):
    """Per-drone PanoPolicy.embed (own weights), mean over the drones, MLP -> one value per world."""

    pcfg: policy.PolicyConfig
    hidden: Tuple[int, ...]

    @nn.compact
    def __call__(self, obs):
        x = policy.PanoPolicy(self.pcfg, name="encoder").embed(obs[PANORAMA_KEY], obs["state"])  # (..., N, hidden)
        x = x.mean(axis=-2)
        for i, width in enumerate(self.hidden):
            x = nn.leaky_relu(nn.Dense(width, name=f"mlp{i}")(x), self.pcfg.leaky_slope)
        return nn.Dense(1, name="value")(x)


def make_networks(pc: PPOConfig, observation_size, action_size: int, preprocess_observations_fn=None):
    """Brax's `network_factory`: PPONetworks of the PanoDP actor and critic above (observations not normalised)."""
    from brax.training import distribution, networks
    from brax.training.agents.ppo import networks as ppo_networks
    pcfg = pc.policy_config()
    n = observation_size["state"][0]
    if action_size != 3 * n or tuple(observation_size[PANORAMA_KEY][1:]) != pcfg.input_hw:
        raise ConfigError(f"ppo: env observation {observation_size} / action size {action_size} do not fit the "
                          f"network (input {pcfg.input_hw}, 3 x {n} actions)")
    dummy = {PANORAMA_KEY: jnp.zeros((1,) + tuple(observation_size[PANORAMA_KEY]), jnp.float32),
             "state": jnp.zeros((1,) + tuple(observation_size["state"]), jnp.float32)}
    actor, critic = Actor(pcfg, _std_offset(pc.init_noise_std)), Critic(pcfg, pc.value_hidden)
    # preprocess_observations_fn is identity (normalize_observations=False): the panorama is psi-normalised.
    policy_net = networks.FeedForwardNetwork(init=lambda key: actor.init(key, dummy),
                                             apply=lambda _proc, params, obs: actor.apply(params, obs))
    value_net = networks.FeedForwardNetwork(init=lambda key: critic.init(key, dummy),
                                            apply=lambda _proc, params, obs: critic.apply(params, obs)[..., 0])
    return ppo_networks.PPONetworks(policy_network=policy_net, value_network=value_net,
                                    parametric_action_distribution=distribution.NormalTanhDistribution(action_size))


# ---------------------------------------------------------------------------------------------------------------
# The trained policy.


@dataclasses.dataclass(frozen=True, eq=False)
class PPOPolicy:
    """A PPO-trained actor: `act(panorama (B, h, w), state (B, 10)) -> accel_yaw (B, 3)` m/s^2, deterministic
    (action_scale * tanh(mean)); `params` are PanoPolicy (no_gru) weights of `cfg`."""

    cfg: policy.PolicyConfig
    params: Any
    action_scale: float
    meta: dict

    def act(self, panorama, state) -> jax.Array:
        return act(self.params, self.cfg, self.action_scale, panorama, state)


@functools.partial(jax.jit, static_argnums=(1, 2))
def act(params, cfg: policy.PolicyConfig, action_scale: float, panorama, state) -> jax.Array:
    """Deterministic PPO action of PanoPolicy weights `params`: action_scale * tanh(mean), (..., 3) m/s^2."""
    carry = jnp.zeros(jnp.shape(state)[:-1] + (cfg.hidden,), jnp.float32)
    _, mean, _ = policy.apply(params, cfg, carry, jnp.asarray(panorama, jnp.float32), jnp.asarray(state, jnp.float32))
    return action_scale * jnp.tanh(mean)


def export(directory: str, params, pc: PPOConfig, extra: dict) -> str:
    """Writes the actor's PanoPolicy weights (params.msgpack) and meta.json (algo = "ppo") into `directory`."""
    meta = {"algo": "ppo", "variant": "no_gru", "policy": to_dict(pc.policy_config()),
            "action_scale_mps2": pc.action_scale(), "action": "action_scale_mps2 * tanh(mean): yaw-frame "
            "acceleration (m/s^2), deterministic", "ppo_config": to_dict(pc),
            "train_config": {"sensor": to_dict(pc.env_config.sensor), "pano": to_dict(pc.env_config.pano)}, **extra}
    return checkpoint.export_policy(directory, params, meta)


def load_policy(directory: str) -> PPOPolicy:
    """Loads a policy written by `export` (RUN/policy of `panodp train --algo ppo`)."""
    meta = checkpoint.read_meta(directory)
    if meta.get("algo") != "ppo":
        raise ConfigError(f"{directory}: not a PPO policy (meta.json algo = {meta.get('algo')!r}); "
                          "a BPTT policy loads with panodp_mjx.load_policy")
    pcfg = from_dict(policy.PolicyConfig, meta["policy"], where=f"{directory}/meta.json:policy")
    params, _ = checkpoint.load_policy(directory, policy.init_params(pcfg, jax.random.PRNGKey(0)))
    return PPOPolicy(cfg=pcfg, params=params, action_scale=float(meta["action_scale_mps2"]), meta=meta)


# ---------------------------------------------------------------------------------------------------------------
# Driver.


def make_env(pc: PPOConfig) -> envs.PanoDPEnv:
    cfg = pc.env_config
    return envs.make(pc.env, **{f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)})


def _episode_fields(m: dict) -> dict:
    """The env's metrics of a Brax metrics dict: from its evaluator ("eval/episode_*") or, without evaluations,
    from the training episodes' logger ("episode/*")."""
    out = {}
    if "eval/episode_reward" in m:
        out = {"episodes": "eval", "return": m["eval/episode_reward"]}
        out.update({k: m[f"eval/episode_{k}"] for k in _AT_END if f"eval/episode_{k}" in m})
        out.update({k: m[f"eval/episode_{k}_per_step"] for k in _PER_STEP if f"eval/episode_{k}_per_step" in m})
        if "eval/avg_episode_length" in m:
            out["episode_length"] = m["eval/avg_episode_length"]
    elif "episode/sum_reward" in m:
        out = {"episodes": "train", "return": m["episode/sum_reward"]}
        out.update({k: m[f"episode/{k}"] for k in _AT_END if f"episode/{k}" in m})
        out.update({k: m[f"episode/{k}_per_step"] for k in _PER_STEP if f"episode/{k}_per_step" in m})
        if "episode/length" in m:
            out["episode_length"] = m["episode/length"]
    return out


def _row(step: int, wall: float, metrics: dict, episodes: dict | None = None) -> dict:
    m = {k: float(np.asarray(v)) for k, v in metrics.items()}
    row = {"env_steps": int(step), "wall_s": round(wall, 2), **(episodes or {}), **_episode_fields(m)}
    for k, v in m.items():
        if k.startswith("training/"):
            row[k[len("training/"):]] = v
    return row


def _write_yaml(pc: PPOConfig, path: str) -> None:
    import yaml
    with open(path, "w") as f:
        yaml.safe_dump(to_dict(pc), f, sort_keys=False)


class _Deadline(Exception):
    """Raised from progress_fn when `minutes` have passed (Brax's train has no stop hook)."""


def run(pc: PPOConfig, run_dir: str, tensorboard: bool = True, progress: bool = True,
        minutes: float | None = None, overwrite: bool = False) -> dict:
    """Trains with Brax PPO; writes log.jsonl (+ TensorBoard), policy/, config.yaml, summary.json into run_dir.

    `minutes`: stop at the first evaluation after this much wall time (compilation included) and keep that
    evaluation's parameters; else run the config's num_timesteps. Returns the summary, plus (not in summary.json)
    "init_params" and "params": the actor's PanoPolicy weights before and after training, and "make_policy" /
    "brax_params": Brax's inference factory and parameters (of the last evaluation).
    """
    ppo_train = require_brax()
    from panodp_mjx.learn import trainer
    trainer.prepare_run_dir(run_dir, resume=False, overwrite=overwrite)  # the BPTT run-folder rules
    writer = None
    if tensorboard:
        from panodp_mjx.learn import tb_log
        writer = tb_log.require_writer()(run_dir, flush_secs=30)
    os.makedirs(run_dir, exist_ok=True)
    _write_yaml(pc, os.path.join(run_dir, CONFIG_FILE))
    env = make_env(pc)
    ppo_env = PPOEnv(env, pc.action_scale())
    episode_length = pc.episode_length or env.episode_steps
    pcfg = pc.policy_config()
    log_path = os.path.join(run_dir, LOG_FILE)
    logf = open(log_path, "w")
    t0 = time.perf_counter()
    rows, snapshots = [], {}
    print(f"[ppo] {pc.name}: env={pc.env} N={env.n_drones} obs={env.observation_size} num_envs={pc.num_envs} "
          f"num_timesteps={pc.num_timesteps} episode_length={episode_length} devices={jax.devices()[0].device_kind}",
          flush=True)

    train_episodes = {}

    def progress_fn(step, metrics):
        if any(k.startswith("episode/") for k in metrics):  # training episodes (run_evals = false): kept for
            train_episodes.update(_episode_fields({k: float(np.asarray(v)) for k, v in metrics.items()}))
            return  # the next row, written after the epoch
        row = _row(step, time.perf_counter() - t0, metrics, train_episodes if not pc.run_evals else None)
        rows.append(row)
        logf.write(jsonio.dumps(row) + "\n")
        logf.flush()
        if writer is not None:
            from panodp_mjx.learn import tb_log
            for key, value in row.items():
                name = tb_log.tag(key) if key != "env_steps" else None
                if name is not None and isinstance(value, (int, float)):
                    writer.add_scalar(name, float(value), int(step))
        if minutes is not None and step > 0 and time.perf_counter() - t0 > 60.0 * minutes:
            raise _Deadline()
        if progress:
            print(f"[ppo] steps={step} wall={row['wall_s']:.0f}s return={row.get('return', float('nan')):.3f} "
                  f"sr={row.get('sr', float('nan')):.3f} arrival={row.get('arrival', float('nan')):.3f}",
                  flush=True)

    def policy_params_fn(step, make_policy, params):
        snapshots.setdefault("init", params[1]["params"]["policy"])  # the first call: before any update
        snapshots["latest"] = (make_policy, params)  # called before each evaluation's progress_fn

    stopped = False
    try:
        make_policy, params, _ = ppo_train.train(
            ppo_env, num_timesteps=pc.num_timesteps, num_envs=pc.num_envs, episode_length=episode_length,
            unroll_length=pc.unroll_length, batch_size=pc.batch_size, num_minibatches=pc.num_minibatches,
            num_updates_per_batch=pc.num_updates_per_batch, learning_rate=pc.learning_rate,
            entropy_cost=pc.entropy_cost, discounting=pc.discounting, gae_lambda=pc.gae_lambda,
            clipping_epsilon=pc.clipping_epsilon, reward_scaling=pc.reward_scaling, max_grad_norm=pc.max_grad_norm,
            normalize_advantage=pc.normalize_advantage, normalize_observations=False, num_evals=pc.num_evals,
            run_evals=pc.run_evals, log_training_metrics=not pc.run_evals, training_metrics_steps=1,
            num_eval_envs=pc.num_eval_envs, deterministic_eval=pc.deterministic_eval, seed=pc.seed,
            network_factory=functools.partial(make_networks, pc), progress_fn=progress_fn,
            policy_params_fn=policy_params_fn)
    except _Deadline:
        (make_policy, params), stopped = snapshots["latest"], True
        print(f"[ppo] --minutes {minutes}: stopped after the evaluation at {rows[-1]['env_steps']} env steps",
              flush=True)
    finally:
        logf.close()
        if writer is not None:
            writer.close()
    wall = time.perf_counter() - t0
    actor = params[1]["params"]["policy"]
    last = rows[-1] if rows else {}
    export(os.path.join(run_dir, POLICY_DIR), actor, pc, {"env_steps": last.get("env_steps"), "last_log": last})
    summary = {"run_dir": run_dir, "algo": "ppo", "env_steps": last.get("env_steps"), "wall_s": wall,
               "evals": len(rows), "stopped_by_minutes": stopped, "last": last}
    with open(os.path.join(run_dir, "summary.json"), "w") as f:
        f.write(jsonio.dumps(summary, indent=2))
    print(f"[ppo] done: {last.get('env_steps')} env steps in {wall:.0f} s; policy in "
          f"{os.path.join(run_dir, POLICY_DIR)}", flush=True)
    return {**summary, "init_params": snapshots.get("init"), "params": actor, "make_policy": make_policy,
            "brax_params": params, "policy_config": pcfg}


# Flags of `panodp train` that the BPTT trainer has and PPO does not.
_BPTT_ONLY = (("--resume", "resume"), ("--init", "init"), ("--iters", "iters"))


def main(args) -> int:
    for flag, attr in _BPTT_ONLY:
        if getattr(args, attr, None) is not None:
            raise ConfigError(f"{flag} applies to --algo bptt only (Brax PPO runs its config's num_timesteps, or --minutes)")
    if not args.config:
        raise ConfigError("panodp train --algo ppo: --config NAME_OR_PATH is required "
                          f"(PPO configs: {available_configs()})")
    require_brax()
    seed = getattr(args, "seed", None)
    pc = load_config(args.config, None if seed is None else {"seed": seed})
    run_dir = args.out or os.path.join("runs", f"{pc.name}-{time.strftime('%Y%m%d-%H%M%S')}")
    run(pc, run_dir, tensorboard=not getattr(args, "no_tensorboard", False), minutes=getattr(args, "minutes", None),
        overwrite=bool(getattr(args, "overwrite", False)))
    return 0


__all__ = ["PPOConfig", "PPOEnv", "Actor", "Critic", "make_networks", "PPOPolicy", "act", "export", "load_policy",
           "load_config", "available_configs", "run", "main", "require_brax"]

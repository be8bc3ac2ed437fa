"""Training loss of Eq. (loss) as named terms, and the Table-I rollout diagnostics (pure functions over (T, B))."""

from __future__ import annotations

import dataclasses
from typing import Dict, Optional, Tuple

import jax
import jax.numpy as jnp
from flax import struct

from panodp_mjx.errors import ConfigError
from panodp_mjx.sim.norms import safe_norm

TERMS = ("v", "v_hat", "col", "obj", "acc", "jrk")


@dataclasses.dataclass(frozen=True)
class LossConfig:
    """Weights and shapes of the loss terms (paper Sec. III-E, Experiments setup).

    Attributes:
      w_v, w_v_hat, w_col, w_obj, w_acc, w_jrk: the lambdas of Eq. (loss).
      kappa: sharpness of the collision softplus, softplus(-kappa d).
      smooth_l1_beta: transition point of the smooth-L1 velocity penalty (m/s).
      avg_window: steps of the causal running-average velocity in l_v.
    """

    w_v: float = 1.0
    w_v_hat: float = 2.0
    w_col: float = 5.0
    w_obj: float = 2.0
    w_acc: float = 0.01
    w_jrk: float = 0.001
    kappa: float = 32.0
    smooth_l1_beta: float = 1.0
    avg_window: int = 30

    def weights(self) -> Dict[str, float]:
        return {name: getattr(self, f"w_{name}") for name in TERMS}

    def __post_init__(self):
        for name in TERMS:
            if not getattr(self, f"w_{name}") >= 0:
                raise ConfigError(f"LossConfig.w_{name}: must be >= 0, got {getattr(self, f'w_{name}')!r}")
        if not self.kappa > 0:
            raise ConfigError(f"LossConfig.kappa: must be > 0, got {self.kappa!r}")
        if not self.smooth_l1_beta > 0:
            raise ConfigError(f"LossConfig.smooth_l1_beta: must be > 0, got {self.smooth_l1_beta!r}")
        if not (isinstance(self.avg_window, int) and self.avg_window >= 1):
            raise ConfigError(f"LossConfig.avg_window: must be an int >= 1, got {self.avg_window!r}")


@struct.dataclass
class LossInputs:
    """Per-step quantities of a rollout over a horizon T for B drones (time-major).

    Attributes:
      vel_w: (T, B, 3) velocity, world frame.
      vel_des_w: (T, B, 3) desired velocity v*, world frame.
      vel_yaw: (T, B, 3) true velocity in the yaw frame (the target of the auxiliary head).
      vel_est_yaw: (T, B, 3) auxiliary velocity estimate v_hat, yaw frame.
      accel_w: (T, B, 3) acceleration command, world frame (jerk needs one fixed frame).
      dist_drone: (T, B, ...) margin-adjusted distance to the nearest other drone (m); trailing axes (e.g.
        sub-samples within a control step) are averaged.
      v_app_drone: same shape, approach speed toward that drone (>= 0, m/s).
      dist_obj, v_app_obj: the same for the nearest obstacle.
      active: (B,) or (T, B) mask; inactive drones / steps do not count.
      accel_prev_w: optional (B, 3) command of the step before the horizon (gives the jerk of step 0).
    """

    vel_w: jax.Array
    vel_des_w: jax.Array
    vel_yaw: jax.Array
    vel_est_yaw: jax.Array
    accel_w: jax.Array
    dist_drone: jax.Array
    v_app_drone: jax.Array
    dist_obj: jax.Array
    v_app_obj: jax.Array
    active: jax.Array
    accel_prev_w: Optional[jax.Array] = None


# ---------------------------------------------------------------------------------------------------------------
# Elementwise helpers.


def smooth_l1(x: jax.Array, beta: float = 1.0) -> jax.Array:
    """Huber-style smooth L1: 0.5 x^2 / beta for |x| < beta, else |x| - 0.5 beta (PyTorch convention)."""
    ax = jnp.abs(x)
    return jnp.where(ax < beta, 0.5 * x * x / beta, ax - 0.5 * beta)


def running_average(x: jax.Array, window: int) -> jax.Array:
    """Causal running mean over the leading (time) axis: mean of x[max(0, t-window+1) .. t].

    Computed with cumulative-sum differences (differentiable, O(T)); the first window-1 steps average over the
    steps available so far.
    """
    t = x.shape[0]
    c = jnp.concatenate([jnp.zeros_like(x[:1]), jnp.cumsum(x, axis=0)], axis=0)  # c[k] = sum x[:k]
    hi = jnp.arange(1, t + 1)
    lo = jnp.maximum(hi - window, 0)
    count = (hi - lo).astype(x.dtype).reshape((t,) + (1,) * (x.ndim - 1))
    return (c[hi] - c[lo]) / count


def _masked_mean(x: jax.Array, mask: jax.Array) -> jax.Array:
    """Mean of x (T', B) over the entries where mask (T', B) is True; 0 when none is."""
    m = mask.astype(x.dtype)
    return jnp.sum(x * m) / jnp.maximum(jnp.sum(m), 1.0)


def _step_mask(active: jax.Array, t: int) -> jax.Array:
    return jnp.broadcast_to(active if active.ndim == 2 else active[None], (t, active.shape[-1])).astype(bool)


def _per_step(x: jax.Array) -> jax.Array:
    """(T, B, ...) -> (T, B) by averaging trailing axes."""
    return x.reshape(x.shape[0], x.shape[1], -1).mean(-1)


def _accel_diffs(accel_w: jax.Array, accel_prev_w: Optional[jax.Array], mask: jax.Array):
    """First differences of acceleration and the mask of the steps where they are defined."""
    if accel_prev_w is None:
        return accel_w[1:] - accel_w[:-1], mask[1:] & mask[:-1]
    prev = jnp.concatenate([accel_prev_w[None], accel_w[:-1]], axis=0)
    return accel_w - prev, mask


# ---------------------------------------------------------------------------------------------------------------
# Loss terms (each a scalar: mean over time and active drones).


def term_v(inp: LossInputs, cfg: LossConfig) -> jax.Array:
    """l_v: smooth-L1 of |v_bar_t - v*_t|, v_bar the causal `avg_window`-step running mean velocity."""
    v_bar = running_average(inp.vel_w, cfg.avg_window)
    err = safe_norm(v_bar - inp.vel_des_w)
    return _masked_mean(smooth_l1(err, cfg.smooth_l1_beta), _step_mask(inp.active, err.shape[0]))


def term_v_hat(inp: LossInputs) -> jax.Array:
    """l_v_hat: MSE (mean over the 3 components) between v_hat and the true yaw-frame velocity (target detached)."""
    se = jnp.mean((inp.vel_est_yaw - jax.lax.stop_gradient(inp.vel_yaw)) ** 2, axis=-1)
    return _masked_mean(se, _step_mask(inp.active, se.shape[0]))


def term_col(inp: LossInputs, cfg: LossConfig) -> jax.Array:
    """l_col: softplus(-kappa d_drone) * v_app_drone."""
    x = _per_step(jax.nn.softplus(-cfg.kappa * inp.dist_drone) * inp.v_app_drone)
    return _masked_mean(x, _step_mask(inp.active, x.shape[0]))


def term_obj(inp: LossInputs) -> jax.Array:
    """l_obj: v_app_obj * relu(1 - d_obj)^2."""
    x = _per_step(inp.v_app_obj * jnp.square(jax.nn.relu(1.0 - inp.dist_obj)))
    return _masked_mean(x, _step_mask(inp.active, x.shape[0]))


def term_acc(inp: LossInputs) -> jax.Array:
    """l_acc: |a_t|^2."""
    x = jnp.sum(inp.accel_w ** 2, axis=-1)
    return _masked_mean(x, _step_mask(inp.active, x.shape[0]))


def term_jrk(inp: LossInputs, dt: float) -> jax.Array:
    """l_jrk: |(a_t - a_{t-1}) / dt|^2 (steps without a previous command are skipped)."""
    d, m = _accel_diffs(inp.accel_w, inp.accel_prev_w, _step_mask(inp.active, inp.accel_w.shape[0]))
    return _masked_mean(jnp.sum((d / dt) ** 2, axis=-1), m)


def loss_terms(inp: LossInputs, cfg: LossConfig, dt: float) -> Dict[str, jax.Array]:
    """The six unweighted terms of Eq. (loss) under the names of TERMS.

    Args:
      inp: the rollout quantities (see LossInputs).
      cfg: weights and shapes.
      dt: control period (s), for the jerk finite difference.
    """
    return {"v": term_v(inp, cfg), "v_hat": term_v_hat(inp), "col": term_col(inp, cfg), "obj": term_obj(inp),
            "acc": term_acc(inp), "jrk": term_jrk(inp, dt)}


def total_loss(inp: LossInputs, cfg: LossConfig, dt: float) -> Tuple[jax.Array, Dict[str, jax.Array]]:
    """(sum_k lambda_k l_k, dict of unweighted terms). The total is not clipped."""
    terms = loss_terms(inp, cfg, dt)
    w = cfg.weights()
    return sum(w[k] * terms[k] for k in TERMS), terms


# ---------------------------------------------------------------------------------------------------------------
# Table-I diagnostics (logging only).


# The paper's Table-I columns Jerk, Snap, Acc. and G.Aff. are the four diagnostics the DPD reference training logs
# (loss_d_jerk, loss_d_snap, loss_d_acc, loss_ground_affinity); docs/TRAINING.md ("Fidelity to the paper") gives the evidence. Jerk and
# Acc. are our loss terms l_jrk and l_acc (logged as l_jrk / l_acc); Snap and G.Aff. are `snap_dir` and `g_aff_ref`.
GRAVITY_MPS2 = 9.81


def thrust_direction(accel_w: jax.Array, gravity: float = GRAVITY_MPS2) -> jax.Array:
    """Unit thrust axis normalize(a + g e_z) (..., 3) of acceleration commands a (..., 3) (gravity not included)."""
    thrust = accel_w + jnp.array([0.0, 0.0, gravity], accel_w.dtype)
    return thrust / jnp.maximum(safe_norm(thrust)[..., None], 1e-6)


def table_metrics(inp: LossInputs, altitude: jax.Array, cfg: LossConfig, dt: float,
                  altitude_ref: float = 0.0) -> Dict[str, jax.Array]:
    """Training-rollout diagnostics of the paper's Table I.

    Args:
      inp: the rollout quantities (see LossInputs).
      altitude: (T, B) height above the floor (m), for G.Aff.
      cfg: loss config (Col., L_v, L_obj use the loss definitions).
      dt: control period (s).
      altitude_ref: reference height of g_aff_ref (m): the centre of the training start / goal altitudes (DPD's
        z = 0 is 1 m above its ground, the centre of its start / goal altitudes 0.5-1.5 m).
    Returns:
      succ: fraction of active drones whose margin-adjusted distances to drones and obstacles stay > 0 at every
        active step; speed: mean |v|; ar: succ * speed; col, l_v, l_obj: the loss terms.
      Table-I Snap and G.Aff. (the DPD reference definitions): snap_dir: mean |(u_t - 2 u_{t-1} + u_{t-2}) / dt^2|^2
        of the thrust axis u = normalize(a + g e_z); g_aff_ref: mean relu(altitude - altitude_ref)^2 ("mean
        squared positive altitude"). Table-I Jerk and Acc. are the loss terms l_jrk and l_acc.
      Older diagnostics (not the paper's definitions, kept for the logs that have them): jerk: mean
        |(a_t - a_{t-1}) / dt|; snap: mean |(a_t - 2 a_{t-1} + a_{t-2}) / dt^2|; acc: mean |a|; g_aff: mean
        relu(altitude)^2 (height above the floor).
    """
    t, b = inp.accel_w.shape[:2]
    mask = _step_mask(inp.active, t)
    drone_active = jnp.any(mask, axis=0)
    clear = jnp.minimum(inp.dist_drone.reshape(t, b, -1).min(-1), inp.dist_obj.reshape(t, b, -1).min(-1))
    ok = jnp.all((clear > 0) | ~mask, axis=0)
    succ = _masked_mean(ok[None].astype(jnp.float32), drone_active[None])
    speed = _masked_mean(safe_norm(inp.vel_w), mask)
    d1, m1 = _accel_diffs(inp.accel_w, inp.accel_prev_w, mask)
    d2, m2 = d1[1:] - d1[:-1], m1[1:] & m1[:-1]
    u_prev = None if inp.accel_prev_w is None else thrust_direction(inp.accel_prev_w)
    u1, mu1 = _accel_diffs(thrust_direction(inp.accel_w), u_prev, mask)
    u2, mu2 = u1[1:] - u1[:-1], mu1[1:] & mu1[:-1]
    return {
        "succ": succ, "ar": succ * speed, "col": term_col(inp, cfg), "l_v": term_v(inp, cfg),
        "l_obj": term_obj(inp), "jerk": _masked_mean(safe_norm(d1) / dt, m1),
        "snap": _masked_mean(safe_norm(d2) / dt ** 2, m2), "acc": _masked_mean(safe_norm(inp.accel_w), mask),
        "g_aff": _masked_mean(jnp.square(jax.nn.relu(altitude)), mask), "speed": speed,
        "snap_dir": _masked_mean(jnp.sum(jnp.square(u2 / dt ** 2), axis=-1), mu2),
        "g_aff_ref": _masked_mean(jnp.square(jax.nn.relu(altitude - altitude_ref)), mask),
    }


__all__ = [
    "TERMS", "LossConfig", "LossInputs", "smooth_l1", "running_average", "term_v", "term_v_hat",
    "term_col", "term_obj", "term_acc", "term_jrk", "loss_terms", "total_loss", "table_metrics",
    "thrust_direction", "GRAVITY_MPS2",
]

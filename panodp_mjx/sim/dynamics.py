"""Quadrotor dynamics through MJX: per-episode parameters, one control step of mjx.step sub-steps, attitude.

The translational state lives in MuJoCo (slide joints, see world.py); this module never integrates it by hand.
Thrust lag is MuJoCo's `filterexact` actuator dynamics, drag is joint damping (integrated implicitly by the
Euler integrator) plus the wind term in `qfrc_applied`.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from flax import struct
from mujoco import mjx

from panodp_mjx.sim import mjx_trace
from panodp_mjx.config import DynamicsConfig
from panodp_mjx.sim.norms import clip_norm
from panodp_mjx.sim.world import WorldInfo

mjx_trace.install()  # every mjx.step / kinematics of the project is traced through this module


@struct.dataclass
class DroneParams:
    """Per-drone, per-episode physical parameters (all (N,)).

    lag_rate: thrust lag rate k (1/s), time constant 1/k. drag: linear drag per unit mass (1/s).
    v_max: desired cruise speed (m/s).
    """

    lag_rate: jax.Array
    drag: jax.Array
    v_max: jax.Array


def nominal_params(dyn: DynamicsConfig, n: int, v_max: float | None = None) -> DroneParams:
    """Mid-range parameters (no randomisation)."""
    mid = lambda r: jnp.full((n,), 0.5 * (r[0] + r[1]), jnp.float32)
    vm = mid(dyn.max_speed_mps) if v_max is None else jnp.full((n,), v_max, jnp.float32)
    return DroneParams(lag_rate=mid(dyn.lag_rate), drag=mid(dyn.drag), v_max=vm)


def sample_params(rng: jax.Array, dyn: DynamicsConfig, n: int, v_max: float | jax.Array | None = None) -> DroneParams:
    """Draws per-drone parameters uniformly from the config ranges (nominal if dyn.randomize is False).

    Args:
      rng: PRNG key.
      dyn: dynamics config.
      n: number of drones.
      v_max: fixed speed (scalar or (n,)) instead of U(dyn.max_speed_mps).
    """
    if not dyn.randomize:
        p = nominal_params(dyn, n)
    else:
        k1, k2, k3 = jax.random.split(rng, 3)
        u = lambda k, r: jax.random.uniform(k, (n,), jnp.float32, r[0], r[1])
        p = DroneParams(lag_rate=u(k1, dyn.lag_rate), drag=u(k2, dyn.drag), v_max=u(k3, dyn.max_speed_mps))
    if v_max is not None:
        p = p.replace(v_max=jnp.broadcast_to(jnp.asarray(v_max, jnp.float32), (n,)))
    return p


def apply_params(mx: mjx.Model, info: WorldInfo, params: DroneParams) -> mjx.Model:
    """Writes lag time constants and drag damping of every drone into the MJX model."""
    tau = jnp.repeat(1.0 / params.lag_rate, 3)
    dynprm = mx.actuator_dynprm.at[info.actuator.reshape(-1), 0].set(tau)
    damping = mx.dof_damping.at[info.dof_adr.reshape(-1)].set(jnp.repeat(params.drag * info.mass, 3))
    return mx.replace(actuator_dynprm=dynprm, dof_damping=damping)


def pos_vel(mx: mjx.Model, d: mjx.Data, info: WorldInfo) -> tuple[jax.Array, jax.Array]:
    """World positions and velocities of the drones, (N, 3) each."""
    pos = mx.body_pos[info.drone_body] + d.qpos[info.qpos_adr]
    return pos, d.qvel[info.dof_adr]


def thrust_w(d: mjx.Data, info: WorldInfo) -> jax.Array:
    """Lagged thrust acceleration (N, 3) in the world frame (m/s^2, gravity compensation included)."""
    return d.act[info.actuator]


def gravity_w(dyn: DynamicsConfig) -> jax.Array:
    return jnp.array([0.0, 0.0, -dyn.gravity_mps2], jnp.float32)


def init_data(mx: mjx.Model, info: WorldInfo, dyn: DynamicsConfig, vel_w: jax.Array | None = None) -> mjx.Data:
    """Data at the start positions, hovering: act = ctrl = g (z), zero velocity unless vel_w is given."""
    d = mjx.make_data(mx)
    hover = jnp.zeros((info.n_drones, 3), jnp.float32).at[:, 2].set(dyn.gravity_mps2)
    d = d.replace(act=d.act.at[info.actuator].set(hover), ctrl=d.ctrl.at[info.actuator].set(hover))
    if vel_w is not None:
        d = d.replace(qvel=d.qvel.at[info.dof_adr].set(vel_w))
    return mjx.kinematics(mx, d)


def control_step(
    mx: mjx.Model,
    d: mjx.Data,
    info: WorldInfo,
    dyn: DynamicsConfig,
    accel_cmd_w: jax.Array,
    wind_w: jax.Array,
    noise_w: jax.Array,
    drag: jax.Array,
) -> mjx.Data:
    """Advances one control period: ctrl = clip(a_cmd) - g, then n_substeps x mjx.step, then kinematics.

    Args:
      mx, d: MJX model and data of one world.
      info: static world metadata.
      dyn: dynamics config.
      accel_cmd_w: (N, 3) desired acceleration, world frame (m/s^2), clipped to dyn.max_accel_mps2.
      wind_w: (N, 3) wind velocity at each drone (m/s).
      noise_w: (N, 3) random disturbance acceleration (m/s^2), held for the control period.
      drag: (N,) drag coefficient per drone (1/s), the same values written by apply_params.
    Returns:
      Data after the control period with geom poses (geom_xpos/xmat) at the new state.
    """
    a = clip_norm(accel_cmd_w, dyn.max_accel_mps2)
    ctrl = d.ctrl.at[info.actuator].set(a - gravity_w(dyn))
    force = info.mass * (drag[:, None] * wind_w + noise_w)
    qfrc = d.qfrc_applied.at[info.dof_adr].set(force)
    d = d.replace(ctrl=ctrl, qfrc_applied=qfrc)

    def sub(dd, _):
        return mjx.step(mx, dd), None

    d, _ = jax.lax.scan(sub, d, None, length=dyn.n_substeps, unroll=dyn.unroll_substeps)
    return mjx.kinematics(mx, d)


@functools.partial(jax.custom_vjp, nondiff_argnums=(1,))
def decay_gradient(tree, gamma: float):
    """Identity in the forward pass; multiplies the cotangent by gamma in the backward pass."""
    return tree


def _decay_fwd(tree, gamma):
    return tree, None


def _decay_bwd(gamma, _, g):
    def scale(x):
        return x if x.dtype == jax.dtypes.float0 else x * jnp.asarray(gamma, x.dtype)

    return (jax.tree_util.tree_map(scale, g),)


decay_gradient.defvjp(_decay_fwd, _decay_bwd)

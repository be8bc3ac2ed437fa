"""A trained policy as a plain callable, outside the simulator: `load_policy(dir)(panorama, state10, carry)`.

The network is `policy.PanoPolicy` and the weights are read by `policy_controller.load` (the same code the
`panodp` / `dpd` controllers run); this module only adds a batch-first calling convention, input checks and the
preprocessing of a depth panorama in metres. Inputs and outputs live in the yaw frame (docs/ARCHITECTURE.md):

  panorama  (B, h, w) or (B, 1, h, w): pooled preprocessed depth (`Policy.preprocess` of a stitched panorama in
            metres; for dpd the forward camera image), `h, w = Policy.input_hw` (12 x 64 for panodp).
  state10   (B, 10): [v_yaw (3) m/s; goal velocity command v_cmd_yaw (3) m/s; thrust axis R e_z in the yaw
            frame (3); safety margin (1) m] (`observation.state_vector`).
  carry     (B, hidden): GRU state, `init_carry(B)` at the start of an episode (no_gru ignores it).
  action6   (B, 6): [commanded acceleration a_yaw (3) m/s^2 (gravity not included); velocity estimate v_yaw (3)].
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from panodp_mjx.policy import checkpoint, controller as policy_controller, network as policy
from panodp_mjx.sim import panorama
from panodp_mjx.config import PanoramaConfig, SensorConfig
from panodp_mjx.errors import ConfigError, InputError

ACTION_DIM = policy.ACCEL_DIM + policy.VEL_EST_DIM


@dataclasses.dataclass(frozen=True, eq=False)
class Policy:
    """An exported policy: its network config, weights, the sensing it was trained with and its meta.json.

    Attributes:
      cfg: network config (variant, input size, hidden width).
      params: weights (a pytree of float32 arrays).
      sensor, pano: camera and panorama configs of training (what `preprocess` and the simulator use).
      meta: the checkpoint's meta.json.
      directory: where it was loaded from.
    """

    cfg: policy.PolicyConfig
    params: Any
    sensor: SensorConfig
    pano: PanoramaConfig
    meta: dict
    directory: str = ""

    def __post_init__(self):
        cfg = self.cfg

        def step(params, image, state, carry):
            carry, a_yaw, v_yaw = policy.apply(params, cfg, carry, image, state)
            return jnp.concatenate([a_yaw, v_yaw], axis=-1), carry

        object.__setattr__(self, "_step", jax.jit(step))

    @property
    def variant(self) -> str:
        return self.cfg.variant

    @property
    def input_hw(self) -> tuple[int, int]:
        """(rows, cols) of the policy image."""
        return self.cfg.input_hw

    @property
    def hidden(self) -> int:
        """Width of the recurrent state."""
        return self.cfg.hidden

    def init_carry(self, batch: int) -> jax.Array:
        """Zero recurrent state (batch, hidden) for the start of an episode."""
        if not isinstance(batch, (int, np.integer)) or batch < 1:
            raise InputError(f"init_carry: batch must be an int >= 1, got {batch!r}")
        return policy.initial_carry(self.cfg, int(batch))

    def preprocess(self, depth_m, rng: jax.Array | None = None) -> jax.Array:
        """Policy image from depth in metres: clamp, inverse depth beta / d - gamma, max-pool (paper Eq. preprocess).

        Args:
          depth_m: (..., H, W) stitched panorama (panoramic variants; `panodp depth` writes one as `panorama`) or
            forward camera image (dpd), H, W = the training panorama / camera size; for concat_mlp the camera
            images (..., C, H0, W0) (`raw_hw`), whose pooled views are stacked along rows.
          rng: key for the training noise; None (deployment) adds none.
        Returns:
          (..., h, w) float32 with (h, w) = input_hw.
        """
        depth_m = jnp.asarray(depth_m)
        raw = self.raw_hw
        if depth_m.ndim < len(raw) or tuple(depth_m.shape[-len(raw):]) != raw:
            raise InputError(f"preprocess: expected depth of trailing shape {raw} (metres), got {depth_m.shape}")
        if self.cfg.image_input == "views":
            return panorama.views_input(depth_m, self.pano, rng)
        return panorama.preprocess(depth_m, self.pano, rng)

    @property
    def raw_hw(self) -> tuple[int, ...]:
        """Trailing shape of the depth `preprocess` takes: the panorama (H, W), dpd's forward camera (H0, W0), or
        concat_mlp's camera stack (C, H0, W0)."""
        if self.cfg.image_input == "views":
            return self.sensor.n_cams, self.sensor.height, self.sensor.width
        if self.variant == "dpd":
            return self.sensor.height, self.sensor.width
        return self.pano.height, self.pano.width

    def __call__(self, panorama_in, state10, carry) -> tuple[jax.Array, jax.Array]:
        """One control step for B drones.

        Args:
          panorama_in: (B, h, w) or (B, 1, h, w) policy image (see `preprocess`).
          state10: (B, 10) state vector.
          carry: (B, hidden) recurrent state from `init_carry` or the previous call.
        Returns:
          (action6 (B, 6), carry (B, hidden)), float32; see the module docstring for the layout.
        Raises:
          InputError: an input of the wrong shape (naming it and the expected shape).
        """
        image = jnp.asarray(panorama_in, jnp.float32)
        state = jnp.asarray(state10, jnp.float32)
        carry = jnp.asarray(carry, jnp.float32)
        h, w = self.input_hw
        if image.ndim == 4 and image.shape[1] == 1:
            image = image[:, 0]
        if image.ndim != 3 or tuple(image.shape[1:]) != (h, w):
            raise InputError(f"panorama: expected (B, {h}, {w}) or (B, 1, {h}, {w}), got {tuple(image.shape)}")
        b = image.shape[0]
        if state.shape != (b, policy.STATE_DIM):
            raise InputError(f"state10: expected ({b}, {policy.STATE_DIM}) for a batch of {b} panoramas, "
                             f"got {tuple(state.shape)}")
        if carry.shape != (b, self.hidden):
            raise InputError(f"carry: expected ({b}, {self.hidden}) (init_carry({b})), got {tuple(carry.shape)}")
        return self._step(self.params, image, state, carry)


def _check_param_shapes(target, params, directory: str) -> None:
    """Refuses weights whose shapes differ from the network meta.json describes (another variant / config)."""
    want = jax.tree_util.tree_leaves_with_path(target)
    got = jax.tree_util.tree_leaves(params)
    for (path, a), b in zip(want, got):
        if np.shape(a) != np.shape(b):
            raise ConfigError(f"{directory}: {checkpoint.POLICY_FILE} does not match meta.json's policy config "
                              f"(weight {jax.tree_util.keystr(path)} has shape {np.shape(b)}, the config needs "
                              f"{np.shape(a)}): weights and meta.json come from different policies")


def load_policy(directory: str) -> Policy:
    """Loads an exported policy directory (params.msgpack + meta.json, e.g. a training run's `policy/`).

    Args:
      directory: the policy directory, e.g. assets/policies/paper5k_it1179/panodp or RUN/policy.
    Raises:
      ConfigError: not a policy directory (naming what is missing; a run directory is pointed to its policy/),
        or weights that do not fit the config in meta.json.
    """
    directory = os.fspath(directory)
    if not os.path.isdir(directory):
        raise ConfigError(f"{directory}: no such policy directory")
    meta_file = os.path.join(directory, checkpoint.META_FILE)
    nested = os.path.join(directory, "policy", checkpoint.META_FILE)
    if not os.path.isfile(meta_file) and os.path.isfile(nested):
        raise ConfigError(f"{directory}: a training run directory, not a policy; its exported policy is "
                          f"{os.path.join(directory, 'policy')}")
    meta = checkpoint.read_meta(directory)
    if not isinstance(meta.get("policy"), dict):
        raise ConfigError(f"{meta_file}: no 'policy' config (not a policy exported by `panodp train`)")
    ctrl = policy_controller.load(directory)
    target = jax.eval_shape(lambda: policy.init_params(ctrl.pcfg, jax.random.PRNGKey(0)))
    _check_param_shapes(target, ctrl.params, directory)
    return Policy(cfg=ctrl.pcfg, params=ctrl.params, sensor=ctrl.sensor, pano=ctrl.pano, meta=meta,
                  directory=directory)


__all__ = ["Policy", "load_policy", "ACTION_DIM"]

"""The policy controllers (`panodp`, `dpd` and the Table I ablations `no_gru`, `no_circular`, `concat_mlp`): a
trained policy (shipped under assets/policies/, resources.SHIPPED_POLICIES, or any exported checkpoint)."""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import jax

from panodp_mjx import resources
from panodp_mjx.policy import checkpoint, network as policy
from panodp_mjx.sim import observation
from panodp_mjx.config import PanoramaConfig, SensorConfig, from_dict
from panodp_mjx.controllers.base import Observation, register
from panodp_mjx.errors import ConfigError, FileFormatError

ASSETS = os.path.join(resources.assets_dir(), "policies")  # installed package data, or the checkout's assets/
shipped_policy_dir = resources.shipped_policy_dir  # assets/policies/<resources.SHIPPED_POLICIES[variant]>
policy_dir = resources.policy_dir  # checkpoint if given, else the shipped policy


@dataclasses.dataclass(frozen=True, eq=False)
class PolicyController:
    """Runs the shared policy on every drone from its own panorama (forward image, or pooled camera views for
    concat_mlp: `pcfg.image_input`) and state vector."""

    pcfg: policy.PolicyConfig
    params: Any
    sensor: SensorConfig
    pano: PanoramaConfig
    name: str = "panodp"
    checkpoint_dir: str = ""
    needs_panorama: bool = True
    privileged: bool = False

    def init(self, n_drones: int, rng: jax.Array):
        return policy.initial_carry(self.pcfg, n_drones)

    def act(self, carry, obs: Observation, rng: jax.Array):
        carry, a_yaw, _ = policy.apply(self.params, self.pcfg, carry, obs.panorama, obs.state_vec)
        return carry, observation.from_yaw(a_yaw, obs.yaw)


def load(checkpoint_dir: str, name: str | None = None, variant: str | None = None) -> PolicyController:
    """Loads an exported policy directory (params.msgpack + meta.json).

    Args:
      variant: if given, meta.json's `variant` must be this one (the controller the weights run under).
    Raises:
      ConfigError: another variant than `variant`. FileFormatError: meta.json or the weights malformed.
    """
    meta = checkpoint.read_meta(checkpoint_dir)
    mfile = os.path.join(checkpoint_dir, checkpoint.META_FILE)
    if meta.get("algo") == "ppo":
        raise ConfigError(f"{checkpoint_dir}: a Brax PPO policy ({mfile}: algo = 'ppo', tanh-squashed scaled "
                          "actions), not a PanoDP controller; load it with panodp_mjx.learn.ppo.load_policy")
    if variant is not None and meta.get("variant") != variant:
        other = meta.get("variant")
        hint = f"; run it with --controller {other}" if other in resources.POLICY_CONTROLLERS else ""
        raise ConfigError(f"--checkpoint {checkpoint_dir}: holds a {other!r} policy ({mfile}: variant), not "
                          f"{variant!r}{hint}")
    if not isinstance(meta.get("policy"), dict):
        raise FileFormatError(f"{mfile}: no 'policy' mapping (the policy config); not an exported policy")
    pdict = dict(meta["policy"])
    pdict.setdefault("image_input", "forward" if pdict.get("variant") == "dpd" else "panorama")  # older exports
    pcfg = from_dict(policy.PolicyConfig, pdict, where=f"{mfile}:policy")
    tc = meta.get("train_config", {})
    if not isinstance(tc, dict):
        raise FileFormatError(f"{mfile}: 'train_config' must be a mapping")
    sensor = from_dict(SensorConfig, tc.get("sensor"), where=f"{mfile}:train_config.sensor")
    pano = from_dict(PanoramaConfig, tc.get("pano"), where=f"{mfile}:train_config.pano")
    target = policy.init_params(pcfg, jax.random.PRNGKey(0))
    params, _ = checkpoint.load_policy(checkpoint_dir, target)
    return PolicyController(pcfg=pcfg, params=params, sensor=sensor, pano=pano, name=name or pcfg.variant,
                            checkpoint_dir=checkpoint_dir)


def with_camera_width(ctrl: PolicyController, width: int) -> PolicyController:
    """The same policy sensing with cameras `width` pixels wide (aspect kept). The stitched panorama and the policy
    input keep their size, so this trades depth detail for speed (e.g. on the CPU)."""
    s = ctrl.sensor
    height = max(1, round(s.height * width / s.width))
    return dataclasses.replace(ctrl, sensor=dataclasses.replace(s, width=width, height=height))


def with_stitch(ctrl: PolicyController, mode: str) -> PolicyController:
    """The same policy with the panorama stitched by `mode` (PanoramaConfig.stitch: "bilinear" or "min")."""
    return dataclasses.replace(ctrl, pano=dataclasses.replace(ctrl.pano, stitch=mode))


def with_backend(ctrl: PolicyController, backend: str) -> PolicyController:
    """The same policy sensing through `backend` (SensorConfig.backend: "auto", "jax" or "kernel")."""
    return dataclasses.replace(ctrl, sensor=dataclasses.replace(ctrl.sensor, backend=backend))


def _factory(variant: str):
    def make(checkpoint: str | None = None, camera_width: int | None = None,
             stitch: str | None = None, backend: str | None = None) -> PolicyController:
        path = policy_dir(variant, checkpoint)
        if not os.path.isdir(path):
            raise ConfigError(f"--checkpoint: {path} does not exist (no shipped {variant} policy; train one with "
                              f"`panodp train --config {variant}` and pass --checkpoint RUN/policy)")
        ctrl = load(path, name=variant, variant=variant)
        if camera_width and ctrl.pcfg.image_input == "views" and camera_width != ctrl.sensor.width:
            raise ConfigError(f"--camera-width {camera_width}: {path} takes its pooled camera views as they are "
                              f"(image_input 'views'), so its cameras keep the size it was trained with "
                              f"({ctrl.sensor.width} x {ctrl.sensor.height}); leave --camera-width out")
        ctrl = with_camera_width(ctrl, camera_width) if camera_width else ctrl
        ctrl = with_backend(ctrl, backend) if backend else ctrl
        return with_stitch(ctrl, stitch) if stitch else ctrl
    return make


for _name in resources.POLICY_CONTROLLERS:
    register(_name)(_factory(_name))

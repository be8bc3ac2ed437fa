"""Dumps the per-step quantities of training rollouts of an exported policy (CPU) for the Table-I definitions.

python bench/fidelity/table_rollout.py POLICY_DIR OUT.npz [--worlds W] [--seed S]
Same training worlds and rollout as panodp_mjx.learn.training (no gradient); writes accel_w, vel_w, pos z, goal z,
start z, dist_drone, dist_obj, active (T, B, ...) arrays.
"""
import argparse
import dataclasses
import sys

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from panodp_mjx.learn import training
from panodp_mjx.policy import checkpoint, controller as policy_controller, network as policy
from panodp_mjx.sim import train_worlds
from panodp_mjx.config import from_dict


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("policy_dir")
    ap.add_argument("out")
    ap.add_argument("--worlds", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    meta = checkpoint.read_meta(a.policy_dir)
    tcd = dict(meta["train_config"])
    tcd.update(batch_drones=a.worlds * tcd.get("drones_per_world", 8))
    tc = from_dict(training.TrainConfig, tcd, where="train_config")
    ctrl = policy_controller.load(a.policy_dir)
    tr = training.make_trainer(tc)
    static = (tc, ctrl.pcfg, tr.env)
    base_mx = mjx.put_model(tr.template.model)

    @jax.jit
    def run(key):
        k_world, k_roll = jax.random.split(key)
        tw = train_worlds.sample_train_worlds(k_world, tr.template.info, tc.n_worlds, tc.scene, tc.dyn.max_speed_mps)
        mxs = jax.vmap(train_worlds.apply_train_world, in_axes=(None, None, 0))(base_mx, tr.template.info, tw)
        keys = jax.random.split(k_roll, tc.n_worlds)
        per, active = jax.vmap(lambda m, w, k: training._world_rollout(static, ctrl.params, m, w, k))(mxs, tw, keys)
        return per, active, tw

    per, active, tw = run(jax.random.PRNGKey(a.seed))
    per = jax.tree_util.tree_map(training._merge_worlds, per)
    out = {k: np.asarray(v) for k, v in per.items()}
    out["active"] = np.asarray(active).reshape(-1)
    out["goal_z"] = np.asarray(tw.goal_w)[..., 2].reshape(-1)
    out["start_z"] = np.asarray(tw.body_pos)[..., 2].reshape(-1)
    out["dt"] = np.float32(tc.dyn.ctrl_dt)
    np.savez(a.out, **out)
    print("wrote", a.out, {k: v.shape for k, v in out.items()})


if __name__ == "__main__":
    sys.exit(main())

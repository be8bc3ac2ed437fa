"""Brax PPO (`panodp train --algo ppo`): a tiny run writes a log with finite rewards and the env's metrics, a loadable
policy that changed in training, TensorBoard events; configs and flags are validated before any work."""

import json
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from panodp_mjx.policy import controller as policy_controller, network as policy
from panodp_mjx.errors import ConfigError, RunDirError
from panodp_mjx.learn import ppo, tb_log, trainer

pytest.importorskip("brax", reason="brax not installed (pip install 'panodp-mjx[rl]')")


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    run_dir = str(tmp_path_factory.mktemp("ppo_tiny"))
    pc = ppo.load_config("ppo_tiny")
    old = jax.config.read("jax_disable_most_optimizations")
    jax.config.update("jax_disable_most_optimizations", True)  # compilation dominates a run this small
    try:
        return pc, run_dir, ppo.run(pc, run_dir, progress=False)
    finally:
        jax.config.update("jax_disable_most_optimizations", old)


def _fixed_obs(pc, n=2, seed=3):
    h, w = pc.policy_config().input_hw
    k1, k2 = jax.random.split(jax.random.PRNGKey(seed))
    return jax.random.uniform(k1, (n, h, w), minval=-0.5, maxval=1.0), jax.random.normal(k2, (n, policy.STATE_DIM))


@pytest.mark.slow
def test_tiny_ppo_run_logs_metrics_and_writes_a_trained_policy(tiny):
    pc, run_dir, res = tiny
    rows = [json.loads(line) for line in open(os.path.join(run_dir, ppo.LOG_FILE))]
    assert not pc.run_evals and len(rows) == pc.num_evals - 1 and rows[-1]["env_steps"] >= pc.num_timesteps
    for row in rows:
        assert row["episodes"] == "train"
        for key in ("return", "sr", "arrival", "l_v", "l_v_hat", "l_col", "l_obj", "l_acc", "l_jrk"):
            assert np.isfinite(row[key]), (key, row)
        assert 0.0 <= row["sr"] <= 1.0 and 0.0 <= row["arrival"] <= 1.0
        assert row["episode_length"] == pc.train_worlds.horizon
    assert rows[0]["return"] < 0 and all(np.isfinite(rows[-1][k]) for k in ("policy_loss", "v_loss"))
    # The reward is minus the weighted loss: the return is -T * sum_k w_k * (per-step mean of l_k).
    w = pc.train_worlds.loss.weights()
    for row in rows:
        expected = -pc.train_worlds.horizon * sum(w[k] * row[f"l_{k}"] for k in w)
        assert row["return"] == pytest.approx(expected, rel=1e-3)
    # The policy: PanoPolicy weights + meta.json (algo = ppo); loadable, and refused as a PanoDP controller.
    pdir = os.path.join(run_dir, ppo.POLICY_DIR)
    meta = json.load(open(os.path.join(pdir, "meta.json")))
    assert meta["algo"] == "ppo" and meta["variant"] == "no_gru" and meta["env_steps"] == rows[-1]["env_steps"]
    loaded = ppo.load_policy(pdir)
    for a, b in zip(jax.tree_util.tree_leaves(loaded.params), jax.tree_util.tree_leaves(res["params"])):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ConfigError, match="PPO policy"):
        policy_controller.load(pdir)
    # The loaded policy's action is Brax's deterministic action (scaled) and differs from the initial policy's.
    pano, state = _fixed_obs(pc)
    a_trained = np.asarray(loaded.act(pano, state))
    obs = {ppo.PANORAMA_KEY: pano[None], "state": state[None]}
    brax_action, _ = res["make_policy"](res["brax_params"], deterministic=True)(obs, jax.random.PRNGKey(0))
    np.testing.assert_allclose(a_trained, loaded.action_scale * np.asarray(brax_action).reshape(2, 3), atol=1e-5)
    a_init = np.asarray(ppo.act(res["init_params"], loaded.cfg, loaded.action_scale, pano, state))
    assert a_trained.shape == (2, 3) and np.max(np.abs(a_trained - a_init)) > 1e-3, (a_trained, a_init)
    # TensorBoard events beside log.jsonl, one point per evaluation.
    scalars, _ = tb_log.read_events(run_dir)
    assert [s for s, _ in scalars["table/sr"]] == [r["env_steps"] for r in rows]
    assert len(scalars["loss/v"]) == len(rows)


@pytest.mark.slow  # builds and initialises the whole PPO network pair
def test_actor_layout_and_critic_shapes():
    """Per-drone policy = PanoPolicy of the env's drones; flat [means (3N), scales (3N)]; one value per world."""
    pc = ppo.load_config("ppo_tiny")
    pcfg, n = pc.policy_config(), 2
    size = {ppo.PANORAMA_KEY: (n,) + pcfg.input_hw, "state": (n, policy.STATE_DIM)}
    nets = ppo.make_networks(pc, size, 3 * n)
    pp = nets.policy_network.init(jax.random.PRNGKey(0))
    vp = nets.value_network.init(jax.random.PRNGKey(1))
    pano, state = _fixed_obs(pc, n)
    obs = {ppo.PANORAMA_KEY: jnp.stack([pano, pano[::-1]]), "state": jnp.stack([state, state[::-1]])}  # 2 worlds
    out = nets.policy_network.apply(None, pp, obs)
    assert out.shape == (2, 6 * n)
    _, mean, raw = policy.apply(pp["params"]["policy"], pcfg, policy.initial_carry(pcfg, n), pano, state)
    np.testing.assert_allclose(out[0, :3 * n], mean.reshape(-1), atol=1e-6)
    np.testing.assert_allclose(out[1, :3 * n], mean[::-1].reshape(-1), atol=1e-6)  # each drone its own obs
    std = jax.nn.softplus(out[..., 3 * n:]) + 0.001
    np.testing.assert_allclose(std, pc.init_noise_std, atol=0.05)  # the head starts near zero
    v = nets.value_network.apply(None, vp, obs)
    assert v.shape == (2,)
    assert float(v[0]) == pytest.approx(float(v[1]), abs=1e-5)  # mean over drones: drone order does not matter
    assert "head" not in vp["params"]["encoder"] and "dense_mem" not in vp["params"]["encoder"]


def test_configs_validated_and_bptt_ones_refused(tmp_path):
    for name in ppo.available_configs():
        assert ppo.load_config(name).name == name
    assert {"ppo", "ppo_tiny"} <= set(ppo.available_configs())
    assert not set(ppo.available_configs()) & set(trainer.available_configs())
    with pytest.raises(ConfigError, match="a PPO config"):
        trainer.load_config("ppo_tiny")
    with pytest.raises(ConfigError, match="not a PPO config"):
        ppo.load_config("tiny")
    bad = tmp_path / "bad.yaml"
    bad.write_text("algo: ppo\nnum_envz: 4\n")
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['num_envz'\]"):
        ppo.load_config(str(bad))
    bad.write_text("algo: ppo\ntrain_worlds:\n  drones: 4\n")
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['drones'\]"):
        ppo.load_config(str(bad))
    bad.write_text("algo: ppo\nnum_envs: 3\nbatch_size: 4\nnum_minibatches: 1\n")
    with pytest.raises(ConfigError, match="multiple of num_envs"):
        ppo.load_config(str(bad))
    bad.write_text("algo: ppo\nenv: circle_swap\ntrain_worlds:\n  horizon: 5\n")
    with pytest.raises(ConfigError, match="train_worlds: given, but env is 'circle_swap'"):
        ppo.load_config(str(bad))
    bad.write_text("algo: ppo\nenv: hover\n")
    with pytest.raises(ConfigError, match="env"):
        ppo.load_config(str(bad))
    # The BPTT run-folder rules: a new run refuses a folder holding another run, before any work.
    held = tmp_path / "held"
    held.mkdir()
    (held / "log.jsonl").write_text("{}\n")
    with pytest.raises(RunDirError, match="already holds a run"):
        ppo.run(ppo.load_config("ppo_tiny"), str(held), progress=False)
    assert sorted(os.listdir(held)) == ["log.jsonl"]


def _cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "panodp_mjx.cli", *args], capture_output=True, text=True,
                          env={**os.environ, "JAX_PLATFORMS": "cpu", **(env or {})}, timeout=300)


def test_cli_errors_before_work(tmp_path, capsys):
    # The parser and config errors through `panodp`'s entry point in this process (a fresh interpreter adds nothing
    # to them); the missing-Brax case below needs one, so that no module has imported Brax yet.
    from panodp_mjx import cli
    with pytest.raises(SystemExit) as e:
        cli.main(["train", "--algo", "sac", "--config", "ppo_tiny"])
    assert e.value.code == 2 and "invalid choice: 'sac'" in capsys.readouterr().err
    assert cli.main(["train", "--algo", "ppo", "--config", "ppo_tiny", "--resume", str(tmp_path)]) == 2
    assert "--resume applies to --algo bptt only" in capsys.readouterr().err
    assert cli.main(["train", "--algo", "ppo", "--config", "nope", "--out", str(tmp_path / "run")]) == 2
    assert "no such config" in capsys.readouterr().err and not (tmp_path / "run").exists()
    # Brax missing: one line naming the extra (a stub `brax` package that fails to import hides the real one).
    stub = tmp_path / "stub" / "brax"
    stub.mkdir(parents=True)
    (stub / "__init__.py").write_text("raise ImportError('No module named brax (test stub)')\n")
    res = _cli("train", "--algo", "ppo", "--config", "ppo_tiny", "--out", str(tmp_path / "run"),
               env={"PYTHONPATH": str(tmp_path / "stub")})
    assert res.returncode == 2 and "pip install 'panodp-mjx[rl]'" in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and not (tmp_path / "run").exists()

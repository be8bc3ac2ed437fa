"""Fidelity to the paper (docs/TRAINING.md "Fidelity to the paper"): concat_mlp's per-camera input, the DPD-dagger layouts, the
Table-I columns and the 5 000-iteration configs of the five variants (the env's views input: test_env.py; the Table-I
definitions: test_losses.py)."""

import math
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import yaml

from panodp_mjx.learn import training
from panodp_mjx.policy import checkpoint, inference, network as P
from panodp_mjx.sim import panorama
from panodp_mjx.policy import controller as policy_controller
from panodp_mjx.config import EvalConfig, PanoramaConfig, SensorConfig, to_dict
from panodp_mjx.sim.world import Obstacle, build_world
from panodp_mjx.studies import episode
from panodp_mjx.learn import summarize, trainer

SMALL_SENSOR = SensorConfig(width=16, height=16, max_candidates=16)
SMALL_PANO = PanoramaConfig(height=24, width=64, pool=(2, 2))


# ---------------------------------------------------------------------------------------------------------------
# concat_mlp takes the four pooled camera views.


def test_concat_mlp_config_takes_the_pooled_views():
    cfg = P.policy_config("concat_mlp")
    assert (cfg.image_input, cfg.input_hw, cfg.n_features) == ("views", (64, 16), 238)  # 4 x (64 / 4) rows
    assert P.policy_config("concat_mlp", pano=SMALL_PANO, sensor=SMALL_SENSOR).input_hw == (32, 8)
    assert [P.policy_config(v).image_input for v in P.VARIANTS] == [
        "panorama", "forward", "panorama", "panorama", "views"]
    with pytest.raises(Exception, match="image_input"):
        P.PolicyConfig(variant="panodp", image_input="views")


def test_views_input_is_the_concatenation_of_the_pooled_views():
    pano = PanoramaConfig()
    depth = jax.random.uniform(jax.random.PRNGKey(0), (2, 4, 64, 64), minval=0.5, maxval=30.0)
    img = panorama.views_input(depth, pano)
    assert img.shape == (2, 64, 16)
    flat = np.asarray(img).reshape(2, -1)
    for k in range(4):  # camera k is the k-th 256-long slice of the flat vector, pooled like the panorama
        np.testing.assert_array_equal(flat[:, 256 * k:256 * (k + 1)],
                                      np.asarray(panorama.preprocess(depth[:, k], pano)).reshape(2, -1))
    changed = np.asarray(panorama.views_input(depth.at[:, 2, 10:20, 30:40].set(0.6), pano)).reshape(2, -1)
    diff = np.any(changed != flat, axis=0)
    assert diff[512:768].any() and not diff[:512].any() and not diff[768:].any()  # only camera 2's slice


def test_concat_mlp_encoder_size_matches_panodp():
    counts = {}
    for v in ("panodp", "concat_mlp"):
        prm = P.init_params(P.policy_config(v), jax.random.PRNGKey(0))
        counts[v] = (P.param_count(prm), P.param_count(prm["encoder"]) + P.param_count(prm["proj"]))
    assert counts["panodp"] == (514_880, 289_280)
    assert counts["concat_mlp"] == (515_246, 289_646)  # 1024 * 238 + 238 + 238 * 192: +0.13 %


def _two_drone_world():
    return build_world(np.array([[0.0, 0.0, 2.0], [0.0, 6.0, 2.0]]), np.array([[10.0, 0.0, 2.0], [10.0, 6.0, 2.0]]),
                       [Obstacle("sphere", (3.0, 0.0, 2.0), (0.5,))], floor=True)


@pytest.fixture(scope="module")
def concat_run(tmp_path_factory):
    run_dir = str(tmp_path_factory.mktemp("concat"))
    tc = trainer.load_config("tiny", {"variant": "concat_mlp", "name": "tiny_concat"})
    summary = trainer.run(tc, run_dir, iters=2, progress=False)
    return tc, run_dir, summary


@pytest.mark.slow
def test_concat_mlp_tiny_training_runs(concat_run):
    tc, run_dir, _ = concat_run
    rows = trainer.read_log(run_dir)
    assert rows and all(np.isfinite(r["loss"]) for r in rows)
    meta = checkpoint.read_meta(os.path.join(run_dir, "policy"))
    assert meta["policy"]["image_input"] == "views" and meta["policy"]["input_hw"] == [32, 8]


@pytest.fixture(scope="module")
def concat_export(tmp_path_factory):
    """The tiny concat_mlp config's untrained policy, exported as a run exports it (trainer.export): no training."""
    run_dir = str(tmp_path_factory.mktemp("concat_export"))
    tr = training.make_trainer(trainer.load_config("tiny", {"variant": "concat_mlp", "name": "tiny_concat"}))
    trainer.export(run_dir, tr, tr.init_state(), {})
    return run_dir


@pytest.mark.slow  # the concat-MLP variant built, run and wrapped: end to end
def test_concat_mlp_inference_and_controller(concat_export):
    run_dir = concat_export
    pol = inference.load_policy(os.path.join(run_dir, "policy"))
    assert pol.raw_hw == (4, 16, 16) and pol.input_hw == (32, 8)
    img = pol.preprocess(np.full((3, 4, 16, 16), 5.0, np.float32))
    action, carry = pol(img, np.zeros((3, 10), np.float32), pol.init_carry(3))
    assert img.shape == (3, 32, 8) and action.shape == (3, 6) and carry.shape == (3, 192)
    # the controller in an episode: eval builds a views env for it
    ctrl = policy_controller.load(os.path.join(run_dir, "policy"))
    assert episode.controller_views(ctrl)
    res = episode.run_episode(_two_drone_world(), ctrl, ev=EvalConfig(episode_s=0.5), progress=False)
    assert res is not None


def test_an_old_concat_mlp_export_keeps_its_panorama_input(tmp_path):
    old = P.PolicyConfig(variant="concat_mlp", image_input="panorama", input_hw=(12, 64), mlp_hidden=301)
    pdict = to_dict(old)
    del pdict["image_input"]  # exports made before the field existed
    meta = {"variant": "concat_mlp", "policy": pdict, "train_config": {}}
    checkpoint.export_policy(str(tmp_path), P.init_params(old, jax.random.PRNGKey(0)), meta)
    ctrl = policy_controller.load(str(tmp_path))
    assert ctrl.pcfg == old and not episode.controller_views(ctrl)


# ---------------------------------------------------------------------------------------------------------------
# DPD-dagger layouts.


def test_dpd_layouts():
    pano = P.policy_config("panodp")
    ref = P.policy_config("dpd")
    alt = P.policy_config("dpd", dpd_layout="pano_strides")
    count = lambda c: P.param_count(P.init_params(c, jax.random.PRNGKey(0)))
    # default: the DPD reference CNN, 514 496 parameters; PanoDP 514 880 = + 32 x (16 - 4) first-layer weights
    assert ref.conv_kernels == ((2, 2), (3, 3), (3, 3)) and ref.conv_strides == ((2, 2), (1, 1), (1, 1))
    assert (count(ref), count(pano), count(pano) - count(ref)) == (514_496, 514_880, 32 * (16 - 4))
    # opt-in: PanoDP's strides and padding with zero fill, only the first kernel differs; 384 features
    assert alt.conv_strides == pano.conv_strides and alt.conv_pad_h == pano.conv_pad_h
    assert alt.conv_pad_w == pano.conv_pad_w and alt.conv_kernels[1:] == pano.conv_kernels[1:]
    assert alt.conv_kernels[0] != pano.conv_kernels[0] and not alt.circular
    assert alt.feature_hw() == (1, 3) and count(alt) == 391_744
    with pytest.raises(Exception, match="dpd_layout"):
        P.policy_config("dpd", dpd_layout="nope")


def test_zero_fill_no_wraparound_for_dpd_pano_strides():
    """With zero fill, a reading at the right edge of the forward image cannot reach left-edge features."""
    cfg = P.policy_config("dpd", dpd_layout="pano_strides")
    prm = P.init_params(cfg, jax.random.PRNGKey(1))
    base = jnp.zeros((1,) + cfg.input_hw)
    f0 = P.features(prm, cfg, base)
    f1 = P.features(prm, cfg, base.at[:, :, -1].set(5.0))
    assert bool(jnp.all(f0[..., 0, :] == f1[..., 0, :]))  # leftmost output column untouched
    assert not bool(jnp.all(f0[..., -1, :] == f1[..., -1, :]))


def test_shipped_dpd_export_keeps_its_layout():
    for path in (policy_controller.shipped_policy_dir("dpd"), os.path.join(policy_controller.ASSETS, "cpu_1050", "dpd")):
        ctrl = policy_controller.load(path)
        assert ctrl.pcfg.conv_kernels == ((2, 2), (3, 3), (3, 3)) and ctrl.pcfg.image_input == "forward", path


# ---------------------------------------------------------------------------------------------------------------
# Table-I columns (the definitions themselves: test_losses.py).


def test_table_columns_use_the_paper_definitions():
    assert trainer.TABLE_KEYS == ("loss", "succ", "ar", "col", "l_v", "l_obj", "l_jrk", "snap_dir", "l_acc",
                                  "g_aff_ref", "speed")
    assert [k for k, _, _ in summarize.COLUMNS] == list(trainer.TABLE_KEYS)
    old = [{"iter": 1, "l_jrk": 16.0, "l_acc": 2.5, "snap": 23.0, "g_aff": 4.0}]  # a log from before 2026-12-16
    m = summarize.tail_means(old)
    assert (m["l_jrk"], m["l_acc"]) == (16.0, 2.5) and math.isnan(m["snap_dir"]) and math.isnan(m["g_aff_ref"])


# ---------------------------------------------------------------------------------------------------------------
# The 5 000-iteration configs.

CONFIGS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "train", "configs")
FIVE_K = ("panodp", "dpd", "no_gru", "no_circular", "concat_mlp")


def _yaml(name):
    with open(os.path.join(CONFIGS, f"{name}.yaml")) as f:
        return yaml.safe_load(f)


def test_5k_configs_differ_only_in_the_variant():
    base = _yaml("panodp_5k")
    for v in FIVE_K:
        cfg = _yaml(f"{v}_5k")
        assert (cfg.pop("name"), cfg.pop("variant")) == (f"{v}_5k", v)
        if v == "dpd":
            assert cfg.pop("sensor") == _yaml("dpd")["sensor"]
        assert cfg == {k: val for k, val in base.items() if k not in ("name", "variant")}
        tc = trainer.load_config(f"{v}_5k")
        assert (tc.variant, tc.iters, tc.batch_drones, tc.horizon) == (v, 5000, 1024, 165)

"""`panodp export`: the ONNX graph of every policy variant matches the JAX policy in onnxruntime; bad paths refused."""

import json
import os
import re
import subprocess
import sys

import jax
import numpy as np
import pytest

ort = pytest.importorskip("onnxruntime", reason="onnxruntime not installed (pip install 'panodp-mjx[export]')")
onnx = pytest.importorskip("onnx", reason="onnx not installed (pip install 'panodp-mjx[export]')")

import panodp_mjx  # noqa: E402
from panodp_mjx import cli  # noqa: E402
from panodp_mjx.policy import checkpoint, network as policy, onnx_export  # noqa: E402
from panodp_mjx.config import PanoramaConfig, SensorConfig, forward_sensor, to_dict  # noqa: E402
from panodp_mjx.policy.controller import shipped_policy_dir  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STEPS = 10


def _run_both(path, pol, batch=3, seed=0, steps=STEPS):
    """Largest |ONNX - JAX| of action and carry over `steps` recurrent steps, each side feeding its own carry."""
    sess = ort.InferenceSession(path, providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(seed)
    h, w = pol.input_hw
    c_onnx, c_jax = np.zeros((batch, pol.hidden), np.float32), pol.init_carry(batch)
    err, scale = 0.0, 0.0
    for _ in range(steps):
        image = rng.uniform(-0.6, 9.4, (batch, 1, h, w)).astype(np.float32)
        state = rng.normal(size=(batch, 10)).astype(np.float32)
        a_onnx, c_onnx = sess.run(None, {"panorama": image, "state": state, "carry": c_onnx})
        a_jax, c_jax = pol(image, state, c_jax)
        assert a_onnx.shape == (batch, 6) and c_onnx.shape == (batch, pol.hidden)
        err = max(err, np.abs(a_onnx - a_jax).max(), np.abs(c_onnx - c_jax).max())
        scale = max(scale, np.abs(a_jax).max())
    return err, scale


def _random_policy_dir(tmp_path, variant, seed, pano=None):
    """A policy directory of `variant` with random weights: non-zero biases, an output layer of O(1) gain."""
    pano = pano or PanoramaConfig()
    sensor = forward_sensor() if variant == "dpd" else SensorConfig()
    cfg = policy.policy_config(variant, pano=pano, sensor=sensor if variant == "dpd" else None)
    params = policy.init_params(cfg, jax.random.PRNGKey(seed))
    rng = np.random.default_rng(seed)

    def perturb(path, x):
        name = jax.tree_util.keystr(path)
        x = np.asarray(x)
        if "bias" in name:
            return rng.normal(0.0, 0.3, x.shape).astype(np.float32)
        return x * 100.0 if "head" in name else x

    params = jax.tree_util.tree_map_with_path(perturb, params)
    meta = {"variant": variant, "policy": to_dict(cfg),
            "train_config": {"sensor": to_dict(sensor), "pano": to_dict(pano)}}
    return checkpoint.export_policy(str(tmp_path / f"{variant}_{seed}"), params, json.loads(json.dumps(meta)))


def test_cli_export_of_the_shipped_policy_matches_jax_over_ten_steps(tmp_path, capsys):
    out = tmp_path / "sub" / "policy.onnx"
    assert cli.main(["export", "--checkpoint", shipped_policy_dir("panodp"), "--out", str(out)]) == 0
    assert "matches the JAX policy" in capsys.readouterr().out
    model = onnx.load(str(out))
    dims = lambda v: [d.dim_param or d.dim_value for d in v.type.tensor_type.shape.dim]
    assert [(i.name, dims(i)) for i in model.graph.input] == [
        ("panorama", ["B", 1, 12, 64]), ("state", ["B", 10]), ("carry", ["B", 192])]
    assert [(o.name, dims(o)) for o in model.graph.output] == [("action", ["B", 6]), ("carry_next", ["B", 192])]
    pol = panodp_mjx.load_policy(shipped_policy_dir("panodp"))
    for batch in (1, 5):
        err, scale = _run_both(str(out), pol, batch=batch, seed=batch)
        assert err < 1e-4 and scale > 0.05, (err, scale)


@pytest.mark.parametrize("variant", ["dpd", "no_gru", "no_circular", "concat_mlp"])
def test_every_variant_matches_jax(tmp_path, variant):
    directory = _random_policy_dir(tmp_path, variant, seed=len(variant))
    path, checked = onnx_export.export(directory, str(tmp_path / f"{variant}.onnx"))
    assert checked is not None and checked < 1e-4
    pol = panodp_mjx.load_policy(directory)
    err, scale = _run_both(path, pol, seed=1)
    assert err < 1e-4 and scale > 0.05, (err, scale)
    if variant == "no_gru":  # no memory: the carry output is zeros
        sess = ort.InferenceSession(path, providers=["CPUExecutionProvider"])
        feed = {"panorama": np.ones((2, 1) + pol.input_hw, np.float32), "state": np.ones((2, 10), np.float32),
                "carry": np.ones((2, pol.hidden), np.float32)}
        assert not np.any(sess.run(["carry_next"], feed)[0])


def test_another_input_size_matches_jax(tmp_path):
    """The tiny training config's panorama (24 x 64, pool 2 -> 12 x 32): other widths change the circular pads."""
    pano = PanoramaConfig(height=24, width=64, pool=(2, 2))
    directory = _random_policy_dir(tmp_path, "panodp", seed=7, pano=pano)
    path, _ = onnx_export.export(directory, str(tmp_path / "small.onnx"))
    pol = panodp_mjx.load_policy(directory)
    assert pol.input_hw == (12, 32)
    err, scale = _run_both(path, pol, seed=2)
    assert err < 1e-4 and scale > 0.05, (err, scale)


def test_unknown_layers_are_refused():
    """The ONNX graph is a second description of the network: weights it does not know stop the export."""
    import dataclasses
    pol = panodp_mjx.load_policy(shipped_policy_dir("panodp"))
    extra = dict(pol.params, new_layer={"kernel": np.zeros((2, 2), np.float32)})
    with pytest.raises(panodp_mjx.errors.PanoDPError, match="policy/network.py changed without"):
        onnx_export.build_model(dataclasses.replace(pol, params=extra))


def test_bad_paths_and_checkpoints_are_refused_before_writing(tmp_path, capsys):
    good = shipped_policy_dir("panodp")
    (tmp_path / "file").write_text("x")
    cases = [(["--checkpoint", good, "--out", str(tmp_path)], "is a directory"),
             (["--checkpoint", good, "--out", str(tmp_path / "file" / "p.onnx")], "is a file, not a folder"),
             (["--checkpoint", str(tmp_path / "nope"), "--out", str(tmp_path / "a.onnx")], "no such policy directory"),
             (["--checkpoint", os.path.dirname(good), "--out", str(tmp_path / "a.onnx")], "not a policy checkpoint")]
    for argv, message in cases:
        assert cli.main(["export", *argv]) == 2
        assert message in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == ["file"]


def test_readme_onnx_example_runs_without_jax(tmp_path):
    """The README's onnxruntime example, in a fresh interpreter where importing jax fails, matches the JAX policy."""
    with open(os.path.join(ROOT, "README.md")) as f:
        text = f.read()
    code = re.search(r"<!-- onnx example -->\n```python\n(.*?)```", text, re.S).group(1)
    onnx_export.export(shipped_policy_dir("panodp"), str(tmp_path / "policy.onnx"))
    pano_m = np.full((48, 256), 24.0, np.float32)
    pano_m[10:30, 60:90] = 2.5
    np.savez(tmp_path / "depth.npz", panorama=pano_m)
    script = "import sys\nsys.modules['jax'] = None\n" + code + "np.save('action.npy', action)\n"
    subprocess.run([sys.executable, "-c", script], cwd=tmp_path, check=True, timeout=120)
    action = np.load(tmp_path / "action.npy")
    pol = panodp_mjx.load_policy(shipped_policy_dir("panodp"))
    image = pol.preprocess(pano_m[None])
    state = np.zeros((1, 10), np.float32)
    state[0, 3], state[0, 8], state[0, 9] = 2.0, 1.0, 0.2
    carry = pol.init_carry(1)
    for _ in range(15):
        ref, carry = pol(image, state, carry)
    np.testing.assert_allclose(action, ref, atol=1e-4)

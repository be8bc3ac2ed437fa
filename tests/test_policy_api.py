"""panodp_mjx.load_policy: the batch-first policy callable, its input checks, and the README example."""

import os
import re
import shutil

import numpy as np
import pytest

import panodp_mjx
from panodp_mjx.policy import checkpoint, network as policy
from panodp_mjx.sim import panorama
from panodp_mjx.errors import ConfigError, FileFormatError, InputError
from panodp_mjx.policy.controller import shipped_policy_dir

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def pano_policy():
    return panodp_mjx.load_policy(shipped_policy_dir("panodp"))


def _inputs(pol, batch, seed):
    rng = np.random.default_rng(seed)
    h, w = pol.input_hw
    image = rng.uniform(-0.5, 9.4, (batch, h, w)).astype(np.float32)
    state = rng.normal(size=(batch, policy.STATE_DIM)).astype(np.float32)
    return image, state


def test_steps_match_the_network_over_recurrent_steps(pano_policy):
    pol = pano_policy
    assert (pol.variant, pol.input_hw, pol.hidden, pol.raw_hw) == ("panodp", (12, 64), 192, (48, 256))
    carry = pol.init_carry(4)
    ref_carry = policy.initial_carry(pol.cfg, 4)
    assert carry.shape == (4, 192) and not np.any(carry)
    for t in range(3):
        image, state = _inputs(pol, 4, t)
        action, carry = pol(image[:, None], state, carry)  # (B, 1, h, w) like the ONNX input
        ref_carry, a_yaw, v_yaw = policy.apply(pol.params, pol.cfg, ref_carry, image, state)
        assert action.shape == (4, 6) and carry.shape == (4, 192)
        np.testing.assert_allclose(action[:, :3], a_yaw, atol=1e-6)
        np.testing.assert_allclose(action[:, 3:], v_yaw, atol=1e-6)
        np.testing.assert_allclose(carry, ref_carry, atol=1e-6)
    # The carry is memory: the same inputs from a zero carry give another action.
    again, _ = pol(image, state, pol.init_carry(4))
    assert np.max(np.abs(np.asarray(again) - np.asarray(action))) > 1e-4


def test_preprocess_is_the_panorama_preprocessing(pano_policy):
    depth = np.random.default_rng(0).uniform(0.1, 30.0, (2, 48, 256)).astype(np.float32)
    np.testing.assert_array_equal(pano_policy.preprocess(depth), panorama.preprocess(depth, pano_policy.pano))
    with pytest.raises(InputError, match=r"trailing shape \(48, 256\)"):
        pano_policy.preprocess(depth[:, :, :64])


def test_wrong_input_shapes_are_refused_by_name(pano_policy):
    pol = pano_policy
    image, state = _inputs(pol, 2, 0)
    carry = pol.init_carry(2)
    with pytest.raises(InputError, match=r"panorama: expected \(B, 12, 64\)"):
        pol(image[:, :, :32], state, carry)
    with pytest.raises(InputError, match=r"state10: expected \(2, 10\)"):
        pol(image, state[:1], carry)
    with pytest.raises(InputError, match=r"carry: expected \(2, 192\)"):
        pol(image, state, pol.init_carry(3))
    with pytest.raises(InputError, match="batch must be an int"):
        pol.init_carry(0)


def test_dpd_policy_loads_with_its_forward_image():
    pol = panodp_mjx.load_policy(shipped_policy_dir("dpd"))
    assert pol.variant == "dpd" and pol.input_hw == (12, 16)
    assert pol.raw_hw == (pol.sensor.height, pol.sensor.width)  # the forward camera, not the panorama
    assert pol.preprocess(np.full((3,) + pol.raw_hw, 5.0)).shape == (3, 12, 16)
    image, state = _inputs(pol, 3, 1)
    action, carry = pol(image, state, pol.init_carry(3))
    assert action.shape == (3, 6) and np.all(np.isfinite(action))


def test_bad_directories_are_refused_clearly(tmp_path):
    with pytest.raises(ConfigError, match="no such policy directory"):
        panodp_mjx.load_policy(tmp_path / "missing")
    run = tmp_path / "run"
    shutil.copytree(shipped_policy_dir("panodp"), run / "policy")
    with pytest.raises(ConfigError, match="training run directory.*its exported policy is .*policy"):
        panodp_mjx.load_policy(run)
    assert panodp_mjx.load_policy(run / "policy").variant == "panodp"
    # Weights of another variant under this meta.json.
    shutil.copy(os.path.join(shipped_policy_dir("dpd"), checkpoint.POLICY_FILE), run / "policy")
    with pytest.raises(FileFormatError, match="params.msgpack: weights of another policy shape"):
        panodp_mjx.load_policy(run / "policy")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ConfigError, match="not a policy checkpoint"):
        panodp_mjx.load_policy(tmp_path / "empty")


def test_readme_example_runs(tmp_path, monkeypatch):
    """The README's load_policy example, run as written on a depth.npz shaped like `panodp depth`'s output."""
    with open(os.path.join(ROOT, "README.md")) as f:
        text = f.read()
    code = re.search(r"<!-- load_policy example -->\n```python\n(.*?)```", text, re.S).group(1)
    assert len(code.strip().splitlines()) <= 10
    pano_m = np.full((48, 256), 24.0, np.float32)  # open space (d_max) with a wall 3 m ahead, front-right
    pano_m[:, 0:48] = 3.0
    np.savez(tmp_path / "depth.npz", panorama=pano_m)
    monkeypatch.chdir(tmp_path)
    code = code.replace('"assets/policies/paper5k_it1179/panodp"', repr(shipped_policy_dir("panodp")))
    namespace = {}
    exec(compile(code, "README.md", "exec"), namespace)
    action, carry = namespace["action"], namespace["carry"]
    assert action.shape == (1, 6) and carry.shape == (1, 192)
    assert np.all(np.isfinite(action)) and np.any(np.asarray(carry) != 0)

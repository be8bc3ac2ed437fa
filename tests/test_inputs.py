"""Bad inputs are refused by name before any work: numbers, YAML types, strict JSON."""

import json
import math

import numpy as np
import pytest

from panodp_mjx import cli, jsonio
from panodp_mjx.sim import mjcf_io, scene
from panodp_mjx.config import MAX_AGENTS, EvalConfig, PanoramaConfig, SceneConfig, from_dict
from panodp_mjx.errors import ConfigError, SceneError
from panodp_mjx.learn import trainer


@pytest.mark.parametrize("argv, message", [
    (["scene", "--out", "x.xml", "--yaw", "nan"], "--yaw must be finite, got 'nan'"),
    (["scene", "--out", "x.xml", "--density", "inf"], "--density must be finite"),
    (["scene", "--out", "x.xml", "--density", "1e6"], "--density must be <= 10"),
    (["scene", "--out", "x.xml", "--seed", "-5"], "--seed must be >= 0, got -5"),
    (["scene", "--out", "x.xml", "--agents", "1000000"], f"--agents must be <= {MAX_AGENTS}"),
    (["scene", "--out", "x.xml", "--dynamic", "1.5"], "--dynamic must be <= 1"),
    (["eval", "--controller", "goal", "--speed", "inf"], "--speed must be a finite number > 0"),
    (["eval", "--controller", "goal", "--speed", "nan"], "--speed must be a finite number > 0"),
    (["eval", "--controller", "goal", "--episode-s", "inf"], "--episode-s must be finite"),
    (["eval", "--controller", "goal", "--episode-s", "0"], "--episode-s must be > 0"),
    (["train", "--config", "tiny", "--iters", "-1"], "--iters must be >= 0, got -1"),
    (["train", "--config", "tiny", "--minutes", "-2"], "--minutes must be > 0"),
    (["train", "--config", "tiny", "--seed", "-1"], "--seed must be >= 0"),
    (["render", "--width", "0", "--out", "v.mp4"], "--width must be >= 1"),
    (["render", "--speedup", "inf", "--out", "v.mp4"], "--speedup must be finite"),
    (["depth", "--scene", "s.xml", "--out", "d.npz", "--agent", "-1"], "--agent must be >= 0"),
])
def test_cli_numbers_are_finite_and_in_range(argv, message, capsys):
    with pytest.raises(SystemExit) as e:
        cli.build_parser().parse_args(argv)
    assert e.value.code == 2 and message in capsys.readouterr().err


def test_library_configs_refuse_non_finite_numbers_by_name():
    with pytest.raises(ConfigError, match="SceneConfig.yaw_rad: must be finite, got nan"):
        SceneConfig(yaw_rad=math.nan)
    with pytest.raises(ConfigError, match="EvalConfig.speed_mps: must be finite"):
        EvalConfig(speed_mps=math.inf)
    with pytest.raises(ConfigError, match=f"SceneConfig.n_agents: must be an integer in \\[1, {MAX_AGENTS}\\]"):
        SceneConfig(n_agents=MAX_AGENTS + 1)
    with pytest.raises(ConfigError, match="SceneConfig.seed: must be an integer >= 0"):
        SceneConfig(seed=-5)


@pytest.mark.parametrize("yaml_text, message", [
    ("pano:\n  pool: 2\n", r"pano.pool: expected a list of 2 values, got 2"),
    ("pano:\n  pool: [2, 2, 2]\n", r"pano.pool: expected 2 values, got 3"),
    ("horizon: true\n", r"horizon: expected int, got the boolean True"),
    ("lr: .nan\n", r"lr: must be finite, got nan"),
    ("sensor:\n  d_max_m: .inf\n", r"sensor.d_max_m: must be finite"),
    ("sensor:\n  width: yes\n", r"sensor.width: expected int, got the boolean True"),
    ("dyn:\n  lag_rate: [1, .inf]\n", r"dyn.lag_rate\[1\]: must be finite"),
    ("checkpoint_every: -1\n", r"checkpoint_every: must be >= 0"),
])
def test_yaml_types_and_non_finite_numbers_are_refused_by_field(tmp_path, yaml_text, message):
    path = tmp_path / "bad.yaml"
    path.write_text("name: bad\n" + yaml_text)
    with pytest.raises(ConfigError, match=message) as e:
        trainer.load_config(str(path))
    assert "bad.yaml" in str(e.value)


def test_yaml_numbers_still_coerce():
    pano = from_dict(PanoramaConfig, {"pool": [2, 4], "beta": 3})
    assert pano.pool == (2, 4) and isinstance(pano.beta, float)


def test_obstacle_mjcf_with_a_non_finite_position_is_refused(tmp_path):
    f = tmp_path / "obs.xml"
    f.write_text('<mujoco><worldbody><geom name="rock" type="sphere" size="1" pos="nan 3 2"/></worldbody></mujoco>')
    with pytest.raises(SceneError, match=r"obs.xml: <geom name='rock' pos=\"nan 3 2\">: numbers must be finite"):
        mjcf_io.load_obstacles_xml(str(f))
    f.write_text('<mujoco><worldbody><body name="inf" pos="0 0 1e999"><geom size="1"/></body></worldbody></mujoco>')
    with pytest.raises(SceneError, match=r"<body name='inf' pos=\"0 0 1e999\">: numbers must be finite"):
        mjcf_io.load_obstacles_xml(str(f))


def test_start_spacing_check_finds_the_closest_pair_across_blocks():
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 1000, size=(1100, 3))
    pts[1050] = pts[3] + [0.2, 0.0, 0.0]
    with pytest.raises(SceneError, match="drone 3 and drone 1050 starts are 0.200 m apart"):
        scene.check_start_spacing(pts, 0.15)
    pts[1050] += 10.0
    scene.check_start_spacing(pts, 0.15)


def test_json_results_are_strict(tmp_path):
    path = jsonio.write_json({"sr": math.nan, "speed": [1.0, math.inf], "n": np.int64(3), "x": np.float32(0.5)},
                             tmp_path / "r.json")
    text = open(path).read()

    def refuse(c):
        raise ValueError(c)
    assert json.loads(text, parse_constant=refuse) == {"sr": None, "speed": [1.0, None], "n": 3, "x": 0.5}
